"""Generated experiments with known truth: video, valve log, F/T log, manifest.

The physics is the paper's model (:mod:`rotrack.model`) with a small grip
asymmetry (a constant bias torque): the valve pressure rises in a staircase,
the preload follows it linearly (a finger calibration ``f_p = a P + b``),
the object's angle is integrated with :func:`rotrack.model.simulate` until
the Coulomb limit is reached (slip), after which the object spins and flies
out of the frame.  The scene is drawn by :mod:`rotrack.tracker.artificial`;
the logs are written in the messy forms real labs produce (:class:`LogStyle`:
separators, decimal commas, junk or comment rows, ms or ISO times, unit-
suffixed channel names) on a log clock whose zero is not the video's.

Two ways to get a spec:

* :class:`ExperimentSpec` with its fields: one physical experiment; its
  ``seed`` varies only the noise (frame-time jitter, log noise, sensor
  noise) -- every seed is the same experiment.
* :meth:`ExperimentSpec.random`: a seed draws the physics *and* the look
  (stiffness, friction, radius, staircase, direction, dots, colours,
  features, frame rate, codec, resolution, clock offset, log formats);
  the distributions are in docs/simulate.md.

Time bases (docs/conventions.md): the logs' clock ``log_time_s`` starts at
0; video frame 0 is at ``log_time_s = video_start_s``.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from rotrack import model as mdl
from rotrack.calibration.logs import channel_key
from rotrack.errors import InputError
from rotrack.fileio import atomic_open
from rotrack.tracker import artificial as A
from rotrack.tracker.video import WRITE_CODECS, X264_PRESETS
from rotrack.validate import check_number, show

__all__ = [
    "LogStyle",
    "ExperimentSpec",
    "SimTruth",
    "simulate_experiment",
    "spec_to_json",
    "write_manifest",
    "SAMPLE_SPEC",
    "PRESSURE_STYLE",
    "FT_STYLE",
    "MARKER_BGR",
    "FT_CHANNELS",
    "SYNC_MODES",
]

#: F/T channels in file order.
FT_CHANNELS = ("fx", "fy", "fz", "tx", "ty", "tz")
#: ``[sync] video_start`` modes a generated manifest can use.
SYNC_MODES = ("fixed", "metadata", "auto")
#: Dot colours (BGR) of the tracker presets the generator draws: each lies in
#: its preset's HSV box (tracker/colour.py).
MARKER_BGR = {"red": (30, 30, 210), "blue": (200, 90, 20), "green": (40, 170, 30)}
#: Rotation onset threshold of the truth, degrees (the manifest's default).
ONSET_DEG = 5.0
_SEPS = {",": ",", ";": ";", "\t": "tab", " ": "whitespace"}


def _invalid(name: str, value, expected: str) -> InputError:
    return InputError(f"{name} = {show(value)} is invalid: expected {expected}")


# --------------------------------------------------------------------------
# log layout
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class LogStyle:
    """How a generated log file is laid out (every layout docs/log-formats.md reads).

    Parameters
    ----------
    sep : {",", ";", "\\t", " "}
        Field separator; ``" "`` writes whitespace-aligned columns
        (manifest ``sep = "whitespace"``).
    decimal : {".", ","}
        Decimal separator (``","`` not with ``sep = ","``).
    time_col : str
        Name of the time column.
    columns : tuple of str
        Names of the value columns: one for the valve log (the pressure, in
        bar), six for the F/T log (fx fy fz in N, tx ty tz in N·m, in that
        order).  Names that :func:`calibration.logs.channel_key` does not map
        to their channel are declared in the manifest's ``[force.channels]``.
    time_unit : {"s", "ms"}
        Numeric times in seconds or milliseconds (manifest ``time_scale =
        0.001``).  Ignored when the experiment writes ISO-8601 times
        (:attr:`ExperimentSpec.log_epoch`).
    preamble : tuple of str
        Lines written before the column-name row.
    skip : {"skip_rows", "comment"}
        How the manifest skips the preamble: ``skip_rows = len(preamble)``,
        or ``comment = "#"`` (every preamble line must then start with
        ``#``).
    declare_sep : bool
        Write ``sep`` into the manifest (else it is auto-detected).
    crlf : bool
        Windows line ends.
    bom : bool
        A UTF-8 byte-order mark at the start.
    time_digits, value_digits : int
        Decimals written (times in the file's unit).
    """

    sep: str = ","
    decimal: str = "."
    time_col: str = "time"
    columns: tuple[str, ...] = ()
    time_unit: str = "s"
    preamble: tuple[str, ...] = ()
    skip: str = "skip_rows"
    declare_sep: bool = True
    crlf: bool = False
    bom: bool = False
    time_digits: int = 5
    value_digits: int = 5

    def __post_init__(self) -> None:
        if self.sep not in _SEPS:
            raise _invalid("LogStyle.sep", self.sep, "one of ',', ';', '\\t', ' '")
        if self.decimal not in (".", ","):
            raise _invalid("LogStyle.decimal", self.decimal, "'.' or ','")
        if self.decimal == self.sep:
            raise _invalid("LogStyle.decimal", self.decimal, "a decimal separator other than the field separator")
        if self.time_unit not in ("s", "ms"):
            raise _invalid("LogStyle.time_unit", self.time_unit, "'s' or 'ms'")
        if self.skip not in ("skip_rows", "comment"):
            raise _invalid("LogStyle.skip", self.skip, "'skip_rows' or 'comment'")
        object.__setattr__(self, "columns", tuple(self.columns))
        object.__setattr__(self, "preamble", tuple(self.preamble))
        for name in (self.time_col, *self.columns):
            if not name or any(ch in name for ch in ('"', "\n", "\r", "#", self.sep)) or (
                    self.sep == " " and any(ch.isspace() for ch in name)):
                raise _invalid("LogStyle.columns", name, "a non-empty name without the separator, quotes or '#'")
        if self.skip == "comment" and not all(line.startswith("#") for line in self.preamble):
            raise _invalid("LogStyle.preamble", self.preamble, "lines starting with '#' when skip = 'comment'")
        for name in ("time_digits", "value_digits"):
            object.__setattr__(self, name, check_number(f"LogStyle.{name}", getattr(self, name), ge=0, le=9,
                                                        integer=True))

    def manifest_lines(self, *, iso: bool) -> list[str]:
        """The layout keys of this log's manifest table (docs/experiment-manifest.md)."""
        out = []
        if self.declare_sep:
            out.append(f'sep = "{_SEPS[self.sep]}"')
        if self.decimal == ",":
            out.append('decimal = ","')
        if self.preamble:
            out.append(f"skip_rows = {len(self.preamble)}" if self.skip == "skip_rows" else 'comment = "#"')
        if iso:
            out.append('time_format = "iso"')
        elif self.time_unit == "ms":
            out.append("time_scale = 0.001")
        return out

    def write(self, path: Path, times, columns: list[np.ndarray]) -> None:
        """Write the log: ``times`` (seconds, or ISO strings), one array per value column."""
        def num(x: float, digits: int) -> str:
            text = f"{x:.{digits}f}"
            return text.replace(".", ",") if self.decimal == "," else text

        t_cells = [t if isinstance(t, str) else num(t * (1000.0 if self.time_unit == "ms" else 1.0),
                                                        self.time_digits) for t in times]
        rows = [[tc, *(num(float(v[i]), self.value_digits) for v in columns)] for i, tc in enumerate(t_cells)]
        header = [self.time_col, *self.columns]
        if self.sep == " ":
            width = max(12, max(len(h) for h in header) + 1)
            lines = [" ".join(c.rjust(width) for c in r) for r in [header, *rows]]
        else:
            lines = [self.sep.join(r) for r in [header, *rows]]
        nl = "\r\n" if self.crlf else "\n"
        with atomic_open(path, "w", newline="", encoding="utf-8-sig" if self.bom else "utf-8") as fh:
            for line in (*self.preamble, *lines):
                fh.write(line + nl)


#: The valve log as the bundled sample has it: two ``#`` rows skipped with
#: ``skip_rows``, ``;`` and decimal comma.
PRESSURE_STYLE = LogStyle(sep=";", decimal=",", time_col="t", columns=("pressure_bar",),
                          preamble=("# valve controller export (generated by rotrack)", "# channel 1: finger pressure"),
                          time_digits=3, value_digits=4)
#: The F/T log as the bundled sample has it: comma separated, unit-suffixed names, separator auto-detected.
FT_STYLE = LogStyle(sep=",", time_col="time", columns=("Fx [N]", "Fy [N]", "Fz [N]", "Tx [Nm]", "Ty [Nm]", "Tz [Nm]"),
                    declare_sep=False)


# --------------------------------------------------------------------------
# the spec
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class ExperimentSpec:
    """Everything a generated experiment depends on.

    A spec is one physical experiment; ``seed`` varies only its noise.  Use
    :meth:`random` to draw varied experiments.

    Parameters
    ----------
    name : str
        Experiment name (manifest ``name``).
    k_n, k_t : float
        Finger stiffness, N/mm.
    mu : float
        Friction coefficient.
    radius_mm : float
        Contact radius r, mm.
    pressures_bar : tuple of float
        The valve staircase: one level per plateau, bar.
    plateau_s : float
        Duration of each plateau, s.
    ramp_s : float
        Valve transition between levels, s (linear).
    final_ramp_s : float, optional
        Transition to the last level, s; default ``ramp_s``.  A short one
        with a big last step is the *fast final step*: the object turns
        several degrees per frame before it slips.
    preload_per_bar, preload_offset_N : float
        Finger calibration used by the simulation: ``f_p = a P + b``, N.
    bias_torque_N_mm : float
        Grip asymmetry: constant torque, N·mm (its sign is the turning
        direction).
    damping_ratio, inertia_kg_mm2 : float
        :class:`rotrack.model.Dynamics`.
    video_start_s : float
        Log-clock time of video frame 0, s.
    fps : float
        Nominal frame rate.
    vfr_jitter : float
        0 for a constant frame rate; else frame intervals are drawn from
        ``(1 ± vfr_jitter) / fps`` (a phone's variable frame rate).
    after_slip_s : float
        Video kept after the slip, s (the object has flown out by then).
    scene : SceneSpec
        What the camera sees (:mod:`rotrack.tracker.artificial`: dots,
        colours, fingers, distractors, look-alikes, texture, noise, blur).
    drift_px_per_bar : float
        The object is pushed down on screen by this many px per bar.
    flight_speed_px_per_s, flight_direction_deg, flight_spin_deg_per_s : float
        The flip-out (see :func:`rotrack.tracker.artificial.flyout`); the
        spin takes the sign of the rotation.
    occlusions_s : tuple of (int, float, float)
        ``(dot index, first_s, last_s)`` on the video clock (s from frame
        0): the dot is hidden by a finger tip in the frames between.
    ft_rate_hz, pressure_rate_hz : float
        Log sample rates.
    ft_first_sample_s : float
        Log-clock time of the first F/T sample, s.
    ft_noise_N, pressure_noise_bar : float
        Log noise (Gaussian σ).
    codec : {"h264", "hevc", "av1"}
        Video codec (:func:`rotrack.tracker.video.write_video`).
    crf : int
        Video quality (0..51, AV1 0..63).
    preset : str
        Encoder preset (x264 names; mapped for AV1).
    pressure_log : LogStyle
        Layout of ``pressure.csv``.
    ft_log : LogStyle or None
        Layout of ``ft.csv``; None: no F/T log (the manifest has no
        ``[force]``).
    ft_normal : {"fx", "fy", "fz"}
        The F/T channel that carries the normal force (manifest ``normal``);
        the transverse force goes on the next axis (fy, fz, fx).
    ft_normal_sign : {1.0, -1.0}
        The sensor's sign of the normal force (the default -1: ``Fy = -f_n``).
    markers_colour : {"red", "blue", "green"}
        The tracker preset the manifest names (``[markers] colour``); the
        dots drawn are ``scene.marker_bgr``.
    declare_dots : bool
        Write ``[markers] dots`` (the number of dots) into the manifest.
    sync_mode : {"fixed", "metadata", "auto"}, optional
        How the manifest gives ``[sync] video_start``: the true number (an
        ISO timestamp with ISO logs), ``"metadata"`` (the video's
        creation_time; needs ``log_epoch``) or ``"auto"``.  Default:
        ``"metadata"`` with ``log_epoch``, else ``"fixed"``.
    seed : int
        Noise seed.
    log_epoch : datetime or None
        None: the logs' time columns are numbers from 0.  A datetime: they
        are ISO-8601 timestamps ``log_epoch + t`` (UTC, to the millisecond,
        truncated) and the video carries ``creation_time = log_epoch +
        video_start_s``.  MP4 keeps whole seconds only, so pick an epoch that
        makes ``log_epoch + video_start_s`` a whole second for an exact
        metadata sync.
    """

    name: str = "generated"
    k_n: float = 0.5
    k_t: float = 0.16
    mu: float = 0.6
    radius_mm: float = 30.0
    pressures_bar: tuple[float, ...] = (0.30, 0.40, 0.52, 0.56, 0.60, 0.64)
    plateau_s: float = 3.0
    ramp_s: float = 0.3
    preload_per_bar: float = 10.0
    preload_offset_N: float = 0.0
    bias_torque_N_mm: float = 0.2
    damping_ratio: float = 1.0
    inertia_kg_mm2: float = 18.0
    video_start_s: float = 3.37
    fps: float = 30.0
    vfr_jitter: float = 0.0
    after_slip_s: float = 1.0
    scene: A.SceneSpec = field(default_factory=A.SceneSpec)
    drift_px_per_bar: float = 4.0
    flight_speed_px_per_s: float = 3000.0
    flight_direction_deg: float = -60.0
    flight_spin_deg_per_s: float = 1500.0
    ft_rate_hz: float = 125.0
    pressure_rate_hz: float = 20.0
    ft_noise_N: float = 0.01
    pressure_noise_bar: float = 0.002
    crf: int = 24
    seed: int = 0
    log_epoch: _dt.datetime | None = None
    final_ramp_s: float | None = None
    occlusions_s: tuple[tuple[int, float, float], ...] = ()
    ft_first_sample_s: float = 0.0031
    codec: str = "h264"
    preset: str = "veryfast"
    pressure_log: LogStyle = PRESSURE_STYLE
    ft_log: LogStyle | None = FT_STYLE
    ft_normal: str = "fy"
    ft_normal_sign: float = -1.0
    markers_colour: str = "red"
    declare_dots: bool = False
    sync_mode: str | None = None

    def __post_init__(self) -> None:
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        levels = tuple(self.pressures_bar)
        if not levels:
            raise _invalid("ExperimentSpec.pressures_bar", levels, "at least one level")
        put("pressures_bar", tuple(check_number("ExperimentSpec.pressures_bar", p, ge=0, unit="bar") for p in levels))
        for name in ("plateau_s", "fps", "ft_rate_hz", "pressure_rate_hz", "preload_per_bar"):
            check_number(f"ExperimentSpec.{name}", getattr(self, name), gt=0)
        check_number("ExperimentSpec.ramp_s", self.ramp_s, ge=0, lt=self.plateau_s, unit="s")
        if self.final_ramp_s is not None:
            check_number("ExperimentSpec.final_ramp_s", self.final_ramp_s, ge=0, lt=self.plateau_s, unit="s")
        check_number("ExperimentSpec.vfr_jitter", self.vfr_jitter, ge=0, lt=0.5)
        check_number("ExperimentSpec.video_start_s", self.video_start_s, ge=0, unit="s")
        check_number("ExperimentSpec.seed", self.seed, ge=0, integer=True)
        if self.codec not in WRITE_CODECS:
            raise _invalid("ExperimentSpec.codec", self.codec, f"one of {', '.join(map(repr, WRITE_CODECS))}")
        if self.preset not in X264_PRESETS:
            raise _invalid("ExperimentSpec.preset", self.preset, f"one of {', '.join(X264_PRESETS)}")
        if self.ft_normal not in FT_CHANNELS[:3]:
            raise _invalid("ExperimentSpec.ft_normal", self.ft_normal, "'fx', 'fy' or 'fz'")
        if self.ft_normal_sign not in (1.0, -1.0):
            raise _invalid("ExperimentSpec.ft_normal_sign", self.ft_normal_sign, "1.0 or -1.0")
        if self.markers_colour not in MARKER_BGR:
            raise _invalid("ExperimentSpec.markers_colour", self.markers_colour, "'red', 'blue' or 'green'")
        if len(self.pressure_log.columns) != 1:
            raise _invalid("ExperimentSpec.pressure_log.columns", self.pressure_log.columns, "one pressure column")
        if self.ft_log is not None and len(self.ft_log.columns) != 6:
            raise _invalid("ExperimentSpec.ft_log.columns", self.ft_log.columns, "six names (fx fy fz tx ty tz)")
        mode = self.sync_mode
        if mode is not None and mode not in SYNC_MODES:
            raise _invalid("ExperimentSpec.sync_mode", mode, f"one of {', '.join(map(repr, SYNC_MODES))}")
        if mode == "metadata" and self.log_epoch is None:
            raise _invalid("ExperimentSpec.sync_mode", mode, "'fixed' or 'auto' without log_epoch (ISO log times)")
        occ = []
        for o in self.occlusions_s:
            try:
                i, a, b = o
            except (TypeError, ValueError):
                raise _invalid("ExperimentSpec.occlusions_s", o, "(dot index, first_s, last_s)") from None
            occ.append((check_number("ExperimentSpec.occlusions_s dot index", i, ge=0, lt=self.scene.n_markers,
                                     integer=True),
                        check_number("ExperimentSpec.occlusions_s first_s", a, ge=0),
                        check_number("ExperimentSpec.occlusions_s last_s", b, ge=a)))
        put("occlusions_s", tuple(occ))

    @property
    def fingers(self) -> mdl.FingerParams:
        return mdl.FingerParams(self.k_n, self.k_t, self.mu, self.radius_mm)

    @property
    def sync(self) -> str:
        """The ``[sync]`` mode the manifest uses (:attr:`sync_mode` with its default filled in)."""
        return self.sync_mode or ("metadata" if self.log_epoch is not None else "fixed")

    @property
    def preloads_N(self) -> tuple[float, ...]:
        """Preload of every staircase level, ``f_p = preload_per_bar · P + preload_offset_N``, N."""
        return tuple(self.preload_offset_N + self.preload_per_bar * p for p in self.pressures_bar)

    def video_span_log_s(self) -> tuple[float, float]:
        """(first, last) log-clock time the video covers, s: ``video_start_s`` to the slip +
        ``after_slip_s``, or to the staircase's end without a slip (runs the model, < 1 s)."""
        slip = _slip_time(self)
        end = self.plateau_s * len(self.pressures_bar) if slip is None else slip + self.after_slip_s
        return self.video_start_s, end

    @classmethod
    def random(cls, seed: int, *, max_pixel_frames: float = 1.0e9, name: str | None = None) -> "ExperimentSpec":
        """A varied experiment: the seed draws the physics and the look.

        Every draw is reproducible from ``seed`` alone.  The distributions
        are documented in docs/simulate.md.  Independent groups of choices
        (physics, staircase, camera, look, features, logs, sync) draw from
        their own random streams, so changing one group's distribution
        leaves the others' draws as they were.

        Parameters
        ----------
        seed : int
            >= 0.
        max_pixel_frames : float
            Render budget, width × height × frames.  A draw whose whole
            staircase would not fit is filmed as a short clip of its end
            (the camera started late: at least 1.2 s, allowed up to 2.5 ×
            the budget); if even that does not fit, the frame rate is
            lowered.  The default keeps a draw to about 20 s of rendering
            and tracking on one core.
        name : str, optional
            Experiment name; default ``"random-<seed>"``.

        Returns
        -------
        ExperimentSpec
        """
        seed = check_number("seed", seed, ge=0, integer=True)
        check_number("max_pixel_frames", max_pixel_frames, gt=0)
        fields = _draw_fields(seed, max_pixel_frames=float(max_pixel_frames))
        return cls(name=name or f"random-{seed}", seed=seed, **fields)


def spec_to_json(spec: ExperimentSpec) -> dict:
    """The spec as plain JSON values (tuples as lists, the datetime as ISO text), for truth.json."""

    def plain(v):
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, (tuple, list)):
            return [plain(x) for x in v]
        if isinstance(v, _dt.datetime):
            return v.isoformat()
        if isinstance(v, (np.floating, np.integer)):
            return v.item()
        return v

    return plain(spec)


#: The bundled sample (videos/sample): 720p, red fingers, a phone-like variable
#: frame rate, slips and flies out at the last pressure step.
SAMPLE_SPEC = ExperimentSpec(name="sample", vfr_jitter=0.05, seed=20261212)


# --------------------------------------------------------------------------
# the randomised spec (distributions: docs/simulate.md)
# --------------------------------------------------------------------------

#: Frame sizes drawn and their probabilities (16:9).
_SIZES = ((854, 480, 0.25), (1280, 720, 0.30), (1920, 1080, 0.25), (2560, 1440, 0.08), (3840, 2160, 0.12))
_FPS = ((24, 0.08), (25, 0.08), (30, 0.25), (50, 0.10), (60, 0.20), (90, 0.04), (120, 0.13), (240, 0.12))
#: The shortest clip a draw is cut to when its whole staircase does not fit the budget, s.
MIN_CLIP_S = 1.2
#: A short clip may use this many times the render budget.
CLIP_BUDGET_FACTOR = 2.5
_GROUPS = {"physics": 1, "staircase": 2, "camera": 3, "look": 4, "features": 5, "logs": 6, "sync": 7}


def _pick(rng: np.random.Generator, options, p=None):
    return options[int(rng.choice(len(options), p=p))]


def _draw_physics(rng) -> dict:
    r = float(rng.uniform(15.0, 45.0))
    k_n = float(np.exp(rng.uniform(math.log(0.25), math.log(1.2))))
    k_t = k_n * float(rng.uniform(0.2, 0.6))
    direction = 1.0 if rng.random() < 0.5 else -1.0
    return dict(
        radius_mm=round(r, 2), k_n=round(k_n, 4), k_t=round(k_t, 4), mu=round(float(rng.uniform(0.3, 1.0)), 3),
        inertia_kg_mm2=round(0.4 * float(rng.uniform(0.02, 0.12)) * r * r, 3),
        damping_ratio=round(float(rng.uniform(0.5, 1.5)), 3),
        bias_torque_N_mm=round(direction * float(rng.uniform(0.02, 0.06)) * k_t * r * r / 30.0, 4),
    )


def _draw_camera(rng, budget: float) -> dict:
    """Frame size, rate and codec (the clip is drawn once the slip time is known: :func:`_draw_clip`)."""
    w, h = _pick(rng, [s[:2] for s in _SIZES], [s[2] for s in _SIZES])
    fps = float(_pick(rng, [f for f, _ in _FPS], [q for _, q in _FPS]))
    while fps > 24 and w * h * fps * MIN_CLIP_S > CLIP_BUDGET_FACTOR * budget:   # not even a short clip fits
        fps = float(max(f for f, _ in _FPS if f < fps))
    vfr = round(float(rng.uniform(0.01, 0.15)), 3) if rng.random() < 0.35 else 0.0
    codec = _pick(rng, ("h264", "hevc", "av1"), [0.5, 0.25, 0.25])
    crf = int(rng.integers(30, 43)) if codec == "av1" else int(rng.integers(18, 29))
    return dict(scene_size=(w, h), fps=fps, vfr_jitter=vfr, codec=codec, crf=crf,
                preset="veryfast" if h <= 1080 else "ultrafast")


def _draw_staircase(rng, phys: dict, fps: float) -> dict:
    fp = mdl.FingerParams(phys["k_n"], phys["k_t"], phys["mu"], phys["radius_mm"])
    f_i, f_s = mdl.instability_preload(fp), mdl.slip_preload(fp)
    per_bar = float(rng.uniform(5.0, 20.0))
    offset = float(rng.uniform(0.0, 0.2)) * f_i
    below = np.sort(rng.uniform(0.35, 0.9, int(rng.choice([1, 2])))) * f_i
    n_rest = int(rng.choice([1, 2, 3, 4], p=[0.2, 0.3, 0.3, 0.2]))
    outcome = _pick(rng, ("slip", "fast", "hold"), [0.4, 0.35, 0.25])
    top = 0.6 if outcome == "fast" else 0.92   # a fast final step starts well below the slip angle
    rest = f_i + np.sort(rng.uniform(0.08, top, n_rest)) * (f_s - f_i)
    final_ramp = None
    if outcome == "slip":
        levels = [*below, *rest, f_s + float(rng.uniform(0.03, 0.4)) * (f_s - f_i)]
    elif outcome == "fast":
        # a big, quick last step: the preload passes f_s within ~2.5-6 frames, so the object turns
        # several degrees per frame before it slips (quasi-statically it follows the preload)
        f_last = f_s + float(rng.uniform(0.3, 1.0)) * (f_s - f_i)
        f_prev = rest[-1]
        turn_s = float(rng.uniform(2.5, 6.0)) / fps
        levels = [*below, *rest, f_last]
        final_ramp = round(float(turn_s * (f_last - f_prev) / (f_s - f_prev)), 4)
    else:
        levels = [*below, *rest]
    plateau = float(rng.uniform(1.2, 3.5))
    if final_ramp is not None:
        final_ramp = round(min(final_ramp, 0.5 * plateau), 4)
    return dict(
        pressures_bar=tuple(round(float((f - offset) / per_bar), 4) for f in levels),
        preload_per_bar=round(per_bar, 3), preload_offset_N=round(offset, 4),
        plateau_s=round(plateau, 3), ramp_s=round(float(rng.uniform(0.05, min(0.5, plateau / 3))), 3),
        final_ramp_s=final_ramp,
    )


def _draw_clip(rng, cam: dict, stairs: dict, slip: float | None, budget: float) -> dict:
    """When the video starts and how long it runs after the slip (a short clip of the end if over budget)."""
    w, h = cam["scene_size"]
    fps = cam["fps"]
    after = float(rng.uniform(0.4, 1.0))
    plateau = stairs["plateau_s"]
    start = float(rng.uniform(0.2, min(4.0, 0.9 * plateau)))
    t_end = plateau * len(stairs["pressures_bar"])
    v_end = (slip + after) if slip is not None else t_end
    px = float(w * h)
    if px * fps * (v_end - start) > budget:               # the camera started late: a short clip of the end
        clip = min(max(budget / (px * fps), MIN_CLIP_S), v_end - start)
        if slip is not None:                                # >= 0.5 s of held frames before the slip
            after = min(after, max(0.3, clip - 0.5))
            v_end = slip + after
        start = max(start, v_end - clip)
    return dict(after_slip_s=round(float(after), 3), video_start_s=round(float(start), 4))


def _draw_look(rng, size: tuple[int, int]) -> dict:
    w, h = size
    scale = h / 720.0
    radius = 160.0 * scale * float(rng.uniform(0.75, 1.1))
    rm = max(3.0, 7.0 * scale * float(rng.uniform(0.7, 1.3)))
    n = int(rng.choice([2, 3, 4], p=[0.25, 0.5, 0.25]))
    last = min(radius * float(rng.uniform(0.55, 0.85)), radius - rm - 2.0)
    inner = {2: [], 3: [float(rng.uniform(0.35, 0.65))], 4: sorted(rng.uniform(0.25, 0.78, 2).tolist())}[n]
    offsets = [0.0, *(last * f for f in inner), last]
    if any(b - a < 3.0 * rm for a, b in zip(offsets, offsets[1:])):
        offsets = list(np.linspace(0.0, last, n))
    colour = _pick(rng, ("red", "blue", "green"), [0.5, 0.25, 0.25])
    grey = float(rng.uniform(190, 230))
    bg = float(rng.uniform(35, 120))
    distract = rng.random() < 0.7
    scene = dict(
        width=w, height=h, object_radius_px=round(radius, 2),
        marker_offsets_px=tuple(round(float(d), 2) for d in offsets), marker_radius_px=round(rm, 2),
        stick_angle_deg=round(float(rng.uniform(-180.0, 180.0)), 2),
        marker_bgr=MARKER_BGR[colour],
        body_bgr=tuple(int(np.clip(grey + d, 0, 255)) for d in rng.uniform(-8, 8, 3)),
        stick_bgr=(int(rng.uniform(60, 110)),) * 3,
        background_bgr=tuple(int(np.clip(bg + d, 0, 255)) for d in rng.uniform(-12, 12, 3)),
        fingers=_pick(rng, ("red", "blue", None), [0.4, 0.4, 0.2]),
        distractors=bool(distract),
        distractor_bgr=None if colour == "red" else MARKER_BGR[colour],
        noise_sigma=round(float(rng.uniform(1.0, 7.0)), 2),
        blur_sigma_px=0.0 if rng.random() < 0.5 else round(float(rng.uniform(0.3, 1.2)), 2),
    )
    motion = dict(
        drift_px_per_bar=round(float(rng.uniform(-10.0, 10.0)) * scale, 2),
        flight_direction_deg=round(float(rng.uniform(-180.0, 180.0)), 1),
        flight_speed_px_per_s=round(float(rng.uniform(2000.0, 5000.0)) * scale, 1),
        flight_spin_deg_per_s=round(float(rng.uniform(800.0, 2500.0)), 1),
    )
    return dict(scene=scene, motion=motion, colour=colour)


def _draw_features(rng, scene: dict, held_video_s: float) -> dict:
    """Occlusions, look-alikes, texture: scene fields plus ``occlusions_s``."""
    n = len(scene["marker_offsets_px"])
    radius, stick = scene["object_radius_px"], scene["stick_angle_deg"]
    occlusions = []
    if rng.random() < 0.3 and held_video_s > 1.5:
        dot = int(rng.integers(1, n))
        t0 = float(rng.uniform(0.3, held_video_s - 1.0))
        occlusions.append((dot, round(t0, 3), round(t0 + float(rng.uniform(0.15, 0.6)), 3)))
    looks = []
    if rng.random() < 0.35:
        kind = _pick(rng, ("beside", "rig", "while_hidden"), [0.4, 0.3, 0.3])
        if kind == "while_hidden" and not occlusions:
            kind = "beside"
        side = 1.0 if rng.random() < 0.5 else -1.0
        if kind == "beside":      # same size, at a stick dot's distance, another angle, on the object
            d = scene["marker_offsets_px"][int(rng.integers(1, n))]
            looks.append(A.LookAlike(d, stick + side * float(rng.uniform(35.0, 150.0))))
        elif kind == "rig":       # a sticker on the rig, outside the disc
            looks.append(A.LookAlike(radius * float(rng.uniform(1.1, 1.5)), float(rng.uniform(-180, 180)),
                                     attached=False))
        else:                     # appears beside the hidden dot while it is hidden
            dot, a, b = occlusions[0]
            looks.append(A.LookAlike(scene["marker_offsets_px"][dot], stick + side * float(rng.uniform(12.0, 40.0)),
                                     shown_s=(a, b)))
    texture = None
    if rng.random() < 0.25:
        texture = A.Texture(_pick(rng, A.TEXTURES), contrast=round(float(rng.uniform(12.0, 45.0)), 1),
                            scale_px=round(float(rng.uniform(15.0, 60.0)) * scene["height"] / 720.0, 1),
                            seed=int(rng.integers(0, 2**31)))
    return dict(occlusions_s=tuple(occlusions), lookalikes=tuple(looks), texture=texture)


_JUNK = ("Valve controller v2.1 export", "Exported 2026-03-04 10:15:02", "channel 1: finger pressure",
         "GSV-8 v2.3 six-axis", "Rate: as configured")


def _draw_log_style(rng, kind: str, rate_hz: float) -> LogStyle:
    sep = _pick(rng, (";", ",", "\t", " "), [0.35, 0.3, 0.2, 0.15])
    decimal = "," if sep != "," and rng.random() < 0.35 else "."
    ms = rng.random() < 0.25
    if kind == "pressure":
        time_col, cols = _pick(rng, ((("t_ms" if ms else "t"), "pressure_bar"),
                                     ("Time [ms]" if ms else "Time [s]", "Pressure [bar]"),
                                     ("time_ms" if ms else "time", "p"), ("timestamp", "P_bar")))
        cols = (cols,)
    else:
        time_col = _pick(rng, ("time_ms" if ms else "time", "Time [ms]" if ms else "Time [s]", "timestamp"))
        names = _pick(rng, ("bracket", "paren", "plain", "custom"), [0.35, 0.2, 0.25, 0.2])
        cols = {"bracket": ("Fx [N]", "Fy [N]", "Fz [N]", "Tx [Nm]", "Ty [Nm]", "Tz [Nm]"),
                "paren": ("FX (N)", "FY (N)", "FZ (N)", "TX (Nm)", "TY (Nm)", "TZ (Nm)"),
                "plain": FT_CHANNELS,
                "custom": ("Force_X", "Force_Y", "Force_Z", "Torque_X", "Torque_Y", "Torque_Z")}[names]
        if sep == " " and names in ("bracket", "paren"):
            cols = FT_CHANNELS
    if sep == " ":
        time_col = time_col.replace(" ", "_")
        cols = tuple(c.replace(" ", "_") for c in cols)
    mode = _pick(rng, ("none", "skip_rows", "comment"), [0.4, 0.3, 0.3])
    lines = tuple(str(x) for x in rng.choice(_JUNK, int(rng.integers(1, 4)), replace=False))
    preamble = () if mode == "none" else (lines if mode == "skip_rows" else tuple("# " + x for x in lines))
    return LogStyle(sep=sep, decimal=decimal, time_col=time_col, columns=cols, time_unit="ms" if ms else "s",
                    preamble=preamble, skip="comment" if mode == "comment" else "skip_rows",
                    declare_sep=bool(rng.random() < 0.6), crlf=bool(rng.random() < 0.2), bom=bool(rng.random() < 0.1),
                    time_digits=(1 if ms else 3) if kind == "pressure" else (2 if ms else 5),
                    value_digits=4 if kind == "pressure" else 5)


def _draw_logs(rng) -> dict:
    p_rate = float(_pick(rng, (10.0, 20.0, 50.0, 100.0)))
    ft_rate = float(_pick(rng, (125.0, 100.0, 250.0, 500.0, 1000.0), [0.6, 0.1, 0.1, 0.1, 0.1]))
    has_ft = rng.random() < 0.85
    return dict(
        pressure_rate_hz=p_rate, ft_rate_hz=ft_rate,
        ft_first_sample_s=round(float(rng.uniform(0.0, 1.0 / ft_rate)), 5),
        pressure_log=_draw_log_style(rng, "pressure", p_rate),
        ft_log=_draw_log_style(rng, "ft", ft_rate) if has_ft else None,
        ft_normal=_pick(rng, ("fx", "fy", "fz"), [0.25, 0.5, 0.25]),
        ft_normal_sign=-1.0 if rng.random() < 0.6 else 1.0,
        ft_noise_N=round(float(rng.uniform(0.005, 0.03)), 4),
        pressure_noise_bar=round(float(rng.uniform(0.001, 0.004)), 4),
    )


def _draw_sync(rng, video_start_s: float) -> dict:
    if rng.random() < 0.3:   # ISO log times; the video's creation_time on a whole second
        base = _dt.datetime(2026, int(rng.integers(1, 13)), int(rng.integers(1, 29)), int(rng.integers(7, 20)),
                            int(rng.integers(0, 60)), int(rng.integers(0, 60)), tzinfo=_dt.timezone.utc)
        epoch = base - _dt.timedelta(seconds=video_start_s)
        return dict(log_epoch=epoch, sync_mode=_pick(rng, ("metadata", "fixed", "auto"), [0.4, 0.3, 0.3]))
    return dict(log_epoch=None, sync_mode=_pick(rng, ("fixed", "auto"), [0.6, 0.4]))


def _draw_fields(seed: int, *, max_pixel_frames: float) -> dict:
    """The fields of :meth:`ExperimentSpec.random` (one random stream per group)."""
    g = {k: np.random.default_rng([seed, v]) for k, v in _GROUPS.items()}
    phys = _draw_physics(g["physics"])
    cam = _draw_camera(g["camera"], max_pixel_frames)
    stairs = _draw_staircase(g["staircase"], phys, cam["fps"])
    # when does the video end?  The slip time needs the physics (< 1 s, cheap next to rendering).
    slip = _slip_time(ExperimentSpec(**phys, **stairs, video_start_s=0.0))
    cam.update(_draw_clip(g["camera"], cam, stairs, slip, max_pixel_frames))
    look = _draw_look(g["look"], cam.pop("scene_size"))
    t_end = stairs["plateau_s"] * len(stairs["pressures_bar"])
    held_video_s = (slip if slip is not None else t_end) - cam["video_start_s"]
    feats = _draw_features(g["features"], look["scene"], held_video_s)
    scene = A.SceneSpec(**look["scene"], lookalikes=feats.pop("lookalikes"), texture=feats.pop("texture"))
    return dict(**phys, **stairs, **cam, **look["motion"], **feats, **_draw_logs(g["logs"]),
                **_draw_sync(g["sync"], cam["video_start_s"]),
                scene=scene, markers_colour=look["colour"], declare_dots=True)


# --------------------------------------------------------------------------
# truth
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class SimTruth:
    """What really happened in a generated experiment (also written as truth.json).

    Frame numbers are video frames; ``*_log_s`` are on the log clock
    (seconds from the first log time); ``*_video_s`` on the video clock
    (seconds from frame 0).  Angles are relative to video frame 0, as the
    tracker reports them (``theta0_deg`` is the simulated angle on frame 0;
    the model's θ_r in ``model_rest_deg`` is absolute).

    ``onset_frame``: first frame from which |θ| ≥ 5° holds to the end of
    the held phase.  ``flipout_frame``: last frame with log time ≤ the slip
    time (None if no slip); ``flipout_theta_deg`` θ on it;
    ``slip_theta_deg`` θ at the slip instant (the model's, between frames).
    ``plateaus``: per staircase level before the slip, its log-clock span
    (after the valve ramp), pressure, preload, the simulated θ at its end,
    the median of the simulated θ over its last half (``theta_settled_deg``,
    what a camera sees settled) and the symmetric model's θ_r.
    ``log_clock_origin_posix_s``: POSIX time of log time 0 when the logs
    carry ISO timestamps (rotrack's log clock is then POSIX seconds, and the
    ``video_start`` it should find is ``log_clock_origin_posix_s +
    video_start_s``), else None.  ``spec``: the spec, as JSON
    (:func:`spec_to_json`).
    """

    video_start_s: float
    n_frames: int
    slip_log_s: float | None
    onset_frame: int | None
    onset_preload_N: float | None
    flipout_frame: int | None
    flipout_theta_deg: float | None
    flipout_preload_N: float | None
    plateaus: list[dict]
    theta0_deg: float  # the simulated angle on frame 0 (the grip's asymmetry has turned it a little)
    theta: pd.DataFrame  # per frame: frame, time_s, log_time_s, theta_deg (rel. frame 0), theta_abs_deg, held
    slip_video_s: float | None = None
    slip_theta_deg: float | None = None
    direction: int = 1
    max_step_deg: float = 0.0
    sync_mode: str = "fixed"
    log_clock_origin_posix_s: float | None = None
    spec: dict = field(default_factory=dict)

    @property
    def expected_video_start_s(self) -> float:
        """The ``video_start`` rotrack should find, on its log clock (POSIX seconds with ISO logs)."""
        return self.video_start_s + (self.log_clock_origin_posix_s or 0.0)

    def to_json(self) -> dict:
        """truth.json: every field; ``frames`` holds the per-frame table column by column."""
        out = {k: v for k, v in asdict(self).items() if k != "theta"}
        th = self.theta
        out["frames"] = {c: th[c].tolist() for c in th.columns}
        return out


# --------------------------------------------------------------------------
# physics and timing
# --------------------------------------------------------------------------


def _staircase(spec: ExperimentSpec, t: np.ndarray) -> np.ndarray:
    levels = np.asarray(spec.pressures_bar, float)
    starts = spec.plateau_s * np.arange(len(levels))
    p = np.full_like(t, levels[0])
    for k in range(1, len(levels)):
        ramp = spec.final_ramp_s if (k == len(levels) - 1 and spec.final_ramp_s is not None) else spec.ramp_s
        if ramp > 0:
            frac = np.clip((t - starts[k]) / ramp, 0.0, 1.0)
        else:
            frac = (t >= starts[k]).astype(float)
        p = p + frac * (levels[k] - levels[k - 1])
    return p


def _ramp_of(spec: ExperimentSpec, k: int) -> float:
    last = k == len(spec.pressures_bar) - 1 and k > 0
    return spec.final_ramp_s if (last and spec.final_ramp_s is not None) else spec.ramp_s


def _physics(spec: ExperimentSpec):
    """θ(t) on the log clock: (grid, pressure on it, model run, slip time or None).  Read-only results."""
    key = tuple(getattr(spec, f) for f in _PHYSICS_FIELDS)
    return _physics_of(key)


#: The fields the physics depends on (the key of its cache).
_PHYSICS_FIELDS = ("k_n", "k_t", "mu", "radius_mm", "pressures_bar", "plateau_s", "ramp_s", "final_ramp_s",
                   "preload_per_bar", "preload_offset_N", "bias_torque_N_mm", "damping_ratio", "inertia_kg_mm2")


@functools.lru_cache(maxsize=4)
def _physics_of(key: tuple):
    spec = ExperimentSpec(**dict(zip(_PHYSICS_FIELDS, key)))
    t_end = spec.plateau_s * len(spec.pressures_bar)
    grid = np.arange(0.0, t_end + 1e-9, 0.002)
    pres = _staircase(spec, grid)
    fp = spec.preload_offset_N + spec.preload_per_bar * pres
    sim = mdl.simulate(
        spec.fingers,
        (grid, fp),
        t_end_s=t_end,
        theta0_deg=0.0,
        dyn=mdl.Dynamics(spec.inertia_kg_mm2, spec.damping_ratio),
        bias_torque_N_mm=spec.bias_torque_N_mm,
        max_step_s=0.002,
        sample_step_s=0.002,
    )
    slip = sim.attrs["slip_time_s"]
    return grid, pres, sim, (None if math.isnan(slip) else float(slip))


def _slip_time(spec: ExperimentSpec) -> float | None:
    """The slip time on the log clock (None: no slip), from a coarser run of the same model (to ~1 ms)."""
    return _slip_time_of(tuple(getattr(spec, f) for f in _PHYSICS_FIELDS))


@functools.lru_cache(maxsize=256)
def _slip_time_of(key: tuple) -> float | None:
    spec = ExperimentSpec(**dict(zip(_PHYSICS_FIELDS, key)))
    t_end = spec.plateau_s * len(spec.pressures_bar)
    grid = np.arange(0.0, t_end + 1e-9, 0.002)
    fp = spec.preload_offset_N + spec.preload_per_bar * _staircase(spec, grid)
    sim = mdl.simulate(spec.fingers, (grid, fp), t_end_s=t_end, theta0_deg=0.0,
                       dyn=mdl.Dynamics(spec.inertia_kg_mm2, spec.damping_ratio),
                       bias_torque_N_mm=spec.bias_torque_N_mm, max_step_s=0.01)
    slip = sim.attrs["slip_time_s"]
    return None if math.isnan(slip) else float(slip)


def _frame_times(spec: ExperimentSpec, slip: float | None, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(video times from frame 0, log-clock times) of every frame."""
    t_end = spec.plateau_s * len(spec.pressures_bar)
    v_end = (slip + spec.after_slip_s) if slip is not None else t_end
    n_nom = int(math.floor((v_end - spec.video_start_s) * spec.fps)) + 1
    if n_nom < 2:
        raise _invalid("ExperimentSpec.video_start_s", spec.video_start_s,
                       f"a time before the video's end at {v_end:.3f} s on the log clock (at least 2 frames)")
    if spec.vfr_jitter > 0:
        dt = (1 + rng.uniform(-spec.vfr_jitter, spec.vfr_jitter, n_nom - 1)) / spec.fps
        times = np.concatenate([[0.0], np.cumsum(dt)])
        times = np.round(times * 90000) / 90000
    else:
        times = np.arange(n_nom) / spec.fps
    t_log = spec.video_start_s + times
    keep = t_log <= v_end
    return times[keep], t_log[keep]


def _occlusion_frames(spec: ExperimentSpec, times: np.ndarray) -> list[tuple[int, int, int]]:
    out = []
    for i, a, b in spec.occlusions_s:
        ks = np.flatnonzero((times >= a) & (times <= b))
        if ks.size:
            out.append((int(i), int(ks[0]), int(ks[-1])))
    return out


# --------------------------------------------------------------------------
# the experiment
# --------------------------------------------------------------------------


def simulate_experiment(folder: str | Path, spec: ExperimentSpec = ExperimentSpec(), *,
                        video: bool = True) -> SimTruth:
    """Write a complete generated experiment into ``folder``.

    Files: ``video.mp4``, ``pressure.csv``, ``ft.csv`` (unless
    ``spec.ft_log`` is None), ``experiment.toml`` (with the true
    ``video_start`` or the sync mode asked for, and the model constants)
    and ``truth.json``.  Formats: docs/simulate.md.

    Parameters
    ----------
    folder : path-like
        Created if needed.
    spec : ExperimentSpec
    video : bool
        False: everything but ``video.mp4`` (the frames are not rendered;
        for fast checks of the logs and the truth -- the manifest then
        names a missing video).

    Returns
    -------
    SimTruth
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(spec.seed)
    p = spec.fingers
    t_end = spec.plateau_s * len(spec.pressures_bar)
    sign = 1.0 if spec.bias_torque_N_mm >= 0 else -1.0

    # --- physics on the log clock, frame times
    grid, pres, sim, slip = _physics(spec)
    times, t_log = _frame_times(spec, slip, rng)
    n = len(times)
    theta = np.interp(t_log, sim["time_s"], sim["theta_deg"])
    held = np.ones(n, bool)
    scene = spec.scene
    c0 = np.array([scene.width / 2, scene.height / 2])
    centre = c0 + np.column_stack([np.zeros(n), spec.drift_px_per_bar * np.interp(t_log, grid, pres)])
    k_f = None
    if slip is not None:
        k_f = int(np.searchsorted(t_log, slip, side="right") - 1)
        if k_f < 0:
            raise _invalid("ExperimentSpec.video_start_s", spec.video_start_s,
                           f"a time before the slip at {slip:.3f} s on the log clock")
        held[k_f + 1 :] = False
        theta, centre = A.flyout(  # the flight starts at the slip, between frames k_f and k_f + 1
            theta,
            centre,
            start_frame=k_f,
            start_time_s=float(np.clip(slip - spec.video_start_s, times[k_f],
                                       np.nextafter(times[k_f + 1], -np.inf) if k_f + 1 < n else np.inf)),
            start_theta_deg=float(np.interp(slip, sim["time_s"], sim["theta_deg"])),
            times_s=times,
            speed_px_per_s=spec.flight_speed_px_per_s,
            direction_deg=spec.flight_direction_deg,
            spin_deg_per_s=sign * abs(spec.flight_spin_deg_per_s),
        )
    created = None if spec.log_epoch is None else _utc(spec.log_epoch) + _dt.timedelta(seconds=spec.video_start_s)
    scene_args = dict(spec=scene, times_s=times, fps=spec.fps, centre_xy=centre, seed=spec.seed, release_frame=k_f,
                      occlusions=_occlusion_frames(spec, times))
    if video:
        scene_truth = A.render_video(folder / "video.mp4", theta, crf=spec.crf, codec=spec.codec,
                                     preset=spec.preset, creation_time=created, **scene_args)
    else:
        scene_truth, _ = A.render_frames(theta, **scene_args)

    # --- logs
    t_pl = np.arange(0.0, t_end, 1.0 / spec.pressure_rate_hz)
    p_meas = _staircase(spec, t_pl) + rng.normal(0, spec.pressure_noise_bar, t_pl.size)
    spec.pressure_log.write(folder / "pressure.csv", _stamps(spec.log_epoch, t_pl), [p_meas])
    t_ft = np.arange(0.0, t_end, 1.0 / spec.ft_rate_hz) + spec.ft_first_sample_s
    th_ft = np.interp(t_ft, sim["time_s"], sim["theta_deg"])
    fp_ft = spec.preload_offset_N + spec.preload_per_bar * _staircase(spec, t_ft)
    f_n = mdl.normal_force_N(p, fp_ft, th_ft)
    f_t = mdl.transverse_force_N(p, th_ft)
    if slip is not None:  # the object is gone: the grip force collapses within a few samples
        after = t_ft > slip
        decay = np.exp(-(t_ft[after] - slip) / 0.008)
        f_n[after] *= decay
        f_t[after] *= decay
    noise = rng.normal(0, spec.ft_noise_N, (6, t_ft.size))
    if spec.ft_log is not None:
        spec.ft_log.write(folder / "ft.csv", _stamps(spec.log_epoch, t_ft), _ft_channels(spec, f_n, f_t, noise))

    # --- truth, with angles as the tracker reports them: relative to frame 0
    theta0 = float(theta[0])
    rel = theta - theta0
    big = np.abs(rel) >= ONSET_DEG
    onset = None
    last_held = n - 1 if k_f is None else k_f
    for k in range(last_held + 1):
        if big[k] and big[k : last_held + 1].all():
            onset = k
            break
    plateaus = []
    for k, level in enumerate(spec.pressures_bar):
        a, b = k * spec.plateau_s + (_ramp_of(spec, k) if k else spec.ramp_s), (k + 1) * spec.plateau_s
        if slip is not None and b > slip:
            break
        f_k = spec.preload_offset_N + spec.preload_per_bar * level
        plateaus.append({
            "start_log_s": a,
            "end_log_s": b,
            "pressure_bar": level,
            "preload_N": f_k,
            "theta_end_deg": float(np.interp(b - 1e-3, sim["time_s"], sim["theta_deg"])) - theta0,
            "theta_settled_deg": float(np.median(np.interp(np.linspace(0.5 * (a + b), b, 200), sim["time_s"],
                                                           sim["theta_deg"]))) - theta0,
            "model_rest_deg": float(mdl.rest_angle_deg(p, f_k)),
            "in_video": bool(a >= spec.video_start_s),
            "settled_in_video": bool(0.5 * (a + b) >= spec.video_start_s and b <= t_log[-1]),
        })

    def fp_at(tl: float) -> float:
        return float(spec.preload_offset_N + spec.preload_per_bar * np.interp(tl, grid, pres))

    vis_cols = [f"m{i}_visible" for i in range(scene.n_markers)]
    steps = np.abs(np.diff(rel[: last_held + 1]))
    truth = SimTruth(
        video_start_s=spec.video_start_s,
        n_frames=n,
        slip_log_s=slip,
        onset_frame=onset,
        onset_preload_N=None if onset is None else fp_at(t_log[onset]),
        flipout_frame=k_f,
        flipout_theta_deg=None if k_f is None else float(rel[k_f]),
        flipout_preload_N=None if k_f is None else fp_at(t_log[k_f]),
        plateaus=plateaus,
        theta0_deg=theta0,
        theta=pd.DataFrame({"frame": np.arange(n), "time_s": times, "log_time_s": t_log, "theta_deg": rel,
                            "theta_abs_deg": theta, "held": held,
                            "dots_visible": scene_truth[vis_cols].sum(axis=1).to_numpy(int)}),
        slip_video_s=None if slip is None else slip - spec.video_start_s,
        slip_theta_deg=None if slip is None else float(sim.attrs["slip_theta_deg"]) - theta0,
        direction=int(sign),
        max_step_deg=float(steps.max()) if steps.size else 0.0,
        sync_mode=spec.sync,
        log_clock_origin_posix_s=None if spec.log_epoch is None else _utc(spec.log_epoch).timestamp(),
        spec=spec_to_json(spec),
    )
    write_manifest(folder / "experiment.toml", spec)
    with atomic_open(folder / "truth.json", "w") as fh:
        json.dump(truth.to_json(), fh, indent=2)
        fh.write("\n")
    return truth


def _ft_channels(spec: ExperimentSpec, f_n: np.ndarray, f_t: np.ndarray, noise: np.ndarray) -> list[np.ndarray]:
    """The six F/T columns (fx fy fz in N, tx ty tz in N·m): normal and transverse force on their axes."""
    i_n = FT_CHANNELS.index(spec.ft_normal)
    i_t = (i_n + 2) % 3 if i_n else 1          # fy -> fx (the sample's layout), fx -> fy, fz -> fy
    force = [np.full(f_n.shape, 0.05) for _ in range(3)]
    force[i_n] = spec.ft_normal_sign * f_n
    force[i_t] = f_t
    cols = [force[k] + noise[k] for k in range(3)]
    cols += [
        1e-3 * (-f_n * 12.0) + 1e-3 * noise[3],
        1e-3 * noise[4],
        1e-3 * f_t * spec.radius_mm + 1e-3 * noise[5],
    ]
    return cols


def _utc(t: _dt.datetime) -> _dt.datetime:
    return t if t.tzinfo else t.replace(tzinfo=_dt.timezone.utc)


def _stamps(epoch: _dt.datetime | None, t: np.ndarray) -> list[str] | np.ndarray:
    """Seconds, or ISO-8601 UTC timestamps ``epoch + t`` to the millisecond (truncated)."""
    if epoch is None:
        return t
    e = _utc(epoch)
    return [(e + _dt.timedelta(seconds=float(x))).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] for x in t]


def write_manifest(path: str | Path, spec: ExperimentSpec) -> None:
    """Write the ``experiment.toml`` of a generated experiment (docs/experiment-manifest.md) for ``spec``."""
    iso = spec.log_epoch is not None
    mode = spec.sync
    if mode == "fixed":
        if iso:
            start = '"' + (_utc(spec.log_epoch) + _dt.timedelta(seconds=spec.video_start_s)).strftime(
                "%Y-%m-%dT%H:%M:%S.%f") + '"'
        else:
            start = f"{spec.video_start_s}"
    else:
        start = f'"{mode}"'
    markers = [f'colour = "{spec.markers_colour}"']
    if spec.declare_dots:
        markers.append(f"dots = {spec.scene.n_markers}")
    pl = spec.pressure_log
    pressure = [f'path = "pressure.csv"', f'time = "{pl.time_col}"', f'value = "{pl.columns[0]}"',
                *pl.manifest_lines(iso=iso)]
    force = ""
    if spec.ft_log is not None:
        fl = spec.ft_log
        lines = ['path = "ft.csv"', f'time = "{fl.time_col}"', f'normal = "{spec.ft_normal}"',
                 *fl.manifest_lines(iso=iso)]
        custom = [(ch, name) for ch, name in zip(FT_CHANNELS, fl.columns) if channel_key(name) != ch]
        if custom:
            lines += ["", "[force.channels]", *(f'{ch} = "{name}"' for ch, name in custom)]
        force = "\n[force]\n" + "\n".join(lines) + "\n"
    text = (
        "# generated by rotrack (analysis.simulate); see truth.json for what really happened\n"
        f'name = "{spec.name}"\nvideo = "video.mp4"\n\n'
        "[markers]\n" + "\n".join(markers) + "\n\n"
        f"[object]\nradius_mm = {spec.radius_mm}\n\n"
        "[pressure]\n" + "\n".join(pressure) + "\n"
        + force
        + f"\n[sync]\nvideo_start = {start}\n\n"
        f"[model]\nk_n = {spec.k_n}\nk_t = {spec.k_t}\nmu = {spec.mu}\n"
    )
    with atomic_open(path, "w") as fh:
        fh.write(text)
