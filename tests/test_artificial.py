"""Tests of the synthetic scene generator (tracker.artificial)."""

from __future__ import annotations

import av
import cv2
import numpy as np
import pytest

from rotrack.tracker import artificial as A

# A small scene keeps the video tests fast.
SMALL = dict(width=320, height=240, object_radius_px=60.0, marker_offsets_px=(0.0, 25.0, 45.0),
             marker_radius_px=4.0)


def red_weight(img: np.ndarray) -> np.ndarray:
    """Redness R - max(G, B), >= 0: 0 on the grey body, stick and background."""
    f = img.astype(float)
    return np.clip(f[..., 2] - np.maximum(f[..., 0], f[..., 1]), 0.0, None)


def red_centroid(img: np.ndarray, xy, win: int) -> np.ndarray:
    x0, y0 = int(round(xy[0])), int(round(xy[1]))
    w = red_weight(img[y0 - win:y0 + win + 1, x0 - win:x0 + win + 1])
    ys, xs = np.mgrid[y0 - win:y0 + win + 1, x0 - win:x0 + win + 1]
    return np.array([(w * xs).sum() / w.sum(), (w * ys).sum() / w.sum()])


def in_red_hsv(bgr_pixels: np.ndarray) -> np.ndarray:
    hsv = cv2.cvtColor(bgr_pixels.reshape(-1, 1, 3), cv2.COLOR_BGR2HSV).reshape(-1, 3).astype(int)
    h, s, v = hsv.T
    return ((h <= 10) | (h >= 170)) & (s > 150) & (v > 120)


# ---------------------------------------------------------------- geometry

def test_marker_positions_ccw_on_screen():
    spec = A.SceneSpec()                       # stick up at θ = 0, offsets 0, 70, 125
    c = (640.0, 360.0)
    up = A.marker_positions(spec, 0.0, c)
    np.testing.assert_allclose(up, [[640, 360], [640, 290], [640, 235]], atol=1e-9)
    left = A.marker_positions(spec, 90.0, c)   # CCW on screen: up -> left
    np.testing.assert_allclose(left, [[640, 360], [570, 360], [515, 360]], atol=1e-9)
    right = A.marker_positions(spec, -90.0, c)
    np.testing.assert_allclose(right[2], [765, 360], atol=1e-9)
    # Conventions: the angle of a dot seen from the centre, atan2(-dy, dx), is stick angle + θ.
    p = A.marker_positions(spec, 33.0, c)[2] - c
    assert np.degrees(np.arctan2(-p[1], p[0])) == pytest.approx(123.0)


def test_marker_positions_vectorised_matches_scalar():
    spec = A.SceneSpec()
    th = np.array([0.0, 12.5, -170.0, 725.0])
    cs = np.array([[640.0, 360.0], [641.2, 359.1], [10.0, 20.0], [-5.0, 700.0]])
    many = A.marker_positions(spec, th, cs)
    assert many.shape == (4, 3, 2)
    for k in range(4):
        np.testing.assert_allclose(many[k], A.marker_positions(spec, th[k], cs[k]), atol=1e-12)
    one_centre = A.marker_positions(spec, th, (640.0, 360.0))
    np.testing.assert_allclose(one_centre[:, 0], np.tile([640.0, 360.0], (4, 1)))


# ---------------------------------------------------------------- rendering

@pytest.mark.parametrize("theta", [0.0, 33.3, -71.9, 180.0])
def test_dots_are_subpixel_exact(theta):
    spec = A.SceneSpec(noise_sigma=0.0)
    centre = (640.37, 360.81)
    img = A.render_frame(spec, theta, centre)
    assert img.shape == (720, 1280, 3) and img.dtype == np.uint8
    for xy in A.marker_positions(spec, theta, centre):
        err = red_centroid(img, xy, win=11) - xy
        assert np.abs(err).max() < 0.05, (xy, err)


def test_dots_subpixel_exact_with_optical_blur():
    spec = A.SceneSpec(noise_sigma=0.0, blur_sigma_px=1.2)
    centre = (639.81, 361.26)
    img = A.render_frame(spec, 21.0, centre)
    for xy in A.marker_positions(spec, 21.0, centre):
        assert np.abs(red_centroid(img, xy, win=13) - xy).max() < 0.05


