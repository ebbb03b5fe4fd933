"""The template tracker on the Diabolo clip against the hand-clicked Tracker tracks.

Run:  python benchmarks/eval_template_diabolo.py [--seed-frame N] [--template-px T] [--csv FILE]
      [--seeds "X,Y;X,Y"]
      python benchmarks/eval_template_diabolo.py --sweep [--template-px T]   (seed frames 0, 10, ..., 160)

Seeds default to the clicked "masa A" and "masa B" points on the seed frame.
Reference θ = direction A -> B in the image (rotrack.analysis.trk.theta_from_tracks),
re-zeroed at the seed frame.  Reported: fraction tracked / interpolated / lost,
and for the tracked frames |θ - θ_ref| wrapped to ±180° (the clicked track
turns up to ~250°/frame early on, so its own unwrapping is not reliable):
median, 95th percentile, max, and the share above 20°.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rotrack.analysis.trk import read_trk, theta_from_tracks  # noqa: E402
from rotrack.tracker.template import TemplateParams, track_video_template  # noqa: E402

TRK = ROOT.parent / "shared/realdata/tracker_diabolo/DiaboloChallengeUniOvi_Diabolo Rotation around CM.trk"


def reference(seed_frame: int):
    trk = read_trk(TRK)
    ref = theta_from_tracks(trk, "masa A", "masa B").set_index("frame")["theta_deg"]
    return trk, ref - ref.loc[seed_frame]


def evaluate(df, ref, seed_frame: int) -> dict:
    ok = (df["status"] == "tracked").to_numpy() & (df["frame"].to_numpy() != seed_frame)
    fr = df["frame"].to_numpy()[ok]
    th = df["theta_deg"].to_numpy()[ok]
    have = np.isin(fr, ref.index.to_numpy())
    d = (th[have] - ref.loc[fr[have]].to_numpy() + 180.0) % 360.0 - 180.0
    a = np.abs(d)
    n = len(df)
    st = df["status"].value_counts()
    return {
        "frames": n,
        "tracked": int(st.get("tracked", 0)),
        "interpolated": int(st.get("interpolated", 0)),
        "lost": int(st.get("lost", 0)),
        "compared": int(len(a)),
        "median_deg": float(np.median(a)) if len(a) else float("nan"),
        "p95_deg": float(np.percentile(a, 95)) if len(a) else float("nan"),
        "max_deg": float(a.max()) if len(a) else float("nan"),
        "over20": int((a > 20).sum()),
        "frames_over20": fr[have][a > 20].tolist(),
    }


def sweep(template_px: int | None) -> None:
    """Seeds on the clicked ends of frames 0, 10, ..., 160, one run each; tracked frames pooled."""
    kw = {} if template_px is None else {"template_px": template_px}
    n_tr = n_cmp = n_bad = 0
    ds = []
    for sf in range(0, 170, 10):
        trk, ref = reference(sf)
        a = trk.track("masa A").data.set_index("frame").loc[sf]
        b = trk.track("masa B").data.set_index("frame").loc[sf]
        df, _ = track_video_template(trk.video_path, [(a.x_px, a.y_px), (b.x_px, b.y_px)],
                                     params=TemplateParams(**kw), seed_frame=sf)
        r = evaluate(df, ref, sf)
        n_tr += r["tracked"] - 1
        n_cmp += r["compared"]
        n_bad += r["over20"]
        ds.append(r)
        print(f"seed frame {sf:3d}: tracked {r['tracked'] - 1:3d} besides the seed frame, compared {r['compared']:3d}, "
              f"> 20 deg {r['over20']:3d}, max {r['max_deg']:.1f} deg")
    print(f"all 17 runs: {n_tr} tracked frames besides the seed frames, {n_cmp} with clicks, {n_bad} more than "
          f"20 deg off ({100 * n_bad / max(n_cmp, 1):.1f} %)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed-frame", type=int, default=0)
    ap.add_argument("--template-px", type=int, default=None)
    ap.add_argument("--seeds", default=None)
    ap.add_argument("--csv", default=None)
    ap.add_argument("--sweep", action="store_true", help="one run per seed frame 0, 10, ..., 160; totals")
    args = ap.parse_args()
    if args.sweep:
        return sweep(args.template_px)
    trk, ref = reference(args.seed_frame)
    if args.seeds is None:
        a = trk.track("masa A").data.set_index("frame").loc[args.seed_frame]
        b = trk.track("masa B").data.set_index("frame").loc[args.seed_frame]
        seeds = [(a.x_px, a.y_px), (b.x_px, b.y_px)]
    else:
        seeds = args.seeds
    kw = {} if args.template_px is None else {"template_px": args.template_px}
    df, summary = track_video_template(trk.video_path, seeds, params=TemplateParams(**kw), seed_frame=args.seed_frame)
    if args.csv:
        df.to_csv(args.csv, index=False)
    r = evaluate(df, ref, args.seed_frame)
    n = r["frames"]
    print(summary.text())
    print(f"tracked {r['tracked']}/{n} ({100 * r['tracked'] / n:.1f} %), interpolated {r['interpolated']}, "
          f"lost {r['lost']} ({100 * r['lost'] / n:.1f} %)")
    if r["compared"]:
        print(f"tracked frames vs clicks (excluding the seed frame, {r['compared']} frames): |dtheta| median "
              f"{r['median_deg']:.1f} deg, 95th pct {r['p95_deg']:.1f} deg, max {r['max_deg']:.1f} deg; "
              f"{r['over20']} ({100 * r['over20'] / r['compared']:.1f} %) more than 20 deg off: {r['frames_over20'][:30]}")
    else:
        print("no tracked frame besides the seed frame")


if __name__ == "__main__":
    main()
