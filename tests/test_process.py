"""`rotrack process` on generated experiments whose truth is known."""

from __future__ import annotations

import dataclasses

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.cli import main
from rotrack.analysis.manifest import load_experiment
from rotrack.errors import InputError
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
    assert abs(ev.onset.frame - truth.onset_frame) <= 1
    assert abs(ev.flipout.frame - truth.flipout_frame) <= 1
    assert ev.flipout.theta_deg == pytest.approx(truth.flipout_theta_deg, abs=1.0)
    settled = [p for p in truth.plateaus if p["in_video"]]
    measured = {round(r.pressure_bar, 2): r for r in ev.rest_angles}
    assert len(measured) >= 3
    for p in settled:
        r = measured[round(p["pressure_bar"], 2)]
        assert r.theta_deg == pytest.approx(p["theta_settled_deg"], abs=0.3)
    # times: video time from frame 0, log time = video_start + time
    assert ev.flipout.log_time_s == pytest.approx(BASE.video_start_s + ev.flipout.time_s, abs=1e-6)


def test_outputs_written_and_formats(slip_experiment):
    d, truth, res = slip_experiment
    out = d / "results"
    assert sorted(p.name for p in out.iterdir()) == ["events.json", "experiment.pdf", "experiment.png",
                                                      "recording.rrd", "run.json", "synced.csv", "theta.csv", "track.json"]
    assert (out / "experiment.pdf").read_bytes()[:5] == b"%PDF-"
    events = json.loads((out / "events.json").read_text())
    assert tuple(events) == EVENTS_KEYS
    # one name, one quantity: the sensor's normal force and the preload at θ = 0 (with its source) on every event
    for key in ("frame", "time_s", "log_time_s", "theta_deg", "pressure_bar", "normal_N", "preload_N", "preload_source"):
        assert key in events["onset"] and key in events["flipout"]
    for key in ("slip_time_s", "slip_log_time_s", "theta_at_slip_deg", "slip_time_from"):
        assert key in events["flipout"]
    assert events["flipout"]["slip_time_from"] == "ft_log" and events["onset"]["preload_source"] == "ft_log+model_kn"
    for r in events["rest_angles"]:
        for key in ("pressure_bar", "normal_N", "preload_N", "preload_source", "theta_deg", "theta_spread_deg",
                    "start_s", "end_s"):
            assert key in r
        # f_p = f_n + k_n r (1 - cos θ): the preload is above the reading while turned
        assert r["preload_N"] > r["normal_N"] or abs(r["theta_deg"]) < 1
    synced = pd.read_csv(out / "synced.csv")
    assert list(synced.columns[:7]) == ["frame", "time_s", "log_time_s", "theta_deg", "status", "pressure_bar", "normal_N"]
    assert "preload_N" not in synced.columns  # the sensor reads f_n, not f_p
    assert {"fx_N", "fy_N", "fz_N", "tx_Nm", "ty_Nm", "tz_Nm"} <= set(synced.columns)
    assert len(synced) == truth.n_frames
    # model comparison: the predicted slip angle at the flip-out preload is near the measured angle
    c = events["comparison"]
    assert c["preload_source"] == "ft_log+model_kn" and c["flipout_angle"]["preload_source"] == "ft_log+model_kn"
    assert c["onset_preload"]["predicted"] == pytest.approx(0.16 * 30.0)
    assert c["flipout_angle"]["predicted"] == pytest.approx(c["flipout_angle"]["measured"], abs=1.5)
    # the flip-out preload: the generator's f_p at the slip (10 N/bar x 0.64 bar) vs f_p^s
    assert c["flipout_preload"]["measured"] == pytest.approx(truth.flipout_preload_N, abs=0.3)
    assert c["flipout_preload"]["predicted"] == pytest.approx(6.254, abs=0.01)
    # the typed result carries the tables and reads back the same
    from rotrack.analysis.results import read_events_json

    assert read_events_json(out / "events.json") == res.events
    assert len(res.theta) == len(res.synced) == truth.n_frames and res.ft_log is not None


