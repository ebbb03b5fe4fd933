"""Friction coefficient and stick stiffness from generated slide runs (calibration.friction)."""

from __future__ import annotations

import dataclasses
import re

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.figures import friction_figure, plot_friction
from tests.helpers import drawn_y_values, has_value, legend_series
from rotrack.errors import InputError
from rotrack.calibration.friction import FrictionParams, analyse_run, find_slides, measure_friction, read_friction_runs
from rotrack.calibration.frictiontable import RUN_COLUMNS, SUMMARY_COLUMNS, write_friction_table
from rotrack.calibration.simlogs import FrictionRunSpec, FrictionSimSpec, simulate_friction_logs

TOL = 0.03  # the brief: μ and k within 3 %


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    return simulate_friction_logs(tmp_path_factory.mktemp("friction"))


@pytest.fixture(scope="module")
def measured(session):
    return measure_friction(session.ft, session.tcp, pressure_log=session.pressure, runs=session.runs)


def test_columns(measured):
    runs, summary = measured
    assert tuple(runs.columns) == RUN_COLUMNS
    assert tuple(summary.columns) == SUMMARY_COLUMNS


def test_every_run_found_with_metadata(session, measured):
    runs, _ = measured
    truth = pd.DataFrame(session.truth["runs"])
    assert runs["run"].tolist() == truth["run"].tolist()
    for c in ("contact_area_cm2", "offset_mm"):
        np.testing.assert_allclose(runs[c], truth[c])
    assert runs["surface"].tolist() == truth["surface"].tolist()
    assert runs["offset_axis"].tolist() == truth["offset_axis"].tolist()
    np.testing.assert_allclose(runs["pressure_level_bar"], truth["pressure_bar"])
    np.testing.assert_allclose(runs["travel_mm"], 30.0, atol=0.1)
    np.testing.assert_allclose(runs["speed_mm_per_s"], 2.0, rtol=0.02)


def test_mu_and_k_per_run_within_3_percent(session, measured):
    runs, _ = measured
    truth = pd.DataFrame(session.truth["runs"])
    assert np.max(np.abs(runs["mu"] / truth["mu"] - 1)) < TOL
    assert np.max(np.abs(runs["k_y_N_per_mm"] / truth["k_y_N_per_mm"] - 1)) < TOL
    # phases are ordered: stick window < break < sliding
    assert (runs["stick_end_mm"] < runs["break_mm"]).all()
    assert (runs["break_mm"] <= runs["slide_start_mm"]).all()


def test_summary_mean_min_max(session, measured):
    runs, summary = measured
    assert len(summary) == len(session.truth["sets"])
    assert (summary["n_runs"] == 3).all()
    for s in session.truth["sets"]:
        row = summary[(summary["surface"] == s["surface"]) & (summary["offset_axis"] == s["offset_axis"])
                      & np.isclose(summary["offset_mm"], s["offset_mm"])
                      & np.isclose(summary["pressure_bar"], s["pressure_bar"])]
        assert len(row) == 1
        row = row.iloc[0]
        assert abs(row["mu"] / s["mu_runs_mean"] - 1) < TOL
        assert abs(row["k_y_N_per_mm"] / s["k_y_runs_mean"] - 1) < TOL
        mine = runs[runs["run"].isin(s["runs"])]
        assert row["mu_min"] == mine["mu"].min() and row["mu_max"] == mine["mu"].max()
        assert row["mu_min"] <= row["mu"] <= row["mu_max"]


def test_without_run_table_all_runs_are_repeats(session):
    runs, summary = measure_friction(session.ft, session.tcp, pressure_log=0.8)
    assert len(summary) == 1 and summary["n_runs"].iat[0] == len(session.truth["runs"])
    assert (runs["surface"] == "").all() and runs["contact_area_cm2"].isna().all()
    assert summary["pressure_bar"].iat[0] == 0.8


def test_write_tables_and_plot(measured, tmp_path):
    runs, summary = measured
    write_friction_table(summary, tmp_path / "summary.csv")
    write_friction_table(runs, tmp_path / "runs.csv")
    back = pd.read_csv(tmp_path / "summary.csv")
    assert tuple(back.columns) == SUMMARY_COLUMNS
    np.testing.assert_allclose(back["mu"], summary["mu"], rtol=1e-5)
    out = plot_friction(summary, tmp_path / "mu.png")
    assert mpimg.imread(out).shape[2] in (3, 4)
    with pytest.raises(InputError, match="not a friction table"):
        write_friction_table(summary.drop(columns="mu"), tmp_path / "x.csv")
    with pytest.raises(InputError, match=r"no column 'mu_max'"):
        plot_friction(summary.drop(columns="mu_max"), tmp_path / "y.png")


