"""Checking and showing values: one validator, one formatter, one-line messages.

Every parameter class and reader of rotrack checks numbers with
:func:`check_number` and shows values in messages with :func:`show`, so an
error reads the same wherever it comes from and never carries a Python repr
(``np.float64(inf)``, ``datetime.datetime(...)``) or a line break.
"""

from __future__ import annotations

import datetime as _dt
import math
import numbers
from typing import Any

from rotrack.errors import InputError

__all__ = ["check_number", "show", "fmt_g", "one_line"]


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
        The value received.  Booleans are refused (``True`` is no number).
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
    if isinstance(value, bool) or value is None:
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
