"""Plane rectification (calibration.plane): generated scenes seen by a tilted camera.

The rendered frames of tracker.artificial are taken as the plane of rotation
(scaled to mm, MM_PER_PX); a pinhole camera (focal length F px) tilted by 20°
about a horizontal or a diagonal axis through the disc centre looks at it:
H = K [r1 r2 t] S maps rendered px -> tilted-camera px (S: rendered px ->
plane mm, t = (0, 0, F * MM_PER_PX) so the disc keeps about its size).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from rotrack.calibration.camera import CameraModel
from rotrack.errors import InputError
from rotrack.calibration.plane import (PlaneMap, plane_from_ellipse, plane_from_ellipse_params,
                               plane_from_points, procrustes_angle_deg, rectified_angle_deg)
from rotrack.tracker import artificial as A

from tests.helpers import (PLANE_CENTRE as CENTRE, PLANE_F as F, PLANE_MM_PER_PX as MM_PER_PX,  # noqa: E402
                           PLANE_SPEC as SPEC, PLANE_TILT_DEG as TILT_DEG, mapped, tilt_homography)

W, H = SPEC.width, SPEC.height
R_MM = SPEC.object_radius_px * MM_PER_PX
AXES = {"horizontal": (1.0, 0.0, 0.0), "diagonal": (1.0, 1.0, 0.0)}
THETAS = np.linspace(0.0, 180.0, 37)
E2E_THETAS = THETAS[::3]                  # 0, 15, ... 180
NOISE_PX = 0.05
TOL_DEG = 0.2


def wrap(d):
    return (np.asarray(d) + 180.0) % 360.0 - 180.0


def angle_errors(points_txy: np.ndarray, plane, thetas=THETAS) -> np.ndarray:
    """Rigid-fit angle frame 0 -> frame k, minus θ truth (θ_0 = 0), degrees."""
    return wrap(rectified_angle_deg(points_txy[0], points_txy, plane) - thetas)


def rim(n: int) -> tuple[np.ndarray, np.ndarray]:
    """n points on the disc rim: (rendered px, plane mm)."""
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False) + 0.3
    px = CENTRE + SPEC.object_radius_px * np.stack([np.cos(a), np.sin(a)], 1)
    return px, R_MM * np.stack([np.cos(a), np.sin(a)], 1)


# ---------------------------------------------------------------- geometry

@pytest.mark.parametrize("axis", AXES)
def test_tilt_bends_raw_angles_and_rectification_straightens_them(axis):
    rng = np.random.default_rng(7)
    Hm, _ = tilt_homography(AXES[axis])
    truth = A.marker_positions(SPEC, THETAS, CENTRE)                 # (T, 3, 2) rendered px
    exact = mapped(Hm, truth)                                        # in the tilted view
    seen = exact + rng.normal(0, NOISE_PX, truth.shape)              # measured

    raw = np.abs(angle_errors(seen, None)).max()
    # Foreshortening by cos 20°: up to atan((1 - c) / (2 sqrt c)) = 1.78° for one angle; the
    # diagonal tilt also bends the reference direction (stick up), doubling it.
    assert raw > (2.0 if axis == "diagonal" else 1.5), raw

    # 1. four rim points + the centre with known mm
    rim_px, rim_mm = rim(4)
    img_pts = np.vstack([mapped(Hm, rim_px), mapped(Hm, CENTRE[None])]) + rng.normal(0, NOISE_PX, (5, 2))
    pm = plane_from_points(img_pts, np.vstack([rim_mm, [[0.0, 0.0]]]))
    assert pm.method == "points" and pm.units == "mm" and pm.residual_max < 0.05
    e_points = np.abs(angle_errors(seen, pm)).max()
    assert e_points <= TOL_DEG, e_points

    # 2. the disc outline: ellipse fitted to the tilted rim (+ noise)
    out_px, _ = rim(720)
    outline = mapped(Hm, out_px) + rng.normal(0, NOISE_PX, (720, 2))
    ell = cv2.fitEllipse(outline.astype(np.float32))
    pe = plane_from_ellipse_params(*ell, radius_mm=R_MM)
    e_affine = np.abs(angle_errors(seen, pe)).max()
    assert e_affine <= TOL_DEG, e_affine
    assert pe.tilt_deg == pytest.approx(TILT_DEG, abs=1.0)
    # with the measured centre dot, the map is projective
    pc = plane_from_ellipse_params(*ell, radius_mm=R_MM, centre_xy=seen[0, 0])
    e_proj = np.abs(angle_errors(seen, pc)).max()
    assert e_proj <= TOL_DEG, e_proj

    # the models' own residual, on exact points: affine = the perspective residual, projective = 0
    clean = cv2.fitEllipse(mapped(Hm, out_px).astype(np.float32))
    m_affine = np.abs(angle_errors(exact, plane_from_ellipse_params(*clean))).max()
    m_proj = np.abs(angle_errors(exact, plane_from_ellipse_params(*clean, centre_xy=exact[0, 0]))).max()
    assert 0.01 < m_affine < 0.1 and m_proj < 1e-3, (m_affine, m_proj)
    print(f"\n[{axis} {TILT_DEG:g}° tilt, f={F:g} px, noise {NOISE_PX} px] max |angle error| raw {raw:.3f}°, "
          f"points {e_points:.3f}°, ellipse affine {e_affine:.3f}°, ellipse+centre {e_proj:.3f}°; "
          f"noise-free model residual: affine {m_affine:.3f}°, ellipse+centre {m_proj:.1e}°")


def test_ellipse_params_maps_the_tilted_disc_onto_a_circle():
    Hm, S = tilt_homography(AXES["diagonal"])
    out_px, out_mm = rim(360)
    outline = mapped(Hm, out_px)
    e = cv2.fitEllipse(outline.astype(np.float32))
    # projective map with the exact image of the centre: the rim lands on the circle
    pc = plane_from_ellipse_params(*e, radius_mm=R_MM, centre_xy=mapped(Hm, CENTRE[None])[0])
    r = np.linalg.norm(pc.apply(outline), axis=1)
    np.testing.assert_allclose(r, R_MM, atol=0.01)
    np.testing.assert_allclose(pc.apply(mapped(Hm, CENTRE[None])), [[0.0, 0.0]], atol=1e-9)
    # affine map: exact circle only for the weak-perspective part; units px without radius_mm
    pa = plane_from_ellipse_params(*e)
    assert pa.units == "px"
    r = np.linalg.norm(pa.apply(outline), axis=1)
    assert np.abs(r - max(e[1]) / 2).max() < 0.02 * max(e[1])


# ---------------------------------------------------------------- real pixels

def red_dots(img: np.ndarray, centre_xy, radius_px: float) -> np.ndarray:
    """Centroids of the red dots on the disc (HSV threshold + weighted moments), centre dot first."""
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    h, s, v = cv2.split(hsv)
    mask = (((h <= 10) | (h >= 170)) & (s > 120) & (v > 100)).astype(np.uint8)
    n, lab, stats, cents = cv2.connectedComponentsWithStats(mask)
    f = img.astype(float)
    red = np.clip(f[..., 2] - np.maximum(f[..., 0], f[..., 1]), 0, None)
    area_dot = math.pi * SPEC.marker_radius_px ** 2
    found = []
    for k in range(1, n):
        if not 0.4 * area_dot < stats[k, cv2.CC_STAT_AREA] < 1.8 * area_dot:
            continue
        if np.hypot(*(cents[k] - centre_xy)) > 0.9 * radius_px:
            continue
        x0, y0, bw, bh = stats[k, :4]
        x0, y0 = x0 - 3, y0 - 3
        win = red[y0:y0 + bh + 6, x0:x0 + bw + 6]
        sel = cv2.dilate((lab[y0:y0 + bh + 6, x0:x0 + bw + 6] == k).astype(np.uint8), np.ones((5, 5), np.uint8))
        wgt = win * sel
        ys, xs = np.mgrid[y0:y0 + wgt.shape[0], x0:x0 + wgt.shape[1]]
        found.append([(wgt * xs).sum() / wgt.sum(), (wgt * ys).sum() / wgt.sum()])
    found = np.array(found)
    assert len(found) == SPEC.n_markers, found
    c0 = found[np.argmin(np.linalg.norm(found - centre_xy, axis=1))]
    return found[np.argsort(np.linalg.norm(found - c0, axis=1))]


@pytest.fixture(scope="module")
def warped_scenes():
    """Rendered frames (θ 0..180 every 15°) warped into both tilted views, with the dots found."""
    thetas = E2E_THETAS
    truth, frames = A.render_frames(thetas, spec=SPEC, seed=3)
    homs = {k: tilt_homography(a)[0] for k, a in AXES.items()}
    out = {k: {"frame0": None, "dots": []} for k in AXES}
    for i, img in enumerate(frames):
        for k, Hm in homs.items():
            warped = cv2.warpPerspective(img, Hm, (W, H), flags=cv2.INTER_LINEAR,
                                         borderMode=cv2.BORDER_REPLICATE)
            if i == 0:
                out[k]["frame0"] = warped
            out[k]["dots"].append(red_dots(warped, mapped(Hm, CENTRE[None])[0], SPEC.object_radius_px))
    for k, Hm in homs.items():
        out[k]["dots"] = np.array(out[k]["dots"])
        exact = mapped(Hm, A.marker_positions(SPEC, thetas, CENTRE))
        out[k]["dot_err_px"] = np.abs(out[k]["dots"] - exact).max()
        out[k]["H"] = Hm
    return out


@pytest.mark.parametrize("axis", AXES)
def test_end_to_end_warped_frames(axis, warped_scenes):
    sc = warped_scenes[axis]
    dots = sc["dots"]
    assert sc["dot_err_px"] < 0.15, sc["dot_err_px"]
    raw = np.abs(angle_errors(dots, None, E2E_THETAS)).max()
    assert raw > (2.0 if axis == "diagonal" else 1.5), raw

    pe = plane_from_ellipse(sc["frame0"], near_xy=dots[0, 0], radius_mm=R_MM, source=f"{axis}.png")
    assert pe.method == "ellipse" and pe.units == "mm"
    assert pe.tilt_deg == pytest.approx(TILT_DEG, abs=1.0)
    assert pe.residual_rms < 0.2              # mm (0.8 px): the outline is elliptical
    e_affine = np.abs(angle_errors(dots, pe, E2E_THETAS)).max()
    pc = plane_from_ellipse(sc["frame0"], radius_mm=R_MM, centre_xy=dots[0, 0], source=f"{axis}.png")
    e_proj = np.abs(angle_errors(dots, pc, E2E_THETAS)).max()

    rng = np.random.default_rng(11)
    rim_px, rim_mm = rim(6)
    pp = plane_from_points(mapped(sc["H"], rim_px) + rng.normal(0, NOISE_PX, (6, 2)), rim_mm)
    e_points = np.abs(angle_errors(dots, pp, E2E_THETAS)).max()
    print(f"\n[{axis} end-to-end] max |angle error| raw {raw:.3f}°, ellipse affine {e_affine:.3f}°, "
          f"ellipse+centre {e_proj:.3f}°, points {e_points:.3f}°; dot centroids within {sc['dot_err_px']:.3f} px")
    assert e_affine <= TOL_DEG, e_affine
    assert e_proj <= TOL_DEG, e_proj
    assert e_points <= TOL_DEG, e_points


# ---------------------------------------------------------------- conventions and API

def test_plane_frame_keeps_the_sign_of_theta():
    # a plane given in mm with y down (the image's handedness): CCW on screen stays positive
    px = np.array([[100.0, 100.0], [500.0, 100.0], [500.0, 400.0], [100.0, 400.0]])
    pm = plane_from_points(px, (px - px[0]) * 0.1)
    ref = A.marker_positions(SPEC, 0.0, (300.0, 250.0))
    cur = A.marker_positions(SPEC, 30.0, (300.0, 250.0))
    assert rectified_angle_deg(ref, cur, pm) == pytest.approx(30.0, abs=1e-9)
    assert rectified_angle_deg(ref, cur, None) == pytest.approx(30.0, abs=1e-9)
    # a mirrored plane (y up) would flip θ: refused
    with pytest.raises(InputError, match="mirrored"):
        plane_from_points(px, (px - px[0]) * [0.1, -0.1])


def test_points_exact_homography_apply_and_nan():
    Hm, S = tilt_homography(AXES["horizontal"])
    px, mm = rim(8)
    pm = plane_from_points(mapped(Hm, px), mm)
    assert pm.residual_max < 1e-4 and pm.n_points == 8
    q = np.array([[700.0, 300.0], [1.0, 1.0], [500.0, 420.0]])
    seen = mapped(Hm, q)
    seen[1, 0] = np.nan
    out = pm.apply(seen)
    np.testing.assert_allclose(out[[0, 2]], mapped(S, q[[0, 2]]), atol=1e-6)
    assert np.isnan(out[1]).all()
    np.testing.assert_allclose(pm.to_image(out[[0, 2]]), mapped(Hm, q[[0, 2]]), atol=1e-6)
    assert pm.apply(np.zeros((0, 2))).shape == (0, 2)


def test_points_with_camera_undistorts_first():
    cam = CameraModel(image_size=(W, H), camera_matrix=((900.0, 0, 643.0), (0, 900.0, 357.0), (0, 0, 1.0)),
                      dist_coeffs=(-0.25, 0.08, 0.0, 0.0, 0.0), rms_px=0.1, n_views_used=12,
                      n_views_skipped=0, board=(9, 6, 25.0))
    Hm, _ = tilt_homography(AXES["diagonal"])
    Hm = np.array([[1.0, 0, 330.0], [0, 1.0, 170.0], [0, 0, 1.0]]) @ Hm   # disc in the lower right
    px, mm = rim(6)
    seen = cam.distort_points(mapped(Hm, px))
    truth = mapped(Hm, A.marker_positions(SPEC, THETAS, CENTRE))
    dots = cam.distort_points(truth.reshape(-1, 2)).reshape(truth.shape)
    assert np.abs(angle_errors(dots, plane_from_points(seen, mm))).max() > 0.3   # lens ignored: bent
    pm = plane_from_points(seen, mm, camera=cam)
    assert pm.residual_max < 1e-4
    assert np.abs(angle_errors(dots, pm)).max() < 1e-3


def test_plane_json_round_trip(tmp_path):
    cam = CameraModel(image_size=(W, H), camera_matrix=((900.0, 0, 643.0), (0, 901.0, 357.0), (0, 0, 1.0)),
                      dist_coeffs=(-0.25, 0.08, 0.001, -0.002, 0.0), rms_px=0.13, n_views_used=12,
                      n_views_skipped=3, board=(9, 6, 25.0), source="board.mp4")
    Hm, _ = tilt_homography(AXES["diagonal"])
    px, mm = rim(5)
    pm = plane_from_points(mapped(Hm, px), mm, camera=cam, source="clicks")
    pe = plane_from_ellipse_params((640.0, 360.0), (300.0, 320.0), 12.5, centre_xy=(641.0, 362.0))
    for k, p in enumerate((pm, pe)):
        f = tmp_path / f"plane{k}.json"
        p.to_json(f)
        back = PlaneMap.from_json(f)
        assert back == p
    import json
    d = json.loads((tmp_path / "plane1.json").read_text())
    assert d["format"] == "rotrack.plane" and d["method"] == "ellipse" and d["units"] == "px"
    assert d["ellipse"]["axes_px"] == [300.0, 320.0] and d["centre_xy_px"] == [641.0, 362.0]
    del d["homography"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    with pytest.raises(InputError, match=r"bad\.json: field 'homography' missing"):
        PlaneMap.from_json(bad)
    with pytest.raises(InputError, match="no such file"):
        PlaneMap.from_json(tmp_path / "absent.json")
    d = json.loads((tmp_path / "plane1.json").read_text())
    bad.write_text(json.dumps(dict(d, version=3)))
    with pytest.raises(InputError, match=r"bad\.json: field 'version' is 3, expected 1$"):
        PlaneMap.from_json(bad)
    bad.write_text(json.dumps(dict(d, camera={"format": "rotrack.camera", "rms_px": 0.1})))
    with pytest.raises(InputError, match=r"bad\.json: field 'camera': field 'image_size_px' missing$"):
        PlaneMap.from_json(bad)


def test_procrustes_vectorised_and_nan():
    ref = A.marker_positions(SPEC, 0.0, CENTRE)
    cur = A.marker_positions(SPEC, np.array([10.0, -170.0, 180.0]), CENTRE + 5.0)
    np.testing.assert_allclose(procrustes_angle_deg(ref, cur), [10.0, -170.0, 180.0], atol=1e-9)
    cur[0, 2] = np.nan                                      # one missing dot: 2 left
    assert procrustes_angle_deg(ref, cur[0]) == pytest.approx(10.0)
    cur[1, 1:] = np.nan                                     # one dot left: undefined
    assert math.isnan(procrustes_angle_deg(ref, cur[1]))


# ---------------------------------------------------------------- errors

def test_point_errors_are_one_line_input_errors():
    sq = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    with pytest.raises(InputError, match=r"^clicks: needs at least 4 points, got 3$"):
        plane_from_points(sq[:3], sq[:3], source="clicks")
    with pytest.raises(InputError, match="image_xy has 4 points but plane_mm has 3"):
        plane_from_points(sq, sq[:3], source="clicks")
    line = np.stack([np.linspace(0, 100, 5), np.linspace(0, 50, 5)], 1)
    with pytest.raises(InputError, match="the image_xy points are collinear"):
        plane_from_points(line, np.vstack([sq, [[5.0, 5.0]]]))
    with pytest.raises(InputError, match="the plane_mm points are collinear"):
        plane_from_points(np.vstack([sq, [[5.0, 5.0]]]), line)
    three_on_a_line = np.array([[0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    with pytest.raises(InputError, match="general position"):
        plane_from_points(three_on_a_line, sq)
    with pytest.raises(InputError, match="non-finite"):
        plane_from_points(np.vstack([sq[:3], [[np.nan, 1.0]]]), sq)


def test_no_ellipse_found():
    dark = np.full((240, 320, 3), 60, np.uint8)
    with pytest.raises(InputError, match=r"^empty\.png: no light elliptical outline found"):
        plane_from_ellipse(dark, source="empty.png")
    square = dark.copy()
    square[40:200, 80:240] = 220                            # light, but not elliptical
    with pytest.raises(InputError, match="square.png: no light elliptical outline"):
        plane_from_ellipse(square, source="square.png")
    disc = dark.copy()
    cv2.circle(disc, (160, 120), 80, (220, 220, 220), -1, cv2.LINE_AA)
    with pytest.raises(InputError, match="containing near_xy"):
        plane_from_ellipse(disc, near_xy=(10.0, 10.0), source="disc.png")
    pm = plane_from_ellipse(disc, near_xy=(160.0, 120.0))
    assert pm.tilt_deg < 3.0 and pm.units == "px"
    with pytest.raises(InputError, match="not the image of the circle's centre"):
        plane_from_ellipse(disc, centre_xy=(190.0, 120.0), source="disc.png")
    with pytest.raises(InputError, match="radius_mm"):
        plane_from_ellipse(disc, radius_mm=-1.0)
