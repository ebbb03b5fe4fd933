"""Tests of analysis.events on simulated experiments with known truth.

:func:`tests.event_scenes.simulate_tracked_run` runs the
paper's model (:func:`rotrack.model.simulate`) under a pressure staircase,
turns it into what the lab records -- a 30 fps tracker table with noise and
marker positions, a 50 Hz pressure log and a 125 Hz F/T log on a log clock
shifted by a known ``video_start`` -- and returns the truth alongside.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.events import FlipoutParams, detect_flipout, detect_onset, find_plateaus, rest_angles
from rotrack.model import Dynamics, instability_preload
from rotrack.analysis.sync import build_synced, estimate_offset
from rotrack.errors import InputError
from tests.event_scenes import (
    CENTRE_PX, DURATIONS, FAST_SCENES, FINGERS, HOLD_LEVELS, LOW_DURATIONS, LOW_LEVELS, MARKER_OFFSETS_PX,
    N_PER_BAR, SLIP_LEVELS, STATUSES, Sim, fast_scene, simulate_tracked_run,
)

# ---------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def slip() -> Sim:
    return simulate_tracked_run(SLIP_LEVELS, DURATIONS, seed=1, video_start_s=3.37)


@pytest.fixture(scope="module")
def slip_neg() -> Sim:
    """Turns clockwise, object lost at once (no wild frames)."""
    return simulate_tracked_run(SLIP_LEVELS, DURATIONS, seed=2, video_start_s=1.234, sign=-1.0, n_wild=0)


@pytest.fixture(scope="module")
def hold() -> Sim:
    return simulate_tracked_run(HOLD_LEVELS, DURATIONS[:5], seed=3, video_start_s=2.71)


@pytest.fixture(scope="module")
def low() -> Sim:
    return simulate_tracked_run(LOW_LEVELS, LOW_DURATIONS, seed=4, video_start_s=0.5)


def with_gaps(df: pd.DataFrame, *, interpolated=(), lost=()) -> pd.DataFrame:
    """A copy of a tracker table with frames marked interpolated (θ linear across) or lost (θ NaN)."""
    out = df.copy()
    status = out["status"].astype(str).to_numpy().copy()
    theta = out["theta_deg"].to_numpy().copy()
    t = out["time_s"].to_numpy()
    for a, b in interpolated:
        theta[a:b] = np.interp(t[a:b], [t[a - 1], t[b]], [theta[a - 1], theta[b]])
        status[a:b] = "interpolated"
    for a, b in lost:
        theta[a:b] = np.nan
        status[a:b] = "lost"
        for c in out.columns:
            if c.startswith("m") and c.endswith("_px"):
                out.loc[a : b - 1, c] = np.nan
    out["theta_deg"] = theta
    out["status"] = pd.Categorical(status, categories=STATUSES)
    return out


def synced_of(sim: Sim, theta_df: pd.DataFrame, *, ft=True, pressure=True) -> pd.DataFrame:
    return build_synced(
        theta_df,
        video_start_s=sim.truth["video_start_s"],
        pressure_log=sim.pressure_log if pressure else None,
        ft_log=sim.ft_log if ft else None,
    )


# ---------------------------------------------------------------- the simulator itself


def test_simulation_is_what_the_events_assume(slip, hold, low):
    t = slip.truth
    assert t["flip_frame"] is not None and t["onset_frame"] is not None
    df = slip.theta_df
    k = t["flip_frame"]
    # held up to the flip frame, then 2 wild frames, then lost for good
    assert (df["status"].iloc[: k + 3] == "tracked").all() and (df["status"].iloc[k + 3 :] == "lost").all()
    assert abs(df["theta_deg"].iloc[k + 1] - df["theta_deg"].iloc[k]) > 1.0
    # the slip happens at the model's slip angle, the 6 N step; the rest angles are the model's
    assert abs(abs(t["slip_theta_deg"]) - abs(t["flip_theta_deg"])) < 1.0
    assert slip.ft_log["normal_N"][slip.ft_log["log_time_s"] > t["slip_time_s"] + 0.03].max() < 0.2
    assert hold.truth["flip_frame"] is None and hold.truth["onset_frame"] is not None
    assert low.truth["onset_frame"] is None
    assert np.nanmax(np.abs(low.theta_df["theta_deg"])) < 0.5


# ---------------------------------------------------------------- onset


@pytest.mark.parametrize("name", ["slip", "slip_neg", "hold"])
def test_onset_frame(name, request):
    sim = request.getfixturevalue(name)
    on = detect_onset(sim.synced())
    assert on is not None
    assert abs(on.frame - sim.truth["onset_frame"]) <= 1
    assert abs(on.theta_deg) >= 5.0
    assert on.log_time_s == pytest.approx(on.time_s + sim.truth["video_start_s"])
    # the preload at the onset is above the instability preload k_t r (the model's f_p^i)
    assert on.normal_N > instability_preload(FINGERS)
    json.dumps(on.to_dict())


def test_no_onset_without_enough_preload(low):
    assert detect_onset(low.synced()) is None


def test_onset_persistence_ignores_single_noisy_frames(hold):
    df = hold.theta_df.copy()
    k0 = hold.truth["onset_frame"]
    theta = df["theta_deg"].to_numpy().copy()
    theta[k0 // 2] = 12.0           # one wild frame well before the real onset
    theta[k0 // 2 + 40 : k0 // 2 + 44] = -7.0  # and a 4-frame (0.13 s) excursion
    df["theta_deg"] = theta
    on = detect_onset(synced_of(hold, df))
    assert abs(on.frame - k0) <= 1
    # with no persistence the single frame wins
    assert detect_onset(synced_of(hold, df), hold_s=0.0).frame == k0 // 2


def test_onset_bridges_short_losses_but_lost_frames_do_not_count(hold):
    k0 = hold.truth["onset_frame"]
    # frames just after the onset lost (3 frames < hold_s): the run continues across them
    df = with_gaps(hold.theta_df, lost=[(k0 + 2, k0 + 5)])
    assert abs(detect_onset(synced_of(hold, df)).frame - k0) <= 1
    # the interpolated frames count as measured
    df = with_gaps(hold.theta_df, interpolated=[(k0 + 1, k0 + 6)])
    assert abs(detect_onset(synced_of(hold, df)).frame - k0) <= 1


def test_onset_run_cut_by_the_end_of_the_data():
    # |θ| crosses 5° and the object is lost 3 frames later (flies out): still an onset
    n = 60
    theta = np.r_[np.zeros(40), [2.0, 6.0, 9.0, 14.0], np.full(n - 44, np.nan)]
    status = np.where(np.isfinite(theta), "tracked", "lost")
    df = pd.DataFrame({"frame": np.arange(n), "time_s": np.arange(n) / 30.0, "theta_deg": theta, "status": status})
    on = detect_onset(df)
    assert on.frame == 41 and on.log_time_s is None and on.normal_N is None
    # a single frame before the end is not
    theta2 = np.r_[np.zeros(43), [14.0], np.full(n - 44, np.nan)]
    df2 = df.assign(theta_deg=theta2, status=np.where(np.isfinite(theta2), "tracked", "lost"))
    assert detect_onset(df2) is None


def test_onset_range_starts_after_the_last_frame_surely_below_the_threshold():
    """The onset lies between ``earliest_frame`` and ``frame``: frames lost while θ crossed, and a frame
    measured below the threshold by less than 2 of its theta_sd_deg (it may already have crossed:
    bench_varied seed 99, θ -4.989 ± 0.143° on the true onset frame 116, frames 117-127 lost, reported
    range 117-128 without it)."""
    n = 60
    theta = np.r_[np.zeros(30), [3.0, 4.0, 4.6, 4.95], np.full(6, np.nan), np.linspace(7.0, 20.0, n - 40)]
    status = np.where(np.isfinite(theta), "tracked", "lost")
    df = pd.DataFrame({"frame": np.arange(n), "time_s": np.arange(n) / 30.0, "theta_deg": theta, "status": status})
    on = detect_onset(df)   # no theta_sd_deg: measured θ counts as exact
    assert (on.frame, on.earliest_frame, on.unseen_frames) == (40, 34, 6)
    assert on.earliest_time_s == pytest.approx(34 / 30.0)
    sd = df.assign(theta_sd_deg=0.15)   # 4.95 + 2 x 0.15 reaches 5: frame 33 may have crossed; 4.6 + 0.3 not
    assert detect_onset(sd).earliest_frame == 33
    # the tracker's table given beside a synced table without the column: the same
    markers = df[["frame"]].assign(theta_sd_deg=0.15)
    assert detect_onset(df, markers=markers).earliest_frame == 33
    assert detect_onset(sd.assign(theta_sd_deg=0.01)).earliest_frame == 34
    # an interpolated θ below the threshold is no measurement
    interp = df.assign(status=np.where(np.arange(n) == 33, "interpolated", status))
    assert detect_onset(interp).earliest_frame == 33
    # a crossing seen: the range is the frame itself
    seen = df.assign(theta_deg=np.r_[np.zeros(30), np.linspace(1.0, 20.0, n - 30)], status="tracked")
    on = detect_onset(seen)
    assert on.earliest_frame == on.frame and on.unseen_frames == 0


def test_onset_rejects_bad_options(slip):
    syn = slip.synced()
    with pytest.raises(InputError, match="threshold_deg"):
        detect_onset(syn, threshold_deg=0)
    with pytest.raises(InputError, match="hold_s"):
        detect_onset(syn, hold_s=-1)
    with pytest.raises(InputError, match="theta_deg"):
        detect_onset(syn.drop(columns="theta_deg"))


# ---------------------------------------------------------------- flip-out


@pytest.mark.parametrize("name", ["slip", "slip_neg"])
@pytest.mark.parametrize("signals", ["theta+force", "theta"])
def test_flipout_frame_and_angle(name, signals, request):
    sim = request.getfixturevalue(name)
    syn = sim.synced()
    ft = sim.ft_log
    if signals == "theta":
        syn, ft = syn.assign(normal_N=np.nan), None
    fo = detect_flipout(syn, markers=sim.theta_df, ft_log=ft)
    if signals == "theta" and name == "slip_neg":
        # no wild frame: the long loss to the end is enough, unless a visible jump is required
        assert detect_flipout(syn, markers=sim.theta_df, params=FlipoutParams(require_motion=True)) is None
        assert fo.note == "no visible departure before the loss"
    assert fo is not None
    assert fo.method == signals
    assert abs(fo.frame - sim.truth["flip_frame"]) <= 1
    assert abs(fo.theta_deg - sim.truth["flip_theta_deg"]) <= 1.0
    assert abs(abs(fo.angle_deg) - abs(sim.truth["slip_theta_deg"])) <= 1.0
    assert fo.first_lost_frame == sim.truth["flip_frame"] + 1 + (2 if name == "slip" else 0)
    # the slip time: from the 125 Hz force drop with an F/T log (sub-frame), else from the video
    err = fo.slip_log_time_s - sim.truth["slip_time_s"]
    if signals == "theta+force":
        assert fo.slip_time_from == "ft_log" and abs(err) < 0.002
    else:
        assert fo.slip_time_from.startswith("video") and abs(err) <= 2 * fo.slip_time_uncertainty_s + 1e-3
    assert fo.slip_time_s == pytest.approx(fo.slip_log_time_s - sim.truth["video_start_s"])
    json.dumps(fo.to_dict())


def test_flipout_over_many_slip_phases():
    """Frame exact to +-1 and angle within 1 deg whatever the phase of the frames against the slip."""
    for k, vs in enumerate(np.linspace(2.0, 2.0 + 1.0 / 30.0, 5, endpoint=False)):
        sim = simulate_tracked_run(SLIP_LEVELS, DURATIONS, seed=10 + k, video_start_s=float(vs), n_wild=1 + k % 3)
        for ft in (sim.ft_log, None):
            syn = sim.synced() if ft is not None else sim.synced().assign(normal_N=np.nan)
            fo = detect_flipout(syn, markers=sim.theta_df, ft_log=ft)
            assert abs(fo.frame - sim.truth["flip_frame"]) <= 1
            assert abs(fo.theta_deg - sim.truth["flip_theta_deg"]) <= 1.0
            assert abs(abs(fo.angle_deg) - abs(sim.truth["slip_theta_deg"])) <= 1.0


@pytest.fixture(scope="module", params=FAST_SCENES, ids=lambda p: f"seed{p[0]}-wild{p[2]}")
def fast(request) -> Sim:
    sim = fast_scene(*request.param)
    k = sim.truth["flip_frame"]
    rates = np.abs(np.diff(sim.theta_df["theta_deg"].to_numpy()[k - 2 : k + 1]))
    assert (rates >= 2.0).all(), f"the scene's last step is not fast: {rates} deg/frame"
    return sim


def test_fast_final_step_flipout_with_ft_log(fast):
    """The F/T drop decides: last held frame, the sub-frame slip time and θ at the slip."""
    t = fast.truth
    fo = detect_flipout(fast.synced(), markers=fast.theta_df, ft_log=fast.ft_log)
    assert fo.method == "theta+force" and fo.slip_time_from == "ft_log"
    assert abs(fo.frame - t["flip_frame"]) <= 1
    assert abs(fo.slip_log_time_s - t["slip_time_s"]) <= 0.002
    assert abs(fo.theta_at_slip_deg - t["slip_theta_deg"]) <= 1.0
    assert abs(fo.theta_at_slip_deg - t["slip_theta_deg"]) <= 2 * fo.theta_at_slip_uncertainty_deg + 0.1
    # the last-held-frame values beside it: θ there is several degrees short of the slip
    assert fo.theta_deg == pytest.approx(fast.theta_df["theta_deg"].iloc[fo.frame])
    assert abs(fo.theta_deg) < abs(fo.theta_at_slip_deg)
    on = detect_onset(fast.synced())
    assert abs(on.frame - t["onset_frame"]) <= 1


def test_theta_at_slip_uncertainty_includes_the_measured_thetas_own_error(fast):
    """2 x the tracker's theta_sd_deg and half a frame's rotation count (bench_varied: without them the
    stated ± held in 86 % of rendered experiments)."""
    bare = detect_flipout(fast.synced(), markers=fast.theta_df, ft_log=fast.ft_log)
    noisy = fast.theta_df.assign(theta_sd_deg=0.5)
    fo = detect_flipout(fast.synced(), markers=noisy, ft_log=fast.ft_log)
    assert fo.theta_at_slip_deg == pytest.approx(bare.theta_at_slip_deg)  # the value does not change
    assert fo.theta_at_slip_uncertainty_deg >= 2 * 0.5 - 1e-9
    assert fo.theta_at_slip_uncertainty_deg > bare.theta_at_slip_uncertainty_deg
    # without theta_sd_deg, half of the last frame interval's rotation still counts
    th = fast.theta_df["theta_deg"].to_numpy()
    k = bare.frame
    assert bare.theta_at_slip_uncertainty_deg >= 0.5 * abs(th[k] - th[k - 1]) * 0.8


def test_fast_final_step_flipout_from_the_video_alone(fast):
    """Without F/T: the centre's translation ends the hold, not the fast rotation."""
    t = fast.truth
    syn = fast.synced().assign(normal_N=np.nan)
    fo = detect_flipout(syn, markers=fast.theta_df)
    assert fo.method == "theta"
    assert abs(fo.frame - t["flip_frame"]) <= 1
    err = fo.theta_at_slip_deg - t["slip_theta_deg"]
    if fo.n_wild_frames >= 2:  # the departure seen: the flight extrapolated back times the slip
        assert fo.slip_time_from == "video_translation"
        assert abs(err) <= 1.0
    else:  # only "between the last held and the next frame": within the stated (95 %) uncertainty
        assert fo.slip_time_from == "video_interval"
        assert abs(err) <= 2 * fo.theta_at_slip_uncertainty_deg
    assert abs(fo.slip_log_time_s - t["slip_time_s"]) <= 2 * fo.slip_time_uncertainty_s + 1e-3


