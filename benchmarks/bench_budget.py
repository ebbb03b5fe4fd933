"""What per-frame CPU budget a consumer of decoded frames has to stay within a ratio of the decoder's limit.

Run:  python benchmarks/bench_budget.py [--file VIDEO] [--rounds N] [--costs US,US,...] [--work DIR]

In one process and alternating (the order rotates every round), medians:
the decode-only limit (PyAV, ``thread_type = "AUTO"``, iterate
``container.decode``, touch nothing); ``VideoReader`` iteration with a
consumer that burns a fixed **CPU** time per frame (``time.thread_time``, so
that being preempted does not count as work), for each cost of ``--costs``
(microseconds); and ``track_video`` itself.  For each it prints the wall
time, its ratio to the limit, the process CPU and the consumer thread's CPU
per frame.  The question it answers: how much work per frame can the
tracker's thread do on this machine and still reach a given ratio of the
limit (issue 12 asks for 0.9x at 1080p); ``track_video`` should sit on the
burner's curve at its own cost (then the tracker is no worse than a pure
CPU load of that size: no lock, queue or scheduling loss of its own).

Default file: the 1080p60 H.264 file of ``bench_tracker.py`` (generated
into ``--work`` when absent).  Figures: docs/benchmarks.md.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import av

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from rotrack.tracker.track import track_video  # noqa: E402
from rotrack.tracker.video import VideoReader  # noqa: E402


def limit(path: Path) -> None:
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        s.thread_type = "AUTO"
        for _ in c.decode(s):
            pass


def burner(path: Path, cost_us: float) -> float:
    """Read every frame, touch its planes, burn ``cost_us`` of this thread's CPU; the thread's CPU, s."""
    clock = time.thread_time
    a = clock()
    with VideoReader(path) as r:
        for f in r:
            f.bgr_windows([(0, 0)], 3)  # the planes' views, as the tracker makes them
            end = clock() + cost_us * 1e-6
            while clock() < end:
                pass
    return clock() - a


def tracker(path: Path) -> float:
    a = time.thread_time()
    track_video(path)
    return time.thread_time() - a


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--file", type=Path, default=None, help="video (default: the generated 1080p60 file)")
    ap.add_argument("--work", type=Path, default=HERE / "out" / "files", help="where generated files are cached")
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--costs", default="0,100,150,200,250,300,375", help="consumer CPU per frame, us")
    ap.add_argument("--json", type=Path, default=None, help="also write the raw runs here")
    a = ap.parse_args(argv)
    path = a.file
    if path is None:
        import bench_tracker

        a.work.mkdir(parents=True, exist_ok=True)
        path = bench_tracker.make_files(a.work, False)["1080p60 H.264"]
    n = sum(1 for _ in VideoReader(path))
    costs = [float(c) for c in a.costs.split(",") if c.strip()]
    keys = ["limit", *[f"burn {c:g} us" for c in costs], "track_video"]
    runs: dict[str, list] = {k: [] for k in keys}
    for r in range(a.rounds):
        for k in keys[r % len(keys):] + keys[:r % len(keys)]:
            t, c = time.perf_counter(), time.process_time()
            if k == "limit":
                limit(path)
                thread = 0.0
            elif k == "track_video":
                thread = tracker(path)
            else:
                thread = burner(path, float(k.split()[1]))
            runs[k].append((time.perf_counter() - t, time.process_time() - c, thread))
    base = statistics.median(w for w, _, _ in runs["limit"])
    print(f"{path} ({n} frames), {a.rounds} rounds, medians")
    print("| what | wall s | ratio to the limit | process CPU s | consumer thread CPU / frame, us |")
    print("| --- | --- | --- | --- | --- |")
    for k in keys:
        w = statistics.median(x[0] for x in runs[k])
        c = statistics.median(x[1] for x in runs[k])
        th = statistics.median(x[2] for x in runs[k]) / n * 1e6
        print(f"| {k} | {w:.3f} | {base / w:.3f} | {c:.3f} | {'-' if k == 'limit' else f'{th:.0f}'} |")
    if a.json:
        a.json.write_text(json.dumps({"file": str(path), "frames": n, "runs": runs}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
