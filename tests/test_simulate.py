"""Tests of the experiment generator (analysis.simulate): the randomised spec, its files and its truth."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import av
import numpy as np
import pandas as pd
import pytest

from rotrack import model as mdl
from rotrack.analysis.manifest import load_experiment
from rotrack.analysis.pipeline import process_experiment
from rotrack.analysis.simulate import (
    FT_CHANNELS,
    MARKER_BGR,
    SAMPLE_SPEC,
    ExperimentSpec,
    LogStyle,
    simulate_experiment,
    spec_to_json,
    write_manifest,
)
from rotrack.errors import InputError

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "videos" / "sample"
#: Draws looked at by the variety tests (drawing costs ~0.4 s: the slip time needs the model).
DRAWN = range(24)
#: A small render budget keeps the end-to-end seeds to a few seconds each.
SMALL_BUDGET = 1.5e8


@pytest.fixture(scope="module")
def drawn() -> list[ExperimentSpec]:
    return [ExperimentSpec.random(s) for s in DRAWN]


# ---------------------------------------------------------------- the randomised spec

def test_random_is_reproducible_and_the_seed_changes_the_experiment():
    a, b = ExperimentSpec.random(5), ExperimentSpec.random(5)
    assert a == b
    c = ExperimentSpec.random(6)
    assert (a.k_n, a.k_t, a.mu, a.radius_mm, a.pressures_bar) != (c.k_n, c.k_t, c.mu, c.radius_mm, c.pressures_bar)
    assert a.name == "random-5" and ExperimentSpec.random(5, name="x").name == "x"


def test_random_draws_physics_and_look_not_only_noise(drawn):
    """Issue 14: every seed was the same physical experiment; now the seed draws the experiment."""
    n = len(drawn)
    assert len({s.k_n for s in drawn}) == n and len({s.radius_mm for s in drawn}) == n
    assert len({s.pressures_bar for s in drawn}) == n
    assert {math.copysign(1, s.bias_torque_N_mm) for s in drawn} == {-1.0, 1.0}          # both directions
    assert {s.scene.n_markers for s in drawn} == {2, 3, 4}
    assert {s.markers_colour for s in drawn} == set(MARKER_BGR)
    assert {s.scene.fingers for s in drawn} >= {"red", "blue"}
    assert {s.codec for s in drawn} == {"h264", "hevc", "av1"}
    assert len({s.fps for s in drawn}) >= 5 and min(s.fps for s in drawn) >= 24 and max(s.fps for s in drawn) <= 240
    assert len({s.scene.height for s in drawn}) >= 4
    assert any(s.vfr_jitter > 0 for s in drawn) and any(s.vfr_jitter == 0 for s in drawn)
    assert {s.sync for s in drawn} == {"fixed", "metadata", "auto"}
    assert any(s.log_epoch is not None for s in drawn) and any(s.ft_log is None for s in drawn)
    assert any(s.final_ramp_s is not None for s in drawn)                                 # fast final steps
    assert any(s.occlusions_s for s in drawn) and any(s.scene.lookalikes for s in drawn)
    assert any(s.scene.texture is not None for s in drawn)
    assert len({(s.pressure_log.sep, s.pressure_log.decimal, s.pressure_log.time_unit) for s in drawn}) >= 5
    for s in drawn:                                  # every dot colour is the colour of the preset named
        assert s.scene.marker_bgr == MARKER_BGR[s.markers_colour]


def test_random_respects_the_render_budget(drawn):
    clips = 0
    for s in drawn:
        a, b = s.video_span_log_s()
        frames = (b - a) * s.fps + 1              # VFR intervals average 1 / fps
        assert s.scene.width * s.scene.height * frames <= 2.5 * 1e9, s.name
        clips += s.scene.width * s.scene.height * frames > 1e9       # short clips of the end only
        assert b - a >= 1.0, s.name
    small = ExperimentSpec.random(0, max_pixel_frames=SMALL_BUDGET)
    assert small.video_start_s > ExperimentSpec.random(0).video_start_s or small.fps < ExperimentSpec.random(0).fps


#: Draws with a fast final step (docs/simulate.md lists more).
FAST_SEEDS = (4, 5, 8)


@pytest.mark.parametrize("seed", FAST_SEEDS)
def test_fast_final_step_turns_the_object_several_degrees_per_frame(seed, tmp_path):
    """The scenes the flip-out tests need: >= 2 deg/frame on >= 2 held frames just before the slip."""
    spec = ExperimentSpec.random(seed)
    assert spec.final_ramp_s is not None
    truth = simulate_experiment(tmp_path, spec, video=False)
    k = truth.flipout_frame
    assert k is not None
    steps = np.abs(np.diff(truth.theta["theta_deg"].to_numpy()[: k + 1]))[-6:]
    assert (steps >= 2.0).sum() >= 2, steps
    assert truth.max_step_deg == pytest.approx(np.abs(np.diff(truth.theta["theta_deg"][: k + 1])).max())


# ---------------------------------------------------------------- logs

def _placeholder_video(folder: Path) -> None:
    (folder / "video.mp4").write_bytes(b"\0")      # load_experiment only checks that the file exists


def test_every_drawn_log_layout_reads_back_through_the_manifest(drawn, tmp_path):
    """Each drawn layout (separators, decimal comma, ms or ISO times, junk rows, comments, BOM, CRLF,
    channel names) is written, declared in a manifest and read back by rotrack's readers to the values written."""
    t = np.arange(0.0, 4.0, 0.05) + 0.004
    vals = [np.sin(t + k) * (k + 1) for k in range(6)]
    for i, s in enumerate(drawn):
        d = tmp_path / str(i)
        d.mkdir()
        _placeholder_video(d)
        spec = dataclasses.replace(s, ft_log=s.ft_log or drawn[(i + 1) % len(drawn)].ft_log or FT_DEFAULT)
        stamps = t if spec.log_epoch is None else [
            (spec.log_epoch + __import__("datetime").timedelta(seconds=float(x))).strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3]
            for x in t]
        spec.pressure_log.write(d / "pressure.csv", stamps, [vals[0]])
        spec.ft_log.write(d / "ft.csv", stamps, vals)
        write_manifest(d / "experiment.toml", spec)
        exp = load_experiment(d)
        origin = 0.0 if spec.log_epoch is None else spec.log_epoch.timestamp()
        pr, ft = exp.pressure.read(), exp.force.read()
        tol_t = 1.01e-3 if spec.log_epoch is not None else 0.6e-3       # ms ISO stamps / 3-digit seconds
        np.testing.assert_allclose(pr["log_time_s"] - origin, t, atol=tol_t, err_msg=spec.name)
        np.testing.assert_allclose(pr["pressure_bar"], vals[0], atol=0.6e-4, err_msg=spec.name)
        for k, ch in enumerate(FT_CHANNELS):
            unit = "N" if ch[0] == "f" else "Nm"
            np.testing.assert_allclose(ft[f"{ch}_{unit}"], vals[k], atol=0.6e-5, err_msg=f"{spec.name} {ch}")
        np.testing.assert_allclose(ft["normal_N"], np.abs(vals[FT_CHANNELS.index(spec.ft_normal)]), atol=1e-5)


