"""`rotrack process` on generated experiments whose truth is known."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.cli import main
from rotrack.analysis.pipeline import EVENTS_KEYS, process_experiment
from rotrack.analysis.simulate import ExperimentSpec, simulate_experiment
from rotrack.tracker import artificial as A

SCENE = A.SceneSpec(width=640, height=480, object_radius_px=110.0, marker_offsets_px=(0.0, 48.0, 88.0),
                    marker_radius_px=6.0)
BASE = ExperimentSpec(scene=SCENE, pressures_bar=(0.40, 0.52, 0.56, 0.60, 0.64), plateau_s=2.5,
                      video_start_s=1.37, seed=3)


@pytest.fixture(scope="module")
def slip_experiment(tmp_path_factory):
    d = tmp_path_factory.mktemp("exp_slip")
    truth = simulate_experiment(d, BASE)
    res = process_experiment(d)
    return d, truth, res


def test_onset_flipout_and_rest_angles_match_truth(slip_experiment):
    d, truth, res = slip_experiment
    ev = res.events
    assert truth.onset_frame is not None and truth.flipout_frame is not None
    assert abs(ev["onset"]["frame"] - truth.onset_frame) <= 1
    assert abs(ev["flipout"]["frame"] - truth.flipout_frame) <= 1
    assert ev["flipout"]["theta_deg"] == pytest.approx(truth.flipout_theta_deg, abs=1.0)
    settled = [p for p in truth.plateaus if p["in_video"]]
    measured = {round(r["pressure_bar"], 2): r for r in ev["rest_angles"]}
    assert len(measured) >= 3
    for p in settled:
        r = measured[round(p["pressure_bar"], 2)]
        assert r["theta_deg"] == pytest.approx(p["theta_settled_deg"], abs=0.3)
    # times: video time from frame 0, log time = video_start + time
    assert ev["flipout"]["log_time_s"] == pytest.approx(BASE.video_start_s + ev["flipout"]["time_s"], abs=1e-6)


def test_outputs_written_and_formats(slip_experiment):
    d, truth, res = slip_experiment
    out = d / "results"
    assert sorted(p.name for p in out.iterdir()) == ["events.json", "recording.rrd", "run.json", "synced.csv", "theta.csv"]
    events = json.loads((out / "events.json").read_text())
    assert tuple(events) == EVENTS_KEYS
    for key in ("frame", "time_s", "log_time_s", "theta_deg", "pressure_bar", "preload_N"):
        assert key in events["onset"] and key in events["flipout"]
    for r in events["rest_angles"]:
        for key in ("pressure_bar", "preload_N", "theta_deg", "theta_spread_deg", "start_s", "end_s"):
            assert key in r
    synced = pd.read_csv(out / "synced.csv")
    assert list(synced.columns[:7]) == ["frame", "time_s", "log_time_s", "theta_deg", "status", "pressure_bar", "preload_N"]
    assert {"fx_N", "fy_N", "fz_N", "tx_Nm", "ty_Nm", "tz_Nm"} <= set(synced.columns)
    assert len(synced) == truth.n_frames
    # model comparison: the predicted slip angle at the flip-out preload is near the measured angle
    c = events["comparison"]
    assert c["onset_preload"]["predicted"] == pytest.approx(0.16 * 30.0)
    assert c["flipout_angle"]["predicted"] == pytest.approx(c["flipout_angle"]["measured"], abs=1.5)


def test_recording_has_the_timeline_entities(slip_experiment):
    import rerun as rr  # noqa: F401  (test-only read-back)
    from rerun.chunk import RrdReader

    d, truth, res = slip_experiment
    reader = RrdReader(str(d / "results" / "recording.rrd"))
    paths = set()
    for ch in reader.stream():
        paths.add(str(ch.entity_path))
    for entity in ("/camera/video", "/camera/markers", "/plots/theta", "/plots/pressure",
                   "/plots/ft", "/events", "/phase"):
        assert entity in paths, sorted(paths)


def test_no_onset_no_slip_gives_null_events(tmp_path):
    spec = replace(BASE, pressures_bar=(0.30, 0.36, 0.42), plateau_s=2.0)
    truth = simulate_experiment(tmp_path, spec)
    assert truth.onset_frame is None and truth.flipout_frame is None
    res = process_experiment(tmp_path, recording=False)
    assert res.events["onset"] is None
    assert res.events["flipout"] is None
    assert len(res.events["rest_angles"]) >= 2


def test_rotation_without_slip_has_onset_but_no_flipout(tmp_path):
    spec = replace(BASE, mu=1.5, pressures_bar=(0.40, 0.52, 0.58), plateau_s=2.5)
    truth = simulate_experiment(tmp_path, spec)
    assert truth.onset_frame is not None and truth.flipout_frame is None
    res = process_experiment(tmp_path, recording=False)
    assert abs(res.events["onset"]["frame"] - truth.onset_frame) <= 1
    assert res.events["flipout"] is None


@pytest.mark.parametrize(
    "edit,message",
    [
        (lambda t: t.replace("radius_mm =", "radius ="), "unknown key 'radius' in [object]; did you mean 'radius_mm'?"),
        (lambda t: t.replace('video = "video.mp4"', 'video = "missing.mp4"'), "missing.mp4"),
        (lambda t: t.replace('value = "pressure_bar"', 'value = "p_bar"'), "p_bar"),
    ],
)
def test_bad_manifest_one_line_and_nothing_written(tmp_path, capsys, edit, message):
    d = tmp_path / "exp"
    simulate_experiment(d, replace(BASE, pressures_bar=(0.3, 0.4), plateau_s=1.0))
    m = d / "experiment.toml"
    m.write_text(edit(m.read_text()))
    before = {p.name: p.stat().st_mtime_ns for p in d.iterdir()}
    code = main(["process", str(d)])
    err = capsys.readouterr().err
    assert code == 2 and message in err and err.count("\n") == 1
    assert not (d / "results").exists()
    assert {p.name: p.stat().st_mtime_ns for p in d.iterdir()} == before  # inputs untouched


def test_metadata_sync_from_creation_time_and_iso_logs(tmp_path):
    import datetime as dt

    epoch = dt.datetime(2026, 3, 4, 10, 15, 0, 630000, tzinfo=dt.timezone.utc)  # + 1.37 s = a whole second
    spec = replace(BASE, pressures_bar=(0.40, 0.52, 0.56), plateau_s=2.0, log_epoch=epoch)
    truth = simulate_experiment(tmp_path, spec)
    res = process_experiment(tmp_path, recording=False)
    assert res.video_start_s == pytest.approx(epoch.timestamp() + BASE.video_start_s, abs=1e-3)
    on = res.events["onset"]
    assert abs(on["frame"] - truth.onset_frame) <= 1
    assert on["pressure_bar"] == pytest.approx(0.52, abs=0.01)


def test_auto_sync_from_force_drop(slip_experiment, tmp_path):
    d, truth, _ = slip_experiment
    exp = tmp_path / "auto"
    exp.mkdir()
    for f in ("video.mp4", "pressure.csv", "ft.csv"):
        (exp / f).write_bytes((d / f).read_bytes())
    text = (d / "experiment.toml").read_text().replace(f"video_start = {BASE.video_start_s}", 'video_start = "auto"')
    (exp / "experiment.toml").write_text(text)
    res = process_experiment(exp, recording=False)
    assert res.sync is not None and res.sync.method.startswith("force")
    assert res.video_start_s == pytest.approx(BASE.video_start_s, abs=1 / 30)
    assert abs(res.events["flipout"]["frame"] - truth.flipout_frame) <= 1


def test_auto_sync_refuses_when_undecidable(tmp_path, capsys):
    spec = replace(BASE, pressures_bar=(0.30, 0.36, 0.42), plateau_s=2.0)  # nothing turns, nothing drops
    simulate_experiment(tmp_path, spec)
    m = tmp_path / "experiment.toml"
    m.write_text(m.read_text().replace(f"video_start = {BASE.video_start_s}", 'video_start = "auto"'))
    code = main(["process", str(tmp_path), "--no-recording"])
    err = capsys.readouterr().err
    assert code == 2 and "auto sync: cannot estimate video_start" in err and "[sync] video_start" in err
    assert err.count("\n") == 1
    assert not (tmp_path / "results").exists()


def test_finger_table_replaces_constants_and_predicts_onset_pressure(slip_experiment, tmp_path):
    """A finger table saying what the generator used (f_p = 10 N/bar · P, k_y = 0.5, k_z = 0.16 N/mm)."""
    d, truth, res_const = slip_experiment
    exp = tmp_path / "table"
    exp.mkdir()
    for f in ("video.mp4", "pressure.csv"):
        (exp / f).write_bytes((d / f).read_bytes())
    rows = ["offset_mm,pressure_bar,preload_N,k_x_N_per_mm,k_y_N_per_mm,k_z_N_per_mm"]
    for off in (20.0, 40.0):
        for P in (0.2, 0.4, 0.6, 0.8):
            rows.append(f"{off},{P},{10 * P},0.3,0.5,0.16")
    (exp / "fingers.csv").write_text("\n".join(rows) + "\n")
    text = (d / "experiment.toml").read_text()
    text = text[: text.index("[force]")] + text[text.index("[sync]"):]  # no F/T log
    text = text.replace("k_n = 0.5\nk_t = 0.16\n", 'finger_table = "fingers.csv"\noffset_mm = 30.0\naxis = "x"\n')
    (exp / "experiment.toml").write_text(text)
    res = process_experiment(exp, recording=False)
    ev = res.events
    assert ev["model"]["source"] == "finger_table"
    assert ev["model"]["predicted_onset_pressure_bar"] == pytest.approx(0.48, abs=1e-6)  # 10 P = 0.16 * 30
    assert ev["comparison"]["onset_pressure"]["measured"] == pytest.approx(0.52, abs=0.01)
    synced = pd.read_csv(exp / "results" / "synced.csv")
    assert synced["preload_N"].to_numpy() == pytest.approx(10 * synced["pressure_bar"].to_numpy(), abs=2e-5)
    # same fingers as the constants: the same rest-angle predictions per plateau
    for a, b in zip(ev["comparison"]["rest_angles"], res_const.events["comparison"]["rest_angles"]):
        assert a["predicted_deg"] == pytest.approx(b["predicted_deg"], abs=0.5)
    assert abs(ev["onset"]["frame"] - truth.onset_frame) <= 1
    assert ev["flipout"] is not None and abs(ev["flipout"]["frame"] - truth.flipout_frame) <= 1


def test_manifest_seed_uses_the_template_tracker(tmp_path):
    from tests.printed_scenes import SEEDS, profile, write

    theta = profile(40)
    write(tmp_path / "video.mp4", theta)
    pts = ", ".join(f"[{x:.0f}, {y:.0f}]" for x, y in SEEDS)
    (tmp_path / "experiment.toml").write_text(f'video = "video.mp4"\n\n[markers]\nseed = [{pts}]\n')
    res = process_experiment(tmp_path, recording=False)
    synced = pd.read_csv(tmp_path / "results" / "synced.csv")
    assert (synced["status"] == "tracked").all()
    assert np.max(np.abs(synced["theta_deg"] - (theta - theta[0]))) < 0.5
    assert res.events["onset"] is not None  # the print turns past 5°
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "video.mp4").write_bytes((tmp_path / "video.mp4").read_bytes())
    (bad / "experiment.toml").write_text('video = "video.mp4"\n[markers]\nseed = [[1, 2]]\ncolour = "red"\n')
    from rotrack.errors import InputError

    with pytest.raises(InputError, match=r"\[markers\] seed .*expected seed alone"):
        process_experiment(bad)
