"""Finger stiffness from the lab's pause-and-move procedure; the finger table.

The procedure (paper, "Measuring Finger Stiffness"): an object is fixed on
the F/T sensor, one finger is on the robot.  At each offset and pressure the
robot makes small moves along x, y and z, pausing after each; the forces of
two successive pauses give ``k = (f1 - f0) / (x1 - x0)`` per axis.

Pipeline (:func:`analyse_stiffness`, details in ``docs/stiffness.md``):

1. :func:`find_pauses` -- the TCP stands still (speed below
   :attr:`StiffnessParams.still_speed_mm_s` for at least
   :attr:`~StiffnessParams.min_pause_s`) while the pressure is steady; the
   forces, position and pressure are averaged over the *settled* part of each
   pause.
2. Each pause gets an offset (a run table, a constant, or clusters of the TCP
   position along :attr:`~StiffnessParams.offset_axis`) and a pressure level
   (clusters of the pause pressures, or the run table).
3. :func:`pair_moves` -- two adjacent pauses of one (offset, pressure) group
   whose positions differ along one axis only are a move; its stiffness is
   ``Δf / Δx`` on that axis.
4. One row per (offset, pressure): mean stiffness per axis, preload (the
   normal force at the group's base pause), spreads and counts -- the
   **finger table** (:data:`FINGER_TABLE_COLUMNS`), written by
   :func:`write_finger_table` and read back by :func:`read_finger_table`.

Log inputs are frames from the readers (:func:`calibration.logs.read_ft_log`,
:func:`read_tcp_log`, :func:`calibration.logs.read_pressure_log`) or the
small spec objects :class:`FtLogSpec`, :class:`TcpLogSpec`,
:class:`PressureLogSpec` (path + column mapping + layout + clock offset).

Clock: all logs are taken to be on **one clock** (the F/T log's).  A log on
another clock is shifted by its spec's ``time_offset_s`` (added to its
times) before anything is compared.

Units as in ``docs/conventions.md``: positions in mm (the UR's metres are
converted on reading), forces in N, stiffness in N/mm, pressure in bar.

Bottom layer: imports nothing from :mod:`tracker` or :mod:`analysis`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import pandas as pd
from scipy.ndimage import maximum_filter1d, minimum_filter1d
from scipy.signal import savgol_filter

from rotrack.calibration.fingers import OPTIONAL_COLUMNS, REQUIRED_COLUMNS
from rotrack.calibration.fingers import read_finger_table as _read_table_checked  # the one table reader
from rotrack.errors import InputError
from rotrack.fileio import atomic_open
from rotrack.calibration.logs import (
    FT_CHANNELS,
    LogFormat,
    read_ft_log,
    read_pressure_log,
    read_table,
)

# The private helpers of calibration.logs do the column lookup (with the
# "the columns are ..." message), number and time parsing: one CSV parser.
from rotrack.calibration.logs import _check_increasing, _find_column, _parse_times, _to_float  # noqa: E402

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
    "pair_moves",
    "analyse_stiffness",
    "measure_stiffness",
    "write_finger_table",
    "read_finger_table",
    "cluster_1d",
]

#: Robot / sensor axes, in order.
AXES = ("x", "y", "z")

#: The finger table's columns, in this order (docs/stiffness.md, docs/finger-table.md).
FINGER_TABLE_COLUMNS = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
_COUNT_COLUMNS = ("n_pauses", "n_x", "n_y", "n_z")
_POS = ("x_mm", "y_mm", "z_mm")
_FORCE = ("fx_N", "fy_N", "fz_N")

# --------------------------------------------------------------------------- #
# small checks


def _num(owner: str, name: str, value: Any, *, gt: float | None = None, ge: float | None = None,
         allow_none: bool = False) -> None:
    """InputError unless ``value`` is a finite real number (bool is not) within bounds."""
    if value is None and allow_none:
        return
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    ok = ok and math.isfinite(float(value))
    if ok and gt is not None:
        ok = float(value) > gt
    if ok and ge is not None:
        ok = float(value) >= ge
    if not ok:
        want = "a finite number"
        if gt is not None:
            want += f" > {gt:g}"
        if ge is not None:
            want += f" >= {ge:g}"
        if allow_none:
            want = "None or " + want
        raise InputError(f"{owner}.{name}: got {value!r}, expected {want}")


def _choice(owner: str, name: str, value: Any, choices) -> None:
    if value not in choices:
        raise InputError(f"{owner}.{name}: got {value!r}, expected one of " + ", ".join(repr(c) for c in choices))


def _source(df: pd.DataFrame, fallback: str) -> str:
    return str(df.attrs.get("source", fallback))


def _runs_of(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs (stop exclusive) of the True runs of ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    starts = np.nonzero(d == 1)[0]
    stops = np.nonzero(d == -1)[0]
    return list(zip(starts.tolist(), stops.tolist()))


def cluster_1d(values, gap: float) -> np.ndarray:
    """Label 1-D values: sorted neighbours closer than ``gap`` share a cluster.

    Parameters
    ----------
    values : array-like of float
        NaN values get the label -1.
    gap : float
        A jump larger than this between sorted neighbours starts a new cluster.

    Returns
    -------
    numpy.ndarray of int
        Cluster labels 0, 1, ... in increasing order of value.
    """
    v = np.asarray(values, dtype=np.float64)
    labels = np.full(v.shape, -1, dtype=np.int64)
    ok = np.isfinite(v)
    if not ok.any():
        return labels
    idx = np.nonzero(ok)[0]
    order = idx[np.argsort(v[idx], kind="stable")]
    sv = v[order]
    lab = np.concatenate([[0], np.cumsum(np.diff(sv) > gap)])
    labels[order] = lab
    return labels


# --------------------------------------------------------------------------- #
# reading the logs


def _check_offset(owner: str, value) -> float:
    _num(owner, "time_offset_s", value)
    return float(value)


def read_tcp_log(
    path: str | os.PathLike,
    *,
    time_col: str = "timestamp",
    position_cols: tuple[str, str, str] = ("actual_TCP_pose_0", "actual_TCP_pose_1", "actual_TCP_pose_2"),
    unit: str = "m",
    fmt: LogFormat = LogFormat(),
    time_offset_s: float = 0.0,
) -> pd.DataFrame:
    """Read a robot TCP pose log (e.g. a UR RTDE export) as positions in mm.

    Parameters
    ----------
    path : path-like
        The log file (only read), any layout :func:`calibration.logs.read_table`
        understands; an RTDE export (``timestamp actual_TCP_pose_0 ...``,
        space separated) reads with the defaults.
    time_col : str
        Time column (seconds, or ISO / scaled per ``fmt``); matched exactly.
    position_cols : (str, str, str)
        Columns of the TCP x, y, z position in the base frame; matched exactly.
        Rotations (``actual_TCP_pose_3..5``) are not used.
    unit : {"m", "mm"}
        Unit of the position columns (RTDE: metres).
    fmt : LogFormat
        File layout (separator auto-detected by default).
    time_offset_s : float
        Added to the times to put them on the F/T clock (0 if the logs share
        one clock).

    Returns
    -------
    pandas.DataFrame
        float64 ``log_time_s, x_mm, y_mm, z_mm``, strictly increasing time;
        ``attrs["source"] = str(path)``.

    Raises
    ------
    InputError
        Missing file or column (the message lists the columns), bad cells,
        non-increasing times, bad ``unit``.
    """
    if unit not in ("m", "mm"):
        raise InputError(f"{path}: unit: got {unit!r}, expected 'm' or 'mm'")
    if isinstance(position_cols, str) or len(position_cols) != 3:
        raise InputError(f"{path}: position_cols: expected three column names (x, y, z), got {position_cols!r}")
    off = _check_offset("read_tcp_log", time_offset_s)
    df = read_table(path, fmt=fmt)
    if len(df) == 0:
        raise InputError(f"{path}: no data rows after the column-name row (line {df.attrs['header_line']})")
    tcol = _find_column(df, time_col, path, "time")
    cols = [_find_column(df, c, path, f"TCP {a} position") for a, c in zip(AXES, position_cols)]
    t = _parse_times(df, tcol, path, fmt)
    _check_increasing(t, df, tcol, path)
    scale = 1000.0 if unit == "m" else 1.0
    out = pd.DataFrame({"log_time_s": t + off})
    for a, c in zip(AXES, cols):
        out[f"{a}_mm"] = _to_float(df, c, path, fmt, required=True, field=f"TCP {a} position") * scale
    out.attrs["source"] = str(path)
    return out


@dataclass(frozen=True)
class TcpLogSpec:
    """Where and how to read a TCP pose log (see :func:`read_tcp_log`).

    Attributes
    ----------
    path : path-like
    time : str
        Time column (default ``"timestamp"``, RTDE).
    x, y, z : str
        Position columns (default ``actual_TCP_pose_0..2``).
    unit : {"m", "mm"}
        Unit of the positions (RTDE: ``"m"``).
    fmt : LogFormat
    time_offset_s : float
        Added to this log's times to put them on the F/T clock.
    """

    path: str | os.PathLike
    time: str = "timestamp"
    x: str = "actual_TCP_pose_0"
    y: str = "actual_TCP_pose_1"
    z: str = "actual_TCP_pose_2"
    unit: str = "m"
    fmt: LogFormat = LogFormat()
    time_offset_s: float = 0.0

    def read(self) -> pd.DataFrame:
        """The log as :func:`read_tcp_log` returns it."""
        return read_tcp_log(self.path, time_col=self.time, position_cols=(self.x, self.y, self.z),
                            unit=self.unit, fmt=self.fmt, time_offset_s=self.time_offset_s)


@dataclass(frozen=True)
class FtLogSpec:
    """Where and how to read an F/T log (see :func:`calibration.logs.read_ft_log`).

    Attributes
    ----------
    path : path-like
    time : str
        Time column.
    channels : mapping, optional
        Channel (``fx`` ... ``tz``) -> column; others are matched automatically
        (``"Fx [N]"`` -> ``fx``).
    normal : str
        The channel that must be present (``read_ft_log``'s ``normal``).
    fmt : LogFormat
    time_offset_s : float
        Added to this log's times (0: the F/T clock is the reference clock).
    """

    path: str | os.PathLike
    time: str
    channels: Mapping[str, str] | None = None
    normal: str = "fy"
    fmt: LogFormat = LogFormat()
    time_offset_s: float = 0.0

    def read(self) -> pd.DataFrame:
        """The log as :func:`calibration.logs.read_ft_log` returns it (times shifted)."""
        off = _check_offset("FtLogSpec", self.time_offset_s)
        df = read_ft_log(self.path, time_col=self.time, channels=self.channels, normal=self.normal, fmt=self.fmt)
        if off:
            df["log_time_s"] = df["log_time_s"] + off
        return df


@dataclass(frozen=True)
class PressureLogSpec:
    """Where and how to read a valve log (see :func:`calibration.logs.read_pressure_log`).

    Attributes
    ----------
    path : path-like
    time, value : str
        Time and pressure (bar) columns.
    fmt : LogFormat
    time_offset_s : float
        Added to this log's times to put them on the F/T clock.
    """

    path: str | os.PathLike
    time: str
    value: str
    fmt: LogFormat = LogFormat()
    time_offset_s: float = 0.0

    def read(self) -> pd.DataFrame:
        """The log as :func:`calibration.logs.read_pressure_log` returns it (times shifted)."""
        off = _check_offset("PressureLogSpec", self.time_offset_s)
        df = read_pressure_log(self.path, time_col=self.time, value_col=self.value, fmt=self.fmt)
        if off:
            df["log_time_s"] = df["log_time_s"] + off
        return df


def _frame(log, what: str, needed: Mapping[str, str], spec_name: str) -> pd.DataFrame:
    """A validated frame from a DataFrame or a spec (anything with ``read()``)."""
    if isinstance(log, pd.DataFrame):
        df = log
    elif hasattr(log, "read") and callable(log.read):
        df = log.read()
    elif what == "tcp_log" and isinstance(log, (str, os.PathLike)):
        df = read_tcp_log(log)
    else:
        raise InputError(f"{what}: expected a DataFrame or a {spec_name}, got {type(log).__name__}")
    src = _source(df, what)
    for col, desc in {"log_time_s": "time", **needed}.items():
        if col not in df.columns:
            raise InputError(
                f"{src}: no column {col!r} ({desc}); the columns are " + ", ".join(repr(str(c)) for c in df.columns)
            )
    if len(df) < 2:
        raise InputError(f"{src}: {len(df)} rows; a log needs at least 2")
    t = df["log_time_s"].to_numpy(dtype=np.float64)
    if not np.isfinite(t).all() or (np.diff(t) <= 0).any():
        raise InputError(f"{src}: column 'log_time_s': times must be finite and strictly increasing")
    return df


def _tcp_frame(log) -> pd.DataFrame:
    return _frame(log, "tcp_log", {c: f"TCP {c[0]} position" for c in _POS}, "TcpLogSpec")


def _ft_frame(log, channels) -> pd.DataFrame:
    need = {FT_CHANNELS[c]: f"F/T channel {c}" for c in channels}
    return _frame(log, "ft_log", need, "FtLogSpec")


class _Pressure:
    """Pressure at given times: from a log (interpolated) or a constant."""

    def __init__(self, log) -> None:
        self.const: float | None = None
        self.t = self.p = None
        self.source = "pressure_log"
        if log is None:
            self.kind = "none"
            return
        if isinstance(log, (int, float, np.integer, np.floating)) and not isinstance(log, bool):
            _num("pressure", "pressure_bar", log, ge=0)
            self.kind = "const"
            self.const = float(log)
            return
        df = _frame(log, "pressure_log", {"pressure_bar": "pressure"}, "PressureLogSpec")
        self.kind = "log"
        self.source = _source(df, "pressure_log")
        self.t = df["log_time_s"].to_numpy(dtype=np.float64)
        self.p = df["pressure_bar"].to_numpy(dtype=np.float64)

    def at(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        if self.kind == "const":
            return np.full(t.shape, self.const)
        if self.kind == "none":
            return np.full(t.shape, np.nan)
        out = np.interp(t, self.t, self.p)
        dt = np.median(np.diff(self.t)) if len(self.t) > 1 else 0.0
        out[(t < self.t[0] - dt) | (t > self.t[-1] + dt)] = np.nan
        return out

    def mean(self, a: float, b: float) -> float:
        """Mean pressure over [a, b] (samples inside, else interpolated at the middle)."""
        if self.kind != "log":
            return float(self.at(np.array([0.5 * (a + b)]))[0])
        i0, i1 = np.searchsorted(self.t, [a, b + 1e-12])
        if i1 > i0:
            return float(np.mean(self.p[i0:i1]))
        return float(self.at(np.array([0.5 * (a + b)]))[0])


def _read_small_table(path, *, required: Mapping[str, str], numeric: Mapping[str, str] = {},
                      text: Mapping[str, str] = {}, fmt: LogFormat = LogFormat()) -> pd.DataFrame:
    """A small metadata table (run table) via :func:`read_table`: numbers parsed, text kept."""
    df = read_table(path, fmt=fmt)
    if len(df) == 0:
        raise InputError(f"{path}: no rows after the column-name row (line {df.attrs['header_line']})")
    out = pd.DataFrame(index=range(len(df)))
    for col, desc in required.items():
        c = _find_column(df, col, path, desc)
        out[col] = _to_float(df, c, path, fmt, required=True, field=desc)
    for col, desc in numeric.items():
        if col in df.columns:
            out[col] = _to_float(df, _find_column(df, col, path, desc), path, fmt, required=False, field=desc)
    for col, desc in text.items():
        if col in df.columns:
            out[col] = [s for s in df[_find_column(df, col, path, desc)].tolist()]
    out.attrs["source"] = str(path)
    out.attrs["lines"] = df.index.to_numpy()
    return out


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
    df = _read_small_table(path, required={"start_s": "run start", "end_s": "run end", "offset_mm": "offset"},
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
# parameters


@dataclass(frozen=True)
class StiffnessParams:
    """Options of the stiffness analysis (all keyword; units in the names).

    Attributes
    ----------
    still_speed_mm_s : float
        The TCP stands still while its (smoothed) speed is below this, mm/s.
    smooth_s : float
        Savitzky-Golay window for the TCP speed, s.
    min_pause_s : float
        Minimum duration of a pause (still and steady pressure), s.
    settle_s : float
        Skipped at the start of each pause (overshoot, finger settling), s;
        the forces are averaged over the rest (the *settled part*).
    trim_s : float
        Skipped at the end of each pause, s.
    min_samples : int
        F/T samples needed in a settled part; fewer makes the pause unusable.
    min_move_mm, max_move_mm : float
        Displacement along the move's axis that counts as a stiffness move,
        mm; a larger one is a relocation (e.g. to the next offset).
    max_cross_ratio : float
        Largest off-axis displacement of a move as a fraction of its on-axis
        displacement.
    max_move_s : float
        Largest gap between the two pauses of a move, s.
    pressure_tol_bar : float
        The pressure is steady while its range over ``±settle_s`` stays
        within this; pause pressures closer than this form one level, bar.
    pressure_decimals : int
        The pressure level of a group (mean of its pauses) is rounded to this.
    offset_mm : float or None
        A constant offset for the whole log (no detection).
    offset_axis : {"x", "y", "z"}
        Axis along which the offsets are distinct TCP base positions.
    offset_gap_mm : float
        Pause positions along ``offset_axis`` closer than this are one offset.
    offset_origin_mm : float or None
        TCP coordinate along ``offset_axis`` (mm, base frame) of offset 0.
        ``None``: the first offset visited is 0.
    offset_sign : {1, -1}
        ``offset = offset_sign * (position - offset_origin_mm)``.
    offset_decimals : int
        Offsets are rounded to this many decimals, mm.
    base_tol_mm : float
        Pauses within this distance of a group's base position (the median
        pause position of the group) are its base pauses (preload), mm.
    min_preload_N : float
        A group whose preload is below this has no contact (e.g. the 0 bar
        pauses between offsets) and is left out of the table, N.
    normal : str
        F/T channel of the normal (preload) force; preload = its magnitude.
    force_signs : (float, float, float)
        +1 or -1 per axis: F/T axis = sign * robot axis.  The TCP log and the
        F/T sensor are assumed to have parallel axes.
    """

    still_speed_mm_s: float = 0.5
    smooth_s: float = 0.1
    min_pause_s: float = 0.5
    settle_s: float = 0.3
    trim_s: float = 0.05
    min_samples: int = 10
    min_move_mm: float = 0.2
    max_move_mm: float = 5.0
    max_cross_ratio: float = 0.25
    max_move_s: float = 10.0
    pressure_tol_bar: float = 0.05
    pressure_decimals: int = 2
    offset_mm: float | None = None
    offset_axis: str = "z"
    offset_gap_mm: float = 5.0
    offset_origin_mm: float | None = None
    offset_sign: float = 1.0
    offset_decimals: int = 1
    base_tol_mm: float = 0.1
    min_preload_N: float = 0.1
    normal: str = "fy"
    force_signs: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        o = "StiffnessParams"
        for name in ("still_speed_mm_s", "smooth_s", "min_pause_s", "min_move_mm", "max_cross_ratio",
                     "max_move_s", "pressure_tol_bar", "offset_gap_mm", "base_tol_mm", "max_move_mm"):
            _num(o, name, getattr(self, name), gt=0)
        for name in ("settle_s", "trim_s", "min_preload_N"):
            _num(o, name, getattr(self, name), ge=0)
        if self.max_move_mm <= self.min_move_mm:
            raise InputError(f"{o}.max_move_mm: got {self.max_move_mm!r}, expected more than min_move_mm "
                             f"({self.min_move_mm!r})")
        if self.settle_s + self.trim_s >= self.min_pause_s:
            raise InputError(f"{o}.settle_s: settle_s + trim_s ({self.settle_s + self.trim_s:g} s) must be "
                             f"shorter than min_pause_s ({self.min_pause_s:g} s)")
        for name in ("min_samples", "pressure_decimals", "offset_decimals"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < (1 if name == "min_samples" else 0):
                raise InputError(f"{o}.{name}: got {v!r}, expected an integer >= {1 if name == 'min_samples' else 0}")
        _num(o, "offset_mm", self.offset_mm, allow_none=True)
        _num(o, "offset_origin_mm", self.offset_origin_mm, allow_none=True)
        _choice(o, "offset_axis", self.offset_axis, AXES)
        _choice(o, "offset_sign", self.offset_sign, (1, -1))
        _choice(o, "normal", self.normal, tuple(FT_CHANNELS))
        fs = self.force_signs
        if isinstance(fs, (str, bytes)) or len(fs) != 3 or any(s not in (1, -1) for s in fs):
            raise InputError(f"{o}.force_signs: got {fs!r}, expected three values, each 1 or -1")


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
    """

    table: pd.DataFrame
    pauses: pd.DataFrame
    moves: pd.DataFrame = field(repr=False)


