"""``rotrack batch``: every experiment under a folder, each in its own process.

- :func:`find_experiments` -- every ``experiment.toml`` under a root
  (sorted; none under a ``results/`` folder);
- :func:`run_batch` -- process them in parallel with
  :func:`analysis.pipeline.process_experiment`, skipping those whose outputs
  are up to date, and report one row per experiment (:class:`BatchReport`).

One broken experiment never stops the others: bad input
(:class:`~rotrack.errors.InputError`) becomes ``failed: <one line>``,
and a worker process that dies (``os._exit``, a segfault in a native
library, the OOM killer) becomes ``failed: worker crashed (...)`` for that
experiment only.  By default every experiment runs in a fresh process of
its own (forked from a clean fork server, else ``spawn``), at most ``workers`` at
once, so a crash is attributed exactly (exit code or signal) and loses
nothing else.  Any :class:`concurrent.futures.Executor`
can be given instead (e.g. a ``ProcessPoolExecutor`` or a
``dask.distributed`` client's executor); when such an executor breaks
(``BrokenProcessPool``), the experiments that were running in it and all
those not yet started are re-run in isolated processes.

What runs each experiment is pluggable: ``run_batch(..., worker=f)`` with
``f(task) -> result`` (default :func:`process_task`; a test passes one that
crashes for a chosen experiment).

Every experiment's outputs are one set (:mod:`analysis.outputs`): an
experiment is up to date when its folder's ``run.json`` lists all
:data:`OUTPUT_FILES` with their sizes, the same inputs (size and mtime),
the same rotrack version and a recording; its warnings (e.g. a truncated
video) are shown again on the skipped row.  Before anything runs, every
output folder is checked: ``--out`` a file, or a folder whose experiment
outputs would overwrite that experiment's inputs, is an
:class:`~rotrack.errors.InputError` for the whole batch; a ``results``
path that is a file fails that experiment only.

Format and rules: docs/batch.md.
"""

from __future__ import annotations

import collections
import multiprocessing as mp
import multiprocessing.connection as mpc
import os
import signal
import time
import traceback
import uuid
from concurrent.futures import BrokenExecutor, Executor, Future, FIRST_COMPLETED, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

from rotrack.analysis.manifest import experiment_inputs
from rotrack.analysis.outputs import (
    RUN_RECORD,
    STAGING_PREFIX,
    OutputOverInput,
    OutputSet,
    RunRecord,
    inputs_unchanged,
    verify_outputs,
)
from rotrack.errors import InputError
from rotrack.fileio import check_output_dir
from rotrack.validate import check_number, one_line

__all__ = [
    "OUTPUT_FILES",
    "BatchRow",
    "BatchReport",
    "WorkerCrashed",
    "find_experiments",
    "experiment_inputs",
    "is_up_to_date",
    "up_to_date_record",
    "process_task",
    "run_batch",
]

MANIFEST_NAME = "experiment.toml"
#: The outputs of one experiment (all must be in its run.json for it to be up to date).
OUTPUT_FILES = ("theta.csv", "track.json", "synced.csv", "events.json", "experiment.pdf", "experiment.png",
                "recording.rrd", "run.json")
#: Exit status of :attr:`BatchReport.exit_code` when an experiment failed.
EXIT_FAILED = 1


# --------------------------------------------------------------------------
# finding experiments and deciding what is up to date
# --------------------------------------------------------------------------


def find_experiments(root: str | os.PathLike) -> list[Path]:
    """Every ``experiment.toml`` under ``root`` (recursively), sorted.

    Manifests inside a folder named ``results`` (at any depth below
    ``root``) or inside a staging folder of a run in progress are skipped:
    those are outputs, not experiments.  ``root`` may also be a single
    manifest or an experiment folder.

    Raises
    ------
    InputError
        ``root`` does not exist.
    """
    root = Path(root)
    if root.is_file():
        return [Path(os.path.abspath(root))]
    if not root.is_dir():
        raise InputError(f"{one_line(str(root))}: no such folder")
    root = Path(os.path.abspath(root))
    found = []
    for p in root.rglob(MANIFEST_NAME):
        if not p.is_file():
            continue
        parts = p.relative_to(root).parts[:-1]
        if "results" in parts or any(q.startswith(STAGING_PREFIX) for q in parts):
            continue
        found.append(p)
    return sorted(found)


