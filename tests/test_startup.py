"""Start-up: `rotrack --help` imports nothing heavy; `rotrack track` reaches decoding with only what it uses.

Not a timing test (timings depend on the machine): it asserts which modules
are loaded, in a fresh interpreter, at the moment the first frame would be
decoded.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from rotrack.tracker import artificial as A
from tests.helpers import SMALL

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("pandas", "scipy", "matplotlib", "rerun", "pyarrow", "tqdm")


def loaded_in_fresh_python(code: str) -> dict:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_help_imports_no_numeric_library():
    code = (
        "import sys, json, contextlib, io\n"
        "from rotrack.analysis.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n        main(['--help'])\n    except SystemExit:\n        pass\n"
        f"print(json.dumps([m for m in {HEAVY + ('numpy', 'cv2', 'av')!r} if m in sys.modules]))\n"
    )
    assert loaded_in_fresh_python(code) == []


def test_track_reaches_decoding_without_pandas_scipy_matplotlib_rerun(tmp_path):
    video = tmp_path / "v.mp4"
    A.render_video(video, [0.0, 1.0, 2.0], spec=SMALL, fps=30.0)
    code = (
        "import sys, json\n"
        "import rotrack.tracker.video as V\n"
        "def first_frame(self):\n"
        f"    print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))\n"
        "    raise SystemExit(0)\n"
        "V.VideoReader.__iter__ = first_frame\n"
        "from rotrack.analysis.cli import main\n"
        f"main(['track', {str(video)!r}, '--out', {str(tmp_path / 'o')!r}, '-q'])\n"
    )
    assert loaded_in_fresh_python(code) == []
