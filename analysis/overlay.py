"""The track burnt into the video: markers, stick, θ, status, pressure and events (``rotrack overlay``).

For talks and for checking a track by eye, as Tracker and Kinovea users do.
Every source frame of the chosen range is decoded (PyAV), drawn on with cv2
and encoded to H.264 with the **source's presentation timestamps**, so the
overlay has the same frame count and the same times as the video, variable
frame rates included.  What is drawn is described in docs/overlay.md;
coordinates follow docs/conventions.md (pixel centres at integers).

Nothing here decides anything: the frame's status colours what is drawn and
lost or interpolated frames are marked as such (a coloured border and a
label), so a wrong track is visible at a glance.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np
import pandas as pd

from rotrack.analysis.outputs import find_table, marker_ids, read_table, read_theta_table
from rotrack.errors import InputError
from rotrack.validate import check_number, fmt_value

__all__ = [
    "STATUS_BGR",
    "OverlayParams",
    "OverlaySummary",
    "load_result",
    "parse_frame_range",
    "draw_overlay",
    "render_overlay",
]

#: Colour of each status (BGR): markers, border and label are drawn in it.
STATUS_BGR = {"tracked": (60, 200, 60), "interpolated": (0, 200, 255), "lost": (40, 40, 235)}
_EVENT_BGR = {"onset": (255, 255, 255), "flipout": (255, 80, 255)}
_FONT = 0  # cv2.FONT_HERSHEY_SIMPLEX


@dataclass(frozen=True)
class OverlayParams:
    """What the overlay draws and how it is encoded.

    Parameters
    ----------
    scale : float
        Output size / source size (0 < scale <= 4), rounded to even pixels.
    frames : (first, stop) or None
        Source frames ``first <= frame < stop`` only (``--frames A:B``);
        None: every frame.
    ring_radius_px : float or None
        Radius of the ring drawn round each marker, source px; None: 2 % of
        the frame's short side (at least 6 px).
    crf : int
        H.264 constant rate factor (0..51, lower = better).
    """

    scale: float = 1.0
    frames: tuple[int, int] | None = None
    ring_radius_px: float | None = None
    crf: int = 20

    def __post_init__(self) -> None:
        check_number("scale", self.scale, gt=0.0, le=4.0)
        check_number("crf", self.crf, ge=0, le=51, integer=True)
        if self.ring_radius_px is not None:
            check_number("ring_radius_px", self.ring_radius_px, ge=1.0, unit="px")
        if self.frames is not None:
            a, b = self.frames
            if not (isinstance(a, (int, np.integer)) and isinstance(b, (int, np.integer)) and 0 <= a < b):
                raise InputError(f"frames: got {self.frames!r}, expected (first, stop) with 0 <= first < stop")


@dataclass(frozen=True)
class OverlaySummary:
    """What :func:`render_overlay` wrote."""

    path: Path
    n_frames: int
    first_frame: int
    width: int
    height: int
    n_tracked: int
    n_interpolated: int
    n_lost: int

    def text(self) -> str:
        last = self.first_frame + self.n_frames - 1
        return (f"wrote {self.path}: {self.n_frames} frames ({self.first_frame}-{last}), {self.width}x{self.height} px, "
                f"H.264 with the source's timestamps; {self.n_tracked} tracked, {self.n_interpolated} interpolated, "
                f"{self.n_lost} lost")


def parse_frame_range(text: str, *, option: str = "--frames") -> tuple[int, int]:
    """``"A:B"`` -> (A, B): frames A <= frame < B (``"A:"`` to the end is ``(A, 2**62)``)."""
    parts = str(text).split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        a = int(parts[0]) if parts[0].strip() else 0
        b = int(parts[1]) if parts[1].strip() else 2**62
    except ValueError:
        raise InputError(f"{option}: got {text!r}, expected FIRST:STOP frame numbers (e.g. 100:200, or 100: to the end)") from None
    if not 0 <= a < b:
        raise InputError(f"{option}: got {text!r}, expected 0 <= FIRST < STOP")
    return a, b


def load_result(source: str | os.PathLike) -> tuple[pd.DataFrame, pd.DataFrame | None, dict | None]:
    """A result folder (``process`` / ``track`` output) or a theta table -> (theta, synced or None, events or None).

    A folder must hold ``theta.csv`` or ``theta.parquet``; ``synced.*`` and
    ``events.json`` beside it are used when present.
    """
    source = Path(source)
    if source.is_dir():
        th = find_table(source, "theta")
        if th is None:
            raise InputError(f"{source}: no theta.csv or theta.parquet in this folder (expected a rotrack result folder)")
        folder = source
    elif source.is_file():
        th, folder = source, source.parent
    else:
        raise InputError(f"{source}: no such file or folder")
    theta = read_theta_table(th)
    sy = find_table(folder, "synced")
    synced = read_table(sy, need=("frame", "time_s"), what="synced table") if sy is not None else None
    events = None
    ev = folder / "events.json"
    if ev.is_file():
        try:
            events = json.loads(ev.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise InputError(f"{ev}: not valid JSON ({exc})") from None
    return theta, synced, events


def _get(obj: Any, key: str) -> Any:
    if obj is None:
        return None
    if isinstance(obj, Mapping):
        return obj.get(key)
    return getattr(obj, key, None)


def _event_frames(events: Any) -> dict[str, int]:
    out = {}
    for key in ("onset", "flipout"):
        fr = _get(_get(events, key), "frame")
        if fr is not None:
            out[key] = int(fr)
    return out


def _to_out(xy: np.ndarray, s: float) -> np.ndarray:
    """Source px -> output px (pixel centres at integers on both grids)."""
    return (np.asarray(xy, float) + 0.5) * s - 0.5


def _fixed(p) -> tuple[int, int]:
    """A point for cv2's ``shift=4`` sub-pixel drawing."""
    return int(round(p[0] * 16)), int(round(p[1] * 16))


