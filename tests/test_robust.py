"""Never lose or clobber data; every bad input gets one clear line (issue 10).

Each test is a case a lab hits, reproduced through the real CLI (``main``)
on a small generated experiment (real H.264, real CSV logs, real rerun
recordings): outputs over inputs, outputs as a set, tracebacks that must be
one line, batch failures, silent wrong results.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.cli import main
from rotrack.analysis.outputs import RUN_RECORD, OutputSet, read_run_record, verify_outputs
from rotrack.analysis.simulate import ExperimentSpec, simulate_experiment
from rotrack.errors import InputError
from rotrack.tracker import artificial as A
from tests.helpers import TINY_SCENE, TINY_SPEC

ROOT = Path(__file__).resolve().parents[1]
SCENE, TINY = TINY_SCENE, TINY_SPEC


def run(capsys, *argv) -> tuple[int, str, str]:
    """``rotrack ARGV`` in this process: (exit status, stdout, stderr)."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str) -> str:
    """The stderr of an exit-2 run: exactly one line, no traceback, no numpy warning."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err and "Warning" not in err, err
    return lines[0]


def digest(folder: Path) -> dict[str, str]:
    """sha256 of every file below ``folder`` (relative path -> hex)."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def tiny_src(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("robust") / "tiny"
    simulate_experiment(d, TINY)
    return d


@pytest.fixture
def exp(tiny_src, tmp_path) -> Path:
    """A fresh copy of the tiny experiment (no outputs)."""
    d = tmp_path / "exp"
    shutil.copytree(tiny_src, d)
    return d


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text(encoding="utf-8")
    assert old in text, (old, path)
    path.write_text(text.replace(old, new, 1), encoding="utf-8")


def ft_log_called_synced_csv(e: Path) -> None:
    """Rename the F/T log to an output's name (as a lab might have called it)."""
    (e / "ft.csv").rename(e / "synced.csv")
    edit(e / "experiment.toml", '"ft.csv"', '"synced.csv"')


@pytest.fixture
def no_decoding(monkeypatch):
    """Make any decoding fail the test: checks that must come before the video is read."""
    import rotrack.tracker.markers as markers

    def refuse(*a, **k):
        raise AssertionError("the video was decoded before the bad option was refused")

    monkeypatch.setattr(markers, "track_markers", refuse)


# --------------------------------------------------------------------------
# outputs over inputs
# --------------------------------------------------------------------------


def test_process_out_onto_a_log_called_synced_csv_is_refused(exp, capsys):
    ft_log_called_synced_csv(exp)
    before = digest(exp)
    code, _, err = run(capsys, "process", exp, "--out", exp, "-q")
    assert code == 2
    line = one_error_line(err)
    assert "synced.csv would overwrite the input" in line and str(exp / "synced.csv") in line
    assert digest(exp) == before  # nothing written, the log untouched


def test_manifest_called_events_json_is_not_overwritten(exp, capsys):
    (exp / "experiment.toml").rename(exp / "events.json")
    before = digest(exp)
    code, _, err = run(capsys, "process", exp / "events.json", "--out", exp, "-q")
    assert code == 2 and "events.json would overwrite the input" in one_error_line(err)
    assert digest(exp) == before


def test_output_symlinked_to_an_input_is_refused(exp, tmp_path, capsys, no_decoding):
    out = tmp_path / "out"
    out.mkdir()
    (out / "theta.csv").symlink_to(exp / "video.mp4")
    before = digest(exp)
    code, _, err = run(capsys, "track", exp / "video.mp4", "--out", out, "-q")
    assert code == 2 and "theta.csv would overwrite the input" in one_error_line(err)
    assert digest(exp) == before


def test_input_folder_with_a_foreign_file_of_an_output_name_is_refused(exp, capsys):
    (exp / "theta.csv").write_text("my hand-made table\n")  # not an input, but the user's data
    code, _, err = run(capsys, "process", exp, "--out", exp, "-q")
    assert code == 2 and "no run.json of rotrack lists" in one_error_line(err)
    assert (exp / "theta.csv").read_text() == "my hand-made table\n"
    (exp / "theta.csv").unlink()
    # into its own folder, twice: the second run replaces what the first wrote (run.json lists it)
    assert run(capsys, "process", exp, "--out", exp, "-q")[0] == 0
    first = read_run_record(exp)
    assert run(capsys, "process", exp, "--out", exp, "-q")[0] == 0
    assert read_run_record(exp).names == first.names and verify_outputs(exp, hashes=True) is not None


