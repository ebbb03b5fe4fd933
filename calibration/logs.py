"""Readers for the lab's pressure-valve and force/torque (F/T) sensor logs.

Lab logs are messy: semicolon or tab separators, decimal commas, junk rows
above the column names, byte-order marks, units in the column names, ISO
timestamps or times in milliseconds.  The functions here read such files
*without modifying them* and return clean, validated :class:`pandas.DataFrame`
objects in the units of ``docs/conventions.md``:

- :func:`read_table` -- the raw table (strings) with cleaned column names;
- :func:`read_pressure_log` -- ``log_time_s``, ``pressure_bar``;
- :func:`read_ft_log` -- ``log_time_s``, ``fx_N`` ... ``tz_Nm``, ``normal_N``;
- :func:`overlap_check` -- does a log cover the video's span?

Every problem with a file is an :class:`~rotrack.errors.InputError` whose
one-line message names the file and the column / line.  The file formats are
described in ``docs/log-formats.md``.

Time on the log clock
---------------------
``log_time_s`` is float seconds on the logs' own clock.  Numeric times are
multiplied by :attr:`LogFormat.time_scale`.  ISO-8601 timestamps become POSIX
seconds (seconds since 1970-01-01T00:00:00 UTC); a timestamp without a zone
(``2026-03-04T10:15:02.125``) is taken as **UTC** -- the conversion never
depends on the computer's time zone.  Both logs and ``[sync] video_start`` of
an experiment must use the same clock.

This module is in the bottom layer: it imports nothing from :mod:`tracker` or
:mod:`analysis`.
"""

from __future__ import annotations

import codecs
import csv
import difflib
import math
import os
import re
from dataclasses import dataclass
from datetime import datetime, timezone
from typing import Mapping

import numpy as np
import pandas as pd

from rotrack.errors import InputError
from rotrack.validate import check_number, one_line, show

__all__ = [
    "LogFormat",
    "FT_CHANNELS",
    "SEP_WHITESPACE",
    "TIME_FORMATS",
    "read_table",
    "read_pressure_log",
    "read_ft_log",
    "read_columns",
    "overlap_check",
    "coverage_warnings",
    "parse_iso_time",
    "clean_column_name",
    "channel_key",
    "find_column",
    "to_float",
    "parse_times",
    "check_increasing",
]

#: Value of :attr:`LogFormat.sep` for "runs of spaces and/or tabs".
SEP_WHITESPACE = "whitespace"

#: Accepted :attr:`LogFormat.time_format` values.
TIME_FORMATS = ("seconds", "iso", "auto")

#: Our F/T channel names and the output column each becomes (unit suffix).
FT_CHANNELS: dict[str, str] = {
    "fx": "fx_N",
    "fy": "fy_N",
    "fz": "fz_N",
    "tx": "tx_Nm",
    "ty": "ty_Nm",
    "tz": "tz_Nm",
}

#: Plausible ranges of logged values (docs/log-formats.md): a value outside is a
#: unit or column mix-up, refused with the line, never carried into the results.
#: Pressure: gauge pressure cannot be below -1 bar (vacuum); 1000 bar is beyond
#: any soft-robotics supply.  Forces and torques: 100 kN / 10 kN m is far beyond
#: any 6-axis F/T sensor.  Times: |t| <= 1e11 s (year ~5000 as POSIX seconds;
#: milliseconds since 1970 without time_scale = 0.001 are refused).
PRESSURE_RANGE_BAR = (-1.0, 1000.0)
FORCE_LIMIT_N = 1e5
TORQUE_LIMIT_NM = 1e4
TIME_LIMIT_S = 1e11

# Separators tried by auto-detection, in order.
_AUTO_SEPS = ("\t", ";", ",")
# Cell texts that mean "no value".
_NA_TEXTS = frozenset({"nan", "na", "n/a", "null", "none", "#n/a"})
# Characters stripped from column names besides whitespace.
_INVISIBLE = ("\ufeff", "\u200b", "\u200e", "\u200f")
# Lines used to auto-detect the separator.
_SNIFF_LINES = 20

_EPOCH = datetime(1970, 1, 1, tzinfo=timezone.utc)
_ISO_RE = re.compile(
    r"(?P<date>\d{4}-\d{2}-\d{2})[T ](?P<hm>\d{2}:\d{2})"
    r"(?::(?P<s>\d{2})(?:[.,](?P<frac>\d+))?)?"
    r"(?P<tz>Z|z|[+-]\d{2}(?::?\d{2})?)?"
)


