"""Camera calibration (calibration.camera) on synthetic checkerboard views with known intrinsics.

A 9x6 (inner corners) board of 25 mm squares is posed 12 times in front of a
camera with fx = fy = 900 px, (cx, cy) = (643, 357), k1 = -0.25, k2 = 0.08 at
1280x720.  Each view is drawn as the ideal pinhole image (homography warp of a
flat board picture) and then really distorted with cv2.remap, using the map
distorted pixel -> ideal pixel from cv2.undistortPoints.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import cv2
import numpy as np
import pytest

from rotrack.calibration.camera import CameraModel, calibrate_camera, frames_from_images, frames_from_video
from rotrack.errors import InputError

from tests.helpers import (BOARD_COLS as COLS, BOARD_ROWS as ROWS, BOARD_SQ_MM as SQ_MM, CAMERA_D_TRUE as D_TRUE,
                           CAMERA_K_TRUE as K_TRUE, CAMERA_SIZE, board_picture, object_points, random_poses,
                           distortion_map, render_view)

W, H = CAMERA_SIZE


def blank(k: int) -> np.ndarray:
    rng = np.random.default_rng(100 + k)
    return np.clip(rng.normal(128, 6, (H, W)), 0, 255).astype(np.uint8)


@pytest.fixture(scope="module")
def views():
    poses = random_poses(12)
    maps = distortion_map()
    pic = board_picture()
    return poses, [render_view(pic, maps, r, t) for r, t in poses]


@pytest.fixture(scope="module")
def model(views):
    return calibrate_camera(iter(views[1]), board=(COLS, ROWS), square_mm=SQ_MM, source="synthetic")


# ---------------------------------------------------------------- accuracy

def test_recovers_known_intrinsics(model):
    m = model
    print(f"\n[calibration, 12 synthetic views] fx {m.fx:.2f} fy {m.fy:.2f} (900), cx {m.cx:.2f} (643), "
          f"cy {m.cy:.2f} (357), k1 {m.dist_coeffs[0]:.4f} (-0.25), k2 {m.dist_coeffs[1]:.4f} (0.08), "
          f"RMS {m.rms_px:.3f} px")
    assert m.image_size == (W, H)
    assert m.n_views_used == 12 and m.n_views_skipped == 0
    assert m.board == (COLS, ROWS, SQ_MM) and m.source == "synthetic"
    assert m.fx == pytest.approx(900.0, rel=0.01)
    assert m.fy == pytest.approx(900.0, rel=0.01)
    assert abs(m.cx - 643.0) < 3.0 and abs(m.cy - 357.0) < 3.0
    assert abs(m.dist_coeffs[0] - (-0.25)) < 0.03
    assert m.rms_px < 0.5


def test_undistort_points_maps_corners_to_ideal_positions(model, views):
    poses, _ = views
    objp = object_points()
    dist, ideal = [], []
    for rvec, tvec in poses:
        dist.append(cv2.projectPoints(objp, rvec, tvec, K_TRUE, D_TRUE)[0].reshape(-1, 2))
        ideal.append(cv2.projectPoints(objp, rvec, tvec, K_TRUE, None)[0].reshape(-1, 2))
    dist, ideal = np.concatenate(dist), np.concatenate(ideal)
    und = model.undistort_points(dist)
    err = np.abs(und - ideal).max()
    moved = np.abs(dist - ideal).max()
    print(f"\n[undistort_points] {len(dist)} corners moved by the lens by up to {moved:.1f} px; "
          f"after undistortion within {err:.3f} px of their ideal positions")
    assert moved > 20.0                                   # the distortion is real
    assert err < 0.3
    # NaN rows pass through
    out = model.undistort_points(np.array([[np.nan, 5.0], [643.0, 357.0]]))
    assert np.isnan(out[0]).all() and np.isfinite(out[1]).all()
    # distort_points is the inverse
    np.testing.assert_allclose(model.distort_points(und), dist, atol=1e-6)


def test_detected_corners_match_truth(views):
    """The synthetic images are really distorted: OpenCV finds the corners where projectPoints says."""
    from rotrack.calibration.camera import _find_corners

    poses, imgs = views
    objp = object_points()
    worst = 0.0
    for (rvec, tvec), img in zip(poses, imgs):
        truth = cv2.projectPoints(objp, rvec, tvec, K_TRUE, D_TRUE)[0].reshape(-1, 2)
        c = _find_corners(img, (COLS, ROWS)).reshape(-1, 2)
        if np.linalg.norm(c[0] - truth[0]) > np.linalg.norm(c[-1] - truth[0]):
            c = c[::-1]                                   # the finder may start at the other end
        worst = max(worst, np.abs(c - truth).max())
    assert worst < 0.15, worst


# ---------------------------------------------------------------- errors

def test_no_board_raises_with_the_source():
    with pytest.raises(InputError, match=r"^board 9x6 never found in 5 frames of blank\b"):
        calibrate_camera((blank(k) for k in range(5)), board=(9, 6), square_mm=25.0, source="blank")


def test_fewer_than_three_views(views):
    imgs = [views[1][0], blank(0), views[1][1], blank(1)]
    with pytest.raises(InputError, match=r"^two\.mp4: board 9x6 found in only 2 of 4 frames; need at least 3"):
        calibrate_camera(imgs, board=(9, 6), square_mm=25.0, source="two.mp4")


def test_bad_inputs():
    with pytest.raises(InputError, match="no image"):
        calibrate_camera([], board=(9, 6), square_mm=25.0, source="empty")
    with pytest.raises(InputError, match=r"image 1 is 320x240, the first was 1280x720"):
        calibrate_camera([blank(0), np.zeros((240, 320), np.uint8)], board=(9, 6), square_mm=25.0)
    with pytest.raises(InputError, match="board"):
        calibrate_camera([blank(0)], board=(9,), square_mm=25.0)
    with pytest.raises(InputError, match="square_mm"):
        calibrate_camera([blank(0)], board=(9, 6), square_mm=0.0)
    with pytest.raises(InputError, match=r"^square_mm = '25mm' is invalid: expected a finite number > 0 \(mm\)$"):
        calibrate_camera([blank(0)], board=(9, 6), square_mm="25mm")  # a traceback (ValueError) before


# ---------------------------------------------------------------- files

def test_json_round_trip(model, tmp_path):
    f = tmp_path / "camera.json"
    model.to_json(f)
    assert CameraModel.from_json(f) == model
    d = json.loads(f.read_text())
    assert d["format"] == "rotrack.camera" and d["version"] == 1
    assert d["image_size_px"] == [W, H] and len(d["camera_matrix"]) == 3 and len(d["dist_coeffs"]) == 5
    assert d["board"] == {"cols": 9, "rows": 6, "square_mm": 25.0}
    assert not list(tmp_path.glob(".*part"))              # no temporary file left
    d["camera_matrix"] = [[900, 0, 640], [0, 900, 360]]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    with pytest.raises(InputError, match=r"bad\.json: field 'camera_matrix'"):
        CameraModel.from_json(bad)
    del d["camera_matrix"]
    bad.write_text(json.dumps(d))
    with pytest.raises(InputError, match=r"bad\.json: field 'camera_matrix' missing"):
        CameraModel.from_json(bad)
    bad.write_text("{not json")
    with pytest.raises(InputError, match=r"bad\.json: not valid JSON"):
        CameraModel.from_json(bad)
    with pytest.raises(InputError, match="no such file"):
        CameraModel.from_json(tmp_path / "absent.json")
    # the header: the same check (calibration.jsonio) for camera and plane files
    d = json.loads(f.read_text())
    bad.write_text(json.dumps(dict(d, version=2)))
    with pytest.raises(InputError, match=r"bad\.json: field 'version' is 2, expected 1$"):
        CameraModel.from_json(bad)
    bad.write_text(json.dumps(dict(d, format="rotrack.plane")))
    with pytest.raises(InputError, match=r"bad\.json: field 'format' is 'rotrack\.plane', expected 'rotrack\.camera'$"):
        CameraModel.from_json(bad)
    bad.write_text(json.dumps(dict(d, board=dict(d["board"], cols=True))))
    with pytest.raises(InputError, match=r"bad\.json: field 'board\.cols': expected a non-negative integer, got true$"):
        CameraModel.from_json(bad)


def test_frames_from_video_and_images(views, tmp_path):
    from rotrack.tracker.video import write_video

    imgs = views[1]
    seq = [imgs[0], blank(0)] + list(imgs[1:6]) + [blank(1)]          # 8 frames, 6 with the board
    path = tmp_path / "board.mp4"
    write_video(path, (cv2.cvtColor(g, cv2.COLOR_GRAY2BGR) for g in seq), fps=10.0, crf=12)
    frames = list(frames_from_video(path))
    assert len(frames) == 8 and frames[0].shape == (H, W) and frames[0].dtype == np.uint8
    assert len(list(frames_from_video(path, max_frames=3))) == 3
    assert len(list(frames_from_video(path, every=3))) == 3          # frames 0, 3, 6
    m = calibrate_camera(frames_from_video(path), board=(COLS, ROWS), square_mm=SQ_MM, source=str(path))
    assert (m.n_views_used, m.n_views_skipped) == (6, 2)
    assert m.fx == pytest.approx(900.0, rel=0.02)

    folder = tmp_path / "stills"
    folder.mkdir()
    for k, g in enumerate(seq[:5]):
        cv2.imwrite(str(folder / f"v{k:02d}.png"), g)
    m2 = calibrate_camera(frames_from_images(folder), board=(COLS, ROWS), square_mm=SQ_MM, source=str(folder))
    assert (m2.n_views_used, m2.n_views_skipped) == (4, 1)
    with pytest.raises(InputError, match="no such file"):
        list(frames_from_images([folder / "v00.png", folder / "nope.png"]))
    with pytest.raises(InputError, match="no such file"):
        list(frames_from_video(tmp_path / "nope.mp4"))
    (tmp_path / "junk.mp4").write_bytes(b"not a video at all")
    with pytest.raises(InputError, match="junk.mp4: not a readable video"):
        list(frames_from_video(tmp_path / "junk.mp4"))


def test_frames_from_video_without_declared_frame_count(tmp_path):
    """Matroska declares no frame count: frames are counted by demuxing, then sampled evenly."""
    import av

    path = tmp_path / "count.mkv"
    with av.open(str(path), "w") as c:
        st = c.add_stream("libx264", rate=10)
        st.width, st.height, st.pix_fmt = 64, 48, "yuv420p"
        for i in range(23):
            for pkt in st.encode(av.VideoFrame.from_ndarray(np.full((48, 64, 3), 10 * i, np.uint8), format="bgr24")):
                c.mux(pkt)
        for pkt in st.encode():
            c.mux(pkt)
    levels = [float(f.mean()) for f in frames_from_video(path, max_frames=5)]   # frames 0, 6, 11, 16, 22
    np.testing.assert_allclose(levels, [0, 60, 110, 160, 220], atol=3)


def test_calibration_layer_imports_no_upper_layer():
    code = ("import sys, calibration.camera, calibration.plane; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('tracker', 'analysis')]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)
