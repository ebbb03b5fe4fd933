"""Write one experiment as a rerun recording (``.rrd``) for the rerun viewer.

This is the only module of rotrack that imports ``rerun``; what it logs is
computed without rerun in :mod:`rotrack.analysis.recording_content`.
Entity paths, timelines, units and the blueprint are described in
docs/recording.md; units and time bases in docs/conventions.md.

Everything is logged column-wise (``send_columns``) with the smallest
faithful layout: one multi-series entity per sensor (the F/T sensor's force
channels in one ``Scalars`` column of width k, not one entity per channel),
marker labels and colours once (an annotation context and class ids), styles
static.  Timelines: ``video_time`` (video presentation time, frame 0 = 0,
integer ns; **nothing is logged before 0 on it**, so the viewer opens on
frame 0 with the video showing), ``frame`` (per-frame data) and ``log_time``
(the raw logs' own clock, every sample, including those before the video).
The only per-frame Python loop is the JPEG fallback for codecs the viewer
cannot decode.
"""

from __future__ import annotations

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

from rotrack.analysis.outputs import marker_ids
from rotrack.analysis.recording_content import (
    RecordingInputs,
    campaign_markdown,
    event_entries,
    require_columns,
    resolve_video_start,
    state_changes,
    summary_markdown,
    to_nanos,
)
from rotrack.errors import InputError
from rotrack.fileio import atomic_path

__all__ = [
    "VIDEO_TIMELINE",
    "REFERENCE_CODECS",
    "JPEG_MAX_WIDTH",
    "JPEG_QUALITY",
    "FORCE_CHANNELS",
    "TORQUE_CHANNELS",
    "FT_ENTITY",
    "smallest_faithful",
    "data_resolution",
    "canonical_codec",
    "write_recording",
    "build_blueprint",
    "write_stiffness_recording",
    "write_campaign_recording",
]

VIDEO_TIMELINE = "video_time"

#: FFmpeg codec names the viewer decodes from an embedded MP4 (AV1 natively;
#: H.264/H.265 with an ``ffmpeg`` >= 5.1 on the viewer machine's PATH).
REFERENCE_CODECS = frozenset({"av1", "h264", "hevc"})
#: Containers ``rr.AssetVideo`` understands.
_MP4_SUFFIXES = {".mp4": "video/mp4", ".m4v": "video/mp4", ".mov": "video/mp4"}

JPEG_MAX_WIDTH = 1280
JPEG_QUALITY = 80
_JPEG_BATCH = 16  # frames decoded/encoded/sent together in the fallback

#: The F/T sensor's entity and the archetype name of its columns (``ft:fx_N`` …).
FT_ENTITY = "/plots/ft"
FT_ARCHETYPE = "ft"
#: (column, series name, colour) of the force plot, in this order (those present are logged).
FORCE_CHANNELS = (
    ("normal_N", "normal force f_n (N)", (236, 236, 236)),  # what the sensor read (docs/conventions.md)
    ("preload_N", "preload f_p (N)", (200, 120, 200)),      # synced.csv from a finger table without F/T
    ("fx_N", "fx (N)", (230, 80, 80)),
    ("fy_N", "fy (N)", (80, 200, 90)),
    ("fz_N", "fz (N)", (80, 140, 240)),
)
#: (column, series name, colour) of the torque plot.
TORQUE_CHANNELS = (
    ("tx_Nm", "tx (N·m)", (230, 80, 80)),
    ("ty_Nm", "ty (N·m)", (80, 200, 90)),
    ("tz_Nm", "tz (N·m)", (80, 140, 240)),
)
_DOT_COLOURS = np.array(
    [
        (255, 64, 64), (64, 220, 64), (64, 160, 255), (255, 200, 0),
        (255, 64, 255), (0, 230, 230), (255, 140, 0), (180, 120, 255),
    ],
    dtype=np.uint8,
)
_STATUS_COLOURS = {"tracked": 0x4CAF50FF, "interpolated": 0xFFCA28FF, "lost": 0xEF5350FF}


# --------------------------------------------------------------------------- time


def _time_cols(t_s: Any) -> list:
    """The one index of every temporal row: ``video_time`` (integer ns from frame 0)."""
    return [rr.TimeColumn(VIDEO_TIMELINE, duration=to_nanos(t_s))]


