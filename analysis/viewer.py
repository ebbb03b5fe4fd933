"""Write one experiment as a rerun recording (``.rrd``) for the rerun viewer.

This is the only module of rotrack that imports ``rerun``; nothing computed
elsewhere depends on it.  Entity paths, timelines, units and the blueprint
are described in docs/recording.md; units and time bases in
docs/conventions.md.

Everything is logged column-wise (``send_columns``) on one shared duration
timeline ``video_time`` (video presentation time, frame 0 = 0, integer
nanoseconds) plus the ``frame`` sequence timeline for per-frame data.  The
only per-frame Python loop is the JPEG fallback for codecs the viewer cannot
decode.
"""

from __future__ import annotations

import json
import math
import os
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np
import pandas as pd

import rerun as rr
import rerun.blueprint as rrb
from rerun.error_utils import catch_and_log_exceptions

from rotrack.errors import InputError
from rotrack.fileio import atomic_path

__all__ = [
    "VIDEO_TIMELINE",
    "FRAME_TIMELINE",
    "REFERENCE_CODECS",
    "JPEG_MAX_WIDTH",
    "JPEG_QUALITY",
    "write_recording",
    "build_blueprint",
    "to_nanos",
]

VIDEO_TIMELINE = "video_time"
FRAME_TIMELINE = "frame"

#: FFmpeg codec names the viewer decodes from an embedded MP4 (AV1 natively;
#: H.264/H.265 with an ``ffmpeg`` >= 5.1 on the viewer machine's PATH).
REFERENCE_CODECS = frozenset({"av1", "h264", "hevc"})
#: Containers ``rr.AssetVideo`` understands.
_MP4_SUFFIXES = {".mp4": "video/mp4", ".m4v": "video/mp4", ".mov": "video/mp4"}

JPEG_MAX_WIDTH = 1280
JPEG_QUALITY = 80
_JPEG_BATCH = 16  # frames decoded/encoded/sent together in the fallback

FT_CHANNELS = {
    "fx_N": "/plots/force/fx",
    "fy_N": "/plots/force/fy",
    "fz_N": "/plots/force/fz",
    "tx_Nm": "/plots/torque/tx",
    "ty_Nm": "/plots/torque/ty",
    "tz_Nm": "/plots/torque/tz",
}
_FT_COLOURS = {
    "fx": (230, 80, 80), "fy": (80, 200, 90), "fz": (80, 140, 240),
    "tx": (230, 80, 80), "ty": (80, 200, 90), "tz": (80, 140, 240),
}
_DOT_COLOURS = np.array(
    [
        (255, 64, 64), (64, 220, 64), (64, 160, 255), (255, 200, 0),
        (255, 64, 255), (0, 230, 230), (255, 140, 0), (180, 120, 255),
    ],
    dtype=np.uint8,
)
PHASES = ("held", "rotating", "flipped out")
_PHASE_COLOURS = (0x4CAF50FF, 0xFFA726FF, 0xEF5350FF)
_STATUS_COLOURS = {"tracked": 0x4CAF50FF, "interpolated": 0xFFCA28FF, "lost": 0xEF5350FF}


# --------------------------------------------------------------------------- time


def to_nanos(seconds: Any) -> np.ndarray:
    """Seconds (float) -> ``timedelta64[ns]``, rounded to the nearest ns.

    Both rerun paths (``TimeColumn`` and ``set_time``) get the same integers
    this way, so values on ``video_time`` join exactly (see the notes on
    ``TimeColumn`` truncating floats).
    """
    s = np.asarray(seconds, dtype=np.float64)
    return np.round(s * 1e9).astype(np.int64).astype("timedelta64[ns]")


def _time_cols(t_s: Any, frames: Any = None) -> list:
    cols = [rr.TimeColumn(VIDEO_TIMELINE, duration=to_nanos(t_s))]
    if frames is not None:
        cols.append(rr.TimeColumn(FRAME_TIMELINE, sequence=np.asarray(frames, dtype=np.int64)))
    return cols


# --------------------------------------------------------------------------- inputs


def _require(df: pd.DataFrame, cols: Sequence[str], what: str) -> None:
    if not isinstance(df, pd.DataFrame):
        raise InputError(f"{what}: expected a pandas DataFrame, got {type(df).__name__}")
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise InputError(
            f"{what}: missing column(s) {', '.join(map(repr, missing))}; "
            f"the columns are {', '.join(map(repr, map(str, df.columns)))}"
        )


def _marker_ids(theta_df: pd.DataFrame) -> list[int]:
    ids = []
    i = 0
    while f"m{i}_x_px" in theta_df.columns and f"m{i}_y_px" in theta_df.columns:
        ids.append(i)
        i += 1
    return ids


def _resolve_video_start(video_start_s: float | None, synced: pd.DataFrame | None) -> float | None:
    """The log-clock time of frame 0: given, else read off ``synced``."""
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


# --------------------------------------------------------------------------- video


def _probe_video(path: Path) -> tuple[int, int]:
    import av

    with av.open(str(path)) as c:
        cc = c.streams.video[0].codec_context
        return int(cc.width), int(cc.height)


