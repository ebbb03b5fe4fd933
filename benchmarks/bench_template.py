"""Template tracker speed against the decode-only limit, on the same file in the same run.

Run:  python benchmarks/bench_template.py [--work DIR] [--frames N] [--repeats R]

Writes a 1280 × 720 H.264 clip of the speckled-disc scene (tests/printed_scenes.py,
pasted into a grey 720p frame, 14°/frame at its fastest) and times, alternating,
R runs each of

* ``decode``: the threaded PyAV decode-only loop (``thread_type = "AUTO"``),
  every frame decoded, nothing converted — the limit;
* ``template, 1 seed`` / ``template, 2 seeds``: ``track_video_template``;
* ``template, 2 seeds, hidden``: the same clip with the prints hidden for a
  third of it, so the searches of the loss (whole circle, wider gates) run;

and prints frames/s (median of R) and the ratio to the decode loop.  The
machine may be shared: compare ratios, not frames/s.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import tests.printed_scenes as S  # noqa: E402
from rotrack.tracker.video import write_video  # noqa: E402
from rotrack.tracker.template import track_video_template  # noqa: E402

W7, H7 = 1280, 720
OX, OY = (W7 - S.W) // 2, (H7 - S.H) // 2


def profile(n: int) -> np.ndarray:
    k = np.arange(n, dtype=np.float64)
    omega = 3.0 + 11.0 * np.clip((k - n / 3) / 20.0, 0, 1)
    return np.concatenate([[0.0], np.cumsum(omega[1:])])


def write(path: Path, theta: np.ndarray, *, hide: range | None = None) -> None:
    rng = np.random.default_rng(5)

    def frames():
        for k, t in enumerate(theta):
            occ = (100, 40, 380, 320) if hide is not None and k in hide else None
            img = np.full((H7, W7, 3), 60, np.uint8)
            img[OY:OY + S.H, OX:OX + S.W] = S.render_disc(t, occlude=occ, rng=rng)
            yield img

    write_video(path, frames(), fps=30.0, crf=20)


def decode_loop(path: Path) -> int:
    import av

    with av.open(str(path)) as c:
        st = c.streams.video[0]
        st.thread_type = "AUTO"
        return sum(1 for _ in c.decode(st))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", default=None)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="bench-template-"))
    work.mkdir(parents=True, exist_ok=True)
    theta = profile(args.frames)
    clip, hidden = work / "disc720.mp4", work / "disc720_hidden.mp4"
    if not clip.exists():
        write(clip, theta)
    if not hidden.exists():
        write(hidden, theta, hide=range(args.frames // 3, 2 * args.frames // 3))
    seeds1 = [(OX + S.CX, OY + S.CY)]
    seeds2 = seeds1 + [(OX + S.CX + S.CROSS_R, OY + S.CY)]
    runs = {
        "decode": lambda: decode_loop(clip),
        "template, 1 seed": lambda: len(track_video_template(clip, seeds1)[0]),
        "template, 2 seeds": lambda: len(track_video_template(clip, seeds2)[0]),
        "template, 2 seeds, hidden 1/3": lambda: len(track_video_template(hidden, seeds2)[0]),
    }
    times: dict[str, list[float]] = {k: [] for k in runs}
    for _ in range(args.repeats):
        for name, fn in runs.items():
            t0 = time.perf_counter()
            n = fn()
            times[name].append(n / (time.perf_counter() - t0))
    base = statistics.median(times["decode"])
    print(f"{args.frames} frames, 1280x720 H.264, median of {args.repeats} (machine possibly loaded)")
    for name, v in times.items():
        fps = statistics.median(v)
        print(f"  {name:32s} {fps:8.0f} frames/s   {fps / base:5.2f} x decode")


if __name__ == "__main__":
    main()
