"""Events in a synced experiment: rotation onset, flip-out, rest angles per pressure plateau.

All functions are pure: they take the synced table (one row per video frame,
see :func:`analysis.sync.build_synced` and ``docs/sync.md``) and/or a log,
never modify their inputs, and return frozen dataclasses (:class:`Onset`,
:class:`Flipout`, :class:`RestAngle`) or a new DataFrame.  Every event has a
``to_dict()`` whose numbers are Python floats or ``None`` (for NaN), ready
for ``json.dump``; :mod:`analysis.results` writes them to ``events.json``.

The criteria, thresholds and why they were chosen are in ``docs/events.md``;
units, time bases and names follow ``docs/conventions.md`` (``time_s`` =
video time, ``log_time_s`` = the logs' clock, ``normal_N`` = the normal
force the F/T sensor read, ``preload_N`` = the preload f_p at θ = 0).

The synced table's columns used here: ``frame``, ``time_s``, ``theta_deg``,
``status`` (``tracked`` / ``interpolated`` / ``lost``), and where present
``log_time_s``, ``pressure_bar``, ``normal_N``.  A frame is *measured* when
its status is ``tracked`` or ``interpolated`` and its θ is finite.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np
import pandas as pd
from scipy.ndimage import median_filter

from rotrack.analysis.signals import (
    MEASURED_STATUSES,
    FrameArrays,
    aligned_column,
    column,
    finite_or_none,
    frame_arrays,
    log_force_drops,
    marker_array,
    require_columns,
    robust_sigma,
    rotation_centre_px,
    runs,
    seen_unverified,
)
from rotrack.errors import InputError
from rotrack.validate import check_number

__all__ = [
    "MEASURED_STATUSES",
    "FLIPOUT_METHODS",
    "SLIP_TIME_SOURCES",
    "Onset",
    "Flipout",
    "RestAngle",
    "FlipoutParams",
    "VideoLoss",
    "video_losses",
    "detect_onset",
    "detect_flipout",
    "find_plateaus",
    "rest_angles",
    "with_preload",
]

#: ``method`` values of :func:`detect_flipout`.
FLIPOUT_METHODS = ("theta", "force", "theta+force")

#: ``slip_time_from`` values of :class:`Flipout`: where the slip time came from.
SLIP_TIME_SOURCES = ("ft_log", "frame_force", "video_translation", "video_interval")


# --------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------


def _opt(name: str, value: Any, **bounds) -> float:
    return float(check_number(name, value, **bounds))


# --------------------------------------------------------------------------
# the events
# --------------------------------------------------------------------------


class _Event:
    """``to_dict()`` and the preload pair for the event dataclasses."""

    def to_dict(self) -> dict:
        """The fields as a JSON-ready dict (NaN -> None)."""
        return {k: (finite_or_none(v) if isinstance(v, float) else v) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class _FrameEvent(_Event):
    """The values on one frame that every frame event carries (see :class:`Onset`)."""

    frame: int
    time_s: float
    log_time_s: float | None
    theta_deg: float | None
    pressure_bar: float | None
    normal_N: float | None


@dataclass(frozen=True)
class Onset(_FrameEvent):
    """The rotation onset (:func:`detect_onset`): the first frame of the persistent ``|θ| >= threshold`` run.

    Attributes
    ----------
    frame : int
    time_s : float
        Video time, s.
    log_time_s : float or None
        Log clock, s (None without a sync).
    theta_deg : float or None
        θ on the frame, degrees (signed).
    pressure_bar : float or None
    normal_N : float or None
        The normal force the F/T sensor read on the frame, N (None without an F/T log).
    preload_N : float or None
        The preload f_p at θ = 0, N: filled by the model comparison
        (:func:`with_preload`), None from the detector.
    preload_source : str or None
        Where ``preload_N`` came from (``docs/model.md``): ``"finger_table"``,
        ``"ft_log+model_kn"``, or None.
    earliest_frame, earliest_time_s : int, float
        The onset lies between this frame and ``frame``: the frame after the
        last tracked frame surely below the threshold (``|θ|`` plus 2 of its
        ``theta_sd_deg`` below it).  Equal to ``frame`` when the frame
        before it was; earlier when θ crossed the threshold while the
        pattern was lost (an occlusion: the crossing was not seen) or the
        frames before were measured within their uncertainty of it.
    """

    preload_N: float | None = None
    preload_source: str | None = None
    earliest_frame: int | None = None
    earliest_time_s: float | None = None

    @property
    def unseen_frames(self) -> int:
        """How many frames before ``frame`` the onset may lie (0: the crossing was seen)."""
        return 0 if self.earliest_frame is None else self.frame - self.earliest_frame


@dataclass(frozen=True)
class Flipout(_FrameEvent):
    """The grasp failure (:func:`detect_flipout`).

    The ``frame`` fields describe the **last held frame**; the ``slip_*``
    fields the moment the hold ended, between that frame and the next.

    Attributes
    ----------
    frame, time_s, log_time_s, theta_deg, pressure_bar, normal_N :
        The last held frame (``theta_deg``: θ on it, or the last measured θ
        before it when it has none).
    preload_N, preload_source :
        As in :class:`Onset` (f_p at the flip-out, filled by the comparison).
    method : str
        ``"theta"``, ``"force"`` or ``"theta+force"`` (:data:`FLIPOUT_METHODS`).
    slip_time_s : float
        When the hold ended, video clock, s (sub-frame).
    slip_log_time_s : float or None
        The same on the log clock (None without a sync).
    slip_time_uncertainty_s : float
        Standard uncertainty of ``slip_time_s``, s.
    slip_time_from : str
        :data:`SLIP_TIME_SOURCES`: ``"ft_log"`` (the 125 Hz force drop),
        ``"frame_force"`` (the per-frame force: middle of the frame interval),
        ``"video_translation"`` (the centre's flight extrapolated back),
        ``"video_interval"`` (middle of the interval after the last held frame).
    theta_at_slip_deg : float or None
        θ at ``slip_time_s``, from the last two held frames (linear, over
        less than one frame interval); None when no measured frame is
        within 1.5 frame intervals before the slip.
    theta_at_slip_uncertainty_deg : float or None
    first_lost_frame : int or None
        First frame of the final loss.
    n_wild_frames : int
        Measured frames after the hold ended (the object leaving).
    force_drop_frame : int or None
        First frame after the force drop started.
    note : str or None
    """

    method: str
    slip_time_s: float
    slip_log_time_s: float | None
    slip_time_uncertainty_s: float
    slip_time_from: str
    theta_at_slip_deg: float | None
    theta_at_slip_uncertainty_deg: float | None
    first_lost_frame: int | None
    n_wild_frames: int
    force_drop_frame: int | None
    note: str | None
    preload_N: float | None = None
    preload_source: str | None = None

    @property
    def angle_deg(self) -> float | None:
        """The measured flip-out angle: θ at the slip (None when unknown).

        θ at the slip is unknown when the slip lies more than 1.5 frame
        intervals from the last measured frame (the tracker lost the object
        before the hold ended): θ on that frame (``theta_deg``) is then not
        the angle the object slipped at, and the model comparison and the
        campaign leave the flip-out angle out rather than compare it.
        """
        return self.theta_at_slip_deg


@dataclass(frozen=True)
class RestAngle(_Event):
    """The settled θ on one pressure plateau (:func:`rest_angles`).

    Attributes
    ----------
    plateau : int
        Row of the plateau table.
    start_s, end_s, window_start_s : float
        Plateau and settle window, log clock, s.
    start_time_s, end_time_s : float
        The plateau on the video clock, s.
    pressure_bar : float or None
        The plateau's level from the log.
    normal_N : float or None
        Median measured normal force over the window, N (None without F/T).
    preload_N, preload_source :
        As in :class:`Onset`.
    theta_deg : float
        Median θ over the tracked frames of the window (signed).
    theta_spread_deg, theta_std_deg, theta_drift_deg : float
        IQR, standard deviation, second-half minus first-half median.
    settled : bool
    n_frames : int
        Tracked frames used.
    """

    plateau: int
    start_s: float
    end_s: float
    start_time_s: float
    end_time_s: float
    window_start_s: float
    pressure_bar: float | None
    normal_N: float | None
    theta_deg: float
    theta_spread_deg: float
    theta_std_deg: float
    theta_drift_deg: float | None
    settled: bool
    n_frames: int
    preload_N: float | None = None
    preload_source: str | None = None


def with_preload(event, preload_N: float | None, source: str | None):
    """A copy of ``event`` with its preload f_p (N, at θ = 0) and where it came from."""
    return replace(event, preload_N=finite_or_none(preload_N), preload_source=source if finite_or_none(preload_N) is not None else None)


def _event_fields(fr: FrameArrays, i: int) -> dict:
    return {
        "frame": int(fr.frame[i]),
        "time_s": float(fr.t[i]),
        "log_time_s": finite_or_none(fr.log_t[i]),
        "theta_deg": finite_or_none(fr.theta[i]),
        "pressure_bar": finite_or_none(fr.pressure[i]),
        "normal_N": finite_or_none(fr.normal[i]),
    }


# --------------------------------------------------------------------------
# onset
# --------------------------------------------------------------------------


def _theta_sd(synced: pd.DataFrame, markers: pd.DataFrame | None, fr: FrameArrays) -> np.ndarray:
    """The tracker's ``theta_sd_deg`` on the frames of ``fr``, deg: from ``synced`` when it has the column,
    else from ``markers`` (the tracker's table); NaN where unknown."""
    own = "theta_sd_deg" in synced.columns
    return aligned_column(synced if own else markers, "theta_sd_deg", fr, "synced table" if own else "markers")


#: The onset's ``earliest_frame``: a tracked frame is surely below the threshold when ``|θ|`` plus this many
#: of its ``theta_sd_deg`` is (bench_varied seed 99: θ -4.989 ± 0.143° on the true onset frame, a lost
#: stretch after it; the range started one frame after the truth).  docs/events.md.
_ONSET_SD_FACTOR = 2.0


def detect_onset(synced: pd.DataFrame, *, threshold_deg: float = 5.0, hold_s: float = 0.25,
                 flipout: Flipout | None = None, markers: pd.DataFrame | None = None) -> Onset | None:
    """The rotation onset: the first frame from which ``|θ| >= threshold_deg`` persists.

    A *run* is a sequence of measured frames (``tracked`` or ``interpolated``
    with a finite θ) that all have ``|θ| >= threshold_deg``.  Lost frames carry
    no θ: they neither count as below nor as above the threshold, so a run
    continues across a gap of lost frames as long as the gap (time between the
    measured frames on either side, minus one frame interval) is at most
    ``hold_s``; a longer gap ends the run.  A run is an onset when

    - it spans at least ``hold_s`` of video time (first to last frame of the
      run), or
    - it is cut short by the end of the measurements -- no measured frame
      follows within ``hold_s`` (the object flew out, or the video ends) --
      and has at least 2 frames.

    One noisy frame above the threshold is therefore never an onset, while a
    rotation that goes straight into a flip-out still is.  With ``flipout``
    only the frames up to its last held frame count: what the tracker
    reports after the hold ended (a flying object, a false re-acquisition,
    an interpolation across the flight) is not the held object's rotation.

    Parameters
    ----------
    synced : pandas.DataFrame
        The synced table (columns ``frame, time_s, theta_deg, status``; also
        ``log_time_s, pressure_bar, normal_N`` where present).  Not modified.
    threshold_deg : float
        ``|θ|`` threshold, degrees, > 0 (the object may turn either way).
    hold_s : float
        Persistence, s of video time, >= 0.
    flipout : Flipout, optional
        From :func:`detect_flipout`: frames after its ``frame`` are ignored.
    markers : pandas.DataFrame, optional
        The tracker's table, for its ``theta_sd_deg`` (used from ``synced``
        when it has the column); without either, measured θ counts as exact.

    Returns
    -------
    Onset or None
        The run's first frame (and, in ``earliest_frame``, the frame after
        the last tracked frame surely below the threshold, ``|θ| + 2
        theta_sd_deg < threshold_deg``: the onset lies between them), or
        ``None`` when θ never crosses the threshold persistently.

    Raises
    ------
    InputError
        Missing columns, non-increasing ``time_s``, bad options.
    """
    thr = _opt("threshold_deg", threshold_deg, gt=0)
    hold = _opt("hold_s", hold_s, ge=0)
    fr = frame_arrays(synced)
    measured = fr.measured
    if flipout is not None:
        if not isinstance(flipout, Flipout):
            raise InputError(f"flipout: expected the Flipout from detect_flipout, got {type(flipout).__name__}")
        measured = measured & (fr.frame <= flipout.frame)
    idx = np.flatnonzero(measured)
    if idx.size == 0:
        return None
    tm = fr.t[idx]
    q = np.abs(fr.theta[idx]) >= thr
    gap = np.diff(tm) - fr.dt  # the time not covered by frames between two measured frames
    k = 0
    n = idx.size
    while k < n:
        if not q[k]:
            k += 1
            continue
        j = k
        while j + 1 < n and q[j + 1] and gap[j] <= hold + 1e-9:
            j += 1
        span = tm[j] - tm[k]
        truncated = j + 1 >= n or (tm[j + 1] - tm[j] - fr.dt) > hold + 1e-9
        if span >= hold - 1e-9 or (truncated and j > k):
            i = int(idx[k])
            # the frame after the last tracked frame surely below (measured θ within its uncertainty of the
            # threshold may already have crossed it; interpolated θ is no measurement)
            sd = _theta_sd(synced, markers, fr)
            with np.errstate(invalid="ignore"):
                below = fr.tracked[:i] & (np.abs(fr.theta[:i]) + _ONSET_SD_FACTOR * np.nan_to_num(sd[:i]) < thr)
            b = np.flatnonzero(below)
            e = int(b[-1]) + 1 if b.size else 0
            return Onset(**_event_fields(fr, i), earliest_frame=int(fr.frame[e]), earliest_time_s=float(fr.t[e]))
        k = j + 1
    return None


# --------------------------------------------------------------------------
# flip-out
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class FlipoutParams:
    """Thresholds of :func:`detect_flipout` (``docs/events.md`` explains each).

    Parameters
    ----------
    jump_px : float
        A measured frame is *wild* (the object leaving the grasp) when the
        object's rotation centre (:func:`analysis.signals.rotation_centre_px`)
        deviates from the straight-line extrapolation of the last two held
        frames by more than ``max(jump_px, noise_factor * sigma)`` px, plus
        the centre's own uncertainty times the rotation since the last held
        frame.  Default 2 px.  A rotation alone, however fast, is never wild.
    noise_factor : float
        Multiplier of the robust noise ``sigma`` of those extrapolation
        residuals over the second before the search window.  Default 8.
    max_wild_s : float
        How far before the final loss wild frames are searched for, s.
        Default 0.25 s (7 frames at 30 fps).
    min_lost_frames : int
        A loss that lasts to the end of the video and follows a wild frame
        counts when it has at least this many frames.  Default 3.
    min_lost_s : float
        A loss to the end of the video with no wild frame before it counts
        when it lasts at least this long, s; a loss after which the pattern
        is found again counts when it lasts this long *and* θ then differs by
        ``resume_change_deg``.  Default 0.4 s (a camera stopped 0.4 s
        after the flight still counts; a shorter loss at the end of a video
        is not told from an occlusion).
    resume_change_deg : float
        See ``min_lost_s``.  Default 5°.
    require_motion : bool
        From the video alone, require a wild frame (the centre seen moving
        away) before the loss.  Default False: the tracker usually loses a
        flying object at once (motion blur), so a long loss to the end of the
        video is evidence enough.  Set True where the pattern may disappear
        for good for other reasons and there is no F/T log.
    drop_fraction : float
        The normal force has dropped when it is below this fraction of its
        level before (median over ``level_window_s``) and stays there for
        ``drop_hold_s``.  Default 0.2.
    drop_start_fraction : float
        The drop starts on the first frame below this fraction of the level.
        Default 0.9.
    level_window_s : float
        Window for the force level before a drop, s.  Default 0.5 s.
    drop_hold_s : float
        How long the force must stay dropped, s (or until the end).
        Default 0.2 s.
    min_force_N : float
        Drops from a level below this are ignored, N.  Default 0.2 N.
    agree_s : float
        Video and force events within this time (s) are the same event.
        Default 0.15 s.
    """

    jump_px: float = 2.0
    noise_factor: float = 8.0
    max_wild_s: float = 0.25
    min_lost_frames: int = 3
    min_lost_s: float = 0.4
    resume_change_deg: float = 5.0
    require_motion: bool = False
    drop_fraction: float = 0.2
    drop_start_fraction: float = 0.9
    level_window_s: float = 0.5
    drop_hold_s: float = 0.2
    min_force_N: float = 0.2
    agree_s: float = 0.15

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "require_motion":
                if not isinstance(v, bool):
                    raise InputError(f"require_motion = {v!r} is invalid: expected true or false")
            elif f.name == "min_lost_frames":
                check_number(f.name, v, ge=1, integer=True)
            elif f.name in ("drop_fraction", "drop_start_fraction"):
                check_number(f.name, v, gt=0, le=1)
            elif f.name in ("min_force_N", "resume_change_deg", "noise_factor"):
                check_number(f.name, v, ge=0)
            else:
                check_number(f.name, v, gt=0)

    def drop_options(self) -> dict:
        """The force-drop thresholds as keywords of :func:`analysis.signals.log_force_drops`."""
        return {k: getattr(self, k) for k in ("drop_fraction", "drop_start_fraction", "level_window_s",
                                              "drop_hold_s", "min_force_N")}


@dataclass(frozen=True)
class VideoLoss:
    """The pattern lost for good, as the video shows it (:func:`video_losses`).

    Attributes
    ----------
    last_held : int
        Row of the last held frame.
    first_lost : int
        Row of the loss run's first frame.
    wild : tuple of int
        Measured rows after the hold ended (the centre seen moving away).
    motion : bool
        A wild frame was seen.
    threshold_px : float
        The translation threshold used (NaN without marker positions).
    slip_time_s : float
        When the hold ended, video clock, s: the centre's flight
        extrapolated back (two or more wild frames), else the middle of the
        interval after the last held frame -- for a loss without a wild
        frame, up to the frame after the last one in ``seen``.
    slip_time_uncertainty_s : float
        Standard uncertainty of ``slip_time_s``, s (a uniform interval's:
        its length / sqrt(12)).
    slip_time_from : str
        ``"video_translation"`` or ``"video_interval"``.
    seen : tuple of int
        Rows at the start of a loss without a wild frame on which the
        tracker still saw the pattern without verifying it
        (:func:`analysis.signals.seen_unverified`; a sudden speed-up the
        motion gate rejected): the hold may have lasted through them.
    """

    last_held: int
    first_lost: int
    wild: tuple[int, ...]
    motion: bool
    threshold_px: float
    slip_time_s: float
    slip_time_uncertainty_s: float
    slip_time_from: str
    seen: tuple[int, ...] = ()


def _extrap(t, y, a: int, b: int, i: int):
    """Value at ``t[i]`` on the line through rows a and b (works on arrays)."""
    return y[b] + (y[b] - y[a]) * ((t[i] - t[b]) / (t[b] - t[a]))


def _centre_shift(t: np.ndarray, rc, a: int, b: int, i: int) -> float:
    """How far the centre on row i lies from the straight line through rows a and b, px.

    Compared marker by marker (:attr:`analysis.signals.RotationCentre.per_marker_px`)
    over the markers seen on all three rows (the median of their deviations):
    the markers' centre estimates differ by the errors of their offsets, so
    the median over the markers of each frame jumps when one of them is
    unseen on one frame (a 2-dot frame among 3-dot ones) although nothing
    moved.  The median centre (``xy_px``) only when no marker is seen on all
    three.
    """
    pm = rc.per_marker_px
    common = np.isfinite(pm[[a, b, i]]).all(axis=(0, 2))
    if common.any():
        d = np.median(pm[i, common] - _extrap(t, pm[:, common], a, b, i), axis=0)
        return float(np.hypot(d[0], d[1]))
    return float(np.hypot(*(rc.xy_px[i] - _extrap(t, rc.xy_px, a, b, i))))


def _interval(fr: FrameArrays, k: int) -> tuple[float, float]:
    """(middle, standard uncertainty) of the interval between row k and the next frame."""
    if k + 1 < len(fr.t):
        d = fr.t[k + 1] - fr.t[k]
        return float(fr.t[k] + 0.5 * d), float(d / math.sqrt(12.0))
    return float(fr.t[k]), float(fr.dt / math.sqrt(12.0))


def _seen_run(fr: FrameArrays, seen: np.ndarray | None, first_lost: int, prm: FlipoutParams) -> tuple[int, ...]:
    """Rows from ``first_lost`` on where the tracker still saw the pattern unverified.

    Followed from the loss's first frame while no two frames in a row are
    unseen, within ``max_wild_s`` of it (a pattern found again later,
    elsewhere, is not the held one).
    """
    if seen is None:
        return ()
    out: list[int] = []
    gap = 0
    for i in range(first_lost, len(fr.t)):
        if fr.measured[i] or fr.t[i] - fr.t[first_lost] > prm.max_wild_s:
            break
        if seen[i]:
            out.append(i)
            gap = 0
        else:
            gap += 1
            if gap >= 2:
                break
    return tuple(out)


def _hold_end(fr: FrameArrays, xy: np.ndarray | None, first_lost: int, prm: FlipoutParams,
              seen: np.ndarray | None = None) -> VideoLoss | None:
    """Where the hold ended before the loss starting at row ``first_lost``.

    The hold ends at the first frame whose rotation centre has moved away
    from the held trend (translation); a rotation alone never ends it.
    Without marker positions the last measured frame before the loss is the
    last held one.  ``seen``: :func:`analysis.signals.seen_unverified`; a
    loss without a wild frame whose first frames the tracker still saw
    (unverified) may have ended after them: its slip interval reaches the
    frame after the last of them.
    """
    t = fr.t
    m_idx = np.flatnonzero(fr.measured[:first_lost])
    if m_idx.size == 0:
        return None

    def bare(k: int, thr: float) -> VideoLoss:
        rows = _seen_run(fr, seen, first_lost, prm)
        if not rows:
            mid, u = _interval(fr, k)
            return VideoLoss(k, first_lost, (), False, thr, mid, u, "video_interval")
        e = rows[-1]
        t1 = float(t[e + 1]) if e + 1 < len(t) else float(t[e] + fr.dt)
        t0 = float(t[k])
        return VideoLoss(k, first_lost, (), False, thr, 0.5 * (t0 + t1), (t1 - t0) / math.sqrt(12.0),
                         "video_interval", rows)

    if xy is None:
        return bare(int(m_idx[-1]), math.nan)
    t_lo = t[first_lost] - prm.max_wild_s
    before = m_idx[t[m_idx] < t_lo]
    window = m_idx[t[m_idx] >= t_lo]
    held = fr.tracked & (np.arange(len(t)) < (window[0] if window.size else first_lost))
    rc = rotation_centre_px(fr.theta, xy, held)
    c = rc.xy_px
    ok_c = np.isfinite(c).all(axis=1)
    hist_all = before[ok_c[before]]
    if hist_all.size < 2:
        return bare(int(m_idx[-1]), math.nan)
    # noise of the centre's extrapolation residuals over the second before the window
    hist = hist_all[t[hist_all] >= t[hist_all[-1]] - 1.0]
    res = [_centre_shift(t, rc, a, b, i) for a, b, i in zip(hist[:-2], hist[1:-1], hist[2:])]
    thr = max(prm.jump_px, prm.noise_factor * robust_sigma(np.asarray(res)))
    p2, p1 = int(hist_all[-2]), int(hist_all[-1])
    last_held = p1  # interpolated frames after it count only once a later frame with markers is held
    first_wild = None
    for i in window.tolist():
        if not ok_c[i]:
            continue  # interpolated (no markers): held only if a later frame with markers is
        # the centre from every frame held so far (a fast held turn in the window pins it down)
        rc = rotation_centre_px(fr.theta, xy, held)
        c = rc.xy_px
        sig_b = rc.sigma_px if math.isfinite(rc.sigma_px) else 0.0
        dev = _centre_shift(t, rc, p2, p1, i)
        # a wrong centre b shows as |R(θ_i) - R(θ_p1)| |δb| = 2 sin(Δθ/2) |δb|
        chord = 2.0 * math.sin(0.5 * math.radians(abs(fr.theta[i] - fr.theta[p1])))
        if dev > thr + 3.0 * chord * sig_b:
            first_wild = i
            break
        p2, p1 = p1, i
        last_held = i
        held[i] = bool(fr.tracked[i])
    if first_wild is None:
        return bare(last_held, thr)
    wild = tuple(int(i) for i in window[window >= first_wild])
    mid, u = _interval(fr, last_held)
    # sub-frame: with two wild frames, extrapolate the centre's flight back to where it left the trend
    w_ok = [i for i in wild if ok_c[i]]
    if len(w_ok) >= 2:
        w1, w2 = w_ok[0], w_ok[1]
        base = _extrap(t, c, p2, p1, w1)
        d1 = float(np.hypot(*(c[w1] - base)))
        trend = (c[p1] - c[p2]) / (t[p1] - t[p2])
        v = float(np.hypot(*((c[w2] - c[w1]) / (t[w2] - t[w1]) - trend)))
        if v > 0:
            t_rel = t[w1] - d1 / v
            if t_rel < t[last_held] - 0.25 * (t[last_held] - t[p2]) and last_held == p1 and p2 < p1:
                # the "held" frame had already started to move: the release was before it
                wild = (last_held, *wild)
                last_held, p1 = p2, p2
            t_slip = float(np.clip(t_rel, t[last_held], t[wild[0]]))
            return VideoLoss(last_held, first_lost, wild, True, thr, t_slip,
                             0.1 * float(t[wild[0]] - t[last_held]), "video_translation")
    return VideoLoss(last_held, first_lost, wild, True, thr, mid, u, "video_interval")


def _found_again_in_place(before: np.ndarray, after: np.ndarray) -> bool:
    """Whether the markers seen on both frames ((n, 2) px, NaN = unseen) moved by less than half the
    pattern's span: a held object turned while hidden, not one lying elsewhere after a flight.
    False when fewer than one marker is seen on both (then θ alone decides)."""
    both = np.isfinite(before).all(axis=1) & np.isfinite(after).all(axis=1)
    seen = np.isfinite(before).all(axis=1)
    if not both.any() or seen.sum() < 2:
        return False
    pts = before[seen]
    span = float(np.max(np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))))
    moved = float(np.median(np.hypot(*(after[both] - before[both]).T)))
    return moved < 0.5 * span


