"""The template tracker against printed (non-dot) markers rendered into real H.264 video."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from rotrack.errors import InputError
from rotrack.tracker.artificial import write_video
from rotrack.tracker.template import TemplateParams, TemplateTracker, parse_seeds, track_video_template
from rotrack.tracker.series import STATUSES, TrackSummary
from rotrack.tracker.video import Frame

W, H = 480, 360
CX, CY = 240.0, 180.0
R_DISC = 150.0
CROSS_R = 100.0  # the cross sits 100 px right of the centre at θ = 0
SEEDS = [(CX, CY), (CX + CROSS_R, CY)]

_rng = np.random.default_rng(7)
#: speckles printed on the disc (polar r, φ, radius, grey): a texture that rotates with it
SPECKLES = [
    (r, phi, rad, g)
    for r, phi, rad, g in zip(
        _rng.uniform(40, 140, 70), _rng.uniform(0, 2 * np.pi, 70), _rng.uniform(2, 5, 70), _rng.uniform(90, 140, 70)
    )
    if abs(r - CROSS_R) > 30 or abs(((phi + np.pi) % (2 * np.pi)) - np.pi) > 0.45
]


def _pt(r: float, phi: float, theta: float, cx: float = CX, cy: float = CY) -> tuple[float, float]:
    """Disc point at polar (r, φ) when the disc is turned by θ (rad), CCW on screen."""
    return cx + r * math.cos(phi + theta), cy - r * math.sin(phi + theta)


# Shapes are painted with an analytic coverage (signed distance to a circle or
# to the edges of a convex polygon, smoothed over one pixel): exactly
# covariant under rotation, unlike OpenCV's rasterisers, whose pixel-inclusion
# rules bias thin shapes by a fraction of a pixel depending on their
# orientation (measured: up to 0.4 deg on this pinwheel).


def _paint(img, sd, box, grey) -> None:
    x0, y0, x1, y1 = box
    a = np.clip(0.5 - sd, 0.0, 1.0)
    img[y0:y1, x0:x1] += a * (grey - img[y0:y1, x0:x1])


def _grid(box):
    x0, y0, x1, y1 = box
    return np.meshgrid(np.arange(x0, x1, dtype=np.float64), np.arange(y0, y1, dtype=np.float64))


def _bbox(xs, ys, pad=2):
    return (max(int(min(xs)) - pad, 0), max(int(min(ys)) - pad, 0), min(int(max(xs)) + pad + 1, W),
            min(int(max(ys)) + pad + 1, H))


def _circle(img, xy, r, grey) -> None:
    box = _bbox([xy[0] - r, xy[0] + r], [xy[1] - r, xy[1] + r])
    x, y = _grid(box)
    _paint(img, np.hypot(x - xy[0], y - xy[1]) - r, box, grey)


def _poly(img, pts, grey) -> None:
    """Convex polygon."""
    p = np.asarray(pts, np.float64)
    box = _bbox(p[:, 0], p[:, 1])
    x, y = _grid(box)
    area = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    sd = np.full(x.shape, -np.inf)
    for a, b in zip(p, np.roll(p, -1, axis=0)):
        e = b - a
        n = np.array([e[1], -e[0]]) / np.hypot(*e) * (1 if area > 0 else -1)  # outward normal
        sd = np.maximum(sd, (x - a[0]) * n[0] + (y - a[1]) * n[1])
    _paint(img, sd, box, grey)


def _local(theta, pts, ox, oy):
    """Polygon given in the marker's own frame (x right, y up, px) placed at (ox, oy) on the disc."""
    c, s = math.cos(theta), math.sin(theta)
    return [(ox + c * x - s * y, oy - (s * x + c * y)) for x, y in pts]


