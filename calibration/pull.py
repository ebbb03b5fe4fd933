"""Max-pull experiments: the largest vertical force a grasp holds (paper, "Grip parameter optimization").

The procedure: the test object starts in a holder, held by the fingers at a
given offset and pressure; a string runs from the object's centre to the F/T
sensor.  The robot lifts 30 mm while the F/T sensor logs; the string pulls the
object out of the fingers, and the **maximum f_z** over the lift is the pull
force of that grasp.  If the grasp is unstable the object flies out (it turns
out of the fingers) and the pull force is **0**.

Inputs (``docs/optimize.md``):

- **one F/T log** for the whole session (a frame of
  :func:`rotrack.calibration.logs.read_ft_log` or a
  :class:`~rotrack.calibration.sessions.FtLogSpec`,
  columns mapped like every rotrack log) plus a **run table** with one row
  per lift: ``run, offset_mm, pressure_bar, start_s, end_s`` (log clock, s)
  and optionally ``flew_out`` (``1/0``, ``yes/no``, ``true/false``, empty =
  detect) -- :func:`read_pull_runs`;
- or **one F/T log per run**: the run table has a ``file`` column (path
  relative to the run table's folder); ``start_s``/``end_s`` may then be
  empty (= the whole file).  The ``FtLogSpec`` passed gives the columns and
  layout of every file (its ``path`` is ignored).

Per run (:func:`pull_runs`): ``f_z`` over ``[start_s, end_s]`` is tared by its
median over the first ``baseline_s`` (the string is still slack there) and
multiplied by ``sign`` (+1: the pull reads positive); the peak is the pull.
A run **flew out** when the table says so, or -- if the table cell is empty
-- when the peak stays below ``flew_out_below_N`` (the string never became
taut).  Its pull is 0.  A collapse of ``f_z`` to ~0 *before the lift ends* is
**not** used as the flew-out test: every run whose grip slips also ends that
way (the object is pulled out of the fingers and the string goes slack).
Instead ``held_to_end`` marks runs where ``f_z`` was still above half the
peak over the last ``baseline_s``: the grip never let go, so the pull is a
lower bound of the grasp's capacity.

:func:`max_pull` summarises per (offset, pressure): ``pull_N`` (mean over the
repeats), ``n_runs``, ``pull_min_N``, ``pull_max_N``, ``n_flew_out``,
``n_held_to_end``.  :func:`load_pull` gives that summary from a pull CSV
or a :class:`PullSession` (run table + F/T log spec + :class:`PullParams`:
what ``rotrack optimize --pull`` builds from its option).
:func:`simulate_pull_logs` writes a session with known pull forces (tests,
docs).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import pandas as pd

from rotrack.calibration.logs import LogFormat, read_table
from rotrack.calibration.sessions import FtLogSpec, check_choice, read_small_table, write_small_table
from rotrack.errors import InputError
from rotrack.fileio import atomic_open
from rotrack.validate import check_number, fmt_g

__all__ = [
    "PULL_RUN_COLUMNS",
    "PULL_SUMMARY_COLUMNS",
    "PullParams",
    "read_pull_runs",
    "pull_runs",
    "max_pull",
    "read_pull_table",
    "write_pull_table",
    "PullSession",
    "load_pull",
    "PullSim",
    "simulate_pull_logs",
]

#: Columns of the per-run frame of :func:`pull_runs`.
PULL_RUN_COLUMNS = ("run", "offset_mm", "pressure_bar", "start_s", "end_s", "baseline_N", "peak_N",
                    "t_peak_s", "flew_out", "flew_out_by", "held_to_end", "pull_N")
#: Columns of the summary of :func:`max_pull` (one row per offset and pressure).
PULL_SUMMARY_COLUMNS = ("offset_mm", "pressure_bar", "pull_N", "n_runs", "pull_min_N", "pull_max_N",
                        "n_flew_out", "n_held_to_end")

_TRUE = frozenset({"1", "yes", "y", "true", "t", "x"})
_FALSE = frozenset({"0", "no", "n", "false", "f"})
_EMPTY = frozenset({"", "nan", "na", "n/a", "null", "none", "-"})
_KEY_ATOL = 1e-9


@dataclass(frozen=True)
class PullParams:
    """How a run's pull force is read from ``f_z``.

    Attributes
    ----------
    sign : {1, -1}
        Multiplies the tared ``f_z``: +1 when the string's pull reads
        positive on the sensor (default), -1 when it reads negative.
    baseline_s : float
        Length of the start of each run whose median ``f_z`` is the tare
        (string slack), and of the end checked for ``held_to_end``, s, > 0.
    tare : bool
        Subtract the baseline (default).  False: raw ``f_z``.
    flew_out_below_N : float
        A run whose peak (tared) stays below this is a flew-out when the run
        table does not say, N, >= 0.  Default 0.3 N: ~15 σ of the sensor
        noise, far below any real pull.
    """

    sign: int = 1
    baseline_s: float = 0.2
    tare: bool = True
    flew_out_below_N: float = 0.3

    def __post_init__(self) -> None:
        check_choice("PullParams.sign", self.sign, (1, -1))
        check_number("PullParams.baseline_s", self.baseline_s, gt=0, unit="s")
        check_number("PullParams.flew_out_below_N", self.flew_out_below_N, ge=0, unit="N")
        if not isinstance(self.tare, bool):
            raise InputError(f"PullParams.tare = {self.tare!r} is invalid: expected True or False")


# --------------------------------------------------------------------------- #
# run table


def _flag(cell: Any, src: str, line: Any) -> float:
    """1.0 / 0.0 / NaN (= detect) from a run-table cell."""
    s = str(cell).strip().lower()
    if s in _EMPTY:
        return math.nan
    if s in _TRUE:
        return 1.0
    if s in _FALSE:
        return 0.0
    raise InputError(f"{src}: line {line}, column 'flew_out': {cell!r} is not a flag (expected 1/0, yes/no, "
                     "true/false or empty to detect)")


def read_pull_runs(path: str | os.PathLike, *, fmt: LogFormat = LogFormat()) -> pd.DataFrame:
    """Read a max-pull run table: one row per lift.

    Columns (exact names; others are ignored): ``run`` (positive integer,
    unique), ``offset_mm``, ``pressure_bar``; ``start_s``, ``end_s`` (log
    clock, s; required unless a ``file`` column names each run's own log,
    then empty = the whole file); optional ``flew_out`` (``1/0, yes/no,
    true/false``; empty = detect) and ``file``.

    Returns
    -------
    pandas.DataFrame
        ``run`` (int64), ``offset_mm``, ``pressure_bar``, ``start_s``,
        ``end_s`` (float, NaN where empty), ``flew_out`` (float 1/0/NaN) and
        ``file`` (absolute path text, if the column exists).
        ``attrs``: ``source``, ``lines``.

    Raises
    ------
    InputError
        Missing column (listing the columns), a bad number or flag, a run
        number that is not a positive integer or repeats, ``end_s <= start_s``,
        a negative pressure, overlapping spans within one log.
    """
    raw = read_table(path, fmt=fmt)
    has_file = "file" in raw.columns
    required = {"run": "run number", "offset_mm": "offset", "pressure_bar": "pressure"}
    numeric = {}
    if has_file:
        numeric = {"start_s": "run start", "end_s": "run end"}
    else:
        required.update({"start_s": "run start", "end_s": "run end"})
    df = read_small_table(path, required=required, numeric=numeric,
                           text={"flew_out": "flew-out flag", "file": "run log file"}, fmt=fmt)
    src = str(path)
    lines = df.attrs["lines"]
    for c in ("start_s", "end_s"):
        if c not in df.columns:
            df[c] = np.nan
    r = df["run"].to_numpy()
    bad = np.nonzero((r < 1) | (r != np.round(r)))[0]
    if bad.size:
        raise InputError(f"{src}: line {lines[bad[0]]}, column 'run': {r[bad[0]]:g} is not a run number (1, 2, ...)")
    df["run"] = r.astype(np.int64)
    dup = df["run"].duplicated().to_numpy()
    if dup.any():
        i = int(np.argmax(dup))
        raise InputError(f"{src}: line {lines[i]}, column 'run': run {int(r[i])} appears twice")
    p = df["pressure_bar"].to_numpy(dtype=float)
    if (p < 0).any():
        i = int(np.argmax(p < 0))
        raise InputError(f"{src}: line {lines[i]}, column 'pressure_bar': negative pressure {fmt_g(p[i], 6)}")
    if "flew_out" in df.columns:
        df["flew_out"] = [_flag(v, src, lines[i]) for i, v in enumerate(df["flew_out"].tolist())]
    else:
        df["flew_out"] = np.nan
    if has_file:
        base = Path(path).resolve().parent
        files = []
        for i, f in enumerate(df["file"].tolist()):
            if not str(f).strip():
                raise InputError(f"{src}: line {lines[i]}, column 'file': empty (each run needs its log file)")
            files.append(str((base / str(f).strip()).resolve()))
        df["file"] = files
    _check_spans(df, src, lines)
    cols = ["run", "offset_mm", "pressure_bar", "start_s", "end_s", "flew_out"] + (["file"] if has_file else [])
    out = df[cols].copy()
    out.attrs = {"source": src, "lines": lines}
    return out


def _check_spans(df: pd.DataFrame, src: str, lines=None) -> None:
    lines = np.arange(1, len(df) + 1) if lines is None else lines
    a = df["start_s"].to_numpy(dtype=float)
    b = df["end_s"].to_numpy(dtype=float)
    both = np.isfinite(a) & np.isfinite(b)
    bad = np.nonzero(both & (b <= a))[0]
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{src}: line {lines[i]}: end_s {fmt_g(b[i], 6)} <= start_s {fmt_g(a[i], 6)}")
    one = np.isfinite(a) ^ np.isfinite(b)
    if one.any():
        i = int(np.argmax(one))
        raise InputError(f"{src}: line {lines[i]}: give both start_s and end_s or neither")
    if "file" not in df.columns:
        order = np.argsort(a, kind="stable")
        sa, sb = a[order], b[order]
        ov = np.nonzero(sa[1:] < sb[:-1])[0]
        if ov.size:
            i, j = order[ov[0]], order[ov[0] + 1]
            raise InputError(f"{src}: runs {int(df['run'].iloc[i])} and {int(df['run'].iloc[j])} overlap "
                             f"({fmt_g(sa[ov[0]], 6)}..{fmt_g(sb[ov[0]], 6)} s and {fmt_g(sa[ov[0] + 1], 6)}..{fmt_g(sb[ov[0] + 1], 6)} s)")


def _runs_frame(runs) -> pd.DataFrame:
    if isinstance(runs, (str, os.PathLike)):
        return read_pull_runs(runs)
    if not isinstance(runs, pd.DataFrame):
        raise InputError(f"runs: expected a run table (path or DataFrame), got {type(runs).__name__}")
    src = str(runs.attrs.get("source", "run table"))
    for c in ("run", "offset_mm", "pressure_bar"):
        if c not in runs.columns:
            raise InputError(f"{src}: no column {c!r}; the columns are " + ", ".join(repr(str(x)) for x in runs.columns))
    df = runs.copy()
    for c in ("start_s", "end_s", "flew_out"):
        if c not in df.columns:
            df[c] = np.nan
    if "file" not in df.columns and not (np.isfinite(df["start_s"].to_numpy(dtype=float)).all()
                                         and np.isfinite(df["end_s"].to_numpy(dtype=float)).all()):
        raise InputError(f"{src}: every run needs start_s and end_s (or a 'file' column with one log per run)")
    if len(df) == 0:
        raise InputError(f"{src}: no runs")
    _check_spans(df, src)
    return df


# --------------------------------------------------------------------------- #
# analysis


def _ft_of(log, what: str) -> pd.DataFrame:
    if isinstance(log, pd.DataFrame):
        df = log
    elif hasattr(log, "read") and callable(log.read):
        df = log.read()
    else:
        raise InputError(f"{what}: expected a DataFrame or an FtLogSpec, got {type(log).__name__}")
    src = str(df.attrs.get("source", what))
    for c in ("log_time_s", "fz_N"):
        if c not in df.columns:
            raise InputError(f"{src}: no column {c!r} (the pull force is f_z); the columns are "
                             + ", ".join(repr(str(x)) for x in df.columns))
    return df


def _one_run(t: np.ndarray, fz: np.ndarray, row: Mapping, params: PullParams, src: str) -> dict:
    a, b = float(row["start_s"]), float(row["end_s"])
    if not (math.isfinite(a) and math.isfinite(b)):
        a, b = (float(t[0]), float(t[-1])) if t.size else (math.nan, math.nan)
    m = (t >= a) & (t <= b) & np.isfinite(fz)
    run = int(row["run"])
    if m.sum() < 3:
        raise InputError(f"{src}: run {run}: {int(m.sum())} F/T samples in {fmt_g(a, 6)}..{fmt_g(b, 6)} s "
                         f"(log covers {fmt_g(t[0], 6) if t.size else '?'}..{fmt_g(t[-1], 6) if t.size else '?'} s); "
                         "check start_s/end_s and the log's time column")
    tw, fw = t[m], fz[m]
    head = tw <= tw[0] + params.baseline_s
    tail = tw >= tw[-1] - params.baseline_s
    base = float(np.median(fw[head])) if params.tare else 0.0
    f = params.sign * (fw - base)
    k = int(np.argmax(f))
    peak = float(f[k])
    flag = float(row.get("flew_out", math.nan)) if row.get("flew_out") is not None else math.nan
    if math.isfinite(flag):
        flew, by = bool(flag), "table"
    else:
        flew, by = peak < params.flew_out_below_N, "detected"
    held = (not flew) and float(np.median(f[tail])) > 0.5 * peak
    return {
        "run": run, "offset_mm": float(row["offset_mm"]), "pressure_bar": float(row["pressure_bar"]),
        "start_s": a, "end_s": b, "baseline_N": base, "peak_N": peak, "t_peak_s": float(tw[k]),
        "flew_out": bool(flew), "flew_out_by": by if flew else "", "held_to_end": bool(held),
        "pull_N": 0.0 if flew else max(peak, 0.0),
    }


def pull_runs(ft_log, runs, *, params: PullParams = PullParams()) -> pd.DataFrame:
    """The pull force of each run.

    Parameters
    ----------
    ft_log : DataFrame or FtLogSpec or None
        The session's F/T log (``log_time_s``, ``fz_N``; e.g.
        :func:`calibration.logs.read_ft_log` or ``FtLogSpec(path, time=...,
        normal="fz").read()``).  With a ``file`` column in the run table: an
        ``FtLogSpec`` used as the template for every run's file (its path is
        replaced), or None for ``FtLogSpec(time="time_s", normal="fz")``.
    runs : path-like or DataFrame
        The run table (:func:`read_pull_runs`).
    params : PullParams

    Returns
    -------
    pandas.DataFrame
        :data:`PULL_RUN_COLUMNS`, one row per run in run order.  ``pull_N``
        is 0 for flew-out runs, else the peak (tared, signed) ``f_z``, N.
    """
    if not isinstance(params, PullParams):
        raise InputError(f"params: expected PullParams, got {type(params).__name__}")
    rt = _runs_frame(runs)
    src_rt = str(rt.attrs.get("source", "run table"))
    rows = []
    if "file" in rt.columns:
        if ft_log is None:
            ft_log = FtLogSpec(path="", time="time_s", normal="fz")
        if not isinstance(ft_log, FtLogSpec):
            raise InputError(f"{src_rt}: the run table names one log per run ('file'); pass an FtLogSpec "
                             "(columns and layout of those files), not a single log")
        for _, row in rt.iterrows():
            spec = dataclasses.replace(ft_log, path=row["file"])
            df = _ft_of(spec, str(row["file"]))
            rows.append(_one_run(df["log_time_s"].to_numpy(float), df["fz_N"].to_numpy(float), row, params,
                                 str(row["file"])))
    else:
        if ft_log is None or (isinstance(ft_log, FtLogSpec) and not str(ft_log.path).strip()):
            raise InputError(f"{src_rt}: no F/T log given (and no 'file' column naming one log per run)")
        df = _ft_of(ft_log, "ft_log")
        src = str(df.attrs.get("source", "ft_log"))
        t, fz = df["log_time_s"].to_numpy(float), df["fz_N"].to_numpy(float)
        for _, row in rt.iterrows():
            rows.append(_one_run(t, fz, row, params, src))
    out = pd.DataFrame(rows, columns=list(PULL_RUN_COLUMNS)).sort_values("run", kind="stable").reset_index(drop=True)
    out.attrs["source"] = src_rt
    return out


def max_pull(ft_log, runs, *, params: PullParams = PullParams()) -> pd.DataFrame:
    """Pull force per (offset, pressure): the paper's Fig. "max_grip_results".

    Parameters as :func:`pull_runs`.

    Returns
    -------
    pandas.DataFrame
        :data:`PULL_SUMMARY_COLUMNS`, sorted by offset then pressure:
        ``pull_N`` = mean pull over the repeats (N; flew-out runs count as
        0), ``n_runs``, ``pull_min_N``/``pull_max_N`` over the repeats,
        ``n_flew_out``, ``n_held_to_end`` (runs whose pull is only a lower
        bound).  ``attrs["runs"]`` is the per-run frame, ``attrs["source"]``
        the run table.
    """
    per = pull_runs(ft_log, runs, params=params)
    return _summarise(per)


def _summarise(per: pd.DataFrame) -> pd.DataFrame:
    g = per.groupby(["offset_mm", "pressure_bar"], sort=True)
    out = pd.DataFrame({
        "pull_N": g["pull_N"].mean(),
        "n_runs": g["pull_N"].size().astype(np.int64),
        "pull_min_N": g["pull_N"].min(),
        "pull_max_N": g["pull_N"].max(),
        "n_flew_out": g["flew_out"].sum().astype(np.int64),
        "n_held_to_end": g["held_to_end"].sum().astype(np.int64),
    }).reset_index()
    out = out[list(PULL_SUMMARY_COLUMNS)]
    out.attrs["source"] = per.attrs.get("source", "pull runs")
    out.attrs["runs"] = per
    return out


# --------------------------------------------------------------------------- #
# summary table files


def write_pull_table(df: pd.DataFrame, path: str | os.PathLike) -> None:
    """Write a :func:`max_pull` summary as CSV (atomic), ``#`` comment header."""
    for c in ("offset_mm", "pressure_bar", "pull_N"):
        if c not in df.columns:
            raise InputError(f"write_pull_table: no column {c!r}")
    cols = [c for c in PULL_SUMMARY_COLUMNS if c in df.columns]
    write_small_table(df[cols], path,
                      comment="rotrack max-pull summary: pull_N = mean max f_z over the lift per (offset, pressure), N")


