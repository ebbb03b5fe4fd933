"""rotrack overlay: the track burnt into the video, same frames and timestamps as the source."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

av = pytest.importorskip("av")

from rotrack.analysis.cli import main  # noqa: E402
from rotrack.analysis.outputs import read_theta_table, write_theta_table  # noqa: E402
from rotrack.analysis.overlay import STATUS_BGR, OverlayParams, parse_frame_range, render_overlay  # noqa: E402
from rotrack.errors import InputError  # noqa: E402
from rotrack.tracker import artificial as A  # noqa: E402
from rotrack.tracker.track import track_video  # noqa: E402
from tests.helpers import SMALL, ramp  # noqa: E402

N = 48


def _pts(path) -> np.ndarray:
    """Presentation timestamps of every packet, in the stream's time base units, sorted, and the time base."""
    with av.open(str(path)) as c:
        st = c.streams.video[0]
        pts = sorted(p.pts for p in c.demux(st) if p.pts is not None and p.size)
        return np.asarray(pts, dtype=np.int64), st.time_base


def _frames(path) -> list[np.ndarray]:
    with av.open(str(path)) as c:
        return [f.to_ndarray(format="bgr24") for f in c.decode(video=0)]


@pytest.fixture(scope="module")
def vfr_track(tmp_path_factory):
    """A variable-frame-rate clip (jittered times) and its theta table."""
    d = tmp_path_factory.mktemp("ov")
    rng = np.random.default_rng(5)
    times = np.cumsum(np.r_[0.0, rng.uniform(0.025, 0.045, N - 1)])
    video = d / "vfr.mp4"
    A.render_video(video, ramp(N, 60.0), spec=SMALL, times_s=times, fps=30.0, seed=1)
    theta, _ = track_video(video)
    return d, video, theta


def test_same_frames_and_timestamps_as_the_source_vfr(vfr_track, tmp_path):
    _, video, theta = vfr_track
    out = tmp_path / "overlay.mp4"
    s = render_overlay(video, theta, out)
    assert s.n_frames == N == len(_frames(out))
    src_pts, src_tb = _pts(video)
    ov_pts, ov_tb = _pts(out)
    assert len(ov_pts) == len(src_pts)
    # the same presentation times (both 1/90000 s time bases here: the very same numbers)
    np.testing.assert_allclose(ov_pts * float(ov_tb), src_pts * float(src_tb), atol=1 / 90000)
    assert src_tb == ov_tb and np.array_equal(ov_pts, src_pts)
    assert np.ptp(np.diff(src_pts)) > 0  # really variable frame rate
    assert sorted(p.name for p in tmp_path.iterdir()) == ["overlay.mp4"]


def _ring_centre(img: np.ndarray, xy, r: float, bgr) -> tuple[float, float, int]:
    """Centroid of the pixels of colour ``bgr`` (±45 per channel) within r ± 4 px of ``xy`` (the ring, not its label)."""
    x0, y0 = int(xy[0] - r - 5), int(xy[1] - r - 5)
    win = img[y0: int(xy[1] + r + 6), x0: int(xy[0] + r + 6)].astype(int)
    yy, xx = np.mgrid[y0: y0 + win.shape[0], x0: x0 + win.shape[1]]
    ring = np.abs(np.hypot(xx - xy[0], yy - xy[1]) - r) <= 4
    mask = np.all(np.abs(win - np.array(bgr)) <= 45, axis=2) & ring
    ys, xs = np.nonzero(mask)
    if len(xs) < 3:
        return float("nan"), float("nan"), int(len(xs))
    # least-squares circle through the ring's pixels (robust to an arc hidden by the stick or a label)
    X, Y = xs + float(x0), ys + float(y0)
    (a, b, _), *_ = np.linalg.lstsq(np.column_stack([X, Y, np.ones_like(X)]), X**2 + Y**2, rcond=None)
    return float(a / 2), float(b / 2), int(mask.sum())


def test_marker_rings_are_where_theta_csv_says(vfr_track, tmp_path):
    d, video, theta = vfr_track
    csv = write_theta_table(theta, d / "theta.csv")
    table = read_theta_table(csv)
    out = tmp_path / "o.mp4"
    render_overlay(video, table, out, params=OverlayParams(ring_radius_px=10.0))
    frames = _frames(out)
    checked = 0
    for k in (0, 10, 25, 47):
        row = table.iloc[k]
        assert row["status"] == "tracked"
        for i in range(3):
            x, y = row[f"m{i}_x_px"], row[f"m{i}_y_px"]
            cx, cy, n = _ring_centre(frames[k], (x, y), 10.0, STATUS_BGR["tracked"])
            assert n > 30, (k, i, n)  # a ring, not a stray pixel
            assert abs(cx - x) < 0.6 and abs(cy - y) < 0.6, (k, i, cx - x, cy - y)
            checked += 1
    assert checked == 12


