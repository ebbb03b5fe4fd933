"""Tests of analysis.sync: the synced table and the "auto" estimate of video_start.

Built on the simulated experiments of ``tests/test_events.py`` (known
``video_start``).  Run as a script (``python tests/test_sync.py [N]``) it
measures the accuracy of :func:`estimate_offset` on N random simulated
experiments per case and prints the table quoted in ``docs/sync.md``.
"""

from __future__ import annotations

import math
import sys

import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.sync import FT_COLUMNS, SyncEstimate, SyncParams, build_synced, estimate_offset
from rotrack.errors import InputError
from rotrack.model import Dynamics
from tests.event_scenes import (
    DURATIONS,
    FAST_SCENES,
    HOLD_LEVELS,
    LOW_DURATIONS,
    LOW_LEVELS,
    SLIP_LEVELS,
    fast_scene,
    simulate_tracked_run,
)

DT = 1.0 / 30.0


@pytest.fixture(scope="module")
def slip():
    return simulate_tracked_run(SLIP_LEVELS, DURATIONS, seed=21, video_start_s=4.4567)


@pytest.fixture(scope="module")
def slip_bare():
    """Flip-out with the object lost at once (no wild frame), turning clockwise."""
    return simulate_tracked_run(SLIP_LEVELS, DURATIONS, seed=22, video_start_s=1.0123, n_wild=0, sign=-1.0)


@pytest.fixture(scope="module")
def hold():
    return simulate_tracked_run(HOLD_LEVELS, DURATIONS[:5], seed=23, video_start_s=2.2222)


@pytest.fixture(scope="module")
def low():
    return simulate_tracked_run(LOW_LEVELS, LOW_DURATIONS, seed=24, video_start_s=0.9)


def err(est: SyncEstimate, sim) -> float:
    return est.video_start_s - sim.truth["video_start_s"]


# ---------------------------------------------------------------- build_synced


def test_build_synced_columns_and_clock(slip):
    vs = slip.truth["video_start_s"]
    a, p, f = slip.theta_df.copy(deep=True), slip.pressure_log.copy(deep=True), slip.ft_log.copy(deep=True)
    syn = build_synced(slip.theta_df, video_start_s=vs, pressure_log=slip.pressure_log, ft_log=slip.ft_log)
    assert list(syn.columns) == [
        "frame", "time_s", "log_time_s", "theta_deg", "status", "pressure_bar", "normal_N", *FT_COLUMNS
    ]
    assert len(syn) == len(slip.theta_df)
    np.testing.assert_allclose(syn["log_time_s"], vs + slip.theta_df["time_s"])
    np.testing.assert_array_equal(syn["theta_deg"], slip.theta_df["theta_deg"])
    assert (syn["status"].astype(str) == slip.theta_df["status"].astype(str)).all()
    assert syn.attrs["video_start_s"] == vs
    # inputs untouched
    pd.testing.assert_frame_equal(slip.theta_df, a)
    pd.testing.assert_frame_equal(slip.pressure_log, p)
    pd.testing.assert_frame_equal(slip.ft_log, f)
    # without logs: NaN columns
    bare = build_synced(slip.theta_df, video_start_s=vs)
    assert bare["pressure_bar"].isna().all() and bare["normal_N"].isna().all()
    assert not any(c in bare.columns for c in FT_COLUMNS)