def video_losses(fr: FrameArrays, xy: np.ndarray | None, prm: FlipoutParams,
                 seen: np.ndarray | None = None) -> tuple[VideoLoss | None, VideoLoss | None]:
    """``(first loss with a visible departure, first loss without one)`` from the video.

    A loss qualifies when it lasts to the end of the video (at least
    ``min_lost_frames`` after a wild frame, ``min_lost_s`` without one) or
    lasts ``min_lost_s`` and the pattern is then found again turned by at
    least ``resume_change_deg`` *and* away from where it was held (its
    markers moved by at least half the pattern's span; found again in place
    and turned, the object was only hidden while held).  Used by
    :func:`detect_flipout` and by the
    force-drop sync (:func:`analysis.sync.estimate_offset`).  ``seen``: the
    frames the tracker saw unverified (:func:`analysis.signals.seen_unverified`),
    for the slip interval of a loss without a wild frame (:class:`VideoLoss`).
    """
    n = len(fr.t)
    motion = bare = None
    for a, b in runs(~fr.measured):
        if a == 0 or not fr.measured[:a].any():
            continue
        if b == n - 1:
            # lost to the end: with a visible jump a few frames suffice, a bare loss must be long
            long_enough = fr.t[b] - fr.t[a] + fr.dt >= prm.min_lost_s - 1e-9
            if b - a + 1 < prm.min_lost_frames:
                continue
        else:
            if fr.t[b + 1] - fr.t[a] < prm.min_lost_s:
                continue
            prev = np.flatnonzero(fr.measured[:a])[-1]
            if abs(fr.theta[b + 1] - fr.theta[prev]) < prm.resume_change_deg:
                continue
            if xy is not None and _found_again_in_place(xy[prev], xy[b + 1]):
                continue  # the pattern is found again where it was held, turned: an occlusion, not a flip-out
            long_enough = True
        loss = _hold_end(fr, xy, a, prm, seen)
        if loss is None:
            continue
        if loss.motion:
            motion = loss
            break
        if bare is None and long_enough:
            bare = loss
    return motion, bare


