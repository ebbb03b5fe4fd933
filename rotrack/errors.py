"""The one exception type rotrack raises for bad input.

Every layer raises :class:`InputError` for problems with what the user gave
(a file, a column, an option); the CLI turns it into one line on stderr and a
non-zero exit.  Programming errors stay ordinary exceptions.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: a file, a field or an option that cannot be used.

    The message is one line and names the file or option and what is wrong,
    e.g. ``"video.mp4: no marker pattern found in the first 90 frames"``.
    """
