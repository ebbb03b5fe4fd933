"""Calibration sessions on the robot: where the F/T, TCP and valve logs are and how to read them.

The stiffness (:mod:`rotrack.calibration.stiffness`), friction
(:mod:`rotrack.calibration.friction`) and max-pull
(:mod:`rotrack.calibration.pull`) procedures all record the same logs: the
F/T sensor (125 Hz), the robot's TCP pose (e.g. a UR RTDE export) and the
valve pressure.  This module holds what they share:

- the spec objects :class:`FtLogSpec`, :class:`TcpLogSpec`,
  :class:`PressureLogSpec` (path + column mapping + layout + clock offset)
  and :func:`read_tcp_log`;
- :func:`log_frame` / :func:`tcp_frame` / :func:`ft_frame`: a validated log
  frame from a DataFrame or a spec; :class:`PressureSource`: the pressure at
  any time, from a valve log or a constant;
- :func:`read_small_table` / :func:`write_small_table`: small tables (run
  tables, the finger, friction and pull tables) read with numbers parsed and
  text kept, written as CSV atomically;
- small array helpers: :func:`cluster_1d`, :func:`true_runs`,
  :func:`tcp_velocity`; :func:`check_choice`.

Clock: all logs are taken to be on **one clock** (the F/T log's).  A log on
another clock is shifted by its spec's ``time_offset_s`` (added to its
times) before anything is compared.

Units as in ``docs/conventions.md``: positions in mm (the UR's metres are
converted on reading), forces in N, pressure in bar, times in s.  Formats in
``docs/stiffness.md`` (inputs) and ``docs/log-formats.md``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import pandas as pd
from scipy.signal import savgol_filter

from rotrack.calibration.logs import (
    FT_CHANNELS,
    LogFormat,
    check_increasing,
    find_column,
    parse_times,
    read_ft_log,
    read_pressure_log,
    read_table,
    to_float,
)
from rotrack.errors import InputError
from rotrack.fileio import atomic_open
from rotrack.validate import check_number, show

__all__ = [
    "AXES",
    "POSITION_COLUMNS",
    "FORCE_COLUMNS",
    "TcpLogSpec",
    "FtLogSpec",
    "PressureLogSpec",
    "PressureSource",
    "read_tcp_log",
    "log_frame",
    "tcp_frame",
    "ft_frame",
    "source_of",
    "read_small_table",
    "write_small_table",
    "cluster_1d",
    "true_runs",
    "tcp_velocity",
    "check_choice",
]

#: Robot / sensor axes, in order.
AXES = ("x", "y", "z")
#: TCP position columns of a TCP frame, in axis order (mm).
POSITION_COLUMNS = ("x_mm", "y_mm", "z_mm")
#: Force columns of an F/T frame, in axis order (N).
FORCE_COLUMNS = ("fx_N", "fy_N", "fz_N")


# --------------------------------------------------------------------------- #
# small checks and helpers


def check_choice(name: str, value: Any, choices) -> Any:
    """``value`` if it is one of ``choices``, else a one-line :class:`InputError` naming ``name``.

    >>> check_choice("StiffnessParams.offset_axis", "z", AXES)
    'z'
    """
    if isinstance(value, bool) or value not in tuple(choices):
        raise InputError(f"{name} = {show(value)} is invalid: expected one of "
                         + ", ".join(show(c) for c in choices))
    return value


def source_of(df: pd.DataFrame, fallback: str) -> str:
    """The file a frame came from (``attrs["source"]``), or ``fallback``."""
    return str(df.attrs.get("source", fallback))


def true_runs(mask) -> list[tuple[int, int]]:
    """(start, stop) index pairs (stop exclusive) of the True runs of a 1-D boolean ``mask``.

    >>> true_runs([False, True, True, False, True])
    [(1, 3), (4, 5)]
    """
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    d = np.diff(m.astype(np.int8))
    starts = np.nonzero(d == 1)[0]
    stops = np.nonzero(d == -1)[0]
    return list(zip(starts.tolist(), stops.tolist()))


def cluster_1d(values, gap: float) -> np.ndarray:
    """Label 1-D values: sorted neighbours closer than ``gap`` share a cluster.

    Parameters
    ----------
    values : array-like of float, shape (n,)
        NaN values get the label -1.
    gap : float
        A jump larger than this between sorted neighbours starts a new cluster.

    Returns
    -------
    numpy.ndarray of int, shape (n,)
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


def tcp_velocity(tcp: pd.DataFrame, *, smooth_s: float = 0.1) -> np.ndarray:
    """TCP velocity (mm/s), shape (n, 3): Savitzky-Golay-smoothed positions, differentiated.

    Parameters
    ----------
    tcp : pandas.DataFrame
        ``log_time_s, x_mm, y_mm, z_mm`` (from :func:`read_tcp_log`), n rows.
    smooth_s : float
        Smoothing window, s (quadratic Savitzky-Golay; at least 5 samples).
    """
    t = tcp["log_time_s"].to_numpy(dtype=np.float64)
    pos = tcp[list(POSITION_COLUMNS)].to_numpy(dtype=np.float64)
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


