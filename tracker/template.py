"""Appearance (template) tracker for markers that are not coloured dots.

Where the marker is a printed pattern (a pinwheel, a cross, a logo) the user
gives one or more seed points on it on the first frame (``--seed X,Y[;X,Y]``).
From frame 0 a patch around each seed is kept as its reference template; on
every later frame each template is found again over position **and**
rotation inside a small search window around its prediction:

1. *coarse*: a bank of rotated copies of the reference (predicted angle ±
   ``angle_steps`` × ``angle_step_deg``, made with ``cv2.getRotationMatrix2D``
   + ``cv2.warpAffine``), each matched with ``cv2.matchTemplate``
   (``TM_CCOEFF_NORMED``, grey) in the window; the best (position, angle) is
   refined by a parabola through the neighbouring scores in x, in y and in
   angle;
2. *fine*: from there, an inverse-compositional Lucas-Kanade alignment
   (rotation + translation, grey-level gain and offset normalised away, as
   ECC) of the reference, masked to the disc inscribed in the template and
   both smoothed by ``fine_sigma_px``, with the frame; the correlation
   coefficient at the final pose is the match score.  (OpenCV's
   ``findTransformECC`` was tried first: it raised "does not converge" on
   ~40 % of converged noisy frames.)  If the alignment fails the coarse result
   is kept (counted in ``TemplateTracker.n_coarse_only``).

The reference is always the first frame's patch (no refresh: no drift, at
the price of a lower score when lighting or perspective change).

θ (``docs/conventions.md``: degrees, counter-clockwise on screen positive,
unwrapped) is, with one seed, the matched rotation of its template; with ≥ 2
seeds matched, the least-squares rigid fit (:func:`tracker.pattern.rigid_fit`)
of the seeds' reference positions onto their matched positions, as in the
dot tracker.  Statuses, gap interpolation and the table are the dot
tracker's: both keep their rows in a :class:`rotrack.tracker.series.FrameLog`.  Method, parameters and measured accuracy:
``docs/template-tracking.md``.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import cv2
import numpy as np
import pandas as pd

from rotrack.errors import InputError
from rotrack.validate import check_number, show
from rotrack.tracker.pattern import rigid_fit, rotation_matrix
from rotrack.tracker.series import STATUSES, FrameLog, TrackSummary, run_frames, summarise
from rotrack.tracker.video import Frame, VideoReader

__all__ = ["TemplateParams", "TemplateTracker", "parse_seeds", "track_video_template", "STATUSES"]

_FINE_ITERATIONS = 25
_FINE_TOL_DEG = 1e-3
_FINE_TOL_PX = 1e-3


@dataclass(frozen=True)
class TemplateParams:
    """Template-tracker settings (see docs/template-tracking.md).

    Parameters
    ----------
    template_px : int
        Side of the square reference patch cut around each seed on frame 0,
        px.  Only the inscribed disc is used for the fine alignment and the
        score, so what rotates with the marker should fill that disc.
    search_px : float
        Search margin around each predicted position, px; grows by half the
        predicted step and by a factor (1 + lost frames) during a gap.
    angle_step_deg : float
        Spacing of the coarse bank of rotated templates, degrees.
    angle_steps : int
        The bank spans the predicted angle ± ``angle_steps`` steps (± 8° by
        default); ×(1 + lost frames) during a gap.
    min_score : float
        Lowest match score (correlation coefficient, 1 = identical) for a
        seed to count as matched.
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
    max_gap_frames : int
        Longest run of lost frames filled by interpolation (as in
        :class:`tracker.track.TrackParams`).
    reacquire_every : int
        After a loss longer than ``max_gap_frames``, a wide search at all
        angles is made every this many frames.
    reacquire_px : float or None
        Half-size of that wide search window around the last known
        position, px; None: 4 × ``template_px``.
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
    min_contrast: float = 6.0
    min_rotation_contrast: float = 0.02
    max_residual_px: float = 2.0
    max_gap_frames: int = 6
    reacquire_every: int = 5
    reacquire_px: float | None = None
    fine_sigma_px: float = 1.0
    point_map: Callable[[np.ndarray], np.ndarray] | None = None

    def __post_init__(self) -> None:
        def num(name, **bounds):
            object.__setattr__(self, name, check_number(name, getattr(self, name), **bounds))

        num("template_px", integer=True, ge=12, le=512, unit="px")
        num("search_px", gt=0, le=1e5, unit="px")
        num("angle_step_deg", gt=0, le=30, unit="deg")
        num("angle_steps", integer=True, ge=1, le=1000)
        num("min_score", gt=0, lt=1)
        num("min_contrast", ge=0)
        num("min_rotation_contrast", ge=0, lt=1)
        num("max_residual_px", gt=0, unit="px")
        num("max_gap_frames", integer=True, ge=0, le=1e9)
        num("reacquire_every", integer=True, ge=1, le=1e9)
        if self.reacquire_px is not None:
            num("reacquire_px", gt=0, le=1e5, unit="px")
        num("fine_sigma_px", ge=0, le=100, unit="px")
        if self.point_map is not None and not callable(self.point_map):
            raise InputError(f"point_map = {show(self.point_map)} is invalid: expected a function (N, 2) -> (N, 2) or None")


