"""Decoding at the limit: rotrack's reader and tracker against FFmpeg's own decode loop.

Run:  python benchmarks/bench_decode.py [--quick] [--repeats N] [--work DIR] [--only NAME ...]

For each file -- a generated 1080p60 H.264 scene (20 s), a generated 4K30
H.265 scene (10 s; phones record HEVC) and the bundled 720p sample -- one run
measures, alternating (the order rotates every round), ``--repeats`` times:

limit        PyAV's threaded decode-only loop (``thread_type="AUTO"``, iterate
             ``container.decode(stream)``, touch nothing): the limit
cv2          the bare ``cv2.VideoCapture().read()`` loop (BGR of every frame)
reader       ``VideoReader`` iteration alone (rotrack.tracker.video; by default it decodes
             in a background thread, 4 frames ahead)
reader0      the same with ``prefetch=0`` (decoding in the consumer's thread)
track_video  ``track_video`` in-process (rotrack.tracker.track: decode, track, table)
track0       the same with the reader's ``prefetch=0``: what decoding ahead in a background
             thread gains beyond FFmpeg's own frame threads
process      ``python -m rotrack track FILE --out DIR -q`` as a whole process
             (start-up, imports, CSV included)

and prints, per file, the median wall time, frames/s, the ratio to the limit
(limit time / its time: 1.0 = as fast as the limit), the median CPU time
(user + system, all threads) and its ratio to the limit's (steadier than wall
time on a loaded machine), the CPU time of the main (Python) thread alone
(``main s``: what the reader adds to the limit loop shows there, whatever the
load), and the peak memory of the process: the
``ru_maxrss`` of the ``rotrack track`` subprocess, taken with ``os.wait4``
in a small spawner process forked before this script imported anything big
(a child's ru_maxrss on Linux includes its parent's size at fork time).
The table and the raw runs go to ``benchmarks/out/bench_decode.json``.

Generated files are cached in the work folder (default benchmarks/out/files)
and reused when present.  Scenes come from rotrack.tracker.artificial (red
fingers, clutter, 3 dots, θ stepping to rest angles every 2 s).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "out"

# The spawner: forked now, while this process is small, so that the ru_maxrss of the
# processes it starts is theirs (Linux children inherit the parent's maxrss at fork).
_SPAWNER = r"""
import json, os, subprocess, sys, time
for line in sys.stdin:
    job = json.loads(line)
    t = time.perf_counter()
    p = subprocess.Popen(job["argv"], cwd=job["cwd"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    out, err = p.stdout.read(), p.stderr.read()
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t
    print(json.dumps({"rc": os.waitstatus_to_exitcode(status), "wall_s": wall, "maxrss_kB": ru.ru_maxrss,
                      "cpu_s": ru.ru_utime + ru.ru_stime,
                      "out": out.decode(errors="replace"), "err": err.decode(errors="replace")[-2000:]}), flush=True)
"""


class Spawner:
    """Runs commands from a tiny process: wall time and each command's own ru_maxrss."""

    def __init__(self) -> None:
        self.p = subprocess.Popen([sys.executable, "-c", _SPAWNER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  text=True)

    def run(self, argv: list[str], cwd: Path) -> dict:
        self.p.stdin.write(json.dumps({"argv": argv, "cwd": str(cwd)}) + "\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline())

    def close(self) -> None:
        self.p.stdin.close()
        self.p.wait()


SPAWNER = Spawner() if __name__ == "__main__" else None

import functools  # noqa: E402
import platform  # noqa: E402
import resource  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import av  # noqa: E402
import cv2  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(ROOT))
from rotrack.tracker import artificial as A  # noqa: E402
from rotrack.tracker.track import track_video  # noqa: E402
from rotrack.tracker.video import VideoReader  # noqa: E402


# --------------------------------------------------------------------------
# the files
# --------------------------------------------------------------------------

def _spec(scale: float) -> A.SceneSpec:
    """The lab layout of bench_tracker's 1080p scene, scaled (1.0 = 1080p)."""
    return A.SceneSpec(width=int(1920 * scale), height=int(1080 * scale), object_radius_px=240.0 * scale,
                       marker_offsets_px=(0.0, 105.0 * scale, 188.0 * scale), marker_radius_px=10.5 * scale,
                       fingers="red", noise_sigma=5.0)


def _theta(n: int, fps: float) -> np.ndarray:
    steps = [(2.0 + 2.0 * k, a) for k, a in enumerate([4.0, 9.0, 16.0, 24.0, 33.0, 42.0, 50.0, 57.0, 63.0])]
    return A.smooth_step_theta(n, steps=steps, fps=fps, tau_s=0.35)


def make_files(work: Path, quick: bool) -> list[dict]:
    work.mkdir(parents=True, exist_ok=True)
    s1080, s4k = (2.0, 1.0) if quick else (20.0, 10.0)
    files = []
    p = work / f"h264_1080p60_{s1080:g}s.mp4"
    if not p.exists():
        print(f"rendering {p.name} ...", flush=True)
        n = int(s1080 * 60)
        A.render_video(p, _theta(n, 60.0), spec=_spec(1.0), fps=60.0, crf=24, seed=1)
    files.append({"name": "1080p60 H.264", "path": p})
    p = work / f"hevc_4k30_{s4k:g}s.mp4"
    if not p.exists():
        print(f"rendering {p.name} ...", flush=True)
        n = int(s4k * 30)
        A.render_video(p, _theta(n, 30.0), spec=_spec(2.0), fps=30.0, crf=26, codec="hevc", preset="ultrafast", seed=2)
    files.append({"name": "4K30 H.265", "path": p})
    files.append({"name": "720p sample", "path": ROOT / "videos" / "sample" / "video.mp4"})
    for f in files:
        with av.open(str(f["path"])) as c:
            s = c.streams.video[0]
            f["describe"] = (f"{s.codec_context.width}x{s.codec_context.height} {s.codec_context.codec.canonical_name}, "
                             f"{s.frames} frames, {f['path'].stat().st_size / 1e6:.1f} MB")
    return files


# --------------------------------------------------------------------------
# the loops
# --------------------------------------------------------------------------

def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def limit(path: Path) -> int:
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        s.thread_type = "AUTO"
        n = 0
        for _ in c.decode(s):
            n += 1
    return n


def cv2_loop(path: Path) -> int:
    cap = cv2.VideoCapture(str(path))
    n = 0
    while True:
        ok, _ = cap.read()
        if not ok:
            break
        n += 1
    cap.release()
    return n


def reader(path: Path) -> int:
    n = 0
    for _ in VideoReader(path):
        n += 1
    return n


def in_process(path: Path) -> int:
    df, _ = track_video(path)
    return len(df)


def reader_no_prefetch(path: Path) -> int:
    n = 0
    for _ in VideoReader(path, prefetch=0):
        n += 1
    return n


def in_process_no_prefetch(path: Path) -> int:
    """track_video with a reader that decodes in the tracker's thread (prefetch=0)."""
    import rotrack.tracker.track as T

    saved = T.VideoReader
    T.VideoReader = functools.partial(VideoReader, prefetch=0)
    try:
        df, _ = track_video(path)
    finally:
        T.VideoReader = saved
    return len(df)


def process(path: Path, out: Path) -> dict:
    r = SPAWNER.run([sys.executable, "-m", "rotrack", "track", str(path), "--out", str(out), "-q"], ROOT)
    if r["rc"] not in (0, 3):
        raise RuntimeError(f"rotrack track {path}: exit {r['rc']}: {r['err']}")
    line = next(x for x in r["out"].splitlines() if " frames, " in x)
    r["frames"] = int(line.split(": ", 1)[1].split()[0])
    return r


MODES = ("limit", "cv2", "reader", "reader0", "track_video", "track0", "process")


def measure(f: dict, repeats: int, out: Path, modes) -> dict:
    path = f["path"]
    runs: dict[str, list[dict]] = {m: [] for m in modes}
    for k in range(repeats):
        order = list(modes[k % len(modes):]) + list(modes[: k % len(modes)])   # rotate the order each round
        for m in order:
            if m == "process":
                r = process(path, out / "track_out")
                runs[m].append({"wall_s": r["wall_s"], "cpu_s": r["cpu_s"], "frames": r["frames"],
                                "maxrss_MiB": r["maxrss_kB"] / 1024})
                continue
            fn = {"limit": limit, "cv2": cv2_loop, "reader": reader, "reader0": reader_no_prefetch,
                  "track_video": in_process, "track0": in_process_no_prefetch}[m]
            t, c, tc = time.perf_counter(), _cpu(), time.thread_time()
            n = fn(path)
            runs[m].append({"wall_s": time.perf_counter() - t, "cpu_s": _cpu() - c,
                            "main_thread_cpu_s": time.thread_time() - tc, "frames": n})
        print(f"  round {k + 1}/{repeats}: " + ", ".join(f"{m} {runs[m][-1]['wall_s']:.2f} s" for m in modes), flush=True)
    res = {"file": f["describe"], "modes": {}}
    lim = statistics.median(r["wall_s"] for r in runs["limit"]) if "limit" in runs else None
    lim_cpu = statistics.median(r["cpu_s"] for r in runs["limit"]) if "limit" in runs else None
    for m in modes:
        wall = statistics.median(r["wall_s"] for r in runs[m])
        row = {"wall_s": round(wall, 3), "frames": runs[m][0]["frames"],
               "frames_per_s": round(runs[m][0]["frames"] / wall, 1),
               "ratio_to_limit": round(lim / wall, 3) if lim else None,
               "runs_wall_s": [round(r["wall_s"], 3) for r in runs[m]]}
        if "cpu_s" in runs[m][0]:
            cpu = statistics.median(r["cpu_s"] for r in runs[m])
            row["cpu_s"] = round(cpu, 3)
            row["cpu_ratio_to_limit"] = round(lim_cpu / cpu, 3) if lim_cpu else None
        if "main_thread_cpu_s" in runs[m][0]:
            row["main_thread_cpu_s"] = round(statistics.median(r["main_thread_cpu_s"] for r in runs[m]), 4)
        if m == "process":
            row["peak_rss_MiB"] = round(max(r["maxrss_MiB"] for r in runs[m]), 1)
        res["modes"][m] = row
    return res


def table(results: list[dict]) -> str:
    lines = []
    for r in results:
        lines.append(f"\n{r['name']}: {r['file']}")
        lines.append(f"  {'what':12s} {'wall s':>8s} {'frames/s':>9s} {'ratio':>6s} {'cpu s':>7s} {'cpu ratio':>9s}"
                     f" {'main s':>7s}  runs (wall s)")
        for m, row in r["modes"].items():
            cpu = f"{row['cpu_s']:7.2f} {row['cpu_ratio_to_limit']:9.3f}" if row.get("cpu_ratio_to_limit") \
                else "      -         -"
            extra = f"  peak RSS {row['peak_rss_MiB']} MiB" if "peak_rss_MiB" in row else ""
            ratio = f"{row['ratio_to_limit']:6.3f}" if row["ratio_to_limit"] is not None else "     -"
            main = f"{row['main_thread_cpu_s']:7.3f}" if "main_thread_cpu_s" in row else "      -"
            lines.append(f"  {m:12s} {row['wall_s']:8.3f} {row['frames_per_s']:9.1f} {ratio} {cpu} {main}  "
                         f"{row['runs_wall_s']}{extra}")
        if "cv2" in r["modes"] and "process" in r["modes"]:
            lines.append(f"  rotrack track (process) / cv2 loop: "
                         f"{r['modes']['cv2']['wall_s'] / r['modes']['process']['wall_s']:.3f}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 s / 1 s files, 2 repeats (a smoke run)")
    ap.add_argument("--repeats", type=int, default=None, help="rounds per file (default 5; 2 with --quick)")
    ap.add_argument("--work", type=Path, default=None, help="folder for the generated files (default benchmarks/out/files)")
    ap.add_argument("--only", nargs="*", choices=MODES, default=None, help="measure only these")
    ap.add_argument("--files", nargs="*", default=None, help="only the files whose name contains one of these")
    args = ap.parse_args()
    repeats = args.repeats or (2 if args.quick else 5)
    OUT.mkdir(parents=True, exist_ok=True)
    work = args.work or OUT / ("files_quick" if args.quick else "files")
    files = make_files(work, args.quick)
    if args.files:
        files = [f for f in files if any(s in f["name"] for s in args.files)]
    modes = tuple(m for m in MODES if args.only is None or m in args.only)
    load = os.getloadavg()
    results = []
    for f in files:
        print(f"{f['name']}: {f['describe']}", flush=True)
        r = measure(f, repeats, OUT, modes)
        r["name"] = f["name"]
        results.append(r)
    text = table(results)
    print(text)
    meta = {"machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.platform()}",
            "python": platform.python_version(), "pyav": av.__version__, "ffmpeg": str(av.ffmpeg_version_info),
            "opencv": cv2.__version__, "load_average_at_start": [round(x, 2) for x in load],
            "load_average_at_end": [round(x, 2) for x in os.getloadavg()], "repeats": repeats,
            "when": time.strftime("%Y-%m-%d %H:%M:%S")}
    dst = OUT / ("bench_decode_quick.json" if args.quick else "bench_decode.json")
    dst.write_text(json.dumps({"meta": meta, "results": results}, indent=2))
    print(f"\nload average {meta['load_average_at_start']} at start, {meta['load_average_at_end']} at end")
    print(f"results: {dst}")
    SPAWNER.close()


if __name__ == "__main__":
    main()
