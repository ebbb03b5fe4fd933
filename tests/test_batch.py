"""`rotrack batch`: many generated experiments, each in its own process."""

from __future__ import annotations

import functools
import os
import shutil
import time
from dataclasses import replace
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

from rotrack.analysis.batch import OUTPUT_FILES, BatchReport, find_experiments, process_task, run_batch
from rotrack.analysis.simulate import ExperimentSpec, simulate_experiment
from rotrack.tracker import artificial as A

SCENE = A.SceneSpec(width=640, height=480, object_radius_px=110.0, marker_offsets_px=(0.0, 48.0, 88.0),
                    marker_radius_px=6.0)
#: tiny experiments (~100 frames, ~0.5 s to process): slip at the last step
TINY = ExperimentSpec(scene=SCENE, pressures_bar=(0.40, 0.56, 0.64), plateau_s=1.5, ramp_s=0.2,
                      video_start_s=0.5, after_slip_s=0.6)
NAMES = ("exp0", "exp1", "exp2", "exp3")


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("batch_inputs")
    for i, n in enumerate(NAMES):
        simulate_experiment(root / n, replace(TINY, name=n, seed=i, k_t=0.16 - 0.01 * i))
    return root


@pytest.fixture
def campaign(generated, tmp_path) -> Path:
    """A fresh copy of the generated inputs (no outputs yet)."""
    root = tmp_path / "campaign"
    shutil.copytree(generated, root)
    return root


def _crash_for(name: str, task: dict) -> dict:
    """A batch worker that dies (os._exit(3), like a segfault) for experiment ``name`` and processes the others."""
    if task["name"] == name:
        os._exit(3)
    return process_task(task)


def crashing(name: str):
    """The pluggable batch worker for the crash tests (picklable for a process pool)."""
    return functools.partial(_crash_for, name)


def _bump(path: Path, seconds: float = 5.0) -> None:
    t = time.time() + seconds
    os.utime(path, (t, t))


def test_find_experiments_sorted_and_skips_results(campaign):
    (campaign / "exp0" / "results" / "nested").mkdir(parents=True)
    shutil.copy(campaign / "exp0" / "experiment.toml", campaign / "exp0" / "results" / "nested" / "experiment.toml")
    found = find_experiments(campaign)
    assert [p.parent.name for p in found] == list(NAMES)
    assert all(p.is_absolute() and p.name == "experiment.toml" for p in found)


def test_process_skip_touch_force(campaign):
    calls = []
    rep = run_batch(campaign, workers=2, progress=lambda d, t: calls.append((d, t)))
    assert isinstance(rep, BatchReport)
    assert [r.name for r in rep.rows] == list(NAMES)
    assert [r.status for r in rep.rows] == ["done"] * 4, rep.table()
    assert rep.exit_code == 0
    assert calls[0] == (0, 4) and calls[-1] == (4, 4) and len(calls) == 5
    for n in NAMES:
        assert sorted(p.name for p in (campaign / n / "results").iterdir()) == sorted(OUTPUT_FILES)
    assert all(r.seconds > 0 for r in rep.rows)
    from rerun.chunk import RrdReader  # test-only read-back: the recordings written in the workers are whole

    for n in NAMES:
        assert len(RrdReader(str(campaign / n / "results" / "recording.rrd")).recordings()) == 1

    again = run_batch(campaign, workers=2)
    assert [r.status for r in again.rows] == ["skipped"] * 4
    assert all(r.text == "skipped (up to date)" for r in again.rows)
    assert "skipped (up to date)" in again.table()

    _bump(campaign / "exp1" / "experiment.toml")
    touched = run_batch(campaign, workers=2)
    assert {r.name: r.status for r in touched.rows} == {"exp0": "skipped", "exp1": "done", "exp2": "skipped",
                                                        "exp3": "skipped"}
    _bump(campaign / "exp2" / "pressure.csv", 10.0)  # a log is an input too
    assert run_batch(campaign, workers=2).row("exp2").status == "done"

    forced = run_batch(campaign, workers=2, force=True)
    assert [r.status for r in forced.rows] == ["done"] * 4


def test_broken_manifest_bad_video_and_crashing_worker(campaign):
    with open(campaign / "exp2" / "experiment.toml", "a", encoding="utf-8") as fh:
        fh.write("bogus = 1\n")
    (campaign / "exp3" / "video.mp4").write_bytes(b"this is not a video")  # InputError inside the worker
    rep = run_batch(campaign, workers=2, worker=crashing("exp1"))
    st = {r.name: r for r in rep.rows}
    assert st["exp0"].status == "done", rep.table()
    assert st["exp3"].status == "failed" and "video.mp4" in st["exp3"].reason and "\n" not in st["exp3"].reason
    assert st["exp1"].status == "failed" and st["exp1"].reason == "worker crashed (exit code 3)"
    assert st["exp2"].status == "failed"
    assert "unknown key 'bogus'" in st["exp2"].reason and "\n" not in st["exp2"].reason
    assert st["exp2"].text.startswith("failed: ")
    assert rep.exit_code != 0
    assert "failed: worker crashed (exit code 3)" in rep.table()
    assert (campaign / "exp0" / "results" / "events.json").is_file()
    assert not (campaign / "exp1" / "results").exists() and not (campaign / "exp3" / "results").exists()


def test_crash_in_a_shared_process_pool_is_attributed(campaign):
    with ProcessPoolExecutor(2) as ex:
        rep = run_batch(campaign, executor=ex, worker=crashing("exp0"))
    st = {r.name: r for r in rep.rows}
    assert st["exp0"].reason == "worker crashed (exit code 3)", rep.table()
    assert [st[n].status for n in NAMES[1:]] == ["done"] * 3


def test_out_folder(campaign, tmp_path):
    out = tmp_path / "out"
    rep = run_batch(campaign, out=out, workers=2)
    assert rep.exit_code == 0
    for n in NAMES:
        assert sorted(p.name for p in (out / n).iterdir()) == sorted(OUTPUT_FILES)
        assert not (campaign / n / "results").exists()
    assert [r.out_dir for r in rep.rows] == [out / n for n in NAMES]
    assert [r.status for r in run_batch(campaign, out=out).rows] == ["skipped"] * 4


def test_dask_executor(campaign):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as cl:
        with distributed.Client(cl) as client:
            rep = run_batch(campaign, executor=client)
            assert [r.status for r in rep.rows] == ["done"] * 4, rep.table()
        rep = run_batch(campaign, scheduler=cl.scheduler_address, force=True)
        assert [r.status for r in rep.rows] == ["done"] * 4, rep.table()
