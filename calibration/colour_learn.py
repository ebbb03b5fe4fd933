"""Learn a marker's colour from one clicked example (``rotrack calibrate colour``).

The user clicks one marker dot in a video frame; :func:`learn_colour` turns
that into HSV boxes for a colour file (``docs/colour.md``), and
:func:`write_colour_file` writes the file.  The method (``docs/finger-table.md``,
section "Learning a marker colour"):

1. **Region growing.**  In a search window around the click (``4 *
   radius_px`` each side, or 8 % of the frame's short side), the pixels whose
   CIE-Lab colour is within a tolerance of the seed colour and connected to
   the clicked pixel form the dot: a fixed-range flood fill.  A first pass
   (tolerance 20) gives the dot and its surroundings (a ring 2-4 px outside
   it); the seed colour is re-estimated from the first region's core, the
   tolerance set to half the dot's colour contrast to its surroundings
   (12-60 Lab units), and the region grown again.  It is rejected -- "no
   marker there" -- when it reaches the window's edge (a uniform background
   or body, a finger), when its contrast to the surroundings is below 25
   Lab units, or when it is grey (median saturation below 50: use the
   ``dark`` / ``white`` presets for such dots).
2. **HSV statistics.**  The region eroded by one pixel (the anti-aliased rim
   left out) is the core.  Hue: circular mean, then the 2-98 % percentiles
   of the hue difference to it, widened by 6 hue units (12°) each side; a
   range that crosses 0/179 (red) is split into two boxes, as in the ``red``
   preset.  Saturation: lower bound the 2 % percentile less
   ``max(30, 0.4 * S_2%)``, but never below the midpoint between the
   surroundings' saturation (98 % percentile of the ring) and the dot's
   (``S_2%``) -- what separates the dot from a grey body -- nor below 40,
   nor above ``S_2%``.  Value: lower bound ``max(40, 0.5 * V_2%)``.  Upper
   bounds of S and V are 255 (a more saturated or brighter pixel of the same
   hue is still the marker, e.g. after compression).
3. **Look-alikes.**  The whole image is thresholded with the learned boxes
   and its 8-connected blobs compared with the clicked one: a blob is
   *similar* when its area is 0.5-2x the clicked blob's, its elongation
   (ratio of principal axes) at most 2.2 and its fill (area over the
   ellipse of its second moments) at least 0.7 -- the tracker's default
   shape gate.  Fingers, tape and cables of the same colour are far larger
   or elongated and do not count.

This module is in the bottom layer: OpenCV and NumPy only, nothing from
:mod:`tracker` or :mod:`analysis`.  Image coordinates follow
``docs/conventions.md`` (x right, y down, pixel centres at integers).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import cv2
import numpy as np

from rotrack.errors import InputError
from rotrack.fileio import atomic_open

__all__ = ["LearnedColour", "learn_colour", "write_colour_file"]

HsvRange = tuple[tuple[int, int, int], tuple[int, int, int]]

#: First-pass flood-fill tolerance, Lab units (8-bit OpenCV Lab).
_TOL_FIRST = 20.0
#: Second-pass tolerance = this fraction of the dot's contrast, clipped.
_TOL_FRACTION = 0.5
_TOL_MIN, _TOL_MAX = 12.0, 60.0
#: A dot must differ from its surroundings by at least this, Lab units.
_MIN_CONTRAST = 25.0
#: Median saturation below which the clicked dot is grey.
_MIN_SATURATION = 50.0
#: Smallest dot, px.
_MIN_AREA = 4
#: Percentiles of the core's HSV distribution.
_P_LO, _P_HI = 2.0, 98.0
#: Hue widening each side, OpenCV hue units (1 unit = 2 degrees).
_HUE_MARGIN = 6
_S_FLOOR, _V_FLOOR = 40, 40
#: Look-alike gate (the tracker's default BlobGate shape limits).
_AREA_RATIO = (0.5, 2.0)
_MAX_ELONGATION = 2.2
_MIN_FILL = 0.7


@dataclass(frozen=True)
class LearnedColour:
    """A marker colour learned from one example, and what was found with it.

    Attributes
    ----------
    name : str
        Label of the colour (the colour file's ``name``).
    hsv_ranges : tuple of ((h0, s0, v0), (h1, s1, v1))
        Inclusive OpenCV-HSV boxes (H 0-179, S and V 0-255); two boxes when
        the hue range crosses 0/179.
    seed_xy : (int, int)
        The clicked pixel, px.
    marker_radius_px : float
        Equivalent-disc radius ``sqrt(area / pi)`` of the clicked blob in the
        learned mask, px.
    n_pixels : int
        Core pixels whose HSV values the ranges were learned from.
    n_similar_blobs : int
        Other blobs in the image inside the learned ranges with a similar
        size and shape (see the module docstring): the clicked dot's
        neighbours that look alike.
    similar_xy : tuple of (float, float)
        Their mask centroids, px, nearest to the clicked dot first.
    blob_xy : (float, float)
        Mask centroid of the clicked blob, px.
    hsv_median : (int, int, int)
        Median HSV of the core pixels (hue: circular mean).
    mode : str
        Always ``"hsv"``.
    contrast : float
        Unused by ``"hsv"``; kept for the colour file format.
    """

    name: str
    hsv_ranges: tuple[HsvRange, ...]
    seed_xy: tuple[int, int]
    marker_radius_px: float
    n_pixels: int
    n_similar_blobs: int
    similar_xy: tuple[tuple[float, float], ...] = ()
    blob_xy: tuple[float, float] = (math.nan, math.nan)
    hsv_median: tuple[int, int, int] = (0, 0, 0)
    mode: str = "hsv"
    contrast: float = 40.0

    def to_dict(self, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """The colour file's content as a dict: the fields ``tracker.colour.parse_colour``
        reads (``name``, ``mode``, ``hsv_ranges``, ``contrast``) then informational ones.

        ``extra`` adds more informational fields (e.g. ``video``, ``frame``);
        it may not replace the four colour fields.
        """
        d: dict[str, Any] = {
            "name": self.name,
            "mode": self.mode,
            "hsv_ranges": [[list(lo), list(hi)] for lo, hi in self.hsv_ranges],
            "contrast": float(self.contrast),
            "learned_by": "rotrack calibrate colour",
            "seed_xy": list(self.seed_xy),
            "blob_xy": [round(float(v), 2) if math.isfinite(v) else None for v in self.blob_xy],
            "marker_radius_px": round(float(self.marker_radius_px), 2),
            "n_pixels": int(self.n_pixels),
            "hsv_median": list(self.hsv_median),
            "n_similar_blobs": int(self.n_similar_blobs),
            "similar_xy": [[round(float(x), 2), round(float(y), 2)] for x, y in self.similar_xy],
        }
        if extra:
            clash = [k for k in extra if k in ("name", "mode", "hsv_ranges", "contrast")]
            if clash:
                raise ValueError(f"extra: may not replace the colour field(s) {', '.join(clash)}")
            d.update(extra)
        return d

    def to_json(self, extra: Mapping[str, Any] | None = None) -> str:
        """JSON text of :meth:`to_dict`: one field per line, no trailing newline."""
        d = self.to_dict(extra)
        body = ",\n".join(f"  {json.dumps(k)}: {json.dumps(v, allow_nan=False)}" for k, v in d.items())
        return "{\n" + body + "\n}"


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------


def _parse_at(at_xy: Any) -> tuple[int, int, str]:
    try:
        x, y = (float(v) for v in at_xy)
    except (TypeError, ValueError):
        raise InputError(f"--at {at_xy!r}: expected two numbers X,Y (px)") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InputError(f"--at {at_xy!r}: expected two finite numbers X,Y (px)")
    xi, yi = int(round(x)), int(round(y))
    return xi, yi, f"--at {x:g},{y:g}"


def _disc(r: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def _grow(lab: np.ndarray, seed: np.ndarray, tol: float, cx: int, cy: int) -> np.ndarray:
    """Pixels within ``tol`` (Lab distance) of ``seed`` 8-connected to (cx, cy)."""
    d = np.linalg.norm(lab - seed, axis=2)
    m = (d <= tol).astype(np.uint8)
    m[cy, cx] = 1
    _, labels = cv2.connectedComponents(m, connectivity=8, ltype=cv2.CV_32S)
    return labels == labels[cy, cx]


def _touches_edge(region: np.ndarray) -> bool:
    return bool(region[0].any() or region[-1].any() or region[:, 0].any() or region[:, -1].any())


def _ring(region: np.ndarray) -> np.ndarray:
    u8 = region.astype(np.uint8)
    return (cv2.dilate(u8, _disc(4)) > 0) & ~(cv2.dilate(u8, _disc(1)) > 0)


def _core(region: np.ndarray) -> np.ndarray:
    core = cv2.erode(region.astype(np.uint8), _disc(1)) > 0
    return core if core.sum() >= 5 else region


def _hue_boxes(h: np.ndarray) -> tuple[int, list[tuple[int, int]]]:
    """Circular mean hue and the inclusive hue interval(s), split at 0/179."""
    ang = h.astype(np.float64) * (2 * np.pi / 180.0)
    hm = (math.degrees(math.atan2(np.sin(ang).mean(), np.cos(ang).mean())) / 2.0) % 180.0
    dh = (h.astype(np.float64) - hm + 90.0) % 180.0 - 90.0
    lo = math.floor(hm + np.percentile(dh, _P_LO)) - _HUE_MARGIN
    hi = math.ceil(hm + np.percentile(dh, _P_HI)) + _HUE_MARGIN
    if hi - lo >= 179:
        return int(round(hm)) % 180, [(0, 179)]
    if lo < 0:
        return int(round(hm)) % 180, [(0, hi), (180 + lo, 179)] if hi >= 0 else [(180 + lo, 180 + hi)]
    if hi > 179:
        return int(round(hm)) % 180, [(lo, 179), (0, hi - 180)] if lo <= 179 else [(lo - 180, hi - 180)]
    return int(round(hm)) % 180, [(lo, hi)]


def _blob_stats(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Labels and per-label area, centroid (x, y), elongation and fill (label 0 = background)."""
    n, labels = cv2.connectedComponents(mask, connectivity=8, ltype=cv2.CV_32S)
    ys, xs = np.nonzero(labels)
    lab = labels[ys, xs]
    xs = xs.astype(np.float64)
    ys = ys.astype(np.float64)
    cnt = np.bincount(lab, minlength=n).astype(np.float64)
    c = np.maximum(cnt, 1.0)
    mx = np.bincount(lab, xs, minlength=n) / c
    my = np.bincount(lab, ys, minlength=n) / c
    vxx = np.bincount(lab, xs * xs, minlength=n) / c - mx**2 + 1 / 12
    vyy = np.bincount(lab, ys * ys, minlength=n) / c - my**2 + 1 / 12
    vxy = np.bincount(lab, xs * ys, minlength=n) / c - mx * my
    tr, det = vxx + vyy, vxx * vyy - vxy**2
    disc = np.sqrt(np.maximum(tr**2 / 4 - det, 0))
    l1, l2 = tr / 2 + disc, np.maximum(tr / 2 - disc, 1e-9)
    elong = np.sqrt(l1 / l2)
    fill = cnt / (4 * np.pi * np.sqrt(np.maximum(l1 * l2, 1e-12)))
    return labels, cnt, np.column_stack([mx, my]), elong, fill


def _mask(hsv: np.ndarray, boxes: Sequence[HsvRange]) -> np.ndarray:
    m = np.zeros(hsv.shape[:2], np.uint8)
    for lo, hi in boxes:
        m |= cv2.inRange(hsv, np.array(lo, np.uint8), np.array(hi, np.uint8))
    return m


# --------------------------------------------------------------------------
# learning
# --------------------------------------------------------------------------


def learn_colour(
    bgr_image: np.ndarray,
    *,
    at_xy: Sequence[float],
    name: str = "learned",
    radius_px: float | None = None,
) -> LearnedColour:
    """Learn the HSV ranges of the marker dot at ``at_xy`` (method: module docstring).

    Parameters
    ----------
    bgr_image : ndarray, shape (H, W, 3), uint8
        One video frame, BGR.
    at_xy : (x, y)
        A pixel on the marker dot, image px (rounded to the nearest pixel).
    name : str
        Name of the learned colour.
    radius_px : float, optional
        Expected dot radius, px: the search window is ``4 * radius_px`` each
        side of the click (at least 8 px).  Default: 8 % of the frame's
        short side (at least 20 px), enough for the tracker's largest
        default dot (4 %).

    Returns
    -------
    LearnedColour

    Raises
    ------
    InputError
        ``"--at X,Y: outside the WxH px frame"``, or
        ``"--at X,Y: no marker there: <reason>"`` when the clicked pixel is
        not on a distinct blob (uniform background or body, a large object,
        too little contrast), or ``"--at X,Y: no coloured marker there: ..."``
        for a grey dot.
    """
    img = np.asarray(bgr_image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise InputError(f"image: got shape {img.shape} {img.dtype}, expected (H, W, 3) uint8 BGR")
    hgt, wid = img.shape[:2]
    x, y, at = _parse_at(at_xy)
    if not (0 <= x < wid and 0 <= y < hgt):
        raise InputError(f"{at}: outside the {wid}x{hgt} px frame")
    if radius_px is not None:
        try:
            rp = float(radius_px)
        except (TypeError, ValueError):
            rp = math.nan
        if not (math.isfinite(rp) and rp > 0):
            raise InputError(f"radius_px: got {radius_px!r}, expected a number > 0 (px)")
        half = max(8, math.ceil(4 * rp))
    else:
        half = max(20, math.ceil(0.08 * min(hgt, wid)))
    x0, y0 = max(0, x - half), max(0, y - half)
    x1, y1 = min(wid, x + half + 1), min(hgt, y + half + 1)
    win = img[y0:y1, x0:x1]
    cx, cy = x - x0, y - y0
    lab = cv2.cvtColor(win, cv2.COLOR_BGR2LAB).astype(np.float32)
    hsv_win = cv2.cvtColor(win, cv2.COLOR_BGR2HSV)
    size = f"{x1 - x0}x{y1 - y0} px"

    def no_marker(reason: str) -> InputError:
        return InputError(f"{at}: no marker there: {reason}")

    # pass 1: fixed tolerance, from the 3x3 median around the click
    nb = lab[max(0, cy - 1):cy + 2, max(0, cx - 1):cx + 2].reshape(-1, 3)
    seed = np.median(nb, axis=0)
    region = _grow(lab, seed, _TOL_FIRST, cx, cy)
    if _touches_edge(region):
        raise no_marker(f"the clicked colour extends beyond the {size} search window "
                        "(background, body or a large object such as a finger?)")
    # pass 2: seed from the core, tolerance from the contrast to the surroundings
    seed = np.median(lab[_core(region)], axis=0)
    ring = _ring(region)
    contrast = float(np.linalg.norm(seed - np.median(lab[ring], axis=0))) if ring.any() else 0.0
    if contrast < _MIN_CONTRAST:
        raise no_marker(f"the clicked spot differs from its surroundings by only {contrast:.0f} "
                        f"Lab units (a dot needs >= {_MIN_CONTRAST:.0f})")
    tol = float(np.clip(_TOL_FRACTION * contrast, _TOL_MIN, _TOL_MAX))
    region = _grow(lab, seed, tol, cx, cy)
    if _touches_edge(region):
        raise no_marker(f"the clicked colour extends beyond the {size} search window "
                        "(background, body or a large object such as a finger?)")
    if region.sum() < _MIN_AREA:
        raise no_marker(f"the blob there has only {int(region.sum())} px (expected >= {_MIN_AREA})")
    ring = _ring(region)
    core = _core(region)
    hc = hsv_win[core]
    s_med = float(np.median(hc[:, 1]))
    if s_med < _MIN_SATURATION:
        raise InputError(
            f"{at}: no coloured marker there: the dot is grey (median saturation {s_med:.0f} < "
            f"{_MIN_SATURATION:.0f}); for dark or white dots use --colour dark or --colour white"
        )

    # HSV boxes
    hm, hue = _hue_boxes(hc[:, 0])
    s2 = float(np.percentile(hc[:, 1], _P_LO))
    v2 = float(np.percentile(hc[:, 2], _P_LO))
    s_ring = float(np.percentile(hsv_win[ring][:, 1], _P_HI)) if ring.any() else 0.0
    s_lo = max(s2 - max(30.0, 0.4 * s2), 0.5 * (s_ring + s2), float(_S_FLOOR))
    s_lo = int(math.floor(min(s_lo, s2)))
    v_lo = int(math.floor(min(max(float(_V_FLOOR), 0.5 * v2), v2)))
    boxes: tuple[HsvRange, ...] = tuple(((h0, s_lo, v_lo), (h1, 255, 255)) for h0, h1 in sorted(hue))

    # look-alikes in the whole image
    mask = _mask(cv2.cvtColor(img, cv2.COLOR_BGR2HSV), boxes)
    labels, area, cxy, elong, fill = _blob_stats(mask)
    sub = labels[y0:y1, x0:x1][region]
    sub = sub[sub > 0]
    if sub.size == 0:  # cannot happen for a learned range containing the core; be safe
        raise no_marker("the learned colour range does not cover the clicked blob")
    seed_label = int(labels[y, x]) if labels[y, x] > 0 else int(np.bincount(sub).argmax())
    a0 = area[seed_label]
    ok = ((area >= _AREA_RATIO[0] * a0) & (area <= _AREA_RATIO[1] * a0)
          & (elong <= _MAX_ELONGATION) & (fill >= _MIN_FILL))
    ok[0] = False
    ok[seed_label] = False
    idx = np.flatnonzero(ok)
    dist = np.hypot(cxy[idx, 0] - cxy[seed_label, 0], cxy[idx, 1] - cxy[seed_label, 1])
    idx = idx[np.argsort(dist, kind="stable")]
    h_med = (hm, int(round(np.median(hc[:, 1]))), int(round(np.median(hc[:, 2]))))
    return LearnedColour(
        name=str(name),
        hsv_ranges=boxes,
        seed_xy=(x, y),
        marker_radius_px=float(math.sqrt(a0 / math.pi)),
        n_pixels=int(core.sum()),
        n_similar_blobs=int(idx.size),
        similar_xy=tuple((float(cxy[i, 0]), float(cxy[i, 1])) for i in idx),
        blob_xy=(float(cxy[seed_label, 0]), float(cxy[seed_label, 1])),
        hsv_median=h_med,
    )


def write_colour_file(
    learned: LearnedColour, path: str | os.PathLike, *, extra: Mapping[str, Any] | None = None
) -> None:
    """Write ``learned`` as a colour file (JSON, :meth:`LearnedColour.to_json`), atomically.

    The file is complete or absent (``rotrack.fileio.atomic_open``).
    ``extra`` adds informational fields (e.g. ``{"video": ..., "frame": 12}``).

    Raises
    ------
    InputError
        The folder does not exist or cannot be written.
    """
    text = learned.to_json(extra) + "\n"
    try:
        with atomic_open(path, "w", newline="\n") as fh:
            fh.write(text)
    except OSError as exc:
        raise InputError(f"{path}: cannot write the colour file ({exc.strerror or exc})") from None