def test_noise_level_and_reproducibility():
    spec = A.SceneSpec(noise_sigma=5.0)
    clean = A.render_frame(A.SceneSpec(noise_sigma=0.0), 10.0, (640, 360))
    a = A.render_frame(spec, 10.0, (640, 360), rng=np.random.default_rng(7))
    b = A.render_frame(spec, 10.0, (640, 360), rng=np.random.default_rng(7))
    c = A.render_frame(spec, 10.0, (640, 360), rng=np.random.default_rng(8))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    patch = (slice(20, 120), slice(560, 720))           # flat background between the fingers
    d = a[patch].astype(float) - clean[patch]
    assert abs(d.mean()) < 0.2
    assert d.std() == pytest.approx(5.0, abs=0.25)


def test_red_fingers_are_as_red_as_the_dots():
    base = dict(distractors=False)
    centre = (640.0, 360.0)
    red = A.render_frame(A.SceneSpec(**base), 0.0, centre, rng=1)      # with noise
    none = A.render_frame(A.SceneSpec(**base, noise_sigma=0.0, fingers=None), 0.0, centre)
    red_clean = A.render_frame(A.SceneSpec(**base, noise_sigma=0.0), 0.0, centre)
    finger = np.any(red_clean != none, axis=2).astype(np.uint8)
    finger = cv2.erode(finger, np.ones((5, 5), np.uint8)).astype(bool)   # drop anti-aliased edges
    assert finger.sum() > 20000                          # large blobs
    assert in_red_hsv(red[finger]).mean() > 0.99
    yy, xx = np.mgrid[:720, :1280]
    spec = A.SceneSpec(**base)
    for x, y in A.marker_positions(spec, 0.0, centre):
        dot = np.hypot(xx - x, yy - y) < 0.6 * spec.marker_radius_px
        assert in_red_hsv(red[dot]).mean() > 0.99
    # The fingers touch the rim, right next to the disc.
    assert finger[360, 640 - 160 - 6] and finger[360, 640 + 160 + 6]
    blue = A.render_frame(A.SceneSpec(**base, fingers="blue"), 0.0, centre, rng=1)
    assert in_red_hsv(blue[finger]).mean() < 0.01


def test_occluded_dot_is_covered():
    for fingers, colour in (("red", (38, 36, 200)), (None, (128, 128, 128))):
        spec = A.SceneSpec(noise_sigma=0.0, fingers=fingers)
        centre = (640.4, 360.3)
        img = A.render_frame(spec, -90.0, centre, occluded=[2])
        m = A.marker_positions(spec, -90.0, centre)
        x, y = np.round(m[2]).astype(int)
        r = int(spec.marker_radius_px) + 1
        assert (img[y - r:y + r + 1, x - r:x + r + 1] == colour).all()
        # The other dots are still there.
        free = A.render_frame(spec, -90.0, centre)
        x1, y1 = np.round(m[1]).astype(int)
        assert np.array_equal(img[y1 - r:y1 + r + 1, x1 - r:x1 + r + 1],
                              free[y1 - r:y1 + r + 1, x1 - r:x1 + r + 1])


def test_fingers_fixed_in_the_frame():
    spec = A.SceneSpec(noise_sigma=0.0, distractors=False)
    a = A.render_frame(spec, 0.0, (640.0, 360.0))
    b = A.render_frame(spec, 40.0, (646.0, 357.0), grip_xy=(640.0, 360.0))
    yy, xx = np.mgrid[:720, :1280]
    outside = np.hypot(xx - 643.0, yy - 358.5) > 160 + 6    # away from both discs
    assert np.array_equal(a[outside], b[outside])


# ---------------------------------------------------------------- video