@dataclass(frozen=True)
class LogFormat:
    """How a log file is laid out.

    Attributes
    ----------
    sep : str or None
        Field separator.  ``None`` (default) auto-detects tab, semicolon,
        comma, then whitespace: the first one that splits the column-name row
        into at least two fields and splits the first data rows into the same
        number of fields.  Otherwise one character (``","``, ``";"``,
        ``"\\t"``, ``"|"`` ...) or ``"whitespace"`` (runs of spaces/tabs).
    decimal : {".", ","}
        Decimal separator of numbers.  With ``","`` a comma separator is
        never auto-detected.
    skip_rows : int
        Physical lines to skip at the top of the file before the column-name
        row (junk header lines).  Blank and comment lines after them, before
        the column-name row, are skipped too.
    comment : str or None
        One character; it and the rest of its line are ignored.  Lines that
        hold only a comment are not data rows.  ``None`` (default): no comments.
    time_format : {"seconds", "iso", "auto"}
        ``"seconds"``: times are numbers (times :attr:`time_scale`).
        ``"iso"``: ISO-8601 timestamps ``YYYY-MM-DD[T| ]HH:MM[:SS[.fff]]``
        with an optional zone (``Z``, ``+01:00``); fraction with ``.`` or
        ``,``; converted to POSIX seconds, no zone = UTC.
        ``"auto"``: ``"seconds"`` if the first time cell is a number, else
        ``"iso"``.
    time_scale : float
        Multiplier turning numeric times into seconds (``0.001`` for ms).
        Must be 1 for ISO timestamps.
    """

    sep: str | None = None
    decimal: str = "."
    skip_rows: int = 0
    comment: str | None = None
    time_format: str = "seconds"
    time_scale: float = 1.0

    def __post_init__(self) -> None:
        sep = self.sep
        if sep is not None and not (
            sep == SEP_WHITESPACE or (isinstance(sep, str) and len(sep) == 1 and sep not in "\"\r\n")
        ):
            raise InputError(
                f"LogFormat.sep: got {sep!r}, expected None (auto), one character "
                f"such as ',' ';' '\\t', or {SEP_WHITESPACE!r}"
            )
        if self.decimal not in (".", ","):
            raise InputError(f"LogFormat.decimal: got {self.decimal!r}, expected '.' or ','")
        if sep == self.decimal:
            raise InputError(f"LogFormat.sep: {sep!r} is also the decimal separator")
        if not isinstance(self.skip_rows, (int, np.integer)):
            raise InputError(f"LogFormat.skip_rows = {show(self.skip_rows)} is invalid: expected an integer >= 0")
        object.__setattr__(self, "skip_rows", check_number("LogFormat.skip_rows", self.skip_rows, integer=True, ge=0))
        c = self.comment
        if c is not None and not (isinstance(c, str) and len(c) == 1 and not c.isspace() and c != '"'):
            raise InputError(f"LogFormat.comment: got {c!r}, expected None or one non-blank character")
        if c is not None and c in (sep, self.decimal):
            raise InputError(f"LogFormat.comment: {c!r} is also the field or decimal separator")
        if self.time_format not in TIME_FORMATS:
            raise InputError(
                f"LogFormat.time_format: got {self.time_format!r}, expected one of "
                + ", ".join(repr(t) for t in TIME_FORMATS)
            )
        ts = check_number("LogFormat.time_scale", self.time_scale, gt=0, le=1e6)
        object.__setattr__(self, "time_scale", float(ts))
        if self.time_format == "iso" and ts != 1:
            raise InputError("LogFormat.time_scale: must be 1 with time_format='iso' (timestamps are already seconds)")


# --------------------------------------------------------------------------- #
# names


def clean_column_name(name: str) -> str:
    """Strip surrounding whitespace and byte-order marks / zero-width marks.

    This is the only cleaning applied to column names: after it a name must
    match exactly (``" Time\\ufeff "`` -> ``"Time"``; ``"Fx [N]"`` stays).
    """
    for ch in _INVISIBLE:
        name = name.replace(ch, "")
    return name.strip()


_BRACKETS_RE = re.compile(r"\[[^\]]*\]|\([^)]*\)|\{[^}]*\}")


def channel_key(name: str) -> str:
    """Name used to match F/T channels: cleaned, units in brackets removed, lower case.

    ``"Fx [N]"``, ``"FX (N)"`` and ``" fx"`` all give ``"fx"``.
    """
    return _BRACKETS_RE.sub("", clean_column_name(name)).strip().lower()


def _quote_list(names) -> str:
    return ", ".join(repr(n) for n in names)


