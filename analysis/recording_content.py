"""What goes into a rerun recording, computed without rerun: times, checks, event entries, summary texts.

:mod:`rotrack.analysis.viewer` is the only module importing ``rerun``; it
logs what this module computes.  Everything here is plain numpy/pandas so
it is tested (and reusable: the overlay video prints the same values)
without a recording stream.  Entities and timelines: docs/recording.md.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from rotrack.errors import InputError
from rotrack.validate import fmt_value

__all__ = [
    "RecordingInputs",
    "PHASES",
    "to_nanos",
    "get_field",
    "require_columns",
    "resolve_video_start",
    "EventEntries",
    "event_entries",
    "state_changes",
    "summary_markdown",
    "campaign_markdown",
]

@dataclass(frozen=True)
class RecordingInputs:
    """Everything one experiment's recording shows (:func:`rotrack.analysis.viewer.write_recording`).

    Usually made from a :class:`rotrack.analysis.pipeline.ProcessResult` by
    :meth:`from_result`; build it directly to record tables from elsewhere.

    Parameters
    ----------
    name : str
        Experiment name (recording name, view titles).
    video_path : path-like
        The experiment video.
    video_codec : str
        Its FFmpeg codec name (a decoder name such as ``libdav1d`` is mapped
        to its codec, ``av1``).  ``av1``, ``h264``, ``hevc`` in an MP4/MOV are
        embedded as a video asset (by reference); anything else (``mpeg4``,
        ``mjpeg`` ...) is decoded and logged as JPEG frames.
    theta_df : DataFrame
        The tracker's table (``frame, time_s, theta_deg, status``, optionally
        ``m{i}_x_px, m{i}_y_px``); see docs/theta-csv.md.
    synced : DataFrame, optional
        One row per frame (``time_s, log_time_s, pressure_bar, normal_N``,
        maybe F/T; ``preload_N`` from a finger table without F/T).  Used for
        ``video_start_s`` when not given, and for the pressure / force plots
        when the raw logs are not given.
    pressure_log, ft_log : DataFrame, optional
        Raw logs (``log_time_s`` + value columns): every sample on
        ``log_time``; on ``video_time`` at ``log_time_s - video_start_s``.
    video_start_s : float, optional
        Log-clock time of frame 0, s.  Needed with raw logs unless ``synced``
        gives it.
    events : dict, optional
        The events.json content (``onset``, ``flipout``, ``rest_angles``,
        ``model``, ``comparison``).
    model_theta_r : DataFrame, optional
        ``time_s, theta_r_deg``: the model's predicted rest angle.
    video_size : (w, h), optional
        Frame size in px; probed from the file if None.
    """

    name: str
    video_path: Path
    video_codec: str
    theta_df: pd.DataFrame
    synced: pd.DataFrame | None = None
    pressure_log: pd.DataFrame | None = None
    ft_log: pd.DataFrame | None = None
    video_start_s: float | None = None
    events: Mapping[str, Any] | None = None
    model_theta_r: pd.DataFrame | None = None
    video_size: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "video_path", Path(self.video_path))
        if not isinstance(self.theta_df, pd.DataFrame):
            raise InputError(f"theta_df = {type(self.theta_df).__name__} is invalid: expected a pandas DataFrame")
        for name in ("synced", "pressure_log", "ft_log", "model_theta_r"):
            v = getattr(self, name)
            if v is not None and not isinstance(v, pd.DataFrame):
                raise InputError(f"{name} = {type(v).__name__} is invalid: expected a pandas DataFrame or None")

    @classmethod
    def from_result(cls, result: Any, *, video_codec: str | None = None) -> "RecordingInputs":
        """The recording of a :class:`~rotrack.analysis.pipeline.ProcessResult` (codec probed unless given)."""
        exp = result.experiment
        if video_codec is None:
            from rotrack.tracker.video import probe

            video_codec = probe(exp.video).codec
        return cls(name=exp.name, video_path=exp.video, video_codec=video_codec, theta_df=result.theta,
                   synced=result.synced, pressure_log=result.pressure_log, ft_log=result.ft_log,
                   video_start_s=result.video_start_s, events=result.events_json_dict(),
                   model_theta_r=result.model_theta_r)


#: The lanes of ``/phase``: held from frame 0, rotating from the onset, flipped out from the flip-out.
PHASES = ("held", "rotating", "flipped out")


def to_nanos(seconds: Any) -> np.ndarray:
    """Seconds (float) -> ``timedelta64[ns]``, rounded to the nearest ns.

    Both rerun paths (``TimeColumn`` and ``set_time``) get the same integers
    this way, so values on ``video_time`` join exactly (``TimeColumn``
    truncates floats).
    """
    s = np.asarray(seconds, dtype=np.float64)
    return np.round(s * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _forces_text(ev: Any) -> str:
    """``f_n = … N (sensor), f_p = … N`` of an event: what the sensor read and the preload at θ = 0."""
    return (f"f_n = {fmt_value(get_field(ev, 'normal_N'), '.3f', ' N')} (sensor), "
            f"f_p = {fmt_value(get_field(ev, 'preload_N'), '.3f', ' N')}")


def get_field(obj: Any, key: str) -> Any:
    """``obj[key]`` of a mapping (events.json) or ``obj.key`` of a typed event; None if absent."""
    if obj is None:
        return None
    if isinstance(obj, Mapping):
        return obj.get(key)
    return getattr(obj, key, None)


def require_columns(df: Any, cols: Sequence[str], what: str) -> None:
    """InputError unless ``df`` is a DataFrame holding every column of ``cols``."""
    if not isinstance(df, pd.DataFrame):
        raise InputError(f"{what}: expected a pandas DataFrame, got {type(df).__name__}")
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise InputError(
            f"{what}: missing column(s) {', '.join(map(repr, missing))}; "
            f"the columns are {', '.join(map(repr, map(str, df.columns)))}"
        )


def resolve_video_start(video_start_s: float | None, synced: pd.DataFrame | None) -> float | None:
    """The log-clock time of frame 0: given, else the median of ``log_time_s − time_s`` of ``synced``."""
    if video_start_s is not None:
        v = float(video_start_s)
        if not math.isfinite(v):
            raise InputError(f"video_start_s: not a finite number ({video_start_s!r})")
        return v
    if synced is not None and {"time_s", "log_time_s"} <= set(synced.columns) and len(synced):
        d = synced["log_time_s"].to_numpy(float) - synced["time_s"].to_numpy(float)
        d = d[np.isfinite(d)]
        if d.size:
            return float(np.median(d))
    return None


def state_changes(states: Sequence[str]) -> np.ndarray:
    """Indices where a state sequence changes (always including 0 for a non-empty one)."""
    s = np.asarray(states).astype(str)
    if s.size == 0:
        return np.zeros(0, dtype=np.int64)
    change = np.ones(s.size, dtype=bool)
    change[1:] = s[1:] != s[:-1]
    return np.flatnonzero(change)


@dataclass(frozen=True)
class EventEntries:
    """The events of one experiment as the recording shows them (video time, s, >= 0).

    Attributes
    ----------
    texts : list of (time_s, level, text)
        One line per event (``/events``), sorted by time.
    marks : list of (time_s, theta_deg)
        θ of the onset and the flip-out (diamonds on the θ plot).
    rest_marks : list of (time_s, theta_deg)
        Each rest plateau's θ at its start and end.
    phases : list of (time_s, phase)
        The ``/phase`` lane, sorted; starts with ``held`` at 0.
    """

    texts: list[tuple[float, str, str]]
    marks: list[tuple[float, float]]
    rest_marks: list[tuple[float, float]]
    phases: list[tuple[float, str]]


def _event_time(ev: Any, theta_df: pd.DataFrame) -> float | None:
    t = get_field(ev, "time_s")
    if t is not None and math.isfinite(float(t)):
        return float(t)
    fr = get_field(ev, "frame")
    if fr is not None:
        hit = theta_df.loc[theta_df["frame"] == int(fr), "time_s"]
        if len(hit):
            return float(hit.iloc[0])
    return None


def _rest_times(ra: Any, video_start_s: float | None) -> tuple[float | None, float | None]:
    out = []
    for video_key, log_key in (("start_time_s", "start_s"), ("end_time_s", "end_s")):
        v = get_field(ra, video_key)
        if v is None and get_field(ra, log_key) is not None and video_start_s is not None:
            v = float(get_field(ra, log_key)) - video_start_s
        out.append(None if v is None or not math.isfinite(float(v)) else float(v))
    return out[0], out[1]


def event_entries(events: Any, theta_df: pd.DataFrame, video_start_s: float | None) -> EventEntries:
    """The text lines, θ markers and phase lane of events.json (or the typed events).

    Times are video time (frame 0 = 0).  A rest plateau that began before
    the video is placed at 0 (the recording logs nothing before frame 0 on
    ``video_time``); its text says where it really began.
    """
    texts: list[tuple[float, str, str]] = []
    marks: list[tuple[float, float]] = []
    phases: list[tuple[float, str]] = [(0.0, PHASES[0])]
    for key, label, level, phase in (("onset", "rotation onset", "INFO", PHASES[1]),
                                     ("flipout", "flip-out", "WARN", PHASES[2])):
        ev = get_field(events, key)
        if not ev:
            continue
        t = _event_time(ev, theta_df)
        if t is None:
            continue
        t = max(t, 0.0)
        fr = get_field(ev, "frame")
        texts.append((t, level,
                      f"{label}: θ = {fmt_value(get_field(ev, 'theta_deg'), '.2f', '°')}, "
                      f"p = {fmt_value(get_field(ev, 'pressure_bar'), '.3f', ' bar')}, "
                      f"{_forces_text(ev)} (frame {fr if fr is not None else '?'}, t = {t:.3f} s)"))
        th = get_field(ev, "theta_deg")
        if th is not None and math.isfinite(float(th)):
            marks.append((t, float(th)))
        phases.append((t, phase))

    rest_marks: list[tuple[float, float]] = []
    for ra in get_field(events, "rest_angles") or []:
        t0, t1 = _rest_times(ra, video_start_s)
        span = (f"t = {t0:.3f}–{t1:.3f} s" if t0 is not None and t1 is not None
                else f"log time {fmt_value(get_field(ra, 'start_s'), '.3f')}–{fmt_value(get_field(ra, 'end_s'), '.3f')} s")
        texts.append((max(t0, 0.0) if t0 is not None else 0.0, "INFO",
                      f"rest angle: θ = {fmt_value(get_field(ra, 'theta_deg'), '.2f', '°')} ± "
                      f"{fmt_value(get_field(ra, 'theta_spread_deg'), '.2f', '°')} at "
                      f"p = {fmt_value(get_field(ra, 'pressure_bar'), '.3f', ' bar')}, "
                      f"{_forces_text(ra)} ({span})"))
        th = get_field(ra, "theta_deg")
        if th is not None and math.isfinite(float(th)):
            for t in (t0, t1):
                if t is not None and t >= 0:
                    rest_marks.append((t, float(th)))
    texts.sort(key=lambda r: r[0])
    phases.sort(key=lambda r: r[0])
    return EventEntries(texts, marks, rest_marks, phases)


def summary_markdown(name: str, video_name: str, video_codec: str, size: tuple[int, int], mode: str,
                     n_frames: int, video_start_s: float | None, events: Any) -> str:
    """The ``/summary`` document: the video, its start on the log clock, events, rest angles, model."""
    lines = [
        f"# {name}",
        "",
        f"- video: `{video_name}` ({video_codec}, {size[0]}×{size[1]} px, {n_frames} frames, {mode})",
        f"- video start on the log clock: {'n/a' if video_start_s is None else f'{video_start_s:.6f} s'}",
    ]
    for key in ("onset", "flipout"):
        ev = get_field(events, key)
        if ev:
            lines.append(
                f"- {key}: θ = {fmt_value(get_field(ev, 'theta_deg'), '.2f', '°')} at "
                f"t = {fmt_value(get_field(ev, 'time_s'), '.3f', ' s')}, "
                f"p = {fmt_value(get_field(ev, 'pressure_bar'), '.3f', ' bar')}, "
                f"f_p = {fmt_value(get_field(ev, 'preload_N'), '.3f', ' N')}"
            )
        elif isinstance(events, Mapping) and key in events:
            lines.append(f"- {key}: none")
    ras = get_field(events, "rest_angles") or []
    if ras:
        lines += ["", "| p (bar) | f_p (N) | θ rest (°) | spread (°) |", "| --- | --- | --- | --- |"]
        for ra in ras:
            lines.append(
                f"| {fmt_value(get_field(ra, 'pressure_bar'), '.3f')} | {fmt_value(get_field(ra, 'preload_N'), '.3f')} "
                f"| {fmt_value(get_field(ra, 'theta_deg'), '.2f')} | {fmt_value(get_field(ra, 'theta_spread_deg'), '.2f')} |"
            )
    for key in ("model", "comparison"):
        val = get_field(events, key)
        if val:
            lines += ["", f"## {key}", "", "```json", json.dumps(val, indent=2, default=str, allow_nan=True), "```"]
    return "\n".join(lines) + "\n"


def campaign_markdown(summary: pd.DataFrame) -> str:
    """The campaign recording's ``/campaign/summary`` table (markdown)."""
    cols = [("name", "experiment", "{}"), ("status", "status", "{}"), ("k_t_N_per_mm", "k_t N/mm", "{:.3g}"),
            ("radius_mm", "r mm", "{:.3g}"), ("onset_preload_N", "onset f_p N", "{:.3g}"),
            ("predicted_instability_preload_N", "model f_p^i N", "{:.3g}"),
            ("flipout_angle_deg", "flip-out deg", "{:.3g}"), ("predicted_flipout_angle_deg", "model θ_f deg", "{:.3g}"),
            ("rest_angle_error_deg", "rest err deg", "{:.2g}"), ("tracked_fraction", "tracked", "{:.0%}")]
    cols = [c for c in cols if c[0] in summary.columns]

    def cell(v, fmt):
        if v is None or (isinstance(v, float) and not math.isfinite(v)) or v is pd.NA:
            return "–"
        try:
            return fmt.format(v)
        except (ValueError, TypeError):
            return str(v)

    lines = [f"# Campaign: {len(summary)} experiment(s)", "",
             "| " + " | ".join(h for _, h, _ in cols) + " |", "|" + "---|" * len(cols)]
    for _, r in summary.iterrows():
        lines.append("| " + " | ".join(cell(r[c], f) for c, _, f in cols) + " |")
    return "\n".join(lines) + "\n"
