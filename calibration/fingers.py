"""The finger calibration table, read side: stiffness and preload against pressure.

``calibration/stiffness.py`` measures each soft finger at a few contact
offsets along the finger and a few chamber pressures and writes one CSV row
per (offset, pressure) -- see ``docs/finger-table.md`` for the format.  This
module reads that table and turns it into the model's inputs:

- :func:`read_finger_table` -- the validated table;
- :class:`FingerCurve` -- for one offset and one rotation axis, the preload
  ``f_p(P)`` and the stiffnesses ``k_n(P)``, ``k_t(P)`` as functions of the
  pressure ``P`` (linear interpolation, no extrapolation);
- :func:`predicted_onset_pressure` -- the pressure at which the preload first
  reaches the instability preload ``k_t(P) r`` (``rotrack.model``);
- :func:`finger_params_at` -- the numbers for ``rotrack.model.FingerParams``
  at one pressure.

Axis mapping (the paper): for a rotation about **x** the normal stiffness is
``k_y`` and the transverse one ``k_z``; about **z** it is ``k_n = k_y``,
``k_t = k_x``.

Units follow ``docs/conventions.md`` (mm, bar, N, N/mm).  This module is in
the bottom layer: it imports nothing from :mod:`tracker` or :mod:`analysis`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from scipy.optimize import brentq

from rotrack.errors import InputError
from rotrack.calibration.logs import LogFormat, read_table

__all__ = [
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "AXES",
    "read_finger_table",
    "FingerCurve",
    "FingerPoint",
    "predicted_onset_pressure",
    "finger_params_at",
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
_STIFFNESS = ("k_x_N_per_mm", "k_y_N_per_mm", "k_z_N_per_mm")
_NON_NEGATIVE = _STIFFNESS + OPTIONAL_COLUMNS

#: Rotation axis -> (table column of k_n, table column of k_t).
AXES: dict[str, tuple[str, str]] = {
    "x": ("k_y_N_per_mm", "k_z_N_per_mm"),
    "z": ("k_y_N_per_mm", "k_x_N_per_mm"),
}

_NA_TEXTS = frozenset({"", "nan", "na", "n/a", "null", "none"})
#: Offsets closer than this are the same offset, mm.
_OFFSET_ATOL_MM = 1e-9


def _g(x: float) -> str:
    return f"{x:g}"


# --------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------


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
        The table written by ``calibration/stiffness.py``: comma-separated,
        a column-name row, one row per (offset, pressure).  Lines starting
        with ``#`` are comments.  Columns: :data:`REQUIRED_COLUMNS`, then
        optionally :data:`OPTIONAL_COLUMNS`; any further column is kept as
        text.  ``offset_mm``, ``pressure_bar`` and ``preload_N`` cells must
        be finite numbers; the other cells may be empty (NaN) -- a stiffness
        is empty when the session had no move along that axis (but not when
        its count ``n_x``/``n_y``/``n_z`` is > 0).  :meth:`FingerCurve.from_table`
        refuses an empty stiffness only where the chosen axis needs it.

    Returns
    -------
    pandas.DataFrame
        The required and present optional columns as float64 (other columns
        as read), rows sorted by ``offset_mm`` then ``pressure_bar``, index
        ``line`` = 1-based line number of the row in the file.
        ``attrs["source"]`` is ``str(path)``.

    Raises
    ------
    InputError
        One line naming the file: unreadable or empty file; missing
        required columns (listing the columns the file has); a cell that is
        not a number (line and column); a missing offset, pressure or
        preload; a non-finite value; a stiffness missing although its count
        is > 0; no data rows; two rows with the same (offset, pressure);
        a negative stiffness, spread or count.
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
    dups = [c for c in raw.attrs.get("duplicate_columns", ()) if c in REQUIRED_COLUMNS + OPTIONAL_COLUMNS]
    if dups:
        raise InputError(f"{path}: column {dups[0]!r} appears more than once")
    if len(raw) == 0:
        raise InputError(f"{path}: no data rows (a finger table needs at least one (offset, pressure) row)")

    out = raw.copy()
    lines = raw.index.to_numpy()
    for col in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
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
            f"({_g(o)}, {_g(p)}); each (offset, pressure) must appear once"
        )
    out = out.sort_values(["offset_mm", "pressure_bar"], kind="stable")
    out.attrs = {"source": str(path)}
    return out


# --------------------------------------------------------------------------
# curves
# --------------------------------------------------------------------------


def _interp(p: Any, xp: np.ndarray, fp: np.ndarray) -> float | np.ndarray:
    """Linear interpolation, NaN outside [xp[0], xp[-1]]; scalar in -> float out."""
    x = np.asarray(p, dtype=float)
    y = np.interp(x, xp, fp, left=np.nan, right=np.nan)
    return float(y) if x.ndim == 0 else y


def _source(df: pd.DataFrame) -> str:
    return str(df.attrs.get("source", "finger table"))


@dataclass(frozen=True)
class FingerCurve:
    """One finger's preload and stiffnesses against pressure, at one offset and axis.

    Build it with :meth:`from_table`.  The tabulated values are stored on the
    pressure grid ``pressures_bar`` (increasing); the methods interpolate
    linearly between grid points and return **NaN outside**
    ``[pressure_min_bar, pressure_max_bar]`` (no extrapolation).  All methods
    are vectorised: a scalar pressure gives a ``float``, an array an array.

    Attributes
    ----------
    offset_mm : float
        Contact offset along the finger, mm.
    axis : {"x", "z"}
        Rotation axis: ``k_n = k_y`` for both; ``k_t = k_z`` about x,
        ``k_t = k_x`` about z.
    pressures_bar : tuple of float
        Pressure grid, bar, strictly increasing.
    preloads_N, k_n_grid_N_per_mm, k_t_grid_N_per_mm : tuple of float
        Values on the grid.
    source : str
        The table's file (for messages).
    offsets_used_mm : tuple of float
        The table offsets the curve came from: one (exact) or the two that
        bracket ``offset_mm`` (linear interpolation in offset).
    """

    offset_mm: float
    axis: str
    pressures_bar: tuple[float, ...]
    preloads_N: tuple[float, ...]
    k_n_grid_N_per_mm: tuple[float, ...]
    k_t_grid_N_per_mm: tuple[float, ...]
    source: str = "finger table"
    offsets_used_mm: tuple[float, ...] = ()

    # -- construction -----------------------------------------------------

    @classmethod
    def from_table(cls, df: pd.DataFrame, *, offset_mm: float, axis: str) -> "FingerCurve":
        """The curve at ``offset_mm`` for rotation about ``axis``.

        Parameters
        ----------
        df : DataFrame
            From :func:`read_finger_table` (or any frame with its required
            columns, numeric).
        offset_mm : float
            Contact offset, mm.  If the table has rows at exactly this offset
            those are used.  Otherwise the two nearest table offsets
            ``o0 < offset_mm < o1`` are combined linearly,
            ``v = (1 - w) v(o0) + w v(o1)`` with ``w = (offset - o0) / (o1 - o0)``,
            on the union of their pressure grids restricted to the pressure
            range both cover (each side interpolated linearly in pressure first).
        axis : {"x", "z"}
            Rotation axis (see the class docstring).

        Raises
        ------
        InputError
            Unknown axis; ``offset_mm`` not a finite number or outside the
            table's offset range (the message gives the range); the two
            bracketing offsets share no pressure range.
        """
        src = _source(df)
        if axis not in AXES:
            raise InputError(f"axis: got {axis!r}, expected 'x' or 'z' (the rotation axis)")
        try:
            off = float(offset_mm)
        except (TypeError, ValueError):
            raise InputError(f"offset_mm: got {offset_mm!r}, expected a number (mm)") from None
        if not math.isfinite(off):
            raise InputError(f"offset_mm: got {offset_mm!r}, expected a finite number (mm)")
        missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
        if missing:
            raise InputError(f"{src}: missing column(s) {', '.join(repr(c) for c in missing)}")
        if len(df) == 0:
            raise InputError(f"{src}: no data rows")
        kn_col, kt_col = AXES[axis]
        offsets = np.unique(df["offset_mm"].to_numpy(dtype=float))
        lo, hi = float(offsets[0]), float(offsets[-1])
        if off < lo - _OFFSET_ATOL_MM or off > hi + _OFFSET_ATOL_MM:
            raise InputError(
                f"{src}: offset_mm = {_g(off)} mm is outside the table's offsets "
                f"{_g(lo)}..{_g(hi)} mm (no extrapolation)"
            )

        def grid(o: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            rows = df[np.isclose(df["offset_mm"].to_numpy(dtype=float), o, rtol=0, atol=_OFFSET_ATOL_MM)]
            rows = rows.sort_values("pressure_bar", kind="stable")
            p = rows["pressure_bar"].to_numpy(dtype=float)
            if np.any(np.diff(p) <= 0):
                raise InputError(f"{src}: duplicate pressure_bar at offset_mm = {_g(o)}")
            for col in (kn_col, kt_col):
                gap = np.flatnonzero(~np.isfinite(rows[col].to_numpy(dtype=float)))
                if gap.size:
                    i = int(gap[0])
                    where = f"line {rows.index[i]}: " if rows.index.name == "line" else ""
                    raise InputError(
                        f"{src}: {where}{col} is missing at offset {_g(o)} mm, pressure "
                        f"{_g(p[i])} bar; rotation about {axis} needs it "
                        f"(k_n = {kn_col}, k_t = {kt_col})"
                    )
            return (p, rows["preload_N"].to_numpy(dtype=float),
                    rows[kn_col].to_numpy(dtype=float), rows[kt_col].to_numpy(dtype=float))

        near = np.flatnonzero(np.isclose(offsets, off, rtol=0, atol=_OFFSET_ATOL_MM))
        if near.size:
            o = float(offsets[near[0]])
            p, f, kn, kt = grid(o)
            used: tuple[float, ...] = (o,)
        else:
            j = int(np.searchsorted(offsets, off))
            o0, o1 = float(offsets[j - 1]), float(offsets[j])
            g0, g1 = grid(o0), grid(o1)
            p_lo, p_hi = max(g0[0][0], g1[0][0]), min(g0[0][-1], g1[0][-1])
            if p_lo > p_hi:
                raise InputError(
                    f"{src}: cannot interpolate offset_mm = {_g(off)} mm between offsets {_g(o0)} and "
                    f"{_g(o1)} mm: their pressure ranges {_g(g0[0][0])}..{_g(g0[0][-1])} and "
                    f"{_g(g1[0][0])}..{_g(g1[0][-1])} bar do not overlap"
                )
            p = np.unique(np.concatenate([g0[0], g1[0]]))
            p = p[(p >= p_lo) & (p <= p_hi)]
            w = (off - o0) / (o1 - o0)
            vals = [(1 - w) * np.interp(p, g0[0], a) + w * np.interp(p, g1[0], b)
                    for a, b in zip(g0[1:], g1[1:])]
            f, kn, kt = vals
            used = (o0, o1)
        return cls(
            offset_mm=off,
            axis=axis,
            pressures_bar=tuple(float(x) for x in p),
            preloads_N=tuple(float(x) for x in f),
            k_n_grid_N_per_mm=tuple(float(x) for x in kn),
            k_t_grid_N_per_mm=tuple(float(x) for x in kt),
            source=src,
            offsets_used_mm=used,
        )

    # -- range --------------------------------------------------------------

    @property
    def pressure_min_bar(self) -> float:
        return self.pressures_bar[0]

    @property
    def pressure_max_bar(self) -> float:
        return self.pressures_bar[-1]

    def _p(self) -> np.ndarray:
        return np.asarray(self.pressures_bar, dtype=float)

    # -- functions of pressure ----------------------------------------------

    def preload_N(self, pressure_bar: Any) -> float | np.ndarray:
        """Preload force ``f_p`` per finger at ``pressure_bar``, N (NaN outside the table)."""
        return _interp(pressure_bar, self._p(), np.asarray(self.preloads_N))

    def k_n(self, pressure_bar: Any) -> float | np.ndarray:
        """Normal stiffness ``k_n`` (table ``k_y``), N/mm (NaN outside the table)."""
        return _interp(pressure_bar, self._p(), np.asarray(self.k_n_grid_N_per_mm))

    def k_t(self, pressure_bar: Any) -> float | np.ndarray:
        """Transverse stiffness ``k_t`` (``k_z`` about x, ``k_x`` about z), N/mm (NaN outside)."""
        return _interp(pressure_bar, self._p(), np.asarray(self.k_t_grid_N_per_mm))

    def describe(self) -> str:
        """One line for messages, e.g. ``"finger.csv at offset 10 mm, axis x (0..2 bar)"``."""
        return (f"{self.source} at offset {_g(self.offset_mm)} mm, axis {self.axis} "
                f"({_g(self.pressure_min_bar)}..{_g(self.pressure_max_bar)} bar)")


# --------------------------------------------------------------------------
# predictions
# --------------------------------------------------------------------------


def _check_radius(radius_mm: Any) -> float:
    try:
        r = float(radius_mm)
    except (TypeError, ValueError):
        r = math.nan
    if isinstance(radius_mm, bool) or not math.isfinite(r) or r <= 0:
        raise InputError(f"radius_mm = {radius_mm!r} is invalid: expected a finite number > 0 (mm)")
    return r


def predicted_onset_pressure(curve: FingerCurve, *, radius_mm: float) -> float | None:
    """Pressure at which the preload first reaches the instability preload ``k_t(P) r``, bar.

    Finds the first sign change of ``g(P) = f_p(P) - k_t(P) r`` over the
    curve's pressure grid (from low to high pressure) and the root inside that
    grid interval with :func:`scipy.optimize.brentq`.  Both ``f_p`` and
    ``k_t`` are linear between grid points, so the root is exact.

    Parameters
    ----------
    curve : FingerCurve
    radius_mm : float
        Contact radius ``r`` (object centre to contact), mm, > 0.

    Returns
    -------
    float or None
        The onset pressure, bar.  The lowest tabulated pressure if ``g >= 0``
        there already (the onset is at or below the table's range); ``None``
        if ``g < 0`` over the whole table (no predicted onset within it).
    """
    r = _check_radius(radius_mm)
    p = curve._p()
    g = np.asarray(curve.preloads_N) - np.asarray(curve.k_t_grid_N_per_mm) * r
    if g[0] >= 0:
        return float(p[0])
    up = np.flatnonzero(g >= 0)
    if up.size == 0:
        return None
    j = int(up[0])  # g[j-1] < 0 <= g[j]
    if g[j] == 0:
        return float(p[j])

    def fn(x: float) -> float:
        return float(curve.preload_N(x) - curve.k_t(x) * r)

    return float(brentq(fn, p[j - 1], p[j], xtol=1e-12, rtol=4 * np.finfo(float).eps))


class FingerPoint(NamedTuple):
    """The finger at one pressure: what ``rotrack.model.FingerParams`` needs, plus the preload.

    ``FingerParams(**point.params_kwargs())`` builds the model's parameters;
    ``point.preload_N`` is the preload to predict at.
    """

    pressure_bar: float
    k_n_N_per_mm: float
    k_t_N_per_mm: float
    preload_N: float
    mu: float
    radius_mm: float

    def params_kwargs(self) -> dict[str, float]:
        """Keyword arguments of ``rotrack.model.FingerParams``."""
        return {"k_n_N_per_mm": self.k_n_N_per_mm, "k_t_N_per_mm": self.k_t_N_per_mm,
                "mu": self.mu, "radius_mm": self.radius_mm}


def finger_params_at(curve: FingerCurve, pressure_bar: float, *, mu: float, radius_mm: float) -> FingerPoint:
    """``k_n``, ``k_t`` (N/mm) and the preload (N) at one pressure, as plain floats.

    Parameters
    ----------
    curve : FingerCurve
    pressure_bar : float
        Inside the curve's pressure range.
    mu : float
        Friction coefficient, >= 0 (passed through).
    radius_mm : float
        Contact radius, mm, > 0 (passed through).

    Raises
    ------
    InputError
        ``pressure_bar`` not a number or outside the table's pressure range
        (the message gives the range), bad ``mu`` or ``radius_mm``.
    """
    r = _check_radius(radius_mm)
    try:
        m = float(mu)
    except (TypeError, ValueError):
        m = math.nan
    if isinstance(mu, bool) or not math.isfinite(m) or m < 0:
        raise InputError(f"mu = {mu!r} is invalid: expected a finite number >= 0")
    try:
        p = float(pressure_bar)
    except (TypeError, ValueError):
        raise InputError(f"pressure_bar = {pressure_bar!r} is invalid: expected a number (bar)") from None
    if not (curve.pressure_min_bar <= p <= curve.pressure_max_bar):
        raise InputError(
            f"{curve.source}: pressure {_g(p)} bar is outside the finger table's pressure range "
            f"{_g(curve.pressure_min_bar)}..{_g(curve.pressure_max_bar)} bar at offset "
            f"{_g(curve.offset_mm)} mm (no extrapolation)"
        )
    return FingerPoint(
        pressure_bar=p,
        k_n_N_per_mm=float(curve.k_n(p)),
        k_t_N_per_mm=float(curve.k_t(p)),
        preload_N=float(curve.preload_N(p)),
        mu=m,
        radius_mm=r,
    )
