"""Tracks clicked (or fixed) in Tracker back into a rotrack theta table (``rotrack import-trk``).

The round trip: ``rotrack track`` → ``rotrack export-trk`` (one PointMass
``m0, m1, …`` per dot) → fix frames in Tracker → ``rotrack import-trk
FILE.trk --tracks m0,m1,m2`` → a ``theta.csv`` with the same columns and
statuses as the tracker's, so everything downstream (``compare-trk``,
``overlay``, plots) reads it unchanged.

θ is computed the way the dot tracker computes it (:mod:`rotrack.tracker.track`):
the rigid fit (:func:`rotrack.tracker.pattern.rigid_fit`) of the clicked
points of a frame to the same points on the *reference frame* — the first
frame where every named track is clicked — so exporting rotrack's own
track and importing it again gives back the same θ.  Conventions:
docs/conventions.md (image px, θ in degrees, CCW on screen positive,
unwrapped, 0 on the reference frame); format: docs/tracker-interop.md.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

from rotrack.analysis.trk import TrkFile, as_trkfile
from rotrack.analysis.trk_compare import parse_track_names
from rotrack.errors import InputError

__all__ = ["ImportSummary", "theta_from_trk", "import_trk", "video_frame_times"]


@dataclass(frozen=True)
class ImportSummary:
    """What :func:`theta_from_trk` made.

    Attributes
    ----------
    trk : str
        The .trk file.
    tracks : tuple of str
        The tracks, in marker order: track ``tracks[i]`` is marker ``m{i}``.
    n_frames, n_tracked : int
        Rows of the table; rows with θ (>= 2 of the tracks clicked).
    reference_frame : int
        The first frame where every track is clicked (θ = 0 there).
    time_source : str
        ``"video"`` (presentation timestamps of the .trk's video) or
        ``"tracker"`` (Tracker's clip times: the video was not readable).
    theta_min_deg, theta_max_deg : float
    """

    trk: str
    tracks: tuple[str, ...]
    n_frames: int
    n_tracked: int
    reference_frame: int
    time_source: str
    theta_min_deg: float
    theta_max_deg: float

    def text(self) -> str:
        names = ", ".join(f"m{i} = {n!r}" for i, n in enumerate(self.tracks))
        return (
            f"{self.trk}: {self.n_frames} frames, {self.n_tracked} with theta from the clicks (tracked), "
            f"{self.n_frames - self.n_tracked} lost; reference frame {self.reference_frame}; "
            f"theta from {self.theta_min_deg:.2f} to {self.theta_max_deg:.2f} deg; markers {names}; "
            f"time_s from the {'video timestamps' if self.time_source == 'video' else 'Tracker clip times'}."
        )


def video_frame_times(path: str | os.PathLike) -> np.ndarray:
    """Presentation times of every frame of a video, s, relative to frame 0, in presentation order.

    Read from the packets' timestamps (no decoding), which is the order and
    the times :class:`rotrack.tracker.video.VideoReader` delivers for a file
    that decodes completely.
    """
    import av

    from rotrack.tracker.video import probe

    probe(path)  # one-line errors for missing / unreadable files
    with av.open(str(path)) as c:
        st = c.streams.video[0]
        tb = st.time_base
        pts = [p.pts for p in c.demux(st) if p.pts is not None and p.size > 0]
    if not pts:
        raise InputError(f"{path}: no frame timestamps in the video stream")
    t = np.sort(np.asarray(pts, dtype=np.float64)) * float(tb)
    return t - t[0]


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def theta_from_trk(
    trk: TrkFile | str | os.PathLike,
    tracks: Sequence[str] | str,
    *,
    times: str = "auto",
) -> tuple[pd.DataFrame, ImportSummary]:
    """A rotrack theta table from two or more clicked PointMass tracks.

    Parameters
    ----------
    trk : TrkFile or path
        The Tracker project.
    tracks : sequence of str or "A,B[,C…]"
        At least two different PointMass tracks, e.g. the dots of the stick
        (``m0,m1,m2`` after ``export-trk``) or its two ends.  Track
        ``tracks[i]`` becomes marker ``m{i}``.
    times : {"auto", "video", "tracker"}
        Where ``time_s`` comes from: the .trk's video (presentation
        timestamps relative to frame 0, as ``rotrack track`` writes them),
        Tracker's clip times (``(n − startframe)·delta_t``, mean frame
        duration, shifted so frame 0 is 0 — wrong for variable frame rates),
        or ``auto``: the video when it is readable, else Tracker's.

    Returns
    -------
    table : DataFrame
        One row per video frame (frames 0 … N−1; N = the video's frame count,
        or the last clicked frame + 1 without the video): ``frame, time_s,
        theta_deg, status, dots_used, residual_px, m{i}_x_px, m{i}_y_px``
        (docs/theta-csv.md).  Frames where at least two of the tracks are
        clicked are ``tracked`` with θ from the rigid fit of the clicked
        points to the reference frame; every other frame is ``lost`` (θ
        empty).  Nothing is interpolated.  ``m{i}`` holds the clicks of
        ``tracks[i]`` (image px), empty where not clicked.
    summary : ImportSummary

    Raises
    ------
    InputError
        Unreadable .trk, an unknown or repeated track, fewer than two names,
        no frame where every track is clicked, clicks beyond the video's
        last frame, ``times="video"`` without a readable video.
    """
    from rotrack.tracker.pattern import rigid_fit

    if times not in ("auto", "video", "tracker"):
        raise InputError(f"times: got {times!r}, expected 'auto', 'video' or 'tracker'")
    trk = as_trkfile(trk)
    names = parse_track_names(tracks if isinstance(tracks, str) else list(tracks), at_most=None)
    datas = [trk.track(n).data for n in names]
    last_click = max(int(d["frame"].max()) for d in datas if len(d)) if any(len(d) for d in datas) else -1
    if last_click < 0:
        raise InputError(f"{trk.path}: the tracks {', '.join(map(repr, names))} have no clicked frame")

    t_video = None
    if times in ("auto", "video"):
        if trk.video_path is not None and trk.video_path.is_file() and not trk.is_image_sequence:
            try:
                t_video = video_frame_times(trk.video_path)
            except InputError:
                if times == "video":
                    raise
        elif times == "video":
            raise InputError(f"{trk.path}: times='video' but its video is not a readable video file ({trk.video_path})")
    if t_video is not None:
        n = len(t_video)
        if last_click >= n:
            raise InputError(f"{trk.path}: frame {last_click} is clicked but the video {trk.video_path} has {n} frames")
        time_s, source = t_video, "video"
    else:
        n = last_click + 1
        time_s, source = trk.time_s(np.arange(n)) - trk.time_s(0), "tracker"

    m = len(names)
    xy = np.full((n, m, 2), np.nan)
    for i, d in enumerate(datas):
        fr = d["frame"].to_numpy(np.int64)
        xy[fr, i, 0] = d["x_px"].to_numpy(float)
        xy[fr, i, 1] = d["y_px"].to_numpy(float)
    seen = np.isfinite(xy).all(axis=2)
    full = np.flatnonzero(seen.all(axis=1))
    if not full.size:
        raise InputError(f"{trk.path}: no frame has every one of the tracks {', '.join(map(repr, names))} clicked; "
                         "θ needs a reference frame where all of them are")
    ref_frame = int(full[0])
    ref = xy[ref_frame]
    theta = np.full(n, np.nan)
    resid = np.full(n, np.nan)
    used = seen.sum(axis=1)
    rows = np.flatnonzero(used >= 2)
    raw = np.empty(len(rows))
    for k, f in enumerate(rows):
        s = seen[f]
        raw[k], _, resid[f] = rigid_fit(ref[s], xy[f, s])
    # unwrapped frame to frame (consecutive measured frames < 180° apart), 0 on the reference frame
    unwrapped = raw[0] + np.concatenate([[0.0], np.cumsum(_wrap(np.diff(raw)))]) if len(raw) else raw
    unwrapped -= unwrapped[np.searchsorted(rows, ref_frame)]
    theta[rows] = np.degrees(unwrapped)
    from rotrack.tracker.series import STATUSES

    status = np.where(used >= 2, "tracked", "lost")
    df = pd.DataFrame({
        "frame": np.arange(n, dtype=np.int64),
        "time_s": np.asarray(time_s, dtype=np.float64),
        "theta_deg": theta,
        "status": pd.Categorical(status, categories=STATUSES),
        "dots_used": np.where(used >= 2, used, 0).astype(np.int64),
        "residual_px": resid,
    })
    for i in range(m):
        df[f"m{i}_x_px"] = xy[:, i, 0]
        df[f"m{i}_y_px"] = xy[:, i, 1]
    th = theta[rows]
    summary = ImportSummary(
        trk=str(trk.path), tracks=tuple(names), n_frames=n, n_tracked=int(len(rows)), reference_frame=ref_frame,
        time_source=source, theta_min_deg=float(th.min()), theta_max_deg=float(th.max()),
    )
    return df, summary


def import_trk(path: str | os.PathLike, tracks: Sequence[str] | str, out: str | os.PathLike, *,
               times: str = "auto") -> tuple[Path, ImportSummary]:
    """:func:`theta_from_trk`, written to ``out`` (``theta.csv`` or ``theta.parquet``, atomically)."""
    from rotrack.analysis.outputs import write_theta_table

    df, summary = theta_from_trk(path, tracks, times=times)
    return write_theta_table(df, out), summary
