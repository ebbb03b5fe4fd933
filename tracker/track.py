"""Streaming rigid-pattern tracker: θ(t) of the marker pattern, frame by frame.

θ is the in-image rotation of the pattern relative to the first tracked
frame, degrees, counter-clockwise on screen positive, unwrapped (see
docs/conventions.md).  ``time_s`` is the video's presentation time.

A frame is ``tracked`` only when its measurement agrees with the pattern and
with the motion (docs/tracking.md):

1. **prediction**: θ and the pattern's centroid extrapolated by a straight
   line through the last (up to 3) *verified* frames;
2. **measurement**: only a small window around each predicted dot is
   converted and searched (all windows in one pass,
   :func:`tracker.detect.window_blobs`); each dot takes the nearest blob in
   its gate whose size and contrast match that dot's own; sub-pixel centroids
   (:func:`tracker.detect.refine_centroids`);
3. **geometry**: a rigid fit of the reference pattern to the dots seen
   (>= 2); its residual must be within the noise the pattern has shown;
4. **motion**: θ and the centroid must lie within a gate around the
   prediction: ``gate_sigmas`` x the prediction's noise plus what a change
   of velocity of at most ``max_spin_jump_deg_s`` (``max_speed_jump_spans_s``
   for the centroid) since the last verified frame can explain;
5. **uncertainty**: ``theta_sd_deg`` (θ's standard deviation implied by the
   centroid noise and the pattern's geometry) must be <= ``max_theta_sd_deg``.

A measurement that fits the pattern but jumps (fails 4) is not believed: it
becomes a *candidate* that is accepted only if the next frames follow it
with a motion that starts from the velocity the jump implies
(``verify_frames`` frames in all); a lone spike or a look-alike that stays
put never is.  After a loss longer than ``max_gap_frames`` the whole frame is
searched again and a pattern found there is confirmed the same way over
``confirm_frames`` frames.  When several patterns fit the first frame
equally well (``FoundPattern.tied``: a look-alike at a dot's distance), each
is followed by a tracker of its own until the motion tells them apart (the
one that turns as a rigid pattern is the object); its frames since then
become this tracker's.  Runs of at most ``max_gap_frames`` lost frames
between two verified frames are filled by linear interpolation
(``interpolated``); nothing else is ever invented, and velocities come from
verified frames only.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import cv2
import numpy as np

from rotrack.errors import InputError
from rotrack.validate import check_number, check_type, show
from rotrack.tracker.colour import PRESETS, ColourSpec
from rotrack.tracker.detect import BlobGate, centre_blobs, find_blobs, refine_centroids, window_blobs
from rotrack.tracker.pattern import find_pattern, find_patterns, rigid_fit, rotation_matrix
from rotrack.tracker.series import FrameLog, TrackSummary, run_frames, summarise
from rotrack.tracker.video import Frame, VideoReader

if TYPE_CHECKING:  # pandas is imported only when the table is built
    import pandas as pd

__all__ = ["TrackParams", "TRACK_OPTIONS", "MANIFEST_KEYS", "PatternTracker", "FoundPattern", "find_pattern_in_image", "track_video",
           "set_decode_threads", "GATES"]

#: The gates a measurement can fail, as counted in the summary and track.json.
GATES = ("geometry", "appearance", "motion", "uncertainty", "unverified", "unconfirmed", "ambiguous", "damaged")

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class TrackParams:
    """Tracker settings.

    Parameters
    ----------
    colour : ColourSpec
        Marker appearance (default: the ``red`` preset).  A colour learned by
        ``rotrack calibrate colour`` carries the dot radius, which then sets
        the radius limits used to find the pattern.
    roi : (x, y, w, h) or None
        Only this region of the frame is ever searched, px.
    n_dots : int or None
        Number of dots in the pattern (centre dot included); None: the
        largest collinear group found on the first frame.
    min_radius_px, max_radius_px : float or None
        Dot radius limits for finding the pattern, px.  ``max_radius_px``
        None: 4 % of the frame's short side (at least 6 px).  Once found,
        each dot is gated to its own size (``size_ratio``).
    max_elongation, min_fill : float
        Shape limits (see :class:`tracker.detect.BlobGate`).
    max_span_px : float or None
        Largest distance between pattern dots; None: 60 % of the short side.
    max_residual_px : float
        Upper bound of the rigid-fit residual gate, px.  The gate itself is
        ``gate_sigmas`` x the residual the pattern's centroid noise implies,
        at least ``min_residual_px``.
    min_residual_px : float
        Lower bound of the residual gate, px.
    max_gap_frames : int
        Longest run of lost frames filled by interpolation (0 disables
        interpolation); also the longest loss the motion model bridges.
    reacquire_every : int
        Once lost for longer than ``max_gap_frames``, the whole frame (or
        roi) is searched only every this many frames (bounded cost after
        the object has flown out of view).
    confirm_frames : int
        A pattern found by a whole-frame search (first found, or after a long
        loss) is accepted only once it has been followed on this many
        consecutive frames (including the first); otherwise its frames stay
        ``lost``.  Guards against a passing hand or a cable forming a
        dot-like pair for an instant.  On the first find, a video that ends
        during the confirmation keeps its frames.
    verify_frames : int
        A measurement that fits the pattern but jumps (outside the motion
        gate) is accepted only when it and the next frames, this many in
        all, follow one motion that starts from the velocity the jump
        implies.
    gate_sigmas : float
        Width of the geometry and motion gates in standard deviations of
        the measurement noise.
    max_spin_jump_deg_s : float
        Largest change of angular velocity the motion gate accepts at one
        frame without verification, deg/s (the gate allows
        ``max_spin_jump_deg_s x dt`` degrees beyond the noise, ``dt`` the
        time since the last verified frame; it widens to 1.5 x the largest
        change of angular velocity seen over the last 10 verified frames).
    max_speed_jump_spans_s : float
        The same for the centroid, in pattern spans (largest distance
        between its dots) per second.
    max_theta_sd_deg : float
        Frames whose θ uncertainty ``theta_sd_deg`` exceeds this are not
        ``tracked``, degrees.
    reacquire_speed_deg_s : float
        After a loss longer than ``max_gap_frames``, a pattern found again is
        taken for the object only if turning there from the last verified
        angle needs an average speed of at most this, or of twice the
        fastest verified speed so far if that is larger, deg/s.
    size_ratio : float
        A dot's blob radius must be within ``[r / size_ratio - 0.75,
        r * size_ratio + 0.75]`` px of that dot's own radius ``r``.
    contrast_ratio : float
        A dot's contrast to the body (luma, signed) must be within
        ``[1 / contrast_ratio, contrast_ratio]`` x that dot's own.
    point_map : callable or None
        Maps measured dot positions, image px ``(N, 2)``, to the object's
        plane (e.g. ``calibration.plane.PlaneMap.apply``: lens undistortion
        then a homography).  θ is then the rotation of the pattern *in that
        plane* (same handedness as the image, so CCW on screen stays
        positive); detection, gating and the residual stay in image px.
        None: θ in the image.
    """

    colour: ColourSpec = field(default_factory=lambda: PRESETS["red"])
    roi: tuple[int, int, int, int] | None = None
    n_dots: int | None = None
    min_radius_px: float = 2.0
    max_radius_px: float | None = None
    max_elongation: float = 2.2
    min_fill: float = 0.7
    max_span_px: float | None = None
    max_residual_px: float = 2.0
    min_residual_px: float = 0.5
    max_gap_frames: int = 6
    reacquire_every: int = 5
    confirm_frames: int = 10
    verify_frames: int = 3
    gate_sigmas: float = 4.0
    max_spin_jump_deg_s: float = 90.0
    max_speed_jump_spans_s: float = 1.0
    max_theta_sd_deg: float = 1.0
    reacquire_speed_deg_s: float = 90.0
    size_ratio: float = 1.6
    contrast_ratio: float = 2.0
    point_map: Callable[[np.ndarray], np.ndarray] | None = None

    def __post_init__(self) -> None:
        # Fields are named as fields; the CLI and the manifest rename them to
        # their option / key with rotrack.validate.named (TRACK_OPTIONS, MANIFEST_KEYS).
        check_type("colour", self.colour, ColourSpec, "a ColourSpec (e.g. parse_colour('red'))")
        object.__setattr__(self, "verify_frames",
                           check_number("verify_frames", self.verify_frames, integer=True, ge=1, le=1e9))
        for name in ("min_residual_px", "gate_sigmas", "max_spin_jump_deg_s", "max_speed_jump_spans_s",
                     "max_theta_sd_deg", "reacquire_speed_deg_s"):
            object.__setattr__(self, name, float(check_number(name, getattr(self, name), gt=0)))
        for name in ("size_ratio", "contrast_ratio"):
            object.__setattr__(self, name, float(check_number(name, getattr(self, name), gt=1)))
        if self.roi is not None:
            roi = self.roi
            if isinstance(roi, (str, bytes)) or not hasattr(roi, "__len__") or len(roi) != 4:
                raise InputError(f"roi = {show(roi)} is invalid: expected (x, y, w, h) in px")
            x, y = (check_number("roi", v, integer=True, ge=-1e5, le=1e5) for v in roi[:2])
            w, h = (check_number("roi", v, integer=True, gt=0, le=1e5) for v in roi[2:])
            object.__setattr__(self, "roi", (x, y, w, h))
        if self.n_dots is not None:
            object.__setattr__(self, "n_dots", check_number("n_dots", self.n_dots, integer=True, ge=2, le=1000))
        for name, lo in (("min_radius_px", 0.0), ("max_radius_px", 0.0), ("max_span_px", 0.0)):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, float(check_number(name, v, gt=lo, le=1e5, unit="px")))
        object.__setattr__(self, "max_elongation", float(check_number("max_elongation", self.max_elongation, ge=1)))
        object.__setattr__(self, "min_fill", float(check_number("min_fill", self.min_fill, gt=0, le=1)))
        object.__setattr__(self, "max_residual_px",
                           float(check_number("max_residual_px", self.max_residual_px, gt=0, unit="px")))
        object.__setattr__(self, "max_gap_frames",
                           check_number("max_gap_frames", self.max_gap_frames, integer=True, ge=0, le=1e9))
        object.__setattr__(self, "reacquire_every",
                           check_number("reacquire_every", self.reacquire_every, integer=True, ge=1, le=1e9))
        object.__setattr__(self, "confirm_frames",
                           check_number("confirm_frames", self.confirm_frames, integer=True, ge=1, le=1e9))
        if self.point_map is not None and not callable(self.point_map):
            raise InputError(f"point_map = {show(self.point_map)} is invalid: expected a function (N, 2) -> (N, 2) or None")


#: TrackParams field -> the ``rotrack track`` option that sets it (for messages, see rotrack.validate.named).
TRACK_OPTIONS = {"colour": "--colour", "roi": "--roi", "n_dots": "--dots", "max_gap_frames": "--max-gap"}
#: TrackParams field -> the experiment.toml key that sets it.
MANIFEST_KEYS = {"colour": "[markers] colour", "roi": "[markers] roi", "n_dots": "[markers] dots"}


def _wrap(a: float) -> float:
    return (a + math.pi) % _TWO_PI - math.pi


def _acquisition_gate(params: TrackParams, width: int, height: int) -> BlobGate:
    """The blob gate of the whole-frame pattern search (the learned dot radius narrows it)."""
    short = min(width, height)
    max_r = params.max_radius_px or max(6.0, 0.04 * short)
    min_r = params.min_radius_px
    r = getattr(params.colour, "radius_px", None)
    if r:
        min_r = min(min_r, max(1.0, 0.6 * r))
        if params.max_radius_px is None:
            max_r = min(max_r, 1.8 * r + 1.0)
    return BlobGate(min_r, max(max_r, min_r + 0.5), params.max_elongation, params.min_fill)


@dataclass(frozen=True)
class FoundPattern:
    """The marker pattern as a whole-frame search finds it in one image.

    Attributes
    ----------
    xy : ndarray (N, 2)
        Sub-pixel dot centres along the stick, px.
    radius_px : ndarray (N,)
        The dots' blob radii, px.
    contrast : ndarray (N,)
        The dots' contrast to the body (see :class:`tracker.detect.Centroids`).
    sigma_px : ndarray (N,)
        Centroid noise implied by the image, px.
    luma : ndarray (N,) bool
        Whether each dot is measured in luma (else by its colour difference).
    ring : ndarray (N,)
        Marker-like share of the ring around each dot (see
        :class:`tracker.detect.Centroids`).
    n_candidates : int
        Blobs that passed the colour, size and shape gates in the image.
    tied : tuple of FoundPattern
        Other patterns that fit the image equally well (as many dots, sizes
        as uniform: e.g. a look-alike at the stick dot's distance from the
        centre dot), the most compact first.  The image alone cannot tell
        them apart; the tracker follows them all until the motion does
        (docs/tracking.md).  Empty when the pattern is unambiguous.
    """

    xy: np.ndarray
    radius_px: np.ndarray
    contrast: np.ndarray
    sigma_px: np.ndarray
    luma: np.ndarray
    ring: np.ndarray
    n_candidates: int
    tied: tuple["FoundPattern", ...] = ()

    def __len__(self) -> int:
        return len(self.xy)


def _find(bgr: np.ndarray, offset: tuple[int, int], params: TrackParams, gate: BlobGate, max_span: float,
          n_dots: int | None) -> tuple[FoundPattern | None, int]:
    """The whole-region search: the best pattern, with the ones tied with it in ``tied``; and the blob count."""
    blobs = find_blobs(bgr, params.colour, gate, offset_xy=offset)
    groups = find_patterns(blobs, n_dots=n_dots, max_span_px=max_span)
    if not groups:
        return None, len(blobs)
    if n_dots is None and len(groups[0]) >= 3:
        groups = groups[:1] + _mirrored(blobs.xy, groups[0]) + groups[1:]
    off = np.asarray(offset, np.float64)
    uniq = np.unique(np.concatenate(groups))
    where = {int(u): k for k, u in enumerate(uniq)}
    r = float(np.median(blobs.radius[groups[0]]))
    c = refine_centroids([bgr], np.zeros(len(uniq), np.intp), blobs.xy[uniq] - off, r, params.colour)
    out = []
    for idx in groups:
        k = np.array([where[int(i)] for i in idx], np.intp)
        good = ~np.isnan(c.xy[k, 0])
        if good.sum() < 2 or (n_dots is not None and not good.all()):
            continue
        k = k[good]
        out.append(FoundPattern(c.xy[k] + off, blobs.radius[idx][good], c.contrast[k], c.sigma_px[k], c.luma[k],
                                c.ring[k], len(blobs)))
    if not out:
        return None, len(blobs)
    return replace(out[0], tied=tuple(out[1:])), len(blobs)


def _mirrored(xy: np.ndarray, group: np.ndarray, tol_px: float = 2.0) -> list[np.ndarray]:
    """The group without an end dot that mirrors another dot of it about an inner dot (within ``tol_px``).

    A look-alike opposite a stick dot, at its distance from the centre dot,
    lies on the stick's line: it joins the pattern as one more collinear
    dot.  When an end dot is as far from an inner dot as a dot on that
    inner dot's other side, the group without that end is as good a pattern
    (the tracker lets the motion decide, and prefers the group whose dots
    all fit).  ``group`` is ordered along its line.
    """
    p = xy[group]
    k = len(group)
    out = []
    for end, inner in ((0, range(1, k - 1)), (k - 1, range(k - 2, 0, -1))):
        for j in inner:
            d_end = float(np.hypot(*(p[end] - p[j])))
            other = range(j + 1, k) if end == 0 else range(0, j)
            if any(abs(float(np.hypot(*(p[o] - p[j]))) - d_end) <= tol_px for o in other):
                out.append(np.delete(group, end))
                break
    return out


#: Tied patterns are ordered by the indicating stick when the best one's :func:`stick_contrast` exceeds every
#: other's by this many grey levels (and its own noise by 4x); else the acquisition's order stands.
STICK_MARGIN = 15.0


def stick_contrast(grey: np.ndarray, xy: np.ndarray, radius_px: float) -> tuple[float, float]:
    """How much the image between a pattern's consecutive dots differs from the image beside it.

    The dots sit on an indicating stick: between a centre dot and a stick
    dot the image shows the stick, between a dot and a look-alike printed
    beside it the object's body.  For each consecutive pair of ``xy`` the
    middle 60 % of the segment between them (outside both dots) is sampled
    every pixel, and so are the two lines parallel to it ``2.5 radius + 2``
    px to either side; the contrast is the mean over the pairs of
    ``|mean(segment) - mean(sides)|``.

    Parameters
    ----------
    grey : ndarray (H, W) uint8 or float
        Luma of the image (or of a box of it; ``xy`` in its px).
    xy : ndarray (N, 2)
        The dots, ordered along the pattern, px.
    radius_px : float
        The dots' radius, px.

    Returns
    -------
    (contrast, noise) : float, float
        Grey levels; ``noise`` is the standard error of ``contrast`` from the
        spread of the sampled pixels.  ``(nan, nan)`` when no segment is
        long enough (dots closer than ~4 radii) or leaves the image.
    """
    h, w = grey.shape[:2]
    img = np.ascontiguousarray(grey, np.float32)
    off = 2.5 * radius_px + 2.0
    vals, noise = [], []
    for a, b in zip(xy[:-1], xy[1:]):
        d = b - a
        length = float(np.hypot(d[0], d[1]))
        u = d / max(length, 1e-9)
        inner = length - 2.0 * (radius_px + 2.0)
        if inner < 4.0:
            continue
        s0 = radius_px + 2.0 + 0.2 * inner
        n = max(int(0.6 * inner), 3)
        ts = s0 + np.arange(n) * (0.6 * inner / n)
        pts = a[None, :] + ts[:, None] * u[None, :]
        nrm = np.array([-u[1], u[0]])
        lines = [pts, pts + off * nrm, pts - off * nrm]
        if any(((q < 0) | (q > [w - 1, h - 1])).any() for q in lines):
            continue
        samp = [cv2.remap(img, q[:, 0].astype(np.float32).reshape(1, -1),
                          q[:, 1].astype(np.float32).reshape(1, -1), cv2.INTER_LINEAR).ravel() for q in lines]
        side = np.concatenate(samp[1:])
        vals.append(abs(float(samp[0].mean()) - float(side.mean())))
        noise.append(math.hypot(float(samp[0].std()) / math.sqrt(samp[0].size), float(side.std()) / math.sqrt(side.size)))
    if not vals:
        return math.nan, math.nan
    return float(np.mean(vals)), float(math.sqrt(sum(v * v for v in noise)) / len(noise))


def _stick_order(frame: Frame, cands: list[FoundPattern]) -> list[int] | None:
    """Indices of ``cands`` with the one along the indicating stick first, or None when the stick does not decide."""
    allxy = np.concatenate([f.xy for f in cands])
    r = float(np.median(np.concatenate([f.radius_px for f in cands])))
    pad = int(math.ceil(2.5 * r + 6))
    x0, y0 = (int(v) for v in np.floor(allxy.min(axis=0)) - pad)
    x1, y1 = (int(v) for v in np.ceil(allxy.max(axis=0)) + pad + 1)
    x0, y0 = max(x0, 0), max(y0, 0)
    grey = cv2.cvtColor(np.ascontiguousarray(frame.bgr((x0, y0, x1, y1))), cv2.COLOR_BGR2GRAY)
    ev = [stick_contrast(grey, f.xy - [x0, y0], r) for f in cands]
    c = np.array([e[0] for e in ev])
    if not np.isfinite(c).all():
        return None
    order = [int(i) for i in np.argsort(-c, kind="stable")]
    best, second = c[order[0]], c[order[1]]
    if best - second < max(STICK_MARGIN, 4.0 * ev[order[0]][1]):
        return None
    return order


def find_pattern_in_image(bgr: np.ndarray, params: TrackParams = TrackParams()) -> FoundPattern | None:
    """The tracker's whole-frame pattern search on one image (what ``track`` does on its first frame).

    Same gates as :class:`PatternTracker` uses before the pattern is known
    (``params.roi``, ``n_dots``, radius, shape and span limits, the colour's
    learned radius); ``rotrack calibrate colour`` reports its result.

    Parameters
    ----------
    bgr : ndarray (H, W, 3) uint8
        The frame.
    params : TrackParams

    Returns
    -------
    FoundPattern or None
        None when no pattern of >= 2 dots (or exactly ``n_dots``) is there.
    """
    h, w = bgr.shape[:2]
    x0, y0, x1, y1 = 0, 0, w, h
    if params.roi is not None:
        rx, ry, rw, rh = params.roi
        x0, y0, x1, y1 = max(rx, 0), max(ry, 0), min(rx + rw, w), min(ry + rh, h)
    gate = _acquisition_gate(params, w, h)
    span = params.max_span_px or 0.6 * min(w, h)
    found, _ = _find(bgr[y0:y1, x0:x1], (x0, y0), params, gate, span, params.n_dots)
    return found


def _procrustes(ref, cur, idx):
    """2-D least-squares rotation of points ``ref[i]`` onto ``cur[i]``, ``i`` in ``idx`` (lists of pairs).

    Returns θ (rad, CCW on screen), cos θ, sin θ and the centred points
    (lists of pairs).  Plain Python: the same closed form as
    :func:`tracker.pattern.rigid_fit`, without NumPy's per-call overhead.
    """
    k = len(idx)
    rx = ry = ux = uy = 0.0
    for i in idx:
        r, c = ref[i], cur[i]
        rx += r[0]
        ry += r[1]
        ux += c[0]
        uy += c[1]
    rx, ry, ux, uy = rx / k, ry / k, ux / k, uy / k
    acc = [(ref[i][0] - rx, ref[i][1] - ry) for i in idx]
    bcc = [(cur[i][0] - ux, cur[i][1] - uy) for i in idx]
    s_cos = s_sin = 0.0
    for (ax, ay), (bx, by) in zip(acc, bcc):
        s_cos += ax * bx + ay * by
        s_sin += ay * bx - ax * by
    th = math.atan2(s_sin, s_cos)
    return th, math.cos(th), math.sin(th), acc, bcc


class _Meas:
    """One frame's measurement of the pattern (internal; ``offset``: [[dx, dy]] per dot, px)."""

    __slots__ = ("theta", "c", "xy", "used", "res", "sd", "sigma", "contrast", "radius", "rv", "offset", "others",
                 "ring")

    def __init__(self, theta, c, xy, used, res, sd, sigma, contrast, radius, rv, offset):
        self.theta, self.c, self.xy, self.used, self.res = theta, c, xy, used, res
        self.sd, self.sigma, self.contrast, self.radius = sd, sigma, contrast, radius
        self.rv, self.offset = rv, offset
        self.others = ()
        self.ring = None