def find_column(df: pd.DataFrame, name: str, path, field: str) -> str:
    """Exact column lookup; an InputError listing the columns otherwise."""
    dups = df.attrs.get("duplicate_columns", ())
    if name in dups:
        raise InputError(f"{path}: column {name!r} ({field}) appears more than once in the column-name row")
    if name in df.columns:
        return name
    cols = [str(c) for c in df.columns]
    hint = ""
    loose = [c for c in cols if channel_key(c) == channel_key(name)]
    if not loose:
        loose = difflib.get_close_matches(name, cols, n=1)
    if loose:
        hint = f"; did you mean {loose[0]!r}?"
    raise InputError(f"{path}: no column {name!r} ({field}); the columns are {_quote_list(cols)}{hint}")


# --------------------------------------------------------------------------- #
# raw table


def _decode(raw: bytes, path) -> str:
    if raw.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        try:
            return raw.decode("utf-16")
        except UnicodeDecodeError as exc:
            raise InputError(f"{path}: not valid UTF-16 text ({exc.reason} at byte {exc.start})") from None
    if b"\x00" in raw[:4096]:
        raise InputError(f"{path}: binary file (NUL bytes), expected a text log")
    for enc in ("utf-8-sig", "cp1252"):
        try:
            return raw.decode(enc)
        except UnicodeDecodeError:
            pass
    return raw.decode("latin-1")


def _uncomment(line: str, comment: str | None) -> str:
    if comment is not None:
        i = line.find(comment)
        if i >= 0:
            return line[:i]
    return line


def _splitter(sep: str | None):
    """A function list[str] -> list[list[str]] (fields stripped)."""
    if sep is None:
        return lambda lines: [[ln.strip()] for ln in lines]
    if sep == SEP_WHITESPACE:
        return lambda lines: [ln.split() for ln in lines]

    def split(lines):
        reader = csv.reader(lines, delimiter=sep, quotechar='"')
        rows = []
        for row in reader:
            if reader.line_num != len(rows) + 1:  # a quote opened a field that ran over the end of its line
                raise _OpenQuote(len(rows))
            rows.append([f.strip() for f in row])
        return rows

    return split


class _OpenQuote(Exception):
    """A ``"`` opens a quoted field that does not close on its line (index of the line in the split input)."""

    def __init__(self, index: int) -> None:
        super().__init__(index)
        self.index = index


def _detect_sep(header: str, sample: list[str], decimal: str) -> str | None:
    cands = [s for s in _AUTO_SEPS if s != decimal] + [SEP_WHITESPACE]
    counts = {}
    for s in cands:
        lines = [header] + sample
        try:
            rows = _splitter(s)(lines)
        except _OpenQuote as exc:  # judge on the lines before the stray quote (reported when read)
            rows = _splitter(s)(lines[: exc.index]) if exc.index else [[]]
        counts[s] = [len(r) for r in rows]
    for s in cands:
        n = counts[s][0]
        if n >= 2 and all(k == n for k in counts[s][1:]):
            return s
    for s in cands:
        if counts[s][0] >= 2:
            return s
    return None


def _check_path(path) -> None:
    if not os.path.exists(path):
        raise InputError(f"{path}: file not found")
    if os.path.isdir(path):
        raise InputError(f"{path}: is a folder, expected a log file")