def test_a_held_rotation_at_any_speed_does_not_end_the_hold(hold):
    """8 deg/frame while held, then the pattern hidden for good: the hold lasts to the last measured frame."""
    df = hold.theta_df.copy()
    n = len(df)
    k0 = n - 40
    theta = df["theta_deg"].to_numpy().copy()
    theta[k0:] += 8.0 * np.minimum(np.arange(n - k0), 5)  # 40 deg in 5 frames, about the fixed centre
    a = np.radians(90.0 + theta)
    for i, off in enumerate(MARKER_OFFSETS_PX):
        df[f"m{i}_x_px"] = CENTRE_PX[0] + off * np.cos(a)
        df[f"m{i}_y_px"] = CENTRE_PX[1] - off * np.sin(a)
    df["theta_deg"] = theta
    df = with_gaps(df, lost=[(k0 + 6, n)])
    syn = synced_of(hold, df, ft=False)
    fo = detect_flipout(syn, markers=df)
    assert fo.frame == k0 + 5 and fo.n_wild_frames == 0
    assert fo.theta_deg == pytest.approx(theta[k0 + 5])
    # the same rotation with the centre flying off from frame k0 + 3 on: that ends the hold
    df2 = df.copy()
    for i in range(len(MARKER_OFFSETS_PX)):
        df2.loc[k0 + 3 :, f"m{i}_x_px"] += 60.0 * np.arange(1, n - k0 - 2)
    fo = detect_flipout(synced_of(hold, df2, ft=False), markers=df2)
    assert fo.frame == k0 + 2 and fo.n_wild_frames == 3


