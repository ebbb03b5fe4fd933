"""Score distributions of the template tracker: true matches against background.

Run:  python benchmarks/template_scores.py [--work DIR] [--png FILE] [--csv FILE]

For every frame of a few scenes, each seed's template is measured
(:meth:`rotrack.tracker.template.TemplateTracker.probe`, the tracker's own
search: coarse bank + fine alignment + competing peak) at places whose truth
is known:

* ``true``: at the print's true position and angle (narrow bank around the
  true θ), on frames where the print is visible;
* ``hidden``: at the print's true position, whole circle of angles, on
  frames where a textured finger hides it (what the tracker sees there);
  ``hidden/narrow`` the same with the narrow bank around the true θ;
* ``background``: at random places of the frame away from the prints, the
  plate and the look-alike, whole circle (``bg/narrow``: at other random
  places, narrow bank around the true θ);
* ``lookalike``: at the identical cross printed on the background, whole
  circle (a match any per-frame test must pass: the motion gate and the
  seeds' geometry have to reject it);

on generated scenes (tests/printed_scenes.py: the plate over a brick wall
and over random texture, templates of 48 and 72 px; the speckled disc) and on
the Diabolo clip (../shared/realdata; seeds on the clicked ends, templates
cut on frame 0 and on frame 40): ``true`` where the clicks are, ``near``
(and ``near/narrow``) 40-90 px from the diabolo (the thrower's hand and arm, the wall beside it),
``background`` elsewhere on the wall.

Prints, per scene kind and label, the 5th/50th/95th/99th percentiles of the
three quantities the acceptance tests use — ``score`` (fine correlation),
``peak - background`` (coarse peak above the template's seed-frame
background level) and ``margin`` (coarse peak above the best competing peak)
— and how many of each label pass the default thresholds.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import tests.printed_scenes as S  # noqa: E402
from rotrack.tracker.video import write_video  # noqa: E402
from rotrack.tracker.template import TemplateParams, TemplateTracker  # noqa: E402
from rotrack.tracker.video import VideoReader  # noqa: E402

R1 = ROOT.parent / "shared/realdata/phystrack_pivot_disc/R1.MP4"
DIABOLO = ROOT.parent / "shared/realdata/tracker_diabolo/DiaboloChallengeUniOvi_Diabolo Rotation around CM.trk"


COLS = ("score", "above_bg", "margin", "bg_ratio", "comp_ratio")


def _row(scene, label, k, m, tr, truth_xy=None, truth_deg=None):
    if m is None:
        return None
    d = dict(scene=scene, label=label, seed=k, score=m.score, peak=m.peak, competitor=m.competitor,
             background=tr.backgrounds[k], edge=m.edge, aligned=m.aligned)
    d["above_bg"] = m.peak - d["background"]
    d["margin"] = m.peak - m.competitor
    # the same comparisons as ratios of "distances" 1 - correlation (a squared distance between
    # normalised patches): how many times farther the competitor / the background is than the match
    d["bg_ratio"] = (1.0 - d["background"]) / max(1.0 - m.peak, 1e-6)
    d["comp_ratio"] = (1.0 - m.competitor) / max(1.0 - m.peak, 1e-6)
    if truth_xy is not None:
        d["dpos_px"] = float(np.hypot(*(m.xy - truth_xy)))
    if truth_deg is not None:
        d["dtheta_deg"] = float((m.angle_deg - truth_deg + 180) % 360 - 180)
    return d


def _random_places(rng, n, avoid, min_dist, size, pad):
    w, h = size
    out = []
    while len(out) < n:
        p = rng.uniform([pad, pad], [w - pad, h - pad])
        if all(np.hypot(*(p - a)) >= min_dist for a in avoid):
            out.append(p)
    return out


def plate_rows(work: Path, background: str, template_px: int) -> list[dict]:
    truth = S.plate_truth(lookalike=(300.0, 110.0, 35.0))
    path = work / f"plate_{background}.mp4"
    if not path.exists():
        bg = S.brick_wall() if background == "brick" else S.random_texture()
        rng = np.random.default_rng(5)
        write_video(path, (S.render_plate(f, truth, bg, rng=rng) for f in range(len(truth.theta_deg))), fps=30.0,
                    crf=20)
    scene = f"plate/{background}/{template_px}px"
    p = TemplateParams(template_px=template_px)
    tr = TemplateTracker([truth.cross[0], truth.pin[0]], p, (S.W, S.H))
    rng = np.random.default_rng(11)
    rows = []
    lx, ly, _ = truth.lookalike
    pad = template_px / 2 + p.margin + 2
    for fr in VideoReader(path):
        f = fr.index
        if f == 0:
            tr.update(fr)
            continue
        th = truth.theta_deg[f]
        for k, (xy, vis) in enumerate([(truth.cross[f], truth.cross_visible[f]), (truth.pin[f], truth.pin_visible[f])]):
            inside = pad <= xy[0] <= S.W - pad and pad <= xy[1] <= S.H - pad
            if vis:
                rows.append(_row(scene, "true", k, tr.probe(fr, k, xy, angle_deg=th), tr, xy, th))
            elif inside and k == 0 and f in truth.finger:
                rows.append(_row(scene, "hidden", k, tr.probe(fr, k, xy), tr))
                rows.append(_row(scene, "hidden/narrow", k, tr.probe(fr, k, xy, angle_deg=th), tr))
            if f % 4 == 0:
                rows.append(_row(scene, "lookalike", k, tr.probe(fr, k, (lx, ly)), tr))
            # the plate's own corners and the prints (wherever they are) are avoided
            avoid = [truth.cross[f], truth.pin[f], truth.centre[f], (lx, ly)]
            for j, q in enumerate(_random_places(rng, 2, avoid, 75.0 + template_px / 2, (S.W, S.H), pad)):
                if j == 0:
                    rows.append(_row(scene, "background", k, tr.probe(fr, k, q), tr))
                else:
                    rows.append(_row(scene, "bg/narrow", k, tr.probe(fr, k, q, angle_deg=th), tr))
    return [r for r in rows if r is not None]


def disc_rows(work: Path) -> list[dict]:
    n = 150
    k_ = np.arange(n, dtype=np.float64)
    theta = np.concatenate([[0.0], np.cumsum(np.full(n - 1, 2.5))])
    box = (205, 145, 275, 215)  # hides the pinwheel
    occ = {k: box for k in range(60, 80)}
    path = work / "disc.mp4"
    if not path.exists():
        rng = np.random.default_rng(5)
        write_video(path, (S.render_disc(t, occlude=occ.get(k), rng=rng) for k, t in enumerate(theta)), fps=30.0,
                    crf=20)
    scene = "disc/48px"
    tr = TemplateTracker([(S.CX, S.CY), (S.CX + S.CROSS_R, S.CY)], TemplateParams(), (S.W, S.H))
    rng = np.random.default_rng(12)
    rows = []
    for fr in VideoReader(path):
        f = fr.index
        if f == 0:
            tr.update(fr)
            continue
        th = theta[f]
        cross = np.array(S._pt(S.CROSS_R, 0.0, np.radians(th)))
        for k, xy in enumerate([np.array([S.CX, S.CY]), cross]):
            if k == 0 and f in occ:
                rows.append(_row(scene, "hidden", k, tr.probe(fr, k, xy), tr))
                rows.append(_row(scene, "hidden/narrow", k, tr.probe(fr, k, xy, angle_deg=th), tr))
            else:
                rows.append(_row(scene, "true", k, tr.probe(fr, k, xy, angle_deg=th), tr, xy, th))
            # speckled disc away from both prints (texture that turns with the object)
            r = rng.uniform(55, 75)
            a = np.radians(th) + rng.uniform(0.8, 2 * np.pi - 0.8)
            q = (S.CX + r * np.cos(a), S.CY - r * np.sin(a))
            if np.hypot(q[0] - cross[0], q[1] - cross[1]) > 70:
                rows.append(_row(scene, "background", k, tr.probe(fr, k, q), tr))
                rows.append(_row(scene, "bg/narrow", k, tr.probe(fr, k, q, angle_deg=th), tr))
    _ = k_
    return [r for r in rows if r is not None]


def diabolo_rows(seed_frame: int) -> list[dict]:
    from rotrack.analysis.trk import read_trk, theta_from_tracks

    trk = read_trk(DIABOLO)
    a = trk.track("masa A").data.set_index("frame")
    b = trk.track("masa B").data.set_index("frame")
    ref = theta_from_tracks(trk, "masa A", "masa B").set_index("frame")["theta_deg"]
    ref = ref - ref.loc[seed_frame]
    seeds = [(a.loc[seed_frame].x_px, a.loc[seed_frame].y_px), (b.loc[seed_frame].x_px, b.loc[seed_frame].y_px)]
    reader = VideoReader(trk.video_path)
    w, h = reader.info.width, reader.info.height
    p = TemplateParams()
    tr = TemplateTracker(seeds, p, (w, h), seed_frames=seed_frame)
    scene = f"diabolo/seed{seed_frame}"
    rng = np.random.default_rng(13)
    pad = p.template_px / 2 + p.margin + 2
    rows = []
    for fr in reader:
        f = fr.index
        if f < seed_frame:
            continue
        if f == seed_frame:
            tr.update(fr)
            continue
        if f not in ref.index:
            continue
        ends = [np.array([a.loc[f].x_px, a.loc[f].y_px]), np.array([b.loc[f].x_px, b.loc[f].y_px])]
        mid = (ends[0] + ends[1]) / 2
        for k, xy in enumerate(ends):
            if not (pad <= xy[0] <= w - pad and pad <= xy[1] <= h - pad):
                continue
            rows.append(_row(scene, "true", k, tr.probe(fr, k, xy, angle_deg=ref.loc[f]), tr, xy, ref.loc[f]))
            ang = rng.uniform(0, 2 * np.pi)
            q = mid + rng.uniform(40, 90) * np.array([np.cos(ang), np.sin(ang)])
            if pad <= q[0] <= w - pad and pad <= q[1] <= h - pad:
                rows.append(_row(scene, "near", k, tr.probe(fr, k, q), tr))
                rows.append(_row(scene, "near/narrow", k, tr.probe(fr, k, q, angle_deg=ref.loc[f]), tr))
            for j, q in enumerate(_random_places(rng, 2, [mid], 150.0, (w, h), pad)):
                if j == 0:
                    rows.append(_row(scene, "background", k, tr.probe(fr, k, q), tr))
                else:
                    rows.append(_row(scene, "bg/narrow", k, tr.probe(fr, k, q, angle_deg=ref.loc[f]), tr))
    return [r for r in rows if r is not None]


def r1_rows(template_px: int = 176) -> list[dict]:
    """R1 (real): true matches only (the frame is too small for background windows of this template)."""
    from rotrack.tracker.colour import PRESETS
    from rotrack.tracker.track import TrackParams, track_video

    dots, _ = track_video(R1, TrackParams(colour=PRESETS["dark"]))
    c = dots[["m0_x_px", "m0_y_px"]].to_numpy()
    theta = dots["theta_deg"].to_numpy()
    reader = VideoReader(R1)
    tr = TemplateTracker([c[0]], TemplateParams(template_px=template_px), (reader.info.width, reader.info.height))
    rows = []
    for fr in reader:
        f = fr.index
        if f == 0:
            tr.update(fr)
        elif f % 3 == 0:
            rows.append(_row(f"R1/{template_px}px", "true", 0, tr.probe(fr, 0, c[f], angle_deg=theta[f]), tr, c[f],
                             theta[f]))
    return [r for r in rows if r is not None]


#: threshold lines drawn on the histograms (the defaults in use), by column
THRESHOLD_LINES: dict = {}


def passes(df: pd.DataFrame, p: TemplateParams) -> pd.Series:
    return ((df["score"] >= p.min_score) & (df["bg_ratio"] >= p.min_background_ratio)
            & (df["comp_ratio"] >= p.min_competitor_ratio) & ~df["edge"] & df["aligned"])


def report(df: pd.DataFrame, p: TemplateParams) -> str:
    lines = []
    q = [1, 5, 50, 95, 99]
    head = f"{'scene':24s} {'label':13s} {'n':>5s}  " + "  ".join(
        f"{c + ' p' + '/'.join(map(str, q)):>30s}" for c in COLS) + "   pass"
    lines.append(head)
    df = df.assign(kind=df["scene"].str.split("/").str[0])
    for (scene, label), g in df.groupby(["scene", "label"], sort=False):
        cells = []
        for c in COLS:
            v = np.percentile(g[c], q)
            cells.append(f"{' '.join(f'{x:5.3g}' for x in v):>30s}")
        ok = passes(g, p)
        lines.append(f"{scene:24s} {label:13s} {len(g):5d}  " + "  ".join(cells) + f"   {100 * ok.mean():5.1f} %")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", default=None, help="folder for the generated videos (default: a temporary one)")
    ap.add_argument("--png", default=None, help="write histograms to this PNG")
    ap.add_argument("--csv", default=None, help="write every measurement to this CSV")
    args = ap.parse_args()
    work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="template-scores-"))
    work.mkdir(parents=True, exist_ok=True)
    rows = []
    for bg in ("brick", "random"):
        for t in (48, 72):
            rows += plate_rows(work, bg, t)
    rows += disc_rows(work)
    if R1.exists():
        rows += r1_rows()
    if DIABOLO.exists():
        rows += diabolo_rows(0)
        rows += diabolo_rows(40)
    else:
        print(f"(no Diabolo: {DIABOLO} absent)")
    df = pd.DataFrame(rows)
    if args.csv:
        df.to_csv(args.csv, index=False)
    p = TemplateParams()
    print(f"thresholds: min_score {p.min_score}, min_background_ratio {p.min_background_ratio}, "
          f"min_competitor_ratio {p.min_competitor_ratio}")
    THRESHOLD_LINES.update(bg_ratio=p.min_background_ratio, comp_ratio=p.min_competitor_ratio)
    print(report(df, p))
    tr = df[df["label"] == "true"]
    if "dpos_px" in tr:
        far = tr[(tr["dpos_px"] > 3) & ~tr["scene"].str.startswith("diabolo")]
        print(f"generated 'true' probes whose best match is > 3 px from the truth: {len(far)} of "
              f"{int((~tr['scene'].str.startswith('diabolo')).sum())}")
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        kinds = [("generated", ~df["scene"].str.match("diabolo|R1")), ("real: R1 + Diabolo", df["scene"].str.match("diabolo|R1"))]
        fig, axes = plt.subplots(2, 5, figsize=(22, 7))
        thr = {"score": p.min_score, "above_bg": None, "margin": None, "bg_ratio": None, "comp_ratio": None}
        thr.update(THRESHOLD_LINES)
        for r, (name, sel) in enumerate(kinds):
            for c, col in enumerate(COLS):
                ax = axes[r, c]
                ratio = col.endswith("ratio")
                bins = np.logspace(-0.3, 3, 70) if ratio else np.linspace(-0.2 if col == "score" else -0.6, 1.0, 65)
                for label in ("true", "hidden", "hidden/narrow", "background", "bg/narrow", "near", "near/narrow",
                              "lookalike"):
                    v = df.loc[sel & (df["label"] == label), col]
                    if len(v):
                        ax.hist(np.clip(v, bins[0], bins[-1]), bins=bins, histtype="step", density=not ratio,
                                label=f"{label} ({len(v)})")
                if ratio:
                    ax.set_xscale("log")
                if thr.get(col) is not None:
                    ax.axvline(thr[col], color="k", ls="--", lw=1)
                ax.set_title(f"{name}: {col}")
                ax.legend(fontsize=6)
        fig.tight_layout()
        fig.savefig(args.png, dpi=90)
        print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
