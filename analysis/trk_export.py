"""rotrack's marker tracks for Tracker: a ``.trk`` it opens and its delimited-text export.

:func:`write_trk` writes one ``PointMass`` per dot of a theta table;
:func:`write_tracker_txt` the layout of Tracker's "Export Data" (checked
against Tracker's writer, see docs/tracker-interop.md).
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.sax.saxutils import escape as _xml_escape

import numpy as np
import pandas as pd

from rotrack.analysis.outputs import marker_ids
from rotrack.analysis.trk import IMAGE_SUFFIXES, MEDIA_PKG, PANEL_CLASS, POINTMASS_CLASS, CoordFrame
from rotrack.errors import InputError
from rotrack.fileio import atomic_open

__all__ = ["write_trk", "write_tracker_txt", "format_tracker_number"]

_COLOURS = [(255, 0, 0), (0, 255, 255), (0, 200, 0), (255, 0, 255), (0, 0, 255), (255, 200, 0), (255, 128, 0)]


def _export_ids(df: pd.DataFrame) -> list[int]:
    """The marker numbers of a theta table (InputError if it has none)."""
    idx = marker_ids(df)
    if not idx:
        raise InputError("theta table: no m{i}_x_px / m{i}_y_px columns to export")
    return idx


def _delta_t_ms(df: pd.DataFrame, fps_or_times) -> float:
    """Mean frame interval, ms, from an fps, per-frame times (s) or the table's time_s."""
    if fps_or_times is None:
        if "time_s" not in df.columns:
            raise InputError("theta table: no time_s column; give fps_or_times")
        fps_or_times = df["time_s"].to_numpy(dtype=float)
    if np.isscalar(fps_or_times):
        fps = float(fps_or_times)
        if not fps > 0:
            raise InputError(f"fps: got {fps_or_times!r}, expected > 0")
        return 1000.0 / fps
    t = np.asarray(fps_or_times, dtype=float)
    frames = df["frame"].to_numpy(dtype=float) if len(t) == len(df) else np.arange(len(t), dtype=float)
    ok = np.isfinite(t)
    if ok.sum() < 2 or frames[ok][-1] == frames[ok][0]:
        raise InputError("frame times: need at least two finite times to get the mean frame interval")
    return 1000.0 * (t[ok][-1] - t[ok][0]) / (frames[ok][-1] - frames[ok][0])


def _d(v: float) -> str:
    """A double as Java would accept it."""
    return repr(float(v))


def _video_size(video_path: Path) -> tuple[int, int] | None:
    try:
        from rotrack.tracker.video import probe

        info = probe(video_path)
        return info.width, info.height
    except Exception:  # noqa: BLE001 - size is optional
        try:
            import cv2

            img = cv2.imread(str(video_path))
            return (img.shape[1], img.shape[0]) if img is not None else None
        except Exception:  # noqa: BLE001
            return None


def _default_coords(size: tuple[int, int] | None) -> CoordFrame:
    """Tracker-style default axes: origin at the image centre, angle 0, 1 px per unit."""
    if size is None:
        return CoordFrame()
    return CoordFrame(xorigin=size[0] / 2.0, yorigin=size[1] / 2.0)