def canonical_codec(name: str) -> str:
    """An FFmpeg codec or decoder name -> the codec's canonical name (``libdav1d`` -> ``av1``)."""
    import av

    name = str(name).lower()
    try:
        return str(av.Codec(name, "r").canonical_name)
    except Exception:  # noqa: BLE001 - unknown to this FFmpeg: keep the name
        return name


# --------------------------------------------------------------------------- video


def _probe_video(path: Path) -> tuple[int, int]:
    from rotrack.tracker.video import probe

    info = probe(path)
    return int(info.width), int(info.height)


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
    rec.log(entity, asset, _pixel_transform(), static=True)  # one static row: one chunk
    rel = (ts - ts[0]).astype("timedelta64[ns]")  # video_time: frame 0 = 0
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn(VIDEO_TIMELINE, duration=rel)],
        columns=rr.VideoFrameReference.columns_nanos(ts),
    )
    return int(ts.size)


def _jpeg_size(w0: int, h0: int, max_width: int) -> tuple[int, int]:
    if w0 <= max_width:
        return w0, h0
    return max_width, max(2, int(round(h0 * max_width / w0 / 2)) * 2)


def _jpeg_batches(path: Path, max_width: int, quality: int) -> Iterator[tuple[list[bytes], list[float], int, int]]:
    """Decode ``path`` (:class:`rotrack.tracker.video.VideoReader`: the tracker's frame times) and yield
    batches of (jpeg bytes, time_s, source width, source height).  Memory is a few batches."""
    import cv2

    from rotrack.tracker.video import VideoReader

    params = [int(cv2.IMWRITE_JPEG_QUALITY), int(quality)]

    def encode(img: np.ndarray) -> bytes:
        ok, buf = cv2.imencode(".jpg", img, params)
        if not ok:
            raise RuntimeError("JPEG encoding failed")
        return buf.tobytes()

    reader = VideoReader(path)
    w0, h0 = reader.info.width, reader.info.height
    w, h = _jpeg_size(w0, h0, max_width)
    imgs: list[np.ndarray] = []
    times: list[float] = []
    with ThreadPoolExecutor(max_workers=max(1, min(4, os.cpu_count() or 1))) as pool:
        for fr in reader:
            if fr.damaged:  # a placeholder: no pixels to show at this time
                continue
            img = fr.bgr()
            imgs.append(cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA) if (w, h) != (w0, h0) else img.copy())
            times.append(fr.time_s)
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
            w, h = _jpeg_size(w0, h0, max_width)
            rec.log(entity, _pixel_transform(w0 / w, h0 / h), static=True)
            scaled = True
        rec.send_columns(
            entity,
            indexes=_time_cols(times),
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
    """The seen dots as Points2D keypoints of one class "marker pattern", one row per frame.

    Labels, colours and the stick are logged once, as the annotation context
    of ``/camera/markers``: keypoint i is "dot i" in its colour, and every pair of
    keypoints is connected, so the viewer draws the stick through the seen
    dots (>= 2) of every frame.  Per frame only the positions (float32) and
    the keypoint ids are stored.
    """
    if not ids or len(theta_df) == 0:
        return
    kp = [rr.AnnotationInfo(id=i, label=f"dot {i}", color=tuple(int(c) for c in _DOT_COLOURS[k % len(_DOT_COLOURS)]))
          for k, i in enumerate(ids)]
    pairs = [(a, b) for k, a in enumerate(ids) for b in ids[k + 1:]]
    context = rr.AnnotationContext([rr.ClassDescription(
        info=rr.AnnotationInfo(id=0, label="marker pattern", color=(255, 255, 255)),
        keypoint_annotations=kp, keypoint_connections=pairs)])
    x = np.column_stack([theta_df[f"m{i}_x_px"].to_numpy(float) for i in ids])
    y = np.column_stack([theta_df[f"m{i}_y_px"].to_numpy(float) for i in ids])
    # every frame holds all N dots in order (NaN where a dot is not seen: not drawn, nor its
    # stick segments), so the keypoint ids are one static list instead of one id per point
    positions = np.stack([x, y], axis=-1).reshape(-1, 2).astype(np.float32)
    rec.log("/camera/markers", context,
            rr.Points2D.from_fields(radii=[radius], class_ids=[0], keypoint_ids=np.asarray(ids, dtype=np.uint16),
                                    draw_order=[30.0]),
            static=True)  # one static row: one chunk
    rec.send_columns(
        "/camera/markers",
        indexes=_time_cols(theta_df["time_s"]),
        columns=rr.Points2D.columns(positions=positions).partition(np.full(len(theta_df), len(ids), dtype=np.int64)),
    )


# --------------------------------------------------------------------------- scalars


def _style(rec: rr.RecordingStream, entity: str, names: Sequence[str] | str, colours: Sequence[Sequence[int]],
           width: float = 1.5) -> None:
    names = [names] if isinstance(names, str) else list(names)
    rec.log(entity, rr.SeriesLines(names=names, colors=[tuple(c) for c in colours], widths=[width] * len(names)),
            static=True)


def _send_scalars(rec: rr.RecordingStream, entity: str, t_s: np.ndarray, values: np.ndarray) -> int:
    """Per-frame (or per-event) samples of one series: the finite ones at video time >= 0; returns how many."""
    t_s = np.asarray(t_s, dtype=float)
    values = np.asarray(values, dtype=float)
    keep = np.isfinite(values) & np.isfinite(t_s) & (t_s >= 0)
    if not keep.any():
        return 0
    rec.send_columns(
        entity,
        indexes=_time_cols(t_s[keep]),
        columns=rr.Scalars.columns(scalars=values[keep]),
    )
    return int(keep.sum())


def _log_theta(rec: rr.RecordingStream, theta_df: pd.DataFrame, model_theta_r: pd.DataFrame | None) -> None:
    """``/plots/theta``: one row per frame, θ measured and (when given) the model's θ_r as two series.

    NaN (a lost frame; no model value) leaves a gap in that line.  When the
    model's times are not frame times it goes to ``/plots/theta/model_rest``.
    """
    t = theta_df["time_s"].to_numpy(float)
    th = theta_df["theta_deg"].to_numpy(float)
    names, colours, cols = ["θ measured (deg)"], [(66, 165, 245)], [th]
    separate = None
    if model_theta_r is not None:
        ns = to_nanos(t).astype(np.int64)
        m_ns = to_nanos(model_theta_r["time_s"].to_numpy(float)).astype(np.int64)
        m_v = model_theta_r["theta_r_deg"].to_numpy(float)
        pos = pd.Index(ns).get_indexer(m_ns)
        if (pos >= 0).all() and pd.Index(ns).is_unique:
            col = np.full(len(t), np.nan)
            col[pos] = m_v
            names.append("θ_r model (deg)")
            colours.append((255, 167, 38))
            cols.append(col)
        else:
            separate = (model_theta_r["time_s"].to_numpy(float), m_v)
    values = np.column_stack(cols)
    keep = np.isfinite(t) & (t >= 0) & np.isfinite(values).any(axis=1)
    _style(rec, "/plots/theta", names, colours, 2.0)
    if keep.any():
        rec.send_columns("/plots/theta", indexes=_time_cols(t[keep]),
                         columns=rr.Scalars.columns(scalars=values[keep] if values.shape[1] > 1 else values[keep, 0]))
    if separate is not None:
        _style(rec, "/plots/theta/model_rest", "θ_r model (deg)", [(255, 167, 38)], 1.5)
        _send_scalars(rec, "/plots/theta/model_rest", *separate)


def _log_states(rec: rr.RecordingStream, entity: str, t_s: np.ndarray, states: Sequence[str]) -> None:
    """A StateChange at each change of ``states``."""
    ch = state_changes(states)
    if not ch.size:
        return
    rec.send_columns(
        entity,
        indexes=_time_cols(np.asarray(t_s)[ch]),
        columns=rr.StateChange.columns(state=np.asarray(states).astype(str)[ch].tolist()),
    )


# --------------------------------------------------------------------------- events


def _log_events(rec: rr.RecordingStream, events: Any, theta_df: pd.DataFrame, video_start_s: float | None) -> dict:
    """TextLog ``/events`` (onset, flip-out, each rest plateau) and the ``/phase`` lane."""
    e = event_entries(events, theta_df, video_start_s)
    if e.texts:
        rec.send_columns(
            "/events",
            indexes=_time_cols([r[0] for r in e.texts]),
            columns=rr.TextLog.columns(text=[r[2] for r in e.texts], level=[r[1] for r in e.texts]),
        )
    _log_states(rec, "/phase", np.array([p[0] for p in e.phases]), [p[1] for p in e.phases])
    return {"texts": len(e.texts), "phases": len(e.phases)}


# --------------------------------------------------------------------------- blueprint


def _ft_view(title: str, component: str, channels, present: Sequence[str]) -> rrb.TimeSeriesView:
    """A time-series view of one list component of ``/plots/ft`` (one line per list element)."""
    from rerun.blueprint.encodings import ComponentSourceKind, VisualizerComponentMapping

    chans = [(label, colour) for col, label, colour in channels if col in present]
    vis = rr.SeriesLines(names=[n for n, _ in chans], colors=[c for _, c in chans]).visualizer(
        mappings=[VisualizerComponentMapping(target="Scalars:scalars", source_kind=ComponentSourceKind.SourceComponent,
                                             source_component=f"{FT_ARCHETYPE}:{component}", selector="[]")])
    return rrb.TimeSeriesView(origin=FT_ENTITY, contents=f"+ {FT_ENTITY}", name=title, overrides={FT_ENTITY: [vis]})


def build_blueprint(name: str, *, size: tuple[int, int] | None = None, torque: bool = False,
                    ft_columns: Sequence[str] = ()) -> rrb.Blueprint:
    """Video + overlays on the left; θ, pressure, force (torque), phase, events on the right.

    Every plot is on ``video_time`` from frame 0 (nothing is logged before
    it), and the time series views share their time axis (rerun's default
    ``LinkToGlobal``): zooming or panning one moves them all.
    """

    def plot(origin: str, title: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(origin=origin, name=title)

    right = [plot("/plots/theta", "θ (deg)"), plot("/plots/pressure", "pressure (bar)")]
    shares = [3, 2]
    if any(c in ft_columns for c, _, _ in FORCE_CHANNELS):
        right.append(_ft_view("force (N)", "force", FORCE_CHANNELS, ft_columns))
        shares.append(2)
    if torque and any(c in ft_columns for c, _, _ in TORQUE_CHANNELS):
        right.append(_ft_view("torque (N·m)", "torque", TORQUE_CHANNELS, ft_columns))
        shares.append(2)
    right.append(rrb.StateTimelineView(origin="/", contents=["+ /phase", "+ /tracking"], name="phase / tracking"))
    right.append(rrb.TextLogView(origin="/events", name="events"))
    shares += [1, 2]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin="/camera", name=f"{name}: video"),
                rrb.TextDocumentView(origin="/summary", name="summary"),
                row_shares=[4, 1],
            ),
            rrb.Vertical(*right, row_shares=shares),
            column_shares=[3, 2],
        ),
    )


