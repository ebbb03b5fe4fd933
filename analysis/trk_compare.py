"""rotrack's θ against θ from hand-clicked Tracker tracks, frame by frame.

:func:`compare_trk` compares a theta table (rotrack's, or any tracker's
``theta.csv``) with θ from two ``PointMass`` tracks of a ``.trk``;
:func:`run_compare` tracks the ``.trk``'s video first (or reads a given
theta table); :func:`format_stats` is the paragraph for a person.
Alignment and statistics: docs/tracker-interop.md.
"""

from __future__ import annotations

import math
import os
from typing import Any, Iterable, Sequence

import numpy as np
import pandas as pd

from rotrack.analysis.trk import TrkFile, as_trkfile, read_trk, theta_from_tracks
from rotrack.errors import InputError

__all__ = ["frame_ranges", "compare_trk", "run_compare", "format_stats", "parse_track_names"]

# --------------------------------------------------------------------------- compare
def frame_ranges(frames: Iterable[int]) -> list[tuple[int, int]]:
    """Sorted frame numbers -> inclusive runs ``[(first, last), ...]``."""
    out: list[tuple[int, int]] = []
    for f in sorted(int(x) for x in frames):
        if out and f == out[-1][1] + 1:
            out[-1] = (out[-1][0], f)
        elif not out or f != out[-1][1]:
            out.append((f, f))
    return out


def _ranges_text(r: Sequence[tuple[int, int]], limit: int = 8) -> str:
    parts = [f"{a}" if a == b else f"{a}-{b}" for a, b in r[:limit]]
    if len(r) > limit:
        parts.append(f"... ({len(r) - limit} more runs)")
    return ", ".join(parts) if parts else "none"


