"""Events in a synced experiment: rotation onset, flip-out, rest angles per pressure plateau.

All functions are pure: they take the synced table (one row per video frame,
see :func:`analysis.sync.build_synced` and ``docs/sync.md``) and/or a log, never
modify their inputs and return plain dicts / new DataFrames whose numbers are
Python floats or ``None`` (for NaN), ready for ``json.dump``.

The criteria, thresholds and why they were chosen are in ``docs/events.md``;
units and time bases follow ``docs/conventions.md`` (``time_s`` = video time,
``log_time_s`` = the logs' clock).

The synced table's columns used here: ``frame``, ``time_s``, ``theta_deg``,
``status`` (``tracked`` / ``interpolated`` / ``lost``), and where present
``log_time_s``, ``pressure_bar``, ``preload_N``.  A frame is *measured* when
its status is ``tracked`` or ``interpolated`` and its θ is finite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import pandas as pd
from scipy.ndimage import median_filter

from rotrack.errors import InputError

__all__ = [
    "FlipoutParams",
    "detect_onset",
    "detect_flipout",
    "find_plateaus",
    "rest_angles",
]

#: Statuses whose θ counts as measured.
MEASURED_STATUSES = ("tracked", "interpolated")

#: ``method`` values of :func:`detect_flipout`.
FLIPOUT_METHODS = ("theta", "force", "theta+force")

_MAD_TO_SIGMA = 1.4826


# --------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------


def _num(name: str, value: Any, *, minimum: float | None = None, strict: bool = False,
         maximum: float | None = None) -> float:
    """``value`` as a finite float within bounds, else :class:`InputError`."""
    ok = not isinstance(value, bool)
    try:
        x = float(value)
    except (TypeError, ValueError):
        ok = False
        x = math.nan
    if ok and not math.isfinite(x):
        ok = False
    if ok and minimum is not None and (x < minimum or (strict and x == minimum)):
        ok = False
    if ok and maximum is not None and x > maximum:
        ok = False
    if not ok:
        rng = []
        if minimum is not None:
            rng.append(f"{'>' if strict else '>='} {minimum:g}")
        if maximum is not None:
            rng.append(f"<= {maximum:g}")
        expected = "a finite number" + (" " + " and ".join(rng) if rng else "")
        raise InputError(f"{name} = {value!r} is invalid: expected {expected}")
    return x


def _json(x: Any) -> float | None:
    """A float, or ``None`` for NaN / missing."""
    if x is None:
        return None
    try:
        f = float(x)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _require(df: pd.DataFrame, cols: tuple[str, ...], what: str) -> None:
    if not isinstance(df, pd.DataFrame):
        raise InputError(f"{what}: expected a pandas DataFrame, got {type(df).__name__}")
    missing = [c for c in cols if c not in df.columns]
    if missing:
        have = ", ".join(map(str, df.columns[:12])) + (", ..." if len(df.columns) > 12 else "")
        raise InputError(f"{what}: missing column {missing[0]!r} (the columns are: {have})")


def _col(df: pd.DataFrame, name: str) -> np.ndarray:
    """A float column as an array, all-NaN when the column is absent."""
    if name not in df.columns:
        return np.full(len(df), np.nan)
    return pd.to_numeric(df[name], errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)


@dataclass(frozen=True)
class _Frames:
    """The synced table's per-frame arrays."""

    frame: np.ndarray
    t: np.ndarray
    theta: np.ndarray
    measured: np.ndarray
    tracked: np.ndarray
    log_t: np.ndarray
    pressure: np.ndarray
    preload: np.ndarray

    @property
    def dt(self) -> float:
        """Median frame interval, s (1/30 when there are fewer than 2 frames)."""
        d = np.diff(self.t)
        return float(np.median(d)) if d.size else 1.0 / 30.0

    def event(self, i: int) -> dict:
        """The standard fields of an event at row ``i``."""
        return {
            "frame": int(self.frame[i]),
            "time_s": float(self.t[i]),
            "log_time_s": _json(self.log_t[i]),
            "theta_deg": _json(self.theta[i]),
            "pressure_bar": _json(self.pressure[i]),
            "preload_N": _json(self.preload[i]),
        }


