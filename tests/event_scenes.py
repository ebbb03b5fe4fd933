"""Simulated tracked runs with known truth, shared by the events, sync, figure and conventions tests.

:func:`simulate_tracked_run` runs the paper's model (:func:`rotrack.model.simulate`)
under a pressure staircase and turns it into what the lab records -- a 30 fps
tracker table with noise and marker positions, a 50 Hz pressure log and a
125 Hz F/T log on a log clock shifted by a known ``video_start`` -- and
returns the truth alongside.  (Not :func:`rotrack.analysis.simulate.simulate_experiment`,
which renders a whole experiment folder.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from rotrack.analysis.sync import build_synced
from rotrack.model import Dynamics, FingerParams, instability_preload, rest_angle_deg, simulate

#: k_n r = 15 N, k_t r = 4.8 N (instability), slip preload 5.877 N.
FINGERS = FingerParams(k_n_N_per_mm=0.5, k_t_N_per_mm=0.16, mu=0.5, radius_mm=30.0)
#: Preload per bar of pressure, N/bar (preload = N_PER_BAR * pressure).
N_PER_BAR = 2.0
MARKER_OFFSETS_PX = (0.0, 50.0, 92.0)
CENTRE_PX = (640.0, 360.0)
STATUSES = ("tracked", "interpolated", "lost")

#: The default staircase: 3, 4 N (stable), 5.1, 5.4, 5.7 N (rest angles 13.9, 19.7, 24.2 deg), 6 N (slips).
SLIP_LEVELS = (1.5, 2.0, 2.55, 2.7, 2.85, 3.0)
SLIP_DURATIONS = (2.5, 3.0, 4.0, 3.5, 3.0, 3.0)
HOLD_LEVELS = (1.5, 2.0, 2.55, 2.7, 2.85)          # rotates, never slips
HOLD_DURATIONS = (2.5, 3.0, 4.0, 3.5, 3.0)
LOW_LEVELS = (0.8, 1.5, 2.0, 2.3)                  # never reaches k_t r: no onset
LOW_DURATIONS = (2.5, 3.0, 2.0, 3.5)


@dataclass
class Sim:
    """A simulated experiment: what the lab records, and the truth."""

    theta_df: pd.DataFrame
    pressure_log: pd.DataFrame
    ft_log: pd.DataFrame
    truth: dict = field(default_factory=dict)

    def synced(self, video_start_s: float | None = None, **kw) -> pd.DataFrame:
        vs = self.truth["video_start_s"] if video_start_s is None else video_start_s
        return build_synced(self.theta_df, video_start_s=vs, pressure_log=self.pressure_log, ft_log=self.ft_log, **kw)


def staircase(levels, durations, *, t_first_step_s: float, ramp_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Knots ``(t_s, pressure_bar)`` of a staircase: 0 bar, then a linear ramp and a plateau per level."""
    t, p = [0.0, t_first_step_s], [0.0, 0.0]
    for lev, dur in zip(levels, durations):
        t += [t[-1] + ramp_s, t[-1] + ramp_s + dur]
        p += [lev, lev]
    return np.array(t), np.array(p)


