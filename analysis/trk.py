"""Tracker (Open Source Physics) interop: read and write ``.trk`` files, compare θ.

`Tracker <https://physlets.org/tracker/>`_ is the video-analysis program many
physics labs use for hand-clicked tracks.  This module

* reads a ``.trk`` (OSP XMLControl XML): the video, the clip timing, the
  coordinate system and every ``PointMass`` track (:func:`read_trk`);
* computes θ from two hand-clicked point tracks, e.g. the two ends of a stick
  (:func:`theta_from_tracks`);
* compares that θ with rotrack's automatic θ (:func:`compare_trk`,
  :func:`run_compare`, :func:`format_stats`);
* exports rotrack's measured dot positions as a ``.trk`` Tracker opens
  (:func:`write_trk`) and as Tracker's delimited text (:func:`write_tracker_txt`).

Formats: docs/tracker-interop.md (and ../shared/notes/tracker-formats.md).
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
from typing import Any, Iterable, Sequence
from xml.sax.saxutils import escape as _xml_escape

import numpy as np
import pandas as pd

from rotrack.errors import InputError
from rotrack.fileio import atomic_open

__all__ = [
    "CoordFrame",
    "CoordSystem",
    "TrkTrack",
    "TrkFile",
    "read_trk",
    "theta_from_tracks",
    "compare_trk",
    "run_compare",
    "format_stats",
    "frame_ranges",
    "write_trk",
    "write_tracker_txt",
    "format_tracker_number",
]

_PKG = "org.opensourcephysics.cabrillo.tracker."
_MEDIA = "org.opensourcephysics.media.core."
PANEL_CLASS = _PKG + "TrackerPanel"
POINTMASS_CLASS = _PKG + "PointMass"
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


def _as_trk(trk) -> TrkFile:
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
    trk = _as_trk(trk)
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


# --------------------------------------------------------------------------- compare
def frame_ranges(frames: Iterable[int]) -> list[tuple[int, int]]:
    """Sorted frame numbers -> inclusive runs ``[(first, last), ...]``."""
    out: list[tuple[int, int]] = []
    for f in sorted(int(x) for x in frames):
        if out and f == out[-1][1] + 1:
            out[-1] = (out[-1][0], f)
        elif not out or f != out[-1][1]:
            out.append((f, f))
    return out


def _ranges_text(r: Sequence[tuple[int, int]], limit: int = 8) -> str:
    parts = [f"{a}" if a == b else f"{a}-{b}" for a, b in r[:limit]]
    if len(r) > limit:
        parts.append(f"... ({len(r) - limit} more runs)")
    return ", ".join(parts) if parts else "none"


def compare_trk(
    trk_path: TrkFile | str | os.PathLike,
    *,
    tracks: tuple[str, str] = ("A", "B"),
    auto_df: pd.DataFrame | None,
    statuses: Sequence[str] = ("tracked", "interpolated"),
    world: bool = False,
    auto_error: str | None = None,
) -> tuple[pd.DataFrame, dict]:
    """Frame-by-frame difference between rotrack's θ and θ from two Tracker tracks.

    Alignment: both θ series are relative to their own first frame (rotrack's
    to its first tracked frame, the Tracker one to the first frame both
    tracks are marked), and the direction A→B need not be the direction of
    rotrack's dot 0 → dot 1.  So each is re-zeroed at the **first frame both
    sides have** (``align_frame``): diff = (θ_auto − θ_auto[align]) −
    (θ_ref − θ_ref[align]).  Frames are matched by frame number.

    Parameters
    ----------
    trk_path : TrkFile or path
    tracks : (a, b)
        Track names; θ_ref = direction from a to b (:func:`theta_from_tracks`).
    auto_df : DataFrame or None
        rotrack's table (``frame, time_s, theta_deg, status`` ...); rows with
        a status in ``statuses`` and a finite θ are used.  None: no automatic
        θ (e.g. the tracker found no pattern).
    statuses : sequence of str
        Which rotrack statuses count (default tracked and interpolated).
    world : bool
        θ_ref in Tracker's world frame instead of the image.
    auto_error : str or None
        Why ``auto_df`` is None/empty (stored in the stats, shown by
        :func:`format_stats`).

    Returns
    -------
    per_frame : DataFrame
        One row per frame either side has: ``frame, tracker_time_s, time_s,
        theta_ref_deg, theta_auto_deg, status, diff_deg, side`` with side
        ``both`` / ``ref_only`` / ``auto_only``; θ columns aligned (0 at
        ``align_frame``; where there is no common frame each side is relative
        to its own first frame and ``diff_deg`` is empty).
    stats : dict
        ``trk, tracks, n_ref, n_auto, n_common, align_frame, offset_deg`` (raw
        θ_auto − θ_ref at align_frame), ``rmse_deg, max_abs_deg,
        max_abs_frame, mean_deg`` (NaN / None without common frames),
        ``n_ref_only, ref_only_ranges, n_auto_only, auto_only_ranges``
        (inclusive frame runs), ``auto_error``.
    """
    trk = _as_trk(trk_path)
    a, b = tracks
    ref = theta_from_tracks(trk, a, b, world=world)
    if auto_df is None or len(auto_df) == 0:
        auto = pd.DataFrame({"frame": pd.Series(dtype="int64"), "time_s": pd.Series(dtype=float),
                             "theta_auto_deg": pd.Series(dtype=float), "status": pd.Series(dtype=object)})
    else:
        for col in ("frame", "theta_deg"):
            if col not in auto_df.columns:
                raise InputError(f"auto table: no column {col!r} (expected rotrack's theta table)")
        sel = np.isfinite(auto_df["theta_deg"].to_numpy(dtype=float))
        if "status" in auto_df.columns:
            sel &= auto_df["status"].isin(list(statuses)).to_numpy()
        auto = auto_df.loc[sel].copy()
        auto = pd.DataFrame({
            "frame": auto["frame"].astype("int64").to_numpy(),
            "time_s": auto["time_s"].to_numpy(dtype=float) if "time_s" in auto else np.nan,
            "theta_auto_deg": auto["theta_deg"].to_numpy(dtype=float),
            "status": auto["status"].to_numpy() if "status" in auto else "tracked",
        })
    ref = ref.rename(columns={"theta_deg": "theta_ref_deg"})
    pf = ref.merge(auto, on="frame", how="outer", indicator=True).sort_values("frame").reset_index(drop=True)
    pf["side"] = pf["_merge"].map({"both": "both", "left_only": "ref_only", "right_only": "auto_only"}).astype(str)
    pf = pf.drop(columns="_merge")
    pf["frame"] = pf["frame"].astype("int64")
    # Tracker time exists for every frame (clip formula)
    pf["tracker_time_s"] = trk.time_s(pf["frame"].to_numpy())

    both = pf["side"] == "both"
    n_common = int(both.sum())
    stats: dict[str, Any] = {
        "trk": str(trk.path),
        "tracks": (a, b),
        "frame": "world" if world else "image",
        "n_ref": int(len(ref)),
        "n_auto": int(len(auto)),
        "n_common": n_common,
        "align_frame": None,
        "offset_deg": float("nan"),
        "rmse_deg": float("nan"),
        "max_abs_deg": float("nan"),
        "max_abs_frame": None,
        "mean_deg": float("nan"),
        "auto_error": auto_error,
    }
    pf["diff_deg"] = np.nan
    if n_common:
        f0 = int(pf.loc[both, "frame"].iloc[0])
        row0 = pf.loc[pf["frame"] == f0].iloc[0]
        r0, a0 = float(row0["theta_ref_deg"]), float(row0["theta_auto_deg"])
        pf["theta_ref_deg"] = pf["theta_ref_deg"] - r0
        pf["theta_auto_deg"] = pf["theta_auto_deg"] - a0
        d = (pf["theta_auto_deg"] - pf["theta_ref_deg"]).where(both)
        pf["diff_deg"] = d
        dd = d[both].to_numpy(dtype=float)
        k = int(np.argmax(np.abs(dd)))
        stats.update(
            align_frame=f0,
            offset_deg=a0 - r0,
            rmse_deg=float(np.sqrt(np.mean(dd**2))),
            max_abs_deg=float(abs(dd[k])),
            max_abs_frame=int(pf.loc[both, "frame"].iloc[k]),
            mean_deg=float(np.mean(dd)),
        )
    ref_only = pf.loc[pf["side"] == "ref_only", "frame"].tolist()
    auto_only = pf.loc[pf["side"] == "auto_only", "frame"].tolist()
    stats.update(
        n_ref_only=len(ref_only),
        ref_only_ranges=frame_ranges(ref_only),
        n_auto_only=len(auto_only),
        auto_only_ranges=frame_ranges(auto_only),
    )
    cols = ["frame", "tracker_time_s", "time_s", "theta_ref_deg", "theta_auto_deg", "status", "diff_deg", "side"]
    return pf[cols], stats


def _roi_from_clicks(trk: TrkFile, names: Sequence[str], margin_px: float, size: tuple[int, int]) -> tuple[int, int, int, int]:
    xs = np.concatenate([trk.track(n).data["x_px"].to_numpy() for n in names])
    ys = np.concatenate([trk.track(n).data["y_px"].to_numpy() for n in names])
    w, h = size
    x0 = int(max(0, math.floor(xs.min() - margin_px)))
    y0 = int(max(0, math.floor(ys.min() - margin_px)))
    x1 = int(min(w, math.ceil(xs.max() + margin_px)))
    y1 = int(min(h, math.ceil(ys.max() + margin_px)))
    return (x0, y0, x1 - x0, y1 - y0)


def run_compare(
    trk_path: str | os.PathLike,
    tracks: tuple[str, str] | str,
    *,
    colour: str = "red",
    roi: tuple[int, int, int, int] | str | None = None,
    params=None,
    world: bool = False,
) -> tuple[pd.DataFrame, dict]:
    """Track the .trk's video with rotrack and compare with two of its tracks.

    Parameters
    ----------
    trk_path : path
    tracks : (a, b) or "A,B"
    colour : str
        ``--colour`` value (preset, ``hsv:...`` or colour file).
    roi : (x, y, w, h), "x,y,w,h", "clicks" or None
        Region rotrack searches; ``"clicks"``: the bounding box of the two
        tracks' clicked points plus 60 px.
    params : TrackParams or None
        Other tracker settings (colour and roi above override its fields).

    Returns
    -------
    per_frame, stats : as :func:`compare_trk`; ``stats`` also holds
    ``video``, ``colour``, ``roi`` and ``auto_summary`` (rotrack's summary
    text).  When rotrack's tracking raises an InputError (typically: no
    marker pattern found), the comparison is still made with no automatic θ:
    ``n_common`` = 0, every clicked frame ``ref_only`` and the message in
    ``stats["auto_error"]`` (the caller decides the exit status).

    Raises
    ------
    InputError
        Bad .trk, unknown track, missing video, an image-sequence video
        (rotrack reads video files only), bad colour or ROI.
    """
    from dataclasses import replace

    from rotrack.tracker.colour import parse_colour
    from rotrack.tracker.track import TrackParams, track_video
    from rotrack.tracker.video import probe

    if isinstance(tracks, str):
        parts = [p.strip() for p in tracks.split(",")]
        if len(parts) != 2 or not all(parts):
            raise InputError(f"--tracks: got {tracks!r}, expected two track names 'A,B'")
        tracks = (parts[0], parts[1])
    trk = read_trk(trk_path)
    for n in tracks:
        trk.track(n)
    if trk.is_image_sequence:
        raise InputError(
            f"{trk.path}: its video is an image sequence ({trk.video_path.name}); rotrack tracks video files only"
        )
    info = probe(trk.video_path)
    if isinstance(roi, str):
        if roi.strip().lower() == "clicks":
            roi = _roi_from_clicks(trk, tracks, 60.0, (info.width, info.height))
        else:
            try:
                vals = tuple(int(float(v)) for v in roi.split(","))
            except ValueError:
                vals = ()
            if len(vals) != 4:
                raise InputError(f"--roi: got {roi!r}, expected x,y,w,h or 'clicks'")
            roi = vals
    base = params if params is not None else TrackParams()
    p = replace(base, colour=parse_colour(colour), roi=tuple(roi) if roi is not None else base.roi)
    if p.roi is not None:
        rx, ry, rw, rh = p.roi
        if rx < 0 or ry < 0 or rx + rw > info.width or ry + rh > info.height:
            raise InputError(f"--roi: {rx},{ry},{rw},{rh} is outside the {info.width}x{info.height} frame of {trk.video_path}")
    auto_df, auto_error, summary_text = None, None, None
    try:
        auto_df, summary = track_video(trk.video_path, p)
        summary_text = summary.text()
    except InputError as exc:
        auto_error = str(exc)
    per_frame, stats = compare_trk(trk, tracks=tracks, auto_df=auto_df, world=world, auto_error=auto_error)
    stats.update(video=str(trk.video_path), colour=p.colour.name, roi=p.roi, auto_summary=summary_text)
    return per_frame, stats


def format_stats(stats: dict) -> str:
    """A short paragraph for a person from :func:`compare_trk`'s stats."""
    a, b = stats["tracks"]
    lines = [f"{stats['trk']}: theta from {a!r} -> {b!r} ({stats.get('frame', 'image')} frame), "
             f"{stats['n_ref']} clicked frames; rotrack: {stats['n_auto']} frames with theta"]
    if stats.get("colour") is not None:
        lines[0] += f" (colour {stats['colour']}, roi {stats.get('roi') or 'whole frame'})"
    if stats.get("auto_error"):
        lines.append(f"rotrack tracking failed: {stats['auto_error']}")
    if stats["n_common"]:
        lines.append(
            f"{stats['n_common']} common frames, aligned at frame {stats['align_frame']}: "
            f"RMSE {stats['rmse_deg']:.2f} deg, max |diff| {stats['max_abs_deg']:.2f} deg "
            f"(frame {stats['max_abs_frame']}), mean diff {stats['mean_deg']:+.2f} deg"
        )
    else:
        lines.append("0 common frames: no comparison possible (no frame has both a clicked and a rotrack theta)")
    lines.append(f"only clicked: {stats['n_ref_only']} frames ({_ranges_text(stats['ref_only_ranges'])})")
    lines.append(f"only rotrack: {stats['n_auto_only']} frames ({_ranges_text(stats['auto_only_ranges'])})")
    return "\n".join(lines)


