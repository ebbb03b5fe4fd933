"""The friction tables: what ``rotrack calibrate friction`` writes, and μ looked up by grip condition.

:func:`rotrack.calibration.friction.measure_friction` gives two frames, both
written by :func:`write_friction_table`:

- the **runs** (:data:`RUN_COLUMNS`, one row per slide, ``friction_runs.csv``);
- the **summary** (:data:`SUMMARY_COLUMNS`, one row per parameter set =
  (surface, contact area, offset axis, offset, pressure level), with the
  mean, min and max of μ, the stick stiffness k_y and f_n over the repeats;
  ``friction.csv``).

The summary is what the rest of rotrack uses by name (the manifest's
``[model] friction_table = "friction.csv"``, ``rotrack optimize``):
:func:`read_friction_table` reads and checks it (written by rotrack or made
by hand), :func:`friction_for` picks the row of one grip condition and gives
a :class:`FrictionValue` (μ mean/min/max and the stick stiffness), or one
line saying why no single row fits.  Format: ``docs/friction.md``.

Units as in ``docs/conventions.md``: bar, mm, cm², N, N/mm; μ has none.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from rotrack.calibration.logs import LogFormat
from rotrack.calibration.sessions import AXES, read_small_table, source_of, write_small_table
from rotrack.errors import InputError
from rotrack.validate import check_number, fmt_g, show

__all__ = [
    "METADATA_COLUMNS",
    "RUN_COLUMNS",
    "SUMMARY_COLUMNS",
    "KEY_COLUMNS",
    "write_friction_table",
    "read_friction_table",
    "FrictionValue",
    "friction_for",
]

#: Run-table metadata columns (all optional besides ``run``) and their kinds.
METADATA_COLUMNS = {
    "pressure_bar": "number",
    "contact_area_cm2": "number",
    "offset_axis": "text",
    "offset_mm": "number",
    "surface": "text",
}

#: Columns of the per-run frame returned by :func:`rotrack.calibration.friction.measure_friction`.
RUN_COLUMNS = (
    "run", "start_s", "end_s", "travel_mm", "speed_mm_per_s",
    "pressure_bar", "pressure_level_bar", "contact_area_cm2", "offset_axis", "offset_mm", "surface",
    "normal_N", "k_y_N_per_mm", "mu", "mu_std", "break_mm", "stick_end_mm", "slide_start_mm",
    "n_stick", "n_slide",
)

#: Columns of the summary (one row per parameter set).
SUMMARY_COLUMNS = (
    "surface", "contact_area_cm2", "offset_axis", "offset_mm", "pressure_bar", "n_runs",
    "mu", "mu_min", "mu_max",
    "k_y_N_per_mm", "k_y_min_N_per_mm", "k_y_max_N_per_mm",
    "normal_N", "normal_min_N", "normal_max_N",
)

#: The summary columns that name a parameter set (the grip condition), in sort order.
KEY_COLUMNS = ("surface", "contact_area_cm2", "offset_axis", "offset_mm", "pressure_bar")
_TEXT_KEYS = ("surface", "offset_axis")
#: Numbers closer than this are the same key value (contact area, offset).
_KEY_ATOL = 1e-6


def write_friction_table(df: pd.DataFrame, path: str | os.PathLike) -> None:
    """Write a friction runs or summary frame as CSV, atomically.

    Comma separated, ``.`` decimals, 6 significant digits, empty cells for
    NaN / unknown metadata.

    Raises
    ------
    InputError
        The frame is neither a runs nor a summary frame, or the file cannot
        be written.
    """
    cols = list(df.columns)
    if cols[: len(RUN_COLUMNS)] != list(RUN_COLUMNS) and cols[: len(SUMMARY_COLUMNS)] != list(SUMMARY_COLUMNS):
        raise InputError(f"{path}: not a friction table: the columns must be those of measure_friction's runs "
                         f"({RUN_COLUMNS[0]}, {RUN_COLUMNS[1]}, ...) or summary ({SUMMARY_COLUMNS[0]}, ...)")
    write_small_table(df, path)


# --------------------------------------------------------------------------- #
# reading the summary


def read_friction_table(path: str | os.PathLike) -> pd.DataFrame:
    """Read and check a friction summary (``rotrack calibrate friction --out``, or made by hand).

    Parameters
    ----------
    path : path-like
        CSV, comma separated, a column-name row, ``#`` comments.  Only
        ``mu`` is required; the other :data:`SUMMARY_COLUMNS` are optional
        (missing key columns are unknown: empty text / NaN; ``mu_min`` and
        ``mu_max`` default to ``mu``, ``k_y_min_N_per_mm``/``k_y_max_N_per_mm``
        to ``k_y_N_per_mm``, ``n_runs`` to 1).  Other columns are ignored.

    Returns
    -------
    pandas.DataFrame
        Exactly :data:`SUMMARY_COLUMNS` in that order, in file order;
        ``surface``/``offset_axis`` as text (``""`` = unknown), ``n_runs``
        int64, the rest float64.  ``attrs``: ``source`` (the path), ``lines``
        (file line of each row).

    Raises
    ------
    InputError
        One line naming the file: no ``mu`` column (listing the columns), the
        per-run table instead of the summary, a cell that is not a number
        (line and column), ``mu`` < 0, ``mu_min <= mu <= mu_max`` broken,
        ``n_runs`` not a whole number >= 1, a negative pressure or contact
        area, an ``offset_axis`` other than x, y, z or empty, two rows for
        one parameter set.
    """
    fmt = LogFormat(sep=",", comment="#")
    numbers = [c for c in SUMMARY_COLUMNS if c not in _TEXT_KEYS and c != "mu"]
    df = read_small_table(path, required={"mu": "friction coefficient"}, numeric={c: c for c in numbers},
                          text={c: c for c in _TEXT_KEYS + ("run",)}, fmt=fmt)
    if "run" in df.columns and "n_runs" not in df.columns:
        raise InputError(f"{path}: this is the per-run friction table (column 'run'); give the summary "
                         "(the file `rotrack calibrate friction --out` names, one row per parameter set)")
    lines = df.attrs["lines"]
    src = str(path)
    for c in _TEXT_KEYS:
        df[c] = [str(v).strip() for v in df[c]] if c in df.columns else ""
    for c in numbers:
        if c not in df.columns:
            df[c] = np.nan
    for lo, hi, mean in (("mu_min", "mu_max", "mu"), ("k_y_min_N_per_mm", "k_y_max_N_per_mm", "k_y_N_per_mm")):
        for c in (lo, hi):
            df[c] = df[c].fillna(df[mean])
    df["n_runs"] = df["n_runs"].fillna(1.0)

    def bad(mask, col: str, want: str) -> None:
        i = np.flatnonzero(mask)
        if i.size:
            raise InputError(f"{src}: line {lines[i[0]]}, column {col!r}: {show(df[col].iat[i[0]])} is invalid: "
                             f"expected {want}")

    mu = df["mu"].to_numpy(dtype=float)
    bad(mu < 0, "mu", "a friction coefficient >= 0")
    bad(~(df["mu_min"].to_numpy(float) <= mu), "mu_min", "at most mu (mu_min <= mu <= mu_max)")
    bad(~(df["mu_max"].to_numpy(float) >= mu), "mu_max", "at least mu (mu_min <= mu <= mu_max)")
    n = df["n_runs"].to_numpy(dtype=float)
    bad((n < 1) | (n != np.round(n)), "n_runs", "a whole number >= 1")
    bad(df["pressure_bar"].to_numpy(float) < 0, "pressure_bar", "a pressure >= 0 (bar) or empty")
    bad(df["contact_area_cm2"].to_numpy(float) <= 0, "contact_area_cm2", "an area > 0 (cm²) or empty")
    bad(~df["offset_axis"].isin(("", *AXES)).to_numpy(), "offset_axis", "'x', 'y', 'z' or empty")
    df["n_runs"] = n.astype(np.int64)
    out = df.loc[:, list(SUMMARY_COLUMNS)].copy()
    keys = _key_frame(out)
    dup = keys.duplicated(keep=False).to_numpy()
    if dup.any():
        i0 = int(np.flatnonzero(dup)[0])
        same = np.flatnonzero((keys == keys.iloc[i0]).all(axis=1).to_numpy())
        raise InputError(f"{src}: lines {', '.join(str(lines[i]) for i in same)}: the same parameter set "
                         f"({_describe_keys(out.iloc[i0])}) appears more than once; one row per "
                         "(surface, contact area, offset axis, offset, pressure)")
    out.attrs = {"source": src, "lines": np.asarray(lines)}
    return out


def _key_frame(df: pd.DataFrame) -> pd.DataFrame:
    """The key columns with NaN replaced (so that unknown == unknown) and numbers rounded to _KEY_ATOL."""
    k = df.loc[:, list(KEY_COLUMNS)].copy()
    for c in KEY_COLUMNS:
        if c not in _TEXT_KEYS:
            k[c] = np.round(k[c].to_numpy(dtype=float) / _KEY_ATOL).astype(object)
            k.loc[df[c].isna().to_numpy(), c] = "nan"
    return k.reset_index(drop=True)


def _describe_keys(row: pd.Series) -> str:
    parts = []
    for c in KEY_COLUMNS:
        v = row[c]
        if c in _TEXT_KEYS:
            if v:
                parts.append(f"{c} = {v!r}")
        elif np.isfinite(v):
            parts.append(f"{c} = {fmt_g(v, 6)}")
    return ", ".join(parts) or "no known conditions"


# --------------------------------------------------------------------------- #
# looking up one condition


@dataclass(frozen=True)
class FrictionValue:
    """μ and the stick stiffness of one grip condition, from a friction summary.

    Attributes
    ----------
    mu, mu_min, mu_max : float
        Mean, min and max of μ over the condition's repeats.
    k_y_N_per_mm, k_y_min_N_per_mm, k_y_max_N_per_mm : float
        Stick stiffness (slope of f_t over the robot's displacement before
        sliding), mean/min/max, N/mm; NaN when the table has none.
    n_runs : int
        Repeats behind the values (the smaller of the two rows' when
        interpolated).
    surface, offset_axis : str
        The row's values (``""`` = unknown).
    contact_area_cm2, offset_mm, pressure_bar : float
        The row's values (NaN = unknown); ``pressure_bar`` is the pressure
        asked for when interpolated.
    source : str
        The table's file.
    lines : tuple of int
        File line(s) of the row(s) used (two when interpolated).
    interpolated : bool
        True when the values are interpolated linearly in pressure between
        two rows.
    """

    mu: float
    mu_min: float
    mu_max: float
    k_y_N_per_mm: float
    k_y_min_N_per_mm: float
    k_y_max_N_per_mm: float
    n_runs: int
    surface: str
    contact_area_cm2: float
    offset_axis: str
    offset_mm: float
    pressure_bar: float
    source: str
    lines: tuple[int, ...]
    interpolated: bool = False

    def describe(self) -> str:
        """One line, e.g. ``"mu = 0.62 (0.6..0.64, 3 runs) from friction.csv line 4 (surface = 'high', pressure_bar = 0.8)"``."""
        row = pd.Series({c: getattr(self, c) for c in KEY_COLUMNS})
        where = "lines " + " and ".join(map(str, self.lines)) + ", interpolated" if self.interpolated \
            else f"line {self.lines[0]}"
        return (f"mu = {fmt_g(self.mu)} ({fmt_g(self.mu_min)}..{fmt_g(self.mu_max)}, {self.n_runs} runs) "
                f"from {self.source} {where} ({_describe_keys(row)})")


_VALUES = ("mu", "mu_min", "mu_max", "k_y_N_per_mm", "k_y_min_N_per_mm", "k_y_max_N_per_mm")


def _value(src: str, rows: pd.DataFrame, lines, *, pressure_bar: float | None = None) -> FrictionValue:
    """A FrictionValue from one row, or interpolated at ``pressure_bar`` between two rows."""
    first = rows.iloc[0]
    keys = {c: first[c] for c in KEY_COLUMNS}
    if len(rows) == 1:
        vals = {c: float(first[c]) for c in _VALUES}
        n, interp = int(first["n_runs"]), False
    else:
        lo, hi = rows.iloc[0], rows.iloc[1]
        w = (pressure_bar - lo["pressure_bar"]) / (hi["pressure_bar"] - lo["pressure_bar"])
        vals = {c: float((1 - w) * lo[c] + w * hi[c]) for c in _VALUES}
        n, interp = int(min(lo["n_runs"], hi["n_runs"])), True
        keys["pressure_bar"] = float(pressure_bar)
    return FrictionValue(**vals, n_runs=n, surface=str(keys["surface"]), offset_axis=str(keys["offset_axis"]),
                         contact_area_cm2=float(keys["contact_area_cm2"]), offset_mm=float(keys["offset_mm"]),
                         pressure_bar=float(keys["pressure_bar"]), source=src,
                         lines=tuple(int(x) for x in lines), interpolated=interp)


def _values_text(rows: pd.DataFrame, col: str) -> str:
    v = rows[col]
    if col in _TEXT_KEYS:
        u = [repr(x) for x in sorted({x for x in v if x})]
        return ", ".join(u + (["unknown"] if any(not x for x in v) else []))
    x = v.to_numpy(dtype=float)
    u = [fmt_g(y, 6) for y in np.unique(x[np.isfinite(x)])]
    return ", ".join(u + (["unknown"] if not np.isfinite(x).all() else []))


def friction_for(table, *, surface: str | None = None, pressure_bar: float | None = None,
                 contact_area_cm2: float | None = None, offset_axis: str | None = None,
                 offset_mm: float | None = None, pressure_tol_bar: float = 0.05,
                 interpolate: bool = False) -> FrictionValue:
    """μ (mean, min, max) and the stick stiffness of one grip condition.

    Each condition given selects rows; ``None`` leaves that column free.
    Exactly one row must remain (or, with ``interpolate``, one parameter set
    whose pressures bracket ``pressure_bar``).

    Parameters
    ----------
    table : pandas.DataFrame or path-like
        A friction summary (:func:`read_friction_table`; a path is read).
    surface : str, optional
        Contact surface, matched exactly (surrounding blanks ignored).
    pressure_bar : float, optional
        Pressure, bar: the row whose pressure is within ``pressure_tol_bar``
        (the nearest if several).
    contact_area_cm2, offset_mm : float, optional
        Matched to 1e-6.
    offset_axis : {"x", "y", "z"}, optional
    pressure_tol_bar : float
        Largest difference between ``pressure_bar`` and a row's pressure,
        bar (default 0.05, the friction analysis's pressure clustering).
    interpolate : bool
        When no row is within the tolerance, interpolate linearly in pressure
        between the two rows of the matching parameter set that bracket
        ``pressure_bar`` (never extrapolated).

    Returns
    -------
    FrictionValue

    Raises
    ------
    InputError
        One line naming the table: no row matches (the message lists the
        values the table has), the condition's column is empty in every row
        (unknown in the table), several rows match (naming the column that
        tells them apart), a pressure outside the table when interpolating,
        a bad argument.
    """
    df = table if isinstance(table, pd.DataFrame) else read_friction_table(table)
    src = source_of(df, "friction table")
    missing = [c for c in SUMMARY_COLUMNS if c not in df.columns]
    if missing:
        raise InputError(f"{src}: no column {missing[0]!r}; a friction summary has " + ", ".join(SUMMARY_COLUMNS))
    lines = np.asarray(df.attrs.get("lines", np.arange(1, len(df) + 1)))
    tol = check_number("pressure_tol_bar", pressure_tol_bar, ge=0, unit="bar")
    asked: dict[str, Any] = {}
    if surface is not None:
        if not isinstance(surface, str):
            raise InputError(f"surface = {show(surface)} is invalid: expected a text")
        asked["surface"] = surface.strip()
    if offset_axis is not None:
        if offset_axis not in AXES:
            raise InputError(f"offset_axis = {show(offset_axis)} is invalid: expected one of 'x', 'y', 'z'")
        asked["offset_axis"] = offset_axis
    if contact_area_cm2 is not None:
        asked["contact_area_cm2"] = check_number("contact_area_cm2", contact_area_cm2, gt=0, unit="cm²")
    if offset_mm is not None:
        asked["offset_mm"] = check_number("offset_mm", offset_mm, unit="mm")
    if pressure_bar is not None:
        pressure_bar = float(check_number("pressure_bar", pressure_bar, ge=0, unit="bar"))

    rows = df.reset_index(drop=True)
    keep = np.ones(len(rows), dtype=bool)
    said = []
    for col, want in asked.items():
        said.append(f"{col} = {show(want)}" if col in _TEXT_KEYS else f"{col} = {fmt_g(want, 6)}")
        if col in _TEXT_KEYS:
            known = rows[col].astype(str).str.strip() != ""
            hit = (rows[col].astype(str).str.strip() == want).to_numpy()
        else:
            v = rows[col].to_numpy(dtype=float)
            known = pd.Series(np.isfinite(v))
            hit = np.isclose(v, want, rtol=0, atol=_KEY_ATOL)
        if not known.any():
            raise InputError(f"{src}: cannot select {said[-1]}: column {col!r} is empty in every row "
                             "(the friction runs had no such metadata; see the run table in docs/friction.md)")
        if not (keep & hit).any():
            have = _values_text(rows[keep], col) or "none known"
            raise InputError(f"{src}: no row with {', '.join(said)}; the table has {col} {have}"
                             + (f" where {', '.join(said[:-1])}" if len(said) > 1 else ""))
        keep &= hit
    cond = ", ".join(said)
    cand = rows[keep]
    cand_lines = lines[keep]

    if pressure_bar is not None:
        p = cand["pressure_bar"].to_numpy(dtype=float)
        if not np.isfinite(p).any():
            raise InputError(f"{src}: cannot select pressure_bar = {fmt_g(pressure_bar, 6)}: column 'pressure_bar' "
                             f"is empty in every row{' with ' + cond if said else ''} (the friction runs had no "
                             "pressure log or run-table pressure)")
        d = np.abs(p - pressure_bar)
        near = np.isfinite(d) & (d <= tol + 1e-12)
        if near.any():
            best = near & (d == d[near].min())
            _single(src, cand[best], cond + f", pressure_bar = {fmt_g(pressure_bar, 6)}")
            return _value(src, cand[best], cand_lines[best])
        if interpolate:
            _single(src, cand, cond, ignore=("pressure_bar",))  # one parameter set over pressure
            order = np.argsort(p, kind="stable")
            ps = p[order]
            j = int(np.searchsorted(ps, pressure_bar))
            if 0 < j < len(ps) and np.isfinite(ps[j]):
                pick = order[[j - 1, j]]
                return _value(src, cand.iloc[pick], cand_lines[pick], pressure_bar=pressure_bar)
            raise InputError(f"{src}: pressure_bar = {fmt_g(pressure_bar, 6)} is outside the pressures "
                             f"{_values_text(cand, 'pressure_bar')} bar measured with {cond} (no extrapolation)")
        raise InputError(f"{src}: no row with {cond}, pressure_bar = {fmt_g(pressure_bar, 6)} "
                         f"(± {fmt_g(tol, 6)} bar); its pressures are {_values_text(cand, 'pressure_bar')} bar "
                         "(interpolate=True interpolates between them)")
    _single(src, cand, cond)
    return _value(src, cand, cand_lines)


def _and(words: list[str]) -> str:
    """``"a, b and c"``."""
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def _single(src: str, rows: pd.DataFrame, cond: str, *, ignore=()) -> None:
    """InputError unless ``rows`` (at least one) are one parameter set (keys but ``ignore`` equal; one row if none ignored)."""
    if len(rows) <= 1:
        return
    keys = _key_frame(rows)
    apart = [c for c in KEY_COLUMNS if c not in ignore and keys[c].nunique(dropna=False) > 1]
    if apart:
        parts = [f"{c} ({_values_text(rows, c) or 'unknown'})" for c in apart]
        what = f"{len(rows)} rows match {cond}" if cond else f"{len(rows)} rows and no condition given"
        raise InputError(f"{src}: {what}; they differ in {_and(parts)}: "
                         f"give {_and(apart)} to choose one")
    if not ignore:
        raise InputError(f"{src}: {len(rows)} rows match {cond or 'no condition'} and nothing tells them apart")
