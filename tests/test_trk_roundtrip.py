"""Export rotrack's track to Tracker, fix frames there, bring it back: import-trk, compare-trk --theta, parquet."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.cli import main
from rotrack.analysis.outputs import read_theta_table
from rotrack.analysis.trk import read_trk
from rotrack.analysis.trk_import import theta_from_trk
from rotrack.errors import InputError
from rotrack.tracker import artificial as A
from tests.helpers import SMALL, ramp

N = 60


@pytest.fixture(scope="module")
def tracked(tmp_path_factory):
    """A clip turning by 120° with dot 2 hidden on frames 20-25, tracked by `rotrack track`, exported."""
    d = tmp_path_factory.mktemp("rt")
    video = d / "clip.mp4"
    A.render_video(video, ramp(N, 120.0), spec=SMALL, fps=30.0, seed=4, occlusions=[(2, 20, 25)])
    assert main(["track", str(video), "--out", str(d / "t"), "-q"]) == 0
    assert main(["export-trk", str(d / "t" / "theta.csv"), "--video", str(video), "--out", str(d / "t" / "rotrack")]) == 0
    return d, video


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_round_trip_export_import_same_theta(tracked, tmp_path, capsys):
    d, video = tracked
    code, out, err = run(capsys, "import-trk", d / "t" / "rotrack.trk", "--tracks", "m0,m1,m2", "--out", tmp_path)
    assert code == 0, err
    assert "m0 = 'm0'" in out and "video timestamps" in out
    orig = read_theta_table(d / "t" / "theta.csv")
    back = read_theta_table(tmp_path / "theta.csv")
    assert list(back.columns[:6]) == ["frame", "time_s", "theta_deg", "status", "dots_used", "residual_px"]
    assert len(back) == len(orig) == N
    np.testing.assert_array_equal(back["frame"], orig["frame"])
    np.testing.assert_allclose(back["time_s"], orig["time_s"], atol=1e-9)
    tracked_ = (orig["status"] == "tracked").to_numpy()
    assert tracked_.sum() >= N - 2
    # the clicked frames come back tracked, with the same θ (export -> import: within 1e-6 deg)
    assert (back["status"][tracked_] == "tracked").all()
    dth = np.abs(back["theta_deg"][tracked_].to_numpy() - orig["theta_deg"][tracked_].to_numpy())
    assert dth.max() < 1e-6, dth.max()
    # frames with 2 of the 3 dots (dot 2 hidden) are tracked from those two
    assert (back.loc[21:24, "dots_used"] == 2).all() and back.loc[21:24, "m2_x_px"].isna().all()
    # interpolated or lost frames have no clicks: lost
    assert (back["status"][~tracked_] == "lost").all()
    for i in range(3):
        np.testing.assert_allclose(back[f"m{i}_x_px"], orig[f"m{i}_x_px"], atol=1e-9)


def test_fixing_a_frame_in_tracker_changes_only_that_frame(tracked, tmp_path):
    """Move m2 by 5 px on frame 30 in the .trk (what a user does in Tracker) and delete frame 40's clicks."""
    d, _ = tracked
    text = (d / "t" / "rotrack.trk").read_text(encoding="utf-8")
    root = ET.fromstring(text.split("\n", 1)[1])
    for item in root.iter("object"):
        name = item.find("property[@name='name']")
        if name is None or item.get("class", "").endswith("$FrameData"):
            continue
        fd = item.find("property[@name='framedata']")
        for step in list(fd):
            n = int(re.fullmatch(r"\[(\d+)\]", step.get("name")).group(1))
            if n == 40:
                fd.remove(step)
            elif n == 30 and name.text == "m2":
                x = step.find("object/property[@name='x']")
                x.text = repr(float(x.text) + 5.0)
    fixed = d / "t" / "fixed.trk"
    fixed.write_text('<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode"), encoding="utf-8")
    orig = read_theta_table(d / "t" / "theta.csv")
    back, summary = theta_from_trk(fixed, "m0,m1,m2")
    assert back.loc[40, "status"] == "lost" and np.isnan(back.loc[40, "theta_deg"])
    assert abs(back.loc[30, "theta_deg"] - orig.loc[30, "theta_deg"]) > 0.5
    assert back.loc[30, "residual_px"] > 1.0  # the moved click does not fit the rigid pattern
    others = [f for f in range(N) if f not in (30, 40) and orig.loc[f, "status"] == "tracked"]
    np.testing.assert_allclose(back.loc[others, "theta_deg"], orig.loc[others, "theta_deg"], atol=1e-6)
    assert summary.n_tracked == (orig["status"] == "tracked").sum() - 1


def test_two_tracks_give_the_direction_angle(tracked):
    d, _ = tracked
    two, _ = theta_from_trk(d / "t" / "rotrack.trk", ["m0", "m2"])
    orig = read_theta_table(d / "t" / "theta.csv")
    ok = (two["status"] == "tracked").to_numpy()
    assert ok.sum() == N - 6  # frames 20-25 lack m2
    # the rotation of the line m0 -> m2 equals the 3-dot fit to the tracker's noise
    assert np.abs(two["theta_deg"][ok].to_numpy() - orig["theta_deg"][ok].to_numpy()).max() < 0.3


def test_import_errors(tracked, tmp_path, capsys):
    d, _ = tracked
    trk = d / "t" / "rotrack.trk"
    code, _, err = run(capsys, "import-trk", trk, "--tracks", "m0,m0", "--out", tmp_path)
    assert code == 2 and "named twice" in err and err.count("\n") == 1
    code, _, err = run(capsys, "import-trk", trk, "--tracks", "m0", "--out", tmp_path)
    assert code == 2 and "--tracks" in err and "2 or more" in err
    code, _, err = run(capsys, "import-trk", trk, "--tracks", "m0,zz", "--out", tmp_path)
    assert code == 2 and "no PointMass track 'zz'" in err
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match="times"):
        theta_from_trk(trk, "m0,m1", times="later")


