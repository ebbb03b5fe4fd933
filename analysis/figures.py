"""PNG figures of the finger calibration: stiffness and friction (paper style).

- :func:`plot_stiffness` -- the paper's Fig. "stiff_measure": k_x, k_y, k_z
  and the preload over pressure, one line per offset, error bars ± the
  spread (std over repeated moves / base pauses).
- :func:`plot_friction` -- the paper's Fig. "image3": μ = f_t/f_n over
  pressure, one line per (surface, contact area, offset), error bars from
  the min to the max of the repeats, the reference μ as a red dashed line.

Figures are drawn with matplotlib's Agg backend on :class:`~matplotlib.figure.Figure`
objects (no pyplot state) and written atomically
(:func:`rotrack.fileio.atomic_path`): the PNG is complete or absent.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from rotrack.errors import InputError  # noqa: E402
from rotrack.fileio import atomic_path  # noqa: E402
from rotrack.calibration.stiffness import read_finger_table  # noqa: E402

__all__ = ["stiffness_figure", "plot_stiffness", "friction_figure", "plot_friction"]

_DPI = 150


def check_out(path) -> Path:
    """A figure path: ends in .png, its folder exists (InputError otherwise)."""
    return _check_out(path)


def _check_out(path) -> Path:
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InputError(f"{path}: figure path must end in .png")
    if not path.parent.is_dir():
        raise InputError(f"{path}: cannot write: the folder {str(path.parent)!r} does not exist")
    return path


def _need(df: pd.DataFrame, cols, what: str) -> None:
    for c in cols:
        if c not in df.columns:
            raise InputError(f"{what}: no column {c!r}; the columns are " + ", ".join(repr(str(x)) for x in df.columns))
    if len(df) == 0:
        raise InputError(f"{what}: the table has no rows, nothing to plot")


def save_png(fig: Figure, path) -> Path:
    """Save ``fig`` as a PNG at 150 dpi, atomically; the one way rotrack writes figures."""
    path = _check_out(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=_DPI)
    except OSError as exc:
        raise InputError(f"{path}: cannot write ({exc.strerror})") from None
    return path


_save = save_png


def _yerr(spread: np.ndarray) -> np.ndarray | None:
    s = np.where(np.isfinite(spread), spread, 0.0)
    return s if s.any() else None


def stiffness_figure(table, *, title: str | None = None, offset_label: str = "offset") -> Figure:
    """k_x, k_y, k_z and the preload over pressure, one line per offset (2×2 panels).

    Parameters
    ----------
    table : pandas.DataFrame or path-like
        A finger table (:func:`calibration.stiffness.measure_stiffness` or a
        file read with :func:`calibration.stiffness.read_finger_table`).
    title : str, optional
        Figure title.
    offset_label : str
        Legend prefix for the offsets (e.g. ``"vertical offset"``).

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    InputError
        Missing columns, an empty table.
    """
    if not isinstance(table, pd.DataFrame):
        table = read_finger_table(table)
    what = str(table.attrs.get("source", "finger table"))
    panels = [("k_x_N_per_mm", "k_x_spread_N_per_mm", "$k_x$ [N/mm]"),
              ("k_y_N_per_mm", "k_y_spread_N_per_mm", "$k_y$ [N/mm]"),
              ("k_z_N_per_mm", "k_z_spread_N_per_mm", "$k_z$ [N/mm]"),
              ("preload_N", "preload_spread_N", "preload $|f_y|$ [N]")]
    _need(table, ["offset_mm", "pressure_bar"] + [c for p in panels for c in p[:2]], what)
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True).ravel()
    offsets = sorted(table["offset_mm"].unique())
    for ax, (col, spread, label) in zip(axes, panels):
        for o in offsets:
            g = table[table["offset_mm"] == o].sort_values("pressure_bar")
            x = g["pressure_bar"].to_numpy(dtype=float)
            y = g[col].to_numpy(dtype=float)
            ax.errorbar(x, y, yerr=_yerr(g[spread].to_numpy(dtype=float)), marker="o", ms=4, capsize=3,
                        label=f"{offset_label} {o:g} mm")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    for ax in axes[2:]:
        ax.set_xlabel("pressure [bar]")
    axes[0].legend(fontsize="small")
    if title:
        fig.suptitle(title)
    return fig


def plot_stiffness(table, path: str | os.PathLike, *, title: str | None = None,
                   offset_label: str = "offset") -> Path:
    """:func:`stiffness_figure` saved as a PNG (its folder must exist; written atomically); returns ``path``.

    Raises
    ------
    InputError
        Missing columns, an empty table, a bad output path.
    """
    out = _check_out(path)
    return _save(stiffness_figure(table, title=title, offset_label=offset_label), out)


def _set_label(row) -> str:
    parts = []
    s = row.get("surface", "")
    if isinstance(s, str) and s:
        parts.append(s)
    a = row.get("contact_area_cm2", float("nan"))
    if a is not None and not (isinstance(a, float) and math.isnan(a)):
        parts.append(f"CA {a:g} cm²")
    o = row.get("offset_mm", float("nan"))
    if o is not None and not (isinstance(o, float) and math.isnan(o)):
        axis = row.get("offset_axis", "")
        axis = axis if isinstance(axis, str) else ""
        parts.append(f"{axis + ' ' if axis else ''}offset {o:g} mm")
    return ", ".join(parts) or "all runs"


def friction_figure(summary: pd.DataFrame, *, reference_mu: float | None = None,
                    title: str | None = None) -> Figure:
    """μ over pressure per parameter set, error bars min..max of the repeats.

    Parameters
    ----------
    summary : pandas.DataFrame
        The summary of :func:`calibration.friction.measure_friction`
        (``pressure_bar, mu, mu_min, mu_max`` and the metadata columns
        ``surface, contact_area_cm2, offset_axis, offset_mm`` where known).
    reference_mu : float or None
        Drawn as a red dashed line (the paper: 0.6); None for none.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    InputError
        Missing columns, an empty table, no finite pressure.
    """
    what = str(summary.attrs.get("source", "friction summary"))
    _need(summary, ["pressure_bar", "mu", "mu_min", "mu_max"], what)
    if not np.isfinite(summary["pressure_bar"].to_numpy(dtype=float)).any():
        raise InputError(f"{what}: column 'pressure_bar' has no values (give a pressure log or pressure_bar)")
    keys = [k for k in ("surface", "contact_area_cm2", "offset_axis", "offset_mm") if k in summary.columns]
    fig = Figure(figsize=(6.5, 4.5), layout="constrained")
    ax = fig.subplots()
    groups = summary.groupby(keys, dropna=False, sort=True) if keys else [((), summary)]
    for key, g in groups:
        g = g.sort_values("pressure_bar")
        x = g["pressure_bar"].to_numpy(dtype=float)
        y = g["mu"].to_numpy(dtype=float)
        lo = y - g["mu_min"].to_numpy(dtype=float)
        hi = g["mu_max"].to_numpy(dtype=float) - y
        label = _set_label(dict(zip(keys, key if isinstance(key, tuple) else (key,))))
        ax.errorbar(x, y, yerr=np.vstack([lo, hi]), marker="o", ms=4, capsize=3, label=label)
    if reference_mu is not None:
        ax.axhline(reference_mu, color="red", ls="--", lw=1, label=f"reference μ = {reference_mu:g}")
    ax.set_xlabel("pressure [bar]")
    ax.set_ylabel("friction coefficient $f_t/f_n$")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title)
    return fig


def plot_friction(summary: pd.DataFrame, path: str | os.PathLike, *, reference_mu: float | None = 0.6,
                  title: str | None = None) -> Path:
    """:func:`friction_figure` saved as a PNG (its folder must exist; written atomically); returns ``path``.

    Raises
    ------
    InputError
        Missing columns, an empty table, no finite pressure, a bad path.
    """
    out = _check_out(path)
    return _save(friction_figure(summary, reference_mu=reference_mu, title=title), out)
