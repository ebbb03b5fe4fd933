"""Tests of rotrack.model: closed forms by hand, against root finding, and against the dynamics."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from rotrack.model import (
    Dynamics,
    FingerParams,
    format_report,
    instability_preload,
    normal_force_N,
    predictions,
    rest_angle_deg,
    simulate,
    slip_angle_deg,
    slip_angle_roots_rad,
    slip_preload,
    transverse_force_N,
)
from rotrack.errors import InputError

# k_n = 0.5 N/mm, k_t = 0.16 N/mm, r = 30 mm  ->  k_n r = 15 N, k_t r = 4.8 N
P = FingerParams(k_n_N_per_mm=0.5, k_t_N_per_mm=0.16, mu=0.5, radius_mm=30.0)
P_HOLD = FingerParams(k_n_N_per_mm=0.5, k_t_N_per_mm=0.16, mu=0.8, radius_mm=30.0)


def h(p: FingerParams, f_p: float, theta_rad: float) -> float:
    """f_t - mu f_n, straight from the paper's force expressions (N)."""
    kn_r, kt_r = p.k_n_N_per_mm * p.radius_mm, p.k_t_N_per_mm * p.radius_mm
    return kt_r * math.sin(theta_rad) - p.mu * (f_p - kn_r * (1 - math.cos(theta_rad)))


def first_root_brentq(p: FingerParams, f_p: float, n: int = 20001) -> float:
    """Smallest theta in (0, pi) with f_t = mu f_n, by a fine grid scan + brentq (radians)."""
    grid = np.linspace(0.0, math.pi, n)[1:-1]
    vals = np.array([h(p, f_p, t) for t in grid])
    idx = np.nonzero(vals >= 0)[0]
    if idx.size == 0:
        return math.nan
    i = idx[0]
    if i == 0:
        return brentq(lambda t: h(p, f_p, t), 0.0, grid[0], xtol=1e-14)
    return brentq(lambda t: h(p, f_p, t), grid[i - 1], grid[i], xtol=1e-14)


# --------------------------------------------------------------------------- hand-checked values


def test_instability_preload_by_hand():
    # f_p^i = k_t r = 0.16 N/mm * 30 mm = 4.8 N
    assert instability_preload(P) == pytest.approx(4.8, abs=1e-12)


def test_rest_angle_by_hand():
    # f_p = 6 N: cos theta_r = (k_n r - f_p) / (k_n r - k_t r) = (15 - 6) / (15 - 4.8) = 9 / 10.2
    #          = 0.882352941...; arccos(0.882352941) = 0.489957 rad = 28.0725 deg
    assert rest_angle_deg(P, 6.0) == pytest.approx(28.0725, abs=1e-4)
    assert math.cos(math.radians(rest_angle_deg(P, 6.0))) == pytest.approx(9 / 10.2, abs=1e-12)
    # f_p = k_n r = 15 N: cos theta_r = 0 -> 90 deg;  f_p = 2 k_n r - k_t r = 25.2 N: cos = -1 -> 180 deg
    assert rest_angle_deg(P, 15.0) == pytest.approx(90.0, abs=1e-9)
    assert rest_angle_deg(P, 25.2) == pytest.approx(180.0, abs=1e-6)


def test_forces_by_hand():
    # f_n(60 deg) = 6 - 15 (1 - 0.5) = -1.5 N ; f_t(30 deg) = 4.8 * 0.5 = 2.4 N
    assert normal_force_N(P, 6.0, 60.0) == pytest.approx(-1.5, abs=1e-12)
    assert transverse_force_N(P, 30.0) == pytest.approx(2.4, abs=1e-12)
    assert normal_force_N(P, 6.0, 0.0) == pytest.approx(6.0, abs=1e-12)