def simulate_tracked_run(
    levels_bar=SLIP_LEVELS,
    durations_s=SLIP_DURATIONS,
    *,
    video_start_s: float = 3.37,
    t_first_step_s: float = 2.0,
    ramp_s: float = 0.2,
    sign: float = 1.0,
    seed: int = 0,
    fps: float = 30.0,
    frame_jitter_s: float = 0.0005,
    n_wild: int = 2,
    tail_s: float = 1.5,
    theta_noise_deg: float = 0.05,
    marker_noise_px: float = 0.1,
    force_noise_N: float = 0.02,
    pressure_noise_bar: float = 0.002,
    drop_tau_s: float = 0.006,
    spin_deg_per_s: float = 1500.0,
    speed_px_per_s: float = 3000.0,
    ft_rate_hz: float = 125.0,
    pressure_rate_hz: float = 50.0,
    theta0_deg: float = 0.3,
    dyn: Dynamics = Dynamics(),
) -> Sim:
    """Simulate one experiment (see the module docstring).

    The model runs on the log clock (log time 0 = start of the logs).  The
    fingers are :data:`FINGERS`, the preload is ``N_PER_BAR * pressure``.
    Below ``k_t r`` θ is exactly 0; the model is started with ``theta0_deg``
    (signed by ``sign``) when the preload first exceeds ``k_t r``.  After the
    slip event the object spins at ``spin_deg_per_s`` and flies off at
    ``speed_px_per_s``; the tracker still measures ``n_wild`` frames, then
    loses it for the remaining ``tail_s``.  The F/T normal force follows the
    preload and, from the slip on, decays as ``exp(-t / drop_tau_s)``.

    Truth (``Sim.truth``): ``video_start_s``, ``slip_time_s`` (log clock,
    NaN without slip), ``flip_frame`` (last frame with log time <= slip
    time, or None), ``flip_theta_deg`` (θ measured on it), ``slip_theta_deg``
    (the model's), ``onset_frame`` (first frame with noise-free
    ``|θ| >= 5°``, or None), ``plateaus`` (list of dicts ``start_s, end_s``
    (log clock, plateau at its level), ``pressure_bar``, ``preload_N``,
    ``rest_deg`` = ``rest_angle_deg(FINGERS, preload)``).
    """
    rng = np.random.default_rng(seed)
    tk, pk = staircase(levels_bar, durations_s, t_first_step_s=t_first_step_s, ramp_s=ramp_s)
    fk = N_PER_BAR * pk
    t_sched = float(tk[-1])
    t_log_end = t_sched + 1.0
    f_i = instability_preload(FINGERS)

    # theta on the log clock, from the model
    above = np.flatnonzero(fk > f_i)
    t_slip = math.nan
    slip_theta = math.nan
    if above.size:
        j = int(above[0])  # knot j is above, j-1 is not: f crosses f_i on the segment before
        t_u = tk[j - 1] + (f_i - fk[j - 1]) / (fk[j] - fk[j - 1]) * (tk[j] - tk[j - 1])
        sim = simulate(FINGERS, (tk - t_u, fk), t_end_s=t_log_end - t_u, theta0_deg=sign * theta0_deg, sample_step_s=0.001, dyn=dyn)
        ts = np.concatenate([[0.0, t_u], t_u + sim["time_s"].to_numpy()])
        ths = np.concatenate([[0.0, 0.0], sim["theta_deg"].to_numpy()])
        if math.isfinite(sim.attrs["slip_time_s"]):
            t_slip = t_u + sim.attrs["slip_time_s"]
            slip_theta = sim.attrs["slip_theta_deg"]
    else:
        ts, ths = np.array([0.0, t_log_end]), np.array([0.0, 0.0])

    # video frames
    t_video_end = (t_slip + tail_s if math.isfinite(t_slip) else t_sched) - video_start_s
    n = int(t_video_end * fps)
    tau = np.arange(n) / fps + rng.uniform(-frame_jitter_s, frame_jitter_s, n)
    tau[0] = 0.0
    lt = video_start_s + tau
    theta = np.interp(lt, ts, ths)
    cx = np.full(n, CENTRE_PX[0])
    cy = np.full(n, CENTRE_PX[1])
    status = np.array(["tracked"] * n, dtype=object)
    flip_frame = None
    if math.isfinite(t_slip):
        held = lt <= t_slip
        flip_frame = int(np.flatnonzero(held)[-1])
        after = ~held
        dt = lt[after] - t_slip
        theta[after] = slip_theta + sign * spin_deg_per_s * dt
        d = math.radians(-60.0)
        cx[after] += speed_px_per_s * dt * math.cos(d)
        cy[after] -= speed_px_per_s * dt * math.sin(d)
        status[flip_frame + 1 + n_wild:] = "lost"
    onset = np.flatnonzero(np.abs(theta[: (flip_frame + 1) if flip_frame is not None else n]) >= 5.0)
    theta_meas = theta + rng.normal(0.0, theta_noise_deg, n)
    theta_meas[0] = theta[0]
    lost = status == "lost"
    theta_meas[lost] = np.nan
    table = {
        "frame": np.arange(n, dtype=np.int64),
        "time_s": tau,
        "theta_deg": theta_meas,
        "status": pd.Categorical(status, categories=STATUSES),
        "dots_used": np.where(lost, 0, len(MARKER_OFFSETS_PX)).astype(np.int64),
        "residual_px": np.where(lost, np.nan, 0.1),
    }
    a = np.radians(90.0 + theta)
    for i, off in enumerate(MARKER_OFFSETS_PX):
        x = cx + off * np.cos(a) + rng.normal(0.0, marker_noise_px, n)
        y = cy - off * np.sin(a) + rng.normal(0.0, marker_noise_px, n)
        x[lost] = np.nan
        y[lost] = np.nan
        table[f"m{i}_x_px"] = x
        table[f"m{i}_y_px"] = y
    theta_df = pd.DataFrame(table)

    # logs on the log clock
    tf = np.arange(0.0031, t_log_end, 1.0 / ft_rate_hz)
    force = np.interp(tf, tk, fk)
    if math.isfinite(t_slip):
        f_slip = float(np.interp(t_slip, tk, fk))
        late = tf > t_slip
        force[late] = f_slip * np.exp(-(tf[late] - t_slip) / drop_tau_s)
    fy = -(force + rng.normal(0.0, force_noise_N, tf.size))
    ft_log = pd.DataFrame(
        {
            "log_time_s": tf,
            "fx_N": rng.normal(0.0, force_noise_N, tf.size),
            "fy_N": fy,
            "fz_N": rng.normal(0.0, force_noise_N, tf.size),
            "tx_Nm": rng.normal(0.0, 1e-3, tf.size),
            "ty_Nm": rng.normal(0.0, 1e-3, tf.size),
            "tz_Nm": rng.normal(0.0, 1e-3, tf.size),
            "normal_N": np.abs(fy),
        }
    )
    tp = np.arange(0.0077, t_log_end, 1.0 / pressure_rate_hz)
    pressure_log = pd.DataFrame(
        {"log_time_s": tp, "pressure_bar": np.interp(tp, tk, pk) + rng.normal(0.0, pressure_noise_bar, tp.size)}
    )

    plateaus = [
        {
            "start_s": float(tk[2 + 2 * i]),
            "end_s": float(tk[3 + 2 * i]),
            "pressure_bar": float(lev),
            "preload_N": N_PER_BAR * float(lev),
            "rest_deg": float(rest_angle_deg(FINGERS, N_PER_BAR * float(lev))),
        }
        for i, lev in enumerate(levels_bar)
    ]
    truth = {
        "video_start_s": float(video_start_s),
        "slip_time_s": float(t_slip),
        "flip_frame": flip_frame,
        "flip_theta_deg": None if flip_frame is None else float(theta_meas[flip_frame]),
        "slip_theta_deg": float(slip_theta),
        "onset_frame": int(onset[0]) if onset.size else None,
        "plateaus": plateaus,
        "frame_dt_s": 1.0 / fps,
    }
    return Sim(theta_df, pressure_log, ft_log, truth)


#: Irregular plateau durations (a regular staircase is ambiguous for the pressure correlation).
DURATIONS = (2.5, 3.0, 4.0, 3.5, 2.8, 3.3)

#: A fast final step (issue 9): from the 24 deg rest at 5.7 N the last step (8 N) turns the object
#: >= 2 deg/frame for >= 2 frames before it slips at ~34 deg (inertia 300 kg mm^2, 80 ms valve ramp).
FAST_LEVELS = SLIP_LEVELS[:-1] + (4.0,)
#: (seed, video_start_s, wild frames measured after the slip, turning direction)
FAST_SCENES = [(21, 2.11, 0, 1.0), (24, 1.37, 1, -1.0), (25, 0.83, 2, 1.0), (26, 5.2, 0, -1.0), (28, 3.3, 3, -1.0)]


def fast_scene(seed, vs, n_wild, sign) -> Sim:
    return simulate_tracked_run(FAST_LEVELS, DURATIONS, seed=seed, video_start_s=vs, n_wild=n_wild, sign=sign,
                               ramp_s=0.08, dyn=Dynamics(300.0, 1.0))