# --------------------------------------------------------------------------- #
# reading the logs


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
        The log file (only read), any layout :func:`rotrack.calibration.logs.read_table`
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
    off = check_number("read_tcp_log.time_offset_s", time_offset_s, unit="s")
    df = read_table(path, fmt=fmt)
    if len(df) == 0:
        raise InputError(f"{path}: no data rows after the column-name row (line {df.attrs['header_line']})")
    tcol = find_column(df, time_col, path, "time")
    cols = [find_column(df, c, path, f"TCP {a} position") for a, c in zip(AXES, position_cols)]
    t = parse_times(df, tcol, path, fmt)
    check_increasing(t, df, tcol, path)
    scale = 1000.0 if unit == "m" else 1.0
    out = pd.DataFrame({"log_time_s": t + off})
    for a, c in zip(AXES, cols):
        out[f"{a}_mm"] = to_float(df, c, path, fmt, required=True, field=f"TCP {a} position") * scale
    out.attrs["source"] = str(path)
    return out


def _check_spec(spec, name: str) -> None:
    """Construction checks every log spec shares: a path, a LogFormat, a numeric clock offset."""
    if not isinstance(spec.path, (str, os.PathLike)):
        raise InputError(f"{name}.path = {show(spec.path)} is invalid: expected a file path")
    if not isinstance(spec.fmt, LogFormat):
        raise InputError(f"{name}.fmt: expected a LogFormat, got {type(spec.fmt).__name__}")
    check_number(f"{name}.time_offset_s", spec.time_offset_s, unit="s")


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

    def __post_init__(self) -> None:
        _check_spec(self, "TcpLogSpec")
        check_choice("TcpLogSpec.unit", self.unit, ("m", "mm"))

    def read(self) -> pd.DataFrame:
        """The log as :func:`read_tcp_log` returns it."""
        return read_tcp_log(self.path, time_col=self.time, position_cols=(self.x, self.y, self.z),
                            unit=self.unit, fmt=self.fmt, time_offset_s=self.time_offset_s)


def _shifted(df: pd.DataFrame, off: float) -> pd.DataFrame:
    """``df`` with ``off`` (s, already checked) added to its ``log_time_s``."""
    if off:
        df["log_time_s"] = df["log_time_s"] + off
    return df


@dataclass(frozen=True)
class FtLogSpec:
    """Where and how to read an F/T log (see :func:`rotrack.calibration.logs.read_ft_log`).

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

    def __post_init__(self) -> None:
        _check_spec(self, "FtLogSpec")

    def read(self) -> pd.DataFrame:
        """The log as :func:`rotrack.calibration.logs.read_ft_log` returns it (times shifted)."""
        off = check_number("FtLogSpec.time_offset_s", self.time_offset_s, unit="s")
        df = read_ft_log(self.path, time_col=self.time, channels=self.channels, normal=self.normal, fmt=self.fmt)
        return _shifted(df, off)


@dataclass(frozen=True)
class PressureLogSpec:
    """Where and how to read a valve log (see :func:`rotrack.calibration.logs.read_pressure_log`).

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

    def __post_init__(self) -> None:
        _check_spec(self, "PressureLogSpec")

    def read(self) -> pd.DataFrame:
        """The log as :func:`rotrack.calibration.logs.read_pressure_log` returns it (times shifted)."""
        off = check_number("PressureLogSpec.time_offset_s", self.time_offset_s, unit="s")
        df = read_pressure_log(self.path, time_col=self.time, value_col=self.value, fmt=self.fmt)
        return _shifted(df, off)


def log_frame(log, what: str, needed: Mapping[str, str], spec_name: str) -> pd.DataFrame:
    """A validated log frame from a DataFrame or a spec (anything with ``read()``).

    Parameters
    ----------
    log : DataFrame, spec or (for ``what="tcp_log"``) a path
        The log; a path is read with :func:`read_tcp_log`'s RTDE defaults.
    what : str
        The argument's name, for messages (``"ft_log"``).
    needed : mapping
        Column -> what it holds; ``log_time_s`` (time) is always needed.
    spec_name : str
        The spec class a user would pass, for messages.

    Returns
    -------
    pandas.DataFrame
        The frame (not copied): the needed columns present, at least 2 rows,
        finite strictly increasing ``log_time_s``.

    Raises
    ------
    InputError
        A missing column (listing the existing ones), fewer than 2 rows,
        bad times, a wrong type.
    """
    if isinstance(log, pd.DataFrame):
        df = log
    elif hasattr(log, "read") and callable(log.read):
        df = log.read()
    elif what == "tcp_log" and isinstance(log, (str, os.PathLike)):
        df = read_tcp_log(log)
    else:
        raise InputError(f"{what}: expected a DataFrame or a {spec_name}, got {type(log).__name__}")
    src = source_of(df, what)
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


