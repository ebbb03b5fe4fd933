"""Marker detection: candidate blobs, shape gating, sub-pixel centroids and their noise.

Two entry points share one implementation:

* :func:`find_blobs` searches one image region (the whole frame while the
  pattern is being found);
* :func:`window_blobs` searches a stack of equal-sized small windows, one per
  predicted dot, in one pass (one colour conversion, one threshold, one
  connected-component labelling for all of them): the per-frame work of the
  tracker once the pattern is found.

:func:`refine_centroids` then measures each chosen dot to sub-pixel
precision, with its contrast and the standard deviation of the centroid
implied by the image noise (see its Notes).  Coordinates are image px, x
right, y down, pixel centres at integers (docs/conventions.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np

from rotrack.tracker.colour import TINY_F32, ColourSpec, candidate_mask, coverage_stack

__all__ = ["BlobGate", "Blobs", "Centroids", "find_blobs", "window_blobs", "centre_blobs", "refine_centroids",
           "refine_centroid"]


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
        Mask centroids, px (full-frame px for :func:`find_blobs`; px of
        their own window for :func:`window_blobs`).
    radius : ndarray (M,)
        Equivalent-disc radius, px.
    elongation, fill : ndarray (M,)
        Shape figures (see :class:`BlobGate`).
    window : ndarray (M,) int or None
        :func:`window_blobs` only: index of the window each blob lies in.
    """

    xy: np.ndarray
    radius: np.ndarray
    elongation: np.ndarray
    fill: np.ndarray
    window: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.radius)


def _components(mask: np.ndarray, gate: BlobGate):
    """Labelled blobs of ``mask`` passing ``gate``: (x, y, count, elongation, fill) arrays."""
    # labels only: OpenCV's *WithStats variant is several times slower here;
    # the few statistics needed come from bincount over the labelled pixels
    n, labels = cv2.connectedComponents(mask, connectivity=8, ltype=cv2.CV_32S)
    if n <= 1:
        return None
    # the labelled pixels in row-major order, as np.nonzero gives them (10x faster on a whole frame)
    pts = cv2.findNonZero(mask).reshape(-1, 2)
    lab = labels[pts[:, 1], pts[:, 0]]
    cnt = np.bincount(lab, minlength=n).astype(np.float64)
    keep = np.flatnonzero((cnt >= np.pi * gate.min_radius_px**2) & (cnt <= np.pi * gate.max_radius_px**2))
    if keep.size == 0:
        return None
    # the moments over the pixels of the blobs kept only (a finger's pixels are most of them);
    # in the same order, so every blob's sums are the same numbers
    kept = np.zeros(n, bool)
    kept[keep] = True
    sel = kept[lab]
    lab, pts = lab[sel], pts[sel]
    xs = pts[:, 0].astype(np.float64)
    ys = pts[:, 1].astype(np.float64)
    c = cnt[keep]
    mx = np.bincount(lab, xs, minlength=n)[keep] / c
    my = np.bincount(lab, ys, minlength=n)[keep] / c
    vxx = np.bincount(lab, xs * xs, minlength=n)[keep] / c - mx**2 + 1 / 12  # + the pixel's own extent
    vyy = np.bincount(lab, ys * ys, minlength=n)[keep] / c - my**2 + 1 / 12
    vxy = np.bincount(lab, xs * ys, minlength=n)[keep] / c - mx * my
    tr, det = vxx + vyy, vxx * vyy - vxy**2
    disc = np.sqrt(np.maximum(tr**2 / 4 - det, 0))
    l1, l2 = tr / 2 + disc, np.maximum(tr / 2 - disc, 1e-9)
    elong = np.sqrt(l1 / l2)
    fill = c / (4 * np.pi * np.sqrt(np.maximum(l1 * l2, 1e-12)))  # area / (pi a b), a = 2 sqrt(l1)
    ok = (elong <= gate.max_elongation) & (fill >= gate.min_fill)
    if not ok.any():
        return None
    return mx[ok], my[ok], c[ok], elong[ok], fill[ok]


def _empty() -> Blobs:
    z = np.zeros(0)
    return Blobs(np.zeros((0, 2)), z, z, z, np.zeros(0, np.intp))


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
    st = _components(mask, gate)
    if st is None:
        return _empty()
    mx, my, c, elong, fill = st
    return Blobs(np.column_stack([mx + offset_xy[0], my + offset_xy[1]]), np.sqrt(c / np.pi), elong, fill,
                 np.zeros(len(c), np.intp))