def up_to_date_record(inputs: Iterable[Path], out_dir: Path) -> RunRecord | None:
    """The run record of ``out_dir`` when its outputs are up to date, else None.

    Up to date: ``run.json`` is there and lists every file of
    :data:`OUTPUT_FILES` (so a run with ``--no-recording`` is not), each
    with its recorded size; it was written by this rotrack version from
    exactly ``inputs``, each with the recorded size and modification time.
    Never raises for a missing or odd folder (a ``results`` that is a file
    is "not up to date").
    """
    from rotrack import __version__

    try:
        rec = verify_outputs(out_dir) if Path(out_dir).is_dir() else None
    except OSError:
        return None
    if rec is None or rec.command != "process" or rec.rotrack_version != __version__:
        return None
    if not set(OUTPUT_FILES) - {RUN_RECORD} <= set(rec.names):
        return None
    return rec if inputs_unchanged(rec, inputs) else None


def is_up_to_date(inputs: Iterable[Path], out_dir: Path) -> bool:
    """True when :func:`up_to_date_record` finds the outputs up to date."""
    return up_to_date_record(inputs, out_dir) is not None


# --------------------------------------------------------------------------
# the report
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class BatchRow:
    """One experiment of a batch.

    ``status`` is ``"done"``, ``"skipped"`` (outputs up to date) or
    ``"failed"``; ``reason`` is one line (``"up to date"`` when skipped, the
    error when failed, a warning or ``""`` when done).  ``seconds`` is the
    wall time of the experiment's processing (0 when skipped).
    """

    name: str
    path: Path
    status: str
    seconds: float
    reason: str = ""
    out_dir: Path | None = None

    @property
    def text(self) -> str:
        """``done``, ``skipped (up to date)`` or ``failed: <reason>``."""
        if self.status == "skipped":
            return f"skipped ({self.reason or 'up to date'})"
        if self.status == "failed":
            return f"failed: {self.reason}"
        return "done" + (f" ({self.reason})" if self.reason else "")


@dataclass(frozen=True)
class BatchReport:
    """The result of :func:`run_batch`: one :class:`BatchRow` per experiment, in manifest order."""

    root: Path
    rows: tuple[BatchRow, ...]
    wall_s: float = 0.0
    workers: int = 1

    @property
    def n_done(self) -> int:
        return sum(r.status == "done" for r in self.rows)

    @property
    def n_skipped(self) -> int:
        return sum(r.status == "skipped" for r in self.rows)

    @property
    def n_failed(self) -> int:
        return sum(r.status == "failed" for r in self.rows)

    @property
    def exit_code(self) -> int:
        """0 when no experiment failed, else :data:`EXIT_FAILED` (1)."""
        return EXIT_FAILED if self.n_failed else 0

    def row(self, name: str) -> BatchRow:
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(name)

    def table(self) -> str:
        """A plain text table: experiment, status, seconds, manifest; then a totals line."""
        head = ("experiment", "status", "seconds", "manifest")
        body = [(r.name, r.text, f"{r.seconds:.1f}", _rel(r.path, self.root)) for r in self.rows]
        widths = [max([len(h)] + [len(b[i]) for b in body]) for i, h in enumerate(head)]
        fmt = "  ".join(f"{{:<{w}}}" for w in widths[:-1]) + "  {}"
        lines = [fmt.format(*head), fmt.format(*("-" * w for w in widths))]
        lines += [fmt.format(*b) for b in body]
        lines.append(
            f"{len(self.rows)} experiment(s): {self.n_done} done, {self.n_skipped} skipped, "
            f"{self.n_failed} failed in {self.wall_s:.1f} s ({self.workers} worker(s))"
        )
        return "\n".join(lines)

    def to_frame(self):
        import pandas as pd

        return pd.DataFrame(
            [{"name": r.name, "path": str(r.path), "status": r.status, "seconds": r.seconds, "reason": r.reason,
              "out_dir": None if r.out_dir is None else str(r.out_dir)} for r in self.rows]
        )