def test_build_synced_values():
    theta = pd.DataFrame(
        {"frame": np.arange(5), "time_s": [0.0, 0.1, 0.2, 0.3, 0.4], "theta_deg": [0.0, 1, 2, np.nan, 4],
         "status": ["tracked", "tracked", "tracked", "lost", "tracked"]}
    )
    pressure = pd.DataFrame({"log_time_s": [10.0, 10.25, 10.5], "pressure_bar": [1.0, 2.0, 3.0]})
    ft_t = np.arange(10.0, 10.5, 0.008)
    ft_t = ft_t[(ft_t < 10.2) | (ft_t > 10.39)]  # a gap: no sample from 10.2 to 10.39
    ft = pd.DataFrame({"log_time_s": ft_t, "fy_N": -1000 * ft_t, "normal_N": 1000 * ft_t})
    syn = build_synced(theta, video_start_s=10.0, pressure_log=pressure, ft_log=ft)
    # linear in time; NaN outside the log (no extrapolation)
    np.testing.assert_allclose(syn["pressure_bar"], [1.0, 1.4, 1.8, 2.2, 2.6])
    assert syn["pressure_bar"].notna().all()
    syn2 = build_synced(theta, video_start_s=10.3, pressure_log=pressure)
    np.testing.assert_allclose(syn2["pressure_bar"][:3], [2.2, 2.6, 3.0])
    assert syn2["pressure_bar"][3:].isna().all()
    # step-held valve log: the last entry at or before the frame
    syn3 = build_synced(theta, video_start_s=10.0, pressure_log=pressure, pressure_interp="previous")
    np.testing.assert_allclose(syn3["pressure_bar"], [1.0, 1.0, 1.0, 2.0, 2.0])
    # F/T: nearest sample within 2 median periods (8 ms -> 16 ms); the frame at 10.3 is 90 ms from any
    np.testing.assert_allclose(syn["normal_N"], [10000.0, 10104.0, 10200.0, np.nan, 10400.0])
    np.testing.assert_allclose(syn["fy_N"], -syn["normal_N"])
    syn4 = build_synced(theta, video_start_s=10.0131, ft_log=ft)  # 10.0131, ..., 10.4131
    np.testing.assert_allclose(syn4["normal_N"], [10016.0, 10112.0, 10200.0, np.nan, 10416.0])
    syn5 = build_synced(theta, video_start_s=10.0131, ft_log=ft, ft_tolerance_samples=0.5)
    assert syn5["normal_N"].iloc[2] != syn5["normal_N"].iloc[2]  # 10.2131: 13 ms > 4 ms from 10.2 -> NaN


def test_build_synced_no_overlap_names_both_ranges(slip):
    with pytest.raises(InputError) as exc:
        build_synced(slip.theta_df, video_start_s=1000.0, pressure_log=slip.pressure_log)
    msg = str(exc.value)
    assert "pressure log" in msg and "1000.000" in msg and "0.008 to" in msg and "\n" not in msg
    with pytest.raises(InputError, match="F/T log"):
        build_synced(slip.theta_df, video_start_s=-1000.0, ft_log=slip.ft_log)


def test_build_synced_bad_input(slip):
    with pytest.raises(InputError, match="video_start_s"):
        build_synced(slip.theta_df, video_start_s=float("nan"))
    with pytest.raises(InputError, match="pressure_interp"):
        build_synced(slip.theta_df, video_start_s=0.0, pressure_log=slip.pressure_log, pressure_interp="cubic")
    with pytest.raises(InputError, match="normal_N"):
        build_synced(slip.theta_df, video_start_s=0.0, ft_log=slip.ft_log.drop(columns="normal_N"))
    with pytest.raises(InputError, match="time_s"):
        build_synced(slip.theta_df.iloc[::-1], video_start_s=0.0)


# ---------------------------------------------------------------- estimate_offset


@pytest.mark.parametrize("name", ["slip", "slip_bare"])
def test_auto_sync_by_force_drop(name, request):
    sim = request.getfixturevalue(name)
    est = estimate_offset(sim.theta_df, ft_log=sim.ft_log)
    assert est.method == "force-drop"
    assert abs(err(est, sim)) <= DT
    assert abs(err(est, sim)) <= 3 * est.uncertainty_s
    assert 0.5 < est.confidence <= 1.0
    assert "force drop" in est.details


def test_auto_sync_force_drop_sub_frame(slip):
    """With wild frames the slip is placed inside the frame interval by the spin: well under a frame."""
    assert abs(err(estimate_offset(slip.theta_df, ft_log=slip.ft_log), slip)) < 0.25 * DT


@pytest.mark.parametrize("name", ["slip", "slip_bare", "hold"])
def test_auto_sync_by_pressure_correlation(name, request):
    sim = request.getfixturevalue(name)
    est = estimate_offset(sim.theta_df, pressure_log=sim.pressure_log)
    assert est.method == "pressure-correlation"
    assert abs(err(est, sim)) <= 2 * DT
    assert 0.0 < est.confidence < 1.0 and est.uncertainty_s > 0