@pytest.mark.parametrize("f_p", [0.5, 3.0, 4.8, 6.0, 12.0, 29.0, 31.0])
def test_slip_angle_satisfies_coulomb_limit(f_p):
    th = slip_angle_deg(P, f_p)
    assert 0 < th < 180
    f_t = transverse_force_N(P, th)
    f_n = normal_force_N(P, f_p, th)
    assert f_t - P.mu * f_n == pytest.approx(0.0, abs=1e-9)
    assert f_n > 0  # the physical root has the fingers still pressing


def test_slip_angle_by_hand_6N():
    # a = 4.8, b = -0.5*15 = -7.5, c = 0.5*6 - 7.5 = -4.5;  a^2 + b^2 - c^2 = 23.04 + 56.25 - 20.25 = 59.04
    # t_f = (c - b) / (a + sqrt(59.04)) = 3 / (4.8 + 7.683749) = 0.240312 ; theta_f = 2 atan(t_f) = 27.0253 deg
    assert slip_angle_deg(P, 6.0) == pytest.approx(27.0253, abs=1e-4)


# --------------------------------------------------------------------------- choice of the theta_f root


@pytest.mark.parametrize(
    "p",
    [
        P,
        P_HOLD,
        FingerParams(k_n_N_per_mm=0.1, k_t_N_per_mm=0.4, mu=0.3, radius_mm=20.0),  # k_n < k_t
        FingerParams(k_n_N_per_mm=2.0, k_t_N_per_mm=0.05, mu=1.5, radius_mm=10.0),
        FingerParams(k_n_N_per_mm=0.3, k_t_N_per_mm=0.3, mu=0.05, radius_mm=50.0),
    ],
)
def test_slip_angle_is_smallest_positive_root(p):
    kn_r = p.k_n_N_per_mm * p.radius_mm
    # preloads below, at and above 2 k_n r (where b + c changes sign) and far above
    for f_p in np.concatenate([np.linspace(0.05, 4 * kn_r, 37), [2 * kn_r]]):
        closed = slip_angle_deg(p, f_p)
        ref = first_root_brentq(p, f_p)
        if math.isnan(ref):
            assert math.isnan(closed), (f_p, closed)
        else:
            assert math.radians(closed) == pytest.approx(ref, abs=1e-9), f_p


def test_paper_minus_root_is_the_physical_one():
    for f_p in [1.0, 6.0, 20.0, 29.0, 31.0, 32.5]:  # b + c < 0 below 30 N = 2 k_n r, > 0 above
        minus, plus = slip_angle_roots_rad(P, f_p)
        ours = math.radians(slip_angle_deg(P, f_p))
        assert minus == pytest.approx(ours, abs=1e-12)
        # the + root is either negative (f_p < 2 k_n r: f_n < 0 there) or the second, later crossing
        assert plus < 0 or plus > minus
        if plus < 0:
            assert normal_force_N(P, f_p, math.degrees(plus)) < 0


def test_slip_angle_edge_cases():
    # b + c = 0 at f_p = 2 k_n r = 30 N: linear in t, t = (c - b) / (2a) = 15 / 9.6
    assert slip_angle_deg(P, 30.0) == pytest.approx(math.degrees(2 * math.atan(15 / 9.6)), abs=1e-12)
    assert math.isnan(slip_angle_roots_rad(P, 30.0)[0])
    # never slips: a^2 + b^2 < c^2, e.g. f_p = 60 N: c = 22.5, 4.8^2 + 7.5^2 = 79.29 < 506.25
    assert math.isnan(slip_angle_deg(P, 60.0))
    assert first_root_brentq(P, 60.0) != first_root_brentq(P, 60.0)  # NaN: no crossing on the grid
    # mu = 0 or f_p = 0: any rotation slips
    p0 = FingerParams(k_n_N_per_mm=0.5, k_t_N_per_mm=0.16, mu=0.0, radius_mm=30.0)
    assert slip_angle_deg(p0, 6.0) == 0.0
    assert slip_angle_deg(P, 0.0) == 0.0


# --------------------------------------------------------------------------- rest angle


