"""The tracker against known θ(t) rendered into real H.264 video."""

from __future__ import annotations

import cv2
import numpy as np
import pandas as pd
import pytest

from rotrack.errors import InputError
from tests.helpers import SMALL, ramp, realdata
from rotrack.tracker import artificial as A
from rotrack.tracker.colour import PRESETS, parse_colour
from rotrack.tracker.detect import BlobGate, find_blobs
from rotrack.tracker.pattern import rigid_fit
from rotrack.tracker.track import TrackParams, track_video


def errors(df: pd.DataFrame, truth: pd.DataFrame, status="tracked") -> np.ndarray:
    ok = (df["status"] == status).to_numpy()
    return (df["theta_deg"] - truth["theta_deg"]).to_numpy()[ok]


def test_rigid_fit_recovers_rotation_and_ccw_sign():
    rng = np.random.default_rng(3)
    ref = rng.uniform(-50, 50, (4, 2))
    th = np.radians(33.0)
    rot = np.array([[np.cos(th), np.sin(th)], [-np.sin(th), np.cos(th)]])  # CCW on screen
    cur = ref @ rot.T + [100.0, 40.0]
    theta, t, res = rigid_fit(ref, cur)
    assert np.degrees(theta) == pytest.approx(33.0, abs=1e-9)
    assert res == pytest.approx(0.0, abs=1e-9)
    # a point to the right of the centre moves up on screen (y decreases) for CCW
    assert (rot @ [10.0, 0.0])[1] < 0


def test_720p_red_fingers_noise_crf24_within_budget(scene_dir):
    """The issue's accuracy case, shortened: 720p, red fingers, σ=5, CRF 24."""
    n = 150
    theta = A.smooth_step_theta(n, steps=[(1.0, 6.0), (2.0, 17.0), (3.0, 31.0), (4.0, 44.0)], fps=30.0, tau_s=0.25)
    spec = A.SceneSpec(fingers="red", noise_sigma=5.0)
    path = scene_dir / "red720.mp4"
    truth = A.render_video(path, theta, spec=spec, fps=30.0, crf=24, seed=11)
    df, summary = track_video(path)
    err = errors(df, truth)
    assert summary.n_dots == 3
    assert (df["status"] == "tracked").mean() >= 0.995
    assert np.sqrt(np.mean(err**2)) <= 0.1
    assert np.max(np.abs(err)) <= 0.5
    # the dots are measured where they were drawn; the dark stick touching a
    # dot pulls its brightness centroid up to ~0.6 px along the stick (rigid)
    for i in range(3):
        d = np.hypot(df[f"m{i}_x_px"] - truth[f"m{i}_x_px"], df[f"m{i}_y_px"] - truth[f"m{i}_y_px"])
        assert np.nanmedian(d) < 0.75


def test_many_turns_unwrapped_and_direction(scene_dir):
    n = 160
    theta = -ramp(n, 900.0)  # clockwise, 2.5 turns, up to ~8 deg/frame
    path = scene_dir / "turns.mp4"
    truth = A.render_video(path, theta, spec=SMALL, fps=30.0, seed=2)
    df, _ = track_video(path)
    err = errors(df, truth)
    assert (df["status"] == "tracked").all()
    assert np.max(np.abs(err)) < 0.5
    assert df["theta_deg"].iloc[-1] == pytest.approx(-900.0, abs=0.5)


def test_variable_frame_rate_times_come_from_pts(scene_dir):
    rng = np.random.default_rng(5)
    dt = rng.choice([1 / 30, 1 / 60, 1 / 24], size=59)
    times = np.round(np.concatenate([[0.0], np.cumsum(dt)]) * 90000) / 90000
    theta = ramp(60, 20.0)
    path = scene_dir / "vfr.mp4"
    A.render_video(path, theta, spec=SMALL, times_s=times, seed=4)
    df, _ = track_video(path)
    np.testing.assert_allclose(df["time_s"], times, atol=1e-6)
    assert not np.allclose(np.diff(df["time_s"]), np.diff(df["time_s"]).mean(), atol=1e-4)


