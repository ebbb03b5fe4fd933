"""Per-frame and per-sample signal helpers shared by :mod:`analysis.events` and :mod:`analysis.sync`.

Small pure functions on the synced / tracker tables and on raw logs:

- :func:`require_columns`, :func:`column` -- checked access to a DataFrame;
- :class:`FrameArrays` / :func:`frame_arrays` -- the per-frame arrays of a
  synced (or tracker) table: time, θ, which frames are measured, pressure,
  the measured normal force;
- :func:`runs`, :func:`robust_sigma` -- run-length and MAD noise;
- :func:`marker_array` -- the tracker's marker positions as a ``(T, n, 2)``
  array aligned with the frames; :func:`seen_unverified` -- the lost frames
  on which the tracker saw the pattern without verifying it;
- :func:`rotation_centre_px` -- the image position of the point the object
  turns about (a held object turns about a fixed point, a flying one moves);
- :func:`finite_series`, :func:`log_force_drops` -- sharp, lasting drops of
  the normal force in a raw F/T log, timed to a fraction of a sample.

Columns and units: ``docs/conventions.md``; the criteria are explained in
``docs/events.md`` and ``docs/sync.md``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from rotrack.errors import InputError

__all__ = [
    "MEASURED_STATUSES",
    "MAD_TO_SIGMA",
    "finite_or_none",
    "require_columns",
    "column",
    "FrameArrays",
    "frame_arrays",
    "runs",
    "robust_sigma",
    "marker_array",
    "SEEN_REASONS",
    "seen_unverified",
    "rotation_matrices",
    "RotationCentre",
    "rotation_centre_px",
    "finite_series",
    "LogDrop",
    "log_force_drops",
]

#: Statuses whose θ counts as measured.
MEASURED_STATUSES = ("tracked", "interpolated")

#: Standard deviation of a Gaussian per unit of median absolute deviation.
MAD_TO_SIGMA = 1.4826


def finite_or_none(x: Any) -> float | None:
    """``x`` as a float, or ``None`` for NaN, infinities, None and non-numbers (JSON has no NaN)."""
    if x is None:
        return None
    try:
        f = float(x)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def require_columns(df: pd.DataFrame, cols: tuple[str, ...], what: str) -> None:
    """:class:`InputError` (one line naming ``what`` and the column) unless ``df`` is a DataFrame with ``cols``."""
    if not isinstance(df, pd.DataFrame):
        raise InputError(f"{what}: expected a pandas DataFrame, got {type(df).__name__}")
    missing = [c for c in cols if c not in df.columns]
    if missing:
        have = ", ".join(map(str, df.columns[:12])) + (", ..." if len(df.columns) > 12 else "")
        raise InputError(f"{what}: missing column {missing[0]!r} (the columns are: {have})")


def column(df: pd.DataFrame, name: str) -> np.ndarray:
    """A float column as a new array (non-numbers -> NaN); all-NaN when the column is absent."""
    if name not in df.columns:
        return np.full(len(df), np.nan)
    return pd.to_numeric(df[name], errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)


@dataclass(frozen=True)
class FrameArrays:
    """The per-frame arrays of a synced (or tracker) table, shape ``(T,)`` each.

    Attributes
    ----------
    frame : int64 array
    t : float array
        ``time_s``, video time, s (strictly increasing).
    theta : float array
        ``theta_deg``, degrees (NaN where not measured).
    measured, tracked : bool arrays
        ``status`` in :data:`MEASURED_STATUSES` (resp. ``tracked``) and θ finite.
    log_t : float array
        ``log_time_s`` (NaN without a sync or column).
    pressure : float array
        ``pressure_bar`` (NaN without it).
    normal : float array
        ``normal_N``: the normal force the F/T sensor read (NaN without it).
    """

    frame: np.ndarray
    t: np.ndarray
    theta: np.ndarray
    measured: np.ndarray
    tracked: np.ndarray
    log_t: np.ndarray
    pressure: np.ndarray
    normal: np.ndarray

    @property
    def dt(self) -> float:
        """Median frame interval, s (1/30 when there are fewer than 2 frames)."""
        d = np.diff(self.t)
        return float(np.median(d)) if d.size else 1.0 / 30.0

    @property
    def video_start_s(self) -> float | None:
        """``median(log_time_s - time_s)``: the log-clock time of frame 0, or None without a sync."""
        off = self.log_t - self.t
        off = off[np.isfinite(off)]
        return float(np.median(off)) if off.size else None


def frame_arrays(table: pd.DataFrame, what: str = "synced table") -> FrameArrays:
    """:class:`FrameArrays` of a table with ``frame, time_s, theta_deg, status`` (optional ``log_time_s, pressure_bar, normal_N``).

    Raises
    ------
    InputError
        A missing column, non-finite or non-increasing ``time_s``, a
        non-numeric ``frame``.
    """
    require_columns(table, ("frame", "time_s", "theta_deg", "status"), what)
    t = column(table, "time_s")
    if len(t) and (not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0)):
        raise InputError(f"{what}: time_s must be finite and strictly increasing (one row per frame, in order)")
    status = table["status"].astype(str).to_numpy()
    theta = column(table, "theta_deg")
    measured = np.isin(status, MEASURED_STATUSES) & np.isfinite(theta)
    tracked = (status == "tracked") & np.isfinite(theta)
    frame = column(table, "frame")
    if not np.all(np.isfinite(frame)):
        raise InputError(f"{what}: column 'frame' has missing or non-numeric values")
    return FrameArrays(
        frame=frame.astype(np.int64),
        t=t,
        theta=theta,
        measured=measured,
        tracked=tracked,
        log_t=column(table, "log_time_s"),
        pressure=column(table, "pressure_bar"),
        normal=column(table, "normal_N"),
    )


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive ``(first, last)`` index pairs of the True runs of ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def robust_sigma(x: np.ndarray) -> float:
    """``1.4826 * MAD`` of the finite values of ``x``; 0 for fewer than 5 of them."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 5:
        return 0.0
    return float(MAD_TO_SIGMA * np.median(np.abs(x - np.median(x))))


