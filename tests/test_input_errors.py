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
import pandas as pd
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


# ---------------------------------------------------------------- calibration (camera, plane, pull, logs, friction,
# stiffness): one test per message class; the cases are the raise sites no other test reached

def _camera_dict():
    from rotrack.calibration.camera import CameraModel

    m = CameraModel((1280, 720), ((900.0, 0.0, 640.0), (0.0, 900.0, 360.0), (0.0, 0.0, 1.0)), (0.0,) * 5,
                    0.1, 10, 0, (9, 6, 25.0), "x")
    return m.to_dict()


def _plane_dict():
    from rotrack.calibration.plane import plane_from_ellipse_params

    return plane_from_ellipse_params((640, 360), (300, 200), 10.0, radius_mm=40.0).to_dict()


def test_calibration_file_fields(tmp_path):
    """camera.json / plane.json: "<file>: field '<name>': expected <what>"."""
    from rotrack.calibration.camera import CameraModel
    from rotrack.calibration.plane import PlaneMap

    cam, pl = _camera_dict(), _plane_dict()
    cases = [
        (lambda: CameraModel.from_dict({**cam, "image_size_px": [0, 5]}, "camera.json"),
         "camera.json: field 'image_size_px': expected [width, height], positive integers"),
        (lambda: CameraModel.from_dict({**cam, "camera_matrix": [[1, 2]]}, "camera.json"),
         "camera.json: field 'camera_matrix': expected an array of shape (3, 3) (finite), got [[1, 2]]"),
        (lambda: CameraModel.from_dict({**cam, "dist_coeffs": [1, 2, 3]}, "camera.json"),
         "camera.json: field 'dist_coeffs': expected 4, 5, 8, 12 or 14 numbers"),
        (lambda: CameraModel.from_dict({**cam, "board": 5}, "camera.json"),
         "camera.json: field 'board' missing or not an object {cols, rows, square_mm}"),
        (lambda: CameraModel.from_dict([1, 2], "camera.json"), "camera.json: expected a JSON object"),
        (lambda: PlaneMap.from_dict({**pl, "method": "magic"}, "plane.json"),
         "plane.json: field 'method' is 'magic', expected 'points' or 'ellipse'"),
        (lambda: PlaneMap.from_dict({**pl, "units": "inch"}, "plane.json"),
         "plane.json: field 'units' is 'inch', expected 'mm' or 'px'"),
        (lambda: PlaneMap.from_dict({**pl, "homography": [[0, 0, 0], [0, 0, 0], [0, 0, 1]]}, "plane.json"),
         "plane.json: field 'homography': singular matrix"),
        (lambda: PlaneMap.from_dict({**pl, "ellipse": 5}, "plane.json"),
         "plane.json: field 'ellipse': expected an object or null"),
        (lambda: PlaneMap.from_dict({**pl, "ellipse": {**pl["ellipse"], "axes_px": [-1, 2]}}, "plane.json"),
         "plane.json: field 'ellipse.axes_px': expected two positive lengths"),
    ]
    for call, message in cases:
        assert one_line_error(call) == message


def test_images_and_points_handed_in():
    """Arrays of the wrong kind: "<source>: image has dtype ..., expected uint8", "... must have shape (N, 2)"."""
    from rotrack.calibration.camera import calibrate_camera
    from rotrack.calibration.plane import plane_from_ellipse, plane_from_ellipse_params, plane_from_points

    grey = np.zeros((20, 20), np.uint8)
    cases = [
        (lambda: calibrate_camera([np.zeros((20, 20), np.float32)], board=(9, 6), square_mm=25),
         "images: image 0 has dtype float32, expected uint8"),
        (lambda: calibrate_camera([np.zeros((20, 20, 4), np.uint8)], board=(9, 6), square_mm=25),
         "images: image 0 has shape (20, 20, 4), expected (H, W) or (H, W, 3)"),
        (lambda: calibrate_camera([grey], board=(1, 6), square_mm=25),
         "board: got (1, 6), expected (cols, rows) inner corners, integers >= 2"),
        (lambda: calibrate_camera([grey], board=(6, 6), square_mm=25),
         "board: got (6, 6); use a board with different counts of inner corners per row and column"),
        (lambda: plane_from_ellipse(np.zeros((20, 20), np.float32)), "image: image has dtype float32, expected uint8"),
        (lambda: plane_from_ellipse(np.zeros((20, 20, 2), np.uint8)),
         "image: image has shape (20, 20, 2), expected (H, W, 3) BGR or (H, W) grey"),
        (lambda: plane_from_ellipse(grey, near_xy=(1, 2, 3)), "image: near_xy must be (x, y) px"),
        (lambda: plane_from_points([[0, 0, 0]] * 4, [[0, 0]] * 4),
         "plane points: image_xy must have shape (N, 2), got (4, 3)"),
        (lambda: plane_from_points([["a", "b"]] * 4, [[0, 0]] * 4), "plane points: image_xy must be numbers, shape (N, 2)"),
        (lambda: plane_from_ellipse_params(("a", 1), (1, 2), 0.0),
         "ellipse: expected center (x, y), axes (w, h), angle_deg numbers"),
        (lambda: plane_from_ellipse_params((1, 1), (-1, 2), 0.0),
         "ellipse: ellipse needs a finite centre, positive axes and a finite angle"),
    ]
    for call, message in cases:
        assert one_line_error(call).startswith(message)