def read_table(path: str | os.PathLike, *, fmt: LogFormat = LogFormat()) -> pd.DataFrame:
    """Read a delimited text log as strings, with cleaned column names.

    No value conversion is done: every cell is the field's text with
    surrounding whitespace removed (``""`` for a missing field).

    Parameters
    ----------
    path : path-like
        The log file; only read.  UTF-8 (with or without BOM), UTF-16 with
        BOM, or Windows-1252 / Latin-1 text.
    fmt : LogFormat
        Separator, decimal, junk rows, comment character (time options are
        not used here).

    Returns
    -------
    pandas.DataFrame
        One string column per field of the column-name row, names cleaned by
        :func:`clean_column_name`; empty names become ``"Unnamed: i"``
        (0-based position) and repeated names ``"name.1"``, ``"name.2"``...
        (looking such a name up in the readers is an error).  Empty trailing
        fields of the column-name row are dropped.  The index, named
        ``"line"``, is the 1-based line number of each row in the file.
        Comment-only lines are not rows; blank lines between data rows are
        rows of ``""``; blank lines at the end are dropped.
        ``attrs``: ``source`` (``str(path)``), ``header_line`` (1-based),
        ``sep`` (the separator used, ``None`` for a single column) and
        ``duplicate_columns``.

    Raises
    ------
    InputError
        Missing file, empty file (nothing but blank/comment lines after
        ``skip_rows``), or a row with more non-empty fields than there are
        column names.
    """
    _check_path(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    if not raw.strip():
        raise InputError(f"{path}: empty file")
    text = _decode(raw, path)
    lines = re.split(r"\r\n|\r|\n", text)

    header_i = None
    for i in range(fmt.skip_rows, len(lines)):
        if clean_column_name(_uncomment(lines[i], fmt.comment)):
            header_i = i
            break
    if header_i is None:
        extra = f" after skip_rows={fmt.skip_rows} lines" if fmt.skip_rows else ""
        raise InputError(f"{path}: empty file (no column-name row{extra})")
    header_text = _uncomment(lines[header_i], fmt.comment)

    data_lines: list[str] = []
    data_nums: list[int] = []
    for i in range(header_i + 1, len(lines)):
        ln = lines[i]
        un = _uncomment(ln, fmt.comment)
        if fmt.comment is not None and un != ln and not un.strip():
            continue  # comment-only line
        data_lines.append(un)
        data_nums.append(i + 1)

    sep = fmt.sep
    if sep is None:
        sample = [ln for ln in data_lines if ln.strip()][:_SNIFF_LINES]
        sep = _detect_sep(header_text, sample, fmt.decimal)
    split = _splitter(sep)
    open_quote = (
        "a '\"' opens a quoted field that is not closed on that line (a stray quote in a cell?)"
    )
    try:
        names = [clean_column_name(n) for n in split([header_text])[0]]
    except _OpenQuote:
        raise InputError(f"{path}: line {header_i + 1}: {open_quote}") from None
    try:
        rows = split(data_lines)
    except csv.Error as exc:
        raise InputError(f"{path}: cannot split the lines into fields ({one_line(str(exc))})") from None
    except _OpenQuote as exc:
        raise InputError(f"{path}: line {data_nums[exc.index]}: {open_quote}") from None

    # drop trailing blank rows (lines that are empty or only separators)
    while rows and not any(rows[-1]):
        rows.pop()
        data_nums.pop()
    while names and not names[-1]:
        names.pop()
    if not names:
        raise InputError(f"{path}: line {header_i + 1}: column-name row has no names")

    final: list[str] = []
    seen: dict[str, int] = {}
    dups: set[str] = set()
    for j, n in enumerate(names):
        if not n:
            n = f"Unnamed: {j}"
        if n in seen:
            dups.add(n)
            seen[n] += 1
            n = f"{n}.{seen[n] - 1}"
        else:
            seen[n] = 1
        final.append(n)

    ncol = len(final)
    for k, row in enumerate(rows):
        if len(row) > ncol:
            if any(row[ncol:]):
                raise InputError(
                    f"{path}: line {data_nums[k]}: {len(row)} fields but the column-name row "
                    f"(line {header_i + 1}) has {ncol}"
                    + (" (separator auto-detected; set sep?)" if fmt.sep is None else "")
                )
            del row[ncol:]
        elif len(row) < ncol:
            row.extend([""] * (ncol - len(row)))

    if rows:
        columns = list(zip(*rows))
    else:
        columns = [()] * ncol
    df = pd.DataFrame(
        {n: pd.Series(list(col), dtype=object) for n, col in zip(final, columns)},
    )
    df.index = pd.Index(data_nums, name="line", dtype=np.int64)
    df.attrs["source"] = str(path)
    df.attrs["header_line"] = header_i + 1
    df.attrs["sep"] = sep
    df.attrs["duplicate_columns"] = tuple(sorted(dups))
    return df


# --------------------------------------------------------------------------- #
# values


def _number_re(decimal: str) -> str:
    d = re.escape(decimal)
    return rf"[+-]?(?:\d+(?:{d}\d*)?|{d}\d+)(?:[eE][+-]?\d+)?"


def _missing_mask(text: pd.Series) -> np.ndarray:
    return (text.eq("") | text.str.lower().isin(_NA_TEXTS)).to_numpy(dtype=bool)


def _missing_what(cell: str) -> str:
    return "missing value (empty)" if cell == "" else f"missing value ({cell!r})"


def to_float(df: pd.DataFrame, col: str, path, fmt: LogFormat, *, required: bool, field: str) -> np.ndarray:
    """Column ``col`` of a :func:`read_table` frame as float64 (missing cells NaN unless ``required``).

    Raises :class:`InputError` naming ``path``, the line and the column (and
    ``field``, what the column holds) for a missing required cell, a cell
    that is not a number in ``fmt.decimal`` notation, or an infinite one.
    """
    # Fast path: numpy parses the whole column; anything unusual (a parse
    # error, NaN/inf, '_' digit groups, the other decimal mark) falls through
    # to the cell-by-cell validation below, which finds and reports it.
    joined = "\n".join(df[col].tolist())
    other = "," if fmt.decimal == "." else "."
    if "_" not in joined and other not in joined:
        if fmt.decimal == ",":
            joined = joined.replace(",", ".")
        try:
            values = np.array(joined.split("\n"), dtype=np.float64)
        except ValueError:
            values = None
        if values is not None and np.isfinite(values).all():
            return values
    text = df[col].astype(object)
    missing = _missing_mask(text)
    lines = df.index.to_numpy()
    if required and missing.any():
        i = int(np.argmax(missing))
        raise InputError(f"{path}: line {lines[i]}: {_missing_what(text.iloc[i])} in column {col!r} ({field})")
    ok = text.str.fullmatch(_number_re(fmt.decimal)).to_numpy(dtype=bool) | missing
    if not ok.all():
        i = int(np.argmin(ok))
        bad = text.iloc[i]
        hint = ""
        other = "," if fmt.decimal == "." else "."
        if re.fullmatch(_number_re(other), bad):
            hint = f" (the decimal separator is {fmt.decimal!r}; set decimal = {other!r}?)"
        raise InputError(f"{path}: line {lines[i]}, column {col!r}: {bad!r} is not a number{hint}")
    norm = text.where(~missing, "nan")
    if fmt.decimal == ",":
        norm = norm.str.replace(",", ".", regex=False)
    values = norm.to_numpy(dtype=object).astype(np.float64)
    inf = np.isinf(values)
    if inf.any():
        i = int(np.argmax(inf))
        raise InputError(f"{path}: line {lines[i]}, column {col!r}: {text.iloc[i]!r} is not a finite number")
    return values


def parse_iso_time(text: str) -> float:
    """POSIX seconds (UTC) of an ISO-8601 timestamp; no zone means UTC.

    Accepts ``YYYY-MM-DD[T| ]HH:MM[:SS[(.|,)fraction]][Z|±HH[:MM]]``, e.g.
    ``2026-03-04T10:15:02.125``, ``2026-03-04 10:15:02,125``,
    ``2026-03-04T10:15:02Z``, ``2026-03-04T11:15:02+01:00``.  Fractions
    beyond microseconds are truncated.

    Raises
    ------
    ValueError
        If ``text`` is not such a timestamp (callers add the file and line).
    """
    m = _ISO_RE.fullmatch(text.strip())
    if m is None:
        raise ValueError(f"not an ISO-8601 date and time: {text!r}")
    s = f"{m['date']}T{m['hm']}:{m['s'] or '00'}"
    if m["frac"]:
        s += "." + (m["frac"] + "000000")[:6]
    tz = m["tz"]
    if tz:
        if tz in ("Z", "z"):
            tz = "+00:00"
        elif len(tz) == 3:
            tz += ":00"
        elif ":" not in tz:
            tz = f"{tz[:3]}:{tz[3:]}"
        s += tz
    dt = datetime.fromisoformat(s)  # ValueError for e.g. month 13
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=timezone.utc)
    return (dt - _EPOCH).total_seconds()