def test_a_dot_missing_on_one_frame_does_not_end_the_hold(hold):
    """The markers put the centre a few px apart (here m2 by a fixed 5 px: an offset fitted from little
    rotation, a biased centroid); a frame without m1 then moves the median over the markers seen by
    2.5 px although nothing moved.  Compared marker by marker, the hold lasts to the last measured frame
    (bench_varied seed 79: such a 2-dot frame ended the hold 17 frames before the slip)."""
    df = hold.theta_df.copy()
    n = len(df)
    df["m2_y_px"] += 5.0
    first_lost = n - 20
    gap = first_lost - 4  # inside the max_wild_s window before the loss
    df.loc[gap, ["m1_x_px", "m1_y_px"]] = np.nan
    df.loc[gap, "dots_used"] = 2
    df = with_gaps(df, lost=[(first_lost, n)])
    fo = detect_flipout(synced_of(hold, df, ft=False), markers=df)
    assert fo.frame == first_lost - 1 and fo.n_wild_frames == 0


def test_a_held_pattern_seen_unverified_before_the_loss_widens_the_slip_interval(slip_neg):
    """bench_varied seed 8: the turn sped up past the motion gate two frames before the slip; the
    tracker measured those frames but could not verify them (``lost_reason`` motion/unverified).  The
    slip interval of the bare loss must reach past them -- for the flip-out from the video alone and for
    the force-drop auto sync, whose stated ± otherwise misses the true offset."""
    sim = slip_neg
    k = sim.truth["flip_frame"]  # the last held frame: the slip lies between it and k + 1
    df = with_gaps(sim.theta_df, lost=[(k - 2, len(sim.theta_df))])
    reason = np.full(len(df), "", dtype=object)
    reason[k - 2 :] = ""
    reason[k - 1], reason[k] = "motion", "unverified"
    seen = df.assign(lost_reason=reason)
    t_true = sim.truth["slip_time_s"]  # log clock
    for table, covered in ((df, False), (seen, True)):
        fo = detect_flipout(synced_of(sim, table, ft=False), markers=table)
        assert fo.method == "theta" and fo.frame == k - 3  # the last frame the tracker verified
        err = fo.slip_log_time_s - t_true
        assert (abs(err) <= 2 * fo.slip_time_uncertainty_s) is covered, (err, fo.slip_time_uncertainty_s)
        est = estimate_offset(table, ft_log=sim.ft_log)
        off = est.video_start_s - sim.truth["video_start_s"]
        assert (abs(off) <= est.half_width_s) is covered, (off, est.half_width_s)
    assert f"frames {int(df['frame'].iloc[k - 1])}-{int(df['frame'].iloc[k])}" in fo.note
    assert "seen unverified on 2 frame(s)" in est.details
    # the interval: from the last verified frame to the frame after the last one seen
    t = df["time_s"].to_numpy()
    assert fo.slip_time_s == pytest.approx(0.5 * (t[k - 3] + t[k + 1]))
    assert fo.slip_time_uncertainty_s == pytest.approx((t[k + 1] - t[k - 3]) / math.sqrt(12))
    # a pattern seen again only after two unseen frames in a row (found elsewhere) does not count
    late = reason.copy()
    late[k - 1], late[k], late[k + 1] = "", "", "unverified"
    fo = detect_flipout(synced_of(sim, df, ft=False), markers=df.assign(lost_reason=late))
    assert fo.slip_time_uncertainty_s == pytest.approx((t[k - 2] - t[k - 3]) / math.sqrt(12))