def marker_array(markers: pd.DataFrame | None, frames: FrameArrays) -> np.ndarray | None:
    """``(T, n, 2)`` marker positions (px) aligned with ``frames``, or None without marker columns.

    ``markers`` is the tracker's table with ``m{i}_x_px, m{i}_y_px``; rows
    are aligned on ``frame`` when it has that column, else row by row.
    """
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
        [np.stack([column(markers, f"m{i}_x_px"), column(markers, f"m{i}_y_px")], axis=-1) for i in range(n)], axis=1
    )
    return _aligned(markers, xy, frames, "markers")


#: ``lost_reason`` values (docs/theta-csv.md) of frames on which the tracker measured the whole
#: pattern (its geometry and appearance held) but did not verify the measurement: the motion gate
#: rejected it (``motion``), it followed such a jump without being verified (``unverified``), or
#: its θ was too uncertain (``uncertainty``).  The pattern was in view on those frames.
SEEN_REASONS = ("motion", "unverified", "uncertainty")


def seen_unverified(markers: pd.DataFrame | None, frames: FrameArrays) -> np.ndarray:
    """``(T,)`` bool: frames not measured on which the tracker saw the pattern (``lost_reason`` in :data:`SEEN_REASONS`).

    ``markers`` is the tracker's table (aligned as in :func:`marker_array`);
    all False without it or without its ``lost_reason`` column (older tables,
    the template tracker's).
    """
    n = len(frames.frame)
    if markers is None or "lost_reason" not in markers.columns:
        return np.zeros(n, bool)
    flag = markers["lost_reason"].isin(SEEN_REASONS).to_numpy(dtype=np.float64)
    return (_aligned(markers, flag, frames, "markers") == 1.0) & ~frames.measured


def aligned_column(table: pd.DataFrame | None, name: str, frames: FrameArrays, what: str = "markers") -> np.ndarray:
    """Column ``name`` of ``table`` (e.g. the tracker's ``theta_sd_deg``) aligned with ``frames``, shape ``(T,)``.

    Aligned on ``frame`` when ``table`` has it, else row by row (``what``
    names the table in the error when the row counts differ); all NaN
    without the table or the column.
    """
    if table is None or name not in table.columns:
        return np.full(len(frames.frame), np.nan)
    return _aligned(table, column(table, name), frames, what)


def _aligned(table: pd.DataFrame, values: np.ndarray, frames: FrameArrays, what: str) -> np.ndarray:
    """Rows of ``values`` (one per row of ``table``) placed on the frames of ``frames`` (NaN where absent)."""
    if "frame" in table.columns:
        mf = column(table, "frame")
        pos = pd.Series(np.arange(len(mf)), index=mf)
        pos = pos[~pos.index.duplicated()]
        take = pos.reindex(frames.frame.astype(np.float64)).to_numpy()
        out = np.full((len(frames.frame),) + values.shape[1:], np.nan)
        ok = np.isfinite(take)
        out[ok] = values[take[ok].astype(np.int64)]
        return out
    if len(table) != len(frames.frame):
        raise InputError(
            f"{what}: {len(table)} rows but the synced table has {len(frames.frame)}; "
            "give a 'frame' column to align them"
        )
    return values


