"""A campaign: batch, summary.csv, the instability figures and campaign.rrd."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.campaign import (SUMMARY_COLUMNS, campaign_summary, plateau_table, plot_instabil_comparison,
                               run_campaign, write_summary_csv)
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
    for f in ("summary.csv", "instabil_comparison.png", "instabil_results.png", "campaign.rrd"):
        assert (out / f).is_file() and (out / f).stat().st_size > 1000, f
    for f in ("instabil_comparison.png", "instabil_results.png"):
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_summary_columns_and_values(campaign):
    root, truth, report, summary = campaign
    assert tuple(summary.columns) == SUMMARY_COLUMNS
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
        assert r["predicted_instability_preload_N"] == pytest.approx(spec.k_t * spec.radius_mm)
        assert r["flipout_angle_deg"] == pytest.approx(abs(t.flipout_theta_deg), abs=1.0)
        assert r["predicted_flipout_angle_deg"] == pytest.approx(r["flipout_angle_deg"], abs=1.5)
        assert r["n_plateaus"] >= 1 and r["rest_angle_error_deg"] < 1.0
        assert 0.5 < r["tracked_fraction"] <= r["measured_fraction"] <= 1.0
        assert r["n_frames"] == t.n_frames
        assert r["sync_method"] == "fixed" and r["video_start_s"] == pytest.approx(spec.video_start_s, abs=1e-6)
        assert 0.5 < r["onset_pressure_bar"] < 0.65


def test_summary_csv_and_skipped_rerun(campaign, tmp_path):
    root, truth, report, summary = campaign
    back = pd.read_csv(root / "campaign" / "summary.csv")
    assert list(back.columns) == list(SUMMARY_COLUMNS)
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
    plot_instabil_comparison(s3, tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 1000
    p = plateau_table(s3)
    assert set(p["name"]) == set(SPECS) and np.isfinite(p["measured_deg"]).all()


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