def _video_by_reference(rec: rr.RecordingStream, path: Path, entity: str) -> int | None:
    """Embed an MP4 the viewer decodes; None if rerun cannot read its container."""
    media_type = _MP4_SUFFIXES.get(path.suffix.lower())
    if media_type is None:
        return None
    try:
        asset = rr.AssetVideo(path=path, media_type=media_type)
        ts = np.asarray(asset.read_frame_timestamps_nanos(), dtype=np.int64)
    except Exception:  # unsupported container layout: use the JPEG fallback
        return None
    if ts.size == 0:
        return None
    rec.log(entity, asset, static=True)
    rel = (ts - ts[0]).astype("timedelta64[ns]")  # video_time: frame 0 = 0
    rec.send_columns(
        entity,
        indexes=[
            rr.TimeColumn(VIDEO_TIMELINE, duration=rel),
            rr.TimeColumn(FRAME_TIMELINE, sequence=np.arange(ts.size, dtype=np.int64)),
        ],
        columns=rr.VideoFrameReference.columns_nanos(ts),
    )
    return int(ts.size)


def _jpeg_batches(path: Path, max_width: int, quality: int) -> Iterator[tuple[list[bytes], list[float], int, int]]:
    """Decode ``path`` and yield batches of (jpeg bytes, time_s, width, height).

    Times are presentation timestamps relative to the first frame, computed as
    :class:`tracker.video.VideoReader` does.  Memory is a few batches.
    """
    import av
    import cv2

    params = [int(cv2.IMWRITE_JPEG_QUALITY), int(quality)]

    def encode(img: np.ndarray) -> bytes:
        ok, buf = cv2.imencode(".jpg", img, params)
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        return buf.tobytes()

    with av.open(str(path)) as container, ThreadPoolExecutor(max_workers=max(1, min(4, os.cpu_count() or 1))) as pool:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        tb = stream.time_base
        w0, h0 = int(stream.codec_context.width), int(stream.codec_context.height)
        if w0 > max_width:
            w, h = max_width, max(2, int(round(h0 * max_width / w0 / 2)) * 2)
        else:
            w, h = w0, h0
        t0: float | None = None
        last_t = -np.inf
        imgs: list[np.ndarray] = []
        times: list[float] = []
        for f in container.decode(stream):
            if f.pts is not None:
                t_abs = float(f.pts * tb)
            elif f.time is not None:
                t_abs = float(f.time)
            else:
                t_abs = (last_t + (t0 or 0.0) + 1e-6) if np.isfinite(last_t) else 0.0
            if t0 is None:
                t0 = t_abs
            t = t_abs - t0
            if t <= last_t:
                t = float(np.nextafter(last_t, np.inf))
            last_t = t
            if (f.width, f.height) != (w, h) or f.format.name != "bgr24":
                f = f.reformat(width=w, height=h, format="bgr24", interpolation="AREA")
            imgs.append(f.to_ndarray())
            times.append(t)
            if len(imgs) == _JPEG_BATCH:
                yield list(pool.map(encode, imgs)), times, w0, h0
                imgs, times = [], []
        if imgs:
            yield list(pool.map(encode, imgs)), times, w0, h0


def _video_as_jpeg(rec: rr.RecordingStream, path: Path, entity: str, max_width: int, quality: int) -> int:
    n = 0
    scaled = False
    for blobs, times, w0, h0 in _jpeg_batches(path, max_width, quality):
        if not scaled:
            # JPEG pixel u -> source pixel s*u - 0.5 (see _pixel_transform)
            w = min(w0, max_width)
            h = h0 if w == w0 else max(2, int(round(h0 * max_width / w0 / 2)) * 2)
            rec.log(entity, _pixel_transform(w0 / w, h0 / h), static=True)
            scaled = True
        rec.send_columns(
            entity,
            indexes=_time_cols(times, np.arange(n, n + len(blobs))),
            columns=rr.EncodedImage.columns(blob=blobs, media_type=["image/jpeg"] * len(blobs)),
        )
        n += len(blobs)
    if n == 0:
        raise InputError(f"{path}: no frame could be decoded")
    return n


def _pixel_transform(sx: float = 1.0, sy: float = 1.0) -> rr.Transform3D:
    """Place an image so its pixel centres land on rotrack's pixel coordinates.

    rerun draws image pixel (i, j) over [i, i+1] x [j, j+1] (centre at +0.5);
    rotrack's convention puts pixel centres at integers.  Shifting the image
    by -0.5 px keeps the marker coordinates exactly as in theta.csv.  ``sx,
    sy`` map a downscaled JPEG back onto the source pixel grid.
    """
    return rr.Transform3D(translation=[-0.5, -0.5, 0.0], scale=[float(sx), float(sy), 1.0])


# --------------------------------------------------------------------------- overlays