def parse_times(df: pd.DataFrame, col: str, path, fmt: LogFormat) -> np.ndarray:
    """Time column ``col`` of a :func:`read_table` frame in seconds (``fmt.time_format`` / ``time_scale``)."""
    text = df[col].astype(object)
    missing = _missing_mask(text)
    lines = df.index.to_numpy()
    if missing.any():
        i = int(np.argmax(missing))
        raise InputError(f"{path}: line {lines[i]}: {_missing_what(text.iloc[i])} in column {col!r} (time)")
    kind = fmt.time_format
    if kind == "auto":
        # a number in either decimal notation means seconds (a wrong decimal
        # separator is then reported as such, not as a bad timestamp)
        first = text.iloc[0]
        numeric = re.fullmatch(_number_re("."), first) or re.fullmatch(_number_re(","), first)
        kind = "seconds" if numeric else "iso"
    if kind == "seconds":
        return to_float(df, col, path, fmt, required=True, field="time") * float(fmt.time_scale)
    if fmt.time_scale != 1:
        raise InputError(
            f"{path}: column {col!r}: time_scale applies to numeric times only, but the times are ISO timestamps"
        )
    out = np.empty(len(text), dtype=np.float64)
    for i, s in enumerate(text.tolist()):
        try:
            out[i] = parse_iso_time(s)
        except ValueError:
            raise InputError(
                f"{path}: line {lines[i]}, column {col!r}: cannot parse {s!r} as an ISO-8601 timestamp "
                "(expected e.g. 2026-03-04T10:15:02.125)"
            ) from None
    return out