# --------------------------------------------------------------------------- #
# pauses


def tcp_velocity(tcp: pd.DataFrame, *, smooth_s: float = 0.1) -> np.ndarray:
    """TCP velocity (mm/s), shape (n, 3): Savitzky-Golay-smoothed positions, differentiated.

    Parameters
    ----------
    tcp : pandas.DataFrame
        ``log_time_s, x_mm, y_mm, z_mm`` (from :func:`read_tcp_log`).
    smooth_s : float
        Smoothing window, s (quadratic Savitzky-Golay; at least 5 samples).
    """
    t = tcp["log_time_s"].to_numpy(dtype=np.float64)
    pos = tcp[list(_POS)].to_numpy(dtype=np.float64)
    n = len(t)
    if n < 3:
        return np.zeros_like(pos)
    dt = float(np.median(np.diff(t)))
    win = max(5, int(round(smooth_s / dt)) | 1)
    if win > n:
        win = n if n % 2 else n - 1
    if win >= 3:
        pos = savgol_filter(pos, win, min(2, win - 1), axis=0, mode="interp")
    return np.gradient(pos, t, axis=0)


def _window_range(values: np.ndarray, half: int) -> np.ndarray:
    """max - min over a centred window of ±half samples (NaN-free input)."""
    size = 2 * half + 1
    return maximum_filter1d(values, size, mode="nearest") - minimum_filter1d(values, size, mode="nearest")