FT_DEFAULT = LogStyle(columns=("Fx [N]", "Fy [N]", "Fz [N]", "Tx [Nm]", "Ty [Nm]", "Tz [Nm]"))


@pytest.mark.parametrize("kwargs, message", [
    (dict(sep="|"), "LogStyle.sep = '|' is invalid: expected one of"),
    (dict(sep=",", decimal=","), "LogStyle.decimal = ',' is invalid"),
    (dict(sep=" ", columns=("Fx [N]",)), "LogStyle.columns = 'Fx [N]' is invalid"),
    (dict(preamble=("junk",), skip="comment"), "LogStyle.preamble = ('junk') is invalid"),
    (dict(time_unit="min"), "LogStyle.time_unit = 'min' is invalid: expected 's' or 'ms'"),
])
def test_log_style_rejects_layouts_the_readers_cannot_take(kwargs, message):
    with pytest.raises(InputError) as exc:
        LogStyle(**kwargs)
    assert str(exc.value).startswith(message)


@pytest.mark.parametrize("kwargs, message", [
    (dict(sync_mode="metadata"), "ExperimentSpec.sync_mode = 'metadata' is invalid: expected 'fixed' or 'auto'"),
    (dict(codec="vp9"), "ExperimentSpec.codec = 'vp9' is invalid"),
    (dict(seed=-1), "ExperimentSpec.seed = -1 is invalid: expected an integer >= 0"),
    (dict(ramp_s=5.0), "ExperimentSpec.ramp_s = 5.0 is invalid: expected a finite number >= 0 and < 3"),
    (dict(occlusions_s=((7, 0.0, 1.0),)), "ExperimentSpec.occlusions_s dot index = 7 is invalid"),
    (dict(markers_colour="dark"), "ExperimentSpec.markers_colour = 'dark' is invalid"),
])
def test_experiment_spec_rejects_bad_fields(kwargs, message):
    with pytest.raises(InputError) as exc:
        ExperimentSpec(**kwargs)
    assert str(exc.value).startswith(message)


