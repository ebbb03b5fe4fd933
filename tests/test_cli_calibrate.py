"""`rotrack calibrate camera|stiffness|friction` end to end on generated data with known truth."""

from __future__ import annotations

import cv2
import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.calibspec import load_calibration_spec, write_calibration_spec
from rotrack.analysis.cli import main
from rotrack.calibration.camera import CameraModel
from rotrack.calibration.simlogs import simulate_friction_logs, simulate_stiffness_logs


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_calibrate_camera_from_image_files(tmp_path, capsys):
    from tests.helpers import CAMERA_K_TRUE as K_TRUE, board_picture, distortion_map, random_poses, render_view

    pic, maps = board_picture(), distortion_map()
    paths = []
    for k, (rvec, tvec) in enumerate(random_poses(10, seed=4)):
        p = tmp_path / f"view{k:02d}.png"
        cv2.imwrite(str(p), render_view(pic, maps, rvec, tvec))
        paths.append(p)
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((720, 1280, 3), 128, np.uint8))
    code, out, err = run(capsys, "calibrate", "camera", *paths, blank, "--board", "9x6", "--square-mm", "25",
                         "--out", tmp_path / "camera.json")
    assert code == 0, err
    assert "1 without the board skipped" in out
    cam = CameraModel.from_json(tmp_path / "camera.json")
    assert cam.fx == pytest.approx(K_TRUE[0, 0], rel=0.01)
    code, _, err = run(capsys, "calibrate", "camera", blank, "--board", "9x6", "--square-mm", "25",
                       "--out", tmp_path / "none.json")
    assert code == 2 and "never found" in err and not (tmp_path / "none.json").exists()


@pytest.fixture(scope="module")
def stiffness_session(tmp_path_factory):
    d = tmp_path_factory.mktemp("stiff")
    logs = simulate_stiffness_logs(d)
    spec = write_calibration_spec(d / "calibration.toml", ft=logs.ft, tcp=logs.tcp, pressure=logs.pressure)
    return d, logs, spec


def test_calibrate_stiffness_writes_table_png_and_recording(stiffness_session, capsys):
    d, logs, spec = stiffness_session
    code, out, err = run(capsys, "calibrate", "stiffness", spec, "--out", d / "fingers.csv", "--rrd", d / "st.rrd")
    assert code == 0, err
    table = pd.read_csv(d / "fingers.csv")
    assert list(table.columns[:6]) == ["offset_mm", "pressure_bar", "preload_N", "k_x_N_per_mm", "k_y_N_per_mm",
                                       "k_z_N_per_mm"]
    truth = {(round(g["offset_mm"], 3), round(g["pressure_bar"], 3)): g for g in logs.truth["rows"]}
    for _, row in table.iterrows():
        t = truth[(round(row["offset_mm"], 3), round(row["pressure_bar"], 3))]
        for ax in "xyz":
            assert row[f"k_{ax}_N_per_mm"] == pytest.approx(t[f"k_{ax}_N_per_mm"], rel=0.03)
    assert (d / "fingers.png").stat().st_size > 10_000 and (d / "st.rrd").stat().st_size > 0


def test_calibration_spec_unknown_key_and_missing_log(stiffness_session, tmp_path, capsys):
    d, _, spec = stiffness_session
    bad = d / "bad.toml"
    bad.write_text(spec.read_text().replace("[tcp]\n", "[tcp]\nunits = \"m\"\n"))
    code, _, err = run(capsys, "calibrate", "stiffness", bad, "--out", tmp_path / "f.csv")
    assert code == 2 and "unknown key 'units' in [tcp]; did you mean 'unit'?" in err
    bad.write_text(spec.read_text().replace('path = "rtde.csv"', 'path = "gone.csv"'))
    code, _, err = run(capsys, "calibrate", "stiffness", bad, "--out", tmp_path / "f.csv")
    assert code == 2 and "gone.csv" in err and not (tmp_path / "f.csv").exists()


