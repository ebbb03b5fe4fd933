"""rotrack's outputs: written as a *set*, recorded in ``run.json``, never over an input.

Every command that writes results (``process``, ``batch``, ``track``,
``simulate``, ``compare-trk``, ``export-trk``, the ``calibrate`` commands)
writes them through one :class:`OutputSet` (docs/process.md, "Outputs as a
set"):

1. **before any work** the output path is checked (a file where a folder is
   wanted, below a file, unwritable, a name too long: one line, exit 2) and
   held against the inputs: an output that resolves (after symlinks) to an
   input file, or an output folder holding an input and files with output
   names that no earlier ``run.json`` lists, is refused;
2. a **lock** (``.<record>.lock`` beside the record) refuses a second run
   into the same set while one is running; the lock dies with its process;
3. the run writes its files into a hidden **staging folder** inside the
   output folder (:attr:`OutputSet.dir`; adding an output is writing a file
   there); stale staging folders and ``.part`` files of killed runs are
   removed;
4. on success the **commit** removes the old ``run.json`` (the old set is
   no longer valid), removes the old set's files that the new set does not
   have, moves the staged files into place and writes the new ``run.json``
   last: the files with sizes and sha256, the inputs, the rotrack version,
   the parameters and the warnings.  On any error or interruption the
   staging folder is removed and the old set stays as it was.

A reader therefore trusts a folder only when ``run.json`` is there
(:func:`read_run_record`, :func:`verify_outputs`); without it, the folder
is an unfinished run.

Files written into a folder of their own use the record ``run.json``; a
command writing named files among other files (``calibrate stiffness
--out fingers.csv``) uses :meth:`OutputSet.file` and a record beside its
main output (``fingers.run.json``).

Tables
------
The per-frame tables (theta, synced) are written as CSV or Parquet, chosen
by the file's suffix (docs/theta-csv.md, docs/process.md): ``csv`` is text,
floats with fixed decimals, empty cells for "not measured"; ``parquet`` is
columnar binary (pyarrow), full float64 precision, ``status`` kept as a
categorical.  Readers accept both (by suffix, or by Parquet's ``PAR1``
magic bytes).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import contextlib
import dataclasses
import datetime as _dt
import hashlib
import json
import math
import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

from rotrack.errors import InputError
from rotrack.fileio import atomic_open, atomic_path, check_output_dir, check_output_file, make_dirs, same_file
from rotrack.validate import one_line

if TYPE_CHECKING:  # pandas is imported where a table is built (start-up of `rotrack track`)
    import pandas as pd

__all__ = [
    "RUN_RECORD",
    "THETA_FIRST_COLUMNS",
    "OutputFile",
    "RunRecord",
    "OutputSet",
    "output_set",
    "read_run_record",
    "verify_outputs",
    "check_not_inputs",
    "OutputOverInput",
    "inputs_unchanged",
    "jsonable",
    "TABLE_FORMATS",
    "THETA_DECIMALS",
    "marker_ids",
    "table_path",
    "find_table",
    "write_table",
    "read_table",
    "write_theta_csv",
    "write_theta_table",
    "read_theta_csv",
    "read_theta_table",
]

#: Name of the completion record of an output folder.
RUN_RECORD = "run.json"
#: Format version of ``run.json`` (docs/process.md).
RECORD_FORMAT = 1
#: Prefix of the hidden staging folders (never an output name).
STAGING_PREFIX = ".rotrack-staging-"

THETA_FIRST_COLUMNS = ("frame", "time_s", "theta_deg", "status")
#: ``--format`` values and their file suffixes.
TABLE_FORMATS = {"csv": ".csv", "parquet": ".parquet"}
#: Decimals of a theta table's floats in CSV.
THETA_DECIMALS = 9
_MARKER_X = re.compile(r"^m(\d+)_x_px$")


# --------------------------------------------------------------------------
# the record
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class OutputFile:
    """One file of a committed set: ``name`` relative to the record's folder, ``size`` in bytes, ``sha256`` hex."""

    name: str
    size: int
    sha256: str


