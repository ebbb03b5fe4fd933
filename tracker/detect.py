"""Marker detection: candidate blobs, shape gating, sub-pixel centroids.

Coordinates are image px, x right, y down, pixel centres at integers
(docs/conventions.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from rotrack.tracker.colour import ColourSpec, candidate_mask, coverage

__all__ = ["BlobGate", "Blobs", "find_blobs", "refine_centroid"]


@dataclass(frozen=True)
class BlobGate:
    """Size and shape limits for a blob to count as a marker candidate.

    Parameters
    ----------
    min_radius_px, max_radius_px : float
        Equivalent-disc radius ``sqrt(area / pi)`` limits, px.  Red fingers,
        tape and cables are far larger than a dot and fail ``max_radius_px``
        or the shape limits.
    max_elongation : float
        Largest ratio of the blob's principal axes (1 = round).  Tape, cables
        and finger edges are elongated.
    min_fill : float
        Smallest ratio of the blob's area to the ellipse of its second
        moments (1 for a solid disc or ellipse; rings, arcs and ragged
        shapes score lower).
    """

    min_radius_px: float = 2.0
    max_radius_px: float = 30.0
    max_elongation: float = 2.2
    min_fill: float = 0.7

    def __post_init__(self) -> None:
        if not 0 < self.min_radius_px < self.max_radius_px:
            raise ValueError(
                f"min_radius_px/max_radius_px: got {self.min_radius_px!r}/{self.max_radius_px!r}, "
                "expected 0 < min < max"
            )
        if self.max_elongation < 1:
            raise ValueError(f"max_elongation: got {self.max_elongation!r}, expected >= 1")
        if not 0 < self.min_fill <= 1:
            raise ValueError(f"min_fill: got {self.min_fill!r}, expected 0 < min_fill <= 1")


@dataclass(frozen=True)
class Blobs:
    """Candidate blobs found in one image region (arrays of length M).

    Attributes
    ----------
    xy : ndarray (M, 2) float64
        Mask centroids in full-frame px.
    radius : ndarray (M,)
        Equivalent-disc radius, px.
    elongation, fill : ndarray (M,)
        Shape figures (see :class:`BlobGate`).
    """

    xy: np.ndarray
    radius: np.ndarray
    elongation: np.ndarray
    fill: np.ndarray

    def __len__(self) -> int:
        return len(self.radius)


def find_blobs(
    bgr: np.ndarray,
    spec: ColourSpec,
    gate: BlobGate,
    *,
    offset_xy: tuple[int, int] = (0, 0),
) -> Blobs:
    """Find round, marker-coloured blobs in an image region.

    Parameters
    ----------
    bgr : ndarray, shape (H, W, 3), uint8
        The region (a crop of the frame, or the whole frame).
    spec : ColourSpec
    gate : BlobGate
    offset_xy : (int, int)
        Full-frame position of the region's top-left pixel; added to outputs.

    Returns
    -------
    Blobs
        Only the blobs passing the gate.
    """
    mask = candidate_mask(bgr, spec, radius_px=gate.max_radius_px)
    # labels only: OpenCV's *WithStats variant is ~20x slower here; the few
    # statistics needed come from bincount over the labelled pixels
    n, labels = cv2.connectedComponents(mask, connectivity=8, ltype=cv2.CV_32S)
    if n <= 1:
        return _empty()
    ys, xs = np.nonzero(labels)
    lab = labels[ys, xs]
    cnt = np.bincount(lab, minlength=n).astype(np.float64)
    min_area = np.pi * gate.min_radius_px**2
    max_area = np.pi * gate.max_radius_px**2
    keep = np.flatnonzero((cnt >= min_area) & (cnt <= max_area))
    if keep.size == 0:
        return _empty()
    xs = xs.astype(np.float64)
    ys = ys.astype(np.float64)
    sx = np.bincount(lab, xs, minlength=n)[keep]
    sy = np.bincount(lab, ys, minlength=n)[keep]
    sxx = np.bincount(lab, xs * xs, minlength=n)[keep]
    syy = np.bincount(lab, ys * ys, minlength=n)[keep]
    sxy = np.bincount(lab, xs * ys, minlength=n)[keep]
    c = cnt[keep]
    mx, my = sx / c, sy / c
    vxx = sxx / c - mx**2 + 1 / 12  # + the pixel's own extent
    vyy = syy / c - my**2 + 1 / 12
    vxy = sxy / c - mx * my
    tr, det = vxx + vyy, vxx * vyy - vxy**2
    disc = np.sqrt(np.maximum(tr**2 / 4 - det, 0))
    l1, l2 = tr / 2 + disc, np.maximum(tr / 2 - disc, 1e-9)
    elong = np.sqrt(l1 / l2)
    fill = c / (4 * np.pi * np.sqrt(np.maximum(l1 * l2, 1e-12)))  # area / (pi a b), a = 2 sqrt(l1)
    ok = (elong <= gate.max_elongation) & (fill >= gate.min_fill)
    return Blobs(
        xy=np.column_stack([mx[ok] + offset_xy[0], my[ok] + offset_xy[1]]),
        radius=np.sqrt(c[ok] / np.pi),
        elongation=elong[ok],
        fill=fill[ok],
    )


def _empty() -> Blobs:
    z = np.zeros(0)
    return Blobs(np.zeros((0, 2)), z, z, z)


def refine_centroid(
    frame: np.ndarray,
    xy: np.ndarray,
    radius: float,
    spec: ColourSpec,
) -> tuple[float, float] | None:
    """Sub-pixel, coverage-weighted centroid of one dot.

    The window around the dot (``radius + 3`` px each side) is weighted by
    :func:`tracker.colour.coverage`, which is linear in how much of each
    pixel the dot covers, so anti-aliased and blurred edges contribute in
    proportion and the centroid is not quantised by the mask threshold.

    Parameters
    ----------
    frame : ndarray (H, W, 3) uint8
        The full frame (or any image whose px coordinates ``xy`` refers to).
    xy : array-like (2,)
        Starting estimate, px.
    radius : float
        Dot radius, px.
    spec : ColourSpec

    Returns
    -------
    (x, y) in px, or None when the window leaves the image or holds no dot.
    """
    h, w = frame.shape[:2]
    half = int(np.ceil(radius + 3))
    cx, cy = int(round(xy[0])), int(round(xy[1]))
    x0, y0, x1, y1 = cx - half, cy - half, cx + half + 1, cy + half + 1
    if x0 < 0 or y0 < 0 or x1 > w or y1 > h:
        return None
    win = frame[y0:y1, x0:x1]
    yy, xx = np.mgrid[y0:y1, x0:x1]
    core = (xx - xy[0]) ** 2 + (yy - xy[1]) ** 2 <= (0.5 * radius) ** 2
    a = coverage(win, core, spec)
    # keep only the connected dot: zero what is beyond radius + 1.5 px
    a[(xx - xy[0]) ** 2 + (yy - xy[1]) ** 2 > (radius + 1.5) ** 2] = 0
    s = float(a.sum())
    if s < 0.5 * np.pi * radius**2 * 0.25:
        return None
    return float((a * xx).sum() / s), float((a * yy).sum() / s)
