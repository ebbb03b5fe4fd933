"""Marker appearance: named presets, explicit HSV ranges, colour files.

A :class:`ColourSpec` turns a BGR image region into

* a binary **mask** of candidate marker pixels (for blob finding), and
* a **coverage** map in [0, 1] for sub-pixel centroids: how much of each
  pixel is marker rather than the body behind it (see :func:`coverage`).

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

__all__ = ["ColourSpec", "PRESETS", "parse_colour", "candidate_mask", "coverage"]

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
    """

    name: str
    mode: str = "hsv"
    hsv_ranges: tuple[HsvRange, ...] = field(default_factory=tuple)
    contrast: float = 40.0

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
            return ColourSpec(
                name=str(d.get("name", p.stem)),
                mode=d.get("mode", "hsv"),
                hsv_ranges=tuple((tuple(lo), tuple(hi)) for lo, hi in d.get("hsv_ranges", ())),
                contrast=float(d.get("contrast", 40.0)),
            )
        except (ValueError, TypeError, AttributeError) as exc:
            raise InputError(f"{p}: not a valid colour file ({exc})") from None
    raise InputError(
        f"--colour: unknown preset {text!r}; expected one of {', '.join(PRESETS)}, "
        "'hsv:H0-H1,S0-S1,V0-V1' or a colour file path"
    )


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
        hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
        mask = None
        for lo, hi in spec.hsv_ranges:
            m = cv2.inRange(hsv, np.array(lo, np.uint8), np.array(hi, np.uint8))
            mask = m if mask is None else cv2.bitwise_or(mask, m)
        return mask
    grey = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    k = 2 * int(np.ceil(1.5 * radius_px)) + 1
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    if spec.mode == "dark":
        diff = cv2.morphologyEx(grey, cv2.MORPH_BLACKHAT, kernel)
    else:
        diff = cv2.morphologyEx(grey, cv2.MORPH_TOPHAT, kernel)
    _, mask = cv2.threshold(diff, spec.contrast, 255, cv2.THRESH_BINARY)
    return mask


def coverage(window: np.ndarray, core: np.ndarray, spec: ColourSpec) -> np.ndarray:
    """Per-pixel marker coverage in [0, 1] inside a small window around one dot.

    A pixel on the edge of an anti-aliased or blurred dot is a mix
    ``alpha * marker + (1 - alpha) * body``; this estimates ``alpha`` by
    projecting the pixel's colour onto the line from the local body colour
    (median of the window's border) to the marker colour (median of the
    ``core`` pixels).  The projection uses brightness alone (the grey axis)
    whenever the dot differs from the body in brightness by at least half
    its whole colour difference, because video codecs keep brightness at
    full resolution but colour at half (4:2:0): on generated 720p H.264
    this cut the θ RMSE from 0.057° (colour projection) to 0.020°.
    Otherwise (a dot as bright as the body) it projects on the whole colour
    difference.  ``dark``/``light`` always use brightness.  A dark stick as
    bright as the dot counts as dot where it touches it: the centroid moves
    by up to ~0.6 px towards the stick, a shift rigid with the pattern that
    leaves θ unchanged.

    Parameters
    ----------
    window : ndarray, shape (h, w, 3), uint8
        BGR pixels around one dot, with at least one pixel of body on each side.
    core : ndarray, shape (h, w), bool
        Pixels certainly inside the dot (from the candidate mask).
    spec : ColourSpec

    Returns
    -------
    ndarray, shape (h, w), float32
        Coverage, clipped to [0, 1].
    """
    w = window.astype(np.float32)
    if not core.any():
        return np.zeros(window.shape[:2], np.float32)
    border = np.concatenate([w[0], w[-1], w[1:-1, 0], w[1:-1, -1]])
    bg = np.median(border, axis=0)
    fg = np.median(w[core], axis=0)
    d = fg - bg
    # brightness carries the full-resolution signal (the codec's chroma is
    # 4:2:0, half resolution, and blocky once converted): use it whenever the
    # dot differs from the body in brightness at least half as much as in
    # colour overall; otherwise project on the whole colour difference
    luma = float(d.mean())
    if spec.mode != "hsv" or abs(luma) * np.sqrt(3) >= 0.5 * float(np.sqrt(d @ d)):
        w = w.mean(axis=2, keepdims=True)
        bg, d = bg.mean(keepdims=True), np.array([luma], np.float32)
    dd = float(d @ d)
    if dd < 1e-6:
        return np.zeros(window.shape[:2], np.float32)
    return np.clip(((w - bg) @ d) / dd, 0.0, 1.0).astype(np.float32)