def test_rest_angle_zero_below_and_continuous_at_instability():
    f_i = instability_preload(P)
    below = rest_angle_deg(P, np.linspace(0, f_i, 50))
    assert np.all(below == 0.0)
    eps = np.array([1e-8, 1e-6, 1e-4, 1e-2])
    above = rest_angle_deg(P, f_i + eps)
    assert np.all(np.diff(above) > 0) and above[0] < 0.01
    # pitchfork: theta_r ~ sqrt(2 eps / (k_n r - k_t r)) near f_p^i
    assert above[1] == pytest.approx(math.degrees(math.sqrt(2e-6 / 10.2)), rel=1e-3)


def test_rest_angle_nan_where_no_solution():
    assert math.isnan(rest_angle_deg(P, 25.3))  # > 2 k_n r - k_t r = 25.2 N
    soft_n = FingerParams(k_n_N_per_mm=0.1, k_t_N_per_mm=0.4, mu=0.3, radius_mm=20.0)  # k_n < k_t
    assert rest_angle_deg(soft_n, 7.9) == 0.0  # f_p^i = 8 N
    assert math.isnan(rest_angle_deg(soft_n, 8.1))
    equal = FingerParams(k_n_N_per_mm=0.3, k_t_N_per_mm=0.3, mu=0.3, radius_mm=20.0)
    assert rest_angle_deg(equal, 6.0) == 0.0 and math.isnan(rest_angle_deg(equal, 6.01))


def test_vectorised_over_preload():
    f = np.array([1.0, 6.0, 15.0, 30.0])
    th_r = rest_angle_deg(P, f)
    th_f = slip_angle_deg(P, f)
    assert isinstance(th_r, np.ndarray) and th_r.shape == (4,)
    assert isinstance(rest_angle_deg(P, 6.0), float) and isinstance(slip_angle_deg(P, 6.0), float)
    for fi, a, b in zip(f, th_r, th_f):
        assert a == rest_angle_deg(P, float(fi)) or (math.isnan(a) and math.isnan(rest_angle_deg(P, float(fi))))
        assert b == slip_angle_deg(P, float(fi))


def test_forces_at_rest_and_slip_criterion():
    # at the rest angle f_n = k_t r cos theta_r and f_t = k_t r sin theta_r, so slips <=> tan theta_r >= mu
    for f_p in np.linspace(4.9, 14.9, 21):
        th = rest_angle_deg(P, f_p)
        assert normal_force_N(P, f_p, th) == pytest.approx(4.8 * math.cos(math.radians(th)), abs=1e-9)
        assert transverse_force_N(P, th) == pytest.approx(4.8 * math.sin(math.radians(th)), abs=1e-9)
        slips = th >= slip_angle_deg(P, f_p)
        assert slips == (math.tan(math.radians(th)) >= P.mu)
    f_s = slip_preload(P)  # 15 - 10.2 / sqrt(1.25) = 5.876843 N
    assert f_s == pytest.approx(15 - 10.2 / math.sqrt(1.25), abs=1e-12)
    assert rest_angle_deg(P, f_s) == pytest.approx(math.degrees(math.atan(0.5)), abs=1e-9)
    assert slip_angle_deg(P, f_s) == pytest.approx(rest_angle_deg(P, f_s), abs=1e-6)


# --------------------------------------------------------------------------- dynamics vs closed forms

COLUMNS = ["time_s", "theta_deg", "omega_deg_per_s", "preload_N", "f_n_N", "f_t_N", "slipping"]


def test_simulate_settles_at_rest_angle_above_instability():
    df = simulate(P_HOLD, 6.0, t_end_s=3.0)
    assert list(df.columns) == COLUMNS
    assert math.isnan(df.attrs["slip_time_s"]) and not df["slipping"].any()
    assert df["theta_deg"].iloc[-1] == pytest.approx(rest_angle_deg(P_HOLD, 6.0), abs=0.05)
    # mirror image from a negative perturbation
    df = simulate(P_HOLD, 6.0, t_end_s=3.0, theta0_deg=-0.1)
    assert df["theta_deg"].iloc[-1] == pytest.approx(-rest_angle_deg(P_HOLD, 6.0), abs=0.05)