@dataclass(frozen=True)
class _ForceEvent:
    """A force drop as a flip-out candidate."""

    start: int               # first row after the drop started
    last_held: int           # the row before
    slip_time_s: float       # video clock
    slip_time_uncertainty_s: float
    slip_time_from: str      # "ft_log" or "frame_force"


def _frame_force_drops(fr: FrameArrays, prm: FlipoutParams) -> list[int]:
    """First rows after the onset of each sharp, lasting drop of the per-frame normal force.

    The same detector as the raw log's (:func:`analysis.signals.log_force_drops`),
    run on the frames' ``normal_N`` on the video clock.
    """
    ok = np.isfinite(fr.normal)
    if ok.sum() < 5:
        return []
    drops = log_force_drops(pd.DataFrame({"log_time_s": fr.t[ok], "normal_N": fr.normal[ok]}), **prm.drop_options())
    return [int(np.searchsorted(fr.t, d.t_s, side="right")) for d in drops]


def _force_events(fr: FrameArrays, ft_log: pd.DataFrame | None, prm: FlipoutParams) -> list[_ForceEvent]:
    """Force drops on the video clock: from the raw F/T log when given (sub-frame), else from the frames."""
    vs = fr.video_start_s
    out: list[_ForceEvent] = []
    if ft_log is not None and vs is not None:
        for d in log_force_drops(ft_log, **prm.drop_options()):
            tv = d.t_s - vs
            k = int(np.searchsorted(fr.t, tv, side="right")) - 1
            if k < 0 or k + 1 >= len(fr.t):
                continue  # outside the video
            out.append(_ForceEvent(k + 1, k, float(tv), d.u_s, "ft_log"))
        return out
    for j in _frame_force_drops(fr, prm):
        if j < 1:
            continue
        mid, u = _interval(fr, j - 1)
        out.append(_ForceEvent(j, j - 1, mid, u, "frame_force"))
    return out