@dataclass(frozen=True)
class RunRecord:
    """What ``run.json`` holds (format: docs/process.md).

    Attributes
    ----------
    command : str
        What wrote the set (``"process"``, ``"track"``, ``"calibrate stiffness"`` ...).
    rotrack_version : str
    parameters : dict
        The settings that made the outputs (JSON values).
    inputs : tuple of dict
        ``{"path", "size", "mtime_ns", "sha256"}`` per input file.
    outputs : tuple of OutputFile
    warnings : tuple of str
        One line each (e.g. the video was truncated; a log covers too little).
    status : {"complete", "truncated"}
        ``"truncated"``: the video was truncated or damaged; the outputs are
        complete for the frames that decoded.
    started, finished : str
        ISO-8601 UTC times.
    """

    command: str
    rotrack_version: str
    parameters: dict
    inputs: tuple[dict, ...]
    outputs: tuple[OutputFile, ...]
    warnings: tuple[str, ...] = ()
    status: str = "complete"
    started: str = ""
    finished: str = ""

    def to_json(self) -> dict:
        d = dataclasses.asdict(self)
        d = {"format": RECORD_FORMAT, **d}
        d["outputs"] = [dataclasses.asdict(o) for o in self.outputs]
        return d

    @classmethod
    def from_json(cls, d: dict) -> "RunRecord":
        return cls(
            command=str(d["command"]),
            rotrack_version=str(d["rotrack_version"]),
            parameters=dict(d.get("parameters") or {}),
            inputs=tuple(dict(i) for i in d.get("inputs") or ()),
            outputs=tuple(OutputFile(str(o["name"]), int(o["size"]), str(o["sha256"])) for o in d["outputs"]),
            warnings=tuple(str(w) for w in d.get("warnings") or ()),
            status=str(d.get("status", "complete")),
            started=str(d.get("started", "")),
            finished=str(d.get("finished", "")),
        )

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.outputs)


def read_run_record(path: str | os.PathLike) -> RunRecord | None:
    """The record of a folder (``path/run.json``) or a record file; None when absent or unreadable.

    None means: no complete set is there (a run never finished, or the
    folder holds no rotrack outputs).
    """
    p = Path(path)
    if p.is_dir():
        p = p / RUN_RECORD
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
        return RunRecord.from_json(d)
    except (OSError, ValueError, KeyError, TypeError):
        return None


def verify_outputs(path: str | os.PathLike, *, hashes: bool = False) -> RunRecord | None:
    """The record when every file it lists is there with its recorded size (and sha256 with ``hashes``), else None."""
    p = Path(path)
    rec = read_run_record(p)
    if rec is None:
        return None
    folder = p if p.is_dir() else p.parent
    for o in rec.outputs:
        f = folder / o.name
        try:
            if f.stat().st_size != o.size:
                return None
        except OSError:
            return None
        if hashes and _sha256(f) != o.sha256:
            return None
    return rec


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def jsonable(o: Any) -> Any:
    """``o`` as JSON values: dataclasses as dicts, paths as strings, numpy scalars as numbers, NaN/inf as None."""
    if dataclasses.is_dataclass(o) and not isinstance(o, type):
        return {f.name: jsonable(getattr(o, f.name)) for f in dataclasses.fields(o)}
    if isinstance(o, dict):
        return {str(k): jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple, set, frozenset)):
        return [jsonable(v) for v in o]
    if isinstance(o, os.PathLike):
        return os.fspath(o)
    if isinstance(o, bool) or o is None or isinstance(o, str):
        return o
    if hasattr(o, "item") and callable(o.item) and getattr(o, "shape", None) == ():
        o = o.item()
    if isinstance(o, int):
        return o
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, (_dt.datetime, _dt.date, _dt.time)):
        return o.isoformat()
    if callable(o):
        return getattr(o, "__qualname__", type(o).__name__)
    return one_line(str(o))


# --------------------------------------------------------------------------
# outputs against inputs
# --------------------------------------------------------------------------


