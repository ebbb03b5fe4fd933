"""Every documented class of bad-input message, reached and read back as one line.

Built from the raise sites no other test reached (``python -m tests.raise_sites`` on a coverage run
of the suite, see tests/raise_sites.py): each case calls the public function or constructor the way
a user would get it wrong and asserts the exact one-line message the docs promise -- the thing named
(field, option, file), the value received and what was expected.
"""

from __future__ import annotations

import dataclasses
import datetime as dt

import numpy as np
import pytest

from rotrack.analysis.simulate import SAMPLE_SPEC, ExperimentSpec, LogStyle, simulate_experiment
from rotrack.errors import InputError
from rotrack.tracker import artificial as A
from rotrack.tracker.video import check_frame_times, write_video

SPEC = A.SceneSpec(width=160, height=120, object_radius_px=40.0, marker_offsets_px=(0.0, 20.0, 32.0),
                   marker_radius_px=3.0)
IMG = np.zeros((64, 64, 3), np.uint8)


def one_line_error(call) -> str:
    with pytest.raises(InputError) as exc:
        call()
    msg = str(exc.value)
    assert "\n" not in msg and "\r" not in msg and "np.float64" not in msg, msg
    return msg


# ---------------------------------------------------------------- scene specs and scene functions:
# "<name> = <value> is invalid: expected <what>"

SCENE_CASES = [
    (lambda: A.LookAlike(10.0, 0.0, attached="yes"), "LookAlike.attached = 'yes' is invalid: expected True or False"),
    (lambda: A.LookAlike(10.0, 0.0, shown_s=3.0), "LookAlike.shown_s = 3.0 is invalid: expected (first_s, last_s)"),
    (lambda: A.SceneSpec(marker_offsets_px=("a", 5)), "SceneSpec.marker_offsets_px = ('a', 5) is invalid: "
                                                      "expected a tuple of numbers"),
    (lambda: A.SceneSpec(distractors=1), "SceneSpec.distractors = 1 is invalid: expected True or False"),
    (lambda: A.marker_positions(SPEC, np.zeros((2, 2)), (0, 0)),
     "theta_deg = an array of shape (2, 2) is invalid: expected a number or a 1-D array (T,)"),
    (lambda: A.marker_positions(SPEC, 0.0, (0, 0, 0)),
     "centre_xy = an array of shape (3,) is invalid: expected shape (2,) for a scalar theta_deg"),
    (lambda: A.marker_positions(SPEC, np.zeros(4), np.zeros((3, 2))),
     "centre_xy = an array of shape (3, 2) is invalid: expected shape (2,) or (4, 2)"),
    (lambda: A.render_frame(SPEC, 0.0, (80, 60), occluded=5),
     "occluded = 5 is invalid: expected a sequence of marker indices"),
    (lambda: A.render_frame(SPEC, float("nan"), (80, 60)),
     "theta_deg = nan is invalid: expected a finite number or a 1-D array of sub-frame poses"),
    (lambda: A.render_frame(SPEC, 0.0, (80, 60), grip_xy=(1, 2, 3)), "grip_xy = (1, 2, 3) is invalid: expected finite"),
    (lambda: A.render_frames([], spec=SPEC), "theta_deg = an array of shape (0,) is invalid: expected a finite 1-D"),
    (lambda: A.render_frames(np.zeros(3), spec=SPEC, centre_xy=np.zeros((2, 2))),
     "centre_xy = an array of shape (2, 2) is invalid: expected finite px of shape (2,) or (3, 2)"),
    (lambda: A.render_frames(np.zeros(3), spec=SPEC, occlusions=7),
     "occlusions = 7 is invalid: expected a sequence of (marker_index, first_frame, last_frame)"),
    (lambda: A.render_frames(np.zeros(3), spec="big"), "spec = a str is invalid: expected a SceneSpec"),
    (lambda: A.smooth_step_theta(5, steps=[1.0]), "steps = [1.0] is invalid: expected a sequence of (t_s, theta_deg)"),
    (lambda: A.smooth_step_theta(5, steps=[(2.0, 1.0), (1.0, 3.0)]),
     "steps = [(2.0, 1.0), (1.0, 3.0)] is invalid: expected finite (t_s, theta_deg) pairs with non-decreasing t_s"),
]


@pytest.mark.parametrize("call, message", SCENE_CASES, ids=[m.split(" =")[0] + f"-{i}" for i, (_, m) in
                                                             enumerate(SCENE_CASES)])
def test_scene_messages(call, message):
    assert one_line_error(call).startswith(message)


# ---------------------------------------------------------------- the video writer