#: θ at the slip: the measured θ's own error counts as this many times the tracker's ``theta_sd_deg``
#: (which holds the centroid noise only, not blur or compression: on the fast frames before the slips
#: of bench_varied the measured error was up to 3.5 of it), plus half the rotation of one frame
#: interval (a frame shows the angle somewhere in its exposure). docs/events.md.
_SLIP_SD_FACTOR = 2.0
_SLIP_STEP_SHARE = 0.5


def _measurement_u(fr: FrameArrays, sd: np.ndarray, rows: list[int], w: float) -> float:
    """The measured θ's own share of the uncertainty of θ at the slip, degrees (see the constants above)."""
    s = sd[rows]
    s = s[np.isfinite(s)]
    return math.hypot(_SLIP_SD_FACTOR * float(s.max()) if s.size else 0.0, _SLIP_STEP_SHARE * abs(w) * fr.dt)


def _theta_at(fr: FrameArrays, t_slip: float, u_t: float, k: int,
              held_after: int | None = None, sd: np.ndarray | None = None) -> tuple[float | None, float | None]:
    """θ at ``t_slip`` and its uncertainty, from the held frames around it.

    Between row k and ``held_after`` (a later frame the video still shows
    held): linear interpolation.  Otherwise linear extrapolation from the
    last two measured frames up to row k (over at most 1.5 frame intervals),
    its uncertainty from the timing and the curvature of θ.  Both add the
    measured θ's own error (``sd``: the tracker's ``theta_sd_deg`` per row,
    NaN where unknown; and half a frame's rotation).
    """
    if sd is None:
        sd = np.full(len(fr.t), np.nan)
    if held_after is not None and held_after > k and fr.measured[k] and fr.measured[held_after] \
            and fr.t[k] <= t_slip <= fr.t[held_after]:
        t0, t1 = fr.t[k], fr.t[held_after]
        w = (fr.theta[held_after] - fr.theta[k]) / (t1 - t0)
        return float(fr.theta[k] + w * (t_slip - t0)), float(math.hypot(abs(w) * u_t,
                                                                        _measurement_u(fr, sd, [k, held_after], w)))
    m = np.flatnonzero(fr.measured[: k + 1])
    if m.size == 0:
        return None, None
    b = int(m[-1])
    tau = t_slip - fr.t[b]
    if tau > 1.5 * fr.dt or tau < -0.5 * fr.dt:
        return None, None
    if m.size < 2 or fr.t[b] - fr.t[m[-2]] > 2.5 * fr.dt:
        return float(fr.theta[b]), None
    a = int(m[-2])
    w = (fr.theta[b] - fr.theta[a]) / (fr.t[b] - fr.t[a])
    linear = float(fr.theta[b] + w * tau)
    u_meas = _measurement_u(fr, sd, [a, b], w)
    if m.size < 3 or fr.t[a] - fr.t[m[-3]] > 2.5 * fr.dt:
        return linear, float(math.hypot(abs(w) * u_t, u_meas))
    # the linear and the constant-acceleration (three held frames) extrapolations
    # bracket a rotation that speeds up towards the slip: their mean, half their
    # difference as the model's doubt (on simulated fast final steps the mean was
    # within 0.41 deg where either alone was up to 0.9 deg off, docs/events.md)
    ts, ys = fr.t[[int(m[-3]), a, b]] - fr.t[b], fr.theta[[int(m[-3]), a, b]]
    c2, c1, c0 = np.polyfit(ts, ys, 2)
    quad = float(c0 + c1 * tau + c2 * tau * tau)
    rate = abs(c1 + c2 * tau) if tau > 0 else abs(w)
    return 0.5 * (linear + quad), float(math.hypot(rate * u_t, 0.5 * (quad - linear), u_meas))