def rotation_matrices(theta_deg: np.ndarray) -> np.ndarray:
    """``(T, 2, 2)`` image-coordinate rotations by θ (counter-clockwise on screen, y down; conventions.md).

    A body vector ``v`` (px, at θ = 0) appears as ``R(θ) v``:
    ``R = [[cos θ, sin θ], [-sin θ, cos θ]]``.
    """
    a = np.radians(np.asarray(theta_deg, dtype=float))
    c, s = np.cos(a), np.sin(a)
    return np.stack([np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)], axis=-2)


@dataclass(frozen=True)
class RotationCentre:
    """Result of :func:`rotation_centre_px`.

    Attributes
    ----------
    xy_px : ndarray, shape (T, 2)
        Image position of the rotation centre on each frame (median over the
        markers seen), NaN where θ or every marker is missing.
    per_marker_px : ndarray, shape (T, n, 2)
        The centre as each marker puts it (``x_i + R(θ) b_i``), NaN where that
        marker is unseen.  The markers' estimates differ by the error of their
        offsets, so a centre compared across frames is compared marker by
        marker: the median over a changing set of markers jumps when one
        drops out.
    offsets_px : ndarray, shape (n, 2)
        Per marker, the body vector (at θ = 0) from the marker to the centre.
    sigma_px : float
        Standard uncertainty of those offsets (px): a frame pair turned by
        Δθ has its centre displacement uncertain by about ``|Δθ| sigma_px``
        (Δθ in rad).
    """

    xy_px: np.ndarray
    per_marker_px: np.ndarray
    offsets_px: np.ndarray
    sigma_px: float


def rotation_centre_px(theta_deg: np.ndarray, xy: np.ndarray, use: np.ndarray, *,
                       noise_floor_px: float = 0.05) -> RotationCentre:
    """The image position of the point the object turns about, per frame.

    A rigid object held by the fingers turns about a (nearly) fixed point:
    each marker ``i`` sits at ``x_i(t) = c(t) + R(θ_t) d_i`` with ``c`` the
    centre, moving only by the slow drift of the grip.  Between consecutive
    frames ``k, k+1`` (both in ``use``) that gives, per marker, the linear
    equations ``(R_{k+1} - R_k) b_i = -(x_i(k+1) - x_i(k))`` for the body
    vector ``b_i = -d_i`` from the marker to the centre.  They are solved as
    a Bayesian least-squares problem: the pairs weighted by their noise
    (robust scatter of the residuals), and a prior that puts the centre at
    the pattern's centroid with a standard deviation of the pattern's extent
    (the largest distance between markers).  Pairs at rest (Δθ ≈ 0) carry
    no information on ``b_i``; when the history never turned, the centre
    stays at the prior and ``sigma_px`` says so (the extent), so a fast
    first rotation is not mistaken for a translation.

    Parameters
    ----------
    theta_deg : array, shape (T,)
        θ per frame, degrees (image rotation; conventions.md).
    xy : array, shape (T, n, 2)
        Marker positions, px (NaN where not seen).
    use : bool array, shape (T,)
        Frames that may enter the fit (the held ones).
    noise_floor_px : float
        Smallest noise assumed for a marker's frame-to-frame step, px.

    Returns
    -------
    RotationCentre
        ``sigma_px``: the largest posterior standard deviation of the
        offsets (px).
    """
    th = np.asarray(theta_deg, dtype=float)
    xy = np.asarray(xy, dtype=float)
    n_t, n_m = xy.shape[0], xy.shape[1]
    R = rotation_matrices(np.where(np.isfinite(th), th, 0.0))
    use = np.asarray(use, dtype=bool) & np.isfinite(th)
    pair = use[:-1] & use[1:]
    vis = np.isfinite(xy).all(axis=-1)
    # the prior: the centre at the pattern's centroid, give or take the pattern's extent
    prior = np.zeros((n_m, 2))
    extent = 0.0
    full = use & vis.all(axis=1)
    if full.any():
        k0 = int(np.flatnonzero(full)[-1])
        cen = xy[k0].mean(axis=0)
        prior = (R[k0].T @ (cen - xy[k0]).T).T
        d = xy[k0][:, None, :] - xy[k0][None, :, :]
        extent = float(np.max(np.hypot(d[..., 0], d[..., 1])))
    sig_prior = max(extent, 1.0)
    steps = []
    rows: list[tuple[int, np.ndarray, np.ndarray]] = []
    for i in range(n_m):
        idx = np.flatnonzero(pair & vis[:-1, i] & vis[1:, i])
        if idx.size:
            A = (R[idx + 1] - R[idx]).reshape(-1, 2)
            y = -(xy[idx + 1, i] - xy[idx, i]).reshape(-1)
            rows.append((i, A, y))
            steps.append(y - A @ prior[i])
    # noise of one marker's frame-to-frame step about the held trend (drift and tracker noise)
    s_res = max(robust_sigma(np.concatenate(steps)) if steps else 0.0, float(noise_floor_px))
    offsets = prior.copy()
    sigmas = [sig_prior] * (n_m - len(rows))
    for i, A, y in rows:
        prec = A.T @ A / s_res**2 + np.eye(2) / sig_prior**2
        cov = np.linalg.inv(prec)
        offsets[i] = cov @ (A.T @ y / s_res**2 + prior[i] / sig_prior**2)
        sigmas.append(float(np.sqrt(np.max(np.linalg.eigvalsh(cov)))))
    sigma = float(np.median(sigmas)) if sigmas else math.inf
    centre = xy + np.einsum("tij,mj->tmi", R, offsets)
    centre[~np.isfinite(th)] = np.nan
    c = np.full((n_t, 2), np.nan)
    seen = np.isfinite(centre).all(axis=-1).any(axis=1)  # NaN already where θ is
    if seen.any():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # frames with some markers unseen
            c[seen] = np.nanmedian(centre[seen], axis=1)
    return RotationCentre(c, centre, offsets, sigma)