def test_flipout_by_force_alone_when_the_tracker_lost_the_object_early(slip):
    k = slip.truth["flip_frame"]
    df = with_gaps(slip.theta_df, lost=[(k - 60, len(slip.theta_df))])  # lost 2 s before, never found again
    fo = detect_flipout(synced_of(slip, df))
    assert fo.method == "force"
    assert abs(fo.frame - k) <= 1
    assert fo.theta_deg == pytest.approx(df["theta_deg"].iloc[k - 61])  # the last measured θ
    # without the F/T log the early loss is all there is
    fo = detect_flipout(synced_of(slip, df, ft=False))
    assert fo.method == "theta" and fo.frame == k - 61


def test_a_loss_while_the_force_stays_up_is_not_a_flipout(hold):
    """The pattern hidden until the end of the video, the object still loaded: an occlusion."""
    n = len(hold.theta_df)
    df = with_gaps(hold.theta_df, lost=[(n - 45, n)])  # the last 1.5 s
    assert detect_flipout(synced_of(hold, df), markers=df) is None
    # from θ alone it looks like a flip-out (documented limit), unless a visible jump is required
    assert detect_flipout(synced_of(hold, df, ft=False), markers=df).method == "theta"
    assert detect_flipout(synced_of(hold, df, ft=False), markers=df, params=FlipoutParams(require_motion=True)) is None
    # a short loss at the end (0.3 s < min_lost_s) is nothing even from θ alone
    df = with_gaps(hold.theta_df, lost=[(n - 9, n)])
    assert detect_flipout(synced_of(hold, df, ft=False), markers=df) is None