def detect_flipout(
    synced: pd.DataFrame,
    *,
    markers: pd.DataFrame | None = None,
    ft_log: pd.DataFrame | None = None,
    clock_uncertainty_s: float = 0.0,
    params: FlipoutParams = FlipoutParams(),
) -> Flipout | None:
    """The grasp failure: the last frame on which the object is still held, and when the hold ended.

    Two signals, used where present (criteria in ``docs/events.md``):

    **Video.**  The pattern is *lost for good*: a run of lost frames that
    lasts to the end of the video (at least ``min_lost_s``, or
    ``min_lost_frames`` when a wild frame precedes it), or that lasts
    ``min_lost_s`` and after which θ resumes changed by at least
    ``resume_change_deg`` (the object found again lying elsewhere).  Short
    occlusions never qualify.  A held object turns about a fixed point, a
    flying one moves: in the ``max_wild_s`` before the loss, the first
    measured frame whose rotation centre leaves the held trend by more than
    ``max(jump_px, noise_factor * sigma)`` is the first *wild* frame; the
    frame before it is the last held one (with no wild frame, or without
    marker positions, the last measured frame before the loss).  A fast
    rotation alone never ends the hold.

    **Normal force.**  ``normal_N`` falls below ``drop_fraction`` (0.2) of its
    median over the previous ``level_window_s`` and stays there for
    ``drop_hold_s``.  With the raw ``ft_log`` (125 Hz) the drop's onset is
    timed between samples (:func:`analysis.signals.log_force_drops`) and
    put on the video clock with the synced table's ``video_start``; without
    it, the drop starts on the first frame below ``drop_start_fraction``.
    The last held frame is the last one before the drop starts.

    Decision: a video loss with a force drop within ``agree_s`` is
    ``"theta+force"``, and then the force decides the frame and the slip
    time (the direct measurement of contact).  A loss after a wild frame
    without a drop is ``"theta"``; a loss without a wild frame is ``"theta"``
    only when there is no force signal around it (no F/T log) and
    ``require_motion`` is False -- with a force signal but no drop the object
    was still loaded, so the loss was an occlusion.  A force drop with no
    video loss is ``"force"`` unless the video contradicts it (the object
    tracked on most frames just after the drop).

    Parameters
    ----------
    synced : pandas.DataFrame
        The synced table (``frame, time_s, theta_deg, status``; optional
        ``log_time_s, pressure_bar, normal_N``).  Not modified.
    markers : pandas.DataFrame, optional
        The tracker's table with ``m{i}_x_px, m{i}_y_px`` (aligned on
        ``frame`` when both have it, else row by row): the translation test.
    ft_log : pandas.DataFrame, optional
        The raw F/T log (``log_time_s, normal_N``) for the sub-frame slip
        time; needs ``log_time_s`` in ``synced``.
    clock_uncertainty_s : float
        Standard uncertainty of the synced table's ``video_start`` (s, >= 0;
        an auto sync's ``SyncEstimate.uncertainty_s``): a force-timed slip is
        only as sure on the video clock as the clocks' offset.  Default 0
        (a fixed or metadata sync).
    params : FlipoutParams

    Returns
    -------
    Flipout or None
        ``None`` when there is no flip-out.

    Raises
    ------
    InputError
        Missing columns, non-increasing ``time_s``, bad marker table.
    """
    if not isinstance(params, FlipoutParams):
        raise InputError(f"params: expected a FlipoutParams, got {type(params).__name__}")
    u_clock = _opt("clock_uncertainty_s", clock_uncertainty_s, ge=0)
    fr = frame_arrays(synced)
    if len(fr.t) < 3:
        return None
    xy = marker_array(markers, fr)
    sd = _theta_sd(synced, markers, fr)
    motion, bare = video_losses(fr, xy, params, seen_unverified(markers, fr))
    forces = [replace(f, slip_time_uncertainty_s=math.hypot(f.slip_time_uncertainty_s, u_clock))
              for f in _force_events(fr, ft_log, params)]
    vs = fr.video_start_s

    def near(loss: VideoLoss) -> _ForceEvent | None:
        c = [f for f in forces if abs(f.slip_time_s - loss.slip_time_s) <= params.agree_s + 1e-9]
        return min(c, key=lambda f: abs(f.slip_time_s - loss.slip_time_s)) if c else None

    def result(method: str, loss: VideoLoss | None, force: _ForceEvent | None, note: str | None) -> Flipout:
        # the raw F/T log times the slip best; per-frame force only when the video saw no departure
        use_force = force is not None and (force.slip_time_from == "ft_log" or loss is None or not loss.motion)
        src = force if use_force else loss
        k = src.last_held
        ev = _event_fields(fr, k)
        if ev["theta_deg"] is None:
            prev = np.flatnonzero(fr.measured[: k + 1])
            if prev.size:
                ev["theta_deg"] = float(fr.theta[prev[-1]])
        after = None
        if use_force and loss is not None and loss.last_held > k:
            after = int(np.flatnonzero(fr.measured[k + 1 : loss.last_held + 1])[0]) + k + 1
        th, u_th = _theta_at(fr, src.slip_time_s, src.slip_time_uncertainty_s, k, after, sd)
        n_wild = 0
        if loss is not None:
            n_wild = int(np.sum(fr.measured[k + 1 : loss.first_lost]))
        return Flipout(
            **ev,
            method=method,
            slip_time_s=float(src.slip_time_s),
            slip_log_time_s=None if vs is None else float(src.slip_time_s + vs),
            slip_time_uncertainty_s=float(src.slip_time_uncertainty_s),
            slip_time_from=src.slip_time_from,
            theta_at_slip_deg=finite_or_none(th),
            theta_at_slip_uncertainty_deg=finite_or_none(u_th),
            first_lost_frame=None if loss is None else int(fr.frame[loss.first_lost]),
            n_wild_frames=n_wild,
            force_drop_frame=None if force is None else int(fr.frame[force.start]),
            note=note,
        )

    if motion is not None:
        f = near(motion)
        if f is not None:
            return result("theta+force", motion, f, None)
        note = None
        if forces:
            note = (
                f"force drop at frame {int(fr.frame[forces[0].start])} does not match the video's flip-out "
                f"(more than {params.agree_s:g} s apart); check the sync"
            )
        return result("theta", motion, None, note)
    if bare is not None:
        f = near(bare)
        bare_note = "no visible departure before the loss"
        if bare.seen:
            a, b = int(fr.frame[bare.seen[0]]), int(fr.frame[bare.seen[-1]])
            bare_note += (f"; the tracker still saw the pattern, unverified, on frame{'s' if a != b else ''} "
                          f"{a}{f'-{b}' if a != b else ''}: the hold may have lasted until then")
        if f is not None:
            return result("theta+force", bare, f, bare_note)
        # from the video alone only where there is no force to check it against
        k0 = bare.last_held
        around = (fr.t >= fr.t[k0] - params.level_window_s) & (fr.t <= fr.t[k0] + params.level_window_s)
        if not params.require_motion and not np.isfinite(fr.normal[around]).any():
            return result("theta", bare, None, bare_note)
    for f in forces:
        lo, hi = fr.t[f.last_held] + params.max_wild_s, fr.t[f.last_held] + params.max_wild_s + params.min_lost_s
        after = (fr.t > lo) & (fr.t <= hi)
        if after.any() and fr.tracked[after].mean() >= 0.5:
            continue  # the video shows the object still there: not a flip-out
        return result("force", None, f, None)
    return None