class OutputOverInput(InputError):
    """An output would overwrite an input (or files of unknown origin in an input folder)."""


def check_not_inputs(targets: Iterable[Path], inputs: Iterable[str | os.PathLike], *, what: str = "--out") -> None:
    """Refuse any target that resolves (after symlinks) to an input file.

    Raises
    ------
    InputError
        ``"--out DIR: synced.csv would overwrite the input DIR/synced.csv; choose another output folder"``.
    """
    inputs = [Path(i) for i in inputs if i is not None]
    for t in targets:
        for i in inputs:
            if same_file(t, i):
                raise OutputOverInput(
                    f"{what} {one_line(str(t.parent))}: {one_line(t.name)} would overwrite the input "
                    f"{one_line(str(i))}; choose another output name or folder"
                )


def _foreign_in_input_folder(folder: Path, names: Iterable[str], inputs: Sequence[Path], ours: set[str],
                             what: str) -> None:
    """An output folder that holds an input must not hold files with output names that rotrack did not write."""
    real = os.path.realpath(folder)
    if not any(os.path.realpath(Path(i).parent) == real for i in inputs):
        return
    for n in names:
        f = folder / n
        if os.path.lexists(f) and n not in ours:
            raise OutputOverInput(
                f"{what} {one_line(str(folder))}: the folder holds inputs and a file {one_line(n)} that no "
                f"{RUN_RECORD} of rotrack lists (it may be your data); choose another output folder"
            )


# --------------------------------------------------------------------------
# the lock
# --------------------------------------------------------------------------


class _Lock:
    """An exclusive lock on ``path`` held while the run writes; released when the process ends, however it ends."""

    def __init__(self, path: Path, what: str) -> None:
        self.path, self.what, self.fh = path, what, None

    def acquire(self) -> None:
        for _ in range(5):
            fh = open(self.path, "a+", encoding="utf-8")
            try:
                _lock_file(fh)
            except BlockingIOError:
                fh.seek(0)
                holder = one_line(fh.read().strip()) or "another process"
                fh.close()
                raise InputError(
                    f"{self.what} {one_line(str(self.path.parent))}: another rotrack run is writing there ({holder}); "
                    "wait for it to finish or choose another output folder"
                ) from None
            # the file may have been removed by a run finishing meanwhile: lock the one that is there
            try:
                same = os.path.samestat(os.fstat(fh.fileno()), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                fh.seek(0)
                fh.truncate()
                fh.write(f"pid {os.getpid()} since {_now()}\n")
                fh.flush()
                self.fh = fh
                return
            fh.close()
        raise InputError(f"{self.what} {one_line(str(self.path.parent))}: cannot take the output lock {self.path.name}")

    def release(self) -> None:
        if self.fh is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)
        with contextlib.suppress(OSError):
            self.fh.close()
        self.fh = None


def _lock_file(fh) -> None:
    """Non-blocking exclusive lock of an open file; BlockingIOError when held by another process."""
    try:
        import fcntl
    except ImportError:  # Windows
        import msvcrt

        try:
            msvcrt.locking(fh.fileno(), msvcrt.LK_NBLCK, 1)
        except OSError:
            raise BlockingIOError from None
        return
    fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)


# --------------------------------------------------------------------------
# the set
# --------------------------------------------------------------------------