def tcp_frame(log) -> pd.DataFrame:
    """A validated TCP frame (``log_time_s, x_mm, y_mm, z_mm``) from a frame, a :class:`TcpLogSpec` or a path."""
    return log_frame(log, "tcp_log", {c: f"TCP {c[0]} position" for c in POSITION_COLUMNS}, "TcpLogSpec")


def ft_frame(log, channels) -> pd.DataFrame:
    """A validated F/T frame holding ``channels`` (``"fx"`` ...) from a frame or an :class:`FtLogSpec`."""
    need = {FT_CHANNELS[c]: f"F/T channel {c}" for c in channels}
    return log_frame(log, "ft_log", need, "FtLogSpec")


class PressureSource:
    """The valve pressure at any time: from a log (interpolated) or a constant.

    Parameters
    ----------
    log : DataFrame, PressureLogSpec, float or None
        A valve log (``log_time_s, pressure_bar``), a constant pressure in bar
        (>= 0), or None (unknown: NaN everywhere).

    Attributes
    ----------
    kind : {"log", "const", "none"}
    source : str
        The log's file (for messages).
    t, p : numpy.ndarray or None
        The log's times (s) and pressures (bar).
    const : float or None
    """

    def __init__(self, log) -> None:
        self.const: float | None = None
        self.t = self.p = None
        self.source = "pressure_log"
        if log is None:
            self.kind = "none"
            return
        if isinstance(log, (int, float, np.integer, np.floating)) and not isinstance(log, bool):
            self.kind = "const"
            self.const = float(check_number("pressure_log", log, ge=0, unit="bar"))
            return
        df = log_frame(log, "pressure_log", {"pressure_bar": "pressure"}, "PressureLogSpec")
        self.kind = "log"
        self.source = source_of(df, "pressure_log")
        self.t = df["log_time_s"].to_numpy(dtype=np.float64)
        self.p = df["pressure_bar"].to_numpy(dtype=np.float64)

    def at(self, t) -> np.ndarray:
        """Pressure (bar) at times ``t`` (s, any shape); NaN outside the log (beyond one sample spacing)."""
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
        """Mean pressure over [a, b] s (samples inside, else interpolated at the middle), bar."""
        if self.kind != "log":
            return float(self.at(np.array([0.5 * (a + b)]))[0])
        i0, i1 = np.searchsorted(self.t, [a, b + 1e-12])
        if i1 > i0:
            return float(np.mean(self.p[i0:i1]))
        return float(self.at(np.array([0.5 * (a + b)]))[0])


def read_small_table(path, *, required: Mapping[str, str], numeric: Mapping[str, str] = {},
                     text: Mapping[str, str] = {}, fmt: LogFormat = LogFormat()) -> pd.DataFrame:
    """A small metadata table (run table, summary) via :func:`read_table`: numbers parsed, text kept.

    Parameters
    ----------
    path : path-like
    required : mapping
        Column -> what it holds: must exist, every cell a finite number.
    numeric : mapping
        Optional number columns (empty cells NaN).
    text : mapping
        Optional text columns (kept as read, stripped).
    fmt : LogFormat

    Returns
    -------
    pandas.DataFrame
        The columns found, 0-based index; ``attrs``: ``source`` (the path),
        ``lines`` (1-based file line of each row).

    Raises
    ------
    InputError
        No rows, a missing required column (listing the columns), a bad cell
        (line and column).
    """
    df = read_table(path, fmt=fmt)
    if len(df) == 0:
        raise InputError(f"{path}: no rows after the column-name row (line {df.attrs['header_line']})")
    out = pd.DataFrame(index=range(len(df)))
    for col, desc in required.items():
        c = find_column(df, col, path, desc)
        out[col] = to_float(df, c, path, fmt, required=True, field=desc)
    for col, desc in numeric.items():
        if col in df.columns:
            out[col] = to_float(df, find_column(df, col, path, desc), path, fmt, required=False, field=desc)
    for col, desc in text.items():
        if col in df.columns:
            out[col] = [s for s in df[find_column(df, col, path, desc)].tolist()]
    out.attrs["source"] = str(path)
    out.attrs["lines"] = df.index.to_numpy()
    return out


def write_small_table(df: pd.DataFrame, path: str | os.PathLike, *, comment: str | None = None) -> None:
    """Write a small table as CSV, atomically (the file is complete or absent).

    Comma separated, ``.`` decimals, 6 significant digits, empty cells for
    NaN, ``\\n`` line ends, no index.

    Parameters
    ----------
    df : pandas.DataFrame
        Written as is (select and order the columns before).
    path : path-like
        Its folder must exist.
    comment : str, optional
        One line written first as ``# comment``.

    Raises
    ------
    InputError
        The folder does not exist or the file cannot be written (one line
        naming ``path``).
    """
    try:
        with atomic_open(path, "w", newline="") as fh:
            if comment is not None:
                fh.write(f"# {comment}\n")
            df.to_csv(fh, index=False, float_format="%.6g", lineterminator="\n")
    except FileNotFoundError:
        raise InputError(f"{path}: cannot write: the folder does not exist") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror})") from None