def test_folders_and_files_that_are_not_what_was_asked_for(tmp_path):
    """"<path>: not a folder (of images)", "no images (...) in this folder", "not a readable image/video"."""
    from rotrack.calibration.camera import frames_from_images, frames_from_video
    from rotrack.calibration.pull import simulate_pull_logs

    (tmp_path / "empty").mkdir()
    text = tmp_path / "x.txt"
    text.write_text("hello")
    cases = [
        (lambda: list(frames_from_images(tmp_path / "empty")),
         f"{tmp_path / 'empty'}: no images (.png, .jpg, .jpeg, .tif, .tiff, .bmp) in this folder"),
        (lambda: list(frames_from_images([text])), f"{text}: not a readable image"),
        (lambda: list(frames_from_images(text)), f"{text}: not a folder of images"),
        (lambda: list(frames_from_video(text)), f"{text}: not a readable video"),
        (lambda: simulate_pull_logs(text), f"{text}: not a folder"),
    ]
    for call, message in cases:
        assert one_line_error(call).startswith(message)


@pytest.mark.parametrize("rows, message", [
    ("1,0.5,10,0,1\n1,0.6,10,2,3\n", "line 3, column 'run': run 1 appears twice"),
    ("1,-0.5,10,0,1\n", "line 2, column 'pressure_bar': negative pressure -0.5"),
    ("1,0.5,10,3,1\n", "line 2: end_s 1 <= start_s 3"),
    ("1,0.5,10,3,\n", "line 2: missing value (empty) in column 'end_s' (run end)"),
    ("1.5,0.5,10,0,1\n", "line 2, column 'run': 1.5 is not a run number (1, 2, ...)"),
])
def test_run_table_rows(rows, message, tmp_path):
    """Run tables: "<file>: line N[, column 'C']: <what is wrong>"."""
    from rotrack.calibration.pull import read_pull_runs

    path = tmp_path / "runs.csv"
    path.write_text("run,pressure_bar,offset_mm,start_s,end_s\n" + rows)
    assert one_line_error(lambda: read_pull_runs(path)) == f"{path}: {message}"


def test_result_tables(tmp_path):
    """Tables rotrack writes and reads back: a missing column, a value out of range."""
    from rotrack.calibration.fingertable import write_finger_table
    from rotrack.calibration.pull import read_pull_table, write_pull_table

    pt = tmp_path / "pull.csv"
    pt.write_text("offset_mm,pressure_bar,pull_N,pull_std_N,n_runs\n10,0.5,-1,0.1,3\n")
    assert one_line_error(lambda: read_pull_table(pt)) == f"{pt}: column 'pull_N': negative pull force"
    assert one_line_error(lambda: write_pull_table(pd.DataFrame({"a": [1]}), tmp_path / "p.csv")) == \
        "write_pull_table: no column 'offset_mm'"
    assert one_line_error(lambda: write_finger_table(pd.DataFrame({"a": [1]}), tmp_path / "f.csv")).startswith(
        f"{tmp_path / 'f.csv'}: the table has no column 'offset_mm'; a finger table needs offset_mm, pressure_bar")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pull.csv"]