_NUM = r"\s*[-+]?(?:\d+\.?\d*|\.\d+)\s*"
_PAIR = re.compile(rf"^({_NUM}),({_NUM})$")


def parse_seeds(text: str | Sequence[Sequence[float]]) -> np.ndarray:
    """Seeds from ``"X,Y[;X,Y...]"`` (the CLI's ``--seed``) or a sequence of (x, y); (N, 2) px.

    Raises
    ------
    InputError
        One line naming ``--seed`` and the value.
    """
    if isinstance(text, str):
        parts = [p for p in text.split(";") if p.strip()]
        if not parts:
            raise InputError(f"--seed: got {text!r}, expected X,Y[;X,Y...] (pixels on the first frame)")
        out = []
        for p in parts:
            m = _PAIR.match(p)
            if not m:
                raise InputError(f"--seed: got {p.strip()!r} in {text!r}, expected X,Y[;X,Y...] (pixels on the first frame)")
            out.append((float(m.group(1)), float(m.group(2))))
        return np.asarray(out, np.float64)
    try:
        arr = np.asarray(text, np.float64).reshape(-1, 2)
    except (TypeError, ValueError):
        raise InputError(f"--seed: got {text!r}, expected X,Y[;X,Y...] (pixels on the first frame)") from None
    if len(arr) == 0 or not np.isfinite(arr).all():
        raise InputError(f"--seed: got {text!r}, expected X,Y[;X,Y...] (pixels on the first frame)")
    return arr


def _fmt(p) -> str:
    return f"{p[0]:g},{p[1]:g}"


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


def _wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


class _Seed:
    """Reference appearance of one seed: the frame-0 patch and its rotations."""

    def __init__(self, grey0: np.ndarray, xy: np.ndarray, t: int) -> None:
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