def test_hidden_dot_three_dot_pattern_keeps_tracking(scene_dir):
    n = 60
    theta = ramp(n, 25.0)
    path = scene_dir / "occl3.mp4"
    truth = A.render_video(path, theta, spec=SMALL, fps=30.0, occlusions=[(2, 20, 35)], seed=6)
    df, _ = track_video(path)
    hidden = df["frame"].between(20, 35)
    assert (df["status"] == "tracked").all()
    assert (df.loc[hidden, "dots_used"] == 2).all()
    assert df.loc[hidden, "m2_x_px"].isna().all()
    assert np.max(np.abs(errors(df, truth))) < 0.5


def test_two_dot_pattern_short_gap_interpolated_long_gap_lost(scene_dir):
    spec = A.SceneSpec(width=640, height=480, object_radius_px=120.0, marker_offsets_px=(0.0, 80.0),
                       marker_radius_px=6.0)
    n = 90
    theta = ramp(n, 30.0)
    path = scene_dir / "occl2.mp4"
    truth = A.render_video(path, theta, spec=spec, fps=30.0, occlusions=[(1, 20, 23), (1, 50, 65)], seed=7)
    df, _ = track_video(path, TrackParams(max_gap_frames=6))
    st = df["status"]
    assert (st[df["frame"].between(20, 23)] == "interpolated").all()
    assert (st[df["frame"].between(50, 65)] == "lost").all()
    assert df.loc[st == "lost", "theta_deg"].isna().all()  # never an invented value
    assert (st[~df["frame"].between(20, 23) & ~df["frame"].between(50, 65)] == "tracked").all()
    interp = df[st == "interpolated"]
    assert np.max(np.abs(interp["theta_deg"] - truth.loc[interp.index, "theta_deg"])) < 0.5
    # tracking resumes after the long gap with the right angle
    assert np.max(np.abs(errors(df, truth))) < 0.5


def test_drift_and_flyout_become_lost_not_invented(scene_dir):
    n = 90
    theta = ramp(n, 40.0)
    centre = np.column_stack([320 + np.linspace(0, 15, n), 240 + np.linspace(0, -8, n)])
    theta, centre = A.flyout(theta, centre, start_frame=70, fps=30.0)
    path = scene_dir / "flyout.mp4"
    truth = A.render_video(path, theta, spec=SMALL, fps=30.0, centre_xy=centre, seed=8, release_frame=70)
    df, _ = track_video(path)
    before = df["frame"] <= 70  # 70: the last frame at rest
    assert (df.loc[before, "status"] == "tracked").all()
    assert np.max(np.abs(errors(df[before], truth[before]))) < 0.5
    gone = ~truth["in_frame"]
    assert gone.any()
    assert (df.loc[gone, "status"] == "lost").all()
    # no wild values on the frames of the flight itself
    tracked_after = df[~before & (df["status"] == "tracked")]
    assert np.all(np.abs(tracked_after["theta_deg"] - truth.loc[tracked_after.index, "theta_deg"]) < 1.0)


@pytest.mark.parametrize("fingers,marker_bgr,colour", [("blue", (40, 190, 40), "green"), ("red", (200, 110, 30), "blue")])
def test_other_presets(scene_dir, fingers, marker_bgr, colour):
    spec = A.SceneSpec(width=640, height=480, object_radius_px=120.0, marker_offsets_px=(0.0, 50.0, 92.0),
                       marker_radius_px=6.0, marker_bgr=marker_bgr, fingers=fingers)
    theta = ramp(40, 15.0)
    path = scene_dir / f"{colour}.mp4"
    truth = A.render_video(path, theta, spec=spec, fps=30.0, seed=9)
    df, s = track_video(path, TrackParams(colour=parse_colour(colour)))
    assert s.n_dots == 3 and (df["status"] == "tracked").all()
    assert np.max(np.abs(errors(df, truth))) < 0.3


def test_dark_dots_on_light_body(scene_dir):
    spec = A.SceneSpec(width=640, height=480, object_radius_px=120.0, marker_offsets_px=(0.0, 75.0),
                       marker_radius_px=5.0, marker_bgr=(25, 25, 25), stick_bgr=(215, 215, 210),
                       fingers=None, distractors=False)
    theta = ramp(40, -60.0)
    path = scene_dir / "dark.mp4"
    truth = A.render_video(path, theta, spec=spec, fps=30.0, seed=10)
    df, s = track_video(path, TrackParams(colour=PRESETS["dark"]))
    assert s.n_dots == 2 and (df["status"] == "tracked").all()
    assert np.max(np.abs(errors(df, truth))) < 0.3


