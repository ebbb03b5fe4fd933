"""A campaign: many experiments processed by :func:`analysis.batch.run_batch`, summarised together.

- :func:`campaign_summary` -- one row per experiment: the grasp parameters
  and grip conditions (from the manifest) beside the measured and predicted
  onset, flip-out and rest angles, each preload with its source, the
  tracking quality and the sync (read from each experiment's output files,
  so it works as well for experiments skipped as up to date);
- :func:`plateau_table` -- one row per pressure plateau of every experiment
  (measured vs model rest angle: the values behind panel (c));
- :func:`model_curves` -- the model's rest angle θ_r over pressure per
  experiment (the curves of Fig. "instabil_results");
- :func:`run_campaign` -- the batch, then ``summary.csv``, ``plateaus.csv``,
  the figures (:mod:`analysis.figures`: ``instabil_comparison``,
  ``instabil_results``, ``rest_angle_preload`` as PDF and PNG) and
  ``campaign.rrd`` in one folder.

Columns and units: docs/batch.md; names: docs/conventions.md.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import pandas as pd

from rotrack.analysis.batch import BatchReport, BatchRow, run_batch
from rotrack.errors import InputError
from rotrack.fileio import atomic_open

__all__ = [
    "SUMMARY_COLUMNS",
    "PLATEAU_COLUMNS",
    "CURVE_COLUMNS",
    "CONDITION_PREFIX",
    "campaign_summary",
    "plateau_table",
    "model_curves",
    "theta_over_pressure",
    "write_summary_csv",
    "write_plateaus_csv",
    "write_campaign_figures",
    "run_campaign",
    "campaign_dir",
    "campaign_recommendations",
    "CAMPAIGN_OUTPUTS",
]

#: Prefix of the grip-condition columns copied from each manifest's ``[conditions]``.
CONDITION_PREFIX = "condition_"

#: The fixed columns of :func:`campaign_summary`, in order; the ``condition_<key>`` columns follow them.
SUMMARY_COLUMNS = (
    "name", "status", "manifest", "out_dir",
    # grasp parameters (manifest)
    "radius_mm", "model_source", "k_n_N_per_mm", "k_t_N_per_mm", "mu", "finger_table", "friction_table",
    "offset_mm", "axis", "marker_colour", "onset_threshold_deg", "preload_source",
    # onset (events.json)
    "onset_frame", "onset_time_s", "onset_theta_deg", "onset_pressure_bar", "onset_normal_N",
    "onset_preload_N", "predicted_instability_preload_N", "predicted_onset_pressure_bar",
    # flip-out
    "flipout_frame", "flipout_time_s", "flipout_pressure_bar", "flipout_normal_N", "flipout_preload_N",
    "predicted_slip_preload_N", "flipout_method", "flipout_slip_time_s", "flipout_slip_time_from",
    "flipout_angle_deg", "predicted_flipout_angle_deg",
    # rest angles
    "n_plateaus", "n_plateaus_unsettled", "rest_angle_error_deg", "rest_angle_max_error_deg",
    # tracking and sync (theta.csv, synced.csv, manifest)
    "n_frames", "duration_s", "tracked_fraction", "measured_fraction",
    "sync_method", "video_start_s", "sync_confidence",
)

#: The fixed columns of :func:`plateau_table` (``condition_<key>`` columns follow).
PLATEAU_COLUMNS = ("name", "plateau", "pressure_bar", "normal_N", "preload_N", "preload_source", "measured_deg",
                   "predicted_deg", "error_deg", "settled")

#: Columns of :func:`model_curves`.
CURVE_COLUMNS = ("name", "pressure_bar", "preload_N", "theta_r_deg")

_TEXT = ("name", "status", "manifest", "out_dir", "model_source", "finger_table", "friction_table", "axis",
         "marker_colour", "preload_source", "flipout_method", "flipout_slip_time_from", "sync_method")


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


def _attr(obj, *names) -> Any:
    for n in names:
        if obj is None:
            return None
        obj = getattr(obj, n, None)
    return obj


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
    from rotrack.analysis.results import read_events_json

    row: dict[str, Any] = {c: math.nan for c in SUMMARY_COLUMNS}
    row.update(name=name if name is not None else manifest.parent.name, status=status, manifest=str(manifest),
               out_dir=None if out_dir is None else str(out_dir))
    for c in _TEXT[4:]:
        row[c] = None
    try:
        exp = load_experiment(manifest)
    except InputError:
        return row
    out_dir = out_dir if out_dir is not None else exp.root / "results"
    row.update(name=exp.name, out_dir=str(out_dir), radius_mm=_num(exp.object.radius_mm),
               onset_threshold_deg=float(exp.onset.threshold_deg))
    for k, v in exp.conditions:
        row[CONDITION_PREFIX + k] = v
    colour = exp.markers.colour
    row["marker_colour"] = "red" if colour is None else (colour.name if isinstance(colour, Path) else str(colour))
    m = exp.model
    if m is not None:
        row.update(model_source="finger_table" if m.finger_table is not None else "constants",
                   k_n_N_per_mm=_num(m.k_n), k_t_N_per_mm=_num(m.k_t), mu=_num(m.mu),
                   finger_table=None if m.finger_table is None else str(m.finger_table),
                   friction_table=None if m.friction_table is None else str(m.friction_table),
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
    try:
        events = read_events_json(ev_path)
    except InputError:
        row["status"] = "outputs unreadable (process again)"
        return row
    on, fo, comp = events.onset, events.flipout, events.comparison
    row.update(
        preload_source=_attr(comp, "preload_source"),
        onset_frame=_num(_attr(on, "frame")), onset_time_s=_num(_attr(on, "time_s")),
        onset_theta_deg=_num(_attr(on, "theta_deg")), onset_pressure_bar=_num(_attr(on, "pressure_bar")),
        onset_normal_N=_num(_attr(on, "normal_N")), onset_preload_N=_num(_attr(on, "preload_N")),
        predicted_instability_preload_N=_num(_attr(comp, "onset_preload", "predicted")),
        predicted_onset_pressure_bar=_num(_attr(comp, "onset_pressure", "predicted")),
        flipout_frame=_num(_attr(fo, "frame")), flipout_time_s=_num(_attr(fo, "time_s")),
        flipout_pressure_bar=_num(_attr(fo, "pressure_bar")), flipout_normal_N=_num(_attr(fo, "normal_N")),
        flipout_preload_N=_num(_attr(fo, "preload_N")),
        predicted_slip_preload_N=_num(_attr(comp, "flipout_preload", "predicted")),
        flipout_method=_attr(fo, "method"), flipout_slip_time_s=_num(_attr(fo, "slip_time_s")),
        flipout_slip_time_from=_attr(fo, "slip_time_from"),
        flipout_angle_deg=abs(_num(None if fo is None else fo.angle_deg)),
        predicted_flipout_angle_deg=_num(_attr(comp, "flipout_angle", "predicted")),
    )
    rest = [] if comp is None else comp.rest_angles
    row["n_plateaus"] = len(events.rest_angles)
    # a plateau where θ was still drifting has no rest angle yet: its error is not the model's
    unsettled = {r.plateau for r in events.rest_angles if not r.settled}
    row["n_plateaus_unsettled"] = len(unsettled)
    errs = np.array([abs(_num(r.error_deg)) for r in rest if r.plateau not in unsettled], float)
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


def _condition_columns(rows: list[dict]) -> list[str]:
    cols: list[str] = []
    for r in rows:
        for k in r:
            if k.startswith(CONDITION_PREFIX) and k not in cols:
                cols.append(k)
    return cols


def campaign_summary(results) -> pd.DataFrame:
    """One row per experiment: :data:`SUMMARY_COLUMNS`, then ``condition_<key>`` per ``[conditions]`` key (units: docs/batch.md).

    Parameters
    ----------
    results : BatchReport, BatchRows, manifests / experiment folders, or (manifest, out_dir) pairs
        Experiments whose outputs (``events.json``, ``theta.csv``,
        ``synced.csv``) are read from their output folder (the batch's, or
        ``results/`` beside the manifest).  A failed experiment keeps its
        row with its manifest's parameters and empty measurements.
    """
    rows = [_experiment_row(*it) for it in _items(results)]
    cols = list(SUMMARY_COLUMNS) + _condition_columns(rows)
    df = pd.DataFrame(rows, columns=cols)
    for c in ("onset_frame", "flipout_frame", "n_plateaus", "n_plateaus_unsettled", "n_frames"):
        df[c] = df[c].astype("Int64")
    return df


def _conditions_of(summary: pd.DataFrame) -> dict[str, dict]:
    cc = [c for c in summary.columns if str(c).startswith(CONDITION_PREFIX)]
    return {n: {c: v for c, v in zip(cc, vals)} for n, vals in zip(summary["name"], summary[cc].itertuples(index=False))}


def plateau_table(summary: pd.DataFrame) -> pd.DataFrame:
    """Per plateau of every experiment: :data:`PLATEAU_COLUMNS` and the experiment's ``condition_*`` columns.

    ``normal_N`` is the sensor's median normal force over the settle window
    (empty without an F/T log), ``preload_N`` the preload at θ = 0 the model
    was given and ``preload_source`` where it came from; ``measured_deg`` is
    |θ|, ``predicted_deg`` the model's θ_r.  (The values behind Fig.
    "instabil_comparison" (c); written as ``plateaus.csv``.)
    """
    from rotrack.analysis.results import read_events_json

    conds = _conditions_of(summary)
    cc = [c for c in summary.columns if str(c).startswith(CONDITION_PREFIX)]
    rows = []
    for name, od, st in summary[["name", "out_dir", "status"]].itertuples(index=False):
        if od is None or st == "failed" or not isinstance(od, str):
            continue
        p = Path(od) / "events.json"
        if not p.is_file():
            continue
        try:
            ev = read_events_json(p)
        except InputError:
            continue
        if ev.comparison is None:
            by_plateau = {}
        else:
            by_plateau = {r.plateau: r for r in ev.comparison.rest_angles}
        for ra in ev.rest_angles:
            c = by_plateau.get(ra.plateau)
            rows.append({"name": name, "plateau": ra.plateau, "pressure_bar": _num(ra.pressure_bar),
                         "normal_N": _num(ra.normal_N), "preload_N": _num(ra.preload_N),
                         "preload_source": ra.preload_source, "measured_deg": abs(_num(ra.theta_deg)),
                         "predicted_deg": _num(None if c is None else c.predicted_deg),
                         "error_deg": _num(None if c is None else c.error_deg), "settled": bool(ra.settled),
                         **conds.get(name, {})})
    return pd.DataFrame(rows, columns=list(PLATEAU_COLUMNS) + cc)


def model_curves(summary: pd.DataFrame, plateaus: pd.DataFrame | None = None, *, n: int = 120) -> pd.DataFrame:
    """The model's rest angle θ_r over pressure per experiment: :data:`CURVE_COLUMNS`.

    With a finger table the preload, k_n and k_t come from the table over
    its pressure range; with constants the preload over pressure is the
    experiment's measured plateau preloads (linear between them, no
    extrapolation).  Up to the flip-out pressure (or the last plateau).
    """
    from rotrack import model as mdl
    from rotrack.analysis.compare import GripModel
    from rotrack.analysis.manifest import load_experiment

    plateaus = plateau_table(summary) if plateaus is None else plateaus
    rows = []
    for r in summary.itertuples(index=False):
        if r.status == "failed" or not isinstance(r.manifest, str):
            continue
        try:
            exp = load_experiment(r.manifest)
            if exp.model is None:
                continue
            grip = GripModel(exp)
        except InputError:
            continue
        pl = plateaus[plateaus["name"] == r.name] if len(plateaus) else plateaus
        top = _num(r.flipout_pressure_bar)
        if grip.curve is not None:
            lo, hi = grip.curve.pressure_min_bar, grip.curve.pressure_max_bar
            if len(pl):
                lo = max(lo, float(np.nanmin(_f(pl["pressure_bar"]))) - 0.05)
            if math.isfinite(top):
                hi = min(hi, top)
            P = np.linspace(lo, hi, n) if hi > lo else np.array([])
            F = grip.table_preload(P)
        else:
            ok = pl[np.isfinite(_f(pl["preload_N"])) & np.isfinite(_f(pl["pressure_bar"]))] if len(pl) else pl
            if len(ok) < 2:
                continue
            ok = ok.sort_values("pressure_bar")
            P = np.linspace(float(ok["pressure_bar"].iloc[0]), float(ok["pressure_bar"].iloc[-1]), n)
            F = np.interp(P, _f(ok["pressure_bar"]), _f(ok["preload_N"]))
        for p, f in zip(P, F):
            prm = grip.params(p, need_mu=False)
            if prm is None or not math.isfinite(f) or f < 0:
                continue
            rows.append({"name": r.name, "pressure_bar": float(p), "preload_N": float(f),
                         "theta_r_deg": float(mdl.rest_angle_deg(prm, f))})
    return pd.DataFrame(rows, columns=list(CURVE_COLUMNS))


def _f(x) -> np.ndarray:
    return pd.to_numeric(pd.Series(x), errors="coerce").to_numpy(dtype=float)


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


def write_plateaus_csv(df: pd.DataFrame, path: str | os.PathLike) -> Path:
    """Write :func:`plateau_table` atomically (``campaign/plateaus.csv``; same layout as summary.csv)."""
    return write_summary_csv(df, path)


# --------------------------------------------------------------------------
# figures and the campaign
# --------------------------------------------------------------------------


def write_campaign_figures(summary: pd.DataFrame, out: str | os.PathLike, *, plateaus: pd.DataFrame | None = None,
                           curves: pd.DataFrame | None = None, formats: str | Iterable[str] = ("pdf", "png"),
                           errorbars: bool = False) -> tuple[Path, ...]:
    """The campaign's figures (:mod:`analysis.figures`) into folder ``out``, each in ``formats``.

    ``instabil_comparison`` (a–c, stacked at single-column width),
    ``instabil_results`` (rest angle per pressure step, one panel per grip
    condition) and, when a model with constant k_n, k_t was used and plateaus
    have preloads, ``rest_angle_preload`` (θ_r(f_p) for varied k_n, k_t with
    the measured rest angles).
    """
    from rotrack.analysis import figures as F  # the only module importing matplotlib

    out = Path(out)
    plateaus = plateau_table(summary) if plateaus is None else plateaus
    curves = model_curves(summary, plateaus) if curves is None else curves
    written: list[Path] = []
    written += F.save_figure(F.instabil_comparison_figure(summary, plateaus, errorbars=errorbars),
                             out / "instabil_comparison", formats=formats)
    written += F.save_figure(F.instabil_results_figure(plateaus, summary, curves), out / "instabil_results",
                             formats=formats)
    const = summary[(summary["model_source"] == "constants") & np.isfinite(_f(summary["k_n_N_per_mm"]))
                    & np.isfinite(_f(summary["k_t_N_per_mm"])) & np.isfinite(_f(summary["radius_mm"]))]
    if len(const):
        fin = plateaus[np.isfinite(_f(plateaus["preload_N"]))] if len(plateaus) else plateaus
        mu = _f(const["mu"])
        fig = F.rest_angle_preload_figure(
            radius_mm=float(np.median(_f(const["radius_mm"]))), k_n_N_per_mm=float(np.median(_f(const["k_n_N_per_mm"]))),
            k_t_N_per_mm=float(np.median(_f(const["k_t_N_per_mm"]))),
            mu=float(np.median(mu[np.isfinite(mu)])) if np.isfinite(mu).any() else None, measured=fin)
        written += F.save_figure(fig, out / "rest_angle_preload", formats=formats)
    return tuple(written)


#: The files ``run_campaign`` writes into the campaign folder (besides run.json and recommendation*.txt).
#: The files ``run_campaign`` writes (besides ``run.json`` and the recommendations).
CAMPAIGN_OUTPUTS = ("summary.csv", "plateaus.csv") + tuple(
    f"{stem}.{fmt}" for stem in ("instabil_comparison", "instabil_results", "rest_angle_preload")
    for fmt in ("pdf", "png", "svg")) + ("campaign.rrd",)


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
    from rotrack.analysis.optimize import format_recommendation, friction_mu, recommend_grip

    groups: dict[tuple, list[str]] = {}
    for row in report.rows:
        try:
            exp = load_experiment(row.path)
        except InputError:
            continue
        m = exp.model
        if m is not None and m.finger_table is not None:
            mu_key = m.mu if m.friction_table is None else (str(m.friction_table), exp.condition("surface"))
            groups.setdefault((str(m.finger_table), exp.object.radius_mm, mu_key, m.axis), []).append(exp.name)
    out = []
    for k, ((table, r, mu, axis), names) in enumerate(sorted(groups.items(), key=lambda kv: str(kv[0]))):
        try:
            if isinstance(mu, tuple):  # mu per pressure from the friction table, for the condition's surface
                mu = friction_mu(mu[0], **({} if mu[1] is None else {"surface": mu[1]}))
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
    formats: str | Iterable[str] = ("pdf", "png"),
) -> tuple[BatchReport, pd.DataFrame]:
    """Batch-process every experiment under ``root`` and summarise the campaign.

    Writes ``out/summary.csv``, ``out/plateaus.csv``, the figures of
    :func:`write_campaign_figures` in ``formats``, ``out/campaign.rrd`` and
    the grip recommendations (:func:`campaign_recommendations`) as one
    output set with its ``run.json`` (default ``out``: :func:`campaign_dir`).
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
    from rotrack.analysis.figures import check_formats
    from rotrack.analysis.manifest import experiment_inputs, load_experiment
    from rotrack.analysis.outputs import OutputSet

    formats = check_formats(formats)
    root = Path(root)
    out = campaign_dir(root, out)
    inputs = []
    for mf in find_experiments(root):
        try:
            inputs += experiment_inputs(load_experiment(mf))
        except InputError:
            inputs.append(mf)  # the batch reports it; its manifest is still an input here
    params = {"root": os.path.abspath(root), "batch_out": None if batch_out is None else os.path.abspath(batch_out),
              "force": force, "recording": recording, "formats": formats}
    with OutputSet(out, names=CAMPAIGN_OUTPUTS, inputs=inputs, command="batch", parameters=params,
                   what="--campaign-out") as outset:
        report = run_batch(root, out=batch_out, workers=workers, force=force, executor=executor, scheduler=scheduler,
                           progress=progress)
        summary = campaign_summary(report)
        d = outset.dir
        write_summary_csv(summary, d / "summary.csv")
        plateaus = plateau_table(summary)
        write_plateaus_csv(plateaus, d / "plateaus.csv")
        write_campaign_figures(summary, d, plateaus=plateaus, formats=formats)
        if recording:
            from rotrack.analysis.viewer import write_campaign_recording  # the only module importing rerun

            write_campaign_recording(d / "campaign.rrd", summary, plateaus=plateaus,
                                     curves=theta_over_pressure(summary))
        for name, text in campaign_recommendations(report):
            with atomic_open(d / name, "w") as fh:
                fh.write(text + "\n")
        for r in report.rows:
            if r.status == "failed":
                outset.warn(f"{r.name}: failed: {r.reason}")
    return report, summary