def compare_trk(
    trk_path: TrkFile | str | os.PathLike,
    *,
    tracks: tuple[str, str] = ("A", "B"),
    auto_df: pd.DataFrame | None,
    statuses: Sequence[str] = ("tracked", "interpolated"),
    world: bool = False,
    auto_error: str | None = None,
) -> tuple[pd.DataFrame, dict]:
    """Frame-by-frame difference between rotrack's θ and θ from two Tracker tracks.

    Alignment: both θ series are relative to their own first frame (rotrack's
    to its first tracked frame, the Tracker one to the first frame both
    tracks are marked), and the direction A→B need not be the direction of
    rotrack's dot 0 → dot 1.  So each is re-zeroed at the **first frame both
    sides have** (``align_frame``): diff = (θ_auto − θ_auto[align]) −
    (θ_ref − θ_ref[align]).  Frames are matched by frame number.

    Parameters
    ----------
    trk_path : TrkFile or path
    tracks : (a, b)
        Track names; θ_ref = direction from a to b (:func:`theta_from_tracks`).
    auto_df : DataFrame or None
        rotrack's table (``frame, time_s, theta_deg, status`` ...); rows with
        a status in ``statuses`` and a finite θ are used.  None: no automatic
        θ (e.g. the tracker found no pattern).
    statuses : sequence of str
        Which rotrack statuses count (default tracked and interpolated).
    world : bool
        θ_ref in Tracker's world frame instead of the image.
    auto_error : str or None
        Why ``auto_df`` is None/empty (stored in the stats, shown by
        :func:`format_stats`).

    Returns
    -------
    per_frame : DataFrame
        One row per frame either side has: ``frame, tracker_time_s, time_s,
        theta_ref_deg, theta_auto_deg, status, diff_deg, side`` with side
        ``both`` / ``ref_only`` / ``auto_only``; θ columns aligned (0 at
        ``align_frame``; where there is no common frame each side is relative
        to its own first frame and ``diff_deg`` is empty).
    stats : dict
        ``trk, tracks, n_ref, n_auto, n_common, align_frame, offset_deg`` (raw
        θ_auto − θ_ref at align_frame), ``rmse_deg, max_abs_deg,
        max_abs_frame, mean_deg`` (NaN / None without common frames),
        ``n_ref_only, ref_only_ranges, n_auto_only, auto_only_ranges``
        (inclusive frame runs), ``auto_error``.
    """
    trk = as_trkfile(trk_path)
    a, b = tracks
    ref = theta_from_tracks(trk, a, b, world=world)
    if auto_df is None or len(auto_df) == 0:
        auto = pd.DataFrame({"frame": pd.Series(dtype="int64"), "time_s": pd.Series(dtype=float),
                             "theta_auto_deg": pd.Series(dtype=float), "status": pd.Series(dtype=object)})
    else:
        for col in ("frame", "theta_deg"):
            if col not in auto_df.columns:
                raise InputError(f"auto table: no column {col!r} (expected rotrack's theta table)")
        sel = np.isfinite(auto_df["theta_deg"].to_numpy(dtype=float))
        if "status" in auto_df.columns:
            sel &= auto_df["status"].isin(list(statuses)).to_numpy()
        auto = auto_df.loc[sel].copy()
        auto = pd.DataFrame({
            "frame": auto["frame"].astype("int64").to_numpy(),
            "time_s": auto["time_s"].to_numpy(dtype=float) if "time_s" in auto else np.nan,
            "theta_auto_deg": auto["theta_deg"].to_numpy(dtype=float),
            "status": auto["status"].to_numpy() if "status" in auto else "tracked",
        })
    ref = ref.rename(columns={"theta_deg": "theta_ref_deg"})
    pf = ref.merge(auto, on="frame", how="outer", indicator=True).sort_values("frame").reset_index(drop=True)
    pf["side"] = pf["_merge"].map({"both": "both", "left_only": "ref_only", "right_only": "auto_only"}).astype(str)
    pf = pf.drop(columns="_merge")
    pf["frame"] = pf["frame"].astype("int64")
    # Tracker time exists for every frame (clip formula)
    pf["tracker_time_s"] = trk.time_s(pf["frame"].to_numpy())

    both = pf["side"] == "both"
    n_common = int(both.sum())
    stats: dict[str, Any] = {
        "trk": str(trk.path),
        "tracks": (a, b),
        "frame": "world" if world else "image",
        "n_ref": int(len(ref)),
        "n_auto": int(len(auto)),
        "n_common": n_common,
        "align_frame": None,
        "offset_deg": float("nan"),
        "rmse_deg": float("nan"),
        "max_abs_deg": float("nan"),
        "max_abs_frame": None,
        "mean_deg": float("nan"),
        "auto_error": auto_error,
    }
    pf["diff_deg"] = np.nan
    if n_common:
        f0 = int(pf.loc[both, "frame"].iloc[0])
        row0 = pf.loc[pf["frame"] == f0].iloc[0]
        r0, a0 = float(row0["theta_ref_deg"]), float(row0["theta_auto_deg"])
        pf["theta_ref_deg"] = pf["theta_ref_deg"] - r0
        pf["theta_auto_deg"] = pf["theta_auto_deg"] - a0
        d = (pf["theta_auto_deg"] - pf["theta_ref_deg"]).where(both)
        pf["diff_deg"] = d
        dd = d[both].to_numpy(dtype=float)
        k = int(np.argmax(np.abs(dd)))
        stats.update(
            align_frame=f0,
            offset_deg=a0 - r0,
            rmse_deg=float(np.sqrt(np.mean(dd**2))),
            max_abs_deg=float(abs(dd[k])),
            max_abs_frame=int(pf.loc[both, "frame"].iloc[k]),
            mean_deg=float(np.mean(dd)),
        )
    ref_only = pf.loc[pf["side"] == "ref_only", "frame"].tolist()
    auto_only = pf.loc[pf["side"] == "auto_only", "frame"].tolist()
    stats.update(
        n_ref_only=len(ref_only),
        ref_only_ranges=frame_ranges(ref_only),
        n_auto_only=len(auto_only),
        auto_only_ranges=frame_ranges(auto_only),
    )
    cols = ["frame", "tracker_time_s", "time_s", "theta_ref_deg", "theta_auto_deg", "status", "diff_deg", "side"]
    return pf[cols], stats


