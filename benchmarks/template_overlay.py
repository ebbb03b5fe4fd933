"""Frames with the template tracker's matches drawn, to look at what it accepted and rejected.

Run:  python benchmarks/template_overlay.py VIDEO --seed "X,Y;X,Y" [--seed-frame N] [--template-px T]
      --frames 1,5,10,40 --out sheet.png [--trk FILE --tracks "masa A,masa B"] [--crop PX]

Every match evaluated on the chosen frames is drawn as its template square at
the matched pose (a tick from the centre shows the template's x axis): green
= accepted, red = rejected (the failed test is written beside it, with the
score and the ratio to the competing peak).  The frame's status and θ are
written on top; with ``--trk`` the clicked points of two tracks are drawn as
white circles.  Each tile is a crop of ``--crop`` px around the matches (or
the clicks), scaled ×2.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rotrack.tracker.template import TemplateParams, track_video_template  # noqa: E402
from rotrack.tracker.video import VideoReader  # noqa: E402


def _square(xy, ang_deg, t):
    a = math.radians(ang_deg)
    c, s = math.cos(a), math.sin(a)
    h = t / 2.0
    pts = [(-h, -h), (h, -h), (h, h), (-h, h)]
    return np.array([(xy[0] + c * x + s * y, xy[1] - s * x + c * y) for x, y in pts])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("video")
    ap.add_argument("--seed", action="append", required=True)
    ap.add_argument("--seed-frame", action="append", type=int)
    ap.add_argument("--template-px", type=int, default=48)
    ap.add_argument("--frames", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--trk", default=None)
    ap.add_argument("--tracks", default="masa A,masa B")
    ap.add_argument("--crop", type=int, default=200)
    ap.add_argument("--cols", type=int, default=4)
    args = ap.parse_args()
    frames = [int(f) for f in args.frames.split(",")]
    seeds = args.seed if len(args.seed) > 1 else args.seed[0]
    sf = args.seed_frame if args.seed_frame is None or len(args.seed_frame) > 1 else args.seed_frame[0]
    out = []
    df, summary = track_video_template(args.video, seeds, seed_frame=sf,
                                       params=TemplateParams(template_px=args.template_px), tracker_out=out)
    print(summary.text())
    m = out[0].matches()
    clicks = []
    if args.trk:
        from rotrack.analysis.trk import read_trk

        trk = read_trk(args.trk, check_video=False)
        clicks = [trk.track(n.strip()).data.set_index("frame") for n in args.tracks.split(",")]
    t = args.template_px
    tiles = []
    S = args.crop // 2
    for fr in VideoReader(args.video):
        if fr.index not in frames:
            continue
        img = fr.bgr().copy()
        rows = m[m["frame"] == fr.index].groupby("seed").tail(1)  # the search that decided the frame
        pts = [np.array([c.loc[fr.index].x_px, c.loc[fr.index].y_px]) for c in clicks if fr.index in c.index]
        centre = (np.mean(pts, 0) if pts else
                  rows[["x_px", "y_px"]].dropna().mean().to_numpy() if rows["x_px"].notna().any() else
                  np.array([img.shape[1] / 2, img.shape[0] / 2]))
        for p in pts:
            cv2.circle(img, (int(round(p[0])), int(round(p[1]))), 4, (255, 255, 255), 1, cv2.LINE_AA)
        for _, r in rows.iterrows():
            if not np.isfinite(r["x_px"]):
                continue
            ok = r["rejected"] == ""
            col = (0, 200, 0) if ok else (0, 0, 255)
            sq = _square((r["x_px"], r["y_px"]), r["angle_deg"], t)
            cv2.polylines(img, [np.round(sq).astype(np.int32)], True, col, 1, cv2.LINE_AA)
            a = math.radians(r["angle_deg"])
            tip = (r["x_px"] + 0.5 * t * math.cos(a), r["y_px"] - 0.5 * t * math.sin(a))
            cv2.line(img, (int(r["x_px"]), int(r["y_px"])), (int(tip[0]), int(tip[1])), col, 1, cv2.LINE_AA)
            ratio = (1 - r["competitor"]) / max(1 - r["peak"], 1e-6)
            label = f"{r['seed']}:{r['rejected'] or 'ok'} {r['score']:.2f} x{ratio:.1f}"
            cv2.putText(img, label, (int(r["x_px"] - t / 2), int(r["y_px"] + t / 2 + 10)), cv2.FONT_HERSHEY_SIMPLEX,
                        0.35, col, 1, cv2.LINE_AA)
        big = cv2.copyMakeBorder(img, S, S, S, S, cv2.BORDER_CONSTANT)
        x, y = int(centre[0]), int(centre[1])
        tile = cv2.resize(big[y:y + 2 * S, x:x + 2 * S], None, fx=2, fy=2, interpolation=cv2.INTER_LINEAR)
        row = df[df["frame"] == fr.index].iloc[0]
        cv2.putText(tile, f"{fr.index} {row['status']} {row['theta_deg']:.1f}", (5, 18), cv2.FONT_HERSHEY_SIMPLEX,
                    0.55, (255, 255, 255), 2, cv2.LINE_AA)
        tiles.append(tile)
    while len(tiles) % args.cols:
        tiles.append(np.zeros_like(tiles[0]))
    sheet = np.vstack([np.hstack(tiles[k:k + args.cols]) for k in range(0, len(tiles), args.cols)])
    cv2.imwrite(args.out, sheet)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
