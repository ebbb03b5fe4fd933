"""The friction summary as a calibration input: read back and looked up by grip condition (issue 9 §4).

The table comes from a generated friction session with known μ and stick
stiffness per parameter set (calibration.simlogs), measured and written by
the same functions ``rotrack calibrate friction`` calls.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd
import pytest

from rotrack.calibration.friction import measure_friction
from rotrack.calibration.frictiontable import (
    SUMMARY_COLUMNS,
    FrictionValue,
    friction_for,
    read_friction_table,
    write_friction_table,
)
from rotrack.calibration.simlogs import simulate_friction_logs
from rotrack.errors import InputError

TOL = 0.03  # μ and k within 3 % of the generated truth (as in test_friction)


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    return simulate_friction_logs(tmp_path_factory.mktemp("friction"))


@pytest.fixture(scope="module")
def files(session, tmp_path_factory):
    runs, summary = measure_friction(session.ft, session.tcp, pressure_log=session.pressure, runs=session.runs)
    out = tmp_path_factory.mktemp("out")
    write_friction_table(summary, out / "friction.csv")
    write_friction_table(runs, out / "friction_runs.csv")
    return out, summary


def _set(session, **keys):
    (s,) = [s for s in session.truth["sets"] if all(s[k] == v for k, v in keys.items())]
    return s


def one_line(exc) -> str:
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def test_read_back_equals_the_measured_summary(files):
    out, summary = files
    back = read_friction_table(out / "friction.csv")
    assert tuple(back.columns) == SUMMARY_COLUMNS
    assert back["n_runs"].dtype == np.int64 and back["surface"].tolist() == summary["surface"].tolist()
    for c in ("mu", "mu_min", "mu_max", "k_y_N_per_mm", "pressure_bar", "offset_mm"):
        np.testing.assert_allclose(back[c], summary[c], rtol=1e-5)
    assert back.attrs["lines"].tolist() == list(range(2, 2 + len(summary)))


@pytest.mark.parametrize("keys, sel", [
    ({"surface": "high", "pressure_bar": 0.8}, {"surface": "high", "pressure_bar": 0.8}),
    ({"surface": "ordinary", "pressure_bar": 1.2}, {"surface": "ordinary", "pressure_bar": 1.21}),
    ({"offset_axis": "z", "offset_mm": 10.0}, {"offset_axis": "z"}),
])
def test_friction_for_gives_the_condition_s_mu_and_stick_stiffness(session, files, keys, sel):
    out, summary = files
    v = friction_for(out / "friction.csv", **sel)
    truth = _set(session, **keys)
    assert isinstance(v, FrictionValue) and not v.interpolated and v.n_runs == 3
    assert abs(v.mu / truth["mu_runs_mean"] - 1) < TOL
    assert abs(v.k_y_N_per_mm / truth["k_y_runs_mean"] - 1) < TOL
    assert v.mu_min <= v.mu <= v.mu_max and v.k_y_min_N_per_mm <= v.k_y_N_per_mm <= v.k_y_max_N_per_mm
    row = summary.iloc[v.lines[0] - 2]  # the row of the file line it names
    assert v.mu == pytest.approx(row["mu"], rel=1e-5) and v.mu_max == pytest.approx(row["mu_max"], rel=1e-5)
    assert v.surface == row["surface"] and v.pressure_bar == pytest.approx(row["pressure_bar"])
    assert re.fullmatch(r"mu = 0\.\d+ \(0\.\d+\.\.0\.\d+, 3 runs\) from .*friction\.csv line \d+ \(.*\)", v.describe())


def test_a_condition_matching_several_rows_names_what_tells_them_apart(files):
    out, _ = files
    with pytest.raises(InputError) as e:
        friction_for(out / "friction.csv", surface="ordinary", pressure_bar=0.8)
    assert re.fullmatch(r".*friction\.csv: 2 rows match surface = 'ordinary', pressure_bar = 0\.8; they differ in "
                        r"offset_axis \('x', 'z'\) and offset_mm \(0, 10\): give offset_axis and offset_mm to choose one",
                        one_line(e))
    v = friction_for(out / "friction.csv", surface="ordinary", pressure_bar=0.8, offset_mm=0)
    assert v.offset_axis == "x"
    with pytest.raises(InputError, match=r"5 rows and no condition given; they differ in surface .*pressure_bar \(0\.4, 0\.8, 1\.2\)"):
        friction_for(out / "friction.csv")


def test_no_matching_row_is_one_line_listing_what_the_table_has(files):
    out, _ = files
    with pytest.raises(InputError) as e:
        friction_for(out / "friction.csv", surface="rough")
    assert re.fullmatch(r".*friction\.csv: no row with surface = 'rough'; the table has surface 'high', 'ordinary'",
                        one_line(e))
    with pytest.raises(InputError) as e:
        friction_for(out / "friction.csv", surface="high", offset_mm=10)
    assert one_line(e).endswith("no row with surface = 'high', offset_mm = 10; the table has offset_mm 0 where surface = 'high'")
    with pytest.raises(InputError) as e:
        friction_for(out / "friction.csv", surface="high", pressure_bar=1.0)
    assert re.search(r"no row with surface = 'high', pressure_bar = 1 \(± 0\.05 bar\); its pressures are 0\.8 bar", one_line(e))


def test_interpolation_in_pressure_within_one_parameter_set(files):
    out, summary = files
    sel = dict(surface="ordinary", offset_axis="x")
    v = friction_for(out / "friction.csv", pressure_bar=0.9, interpolate=True, **sel)
    lo = friction_for(out / "friction.csv", pressure_bar=0.8, **sel)
    hi = friction_for(out / "friction.csv", pressure_bar=1.2, **sel)
    assert v.interpolated and v.pressure_bar == 0.9 and v.lines == (lo.lines[0], hi.lines[0])
    assert v.mu == pytest.approx(0.75 * lo.mu + 0.25 * hi.mu, rel=1e-12)
    assert v.k_y_N_per_mm == pytest.approx(0.75 * lo.k_y_N_per_mm + 0.25 * hi.k_y_N_per_mm, rel=1e-12)
    assert "interpolated" in v.describe()
    with pytest.raises(InputError, match=r"pressure_bar = 1\.5 is outside the pressures 0\.4, 0\.8, 1\.2 bar .*no extrapolation"):
        friction_for(out / "friction.csv", pressure_bar=1.5, interpolate=True, **sel)
    with pytest.raises(InputError, match=r"they differ in offset_axis"):  # two parameter sets: no interpolation across them
        friction_for(out / "friction.csv", surface="ordinary", pressure_bar=0.9, interpolate=True)


def test_table_without_run_metadata(session, tmp_path):
    _, summary = measure_friction(session.ft, session.tcp, pressure_log=0.8)  # no run table: one set, no surface
    write_friction_table(summary, tmp_path / "f.csv")
    v = friction_for(tmp_path / "f.csv")
    assert v.n_runs == 15 and v.surface == "" and math.isnan(v.offset_mm) and v.pressure_bar == 0.8
    assert friction_for(tmp_path / "f.csv", pressure_bar=0.8).mu == v.mu
    with pytest.raises(InputError) as e:
        friction_for(tmp_path / "f.csv", surface="high")
    assert re.search(r"f\.csv: cannot select surface = 'high': column 'surface' is empty in every row", one_line(e))


def test_hand_made_minimal_table(tmp_path):
    p = tmp_path / "mu.csv"
    p.write_text("# measured by hand, 2026-01-12\nsurface,pressure_bar,mu\nhigh,0.8,0.9\nordinary,0.8,0.6\n")
    v = friction_for(p, surface="ordinary")
    assert (v.mu, v.mu_min, v.mu_max, v.n_runs, v.lines) == (0.6, 0.6, 0.6, 1, (4,))
    assert math.isnan(v.k_y_N_per_mm) and math.isnan(v.contact_area_cm2) and v.offset_axis == ""


@pytest.mark.parametrize("text, message", [
    ("surface,mu_max\nhigh,0.9\n", r"no column 'mu' \(friction coefficient\); the columns are 'surface', 'mu_max'"),
    ("surface,mu,mu_min,mu_max\nhigh,0.9,0.95,1.0\n", r"line 2, column 'mu_min': 0\.95 is invalid: expected at most mu"),
    ("surface,mu\nhigh,-0.1\n", r"line 2, column 'mu': -0\.1 is invalid: expected a friction coefficient >= 0"),
    ("surface,mu\nhigh,abc\n", r"line 2, column 'mu': 'abc' is not a number"),
    ("surface,mu,n_runs\nhigh,0.9,1.5\n", r"line 2, column 'n_runs': 1\.5 is invalid: expected a whole number >= 1"),
    ("offset_axis,mu\nw,0.9\n", r"line 2, column 'offset_axis': 'w' is invalid: expected 'x', 'y', 'z' or empty"),
    ("surface,pressure_bar,mu\nhigh,0.8,0.9\nlow,0.8,0.5\nhigh,0.80,0.8\n",
     r"lines 2, 4: the same parameter set \(surface = 'high', pressure_bar = 0\.8\) appears more than once"),
    ("run,surface,mu\n1,high,0.9\n", r"this is the per-run friction table \(column 'run'\); give the summary"),
])
def test_reader_errors_are_one_line_naming_file_line_and_column(tmp_path, text, message):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InputError) as e:
        read_friction_table(p)
    msg = one_line(e)
    assert msg.startswith(f"{p}: ") and re.search(message, msg), msg


def test_the_per_run_file_written_beside_the_summary_is_refused(files):
    out, _ = files
    with pytest.raises(InputError, match="per-run friction table"):
        friction_for(out / "friction_runs.csv", surface="high")


def test_bad_arguments(files):
    out, summary = files
    with pytest.raises(InputError, match=r"offset_axis = 'w' is invalid: expected one of 'x', 'y', 'z'"):
        friction_for(out / "friction.csv", offset_axis="w")
    with pytest.raises(InputError, match=r"pressure_bar = -1 is invalid"):
        friction_for(out / "friction.csv", pressure_bar=-1)
    with pytest.raises(InputError, match=r"no column 'mu_max'"):
        friction_for(summary.drop(columns="mu_max"), surface="high")
    # a DataFrame works as well as a path
    assert friction_for(summary, surface="high").mu == pytest.approx(friction_for(out / "friction.csv", surface="high").mu, rel=1e-5)


def test_reading_leaves_the_file_untouched(files):
    out, _ = files
    before = (out / "friction.csv").read_bytes()
    friction_for(out / "friction.csv", surface="high")
    assert (out / "friction.csv").read_bytes() == before
    assert isinstance(read_friction_table(out / "friction.csv"), pd.DataFrame)