def test_auto_sync_combined(slip, hold):
    est = estimate_offset(slip.theta_df, pressure_log=slip.pressure_log, ft_log=slip.ft_log)
    assert est.method == "force-drop+pressure-correlation"
    assert abs(err(est, slip)) <= DT
    alone = estimate_offset(slip.theta_df, ft_log=slip.ft_log)
    assert est.confidence >= alone.confidence
    # no flip-out: the F/T log cannot help, the pressure decides
    est = estimate_offset(hold.theta_df, pressure_log=hold.pressure_log, ft_log=hold.ft_log)
    assert est.method == "pressure-correlation" and abs(err(est, hold)) <= 2 * DT
    assert "no flip-out" in est.details


def test_auto_sync_disagreement_lowers_confidence(slip):
    shifted = slip.pressure_log.assign(log_time_s=slip.pressure_log["log_time_s"] + 0.5)  # wrong pressure clock
    est = estimate_offset(slip.theta_df, pressure_log=shifted, ft_log=slip.ft_log)
    assert est.method == "force-drop" and "disagrees" in est.details
    assert abs(err(est, slip)) <= DT
    assert est.confidence < 0.6


def test_auto_sync_early_bare_loss_defers_to_the_pressure(slip):
    """The tracker lost the pattern 2 s before the flip-out, no jump seen: the force drop cannot be matched."""
    k = slip.truth["flip_frame"]
    df = slip.theta_df.copy()
    status = df["status"].astype(str).to_numpy().copy()
    theta = df["theta_deg"].to_numpy().copy()
    status[k - 60 :], theta[k - 60 :] = "lost", np.nan
    df["status"], df["theta_deg"] = pd.Categorical(status, categories=["tracked", "interpolated", "lost"]), theta
    for c in [c for c in df.columns if c.endswith("_px")]:
        df.loc[k - 60 :, c] = np.nan
    est = estimate_offset(df, pressure_log=slip.pressure_log, ft_log=slip.ft_log)
    assert est.method == "pressure-correlation" and "disagrees" in est.details
    assert abs(err(est, slip)) <= 2 * DT


def test_auto_sync_disagreement_keeps_a_force_drop_the_correlation_also_fits(slip_bare):
    """A bare loss (no jump seen) and a correlation whose best peak is a coincidence elsewhere.

    The pressure log holds an exact copy of the staircase 1 s before its start (the best match, r 0.91) and
    the real staircase with one pressure blip the video does not answer (r 0.67 there): the force drop
    agrees with the second peak, so it is kept -- before, the bare loss sent the choice to the correlation,
    24 s off with a stated ± of 0.07 s (bench_varied seeds 49 and 99: 4.1 s and 3.0 s off).
    """
    sim = slip_bare
    p = sim.pressure_log
    t = p["log_time_s"].to_numpy()
    starts = [q["start_s"] for q in sim.truth["plateaus"]]
    mid = 0.5 * (starts[2] + starts[3])
    blip = p["pressure_bar"].to_numpy() + np.where((t > mid) & (t < mid + 0.3), 0.4, 0.0)
    log = pd.concat([p.assign(log_time_s=t - (t[-1] - t[0] + 1.0)), p.assign(pressure_bar=blip)], ignore_index=True)
    corr = estimate_offset(sim.theta_df, pressure_log=log)
    assert abs(err(corr, sim)) > 10.0  # the correlation alone takes the copy
    est = estimate_offset(sim.theta_df, pressure_log=log, ft_log=sim.ft_log)
    assert est.method == "force-drop" and "fits the force drop" in est.details
    assert abs(err(est, sim)) <= DT and est.confidence < 0.6


def test_auto_sync_refuses_a_correlation_on_one_rotating_step():
    """One rotating step: its delay after the pressure step is unknown, so the lag is (was 0.83 s off)."""
    sim = simulate_tracked_run(HOLD_LEVELS[:3], DURATIONS[:3], seed=25, video_start_s=1.3)
    with pytest.raises(InputError, match=r"follows 1 pressure step only .*\[sync\] video_start") as exc:
        estimate_offset(sim.theta_df, pressure_log=sim.pressure_log)
    assert "\n" not in str(exc.value)


def test_auto_sync_several_force_drops(slip):
    ft = slip.ft_log.copy()
    late = (ft["log_time_s"] > 6.0) & (ft["log_time_s"] < 6.6)  # the sensor unloaded for 0.6 s
    ft.loc[late, "normal_N"] = 0.01
    with pytest.raises(InputError, match="2 sharp force drops") as exc:
        estimate_offset(slip.theta_df, ft_log=ft)
    assert "video_start" in str(exc.value) and "\n" not in str(exc.value)
    # the pressure correlation picks the right one
    est = estimate_offset(slip.theta_df, pressure_log=slip.pressure_log, ft_log=ft)
    assert est.method == "force-drop+pressure-correlation" and abs(err(est, slip)) <= DT


