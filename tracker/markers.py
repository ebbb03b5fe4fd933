"""Which tracker follows the markers: decided in one place for ``rotrack track`` and ``rotrack process``.

- coloured dots (the default): :class:`tracker.track.TrackParams` and
  :func:`tracker.track.track_video`;
- points given on markers that are not dots (``--seed`` / ``[markers]
  seed``): :class:`SeededTracking` and
  :func:`tracker.template.track_video_template`.

A seed given together with a colour, a region or a dot count is refused
(the template tracker uses none of them), and an empty seed is an error,
not a silent fall back to the dot tracker.

>>> choose_tracking(n_dots=3).n_dots
3
>>> len(choose_tracking(seed="320,240", names={"seed": "--seed"}).sets)
1
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Mapping

import numpy as np

from rotrack.calibration.colour_learn import LearnedColour, learn_colour
from rotrack.errors import InputError
from rotrack.tracker.colour import PRESETS, ColourSpec, parse_colour
from rotrack.tracker.series import TrackSummary
from rotrack.tracker.template import SeedSet, TemplateParams, seed_sets, track_video_template
from rotrack.tracker.track import FoundPattern, TrackParams, find_pattern_in_image, track_video
from rotrack.tracker.video import read_frame
from rotrack.validate import named, show

if TYPE_CHECKING:  # pandas is imported where a table is built (start-up of `rotrack track`)
    import pandas as pd

__all__ = ["SeededTracking", "choose_tracking", "track_markers", "ColourCheck", "learn_colour_at"]


@dataclass(frozen=True)
class SeededTracking:
    """The template tracker's set-up: the seed sets (points and their frames, :func:`tracker.template.seed_sets`) and its parameters."""

    sets: tuple[SeedSet, ...]
    params: TemplateParams


def choose_tracking(
    *,
    seed=None,
    seed_frame=None,
    template_px: int | None = None,
    colour: str | Path | ColourSpec | None = None,
    roi: tuple[int, int, int, int] | None = None,
    n_dots: int | None = None,
    max_gap_frames: int | None = None,
    point_map: Callable[[np.ndarray], np.ndarray] | None = None,
    template: TemplateParams | None = None,
    names: Mapping[str, str] | None = None,
    prefix: str = "",
) -> TrackParams | SeededTracking:
    """The tracker set-up for the given marker options.

    Parameters
    ----------
    seed : str, (N, 2) array_like, sequence of those, or None
        Points on markers that are not dots (``"X,Y[;X,Y...]"`` or pairs),
        px; several sets re-seed: the template tracker.  None: the dot tracker.
    seed_frame : int, sequence of int or None
        The frame of each seed set (None: frame 0 for one set).
    template_px : int or None
        Template size, px (None: the template tracker's default).
    colour, roi, n_dots
        The dot tracker's marker colour (preset, ``hsv:...``, colour file or
        :class:`ColourSpec`; None = red), region (x, y, w, h) px and dot
        count; must be None with ``seed``.
    max_gap_frames : int or None
        Longest run of lost frames filled by interpolation (both trackers;
        None = their default).
    point_map : callable or None
        Image px -> the object's plane (both trackers).
    template : TemplateParams or None
        Further template-tracker settings (``seed`` only).
    names : mapping, optional
        Field -> where the user gave it (``{"n_dots": "--dots", "seed":
        "--seed"}`` or manifest keys), for the messages.
    prefix : str
        Put before renamed messages (the manifest's path and ``": "``).

    Raises
    ------
    InputError
        One line naming the option or key: a bad value, an empty seed, a
        seed with colour/roi/dots.
    """
    names = dict(names or {})
    fields = ("seed", "seed_frame", "template_px", "colour", "roi", "n_dots")
    shown = {**{k: k for k in fields}, **names}
    # the seed and colour parsers name their CLI option; rename that too
    cli = {"--seed": shown["seed"], "--seed-frame": shown["seed_frame"], "--colour": shown["colour"]}
    with named({**names, **cli}, prefix=prefix):
        if seed is None:
            for k, v in (("seed_frame", seed_frame), ("template_px", template_px)):
                if v is not None:
                    raise InputError(f"{prefix}{shown[k]}: given without {shown['seed']} "
                                     "(it applies to the template tracker only)")
        else:
            given = [shown[k] for k, v in (("colour", colour), ("roi", roi), ("n_dots", n_dots)) if v is not None]
            if given:
                raise InputError(
                    f"{prefix}{shown['seed']} = {show(seed)} is invalid: the template tracker uses no "
                    f"{', '.join(given)}; give the seed alone"
                )
            sets = seed_sets(seed, seed_frame)
            params = template if template is not None else TemplateParams()
            change = {"point_map": point_map}
            if max_gap_frames is not None:
                change["max_gap_frames"] = max_gap_frames
            if template_px is not None:
                change["template_px"] = template_px
            return SeededTracking(sets, replace(params, **change))
        if colour is None:
            spec = PRESETS["red"]
        elif isinstance(colour, ColourSpec):
            spec = colour
        else:
            spec = parse_colour(str(colour))
        kw = {} if max_gap_frames is None else {"max_gap_frames": max_gap_frames}
        return TrackParams(colour=spec, roi=roi, n_dots=n_dots, point_map=point_map, **kw)