def test_tracker_times_without_the_video(tracked, tmp_path):
    d, _ = tracked
    trk = read_trk(d / "t" / "rotrack.trk")
    df, summary = theta_from_trk(trk, "m0,m1", times="tracker")
    assert summary.time_source == "tracker"
    np.testing.assert_allclose(df["time_s"], np.arange(N) * trk.delta_t_ms / 1000.0)


def test_compare_trk_takes_an_existing_theta_table(tracked, tmp_path, capsys):
    d, _ = tracked
    trk = d / "t" / "rotrack.trk"
    code, out, err = run(capsys, "compare-trk", trk, "--tracks", "m0,m2", "--theta", d / "t" / "theta.csv",
                         "--out", tmp_path)
    assert code == 0, err
    assert "(from " in out and "RMSE 0.0" in out and "from the clicks' centre" in out and "warning" not in out
    cmp = pd.read_csv(tmp_path / "compare.csv")
    assert (cmp["side"] == "both").sum() == N - 6
    code, _, err = run(capsys, "compare-trk", trk, "--tracks", "m0,m0", "--theta", d / "t" / "theta.csv")
    assert code == 2 and "named twice" in err


def test_compare_trk_says_when_the_pattern_is_far_from_the_clicks(tracked, tmp_path, capsys):
    d, _ = tracked
    far = read_theta_table(d / "t" / "theta.csv")
    for i in range(3):  # the same motion, 200 px to the right: the tracker followed something else
        far[f"m{i}_x_px"] = far[f"m{i}_x_px"] + 200.0
    far.to_csv(tmp_path / "far.csv", index=False)
    code, out, err = run(capsys, "compare-trk", d / "t" / "rotrack.trk", "--tracks", "m0,m2", "--theta",
                         tmp_path / "far.csv")
    assert code == 0, err
    # the pattern's centre (3 dots) is a few px from the midpoint of the two clicked ends
    assert re.search(r"warning: rotrack's pattern centre is (19[5-9]|20[0-5]) px \(median", out), out


def test_parquet_tables_round_trip_exactly(tracked, tmp_path):
    d, video = tracked
    assert main(["track", str(video), "--out", str(tmp_path), "--format", "parquet", "-q"]) == 0
    pq = read_theta_table(tmp_path / "theta.parquet")
    csv = read_theta_table(d / "t" / "theta.csv")
    assert list(pq.columns) == list(csv.columns) and str(pq["status"].dtype) == "category"
    np.testing.assert_allclose(pq["theta_deg"], csv["theta_deg"], atol=1e-9, equal_nan=True)
    assert (pq["status"] == csv["status"]).all()
    # export from parquet, import to parquet: exact
    assert main(["export-trk", str(tmp_path / "theta.parquet"), "--video", str(video), "--out", str(tmp_path / "x")]) == 0
    assert main(["import-trk", str(tmp_path / "x.trk"), "--tracks", "m0,m1,m2", "--out", str(tmp_path / "b"),
                 "--format", "parquet"]) == 0
    back = read_theta_table(tmp_path / "b" / "theta.parquet")
    ok = (pq["status"] == "tracked").to_numpy()
    assert np.abs(back["theta_deg"][ok].to_numpy() - pq["theta_deg"][ok].to_numpy()).max() < 1e-9