def test_calibrate_stiffness_offset_axis_that_merges_positions(stiffness_session, tmp_path, capsys):
    d, logs, _ = stiffness_session
    spec = write_calibration_spec(d / "wrong_axis.toml", ft=logs.ft, tcp=logs.tcp, pressure=logs.pressure,
                                  stiffness={"offset_axis": "x"})
    code, out, err = run(capsys, "calibrate", "stiffness", spec, "--out", tmp_path / "f.csv")
    assert code == 2 and not (tmp_path / "f.csv").exists()
    assert len(err.strip().splitlines()) == 1
    assert "StiffnessParams.offset_axis = 'x' merges positions that differ along z" in err
    spec = write_calibration_spec(d / "constant.toml", ft=logs.ft, tcp=logs.tcp, pressure=logs.pressure,
                                  stiffness={"offset_mm": 7.5})
    code, out, err = run(capsys, "calibrate", "stiffness", spec, "--out", tmp_path / "f.csv")
    assert code == 0, err
    assert err.startswith("rotrack: warning: ") and "offset_mm = 7.5 for the whole log merges positions" in err
    assert len(pd.read_csv(tmp_path / "f.csv")) == 3


def test_calibrate_friction_recovers_mu(tmp_path, capsys):
    logs = simulate_friction_logs(tmp_path)
    spec = write_calibration_spec(tmp_path / "calibration.toml", ft=logs.ft, tcp=logs.tcp, pressure=logs.pressure,
                                  runs=logs.runs)
    assert load_calibration_spec(spec).runs is not None
    code, out, err = run(capsys, "calibrate", "friction", spec, "--out", tmp_path / "friction.csv")
    assert code == 0, err
    runs = pd.read_csv(tmp_path / "friction_runs.csv")
    true_mu = {r["run"]: r["mu"] for r in logs.truth["runs"] if r["slides"]}
    assert len(runs) == len(true_mu)
    for _, r in runs.iterrows():
        assert r["mu"] == pytest.approx(true_mu[r["run"]], rel=0.03)
    assert (tmp_path / "friction.png").stat().st_size > 10_000


