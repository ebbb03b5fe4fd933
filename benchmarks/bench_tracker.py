"""Tracker benchmarks: speed against the decoder, per-frame cost, start-up, batch scaling, accuracy.

Run:  python benchmarks/bench_tracker.py [--quick] [--work DIR] [--only PART[,PART...]] [--scene TEXT]

Parts (all by default), each printed as a table and written to
``WORK/results.json``:

``speed``
    For a generated 1080p60 H.264 file (20 s), a 4K30 H.265 file (10 s) and
    the bundled 720p sample, in one run and alternating, several repeats,
    medians: PyAV's threaded decode-only loop (the limit: ``thread_type =
    "AUTO"``, iterate ``container.decode``, touch nothing), the bare
    ``cv2.VideoCapture().read()`` loop, ``track_video`` in-process, and
    ``python -m rotrack track`` as a whole process; ratios to the limit (and
    of the process to the cv2 loop); peak RSS of the process; the CPU time
    of ``track_video``'s own thread per frame (decoding runs in other
    threads: steadier than the wall ratio on a loaded machine).
``perframe``
    CPU time of ``PatternTracker.update`` per frame after decoding (thread
    time, frames decoded beforehand), 1080p 3-dot pattern, best of 5 passes.
``startup``
    Wall time of ``python -m rotrack --help`` and of ``rotrack track`` up to
    its first frame, each less a bare ``python -c pass`` (the interpreter's
    own start).
``batch``
    4 generated experiments through ``run_batch`` with 1 and 2 workers,
    decode threads shared (``cores // workers``) and not, best of 3.
``accuracy``
    θ against the known θ(t) on generated scenes (clean, blur, VFR, AV1,
    1080p, look-alikes) and the real clips (R1, carom): RMSE, max error,
    tracked / interpolated / lost shares.  ``--scene TEXT`` runs only the
    scenes whose name contains TEXT (e.g. ``--scene "in front"``, ``--scene
    real``).  The scene with a blob in front also gives the share tracked
    of the frames where the stick dot is clear of the blob (not behind it).

Figures measured on a loaded machine are relative: compare the ratios within
one run, not the absolute rates across runs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rotrack.tracker import artificial as A  # noqa: E402
from rotrack.tracker.colour import PRESETS  # noqa: E402
from rotrack.tracker.track import PatternTracker, TrackParams, track_video  # noqa: E402
from rotrack.tracker.video import VideoReader, write_video  # noqa: E402

SPEC_1080 = A.SceneSpec(width=1920, height=1080, object_radius_px=240.0, marker_offsets_px=(0.0, 105.0, 188.0),
                        marker_radius_px=10.5, fingers="red", noise_sigma=5.0)
SPEC_4K = A.SceneSpec(width=3840, height=2160, object_radius_px=480.0, marker_offsets_px=(0.0, 210.0, 376.0),
                      marker_radius_px=21.0, fingers="red", noise_sigma=5.0)
SAMPLE = ROOT / "videos" / "sample" / "video.mp4"
REAL = ROOT.parent / "shared" / "realdata"


def lab_theta(n: int, fps: float) -> np.ndarray:
    """A lab-like θ(t): still, then steps to rest angles every 2 s."""
    steps = [(2.0 + 2.0 * k, a) for k, a in enumerate([4.0, 9.0, 16.0, 24.0, 33.0, 42.0, 50.0, 57.0, 63.0])]
    return A.smooth_step_theta(n, steps=steps, fps=fps, tau_s=0.35)


# ---------------------------------------------------------------------------- loops


def pyav_decode(path: Path) -> float:
    """Wall s of PyAV's threaded decode-only loop (the limit)."""
    import av

    t = time.perf_counter()
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        s.thread_type = "AUTO"
        for _ in c.decode(s):
            pass
    return time.perf_counter() - t


def cv2_loop(path: Path) -> float:
    t = time.perf_counter()
    cap = cv2.VideoCapture(str(path))
    while cap.read()[0]:
        pass
    cap.release()
    return time.perf_counter() - t


