"""What a consumer's time per frame costs the reader: sleeping, OpenCV work (GIL released), pure Python (GIL held).

Run:  python benchmarks/probe_consumer.py VIDEO [SECONDS_PER_FRAME (0.0009)] [ROUNDS (3)]

Iterates ``VideoReader`` (default prefetch) and spends the given time on each
frame in three ways, alternating with PyAV's decode-only loop (the limit);
prints each median wall time and its ratio to the limit.  If sleeping costs
nothing but OpenCV work costs as much as Python work, the consumer's CPU
binds; if only Python work costs, the GIL does.  (docs/benchmarks.md, issue 12.)
"""

from __future__ import annotations

import statistics
import sys
import time

import cv2
import numpy as np
from bench_tracker import pyav_decode  # the limit, as bench_tracker measures it

from rotrack.tracker.video import VideoReader


def main() -> None:
    p = sys.argv[1]
    work_s = float(sys.argv[2]) if len(sys.argv) > 2 else 0.0009
    rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    cv2.setNumThreads(1)
    img = np.zeros((64, 64), np.uint8)

    def consume(kind):
        for _ in VideoReader(p):
            end = time.perf_counter() + work_s
            if kind == "sleep":
                time.sleep(work_s)
            elif kind == "opencv":
                while time.perf_counter() < end:
                    cv2.GaussianBlur(img, (9, 9), 2.0)
            else:
                while time.perf_counter() < end:
                    pass

    res: dict[str, list[float]] = {}
    for _ in range(rounds):
        for k in ("limit", "sleep", "opencv", "python"):
            t = time.perf_counter()
            pyav_decode(p) if k == "limit" else consume(k)
            res.setdefault(k, []).append(time.perf_counter() - t)
    b = statistics.median(res["limit"])
    for k, v in res.items():
        m = statistics.median(v)
        print(f"{k:7s} {m:.3f} s  ratio {b / m:.3f}  runs {[round(x, 2) for x in v]}")


if __name__ == "__main__":
    main()