def test_friction_figure_shows_mu_per_parameter_set(measured):
    """One series per parameter set with the summary's μ over pressure, its min..max drawn, the reference line,
    axis labels with units."""
    _, summary = measured
    fig = friction_figure(summary, reference_mu=0.6)
    (ax,) = fig.axes
    assert ax.get_xlabel() == "pressure [bar]" and "f_t/f_n" in ax.get_ylabel()
    series = legend_series(ax)
    ref = series.pop("reference μ = 0.6")
    np.testing.assert_allclose(ref[1], [0.6, 0.6])
    keys = ["surface", "contact_area_cm2", "offset_axis", "offset_mm"]
    groups = list(summary.groupby(keys, dropna=False, sort=True))
    assert len(series) == len(groups) == 3       # ordinary x-offset 0 (3 pressures), high, z-offset 10
    drawn = drawn_y_values(ax)
    for (_, g), (label, (x, y)) in zip(groups, series.items()):
        g = g.sort_values("pressure_bar")
        np.testing.assert_allclose(x, g["pressure_bar"], err_msg=label)
        np.testing.assert_allclose(y, g["mu"], err_msg=label)
        for v in (*g["mu_min"], *g["mu_max"]):        # the spread of the repeats is drawn
            assert has_value(drawn, v), (label, v)
    assert "high" in "".join(series) and "offset 10 mm" in "".join(series)
    assert "reference μ" not in "".join(legend_series(friction_figure(summary).axes[0]))


def test_analyse_run_on_clean_curve():
    d = np.linspace(0, 30, 2000)
    fn = np.full_like(d, 4.0)
    ft = np.minimum(0.5 * d, 0.6 * 4.0)
    r = analyse_run(d, ft, fn)
    assert abs(r.mu - 0.6) < 1e-3 and abs(r.k_y_N_per_mm - 0.5) < 1e-3
    assert abs(r.break_mm - 4.8) < 0.05


# --------------------------------------------------------------------------- #
# bad input


def test_run_that_never_slides(tmp_path):
    spec = FrictionSimSpec(runs=(FrictionRunSpec(0.8, repeats=1), FrictionRunSpec(0.8, repeats=1, slides=False)))
    s = simulate_friction_logs(tmp_path, spec)
    with pytest.raises(InputError) as e:
        measure_friction(s.ft, s.tcp, pressure_log=s.pressure)
    msg = str(e.value)
    assert "\n" not in msg
    assert re.match(r"run 2 in .*ft\.tsv never slides: f_t/f_n keeps rising", msg)


def test_no_slides(session):
    with pytest.raises(InputError, match=r"no slides found in .*rtde\.csv: the TCP never moves along \+y at 5 mm/s"):
        measure_friction(session.ft, session.tcp, params=FrictionParams(slide_speed_mm_s=5.0))


def test_wrong_sign(session):
    with pytest.raises(InputError, match=r"run 1 in .*: f_t/f_n is -0\.\d+ .*set tangential_sign = -1\?"):
        measure_friction(session.ft, session.tcp, params=FrictionParams(tangential_sign=-1))


def test_missing_channel(session, tmp_path):
    ft = session.ft.read().drop(columns="fz_N")
    ft.attrs["source"] = "ft.tsv"
    with pytest.raises(InputError, match=r"ft\.tsv: no column 'fz_N' \(F/T channel fz\); the columns are 'log_time_s'"):
        measure_friction(ft, session.tcp)


def test_run_table_mismatch(session, tmp_path):
    p = tmp_path / "runs.csv"
    pd.read_csv(session.runs).iloc[:-1].to_csv(p, index=False)
    with pytest.raises(InputError, match=r"runs\.csv: the run table lists 14 runs \(1\.\.14\) but .*rtde\.csv has 15 slides"):
        measure_friction(session.ft, session.tcp, runs=p)
    p.write_text("Run,surface\n1,high\n")
    with pytest.raises(InputError, match=r"runs\.csv: no column 'run' \(run number\); the columns are 'Run', 'surface'"):
        read_friction_runs(p)
    p.write_text("run,surface\n1.5,high\n")
    with pytest.raises(InputError, match=r"runs\.csv: line 2, column 'run': 1\.5 is not a run number"):
        read_friction_runs(p)


def test_clock_not_shifted(session):
    tcp = dataclasses.replace(session.tcp, time_offset_s=0.0)
    with pytest.raises(InputError, match=r"run 1 in .*: only 0 F/T samples during the slide; check the clocks"):
        measure_friction(session.ft, tcp)


def test_find_slides_counts(session):
    s = find_slides(session.tcp.read())
    assert len(s) == len(session.truth["runs"])


def test_bad_params():
    with pytest.raises(InputError, match=r"FrictionParams\.normal_channels"):
        FrictionParams(normal_channels=("fy",))
    with pytest.raises(InputError, match=r"FrictionParams\.stick_fraction = 1\.5 is invalid: expected a finite number > 0 and < 1"):
        FrictionParams(stick_fraction=1.5)