# --------------------------------------------------------------------------- entry point


def write_recording(
    path: str | os.PathLike,
    result: Any,
    *,
    recording_id: str | None = None,
    jpeg_max_width: int = JPEG_MAX_WIDTH,
    jpeg_quality: int = JPEG_QUALITY,
) -> Path:
    """Write one experiment as one ``.rrd`` file, atomically.

    Parameters
    ----------
    path : path-like
        Output ``.rrd``; its folder must exist.  Complete or absent, never
        half-written (a temporary file beside it is renamed on success).
    result : ProcessResult or RecordingInputs
        What :func:`rotrack.process_experiment` returned, or the recording's
        inputs built directly (:class:`~rotrack.analysis.recording_content.RecordingInputs`).
    recording_id : str, optional
        rerun recording id; a fresh UUID if None.
    jpeg_max_width, jpeg_quality : int
        Size (px) and JPEG quality of the frames logged for a codec the
        viewer cannot play (``mpeg4``, ``mjpeg`` ...).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InputError
        A table lacks a required column, raw logs without a video start, an
        unreadable video, ``result`` of another type.  No file is left behind.
    """
    if not isinstance(result, RecordingInputs):
        if not all(hasattr(result, a) for a in ("experiment", "theta", "events_json_dict")):
            raise InputError(f"result = {type(result).__name__} is invalid: expected a ProcessResult or RecordingInputs")
        result = RecordingInputs.from_result(result)
    data = result
    name, theta_df, synced = data.name, data.theta_df, data.synced
    pressure_log, ft_log, model_theta_r = data.pressure_log, data.ft_log, data.model_theta_r
    video_start_s, video_size, video_codec = data.video_start_s, data.video_size, data.video_codec
    path = Path(path)
    video_path = data.video_path
    codec = canonical_codec(video_codec)

    # ---- validate before touching the disk
    require_columns(theta_df, ["frame", "time_s", "theta_deg"], "theta_df")
    if synced is not None:
        require_columns(synced, ["time_s"], "synced")
    if pressure_log is not None:
        require_columns(pressure_log, ["log_time_s", "pressure_bar"], "pressure_log")
    if ft_log is not None:
        require_columns(ft_log, ["log_time_s"], "ft_log")
    if model_theta_r is not None:
        require_columns(model_theta_r, ["time_s", "theta_r_deg"], "model_theta_r")
    t_chk = pd.to_numeric(theta_df["time_s"], errors="coerce").to_numpy(float)
    if not np.isfinite(t_chk).all():
        bad = int(np.flatnonzero(~np.isfinite(t_chk))[0])
        raise InputError(f"theta_df: time_s is missing or not a number in row {bad}")
    if not video_path.is_file():
        raise InputError(f"{video_path}: video file not found")
    vstart = resolve_video_start(video_start_s, synced)
    if vstart is None and (pressure_log is not None or ft_log is not None):
        raise InputError("raw pressure/F/T logs given without video_start_s (and no synced table to read it from)")
    size = tuple(int(v) for v in video_size) if video_size is not None else _probe_video(video_path)
    ids = marker_ids(theta_df)
    ft_src = ft_log if ft_log is not None else synced
    ft_columns = [c for c, _, _ in FORCE_CHANNELS + TORQUE_CHANNELS if ft_src is not None and c in ft_src.columns]
    if any(c.startswith("f") for c in ft_columns):
        ft_columns = [c for c in ft_columns if c != "normal_N"]  # as _log_ft
    blueprint = build_blueprint(name, size=size, torque=True, ft_columns=ft_columns)
    rec = rr.RecordingStream("rotrack", recording_id=recording_id or str(uuid.uuid4()))
    with atomic_path(path) as tmp:
        # strict: any rerun API problem raises here instead of a warning and a silently
        # incomplete recording (thread-local; other threads are unaffected)
        with catch_and_log_exceptions("write_recording", strict=True):
            try:
                rec.save(tmp, default_blueprint=blueprint)
                rec.send_recording_name(name)
                _write_contents(rec, data, codec=codec, size=size, ids=ids, vstart=vstart,
                                jpeg_max_width=int(jpeg_max_width), jpeg_quality=int(jpeg_quality))
            finally:
                rec.disconnect()  # flushes and writes the footer (also on error, before the unlink)
    return path