#: A fast final step (issue 9): from the 28 deg rest at 6 N the last step (8 N, 80 ms valve ramp, inertia
#: 300 kg mm^2) turns the object >= 2 deg/frame for >= 2 frames before it slips; rendered and tracked.
FAST = replace(BASE, pressures_bar=(0.40, 0.52, 0.56, 0.60, 0.80), plateau_s=2.0, ramp_s=0.08, inertia_kg_mm2=300.0,
               seed=1)


@pytest.fixture(scope="module")
def fast_experiment(tmp_path_factory):
    d = tmp_path_factory.mktemp("exp_fast")
    truth = simulate_experiment(d, FAST)
    k = truth.flipout_frame
    rates = np.diff(truth.theta["theta_deg"].to_numpy()[k - 2 : k + 1])
    assert (np.abs(rates) >= 2.0).all(), rates  # the scene is what it claims
    return d, truth, truth.slip_theta_deg  # θ at the slip instant (the generator's model, relative to frame 0)


def _variant(src: Path, dst: Path, edit) -> Path:
    dst.mkdir()
    for f in ("video.mp4", "pressure.csv", "ft.csv"):
        (dst / f).write_bytes((src / f).read_bytes())
    (dst / "experiment.toml").write_text(edit((src / "experiment.toml").read_text()))
    return dst


@pytest.mark.parametrize("variant", ["ft_log", "video_only", "auto_sync"])
def test_fast_final_step_through_the_real_tracker(fast_experiment, tmp_path, variant):
    """Rendered, tracked, synced: flip-out frame +-1, theta at the slip +-1 deg, onset +-1, auto sync within its +-."""
    d, truth, slip_theta = fast_experiment
    edit = {
        "ft_log": lambda t: t,
        "video_only": lambda t: t[: t.index("[force]")] + t[t.index("[sync]"):],
        "auto_sync": lambda t: t.replace(f"video_start = {BASE.video_start_s}", 'video_start = "auto"'),
    }[variant]
    res = process_experiment(_variant(d, tmp_path / variant, edit), recording=False, figure_formats=None)
    fo, on = res.events.flipout, res.events.onset
    assert abs(fo.frame - truth.flipout_frame) <= 1
    assert abs(fo.theta_at_slip_deg - slip_theta) <= 1.0
    assert abs(on.frame - truth.onset_frame) <= 1
    # the last held frame's theta is short of the slip: the fast rotation went on after it
    assert abs(fo.theta_deg) < abs(fo.theta_at_slip_deg)
    if variant == "video_only":
        assert fo.method == "theta" and fo.slip_time_from.startswith("video") and fo.normal_N is None
        assert res.events.comparison.preload_source is None  # constants without an F/T log: no measured preload
    else:
        assert fo.method == "theta+force" and fo.slip_time_from == "ft_log"
        assert abs(fo.slip_log_time_s - truth.slip_log_s) <= 2 * fo.slip_time_uncertainty_s + 0.005
    if variant == "auto_sync":
        assert res.sync.method.startswith("force-drop")
        assert abs(res.video_start_s - BASE.video_start_s) <= res.sync.half_width_s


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


def test_summary_says_why_there_is_no_onset_before_a_flipout(slip_experiment):
    """bench_varied seed 8: the object flipped out before a persistent 5 deg was measured (no onset): the
    summary says so with the largest measured angle, rather than a bare 'none'."""
    d, truth, res = slip_experiment
    fo = res.events.flipout
    no_onset = dataclasses.replace(res, events=dataclasses.replace(res.events, onset=None))
    syn = res.synced
    top = syn.loc[(syn["frame"] <= fo.frame) & syn["theta_deg"].notna(), "theta_deg"].abs().max()
    assert (f"onset: none seen: the object flipped out (frame {fo.frame}) before |theta| >= 5 deg persisted "
            f"on a measured frame (largest |theta| before it: {top:.3g} deg)") in no_onset.text()
    nothing = dataclasses.replace(res, events=dataclasses.replace(res.events, onset=None, flipout=None))
    assert "onset: none\n" in nothing.text()


def test_no_onset_no_slip_gives_null_events(tmp_path):
    spec = replace(BASE, pressures_bar=(0.30, 0.36, 0.42), plateau_s=2.0)
    truth = simulate_experiment(tmp_path, spec)
    assert truth.onset_frame is None and truth.flipout_frame is None
    res = process_experiment(tmp_path, recording=False)
    assert res.events.onset is None
    assert res.events.flipout is None
    assert len(res.events.rest_angles) >= 2