def _label(img: np.ndarray, text: str, org: tuple[int, int], scale: float, colour, thick: int = 1,
           box: bool = True) -> None:
    """Text at ``org`` (baseline left), on a dark box so it reads on any background."""
    import cv2

    if box:
        (tw, th), base = cv2.getTextSize(text, _FONT, scale, thick)
        x0, y0 = max(org[0] - 2, 0), max(org[1] - th - 3, 0)
        x1, y1 = min(org[0] + tw + 2, img.shape[1]), min(org[1] + base + 1, img.shape[0])
        if x1 > x0 and y1 > y0:
            img[y0:y1, x0:x1] = (img[y0:y1, x0:x1].astype(np.uint16) * 2 // 5).astype(np.uint8)
    cv2.putText(img, text, org, _FONT, scale, colour, thick, cv2.LINE_AA)


def _timeline(width: int, status: np.ndarray, events: dict[str, int], n_total: int) -> np.ndarray:
    """(8, width, 3) strip: the status of every frame of the range, event ticks."""
    idx = np.minimum((np.arange(width) * n_total) // max(width, 1), n_total - 1)
    codes = np.array([STATUS_BGR.get(str(s), STATUS_BGR["lost"]) for s in status], dtype=np.uint8)
    strip = np.repeat(codes[idx][None], 8, axis=0)
    return strip


def draw_overlay(img: np.ndarray, row: Mapping[str, Any], *, ids: list[int], scale: float = 1.0,
                 ring_radius_px: float = 8.0, sync_row: Mapping[str, Any] | None = None,
                 events: dict[str, int] | None = None, frame_range: tuple[int, int] = (0, 1),
                 strip: np.ndarray | None = None) -> np.ndarray:
    """Draw one frame's overlay onto ``img`` (BGR, already at the output size), in place; returns ``img``.

    Parameters
    ----------
    img : ndarray (H, W, 3) uint8
    row : mapping
        The frame's row of the theta table (``frame, time_s, theta_deg,
        status``, ``m{i}_x_px, m{i}_y_px``).
    ids : list of int
        Marker numbers to draw.
    scale : float
        Output px per source px.
    ring_radius_px : float
        Marker ring radius, source px.
    sync_row : mapping or None
        The frame's row of the synced table (``pressure_bar``, ``normal_N``; ``preload_N``
        from a finger table without F/T).
    events : dict
        Event name (``onset``, ``flipout``) -> frame.
    frame_range : (first, last)
        Frames of the whole overlay (for the timeline cursor).
    strip : ndarray or None
        The timeline strip (:func:`_timeline`), drawn along the bottom.
    """
    import cv2

    h, w = img.shape[:2]
    status = str(row.get("status", "lost")) if row.get("status") is not None else "lost"
    colour = STATUS_BGR.get(status, STATUS_BGR["lost"])
    fs = max(0.4, min(w, h) / 900.0)
    th_txt = max(1, int(round(fs * 1.5)))
    events = events or {}
    frame = int(row["frame"])

    # markers and the stick
    pts = []
    for i in ids:
        x, y = row.get(f"m{i}_x_px"), row.get(f"m{i}_y_px")
        if x is None or y is None or not (np.isfinite(x) and np.isfinite(y)):
            continue
        pts.append((i, _to_out((x, y), scale)))
    if len(pts) >= 2:
        cv2.polylines(img, [np.array([_fixed(p) for _, p in pts], np.int32)], False, (255, 255, 255),
                      max(1, int(round(scale))), cv2.LINE_AA, shift=4)
    r = ring_radius_px * scale
    for i, p in pts:
        cv2.circle(img, _fixed(p), int(round(r * 16)), colour, max(2, int(round(2 * scale))), cv2.LINE_AA, shift=4)
        _label(img, str(i), (int(p[0] + r + 5), int(p[1] - r - 3)), fs * 0.8, colour, th_txt)

    # lost / interpolated frames: a border in the status colour and a label
    if status != "tracked":
        b = max(4, int(round(min(w, h) / 100)))
        cv2.rectangle(img, (b // 2, b // 2), (w - 1 - b // 2, h - 1 - b // 2), colour, b)

    # text panel
    theta = row.get("theta_deg")
    lines = [(f"frame {frame}   t = {fmt_value(row.get('time_s'), '.3f', ' s', missing='-')}", (255, 255, 255)),
             (f"theta = {fmt_value(theta, '+.2f', ' deg', missing='-')}   {status.upper()}", colour)]
    if sync_row is not None:
        fn = sync_row.get("normal_N")
        has_fn = fn is not None and isinstance(fn, (int, float)) and math.isfinite(float(fn))
        force = (f"f_n = {fmt_value(fn, '.2f', ' N', missing='-')}" if has_fn  # what the sensor read; else a finger table's f_p
                 else f"f_p = {fmt_value(sync_row.get('preload_N'), '.2f', ' N', missing='-')}")
        lines.append((f"p = {fmt_value(sync_row.get('pressure_bar'), '.3f', ' bar', missing='-')}   {force}", (255, 230, 160)))
    for key, label in (("onset", "rotation onset"), ("flipout", "flip-out")):
        if key in events:
            mark = "  <<" if frame == events[key] else ""
            lines.append((f"{label}: frame {events[key]}{mark}" if frame >= events[key] else f"{label}: later",
                           _EVENT_BGR[key] if frame >= events[key] else (170, 170, 170)))
    lh = int(32 * fs)
    x0, y0 = int(10 * fs) + 6, int(10 * fs) + 6
    box_w = int(max(cv2.getTextSize(t, _FONT, fs, th_txt)[0][0] for t, _ in lines)) + 16
    roi = img[y0 - 4: y0 + lh * len(lines) + 8, x0 - 4: x0 + box_w]
    roi[:] = (roi.astype(np.uint16) * 2 // 5).astype(np.uint8)
    for k, (t, c) in enumerate(lines):
        _label(img, t, (x0 + 4, y0 + lh * (k + 1) - int(8 * fs)), fs, c, th_txt, box=False)

    # banner on the event frame and just after it
    for key, label in (("onset", "ROTATION ONSET"), ("flipout", "FLIP-OUT")):
        if key in events and 0 <= frame - events[key] < 15:
            size = cv2.getTextSize(label, _FONT, fs * 1.6, th_txt + 1)[0]
            _label(img, label, ((w - size[0]) // 2, int(h * 0.12) + size[1]), fs * 1.6, _EVENT_BGR[key], th_txt + 1)

    # timeline along the bottom: status per frame, event ticks, cursor
    if strip is not None:
        sh = strip.shape[0]
        img[h - sh:, :] = strip[:, :w]
        a, b = frame_range
        span = max(b - a, 1)
        for key, fr in events.items():
            if a <= fr <= b:
                xk = int((fr - a) * (w - 1) / span)
                cv2.line(img, (xk, h - sh - 6), (xk, h - 1), _EVENT_BGR[key], 2)
        xc = int((frame - a) * (w - 1) / span)
        cv2.line(img, (xc, h - sh - 10), (xc, h - 1), (255, 255, 255), 3)
    return img


def render_overlay(
    video: str | os.PathLike,
    theta: pd.DataFrame,
    out: str | os.PathLike,
    *,
    synced: pd.DataFrame | None = None,
    events: Any = None,
    params: OverlayParams = OverlayParams(),
    progress: Any = None,
) -> OverlaySummary:
    """Write the overlay video of a track.

    The overlay has one frame per source frame of the range, at the source's
    presentation times (exactly, for a source with a 1/90000 s time base such
    as rotrack's own; to 1/90000 s otherwise); a range ``frames=(A, B)``
    starts at time 0: its times are the source's minus frame A's.

    Parameters
    ----------
    video : path-like
        The source video (the one ``theta`` was tracked from).
    theta : DataFrame
        Its theta table (docs/theta-csv.md): one row per frame, ``frame,
        time_s, theta_deg, status``, optionally ``m{i}_x_px, m{i}_y_px``.
    out : path-like
        The ``.mp4`` to write (atomically: complete or absent).
    synced : DataFrame, optional
        The synced table (``frame``, ``pressure_bar``, ``normal_N``) for the
        pressure line.
    events : mapping or object, optional
        events.json content (or the typed events): ``onset`` and ``flipout``
        with their ``frame``.
    params : OverlayParams
    progress : callable(done, total), bool or None
        A callback, True (a ``tqdm.auto`` bar), False, or None: a bar only in
        an interactive session (:mod:`rotrack.progress`).

    Returns
    -------
    OverlaySummary

    Raises
    ------
    InputError
        Unreadable video, a theta table without the needed columns or whose
        frames do not match the video (frame count, timestamps), an empty
        frame range.
    """
    import cv2

    from rotrack.tracker.video import write_video  # the project's H.264 writer (PyAV)
    from rotrack.tracker.video import VideoReader, probe

    video = Path(video)
    out = Path(out)
    for col in ("frame", "time_s", "theta_deg", "status"):
        if col not in theta.columns:
            raise InputError(f"theta table: no column {col!r} (expected rotrack's theta table, docs/theta-csv.md)")
    info = probe(video)
    th = theta.drop_duplicates("frame").set_index("frame", drop=False).sort_index()
    n_src = int(th.index.max()) + 1 if len(th) else 0
    first, stop = params.frames if params.frames is not None else (0, n_src)
    stop = min(stop, n_src)
    if first >= stop:
        raise InputError(f"--frames: {first}:{stop} holds no frame of the theta table (frames 0-{n_src - 1})")
    sel = th.loc[first:stop - 1]
    ids = marker_ids(theta)
    sw, sh = info.width, info.height
    ow, oh = max(2, int(round(sw * params.scale / 2)) * 2), max(2, int(round(sh * params.scale / 2)) * 2)
    sx = ow / sw
    ring = params.ring_radius_px or max(6.0, 0.02 * min(sw, sh))
    ev_frames = _event_frames(events)
    strip = _timeline(ow, sel["status"].astype(str).to_numpy(), ev_frames, len(sel))
    sync_rows = None
    if synced is not None and "frame" in synced.columns:
        sync_rows = synced.drop_duplicates("frame").set_index("frame")
    th_rows = sel.to_dict("index")
    times: list[float] = []
    counts = {"tracked": 0, "interpolated": 0, "lost": 0}

    def frames() -> Iterator[np.ndarray]:
        reader = VideoReader(video)
        for fr in reader:
            if fr.index < first:
                continue
            if fr.index >= stop:
                break
            row = th_rows.get(fr.index)
            if row is None:
                raise InputError(f"theta table: no row for frame {fr.index} of {video}")
            if abs(float(row["time_s"]) - fr.time_s) > 1e-3:
                raise InputError(
                    f"theta table: frame {fr.index} is at t = {float(row['time_s']):.6f} s but {video} shows it at "
                    f"{fr.time_s:.6f} s; was the table tracked from another video?")
            if fr.damaged:  # no pixels: a marked grey frame keeps the frame count and the timing
                img = np.full((oh, ow, 3), 96, np.uint8)
                cv2.putText(img, "DAMAGED FRAME (not decodable)", (10, oh // 2), cv2.FONT_HERSHEY_SIMPLEX,
                            max(0.5, ow / 1280), (0, 0, 255), 2, cv2.LINE_AA)
            else:
                img = fr.bgr()
                img = cv2.resize(img, (ow, oh), interpolation=cv2.INTER_AREA) if (ow, oh) != (sw, sh) else img.copy()
            srow = None if sync_rows is None or fr.index not in sync_rows.index else sync_rows.loc[fr.index]
            draw_overlay(img, row, ids=ids, scale=sx, ring_radius_px=ring, sync_row=srow, events=ev_frames,
                         frame_range=(first, stop - 1), strip=strip)
            st = str(row["status"])
            counts[st if st in counts else "lost"] += 1
            times.append(fr.time_s)
            if progress is not None and len(times) % 16 == 0:
                progress(len(times), len(sel))
            yield img
        if not times:
            raise InputError(f"{video}: no frame in {first}:{stop} could be decoded")
        if len(times) < len(sel):
            raise InputError(f"{video}: decodes {first + len(times)} frames, but the theta table has {n_src}; "
                             "was it tracked from another video?")

    # the source's presentation times; a range A:B starts at 0 (its times minus frame A's): an MP4
    # starting later keeps its start only to the movie timescale's 1 ms, which would shift every frame
    src_times = sel["time_s"].to_numpy(float)
    from rotrack.progress import progress_callback

    progress, close = progress_callback(progress, out.name)
    try:
        write_video(out, frames(), fps=info.fps_nominal or 30.0, times_s=src_times - src_times[0], codec="h264",
                    crf=params.crf)
        if progress is not None:
            progress(len(times), len(sel))
    finally:
        close()
    return OverlaySummary(out, len(times), first, ow, oh, counts["tracked"], counts["interpolated"], counts["lost"])