def data_resolution(values: np.ndarray, *, max_decimals: int = 9) -> float | None:
    """The decimal quantum of logged values (1e-5 for a CSV with 5 decimals), or None if they have none.

    The smallest ``10**-k`` (k <= ``max_decimals``) of which every finite value
    is a whole multiple, to 1e-3 of the quantum.
    """
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return None
    for k in range(max_decimals + 1):
        scaled = v * 10.0**k
        if np.all(np.abs(scaled - np.round(scaled)) <= 1e-3):
            return 10.0**-k
    return None


def smallest_faithful(values: np.ndarray) -> np.ndarray:
    """``values`` as float32 when that moves no sample by half the data's own resolution, else float64.

    The resolution is the values' decimal quantum (:func:`data_resolution`:
    a sensor log written with 5 decimals has 1e-5); values without one
    (computed, continuous) stay float64.
    """
    v = np.asarray(values, dtype=np.float64)
    q = data_resolution(v)
    if q is None:
        return v
    fin = v[np.isfinite(v)]
    err = float(np.max(np.abs(fin.astype(np.float32).astype(np.float64) - fin))) if fin.size else 0.0
    return v.astype(np.float32) if err < 0.5 * q else v


def _fixed_lists(values: np.ndarray):
    """(N, k) -> an Arrow array of N fixed-size lists of k (float32 when faithful, else float64)."""
    import pyarrow as pa

    v = smallest_faithful(values)
    return pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(v).ravel()), v.shape[1])


