"""Every figure rotrack draws, sized and styled for a journal column; the only module importing matplotlib.

Each figure has a pure ``*_figure(...) -> matplotlib.figure.Figure`` function
(tests assert what is plotted from the returned object) and, where a command
writes it, a ``plot_*(..., path)`` wrapper that saves it.

- :func:`stiffness_figure` / :func:`plot_stiffness` -- the paper's
  Fig. "stiff_measure": k_x, k_y, k_z and the preload over pressure per offset;
- :func:`friction_figure` / :func:`plot_friction` -- Fig. "image3": μ = f_t/f_n
  over pressure per parameter set, the min/max of the repeats shaded, an
  optional μ reference line (the paper's 0.6);
- :func:`friction_phase_figure` -- one slide: f_t and f_t/f_n over the robot's
  displacement with the stick, transition and slide phases shaded;
- :func:`pull_figure` / :func:`plot_pull` -- Fig. "max_grip_results": measured
  pull over pressure per offset with the model's capacity;
- :func:`instabil_comparison_figure` -- Fig. "instabil_comparison" a–c:
  model vs measured instability preload, flip-out angle, rest angle;
- :func:`instabil_results_figure` -- Fig. "instabil_results": rest angle per
  pressure step with the model curve θ_r and the flip-out, one panel per
  grip condition;
- :func:`rest_angle_preload_figure` -- θ_r(f_p) for varied k_n and k_t, with
  measured rest angles;
- :func:`experiment_figure` -- one experiment over time (θ, pressure, force)
  with the onset, rest angles and flip-out marked (``rotrack process``).

Conventions: widths :data:`COLUMN_MM` (single ≈ 88 mm, double ≈ 180 mm),
fonts >= 7 pt at that size, units in brackets on every axis, panel letters
(a), (b), ... , legends outside the data, one style file
(``analysis/rotrack.mplstyle``).  :func:`save_figure` writes PDF (vector),
PNG and/or SVG atomically; the backend is chosen at save time from the format
(matplotlib's own canvases on :class:`~matplotlib.figure.Figure`, no pyplot,
no ``matplotlib.use``: a notebook's backend is never switched).
:func:`figure_problems` checks a figure against these rules.
"""

from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path
from typing import Any, Iterable, Sequence

import matplotlib.style
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.text import Text

from rotrack.errors import InputError
from rotrack.fileio import atomic_path

__all__ = [
    "STYLE_PATH",
    "COLUMN_MM",
    "FORMATS",
    "MIN_FONT_PT",
    "styled",
    "new_figure",
    "check_formats",
    "check_out",
    "save_figure",
    "figure_problems",
    "stiffness_figure",
    "plot_stiffness",
    "friction_figure",
    "plot_friction",
    "friction_phase_figure",
    "pull_figure",
    "plot_pull",
    "instabil_comparison_figure",
    "instabil_results_figure",
    "rest_angle_preload_figure",
    "experiment_figure",
]

#: The one matplotlib style file.
STYLE_PATH = Path(__file__).with_name("rotrack.mplstyle")
#: Journal column widths, mm.
COLUMN_MM = {"single": 88.0, "double": 180.0}
#: Formats :func:`save_figure` writes.
FORMATS = ("pdf", "png", "svg")
#: Smallest font size at the printed size, pt.
MIN_FONT_PT = 7.0
_MM = 1.0 / 25.4
_PNG_DPI = 300
_LETTER_PT = 9.0
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "h")
#: Legend text of the open markers: a measured rest angle whose plateau did not settle
#: (``settled`` False: θ still drifting at the plateau's end, analysis.events.rest_angles).
_NOT_SETTLED = "open: not settled (θ still drifting)"


# --------------------------------------------------------------------------
# figures, style, saving
# --------------------------------------------------------------------------


@contextlib.contextmanager
def styled():
    """The rotrack style (:data:`STYLE_PATH`) for the duration of the block (rcParams restored after)."""
    with matplotlib.style.context(STYLE_PATH):
        yield


def new_figure(width: str = "single", height_mm: float = 70.0) -> Figure:
    """An empty :class:`Figure` of a journal column's width (call inside :func:`styled`)."""
    if width not in COLUMN_MM:
        raise InputError(f"width = {width!r} is invalid: expected 'single' ({COLUMN_MM['single']:g} mm) or "
                         f"'double' ({COLUMN_MM['double']:g} mm)")
    return Figure(figsize=(COLUMN_MM[width] * _MM, float(height_mm) * _MM), layout="constrained")


def check_formats(formats: str | Iterable[str]) -> tuple[str, ...]:
    """``"pdf,png"`` or ``("pdf", "png")`` as a checked tuple of :data:`FORMATS` (InputError otherwise)."""
    items = formats.split(",") if isinstance(formats, str) else list(formats)
    out = []
    for f in items:
        f = str(f).strip().lower().lstrip(".")
        if f not in FORMATS:
            raise InputError(f"--format: got {f!r}, expected a comma-separated list of {', '.join(FORMATS)}")
        if f not in out:
            out.append(f)
    if not out:
        raise InputError(f"--format: empty, expected a comma-separated list of {', '.join(FORMATS)}")
    return tuple(out)


def check_out(path) -> Path:
    """A figure path: ends in .png, .pdf or .svg and its folder exists (InputError otherwise)."""
    path = Path(path)
    if path.suffix.lower().lstrip(".") not in FORMATS:
        raise InputError(f"{path}: figure path must end in .png, .pdf or .svg")
    if not path.parent.is_dir():
        raise InputError(f"{path}: cannot write: the folder {str(path.parent)!r} does not exist")
    return path


def save_figure(fig: Figure, path: str | os.PathLike, *, formats: str | Iterable[str] | None = None) -> tuple[Path, ...]:
    """Write ``fig`` atomically in each format; the one way rotrack writes figures.

    Parameters
    ----------
    fig : Figure
    path : path-like
        With ``formats`` None: the file, its suffix the format (.pdf, .png,
        .svg).  With ``formats``: the stem; ``path.<fmt>`` per format (a
        suffix of ``path`` that is a format is replaced).
    formats : str or iterable of str, optional
        E.g. ``"pdf,png"``.

    Returns
    -------
    tuple of Path
        The files written, in the order of ``formats``.
    """
    path = Path(path)
    if formats is None:
        targets = [check_out(path)]
    else:
        fmts = check_formats(formats)
        stem = path.with_suffix("") if path.suffix.lower().lstrip(".") in FORMATS else path
        targets = [check_out(stem.parent / f"{stem.name}.{f}") for f in fmts]
    out = []
    with styled():
        for t in targets:
            fmt = t.suffix.lower().lstrip(".")
            try:
                with atomic_path(t) as tmp:
                    kw = {"dpi": _PNG_DPI} if fmt == "png" else {}
                    fig.savefig(tmp, format=fmt, metadata=_metadata(fmt), **kw)
            except OSError as exc:
                raise InputError(f"{t}: cannot write ({exc.strerror})") from None
            out.append(t)
    return tuple(out)