def _log_markers(rec: rr.RecordingStream, theta_df: pd.DataFrame, ids: list[int], radius: float) -> None:
    """Seen dots as Points2D, the stick through them as LineStrips2D, one row per frame."""
    if not ids or len(theta_df) == 0:
        return
    x = np.column_stack([theta_df[f"m{i}_x_px"].to_numpy(float) for i in ids])
    y = np.column_stack([theta_df[f"m{i}_y_px"].to_numpy(float) for i in ids])
    seen = np.isfinite(x) & np.isfinite(y)  # (F, N)
    xy = np.stack([x, y], axis=-1)  # (F, N, 2)
    lengths = seen.sum(axis=1)
    positions = xy[seen].astype(np.float32)  # frame-major, dots in order
    n_ids = len(ids)
    labels = np.broadcast_to(np.array([f"dot {i}" for i in ids]), seen.shape)[seen]
    colours = np.broadcast_to(_DOT_COLOURS[np.arange(n_ids) % len(_DOT_COLOURS)], (*seen.shape, 3))[seen]
    idx = _time_cols(theta_df["time_s"], theta_df["frame"])
    rec.send_columns(
        "/camera/markers",
        indexes=idx,
        columns=rr.Points2D.columns(
            positions=positions,
            labels=labels.tolist(),
            colors=colours,
            radii=np.full(len(positions), radius, dtype=np.float32),
        ).partition(lengths),
    )
    # the stick: one strip per frame with >= 2 seen dots, an empty row otherwise
    has = lengths >= 2
    stick_pts = xy[seen & has[:, None]].astype(np.float32)
    bounds = np.cumsum(lengths[has])[:-1]
    strips = np.split(stick_pts, bounds) if has.any() else []
    rec.send_columns(
        "/camera/stick",
        indexes=idx,
        columns=rr.LineStrips2D.columns(strips=strips).partition(has.astype(np.int64)),
    )
    rec.log(
        "/camera/stick",
        rr.LineStrips2D.from_fields(colors=[(255, 255, 255)], radii=[max(0.5, radius / 3)], draw_order=[20.0]),
        static=True,
    )


# --------------------------------------------------------------------------- scalars


def _style(rec: rr.RecordingStream, entity: str, name: str, colour: Sequence[int], width: float = 1.5) -> None:
    rec.log(entity, rr.SeriesLines(names=name, colors=[tuple(colour)], widths=width), static=True)


def _send_scalars(rec: rr.RecordingStream, entity: str, t_s: np.ndarray, values: np.ndarray, frames: np.ndarray | None = None) -> int:
    """Finite samples of one series; returns how many were logged."""
    t_s = np.asarray(t_s, dtype=float)
    values = np.asarray(values, dtype=float)
    keep = np.isfinite(values) & np.isfinite(t_s)
    if not keep.any():
        return 0
    rec.send_columns(
        entity,
        indexes=_time_cols(t_s[keep], None if frames is None else np.asarray(frames)[keep]),
        columns=rr.Scalars.columns(scalars=values[keep]),
    )
    return int(keep.sum())


def _log_run_lengths(rec: rr.RecordingStream, entity: str, t_s: np.ndarray, frames: np.ndarray, states: np.ndarray) -> None:
    """A StateChange at each frame where ``states`` changes."""
    if len(states) == 0:
        return
    states = np.asarray(states).astype(str)
    change = np.ones(len(states), dtype=bool)
    change[1:] = states[1:] != states[:-1]
    rec.send_columns(
        entity,
        indexes=_time_cols(np.asarray(t_s)[change], np.asarray(frames)[change]),
        columns=rr.StateChange.columns(state=states[change].tolist()),
    )


# --------------------------------------------------------------------------- events


def _fmt(v: Any, spec: str, unit: str) -> str:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return "?"
    return f"{f:{spec}}{unit}" if math.isfinite(f) else "n/a"


def _event_time(ev: Mapping[str, Any], theta_df: pd.DataFrame) -> float | None:
    t = ev.get("time_s")
    if t is not None and math.isfinite(float(t)):
        return float(t)
    fr = ev.get("frame")
    if fr is not None:
        hit = theta_df.loc[theta_df["frame"] == int(fr), "time_s"]
        if len(hit):
            return float(hit.iloc[0])
    return None


def _rest_times(ra: Mapping[str, Any], video_start_s: float | None) -> tuple[float | None, float | None]:
    out = []
    for video_key, log_key in (("start_time_s", "start_s"), ("end_time_s", "end_s")):
        v = ra.get(video_key)
        if v is None and ra.get(log_key) is not None and video_start_s is not None:
            v = float(ra[log_key]) - video_start_s
        out.append(None if v is None or not math.isfinite(float(v)) else float(v))
    return out[0], out[1]


