"""Every writer's column names follow docs/conventions.md ("one name, one quantity").

The glossary is the tables under "## Names" in docs/conventions.md (plus the
patterns ``m{i}_x_px``, ``m{i}_y_px``, ``condition_<key>``).  Each writer is
run on small real data (a rendered video tracked by the real tracker, a
simulated experiment's logs through build_synced, the detectors and the model
comparison, the calibration tables' column lists) and every name it writes
must be in the glossary.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rotrack.analysis import campaign, optimize
from rotrack.analysis.compare import compare_with_model
from rotrack.analysis.events import detect_flipout, detect_onset, find_plateaus, rest_angles
from rotrack.analysis.manifest import load_experiment
from rotrack.analysis.outputs import write_theta_csv
from rotrack.analysis.results import Events, events_to_json
from rotrack.calibration import fingertable, frictiontable, pull
from rotrack.model import FingerParams, simulate
from rotrack.tracker import artificial as A
from rotrack.tracker.track import TrackParams, track_video
from tests.event_scenes import DURATIONS, SLIP_LEVELS, simulate_tracked_run

ROOT = Path(__file__).resolve().parents[1]
PATTERNS = (re.compile(r"m\d+_[xy]_px"), re.compile(r"condition_[A-Za-z_][A-Za-z0-9_]*"))


def glossary() -> dict[str, str]:
    """name -> the table row it is defined in, from docs/conventions.md "## Names"."""
    text = (ROOT / "docs" / "conventions.md").read_text(encoding="utf-8")
    names_part = text[text.index("\n## Names"):]
    out = {}
    for line in names_part.splitlines():
        if not line.startswith("| `"):
            continue
        first = line.split("|")[1]
        for name in re.findall(r"`([^`]+)`", first):
            out[name] = line
    return out


def undocumented(names) -> list[str]:
    g = glossary()
    return sorted({n for n in names if n not in g and not any(p.fullmatch(n) for p in PATTERNS)})


def keys_of(obj) -> set[str]:
    """Every dict key in a JSON-like structure."""
    out: set[str] = set()
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.add(k)
            out |= keys_of(v)
    elif isinstance(obj, list):
        for v in obj:
            out |= keys_of(v)
    return out


def test_the_two_forces_are_defined_once():
    g = glossary()
    assert "sensor" in g["normal_N"] and "θ = 0" in g["preload_N"]
    assert "preload_source" in g and "finger_table" in g["preload_source"] and "ft_log+model_kn" in g["preload_source"]


def test_theta_csv_from_the_real_tracker(tmp_path):
    spec = A.SceneSpec(width=320, height=240, object_radius_px=70.0, marker_offsets_px=(0.0, 30.0, 55.0),
                       marker_radius_px=5.0)
    A.render_video(tmp_path / "v.mp4", np.linspace(0, 10, 15), spec=spec, fps=30.0, seed=1)
    theta, _ = track_video(tmp_path / "v.mp4", TrackParams())
    cols = pd.read_csv(write_theta_csv(theta, tmp_path / "theta.csv"), nrows=0).columns
    assert undocumented(cols) == []


@pytest.fixture(scope="module")
def sim():
    return simulate_tracked_run(SLIP_LEVELS, DURATIONS, seed=5, video_start_s=2.3)


def test_synced_csv_and_events_json(sim, tmp_path):
    syn = sim.synced()
    assert undocumented(syn.columns) == []
    # events.json through the one serialiser, with the model comparison of a manifest
    (tmp_path / "v.mp4").write_bytes(b"")
    (tmp_path / "experiment.toml").write_text(
        'video = "v.mp4"\n[object]\nradius_mm = 30\n[model]\nk_n = 0.5\nk_t = 0.16\nmu = 0.5\n'
        '[force]\npath = "v.mp4"\ntime = "t"\n[sync]\nvideo_start = 2.3\n'
    )
    exp = load_experiment(tmp_path)
    fo = detect_flipout(syn, markers=sim.theta_df, ft_log=sim.ft_log)
    ra = rest_angles(syn, find_plateaus(sim.pressure_log), flipout=fo)
    on, fo, ra, model, comp, _ = compare_with_model(exp, syn, detect_onset(syn), fo, ra)
    assert on.preload_source == "ft_log+model_kn" and fo.preload_N is not None
    data = events_to_json(Events(on, fo, tuple(ra), model, comp))
    assert undocumented(keys_of(data)) == []


def test_campaign_calibration_and_model_tables():
    names = set(campaign.SUMMARY_COLUMNS) | set(campaign.PLATEAU_COLUMNS) | set(campaign.CURVE_COLUMNS)
    names |= set(optimize.CANDIDATE_COLUMNS)
    names |= set(frictiontable.RUN_COLUMNS) | set(frictiontable.SUMMARY_COLUMNS)
    names |= set(fingertable.FINGER_TABLE_COLUMNS)
    names |= set(pull.PULL_RUN_COLUMNS) | set(pull.PULL_SUMMARY_COLUMNS)
    names |= set(simulate(FingerParams(0.5, 0.16, 0.5, 30.0), 6.0, t_end_s=0.05).columns)
    assert undocumented(names) == []


def test_a_name_outside_the_glossary_is_caught():
    assert undocumented(["preload_N", "normal_force_N", "m3_x_px", "condition_finger"]) == ["normal_force_N"]
    # the events' fields are the serialised names
    from rotrack.analysis.events import Flipout

    assert "slip_time_s" in {f.name for f in dataclasses.fields(Flipout)}
