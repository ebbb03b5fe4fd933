"""Progress bars for long runs: a tqdm bar in a terminal or a Jupyter notebook, silent elsewhere unless asked.

Long functions take ``progress=``: a callable ``(done, total)``, ``True``
(always a bar), ``False`` (never) or ``None`` (a bar only in an interactive
session: a Jupyter notebook, or a Python prompt on a terminal).  Bars come
from ``tqdm.auto``: a widget in Jupyter, text on a terminal.
"""

from __future__ import annotations

import sys
from typing import Callable, Union

__all__ = ["ProgressLike", "interactive", "progress_callback"]

#: What a ``progress=`` argument accepts.
ProgressLike = Union[None, bool, Callable[[int, Union[int, None]], None]]


def interactive() -> bool:
    """True in a Jupyter/IPython kernel or at an interactive prompt on a terminal."""
    shell = sys.modules.get("IPython")
    if shell is not None:
        try:
            ip = shell.get_ipython()
        except Exception:  # noqa: BLE001 - IPython present but unusable
            ip = None
        if ip is not None and type(ip).__name__ == "ZMQInteractiveShell":
            return True
    return bool(getattr(sys, "ps1", None) or sys.flags.interactive) and sys.stderr.isatty()


def progress_callback(progress: ProgressLike, desc: str, *, unit: str = "frame"
                      ) -> tuple[Callable[[int, int | None], None] | None, Callable[[], None]]:
    """``progress=`` -> (callback or None, close).

    Parameters
    ----------
    progress : callable, bool or None
        See the module docstring.
    desc : str
        The bar's label.
    unit : str
        What is counted.

    Returns
    -------
    callback : callable(done, total) or None
    close : callable
        Ends the bar (a no-op when there is none); call it in ``finally``.
    """
    if callable(progress):
        return progress, lambda: None
    if progress is None:
        progress = interactive()
    if not progress:
        return None, lambda: None
    from tqdm.auto import tqdm

    bar = tqdm(desc=desc, unit=unit, leave=False, dynamic_ncols=True, file=sys.stderr)

    def update(done: int, total: int | None) -> None:
        if total and bar.total != total:
            bar.total = total
            bar.refresh()
        bar.update(done - bar.n)

    return update, bar.close
