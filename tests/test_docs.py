"""Every command and snippet shown in README.md and docs/ runs (the doc-example test).

For each document, its fenced blocks are taken in order and run in a fresh
folder prepared for that document (:data:`SETUP`: the files its examples
name, made by rotrack's own generators; ``videos/`` links to the bundled
sample):

* ``python`` blocks are executed, in one namespace per document;
* command lines (``rotrack …``, ``python …``, ``rerun rrd …``, ``$ …``) in any
  other block are run — ``rotrack`` as ``python -m rotrack`` of this source
  tree — and must exit 0; after a ``$ `` line, the following lines are its
  expected output and must appear in what it prints;
* a command line with placeholders (``VIDEO``, ``[--opt …]``, ``A|B``, ``…``)
  is a synopsis: its command and every ``--option`` must exist in
  ``rotrack COMMAND --help``'s parser (the README's command table too);
* a ``toml`` block right after a sentence naming ```X.toml``` is written as
  that file first.

What is not run is listed in :data:`NOT_RUN` with the reason, and an entry
that no longer matches a block fails (the list cannot go stale).  Lines that
open a viewer (``rerun FILE``, ``rerun --serve-web``) and ``pip install``
are not run (the web viewer is tested in test_webviewer.py; ``pip`` lines
are checked to name extras that pyproject.toml declares).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))

#: blocks marked so run only with ROTRACK_DOCS_SLOW=1 (too slow for every CI run)
SLOW = "slow: run with ROTRACK_DOCS_SLOW=1; "
#: (document, start of the block's first line) -> why it is not run here
NOT_RUN = {
    ("camera-plane.md", "rotrack calibrate camera board.mp4"):
        "needs checkerboard footage (board.mp4, shots/); tests/test_camera.py renders boards and runs calibrate camera",
    ("camera-plane.md", "from rotrack.calibration.camera import"):
        "needs checkerboard footage; covered by tests/test_camera.py",
    ("camera-plane.md", "from rotrack.calibration.plane import"):
        "needs measured image points (image_xy, plane_mm); covered by tests/test_plane.py",
    ("camera-plane.md", "python -m pytest tests/test_camera.py"): "runs part of this test suite",
    ("batch.md", "python - <<'EOF'"): "a 4-experiment speed measurement (minutes); docs/benchmarks.md keeps its figures",
    ("simulate.md", "from rotrack.analysis.simulate import ExperimentSpec, simulate_experiment"):
        SLOW + "generates and processes a 1280x720 60 fps experiment (~80 s here); tests/test_simulate.py covers it",
    ("simulate.md", "rotrack simulate exp20 --vary --seed 20"): SLOW + "the same experiment from the CLI",
    ("artificial.md", "import numpy as np"): SLOW + "renders 300 frames of 1280x720 (~20 s); tests/test_artificial.py",
    ("artificial.md", "spec = A.SceneSpec(lookalikes="): SLOW + "renders 300 frames of 1280x720 again",
    ("artificial.md", "spec = A.SceneSpec()"): SLOW + "200 frames of render_frame (a speed example; needs the first block)",
    ("README.md", "pip install . && rotrack demo"):
        "pip install is not run (the lines' extras are checked); `rotrack demo` is run by recording.md's example",
}

#: a command line: what a reader would type
_COMMAND = re.compile(r"^(\$ )?(rotrack|python|rerun|pip)\b")
#: placeholders make a line a synopsis
_PLACEHOLDER = re.compile(r"\[|…|\.\.\.|\b[A-Z][A-Z_]{2,}\b|\|")


@dataclass
class Block:
    doc: str
    lang: str
    body: str
    line: int
    before: str  # the text between the previous block and this one


def blocks(path: Path) -> list[Block]:
    text = path.read_text(encoding="utf-8")
    out, last = [], 0
    for m in re.finditer(r"^```([\w+-]*)[^\n]*\n(.*?)^```", text, re.S | re.M):
        out.append(Block(path.name, m.group(1), m.group(2), text[: m.start()].count("\n") + 1, text[last: m.start()]))
        last = m.end()
    return out


def _first_line(b: Block) -> str:
    return next((ln.strip() for ln in b.body.splitlines() if ln.strip()), "")


def _not_run(b: Block) -> str | None:
    first = _first_line(b)
    for (doc, start), why in NOT_RUN.items():
        if doc == b.doc and first.startswith(start):
            if why.startswith(SLOW) and os.environ.get("ROTRACK_DOCS_SLOW") == "1":
                return None
            return why
    return None


# --------------------------------------------------------------------------- synopsis checks

def _parser_options() -> dict[str, set[str]]:
    """Command path ("track", "calibrate colour") -> its option strings."""
    import argparse

    from rotrack.analysis.cli import build_parser

    out: dict[str, set[str]] = {}

    def walk(p: argparse.ArgumentParser, prefix: str) -> None:
        opts = {s for a in p._actions for s in a.option_strings}  # noqa: SLF001 - argparse has no public walk
        out[prefix] = opts
        for a in p._actions:  # noqa: SLF001
            if isinstance(a, argparse._SubParsersAction):  # noqa: SLF001
                for name, sp in a.choices.items():
                    walk(sp, f"{prefix} {name}".strip())

    walk(build_parser(), "")
    return out


def check_synopsis(line: str, where: str) -> None:
    opts = _parser_options()
    words = line.split("#")[0].split()
    assert words and words[0] == "rotrack", where
    cmd = ""
    for w in words[1:]:
        if f"{cmd} {w}".strip() in opts:
            cmd = f"{cmd} {w}".strip()
        else:
            break
    assert cmd, f"{where}: {line!r} names no rotrack command"
    for opt in re.findall(r"(?<![\w-])(--?[a-zA-Z][\w-]*)", line.split("#")[0]):
        assert opt in opts[cmd] or opt in opts[""], f"{where}: rotrack {cmd} has no option {opt} ({line!r})"


def test_readme_command_table_names_real_options():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| `(rotrack [^`]+)` \|", text, re.M)
    assert len(rows) >= 15
    for r in rows:
        check_synopsis(r.replace("\\|", "|"), "README.md table")


def test_pip_lines_name_declared_extras():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for path in DOCS:
        for b in blocks(path):
            for m in re.finditer(r"pip install '?\.\[([\w,]+)\]'?", b.body):
                for e in m.group(1).split(","):
                    assert e in extras, f"{path.name}:{b.line}: extra [{e}] not in pyproject.toml"


def test_not_run_list_matches_blocks():
    found = {(b.doc, start) for path in DOCS for b in blocks(path)
             for (doc, start) in NOT_RUN if doc == b.doc and _first_line(b).startswith(start)}
    assert found == set(NOT_RUN), f"stale NOT_RUN entries: {set(NOT_RUN) - found}"


# --------------------------------------------------------------------------- setups

def _small_experiment(folder: Path, seed: int = 3) -> None:
    from rotrack.analysis.simulate import ExperimentSpec, simulate_experiment
    from rotrack.tracker import artificial as A

    scene = A.SceneSpec(width=320, height=240, object_radius_px=60.0, marker_offsets_px=(0.0, 25.0, 46.0),
                        marker_radius_px=4.0)
    simulate_experiment(folder, ExperimentSpec(name=folder.name, scene=scene, pressures_bar=(0.40, 0.52, 0.60),
                                               plateau_s=1.2, video_start_s=0.8, seed=seed, after_slip_s=0.4))


def _setup_stiffness(d: Path) -> None:
    from rotrack.calibration.simlogs import simulate_stiffness_logs

    simulate_stiffness_logs(d)


def _setup_friction(d: Path) -> None:
    from rotrack.calibration.simlogs import simulate_friction_logs

    simulate_friction_logs(d)


def _setup_batch(d: Path) -> None:
    for k, name in enumerate(("exp_a", "exp_b")):
        _small_experiment(d / "campaign" / name, seed=3 + k)


def _setup_template(d: Path) -> None:
    from rotrack.tracker import artificial as A

    A.render_video(d / "video.mp4", A.smooth_step_theta(40, steps=[(0.3, 15.0)]), spec=A.SceneSpec(), seed=2)


SETUP = {"stiffness.md": _setup_stiffness, "friction.md": _setup_friction, "batch.md": _setup_batch,
         "template-tracking.md": _setup_template}


# --------------------------------------------------------------------------- running

def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env["MPLBACKEND"] = "Agg"
    return env


def run_command(line: str, cwd: Path, where: str) -> str:
    parts = shlex.split(line, comments=True)
    if not parts:
        return ""
    if parts[0] == "rotrack":
        parts = [sys.executable, "-m", "rotrack", *parts[1:]]
    elif parts[0] == "python":
        parts = [sys.executable, *parts[1:]]
    proc = subprocess.run(parts, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"{where}: {line!r} exited {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}"
    return proc.stdout


def _commands(b: Block) -> list[tuple[str, list[str]]]:
    """(command, expected output lines) of a non-Python block."""
    out: list[tuple[str, list[str]]] = []
    lines = b.body.splitlines()
    k = 0
    while k < len(lines):
        ln = lines[k].strip()
        k += 1
        if not _COMMAND.match(ln):
            continue
        dollar = ln.startswith("$ ")
        cmd = ln[2:] if dollar else ln
        expected = []
        if dollar:
            while k < len(lines) and lines[k].strip() and not lines[k].startswith("$ "):
                expected.append(lines[k].rstrip())
                k += 1
        out.append((cmd, expected))
    return out


def _is_viewer(cmd: str) -> bool:
    w = cmd.split()
    return w[0] == "rerun" and (len(w) < 2 or w[1] != "rrd")


@pytest.mark.parametrize("path", DOCS, ids=[p.name for p in DOCS])
def test_doc_examples_run(path, tmp_path, monkeypatch):
    bl = blocks(path)
    if not any(b.lang == "python" or (_COMMAND.search(b.body) and b.lang != "toml") for b in bl):
        pytest.skip(f"{path.name} shows no command or snippet")
    (tmp_path / "videos").symlink_to(ROOT / "videos", target_is_directory=True)
    if path.name in SETUP:
        SETUP[path.name](tmp_path)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict = {"__name__": "__doc_example__"}
    for b in bl:  # the files the document shows (calibration.toml …) exist before its commands run
        named = re.findall(r"`([\w.-]+\.toml)`", b.before)
        if b.lang == "toml" and named:
            (tmp_path / named[-1]).write_text(b.body, encoding="utf-8")
    ran = 0
    for b in bl:
        where = f"{path.name}:{b.line}"
        if _not_run(b) or b.lang == "toml":
            continue
        if b.lang == "python":
            try:
                exec(compile(b.body, where, "exec"), namespace)  # noqa: S102 - the doc's own example
            except Exception as exc:  # noqa: BLE001
                pytest.fail(f"{where}: the python example raises {type(exc).__name__}: {exc}")
            ran += 1
            continue
        for cmd, expected in _commands(b):
            if cmd.startswith("pip ") or " -m pytest" in cmd or _is_viewer(cmd):
                continue
            syn = _PLACEHOLDER.search(cmd.split("#")[0]) or "<<" in cmd
            if syn:
                if cmd.startswith("rotrack"):
                    check_synopsis(cmd, where)
                    ran += 1
                continue
            out = run_command(cmd, tmp_path, where)
            for e in expected:
                assert e.strip() in out, f"{where}: {cmd!r} did not print {e.strip()!r}; it printed:\n{out}"
            ran += 1
    assert ran or all(_not_run(b) for b in bl if b.lang == "python" or _commands(b)), f"{path.name}: nothing ran"
