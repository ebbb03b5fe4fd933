"""The marker pattern as a rigid body: finding it, fitting its rotation.

Angles follow docs/conventions.md: counter-clockwise on screen positive, so
image coordinates (y down) are turned into math coordinates (y up) before any
``atan2``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from rotrack.tracker.detect import Blobs

__all__ = ["rigid_fit", "rigid_fit_residuals", "rotation_matrix", "find_pattern", "find_patterns", "order_along_line"]


def rigid_fit(ref: np.ndarray, cur: np.ndarray) -> tuple[float, np.ndarray, float]:
    """Least-squares rigid transform (rotation + translation) from ``ref`` to ``cur``.

    Closed-form 2-D Procrustes (no scale): the rotation maximising
    ``sum(cur_c · R ref_c)``.

    Parameters
    ----------
    ref, cur : ndarray, shape (N, 2)
        Corresponding points in image px (y down), N >= 2.

    Returns
    -------
    theta_rad : float
        Rotation, counter-clockwise on screen positive, in (-pi, pi].
    t : ndarray (2,)
        Translation: ``cur ≈ R ref + t`` in image px.
    rms_px : float
        Root-mean-square residual distance, px.

    Examples
    --------
    >>> ref = np.array([[0.0, 0.0], [10.0, 0.0]])
    >>> cur = np.array([[5.0, 5.0], [5.0, -5.0]])   # pointing up on screen
    >>> float(round(np.degrees(rigid_fit(ref, cur)[0]), 6))
    90.0
    """
    theta, t, res = rigid_fit_residuals(ref, cur)
    return theta, t, float(np.sqrt(np.mean(res[:, 0] ** 2 + res[:, 1] ** 2)))


def rigid_fit_residuals(ref: np.ndarray, cur: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """:func:`rigid_fit` with the residual vectors ``cur - (R ref + t)``, shape (N, 2), px."""
    ref = np.asarray(ref, np.float64)
    cur = np.asarray(cur, np.float64)
    rc, cc = ref.mean(0), cur.mean(0)
    a, b = ref - rc, cur - cc
    # math coords (y up): a' = (ax, -ay), b' = (bx, -by)
    s_cos = float(np.sum(a * b))
    s_sin = float(np.sum(a[:, 1] * b[:, 0] - a[:, 0] * b[:, 1]))
    theta = math.atan2(s_sin, s_cos)
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, s], [-s, c]])  # CCW on screen, in image coords
    return theta, cc - rot @ rc, b - a @ rot.T


def rotation_matrix(theta_rad: float) -> np.ndarray:
    """2x2 matrix rotating image-px vectors by ``theta_rad`` CCW on screen."""
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    return np.array([[c, s], [-s, c]])


def order_along_line(xy: np.ndarray) -> np.ndarray:
    """Indices ordering (nearly) collinear points along their principal axis.

    Which end comes first is arbitrary (the sign of the SVD axis); the order
    only has to be consistent within one run.
    """
    c = xy - xy.mean(0)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    return np.argsort(c @ vt[0])


def find_pattern(blobs: Blobs, **options) -> np.ndarray | None:
    """The marker pattern in a first frame: the best group of :func:`find_patterns` (same options), or None.

    Returns
    -------
    ndarray of int or None
        Indices into ``blobs`` ordered along the stick, or None if no group
        of >= 2 (or exactly ``n_dots``) dots exists.
    """
    groups = find_patterns(blobs, **{**options, "max_ties": 0})
    return groups[0] if groups else None


def find_patterns(
    blobs: Blobs,
    *,
    n_dots: int | None = None,
    max_span_px: float,
    line_tol: float = 0.06,
    max_radius_ratio: float = 1.8,
    max_candidates: int = 40,
    max_ties: int = 5,
) -> list[np.ndarray]:
    """The groups of blobs that could be the marker pattern in a first frame: the best and those tied with it.

    The pattern is a centre dot and the dots on the indicating stick: 2..N
    dots of similar size on one straight line.  Every pair of similar-sized
    candidates defines a line; the candidates within ``line_tol`` × the
    pair's distance of it (and of similar size) join it.  The largest such
    group wins (``n_dots`` fixes its size), then the group of the most
    similar sizes (log-radius spread to 0.1).  Red fingers, tape and cables
    never reach this stage (see :class:`tracker.detect.BlobGate`).

    Groups with as many dots and sizes as uniform as the best are *tied*
    with it: the frame alone cannot tell them apart (e.g. a centre dot, its
    stick dot and a look-alike at the stick dot's distance form three
    equally good two-dot patterns); they come after it, the most compact
    first (the best is the most compact of all).

    Parameters
    ----------
    blobs : Blobs
        Gated candidates of one frame.
    n_dots : int or None
        Number of dots in the pattern, if known.
    max_span_px : float
        Largest distance between two dots of the pattern, px.
    line_tol : float
        Perpendicular tolerance relative to the pair distance.
    max_radius_ratio : float
        Largest ratio between two pattern dots' radii.
    max_candidates : int
        Only the roundest candidates are considered (bounded cost).
    max_ties : int
        At most this many tied groups besides the best one.

    Returns
    -------
    list of ndarray of int
        Each: indices into ``blobs`` ordered along the stick; the best group
        first; empty when there is no group of >= 2 (or exactly ``n_dots``)
        dots.
    """
    m = len(blobs)
    if m < 2:
        return []
    cand = np.argsort(blobs.elongation)[:max_candidates]
    xy, rad = blobs.xy[cand], blobs.radius[cand]
    found: list[tuple[tuple, np.ndarray]] = []
    seen: set[tuple[int, ...]] = set()
    for i, j in itertools.combinations(range(len(cand)), 2):
        ratio = max(rad[i], rad[j]) / min(rad[i], rad[j])
        d = xy[j] - xy[i]
        dist = float(np.hypot(*d))
        if ratio > max_radius_ratio or dist > max_span_px or dist < 2.5 * (rad[i] + rad[j]):
            continue
        u = d / dist
        rel = xy - xy[i]
        perp = np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])
        along = rel @ u
        rmin, rmax = min(rad[i], rad[j]), max(rad[i], rad[j])
        members = np.flatnonzero(
            (perp <= line_tol * dist)
            & (rad <= rmax * max_radius_ratio / ratio)
            & (rad >= rmin / (max_radius_ratio / ratio))
            & (along >= along.min())
        )
        sel = members[np.argsort(along[members])]
        # keep a contiguous run whose span fits max_span_px and contains i and j
        sel = sel[(along[sel] >= along[sel].max() - max_span_px) & (along[sel] <= along[i] + max_span_px)]
        # dots of one pattern do not overlap: drop members closer than 2 radii to a neighbour
        key_t = tuple(sorted(int(k) for k in sel))
        if key_t in seen or i not in key_t or j not in key_t:
            continue
        seen.add(key_t)
        k = len(sel)
        if n_dots is not None and k != n_dots:
            if k < n_dots:
                continue
            # too many: keep the n_dots whose sizes agree best with i and j
            sel = sel[np.argsort(np.abs(np.log(rad[sel] / np.sqrt(rad[i] * rad[j]))))[:n_dots]]
            sel = np.sort(sel)
            k = n_dots
        spread = float(np.std(np.log(rad[sel])))
        span = float(np.ptp(along[sel]))
        # sizes within ~10 % count as equal (small dots' radii are quantised by their pixels)
        key = (k, -round(spread, 1), -span)
        found.append((key, sel))
    if not found:
        return []
    found.sort(key=lambda e: e[0], reverse=True)
    top = found[0][0][:2]
    out = []
    for key, sel in found:
        if key[:2] != top or len(out) > max_ties:
            break
        if tuple(sorted(int(k) for k in sel)) in {tuple(sorted(int(k) for k in g)) for g in out}:
            continue
        out.append(sel)
    groups = [cand[sel] for sel in out]
    return [idx[order_along_line(blobs.xy[idx])] for idx in groups]
