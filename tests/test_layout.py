"""The package's shape: one ``rotrack`` namespace, layers importing one way.

Checked on the source of every module (AST, nothing imported), so a new
module is covered the day it is added:

- the wheel holds only ``rotrack/...`` (no generic top-level names);
- a lab folder with its own ``calibration.py`` and ``analysis/`` does not
  shadow rotrack;
- imports flow one way: foundation (``rotrack/*.py``) <- calibration <-
  tracker <- analysis; never upwards;
- rerun is imported only by the viewer module, matplotlib only by the
  figures module;
- no ``_private`` name is imported from another module.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: layer folder -> rank (higher may import lower, never the reverse)
LAYERS = {"rotrack": 0, "calibration": 1, "tracker": 2, "analysis": 3}
#: the one module allowed to import each heavy/viewer library
ONLY_IMPORTER = {"rerun": "rotrack.analysis.viewer", "matplotlib": "rotrack.analysis.figures"}
#: entry points sit above every layer (``python -m rotrack`` calls the CLI)
ENTRY_POINTS = {"rotrack.__main__"}

#: Violations being removed by the open namespace issue (#11): each entry is
#: "module -> what it takes".  The list only shrinks; it must be empty when #11 closes.
KNOWN_VIOLATIONS: set[str] = set()


def _modules() -> dict[str, Path]:
    """Every module of the package: dotted name -> source file."""
    out = {}
    for folder in LAYERS:
        pkg = "rotrack" if folder == "rotrack" else f"rotrack.{folder}"
        for path in sorted((ROOT / folder).glob("*.py")):
            name = pkg if path.stem == "__init__" else f"{pkg}.{path.stem}"
            out[name] = path
    return out


def _imports(path: Path, module: str) -> list[tuple[str, list[str], int]]:
    """(imported module, names taken from it, line) for every import in the file, relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    pkg = module if path.stem == "__init__" else module.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                found.append((a.name, [], node.lineno))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            found.append((base, [a.name for a in node.names], node.lineno))
    return found


def _rank(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "rotrack":
        return None
    if len(parts) >= 2 and parts[1] in LAYERS and parts[1] != "rotrack":
        return LAYERS[parts[1]]
    return 0


def test_every_module_imports_only_its_own_layer_or_below():
    bad = []
    for mod, path in _modules().items():
        if mod in ENTRY_POINTS:
            continue
        me = _rank(mod)
        for target, _, line in _imports(path, mod):
            r = _rank(target)
            if r is not None and r > me:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {mod} imports {target} (upward)")
    assert not bad, "\n".join(bad)


def test_old_top_level_names_are_not_imported():
    bad = []
    for mod, path in _modules().items():
        for target, _, line in _imports(path, mod):
            if target.split(".")[0] in ("tracker", "calibration", "analysis"):
                bad.append(f"{path.relative_to(ROOT)}:{line}: imports {target} (expected rotrack.{target})")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("lib", sorted(ONLY_IMPORTER))
def test_viewer_and_plot_libraries_have_one_importer(lib):
    bad = []
    for mod, path in _modules().items():
        if mod == ONLY_IMPORTER[lib]:
            continue
        for target, _, line in _imports(path, mod):
            if target.split(".")[0] == lib and f"{mod} -> {lib}" not in KNOWN_VIOLATIONS:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {mod} imports {target}")
    assert not bad, f"only {ONLY_IMPORTER[lib]} may import {lib}:\n" + "\n".join(bad)


def test_no_private_name_crosses_a_module_border():
    bad = []
    for mod, path in _modules().items():
        for target, names, line in _imports(path, mod):
            if not target.startswith("rotrack") or target == mod:
                continue
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            if private and f"{mod} -> {target}" not in KNOWN_VIOLATIONS:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {mod} takes {private} from {target}")
    assert not bad, "\n".join(bad)


def _build_wheel(tmp_path: Path) -> Path:
    src = tmp_path / "src"
    for name in ("pyproject.toml", "README.md", *LAYERS):
        p = ROOT / name
        if p.is_dir():
            shutil.copytree(p, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            src.mkdir(exist_ok=True)
            shutil.copy2(p, src / name)
    out = tmp_path / "wheel"
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(src), "--no-deps", "--no-build-isolation", "-q", "-w", str(out)],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    (whl,) = out.glob("rotrack-*.whl")
    return whl


def test_wheel_holds_only_the_rotrack_namespace(tmp_path):
    whl = _build_wheel(tmp_path)
    names = zipfile.ZipFile(whl).namelist()
    top = {n.split("/")[0] for n in names}
    assert top == {"rotrack", f"{whl.name.split('-')[0]}-{whl.name.split('-')[1]}.dist-info"}
    for sub in ("tracker", "calibration", "analysis"):
        assert f"rotrack/{sub}/__init__.py" in names
    assert "rotrack/tracker/track.py" in names and "rotrack/model.py" in names


def test_a_lab_folder_with_its_own_calibration_and_analysis_does_not_shadow_rotrack(tmp_path):
    lab = tmp_path / "lab"
    (lab / "analysis").mkdir(parents=True)
    (lab / "analysis" / "__init__.py").write_text("raise ImportError('the lab analysis package was imported')\n")
    (lab / "calibration.py").write_text("raise ImportError('the lab calibration.py was imported')\n")
    (lab / "tracker.py").write_text("raise ImportError('the lab tracker.py was imported')\n")
    (lab / "videos").symlink_to(ROOT / "videos")
    env = dict(os.environ, PYTHONPATH=str(ROOT))  # rotrack from this tree, the lab's names first on sys.path
    r = subprocess.run(
        [sys.executable, "-c", "import sys; from rotrack.analysis.cli import main; sys.exit(main(sys.argv[1:]))",
         "demo", "--out", str(tmp_path / "out"), "--no-recording", "--quiet"],
        cwd=lab, capture_output=True, text=True, env=env, timeout=300,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "out" / "events.json").is_file()


def test_import_rotrack_is_light_and_gives_the_api():
    code = (
        "import sys, rotrack; heavy = [m for m in ('pandas', 'scipy', 'cv2', 'rerun', 'matplotlib') if m in sys.modules]; "
        "print(rotrack.__version__, heavy, callable(rotrack.track_video), callable(rotrack.process_experiment))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    version, rest = r.stdout.split(" ", 1)
    assert version.count(".") == 2
    assert rest.startswith("[] True True"), r.stdout
