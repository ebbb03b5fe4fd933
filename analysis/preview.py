"""Picking coordinates without a mouse: one frame with a pixel grid, the candidate blobs and the pattern (``rotrack preview``).

A Tracker or Kinovea user clicks to say where things are; rotrack takes
coordinates as text (``--roi``, ``--at``, ``--seed``).  :func:`preview`
draws one frame of the video with

* a pixel grid with labelled axes (image px, origin top-left, y down;
  docs/conventions.md),
* every candidate blob of the marker colour that passes the tracker's
  size and shape gate, numbered, with its radius,
* the pattern the tracker picks on that frame — found by running the dot
  tracker itself (:class:`rotrack.tracker.track.PatternTracker`) on the
  frame, so it is the pattern ``rotrack track`` starts from when the video
  starts there,
* the exact ``--roi`` / ``--at`` / ``--seed`` text to copy.

Drawing is cv2 (PNG); docs/preview.md shows an example.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from rotrack.errors import InputError

__all__ = ["PreviewResult", "find_candidates", "draw_preview", "preview"]

_CAND_BGR = (0, 230, 255)
_PATTERN_BGR = (255, 60, 255)
_TIED_BGR = (0, 140, 255)
_GRID_BGR = (255, 255, 255)
_FONT = 0  # cv2.FONT_HERSHEY_SIMPLEX


@dataclass(frozen=True)
class PreviewResult:
    """What :func:`preview` found on the frame.

    Attributes
    ----------
    video : str
    frame : int
        The frame shown.
    width, height : int
        Frame size, px.
    candidates : DataFrame
        ``id, x_px, y_px, radius_px, elongation, fill``: every blob of the
        colour passing the tracker's gate, numbered from 0 (the numbers
        drawn).
    pattern_xy : ndarray (N, 2) or None
        The pattern the tracker picks, refined dot centres in pattern order
        (``m0, m1, …`` of theta.csv), px; None when it finds none.
    pattern_ids : tuple of int
        The candidates' ids of the pattern dots, in pattern order.
    dot_radius_px : float
        The pattern's dot radius (NaN without a pattern).
    roi, at, seed : str
        Text to copy: ``--roi X,Y,W,H`` (a box that holds the pattern however
        it turns about any of its dots), ``--at X,Y`` (the centre of dot 0,
        for ``calibrate colour``), ``--seed X,Y;X,Y;…`` (the dots, for the
        template tracker).  Empty without a pattern.
    colour : str
        The colour's name.
    tied_xy : tuple of ndarray (N, 2)
        Other patterns that fit the frame exactly as well as ``pattern_xy``
        (e.g. a look-alike at the stick dot's distance), px: the frame alone
        cannot tell them apart; ``rotrack track`` follows them all until the
        motion does (docs/tracking.md).  Empty when the pattern is unambiguous.
    """

    video: str
    frame: int
    width: int
    height: int
    candidates: pd.DataFrame
    pattern_xy: np.ndarray | None
    pattern_ids: tuple[int, ...]
    dot_radius_px: float
    roi: str
    at: str
    seed: str
    colour: str = field(default="red")
    tied_xy: tuple[np.ndarray, ...] = ()

    def text(self) -> str:
        n = len(self.candidates)
        head = (f"{self.video} frame {self.frame} ({self.width}x{self.height} px): {n} candidate blob(s) of colour "
                f"{self.colour}")
        if self.pattern_xy is None:
            return head + "; the tracker finds no pattern here (check --colour, --roi, --dots)"
        ids = ", ".join(map(str, self.pattern_ids))
        return (f"{head}; the tracker picks a {len(self.pattern_xy)}-dot pattern: candidates {ids} "
                f"(dot radius {self.dot_radius_px:.1f} px)\n"
                + (f"  {self.tied_text()}\n" if self.tied_xy else "")
                + f"  --roi {self.roi}\n  --at {self.at}\n  --seed \"{self.seed}\"")

    def tied_text(self) -> str:
        """One line naming the patterns tied with the one picked ('' when there are none)."""
        if not self.tied_xy:
            return ""
        pats = "; ".join("-".join(f"({x:.0f}, {y:.0f})" for x, y in xy.tolist()) + " px" for xy in self.tied_xy)
        return (f"ambiguous: {len(self.tied_xy)} other pattern(s) fit this frame as well (orange): {pats}; "
                "track follows them all until the motion tells them apart (else takes the one along the stick)")


def _gate(params, width: int, height: int):
    """The tracker's acquisition gate (:class:`~rotrack.tracker.track.TrackParams` defaults)."""
    from rotrack.tracker.detect import BlobGate

    max_r = params.max_radius_px or max(6.0, 0.04 * min(width, height))
    return BlobGate(params.min_radius_px, max_r, params.max_elongation, params.min_fill)


def find_candidates(image: np.ndarray, params=None) -> tuple[pd.DataFrame, np.ndarray | None, float,
                                                              tuple[np.ndarray, ...]]:
    """The gated candidate blobs of ``image`` and the pattern the dot tracker picks on it.

    Parameters
    ----------
    image : ndarray (H, W, 3) uint8
        BGR frame.
    params : TrackParams or None
        Colour, roi, dots … as for ``rotrack track``.

    Returns
    -------
    candidates : DataFrame
        ``id, x_px, y_px, radius_px, elongation, fill`` (px).
    pattern_xy : ndarray (N, 2) or None
        The pattern found by :class:`~rotrack.tracker.track.PatternTracker`
        on this frame as its first frame (refined centres, pattern order):
        its whole-frame search, :func:`~rotrack.tracker.track.find_pattern_in_image`.
    dot_radius_px : float
    tied_xy : tuple of ndarray (N, 2)
        Other patterns that fit the frame equally well (``FoundPattern.tied``), px.
    """
    from rotrack.tracker.detect import find_blobs
    from rotrack.tracker.track import TrackParams, find_pattern_in_image

    params = params or TrackParams()
    h, w = image.shape[:2]
    x0, y0, x1, y1 = 0, 0, w, h
    if params.roi is not None:
        rx, ry, rw, rh = params.roi
        if rx < 0 or ry < 0 or rx + rw > w or ry + rh > h:
            raise InputError(f"--roi: {rx},{ry},{rw},{rh} is outside the {w}x{h} frame")
        x0, y0, x1, y1 = rx, ry, rx + rw, ry + rh
    blobs = find_blobs(np.ascontiguousarray(image[y0:y1, x0:x1]), params.colour, _gate(params, w, h),
                       offset_xy=(x0, y0))
    cands = pd.DataFrame({"id": np.arange(len(blobs), dtype=np.int64), "x_px": blobs.xy[:, 0],
                          "y_px": blobs.xy[:, 1], "radius_px": blobs.radius, "elongation": blobs.elongation,
                          "fill": blobs.fill})
    # the tracker's own first-frame search decides which blobs form the pattern
    found = find_pattern_in_image(image, params)
    if found is None:
        return cands, None, float("nan"), ()
    tied = tuple(np.array(f.xy, dtype=np.float64) for f in found.tied)
    return cands, np.array(found.xy, dtype=np.float64), float(np.median(found.radius_px)), tied


def _copy_texts(xy: np.ndarray, radius: float, width: int, height: int) -> tuple[str, str, str]:
    span = float(np.max(np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)))) if len(xy) > 1 else 0.0
    half = span + 4.0 * radius
    c = xy.mean(axis=0)
    bx0, by0 = int(max(0, np.floor(c[0] - half))), int(max(0, np.floor(c[1] - half)))
    bx1, by1 = int(min(width, np.ceil(c[0] + half))), int(min(height, np.ceil(c[1] + half)))
    roi = f"{bx0},{by0},{bx1 - bx0},{by1 - by0}"
    at = f"{xy[0, 0]:.0f},{xy[0, 1]:.0f}"
    seed = ";".join(f"{x:.1f},{y:.1f}" for x, y in xy)
    return roi, at, seed