# ---------------------------------------------------------------- the bundled sample

def test_sample_spec_still_makes_the_bundled_sample(tmp_path):
    """videos/sample stays reproducible: same logs and manifest byte for byte, same truth, same frame times."""
    truth = simulate_experiment(tmp_path, dataclasses.replace(SAMPLE_SPEC, name="sample"), video=False)
    for name in ("pressure.csv", "ft.csv", "experiment.toml"):
        assert (tmp_path / name).read_bytes() == (SAMPLE / name).read_bytes(), name
    old = json.loads((SAMPLE / "truth.json").read_text())
    new = json.loads((tmp_path / "truth.json").read_text())
    for key, value in old.items():      # the shipped truth.json predates the newer keys
        if key == "plateaus":
            for a, b in zip(value, new[key]):
                assert a.keys() <= b.keys()
                for k in a:
                    assert a[k] == pytest.approx(b[k], abs=1e-9), (k, a, b)
        else:
            assert new[key] == pytest.approx(value, abs=1e-9), key
    with av.open(str(SAMPLE / "video.mp4")) as c:
        st = c.streams.video[0]
        pts = [float(p.pts * st.time_base) for p in c.demux(st) if p.pts is not None]
    np.testing.assert_allclose(sorted(pts), truth.theta["time_s"], atol=1.5 / 90000)


# ---------------------------------------------------------------- truth

