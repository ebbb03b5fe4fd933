"""Appearance (template) tracker for markers that are not coloured dots.

Where the marker is a printed pattern (a pinwheel, a cross, a logo) the user
gives one or more seed points on it on a chosen frame (``--seed X,Y[;X,Y]``,
``--seed-frame N``; several seed sets re-seed the tracker on later frames).
On the seed frame a patch around each seed is kept as its reference
template; on every later frame each template is searched for over position
**and** rotation inside a window around its prediction:

1. *coarse*: a bank of rotated copies of the reference (predicted angle ±
   ``angle_steps`` × ``angle_step_deg``; the whole circle when the angular
   velocity is not known or after a loss), each matched with
   ``cv2.matchTemplate`` (``TM_CCOEFF_NORMED``, grey) in the window; the
   best (position, angle) is refined by parabolas through the neighbouring
   scores;
2. *distinctiveness*: the best peak is compared with the best **competing**
   peak of the same score maps (a local maximum farther than
   ``exclusion_px`` in position or ``exclusion_deg`` in angle) and with the
   template's **background level**, the best competing peak it had on its
   own seed frame; a match that does not stand out from both is rejected;
3. *fine*: an inverse-compositional Lucas-Kanade alignment (rotation +
   translation, grey-level gain and offset normalised away, as ECC) of the
   reference, masked to the disc inscribed in the template and both smoothed
   by ``fine_sigma_px``, with the frame; the correlation coefficient at the
   final pose is the match score.  A failed alignment rejects the match.

With ≥ 2 seeds the matched positions must fit the seeds' rigid geometry
(``max_residual_px``) and every template's own rotation must agree with
the rigid fit's (``max_angle_disagreement_deg``).  A match found by a
search wider than the motion prediction (the whole circle, or the wide
re-acquisition window) is *tentative*: it becomes ``tracked`` only when the
next ``confirm_frames`` frames are found by the narrow, motion-predicted
search; otherwise its frames are set back to ``lost``.  So a frame is
``tracked`` only when every test passed.

θ (``docs/conventions.md``: degrees, counter-clockwise on screen positive,
unwrapped, 0 on the first seed frame) is, with one seed, the matched
rotation of its template; with ≥ 2 seeds matched, the least-squares rigid
fit (:func:`tracker.pattern.rigid_fit`) of the seeds' reference positions
onto their matched positions.  Statuses, gap interpolation and the table
are the dot tracker's: both keep their rows in a
:class:`rotrack.tracker.series.FrameLog`.  Method, thresholds, how they
were chosen and the measured accuracy: ``docs/template-tracking.md``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import math
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import cv2
import numpy as np

from rotrack.errors import InputError
from rotrack.tracker.pattern import rigid_fit, rotation_matrix
from rotrack.tracker.series import STATUSES, FrameLog, TrackSummary, run_frames, summarise
from rotrack.tracker.video import Frame, VideoReader
from rotrack.validate import check_number, fmt_g, show

if TYPE_CHECKING:  # pandas is imported where a table is built (start-up of `rotrack track`)
    import pandas as pd

__all__ = [
    "TemplateParams",
    "SeedSet",
    "TemplateMatch",
    "TemplateTracker",
    "REJECT_REASONS",
    "parse_seeds",
    "seed_sets",
    "track_video_template",
    "STATUSES",
]

_FINE_ITERATIONS = 25
_FINE_TOL_DEG = 1e-3
_FINE_TOL_PX = 1e-3

#: Why a seed's match (or a whole frame) was not accepted, in the order the tests run
#: (docs/template-tracking.md, "Acceptance tests").  Per seed: ``score`` (fine score below
#: ``min_score``, or nothing in the window), ``background`` (peak not clearly better than the seed
#: frame's background level, ``min_background_ratio``), ``ambiguous`` (peak not clearly better than
#: the best competing peak, ``min_competitor_ratio``), ``edge`` (peak on the window's border), ``alignment`` (the fine
#: alignment failed or left the searched angles).  Per frame: ``geometry`` (rigid-fit residual),
#: ``angle`` (templates disagree on the rotation), ``unconfirmed`` (a tentative match whose
#: confirmation failed: its frames were set back to lost).
REJECT_REASONS = ("score", "background", "ambiguous", "edge", "alignment", "geometry", "angle", "unconfirmed",
                  "turns")


@dataclass(frozen=True)
class TemplateParams:
    """Template-tracker settings (see docs/template-tracking.md).

    Parameters
    ----------
    template_px : int
        Side of the square reference patch cut around each seed on its seed
        frame, px (``--template-px``).  Only the inscribed disc is used for
        the fine alignment and the score, so what rotates with the marker
        should fill that disc.
    search_px : float
        Search margin around each predicted position, px (at least
        1.5 × ``exclusion_px``, so that competing peaks can be seen): the
        position gate.  It is multiplied by (1 + lost frames) during a gap,
        half the predicted step is added, and it never exceeds
        ``reacquire_px``.
    angle_step_deg : float
        Spacing of the coarse bank of rotated templates, degrees (the
        whole-circle bank is twice as coarse).
    angle_steps : int
        The narrow bank spans the predicted angle ± ``angle_steps`` steps (± 8°
        by default); ×(1 + lost frames) during a gap.
    min_score : float
        Lowest fine match score (correlation coefficient over the template's
        disc, 1 = identical) for a seed to count as matched.
    min_background_ratio : float
        Seed-frame test: the template's background level ``b`` (the best
        competing coarse peak around the seed on its own seed frame, whole
        circle of angles) must be at least this many times farther from a
        perfect match than the coarse peak ``c``: ``(1 - b) >= ratio × (1 - c)``
        (1 − correlation is a squared distance between normalised patches).
    min_competitor_ratio : float
        Ratio test in the window: the best competing coarse peak ``q`` of the
        same frame (a local maximum outside the exclusion) must satisfy
        ``(1 - q) >= ratio × (1 - c)``.
    exclusion_px : float or None
        A competing peak lies farther than this from the best one (or is more
        than ``exclusion_deg`` away in angle), px; None: ``template_px`` / 4.
    exclusion_deg : float
        Angular part of that exclusion, degrees.
    max_angle_disagreement_deg : float
        With ≥ 2 seeds matched, the largest difference between a template's
        own matched rotation and the rigid fit's θ, degrees.
    confirm_frames : int
        Frames a tentative match (found by a search wider than the motion
        prediction) must be followed by, each found by the narrow
        predicted search, before it counts as tracked.
    min_contrast : float
        Lowest grey-level standard deviation of a seed's template; below it
        the seed is on a featureless area (InputError).
    min_rotation_contrast : float
        A seed's template must differ from itself rotated by ±10°: its
        correlation with the rotated copy must be at most
        ``1 - min_rotation_contrast`` (a round dot or a blank disc cannot
        show its rotation; InputError).
    max_residual_px : float
        With ≥ 2 seeds, the largest rigid-fit RMS residual, px; the worst
        seed is dropped while more than 2 remain.
    min_seeds : int or None
        Fewest seeds that must pass every test on a frame for it to count as
        tracked; None: 2 when there are ≥ 2 seeds (so that the geometry is
        always checked), else 1.  1 lets one matched seed of several carry θ
        alone (its template's rotation).
    max_gap_frames : int
        Longest run of lost frames filled by interpolation (as in
        :class:`tracker.track.TrackParams`).
    reacquire_every : int
        After a loss longer than ``max_gap_frames``, a wider search is made
        every this many frames: the narrow search's gate keeps growing with
        the frames lost (angle span and margin × (1 + lost frames)), up to the
        whole circle and ``reacquire_px``, around the constant-velocity
        prediction; what it finds is tentative.
    reacquire_px : float or None
        Largest search margin of that search, px; None: 2 × ``template_px``.
    turn_speed_deg_s : float
        Fastest change of the rotation speed assumed while the markers are
        lost, deg/s.  A whole-circle re-acquisition after a loss of Δt s is
        believed only while ``(|ω_last| + turn_speed_deg_s) · Δt < 180°``
        (ω_last: the last measured speed): then the turn nearest the
        prediction is the only one the object can have made.  Otherwise the
        whole turns made while lost are unknown, θ is known only modulo 360°,
        and that frame and every later one are ``lost`` (counted as
        ``turns``; the summary says from which frame).
    fine_sigma_px : float
        Gaussian smoothing (σ, px) of the reference and of the frame before
        the fine alignment (0: none); it suppresses noise, codec blocks and
        the bias of bilinear interpolation on sharp print edges.
    point_map : callable or None
        Image px (N, 2) → the object's plane (``calibration.plane.
        load_point_map``), as for the dot tracker: θ is then measured in the
        plane (``--camera``/``--plane``); matching stays in the image.
    """

    template_px: int = 48
    search_px: float = 16.0
    angle_step_deg: float = 4.0
    angle_steps: int = 2
    min_score: float = 0.8
    min_background_ratio: float = 2.0
    min_competitor_ratio: float = 2.0
    exclusion_px: float | None = None
    exclusion_deg: float = 30.0
    max_angle_disagreement_deg: float = 10.0
    confirm_frames: int = 2
    min_contrast: float = 6.0
    min_rotation_contrast: float = 0.02
    max_residual_px: float = 2.0
    min_seeds: int | None = None
    max_gap_frames: int = 6
    reacquire_every: int = 5
    reacquire_px: float | None = None
    turn_speed_deg_s: float = 90.0
    fine_sigma_px: float = 1.0
    point_map: Callable[[np.ndarray], np.ndarray] | None = None

    def __post_init__(self) -> None:
        check_number("template_px", self.template_px, ge=12, le=512, integer=True, unit="px")
        check_number("search_px", self.search_px, gt=0, unit="px")
        check_number("angle_step_deg", self.angle_step_deg, gt=0, le=30, unit="deg")
        check_number("angle_steps", self.angle_steps, ge=1, integer=True)
        check_number("min_score", self.min_score, gt=0, lt=1)
        check_number("min_background_ratio", self.min_background_ratio, ge=1)
        check_number("min_competitor_ratio", self.min_competitor_ratio, ge=1)
        if self.exclusion_px is not None:
            check_number("exclusion_px", self.exclusion_px, gt=0, unit="px")
        check_number("exclusion_deg", self.exclusion_deg, gt=0, le=180, unit="deg")
        check_number("max_angle_disagreement_deg", self.max_angle_disagreement_deg, gt=0, unit="deg")
        check_number("confirm_frames", self.confirm_frames, ge=0, integer=True)
        check_number("min_contrast", self.min_contrast, ge=0)
        check_number("min_rotation_contrast", self.min_rotation_contrast, ge=0, lt=1)
        check_number("max_residual_px", self.max_residual_px, gt=0, unit="px")
        if self.min_seeds is not None:
            check_number("min_seeds", self.min_seeds, ge=1, integer=True)
        check_number("max_gap_frames", self.max_gap_frames, ge=0, integer=True)
        check_number("reacquire_every", self.reacquire_every, ge=1, integer=True)
        if self.reacquire_px is not None:
            check_number("reacquire_px", self.reacquire_px, gt=0, unit="px")
        check_number("turn_speed_deg_s", self.turn_speed_deg_s, gt=0, unit="deg/s")
        check_number("fine_sigma_px", self.fine_sigma_px, ge=0, unit="px")
        if self.point_map is not None and not callable(self.point_map):
            raise InputError(f"point_map = {show(self.point_map)} is invalid: expected a function (N, 2) -> (N, 2) or None")

    @property
    def exclusion(self) -> float:
        """The exclusion radius in use, px."""
        return float(self.exclusion_px) if self.exclusion_px is not None else self.template_px / 4.0

    @property
    def margin(self) -> float:
        """The search margin in use before any growth, px (≥ 1.5 × the exclusion radius)."""
        return max(float(self.search_px), 1.5 * self.exclusion)


# ----------------------------------------------------------------------------- seeds
_NUM = r"\s*[-+]?(?:\d+\.?\d*|\.\d+)\s*"
_PAIR = re.compile(rf"^({_NUM}),({_NUM})$")
_SEED_FORM = "X,Y[;X,Y...] (pixels on the seed frame)"


def parse_seeds(text: str | Sequence[Sequence[float]]) -> np.ndarray:
    """Seeds from ``"X,Y[;X,Y...]"`` (the CLI's ``--seed``) or a sequence of (x, y); (N, 2) px.

    Raises
    ------
    InputError
        One line naming ``--seed`` and the value (an empty string is an error).
    """
    if isinstance(text, str):
        parts = [p for p in text.split(";") if p.strip()]
        if not parts:
            raise InputError(f"--seed: got {text!r}, expected {_SEED_FORM}")
        out = []
        for p in parts:
            m = _PAIR.match(p)
            if not m:
                raise InputError(f"--seed: got {p.strip()!r} in {text!r}, expected {_SEED_FORM}")
            out.append((float(m.group(1)), float(m.group(2))))
        return np.asarray(out, np.float64)
    try:
        arr = np.asarray(text, np.float64).reshape(-1, 2)
    except (TypeError, ValueError):
        raise InputError(f"--seed: got {text!r}, expected {_SEED_FORM}") from None
    if len(arr) == 0 or not np.isfinite(arr).all():
        raise InputError(f"--seed: got {text!r}, expected {_SEED_FORM}")
    return arr


@dataclass(frozen=True)
class SeedSet:
    """One set of seed points and the frame they were picked on.

    Attributes
    ----------
    frame : int
        Video frame (0-based decode index) the points are on.
    points : tuple of (x, y)
        Image px on that frame; every set of a run names the same markers
        in the same order.
    """

    frame: int
    points: tuple[tuple[float, float], ...]

    @property
    def xy(self) -> np.ndarray:
        """The points as an (N, 2) float array, px."""
        return np.asarray(self.points, np.float64).reshape(-1, 2)


def seed_sets(seeds, seed_frames: int | Sequence[int] | None = None) -> tuple[SeedSet, ...]:
    """The seed sets of a run, checked.

    Parameters
    ----------
    seeds : str, (N, 2) array_like, SeedSet, or a sequence of str / SeedSet
        One set (``"X,Y;X,Y"`` or points), or several (one ``--seed`` each).
    seed_frames : int, sequence of int or None
        The frame of each set given as text/points (``--seed-frame``, once
        per ``--seed``); None: frame 0 for a single set.

    Returns
    -------
    tuple of SeedSet
        In increasing frame order.

    Raises
    ------
    InputError
        One line naming ``--seed`` / ``--seed-frame``, the value and what
        was expected: an empty or malformed set, a count of frames that does
        not match the count of sets, frames not increasing or negative, sets
        with different numbers of points.
    """
    if isinstance(seeds, SeedSet):
        raw = [seeds]
    elif isinstance(seeds, str):
        raw = [seeds]
    elif isinstance(seeds, (list, tuple)) and seeds and all(isinstance(s, (str, SeedSet)) for s in seeds):
        raw = list(seeds)
    else:
        raw = [seeds]
    if seed_frames is None:
        frames = [None] * len(raw)
        if len(raw) > 1 and not all(isinstance(s, SeedSet) for s in raw):
            raise InputError(f"--seed-frame: missing; expected one --seed-frame per --seed when --seed is given "
                             f"{len(raw)} times")
    else:
        frames = [seed_frames] if isinstance(seed_frames, (int, np.integer)) else list(seed_frames)
        if len(frames) != len(raw):
            raise InputError(f"--seed-frame: got {len(frames)} value(s) for {len(raw)} --seed set(s); expected one "
                             f"--seed-frame per --seed")
    out: list[SeedSet] = []
    for s, f in zip(raw, frames):
        if isinstance(s, SeedSet):
            if f is not None and f != s.frame:
                raise InputError(f"--seed-frame: got {f} for a seed set of frame {s.frame}")
            pts, f = s.xy, s.frame
            if len(pts) == 0 or not np.isfinite(pts).all():
                raise InputError(f"--seed: got {s.points!r} for frame {s.frame}, expected {_SEED_FORM}")
        else:
            pts = parse_seeds(s)
            f = 0 if f is None else f
        f = check_number("--seed-frame", f, ge=0, integer=True)
        if out and f <= out[-1].frame:
            raise InputError(f"--seed-frame: got {f} after {out[-1].frame}; expected increasing frame numbers, "
                             f"one per --seed")
        if out and len(pts) != len(out[0].points):
            raise InputError(f"--seed: the set for frame {f} has {len(pts)} point(s), expected {len(out[0].points)} "
                             f"like the set for frame {out[0].frame} (the same markers, in the same order)")
        out.append(SeedSet(int(f), tuple((float(x), float(y)) for x, y in pts)))
    return tuple(out)


def _fmt(p) -> str:
    return f"{p[0]:g},{p[1]:g}"


# ----------------------------------------------------------------------------- image helpers
def _grey(bgr: np.ndarray) -> np.ndarray:
    g = cv2.cvtColor(np.ascontiguousarray(bgr), cv2.COLOR_BGR2GRAY) if bgr.ndim == 3 else bgr
    return g.astype(np.float32)


def _parabola(fm: float, f0: float, fp: float) -> float:
    """Vertex offset (in steps, within ±0.5) of the parabola through three samples."""
    den = fm - 2.0 * f0 + fp
    if not np.isfinite(den) or den >= 0:
        return 0.0
    return float(np.clip(0.5 * (fm - fp) / den, -0.5, 0.5))


def _masked_corr(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """Correlation coefficient of two images over ``mask``."""
    a = a[mask > 0].astype(np.float64)
    b = b[mask > 0].astype(np.float64)
    a, b = a - a.mean(), b - b.mean()
    d = math.sqrt(float((a * a).sum() * (b * b).sum()))
    return float((a * b).sum() / d) if d > 0 else 0.0


def _wrap_deg(a):
    return (a + 180.0) % 360.0 - 180.0


def _ratio(other: float, peak: float) -> float:
    """``(1 - other) / (1 - peak)`` clipped to [0, 1000] (1 − correlation: a squared distance)."""
    return float(min(max(1.0 - other, 0.0) / max(1.0 - peak, 1e-3), 1000.0))


def _rotation_centre(before: np.ndarray, after: np.ndarray, dtheta_deg: float) -> np.ndarray | None:
    """The fixed point of the rigid motion turning by ``dtheta_deg`` that takes points ``before`` to ``after``
    ((M, 2) px, M ≥ 1), least squares; None when it hardly turned (< 1°: a translation)."""
    if len(before) == 0 or abs(dtheta_deg) < 1.0:
        return None
    rot = rotation_matrix(math.radians(dtheta_deg))
    # after - c = R (before - c)  <=>  (I - R) c = after - R before
    b = (after - before @ rot.T).mean(0)
    return np.linalg.solve(np.eye(2) - rot, b)


def _local_maxima(s: np.ndarray) -> np.ndarray:
    """Boolean mask of the 8-neighbour local maxima of each map of ``s`` (A, h, w)."""
    p = np.pad(s, ((0, 0), (1, 1), (1, 1)), constant_values=-np.inf)
    h, w = s.shape[1:]
    m = s.copy()
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            if dy != 1 or dx != 1:
                np.maximum(m, p[:, dy:dy + h, dx:dx + w], out=m)
    return (s >= m) & np.isfinite(s)


@dataclass(frozen=True)
class TemplateMatch:
    """The best pose of one template in one search window, and how distinctive it is.

    Attributes
    ----------
    xy : ndarray (2,)
        Matched position of the seed point, image px (fine pose; the coarse
        one when ``aligned`` is False).
    angle_deg : float
        Matched rotation of the template, degrees, CCW on screen, unwrapped
        nearest the prediction.
    score : float
        Fine score: correlation coefficient over the template's disc at the
        aligned pose (the coarse peak when not aligned).
    peak : float
        Best coarse score (``TM_CCOEFF_NORMED`` over the square).
    competitor : float
        Best competing coarse peak in the same window (a local maximum
        farther than the exclusion radius, or the exclusion angle, from the
        best); -1 when there is none.
    edge : bool
        The best peak lies on the border of the window (not a verified maximum).
    aligned : bool
        The fine alignment converged near the coarse pose.
    """

    xy: np.ndarray
    angle_deg: float
    score: float
    peak: float
    competitor: float
    edge: bool
    aligned: bool

    @property
    def ratio(self) -> float:
        """``(1 - competitor) / (1 - peak)``, at most 1000: how many times farther from a perfect match the
        best competing peak is than the match (the ratio test, :attr:`TemplateParams.min_competitor_ratio`)."""
        return _ratio(self.competitor, self.peak)


class _Seed:
    """Reference appearance of one seed: the seed-frame patch and its rotations."""

    def __init__(self, grey0: np.ndarray, xy: np.ndarray, t: int, circle_step_deg: float) -> None:
        self.t = t
        self.ct = (t - 1) / 2.0  # template centre in template px
        big = int(math.ceil(t * math.sqrt(2))) + 4
        self.cb = (big - 1) / 2.0
        c = (float(xy[0]), float(xy[1]))
        self.tpl = cv2.getRectSubPix(grey0, (t, t), c)  # centred on the seed exactly
        self.big = cv2.getRectSubPix(grey0, (big, big), c)
        self.mask = np.zeros((t, t), np.uint8)
        cv2.circle(self.mask, (int(round(self.ct * 16)), int(round(self.ct * 16))), int(16 * (t / 2.0 - 1)), 255,
                   -1, cv2.LINE_8, 4)
        self._fine_sigma: float | None = None
        n = int(round(360.0 / circle_step_deg))
        #: the whole-circle bank: fixed angles (deg) and their rotated templates, made once
        self.circle = (360.0 / n) * np.arange(n)
        self.circle_tpl = [self.rotated(float(a)) for a in self.circle]
        #: best competing coarse peak on the seed frame (set by the tracker)
        self.background = -1.0

    def _prepare_fine(self, sigma: float) -> None:
        """Steepest-descent images and Hessian of the masked, smoothed reference."""
        tpl = cv2.GaussianBlur(self.tpl, (0, 0), sigma) if sigma > 0 else self.tpl
        ys, xs = np.nonzero(self.mask)
        u, v = xs - self.ct, ys - self.ct
        gx = cv2.Sobel(tpl, cv2.CV_32F, 1, 0, ksize=1, scale=0.5)[ys, xs].astype(np.float64)
        gy = cv2.Sobel(tpl, cv2.CV_32F, 0, 1, ksize=1, scale=0.5)[ys, xs].astype(np.float64)
        # warp (u, v) -> (cx + c u + s v, cy - s u + c v): CCW on screen by a (y down);
        # its derivatives at the identity: d/da = (v, -u), d/dcx = (1, 0), d/dcy = (0, 1)
        sd = np.stack([gx * v - gy * u, gx, gy], axis=1)
        self._sd = sd
        self._hinv = np.linalg.inv(sd.T @ sd)
        t = tpl[ys, xs].astype(np.float64)
        self._t_mean, self._t_std = float(t.mean()), float(t.std())
        self._t_vals = t
        self._idx = (ys, xs)
        self._fine_sigma = sigma

    def align(self, img: np.ndarray, cx: float, cy: float, ang_deg: float, sigma: float):
        """Inverse-compositional Lucas-Kanade for rotation + translation (grey level gain/offset free).

        Returns ((x, y) of the seed in ``img`` px, angle_deg, correlation) or None.
        """
        if self._fine_sigma != sigma:
            self._prepare_fine(sigma)
        if sigma > 0:
            img = cv2.GaussianBlur(img, (0, 0), sigma)
        ys, xs = self._idx
        a = math.radians(ang_deg)
        wm = np.array([[math.cos(a), math.sin(a), cx], [-math.sin(a), math.cos(a), cy], [0.0, 0.0, 1.0]])
        shift = np.array([[1.0, 0.0, -self.ct], [0.0, 1.0, -self.ct], [0.0, 0.0, 1.0]])  # template px -> (u, v)
        h, w = img.shape
        vals = None
        for _ in range(_FINE_ITERATIONS):
            m = (wm @ shift)[:2].astype(np.float32)
            warped = cv2.warpAffine(img, m, (self.t, self.t), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan"))
            vals = warped[ys, xs].astype(np.float64)
            if not np.isfinite(vals).all():
                return None  # the template left the crop
            sd_i = vals.std()
            if sd_i <= 1e-6:
                return None
            err = (vals - vals.mean()) * (self._t_std / sd_i) - (self._t_vals - self._t_mean)
            da, dx, dy = self._hinv @ (self._sd.T @ err)
            c, sn = math.cos(da), math.sin(da)
            inc = np.array([[c, sn, dx], [-sn, c, dy], [0.0, 0.0, 1.0]])
            wm = wm @ np.linalg.inv(inc)
            if abs(math.degrees(da)) < _FINE_TOL_DEG and math.hypot(dx, dy) < _FINE_TOL_PX:
                break
        x, y = float(wm[0, 2]), float(wm[1, 2])
        if math.hypot(x - cx, y - cy) > 3.0 or not (0 <= x < w and 0 <= y < h):
            return None  # ran away from the coarse peak
        ang = math.degrees(math.atan2(wm[0, 1], wm[0, 0]))
        # correlation at the final pose
        m = (wm @ shift)[:2].astype(np.float32)
        warped = cv2.warpAffine(img, m, (self.t, self.t), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan"))
        vals = warped[ys, xs].astype(np.float64)
        if not np.isfinite(vals).all():
            return None
        d = vals - vals.mean()
        den = math.sqrt(float((d * d).sum())) * self._t_std * math.sqrt(len(d))
        rho = float((d * (self._t_vals - self._t_mean)).sum() / den) if den > 0 else 0.0
        return (x, y), ang_deg + _wrap_deg(ang - ang_deg), rho

    def rotated(self, angle_deg: float) -> np.ndarray:
        """The reference rotated CCW on screen by ``angle_deg`` about the seed, (t, t)."""
        m = cv2.getRotationMatrix2D((self.cb, self.cb), angle_deg, 1.0)
        m[:, 2] -= self.cb - self.ct
        return cv2.warpAffine(self.big, m, (self.t, self.t), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _search(img: np.ndarray, s: _Seed, angles: np.ndarray, tpls, *, full_circle: bool, exclusion_px: float,
            exclusion_deg: float):
    """Coarse search of template ``s`` in ``img`` over ``angles``: best and competing peak.

    Returns (cx, cy, angle_deg, peak, competitor, edge) in ``img`` px (template centre), or None
    when the window is too small or the scores are not finite.
    """
    t = s.t
    if img.shape[0] < t + 2 or img.shape[1] < t + 2:
        return None
    sc = np.stack([cv2.matchTemplate(img, tp, cv2.TM_CCOEFF_NORMED) for tp in tpls])
    sc = np.where(np.isfinite(sc), sc, -1.0)
    j, by, bx = np.unravel_index(int(np.argmax(sc)), sc.shape)
    peak = float(sc[j, by, bx])
    n_a, h, w = sc.shape
    # the best competing peak: a local maximum outside the exclusion disc (or far enough in angle)
    yy, xx = np.ogrid[:h, :w]
    near = (yy - by) ** 2 + (xx - bx) ** 2 <= exclusion_px**2
    close = np.abs(_wrap_deg(angles - angles[j])) < exclusion_deg
    outside = ~(close[:, None, None] & near[None])
    cand = _local_maxima(sc) & outside
    if cand.any():
        competitor = float(sc[cand].max())
    else:  # a smooth map with one maximum: its highest point outside the exclusion (a shoulder) competes
        competitor = float(sc[outside].max()) if outside.any() else -1.0
    edge = bool(bx == 0 or by == 0 or bx == w - 1 or by == h - 1)
    dx = _parabola(sc[j, by, bx - 1], peak, sc[j, by, bx + 1]) if 0 < bx < w - 1 else 0.0
    dy = _parabola(sc[j, by - 1, bx], peak, sc[j, by + 1, bx]) if 0 < by < h - 1 else 0.0
    step = float(angles[1] - angles[0]) if n_a > 1 else 0.0
    if n_a > 2 and 0 < j < n_a - 1:
        da = _parabola(sc[j - 1, by, bx], peak, sc[j + 1, by, bx])
    elif n_a > 2 and full_circle:  # neighbours wrap round
        da = _parabola(sc[j - 1, by, bx], peak, sc[(j + 1) % n_a, by, bx])
    else:
        da = 0.0
    return bx + dx + s.ct, by + dy + s.ct, float(angles[j]) + da * step, peak, competitor, edge


class TemplateTracker:
    """Frame-by-frame template tracker of one or more seeded markers.

    Parameters
    ----------
    seeds : str, (N, 2) array_like, SeedSet or sequence of SeedSet
        Points on the marker(s), image px, on their seed frame(s) (see
        :func:`seed_sets`).
    params : TemplateParams
    frame_size : (width, height)
    source : str
        Name used in error messages.
    seed_frames : int, sequence of int or None
        Frames of the seed sets given as text/points (:func:`seed_sets`).

    Notes
    -----
    Feed frames in order with :meth:`update`; frames before the first seed
    frame are ``lost``.  Collect the table with :meth:`table` (the dot
    tracker's columns, docs/theta-csv.md, one ``m{i}`` pair per seed, plus
    ``match_score`` and ``match_ratio``).  :attr:`rejected` counts the
    rejections by test (:data:`REJECT_REASONS`); :meth:`matches` lists every
    seed match evaluated (for measuring score distributions).
    """

    def __init__(self, seeds, params: TemplateParams, frame_size: tuple[int, int], *, source: str = "video",
                 seed_frames: int | Sequence[int] | None = None) -> None:
        self.tparams = params
        self.width, self.height = int(frame_size[0]), int(frame_size[1])
        self.source = source
        self.sets = seed_sets(seeds, seed_frames)
        self.log = FrameLog(extra=("match_score", "match_ratio"))
        self.first_tracked: int | None = None
        w, h = self.width, self.height
        half = params.template_px / 2.0
        for ss in self.sets:
            for p in ss.xy:
                if not (-0.5 <= p[0] < w - 0.5 and -0.5 <= p[1] < h - 0.5):
                    raise InputError(f"--seed {_fmt(p)}: outside the {w}x{h} frame of {source}")
                if p[0] - half < -0.5 or p[1] - half < -0.5 or p[0] + half > w - 0.5 or p[1] + half > h - 0.5:
                    raise InputError(
                        f"--seed {_fmt(p)}: too close to the edge of the {w}x{h} frame of {source} for a "
                        f"{params.template_px} px template"
                    )
        self.seeds = self.sets[0].xy  # the first set: θ = 0 there
        self.n = len(self.seeds)
        self.radius = half
        self.rejected = {k: 0 for k in REJECT_REASONS}
        #: frames where θ was re-acquired by a whole-circle search after a long loss (turn count not known)
        self.resumed: list[int] = []
        #: first frame from which θ is unknown by whole turns (every frame from it on is lost), or None
        self.turns_lost_from: int | None = None
        self._match_rows: list[tuple] = []
        self._next_set = 0
        self._templates: list[_Seed] = []
        self._ref = self.seeds.copy()  # reference points of the current set
        self._ref_theta = 0.0  # θ (image) of the current set's frame relative to the first set's
        self._ref_plane = 0.0  # the same in the object's plane (point_map)
        self._pos = self.seeds.copy()
        self._vel = np.zeros_like(self.seeds)
        self._centre: np.ndarray | None = None  # centre of rotation of the last frame-to-frame motion, px
        self._theta = 0.0  # image θ, deg
        self._omega = 0.0  # deg/s
        self._omega_known = False
        self._plane_last = 0.0
        self._t_last = 0.0
        self._last_index = -1
        self._lost_run = 0
        self._chain: tuple | None = None  # (first tentative index, verified state) while a match awaits confirmation
        self._confirmed = 0

    # ----------------------------------------------------------------- seeding
    def _cut_templates(self, frame: Frame, pts: np.ndarray) -> list[_Seed]:
        p_ = self.tparams
        t = p_.template_px
        out = []
        for p in pts:
            pad = t + 4
            box = (int(p[0]) - pad, int(p[1]) - pad, int(p[0]) + pad + 2, int(p[1]) + pad + 2)
            x0, y0 = max(box[0], 0), max(box[1], 0)
            g = _grey(frame.bgr(box))
            s = _Seed(g, p - (x0, y0), t, 2.0 * p_.angle_step_deg)
            sd = float(s.tpl[s.mask > 0].std())
            where = f"on frame {frame.index} of {self.source}"
            if sd < p_.min_contrast:
                raise InputError(
                    f"--seed {_fmt(p)}: featureless area {where} (grey-level std {sd:.1f} < {p_.min_contrast:g} in "
                    f"the {t} px template); put it on the printed marker"
                )
            blur = cv2.GaussianBlur(s.tpl, (0, 0), 1.5)
            same = max(
                _masked_corr(blur, cv2.GaussianBlur(s.rotated(a), (0, 0), 1.5), s.mask) for a in (-10.0, 10.0)
            )
            if same > 1.0 - p_.min_rotation_contrast:
                raise InputError(
                    f"--seed {_fmt(p)}: the area around it {where} looks the same rotated (correlation "
                    f"{same:.3f} at 10 deg; a round dot or a plain patch?); put it on a printed pattern without "
                    f"rotational symmetry"
                )
            # the background level: the best competing peak around the seed on its own frame
            r = self._search_one(frame, s, p, p_.margin, s.circle, s.circle_tpl, True)
            if r is None:
                raise InputError(f"--seed {_fmt(p)}: too close to the edge {where} for a {t} px template")
            cx, cy, ang, peak, s.background = r[:5]
            home = math.hypot(cx + r[7] - p[0], cy + r[8] - p[1]) <= 1.5 and abs(_wrap_deg(ang)) <= p_.angle_step_deg
            if not home or (1.0 - s.background) < p_.min_background_ratio * (1.0 - peak):
                raise InputError(
                    f"--seed {_fmt(p)}: the {t} px template is not distinctive {where}: another place or angle "
                    f"within {p_.margin:g} px matches it with score {max(s.background, peak):.3f}, as well as the "
                    f"seed itself (a repeating pattern or a copy of the print?); seed a more distinctive spot or "
                    f"change --template-px"
                )
            out.append(s)
        return out

    def _reseed(self, frame: Frame, ss: SeedSet) -> str:
        """Templates from seed set ``ss`` on this frame; θ continues across a re-seed."""
        pts = ss.xy
        index, time_s = frame.index, frame.time_s
        if getattr(frame, "damaged", False):
            raise InputError(f"--seed-frame {ss.frame}: that frame of {self.source} is damaged (no pixels)")
        p = self.tparams
        if not self._templates:  # the first set: θ = 0
            theta, plane = 0.0, 0.0
            keep_motion = False
            self.first_tracked = index
        else:
            dt = max(time_s - self._t_last, 1e-9)
            theta_p = self._theta + (self._omega * dt if self._omega_known else 0.0)
            if self.n >= 2:
                th = math.degrees(rigid_fit(self.seeds, pts)[0])
                theta = theta_p + _wrap_deg(th - theta_p)
                if p.point_map is not None:
                    pl = math.degrees(rigid_fit(p.point_map(self.seeds), p.point_map(pts))[0])
                    guess = self._plane_last + (theta - self._theta)
                    plane = guess + _wrap_deg(pl - guess)
                else:
                    plane = theta
            else:  # one seed: the old template's rotation found at the new point links the two
                angles = self._templates[0].circle
                r = self._measure(frame, 0, pts[0], p.margin, angles, self._templates[0].circle_tpl, True, theta_p)
                if r is None or self._judge(0, r, count=False) is not None:
                    why = "nothing in the window" if r is None else f"score {r.score:.3f}, competitor ratio {r.ratio:.3g}"
                    raise InputError(
                        f"--seed-frame {ss.frame}: with one seed the new template's rotation is linked to the old "
                        f"one by finding the old template at {_fmt(pts[0])} on that frame, which failed ({why}); "
                        f"give two or more seeds per set"
                    )
                theta = r.angle_deg
                plane = theta if p.point_map is None else self._plane_theta(theta, pts, np.array([True]),
                                                                              ref=self.seeds)
            keep_motion = self._lost_run == 0 and self._omega_known and self._chain is None
        self._templates = self._cut_templates(frame, pts)
        self._ref, self._ref_theta, self._ref_plane = pts.copy(), theta, plane
        if keep_motion:
            dt = max(time_s - self._t_last, 1e-9)
            self._omega = (theta - self._theta) / dt
            self._vel = (pts - self._pos) / dt
            self._centre = _rotation_centre(self._pos, pts, theta - self._theta)
        else:
            self._omega, self._omega_known, self._vel = 0.0, False, np.zeros_like(pts)
            self._centre = None
        self._omega_known = keep_motion
        self._chain, self._confirmed = None, 0
        self._pos, self._theta, self._plane_last = pts.copy(), theta, plane
        self._t_last, self._last_index, self._lost_run = time_s, index, 0
        self._next_set += 1
        if self.turns_lost_from is not None:  # the angle between the sets is known only modulo 360° too
            self.log.add(index, time_s, "lost", np.nan, 0, np.nan, None)
            return "lost"
        self.log.add(index, time_s, "tracked", plane, self.n, np.nan if self.n == 1 else 0.0, pts.copy(),
                     match_score=1.0, match_ratio=float(np.min([_ratio(s.background, 1.0) for s in self._templates])))
        return "tracked"

    # ------------------------------------------------------------------ match
    def _search_one(self, frame: Frame, s: _Seed, pred: np.ndarray, margin: float, angles, tpls, full: bool):
        half = s.t / 2.0 + margin
        x0 = int(max(0, math.floor(pred[0] - half)))
        y0 = int(max(0, math.floor(pred[1] - half)))
        x1 = int(min(self.width, math.ceil(pred[0] + half) + 1))
        y1 = int(min(self.height, math.ceil(pred[1] + half) + 1))
        if x1 - x0 < s.t + 2 or y1 - y0 < s.t + 2:
            return None
        img = _grey(frame.bgr((x0, y0, x1, y1)))
        r = _search(img, s, np.asarray(angles, np.float64), tpls, full_circle=full, exclusion_px=self.tparams.exclusion,
                    exclusion_deg=self.tparams.exclusion_deg)
        if r is None:
            return None
        return (*r, img, x0, y0)

    def _measure(self, frame: Frame, k: int, pred: np.ndarray, margin: float, angles, tpls, full: bool,
                 theta_p: float) -> TemplateMatch | None:
        """Search seed k near ``pred`` and align finely; None if nothing could be measured.

        ``angles`` are rotations of seed k's own template (relative to its seed frame), ``tpls`` the
        rotated templates; the match's angle is returned as image θ (the current set's θ added),
        unwrapped nearest ``theta_p``.
        """
        s = self._templates[k]
        r = self._search_one(frame, s, pred, margin, angles, tpls, full)
        if r is None:
            return None
        cx, cy, ang, peak, comp, edge, img, x0, y0 = r
        fine = s.align(img, cx, cy, ang, self.tparams.fine_sigma_px)
        aligned = fine is not None
        if aligned:
            (cx, cy), ang2, score = fine
            ang2 = ang + _wrap_deg(ang2 - ang)
            if not full:  # the fine angle must stay within the searched bank (plus one step)
                st = self.tparams.angle_step_deg
                aligned = float(np.min(angles)) - st <= ang2 <= float(np.max(angles)) + st
            ang = ang2
        else:
            score = peak
        ang = ang + self._ref_theta
        ang = theta_p + _wrap_deg(ang - theta_p)
        return TemplateMatch(np.array([cx + x0, cy + y0]), float(ang), float(score), peak, comp, edge, aligned)

    def _judge(self, k: int, m: TemplateMatch | None, *, count: bool = True) -> str | None:
        """The first acceptance test seed k's match fails (:data:`REJECT_REASONS`), or None."""
        p = self.tparams
        if m is None or m.score < p.min_score:
            why = "score"
        elif (1.0 - self._templates[k].background) < p.min_background_ratio * (1.0 - m.peak):
            why = "background"
        elif (1.0 - m.competitor) < p.min_competitor_ratio * (1.0 - m.peak):
            why = "ambiguous"
        elif m.edge:
            why = "edge"
        elif not m.aligned:
            why = "alignment"
        else:
            why = None
        if count and why is not None:
            self.rejected[why] += 1
        return why

    def _record_match(self, tag: tuple[int, str], k: int, m: TemplateMatch | None, why: str | None) -> None:
        index, kind = tag
        if m is None:
            self._match_rows.append((index, k, kind, np.nan, np.nan, np.nan, np.nan, np.nan, np.nan,
                                     self._templates[k].background, why or ""))
        else:
            self._match_rows.append((index, k, kind, m.xy[0], m.xy[1], m.angle_deg, m.score, m.peak, m.competitor,
                                     self._templates[k].background, why or ""))

    def probe(self, frame: Frame, k: int, xy, *, angle_deg: float | None = None,
              margin_px: float | None = None) -> TemplateMatch | None:
        """Measure seed k's template around ``xy`` on ``frame`` without changing the tracker's state.

        For measuring score distributions (benchmarks/template_scores.py): the
        narrow bank around ``angle_deg`` (image θ, deg) or, when None, the whole
        circle, in a window of ``margin_px`` (default :attr:`TemplateParams.margin`)
        around ``xy`` (px).  The tracker must have been seeded.
        """
        s = self._templates[k]
        m = self.tparams.margin if margin_px is None else float(margin_px)
        if angle_deg is None:
            return self._measure(frame, k, np.asarray(xy, np.float64), m, s.circle, s.circle_tpl, True, self._theta)
        st = self.tparams.angle_step_deg
        rel = float(angle_deg) - self._ref_theta + st * np.arange(-self.tparams.angle_steps, self.tparams.angle_steps + 1)
        return self._measure(frame, k, np.asarray(xy, np.float64), m, rel, [s.rotated(float(a)) for a in rel], False,
                             float(angle_deg))

    @property
    def backgrounds(self) -> tuple[float, ...]:
        """Each current template's background level (best competing peak on its seed frame)."""
        return tuple(s.background for s in self._templates)

    def matches(self) -> pd.DataFrame:
        """Every seed match evaluated: ``frame, seed, search`` (narrow / circle / reacquire), ``x_px, y_px,
        angle_deg`` (matched pose, image px; image θ), ``score, peak,
        competitor, background`` (correlations) and ``rejected`` (the first failed test, '' if accepted)."""
        import pandas as pd

        return pd.DataFrame(self._match_rows, columns=["frame", "seed", "search", "x_px", "y_px", "angle_deg", "score",
                                                       "peak", "competitor", "background", "rejected"])

    # ----------------------------------------------------------------- update
    def update(self, frame: Frame) -> str:
        """Process the next frame; returns its status (``tracked`` or ``lost``; a tentative match says
        ``tracked`` and may be set back to ``lost`` later, see the class notes)."""
        index, time_s = frame.index, frame.time_s
        if self._next_set < len(self.sets) and index == self.sets[self._next_set].frame:
            return self._reseed(frame, self.sets[self._next_set])
        if self.turns_lost_from is not None:  # θ is known only modulo 360° from there on
            self.log.add(index, time_s, "lost", np.nan, 0, np.nan, None)
            return "lost"
        if not self._templates or getattr(frame, "damaged", False):
            if self._templates:
                self._lost(index, time_s)
            else:
                self.log.add(index, time_s, "lost", np.nan, 0, np.nan, None)
            return "lost"
        p = self.tparams
        dt = max(time_s - self._t_last, 1e-9)
        lost = self._lost_run
        theta_p = self._theta + self._omega * dt
        step = p.angle_step_deg
        n = self.n
        wide = whole_circle = False
        if lost <= p.max_gap_frames:
            k = min(p.angle_steps * (1 + lost), int(math.ceil(180.0 / step)))
            angles = theta_p + step * np.arange(-k, k + 1)
            preds = self._predict(dt)
            margins = self._margins(preds, lost)
            results = self._try(frame, preds, margins, angles, theta_p)
            tag = (index, "narrow")
            if not self._omega_known and self._combine(results, theta_p, tag=None) is None:
                # the angular velocity is not known (after a seed or a re-acquisition): the whole circle
                for i, m in enumerate(results):
                    self._record_match(tag, i, m, self._judge(i, m, count=False))
                results = self._try(frame, preds, margins, None, theta_p)
                tag, wide = (index, "circle"), True
        elif (lost - p.max_gap_frames) % p.reacquire_every == 0:
            # the gate keeps growing with the frames lost, in angle up to the whole circle and in position
            # up to reacquire_px, around the constant-velocity prediction
            k = p.angle_steps * (1 + lost)
            angles = None if k * step >= 180.0 else theta_p + step * np.arange(-k, k + 1)
            preds = self._predict(dt)
            margins = self._margins(preds, lost)
            results = self._try(frame, preds, margins, angles, theta_p)
            tag, wide = (index, "reacquire"), True
            whole_circle = angles is None
        else:
            self._lost(index, time_s)
            return "lost"
        out = self._combine(results, theta_p, tag=tag)
        if out is None:
            self._lost(index, time_s)
            return "lost"
        theta, xy, used, res, score, ratio = out
        if whole_circle:  # the turns made while lost are counted only if the object cannot have made one
            gap_s = max(time_s - self._t_last, 0.0)
            w_last = abs(self._omega) if self._omega_known else 0.0
            if (w_last + p.turn_speed_deg_s) * gap_s >= 180.0:
                self._lost(index, time_s)
                self.rejected["turns"] += 1
                self.turns_lost_from = index
                return "lost"
            self.resumed.append(index)
        if wide and p.confirm_frames > 0:
            if self._chain is None:
                self._chain = (index, self._state())
            self._confirmed = 0
        elif self._chain is not None:
            self._confirmed += 1
            if self._confirmed >= p.confirm_frames:
                self._chain = None
        seen = ~np.isnan(xy[:, 0])
        if lost == 0 or (lost <= p.max_gap_frames and self._omega_known):
            # velocity over the frame (or the mean over a short gap whose motion was predicted)
            self._omega = (theta - self._theta) / dt
            self._vel = np.where(seen[:, None], (xy - self._pos) / dt, 0.0)
            self._omega_known = True
            self._centre = _rotation_centre(self._pos[seen], xy[seen], theta - self._theta)
        else:  # the turns made during a longer gap are not known: nor is the velocity
            self._omega, self._omega_known, self._vel = 0.0, False, np.zeros_like(self._vel)
            self._centre = None
        # unseen seeds follow the rigid motion of the seen ones
        rot = rotation_matrix(math.radians(theta - self._ref_theta))
        tr = (xy[seen] - self._ref[seen] @ rot.T).mean(0)
        self._pos = np.where(seen[:, None], xy, self._ref @ rot.T + tr)
        theta_out = theta if p.point_map is None else self._plane_theta(theta, xy, seen)
        self._theta, self._t_last, self._last_index, self._lost_run = theta, time_s, index, 0
        self.log.add(index, time_s, "tracked", theta_out, used, res, xy, match_score=score, match_ratio=ratio)
        return "tracked"

    def _predict(self, dt: float) -> np.ndarray:
        """Each seed's predicted position after ``dt`` s, (N, 2) px: the last rigid motion continued (constant
        angular velocity about the last motion's centre of rotation; constant velocity when it hardly turned)."""
        if self._omega_known and self._centre is not None:
            rot = rotation_matrix(math.radians(self._omega * dt))
            return (self._pos - self._centre) @ rot.T + self._centre
        return self._pos + self._vel * dt

    def _margins(self, preds: np.ndarray, lost: int) -> list[float]:
        """Each seed's search margin (the position gate), px: ``margin`` × (1 + lost frames) plus half the
        predicted step, at most ``reacquire_px``."""
        p = self.tparams
        cap = p.reacquire_px if p.reacquire_px is not None else 2.0 * p.template_px
        step = np.hypot(*(preds - self._pos).T)
        return [float(min(cap, p.margin * (1 + lost) + 0.5 * st)) for st in step]

    def _try(self, frame: Frame, preds, margins, angles, theta_p: float) -> list:
        """Every seed's match near ``preds``: over ``angles`` (image θ, deg) or, if None, the whole circle."""
        out = []
        for i in range(self.n):
            s = self._templates[i]
            if angles is None:
                m = self._measure(frame, i, preds[i], margins[i], s.circle, s.circle_tpl, True, theta_p)
            else:
                rel = np.asarray(angles, np.float64) - self._ref_theta
                m = self._measure(frame, i, preds[i], margins[i], rel, [s.rotated(float(a)) for a in rel], False,
                                  theta_p)
            out.append(m)
        return out

    def _state(self) -> tuple:
        return (self._theta, self._omega, self._omega_known, self._pos.copy(), self._vel.copy(), self._centre,
                self._t_last, self._last_index, self._plane_last)

    def _lost(self, index: int, time_s: float) -> None:
        """Record a lost frame; a tentative match awaiting confirmation is withdrawn."""
        if self._chain is not None:
            first, st = self._chain
            self.log.unmark_from(first)
            self.rejected["unconfirmed"] += 1
            self.resumed = [f for f in self.resumed if f < first]
            (self._theta, self._omega, self._omega_known, self._pos, self._vel, self._centre, self._t_last,
             self._last_index, self._plane_last) = st
            self._chain, self._confirmed = None, 0
            self._lost_run = index - self._last_index - 1
        self._lost_run += 1
        self.log.add(index, time_s, "lost", np.nan, 0, np.nan, None)

    def _plane_theta(self, theta_img: float, xy: np.ndarray, seen: np.ndarray, *, ref: np.ndarray | None = None) -> float:
        """θ in the object's plane (``TemplateParams.point_map``), unwrapped against the last plane θ.

        ≥ 2 seeds: the rigid fit of the mapped positions (relative to the
        current set's reference points, plus that set's plane θ).  One seed:
        the template's orientation mapped through the map at the seed (a
        10 px vector, i.e. the map's local linear part), relative to the
        first seed frame's.
        """
        pm = self.tparams.point_map
        idx = np.flatnonzero(seen)
        if len(idx) >= 2:
            r = self._ref if ref is None else ref
            base = self._ref_plane if ref is None else 0.0
            th = base + math.degrees(rigid_fit(pm(r[idx]), pm(xy[idx]))[0])
        else:
            i = idx[0]

            def heading(pos, a_deg):
                a = math.radians(a_deg)
                q = pm(np.array([pos, pos + 10.0 * np.array([math.cos(a), -math.sin(a)])]))
                d = q[1] - q[0]
                return math.degrees(math.atan2(-d[1], d[0]))

            # the seed point on the first set, for the 0 of the heading
            th = heading(xy[i], theta_img) - heading(self.seeds[i], 0.0)
        guess = self._plane_last + (theta_img - self._theta)
        self._plane_last = guess + _wrap_deg(th - guess)
        return self._plane_last

    def _combine(self, results: list, theta_p: float, *, tag: tuple[int, str] | None):
        """θ, positions (NaN where unmatched), seeds used, residual, lowest score, lowest ratio; or None.

        With a ``tag`` (frame, search kind) the seed and frame verdicts are counted in :attr:`rejected`
        and recorded for :meth:`matches`; without, nothing is counted (a trial).
        """
        count = tag is not None
        p = self.tparams
        n = self.n
        xy = np.full((n, 2), np.nan)
        ang = np.full(n, np.nan)
        sc = np.full(n, np.nan)
        mg = np.full(n, np.nan)
        for i, r in enumerate(results):
            why = self._judge(i, r, count=count)
            if count:
                self._record_match(tag, i, r, why)
            if why is None:
                xy[i], ang[i], sc[i], mg[i] = r.xy, r.angle_deg, r.score, r.ratio
        need = min(n, p.min_seeds if p.min_seeds is not None else 2)
        while True:
            seen = np.flatnonzero(~np.isnan(xy[:, 0]))
            if len(seen) < need or len(seen) == 0:
                return None
            if len(seen) == 1:
                i = seen[0]
                return float(ang[i]), xy, 1, np.nan, float(sc[i]), float(mg[i])
            th, t, res = rigid_fit(self._ref[seen], xy[seen])
            theta = theta_p + _wrap_deg(self._ref_theta + math.degrees(th) - theta_p)
            if res <= p.max_residual_px:
                off = np.abs(_wrap_deg(ang[seen] - theta))
                if off.max() <= p.max_angle_disagreement_deg:
                    return theta, xy, len(seen), float(res), float(np.nanmin(sc[seen])), float(np.nanmin(mg[seen]))
                why, worst = "angle", seen[np.argmax(off)]
            else:
                fit = self._ref[seen] @ rotation_matrix(th).T + t
                why, worst = "geometry", seen[np.argmax(np.hypot(*(fit - xy[seen]).T))]
            if count:
                self.rejected[why] += 1
            if len(seen) == 2:
                return None  # which one is wrong cannot be told
            xy[worst] = np.nan

    # ----------------------------------------------------------------- output
    def finish(self) -> None:
        """End of the video: a tentative match still awaiting confirmation is withdrawn, and a seed set whose
        frame was never reached is an error."""
        if self._chain is not None:
            self.log.unmark_from(self._chain[0])
            self.rejected["unconfirmed"] += 1
            self.resumed = [f for f in self.resumed if f < self._chain[0]]
            self._chain = None
        if self._next_set < len(self.sets):
            f = self.sets[self._next_set].frame
            raise InputError(f"--seed-frame {f}: {self.source} has only {len(self.log)} frames (0 to {len(self.log) - 1})")

    def table(self) -> pd.DataFrame:
        """The dot tracker's columns (docs/theta-csv.md), one ``m{i}`` pair per seed, then ``match_score``
        (lowest fine score of the seeds used) and ``match_ratio`` (lowest :attr:`TemplateMatch.ratio`)."""
        if not len(self.log):
            raise InputError(f"{self.source}: no frames were processed")
        return self.log.table(n_markers=self.n, max_gap_frames=self.tparams.max_gap_frames)