def finite_series(log: pd.DataFrame, col: str) -> tuple[np.ndarray, np.ndarray]:
    """``(log_time_s, col)`` as float arrays, non-finite rows dropped, sorted by time (stable)."""
    t = column(log, "log_time_s")
    y = column(log, col)
    ok = np.isfinite(t) & np.isfinite(y)
    order = np.argsort(t[ok], kind="stable")
    return t[ok][order], y[ok][order]


@dataclass(frozen=True)
class LogDrop:
    """A sharp, lasting drop of the normal force in a raw F/T log (:func:`log_force_drops`).

    Attributes
    ----------
    t_s : float
        Onset of the drop, log clock, s (between samples).
    level_N : float
        The force level before it (median over the level window), N.
    fall_s : float
        90 % -> 10 % fall time, s.
    sample_s : float
        Median sample interval of the log, s.
    """

    t_s: float
    level_N: float
    fall_s: float
    sample_s: float

    @property
    def u_s(self) -> float:
        """Standard uncertainty of ``t_s``: ``max(sample interval, fall time) / sqrt(12)``, s."""
        return max(self.sample_s, self.fall_s) / math.sqrt(12.0)


def _crossing(t: np.ndarray, f: np.ndarray, i0: int, level: float) -> float:
    """First time at or after row i0 where f falls below ``level`` (linear between samples)."""
    below = np.flatnonzero(f[i0:] < level)
    if below.size == 0:
        return math.nan
    j = i0 + int(below[0])
    if j == 0 or f[j - 1] == f[j]:
        return float(t[j])
    return float(t[j - 1] + (f[j - 1] - level) / (f[j - 1] - f[j]) * (t[j] - t[j - 1]))