def in_process(path: Path) -> tuple[float, float]:
    """(wall s, CPU s of this -- the tracking -- thread) of ``track_video``."""
    t, c = time.perf_counter(), time.thread_time()
    track_video(path)
    return time.perf_counter() - t, time.thread_time() - c


def as_process(path: Path, out: Path) -> tuple[float, float]:
    """(wall s, peak RSS MiB) of ``python -m rotrack track`` in a fresh interpreter."""
    t = time.perf_counter()
    r = subprocess.run(
        [sys.executable, "-c",
         "import sys, runpy; sys.argv = ['rotrack', 'track', sys.argv[1], '--out', sys.argv[2], '-q'];"
         "code = 0\ntry:\n    runpy.run_module('rotrack', run_name='__main__')\nexcept SystemExit as e:\n    code = e.code\n"
         "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]\n"
         "print('RSS', hwm, file=sys.stderr); sys.exit(code)", str(path), str(out)],
        capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t
    if r.returncode not in (0, 3):
        raise RuntimeError(r.stderr)
    rss = int(next(l for l in r.stderr.splitlines() if l.startswith("RSS")).split()[1]) / 1024
    return wall, rss


def make_files(work: Path, quick: bool) -> dict[str, Path]:
    files = {}
    n1080 = 300 if quick else 1200
    p = work / f"bench1080p60_{n1080}.mp4"
    if not p.exists():
        A.render_video(p, lab_theta(n1080, 60.0), spec=SPEC_1080, fps=60.0, crf=24, seed=1)
    files["1080p60 H.264"] = p
    n4k = 60 if quick else 300
    p = work / f"bench4k30_{n4k}.mp4"
    if not p.exists():
        _, frames = A.render_frames(lab_theta(n4k, 30.0), spec=SPEC_4K, fps=30.0, seed=3)
        write_video(p, frames, fps=30.0, codec="hevc", crf=26, preset="ultrafast")
    files["4K30 H.265"] = p
    if SAMPLE.exists():
        files["720p sample"] = SAMPLE
    return files


def speed(work: Path, quick: bool) -> dict:
    files = make_files(work, quick)
    reps = 2 if quick else 5
    res = {}
    for name, path in files.items():
        n = sum(1 for _ in VideoReader(path))
        runs = {"pyav": [], "cv2": [], "track_video": [], "process": []}
        rss, main_cpu = [], []
        for _ in range(reps):  # alternating, so a load spike hits every kind alike
            runs["pyav"].append(pyav_decode(path))
            runs["cv2"].append(cv2_loop(path))
            w, c = in_process(path)
            runs["track_video"].append(w)
            main_cpu.append(c)
            w, r = as_process(path, work / "out")
            runs["process"].append(w)
            rss.append(r)
        med = {k: statistics.median(v) for k, v in runs.items()}
        res[name] = {
            "file": f"{path.name}, {n} frames, {path.stat().st_size / 1e6:.1f} MB",
            "median_s": {k: round(v, 3) for k, v in med.items()},
            "frames_per_s": {k: round(n / v, 1) for k, v in med.items()},
            "track_video_vs_limit": round(med["pyav"] / med["track_video"], 3),
            # steadier than wall time on a loaded machine: the tracking thread's own CPU per frame
            "track_video_main_thread_us_per_frame": round(1e6 * statistics.median(main_cpu) / n, 1),
            "process_vs_limit": round(med["pyav"] / med["process"], 3),
            "process_vs_cv2": round(med["cv2"] / med["process"], 3),
            "cv2_vs_limit": round(med["pyav"] / med["cv2"], 3),
            "peak_rss_MiB": round(max(rss), 1),
            "runs_s": {k: [round(x, 3) for x in v] for k, v in runs.items()},
        }
    return res


def perframe(work: Path, quick: bool) -> dict:
    path = make_files(work, quick)["1080p60 H.264"]
    frames = []
    for fr in VideoReader(path):
        frames.append(fr)
        if len(frames) >= 120:
            break
    cv2.setNumThreads(1)
    best = []
    for _ in range(5):
        tr = PatternTracker(TrackParams(), (frames[0].width, frames[0].height), fps=60.0)
        for fr in frames[:15]:  # find and confirm the pattern
            tr.update(fr)
        t = time.thread_time_ns()
        for fr in frames[15:]:
            tr.update(fr)
        best.append((time.thread_time_ns() - t) / 1e3 / (len(frames) - 15))
    ref = []
    a = np.ones(3)
    for _ in range(5):
        t = time.thread_time_ns()
        for _ in range(100_000):
            np.add(a, a)
        ref.append((time.thread_time_ns() - t) / 1e5)
    return {"update_us_per_frame_best": round(min(best), 1), "update_us_per_frame_median": round(statistics.median(best), 1),
            "reference_np_add_ns": round(min(ref), 1),
            "frames": len(frames) - 15, "scene": "1080p, 3 dots r 10.5 px, red fingers"}


def startup(work: Path, quick: bool) -> dict:
    video = work / "startup.mp4"
    if not video.exists():
        A.render_video(video, np.zeros(3), spec=SPEC_1080, fps=30.0)
    hook = ("import sys, time; t0 = time.perf_counter()\n"
            "import rotrack.tracker.video as V\n"
            "orig = V.VideoReader.__iter__\n"
            "def first(self):\n    print('FIRST', time.perf_counter() - t0, file=sys.stderr); raise SystemExit(0)\n"
            "V.VideoReader.__iter__ = first\n"
            "from rotrack.analysis.cli import main\n"
            f"main(['track', {str(video)!r}, '--out', {str(work / 'o')!r}, '-q'])\n")

    def wall(cmd):
        t = time.perf_counter()
        subprocess.run(cmd, capture_output=True, cwd=ROOT)
        return time.perf_counter() - t

    reps = 3 if quick else 7
    bare = [wall([sys.executable, "-c", "pass"]) for _ in range(reps)]
    helps = [wall([sys.executable, "-m", "rotrack", "--help"]) for _ in range(reps)]
    first = []
    for _ in range(reps):
        r = subprocess.run([sys.executable, "-c", hook], capture_output=True, text=True, cwd=ROOT)
        first.append(float(next(l for l in r.stderr.splitlines() if l.startswith("FIRST")).split()[1]))
    b = min(bare)
    return {"python_pass_s": round(b, 3), "help_s_minus_pass": round(min(helps) - b, 3),
            "track_to_first_frame_s (after interpreter start)": round(min(first), 3)}


def batch(work: Path, quick: bool) -> dict:
    import rotrack.analysis.batch as B
    from rotrack.analysis.simulate import SAMPLE_SPEC, simulate_experiment

    root = work / "campaign"
    if not root.exists():
        for i in range(4):
            simulate_experiment(root / f"exp{i}", replace(SAMPLE_SPEC, name=f"exp{i}", seed=i))
    B.run_batch(root, workers=1, force=True)  # warm-up
    cores = os.cpu_count() or 1
    res = {"cores": cores}
    orig = B.decode_threads
    for shared in (True, False):
        B.decode_threads = orig if shared else (lambda n, cores=None: None)
        for w in (1, 2):
            walls = [B.run_batch(root, workers=w, force=True).wall_s for _ in range(2 if quick else 3)]
            res[f"workers={w}, {'threads shared' if shared else 'FFmpeg default threads'}"] = round(min(walls), 2)
    B.decode_threads = orig
    for tag in ("threads shared", "FFmpeg default threads"):
        res[f"speed-up 2 vs 1 ({tag})"] = round(res[f"workers=1, {tag}"] / res[f"workers=2, {tag}"], 2)
    return res


def _score(df, truth):
    ok = (df["status"] == "tracked").to_numpy()
    interp = (df["status"] == "interpolated").to_numpy()
    err = (df["theta_deg"] - truth["theta_deg"]).to_numpy()
    return {
        "frames": len(df),
        "rmse_deg": round(float(np.sqrt(np.mean(err[ok] ** 2))), 4) if ok.any() else None,
        "max_err_deg": round(float(np.max(np.abs(err[ok]))), 4) if ok.any() else None,
        "tracked_over_2deg": int(np.sum(np.abs(err[ok]) > 2.0)),
        "tracked_pct": round(100 * ok.mean(), 2),
        "interpolated_pct": round(100 * interp.mean(), 2),
        "lost_pct": round(100 * (1 - ok.mean() - interp.mean()), 2),
    }


def accuracy(work: Path, quick: bool, scene: str = "") -> list[dict]:
    from rotrack.tracker.foreground import ForegroundBlob, add_foreground, foreground_positions

    n, fps = (150, 30.0) if quick else (600, 30.0)
    th = lab_theta(n, fps)
    rng = np.random.default_rng(7)
    vfr = np.round(np.concatenate([[0.0], np.cumsum(rng.choice([1 / 30, 1 / 60, 1 / 25], n - 1))]) * 90000) / 90000
    drift = np.column_stack([640 + np.linspace(0, 25, n), 360 + 6 * np.sin(np.linspace(0, 3, n))])
    two = A.SceneSpec(width=640, height=480, object_radius_px=120.0, marker_offsets_px=(0.0, 80.0),
                      marker_radius_px=6.0)
    cases = [
        ("720p red fingers, noise 5, CRF 24 (issue target)", A.SceneSpec(fingers="red"), {}),
        ("720p blue fingers, noise 5, CRF 24", A.SceneSpec(fingers="blue"), {}),
        ("720p red, dot 2 hidden 1 s by a finger", A.SceneSpec(fingers="red"), {"occlusions": [(2, n // 3, n // 3 + 30)]}),
        ("720p red, drift 25 px", A.SceneSpec(fingers="red"), {"centre_xy": drift}),
        ("720p red, variable frame rate", A.SceneSpec(fingers="red"), {"times_s": vfr}),
        ("720p red, blur 1.2 px, noise 8, CRF 28", A.SceneSpec(fingers="red", blur_sigma_px=1.2, noise_sigma=8.0), {"crf": 28}),
        ("720p red, AV1", A.SceneSpec(fingers="red"), {"codec": "av1"}),
        ("1080p red, noise 5, CRF 24", SPEC_1080, {}),
        ("640x480 2 dots, printed look-alike 90 deg round", replace(two, lookalikes=(A.LookAlike(80.0, 180.0),)), {}),
        ("640x480 2 dots, blob in front passed over", two, {"front": [ForegroundBlob(30.0)]}),
    ]
    rows = []
    for k, (name, spec, kw) in enumerate(cases):
        if scene not in name:
            continue
        path = work / f"acc{k}_{n}.mp4"
        kw = dict(kw)
        crf, codec, front = kw.pop("crf", 24), kw.pop("codec", "h264"), kw.pop("front", ())
        truth, frames = A.render_frames(th, spec=spec, fps=fps, seed=10 + k, **kw)
        if not path.exists():
            write_video(path, add_foreground(frames, truth, spec, front, seed=k), fps=fps,
                        times_s=None if "times_s" not in kw else kw["times_s"] - kw["times_s"][0], crf=crf, codec=codec)
        df, _ = track_video(path)
        row = {"scene": name, **_score(df, truth)}
        for blob, xy in zip(front, foreground_positions(truth, spec, front)):
            i = blob.dot % spec.n_markers
            clear = np.hypot(truth[f"m{i}_x_px"] - xy[0], truth[f"m{i}_y_px"] - xy[1]).to_numpy() \
                > 2 * spec.marker_radius_px + 2
            row["tracked_pct_where_the_dot_is_clear_of_the_blob"] = round(
                100 * float((df["status"] == "tracked").to_numpy()[clear].mean()), 2)
        rows.append(row)
    rows.extend(real_footage(work, scene))
    return rows


def real_footage(work: Path, scene: str = "") -> list[dict]:
    out = []
    r1 = REAL / "phystrack_pivot_disc" / "R1.MP4"
    if r1.exists() and scene in "R1.MP4 --colour dark (real)":
        df, s = track_video(r1, TrackParams(colour=PRESETS["dark"]))
        d = np.hypot(df["m0_x_px"] - df["m1_x_px"], df["m0_y_px"] - df["m1_y_px"]).dropna()
        th = df["theta_deg"].to_numpy()
        out.append({"scene": "R1.MP4 --colour dark (real)", "frames": s.n_frames,
                    "tracked_pct": round(100 * s.tracked_fraction, 2),
                    "interpolated_pct": round(100 * s.n_interpolated / s.n_frames, 2),
                    "lost_pct": round(100 * s.n_lost / s.n_frames, 2),
                    "spacing_std_px": round(float(d.std()), 2),
                    "turns": round((np.nanmax(th) - np.nanmin(th)) / 360, 2),
                    "max_step_change_deg": round(float(np.nanmax(np.abs(np.diff(np.diff(th))))), 3)})
    carom = REAL / "phystrack_carom_puck" / "Rotation.MP4"
    if carom.exists() and (scene in "carom --colour learned (real)"
                           or scene in "carom --colour learned --roi 120,90,60,50 (piece A) (real)"):
        from rotrack.analysis.cli import main
        from rotrack.tracker.colour import parse_colour

        cfile = work / "carom.json"
        main(["calibrate", "colour", str(carom), "--at", "144,110", "--out", str(cfile)])
        for roi in (None, (120, 90, 60, 50)):
            row = {"scene": f"carom --colour learned{'' if roi is None else ' --roi 120,90,60,50 (piece A)'} (real)"}
            if scene not in row["scene"]:
                continue
            try:
                df, s = track_video(carom, TrackParams(colour=parse_colour(str(cfile)), roi=roi))
            except Exception as exc:  # noqa: BLE001 - reported, not raised
                row["result"] = str(exc).split(": ", 1)[-1]
                out.append(row)
                continue
            pre = df[df["frame"] < 230]
            shown = pre["status"].isin(["tracked", "interpolated"])
            row.update({"frames": s.n_frames, "tracked_pct": round(100 * s.tracked_fraction, 2),
                        "lost_pct": round(100 * s.n_lost / s.n_frames, 2),
                        "before_230_tracked": int((pre["status"] == "tracked").sum()),
                        "before_230_interpolated": int((pre["status"] == "interpolated").sum()),
                        "before_230_max_abs_theta_deg": round(float(pre.loc[shown, "theta_deg"].abs().max()), 3)
                        if shown.any() else None,
                        "pattern_at_px": s.position_px, "warnings": list(s.warnings)})
            out.append(row)
    return out


PARTS = {"speed": speed, "perframe": perframe, "startup": startup, "batch": batch, "accuracy": accuracy}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="shorter files and fewer repeats (a smoke run)")
    ap.add_argument("--work", type=Path, default=None, help="folder for the generated files (kept; default: a temp dir)")
    ap.add_argument("--only", default=",".join(PARTS), help=f"comma-separated parts: {', '.join(PARTS)}")
    ap.add_argument("--scene", default="", help="accuracy: only the scenes whose name contains this text")
    args = ap.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="rotrack-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    res = {"machine": f"{os.cpu_count()} cores; load average at start {os.getloadavg()[0]:.1f}"}
    for part in args.only.split(","):
        res[part] = PARTS[part](work, args.quick, args.scene) if part == "accuracy" else PARTS[part](work, args.quick)
        print(f"\n== {part} ==")
        rows = res[part] if isinstance(res[part], list) else [res[part]]
        for r in rows:
            print(json.dumps(r))
    res["load_average_at_end"] = round(os.getloadavg()[0], 1)
    (work / "results.json").write_text(json.dumps(res, indent=2))
    print(f"\nresults: {work / 'results.json'}  ({res['machine']}; load at end {res['load_average_at_end']})")


if __name__ == "__main__":
    main()