def _frames(synced: pd.DataFrame, what: str = "synced table") -> _Frames:
    _require(synced, ("frame", "time_s", "theta_deg", "status"), what)
    t = _col(synced, "time_s")
    if len(t) and (not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0)):
        raise InputError(f"{what}: time_s must be finite and strictly increasing (one row per frame, in order)")
    status = synced["status"].astype(str).to_numpy()
    theta = _col(synced, "theta_deg")
    measured = np.isin(status, MEASURED_STATUSES) & np.isfinite(theta)
    tracked = (status == "tracked") & np.isfinite(theta)
    frame = pd.to_numeric(synced["frame"], errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
    if not np.all(np.isfinite(frame)):
        raise InputError(f"{what}: column 'frame' has missing or non-numeric values")
    return _Frames(
        frame=frame.astype(np.int64),
        t=t,
        theta=theta,
        measured=measured,
        tracked=tracked,
        log_t=_col(synced, "log_time_s"),
        pressure=_col(synced, "pressure_bar"),
        preload=_col(synced, "preload_N"),
    )


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive ``(first, last)`` index pairs of the True runs of ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def _robust_sigma(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 5:
        return 0.0
    return float(_MAD_TO_SIGMA * np.median(np.abs(x - np.median(x))))


# --------------------------------------------------------------------------
# onset
# --------------------------------------------------------------------------


def detect_onset(synced: pd.DataFrame, *, threshold_deg: float = 5.0, hold_s: float = 0.25) -> dict | None:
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
    rotation that goes straight into a flip-out still is.

    Parameters
    ----------
    synced : pandas.DataFrame
        The synced table (columns ``frame, time_s, theta_deg, status``; also
        ``log_time_s, pressure_bar, preload_N`` where present).  Not modified.
    threshold_deg : float
        ``|θ|`` threshold, degrees, > 0 (the object may turn either way).
    hold_s : float
        Persistence, s of video time, >= 0.

    Returns
    -------
    dict or None
        ``{frame, time_s, log_time_s, theta_deg, pressure_bar, preload_N}`` of
        the run's first frame (floats; ``None`` for values not available), or
        ``None`` when θ never crosses the threshold persistently.

    Raises
    ------
    InputError
        Missing columns, non-increasing ``time_s``, bad options.
    """
    thr = _num("threshold_deg", threshold_deg, minimum=0.0, strict=True)
    hold = _num("hold_s", hold_s, minimum=0.0)
    fr = _frames(synced)
    idx = np.flatnonzero(fr.measured)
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
            return fr.event(int(idx[k]))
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
    jump_deg : float
        A frame is *wild* (the object no longer held) when its θ deviates from
        the straight-line extrapolation of the last two held frames by more
        than ``max(jump_deg, noise_factor * sigma)``, degrees.  Default 1°.
    jump_px : float
        The same for the marker positions (median over the markers of the
        distance to their extrapolated positions), px.  Default 4 px.  Used
        only when a marker table is given.
    noise_factor : float
        Multiplier of the robust noise ``sigma`` of those extrapolation
        residuals, measured over the second before the search window.
        Default 8.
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
        ``resume_change_deg``.  Default 0.5 s.
    resume_change_deg : float
        See ``min_lost_s``.  Default 5°.
    require_motion : bool
        With θ alone, require a wild frame (a visible jump) before the loss.
        Default False: the tracker usually loses a flying object at once
        (motion blur), so a long loss to the end of the video is evidence
        enough.  Set True where the pattern may disappear for good for other
        reasons (the object taken out by hand at the end) and there is no
        F/T log.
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
        θ and force events within this time (s) are the same event.
        Default 0.15 s.
    """

    jump_deg: float = 1.0
    jump_px: float = 4.0
    noise_factor: float = 8.0
    max_wild_s: float = 0.25
    min_lost_frames: int = 3
    min_lost_s: float = 0.5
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
                if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                    raise InputError(f"min_lost_frames = {v!r} is invalid: expected an integer >= 1")
            elif f.name in ("drop_fraction", "drop_start_fraction"):
                _num(f.name, v, minimum=0.0, strict=True, maximum=1.0)
            elif f.name in ("min_force_N", "resume_change_deg", "noise_factor"):
                _num(f.name, v, minimum=0.0)
            else:
                _num(f.name, v, minimum=0.0, strict=True)


@dataclass(frozen=True)
class _ThetaLoss:
    """A loss for good found from θ (internal, also used by :mod:`analysis.sync`)."""

    last_held: int           # row index of the last held frame
    first_lost: int          # row index of the loss run's first frame
    wild: tuple[int, ...]    # measured rows judged wild, before the loss
    motion: bool             # a wild frame was seen
    threshold_deg: float
    slip_time_s: float       # sub-frame estimate of when the hold ended (video time)


def _marker_array(markers: pd.DataFrame | None, fr: _Frames) -> np.ndarray | None:
    """``(T, n, 2)`` marker positions aligned with the synced rows, or None."""
    if markers is None:
        return None
    if not isinstance(markers, pd.DataFrame):
        raise InputError(f"markers: expected a pandas DataFrame, got {type(markers).__name__}")
    n = 0
    while f"m{n}_x_px" in markers.columns and f"m{n}_y_px" in markers.columns:
        n += 1
    if n == 0:
        return None
    xy = np.stack(
        [np.stack([_col(markers, f"m{i}_x_px"), _col(markers, f"m{i}_y_px")], axis=-1) for i in range(n)], axis=1
    )
    if "frame" in markers.columns:
        mf = pd.to_numeric(markers["frame"], errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
        pos = pd.Series(np.arange(len(mf)), index=mf)
        pos = pos[~pos.index.duplicated()]
        take = pos.reindex(fr.frame.astype(np.float64)).to_numpy()
        out = np.full((len(fr.frame), n, 2), np.nan)
        ok = np.isfinite(take)
        out[ok] = xy[take[ok].astype(np.int64)]
        return out
    if len(markers) != len(fr.frame):
        raise InputError(
            f"markers: {len(markers)} rows but the synced table has {len(fr.frame)}; give a 'frame' column to align them"
        )
    return xy


def _extrap(t, y, a: int, b: int, i: int):
    """Value at ``t[i]`` on the line through rows a and b (works on arrays)."""
    return y[b] + (y[b] - y[a]) * ((t[i] - t[b]) / (t[b] - t[a]))


def _marker_dev(xy: np.ndarray | None, t: np.ndarray, a: int, b: int, i: int) -> float:
    if xy is None:
        return math.nan
    pred = _extrap(t, xy, a, b, i)
    d = np.hypot(*(xy[i] - pred).T)
    d = d[np.isfinite(d)]
    return float(np.median(d)) if d.size else math.nan


def _wild_scan(fr: _Frames, xy: np.ndarray | None, first_lost: int, prm: FlipoutParams) -> _ThetaLoss | None:
    """Find where the hold ended before the loss starting at row ``first_lost``."""
    t, th = fr.t, fr.theta
    m_idx = np.flatnonzero(fr.measured[:first_lost])
    if m_idx.size == 0:
        return None
    t_lo = t[first_lost] - prm.max_wild_s
    before = m_idx[t[m_idx] < t_lo]
    window = m_idx[t[m_idx] >= t_lo]
    if before.size < 2:  # too little history: treat the first two measured frames as held
        if m_idx.size < 3:
            return _ThetaLoss(int(m_idx[-1]), first_lost, (), False, prm.jump_deg,
                              _mid(fr, int(m_idx[-1])))
        before, window = m_idx[:2], m_idx[2:]
    # noise of the extrapolation residuals over the second before the window
    hist = before[t[before] >= t[before[-1]] - 1.0]
    res_deg, res_px = [], []
    for a, b, i in zip(hist[:-2], hist[1:-1], hist[2:]):
        res_deg.append(th[i] - _extrap(t, th, a, b, i))
        res_px.append(_marker_dev(xy, t, a, b, i))
    thr = max(prm.jump_deg, prm.noise_factor * _robust_sigma(np.asarray(res_deg)))
    thr_px = max(prm.jump_px, prm.noise_factor * _robust_sigma(np.asarray(res_px)))
    p2, p1 = int(before[-2]), int(before[-1])
    first_wild = None
    dev_wild = math.nan
    for i in window.tolist():
        dev = th[i] - _extrap(t, th, p2, p1, i)
        dpx = _marker_dev(xy, t, p2, p1, i)
        if abs(dev) > thr or (math.isfinite(dpx) and dpx > thr_px):
            first_wild, dev_wild = i, dev
            break
        p2, p1 = p1, i
    last_held = p1
    if first_wild is None:
        return _ThetaLoss(last_held, first_lost, (), False, thr, _mid(fr, last_held))
    wild = tuple(int(i) for i in window[window >= first_wild])
    # sub-frame: if the object spins steadily over the first two wild frames,
    # extrapolate that spin back to where it leaves the held trend
    t_slip = _mid(fr, last_held)
    if len(wild) >= 2:
        w, w2 = wild[0], wild[1]
        rate_trend = (th[p1] - th[p2]) / (t[p1] - t[p2])
        omega = (th[w2] - th[w]) / (t[w2] - t[w]) - rate_trend
        if omega != 0 and math.copysign(1.0, omega) == math.copysign(1.0, dev_wild):
            t_slip = float(np.clip(t[w] - dev_wild / omega, t[last_held], t[w]))
    return _ThetaLoss(last_held, first_lost, wild, True, thr, t_slip)


def _mid(fr: _Frames, k: int) -> float:
    """Midpoint between row k's time and the next frame's (the hold ended in between)."""
    if k + 1 < len(fr.t):
        return 0.5 * (fr.t[k] + fr.t[k + 1])
    return float(fr.t[k])


def _theta_losses(fr: _Frames, xy: np.ndarray | None, prm: FlipoutParams) -> tuple[_ThetaLoss | None, _ThetaLoss | None]:
    """``(first loss with a visible jump, first loss without one)`` from θ."""
    n = len(fr.t)
    motion = bare = None
    for a, b in _runs(~fr.measured):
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
            long_enough = True
        loss = _wild_scan(fr, xy, a, prm)
        if loss is None:
            continue
        if loss.motion:
            motion = loss
            break
        if bare is None and long_enough:
            bare = loss
    return motion, bare


@dataclass(frozen=True)
class _ForceDrop:
    start: int     # first row of the drop
    level_N: float  # level before


def _force_drops(fr: _Frames, prm: FlipoutParams) -> list[_ForceDrop]:
    """Sharp, lasting drops of the per-frame normal force."""
    f = fr.preload
    ok = np.isfinite(f)
    if ok.sum() < 5:
        return []
    s = pd.Series(np.where(ok, f, np.nan), index=pd.to_timedelta(fr.t, unit="s"))
    level = (
        s.rolling(pd.Timedelta(seconds=prm.level_window_s), closed="left", min_periods=3).median().to_numpy()
    )
    cand = ok & np.isfinite(level) & (level >= prm.min_force_N) & (f < prm.drop_fraction * np.nan_to_num(level))
    out: list[_ForceDrop] = []
    i_next = 0
    for c in np.flatnonzero(cand).tolist():
        if c < i_next:
            continue
        lev = float(level[c])
        sl = (fr.t >= fr.t[c]) & (fr.t <= fr.t[c] + prm.drop_hold_s) & ok
        if not np.all(f[sl] < prm.drop_fraction * lev):
            continue
        j = c
        while j - 1 >= 0 and ok[j - 1] and f[j - 1] < prm.drop_start_fraction * lev and fr.t[c] - fr.t[j - 1] <= 0.1:
            j -= 1
        out.append(_ForceDrop(j, lev))
        # a further drop needs the force to come back first
        back = np.flatnonzero(ok & (np.arange(len(f)) > c) & (f >= 0.5 * lev))
        if back.size == 0:
            break
        i_next = int(back[0])
    return out


def detect_flipout(
    synced: pd.DataFrame,
    *,
    markers: pd.DataFrame | None = None,
    params: FlipoutParams = FlipoutParams(),
) -> dict | None:
    """The grasp failure: the last frame on which the object is still held.

    Two signals, used where present (criteria in ``docs/events.md``):

    **θ / markers.**  The pattern is *lost for good*: a run of lost frames
    that lasts to the end of the video (at least ``min_lost_s``, or
    ``min_lost_frames`` when a wild frame precedes it), or that lasts
    ``min_lost_s`` and after which θ resumes changed by at least
    ``resume_change_deg`` (the object found again lying elsewhere).  Short
    occlusions (interpolated or lost frames then tracked again at the same
    pose) never qualify.  In the
    ``max_wild_s`` before the loss, each measured frame is compared with the
    straight-line extrapolation of the last two held frames; the first frame
    deviating by more than ``max(jump_deg, noise_factor * sigma)`` (or whose
    markers deviate by more than ``max(jump_px, ...)``) is the first *wild*
    frame -- the sudden jump in angular speed or translation of the object
    leaving.  The frame before it is the last held one; with no wild frame it
    is the last measured frame before the loss.

    **Normal force.**  ``preload_N`` falls below ``drop_fraction`` (0.2) of its
    median over the previous ``level_window_s`` and stays there for
    ``drop_hold_s``; the drop starts on the first frame below
    ``drop_start_fraction`` (0.9) of that level and the last held frame is the
    one before.

    Decision: a θ loss after a jump is a flip-out (``"theta"``), confirmed
    to ``"theta+force"`` when a force drop lies within ``agree_s``.  A θ loss
    without a jump is ``"theta+force"`` with such a drop; it is ``"theta"``
    alone only when there is no force signal around it (no F/T log) and
    ``require_motion`` is False -- with a force signal but no drop the object
    was still loaded, so the loss was an occlusion.  A force drop with
    no θ loss is ``"force"`` unless the video contradicts it (the object
    tracked on most frames just after the drop), then it is ignored.  The
    frame comes from θ whenever θ decided.

    Parameters
    ----------
    synced : pandas.DataFrame
        The synced table (``frame, time_s, theta_deg, status``; optional
        ``log_time_s, pressure_bar, preload_N``).  Not modified.
    markers : pandas.DataFrame, optional
        The tracker's table with ``m{i}_x_px, m{i}_y_px`` (aligned on
        ``frame`` when both have it, else row by row).  Adds the translation
        test.
    params : FlipoutParams
        Thresholds.

    Returns
    -------
    dict or None
        ``frame`` (last held frame), ``time_s``, ``log_time_s``, ``theta_deg``
        (θ on that frame: the measured flip-out angle; the last measured θ
        before it when that frame has none), ``pressure_bar``, ``preload_N``,
        ``method`` (``"theta"``, ``"force"`` or ``"theta+force"``),
        ``first_lost_frame`` (first frame of the final loss, or None),
        ``n_wild_frames``, ``force_drop_frame`` (first frame of the force
        drop, or None) and ``note`` (a remark such as a disagreement between
        the signals, or None).  ``None`` when there is no flip-out.

    Raises
    ------
    InputError
        Missing columns, non-increasing ``time_s``, bad marker table.
    """
    if not isinstance(params, FlipoutParams):
        raise InputError(f"params: expected a FlipoutParams, got {type(params).__name__}")
    fr = _frames(synced)
    if len(fr.t) < 3:
        return None
    xy = _marker_array(markers, fr)
    motion, bare = _theta_losses(fr, xy, params)
    drops = _force_drops(fr, params)

    def drop_near(k: int) -> _ForceDrop | None:
        near = [d for d in drops if abs(fr.t[max(d.start - 1, 0)] - fr.t[k]) <= params.agree_s + 1e-9]
        return min(near, key=lambda d: abs(fr.t[max(d.start - 1, 0)] - fr.t[k])) if near else None

    def result(k: int, method: str, loss: _ThetaLoss | None, drop: _ForceDrop | None, note: str | None) -> dict:
        out = fr.event(k)
        if out["theta_deg"] is None:
            prev = np.flatnonzero(fr.measured[: k + 1])
            if prev.size:
                out["theta_deg"] = float(fr.theta[prev[-1]])
        out.update(
            method=method,
            first_lost_frame=None if loss is None else int(fr.frame[loss.first_lost]),
            n_wild_frames=0 if loss is None else len(loss.wild),
            force_drop_frame=None if drop is None else int(fr.frame[drop.start]),
            note=note,
        )
        return out

    if motion is not None:
        d = drop_near(motion.last_held)
        if d is not None:
            return result(motion.last_held, "theta+force", motion, d, None)
        note = None
        if drops:
            note = (
                f"force drop at frame {int(fr.frame[drops[0].start])} does not match the theta event "
                f"(more than {params.agree_s:g} s apart); check the sync"
            )
        return result(motion.last_held, "theta", motion, None, note)
    if bare is not None:
        d = drop_near(bare.last_held)
        if d is not None:
            return result(bare.last_held, "theta+force", bare, d, "no visible jump before the loss")
        # from θ alone only where there is no force to check it against
        k0 = bare.last_held
        around = (fr.t >= fr.t[k0] - params.level_window_s) & (fr.t <= fr.t[k0] + params.level_window_s)
        if not params.require_motion and not np.isfinite(fr.preload[around]).any():
            return result(k0, "theta", bare, None, "no visible jump before the loss")
    for d in drops:
        k = d.start - 1
        if k < 0:
            continue
        lo, hi = fr.t[k] + params.max_wild_s, fr.t[k] + params.max_wild_s + params.min_lost_s
        after = (fr.t > lo) & (fr.t <= hi)
        if after.any() and fr.tracked[after].mean() >= 0.5:
            continue  # the video shows the object still there: not a flip-out
        return result(k, "force", None, d, None)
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
    _require(pressure_log, ("log_time_s", "pressure_bar"), "pressure log")
    min_d = _num("min_duration_s", min_duration_s, minimum=0.0, strict=True)
    t = _col(pressure_log, "log_time_s")
    p = _col(pressure_log, "pressure_bar")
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
        sigma = _robust_sigma(np.diff(p)) / math.sqrt(2.0) if p.size > 5 else 0.0
        tol = max(0.01, 5.0 * sigma)
    else:
        tol = _num("tol_bar", tol_bar, minimum=0.0, strict=True)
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
    flipout: dict | None = None,
    settle_fraction: float = 0.5,
    min_tracked_fraction: float = 0.5,
    settled_tol_deg: float = 0.5,
) -> list[dict]:
    """The settled θ on each pressure plateau before the flip-out.

    For each plateau ``[start_s, end_s]`` (log clock) the *settle window* is
    its last ``settle_fraction``: ``[end_s - settle_fraction * (end_s -
    start_s), end_s]``.  The rest angle is the median θ over the ``tracked``
    frames in that window (interpolated frames are not measurements), its
    spread the inter-quartile range.

    A plateau is left out when

    - it ends after the flip-out (``flipout`` given: the plateau on which the
      object flew out and all later ones), or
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
    flipout : dict, optional
        From :func:`detect_flipout`; its ``time_s`` (video time of the last
        held frame) is converted to the log clock.
    settle_fraction : float
        Fraction of each plateau (its end) over which θ is settled, in (0, 1].
    min_tracked_fraction : float
        See above, in [0, 1].
    settled_tol_deg : float
        ``settled`` is True when ``|theta_drift_deg| <= settled_tol_deg``.
        Unsettled plateaus are kept (flagged), not dropped.

    Returns
    -------
    list of dict
        One dict per kept plateau, in time order: ``plateau`` (row of
        ``plateaus``), ``start_s``, ``end_s`` (log clock), ``start_time_s``,
        ``end_time_s`` (the same on the video clock), ``window_start_s`` (log
        clock), ``pressure_bar`` (the plateau's level from the log),
        ``preload_N`` (median of the synced ``preload_N`` over all frames of
        the window, None without a F/T log), ``theta_deg`` (median),
        ``theta_spread_deg`` (IQR, q75 - q25), ``theta_std_deg``,
        ``theta_drift_deg`` (median of the window's second half minus median
        of its first half: near 0 when settled), ``settled`` (bool, see
        ``settled_tol_deg``), ``n_frames`` (tracked frames used).

    Raises
    ------
    InputError
        Missing columns, no ``log_time_s`` (no sync), bad options.
    """
    sf = _num("settle_fraction", settle_fraction, minimum=0.0, strict=True, maximum=1.0)
    mtf = _num("min_tracked_fraction", min_tracked_fraction, minimum=0.0, maximum=1.0)
    stol = _num("settled_tol_deg", settled_tol_deg, minimum=0.0)
    _require(plateaus, ("start_s", "end_s", "pressure_bar"), "plateaus")
    fr = _frames(synced)
    off = fr.log_t - fr.t
    off = off[np.isfinite(off)]
    if off.size == 0:
        if len(fr.t) == 0 or len(plateaus) == 0:
            return []
        raise InputError("synced table: log_time_s is missing or NaN (no sync); rest angles need the log clock")
    video_start = float(np.median(off))
    lt = fr.t + video_start
    t_flip = None
    if flipout is not None:
        tf = _json(flipout.get("time_s")) if isinstance(flipout, dict) else None
        if tf is None:
            raise InputError("flipout: expected the dict from detect_flipout with a 'time_s'")
        t_flip = video_start + tf
    out: list[dict] = []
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
        f = fr.preload[win]
        f = f[np.isfinite(f)]
        out.append(
            {
                "plateau": k,
                "start_s": a,
                "end_s": b,
                "start_time_s": a - video_start,
                "end_time_s": b - video_start,
                "window_start_s": w0,
                "pressure_bar": _json(row.pressure_bar),
                "preload_N": _json(np.median(f)) if f.size else None,
                "theta_deg": float(q50),
                "theta_spread_deg": float(q75 - q25),
                "theta_std_deg": float(np.std(th, ddof=1)) if th.size > 1 else 0.0,
                "theta_drift_deg": _json(drift),
                "settled": bool(math.isfinite(drift) and abs(drift) <= stol),
                "n_frames": n,
            }
        )
    return out
