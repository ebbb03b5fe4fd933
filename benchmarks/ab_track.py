"""A/B speed of two rotrack installs (or decoder settings) on one file, alternating in the same run.

Run:  python benchmarks/ab_track.py VIDEO ROUNDS NAME=PYTHON:MODE:THREADS [NAME=...]

Each NAME is measured by a long-lived interpreter ``PYTHON`` (e.g. the
python of a second venv with an older commit installed: ``pip install
/path/to/old/checkout``) that warms up once on the file, then runs MODE per
round: ``pyav`` (the decode-only limit: ``thread_type = "AUTO"``, iterate
``container.decode``), ``tv`` (``track_video``) or ``tvsX`` (``track_video``
with the GIL's switch interval X s).  THREADS: ``None`` (FFmpeg's choice) or a
decoder thread count.  Prints, per NAME, the median wall time, its ratio to
the first NAME, and the medians of the calling thread's and the process's
CPU time.  Used for docs/benchmarks.md (issue 12, 2026-12-22), e.g.::

    python benchmarks/ab_track.py bench1080p60_1200.mp4 7 pyav=.venv/bin/python:pyav:None \\
        base=/tmp/basevenv/bin/python:tv:None new=.venv/bin/python:tv:None
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time


def worker() -> None:
    # the limit loop of bench_tracker.pyav_decode, with a thread count; not imported from there: that
    # module puts this checkout on sys.path, and each worker must import its own rotrack install
    import av

    from rotrack.tracker.track import track_video

    def pyav(p, n):
        with av.open(p) as c:
            s = c.streams.video[0]
            s.thread_type = "AUTO"
            if n:
                s.codec_context.thread_count = n
            for _ in c.decode(s):
                pass

    warm = set()
    for line in sys.stdin:
        cmd, p, thr = line.split()
        thr = None if thr == "None" else int(thr)
        if p not in warm:
            track_video(p)
            warm.add(p)
        t, c, pc = time.perf_counter(), time.thread_time(), time.process_time()
        if cmd == "pyav":
            pyav(p, thr)
        elif cmd.startswith("tvs"):
            old = sys.getswitchinterval()
            sys.setswitchinterval(float(cmd[3:]))
            try:
                track_video(p, threads=thr)
            finally:
                sys.setswitchinterval(old)
        else:
            track_video(p, threads=thr)
        print(json.dumps([time.perf_counter() - t, time.thread_time() - c, time.process_time() - pc]), flush=True)


def main() -> None:
    video, rounds = sys.argv[1], int(sys.argv[2])
    specs = [a.split("=", 1) for a in sys.argv[3:]]
    procs: dict[str, subprocess.Popen] = {}
    for _, spec in specs:
        py = spec.split(":")[0]
        if py not in procs:  # run outside the checkout, so that each python imports its own install
            procs[py] = subprocess.Popen([py, __file__, "--worker"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                         text=True, cwd="/")
    res: dict[str, list] = {n: [] for n, _ in specs}
    for _ in range(rounds):
        for name, spec in specs:
            py, cmd, thr = spec.split(":")
            pr = procs[py]
            pr.stdin.write(f"{cmd} {video} {thr}\n")
            pr.stdin.flush()
            res[name].append(json.loads(pr.stdout.readline()))
    base = statistics.median(x[0] for x in res[specs[0][0]])
    for name, v in res.items():
        w = statistics.median(x[0] for x in v)
        print(f"{name:10s} wall {w:.3f} s  ratio {base / w:.3f}  thread CPU {statistics.median(x[1] for x in v):.3f} s  "
              f"process CPU {statistics.median(x[2] for x in v):.3f} s  runs {[round(x[0], 2) for x in v]}", flush=True)
    for p in procs.values():
        p.stdin.close()
        p.wait()


if __name__ == "__main__":
    worker() if sys.argv[1:] == ["--worker"] else main()