def _roi_from_clicks(trk: TrkFile, names: Sequence[str], margin_px: float, size: tuple[int, int]) -> tuple[int, int, int, int]:
    xs = np.concatenate([trk.track(n).data["x_px"].to_numpy() for n in names])
    ys = np.concatenate([trk.track(n).data["y_px"].to_numpy() for n in names])
    w, h = size
    x0 = int(max(0, math.floor(xs.min() - margin_px)))
    y0 = int(max(0, math.floor(ys.min() - margin_px)))
    x1 = int(min(w, math.ceil(xs.max() + margin_px)))
    y1 = int(min(h, math.ceil(ys.max() + margin_px)))
    return (x0, y0, x1 - x0, y1 - y0)


def parse_track_names(text: str | Sequence[str], *, at_least: int = 2, at_most: int | None = 2,
                      option: str = "--tracks") -> tuple[str, ...]:
    """``"A,B"`` (or a sequence of names) -> a tuple of distinct, non-empty track names.

    Raises
    ------
    InputError
        Fewer than ``at_least`` or more than ``at_most`` names, an empty name,
        or a name given twice (θ from a track to itself is undefined).
    """
    parts = [p.strip() for p in text.split(",")] if isinstance(text, str) else [str(p).strip() for p in text]
    want = f"{at_least}" if at_most == at_least else f"{at_least} or more"
    if len(parts) < at_least or (at_most is not None and len(parts) > at_most) or not all(parts):
        example = ",".join("ABCDEFG"[:max(at_least, 2)])
        raise InputError(f"{option}: got {text!r}, expected {want} track names separated by commas (e.g. {example})")
    for k, n in enumerate(parts):
        if n in parts[:k]:
            raise InputError(f"{option}: got {text!r}: track {n!r} is named twice; expected {want} different tracks")
    return tuple(parts)


def click_distance(trk: TrkFile | str | os.PathLike, tracks: Sequence[str], auto_df: pd.DataFrame | None) -> dict:
    """How far rotrack's pattern is from the clicked points, px (image).

    On every frame where all ``tracks`` are clicked and rotrack measured at
    least one marker (``m{i}_x_px, m{i}_y_px``), the distance between the
    centre of the clicked points and the centre of rotrack's measured markers.

    Returns
    -------
    dict
        ``n_frames`` (frames compared), ``median_px``, ``max_px`` (NaN when no
        frame has both), ``clicks_span_px``: the median distance between the
        first two tracks' clicks (the size of what was clicked).
    """
    from rotrack.analysis.outputs import marker_ids

    trk = as_trkfile(trk)
    datas = [trk.track(n).data.set_index("frame") for n in tracks]
    common = datas[0].index
    for d in datas[1:]:
        common = common.intersection(d.index)
    cx = np.mean([d.loc[common, "x_px"].to_numpy(float) for d in datas], axis=0)
    cy = np.mean([d.loc[common, "y_px"].to_numpy(float) for d in datas], axis=0)
    span = np.hypot(datas[0].loc[common, "x_px"].to_numpy(float) - datas[1].loc[common, "x_px"].to_numpy(float),
                    datas[0].loc[common, "y_px"].to_numpy(float) - datas[1].loc[common, "y_px"].to_numpy(float))
    out = {"n_frames": 0, "median_px": float("nan"), "max_px": float("nan"),
           "clicks_span_px": float(np.median(span)) if len(span) else float("nan")}
    ids = [] if auto_df is None else marker_ids(auto_df)
    if not ids or not len(common):
        return out
    a = auto_df.drop_duplicates("frame").set_index("frame")
    fr = common.intersection(a.index)
    if not len(fr):
        return out
    mx = np.column_stack([a.loc[fr, f"m{i}_x_px"].to_numpy(float) for i in ids])
    my = np.column_stack([a.loc[fr, f"m{i}_y_px"].to_numpy(float) for i in ids])
    seen = np.isfinite(mx) & np.isfinite(my)
    has = seen.any(axis=1)
    if not has.any():
        return out
    with np.errstate(invalid="ignore"):
        ax = np.nanmean(np.where(seen, mx, np.nan)[has], axis=1)
        ay = np.nanmean(np.where(seen, my, np.nan)[has], axis=1)
    pos = common.get_indexer(fr[has])
    d = np.hypot(ax - cx[pos], ay - cy[pos])
    out.update(n_frames=int(d.size), median_px=float(np.median(d)), max_px=float(np.max(d)))
    return out