def write_trk(
    path: str | os.PathLike,
    theta_df: pd.DataFrame,
    *,
    video_path: str | os.PathLike,
    fps_or_times=None,
    size: tuple[int, int] | None = None,
    mass: float = 1.0,
) -> Path:
    """Write rotrack's measured dots as a Tracker ``.trk`` (one PointMass per dot).

    Parameters
    ----------
    path : path-like
        The .trk to write (atomically).
    theta_df : DataFrame
        rotrack's table: ``frame`` and ``m{i}_x_px, m{i}_y_px``; track ``m{i}``
        gets a step on every frame where dot i has both coordinates.
    video_path : path-like
        The video; written relative to the .trk's folder.  An image file is
        written as an ``ImageVideo`` (image sequence), anything else as a
        movie (``XuggleVideo``, as in Tracker's own example files).
    fps_or_times : float, array or None
        Frame rate, or per-frame times in s (one per row of ``theta_df``);
        None: ``theta_df["time_s"]``.  The clip's ``delta_t`` is the mean
        frame interval (Tracker has no per-frame times).
    size : (width, height) or None
        Frame size, px; None: probed from the video.  The coordinate system
        is Tracker's default look: origin at the image centre, angle 0,
        scale 1 (world units = px, y up).
    mass : float
        Mass written for every track.

    Returns
    -------
    Path of the written file.
    """
    path = Path(path)
    video_path = Path(video_path)
    idx = _export_ids(theta_df)
    dt_ms = _delta_t_ms(theta_df, fps_or_times)
    size = size or _video_size(video_path)
    cf = _default_coords(size)
    rel = os.path.relpath(video_path.resolve(), path.resolve().parent).replace(os.sep, "/")
    n_frames = int(theta_df["frame"].max()) + 1 if len(theta_df) else 0
    image_seq = video_path.suffix.lower() in IMAGE_SUFFIXES
    vclass = MEDIA_PKG + "ImageVideo" if image_seq else "org.opensourcephysics.media.xuggle.XuggleVideo"
    frames = theta_df["frame"].to_numpy(dtype=int)

    out: list[str] = ['<?xml version="1.0" encoding="UTF-8"?>', f'<object class="{PANEL_CLASS}">']

    def prop(indent: int, name: str, typ: str, value: str) -> None:
        out.append(f'{"    " * indent}<property name="{name}" type="{typ}">{value}</property>')

    prop(1, "semantic_version", "string", "5.1.5")
    if size:
        prop(1, "width", "double", _d(size[0]))
        prop(1, "height", "double", _d(size[1]))
    out.append('    <property name="videoclip" type="object">')
    out.append(f'    <object class="{MEDIA_PKG}VideoClip">')
    out.append('        <property name="video" type="object">')
    out.append(f'        <object class="{vclass}">')
    prop(3, "path", "string", _xml_escape(rel))
    if image_seq:
        prop(3, "delta_t", "double", _d(dt_ms))
    out.append("        </object>")
    out.append("        </property>")
    prop(2, "video_framecount", "int", str(n_frames))
    prop(2, "startframe", "int", "0")
    prop(2, "stepsize", "int", "1")
    prop(2, "stepcount", "int", str(n_frames))
    prop(2, "starttime", "double", "0.0")
    prop(2, "readout", "string", "frame")
    prop(2, "playallsteps", "boolean", "true")
    out.append("    </object>")
    out.append("    </property>")
    out.append('    <property name="clipcontrol" type="object">')
    out.append(f'    <object class="{MEDIA_PKG}StepperClipControl">')
    prop(2, "rate", "double", "1.0")
    prop(2, "delta_t", "double", _d(dt_ms))
    prop(2, "frame", "int", "0")
    out.append("    </object>")
    out.append("    </property>")
    out.append('    <property name="coords" type="object">')
    out.append(f'    <object class="{MEDIA_PKG}ImageCoordSystem">')
    prop(2, "fixedorigin", "boolean", "true")
    prop(2, "fixedangle", "boolean", "true")
    prop(2, "fixedscale", "boolean", "true")
    prop(2, "locked", "boolean", "false")
    out.append(f'        <property name="framedata" type="array" class="[L{MEDIA_PKG}ImageCoordSystem$FrameData;">')
    out.append('            <property name="[0]" type="object">')
    out.append(f'            <object class="{MEDIA_PKG}ImageCoordSystem$FrameData">')
    prop(4, "xorigin", "double", _d(cf.xorigin))
    prop(4, "yorigin", "double", _d(cf.yorigin))
    prop(4, "angle", "double", _d(cf.angle_deg))
    prop(4, "xscale", "double", _d(cf.xscale))
    prop(4, "yscale", "double", _d(cf.yscale))
    out.append("            </object>")
    out.append("            </property>")
    out.append("        </property>")
    out.append("    </object>")
    out.append("    </property>")
    out.append('    <property name="tracks" type="collection" class="java.util.ArrayList">')
    for k, i in enumerate(idx):
        x = theta_df[f"m{i}_x_px"].to_numpy(dtype=float)
        y = theta_df[f"m{i}_y_px"].to_numpy(dtype=float)
        r, g, bl = _COLOURS[k % len(_COLOURS)]
        out.append('        <property name="item" type="object">')
        out.append(f'        <object class="{POINTMASS_CLASS}">')
        prop(3, "mass", "double", _d(mass))
        prop(3, "name", "string", f"m{i}")
        out.append('            <property name="color" type="object">')
        out.append('            <object class="java.awt.Color">')
        prop(4, "red", "int", str(r))
        prop(4, "green", "int", str(g))
        prop(4, "blue", "int", str(bl))
        prop(4, "alpha", "int", "255")
        out.append("            </object>")
        out.append("            </property>")
        prop(3, "footprint", "string", "Footprint.Diamond")
        prop(3, "visible", "boolean", "true")
        prop(3, "trail", "boolean", "true")
        out.append(f'            <property name="framedata" type="array" class="[L{POINTMASS_CLASS}$FrameData;">')
        for n, xv, yv in zip(frames, x, y):
            if not (np.isfinite(xv) and np.isfinite(yv)):
                continue
            out.append(f'                <property name="[{int(n)}]" type="object">')
            out.append(f'                <object class="{POINTMASS_CLASS}$FrameData">')
            prop(5, "x", "double", _d(xv))
            prop(5, "y", "double", _d(yv))
            out.append("                </object>")
            out.append("                </property>")
        out.append("            </property>")
        out.append('            <property name="keyFrames" type="array" class="[I"/>')
        out.append("        </object>")
        out.append("        </property>")
    out.append("    </property>")
    out.append("</object>")
    with atomic_open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(out) + "\n")
    return path