def window_blobs(stack: np.ndarray, spec: ColourSpec, gate: BlobGate, *, radius_px: float) -> Blobs:
    """Blobs in each of K equal-sized windows, found in one pass.

    Parameters
    ----------
    stack : ndarray, shape (K, S, S, 3), uint8
        BGR windows (one per predicted dot).
    spec : ColourSpec
    gate : BlobGate
    radius_px : float
        Largest marker radius expected (local-background window of the
        ``dark``/``light`` modes).

    Returns
    -------
    Blobs
        ``xy`` in px of each blob's own window, ``window`` its index.  A
        blob never spans two windows (the first row of every window is
        cleared before labelling).
    """
    k, s = stack.shape[0], stack.shape[1]
    if spec.mode == "hsv":
        # one conversion for all windows (HSV is per pixel, so stacking is exact)
        mask = candidate_mask(stack.reshape(k * s, stack.shape[2], 3), spec, radius_px=radius_px)
    else:
        # the local envelope is a morphological filter: per window, or it would cross windows
        mask = np.concatenate([candidate_mask(stack[i], spec, radius_px=radius_px) for i in range(k)])
    mask[::s] = 0
    st = _components(mask, gate)
    if st is None:
        return _empty()
    mx, my, c, elong, fill = st
    win = (my // s).astype(np.intp)
    return Blobs(np.column_stack([mx, my - win * s]), np.sqrt(c / np.pi), elong, fill, win)


def centre_blobs(
    stack: np.ndarray,
    spec: ColourSpec,
    gate: BlobGate,
    *,
    reach: int,
    radius_px: float,
) -> tuple[list, bool, np.ndarray, int]:
    """The marker-coloured pixels in the central square of each window, as one blob each.

    The fast path of the tracker: once a dot's position is predicted (the
    window's centre), the candidate pixels within ``reach`` px of it
    (a square of side ``2 reach + 1``) normally are that dot alone, and their
    moments give its centroid, size and shape without labelling.  A square
    holding two blobs (a look-alike, a finger edge) shows as one elongated or
    ragged blob: then ``unclear`` is set, for the caller to label the
    windows properly (:func:`window_blobs`).

    Parameters
    ----------
    stack : ndarray, shape (K, S, S, 3), uint8
        BGR windows, S odd, C-contiguous.
    spec : ColourSpec
    gate : BlobGate
    reach : int
        Half side of the central square, px (<= S // 2).
    radius_px : float
        Largest marker radius expected (local background of ``dark``/``light``).

    Returns
    -------
    blobs : list of (x, y, radius) or None, length K
        Per window, the blob its square's candidate pixels form, passing
        ``gate`` (``x, y`` px of the window, ``radius`` the equivalent-disc
        radius, px); None where the square has no candidate pixel or they
        fail the gate.
    unclear : bool
        Some window's square held candidate pixels that failed the gate.
    mask : ndarray (K, Q, Q) uint8
        The candidate mask of the squares (for :func:`refine_centroids`).
    offset : int
        Position of the squares in their windows (``S // 2 - reach``, clipped).
    """
    k, s = stack.shape[0], stack.shape[1]
    c = s // 2
    o = c - min(int(reach), c)
    q = s - 2 * o
    if spec.mode == "hsv":
        sub = stack if o == 0 else np.ascontiguousarray(stack[:, o:o + q, o:o + q])
        mask = candidate_mask(sub.reshape(k * q, q, 3), spec, radius_px=radius_px).reshape(k, q, q)
    else:  # the local envelope filter needs the whole window around the square
        mask = np.stack([candidate_mask(stack[i], spec, radius_px=radius_px)[o:o + q, o:o + q] for i in range(k)])
    unclear = False
    # raw moments of every square at once: [1, x, y, x^2, y^2, xy] summed over its candidate pixels
    mo = (mask.reshape(k, q * q) > 0).astype(np.float32) @ _moment_coords(q, o)
    out: list = [None] * k
    amin, amax = math.pi * gate.min_radius_px**2, math.pi * gate.max_radius_px**2
    max_el, min_fill = gate.max_elongation, gate.min_fill
    for i, (a, sx, sy, sxx, syy, sxy) in enumerate(mo.tolist()):
        if a <= 0:
            continue
        mx, my = sx / a, sy / a
        vxx = sxx / a - mx * mx + 1 / 12
        vyy = syy / a - my * my + 1 / 12
        vxy = sxy / a - mx * my
        tr, det = vxx + vyy, vxx * vyy - vxy * vxy
        disc = math.sqrt(max(tr * tr / 4 - det, 0.0))
        l1, l2 = tr / 2 + disc, max(tr / 2 - disc, 1e-9)
        elong = math.sqrt(l1 / l2)
        fill = a / (4 * math.pi * math.sqrt(max(l1 * l2, 1e-12)))
        if amin <= a <= amax and elong <= max_el and fill >= min_fill:
            out[i] = (mx, my, math.sqrt(a / math.pi))
        else:
            unclear = True
    return out, unclear, mask, o


_MOMENTS: dict[tuple[int, int], np.ndarray] = {}


def _moment_coords(q: int, o: int) -> np.ndarray:
    """(q*q, 6) float32: 1, x, y, x^2, y^2, xy of the pixels of a q x q square starting at (o, o)."""
    c = _MOMENTS.get((q, o))
    if c is None:
        r = np.arange(o, o + q, dtype=np.float32)
        yy, xx = np.meshgrid(r, r, indexing="ij")
        x, y = xx.ravel(), yy.ravel()
        c = np.column_stack([np.ones_like(x), x, y, x * x, y * y, x * y])
        if len(_MOMENTS) > 64:
            _MOMENTS.clear()
        _MOMENTS[(q, o)] = c
    return c


@dataclass(frozen=True)
class Centroids:
    """Sub-pixel dot measurements (arrays of length M; NaN where a dot could not be measured).

    Attributes
    ----------
    xy : ndarray (M, 2)
        Coverage-weighted centroids, px (same frame of reference as the
        positions passed in).
    contrast : ndarray (M,)
        Dot minus body, in the quantity the weights were computed from
        (luma grey levels when ``luma``; else colour distance), signed.
    sigma_px : ndarray (M,)
        Standard deviation of each centroid coordinate implied by the image
        noise around the dot and its contrast, px.
    luma : ndarray (M,) bool
        Whether each dot was weighted by luma (else by its colour difference).
    ring : ndarray (M,)
        Fraction of the body ring just outside the dot that is marker as
        fully as the dot itself (coverage > 0.75, and of the markers' colour
        in mode ``hsv``): 0 for a lone dot, even blurred; more when another
        dot-like blob touches it, whose pixels may pull the centroid, or for
        a dot elongated by a tilted view.
    """

    xy: np.ndarray
    contrast: np.ndarray
    sigma_px: np.ndarray
    luma: np.ndarray
    ring: np.ndarray


_GEOMETRY: dict[tuple[int, float], tuple] = {}


def _geometry(half: int, radius: float):
    """Per-window constants for :func:`refine_centroids` (cached by window size and radius)."""
    last = _LAST_GEOMETRY
    if last[0] == half and last[1] == radius:  # the tracker asks for the same one every frame
        return last[2]
    key = (half, round(radius, 2))
    g = _GEOMETRY.get(key)
    if g is None:
        r = np.arange(-half, half + 1, dtype=np.float32)
        yy, xx = np.meshgrid(r, r, indexing="ij")
        d2 = xx**2 + yy**2
        core = d2 <= max(0.5 * radius, 1.0) ** 2
        # the body right around the dot: a ring 1-2.5 px outside its edge (closer than the
        # window's border, so a nearby edge of the object or another dot rarely enters it)
        border = (d2 >= (radius + 1.0) ** 2) & (d2 <= (radius + 2.5) ** 2)
        reach = radius + 1.5
        # sum of squared distances over the weighted disc (per axis): the noise geometry
        geo = float(np.sqrt(np.sum(xx[d2 <= reach**2] ** 2)))
        # [1, x, y] per pixel: one matrix product gives each dot's weight sum and moments;
        # with the disc of weighted pixels around the window's centre folded in
        coords = np.column_stack([np.ones(d2.size, np.float32), xx.ravel(), yy.ravel()])
        disc_coords = coords * (d2.ravel() <= reach * reach)[:, None]
        g = (xx.ravel(), yy.ravel(), d2.ravel(), np.flatnonzero(core), np.flatnonzero(border),
             ((yy.ravel()[border.ravel()] + half).astype(np.intp), (xx.ravel()[border.ravel()] + half).astype(np.intp)),
             reach, geo, coords, disc_coords)
        if len(_GEOMETRY) > 64:
            _GEOMETRY.clear()
        _GEOMETRY[key] = g
    last[:] = [half, radius, g]
    return g


_LAST_GEOMETRY: list = [None, None, None]  # half, radius and the geometry last asked for


def refine_centroids(
    images: Sequence[np.ndarray] | np.ndarray,
    which: np.ndarray,
    xy: np.ndarray,
    radius: float,
    spec: ColourSpec,
    *,
    luma: np.ndarray | None = None,
    masks: tuple[np.ndarray, int] | None = None,
) -> Centroids:
    """Sub-pixel, coverage-weighted centroids of M dots, measured together.

    Each dot is measured in a square window of ``ceil(radius + 3)`` px each
    side of its rounded starting position, cut out of ``images[which[m]]``.
    Every pixel's coverage (how much of it is dot rather than body, 0-1,
    :func:`tracker.colour.coverage_stack`) weights its position; pixels
    farther than ``radius + 1.5`` px from the (rounded) estimate get no
    weight, so a neighbouring dark object does not pull the centroid; when
    the weighted centroid lies more than a pixel from the start, it is
    measured once more around it.  The share of marker-like pixels on the ring around each
    dot is returned (``ring``).

    Parameters
    ----------
    images : sequence of ndarray (H, W, 3) uint8, or ndarray (K, S, S, 3)
        The images the dots lie in (e.g. the windows of :func:`window_blobs`,
        or ``[frame]``).
    which : ndarray (M,) int
        Image of each dot.
    xy : ndarray (M, 2)
        Starting estimates in px of their image.
    radius : float
        Dot radius, px.
    spec : ColourSpec
    luma : ndarray (M,) bool or None
        Weights from luma or from the whole colour difference, per dot
        (see :func:`tracker.colour.coverage_stack`); None: decided per dot.
    masks : (ndarray (K, Q, Q), int) or None
        The candidate masks of ``images`` (mode ``hsv``), starting at that
        offset in them, when already computed (:func:`centre_blobs`): the
        ring's marker-like share is read off them instead of recomputed.

    Returns
    -------
    Centroids

    Notes
    -----
    Centroid noise: with pixel noise ``s_n`` (grey levels; robust scale of
    the ring of body pixels 1-2.5 px outside the dot) and dot contrast ``C``,
    a pixel's coverage has noise ``s_n / |C|``; the weighted mean of
    positions then has, per axis, ``sigma = (s_n / |C|) * sqrt(sum dx^2) /
    sum(a)`` over the weighted disc.  This is the noise the image itself
    implies; the tracker combines it with the noise its rigid-fit residuals
    show (docs/theta-csv.md, ``theta_sd_deg``).
    """
    which = which.tolist() if isinstance(which, np.ndarray) else [int(w) for w in which]
    xyl = xy.tolist() if isinstance(xy, np.ndarray) else xy
    m = len(which)
    half = math.ceil(radius + 3)
    side = 2 * half + 1
    xx, yy, d2, core, border, (ring_dy, ring_dx), reach, geo, coords, disc_coords = _geometry(half, radius)
    if m == 0:
        z = np.zeros(0)
        return Centroids(np.zeros((0, 2)), z, z, np.zeros(0, bool), z)
    wins = np.empty((m, side, side, 3), np.uint8)
    cxl = [math.floor(x + 0.5) for x, _ in xyl]
    cyl = [math.floor(y + 0.5) for _, y in xyl]
    okl = [False] * m
    for j, (ix, iy, w) in enumerate(zip(cxl, cyl, which)):
        img = images[w]
        x0, y0 = ix - half, iy - half
        if x0 >= 0 and y0 >= 0 and x0 + side <= img.shape[1] and y0 + side <= img.shape[0]:
            wins[j] = img[y0:y0 + side, x0:x0 + side]
            okl[j] = True
    idx = [j for j in range(m) if okl[j]]
    if not idx:
        nan = np.full(m, np.nan)
        return Centroids(np.full((m, 2), np.nan), nan, nan.copy(), np.ones(m, bool), nan.copy())
    if len(idx) < m:
        wins = wins[idx]
        luma = None if luma is None else np.asarray(luma)[idx]
    k = len(idx)
    alpha, con, noise, lu = coverage_stack(wins, core, border, spec, luma=luma)
    a = alpha.reshape(k, side * side)
    n_ring = len(ring_dy)
    # another dot-like blob touching this one: ring pixels covered as fully as the dot itself
    # (a dot's own blur streak covers its ring only partly)
    strong = a.take(border, axis=1) > 0.75
    cx = [cxl[j] for j in idx]
    cy = [cyl[j] for j in idx]
    if not strong.any():  # the common case, a lone dot: nothing on its ring is covered that fully
        frac = np.zeros(k)
    elif spec.mode != "hsv":  # dark/light dots: as far from the body as the dot
        frac = strong.sum(axis=1) / n_ring
    elif masks is not None and _ring_in_masks(masks, cx, cy, half):
        # ... and of the markers' colour (from the masks already made): the ring's pixels, flat in the masks
        mk, mo = masks
        qm = mk.shape[1]
        base = [w * qm * qm + (y - half - mo) * qm + (x - half - mo) for x, y, w in zip(cx, cy, (which[j] for j in idx))]
        inmask = mk.take(np.add.outer(base, ring_dy * qm + ring_dx)) > 0
        frac = (inmask & strong).sum(axis=1) / n_ring
    else:
        rpx = wins.reshape(k, side * side, 3)[:, border]
        inmask = (candidate_mask(rpx.reshape(-1, 1, 3), spec, radius_px=radius) > 0).reshape(k, -1)
        frac = (inmask & strong).sum(axis=1) / n_ring
    # weights within radius + 1.5 of the window's centre (the rounded start); float32 throughout
    # (the comparisons with Python floats below are those of the float32 values, as NumPy's)
    mom = a @ disc_coords  # (k, 3): weight, sum a x, sum a y
    least = _least_weight(radius)
    ml = mom.tolist()
    if all(w >= least for w, _, _ in ml):
        s = mom[:, 0]
        e = mom[:, 1:] / mom[:, :1]
        good = None
    else:
        good = mom[:, 0] >= least
        s = np.where(good, mom[:, 0], 1.0)
        e = mom[:, 1:] / s[:, None]
    el = e.tolist()
    if any(abs(ex) > 1.0 or abs(ey) > 1.0 for ex, ey in el):
        # the centroid lies more than a pixel from the start: the disc around it, once more
        ex, ey = e[:, 0], e[:, 1]
        r2 = reach * reach
        ex32, ey32 = ex.astype(np.float32), ey.astype(np.float32)
        near = d2 - 2 * (ex32[:, None] * xx + ey32[:, None] * yy) <= (r2 - ex32 * ex32 - ey32 * ey32)[:, None]
        mom = (a * near) @ coords
        good = mom[:, 0] >= least
        s = np.where(good, mom[:, 0], 1.0)
        e = mom[:, 1:] / s[:, None]
        el = e.tolist()
    acon = np.abs(con)
    res = np.array([(x + ex, y + ey) for x, y, (ex, ey) in zip(cx, cy, el)])
    if good is None and all(v > TINY_F32 for v in acon.tolist()):
        sig = noise / acon * geo / s
    else:
        good = (np.ones(k, bool) if good is None else good) & (acon > 1e-6)
        sig = (noise / np.where(good, acon, 1.0)) * geo / s
        if not good.all():
            res[~good] = np.nan
            con = np.where(good, con, np.nan)
            sig = np.where(good, sig, np.nan)
    if k == m:
        return Centroids(res, con, sig, lu, frac)
    out = np.full((m, 2), np.nan)
    contrast, sigma, ring = np.full(m, np.nan), np.full(m, np.nan), np.full(m, np.nan)
    use = np.ones(m, bool)
    out[idx], contrast[idx], sigma[idx], use[idx], ring[idx] = res, con, sig, lu, frac
    return Centroids(out, contrast, sigma, use, ring)


def _least_weight(radius: float) -> float:
    """The smallest weight sum a measured dot has, as the float32 the weights are summed in (cached)."""
    v = _LEAST.get(radius)
    if v is None:
        if len(_LEAST) > 64:
            _LEAST.clear()
        v = _LEAST[radius] = float(np.float32(0.125 * np.pi * radius**2))
    return v


_LEAST: dict[float, float] = {}


def _ring_in_masks(masks, cx, cy, half) -> bool:
    """Do all the dots' windows (centres ``cx``, ``cy``, half side ``half``) lie inside the given masks?"""
    mk, mo = masks
    lo, hi = half + mo, mk.shape[1] - half - 1 + mo
    return lo <= min(cx) and max(cx) <= hi and lo <= min(cy) and max(cy) <= hi


def refine_centroid(
    frame: np.ndarray,
    xy: np.ndarray,
    radius: float,
    spec: ColourSpec,
) -> tuple[float, float] | None:
    """Sub-pixel, coverage-weighted centroid of one dot (see :func:`refine_centroids`).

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
    c = refine_centroids([frame], np.zeros(1, np.intp), np.asarray(xy, np.float64).reshape(1, 2), radius, spec)
    if np.isnan(c.xy[0, 0]):
        return None
    return float(c.xy[0, 0]), float(c.xy[0, 1])
