"""Generated scenes with printed (non-dot) markers, for the template tracker's tests and score measurements.

Two scenes, both 480 × 360, grey, rendered with an **analytic** coverage
(signed distance to a circle or to the edges of a convex polygon, smoothed
over one pixel: exactly covariant under rotation, unlike OpenCV's
rasterisers, whose pixel-inclusion rules bias thin shapes by a fraction of a
pixel depending on their orientation, measured up to 0.4° on the pinwheel):

* :func:`render_disc` — a grey disc with rotating speckles, a 3-blade
  pinwheel at its centre and an asymmetric cross 100 px off-centre (the
  accuracy scene);
* :func:`plate_truth` / :func:`render_plate` — a light plate carrying a
  cross and a pinwheel (100 px apart) moving and turning over a textured
  background (``"brick"`` or ``"random"``), with a look-alike cross printed
  on the background, a textured "finger" hiding the cross for a while, and
  at the end the plate sliding out of the frame (background only).  The
  truth says per frame where each print is and whether it is visible.

Used by tests/test_template.py and benchmarks/template_scores.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from rotrack.tracker.video import write_video

W, H = 480, 360


# ----------------------------------------------------------------------------- painting
def _paint(img, sd, box, grey) -> None:
    x0, y0, x1, y1 = box
    a = np.clip(0.5 - sd, 0.0, 1.0)
    img[y0:y1, x0:x1] += a * (grey - img[y0:y1, x0:x1])


def _grid(box):
    x0, y0, x1, y1 = box
    return np.meshgrid(np.arange(x0, x1, dtype=np.float64), np.arange(y0, y1, dtype=np.float64))


def _bbox(img, xs, ys, pad=2):
    h, w = img.shape[:2]
    return (max(int(min(xs)) - pad, 0), max(int(min(ys)) - pad, 0), min(int(max(xs)) + pad + 1, w),
            min(int(max(ys)) + pad + 1, h))


def circle(img, xy, r, grey) -> None:
    box = _bbox(img, [xy[0] - r, xy[0] + r], [xy[1] - r, xy[1] + r])
    if box[2] <= box[0] or box[3] <= box[1]:
        return
    x, y = _grid(box)
    _paint(img, np.hypot(x - xy[0], y - xy[1]) - r, box, grey)


def poly(img, pts, grey) -> None:
    """Convex polygon, analytic coverage."""
    p = np.asarray(pts, np.float64)
    box = _bbox(img, p[:, 0], p[:, 1])
    if box[2] <= box[0] or box[3] <= box[1]:
        return
    x, y = _grid(box)
    area = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    sd = np.full(x.shape, -np.inf)
    for a, b in zip(p, np.roll(p, -1, axis=0)):
        e = b - a
        n = np.array([e[1], -e[0]]) / np.hypot(*e) * (1 if area > 0 else -1)  # outward normal
        sd = np.maximum(sd, (x - a[0]) * n[0] + (y - a[1]) * n[1])
    _paint(img, sd, box, grey)


def local(theta, pts, ox, oy):
    """Points given in a print's own frame (x right, y up, px), turned by θ (rad, CCW on screen), placed at (ox, oy)."""
    c, s = math.cos(theta), math.sin(theta)
    return [(ox + c * x - s * y, oy - (s * x + c * y)) for x, y in pts]


def cross_print(img, xy, theta) -> None:
    """The asymmetric cross: 40 px white square, a long and a short black bar, a black corner dot."""
    ox, oy = xy
    poly(img, local(theta, [(-20, -20), (20, -20), (20, 20), (-20, 20)], ox, oy), 245.0)
    poly(img, local(theta, [(-17, -3), (17, -3), (17, 3), (-17, 3)], ox, oy), 25.0)
    poly(img, local(theta, [(-3, -4), (3, -4), (3, 15), (-3, 15)], ox, oy), 25.0)
    circle(img, local(theta, [(11, 11)], ox, oy)[0], 4.0, 25.0)


def pinwheel_print(img, xy, theta) -> None:
    """White disc (radius 23 px) with three black blades of different lengths and widths."""
    cx, cy = xy
    circle(img, (cx, cy), 23.0, 250.0)
    for phi, length, half_w in ((0.0, 21.0, 0.35), (1.9, 16.0, 0.5), (3.9, 19.0, 0.25)):
        a = (cx + length * math.cos(phi - half_w + theta), cy - length * math.sin(phi - half_w + theta))
        b = (cx + length * math.cos(phi + half_w + theta), cy - length * math.sin(phi + half_w + theta))
        poly(img, [(cx, cy), a, b], 20.0)