def _metadata(fmt: str) -> dict:
    """Reproducible files: no creation date in PDF/SVG."""
    if fmt == "pdf":
        return {"CreationDate": None, "Producer": "rotrack"}
    if fmt == "svg":
        return {"Date": None}
    return {"Software": "rotrack"}


def _letter(ax, letter: str) -> None:
    """A panel letter ``(a)`` above the axes' top-left corner."""
    ax.set_title(f"({letter})", loc="left", fontsize=_LETTER_PT, fontweight="bold")


def _letters(axes) -> None:
    for i, ax in enumerate(axes):
        _letter(ax, "abcdefghijklmnopqrstuvwxyz"[i])


def _need(df: pd.DataFrame, cols, what: str) -> None:
    if not isinstance(df, pd.DataFrame):
        raise InputError(f"{what}: expected a DataFrame, got {type(df).__name__}")
    for c in cols:
        if c not in df.columns:
            raise InputError(f"{what}: no column {c!r}; the columns are " + ", ".join(repr(str(x)) for x in df.columns))
    if len(df) == 0:
        raise InputError(f"{what}: the table has no rows, nothing to plot")


def _f(x) -> np.ndarray:
    return pd.to_numeric(pd.Series(x), errors="coerce").to_numpy(dtype=float)


def _axis_label(ax, which: str) -> str:
    """The ``which`` ("x" or "y") label of ``ax``, or of an axes sharing that axis when ``ax`` has none."""
    own = getattr(ax, f"get_{which}label")()
    if own:
        return own
    group = getattr(ax, f"get_shared_{which}_axes")()
    shared = [o for o in group.get_siblings(ax) if o is not ax and getattr(o, f"get_{which}label")()]
    return getattr(shared[0], f"get_{which}label")() if shared else own


def figure_problems(fig: Figure) -> list[str]:
    """What keeps ``fig`` from a journal page (empty when nothing).

    Checks: the width is one of :data:`COLUMN_MM` (±1 mm); every visible
    text is at least :data:`MIN_FONT_PT`; every axes with data has a y label
    and an x label (or shares that axis with one that has) carrying a unit in
    brackets; several panels carry letters (a), (b), ...; no legend inside an
    axes covers a plotted point; every legend lies inside the figure (a
    figure legend no wider than it) and no two legends overlap.
    """
    problems = []
    w_mm = fig.get_figwidth() / _MM
    if not any(abs(w_mm - v) <= 1.0 for v in COLUMN_MM.values()):
        problems.append(f"width {w_mm:.1f} mm is not a column width ({', '.join(f'{v:g}' for v in COLUMN_MM.values())} mm)")
    for t in fig.findobj(Text):
        if t.get_visible() and t.get_text().strip() and t.get_fontsize() < MIN_FONT_PT - 1e-9:
            problems.append(f"text {t.get_text()!r} is {t.get_fontsize():g} pt < {MIN_FONT_PT:g} pt")
    axes = [ax for ax in fig.axes if ax.get_visible() and (ax.lines or ax.collections or ax.patches or ax.images)]
    for ax in axes:
        for which in ("y", "x"):
            lab = _axis_label(ax, which)
            if "[" not in lab or "]" not in lab:
                problems.append(f"axes {ax.get_title(loc='left')!r}: {which} label {lab!r} has no unit in brackets")
    if len(axes) > 1:
        letters = {ax.get_title(loc="left") for ax in axes}
        want = {f"({c})" for c in "abcdefghijklmnopqrstuvwxyz"[: len(axes)]}
        if not want <= letters:
            problems.append(f"panel letters {sorted(want - letters)} missing")
    fig.draw_without_rendering()
    for leg in fig.legends:
        box = leg.get_window_extent()
        if box.x0 < -0.5 or box.x1 > fig.bbox.width + 0.5:
            problems.append(f"the figure legend is {box.width / fig.dpi * 25.4:.0f} mm wide, wider than the figure "
                            f"({fig.bbox.width / fig.dpi * 25.4:.0f} mm): cut off at the page edge")
    problems += _legend_clashes(fig)
    for ax in axes:
        leg = ax.get_legend()
        if leg is None:
            continue
        box = leg.get_window_extent()
        pts = []
        for ln in ax.lines:
            xy = np.column_stack([_f(ln.get_xdata()), _f(ln.get_ydata())])
            pts.append(ax.transData.transform(xy[np.isfinite(xy).all(axis=1)]) if xy.size else np.zeros((0, 2)))
        for col in ax.collections:
            off = np.asarray(col.get_offsets(), float)
            if off.size:
                pts.append(ax.transData.transform(off[np.isfinite(off).all(axis=1)]))
        if pts:
            p = np.concatenate(pts)
            inside = (p[:, 0] >= box.x0) & (p[:, 0] <= box.x1) & (p[:, 1] >= box.y0) & (p[:, 1] <= box.y1)
            if inside.any():
                problems.append(f"axes {ax.get_title(loc='left')!r}: the legend covers {int(inside.sum())} data point(s)")
    return problems


def _legend_clashes(fig: Figure) -> list[str]:
    """Axes legends reaching past the figure's edge, and legends overlapping each other (``fig`` drawn)."""
    named = [(leg, "the figure legend") for leg in fig.legends]
    named += [(ax.get_legend(), f"the legend of axes {ax.get_title(loc='left')!r}") for ax in fig.axes
              if ax.get_legend() is not None and ax.get_legend().get_visible()]
    boxes = [(leg.get_window_extent(), what) for leg, what in named]
    out = []
    for box, what in boxes[len(fig.legends):]:  # a figure legend's width is reported by figure_problems
        if box.x0 < -0.5 or box.y0 < -0.5 or box.x1 > fig.bbox.width + 0.5 or box.y1 > fig.bbox.height + 0.5:
            out.append(f"{what} reaches past the figure's edge: cut off on the page")
    for i, (a, wa) in enumerate(boxes):
        for b, wb in boxes[i + 1:]:
            w, h = min(a.x1, b.x1) - max(a.x0, b.x0), min(a.y1, b.y1) - max(a.y0, b.y0)
            if w > 0.5 and h > 0.5:
                out.append(f"{wa} and {wb} overlap")
    return out