def _log_events(rec: rr.RecordingStream, events: Mapping[str, Any] | None, theta_df: pd.DataFrame, video_start_s: float | None) -> dict:
    """TextLog /events, θ markers, rest-angle markers and the /phase lane."""
    events = events or {}
    texts: list[tuple[float, str, str]] = []
    marks_t, marks_v = [], []
    phase_t, phase_s = [0.0], [PHASES[0]]

    for key, label, level, phase in (
        ("onset", "rotation onset", "INFO", PHASES[1]),
        ("flipout", "flip-out", "WARN", PHASES[2]),
    ):
        ev = events.get(key)
        if not ev:
            continue
        t = _event_time(ev, theta_df)
        if t is None:
            continue
        fr = ev.get("frame")
        texts.append((
            t,
            level,
            f"{label}: θ = {_fmt(ev.get('theta_deg'), '.2f', '°')}, p = {_fmt(ev.get('pressure_bar'), '.3f', ' bar')}, "
            f"f_p = {_fmt(ev.get('preload_N'), '.3f', ' N')} (frame {fr if fr is not None else '?'}, t = {t:.3f} s)",
        ))
        th = ev.get("theta_deg")
        if th is not None and math.isfinite(float(th)):
            marks_t.append(t)
            marks_v.append(float(th))
        phase_t.append(t)
        phase_s.append(phase)

    rest_t, rest_v = [], []
    for ra in events.get("rest_angles") or []:
        t0, t1 = _rest_times(ra, video_start_s)
        span = (
            f"t = {t0:.3f}–{t1:.3f} s" if t0 is not None and t1 is not None
            else f"log time {_fmt(ra.get('start_s'), '.3f', '')}–{_fmt(ra.get('end_s'), '.3f', '')} s"
        )
        texts.append((
            t0 if t0 is not None else 0.0,
            "INFO",
            f"rest angle: θ = {_fmt(ra.get('theta_deg'), '.2f', '°')} ± {_fmt(ra.get('theta_spread_deg'), '.2f', '°')} "
            f"at p = {_fmt(ra.get('pressure_bar'), '.3f', ' bar')}, f_p = {_fmt(ra.get('preload_N'), '.3f', ' N')} ({span})",
        ))
        th = ra.get("theta_deg")
        if th is not None and math.isfinite(float(th)):
            for t in (t0, t1):
                if t is not None:
                    rest_t.append(t)
                    rest_v.append(float(th))

    if texts:
        texts.sort(key=lambda r: r[0])
        rec.send_columns(
            "/events",
            indexes=_time_cols([r[0] for r in texts]),
            columns=rr.TextLog.columns(text=[r[2] for r in texts], level=[r[1] for r in texts]),
        )
    if marks_t:
        rec.log("/plots/theta/events", rr.SeriesPoints(names="events", colors=[(239, 83, 80)], markers="diamond", marker_sizes=6.0), static=True)
        _send_scalars(rec, "/plots/theta/events", np.array(marks_t), np.array(marks_v))
    if rest_t:
        rec.log("/plots/theta/rest_angles", rr.SeriesPoints(names="rest angle (plateau ends)", colors=[(171, 71, 188)], markers="square", marker_sizes=4.0), static=True)
        _send_scalars(rec, "/plots/theta/rest_angles", np.array(rest_t), np.array(rest_v))

    # phase lane: held from 0, rotating from onset, flipped out after flip-out
    order = np.argsort(np.array(phase_t), kind="stable")
    rec.log(
        "/phase",
        rr.StateConfiguration(values=list(PHASES), colors=np.array(_PHASE_COLOURS, dtype=np.uint32)),
        static=True,
    )
    rec.send_columns(
        "/phase",
        indexes=_time_cols(np.array(phase_t)[order]),
        columns=rr.StateChange.columns(state=[phase_s[i] for i in order]),
    )
    return {"texts": len(texts), "markers": len(marks_t), "phases": len(phase_t)}


def _summary_markdown(name: str, video_path: Path, video_codec: str, size: tuple[int, int], mode: str,
                      n_frames: int, video_start_s: float | None, events: Mapping[str, Any] | None) -> str:
    lines = [
        f"# {name}",
        "",
        f"- video: `{video_path.name}` ({video_codec}, {size[0]}×{size[1]} px, {n_frames} frames, {mode})",
        f"- video start on the log clock: {'n/a' if video_start_s is None else f'{video_start_s:.6f} s'}",
    ]
    events = events or {}
    for key in ("onset", "flipout"):
        ev = events.get(key)
        if ev:
            lines.append(
                f"- {key}: θ = {_fmt(ev.get('theta_deg'), '.2f', '°')} at t = {_fmt(ev.get('time_s'), '.3f', ' s')}, "
                f"p = {_fmt(ev.get('pressure_bar'), '.3f', ' bar')}, f_p = {_fmt(ev.get('preload_N'), '.3f', ' N')}"
            )
        elif key in events:
            lines.append(f"- {key}: none")
    ras = events.get("rest_angles") or []
    if ras:
        lines += ["", "| p (bar) | f_p (N) | θ rest (°) | spread (°) |", "| --- | --- | --- | --- |"]
        for ra in ras:
            lines.append(
                f"| {_fmt(ra.get('pressure_bar'), '.3f', '')} | {_fmt(ra.get('preload_N'), '.3f', '')} "
                f"| {_fmt(ra.get('theta_deg'), '.2f', '')} | {_fmt(ra.get('theta_spread_deg'), '.2f', '')} |"
            )
    for key in ("model", "comparison"):
        val = events.get(key)
        if val:
            lines += ["", f"## {key}", "", "```json", json.dumps(val, indent=2, default=str, allow_nan=True), "```"]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- blueprint


