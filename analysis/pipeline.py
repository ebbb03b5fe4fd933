"""``rotrack process``: one experiment folder in, synced θ(t), events, model comparison and a recording out.

Stages (each a plain function on DataFrames, see the modules named):

1. manifest (:mod:`analysis.manifest`) → tracker parameters;
2. track the video (:func:`tracker.track.track_video`) → ``theta.csv``;
3. read the logs (:mod:`calibration.logs`), find ``video_start``
   (fixed, container metadata, or estimated: :mod:`analysis.sync`);
4. one row per frame with pressure and forces (:func:`analysis.sync.build_synced`)
   → ``synced.csv``;
5. events: onset, flip-out, rest angles per pressure plateau
   (:mod:`analysis.events`);
6. the model's predictions beside the measurements (:mod:`rotrack.model`)
   → ``events.json``;
7. the rerun recording (:mod:`analysis.viewer`) → ``recording.rrd``.

The outputs are written as one set (:class:`analysis.outputs.OutputSet`):
checked against the inputs and locked before any work, staged, moved into
place together with ``run.json`` (files, sizes, sha256, inputs, version,
parameters, warnings) last.  The inputs are only read.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
import pandas as pd

from rotrack.analysis import events as ev
from rotrack import model as mdl
from rotrack.analysis.manifest import Experiment, experiment_inputs, load_experiment
from rotrack.analysis.outputs import OutputSet, table_path, write_table, write_theta_table
from rotrack.analysis.sync import SyncEstimate, SyncParams, build_synced, estimate_offset
from rotrack.errors import InputError
from rotrack.calibration.fingers import FingerCurve, finger_params_at, predicted_onset_pressure, read_finger_table
from rotrack.fileio import atomic_open
from rotrack.calibration.logs import coverage_warnings
from rotrack.calibration.plane import load_point_map
from rotrack.tracker.markers import SeededTracking, choose_tracking, track_markers
from rotrack.tracker.series import TrackSummary
from rotrack.tracker.track import TrackParams
from rotrack.tracker.video import probe

if TYPE_CHECKING:
    from rotrack.progress import ProgressLike

__all__ = ["ProcessResult", "process_experiment", "tracker_params", "model_section"]

EVENTS_KEYS = ("onset", "flipout", "rest_angles", "model", "comparison")
#: The files ``process`` writes into its output folder (besides ``run.json``, see analysis.outputs).
PROCESS_OUTPUTS = ("theta.csv", "synced.csv", "theta.parquet", "synced.parquet", "events.json", "recording.rrd",
                   "overlay.mp4")


@dataclass(frozen=True)
class ProcessResult:
    """What :func:`process_experiment` wrote and found."""

    experiment: Experiment
    out_dir: Path
    theta_csv: Path
    synced_csv: Path
    events_json: Path
    recording: Path | None
    track: TrackSummary
    video_start_s: float | None
    sync: SyncEstimate | None
    events: dict
    warnings: tuple[str, ...] = ()
    overlay: object = None  # analysis.overlay.OverlaySummary when overlay.mp4 was written

    def text(self) -> str:
        """A short summary for a person."""
        e = self.events
        lines = [f"experiment {self.experiment.name}: {self.track.text()}"]
        if self.sync is not None:
            lines.append(
                f"sync (auto, {self.sync.method}): video_start = {self.sync.video_start_s:.3f} s "
                f"± {self.sync.uncertainty_s:.3f} s, confidence {self.sync.confidence:.2f}"
            )
        elif self.video_start_s is not None:
            lines.append(f"sync: video_start = {self.video_start_s:.3f} s on the log clock")
        for key, label in (("onset", "onset"), ("flipout", "flip-out")):
            v = e.get(key)
            if v is None:
                lines.append(f"{label}: none")
            else:
                lines.append(
                    f"{label}: frame {v['frame']} (t = {v['time_s']:.3f} s), theta {v['theta_deg']:.2f} deg, "
                    f"pressure {_fmt(v.get('pressure_bar'), 'bar')}, preload {_fmt(v.get('preload_N'), 'N')}"
                )
        lines.append(f"rest angles: {len(e['rest_angles'])} plateau(s)")
        c = e.get("comparison")
        if c:
            for k, v in c.items():
                if isinstance(v, dict) and "predicted" in v:
                    lines.append(f"model vs measured, {k}: {_fmt(v['predicted'], v['unit'])} vs {_fmt(v['measured'], v['unit'])}")
        lines.append(f"outputs in {self.out_dir}")
        if self.recording is not None:
            lines.append(f"open the recording with: rerun {self.recording}")
        return "\n".join(lines)


def _fmt(x, unit: str) -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g} {unit}"


#: [markers] key of each tracker field (messages name the key the value came from).
MARKER_KEYS = {"seed": "[markers] seed", "seed_frame": "[markers] seed_frame", "template_px": "[markers] template_px",
               "colour": "[markers] colour", "roi": "[markers] roi", "n_dots": "[markers] dots"}


def tracker_params(exp: Experiment) -> TrackParams | SeededTracking:
    """Tracker set-up from the manifest's ``[markers]`` and ``[calibration]`` (:func:`tracker.markers.choose_tracking`).

    Raises
    ------
    InputError
        Naming the manifest and the key, e.g. ``experiment.toml: [markers] dots = 1 is invalid: ...``.
    """
    m, cal = exp.markers, exp.calibration
    seeded = m.seed is not None
    return choose_tracking(seed=list(m.seed) if seeded else None, seed_frame=m.seed_frame if seeded else None,
                           template_px=m.template_px if seeded else None, colour=m.colour, roi=m.roi, n_dots=m.dots,
                           point_map=load_point_map(cal.camera, cal.plane), names=MARKER_KEYS,
                           prefix=f"{exp.manifest_path}: ")


def _video_start(exp: Experiment, theta: pd.DataFrame, pressure, ft) -> tuple[float | None, SyncEstimate | None]:
    mode = exp.sync.mode
    if mode is None:
        return None, None
    if mode == "fixed":
        return float(exp.sync.video_start), None
    if mode == "metadata":
        info = probe(exp.video)
        if info.creation_time is None:
            raise InputError(f"{exp.video}: [sync] video_start = \"metadata\" but the video has no creation_time tag")
        start = info.creation_time.timestamp()
        for df, key in ((pressure, "[pressure]"), (ft, "[force]")):
            if df is not None and float(df["log_time_s"].iloc[0]) < 1e8:
                raise InputError(
                    f"{exp.manifest_path}: [sync] video_start = \"metadata\" needs absolute (ISO) log times, "
                    f"but the {key} log's times start at {float(df['log_time_s'].iloc[0]):.3f} s; set time_format = \"iso\" or give video_start"
                )
        return start, None
    params = SyncParams() if exp.sync.search_s is None else SyncParams(search_s=exp.sync.search_s)
    est = estimate_offset(theta, pressure_log=pressure, ft_log=ft, markers=theta, params=params)
    return est.video_start_s, est


def _finite(x) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


class _Fingers:
    """Finger parameters and preload for the model, from constants or a finger table.

    ``at(event)`` gives ``(FingerParams, f_p)`` for an event or plateau dict
    (with ``pressure_bar``, ``preload_N``, ``theta_deg``), or None when the
    model cannot be evaluated there.  Constants: f_p is recovered from the
    measured normal force (:func:`rotrack.model.preload_from_normal_N`).  Table: k_n, k_t and
    f_p are the table's values at the event's pressure.
    """

    def __init__(self, exp: Experiment) -> None:
        cfg = exp.model
        self.mu, self.r = cfg.mu, exp.object.radius_mm
        self.curve = None
        self.const = None
        if cfg.finger_table is not None:
            self.curve = FingerCurve.from_table(read_finger_table(cfg.finger_table), offset_mm=cfg.offset_mm,
                                                axis=cfg.axis)
        else:
            self.const = mdl.FingerParams(cfg.k_n, cfg.k_t, cfg.mu, self.r)

    def params(self, pressure_bar) -> mdl.FingerParams | None:
        if self.const is not None:
            return self.const
        P = _finite(pressure_bar)
        if P is None or not self.curve.pressure_min_bar <= P <= self.curve.pressure_max_bar:
            return None
        pt = finger_params_at(self.curve, P, mu=self.mu, radius_mm=self.r)
        return mdl.FingerParams(**pt.params_kwargs())

    def at(self, ev: dict | None) -> tuple[mdl.FingerParams, float] | None:
        if ev is None:
            return None
        p = self.params(ev.get("pressure_bar"))
        if p is None:
            return None
        if self.curve is not None:
            f = _finite(self.curve.preload_N(float(ev["pressure_bar"])))
        elif _finite(ev.get("preload_N")) is None or _finite(ev.get("theta_deg")) is None:
            f = None
        else:
            f = float(mdl.preload_from_normal_N(p, ev["preload_N"], ev["theta_deg"]))
        return None if f is None else (p, f)

    def table_preload(self, pressure_bar: np.ndarray) -> np.ndarray:
        return np.asarray(self.curve.preload_N(np.asarray(pressure_bar, float)), float)


def model_section(
    exp: Experiment, synced: pd.DataFrame, events: dict, fingers: "_Fingers | None" = None
) -> tuple[dict | None, dict | None, pd.DataFrame | None]:
    """The ``model`` and ``comparison`` parts of events.json and the predicted θ_r(t).

    Measured angles are compared by magnitude: the model predicts |θ| (the
    object may turn either way).  The model's inputs are preloads at θ = 0:
    with constant ``k_n``, ``k_t`` recovered from the measured normal force
    (:func:`rotrack.model.preload_from_normal_N`); with a finger table, the table's preload
    at the pressure.  Returns (None, None, None) without ``[model]``.
    """
    if exp.model is None:
        return None, None, None
    fingers = fingers or _Fingers(exp)
    r = exp.object.radius_mm
    if fingers.const is not None:
        model = mdl.predictions(fingers.const)
        model["source"] = "constants"
    else:
        c = fingers.curve
        model = {"source": "finger_table", "finger_table": str(exp.model.finger_table), "offset_mm": exp.model.offset_mm,
                 "axis": exp.model.axis, "mu": exp.model.mu, "radius_mm": r,
                 "pressure_range_bar": [c.pressure_min_bar, c.pressure_max_bar],
                 "predicted_onset_pressure_bar": predicted_onset_pressure(c, radius_mm=r)}
    plateaus = []
    for row in events["rest_angles"]:
        pf = fingers.at(row)
        plateaus.append({"pressure_bar": row.get("pressure_bar"), **({} if pf is None else mdl.predictions(*pf))})
    model["plateaus"] = plateaus

    comparison: dict = {}
    on = events.get("onset")
    pf_on = fingers.at(on)
    if fingers.const is not None:
        pred_on = model["instability_preload_N"]
    else:
        p_on = model["predicted_onset_pressure_bar"]
        pred_on = None if p_on is None else _finite(fingers.curve.k_t(p_on) * r)
        comparison["onset_pressure"] = {
            "unit": "bar",
            "predicted": p_on,
            "measured": None if on is None else _finite(on.get("pressure_bar")),
            "what": "pressure where the table's preload(P) first reaches k_t(P) r vs the pressure on the onset frame",
        }
    comparison["onset_preload"] = {
        "unit": "N",
        "predicted": pred_on,
        "measured": None if pf_on is None else pf_on[1],
        "what": "instability preload f_p^i = k_t r vs the preload (at theta = 0) on the onset frame",
    }
    fo = events.get("flipout")
    pf_fo = fingers.at(fo)
    comparison["flipout_angle"] = {
        "unit": "deg",
        "predicted": None if pf_fo is None else _finite(mdl.slip_angle_deg(*pf_fo)),
        "measured": None if fo is None else abs(fo["theta_deg"]),
        "what": "slip angle theta_f at the flip-out preload vs |theta| on the last held frame",
    }
    rows = []
    for row in events["rest_angles"]:
        pf = fingers.at(row)
        pred = None if pf is None else _finite(mdl.rest_angle_deg(*pf))
        meas = abs(row["theta_deg"])
        rows.append(
            {
                "pressure_bar": row.get("pressure_bar"),
                "preload_N": None if pf is None else pf[1],
                "predicted_deg": pred,
                "measured_deg": meas,
                "error_deg": None if pred is None else meas - pred,
            }
        )
    comparison["rest_angles"] = rows

    # the model's rest angle over the video, frame by frame
    tr = np.full(len(synced), np.nan)
    for k, row in enumerate(synced[["pressure_bar", "preload_N", "theta_deg"]].to_dict("records")):
        pf = fingers.at(row)
        if pf is not None:
            tr[k] = mdl.rest_angle_deg(*pf)
    theta_r = None
    if np.isfinite(tr).any():
        theta_r = pd.DataFrame({"time_s": synced["time_s"].to_numpy(float), "theta_r_deg": tr})
    return model, comparison, theta_r


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return _finite(o)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def _clean(o):
    """NaN → None recursively (JSON has no NaN)."""
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (float, np.floating)):
        return _finite(o)
    return o


def write_events_json(events: dict, path: Path) -> Path:
    """Write events.json with exactly the keys of :data:`EVENTS_KEYS` (format: docs/events-json.md)."""
    missing = [k for k in EVENTS_KEYS if k not in events]
    if missing or len(events) != len(EVENTS_KEYS):
        raise ValueError(f"events: keys {sorted(events)}, expected exactly {EVENTS_KEYS}")
    with atomic_open(path, "w") as fh:
        json.dump(_clean({k: events[k] for k in EVENTS_KEYS}), fh, indent=2, default=_json_default, allow_nan=False)
        fh.write("\n")
    return path


def _track(exp: Experiment, tracking, progress) -> tuple[pd.DataFrame, TrackSummary]:
    """Track the experiment's video with the set-up of :func:`tracker_params` (dots, or ``seed`` markers)."""
    try:
        return track_markers(exp.video, tracking, progress=progress)
    except InputError as exc:
        # the tracker names its CLI options; process takes them from the manifest
        msg = re.sub(r"check --colour, --roi and --dots",
                     f"check [markers] colour, roi and dots in {exp.manifest_path}", str(exc))
        raise InputError(msg) from None


