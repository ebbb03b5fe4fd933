"""Finger stiffness from generated lab logs with known k (calibration.stiffness)."""

from __future__ import annotations

import dataclasses
import re

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.figures import plot_stiffness, stiffness_figure
from tests.helpers import legend_series
from rotrack.errors import InputError
from rotrack.calibration.simlogs import StiffnessSimSpec, simulate_stiffness_logs
from rotrack.calibration.fingertable import FINGER_TABLE_COLUMNS, read_finger_table, write_finger_table
from rotrack.calibration.sessions import TcpLogSpec, cluster_1d, read_tcp_log
from rotrack.calibration.stiffness import StiffnessParams, analyse_stiffness, measure_stiffness

TOL = 0.03  # the brief: k within 3 %


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    return simulate_stiffness_logs(tmp_path_factory.mktemp("stiffness"))


@pytest.fixture(scope="module")
def result(session):
    return analyse_stiffness(session.ft, session.tcp, session.pressure)


def _truth(session) -> pd.DataFrame:
    return pd.DataFrame(session.truth["rows"]).sort_values(["offset_mm", "pressure_bar"]).reset_index(drop=True)


def _worst(table, truth, col):
    return float(np.max(np.abs(table[col].to_numpy() / truth[col].to_numpy() - 1)))


# --------------------------------------------------------------------------- #
# recovery


def test_table_columns_exact(result):
    assert tuple(result.table.columns) == FINGER_TABLE_COLUMNS
    for c in ("n_pauses", "n_x", "n_y", "n_z"):
        assert result.table[c].dtype == np.int64
    for c in FINGER_TABLE_COLUMNS[:10]:
        assert result.table[c].dtype == np.float64


def test_groups_per_offset_and_pressure(session, result):
    truth = _truth(session)
    t = result.table
    assert list(zip(t["offset_mm"], t["pressure_bar"])) == list(zip(truth["offset_mm"], truth["pressure_bar"]))
    reps = StiffnessSimSpec().repeats
    assert (t[["n_x", "n_y", "n_z"]].to_numpy() == 2 * reps).all()
    assert (t["n_pauses"] == 1 + 6 * reps).all()  # the base pause + one after each move


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_k_recovered_within_3_percent(session, result, axis):
    col = f"k_{axis}_N_per_mm"
    assert _worst(result.table, _truth(session), col) < TOL


def test_preload_recovered(session, result):
    # preload is an absolute force: the slow F/T drift (amplitude 0.05 N) is in it
    err = np.abs(result.table["preload_N"].to_numpy() - _truth(session)["preload_N"].to_numpy())
    assert err.max() < StiffnessSimSpec().ft_drift_N + 0.01
    assert _worst(result.table, _truth(session), "preload_N") < TOL


def test_spreads_small_and_moves_signed(result):
    t = result.table
    for a in "xyz":
        assert (t[f"k_{a}_spread_N_per_mm"] < 0.02 * t[f"k_{a}_N_per_mm"]).all()
    m = result.moves
    assert set(m["axis"]) == {"x", "y", "z"}
    assert (m["displacement_mm"] > 0).sum() == (m["displacement_mm"] < 0).sum()  # out and back
    assert (m["k_N_per_mm"] > 0).all()


def test_pressureless_pauses_are_not_rows(result):
    # the 0 bar pauses between offsets have no moves: not in the table
    p = result.pauses
    assert (p.loc[p["usable"], "pressure_level_bar"] == 0).any()
    assert (result.table["pressure_bar"] > 0).all()


def test_offsets_from_origin_and_sign(session, result):
    z0 = session.truth["base_mm"][2]
    t = measure_stiffness(session.ft, session.tcp, session.pressure,
                          params=StiffnessParams(offset_origin_mm=z0 + 20.0, offset_sign=-1))
    assert sorted(t["offset_mm"].unique()) == [0.0, 10.0, 20.0]
    assert result.warnings == ()  # the right axis: one base position per row


