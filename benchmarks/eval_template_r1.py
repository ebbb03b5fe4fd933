"""The template tracker on R1.MP4 (PhysTrack pivot disc) against the dot tracker's θ.

Run:  python benchmarks/eval_template_r1.py [--template-px T] [--seed X,Y]

R1 is a white paper disc with a dark centre dot and one dark off-centre dot
(~75 px out) spun by hand; the dot tracker tracks it completely (1178 of 1178
frames), so its θ is the reference here.  The template tracker is seeded on
the centre dot with a template large enough to hold the off-centre dot
(default 176 px), i.e. the same physical pattern seen as one printed marker.
Reported: fraction tracked / lost, |θ_template − θ_dots| on the tracked frames
(median, 95th percentile, max; also modulo whole turns, since a turn made
while the template was lost cannot be counted), and the score / competitor
ratio distributions of the tracked frames (true matches on real footage).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rotrack.tracker.colour import PRESETS  # noqa: E402
from rotrack.tracker.template import TemplateParams, track_video_template  # noqa: E402
from rotrack.tracker.track import TrackParams, track_video  # noqa: E402

R1 = ROOT.parent / "shared/realdata/phystrack_pivot_disc/R1.MP4"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--template-px", type=int, default=176)
    ap.add_argument("--seed", default=None, help="default: the dot tracker's centre dot on frame 0")
    args = ap.parse_args()
    dots, _ = track_video(R1, TrackParams(colour=PRESETS["dark"]))
    seed = args.seed or f"{dots['m0_x_px'].iloc[0]:.2f},{dots['m0_y_px'].iloc[0]:.2f}"
    df, summary = track_video_template(R1, seed, params=TemplateParams(template_px=args.template_px))
    print(summary.text())
    ok = (df["status"] == "tracked").to_numpy().copy()
    ok[0] = False
    ref = dots["theta_deg"].to_numpy()
    raw = (df["theta_deg"].to_numpy() - ref)[ok]
    d = np.abs(raw)
    w = np.abs((raw + 180.0) % 360.0 - 180.0)  # modulo whole turns
    n = len(df)
    st = df["status"].value_counts()
    print(f"seed {seed}, {args.template_px} px: tracked {st.get('tracked', 0)}/{n} "
          f"({100 * st.get('tracked', 0) / n:.1f} %), interpolated {st.get('interpolated', 0)}, lost {st.get('lost', 0)}")
    if len(d):
        print(f"|theta - theta_dots| on tracked frames: median {np.median(d):.2f} deg, 95th pct "
              f"{np.percentile(d, 95):.2f} deg, max {d.max():.2f} deg; {(d > 2).sum()} frames > 2 deg")
        print(f"the same modulo whole turns: median {np.median(w):.2f} deg, 95th pct {np.percentile(w, 95):.2f} deg, "
              f"max {w.max():.2f} deg; {(w > 2).sum()} frames > 2 deg; frames whose turn count differs: "
              f"{int((np.abs(np.round(raw / 360.0)) > 0).sum())}")
        sc, mg = df["match_score"].to_numpy()[ok], df["match_ratio"].to_numpy()[ok]
        print(f"tracked frames: match_score p1/p5/p50 {np.percentile(sc, [1, 5, 50]).round(3).tolist()}, "
              f"match_ratio p1/p5/p50 {np.percentile(mg, [1, 5, 50]).round(3).tolist()}")


if __name__ == "__main__":
    main()