@pytest.mark.parametrize("scene", FAST_SCENES, ids=lambda p: f"seed{p[0]}-wild{p[2]}")
def test_auto_sync_on_a_fast_final_step(scene):
    """The bias of issue 9 (52-63 ms while claiming +-10 ms) is gone: within the stated +-, and well under a frame."""
    sim = fast_scene(*scene)
    for kw in (dict(ft_log=sim.ft_log), dict(ft_log=sim.ft_log, pressure_log=sim.pressure_log)):
        est = estimate_offset(sim.theta_df, **kw)
        assert est.method.startswith("force-drop")
        assert abs(err(est, sim)) <= est.half_width_s
        assert abs(err(est, sim)) <= 0.6 * DT


def varied_scene(rng: np.random.Generator):
    """One simulated experiment of a random kind (the coverage study of docs/sync.md).

    Frame rate 24/30/60/120 fps, F/T at 100/125/250 Hz, the force gone in
    2/6/15 ms, half of them with a fast final step (inertia 60-300 kg mm^2,
    the last level 3.4-4.0 bar), valve ramps 50-200 ms, 0-3 wild frames,
    either direction, random ``video_start`` (frame phase) and plateaus.
    """
    fast = bool(rng.random() < 0.5)
    fps = float(rng.choice([24.0, 30.0, 60.0, 120.0]))
    ft_rate = float(rng.choice([100.0, 125.0, 250.0]))
    tau = float(rng.choice([0.002, 0.006, 0.015]))
    levels = SLIP_LEVELS[:-1] + ((float(rng.uniform(3.4, 4.0)),) if fast else (3.0,))
    inertia = float(rng.choice([60.0, 150.0, 300.0])) if fast else 18.0
    durs = tuple(float(x) for x in rng.uniform(2.5, 4.0, len(levels)))
    vs = float(rng.uniform(0.5, 6.0))
    sim = simulate_tracked_run(
        levels, durs, seed=int(rng.integers(1 << 30)), video_start_s=vs, ramp_s=float(rng.choice([0.05, 0.1, 0.2])),
        n_wild=int(rng.integers(0, 4)), sign=float(rng.choice([-1.0, 1.0])), dyn=Dynamics(inertia, 1.0), fps=fps,
        ft_rate_hz=ft_rate, drop_tau_s=tau, tail_s=1.0,
    )
    return sim, {"fps": fps, "ft_rate_hz": ft_rate, "drop_tau_s": tau, "fast_final_step": fast}


def test_the_stated_uncertainty_covers_the_error_over_varied_scenes():
    """>= 95 % of 24 varied experiments (fixed seed) within the stated +- (the force drop; the study: docs/sync.md)."""
    rng = np.random.default_rng(2024)
    inside, errs = [], []
    for _ in range(24):
        sim, _kind = varied_scene(rng)
        est = estimate_offset(sim.theta_df, ft_log=sim.ft_log)
        e = err(est, sim)
        errs.append(e)
        inside.append(abs(e) <= est.half_width_s)
    assert np.mean(inside) >= 0.95, np.round(np.array(errs) * 1e3, 1)
    assert abs(np.mean(errs)) < 0.003  # no bias (issue 9: 52-63 ms on fast final steps)


def one_line_error(match: str, *args, **kw) -> str:
    with pytest.raises(InputError, match=match) as exc:
        estimate_offset(*args, **kw)
    msg = str(exc.value)
    assert "\n" not in msg and "[sync] video_start" in msg
    return msg


def test_auto_sync_undecidable(slip, hold, low):
    # no logs at all
    one_line_error("without a pressure or F/T log", slip.theta_df)
    # no rotation, no flip-out: nothing to match
    msg = one_line_error("no rotation", low.theta_df, pressure_log=low.pressure_log, ft_log=low.ft_log)
    assert "no flip-out" in msg
    # rotation but no flip-out, and only the F/T log
    one_line_error("no flip-out", hold.theta_df, ft_log=hold.ft_log)
    # a flip-out but the force never drops (and no pressure log)
    flat = slip.ft_log.assign(normal_N=5.0 + 0.0 * slip.ft_log["normal_N"])
    one_line_error("no sharp drop", slip.theta_df, ft_log=flat)
    # a constant pressure log
    const = slip.pressure_log.assign(pressure_bar=1.0)
    one_line_error("constant", hold.theta_df, pressure_log=const)


