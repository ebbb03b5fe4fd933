"""A campaign: many experiments processed by :func:`analysis.batch.run_batch`, summarised together.

- :func:`campaign_summary` -- one row per experiment: the grasp parameters
  (from the manifest) beside the measured and predicted onset, flip-out and
  rest angles, the tracking quality and the sync (read from each
  experiment's output files, so it works as well for experiments skipped as
  up to date);
- :func:`plateau_table` -- one row per pressure plateau of every experiment
  (measured vs model rest angle);
- :func:`plot_instabil_comparison` -- the paper's Fig. "instabil_comparison":
  (a) model instability preload vs the preload measured at the 5° onset,
  (b) predicted vs measured flip-out angle, (c) measured vs model rest
  angle, each with the bisector;
- :func:`plot_instabil_results` -- the paper's Fig. "instabil_results": θ
  over pressure per grip condition, the flip-out marked;
- :func:`run_campaign` -- the batch, then ``summary.csv``, the two PNGs
  and ``campaign.rrd`` in one folder.

Columns and units: docs/batch.md.  Figures use matplotlib's Agg backend on
:class:`~matplotlib.figure.Figure` objects and are written atomically.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Iterable

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from rotrack.analysis.figures import save_png  # noqa: E402

from rotrack.analysis.batch import BatchReport, BatchRow, run_batch  # noqa: E402
from rotrack.errors import InputError  # noqa: E402
from rotrack.fileio import atomic_open  # noqa: E402

__all__ = [
    "SUMMARY_COLUMNS",
    "campaign_summary",
    "plateau_table",
    "write_summary_csv",
    "plot_instabil_comparison",
    "plot_instabil_results",
    "run_campaign",
    "campaign_dir",
    "campaign_recommendations",
    "CAMPAIGN_OUTPUTS",
]

#: The columns of :func:`campaign_summary`, in order (units: docs/batch.md).
SUMMARY_COLUMNS = (
    "name", "status", "manifest", "out_dir",
    # grasp parameters (manifest)
    "radius_mm", "model_source", "k_n_N_per_mm", "k_t_N_per_mm", "mu", "finger_table", "offset_mm", "axis",
    "marker_colour", "onset_threshold_deg",
    # onset (events.json)
    "onset_frame", "onset_time_s", "onset_theta_deg", "onset_pressure_bar", "onset_normal_force_N",
    "onset_preload_N", "predicted_instability_preload_N", "predicted_onset_pressure_bar",
    # flip-out
    "flipout_frame", "flipout_time_s", "flipout_pressure_bar", "flipout_normal_force_N", "flipout_method",
    "flipout_angle_deg", "predicted_flipout_angle_deg",
    # rest angles
    "n_plateaus", "rest_angle_error_deg", "rest_angle_max_error_deg",
    # tracking and sync (theta.csv, synced.csv, manifest)
    "n_frames", "duration_s", "tracked_fraction", "measured_fraction",
    "sync_method", "video_start_s", "sync_confidence",
)



# --------------------------------------------------------------------------
# reading one experiment's outputs
# --------------------------------------------------------------------------


def _items(results) -> list[tuple[str | None, Path, Path | None, str]]:
    """(name, manifest, out_dir, status) for a BatchReport, BatchRows, manifests / folders, or (manifest, out_dir) pairs."""
    if isinstance(results, BatchReport):
        results = results.rows
    if isinstance(results, (str, os.PathLike, BatchRow)):
        results = [results]
    items = []
    for r in results:
        if isinstance(r, BatchRow):
            items.append((r.name, Path(r.path), None if r.out_dir is None else Path(r.out_dir), r.status))
        elif isinstance(r, tuple) and len(r) == 2:
            items.append((None, Path(r[0]), Path(r[1]), "outputs"))
        else:
            p = Path(r)
            mf = p / "experiment.toml" if p.is_dir() else p
            items.append((None, mf, None, "outputs"))
    return items


def _num(x) -> float:
    if x is None:
        return math.nan
    try:
        x = float(x)
    except (TypeError, ValueError):
        return math.nan
    return x if math.isfinite(x) else math.nan


def _get(d: dict | None, *keys) -> Any:
    for k in keys:
        if not isinstance(d, dict):
            return None
        d = d.get(k)
    return d


def _sync_info(exp, out_dir: Path, synced: pd.DataFrame | None) -> tuple[str | None, float, float]:
    """(method, video_start_s, confidence): the manifest's mode; "auto" re-estimated from theta.csv and the logs."""
    mode = exp.sync.mode
    start = math.nan
    if synced is not None and len(synced) and "log_time_s" in synced.columns:
        d = (synced["log_time_s"] - synced["time_s"]).to_numpy(float)
        d = d[np.isfinite(d)]
        if d.size:
            start = float(np.median(d))
    if mode is None:
        return None, start, math.nan
    if mode != "auto":
        return mode, start, math.nan
    try:  # the estimate is not stored: redo it from the outputs (no video decoding)
        from rotrack.analysis.outputs import read_theta_csv
        from rotrack.analysis.sync import SyncParams, estimate_offset

        theta = read_theta_csv(out_dir / "theta.csv")
        params = SyncParams() if exp.sync.search_s is None else SyncParams(search_s=exp.sync.search_s)
        est = estimate_offset(theta, pressure_log=exp.pressure.read() if exp.pressure else None,
                              ft_log=exp.force.read() if exp.force else None, markers=theta, params=params)
        return f"auto ({est.method})", start, float(est.confidence)
    except (InputError, OSError, ValueError):
        return "auto", start, math.nan


