"""Helpers shared by several test modules (import as ``from tests.helpers import ...``).

One module for what more than one test file uses, so that the suite runs the
same under pytest's default import mode and ``--import-mode=importlib``
(test files never import each other; fixtures live in conftest.py).
"""

from __future__ import annotations

from pathlib import Path

import math

import cv2
import numpy as np
import pytest

from rotrack.tracker import artificial as A

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"

#: A small scene (fast to render and decode) with the lab's layout.
SMALL = A.SceneSpec(width=640, height=480, object_radius_px=120.0, marker_offsets_px=(0.0, 50.0, 92.0),
                    marker_radius_px=6.0)


#: A 320x240 scene and a ~30-frame experiment on it: processing takes a fraction of a second.
TINY_SCENE = A.SceneSpec(width=320, height=240, object_radius_px=60.0, marker_offsets_px=(0.0, 24.0, 44.0),
                         marker_radius_px=4.0)


def _tiny_spec():
    from rotrack.analysis.simulate import ExperimentSpec

    return ExperimentSpec(scene=TINY_SCENE, pressures_bar=(0.40, 0.64), plateau_s=0.8, ramp_s=0.2, video_start_s=0.5,
                          after_slip_s=0.3, name="tiny")


TINY_SPEC = _tiny_spec()


def realdata(*parts: str) -> Path:
    """Path under ../shared/realdata, or skip the test when it is absent."""
    p = REALDATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real footage not available: {p}")
    return p


def ramp(n: int, total_deg: float) -> np.ndarray:
    """θ from 0 to ``total_deg`` with a smooth start (frames 0..n-1)."""
    s = np.linspace(0.0, 1.0, n)
    return total_deg * s**2 * (3 - 2 * s)


# --------------------------------------------------------------------------- figures