def build_blueprint(name: str, *, size: tuple[int, int] | None = None, torque: bool = False) -> rrb.Blueprint:
    """Video + overlays on the left; θ, pressure, force (torque), phase, events on the right."""
    bounds = None
    if size is not None:
        w, h = size
        bounds = rrb.VisualBounds2D(x_range=[-0.5, w - 0.5], y_range=[-0.5, h - 0.5])
    right = [
        rrb.TimeSeriesView(origin="/plots/theta", name="θ (deg)"),
        rrb.TimeSeriesView(origin="/plots/pressure", name="pressure (bar)"),
        rrb.TimeSeriesView(origin="/plots/force", name="force (N)"),
    ]
    shares = [3, 2, 2]
    if torque:
        right.append(rrb.TimeSeriesView(origin="/plots/torque", name="torque (N·m)"))
        shares.append(2)
    right.append(rrb.StateTimelineView(origin="/", contents=["+ /phase", "+ /tracking"], name="phase / tracking"))
    right.append(rrb.TextLogView(origin="/events", name="events"))
    shares += [1, 2]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="/camera", name=f"{name}: video", visual_bounds=bounds),
                rrb.TextDocumentView(origin="/summary", name="summary"),
                row_shares=[4, 1],
            ),
            rrb.Vertical(*right, row_shares=shares),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=VIDEO_TIMELINE),
    )


# --------------------------------------------------------------------------- entry point


def write_recording(
    path: str | os.PathLike,
    *,
    name: str,
    video_path: str | os.PathLike,
    video_codec: str,
    theta_df: pd.DataFrame,
    synced: pd.DataFrame | None = None,
    pressure_log: pd.DataFrame | None = None,
    ft_log: pd.DataFrame | None = None,
    video_start_s: float | None = None,
    events: Mapping[str, Any] | None = None,
    model_theta_r: pd.DataFrame | None = None,
    recording_id: str | None = None,
    video_size: tuple[int, int] | None = None,
    jpeg_max_width: int = JPEG_MAX_WIDTH,
    jpeg_quality: int = JPEG_QUALITY,
) -> Path:
    """Write the experiment as one ``.rrd`` file, atomically.

    Parameters
    ----------
    path : path-like
        Output ``.rrd``; its folder must exist.  Complete or absent, never
        half-written (a temporary file beside it is renamed on success).
    name : str
        Experiment name (recording name, view titles).
    video_path : path-like
        The experiment video.
    video_codec : str
        Its FFmpeg codec name.  ``av1``, ``h264``, ``hevc`` in an MP4/MOV are
        embedded as a video asset (by reference); anything else (``mpeg4``,
        ``mjpeg`` ...) is decoded and logged as JPEG frames, at most
        ``jpeg_max_width`` px wide, quality ``jpeg_quality``.
    theta_df : DataFrame
        The tracker's table (``frame, time_s, theta_deg, status``, optionally
        ``m{i}_x_px, m{i}_y_px``); see docs/theta-csv.md.
    synced : DataFrame, optional
        One row per frame (``time_s, log_time_s, pressure_bar, normal_N``,
        maybe F/T).  Used for ``video_start_s`` when not given, and for the
        pressure / force plots when the raw logs are not given.
    pressure_log, ft_log : DataFrame, optional
        Raw logs (``log_time_s`` + value columns), put on the video timeline
        as ``log_time_s - video_start_s`` (times before/after the video are
        kept).
    video_start_s : float, optional
        Log-clock time of frame 0.  Needed with raw logs unless ``synced``
        gives it.
    events : dict, optional
        The events.json content (``onset``, ``flipout``, ``rest_angles``,
        ``model``, ``comparison``).
    model_theta_r : DataFrame, optional
        ``time_s, theta_r_deg``: the model's predicted rest angle.
    recording_id : str, optional
        rerun recording id; a fresh UUID if None.
    video_size : (w, h), optional
        Frame size in px; probed from the file if None.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InputError
        A table lacks a required column, raw logs without a video start, an
        unreadable video.  No file is left behind.
    """
    path = Path(path)
    video_path = Path(video_path)
    codec = str(video_codec).lower()

    # ---- validate before touching the disk
    _require(theta_df, ["frame", "time_s", "theta_deg"], "theta_df")
    if synced is not None:
        _require(synced, ["time_s"], "synced")
    if pressure_log is not None:
        _require(pressure_log, ["log_time_s", "pressure_bar"], "pressure_log")
    if ft_log is not None:
        _require(ft_log, ["log_time_s"], "ft_log")
    if model_theta_r is not None:
        _require(model_theta_r, ["time_s", "theta_r_deg"], "model_theta_r")
    t_chk = pd.to_numeric(theta_df["time_s"], errors="coerce").to_numpy(float)
    if not np.isfinite(t_chk).all():
        bad = int(np.flatnonzero(~np.isfinite(t_chk))[0])
        raise InputError(f"theta_df: time_s is missing or not a number in row {bad}")
    if not video_path.is_file():
        raise InputError(f"{video_path}: video file not found")
    vstart = _resolve_video_start(video_start_s, synced)
    if vstart is None and (pressure_log is not None or ft_log is not None):
        raise InputError("raw pressure/F/T logs given without video_start_s (and no synced table to read it from)")
    size = tuple(int(v) for v in video_size) if video_size is not None else _probe_video(video_path)
    ids = _marker_ids(theta_df)
    t_frames = theta_df["time_s"].to_numpy(float)
    frames = theta_df["frame"].to_numpy(np.int64)
    torque = any(c in (ft_log.columns if ft_log is not None else ()) or
                 c in (synced.columns if synced is not None else ()) for c in ("tx_Nm", "ty_Nm", "tz_Nm"))

    blueprint = build_blueprint(name, size=size, torque=torque)
    rec = rr.RecordingStream("rotrack", recording_id=recording_id or str(uuid.uuid4()))
    with atomic_path(path) as tmp:
        # strict: any rerun API problem raises here instead of a warning and a silently
        # incomplete recording (thread-local; other threads are unaffected)
        with catch_and_log_exceptions("write_recording", strict=True):
            try:
                rec.save(tmp, default_blueprint=blueprint)
                rec.send_recording_name(name)
                _write_contents(
                    rec, name=name, video_path=video_path, codec=codec, size=size, theta_df=theta_df,
                    ids=ids, t_frames=t_frames, frames=frames, synced=synced, pressure_log=pressure_log,
                    ft_log=ft_log, vstart=vstart, events=events, model_theta_r=model_theta_r,
                    jpeg_max_width=int(jpeg_max_width), jpeg_quality=int(jpeg_quality),
                )
            finally:
                rec.disconnect()  # flushes and writes the footer (also on error, before the unlink)
    return path