def test_rotation_without_slip_has_onset_but_no_flipout(tmp_path):
    spec = replace(BASE, mu=1.5, pressures_bar=(0.40, 0.52, 0.58), plateau_s=2.5)
    truth = simulate_experiment(tmp_path, spec)
    assert truth.onset_frame is not None and truth.flipout_frame is None
    res = process_experiment(tmp_path, recording=False)
    assert abs(res.events.onset.frame - truth.onset_frame) <= 1
    assert res.events.flipout is None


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
    on = res.events.onset
    assert abs(on.frame - truth.onset_frame) <= 1
    assert on.pressure_bar == pytest.approx(0.52, abs=0.01)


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
    assert abs(res.events.flipout.frame - truth.flipout_frame) <= 1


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
    assert ev.model["source"] == "finger_table"
    assert ev.model["predicted_onset_pressure_bar"] == pytest.approx(0.48, abs=1e-6)  # 10 P = 0.16 * 30
    assert ev.comparison.onset_pressure.measured == pytest.approx(0.52, abs=0.01)
    assert ev.comparison.preload_source == "finger_table" and ev.onset.preload_source == "finger_table"
    assert ev.onset.preload_N == pytest.approx(10 * ev.onset.pressure_bar, abs=1e-6) and ev.onset.normal_N is None
    synced = pd.read_csv(exp / "results" / "synced.csv")
    assert synced["preload_N"].to_numpy() == pytest.approx(10 * synced["pressure_bar"].to_numpy(), abs=2e-5)
    # same fingers as the constants: the same rest-angle predictions per plateau
    for a, b in zip(ev.comparison.rest_angles, res_const.events.comparison.rest_angles):
        assert a.predicted_deg == pytest.approx(b.predicted_deg, abs=0.5)
    assert abs(ev.onset.frame - truth.onset_frame) <= 1
    assert ev.flipout is not None and abs(ev.flipout.frame - truth.flipout_frame) <= 1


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
    assert res.events.onset is not None  # the print turns past 5°
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "video.mp4").write_bytes((tmp_path / "video.mp4").read_bytes())
    (bad / "experiment.toml").write_text('video = "video.mp4"\n[markers]\nseed = [[1, 2]]\ncolour = "red"\n')
    from rotrack.errors import InputError

    with pytest.raises(InputError, match=r"\[markers\] seed .*expected seed alone"):
        process_experiment(bad)


FRICTION_CSV = """surface,contact_area_cm2,offset_axis,offset_mm,pressure_bar,n_runs,mu,mu_min,mu_max
ordinary,,,,0.3,3,0.6,0.58,0.62
ordinary,,,,0.8,3,0.6,0.58,0.62
high,,,,0.3,3,0.8,0.75,0.85
high,,,,0.8,3,1.0,0.95,1.05
"""


