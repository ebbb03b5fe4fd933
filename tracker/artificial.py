"""Synthetic lab scenes with exact ground truth, for testing the tracker.

Like trackpy's ``artificial`` module, this draws what the camera sees in the
lab and knows exactly where everything is:

* a light grey disc (the grasped object) with a darker rim;
* on it a red centre dot and a dark indicating stick from the centre outward
  with more red dots along it -- a rigid marker pattern that rotates with θ;
* two soft pneumatic fingers left and right of the disc touching its rim,
  fixed in the frame: saturated **red** (PneuNets, as red as the dots in HSV),
  **blue**, or absent;
* red distractors elsewhere: a tape strip and a thick curved cable;
* optional occlusion of dots by a finger tip, drift of the centre, flip-out
  (fast spin and flight out of the frame, with motion blur), optical blur and
  sensor noise;

with a truth table of θ, the centre and every dot per frame.  Frames are
rendered here; :func:`render_video` hands them to
:func:`rotrack.tracker.video.write_video`, which encodes real H.264 / HEVC /
AV1 MP4 files (constant or variable frame rate).

Image coordinates, the sense of θ and units follow ``docs/conventions.md``
(x right, y down, pixel centres at integers, θ counter-clockwise on screen
positive, degrees).  The generator itself is described in
``docs/artificial.md``.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from typing import Iterator, Sequence

import cv2
import numpy as np
import pandas as pd

from rotrack.errors import InputError
from rotrack.tracker.video import check_frame_times, write_video
from rotrack.validate import check_number, show

__all__ = [
    "SceneSpec",
    "LookAlike",
    "Texture",
    "TEXTURES",
    "lookalike_positions",
    "marker_positions",
    "render_frame",
    "render_frames",
    "render_video",
    "smooth_step_theta",
    "flyout",
]

# OpenCV drawing: coordinates carry _SHIFT fractional bits (1/16 px).
_SHIFT = 4
_ONE = 1 << _SHIFT

#: Finger colours (body, chamber ridges), BGR.  Both red tones are in the same
#: HSV range as the default dots (hue 0, S > 200, V > 160).
_FINGER_BGR = {
    "red": ((38, 36, 200), (28, 26, 170)),
    "blue": ((200, 120, 40), (165, 95, 30)),
}
#: Occluder colour when there are no fingers (a neutral grey patch).
_OCCLUDER_GREY = (128, 128, 128)
_MOUNT_BGR = (45, 45, 50)
_TAPE_BGR = (40, 45, 205)
_CABLE_BGR = (35, 35, 185)
_CABLE_HIGHLIGHT_BGR = (75, 75, 225)

#: Fraction of the nominal frame interval the shutter is open (motion blur).
_EXPOSURE_FRACTION = 0.5
#: Motion blur is rendered when the fastest marker moves more than this many
#: px between the frame and a neighbouring frame.
_MOTION_BLUR_THRESHOLD_PX = 1.5
#: Noise pool slack: a frame's noise is a random window into a pool of
#: n_values + _NOISE_POOL_SLACK i.i.d. samples.
_NOISE_POOL_SLACK = 1 << 21
_NOISE_POOL_SEED = 0x5EED_A871


# --------------------------------------------------------------------------
# parameters
# --------------------------------------------------------------------------

def _bad(name: str, value: str, expected: str) -> InputError:
    """One line in :func:`rotrack.validate.check_number`'s words (``value`` already shown)."""
    return InputError(f"{name} = {value} is invalid: expected {expected}")


def _check_bgr(name: str, value) -> tuple[int, int, int]:
    try:
        t = tuple(value)
    except TypeError:
        t = ()
    if len(t) != 3 or not all(
        isinstance(c, (int, np.integer)) and not isinstance(c, bool) and 0 <= c <= 255 for c in t
    ):
        raise _bad(name, show(value), "a (b, g, r) tuple of 3 integers in [0, 255]")
    return tuple(int(c) for c in t)  # type: ignore[return-value]


@dataclass(frozen=True)
class LookAlike:
    """A blob that looks like a marker dot but is not one (a scene feature).

    Same size and colour as the dots unless told otherwise.  Placed like a
    dot: ``distance_px`` from a centre in direction ``angle_deg``
    (counter-clockwise from +x on screen, at θ = 0).

    Parameters
    ----------
    distance_px : float
        Distance from the disc centre (``attached``) or from the grip centre
        (the disc centre of frame 0, where the fingers are), px, >= 0.
    angle_deg : float
        Direction at θ = 0, degrees CCW on screen.  An attached look-alike
        turns with the object (direction ``angle_deg + θ``); a fixed one stays.
        The stick points at ``SceneSpec.stick_angle_deg``: a look-alike at a
        dot's distance and another angle is the classic confusion.
    attached : bool
        True: printed on the object (turns and drifts with it, hidden by
        nothing).  False: fixed in the frame (a sticker on the rig), drawn
        behind the object, which covers it when it passes over it.
    radius_px : float, optional
        Blob radius, px; default the marker radius.
    bgr : (b, g, r), optional
        Colour; default the marker colour.
    shown_s : (float, float), optional
        Shown only for frame times ``first <= t <= last`` (s, relative to
        frame 0); default always.  E.g. while a dot is occluded: a look-alike
        appearing when the real dot is hidden.
    """

    distance_px: float
    angle_deg: float
    attached: bool = True
    radius_px: float | None = None
    bgr: tuple[int, int, int] | None = None
    shown_s: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        put = functools.partial(object.__setattr__, self)
        put("distance_px", check_number("LookAlike.distance_px", self.distance_px, ge=0.0, le=1e5))
        put("angle_deg", check_number("LookAlike.angle_deg", self.angle_deg, ge=-1e6, le=1e6))
        if not isinstance(self.attached, (bool, np.bool_)):
            raise _bad("LookAlike.attached", show(self.attached), "True or False")
        put("attached", bool(self.attached))
        if self.radius_px is not None:
            put("radius_px", check_number("LookAlike.radius_px", self.radius_px, ge=1.0, le=1000.0))
        if self.bgr is not None:
            put("bgr", _check_bgr("LookAlike.bgr", self.bgr))
        if self.shown_s is not None:
            try:
                a, b = (float(v) for v in self.shown_s)
            except (TypeError, ValueError):
                raise _bad("LookAlike.shown_s", show(self.shown_s), "(first_s, last_s)") from None
            if not (math.isfinite(a) and math.isfinite(b) and a <= b):
                raise _bad("LookAlike.shown_s", show(self.shown_s), "finite (first_s, last_s) with first <= last")
            put("shown_s", (a, b))

    def shown(self, time_s: float) -> bool:
        """Whether the look-alike is in the frame shown at ``time_s`` (s, relative to frame 0)."""
        return self.shown_s is None or self.shown_s[0] <= time_s <= self.shown_s[1]


#: Kinds of :class:`Texture`.
TEXTURES = ("brick", "random")


