"""Size breakdown of an experiment's recording.rrd: what each entity and the blueprint cost on disk.

    python benchmarks/rrd_size.py [EXPERIMENT_DIR]      # default: videos/sample

Processes the experiment into a temporary folder, then prints the .rrd size,
the embedded video, the rest ("beyond the video") against the raw log CSVs
(issue 12's target: beyond <= 1.5 x logs), and per entity the bytes the file
loses when that entity is dropped (``rerun rrd filter --drop-entity``), and
the blueprint's size (the same recording written without it).  Sizes are
exact; no timing is involved.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv: list[str]) -> int:
    import rerun.chunk as rc

    from rotrack.analysis.manifest import load_experiment
    from rotrack.analysis.pipeline import process_experiment

    exp_dir = Path(argv[0]) if argv else ROOT / "videos" / "sample"
    exp = load_experiment(exp_dir)
    logs = [p for p in ((exp.pressure and exp.pressure.path), (exp.force and exp.force.path)) if p]
    log_bytes = sum(Path(p).stat().st_size for p in logs)
    with tempfile.TemporaryDirectory() as tmp:
        res = process_experiment(exp_dir, out_dir=tmp)
        rrd = res.recording
        total = rrd.stat().st_size
        video = Path(exp.video).stat().st_size
        beyond = total - video
        print(f"experiment {exp.name}: {rrd.name} {total:,} B; embedded video {video:,} B; beyond the video "
              f"{beyond:,} B = {beyond / log_bytes:.2f} x the raw logs ({log_bytes:,} B: "
              f"{', '.join(Path(p).name for p in logs)})")
        entities = sorted({str(ch.entity_path) for ch in rc.RrdReader(rrd).stream()})
        print(f"{'entity':32s} {'bytes on disk':>14s}")
        for e in entities:
            if e.startswith("/__"):
                continue
            out = Path(tmp) / "drop.rrd"
            subprocess.run(["rerun", "rrd", "filter", "--drop-entity", e, str(rrd), "-o", str(out)], check=True,
                           capture_output=True)
            print(f"{e:32s} {total - out.stat().st_size:>14,}")
        import rerun as rr

        import rotrack.analysis.viewer as viewer

        orig = rr.RecordingStream.save
        rr.RecordingStream.save = lambda self, path, default_blueprint=None: orig(self, path)  # no blueprint
        try:
            res2 = process_experiment(exp_dir, out_dir=Path(tmp) / "nobp", recording=True)
        finally:
            rr.RecordingStream.save = orig
        print(f"{'(blueprint)':32s} {total - res2.recording.stat().st_size:>14,}")
        del viewer
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