@pytest.mark.parametrize("axis", ["x", "y"])
def test_offsets_detected_along_the_wrong_axis_are_refused(session, axis):
    # the offsets are 10 mm apart along z: detecting them along x or y would merge the
    # 9 (offset, pressure) conditions into 3 rows with averaged stiffness
    with pytest.raises(InputError) as e:
        measure_stiffness(session.ft, session.tcp, session.pressure, params=StiffnessParams(offset_axis=axis))
    msg = str(e.value)
    assert "\n" not in msg
    assert re.search(rf"rtde\.csv: StiffnessParams\.offset_axis = '{axis}' merges positions that differ along z: "
                     r"3 of 3 rows .* at 3 positions along z \(210, 220, 230 mm; .*set offset_axis = 'z'", msg)


def test_offsets_along_y_found_and_named(tmp_path):
    s = simulate_stiffness_logs(tmp_path, StiffnessSimSpec(offset_axis="y", offsets_mm=(0.0, 15.0), seed=3))
    with pytest.raises(InputError, match=r"differ along y: .* at 2 positions along y \(-135, -120 mm; "):
        measure_stiffness(s.ft, s.tcp, s.pressure)  # default offset_axis = "z"
    t = measure_stiffness(s.ft, s.tcp, s.pressure, params=StiffnessParams(offset_axis="y"))
    assert sorted(t["offset_mm"].unique()) == [0.0, 15.0] and len(t) == 6


def test_constant_offset_merging_positions_warns(session):
    with pytest.warns(UserWarning) as rec:
        t = measure_stiffness(session.ft, session.tcp, session.pressure, params=StiffnessParams(offset_mm=7.5))
    assert t["offset_mm"].unique().tolist() == [7.5]
    assert len(t) == 3  # 3 pressures; the three offsets are merged, as asked -- but not silently
    (w,) = rec
    msg = str(w.message)
    assert "\n" not in msg
    assert re.search(r"offset_mm = 7\.5 for the whole log merges positions that differ along z: 3 of 3 rows", msg)


def test_run_table_span_holding_several_positions_warns(session, result):
    p = result.pauses
    one_span = pd.DataFrame({"start_s": [p["start_s"].min() - 1], "end_s": [p["end_s"].max() + 1], "offset_mm": [5.0]})
    one_span.attrs["source"] = "runs.csv"
    res = analyse_stiffness(session.ft, session.tcp, session.pressure, runs=one_span)
    assert len(res.table) == 3
    (msg,) = res.warnings
    assert re.search(r"the run table runs\.csv merges positions that differ along z: 3 of 3 rows", msg)


def test_run_table_gives_offset_and_pressure(session, result, tmp_path):
    # spans from the detected pauses: one run per offset, pressure from the table
    p = result.pauses[result.pauses["usable"] & (result.pauses["pressure_level_bar"] > 0)]
    rows = []
    for (o, lev), g in p.groupby(["offset_mm", "pressure_level_bar"]):
        rows.append({"start_s": g["start_s"].min() - 0.1, "end_s": g["end_s"].max() + 0.1,
                     "offset_mm": o + 100.0, "pressure_bar": lev})
    path = tmp_path / "runs.csv"
    pd.DataFrame(rows).to_csv(path, sep=";", index=False)
    t = measure_stiffness(session.ft, session.tcp, None, runs=path)
    truth = _truth(session)
    np.testing.assert_allclose(t["offset_mm"], truth["offset_mm"] + 100.0)
    np.testing.assert_allclose(t["pressure_bar"], truth["pressure_bar"])
    assert _worst(t, truth, "k_z_N_per_mm") < TOL


# --------------------------------------------------------------------------- #
# files


def test_finger_table_roundtrip(result, tmp_path):
    path = tmp_path / "finger.csv"
    write_finger_table(result.table, path)
    header = path.read_text().splitlines()[0]
    assert header == ",".join(FINGER_TABLE_COLUMNS)
    back = read_finger_table(path)
    assert tuple(back.columns) == FINGER_TABLE_COLUMNS
    np.testing.assert_allclose(back["k_y_N_per_mm"], result.table["k_y_N_per_mm"], rtol=1e-5)
    assert (back["n_x"].to_numpy() == result.table["n_x"].to_numpy()).all()  # index: the file line
    assert not list(tmp_path.glob(".*part*"))