def format_tracker_number(v: float, decimal: str = ".") -> str:
    """A number the way Tracker's export writes it: ``0.000000E0``, ``-1.234560E-3``; '' for NaN."""
    if v is None or not np.isfinite(v):
        return ""
    mant, exp = f"{float(v):.6E}".split("E")
    s = f"{mant}E{int(exp)}"
    if s.startswith("-") and float(mant) == 0.0:
        s = s[1:]
    return s.replace(".", decimal) if decimal != "." else s


def write_tracker_txt(
    path: str | os.PathLike,
    theta_df: pd.DataFrame,
    *,
    fps_or_times=None,
    video_path: str | os.PathLike | None = None,
    size: tuple[int, int] | None = None,
    delimiter: str = "\t",
    decimal: str = ".",
) -> Path:
    """Write the dots as Tracker's delimited-text export ("Export Data"): one shared ``t``, then ``x y`` per dot.

    Layout, as Tracker's own writer and OSP DataTool's multi-track import
    expect (docs/tracker-interop.md): with more than one track a first line
    ``#multi:``; the names line, with a leading delimiter and each track's
    name above its first data column (``\tm0\t\tm1\t`` for two tracks);
    the header with **one** shared ``t`` column, then each track's ``x y``
    (``t\tx\ty\tx\ty``); one row per frame from the first to the last frame
    any dot has, blank cells where a dot is not seen; no trailing delimiter.
    Every line has the header's number of cells.  Numbers ``0.000000E0``.

    ``t`` is Tracker's clip time ``frame·delta_t`` in s (clip from frame 0,
    starttime 0; delta_t = mean frame interval, as :func:`write_trk`), ``x,
    y`` are world units of the same default axes as :func:`write_trk`
    (origin at the image centre when the size is known — from ``size`` or
    ``video_path`` — else at the top-left; 1 unit = 1 px; y up).
    """
    path = Path(path)
    idx = _export_ids(theta_df)
    dt_s = _delta_t_ms(theta_df, fps_or_times) / 1000.0
    if size is None and video_path is not None:
        size = _video_size(Path(video_path))
    cf = _default_coords(size)
    df = theta_df.sort_values("frame")
    have = np.zeros(len(df), dtype=bool)
    for i in idx:
        have |= np.isfinite(df[f"m{i}_x_px"].to_numpy(dtype=float)) & np.isfinite(df[f"m{i}_y_px"].to_numpy(dtype=float))
    rows = np.flatnonzero(have)
    dl = delimiter
    lines: list[str] = ["#multi:"] if len(idx) > 1 else []
    lines.append(dl.join([""] + [cell for i in idx for cell in (f"m{i}", "")]))
    lines.append(dl.join(["t"] + ["x", "y"] * len(idx)))
    if len(rows):
        sub = df.iloc[rows[0] : rows[-1] + 1]
        t = sub["frame"].to_numpy(dtype=float) * dt_s
        cols = [[format_tracker_number(v, decimal) for v in t]]
        for i in idx:
            X, Y = cf.to_world(sub[f"m{i}_x_px"].to_numpy(dtype=float), sub[f"m{i}_y_px"].to_numpy(dtype=float))
            ok = np.isfinite(X) & np.isfinite(Y)
            cols.append([format_tracker_number(v, decimal) if k else "" for v, k in zip(X, ok)])
            cols.append([format_tracker_number(v, decimal) if k else "" for v, k in zip(Y, ok)])
        lines.extend(dl.join(cells) for cells in zip(*cols))
    with atomic_open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(lines) + "\n")
    return path
