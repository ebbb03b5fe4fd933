"""A campaign: batch, summary.csv, the instability figures and campaign.rrd."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.campaign import (PLATEAU_COLUMNS, SUMMARY_COLUMNS, campaign_summary, model_curves, plateau_table,
                                      run_campaign, write_summary_csv)
from rotrack.analysis.figures import (figure_problems, instabil_comparison_figure, instabil_results_figure,
                                      rest_angle_preload_figure, save_figure)
from rotrack.analysis.simulate import ExperimentSpec, simulate_experiment
from rotrack.tracker import artificial as A

SCENE = A.SceneSpec(width=640, height=480, object_radius_px=110.0, marker_offsets_px=(0.0, 48.0, 88.0),
                    marker_radius_px=6.0)
TINY = ExperimentSpec(scene=SCENE, pressures_bar=(0.40, 0.56, 0.64), plateau_s=1.5, ramp_s=0.2,
                      video_start_s=0.5, after_slip_s=0.6)
SPECS = {
    "a-kt16": replace(TINY, name="a-kt16", seed=1, k_t=0.16),
    "b-kt15": replace(TINY, name="b-kt15", seed=2, k_t=0.15),
    "c-kt14": replace(TINY, name="c-kt14", seed=3, k_t=0.14, radius_mm=30.0),
}


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("campaign_inputs")
    truth = {n: simulate_experiment(root / "grips" / n, s) for n, s in SPECS.items()}
    for n in SPECS:  # the grip conditions, as a lab would note them
        m = root / "grips" / n / "experiment.toml"
        finger = "red" if n != "c-kt14" else "blue"
        m.write_text(m.read_text() + f'\n[conditions]\nfinger = "{finger}"\noffset_mm = {10 if n == "a-kt16" else 20}\n')
    # one broken experiment: it is reported and keeps its row
    (root / "broken").mkdir()
    (root / "broken" / "experiment.toml").write_text('name = "broken"\nvideo = "missing.mp4"\n', encoding="utf-8")
    report, summary = run_campaign(root, workers=2)
    return root, truth, report, summary


def test_report_and_outputs(campaign):
    root, truth, report, summary = campaign
    st = {r.name: r.status for r in report.rows}
    assert st == {"broken": "failed", "a-kt16": "done", "b-kt15": "done", "c-kt14": "done"}
    assert report.exit_code != 0
    out = root / "campaign"
    for f in ("summary.csv", "plateaus.csv", "campaign.rrd"):
        assert (out / f).is_file() and (out / f).stat().st_size > 500, f
    for stem in ("instabil_comparison", "instabil_results", "rest_angle_preload"):
        assert (out / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", stem
        assert (out / f"{stem}.pdf").read_bytes()[:5] == b"%PDF-", stem
    back = pd.read_csv(out / "plateaus.csv")
    assert list(back.columns) == list(PLATEAU_COLUMNS) + ["condition_finger", "condition_offset_mm"]
    assert len(back) == sum(int(n) for n in summary["n_plateaus"].dropna())


def test_summary_columns_and_values(campaign):
    root, truth, report, summary = campaign
    assert tuple(summary.columns) == SUMMARY_COLUMNS + ("condition_finger", "condition_offset_mm")
    assert len(summary) == 4
    s = summary.set_index("name")
    assert s.loc["broken", "status"] == "failed" and pd.isna(s.loc["broken", "onset_frame"])
    for n, spec in SPECS.items():
        r, t = s.loc[n], truth[n]
        assert r["radius_mm"] == spec.radius_mm and r["k_n_N_per_mm"] == spec.k_n
        assert r["k_t_N_per_mm"] == spec.k_t and r["mu"] == spec.mu
        assert r["model_source"] == "constants" and r["marker_colour"] == "red"
        assert abs(int(r["onset_frame"]) - t.onset_frame) <= 1
        assert abs(int(r["flipout_frame"]) - t.flipout_frame) <= 1
        assert r["onset_preload_N"] == pytest.approx(t.onset_preload_N, abs=0.3)
        assert r["preload_source"] == "ft_log+model_kn"
        # one name, one quantity: the sensor read less than the preload once the object turned
        assert r["onset_normal_N"] < r["onset_preload_N"]
        assert r["flipout_preload_N"] == pytest.approx(t.flipout_preload_N, abs=0.3)
        assert r["predicted_slip_preload_N"] > r["predicted_instability_preload_N"]
        assert r["flipout_slip_time_from"] == "ft_log"
        assert r["condition_finger"] == ("blue" if n == "c-kt14" else "red")
        assert r["predicted_instability_preload_N"] == pytest.approx(spec.k_t * spec.radius_mm)
        assert r["flipout_angle_deg"] == pytest.approx(abs(t.flipout_theta_deg), abs=1.0)
        assert r["predicted_flipout_angle_deg"] == pytest.approx(r["flipout_angle_deg"], abs=1.5)
        assert r["n_plateaus"] >= 1 and r["rest_angle_error_deg"] < 1.0
        assert 0.5 < r["tracked_fraction"] <= r["measured_fraction"] <= 1.0
        assert r["n_frames"] == t.n_frames
        assert r["sync_method"] == "fixed" and r["video_start_s"] == pytest.approx(spec.video_start_s, abs=1e-6)
        assert 0.5 < r["onset_pressure_bar"] < 0.65


def test_rest_angle_error_leaves_out_plateaus_still_drifting(campaign, tmp_path):
    """A plateau whose θ had not settled is counted (n_plateaus_unsettled) but not in the rest-angle error."""
    import shutil

    root, truth, report, summary = campaign
    row = summary.set_index("name").loc["a-kt16"]
    plats = plateau_table(summary)
    plats = plats[plats["name"] == "a-kt16"]
    assert row["n_plateaus_unsettled"] == int((~plats["settled"]).sum())
    errs = plats.loc[plats["settled"], "error_deg"].abs().dropna()
    assert len(errs) >= 2 and row["rest_angle_error_deg"] == pytest.approx(errs.mean())
    # the same outputs with the plateau of the largest error marked still drifting (a same-size edit:
    # run.json records the files' sizes)
    out = tmp_path / "out"
    shutil.copytree(row["out_dir"], out)
    worst = int(plats.loc[errs.idxmax(), "plateau"])
    ev = json.loads((out / "events.json").read_text())
    assert ev["rest_angles"][worst]["plateau"] == worst and ev["rest_angles"][worst]["settled"] is True
    text = (out / "events.json").read_text()
    key = f'"plateau": {worst},'
    at = text.index('"settled": true', text.index(key))
    (out / "events.json").write_text(text[:at] + '"settled":false' + text[at + len('"settled": true'):])
    again = campaign_summary([(root / "grips" / "a-kt16" / "experiment.toml", out)]).iloc[0]
    assert again["status"] == "outputs" and again["n_plateaus"] == row["n_plateaus"]  # read, not run
    assert again["n_plateaus_unsettled"] == row["n_plateaus_unsettled"] + 1
    rest = errs.drop(errs.idxmax())
    assert again["rest_angle_error_deg"] == pytest.approx(rest.mean())
    assert again["rest_angle_max_error_deg"] == pytest.approx(rest.max())
    assert again["rest_angle_max_error_deg"] < row["rest_angle_max_error_deg"]


def test_summary_csv_and_skipped_rerun(campaign, tmp_path):
    root, truth, report, summary = campaign
    back = pd.read_csv(root / "campaign" / "summary.csv")
    assert list(back.columns) == list(summary.columns)
    assert back["onset_preload_N"].to_numpy() == pytest.approx(summary["onset_preload_N"].to_numpy(float),
                                                               rel=1e-5, nan_ok=True)
    # a second campaign skips everything and reads the same values from the files
    rep2, s2 = run_campaign(root, out=tmp_path / "again", workers=2)
    assert {r.name: r.status for r in rep2.rows if r.name != "broken"} == {n: "skipped" for n in SPECS}
    num = [c for c in SUMMARY_COLUMNS if c.endswith(("_N", "_deg", "_bar", "_fraction"))]
    pd.testing.assert_frame_equal(s2[num], summary[num])
    # from experiment folders (outputs in results/ beside the manifests)
    s3 = campaign_summary(sorted((root / "grips").iterdir()))
    assert list(s3["name"]) == sorted(SPECS) and set(s3["status"]) == {"outputs"}
    # atomic writer, figures from a summary alone
    write_summary_csv(s3, tmp_path / "s.csv")
    assert len(pd.read_csv(tmp_path / "s.csv")) == 3
    p = plateau_table(s3)
    assert set(p["name"]) == set(SPECS) and np.isfinite(p["measured_deg"]).all()
    files = save_figure(instabil_comparison_figure(s3, p), tmp_path / "c", formats="pdf,png,svg")
    assert [f.suffix for f in files] == [".pdf", ".png", ".svg"] and all(f.stat().st_size > 1000 for f in files)


def test_instabil_comparison_shows_the_summary(campaign):
    """Panels (a)-(c) plot the summary's numbers, grouped by condition, with the bisector; fit for a column."""
    root, truth, report, summary = campaign
    plateaus = plateau_table(summary)
    ok = summary[summary["status"] == "done"]
    for layout, n_axes, width in (("stacked", 3, 88.0), ("2x2", 4, 180.0)):
        fig = instabil_comparison_figure(summary, plateaus, layout=layout)
        assert figure_problems(fig) == []
        assert len(fig.axes) == n_axes and fig.get_figwidth() * 25.4 == pytest.approx(width)
        a, b, c = fig.axes[:3]
        assert "[N]" in a.get_xlabel() and "ft_log+model_kn" in a.get_xlabel() and "[N]" in a.get_ylabel()
        assert "[deg]" in b.get_xlabel() and "[deg]" in c.get_ylabel()
        # (a): x = measured onset preload, y = k_t r, one series per grip condition
        xs = np.concatenate([col.get_offsets()[:, 0] for col in a.collections])
        ys = np.concatenate([col.get_offsets()[:, 1] for col in a.collections])
        assert sorted(xs) == pytest.approx(sorted(ok["onset_preload_N"].astype(float)))
        assert sorted(ys) == pytest.approx(sorted(ok["predicted_instability_preload_N"].astype(float)))
        assert len(a.collections) == 3  # red/10 mm, red/20 mm, blue/20 mm
        labels = {col.get_label() for col in a.collections}
        assert labels == {"finger red, offset 10 mm", "finger red, offset 20 mm", "finger blue, offset 20 mm"}
        assert any(ln.get_label().startswith("bisector") for ln in a.lines)
        pts = np.concatenate([col.get_offsets() for col in c.collections])
        assert len(pts) == len(plateaus) and sorted(pts[:, 1]) == pytest.approx(sorted(plateaus["measured_deg"]))
    # error bars from repeats: the two red/20 mm... are different conditions; group by finger alone
    fig = instabil_comparison_figure(summary, plateaus, group_by=["finger"], errorbars=True)
    red = [c for c in fig.axes[0].containers if c.get_label().startswith("finger red")]
    assert len(red) == 1 and red[0].get_label() == "finger red (n = 2)"


