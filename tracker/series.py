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
from dataclasses import dataclass
from typing import Callable, Iterable, Protocol

import numpy as np

__all__ = ["STATUSES", "FrameLog", "interpolate_gaps", "TrackSummary", "run_frames", "summarise"]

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
    Rows are appended in frame order with :meth:`add`.  :meth:`unmark_from`
    turns rows back into ``lost`` (a tentative pattern that was not
    confirmed).  :meth:`table` builds the DataFrame once, at the end.
    """

    def __init__(self, *, extra: Iterable[str] = ()) -> None:
        self.extra = tuple(extra)
        self._rows: list[tuple] = []
        self._xy: list[np.ndarray | None] = []
        self._extra: list[tuple] = []

    def __len__(self) -> int:
        return len(self._rows)

    def add(self, index: int, time_s: float, status: str, theta_deg: float, dots_used: int,
            residual_px: float, xy: np.ndarray | None = None, **extra: float) -> None:
        """Record frame ``index``: its status, θ (deg, NaN if lost), markers used, fit residual (px),
        marker positions ``xy`` (M, 2) px (NaN rows for unseen markers; None when lost) and the
        ``extra`` columns named at construction (missing ones are NaN)."""
        self._rows.append((index, time_s, theta_deg, status, dots_used, residual_px))
        self._xy.append(xy)
        if self.extra:
            self._extra.append(tuple(float(extra.get(k, np.nan)) for k in self.extra))

    def unmark_from(self, frame_index: int) -> None:
        """Set every row from ``frame_index`` on back to ``lost`` (θ, residual, positions cleared)."""
        k = len(self._rows)
        while k > 0 and self._rows[k - 1][0] >= frame_index:
            k -= 1
        for j in range(k, len(self._rows)):
            self._rows[j] = (self._rows[j][0], self._rows[j][1], np.nan, "lost", 0, np.nan)
            self._xy[j] = None
            if self.extra:
                self._extra[j] = tuple(np.nan for _ in self.extra)

    def table(self, *, n_markers: int, max_gap_frames: int):
        """The per-frame table (docs/theta-csv.md), short gaps interpolated.

        Columns: ``frame, time_s, theta_deg, status, dots_used, residual_px``,
        then ``m{i}_x_px, m{i}_y_px`` for ``i < n_markers`` (measured
        positions, NaN where not seen), then the ``extra`` columns.
        """
        import pandas as pd  # local: the streaming loop itself needs no pandas

        if not self._rows:
            raise ValueError("FrameLog.table: no frames were recorded")
        frame, time_s, theta, status, used, res = map(np.array, zip(*self._rows))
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
        return df


@dataclass(frozen=True)
class TrackSummary:
    """What a tracking run found (for the CLI's closing paragraph and tests).

    Attributes
    ----------
    path : str
        The video.
    n_frames, n_tracked, n_interpolated, n_lost : int
        Rows of the table, by status.
    n_dots : int
        Markers in the pattern (dots, or seeds for the template tracker).
    dot_radius_px : float
        The dots' radius, px (template tracker: half the template side).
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
    details: str = ""

    @property
    def frames_per_s(self) -> float:
        """Processing rate of the run, frames per wall-clock second (not the video's rate)."""
        return self.n_frames / self.elapsed_s if self.elapsed_s > 0 else float("nan")

    @property
    def tracked_fraction(self) -> float:
        return self.n_tracked / self.n_frames if self.n_frames else 0.0

    def text(self) -> str:
        """One paragraph for a person (``truncated`` is reported separately)."""
        if self.marker_kind == "templates":
            what = (f"{self.n_dots} template{'s' if self.n_dots != 1 else ''} "
                    f"({2 * self.dot_radius_px:.0f} px) seeded on frame {self.first_tracked_frame}")
        else:
            what = (f"{self.n_dots}-dot pattern (dot radius {self.dot_radius_px:.1f} px) first found on frame "
                    f"{self.first_tracked_frame}")
        return (
            f"{self.path}: {self.n_frames} frames, {what}; "
            f"{self.n_tracked} tracked ({100 * self.tracked_fraction:.1f} %), "
            f"{self.n_interpolated} interpolated, {self.n_lost} lost; "
            f"theta from {self.theta_min_deg:.2f} to {self.theta_max_deg:.2f} deg; "
            f"processed at {self.frames_per_s:.0f} frames/s ({self.elapsed_s:.1f} s)."
            + (f" {self.details}" if self.details else "")
        )


class _Updatable(Protocol):
    def update(self, frame) -> str: ...


def run_frames(tracker: _Updatable, reader, progress: Callable[[int, int | None], None] | None = None) -> None:
    """Run every frame of ``reader`` (a :class:`rotrack.tracker.video.VideoReader`) through
    ``tracker.update``, calling ``progress(frames_done, frames_expected)`` every 16 frames and at the end."""
    expected = reader.info.n_frames
    for fr in reader:
        if fr.damaged:   # no pixels: until the trackers record placeholders as lost rows, they get no row
            continue
        tracker.update(fr)
        if progress is not None and fr.index % 16 == 0:
            progress(fr.index + 1, expected)
    if progress is not None:
        progress(reader.frames_read, expected)


def summarise(df, *, path, n_markers: int, marker_radius_px: float, first_tracked_frame: int,
              truncated: str | None, t_start: float, marker_kind: str = "dots", details: str = "") -> TrackSummary:
    """The :class:`TrackSummary` of a finished run (``t_start``: its ``time.perf_counter()`` start)."""
    counts = df["status"].value_counts()
    th = df["theta_deg"].dropna()
    return TrackSummary(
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
        details=details,
    )