class TemplateTracker:
    """Frame-by-frame template tracker of one or more seeded markers.

    Parameters
    ----------
    seeds : (N, 2) array_like or str
        Points on the marker(s) on the first frame fed, image px.
    params : TemplateParams
    frame_size : (width, height)
    source : str
        Name used in error messages.

    Notes
    -----
    Feed frames in order with :meth:`update` (the first one defines the
    templates); collect the table with :meth:`table` (columns of
    the dot tracker's table (docs/theta-csv.md), one ``m{i}`` pair per seed,
    plus ``match_score``).
    """

    def __init__(self, seeds, params: TemplateParams, frame_size: tuple[int, int], *, source: str = "video") -> None:
        self.tparams = params
        self.width, self.height = int(frame_size[0]), int(frame_size[1])
        self.source = source
        self.log = FrameLog(extra=("match_score",))
        self.first_tracked: int | None = None
        self._t_last = 0.0
        self._lost_run = 0
        self._plane_last = 0.0
        seeds = parse_seeds(seeds)
        w, h = self.width, self.height
        half = params.template_px / 2.0
        for p in seeds:
            if not (-0.5 <= p[0] < w - 0.5 and -0.5 <= p[1] < h - 0.5):
                raise InputError(f"--seed {_fmt(p)}: outside the {w}x{h} frame of {source}")
            if p[0] - half < -0.5 or p[1] - half < -0.5 or p[0] + half > w - 0.5 or p[1] + half > h - 0.5:
                raise InputError(
                    f"--seed {_fmt(p)}: too close to the edge of the {w}x{h} frame of {source} for a "
                    f"{params.template_px} px template"
                )
        self.seeds = seeds
        self.radius = half  # reported as the summary's marker size
        self._templates: list[_Seed] = []
        self._pos = seeds.copy()
        self._vel = np.zeros_like(seeds)
        self._theta_deg = 0.0
        self._omega_deg = 0.0  # deg/s
        self.n_coarse_only = 0  # seed matches whose fine alignment failed (coarse result kept)

    # ----------------------------------------------------------------- setup
    def _init_templates(self, frame: Frame) -> None:
        t = self.tparams.template_px
        for p in self.seeds:
            pad = t + 4
            box = (int(p[0]) - pad, int(p[1]) - pad, int(p[0]) + pad + 2, int(p[1]) + pad + 2)
            x0, y0 = max(box[0], 0), max(box[1], 0)
            g = _grey(frame.bgr(box))
            s = _Seed(g, p - (x0, y0), t)
            vals = s.tpl[s.mask > 0]
            sd = float(vals.std())
            if sd < self.tparams.min_contrast:
                raise InputError(
                    f"--seed {_fmt(p)}: featureless area on the first frame of {self.source} (grey-level "
                    f"std {sd:.1f} < {self.tparams.min_contrast:g} in the {t} px template); put it on the printed marker"
                )
            blur = cv2.GaussianBlur(s.tpl, (0, 0), 1.5)
            same = max(
                _masked_corr(blur, cv2.GaussianBlur(s.rotated(a), (0, 0), 1.5), s.mask) for a in (-10.0, 10.0)
            )
            if same > 1.0 - self.tparams.min_rotation_contrast:
                raise InputError(
                    f"--seed {_fmt(p)}: the area around it on the first frame of {self.source} looks the same "
                    f"rotated (correlation {same:.3f} at 10 deg; a round dot or a plain patch?); put it on a "
                    f"printed pattern without rotational symmetry"
                )
            self._templates.append(s)

    # ------------------------------------------------------------------ match
    def _match(self, frame: Frame, k: int, pred: np.ndarray, margin: float, angles: np.ndarray, ang_p: float):
        """Best (xy, angle_deg, score) of seed k near ``pred``, or None."""
        s = self._templates[k]
        t = s.t
        half = t / 2.0 + margin
        x0 = int(max(0, math.floor(pred[0] - half)))
        y0 = int(max(0, math.floor(pred[1] - half)))
        x1 = int(min(self.width, math.ceil(pred[0] + half) + 1))
        y1 = int(min(self.height, math.ceil(pred[1] + half) + 1))
        if x1 - x0 < t + 2 or y1 - y0 < t + 2:
            return None
        img = _grey(frame.bgr((x0, y0, x1, y1)))
        scores = []
        best = (-2.0, 0, 0, 0)
        for j, a in enumerate(angles):
            r = cv2.matchTemplate(img, s.rotated(float(a)), cv2.TM_CCOEFF_NORMED)
            scores.append(r)
            _, mx, _, loc = cv2.minMaxLoc(r)
            if np.isfinite(mx) and mx > best[0]:
                best = (mx, j, loc[0], loc[1])
        mx, j, bx, by = best
        if not mx >= 0.5 * self.tparams.min_score:
            return None
        r = scores[j]
        dx = _parabola(r[by, bx - 1], r[by, bx], r[by, bx + 1]) if 0 < bx < r.shape[1] - 1 else 0.0
        dy = _parabola(r[by - 1, bx], r[by, bx], r[by + 1, bx]) if 0 < by < r.shape[0] - 1 else 0.0
        step = float(angles[1] - angles[0]) if len(angles) > 1 else 0.0
        if len(angles) > 2 and 0 < j < len(angles) - 1:
            da = _parabola(scores[j - 1][by, bx], mx, scores[j + 1][by, bx])
        elif len(angles) > 2 and step * len(angles) >= 359.0:  # full circle: neighbours wrap
            da = _parabola(scores[j - 1][by, bx], mx, scores[(j + 1) % len(angles)][by, bx])
        else:
            da = 0.0
        ang = float(angles[j]) + da * step
        cx, cy = bx + dx + s.ct, by + dy + s.ct  # template centre in crop px
        xy, ang, score = self._refine(img, s, cx, cy, ang, float(mx))
        ang = ang_p + _wrap_deg(ang - ang_p)
        return np.array([xy[0] + x0, xy[1] + y0]), ang, score

    def _refine(self, img: np.ndarray, s: _Seed, cx: float, cy: float, ang: float, coarse: float):
        """Fine alignment (:meth:`_Seed.align`) from the coarse pose; the coarse pose if it fails."""
        r = s.align(img, cx, cy, ang, self.tparams.fine_sigma_px)
        if r is None:
            self.n_coarse_only += 1
            return (cx, cy), ang, coarse
        return r

    # ----------------------------------------------------------------- update
    def update(self, frame: Frame) -> str:
        """Process the next frame (the first defines the templates); returns its status."""
        index, time_s = frame.index, frame.time_s
        if not self._templates:
            self._init_templates(frame)
            self.first_tracked = index
            self._t_last = time_s
            n = len(self.seeds)
            self.log.add(index, time_s, "tracked", 0.0, n, np.nan if n == 1 else 0.0, self.seeds.copy(),
                         match_score=1.0)
            return "tracked"
        p = self.tparams
        dt = max(time_s - self._t_last, 1e-9)
        lost = self._lost_run
        theta_p = self._theta_deg + self._omega_deg * dt
        step = p.angle_step_deg
        results: list = [None] * len(self.seeds)
        if lost <= p.max_gap_frames:
            k = min(p.angle_steps * (1 + lost), int(math.ceil(180.0 / step)))
            angles = theta_p + step * np.arange(-k, k + 1)
            for i in range(len(self.seeds)):
                pred = self._pos[i] + self._vel[i] * dt
                margin = (p.search_px + 0.5 * float(np.hypot(*(self._vel[i] * dt)))) * (1 + lost)
                results[i] = self._match(frame, i, pred, margin, angles, theta_p)
        elif (lost - p.max_gap_frames) % p.reacquire_every == 0:
            n_a = int(math.ceil(360.0 / (2 * step)))
            angles = theta_p + (360.0 / n_a) * np.arange(n_a)
            wide = p.reacquire_px or 4.0 * p.template_px
            for i in range(len(self.seeds)):
                results[i] = self._match(frame, i, self._pos[i], wide, angles, theta_p)
        out = self._combine(results, theta_p)
        if out is None:
            self._lost_run += 1
            self.log.add(index, time_s, "lost", np.nan, 0, np.nan, None)
            return "lost"
        theta, xy, used, res, score = out
        seen = ~np.isnan(xy[:, 0])
        if lost <= p.max_gap_frames:  # mean velocity over the frame (or the short gap)
            self._omega_deg = (theta - self._theta_deg) / dt
            self._vel = np.where(seen[:, None], (xy - self._pos) / dt, 0.0)
        else:
            self._omega_deg, self._vel = 0.0, np.zeros_like(self._vel)
        # unseen seeds follow the rigid motion of the seen ones
        rot = rotation_matrix(math.radians(theta))
        tr = (xy[seen] - self.seeds[seen] @ rot.T).mean(0)
        self._pos = np.where(seen[:, None], xy, self.seeds @ rot.T + tr)
        theta_out = theta if p.point_map is None else self._plane_theta(theta, xy, seen)
        self._theta_deg, self._t_last, self._lost_run = theta, time_s, 0
        self.log.add(index, time_s, "tracked", theta_out, used, res, xy, match_score=score)
        return "tracked"

    def _plane_theta(self, theta_img: float, xy: np.ndarray, seen: np.ndarray) -> float:
        """θ in the object's plane (``TemplateParams.point_map``), unwrapped against the last plane θ.

        ≥ 2 seeds: the rigid fit of the mapped positions.  One seed: the
        template's orientation mapped through the map at the seed (a 10 px
        vector, i.e. the map's local linear part), relative to frame 0's.
        """
        pm = self.tparams.point_map
        idx = np.flatnonzero(seen)
        if len(idx) >= 2:
            th = math.degrees(rigid_fit(pm(self.seeds[idx]), pm(xy[idx]))[0])
        else:
            i = idx[0]

            def heading(pos, a_deg):
                a = math.radians(a_deg)
                q = pm(np.array([pos, pos + 10.0 * np.array([math.cos(a), -math.sin(a)])]))
                d = q[1] - q[0]
                return math.degrees(math.atan2(-d[1], d[0]))

            th = heading(xy[i], theta_img) - heading(self.seeds[i], 0.0)
        guess = self._plane_last + (theta_img - self._theta_deg)
        self._plane_last = guess + _wrap_deg(th - guess)
        return self._plane_last

    def _combine(self, results: list, theta_p: float):
        """θ, positions (NaN where unmatched), seeds used, residual, lowest score; or None."""
        n = len(self.seeds)
        xy = np.full((n, 2), np.nan)
        ang = np.full(n, np.nan)
        sc = np.full(n, np.nan)
        for i, r in enumerate(results):
            if r is not None and r[2] >= self.tparams.min_score:
                xy[i], ang[i], sc[i] = r
        while True:
            seen = np.flatnonzero(~np.isnan(xy[:, 0]))
            if len(seen) == 0:
                return None
            if len(seen) == 1:
                i = seen[0]
                return float(ang[i]), xy, 1, np.nan, float(sc[i])
            th, t, res = rigid_fit(self.seeds[seen], xy[seen])
            if res <= self.tparams.max_residual_px:
                theta = theta_p + _wrap_deg(math.degrees(th) - theta_p)
                return theta, xy, len(seen), float(res), float(np.nanmin(sc))
            if len(seen) == 2:
                return None  # which one is wrong cannot be told
            fit = self.seeds[seen] @ rotation_matrix(th).T + t
            worst = seen[np.argmax(np.hypot(*(fit - xy[seen]).T))]
            xy[worst] = np.nan

    # ----------------------------------------------------------------- output
    def table(self) -> pd.DataFrame:
        """The dot tracker's columns (docs/theta-csv.md), one ``m{i}`` pair per seed, then
        ``match_score`` (lowest score of the seeds used)."""
        if not len(self.log):
            raise InputError(f"{self.source}: no frames were processed")
        return self.log.table(n_markers=len(self.seeds), max_gap_frames=self.tparams.max_gap_frames)