def _handles(axes) -> tuple[list, list[str]]:
    """The legend entries of several axes, each label once, in order."""
    hs, ls = [], []
    for ax in axes:
        for h, lb in zip(*ax.get_legend_handles_labels()):
            if lb not in ls:
                hs.append(h)
                ls.append(lb)
    return hs, ls


def _unsettled_rows(df: pd.DataFrame | None) -> np.ndarray:
    """Per row of a plateau table: True where the rest angle did not settle (its ``settled`` is False).

    Parameters
    ----------
    df : pandas.DataFrame or None
        A plateau table (:func:`analysis.campaign.plateau_table`, or
        ``plateaus.csv`` read back: ``settled`` as bool or text).

    Returns
    -------
    numpy.ndarray of bool
        One per row; all False without a ``settled`` column, and where a
        value is missing (drawn as before the flag existed).
    """
    if df is None:
        return np.zeros(0, bool)
    if "settled" not in df.columns:
        return np.zeros(len(df), bool)
    return np.array([str(v).strip().lower() in ("false", "0", "0.0") for v in df["settled"]], bool)


def _not_settled_key(ax) -> None:
    """The legend entry of the open (unsettled) rest-angle markers: an empty series, a grey open circle."""
    ax.plot([], [], ls="none", marker="o", ms=4, mfc="white", mec="0.3", mew=0.8, label=_NOT_SETTLED)


def _legend_below(fig: Figure, handles, labels, ncol: int | None = None) -> None:
    """One figure legend below the panels (outside every axes), in as many columns as fit the figure's width."""
    if not handles:
        return
    n = ncol or min(len(labels), 3)
    while True:
        leg = fig.legend(handles, labels, loc="outside lower center", ncol=n,
                         fontsize=MIN_FONT_PT, handletextpad=0.4, columnspacing=1.0)
        if n == 1:
            return
        fig.draw_without_rendering()
        if leg.get_window_extent().width <= fig.bbox.width:
            return
        leg.remove()  # wider than the page column: one column fewer
        n -= 1


# --------------------------------------------------------------------------
# calibration: stiffness, friction, pull
# --------------------------------------------------------------------------


def _yerr(spread: np.ndarray) -> np.ndarray | None:
    s = np.where(np.isfinite(spread), spread, 0.0)
    return s if s.any() else None


def stiffness_figure(table, *, title: str | None = None, offset_label: str = "offset") -> Figure:
    """k_x, k_y, k_z and the preload over pressure, one line per offset (double column, 2×2).

    Parameters
    ----------
    table : pandas.DataFrame or path-like
        A finger table (:func:`calibration.fingers.read_finger_table`).
    title : str, optional
    offset_label : str
        Legend prefix for the offsets (e.g. ``"vertical offset"``).

    Raises
    ------
    InputError
        Missing columns, an empty table.
    """
    if not isinstance(table, pd.DataFrame):
        from rotrack.calibration.fingers import read_finger_table

        table = read_finger_table(table)
    what = str(table.attrs.get("source", "finger table"))
    panels = [("k_x_N_per_mm", "k_x_spread_N_per_mm", "stiffness $k_x$ [N/mm]"),
              ("k_y_N_per_mm", "k_y_spread_N_per_mm", "stiffness $k_y$ [N/mm]"),
              ("k_z_N_per_mm", "k_z_spread_N_per_mm", "stiffness $k_z$ [N/mm]"),
              ("preload_N", "preload_spread_N", "preload $f_p = |f_y|$ [N]")]
    _need(table, ["offset_mm", "pressure_bar"] + [c for p in panels for c in p[:2]], what)
    with styled():
        fig = new_figure("double", 120.0)
        axes = fig.subplots(2, 2, sharex=True).ravel()
        offsets = sorted(table["offset_mm"].unique())
        for ax, (col, spread, label) in zip(axes, panels):
            for i, o in enumerate(offsets):
                g = table[table["offset_mm"] == o].sort_values("pressure_bar")
                ax.errorbar(_f(g["pressure_bar"]), _f(g[col]), yerr=_yerr(_f(g[spread])),
                            marker=_MARKERS[i % len(_MARKERS)], ms=3.5, label=f"{offset_label} {o:g} mm")
            ax.set_ylabel(label)
        for ax in axes[2:]:
            ax.set_xlabel("pressure [bar]")
        _letters(axes)
        h, lab = axes[0].get_legend_handles_labels()
        _legend_below(fig, h, lab, ncol=min(len(lab), 5))
        if title:
            fig.suptitle(title)
    return fig


def plot_stiffness(table, path: str | os.PathLike, *, title: str | None = None, offset_label: str = "offset",
                   formats: str | Iterable[str] | None = None) -> Path:
    """:func:`stiffness_figure` saved to ``path`` (format from its suffix, or ``formats``); returns the first file."""
    if formats is None:
        check_out(path)
    return save_figure(stiffness_figure(table, title=title, offset_label=offset_label), path, formats=formats)[0]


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


def friction_figure(summary: pd.DataFrame, *, reference_mu: float | None = None, title: str | None = None) -> Figure:
    """μ over pressure per parameter set, the min..max of the repeats shaded (single column).

    Parameters
    ----------
    summary : pandas.DataFrame
        The friction summary (``pressure_bar, mu, mu_min, mu_max`` and the
        metadata ``surface, contact_area_cm2, offset_axis, offset_mm`` where known).
    reference_mu : float or None
        A red dashed reference line (the paper draws μ = 0.6); None: none.
    """
    what = str(summary.attrs.get("source", "friction summary"))
    _need(summary, ["pressure_bar", "mu", "mu_min", "mu_max"], what)
    if not np.isfinite(_f(summary["pressure_bar"])).any():
        raise InputError(f"{what}: column 'pressure_bar' has no values (give a pressure log or pressure_bar)")
    keys = [k for k in ("surface", "contact_area_cm2", "offset_axis", "offset_mm") if k in summary.columns]
    with styled():
        fig = new_figure("single", 75.0)
        ax = fig.subplots()
        groups = summary.groupby(keys, dropna=False, sort=True) if keys else [((), summary)]
        for i, (key, g) in enumerate(groups):
            g = g.sort_values("pressure_bar")
            x, y = _f(g["pressure_bar"]), _f(g["mu"])
            label = _set_label(dict(zip(keys, key if isinstance(key, tuple) else (key,))))
            (ln,) = ax.plot(x, y, marker=_MARKERS[i % len(_MARKERS)], label=label)
            ax.fill_between(x, _f(g["mu_min"]), _f(g["mu_max"]), color=ln.get_color(), alpha=0.2, lw=0)
        if reference_mu is not None:
            ax.axhline(reference_mu, color="red", ls="--", lw=1, label=f"reference μ = {reference_mu:g}")
        ax.set_xlabel("pressure [bar]")
        ax.set_ylabel("friction coefficient $f_t/f_n$ [–]")
        h, lab = ax.get_legend_handles_labels()
        _legend_below(fig, h, lab, ncol=2)
        if title:
            fig.suptitle(title)
    return fig