def test_render_video_truth_table(tmp_path):
    spec = A.SceneSpec(**SMALL)
    n = 30
    theta = A.smooth_step_theta(n, fps=30.0, steps=[(0.2, 25.0)])
    drift = np.stack([159.5 + np.linspace(0, 3, n), np.full(n, 119.5)], axis=1)
    truth = A.render_video(tmp_path / "s.mp4", theta, spec=spec, centre_xy=drift,
                           occlusions=[(2, 5, 9)], seed=3)
    assert list(truth.columns) == [
        "frame", "time_s", "theta_deg", "cx_px", "cy_px",
        "m0_x_px", "m0_y_px", "m0_visible", "m1_x_px", "m1_y_px", "m1_visible",
        "m2_x_px", "m2_y_px", "m2_visible", "in_frame"]
    assert truth["frame"].tolist() == list(range(n))
    np.testing.assert_allclose(truth["time_s"], np.arange(n) / 30.0)
    np.testing.assert_allclose(truth["theta_deg"], theta)
    np.testing.assert_allclose(truth[["cx_px", "cy_px"]], drift)
    m = A.marker_positions(spec, theta, drift)
    np.testing.assert_allclose(truth[["m2_x_px", "m2_y_px"]], m[:, 2])
    assert np.flatnonzero(~truth["m2_visible"]).tolist() == [5, 6, 7, 8, 9]
    assert truth["m0_visible"].all() and truth["m1_visible"].all() and truth["in_frame"].all()
    cap = cv2.VideoCapture(str(tmp_path / "s.mp4"))
    count = 0
    while cap.read()[0]:
        count += 1
    assert count == n
    assert cap.get(cv2.CAP_PROP_FRAME_WIDTH) == 320 and cap.get(cv2.CAP_PROP_FRAME_HEIGHT) == 240


def test_render_video_vfr_times_start_at_zero(tmp_path):
    spec = A.SceneSpec(**SMALL, noise_sigma=0.0)
    times = 2.0 + np.array([0, 3000, 6003, 9000, 15000]) / 90000.0
    truth = A.render_video(tmp_path / "v.mp4", np.zeros(5), spec=spec, times_s=times)
    np.testing.assert_allclose(truth["time_s"], times - 2.0, atol=1e-12)
    cap = cv2.VideoCapture(str(tmp_path / "v.mp4"))
    got = []
    while cap.read()[0]:
        got.append(cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0)
    np.testing.assert_allclose(got, times - 2.0, atol=1e-6)


def test_flyout_leaves_the_frame_with_motion_blur():
    spec = A.SceneSpec(**SMALL, noise_sigma=0.0)
    n = 20
    theta0 = np.full(n, 10.0)
    centre0 = np.tile([159.5, 119.5], (n, 1))
    theta, centre = A.flyout(theta0, centre0, start_frame=8, fps=30.0)
    assert (theta0 == 10.0).all() and (centre0 == [159.5, 119.5]).all()     # inputs untouched
    np.testing.assert_allclose(theta[:9], 10.0)
    np.testing.assert_allclose(theta[9] - theta[8], 1500.0 / 30.0)
    np.testing.assert_allclose(np.hypot(*(centre[9] - centre[8])), 3000.0 / 30.0)
    truth, frames = A.render_frames(theta, spec=spec, centre_xy=centre)
    out = np.flatnonzero(~truth["in_frame"])
    assert truth["in_frame"][:9].all() and out.size and out[0] <= 8 + 5
    assert not truth["in_frame"][out[0]:].any()
    assert not truth.loc[out[0]:, ["m0_visible", "m1_visible", "m2_visible"]].to_numpy().any()
    frames = list(frames)
    # Static frames render as the single pose; fast ones are motion blurred (averaged sub-poses).
    grip = centre[0]
    assert np.array_equal(frames[3], A.render_frame(spec, theta[3], centre[3], grip_xy=grip))
    sharp9 = A.render_frame(spec, theta[9], centre[9], grip_xy=grip)
    assert np.abs(frames[9].astype(int) - sharp9).max() > 50
    # Once the object has gone, the frame is the empty scene.
    empty = A.render_frame(spec, 0.0, (-1000.0, -1000.0), grip_xy=grip)
    assert np.array_equal(frames[-1], empty)


