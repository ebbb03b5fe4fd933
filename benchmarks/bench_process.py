"""Cost of `rotrack process` against `rotrack track` on the same 20 s 1080p experiment.

Run:  python benchmarks/bench_process.py [--work DIR]

Generates a 1080p experiment (analysis.simulate) of about 20 s of video with
its pressure and 125 Hz F/T logs, then times, alternating, three runs each
of ``track_video`` (what ``rotrack track`` does) and ``process_experiment``
(what ``rotrack process`` does: tracking, logs, sync, events, model and the
rerun recording), in this process, and prints the medians and their ratio.
It also checks the events against the generated truth.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rotrack.analysis.pipeline import process_experiment, tracker_params  # noqa: E402
from rotrack.analysis.manifest import load_experiment  # noqa: E402
from rotrack.analysis.simulate import ExperimentSpec, simulate_experiment  # noqa: E402
from rotrack.tracker import artificial as A  # noqa: E402
from rotrack.tracker.track import track_video  # noqa: E402

SPEC = ExperimentSpec(
    name="bench-1080p",
    scene=A.SceneSpec(width=1920, height=1080, object_radius_px=240.0, marker_offsets_px=(0.0, 105.0, 188.0),
                      marker_radius_px=10.5),
    pressures_bar=(0.30, 0.40, 0.46, 0.52, 0.56, 0.60, 0.64),
    plateau_s=3.8,
    seed=5,
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--work", type=Path, default=None)
    args = ap.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="rotrack-bench-process-"))
    exp_dir = work / "exp"
    truth = simulate_experiment(exp_dir, SPEC)
    exp = load_experiment(exp_dir)
    dur = float(truth.theta["time_s"].iloc[-1])
    print(f"experiment: {truth.n_frames} frames, {dur:.1f} s of 1920x1080 H.264 video")
    tr, pr = [], []
    for _ in range(3):
        t = time.perf_counter()
        track_video(exp.video, tracker_params(exp))
        tr.append(time.perf_counter() - t)
        t = time.perf_counter()
        res = process_experiment(exp_dir, out_dir=work / "out")
        pr.append(time.perf_counter() - t)
    t_tr, t_pr = statistics.median(tr), statistics.median(pr)
    print(f"track_video:        {t_tr:.2f} s  ({truth.n_frames / t_tr:.0f} frames/s)  runs {[round(x, 2) for x in tr]}")
    print(f"process_experiment: {t_pr:.2f} s  ({truth.n_frames / t_pr:.0f} frames/s)  runs {[round(x, 2) for x in pr]}")
    print(f"ratio process / track: {t_pr / t_tr:.2f}")
    e = res.events
    print(f"onset frame {e.onset and e.onset.frame} (truth {truth.onset_frame}); "
          f"flip-out frame {e.flipout and e.flipout.frame} (truth {truth.flipout_frame}), "
          f"theta on it {e.flipout and round(e.flipout.theta_deg, 2)} (truth {truth.flipout_theta_deg and round(truth.flipout_theta_deg, 2)}), "
          f"theta at the slip {e.flipout and e.flipout.theta_at_slip_deg and round(e.flipout.theta_at_slip_deg, 2)}")
    truth_rest = {round(p["pressure_bar"], 2): p["theta_settled_deg"] for p in truth.plateaus if p["in_video"]}
    for r in e.rest_angles:
        k = round(r.pressure_bar, 2)
        if k in truth_rest:
            print(f"  rest angle at {k:.2f} bar: {r.theta_deg:.3f} deg (truth {truth_rest[k]:.3f})")


if __name__ == "__main__":
    main()