def plot_friction(summary: pd.DataFrame, path: str | os.PathLike, *, reference_mu: float | None = None,
                  title: str | None = None, formats: str | Iterable[str] | None = None) -> Path:
    """:func:`friction_figure` saved to ``path``; returns the first file."""
    if formats is None:
        check_out(path)
    return save_figure(friction_figure(summary, reference_mu=reference_mu, title=title), path, formats=formats)[0]


def friction_phase_figure(trace: pd.DataFrame, fit: Any, *, reference_mu: float | None = None) -> Figure:
    """One slide: f_t and f_t/f_n over the robot's displacement, stick / transition / slide shaded.

    Parameters
    ----------
    trace : pandas.DataFrame
        ``displacement_mm, f_t_N, f_n_N`` of one slide (the F/T samples, the
        displacement since the slide's start).
    fit : mapping or object
        The run's analysis (:func:`calibration.friction.analyse_run`, or a
        row of the runs table): ``stick_end_mm``, ``slide_start_mm``,
        ``k_y_N_per_mm``, ``mu``.
    reference_mu : float or None
        Optional reference line (the paper's 0.6).

    Returns
    -------
    Figure
        Single column, two panels sharing the displacement axis: (a) f_t
        with the stick stiffness line, (b) f_t/f_n with μ.
    """
    _need(trace, ["displacement_mm", "f_t_N", "f_n_N"], "friction trace")

    def get(name):
        v = fit.get(name) if isinstance(fit, dict) else getattr(fit, name, None)
        if v is None and hasattr(fit, "__getitem__"):
            try:
                v = fit[name]
            except (KeyError, IndexError, TypeError):
                v = None
        if v is None:
            raise InputError(f"fit: no {name!r} (expected the run's analysis: stick_end_mm, slide_start_mm, "
                             "k_y_N_per_mm, mu)")
        return float(v)

    stick, slide, k_y, mu = get("stick_end_mm"), get("slide_start_mm"), get("k_y_N_per_mm"), get("mu")
    d, ft, fn = _f(trace["displacement_mm"]), _f(trace["f_t_N"]), _f(trace["f_n_N"])
    order = np.argsort(d, kind="stable")
    d, ft, fn = d[order], ft[order], fn[order]
    ratio = ft / np.where(np.abs(fn) > 1e-9, fn, np.nan)
    with styled():
        fig = new_figure("single", 95.0)
        ax1, ax2 = fig.subplots(2, 1, sharex=True)
        d0, d1 = float(np.nanmin(d)), float(np.nanmax(d))
        shades = (("stick", d0, stick, "#56B4E9"), ("transition", stick, slide, "0.75"), ("slide", slide, d1, "#E69F00"))
        for ax in (ax1, ax2):
            for name, a, b, c in shades:
                ax.axvspan(a, b, color=c, alpha=0.25, lw=0, label=f"{name} phase")
        ax1.plot(d, ft, color="k", lw=0.9, label="$f_t$ measured")
        s = d <= stick
        if s.any():
            f0 = float(np.polyval(np.polyfit(d[s], ft[s], 1), d0)) if s.sum() >= 2 else float(ft[0])
            xs = np.array([d0, slide])
            ax1.plot(xs, f0 + k_y * (xs - d0), color="#0072B2", ls="--", lw=1.0, label=f"$k_y$ = {k_y:.3g} N/mm")
        ax1.set_ylabel("tangential force $f_t$ [N]")
        ax2.plot(d, ratio, color="k", lw=0.9, label="$f_t/f_n$ measured")
        ax2.axhline(mu, color="#D55E00", lw=1.0, label=f"μ = {mu:.3g} (slide phase mean)")
        if reference_mu is not None:
            ax2.axhline(reference_mu, color="red", ls="--", lw=1.0, label=f"reference μ = {reference_mu:g}")
        ax2.set_ylabel("$f_t/f_n$ [–]")
        ax2.set_xlabel("robot displacement [mm]")
        _letters((ax1, ax2))
        _legend_below(fig, *_handles((ax1, ax2)), ncol=2)
    return fig


def pull_figure(df: pd.DataFrame, *, recommendation: Any = None, title: str | None = None,
                offset_label: str = "offset") -> Figure:
    """Measured pull force over pressure per offset, with the model's capacity (the paper's Fig. "max_grip_results").

    Error bars span ``pull_min_N``..``pull_max_N`` (the repeats) where
    present.  With a ``recommendation`` (:class:`analysis.optimize.Recommendation`)
    the model's capacity ``2 μ f_n`` of the stable candidates is drawn dashed
    per offset and the recommended grasp as a star.
    """
    if not isinstance(df, pd.DataFrame):
        raise InputError(f"plot_pull: expected a DataFrame of pull forces, got {type(df).__name__}")
    _need(df, ("offset_mm", "pressure_bar", "pull_N"), str(df.attrs.get("source", "pull table")))
    with styled():
        fig = new_figure("single", 80.0)
        ax = fig.subplots()
        colours = {}
        for i, (o, g) in enumerate(df.groupby("offset_mm", sort=True)):
            g = g.sort_values("pressure_bar")
            x, y = _f(g["pressure_bar"]), _f(g["pull_N"])
            yerr = None
            if "pull_min_N" in g.columns and "pull_max_N" in g.columns:
                lo, hi = np.nan_to_num(y - _f(g["pull_min_N"])), np.nan_to_num(_f(g["pull_max_N"]) - y)
                if lo.any() or hi.any():
                    yerr = np.vstack([lo, hi])
            c = f"C{i % 8}"
            colours[float(o)] = c
            ax.errorbar(x, y, yerr=yerr, marker=_MARKERS[i % len(_MARKERS)], color=c, label=f"{offset_label} {o:g} mm")
        if recommendation is not None:
            cand = recommendation.candidates
            for j, (o, g) in enumerate(cand.groupby("offset_mm", sort=True)):
                g = g[g["stable"]].sort_values("pressure_bar")
                if len(g) == 0:
                    continue
                c = colours.get(float(o), f"C{(len(colours) + j) % 8}")
                ax.plot(_f(g["pressure_bar"]), _f(g["capacity_N"]), ls="--", lw=1, color=c,
                        label=f"model $2\\mu f_n$, {o:g} mm (stable)")
            ax.plot([recommendation.pressure_bar], [recommendation.capacity_N], marker="*", ms=10, color="red",
                    ls="none", label=f"recommended: {recommendation.offset_mm:g} mm, {recommendation.pressure_bar:.3g} bar")
        ax.set_xlabel("pressure [bar]")
        ax.set_ylabel("max pull force $f_z$ [N]")
        ax.set_ylim(bottom=0)
        h, lab = ax.get_legend_handles_labels()
        _legend_below(fig, h, lab, ncol=2)
        if title:
            fig.suptitle(title)
    return fig


