"""Shared fixtures: small synthetic scenes rendered to real H.264 files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rotrack.tracker import artificial as A

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"

#: A small scene (fast to render and decode) with the lab's layout.
SMALL = A.SceneSpec(width=640, height=480, object_radius_px=120.0, marker_offsets_px=(0.0, 50.0, 92.0),
                    marker_radius_px=6.0)


@pytest.fixture(scope="session")
def scene_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("scenes")


def realdata(*parts: str) -> Path:
    """Path under ../shared/realdata, or skip the test when it is absent."""
    p = REALDATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real footage not available: {p}")
    return p


def ramp(n: int, total_deg: float) -> np.ndarray:
    """θ from 0 to ``total_deg`` with a smooth start (frames 0..n-1)."""
    s = np.linspace(0.0, 1.0, n)
    return total_deg * s**2 * (3 - 2 * s)