def test_smooth_step_theta():
    fps, tau = 100.0, 0.3
    th = A.smooth_step_theta(300, fps=fps, steps=[(0.5, 30.0), (1.5, -10.0)], tau_s=tau)
    assert th.shape == (300,)
    assert (th[:51] == 0).all()
    assert th[50 + 30] == pytest.approx(30.0 * (1 - np.exp(-1)), rel=1e-9)   # one τ after the step
    assert th[149] == pytest.approx(30.0 * (1 - np.exp(-0.99 / tau)), rel=1e-9)
    # Superposition: the second step starts from wherever θ is.
    expected = 30.0 * (1 - np.exp(-2.49 / tau)) - 40.0 * (1 - np.exp(-1.49 / tau))
    assert th[299] == pytest.approx(expected, rel=1e-9)
    assert abs(th[299] + 10.0) < 0.3
    t = np.array([0.0, 0.4, 0.8])
    np.testing.assert_allclose(A.smooth_step_theta(3, steps=[(0.4, 5.0)], tau_s=tau, times_s=t),
                               [0.0, 0.0, 5.0 * (1 - np.exp(-0.4 / tau))])


# ---------------------------------------------------------------- bad arguments

@pytest.mark.parametrize("kwargs, name", [
    (dict(width=-5), "width"),
    (dict(height=721.5), "height"),
    (dict(object_radius_px=0.0), "object_radius_px"),
    (dict(marker_offsets_px=(5.0, 70.0)), "marker_offsets_px"),
    (dict(marker_offsets_px=(0.0, 70.0, 65.0)), "marker_offsets_px"),
    (dict(marker_offsets_px=(0.0, 200.0)), "marker_offsets_px"),
    (dict(marker_bgr=(0, 0, 300)), "marker_bgr"),
    (dict(fingers="green"), "fingers"),
    (dict(noise_sigma=-1.0), "noise_sigma"),
    (dict(blur_sigma_px=float("nan")), "blur_sigma_px"),
    (dict(motion_blur_samples=0), "motion_blur_samples"),
])
def test_scene_spec_rejects_bad_values(kwargs, name):
    with pytest.raises(ValueError, match=name) as exc:
        A.SceneSpec(**kwargs)
    assert repr(next(iter(kwargs.values())))[:4] in str(exc.value)      # the value received


def test_functions_reject_bad_arguments(tmp_path):
    spec = A.SceneSpec(**SMALL)
    with pytest.raises(ValueError, match="occluded"):
        A.render_frame(spec, 0.0, (160, 120), occluded=[3])
    with pytest.raises(ValueError, match="centre_xy"):
        A.render_frame(spec, 0.0, (160, 120, 1))
    with pytest.raises(ValueError, match="occlusions"):
        A.render_video(tmp_path / "x.mp4", np.zeros(5), spec=spec, occlusions=[(0, 3, 9)])
    with pytest.raises(ValueError, match="times_s"):
        A.render_video(tmp_path / "x.mp4", np.zeros(3), spec=spec, times_s=[0.0, 0.1])
    with pytest.raises(ValueError, match="spec"):
        A.render_video(tmp_path / "x.mp4", np.zeros(3), spec=A.SceneSpec(width=321, height=240))
    with pytest.raises(ValueError, match="tau_s"):
        A.smooth_step_theta(10, steps=[(0.1, 5.0)], tau_s=0.0)
    with pytest.raises(ValueError, match="start_frame"):
        A.flyout(np.zeros(5), (160, 120), start_frame=5)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- scene features

def test_lookalikes_attached_turn_with_the_object_fixed_ones_stay(tmp_path):
    spec = A.SceneSpec(**SMALL, noise_sigma=0.0, distractors=False, fingers=None,
                       lookalikes=(A.LookAlike(45.0, 90.0 + 70.0),                      # beside the outer dot
                                   A.LookAlike(100.0, -30.0, attached=False)))          # on the rig
    c = np.array([159.5, 119.5])
    for th in (0.0, 33.0):
        img = A.render_frame(spec, th, c)
        pos = A.lookalike_positions(spec, [th], [c], c)[0]
        a = np.radians(160.0 + th)
        np.testing.assert_allclose(pos[0], c + 45.0 * np.array([np.cos(a), -np.sin(a)]), atol=1e-9)
        np.testing.assert_allclose(pos[1], c + 100.0 * np.array([np.cos(np.radians(-30)), np.sin(np.radians(30))]),
                                   atol=1e-9)
        for xy in pos:                       # a dot-sized red blob where the truth says
            np.testing.assert_allclose(red_centroid(img, xy, 7), xy, atol=0.05)
            assert red_weight(img)[int(round(xy[1])), int(round(xy[0]))] > 150