def test_no_flipout_when_the_object_settles_or_never_turns(hold, low):
    for sim in (hold, low):
        assert detect_flipout(sim.synced(), markers=sim.theta_df) is None
        assert detect_flipout(sim.synced().assign(normal_N=np.nan)) is None


def test_short_occlusions_are_not_a_flipout(hold, slip):
    n = len(hold.theta_df)
    df = with_gaps(
        hold.theta_df,
        interpolated=[(150, 154), (300, 306)],
        lost=[(200, 212), (400, 405), (n - 2, n)],  # 0.4 s lost and tracked again; 2 lost frames at the end
    )
    assert detect_flipout(synced_of(hold, df), markers=df) is None
    assert detect_flipout(synced_of(hold, df, ft=False), markers=df) is None
    # the same occlusions before a real flip-out do not disturb it
    k = slip.truth["flip_frame"]
    df = with_gaps(slip.theta_df, interpolated=[(150, 154), (k - 30, k - 26)], lost=[(200, 212)])
    fo = detect_flipout(synced_of(slip, df), markers=df)
    assert abs(fo.frame - k) <= 1


def test_a_long_occlusion_resuming_at_the_same_pose_is_not_a_flipout(hold):
    df = with_gaps(hold.theta_df, lost=[(300, 345)])  # 1.5 s hidden, θ unchanged after
    assert detect_flipout(synced_of(hold, df, ft=False), markers=df) is None