def render(theta_deg: float, *, occlude=None, noise=3.0, rng=None) -> np.ndarray:
    """One frame: textured grey disc, a 3-blade pinwheel at its centre, an asymmetric cross off-centre."""
    th = math.radians(theta_deg)
    img = np.full((H, W), 60.0)
    _circle(img, (CX, CY), R_DISC, 170.0)
    for r, phi, rad, g in SPECKLES:
        _circle(img, _pt(r, phi, th), rad, g)
    # pinwheel: white disc with three black blades of different lengths and widths
    _circle(img, (CX, CY), 23.0, 250.0)
    for phi, length, half_w in ((0.0, 21.0, 0.35), (1.9, 16.0, 0.5), (3.9, 19.0, 0.25)):
        a, b = _pt(length, phi - half_w, th), _pt(length, phi + half_w, th)
        _poly(img, [(CX, CY), a, b], 20.0)
    # the cross: white square, a long and a short black bar, a black corner dot
    ox, oy = _pt(CROSS_R, 0.0, th)
    _poly(img, _local(th, [(-20, -20), (20, -20), (20, 20), (-20, 20)], ox, oy), 245.0)
    _poly(img, _local(th, [(-17, -3), (17, -3), (17, 3), (-17, 3)], ox, oy), 25.0)
    _poly(img, _local(th, [(-3, -4), (3, -4), (3, 15), (-3, 15)], ox, oy), 25.0)
    _circle(img, _local(th, [(11, 11)], ox, oy)[0], 4.0, 25.0)
    img = cv2.GaussianBlur(img, (0, 0), 0.6)  # the lens
    img = np.repeat(img[:, :, None], 3, axis=2)
    if occlude is not None:  # a textured "finger" over the given box
        x0, y0, x1, y1 = occlude
        patch = (rng or np.random.default_rng(0)).normal(120, 25, (y1 - y0, x1 - x0, 1))
        img[y0:y1, x0:x1] = patch * [0.8, 0.9, 1.3]
    if noise:
        img = img + (rng or np.random.default_rng(1)).normal(0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def profile(n: int = 150) -> np.ndarray:
    """θ(frame), deg: slow, then fast (14 deg/frame), then reversing; > 1.5 turns in all."""
    k = np.arange(n, dtype=np.float64)

    def s(a, b):  # smooth 0 -> 1 between frames a and b
        x = np.clip((k - a) / (b - a), 0, 1)
        return x * x * (3 - 2 * x)

    omega = 3.0 * s(0, 30) + 11.0 * s(60, 80) - 18.0 * s(100, 120)  # deg/frame
    return np.concatenate([[0.0], np.cumsum(omega[1:])])


def write(path, thetas, *, occlude=None, crf=20):
    rng = np.random.default_rng(5)
    occ = occlude or {}
    frames = (render(t, occlude=occ.get(k), rng=rng) for k, t in enumerate(thetas))
    write_video(path, frames, fps=30.0, crf=crf)


@pytest.fixture(scope="module")
def spin_video(tmp_path_factory):
    theta = profile()
    path = tmp_path_factory.mktemp("template") / "pinwheel.mp4"
    write(path, theta)
    return path, theta


def _err(df, theta):
    ok = (df["status"] == "tracked").to_numpy()
    return (df["theta_deg"].to_numpy() - theta)[ok]


# ---------------------------------------------------------------- accuracy


def test_cv2_rotation_is_ccw_on_screen():
    img = np.zeros((101, 101), np.float32)
    img[50, 80] = 1.0  # right of the centre
    out = cv2.warpAffine(img, cv2.getRotationMatrix2D((50, 50), 90, 1.0), (101, 101))
    row, col = np.unravel_index(out.argmax(), out.shape)
    assert (row, col) == (20, 50)  # moved up on screen: +angle is CCW as displayed


def test_sign_on_arrays():
    """+25 deg drawn CCW on screen reads +25 (no video, Frame.from_array)."""
    tr = TemplateTracker([SEEDS[0]], TemplateParams(), (W, H))
    for k, t in enumerate([0.0, 5.0, 12.0, 25.0]):
        tr.update(Frame.from_array(k, k / 30, render(t, noise=0)))
    df = tr.table()
    assert df["theta_deg"].iloc[-1] == pytest.approx(25.0, abs=0.1)


def test_one_seed_pinwheel_theta_accuracy(spin_video):
    path, theta = spin_video
    df, summary = track_video_template(path, [SEEDS[0]])
    assert isinstance(summary, TrackSummary)
    assert list(df.columns) == [
        "frame", "time_s", "theta_deg", "status", "dots_used", "residual_px", "theta_sd_deg", "m0_x_px", "m0_y_px",
        "match_score", "damaged", "time_estimated",
    ]
    assert list(df["status"].cat.categories) == list(STATUSES)
    assert (df["status"] == "tracked").all()
    assert theta.max() > 400  # > 360 deg and a 14 deg/frame part
    err = _err(df, theta)
    rmse, mx = float(np.sqrt(np.mean(err**2))), float(np.abs(err).max())
    print(f"one seed: RMSE {rmse:.3f} deg, max {mx:.3f} deg, {summary.frames_per_s:.0f} frames/s")
    assert rmse <= 0.15
    assert mx <= 0.5
    assert df["residual_px"].isna().all()
    assert (df["match_score"] > 0.8).all()
    # the seed (the pinwheel's centre = the rotation centre) stays put
    assert np.hypot(df["m0_x_px"] - CX, df["m0_y_px"] - CY).max() < 0.3


def test_one_seed_off_centre_feature(spin_video):
    """The cross 100 px off the axis: it moves up to 24 px/frame and turns with θ."""
    path, theta = spin_video
    df, _ = track_video_template(path, "340,180")
    assert (df["status"] == "tracked").all()
    err = _err(df, theta)
    assert np.sqrt(np.mean(err**2)) <= 0.3
    assert np.abs(err).max() <= 1.0
    tx = CX + CROSS_R * np.cos(np.radians(theta))
    ty = CY - CROSS_R * np.sin(np.radians(theta))
    assert np.hypot(df["m0_x_px"] - tx, df["m0_y_px"] - ty).max() < 0.5


def test_two_seeds_rigid_fit(spin_video):
    path, theta = spin_video
    df, summary = track_video_template(path, "240,180;340,180")
    assert summary.n_dots == 2
    assert (df["status"] == "tracked").all()
    assert (df["dots_used"] == 2).all()
    assert df["residual_px"].iloc[1:].max() < 0.3
    err = _err(df, theta)
    rmse, mx = float(np.sqrt(np.mean(err**2))), float(np.abs(err).max())
    print(f"two seeds: RMSE {rmse:.3f} deg, max {mx:.3f} deg")
    assert rmse <= 0.15
    assert mx <= 0.5
    # the rigid fit's θ is the angle of the line between the two matched seeds
    line = np.degrees(np.arctan2(-(df["m1_y_px"] - df["m0_y_px"]), df["m1_x_px"] - df["m0_x_px"]))
    assert np.abs(((line - df["theta_deg"]) + 180) % 360 - 180).max() < 1e-6


# ---------------------------------------------------------------- occlusion


def test_occluder_interpolated_then_lost_and_recovered(tmp_path):
    n = 110
    theta = np.concatenate([[0.0], np.cumsum(np.full(n - 1, 2.5))])  # 2.5 deg/frame, > 270 deg
    box = (205, 145, 275, 215)  # hides the whole pinwheel
    occ = {k: box for k in list(range(30, 34)) + list(range(60, 75))}
    path = tmp_path / "occluded.mp4"
    write(path, theta, occlude=occ)
    df, summary = track_video_template(path, [SEEDS[0]])
    st = df["status"].to_numpy()
    assert (st[30:34] == "interpolated").all()  # 4 frames <= max_gap 6
    assert (st[60:75] == "lost").all()  # 15 frames: lost, θ empty
    assert df["theta_deg"].iloc[60:75].isna().all()
    assert df["m0_x_px"].iloc[30:34].isna().all()
    assert (st[:30] == "tracked").all() and (st[34:60] == "tracked").all()
    # recovery: the wide search runs every 5 frames after the gap limit
    back = np.flatnonzero(st[75:] == "tracked")
    assert len(back) and back[0] <= 5
    assert (st[75 + back[0]:] == "tracked").all()
    ok = st == "tracked"
    err = (df["theta_deg"].to_numpy() - theta)[ok]
    assert np.abs(err).max() <= 1.0  # the turn count survives the loss (constant speed)
    ierr = (df["theta_deg"].to_numpy() - theta)[30:34]
    assert np.abs(ierr).max() <= 0.5  # linear interpolation of a constant speed
    assert summary.n_lost >= 15


def test_one_of_two_seeds_hidden_keeps_tracking(tmp_path):
    n = 60
    theta = np.linspace(0.0, 90.0, n)
    occ = {k: (205, 145, 275, 215) for k in range(20, 30)}
    path = tmp_path / "half.mp4"
    write(path, theta, occlude=occ)
    df, _ = track_video_template(path, SEEDS)
    assert (df["status"] == "tracked").all()
    assert (df["dots_used"].iloc[20:30] == 1).all()
    assert df["m0_x_px"].iloc[20:30].isna().all()
    assert df["residual_px"].iloc[20:30].isna().all()
    err = _err(df, theta)
    assert np.abs(err).max() <= 0.5


# ---------------------------------------------------------------- bad seeds


def test_bad_seeds(spin_video):
    path, _ = spin_video
    with pytest.raises(InputError, match=r"^--seed 900,100: outside the 480x360 frame") as e:
        track_video_template(path, "900,100")
    assert "\n" not in str(e.value)
    with pytest.raises(InputError, match=r"^--seed 30,30: featureless area"):
        track_video_template(path, "30,30")  # the plain background
    with pytest.raises(InputError, match=r"^--seed 5,200: too close to the edge"):
        track_video_template(path, "5,200")
    with pytest.raises(InputError, match=r"^--seed: got 'abc'"):
        track_video_template(path, "240,180;abc")


def test_round_dot_seed_rejected():
    grey = np.full((H, W), 170.0)
    _circle(grey, (200.0, 150.0), 10.0, 20.0)
    img = np.repeat(np.rint(grey).astype(np.uint8)[:, :, None], 3, axis=2)
    tr = TemplateTracker("200,150", TemplateParams(), (W, H))
    with pytest.raises(InputError, match=r"^--seed 200,150: .*looks the same rotated"):
        tr.update(Frame.from_array(0, 0.0, img))


def test_parse_seeds():
    assert parse_seeds("1,2; 3.5,-4").tolist() == [[1.0, 2.0], [3.5, -4.0]]
    assert parse_seeds([(1, 2)]).tolist() == [[1.0, 2.0]]
    with pytest.raises(InputError, match="--seed"):
        parse_seeds("")


def test_same_table_shape_as_dot_tracker(spin_video):
    """Columns before match_score are those track_video writes (for 1 dot pair per seed)."""
    path, _ = spin_video
    df, _ = track_video_template(path, SEEDS)
    base = ["frame", "time_s", "theta_deg", "status", "dots_used", "residual_px", "theta_sd_deg"]
    assert list(df.columns[:7]) == base
    assert list(df.columns[7:]) == ["m0_x_px", "m0_y_px", "m1_x_px", "m1_y_px", "match_score", "damaged", "time_estimated"]
    assert df["frame"].dtype == np.int64 and df["dots_used"].dtype == np.int64
    assert str(df["status"].dtype) == "category"


@pytest.mark.parametrize("n_seeds", [1, 2])
def test_point_map_gives_theta_in_the_mapped_plane(spin_video, n_seeds):
    """An anisotropic map (y squashed 2:1) bends the angles; θ follows the plane, for 1 and for 2 seeds."""
    path, theta = spin_video[0], spin_video[1]
    squash = np.array([1.0, 0.5])
    df, _ = track_video_template(path, SEEDS[:n_seeds], params=TemplateParams(point_map=lambda xy: xy * squash))
    # the line from the pinwheel centre to the cross (pointing right, +x, at θ = 0) seen in the squashed plane
    a = np.radians(theta - theta[0])
    expected = np.degrees(np.unwrap(np.arctan2(0.5 * np.sin(a), np.cos(a))))
    ok = df["status"] == "tracked"
    assert ok.mean() > 0.95
    assert np.max(np.abs(df.loc[ok, "theta_deg"] - expected[ok.to_numpy()])) < 1.0
    assert np.max(np.abs(expected - (theta - theta[0]))) > 10