class OutputSet:
    """One run's outputs, written as a set (see the module docstring).

    Parameters
    ----------
    folder : path-like
        Where the outputs go (created if missing).
    names : sequence of str
        The file names the run may write into ``folder`` (checked against
        the inputs before work starts; an old file of one of these names
        that the new set does not hold is removed on commit, so that
        ``--no-recording`` leaves no old ``recording.rrd`` behind).  Files
        written into :attr:`dir` under other names join the set too.
    inputs : iterable of path-like
        The files the outputs are made from; never overwritten, recorded
        with size, mtime and sha256.
    command : str
        Recorded in ``run.json``.
    parameters : dict or dataclass
        Recorded in ``run.json`` (:func:`jsonable`).
    record : str
        File name of the completion record in ``folder`` (``run.json``).
    what : str
        The option or argument the folder came from, for messages.

    Notes
    -----
    Use as a context manager: entering checks, locks and makes the staging
    folder; leaving without an exception commits, with one discards.
    Stateful on purpose (a lock and a staging folder are held).
    """

    def __init__(
        self,
        folder: str | os.PathLike,
        *,
        names: Sequence[str] = (),
        inputs: Iterable[str | os.PathLike] = (),
        command: str,
        parameters: Any = None,
        record: str = RUN_RECORD,
        what: str = "--out",
    ) -> None:
        self.folder = Path(folder)
        self.names = tuple(dict.fromkeys(names))
        self.inputs = tuple(Path(p) for p in inputs if p is not None)
        self.command = command
        self.parameters = {} if parameters is None else parameters
        self.record = record
        self.what = what
        self.warnings: list[str] = []
        self.status = "complete"
        self._files: dict[Path, Path] = {}  # staged temp file -> final path (outside self.dir)
        self._dir: Path | None = None
        self._lock: _Lock | None = None
        self._started = ""
        self._created: list[Path] = []
        self.committed: RunRecord | None = None

    # ---- context
    def __enter__(self) -> "OutputSet":
        self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()

    @classmethod
    def for_files(cls, primary: str | os.PathLike, **kwargs) -> "OutputSet":
        """A set of named files (:meth:`file`) whose record is ``<primary stem>.run.json`` beside ``primary``.

        For commands writing files among other files (``--out fingers.csv``):
        the lock and the record are per main output, not per folder.
        """
        primary = Path(primary)
        what = kwargs.get("what", "--out")
        check_output_file(primary, what=what)
        kwargs.setdefault("record", f"{primary.stem}.run.json")
        return cls(primary.parent if str(primary.parent) else Path("."), **kwargs)

    @property
    def dir(self) -> Path:
        """The staging folder (made on first use): write the outputs here under their final names."""
        if self._lock is None:
            raise RuntimeError("OutputSet: not open")
        if self._dir is None:
            self._dir = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{Path(self.record).stem}-", dir=self.folder))
        return self._dir

    @property
    def record_path(self) -> Path:
        return self.folder / self.record

    def final(self, name: str) -> Path:
        """Where ``name`` will be once committed."""
        return self.folder / name

    def warn(self, text: str) -> None:
        """Keep a one-line warning in ``run.json``."""
        self.warnings.append(one_line(text))

    # ---- steps
    def check(self) -> set[str]:
        """The checks made before any work, creating nothing; returns the names the folder's old record lists.

        Raises
        ------
        InputError
            The folder cannot be written (:func:`rotrack.fileio.check_output_dir`).
        OutputOverInput
            An output would overwrite an input, or the folder holds inputs
            and a file with an output name that no record lists.
        """
        check_output_dir(self.folder, what=self.what)
        old = read_run_record(self.record_path)
        ours = set(old.names) if old is not None else set()
        targets = [self.folder / n for n in (*self.names, self.record)]
        check_not_inputs(targets, self.inputs, what=self.what)
        _foreign_in_input_folder(self.folder, self.names, self.inputs, ours, self.what)
        return ours

    def open(self) -> None:
        """Check, make the folder, take the lock, remove what killed runs left."""
        ours = self.check()
        missing = []
        p = self.folder
        while not os.path.lexists(p) and p.parent != p:
            missing.append(p)
            p = p.parent
        make_dirs(self.folder, what=self.what)
        self._created = missing  # removed again on abort when still empty (deepest first)
        self._lock = _Lock(self.folder / f".{self.record}.lock", self.what)
        try:
            self._lock.acquire()
        except OSError as exc:
            self._lock = None
            raise InputError(f"{self.what} {one_line(str(self.folder))}: cannot take the output lock "
                             f"({exc.strerror or exc})") from None
        try:
            self._clean_stale(ours)
        except BaseException:
            self._lock.release()
            raise
        self._started = _now()

    def file(self, path: str | os.PathLike, *, what: str | None = None) -> Path:
        """A staged path for an output file outside :attr:`dir` (its folder is created); moved onto ``path`` on commit.

        For commands whose outputs are named files (``--out fingers.csv``,
        ``--png fig.png``).  ``path`` is checked like the folder and
        against the inputs at once.
        """
        final = Path(path)
        w = what or self.what
        check_output_file(final, what=w)
        check_not_inputs([final], self.inputs, what=w)
        make_dirs(final.parent if str(final.parent) else Path("."), what=w)
        for staged, f in self._files.items():
            if same_file(f, final):
                return staged
        _remove_parts(final.parent, [final.name])  # left by a killed run writing this file (the lock is ours)
        fd, tmp = tempfile.mkstemp(prefix=f".{final.stem}.", suffix=f".part{final.suffix}", dir=final.parent)
        os.close(fd)
        self._files[Path(tmp)] = final
        return Path(tmp)

    def _clean_stale(self, ours: set[str]) -> None:
        """Remove staging folders and ``.part`` files that earlier, killed runs of this set left."""
        stem = Path(self.record).stem
        for entry in list(os.scandir(self.folder)):
            if entry.name.startswith(f"{STAGING_PREFIX}{stem}-") and entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path, ignore_errors=True)
        _remove_parts(self.folder, set(self.names) | ours | {self.record})

    def commit(self) -> RunRecord:
        """Move the staged files into place and write the record last (see the module docstring)."""
        if self._lock is None:
            raise RuntimeError("OutputSet: not open")
        try:
            staging = self._dir
            staged = [] if staging is None else sorted(p for p in staging.rglob("*") if p.is_file() or p.is_symlink())
            rel = [p.relative_to(staging) for p in staged]
            finals = [self.folder / r for r in rel] + list(self._files.values())
            check_not_inputs(finals, self.inputs, what=self.what)
            if any(str(r) == self.record for r in rel):
                raise RuntimeError(f"OutputSet: an output may not be called {self.record}")
            outputs = [OutputFile(r.as_posix(), p.stat().st_size, _sha256(p)) for r, p in zip(rel, staged)]
            for tmp, final in self._files.items():
                outputs.append(OutputFile(_rel_name(final, self.folder), tmp.stat().st_size, _sha256(tmp)))
            inputs = [_input_entry(p) for p in dict.fromkeys(self.inputs)]
            record = RunRecord(
                command=self.command,
                rotrack_version=_version(),
                parameters=jsonable(self.parameters),
                inputs=tuple(inputs),
                outputs=tuple(outputs),
                warnings=tuple(self.warnings),
                status=self.status,
                started=self._started,
                finished=_now(),
            )
            # 1. the old set stops being valid
            old = read_run_record(self.record_path)
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.record_path)
            # 2. its files (and files of our names) that the new set does not hold go
            new_names = {o.name for o in outputs}
            stale = set(self.names) | (set(old.names) if old is not None else set())
            for n in sorted(stale - new_names):
                f = self.folder / n
                if f.is_file() or f.is_symlink():
                    with contextlib.suppress(OSError):
                        os.unlink(f)
            # 3. the new files move into place
            for r, p in zip(rel, staged):
                dest = self.folder / r
                dest.parent.mkdir(parents=True, exist_ok=True)
                if dest.is_dir() and not dest.is_symlink():
                    shutil.rmtree(dest)
                os.replace(p, dest)
            for tmp, final in self._files.items():
                os.replace(tmp, final)
            self._files.clear()
            # 4. the record, last
            with atomic_open(self.record_path, "w") as fh:
                json.dump(record.to_json(), fh, indent=2, allow_nan=False)
                fh.write("\n")
            self.committed = record
            return record
        finally:
            self._discard()

    def abort(self) -> None:
        """Throw the staged files away; the old set stays as it was (a folder made for the run and still empty goes)."""
        self._discard()
        for d in self._created:
            try:
                os.rmdir(d)
            except OSError:
                break
        self._created = []

    def _discard(self) -> None:
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None
        for tmp in self._files:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self._files.clear()
        if self._lock is not None:
            self._lock.release()
            self._lock = None


