"""`rotrack track`: outputs, summary, and one clear line for each bad input."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.cli import main
from tests.helpers import SMALL, ramp
from rotrack.tracker import artificial as A
from rotrack.tracker.video import write_video


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "clip.mp4"
    truth = A.render_video(path, ramp(90, 30.0), spec=SMALL, fps=30.0, seed=3)
    return path, truth


def at_px(text):
    """The (x, y) of the first "at (X, Y) px" in a summary line."""
    import re

    m = re.search(r"at \((-?\d+), (-?\d+)\) px", text)
    assert m, text
    return float(m.group(1)), float(m.group(2))


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_track_writes_theta_csv_with_fixed_first_columns(video, tmp_path, capsys):
    path, truth = video
    code, out, err = run(capsys, "track", path, "--out", tmp_path / "o")
    assert code == 0, err
    df = pd.read_csv(tmp_path / "o" / "theta.csv")
    assert list(df.columns[:4]) == ["frame", "time_s", "theta_deg", "status"]
    assert {"dots_used", "residual_px", "m0_x_px", "m2_y_px"} <= set(df.columns)
    assert len(df) == 90 and (df["status"] == "tracked").all()
    assert np.max(np.abs(df["theta_deg"] - truth["theta_deg"])) < 0.3
    assert "90 frames" in out and "90 tracked (100.0 %)" in out and "frames/s" in out


@pytest.mark.parametrize(
    "name,content,message",
    [
        ("missing.mp4", None, "missing.mp4: no such file"),
        ("empty.mp4", b"", "empty.mp4: file is empty"),
        ("notes.mp4", b"not a video\n", "notes.mp4: not a readable video"),
    ],
)
def test_bad_video_files(tmp_path, capsys, name, content, message):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    code, out, err = run(capsys, "track", path, "--out", tmp_path / "o")
    assert code == 2
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "o" / "theta.csv").exists()


def test_unknown_preset_and_bad_roi(video, tmp_path, capsys):
    path, _ = video
    code, _, err = run(capsys, "track", path, "--out", tmp_path / "o", "--colour", "purple")
    assert code == 2 and "--colour: unknown preset 'purple'" in err and "red, blue, green, dark, white" in err
    code, _, err = run(capsys, "track", path, "--out", tmp_path / "o", "--roi", "600,400,100,100")
    assert code == 2 and "--roi: 600,400,100,100 is outside the 640x480 frame" in err
    assert not (tmp_path / "o" / "theta.csv").exists()
    with pytest.raises(SystemExit) as e:
        main(["track", str(path), "--out", str(tmp_path / "o"), "--roi", "1,2,3"])
    assert e.value.code == 2
    assert "X,Y,W,H" in capsys.readouterr().err


def test_no_pattern_in_video(tmp_path, capsys):
    spec = A.SceneSpec(width=320, height=240, object_radius_px=60.0, marker_offsets_px=(0.0, 30.0),
                       marker_radius_px=4.0, fingers="red", distractors=True, marker_bgr=(215, 215, 210))
    path = tmp_path / "nodots.mp4"
    A.render_video(path, np.zeros(15), spec=spec, fps=30.0)
    code, _, err = run(capsys, "track", path, "--out", tmp_path / "o")
    assert code == 2 and "nodots.mp4: no marker pattern (red dots) found in any of its 15 frames" in err
    assert not (tmp_path / "o" / "theta.csv").exists()


def test_truncated_video_keeps_decoded_frames(tmp_path, capsys):
    full = tmp_path / "full.mp4"
    A.render_video(full, ramp(120, 20.0), spec=SMALL, fps=30.0, crf=18, seed=5)
    data = full.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: int(len(data) * 0.7)])
    code, out, err = run(capsys, "track", cut, "--out", tmp_path / "o")
    assert code == 3
    assert "cut.mp4: decoding stopped after frame" in err and "of 120 frames" in err
    df = pd.read_csv(tmp_path / "o" / "theta.csv")
    assert 30 < len(df) < 120
    # complete rows for what decoded; frames the cut left undecodable near the end are damaged placeholders,
    # never tracked
    ok = df["damaged"] == 0
    assert ok.sum() >= len(df) - 3 and (df.loc[ok, "status"] == "tracked").all()
    assert (df.loc[~ok, "status"] != "tracked").all()


def test_console_script_help():
    r = subprocess.run([sys.executable, "-m", "rotrack", "track", "--help"], capture_output=True, text=True)
    assert r.returncode == 0
    for opt in ("--out", "--colour", "--roi", "--dots", "--max-gap"):
        assert opt in r.stdout


def test_calibrate_colour_from_a_click_then_track_with_it(tmp_path, capsys):
    spec = A.SceneSpec(width=640, height=480, object_radius_px=120.0, marker_offsets_px=(0.0, 50.0, 92.0),
                       marker_radius_px=6.0, marker_bgr=(20, 140, 235))  # orange dots: no preset fits
    path = tmp_path / "orange.mp4"
    truth = A.render_video(path, ramp(30, 12.0), spec=spec, fps=30.0, seed=4)
    x, y = truth.loc[0, "m1_x_px"], truth.loc[0, "m1_y_px"]
    code, out, err = run(capsys, "calibrate", "colour", path, "--at", f"{x:.0f},{y:.0f}", "--out", tmp_path / "c.json")
    assert code == 0, err
    assert "2 other blob(s) look alike" in out and "finds 3 dot(s)" in out
    code, out, err = run(capsys, "track", path, "--colour", tmp_path / "c.json", "--out", tmp_path / "o")
    assert code == 0 and "30 tracked (100.0 %)" in out
    code, _, err = run(capsys, "calibrate", "colour", path, "--at", "5,5", "--out", tmp_path / "bad.json")
    assert code == 2 and "--at 5,5: no marker there" in err
    assert not (tmp_path / "bad.json").exists()


def test_tilted_camera_calibrate_plane_then_track_in_the_plane(tmp_path, capsys):
    """20° tilt: raw image angles bend by ~3.5°; `calibrate plane` from the outline + `track --plane` fixes it."""
    import cv2

    from tests.helpers import mapped, tilt_homography

    spec = A.SceneSpec(motion_blur_samples=1, distractors=False)
    theta = np.linspace(0.0, 150.0, 60)
    truth, frames = A.render_frames(theta, spec=spec, fps=30.0, seed=3)
    Hm, _ = tilt_homography((1.0, 1.0, 0.0))
    path = tmp_path / "tilted.mp4"
    write_video(path, (cv2.warpPerspective(f, Hm, (spec.width, spec.height), flags=cv2.INTER_LINEAR) for f in frames),
                  fps=30.0, crf=18)
    centre = mapped(Hm, truth[["m0_x_px", "m0_y_px"]].to_numpy()[:1])[0]
    code, out, err = run(capsys, "calibrate", "plane", "--video", path, "--centre", f"{centre[0]:.2f},{centre[1]:.2f}",
                         "--radius-mm", "40", "--out", tmp_path / "plane.json")
    assert code == 0, err
    assert "tilt 20" in out or "tilt 19" in out
    code, _, err = run(capsys, "track", path, "--out", tmp_path / "raw", "-q")
    assert code == 0, err
    code, _, err = run(capsys, "track", path, "--plane", tmp_path / "plane.json", "--out", tmp_path / "rect", "-q")
    assert code == 0, err
    raw = pd.read_csv(tmp_path / "raw" / "theta.csv")
    rect = pd.read_csv(tmp_path / "rect" / "theta.csv")
    assert (rect["status"] == "tracked").all()
    # in the image the tilted pattern is not rigid: where it stays within the 2 px residual gate its angle is bent
    assert np.nanmax(np.abs(raw["theta_deg"].to_numpy() - theta)) > 2.0
    assert np.max(np.abs(rect["theta_deg"].to_numpy() - theta)) <= 0.2
    assert rect["residual_px"].max() < 0.5


def test_export_trk_round_trip(video, tmp_path, capsys):
    from rotrack.analysis.trk import read_trk

    path, _ = video
    code, _, err = run(capsys, "track", path, "--out", tmp_path / "o", "-q")
    assert code == 0, err
    code, out, err = run(capsys, "export-trk", tmp_path / "o" / "theta.csv", "--video", path, "--out", tmp_path / "clip")
    assert code == 0, err
    trk = read_trk(tmp_path / "clip.trk")
    theta = pd.read_csv(tmp_path / "o" / "theta.csv")
    assert [t.name for t in trk.tracks] == ["m0", "m1", "m2"]
    m1 = trk.track("m1").data
    assert len(m1) == len(theta)
    np.testing.assert_allclose(m1["x_px"].to_numpy(), theta["m1_x_px"].to_numpy(), atol=1e-5)
    assert (tmp_path / "clip.txt").read_text().startswith("#multi:")


def test_track_with_seeds_uses_the_template_tracker(tmp_path, capsys):
    from tests.printed_scenes import SEEDS, profile, write

    theta = profile(60)
    path = tmp_path / "pinwheel.mp4"
    write(path, theta)
    seeds = ";".join(f"{x:.0f},{y:.0f}" for x, y in SEEDS)
    code, out, err = run(capsys, "track", path, "--seed", seeds, "--out", tmp_path / "o", "-q")
    assert code == 0, err
    df = pd.read_csv(tmp_path / "o" / "theta.csv")
    assert list(df.columns[:4]) == ["frame", "time_s", "theta_deg", "status"]
    assert (df["status"] == "tracked").all()
    assert np.max(np.abs(df["theta_deg"] - (theta - theta[0]))) < 0.5
    code, _, err = run(capsys, "track", path, "--seed", "5000,10", "--out", tmp_path / "bad", "-q")
    assert code == 2 and "--seed" in err and not (tmp_path / "bad" / "theta.csv").exists()


def test_track_writes_track_json_with_the_summary_facts(video, tmp_path, capsys):
    import json

    path, truth = video
    code, out, err = run(capsys, "track", path, "--out", tmp_path / "o")
    assert code == 0, err
    facts = json.loads((tmp_path / "o" / "track.json").read_text())
    assert facts["frames"] == 90 and facts["tracked"] == 90 and facts["lost"] == 0
    assert facts["markers"] == {"kind": "dots", "count": 3, "radius_px": pytest.approx(6.0, abs=0.3)}
    cx = truth[["m0_x_px", "m1_x_px", "m2_x_px"]].to_numpy().mean()
    cy = truth[["m0_y_px", "m1_y_px", "m2_y_px"]].to_numpy().mean()
    assert facts["position_px"] == pytest.approx([cx, cy], abs=1.5)
    assert facts["span_px"] == pytest.approx(92.0, abs=1.0)
    assert facts["theta_max_deg"] == pytest.approx(30.0, abs=0.3)
    assert facts["rejected"] == {} and facts["warnings"] == [] and facts["damaged_ranges"] == []
    assert "track.json" in out
    assert at_px(out) == pytest.approx((cx, cy), abs=1.5)
    df = pd.read_csv(tmp_path / "o" / "theta.csv")
    assert list(df.columns[4:7]) == ["dots_used", "residual_px", "theta_sd_deg"]
    assert list(df.columns[-2:]) == ["damaged", "time_estimated"]
    assert (df["damaged"] == 0).all() and (df["time_estimated"] == 0).all()


def test_calibrate_colour_reports_the_pattern_track_then_follows(tmp_path, capsys):
    """The dots `calibrate colour` says the search finds are the ones `track` starts from (same search)."""
    spec = A.SceneSpec(width=640, height=480, object_radius_px=120.0, marker_offsets_px=(0.0, 80.0),
                       marker_radius_px=5.0, marker_bgr=(20, 140, 235))
    path = tmp_path / "two.mp4"
    truth = A.render_video(path, ramp(20, 8.0), spec=spec, fps=30.0, seed=5)
    x, y = truth.loc[0, "m0_x_px"], truth.loc[0, "m0_y_px"]
    code, out, err = run(capsys, "calibrate", "colour", path, "--at", f"{x:.0f},{y:.0f}", "--out", tmp_path / "c.json")
    assert code == 0, err
    cx, cy = truth.loc[0, ["m0_x_px", "m1_x_px"]].mean(), truth.loc[0, ["m0_y_px", "m1_y_px"]].mean()
    assert "finds 2 dot(s) with it at" in out and "including the clicked one" in out
    assert at_px(out) == pytest.approx((cx, cy), abs=1.0)
    where = at_px(out)
    code, out, err = run(capsys, "track", path, "--colour", tmp_path / "c.json", "--out", tmp_path / "o")
    assert code == 0 and "first found on frame 0" in out
    df = pd.read_csv(tmp_path / "o" / "theta.csv")
    assert (df["status"] == "tracked").all()
    first = df.loc[0, ["m0_x_px", "m1_x_px"]].mean(), df.loc[0, ["m0_y_px", "m1_y_px"]].mean()
    assert first == pytest.approx(where, abs=0.51)  # the same dots (the message rounds to px)


def test_warnings_go_to_stderr_and_track_json(tmp_path, capsys):
    import json

    path = tmp_path / "still.mp4"
    A.render_video(path, np.zeros(110), spec=SMALL, fps=10.0, seed=9)
    code, out, err = run(capsys, "track", path, "--out", tmp_path / "o")
    assert code == 0
    assert err.startswith("rotrack: warning: theta changed by only") and err.count("\n") == 1
    assert json.loads((tmp_path / "o" / "track.json").read_text())["warnings"][0] in err