WRITER_CASES = [
    (lambda p: check_frame_times([0.0, float("inf")]),
     "times_s = non-finite or negative times is invalid: expected finite times >= 0 s"),
    (lambda p: write_video(p, [IMG], codec="av1", preset="warp"), "preset = 'warp' is invalid: expected 0..13 or one of"),
    (lambda p: write_video(p, [IMG] * 2, times_s=[0.0, 1e-6]),
     "times_s = times closer than 1/90000 s is invalid: expected times distinct at 90 kHz"),
    (lambda p: write_video(p, [IMG], creation_time="2026-01-01"),
     "creation_time = '2026-01-01' is invalid: expected a datetime"),
    (lambda p: write_video(p, [np.zeros((64, 64), np.float32)]),
     "frames[0] = a float32 array of shape (64, 64) is invalid: expected uint8 BGR of shape (H, W, 3)"),
]


@pytest.mark.parametrize("call, message", WRITER_CASES, ids=[f"writer-{i}" for i in range(len(WRITER_CASES))])
def test_video_writer_messages(call, message, tmp_path):
    assert one_line_error(lambda: call(tmp_path / "v.mp4")).startswith(message)
    assert list(tmp_path.iterdir()) == []          # nothing half-written


# ---------------------------------------------------------------- generated experiments

SIM_CASES = [
    (lambda: LogStyle(decimal=";", sep=","), "LogStyle.decimal = ';' is invalid: expected '.' or ','"),
    (lambda: LogStyle(skip="both"), "LogStyle.skip = 'both' is invalid: expected 'skip_rows' or 'comment'"),
    (lambda: ExperimentSpec(pressures_bar=()), "ExperimentSpec.pressures_bar = () is invalid: expected at least one"),
    (lambda: ExperimentSpec(preset="warp"), "ExperimentSpec.preset = 'warp' is invalid: expected one of ultrafast"),
    (lambda: ExperimentSpec(ft_normal="tz"), "ExperimentSpec.ft_normal = 'tz' is invalid: expected 'fx', 'fy' or 'fz'"),
    (lambda: ExperimentSpec(ft_normal_sign=2.0), "ExperimentSpec.ft_normal_sign = 2.0 is invalid: expected 1.0 or -1.0"),
    (lambda: ExperimentSpec(pressure_log=LogStyle(columns=("a", "b"))),
     "ExperimentSpec.pressure_log.columns = ('a', 'b') is invalid: expected one pressure column"),
    (lambda: ExperimentSpec(ft_log=LogStyle(columns=("fx",))),
     "ExperimentSpec.ft_log.columns = ('fx') is invalid: expected six names (fx fy fz tx ty tz)"),
    (lambda: ExperimentSpec(sync_mode="manual"),
     "ExperimentSpec.sync_mode = 'manual' is invalid: expected one of 'fixed', 'metadata', 'auto'"),
    (lambda: ExperimentSpec(occlusions_s=((1, 2.0),)),
     "ExperimentSpec.occlusions_s = (1, 2.0) is invalid: expected (dot index, first_s, last_s)"),
    (lambda: ExperimentSpec.random(-3), "seed = -3 is invalid: expected an integer >= 0"),
]


@pytest.mark.parametrize("call, message", SIM_CASES, ids=[f"sim-{i}" for i in range(len(SIM_CASES))])
def test_experiment_spec_messages(call, message):
    assert one_line_error(call).startswith(message)


def test_a_video_that_starts_after_the_end_or_the_slip_is_refused(tmp_path):
    late = dataclasses.replace(SAMPLE_SPEC, video_start_s=30.0)            # the run ends at 18 s
    msg = one_line_error(lambda: simulate_experiment(tmp_path / "a", late, video=False))
    assert msg.startswith("ExperimentSpec.video_start_s = 30.0 is invalid: expected a time before the video's end")
    after_slip = dataclasses.replace(SAMPLE_SPEC, video_start_s=15.5, after_slip_s=1.0)   # slip at 15.23 s
    msg = one_line_error(lambda: simulate_experiment(tmp_path / "b", after_slip, video=False))
    assert msg.startswith("ExperimentSpec.video_start_s = 15.5 is invalid: expected a time before the slip at 15.227 s")
    assert not (tmp_path / "a" / "truth.json").exists() and not (tmp_path / "b" / "truth.json").exists()


def test_iso_sync_without_epoch_is_refused_and_epoch_needs_no_more():
    assert one_line_error(lambda: ExperimentSpec(sync_mode="metadata")).startswith(
        "ExperimentSpec.sync_mode = 'metadata' is invalid")
    ok = ExperimentSpec(sync_mode="metadata", log_epoch=dt.datetime(2026, 3, 4, 10, 15, 2))
    assert ok.sync == "metadata"