def _log_ft(rec: rr.RecordingStream, src: pd.DataFrame, video_t: np.ndarray) -> list[str]:
    """The F/T sensor as ONE entity ``/plots/ft``: per sample one row with two components,
    ``ft:force`` (the force channels present, :data:`FORCE_CHANNELS` order) and ``ft:torque``.

    One row per sample for the whole sensor (not one entity per channel)
    stores the row ids and times once; the force and torque views plot the
    lists through component mappings (selector ``[]``, :func:`build_blueprint`).
    Samples before frame 0 are not logged (``video_time`` starts at the
    video).  Returns the channel columns logged.
    """
    video_t = np.asarray(video_t, dtype=float)
    groups = {name: [c for c, _, _ in chans if c in src.columns]
              for name, chans in (("force", FORCE_CHANNELS), ("torque", TORQUE_CHANNELS))}
    if any(c.startswith("f") for c in groups["force"]):
        # normal_N of an F/T log is |normal channel|, already plotted as that channel
        groups["force"] = [c for c in groups["force"] if c != "normal_N"]
    groups = {k: v for k, v in groups.items() if v}
    if not groups:
        return []
    allcols = [c for v in groups.values() for c in v]
    values = np.column_stack([src[c].to_numpy(float) for c in allcols])
    keep = np.isfinite(video_t) & (video_t >= 0) & np.isfinite(values).any(axis=1)
    if not keep.any():
        return []
    comps = {name: _fixed_lists(src.loc[keep, cols].to_numpy(float)) for name, cols in groups.items()}
    rec.send_columns(FT_ENTITY, indexes=_time_cols(video_t[keep]),
                     columns=rr.DynamicArchetype.columns(archetype=FT_ARCHETYPE, components=comps))
    return allcols


