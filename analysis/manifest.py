"""The experiment manifest: one ``experiment.toml`` per experiment folder.

:func:`load_experiment` reads and validates the manifest and returns an
:class:`Experiment` of frozen dataclasses holding primitive values (numbers,
strings, tuples, resolved :class:`~pathlib.Path` objects, and
:class:`~calibration.logs.LogFormat` for the logs).  Every key, default and
unit is documented in ``docs/experiment-manifest.md``.

Validation is strict so that an unattended run fails at once, before any
video is decoded: an unknown key, a wrong type or value, a missing required
key or a referenced file that does not exist is an
:class:`~rotrack.errors.InputError` with a one-line message naming the
manifest, the table and the key, e.g.
``experiment.toml: unknown key 'radius' in [object]; did you mean 'radius_mm'?``.
"""

from __future__ import annotations

import datetime as _dt
import difflib
import math
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from rotrack.errors import InputError
from rotrack.validate import check_number, one_line, show
from rotrack.calibration.logs import (
    FT_CHANNELS,
    SEP_WHITESPACE,
    TIME_FORMATS,
    LogFormat,
    parse_iso_time,
    read_ft_log,
    read_pressure_log,
)

__all__ = [
    "MANIFEST_NAME",
    "COLOUR_PRESETS",
    "MarkersCfg",
    "ObjectCfg",
    "PressureCfg",
    "ForceCfg",
    "SyncCfg",
    "ModelCfg",
    "OnsetCfg",
    "CONDITION_KEY_CHARS",
    "Experiment",
    "load_experiment",
    "experiment_inputs",
    "TomlTable",
    "log_format",
    "LOG_FORMAT_KEYS",
    "LIMITS",
]

#: File name looked for when :func:`load_experiment` is given a folder.
MANIFEST_NAME = "experiment.toml"

#: Marker colour presets understood by the tracker.
COLOUR_PRESETS = ("red", "blue", "green", "dark", "white")

#: ``[sync] video_start`` values other than a time.
SYNC_MODES = ("metadata", "auto")

#: Default ``[onset] threshold_deg``.
DEFAULT_ONSET_THRESHOLD_DEG = 5.0

#: Plausible upper limits of manifest numbers (docs/experiment-manifest.md): a
#: value beyond is a typo or a unit mix-up, refused in one line before any work
#: (and never reaches the model as an overflow).
LIMITS = {
    "radius_mm": 1e4,        # 10 m
    "k_n": 1e6, "k_t": 1e6,  # N/mm
    "mu": 100.0,
    "offset_mm": 1e4,
    "threshold_deg": 180.0,
    "video_start": 1e11,     # s (POSIX seconds up to the year ~5000)
    "time_scale": 1e6,
    "time_offset_s": 1e11,
    "px": 1e5,               # roi and seed coordinates
    "search_s": 1e11,
}


# --------------------------------------------------------------------------- #
# configuration records


@dataclass(frozen=True)
class MarkersCfg:
    """``[markers]``: how the tracker finds the marker dots.

    Attributes
    ----------
    colour : str, Path or None
        A preset name from :data:`COLOUR_PRESETS` (``str``, lower case) or
        the resolved path of a colour file (``Path``); ``None`` = the
        tracker's default.
    roi : tuple of 4 int or None
        Region of interest ``(x, y, w, h)`` in px (image coordinates, see
        ``docs/conventions.md``); ``None`` = the whole frame.
    dots : int or None
        Expected number of marker dots; ``None`` = not checked.
    seed : tuple of (x, y) or None
        Points (px, on frame ``seed_frame``) on markers that are not coloured
        dots: the template tracker follows them (docs/template-tracking.md).
    seed_frame : int
        Frame the ``seed`` points are on (default 0).
    template_px : int or None
        Template side, px (None: the tracker's default, 48).
    """

    colour: str | Path | None = None
    roi: tuple[int, int, int, int] | None = None
    dots: int | None = None
    seed: tuple[tuple[float, float], ...] | None = None
    seed_frame: int = 0
    template_px: int | None = None


@dataclass(frozen=True)
class CalibrationCfg:
    """``[calibration]``: camera and plane files applied to the marker points.

    Attributes
    ----------
    camera : Path or None
        ``camera.json`` from ``rotrack calibrate camera`` (lens undistortion).
    plane : Path or None
        ``plane.json`` from ``rotrack calibrate plane``: θ is measured in the
        object's plane (docs/camera-plane.md).
    """

    camera: Path | None = None
    plane: Path | None = None