def _check_range(values: np.ndarray, df: pd.DataFrame, col: str, path, lo: float, hi: float, unit: str,
                 hint: str = "") -> None:
    """Refuse the first value outside ``[lo, hi]`` (NaN = missing is allowed), naming line, column and value."""
    with np.errstate(invalid="ignore"):
        bad = (values < lo) | (values > hi)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(
            f"{path}: line {df.index[i]}, column {col!r}: {show(df[col].iloc[i])} is outside the plausible "
            f"range {lo:g} to {hi:g} {unit}{hint}"
        )


def _check_times(t: np.ndarray, df: pd.DataFrame, col: str, path, fmt: LogFormat) -> None:
    hint = "" if fmt.time_scale != 1 else "; milliseconds? set time_scale = 0.001"
    _check_range(t, df, col, path, -TIME_LIMIT_S, TIME_LIMIT_S, "s", hint)


def check_increasing(t: np.ndarray, df: pd.DataFrame, col: str, path) -> None:
    """:class:`InputError` naming the line unless the times ``t`` (of column ``col``) strictly increase."""
    if len(t) < 2:
        return
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        i = int(bad[0]) + 1
        lines = df.index.to_numpy()
        text = df[col]
        what = "duplicate timestamp" if t[i] == t[i - 1] else "timestamps not increasing"
        raise InputError(
            f"{path}: line {lines[i]}, column {col!r}: {what}: {text.iloc[i]!r} comes after "
            f"{text.iloc[i - 1]!r} on line {lines[i - 1]}; times must be strictly increasing"
        )


def _load(path, fmt: LogFormat) -> pd.DataFrame:
    df = read_table(path, fmt=fmt)
    if len(df) == 0:
        raise InputError(f"{path}: no data rows after the column-name row (line {df.attrs['header_line']})")
    return df


def read_pressure_log(
    path: str | os.PathLike,
    *,
    time_col: str,
    value_col: str,
    fmt: LogFormat = LogFormat(),
) -> pd.DataFrame:
    """Read a pressure-valve log.

    Parameters
    ----------
    path : path-like
        The log file (only read).
    time_col : str
        Column with the time on the log clock (see :class:`LogFormat` for
        seconds / ISO / scale).  Matched exactly after :func:`clean_column_name`.
    value_col : str
        Column with the pressure in bar.  Matched exactly.
    fmt : LogFormat
        File layout.

    Returns
    -------
    pandas.DataFrame
        New frame, RangeIndex, float64 columns ``log_time_s`` (s on the log
        clock; POSIX seconds UTC for ISO times) and ``pressure_bar``, sorted
        by strictly increasing ``log_time_s``; ``attrs["source"] = str(path)``.

    Raises
    ------
    InputError
        Missing/empty file, missing column (the message lists the columns
        that exist), a non-numeric cell (line, column, text), an empty or NaN
        cell (line), duplicate or decreasing times (the line and both times),
        an unparsable ISO timestamp.
    """
    df = _load(path, fmt)
    tcol = find_column(df, time_col, path, "time")
    vcol = find_column(df, value_col, path, "pressure value")
    t = parse_times(df, tcol, path, fmt)
    p = to_float(df, vcol, path, fmt, required=True, field="pressure value")
    _check_times(t, df, tcol, path, fmt)
    _check_range(p, df, vcol, path, *PRESSURE_RANGE_BAR, "bar")
    check_increasing(t, df, tcol, path)
    out = pd.DataFrame({"log_time_s": t, "pressure_bar": p})
    out.attrs["source"] = str(path)
    return out