def test_scale_and_frame_range(vfr_track, tmp_path):
    _, video, theta = vfr_track
    out = tmp_path / "half.mp4"
    s = render_overlay(video, theta, out, params=OverlayParams(scale=0.5, frames=(10, 30), ring_radius_px=10.0))
    frames = _frames(out)
    assert (s.n_frames, s.first_frame, s.width, s.height) == (20, 10, 320, 240) and len(frames) == 20
    assert frames[0].shape == (240, 320, 3)
    src_pts, _ = _pts(video)
    ov_pts, _ = _pts(out)
    # the source's timestamps of frames 10-29, starting at 0
    np.testing.assert_array_equal(ov_pts, src_pts[10:30] - src_pts[10])
    row = theta.iloc[15]
    x, y = (row["m1_x_px"] + 0.5) * 0.5 - 0.5, (row["m1_y_px"] + 0.5) * 0.5 - 0.5  # output px
    cx, cy, n = _ring_centre(frames[5], (x, y), 5.0, STATUS_BGR["tracked"])
    assert n > 8 and abs(cx - x) < 0.7 and abs(cy - y) < 0.7


def test_lost_and_interpolated_frames_are_marked(vfr_track, tmp_path):
    _, video, theta = vfr_track
    th = theta.copy()
    th["status"] = th["status"].astype(object)
    th.loc[20:22, "status"] = "lost"
    th.loc[20:22, [c for c in th.columns if c.startswith("m")]] = np.nan
    th.loc[20:22, "theta_deg"] = np.nan
    th.loc[30:31, "status"] = "interpolated"
    th.loc[30:31, [c for c in th.columns if c.startswith("m")]] = np.nan
    out = tmp_path / "marks.mp4"
    s = render_overlay(video, th, out)
    assert (s.n_tracked, s.n_interpolated, s.n_lost) == (N - 5, 2, 3)
    frames = _frames(out)

    def border(img):  # mean colour of the border band, away from the text panel and the timeline
        return img[100:300, 1:4].reshape(-1, 3).mean(axis=0)

    for k, status in ((21, "lost"), (30, "interpolated")):
        assert np.abs(border(frames[k]) - STATUS_BGR[status]).max() < 40, (k, border(frames[k]))
    assert np.abs(border(frames[5]) - STATUS_BGR["lost"]).max() > 80  # tracked frames: no border
    # no ring is drawn where the dots were not measured
    assert _ring_centre(frames[21], theta.loc[21, ["m0_x_px", "m0_y_px"]].to_numpy(float), 10.0,
                        STATUS_BGR["tracked"])[2] < 5


def test_table_from_another_video_is_refused(vfr_track, tmp_path):
    _, video, theta = vfr_track
    th = theta.copy()
    th["time_s"] = th["time_s"] * 1.5
    with pytest.raises(InputError, match="another video"):
        render_overlay(video, th, tmp_path / "x.mp4")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match="--frames"):
        parse_frame_range("30:10")
    assert parse_frame_range("5:") == (5, 2**62)


def test_cli_overlay_of_a_result_dir(vfr_track, tmp_path, capsys):
    d, video, theta = vfr_track
    res = tmp_path / "res"
    res.mkdir()
    write_theta_table(theta, res / "theta.parquet")  # readers take both formats
    syn = pd.DataFrame({"frame": theta["frame"], "time_s": theta["time_s"], "pressure_bar": 0.5, "preload_N": 2.0})
    syn.to_csv(res / "synced.csv", index=False)
    (res / "events.json").write_text(json.dumps({"onset": {"frame": 12}, "flipout": None}))
    out = tmp_path / "o.mp4"
    code = main(["overlay", str(res), "--video", str(video), "--out", str(out), "--frames", "0:20", "-q"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    assert "20 frames" in cap.out and len(_frames(out)) == 20
    assert f"wrote {out}:" in cap.out and ".part" not in cap.out  # the final file, not the staging one
    code = main(["overlay", str(tmp_path / "nothing"), "--video", str(video), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "no such file or folder" in err and err.count("\n") == 1