def read_pull_table(path: str | os.PathLike, *, fmt: LogFormat = LogFormat(sep=",", comment="#")) -> pd.DataFrame:
    """Read a pull summary (:func:`write_pull_table`, or hand-made): ``offset_mm, pressure_bar, pull_N``.

    Optional columns ``n_runs, pull_min_N, pull_max_N, n_flew_out,
    n_held_to_end`` (missing: 1, ``pull_N``, ``pull_N``, 0, 0).  A hand-made
    table with one row per run (repeated (offset, pressure)) is averaged.
    """
    df = read_small_table(path, required={"offset_mm": "offset", "pressure_bar": "pressure", "pull_N": "pull force"},
                           numeric={c: c for c in PULL_SUMMARY_COLUMNS[3:]}, fmt=fmt)
    if (df["pull_N"] < 0).any():
        raise InputError(f"{path}: column 'pull_N': negative pull force")
    if df.duplicated(["offset_mm", "pressure_bar"]).any():
        per = pd.DataFrame({"run": np.arange(1, len(df) + 1), "offset_mm": df["offset_mm"],
                            "pressure_bar": df["pressure_bar"], "pull_N": df["pull_N"],
                            "flew_out": df["pull_N"] == 0, "held_to_end": False})
        per.attrs["source"] = str(path)
        return _summarise(per)
    out = df.copy()
    defaults = {"n_runs": 1, "pull_min_N": None, "pull_max_N": None, "n_flew_out": 0, "n_held_to_end": 0}
    for c, d in defaults.items():
        if c not in out.columns:
            out[c] = out["pull_N"] if d is None else d
        else:
            out[c] = out[c].fillna(out["pull_N"] if d is None else d)
    for c in ("n_runs", "n_flew_out", "n_held_to_end"):
        out[c] = out[c].astype(np.int64)
    out = out[list(PULL_SUMMARY_COLUMNS)].sort_values(["offset_mm", "pressure_bar"]).reset_index(drop=True)
    out.attrs = {"source": str(path)}
    return out