def _drop_onset(t: np.ndarray, f: np.ndarray, c: int, sigma: float, lookback_s: float = 0.2) -> tuple[float, int]:
    """Onset of the drop whose first dropped sample is ``c``, and the last sample before it.

    The steepest falling segment in the ``lookback_s`` before ``c`` is part
    of the drop; walking back from it, the segments still falling at more
    than a quarter of that rate are too.  The sample ``m0`` before them is
    the last on the force's own trend (a line through it and the five samples
    before: the force may be sinking, e.g. while a fast rotation relaxes the
    grip).  The decay after it is read as an exponential (a line through
    ``log f`` of the falling samples above 5 % of the level); the onset is
    where it meets the trend, clipped to ``[t[m0 - 1], t[m0 + 1]]`` (the
    middle of ``[t[m0], t[m0 + 1]]`` when only one sample falls).
    """
    i0 = int(np.searchsorted(t, t[c] - lookback_s))
    i0 = max(min(i0, c - 1), 0)
    slopes = np.diff(f[i0 : c + 1]) / np.diff(t[i0 : c + 1])
    j = int(np.argmin(slopes))
    steep = slopes[j]
    while j > 0 and slopes[j - 1] < 0.25 * steep:
        j -= 1
    m0 = i0 + j  # the steep run starts at sample m0: m0 is the last sample on the force's own trend
    pre = np.arange(max(m0 - 5, 0), m0 + 1)
    if pre.size >= 2:
        line = np.polyfit(t[pre] - t[m0], f[pre], 1)
    else:
        line = np.array([0.0, float(f[m0])])

    def trend(x: float) -> float:
        return float(line[0] * (x - t[m0]) + line[1])

    lo, hi = float(t[m0]), float(t[m0 + 1])
    level = trend(lo)
    floor = max(0.05 * level, 5.0 * sigma)
    dec = [m0 + 1]
    while dec[-1] + 1 < f.size and f[dec[-1] + 1] < f[dec[-1]] and f[dec[-1] + 1] > floor and len(dec) < 8:
        dec.append(dec[-1] + 1)
    t0 = 0.5 * (lo + hi)
    if len(dec) >= 2 and level > f[dec[0]] > floor:
        beta, alpha = np.polyfit(t[dec], np.log(f[dec]), 1)
        if beta < 0:
            x = lo
            for _ in range(5):  # where the exponential meets the (sloping) trend
                x = (math.log(max(trend(x), 1e-12)) - alpha) / beta
            # sample m0 may itself have begun to fall (the onset just before it): allow the interval before
            t0 = float(np.clip(x, float(t[max(m0 - 1, 0)]), hi))
    return t0, m0


def log_force_drops(
    ft_log: pd.DataFrame,
    *,
    drop_fraction: float,
    drop_start_fraction: float,
    level_window_s: float,
    drop_hold_s: float,
    min_force_N: float,
) -> list[LogDrop]:
    """Sharp, lasting drops of ``normal_N`` in a raw F/T log, in time order.

    A drop is a sample below ``drop_fraction`` of the level (median over the
    previous ``level_window_s``, at least ``max(min_force_N, 10 sigma)``)
    that stays below for ``drop_hold_s``.  Its onset is the knee before the
    steep fall (:func:`_drop_onset`): where the decay, read as an
    exponential, leaves the force just before it.  A further drop needs the
    force back above half the level first.  ``drop_start_fraction`` is not
    used for the onset (a fast rotation can lower the force below it before
    the slip); it is accepted for the callers' one set of options.

    Parameters
    ----------
    ft_log : pandas.DataFrame
        ``log_time_s, normal_N`` (the F/T reader's table).  Not modified.

    Returns
    -------
    list of LogDrop
    """
    require_columns(ft_log, ("log_time_s", "normal_N"), "F/T log")
    t, f = finite_series(ft_log, "normal_N")
    if t.size < 10:
        return []
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, f = t[keep], f[keep]
    h = float(np.median(np.diff(t)))
    sigma = robust_sigma(np.diff(f)) / math.sqrt(2.0)
    s = pd.Series(f, index=pd.to_timedelta(t - t[0], unit="s"))
    level = s.rolling(pd.Timedelta(seconds=level_window_s), closed="left", min_periods=3).median().to_numpy()
    floor = max(min_force_N, 10.0 * sigma)
    lev0 = np.nan_to_num(level)
    cand = np.isfinite(level) & (level >= floor) & (f < drop_fraction * lev0)
    out: list[LogDrop] = []
    i_next = 0
    for c in np.flatnonzero(cand).tolist():
        if c < i_next:
            continue
        lev = float(level[c])
        hold = (t >= t[c]) & (t <= t[c] + drop_hold_s)
        if not np.all(f[hold] < drop_fraction * lev):
            continue
        t0, m0 = _drop_onset(t, f, c, sigma)
        fall = _crossing(t, f, m0, 0.1 * lev) - _crossing(t, f, m0, 0.9 * lev)
        out.append(LogDrop(t0, lev, float(fall) if math.isfinite(fall) else h, h))
        back = np.flatnonzero((np.arange(f.size) > c) & (f >= 0.5 * lev))
        if back.size == 0:
            break
        i_next = int(back[0])
    return out