def test_friction_table_selected_by_the_conditions(slip_experiment, tmp_path):
    """[model] friction_table + [conditions] surface: mu per event pressure, no number copied by hand."""
    d, truth, res_const = slip_experiment
    exp = _variant(d, tmp_path / "friction", lambda t: t.replace("mu = 0.6\n", 'friction_table = "friction.csv"\n')
                   + '\n[conditions]\nsurface = "ordinary"\nfinger = "red"\noffset_mm = 10\n')
    (exp / "friction.csv").write_text(FRICTION_CSV)
    res = process_experiment(exp, recording=False, figure_formats=None)
    c, c0 = res.events.comparison, res_const.events.comparison
    # "ordinary" is mu = 0.6, what the generator used: the same predictions as the constant
    assert c.flipout_angle.predicted == pytest.approx(c0.flipout_angle.predicted, abs=1e-9)
    assert c.flipout_preload.predicted == pytest.approx(c0.flipout_preload.predicted, abs=1e-9)
    assert res.events.model["mu"] is None and res.events.model["friction_table"].endswith("friction.csv")
    assert all(p["mu"] == pytest.approx(0.6) for p in res.events.model["plateaus"] if "mu" in p)
    assert res.experiment.conditions == (("surface", "ordinary"), ("finger", "red"), ("offset_mm", 10))
    # "high": mu interpolated at the flip-out pressure (0.8 + 0.4 (P - 0.3)): a larger slip angle
    m = exp / "experiment.toml"
    m.write_text(m.read_text().replace('surface = "ordinary"', 'surface = "high"'))
    res2 = process_experiment(exp, recording=False, figure_formats=None)
    from rotrack.model import FingerParams, slip_angle_deg

    P = res2.events.flipout.pressure_bar
    mu = 0.8 + 0.4 * (P - 0.3)
    want = slip_angle_deg(FingerParams(0.5, 0.16, mu, 30.0), res2.events.flipout.preload_N)
    assert res2.events.comparison.flipout_angle.predicted == pytest.approx(want, abs=1e-6)
    assert want > c.flipout_angle.predicted + 3
    # a surface the table does not have: one line naming the table and what it has
    m.write_text(m.read_text().replace('surface = "high"', 'surface = "glass"'))
    with pytest.raises(InputError, match=r"friction_table: .*friction.csv: no row with surface = 'glass'; the table has surface 'high', 'ordinary'"):
        process_experiment(exp, recording=False)
    assert not (exp / "results" / "events.json").stat().st_mtime_ns < 0  # (the earlier run's files are there)


@pytest.mark.parametrize("table,message", [
    ("[conditions]\nfinger = [1, 2]\n", "[conditions] finger = "),
    ("[conditions]\n\"bad key\" = 1\n", "[conditions] key 'bad key'"),
    ("[conditions]\nsurface = 3\n", "surface"),
    ("[model]\nk_n = 0.5\nk_t = 0.16\nmu = 0.5\nfriction_table = \"f.csv\"\n", "either mu or friction_table"),
])
def test_conditions_and_friction_table_errors_are_one_line(tmp_path, table, message):
    (tmp_path / "v.mp4").write_bytes(b"")
    (tmp_path / "f.csv").write_text(FRICTION_CSV)
    (tmp_path / "experiment.toml").write_text('video = "v.mp4"\n[object]\nradius_mm = 30\n' + table)
    with pytest.raises(InputError) as exc:
        load_experiment(tmp_path)
    assert message in str(exc.value) and "\n" not in str(exc.value)


#: ExperimentSpec.random seeds whose final step turns >= 2 deg/frame on >= 2 held frames (docs/simulate.md):
#: 4 (F/T, fixed sync), 5 (no F/T, 24 fps), 15 (F/T, auto sync), 54 (120 fps, metadata sync), 78 (the tracker
#: interpolates across the flight to a false re-acquisition; auto sync)
RANDOM_FAST_SEEDS = (4, 5, 15, 54, 78)


@pytest.mark.parametrize("seed", RANDOM_FAST_SEEDS)
def test_random_fast_final_steps(tmp_path, seed):
    """Random physics and looks (the generator's ExperimentSpec.random): frame +-1, onset +-1, theta at the slip.

    With a fixed sync and an F/T log theta at the slip is within 1 deg; from the video alone (or with the
    clocks from the same force drop) the slip is only known within a frame interval and theta at the slip
    within its stated 95 % uncertainty.
    """
    spec = ExperimentSpec.random(seed, max_pixel_frames=6e7)
    truth = simulate_experiment(tmp_path, spec)
    assert truth.max_step_deg >= 2.0 and truth.flipout_frame is not None
    res = process_experiment(tmp_path, recording=False, figure_formats=None)
    fo, on = res.events.flipout, res.events.onset
    assert abs(fo.frame - truth.flipout_frame) <= 1
    assert abs(on.frame - truth.onset_frame) <= 1
    err = fo.theta_at_slip_deg - truth.slip_theta_deg
    if spec.ft_log is not None and spec.sync != "auto":
        assert fo.slip_time_from == "ft_log" and abs(err) <= 1.0
    else:
        assert abs(err) <= max(1.0, 2 * fo.theta_at_slip_uncertainty_deg)
    if res.sync is not None:
        assert abs(res.video_start_s - truth.expected_video_start_s) <= res.sync.half_width_s
