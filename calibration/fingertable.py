"""The finger table file: one CSV row per (offset, pressure) with a finger's preload and stiffness.

Written by :func:`write_finger_table` (from :func:`rotrack.calibration.stiffness.measure_stiffness`)
and read -- written by rotrack or made by hand -- by the one reader
:func:`read_finger_table`, which everything that uses a finger table calls
(the model's finger curves in :mod:`rotrack.calibration.fingers`, the
manifest's ``[model] finger_table``, ``rotrack optimize``, the stiffness
figure).  Format: ``docs/finger-table.md`` (read side) and
``docs/stiffness.md`` (what the writer puts in each column).

Units follow ``docs/conventions.md`` (mm, bar, N, N/mm).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pandas as pd

from rotrack.calibration.logs import LogFormat, read_table
from rotrack.calibration.sessions import write_small_table
from rotrack.errors import InputError
from rotrack.validate import fmt_g

__all__ = [
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "FINGER_TABLE_COLUMNS",
    "COUNT_COLUMNS",
    "read_finger_table",
    "write_finger_table",
]

#: Columns every finger table has, in this order, first.
REQUIRED_COLUMNS = (
    "offset_mm",
    "pressure_bar",
    "preload_N",
    "k_x_N_per_mm",
    "k_y_N_per_mm",
    "k_z_N_per_mm",
)
#: Columns a table may have after the required ones (empty cells allowed).
OPTIONAL_COLUMNS = (
    "preload_spread_N",
    "k_x_spread_N_per_mm",
    "k_y_spread_N_per_mm",
    "k_z_spread_N_per_mm",
    "n_pauses",
    "n_x",
    "n_y",
    "n_z",
)
#: The columns :func:`write_finger_table` writes, in this order.
FINGER_TABLE_COLUMNS = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
#: The count columns (whole numbers >= 0).
COUNT_COLUMNS = ("n_pauses", "n_x", "n_y", "n_z")

_STIFFNESS = ("k_x_N_per_mm", "k_y_N_per_mm", "k_z_N_per_mm")
_NON_NEGATIVE = _STIFFNESS + OPTIONAL_COLUMNS
_NA_TEXTS = frozenset({"", "nan", "na", "n/a", "null", "none"})


def _number(cell: str) -> float | None:
    """Float of a cell, NaN for a missing one, None when it is not a number."""
    if cell.strip().lower() in _NA_TEXTS:
        return math.nan
    if "_" in cell:  # float() would accept digit groups such as 1_000
        return None
    try:
        x = float(cell)
    except ValueError:
        return None
    return x


def read_finger_table(path: str | os.PathLike) -> pd.DataFrame:
    """Read and validate a finger calibration table (CSV).

    Parameters
    ----------
    path : path-like
        The table written by :func:`write_finger_table` or by hand:
        comma-separated, a column-name row, one row per (offset, pressure).
        Lines starting with ``#`` are comments.  Columns:
        :data:`REQUIRED_COLUMNS`, then optionally :data:`OPTIONAL_COLUMNS`;
        any further column is kept as text.  ``offset_mm``, ``pressure_bar``
        and ``preload_N`` cells must be finite numbers; the other cells may
        be empty (NaN) -- a stiffness is empty when the session had no move
        along that axis (but not when its count ``n_x``/``n_y``/``n_z`` is
        > 0).  :meth:`rotrack.calibration.fingers.FingerCurve.from_table`
        refuses an empty stiffness only where the chosen axis needs it.

    Returns
    -------
    pandas.DataFrame
        The required and present optional columns as float64 (counts too:
        they may be empty in a hand-made table; other columns as read), rows
        sorted by ``offset_mm`` then ``pressure_bar``, index ``line`` =
        1-based line number of the row in the file.  ``attrs["source"]`` is
        ``str(path)``.

    Raises
    ------
    InputError
        One line naming the file: unreadable or empty file; missing
        required columns (listing the columns the file has); a cell that is
        not a number (line and column); a missing offset, pressure or
        preload; a non-finite value; a stiffness missing although its count
        is > 0; a count that is not a whole number; no data rows; two rows
        with the same (offset, pressure); a negative stiffness, spread or
        count.
    """
    raw = read_table(path, fmt=LogFormat(sep=",", comment="#"))
    # blank lines between rows come back as rows of "": not data
    raw = raw[(raw != "").any(axis=1)] if len(raw.columns) else raw
    missing = [c for c in REQUIRED_COLUMNS if c not in raw.columns]
    if missing:
        have = ", ".join(repr(c) for c in raw.columns) or "none"
        raise InputError(
            f"{path}: missing column(s) {', '.join(repr(c) for c in missing)} of the finger table; "
            f"the file has: {have}"
        )
    dups = [c for c in raw.attrs.get("duplicate_columns", ()) if c in FINGER_TABLE_COLUMNS]
    if dups:
        raise InputError(f"{path}: column {dups[0]!r} appears more than once")
    if len(raw) == 0:
        raise InputError(f"{path}: no data rows (a finger table needs at least one (offset, pressure) row)")

    out = raw.copy()
    lines = raw.index.to_numpy()
    for col in FINGER_TABLE_COLUMNS:
        if col not in raw.columns:
            continue
        # a stiffness may be empty: the session had no move along that axis
        required = col in REQUIRED_COLUMNS and col not in _STIFFNESS
        values = np.empty(len(raw))
        for i, cell in enumerate(raw[col].tolist()):
            x = _number(cell)
            if x is None:
                raise InputError(f"{path}: line {lines[i]}, column {col!r}: {cell!r} is not a number")
            if required and math.isnan(x):
                what = "empty" if cell.strip() == "" else repr(cell)
                raise InputError(f"{path}: line {lines[i]}, column {col!r}: missing value ({what})")
            if math.isinf(x):
                raise InputError(f"{path}: line {lines[i]}, column {col!r}: {cell!r} is not a finite number")
            if col in _NON_NEGATIVE and x < 0:
                kind = "stiffness" if col in _STIFFNESS else "value"
                raise InputError(
                    f"{path}: line {lines[i]}, column {col!r}: negative {kind} {cell} (expected >= 0)"
                )
            if col in COUNT_COLUMNS and not (math.isnan(x) or x.is_integer()):  # NaN: an unknown count
                raise InputError(f"{path}: line {lines[i]}, column {col!r}: {cell} is not a count (a whole number >= 0)")
            values[i] = x
        out[col] = values

    for a in ("x", "y", "z"):
        k, n = f"k_{a}_N_per_mm", f"n_{a}"
        if n in out.columns:
            bad = np.flatnonzero(np.isnan(out[k].to_numpy(dtype=float)) & (out[n].to_numpy(dtype=float) > 0))
            if bad.size:
                raise InputError(f"{path}: line {lines[bad[0]]}, column {k!r}: missing value although {n} > 0")
    key = out[["offset_mm", "pressure_bar"]]
    dup = key.duplicated(keep=False).to_numpy()
    if dup.any():
        first = int(np.argmax(dup))
        o, p = key.iloc[first]
        same = lines[dup & (key["offset_mm"].to_numpy() == o) & (key["pressure_bar"].to_numpy() == p)]
        raise InputError(
            f"{path}: lines {', '.join(str(n) for n in same)}: duplicate (offset_mm, pressure_bar) = "
            f"({fmt_g(o, 6)}, {fmt_g(p, 6)}); each (offset, pressure) must appear once"
        )
    out = out.sort_values(["offset_mm", "pressure_bar"], kind="stable")
    out.attrs = {"source": str(path)}
    return out


def write_finger_table(df: pd.DataFrame, path: str | os.PathLike) -> None:
    """Write the finger table CSV atomically (exactly :data:`FINGER_TABLE_COLUMNS`).

    Comma separated, ``.`` decimals, 6 significant digits, empty cells for
    NaN (a spread of one sample, a k with no move), counts as integers.

    Parameters
    ----------
    df : pandas.DataFrame
        One row per (offset, pressure) with at least the
        :data:`FINGER_TABLE_COLUMNS` (further columns are not written).
    path : path-like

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
    for c in COUNT_COLUMNS:
        out[c] = out[c].astype(np.int64)
    write_small_table(out, path)