@dataclass(frozen=True)
class Texture:
    """A textured static background (a scene feature), in place of the flat colour.

    Its mean colour is ``SceneSpec.background_bgr``.

    Parameters
    ----------
    kind : {"brick", "random"}
        ``"brick"``: a running-bond brick wall -- rows ``scale_px`` high of
        bricks ``2.2 * scale_px`` long, every other row shifted by half a
        brick, each brick its own shade (uniform within ``± contrast / 2``
        grey levels), light mortar joints ``0.12 * scale_px`` wide.
        ``"random"``: smooth random blotches about ``scale_px`` across
        (Gaussian noise on a grid of ``scale_px`` cells, bicubically
        upsampled), amplitude ``contrast`` grey levels (peak to peak about
        2 contrast), slightly different per channel.
    contrast : float
        Grey levels, 0..255.
    scale_px : float
        Brick height / blotch size, px (>= 2).
    seed : int
        Seed of the shades (the texture is static: the same in every frame).
    """

    kind: str = "brick"
    contrast: float = 40.0
    scale_px: float = 40.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.kind not in TEXTURES:
            raise _bad("Texture.kind", show(self.kind), f"one of {', '.join(map(repr, TEXTURES))}")
        put = functools.partial(object.__setattr__, self)
        put("contrast", check_number("Texture.contrast", self.contrast, ge=0.0, le=255.0))
        put("scale_px", check_number("Texture.scale_px", self.scale_px, ge=2.0, le=1e4))
        put("seed", check_number("Texture.seed", self.seed, ge=0, integer=True))


@dataclass(frozen=True)
class SceneSpec:
    """What the synthetic camera sees (everything except the motion).

    All lengths are image px, colours are (b, g, r) 0..255, angles degrees
    counter-clockwise on screen (``docs/conventions.md``).

    Parameters
    ----------
    width, height : int
        Frame size, px.  Must be even to be written as yuv420p video.
    object_radius_px : float
        Radius of the grey disc (the grasped object), px.
    marker_offsets_px : tuple of float, shape (N,)
        Distance of each red dot from the centre dot along the stick, px.  The
        first must be 0.0 (the centre dot); strictly increasing, dots at least
        one marker diameter apart, the last dot fully on the disc.
    stick_angle_deg : float
        Direction of the stick at θ = 0, counter-clockwise from +x on screen
        (90 = pointing up).
    marker_radius_px : float
        Radius of every dot, px.
    marker_bgr, body_bgr, stick_bgr, background_bgr : tuple of 3 int
        Colours of the dots, the disc, the stick and the static background.
    fingers : {"red", "blue", None}
        Colour of the two pneumatic fingers gripping the disc, or no fingers.
    distractors : bool
        Draw a red tape strip (lower left) and a red cable (lower right).
    distractor_bgr : (b, g, r), optional
        Colour of the tape and cable (the cable's highlight is lighter);
        default the red of the lab's tape, (40, 45, 205) and (35, 35, 185).
    lookalikes : tuple of LookAlike
        Blobs that look like dots (see :class:`LookAlike`).
    texture : Texture, optional
        A textured background (brick wall, random blotches) of mean colour
        ``background_bgr``; default flat.
    noise_sigma : float
        Standard deviation of Gaussian sensor noise, grey levels, per channel
        and pixel (added after blur, then clipped to 0..255).
    blur_sigma_px : float
        Optical (Gaussian) blur of the whole frame, px; 0 = sharp.
    motion_blur_samples : int
        Sub-frame poses averaged for a frame in which the pattern moves fast
        (see :func:`render_frames`); 1 disables motion blur.
    """

    width: int = 1280
    height: int = 720
    object_radius_px: float = 160.0
    marker_offsets_px: tuple[float, ...] = (0.0, 70.0, 125.0)
    stick_angle_deg: float = 90.0
    marker_radius_px: float = 7.0
    marker_bgr: tuple[int, int, int] = (30, 30, 210)
    body_bgr: tuple[int, int, int] = (215, 215, 210)
    stick_bgr: tuple[int, int, int] = (90, 90, 90)
    background_bgr: tuple[int, int, int] = (70, 80, 75)
    fingers: str | None = "red"
    distractors: bool = True
    noise_sigma: float = 5.0
    blur_sigma_px: float = 0.0
    motion_blur_samples: int = 8
    distractor_bgr: tuple[int, int, int] | None = None
    lookalikes: tuple[LookAlike, ...] = ()
    texture: Texture | None = None

    def __post_init__(self) -> None:
        put = functools.partial(object.__setattr__, self)
        put("width", check_number("SceneSpec.width", self.width, ge=32, le=8192, integer=True))
        put("height", check_number("SceneSpec.height", self.height, ge=32, le=8192, integer=True))
        put("object_radius_px", check_number("SceneSpec.object_radius_px", self.object_radius_px, gt=0.0, le=10000.0))
        put("marker_radius_px", check_number("SceneSpec.marker_radius_px", self.marker_radius_px, ge=1.0, le=1000.0))
        r, rm = self.object_radius_px, self.marker_radius_px
        offs = self.marker_offsets_px
        try:
            offs_t = tuple(float(d) for d in offs)
        except (TypeError, ValueError):
            raise _bad("SceneSpec.marker_offsets_px", show(offs), "a tuple of numbers") from None
        if not offs_t or offs_t[0] != 0.0 or not all(map(math.isfinite, offs_t)):
            raise _bad("SceneSpec.marker_offsets_px", show(offs),
                       "a non-empty tuple of finite distances starting with 0.0 (the centre dot)")
        if any(b - a < 2 * rm for a, b in zip(offs_t, offs_t[1:])):
            raise _bad("SceneSpec.marker_offsets_px", show(offs),
                       f"strictly increasing distances at least 2*marker_radius_px = {2 * rm:g} apart")
        if offs_t[-1] + rm > r:
            raise _bad("SceneSpec.marker_offsets_px", show(offs),
                       f"dots on the disc: last offset + marker_radius_px <= object_radius_px = {r:g}")
        put("marker_offsets_px", offs_t)
        put("stick_angle_deg", check_number("SceneSpec.stick_angle_deg", self.stick_angle_deg, ge=-1e6, le=1e6))
        for name in ("marker_bgr", "body_bgr", "stick_bgr", "background_bgr"):
            put(name, _check_bgr(f"SceneSpec.{name}", getattr(self, name)))
        if self.fingers not in ("red", "blue", None):
            raise _bad("SceneSpec.fingers", show(self.fingers), "'red', 'blue' or None")
        if not isinstance(self.distractors, (bool, np.bool_)):
            raise _bad("SceneSpec.distractors", show(self.distractors), "True or False")
        put("distractors", bool(self.distractors))
        put("noise_sigma", check_number("SceneSpec.noise_sigma", self.noise_sigma, ge=0.0, le=100.0))
        put("blur_sigma_px", check_number("SceneSpec.blur_sigma_px", self.blur_sigma_px, ge=0.0, le=50.0))
        put("motion_blur_samples", check_number("SceneSpec.motion_blur_samples", self.motion_blur_samples,
                                                ge=1, le=256, integer=True))
        if self.distractor_bgr is not None:
            put("distractor_bgr", _check_bgr("SceneSpec.distractor_bgr", self.distractor_bgr))
        try:
            looks = tuple(self.lookalikes)
        except TypeError:
            looks = (self.lookalikes,)
        if not all(isinstance(la, LookAlike) for la in looks):
            raise _bad("SceneSpec.lookalikes", show(self.lookalikes), "a tuple of LookAlike")
        put("lookalikes", looks)
        if self.texture is not None and not isinstance(self.texture, Texture):
            raise _bad("SceneSpec.texture", show(self.texture), "a Texture or None")

    @property
    def n_markers(self) -> int:
        """Number of dots N (the centre dot included)."""
        return len(self.marker_offsets_px)


# --------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------

