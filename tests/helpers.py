"""Helpers shared by several test modules (import as ``from tests.helpers import ...``).

One module for what more than one test file uses, so that the suite runs the
same under pytest's default import mode and ``--import-mode=importlib``
(test files never import each other; fixtures live in conftest.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rotrack.tracker import artificial as A

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"

#: A small scene (fast to render and decode) with the lab's layout.
SMALL = A.SceneSpec(width=640, height=480, object_radius_px=120.0, marker_offsets_px=(0.0, 50.0, 92.0),
                    marker_radius_px=6.0)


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


# --------------------------------------------------------------------------- figures

def legend_series(ax) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The data behind each legend entry of ``ax``: label -> (x, y).

    Works for lines (``ax.plot``) and error bars (``ax.errorbar``, whose
    legend handle is a container holding the data line).
    """
    handles, labels = ax.get_legend_handles_labels()
    out = {}
    for h, label in zip(handles, labels):
        line = h[0] if isinstance(h, tuple) or hasattr(h, "lines") else h
        out[label] = (np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float))
    return out


def drawn_y_values(ax) -> np.ndarray:
    """Every y coordinate drawn by the collections of ``ax`` (error-bar segments, shaded bands)."""
    ys = []
    for coll in ax.collections:
        if hasattr(coll, "get_segments"):
            ys += [np.asarray(seg, float)[:, 1] for seg in coll.get_segments() if len(seg)]
        for path in coll.get_paths():
            ys.append(np.asarray(path.vertices, float)[:, 1])
    return np.concatenate(ys) if ys else np.zeros(0)


def has_value(values: np.ndarray, target: float, tol: float = 1e-9) -> bool:
    return bool(values.size) and bool(np.min(np.abs(values - target)) <= tol)