def _write_contents(
    rec: rr.RecordingStream, *, name: str, video_path: Path, codec: str, size: tuple[int, int],
    theta_df: pd.DataFrame, ids: list[int], t_frames: np.ndarray, frames: np.ndarray,
    synced: pd.DataFrame | None, pressure_log: pd.DataFrame | None, ft_log: pd.DataFrame | None,
    vstart: float | None, events: Mapping[str, Any] | None, model_theta_r: pd.DataFrame | None,
    jpeg_max_width: int, jpeg_quality: int,
) -> None:
    # ---- the video
    n_video = None
    mode = "embedded video"
    if codec in REFERENCE_CODECS:
        n_video = _video_by_reference(rec, video_path, "/camera/video")
        if n_video is not None:
            rec.log("/camera/video", _pixel_transform(), static=True)
    if n_video is None:
        mode = f"JPEG frames (≤ {jpeg_max_width} px wide)"
        n_video = _video_as_jpeg(rec, video_path, "/camera/video", jpeg_max_width, jpeg_quality)

    # ---- overlays
    _log_markers(rec, theta_df, ids, radius=max(2.0, size[0] / 240))

    # ---- θ and tracking status
    _style(rec, "/plots/theta/measured", "θ measured (deg)", (66, 165, 245), 2.0)
    _send_scalars(rec, "/plots/theta/measured", t_frames, theta_df["theta_deg"].to_numpy(float), frames)
    if model_theta_r is not None:
        _style(rec, "/plots/theta/model_rest", "θ_r model (deg)", (255, 167, 38), 1.5)
        _send_scalars(rec, "/plots/theta/model_rest", model_theta_r["time_s"].to_numpy(float),
                      model_theta_r["theta_r_deg"].to_numpy(float))
    if "status" in theta_df.columns:
        rec.log("/tracking", rr.StateConfiguration(values=list(_STATUS_COLOURS), colors=np.array(list(_STATUS_COLOURS.values()), dtype=np.uint32)), static=True)
        _log_run_lengths(rec, "/tracking", t_frames, frames, theta_df["status"].fillna("lost").to_numpy())

    # ---- pressure, preload, F/T: raw logs on the video timeline, else the synced table
    if pressure_log is not None:
        p_t = pressure_log["log_time_s"].to_numpy(float) - vstart
        p_v = pressure_log["pressure_bar"].to_numpy(float)
    elif synced is not None and "pressure_bar" in synced.columns:
        p_t, p_v = synced["time_s"].to_numpy(float), synced["pressure_bar"].to_numpy(float)
    else:
        p_t = p_v = None
    if p_t is not None:
        _style(rec, "/plots/pressure", "pressure (bar)", (38, 198, 218), 2.0)
        _send_scalars(rec, "/plots/pressure", p_t, p_v)

    src = None
    if ft_log is not None:
        src, src_t = ft_log, ft_log["log_time_s"].to_numpy(float) - vstart
    elif synced is not None:
        src, src_t = synced, synced["time_s"].to_numpy(float)
    if src is not None:
        if "normal_N" in src.columns:  # the sensor's reading f_n(θ), not the preload f_p (docs/conventions.md)
            _style(rec, "/plots/force/normal", "normal force f_n (N)", (236, 236, 236), 2.0)
            _send_scalars(rec, "/plots/force/normal", src_t, src["normal_N"].to_numpy(float))
        for col, entity in FT_CHANNELS.items():
            if col in src.columns:
                ch = entity.rsplit("/", 1)[1]
                unit = "N" if col.endswith("_N") else "N·m"
                _style(rec, entity, f"{ch} ({unit})", _FT_COLOURS[ch], 1.0)
                _send_scalars(rec, entity, src_t, src[col].to_numpy(float))

    # ---- events, phase lane, summary
    _log_events(rec, events, theta_df, vstart)
    rec.log(
        "/summary",
        rr.TextDocument(
            _summary_markdown(name, video_path, codec, size, mode, n_video, vstart, events),
            media_type=rr.MediaType.MARKDOWN,
        ),
        static=True,
    )


# --------------------------------------------------------------------------
# calibration plots: the finger table over pressure
# --------------------------------------------------------------------------