@dataclass(frozen=True)
class ObjectCfg:
    """``[object]``: the grasped object.

    Attributes
    ----------
    radius_mm : float or None
        Contact radius r in mm (> 0); required when ``[model]`` is given.
    """

    radius_mm: float | None = None


@dataclass(frozen=True)
class PressureCfg:
    """``[pressure]``: the valve log.

    Attributes
    ----------
    path : Path
        Resolved path of the log file.
    time : str
        Name of the time column.
    value : str
        Name of the pressure column (bar).
    format : LogFormat
        Layout of the file.
    """

    path: Path
    time: str
    value: str
    format: LogFormat = LogFormat()

    def read(self) -> pd.DataFrame:
        """The log as :func:`calibration.logs.read_pressure_log` returns it."""
        return read_pressure_log(self.path, time_col=self.time, value_col=self.value, fmt=self.format)


@dataclass(frozen=True)
class ForceCfg:
    """``[force]``: the 6-axis F/T sensor log.

    Attributes
    ----------
    path : Path
        Resolved path of the log file.
    time : str
        Name of the time column.
    normal : str
        Channel (``fx`` ... ``tz``) whose magnitude is the normal (preload)
        force f_p in N.
    channels : tuple of (str, str)
        ``[force.channels]`` as ``((channel, column), ...)``; channels not
        listed are matched by name (see ``docs/log-formats.md``).
    format : LogFormat
        Layout of the file.
    """

    path: Path
    time: str
    normal: str = "fy"
    channels: tuple[tuple[str, str], ...] = ()
    format: LogFormat = LogFormat()

    @property
    def channel_map(self) -> dict[str, str]:
        """``channels`` as a dict (channel -> column name)."""
        return dict(self.channels)

    def read(self) -> pd.DataFrame:
        """The log as :func:`calibration.logs.read_ft_log` returns it."""
        return read_ft_log(
            self.path, time_col=self.time, channels=self.channel_map, normal=self.normal, fmt=self.format
        )


@dataclass(frozen=True)
class SyncCfg:
    """``[sync]``: where video frame 0 is on the log clock.

    Attributes
    ----------
    video_start : float, str or None
        Log-clock time of video frame 0 in s (a TOML datetime or ISO string
        in the manifest is stored as POSIX seconds, UTC, like ISO log times);
        or ``"metadata"`` (from the video container's creation time) or
        ``"auto"`` (estimated from the data); ``None`` when not given
        (allowed only without logs).
    """

    video_start: float | str | None = None
    search_s: tuple[float, float] | None = None

    @property
    def mode(self) -> str | None:
        """``"fixed"`` for a number, ``"metadata"``, ``"auto"`` or ``None``."""
        if self.video_start is None or isinstance(self.video_start, str):
            return self.video_start
        return "fixed"


@dataclass(frozen=True)
class ModelCfg:
    """``[model]``: finger parameters for the stability-model predictions.

    Attributes
    ----------
    k_n : float or None
        Normal stiffness of a finger, N/mm (> 0).  Given with ``k_t``, or
        neither when ``finger_table`` is given.
    k_t : float or None
        Tangential stiffness of a finger, N/mm (> 0).
    mu : float
        Friction coefficient (>= 0).
    finger_table : Path or None
        A finger calibration table (``rotrack calibrate stiffness``,
        docs/finger-table.md): preload, k_n and k_t are then interpolated
        over the pressure instead of constants.
    offset_mm : float or None
        The grasp offset to read the table at, mm (required with the table).
    axis : {"x", "z"} or None
        The object's rotation axis (required with the table): about x,
        k_n = k_y and k_t = k_z; about z, k_n = k_y and k_t = k_x.
    friction_table : Path or None
        A friction summary (``rotrack calibrate friction``, docs/friction.md):
        μ is then looked up at each event's pressure for the
        ``[conditions]`` surface (and contact_area_cm2, offset_axis,
        offset_mm where given there) instead of ``mu``.
    """

    k_n: float | None
    k_t: float | None
    mu: float | None
    finger_table: Path | None = None
    offset_mm: float | None = None
    axis: str | None = None
    friction_table: Path | None = None