def _remove_parts(folder: Path, names) -> None:
    """Remove the temporary files :func:`rotrack.fileio.atomic_open` / ``atomic_path`` make for ``names`` in ``folder``."""
    wanted = [(f".{n}.", ".part", f".{Path(n).stem}.", f".part{Path(n).suffix}") for n in names]
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return
    for entry in entries:
        n = entry.name
        if not (n.startswith(".") and ".part" in n and entry.is_file(follow_symlinks=False)):
            continue
        for a, b, c, d in wanted:
            if (n.startswith(a) and n.endswith(b)) or (n.startswith(c) and n.endswith(d)):
                with contextlib.suppress(OSError):
                    os.unlink(entry.path)
                break


@contextlib.contextmanager
def output_set(folder: str | os.PathLike, **kwargs) -> Iterator[OutputSet]:
    """``with output_set(DIR, names=..., inputs=..., command=...) as out:`` write into ``out.dir``; see :class:`OutputSet`."""
    with OutputSet(folder, **kwargs) as out:
        yield out


def _rel_name(path: Path, folder: Path) -> str:
    try:
        return Path(os.path.relpath(path, folder)).as_posix()
    except ValueError:  # another drive
        return str(path)


def _input_entry(p: Path) -> dict:
    try:
        st = p.stat()
    except OSError:
        return {"path": str(p), "size": None, "mtime_ns": None, "sha256": None}
    return {"path": os.path.abspath(p), "size": st.st_size, "mtime_ns": st.st_mtime_ns, "sha256": _sha256(p)}