def _grid_step(size: int) -> int:
    for step in (10, 20, 25, 50, 100, 200, 250, 500, 1000):
        if size / step <= 16:
            return step
    return 2000


def draw_preview(image: np.ndarray, result: PreviewResult) -> np.ndarray:
    """The annotated picture of :func:`preview` (a new BGR array: the frame above a text panel)."""
    import cv2

    h, w = image.shape[:2]
    fs = max(0.4, min(w, h) / 1100.0)
    th = max(1, int(round(fs * 1.6)))
    img = (image.astype(np.float32) * 0.75).astype(np.uint8)  # dimmed so the drawing stands out
    step = _grid_step(max(w, h))
    for x in range(0, w, step):
        major = x % (2 * step) == 0
        cv2.line(img, (x, 0), (x, h - 1), _GRID_BGR if major else (150, 150, 150), 1)
        if major:
            cv2.putText(img, str(x), (x + 2, int(14 * fs) + 4), _FONT, fs * 0.6, _GRID_BGR, 1, cv2.LINE_AA)
    for y in range(0, h, step):
        major = y % (2 * step) == 0
        cv2.line(img, (0, y), (w - 1, y), _GRID_BGR if major else (150, 150, 150), 1)
        if major and y:
            cv2.putText(img, str(y), (2, y - 3), _FONT, fs * 0.6, _GRID_BGR, 1, cv2.LINE_AA)
    cv2.putText(img, "x ->", (w - int(60 * fs), int(14 * fs) + 4), _FONT, fs * 0.6, _GRID_BGR, 1, cv2.LINE_AA)
    cv2.putText(img, "y", (4, h - int(30 * fs)), _FONT, fs * 0.6, _GRID_BGR, 1, cv2.LINE_AA)
    cv2.putText(img, "v", (4, h - int(14 * fs)), _FONT, fs * 0.6, _GRID_BGR, 1, cv2.LINE_AA)

    def fixed(p):
        return int(round(p[0] * 16)), int(round(p[1] * 16))

    for r in result.candidates.itertuples():
        rr_ = r.radius_px + 3
        cv2.circle(img, fixed((r.x_px, r.y_px)), int(round(rr_ * 16)), _CAND_BGR, 1, cv2.LINE_AA, shift=4)
        cv2.putText(img, f"#{r.id} r{r.radius_px:.1f}", (int(r.x_px + rr_ + 2), int(r.y_px + rr_ + 10 * fs)),
                    _FONT, fs * 0.55, _CAND_BGR, 1, cv2.LINE_AA)
    for xy in result.tied_xy:  # equally good patterns: drawn under the one picked
        cv2.polylines(img, [np.array([fixed(p) for p in xy], np.int32)], False, _TIED_BGR, 1, cv2.LINE_AA, shift=4)
        for p in xy:
            cv2.circle(img, fixed(p), int(round((result.dot_radius_px + 5) * 16)), _TIED_BGR, 1, cv2.LINE_AA, shift=4)
    if result.pattern_xy is not None:
        xy = result.pattern_xy
        cv2.polylines(img, [np.array([fixed(p) for p in xy], np.int32)], False, _PATTERN_BGR, 2, cv2.LINE_AA, shift=4)
        rp = result.dot_radius_px + 7
        for i, p in enumerate(xy):
            cv2.circle(img, fixed(p), int(round(rp * 16)), _PATTERN_BGR, 2, cv2.LINE_AA, shift=4)
            cv2.putText(img, f"m{i} ({p[0]:.1f}, {p[1]:.1f})", (int(p[0] - rp - 6 - 150 * fs), int(p[1] - rp)),
                        _FONT, fs * 0.6, _PATTERN_BGR, th, cv2.LINE_AA)
        x, y, bw, bh = (int(v) for v in result.roi.split(","))
        cv2.rectangle(img, (x, y), (x + bw - 1, y + bh - 1), _PATTERN_BGR, 1, cv2.LINE_4)

    lines = [f"{Path(result.video).name}  frame {result.frame}  {w}x{h} px  colour {result.colour}: "
             f"{len(result.candidates)} candidate blob(s) (yellow, #id r=radius px)"]
    if result.pattern_xy is None:
        lines.append("the tracker finds no pattern on this frame (try --colour, --roi, --dots, another --frame)")
    else:
        lines += [f"pattern the tracker picks (magenta): candidates {', '.join(map(str, result.pattern_ids))}, "
                  f"dot radius {result.dot_radius_px:.1f} px",
                  f"--roi {result.roi}      --at {result.at}",
                  f"--seed \"{result.seed}\""]
        if result.tied_xy:
            lines.append(f"ambiguous: {len(result.tied_xy)} other pattern(s) fit as well (orange); "
                         "track lets the motion decide:")
            lines += ["  " + "-".join(f"({x:.0f}, {y:.0f})" for x, y in xy.tolist()) + " px" for xy in result.tied_xy]
    lh = int(34 * fs) + 4
    panel = np.full((lh * len(lines) + 12, w, 3), 30, np.uint8)
    for k, t in enumerate(lines):
        cv2.putText(panel, t, (8, lh * (k + 1) - 4), _FONT, fs * 0.85, (255, 255, 255) if k != 0 else (200, 230, 255),
                    th, cv2.LINE_AA)
    return np.vstack([img, panel])