@dataclass(frozen=True)
class PullSession:
    """A max-pull session on disk: its run table, how to read its F/T log(s), and :class:`PullParams`.

    Attributes
    ----------
    runs : path-like
        The run table (:func:`read_pull_runs`).
    ft_log : FtLogSpec or None
        The session's F/T log (``normal="fz"``).  When the run table has a
        ``file`` column (one log per run) its ``path`` is ignored and it gives
        the columns and layout of every run's file; None then means
        ``FtLogSpec(path="", time="time_s", normal="fz")``.
    params : PullParams
    """

    runs: str | os.PathLike
    ft_log: FtLogSpec | None = None
    params: PullParams = PullParams()

    def __post_init__(self) -> None:
        if not isinstance(self.runs, (str, os.PathLike)) or not str(self.runs).strip():
            raise InputError(f"PullSession.runs = {self.runs!r} is invalid: expected the run table's path")
        if self.ft_log is not None and not isinstance(self.ft_log, FtLogSpec):
            raise InputError(f"PullSession.ft_log: expected an FtLogSpec or None, got {type(self.ft_log).__name__}")
        if not isinstance(self.params, PullParams):
            raise InputError(f"PullSession.params: expected PullParams, got {type(self.params).__name__}")


def load_pull(source: str | os.PathLike | PullSession) -> pd.DataFrame:
    """The measured pull summary (:data:`PULL_SUMMARY_COLUMNS`) from a pull CSV or a session.

    Parameters
    ----------
    source : path-like or PullSession
        A pull summary CSV (:func:`read_pull_table`), or a session whose run
        table and F/T log(s) :func:`max_pull` analyses.

    Raises
    ------
    InputError
        From the readers; a session without an F/T log whose run table has no
        ``file`` column.
    """
    if isinstance(source, PullSession):
        return max_pull(source.ft_log, read_pull_runs(source.runs), params=source.params)
    if isinstance(source, (str, os.PathLike)):
        return read_pull_table(source)
    raise InputError(f"pull: expected a pull table path or a PullSession, got {type(source).__name__}")


