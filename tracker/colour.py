"""Marker appearance: named presets, explicit HSV ranges, colour files.

A :class:`ColourSpec` turns a BGR image region into

* a binary **mask** of candidate marker pixels (for blob finding), and
* a **coverage** map in [0, 1] for sub-pixel centroids: how much of each
  pixel is marker rather than the body behind it (see :func:`coverage_stack`).

Modes
-----
``"hsv"``
    Coloured markers: a pixel is a candidate when its OpenCV HSV value
    (H 0-179, S and V 0-255) lies in any of ``hsv_ranges``.
``"dark"``
    Dark dots on a light body: a pixel is a candidate when it is at least
    ``contrast`` grey levels darker than the local bright envelope
    (a morphological closing over ``2*radius+1`` px).
``"light"``
    Light dots on a dark body (preset ``white``): the mirror of ``dark``.

Presets: ``red`` (default), ``blue``, ``green``, ``dark``, ``white``.
Explicit ranges: ``hsv:H0-H1,S0-S1,V0-V1[;H0-H1,S0-S1,V0-V1...]``.
A colour file (JSON, written by ``rotrack calibrate colour`` in a later
release, or by hand) holds the same fields as :class:`ColourSpec`; see
docs/colour.md.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np

from rotrack.errors import InputError

__all__ = ["ColourSpec", "PRESETS", "parse_colour", "colour_from_dict", "candidate_mask", "coverage_stack"]

HsvRange = tuple[tuple[int, int, int], tuple[int, int, int]]


@dataclass(frozen=True)
class ColourSpec:
    """How markers look.

    Parameters
    ----------
    name : str
        Label used in messages and outputs.
    mode : {"hsv", "dark", "light"}
    hsv_ranges : tuple of ((h0, s0, v0), (h1, s1, v1))
        Inclusive OpenCV-HSV boxes (mode ``"hsv"`` only).  Hue wraps at 180:
        red needs two boxes.
    contrast : float
        Grey levels a dot must differ from its local background (modes
        ``"dark"`` / ``"light"``).
    radius_px : float or None
        The dots' radius when known (a colour file written by ``rotrack
        calibrate colour`` stores the clicked dot's as ``marker_radius_px``):
        the tracker's pattern search then looks for dots of about that size
        (0.6-1.8x) instead of its default limits.
    """

    name: str
    mode: str = "hsv"
    hsv_ranges: tuple[HsvRange, ...] = field(default_factory=tuple)
    contrast: float = 40.0
    radius_px: float | None = None

    def __post_init__(self) -> None:
        if self.mode not in ("hsv", "dark", "light"):
            raise ValueError(f"mode: got {self.mode!r}, expected 'hsv', 'dark' or 'light'")
        if self.mode == "hsv":
            if not self.hsv_ranges:
                raise ValueError("hsv_ranges: got none, expected at least one ((h0,s0,v0),(h1,s1,v1)) box")
            rngs = tuple((tuple(int(v) for v in lo), tuple(int(v) for v in hi)) for lo, hi in self.hsv_ranges)
            for lo, hi in rngs:
                if len(lo) != 3 or len(hi) != 3:
                    raise ValueError(f"hsv_ranges: got {lo}-{hi}, expected 3 values per bound")
                if not (0 <= lo[0] <= hi[0] <= 179 and all(0 <= lo[i] <= hi[i] <= 255 for i in (1, 2))):
                    raise ValueError(
                        f"hsv_ranges: got {lo}-{hi}, expected 0<=h0<=h1<=179 and 0<=s0<=s1<=255, 0<=v0<=v1<=255"
                    )
            object.__setattr__(self, "hsv_ranges", rngs)
        if not self.contrast > 0:
            raise ValueError(f"contrast: got {self.contrast!r}, expected > 0 grey levels")
        if self.radius_px is not None and not (np.isfinite(self.radius_px) and self.radius_px > 0):
            raise ValueError(f"radius_px: got {self.radius_px!r}, expected None or a number > 0 (px)")

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2)


PRESETS: dict[str, ColourSpec] = {
    "red": ColourSpec("red", "hsv", (((0, 120, 70), (10, 255, 255)), ((165, 120, 70), (179, 255, 255)))),
    "blue": ColourSpec("blue", "hsv", (((95, 110, 50), (130, 255, 255)),)),
    "green": ColourSpec("green", "hsv", (((38, 90, 50), (88, 255, 255)),)),
    "dark": ColourSpec("dark", "dark", contrast=40.0),
    "white": ColourSpec("white", "light", contrast=40.0),
}


def _parse_hsv_text(text: str) -> ColourSpec:
    boxes = []
    for part in text.split(";"):
        try:
            h, s, v = (tuple(int(x) for x in comp.split("-")) for comp in part.split(","))
            if len(h) != 2 or len(s) != 2 or len(v) != 2:
                raise ValueError
        except ValueError:
            raise InputError(
                f"--colour: cannot read HSV box {part!r}; expected 'hsv:H0-H1,S0-S1,V0-V1' (e.g. hsv:0-10,90-255,60-255)"
            ) from None
        boxes.append(((h[0], s[0], v[0]), (h[1], s[1], v[1])))
    try:
        return ColourSpec("hsv:" + text, "hsv", tuple(boxes))
    except ValueError as exc:
        raise InputError(f"--colour: {exc}") from None


def parse_colour(text: str) -> ColourSpec:
    """Turn a ``--colour`` value into a :class:`ColourSpec`.

    Parameters
    ----------
    text : str
        A preset name (``red``, ``blue``, ``green``, ``dark``, ``white``), an
        explicit ``hsv:H0-H1,S0-S1,V0-V1[;...]`` list, or the path of a JSON
        colour file.

    Raises
    ------
    InputError
        Unknown preset (the message lists the valid ones), malformed ranges
        or an unreadable colour file.

    Examples
    --------
    >>> parse_colour("blue").hsv_ranges
    (((95, 110, 50), (130, 255, 255)),)
    >>> parse_colour("hsv:20-35,100-255,80-255").mode
    'hsv'
    """
    key = text.strip()
    if key.lower() in PRESETS:
        return PRESETS[key.lower()]
    if key.lower().startswith("hsv:"):
        return _parse_hsv_text(key[4:])
    p = Path(key)
    if p.suffix.lower() == ".json" or p.exists():
        if not p.is_file():
            raise InputError(f"{p}: colour file not found")
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise InputError(f"{p}: not a valid colour file ({exc})") from None
        return colour_from_dict(d, source=str(p), default_name=p.stem)
    raise InputError(
        f"--colour: unknown preset {text!r}; expected one of {', '.join(PRESETS)}, "
        "'hsv:H0-H1,S0-S1,V0-V1' or a colour file path"
    )


def _one_row(img: np.ndarray) -> np.ndarray:
    """A narrow contiguous image as one row of pixels (same buffer).

    OpenCV's per-pixel conversions run their vector code along rows: on the
    tracker's small windows (rows of ~40 px) a conversion is ~10x slower per
    pixel than on one long row.  Only for per-pixel operations.
    """
    if img.shape[1] < 512 and img.flags.c_contiguous:
        return img.reshape(1, -1, img.shape[2]) if img.ndim == 3 else img.reshape(1, -1)
    return img


def colour_from_dict(d, *, source: str = "colour file", default_name: str = "colour") -> ColourSpec:
    """The :class:`ColourSpec` a colour file's content describes (fields: docs/colour.md).

    ``name``, ``mode``, ``hsv_ranges``, ``contrast`` and, when present,
    ``marker_radius_px`` (written by ``rotrack calibrate colour``); other
    fields are informational and ignored.

    Raises
    ------
    InputError
        One line naming ``source`` and what is wrong.
    """
    try:
        if not isinstance(d, dict):
            raise TypeError(f"expected a JSON object, got {type(d).__name__}")
        r = d.get("marker_radius_px")
        return ColourSpec(
            name=str(d.get("name", default_name)),
            mode=d.get("mode", "hsv"),
            hsv_ranges=tuple((tuple(lo), tuple(hi)) for lo, hi in d.get("hsv_ranges", ())),
            contrast=float(d.get("contrast", 40.0)),
            radius_px=None if r is None else float(r),
        )
    except (ValueError, TypeError, AttributeError) as exc:
        raise InputError(f"{source}: not a valid colour file ({exc})") from None


def candidate_mask(bgr: np.ndarray, spec: ColourSpec, *, radius_px: float) -> np.ndarray:
    """Binary mask (uint8 0/255, shape (H, W)) of pixels that look like a marker.

    Parameters
    ----------
    bgr : ndarray, shape (H, W, 3), uint8
    spec : ColourSpec
    radius_px : float
        Largest marker radius expected; sets the local-background window of
        the ``dark``/``light`` modes.
    """
    if spec.mode == "hsv":
        h, w = bgr.shape[:2]
        flat = _one_row(bgr)
        hsv = cv2.cvtColor(flat, cv2.COLOR_BGR2HSV)
        mask = None
        for lo, hi in _hsv_bounds(spec.hsv_ranges):
            m = cv2.inRange(hsv, lo, hi)
            mask = m if mask is None else cv2.bitwise_or(mask, m)
        return mask.reshape(h, w)
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    k = 2 * int(np.ceil(1.5 * radius_px)) + 1
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    if spec.mode == "dark":
        diff = cv2.morphologyEx(grey, cv2.MORPH_BLACKHAT, kernel)
    else:
        diff = cv2.morphologyEx(grey, cv2.MORPH_TOPHAT, kernel)
    _, mask = cv2.threshold(diff, spec.contrast, 255, cv2.THRESH_BINARY)
    return mask


_BOUNDS: dict[tuple, list] = {}


def _hsv_bounds(ranges: tuple) -> list:
    """The HSV boxes as uint8 arrays for cv2.inRange (made once per set of boxes)."""
    b = _BOUNDS.get(ranges)
    if b is None:
        if len(_BOUNDS) > 64:
            _BOUNDS.clear()
        b = _BOUNDS[ranges] = [(np.array(lo, np.uint8), np.array(hi, np.uint8)) for lo, hi in ranges]
    return b


_SQRT3 = float(np.sqrt(3.0))
#: 1e-6 as a float32 compares it (NumPy compares float32 arrays so): the smallest contrast a dot can have.
TINY_F32 = float(np.float32(1e-6))


def coverage_stack(
    windows: np.ndarray, core: np.ndarray, border: np.ndarray, spec: ColourSpec, *,
    luma: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-pixel marker coverage in [0, 1] in M small windows around dots, at once.

    A pixel on the edge of an anti-aliased or blurred dot is a mix
    ``alpha * marker + (1 - alpha) * body``; this estimates ``alpha`` by
    projecting the pixel's colour onto the line from the local body colour
    (median of the ``border`` pixels, a ring just outside the dot) to the
    marker colour (mean of the ``core`` pixels).  The projection uses luma
    alone (BT.601 ``Y``, which video codecs keep at full resolution while
    colour is at half, 4:2:0) whenever the dot differs from the body in
    brightness by at least half its whole colour difference; otherwise (a
    dot as bright as the body) it projects on the whole colour difference.
    ``dark``/``light`` always use luma.  A dark stick as bright as the dot
    counts as dot where it touches it: the centroid moves by up to ~0.6 px
    towards the stick, a shift rigid with the pattern that leaves θ
    unchanged.

    Parameters
    ----------
    windows : ndarray, shape (M, s, s, 3), uint8
        BGR pixels around each dot, with body on the border.
    core : ndarray, shape (s, s), bool, or flat indices into it
        Pixels certainly inside the dot (around the window centre).
    border : ndarray, shape (s, s), bool, or flat indices into it
        Pixels certainly body (a ring just outside the dot).
    spec : ColourSpec
    luma : ndarray (M,) bool or None
        Which windows to measure in luma (True) or along the whole colour
        difference (False); None: decided here from the colours (the
        tracker decides once per dot, when it finds the pattern).

    Returns
    -------
    alpha : ndarray, shape (M, s, s), float32
        Coverage, clipped to [0, 1].
    contrast : ndarray, shape (M,)
        Dot minus body along the projection (grey levels of luma, or the
        colour distance), signed; 0 when the dot does not differ.
    noise : ndarray, shape (M,)
        Robust scale of the ``border`` pixels along the projection
        (interquartile range / 1.349), grey levels.
    luma : ndarray (M,) bool
        The decision used.
    """
    m, s = windows.shape[0], windows.shape[1]
    g8 = cv2.cvtColor(_one_row(windows.reshape(m * s, s, 3)), cv2.COLOR_BGR2GRAY).reshape(m, s * s)
    core = np.flatnonzero(core) if core.dtype == bool else core
    border = np.flatnonzero(border) if border.dtype == bool else border
    ring = g8.take(border, axis=1)
    ring.sort(axis=1)  # uint8: quartiles and median of the body ring
    n = ring.shape[1]
    qs = ring.take((n // 4, n // 2, (3 * n) // 4), axis=1).astype(np.float32)
    bg = qs[:, 1]
    noise = (qs[:, 2] - qs[:, 0]) / 1.349
    grey = g8.astype(np.float32)
    con = grey.take(core, axis=1).sum(axis=1) / len(core) - bg
    if luma is None:
        luma = np.ones(m, bool)
        if spec.mode == "hsv":
            w = windows.astype(np.float32).reshape(m, s * s, 3)
            d = w[:, core].mean(axis=1) - np.median(w[:, border], axis=1)
            norm = np.sqrt(np.einsum("ij,ij->i", d, d))
            luma = np.abs(d.mean(axis=1)) * _SQRT3 >= 0.5 * norm
    safe = np.array([c if abs(c) > TINY_F32 else 1.0 for c in con.tolist()], np.float32)
    alpha = grey
    np.subtract(alpha, bg[:, None], out=alpha)
    np.divide(alpha, safe[:, None], out=alpha)
    alpha = alpha.reshape(m, s, s)
    if not luma.all():
        w = windows.astype(np.float32).reshape(m, s * s, 3)
        for j in np.flatnonzero(~luma):
            # a dot about as bright as the body: project on the whole colour difference
            bg3 = np.median(w[j][border], axis=0)
            d = w[j][core].mean(axis=0) - bg3
            nd = float(np.sqrt(d @ d))
            if nd < 1e-6:
                con[j] = 0.0
                continue
            proj = (w[j] - bg3) @ (d / nd)
            alpha[j] = (proj / nd).reshape(s, s)
            con[j] = nd
            pr = np.percentile(proj[border], (25, 75))
            noise[j] = (pr[1] - pr[0]) / 1.349
    np.maximum(alpha, 0.0, out=alpha)
    np.minimum(alpha, 1.0, out=alpha)
    return alpha, con, noise, luma