def find_pauses(tcp: pd.DataFrame, ft: pd.DataFrame, *, params: StiffnessParams = StiffnessParams(),
                pressure=None) -> pd.DataFrame:
    """Find the pauses: the TCP stands still and the pressure is steady.

    Parameters
    ----------
    tcp : pandas.DataFrame
        TCP log (``log_time_s, x_mm, y_mm, z_mm``).
    ft : pandas.DataFrame
        F/T log (``log_time_s, fx_N, fy_N, fz_N`` and the ``normal`` channel).
    params : StiffnessParams
    pressure : DataFrame, PressureLogSpec, float or None
        The valve log, a constant pressure (bar), or ``None`` (pressure NaN).

    Returns
    -------
    pandas.DataFrame
        One row per still period of at least ``min_pause_s`` in time order:
        ``pause`` (0-based), ``start_s, end_s`` (the still period),
        ``settle_start_s, settle_end_s`` (the averaging window),
        ``x_mm, y_mm, z_mm`` (mean TCP position), ``fx_N, fy_N, fz_N``
        (mean forces), ``normal_N`` (|mean of the normal channel|),
        ``pressure_bar`` (mean), ``n_ft`` (F/T samples averaged) and
        ``usable`` (enough F/T samples and a known pressure).

    Raises
    ------
    InputError
        ``"no pauses found in <tcp>: the TCP never stands still for 0.5 s ..."``,
        or no pause is covered by the F/T log.
    """
    src = _source(tcp, "tcp_log")
    pfun = pressure if isinstance(pressure, _Pressure) else _Pressure(pressure)
    t = tcp["log_time_s"].to_numpy(dtype=np.float64)
    v = tcp_velocity(tcp, smooth_s=params.smooth_s)
    speed = np.linalg.norm(v, axis=1)
    quiet = speed < params.still_speed_mm_s
    if pfun.kind == "log":
        p_t = pfun.at(t)
        dt = float(np.median(np.diff(t)))
        half = max(1, int(round(params.settle_s / dt)))
        filled = np.where(np.isnan(p_t), -1e9, p_t)  # uncovered times are never steady
        quiet &= _window_range(filled, half) <= params.pressure_tol_bar
    pos = tcp[list(_POS)].to_numpy(dtype=np.float64)
    ft_t = ft["log_time_s"].to_numpy(dtype=np.float64)
    forces = ft[list(_FORCE)].to_numpy(dtype=np.float64)
    normal = ft[FT_CHANNELS[params.normal]].to_numpy(dtype=np.float64)
    rows = []
    for i0, i1 in _runs_of(quiet):
        a, b = t[i0], t[i1 - 1]
        if b - a < params.min_pause_s:
            continue
        sa, sb = a + params.settle_s, b - params.trim_s
        j0, j1 = np.searchsorted(ft_t, [sa, sb + 1e-12])
        k0, k1 = np.searchsorted(t, [sa, sb + 1e-12])
        n_ft = int(j1 - j0)
        f = np.nanmean(forces[j0:j1], axis=0) if n_ft else np.full(3, np.nan)
        fn = abs(float(np.nanmean(normal[j0:j1]))) if n_ft else np.nan
        xyz = pos[k0:k1].mean(axis=0) if k1 > k0 else pos[i0:i1].mean(axis=0)
        p = pfun.mean(sa, sb)
        rows.append({
            "start_s": a, "end_s": b, "settle_start_s": sa, "settle_end_s": sb,
            "x_mm": xyz[0], "y_mm": xyz[1], "z_mm": xyz[2],
            "fx_N": f[0], "fy_N": f[1], "fz_N": f[2], "normal_N": fn,
            "pressure_bar": p, "n_ft": n_ft,
            "usable": bool(n_ft >= params.min_samples and np.isfinite(f).all() and (pfun.kind == "none" or np.isfinite(p))),
        })
    if not rows:
        raise InputError(
            f"no pauses found in {src}: the TCP never stands still for {params.min_pause_s:g} s "
            f"(speed below {params.still_speed_mm_s:g} mm/s"
            + (f" with the pressure steady within {params.pressure_tol_bar:g} bar)" if pfun.kind == "log" else ")")
        )
    df = pd.DataFrame(rows)
    df.insert(0, "pause", np.arange(len(df), dtype=np.int64))
    if not df["usable"].any():
        fsrc = _source(ft, "ft_log")
        if (df["n_ft"] < params.min_samples).all():
            raise InputError(
                f"{fsrc}: no F/T samples in the pauses of {src} (F/T {ft_t[0]:.3f} to {ft_t[-1]:.3f} s, pauses "
                f"{df['start_s'].iloc[0]:.3f} to {df['end_s'].iloc[-1]:.3f} s on the log clock; check time_offset_s)"
            )
        raise InputError(
            f"{pfun.source}: the pressure log does not cover the pauses of {src} "
            f"({df['start_s'].iloc[0]:.3f} to {df['end_s'].iloc[-1]:.3f} s; check time_offset_s)"
        )
    return df