def test_truth_json_carries_what_scoring_needs(tmp_path):
    spec = ExperimentSpec.random(2, max_pixel_frames=SMALL_BUDGET)
    t = simulate_experiment(tmp_path, spec, video=False)
    j = json.loads((tmp_path / "truth.json").read_text())
    fr = pd.DataFrame(j["frames"])
    assert len(fr) == j["n_frames"] == t.n_frames
    assert list(fr.columns) == ["frame", "time_s", "log_time_s", "theta_deg", "theta_abs_deg", "held", "dots_visible"]
    np.testing.assert_allclose(fr["log_time_s"] - fr["time_s"], j["video_start_s"], atol=1e-9)
    assert fr["theta_deg"].iloc[0] == 0.0
    k = j["flipout_frame"]
    assert k is not None and fr["held"].tolist() == [i <= k for i in range(len(fr))]
    assert fr["log_time_s"].iloc[k] <= j["slip_log_s"] < fr["log_time_s"].iloc[k + 1]
    assert j["slip_video_s"] == pytest.approx(j["slip_log_s"] - j["video_start_s"])
    assert j["flipout_theta_deg"] == pytest.approx(fr["theta_deg"].iloc[k])
    assert abs(j["slip_theta_deg"] - j["flipout_theta_deg"]) <= j["max_step_deg"] + 1e-9
    assert j["direction"] == (1 if spec.bias_torque_N_mm > 0 else -1)
    assert np.sign(j["flipout_theta_deg"]) == j["direction"]
    assert j["sync_mode"] == spec.sync == "metadata"
    assert j["log_clock_origin_posix_s"] == pytest.approx(spec.log_epoch.timestamp())
    assert t.expected_video_start_s == pytest.approx(round(t.expected_video_start_s))   # metadata: a whole second
    assert j["spec"] == spec_to_json(spec)
    assert ExperimentSpec.random(j["spec"]["seed"], max_pixel_frames=SMALL_BUDGET) == spec
    # rest angles: each plateau's settled θ is the model's θ_r up to the bias's nudge
    p = spec.fingers
    for pl in j["plateaus"]:
        assert pl["preload_N"] == pytest.approx(spec.preload_offset_N + spec.preload_per_bar * pl["pressure_bar"])
        assert pl["model_rest_deg"] == pytest.approx(float(mdl.rest_angle_deg(p, pl["preload_N"])))


# ---------------------------------------------------------------- end to end, a few fixed seeds

#: 720p H.264 with ISO logs and metadata sync; 720p60 H.264, 4 dots, a look-alike beside a dot and an
#: occlusion; 720p AV1 on a brick wall
#: with a look-alike dot, auto sync.
E2E_SEEDS = (2, 20, 28)


@pytest.mark.parametrize("seed", E2E_SEEDS)
def test_varied_experiment_tracks_to_its_truth(seed, tmp_path):
    spec = ExperimentSpec.random(seed, max_pixel_frames=SMALL_BUDGET)
    truth = simulate_experiment(tmp_path, spec)
    res = process_experiment(tmp_path, recording=False)
    th = pd.read_csv(res.theta_csv).merge(truth.theta, on="frame", suffixes=("", "_true"))
    held = th["held"].to_numpy(bool)
    tracked = held & (th["status"] == "tracked").to_numpy()
    err = (th["theta_deg"] - th["theta_deg_true"]).to_numpy()[tracked]
    visible = held & (th["dots_visible"] == spec.scene.n_markers).to_numpy()
    assert tracked.sum() >= 0.95 * visible.sum()                       # coverage where the dots are seen
    assert np.sqrt(np.mean(err**2)) < 0.3 and np.abs(err).max() < 1.0    # θ per frame, degrees
    if spec.sync == "auto":
        assert abs(res.video_start_s - truth.expected_video_start_s) < 0.05
    else:
        assert res.video_start_s == pytest.approx(truth.expected_video_start_s, abs=1e-3)


def test_cli_simulate_vary_writes_the_drawn_experiment(tmp_path):
    out = tmp_path / "exp"
    r = subprocess.run([sys.executable, "-m", "rotrack", "simulate", str(out), "--vary", "--seed", "3"],
                       capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "varied experiment (seed 3: 854x480, 30 fps, h264, 2 green dots" in r.stdout
    j = json.loads((out / "truth.json").read_text())
    assert j["spec"] == spec_to_json(ExperimentSpec.random(3, name="exp"))
    with av.open(str(out / "video.mp4")) as c:
        assert sum(1 for _ in c.decode(video=0)) == j["n_frames"]
    r = subprocess.run([sys.executable, "-m", "rotrack", "simulate", str(tmp_path / "bad"), "--vary", "--seed", "-2"],
                       capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 2 and r.stderr.strip().endswith("--seed = -2 is invalid: expected an integer >= 0")
    assert not (tmp_path / "bad").exists()
    shutil.rmtree(out)
