"""The table of issue 10's cases: each run as a lab would, against a rotrack source tree.

    python benchmarks/robust_table.py                 # this tree
    python benchmarks/robust_table.py --tree OLD_TREE # e.g. an older checkout, for the before/after table

Every case runs ``python -m rotrack ...`` in a fresh copy of a small
generated experiment (cwd = the tree, so the tree's rotrack runs) and
reports: exit status, the last stderr line (shortened), whether stderr had
a traceback, more than one line or a numpy warning, and whether any input
file changed (sha256).  Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def _digest(folder: Path, skip=("results", "out", "campaign")) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.relative_to(folder).parts[0] not in skip}


def _edit(path: Path, old: str, new: str) -> None:
    path.write_text(path.read_text().replace(old, new, 1))


def _line(path: Path, k: int, fn) -> None:
    lines = path.read_text().split("\n")
    lines[k] = fn(lines[k])
    path.write_text("\n".join(lines))


def _ms(e: Path) -> None:
    import pandas as pd

    ft = pd.read_csv(e / "ft.csv")
    ft["time"] = ft["time"] * 1000
    ft.to_csv(e / "ft.csv", index=False, float_format="%.5f")


def _cut(e: Path) -> None:
    ft = e / "ft.csv"
    lines = ft.read_text().split("\n")
    ft.write_text("\n".join(lines[: len(lines) // 3]) + "\n")


def _trunc(e: Path) -> None:
    v = e / "video.mp4"
    d = v.read_bytes()
    v.write_bytes(d[: int(len(d) * 0.8)])


def _rename_ft_synced(e: Path) -> None:
    (e / "ft.csv").rename(e / "synced.csv")
    _edit(e / "experiment.toml", '"ft.csv"', '"synced.csv"')


POINTS = "image_x_px,image_y_px,plane_x_mm,plane_y_mm\n100,100,0,0\n300,110,40,0\n310,200,40,30\n90,190,0,30\n"

#: (id, what, setup(e, tmp), argv with {e} = experiment, {t} = scratch folder)
CASES = [
    ("over-1", "process EXP --out EXP, F/T log named synced.csv", lambda e, t: _rename_ft_synced(e),
     "process {e} --out {e}"),
    ("over-2", "manifest named events.json, --out its folder", lambda e, t: (e / "experiment.toml").rename(e / "events.json"),
     "process {e}/events.json --out {e}"),
    ("over-3", "batch ROOT --out ROOT (ROOT/<name> is the experiment)", lambda e, t: _rename_ft_synced(e),
     "batch {t} --out {t}"),
    ("over-4", "track --out DIR, DIR/theta.csv a symlink to the video",
     lambda e, t: ((t / "out").mkdir(), (t / "out" / "theta.csv").symlink_to(e / "video.mp4")), "track {e}/video.mp4 --out {t}/out"),
    ("over-5", "calibrate plane --points P --out P", lambda e, t: (t / "known.csv").write_text(POINTS),
     "calibrate plane --points {t}/known.csv --out {t}/known.csv"),
    ("set-1", "process --no-recording after a run with recording", None, "process {e} && process {e} --no-recording"),
    ("set-2", "two runs into one folder at once", None, "process {e} & process {e}"),
    ("tb-1", "track --dots 0", None, "track {e}/video.mp4 --out {t}/o --dots 0"),
    ("tb-2", "track --dots 1", None, "track {e}/video.mp4 --out {t}/o --dots 1"),
    ("tb-3", "track --dots -3", None, "track {e}/video.mp4 --out {t}/o --dots -3"),
    ("tb-4", "track --max-gap -1", None, "track {e}/video.mp4 --out {t}/o --max-gap -1"),
    ("tb-5", "track --roi inf,0,10,10", None, "track {e}/video.mp4 --out {t}/o --roi inf,0,10,10"),
    ("tb-6", "track --seed ''", None, "track {e}/video.mp4 --out {t}/o --seed ''"),
    ("tb-7", "simulate --seed -1", None, "simulate {t}/s --seed -1"),
    ("tb-8", "export-trk on a missing file", None, "export-trk {t}/nope.csv --video {e}/video.mp4 --out {t}/x"),
    ("tb-9", "export-trk on a binary file (the video)", None, "export-trk {e}/video.mp4 --video {e}/video.mp4 --out {t}/x"),
    ("tb-10", "[markers] dots = 1", lambda e, t: _edit(e / "experiment.toml", "[markers]\n", "[markers]\ndots = 1\n"),
     "process {e}"),
    ("tb-11", "a stray \" in an F/T cell", lambda e, t: _line(e / "ft.csv", 9, lambda s: s.replace(",", ',"', 1)),
     "process {e}"),
    ("tb-12", "a stray \" in a pressure cell", lambda e, t: _line(e / "pressure.csv", 9, lambda s: s.replace(";", ';"', 1)),
     "process {e}"),
    ("tb-13", "--out a file", lambda e, t: (t / "afile").write_text("x"), "track {e}/video.mp4 --out {t}/afile"),
    ("tb-14", "--out below a file", lambda e, t: (t / "afile").write_text("x"), "track {e}/video.mp4 --out {t}/afile/sub"),
    ("tb-15", "--out in an unwritable root (/sys)", None, "track {e}/video.mp4 --out /sys/rotrack-x"),
    ("tb-16", "--out in a root that cannot be made (/proc)", None, "track {e}/video.mp4 --out /proc/rotrack-x/o"),
    ("tb-17", "--out name component of 300 bytes", None, "track {e}/video.mp4 --out {t}/" + "a" * 300),
    ("tb-18", "calibrate plane --points known.csv", lambda e, t: (t / "known.csv").write_text(POINTS),
     "calibrate plane --points {t}/known.csv --out {t}/plane.json"),
    ("tb-19", "TrackParams(colour='red')", None, "PY from rotrack.tracker.track import TrackParams; TrackParams(colour='red')"),
    ("b-1", "batch: one experiment's results is a file", lambda e, t: (e / "results").write_text("x"), "batch {t}"),
    ("b-2", "batch ROOT --out FILE", lambda e, t: (t / "afile").write_text("x"), "batch {t} --out {t}/afile"),
    ("b-3", "batch emptydir", lambda e, t: (t / "empty").mkdir(), "batch {t}/empty"),
    ("b-4", "batch path/experiment.toml: campaign path printed", None, "batch {e}/experiment.toml"),
    ("b-5", "batch rerun after a truncated video", lambda e, t: _trunc(e), "batch {t} && batch {t}"),
    ("w-1", "F/T log times in ms, no time_scale", lambda e, t: _ms(e), "process {e}"),
    ("w-2", "F/T log covers a third of the log's span", lambda e, t: _cut(e), "process {e}"),
    ("w-3", "[object] radius_mm = 1e308", lambda e, t: _edit(e / "experiment.toml", "radius_mm = 30.0", "radius_mm = 1e308"),
     "process {e}"),
    ("w-4", "a force of 1e300 N", lambda e, t: _line(e / "ft.csv", 9, lambda s: ",".join(s.split(",")[:2] + ["1e300"] + s.split(",")[3:])),
     "process {e}"),
    ("w-5", "a pressure of -5 bar", lambda e, t: _line(e / "pressure.csv", 9, lambda s: s.split(";")[0] + ";-5"),
     "process {e}"),
    ("w-6", "a value with \\r\\n in the manifest", lambda e, t: _edit(e / "experiment.toml", 'colour = "red"', 'colour = "re\\r\\nd"'),
     "process {e}"),
    ("w-7", "video_start = a TOML date", lambda e, t: _edit(e / "experiment.toml", "video_start = 1.0", "video_start = 1979-05-27"),
     "process {e}"),
    ("w-8", "model --radius-mm inf", None, "model --k-n 0.5 --k-t 0.16 --mu 0.6 --radius-mm inf"),
]


#: what to look at after a case, beside exit status and stderr
POST = {
    "set-1": lambda e, t: "old recording.rrd left beside the new results: "
    + ("YES" if (e / "results" / "recording.rrd").exists() else "no"),
    "set-2": lambda e, t: "results: " + ", ".join(sorted(p.name for p in (e / "results").iterdir())),
    "over-4": lambda e, t: "out/theta.csv is " + ("still the symlink" if (t / "out" / "theta.csv").is_symlink()
                                                  else "a file now" if (t / "out" / "theta.csv").exists() else "absent"),
    "tb-6": lambda e, t: "tracker used: " + ("dots (the seed was ignored)" if (t / "o" / "theta.csv").exists() else "none"),
    "tb-18": lambda e, t: "plane.json written: " + ("yes" if (t / "plane.json").exists() else "no"),
}


def _experiment(folder: Path) -> None:
    sys.path.insert(0, str(HERE))
    from dataclasses import replace

    from rotrack.analysis.simulate import ExperimentSpec, simulate_experiment
    from rotrack.tracker import artificial as A

    scene = A.SceneSpec(width=320, height=240, object_radius_px=60.0, marker_offsets_px=(0.0, 24.0, 44.0),
                        marker_radius_px=4.0)
    spec = ExperimentSpec(scene=scene, pressures_bar=(0.40, 0.52, 0.64), plateau_s=1.5, ramp_s=0.2,
                          video_start_s=1.0, after_slip_s=0.3, name="tiny")
    simulate_experiment(folder, replace(spec))


def _run(tree: Path, cmd: str, e: Path, t: Path) -> tuple[int, str, str]:
    """Run a case: ``PY code`` in Python, else rotrack commands joined by ``&&`` (in turn) or ``&`` (at once)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    if cmd.startswith("PY "):
        r = subprocess.run([sys.executable, "-c", cmd[3:]], cwd=tree, env=env, capture_output=True, text=True)
        return r.returncode, r.stdout, r.stderr
    parts = re.split(r"\s*(&&|&)\s*", cmd.format(e=e, t=t))
    shell = ""
    for k, part in enumerate(parts):
        if part in ("&&", "&"):
            shell += f" {part} "
        else:
            quiet = " -q" if part.split()[0] in ("track", "process", "demo", "batch") else ""
            shell += f"({sys.executable} -m rotrack {part}{quiet}; echo \"exit[{k // 2}]=$?\" >&2)"
    r = subprocess.run(["bash", "-c", shell + "; wait"], cwd=tree, env=env, capture_output=True, text=True)
    codes = re.findall(r"exit\[\d+\]=(\d+)", r.stderr)
    err = re.sub(r"exit\[\d+\]=\d+\n?", "", r.stderr)
    code = int(codes[-1]) if len(codes) == 1 else "/".join(codes)
    return code, r.stdout, err


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tree", default=str(HERE), help="rotrack source tree to run (default: this one)")
    ap.add_argument("--only", nargs="*", help="case ids")
    a = ap.parse_args()
    tree = Path(a.tree).resolve()
    with tempfile.TemporaryDirectory(prefix="rotrack-cases-") as tmp:
        src = Path(tmp) / "src"
        _experiment(src)
        print("| case | what | exit | stderr (last line, shortened) | traceback / >1 line / warning | inputs changed | "
              "seen after |")
        print("| --- | --- | --- | --- | --- | --- | --- |")
        for cid, what, setup, cmd in CASES:
            if a.only and cid not in a.only:
                continue
            t = Path(tmp) / cid
            t.mkdir()
            e = t / "tiny"
            shutil.copytree(src, e)
            if setup is not None:
                setup(e, t)
            before = _digest(t)
            code, out, err = _run(tree, cmd, e, t)
            after = _digest(t)
            changed = sorted(k for k in before if before[k] != after.get(k))
            lines = [ln for ln in err.splitlines() if ln.strip() and "%|" not in ln]
            last = (lines[-1] if lines else "").replace(str(t), "T").replace("|", "\\|")
            if cid == "b-4":
                path = next((ln.split(" in ", 1)[1].split(";")[0] for ln in out.splitlines()
                             if ln.startswith("campaign summary")), "")
                last = f"printed {path.replace(str(t), 'T')}: {'exists' if Path(path).exists() else 'DOES NOT EXIST'}"
            if cid in ("b-1", "b-5", "set-1", "set-2", "w-1", "w-2") and out:
                rows = [ln for ln in out.splitlines() if ln.startswith("tiny ")]
                if rows:
                    last = (rows[-1][:150] + " / " + last).replace(str(t), "T").replace("|", "\\|")
            flags = ", ".join(f for f, on in (("traceback", "Traceback" in err), (">1 line", len(lines) > 1 and code == 2),
                                              ("numpy warning", "RuntimeWarning" in err)) if on) or "–"
            seen = POST[cid](e, t).replace(str(t), "T") if cid in POST else ""
            print(f"| {cid} | {what} | {code} | {last[:160]} | {flags} | {', '.join(changed) or 'no'} | {seen} |")


if __name__ == "__main__":
    main()