_STIFF_SERIES = (
    ("k_x_N_per_mm", "k_x", "N/mm"),
    ("k_y_N_per_mm", "k_y", "N/mm"),
    ("k_z_N_per_mm", "k_z", "N/mm"),
    ("preload_N", "preload", "N"),
)


def write_stiffness_recording(path: str | os.PathLike, table: pd.DataFrame, *, name: str = "finger stiffness",
                              recording_id: str | None = None) -> Path:
    """The paper's Fig. "stiff_measure" as a rerun recording.

    The x axis is pressure: a sequence timeline ``pressure_mbar`` (integer
    millibar).  One series per offset under ``/stiffness/k_x``,
    ``/stiffness/k_y``, ``/stiffness/k_z`` (N/mm) and ``/stiffness/preload``
    (N), e.g. ``/stiffness/k_y/offset_30mm``; a blueprint with one
    time-series view each.

    Parameters
    ----------
    path : path-like
        ``.rrd`` to write (atomically).
    table : DataFrame
        The finger table (``offset_mm, pressure_bar, preload_N,
        k_x_N_per_mm, k_y_N_per_mm, k_z_N_per_mm``, docs/finger-table.md).
    """
    path = Path(path)
    _require(table, ("offset_mm", "pressure_bar") + tuple(c for c, _, _ in _STIFF_SERIES), "finger table")
    rec = rr.RecordingStream("rotrack", recording_id=recording_id or str(uuid.uuid4()))
    views = [rrb.TimeSeriesView(origin=f"/stiffness/{label}", name=f"{label} ({unit})") for _, label, unit in _STIFF_SERIES]
    blueprint = rrb.Blueprint(rrb.Grid(*views), rrb.TimePanel(timeline="pressure_mbar"))
    palette = [(230, 57, 70), (29, 53, 87), (69, 123, 157), (42, 157, 143), (233, 196, 106), (244, 162, 97)]
    with atomic_path(path) as tmp:
        with catch_and_log_exceptions("write_stiffness_recording", strict=True):
            try:
                rec.save(tmp, default_blueprint=blueprint)
                rec.send_recording_name(name)
                for j, (off, g) in enumerate(table.sort_values("pressure_bar").groupby("offset_mm", sort=True)):
                    mbar = np.round(g["pressure_bar"].to_numpy(float) * 1000).astype(np.int64)
                    for col, label, _ in _STIFF_SERIES:
                        v = g[col].to_numpy(float)
                        keep = np.isfinite(v)
                        if not keep.any():
                            continue
                        entity = f"/stiffness/{label}/offset_{off:g}mm"
                        _style(rec, entity, f"offset {off:g} mm", palette[j % len(palette)])
                        rec.log(entity, rr.SeriesPoints(names=f"offset {off:g} mm",
                                                        colors=[palette[j % len(palette)]]), static=True)
                        rec.send_columns(entity, indexes=[rr.TimeColumn("pressure_mbar", sequence=mbar[keep])],
                                         columns=rr.Scalars.columns(scalars=v[keep]))
            finally:
                rec.disconnect()
    return path


# --------------------------------------------------------------------------
# a campaign: the summary of many experiments
# --------------------------------------------------------------------------

#: (entity, summary column, label, unit, colour) of the campaign recording's series.
_CAMPAIGN_SERIES = (
    ("/campaign/onset_preload/measured", "onset_preload_N", "onset preload measured", "N", (66, 165, 245)),
    ("/campaign/onset_preload/predicted", "predicted_instability_preload_N", "instability preload model", "N",
     (255, 167, 38)),
    ("/campaign/flipout_angle/measured", "flipout_angle_deg", "flip-out angle measured", "deg", (66, 165, 245)),
    ("/campaign/flipout_angle/predicted", "predicted_flipout_angle_deg", "slip angle model", "deg", (255, 167, 38)),
    ("/campaign/onset_pressure/measured", "onset_pressure_bar", "onset pressure measured", "bar", (66, 165, 245)),
    ("/campaign/onset_pressure/flipout", "flipout_pressure_bar", "flip-out pressure", "bar", (239, 83, 80)),
    ("/campaign/rest_angle_error", "rest_angle_error_deg", "rest-angle error (mean |meas − model|)", "deg",
     (171, 71, 188)),
    ("/campaign/tracked_fraction", "tracked_fraction", "tracked fraction", "–", (102, 187, 106)),
    ("/campaign/sync_confidence", "sync_confidence", "sync confidence", "–", (38, 198, 218)),
)


