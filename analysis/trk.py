"""Tracker (Open Source Physics) ``.trk`` files: read them, θ from clicked tracks.

`Tracker <https://physlets.org/tracker/>`_ is the video-analysis program many
physics labs use for hand-clicked tracks.  This module reads a ``.trk``
(OSP XMLControl XML): the video, the clip timing, the coordinate system and
every ``PointMass`` track (:func:`read_trk`), and computes θ from two
hand-clicked point tracks, e.g. the two ends of a stick
(:func:`theta_from_tracks`).  Turning tracks into a theta table is
:mod:`rotrack.analysis.trk_import`; comparing with rotrack's θ
:mod:`rotrack.analysis.trk_compare`; writing ``.trk`` and Tracker's text
:mod:`rotrack.analysis.trk_export`.

Formats: docs/tracker-interop.md.
Angles: docs/conventions.md (θ in degrees, CCW on screen positive, unwrapped).

Frame numbers
-------------
Tracker's frame ``n`` is the video frame number, 0-based, the same numbering
as rotrack's ``frame`` column (decode order).  Tracker's time is
``t = starttime + (n - startframe) * delta_t`` (``delta_t`` = the *mean* frame
duration); rotrack's ``time_s`` is the presentation timestamp.  Comparisons
are made frame by frame, never by time.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rotrack.errors import InputError

__all__ = [
    "TRACKER_PKG",
    "MEDIA_PKG",
    "PANEL_CLASS",
    "POINTMASS_CLASS",
    "IMAGE_SUFFIXES",
    "CoordFrame",
    "CoordSystem",
    "TrkTrack",
    "TrkFile",
    "read_trk",
    "as_trkfile",
    "theta_from_tracks",
]

TRACKER_PKG = "org.opensourcephysics.cabrillo.tracker."
MEDIA_PKG = "org.opensourcephysics.media.core."
PANEL_CLASS = TRACKER_PKG + "TrackerPanel"
POINTMASS_CLASS = TRACKER_PKG + "PointMass"
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".gif", ".bmp", ".tif", ".tiff")


# --------------------------------------------------------------------------- data classes
@dataclass(frozen=True)
class CoordFrame:
    """Tracker's coordinate system on one frame (``ImageCoordSystem$FrameData``).

    Attributes
    ----------
    xorigin, yorigin : float
        Origin of the world axes, image px.
    angle_deg : float
        Angle of the world x axis, degrees, CCW on screen positive (Tracker
        stores degrees).
    xscale, yscale : float
        Image px per world unit.
    """

    xorigin: float = 0.0
    yorigin: float = 0.0
    angle_deg: float = 0.0
    xscale: float = 1.0
    yscale: float = 1.0

    def to_world(self, x_px, y_px) -> tuple[np.ndarray, np.ndarray]:
        """Image px (y down) -> world units (y up), Tracker's formula.

        φ = angle in radians, dx = x − xorigin, dy = y − yorigin:
        X = dx·cosφ/xscale − dy·sinφ/yscale, Y = −dx·sinφ/xscale − dy·cosφ/yscale.
        """
        phi = math.radians(self.angle_deg)
        dx = np.asarray(x_px, dtype=float) - self.xorigin
        dy = np.asarray(y_px, dtype=float) - self.yorigin
        X = dx * math.cos(phi) / self.xscale - dy * math.sin(phi) / self.yscale
        Y = -dx * math.sin(phi) / self.xscale - dy * math.cos(phi) / self.yscale
        return X, Y


@dataclass(frozen=True)
class CoordSystem:
    """Tracker's ``ImageCoordSystem``: per-frame origin, angle and scale.

    ``frames`` holds the stored (key) frames, sorted; a frame without an
    entry uses the last stored frame before it (the first one before any).
    A file with fixed origin/angle/scale stores only frame 0.
    """

    frames: tuple[tuple[int, CoordFrame], ...] = ((0, CoordFrame()),)
    fixed_origin: bool = True
    fixed_angle: bool = True
    fixed_scale: bool = True

    def at(self, n: int) -> CoordFrame:
        """The coordinate system in force on frame ``n``."""
        best = self.frames[0][1]
        for k, cf in self.frames:
            if k <= n:
                best = cf
            else:
                break
        return best

    def to_world(self, x_px, y_px, frames) -> tuple[np.ndarray, np.ndarray]:
        """Image px -> world units, each point with its own frame's system."""
        x = np.atleast_1d(np.asarray(x_px, dtype=float))
        y = np.atleast_1d(np.asarray(y_px, dtype=float))
        fr = np.broadcast_to(np.asarray(frames), x.shape)
        X = np.empty_like(x)
        Y = np.empty_like(y)
        for n in np.unique(fr):
            sel = fr == n
            X[sel], Y[sel] = self.at(int(n)).to_world(x[sel], y[sel])
        return X, Y


