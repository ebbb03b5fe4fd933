"""Grip optimisation (analysis/optimize.py) and max-pull experiments (calibration/pull.py)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from rotrack.model import FingerParams, slip_preload
from rotrack.analysis.optimize import (
    CANDIDATE_COLUMNS,
    compare_with_pull,
    format_recommendation,
    friction_mu,
    recommend_grip,
)
from rotrack.analysis.figures import figure_problems, plot_pull, pull_figure
from rotrack.errors import InputError
from rotrack.calibration.fingers import read_finger_table
from rotrack.calibration.pull import (
    PULL_SUMMARY_COLUMNS,
    PullParams,
    PullSession,
    load_pull,
    max_pull,
    pull_runs,
    read_pull_runs,
    read_pull_table,
    simulate_pull_logs,
    write_pull_table,
)

R, MU = 30.0, 0.5
A = 4.0  # preload = A * P, N/bar
KZ = {10.0: 0.1, 30.0: 0.2}  # k_t (rotation about x) per offset, N/mm
KY = 0.5


def finger_table(kz=KZ, pressures=(0.0, 0.5, 1.0, 1.5, 2.0)) -> pd.DataFrame:
    rows = [dict(offset_mm=o, pressure_bar=p, preload_N=A * p, k_x_N_per_mm=0.3, k_y_N_per_mm=KY, k_z_N_per_mm=k)
            for o, k in kz.items() for p in pressures]
    df = pd.DataFrame(rows)
    df.attrs["source"] = "fingers.csv"
    return df


# --------------------------------------------------------------------------
# recommendation
# --------------------------------------------------------------------------


def test_recommendation_is_hand_computed():
    # offset 10: limit 0.8 * 0.1 * 30 = 2.4 N -> P = 0.6 bar, C = 2 * 0.5 * 2.4 = 2.4 N
    # offset 30: limit 0.8 * 0.2 * 30 = 4.8 N -> P = 1.2 bar, C = 4.8 N  (the best)
    rec = recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x")
    assert rec.offset_mm == 30.0
    assert rec.pressure_bar == pytest.approx(1.2, abs=1e-12)
    assert rec.preload_N == pytest.approx(4.8)
    assert rec.capacity_N == pytest.approx(2 * MU * 4.8)
    assert rec.k_t_N_per_mm == pytest.approx(0.2) and rec.k_n_N_per_mm == pytest.approx(KY)
    assert rec.margin == 0.8 and rec.limited_by == "stability margin"
    per = rec.per_offset.set_index("offset_mm")
    assert per.loc[10.0, "pressure_bar"] == pytest.approx(0.6)
    assert per.loc[10.0, "capacity_N"] == pytest.approx(2.4)
    cand = rec.candidates
    assert tuple(cand.columns) == CANDIDATE_COLUMNS
    assert set(cand["offset_mm"]) == {10.0, 30.0}
    # the stable flag is exactly f_p <= 0.8 k_t r here (no rotation below k_t r)
    expect = cand["preload_N"] <= 0.8 * cand["k_t_N_per_mm"] * R + 1e-9
    assert (cand["stable"] == expect).all()
    assert (cand.loc[~cand["stable"], "reason"].str.contains("margin")).all()
    assert (cand.loc[cand["stable"], "reason"] == "").all()


def test_margin_binds():
    for margin, p_best in ((0.5, 0.75), (0.8, 1.2), (1.0, 1.5)):
        rec = recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x", margin=margin)
        assert rec.offset_mm == 30.0
        assert rec.pressure_bar == pytest.approx(p_best, abs=1e-12)
        assert rec.capacity_N == pytest.approx(2 * MU * A * p_best)
        assert rec.limit_N == pytest.approx(margin * 0.2 * R)
    # a weak finger everywhere: the table's top pressure is the limit, not the margin
    rec = recommend_grip(finger_table(kz={10.0: 1.0, 30.0: 0.9}), radius_mm=R, mu=MU, axis="x")
    assert rec.pressure_bar == 2.0 and rec.offset_mm == 10.0  # tie on capacity -> smaller utilisation
    assert rec.limited_by == "table pressure range"


def test_user_pressure_grid_and_interpolated_offset():
    rec = recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x", pressures=[0.5, 1.0, 1.5])
    assert (rec.offset_mm, rec.pressure_bar) == (30.0, 1.0)
    assert len(rec.candidates) == 6
    # offset 20 mm: k_t = 0.15 -> limit 3.6 N -> P = 0.9 bar
    rec = recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x", offsets=[20.0])
    assert rec.offset_mm == 20.0 and rec.pressure_bar == pytest.approx(0.9)


def test_rest_angle_beyond_slip_is_excluded():
    # margin 2 admits rotation (f_p up to 12 N at 30 mm); above the slip preload
    # f_p^s the rest angle is beyond the slip angle -> excluded; between k_t r and
    # f_p^s the object rests turned with f_n = k_t r cos(theta_r) < k_t r, so the
    # best is exactly at f_p = k_t r = 6 N (P = 1.5 bar).
    rec = recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x", margin=2.0)
    assert rec.offset_mm == 30.0 and rec.pressure_bar == pytest.approx(1.5)
    assert rec.capacity_N == pytest.approx(6.0)
    c = rec.candidates[rec.candidates["offset_mm"] == 30.0]
    fps = slip_preload(FingerParams(k_n_N_per_mm=KY, k_t_N_per_mm=0.2, mu=MU, radius_mm=R))
    above = c[c["preload_N"] > fps + 1e-6]
    between = c[(c["preload_N"] > 6.0 + 1e-6) & (c["preload_N"] < fps - 1e-6)]
    assert len(above) and len(between)
    assert not above["stable"].any()
    assert above["reason"].str.contains("slip angle").all()
    assert between["stable"].all() and (between["rest_angle_deg"] > 0).all()
    assert (between["capacity_N"] < 6.0).all()


def test_no_stable_candidate_says_why():
    weak = finger_table(kz={10.0: 0.001, 30.0: 0.001}, pressures=(0.5, 1.0))
    with pytest.raises(InputError, match="no stable grasp.*exceeds margin 0.8"):
        recommend_grip(weak, radius_mm=R, mu=MU, axis="x")


def test_bad_inputs():
    empty = finger_table().iloc[0:0]
    with pytest.raises(InputError, match="no rows"):
        recommend_grip(empty, radius_mm=R, mu=MU, axis="x")
    with pytest.raises(InputError, match="axis"):
        recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="y")
    with pytest.raises(InputError, match="mu"):
        recommend_grip(finger_table(), radius_mm=R, mu=0, axis="x")
    with pytest.raises(InputError, match="radius_mm"):
        recommend_grip(finger_table(), radius_mm=-1, mu=MU, axis="x")
    with pytest.raises(InputError, match="margin"):
        recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x", margin=float("nan"))
    with pytest.raises(InputError, match="outside the table's offsets"):
        recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x", offsets=[50.0])
    with pytest.raises(InputError, match="missing column"):
        recommend_grip(finger_table().drop(columns=["k_z_N_per_mm"]), radius_mm=R, mu=MU, axis="x")


def test_reads_table_file(tmp_path):
    p = tmp_path / "fingers.csv"
    finger_table().to_csv(p, index=False)
    rec = recommend_grip(p, radius_mm=R, mu=MU, axis="x")
    assert rec.pressure_bar == pytest.approx(1.2) and rec.source == str(p)
    assert len(read_finger_table(p)) == 10


# --------------------------------------------------------------------------
# max-pull experiments
# --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pull_session(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pull")
    sim = simulate_pull_logs(folder, offsets_mm=(10.0, 30.0), pressures_bar=(0.5, 1.0, 1.5), repeats=2,
                             flew_out={(10.0, 1.5): "flag", (10.0, 1.0): "detect"})
    return sim


def test_pull_logs_read_back(pull_session):
    sim = pull_session
    per = pull_runs(sim.ft_log.read(), sim.runs_path)
    truth = sim.truth.set_index("run")
    assert list(per["run"]) == list(truth.index)
    for _, r in per.iterrows():
        t = truth.loc[r["run"]]
        assert r["flew_out"] == t["flew_out"]
        if t["flew_out"]:
            assert r["pull_N"] == 0.0
            assert r["flew_out_by"] == ("table" if t["flagged"] else "detected")
        else:
            assert r["pull_N"] == pytest.approx(t["pull_N"], abs=0.1)  # noise 0.02 N
            assert r["baseline_N"] == pytest.approx(-0.4, abs=0.02)  # the sensor bias is tared
            assert not r["held_to_end"]
    s = max_pull(sim.ft_log, sim.runs_path)
    assert tuple(s.columns) == PULL_SUMMARY_COLUMNS
    assert len(s) == 6 and (s["n_runs"] == 2).all()
    s = s.set_index(["offset_mm", "pressure_bar"])
    assert s.loc[(10.0, 1.5), "pull_N"] == 0 and s.loc[(10.0, 1.5), "n_flew_out"] == 2
    assert s.loc[(10.0, 1.0), "pull_N"] == 0
    assert s.loc[(30.0, 1.5), "pull_N"] == pytest.approx(6.0, abs=0.1)
    assert s.loc[(30.0, 1.0), "pull_min_N"] <= s.loc[(30.0, 1.0), "pull_N"] <= s.loc[(30.0, 1.0), "pull_max_N"]


def test_held_to_end_and_sign(tmp_path):
    # a capacity above what the string reaches (0.6 N/mm * 27 mm = 16.2 N): held to the end
    sim = simulate_pull_logs(tmp_path, offsets_mm=(30.0,), pressures_bar=(1.0,), capacity=lambda o, p: 50.0)
    per = pull_runs(sim.ft_log, sim.runs_path)
    assert bool(per["held_to_end"].iloc[0]) and per["pull_N"].iloc[0] == pytest.approx(16.2, abs=0.1)
    neg = pull_runs(sim.ft_log, sim.runs_path, params=PullParams(sign=-1))
    assert neg["pull_N"].iloc[0] < 0.3 and bool(neg["flew_out"].iloc[0])
    with pytest.raises(InputError, match="sign"):
        PullParams(sign=2)


def test_one_log_per_run(tmp_path, pull_session):
    ft = pull_session.ft_log.read()
    runs = read_pull_runs(pull_session.runs_path)
    lines = ["run,offset_mm,pressure_bar,file,flew_out"]
    for _, r in runs.iterrows():
        seg = ft[(ft["log_time_s"] >= r["start_s"]) & (ft["log_time_s"] <= r["end_s"])]
        name = f"run{int(r['run'])}.csv"
        seg.rename(columns={"log_time_s": "time_s", "fz_N": "Fz [N]"})[["time_s", "Fz [N]"]].to_csv(
            tmp_path / name, index=False)
        flag = "" if math.isnan(r["flew_out"]) else str(int(r["flew_out"]))
        lines.append(f"{int(r['run'])},{r['offset_mm']:g},{r['pressure_bar']:g},{name},{flag}")
    (tmp_path / "runs.csv").write_text("\n".join(lines) + "\n")
    a = max_pull(None, tmp_path / "runs.csv")
    b = max_pull(pull_session.ft_log, pull_session.runs_path)
    np.testing.assert_allclose(a["pull_N"], b["pull_N"], atol=1e-9)
    # what `optimize --pull` builds: a session (both forms) or a pull CSV
    c = load_pull(PullSession(runs=tmp_path / "runs.csv"))
    np.testing.assert_allclose(c["pull_N"], b["pull_N"], atol=1e-9)
    d = load_pull(PullSession(runs=pull_session.runs_path, ft_log=pull_session.ft_log))
    np.testing.assert_allclose(d["pull_N"], b["pull_N"], atol=1e-9)
    write_pull_table(b, tmp_path / "pull.csv")
    e = load_pull(tmp_path / "pull.csv")
    np.testing.assert_allclose(e["pull_N"], b["pull_N"], atol=1e-5)
    assert list(e["n_runs"]) == list(b["n_runs"])


def test_bad_run_tables(tmp_path, pull_session):
    bad = tmp_path / "bad.csv"
    bad.write_text("run,offset_mm,pressure_bar,start_s\n1,10,1,0\n")
    with pytest.raises(InputError, match="end_s"):
        read_pull_runs(bad)
    bad.write_text("run,offset_mm,pressure_bar,start_s,end_s,flew_out\n1,10,1,0,1,maybe\n")
    with pytest.raises(InputError, match="not a flag"):
        read_pull_runs(bad)
    bad.write_text("run,offset_mm,pressure_bar,start_s,end_s\n1,10,1,0,2\n2,10,1,1,3\n")
    with pytest.raises(InputError, match="overlap"):
        read_pull_runs(bad)
    bad.write_text("run,offset_mm,pressure_bar,start_s,end_s\n1,10,1,5000,5001\n")
    with pytest.raises(InputError, match="run 1: 0 F/T samples"):
        pull_runs(pull_session.ft_log, bad)
    with pytest.raises(InputError, match="no F/T log"):
        pull_runs(None, pull_session.runs_path)


# --------------------------------------------------------------------------
# comparison, text, figure
# --------------------------------------------------------------------------


def test_comparison_rank(pull_session):
    rec = recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x")  # 30 mm, 1.2 bar
    pull = max_pull(pull_session.ft_log, pull_session.runs_path)
    cmp = compare_with_pull(rec, pull)
    assert list(cmp["rank"]) == [1, 2, 3, 4, 5, 5]  # two flew-out grasps tie at 0
    a = cmp.attrs
    # not measured at 1.2 bar: the counterpart is 30 mm / 1.0 bar (4 N), 2nd of 6
    assert a["match"] == "counterpart" and a["recommended_rank"] == 2
    assert a["recommended_pull_N"] == pytest.approx(4.0, abs=0.1)
    assert a["best_measured"]["offset_mm"] == 30.0 and a["best_measured"]["pressure_bar"] == 1.5
    rec_row = cmp[cmp["recommended"]].iloc[0]
    assert (rec_row["offset_mm"], rec_row["pressure_bar"]) == (30.0, 1.0) and bool(rec_row["predicted_stable"])
    best_row = cmp[cmp["best_measured"]].iloc[0]
    assert not best_row["predicted_stable"]  # 6 N > 0.8 k_t r: the margin is conservative here
    # exact match
    rec1 = recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x", margin=1.0)  # 30 mm, 1.5 bar
    c1 = compare_with_pull(rec1, pull)
    assert c1.attrs["match"] == "exact" and c1.attrs["recommended_rank"] == 1
    text = format_recommendation(rec, cmp)
    assert "recommended: offset 30 mm, pressure 1.2 bar" in text
    assert "capacity 2 mu f_n = 4.8 N" in text and "rank 2 of 6" in text
    assert "limited by: stability margin" in text
    assert format_recommendation(rec).count("\n") < text.count("\n")
    with pytest.raises(InputError, match="pull_N"):
        compare_with_pull(rec, pull.drop(columns=["pull_N"]))


def test_plot_pull(tmp_path, pull_session):
    pull = max_pull(pull_session.ft_log, pull_session.runs_path)
    rec = recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x")
    out = plot_pull(pull, tmp_path / "pull.png", recommendation=rec)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*part*"))
    with pytest.raises(InputError, match=r"\.png"):
        plot_pull(pull, tmp_path / "pull.jpg")
    with pytest.raises(InputError, match="no rows"):
        plot_pull(pull.iloc[0:0], tmp_path / "x.png")


def test_read_pull_table_averages_per_run_rows(tmp_path):
    p = tmp_path / "pull.csv"
    p.write_text("offset_mm,pressure_bar,pull_N\n30,1,4\n30,1,5\n10,1,0\n")
    t = read_pull_table(p)
    row = t[t["offset_mm"] == 30].iloc[0]
    assert row["pull_N"] == 4.5 and row["n_runs"] == 2 and row["pull_min_N"] == 4 and row["pull_max_N"] == 5


def test_the_model_column_says_past_margin_not_unstable(pull_session):
    """The best measured grasp (30 mm, 1.5 bar: f_p = 6 N = k_t r) held 6 N; the model predicts no rotation
    there, only the 0.8 margin refuses it: 'past margin', no longer 'unstable'."""
    rec = recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x")
    cmp = compare_with_pull(rec, max_pull(pull_session.ft_log, pull_session.runs_path))
    best = cmp[cmp["best_measured"]].iloc[0]
    assert not bool(best["predicted_stable"]) and best["predicted_verdict"] == "past margin"
    flew = cmp[(cmp["offset_mm"] == 10) & (cmp["pressure_bar"] == 1.0)].iloc[0]
    # 4 N > k_t r = 3 N: the model turns it to 23.6 deg < theta_f = 25.3 deg (held, turned); it flew out
    assert flew["pull_N"] == 0 and flew["predicted_verdict"] == "rotates"
    text = format_recommendation(rec, cmp)
    assert "unstable" not in text and "past margin" in text and "the margin refuses it" in text
    rec_row = cmp[cmp["recommended"]].iloc[0]
    assert rec_row["predicted_verdict"] == "stable"


def test_a_measured_grasp_past_the_recommended_margin_is_not_the_recommended_one():
    rec = recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x")  # 30 mm, 1.2 bar at the margin
    pull = pd.DataFrame({"offset_mm": [30.0, 30.0], "pressure_bar": [1.0, 1.24], "pull_N": [4.0, 4.9]})
    cmp = compare_with_pull(rec, pull)
    # 1.24 bar is within 0.05 bar but past the margin: the recommendation's measured counterpart is 1.0 bar
    assert cmp.attrs["match"] == "counterpart" and cmp.attrs["recommended_measured_at"]["pressure_bar"] == 1.0
    pull2 = pull.assign(pressure_bar=[1.0, 1.17])  # within the tolerance and below: that is the grasp
    assert compare_with_pull(rec, pull2).attrs["match"] == "exact"


def test_mu_per_pressure_from_a_friction_table(tmp_path):
    (tmp_path / "friction.csv").write_text(
        "surface,pressure_bar,mu,mu_min,mu_max\nordinary,0.0,0.5,0.45,0.55\nordinary,2.0,0.5,0.45,0.55\n"
        "high,0.0,0.4,0.35,0.45\nhigh,2.0,0.8,0.75,0.85\n")
    # a constant 0.5 in the table: the same recommendation as --mu 0.5
    a = recommend_grip(finger_table(), radius_mm=R, mu=MU, axis="x")
    b = recommend_grip(finger_table(), radius_mm=R, mu=friction_mu(tmp_path / "friction.csv", surface="ordinary"),
                       axis="x")
    assert (b.offset_mm, b.pressure_bar, b.capacity_N) == pytest.approx((a.offset_mm, a.pressure_bar, a.capacity_N))
    assert b.mu == pytest.approx(0.5) and "friction.csv" in b.mu_source and "surface = ordinary" in b.mu_source
    # mu rising with pressure (0.4 + 0.2 P): capacity 2 mu(P) f_p at the same margin-bound grasp
    c = recommend_grip(finger_table(), radius_mm=R, mu=friction_mu(tmp_path / "friction.csv", surface="high"), axis="x")
    assert c.pressure_bar == pytest.approx(1.2) and c.mu == pytest.approx(0.4 + 0.2 * 1.2)
    assert c.capacity_N == pytest.approx(2 * (0.4 + 0.2 * 1.2) * 4.8)
    assert "mu = 0.64 at 1.2 bar" in format_recommendation(c)
    with pytest.raises(InputError, match="no row with surface = 'glass'"):
        friction_mu(tmp_path / "friction.csv", surface="glass")
    # pressures beyond the friction table: not evaluated, with the reason
    short = tmp_path / "short.csv"
    short.write_text("surface,pressure_bar,mu\nx,0.0,0.5\nx,1.0,0.5\n")
    d = recommend_grip(finger_table(), radius_mm=R, mu=friction_mu(short), axis="x")
    out = d.candidates[d.candidates["pressure_bar"] > 1.05 + 1e-9]  # (rows within 0.05 bar count as measured there)
    assert not out["stable"].any() and out["reason"].str.startswith("no mu at").all()