def test_read_finger_table_errors(result, tmp_path):
    path = tmp_path / "finger.csv"
    write_finger_table(result.table, path)
    text = path.read_text()
    bad = tmp_path / "bad.csv"
    bad.write_text(text.replace("preload_N", "preload", 1))
    # one finger-table reader (rotrack.calibration.fingertable): the message lists the file's columns
    with pytest.raises(InputError, match=r"bad\.csv: missing column\(s\) 'preload_N' of the finger table; "
                                         r"the file has: 'offset_mm', 'pressure_bar', 'preload', "):
        read_finger_table(bad)
    lines = text.splitlines()
    lines.append(lines[1])
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"bad\.csv: lines \d+, \d+: duplicate \(offset_mm, pressure_bar\) = \(0, 0\.4\)"):
        read_finger_table(bad)
    cells = lines[1].split(",")
    cells[3] = ""
    bad.write_text("\n".join([lines[0], ",".join(cells)]) + "\n")
    with pytest.raises(InputError, match=r"line 2, column 'k_x_N_per_mm': missing value although n_x > 0"):
        read_finger_table(bad)
    with pytest.raises(InputError, match=r"folder does not exist"):
        write_finger_table(result.table, tmp_path / "nope" / "f.csv")


def test_stiffness_figure_shows_the_table(result, tmp_path):
    """Four panels (k_x, k_y, k_z, preload) with units, one series per offset carrying the table's values."""
    table = result.table
    fig = stiffness_figure(table, title="generated")
    axes = [ax for ax in fig.axes if ax.has_data()]
    assert len(axes) == 4
    for ax, col, unit in zip(axes, ("k_x_N_per_mm", "k_y_N_per_mm", "k_z_N_per_mm", "preload_N"),
                             ("[N/mm]", "[N/mm]", "[N/mm]", "[N]")):
        assert ax.get_ylabel().endswith(unit), ax.get_ylabel()
        series = legend_series(ax) if ax.get_legend_handles_labels()[1] else legend_series(axes[0])
        offsets = sorted(table["offset_mm"].unique())
        assert len(ax.containers) == len(offsets) == 3
        for o, cont in zip(offsets, ax.containers):
            g = table[table["offset_mm"] == o].sort_values("pressure_bar")
            np.testing.assert_allclose(cont[0].get_xdata(), g["pressure_bar"])
            np.testing.assert_allclose(cont[0].get_ydata(), g[col])
        assert set(series) == {f"offset {o:g} mm" for o in offsets}
    assert [ax.get_xlabel() for ax in axes[2:]] == ["pressure [bar]"] * 2
    assert fig._suptitle is not None and fig._suptitle.get_text() == "generated"
    out = plot_stiffness(table, tmp_path / "stiff.png", title="generated")
    assert mpimg.imread(out).shape[2] in (3, 4)
    with pytest.raises(InputError, match=r"must end in \.png"):
        plot_stiffness(table, tmp_path / "stiff.jpg")
    with pytest.raises(InputError, match=r"no column 'k_x_N_per_mm'"):
        stiffness_figure(table.drop(columns="k_x_N_per_mm"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stiff.png"]


def test_rtde_reader_units_and_clock(session):
    raw = read_tcp_log(session.tcp.path)
    shifted = session.tcp.read()
    np.testing.assert_allclose(shifted["log_time_s"] - raw["log_time_s"], session.truth["tcp_time_offset_s"])
    assert abs(raw["x_mm"].iloc[0] - session.truth["base_mm"][0]) < 0.02  # metres -> mm


# --------------------------------------------------------------------------- #
# bad input


def _rtde(path, t, xyz_mm):
    df = pd.DataFrame({"timestamp": t})
    for i in range(3):
        df[f"actual_TCP_pose_{i}"] = xyz_mm[:, i] / 1000.0
    df.to_csv(path, sep=" ", index=False)
    return path


def _ft(t, n):
    return pd.DataFrame({"log_time_s": t, "fx_N": np.zeros(n), "fy_N": -np.ones(n), "fz_N": np.zeros(n)})


def test_no_pauses(tmp_path):
    t = np.arange(0, 20, 0.008)
    xyz = np.column_stack([400 + 5 * t, np.zeros_like(t), np.zeros_like(t)])  # always moving at 5 mm/s
    path = _rtde(tmp_path / "moving.csv", t, xyz)
    with pytest.raises(InputError) as e:
        measure_stiffness(_ft(t, len(t)), TcpLogSpec(path), 0.8)
    msg = str(e.value)
    assert "\n" not in msg
    assert re.match(r"no pauses found in .*moving\.csv: the TCP never stands still for 0\.5 s", msg)


def test_no_moves(tmp_path):
    t = np.arange(0, 20, 0.008)
    xyz = np.column_stack([np.full_like(t, 400.0), np.zeros_like(t), np.zeros_like(t)])  # never moves
    path = _rtde(tmp_path / "still.csv", t, xyz)
    with pytest.raises(InputError, match=r"no moves found in .*still\.csv: no two consecutive pauses"):
        measure_stiffness(_ft(t, len(t)), TcpLogSpec(path), 0.8)


def test_missing_column_lists_columns(session, tmp_path):
    with pytest.raises(InputError) as e:
        measure_stiffness(session.ft, dataclasses.replace(session.tcp, y="actual_TCP_pose_9"), session.pressure)
    msg = str(e.value)
    assert "rtde.csv: no column 'actual_TCP_pose_9' (TCP y position); the columns are 'timestamp'" in msg
    assert "\n" not in msg
    with pytest.raises(InputError, match=r"ft\.tsv: no column 'Time' \(time\); the columns are 'Time \[s\]'"):
        measure_stiffness(dataclasses.replace(session.ft, time="Time"), session.tcp, session.pressure)


def test_wrong_clock_offset(session):
    tcp = dataclasses.replace(session.tcp, time_offset_s=0.0)  # robot clock left as is
    with pytest.raises(InputError, match=r"does not overlap the TCP log .*check time_offset_s"):
        measure_stiffness(session.ft, tcp, session.pressure)


def test_no_pressure_source(session):
    with pytest.raises(InputError, match=r"pressure_log: none given"):
        measure_stiffness(session.ft, session.tcp, None)


def test_bad_params():
    with pytest.raises(InputError, match=r"StiffnessParams\.offset_axis = 'w' is invalid: expected one of 'x', 'y', 'z'"):
        StiffnessParams(offset_axis="w")
    with pytest.raises(InputError, match=r"StiffnessParams\.still_speed_mm_s = -1 is invalid: expected a finite number > 0"):
        StiffnessParams(still_speed_mm_s=-1)
    with pytest.raises(InputError, match=r"StiffnessParams\.settle_s"):
        StiffnessParams(settle_s=0.6)
    with pytest.raises(InputError, match=r"StiffnessParams\.min_samples = 2\.5 is invalid: expected an integer >= 1"):
        StiffnessParams(min_samples=2.5)
    assert StiffnessParams(min_samples=12.0).min_samples == 12 and type(StiffnessParams(min_samples=12.0).min_samples) is int


def test_log_specs_fail_at_construction_naming_the_field():
    with pytest.raises(InputError, match=r"^TcpLogSpec\.unit = 'cm' is invalid: expected one of 'm', 'mm'$"):
        TcpLogSpec("rtde.csv", unit="cm")
    with pytest.raises(InputError, match=r"^TcpLogSpec\.time_offset_s = inf is invalid: expected a finite number \(s\)$"):
        TcpLogSpec("rtde.csv", time_offset_s=float("inf"))
    with pytest.raises(InputError, match=r"^TcpLogSpec\.fmt: expected a LogFormat, got str$"):
        TcpLogSpec("rtde.csv", fmt="\t")


def test_cluster_1d():
    lab = cluster_1d([0.4, 0.81, 0.0, np.nan, 0.79, 0.42], 0.05)
    assert lab.tolist() == [1, 2, 0, -1, 2, 1]