def marker_positions(spec: SceneSpec, theta_deg, centre_xy) -> np.ndarray:
    """Exact centres of the dots for given poses.

    Dot i is at ``centre + d_i * (cos a, -sin a)`` with
    ``a = radians(spec.stick_angle_deg + theta_deg)`` and ``d_i =
    spec.marker_offsets_px[i]`` (the minus sign because y points down: θ is
    counter-clockwise on screen).

    Parameters
    ----------
    spec : SceneSpec
    theta_deg : float or array_like, shape (T,)
        Rotation θ, degrees, counter-clockwise on screen positive.
    centre_xy : array_like, shape (2,) or (T, 2)
        Centre of the disc (= the centre dot), image px (x, y).  A single
        centre is used for every θ.

    Returns
    -------
    ndarray, float64
        Shape (N, 2) for a scalar θ, (T, N, 2) for an array of θ; (x, y) px.
    """
    th = np.asarray(theta_deg, dtype=float)
    c = np.asarray(centre_xy, dtype=float)
    d = np.asarray(spec.marker_offsets_px, dtype=float)
    if th.ndim > 1:
        raise _bad("theta_deg", f"an array of shape {th.shape}", "a number or a 1-D array (T,)")
    a = np.radians(spec.stick_angle_deg + th)
    u = np.stack([np.cos(a), -np.sin(a)], axis=-1)  # (2,) or (T, 2)
    if th.ndim == 0:
        if c.shape != (2,):
            raise _bad("centre_xy", f"an array of shape {c.shape}", "shape (2,) for a scalar theta_deg")
        return c + d[:, None] * u
    if c.shape not in ((2,), (th.shape[0], 2)):
        raise _bad("centre_xy", f"an array of shape {c.shape}", f"shape (2,) or ({th.shape[0]}, 2)")
    c = np.broadcast_to(c, (th.shape[0], 2))
    return c[:, None, :] + d[None, :, None] * u[:, None, :]


def _stick_half_width(spec: SceneSpec) -> float:
    return max(1.5, 0.4 * spec.marker_radius_px)


def _stick_length(spec: SceneSpec) -> float:
    if spec.n_markers == 1:
        return 0.7 * spec.object_radius_px
    return min(spec.marker_offsets_px[-1] + 1.5 * spec.marker_radius_px,
               spec.object_radius_px - 2.0)


