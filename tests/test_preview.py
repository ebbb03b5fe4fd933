"""rotrack preview: the frame, the candidate blobs, the pattern `track` picks, text to copy."""

from __future__ import annotations

import cv2
import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.cli import main
from rotrack.analysis.preview import preview
from rotrack.tracker import artificial as A
from rotrack.tracker.colour import parse_colour
from rotrack.tracker.track import TrackParams
from tests.helpers import SMALL, ramp


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    d = tmp_path_factory.mktemp("pv")
    video = d / "clip.mp4"
    truth = A.render_video(video, ramp(30, 40.0), spec=SMALL, fps=30.0, seed=2)
    return d, video, truth


def test_preview_shows_the_pattern_track_picks(clip, tmp_path, capsys):
    d, video, truth = clip
    out_png = tmp_path / "p.png"
    code = main(["preview", str(video), "--frame", "0", "--out", str(out_png)])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    img = cv2.imread(str(out_png))
    assert img is not None and img.shape[1] == SMALL.width and img.shape[0] > SMALL.height  # frame + text panel
    # the same video tracked by `rotrack track`: its dots on frame 0 are the preview's pattern
    code = main(["track", str(video), "--out", str(tmp_path / "t"), "-q"])
    assert code == 0
    th = pd.read_csv(tmp_path / "t" / "theta.csv")
    res = preview(video, frame=0)
    track_xy = th.loc[0, ["m0_x_px", "m0_y_px", "m1_x_px", "m1_y_px", "m2_x_px", "m2_y_px"]].to_numpy(float).reshape(3, 2)
    np.testing.assert_allclose(res.pattern_xy, track_xy, atol=1e-6)
    # and the truth of the rendered scene
    true_xy = truth.loc[0, ["m0_x_px", "m0_y_px", "m1_x_px", "m1_y_px", "m2_x_px", "m2_y_px"]].to_numpy(float).reshape(3, 2)
    # the tracker's accuracy: the centre dot, where the grey stick meets it, is pulled ~0.6 px along the stick
    # (measured; theta is unaffected, max 0.08 deg on this clip)
    assert np.abs(np.sort(res.pattern_xy, axis=0) - np.sort(true_xy, axis=0)).max() < 0.7
    # text to copy, also printed
    assert f"--roi {res.roi}" in cap.out and f"--at {res.at}" in cap.out and res.seed in cap.out
    rx, ry, rw, rh = map(int, res.roi.split(","))
    assert (rx <= res.pattern_xy[:, 0].min() and res.pattern_xy[:, 0].max() < rx + rw
            and ry <= res.pattern_xy[:, 1].min() and res.pattern_xy[:, 1].max() < ry + rh)
    seeds = np.array([[float(v) for v in p.split(",")] for p in res.seed.split(";")])
    np.testing.assert_allclose(seeds, res.pattern_xy, atol=0.051)
    assert len(res.candidates) >= 3 and set(res.pattern_ids) <= set(res.candidates["id"])


def test_copied_roi_and_seed_work_for_track(clip, tmp_path):
    _, video, truth = clip
    res = preview(video, frame=0)
    assert main(["track", str(video), "--out", str(tmp_path / "roi"), "--roi", res.roi, "-q"]) == 0
    th = pd.read_csv(tmp_path / "roi" / "theta.csv")
    assert (th["status"] == "tracked").all() and np.abs(th["theta_deg"] - truth["theta_deg"]).max() < 0.5
    assert main(["track", str(video), "--out", str(tmp_path / "seed"), "--seed", res.seed, "-q"]) == 0
    assert (pd.read_csv(tmp_path / "seed" / "theta.csv")["status"] == "tracked").mean() > 0.9


def test_preview_marks_the_pattern_in_the_png(clip, tmp_path):
    _, video, _ = clip
    out = tmp_path / "p.png"
    res = preview(video, out, frame=5)
    img = cv2.imread(str(out))
    magenta = np.all(np.abs(img.astype(int) - (255, 60, 255)) <= 40, axis=2)
    for x, y in res.pattern_xy:  # a magenta ring round each picked dot
        yy, xx = np.mgrid[0:img.shape[0], 0:img.shape[1]]
        near = np.abs(np.hypot(xx - x, yy - y) - (res.dot_radius_px + 7)) <= 2
        assert magenta[near].mean() > 0.3


def test_no_pattern_is_said_and_bad_frame_refused(clip, tmp_path, capsys):
    _, video, _ = clip
    res = preview(video, tmp_path / "blue.png", params=TrackParams(colour=parse_colour("blue")))
    assert res.pattern_xy is None and res.roi == "" and "finds no pattern" in res.text()
    assert (tmp_path / "blue.png").is_file()
    code = main(["preview", str(video), "--frame", "999", "--out", str(tmp_path / "x.png")])
    err = capsys.readouterr().err
    assert code == 2 and "--frame" in err and "has no frame 999" in err and err.count("\n") == 1
    assert not (tmp_path / "x.png").exists()