# --------------------------------------------------------------------------- #
# groups and moves


def _assign_groups(pauses: pd.DataFrame, params: StiffnessParams, runs: pd.DataFrame | None,
                   pfun: _Pressure, src: str) -> pd.DataFrame:
    df = pauses.copy()
    mid = 0.5 * (df["settle_start_s"].to_numpy() + df["settle_end_s"].to_numpy())
    offset = np.full(len(df), np.nan)
    level = np.full(len(df), np.nan)
    run_p = None
    if runs is not None:
        rsrc = _source(runs, "runs")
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


def pair_moves(pauses: pd.DataFrame, *, params: StiffnessParams = StiffnessParams()) -> pd.DataFrame:
    """Pair adjacent pauses of one group into single-axis moves; k per move.

    Parameters
    ----------
    pauses : pandas.DataFrame
        From :func:`find_pauses` with a ``group`` column (-1 = not usable).
    params : StiffnessParams

    Returns
    -------
    pandas.DataFrame
        One row per move: ``move``, ``pause_before``, ``pause_after``,
        ``group``, ``offset_mm``, ``pressure_bar`` (the group's level),
        ``axis`` (``"x"``/``"y"``/``"z"``), ``start_s, end_s`` (end of the
        pause before, start of the pause after), ``displacement_mm``
        (Δ position on the axis), ``delta_force_N`` (Δ force on the axis,
        times the axis's force sign) and ``k_N_per_mm`` = their ratio.
    """
    cols = ["move", "pause_before", "pause_after", "group", "offset_mm", "pressure_bar", "axis",
            "start_s", "end_s", "displacement_mm", "delta_force_N", "k_N_per_mm"]
    rows = []
    P = pauses[list(_POS)].to_numpy(dtype=np.float64)
    F = pauses[list(_FORCE)].to_numpy(dtype=np.float64)
    g = pauses["group"].to_numpy()
    for i in range(len(pauses) - 1):
        j = i + 1
        if g[i] < 0 or g[i] != g[j]:
            continue
        if pauses["start_s"].iat[j] - pauses["end_s"].iat[i] > params.max_move_s:
            continue
        d = P[j] - P[i]
        a = int(np.argmax(np.abs(d)))
        if not params.min_move_mm <= abs(d[a]) <= params.max_move_mm:
            continue
        others = np.delete(np.abs(d), a)
        if (others > params.max_cross_ratio * abs(d[a])).any():
            continue
        df_ = params.force_signs[a] * (F[j, a] - F[i, a])
        rows.append([len(rows), int(pauses["pause"].iat[i]), int(pauses["pause"].iat[j]), int(g[i]),
                     float(pauses["offset_mm"].iat[i]), float(pauses["pressure_level_bar"].iat[i]), AXES[a],
                     float(pauses["end_s"].iat[i]), float(pauses["start_s"].iat[j]), float(d[a]), float(df_),
                     float(df_ / d[a])])
    out = pd.DataFrame(rows, columns=cols)
    for c in ("move", "pause_before", "pause_after", "group"):
        out[c] = out[c].astype(np.int64)
    return out