# --------------------------------------------------------------------------- #
# simulated sessions


@dataclass(frozen=True)
class PullSim:
    """What :func:`simulate_pull_logs` wrote.

    Attributes
    ----------
    ft_log : FtLogSpec
        The session's F/T log (``normal="fz"``), ready for :func:`max_pull`.
    runs_path : Path
        The run table.
    truth : pandas.DataFrame
        Per run: ``run, offset_mm, pressure_bar, capacity_N`` (the grip's
        true pull capacity, 0 for a flew-out), ``flew_out``, ``flagged``
        (written as 1 in the table's ``flew_out`` column) and ``pull_N``
        (the noiseless maximum of the written force, what :func:`pull_runs`
        should find).
    """

    ft_log: FtLogSpec
    runs_path: Path
    truth: pd.DataFrame


def simulate_pull_logs(folder: str | os.PathLike, *, offsets_mm=(10.0, 30.0), pressures_bar=(0.5, 1.0, 1.5),
                       capacity: Callable[[float, float], float] | None = None, repeats: int = 1,
                       flew_out: Mapping[tuple[float, float], str] | None = None,
                       lift_mm: float = 30.0, speed_mm_s: float = 10.0, slack_mm: float = 3.0,
                       string_N_per_mm: float = 0.6, rate_hz: float = 250.0, noise_N: float = 0.02,
                       bias_N: float = -0.4, seed: int = 0) -> PullSim:
    """Write a max-pull session: ``ft.tsv`` (tab separated, ``Fx [N]`` ... ``Fz [N]``) and ``runs.csv``.

    Each run: 0.5 s rest, then the lift (``lift_mm`` at ``speed_mm_s``); the
    string is slack for ``slack_mm``, then ``f_z`` rises at
    ``string_N_per_mm`` until it reaches the grip's capacity, when the object
    is pulled out and ``f_z`` falls to 0 within 50 ms; a capacity beyond the
    string's reach is held to the end.  Sensor bias ``bias_N`` and white
    noise ``noise_N``; 1 s between runs.

    Parameters
    ----------
    capacity : callable (offset_mm, pressure_bar) -> N, optional
        Default ``2 * 0.5 * 4 * P`` (μ = 0.5, preload 4 N/bar, two fingers).
    flew_out : mapping (offset, pressure) -> "flag" or "detect", optional
        Grasps whose object flies out (``f_z`` stays at the bias + noise).
        ``"flag"`` also writes 1 in the run table's ``flew_out`` column,
        ``"detect"`` leaves it empty.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder")
    if capacity is None:
        def capacity(o: float, p: float) -> float:
            return 2 * 0.5 * 4.0 * p
    flew_out = dict(flew_out or {})
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    t_lift = lift_mm / speed_mm_s
    keys = [(float(o), float(p)) for o in offsets_mm for p in pressures_bar for _ in range(repeats)]
    run_len = 0.5 + t_lift
    t_end = 1.0 + len(keys) * (run_len + 1.0)
    t = np.round(np.arange(int(math.ceil(t_end / dt))) * dt, 6)
    fz = np.zeros(t.size)
    runs, truth = [], []
    for i, (o, p) in enumerate(keys):
        run = i + 1
        start = 1.0 + i * (run_len + 1.0)
        end = start + run_len
        m = (t >= start) & (t <= end)
        tr = t[m]
        d = np.clip((tr - start - 0.5) * speed_mm_s, 0.0, lift_mm)
        f = np.clip((d - slack_mm) * string_N_per_mm, 0.0, None)
        mode = flew_out.get((o, p))
        cap = 0.0 if mode else float(capacity(o, p))
        if mode:
            f = np.zeros_like(tr)
        else:
            over = np.nonzero(f >= cap)[0]
            if over.size:
                k = int(over[0])
                f[k:] = cap * np.clip(1.0 - (tr[k:] - tr[k]) / 0.05, 0.0, 1.0)
        fz[m] = f
        runs.append({"run": run, "offset_mm": o, "pressure_bar": p, "start_s": start, "end_s": end,
                     "flew_out": "1" if mode == "flag" else ""})
        truth.append({"run": run, "offset_mm": o, "pressure_bar": p, "capacity_N": cap,
                      "flew_out": bool(mode), "flagged": mode == "flag", "pull_N": float(f.max())})
    n = t.size
    fz = fz + bias_N + rng.normal(0.0, noise_N, n)
    fx = rng.normal(0.0, noise_N, n)
    fy = 0.05 + rng.normal(0.0, noise_N, n)
    ft_path = folder / "ft.tsv"
    with atomic_open(ft_path, "w", newline="") as fh:
        fh.write("time [s]\tFx [N]\tFy [N]\tFz [N]\n")
        for row in zip(t, fx, fy, fz):
            fh.write(f"{row[0]:.4f}\t{row[1]:.4f}\t{row[2]:.4f}\t{row[3]:.4f}\n")
    runs_path = folder / "runs.csv"
    with atomic_open(runs_path, "w", newline="") as fh:
        fh.write("run,offset_mm,pressure_bar,start_s,end_s,flew_out\n")
        for r in runs:
            fh.write(f"{r['run']},{fmt_g(r['offset_mm'], 6)},{fmt_g(r['pressure_bar'], 6)},{r['start_s']:.4f},"
                     f"{r['end_s']:.4f},{r['flew_out']}\n")
    spec = FtLogSpec(path=ft_path, time="time [s]", normal="fz", fmt=LogFormat(sep="\t"))
    return PullSim(ft_log=spec, runs_path=runs_path, truth=pd.DataFrame(truth))