def legend_series(ax) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The data behind each legend entry of ``ax``: label -> (x, y).

    Works for lines (``ax.plot``) and error bars (``ax.errorbar``, whose
    legend handle is a container holding the data line).
    """
    handles, labels = ax.get_legend_handles_labels()
    out = {}
    for h, label in zip(handles, labels):
        line = h[0] if isinstance(h, tuple) or hasattr(h, "lines") else h
        out[label] = (np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float))
    return out


def drawn_y_values(ax) -> np.ndarray:
    """Every y coordinate drawn by the collections of ``ax`` (error-bar segments, shaded bands)."""
    ys = []
    for coll in ax.collections:
        if hasattr(coll, "get_segments"):
            ys += [np.asarray(seg, float)[:, 1] for seg in coll.get_segments() if len(seg)]
        for path in coll.get_paths():
            ys.append(np.asarray(path.vertices, float)[:, 1])
    return np.concatenate(ys) if ys else np.zeros(0)


def has_value(values: np.ndarray, target: float, tol: float = 1e-9) -> bool:
    return bool(values.size) and bool(np.min(np.abs(values - target)) <= tol)


# --------------------------------------------------------------------------- a distorted camera and a chessboard

#: The camera of the calibration tests: frame size, intrinsics, distortion.
CAMERA_SIZE = (1280, 720)
_W, _H = CAMERA_SIZE
CAMERA_K_TRUE = np.array([[900.0, 0.0, 643.0], [0.0, 900.0, 357.0], [0.0, 0.0, 1.0]])
CAMERA_D_TRUE = np.array([-0.25, 0.08, 0.0, 0.0, 0.0])
#: The chessboard of the camera tests: inner corners, square size.
BOARD_COLS, BOARD_ROWS, BOARD_SQ_MM = 9, 6, 25.0
BOARD_PX_PER_MM = 2.0          # flat board picture: 50 px squares
BOARD_BORDER_SQ = 1.0          # white margin around the squares, in squares
CAMERA_CANVAS_MARGIN = 300      # the ideal image extends this far beyond the frame (barrel distortion)


def board_picture() -> np.ndarray:
    nx, ny = BOARD_COLS + 1, BOARD_ROWS + 1
    s = int(BOARD_SQ_MM * BOARD_PX_PER_MM)
    m = int(BOARD_BORDER_SQ * s)
    img = np.full((ny * s + 2 * m, nx * s + 2 * m), 255, np.uint8)
    for j in range(ny):
        for i in range(nx):
            if (i + j) % 2 == 0:
                img[m + j * s:m + (j + 1) * s, m + i * s:m + (i + 1) * s] = 0
    return cv2.GaussianBlur(img, (0, 0), 1.0)      # anti-aliased: the warp shrinks it ~1.3x


def object_points() -> np.ndarray:
    objp = np.zeros((BOARD_COLS * BOARD_ROWS, 3))
    objp[:, :2] = np.mgrid[0:BOARD_COLS, 0:BOARD_ROWS].T.reshape(-1, 2) * BOARD_SQ_MM
    return objp


def random_poses(n: int, seed: int = 1) -> list[tuple[np.ndarray, np.ndarray]]:
    """Board poses (rvec, tvec) tilted 10..40°, 450..700 mm away, the whole board in view."""
    rng = np.random.default_rng(seed)
    centre = np.array([(BOARD_COLS - 1) * BOARD_SQ_MM / 2, (BOARD_ROWS - 1) * BOARD_SQ_MM / 2, 0.0])
    e = (1 + BOARD_BORDER_SQ) * BOARD_SQ_MM
    x1, y1 = (BOARD_COLS - 1) * BOARD_SQ_MM + e, (BOARD_ROWS - 1) * BOARD_SQ_MM + e
    outline = np.array([[-e, -e, 0], [x1, -e, 0], [x1, y1, 0], [-e, y1, 0]])
    poses = []
    while len(poses) < n:
        az = rng.uniform(0, 2 * math.pi)
        tilt = cv2.Rodrigues(np.array([math.cos(az), math.sin(az), 0.0]) * math.radians(rng.uniform(10, 40)))[0]
        R = tilt @ cv2.Rodrigues(np.array([0.0, 0.0, rng.uniform(-0.4, 0.4)]))[0]
        ray = np.linalg.solve(CAMERA_K_TRUE, [rng.uniform(0.15, 0.85) * _W, rng.uniform(0.15, 0.85) * _H, 1.0])
        t = ray * rng.uniform(450, 700) - R @ centre
        rvec = cv2.Rodrigues(R)[0].ravel()
        o, _ = cv2.projectPoints(outline, rvec, t, CAMERA_K_TRUE, CAMERA_D_TRUE)
        o = o.reshape(-1, 2)
        if (o < 5).any() or (o[:, 0] > _W - 6).any() or (o[:, 1] > _H - 6).any():
            continue
        poses.append((rvec, t))
    return poses


def distortion_map() -> tuple[np.ndarray, np.ndarray]:
    """For every pixel of the distorted frame, the ideal-camera pixel it shows (cv2.undistortPoints)."""
    ys, xs = np.mgrid[0:_H, 0:_W].astype(np.float64)
    pts = np.stack([xs.ravel(), ys.ravel()], 1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10)
    u = cv2.undistortPoints(pts, CAMERA_K_TRUE, CAMERA_D_TRUE, None, None, CAMERA_K_TRUE, crit).reshape(_H, _W, 2)
    return (u[..., 0] + CAMERA_CANVAS_MARGIN).astype(np.float32), (u[..., 1] + CAMERA_CANVAS_MARGIN).astype(np.float32)


def render_view(picture: np.ndarray, maps, rvec, tvec) -> np.ndarray:
    R = cv2.Rodrigues(rvec)[0]
    board_to_ideal = CAMERA_K_TRUE @ np.column_stack([R[:, 0], R[:, 1], tvec])       # board mm -> ideal px
    off = (1 + BOARD_BORDER_SQ) * BOARD_SQ_MM                                             # picture px -> board mm
    pic_to_board = np.array([[1 / BOARD_PX_PER_MM, 0, -off + 0.5 / BOARD_PX_PER_MM],
                             [0, 1 / BOARD_PX_PER_MM, -off + 0.5 / BOARD_PX_PER_MM], [0, 0, 1.0]])
    shift = np.array([[1.0, 0, CAMERA_CANVAS_MARGIN], [0, 1.0, CAMERA_CANVAS_MARGIN], [0, 0, 1.0]])
    ideal = cv2.warpPerspective(picture, shift @ board_to_ideal @ pic_to_board,
                                (_W + 2 * CAMERA_CANVAS_MARGIN, _H + 2 * CAMERA_CANVAS_MARGIN),
                                flags=cv2.INTER_LINEAR, borderValue=128)
    return cv2.remap(ideal, maps[0], maps[1], cv2.INTER_LINEAR, borderValue=128)


# --------------------------------------------------------------------------- a tilted camera over the plane of rotation

#: 1280x720, disc radius 160 px, dots at 0, 70, 125 px, sensor noise 5; each frame a still pose (θ jumps
#: between frames, which would otherwise be motion-blurred into arcs)
PLANE_SPEC = A.SceneSpec(motion_blur_samples=1)
PLANE_CENTRE = np.array([(PLANE_SPEC.width - 1) / 2, (PLANE_SPEC.height - 1) / 2])
PLANE_F = 1000.0                          # focal length of the tilted test camera, px
PLANE_MM_PER_PX = 0.25                    # plane scale: the disc is 40 mm in radius
PLANE_TILT_DEG = 20.0


def tilt_homography(axis, deg: float = PLANE_TILT_DEG) -> tuple[np.ndarray, np.ndarray]:
    """(H: rendered px -> tilted camera px, S: rendered px -> plane mm)."""
    a = np.asarray(axis, float)
    R = cv2.Rodrigues(a / np.linalg.norm(a) * math.radians(deg))[0]
    c = PLANE_CENTRE
    K = np.array([[PLANE_F, 0, c[0]], [0, PLANE_F, c[1]], [0, 0, 1.0]])
    t = np.array([0.0, 0.0, PLANE_F * PLANE_MM_PER_PX])
    m = PLANE_MM_PER_PX
    S = np.array([[m, 0, -m * c[0]], [0, m, -m * c[1]], [0, 0, 1.0]])
    Hm = K @ np.column_stack([R[:, 0], R[:, 1], t]) @ S
    return Hm / Hm[2, 2], S


def mapped(Hm: np.ndarray, xy) -> np.ndarray:
    """Points (..., 2) px through the homography ``Hm``."""
    p = np.asarray(xy, float)
    return cv2.perspectiveTransform(p.reshape(-1, 1, 2), Hm).reshape(p.shape)