def _experiment_row(name, manifest: Path, out_dir: Path | None, status: str) -> dict:
    from rotrack.analysis.manifest import load_experiment

    row: dict[str, Any] = {c: math.nan for c in SUMMARY_COLUMNS}
    row.update(name=name if name is not None else manifest.parent.name, status=status, manifest=str(manifest),
               out_dir=None if out_dir is None else str(out_dir))
    for c in ("model_source", "finger_table", "axis", "marker_colour", "flipout_method", "sync_method"):
        row[c] = None
    try:
        exp = load_experiment(manifest)
    except InputError:
        return row
    out_dir = out_dir if out_dir is not None else exp.root / "results"
    row.update(name=exp.name, out_dir=str(out_dir), radius_mm=_num(exp.object.radius_mm),
               onset_threshold_deg=float(exp.onset.threshold_deg))
    colour = exp.markers.colour
    row["marker_colour"] = "red" if colour is None else (colour.name if isinstance(colour, Path) else str(colour))
    m = exp.model
    if m is not None:
        row.update(model_source="finger_table" if m.finger_table is not None else "constants",
                   k_n_N_per_mm=_num(m.k_n), k_t_N_per_mm=_num(m.k_t), mu=_num(m.mu),
                   finger_table=None if m.finger_table is None else str(m.finger_table),
                   offset_mm=_num(m.offset_mm), axis=m.axis)
    if status == "failed":
        return row  # outputs, if any, are from an older run
    ev_path, th_path, sy_path = out_dir / "events.json", out_dir / "theta.csv", out_dir / "synced.csv"
    if not ev_path.is_file():
        row["status"] = "no outputs" if status == "outputs" else status
        return row
    from rotrack.analysis.outputs import verify_outputs

    if verify_outputs(out_dir) is None:  # no run.json: a run that never finished (analysis.outputs)
        row["status"] = "incomplete outputs"
        return row
    events = json.loads(ev_path.read_text(encoding="utf-8"))
    on, fo, comp = events.get("onset"), events.get("flipout"), events.get("comparison") or {}
    row.update(
        onset_frame=_num(_get(on, "frame")), onset_time_s=_num(_get(on, "time_s")),
        onset_theta_deg=_num(_get(on, "theta_deg")), onset_pressure_bar=_num(_get(on, "pressure_bar")),
        onset_normal_force_N=_num(_get(on, "preload_N")),
        onset_preload_N=_num(_get(comp, "onset_preload", "measured")),
        predicted_instability_preload_N=_num(_get(comp, "onset_preload", "predicted")),
        predicted_onset_pressure_bar=_num(_get(comp, "onset_pressure", "predicted")),
        flipout_frame=_num(_get(fo, "frame")), flipout_time_s=_num(_get(fo, "time_s")),
        flipout_pressure_bar=_num(_get(fo, "pressure_bar")), flipout_normal_force_N=_num(_get(fo, "preload_N")),
        flipout_method=_get(fo, "method"),
        flipout_angle_deg=_num(_get(comp, "flipout_angle", "measured")) if comp else abs(_num(_get(fo, "theta_deg"))),
        predicted_flipout_angle_deg=_num(_get(comp, "flipout_angle", "predicted")),
    )
    rest = comp.get("rest_angles") or []
    row["n_plateaus"] = len(events.get("rest_angles") or [])
    errs = np.array([abs(_num(r.get("measured_deg")) - _num(r.get("predicted_deg"))) for r in rest], float)
    errs = errs[np.isfinite(errs)]
    if errs.size:
        row["rest_angle_error_deg"] = float(errs.mean())
        row["rest_angle_max_error_deg"] = float(errs.max())
    if th_path.is_file():
        th = pd.read_csv(th_path, usecols=["frame", "time_s", "theta_deg", "status"])
        n = len(th)
        row["n_frames"] = n
        if n:
            st = th["status"].astype(str)
            row["tracked_fraction"] = float((st == "tracked").mean())
            row["measured_fraction"] = float(st.isin(["tracked", "interpolated"]).mean())
            row["duration_s"] = float(th["time_s"].iloc[-1] - th["time_s"].iloc[0])
    synced = pd.read_csv(sy_path, usecols=lambda c: c in ("time_s", "log_time_s")) if sy_path.is_file() else None
    row["sync_method"], row["video_start_s"], row["sync_confidence"] = _sync_info(exp, out_dir, synced)
    return row


