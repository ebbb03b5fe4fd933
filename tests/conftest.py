"""Shared fixtures.  Shared helper functions and constants live in tests/helpers.py (and the printed-marker
scenes of the template tests in tests/printed_scenes.py); test files import them from there."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def scene_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("scenes")
