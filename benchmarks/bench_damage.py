"""Damaged files: how many frames the reader keeps, and how wrong the concealed ones are.

Run:  python benchmarks/bench_damage.py

1. The bundled sample with bytes 45-55 % zeroed, cut at 50 %, and with
   garbage appended: frames a plain single-threaded PyAV decode gets (going
   on after errors), frames PyAV's threaded ``container.decode`` loop gets
   (stopping at the first error), and rotrack's rows, decoded frames and
   concealed frames.
2. A generated scene turning 0 -> 60 deg over frames 100-200 (640x480, long
   GOP), bytes 45-55 % zeroed, so that frames are lost mid-turn: the theta
   error of the frames decoded cleanly and of the concealed ones (decoded
   after the damage before the next keyframe, delivered with
   ``keep_concealed=True``), by ``track_video``.

Prints a table; writes benchmarks/out/bench_damage.json.
"""

from __future__ import annotations

import functools
import json
import sys
import tempfile
from pathlib import Path

import av
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import rotrack.tracker.track as T  # noqa: E402
from rotrack.tracker import artificial as A  # noqa: E402
from rotrack.tracker.video import VideoReader  # noqa: E402

sys.path.insert(0, str(ROOT / "tests"))
from test_video import damage as zeroed  # noqa: E402  (the tests' own damaging and plain-PyAV decoding)
from test_video import pyav_decode  # noqa: E402

SAMPLE = ROOT / "videos" / "sample" / "video.mp4"


def pyav_threaded_plain(path: Path) -> int:
    n = 0
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        s.thread_type = "AUTO"
        try:
            for _ in c.decode(s):
                n += 1
        except av.error.FFmpegError:
            pass
    return n


def rotrack_counts(path: Path) -> dict:
    out = {}
    for keep in (False, True):
        r = VideoReader(path, keep_concealed=keep)
        rows = [(f.damaged, f.concealed) for f in r]
        out["keep_concealed" if keep else "default"] = {
            "rows": len(rows), "with_pixels": sum(not d for d, _ in rows), "concealed": sum(c for _, c in rows),
            "damaged_ranges": r.damaged_ranges, "truncated": r.truncated is not None}
    return out


def files(work: Path) -> list[tuple[str, Path]]:
    data = SAMPLE.read_bytes()
    cut = work / "cut50.mp4"
    cut.write_bytes(data[: len(data) // 2])
    garbage = work / "garbage.mp4"
    garbage.write_bytes(data + bytes(range(256)) * 64)
    return [("sample, bytes 45-55 % zeroed", zeroed(SAMPLE, work / "zeroed.mp4")), ("sample cut at 50 %", cut),
            ("sample + 16 KB garbage", garbage)]


def concealed_error(work: Path) -> dict:
    spec = A.SceneSpec(width=640, height=480, object_radius_px=120.0, marker_offsets_px=(0.0, 50.0, 92.0),
                       marker_radius_px=6.0)
    n = 300
    theta = 60.0 * np.clip((np.arange(n) - 100) / 100.0, 0.0, 1.0)
    good = work / "turn.mp4"
    truth = A.render_video(good, theta, spec=spec, fps=30.0, crf=20, seed=3)
    bad = zeroed(good, work / "turn_zeroed.mp4")
    r = VideoReader(bad, keep_concealed=True)
    concealed = {f.index for f in r if f.concealed}
    saved = T.VideoReader
    T.VideoReader = functools.partial(VideoReader, keep_concealed=True)
    try:
        df, _ = T.track_video(bad)
    finally:
        T.VideoReader = saved
    df = df[df["status"] == "tracked"]
    err = np.abs(df["theta_deg"].to_numpy() - truth["theta_deg"].to_numpy()[df["frame"].to_numpy()])
    hid = df["frame"].isin(concealed).to_numpy()
    res = {"damage_warning": r.damage_warning}
    for name, m in (("clean", ~hid), ("concealed", hid)):
        res[name] = {"tracked": int(m.sum()), "max_err_deg": round(float(err[m].max()), 3) if m.any() else None,
                     "median_err_deg": round(float(np.median(err[m])), 3) if m.any() else None}
    return res


def main() -> None:
    work = Path(tempfile.mkdtemp(prefix="rotrack-damage-"))
    res = {"files": {}, "concealed_error": None}
    print(f"{'file':32s} {'PyAV resilient':>14s} {'PyAV threaded':>13s}  rotrack rows / with pixels / concealed"
          " (default; keep_concealed)")
    for name, path in files(work):
        row = {"pyav_resilient": len(pyav_decode(path)), "pyav_threaded_plain": pyav_threaded_plain(path),
               **rotrack_counts(path)}
        res["files"][name] = row
        d, k = row["default"], row["keep_concealed"]
        print(f"{name:32s} {row['pyav_resilient']:14d} {row['pyav_threaded_plain']:13d}  "
              f"{d['rows']} / {d['with_pixels']} / {d['concealed']}; {k['rows']} / {k['with_pixels']} / {k['concealed']}")
    res["concealed_error"] = ce = concealed_error(work)
    print(f"\nscene turning 60 deg, bytes 45-55 % zeroed: {ce['damage_warning']}")
    for name in ("clean", "concealed"):
        print(f"  {name:9s} tracked {ce[name]['tracked']:4d}  |theta error| max {ce[name]['max_err_deg']} deg, "
              f"median {ce[name]['median_err_deg']} deg")
    out = ROOT / "benchmarks" / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_damage.json").write_text(json.dumps(res, indent=2))
    print(f"\nresults: {out / 'bench_damage.json'}")


if __name__ == "__main__":
    main()