def run_compare(
    trk_path: str | os.PathLike,
    tracks: tuple[str, str] | str,
    *,
    theta: pd.DataFrame | str | os.PathLike | None = None,
    colour: str = "red",
    roi: tuple[int, int, int, int] | str | None = None,
    params=None,
    world: bool = False,
    far_px: float | None = None,
) -> tuple[pd.DataFrame, dict]:
    """Compare θ from two tracks of a .trk with rotrack's θ: a given theta table, or the .trk's video tracked now.

    Parameters
    ----------
    trk_path : path
    tracks : (a, b) or "A,B"
        Two different PointMass tracks (θ = direction a → b).
    theta : DataFrame, path or None
        An existing theta table (``theta.csv`` or ``.parquet`` of any rotrack
        tracker, e.g. a ``--seed`` run, or of ``import-trk``): compared as
        it is, nothing is tracked and ``colour``/``roi``/``params`` are not
        used.  None: the .trk's video is tracked with rotrack.
    colour : str
        ``--colour`` value (preset, ``hsv:...`` or colour file).
    roi : (x, y, w, h), "x,y,w,h", "clicks" or None
        Region rotrack searches; ``"clicks"``: the bounding box of the two
        tracks' clicked points plus 60 px.
    params : TrackParams or None
        Other tracker settings (colour and roi above override its fields).
    world : bool
        θ of the clicks in Tracker's world axes instead of the image.
    far_px : float or None
        rotrack's pattern counts as far from the clicks when the median
        distance between the clicks' centre and the pattern's centre exceeds
        this, px; None: the larger of 30 px and the clicked points' span
        (the median distance between the two tracks).

    Returns
    -------
    per_frame, stats : as :func:`compare_trk`; ``stats`` also holds
    ``video``, ``colour``, ``roi``, ``auto_summary`` (rotrack's summary
    text; None with ``theta``), ``theta_source`` (the table's path,
    ``"table"`` or ``"tracked"``), ``click_distance`` (:func:`click_distance`),
    ``far_px`` and ``far`` (True when the pattern is far from the clicks: the
    comparison then measures something else than the clicked object).  When
    rotrack's tracking raises an InputError (typically: no marker pattern
    found), the comparison is still made with no automatic θ: ``n_common``
    = 0, every clicked frame ``ref_only`` and the message in
    ``stats["auto_error"]`` (the caller decides the exit status).

    Raises
    ------
    InputError
        Bad .trk, unknown or repeated track, missing video (when tracking),
        an image-sequence video (rotrack reads video files only), bad colour
        or ROI, an unreadable theta table.
    """
    from dataclasses import replace

    tracks = parse_track_names(tracks) if isinstance(tracks, str) else parse_track_names(list(tracks))
    stats_extra: dict[str, Any] = {}
    auto_df, auto_error = None, None
    if theta is not None:
        from rotrack.analysis.outputs import read_theta_table

        trk = read_trk(trk_path, check_video=False)
        for n in tracks:
            trk.track(n)
        if isinstance(theta, pd.DataFrame):
            auto_df, source = theta, "table"
        else:
            auto_df, source = read_theta_table(theta), str(theta)
        stats_extra.update(video=None if trk.video_path is None else str(trk.video_path), colour=None, roi=None,
                           auto_summary=None, theta_source=source)
    else:
        from rotrack.tracker.colour import parse_colour
        from rotrack.tracker.track import TrackParams, track_video
        from rotrack.tracker.video import probe

        trk = read_trk(trk_path)
        for n in tracks:
            trk.track(n)
        if trk.is_image_sequence:
            raise InputError(
                f"{trk.path}: its video is an image sequence ({trk.video_path.name}); rotrack tracks video files only"
            )
        info = probe(trk.video_path)
        if isinstance(roi, str):
            if roi.strip().lower() == "clicks":
                roi = _roi_from_clicks(trk, tracks, 60.0, (info.width, info.height))
            else:
                try:
                    vals = tuple(int(float(v)) for v in roi.split(","))
                except ValueError:
                    vals = ()
                if len(vals) != 4:
                    raise InputError(f"--roi: got {roi!r}, expected x,y,w,h or 'clicks'")
                roi = vals
        base = params if params is not None else TrackParams()
        p = replace(base, colour=parse_colour(colour), roi=tuple(roi) if roi is not None else base.roi)
        if p.roi is not None:
            rx, ry, rw, rh = p.roi
            if rx < 0 or ry < 0 or rx + rw > info.width or ry + rh > info.height:
                raise InputError(f"--roi: {rx},{ry},{rw},{rh} is outside the {info.width}x{info.height} frame of {trk.video_path}")
        summary_text = None
        try:
            auto_df, summary = track_video(trk.video_path, p)
            summary_text = summary.text()
        except InputError as exc:
            auto_error = str(exc)
        stats_extra.update(video=str(trk.video_path), colour=p.colour.name, roi=p.roi, auto_summary=summary_text,
                           theta_source="tracked")
    per_frame, stats = compare_trk(trk, tracks=tracks, auto_df=auto_df, world=world, auto_error=auto_error)
    dist = click_distance(trk, tracks, auto_df)
    limit = float(far_px) if far_px is not None else max(30.0, dist["clicks_span_px"] if math.isfinite(dist["clicks_span_px"]) else 0.0)
    stats.update(stats_extra, click_distance=dist, far_px=limit,
                 far=bool(math.isfinite(dist["median_px"]) and dist["median_px"] > limit))
    return per_frame, stats