def campaign_summary(results) -> pd.DataFrame:
    """One row per experiment, columns :data:`SUMMARY_COLUMNS` (units in docs/batch.md).

    Parameters
    ----------
    results : BatchReport, BatchRows, manifests / experiment folders, or (manifest, out_dir) pairs
        Experiments whose outputs (``events.json``, ``theta.csv``,
        ``synced.csv``) are read from their output folder (the batch's, or
        ``results/`` beside the manifest).  A failed experiment keeps its
        row with its manifest's parameters and empty measurements.
    """
    rows = [_experiment_row(*it) for it in _items(results)]
    df = pd.DataFrame(rows, columns=list(SUMMARY_COLUMNS))
    for c in ("onset_frame", "flipout_frame", "n_plateaus", "n_frames"):
        df[c] = df[c].astype("Int64")
    return df


def plateau_table(summary: pd.DataFrame) -> pd.DataFrame:
    """Per plateau of every experiment: ``name, pressure_bar, preload_N, measured_deg, predicted_deg, error_deg``."""
    rows = []
    for name, od, st in summary[["name", "out_dir", "status"]].itertuples(index=False):
        if od is None or st == "failed" or not isinstance(od, str):
            continue
        p = Path(od) / "events.json"
        if not p.is_file():
            continue
        comp = json.loads(p.read_text(encoding="utf-8")).get("comparison") or {}
        for r in comp.get("rest_angles") or []:
            rows.append({"name": name, "pressure_bar": _num(r.get("pressure_bar")), "preload_N": _num(r.get("preload_N")),
                         "measured_deg": _num(r.get("measured_deg")), "predicted_deg": _num(r.get("predicted_deg")),
                         "error_deg": _num(r.get("error_deg"))})
    return pd.DataFrame(rows, columns=["name", "pressure_bar", "preload_N", "measured_deg", "predicted_deg", "error_deg"])