def track_video_template(
    path: str | Path,
    seeds,
    *,
    params: TemplateParams = TemplateParams(),
    progress: Callable[[int, int | None], None] | None = None,
) -> tuple[pd.DataFrame, TrackSummary]:
    """Track seeded printed markers through a whole video by template matching.

    Parameters
    ----------
    path : str or Path
        The video.
    seeds : str or (N, 2) array_like
        ``"X,Y[;X,Y...]"`` or points, image px on frame 0, on the marker(s).
    params : TemplateParams
    progress : callable(frames_done, frames_expected) or None

    Returns
    -------
    table : DataFrame
        Columns of :func:`tracker.track.track_video` (``frame, time_s,
        theta_deg, status, dots_used, residual_px, m{i}_x_px, m{i}_y_px``,
        one i per seed) then ``match_score``.  ``residual_px`` is empty with
        one seed.
    summary : TrackSummary
        ``n_dots`` = number of seeds, ``dot_radius_px`` = half the template.

    Raises
    ------
    InputError
        Unreadable video; a seed outside the frame, too near its edge, on a
        featureless area or on a rotationally symmetric one (names ``--seed``).
    """
    t_start = time.perf_counter()
    seeds = parse_seeds(seeds)
    reader = VideoReader(path)
    info = reader.info
    tracker = TemplateTracker(seeds, params, (info.width, info.height), source=str(path))
    run_frames(tracker, reader, progress)
    df = tracker.table()
    return df, summarise(df, path=path, n_markers=len(seeds), marker_radius_px=tracker.radius,
                         first_tracked_frame=tracker.first_tracked, truncated=reader.truncated, t_start=t_start)