def test_lookalike_shown_while_a_dot_is_hidden_and_truth_says_so(tmp_path):
    fps, n = 30.0, 30
    spec = A.SceneSpec(**SMALL, noise_sigma=0.0,
                       lookalikes=(A.LookAlike(45.0, 90.0 + 50.0, shown_s=(10 / fps, 19 / fps)),))
    truth, frames = A.render_frames(np.zeros(n), spec=spec, fps=fps, occlusions=[(2, 10, 19)])
    frames = list(frames)
    assert truth["l0_visible"].tolist() == [10 <= k <= 19 for k in range(n)]
    assert truth["m2_visible"].tolist() == [not (10 <= k <= 19) for k in range(n)]
    xy = truth.loc[0, ["l0_x_px", "l0_y_px"]].to_numpy(float)
    x, y = int(round(xy[0])), int(round(xy[1]))
    assert red_weight(frames[5])[y, x] < 5          # not yet there
    assert red_weight(frames[15])[y, x] > 150       # shown while the outer dot is covered
    assert red_weight(frames[25])[y, x] < 5


def test_fixed_lookalike_behind_the_disc_is_covered():
    spec = A.SceneSpec(**SMALL, noise_sigma=0.0, lookalikes=(A.LookAlike(30.0, 0.0, attached=False),))
    truth, frames = A.render_frames(np.zeros(3), spec=spec)
    assert not truth["l0_visible"].any()
    img = next(frames)
    x, y = truth.loc[0, ["l0_x_px", "l0_y_px"]].round().astype(int)
    np.testing.assert_array_equal(img[y, x], spec.body_bgr)


@pytest.mark.parametrize("kind", A.TEXTURES)
def test_textured_background_is_static_seeded_and_keeps_its_mean(kind):
    tex = A.Texture(kind, contrast=50.0, scale_px=20.0, seed=4)
    spec = A.SceneSpec(**SMALL, noise_sigma=0.0, fingers=None, distractors=False, texture=tex,
                       background_bgr=(70, 90, 140))
    a = A.render_frame(spec, 0.0, (159.5, 119.5)).astype(float)
    b = A.render_frame(spec, 40.0, (159.5, 119.5)).astype(float)
    outside = np.hypot(*np.mgrid[:240, :320][::-1] - np.array([159.5, 119.5])[:, None, None]) > 65
    assert np.array_equal(a[outside], b[outside])                   # static behind the object
    grey = a[outside].mean(axis=1)
    assert grey.std() > 8.0                                         # really textured
    if kind == "random":
        np.testing.assert_allclose(a[outside].mean(axis=0), (70, 90, 140), atol=8.0)
    other = A.render_frame(A.SceneSpec(**{**spec.__dict__, "texture": A.Texture(kind, 50.0, 20.0, seed=5)}),
                           0.0, (159.5, 119.5)).astype(float)
    assert np.abs(other[outside] - a[outside]).mean() > 3.0         # the seed matters


def test_distractor_colour():
    spec = A.SceneSpec(**SMALL, noise_sigma=0.0, fingers=None, distractor_bgr=(200, 90, 20))
    img = A.render_frame(spec, 0.0, (159.5, 119.5))
    tape_centre = (round(0.14 * 320), round(0.86 * 240))
    np.testing.assert_array_equal(img[tape_centre[1], tape_centre[0]], (200, 90, 20))


@pytest.mark.parametrize("make, message", [
    (lambda: A.LookAlike(-1.0, 0.0), "LookAlike.distance_px = -1.0 is invalid: expected a finite number >= 0"),
    (lambda: A.LookAlike(5.0, 0.0, shown_s=(2.0, 1.0)), "LookAlike.shown_s = (2.0, 1.0) is invalid"),
    (lambda: A.Texture("tiles"), "Texture.kind = 'tiles' is invalid: expected one of 'brick', 'random'"),
    (lambda: A.SceneSpec(lookalikes=(3,)), "SceneSpec.lookalikes = (3) is invalid: expected a tuple of LookAlike"),
    (lambda: A.SceneSpec(texture="brick"), "SceneSpec.texture = 'brick' is invalid: expected a Texture or None"),
])
def test_feature_specs_reject_bad_values(make, message):
    with pytest.raises(ValueError) as exc:
        make()
    assert str(exc.value).startswith(message)