@dataclass(frozen=True)
class OnsetCfg:
    """``[onset]``: detection of the rotation onset.

    Attributes
    ----------
    threshold_deg : float
        |θ| in degrees (> 0) above which the object counts as rotating.
    """

    threshold_deg: float = DEFAULT_ONSET_THRESHOLD_DEG


@dataclass(frozen=True)
class Experiment:
    """One experiment folder, validated.

    Attributes
    ----------
    name : str
        ``name``, or the folder's name.
    root : Path
        Absolute folder of the manifest; relative paths are resolved from it.
    manifest_path : Path
        Absolute path of the manifest.
    video : Path
        Resolved path of the video (exists).
    markers, object, pressure, force, sync, model, onset
        The tables; ``pressure``, ``force`` and ``model`` are ``None`` when
        absent, the others hold their defaults.
    notes : str or None
        Free text ``notes``; not used by rotrack.
    conditions : tuple of (str, value) pairs
        ``[conditions]``: the grip condition (free keys, e.g. ``finger``,
        ``offset_mm``, ``surface``; strings, numbers or booleans), in the
        manifest's order.  Copied to the campaign summary as
        ``condition_<key>``; ``surface`` (with ``contact_area_cm2``,
        ``offset_axis``, ``offset_mm``) selects the friction table's rows.
    """

    name: str
    root: Path
    manifest_path: Path
    video: Path
    markers: MarkersCfg
    object: ObjectCfg
    pressure: PressureCfg | None
    force: ForceCfg | None
    sync: SyncCfg
    model: ModelCfg | None
    onset: OnsetCfg = OnsetCfg()
    notes: str | None = None
    calibration: CalibrationCfg = CalibrationCfg()
    conditions: tuple[tuple[str, Any], ...] = ()

    def condition(self, key: str, default: Any = None) -> Any:
        """The ``[conditions]`` value of ``key``, or ``default``."""
        return dict(self.conditions).get(key, default)


# --------------------------------------------------------------------------- #
# validation helpers

_TOP_KEYS = ("name", "video", "notes", "markers", "calibration", "object", "pressure", "force", "sync", "model", "onset",
             "conditions")
LOG_FORMAT_KEYS = ("sep", "decimal", "skip_rows", "comment", "time_format", "time_scale")
_TABLE_KEYS = {
    "markers": ("colour", "roi", "dots", "seed", "seed_frame", "template_px"),
    "object": ("radius_mm",),
    "calibration": ("camera", "plane"),
    "pressure": ("path", "time", "value") + LOG_FORMAT_KEYS,
    "force": ("path", "time", "normal", "channels") + LOG_FORMAT_KEYS,
    "sync": ("video_start", "search_s"),
    "model": ("k_n", "k_t", "mu", "finger_table", "offset_mm", "axis", "friction_table"),
    "onset": ("threshold_deg",),
}
_SEP_NAMES = {"auto": None, "tab": "\t", "\\t": "\t", SEP_WHITESPACE: SEP_WHITESPACE}