def plot_pull(df: pd.DataFrame, path: str | os.PathLike, *, recommendation: Any = None, title: str | None = None,
              offset_label: str = "offset", formats: str | Iterable[str] | None = None) -> Path:
    """:func:`pull_figure` saved to ``path``; returns the first file (complete or absent)."""
    if formats is None:
        check_out(path)
    fig = pull_figure(df, recommendation=recommendation, title=title, offset_label=offset_label)
    return save_figure(fig, path, formats=formats)[0]


# --------------------------------------------------------------------------
# the campaign: instabil_comparison, instabil_results, rest angle vs preload
# --------------------------------------------------------------------------


def condition_columns(df: pd.DataFrame) -> list[str]:
    """The ``condition_*`` columns of a summary or plateau table, in order."""
    return [c for c in df.columns if str(c).startswith("condition_")]


def group_labels(df: pd.DataFrame, group_by: Sequence[str] | None = None) -> pd.Series:
    """One label per row naming its grip condition (``finger red, offset_mm 10``); the experiment name without conditions."""
    cols = list(group_by) if group_by is not None else condition_columns(df)
    cols = [c if c in df.columns else f"condition_{c}" for c in cols]
    for c in cols:
        if c not in df.columns:
            raise InputError(f"group_by: no column {c!r}; the condition columns are {', '.join(condition_columns(df)) or 'none'}")
    if not cols:
        return df["name"].astype(str) if "name" in df.columns else pd.Series(["all"] * len(df), index=df.index)

    def one(row) -> str:
        parts = []
        for c in cols:
            v = row[c]
            if v is None or (isinstance(v, float) and math.isnan(v)):
                continue
            parts.append(_condition_text(c.removeprefix("condition_"), v))
        return ", ".join(parts) or "unspecified"

    return df.apply(one, axis=1) if len(df) else pd.Series([], dtype=object)


#: Unit suffixes of condition keys -> the unit written after the value.
_UNITS = {"_mm": "mm", "_bar": "bar", "_N": "N", "_deg": "°", "_cm2": "cm²", "_N_per_mm": "N/mm", "_s": "s"}


def _condition_text(key: str, v) -> str:
    """``offset_mm`` = 10 -> ``"offset 10 mm"``; ``finger`` = "red" -> ``"finger red"``."""
    unit = ""
    for suf in sorted(_UNITS, key=len, reverse=True):
        if key.endswith(suf) and len(key) > len(suf):
            key, unit = key[: -len(suf)], _UNITS[suf]
            break
    key = key.replace("_", " ")
    val = f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)
    return f"{key} {val}" + (f" {unit}" if unit else "")


def _styles(labels) -> dict:
    uniq = list(dict.fromkeys(labels))
    return {lab: (f"C{i % 8}", _MARKERS[i % len(_MARKERS)]) for i, lab in enumerate(uniq)}


def _bisector(ax, x, y) -> None:
    v = np.concatenate([np.asarray(x, float).ravel(), np.asarray(y, float).ravel()])
    v = v[np.isfinite(v)]
    lo, hi = (0.0, 1.0) if v.size == 0 else (float(v.min()), float(v.max()))
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi) * 0.1, 1.0)
    lo, hi = lo - pad, hi + pad
    ax.plot([lo, hi], [lo, hi], color="0.45", ls="--", lw=0.8, label="bisector (model = measured)", zorder=1)
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_aspect("equal", adjustable="box")