def _occluder(spec: SceneSpec, p: np.ndarray, grip_x: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Finger-tip-shaped patch hiding the dot at ``p``: a capsule (segment p0-p1, radius).

    Its round end covers the dot; its body reaches toward the nearer finger
    (horizontally, like a finger tip sliding over the rim).
    """
    rm = spec.marker_radius_px
    radius = 1.5 * rm + 2.0 + 2.0 * spec.blur_sigma_px
    side = 1.0 if p[0] >= grip_x else -1.0
    p1 = p + np.array([side * 3.0 * rm, 0.0])
    return p, p1, radius


def _segment_distance(q: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Distance of points q (..., 2) from the segment p0-p1."""
    v = p1 - p0
    t = np.clip(((q - p0) @ v) / max(float(v @ v), 1e-12), 0.0, 1.0)
    return np.hypot(*np.moveaxis(q - (p0 + t[..., None] * v), -1, 0))


# --------------------------------------------------------------------------
# drawing primitives (sub-pixel: OpenCV shift + LINE_AA, analytic dots)
# --------------------------------------------------------------------------

def _fix(pts) -> np.ndarray:
    return np.round(np.asarray(pts, dtype=float) * _ONE).astype(np.int32)


def _circle_pts(c, r: float, n: int | None = None) -> np.ndarray:
    if n is None:  # polygon within 0.02 px of the true circle
        n = max(24, math.ceil(math.pi / math.acos(max(-1.0, 1.0 - 0.02 / max(r, 0.02)))))
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return np.asarray(c, dtype=float) + r * np.stack([np.cos(a), np.sin(a)], axis=-1)


def _capsule_pts(p0, p1, r: float) -> np.ndarray:
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    v = p1 - p0
    phi = math.atan2(v[1], v[0]) if v @ v > 0 else 0.0
    n = max(12, math.ceil(math.pi / math.acos(max(-1.0, 1.0 - 0.05 / r))) // 2)
    a1 = phi + np.linspace(-math.pi / 2, math.pi / 2, n)
    a0 = phi + np.linspace(math.pi / 2, 3 * math.pi / 2, n)
    return np.concatenate([p1 + r * np.stack([np.cos(a1), np.sin(a1)], -1),
                           p0 + r * np.stack([np.cos(a0), np.sin(a0)], -1)])


def _fill_convex(img: np.ndarray, pts, bgr) -> None:
    cv2.fillConvexPoly(img, _fix(pts), bgr, cv2.LINE_AA, _SHIFT)


def _fill_poly(img: np.ndarray, pts, bgr) -> None:
    cv2.fillPoly(img, [_fix(pts)], bgr, cv2.LINE_AA, _SHIFT)


def _polyline(img: np.ndarray, pts, bgr, thickness: int, closed: bool = False) -> None:
    cv2.polylines(img, [_fix(pts)], closed, bgr, thickness, cv2.LINE_AA, _SHIFT)


def _blend_disc(img: np.ndarray, cx: float, cy: float, r: float, bgr) -> None:
    """Draw a disc with analytic anti-aliasing (coverage ≈ clip(r + 0.5 - dist, 0, 1)).

    Point-symmetric about (cx, cy) for any sub-pixel centre, so its intensity
    centroid is the true centre to ~0.01 px (OpenCV's LINE_AA discs are off by
    up to ~0.07-0.13 px at radius 7).
    """
    h, w = img.shape[:2]
    x0, x1 = max(0, math.floor(cx - r - 1)), min(w, math.ceil(cx + r + 1) + 1)
    y0, y1 = max(0, math.floor(cy - r - 1)), min(h, math.ceil(cy + r + 1) + 1)
    if x0 >= x1 or y0 >= y1:
        return
    xs = np.arange(x0, x1, dtype=np.float32) - np.float32(cx)
    ys = np.arange(y0, y1, dtype=np.float32)[:, None] - np.float32(cy)
    alpha = np.clip(np.float32(r + 0.5) - np.sqrt(xs * xs + ys * ys), 0.0, 1.0)[..., None]
    sub = img[y0:y1, x0:x1].astype(np.float32)
    sub += (np.asarray(bgr, np.float32) - sub) * alpha
    img[y0:y1, x0:x1] = (sub + 0.5).astype(np.uint8)


# --------------------------------------------------------------------------
# static background: fingers and distractors (cached per spec)
# --------------------------------------------------------------------------

def _quad_bezier(p0, p1, p2, n: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 1.0, n)[:, None]
    p0, p1, p2 = (np.asarray(p, float) for p in (p0, p1, p2))
    pts = (1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t ** 2 * p2
    tan = 2 * (1 - t) * (p1 - p0) + 2 * t * (p2 - p1)
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    return pts, tan


def _finger_shapes(spec: SceneSpec, grip_xy, gap: float) -> list[tuple[str, np.ndarray, tuple]]:
    """Polygons of both fingers: [(kind, pts (K, 2), bgr)], kind 'poly' or 'convex'."""
    if spec.fingers is None:
        return []
    body, ridge = _FINGER_BGR[spec.fingers]
    gx, gy = float(grip_xy[0]), float(grip_xy[1])
    r = spec.object_radius_px
    w = 0.55 * r                                     # finger width
    tip = np.array([gx - (r + gap + w / 2), gy])     # tip-circle centre, touches the rim
    start = tip + np.array([-0.45 * r, -2.6 * r])    # mount end (usually above the frame)
    ctrl = tip + np.array([-0.50 * r, -0.9 * r])
    centre_line, tan = _quad_bezier(start, ctrl, tip, 48)
    outward = np.stack([-tan[:, 1], tan[:, 0]], axis=1)   # away from the object (left)
    band = np.concatenate([centre_line + outward * w / 2, (centre_line - outward * w / 2)[::-1]])
    shapes: list[tuple[str, np.ndarray, tuple]] = []
    mount = start + np.array([[-0.7, -0.25], [0.7, -0.25], [0.7, 0.2], [-0.7, 0.2]]) * [w, r]
    shapes.append(("convex", mount, _MOUNT_BGR))
    shapes.append(("poly", band, body))
    shapes.append(("convex", _circle_pts(tip, w / 2), body))
    # PneuNet chambers: ridges along the outer side.
    seg = np.linalg.norm(np.diff(centre_line, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n_ch = max(3, int(s[-1] / (0.38 * w)))
    pitch = s[-1] / n_ch
    for k in range(n_ch):
        sk = (k + 0.5) * pitch
        if sk > s[-1] - 0.35 * w:                   # keep the tip smooth
            break
        i = int(np.searchsorted(s, sk).clip(1, len(s) - 1))
        p = centre_line[i] + outward[i] * (w / 2 + 0.02 * w)
        half = 0.30 * pitch * tan[i]
        shapes.append(("convex", _capsule_pts(p - half, p + half, 0.15 * w), ridge))
    # Right finger: mirror image about the grip centre's vertical.
    mirrored = []
    for kind, pts, bgr in shapes:
        q = pts.copy()
        q[:, 0] = 2 * gx - q[:, 0]
        mirrored.append((kind, q, bgr))
    return shapes + mirrored


def _distractor_colours(spec: SceneSpec) -> tuple[tuple, tuple, tuple]:
    """(tape, cable, cable highlight) BGR."""
    if spec.distractor_bgr is None:
        return _TAPE_BGR, _CABLE_BGR, _CABLE_HIGHLIGHT_BGR
    c = np.asarray(spec.distractor_bgr, float)
    dark = tuple(int(v) for v in np.clip(0.88 * c, 0, 255))
    light = tuple(int(v) for v in np.clip(c + 0.35 * (255 - c), 0, 255))
    return tuple(int(v) for v in c), dark, light


def _draw_texture(img: np.ndarray, spec: SceneSpec) -> None:
    """Fill ``img`` with ``spec.texture`` around the mean colour ``spec.background_bgr``."""
    tex = spec.texture
    h, w = img.shape[:2]
    rng = np.random.default_rng(tex.seed)
    base = np.asarray(spec.background_bgr, np.float32)
    if tex.kind == "brick":
        bh = tex.scale_px
        bl = 2.2 * bh
        joint = max(1.0, 0.12 * bh)
        mortar = np.clip(base + 0.5 * (255 - base) * 0.6, 0, 255)
        out = np.empty((h, w, 3), np.float32)
        out[:] = mortar
        for row in range(int(math.ceil(h / bh)) + 1):
            y0 = row * bh
            shift = 0.5 * bl if row % 2 else 0.0
            for col in range(-1, int(math.ceil(w / bl)) + 1):
                x0 = col * bl + shift
                shade = rng.uniform(-0.5, 0.5) * tex.contrast + rng.uniform(-0.08, 0.08, 3) * tex.contrast
                pts = [(x0 + joint / 2, y0 + joint / 2), (x0 + bl - joint / 2, y0 + joint / 2),
                       (x0 + bl - joint / 2, y0 + bh - joint / 2), (x0 + joint / 2, y0 + bh - joint / 2)]
                colour = tuple(float(v) for v in np.clip(base + shade, 0, 255))
                cv2.fillConvexPoly(out, _fix(pts), colour, cv2.LINE_AA, _SHIFT)
        img[:] = np.clip(out + 0.5, 0, 255).astype(np.uint8)
    else:  # "random": smooth blotches
        gh, gw = int(math.ceil(h / tex.scale_px)) + 3, int(math.ceil(w / tex.scale_px)) + 3
        common = rng.standard_normal((gh, gw, 1)).astype(np.float32)
        own = rng.standard_normal((gh, gw, 3)).astype(np.float32)
        grid = 0.9 * common + 0.2 * own
        big = cv2.resize(grid, (int(gw * tex.scale_px), int(gh * tex.scale_px)), interpolation=cv2.INTER_CUBIC)
        img[:] = np.clip(base + 0.5 * tex.contrast * big[:h, :w] + 0.5, 0, 255).astype(np.uint8)


def _draw_distractors(img: np.ndarray, spec: SceneSpec) -> None:
    tape, cable, highlight = _distractor_colours(spec)
    h, w = img.shape[:2]
    # Red tape strip, lower left, tilted 12° counter-clockwise on screen.
    c = np.array([0.14 * w, 0.86 * h])
    a = math.radians(12.0)
    u, n = np.array([math.cos(a), -math.sin(a)]), np.array([math.sin(a), math.cos(a)])
    hl, hw = 0.10 * w, max(3.0, 0.02 * h)
    _fill_convex(img, [c - hl * u - hw * n, c + hl * u - hw * n, c + hl * u + hw * n,
                       c - hl * u + hw * n], tape)
    # Red cable, lower right: a thick wavy polyline with a highlight.
    s = np.linspace(0.0, 1.0, 80)
    pts = np.stack([w * (0.60 + 0.45 * s),
                    h * (1.03 - 0.30 * s) + 0.05 * h * np.sin(2 * math.pi * 1.3 * s)], axis=1)
    thick = max(5, round(0.022 * h))
    _polyline(img, pts, cable, thick)
    _polyline(img, pts - [0, 0.22 * thick], highlight, max(1, thick // 4))


def _blur_ksize(spec: SceneSpec) -> int:
    """Odd Gaussian kernel size (0 = no blur): radius ceil(3 sigma)."""
    if spec.blur_sigma_px <= 0:
        return 0
    return 2 * math.ceil(3.0 * spec.blur_sigma_px) + 1


def _blur(img_f32: np.ndarray, spec: SceneSpec) -> np.ndarray:
    k = _blur_ksize(spec)
    return cv2.GaussianBlur(img_f32, (k, k), spec.blur_sigma_px, borderType=cv2.BORDER_REFLECT_101)


@functools.lru_cache(maxsize=8)
def _base_images(spec: SceneSpec, grip_fixed: tuple[int, int], gap: float) -> tuple[np.ndarray, np.ndarray]:
    """(sharp, blurred) static background with fingers and distractors, read-only."""
    sharp = np.empty((spec.height, spec.width, 3), np.uint8)
    if spec.texture is None:
        sharp[:] = spec.background_bgr
    else:
        _draw_texture(sharp, spec)
    if spec.distractors:
        _draw_distractors(sharp, spec)
    grip = np.asarray(grip_fixed, float) / _ONE
    for kind, pts, bgr in _finger_shapes(spec, grip, gap):
        (_fill_poly if kind == "poly" else _fill_convex)(sharp, pts, bgr)
    if _blur_ksize(spec):
        blurred = np.clip(_blur(sharp.astype(np.float32), spec) + 0.5, 0, 255).astype(np.uint8)
    else:
        blurred = sharp
    sharp.setflags(write=False)
    blurred.setflags(write=False)
    return sharp, blurred


@functools.lru_cache(maxsize=2)
def _noise_pool(n_values: int, sigma: float) -> np.ndarray:
    """i.i.d. N(0, sigma²) noise rounded to grey levels, int16, n_values + slack long."""
    z = np.random.default_rng(_NOISE_POOL_SEED).standard_normal(
        n_values + _NOISE_POOL_SLACK, dtype=np.float32)
    z *= np.float32(sigma)
    pool = np.rint(z).astype(np.int16)
    pool.setflags(write=False)
    return pool


def _add_noise(img: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Add Gaussian noise: a random window (random sign) of a cached i.i.d. pool.

    Drawing fresh normals costs ~25 ms per 720p frame; a window into a pool
    costs ~0.6 ms and is i.i.d. within the frame.  Different frames see
    different windows (offset and sign from ``rng``).
    """
    n = img.size
    pool = _noise_pool(n, sigma)
    off = int(rng.integers(0, _NOISE_POOL_SLACK + 1))
    noise = pool[off:off + n].reshape(img.shape)
    op = cv2.add if rng.random() < 0.5 else cv2.subtract
    return op(img, noise, dtype=cv2.CV_8U)


# --------------------------------------------------------------------------
# the rotating object
# --------------------------------------------------------------------------

def _occluder_bgr(spec: SceneSpec) -> tuple[int, int, int]:
    return _OCCLUDER_GREY if spec.fingers is None else _FINGER_BGR[spec.fingers][0]


def lookalike_positions(spec: SceneSpec, theta_deg, centre_xy, grip_xy) -> np.ndarray:
    """Centres of ``spec.lookalikes`` for given poses.

    An attached look-alike j is at ``centre + d_j (cos a, -sin a)``,
    ``a = radians(angle_deg_j + θ)``; a fixed one at ``grip + d_j (cos a_j,
    -sin a_j)`` whatever the pose.

    Parameters
    ----------
    spec : SceneSpec
    theta_deg : array_like, shape (T,)
        θ, degrees.
    centre_xy : array_like, shape (T, 2)
        Disc centre per pose, px.
    grip_xy : array_like, shape (2,)
        Where the fingers grip (the disc centre of frame 0), px.

    Returns
    -------
    ndarray, shape (T, L, 2), float64
        (x, y) px; L = ``len(spec.lookalikes)``.
    """
    th = np.atleast_1d(np.asarray(theta_deg, dtype=float))
    c = np.broadcast_to(np.asarray(centre_xy, dtype=float), (th.size, 2))
    g = np.asarray(grip_xy, dtype=float)
    out = np.empty((th.size, len(spec.lookalikes), 2))
    for j, la in enumerate(spec.lookalikes):
        a = np.radians(la.angle_deg + (th if la.attached else 0.0))
        u = np.stack([np.cos(a), -np.sin(a)], axis=-1) * la.distance_px
        out[:, j] = (c if la.attached else g) + u
    return out


def _look_style(spec: SceneSpec, la: LookAlike) -> tuple[float, tuple[int, int, int]]:
    return (spec.marker_radius_px if la.radius_px is None else la.radius_px,
            spec.marker_bgr if la.bgr is None else la.bgr)


def _draw_object(img: np.ndarray, spec: SceneSpec, theta: float, centre: np.ndarray,
                 markers: np.ndarray, occluders: list, offset: np.ndarray, looks=()) -> None:
    """Draw disc, stick, dots, attached look-alikes and occluders into ``img`` whose pixel (0, 0) is ``offset``.

    ``looks``: (j, (x, y)) of the attached look-alikes shown in this pose.
    """
    c = centre - offset
    r = spec.object_radius_px
    _fill_convex(img, _circle_pts(c, r), spec.body_bgr)
    rim = tuple(int(0.78 * v) for v in spec.body_bgr)
    rim_w = max(1.0, min(3.0, 0.02 * r))
    _polyline(img, _circle_pts(c, r - rim_w / 2), rim, max(1, round(rim_w)), closed=True)
    a = math.radians(spec.stick_angle_deg + theta)
    u = np.array([math.cos(a), -math.sin(a)])
    nrm = np.array([-u[1], u[0]])
    hw, length = _stick_half_width(spec), _stick_length(spec)
    end = c + length * u
    _fill_convex(img, [c + hw * nrm, end + hw * nrm, end - hw * nrm, c - hw * nrm], spec.stick_bgr)
    for x, y in markers - offset:
        _blend_disc(img, x, y, spec.marker_radius_px, spec.marker_bgr)
    _draw_looks(img, spec, looks, offset)
    if occluders:
        bgr = _occluder_bgr(spec)
        for p0, p1, rad in occluders:
            _fill_convex(img, _capsule_pts(p0 - offset, p1 - offset, rad), bgr)


def _draw_looks(img: np.ndarray, spec: SceneSpec, looks, offset: np.ndarray) -> None:
    for j, xy in looks:
        rad, bgr = _look_style(spec, spec.lookalikes[j])
        _blend_disc(img, xy[0] - offset[0], xy[1] - offset[1], rad, bgr)


def _render_region(out: np.ndarray, sharp: np.ndarray, spec: SceneSpec, lo, hi, draw, m: int) -> None:
    """Redraw the box ``lo..hi`` (px) of ``out``: ``draw(tmp, j, offset)`` for each of m sub-poses over
    the sharp background, averaged (motion blur), then optical blur."""
    h, w = spec.height, spec.width
    x0, y0 = max(0, math.floor(lo[0])), max(0, math.floor(lo[1]))
    x1, y1 = min(w, math.ceil(hi[0]) + 1), min(h, math.ceil(hi[1]) + 1)
    if not (x0 < x1 and y0 < y1):
        return
    kr = _blur_ksize(spec) // 2
    if m == 1 and kr == 0:
        np.copyto(out[y0:y1, x0:x1], sharp[y0:y1, x0:x1])
        draw(out[y0:y1, x0:x1], 0, np.array([x0, y0], float))
        return
    px0, py0 = max(0, x0 - kr), max(0, y0 - kr)
    px1, py1 = min(w, x1 + kr), min(h, y1 + kr)
    off = np.array([px0, py0], float)
    acc = np.zeros((py1 - py0, px1 - px0, 3), np.float32)
    tmp = np.empty(acc.shape, np.uint8)
    for j in range(m):
        np.copyto(tmp, sharp[py0:py1, px0:px1])
        draw(tmp, j, off)
        acc += tmp
    if m > 1:
        acc *= np.float32(1.0 / m)
    if kr:
        acc = _blur(acc, spec)
    inner = acc[y0 - py0:y1 - py0, x0 - px0:x1 - px0]
    out[y0:y1, x0:x1] = np.clip(inner + 0.5, 0, 255).astype(np.uint8)


def _compose(spec: SceneSpec, thetas: np.ndarray, centres: np.ndarray, occluded: tuple[int, ...],
             grip_xy: np.ndarray, gap: float, rng: np.random.Generator | None,
             shown: tuple[int, ...] = ()) -> np.ndarray:
    """Render one frame from M sub-frame poses (M = 1: no motion blur); ``shown``: look-alikes in it."""
    grip_fixed = (int(round(grip_xy[0] * _ONE)), int(round(grip_xy[1] * _ONE)))
    sharp, blurred = _base_images(spec, grip_fixed, float(gap))
    out = blurred.copy()
    m = len(thetas)
    pos = marker_positions(spec, thetas, centres)                    # (M, N, 2)
    occs = [[_occluder(spec, pos[j, i], grip_xy[0]) for i in occluded] for j in range(m)]
    lpos = lookalike_positions(spec, thetas, centres, grip_xy)       # (M, L, 2)
    fixed = [(j, lpos[0, j]) for j in shown if not spec.lookalikes[j].attached]
    attached = [j for j in shown if spec.lookalikes[j].attached]
    # Fixed look-alikes first, each in its own small box (the object may cover them below).
    for j, xy in fixed:
        rad = _look_style(spec, spec.lookalikes[j])[0] + 2.0
        _render_region(out, sharp, spec, xy - rad, xy + rad,
                       lambda img, _k, off, one=((j, xy),): _draw_looks(img, spec, one, off), 1)
    # Region touched by the object in any sub-pose.
    r = spec.object_radius_px + 2.0
    lo = (centres - r).min(axis=0)
    hi = (centres + r).max(axis=0)
    for row in occs:
        for p0, p1, rad in row:
            lo = np.minimum(lo, np.minimum(p0, p1) - rad - 2.0)
            hi = np.maximum(hi, np.maximum(p0, p1) + rad + 2.0)
    for j in attached:   # a look-alike may sit beyond the disc's rim
        rad = _look_style(spec, spec.lookalikes[j])[0] + 2.0
        lo = np.minimum(lo, lpos[:, j].min(axis=0) - rad)
        hi = np.maximum(hi, lpos[:, j].max(axis=0) + rad)

    def draw(img, k, off):
        _draw_looks(img, spec, fixed, off)
        _draw_object(img, spec, float(thetas[k]), centres[k], pos[k], occs[k], off,
                     [(j, lpos[k, j]) for j in attached])

    _render_region(out, sharp, spec, lo, hi, draw, m)
    if spec.noise_sigma > 0:
        out = _add_noise(out, spec.noise_sigma, np.random.default_rng(rng))
    return out


def _check_occluded(spec: SceneSpec, occluded) -> tuple[int, ...]:
    try:
        idx = tuple(occluded)
    except TypeError:
        raise _bad("occluded", show(occluded), "a sequence of marker indices") from None
    for i in idx:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < spec.n_markers:
            raise _bad("occluded", show(occluded), f"marker indices in [0, {spec.n_markers - 1}]")
    return tuple(sorted(set(int(i) for i in idx)))


def render_frame(spec: SceneSpec, theta_deg, centre_xy, *, occluded: Sequence[int] = (),
                 rng: np.random.Generator | int | None = None, finger_gap_px: float = 0.0,
                 grip_xy=None, time_s: float = 0.0) -> np.ndarray:
    """Render one frame of the scene.

    The static part (background, distractors, fingers) is drawn once per
    (spec, grip_xy, finger_gap_px) and cached; per frame the disc, stick and
    dots are drawn over a copy, then blur and noise are applied.  The object is
    drawn in front of the fingers, so a finger never covers a dot unless asked
    to with ``occluded``.

    Parameters
    ----------
    spec : SceneSpec
    theta_deg : float or array_like, shape (M,)
        θ, degrees, counter-clockwise on screen.  M > 1 sub-frame poses are
        rendered and averaged (motion blur).
    centre_xy : array_like, shape (2,) or (M, 2)
        Disc centre, image px.
    occluded : sequence of int
        Indices of dots hidden in this frame by a finger-tip shaped patch of
        the finger colour (a neutral grey patch when ``spec.fingers`` is None)
        that reaches over the dot from the side of the nearer finger.
    rng : numpy.random.Generator, int or None
        Source of the sensor noise (a seed is passed to
        :func:`numpy.random.default_rng`; None draws fresh entropy).  Unused
        when ``spec.noise_sigma`` is 0.
    finger_gap_px : float
        Gap between each finger tip and the disc rim, px (0 = touching).
    grip_xy : array_like, shape (2,), optional
        Disc centre the fingers are placed around (they are fixed in the
        frame).  Default: the (first) ``centre_xy``.
    time_s : float
        The frame's time, s: which look-alikes are shown
        (:attr:`LookAlike.shown_s`).

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        BGR image.
    """
    th = np.atleast_1d(np.asarray(theta_deg, dtype=float))
    if th.ndim != 1 or th.size == 0 or not np.isfinite(th).all():
        raise _bad("theta_deg", show(theta_deg), "a finite number or a 1-D array of sub-frame poses")
    c = np.asarray(centre_xy, dtype=float)
    if c.shape == (2,):
        c = np.broadcast_to(c, (th.size, 2))
    if c.shape != (th.size, 2) or not np.isfinite(c).all():
        raise _bad("centre_xy", show(centre_xy), f"finite (x, y) px of shape (2,) or ({th.size}, 2)")
    gap = check_number("finger_gap_px", finger_gap_px, ge=0.0, le=1e4)
    grip = c[0] if grip_xy is None else np.asarray(grip_xy, dtype=float)
    if grip.shape != (2,) or not np.isfinite(grip).all():
        raise _bad("grip_xy", show(grip_xy), "finite (x, y) px")
    t = check_number("time_s", time_s)
    shown = tuple(j for j, la in enumerate(spec.lookalikes) if la.shown(t))
    return _compose(spec, th, np.ascontiguousarray(c), _check_occluded(spec, occluded),
                    grip, gap, rng, shown)


# --------------------------------------------------------------------------
# scenes: motion, truth, frames
# --------------------------------------------------------------------------

def _frame_times(n: int, fps: float, times_s) -> np.ndarray:
    if times_s is None:
        fps = check_number("fps", fps, gt=0.0, le=10000.0)
        return np.arange(n) / fps
    return check_frame_times(times_s, n)


def _check_theta(theta_deg) -> np.ndarray:
    th = np.asarray(theta_deg, dtype=float)
    if th.ndim != 1 or th.size == 0 or not np.isfinite(th).all():
        raise _bad("theta_deg", f"an array of shape {th.shape}" if th.ndim != 1 or th.size == 0
                   else "non-finite values", "a finite 1-D array (T,), degrees")
    return th


def _check_centres(centre_xy, n: int, default) -> np.ndarray:
    c = np.asarray(default if centre_xy is None else centre_xy, dtype=float)
    if c.shape == (2,):
        c = np.broadcast_to(c, (n, 2))
    if c.shape != (n, 2) or not np.isfinite(c).all():
        raise _bad("centre_xy", f"an array of shape {c.shape}", f"finite px of shape (2,) or ({n}, 2)")
    return np.array(c, dtype=float)


def _check_occlusions(spec: SceneSpec, occlusions, n: int) -> np.ndarray:
    """(T, N) bool: dot i occluded in frame k."""
    mask = np.zeros((n, spec.n_markers), bool)
    try:
        items = [tuple(o) for o in occlusions]
    except TypeError:
        raise _bad("occlusions", show(occlusions), "a sequence of (marker_index, first_frame, last_frame)") from None
    for o in items:
        ok = (len(o) == 3 and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in o)
              and 0 <= o[0] < spec.n_markers and 0 <= o[1] <= o[2] < n)
        if not ok:
            raise _bad("occlusions", show(o), f"(marker_index in [0, {spec.n_markers - 1}], first_frame, "
                                        f"last_frame) with 0 <= first <= last < {n}")
        mask[o[1]:o[2] + 1, o[0]] = True
    return mask


def _interp_pose(tq: np.ndarray, t: np.ndarray, th: np.ndarray, c: np.ndarray):
    """Piecewise-linear θ and centre at times tq (linear extrapolation at both ends)."""
    if t.size == 1:
        return np.full(tq.shape, th[0]), np.broadcast_to(c[0], tq.shape + (2,)).copy()
    i = np.clip(np.searchsorted(t, tq) - 1, 0, t.size - 2)
    f = ((tq - t[i]) / (t[i + 1] - t[i]))[..., None]
    thq = th[i] + f[..., 0] * (th[i + 1] - th[i])
    cq = c[i] + f * (c[i + 1] - c[i])
    return thq, cq


class _Scene:
    """Everything needed to render the frames of one scene and its truth table."""

    def __init__(self, spec, theta_deg, times_s, fps, centre_xy, occlusions, seed, finger_gap_px,
                 release_frame=None):
        if not isinstance(spec, SceneSpec):
            raise _bad("spec", f"a {type(spec).__name__}", "a SceneSpec")
        self.spec = spec
        self.theta = _check_theta(theta_deg)
        n = self.theta.size
        self.fps = check_number("fps", fps, gt=0.0, le=10000.0)
        self.times = _frame_times(n, self.fps, times_s)
        self.centres = _check_centres(centre_xy, n, ((spec.width - 1) / 2, (spec.height - 1) / 2))
        self.occ = _check_occlusions(spec, occlusions, n)
        self.seed = seed
        self.gap = check_number("finger_gap_px", finger_gap_px, ge=0.0, le=1e4)
        self.grip = self.centres[0].copy()
        self.markers = marker_positions(spec, self.theta, self.centres)   # (T, N, 2)
        # Motion blur where the fastest dot moves > threshold to a neighbouring frame.
        step = np.zeros(n)
        if n > 1:
            d = np.linalg.norm(np.diff(self.markers, axis=0), axis=2).max(axis=1)
            step[1:] = d
            step[:-1] = np.maximum(step[:-1], d)
        self.blurred = (step > _MOTION_BLUR_THRESHOLD_PX) & (spec.motion_blur_samples > 1)
        self.release = (None if release_frame is None
                        else check_number("release_frame", release_frame, ge=0, le=n - 1, integer=True))
        rel = self.times - self.times[0]
        self.shown = np.array([[la.shown(t) for la in spec.lookalikes] for t in rel], bool).reshape(
            n, len(spec.lookalikes))                                      # (T, L)
        self.looks = lookalike_positions(spec, self.theta, self.centres, self.grip)   # (T, L, 2)

    def visibility(self) -> np.ndarray:
        spec, pos = self.spec, self.markers
        rm = spec.marker_radius_px
        inside = ((pos[..., 0] >= rm - 0.5) & (pos[..., 0] <= spec.width - 0.5 - rm)
                  & (pos[..., 1] >= rm - 0.5) & (pos[..., 1] <= spec.height - 0.5 - rm))
        vis = inside & ~self.occ
        for k in np.flatnonzero(self.occ.any(axis=1)):   # occluders also hide close neighbours
            for i in np.flatnonzero(self.occ[k]):
                p0, p1, rad = _occluder(spec, pos[k, i], self.grip[0])
                vis[k] &= _segment_distance(pos[k], p0, p1) >= rad + rm
        return vis

    def truth(self) -> pd.DataFrame:
        spec = self.spec
        cols: dict[str, np.ndarray] = {
            "frame": np.arange(self.theta.size),
            "time_s": self.times - self.times[0],
            "theta_deg": self.theta,
            "cx_px": self.centres[:, 0],
            "cy_px": self.centres[:, 1],
        }
        vis = self.visibility()
        for i in range(spec.n_markers):
            cols[f"m{i}_x_px"] = self.markers[:, i, 0]
            cols[f"m{i}_y_px"] = self.markers[:, i, 1]
            cols[f"m{i}_visible"] = vis[:, i]
        cx, cy = self.centres[:, 0], self.centres[:, 1]
        cols["in_frame"] = (cx >= -0.5) & (cx < spec.width - 0.5) & (cy >= -0.5) & (cy < spec.height - 0.5)
        for j, la in enumerate(spec.lookalikes):
            rad = _look_style(spec, la)[0]
            x, y = self.looks[:, j, 0], self.looks[:, j, 1]
            vis = (self.shown[:, j] & (x >= rad - 0.5) & (x <= spec.width - 0.5 - rad)
                   & (y >= rad - 0.5) & (y <= spec.height - 0.5 - rad))
            if not la.attached:   # behind the object: hidden where the disc overlaps it
                vis &= np.hypot(x - cx, y - cy) >= spec.object_radius_px + rad
            cols[f"l{j}_x_px"], cols[f"l{j}_y_px"], cols[f"l{j}_visible"] = x, y, vis
        return pd.DataFrame(cols)

    def frames(self) -> Iterator[np.ndarray]:
        spec = self.spec
        rng = np.random.default_rng(self.seed)
        m = spec.motion_blur_samples
        half = 0.5 * _EXPOSURE_FRACTION / self.fps
        for k in range(self.theta.size):
            occluded = tuple(int(i) for i in np.flatnonzero(self.occ[k]))
            if self.blurred[k]:
                tq = self.times[k] + np.linspace(-half, half, m)
                if self.release is not None and k == self.release:
                    tq = np.minimum(tq, self.times[k])  # the flight starts after its shutter closed
                elif self.release is not None and k == self.release + 1:
                    tq = np.maximum(tq, self.times[k - 1])
                th, c = _interp_pose(tq, self.times, self.theta, self.centres)
            else:
                th, c = self.theta[k:k + 1], self.centres[k:k + 1]
            shown = tuple(int(j) for j in np.flatnonzero(self.shown[k]))
            yield _compose(spec, th, np.ascontiguousarray(c), occluded, self.grip, self.gap, rng, shown)


def render_frames(theta_deg, *, spec: SceneSpec = SceneSpec(), times_s=None, fps: float = 30.0,
                  centre_xy=None, occlusions=(), seed=0,
                  finger_gap_px: float = 0.0, release_frame: int | None = None
                  ) -> tuple[pd.DataFrame, Iterator[np.ndarray]]:
    """Truth table and a lazy iterator over the frames of a scene (no encoding).

    Same parameters and truth table as :func:`render_video`; the frames are
    rendered one at a time as the iterator is consumed.

    Returns
    -------
    truth : pandas.DataFrame
        See :func:`render_video`.
    frames : iterator of ndarray, shape (H, W, 3), uint8
        BGR images, T of them.
    """
    scene = _Scene(spec, theta_deg, times_s, fps, centre_xy, occlusions, seed, finger_gap_px, release_frame)
    return scene.truth(), scene.frames()


def render_video(path: str | os.PathLike, theta_deg, *, spec: SceneSpec = SceneSpec(),
                 times_s=None, fps: float = 30.0, centre_xy=None, occlusions=(), crf: int = 24,
                 codec: str = "h264", seed=0, finger_gap_px: float = 0.0,
                 preset: str | int = "veryfast", release_frame: int | None = None,
                 creation_time=None) -> pd.DataFrame:
    """Render a scene to an MP4 file and return its ground truth.

    Parameters
    ----------
    path : path-like
        Output ``.mp4`` (written atomically, see :func:`write_video`).
    theta_deg : array_like, shape (T,)
        θ of every frame, degrees, counter-clockwise on screen, unwrapped.
    spec : SceneSpec
        The scene (size must be even for yuv420p).
    times_s : array_like, shape (T,), optional
        Presentation times, s (variable frame rate).  Default ``k / fps``.
    fps : float
        Nominal frame rate, frames/s; also sets the exposure for motion blur
        (``0.5 / fps`` s, centred on the frame time).
    centre_xy : array_like, shape (2,) or (T, 2), optional
        Disc centre, image px.  Default: the frame centre
        ((W - 1) / 2, (H - 1) / 2), fixed.  The fingers stay where they grip
        the disc in frame 0.
    occlusions : sequence of (int, int, int)
        ``(marker_index, first_frame, last_frame)``, frames inclusive: the dot
        is hidden by a finger tip (see :func:`render_frame`).
    crf, codec, preset, creation_time
        See :func:`write_video`.
    seed : int or numpy.random.Generator
        Seed of the sensor noise.
    finger_gap_px : float
        Gap between finger tips and the disc rim in frame 0, px.
    release_frame : int, optional
        The last frame at rest before a flight (the ``start_frame`` given to
        :func:`flyout`): its exposure is not blurred towards the next pose,
        nor the next frame's towards it — the grip lets go between the two
        shutters, so the last held frame is sharp, as in the lab.

    Returns
    -------
    pandas.DataFrame
        One row per frame, columns:

        - ``frame`` (int): 0-based index;
        - ``time_s``: presentation time relative to frame 0, s;
        - ``theta_deg``: θ, degrees;
        - ``cx_px``, ``cy_px``: disc centre (= centre dot), px;
        - for each dot i: ``m{i}_x_px``, ``m{i}_y_px`` (exact centre, px, at
          the frame time) and ``m{i}_visible`` (bool: not hidden by an
          occluder and the whole dot inside the frame, i.e. its centre at
          least ``marker_radius_px`` from the border);
        - ``in_frame`` (bool): the disc centre is inside the frame;
        - for each look-alike j (``spec.lookalikes``): ``l{j}_x_px``,
          ``l{j}_y_px`` (centre, px) and ``l{j}_visible`` (shown at the
          frame time, wholly inside the frame and, if fixed, not overlapped
          by the disc).

    Notes
    -----
    Motion blur: in a frame where the fastest dot moves more than 1.5 px to a
    neighbouring frame, ``spec.motion_blur_samples`` poses evenly spread over
    the exposure (θ and centre interpolated linearly in time between frames)
    are rendered and averaged.  The exposure is centred on the frame time, so
    the truth row is the mid-exposure pose.
    """
    scene = _Scene(spec, theta_deg, times_s, fps, centre_xy, occlusions, seed, finger_gap_px, release_frame)
    if spec.width % 2 or spec.height % 2:
        raise _bad("spec", f"size {spec.width}x{spec.height}", "even width and height (yuv420p)")
    truth = scene.truth()
    rel_times = None if times_s is None else scene.times - scene.times[0]
    write_video(path, scene.frames(), fps=scene.fps, times_s=rel_times, codec=codec, crf=crf,
                preset=preset, creation_time=creation_time)
    return truth


def smooth_step_theta(n_frames: int, *, steps: Sequence[tuple[float, float]], fps: float = 30.0,
                      tau_s: float = 0.3, times_s=None) -> np.ndarray:
    """A realistic θ(t): rest angles approached with a first-order lag.

    θ starts at 0.  At each ``t_j`` the rest angle becomes ``theta_j`` and θ
    follows ``dθ/dt = (rest(t) - θ) / tau_s``, i.e.
    ``θ(t) = Σ_j (theta_j - theta_{j-1}) (1 - exp(-(t - t_j) / tau_s))`` over
    the steps with ``t_j <= t`` (``theta_{-1} = 0``).

    Parameters
    ----------
    n_frames : int
        Number of frames T.
    steps : sequence of (t_s, theta_deg)
        Times (s, increasing) and new rest angles (degrees).
    fps : float
        Frame rate, frames/s (frame k at k / fps) unless ``times_s`` is given.
    tau_s : float
        Time constant, s (> 0).
    times_s : array_like, shape (T,), optional
        Frame times, s (variable frame rate).

    Returns
    -------
    ndarray, shape (T,), float64
        θ per frame, degrees.
    """
    n = check_number("n_frames", n_frames, ge=1, le=10**8, integer=True)
    t = _frame_times(n, fps, times_s)
    tau = check_number("tau_s", tau_s, gt=0.0, le=1e6)
    try:
        st = [(float(a), float(b)) for a, b in steps]
    except (TypeError, ValueError):
        raise _bad("steps", show(steps), "a sequence of (t_s, theta_deg) pairs") from None
    if any(not (math.isfinite(a) and math.isfinite(b)) for a, b in st) or any(
            b[0] < a[0] for a, b in zip(st, st[1:])):
        raise _bad("steps", show(steps), "finite (t_s, theta_deg) pairs with non-decreasing t_s")
    theta = np.zeros(n)
    prev = 0.0
    for tj, thj in st:
        dt = t - tj
        theta += np.where(dt >= 0, (thj - prev) * -np.expm1(-np.maximum(dt, 0.0) / tau), 0.0)
        prev = thj
    return theta


def flyout(theta_deg, centre_xy, *, start_frame: int, fps: float = 30.0, times_s=None,
           speed_px_per_s: float = 3000.0, direction_deg: float = -60.0,
           spin_deg_per_s: float = 1500.0, start_time_s: float | None = None,
           start_theta_deg: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Flip-out: from ``start_frame`` on, the object spins and flies off.

    For frames k >= start_frame (time t_k, t_s = time of start_frame)::

        θ_k = θ_s + spin_deg_per_s * (t_k - t_s)
        c_k = c_s + speed_px_per_s * (t_k - t_s) * (cos d, -sin d),  d = radians(direction_deg)

    Frames before ``start_frame`` are unchanged.  At the defaults the object
    leaves a 1280x720 frame from its centre within 5 frames at 30 fps.

    Parameters
    ----------
    theta_deg : array_like, shape (T,)
        θ per frame, degrees.
    centre_xy : array_like, shape (2,) or (T, 2)
        Disc centre per frame, px.
    start_frame : int
        Last frame at rest (0 <= start_frame < T).
    fps : float
        Frame rate, frames/s, unless ``times_s`` is given.
    times_s : array_like, shape (T,), optional
        Frame times, s.
    speed_px_per_s : float
        Flight speed, px/s.
    direction_deg : float
        Flight direction, counter-clockwise from +x on screen (-60 = down
        and to the right).
    spin_deg_per_s : float
        Spin rate, degrees/s (positive = counter-clockwise).
    start_time_s : float, optional
        When the flight starts (the slip), s on the frames' clock, at or
        after the time of ``start_frame`` and before the next frame; frames
        after ``start_frame`` move by ``t_k - start_time_s``.  None: the time
        of ``start_frame``.
    start_theta_deg : float, optional
        θ at ``start_time_s`` (e.g. the physics' angle at the slip), degrees;
        None: θ of ``start_frame``.

    Returns
    -------
    theta_deg : ndarray, shape (T,)
    centre_xy : ndarray, shape (T, 2)
        New arrays; the inputs are not modified.
    """
    th = _check_theta(theta_deg).copy()
    n = th.size
    c = _check_centres(centre_xy, n, None)
    k0 = check_number("start_frame", start_frame, ge=0, le=n - 1, integer=True)
    t = _frame_times(n, fps, times_s)
    v = check_number("speed_px_per_s", speed_px_per_s, ge=0.0, le=1e9)
    d = math.radians(check_number("direction_deg", direction_deg, ge=-1e6, le=1e6))
    w = check_number("spin_deg_per_s", spin_deg_per_s, ge=-1e9, le=1e9)
    if start_time_s is None:
        dt = t[k0:] - t[k0]
        th[k0:] = th[k0] + w * dt
        c[k0:] = c[k0] + (v * dt)[:, None] * np.array([math.cos(d), -math.sin(d)])
        return th, c
    hi = t[k0 + 1] if k0 + 1 < n else math.inf
    ts = check_number("start_time_s", start_time_s, ge=float(t[k0]))
    if not ts < hi:
        raise InputError(f"start_time_s = {ts:g} is invalid: expected a time before the frame after start_frame "
                         f"({hi:g} s)")
    th_s = th[k0] if start_theta_deg is None else check_number("start_theta_deg", start_theta_deg, ge=-1e9, le=1e9)
    dt = t[k0 + 1:] - ts
    th[k0 + 1:] = th_s + w * dt
    c[k0 + 1:] = c[k0] + (v * dt)[:, None] * np.array([math.cos(d), -math.sin(d)])
    return th, c
