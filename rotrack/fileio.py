"""File output that never loses data: atomic files and output paths checked before any work.

- :func:`atomic_open`, :func:`atomic_path` -- a file is either complete or
  absent, never half-written;
- :func:`check_output_dir`, :func:`check_output_file` -- an output path that
  cannot be written (a file where a folder is wanted, below a file, in an
  unwritable or missing root, a name longer than the file system allows)
  is an :class:`~rotrack.errors.InputError` naming the option and the path,
  raised before any work starts;
- :func:`same_file` -- do two paths name the same file (after symlinks)?

The output *set* of a run (a folder's files written together, the
``run.json`` completion record, the lock) is built on these by
:mod:`rotrack.analysis.outputs`.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path
from typing import IO, Iterator

from rotrack.errors import InputError
from rotrack.validate import one_line

__all__ = ["atomic_open", "atomic_path", "check_output_dir", "check_output_file", "make_dirs", "same_file", "os_error_text"]

#: Longest file-name component, bytes, when the file system cannot be asked (POSIX NAME_MAX).
NAME_MAX = 255


def _umask_mode() -> int:
    """0o666 less the process umask: what a plain open() would have created."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path``; rename it onto ``path`` on success.

    On any exception the temporary file is removed and ``path`` is left as it
    was (absent, or the previous complete version).

    Parameters
    ----------
    path : path-like
        Final destination.  Its folder must exist.
    mode : {"w", "wb"}
        Text or binary.
    **kwargs
        Passed to :func:`open` (``newline=""``, ``encoding=`` ...).
    """
    path = Path(path)
    if mode not in ("w", "wb"):
        raise ValueError(f"mode: got {mode!r}, expected 'w' or 'wb'")
    if "b" not in mode:
        kwargs.setdefault("encoding", "utf-8")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.chmod(tmp, _umask_mode())  # mkstemp makes 0600; outputs are ordinary files
    try:
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_path(path: str | os.PathLike) -> "contextlib.AbstractContextManager[Path]":
    """Yield a temporary path beside ``path`` for writers that want a file name.

    The caller writes the temporary path completely (e.g. a video encoder or
    the rerun SDK); on success it is renamed onto ``path``, on error removed.
    """
    return _atomic_path(Path(path))


@contextlib.contextmanager
def _atomic_path(path: Path) -> Iterator[Path]:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".part{path.suffix}", dir=path.parent)
    os.close(fd)
    os.chmod(tmp, _umask_mode())
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp_path)
        raise


# --------------------------------------------------------------------------
# output paths, checked before any work
# --------------------------------------------------------------------------


def os_error_text(exc: OSError) -> str:
    """An OSError as one line: ``"<path>: <reason>"`` (no errno number, no Python repr)."""
    reason = exc.strerror or type(exc).__name__
    where = exc.filename if exc.filename is not None else ""
    if exc.filename2 is not None:
        where = f"{where} -> {exc.filename2}"
    return one_line(f"{os.fsdecode(where)}: {reason}" if where != "" else reason)


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """True when ``a`` and ``b`` name the same file: the same inode when both exist, else the same resolved path."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def _name_max(existing: Path) -> int:
    try:
        return int(os.pathconf(existing, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return NAME_MAX


def _nearest_existing(path: Path) -> Path:
    p = path
    while not os.path.lexists(p):
        if p.parent == p:
            break
        p = p.parent
    return p


def _check_creatable(path: Path, what: str, kind: str) -> None:
    """``path`` (absent) can be created: no component too long, no file on the way, the nearest existing folder writable."""
    base = _nearest_existing(path.parent if kind == "file" else path)
    limit = _name_max(base if base.is_dir() else base.parent)
    for part in path.parts:
        if len(os.fsencode(part)) > limit:
            shown = part if len(part) <= 40 else part[:20] + "..." + part[-12:]
            raise InputError(
                f"{what} {one_line(str(path))}: the name {one_line(shown)!r} is {len(os.fsencode(part))} bytes long; "
                f"the file system allows at most {limit}"
            )
    if not base.exists():  # a dangling symlink on the way
        raise InputError(f"{what} {one_line(str(path))}: {one_line(str(base))} is a broken link")
    if not base.is_dir():
        raise InputError(f"{what} {one_line(str(path))}: {one_line(str(base))} is a file, not a folder")
    if not os.access(base, os.W_OK | os.X_OK):
        raise InputError(f"{what} {one_line(str(path))}: the folder {one_line(str(base))} is not writable")


def check_output_dir(path: str | os.PathLike, *, what: str = "--out") -> Path:
    """Check that ``path`` is, or can be made, a writable output folder; nothing is created.

    Parameters
    ----------
    path : path-like
        The output folder (created later by the caller if missing).
    what : str
        The option or argument it came from, for the message (``--out``).

    Returns
    -------
    Path
        ``path`` as given (not resolved).

    Raises
    ------
    InputError
        One line naming ``what`` and the path: it is a file; a component
        on the way is a file or a broken link; a name component is longer
        than the file system allows (255 bytes); the nearest existing
        folder is not writable.  A missing root that cannot be created
        (``/proc/x``) is found when the folder is made (then also one
        line, see :func:`make_dirs`).
    """
    p = Path(path)
    if str(path) == "":
        raise InputError(f"{what}: got '', expected a folder")
    if os.path.lexists(p):
        if not p.is_dir():
            kind = "a broken link" if not p.exists() else "a file"
            raise InputError(f"{what} {one_line(str(p))}: is {kind}, expected a folder")
        if not os.access(p, os.W_OK | os.X_OK):
            raise InputError(f"{what} {one_line(str(p))}: the folder is not writable")
        return p
    _check_creatable(p, what, "dir")
    return p


def check_output_file(path: str | os.PathLike, *, what: str = "--out") -> Path:
    """Check that a file can be written at ``path`` (its folder may be missing: it is created); nothing is created.

    Raises
    ------
    InputError
        ``path`` is a folder, or its folder cannot be made or written (see
        :func:`check_output_dir`).
    """
    p = Path(path)
    if str(path) == "":
        raise InputError(f"{what}: got '', expected a file name")
    if p.is_dir():
        raise InputError(f"{what} {one_line(str(p))}: is a folder, expected a file name")
    if os.path.lexists(p):
        if not os.access(p.parent if str(p.parent) else ".", os.W_OK | os.X_OK):
            raise InputError(f"{what} {one_line(str(p))}: the folder {one_line(str(p.parent))} is not writable")
        return p
    if os.path.lexists(p.parent) and p.parent.is_dir():
        _check_creatable(p, what, "file")
    else:
        check_output_dir(p.parent, what=what)
        _check_creatable(p, what, "file")
    return p


def make_dirs(path: str | os.PathLike, *, what: str = "--out") -> Path:
    """``mkdir -p path``; an OSError becomes one :class:`InputError` line naming ``what`` and the path."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError(f"{what} {one_line(str(p))}: is a file, expected a folder") from None
    except OSError as exc:
        raise InputError(f"{what} {one_line(str(p))}: cannot create the folder ({exc.strerror or exc})") from None
    return p