@dataclass(frozen=True, eq=False)
class TrkTrack:
    """One PointMass track.

    Attributes
    ----------
    name : str
    mass : float
        In the file's mass unit.
    data : DataFrame
        ``frame, x_px, y_px``: the marked frames only, sorted by frame, image
        px (origin top-left, y down).
    """

    name: str
    mass: float
    data: pd.DataFrame

    @property
    def frames(self) -> np.ndarray:
        return self.data["frame"].to_numpy()


@dataclass(frozen=True, eq=False)
class TrkFile:
    """What :func:`read_trk` reads from a Tracker ``.trk``.

    Attributes
    ----------
    path : Path
        The .trk file.
    video_path : Path or None
        The video, resolved relative to the .trk's folder.  For an image
        sequence (``ImageVideo``) the first image.
    video_class : str
        Java class of the video (``...XuggleVideo``, ``...ImageVideo`` ...).
    width, height : float or None
        Image size the file declares, px.
    video_framecount : int or None
    startframe, stepsize, stepcount : int
        The clip (``VideoClip``).
    starttime_ms : float
        Tracker time of ``startframe``, ms.
    delta_t_ms : float
        Frame duration Tracker uses, ms (clip control; else the video's own
        ``delta_t``; NaN when the file gives neither).
    coords : CoordSystem
    tracks : tuple of TrkTrack
        The ``PointMass`` tracks in file order (models ``DynamicParticle``
        and ``CenterOfMass`` are computed by Tracker and are not included).
    other_tracks : tuple of (name, class)
        Every other track (axes, tapes, models ...), for messages.
    """

    path: Path
    video_path: Path | None
    video_class: str
    width: float | None
    height: float | None
    video_framecount: int | None
    startframe: int
    stepsize: int
    stepcount: int
    starttime_ms: float
    delta_t_ms: float
    coords: CoordSystem
    tracks: tuple[TrkTrack, ...]
    other_tracks: tuple[tuple[str, str], ...] = field(default_factory=tuple)

    @property
    def track_names(self) -> list[str]:
        return [t.name for t in self.tracks]

    @property
    def is_image_sequence(self) -> bool:
        return self.video_class.endswith("ImageVideo") or (
            self.video_path is not None and self.video_path.suffix.lower() in IMAGE_SUFFIXES
        )

    def track(self, name: str) -> TrkTrack:
        """The PointMass track called ``name`` (InputError listing the others)."""
        for t in self.tracks:
            if t.name == name:
                return t
        names = ", ".join(repr(n) for n in self.track_names)
        raise InputError(f"{self.path}: no PointMass track {name!r}; the file has {names}")

    def time_ms(self, frame) -> np.ndarray:
        """Tracker's time of video frame(s) ``frame``, ms: starttime + (n − startframe)·delta_t."""
        return self.starttime_ms + (np.asarray(frame, dtype=float) - self.startframe) * self.delta_t_ms

    def time_s(self, frame) -> np.ndarray:
        """Tracker's time of video frame(s) ``frame``, s."""
        return self.time_ms(frame) / 1000.0

    def to_world(self, x_px, y_px, frames) -> tuple[np.ndarray, np.ndarray]:
        """Image px -> Tracker world units (see :class:`CoordFrame`)."""
        return self.coords.to_world(x_px, y_px, frames)


# --------------------------------------------------------------------------- XML reading
def _decode(raw: bytes) -> str:
    """UTF-8 if it decodes, else Latin-1 (Tracker writes some Latin-1 files declaring UTF-8)."""
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


_DECL = re.compile(r"^\s*<\?xml[^>]*\?>", re.S)