def test_simulate_decays_below_instability():
    df = simulate(P, 4.0, t_end_s=2.0, theta0_deg=5.0)
    assert abs(df["theta_deg"].iloc[-1]) < 1e-3
    assert not df["slipping"].any()


def test_simulate_slips_at_constant_preload_beyond_slip_preload():
    df = simulate(P, 6.0, t_end_s=3.0)  # rest 28.07 deg > slip 27.03 deg
    assert df.attrs["slip_theta_deg"] == pytest.approx(slip_angle_deg(P, 6.0), abs=1e-6)
    assert df["time_s"].iloc[-1] == df.attrs["slip_time_s"]
    assert df["slipping"].iloc[-1] and not df["slipping"].iloc[:-1].any()


def test_small_angle_oscillation_frequency_checks_units():
    # undamped, f_p = 2 N < f_p^i: omega^2 = 2 r (k_t r - f_p) / I = 2 * 0.03 m * 2.8 N / 18e-6 kg m^2
    #                                     = 9333.3 s^-2 -> omega = 96.61 rad/s, period 65.04 ms
    df = simulate(P, 2.0, t_end_s=0.5, theta0_deg=0.5, dyn=Dynamics(damping_ratio=0.0), sample_step_s=1e-4)
    th = df["theta_deg"].to_numpy()
    t = df["time_s"].to_numpy()
    up = np.nonzero((th[:-1] < 0) & (th[1:] >= 0))[0]
    t_up = t[up] - th[up] * (t[up + 1] - t[up]) / (th[up + 1] - th[up])
    period = np.mean(np.diff(t_up))
    assert period == pytest.approx(2 * math.pi / math.sqrt(2 * 0.03 * 2.8 / 18e-6), rel=1e-3)
    assert np.max(np.abs(th)) == pytest.approx(0.5, abs=1e-4)  # no damping: amplitude kept


def test_slow_ramp_slip_event_matches_closed_forms():
    f0 = 5.0
    ramp = lambda t: f0 + 0.15 * t  # N, 0.15 N/s
    df = simulate(P, ramp, t_end_s=10.0, theta0_deg=rest_angle_deg(P, f0))
    a = df.attrs
    assert not math.isnan(a["slip_time_s"])
    assert a["slip_preload_N"] == pytest.approx(ramp(a["slip_time_s"]), abs=1e-12)
    assert a["slip_theta_deg"] == pytest.approx(slip_angle_deg(P, a["slip_preload_N"]), abs=0.1)
    # quasi-static: slip close to the preload where theta_r reaches theta_f (5.877 N)
    assert a["slip_preload_N"] == pytest.approx(slip_preload(P), abs=0.02)
    # and theta follows the rest angle (overdamped lag < 1 deg)
    lag = np.abs(df["theta_deg"] - rest_angle_deg(P, df["preload_N"].to_numpy()))
    assert lag.max() < 1.0


def test_preload_arrays_equal_callable_and_sampling():
    t = np.array([0.0, 10.0])
    f = np.array([5.0, 6.5])
    th0 = rest_angle_deg(P, 5.0)
    a = simulate(P, (t, f), t_end_s=10.0, theta0_deg=th0, sample_step_s=0.01)
    b = simulate(P, lambda s: 5.0 + 0.15 * s, t_end_s=10.0, theta0_deg=th0)
    assert a.attrs["slip_time_s"] == pytest.approx(b.attrs["slip_time_s"], abs=1e-6)
    assert np.allclose(np.diff(a["time_s"].to_numpy()[:-1]), 0.01)
    assert a["time_s"].iloc[-1] == a.attrs["slip_time_s"]


def test_continue_past_slip():
    df = simulate(P, 6.0, t_end_s=1.0, stop_at_slip=False)
    assert df["time_s"].iloc[-1] == pytest.approx(1.0)
    assert df.attrs["slip_theta_deg"] == pytest.approx(slip_angle_deg(P, 6.0), abs=1e-6)
    after = df[df["time_s"] > df.attrs["slip_time_s"] + 1e-6]
    assert after["slipping"].all()  # settles at 28.07 deg, beyond the slip angle