def write_campaign_recording(path: str | os.PathLike, summary: pd.DataFrame, *,
                             plateaus: pd.DataFrame | None = None,
                             curves: Mapping[str, pd.DataFrame] | None = None,
                             name: str = "campaign", recording_id: str | None = None) -> Path:
    """A campaign summary (:func:`analysis.campaign.campaign_summary`) as a rerun recording.

    Timeline ``experiment`` (sequence: the summary's row number): one point
    series per summary column in :data:`_CAMPAIGN_SERIES` under
    ``/campaign/...`` (measured and model side by side), the experiment's
    name as a text log on ``/campaign/experiments``; ``/campaign/summary``:
    the table as markdown (static).  With ``plateaus``
    (:func:`analysis.campaign.plateau_table`): ``/rest_angles/measured`` and
    ``/rest_angles/model`` on the same timeline (one point per plateau).
    With ``curves`` (name → DataFrame ``pressure_bar, theta_deg``): θ over
    pressure per experiment, ``/instabil_results/<name>`` on the sequence
    timeline ``pressure_mbar`` (integer millibar).  Written atomically.
    """
    path = Path(path)
    _require(summary, ("name",) + tuple(c for _, c, _, _, _ in _CAMPAIGN_SERIES), "campaign summary")
    rec = rr.RecordingStream("rotrack", recording_id=recording_id or str(uuid.uuid4()))
    idx = np.arange(len(summary), dtype=np.int64)
    groups = ("onset_preload", "flipout_angle", "onset_pressure")
    views = [rrb.TimeSeriesView(origin=f"/campaign/{g}", name=g.replace("_", " ")) for g in groups]
    views += [rrb.TimeSeriesView(origin="/campaign/rest_angle_error", name="rest-angle error (deg)"),
              rrb.TimeSeriesView(origin="/campaign/tracked_fraction", name="tracked fraction")]
    if plateaus is not None and len(plateaus):
        views.append(rrb.TimeSeriesView(origin="/rest_angles", name="rest angles (deg)"))
    main = [rrb.Grid(*views), rrb.Vertical(rrb.TextDocumentView(origin="/campaign/summary"),
                                           rrb.TextLogView(origin="/campaign/experiments"))]
    if curves:
        main.insert(1, rrb.TimeSeriesView(origin="/instabil_results", name="θ over pressure (deg)"))
    blueprint = rrb.Blueprint(rrb.Horizontal(*main), rrb.TimePanel(timeline="experiment"))
    palette = [(66, 165, 245), (255, 167, 38), (102, 187, 106), (239, 83, 80), (171, 71, 188), (38, 198, 218),
               (255, 238, 88), (141, 110, 99), (236, 64, 122), (120, 144, 156)]
    names = [str(n) for n in summary["name"]]
    with atomic_path(path) as tmp:
        with catch_and_log_exceptions("write_campaign_recording", strict=True):
            try:
                rec.save(tmp, default_blueprint=blueprint)
                rec.send_recording_name(name)
                for entity, col, label, unit, colour in _CAMPAIGN_SERIES:
                    v = pd.to_numeric(summary[col], errors="coerce").to_numpy(float)
                    keep = np.isfinite(v)
                    if not keep.any():
                        continue
                    rec.log(entity, rr.SeriesPoints(names=f"{label} ({unit})", colors=[colour], marker_sizes=4.0),
                            static=True)
                    rec.send_columns(entity, indexes=[rr.TimeColumn("experiment", sequence=idx[keep])],
                                     columns=rr.Scalars.columns(scalars=v[keep]))
                for i, n in enumerate(names):
                    rec.set_time("experiment", sequence=int(i))
                    st = summary["status"].iloc[i] if "status" in summary.columns else ""
                    rec.log("/campaign/experiments", rr.TextLog(f"{i}: {n} ({st})"))
                rec.reset_time()
                if plateaus is not None and len(plateaus):
                    pos = {n: i for i, n in enumerate(names)}
                    pi = np.array([pos.get(str(n), -1) for n in plateaus["name"]], dtype=np.int64)
                    for entity, col, label, colour in (("/rest_angles/measured", "measured_deg", "measured", palette[0]),
                                                       ("/rest_angles/model", "predicted_deg", "model θ_r", palette[1])):
                        v = pd.to_numeric(plateaus[col], errors="coerce").to_numpy(float)
                        keep = np.isfinite(v) & (pi >= 0)
                        if not keep.any():
                            continue
                        rec.log(entity, rr.SeriesPoints(names=f"{label} (deg)", colors=[colour], marker_sizes=4.0),
                                static=True)
                        rec.send_columns(entity, indexes=[rr.TimeColumn("experiment", sequence=pi[keep])],
                                         columns=rr.Scalars.columns(scalars=v[keep]))
                for j, (n, c) in enumerate((curves or {}).items()):
                    p = pd.to_numeric(c["pressure_bar"], errors="coerce").to_numpy(float)
                    th = pd.to_numeric(c["theta_deg"], errors="coerce").to_numpy(float)
                    keep = np.isfinite(p) & np.isfinite(th)
                    if not keep.any():
                        continue
                    mbar = np.round(p[keep] * 1000).astype(np.int64)
                    order = np.argsort(mbar, kind="stable")
                    entity = "/instabil_results/" + "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in str(n))
                    rec.log(entity, rr.SeriesPoints(names=str(n), colors=[palette[j % len(palette)]], marker_sizes=2.0),
                            static=True)
                    rec.send_columns(entity, indexes=[rr.TimeColumn("pressure_mbar", sequence=mbar[order])],
                                     columns=rr.Scalars.columns(scalars=th[keep][order]))
                rec.log("/campaign/summary", rr.TextDocument(_campaign_markdown(summary), media_type=rr.MediaType.MARKDOWN),
                        static=True)
            finally:
                rec.disconnect()
    return path


def _campaign_markdown(summary: pd.DataFrame) -> str:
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
