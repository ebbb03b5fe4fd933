"""Generated experiments with known truth: video, valve log, F/T log, manifest.

The physics is the paper's model (:mod:`rotrack.model`) with a small grip
asymmetry (a constant bias torque): the valve pressure rises in a staircase,
the preload follows it linearly (a finger calibration ``f_p = a P + b``),
the object's angle is integrated with :func:`rotrack.model.simulate` until
the Coulomb limit is reached (slip), after which the object spins and flies
out of the frame.  The scene is drawn by :mod:`tracker.artificial`; the
logs are written in the messy forms real labs produce (semicolon and
decimal comma with comment rows for the valves, unit-suffixed channel names
for the F/T sensor) on a log clock whose zero is not the video's.

Time bases (docs/conventions.md): the logs' clock ``log_time_s`` starts at
0; video frame 0 is at ``log_time_s = video_start_s``.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from rotrack import model as mdl
from rotrack.fileio import atomic_open
from rotrack.tracker import artificial as A

__all__ = ["ExperimentSpec", "SimTruth", "simulate_experiment", "SAMPLE_SPEC"]


@dataclass(frozen=True)
class ExperimentSpec:
    """Everything a generated experiment depends on.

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
        What the camera sees.
    drift_px_per_bar : float
        The object is pushed down on screen by this many px per bar.
    flight_speed_px_per_s, flight_direction_deg, flight_spin_deg_per_s : float
        The flip-out (see :func:`tracker.artificial.flyout`); the spin takes
        the sign of the rotation.
    ft_rate_hz, pressure_rate_hz : float
        Log sample rates.
    ft_noise_N, pressure_noise_bar : float
        Log noise (Gaussian σ).
    crf : int
        H.264 quality of the video.
    seed : int
    log_epoch : datetime or None
        None: the logs' time columns are seconds from 0.  A datetime: they
        are ISO-8601 timestamps ``log_epoch + t`` (UTC), the video carries
        ``creation_time = log_epoch + video_start_s`` and the manifest says
        ``video_start = "metadata"``.  MP4 keeps whole seconds only, so pick
        an epoch that makes ``log_epoch + video_start_s`` a whole second for
        an exact sync.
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

    def __post_init__(self) -> None:
        if len(self.pressures_bar) < 1:
            raise ValueError("pressures_bar: got an empty staircase, expected at least one level")
        for name in ("plateau_s", "fps", "ft_rate_hz", "pressure_rate_hz", "preload_per_bar"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: got {getattr(self, name)!r}, expected > 0")
        if not 0 <= self.ramp_s < self.plateau_s:
            raise ValueError(f"ramp_s: got {self.ramp_s!r}, expected 0 <= ramp_s < plateau_s")
        if not 0 <= self.vfr_jitter < 0.5:
            raise ValueError(f"vfr_jitter: got {self.vfr_jitter!r}, expected 0 <= vfr_jitter < 0.5")
        if self.video_start_s < 0:
            raise ValueError(f"video_start_s: got {self.video_start_s!r}, expected >= 0 (the log clock starts first)")

    @property
    def fingers(self) -> mdl.FingerParams:
        return mdl.FingerParams(self.k_n, self.k_t, self.mu, self.radius_mm)


#: The bundled sample (videos/sample): 720p, red fingers, a phone-like variable
#: frame rate, slips and flies out at the last pressure step.
SAMPLE_SPEC = ExperimentSpec(name="sample", vfr_jitter=0.05, seed=20261212)


@dataclass(frozen=True)
class SimTruth:
    """What really happened in a generated experiment (also written as truth.json).

    Frame numbers are video frames; ``*_log_s`` are on the log clock.
    Angles are relative to video frame 0, as the tracker reports them
    (``theta0_deg`` is the simulated angle on frame 0; the model's θ_r in
    ``model_rest_deg`` is absolute).
    ``onset_frame``: first frame from which |θ| ≥ 5° holds to the end of
    the held phase.  ``flipout_frame``: last frame with log time ≤ the slip
    time (None if no slip).  ``plateaus``: per staircase level before the
    slip, its log-clock span (after the valve ramp), pressure, preload, the
    simulated θ at its end, the median of the simulated θ over its last half
    (``theta_settled_deg``, what a camera sees settled) and the symmetric
    model's θ_r.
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

    def to_json(self) -> dict:
        return {k: v for k, v in asdict(self).items() if k != "theta"}


def _staircase(spec: ExperimentSpec, t: np.ndarray) -> np.ndarray:
    levels = np.asarray(spec.pressures_bar, float)
    starts = spec.plateau_s * np.arange(len(levels))
    p = np.full_like(t, levels[0])
    for k in range(1, len(levels)):
        if spec.ramp_s > 0:
            frac = np.clip((t - starts[k]) / spec.ramp_s, 0.0, 1.0)
        else:
            frac = (t >= starts[k]).astype(float)
        p = p + frac * (levels[k] - levels[k - 1])
    return p


def simulate_experiment(folder: str | Path, spec: ExperimentSpec = ExperimentSpec()) -> SimTruth:
    """Write a complete generated experiment into ``folder``.

    Files: ``video.mp4`` (H.264), ``pressure.csv``, ``ft.csv``,
    ``experiment.toml`` (with the true ``video_start`` and the model
    constants) and ``truth.json``.  Formats: docs/simulate.md.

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

    # --- physics on the log clock
    grid = np.arange(0.0, t_end + 1e-9, 0.002)
    pres = _staircase(spec, grid)
    fp = spec.preload_offset_N + spec.preload_per_bar * pres
    sim = mdl.simulate(
        p,
        (grid, fp),
        t_end_s=t_end,
        theta0_deg=0.0,
        dyn=mdl.Dynamics(spec.inertia_kg_mm2, spec.damping_ratio),
        bias_torque_N_mm=spec.bias_torque_N_mm,
        max_step_s=0.002,
        sample_step_s=0.002,
    )
    slip = sim.attrs["slip_time_s"]
    slip = None if math.isnan(slip) else float(slip)

    # --- video frame times (log clock)
    v_end = (slip + spec.after_slip_s) if slip is not None else t_end
    n_nom = int(math.floor((v_end - spec.video_start_s) * spec.fps)) + 1
    if spec.vfr_jitter > 0:
        dt = (1 + rng.uniform(-spec.vfr_jitter, spec.vfr_jitter, n_nom - 1)) / spec.fps
        times = np.concatenate([[0.0], np.cumsum(dt)])
        times = np.round(times * 90000) / 90000
    else:
        times = np.arange(n_nom) / spec.fps
    t_log = spec.video_start_s + times
    times, t_log = times[t_log <= v_end], t_log[t_log <= v_end]
    n = len(times)
    theta = np.interp(t_log, sim["time_s"], sim["theta_deg"])
    held = np.ones(n, bool)
    scene = spec.scene
    c0 = np.array([scene.width / 2, scene.height / 2])
    centre = c0 + np.column_stack([np.zeros(n), spec.drift_px_per_bar * np.interp(t_log, grid, pres)])
    k_f = None
    if slip is not None:
        k_f = int(np.searchsorted(t_log, slip, side="right") - 1)
        held[k_f + 1 :] = False
        theta, centre = A.flyout(
            theta,
            centre,
            start_frame=k_f,
            times_s=times,
            speed_px_per_s=spec.flight_speed_px_per_s,
            direction_deg=spec.flight_direction_deg,
            spin_deg_per_s=sign * abs(spec.flight_spin_deg_per_s),
        )
    created = None if spec.log_epoch is None else _utc(spec.log_epoch) + _dt.timedelta(seconds=spec.video_start_s)
    A.render_video(folder / "video.mp4", theta, spec=scene, times_s=times, centre_xy=centre, crf=spec.crf,
                   seed=spec.seed, release_frame=k_f, creation_time=created)

    # --- logs
    t_pl = np.arange(0.0, t_end, 1.0 / spec.pressure_rate_hz)
    p_meas = _staircase(spec, t_pl) + rng.normal(0, spec.pressure_noise_bar, t_pl.size)
    _write_pressure(folder / "pressure.csv", t_pl, p_meas, spec.log_epoch)
    t_ft = np.arange(0.0, t_end, 1.0 / spec.ft_rate_hz) + 0.0031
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
    ft = {
        "fx": f_t + noise[0],
        "fy": -f_n + noise[1],
        "fz": 0.05 + noise[2],
        "tx": 1e-3 * (-f_n * 12.0) + 1e-3 * noise[3],
        "ty": 1e-3 * noise[4],
        "tz": 1e-3 * f_t * spec.radius_mm + 1e-3 * noise[5],
    }
    _write_ft(folder / "ft.csv", t_ft, ft, spec.log_epoch)

    # --- truth, with angles as the tracker reports them: relative to frame 0
    theta0 = float(theta[0])
    rel = theta - theta0
    on_thr = 5.0
    big = np.abs(rel) >= on_thr
    onset = None
    last_held = n - 1 if k_f is None else k_f
    for k in range(last_held + 1):
        if big[k] and big[k : last_held + 1].all():
            onset = k
            break
    plateaus = []
    for k, level in enumerate(spec.pressures_bar):
        a, b = k * spec.plateau_s + spec.ramp_s, (k + 1) * spec.plateau_s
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
        })

    def fp_at(tl: float) -> float:
        return float(spec.preload_offset_N + spec.preload_per_bar * np.interp(tl, grid, pres))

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
                            "theta_abs_deg": theta, "held": held}),
    )
    _write_manifest(folder / "experiment.toml", spec)
    with atomic_open(folder / "truth.json", "w") as fh:
        json.dump(truth.to_json(), fh, indent=2)
        fh.write("\n")
    return truth