def test_flipout_when_the_pattern_is_found_again_elsewhere(slip):
    """After the loss the tracker re-finds the object lying on the table at another angle."""
    k = slip.truth["flip_frame"]
    df = slip.theta_df.copy()
    n = len(df)
    theta = df["theta_deg"].to_numpy().copy()
    status = df["status"].astype(str).to_numpy().copy()
    theta[k + 25 :] = 117.0
    status[k + 25 :] = "tracked"
    df["theta_deg"], df["status"] = theta, pd.Categorical(status, categories=STATUSES)
    assert n - (k + 25) > 10
    fo = detect_flipout(synced_of(slip, df, ft=False), markers=slip.theta_df)
    assert fo.method == "theta" and abs(fo.frame - k) <= 1
    # without marker positions the departure cannot be seen: the last measured frame before the loss
    fo = detect_flipout(synced_of(slip, df, ft=False))
    assert fo.frame == k + 2 and fo.n_wild_frames == 0


def test_force_drop_far_from_the_theta_event_is_noted(slip):
    syn = slip.synced()
    f = syn["normal_N"].to_numpy().copy()
    f[200:] = 0.01  # a drop 9 s too early, as with a wrong video_start
    fo = detect_flipout(syn.assign(normal_N=f), markers=slip.theta_df)
    assert fo.method == "theta" and "check the sync" in fo.note
    assert abs(fo.frame - slip.truth["flip_frame"]) <= 1


def test_flipout_does_not_modify_its_inputs(slip):
    syn = slip.synced()
    a, b = syn.copy(deep=True), slip.theta_df.copy(deep=True)
    detect_flipout(syn, markers=slip.theta_df)
    detect_onset(syn)
    rest_angles(syn, find_plateaus(slip.pressure_log))
    pd.testing.assert_frame_equal(syn, a)
    pd.testing.assert_frame_equal(slip.theta_df, b)


def test_flipout_params_are_checked():
    with pytest.raises(InputError, match="jump_px"):
        FlipoutParams(jump_px=0)
    with pytest.raises(InputError, match="drop_fraction"):
        FlipoutParams(drop_fraction=1.5)
    with pytest.raises(InputError, match="min_lost_frames"):
        FlipoutParams(min_lost_frames=0)


# ---------------------------------------------------------------- plateaus and rest angles


def test_find_plateaus_on_the_staircase(slip):
    pl = find_plateaus(slip.pressure_log)
    truth = [{"start_s": 0.0, "end_s": 2.0, "pressure_bar": 0.0}] + slip.truth["plateaus"]
    last = slip.pressure_log["log_time_s"].iloc[-1]
    assert len(pl) == len(truth)
    for row, tr in zip(pl.itertuples(), truth):
        end = tr["end_s"] if tr is not truth[-1] else last  # the last level holds to the end of the log
        assert row.pressure_bar == pytest.approx(tr["pressure_bar"], abs=0.003)
        assert row.start_s == pytest.approx(tr["start_s"], abs=0.05)
        assert row.end_s == pytest.approx(end, abs=0.05)
    assert list(pl.columns) == ["start_s", "end_s", "pressure_bar", "duration_s", "n_samples"]


def test_find_plateaus_step_held_log_and_spikes():
    t = np.arange(0.0, 12.0, 0.1)
    p = np.select([t < 3, t < 3.3, t < 7, t < 7.1], [0.5, 0.5 + (t - 3) / 0.3 * 0.2, 0.7, 0.8], 0.9)
    p[50] = 3.0  # a one-sample spike inside the 0.7 bar plateau
    pl = find_plateaus(pd.DataFrame({"log_time_s": t[::-1], "pressure_bar": p[::-1]}))  # any order
    assert pl["pressure_bar"].round(3).tolist() == [0.5, 0.7, 0.9]
    assert pl["start_s"].iloc[1] == pytest.approx(3.3, abs=0.11)
    assert pl["end_s"].iloc[1] == pytest.approx(6.9, abs=0.11)
    assert len(find_plateaus(pd.DataFrame({"log_time_s": t, "pressure_bar": p}), min_duration_s=5.0)) == 0
    with pytest.raises(InputError, match="pressure_bar"):
        find_plateaus(pd.DataFrame({"log_time_s": t}))


