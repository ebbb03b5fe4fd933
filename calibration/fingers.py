"""A finger's stiffness and preload against pressure, as the model's inputs.

``calibration/stiffness.py`` measures each soft finger at a few contact
offsets along the finger and a few chamber pressures and writes one CSV row
per (offset, pressure) -- see ``docs/finger-table.md`` for the format.  This
module turns that table into the model's inputs:

- :func:`read_finger_table` -- the validated table (defined in
  :mod:`rotrack.calibration.fingertable`, the file format's module);
- :class:`FingerCurve` -- for one offset and one rotation axis, the preload
  ``f_p(P)`` and the stiffnesses ``k_n(P)``, ``k_t(P)`` as functions of the
  pressure ``P`` (linear interpolation, no extrapolation);
- :func:`predicted_onset_pressure` -- the pressure at which the preload first
  reaches the instability preload ``k_t(P) r`` (computed by :mod:`rotrack.model`,
  where all the physics lives);
- :func:`finger_params_at` -- the numbers for ``rotrack.model.FingerParams``
  at one pressure.

Axis mapping (the paper): for a rotation about **x** the normal stiffness is
``k_y`` and the transverse one ``k_z``; about **z** it is ``k_n = k_y``,
``k_t = k_x``.

Units follow ``docs/conventions.md`` (mm, bar, N, N/mm).  This module is in
the bottom layer: it imports nothing from :mod:`tracker` or :mod:`analysis`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import pandas as pd
from scipy.optimize import brentq

from rotrack import model
from rotrack.calibration.fingertable import OPTIONAL_COLUMNS, REQUIRED_COLUMNS, read_finger_table
from rotrack.errors import InputError
from rotrack.validate import check_number, fmt_g

__all__ = [
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "ROTATION_AXES",
    "read_finger_table",
    "FingerCurve",
    "FingerPoint",
    "predicted_onset_pressure",
    "finger_params_at",
]

#: Rotation axis -> (table column of k_n, table column of k_t).
ROTATION_AXES: dict[str, tuple[str, str]] = {
    "x": ("k_y_N_per_mm", "k_z_N_per_mm"),
    "z": ("k_y_N_per_mm", "k_x_N_per_mm"),
}

#: Offsets closer than this are the same offset, mm.
_OFFSET_ATOL_MM = 1e-9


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
        if axis not in ROTATION_AXES:
            raise InputError(f"axis: got {axis!r}, expected 'x' or 'z' (the rotation axis)")
        off = float(check_number("offset_mm", offset_mm, unit="mm"))
        missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
        if missing:
            raise InputError(f"{src}: missing column(s) {', '.join(repr(c) for c in missing)}")
        if len(df) == 0:
            raise InputError(f"{src}: no data rows")
        kn_col, kt_col = ROTATION_AXES[axis]
        offsets = np.unique(df["offset_mm"].to_numpy(dtype=float))
        lo, hi = float(offsets[0]), float(offsets[-1])
        if off < lo - _OFFSET_ATOL_MM or off > hi + _OFFSET_ATOL_MM:
            raise InputError(
                f"{src}: offset_mm = {fmt_g(off, 6)} mm is outside the table's offsets "
                f"{fmt_g(lo, 6)}..{fmt_g(hi, 6)} mm (no extrapolation)"
            )

        def grid(o: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
            rows = df[np.isclose(df["offset_mm"].to_numpy(dtype=float), o, rtol=0, atol=_OFFSET_ATOL_MM)]
            rows = rows.sort_values("pressure_bar", kind="stable")
            p = rows["pressure_bar"].to_numpy(dtype=float)
            if np.any(np.diff(p) <= 0):
                raise InputError(f"{src}: duplicate pressure_bar at offset_mm = {fmt_g(o, 6)}")
            for col in (kn_col, kt_col):
                gap = np.flatnonzero(~np.isfinite(rows[col].to_numpy(dtype=float)))
                if gap.size:
                    i = int(gap[0])
                    where = f"line {rows.index[i]}: " if rows.index.name == "line" else ""
                    raise InputError(
                        f"{src}: {where}{col} is missing at offset {fmt_g(o, 6)} mm, pressure "
                        f"{fmt_g(p[i], 6)} bar; rotation about {axis} needs it "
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
                    f"{src}: cannot interpolate offset_mm = {fmt_g(off, 6)} mm between offsets {fmt_g(o0, 6)} and "
                    f"{fmt_g(o1, 6)} mm: their pressure ranges {fmt_g(g0[0][0], 6)}..{fmt_g(g0[0][-1], 6)} and "
                    f"{fmt_g(g1[0][0], 6)}..{fmt_g(g1[0][-1], 6)} bar do not overlap"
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

    def instability_preload_N(self, pressure_bar: Any, *, radius_mm: float) -> float | np.ndarray:
        """The model's instability preload ``f_p^i = k_t(P) r`` at ``pressure_bar``, N (NaN outside the table).

        :func:`rotrack.model.instability_preload_N` with this curve's ``k_t``.
        """
        r = check_number("radius_mm", radius_mm, gt=0, unit="mm")
        return model.instability_preload_N(self.k_t(pressure_bar), r)

    def describe(self) -> str:
        """One line for messages, e.g. ``"finger.csv at offset 10 mm, axis x (0..2 bar)"``."""
        return (f"{self.source} at offset {fmt_g(self.offset_mm, 6)} mm, axis {self.axis} "
                f"({fmt_g(self.pressure_min_bar, 6)}..{fmt_g(self.pressure_max_bar, 6)} bar)")


# --------------------------------------------------------------------------
# predictions
# --------------------------------------------------------------------------


def predicted_onset_pressure(curve: FingerCurve, *, radius_mm: float) -> float | None:
    """Pressure at which the preload first reaches the instability preload ``k_t(P) r``, bar.

    Finds the first sign change of ``g(P) = f_p(P) - f_p^i(P)`` over the
    curve's pressure grid (from low to high pressure), with the instability
    preload ``f_p^i = k_t(P) r`` from :func:`rotrack.model.instability_preload_N`,
    and the root inside that grid interval with :func:`scipy.optimize.brentq`.
    Both ``f_p`` and ``k_t`` are linear between grid points, so the root is
    exact.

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
    r = float(check_number("radius_mm", radius_mm, gt=0, unit="mm"))
    p = curve._p()
    g = np.asarray(curve.preloads_N) - model.instability_preload_N(np.asarray(curve.k_t_grid_N_per_mm), r)
    if g[0] >= 0:
        return float(p[0])
    up = np.flatnonzero(g >= 0)
    if up.size == 0:
        return None
    j = int(up[0])  # g[j-1] < 0 <= g[j]
    if g[j] == 0:
        return float(p[j])

    def fn(x: float) -> float:
        return float(curve.preload_N(x) - curve.instability_preload_N(x, radius_mm=r))

    return float(brentq(fn, p[j - 1], p[j], xtol=1e-12, rtol=4 * np.finfo(float).eps))