def preview(video: str | os.PathLike, out: str | os.PathLike | None = None, *, frame: int = 0,
            params=None) -> PreviewResult:
    """Find the candidates and the pattern on one frame; write the annotated PNG when ``out`` is given.

    Parameters
    ----------
    video : path-like
    out : path-like or None
        PNG to write (atomically).
    frame : int
        Frame number (0-based, decode order).
    params : TrackParams or None
        As for ``rotrack track`` (colour, roi, dots …).

    Returns
    -------
    PreviewResult
    """
    import cv2

    from rotrack.fileio import atomic_open
    from rotrack.tracker.track import TrackParams

    params = params or TrackParams()
    from rotrack.tracker.video import read_frame

    image = read_frame(video, frame)
    h, w = image.shape[:2]
    cands, xy, radius, tied = find_candidates(image, params)
    ids: tuple[int, ...] = ()
    roi = at = seed = ""
    if xy is not None:
        d = np.hypot(cands["x_px"].to_numpy()[None, :] - xy[:, :1], cands["y_px"].to_numpy()[None, :] - xy[:, 1:])
        ids = tuple(int(cands["id"].iloc[k]) for k in np.argmin(d, axis=1)) if len(cands) else ()
        roi, at, seed = _copy_texts(xy, radius, w, h)
    res = PreviewResult(str(video), int(frame), w, h, cands, xy, ids, radius, roi, at, seed, params.colour.name,
                        tied)
    if out is not None:
        out = Path(out)
        if out.suffix.lower() != ".png":
            raise InputError(f"--out: got {out}, expected a .png file")
        ok, buf = cv2.imencode(".png", draw_preview(image, res))
        if not ok:
            raise InputError(f"{out}: could not encode the PNG")
        with atomic_open(out, "wb") as fh:
            fh.write(buf.tobytes())
    return res
