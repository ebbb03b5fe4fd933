"""``rotrack process``: one experiment folder in, synced θ(t), events, model comparison, a figure and a recording out.

Stages (each a plain function on DataFrames, see the modules named):

1. manifest (:mod:`analysis.manifest`) → tracker parameters;
2. track the video (:func:`tracker.track.track_video`) → ``theta.csv``;
3. read the logs (:mod:`calibration.logs`), find ``video_start``
   (fixed, container metadata, or estimated: :mod:`analysis.sync`);
4. one row per frame with pressure and forces (:func:`analysis.sync.build_synced`)
   → ``synced.csv``;
5. events: onset, flip-out (timed by the raw F/T log when there is one),
   rest angles per pressure plateau (:mod:`analysis.events`);
6. the model's predictions beside the measurements, every preload with its
   source (:mod:`analysis.compare`, physics from :mod:`rotrack.model`)
   → ``events.json`` (:mod:`analysis.results`);
7. the experiment's figure (:func:`analysis.figures.experiment_figure`)
   → ``experiment.pdf`` / ``.png``;
8. the rerun recording (:mod:`analysis.viewer`) → ``recording.rrd``.

The outputs are written as one set (:class:`analysis.outputs.OutputSet`):
checked against the inputs and locked before any work, staged, moved into
place together with ``run.json`` (files, sizes, sha256, inputs, version,
parameters, warnings) last.  The inputs are only read.
:func:`process_experiment` returns a :class:`ProcessResult` holding the
DataFrames and the typed events, not only the paths.
"""

from __future__ import annotations

import dataclasses

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
import pandas as pd

from rotrack.analysis import events as ev
from rotrack.analysis.compare import GripModel, compare_with_model
from rotrack.analysis.manifest import Experiment, experiment_inputs, load_experiment
from rotrack.analysis.outputs import OutputSet, table_path, write_table, write_theta_table
from rotrack.analysis.results import EVENTS_KEYS, Events, events_to_json, write_events_json
from rotrack.analysis.sync import SyncEstimate, SyncParams, build_synced, estimate_offset
from rotrack.errors import InputError
from rotrack.validate import fmt_value
from rotrack.calibration.logs import coverage_warnings
from rotrack.calibration.plane import load_point_map
from rotrack.tracker.markers import SeededTracking, choose_tracking, track_markers
from rotrack.tracker.series import TrackSummary
from rotrack.tracker.track import TrackParams
from rotrack.tracker.series import write_track_json
from rotrack.tracker.video import probe

if TYPE_CHECKING:
    from rotrack.progress import ProgressLike

__all__ = ["ProcessResult", "process_experiment", "tracker_params", "EVENTS_KEYS", "PROCESS_OUTPUTS"]

#: The files ``process`` writes into its output folder (besides ``run.json``, see analysis.outputs).
PROCESS_OUTPUTS = ("theta.csv", "synced.csv", "theta.parquet", "synced.parquet", "track.json", "events.json", "experiment.pdf",
                   "experiment.png", "experiment.svg", "recording.rrd", "overlay.mp4")


