"""Streaming rigid-pattern tracker: θ(t) of the marker pattern, frame by frame.

θ is the in-image rotation of the pattern relative to the first tracked
frame, degrees, counter-clockwise on screen positive, unwrapped (see
docs/conventions.md).  ``time_s`` is the video's presentation time.

Per frame the tracker

1. predicts the dots' positions from the last pose and the last angular and
   linear velocity;
2. searches only a crop around that prediction (the whole frame, or the
   ``roi``, until the pattern is first found, or while it is lost);
3. gates candidate blobs by colour, size and shape
   (:func:`tracker.detect.find_blobs`), associates them to the predicted
   dots (Hungarian assignment within a gate), refines their centroids to
   sub-pixel precision (:func:`tracker.detect.refine_centroid`);
4. fits the reference pattern to the associated dots by least squares
   (:func:`tracker.pattern.rigid_fit`); with >= 2 dots and a residual below
   ``max_residual_px`` the frame is ``tracked``.

Frames where fewer than 2 dots are seen are ``lost``; a run of at most
``max_gap_frames`` lost frames between two tracked frames is filled by
linear interpolation in time and marked ``interpolated``.  Nothing else is
ever invented.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment

from rotrack.errors import InputError
from rotrack.validate import check_number, check_type, show
from rotrack.tracker.colour import PRESETS, ColourSpec
from rotrack.tracker.detect import BlobGate, find_blobs, refine_centroid
from rotrack.tracker.pattern import find_pattern, rigid_fit, rotation_matrix
from rotrack.tracker.series import STATUSES, FrameLog, TrackSummary, run_frames, summarise
from rotrack.tracker.video import Frame, VideoReader

__all__ = ["TrackParams", "TRACK_OPTIONS", "MANIFEST_KEYS", "PatternTracker", "track_video"]

@dataclass(frozen=True)
class TrackParams:
    """Tracker settings.

    Parameters
    ----------
    colour : ColourSpec
        Marker appearance (default: the ``red`` preset).
    roi : (x, y, w, h) or None
        Only this region of the frame is ever searched, px.
    n_dots : int or None
        Number of dots in the pattern (centre dot included); None: the
        largest collinear group found on the first frame.
    min_radius_px, max_radius_px : float or None
        Dot radius limits for finding the pattern, px.  ``max_radius_px``
        None: 4 % of the frame's short side (at least 6 px).  Once found,
        dots are gated to 0.5-2 x the pattern's own radius.
    max_elongation, min_fill : float
        Shape limits (see :class:`tracker.detect.BlobGate`).
    max_span_px : float or None
        Largest distance between pattern dots; None: 60 % of the short side.
    max_residual_px : float
        Largest rigid-fit RMS residual for a frame to be ``tracked``, px.
    max_gap_frames : int
        Longest run of lost frames filled by interpolation (documented
        maximum; 0 disables interpolation).
    reacquire_every : int
        Once lost for longer than ``max_gap_frames``, the whole frame (or
        roi) is searched only every this many frames (bounded cost after
        the object has flown out of view).
    point_map : callable or None
        Maps measured dot positions, image px ``(N, 2)``, to the object's
        plane (e.g. ``calibration.plane.PlaneMap.apply``: lens undistortion
        then a homography).  θ is then the rotation of the pattern *in that
        plane* (same handedness as the image, so CCW on screen stays
        positive); detection, gating and the residual stay in image px.
        None: θ in the image.
    confirm_frames : int
        A pattern found on a first frame is accepted only once it has been
        tracked on this many consecutive frames (including the first) with a
        rigid fit; otherwise those frames are set back to ``lost`` and the
        search goes on.  Guards against a passing hand or a cable forming a
        dot-like pair for an instant.  A video that ends during the
        confirmation keeps its frames.
    """

    colour: ColourSpec = field(default_factory=lambda: PRESETS["red"])
    roi: tuple[int, int, int, int] | None = None
    n_dots: int | None = None
    min_radius_px: float = 2.0
    max_radius_px: float | None = None
    max_elongation: float = 2.2
    min_fill: float = 0.7
    max_span_px: float | None = None
    max_residual_px: float = 2.0
    max_gap_frames: int = 6
    reacquire_every: int = 5
    confirm_frames: int = 10
    point_map: Callable[[np.ndarray], np.ndarray] | None = None

    def __post_init__(self) -> None:
        # Fields are named as fields; the CLI and the manifest rename them to
        # their option / key with rotrack.validate.named (TRACK_OPTIONS, MANIFEST_KEYS).
        check_type("colour", self.colour, ColourSpec, "a ColourSpec (e.g. parse_colour('red'))")
        if self.roi is not None:
            roi = self.roi
            if isinstance(roi, (str, bytes)) or not hasattr(roi, "__len__") or len(roi) != 4:
                raise InputError(f"roi = {show(roi)} is invalid: expected (x, y, w, h) in px")
            x, y = (check_number("roi", v, integer=True, ge=-1e5, le=1e5) for v in roi[:2])
            w, h = (check_number("roi", v, integer=True, gt=0, le=1e5) for v in roi[2:])
            object.__setattr__(self, "roi", (x, y, w, h))
        if self.n_dots is not None:
            object.__setattr__(self, "n_dots", check_number("n_dots", self.n_dots, integer=True, ge=2, le=1000))
        for name, lo in (("min_radius_px", 0.0), ("max_radius_px", 0.0), ("max_span_px", 0.0)):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, float(check_number(name, v, gt=lo, le=1e5, unit="px")))
        object.__setattr__(self, "max_elongation", float(check_number("max_elongation", self.max_elongation, ge=1)))
        object.__setattr__(self, "min_fill", float(check_number("min_fill", self.min_fill, gt=0, le=1)))
        object.__setattr__(self, "max_residual_px",
                           float(check_number("max_residual_px", self.max_residual_px, gt=0, unit="px")))
        object.__setattr__(self, "max_gap_frames",
                           check_number("max_gap_frames", self.max_gap_frames, integer=True, ge=0, le=1e9))
        object.__setattr__(self, "reacquire_every",
                           check_number("reacquire_every", self.reacquire_every, integer=True, ge=1, le=1e9))
        object.__setattr__(self, "confirm_frames",
                           check_number("confirm_frames", self.confirm_frames, integer=True, ge=1, le=1e9))
        if self.point_map is not None and not callable(self.point_map):
            raise InputError(f"point_map = {show(self.point_map)} is invalid: expected a function (N, 2) -> (N, 2) or None")


#: TrackParams field -> the ``rotrack track`` option that sets it (for messages, see rotrack.validate.named).
TRACK_OPTIONS = {"colour": "--colour", "roi": "--roi", "n_dots": "--dots", "max_gap_frames": "--max-gap"}
#: TrackParams field -> the experiment.toml key that sets it.
MANIFEST_KEYS = {"colour": "[markers] colour", "roi": "[markers] roi", "n_dots": "[markers] dots"}


def _wrap(a: float) -> float:
    return (a + np.pi) % (2 * np.pi) - np.pi


class PatternTracker:
    """Frame-by-frame tracker of one rigid marker pattern (state: the pose).

    Parameters
    ----------
    params : TrackParams
    frame_size : (width, height)
        Size of every frame, px.
    source : str
        Name used in error messages (the video's path).

    Notes
    -----
    Feed frames in order with :meth:`update`; collect the table with
    :meth:`table`.  Per-frame cost is bounded by the crop around the
    predicted pattern once it has been found.
    """

    def __init__(self, params: TrackParams, frame_size: tuple[int, int], *, source: str = "video") -> None:
        self.params = params
        self.width, self.height = int(frame_size[0]), int(frame_size[1])
        self.source = source
        short = min(self.width, self.height)
        self._max_r = params.max_radius_px or max(6.0, 0.04 * short)
        self._max_span = params.max_span_px or 0.6 * short
        self._acq_gate = BlobGate(params.min_radius_px, self._max_r, params.max_elongation, params.min_fill)
        x0, y0, x1, y1 = 0, 0, self.width, self.height
        if params.roi is not None:
            rx, ry, rw, rh = params.roi
            if rx < 0 or ry < 0 or rx + rw > self.width or ry + rh > self.height:
                raise InputError(
                    f"--roi: {rx},{ry},{rw},{rh} is outside the {self.width}x{self.height} frame of {source}"
                )
            x0, y0, x1, y1 = rx, ry, rx + rw, ry + rh
        self._bounds = (x0, y0, x1, y1)
        # pattern state
        self.ref: np.ndarray | None = None  # (N, 2) px, first tracked frame
        self._ref_c: np.ndarray | None = None  # centred reference
        self.radius = 0.0
        self._theta = 0.0  # unwrapped, rad
        self._theta_img_last = 0.0  # image θ of the last tracked frame, rad
        self._c = np.zeros(2)  # pattern centroid translation, px
        self._omega = 0.0
        self._vel = np.zeros(2)
        self._t_last = 0.0
        self._lost_run = 0
        self._track_gate: BlobGate | None = None
        self.first_tracked: int | None = None
        self._confirm_left = 0  # frames still needed to accept a new pattern
        self.log = FrameLog()  # one row per frame

    # ------------------------------------------------------------------ search
    def _search(self, frame: Frame, box: tuple[int, int, int, int], gate: BlobGate):
        """Blobs in ``box`` (x0, y0, x1, y1) and the BGR crop they were found in."""
        crop = frame.bgr(box)
        return find_blobs(crop, self.params.colour, gate, offset_xy=box[:2]), crop

    def _refine(self, crop: np.ndarray, origin, xy: np.ndarray, radius: np.ndarray) -> np.ndarray:
        out = np.full_like(xy, np.nan)
        o = np.asarray(origin[:2], np.float64)
        for k in range(len(xy)):
            r = refine_centroid(crop, xy[k] - o, float(radius[k]), self.params.colour)
            if r is not None:
                out[k] = np.asarray(r) + o
        return out

    def _acquire(self, frame: Frame) -> np.ndarray | None:
        """Find the pattern in the whole search region; dots in pattern order or None."""
        blobs, crop = self._search(frame, self._bounds, self._acq_gate)
        idx = find_pattern(blobs, n_dots=self.params.n_dots, max_span_px=self._max_span)
        if idx is None:
            return None
        xy = self._refine(crop, self._bounds, blobs.xy[idx], blobs.radius[idx])
        good = ~np.isnan(xy[:, 0])
        if good.sum() < 2:
            return None
        if self.ref is None:
            self.radius = float(np.median(blobs.radius[idx][good]))
            return xy[good]
        return xy if good.all() else None

    def _init_pattern(self, xy: np.ndarray) -> None:
        self.ref = xy.copy()
        self._ref_c = xy - xy.mean(0)
        r = self.radius
        self._track_gate = BlobGate(
            max(0.5 * r, 1.0), 2.0 * r + 1.0, self.params.max_elongation + 0.8, max(self.params.min_fill - 0.15, 0.3)
        )
        self._theta, self._c = 0.0, xy.mean(0)
        self._ref_plane = self._to_plane(xy)
        self._theta_plane = self._theta_img_last = 0.0
        # plane units per image px around the pattern: residuals are judged and
        # reported in (equivalent) image px whatever the plane's units
        span_img = np.linalg.norm(xy - xy.mean(0), axis=1).mean()
        span_pl = np.linalg.norm(self._ref_plane - self._ref_plane.mean(0), axis=1).mean()
        self._plane_scale = float(span_pl / span_img) if span_img > 0 else 1.0

    def _to_plane(self, xy: np.ndarray) -> np.ndarray:
        if self.params.point_map is None:
            return xy
        return np.asarray(self.params.point_map(np.asarray(xy, np.float64)), np.float64).reshape(-1, 2)

    # ------------------------------------------------------------------ update
    def update(self, frame: Frame) -> str:
        """Process the next frame; returns its status (``tracked`` or ``lost``).

        Parameters
        ----------
        frame : Frame
            From :class:`tracker.video.VideoReader`, or
            ``Frame.from_array(index, time_s, bgr)`` for an array.
        """
        index, time_s = frame.index, frame.time_s
        if self.ref is None:
            xy = self._acquire(frame)
            if xy is None:
                self._record(index, time_s, "lost", np.nan, 0, np.nan, None)
                return "lost"
            self._init_pattern(xy)
            self.first_tracked = index
            self._t_last = time_s
            self._confirm_left = self.params.confirm_frames - 1
            self._record(index, time_s, "tracked", 0.0, len(xy), 0.0, xy)
            return "tracked"

        dt = max(time_s - self._t_last, 1e-9)
        theta_p = self._theta + self._omega * dt
        c_p = self._c + self._vel * dt
        rot = rotation_matrix(theta_p)
        pred = self._ref_c @ rot.T + c_p
        step = np.max(np.hypot(*(pred - (self._ref_c @ rotation_matrix(self._theta).T + self._c)).T))
        lost = self._lost_run
        gate_r = (max(3.0 * self.radius, 6.0) + 0.5 * step) * (1 + lost)
        xy = None
        if lost <= self.params.max_gap_frames:
            xy = self._local(frame, pred, gate_r)
        elif (lost - self.params.max_gap_frames) % self.params.reacquire_every == 0:
            xy = self._reacquire(frame, theta_p)
        if xy is None:
            if self._confirm_left > 0:
                self._reject_tentative()
            else:
                self._lost_run += 1
            self._record(index, time_s, "lost", np.nan, 0, np.nan, None)
            return "lost"
        self._confirm_left = max(self._confirm_left - 1, 0)
        seen = ~np.isnan(xy[:, 0])
        theta_raw, t, res = rigid_fit(self.ref[seen], xy[seen])
        theta = theta_p + _wrap(theta_raw - theta_p)
        c_new = xy[seen].mean(0) - (self._ref_c[seen] @ rotation_matrix(theta).T).mean(0)
        if self._lost_run == 0:
            self._omega = (theta - self._theta) / dt
            self._vel = (c_new - self._c) / dt
        else:
            self._omega, self._vel = 0.0, np.zeros(2)
        self._theta, self._c, self._t_last, self._lost_run = theta, c_new, time_s, 0
        if self.params.point_map is not None:
            # θ in the object's plane, unwrapped against its own last value
            # plus the image's angular change (the two differ by a few degrees at most)
            th_plane, _, res_pl = rigid_fit(self._ref_plane[seen], self._to_plane(xy[seen]))
            res = res_pl / self._plane_scale
            guess = self._theta_plane + (theta - self._theta_img_last)
            self._theta_plane = guess + _wrap(th_plane - guess)
            out = self._theta_plane
        else:
            out = theta
        self._theta_img_last = theta
        self._record(index, time_s, "tracked", np.degrees(out), int(seen.sum()), res, xy)
        return "tracked"

    def _reject_tentative(self) -> None:
        """The pattern found was not confirmed: forget it, set its frames back to lost."""
        self.log.unmark_from(self.first_tracked)
        self.ref = self._ref_c = self._track_gate = None
        self.first_tracked, self._confirm_left, self._lost_run = None, 0, 0
        self._omega, self._vel = 0.0, np.zeros(2)

    def _local(self, frame: Frame, pred: np.ndarray, gate_r: float) -> np.ndarray | None:
        """Associate blobs near the prediction; (N, 2) with NaN for unseen dots, or None."""
        x0b, y0b, x1b, y1b = self._bounds
        pad = gate_r + 2 * self.radius + 2
        x0 = int(max(x0b, np.floor(pred[:, 0].min() - pad)))
        y0 = int(max(y0b, np.floor(pred[:, 1].min() - pad)))
        x1 = int(min(x1b, np.ceil(pred[:, 0].max() + pad) + 1))
        y1 = int(min(y1b, np.ceil(pred[:, 1].max() + pad) + 1))
        if x1 - x0 < 3 or y1 - y0 < 3:
            return None
        blobs, crop = self._search(frame, (x0, y0, x1, y1), self._track_gate)
        if len(blobs) < 2:
            return None
        d = np.hypot(pred[:, None, 0] - blobs.xy[None, :, 0], pred[:, None, 1] - blobs.xy[None, :, 1])
        cost = np.where(d <= gate_r, d, 1e6)
        rows, cols = linear_sum_assignment(cost)
        ok = cost[rows, cols] < 1e6
        rows, cols = rows[ok], cols[ok]
        if len(rows) < 2:
            return None
        xy = np.full((len(self.ref), 2), np.nan)
        xy[rows] = self._refine(crop, (x0, y0), blobs.xy[cols], blobs.radius[cols])
        return self._validate(xy)

    def _validate(self, xy: np.ndarray) -> np.ndarray | None:
        """Drop the worst dot while the rigid fit is poor; None if < 2 remain."""
        xy = xy.copy()
        while True:
            seen = np.flatnonzero(~np.isnan(xy[:, 0]))
            if len(seen) < 2:
                return None
            ref, cur = self._ref_plane[seen], self._to_plane(xy[seen])
            theta, t, res = rigid_fit(ref, cur)
            # 2 dots: the residual is half the change of their distance
            if res / self._plane_scale <= self.params.max_residual_px:
                return xy
            if len(seen) == 2:
                return None
            fit = ref @ rotation_matrix(theta).T + t
            worst = seen[np.argmax(np.hypot(*(fit - cur).T))]
            xy[worst] = np.nan

    def _reacquire(self, frame: Frame, theta_p: float) -> np.ndarray | None:
        """Whole-region search for the full pattern after a long loss."""
        xy = self._acquire(frame)
        if xy is None or len(xy) != len(self.ref):
            return None
        best = None
        for cand in (xy, xy[::-1]):
            theta, _, _ = rigid_fit(self.ref, cand)
            res = rigid_fit(self._ref_plane, self._to_plane(cand))[2] / self._plane_scale
            if res <= self.params.max_residual_px:
                key = (round(res, 1), abs(_wrap(theta - theta_p)))
                if best is None or key < best[0]:
                    best = (key, cand)
        return None if best is None else best[1]

    def _record(self, index, time_s, status, theta_deg, used, res, xy) -> None:
        self.log.add(index, time_s, status, theta_deg, used, res, xy)

    # ------------------------------------------------------------------ output
    def table(self) -> pd.DataFrame:
        """The per-frame table (columns documented in docs/theta-csv.md).

        Columns: ``frame, time_s, theta_deg, status, dots_used, residual_px,
        m{i}_x_px, m{i}_y_px`` for each dot i of the pattern (measured,
        empty where not seen).  Short gaps are interpolated here.
        """
        if not len(self.log):
            raise InputError(f"{self.source}: no frames were processed")
        n = 0 if self.ref is None else len(self.ref)
        return self.log.table(n_markers=n, max_gap_frames=self.params.max_gap_frames)


def track_video(
    path: str | Path,
    params: TrackParams = TrackParams(),
    *,
    progress: Callable[[int, int | None], None] | None = None,
) -> tuple[pd.DataFrame, TrackSummary]:
    """Track the marker pattern through a whole video.

    Parameters
    ----------
    path : str or Path
        The video.
    params : TrackParams
    progress : callable(frames_done, frames_expected) or None
        Called every few frames (for a progress bar).

    Returns
    -------
    table : DataFrame
        One row per decoded frame, see :meth:`PatternTracker.table`.
    summary : TrackSummary

    Raises
    ------
    InputError
        Unreadable video, ROI outside the frame, or no marker pattern found
        anywhere in the video.
    """
    t_start = time.perf_counter()
    reader = VideoReader(path)
    info = reader.info
    tracker = PatternTracker(params, (info.width, info.height), source=str(path))
    run_frames(tracker, reader, progress)
    if tracker.ref is None:
        raise InputError(
            f"{path}: no marker pattern ({params.colour.name} dots) found in any of its "
            f"{reader.frames_read} frames; check --colour, --roi and --dots"
        )
    df = tracker.table()
    return df, summarise(df, path=path, n_markers=len(tracker.ref), marker_radius_px=tracker.radius,
                         first_tracked_frame=tracker.first_tracked, truncated=reader.truncated, t_start=t_start)

