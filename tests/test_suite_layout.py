"""The test suite's own shape: helpers shared through tests/helpers.py, any import mode works.

Test files that import each other (``from test_events import ...``) break
under ``pytest --import-mode=importlib`` and hide what is shared; shared
helpers live in ``tests/helpers.py``, fixtures in ``tests/conftest.py``.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
#: Imports of one test file by another still being moved into a helper module: "file -> module".
#: Empty: test_events' in-memory simulator lives in tests/event_scenes.py (simulate_tracked_run).
KNOWN: set[str] = set()


def _imported_modules(path: Path) -> list[tuple[str, int]]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append((node.module, node.lineno))
    return out


def _is_test_module(name: str) -> bool:
    last = name.split(".")[-1]
    return last.startswith("test_") or last == "conftest"


def test_no_test_file_imports_another_test_file_or_conftest():
    bad = []
    for path in sorted(TESTS.glob("*.py")):
        for name, line in _imported_modules(path):
            if _is_test_module(name) and f"{path.name} -> {name}" not in KNOWN:
                bad.append(f"tests/{path.name}:{line}: imports {name} (share it through tests.helpers)")
    assert not bad, "\n".join(bad)


def test_the_suite_runs_under_importlib_mode():
    """Two test files that use the shared helpers, collected and run with --import-mode=importlib."""
    r = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--import-mode=importlib",
         "tests/test_suite_layout.py::test_no_test_file_imports_another_test_file_or_conftest",
         "tests/test_plane.py::test_plane_frame_keeps_the_sign_of_theta",
         "tests/test_camera.py::test_bad_inputs"],
        capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    assert "3 passed" in r.stdout
