"""Dot-like blobs in front of a generated scene: the ambiguities the tracker must not fall for.

A small, separate scene feature beside :class:`rotrack.tracker.artificial.LookAlike`
(which is part of the scene: printed on the object and turning with it, or
fixed on the rig behind it).  A :class:`ForegroundBlob` has the markers' own
size and colour and is drawn over the rendered frames, in front of
everything, at a fixed place in the image (a red spot on a finger tip in
front of the object, a glint), on chosen frames only.  It is placed by the
pattern's own geometry: at the distance of one of its dots from the centre
dot, at another angle -- where a tracker that only checks the spacing would
accept it -- and the dots pass over it as the object turns.

Image coordinates and angles follow docs/conventions.md (x right, y down;
angles counter-clockwise on screen).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Iterator, Sequence

import cv2
import numpy as np

from rotrack.errors import InputError
from rotrack.tracker.artificial import SceneSpec

__all__ = ["ForegroundBlob", "foreground_positions", "add_foreground"]

_SHIFT = 4  # cv2 drawing: 1/16 px


@dataclass(frozen=True)
class ForegroundBlob:
    """One dot-like blob in front of the scene.

    Parameters
    ----------
    angle_deg : float
        Where it sits, relative to the stick's direction on frame 0 (the
        line from the centre dot to dot ``dot``), degrees counter-clockwise on
        screen.  180 puts it opposite the stick: with a two-dot pattern the
        pair (centre dot, look-alike) then has the spacing of the pattern
        turned by 180°.
    dot : int
        The pattern dot whose distance from the centre dot (dot 0) it takes.
    frames : (int, int) or None
        First and last frame (inclusive) it is visible; None: always.
    """

    angle_deg: float
    dot: int = -1
    frames: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        if not math.isfinite(self.angle_deg):
            raise InputError(f"angle_deg: got {self.angle_deg!r}, expected a finite angle in degrees")
        if self.frames is not None and (len(self.frames) != 2 or not 0 <= self.frames[0] <= self.frames[1]):
            raise InputError(f"frames: got {self.frames!r}, expected (first, last) with 0 <= first <= last")


def foreground_positions(truth, spec: SceneSpec, blobs: Sequence[ForegroundBlob]) -> np.ndarray:
    """Image positions of the blobs, px, shape (L, 2), from frame 0 of ``truth``.

    Parameters
    ----------
    truth : DataFrame
        The truth table of :func:`artificial.render_frames` (``m{i}_x_px``...).
    spec : SceneSpec
    blobs : sequence of ForegroundBlob
    """
    n = spec.n_markers
    out = np.zeros((len(blobs), 2))
    c = np.array([truth["m0_x_px"].iloc[0], truth["m0_y_px"].iloc[0]])
    for k, la in enumerate(blobs):
        i = la.dot % n
        if i == 0:
            raise InputError(f"dot: got {la.dot!r}, expected a stick dot (1..{n - 1}), not the centre dot")
        p = np.array([truth[f"m{i}_x_px"].iloc[0], truth[f"m{i}_y_px"].iloc[0]])
        d = p - c
        r = float(np.hypot(*d))
        phi = math.atan2(-d[1], d[0]) + math.radians(la.angle_deg)
        out[k] = c + r * np.array([math.cos(phi), -math.sin(phi)])
    return out


def add_foreground(frames: Iterable[np.ndarray], truth, spec: SceneSpec, blobs: Sequence[ForegroundBlob], *,
                   seed: int = 0) -> Iterator[np.ndarray]:
    """The frames with the blobs drawn on (lazy; the input frames are not modified).

    Each blob is a disc of ``spec.marker_radius_px`` in ``spec.marker_bgr``,
    anti-aliased, with the scene's sensor noise (``spec.noise_sigma``) on its
    pixels so it is as noisy as the real dots.

    Parameters
    ----------
    frames : iterable of ndarray (H, W, 3) uint8
        E.g. the frames of :func:`artificial.render_frames`.
    truth : DataFrame
        Its truth table.
    spec : SceneSpec
    blobs : sequence of ForegroundBlob
    seed : int
        Seed of the blobs' noise.

    Yields
    ------
    ndarray (H, W, 3) uint8
    """
    pos = foreground_positions(truth, spec, blobs)
    rng = np.random.default_rng(seed)
    r = spec.marker_radius_px
    half = int(math.ceil(r + 2))
    for k, img in enumerate(frames):
        out = img
        for la, (x, y) in zip(blobs, pos):
            if la.frames is not None and not la.frames[0] <= k <= la.frames[1]:
                continue
            if out is img:
                out = img.copy()
            x0, y0 = int(round(x)) - half, int(round(y)) - half
            x1, y1 = x0 + 2 * half + 1, y0 + 2 * half + 1
            if x0 < 0 or y0 < 0 or x1 > out.shape[1] or y1 > out.shape[0]:
                continue
            # coverage of the disc at 4x supersampling, then blended into the frame
            cov = np.zeros((4 * (2 * half + 1),) * 2, np.uint8)
            cx, cy = (x - x0 + 0.5) * 4 - 0.5, (y - y0 + 0.5) * 4 - 0.5
            cv2.circle(cov, (int(round(cx * (1 << _SHIFT))), int(round(cy * (1 << _SHIFT)))),
                       int(round(4 * r * (1 << _SHIFT))), 255, -1, cv2.LINE_8, _SHIFT)
            a = cv2.resize(cov, (2 * half + 1,) * 2, interpolation=cv2.INTER_AREA).astype(np.float32)[..., None] / 255
            patch = out[y0:y1, x0:x1].astype(np.float32)
            dot = np.asarray(spec.marker_bgr, np.float32) + rng.normal(0.0, spec.noise_sigma, patch.shape)
            out[y0:y1, x0:x1] = np.clip(np.rint(patch * (1 - a) + dot * a), 0, 255).astype(np.uint8)
        yield out