# --------------------------------------------------------------------------
# plateaus and rest angles
# --------------------------------------------------------------------------


def find_plateaus(
    pressure_log: pd.DataFrame,
    *,
    min_duration_s: float = 1.0,
    tol_bar: float | None = None,
) -> pd.DataFrame:
    """Pressure plateaus (the flat treads of the staircase) in a pressure log.

    The pressure is first median-filtered over 5 samples (single spikes do
    not split a plateau).  Then, in time order, a plateau grows sample by
    sample while the filtered pressure stays within ``tol_bar`` of the mean
    of the plateau so far; the first sample further away starts a new one.
    Segments shorter than ``min_duration_s`` (the ramps between steps) are
    dropped.

    Parameters
    ----------
    pressure_log : pandas.DataFrame
        Columns ``log_time_s`` (s, log clock) and ``pressure_bar``; any order
        (sorted here), NaN rows ignored.  Not modified.
    min_duration_s : float
        Shortest plateau, s (first to last sample), > 0.
    tol_bar : float, optional
        Half-width of a plateau, bar.  Default: ``max(0.01, 5 sigma)`` with
        ``sigma`` the log's sample-to-sample noise (robust, from the median
        absolute first difference).

    Returns
    -------
    pandas.DataFrame
        One row per plateau in time order: ``start_s``, ``end_s`` (first and
        last sample, log clock), ``pressure_bar`` (median of the raw samples),
        ``duration_s``, ``n_samples``.  ``attrs["tol_bar"]`` is the tolerance
        used.

    Raises
    ------
    InputError
        Missing columns or a bad option.

    Notes
    -----
    A log that records only changes (one sample per step) has no samples
    inside its plateaus: resample it (e.g. hold each value at 10 Hz) first.
    """
    require_columns(pressure_log, ("log_time_s", "pressure_bar"), "pressure log")
    min_d = _opt("min_duration_s", min_duration_s, gt=0)
    t = column(pressure_log, "log_time_s")
    p = column(pressure_log, "pressure_bar")
    ok = np.isfinite(t) & np.isfinite(p)
    t, p = t[ok], p[ok]
    order = np.argsort(t, kind="stable")
    t, p = t[order], p[order]
    cols = ["start_s", "end_s", "pressure_bar", "duration_s", "n_samples"]
    if t.size == 0:
        out = pd.DataFrame({c: pd.Series(dtype=np.int64 if c == "n_samples" else np.float64) for c in cols})
        out.attrs["tol_bar"] = None if tol_bar is None else float(tol_bar)
        return out
    if tol_bar is None:
        sigma = robust_sigma(np.diff(p)) / math.sqrt(2.0) if p.size > 5 else 0.0
        tol = max(0.01, 5.0 * sigma)
    else:
        tol = _opt("tol_bar", tol_bar, gt=0)
    size = min(5, p.size if p.size % 2 else p.size - 1)
    pf = median_filter(p, size=max(size, 1), mode="nearest") if size >= 3 else p
    rows = []
    start = 0
    total = pf[0]
    count = 1
    for i in range(1, pf.size + 1):
        if i < pf.size and abs(pf[i] - total / count) <= tol:
            total += pf[i]
            count += 1
            continue
        a, b = start, i - 1
        if t[b] - t[a] >= min_d:
            rows.append((float(t[a]), float(t[b]), float(np.median(p[a : b + 1])), float(t[b] - t[a]), b - a + 1))
        if i < pf.size:
            start, total, count = i, pf[i], 1
    out = pd.DataFrame(rows, columns=cols)
    out = out.astype({c: np.float64 for c in cols[:-1]} | {"n_samples": np.int64})
    out.attrs["tol_bar"] = tol
    return out