def track_video_template(
    path: str | Path,
    seeds,
    *,
    seed_frame: int | Sequence[int] | None = None,
    params: TemplateParams = TemplateParams(),
    progress: Callable[[int, int | None], None] | None = None,
    tracker_out: list | None = None,
) -> tuple[pd.DataFrame, TrackSummary]:
    """Track seeded printed markers through a whole video by template matching.

    Parameters
    ----------
    path : str or Path
        The video.
    seeds : str, (N, 2) array_like, SeedSet or sequence of str / SeedSet
        ``"X,Y[;X,Y...]"`` or points, image px on the seed frame, on the
        marker(s); several sets re-seed (:func:`seed_sets`).
    seed_frame : int, sequence of int or None
        Frame of each seed set (``--seed-frame``); None: 0.
    params : TemplateParams
    progress : callable(frames_done, frames_expected) or None
    tracker_out : list or None
        When given, the :class:`TemplateTracker` is appended to it (for its
        :attr:`~TemplateTracker.rejected` counts and :meth:`~TemplateTracker.matches`).

    Returns
    -------
    table : DataFrame
        Columns of :func:`tracker.track.track_video` (``frame, time_s,
        theta_deg, status, dots_used, residual_px, m{i}_x_px, m{i}_y_px``,
        one i per seed) then ``match_score`` and ``match_ratio``.
        ``residual_px`` is empty with one seed.
    summary : TrackSummary
        ``marker_kind`` "templates", ``n_dots`` = number of seeds,
        ``dot_radius_px`` = half the template side.

    Raises
    ------
    InputError
        Unreadable video; a seed outside the frame, too near its edge, on a
        featureless, rotationally symmetric or non-distinctive area (names
        ``--seed``); bad or unreached ``--seed-frame``.
    """
    t_start = time.perf_counter()
    sets = seed_sets(seeds, seed_frame)
    reader = VideoReader(path)
    info = reader.info
    tracker = TemplateTracker(sets, params, (info.width, info.height), source=str(path))
    if tracker_out is not None:
        tracker_out.append(tracker)
    run_frames(tracker, reader, progress)
    tracker.finish()
    df = tracker.table()
    return df, summarise(df, path=path, n_markers=tracker.n, marker_radius_px=tracker.radius,
                         first_tracked_frame=tracker.first_tracked, truncated=reader.truncated, t_start=t_start,
                         marker_kind="templates", details=_details(df, tracker))