def test_batch_out_root_onto_the_experiment_folders_is_refused(exp, tmp_path, capsys):
    root = tmp_path / "campaign"
    root.mkdir()
    e = root / "tiny"
    shutil.move(str(exp), e)
    ft_log_called_synced_csv(e)
    before = digest(root)
    code, _, err = run(capsys, "batch", root, "--out", root, "-q")
    assert code == 2
    line = one_error_line(err)
    assert "experiment tiny" in line and "synced.csv would overwrite the input" in line
    assert digest(root) == before and sorted(os.listdir(root)) == ["tiny"]  # nothing ran, no campaign folder


def test_calibration_outputs_onto_their_inputs_are_refused(exp, tmp_path, capsys):
    pts = tmp_path / "known.csv"
    pts.write_text("image_x_px,image_y_px,plane_x_mm,plane_y_mm\n100,100,0,0\n500,110,40,0\n510,400,40,30\n"
                   "90,390,0,30\n")
    before = pts.read_bytes()
    code, _, err = run(capsys, "calibrate", "plane", "--points", pts, "--out", pts)
    assert code == 2 and "known.csv would overwrite the input" in one_error_line(err)
    assert pts.read_bytes() == before
    theta = tmp_path / "theta.csv"
    theta.write_text("frame,time_s,theta_deg,status\n0,0.0,0.0,tracked\n")
    (tmp_path / "t.txt").symlink_to(theta)
    code, _, err = run(capsys, "export-trk", theta, "--video", exp / "video.mp4", "--out", tmp_path / "t")
    assert code == 2 and "would overwrite the input" in one_error_line(err)
    assert not (tmp_path / "t.trk").exists()


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["calibrate", "colour", "{e}/video.mp4", "--at", "10,10", "--out", "{e}/video.mp4"],
         "video.mp4 would overwrite the input"),
        (["calibrate", "camera", "{e}/video.mp4", "--board", "9x6", "--square-mm", "25", "--out", "{e}/video.mp4"],
         "video.mp4 would overwrite the input"),
        (["track", "{e}/video.mp4", "--out", "{e}", "-q"], "a file theta.csv that no run.json of rotrack lists"),
    ],
    ids=["calibrate-colour", "calibrate-camera", "track-into-the-video-folder"],
)
def test_other_commands_never_write_over_their_inputs(argv, expected, exp, capsys):
    (exp / "theta.csv").write_text("frame,time_s,theta_deg,status\n")  # a table of the user's in the input folder
    before = digest(exp)
    code, _, err = run(capsys, *[a.format(e=exp) for a in argv])
    assert code == 2 and expected in one_error_line(err)
    assert digest(exp) == before


def test_simulate_into_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    code, _, err = run(capsys, "simulate", f)
    assert code == 2 and "DIR " in one_error_line(err) and "is a file, expected a folder" in err
    assert f.read_text() == "x"


# --------------------------------------------------------------------------
# outputs as a set
# --------------------------------------------------------------------------


def test_run_json_records_files_inputs_version_and_parameters(exp, capsys):
    from rotrack import __version__

    assert run(capsys, "process", exp, "-q")[0] == 0
    res = exp / "results"
    rec = json.loads((res / RUN_RECORD).read_text())
    assert rec["rotrack_version"] == __version__ and rec["command"] == "process" and rec["status"] == "complete"
    assert sorted(o["name"] for o in rec["outputs"]) == ["events.json", "experiment.pdf", "experiment.png",
                                                         "recording.rrd", "synced.csv", "theta.csv", "track.json"]
    for o in rec["outputs"]:
        data = (res / o["name"]).read_bytes()
        assert o["size"] == len(data) and o["sha256"] == hashlib.sha256(data).hexdigest()
    ins = {Path(i["path"]).name: i for i in rec["inputs"]}
    assert set(ins) == {"experiment.toml", "video.mp4", "pressure.csv", "ft.csv"}
    assert ins["ft.csv"]["sha256"] == hashlib.sha256((exp / "ft.csv").read_bytes()).hexdigest()
    assert rec["parameters"]["manifest"]["object"]["radius_mm"] == 30.0 and rec["parameters"]["recording"] is True
    assert sorted(os.listdir(res)) == ["events.json", "experiment.pdf", "experiment.png", "recording.rrd", RUN_RECORD,
                                       "synced.csv", "theta.csv", "track.json"]