def test_parameter_objects_of_the_wrong_type_or_value(tmp_path):
    """"params: expected a <Class>, got <type>" and "<Class>.<field> = <value> is invalid: expected <what>"."""
    from rotrack.calibration.friction import measure_friction
    from rotrack.calibration.pauses import StiffnessParams
    from rotrack.calibration.pull import PullParams, PullSession, load_pull, pull_runs
    from rotrack.calibration.stiffness import analyse_stiffness

    empty = pd.DataFrame()
    cases = [
        (lambda: measure_friction(empty, empty, params=3), "params: expected a FrictionParams, got int"),
        (lambda: analyse_stiffness(empty, empty, params=3), "params: expected a StiffnessParams, got int"),
        (lambda: pull_runs(empty, tmp_path / "r.csv", params=3), "params: expected PullParams, got int"),
        (lambda: pull_runs(empty, 5), "runs: expected a run table (path or DataFrame), got int"),
        (lambda: load_pull(42), "pull: expected a pull table path or a PullSession, got int"),
        (lambda: PullParams(tare="yes"), "PullParams.tare = 'yes' is invalid: expected True or False"),
        (lambda: PullSession(runs=5), "PullSession.runs = 5 is invalid: expected the run table's path"),
        (lambda: StiffnessParams(force_signs=(1, 2, 3)),
         "StiffnessParams.force_signs = (1, 2, 3) is invalid: expected three values, each 1 or -1"),
        (lambda: StiffnessParams(max_move_mm=-1), "StiffnessParams.max_move_mm = -1 is invalid: expected"),
    ]
    for call, message in cases:
        assert one_line_error(call).startswith(message)


def test_log_reader_options_and_refused_measurements(tmp_path):
    """Reader options name the file and the option; a measurement that cannot be made says why."""
    from rotrack.calibration.friction import analyse_run
    from rotrack.calibration.sessions import read_tcp_log

    log = tmp_path / "tcp.txt"
    log.write_text("timestamp x y z\n0 0 0 0\n")
    assert one_line_error(lambda: read_tcp_log(log, unit="km")) == f"{log}: unit: got 'km', expected 'm' or 'mm'"
    assert one_line_error(lambda: read_tcp_log(log, position_cols=("a", "b"))) == (
        f"{log}: position_cols: expected three column names (x, y, z), got ('a', 'b')")
    d = np.linspace(0, 30, 100)
    assert one_line_error(lambda: analyse_run(d, np.zeros(100), np.full(100, 0.001), name="run 3")) == (
        "run 3: no contact: median f_n = 0.001 N < 0.1 N")


# ---------------------------------------------------------------- overlay, preview, Tracker export, recording, seeds

def test_viewer_side_inputs(tmp_path):
    from rotrack.analysis.overlay import OverlayParams, load_result, parse_frame_range
    from rotrack.tracker.video import read_frame
    from rotrack.analysis.recording_content import require_columns, resolve_video_start
    from rotrack.analysis.trk_export import write_trk

    (tmp_path / "empty").mkdir()
    res = tmp_path / "res"
    res.mkdir()
    (res / "theta.csv").write_text("frame,time_s,theta_deg,status\n0,0,0,tracked\n")
    (res / "events.json").write_text("{bad")
    pts = {"m0_x_px": [1.0, 2.0], "m0_y_px": [1.0, 2.0]}
    cases = [
        (lambda: OverlayParams(frames=(5, 2)), "frames: got (5, 2), expected (first, stop) with 0 <= first < stop"),
        (lambda: parse_frame_range("a:b"),
         "--frames: got 'a:b', expected FIRST:STOP frame numbers (e.g. 100:200, or 100: to the end)"),
        (lambda: load_result(tmp_path / "empty"),
         f"{tmp_path / 'empty'}: no theta.csv or theta.parquet in this folder (expected a rotrack result folder)"),
        (lambda: load_result(res), f"{res / 'events.json'}: not valid JSON ("),
        (lambda: read_frame(tmp_path / "v.mp4", -1), "--frame = -1 is invalid: expected an integer >= 0"),
        (lambda: write_trk(tmp_path / "a.trk", pd.DataFrame({"frame": [0], "time_s": [0.0], "theta_deg": [0.0]}),
                           video_path=tmp_path / "v.mp4"),
         "theta table: no m{i}_x_px / m{i}_y_px columns to export"),
        (lambda: write_trk(tmp_path / "b.trk", pd.DataFrame({"frame": [0, 1], "theta_deg": [0.0, 1.0], **pts}),
                           video_path=tmp_path / "v.mp4", fps_or_times=-3), "fps: got -3, expected > 0"),
        (lambda: write_trk(tmp_path / "c.trk", pd.DataFrame({"frame": [0, 1], "theta_deg": [0.0, 1.0], **pts}),
                           video_path=tmp_path / "v.mp4"), "theta table: no time_s column; give fps_or_times"),
        (lambda: write_trk(tmp_path / "d.trk", pd.DataFrame({"frame": [0], "time_s": [0.0], "theta_deg": [0.0],
                                                             "m0_x_px": [1.0], "m0_y_px": [1.0]}),
                           video_path=tmp_path / "v.mp4"),
         "frame times: need at least two finite times to get the mean frame interval"),
        (lambda: require_columns([1], ["a"], "theta table"), "theta table: expected a pandas DataFrame, got list"),
        (lambda: resolve_video_start(float("nan"), None), "video_start_s: not a finite number (nan)"),
    ]
    for call, message in cases:
        assert one_line_error(call).startswith(message)
    assert not any(p.suffix == ".trk" for p in tmp_path.iterdir())