def rest_angles(
    synced: pd.DataFrame,
    plateaus: pd.DataFrame,
    *,
    flipout: Flipout | None = None,
    settle_fraction: float = 0.5,
    min_tracked_fraction: float = 0.5,
    settled_tol_deg: float = 0.5,
) -> list[RestAngle]:
    """The settled θ on each pressure plateau before the flip-out.

    For each plateau ``[start_s, end_s]`` (log clock) the *settle window* is
    its last ``settle_fraction``: ``[end_s - settle_fraction * (end_s -
    start_s), end_s]``.  The rest angle is the median θ over the ``tracked``
    frames in that window (interpolated frames are not measurements), its
    spread the inter-quartile range.

    A plateau is left out when

    - it ends after the flip-out (``flipout`` given: its ``slip_time_s``;
      the plateau on which the object flew out and all later ones), or
    - its settle window is not entirely inside the video, or
    - fewer than ``max(3, min_tracked_fraction * frames in the window)``
      frames of the window are tracked.

    Parameters
    ----------
    synced : pandas.DataFrame
        The synced table; needs ``log_time_s`` (a sync).  Not modified.
    plateaus : pandas.DataFrame
        From :func:`find_plateaus` (columns ``start_s``, ``end_s``,
        ``pressure_bar``).
    flipout : Flipout, optional
        From :func:`detect_flipout`.
    settle_fraction : float
        Fraction of each plateau (its end) over which θ is settled, in (0, 1].
    min_tracked_fraction : float
        See above, in [0, 1].
    settled_tol_deg : float
        ``settled`` is True when ``|theta_drift_deg| <= settled_tol_deg``.
        Unsettled plateaus are kept (flagged), not dropped.

    Returns
    -------
    list of RestAngle
        One per kept plateau, in time order.  ``normal_N`` is the median of
        the synced ``normal_N`` over all frames of the window (None without
        an F/T log); ``preload_N`` is left to the model comparison.

    Raises
    ------
    InputError
        Missing columns, no ``log_time_s`` (no sync), bad options.
    """
    sf = _opt("settle_fraction", settle_fraction, gt=0, le=1)
    mtf = _opt("min_tracked_fraction", min_tracked_fraction, ge=0, le=1)
    stol = _opt("settled_tol_deg", settled_tol_deg, ge=0)
    require_columns(plateaus, ("start_s", "end_s", "pressure_bar"), "plateaus")
    fr = frame_arrays(synced)
    video_start = fr.video_start_s
    if video_start is None:
        if len(fr.t) == 0 or len(plateaus) == 0:
            return []
        raise InputError("synced table: log_time_s is missing or NaN (no sync); rest angles need the log clock")
    lt = fr.t + video_start
    t_flip = None
    if flipout is not None:
        if not isinstance(flipout, Flipout):
            raise InputError(f"flipout: expected the Flipout from detect_flipout, got {type(flipout).__name__}")
        t_flip = video_start + flipout.slip_time_s
    out: list[RestAngle] = []
    for k, row in enumerate(plateaus.itertuples(index=False)):
        a, b = float(row.start_s), float(row.end_s)
        if not (math.isfinite(a) and math.isfinite(b)) or b < a:
            continue
        if t_flip is not None and b > t_flip:
            continue
        w0 = b - sf * (b - a)
        if len(lt) == 0 or w0 < lt[0] or b > lt[-1]:
            continue
        win = (lt >= w0) & (lt <= b)
        use = win & fr.tracked
        n_win, n = int(win.sum()), int(use.sum())
        if n < max(3, mtf * n_win):
            continue
        th = fr.theta[use]
        q25, q50, q75 = np.percentile(th, [25, 50, 75])
        half = lt[use] >= 0.5 * (w0 + b)
        drift = (
            float(np.median(th[half]) - np.median(th[~half])) if half.any() and (~half).any() else math.nan
        )
        f = fr.normal[win]
        f = f[np.isfinite(f)]
        out.append(
            RestAngle(
                plateau=k,
                start_s=a,
                end_s=b,
                start_time_s=a - video_start,
                end_time_s=b - video_start,
                window_start_s=w0,
                pressure_bar=finite_or_none(row.pressure_bar),
                normal_N=finite_or_none(np.median(f)) if f.size else None,
                theta_deg=float(q50),
                theta_spread_deg=float(q75 - q25),
                theta_std_deg=float(np.std(th, ddof=1)) if th.size > 1 else 0.0,
                theta_drift_deg=finite_or_none(drift),
                settled=bool(math.isfinite(drift) and abs(drift) <= stol),
                n_frames=n,
            )
        )
    return out