def _details(df: pd.DataFrame, tracker: TemplateTracker) -> str:
    """The template part of the summary: template size, seeds, scores, rejections."""
    p = tracker.tparams
    ok = df["status"] == "tracked"
    sets = ", ".join(f"frame {s.frame}" for s in tracker.sets)
    bg = "/".join(fmt_g(b, 2) for b in tracker.backgrounds) if tracker.backgrounds else "-"
    parts = [f"{p.template_px} px templates seeded on {sets}; seed-frame background {bg}"]
    if ok.sum() > 1:
        sc = df.loc[ok, "match_score"].iloc[1:]
        mg = df.loc[ok, "match_ratio"].iloc[1:]
        if len(sc):
            parts.append(f"match score median {sc.median():.2f} (min {sc.min():.2f}), competitor ratio median "
                         f"{mg.median():.3g} (min {mg.min():.3g})")
    rej = ", ".join(f"{k} {v}" for k, v in tracker.rejected.items() if v)
    parts.append(f"rejected: {rej}" if rej else "rejected: none")
    if tracker.resumed:
        shown = ", ".join(map(str, tracker.resumed[:8])) + (" ..." if len(tracker.resumed) > 8 else "")
        parts.append(f"theta resumed after losses on frames {shown} by a whole-circle search (the object could "
                     f"not have made a whole turn while lost)")
    if tracker.turns_lost_from is not None:
        parts.append(f"warning: from frame {tracker.turns_lost_from} on every frame is lost: the markers were "
                     f"found again after a loss long enough for whole turns (turn_speed_deg_s = "
                     f"{tracker.tparams.turn_speed_deg_s:g}), so theta would be known only modulo 360 deg")
    return "; ".join(parts) + "."
