"""The results of one experiment as typed data, and ``events.json`` written and read by one pair of functions.

:class:`Events` holds what :func:`analysis.pipeline.process_experiment`
found: the onset, the flip-out, the rest angles (frozen dataclasses of
:mod:`analysis.events`), the model's predictions (a plain dict from
:mod:`rotrack.model`) and the comparisons (:class:`analysis.compare.ModelComparison`).
:func:`events_to_json` is the **one** serialiser (to the JSON-ready dict
``events.json`` holds, format: ``docs/process.md``); :func:`write_events_json`
writes it atomically; :func:`read_events_json` reads it back into the same
types (so a campaign summary reads typed events of experiments processed
earlier).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from rotrack.analysis.compare import Comparison, ModelComparison, RestComparison
from rotrack.analysis.events import Flipout, Onset, RestAngle
from rotrack.errors import InputError
from rotrack.fileio import atomic_open

__all__ = ["EVENTS_KEYS", "Events", "events_to_json", "events_from_json", "write_events_json", "read_events_json"]

#: The top-level keys of events.json, in order.
EVENTS_KEYS = ("onset", "flipout", "rest_angles", "model", "comparison")


@dataclass(frozen=True)
class Events:
    """Everything found in one experiment.

    Attributes
    ----------
    onset : Onset or None
    flipout : Flipout or None
    rest_angles : tuple of RestAngle
    model : dict or None
        :func:`rotrack.model.predictions` (or the finger table's summary)
        with ``plateaus`` and ``preload_source``; None without ``[model]``.
    comparison : ModelComparison or None
    """

    onset: Onset | None = None
    flipout: Flipout | None = None
    rest_angles: tuple[RestAngle, ...] = ()
    model: dict | None = None
    comparison: ModelComparison | None = None


def _clean(o: Any) -> Any:
    """JSON-ready: NaN -> None, numpy scalars -> Python, paths -> str, tuples -> lists (recursively)."""
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (bool, np.bool_)):
        return bool(o)
    if isinstance(o, (int, np.integer)):
        return int(o)
    if isinstance(o, (float, np.floating)):
        x = float(o)
        return x if math.isfinite(x) else None
    if isinstance(o, os.PathLike):
        return str(o)
    return o


def events_to_json(events: Events) -> dict:
    """The one serialiser: :class:`Events` -> the dict events.json holds (keys :data:`EVENTS_KEYS`)."""
    if not isinstance(events, Events):
        raise InputError(f"events: expected an Events, got {type(events).__name__}")
    out = {
        "onset": None if events.onset is None else asdict(events.onset),
        "flipout": None if events.flipout is None else asdict(events.flipout),
        "rest_angles": [asdict(r) for r in events.rest_angles],
        "model": events.model,
        "comparison": None if events.comparison is None else asdict(events.comparison),
    }
    return _clean(out)


def _make(cls, d: dict | None, what: str):
    if d is None:
        return None
    names = {f.name for f in fields(cls)}
    try:
        return cls(**{k: v for k, v in d.items() if k in names})
    except TypeError:
        need = [f.name for f in fields(cls) if f.name not in d]
        raise InputError(f"{what}: missing field(s) {', '.join(need[:3])} (written by an older rotrack? process again)") from None


def events_from_json(data: dict, *, source: str = "events.json") -> Events:
    """The inverse of :func:`events_to_json` (unknown fields are ignored, missing ones an InputError)."""
    if not isinstance(data, dict) or any(k not in data for k in EVENTS_KEYS):
        raise InputError(f"{source}: not an events.json (expected the keys {', '.join(EVENTS_KEYS)})")
    comp = data.get("comparison")
    comparison = None
    if comp is not None:
        def pair(key):
            return _make(Comparison, comp.get(key), f"{source}: comparison.{key}")

        comparison = ModelComparison(
            preload_source=comp.get("preload_source"),
            onset_preload=pair("onset_preload"),
            onset_pressure=pair("onset_pressure"),
            flipout_angle=pair("flipout_angle"),
            flipout_preload=pair("flipout_preload"),
            rest_angles=tuple(_make(RestComparison, r, f"{source}: comparison.rest_angles")
                              for r in comp.get("rest_angles") or []),
        )
    return Events(
        onset=_make(Onset, data["onset"], f"{source}: onset"),
        flipout=_make(Flipout, data["flipout"], f"{source}: flipout"),
        rest_angles=tuple(_make(RestAngle, r, f"{source}: rest_angles") for r in data["rest_angles"] or []),
        model=data["model"],
        comparison=comparison,
    )


def write_events_json(events: Events, path: str | os.PathLike) -> Path:
    """Write events.json atomically (complete or absent); returns ``path``."""
    path = Path(path)
    with atomic_open(path, "w") as fh:
        json.dump(events_to_json(events), fh, indent=2, allow_nan=False)
        fh.write("\n")
    return path


def read_events_json(path: str | os.PathLike) -> Events:
    """Read an events.json written by :func:`write_events_json` back into :class:`Events`."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not JSON ({exc.msg}, line {exc.lineno})") from None
    return events_from_json(data, source=str(path))