def _truth_rest(sim: Sim, level: float) -> float:
    for p in sim.truth["plateaus"]:
        if abs(p["pressure_bar"] - level) < 0.02:
            return p["rest_deg"]
    assert abs(level) < 0.02  # the 0 bar plateau before the first step
    return 0.0


@pytest.mark.parametrize("name", ["slip", "slip_neg", "hold"])
def test_rest_angles_match_the_model(name, request):
    sim = request.getfixturevalue(name)
    syn = sim.synced()
    fo = detect_flipout(syn, markers=sim.theta_df)
    ra = rest_angles(syn, find_plateaus(sim.pressure_log), flipout=fo)
    levels = [r.pressure_bar for r in ra]
    # every plateau that is inside the video and ends before the flip-out, none after
    expect = [
        p["pressure_bar"] for p in sim.truth["plateaus"]
        if p["end_s"] - 0.5 * (p["end_s"] - p["start_s"]) >= sim.truth["video_start_s"]
        and (fo is None or p["end_s"] < sim.truth["slip_time_s"])
        and p["end_s"] <= syn["log_time_s"].iloc[-1]
    ]
    assert levels == pytest.approx(expect, abs=0.01)
    assert any(r.theta_deg != 0 and abs(r.theta_deg) > 10 for r in ra)
    for r in ra:
        assert abs(abs(r.theta_deg) - _truth_rest(sim, r.pressure_bar)) < 0.3
        assert r.normal_N == pytest.approx(N_PER_BAR * r.pressure_bar, abs=0.05) or abs(r.theta_deg) > 1
        assert r.preload_N is None  # filled by the model comparison, not the detector
        assert r.theta_spread_deg < 0.2 and abs(r.theta_drift_deg) < 0.1
        assert r.start_time_s == pytest.approx(r.start_s - sim.truth["video_start_s"])
        assert r.n_frames >= 0.5 * 30 * 0.5 * (r.end_s - r.start_s) * 0.9
    json.dumps([r.to_dict() for r in ra])


def test_rest_angles_exclusions(slip):
    syn = slip.synced()
    pl = find_plateaus(slip.pressure_log)
    fo = detect_flipout(syn)
    n_all = len(rest_angles(syn, pl))
    n_before = len(rest_angles(syn, pl, flipout=fo))
    assert n_before == n_all  # the flip-out plateau's settle window is after the video anyway ...
    # ... but with the flip-out moved 5 s earlier, the plateaus ending after it go
    early = dataclasses.replace(fo, slip_time_s=fo.slip_time_s - 5.0)
    kept = rest_angles(syn, pl, flipout=early)
    assert kept and all(r.end_s <= early.slip_time_s + slip.truth["video_start_s"] for r in kept)
    assert len(kept) < n_before
    # a plateau whose settle window is mostly lost is left out
    r0 = rest_angles(syn, pl)[-1]
    w = (syn["log_time_s"] >= r0.window_start_s) & (syn["log_time_s"] <= r0.end_s)
    idx = np.flatnonzero(w.to_numpy())
    df = with_gaps(slip.theta_df, lost=[(idx[0], idx[0] + int(0.7 * idx.size))])
    left = rest_angles(synced_of(slip, df), pl)
    assert r0.plateau not in [r.plateau for r in left]
    # no sync: an error, not a silent result
    with pytest.raises(InputError, match="log_time_s"):
        rest_angles(syn.assign(log_time_s=np.nan), pl)


# ---------------------------------------------------------------- accuracy study (python tests/test_events.py)