def _utc(t: _dt.datetime) -> _dt.datetime:
    return t if t.tzinfo else t.replace(tzinfo=_dt.timezone.utc)


def _iso(epoch: _dt.datetime | None, t: np.ndarray) -> list[str] | np.ndarray:
    """Seconds, or ISO-8601 UTC timestamps ``epoch + t`` to the millisecond."""
    if epoch is None:
        return t
    e = _utc(epoch)
    return [(e + _dt.timedelta(seconds=float(x))).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] for x in t]


def _write_pressure(path: Path, t: np.ndarray, p: np.ndarray, epoch: _dt.datetime | None = None) -> None:
    """Valve log as a lab PC writes it: two comment rows, ';' and decimal comma."""
    stamps = _iso(epoch, t)
    with atomic_open(path, "w", newline="") as fh:
        fh.write("# valve controller export (generated by rotrack)\n")
        fh.write("# channel 1: finger pressure\n")
        fh.write("t;pressure_bar\n")
        for ti, pi in zip(stamps, p):
            tt = ti if isinstance(ti, str) else f"{ti:.3f}".replace(".", ",")
            fh.write(f"{tt};{pi:.4f}\n".replace(".", ",") if not isinstance(ti, str) else f"{tt};" + f"{pi:.4f}".replace(".", ",") + "\n")