def test_red_fingers_tape_and_cable_are_not_candidates():
    img = A.render_frame(A.SceneSpec(fingers="red", distractors=True, noise_sigma=0), 0.0, (640, 360))
    blobs = find_blobs(img, PRESETS["red"], BlobGate(2.0, 28.8))
    truth = A.marker_positions(A.SceneSpec(), 0.0, (640, 360))
    assert len(blobs) == 3
    d = np.hypot(*(blobs.xy[:, None, :] - truth[None, :, :]).transpose(2, 0, 1)).min(axis=1)
    assert np.all(d < 0.3)


def test_no_pattern_is_a_clear_error(scene_dir):
    spec = A.SceneSpec(width=320, height=240, object_radius_px=60.0, marker_offsets_px=(0.0, 30.0),
                       marker_radius_px=4.0, fingers=None, distractors=False, marker_bgr=(215, 215, 210))
    path = scene_dir / "blank.mp4"
    A.render_video(path, np.zeros(20), spec=spec, fps=30.0)
    with pytest.raises(InputError, match=r"blank\.mp4: no marker pattern"):
        track_video(path)


def test_roi_outside_frame_and_roi_restricts_search(scene_dir):
    path = scene_dir / "roi.mp4"
    A.render_video(path, ramp(20, 5.0), spec=SMALL, fps=30.0)
    with pytest.raises(InputError, match=r"--roi: 600,400,100,100 is outside the 640x480 frame"):
        track_video(path, TrackParams(roi=(600, 400, 100, 100)))
    with pytest.raises(InputError, match="no marker pattern"):
        track_video(path, TrackParams(roi=(0, 0, 100, 100)))  # the pattern is not in there
    df, s = track_video(path, TrackParams(roi=(200, 100, 240, 240)))
    assert s.n_tracked == 20


def test_real_pivot_disc_dark_dots():
    """Real footage: a spun paper disc with a dark centre dot and a dark off-centre dot."""
    path = realdata("phystrack_pivot_disc", "R1.MP4")
    df, s = track_video(path, TrackParams(colour=PRESETS["dark"]))
    assert s.n_dots == 2
    assert s.tracked_fraction >= 0.95
    spacing = np.hypot(df["m0_x_px"] - df["m1_x_px"], df["m0_y_px"] - df["m1_y_px"]).dropna()
    assert spacing.std() <= 2.0
    turns = (df["theta_deg"].max() - df["theta_deg"].min()) / 360
    assert 9.0 <= turns <= 10.5
    # the spin decays smoothly once the hand lets go: no frame-to-frame jumps
    w = np.diff(df["theta_deg"].to_numpy())
    assert np.max(np.abs(np.diff(w))) < 2.0


def test_point_map_measures_theta_in_the_mapped_plane(scene_dir):
    """The camera sees the object's plane stretched 1.5:1 in y; θ mapped back to the plane is the true θ.

    The rendered frames are stretched (so the image angles are bent and the
    pattern is not rigid in the image); the point map undoes the stretch
    (the pattern is rigid in the plane, as with a tilted camera).
    """
    theta = ramp(40, 60.0)
    truth, frames = A.render_frames(theta, spec=SMALL, fps=30.0, seed=12)
    path = scene_dir / "pm.mp4"
    A.write_video(path, (cv2.resize(f, (640, 720), interpolation=cv2.INTER_LINEAR) for f in frames), fps=30.0)
    df_img, _ = track_video(path)
    unstretch = np.array([1.0, 1.0 / 1.5])
    df_pl, _ = track_video(path, TrackParams(point_map=lambda xy: (xy + 0.5) * unstretch - 0.5))
    # in the stretched image the stick (pointing up at θ = 0) turns by atan2(1.5 sin, cos) - 90°
    ang = np.radians(theta) + np.radians(90.0)
    bent = np.degrees(np.unwrap(np.arctan2(1.5 * np.sin(ang), np.cos(ang)))) - 90.0
    assert (df_pl["status"] == "tracked").all()
    assert np.max(np.abs(df_pl["theta_deg"] - theta)) < 0.3
    # in the image the pattern is not rigid (its residual grows as it turns): where the image
    # fit is believed at all, its angle follows the bent one, far from θ
    ok = (df_img["status"] == "tracked").to_numpy()
    assert np.max(np.abs(df_img["theta_deg"].to_numpy()[ok] - bent[ok])) < 3.0
    assert np.max(np.abs(bent - theta)) > 10  # the stretch really bends the image angles
