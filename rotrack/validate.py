"""Checking and showing values: one validator, one formatter, one-line messages.

Every parameter class and reader of rotrack checks numbers with
:func:`check_number` and shows values in messages with :func:`show`, so an
error reads the same wherever it comes from and never carries a Python repr
(``np.float64(inf)``, ``datetime.datetime(...)``) or a line break.

Parameter classes name their *fields* (``n_dots = 1 is invalid: ...``);
the caller that knows where a value came from renames the field to the
option or manifest key the user typed with :func:`named`
(``--dots = 1 is invalid: ...``, ``experiment.toml: [markers] dots = 1 ...``).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import math
import numbers
from typing import Any, Iterator, Mapping

from rotrack.errors import InputError

__all__ = ["check_number", "check_type", "show", "fmt_g", "fmt_value", "one_line", "named", "rename_field"]


def one_line(text: str) -> str:
    r"""``text`` with line breaks and other control characters escaped (``\n`` -> ``\\n``).

    >>> one_line("a\nb\rc")
    'a\\nb\\rc'
    """
    out = []
    for ch in str(text):
        if ch in "\r\n\t" or (ord(ch) < 32) or ord(ch) == 127:
            out.append(ch.encode("unicode_escape").decode("ascii"))
        else:
            out.append(ch)
    return "".join(out)


def show(value: Any) -> str:
    """A value as a person would type it, for messages: ``inf``, ``'abc'``, ``2026-01-02T03:04:05``.

    >>> import numpy as np
    >>> show(np.float64("inf")), show(3), show("x\\ny"), show(None)
    ('inf', '3', "'x\\\\ny'", 'None')
    """
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        x = float(value)
        return repr(x) if math.isfinite(x) else str(x)
    if isinstance(value, (_dt.datetime, _dt.date, _dt.time)):
        return value.isoformat()
    if isinstance(value, str):
        return one_line(repr(value))
    if isinstance(value, (tuple, list)):
        inner = ", ".join(show(v) for v in value)
        return f"({inner})" if isinstance(value, tuple) else f"[{inner}]"
    return one_line(repr(value))


def fmt_g(x: float, digits: int = 4) -> str:
    """A number in ``%g`` style with ``digits`` significant digits (``"4.8"``, ``"5.877"``).

    >>> fmt_g(5.87654), fmt_g(float("nan"))
    ('5.877', 'nan')
    """
    return f"{float(x):.{digits}g}"


def fmt_value(v: Any, spec: str = ".3g", unit: str = "", *, missing: str = "n/a") -> str:
    """``v`` formatted with ``spec`` and ``unit`` (appended as given); ``missing`` for None/NaN, ``?`` for a non-number.

    >>> fmt_value(4.1449, ".3f", " N"), fmt_value(None, ".3f", " N"), fmt_value(float("nan"), missing="-")
    ('4.145 N', 'n/a', '-')
    """
    if v is None:
        return missing
    try:
        f = float(v)
    except (TypeError, ValueError):
        return "?"
    return f"{f:{spec}}{unit}" if math.isfinite(f) else missing


def check_number(
    name: str,
    value: Any,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    integer: bool = False,
    unit: str = "",
) -> float:
    """``value`` as a finite float (or int), or :class:`InputError` naming ``name``.

    Parameters
    ----------
    name : str
        What the value is called where the user gave it: an option
        (``--max-gap``), a manifest key (``[markers] dots``) or a field
        (``radius_mm``).
    value : Any
        The value received.  Booleans and text are refused (``True`` and
        ``"3"`` are no numbers); numpy scalars are numbers.
    gt, ge, lt, le : float, optional
        Bounds: ``> gt``, ``>= ge``, ``< lt``, ``<= le``.
    integer : bool
        Require a whole number; the result is then an ``int``.
    unit : str
        Unit named in the message (``"N"``, ``"mm"``).

    Returns
    -------
    float or int

    Raises
    ------
    InputError
        One line: ``"<name> = <value> is invalid: expected a finite number > 0 (N)"``.

    Examples
    --------
    >>> check_number("mu", 0.5, ge=0)
    0.5
    >>> check_number("--dots", 1, ge=2, integer=True)
    Traceback (most recent call last):
    ...
    rotrack.errors.InputError: --dots = 1 is invalid: expected an integer >= 2
    """
    what = "an integer" if integer else "a finite number"
    bounds = [f"{op} {fmt_g(b, 6)}" for op, b in ((">", gt), (">=", ge), ("<", lt), ("<=", le)) if b is not None]
    expected = " ".join([what, " and ".join(bounds)]).strip() + (f" ({unit})" if unit else "")
    bad = InputError(f"{name} = {show(value)} is invalid: expected {expected}")
    if isinstance(value, (bool, str, bytes)) or value is None or type(value).__name__ == "bool_":
        raise bad
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise bad from None
    if not math.isfinite(x):
        raise bad
    if integer:
        if x != int(x):
            raise bad
        x = int(x)
    if (gt is not None and not x > gt) or (ge is not None and not x >= ge):
        raise bad
    if (lt is not None and not x < lt) or (le is not None and not x <= le):
        raise bad
    return x


def check_type(name: str, value: Any, types: type | tuple[type, ...], expected: str) -> Any:
    """``value`` if it is an instance of ``types``, else :class:`InputError` naming ``name``.

    >>> check_type("colour", "red", dict, "a ColourSpec (parse_colour('red'))")
    Traceback (most recent call last):
    ...
    rotrack.errors.InputError: colour = 'red' is invalid: expected a ColourSpec (parse_colour('red')), got str
    """
    if not isinstance(value, types):
        raise InputError(f"{name} = {show(value)} is invalid: expected {expected}, got {type(value).__name__}")
    return value


def rename_field(message: str, names: Mapping[str, str], *, prefix: str = "") -> str:
    """``message`` with a leading field name replaced by where the value came from.

    A message that starts with a field of ``names`` followed by ``" "`` or
    ``":"`` gets that field replaced by its name in ``names`` and
    ``prefix`` put in front; any other message is returned unchanged (it
    already names its file or option).

    >>> rename_field("n_dots = 1 is invalid: expected an integer >= 2", {"n_dots": "--dots"})
    '--dots = 1 is invalid: expected an integer >= 2'
    >>> rename_field("n_dots = 1 is invalid", {"n_dots": "[markers] dots"}, prefix="experiment.toml: ")
    'experiment.toml: [markers] dots = 1 is invalid'
    """
    for field in sorted(names, key=len, reverse=True):
        if message.startswith(field) and message[len(field):len(field) + 1] in (" ", ":"):
            return prefix + names[field] + message[len(field):]
    return message


@contextlib.contextmanager
def named(names: Mapping[str, str], *, prefix: str = "") -> Iterator[None]:
    """Inside the block, an :class:`InputError` naming a field names the option or key instead.

    Parameters
    ----------
    names : mapping
        Field name -> the name the user gave the value under (``{"n_dots":
        "--dots"}``, ``{"n_dots": "[markers] dots"}``).
    prefix : str
        Put before a renamed message (the manifest's path and ``": "``).

    Examples
    --------
    >>> with named({"max_gap_frames": "--max-gap"}):
    ...     check_number("max_gap_frames", -1, ge=0, integer=True)
    Traceback (most recent call last):
    ...
    rotrack.errors.InputError: --max-gap = -1 is invalid: expected an integer >= 0
    """
    try:
        yield
    except InputError as exc:
        renamed = rename_field(str(exc), names, prefix=prefix)
        if renamed == str(exc):
            raise
        raise InputError(renamed) from None