class FingerPoint(NamedTuple):
    """The finger at one pressure: what ``rotrack.model.FingerParams`` needs, plus the preload.

    ``point.finger_params()`` (or ``FingerParams(**point.params_kwargs())``)
    builds the model's parameters; ``point.preload_N`` is the preload to
    predict at.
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

    def finger_params(self) -> model.FingerParams:
        """The model's parameters at this pressure (:class:`rotrack.model.FingerParams`)."""
        return model.FingerParams(**self.params_kwargs())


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
    r = float(check_number("radius_mm", radius_mm, gt=0, unit="mm"))
    m = float(check_number("mu", mu, ge=0))
    p = float(check_number("pressure_bar", pressure_bar, unit="bar"))
    if not (curve.pressure_min_bar <= p <= curve.pressure_max_bar):
        raise InputError(
            f"{curve.source}: pressure {fmt_g(p, 6)} bar is outside the finger table's pressure range "
            f"{fmt_g(curve.pressure_min_bar, 6)}..{fmt_g(curve.pressure_max_bar, 6)} bar at offset "
            f"{fmt_g(curve.offset_mm, 6)} mm (no extrapolation)"
        )
    return FingerPoint(
        pressure_bar=p,
        k_n_N_per_mm=float(curve.k_n(p)),
        k_t_N_per_mm=float(curve.k_t(p)),
        preload_N=float(curve.preload_N(p)),
        mu=m,
        radius_mm=r,
    )