def accuracy_study(n: int = 100, seed: int = 0, *, fast: bool = False) -> dict:
    """Error distributions of the detectors on ``n`` random simulated slip experiments (quoted in docs/events.md).

    Random ``video_start`` in [0.5, 6] s (random frame phase), plateau
    durations uniform in [2.5, 4] s, random noise seed and turn direction,
    0..3 wild frames before the loss.  ``fast``: the last level drawn from
    3.3-4.0 bar (6.6-8 N: a step well past the slip preload), inertia 60,
    150 or 300 kg mm^2 and valve ramps of 20-200 ms, so that the final step
    turns the object quickly before it slips.  Flip-out with the raw F/T
    log and from the video alone; errors against the model's slip (frame,
    time, θ at the slip), rest angles against ``rest_angle_deg``.
    """
    rng = np.random.default_rng(seed)
    acc: dict[str, list] = {k: [] for k in (
        "onset_frame", "flip_frame_ft", "flip_frame_video", "theta_at_slip_ft", "theta_at_slip_video",
        "theta_at_slip_video_departure_seen", "slip_time_ft_ms", "slip_time_video_ms", "rest_deg", "fast",
        "theta_u_covered_ft", "theta_u_covered_video", "rest_deg_unsettled")}
    for _ in range(n):
        levels = SLIP_LEVELS
        kw = {}
        if fast:
            levels = SLIP_LEVELS[:-1] + (float(rng.uniform(3.3, 4.0)),)
            kw = dict(dyn=Dynamics(float(rng.choice([60.0, 150.0, 300.0])), 1.0),
                      ramp_s=float(rng.choice([0.02, 0.05, 0.1, 0.2])))
        durs = tuple(float(x) for x in rng.uniform(2.5, 4.0, len(levels)))
        sim = simulate_tracked_run(
            levels, durs, seed=int(rng.integers(1 << 30)), video_start_s=float(rng.uniform(0.5, 6.0)),
            sign=float(rng.choice([-1.0, 1.0])), n_wild=int(rng.integers(0, 4)), **kw,
        )
        syn = sim.synced()
        t = sim.truth
        k = t["flip_frame"]
        rates = np.abs(np.diff(sim.theta_df["theta_deg"].to_numpy()[k - 2 : k + 1]))
        acc["fast"].append(bool((rates >= 2.0).all()))
        acc["onset_frame"].append(detect_onset(syn).frame - t["onset_frame"])
        fo = detect_flipout(syn, markers=sim.theta_df, ft_log=sim.ft_log)
        fv = detect_flipout(syn.assign(normal_N=np.nan), markers=sim.theta_df)
        truth_th = abs(t["slip_theta_deg"])
        for key, f in (("ft", fo), ("video", fv)):
            acc[f"flip_frame_{key}"].append(f.frame - k)
            e = np.nan if f.angle_deg is None else abs(f.angle_deg) - truth_th
            acc[f"theta_at_slip_{key}"].append(e)
            acc[f"slip_time_{key}_ms"].append(1e3 * (f.slip_log_time_s - t["slip_time_s"]))
            u = f.theta_at_slip_uncertainty_deg
            acc[f"theta_u_covered_{key}"].append(bool(u is not None and abs(e) <= 2 * u + 0.05))
        acc["theta_at_slip_video_departure_seen"].append(
            abs(fv.angle_deg) - truth_th if fv.n_wild_frames >= 2 and fv.angle_deg is not None else np.nan)
        for r in rest_angles(syn, find_plateaus(sim.pressure_log), flipout=fo):
            (acc["rest_deg"] if r.settled else acc["rest_deg_unsettled"]).append(
                abs(r.theta_deg) - _truth_rest(sim, r.pressure_bar))

    def dist(x):
        x = np.asarray(x, dtype=float)
        x = x[np.isfinite(x)]
        a = np.abs(x)
        return {"n": int(x.size), "mean": round(float(x.mean()), 3), "median_abs": round(float(np.median(a)), 3),
                "p95_abs": round(float(np.percentile(a, 95)), 3), "max_abs": round(float(a.max()), 3),
                "exact": round(float(np.mean(x == 0)), 3)}

    fast_mask = np.asarray(acc["fast"])
    out = {"n": n, "fast_final_steps (>= 2 deg/frame for 2 frames)": int(fast_mask.sum())}
    for key in ("onset_frame", "flip_frame_ft", "flip_frame_video", "theta_at_slip_ft", "theta_at_slip_video",
                "theta_at_slip_video_departure_seen", "slip_time_ft_ms", "slip_time_video_ms"):
        out[key] = dist(acc[key])
        if fast_mask.any():
            out[key + " [fast only]"] = dist(np.asarray(acc[key], float)[fast_mask])
    for key in ("theta_u_covered_ft", "theta_u_covered_video"):
        out[key] = round(float(np.mean(acc[key])), 3)
    out["rest_deg (settled plateaus)"] = dist(acc["rest_deg"])
    out["rest_deg (flagged settled = False)"] = dist(acc["rest_deg_unsettled"]) if acc["rest_deg_unsettled"] else {}
    return out


if __name__ == "__main__":  # pragma: no cover
    import sys

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    for fast in (False, True):
        print("fast final steps" if fast else "the default staircase")
        for k, v in accuracy_study(n, fast=fast).items():
            print(f"  {k}: {v}")
