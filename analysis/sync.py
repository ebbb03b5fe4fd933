"""Put the video and the logs on one clock: estimate ``video_start`` and build the synced table.

``video_start`` is the log-clock time of video frame 0
(``log_time_s = video_start + time_s``, ``docs/conventions.md``).  It is given
in the manifest (``[sync] video_start``) or, with ``video_start = "auto"``,
estimated from the data by :func:`estimate_offset`:

(a) **force drop** -- the video shows the flip-out and the F/T log shows the
    normal force collapsing at the same physical moment:
    ``video_start = t_drop(log) - t_slip(video)``;
(b) **pressure correlation** -- the onsets of rotation in the video (rising
    edges of ``|dθ/dt|``) are cross-correlated with the pressure log's steps
    (rising edges of ``|dP/dt|``) over the admissible lags and the peak is
    taken;
(c) both, when both are available and agree.

:func:`build_synced` then makes the per-frame table used by
:mod:`analysis.events`.  Method, definitions of confidence and uncertainty,
and the measured accuracy are in ``docs/sync.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.ndimage import gaussian_filter1d, maximum_filter1d
from scipy.signal import fftconvolve, find_peaks, lfilter
from scipy.special import erf

from rotrack.analysis.events import FlipoutParams, VideoLoss, detect_onset, video_losses
from rotrack.analysis.signals import (
    LogDrop,
    finite_series,
    frame_arrays,
    log_force_drops,
    marker_array,
    require_columns,
    seen_unverified,
)
from rotrack.errors import InputError
from rotrack.validate import check_number
from rotrack.calibration.logs import overlap_check

__all__ = [
    "SyncEstimate",
    "SyncParams",
    "estimate_offset",
    "build_synced",
    "FT_COLUMNS",
]

#: F/T channel columns carried into the synced table when the log has them.
FT_COLUMNS = ("fx_N", "fy_N", "fz_N", "tx_Nm", "ty_Nm", "tz_Nm")

_HINT = "set [sync] video_start to the log-clock time of video frame 0"


@dataclass(frozen=True)
class SyncEstimate:
    """The result of :func:`estimate_offset`.

    Parameters
    ----------
    video_start_s : float
        Estimated log-clock time of video frame 0, s.
    method : str
        ``"force-drop"``, ``"pressure-correlation"`` or
        ``"force-drop+pressure-correlation"`` (both agreed; the value is the
        force-drop one).
    confidence : float
        0..1.  For the force drop: ``erf(dt_frame / (sqrt(2) u))`` -- the
        probability of being within one frame interval of the truth for a
        Gaussian error of standard deviation ``u = uncertainty_s`` -- times
        0.8 when the video shows no visible jump before the loss.  For the
        correlation: the same Gaussian factor times ``1 - r2/r1`` (``r1``
        the peak's correlation, ``r2`` the best correlation outside the
        peak's lobe: 0 for two equal peaks).  Combined (agreeing):
        ``1 - (1 - c_a)(1 - c_b)``; disagreeing: the one returned, halved.
    uncertainty_s : float
        Standard uncertainty ``u`` of ``video_start_s``, s (``docs/sync.md``).
    details : str
        One line: the events / peak used.
    """

    video_start_s: float
    method: str
    confidence: float
    uncertainty_s: float
    details: str

    #: Coverage factor of :attr:`half_width_s` (``docs/sync.md``: checked to
    #: cover the real error on >= 95 % of many generated experiments).
    COVERAGE_K = 2.0

    @property
    def half_width_s(self) -> float:
        """The stated ``±``: ``COVERAGE_K * uncertainty_s``, s (the 95 % interval)."""
        return self.COVERAGE_K * self.uncertainty_s

    def text(self) -> str:
        """One line for a person: value, ``± half_width_s`` (95 %), confidence, method."""
        return (f"video_start = {self.video_start_s:.3f} s ± {self.half_width_s:.3f} s (95 %), "
                f"confidence {self.confidence:.2f}, {self.method}")


@dataclass(frozen=True)
class SyncParams:
    """Options of :func:`estimate_offset`.

    Parameters
    ----------
    search_s : (float, float), optional
        Range of ``video_start`` values (log clock, s) the correlation may
        return.  Default: every lag at which the video overlaps the pressure
        log by ``min_overlap``.  Narrow it with a rough prior (e.g. the
        container's creation time ± a few s) when the staircase is regular.
    min_overlap : float
        Fraction (0..1] of the used part of the video (from the first
        rotation on, see ``pre_rotation_s``) that the pressure log must cover
        at a lag.  Default 0.9: the log is expected to run during the whole
        experiment; lags that put the rotation before the log's start fit
        spurious step patterns too easily.
    grid_s : float
        Common resampling step for the correlation, s.  Default 0.005 s.
    smooth_s : float
        Gaussian smoothing (standard deviation, s) of θ and pressure before
        differentiating.  Default 0.05 s.
    hump_window_s : float
        Window of the running maximum that scales each burst of θ-rate and
        pressure-rate to about 1.  Default 0.5 s.
    response_s : tuple of float
        First-order response lags (s) tried between a pressure step and the
        θ response; the one with the highest peak is used.  Default
        (0, 0.025, 0.05, 0.1, 0.2).
    min_rotation_deg : float
        Below this range of θ the video "shows no rotation".  Default 1°.
    pre_rotation_s : float
        The correlation uses the video from ``pre_rotation_s`` before the
        first rotation (``|θ| >= min_rotation_deg`` held for 0.25 s) on: the
        pressure steps before it (below the instability preload) move
        nothing and must not count against the right lag.  Default 0.2 s.
    min_corr : float
        A correlation peak below this is "flat": undecidable.  Default 0.3.
    max_peak_ratio : float
        A second peak at least this fraction of the first is "two comparable
        peaks": undecidable.  Default 0.8.
    min_steps : int
        The pressure steps the best lag must put under the rotating part of
        the video, at least.  Default 2: with one step the rotation's delay
        after it (a first rotation grows slowly from the instability) cannot
        be told from the clock offset -- undecidable.
    agree_frames : float
        (a) and (b) agree when within ``max(agree_frames * dt_frame,
        3 * combined uncertainty)``.  Default 3.
    alt_peak_ratio : float
        When (a) and (b) disagree, (a) is kept if the correlation scores at
        least this fraction of its peak within that tolerance of (a)'s value
        (the correlation has a second peak there).  Default 0.5.
    flipout : FlipoutParams
        Thresholds for the flip-out in the video and the force drop in the
        F/T log (``drop_fraction``, ``drop_start_fraction``,
        ``level_window_s``, ``drop_hold_s``, ``min_force_N``).
    """

    search_s: tuple[float, float] | None = None
    min_overlap: float = 0.9
    grid_s: float = 0.005
    smooth_s: float = 0.05
    hump_window_s: float = 0.5
    response_s: tuple[float, ...] = (0.0, 0.025, 0.05, 0.1, 0.2)
    min_rotation_deg: float = 1.0
    pre_rotation_s: float = 0.2
    min_corr: float = 0.3
    max_peak_ratio: float = 0.8
    min_steps: int = 2
    agree_frames: float = 3.0
    alt_peak_ratio: float = 0.5
    flipout: FlipoutParams = FlipoutParams()

    def __post_init__(self) -> None:
        if self.search_s is not None:
            try:
                lo, hi = (float(x) for x in self.search_s)
            except (TypeError, ValueError):
                raise InputError(f"search_s = {self.search_s!r} is invalid: expected (low, high) in s") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise InputError(f"search_s = {self.search_s!r} is invalid: expected finite low <= high in s")
        check_number("min_overlap", self.min_overlap, gt=0, le=1)
        check_number("grid_s", self.grid_s, gt=0)
        check_number("smooth_s", self.smooth_s, gt=0)
        check_number("hump_window_s", self.hump_window_s, gt=0)
        try:
            taus = tuple(float(x) for x in self.response_s)
        except (TypeError, ValueError):
            taus = ()
        if not taus or not all(math.isfinite(x) and x >= 0 for x in taus):
            raise InputError(f"response_s = {self.response_s!r} is invalid: expected one or more lags >= 0 in s")
        check_number("min_rotation_deg", self.min_rotation_deg, ge=0)
        check_number("pre_rotation_s", self.pre_rotation_s, ge=0)
        check_number("min_corr", self.min_corr, ge=0, le=1)
        check_number("max_peak_ratio", self.max_peak_ratio, gt=0, le=1)
        check_number("min_steps", self.min_steps, ge=1, integer=True)
        check_number("agree_frames", self.agree_frames, ge=0)
        check_number("alt_peak_ratio", self.alt_peak_ratio, ge=0, le=1)
        if not isinstance(self.flipout, FlipoutParams):
            raise InputError(f"flipout: expected a FlipoutParams, got {type(self.flipout).__name__}")


# --------------------------------------------------------------------------
# (a) force drop
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class _Est:
    value: float
    u: float
    conf: float
    text: str
    #: the correlation's scores per lag (``video_start`` values, s; cosine similarity) -- correlation only
    starts_s: np.ndarray | None = None
    scores: np.ndarray | None = None

    def score_near(self, value: float, tol: float) -> float:
        """The best correlation score within ``value ± tol`` (0 where no lag was admissible)."""
        if self.scores is None:
            return math.nan
        near = np.abs(self.starts_s - value) <= tol
        vals = self.scores[near]
        return float(np.nanmax(vals)) if near.any() and np.isfinite(vals).any() else 0.0


def _force_estimate(loss: VideoLoss, drop: LogDrop, dt_frame: float) -> _Est:
    """``video_start = t_drop - t_slip``: the F/T drop (log clock) matched to the end of the hold in the video."""
    t_slip = loss.slip_time_s
    u = math.hypot(loss.slip_time_uncertainty_s, drop.u_s)
    conf = float(erf(dt_frame / (math.sqrt(2.0) * u)))
    if not loss.motion:
        conf *= 0.8
    how = "centre's flight extrapolated" if loss.slip_time_from == "video_translation" else "mid-interval"
    if loss.seen:
        how += f", the pattern still seen unverified on {len(loss.seen)} frame(s) after the last held one"
    text = (
        f"force drop at {drop.t_s:.4f} s (log clock; level {drop.level_N:.3g} N, fall {1e3 * drop.fall_s:.1f} ms) "
        f"matched to the end of the hold at {t_slip:.4f} s (video; {how}, "
        f"{'departure seen' if loss.motion else 'no visible departure'})"
    )
    return _Est(drop.t_s - t_slip, u, conf, text)


# --------------------------------------------------------------------------
# (b) pressure correlation
# --------------------------------------------------------------------------


def _video_rate(fr, t_cut: float | None, h: float, sigma_s: float) -> tuple[np.ndarray, np.ndarray]:
    """|dθ/dt| on the grid ``0, h, 2h, ...`` (video time) and its validity mask."""
    m = fr.measured.copy()
    if t_cut is not None:
        m &= fr.t <= t_cut
    tm, thm = fr.t[m], fr.theta[m]
    if tm.size < 10:
        raise InputError(f"auto sync: cannot estimate video_start: fewer than 10 frames with θ; {_HINT}")
    n = int(math.floor((tm[-1] - 0.0) / h)) + 1
    tau = np.arange(n) * h
    th = np.interp(tau, tm, thm)
    j = np.clip(np.searchsorted(tm, tau), 1, tm.size - 1)
    gap = tm[j] - tm[j - 1]
    valid = (gap <= 2.5 * fr.dt) & (tau >= tm[0]) & (tau <= tm[-1])
    rate = np.abs(gaussian_filter1d(th, sigma=sigma_s / h, order=1, mode="nearest")) / h
    return rate, valid


def _pressure_rate(pressure_log: pd.DataFrame, h: float, sigma_s: float) -> tuple[float, np.ndarray]:
    require_columns(pressure_log, ("log_time_s", "pressure_bar"), "pressure log")
    t, p = finite_series(pressure_log, "pressure_bar")
    if t.size < 2 or t[-1] <= t[0]:
        raise InputError(f"auto sync: cannot estimate video_start: the pressure log has fewer than 2 samples; {_HINT}")
    n = int(math.floor((t[-1] - t[0]) / h)) + 1
    grid = t[0] + np.arange(n) * h
    pg = np.interp(grid, t, p)
    rate = np.abs(gaussian_filter1d(pg, sigma=sigma_s / h, order=1, mode="nearest")) / h
    return float(t[0]), rate


def _humps(rate: np.ndarray, h: float, window_s: float, k_noise: float = 3.0) -> np.ndarray:
    """Each burst of ``rate`` scaled to a peak of about 1, the noise floor removed.

    ``max(rate - k sigma, 0) / (running max of rate over window_s)``, with
    ``sigma`` the noise of ``rate`` estimated from its median (the signal is
    at rest most of the time).  Equalises a 20°/s step response and a 2°/s
    one, and a 1.5 bar step and a 0.15 bar one.
    """
    top = float(np.max(rate)) if rate.size else 0.0
    sigma = max(float(np.median(rate)) / 0.6745, 1e-6 * top, 1e-300)
    size = max(3, int(round(window_s / h)) | 1)
    return np.maximum(rate - k_noise * sigma, 0.0) / np.maximum(maximum_filter1d(rate, size=size), 1e-300)


def _rising(y: np.ndarray, h: float) -> np.ndarray:
    """Positive part of the time derivative: the rising edges."""
    if y.size < 2:
        return np.zeros_like(y)
    return np.maximum(np.gradient(y) / h, 0.0)


def _first_order(y: np.ndarray, tau_s: float, h: float) -> np.ndarray:
    """Causal first-order lag ``tau_s`` (unit gain); identity for 0."""
    if tau_s <= 0:
        return y
    a = math.exp(-h / tau_s)
    return lfilter([1.0 - a], [1.0, -a], y)


def _xc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``sum_i b[i] a[i + L]`` for every lag L, indexed by ``L + len(b) - 1``."""
    return fftconvolve(a, b[::-1], mode="full")


def _lag_scores(ev: np.ndarray, mv: np.ndarray, ep: np.ndarray) -> np.ndarray:
    """Cosine similarity of the video edges with the pressure edges under them, per lag.

    ``r(L) = sum_i ev[i] ep[i+L] / sqrt(sum_i ev[i]^2 * sum_i mv[i] ep[i+L]^2)``:
    1 when every video edge sits on a pressure edge of proportional size and
    there are no other pressure edges under the video; pressure outside the
    log counts as 0.
    """
    m = mv.astype(float)
    v0 = np.where(mv, ev, 0.0)
    num = _xc(ep, v0)
    den = math.sqrt(float(np.sum(v0 * v0))) * np.sqrt(np.clip(_xc(ep * ep, m), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = num / den
    r[~np.isfinite(r) | (den <= 1e-12 * max(float(np.max(den)), 1e-300))] = np.nan
    return np.clip(r, -1.0, 1.0)


def _correlation_estimate(fr, loss: VideoLoss | None, pressure_log: pd.DataFrame, prm: SyncParams) -> _Est:
    h = prm.grid_s
    t_cut = None if loss is None else float(fr.t[loss.last_held])
    th = fr.theta[fr.measured & (fr.t <= (np.inf if t_cut is None else t_cut))]
    if th.size and float(np.ptp(th)) < prm.min_rotation_deg:
        raise InputError(
            f"auto sync: cannot estimate video_start: the video shows no rotation (θ spans "
            f"{float(np.ptp(th)):.2f}° < {prm.min_rotation_deg:g}°), nothing to correlate with the pressure steps; {_HINT}"
        )
    v, mv = _video_rate(fr, t_cut, h, prm.smooth_s)
    # only the part of the video from the first rotation on: pressure steps
    # below the instability preload move nothing, they must not count
    rot = detect_onset(
        pd.DataFrame({"frame": fr.frame, "time_s": fr.t, "theta_deg": np.where(fr.measured, fr.theta, np.nan),
                      "status": np.where(fr.measured, "tracked", "lost")}),
        threshold_deg=max(prm.min_rotation_deg, 1e-9), hold_s=0.25,
    )
    if rot is not None:
        mv &= np.arange(v.size) * h >= rot.time_s - prm.pre_rotation_s
    t0, p = _pressure_rate(pressure_log, h, prm.smooth_s)
    if float(np.ptp(p)) == 0.0:
        raise InputError(f"auto sync: cannot estimate video_start: the pressure log is constant, it has no steps; {_HINT}")
    ev = _rising(_humps(v, h, prm.hump_window_s), h)
    hp = _humps(p, h, prm.hump_window_s)
    n = np.rint(_xc(np.ones(p.size), mv.astype(float)))
    lags = np.arange(n.size) - (v.size - 1)
    starts = t0 + lags * h
    admissible = n >= prm.min_overlap * mv.sum()
    if prm.search_s is not None:
        lo_s, hi_s = (float(x) for x in prm.search_s)
        admissible &= (starts >= lo_s - 1e-9) & (starts <= hi_s + 1e-9)
    if not admissible.any():
        raise InputError(
            f"auto sync: cannot estimate video_start: no lag lets the video overlap the pressure log by "
            f"{100 * prm.min_overlap:.0f}%"
            + ("" if prm.search_s is None else f" within search_s = {tuple(prm.search_s)}")
            + f"; {_HINT}"
        )
    best = None
    for tau in prm.response_s:
        r = np.where(admissible, _lag_scores(ev, mv, _rising(_first_order(hp, float(tau), h), h)), np.nan)
        if not np.isfinite(r).any():
            continue
        i1 = int(np.nanargmax(r))
        if best is None or r[i1] > best[0][best[1]]:
            best = (r, i1, float(tau))
    if best is None:
        raise InputError(f"auto sync: cannot estimate video_start: no rotation edges to correlate; {_HINT}")
    r, i1, tau = best
    r1 = float(r[i1])
    if r1 < prm.min_corr:
        raise InputError(
            f"auto sync: cannot estimate video_start: the correlation of θ-rate edges with pressure steps is flat "
            f"(peak {r1:.2f} < {prm.min_corr:g}); {_HINT}"
        )
    # main lobe: down to half the peak, at least +-4 smoothing widths
    lo = i1
    while lo - 1 >= 0 and np.isfinite(r[lo - 1]) and r[lo - 1] > 0.5 * r1:
        lo -= 1
    hi = i1
    while hi + 1 < r.size and np.isfinite(r[hi + 1]) and r[hi + 1] > 0.5 * r1:
        hi += 1
    hwhm = 0.5 * (hi - lo + 1) * h
    excl = max(i1 - lo, hi - i1, int(math.ceil(4.0 * prm.smooth_s / h)))
    outside = r.copy()
    outside[max(i1 - excl, 0) : i1 + excl + 1] = np.nan
    r2, s2 = 0.0, math.nan
    if np.isfinite(outside).any():
        i2 = int(np.nanargmax(outside))
        r2, s2 = max(float(outside[i2]), 0.0), float(starts[i2])
    shift = 0.0
    if 0 < i1 < r.size - 1 and np.isfinite(r[i1 - 1]) and np.isfinite(r[i1 + 1]):
        den = r[i1 - 1] - 2.0 * r1 + r[i1 + 1]
        if den < 0:
            shift = float(np.clip(0.5 * (r[i1 - 1] - r[i1 + 1]) / den, -0.5, 0.5))
    value = float(starts[i1] + shift * h)
    if r2 >= prm.max_peak_ratio * r1:
        raise InputError(
            f"auto sync: cannot estimate video_start: two comparable correlation peaks, at {value:.3f} s "
            f"({r1:.2f}) and {s2:.3f} s ({r2:.2f}), the staircase may be too regular (narrow [sync] search_s); {_HINT}"
        )
    # the pressure steps the chosen lag puts under the used video: one step is one edge, whose delay
    # (a first rotation grows slowly from the instability, ~0.5-1 s after its step) cannot be told
    # from the clock offset -- measured: such estimates were 0.6-0.9 s off (docs/sync.md)
    steps, _ = find_peaks(np.concatenate(([0.0], hp, [0.0])), prominence=0.5,
                          distance=max(1, int(round(prm.hump_window_s / h))))
    steps = steps - 1
    used = np.flatnonzero(mv)
    lag = int(lags[i1])
    n_steps = int(np.count_nonzero((steps >= used[0] + lag) & (steps <= used[-1] + lag))) if used.size else 0
    if n_steps < prm.min_steps:
        raise InputError(
            f"auto sync: cannot estimate video_start: the rotation in the video follows {n_steps} pressure step"
            f"{'' if n_steps == 1 else 's'} only (best match at {value:.3f} s), and the delay of a rotation after "
            f"its step is not known; {_HINT}"
        )
    dt_frame = fr.dt
    u = math.hypot(h / math.sqrt(12.0), _CORR_U_FRAMES * dt_frame)
    conf = float(erf(dt_frame / (math.sqrt(2.0) * u))) * (1.0 - r2 / r1)
    text = (
        f"θ-edge / pressure-step correlation peak {r1:.2f} at {value:.4f} s "
        f"(response lag {1e3 * tau:.0f} ms, lobe half-width {hwhm:.3f} s; next best {r2:.2f}"
        + ("" if not math.isfinite(s2) else f" at {s2:.3f} s")
        + f"; {n_steps} pressure steps under the rotation)"
    )
    return _Est(value, u, conf, text, starts_s=starts, scores=r)


#: Correlation uncertainty ``u = hypot(grid/sqrt(12), _CORR_U_FRAMES * dt_frame)`` (docs/sync.md).
_CORR_U_FRAMES = 1.0


# --------------------------------------------------------------------------
# estimate_offset
# --------------------------------------------------------------------------


def estimate_offset(
    theta_df: pd.DataFrame,
    *,
    pressure_log: pd.DataFrame | None = None,
    ft_log: pd.DataFrame | None = None,
    markers: pd.DataFrame | None = None,
    params: SyncParams = SyncParams(),
) -> SyncEstimate:
    """Estimate ``video_start`` (log-clock time of video frame 0) from the data ("auto" sync).

    (a) If the video shows a flip-out (the pattern lost for good, see
    :func:`analysis.events.detect_flipout`) and the F/T log a sharp, lasting
    drop of the normal force: ``video_start = t_drop - t_slip`` with
    ``t_drop`` the drop's onset on the log clock (the steepest falling
    segment extended back to the level before) and ``t_slip`` the end of the
    hold on the video clock (between the last held frame and the next one;
    extrapolated from the spin of the first two wild frames when there are
    two, else the midpoint).  With several drops in the F/T log the one
    closest to the pressure-correlation estimate is used; without a pressure
    log several drops are undecidable.

    (b) With a pressure log: a cross-correlation of *step edges*.  The
    video's ``|dθ/dt|`` and the log's ``|dP/dt|`` (both from signals smoothed
    by a Gaussian of ``smooth_s``, resampled every ``grid_s``) are cut into
    bursts each scaled to a peak of about 1 (``hump_window_s``), and their
    rising edges (positive time derivative) are compared by a cosine
    similarity for every admissible lag (``min_overlap``, ``search_s``).  The
    pressure edges are passed through a first-order lag (each of
    ``response_s``; the best is kept) because θ follows a step with the
    fingers' and the object's response time.  Frames from the flip-out on are
    left out.  The peak is refined to sub-grid by a parabola; a peak below
    ``min_corr`` or a second one of at least ``max_peak_ratio`` of it is
    undecidable.  (Why edges and not ``|dθ/dt|`` itself: ``docs/sync.md``.)

    (c) Both available and within ``max(agree_frames * dt_frame, 3 u)``:
    ``"force-drop+pressure-correlation"`` with the force-drop value.  If they
    disagree, the force drop is returned with half its confidence and the
    disagreement in ``details`` -- unless the video showed no visible jump
    before the loss (the loss may have been an occlusion before the real
    flip-out): then the correlation is returned, with half its confidence.

    Parameters
    ----------
    theta_df : pandas.DataFrame
        The tracker's table (``frame, time_s, theta_deg, status``; marker
        columns ``m{i}_x_px, m{i}_y_px`` are used when present and
        ``markers`` is not given).  Not modified.
    pressure_log : pandas.DataFrame, optional
        ``log_time_s, pressure_bar``.
    ft_log : pandas.DataFrame, optional
        ``log_time_s, ..., normal_N``.
    markers : pandas.DataFrame, optional
        Marker positions (default: from ``theta_df``).
    params : SyncParams

    Returns
    -------
    SyncEstimate

    Raises
    ------
    InputError
        One line saying why the data cannot decide (no logs, no flip-out and
        no pressure log, several force drops, a flat correlation, two
        comparable peaks...) and suggesting ``[sync] video_start``.
    """
    if not isinstance(params, SyncParams):
        raise InputError(f"params: expected a SyncParams, got {type(params).__name__}")
    if pressure_log is None and ft_log is None:
        raise InputError(f"auto sync: cannot estimate video_start without a pressure or F/T log; {_HINT}")
    fr = frame_arrays(theta_df, "theta table")
    if len(fr.t) < 3:
        raise InputError(f"auto sync: cannot estimate video_start: the video has fewer than 3 frames; {_HINT}")
    xy = marker_array(markers if markers is not None else theta_df, fr)
    motion, bare = video_losses(fr, xy, params.flipout,
                                seen_unverified(markers if markers is not None else theta_df, fr))
    loss = motion if motion is not None else bare
    dt_frame = fr.dt

    drops: list[LogDrop] = [] if ft_log is None else log_force_drops(ft_log, **params.flipout.drop_options())

    corr: _Est | None = None
    corr_err: InputError | None = None
    if pressure_log is not None:
        try:
            corr = _correlation_estimate(fr, loss, pressure_log, params)
        except InputError as exc:
            corr_err = exc

    force: _Est | None = None
    force_err: str | None = None
    if ft_log is not None:
        if loss is None:
            force_err = "the video shows no flip-out (pattern never lost for good)"
        elif not drops:
            force_err = "the F/T log shows no sharp drop of the normal force"
        else:
            cands = [_force_estimate(loss, d, dt_frame) for d in drops]
            if len(cands) == 1:
                force = cands[0]
            elif corr is not None:
                force = min(cands, key=lambda e: abs(e.value - corr.value))
            else:
                times = ", ".join(f"{d.t_s:.3f}" for d in drops[:5])
                force_err = f"the F/T log has {len(drops)} sharp force drops (at {times} s), cannot tell which is the flip-out"

    if force is not None and corr is not None:
        diff = force.value - corr.value
        tol = max(params.agree_frames * dt_frame, 3.0 * math.hypot(force.u, corr.u))
        if abs(diff) <= tol:
            conf = 1.0 - (1.0 - force.conf) * (1.0 - corr.conf)
            return SyncEstimate(
                force.value, "force-drop+pressure-correlation", float(conf), force.u,
                f"{force.text}; agrees with the {corr.text} (difference {diff:+.3f} s)",
            )
        r_force = corr.score_near(force.value, tol)
        r_best = float(np.nanmax(corr.scores))
        if r_force >= params.alt_peak_ratio * r_best:
            # the correlation fits the force drop too (a second peak there): the force drop is one physical
            # event, the correlation's best peak a coincidence of step intervals (measured: docs/sync.md)
            return SyncEstimate(
                force.value, "force-drop", 0.5 * force.conf, force.u,
                f"{force.text}; WARNING the {corr.text} disagrees by {diff:+.3f} s, but the correlation fits the "
                f"force drop's value too ({r_force:.2f}), so the force drop is used",
            )
        if loss is not None and not loss.motion:
            # the video shows only a loss (no jump): it may have been an occlusion before the flip-out
            return SyncEstimate(
                corr.value, "pressure-correlation", 0.5 * corr.conf, corr.u,
                f"{corr.text}; WARNING the force drop disagrees by {diff:+.3f} s and the video shows no "
                f"visible jump at the loss, so the correlation is used ({force.text})",
            )
        return SyncEstimate(
            force.value, "force-drop", 0.5 * force.conf, force.u,
            f"{force.text}; WARNING the {corr.text} disagrees by {diff:+.3f} s",
        )
    if force is not None:
        extra = "" if corr_err is None else f"; pressure correlation undecided ({_reason(corr_err)})"
        return SyncEstimate(force.value, "force-drop", force.conf, force.u, force.text + extra)
    if corr is not None:
        extra = "" if force_err is None else f"; no force-drop sync ({force_err})"
        return SyncEstimate(corr.value, "pressure-correlation", corr.conf, corr.u, corr.text + extra)
    reasons = []
    if force_err is not None:
        reasons.append(force_err)
    if corr_err is not None:
        reasons.append(_reason(corr_err))
    elif pressure_log is None:
        reasons.append("there is no pressure log to correlate with")
    raise InputError(f"auto sync: cannot estimate video_start: {'; '.join(reasons)}; {_HINT}")


def _reason(exc: InputError) -> str:
    """The reason part of one of our 'cannot estimate' messages."""
    msg = str(exc)
    head = "auto sync: cannot estimate video_start: "
    tail = "; " + _HINT
    if msg.startswith(head):
        msg = msg[len(head):]
    if msg.endswith(tail):
        msg = msg[: -len(tail)]
    return msg


# --------------------------------------------------------------------------
# build_synced
# --------------------------------------------------------------------------


def build_synced(
    theta_df: pd.DataFrame,
    *,
    video_start_s: float,
    pressure_log: pd.DataFrame | None = None,
    ft_log: pd.DataFrame | None = None,
    pressure_interp: str = "linear",
    ft_tolerance_samples: float = 2.0,
) -> pd.DataFrame:
    """One row per video frame with θ, pressure and forces on both clocks.

    - ``log_time_s = video_start_s + time_s``.
    - Pressure: ``pressure_interp="linear"`` (default) interpolates linearly
      in time between the two samples around each frame (right for a
      sampled pressure sensor); ``"previous"`` takes the last sample at or
      before the frame (``merge_asof`` backward; right for a valve log that
      records set-points, held until the next entry).  NaN outside the log's
      time range (never extrapolated).
    - F/T: ``pandas.merge_asof`` to the nearest sample, within
      ``ft_tolerance_samples`` (2) median sample periods (16 ms at 125 Hz);
      NaN when there is no sample that close (outside the log, or a gap).
      The columns ``fx_N ... tz_Nm`` the log has are carried over, and
      ``normal_N`` (the normal force the sensor read).

    Parameters
    ----------
    theta_df : pandas.DataFrame
        The tracker's table (``frame, time_s, theta_deg, status``; other
        columns are not carried over).  Not modified.
    video_start_s : float
        Log-clock time of video frame 0, s.
    pressure_log : pandas.DataFrame, optional
        ``log_time_s, pressure_bar``.
    ft_log : pandas.DataFrame, optional
        ``log_time_s, [fx_N ... tz_Nm], normal_N``.
    pressure_interp : {"linear", "previous"}
    ft_tolerance_samples : float
        F/T matching tolerance in sample periods, > 0.

    Returns
    -------
    pandas.DataFrame
        New frame, RangeIndex: ``frame, time_s, log_time_s, theta_deg,
        status, pressure_bar, normal_N`` and the F/T channels present.
        ``attrs["video_start_s"]`` holds ``video_start_s``.

    Raises
    ------
    InputError
        Missing columns, non-increasing video times, a bad option, or a log
        that does not overlap the video at all (the message gives both time
        ranges on the log clock).
    """
    vs = float(check_number("video_start_s", video_start_s))
    if pressure_interp not in ("linear", "previous"):
        raise InputError(f"pressure_interp = {pressure_interp!r} is invalid: expected 'linear' or 'previous'")
    tol_n = float(check_number("ft_tolerance_samples", ft_tolerance_samples, gt=0))
    fr = frame_arrays(theta_df, "theta table")
    t = fr.t
    lt = vs + t
    out = pd.DataFrame(
        {
            "frame": fr.frame,
            "time_s": t,
            "log_time_s": lt,
            "theta_deg": fr.theta.copy(),
            "status": theta_df["status"].to_numpy(copy=True),
        }
    )
    if isinstance(theta_df["status"].dtype, pd.CategoricalDtype):
        out["status"] = pd.Categorical(out["status"], categories=theta_df["status"].cat.categories)
    t0, t1 = (float(lt[0]), float(lt[-1])) if len(lt) else (vs, vs)

    pressure = np.full(len(t), np.nan)
    if pressure_log is not None:
        require_columns(pressure_log, ("log_time_s", "pressure_bar"), "pressure log")
        overlap_check(pressure_log, t0, t1, name=_log_name(pressure_log, "pressure log"))
        pt = pd.to_numeric(pressure_log["log_time_s"], errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
        pv = pd.to_numeric(pressure_log["pressure_bar"], errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
        ok = np.isfinite(pt) & np.isfinite(pv)
        pt, pv = pt[ok], pv[ok]
        order = np.argsort(pt, kind="stable")
        pt, pv = pt[order], pv[order]
        if pt.size:
            inside = (lt >= pt[0]) & (lt <= pt[-1])
            if pressure_interp == "linear":
                pressure[inside] = np.interp(lt[inside], pt, pv)
            else:
                j = np.searchsorted(pt, lt[inside], side="right") - 1
                pressure[inside] = pv[j]
    out["pressure_bar"] = pressure

    if ft_log is not None:
        require_columns(ft_log, ("log_time_s", "normal_N"), "F/T log")
        overlap_check(ft_log, t0, t1, name=_log_name(ft_log, "F/T log"))
        cols = [c for c in FT_COLUMNS if c in ft_log.columns] + ["normal_N"]
        right = pd.DataFrame({"log_time_s": pd.to_numeric(ft_log["log_time_s"], errors="coerce")})
        for c in cols:
            right[c] = pd.to_numeric(ft_log[c], errors="coerce").astype(np.float64)
        right = right[np.isfinite(right["log_time_s"].to_numpy(dtype=np.float64, na_value=np.nan))]
        right = right.astype({"log_time_s": np.float64}).sort_values("log_time_s", kind="stable")
        right = right.drop_duplicates("log_time_s", keep="first").reset_index(drop=True)
        d = np.diff(right["log_time_s"].to_numpy())
        period = float(np.median(d)) if d.size else 0.0
        left = pd.DataFrame({"log_time_s": lt.astype(np.float64), "_row": np.arange(len(lt))})
        order = np.argsort(lt, kind="stable")
        merged = pd.merge_asof(
            left.iloc[order], right, on="log_time_s", direction="nearest",
            tolerance=tol_n * period if period > 0 else None,
        ).sort_values("_row")
        out["normal_N"] = merged["normal_N"].to_numpy(dtype=np.float64, na_value=np.nan)
        for c in cols[:-1]:
            out[c] = merged[c].to_numpy(dtype=np.float64, na_value=np.nan)
    else:
        out["normal_N"] = np.nan
    out.attrs["video_start_s"] = vs
    return out


def _log_name(df: pd.DataFrame, what: str) -> str:
    src = df.attrs.get("source") if hasattr(df, "attrs") else None
    return f"{what} {src}" if src else what