def _parse_xml(path: Path) -> ET.Element:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if raw[:4] == b"PK\x03\x04" or zipfile.is_zipfile(path):
        raise InputError(f"{path}: is a zip (a Tracker .trz?); unzip it and give the .trk inside")
    text = _DECL.sub("", _decode(raw), count=1)
    try:
        # re-encoded as UTF-8 so the (possibly wrong) declared encoding plays no part
        return ET.fromstring(text.encode("utf-8"))
    except ET.ParseError as exc:
        raise InputError(f"{path}: not a Tracker .trk file (not XML: {exc})") from None


def _value(prop: ET.Element) -> Any:
    """Python value of one XMLControl ``<property>``."""
    typ = prop.get("type")
    text = prop.text or ""
    if typ == "string":
        return text
    if typ == "int":
        return int(text.strip())
    if typ == "double":
        return float(text.strip())
    if typ == "boolean":
        return text.strip().lower() == "true"
    if typ == "object":
        obj = prop.find("object")
        return _object(obj) if obj is not None else None
    if typ == "array":
        kids = list(prop.findall("property"))
        if len(kids) == 1 and kids[0].get("name") == "array" and kids[0].get("type") == "string":
            body = (kids[0].text or "").strip().strip("{}")
            return [s.strip() for s in body.split(",") if s.strip()]
        out: dict[Any, Any] = {}
        for k in kids:
            m = re.fullmatch(r"\[(\d+)\]", k.get("name", ""))
            out[int(m.group(1)) if m else k.get("name")] = _value(k)
        return out
    if typ == "collection":
        return [_value(k) for k in prop.findall("property")]
    return text


def _object(obj: ET.Element) -> dict[str, Any]:
    d: dict[str, Any] = {"__class__": obj.get("class", "")}
    for prop in obj.findall("property"):
        d[prop.get("name")] = _value(prop)
    return d


def _num(v, default=float("nan")) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return default


def read_trk(path: str | os.PathLike, *, check_video: bool = True) -> TrkFile:
    """Read a Tracker ``.trk`` file.

    Parameters
    ----------
    path : path-like
        The ``.trk`` (XML).  UTF-8, or Latin-1 even when it declares UTF-8.
    check_video : bool
        Require the video (first image of a sequence) to exist.

    Returns
    -------
    TrkFile

    Raises
    ------
    InputError
        (one line naming the file) unreadable, not XML, not a TrackerPanel,
        no PointMass track, or the video missing (the message names the
        resolved path).
    """
    path = Path(path)
    root = _parse_xml(path)
    if root.tag != "object" or root.get("class") != PANEL_CLASS:
        what = root.get("class") or f"<{root.tag}>"
        raise InputError(f"{path}: not a Tracker .trk file (root is {what}, expected a TrackerPanel)")
    panel = _object(root)

    clip = panel.get("videoclip") or {}
    video = clip.get("video") or {}
    ctrl = panel.get("clipcontrol") or {}
    video_rel = video.get("path")
    video_path = None
    if video_rel:
        vp = Path(video_rel.replace("\\", "/"))
        video_path = Path(os.path.normpath(vp if vp.is_absolute() else (path.parent / vp)))
    if check_video:
        if video_path is None:
            raise InputError(f"{path}: the .trk names no video")
        if not video_path.is_file():
            raise InputError(f"{path}: video not found: {video_path}")

    delta_t = _num(ctrl.get("delta_t"))
    if not math.isfinite(delta_t):
        delta_t = _num(video.get("delta_t"))

    coords_d = panel.get("coords") or {}
    cframes = []
    for n, fd in sorted((coords_d.get("framedata") or {}).items()):
        if isinstance(n, int) and isinstance(fd, dict):
            cframes.append(
                (
                    n,
                    CoordFrame(
                        xorigin=_num(fd.get("xorigin"), 0.0),
                        yorigin=_num(fd.get("yorigin"), 0.0),
                        angle_deg=_num(fd.get("angle"), 0.0),
                        xscale=_num(fd.get("xscale"), 1.0),
                        yscale=_num(fd.get("yscale"), 1.0),
                    ),
                )
            )
    coords = CoordSystem(
        frames=tuple(cframes) or ((0, CoordFrame()),),
        fixed_origin=bool(coords_d.get("fixedorigin", True)),
        fixed_angle=bool(coords_d.get("fixedangle", True)),
        fixed_scale=bool(coords_d.get("fixedscale", True)),
    )

    tracks: list[TrkTrack] = []
    others: list[tuple[str, str]] = []
    for item in panel.get("tracks") or []:
        if not isinstance(item, dict):
            continue
        cls = item.get("__class__", "")
        name = str(item.get("name", ""))
        if cls != POINTMASS_CLASS:
            others.append((name, cls.rsplit(".", 1)[-1]))
            continue
        rows = []
        for n, fd in sorted((item.get("framedata") or {}).items()):
            if isinstance(n, int) and isinstance(fd, dict) and "x" in fd and "y" in fd:
                rows.append((n, float(fd["x"]), float(fd["y"])))
        data = pd.DataFrame(rows, columns=["frame", "x_px", "y_px"]).astype(
            {"frame": "int64", "x_px": "float64", "y_px": "float64"}
        )
        tracks.append(TrkTrack(name=name, mass=_num(item.get("mass")), data=data))
    if not tracks:
        have = ", ".join(f"{n!r} ({c})" for n, c in others) or "none"
        raise InputError(f"{path}: no PointMass tracks (tracks in the file: {have})")

    def _int(v, default):
        try:
            return int(v)
        except (TypeError, ValueError):
            return default

    return TrkFile(
        path=path,
        video_path=video_path,
        video_class=str(video.get("__class__", "")),
        width=_num(panel.get("width"), None),
        height=_num(panel.get("height"), None),
        video_framecount=_int(clip.get("video_framecount"), None),
        startframe=_int(clip.get("startframe"), 0),
        stepsize=_int(clip.get("stepsize"), 1),
        stepcount=_int(clip.get("stepcount"), 0),
        starttime_ms=_num(clip.get("starttime"), 0.0),
        delta_t_ms=delta_t,
        coords=coords,
        tracks=tuple(tracks),
        other_tracks=tuple(others),
    )