def process_experiment(
    path: str | Path,
    *,
    out_dir: str | Path | None = None,
    progress: "ProgressLike" = None,
    recording: bool = True,
    say: Callable[[str], None] = lambda s: None,
    table_format: str = "csv",
    overlay: bool = False,
) -> ProcessResult:
    """Process one experiment end to end.

    Parameters
    ----------
    path : path-like
        ``experiment.toml`` or its folder.
    out_dir : path-like or None
        Where to write; default ``results/`` beside the manifest.
    progress : callable, bool or None
        Tracker progress: a callback (frames done, frames expected), True for
        a bar (``tqdm.auto``: a widget in Jupyter), False for none, None for a
        bar only in an interactive session (:mod:`rotrack.progress`).
    recording : bool
        Write ``recording.rrd`` (default True).
    say : callable
        Receives one-line notes while running (e.g. the auto-sync estimate).
    table_format : {"csv", "parquet"}
        ``theta`` and ``synced`` tables as ``.csv`` or ``.parquet``
        (:mod:`rotrack.analysis.outputs`).
    overlay : bool
        Also write ``overlay.mp4`` (:func:`analysis.overlay.render_overlay`:
        the track burnt into the video), part of the same output set.

    Returns
    -------
    ProcessResult
        ``warnings``: one line each (the video was truncated, a log covers
        less than 90 % of the frames or is implausibly sparse); also kept in
        ``run.json``.

    Raises
    ------
    InputError
        Any bad input, one line naming file and field; nothing is written
        then and an earlier complete output set in the folder stays as it
        was.  Also: the output folder cannot be written, an output would
        overwrite an input, or another run is writing into the folder.
    """
    from rotrack.progress import progress_callback

    exp = load_experiment(path)
    out = Path(out_dir) if out_dir is not None else exp.root / "results"
    tracking = tracker_params(exp)  # every parameter checked before the output folder is touched
    names = {"theta": table_path(".", "theta", table_format).name, "synced": table_path(".", "synced", table_format).name}
    outset = OutputSet(out, names=PROCESS_OUTPUTS, inputs=experiment_inputs(exp), command="process",
                       parameters={"manifest": exp, "recording": recording, "table_format": table_format,
                                   "overlay": overlay},
                       what="--out" if out_dir is not None else "output folder")
    with outset:  # checked, locked, staged; committed with run.json at the end of the block
        pressure = exp.pressure.read() if exp.pressure else None
        ft = exp.force.read() if exp.force else None
        bar_choice = progress if progress is None or isinstance(progress, bool) else False
        progress, close_progress = progress_callback(progress, exp.name)
        try:
            theta, tsum = _track(exp, tracking, progress)
        finally:
            close_progress()
        video_start, sync_est = _video_start(exp, theta, pressure, ft)
        if sync_est is not None:
            say(
                f"auto sync: video_start = {sync_est.video_start_s:.3f} s ± {sync_est.uncertainty_s:.3f} s "
                f"(confidence {sync_est.confidence:.2f}, {sync_est.method})"
            )
        synced = build_synced(
            theta, video_start_s=0.0 if video_start is None else video_start, pressure_log=pressure, ft_log=ft
        )
        warnings: list[str] = []
        if video_start is not None:
            lt = synced["log_time_s"].to_numpy(float)
            if pressure is not None:
                warnings += coverage_warnings(pressure, lt, np.isfinite(synced["pressure_bar"].to_numpy(float)),
                                              name=f"[pressure] {exp.pressure.path}")
            if ft is not None:
                warnings += coverage_warnings(ft, lt, np.isfinite(synced["preload_N"].to_numpy(float)),
                                              name=f"[force] {exp.force.path}")
        if video_start is None:
            synced["log_time_s"] = np.nan
        fingers = None if exp.model is None else _Fingers(exp)
        if ft is None and fingers is not None and fingers.curve is not None:
            # no F/T log: the preload comes from the finger calibration table
            synced["preload_N"] = fingers.table_preload(synced["pressure_bar"].to_numpy(float))
        onset = ev.detect_onset(synced, threshold_deg=exp.onset.threshold_deg)
        # a preload read off the finger table is no force measurement: the
        # flip-out is then decided by the video alone
        measured_force = synced if ft is not None else synced.assign(preload_N=np.nan)
        flip = ev.detect_flipout(measured_force, markers=theta)
        rest = []
        if pressure is not None:
            rest = ev.rest_angles(synced, ev.find_plateaus(pressure), flipout=flip)
        events = {"onset": onset, "flipout": flip, "rest_angles": rest, "model": None, "comparison": None}
        model, comparison, theta_r = model_section(exp, synced, events, fingers)
        events["model"], events["comparison"] = model, comparison

        if tsum.truncated:
            outset.status = "truncated"
            warnings.insert(0, tsum.truncated)
        for w in warnings:
            outset.warn(w)
        d = outset.dir  # every output is written here; the set moves into `out` on success
        rec_path = None
        if recording:
            from rotrack.analysis.viewer import write_recording  # the only module importing rerun

            info = probe(exp.video)
            write_recording(
                d / "recording.rrd",
                name=exp.name,
                video_path=exp.video,
                video_codec=info.codec,
                theta_df=theta,
                synced=synced,
                pressure_log=pressure,
                ft_log=ft,
                video_start_s=video_start,
                events=_clean(events),
                model_theta_r=theta_r,
            )
            rec_path = out / "recording.rrd"
        write_theta_table(theta, d / names["theta"])
        write_table(synced, d / names["synced"])
        write_events_json(events, d / "events.json")
        ov = None
        if overlay:
            from rotrack.analysis.overlay import render_overlay

            bar, close_bar = progress_callback(bar_choice, "overlay")  # a callback given counts the tracking only
            try:
                ov = render_overlay(exp.video, theta, d / "overlay.mp4", synced=synced, events=_clean(events),
                                    progress=bar)
            finally:
                close_bar()
    return ProcessResult(exp, out, out / names["theta"], out / names["synced"], out / "events.json", rec_path, tsum,
                         video_start, sync_est, events, tuple(warnings), ov)