def _write_contents(rec: rr.RecordingStream, data: RecordingInputs, *, codec: str, size: tuple[int, int],
                    ids: list[int], vstart: float | None, jpeg_max_width: int, jpeg_quality: int) -> None:
    name, video_path, theta_df, synced = data.name, data.video_path, data.theta_df, data.synced
    pressure_log, ft_log, events, model_theta_r = data.pressure_log, data.ft_log, data.events, data.model_theta_r
    t_frames = theta_df["time_s"].to_numpy(float)
    # ---- the video
    n_video = None
    mode = "embedded video"
    if codec in REFERENCE_CODECS:
        n_video = _video_by_reference(rec, video_path, "/camera/video")
    if n_video is None:
        mode = f"JPEG frames (≤ {jpeg_max_width} px wide)"
        n_video = _video_as_jpeg(rec, video_path, "/camera/video", jpeg_max_width, jpeg_quality)

    # ---- overlays
    _log_markers(rec, theta_df, ids, radius=max(2.0, size[0] / 240))

    # ---- θ (measured, and the model's rest angle beside it), tracking status
    _log_theta(rec, theta_df, model_theta_r)
    if "status" in theta_df.columns:
        rec.log("/tracking", rr.StateConfiguration(values=list(_STATUS_COLOURS),
                                                   colors=np.array(list(_STATUS_COLOURS.values()), dtype=np.uint32)),
                static=True)
        _log_states(rec, "/tracking", t_frames, theta_df["status"].astype(object).fillna("lost").to_numpy())

    # ---- pressure and F/T: raw logs on video_time from frame 0, else the synced table
    if pressure_log is not None:
        p_t, p_v = pressure_log["log_time_s"].to_numpy(float) - vstart, pressure_log["pressure_bar"].to_numpy(float)
    elif synced is not None and "pressure_bar" in synced.columns:
        p_t, p_v = synced["time_s"].to_numpy(float), synced["pressure_bar"].to_numpy(float)
    else:
        p_t = p_v = None
    if p_t is not None:  # one series: named by its entity, no style chunk
        _send_scalars(rec, "/plots/pressure", p_t, p_v)
    if ft_log is not None:
        _log_ft(rec, ft_log, ft_log["log_time_s"].to_numpy(float) - vstart)
    elif synced is not None:
        _log_ft(rec, synced, synced["time_s"].to_numpy(float))

    # ---- events, phase lane, summary
    _log_events(rec, events, theta_df, vstart)
    rec.log(
        "/summary",
        rr.TextDocument(
            summary_markdown(name, video_path.name, codec, size, mode, n_video, vstart, events),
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
    require_columns(table, ("offset_mm", "pressure_bar") + tuple(c for c, _, _ in _STIFF_SERIES), "finger table")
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
                        _style(rec, entity, f"offset {off:g} mm", [palette[j % len(palette)]])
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
    require_columns(summary, ("name",) + tuple(c for _, c, _, _, _ in _CAMPAIGN_SERIES), "campaign summary")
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
                rec.log("/campaign/summary", rr.TextDocument(campaign_markdown(summary), media_type=rr.MediaType.MARKDOWN),
                        static=True)
            finally:
                rec.disconnect()
    return path