def theta_over_pressure(summary: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Per experiment, from its synced.csv: ``pressure_bar, theta_deg`` of the held phase (to the flip-out frame)."""
    curves = {}
    for row in summary.itertuples(index=False):
        if row.status == "failed" or not isinstance(row.out_dir, str):
            continue
        p = Path(row.out_dir) / "synced.csv"
        if not p.is_file():
            continue
        s = pd.read_csv(p, usecols=lambda c: c in ("frame", "theta_deg", "pressure_bar"))
        if "pressure_bar" not in s.columns:
            continue
        if not pd.isna(row.flipout_frame):
            s = s[s["frame"] <= int(row.flipout_frame)]
        s = s[np.isfinite(s["theta_deg"]) & np.isfinite(s["pressure_bar"])]
        curves[row.name] = s[["pressure_bar", "theta_deg"]].reset_index(drop=True)
    return curves


def write_summary_csv(df: pd.DataFrame, path: str | os.PathLike) -> Path:
    """Write the summary atomically (comma separated, empty = not available, 6 significant digits)."""
    path = Path(path)
    with atomic_open(path, "w", newline="") as fh:
        df.to_csv(fh, index=False, float_format="%.6g")
    return path


# --------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------


_save = save_png


def _bisector(ax, x, y) -> None:
    v = np.concatenate([np.asarray(x, float), np.asarray(y, float)])
    v = v[np.isfinite(v)]
    lo, hi = (0.0, 1.0) if v.size == 0 else (float(v.min()), float(v.max()))
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi) * 0.1, 1.0)
    lo, hi = lo - pad, hi + pad
    ax.plot([lo, hi], [lo, hi], color="0.4", ls="--", lw=1.0, label="bisector", zorder=1)
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_aspect("equal", adjustable="box")


def _scatter(ax, x, y, names, colours, title, xlabel, ylabel, empty_note="no data") -> None:
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    _bisector(ax, x[ok], y[ok])
    ax.scatter(x[ok], y[ok], c=[colours[i] for i in np.flatnonzero(ok)], s=28, zorder=3, edgecolors="k", linewidths=0.4)
    if ok.sum() <= 12:
        for xi, yi, n in zip(x[ok], y[ok], np.asarray(names, object)[ok]):
            ax.annotate(str(n), (xi, yi), textcoords="offset points", xytext=(4, 3), fontsize=6.5)
    if not ok.any():
        ax.text(0.5, 0.5, empty_note, transform=ax.transAxes, ha="center", va="center", color="0.4")
    ax.set_title(title, fontsize=10, loc="left")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, lw=0.4, alpha=0.5)


def _colours(names) -> dict:
    names = list(dict.fromkeys(names))
    cmap = matplotlib.colormaps["tab10" if len(names) <= 10 else "viridis"]
    return {n: cmap(i % 10 if len(names) <= 10 else i / max(1, len(names) - 1)) for i, n in enumerate(names)}


def plot_instabil_comparison(summary: pd.DataFrame, path: str | os.PathLike, *,
                             plateaus: pd.DataFrame | None = None) -> Path:
    """The paper's Fig. "instabil_comparison" over all experiments (PNG, atomic).

    (a) model instability preload f_p^i = k_t r against the preload
    measured at the onset (|θ| = 5°, at θ = 0, N); (b) predicted slip angle
    θ_f against the measured flip-out angle |θ| (deg); (c) measured against
    model rest angle per plateau (deg).  Each panel has the bisector.
    """
    plateaus = plateau_table(summary) if plateaus is None else plateaus
    col = _colours(summary["name"])
    fig = Figure(figsize=(10.5, 3.7), layout="constrained")
    axs = fig.subplots(1, 3)
    names = summary["name"].to_numpy(object)
    _scatter(axs[0], summary["onset_preload_N"], summary["predicted_instability_preload_N"], names,
             [col[n] for n in names], "(a) instability preload",
             "measured preload at onset (5°) [N]", "model instability preload $f_p^i$ [N]")
    _scatter(axs[1], summary["flipout_angle_deg"], summary["predicted_flipout_angle_deg"], names,
             [col[n] for n in names], "(b) flip-out angle", "measured flip-out angle [deg]",
             "predicted slip angle $\\theta_f$ [deg]")
    pn = plateaus["name"].to_numpy(object)
    _scatter(axs[2], plateaus["predicted_deg"], plateaus["measured_deg"], [""] * len(pn),
             [col.get(n, "C0") for n in pn], "(c) rest angle", "model rest angle $\\theta_r$ [deg]",
             "measured rest angle [deg]")
    return _save(fig, Path(path))


def plot_instabil_results(summary: pd.DataFrame, path: str | os.PathLike, *,
                          curves: dict[str, pd.DataFrame] | None = None) -> Path:
    """The paper's Fig. "instabil_results": θ over pressure per grip condition, the flip-out marked (PNG, atomic).

    One line per experiment (held phase, from its synced.csv), labelled
    with its name and grasp parameters; a cross at the flip-out (pressure,
    θ on the last held frame); the onset threshold as a dotted line.
    """
    curves = theta_over_pressure(summary) if curves is None else curves
    col = _colours(summary["name"])
    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    ax = fig.subplots()
    for row in summary.itertuples(index=False):
        c = curves.get(row.name)
        if c is None or c.empty:
            continue
        label = row.name
        if not pd.isna(row.k_t_N_per_mm):
            label += f" (k_t {row.k_t_N_per_mm:g} N/mm, r {row.radius_mm:g} mm)"
        elif isinstance(row.finger_table, str):
            label += f" (offset {row.offset_mm:g} mm, axis {row.axis})"
        ax.plot(c["pressure_bar"], c["theta_deg"], lw=1.2, color=col[row.name], label=label)
        if not pd.isna(row.flipout_frame) and not pd.isna(row.flipout_pressure_bar):
            th = c["theta_deg"].iloc[-1]
            ax.plot([row.flipout_pressure_bar], [th], marker="X", ms=8, color=col[row.name], mec="k", mew=0.5,
                    ls="none")
    thr = summary["onset_threshold_deg"].dropna()
    if len(thr):
        t = float(thr.iloc[0])
        ax.axhline(t, color="0.5", ls=":", lw=0.9)
        ax.axhline(-t, color="0.5", ls=":", lw=0.9)
    ax.plot([], [], marker="X", ls="none", color="0.3", label="flip-out")
    ax.set_xlabel("pressure [bar]")
    ax.set_ylabel("θ [deg]")
    ax.set_title("rotation over pressure per grip condition", fontsize=10, loc="left")
    ax.grid(True, lw=0.4, alpha=0.5)
    if curves:
        ax.legend(fontsize=6.5, loc="best")
    else:
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center", color="0.4")
    return _save(fig, Path(path))


# --------------------------------------------------------------------------
# the campaign
# --------------------------------------------------------------------------


#: The files ``run_campaign`` writes into the campaign folder (besides run.json and recommendation*.txt).
CAMPAIGN_OUTPUTS = ("summary.csv", "instabil_comparison.png", "instabil_results.png", "campaign.rrd")


def campaign_dir(root: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """The campaign folder: ``out``, or ``campaign/`` in ``root`` (in the manifest's folder when ``root`` is a manifest)."""
    if out is not None:
        return Path(out)
    root = Path(root)
    return (root.parent if root.is_file() else root) / "campaign"


def campaign_recommendations(report: BatchReport) -> list[tuple[str, str]]:
    """Grip recommendations for the finger tables the campaign's manifests use: (file name, text) pairs.

    One per (finger table, radius, mu, axis) used by any experiment,
    ``recommendation.txt`` when there is one, else ``recommendation_1.txt``
    ... (sorted by table); experiments with model constants give none (the
    recommendation needs the table over pressure and offset).  A table that
    gives no recommendation says why in its text.
    """
    from rotrack.analysis.manifest import load_experiment
    from rotrack.analysis.optimize import format_recommendation, recommend_grip

    groups: dict[tuple, list[str]] = {}
    for row in report.rows:
        try:
            exp = load_experiment(row.path)
        except InputError:
            continue
        m = exp.model
        if m is not None and m.finger_table is not None:
            groups.setdefault((str(m.finger_table), exp.object.radius_mm, m.mu, m.axis), []).append(exp.name)
    out = []
    for k, ((table, r, mu, axis), names) in enumerate(sorted(groups.items())):
        try:
            text = format_recommendation(recommend_grip(table, radius_mm=r, mu=mu, axis=axis))
        except InputError as exc:
            text = f"no recommendation for {table}: {exc}"
        name = "recommendation.txt" if len(groups) == 1 else f"recommendation_{k + 1}.txt"
        out.append((name, f"grip recommendation for {', '.join(names)}:\n{text}"))
    return out


def run_campaign(
    root: str | os.PathLike,
    *,
    out: str | os.PathLike | None = None,
    workers: int | None = None,
    force: bool = False,
    executor: Any = None,
    scheduler: str | None = None,
    batch_out: str | os.PathLike | None = None,
    progress=None,
    recording: bool = True,
) -> tuple[BatchReport, pd.DataFrame]:
    """Batch-process every experiment under ``root`` and summarise the campaign.

    Writes ``out/summary.csv``, ``out/instabil_comparison.png``,
    ``out/instabil_results.png``, ``out/campaign.rrd`` and the grip
    recommendations (:func:`campaign_recommendations`) as one output set
    with its ``run.json`` (default ``out``: :func:`campaign_dir`).
    ``batch_out`` is :func:`run_batch`'s ``out`` (the experiments' outputs;
    default ``results/`` beside each manifest); the other arguments are
    :func:`run_batch`'s.  The campaign folder is checked and locked before
    the batch starts (a second campaign run into it at once is refused).

    Returns
    -------
    (BatchReport, DataFrame)
        The batch report and the summary (:func:`campaign_summary`).
    """
    from rotrack.analysis.batch import find_experiments
    from rotrack.analysis.manifest import experiment_inputs, load_experiment
    from rotrack.analysis.outputs import OutputSet

    root = Path(root)
    out = campaign_dir(root, out)
    inputs = []
    for mf in find_experiments(root):
        try:
            inputs += experiment_inputs(load_experiment(mf))
        except InputError:
            inputs.append(mf)  # the batch reports it; its manifest is still an input here
    params = {"root": os.path.abspath(root), "batch_out": None if batch_out is None else os.path.abspath(batch_out),
              "force": force, "recording": recording}
    with OutputSet(out, names=CAMPAIGN_OUTPUTS, inputs=inputs, command="batch", parameters=params,
                   what="--campaign-out") as outset:
        report = run_batch(root, out=batch_out, workers=workers, force=force, executor=executor, scheduler=scheduler,
                           progress=progress)
        summary = campaign_summary(report)
        d = outset.dir
        write_summary_csv(summary, d / "summary.csv")
        plateaus = plateau_table(summary)
        curves = theta_over_pressure(summary)
        plot_instabil_comparison(summary, d / "instabil_comparison.png", plateaus=plateaus)
        plot_instabil_results(summary, d / "instabil_results.png", curves=curves)
        if recording:
            from rotrack.analysis.viewer import write_campaign_recording  # the only module importing rerun

            write_campaign_recording(d / "campaign.rrd", summary, plateaus=plateaus, curves=curves)
        for name, text in campaign_recommendations(report):
            with atomic_open(d / name, "w") as fh:
                fh.write(text + "\n")
        for r in report.rows:
            if r.status == "failed":
                outset.warn(f"{r.name}: failed: {r.reason}")
    return report, summary