@dataclass(frozen=True)
class ProcessResult:
    """What :func:`process_experiment` found and wrote.

    Attributes
    ----------
    experiment : Experiment
        The manifest.
    out_dir : Path
    theta : pandas.DataFrame
        The tracker's table (theta.csv, docs/theta-csv.md).
    synced : pandas.DataFrame
        One row per frame with pressure and forces (synced.csv, docs/process.md).
    events : Events
        Onset, flip-out, rest angles, model and comparison (typed; events.json).
    track : TrackSummary
    video_start_s : float or None
        Log-clock time of frame 0 used, s.
    sync : SyncEstimate or None
        The auto-sync estimate (``[sync] video_start = "auto"``).
    pressure_log, ft_log : pandas.DataFrame or None
        The raw logs as read (``log_time_s`` + values; the F/T log's normal
        force is ``normal_N``).
    model_theta_r : pandas.DataFrame or None
        The model's rest angle per frame (``time_s, theta_r_deg``).
    theta_csv, synced_csv, events_json : Path
    recording : Path or None
    figures : tuple of Path
        The experiment's figure in each format written.
    warnings : tuple of str
        One line each (the video was truncated, a log covers less than 90 %
        of the frames or is implausibly sparse); also kept in ``run.json``.
    overlay : OverlaySummary or None
        :class:`analysis.overlay.OverlaySummary` when ``overlay.mp4`` was written.
    """

    experiment: Experiment
    out_dir: Path
    theta: pd.DataFrame = field(repr=False)
    synced: pd.DataFrame = field(repr=False)
    events: Events
    track: TrackSummary
    video_start_s: float | None
    sync: SyncEstimate | None
    pressure_log: pd.DataFrame | None = field(repr=False)
    ft_log: pd.DataFrame | None = field(repr=False)
    model_theta_r: pd.DataFrame | None = field(repr=False)
    theta_csv: Path
    synced_csv: Path
    events_json: Path
    recording: Path | None
    figures: tuple[Path, ...] = ()
    warnings: tuple[str, ...] = ()
    overlay: object = None

    def _no_onset_why(self) -> str:
        """Why no onset, when the object flipped out (θ then never reached the threshold on a measured frame)."""
        fo = self.events.flipout
        if fo is None:
            return ""
        syn = self.synced
        held = (syn["frame"] <= fo.frame) & syn["status"].astype(str).isin(ev.MEASURED_STATUSES)
        th = syn.loc[held, "theta_deg"].abs()
        top = f"{th.max():.3g} deg" if th.notna().any() else "no measured frame"
        return (f" seen: the object flipped out (frame {fo.frame}) before |theta| >= "
                f"{self.experiment.onset.threshold_deg:g} deg persisted on a measured frame (largest |theta| "
                f"before it: {top})")

    def events_json_dict(self) -> dict:
        """The events as events.json holds them (:func:`analysis.results.events_to_json`)."""
        return events_to_json(self.events)

    def text(self) -> str:
        """A short summary for a person."""
        e = self.events
        lines = [f"experiment {self.experiment.name}: {self.track.text()}"]
        if self.sync is not None:
            lines.append(f"sync (auto): {self.sync.text()}")
        elif self.video_start_s is not None:
            lines.append(f"sync: video_start = {self.video_start_s:.3f} s on the log clock")
        for key, label in (("onset", "onset"), ("flipout", "flip-out")):
            v = getattr(e, key)
            if v is None:
                lines.append(f"{label}: none" + (self._no_onset_why() if key == "onset" else ""))
                continue
            lines.append(
                f"{label}: frame {v.frame} (t = {v.time_s:.3f} s), theta {fmt_value(v.theta_deg, '.4g', ' deg')}, "
                f"pressure {fmt_value(v.pressure_bar, '.3g', ' bar')}, normal force {fmt_value(v.normal_N, '.3g', ' N')}, "
                f"preload {fmt_value(v.preload_N, '.3g', ' N')}" + (f" ({v.preload_source})" if v.preload_source else "")
            )
            if key == "onset" and v.unseen_frames > 0:
                lines.append(f"  the onset lies between frame {v.earliest_frame} (t = {v.earliest_time_s:.3f} s) "
                             f"and frame {v.frame}: the frames between were lost or their theta was within "
                             f"2 sd of the threshold")
            if key == "flipout":
                lines.append(
                    f"  slip at t = {v.slip_time_s:.4f} s ± {v.slip_time_uncertainty_s * 1e3:.1f} ms "
                    f"({v.slip_time_from}, method {v.method}), theta at slip {fmt_value(v.theta_at_slip_deg, '.4g', ' deg')}"
                    + ("" if v.theta_at_slip_uncertainty_deg is None else f" ± {v.theta_at_slip_uncertainty_deg:.2g}")
                )
        lines.append(f"rest angles: {len(e.rest_angles)} plateau(s)")
        c = e.comparison
        if c is not None:
            for k in ("onset_preload", "onset_pressure", "flipout_angle", "flipout_preload"):
                v = getattr(c, k)
                if v is not None:
                    src = f"preload from {v.preload_source}" if v.preload_source else \
                        "no measured preload: [model] constants need an F/T log, or give a finger table"
                    lines.append(f"model vs measured, {k}: {fmt_value(v.predicted, '.3g', ' ' + v.unit)} vs {fmt_value(v.measured, '.3g', ' ' + v.unit)}"
                                 f" ({src})")
        lines.append(f"outputs in {self.out_dir}")
        if self.recording is not None:
            lines.append(f"open the recording with: rerun {self.recording}")
        return "\n".join(lines)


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
    figure_formats: tuple[str, ...] | None = ("pdf", "png"),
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
    figure_formats : tuple of str or None
        The experiment's figure (``experiment.<fmt>``): any of ``"pdf"``,
        ``"png"``, ``"svg"``; None or () for none.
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
    grip = None if exp.model is None else GripModel(exp)  # reads the finger / friction tables: fail early
    if figure_formats:
        from rotrack.analysis.figures import check_formats

        figure_formats = check_formats(figure_formats)
    names = {"theta": table_path(".", "theta", table_format).name, "synced": table_path(".", "synced", table_format).name}
    outset = OutputSet(out, names=PROCESS_OUTPUTS, inputs=experiment_inputs(exp), command="process",
                       parameters={"manifest": exp, "recording": recording, "table_format": table_format,
                                   "overlay": overlay, "figure_formats": figure_formats or ()},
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
            say(f"auto sync: {sync_est.text()}")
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
                warnings += coverage_warnings(ft, lt, np.isfinite(synced["normal_N"].to_numpy(float)),
                                              name=f"[force] {exp.force.path}")
        if video_start is None:
            synced["log_time_s"] = np.nan
        flip = ev.detect_flipout(synced, markers=theta, ft_log=ft if video_start is not None else None,
                                 clock_uncertainty_s=0.0 if sync_est is None else sync_est.uncertainty_s)
        onset = ev.detect_onset(synced, threshold_deg=exp.onset.threshold_deg, flipout=flip, markers=theta)
        rest = []
        if pressure is not None:
            rest = ev.rest_angles(synced, ev.find_plateaus(pressure), flipout=flip)
        onset, flip, rest, model, comparison, theta_r = compare_with_model(exp, synced, onset, flip, rest)
        events = Events(onset=onset, flipout=flip, rest_angles=tuple(rest), model=model, comparison=comparison)
        events_dict = events_to_json(events)
        if ft is None and grip is not None and grip.curve is not None:
            # no F/T log: the finger table's preload f_p(P) beside the pressure (not a force measurement)
            synced["preload_N"] = grip.table_preload(synced["pressure_bar"].to_numpy(float))

        if tsum.truncated:
            outset.status = "truncated"
            warnings.insert(0, tsum.truncated)
        for w in warnings:
            outset.warn(w)
        d = outset.dir  # every output is written here; the set moves into `out` on success
        result = ProcessResult(
            experiment=exp, out_dir=out, theta=theta, synced=synced, events=events, track=tsum,
            video_start_s=video_start, sync=sync_est, pressure_log=pressure, ft_log=ft, model_theta_r=theta_r,
            theta_csv=out / names["theta"], synced_csv=out / names["synced"], events_json=out / "events.json",
            recording=None, warnings=tuple(warnings),
        )
        rec_path = None
        if recording:
            from rotrack.analysis.viewer import write_recording  # the only module importing rerun

            write_recording(d / "recording.rrd", result)
            rec_path = out / "recording.rrd"
        write_theta_table(theta, d / names["theta"])
        write_track_json(tsum, d / "track.json")
        write_table(synced, d / names["synced"])
        write_events_json(events, d / "events.json")
        figures: tuple[Path, ...] = ()
        if figure_formats:
            from rotrack.analysis.figures import experiment_figure, save_figure  # the only module importing matplotlib

            fig = experiment_figure(synced, events, model_theta_r=theta_r, title=exp.name)
            figures = tuple(out / p.name for p in save_figure(fig, d / "experiment", formats=figure_formats))
        ov = None
        if overlay:
            from rotrack.analysis.overlay import render_overlay

            bar, close_bar = progress_callback(bar_choice, "overlay")  # a callback given counts the tracking only
            try:
                ov = render_overlay(exp.video, theta, d / "overlay.mp4", synced=synced, events=events_dict,
                                    progress=bar)
            finally:
                close_bar()
    if ov is not None:  # the overlay was written into the staging folder; say where it is now
        ov = dataclasses.replace(ov, path=out / "overlay.mp4")
    return dataclasses.replace(result, recording=rec_path, figures=figures, overlay=ov)