def _points(ax, x, y, labels, styles, *, errorbars: bool, unsettled=None) -> None:
    """Scatter by group; with ``errorbars`` the repeats of a group as mean with min..max bars.

    ``unsettled`` (bool per point, optional): rest angles whose plateau did
    not settle, drawn as open markers in the group's colour and never part
    of a group's mean; a group with only such points is named by them, and
    one grey open marker in the legend says what open means.  The
    bisector's extent covers every point.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    labels = np.asarray(labels, object)
    ok = np.isfinite(x) & np.isfinite(y)
    open_ = ok & (np.zeros(len(x), bool) if unsettled is None else np.asarray(unsettled, bool))
    for lab in dict.fromkeys(labels[ok]):
        m = ok & ~open_ & (labels == lab)
        c, mk = styles[lab]
        if errorbars and m.sum() > 1:
            mx, my = x[m].mean(), y[m].mean()
            ax.errorbar([mx], [my], xerr=[[mx - x[m].min()], [x[m].max() - mx]],
                        yerr=[[my - y[m].min()], [y[m].max() - my]], marker=mk, color=c, mec="k", mew=0.4,
                        ls="none", label=f"{lab} (n = {int(m.sum())})", zorder=3)
        elif m.any():
            ax.scatter(x[m], y[m], color=c, marker=mk, s=18, edgecolors="k", linewidths=0.4, label=lab, zorder=3)
        u = open_ & (labels == lab)
        if u.any():
            ax.scatter(x[u], y[u], facecolors="white", marker=mk, s=18, edgecolors=c, linewidths=0.9,
                       label=None if m.any() else lab, zorder=3)
    if open_.any():
        _not_settled_key(ax)
    _bisector(ax, x[ok], y[ok])
    if not ok.any():
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center", color="0.4")


def _sources(*frames) -> str:
    vals = []
    for df in frames:
        if df is not None and "preload_source" in df.columns:
            vals += [v for v in df["preload_source"] if isinstance(v, str) and v]
    vals = list(dict.fromkeys(vals))
    return ", ".join(vals) if vals else "none"


def instabil_comparison_figure(summary: pd.DataFrame, plateaus: pd.DataFrame, *, layout: str = "stacked",
                               group_by: Sequence[str] | None = None, errorbars: bool = False) -> Figure:
    """The paper's Fig. "instabil_comparison": model against measurement, bisector in each panel.

    (a) model instability preload f_p^i = k_t r against the preload (at
    θ = 0) measured at the 5° onset, N; (b) predicted slip angle θ_f against
    the measured |θ| at the slip, deg; (c) measured against model rest angle
    per plateau, deg.  Colour and marker by grip condition (``[conditions]``
    columns, or ``group_by``); the preload source is named in the panels.

    In (c) a plateau whose θ did not settle (``settled`` False in
    ``plateaus``) is an open marker of its group and the legend says "not
    settled" (only when there is one).  Nothing in the figure averages rest
    angles (``errorbars`` concerns (a), (b), (d)); the bisector spans every
    point, unsettled ones included, so none is off the axes.

    Parameters
    ----------
    summary : pandas.DataFrame
        The campaign summary (:func:`analysis.campaign.campaign_summary`).
    plateaus : pandas.DataFrame
        The per-plateau table (:func:`analysis.campaign.plateau_table`);
        its ``settled`` column, when present, marks the unsettled plateaus.
    layout : {"stacked", "2x2"}
        Three panels stacked in a single column, or 2×2 at double-column
        width (the fourth: f_p^s against the preload at the flip-out).
    group_by : sequence of str, optional
        Condition keys (with or without ``condition_``); default all.
    errorbars : bool
        Repeats of a condition as their mean with min..max bars.
    """
    if layout not in ("stacked", "2x2"):
        raise InputError(f"layout = {layout!r} is invalid: expected 'stacked' or '2x2'")
    _need(summary, ["name", "onset_preload_N", "predicted_instability_preload_N", "flipout_angle_deg",
                    "predicted_flipout_angle_deg"], "campaign summary")
    lab_s = group_labels(summary, group_by)
    lab_p = group_labels(plateaus, group_by) if len(plateaus) else pd.Series([], dtype=object)
    styles = _styles(list(lab_s) + list(lab_p))
    src = _sources(summary)
    with styled():
        if layout == "stacked":
            fig = new_figure("single", 215.0)
            axes = list(fig.subplots(3, 1))
        else:
            fig = new_figure("double", 165.0)
            axes = list(fig.subplots(2, 2).ravel())
        a, b, c = axes[:3]
        _points(a, _f(summary["onset_preload_N"]), _f(summary["predicted_instability_preload_N"]), lab_s, styles,
                errorbars=errorbars)
        a.set_xlabel(f"measured preload at onset (5°) [N]\n(preload from {src})")
        a.set_ylabel("model instability preload $f_p^i$ [N]")
        _points(b, _f(summary["flipout_angle_deg"]), _f(summary["predicted_flipout_angle_deg"]), lab_s, styles,
                errorbars=errorbars)
        b.set_xlabel("measured flip-out angle |θ| at slip [deg]")
        b.set_ylabel("predicted slip angle $\\theta_f$ [deg]")
        px = _f(plateaus["predicted_deg"]) if len(plateaus) else np.zeros(0)
        py = _f(plateaus["measured_deg"]) if len(plateaus) else np.zeros(0)
        _points(c, px, py, lab_p, styles, errorbars=False, unsettled=_unsettled_rows(plateaus))
        c.set_xlabel(f"model rest angle $\\theta_r$ [deg]\n(preload from {_sources(plateaus)})")
        c.set_ylabel("measured rest angle |θ| [deg]")
        if layout == "2x2":
            d = axes[3]
            have = "flipout_preload_N" in summary.columns and "predicted_slip_preload_N" in summary.columns
            _points(d, _f(summary["flipout_preload_N"]) if have else np.zeros(len(summary)) * np.nan,
                    _f(summary["predicted_slip_preload_N"]) if have else np.zeros(len(summary)) * np.nan,
                    lab_s, styles, errorbars=errorbars)
            d.set_xlabel("measured preload at flip-out [N]")
            d.set_ylabel("model slip preload $f_p^s$ [N]")
        _letters(axes)
        _legend_below(fig, *_handles(axes), ncol=2)
    return fig


def instabil_results_figure(plateaus: pd.DataFrame, summary: pd.DataFrame, curves: pd.DataFrame | None = None, *,
                            group_by: Sequence[str] | None = None) -> Figure:
    """The paper's Fig. "instabil_results": rest angle per pressure step, one panel per grip condition.

    Per experiment: the measured |θ| on each plateau (points), the model's
    θ_r over pressure (line, from ``curves``) and the flip-out (a cross at
    the flip-out pressure and |θ| at the slip).

    A plateau whose θ did not settle (``settled`` False) is an open marker
    of its experiment, off the experiment's thin line: the line joins the
    settled rest angles only (an unsettled θ is no rest angle, the line
    must not bend to it).  The legend says "not settled" when there is one.

    Parameters
    ----------
    plateaus : pandas.DataFrame
        ``name, pressure_bar, measured_deg`` (+ ``settled``, condition columns).
    summary : pandas.DataFrame
        ``name, flipout_pressure_bar, flipout_angle_deg`` (+ condition columns).
    curves : pandas.DataFrame, optional
        The model: ``name, pressure_bar, theta_r_deg``.
    """
    _need(summary, ["name", "flipout_pressure_bar", "flipout_angle_deg"], "campaign summary")
    # experiments with something to show (a failed one has neither plateaus nor a flip-out)
    have = summary["name"].isin(set(plateaus["name"]) if len(plateaus) else set()) | np.isfinite(
        _f(summary["flipout_angle_deg"]))
    summary = summary[have.to_numpy()]
    groups = group_labels(summary, group_by)
    names_by_group: dict[str, list[str]] = {}
    for n, g in zip(summary["name"], groups):
        names_by_group.setdefault(g, []).append(n)
    if not names_by_group:
        names_by_group = {"no experiments": []}
    n_panels = len(names_by_group)
    with styled():
        fig = new_figure("single", 28.0 + 52.0 * n_panels)
        axes = list(np.atleast_1d(fig.subplots(n_panels, 1, sharex=True, squeeze=False)[:, 0]))
        colours = {n: f"C{i % 8}" for i, n in enumerate(summary["name"])}
        any_open = False
        for ax, (group, names) in zip(axes, names_by_group.items()):
            for j, n in enumerate(names):
                col = colours[n]
                mk = _MARKERS[j % len(_MARKERS)]
                if curves is not None and len(curves):
                    cv = curves[curves["name"] == n].sort_values("pressure_bar")
                    if len(cv):
                        ax.plot(_f(cv["pressure_bar"]), _f(cv["theta_r_deg"]), color=col, ls="--", lw=0.9,
                                label="model $\\theta_r$")
                p = plateaus[plateaus["name"] == n] if len(plateaus) else plateaus
                if len(p):
                    px, py, u = _f(p["pressure_bar"]), np.abs(_f(p["measured_deg"])), _unsettled_rows(p)
                    label = f"{n}: measured rest angle"
                    if not u.all():
                        ax.plot(px[~u], py[~u], color=col, marker=mk, ls="-", lw=0.6, label=label)
                    if u.any():
                        any_open = True
                        ax.plot(px[u], py[u], color=col, marker=mk, mfc="white", mew=0.9, ls="none",
                                label=label if u.all() else None)
                row = summary[summary["name"] == n].iloc[0]
                fp, fa = _f([row["flipout_pressure_bar"]])[0], _f([row["flipout_angle_deg"]])[0]
                if np.isfinite(fp) and np.isfinite(fa):
                    # an experiment without a rest angle is named by its flip-out (else its colour is nowhere)
                    ax.plot([fp], [abs(fa)], marker="X", ms=7, color=col, mec="k", mew=0.5, ls="none",
                            label="flip-out (|θ| at slip)" if len(p) else f"{n}: flip-out only (|θ| at slip)")
            ax.set_ylabel("rest angle |θ| [deg]")
            ax.set_title(group, loc="right", fontsize=MIN_FONT_PT)
            ax.set_ylim(bottom=0)
        if any_open:
            _not_settled_key(axes[-1])  # last: the legend's final entry
        axes[-1].set_xlabel("pressure [bar]")
        if n_panels > 1:
            _letters(axes)
        _legend_below(fig, *_handles(axes), ncol=2)
    return fig


def rest_angle_preload_figure(*, radius_mm: float, k_n_N_per_mm: float, k_t_N_per_mm: float,
                              k_n_values: Sequence[float] | None = None, k_t_values: Sequence[float] | None = None,
                              mu: float | None = None, measured: pd.DataFrame | None = None,
                              preload_max_N: float | None = None) -> Figure:
    """The model's rest angle θ_r(f_p) for varied k_n (a) and k_t (b), with measured rest angles.

    Parameters
    ----------
    radius_mm, k_n_N_per_mm, k_t_N_per_mm : float
        The reference grip; each panel varies one stiffness, the other fixed.
    k_n_values, k_t_values : sequence of float, optional
        Default: the reference × (0.5, 0.75, 1, 1.5, 2).
    mu : float, optional
        With μ, the slip point of each curve (θ_r = θ_f at f_p^s) is marked.
    measured : pandas.DataFrame, optional
        ``preload_N, measured_deg`` per plateau (the plateau table), drawn in
        both panels as crosses; a plateau whose θ did not settle (``settled``
        False) as an open diamond, "not settled" in the legend.  The y range
        covers both.
    preload_max_N : float, optional
        Right end of the preload axis; default ``2 k_n r``.
    """
    from rotrack import model as mdl

    kn0, kt0, r = float(k_n_N_per_mm), float(k_t_N_per_mm), float(radius_mm)
    kns = list(k_n_values) if k_n_values is not None else [kn0 * f for f in (0.5, 0.75, 1.0, 1.5, 2.0)]
    kts = list(k_t_values) if k_t_values is not None else [kt0 * f for f in (0.5, 0.75, 1.0, 1.5, 2.0)]
    params = {("k_n", v): mdl.FingerParams(v, kt0, 0.0 if mu is None else float(mu), r) for v in kns}
    params.update({("k_t", v): mdl.FingerParams(kn0, v, 0.0 if mu is None else float(mu), r) for v in kts})
    meas_f = _f(measured["preload_N"]) if measured is not None and len(measured) else np.zeros(0)
    meas_t = np.abs(_f(measured["measured_deg"])) if measured is not None and len(measured) else np.zeros(0)
    meas_u = _unsettled_rows(measured)
    if preload_max_N is not None:
        top = float(preload_max_N)
    else:  # the region where the curves rise: up to past the last slip (or 2 k_t r without mu), and the data
        ends = [mdl.slip_preload(p) if mu is not None else 2.0 * mdl.instability_preload(p) for p in params.values()]
        top = 1.25 * max(ends + [float(np.nanmax(meas_f)) if np.isfinite(meas_f).any() else 0.0])
    fp = np.linspace(0.0, top, 600)
    with styled():
        fig = new_figure("double", 90.0)
        axes = list(fig.subplots(1, 2, sharey=True))
        th_top = 0.0
        for ax, vary, values in ((axes[0], "k_n", kns), (axes[1], "k_t", kts)):
            ref = kn0 if vary == "k_n" else kt0
            for i, v in enumerate(values):
                p = params[(vary, v)]
                th = np.asarray(mdl.rest_angle_deg(p, fp), float)
                (ln,) = ax.plot(fp, th, color=f"C{i % 8}",
                                label=f"${vary}$ = {v:.3g} N/mm" + (" (reference)" if math.isclose(v, ref) else ""))
                if mu is not None:
                    fs = mdl.slip_preload(p)
                    ts = float(mdl.rest_angle_deg(p, fs))
                    if math.isfinite(ts) and fs <= top:
                        th_top = max(th_top, ts)
                        ax.plot([fs], [ts], marker="o", ms=4, mfc="white", color=ln.get_color(), ls="none")
            if mu is not None:
                ax.plot([], [], marker="o", ms=4, mfc="white", color="k", ls="none",
                        label=f"slip, $\\theta_r = \\theta_f$ (μ = {mu:g})")
            if meas_f.size:
                if not meas_u.all():
                    ax.plot(meas_f[~meas_u], meas_t[~meas_u], ls="none", marker="x", color="k", ms=4,
                            label="measured rest angles")
                if meas_u.any():  # open circles are the slip points here: open diamonds
                    ax.plot(meas_f[meas_u], meas_t[meas_u], ls="none", marker="D", ms=3.5, mfc="white", mec="k",
                            mew=0.8, label="measured, not settled")
                th_top = max(th_top, float(np.nanmax(meas_t)) if np.isfinite(meas_t).any() else 0.0)
            ax.set_xlabel("preload $f_p$ [N]")
            other = f"$k_t$ = {kt0:.3g}" if vary == "k_n" else f"$k_n$ = {kn0:.3g}"
            ax.set_title(f"varied ${vary}$; {other} N/mm, r = {r:g} mm", loc="right", fontsize=MIN_FONT_PT)
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, fontsize=MIN_FONT_PT)
        axes[0].set_ylabel("rest angle $\\theta_r$ [deg]")
        axes[0].set_ylim(0, min(90.0, 1.8 * th_top) if th_top > 0 else 90.0)
        _letters(axes)
    return fig


# --------------------------------------------------------------------------
# one experiment
# --------------------------------------------------------------------------


def _ev(events, key):
    """An event from an Events object or an events.json dict (as a dict)."""
    v = getattr(events, key, None) if not isinstance(events, dict) else events.get(key)
    if v is None:
        return None
    if isinstance(v, dict):
        return v
    if isinstance(v, (list, tuple)):
        return [x if isinstance(x, dict) else x.to_dict() for x in v]
    return v.to_dict()


def experiment_figure(synced: pd.DataFrame, events, *, model_theta_r: pd.DataFrame | None = None,
                      title: str | None = None) -> Figure:
    """One experiment over video time: θ, pressure, force; onset, rest angles and flip-out marked.

    Parameters
    ----------
    synced : pandas.DataFrame
        The synced table (``time_s, theta_deg, status``, ``pressure_bar``,
        ``normal_N`` and, from a finger table without F/T, ``preload_N``).
    events : Events or dict
        :class:`analysis.results.Events` (or the events.json dict).
    model_theta_r : pandas.DataFrame, optional
        ``time_s, theta_r_deg``: the model's rest angle per frame (|θ|;
        drawn with the sign of the measured rotation).
    title : str, optional

    Notes
    -----
    Each rest angle is a thick green bar over its settle window at the
    window's median θ; a plateau whose θ did not settle (``settled`` False)
    is a dashed, lighter bar with its own legend entry ("not settled",
    only when there is one).

    Returns
    -------
    Figure
        Double column, three panels sharing the time axis.
    """
    _need(synced, ["time_s", "theta_deg"], "synced table")
    t = _f(synced["time_s"])
    th = _f(synced["theta_deg"])
    onset, flip, rest = _ev(events, "onset"), _ev(events, "flipout"), _ev(events, "rest_angles") or []
    fin = th[np.isfinite(th)]
    sign = 1.0 if fin.size == 0 or np.median(fin[np.abs(fin) >= 0.5 * np.nanmax(np.abs(fin))]) >= 0 else -1.0
    with styled():
        fig = new_figure("double", 130.0)
        ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True, height_ratios=(2.0, 1.0, 1.2))
        ax1.plot(t, th, color="k", lw=0.9, label="θ measured")
        if model_theta_r is not None and len(model_theta_r):
            ax1.plot(_f(model_theta_r["time_s"]), sign * _f(model_theta_r["theta_r_deg"]), color="#0072B2", ls="--",
                     lw=0.9, label="model $\\theta_r$ at the measured preload")
        named = set()
        for ra in rest:
            w0 = ra["end_time_s"] - (ra["end_s"] - ra["window_start_s"])
            settled = ra.get("settled") is not False  # absent (an old events.json): drawn as before
            label = "rest angle (settle window median)" if settled else "rest angle, not settled (θ still drifting)"
            ax1.plot([w0, ra["end_time_s"]], [ra["theta_deg"]] * 2, color="#009E73", lw=3.0, solid_capstyle="butt",
                     dash_capstyle="butt", ls="-" if settled else (0, (1.5, 0.8)), alpha=0.8 if settled else 0.45,
                     label=None if label in named else label)
            named.add(label)
        for ax in (ax1, ax2, ax3):
            if onset is not None:
                ax.axvline(onset["time_s"], color="#E69F00", ls=":", lw=1.0,
                           label=f"onset (|θ| ≥ 5°), frame {onset['frame']}" if ax is ax1 else None)
            if flip is not None:
                ax.axvline(flip["slip_time_s"], color="#D55E00", ls="-.", lw=1.0,
                           label=f"flip-out: slip at {flip['slip_time_s']:.3f} s ({flip['slip_time_from']})"
                           if ax is ax1 else None)
        if flip is not None and flip.get("theta_at_slip_deg") is not None:
            ax1.plot([flip["slip_time_s"]], [flip["theta_at_slip_deg"]], marker="X", ms=7, color="#D55E00", mec="k",
                     mew=0.5, ls="none", label=f"θ at slip = {flip['theta_at_slip_deg']:.2f}°")
        ax1.set_ylabel("θ [deg]")
        p = _f(synced["pressure_bar"]) if "pressure_bar" in synced.columns else np.full(len(t), np.nan)
        ax2.plot(t, p, color="#0072B2", lw=0.9, label="pressure")
        ax2.set_ylabel("pressure [bar]")
        fn = _f(synced["normal_N"]) if "normal_N" in synced.columns else np.full(len(t), np.nan)
        if np.isfinite(fn).any():
            ax3.plot(t, fn, color="0.35", lw=0.9, label="normal force $f_n$ (F/T sensor)")
        if "preload_N" in synced.columns and np.isfinite(_f(synced["preload_N"])).any():
            ax3.plot(t, _f(synced["preload_N"]), color="#CC79A7", lw=0.9, ls="--",
                     label="preload $f_p$ (finger table at the pressure)")
        if not np.isfinite(fn).any() and "preload_N" not in synced.columns:
            ax3.text(0.5, 0.5, "no F/T log", transform=ax3.transAxes, ha="center", va="center", color="0.4")
            ax3.plot([], [])
        ax3.set_ylabel("force [N]")
        ax3.set_xlabel("video time [s]")
        _letters((ax1, ax2, ax3))
        _legend_below(fig, *_handles((ax1, ax2, ax3)), ncol=3)
        if title:
            fig.suptitle(title)
    return fig
