"""Finger stiffness from the lab's pause-and-move procedure: from one session's logs to the finger table.

The procedure (paper, "Measuring Finger Stiffness"): an object is fixed on
the F/T sensor, one finger is on the robot.  At each offset and pressure the
robot makes small moves along x, y and z, pausing after each; the forces of
two successive pauses give ``k = (f1 - f0) / (x1 - x0)`` per axis.

Pipeline (:func:`analyse_stiffness`, details in ``docs/stiffness.md``), one
module per stage:

1. :func:`rotrack.calibration.pauses.find_pauses` -- the TCP stands still
   while the pressure is steady; forces, position and pressure averaged over
   the settled part of each pause.
2. :func:`group_pauses` (here) -- each pause gets an offset (a run table, a
   constant, or clusters of the TCP position along
   :attr:`~rotrack.calibration.pauses.StiffnessParams.offset_axis`) and a
   pressure level (clusters of the pause pressures, or the run table).
3. :func:`rotrack.calibration.pauses.pair_moves` -- two adjacent pauses of
   one (offset, pressure) group whose positions differ along one axis only
   are a move; its stiffness is ``Δf / Δx`` on that axis.
4. One row per (offset, pressure) (here): mean stiffness per axis, preload
   (the normal force at the group's base pauses), spreads and counts -- the
   **finger table**, written by
   :func:`rotrack.calibration.fingertable.write_finger_table`.

A group whose move pauses stand at several base positions (more than
``offset_gap_mm`` apart along some axis) would average different contact
points into one row.  With detected offsets that is refused (the offsets
vary along another axis than ``offset_axis``); with a constant offset or a
run table it is a warning (:attr:`StiffnessResult.warnings`, and
:func:`measure_stiffness` issues a :class:`UserWarning`).

Log inputs (frames or the specs of :mod:`rotrack.calibration.sessions`) are on
one clock, the F/T log's.  Units as in ``docs/conventions.md``: positions in
mm, forces in N, stiffness in N/mm, pressure in bar.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from rotrack.calibration.fingertable import (  # noqa: F401  (re-exported: the table's writer and reader)
    COUNT_COLUMNS,
    FINGER_TABLE_COLUMNS,
    read_finger_table,
    write_finger_table,
)
from rotrack.calibration.logs import LogFormat
from rotrack.calibration.pauses import StiffnessParams, find_pauses, pair_moves
from rotrack.calibration.sessions import (  # noqa: F401  (re-exported: the session's specs and readers)
    AXES,
    POSITION_COLUMNS,
    FtLogSpec,
    PressureLogSpec,
    PressureSource,
    TcpLogSpec,
    cluster_1d,
    ft_frame,
    read_small_table,
    read_tcp_log,
    source_of,
    tcp_frame,
    tcp_velocity,
)
from rotrack.errors import InputError
from rotrack.validate import fmt_g

__all__ = [
    "AXES",
    "FINGER_TABLE_COLUMNS",
    "TcpLogSpec",
    "FtLogSpec",
    "PressureLogSpec",
    "StiffnessParams",
    "StiffnessResult",
    "read_tcp_log",
    "read_stiffness_runs",
    "tcp_velocity",
    "find_pauses",
    "group_pauses",
    "pair_moves",
    "analyse_stiffness",
    "measure_stiffness",
    "write_finger_table",
    "read_finger_table",
    "cluster_1d",
]


@dataclass(frozen=True)
class StiffnessResult:
    """Everything :func:`analyse_stiffness` found.

    Attributes
    ----------
    table : pandas.DataFrame
        The finger table (:data:`FINGER_TABLE_COLUMNS`).
    pauses : pandas.DataFrame
        One row per pause (see :func:`find_pauses`) with ``offset_mm``,
        ``pressure_level_bar`` and ``group``.
    moves : pandas.DataFrame
        One row per move (see :func:`pair_moves`).
    warnings : tuple of str
        One line each: rows that average pauses at several base positions
        (a constant ``offset_mm`` or a run table whose spans hold several
        positions).
    """

    table: pd.DataFrame
    pauses: pd.DataFrame
    moves: pd.DataFrame = field(repr=False)
    warnings: tuple[str, ...] = ()


# --------------------------------------------------------------------------- #
# run table


def read_stiffness_runs(path: str | os.PathLike, *, fmt: LogFormat = LogFormat()) -> pd.DataFrame:
    """Read a stiffness run table: which time span was measured at which offset.

    Columns (exact names; others are ignored): ``start_s``, ``end_s`` (log
    clock, s), ``offset_mm``; optional ``pressure_bar`` (then the pressure log
    is not needed).  One row per span; spans must not overlap.

    Returns
    -------
    pandas.DataFrame
        float columns ``start_s, end_s, offset_mm`` [, ``pressure_bar``].
    """
    df = read_small_table(path, required={"start_s": "run start", "end_s": "run end", "offset_mm": "offset"},
                          numeric={"pressure_bar": "pressure"}, fmt=fmt)
    _check_runs(df, str(path))
    return df


def _check_runs(df: pd.DataFrame, src: str) -> None:
    for col in ("start_s", "end_s", "offset_mm"):
        if col not in df.columns:
            raise InputError(f"{src}: no column {col!r} in the run table; the columns are "
                             + ", ".join(repr(str(c)) for c in df.columns))
        if not np.isfinite(df[col].to_numpy(dtype=np.float64)).all():
            raise InputError(f"{src}: column {col!r}: every run needs a finite value")
    s = df["start_s"].to_numpy(dtype=np.float64)
    e = df["end_s"].to_numpy(dtype=np.float64)
    bad = np.nonzero(e <= s)[0]
    if bad.size:
        raise InputError(f"{src}: run {int(bad[0]) + 1}: end_s ({e[bad[0]]:g}) must be after start_s ({s[bad[0]]:g})")
    o = np.argsort(s)
    if (s[o][1:] < e[o][:-1]).any():
        raise InputError(f"{src}: columns 'start_s'/'end_s': the runs' time spans overlap")
    if "pressure_bar" in df.columns:
        p = df["pressure_bar"].to_numpy(dtype=np.float64)
        if np.isnan(p).any() or (p < 0).any():
            raise InputError(f"{src}: column 'pressure_bar': every run needs a pressure >= 0 (or drop the column)")


# --------------------------------------------------------------------------- #
# groups


def group_pauses(pauses: pd.DataFrame, *, params: StiffnessParams = StiffnessParams(), runs=None,
                 pressure=None) -> pd.DataFrame:
    """Give each pause an offset and a pressure level; one group per (offset, level).

    Parameters
    ----------
    pauses : pandas.DataFrame
        From :func:`find_pauses`.
    params : StiffnessParams
        ``offset_*`` and ``pressure_*`` options.
    runs : DataFrame, path or None
        Run table (:func:`read_stiffness_runs`): the offset (and pressure) of
        each time span; pauses outside every span are unusable.  Without it
        the offsets come from ``params.offset_mm`` or are detected along
        ``params.offset_axis``.
    pressure : DataFrame, PressureLogSpec, float, PressureSource or None
        Where the pause pressures came from (None: the run table must give
        them).

    Returns
    -------
    pandas.DataFrame
        A copy of ``pauses`` with ``offset_mm`` (rounded to
        ``offset_decimals``), ``pressure_level_bar`` (rounded to
        ``pressure_decimals``; with a run table's ``pressure_bar`` also the
        pause's ``pressure_bar``), ``usable`` (also requiring an offset and a
        level) and ``group`` (0, 1, ... in (offset, level) order; -1 unusable).

    Raises
    ------
    InputError
        A bad run table, no pause inside its spans, an unknown pressure.
    """
    pfun = pressure if isinstance(pressure, PressureSource) else PressureSource(pressure)
    if runs is not None and not isinstance(runs, pd.DataFrame):
        runs = read_stiffness_runs(runs)
    src = source_of(pauses, "tcp_log")
    df = pauses.copy()
    mid = 0.5 * (df["settle_start_s"].to_numpy() + df["settle_end_s"].to_numpy())
    offset = np.full(len(df), np.nan)
    level = np.full(len(df), np.nan)
    run_p = None
    if runs is not None:
        rsrc = source_of(runs, "runs")
        _check_runs(runs, rsrc)
        s = runs["start_s"].to_numpy(dtype=np.float64)
        e = runs["end_s"].to_numpy(dtype=np.float64)
        o = runs["offset_mm"].to_numpy(dtype=np.float64)
        run_p = runs["pressure_bar"].to_numpy(dtype=np.float64) if "pressure_bar" in runs.columns else None
        for r in range(len(runs)):
            inside = (mid >= s[r]) & (mid <= e[r])
            offset[inside] = o[r]
            if run_p is not None:
                level[inside] = run_p[r]
        if np.isnan(offset).all():
            raise InputError(f"{rsrc}: no pause of {src} lies inside the runs' time spans (check start_s/end_s)")
    elif params.offset_mm is not None:
        offset[:] = float(params.offset_mm)
    else:
        ax = df[f"{params.offset_axis}_mm"].to_numpy(dtype=np.float64)
        lab = cluster_1d(ax, params.offset_gap_mm)
        centres = {k: float(np.median(ax[lab == k])) for k in np.unique(lab)}
        origin = params.offset_origin_mm
        if origin is None:
            origin = centres[int(lab[0])]
        for k, c in centres.items():
            offset[lab == k] = params.offset_sign * (c - origin)
    df["offset_mm"] = np.round(offset, params.offset_decimals) + 0.0
    if run_p is None:
        if pfun.kind == "none":
            raise InputError("pressure_log: none given and the run table has no 'pressure_bar' column: "
                             "the pressure of the pauses is unknown")
        p = df["pressure_bar"].to_numpy(dtype=np.float64)
        use = df["usable"].to_numpy() & np.isfinite(p)
        lab = cluster_1d(np.where(use, p, np.nan), params.pressure_tol_bar)
        for k in np.unique(lab[lab >= 0]):
            level[lab == k] = float(np.mean(p[lab == k]))
    else:
        df["pressure_bar"] = np.where(np.isnan(level), df["pressure_bar"], level)
    df["pressure_level_bar"] = np.round(level, params.pressure_decimals) + 0.0
    ok = df["usable"].to_numpy() & np.isfinite(df["offset_mm"].to_numpy()) & np.isfinite(df["pressure_level_bar"].to_numpy())
    df["usable"] = ok
    keys = list(zip(df["offset_mm"], df["pressure_level_bar"]))
    uniq = sorted({k for k, u in zip(keys, ok) if u})
    gid = {k: i for i, k in enumerate(uniq)}
    df["group"] = np.array([gid[k] if u else -1 for k, u in zip(keys, ok)], dtype=np.int64)
    return df


@dataclass(frozen=True)
class _Merged:
    """A table row whose move pauses stand at several base positions along ``axis``."""

    offset_mm: float
    pressure_bar: float
    axis: str
    centres_mm: tuple[float, ...]


def _merged_positions(pauses: pd.DataFrame, moves: pd.DataFrame, groups, gap_mm: float) -> list[_Merged]:
    """The rows (``groups``) whose move pauses form more than one cluster (gap ``gap_mm``) along an axis."""
    found = []
    for g in groups:
        gm = moves[moves["group"] == g]
        ids = np.unique(np.concatenate([gm["pause_before"].to_numpy(), gm["pause_after"].to_numpy()]))
        gp = pauses[pauses["pause"].isin(ids)]
        for a, col in zip(AXES, POSITION_COLUMNS):
            v = gp[col].to_numpy(dtype=np.float64)
            lab = cluster_1d(v, gap_mm)
            if lab.max() > 0:
                centres = tuple(float(np.median(v[lab == k])) for k in range(int(lab.max()) + 1))
                found.append(_Merged(float(gp["offset_mm"].iat[0]), float(gp["pressure_level_bar"].iat[0]), a, centres))
                break
    return found


def _check_merged(pauses: pd.DataFrame, moves: pd.DataFrame, groups, params: StiffnessParams,
                  runs, src: str) -> tuple[str, ...]:
    """Refuse (detected offsets) or describe (constant offset, run table) rows that merge base positions."""
    gap = max(params.offset_gap_mm, params.max_move_mm)  # the moves of one position stay within one cluster
    merged = _merged_positions(pauses, moves, groups, gap)
    if not merged:
        return ()
    m = merged[0]
    axes = sorted({x.axis for x in merged})
    varies = " and ".join(axes)
    what = (f"{len(merged)} of {len(groups)} rows (e.g. offset {fmt_g(m.offset_mm, 6)} mm, "
            f"{fmt_g(m.pressure_bar, 6)} bar) {{verb}} moves made at {len(m.centres_mm)} positions along {m.axis} "
            f"({', '.join(fmt_g(c, 6) for c in m.centres_mm)} mm; more than {fmt_g(gap, 6)} mm apart)")
    if runs is None and params.offset_mm is None:
        raise InputError(
            f"{src}: StiffnessParams.offset_axis = {params.offset_axis!r} merges positions that differ along "
            f"{varies}: {what.format(verb='would average')}; set offset_axis = {axes[0]!r} (or give a run table)"
        )
    if runs is None:
        how = f"StiffnessParams.offset_mm = {fmt_g(params.offset_mm, 6)} for the whole log"
        fix = f"detect the offsets (offset_mm = None, offset_axis = {axes[0]!r}) or give a run table"
    else:
        how = f"the run table {source_of(runs, 'runs')}"
        fix = f"split its spans by position (or detect the offsets with offset_axis = {axes[0]!r})"
    return (f"{src}: {how} merges positions that differ along {varies}: {what.format(verb='average')}; {fix}",)


# --------------------------------------------------------------------------- #
# rows


def _spread(x: np.ndarray) -> float:
    return float(np.std(x, ddof=1)) if len(x) >= 2 else float("nan")


def _build_table(pauses: pd.DataFrame, moves: pd.DataFrame, params: StiffnessParams) -> tuple[pd.DataFrame, list[int]]:
    """The finger table and the groups behind its rows."""
    rows, used = [], []
    for gid in sorted(set(moves["group"].tolist())):
        gp = pauses[pauses["group"] == gid]
        gm = moves[moves["group"] == gid]
        P = gp[list(POSITION_COLUMNS)].to_numpy(dtype=np.float64)
        base = np.median(P, axis=0)
        near = np.linalg.norm(P - base, axis=1) <= params.base_tol_mm
        if not near.any():
            near = np.zeros(len(gp), dtype=bool)
            near[int(np.argmin(np.linalg.norm(P - base, axis=1)))] = True
        pre = gp["normal_N"].to_numpy(dtype=np.float64)[near]
        if float(np.mean(pre)) < params.min_preload_N:
            continue  # no contact
        row = {"offset_mm": float(gp["offset_mm"].iat[0]), "pressure_bar": float(gp["pressure_level_bar"].iat[0]),
               "preload_N": float(np.mean(pre))}
        ks = {a: gm.loc[gm["axis"] == a, "k_N_per_mm"].to_numpy(dtype=np.float64) for a in AXES}
        for a in AXES:
            row[f"k_{a}_N_per_mm"] = float(np.mean(ks[a])) if len(ks[a]) else float("nan")
        row["preload_spread_N"] = _spread(pre)
        for a in AXES:
            row[f"k_{a}_spread_N_per_mm"] = _spread(ks[a])
        row["n_pauses"] = int(len(gp))
        for a in AXES:
            row[f"n_{a}"] = int(len(ks[a]))
        rows.append(row)
        used.append(int(gid))
    table = pd.DataFrame(rows, columns=list(FINGER_TABLE_COLUMNS))
    for c in COUNT_COLUMNS:
        table[c] = table[c].astype(np.int64)
    return table.sort_values(["offset_mm", "pressure_bar"], kind="stable").reset_index(drop=True), used


# --------------------------------------------------------------------------- #
# the analysis


def analyse_stiffness(ft_log, tcp_log, pressure_log=None, *, params: StiffnessParams = StiffnessParams(),
                      runs=None) -> StiffnessResult:
    """Pauses, moves and the finger table from one stiffness session.

    Parameters
    ----------
    ft_log : DataFrame or FtLogSpec
        F/T log (``read_ft_log`` frame): ``log_time_s, fx_N, fy_N, fz_N``.
    tcp_log : DataFrame, TcpLogSpec or path
        TCP log (``read_tcp_log`` frame); a path is read with the RTDE defaults.
    pressure_log : DataFrame, PressureLogSpec, float or None
        Valve log, a constant pressure in bar, or ``None`` when ``runs`` has
        a ``pressure_bar`` column.
    params : StiffnessParams
    runs : DataFrame, path or None
        Optional run table (:func:`read_stiffness_runs`): the offset (and
        pressure) of each time span; pauses outside every span are ignored.
        Without it the offsets come from ``params.offset_mm`` or are detected
        along ``params.offset_axis``.

    Returns
    -------
    StiffnessResult

    Raises
    ------
    InputError
        Missing columns (listing the existing ones), no pauses, no moves,
        logs that do not overlap in time, bad run table; detected offsets
        whose rows would merge pauses at several positions along another
        axis (the message names that axis).
    """
    if not isinstance(params, StiffnessParams):
        raise InputError(f"params: expected a StiffnessParams, got {type(params).__name__}")
    tcp = tcp_frame(tcp_log)
    ft = ft_frame(ft_log, ("fx", "fy", "fz", params.normal))
    src = source_of(tcp, "tcp_log")
    if runs is not None and not isinstance(runs, pd.DataFrame):
        runs = read_stiffness_runs(runs)
    pfun = PressureSource(pressure_log)
    if pfun.kind == "none" and (runs is None or "pressure_bar" not in runs.columns):
        raise InputError("pressure_log: none given and no run table with a 'pressure_bar' column: "
                         "the pressure of the pauses is unknown")
    if pfun.kind == "log" and (pfun.t[-1] < tcp["log_time_s"].iat[0] or pfun.t[0] > tcp["log_time_s"].iat[-1]):
        raise InputError(
            f"{pfun.source}: the pressure log ({pfun.t[0]:.3f} to {pfun.t[-1]:.3f} s) does not overlap the TCP log "
            f"{src} ({tcp['log_time_s'].iat[0]:.3f} to {tcp['log_time_s'].iat[-1]:.3f} s); check time_offset_s"
        )
    pauses = find_pauses(tcp, ft, params=params, pressure=pfun)
    pauses.attrs["source"] = src
    pauses = group_pauses(pauses, params=params, runs=runs, pressure=pfun)
    moves = pair_moves(pauses, params=params)
    if moves.empty:
        raise InputError(
            f"no moves found in {src}: no two consecutive pauses ({len(pauses)} pauses) at one offset and "
            f"pressure differ by {params.min_move_mm:g} to {params.max_move_mm:g} mm along a single axis"
        )
    table, used = _build_table(pauses, moves, params)
    if table.empty:
        raise InputError(
            f"{source_of(ft, 'ft_log')}: no contact: the normal force ({params.normal}) at the base pauses of every "
            f"group with moves is below min_preload_N = {params.min_preload_N:g} N"
        )
    notes = _check_merged(pauses, moves, used, params, runs, src)
    return StiffnessResult(table=table, pauses=pauses, moves=moves, warnings=notes)


def measure_stiffness(ft_log, tcp_log, pressure_log=None, *, params: StiffnessParams = StiffnessParams(),
                      runs=None) -> pd.DataFrame:
    """The finger table of one stiffness session (see :func:`analyse_stiffness`).

    :attr:`StiffnessResult.warnings` are issued as :class:`UserWarning`.

    Returns
    -------
    pandas.DataFrame
        One row per (offset, pressure) with at least one move, sorted by
        ``offset_mm`` then ``pressure_bar``; columns
        :data:`FINGER_TABLE_COLUMNS` (docs/stiffness.md).
    """
    res = analyse_stiffness(ft_log, tcp_log, pressure_log, params=params, runs=runs)
    for w in res.warnings:
        warnings.warn(w, UserWarning, stacklevel=2)
    return res.table
