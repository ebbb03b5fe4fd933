"""The calibration JSON files (``camera.json``, ``plane.json``): reading, writing, header and field checks.

Both files are one JSON object with a ``format`` and a ``version`` field
(``docs/camera-plane.md``).  :mod:`rotrack.calibration.camera` and
:mod:`rotrack.calibration.plane` read and write them with these functions,
so a broken file gives the same one-line message naming the file and the
field wherever it is read.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from rotrack.errors import InputError
from rotrack.fileio import atomic_open

__all__ = ["read_json", "write_json", "check_header", "field_numbers", "field_int", "nested_floats"]


def read_json(path: str | os.PathLike) -> Any:
    """The parsed content of a JSON file.

    Raises
    ------
    InputError
        ``"<path>: no such file"``, unreadable or not UTF-8, or not valid
        JSON (with the line of the error).
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: cannot read ({type(exc).__name__})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}: not valid JSON (line {exc.lineno}: {exc.msg})") from None


def write_json(obj: Any, path: str | os.PathLike) -> None:
    """Write ``obj`` as indented JSON plus a final newline, atomically (complete or absent)."""
    with atomic_open(path, "w") as fh:
        json.dump(obj, fh, indent=2)
        fh.write("\n")


def check_header(d: Any, *, fmt: str, version: int, where: str) -> None:
    """InputError unless ``d`` is a JSON object whose ``format`` and ``version`` are ``fmt`` and ``version``.

    An absent ``format`` or ``version`` field is accepted (hand-written files).
    ``where`` names the file (and the enclosing field) in the message.
    """
    if not isinstance(d, dict):
        raise InputError(f"{where}: expected a JSON object")
    if d.get("format", fmt) != fmt:
        raise InputError(f"{where}: field 'format' is {d.get('format')!r}, expected {fmt!r}")
    if d.get("version", version) != version:
        raise InputError(f"{where}: field 'version' is {d.get('version')!r}, expected {version}")


def field_numbers(d: dict, name: str, where: str, *, shape: tuple[int, ...] | None = None,
                  prefix: str = "") -> np.ndarray:
    """Field ``name`` of ``d`` as a finite float array of ``shape`` (``()`` = one number; None = any).

    ``prefix`` is the path of the enclosing object in messages (``"board."``).

    Raises
    ------
    InputError
        ``"<where>: field 'board.square_mm' missing"`` or ``"... expected a
        number (finite), got ..."`` (booleans are no numbers).
    """
    if name not in d:
        raise InputError(f"{where}: field '{prefix}{name}' missing")
    v = d[name]
    try:
        a = np.array(v, dtype=float)
        bad = any(isinstance(x, bool) for x in np.ravel(np.array(v, dtype=object)))
    except (TypeError, ValueError):
        a, bad = None, True
    want = "a number" if shape == () else (f"an array of shape {shape}" if shape else "an array of numbers")
    if bad or a is None or (shape is not None and a.shape != shape) or not np.isfinite(a).all():
        raise InputError(f"{where}: field '{prefix}{name}': expected {want} (finite), got {json.dumps(v)[:60]}")
    return a


def field_int(d: dict, name: str, where: str, *, prefix: str = "") -> int:
    """Field ``name`` of ``d`` as a non-negative integer (InputError naming the field otherwise)."""
    if name not in d:
        raise InputError(f"{where}: field '{prefix}{name}' missing")
    v = d[name]
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise InputError(f"{where}: field '{prefix}{name}': expected a non-negative integer, got {json.dumps(v)[:60]}")
    return v


def nested_floats(a) -> tuple[tuple[float, ...], ...]:
    """A 2-D array as a tuple of tuples of floats (hashable, for frozen dataclasses)."""
    return tuple(tuple(float(v) for v in row) for row in np.asarray(a, dtype=float))