def test_template_seed_options():
    from rotrack.tracker.template import SeedSet, parse_seeds, seed_sets

    assert one_line_error(lambda: parse_seeds("1,2;x")) == (
        "--seed: got 'x' in '1,2;x', expected X,Y[;X,Y...] (pixels on the seed frame)")
    assert one_line_error(lambda: parse_seeds("")) == "--seed: got '', expected X,Y[;X,Y...] (pixels on the seed frame)"
    assert one_line_error(lambda: seed_sets([SeedSet(3, ((1.0, 2.0),))], seed_frames=[5])) == (
        "--seed-frame: got 5 for a seed set of frame 3")


# ---------------------------------------------------------------- logs, manifests, calibration specs, outputs

def test_log_layouts_and_files(tmp_path):
    """docs/log-formats.md: LogFormat fields, and files that are no text log."""
    from rotrack.calibration.logs import LogFormat, overlap_check, read_pressure_log

    (tmp_path / "folder").mkdir()
    (tmp_path / "bin.csv").write_bytes(b"t,p\n0\x00,1\n")
    (tmp_path / "hdr.csv").write_text(",,\n1,2\n")
    (tmp_path / "dup.csv").write_text("t,p,p\n0,1,2\n")

    def read(name):
        return lambda: read_pressure_log(tmp_path / name, time_col="t", value_col="p")

    cases = [
        (lambda: LogFormat(skip_rows=-1), "LogFormat.skip_rows = -1 is invalid: expected an integer >= 0"),
        (lambda: LogFormat(comment="ab"), "LogFormat.comment: got 'ab', expected None or one non-blank character"),
        (lambda: LogFormat(sep=";", comment=";"), "LogFormat.comment: ';' is also the field or decimal separator"),
        (read("bin.csv"), f"{tmp_path / 'bin.csv'}: binary file (NUL bytes), expected a text log"),
        (read("folder"), f"{tmp_path / 'folder'}: is a folder, expected a log file"),
        (read("hdr.csv"), f"{tmp_path / 'hdr.csv'}: line 1: column-name row has no names"),
        (read("dup.csv"), f"{tmp_path / 'dup.csv'}: column 'p' (pressure value) appears more than once in the "
                          "column-name row"),
        (lambda: overlap_check(pd.DataFrame({"log_time_s": []}), 0.0, 1.0, name="ft.csv"),
         "ft.csv: the log has no rows, it cannot cover the video (0.000 to 1.000 s)"),
    ]
    for call, message in cases:
        assert one_line_error(call) == message