def test_no_recording_removes_the_old_recording(exp, capsys):
    assert run(capsys, "process", exp, "-q")[0] == 0
    assert (exp / "results" / "recording.rrd").is_file()
    assert run(capsys, "process", exp, "--no-recording", "-q")[0] == 0
    assert not (exp / "results" / "recording.rrd").exists()
    rec = verify_outputs(exp / "results", hashes=True)
    assert rec is not None and "recording.rrd" not in rec.names and rec.parameters["recording"] is False


def test_a_failed_run_leaves_the_old_set_as_it_was(exp, capsys, monkeypatch):
    assert run(capsys, "process", exp, "-q")[0] == 0
    before = digest(exp / "results")
    import rotrack.analysis.pipeline as pipeline

    def boom(*a, **k):
        raise KeyboardInterrupt  # Ctrl-C (or SIGTERM, which the CLI turns into it) while the outputs are written

    monkeypatch.setattr(pipeline, "write_events_json", boom)
    code, _, err = run(capsys, "process", exp, "-q")
    assert code == 130 and "no partial output" in err
    assert digest(exp / "results") == before and verify_outputs(exp / "results", hashes=True) is not None


def test_a_killed_run_leaves_no_mixed_set_and_the_next_run_cleans_up(exp):
    """SIGKILL (no cleanup at all) in the middle of a real run, then a second run."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "rotrack", "process", str(exp), "-q"]
    assert subprocess.run(cmd, env=env, capture_output=True, cwd=ROOT).returncode == 0
    res = exp / "results"
    before = digest(res)
    # a second run, killed as soon as it has begun writing into its staging folder
    proc = subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and not any(p.name.startswith(".rotrack-staging-") for p in res.iterdir()):
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    # whatever moment it died at, the folder holds the old complete set (or, in the ms of the commit, no run.json)
    rec = verify_outputs(res, hashes=True)
    if rec is not None:
        assert {n: before[n] for n in rec.names} == {n: digest(res)[n] for n in rec.names}
    # stale .part files and staging folders are removed by the next run
    (res / ".theta.csv.abc123.part").write_text("half")
    assert subprocess.run(cmd, env=env, capture_output=True, cwd=ROOT).returncode == 0
    assert sorted(os.listdir(res)) == ["events.json", "experiment.pdf", "experiment.png", "recording.rrd", RUN_RECORD,
                                       "synced.csv", "theta.csv", "track.json"]
    assert verify_outputs(res, hashes=True) is not None


def test_a_second_run_into_the_same_folder_is_refused(exp, capsys, no_decoding):
    out = exp / "results"
    with OutputSet(out, names=("theta.csv",), command="test") as held:  # a first run, still writing
        code, _, err = run(capsys, "process", exp, "-q")
        assert code == 2
        assert "another rotrack run is writing there" in one_error_line(err) and f"pid {os.getpid()}" in err
        assert held.dir.is_dir()
    assert not (out / ".run.json.lock").exists()


def test_verify_outputs_notices_a_changed_file(exp, capsys):
    assert run(capsys, "process", exp, "-q")[0] == 0
    with open(exp / "results" / "theta.csv", "a") as fh:
        fh.write("999,1,1,tracked\n")
    assert verify_outputs(exp / "results") is None


# --------------------------------------------------------------------------
# tracebacks that must be one line, exit 2
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, expected",
    [
        (["--dots", "0"], "--dots = 0 is invalid: expected an integer >= 2"),
        (["--dots", "1"], "--dots = 1 is invalid: expected an integer >= 2"),
        (["--dots", "-3"], "--dots = -3 is invalid: expected an integer >= 2"),
        (["--max-gap", "-1"], "--max-gap = -1 is invalid: expected an integer >= 0"),
        (["--roi", "inf,0,10,10"], "argument --roi: got 'inf,0,10,10', expected X,Y,W,H"),
        (["--roi", "nan,0,10,10"], "argument --roi: got 'nan,0,10,10'"),
        (["--seed", ""], "--seed: got '', expected X,Y"),
        (["--seed", "10,10", "--dots", "3"], "the template tracker uses no --dots"),
        (["--colour", "purple"], "--colour: unknown preset 'purple'"),
    ],
)
def test_track_options_one_line_before_decoding(args, expected, exp, tmp_path, capsys, no_decoding):
    code, _, err = run(capsys, "track", exp / "video.mp4", "--out", tmp_path / "o", "-q", *args)
    assert code == 2 and expected in one_error_line(err)
    assert not (tmp_path / "o").exists()


def _too_long(tmp_path: Path) -> Path:
    return tmp_path / ("a" * 300)


@pytest.mark.parametrize(
    "make_out, expected",
    [
        (lambda t: (t / "afile").write_text("x") and t / "afile", "is a file, expected a folder"),
        (lambda t: (t / "afile").write_text("x") and t / "afile" / "sub", "is a file, not a folder"),
        (_too_long, "is 300 bytes long; the file system allows at most"),
        (lambda t: Path("/proc/rotrack-test/out"), "cannot create the folder"),  # a root that cannot be made
        (lambda t: Path("/sys/rotrack-test"), "cannot create the folder"),  # unwritable (even for root)
    ],
    ids=["file", "below-a-file", "name-too-long", "missing-root", "unwritable"],
)
def test_bad_out_is_one_line_before_decoding(make_out, expected, exp, tmp_path, capsys, no_decoding):
    out = make_out(tmp_path)
    if str(out).startswith(("/proc", "/sys")) and not sys.platform.startswith("linux"):
        pytest.skip("needs Linux's /proc and /sys")
    code, _, err = run(capsys, "track", exp / "video.mp4", "--out", out, "-q")
    line = one_error_line(err)
    assert code == 2 and line.startswith("rotrack: error: --out ") and expected in line
    code, _, err = run(capsys, "process", exp, "--out", out, "-q")
    assert code == 2 and expected in one_error_line(err)
    assert not (exp / "results").exists()


def test_simulate_negative_seed(tmp_path, capsys):
    code, _, err = run(capsys, "simulate", tmp_path / "s", "--seed", "-1")
    assert code == 2 and "--seed = -1 is invalid: expected an integer >= 0" in one_error_line(err)
    assert not (tmp_path / "s").exists()


def test_export_trk_on_a_missing_or_binary_file(exp, tmp_path, capsys):
    code, _, err = run(capsys, "export-trk", tmp_path / "nope.csv", "--video", exp / "video.mp4",
                       "--out", tmp_path / "x")
    assert code == 2 and "nope.csv: no such file" in one_error_line(err)
    code, _, err = run(capsys, "export-trk", exp / "video.mp4", "--video", exp / "video.mp4", "--out", tmp_path / "x")
    assert code == 2 and "binary file, expected a theta table" in one_error_line(err)
    assert sorted(os.listdir(tmp_path)) == ["exp"]


def test_manifest_dots_1_names_the_key(exp, capsys):
    edit(exp / "experiment.toml", "[markers]\n", "[markers]\ndots = 1\n")
    code, _, err = run(capsys, "process", exp, "-q")
    line = one_error_line(err)
    assert code == 2 and "experiment.toml: [markers] dots = 1 is invalid: expected an integer >= 2" in line


def test_parameter_classes_refuse_wrong_types_at_construction():
    from rotrack.tracker.template import TemplateParams
    from rotrack.tracker.track import TrackParams

    with pytest.raises(InputError, match=r"^colour = 'red' is invalid: expected a ColourSpec"):
        TrackParams(colour="red")
    with pytest.raises(InputError, match=r"^n_dots = '3' is invalid"):
        TrackParams(n_dots="3")
    with pytest.raises(InputError, match=r"^roi = \(1, 2\) is invalid"):
        TrackParams(roi=(1, 2))
    with pytest.raises(InputError, match=r"^max_gap_frames = 1.5 is invalid: expected an integer"):
        TrackParams(max_gap_frames=1.5)
    with pytest.raises(InputError, match=r"^template_px = '48' is invalid"):
        TemplateParams(template_px="48")
    with pytest.raises(InputError, match=r"^point_map = 3 is invalid"):
        TemplateParams(point_map=3)
    assert TrackParams(n_dots=np.int64(3)).n_dots == 3


@pytest.mark.parametrize("where", ["pressure", "ft"])
def test_a_stray_quote_in_a_log_cell(exp, capsys, where):
    f = exp / f"{where}.csv"
    lines = f.read_text().split("\n")
    k = 6
    sep = ";" if where == "pressure" else ","
    lines[k] = lines[k].replace(sep, sep + '"', 1)
    f.write_text("\n".join(lines))
    code, _, err = run(capsys, "process", exp, "-q")
    line = one_error_line(err)
    assert code == 2 and f"{where}.csv: line {k + 1}: a '\"' opens a quoted field" in line
    assert not (exp / "results").exists()


def test_calibrate_plane_from_points_prints_no_tilt(tmp_path, capsys):
    pts = tmp_path / "known.csv"
    pts.write_text("image_x_px,image_y_px,plane_x_mm,plane_y_mm\n100,100,0,0\n500,110,40,0\n510,400,40,30\n"
                   "90,390,0,30\n")
    (tmp_path / ".plane.k1ll3d.part.json").write_text("{")  # what a killed earlier run left
    code, out, err = run(capsys, "calibrate", "plane", "--points", pts, "--out", tmp_path / "plane.json")
    assert code == 0, err
    assert "tilt n/a" in out and (tmp_path / "plane.json").is_file()
    assert sorted(os.listdir(tmp_path)) == ["known.csv", "plane.json", "plane.run.json"]
    assert read_run_record(tmp_path / "plane.run.json").command == "calibrate plane"
    pts.write_text('image_x_px,image_y_px,plane_x_mm,plane_y_mm\n100,100,0,0\n500,"110,40,0\n')
    code, _, err = run(capsys, "calibrate", "plane", "--points", pts, "--out", tmp_path / "p2.json")
    assert code == 2 and "known.csv: line 3: a '\"' opens a quoted field" in one_error_line(err)


def test_calibrate_stiffness_into_a_missing_folder(tmp_path, capsys):
    from rotrack.analysis.calibspec import write_calibration_spec
    from rotrack.calibration.simlogs import simulate_stiffness_logs

    logs = simulate_stiffness_logs(tmp_path)
    spec = write_calibration_spec(tmp_path / "calibration.toml", ft=logs.ft, tcp=logs.tcp, pressure=logs.pressure)
    before = digest(tmp_path)
    code, out, err = run(capsys, "calibrate", "stiffness", spec, "--out", tmp_path / "new" / "dir" / "fingers.csv")
    assert code == 0, err
    assert sorted(os.listdir(tmp_path / "new" / "dir")) == ["fingers.csv", "fingers.png", "fingers.run.json"]
    assert {k: v for k, v in digest(tmp_path).items() if not k.startswith("new")} == before
    # the F/T log as --out: refused before the stiffness is measured
    code, _, err = run(capsys, "calibrate", "stiffness", spec, "--out", logs.ft.path)
    assert code == 2 and "would overwrite the input" in one_error_line(err)


def test_os_error_at_the_top_is_one_line_with_the_path(exp, tmp_path, capsys, monkeypatch):
    import errno

    import rotrack.analysis.track_run as track_run

    def full_disk(df, path):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(track_run, "write_theta_table", full_disk)  # where `rotrack track` writes its table
    code, _, err = run(capsys, "track", exp / "video.mp4", "--out", tmp_path / "o", "-q")
    line = one_error_line(err)
    assert code == 2 and "theta.csv: No space left on device" in line
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------
# batch
# --------------------------------------------------------------------------


@pytest.fixture
def campaign(tiny_src, tmp_path) -> Path:
    root = tmp_path / "campaign"
    for n in ("a", "b"):
        shutil.copytree(tiny_src, root / n)
        edit(root / n / "experiment.toml", 'name = "tiny"', f'name = "{n}"')
    return root


def test_batch_results_path_is_a_file_fails_that_experiment_only(campaign, capsys):
    (campaign / "a" / "results").write_text("not a folder")
    code, out, err = run(capsys, "batch", campaign, "-q", "--workers", "2")
    assert code == 1
    assert "a           failed: output folder" in out and "results: is a file, expected a folder" in out
    assert "b           done" in out
    assert verify_outputs(campaign / "b" / "results") is not None
    assert (campaign / "campaign" / "summary.csv").is_file()


def test_batch_out_file_and_empty_root_exit_2_before_anything(campaign, tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    before = digest(campaign)
    code, _, err = run(capsys, "batch", campaign, "--out", f, "-q")
    assert code == 2 and "--out " in one_error_line(err) and "is a file, expected a folder" in err
    code, _, err = run(capsys, "batch", campaign, "--campaign-out", f, "-q")
    assert code == 2 and "--campaign-out " in one_error_line(err)
    assert digest(campaign) == before and sorted(os.listdir(campaign)) == ["a", "b"]
    empty = tmp_path / "empty"
    empty.mkdir()
    code, _, err = run(capsys, "batch", empty, "-q")
    assert code == 2 and "no experiment.toml under this folder" in one_error_line(err)
    assert os.listdir(empty) == []
    code, _, err = run(capsys, "batch", tmp_path / "typo", "-q")
    assert code == 2 and "typo: no such folder" in one_error_line(err)


def test_batch_of_one_manifest_prints_a_campaign_path_that_exists(campaign, capsys):
    code, out, err = run(capsys, "batch", campaign / "a" / "experiment.toml", "-q")
    assert code == 0, err
    line = next(ln for ln in out.splitlines() if ln.startswith("campaign summary:"))
    path = Path(line.split(" in ", 1)[1].split(";")[0])
    assert path == campaign / "a" / "campaign" / "summary.csv" and path.is_file()


def test_a_rerun_keeps_the_truncation_warning_on_the_skipped_row(campaign, capsys):
    v = campaign / "a" / "video.mp4"
    data = v.read_bytes()
    v.write_bytes(data[: int(len(data) * 0.8)])
    code, out, _ = run(capsys, "batch", campaign, "-q")
    assert code == 0 and "done (warning: " in out and "decoding stopped after frame" in out
    rec = read_run_record(campaign / "a" / "results")
    assert rec.status == "truncated" and "decoding stopped after frame" in rec.warnings[0]
    code, out, _ = run(capsys, "batch", campaign, "-q")
    row = next(ln for ln in out.splitlines() if ln.startswith("a "))
    assert "skipped (up to date; warning: " in row and "decoding stopped after frame" in row
    assert "b           skipped (up to date)" in out


def test_campaign_recommendation_is_written_by_run_campaign(campaign, tmp_path):
    from rotrack.analysis.campaign import run_campaign

    fingers = tmp_path / "fingers.csv"
    rows = []
    for off in (0.0, 5.0):
        for p in (0.3, 0.4, 0.5, 0.6, 0.7):
            rows.append({"offset_mm": off, "pressure_bar": p, "preload_N": 10 * p, "k_x_N_per_mm": 0.2 + 0.1 * p,
                         "k_y_N_per_mm": 0.5, "k_z_N_per_mm": 0.2 + 0.1 * p})
    pd.DataFrame(rows).to_csv(fingers, index=False)
    m = campaign / "a" / "experiment.toml"
    text = m.read_text()
    i = text.index("[model]")
    m.write_text(text[:i] + f'[model]\nfinger_table = "{fingers}"\noffset_mm = 0.0\naxis = "x"\nmu = 0.6\n')
    report, _ = run_campaign(campaign, workers=2)
    rec = read_run_record(campaign / "campaign")
    assert "recommendation.txt" in rec.names
    text = (campaign / "campaign" / "recommendation.txt").read_text()
    assert text.startswith("grip recommendation for a:")


# --------------------------------------------------------------------------
# silent wrong results
# --------------------------------------------------------------------------


def test_log_times_in_ms_without_time_scale_are_warned_about(tmp_path, capsys):
    d = tmp_path / "ms"
    simulate_experiment(d, replace(TINY, video_start_s=1.0, pressures_bar=(0.40, 0.52, 0.64), plateau_s=1.5))
    ft = pd.read_csv(d / "ft.csv")
    ft["time"] = ft["time"] * 1000.0
    ft.to_csv(d / "ft.csv", index=False, float_format="%.5f")
    code, _, err = run(capsys, "process", d, "-q")
    assert code == 0
    assert "ft.csv: only 1 sample(s) within the video's" in err and "set time_scale = 0.001" in err
    assert "time_scale = 0.001" in read_run_record(d / "results").warnings[0]
    edit(d / "experiment.toml", 'normal = "fy"', 'normal = "fy"\ntime_scale = 0.001')
    code, _, err = run(capsys, "process", d, "-q")
    assert code == 0 and err == "" and read_run_record(d / "results").warnings == ()


def test_a_log_covering_too_few_frames_is_warned_about(exp, capsys):
    ft = pd.read_csv(exp / "ft.csv")
    ft[ft["time"] < 0.9].to_csv(exp / "ft.csv", index=False, float_format="%.5f")
    code, _, err = run(capsys, "process", exp, "-q")
    assert code == 0
    assert "gives values to only 43 % of the video's frames (13 of 30" in err
    assert len(read_run_record(exp / "results").warnings) == 1


@pytest.mark.parametrize(
    "file, old, new, expected",
    [
        ("experiment.toml", "radius_mm = 30.0", "radius_mm = 1e308",
         "[object] radius_mm = 1e+308 is invalid: expected a finite number > 0 and <= 10000 (mm)"),
        ("experiment.toml", "k_t = 0.16", "k_t = inf", "[model] k_t = inf is invalid"),
        ("experiment.toml", "mu = 0.6", "mu = nan", "[model] mu = nan is invalid"),
        ("ft.csv", None, "1e300", "column 'Fy [N]': '1e300' is outside the plausible range -100000 to 100000 N"),
        ("pressure.csv", None, "-5", "column 'pressure_bar': '-5' is outside the plausible range -1 to 1000 bar"),
    ],
)
def test_extreme_values_are_one_line_without_numpy_warnings(file, old, new, expected, exp, capsys):
    f = exp / file
    if old is not None:
        edit(f, old, new)
    else:
        lines = f.read_text().split("\n")
        sep = ";" if file == "pressure.csv" else ","
        cells = lines[8].split(sep)
        cells[-1 if file == "pressure.csv" else 2] = new
        lines[8] = sep.join(cells)
        f.write_text("\n".join(lines))
    code, _, err = run(capsys, "process", exp, "-q")
    assert code == 2 and expected in one_error_line(err)


def test_messages_are_one_line_without_python_reprs(exp, capsys):
    edit(exp / "experiment.toml", 'colour = "red"', 'colour = "re\\r\\nd"')
    code, _, err = run(capsys, "process", exp, "-q")
    line = one_error_line(err)
    assert code == 2 and '"re\\r\\nd"' in line
    edit(exp / "experiment.toml", 'colour = "re\\r\\nd"', 'colour = "red"')
    edit(exp / "experiment.toml", "video_start = 0.5", "video_start = 1979-05-27")
    code, _, err = run(capsys, "process", exp, "-q")
    line = one_error_line(err)
    assert code == 2 and "video_start = 1979-05-27:" in line and "datetime" not in line
    code, _, err = run(capsys, "model", "--k-n", "0.5", "--k-t", "0.16", "--mu", "0.6", "--radius-mm", "inf")
    line = one_error_line(err)
    assert code == 2 and "--radius-mm = inf is invalid" in line and "np.float64" not in line
    code, _, err = run(capsys, "model", "--k-n", "0.5", "--k-t", "0.16", "--mu", "0.6", "--radius-mm", "1e308")
    assert code == 2 and "--radius-mm = 1e+308 is invalid" in one_error_line(err)


def test_usage_errors_are_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        main(["track", "--dots", "x"])
    _, err = capsys.readouterr()
    assert e.value.code == 2 and one_error_line(err).startswith("rotrack track: error: ")