def _fmt_value(v: Any) -> str:
    """A TOML value as the user wrote it, on one line (no Python repr)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + one_line(v.replace("\\", "\\\\").replace('"', '\\"')) + '"'
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt_value(x) for x in v) + "]"
    return show(v)


def _type_name(v: Any) -> str:
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, int):
        return "integer"
    if isinstance(v, float):
        return "float"
    if isinstance(v, str):
        return "string"
    if isinstance(v, list):
        return "array"
    if isinstance(v, dict):
        return "table"
    if isinstance(v, (_dt.datetime, _dt.date, _dt.time)):
        return "date/time"
    return type(v).__name__


class TomlTable:
    """One TOML table being validated; errors name the manifest, table and key."""

    def __init__(self, mf: str, name: str | None, data: dict, root: Path):
        self.mf, self.name, self.data, self.root = mf, name, data, root

    @property
    def where(self) -> str:
        return f"in [{self.name}]" if self.name else "at the top level"

    def key(self, k: str) -> str:
        return f"[{self.name}] {k}" if self.name else k

    def fail(self, k: str, v: Any, msg: str) -> InputError:
        return InputError(f"{self.mf}: {self.key(k)} = {_fmt_value(v)}: {msg}")

    def check_keys(self, valid) -> None:
        for k in self.data:
            if k not in valid:
                close = difflib.get_close_matches(k, list(valid), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else f"; valid keys: {', '.join(valid)}"
                raise InputError(f"{self.mf}: unknown key {k!r} {self.where}{hint}")

    def require(self, k: str) -> None:
        if k not in self.data:
            raise InputError(f"{self.mf}: missing required key {k!r} {self.where}")

    def expect(self, k: str, v: Any, what: str) -> InputError:
        return self.fail(k, v, f"expected {what}, got {_type_name(v)}")

    def string(self, k: str, default=None, *, required=False, nonempty=True) -> str | None:
        if required:
            self.require(k)
        if k not in self.data:
            return default
        v = self.data[k]
        if not isinstance(v, str):
            raise self.expect(k, v, "a string")
        if nonempty and not v.strip():
            raise self.fail(k, v, "expected a non-empty string")
        return v

    def number(self, k: str, default=None, *, required=False, minimum=None, strict=False, maximum=None,
               unit: str = "") -> float | None:
        """A number key: finite, ``>= minimum`` (``>`` with ``strict``), ``|v| <= maximum`` (or ``v <= maximum``
        with a minimum); :func:`rotrack.validate.check_number` makes the message."""
        if required:
            self.require(k)
        if k not in self.data:
            return default
        v = self.data[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.expect(k, v, "a number")
        lo = {"gt": minimum} if strict else {"ge": minimum}
        if minimum is None and maximum is not None:
            lo = {"ge": -maximum}
        return float(check_number(f"{self.mf}: {self.key(k)}", v, le=maximum, unit=unit, **lo))

    def integer(self, k: str, default=None, *, minimum=None, maximum=None) -> int | None:
        if k not in self.data:
            return default
        v = self.data[k]
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.expect(k, v, "an integer")
        return int(check_number(f"{self.mf}: {self.key(k)}", v, ge=minimum, le=maximum, integer=True))

    def choice(self, k: str, choices, default=None, *, required=False) -> str | None:
        v = self.string(k, default, required=required)
        if v is None or v in choices:
            return v
        close = difflib.get_close_matches(v, list(choices), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise self.fail(k, v, f"expected one of {', '.join(repr(c) for c in choices)}{hint}")

    def resolve(self, k: str, v: str) -> Path:
        p = Path(os.path.expanduser(v))
        p = (self.root / p) if not p.is_absolute() else p
        p = Path(os.path.abspath(p))
        if not p.exists():
            raise self.fail(k, v, f"file not found: {one_line(str(p))}")
        if not p.is_file():
            raise self.fail(k, v, f"not a file: {one_line(str(p))}")
        return p

    def path(self, k: str, *, required=False) -> Path | None:
        v = self.string(k, required=required)
        return None if v is None else self.resolve(k, v)

    def sub(self, k: str) -> "TomlTable":
        v = self.data[k]
        if not isinstance(v, dict):
            raise self.expect(k, v, "a table")
        name = f"{self.name}.{k}" if self.name else k
        return TomlTable(self.mf, name, v, self.root)


def log_format(t: TomlTable) -> LogFormat:
    kw: dict[str, Any] = {}
    if "sep" in t.data:
        v = t.string("sep", nonempty=False)
        if v in _SEP_NAMES:
            kw["sep"] = _SEP_NAMES[v]
        elif len(v) == 1 and v not in "\"\r\n":
            kw["sep"] = v
        else:
            raise t.fail("sep", v, 'expected one character (",", ";", "\\t" ...), "whitespace" or "auto"')
    if "decimal" in t.data:
        kw["decimal"] = t.choice("decimal", (".", ","))
    if "skip_rows" in t.data:
        kw["skip_rows"] = t.integer("skip_rows", minimum=0)
    if "comment" in t.data:
        v = t.string("comment")
        if len(v) != 1:
            raise t.fail("comment", v, "expected one character")
        kw["comment"] = v
    if "time_format" in t.data:
        kw["time_format"] = t.choice("time_format", TIME_FORMATS)
    if "time_scale" in t.data:
        kw["time_scale"] = t.number("time_scale", minimum=0, strict=True, maximum=LIMITS["time_scale"])
    try:
        return LogFormat(**kw)
    except InputError as exc:  # combinations, e.g. sep equal to decimal
        msg = str(exc).removeprefix("LogFormat.")
        raise InputError(f"{t.mf}: [{t.name}] {msg}") from None


def _markers(t: TomlTable) -> MarkersCfg:
    t.check_keys(_TABLE_KEYS["markers"])
    colour = t.string("colour")
    if colour is not None and colour.lower() in COLOUR_PRESETS:
        colour = colour.lower()
    elif colour is not None:
        p = Path(os.path.expanduser(colour))
        p = Path(os.path.abspath(p if p.is_absolute() else t.root / p))
        if not p.is_file():
            close = difflib.get_close_matches(colour.lower(), COLOUR_PRESETS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise t.fail(
                "colour", colour,
                f"neither a preset ({', '.join(COLOUR_PRESETS)}) nor an existing colour file ({one_line(str(p))}){hint}",
            )
        colour = p
    roi = None
    if "roi" in t.data:
        v = t.data["roi"]
        if (
            not isinstance(v, list)
            or len(v) != 4
            or any(isinstance(x, bool) or not isinstance(x, int) for x in v)
        ):
            raise t.fail("roi", v, "expected an array of 4 integers [x, y, w, h] in px")
        if v[0] < 0 or v[1] < 0 or v[2] <= 0 or v[3] <= 0 or max(v) > LIMITS["px"]:
            raise t.fail("roi", v, f"expected x, y >= 0 and w, h > 0, each <= {LIMITS['px']:g} (px)")
        roi = tuple(v)
    dots = t.integer("dots", minimum=2, maximum=1000)  # the tracker needs >= 2 (a centre and a stick dot)
    seed = None
    if "seed" in t.data:
        v = t.data["seed"]
        ok = isinstance(v, list) and len(v) >= 1 and all(
            isinstance(q, list) and len(q) == 2
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and abs(x) <= LIMITS["px"] for x in q)
            for q in v
        )  # abs(nan) <= limit is False: NaN and inf are refused too
        if not ok:
            raise t.fail("seed", v, "expected an array of [x, y] points in px, e.g. [[640, 360]]")
        if colour is not None or roi is not None or dots is not None:
            raise t.fail("seed", v, "expected seed alone: it starts the template tracker, which uses no colour/roi/dots")
        seed = tuple((float(x), float(y)) for x, y in v)
    seed_frame = t.integer("seed_frame", 0, minimum=0)
    template_px = t.integer("template_px", minimum=12)
    for k in ("seed_frame", "template_px"):
        if k in t.data and seed is None:
            raise t.fail(k, t.data[k], "expected it with seed (it applies to the template tracker only)")
    if template_px is not None and template_px > 512:
        raise t.fail("template_px", template_px, "expected an integer <= 512 (px)")
    return MarkersCfg(colour=colour, roi=roi, dots=dots, seed=seed, seed_frame=seed_frame, template_px=template_px)


def _pressure(t: TomlTable) -> PressureCfg:
    t.check_keys(_TABLE_KEYS["pressure"])
    path = t.path("path", required=True)
    time = t.string("time", required=True)
    value = t.string("value", required=True)
    return PressureCfg(path=path, time=time.strip(), value=value.strip(), format=log_format(t))


def _force(t: TomlTable) -> ForceCfg:
    t.check_keys(_TABLE_KEYS["force"])
    path = t.path("path", required=True)
    time = t.string("time", required=True)
    normal = t.choice("normal", tuple(FT_CHANNELS), "fy")
    channels: list[tuple[str, str]] = []
    if "channels" in t.data:
        ct = t.sub("channels")
        ct.check_keys(tuple(FT_CHANNELS))
        for ch in FT_CHANNELS:
            col = ct.string(ch)
            if col is not None:
                channels.append((ch, col.strip()))
    return ForceCfg(path=path, time=time.strip(), normal=normal, channels=tuple(channels), format=log_format(t))


def _sync(t: TomlTable) -> SyncCfg:
    t.check_keys(_TABLE_KEYS["sync"])
    search = None
    if "search_s" in t.data:
        w = t.data["search_s"]
        ok = (isinstance(w, list) and len(w) == 2
              and all(isinstance(x, (int, float)) and not isinstance(x, bool) and abs(x) <= LIMITS["search_s"]
                      for x in w)
              and w[0] <= w[1])
        if not ok:
            raise t.fail("search_s", w, "expected [low, high] in s on the log clock, low <= high")
        search = (float(w[0]), float(w[1]))
        if t.data.get("video_start") != "auto":
            raise t.fail("search_s", w, 'expected only with video_start = "auto"')
    return _replace_search(_sync_start(t), search)


def _replace_search(cfg: SyncCfg, search) -> SyncCfg:
    return SyncCfg(video_start=cfg.video_start, search_s=search)


def _sync_start(t: TomlTable) -> SyncCfg:
    if "video_start" not in t.data:
        return SyncCfg()
    v = t.data["video_start"]
    expected = 'expected seconds on the log clock, an ISO-8601 date-time, "metadata" or "auto"'
    if isinstance(v, bool):
        raise t.fail("video_start", v, expected)
    if isinstance(v, (int, float)):
        return SyncCfg(video_start=t.number("video_start", maximum=LIMITS["video_start"], unit="s"))
    if isinstance(v, _dt.datetime):
        if v.tzinfo is None:
            v = v.replace(tzinfo=_dt.timezone.utc)
        return SyncCfg(video_start=v.timestamp())
    if isinstance(v, (_dt.date, _dt.time)):
        raise t.fail("video_start", v, f"{expected} (a date or a time of day alone is not a moment)")
    if isinstance(v, str):
        if v in SYNC_MODES:
            return SyncCfg(video_start=v)
        try:
            return SyncCfg(video_start=parse_iso_time(v))
        except ValueError:
            close = difflib.get_close_matches(v, SYNC_MODES, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise t.fail("video_start", v, expected + hint) from None
    raise t.fail("video_start", v, f"{expected}, got {_type_name(v)}")


def _model(t: TomlTable) -> ModelCfg:
    t.check_keys(_TABLE_KEYS["model"])
    table = t.path("finger_table")
    k_n = t.number("k_n", required=table is None, minimum=0, strict=True, maximum=LIMITS["k_n"], unit="N/mm")
    k_t = t.number("k_t", required=table is None, minimum=0, strict=True, maximum=LIMITS["k_t"], unit="N/mm")
    friction = t.path("friction_table")
    mu = t.number("mu", required=friction is None, minimum=0, maximum=LIMITS["mu"])
    if friction is not None and "mu" in t.data:
        raise InputError(f"{t.mf}: [model] give either mu or friction_table (mu per condition and pressure), not both")
    offset = t.number("offset_mm", maximum=LIMITS["offset_mm"], unit="mm")
    axis = t.choice("axis", ("x", "z"))
    for k in ("offset_mm", "axis"):
        if k in t.data and table is None:
            raise InputError(f"{t.mf}: [model] {k} needs [model] finger_table (the finger calibration table)")
        if k not in t.data and table is not None:
            raise InputError(f"{t.mf}: missing required key '{k}' in [model] (needed with finger_table)")
    if table is not None and ("k_n" in t.data or "k_t" in t.data):
        raise InputError(f"{t.mf}: [model] give either k_n and k_t or finger_table, not both")
    return ModelCfg(k_n=k_n, k_t=k_t, mu=mu, finger_table=table, offset_mm=offset, axis=axis, friction_table=friction)


#: Characters a ``[conditions]`` key may hold (it becomes the summary column ``condition_<key>``).
CONDITION_KEY_CHARS = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_"


def _conditions(t: TomlTable) -> tuple[tuple[str, Any], ...]:
    """``[conditions]``: free keys, each a string, number or boolean."""
    out = []
    for k, v in t.data.items():
        if not k or any(c not in CONDITION_KEY_CHARS for c in k) or k[0].isdigit():
            raise InputError(f"{t.mf}: [conditions] key {k!r}: expected letters, digits and '_' "
                             "(it becomes the summary column condition_<key>)")
        if isinstance(v, bool) or isinstance(v, str):
            out.append((k, v))
        elif isinstance(v, (int, float)):
            if not math.isfinite(float(v)):
                raise t.fail(k, v, "expected a finite number")
            out.append((k, float(v) if isinstance(v, float) else int(v)))
        else:
            raise t.expect(k, v, "a string, number or boolean")
    if "surface" in dict(out) and not isinstance(dict(out)["surface"], str):
        raise t.expect("surface", dict(out)["surface"], "a string (the friction table's surface)")
    return tuple(out)


def _onset(t: TomlTable) -> OnsetCfg:
    t.check_keys(_TABLE_KEYS["onset"])
    return OnsetCfg(threshold_deg=t.number("threshold_deg", DEFAULT_ONSET_THRESHOLD_DEG, minimum=0, strict=True,
                                           maximum=LIMITS["threshold_deg"], unit="deg"))


# --------------------------------------------------------------------------- #
# entry point


def load_experiment(path: str | os.PathLike) -> Experiment:
    """Read and validate an experiment manifest.

    Parameters
    ----------
    path : path-like
        The manifest file, or the experiment folder (then its
        ``experiment.toml`` is read).

    Returns
    -------
    Experiment
        All paths resolved against the manifest's folder and checked to exist.

    Raises
    ------
    InputError
        One line naming the manifest and the key: no manifest, TOML syntax
        error, unknown key (with the closest valid one), wrong type or value,
        missing required key, referenced file not found (with the resolved
        path), ``[pressure]``/``[force]`` without ``[sync] video_start``,
        ``[model]`` without ``[object] radius_mm``.
    """
    p = Path(path)
    if p.is_dir():
        p = p / MANIFEST_NAME
        if not p.is_file():
            raise InputError(f"{one_line(str(path))}: no {MANIFEST_NAME} in this folder")
    elif not p.exists():
        raise InputError(f"{one_line(str(p))}: manifest not found")
    elif not p.is_file():
        raise InputError(f"{one_line(str(p))}: not a file, expected an {MANIFEST_NAME}")
    mf = one_line(str(p))
    try:
        text = p.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{mf}: not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise InputError(f"{mf}: cannot read ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{mf}: TOML syntax error: {' '.join(str(exc).split())}") from None

    manifest_path = Path(os.path.abspath(p))
    root = manifest_path.parent
    top = TomlTable(mf, None, data, root)
    top.check_keys(_TOP_KEYS)

    name = top.string("name", root.name)
    video = top.path("video", required=True)
    notes = top.string("notes", nonempty=False)

    def table(k):
        return top.sub(k) if k in data else TomlTable(mf, k, {}, root)

    markers = _markers(table("markers"))
    cal_t = table("calibration")
    cal_t.check_keys(_TABLE_KEYS["calibration"])
    calibration = CalibrationCfg(camera=cal_t.path("camera"), plane=cal_t.path("plane"))
    obj_t = table("object")
    obj_t.check_keys(_TABLE_KEYS["object"])
    obj = ObjectCfg(radius_mm=obj_t.number("radius_mm", minimum=0, strict=True, maximum=LIMITS["radius_mm"], unit="mm"))
    pressure = _pressure(top.sub("pressure")) if "pressure" in data else None
    force = _force(top.sub("force")) if "force" in data else None
    sync = _sync(table("sync"))
    model = _model(top.sub("model")) if "model" in data else None
    onset = _onset(table("onset"))
    conditions = _conditions(top.sub("conditions")) if "conditions" in data else ()

    if (pressure or force) and sync.video_start is None:
        which = "[pressure]" if pressure else "[force]"
        raise InputError(
            f"{mf}: missing required key 'video_start' in [sync] "
            f"(needed with {which}: the log-clock time of video frame 0, or \"metadata\" or \"auto\")"
        )
    if model is not None and obj.radius_mm is None:
        raise InputError(f"{mf}: missing required key 'radius_mm' in [object] (needed with [model])")

    return Experiment(
        name=name,
        root=root,
        manifest_path=manifest_path,
        video=video,
        markers=markers,
        object=obj,
        pressure=pressure,
        force=force,
        sync=sync,
        model=model,
        onset=onset,
        notes=notes,
        calibration=calibration,
        conditions=conditions,
    )


def experiment_inputs(exp: Experiment) -> list[Path]:
    """The files an experiment's outputs are made from: manifest, video, logs, calibration and colour files, finger table."""
    files = [exp.manifest_path, exp.video]
    if exp.pressure is not None:
        files.append(exp.pressure.path)
    if exp.force is not None:
        files.append(exp.force.path)
    for p in (exp.calibration.camera, exp.calibration.plane):
        if p is not None:
            files.append(p)
    if isinstance(exp.markers.colour, Path):
        files.append(exp.markers.colour)
    if exp.model is not None and exp.model.finger_table is not None:
        files.append(exp.model.finger_table)
    if exp.model is not None and exp.model.friction_table is not None:
        files.append(exp.model.friction_table)
    return [Path(f) for f in dict.fromkeys(files)]