def _rel(p: Path, root: Path) -> str:
    try:
        return str(Path(p).relative_to(root))
    except ValueError:
        return str(p)


def _one_line(s: str) -> str:
    return " ".join(one_line(str(s)).split()) or "(no message)"


# --------------------------------------------------------------------------
# the worker
# --------------------------------------------------------------------------


def process_task(task: dict) -> dict:
    """Process one experiment (runs in a worker process); never raises for bad input.

    ``task``: ``name``, ``manifest``, ``out_dir``.  Returns ``{"status":
    "done" | "failed", "reason": one line, "seconds"}``; a done row's
    reason holds the run's warnings (``"warning: ..."``).
    """
    t0 = time.perf_counter()
    try:
        import warnings

        import numpy as np

        from rotrack.analysis.pipeline import process_experiment
        from rotrack.tracker.track import set_decode_threads

        set_decode_threads(task.get("threads"))  # this worker's share of the cores
        # as in the CLI: values are range-checked where they are read; no numpy warning reaches the terminal
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            res = process_experiment(task["manifest"], out_dir=task["out_dir"], recording=True)
        reason = "; ".join(f"warning: {_one_line(w)}" for w in getattr(res, "warnings", ()))
        if not reason and res.track.truncated:
            reason = f"warning: {_one_line(res.track.truncated)}"
        return {"status": "done", "reason": reason, "seconds": time.perf_counter() - t0}
    except InputError as exc:
        return {"status": "failed", "reason": _one_line(str(exc)), "seconds": time.perf_counter() - t0}
    except Exception as exc:  # a bug must not stop the batch: report it on one line
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return {
            "status": "failed",
            "reason": _one_line(f"internal error: {type(exc).__name__}: {exc} "
                                f"(at {Path(where.filename).name}:{where.lineno})"),
            "seconds": time.perf_counter() - t0,
        }


# --------------------------------------------------------------------------
# one fresh process per experiment
# --------------------------------------------------------------------------


class WorkerCrashed(RuntimeError):
    """The process running an experiment died without returning (exit code or signal in the message)."""


def _interrupted(signum, frame):
    raise KeyboardInterrupt  # terminate() of an unfinished batch: unwind, so the output set is discarded cleanly


def _child(conn, worker: Callable[[dict], dict], task: dict) -> None:
    signal.signal(signal.SIGTERM, _interrupted)
    try:
        out = (True, worker(task))
    except BaseException as exc:  # noqa: BLE001 - KeyboardInterrupt, SystemExit: handed to the parent
        out = (False, f"{type(exc).__name__}: {exc}")
    conn.send(out)
    conn.close()


def _describe_exit(code: int | None) -> str:
    if code is None:
        return "no exit status"
    if code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


#: Imported once by the fork server, so that every worker starts with them loaded.
PRELOAD = ["rotrack.analysis.pipeline", "rotrack.analysis.viewer"]


def _mp_context():
    """``forkserver`` where the platform has it, else ``spawn``.

    Not ``fork`` of the calling process: by the time a batch starts, that
    process may have written a rerun recording, used OpenCV's or OpenBLAS's
    thread pools, or run a dask cluster (a notebook, the test suite), and a
    child forked from such a process can crash in native code (seen: a
    SIGSEGV in a worker writing its recording).  The fork server is a fresh
    interpreter that only imports :data:`PRELOAD`; workers fork from it, as
    cheaply as from the caller.  Its ``__main__`` is never re-run (the
    caller's ``__main__`` is not loaded there), so ``python -m rotrack batch``
    is safe.
    """
    methods = mp.get_all_start_methods()
    if "forkserver" in methods:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        return ctx
    return mp.get_context("spawn")


