"""The pause-and-move procedure of the stiffness calibration: its options, the pauses, the moves.

The procedure (paper, "Measuring Finger Stiffness"): an object is fixed on
the F/T sensor, one finger is on the robot.  At each offset and pressure the
robot makes small moves along x, y and z, pausing after each; the forces of
two successive pauses give ``k = (f1 - f0) / (x1 - x0)`` per axis.

This module holds the first and third steps of
:func:`rotrack.calibration.stiffness.analyse_stiffness` and the options of all
of them (details in ``docs/stiffness.md``):

- :class:`StiffnessParams` -- every option of the analysis;
- :func:`find_pauses` -- the TCP stands still (speed below
  :attr:`StiffnessParams.still_speed_mm_s` for at least
  :attr:`~StiffnessParams.min_pause_s`) while the pressure is steady; the
  forces, position and pressure are averaged over the *settled* part of each
  pause;
- :func:`pair_moves` -- two adjacent pauses of one (offset, pressure) group
  (:func:`rotrack.calibration.stiffness.group_pauses`) whose positions differ
  along one axis only are a move; its stiffness is ``Δf / Δx`` on that axis.

Units as in ``docs/conventions.md``: positions in mm, forces in N, stiffness
in N/mm, pressure in bar, times in s (the F/T log's clock).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.ndimage import maximum_filter1d, minimum_filter1d

from rotrack.calibration.logs import FT_CHANNELS
from rotrack.calibration.sessions import (
    AXES,
    FORCE_COLUMNS,
    POSITION_COLUMNS,
    PressureSource,
    check_choice,
    source_of,
    tcp_velocity,
    true_runs,
)
from rotrack.errors import InputError
from rotrack.validate import check_number, fmt_g, show

__all__ = ["StiffnessParams", "find_pauses", "pair_moves"]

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
            check_number(f"{o}.{name}", getattr(self, name), gt=0)
        for name in ("settle_s", "trim_s", "min_preload_N"):
            check_number(f"{o}.{name}", getattr(self, name), ge=0)
        if self.max_move_mm <= self.min_move_mm:
            raise InputError(f"{o}.max_move_mm = {show(self.max_move_mm)} is invalid: expected more than "
                             f"min_move_mm ({show(self.min_move_mm)})")
        if self.settle_s + self.trim_s >= self.min_pause_s:
            raise InputError(f"{o}.settle_s: settle_s + trim_s ({fmt_g(self.settle_s + self.trim_s, 6)} s) must be "
                             f"shorter than min_pause_s ({fmt_g(self.min_pause_s, 6)} s)")
        for name, lo in (("min_samples", 1), ("pressure_decimals", 0), ("offset_decimals", 0)):
            object.__setattr__(self, name, check_number(f"{o}.{name}", getattr(self, name), ge=lo, integer=True))
        for name in ("offset_mm", "offset_origin_mm"):
            if getattr(self, name) is not None:
                check_number(f"{o}.{name}", getattr(self, name), unit="mm")
        check_choice(f"{o}.offset_axis", self.offset_axis, AXES)
        check_choice(f"{o}.offset_sign", self.offset_sign, (1, -1))
        check_choice(f"{o}.normal", self.normal, tuple(FT_CHANNELS))
        fs = self.force_signs
        if isinstance(fs, (str, bytes)) or len(fs) != 3 or any(s not in (1, -1) for s in fs):
            raise InputError(f"{o}.force_signs = {show(fs)} is invalid: expected three values, each 1 or -1")


# --------------------------------------------------------------------------- #
# pauses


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
    src = source_of(tcp, "tcp_log")
    pfun = pressure if isinstance(pressure, PressureSource) else PressureSource(pressure)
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
    pos = tcp[list(POSITION_COLUMNS)].to_numpy(dtype=np.float64)
    ft_t = ft["log_time_s"].to_numpy(dtype=np.float64)
    forces = ft[list(FORCE_COLUMNS)].to_numpy(dtype=np.float64)
    normal = ft[FT_CHANNELS[params.normal]].to_numpy(dtype=np.float64)
    rows = []
    for i0, i1 in true_runs(quiet):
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
        fsrc = source_of(ft, "ft_log")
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


def pair_moves(pauses: pd.DataFrame, *, params: StiffnessParams = StiffnessParams()) -> pd.DataFrame:
    """Pair adjacent pauses of one group into single-axis moves; k per move.

    Parameters
    ----------
    pauses : pandas.DataFrame
        From :func:`find_pauses` with the ``group``, ``offset_mm`` and
        ``pressure_level_bar`` columns of
        :func:`rotrack.calibration.stiffness.group_pauses` (group -1 = not
        usable).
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
    P = pauses[list(POSITION_COLUMNS)].to_numpy(dtype=np.float64)
    F = pauses[list(FORCE_COLUMNS)].to_numpy(dtype=np.float64)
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