def as_trkfile(trk) -> TrkFile:
    """``trk`` itself when it is a :class:`TrkFile`, else :func:`read_trk` of that path (video not required)."""
    return trk if isinstance(trk, TrkFile) else read_trk(trk, check_video=False)


# --------------------------------------------------------------------------- θ from two tracks
def theta_from_tracks(trk: TrkFile | str | os.PathLike, a: str, b: str, *, world: bool = False) -> pd.DataFrame:
    """θ of the direction from track ``a`` to track ``b``.

    Parameters
    ----------
    trk : TrkFile or path
    a, b : str
        PointMass track names (e.g. the two ends of a stick).
    world : bool
        False (default): the angle in IMAGE coordinates, ``atan2(−dy, dx)``
        with dx = x_b − x_a, dy = y_b − y_a in px — CCW on screen positive,
        rotrack's convention.  True: the angle in Tracker's world frame
        (``atan2(dY, dX)`` of the world coordinates, i.e. the image angle
        minus the axes' angle for equal x/y scales).
    Returns
    -------
    DataFrame
        ``frame, tracker_time_s, theta_deg`` for the frames where both tracks
        are marked, sorted; θ unwrapped (consecutive common frames are
        assumed to be less than 180° apart) and relative to the first of those
        frames (θ = 0 there).  ``tracker_time_s`` is Tracker's clip time.
    """
    trk = as_trkfile(trk)
    ta, tb = trk.track(a).data, trk.track(b).data
    m = ta.merge(tb, on="frame", suffixes=("_a", "_b")).sort_values("frame")
    if m.empty:
        return pd.DataFrame({"frame": pd.Series(dtype="int64"), "tracker_time_s": pd.Series(dtype=float),
                             "theta_deg": pd.Series(dtype=float)})
    fr = m["frame"].to_numpy()
    if world:
        xa, ya = trk.to_world(m["x_px_a"], m["y_px_a"], fr)
        xb, yb = trk.to_world(m["x_px_b"], m["y_px_b"], fr)
        ang = np.arctan2(yb - ya, xb - xa)
    else:
        dx = m["x_px_b"].to_numpy() - m["x_px_a"].to_numpy()
        dy = m["y_px_b"].to_numpy() - m["y_px_a"].to_numpy()
        ang = np.arctan2(-dy, dx)
    th = np.degrees(np.unwrap(ang))
    th = th - th[0]
    return pd.DataFrame({"frame": fr.astype("int64"), "tracker_time_s": trk.time_s(fr), "theta_deg": th})