def decode_threads(n_workers: int, cores: int | None = None) -> int:
    """Decoder threads per worker: the cores shared between the workers, at least 1 (docs/batch.md)."""
    cores = cores or os.cpu_count() or 1
    return max(1, cores // max(1, n_workers))


def _run_isolated(tasks: Iterable[tuple[int, dict]], n_workers: int, on_done: Callable,
                  worker: Callable[[dict], dict] = process_task) -> None:
    """Run every task in a fresh process of its own, at most ``n_workers`` at once.

    ``on_done(i, task, result_or_exception, seconds)``; a process that dies
    without a result gives :class:`WorkerCrashed` naming its exit code or
    signal, and costs only its own experiment.
    """
    tasks = list(tasks)
    if not tasks:
        return
    ctx = _mp_context()

    queue = collections.deque(tasks)
    running: dict[int, tuple] = {}  # sentinel -> (process, connection, i, task, t0)
    try:
        while queue or running:
            while queue and len(running) < n_workers:
                i, task = queue.popleft()
                recv, send = ctx.Pipe(duplex=False)
                p = ctx.Process(target=_child, args=(send, worker, task), name=f"rotrack-{task['name']}")
                t0 = time.perf_counter()
                p.start()
                send.close()
                running[p.sentinel] = (p, recv, i, task, t0)
            conns = {v[1]: k for k, v in running.items()}
            finished = set()
            # a result on the pipe (read it at once: a big one would block the child's exit), or the process ending
            for r in mpc.wait(list(running) + list(conns)):
                key = conns.get(r, r)
                if key in finished:
                    continue
                finished.add(key)
                p, recv, i, task, t0 = running.pop(key)
                out = None
                try:
                    if recv.poll():
                        out = recv.recv()
                except (EOFError, OSError):
                    out = None
                finally:
                    recv.close()
                p.join()
                dt = time.perf_counter() - t0
                if out is None:
                    on_done(i, task, WorkerCrashed(_describe_exit(p.exitcode)), dt)
                elif out[0]:
                    on_done(i, task, out[1], dt)
                else:
                    on_done(i, task, RuntimeError(out[1]), dt)
    finally:  # interrupted (Ctrl-C): no orphan workers
        for p, recv, *_ in running.values():
            p.terminate()
        for p, recv, *_ in running.values():
            p.join()
            recv.close()


def _run_executor(ex, tasks, limit: int, on_done: Callable,
                  worker: Callable[[dict], dict] = process_task) -> list[tuple[int, dict]]:
    """Run tasks on a given executor, at most ``limit`` in flight; returns those to re-run isolated.

    When the executor breaks (``BrokenProcessPool``), which task killed it is
    unknown: the tasks that were in it and those not yet submitted are
    returned, to be run each in a process of its own.
    """
    pending = collections.deque(tasks)
    inflight: dict[Future, tuple[int, dict, float]] = {}
    rerun: list[tuple[int, dict]] = []
    broken = False
    while (pending and not broken) or inflight:
        while pending and not broken and len(inflight) < limit:
            i, task = pending.popleft()
            try:
                f = ex.submit(worker, task)
            except BrokenExecutor:
                broken = True
                rerun.append((i, task))
                break
            inflight[f] = (i, task, time.perf_counter())
        if not inflight:
            break
        done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
        for f in done:
            i, task, t0 = inflight.pop(f)
            exc = f.exception()
            if isinstance(exc, BrokenExecutor):
                broken = True
                rerun.append((i, task))
            else:
                on_done(i, task, f.result() if exc is None else exc, time.perf_counter() - t0)
    return sorted(rerun + list(pending))


# --------------------------------------------------------------------------
# the batch
# --------------------------------------------------------------------------


def _is_crash(exc: BaseException) -> bool:
    if isinstance(exc, (WorkerCrashed, BrokenExecutor)):
        return True
    return type(exc).__name__ in ("KilledWorker", "WorkerCrashed")


def _dask_executor(executor, scheduler):
    """(executor, things to close) for a dask Client / scheduler address, else (executor, [])."""
    if scheduler is not None:
        try:
            from dask.distributed import Client
        except ImportError:
            raise InputError("--scheduler needs dask.distributed: pip install 'rotrack[dask]'") from None
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot connect ({_one_line(str(exc))})") from None
        return client.get_executor(pure=False), [client]
    if executor is not None and not isinstance(executor, Executor) and hasattr(executor, "get_executor"):
        return executor.get_executor(pure=False), []  # a dask.distributed.Client
    return executor, []


def run_batch(
    root: str | os.PathLike,
    *,
    out: str | os.PathLike | None = None,
    workers: int | None = None,
    force: bool = False,
    executor: Any = None,
    scheduler: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    worker: Callable[[dict], dict] = process_task,
) -> BatchReport:
    """Process every experiment under ``root``, in parallel; one broken experiment never stops the others.

    Parameters
    ----------
    root : path-like
        Folder searched by :func:`find_experiments` (or one manifest).
    out : path-like or None
        None: each experiment's outputs go to ``results/`` beside its
        manifest.  A folder: to ``out/<experiment name>/`` (two experiments
        with the same name: the later ones fail).
    workers : int or None
        Experiments processed at once (default ``os.cpu_count()``).  With a
        given executor: how many are submitted to it at once (default: its
        ``_max_workers``, else ``workers``; all at once for dask).
    force : bool
        Re-process experiments whose outputs are up to date.
    executor : concurrent.futures.Executor, dask.distributed.Client or None
        None: each experiment in a fresh process of its own (forked from a
        fork server where available, else ``spawn``), at most ``workers`` at
        once.  A
        given executor is used as it is and not shut down; if it breaks,
        the experiments it had not finished are re-run in processes of their
        own.
    scheduler : str or None
        Address of a dask.distributed scheduler (``tcp://host:8786``): run
        on its workers (they must see the same file paths).
    progress : callable or None
        ``progress(n_finished, total)``, called once with 0 at the start and
        after every experiment (skipped and failed ones included).
    worker : callable
        ``worker(task) -> {"status", "reason", "seconds"}`` run for each
        experiment to process (default :func:`process_task`); it must be
        picklable for a given executor.

    Returns
    -------
    BatchReport

    Raises
    ------
    InputError
        Before anything runs: ``root`` missing or holding no
        ``experiment.toml``; ``out`` a file or not writable; an
        experiment's folder under ``out`` would overwrite one of its
        inputs (``out`` = the campaign folder itself); ``workers`` < 1.
    """
    from rotrack.analysis.manifest import load_experiment

    t_start = time.perf_counter()
    root = Path(root)
    manifests = find_experiments(root)
    if not manifests:
        raise InputError(f"{one_line(str(root))}: no {MANIFEST_NAME} under this folder (nothing to process)")
    root_abs = Path(os.path.abspath(root if root.is_dir() else root.parent))
    n_workers = os.cpu_count() or 1
    if workers is not None:
        n_workers = int(check_number("--workers", workers, integer=True, ge=1, le=100_000))
    out_root = None
    if out is not None:
        out_root = Path(os.path.abspath(check_output_dir(out, what="--out")))
    total = len(manifests)
    rows: dict[int, BatchRow] = {}

    def report(i: int, row: BatchRow) -> None:
        rows[i] = row
        if progress is not None:
            progress(len(rows), total)

    def on_done(i: int, task: dict, res, seconds: float) -> None:
        def row(status, why, s):
            return BatchRow(task["name"], Path(task["manifest"]), status, s, why, Path(task["out_dir"]))

        if isinstance(res, dict):
            report(i, row(res["status"], res["reason"], float(res["seconds"])))
        elif _is_crash(res):
            why = str(res) if isinstance(res, WorkerCrashed) else f"{type(res).__name__}: {res}"
            why = _one_line(why).split(". ")[0]  # dask's KilledWorker explains at length
            report(i, row("failed", f"worker crashed ({why})", seconds))
        else:
            report(i, row("failed", _one_line(f"{type(res).__name__}: {res}"), seconds))

    # ---- plan in this process, before anything runs: manifests, output folders, up-to-date check
    from rotrack.analysis.pipeline import PROCESS_OUTPUTS

    planned: list[tuple[int, BatchRow | dict]] = []
    used: dict[Path, Path] = {}
    for i, mf in enumerate(manifests):
        try:
            exp = load_experiment(mf)
        except InputError as exc:
            planned.append((i, BatchRow(mf.parent.name, mf, "failed", 0.0, _one_line(str(exc)))))
            continue
        od = exp.root / "results" if out_root is None else out_root / _safe_name(exp.name)
        if od in used:
            planned.append((i, BatchRow(exp.name, mf, "failed", 0.0,
                                        f"output folder {od} is also that of {used[od]}; give the experiments "
                                        "distinct names", od)))
            continue
        used[od] = mf
        inputs = experiment_inputs(exp)
        try:
            OutputSet(od, names=PROCESS_OUTPUTS, inputs=inputs, command="process",
                      what="--out" if out_root is not None else "output folder").check()
        except OutputOverInput as exc:
            if out_root is not None:  # e.g. --out ROOT: the option is wrong for every experiment
                raise InputError(f"experiment {exp.name}: {exc}") from None
            planned.append((i, BatchRow(exp.name, mf, "failed", 0.0, _one_line(str(exc)), od)))
            continue
        except InputError as exc:
            planned.append((i, BatchRow(exp.name, mf, "failed", 0.0, _one_line(str(exc)), od)))
            continue
        rec = None if force else up_to_date_record(inputs, od)
        if rec is not None:
            why = "; ".join(["up to date"] + [f"warning: {_one_line(w)}" for w in rec.warnings])
            planned.append((i, BatchRow(exp.name, mf, "skipped", 0.0, why, od)))
            continue
        planned.append((i, {"name": exp.name, "manifest": str(mf), "out_dir": str(od), "token": uuid.uuid4().hex,
                            "threads": decode_threads(n_workers)}))

    if progress is not None:
        progress(0, total)
    tasks: list[tuple[int, dict]] = []
    for i, item in planned:
        if isinstance(item, BatchRow):
            report(i, item)
        else:
            tasks.append((i, item))

    # ---- run
    ex, to_close = _dask_executor(executor, scheduler)
    try:
        if ex is None:
            _run_isolated(tasks, n_workers, on_done, worker)
            used_workers = n_workers
        else:
            if type(ex).__name__ == "ClientExecutor":
                limit = max(1, len(tasks))  # dask schedules them itself
            else:
                limit = n_workers if workers is not None else (getattr(ex, "_max_workers", None) or n_workers)
            used_workers = getattr(ex, "_max_workers", None) or limit
            rerun = _run_executor(ex, tasks, limit, on_done, worker)
            if rerun:
                _run_isolated(rerun, n_workers, on_done, worker)
    finally:
        for c in to_close:
            try:
                c.close()
            except Exception:
                pass
    wall = time.perf_counter() - t_start
    return BatchReport(root_abs, tuple(rows[i] for i in sorted(rows)), wall, int(used_workers))


def _safe_name(name: str) -> str:
    """An experiment name as one folder name (path separators and leading dots replaced)."""
    s = "".join("_" if c in '/\\:*?"<>|' or ord(c) < 32 else c for c in name).strip().lstrip(".")
    return s or "experiment"