def test_instabil_results_and_rest_angle_preload(campaign):
    root, truth, report, summary = campaign
    plateaus = plateau_table(summary)
    curves = model_curves(summary, plateaus)
    assert set(curves["name"]) == set(SPECS) and (curves["theta_r_deg"] >= 0).all()
    fig = instabil_results_figure(plateaus, summary, curves, group_by=["finger"])
    assert figure_problems(fig) == []
    assert len(fig.axes) == 2  # red, blue
    red = fig.axes[0]
    measured = [ln for ln in red.lines if ln.get_label().endswith("measured rest angle")]
    assert len(measured) == 2
    for ln in measured:
        name = ln.get_label().split(":")[0]
        want = plateaus[plateaus["name"] == name]
        assert list(ln.get_xdata()) == pytest.approx(list(want["pressure_bar"]))
        assert list(ln.get_ydata()) == pytest.approx(list(want["measured_deg"].abs()))
    flips = [ln for ln in red.lines if ln.get_label().startswith("flip-out")]
    assert len(flips) == 2 and all(ln.get_ydata()[0] > 20 for ln in flips)
    assert red.get_xlabel() == "" and fig.axes[1].get_xlabel() == "pressure [bar]"
    fig = rest_angle_preload_figure(radius_mm=30.0, k_n_N_per_mm=0.5, k_t_N_per_mm=0.16, mu=0.6, measured=plateaus)
    assert figure_problems(fig) == []
    a, b = fig.axes
    curves_a = [ln for ln in a.lines if ln.get_label().startswith("$k_n$")]
    assert len(curves_a) == 5 and "[N]" in b.get_xlabel() and "[deg]" in a.get_ylabel()
    # the model's curve: 0 below k_t r = 4.8 N, 28.07 deg at 6 N for the reference grip
    ref = [ln for ln in curves_a if "reference" in ln.get_label()][0]
    x, y = np.asarray(ref.get_xdata()), np.asarray(ref.get_ydata())
    assert np.all(y[x < 4.79] == 0) and np.interp(6.0, x, y) == pytest.approx(28.07, abs=0.05)
    meas = [ln for ln in a.lines if ln.get_label() == "measured rest angles"][0]
    assert len(meas.get_xdata()) == len(plateaus)


def test_campaign_recording_readable(campaign):
    pytest.importorskip("pyarrow")
    from rerun.chunk import RrdReader

    root, truth, report, summary = campaign
    r = RrdReader(str(root / "campaign" / "campaign.rrd"))
    assert len(r.recordings()) == 1
    paths = {str(ch.entity_path) for ch in r.stream()}
    for e in ("/campaign/onset_preload/measured", "/campaign/onset_preload/predicted",
              "/campaign/flipout_angle/measured", "/campaign/flipout_angle/predicted", "/campaign/rest_angle_error",
              "/campaign/tracked_fraction", "/campaign/summary", "/rest_angles/measured", "/rest_angles/model"):
        assert e in paths, e
    assert {f"/instabil_results/{n}" for n in SPECS} <= paths
    vals = []
    for ch in r.stream().filter(content="/campaign/onset_preload/predicted", is_static=False):
        b = ch.to_record_batch()
        col = [c for c in b.schema.names if "Scalars" in c or "scalars" in c][0]
        vals += [v[0] for v in b.column(col).to_pylist()]
    assert sorted(vals) == pytest.approx(sorted(s.k_t * s.radius_mm for s in SPECS.values()))