def _version() -> str:
    from rotrack import __version__

    return __version__


def inputs_unchanged(record: RunRecord, inputs: Iterable[str | os.PathLike]) -> bool:
    """True when ``inputs`` are exactly the recorded inputs with the recorded size and mtime (no hashing)."""
    want = {os.path.abspath(p) for p in inputs}
    have = {i.get("path"): i for i in record.inputs}
    if want != set(have):
        return False
    for p in want:
        try:
            st = os.stat(p)
        except OSError:
            return False
        if st.st_size != have[p].get("size") or st.st_mtime_ns != have[p].get("mtime_ns"):
            return False
    return True



# --------------------------------------------------------------------------
# tables: theta and synced, CSV or Parquet
# --------------------------------------------------------------------------


def marker_ids(df: pd.DataFrame) -> list[int]:
    """Sorted marker numbers i for which a theta table has both ``m{i}_x_px`` and ``m{i}_y_px`` (maybe none)."""
    return sorted(int(m.group(1)) for c in map(str, df.columns)
                  if (m := _MARKER_X.match(c)) and f"m{m.group(1)}_y_px" in df.columns)


def table_path(folder: str | Path, stem: str, table_format: str = "csv") -> Path:
    """``folder/stem.csv`` or ``folder/stem.parquet`` (``table_format`` one of :data:`TABLE_FORMATS`)."""
    if table_format not in TABLE_FORMATS:
        raise InputError(f"--format: got {table_format!r}, expected one of {', '.join(TABLE_FORMATS)}")
    return Path(folder) / f"{stem}{TABLE_FORMATS[table_format]}"


def find_table(folder: str | Path, stem: str) -> Path | None:
    """The ``stem`` table in ``folder`` in whichever format it was written (CSV first), or None."""
    for suffix in TABLE_FORMATS.values():
        p = Path(folder) / f"{stem}{suffix}"
        if p.is_file():
            return p
    return None


def _is_parquet(path: Path) -> bool:
    if path.suffix.lower() == ".parquet":
        return True
    try:
        with open(path, "rb") as fh:
            return fh.read(4) == b"PAR1"
    except OSError:
        return False