def track_markers(
    video: str | Path,
    tracking: TrackParams | SeededTracking,
    *,
    progress: Callable[[int, int | None], None] | None = None,
) -> tuple[pd.DataFrame, TrackSummary]:
    """Track ``video`` with the set-up from :func:`choose_tracking`: the theta table and its summary."""
    if isinstance(tracking, SeededTracking):
        return track_video_template(video, tracking.sets, params=tracking.params, progress=progress)
    return track_video(video, tracking, progress=progress)


@dataclass(frozen=True)
class ColourCheck:
    """A colour learned from one clicked dot, and what ``rotrack track --colour`` would find with it.

    Attributes
    ----------
    learned : LearnedColour
        The colour (:func:`rotrack.calibration.colour_learn.learn_colour`).
    frame : int
        The frame it was learned on.
    found : FoundPattern or None
        The tracker's own whole-frame pattern search on that frame with the
        learned colour (:func:`rotrack.tracker.track.find_pattern_in_image`).
    """

    learned: LearnedColour
    frame: int
    found: FoundPattern | None

    @property
    def n_dots(self) -> int:
        """Dots of the pattern the tracker finds (0: none)."""
        return 0 if self.found is None else len(self.found)

    @property
    def includes_clicked(self) -> bool | None:
        """Whether the found pattern holds the clicked dot (None: no pattern)."""
        if self.found is None:
            return None
        d = float(np.sqrt(((self.found.xy - np.asarray(self.learned.blob_xy)) ** 2).sum(axis=1).min()))
        return d <= max(2.0, self.learned.marker_radius_px)

    def text(self) -> str:
        """One line for a person."""
        lc = self.learned
        boxes = "; ".join(f"H {lo[0]}-{hi[0]}, S {lo[1]}-{hi[1]}, V {lo[2]}-{hi[2]}" for lo, hi in lc.hsv_ranges)
        where = ""
        if self.found is not None:
            cx, cy = self.found.xy.mean(axis=0)
            where = (f" at ({cx:.0f}, {cy:.0f}) px, "
                     + ("including the clicked one" if self.includes_clicked
                        else "NOT including the clicked one (try --roi)"))
            if self.found.tied:
                where += (f" ({len(self.found.tied)} other pattern(s) fit the frame as well: track follows them "
                          "all until the motion tells them apart; rotrack preview draws them)")
        return (f"learned '{lc.name}' from the dot at {lc.seed_xy[0]:.0f},{lc.seed_xy[1]:.0f} of frame {self.frame} "
                f"(radius {lc.marker_radius_px:.1f} px, {lc.n_pixels} px): {boxes}; {lc.n_similar_blobs} other "
                f"blob(s) look alike; the tracker's pattern search finds {self.n_dots} dot(s) with it{where}.")


def learn_colour_at(video: str | Path, *, at_xy, frame: int = 0, name: str | None = None) -> ColourCheck:
    """Learn the marker colour from the dot clicked at ``at_xy`` (px) on ``frame`` of ``video``, then run
    the tracker's first-frame search with it (what ``rotrack calibrate colour`` does before writing the file).

    Raises
    ------
    InputError
        No such frame, a damaged frame, no dot at ``at_xy``.
    """
    from rotrack.tracker.colour import colour_from_dict

    video = Path(video)
    img = read_frame(video, frame)
    learned = learn_colour(img, at_xy=at_xy, name=name or f"{video.stem}-marker")
    found = find_pattern_in_image(img, TrackParams(colour=colour_from_dict(learned.to_dict())))
    return ColourCheck(learned=learned, frame=int(frame), found=found)
