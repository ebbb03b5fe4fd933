"""Friction coefficient μ and stick stiffness k_y from slide runs.

The procedure (paper, "Friction modelling"): the test object is on the F/T
sensor; the robot brings the finger into contact and slides it in +y at
2 mm/s over 30 mm, then moves back.  ``f_t = f_y``, ``f_n = √(f_x² + f_z²)``.
Each run shows a **stick** phase (``f_t`` rises linearly with the robot's
displacement d: the slope is the finger's bulk stiffness k_y), a
**transition** and **sliding** (``f_t / f_n`` ≈ constant: its asymptote is μ).

Pipeline (:func:`measure_friction`, details in ``docs/friction.md``):

1. :func:`find_slides` -- the runs are the stretches where the TCP moves
   along +y (configurable) at the slide speed (±50 %) over at least
   ``min_travel_mm``; they are numbered 1, 2, ... in time order.
2. :func:`analyse_run` per run: a continuous two-piece linear fit of
   ``f_t(d)`` (:func:`scipy.optimize.curve_fit`) gives the break point
   d_b; k_y = slope of a straight line (:func:`numpy.polyfit`) over the
   stick phase ``d <= stick_fraction * d_b``; the sliding phase starts where
   the smoothed ``f_t/f_n`` last leaves ±``slide_tol`` of its tail value;
   μ = mean ``f_t/f_n`` over the sliding phase.  A run whose ratio still
   rises over the tail never slid: an error.
3. The run table (:func:`read_friction_runs`) gives each run's pressure,
   contact area, offset and surface; repeats of one parameter set give the
   summary's mean and min/max.

Inputs are frames or specs as in :mod:`rotrack.calibration.sessions` (one
clock; ``time_offset_s`` shifts a log onto the F/T clock).  The tables'
columns, their writer and the summary's reader and lookup by grip condition
(:func:`~rotrack.calibration.frictiontable.friction_for`) are in
:mod:`rotrack.calibration.frictiontable`.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.ndimage import uniform_filter1d
from scipy.optimize import curve_fit

from rotrack.calibration.frictiontable import (  # noqa: F401  (re-exported: the tables' columns and writer)
    METADATA_COLUMNS,
    RUN_COLUMNS,
    SUMMARY_COLUMNS,
    write_friction_table,
)
from rotrack.calibration.logs import FT_CHANNELS, LogFormat
from rotrack.calibration.sessions import (
    AXES,
    PressureSource,
    check_choice,
    cluster_1d,
    ft_frame,
    read_small_table,
    source_of,
    tcp_frame,
    tcp_velocity,
    true_runs,
)
from rotrack.errors import InputError
from rotrack.validate import check_number, show

__all__ = [
    "FrictionParams",
    "RunFit",
    "RUN_COLUMNS",
    "SUMMARY_COLUMNS",
    "METADATA_COLUMNS",
    "find_slides",
    "analyse_run",
    "read_friction_runs",
    "measure_friction",
    "write_friction_table",
]


@dataclass(frozen=True)
class FrictionParams:
    """Options of the friction analysis (all keyword; units in the names).

    Attributes
    ----------
    slide_axis : {"x", "y", "z"}
        Axis of the slide in the TCP log (= the F/T tangential axis).
    slide_sign : {1, -1}
        Direction of the slide along ``slide_axis`` (the paper: +y).
    slide_speed_mm_s : float
        Nominal slide speed, mm/s.
    speed_tolerance : float
        A sample belongs to a slide while its speed along the axis is within
        ``±speed_tolerance * slide_speed_mm_s`` of the nominal speed.
    min_travel_mm : float
        Shorter stretches are not slides, mm.
    smooth_s : float
        Savitzky-Golay window for the TCP velocity, s.
    tangential : str
        F/T channel of f_t.
    tangential_sign : {1, -1}
        f_t = sign * channel (f_t must be positive while sliding).
    normal_channels : tuple of str
        f_n = root of the sum of squares of these channels.
    min_normal_N : float
        A run whose median f_n is below this has no contact: an error.
    stick_fraction : float
        k_y is fitted over ``0 <= d <= stick_fraction * d_b``.
    min_stick_samples : int
        Fewer F/T samples in the stick window is an error.
    slide_tol : float
        The sliding phase starts where the smoothed ratio last leaves
        ``±slide_tol`` (relative) of its tail value.
    smooth_mm : float
        Moving-average window of the ratio for the sliding test, mm of travel.
    tail_fraction : float
        The last part of the travel used for the tail value and the
        "keeps rising" test.
    max_tail_rise : float
        A linear rise of the ratio over the tail larger than this (relative to
        the tail value) means the run never slides.
    pressure_tol_bar : float
        Run pressures closer than this form one pressure level, bar.
    pressure_decimals : int
        Pressure levels are rounded to this.
    """

    slide_axis: str = "y"
    slide_sign: float = 1.0
    slide_speed_mm_s: float = 2.0
    speed_tolerance: float = 0.5
    min_travel_mm: float = 10.0
    smooth_s: float = 0.1
    tangential: str = "fy"
    tangential_sign: float = 1.0
    normal_channels: tuple[str, ...] = ("fx", "fz")
    min_normal_N: float = 0.1
    stick_fraction: float = 0.5
    min_stick_samples: int = 10
    slide_tol: float = 0.05
    smooth_mm: float = 1.0
    tail_fraction: float = 0.3
    max_tail_rise: float = 0.05
    pressure_tol_bar: float = 0.05
    pressure_decimals: int = 2

    def __post_init__(self) -> None:
        o = "FrictionParams"
        check_choice(f"{o}.slide_axis", self.slide_axis, AXES)
        check_choice(f"{o}.slide_sign", self.slide_sign, (1, -1))
        check_choice(f"{o}.tangential_sign", self.tangential_sign, (1, -1))
        check_choice(f"{o}.tangential", self.tangential, tuple(FT_CHANNELS))
        nc = self.normal_channels
        if isinstance(nc, str) or not nc or any(c not in FT_CHANNELS for c in nc) or self.tangential in nc:
            raise InputError(f"{o}.normal_channels = {show(nc)} is invalid: expected F/T channels (e.g. ('fx', 'fz')) "
                             f"other than the tangential {self.tangential!r}")
        for name in ("slide_speed_mm_s", "min_travel_mm", "smooth_s", "min_normal_N", "slide_tol",
                     "smooth_mm", "max_tail_rise", "pressure_tol_bar"):
            check_number(f"{o}.{name}", getattr(self, name), gt=0)
        for name in ("speed_tolerance", "stick_fraction", "tail_fraction"):
            check_number(f"{o}.{name}", getattr(self, name), gt=0, lt=1)
        for name, lo in (("min_stick_samples", 2), ("pressure_decimals", 0)):
            object.__setattr__(self, name, check_number(f"{o}.{name}", getattr(self, name), ge=lo, integer=True))


# --------------------------------------------------------------------------- #
# slides


def find_slides(tcp: pd.DataFrame, *, params: FrictionParams = FrictionParams()) -> pd.DataFrame:
    """The slide runs of a TCP log.

    Parameters
    ----------
    tcp : pandas.DataFrame
        ``log_time_s, x_mm, y_mm, z_mm``.
    params : FrictionParams

    Returns
    -------
    pandas.DataFrame
        ``run`` (1-based), ``start_s, end_s`` (the motion, including the
        speed ramps), ``start_mm`` (position along the axis at the start),
        ``travel_mm``, ``speed_mm_per_s`` (median in the constant-speed part).

    Raises
    ------
    InputError
        ``"no slides found in <tcp>: ..."``.
    """
    tcp = tcp_frame(tcp)
    src = source_of(tcp, "tcp_log")
    t = tcp["log_time_s"].to_numpy(dtype=np.float64)
    a = AXES.index(params.slide_axis)
    y = tcp[f"{params.slide_axis}_mm"].to_numpy(dtype=np.float64)
    v = params.slide_sign * tcp_velocity(tcp, smooth_s=params.smooth_s)[:, a]
    v0 = params.slide_speed_mm_s
    band = np.abs(v - v0) <= params.speed_tolerance * v0
    moving = v > 0.05 * v0
    rows = []
    for i0, i1 in true_runs(band):
        # extend to the whole motion (the speed ramps)
        j0, j1 = i0, i1
        while j0 > 0 and moving[j0 - 1]:
            j0 -= 1
        while j1 < len(t) and moving[j1]:
            j1 += 1
        travel = params.slide_sign * (y[j1 - 1] - y[j0])
        if travel < params.min_travel_mm:
            continue
        if rows and j0 <= rows[-1]["_j1"]:  # two bands of one motion
            continue
        rows.append({"start_s": t[j0], "end_s": t[j1 - 1], "start_mm": y[j0], "travel_mm": travel,
                     "speed_mm_per_s": float(np.median(v[i0:i1])), "_j1": j1})
    if not rows:
        raise InputError(
            f"no slides found in {src}: the TCP never moves along "
            f"{'+' if params.slide_sign > 0 else '-'}{params.slide_axis} at {v0:g} mm/s "
            f"(±{params.speed_tolerance * 100:g} %) over >= {params.min_travel_mm:g} mm"
        )
    df = pd.DataFrame(rows).drop(columns="_j1")
    df.insert(0, "run", np.arange(1, len(df) + 1, dtype=np.int64))
    return df


def _two_piece(d, f0, k, db, k2):
    return f0 + k * np.minimum(d, db) + k2 * np.maximum(d - db, 0.0)


@dataclass(frozen=True)
class RunFit:
    """What :func:`analyse_run` found in one slide.

    Attributes
    ----------
    k_y_N_per_mm : float
        Stick stiffness: slope of f_t over d in the stick window, N/mm.
    mu, mu_std : float
        Mean and std (ddof 1) of f_t/f_n while sliding.
    normal_N : float
        Mean f_n while sliding, N.
    break_mm : float
        Break point d_b of the two-piece fit, mm.
    stick_end_mm, slide_start_mm : float
        End of the stick window and start of the sliding phase, mm.
    n_stick, n_slide : int
        F/T samples in the stick window / the sliding phase.
    """

    k_y_N_per_mm: float
    mu: float
    mu_std: float
    normal_N: float
    break_mm: float
    stick_end_mm: float
    slide_start_mm: float
    n_stick: int
    n_slide: int


def analyse_run(d_mm, f_t, f_n, *, params: FrictionParams = FrictionParams(), name: str = "run") -> RunFit:
    """Stick stiffness, break point and μ of one slide.

    Parameters
    ----------
    d_mm : array-like
        Robot displacement along the slide since its start, mm (increasing).
    f_t, f_n : array-like
        Tangential and normal force at the same samples, N (f_t already
        signed so that it is positive while sliding).
    params : FrictionParams
    name : str
        How errors name the run (``"run 3 in ft.csv"``).

    Returns
    -------
    RunFit

    Raises
    ------
    InputError
        ``"<name> never slides: f_t/f_n keeps rising ..."``, no contact,
        a negative ratio, a stick phase too short to fit.
    """
    d = np.asarray(d_mm, dtype=np.float64)
    ft = np.asarray(f_t, dtype=np.float64)
    fn = np.asarray(f_n, dtype=np.float64)
    ok = np.isfinite(d) & np.isfinite(ft) & np.isfinite(fn)
    d, ft, fn = d[ok], ft[ok], fn[ok]
    order = np.argsort(d, kind="stable")
    d, ft, fn = d[order], ft[order], fn[order]
    if len(d) < 4 * params.min_stick_samples:
        raise InputError(f"{name}: only {len(d)} F/T samples during the slide; check the clocks (time_offset_s)")
    if float(np.median(fn)) < params.min_normal_N:
        raise InputError(f"{name}: no contact: median f_n = {np.median(fn):.3g} N < {params.min_normal_N:g} N")
    fn_safe = np.maximum(fn, params.min_normal_N)
    ratio = ft / fn_safe
    travel = float(d[-1] - d[0])
    tail = d >= d[-1] - params.tail_fraction * travel
    mu_tail = float(np.median(ratio[tail]))
    if mu_tail <= 0:
        raise InputError(f"{name}: f_t/f_n is {mu_tail:.3g} at the end of the slide (negative); "
                         "set tangential_sign = -1?")
    slope = np.polyfit(d[tail], ratio[tail], 1)[0]
    rise = slope * params.tail_fraction * travel
    never = (f"{name} never slides: f_t/f_n keeps rising ({ratio[tail][0]:.3g} -> {ratio[-1]:.3g} "
             f"over the last {params.tail_fraction * travel:.3g} mm)")
    if rise > params.max_tail_rise * mu_tail:
        raise InputError(never)

    # break point: continuous two-piece line
    f0 = float(np.median(ft[d <= d[0] + 0.02 * travel]))
    level = float(np.median(ft[tail]))
    cross = np.nonzero(ft >= f0 + 0.9 * (level - f0))[0]
    db0 = float(d[cross[0]]) if cross.size else 0.5 * travel
    db0 = min(max(db0, d[0] + 0.01 * travel), d[-1] - 0.01 * travel)
    k0 = max((level - f0) / max(db0 - d[0], 1e-6), 1e-6)
    try:
        popt, _ = curve_fit(_two_piece, d, ft, p0=[f0, k0, db0, 0.0],
                            bounds=([-np.inf, 0.0, d[0], -np.inf], [np.inf, np.inf, d[-1], np.inf]), maxfev=5000)
    except (RuntimeError, ValueError):
        raise InputError(f"{name}: cannot fit the stick/slide break point of f_t") from None
    db = float(popt[2])
    if db >= d[-1] - params.tail_fraction * travel:
        raise InputError(never)

    stick = (d <= d[0] + params.stick_fraction * (db - d[0]))
    n_stick = int(stick.sum())
    if n_stick < params.min_stick_samples:
        raise InputError(f"{name}: the stick phase is too short ({n_stick} F/T samples up to "
                         f"{d[0] + params.stick_fraction * (db - d[0]):.3g} mm) to fit k_y")
    k_y = float(np.polyfit(d[stick], ft[stick], 1)[0])

    step = float(np.median(np.diff(d))) if len(d) > 1 else 1.0
    w = max(1, int(round(params.smooth_mm / max(step, 1e-9))))
    smooth = uniform_filter1d(ratio, w, mode="nearest")
    after = np.nonzero(d >= db)[0]
    off = np.abs(smooth[after] - mu_tail) > params.slide_tol * mu_tail
    if off.any():
        last = int(after[np.nonzero(off)[0][-1]])
        first = last + 1
    else:
        first = int(after[0])
    if first >= len(d) or len(d) - first < params.min_stick_samples:
        raise InputError(never)
    sl = slice(first, None)
    return RunFit(
        k_y_N_per_mm=k_y,
        mu=float(np.mean(ratio[sl])),
        mu_std=float(np.std(ratio[sl], ddof=1)),
        normal_N=float(np.mean(fn[sl])),
        break_mm=db,
        stick_end_mm=float(d[stick][-1]),
        slide_start_mm=float(d[first]),
        n_stick=n_stick,
        n_slide=int(len(d) - first),
    )


# --------------------------------------------------------------------------- #
# run table


def read_friction_runs(path: str | os.PathLike, *, fmt: LogFormat = LogFormat()) -> pd.DataFrame:
    """Read a friction run table (docs/friction.md).

    Columns (exact names; others are ignored): ``run`` (required, 1-based
    number of the slide in time order) and any of ``pressure_bar``,
    ``contact_area_cm2``, ``offset_axis``, ``offset_mm``, ``surface``.

    Returns
    -------
    pandas.DataFrame
        ``run`` (int64) and the metadata columns present.

    Raises
    ------
    InputError
        Missing ``run`` column (listing the columns), a bad number, a run
        number that is not a positive integer or appears twice.
    """
    df = read_small_table(path, required={"run": "run number"},
                           numeric={k: k for k, v in METADATA_COLUMNS.items() if v == "number"},
                           text={k: k for k, v in METADATA_COLUMNS.items() if v == "text"}, fmt=fmt)
    lines = df.attrs["lines"]
    r = df["run"].to_numpy()
    bad = np.nonzero((r < 1) | (r != np.round(r)))[0]
    if bad.size:
        raise InputError(f"{path}: line {lines[bad[0]]}, column 'run': {r[bad[0]]:g} is not a run number (1, 2, ...)")
    df["run"] = r.astype(np.int64)
    _check_run_table(df, str(path))
    return df


def _check_run_table(df: pd.DataFrame, src: str) -> None:
    if "run" not in df.columns:
        raise InputError(f"{src}: no column 'run' (run number); the columns are "
                         + ", ".join(repr(str(c)) for c in df.columns))
    dup = df["run"].duplicated().to_numpy()
    if dup.any():
        raise InputError(f"{src}: column 'run': run {int(df['run'].iloc[int(np.argmax(dup))])} appears twice")
    if "offset_axis" in df.columns:
        for v in df["offset_axis"]:
            if isinstance(v, str) and v not in ("", *AXES):
                raise InputError(f"{src}: column 'offset_axis': got {v!r}, expected 'x', 'y', 'z' or empty")
    if "pressure_bar" in df.columns:
        p = df["pressure_bar"].to_numpy(dtype=np.float64)
        if (p < 0).any():
            raise InputError(f"{src}: column 'pressure_bar': negative pressure")


# --------------------------------------------------------------------------- #
# the analysis


def measure_friction(ft_log, tcp_log, *, params: FrictionParams = FrictionParams(), pressure_log=None,
                     runs=None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """μ and k_y per slide run and per parameter set.

    Parameters
    ----------
    ft_log : DataFrame or FtLogSpec
        F/T log with the tangential and normal channels.
    tcp_log : DataFrame, TcpLogSpec or path
        TCP log; the slides are found in it.
    params : FrictionParams
    pressure_log : DataFrame, PressureLogSpec, float or None
        Valve log (the mean over each slide), a constant pressure in bar, or
        None (then the run table's ``pressure_bar``, else NaN).  A run
        table's ``pressure_bar`` wins over the log.
    runs : DataFrame, path or None
        Run table (:func:`read_friction_runs`): one row per slide found,
        ``run`` = 1, 2, ... in time order.  None: every slide is a repeat of
        one parameter set with unknown metadata.

    Returns
    -------
    (runs, summary) : (pandas.DataFrame, pandas.DataFrame)
        ``runs``: :data:`RUN_COLUMNS`, one row per slide.  ``summary``:
        :data:`SUMMARY_COLUMNS`, one row per (surface, contact area, offset
        axis, offset, pressure level), sorted by these.

    Raises
    ------
    InputError
        Missing columns, no slides, a run that never slides (``"run N in
        <ft> never slides: f_t/f_n keeps rising ..."``), run table and
        slides that do not match.
    """
    if not isinstance(params, FrictionParams):
        raise InputError(f"params: expected a FrictionParams, got {type(params).__name__}")
    tcp = tcp_frame(tcp_log)
    ft = ft_frame(ft_log, (params.tangential, *params.normal_channels))
    fsrc = source_of(ft, "ft_log")
    tsrc = source_of(tcp, "tcp_log")
    slides = find_slides(tcp, params=params)
    if runs is not None:
        if not isinstance(runs, pd.DataFrame):
            runs = read_friction_runs(runs)
        rsrc = source_of(runs, "runs")
        _check_run_table(runs, rsrc)
        want = set(int(r) for r in runs["run"])
        have = set(slides["run"].tolist())
        if want != have:
            raise InputError(
                f"{rsrc}: the run table lists {len(want)} runs ({_span(want)}) but {tsrc} has {len(have)} slides "
                f"({_span(have)}); one row per slide, run = 1, 2, ... in time order"
            )
        meta = runs.set_index("run")
    else:
        meta = None
    pfun = PressureSource(pressure_log)

    t_tcp = tcp["log_time_s"].to_numpy(dtype=np.float64)
    pos = tcp[f"{params.slide_axis}_mm"].to_numpy(dtype=np.float64)
    t_ft = ft["log_time_s"].to_numpy(dtype=np.float64)
    f_t = params.tangential_sign * ft[FT_CHANNELS[params.tangential]].to_numpy(dtype=np.float64)
    f_n = np.sqrt(sum(ft[FT_CHANNELS[c]].to_numpy(dtype=np.float64) ** 2 for c in params.normal_channels))
    rows = []
    for s in slides.itertuples(index=False):
        i0, i1 = np.searchsorted(t_ft, [s.start_s, s.end_s + 1e-12])
        d = params.slide_sign * (np.interp(t_ft[i0:i1], t_tcp, pos) - s.start_mm)
        res = analyse_run(d, f_t[i0:i1], f_n[i0:i1], params=params, name=f"run {s.run} in {fsrc}")
        row = {"run": int(s.run), "start_s": float(s.start_s), "end_s": float(s.end_s),
               "travel_mm": float(s.travel_mm), "speed_mm_per_s": float(s.speed_mm_per_s)}
        p = pfun.mean(s.start_s, s.end_s) if pfun.kind != "none" else float("nan")
        md = {k: (float("nan") if v == "number" else "") for k, v in METADATA_COLUMNS.items()}
        md["pressure_bar"] = p
        if meta is not None:
            for k in METADATA_COLUMNS:
                if k in meta.columns:
                    val = meta.at[int(s.run), k]
                    if METADATA_COLUMNS[k] == "number":
                        if k != "pressure_bar" or np.isfinite(val):
                            md[k] = float(val)
                    else:
                        md[k] = "" if val is None or (isinstance(val, float) and math.isnan(val)) else str(val)
        row.update(md)
        row.update(dataclasses.asdict(res))
        rows.append(row)
    out = pd.DataFrame(rows)
    pr = out["pressure_bar"].to_numpy(dtype=np.float64)
    lab = cluster_1d(pr, params.pressure_tol_bar)
    level = np.full(len(out), np.nan)
    for k in np.unique(lab[lab >= 0]):
        level[lab == k] = round(float(np.mean(pr[lab == k])), params.pressure_decimals) + 0.0
    out["pressure_level_bar"] = level
    out = out.loc[:, list(RUN_COLUMNS)]
    for c in ("run", "n_stick", "n_slide"):
        out[c] = out[c].astype(np.int64)
    return out, _summary(out)


def _span(runs: set[int]) -> str:
    if not runs:
        return "none"
    return f"{min(runs)}..{max(runs)}" if len(runs) > 1 else str(min(runs))


def _summary(runs: pd.DataFrame) -> pd.DataFrame:
    keys = ["surface", "contact_area_cm2", "offset_axis", "offset_mm", "pressure_level_bar"]
    rows = []
    for key, g in runs.groupby(keys, dropna=False, sort=True):
        row = dict(zip(keys, key))
        row["pressure_bar"] = row.pop("pressure_level_bar")
        row["n_runs"] = int(len(g))
        for col, name in (("mu", "mu"), ("k_y_N_per_mm", "k_y"), ("normal_N", "normal")):
            v = g[col].to_numpy(dtype=np.float64)
            unit = {"mu": "", "k_y": "_N_per_mm", "normal": "_N"}[name]
            row[f"{name}{unit}"] = float(np.mean(v))
            row[f"{name}_min{unit}"] = float(np.min(v))
            row[f"{name}_max{unit}"] = float(np.max(v))
        rows.append(row)
    out = pd.DataFrame(rows).loc[:, list(SUMMARY_COLUMNS)]
    out["n_runs"] = out["n_runs"].astype(np.int64)
    return out.sort_values(["surface", "contact_area_cm2", "offset_axis", "offset_mm", "pressure_bar"],
                           kind="stable", na_position="first").reset_index(drop=True)