def format_stats(stats: dict) -> str:
    """A short paragraph for a person from :func:`compare_trk`'s stats."""
    a, b = stats["tracks"]
    lines = [f"{stats['trk']}: theta from {a!r} -> {b!r} ({stats.get('frame', 'image')} frame), "
             f"{stats['n_ref']} clicked frames; rotrack: {stats['n_auto']} frames with theta"]
    if stats.get("colour") is not None:
        lines[0] += f" (colour {stats['colour']}, roi {stats.get('roi') or 'whole frame'})"
    elif stats.get("theta_source") not in (None, "tracked"):
        lines[0] += f" (from {stats['theta_source']})"
    if stats.get("auto_error"):
        lines.append(f"rotrack tracking failed: {stats['auto_error']}")
    if stats["n_common"]:
        lines.append(
            f"{stats['n_common']} common frames, aligned at frame {stats['align_frame']}: "
            f"RMSE {stats['rmse_deg']:.2f} deg, max |diff| {stats['max_abs_deg']:.2f} deg "
            f"(frame {stats['max_abs_frame']}), mean diff {stats['mean_deg']:+.2f} deg"
        )
    else:
        lines.append("0 common frames: no comparison possible (no frame has both a clicked and a rotrack theta)")
    lines.append(f"only clicked: {stats['n_ref_only']} frames ({_ranges_text(stats['ref_only_ranges'])})")
    lines.append(f"only rotrack: {stats['n_auto_only']} frames ({_ranges_text(stats['auto_only_ranges'])})")
    dist = stats.get("click_distance")
    if dist and dist["n_frames"]:
        where = (f"rotrack's pattern centre is {dist['median_px']:.0f} px (median; max {dist['max_px']:.0f} px) "
                 f"from the clicks' centre over {dist['n_frames']} frames")
        if stats.get("far"):
            lines.append(f"warning: {where}, more than {stats['far_px']:.0f} px: rotrack is following something else "
                         "than the clicked object, so the numbers above do not compare the same motion")
        else:
            lines.append(where)
    return "\n".join(lines)