def test_optimize_with_measured_pulls(tmp_path, capsys):
    from rotrack.calibration.pull import simulate_pull_logs

    rows = ["offset_mm,pressure_bar,preload_N,k_x_N_per_mm,k_y_N_per_mm,k_z_N_per_mm"]
    for off, kz in ((10.0, 0.12), (30.0, 0.16)):
        for P in (0.5, 1.0, 1.5):
            rows.append(f"{off},{P},{4 * P},0.3,0.5,{kz}")
    (tmp_path / "fingers.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "pull").mkdir()
    sim = simulate_pull_logs(tmp_path / "pull")
    spec = f"runs={sim.runs_path},log={sim.ft_log.path},time=time [s],sep=tab"
    code, out, err = run(capsys, "optimize", "--table", tmp_path / "fingers.csv", "--radius-mm", "30", "--mu", "0.6",
                         "--axis", "x", "--pull", spec, "--png", tmp_path / "pull.png")
    assert code == 0, err
    # stable only while 4 P <= 0.8 k_z r: offset 30 (k_z r = 4.8 N) allows P <= 0.96 bar, offset 10 (3.6 N) 0.72 bar
    assert "recommended: offset 30 mm, pressure 0.96 bar" in out
    assert (tmp_path / "pull.png").stat().st_size > 10_000
    # the PULLSPEC syntax is the CLI's: one-line errors naming --pull or the file
    for spec, msg in ((f"runs={sim.runs_path},bogus=1", "--pull: unknown key 'bogus'"),
                      (f"runs={sim.runs_path}", "runs.csv: no F/T log given"),
                      (f"log={sim.ft_log.path}", "--pull: runs=RUNS.csv is required")):
        code, out, err = run(capsys, "optimize", "--table", tmp_path / "fingers.csv", "--radius-mm", "30",
                             "--mu", "0.6", "--axis", "x", "--pull", spec)
        assert code == 2 and msg in err and len(err.strip().splitlines()) == 1, err


def test_compare_trk_against_the_clicked_tracks(tmp_path, capsys):
    """compare-trk's reference is the direction A -> B of the clicks (recomputed here from the raw points);
    its exit status says whether rotrack had frames in common with them."""
    from rotrack.analysis.trk import read_trk
    from tests.helpers import realdata

    path = realdata("tracker_diabolo", "DiaboloChallengeUniOvi_Diabolo Rotation around CM.trk")
    code, out, err = run(capsys, "compare-trk", path, "--tracks", "masa A,masa B", "--out", tmp_path)
    assert "172 clicked frames" in out
    df = pd.read_csv(tmp_path / "compare.csv")
    trk = read_trk(path, check_video=False)
    m = trk.track("masa A").data.merge(trk.track("masa B").data, on="frame", suffixes=("_a", "_b"))
    ang = np.degrees(np.unwrap(np.arctan2(-(m["y_px_b"] - m["y_px_a"]), m["x_px_b"] - m["x_px_a"])))
    ref = df[df["side"] != "auto_only"].sort_values("frame")
    assert len(ref) == len(m) == 172
    np.testing.assert_array_equal(ref["frame"], m["frame"])
    both = df[df["side"] == "both"]
    # both series are re-zeroed at the first frame they have in common (docs/tracker-interop.md); no
    # frame in common: the clicks at their first frame
    k0 = int(np.flatnonzero(m["frame"].to_numpy() == both["frame"].min())[0]) if len(both) else 0
    np.testing.assert_allclose(ref["theta_ref_deg"], ang - ang[k0], atol=1e-5)
    np.testing.assert_allclose(both["diff_deg"], both["theta_auto_deg"] - both["theta_ref_deg"], atol=1e-5)
    if len(both):                         # the paper-cup diabolo carries no dots: few frames in common
        assert code == 0, err
        assert f"{len(both)} common frames" in out
    else:
        assert code == 2 and "no comparison possible" in err and err.strip().count("\n") == 0


def test_batch_command_table_exit_status_and_campaign(tmp_path, capsys):
    import shutil
    from pathlib import Path

    sample = Path(__file__).resolve().parents[1] / "videos" / "sample"
    for name in ("a", "b"):
        shutil.copytree(sample, tmp_path / name)
        m = tmp_path / name / "experiment.toml"
        m.write_text(m.read_text().replace('name = "sample"', f'name = "{name}"'))
    # experiment b uses a finger table: the campaign also recommends a grasp
    rows = ["offset_mm,pressure_bar,preload_N,k_x_N_per_mm,k_y_N_per_mm,k_z_N_per_mm"]
    rows += [f"{o},{P},{10 * P},0.3,0.5,{kz}" for o, kz in ((20.0, 0.12), (40.0, 0.2)) for P in (0.2, 0.4, 0.6, 0.8)]
    (tmp_path / "b" / "fingers.csv").write_text("\n".join(rows) + "\n")
    m = tmp_path / "b" / "experiment.toml"
    m.write_text(m.read_text().replace("k_n = 0.5\nk_t = 0.16\n", 'finger_table = "fingers.csv"\noffset_mm = 30.0\naxis = "x"\n'))
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "experiment.toml").write_text('video = "nope.mp4"\n')
    code, out, err = run(capsys, "batch", tmp_path, "--workers", "2", "-q")
    assert code == 1 and "1 experiment(s) failed" in err
    assert "2 done, 0 skipped, 1 failed" in out and "nope.mp4" in out
    summary = pd.read_csv(tmp_path / "campaign" / "summary.csv")
    assert len(summary) == 3
    # stable while 10 P <= 0.8 k_z r: offset 40 mm (k_z r = 6 N) up to 0.48 bar beats offset 20 (3.6 N, 0.288 bar)
    rec = (tmp_path / "campaign" / "recommendation.txt").read_text()
    assert "grip recommendation for b" in rec and "recommended: offset 40 mm, pressure 0.48 bar" in rec
    for f in ("instabil_comparison.png", "instabil_results.png", "campaign.rrd"):
        assert (tmp_path / "campaign" / f).stat().st_size > 0
    code, out, _ = run(capsys, "batch", tmp_path, "-q")
    assert "0 done, 2 skipped, 1 failed" in out