def test_manifest_files_and_keys(tmp_path):
    """docs/experiment-manifest.md: "<file>: [table] key = value: expected <what>", file-level problems."""
    from rotrack.analysis.manifest import load_experiment

    (tmp_path / "v.mp4").write_bytes(b"\0")
    (tmp_path / "folder").mkdir()
    mf = tmp_path / "experiment.toml"

    def manifest(text):
        def load():
            mf.write_text('video = "v.mp4"\n' + text)
            return load_experiment(mf)
        return load

    (tmp_path / "bad8.toml").write_bytes(b'video = "\xff"\n')
    cases = [
        (lambda: load_experiment(tmp_path / "folder"), f"{tmp_path / 'folder'}: no experiment.toml in this folder"),
        (lambda: load_experiment(tmp_path / "bad8.toml"), f"{tmp_path / 'bad8.toml'}: not UTF-8 text (byte 9)"),
        (manifest("markers = 5\n"), f"{mf}: markers = 5: expected a table, got integer"),
        (manifest('[pressure]\npath = "v.mp4"\ntime = "t"\nvalue = "p"\nsep = ";;"\n[sync]\nvideo_start = 0\n'),
         f'{mf}: [pressure] sep = ";;": expected one character (",", ";", "\\t" ...), "whitespace" or "auto"'),
        (manifest("[markers]\nroi = [0, 0, -5, 10]\n"),
         f"{mf}: [markers] roi = [0, 0, -5, 10]: expected x, y >= 0 and w, h > 0, each <= 100000 (px)"),
        (manifest("[sync]\nvideo_start = 1.0\nsearch_s = [0, 1]\n"),
         f'{mf}: [sync] search_s = [0, 1]: expected only with video_start = "auto"'),
        (manifest('[object]\nradius_mm = 30\n[model]\nk_n = 1\nk_t = 0.3\nmu = 0.5\nfinger_table = "v.mp4"\n'
                  'offset_mm = 1\naxis = "x"\n'), f"{mf}: [model] give either k_n and k_t or finger_table, not both"),
        (manifest('[object]\nradius_mm = 30\n[model]\nmu = 0.5\nfinger_table = "v.mp4"\n'),
         f"{mf}: missing required key 'offset_mm' in [model] (needed with finger_table)"),
        (manifest('[sync]\nvideo_start = "soon"\n'),
         f'{mf}: [sync] video_start = "soon": expected seconds on the log clock, an ISO-8601 date-time, '
         '"metadata" or "auto"'),
    ]
    for call, message in cases:
        assert one_line_error(call) == message


def test_calibration_spec_files(tmp_path):
    from rotrack.analysis.calibspec import load_calibration_spec

    (tmp_path / "syn.toml").write_text("a = = 1\n")
    (tmp_path / "bad8.toml").write_bytes(b'a = "\xff"\n')
    assert one_line_error(lambda: load_calibration_spec(tmp_path / "nope.toml")) == (
        f"{tmp_path / 'nope.toml'}: calibration spec not found")
    assert one_line_error(lambda: load_calibration_spec(tmp_path / "syn.toml")) == (
        f"{tmp_path / 'syn.toml'}: TOML syntax error: Invalid value (at line 1, column 5)")
    assert one_line_error(lambda: load_calibration_spec(tmp_path / "bad8.toml")) == (
        f"{tmp_path / 'bad8.toml'}: not UTF-8 text (byte 5)")


def test_output_tables_and_paths(tmp_path):
    """Tables rotrack reads back and output paths checked before any work starts (docs/process.md)."""
    from rotrack.analysis.outputs import read_theta_table, table_path, write_table
    from rotrack.fileio import check_output_dir, check_output_file, make_dirs

    (tmp_path / "folder").mkdir()
    (tmp_path / "file").write_text("x")
    (tmp_path / "broken").symlink_to(tmp_path / "nowhere")
    (tmp_path / "th.csv").write_text("frame,time_s,theta_deg,status\n0,0,0,flying\n")
    cases = [
        (lambda: table_path(tmp_path, "theta", "xlsx"), "--format: got 'xlsx', expected one of csv, parquet"),
        (lambda: write_table(pd.DataFrame({"a": [1]}), tmp_path / "x.json"),
         f"{tmp_path / 'x.json'}: unknown table format '.json', expected .csv or .parquet"),
        (lambda: read_theta_table(tmp_path / "th.csv"),
         f"{tmp_path / 'th.csv'}: column 'status': unknown value(s) 'flying', expected tracked, interpolated, lost"),
        (lambda: check_output_dir(""), "--out: got '', expected a folder"),
        (lambda: check_output_file("", what="--png"), "--png: got '', expected a file name"),
        (lambda: check_output_file(tmp_path / "folder"), f"--out {tmp_path / 'folder'}: is a folder, expected a file name"),
        (lambda: make_dirs(tmp_path / "file"), f"--out {tmp_path / 'file'}: is a file, expected a folder"),
        (lambda: check_output_file(tmp_path / "broken" / "x.csv"),
         f"--out {tmp_path / 'broken'}: is a broken link"),
    ]
    for call, message in cases:
        assert one_line_error(call).startswith(message)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken", "file", "folder", "th.csv"]
