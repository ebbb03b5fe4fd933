"""Tracker benchmarks: throughput against a bare decode loop, peak memory, accuracy.

Run:  python benchmarks/bench_tracker.py [--quick] [--work DIR]

Prints three tables (and writes them as JSON to WORK/results.json):

1. throughput on a generated 1080p H.264 file: frames/s of a bare
   ``cv2.VideoCapture`` read loop, of ``tracker.track.track_video`` and of the
   ``rotrack track`` command (a subprocess, start-up included), and the
   ratios; runs alternate and the median of 3 is reported;
2. peak memory (max RSS of a ``rotrack track`` subprocess) on the same scene
   at two lengths;
3. θ error against the known θ(t) for several generated scenes (RMSE, max,
   tracked fraction, on frames before any flip-out) and the real R1 footage
   when ../shared/realdata is present.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rotrack.tracker import artificial as A  # noqa: E402
from rotrack.tracker.colour import PRESETS  # noqa: E402
from rotrack.tracker.track import TrackParams, track_video  # noqa: E402

sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_decode import cv2_loop  # noqa: E402

SPEC_1080 = A.SceneSpec(width=1920, height=1080, object_radius_px=240.0, marker_offsets_px=(0.0, 105.0, 188.0),
                        marker_radius_px=10.5, fingers="red", noise_sigma=5.0)


def lab_theta(n: int, fps: float) -> np.ndarray:
    """A lab-like θ(t): still, then steps to rest angles every 2 s."""
    steps = [(2.0 + 2.0 * k, a) for k, a in enumerate([4.0, 9.0, 16.0, 24.0, 33.0, 42.0, 50.0, 57.0, 63.0])]
    return A.smooth_step_theta(n, steps=steps, fps=fps, tau_s=0.35)


def bare_loop(path: Path) -> float:
    t = time.perf_counter()
    n = cv2_loop(path)   # the limit/throughput loops live in bench_decode.py
    return n / (time.perf_counter() - t)


def in_process(path: Path) -> float:
    t = time.perf_counter()
    df, _ = track_video(path)
    return len(df) / (time.perf_counter() - t)


def cli(path: Path, out: Path) -> tuple[float, int, float]:
    """(frames/s wall, peak RSS in MiB, wall s) of `rotrack track` in a subprocess."""
    # peak RSS from /proc/self/status VmHWM (getrusage's ru_maxrss survives
    # fork+exec on Linux and would report the benchmark's own size)
    code = (
        "import sys, time; from rotrack.analysis.cli import main; t=time.perf_counter(); "
        f"rc=main(['track', {str(path)!r}, '--out', {str(out)!r}, '-q']); "
        "print('WALL', time.perf_counter()-t); "
        "hwm=[l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]; "
        "print('RSS', hwm); sys.exit(rc)"
    )
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise RuntimeError(r.stderr)
    rss = int(next(l for l in r.stdout.splitlines() if l.startswith("RSS")).split()[1]) / 1024
    n = int(next(l for l in r.stdout.splitlines() if " frames, " in l).split(": ")[1].split()[0])
    return n / wall, rss, wall


def throughput(work: Path, n: int) -> dict:
    path = work / "bench1080.mp4"
    A.render_video(path, lab_theta(n, 30.0), spec=SPEC_1080, fps=30.0, crf=24, seed=1)
    bare, track, cmd = [], [], []
    for _ in range(3):
        bare.append(bare_loop(path))
        track.append(in_process(path))
        cmd.append(cli(path, work / "out1080")[0])
    b, t, c = statistics.median(bare), statistics.median(track), statistics.median(cmd)
    return {
        "file": f"1920x1080 H.264 CRF 24, {n} frames, {path.stat().st_size / 1e6:.1f} MB",
        "bare_cv2_fps": round(b, 1),
        "track_video_fps": round(t, 1),
        "rotrack_track_cli_fps": round(c, 1),
        "ratio_track_video": round(t / b, 3),
        "ratio_cli": round(c / b, 3),
        "runs": {"bare": [round(x, 1) for x in bare], "track": [round(x, 1) for x in track], "cli": [round(x, 1) for x in cmd]},
    }


def memory(work: Path, lengths: tuple[int, int]) -> dict:
    out = {}
    for n in lengths:
        path = work / f"mem{n}.mp4"
        A.render_video(path, lab_theta(n, 30.0), spec=SPEC_1080, fps=30.0, crf=24, seed=2)
        _, rss, _ = cli(path, work / f"outmem{n}")
        out[f"{n}_frames_peak_rss_MiB"] = round(rss, 1)
    return out


def accuracy_cases(work: Path, n: int) -> list[dict]:
    fps = 30.0
    th = lab_theta(n, fps)
    rng = np.random.default_rng(7)
    vfr = np.round(np.concatenate([[0.0], np.cumsum(rng.choice([1 / 30, 1 / 60, 1 / 25], n - 1))]) * 90000) / 90000
    drift = np.column_stack([640 + np.linspace(0, 25, n), 360 + 6 * np.sin(np.linspace(0, 3, n))])
    cases = [
        ("720p red fingers, noise 5, CRF 24 (issue target)", A.SceneSpec(fingers="red"), {}),
        ("720p blue fingers, noise 5, CRF 24", A.SceneSpec(fingers="blue"), {}),
        ("720p red, dot 2 hidden 1 s by a finger", A.SceneSpec(fingers="red"), {"occlusions": [(2, n // 3, n // 3 + 30)]}),
        ("720p red, drift 25 px", A.SceneSpec(fingers="red"), {"centre_xy": drift}),
        ("720p red, variable frame rate", A.SceneSpec(fingers="red"), {"times_s": vfr}),
        ("720p red, blur 1.2 px, noise 8, CRF 28", A.SceneSpec(fingers="red", blur_sigma_px=1.2, noise_sigma=8.0), {"crf": 28}),
        ("720p red, AV1", A.SceneSpec(fingers="red"), {"codec": "av1"}),
        ("1080p red, noise 5, CRF 24", SPEC_1080, {}),
    ]
    rows = []
    for k, (name, spec, kw) in enumerate(cases):
        path = work / f"acc{k}.mp4"
        kw = dict(kw)
        crf = kw.pop("crf", 24)
        codec = kw.pop("codec", "h264")
        theta = th
        centre = kw.pop("centre_xy", None)
        truth = A.render_video(path, theta, spec=spec, fps=fps, crf=crf, codec=codec, seed=10 + k,
                               centre_xy=centre, **kw)
        df, s = track_video(path)
        ok = (df["status"] == "tracked").to_numpy()
        err = (df["theta_deg"] - truth["theta_deg"]).to_numpy()
        hidden = ~truth[[c for c in truth.columns if c.endswith("_visible")]].all(axis=1).to_numpy()
        interp = (df["status"] == "interpolated").to_numpy()
        rows.append({
            "scene": name,
            "frames": len(df),
            "rmse_deg": round(float(np.sqrt(np.mean(err[ok] ** 2))), 4),
            "max_err_deg": round(float(np.max(np.abs(err[ok]))), 4),
            "tracked_pct": round(100 * ok.mean(), 2),
            "tracked_or_hidden_interp_pct": round(100 * (ok | (interp & hidden)).mean(), 2),
        })
    return rows


def real_footage() -> dict | None:
    p = ROOT.parent / "shared" / "realdata" / "phystrack_pivot_disc" / "R1.MP4"
    if not p.exists():
        return None
    df, s = track_video(p, TrackParams(colour=PRESETS["dark"]))
    d = np.hypot(df["m0_x_px"] - df["m1_x_px"], df["m0_y_px"] - df["m1_y_px"]).dropna()
    return {
        "file": "../shared/realdata/phystrack_pivot_disc/R1.MP4 --colour dark",
        "frames": s.n_frames,
        "tracked": s.n_tracked,
        "interpolated": s.n_interpolated,
        "lost": s.n_lost,
        "turns": round((df["theta_deg"].max() - df["theta_deg"].min()) / 360, 2),
        "spacing_mean_px": round(float(d.mean()), 2),
        "spacing_std_px": round(float(d.std()), 2),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter files (a smoke run)")
    ap.add_argument("--work", type=Path, default=None, help="folder for the generated files (default: a temp dir)")
    args = ap.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="rotrack-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    n_tp, n_acc, mem = (150, 150, (100, 200)) if args.quick else (600, 600, (300, 1200))
    res = {}
    res["throughput"] = throughput(work, n_tp)
    print("\n== throughput (1080p, median of 3 alternating runs) ==")
    for k, v in res["throughput"].items():
        print(f"  {k}: {v}")
    res["memory"] = memory(work, mem)
    print("\n== peak memory of `rotrack track` (1080p) ==")
    for k, v in res["memory"].items():
        print(f"  {k}: {v}")
    res["accuracy"] = accuracy_cases(work, n_acc)
    print("\n== accuracy vs known theta(t) ==")
    print(f"  {'scene':52s} {'frames':>6s} {'RMSE':>7s} {'max':>7s} {'tracked%':>9s} {'+hidden-interp%':>15s}")
    for r in res["accuracy"]:
        print(f"  {r['scene']:52s} {r['frames']:6d} {r['rmse_deg']:7.4f} {r['max_err_deg']:7.4f} {r['tracked_pct']:9.2f} "
              f"{r['tracked_or_hidden_interp_pct']:15.2f}")
    res["real_footage"] = real_footage()
    if res["real_footage"]:
        print("\n== real footage ==")
        for k, v in res["real_footage"].items():
            print(f"  {k}: {v}")
    (work / "results.json").write_text(json.dumps(res, indent=2))
    print(f"\nresults: {work / 'results.json'}")


if __name__ == "__main__":
    main()
