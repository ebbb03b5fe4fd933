"""calibration.fingers on small real CSV finger tables with known linear laws."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rotrack.errors import InputError
from rotrack.calibration.fingers import (
    FingerCurve,
    finger_params_at,
    predicted_onset_pressure,
    read_finger_table,
)

HEADER = ("offset_mm,pressure_bar,preload_N,k_x_N_per_mm,k_y_N_per_mm,k_z_N_per_mm,"
          "preload_spread_N,k_x_spread_N_per_mm,k_y_spread_N_per_mm,k_z_spread_N_per_mm,"
          "n_pauses,n_x,n_y,n_z")
OFFSETS = (10.0, 20.0)
PRESSURES = (0.0, 0.5, 1.0, 1.5, 2.0)


# the table's laws (exactly linear in P and in the offset o)
def f_p(o, p):
    return 4.0 * p + 0.1 * o


def k_x(o, p):
    return 0.1 + 0.05 * p + 0.002 * o


def k_y(o, p):
    return 0.5 + 0.2 * p + 0.01 * o


def k_z(o, p):
    return 0.2 + 0.1 * p


def table_text(rows=None, header=HEADER):
    if rows is None:
        rows = []
        for o in OFFSETS:
            for p in PRESSURES:
                rows.append(f"{o:g},{p:g},{f_p(o, p):.6g},{k_x(o, p):.6g},{k_y(o, p):.6g},{k_z(o, p):.6g},"
                            f"0.05,0.01,,0.02,3,12,12,12")
    return header + "\n" + "\n".join(rows) + "\n"


@pytest.fixture
def table(tmp_path):
    p = tmp_path / "fingers.csv"
    p.write_text(table_text(), encoding="utf-8")
    return p


def write(tmp_path, text, name="bad.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


# --------------------------------------------------------------------------
# reading


def test_read_table_columns_types_and_order(table):
    df = read_finger_table(table)
    assert len(df) == 10
    assert list(df.columns[:6]) == ["offset_mm", "pressure_bar", "preload_N",
                                    "k_x_N_per_mm", "k_y_N_per_mm", "k_z_N_per_mm"]
    assert all(df[c].dtype == np.float64 for c in df.columns)
    assert df["k_y_spread_N_per_mm"].isna().all()  # empty optional cells are NaN
    assert df["n_pauses"].eq(3).all()
    assert df.index.name == "line" and df.index[0] == 2
    assert df.attrs["source"] == str(table)


def test_read_table_sorts_and_accepts_required_columns_only(tmp_path):
    rows = ["20,1,5,0.2,0.9,0.3", "10,1,5,0.2,0.8,0.3", "10,0,1,0.1,0.6,0.2"]
    p = write(tmp_path, "# made by hand\n" + table_text(rows, HEADER.split(",preload_spread_N")[0]))
    df = read_finger_table(p)
    assert df["offset_mm"].tolist() == [10, 10, 20]
    assert df["pressure_bar"].tolist() == [0, 1, 1]
    assert df.index.tolist() == [5, 4, 3]  # file lines kept


def test_missing_column_lists_existing_ones(tmp_path):
    p = write(tmp_path, "offset_mm,pressure_bar,preload_N,k_x_N_per_mm,k_y_N_per_mm\n10,0,1,0.1,0.5\n")
    with pytest.raises(InputError) as e:
        read_finger_table(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}: missing column(s) 'k_z_N_per_mm'")
    assert "'offset_mm', 'pressure_bar', 'preload_N', 'k_x_N_per_mm', 'k_y_N_per_mm'" in msg
    assert "\n" not in msg


def test_non_numeric_cell_names_line_and_column(tmp_path):
    rows = ["10,0,1,0.1,0.5,0.2", "10,0.5,3,0.1,abc,0.2"]
    p = write(tmp_path, table_text(rows, HEADER.split(",preload_spread_N")[0]))
    with pytest.raises(InputError, match=r"bad\.csv: line 3, column 'k_y_N_per_mm': 'abc' is not a number"):
        read_finger_table(p)


def test_missing_required_value(tmp_path):
    rows = ["10,0,,0.1,0.5,0.2"]
    p = write(tmp_path, table_text(rows, HEADER.split(",preload_spread_N")[0]))
    with pytest.raises(InputError, match=r"line 2, column 'preload_N': missing value \(empty\)"):
        read_finger_table(p)


def test_no_rows(tmp_path):
    p = write(tmp_path, HEADER + "\n")
    with pytest.raises(InputError, match=r"bad\.csv: no data rows"):
        read_finger_table(p)


def test_duplicate_offset_pressure(tmp_path):
    rows = ["10,0,1,0.1,0.5,0.2", "10,0.5,3,0.1,0.6,0.2", "10,0.50,3.1,0.1,0.6,0.2"]
    p = write(tmp_path, table_text(rows, HEADER.split(",preload_spread_N")[0]))
    with pytest.raises(InputError, match=r"bad\.csv: lines 3, 4: duplicate \(offset_mm, pressure_bar\) = \(10, 0\.5\)"):
        read_finger_table(p)


def test_count_must_be_a_whole_number(tmp_path):
    rows = ["10,0,1,0.1,0.5,0.2,,,,,3,2,2,2", "10,0.5,3,0.1,0.6,0.25,,,,,3,1.5,2,2"]
    with pytest.raises(InputError, match=r"bad\.csv: line 3, column 'n_x': 1\.5 is not a count \(a whole number >= 0\)$"):
        read_finger_table(write(tmp_path, table_text(rows)))


def test_negative_stiffness(tmp_path):
    rows = ["10,0,1,0.1,0.5,0.2", "10,0.5,3,-0.1,0.6,0.2"]
    p = write(tmp_path, table_text(rows, HEADER.split(",preload_spread_N")[0]))
    with pytest.raises(InputError, match=r"line 3, column 'k_x_N_per_mm': negative stiffness -0\.1"):
        read_finger_table(p)


def test_missing_and_empty_file(tmp_path):
    with pytest.raises(InputError, match="nope.csv"):
        read_finger_table(tmp_path / "nope.csv")
    with pytest.raises(InputError, match="empty file"):
        read_finger_table(write(tmp_path, ""))


# --------------------------------------------------------------------------
# curves


@pytest.mark.parametrize("offset", [10.0, 20.0])
def test_curve_at_table_offset_interpolates_pressure(table, offset):
    df = read_finger_table(table)
    c = FingerCurve.from_table(df, offset_mm=offset, axis="x")
    assert c.offsets_used_mm == (offset,)
    p = np.array([0.0, 0.25, 0.8, 1.5, 1.99, 2.0])
    np.testing.assert_allclose(c.preload_N(p), f_p(offset, p), rtol=1e-12)
    np.testing.assert_allclose(c.k_n(p), k_y(offset, p), rtol=1e-12)
    np.testing.assert_allclose(c.k_t(p), k_z(offset, p), rtol=1e-12)
    assert isinstance(c.k_n(0.8), float)
    assert c.k_n(0.8) == pytest.approx(0.5 + 0.16 + 0.01 * offset)


def test_axis_mapping(table):
    df = read_finger_table(table)
    cx = FingerCurve.from_table(df, offset_mm=10, axis="x")
    cz = FingerCurve.from_table(df, offset_mm=10, axis="z")
    # about x: k_n = k_y, k_t = k_z; about z: k_n = k_y, k_t = k_x
    assert cx.k_n(1.0) == pytest.approx(k_y(10, 1.0)) == pytest.approx(0.8)
    assert cx.k_t(1.0) == pytest.approx(k_z(10, 1.0)) == pytest.approx(0.3)
    assert cz.k_n(1.0) == pytest.approx(0.8)
    assert cz.k_t(1.0) == pytest.approx(k_x(10, 1.0)) == pytest.approx(0.17)
    assert cz.preload_N(1.0) == pytest.approx(5.0)
    with pytest.raises(InputError, match="axis: got 'y', expected 'x' or 'z'"):
        FingerCurve.from_table(df, offset_mm=10, axis="y")


def test_offset_interpolation(table):
    df = read_finger_table(table)
    c = FingerCurve.from_table(df, offset_mm=12.5, axis="z")
    assert c.offsets_used_mm == (10.0, 20.0)
    p = np.array([0.0, 0.3, 1.0, 1.75, 2.0])
    np.testing.assert_allclose(c.preload_N(p), f_p(12.5, p), rtol=1e-12)  # 4 P + 1.25
    np.testing.assert_allclose(c.k_n(p), k_y(12.5, p), rtol=1e-12)
    np.testing.assert_allclose(c.k_t(p), k_x(12.5, p), rtol=1e-12)
    assert c.preload_N(0.3) == pytest.approx(2.45)
    assert c.k_n(1.0) == pytest.approx(0.825)


def test_offset_interpolation_on_different_pressure_grids(tmp_path):
    # offset 0: P 0..2; offset 10: P 0.5..3 -> common range 0.5..2, union grid
    rows = ["0,0,0,1,1,1", "0,2,4,1,3,1", "10,0.5,2,1,1,1", "10,3,7,1,6,1"]
    p = write(tmp_path, table_text(rows, HEADER.split(",preload_spread_N")[0]))
    c = FingerCurve.from_table(read_finger_table(p), offset_mm=5, axis="x")
    assert c.pressures_bar == (0.5, 2.0)
    # preload: 2 P at offset 0, 2 P + 1 at offset 10 -> 2 P + 0.5
    assert c.preload_N(1.0) == pytest.approx(2.5)
    assert math.isnan(c.preload_N(0.4))


def test_no_extrapolation_nan_and_offset_refusal(table):
    df = read_finger_table(table)
    c = FingerCurve.from_table(df, offset_mm=15, axis="x")
    out = c.k_t([-0.1, 0.0, 2.0, 2.01])
    assert np.isnan(out[0]) and np.isnan(out[3]) and np.isfinite(out[1:3]).all()
    assert math.isnan(c.preload_N(3.0))
    assert (c.pressure_min_bar, c.pressure_max_bar) == (0.0, 2.0)
    for off in (5.0, 20.5):
        with pytest.raises(InputError, match=r"fingers\.csv: offset_mm = .* mm is outside the table's offsets 10\.\.20 mm"):
            FingerCurve.from_table(df, offset_mm=off, axis="x")


# --------------------------------------------------------------------------
# predictions


def test_predicted_onset_pressure_hand_root(table):
    df = read_finger_table(table)
    # g(P) = f_p - k_z r = 4 P + 0.1 o - (0.2 + 0.1 P) 20 = 2 P + 0.1 o - 4
    for off, root in ((10.0, 1.5), (20.0, 1.0), (15.0, 1.25)):
        c = FingerCurve.from_table(df, offset_mm=off, axis="x")
        assert predicted_onset_pressure(c, radius_mm=20.0) == pytest.approx(root, abs=1e-9)
    # about z: k_t = k_x; g = 4 P + 1 - (0.12 + 0.05 P) 40 = 2 P - 3.8 at o = 10
    cz = FingerCurve.from_table(df, offset_mm=10, axis="z")
    assert predicted_onset_pressure(cz, radius_mm=40.0) == pytest.approx(1.9, abs=1e-9)


def test_predicted_onset_none_or_at_lowest_pressure(table):
    df = read_finger_table(table)
    c = FingerCurve.from_table(df, offset_mm=10, axis="x")
    # r = 30: g = 4 P + 1 - 6 - 3 P = P - 5 < 0 on 0..2
    assert predicted_onset_pressure(c, radius_mm=30.0) is None
    # r = 1: g = 4 P + 1 - 0.2 - 0.1 P > 0 at P = 0 already
    assert predicted_onset_pressure(c, radius_mm=1.0) == 0.0
    with pytest.raises(InputError, match="radius_mm"):
        predicted_onset_pressure(c, radius_mm=0)


def test_finger_params_at(table):
    df = read_finger_table(table)
    c = FingerCurve.from_table(df, offset_mm=15, axis="x")
    pt = finger_params_at(c, 1.2, mu=0.5, radius_mm=25.0)
    assert pt.k_n_N_per_mm == pytest.approx(0.5 + 0.24 + 0.15)
    assert pt.k_t_N_per_mm == pytest.approx(0.32)
    assert pt.preload_N == pytest.approx(6.3)
    assert all(type(v) is float for v in pt)
    assert pt.params_kwargs() == {"k_n_N_per_mm": pt.k_n_N_per_mm, "k_t_N_per_mm": pt.k_t_N_per_mm,
                                  "mu": 0.5, "radius_mm": 25.0}
    with pytest.raises(InputError, match=r"pressure 2\.5 bar is outside the finger table's pressure range 0\.\.2 bar"):
        finger_params_at(c, 2.5, mu=0.5, radius_mm=25.0)
    with pytest.raises(InputError, match="mu"):
        finger_params_at(c, 1.0, mu=-1, radius_mm=25.0)


def test_onset_matches_model_instability_preload(table):
    from rotrack.model import FingerParams, instability_preload

    c = FingerCurve.from_table(read_finger_table(table), offset_mm=15, axis="x")
    p_on = predicted_onset_pressure(c, radius_mm=20.0)
    pt = finger_params_at(c, p_on, mu=0.4, radius_mm=20.0)
    fp = FingerParams(**pt.params_kwargs())
    assert pt.preload_N == pytest.approx(instability_preload(fp), abs=1e-9)  # f_p = k_t r at onset
    assert pt.finger_params() == fp
    # the curve's f_p^i(P) is the model's k_t r: 20 (0.2 + 0.1 P) at offset 15 about x
    P = np.array([0.0, 0.5, 2.0, 2.5])
    np.testing.assert_allclose(c.instability_preload_N(P, radius_mm=20.0), [4.0, 5.0, 8.0, np.nan], rtol=1e-12)
    assert c.instability_preload_N(p_on, radius_mm=20.0) == pytest.approx(pt.preload_N, abs=1e-9)


def test_empty_stiffness_allowed_unless_the_axis_needs_it(tmp_path):
    # no move along x at (10, 0.5): k_x empty, n_x = 0 -- fine about x, refused about z
    rows = ["10,0,1,0.1,0.5,0.2,,,,,3,2,2,2", "10,0.5,3,,0.6,0.25,,,,,3,0,2,2"]
    p = write(tmp_path, table_text(rows))
    df = read_finger_table(p)
    assert math.isnan(df["k_x_N_per_mm"].iloc[1])
    cx = FingerCurve.from_table(df, offset_mm=10, axis="x")
    assert cx.k_t(0.25) == pytest.approx(0.225)
    with pytest.raises(InputError, match=r"bad\.csv: line 3: k_x_N_per_mm is missing at offset 10 mm, pressure 0\.5 bar; rotation about z"):
        FingerCurve.from_table(df, offset_mm=10, axis="z")
    # an empty stiffness with a count > 0 is a broken table
    rows[1] = "10,0.5,3,,0.6,0.25,,,,,3,1,2,2"
    with pytest.raises(InputError, match=r"line 3, column 'k_x_N_per_mm': missing value although n_x > 0"):
        read_finger_table(write(tmp_path, table_text(rows)))