def write_table(df: pd.DataFrame, path: str | Path, *, decimals: int = 6) -> Path:
    """Write ``df`` atomically as CSV (floats with ``decimals`` decimals) or Parquet, chosen by the suffix of ``path``."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        with atomic_path(path) as tmp:
            df.to_parquet(tmp, index=False, engine="pyarrow")
    elif suffix == ".csv":
        with atomic_open(path, "w", newline="") as fh:
            df.to_csv(fh, index=False, float_format=f"%.{int(decimals)}f")
    else:
        raise InputError(f"{path}: unknown table format {suffix or '(no suffix)'!r}, expected .csv or .parquet")
    return path


def read_table(path: str | Path, *, need: tuple[str, ...] = (), what: str = "table") -> pd.DataFrame:
    """Read a table written by :func:`write_table` (CSV or Parquet).

    Raises
    ------
    InputError
        Missing or unreadable file, or a column of ``need`` missing (one line naming the file).
    """
    path = Path(path)
    name = one_line(str(path))
    if not path.is_file():
        raise InputError(f"{name}: no such file")
    parquet = _is_parquet(path)
    if not parquet:
        try:
            with open(path, "rb") as fh:
                head = fh.read(4096)
        except OSError as exc:
            raise InputError(f"{name}: cannot read ({exc.strerror})") from None
        if b"\x00" in head:
            raise InputError(f"{name}: binary file, expected a {what} (CSV or Parquet)")
    import pandas as pd

    try:
        df = pd.read_parquet(path, engine="pyarrow") if parquet else pd.read_csv(path)
    except (ValueError, OSError, pd.errors.ParserError) as exc:
        why = one_line(str(exc).splitlines()[0]) if str(exc) else type(exc).__name__
        raise InputError(f"{name}: not a readable {what} ({why})") from None
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise InputError(f"{path}: not a {what}: missing column(s) {', '.join(missing)} "
                         f"(it has {', '.join(map(str, df.columns[:8]))}{' …' if len(df.columns) > 8 else ''})")
    return df


def _theta_ordered(df: pd.DataFrame) -> pd.DataFrame:
    missing = [c for c in THETA_FIRST_COLUMNS if c not in df.columns]
    if missing:
        raise ValueError(f"df: missing columns {missing}, expected {THETA_FIRST_COLUMNS} first")
    rest = [c for c in df.columns if c not in THETA_FIRST_COLUMNS]
    return df[list(THETA_FIRST_COLUMNS) + rest]


def write_theta_table(df: pd.DataFrame, path: str | Path) -> Path:
    """Write the tracker's table as ``theta.csv`` or ``theta.parquet`` (format: docs/theta-csv.md).

    The first four columns are exactly ``frame,time_s,theta_deg,status``.
    CSV: empty cells mean "not measured", floats get :data:`THETA_DECIMALS`
    decimals (time to the ns, positions and θ to 1e-9: a Tracker export →
    import round trip then keeps θ within 1e-6°); Parquet: NaN, full
    precision.
    """
    return write_table(_theta_ordered(df), path, decimals=THETA_DECIMALS)


def write_theta_csv(df: pd.DataFrame, path: str | Path) -> Path:
    """:func:`write_theta_table` to a ``.csv`` path (kept for callers that always write CSV)."""
    path = Path(path)
    if path.suffix.lower() != ".csv":
        raise ValueError(f"path: got {path}, expected a .csv file (write_theta_table writes .parquet too)")
    return write_theta_table(df, path)


def read_theta_table(path: str | Path) -> pd.DataFrame:
    """Read a ``theta.csv`` or ``theta.parquet`` back (``status`` as a categorical of the three statuses)."""
    from rotrack.tracker.series import STATUSES

    df = read_table(path, need=THETA_FIRST_COLUMNS, what="theta table")
    bad = sorted(set(df["status"].dropna().astype(str)) - set(STATUSES))
    if bad:
        raise InputError(f"{path}: column 'status': unknown value(s) {', '.join(map(repr, bad))}, "
                         f"expected {', '.join(STATUSES)}")
    import pandas as pd

    df["status"] = pd.Categorical(df["status"].astype(object), categories=STATUSES)
    return df


def read_theta_csv(path: str | Path) -> pd.DataFrame:
    """:func:`read_theta_table` (either format; the name is kept for existing callers)."""
    return read_theta_table(path)
