"""What every streaming tracker shares: the per-frame log, gap filling, the run summary.

Both trackers (:mod:`rotrack.tracker.track`, coloured dots, and
:mod:`rotrack.tracker.template`, seeded printed markers) feed frames one at a
time and record one row per frame in a :class:`FrameLog`; at the end the log
becomes the theta table (columns: docs/theta-csv.md) with short gaps filled
by :func:`interpolate_gaps`, and :func:`summarise` reports the run.  A tracker
*holds* a FrameLog (composition); nothing here knows how a frame is measured.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Callable, Iterable, Protocol, Sequence

import numpy as np

__all__ = ["STATUSES", "FrameLog", "interpolate_gaps", "TrackSummary", "run_frames", "summarise", "write_track_json"]

#: The values of theta.csv's ``status`` column, in this order (a categorical).
STATUSES = ("tracked", "interpolated", "lost")


def interpolate_gaps(
    time_s: np.ndarray, theta_deg: np.ndarray, status: np.ndarray, *, max_gap_frames: int
) -> tuple[np.ndarray, np.ndarray]:
    """Fill runs of at most ``max_gap_frames`` lost frames between two tracked frames.

    θ is interpolated linearly in time; the filled frames get the status
    ``interpolated``.  Longer runs, and runs at the start or end, stay
    ``lost`` with θ NaN.

    Parameters
    ----------
    time_s, theta_deg : ndarray (N,) float
        Frame times, s, and θ, degrees (NaN where not measured).
    status : ndarray (N,) of str
        ``tracked`` / ``lost`` per frame.
    max_gap_frames : int
        Longest run filled; 0 fills nothing.

    Returns
    -------
    theta_deg, status : ndarray (N,)
        New arrays; the inputs are not modified.

    Examples
    --------
    >>> th, st = interpolate_gaps(np.arange(4.0), np.array([0.0, np.nan, np.nan, 3.0]),
    ...                           np.array(["tracked", "lost", "lost", "tracked"], object), max_gap_frames=2)
    >>> th.tolist(), st.tolist()
    ([0.0, 1.0, 2.0, 3.0], ['tracked', 'interpolated', 'interpolated', 'tracked'])
    """
    theta = np.array(theta_deg, dtype=np.float64)
    status = np.array(status, dtype=object)
    if max_gap_frames <= 0:
        return theta, status
    t = np.asarray(time_s, dtype=np.float64)
    tracked = np.flatnonzero(status == "tracked")
    for a, b in zip(tracked[:-1], tracked[1:]):
        if 1 < b - a <= max_gap_frames + 1:
            sl = slice(a + 1, b)
            theta[sl] = np.interp(t[sl], [t[a], t[b]], [theta[a], theta[b]])
            status[sl] = "interpolated"
    return theta, status


class FrameLog:
    """One row per processed frame, accumulated while a tracker streams.

    Parameters
    ----------
    extra : iterable of str
        Names of tracker-specific float columns recorded with every row (e.g.
        ``match_score``); they follow the marker columns in the table.

    Notes
    -----
    Rows are appended in frame order with :meth:`add` (which returns the
    row's position).  :meth:`set_row` rewrites a row once a later frame has
    decided about it (a pattern verified over several frames);
    :meth:`unmark_from` turns rows back into ``lost`` (a tentative pattern
    that was not confirmed); :meth:`flag_last` sets the reader's flags of
    the last row.  :meth:`table` builds the DataFrame once, at the end.
    """

    def __init__(self, *, extra: Iterable[str] = ()) -> None:
        self.extra = tuple(extra)
        self._rows: list[list] = []
        self._xy: list[np.ndarray | None] = []
        self._extra: list[tuple] = []
        self._flags: list[tuple[bool, bool]] = []

    def __len__(self) -> int:
        return len(self._rows)

    def add(self, index: int, time_s: float, status: str, theta_deg: float, dots_used: int,
            residual_px: float, xy: np.ndarray | None = None, *, theta_sd_deg: float = np.nan,
            damaged: bool = False, time_estimated: bool = False, **extra: float) -> int:
        """Record frame ``index``: its status, θ (deg, NaN if lost), markers used, fit residual (px),
        marker positions ``xy`` (M, 2) px (NaN rows for unseen markers; None when lost), the θ
        uncertainty (deg), the reader's flags and the ``extra`` columns named at construction
        (missing ones are NaN).  Returns the row's position."""
        self._rows.append([index, time_s, theta_deg, status, dots_used, residual_px, theta_sd_deg])
        self._xy.append(xy)
        self._flags.append((bool(damaged), bool(time_estimated)))
        if self.extra:
            self._extra.append(tuple(float(extra.get(k, np.nan)) for k in self.extra))
        return len(self._rows) - 1

    def set_row(self, pos: int, status: str, theta_deg: float, dots_used: int, residual_px: float,
                xy: np.ndarray | None, *, theta_sd_deg: float = np.nan) -> None:
        """Rewrite the measurement of the row at position ``pos`` (frame, time and flags stay)."""
        row = self._rows[pos]
        row[2], row[3], row[4], row[5], row[6] = theta_deg, status, dots_used, residual_px, theta_sd_deg
        self._xy[pos] = xy

    def status(self, pos: int) -> str:
        """The status of the row at position ``pos``."""
        return self._rows[pos][3]

    def frame(self, pos: int) -> int:
        """The frame index of the row at position ``pos``."""
        return self._rows[pos][0]

    def replace_from(self, pos: int, other: "FrameLog") -> None:
        """Replace the rows from position ``pos`` on by ``other``'s rows (a log of the same frames from there).

        Used when one of several trackers that followed the same frames is
        chosen: its rows become this log's.
        """
        if len(self._rows) - pos != len(other._rows) or self.extra != other.extra:
            raise ValueError(f"FrameLog.replace_from: {len(other._rows)} rows of {other.extra} for "
                             f"{len(self._rows) - pos} rows of {self.extra}")
        self._rows[pos:] = [list(r) for r in other._rows]
        self._xy[pos:] = list(other._xy)
        self._flags[pos:] = list(other._flags)
        if self.extra:
            self._extra[pos:] = list(other._extra)

    def flag_last(self, *, damaged: bool = False, time_estimated: bool = False) -> None:
        """Set the reader's flags (``Frame.damaged``, ``Frame.time_estimated``) of the last row."""
        if self._rows:
            self._flags[-1] = (bool(damaged), bool(time_estimated))

    def unmark_from(self, frame_index: int) -> None:
        """Set every row from ``frame_index`` on back to ``lost`` (θ, residual, positions cleared)."""
        k = len(self._rows)
        while k > 0 and self._rows[k - 1][0] >= frame_index:
            k -= 1
        for j in range(k, len(self._rows)):
            self.set_row(j, "lost", np.nan, 0, np.nan, None)
            if self.extra:
                self._extra[j] = tuple(np.nan for _ in self.extra)

    def table(self, *, n_markers: int, max_gap_frames: int, lost_reasons: Sequence[str] | None = None):
        """The per-frame table (docs/theta-csv.md), short gaps interpolated.

        Columns: ``frame, time_s, theta_deg, status, dots_used, residual_px,
        theta_sd_deg``, then ``m{i}_x_px, m{i}_y_px`` for ``i < n_markers``
        (measured positions, NaN where not seen), then the ``extra`` columns,
        then ``lost_reason`` when ``lost_reasons`` (one str per row: the gate
        that rejected the row's measurement, '' none) is given -- '' on
        tracked rows -- then ``damaged`` and ``time_estimated`` (0/1).
        """
        import pandas as pd  # local: the streaming loop itself needs no pandas

        if not self._rows:
            raise ValueError("FrameLog.table: no frames were recorded")
        frame, time_s, theta, status, used, res, sd = map(np.array, zip(*self._rows))
        time_s = time_s.astype(np.float64)
        theta, status = interpolate_gaps(time_s, theta.astype(np.float64), status.astype(object),
                                         max_gap_frames=max_gap_frames)
        df = pd.DataFrame(
            {
                "frame": frame.astype(np.int64),
                "time_s": time_s,
                "theta_deg": theta,
                "status": pd.Categorical(status, categories=STATUSES),
                "dots_used": used.astype(np.int64),
                "residual_px": res.astype(np.float64),
                "theta_sd_deg": sd.astype(np.float64),
            }
        )
        if n_markers:
            xy = np.full((len(self._xy), n_markers, 2), np.nan)
            for k, p in enumerate(self._xy):
                if p is not None:
                    xy[k] = p
            for i in range(n_markers):
                df[f"m{i}_x_px"] = xy[:, i, 0]
                df[f"m{i}_y_px"] = xy[:, i, 1]
        if self.extra:
            vals = np.asarray(self._extra, np.float64).reshape(len(self._rows), len(self.extra))
            for j, name in enumerate(self.extra):
                df[name] = vals[:, j]
        if lost_reasons is not None:
            if len(lost_reasons) != len(self._rows):
                raise ValueError(f"FrameLog.table: {len(lost_reasons)} lost_reasons for {len(self._rows)} rows")
            df["lost_reason"] = np.where(status == "tracked", "", np.asarray(lost_reasons, dtype=object))
        flags = np.asarray(self._flags, np.int64).reshape(len(self._rows), 2)
        df["damaged"] = flags[:, 0]
        df["time_estimated"] = flags[:, 1]
        return df


#: Plausibility limits of the summary's warnings (documented in docs/track-json.md).
STILL_THETA_DEG = 1.0  # θ range below which a long clip "barely moves"
STILL_CLIP_S = 10.0  # ... when the clip is at least this long
FAR_FROM_ACTIVITY = 0.25  # pattern farther than this fraction of the frame diagonal from the activity
MANY_REJECTED = 0.10  # rejected measurements on more than this fraction of the frames


@dataclass(frozen=True)
class TrackSummary:
    """What a tracking run found (for the CLI's closing paragraph, ``track.json`` and tests).

    Attributes
    ----------
    path : str
        The video.
    n_frames, n_tracked, n_interpolated, n_lost : int
        Rows of the table, by status.
    n_dots : int
        Markers in the pattern (dots, or seeds for the template tracker).
    dot_radius_px : float
        Marker size, px: the dots' radius (``marker_kind`` ``"dots"``), or
        half the template side (``"templates"``).
    first_tracked_frame : int
    theta_min_deg, theta_max_deg : float
        Range of θ over the measured frames, degrees.
    elapsed_s : float
        Wall time of the run, s.
    truncated : str or None
        The reader's one-line message when decoding stopped early.
    marker_kind : str
        ``"dots"`` (coloured dots) or ``"templates"`` (the template tracker:
        ``n_dots`` seeds, ``dot_radius_px`` half the template side).
    position_px : (float, float) or None
        Median position of the markers' centroid over the tracked frames, px.
    span_px : float
        Median largest distance between two markers, px (NaN for one marker).
    moved_px : float
        Largest distance of the markers' centroid from ``position_px``, px.
    max_step_deg : float
        Largest |θ change| between two consecutive frames that are both
        ``tracked``, degrees; ``max_step_frame`` is the later of the two.
    max_step_frame : int or None
    rejected : tuple of (str, int)
        Frames whose measurement a gate rejected, by gate (see
        docs/track-json.md); zero counts are left out.
    damaged_ranges : tuple of (int, int)
        Inclusive frame ranges the reader could not decode.
    time_warning : str or None
        The reader's line when frame times had to be estimated.
    n_time_estimated : int
        Frames whose time was estimated.
    frame_size : (int, int) or None
        Width, height of the video, px.
    activity_px : (float, float) or None
        Centre of the frame-to-frame change over the clip (sampled frames), px.
    warnings : tuple of str
        One line each: something in the run looks implausible.
    details : str
        More sentences about the markers, appended to :meth:`text` (the
        template tracker: template size, seed frames, match scores, rejections).
    """

    path: str
    n_frames: int
    n_tracked: int
    n_interpolated: int
    n_lost: int
    n_dots: int
    dot_radius_px: float
    first_tracked_frame: int
    theta_min_deg: float
    theta_max_deg: float
    elapsed_s: float
    truncated: str | None
    marker_kind: str = "dots"
    position_px: tuple[float, float] | None = None
    span_px: float = float("nan")
    moved_px: float = float("nan")
    max_step_deg: float = float("nan")
    max_step_frame: int | None = None
    rejected: tuple[tuple[str, int], ...] = ()
    damaged_ranges: tuple[tuple[int, int], ...] = ()
    time_warning: str | None = None
    n_time_estimated: int = 0
    frame_size: tuple[int, int] | None = None
    activity_px: tuple[float, float] | None = None
    warnings: tuple[str, ...] = ()
    details: str = ""

    @property
    def frames_per_s(self) -> float:
        """Processing rate of the run, frames per wall-clock second (not the video's rate)."""
        return self.n_frames / self.elapsed_s if self.elapsed_s > 0 else float("nan")

    @property
    def tracked_fraction(self) -> float:
        return self.n_tracked / self.n_frames if self.n_frames else 0.0

    @property
    def n_rejected(self) -> int:
        return sum(n for _, n in self.rejected)

    def text(self) -> str:
        """One paragraph for a person (``truncated``, the time warning and ``warnings`` are reported separately)."""
        if self.marker_kind == "templates":
            what = (f"{self.n_dots} template{'s' if self.n_dots != 1 else ''} "
                    f"({2 * self.dot_radius_px:.0f} px) seeded on frame {self.first_tracked_frame}")
        else:
            what = (f"{self.n_dots}-dot pattern (dot radius {self.dot_radius_px:.1f} px) first found on frame "
                    f"{self.first_tracked_frame}")
        where = ""
        if self.position_px is not None:
            where = f" at ({self.position_px[0]:.0f}, {self.position_px[1]:.0f}) px"
            if np.isfinite(self.span_px):
                where += f", span {self.span_px:.0f} px"
            if np.isfinite(self.moved_px):
                where += f", moving up to {self.moved_px:.0f} px from there"
        rej = ""
        if self.rejected:
            rej = "; rejected measurements: " + ", ".join(f"{n} {g}" for g, n in self.rejected)
        step = ""
        if self.max_step_frame is not None:
            step = f", largest frame-to-frame step {self.max_step_deg:.2f} deg (frame {self.max_step_frame})"
        dmg = ""
        if self.damaged_ranges:
            n = sum(b - a + 1 for a, b in self.damaged_ranges)
            dmg = f"; {n} damaged frame(s) (" + ", ".join(
                f"{a}" if a == b else f"{a}-{b}" for a, b in self.damaged_ranges) + ")"
        return (
            f"{self.path}: {self.n_frames} frames, {what}{where}; "
            f"{self.n_tracked} tracked ({100 * self.tracked_fraction:.1f} %), "
            f"{self.n_interpolated} interpolated, {self.n_lost} lost{rej}{dmg}; "
            f"theta from {self.theta_min_deg:.2f} to {self.theta_max_deg:.2f} deg{step}; "
            f"processed at {self.frames_per_s:.0f} frames/s ({self.elapsed_s:.1f} s)."
            + (f" {self.details}" if self.details else "")
        )

    def to_dict(self) -> dict:
        """The facts of ``track.json`` (docs/track-json.md): plain JSON types, NaN as None."""

        def num(v, nd=3):
            return None if v is None or not np.isfinite(v) else round(float(v), nd)

        def pair(p, nd=1):
            return None if p is None else [num(p[0], nd), num(p[1], nd)]

        return {
            "video": self.path,
            "frames": self.n_frames,
            "tracked": self.n_tracked,
            "interpolated": self.n_interpolated,
            "lost": self.n_lost,
            "markers": {"kind": self.marker_kind, "count": self.n_dots,
                        ("radius_px" if self.marker_kind == "dots" else "half_size_px"): num(self.dot_radius_px, 2)},
            "first_tracked_frame": self.first_tracked_frame,
            "position_px": pair(self.position_px),
            "span_px": num(self.span_px, 1),
            "moved_px": num(self.moved_px, 1),
            "theta_min_deg": num(self.theta_min_deg),
            "theta_max_deg": num(self.theta_max_deg),
            "max_step_deg": num(self.max_step_deg),
            "max_step_frame": self.max_step_frame,
            "rejected": dict(self.rejected),
            "damaged_ranges": [list(r) for r in self.damaged_ranges],
            "time_estimated_frames": self.n_time_estimated,
            "time_warning": self.time_warning,
            "truncated": self.truncated,
            "frame_size_px": None if self.frame_size is None else list(self.frame_size),
            "activity_px": pair(self.activity_px),
            "warnings": list(self.warnings),
            "processed_frames_per_s": num(self.frames_per_s, 1),
            "elapsed_s": num(self.elapsed_s, 3),
        }


class _Updatable(Protocol):
    def update(self, frame) -> str: ...


def run_frames(tracker: _Updatable, reader, progress: Callable[[int, int | None], None] | None = None) -> None:
    """Run every frame of ``reader`` (a :class:`rotrack.tracker.video.VideoReader`) through
    ``tracker.update``, calling ``progress(frames_done, frames_expected)`` every 16 frames and at the end.

    Damaged placeholders (``frame.damaged``) are passed on too: a tracker's
    ``update`` must record them ``lost`` without asking for pixels.  The
    reader's flags of every frame are copied into the tracker's
    :class:`FrameLog` (``tracker.log``) after its update.
    """
    expected = reader.info.n_frames
    log = getattr(tracker, "log", None)
    for fr in reader:
        tracker.update(fr)
        if log is not None and (fr.damaged or fr.time_estimated):
            log.flag_last(damaged=fr.damaged, time_estimated=fr.time_estimated)
        if progress is not None and fr.index % 16 == 0:
            progress(fr.index + 1, expected)
    if progress is not None:
        progress(reader.frames_read, expected)


def _location(df, n_markers: int):
    """Centroid position (median), span and largest excursion of the markers over the tracked rows."""
    tracked = (df["status"] == "tracked").to_numpy()
    if not n_markers or not tracked.any() or "m0_x_px" not in df.columns:
        return None, float("nan"), float("nan")
    xy = np.stack([df[[f"m{i}_x_px", f"m{i}_y_px"]].to_numpy(np.float64)[tracked] for i in range(n_markers)], axis=1)
    with np.errstate(invalid="ignore"):
        c = np.nanmean(xy, axis=1) if n_markers > 1 else xy[:, 0]
    c = c[np.isfinite(c).all(axis=1)]
    if not len(c):
        return None, float("nan"), float("nan")
    pos = np.median(c, axis=0)
    moved = float(np.max(np.hypot(*(c - pos).T)))
    span = float("nan")
    if n_markers > 1:
        d = np.hypot(xy[:, :, None, 0] - xy[:, None, :, 0], xy[:, :, None, 1] - xy[:, None, :, 1])
        with np.errstate(invalid="ignore"):
            big = np.nanmax(d.reshape(len(d), -1), axis=1) if np.isfinite(d).any() else np.array([np.nan])
        big = big[np.isfinite(big)]
        span = float(np.median(big)) if len(big) else float("nan")
    return (float(pos[0]), float(pos[1])), span, moved


def _max_step(df):
    th = df["theta_deg"].to_numpy(np.float64)
    ok = (df["status"] == "tracked").to_numpy()
    both = ok[1:] & ok[:-1] & (np.diff(df["frame"].to_numpy()) == 1)
    if not both.any():
        return float("nan"), None
    step = np.where(both, np.abs(np.diff(th)), -1.0)
    k = int(np.argmax(step))
    return float(step[k]), int(df["frame"].iloc[k + 1])


def summarise(df, *, path, n_markers: int, marker_radius_px: float, first_tracked_frame: int,
              truncated: str | None, t_start: float, marker_kind: str = "dots",
              rejected: dict | None = None, damaged_ranges=(), time_warning: str | None = None,
              frame_size: tuple[int, int] | None = None, activity_px=None,
              details: str = "", warnings: Iterable[str] = ()) -> TrackSummary:
    """The :class:`TrackSummary` of a finished run (``t_start``: its ``time.perf_counter()`` start).

    The location facts (position, span, movement, largest step) are read off
    the table's tracked rows; ``warnings`` are derived from all facts (see
    docs/track-json.md for the limits), after the tracker's own ``warnings``
    (lines it found doubtful itself, e.g. an ambiguity it could not decide).
    """
    counts = df["status"].value_counts()
    th = df["theta_deg"].dropna()
    pos, span, moved = _location(df, n_markers)
    step, step_frame = _max_step(df)
    rej = tuple((k, int(v)) for k, v in (rejected or {}).items() if v)
    n_est = int(df["time_estimated"].sum()) if "time_estimated" in df.columns else 0
    s = TrackSummary(
        path=str(path),
        n_frames=len(df),
        n_tracked=int(counts.get("tracked", 0)),
        n_interpolated=int(counts.get("interpolated", 0)),
        n_lost=int(counts.get("lost", 0)),
        n_dots=n_markers,
        dot_radius_px=float(marker_radius_px),
        first_tracked_frame=int(first_tracked_frame),
        theta_min_deg=float(th.min()) if len(th) else float("nan"),
        theta_max_deg=float(th.max()) if len(th) else float("nan"),
        elapsed_s=time.perf_counter() - t_start,
        truncated=truncated,
        marker_kind=marker_kind,
        position_px=pos,
        span_px=span,
        moved_px=moved,
        max_step_deg=step,
        max_step_frame=step_frame,
        rejected=rej,
        damaged_ranges=tuple((int(a), int(b)) for a, b in damaged_ranges),
        time_warning=time_warning,
        n_time_estimated=n_est,
        frame_size=None if frame_size is None else (int(frame_size[0]), int(frame_size[1])),
        activity_px=None if activity_px is None else (float(activity_px[0]), float(activity_px[1])),
        details=details,
    )
    duration = float(df["time_s"].iloc[-1] - df["time_s"].iloc[0]) if len(df) > 1 else 0.0
    return replace(s, warnings=tuple(warnings) + _warnings(s, duration))


def _warnings(s: TrackSummary, duration_s: float) -> tuple[str, ...]:
    out = []
    if s.n_tracked >= 2 and np.isfinite(s.theta_max_deg) and duration_s >= STILL_CLIP_S:
        rng = s.theta_max_deg - s.theta_min_deg
        if rng < STILL_THETA_DEG:
            out.append(f"theta changed by only {rng:.2f} deg over the {duration_s:.0f} s clip: "
                       "is the pattern really on the object?")
    if s.position_px is not None and s.activity_px is not None and s.frame_size is not None:
        diag = float(np.hypot(*s.frame_size))
        d = float(np.hypot(s.position_px[0] - s.activity_px[0], s.position_px[1] - s.activity_px[1]))
        if d > FAR_FROM_ACTIVITY * diag:
            out.append(f"the pattern at ({s.position_px[0]:.0f}, {s.position_px[1]:.0f}) px is {d:.0f} px from "
                       f"where the video changes most ({s.activity_px[0]:.0f}, {s.activity_px[1]:.0f}) px: "
                       "is it on the moving object? (--roi restricts the search)")
    if s.n_frames and s.n_rejected > MANY_REJECTED * s.n_frames:
        out.append(f"{s.n_rejected} of {s.n_frames} frames had a measurement rejected ("
                   + ", ".join(f"{n} {g}" for g, n in s.rejected) + "): look-alike blobs or a poor colour?")
    return tuple(out)


def write_track_json(summary: TrackSummary, path):
    """Write ``summary`` as ``track.json`` (docs/track-json.md), atomically; returns the path."""
    import json
    from pathlib import Path

    from rotrack.fileio import atomic_open

    path = Path(path)
    with atomic_open(path, "w") as fh:
        json.dump(summary.to_dict(), fh, indent=2, allow_nan=False)
        fh.write("\n")
    return path