# --------------------------------------------------------------------------- export
_MARK = re.compile(r"^m(\d+)_x_px$")
_COLOURS = [(255, 0, 0), (0, 255, 255), (0, 200, 0), (255, 0, 255), (0, 0, 255), (255, 200, 0), (255, 128, 0)]


def _markers(df: pd.DataFrame) -> list[int]:
    idx = sorted(int(m.group(1)) for c in df.columns if (m := _MARK.match(c)) and f"m{m.group(1)}_y_px" in df.columns)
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
    idx = _markers(theta_df)
    dt_ms = _delta_t_ms(theta_df, fps_or_times)
    size = size or _video_size(video_path)
    cf = _default_coords(size)
    rel = os.path.relpath(video_path.resolve(), path.resolve().parent).replace(os.sep, "/")
    n_frames = int(theta_df["frame"].max()) + 1 if len(theta_df) else 0
    image_seq = video_path.suffix.lower() in IMAGE_SUFFIXES
    vclass = _MEDIA + "ImageVideo" if image_seq else "org.opensourcephysics.media.xuggle.XuggleVideo"
    frames = theta_df["frame"].to_numpy(dtype=int)

    out: list[str] = ['<?xml version="1.0" encoding="UTF-8"?>', f'<object class="{PANEL_CLASS}">']

    def prop(indent: int, name: str, typ: str, value: str) -> None:
        out.append(f'{"    " * indent}<property name="{name}" type="{typ}">{value}</property>')

    prop(1, "semantic_version", "string", "5.1.5")
    if size:
        prop(1, "width", "double", _d(size[0]))
        prop(1, "height", "double", _d(size[1]))
    out.append('    <property name="videoclip" type="object">')
    out.append(f'    <object class="{_MEDIA}VideoClip">')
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
    out.append(f'    <object class="{_MEDIA}StepperClipControl">')
    prop(2, "rate", "double", "1.0")
    prop(2, "delta_t", "double", _d(dt_ms))
    prop(2, "frame", "int", "0")
    out.append("    </object>")
    out.append("    </property>")
    out.append('    <property name="coords" type="object">')
    out.append(f'    <object class="{_MEDIA}ImageCoordSystem">')
    prop(2, "fixedorigin", "boolean", "true")
    prop(2, "fixedangle", "boolean", "true")
    prop(2, "fixedscale", "boolean", "true")
    prop(2, "locked", "boolean", "false")
    out.append(f'        <property name="framedata" type="array" class="[L{_MEDIA}ImageCoordSystem$FrameData;">')
    out.append('            <property name="[0]" type="object">')
    out.append(f'            <object class="{_MEDIA}ImageCoordSystem$FrameData">')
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
    """Write the dots as Tracker's delimited-text export (one ``t x y`` group per dot).

    Layout (as Tracker's Export Data): with more than one track a first line
    ``#multi:``; a line with each track's name above its first column; the
    header ``t x y`` per track, each cell followed by the delimiter; one row
    per frame from the first to the last frame any dot has, blank cells where
    a dot is not seen.  Numbers ``0.000000E0``.

    ``t`` is Tracker's clip time ``frame·delta_t`` in s (clip from frame 0, starttime 0)
    (delta_t = mean frame interval, as :func:`write_trk`), ``x, y`` are world
    units of the same default axes as :func:`write_trk` (origin at the image
    centre when the size is known — from ``size`` or ``video_path`` — else
    at the top-left; 1 unit = 1 px; y up).
    """
    path = Path(path)
    idx = _markers(theta_df)
    dt_s = _delta_t_ms(theta_df, fps_or_times) / 1000.0
    if size is None and video_path is not None:
        size = _video_size(Path(video_path))
    cf = _default_coords(size)
    df = theta_df.sort_values("frame")
    have = np.zeros(len(df), dtype=bool)
    for i in idx:
        have |= np.isfinite(df[f"m{i}_x_px"].to_numpy(dtype=float)) & np.isfinite(df[f"m{i}_y_px"].to_numpy(dtype=float))
    rows = np.flatnonzero(have)
    lines: list[str] = []
    dl = delimiter
    if len(idx) > 1:
        lines.append("#multi:")
    lines.append("".join(f"m{i}{dl}{dl}{dl}" for i in idx))
    lines.append("".join(f"t{dl}x{dl}y{dl}" for _ in idx))
    if len(rows):
        sub = df.iloc[rows[0] : rows[-1] + 1]
        frames = sub["frame"].to_numpy(dtype=float)
        t = frames * dt_s
        cols = []
        for i in idx:
            x = sub[f"m{i}_x_px"].to_numpy(dtype=float)
            y = sub[f"m{i}_y_px"].to_numpy(dtype=float)
            X, Y = cf.to_world(x, y)
            ok = np.isfinite(X) & np.isfinite(Y)
            cols.append((np.where(ok, t, np.nan), np.where(ok, X, np.nan), np.where(ok, Y, np.nan)))
        for r in range(len(sub)):
            lines.append("".join(
                f"{format_tracker_number(c[0][r], decimal)}{dl}{format_tracker_number(c[1][r], decimal)}{dl}"
                f"{format_tracker_number(c[2][r], decimal)}{dl}"
                for c in cols
            ))
    with atomic_open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(lines) + "\n")
    return path
