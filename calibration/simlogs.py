"""Generated lab logs with known finger stiffness and friction (for tests and docs).

Two sessions, each written as the real files a lab produces -- an F/T log
(tab separated, two junk lines, unit-suffixed names ``Fx [N]``), a UR RTDE
TCP pose export (space separated ``timestamp actual_TCP_pose_0 ...``, metres
and radians, on the *robot's* clock), a valve log (semicolons, decimal
commas, ``#`` comments) -- plus a ``truth.json``:

- :func:`simulate_stiffness_logs`: at each offset (distinct TCP base
  positions along one axis) and pressure the robot moves ±Δ along x, y, z
  and pauses; the finger is a linear spring with known ``k_x, k_y, k_z``
  (functions of pressure and offset) around the preload ``f_y = -preload``.
- :func:`simulate_friction_logs`: runs of a +y slide at 2 mm/s over 30 mm;
  stick (``f_t = k_y d``), a smooth transition and sliding at
  ``f_t = μ f_n`` with a small stick-slip ripple.

Realism: 125 Hz F/T with timestamp jitter, white noise (σ 0.02 N) and slow
drift; RTDE at 125 Hz with µm noise; moves with a minimum-jerk profile, a
small damped overshoot and 1.2-2 s pauses; the finger force lags the robot
by a 30 ms first-order response; a valve log at 20 Hz with noise and 1 s
pressure ramps.  Clock: the F/T and valve logs share the log clock; the
RTDE ``timestamp`` is the log clock plus ``tcp_clock_offset_s`` (the
controller's uptime), so the returned
:class:`~calibration.stiffness.TcpLogSpec` has
``time_offset_s = -tcp_clock_offset_s``.

Bottom layer: imports nothing from :mod:`tracker` or :mod:`analysis`.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.signal import lfilter

from rotrack.fileio import atomic_open
from rotrack.calibration.logs import LogFormat
from rotrack.calibration.sessions import AXES, FtLogSpec, PressureLogSpec, TcpLogSpec

__all__ = [
    "StiffnessSimSpec",
    "FrictionRunSpec",
    "FrictionSimSpec",
    "SimLogs",
    "simulate_stiffness_logs",
    "simulate_friction_logs",
    "FT_FORMAT",
    "PRESSURE_FORMAT",
]

#: Layout of the generated F/T logs.
FT_FORMAT = LogFormat(sep="\t", skip_rows=2)
#: Layout of the generated valve logs.
PRESSURE_FORMAT = LogFormat(sep=";", decimal=",", comment="#")

_DT = 0.002  # fine simulation grid, s


@dataclass(frozen=True)
class StiffnessSimSpec:
    """A generated stiffness session.

    Stiffness and preload are linear in pressure P (bar) and offset o (mm):
    ``k_a = c0 + cP P + cO o`` with ``(c0, cP, cO)`` = ``k_x`` etc.;
    ``preload = c0 + cP P + cO o`` (N) while the finger is pressurised.

    Attributes
    ----------
    offsets_mm : tuple of float
        Offsets visited, in order; TCP base = ``base_mm + offset * axis``.
    offset_axis : {"x", "y", "z"}
    pressures_bar : tuple of float
        Pressures applied (ascending) at each offset; 0 bar in between.
    deltas_mm : (float, float, float)
        Move sizes along x, y, z (the paper: [2, 2, 0.5] or [2, 2, 1]).
    repeats : int
        Out-and-back moves per axis and group (each gives two k samples).
    base_mm : (float, float, float)
        TCP position of offset 0 in the robot base frame, mm.
    k_x, k_y, k_z, preload : (float, float, float)
        Coefficients ``(c0, cP, cO)``.
    side_force_N : (float, float)
        Constant f_x, f_z at the base (asymmetric contact), N.
    pause_s : (float, float)
        Pause durations are uniform in this range, s.
    move_speed_mm_s : float
        Peak speed of the small moves, mm/s.
    overshoot : float
        Damped overshoot amplitude as a fraction of the move.
    lag_s : float
        First-order lag of the finger force behind the TCP, s.
    ft_rate_hz, tcp_rate_hz, pressure_rate_hz : float
    ft_noise_N, ft_drift_N, tcp_noise_mm, pressure_noise_bar : float
        Noise σ and drift amplitude.
    tcp_clock_offset_s : float
        RTDE timestamp = log-clock time + this.
    seed : int
    """

    offsets_mm: tuple[float, ...] = (0.0, 10.0, 20.0)
    offset_axis: str = "z"
    pressures_bar: tuple[float, ...] = (0.4, 0.8, 1.2)
    deltas_mm: tuple[float, float, float] = (2.0, 2.0, 0.5)
    repeats: int = 2
    base_mm: tuple[float, float, float] = (420.0, -135.0, 210.0)
    k_x: tuple[float, float, float] = (0.15, 0.10, 0.004)
    k_y: tuple[float, float, float] = (0.30, 0.35, 0.0)
    k_z: tuple[float, float, float] = (1.20, 0.50, 0.03)
    preload: tuple[float, float, float] = (0.30, 3.50, 0.01)
    side_force_N: tuple[float, float] = (0.08, -0.15)
    pause_s: tuple[float, float] = (1.2, 2.0)
    move_speed_mm_s: float = 10.0
    overshoot: float = 0.04
    lag_s: float = 0.03
    ft_rate_hz: float = 125.0
    tcp_rate_hz: float = 125.0
    pressure_rate_hz: float = 20.0
    ft_noise_N: float = 0.02
    ft_drift_N: float = 0.05
    tcp_noise_mm: float = 0.002
    pressure_noise_bar: float = 0.003
    tcp_clock_offset_s: float = 5234.5
    seed: int = 1

    def k(self, axis: str, pressure_bar: float, offset_mm: float) -> float:
        """True stiffness along ``axis`` (N/mm)."""
        c0, cp, co = getattr(self, f"k_{axis}")
        return c0 + cp * pressure_bar + co * offset_mm

    def preload_N(self, pressure_bar: float, offset_mm: float) -> float:
        """True preload |f_y| at the base (N)."""
        c0, cp, co = self.preload
        return c0 + cp * pressure_bar + co * offset_mm


@dataclass(frozen=True)
class FrictionRunSpec:
    """One parameter set of the friction session (repeated ``repeats`` times).

    Attributes
    ----------
    pressure_bar, contact_area_cm2, offset_axis, offset_mm, surface
        The run metadata (written to the run table, pressure to the valve log).
    mu : float
        Friction coefficient (sliding f_t/f_n).
    k_y_N_per_mm : float
        Stick-phase stiffness.
    normal_N : float
        Normal force f_n.
    repeats : int
    slides : bool
        False: the run never slides (f_t = k_y d throughout; a bad input).
    """

    pressure_bar: float
    contact_area_cm2: float = 4.2
    offset_axis: str = "x"
    offset_mm: float = 0.0
    surface: str = "ordinary"
    mu: float = 0.6
    k_y_N_per_mm: float = 0.45
    normal_N: float = 4.0
    repeats: int = 3
    slides: bool = True


_DEFAULT_FRICTION_RUNS = (
    FrictionRunSpec(pressure_bar=0.4, mu=0.60, k_y_N_per_mm=0.30, normal_N=2.5),
    FrictionRunSpec(pressure_bar=0.8, mu=0.62, k_y_N_per_mm=0.45, normal_N=4.0),
    FrictionRunSpec(pressure_bar=1.2, mu=0.58, k_y_N_per_mm=0.60, normal_N=5.5),
    FrictionRunSpec(pressure_bar=0.8, surface="high", mu=0.90, k_y_N_per_mm=0.45, normal_N=4.0),
    FrictionRunSpec(pressure_bar=0.8, offset_axis="z", offset_mm=10.0, mu=0.70, k_y_N_per_mm=0.40, normal_N=3.6),
)


@dataclass(frozen=True)
class FrictionSimSpec:
    """A generated friction session.

    Attributes
    ----------
    runs : tuple of FrictionRunSpec
        Parameter sets, in order; each is repeated.
    travel_mm, slide_speed_mm_s : float
        The slide (+y), mm and mm/s (paper: 30 mm at 2 mm/s).
    return_speed_mm_s : float
        Speed of the move back (finger lifted), mm/s.
    lift_mm : float
        The finger is moved off the object along -x between runs, mm.
    linear_fraction : float
        f_t = k_y d up to this fraction of μ f_n, then a smooth (tanh) bend.
    ripple : float
        Stick-slip sawtooth amplitude, fraction of μ f_n (zero mean).
    ripple_period_mm : float
    normal_angle_deg : float
        f_n splits into f_x = -f_n cos φ and f_z = f_n sin φ.
    jitter : float
        Relative run-to-run variation of μ, k_y and f_n (the truth records
        each run's values).
    ft_rate_hz, tcp_rate_hz, pressure_rate_hz, ft_noise_N, ft_drift_N,
    tcp_noise_mm, pressure_noise_bar, tcp_clock_offset_s, seed
        As in :class:`StiffnessSimSpec`.
    """

    runs: tuple[FrictionRunSpec, ...] = _DEFAULT_FRICTION_RUNS
    travel_mm: float = 30.0
    slide_speed_mm_s: float = 2.0
    return_speed_mm_s: float = 10.0
    lift_mm: float = 5.0
    linear_fraction: float = 0.7
    ripple: float = 0.02
    ripple_period_mm: float = 1.5
    normal_angle_deg: float = 20.0
    jitter: float = 0.02
    base_mm: tuple[float, float, float] = (380.0, -160.0, 240.0)
    ft_rate_hz: float = 125.0
    tcp_rate_hz: float = 125.0
    pressure_rate_hz: float = 20.0
    ft_noise_N: float = 0.02
    ft_drift_N: float = 0.03
    tcp_noise_mm: float = 0.002
    pressure_noise_bar: float = 0.003
    tcp_clock_offset_s: float = 5234.5
    seed: int = 2


@dataclass(frozen=True)
class SimLogs:
    """The files of a generated session, ready for the analysis.

    Attributes
    ----------
    folder : Path
    ft : FtLogSpec
    tcp : TcpLogSpec
        With ``time_offset_s`` = minus the spec's ``tcp_clock_offset_s``.
    pressure : PressureLogSpec
    runs : Path or None
        The friction run table (``runs.csv``); None for stiffness.
    truth : dict
        Also written to ``truth.json``.
    """

    folder: Path
    ft: FtLogSpec
    tcp: TcpLogSpec
    pressure: PressureLogSpec
    runs: Path | None
    truth: dict = field(repr=False)


# --------------------------------------------------------------------------- #
# the motion timeline on a fine grid


class _Timeline:
    """Robot position, pressure and tags sampled every _DT seconds."""

    def __init__(self, pos, tags: dict[str, float]) -> None:
        self.pos = [np.asarray(pos, dtype=np.float64)[None, :]]
        self.p = [np.zeros(1)]
        self.tags = {k: [np.array([v], dtype=np.float64)] for k, v in tags.items()}
        self._last_pos = np.asarray(pos, dtype=np.float64)
        self._last_p = 0.0
        self._last_tags = dict(tags)

    @property
    def t_now(self) -> float:
        return (sum(len(a) for a in self.p) - 1) * _DT

    def _append(self, pos: np.ndarray, p: np.ndarray, tags: dict[str, np.ndarray] | None = None) -> None:
        n = len(p)
        self.pos.append(pos)
        self.p.append(p)
        tags = tags or {}
        for k in self.tags:
            self.tags[k].append(tags.get(k, np.full(n, self._last_tags[k])))
            self._last_tags[k] = float(self.tags[k][-1][-1])
        self._last_pos = pos[-1].copy()
        self._last_p = float(p[-1])

    def _ramp(self, n: int, a: float, b: float) -> np.ndarray:
        return a + (b - a) * np.arange(1, n + 1) / n

    def hold(self, dur: float, *, pressure: float | None = None, **tag_to: float) -> None:
        """Stand still for ``dur`` s; ramp the pressure / tags linearly to the given values."""
        n = max(1, int(round(dur / _DT)))
        p = self._ramp(n, self._last_p, self._last_p if pressure is None else pressure)
        tags = {k: self._ramp(n, self._last_tags[k], v) for k, v in tag_to.items()}
        self._append(np.repeat(self._last_pos[None, :], n, axis=0), p, tags)

    def move(self, delta, *, speed: float, overshoot: float = 0.0, tail_s: float = 0.0, **tag_to: float) -> None:
        """Minimum-jerk move by ``delta`` (mm) at peak ``speed``; damped overshoot over ``tail_s``."""
        delta = np.asarray(delta, dtype=np.float64)
        dist = float(np.linalg.norm(delta))
        T = max(0.25, 1.875 * dist / speed)
        n = max(2, int(round(T / _DT)))
        s = np.arange(1, n + 1) / n
        prof = 10 * s**3 - 15 * s**4 + 6 * s**5
        pos = self._last_pos + prof[:, None] * delta
        p = np.full(n, self._last_p)
        tags = {k: self._ramp(n, self._last_tags[k], v) for k, v in tag_to.items()}
        if tail_s > 0:
            m = int(round(tail_s / _DT))
            tau = np.arange(1, m + 1) * _DT
            osc = overshoot * np.exp(-tau / 0.08) * np.sin(2 * np.pi * 5.0 * tau)
            tail = pos[-1] + osc[:, None] * delta
            pos = np.vstack([pos, tail])
            p = np.concatenate([p, np.full(m, self._last_p)])
            tags = {k: np.concatenate([v, np.full(m, v[-1])]) for k, v in tags.items()}
        self._append(pos, p, tags)

    def linear(self, delta, *, speed: float, accel_s: float = 0.2, **tag_to: float) -> None:
        """Constant-speed move by ``delta`` with linear speed ramps of ``accel_s``."""
        delta = np.asarray(delta, dtype=np.float64)
        dist = float(np.linalg.norm(delta))
        T = dist / speed + accel_s
        n = max(2, int(round(T / _DT)))
        tt = np.arange(1, n + 1) * _DT
        # trapezoidal speed: ramps of accel_s at both ends; distance = speed * (T - accel_s)
        v = np.minimum.reduce([np.ones(n), tt / accel_s, (T - tt) / accel_s])
        v = np.clip(v, 0, 1)
        s = np.cumsum(v) * _DT
        s = s / s[-1]
        pos = self._last_pos + s[:, None] * delta
        tags = {k: self._ramp(n, self._last_tags[k], v_) for k, v_ in tag_to.items()}
        self._append(pos, np.full(n, self._last_p), tags)

    def arrays(self):
        pos = np.vstack(self.pos)
        p = np.concatenate(self.p)
        t = np.arange(len(p)) * _DT
        tags = {k: np.concatenate(v) for k, v in self.tags.items()}
        return t, pos, p, tags


def _sample_times(rng, t_end: float, rate: float, start: float, jitter: float) -> np.ndarray:
    n = int((t_end - start) * rate)
    t = start + np.arange(n) / rate
    if jitter:
        t = t + rng.uniform(-jitter, jitter, n) / rate
    return t


def _interp(t_new, t, values):
    values = np.asarray(values)
    if values.ndim == 1:
        return np.interp(t_new, t, values)
    return np.column_stack([np.interp(t_new, t, values[:, i]) for i in range(values.shape[1])])


def _drift(rng, t: np.ndarray, amp: float, total: float) -> np.ndarray:
    ph = rng.uniform(0, 2 * np.pi)
    return amp * (0.6 * np.sin(2 * np.pi * t / (1.3 * total) + ph) + 0.4 * t / total)


def _write_logs(folder: Path, rng, *, t, pos, p, forces, spec, t_end: float) -> tuple[FtLogSpec, TcpLogSpec, PressureLogSpec]:
    """Sample the fine-grid state at each device's rate and write the three files."""
    folder.mkdir(parents=True, exist_ok=True)
    # F/T
    ft_t = _sample_times(rng, t_end, spec.ft_rate_hz, 0.004, 0.05)
    f = _interp(ft_t, t, forces)
    f = f + rng.normal(0, spec.ft_noise_N, f.shape)
    for i in range(3):
        f[:, i] += _drift(rng, ft_t, spec.ft_drift_N, t_end)
    torque = f[:, [1, 2, 0]] * np.array([0.012, -0.008, 0.004]) + rng.normal(0, 0.0005, f.shape)
    ft_df = pd.DataFrame({"Time [s]": ft_t, "Fx [N]": f[:, 0], "Fy [N]": f[:, 1], "Fz [N]": f[:, 2],
                          "Tx [Nm]": torque[:, 0], "Ty [Nm]": torque[:, 1], "Tz [Nm]": torque[:, 2]})
    ft_path = folder / "ft.tsv"
    with atomic_open(ft_path, "w", newline="") as fh:
        fh.write("ME-Messsysteme MP11 export\tGSV-8 v2.3\n")
        fh.write("Started\t2026-03-04 10:15:02\tRate 125 Hz\n")
        ft_df.to_csv(fh, sep="\t", index=False, float_format="%.5f", lineterminator="\n")
    # TCP (RTDE): metres, robot clock
    tcp_t = _sample_times(rng, t_end, spec.tcp_rate_hz, 0.0, 0.0)
    xyz = _interp(tcp_t, t, pos) + rng.normal(0, spec.tcp_noise_mm, (len(tcp_t), 3))
    rot = np.array([2.2214, -2.2214, 0.0]) + rng.normal(0, 2e-5, (len(tcp_t), 3))
    tcp_df = pd.DataFrame({"timestamp": [f"{v:.3f}" for v in tcp_t + spec.tcp_clock_offset_s]})
    for i in range(3):
        tcp_df[f"actual_TCP_pose_{i}"] = xyz[:, i] / 1000.0
    for i in range(3):
        tcp_df[f"actual_TCP_pose_{i + 3}"] = rot[:, i]
    tcp_path = folder / "rtde.csv"
    with atomic_open(tcp_path, "w", newline="") as fh:
        tcp_df.to_csv(fh, sep=" ", index=False, float_format="%.7f", lineterminator="\n")
    # valves
    pr_t = _sample_times(rng, t_end, spec.pressure_rate_hz, 0.02, 0.0)
    pr = _interp(pr_t, t, p) + rng.normal(0, spec.pressure_noise_bar, len(pr_t))
    pr_df = pd.DataFrame({"Zeit [s]": pr_t, "Druck [bar]": pr})
    pr_path = folder / "valves.csv"
    with atomic_open(pr_path, "w", newline="") as fh:
        fh.write("# Festo VEAB-L-26 controller log\n# channel 1\n")
        pr_df.to_csv(fh, sep=";", decimal=",", index=False, float_format="%.4f", lineterminator="\n")
    return (
        FtLogSpec(ft_path, time="Time [s]", fmt=FT_FORMAT),
        TcpLogSpec(tcp_path, time_offset_s=-float(spec.tcp_clock_offset_s)),
        PressureLogSpec(pr_path, time="Zeit [s]", value="Druck [bar]", fmt=PRESSURE_FORMAT),
    )


def _write_truth(folder: Path, truth: dict) -> None:
    with atomic_open(folder / "truth.json", "w") as fh:
        json.dump(truth, fh, indent=1)
        fh.write("\n")


# --------------------------------------------------------------------------- #
# stiffness


def simulate_stiffness_logs(folder: str | Path, spec: StiffnessSimSpec = StiffnessSimSpec()) -> SimLogs:
    """Write a generated stiffness session (three logs + ``truth.json``) to ``folder``.

    Returns
    -------
    SimLogs
        ``truth`` holds ``offset_axis``, ``offsets_mm``, ``pressures_bar``,
        ``deltas_mm``, ``tcp_time_offset_s``, ``base_mm`` and ``rows``: one
        dict per (offset, pressure) with ``offset_mm, pressure_bar,
        preload_N, k_x_N_per_mm, k_y_N_per_mm, k_z_N_per_mm, n_x, n_y, n_z``.
    """
    folder = Path(folder)
    rng = np.random.default_rng(spec.seed)
    ax = AXES.index(spec.offset_axis)
    base0 = np.asarray(spec.base_mm, dtype=np.float64)

    def base_of(o: float) -> np.ndarray:
        b = base0.copy()
        b[ax] += o
        return b

    tl = _Timeline(base_of(spec.offsets_mm[0]), {"offset": spec.offsets_mm[0]})

    def pause() -> float:
        return float(rng.uniform(*spec.pause_s))

    tail = 0.6
    tl.hold(2.0)
    for j, o in enumerate(spec.offsets_mm):
        if j:
            tl.move(base_of(o) - tl._last_pos, speed=spec.move_speed_mm_s, overshoot=spec.overshoot,
                    tail_s=tail)
            tl.hold(pause())
            tl._last_tags["offset"] = o  # the finger is off the object at 0 bar: no force jump
        for P in spec.pressures_bar:
            tl.hold(1.0, pressure=P)
            tl.hold(pause())
            for _ in range(spec.repeats):
                for a in range(3):
                    d = np.zeros(3)
                    d[a] = spec.deltas_mm[a]
                    for sgn in (1.0, -1.0):
                        tl.move(sgn * d, speed=spec.move_speed_mm_s, overshoot=spec.overshoot, tail_s=tail)
                        tl.hold(pause() - tail)
        tl.hold(1.0, pressure=0.0)
        tl.hold(pause())
    tl.hold(1.0)
    t, pos, p, tags = tl.arrays()
    t_end = float(t[-1])

    # the finger: a spring around the base of the current offset, scaled by contact
    off = tags["offset"]
    base = np.repeat(base0[None, :], len(t), axis=0)
    base[:, ax] += off
    alpha = _DT / (spec.lag_s + _DT)
    rel = pos - base
    lagged = np.empty_like(rel)
    for i in range(3):
        lagged[:, i] = lfilter([alpha], [1, alpha - 1], rel[:, i], zi=[rel[0, i] * (1 - alpha)])[0]
    contact = np.clip(p / 0.2, 0.0, 1.0)
    pre = spec.preload[0] + spec.preload[1] * p + spec.preload[2] * off
    K = np.column_stack([spec.k_x[0] + spec.k_x[1] * p + spec.k_x[2] * off,
                         spec.k_y[0] + spec.k_y[1] * p + spec.k_y[2] * off,
                         spec.k_z[0] + spec.k_z[1] * p + spec.k_z[2] * off])
    forces = np.column_stack([np.full(len(t), spec.side_force_N[0]), -pre, np.full(len(t), spec.side_force_N[1])])
    forces = contact[:, None] * (forces + K * lagged)

    ft, tcp, pr = _write_logs(folder, rng, t=t, pos=pos, p=p, forces=forces, spec=spec, t_end=t_end)
    rows = []
    for o in spec.offsets_mm:
        for P in spec.pressures_bar:
            row = {"offset_mm": float(o), "pressure_bar": float(P), "preload_N": spec.preload_N(P, o)}
            for a in AXES:
                row[f"k_{a}_N_per_mm"] = spec.k(a, P, o)
            for a in AXES:
                row[f"n_{a}"] = 2 * spec.repeats
            rows.append(row)
    truth = {
        "kind": "stiffness",
        "offset_axis": spec.offset_axis,
        "offsets_mm": [float(o) for o in spec.offsets_mm],
        "pressures_bar": [float(P) for P in spec.pressures_bar],
        "deltas_mm": [float(d) for d in spec.deltas_mm],
        "base_mm": [float(b) for b in spec.base_mm],
        "tcp_time_offset_s": -float(spec.tcp_clock_offset_s),
        "duration_s": t_end,
        "rows": rows,
        "files": {"ft": ft.path.name, "tcp": tcp.path.name, "pressure": pr.path.name},
    }
    _write_truth(folder, truth)
    return SimLogs(folder=folder, ft=ft, tcp=tcp, pressure=pr, runs=None, truth=truth)


# --------------------------------------------------------------------------- #
# friction


def _friction_force(d: np.ndarray, F: np.ndarray, k: float, alpha: float, ripple: float, period: float,
                    slides: bool) -> np.ndarray:
    """f_t over robot displacement d (mm) for a slide limit F = μ f_n (N)."""
    if not slides:
        return k * d
    s = k * d / F
    g = np.where(s <= alpha, s, alpha + (1 - alpha) * np.tanh((s - alpha) / (1 - alpha)))
    saw = 2.0 * np.mod(d / period, 1.0) - 1.0  # slow rise, sudden slip; zero mean
    on = np.clip((s - 1.0) / 0.5, 0.0, 1.0)  # ripple only once sliding
    return F * (g + ripple * on * saw)


def simulate_friction_logs(folder: str | Path, spec: FrictionSimSpec = FrictionSimSpec()) -> SimLogs:
    """Write a generated friction session (three logs, ``runs.csv``, ``truth.json``).

    The run table ``runs.csv`` (comma separated) has ``run, contact_area_cm2,
    offset_axis, offset_mm, surface`` (no pressure: it comes from the valve
    log).

    Returns
    -------
    SimLogs
        ``truth["runs"]``: one dict per run (1-based ``run``) with the
        metadata and the run's true ``mu``, ``k_y_N_per_mm``, ``normal_N``,
        ``slides``; ``truth["sets"]``: one per parameter set with the nominal
        values and the mean of its runs' true μ and k_y.
    """
    folder = Path(folder)
    rng = np.random.default_rng(spec.seed)
    base = np.asarray(spec.base_mm, dtype=np.float64)
    lifted = base - np.array([spec.lift_mm, 0.0, 0.0])
    tl = _Timeline(lifted, {"contact": 0.0, "run": 0.0})
    truth_runs = []
    run = 0
    tl.hold(2.0)
    for si, rs in enumerate(spec.runs):
        tl.hold(1.0, pressure=rs.pressure_bar)
        tl.hold(1.0)
        for _ in range(rs.repeats):
            run += 1
            j = 1.0 + spec.jitter * rng.uniform(-1, 1, 3)
            truth_runs.append({
                "run": run, "set": si, "pressure_bar": rs.pressure_bar, "contact_area_cm2": rs.contact_area_cm2,
                "offset_axis": rs.offset_axis, "offset_mm": rs.offset_mm, "surface": rs.surface,
                "mu": rs.mu * j[0], "k_y_N_per_mm": rs.k_y_N_per_mm * j[1], "normal_N": rs.normal_N * j[2],
                "slides": rs.slides,
            })
            tl._last_tags["run"] = run
            tl.move([spec.lift_mm, 0, 0], speed=10.0, contact=1.0)
            tl.hold(1.0)
            tl.linear([0, spec.travel_mm, 0], speed=spec.slide_speed_mm_s)
            tl.hold(0.5)
            tl.move([-spec.lift_mm, 0, 0], speed=10.0, contact=0.0)
            tl._last_tags["run"] = 0
            tl.move([0, -spec.travel_mm, 0], speed=spec.return_speed_mm_s)
            tl.hold(0.8)
    tl.hold(1.0, pressure=0.0)
    tl.hold(1.0)
    t, pos, p, tags = tl.arrays()
    t_end = float(t[-1])

    contact = tags["contact"]
    runno = np.round(tags["run"]).astype(int)
    ft_t = np.zeros(len(t))
    fn = np.zeros(len(t))
    for tr in truth_runs:
        idx = np.nonzero(runno == tr["run"])[0]
        y0 = pos[idx[0], 1]
        d = np.clip(pos[idx, 1] - y0, 0.0, None)
        n_d = tr["normal_N"] * (1.0 + 0.02 * np.sin(2 * np.pi * d / 25.0))
        F = tr["mu"] * n_d
        ft_t[idx] = _friction_force(d, F, tr["k_y_N_per_mm"], spec.linear_fraction, spec.ripple,
                                    spec.ripple_period_mm, tr["slides"])
        fn[idx] = n_d
    ft_t *= contact
    fn *= contact
    phi = math.radians(spec.normal_angle_deg)
    forces = np.column_stack([-fn * math.cos(phi), ft_t, fn * math.sin(phi)])

    ft, tcp, pr = _write_logs(folder, rng, t=t, pos=pos, p=p, forces=forces, spec=spec, t_end=t_end)
    table = pd.DataFrame([{k: r[k] for k in ("run", "contact_area_cm2", "offset_axis", "offset_mm", "surface")}
                          for r in truth_runs])
    runs_path = folder / "runs.csv"
    with atomic_open(runs_path, "w", newline="") as fh:
        table.to_csv(fh, index=False, lineterminator="\n")
    sets = []
    for si, rs in enumerate(spec.runs):
        mine = [r for r in truth_runs if r["set"] == si]
        d = asdict(rs)
        d["mu_runs_mean"] = float(np.mean([r["mu"] for r in mine]))
        d["k_y_runs_mean"] = float(np.mean([r["k_y_N_per_mm"] for r in mine]))
        d["runs"] = [r["run"] for r in mine]
        sets.append(d)
    truth = {
        "kind": "friction",
        "travel_mm": spec.travel_mm,
        "slide_speed_mm_s": spec.slide_speed_mm_s,
        "tcp_time_offset_s": -float(spec.tcp_clock_offset_s),
        "duration_s": t_end,
        "runs": truth_runs,
        "sets": sets,
        "files": {"ft": ft.path.name, "tcp": tcp.path.name, "pressure": pr.path.name, "runs": runs_path.name},
    }
    _write_truth(folder, truth)
    return SimLogs(folder=folder, ft=ft, tcp=tcp, pressure=pr, runs=runs_path, truth=truth)