def _write_ft(path: Path, t: np.ndarray, ch: dict, epoch: _dt.datetime | None = None) -> None:
    """F/T log: comma separated, unit-suffixed channel names."""
    df = pd.DataFrame({
        "time": _iso(epoch, t),
        "Fx [N]": ch["fx"], "Fy [N]": ch["fy"], "Fz [N]": ch["fz"],
        "Tx [Nm]": ch["tx"], "Ty [Nm]": ch["ty"], "Tz [Nm]": ch["tz"],
    })
    with atomic_open(path, "w", newline="") as fh:
        df.to_csv(fh, index=False, float_format="%.5f")


def _write_manifest(path: Path, spec: ExperimentSpec) -> None:
    iso = "" if spec.log_epoch is None else '\ntime_format = "iso"'
    start = spec.video_start_s if spec.log_epoch is None else '"metadata"'
    text = f"""# generated by rotrack (analysis.simulate); see truth.json for what really happened
name = "{spec.name}"
video = "video.mp4"

[markers]
colour = "red"

[object]
radius_mm = {spec.radius_mm}

[pressure]
path = "pressure.csv"
time = "t"
value = "pressure_bar"
sep = ";"
decimal = ","
skip_rows = 2{iso}

[force]
path = "ft.csv"
time = "time"
normal = "fy"{iso}

[sync]
video_start = {start}

[model]
k_n = {spec.k_n}
k_t = {spec.k_t}
mu = {spec.mu}
"""
    with atomic_open(path, "w") as fh:
        fh.write(text)