def test_slipping_at_start():
    df = simulate(P, 0.0, t_end_s=1.0)
    assert len(df) == 1 and df.attrs["slip_time_s"] == 0.0 and bool(df["slipping"].iloc[0])


# --------------------------------------------------------------------------- validation and summaries


@pytest.mark.parametrize(
    "field, value",
    [
        ("k_n_N_per_mm", -1.0),
        ("k_n_N_per_mm", 0.0),
        ("k_t_N_per_mm", float("nan")),
        ("mu", -0.1),
        ("radius_mm", 0.0),
        ("radius_mm", "thirty"),
    ],
)
def test_finger_params_validation_names_field(field, value):
    kw = dict(k_n_N_per_mm=0.5, k_t_N_per_mm=0.16, mu=0.5, radius_mm=30.0)
    kw[field] = value
    with pytest.raises(ValueError, match=field) as exc:
        FingerParams(**kw)
    assert isinstance(exc.value, InputError)
    assert repr(value) in str(exc.value) and "expected" in str(exc.value)


def test_other_validation():
    FingerParams(k_n_N_per_mm=0.5, k_t_N_per_mm=0.16, mu=0.0, radius_mm=30.0)  # mu = 0 allowed
    with pytest.raises(InputError, match="inertia_kg_mm2"):
        Dynamics(inertia_kg_mm2=0.0)
    with pytest.raises(InputError, match="preload_N"):
        rest_angle_deg(P, -1.0)
    with pytest.raises(InputError, match="t_end_s"):
        simulate(P, 6.0, t_end_s=0.0)


def test_predictions_and_report():
    d = predictions(P, 6.0)
    json.dumps(d, allow_nan=False)
    assert d["instability_preload_N"] == pytest.approx(4.8)
    assert d["rest_angle_deg"] == pytest.approx(28.0725, abs=1e-4)
    assert d["slip_angle_deg"] == pytest.approx(27.0253, abs=1e-4)
    assert d["stable"] is False and d["slips"] is True
    assert d["f_n_N"] == pytest.approx(4.8 * 9 / 10.2)  # k_t r cos theta_r
    d = predictions(P_HOLD, 4.0)
    assert d["stable"] is True and d["slips"] is False and d["rest_angle_deg"] == 0.0
    assert d["f_n_N"] == pytest.approx(4.0) and d["f_t_N"] == 0.0
    d = predictions(P, 26.0)  # no rest angle (> 25.2 N), but theta_f = 95.53 deg exists
    json.dumps(d, allow_nan=False)
    assert d["rest_angle_deg"] is None and d["slips"] is True and d["f_n_N"] is None
    assert simulate(P, 26.0, t_end_s=2.0).attrs["slip_theta_deg"] == pytest.approx(d["slip_angle_deg"], abs=1e-6)
    d = predictions(P, 60.0)  # no rest angle and never slips: turns over to 180 deg
    json.dumps(d, allow_nan=False)
    assert d["slip_angle_deg"] is None and d["slips"] is False
    df = simulate(P, 60.0, t_end_s=2.0)
    assert math.isnan(df.attrs["slip_time_s"]) and df["theta_deg"].iloc[-1] == pytest.approx(180.0, abs=1e-3)
    assert "does not slip" in format_report(P, 60.0) and "slips at 95.53 deg" in format_report(P, 26.0)
    assert set(predictions(P)) == {
        "k_n_N_per_mm", "k_t_N_per_mm", "mu", "radius_mm", "instability_preload_N", "slip_preload_N"
    }
    text = format_report(P, 6.0)
    assert "4.8 N" in text and "28.07 deg" in text and "27.03 deg" in text and "slips" in text
    assert "5.877 N" in format_report(P) and "at preload" not in format_report(P)