class _Candidate:
    """A pattern seen on consecutive frames that is not yet believed (internal).

    ``entries``: (log position, frame index, t, measurement); ``need``: how
    many entries accept it; ``v0``: (ω, vx, vy) implied by the jump from
    the last verified pose (None: start at rest).
    """

    __slots__ = ("entries", "need", "v0", "kind")

    def __init__(self, need: int, v0, kind: str) -> None:
        self.entries: list = []
        self.need, self.v0, self.kind = need, v0, kind


class PatternTracker:
    """Frame-by-frame tracker of one rigid marker pattern (state: the verified poses).

    Parameters
    ----------
    params : TrackParams
    frame_size : (width, height)
        Size of every frame, px.
    source : str
        Name used in error messages (the video's path).
    fps : float or None
        The video's nominal frame rate: the time step used where frame times
        do not increase (default 30).

    Notes
    -----
    Feed frames in order with :meth:`update`; collect the table with
    :meth:`table`.  Per-frame cost is bounded by the windows around the
    predicted dots once the pattern has been found.
    """

    def __init__(self, params: TrackParams, frame_size: tuple[int, int], *, source: str = "video",
                 fps: float | None = None) -> None:
        self.params = params
        self.width, self.height = int(frame_size[0]), int(frame_size[1])
        self.source = source
        self._dt_nominal = 1.0 / fps if fps and fps > 0 and math.isfinite(fps) else 1.0 / 30.0
        short = min(self.width, self.height)
        self._max_span = params.max_span_px or 0.6 * short
        self._acq_gate = _acquisition_gate(params, self.width, self.height)
        x0, y0, x1, y1 = 0, 0, self.width, self.height
        if params.roi is not None:
            rx, ry, rw, rh = params.roi
            if rx < 0 or ry < 0 or rx + rw > self.width or ry + rh > self.height:
                raise InputError(
                    f"--roi: {rx},{ry},{rw},{rh} is outside the {self.width}x{self.height} frame of {source}"
                )
            x0, y0, x1, y1 = rx, ry, rx + rw, ry + rh
        self._bounds = (x0, y0, x1, y1)
        self._ns = float(params.gate_sigmas)
        self._spin_jump = math.radians(params.max_spin_jump_deg_s)
        self._max_sd = math.radians(params.max_theta_sd_deg)
        self._reacq_speed = math.radians(params.reacquire_speed_deg_s)
        self._distractors: deque = deque(maxlen=32)  # (x, y) of look-alike blobs seen beside the pattern
        # pattern (set when first found)
        self.ref: np.ndarray | None = None  # (N, 2) px, first tracked frame
        self.radius = 0.0
        self.first_tracked: int | None = None
        self._confirm_left = 0
        # verified motion: (index, t, θ, cx, cy) of the last verified frames
        self._hist: deque = deque(maxlen=3)
        self._jumps: deque = deque(maxlen=10)  # recent significant changes of ω, rad/s
        self._lost_run = 0
        self._cand: _Candidate | None = None
        self.log = FrameLog()  # one row per frame
        self._reason: list[str] = []  # per row: the gate that rejected it ('' none)
        self._flags = (False, False)  # the current frame's damaged / time_estimated
        self._last_sd = 0.0
        # an ambiguous first find (FoundPattern.tied): one hypothesis tracker per pattern, until the motion decides
        self._hyps: list[PatternTracker] | None = None
        self._hyp_pos = 0  # log position of the frame they were found on
        self._hyp_split: dict = {}  # (id, id) of two of them -> first frame on which they measured different θ
        self._hyp_xy: list[np.ndarray] = []  # the tied patterns as found, px
        self._hyp_stick: PatternTracker | None = None  # the hypothesis along the indicating stick (_stick_order)
        self._is_hyp = False  # this tracker is one hypothesis of another: it never searches on its own
        #: One line each: what the tracker itself found doubtful (e.g. an ambiguity it could not decide).
        self.warnings: list[str] = []

    # ------------------------------------------------------------------ setup
    def _init_pattern(self, found: FoundPattern, index: int, t: float) -> None:
        xy = found.xy
        self.ref = xy.copy()
        n = len(xy)
        self._n = n
        self._ref_c = xy - xy.mean(0)
        self._a_len = np.hypot(self._ref_c[:, 0], self._ref_c[:, 1])
        self.radius = float(np.median(found.radius_px))
        self._rad_i = found.radius_px.astype(np.float64).copy()
        self._con_i = found.contrast.astype(np.float64).copy()
        self._luma_i = found.luma.copy()
        self._ring_i = np.nan_to_num(found.ring.astype(np.float64))
        self._span = float(max(np.max(np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))), 1.0))
        p = self.params
        rmax = float(self._rad_i.max())
        self._rmax = rmax
        self._track_gate = BlobGate(max(0.4 * float(self._rad_i.min()) / p.size_ratio, 0.6),
                                    p.size_ratio * rmax + 1.0,
                                    p.max_elongation + 0.8, max(p.min_fill - 0.15, 0.3))
        # a window holds every dot centred within the search radius, with the
        # ring its centroid is measured in (radius + 3 px); the dark/light
        # envelope filter needs 1.5 radii more on each side
        pad = int(math.ceil(max(self.radius, rmax) + 3)) + 1
        if p.colour.mode != "hsv":
            pad += int(math.ceil(1.5 * self._track_gate.max_radius_px))
        self._pad = pad
        self._max_half = int(max(4 * self._span, 40 + self._pad))
        self._ref_plane = self._to_plane(xy)
        span_img = np.linalg.norm(self._ref_c, axis=1).mean()
        span_pl = np.linalg.norm(self._ref_plane - self._ref_plane.mean(0), axis=1).mean()
        self._plane_scale = float(span_pl / span_img) if span_img > 0 else 1.0
        self._theta_plane = self._theta_img_last = 0.0
        self._sig2 = float(np.mean(found.sigma_px**2))
        # a collinear pattern (centre dot + stick dots): θ depends only on the noise across the
        # line, which its residuals measure separately (with 3+ dots) from the noise along it
        # (larger: the stick pulls each dot along the line)
        _, _, vt = np.linalg.svd(self._ref_c, full_matrices=False)
        self._across = (float(-vt[0, 1]), float(vt[0, 0]))
        off_line = np.abs(self._ref_c @ np.array(self._across))
        self._collinear = n >= 3 and float(off_line.max()) <= 0.05 * self._span
        self._sig2t = self._sig2
        self._res_ref = [(0.0, 0.0)] * n  # the pattern's recent residuals, in its own frame, px
        self._anchor = np.zeros((n, 2))  # measured minus rigid-model dot positions, last verified frame
        self._rv_last = [None] * n
        self._ref_pl = self._ref_plane.tolist()
        self._ref_im = xy.tolist()
        self._ref_im_c = self._ref_c.tolist()
        self._hist.clear()
        self._jumps.clear()
        self._fastest = 0.0  # fastest verified angular speed, rad/s
        self._hist.append((index, t, 0.0, float(xy[:, 0].mean()), float(xy[:, 1].mean())))
        a2 = (self._ref_c**2).sum(axis=1)
        self._last_sd = float(np.sqrt(np.sum(np.maximum(found.sigma_px**2, self._sig2) * a2)) / a2.sum())
        self._last_used = n  # dots used by the last verified frame

    def _to_plane(self, xy: np.ndarray) -> np.ndarray:
        if self.params.point_map is None:
            return xy
        return np.asarray(self.params.point_map(np.asarray(xy, np.float64)), np.float64).reshape(-1, 2)

    # ------------------------------------------------------------------ motion model
    def _dt(self, index: int, t: float, index0: int, t0: float) -> float:
        dt = t - t0
        if not (dt > 1e-6) or not math.isfinite(dt):  # broken timestamps: the nominal rate
            dt = max(index - index0, 1) * self._dt_nominal
        return dt

    def _predict(self, hist, index: int, t: float, v0=None):
        """Predicted (θ, cx, cy), noise factor of the prediction, speeds (ω, |v|) and dt since the last point."""
        i1, t1, th1, x1, y1 = hist[-1]
        dt = self._dt(index, t, i1, t1)
        m = len(hist)
        if m == 1:
            if v0 is None:
                return th1, x1, y1, 1.0, 0.0, 0.0, dt
            w, vx, vy = v0
            return th1 + w * dt, x1 + vx * dt, y1 + vy * dt, 2.0, abs(w), math.hypot(vx, vy), dt
        # straight line through the last points (times relative to the last one)
        ts = [0.0] * m
        for k in range(m - 1):
            ts[k] = -self._dt(i1, t1, hist[k][0], hist[k][1])
        tm = sum(ts) / m
        st = sum((q - tm) ** 2 for q in ts)
        ths = [h[2] for h in hist]
        xs = [h[3] for h in hist]
        ys = [h[4] for h in hist]
        thm, xm, ym = sum(ths) / m, sum(xs) / m, sum(ys) / m
        w = sum((q - tm) * (a - thm) for q, a in zip(ts, ths)) / st
        vx = sum((q - tm) * (a - xm) for q, a in zip(ts, xs)) / st
        vy = sum((q - tm) * (a - ym) for q, a in zip(ts, ys)) / st
        lev = 1.0 / m + (dt - tm) ** 2 / st
        return thm + w * (dt - tm), xm + vx * (dt - tm), ym + vy * (dt - tm), lev, abs(w), math.hypot(vx, vy), dt

    def _tolerances(self, lev: float, w: float, v: float, dt: float, k: int) -> tuple[float, float]:
        """Motion gate (θ rad, centroid px) for a prediction of noise factor ``lev`` made ``dt`` s ago."""
        ns = self._ns
        spin = max(self._spin_jump, 1.5 * max(self._jumps, default=0.0))
        tol_th = ns * self._last_sd * math.sqrt(1.0 + lev) + spin * dt
        sig_c = math.sqrt(2.0 * self._sig2 / max(k, 1))  # radial noise of the centroid
        tol_c = ns * sig_c * math.sqrt(1.0 + lev) + self.params.max_speed_jump_spans_s * self._span * dt
        return min(tol_th, math.radians(45.0)), tol_c

    # ------------------------------------------------------------------ measurement
    def _windows(self, frame: Frame, predl: list, half: int):
        """Equal-sized BGR windows around the predicted dots.

        Returns (stack (N, S, S, 3), origins [(x, y)] px, inside): ``inside``
        is None when every window lies within the search region (one
        conversion for all, :meth:`Frame.bgr_windows`), else a list of bools
        (windows at the region's edge are padded by replicating the edge; a
        window with less than 3 px inside is blank and not inside).
        """
        x0b, y0b, x1b, y1b = self._bounds
        s = 2 * half + 1
        orgl = [(math.floor(px + 0.5) - half, math.floor(py + 0.5) - half) for px, py in predl]
        if all(x0b <= ix and ix + s <= x1b and y0b <= iy and iy + s <= y1b for ix, iy in orgl):
            return frame.bgr_windows(orgl, s), orgl, None
        stack = np.empty((len(orgl), s, s, 3), np.uint8)
        inside = [True] * len(orgl)
        for i, (ix, iy) in enumerate(orgl):
            cx0, cy0, cx1, cy1 = max(ix, x0b), max(iy, y0b), min(ix + s, x1b), min(iy + s, y1b)
            if cx1 - cx0 < 3 or cy1 - cy0 < 3:
                stack[i] = 0
                inside[i] = False
                continue
            win = frame.bgr((cx0, cy0, cx1, cy1))
            if cx1 - cx0 == s and cy1 - cy0 == s:
                stack[i] = win
            else:  # at the frame (or roi) edge: replicate the edge into the rest of the window
                stack[i] = cv2.copyMakeBorder(np.ascontiguousarray(win), cy0 - iy, iy + s - cy1, cx0 - ix,
                                              ix + s - cx1, cv2.BORDER_REPLICATE)
        return stack, orgl, inside

    def _measure(self, frame: Frame, th_p: float, cx_p: float, cy_p: float, tol_th: float, tol_c: float,
                 scale: float, anchor) -> tuple[_Meas | None, str]:
        """Measure the pattern near a predicted pose; (measurement, '') or (None, reason).

        The dots are expected where the rigid model puts them plus their offset
        from it in ``anchor`` (the last verified frame, (N, 2) px), so that what
        is not rigid in the image (a tilted view, motion blur) is carried on.
        Plain Python for the handful of dots (NumPy's per-call overhead is the
        cost at this size); the pixels are handled in one pass for all windows.
        """
        p = self.params
        n = self._n
        co, si = math.cos(th_p), math.sin(th_p)
        anc = anchor.tolist() if isinstance(anchor, np.ndarray) else anchor
        # the rigid model turned by th_p (rotation_matrix), moved to the predicted centroid, plus the anchor
        predl = [(x * co + y * si + cx_p + ax, -x * si + y * co + cy_p + ay)
                 for (x, y), (ax, ay) in zip(self._ref_im_c, anc)]
        srch = [scale * (a * tol_th + tol_c) + 1.0 for a in self._a_len.tolist()]
        smax = max(srch)
        half = min(int(math.ceil(smax)) + self._pad, self._max_half)
        stack, orgl, inside = self._windows(frame, predl, half)
        sr = p.size_ratio
        rad_i = self._rad_i.tolist()
        # fast path: the candidate pixels around each predicted dot are that dot alone
        reach = int(math.ceil(smax + sr * self._rmax + 1.0))
        cblobs, unclear, mask, mo = centre_blobs(stack, p.colour, self._track_gate, reach=reach,
                                                 radius_px=self._track_gate.max_radius_px)
        others: list = []
        if not unclear:
            dots, bxy, brad, reason = [], [], [], ""
            for w, b in enumerate(cblobs):
                if b is None:
                    continue
                x, y, r = b
                if (inside is not None and not inside[w]) \
                        or math.hypot(x + orgl[w][0] - predl[w][0], y + orgl[w][1] - predl[w][1]) > srch[w]:
                    unclear = True  # a blob outside its gate: label the windows properly
                    break
                if not rad_i[w] / sr - 0.75 <= r <= rad_i[w] * sr + 0.75:
                    reason = "appearance"
                    continue
                dots.append(w)
                bxy.append((x, y))
                brad.append(r)
            else:
                if len(dots) < 2:
                    return None, reason
        if unclear:
            # something else is close to a dot (its pixels joined the dot's in the square, or
            # formed a blob of their own): label the windows properly
            pred, org, search = np.array(predl), np.array(orgl, np.intp), np.array(srch)
            inside_a = np.ones(n, bool) if inside is None else np.array(inside)
            blobs = window_blobs(stack, p.colour, self._track_gate, radius_px=self._track_gate.max_radius_px)
            if len(blobs) == 0:
                return None, ""
            win = blobs.window
            gx = blobs.xy[:, 0] + org[win, 0]
            gy = blobs.xy[:, 1] + org[win, 1]
            d = np.hypot(gx - pred[win, 0], gy - pred[win, 1])
            ri = self._rad_i[win]
            size_ok = (blobs.radius >= ri / sr - 0.75) & (blobs.radius <= ri * sr + 0.75)
            near = (d <= search[win]) & inside_a[win]
            ok = near & size_ok
            reason = "appearance" if (near & ~size_ok).any() else ""
            if not ok.any():
                return None, reason
            cand = np.flatnonzero(ok)
            order = cand[np.lexsort((d[cand], win[cand]))]
            wins = win[order]
            first = np.flatnonzero(np.r_[True, wins[1:] != wins[:-1]])
            chosen = order[first]  # nearest blob of each window that has one
            dots = win[chosen]
            if len(chosen) > 1 and self._overlap(pred, 2 * half + 1):
                chosen, dots = self._resolve(order, win, gx, gy, d, search, chosen, dots)
            if len(chosen) < 2:
                return None, reason
            bxy, brad = blobs.xy[chosen].tolist(), blobs.radius[chosen].tolist()
            dots = dots.tolist()
            # dot-like blobs beside the pattern: remembered if the frame is verified, in case
            # they later complete a false pattern
            rest = np.setdiff1d(np.flatnonzero(size_ok), chosen)
            others = list(zip(gx[rest].tolist(), gy[rest].tolist()))
        c = refine_centroids(stack, dots, bxy, self.radius, p.colour, luma=self._luma_i[dots],
                             masks=(mask, mo) if p.colour.mode == "hsv" else None)
        cr = p.contrast_ratio
        nan = math.nan
        xyl = [[nan, nan] for _ in range(n)]
        sigma, contrast, ring, radius = [nan] * n, [nan] * n, [nan] * n, [nan] * n
        k = 0
        cxy, con, sig, rng = c.xy.tolist(), c.contrast.tolist(), c.sigma_px.tolist(), c.ring.tolist()
        con_i, ring_i = self._con_i.tolist(), self._ring_i.tolist()
        for j, (i, r) in enumerate(zip(dots, brad)):
            q = con[j] / con_i[i]
            if not (1.0 / cr <= q <= cr):  # NaN fails too
                reason = "appearance"
                continue
            # crowded: more marker-like pixels on its ring than the dot has of its own -- a
            # look-alike touching it may pull it: left out
            if rng[j] - ring_i[i] > 0.12:
                reason = "appearance"
                continue
            xyl[i] = [cxy[j][0] + orgl[i][0], cxy[j][1] + orgl[i][1]]
            sigma[i], contrast[i], ring[i], radius[i] = sig[j], con[j], rng[j], r
            k += 1
        if k < 2:
            return None, reason
        m, why = self._fit(np.array(xyl), sigma, contrast, radius, th_p, ring, xyl=xyl)
        if m is not None:
            m.others = others
        return m, why

    @staticmethod
    def _overlap(pred: np.ndarray, side: int) -> bool:
        """Do any two windows of this side centred on ``pred`` overlap?"""
        n = len(pred)
        for i in range(n):
            for j in range(i + 1, n):
                if abs(pred[i, 0] - pred[j, 0]) < side + 1 and abs(pred[i, 1] - pred[j, 1]) < side + 1:
                    return True
        return False

    def _resolve(self, order, win, gx, gy, d, search, chosen, dots):
        """Dots whose nearest blob is the same physical blob (overlapping windows): the nearer dot keeps it."""
        if len(chosen) < 2:
            return chosen, dots
        px = np.rint(gx * 4).astype(np.int64) * 1_000_003 + np.rint(gy * 4).astype(np.int64)
        if len(np.unique(px[chosen])) == len(chosen):
            return chosen, dots
        taken: set = set()
        out_c, out_d = [], []
        # dots in order of their nearest candidate's normalised distance
        for j in sorted(range(len(chosen)), key=lambda j: d[chosen[j]] / search[dots[j]]):
            i = dots[j]
            for b in order[win[order] == i]:
                if px[b] not in taken:
                    taken.add(px[b])
                    out_c.append(b)
                    out_d.append(i)
                    break
        srt = np.argsort(out_d)
        return np.asarray(out_c, np.intp)[srt], np.asarray(out_d, np.intp)[srt]

    def _fit(self, xy, sigma, contrast, radius, th_p, ring=None, *, xyl=None) -> tuple[_Meas | None, str]:
        """Rigid fit with the geometry gate (dropping the worst dot while >= 3); θ unwrapped near ``th_p``.

        The gate: the fit's residual vectors, turned into the pattern's own
        frame, may differ from the pattern's recent residuals (a slow bias
        such as motion blur shortening the spacing) by at most
        ``gate_sigmas`` x the centroid noise (at least ``min_residual_px``),
        and the RMS residual itself is at most ``max_residual_px``.
        Written in plain Python: for a handful of dots that is several times
        faster than NumPy's per-call overhead.  ``xyl``: ``xy.tolist()`` when
        the caller has it.
        """
        p = self.params
        n = self._n
        if xyl is None:
            xyl = xy.tolist()
        seen = [i for i in range(n) if xyl[i][0] == xyl[i][0]]
        mapped = p.point_map is not None
        if mapped:
            cur = [None] * n
            for i, q in zip(seen, self._to_plane(xy[seen]).tolist()):
                cur[i] = q
            scale = self._plane_scale
        else:
            cur, scale = xyl, 1.0
        if isinstance(sigma, np.ndarray):
            sigma = sigma.tolist()
        sig = [0.0 if v != v else v * v for v in sigma]
        ref, rres = self._ref_pl, self._res_ref
        ns = self._ns
        while True:
            k = len(seen)
            if k < 2:
                return None, "geometry"
            th_fit, cth, sth, acc, bcc = _procrustes(ref, cur, seen)
            r2sum = 0.0
            e2 = []
            rvs = []
            for i, (ax, ay), (bx, by) in zip(seen, acc, bcc):
                rx = bx - (cth * ax + sth * ay)
                ry = by - (-sth * ax + cth * ay)
                # residual in the pattern's own frame (R^T r), image px
                ux, uy = (cth * rx - sth * ry) / scale, (sth * rx + cth * ry) / scale
                rvs.append((ux, uy))
                r2sum += ux * ux + uy * uy
                ex, ey = ux - rres[i][0], uy - rres[i][1]
                e2.append(ex * ex + ey * ey)
            res = math.sqrt(r2sum / k)
            s2 = max(sum(sig[i] for i in seen) / k, self._sig2)
            gate = max(ns * math.sqrt(s2 * (2 * k - 3) / k), p.min_residual_px)
            if res <= p.max_residual_px and math.sqrt(sum(e2) / k) <= gate:
                break
            if k == 2:
                return None, "geometry"
            seen.pop(e2.index(max(e2)))
        if len(seen) < n:
            drop = [i for i in range(n) if i not in seen and xyl[i][0] == xyl[i][0]]
            if drop:
                xy = xy.copy()
                xy[drop] = np.nan
        if mapped:
            th_fit = _procrustes(self._ref_im, xyl, seen)[0]
        theta = th_p + _wrap(th_fit - th_p)
        c, sn = math.cos(theta), math.sin(theta)
        refc = self._ref_im_c
        model = [(c * x + sn * y, -sn * x + c * y) for x, y in refc]
        k = len(seen)
        cx = sum(xyl[i][0] - model[i][0] for i in seen) / k
        cy = sum(xyl[i][1] - model[i][1] for i in seen) / k
        off = [[0.0, 0.0] for _ in range(n)]
        rv = [None] * n
        for i, q in zip(seen, rvs):
            off[i] = [xyl[i][0] - model[i][0] - cx, xyl[i][1] - model[i][1] - cy]
            rv[i] = q
        # θ's standard deviation: var = sum(s_i^2 |a_i|^2) / (sum |a_i|^2)^2, a_i about the seen dots' centre
        mx = sum(refc[i][0] for i in seen) / k
        my = sum(refc[i][1] for i in seen) / k
        den = num = 0.0
        for i in seen:
            a2 = (refc[i][0] - mx) ** 2 + (refc[i][1] - my) ** 2
            den += a2
            num += max(sig[i], self._sig2t) * a2
        sd = math.sqrt(num) / den if den > 0 else math.inf
        m = _Meas(theta, (cx, cy), xy, k, res, sd, math.sqrt(s2), contrast, radius, rv, off)
        if ring is not None:
            m.ring = ring
        return m, ""

    # ------------------------------------------------------------------ update
    def update(self, frame: Frame) -> str:
        """Process the next frame; returns its status now (``tracked`` or ``lost``).

        A ``lost`` frame may still become ``tracked`` when later frames
        verify it (see the module docstring); :meth:`table` has the final
        statuses.

        Parameters
        ----------
        frame : Frame
            From :class:`tracker.video.VideoReader`, or
            ``Frame.from_array(index, time_s, bgr)`` for an array.
        """
        if self._hyps is not None:  # an ambiguous first find: its hypotheses take the frame
            return self._pending(frame)
        index, t = frame.index, frame.time_s
        self._flags = (bool(frame.damaged), bool(frame.time_estimated))
        if frame.damaged:  # a placeholder: no pixels; it breaks motion continuity like any lost frame
            self._lost(index, t, "damaged")
            if self.ref is not None and self._confirm_left > 0:
                self._reject_tentative()
            return "lost"
        if self.ref is None:
            return self._first_find(frame, index, t)

        p = self.params
        cand = self._cand
        if self._lost_run > p.max_gap_frames and cand is None:
            # a long loss: the motion model no longer bridges it; search the whole frame now and then
            if (self._lost_run - p.max_gap_frames) % p.reacquire_every == 0:
                m = self._reacquire(frame, index, t)
                if m is not None and self._reachable(m, index, t):
                    self._start_candidate(m, index, t, p.confirm_frames, "reacquired")
                    self._lost(index, t, "unverified")
                    self._lost_run += 1
                    return "lost"
            self._lost(index, t, "")
            self._lost_run += 1
            return "lost"

        reason = ""
        if self._lost_run <= p.max_gap_frames:
            th_p, cx_p, cy_p, lev, w, v, dt = self._predict(self._hist, index, t)
            tol_th, tol_c = self._tolerances(lev, w, v, dt, self._n)
            scale = 1.0 if self._lost_run == 0 else 2.0
            m, reason = self._measure(frame, th_p, cx_p, cy_p, tol_th, tol_c, scale, self._anchor)
            jump = m is not None and (abs(m.theta - th_p) > tol_th
                                      or math.hypot(m.c[0] - cx_p, m.c[1] - cy_p) > tol_c)
            if m is not None and not jump and m.sd <= self._max_sd:
                self._cand = None  # the verified motion goes on: any candidate was a glitch
                self._accept(index, t, m)
                return "tracked"
            if self._lost_run == 0 and self._confirm_left == 0:
                self._scan(frame, th_p, cx_p, cy_p, m)
            if m is not None:
                if m.sd > self._max_sd:
                    reason = "uncertainty"
                elif self._confirm_left > 0:
                    reason = "motion"
                else:
                    # fits the pattern, not the motion: believe it only if the next frames follow it
                    if cand is not None and self._follows(cand, frame, index, t, m):
                        return self._grow(cand, index, t, m)
                    self._start_candidate(m, index, t, p.verify_frames, "jump")
                    self._lost(index, t, "motion")
                    self._lost_run += 1
                    return "lost"
        if self._confirm_left > 0:
            self._reject_tentative()
            self._lost(index, t, reason or "unconfirmed")
            return "lost"
        if cand is not None:
            m = self._follow(cand, frame, index, t)
            if m is not None:
                return self._grow(cand, index, t, m)
            self._drop_candidate()
        self._lost(index, t, reason)
        self._lost_run += 1
        return "lost"

    # first find -------------------------------------------------------------
    def _first_find(self, frame: Frame, index: int, t: float) -> str:
        """Search the whole region for the pattern; start following it (or its tied alternatives)."""
        if self._is_hyp:  # a hypothesis whose pattern failed: it is dead, it does not search
            self._lost(index, t, "unconfirmed")
            return "lost"
        found = self._acquire(frame)
        if found is None:
            self._lost(index, t, "")
            return "lost"
        if found.tied:
            return self._start_hypotheses(found, index, t, frame)
        self._start(found, index, t)
        return "tracked"

    def _start(self, found: FoundPattern, index: int, t: float) -> None:
        """Take ``found`` as the pattern (θ = 0 here), to be confirmed over ``confirm_frames`` frames."""
        self._init_pattern(found, index, t)
        self.first_tracked, self._first_pos = index, len(self.log)
        self._confirm_left = self.params.confirm_frames - 1
        self._record(index, t, "tracked", 0.0, len(found), 0.0, found.xy, math.degrees(self._last_sd))

    # ambiguous first find: hypotheses ------------------------------------------
    #: A hypothesis has turned when |θ| exceeds this (and 8 of its θ standard deviations), rad.
    _TURNED = math.radians(3.0)
    #: Two hypotheses agree on a frame when their θ differ by at most this (and 4 combined sd), rad.
    _AGREE = math.radians(1.0)

    def _start_hypotheses(self, found: FoundPattern, index: int, t: float, frame: Frame) -> str:
        """Several patterns fit the frame equally well: follow each with its own tracker (this frame pending).

        Each hypothesis is a :class:`PatternTracker` of its own, started on
        one of the tied patterns; this tracker's rows stay ``lost`` until the
        motion tells them apart (:meth:`_pending`), then the winner's rows
        and state become this tracker's.  They are ordered with the one
        along the indicating stick first when the stick tells them apart
        (:func:`stick_contrast`), else in the acquisition's order: where the
        motion cannot decide (a look-alike printed on the object turns with
        it), the first is taken.
        """
        fps = 1.0 / self._dt_nominal
        self._hyps = []
        self._hyp_xy = []
        cands = [replace(found, tied=()), *found.tied]
        order = _stick_order(frame, cands)
        if order is not None:
            cands = [cands[i] for i in order]
        for f in cands:
            h = PatternTracker(self.params, (self.width, self.height), source=self.source, fps=fps)
            h._is_hyp = True
            h._distractors.extend(self._distractors)
            h._flags = self._flags
            h._start(f, index, t)
            self._hyps.append(h)
            self._hyp_xy.append(f.xy.copy())
        self._hyp_stick = self._hyps[0] if order is not None else None
        self._hyp_pos, self._hyp_split = len(self.log), {}
        self._lost(index, t, "unconfirmed")
        return "lost"

    def _pending(self, frame: Frame) -> str:
        """One frame while the tied patterns are undecided: every hypothesis measures it; decide if possible.

        A hypothesis dies when its pattern is not confirmed or is lost for
        longer than ``max_gap_frames`` (a look-alike and a dot of the object
        do not keep their spacing once the object moves).  The last one alive
        wins; so does one that has turned (:attr:`_TURNED`) as a rigid pattern
        through every gate while every other one measured on this frame
        either agrees with it (the same body: a look-alike printed on the
        object) or has not turned (a pair with a blob in front of the object
        stays put while the object turns).
        """
        index, t = frame.index, frame.time_s
        self._flags = (bool(frame.damaged), bool(frame.time_estimated))
        self._lost(index, t, "unconfirmed")
        limit = self.params.max_gap_frames
        live = []
        for h in self._hyps:
            h.update(frame)
            if h.ref is not None and h._lost_run <= limit:
                live.append(h)
        self._hyps = live
        if not live:
            self._hyps = None  # none held: searched again from the next frame
            return "lost"
        now = [(h, h._hist[-1][2], h._last_sd) for h in live if h._hist and h._hist[-1][0] == index]
        for a in range(len(now)):
            for b in range(a + 1, len(now)):
                if not self._agree(now[a], now[b]):
                    self._hyp_split.setdefault((id(now[a][0]), id(now[b][0])), index)
        if len(live) == 1:
            return self._adopt(live[0])
        turned = [e for e in now if e[0]._confirm_left == 0 and abs(e[1]) > max(self._TURNED, 8.0 * e[2])]
        if turned and all(self._agree(turned[0], e) for e in turned[1:]):
            # the same motion -- every hypothesis that agrees with it is the same body, turned past the
            # threshold or not yet: the pattern whose dots all fit, then the one of the most dots, then the
            # acquisition's own order (best size agreement first).  Taking the first past the threshold
            # instead took a pair with a look-alike printed beside a dot: θ right but 4x noisier
            # (bench_varied seed 14: RMSE 0.021 -> 0.081 deg)
            same = [e for e in now if self._agree(turned[0], e)]  # the turned ones among them
            order = {id(h): i for i, h in enumerate(self._hyps)}
            w = max(same, key=lambda e: (e[0]._last_used == e[0]._n, e[0]._n, -order[id(e[0])]))
            return self._adopt(w[0])
        return "lost"

    def finish(self) -> None:
        """The video has ended: settle what it left undecided (called by :meth:`table`; idempotent).

        Tied patterns (``FoundPattern.tied``) that the motion never told
        apart: the first still followed is taken, and :attr:`warnings` names
        them all, px.  Where their θ never differed (nothing turned, or they
        all turned alike) its θ is everybody's; from the first frame on
        which two of them measured different θ, its frames are ``lost``
        (gate ``ambiguous``).
        """
        if self._hyps is None:
            return
        live, f0 = self._hyps, self.log.frame(self._hyp_pos)
        ids = {id(h) for h in live}
        split = min((f for (a, b), f in self._hyp_split.items() if a in ids and b in ids), default=None)
        pats = "; ".join("-".join(f"({x:.0f}, {y:.0f})" for x, y in h.ref.tolist()) + " px" for h in live)
        first = "the first (the one along the indicating stick)" if live[0] is self._hyp_stick else "the first"
        self._adopt(live[0])
        line = (f"the pattern is ambiguous: {len(live)} patterns fit frame {f0} equally well and the motion never "
                f"told them apart: {pats}; {first} is taken")
        if split is None:
            line += ", its theta is the same for all of them on every frame they were measured on"
        else:
            for j in range(self._hyp_pos, len(self._reason)):
                if self.log.frame(j) >= split and self.log.status(j) == "tracked":
                    self._reason[j] = "ambiguous"
            self.log.unmark_from(split)
            line += f"; their theta differ from frame {split} on: those frames are lost"
        self.warnings.append(line)

    def _agree(self, a, b) -> bool:
        """Do two hypotheses' (tracker, θ rad, sd rad) measured on one frame agree?"""
        return abs(a[1] - b[1]) <= max(self._AGREE, self._ns * math.hypot(a[2], b[2]))

    def _adopt(self, w: PatternTracker) -> str:
        """Hypothesis ``w`` is the pattern: its rows (from the frame it was found on) and state become this tracker's.

        The other hypotheses' dots that are not ``w``'s are remembered as
        look-alikes.  Returns the current frame's status.
        """
        p0, log, reason, warnings = self._hyp_pos, self.log, self._reason, self.warnings
        state = {k: v for k, v in w.__dict__.items()
                 if k not in ("log", "_reason", "warnings", "_hyps", "_hyp_pos", "_hyp_split", "_hyp_xy", "_hyp_stick",
                              "_is_hyp")}
        self.__dict__.update(state)
        log.replace_from(p0, w.log)
        reason[p0:] = w._reason
        self._hyps = None
        self._hyp_stick = None  # decided: no reference kept to the hypotheses' trackers
        if self.first_tracked is not None:
            self._first_pos += p0
        if self._cand is not None:
            self._cand.entries = [(pos + p0, i, tt, m) for pos, i, tt, m in self._cand.entries]
        for xy in self._hyp_xy:
            self._remember_beside(xy.tolist(), self.ref)  # w's dots where they were found
        return log.status(len(log) - 1)

    # candidates -----------------------------------------------------------
    def _start_candidate(self, m: _Meas, index: int, t: float, need: int, kind: str) -> None:
        if self._cand is not None:
            self._drop_candidate()
        i1, t1, th1, x1, y1 = self._hist[-1]
        dt = self._dt(index, t, i1, t1)
        v0 = ((m.theta - th1) / dt, (m.c[0] - x1) / dt, (m.c[1] - y1) / dt)
        cand = _Candidate(need, v0, kind)
        cand.entries.append((len(self.log), index, t, m))
        self._cand = cand

    def _cand_hist(self, cand: _Candidate):
        return [(e[1], e[2], e[3].theta, e[3].c[0], e[3].c[1]) for e in cand.entries[-3:]]

    def _cand_gate(self, cand: _Candidate, index: int, t: float):
        hist = self._cand_hist(cand)
        th_p, cx_p, cy_p, lev, w, v, dt = self._predict(hist, index, t, cand.v0 if len(hist) == 1 else None)
        tol_th, tol_c = self._tolerances(lev, w, v, dt, self._n)
        return th_p, cx_p, cy_p, tol_th, tol_c

    def _follows(self, cand: _Candidate, frame: Frame, index: int, t: float, m: _Meas) -> bool:
        """Does measurement ``m`` (made near the verified prediction) continue the candidate's motion?"""
        th_p, cx_p, cy_p, tol_th, tol_c = self._cand_gate(cand, index, t)
        m.theta = th_p + _wrap(m.theta - th_p)
        return abs(m.theta - th_p) <= tol_th and math.hypot(m.c[0] - cx_p, m.c[1] - cy_p) <= tol_c

    def _follow(self, cand: _Candidate, frame: Frame, index: int, t: float) -> _Meas | None:
        """Measure near the candidate's own prediction; the measurement if it follows the candidate."""
        th_p, cx_p, cy_p, tol_th, tol_c = self._cand_gate(cand, index, t)
        m, _ = self._measure(frame, th_p, cx_p, cy_p, tol_th, tol_c, 1.0, cand.entries[-1][3].offset)
        if m is None or m.sd > self._max_sd:
            return None
        if abs(m.theta - th_p) > tol_th or math.hypot(m.c[0] - cx_p, m.c[1] - cy_p) > tol_c:
            return None
        return m

    def _grow(self, cand: _Candidate, index: int, t: float, m: _Meas) -> str:
        cand.entries.append((len(self.log), index, t, m))
        self._lost(index, t, "unverified")
        self._lost_run += 1
        if len(cand.entries) >= cand.need:
            self._commit(cand)  # this frame and the candidate's earlier ones become tracked
            return "tracked"
        return "lost"

    def _drop_candidate(self) -> None:
        self._cand = None

    def _commit(self, cand: _Candidate) -> None:
        """The candidate followed one motion for long enough: its frames become tracked."""
        self._cand = None
        self._hist.clear()
        self._jumps.clear()
        for pos, index, t, m in cand.entries:
            self._accept(index, t, m, pos=pos)

    # verified frames -------------------------------------------------------
    def _accept(self, index: int, t: float, m: _Meas, *, pos: int | None = None) -> None:
        """A verified measurement: update the motion model and the pattern's appearance; record it."""
        if self._confirm_left > 0 and pos is None:
            self._confirm_left -= 1
        hist = self._hist
        if hist:
            i1, t1, a1 = hist[-1][:3]
            if index - i1 == 1:
                self._fastest = max(self._fastest, abs(m.theta - a1) / self._dt(index, t, i1, t1))
        if len(hist) >= 2:
            (i0, t0, a0, _, _), (i1, t1, a1, _, _) = hist[-2], hist[-1]
            d1, d2 = self._dt(index, t, i1, t1), self._dt(i1, t1, i0, t0)
            dw = abs((m.theta - a1) / d1 - (a1 - a0) / d2)
            noise = m.sd * math.sqrt(1 / d1**2 + (1 / d1 + 1 / d2) ** 2 + 1 / d2**2)
            self._jumps.append(max(0.0, dw - self._ns * noise))
        hist.append((index, t, m.theta, m.c[0], m.c[1]))
        k = m.used
        rv, last = m.rv, self._rv_last
        d2, d2t, kb = 0.0, 0.0, 0
        ax, ay = self._across
        rres = self._res_ref
        rad, con = m.radius, m.contrast
        for i in range(self._n):
            q = rv[i]
            if q is None:
                continue
            if last[i] is not None:
                dx, dy = q[0] - last[i][0], q[1] - last[i][1]
                d2 += dx * dx + dy * dy
                d2t += (dx * ax + dy * ay) ** 2
                kb += 1
            rres[i] = (0.8 * rres[i][0] + 0.2 * q[0], 0.8 * rres[i][1] + 0.2 * q[1])
            self._rad_i[i] = 0.95 * self._rad_i[i] + 0.05 * rad[i]
            self._con_i[i] = 0.95 * self._con_i[i] + 0.05 * con[i]
            if m.ring is not None:
                self._ring_i[i] = 0.95 * self._ring_i[i] + 0.05 * m.ring[i]
        if kb >= 2:
            # random centroid noise from the change of the residuals between verified frames
            # (a slow bias such as blur shortening the spacing cancels): E|dr|^2 = 2 (2k - 3) s^2
            self._sig2 = 0.9 * self._sig2 + 0.1 * d2 / (2 * (2 * kb - 3))
            if self._collinear and kb >= 3:  # across the line: k values less rotation and shift
                self._sig2t = 0.9 * self._sig2t + 0.1 * d2t / (2 * (kb - 2))
            else:
                self._sig2t = self._sig2
        self._rv_last = rv
        self._last_sd = m.sd
        self._last_used = k
        if m.others:
            # windows that overlap see a dot of the pattern in a neighbour's window too: not a look-alike
            self._remember_beside(m.others, m.xy[~np.isnan(m.xy[:, 0])])
        seen = ~np.isnan(m.xy[:, 0]) if self.params.point_map is not None else None
        self._lost_run = 0
        self._anchor = m.offset
        if self.params.point_map is not None:
            # θ in the object's plane, unwrapped against its own last value
            # plus the image's angular change (the two differ by a few degrees at most)
            th_plane = rigid_fit(self._ref_plane[seen], self._to_plane(m.xy[seen]))[0]
            guess = self._theta_plane + (m.theta - self._theta_img_last)
            self._theta_plane = guess + _wrap(th_plane - guess)
            out = self._theta_plane
        else:
            out = m.theta
        self._theta_img_last = m.theta
        if pos is None:
            self._record(index, t, "tracked", math.degrees(out), k, m.res, m.xy, math.degrees(m.sd))
        else:
            self.log.set_row(pos, "tracked", math.degrees(out), k, m.res, m.xy, theta_sd_deg=math.degrees(m.sd))
            self._reason[pos] = ""

    def _reject_tentative(self) -> None:
        """The pattern found was not confirmed: forget it, set its frames back to lost."""
        for j in range(self._first_pos, len(self._reason)):
            if self._reason[j] == "":
                self._reason[j] = "unconfirmed"
        self.log.unmark_from(self.first_tracked)
        self.ref = None
        self.first_tracked, self._confirm_left, self._lost_run = None, 0, 0
        self._cand = None
        self._hist.clear()

    # whole-frame search ----------------------------------------------------
    def _acquire(self, frame: Frame) -> FoundPattern | None:
        """Find the pattern in the whole search region (dots along the stick), or None."""
        box = self._bounds
        found, _ = _find(frame.bgr(box), box[:2], self.params, self._acq_gate, self._max_span, self.params.n_dots)
        return found

    def _scan(self, frame: Frame, th_p: float, cx_p: float, cy_p: float, m: _Meas | None) -> None:
        """The pattern is being lost: remember the dot-like blobs around it that are not its dots.

        Searched once per loss, in a box of 1.5 pattern spans around the
        predicted centroid: blobs farther than two dot radii from where the
        dots are predicted (and from the dots just measured, if any) are
        look-alikes -- a later whole-frame search will not take them for dots.
        """
        p = self.params
        half = 1.5 * self._span + 2 * self._rmax + 2
        x0b, y0b, x1b, y1b = self._bounds
        box = (int(max(x0b, cx_p - half)), int(max(y0b, cy_p - half)),
               int(min(x1b, cx_p + half + 1)), int(min(y1b, cy_p + half + 1)))
        if box[2] - box[0] < 3 or box[3] - box[1] < 3:
            return
        blobs = find_blobs(frame.bgr(box), p.colour, self._track_gate, offset_xy=box[:2])
        if not len(blobs):
            return
        pred = self._ref_c @ rotation_matrix(th_p).T + (cx_p, cy_p) + self._anchor
        if m is not None:
            pred = np.concatenate([pred, m.xy[~np.isnan(m.xy[:, 0])]])
        sr = p.size_ratio
        rmin, rmax = float(self._rad_i.min()), float(self._rad_i.max())
        for (x, y), r in zip(blobs.xy.tolist(), blobs.radius.tolist()):
            if not (rmin / sr - 0.75 <= r <= rmax * sr + 0.75):
                continue
            if float(np.min(np.hypot(pred[:, 0] - x, pred[:, 1] - y))) > 2.0 * rmax:
                self._remember(x, y)

    def _remember(self, x: float, y: float) -> None:
        tol = max(2.0, 0.6 * self.radius)
        for q in self._distractors:
            if abs(q[0] - x) <= tol and abs(q[1] - y) <= tol:
                return
        self._distractors.append((x, y))

    def _remember_beside(self, points, dots: np.ndarray) -> None:
        """Remember each of ``points`` ((x, y) px) as a look-alike unless it lies within 2 radii of one of ``dots``."""
        for x, y in points:
            if float(np.min(np.hypot(dots[:, 0] - x, dots[:, 1] - y))) > 2.0 * self._rmax:
                self._remember(x, y)

    def _is_distractor(self, x: float, y: float) -> bool:
        tol = max(2.0, 0.6 * self.radius)
        return any(abs(q[0] - x) <= tol and abs(q[1] - y) <= tol for q in self._distractors)

    def _reachable(self, m: _Meas, index: int, t: float) -> bool:
        """Could the pattern have turned from the last verified pose to ``m`` since, at a plausible speed?

        The average angular speed over the loss must not exceed
        ``reacquire_speed_deg_s`` or twice the fastest verified speed so far,
        whichever is larger: a look-alike that happens to complete the
        pattern at another angle after a long loss is not taken for it.
        """
        i1, t1, th1, _, _ = self._hist[-1]
        speed = abs(m.theta - th1) / self._dt(index, t, i1, t1)
        return speed <= max(self._reacq_speed, 2.0 * self._fastest)

    def _reacquire(self, frame: Frame, index: int, t: float) -> _Meas | None:
        """Whole-region search for the full pattern after a long loss, matched to the reference.

        Every group of blobs that could be the pattern (two dots: each pair
        whose spacing is the pattern's; more: the collinear group of the
        pattern's size, both ways round) is fitted to the reference with the
        geometry and appearance gates; of those that pass, the one nearest
        the last verified pose (angle, then position) is returned.  Groups
        using a blob that was seen beside the pattern while it was followed
        (a look-alike it passed) are not considered.
        """
        p = self.params
        box = self._bounds
        gate = BlobGate(self._track_gate.min_radius_px, self._track_gate.max_radius_px, p.max_elongation, p.min_fill)
        bgr = frame.bgr(box)
        blobs = find_blobs(bgr, p.colour, gate, offset_xy=box[:2])
        n = self._n
        if len(blobs) < n:
            return None
        if n == 2:
            d_ref = float(np.hypot(*(self.ref[1] - self.ref[0])))
            d = np.hypot(blobs.xy[:, None, 0] - blobs.xy[None, :, 0], blobs.xy[:, None, 1] - blobs.xy[None, :, 1])
            ii, jj = np.nonzero(np.abs(d - d_ref) <= 2 * p.max_residual_px)
            groups = [np.array([i, j]) for i, j in zip(ii, jj) if i != j][:80]  # both orders
        else:
            idx = find_pattern(blobs, n_dots=n, max_span_px=self._max_span)
            groups = [] if idx is None else [idx, idx[::-1]]
        if not groups:
            return None
        uniq = np.unique(np.concatenate(groups))
        c = refine_centroids([bgr], np.zeros(len(uniq), np.intp), blobs.xy[uniq] - np.asarray(box[:2], float),
                             self.radius, p.colour)
        where = {int(u): k for k, u in enumerate(uniq)}
        th_last, x_last, y_last = self._hist[-1][2], self._hist[-1][3], self._hist[-1][4]
        sr, cr = p.size_ratio, p.contrast_ratio
        best = None
        for g in groups:
            if any(self._is_distractor(float(blobs.xy[i, 0]), float(blobs.xy[i, 1])) for i in g):
                continue  # a blob seen beside the pattern while it was followed: not one of its dots
            k = [where[int(i)] for i in g]
            xy = c.xy[k] + np.asarray(box[:2], float)
            con, rad = c.contrast[k], blobs.radius[g]
            q = con / self._con_i
            if np.isnan(xy).any() or not ((q >= 1 / cr) & (q <= cr)).all():
                continue
            if not ((rad >= self._rad_i / sr - 0.75) & (rad <= self._rad_i * sr + 0.75)).all():
                continue
            m, _ = self._fit(xy, c.sigma_px[k], con, rad, th_last)
            if m is None or m.sd > self._max_sd:
                continue
            key = (abs(m.theta - th_last), math.hypot(m.c[0] - x_last, m.c[1] - y_last))
            if best is None or key < best[0]:
                best = (key, m)
        return None if best is None else best[1]

    # ------------------------------------------------------------------ records
    def _record(self, index, t, status, theta_deg, used, res, xy, sd_deg=np.nan) -> None:
        dmg, est = self._flags
        self.log.add(index, t, status, theta_deg, used, res, xy, theta_sd_deg=sd_deg, damaged=dmg, time_estimated=est)
        self._reason.append("")

    def _lost(self, index: int, t: float, reason: str) -> None:
        dmg, est = self._flags
        self.log.add(index, t, "lost", np.nan, 0, np.nan, None, damaged=dmg, time_estimated=est)
        self._reason.append(reason)

    def rejected(self) -> dict[str, int]:
        """Frames (not tracked in the end) whose measurement a gate rejected, by gate (:data:`GATES`)."""
        out = dict.fromkeys(GATES, 0)
        for r in self._reason:
            if r:
                out[r] += 1
        return out

    # ------------------------------------------------------------------ output
    def table(self) -> "pd.DataFrame":
        """The per-frame table (columns documented in docs/theta-csv.md).

        Columns: ``frame, time_s, theta_deg, status, dots_used, residual_px,
        theta_sd_deg, m{i}_x_px, m{i}_y_px`` for each dot i of the pattern
        (measured, empty where not seen), ``lost_reason`` (the gate of
        :data:`GATES` that rejected a frame not tracked, '' none),
        ``damaged, time_estimated``.
        Short gaps between verified frames are interpolated here; what the
        end of the video left undecided is settled first (:meth:`finish`).
        """
        if not len(self.log):
            raise InputError(f"{self.source}: no frames were processed")
        self.finish()
        n = 0 if self.ref is None else len(self.ref)
        return self.log.table(n_markers=n, max_gap_frames=self.params.max_gap_frames, lost_reasons=self._reason)