def _spread(x: np.ndarray) -> float:
    return float(np.std(x, ddof=1)) if len(x) >= 2 else float("nan")


def _build_table(pauses: pd.DataFrame, moves: pd.DataFrame, params: StiffnessParams) -> pd.DataFrame:
    rows = []
    for gid in sorted(set(moves["group"].tolist())):
        gp = pauses[pauses["group"] == gid]
        gm = moves[moves["group"] == gid]
        P = gp[list(_POS)].to_numpy(dtype=np.float64)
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
    table = pd.DataFrame(rows, columns=list(FINGER_TABLE_COLUMNS))
    for c in _COUNT_COLUMNS:
        table[c] = table[c].astype(np.int64)
    return table.sort_values(["offset_mm", "pressure_bar"], kind="stable").reset_index(drop=True)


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
        logs that do not overlap in time, bad run table.
    """
    if not isinstance(params, StiffnessParams):
        raise InputError(f"params: expected a StiffnessParams, got {type(params).__name__}")
    tcp = _tcp_frame(tcp_log)
    ft = _ft_frame(ft_log, ("fx", "fy", "fz", params.normal))
    src = _source(tcp, "tcp_log")
    if runs is not None and not isinstance(runs, pd.DataFrame):
        runs = read_stiffness_runs(runs)
    pfun = _Pressure(pressure_log)
    if pfun.kind == "none" and (runs is None or "pressure_bar" not in runs.columns):
        raise InputError("pressure_log: none given and no run table with a 'pressure_bar' column: "
                         "the pressure of the pauses is unknown")
    if pfun.kind == "log" and (pfun.t[-1] < tcp["log_time_s"].iat[0] or pfun.t[0] > tcp["log_time_s"].iat[-1]):
        raise InputError(
            f"{pfun.source}: the pressure log ({pfun.t[0]:.3f} to {pfun.t[-1]:.3f} s) does not overlap the TCP log "
            f"{src} ({tcp['log_time_s'].iat[0]:.3f} to {tcp['log_time_s'].iat[-1]:.3f} s); check time_offset_s"
        )
    pauses = find_pauses(tcp, ft, params=params, pressure=pfun)
    pauses = _assign_groups(pauses, params, runs, pfun, src)
    moves = pair_moves(pauses, params=params)
    if moves.empty:
        raise InputError(
            f"no moves found in {src}: no two consecutive pauses ({len(pauses)} pauses) at one offset and "
            f"pressure differ by {params.min_move_mm:g} to {params.max_move_mm:g} mm along a single axis"
        )
    table = _build_table(pauses, moves, params)
    if table.empty:
        raise InputError(
            f"{_source(ft, 'ft_log')}: no contact: the normal force ({params.normal}) at the base pauses of every "
            f"group with moves is below min_preload_N = {params.min_preload_N:g} N"
        )
    return StiffnessResult(table=table, pauses=pauses, moves=moves)


def measure_stiffness(ft_log, tcp_log, pressure_log=None, *, params: StiffnessParams = StiffnessParams(),
                      runs=None) -> pd.DataFrame:
    """The finger table of one stiffness session (see :func:`analyse_stiffness`).

    Returns
    -------
    pandas.DataFrame
        One row per (offset, pressure) with at least one move, sorted by
        ``offset_mm`` then ``pressure_bar``; columns
        :data:`FINGER_TABLE_COLUMNS` (docs/stiffness.md).
    """
    return analyse_stiffness(ft_log, tcp_log, pressure_log, params=params, runs=runs).table


# --------------------------------------------------------------------------- #
# the finger table file


def write_finger_table(df: pd.DataFrame, path: str | os.PathLike) -> None:
    """Write the finger table CSV atomically (exactly :data:`FINGER_TABLE_COLUMNS`).

    Comma separated, ``.`` decimals, 6 significant digits, empty cells for
    NaN (a spread of one sample, a k with no move), counts as integers.

    Raises
    ------
    InputError
        A missing column, or the file cannot be written.
    """
    missing = [c for c in FINGER_TABLE_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(f"{path}: the table has no column {missing[0]!r}; a finger table needs "
                         + ", ".join(FINGER_TABLE_COLUMNS))
    out = df.loc[:, list(FINGER_TABLE_COLUMNS)].copy()
    for c in _COUNT_COLUMNS:
        out[c] = out[c].astype(np.int64)
    try:
        with atomic_open(path, "w", newline="") as fh:
            out.to_csv(fh, index=False, float_format="%.6g", lineterminator="\n")
    except FileNotFoundError:
        raise InputError(f"{path}: cannot write: the folder does not exist") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror})") from None


def read_finger_table(path: str | os.PathLike, *, fmt: LogFormat = LogFormat()) -> pd.DataFrame:
    """Read and validate a finger table (see docs/stiffness.md).

    Parameters
    ----------
    path : path-like
        The CSV written by :func:`write_finger_table` (any layout
        :func:`calibration.logs.read_table` understands).
    fmt : LogFormat
        File layout (separator auto-detected).

    Returns
    -------
    pandas.DataFrame
        Columns :data:`FINGER_TABLE_COLUMNS` (float64; counts int64), sorted
        by ``offset_mm`` then ``pressure_bar``.  Extra columns after the 14
        are dropped.

    Raises
    ------
    InputError
        The first columns are not the finger table's, a bad cell (line,
        column), a missing offset / pressure / preload, a stiffness missing
        although its count is > 0, a negative count, or a repeated
        (offset, pressure) row.
    """

    df = read_table(path, fmt=fmt)
    cols = [str(c) for c in df.columns]
    for i, want in enumerate(FINGER_TABLE_COLUMNS):
        if i >= len(cols) or cols[i] != want:
            got = f"is {cols[i]!r}" if i < len(cols) else "is missing"
            raise InputError(f"{path}: not a finger table: column {i + 1} {got}, expected {want!r} "
                             f"(the columns must start with {', '.join(FINGER_TABLE_COLUMNS)})")
    out = _read_table_checked(path)[list(FINGER_TABLE_COLUMNS)].reset_index(drop=True)
    for c in _COUNT_COLUMNS:
        v = out[c].to_numpy()
        bad = np.nonzero(np.isnan(v) | (v != np.round(v)))[0]
        if bad.size:
            raise InputError(f"{path}: row {bad[0] + 1}, column {c!r}: {v[bad[0]]!r} is not a count (integer >= 0)")
        out[c] = v.astype(np.int64)
    out.attrs["source"] = str(path)
    return out