def test_auto_sync_regular_staircase_is_ambiguous():
    """Equal plateaus: shifting by one step fits almost as well -> two comparable peaks; a prior resolves it."""
    sim = simulate_tracked_run(HOLD_LEVELS, (3.0,) * 5, seed=25, video_start_s=2.5)
    msg = one_line_error("two comparable correlation peaks", sim.theta_df, pressure_log=sim.pressure_log)
    assert "search_s" in msg
    est = estimate_offset(sim.theta_df, pressure_log=sim.pressure_log, params=SyncParams(search_s=(1.5, 3.5)))
    assert abs(err(est, sim)) <= 2 * DT


def test_auto_sync_does_not_modify_inputs(slip):
    a, p, f = slip.theta_df.copy(deep=True), slip.pressure_log.copy(deep=True), slip.ft_log.copy(deep=True)
    estimate_offset(slip.theta_df, pressure_log=slip.pressure_log, ft_log=slip.ft_log)
    pd.testing.assert_frame_equal(slip.theta_df, a)
    pd.testing.assert_frame_equal(slip.pressure_log, p)
    pd.testing.assert_frame_equal(slip.ft_log, f)


def test_sync_params_are_checked():
    with pytest.raises(InputError, match="search_s"):
        SyncParams(search_s=(3.0, 1.0))
    with pytest.raises(InputError, match="max_peak_ratio"):
        SyncParams(max_peak_ratio=0.0)
    with pytest.raises(InputError, match="response_s"):
        SyncParams(response_s=())
    with pytest.raises(InputError, match="params"):
        estimate_offset(pd.DataFrame(), ft_log=pd.DataFrame(), params="fast")


# ---------------------------------------------------------------- accuracy study (python tests/test_sync.py)


def accuracy_study(n: int = 100, seed: int = 0) -> list[dict]:
    """Errors of estimate_offset, and how often the stated +- covers them, on ``n`` varied experiments (:func:`varied_scene`).

    Per experiment the force drop alone (F/T log), the pressure correlation
    alone and both.  Errors in frame intervals of each scene's own frame
    rate; coverage = share of decided estimates with ``|err| <= half_width_s``.
    """
    rng = np.random.default_rng(seed)
    cases = {"force drop (F/T log only)": ("ft",), "pressure correlation (pressure log only)": ("p",),
             "both logs": ("ft", "p")}
    acc = {k: {"errs": [], "frames": [], "inside": [], "confs": [], "fails": []} for k in cases}
    for _ in range(n):
        sim, kind = varied_scene(rng)
        for label, use in cases.items():
            try:
                est = estimate_offset(sim.theta_df, pressure_log=sim.pressure_log if "p" in use else None,
                                      ft_log=sim.ft_log if "ft" in use else None)
            except InputError as exc:
                acc[label]["fails"].append(str(exc))
                continue
            e = err(est, sim)
            acc[label]["errs"].append(e)
            acc[label]["frames"].append(abs(e) * kind["fps"])
            acc[label]["inside"].append(abs(e) <= est.half_width_s)
            acc[label]["confs"].append(est.confidence)
    rows = []
    for label, a in acc.items():
        f = np.asarray(a["frames"])
        rows.append({
            "case": label, "n": n, "undecided": len(a["fails"]),
            "median_frames": float(np.median(f)) if f.size else math.nan,
            "p95_frames": float(np.percentile(f, 95)) if f.size else math.nan,
            "max_frames": float(f.max()) if f.size else math.nan,
            "max_ms": float(1e3 * np.max(np.abs(a["errs"]))) if a["errs"] else math.nan,
            "bias_ms": float(1e3 * np.mean(a["errs"])) if a["errs"] else math.nan,
            "coverage": float(np.mean(a["inside"])) if a["inside"] else math.nan,
            "mean_confidence": float(np.mean(a["confs"])) if a["confs"] else math.nan,
            "fail_examples": a["fails"][:2],
        })
    return rows


if __name__ == "__main__":  # pragma: no cover - the accuracy study of docs/sync.md
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    for row in accuracy_study(n):
        print(row)