def read_ft_log(
    path: str | os.PathLike,
    *,
    time_col: str,
    channels: Mapping[str, str] | None = None,
    normal: str = "fy",
    fmt: LogFormat = LogFormat(),
) -> pd.DataFrame:
    """Read a 6-axis force/torque sensor log (forces in N, torques in N·m).

    Parameters
    ----------
    path : path-like
        The log file (only read).
    time_col : str
        Column with the time on the log clock; matched exactly.
    channels : mapping, optional
        Our channel name (``fx fy fz tx ty tz``) -> column name, matched
        exactly.  Channels not in the mapping are looked for automatically:
        the column whose :func:`channel_key` equals the channel name
        (``"Fx [N]"``, ``"FX"``, ``"fx"`` -> ``fx``); a channel with no such
        column is left out.
    normal : str
        The channel whose magnitude is the normal force the sensor reads
        (``normal_N``; equal to the preload f_p only while θ = 0).  It must
        be present.
    fmt : LogFormat
        File layout.

    Returns
    -------
    pandas.DataFrame
        New frame, RangeIndex, float64 columns ``log_time_s``, then those of
        ``fx_N fy_N fz_N tx_Nm ty_Nm tz_Nm`` that are present, then
        ``normal_N = |normal|``; sorted by strictly increasing
        ``log_time_s``.  Empty/NaN cells are errors in the time and normal
        columns and NaN in the other channels.  ``attrs["source"] =
        str(path)``, ``attrs["channels"]`` = {channel: column used}.

    Raises
    ------
    InputError
        As :func:`read_pressure_log`; also an unknown channel name, an
        unknown ``normal``, two columns matching one channel, or no column
        for the normal channel.
    """
    if normal not in FT_CHANNELS:
        close = difflib.get_close_matches(str(normal), list(FT_CHANNELS), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise InputError(f"{path}: normal: unknown channel {normal!r}, expected one of {_quote_list(FT_CHANNELS)}{hint}")
    channels = dict(channels or {})
    for key in channels:
        if key not in FT_CHANNELS:
            close = difflib.get_close_matches(str(key), list(FT_CHANNELS), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise InputError(f"{path}: channels: unknown channel {key!r}, expected {_quote_list(FT_CHANNELS)}{hint}")
    df = _load(path, fmt)
    tcol = find_column(df, time_col, path, "time")
    used: dict[str, str] = {}
    for ch in FT_CHANNELS:
        if ch in channels:
            used[ch] = find_column(df, channels[ch], path, f"channel {ch}")
    taken = set(used.values()) | {tcol}
    dups = set(df.attrs.get("duplicate_columns", ()))
    for ch in FT_CHANNELS:
        if ch in used:
            continue
        hits = [c for c in df.columns if c not in taken and channel_key(c) == ch]
        if len(hits) > 1:
            raise InputError(
                f"{path}: columns {_quote_list(hits)} all match channel {ch}; "
                f"name the column in channels ({ch} = \"...\")"
            )
        if hits and hits[0] in dups:
            raise InputError(
                f"{path}: column {hits[0]!r} (channel {ch}) appears more than once in the column-name row"
            )
        if hits:
            used[ch] = hits[0]
    if normal not in used:
        raise InputError(
            f"{path}: no column for the normal channel {normal!r} (looked for a name like "
            f"'{normal.capitalize()} [N]', any case); the columns are {_quote_list(df.columns)}"
        )
    t = parse_times(df, tcol, path, fmt)
    data: dict[str, np.ndarray] = {"log_time_s": t}
    for ch, col in used.items():
        data[FT_CHANNELS[ch]] = to_float(
            df, col, path, fmt, required=(ch == normal), field=f"channel {ch}"
        )
        limit, unit = (FORCE_LIMIT_N, "N") if ch.startswith("f") else (TORQUE_LIMIT_NM, "N m")
        _check_range(data[FT_CHANNELS[ch]], df, col, path, -limit, limit, unit)
    _check_times(t, df, tcol, path, fmt)
    check_increasing(t, df, tcol, path)
    ordered = {"log_time_s": data["log_time_s"]}
    for ch, out_name in FT_CHANNELS.items():
        if out_name in data:
            ordered[out_name] = data[out_name]
    ordered["normal_N"] = np.abs(data[FT_CHANNELS[normal]])
    out = pd.DataFrame(ordered)
    out.attrs["source"] = str(path)
    out.attrs["channels"] = dict(used)
    return out


def read_columns(
    path: str | os.PathLike,
    columns: "list[str] | tuple[str, ...]",
    *,
    fmt: LogFormat = LogFormat(),
) -> pd.DataFrame:
    """Read named numeric columns of any delimited text table (e.g. known plane points) with the log readers' checks.

    Returns
    -------
    pandas.DataFrame
        float64 columns ``columns`` (names as given), one row per data row;
        ``attrs["source"] = str(path)``.

    Raises
    ------
    InputError
        As :func:`read_pressure_log`: missing file or column (the message
        lists the columns), a cell that is not a finite number, an empty
        cell, a stray quote, a binary file; each naming the line.
    """
    df = _load(path, fmt)
    out = {}
    for c in columns:
        col = find_column(df, c, path, c)
        out[c] = to_float(df, col, path, fmt, required=True, field=c)
    res = pd.DataFrame(out)
    res.attrs["source"] = str(path)
    return res


# --------------------------------------------------------------------------- #
# coverage


def overlap_check(log_df: pd.DataFrame, t0_s: float, t1_s: float, *, name: str) -> tuple[float, float]:
    """Check that a log's time range overlaps the video's span on the log clock.

    Parameters
    ----------
    log_df : pandas.DataFrame
        A frame from :func:`read_pressure_log` or :func:`read_ft_log`
        (column ``log_time_s``).
    t0_s, t1_s : float
        Log-clock times of the first and last video frame
        (``video_start + time_s``), s; ``t0_s <= t1_s``.
    name : str
        What to call the log in the message (e.g. the file name or
        ``"[pressure] pressure.csv"``).

    Returns
    -------
    (float, float)
        The overlapping interval ``(max(start), min(end))`` in s; it may be
        shorter than the video (partial coverage is not an error).

    Raises
    ------
    InputError
        If the log is empty or its closed range ``[first, last]`` does not
        intersect ``[t0_s, t1_s]``; the message gives both ranges.
    ValueError
        If ``t0_s > t1_s`` (a programming error).
    """
    if t0_s > t1_s:
        raise ValueError(f"overlap_check: t0_s={t0_s} > t1_s={t1_s}")
    t = np.asarray(log_df["log_time_s"], dtype=np.float64)
    if t.size == 0:
        raise InputError(f"{name}: the log has no rows, it cannot cover the video ({t0_s:.3f} to {t1_s:.3f} s)")
    lo, hi = float(np.nanmin(t)), float(np.nanmax(t))
    a, b = max(lo, t0_s), min(hi, t1_s)
    if a > b:
        raise InputError(
            f"{name}: log covers {lo:.3f} to {hi:.3f} s on the log clock but the video spans "
            f"{t0_s:.3f} to {t1_s:.3f} s; no overlap (check [sync] video_start and the log's time column)"
        )
    return a, b


#: A log with fewer samples than this inside the video's span is implausibly sparse.
MIN_SAMPLES_IN_VIDEO = 3
#: A log giving values to fewer than this fraction of the frames is warned about.
MIN_FRAME_COVERAGE = 0.9


def coverage_warnings(
    log_df: pd.DataFrame,
    frame_log_times_s: np.ndarray,
    covered: np.ndarray | None = None,
    *,
    name: str,
) -> list[str]:
    """One-line warnings when a log cannot describe the video well (never an error: the run goes on).

    Parameters
    ----------
    log_df : pandas.DataFrame
        A log from :func:`read_pressure_log` / :func:`read_ft_log` (``log_time_s``).
    frame_log_times_s : (n_frames,) array
        The frames' times on the log clock (``video_start + time_s``), s.
    covered : (n_frames,) bool array, optional
        Which frames got a value from this log (e.g. ``synced["preload_N"]``
        finite); default: the frames inside the log's time range.
    name : str
        What to call the log (``"[force] ft.csv"``).

    Returns
    -------
    list of str
        - *implausible spacing*: fewer than :data:`MIN_SAMPLES_IN_VIDEO`
          samples inside the video's span although the log has more: every
          frame would take its value from the same few samples (times in ms
          without ``time_scale = 0.001`` do this);
        - *coverage*: fewer than :data:`MIN_FRAME_COVERAGE` (90 %) of the
          frames got a value.
    """
    t = np.asarray(log_df["log_time_s"], dtype=np.float64)
    ft = np.asarray(frame_log_times_s, dtype=np.float64)
    ft = ft[np.isfinite(ft)]
    out: list[str] = []
    if t.size == 0 or ft.size < 2:
        return out
    t0, t1 = float(ft.min()), float(ft.max())
    span = t1 - t0
    if span > 0 and t.size >= MIN_SAMPLES_IN_VIDEO:
        inside = int(np.count_nonzero((t >= t0) & (t <= t1)))
        if inside < MIN_SAMPLES_IN_VIDEO:
            dt = float(np.median(np.diff(t))) if t.size > 1 else math.nan
            hint = ""
            if math.isfinite(dt) and dt > span / MIN_SAMPLES_IN_VIDEO and 1e-4 <= dt * 1e-3 <= 1.0:
                hint = "; are its times in milliseconds? set time_scale = 0.001"
            out.append(
                f"{name}: only {inside} sample(s) within the video's {span:.3g} s on the log clock "
                f"(median sample spacing {dt:.3g} s): every frame takes its value from the same few samples{hint}"
            )
    if covered is None:
        covered = (ft >= float(t.min())) & (ft <= float(t.max()))
    covered = np.asarray(covered, dtype=bool)
    if covered.size:
        frac = float(np.count_nonzero(covered)) / covered.size
        if frac < MIN_FRAME_COVERAGE:
            out.append(
                f"{name}: gives values to only {100 * frac:.0f} % of the video's frames "
                f"({int(np.count_nonzero(covered))} of {covered.size}; log {float(t.min()):.3f} to "
                f"{float(t.max()):.3f} s, video {t0:.3f} to {t1:.3f} s on the log clock): check [sync] video_start"
            )
    return out