class _Activity:
    """Where the video changes: a grid of small patches compared between a few sampled frames (internal).

    A 16 x 9 grid of 16 x 16 px patches (their mean luma) on ``SAMPLES + 1``
    frames spread over the video: the patches whose luma changes from one
    sample to the next beyond the typical (median) change mark where things
    move.  Only patches are converted, so the cost does not grow with the
    frame size (about 2 ms a sample).
    """

    SAMPLES = 8
    GRID = (16, 9)
    PATCH = 16

    def __init__(self, n_expected: int | None, size: tuple[int, int]) -> None:
        n = n_expected or 300
        self.stride = max(1, n // self.SAMPLES)
        w, h = size
        gx, gy = self.GRID
        half = self.PATCH // 2
        self.centres = [((i + 0.5) * w / gx, (j + 0.5) * h / gy) for j in range(gy) for i in range(gx)]
        self.boxes = [(int(cx) - half, int(cy) - half, int(cx) + half, int(cy) + half) for cx, cy in self.centres]
        self.origins = [(x0, y0) for x0, y0, _, _ in self.boxes]
        self.inside = all(x0 >= 0 and y0 >= 0 and x1 <= w and y1 <= h for x0, y0, x1, y1 in self.boxes)
        self.prev: np.ndarray | None = None
        self.acc: np.ndarray | None = None
        self.count = 0

    def see(self, frame: Frame) -> None:
        if frame.index % self.stride or frame.damaged or self.count > self.SAMPLES:
            return
        if self.inside:  # all patches in one conversion (the same pixels as one by one)
            luma = frame.bgr_windows(self.origins, self.PATCH).reshape(len(self.origins), -1).mean(axis=1)
        else:
            luma = np.array([float(frame.bgr(b).mean()) for b in self.boxes])
        if self.prev is not None:
            d = np.abs(luma - self.prev)
            self.acc = d if self.acc is None else self.acc + d
        self.prev = luma
        self.count += 1

    def centre(self) -> tuple[float, float] | None:
        """Centre of the change, px, or None when nothing changed beyond the noise."""
        if self.acc is None:
            return None
        a = self.acc - np.median(self.acc)
        a[a < 0] = 0
        s = float(a.sum())
        if s <= 0 or float(a.max()) < 2.0 * (self.count - 1):  # under 2 grey levels a sample: noise
            return None
        c = np.asarray(self.centres)
        return float((a * c[:, 0]).sum() / s), float((a * c[:, 1]).sum() / s)


class _Watch:
    """The tracker plus the activity sampler, fed by :func:`run_frames` (internal)."""

    def __init__(self, tracker: PatternTracker, activity: _Activity) -> None:
        self.tracker, self.activity, self.log = tracker, activity, tracker.log

    def update(self, frame: Frame) -> str:
        self.activity.see(frame)
        return self.tracker.update(frame)


def track_video(
    path: str | Path,
    params: TrackParams = TrackParams(),
    *,
    progress: Callable[[int, int | None], None] | None = None,
    threads: int | None = None,
) -> tuple["pd.DataFrame", TrackSummary]:
    """Track the marker pattern through a whole video.

    Parameters
    ----------
    path : str or Path
        The video.
    params : TrackParams
    progress : callable(frames_done, frames_expected) or None
        Called every few frames (for a progress bar).
    threads : int or None
        Decoder threads (None: the process default of
        :func:`set_decode_threads`, else FFmpeg's choice); the batch shares
        the cores between its worker processes with it.

    Returns
    -------
    table : DataFrame
        One row per decoded frame, see :meth:`PatternTracker.table`.
    summary : TrackSummary
        Including where the pattern was, the frames each gate rejected, the
        reader's damaged ranges and time warning, and plausibility warnings.

    Raises
    ------
    InputError
        Unreadable video, ROI outside the frame, or no marker pattern found
        anywhere in the video.
    """
    t_start = time.perf_counter()
    reader = _reader(path, threads)
    info = reader.info
    tracker = PatternTracker(params, (info.width, info.height), source=str(path), fps=info.fps_nominal)
    activity = _Activity(info.n_frames, (info.width, info.height))
    # the per-frame work is many tiny OpenCV calls: its thread pool costs more than it
    # gives there, and the cores are the decoder's (restored afterwards)
    cv_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        run_frames(_Watch(tracker, activity), reader, progress)
    finally:
        cv2.setNumThreads(cv_threads)
    tracker.finish()
    if tracker.ref is None:
        raise InputError(
            f"{path}: no marker pattern ({params.colour.name} dots) found in any of its "
            f"{reader.frames_read} frames; check --colour, --roi and --dots"
        )
    df = tracker.table()
    summary = summarise(df, path=path, n_markers=len(tracker.ref), marker_radius_px=tracker.radius,
                        first_tracked_frame=tracker.first_tracked, truncated=reader.truncated, t_start=t_start,
                        marker_kind="dots", rejected=tracker.rejected(),
                        damaged_ranges=getattr(reader, "damaged_ranges", ()),
                        time_warning=getattr(reader, "time_warning", None),
                        frame_size=(info.width, info.height), activity_px=activity.centre(),
                        warnings=tracker.warnings)
    return df, summary


_DEFAULT_THREADS: list[int | None] = [None]


def set_decode_threads(threads: int | None) -> None:
    """Decoder threads for :func:`track_video` calls that do not give ``threads`` (this process only).

    The batch calls it in each worker process with ``max(1, cores // workers)``
    so that N workers on N cores do not oversubscribe them (docs/batch.md).
    None: FFmpeg's choice.
    """
    if threads is not None and (not isinstance(threads, int) or threads < 1):
        raise ValueError(f"threads: got {threads!r}, expected None or an integer >= 1")
    _DEFAULT_THREADS[0] = threads


def _reader(path, threads: int | None) -> VideoReader:
    """A VideoReader with ``threads`` decoder threads where the reader takes the option."""
    if threads is None:
        threads = _DEFAULT_THREADS[0]
    if threads is None:
        return VideoReader(path)
    try:
        return VideoReader(path, threads=threads)
    except TypeError:  # a reader without the option: FFmpeg's default
        return VideoReader(path)