def finish(img, *, rng, noise=3.0, lens_sigma=0.6) -> np.ndarray:
    """Lens blur, sensor noise, uint8 BGR."""
    img = cv2.GaussianBlur(img, (0, 0), lens_sigma)
    img = np.repeat(img[:, :, None], 3, axis=2)
    if noise:
        img = img + rng.normal(0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


# ----------------------------------------------------------------------------- the disc scene
CX, CY = 240.0, 180.0
R_DISC = 150.0
CROSS_R = 100.0  # the cross sits 100 px right of the centre at θ = 0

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


def render_disc(theta_deg: float, *, occlude=None, noise=3.0, rng=None) -> np.ndarray:
    """One frame: textured grey disc, a 3-blade pinwheel at its centre, an asymmetric cross off-centre."""
    th = math.radians(theta_deg)
    img = np.full((H, W), 60.0)
    circle(img, (CX, CY), R_DISC, 170.0)
    for r, phi, rad, g in SPECKLES:
        circle(img, _pt(r, phi, th), rad, g)
    pinwheel_print(img, (CX, CY), th)
    cross_print(img, _pt(CROSS_R, 0.0, th), th)
    img = cv2.GaussianBlur(img, (0, 0), 0.6)  # the lens
    img = np.repeat(img[:, :, None], 3, axis=2)
    if occlude is not None:  # a textured "finger" over the given box
        x0, y0, x1, y1 = occlude
        patch = (rng or np.random.default_rng(0)).normal(120, 25, (y1 - y0, x1 - x0, 1))
        img[y0:y1, x0:x1] = patch * [0.8, 0.9, 1.3]
    if noise:
        img = img + (rng or np.random.default_rng(1)).normal(0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


# ----------------------------------------------------------------------------- backgrounds
#: Seeds of the template tests on the disc scene: the pinwheel (the rotation centre) and the cross.
SEEDS = [(CX, CY), (CX + CROSS_R, CY)]


def profile(n: int = 150) -> np.ndarray:
    """θ(frame), deg: slow, then fast (14 deg/frame), then reversing; > 1.5 turns in all."""
    k = np.arange(n, dtype=np.float64)

    def s(a, b):  # smooth 0 -> 1 between frames a and b
        x = np.clip((k - a) / (b - a), 0, 1)
        return x * x * (3 - 2 * x)

    omega = 3.0 * s(0, 30) + 11.0 * s(60, 80) - 18.0 * s(100, 120)  # deg/frame
    return np.concatenate([[0.0], np.cumsum(omega[1:])])


def write(path, thetas, *, occlude=None, crf=20):
    """The disc scene turning through ``thetas`` (deg per frame) as a 30 fps H.264 file."""
    rng = np.random.default_rng(5)
    occ = occlude or {}
    frames = (render_disc(t, occlude=occ.get(k), rng=rng) for k, t in enumerate(thetas))
    write_video(path, frames, fps=30.0, crf=crf)


def brick_wall(w: int = W, h: int = H, *, seed: int = 3) -> np.ndarray:
    """A brick wall: 44 × 16 px bricks of varying grey in staggered rows, 3 px mortar, fine grain; float (h, w)."""
    rng = np.random.default_rng(seed)
    img = np.full((h, w), 175.0)  # mortar
    bw, bh, m = 44, 16, 3
    for row, y in enumerate(range(-bh, h + bh, bh + m)):
        off = -(bw // 2) * (row % 2) - int(rng.integers(0, 6))
        for x in range(off - bw, w + bw, bw + m):
            g = rng.uniform(70, 120)
            x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + bw, w), min(y + bh, h)
            if x1 > x0 and y1 > y0:
                img[y0:y1, x0:x1] = g
    grain = cv2.GaussianBlur(rng.normal(0, 10, (h, w)), (0, 0), 1.2)
    return img + grain


def random_texture(w: int = W, h: int = H, *, seed: int = 4) -> np.ndarray:
    """Smoothed random texture (σ 2.5 px blobs, grey 130 ± ~35); float (h, w)."""
    rng = np.random.default_rng(seed)
    t = cv2.GaussianBlur(rng.normal(0, 1, (h, w)), (0, 0), 2.5)
    return 130.0 + t * (35.0 / t.std())


# ----------------------------------------------------------------------------- the plate scene
PLATE_HALF = (82.0, 30.0)  # half length, half width of the plate, px
CROSS_AT, PIN_AT = 50.0, -50.0  # the prints' x on the plate (plate frame), px


@dataclass(frozen=True)
class PlateTruth:
    """Per frame: θ (deg, CCW), plate centre, print positions (px) and visibility; the scene's fixed parts.

    ``cross_visible`` / ``pin_visible``: the print is wholly in the frame and not under the finger.
    """

    theta_deg: np.ndarray
    centre: np.ndarray  # (n, 2)
    cross: np.ndarray  # (n, 2)
    pin: np.ndarray  # (n, 2)
    cross_visible: np.ndarray
    pin_visible: np.ndarray
    finger: dict  # frame -> polygon (4, 2) over the cross
    lookalike: tuple[float, float, float]  # x, y, θ deg of the look-alike cross on the background


def _smooth(k, a, b):
    x = np.clip((k - a) / (b - a), 0, 1)
    return x * x * (3 - 2 * x)


def plate_truth(n: int = 160, *, lookalike: tuple[float, float, float] | None = None,
                finger_frames: tuple[int, int] = (50, 66)) -> PlateTruth:
    """The plate's motion: it drifts right and back while turning (up to 6°/frame, reversing),
    the finger hides the cross over ``finger_frames`` [a, b), and from frame ~125 the plate slides out
    of the frame to the right, turning fast (a flip-out); the last frames show only the background."""
    k = np.arange(n, dtype=np.float64)
    omega = 4.0 * _smooth(k, 5, 25) - 9.0 * _smooth(k, 70, 95) + 11.0 * _smooth(k, 120, 130)  # deg/frame
    theta = np.concatenate([[0.0], np.cumsum(omega[1:])])
    cx = 190.0 + 70.0 * np.sin(np.pi * np.clip(k / 110.0, 0, 1)) + 520.0 * _smooth(k, 118, 145)
    cy = 185.0 + 25.0 * np.sin(2 * np.pi * k / 120.0)
    centre = np.stack([cx, cy], 1)
    th = np.radians(theta)
    d = np.stack([np.cos(th), -np.sin(th)], 1)
    cross = centre + CROSS_AT * d
    pin = centre + PIN_AT * d

    def inside(p, r=30.0):
        return (p[:, 0] - r >= 0) & (p[:, 0] + r <= W - 1) & (p[:, 1] - r >= 0) & (p[:, 1] + r <= H - 1)

    finger = {}
    a, b = finger_frames
    for f in range(a, min(b, n)):
        ox, oy = cross[f]
        finger[f] = np.array([(ox - 34, oy - 40), (ox + 30, oy - 44), (ox + 36, oy + 38), (ox - 30, oy + 42)])
    cv = inside(cross) & ~np.isin(np.arange(n), list(finger))
    pv = inside(pin)
    if lookalike is None:
        lookalike = (380.0, 80.0, 35.0)
    return PlateTruth(theta, centre, cross, pin, cv, pv, finger, lookalike)


def render_plate(f: int, truth: PlateTruth, background: np.ndarray, *, rng, noise: float = 3.0) -> np.ndarray:
    """Frame ``f`` of the plate scene over ``background`` (float (H, W), e.g. :func:`brick_wall`)."""
    img = background.copy()
    lx, ly, la = truth.lookalike
    cross_print(img, (lx, ly), math.radians(la))
    th = math.radians(truth.theta_deg[f])
    ox, oy = truth.centre[f]
    hx, hy = PLATE_HALF
    poly(img, local(th, [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)], ox, oy), 205.0)
    cross_print(img, truth.cross[f], th)
    pinwheel_print(img, truth.pin[f], th)
    if f in truth.finger:  # a textured finger over the cross
        fimg = np.zeros_like(img)
        poly(fimg, truth.finger[f], 1.0)
        tex = 150.0 + cv2.GaussianBlur(rng.normal(0, 30, img.shape), (0, 0), 1.5)
        img = img * (1 - fimg) + tex * fimg
    return finish(img, rng=rng, noise=noise)
