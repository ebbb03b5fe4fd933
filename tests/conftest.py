"""Shared fixtures.  Shared helper functions and constants live in tests/helpers.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers import SMALL, ramp, realdata  # noqa: F401  (re-exported for older imports)


@pytest.fixture(scope="session")
def scene_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("scenes")
