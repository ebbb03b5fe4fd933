"""Tests of analysis.viewer: write real recordings and read them back with rerun.chunk."""

from __future__ import annotations

from collections import defaultdict
from fractions import Fraction
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

av = pytest.importorskip("av")
rr = pytest.importorskip("rerun")
rc = pytest.importorskip("rerun.chunk")

from rotrack.analysis import viewer  # noqa: E402
from rotrack.analysis.recording_content import RecordingInputs  # noqa: E402
from rotrack.analysis.viewer import write_recording  # noqa: E402
from rotrack.errors import InputError  # noqa: E402

N_FRAMES = 64
W, H = 320, 240
FPS = 30
VIDEO_START = 1000.25  # log-clock time of frame 0, s


def _make_video(path: Path, codec: str, n: int = N_FRAMES, w: int = W, h: int = H) -> Path:
    with av.open(str(path), "w") as c:
        s = c.add_stream(codec, rate=FPS)
        s.width, s.height, s.pix_fmt = w, h, "yuv420p"
        if codec == "libx264":
            s.options = {"preset": "ultrafast"}
        yy, xx = np.mgrid[0:h, 0:w]
        for i in range(n):
            img = np.stack([(xx + 4 * i) % 256, (yy + 2 * i) % 256, np.full_like(xx, (8 * i) % 256)], -1).astype(np.uint8)
            for p in s.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                c.mux(p)
        for p in s.encode():
            c.mux(p)
    return path


def _pts_times(path: Path) -> np.ndarray:
    """Presentation times relative to frame 0 as the tracker computes them."""
    with av.open(str(path)) as c:
        st = c.streams.video[0]
        t = [float(f.pts * st.time_base) for f in c.decode(st)]
    return np.asarray(t) - t[0]


@pytest.fixture(scope="module")
def h264(tmp_path_factory) -> Path:
    return _make_video(tmp_path_factory.mktemp("v") / "clip.mp4", "libx264")


@pytest.fixture(scope="module")
def mpeg4(tmp_path_factory) -> Path:
    return _make_video(tmp_path_factory.mktemp("v") / "clip_mp4v.mp4", "mpeg4")


def _theta_df(times: np.ndarray) -> pd.DataFrame:
    n = len(times)
    theta = np.linspace(0, 40, n)
    status = np.array(["tracked"] * n, dtype=object)
    theta[10:13] = np.nan
    status[10:13] = "lost"
    status[20:22] = "interpolated"
    df = pd.DataFrame({"frame": np.arange(n), "time_s": times, "theta_deg": theta, "status": status,
                       "dots_used": 3, "residual_px": 0.3})
    for i in range(3):
        ang = np.deg2rad(theta) + i * 0.0
        df[f"m{i}_x_px"] = 160 + (i - 1) * 40 * np.cos(ang)
        df[f"m{i}_y_px"] = 120 - (i - 1) * 40 * np.sin(ang)
    # dot 2 unseen on frames 30..34, everything unseen on lost frames
    df.loc[30:34, ["m2_x_px", "m2_y_px"]] = np.nan
    df.loc[10:12, [f"m{i}_{a}_px" for i in range(3) for a in "xy"]] = np.nan
    df.loc[40, ["m1_x_px", "m1_y_px", "m2_x_px", "m2_y_px"]] = np.nan  # one dot only: no stick
    return df


def _inputs(video: Path, codec: str) -> dict:
    times = _pts_times(video)
    th = _theta_df(times)
    # logs extend before and after the video
    p_t = VIDEO_START + np.arange(-0.5, times[-1] + 0.5, 0.01)  # 100 Hz
    pressure_log = pd.DataFrame({"log_time_s": p_t, "pressure_bar": np.linspace(0, 1.2, len(p_t))})
    f_t = VIDEO_START + np.arange(-0.3, times[-1] + 0.3, 0.008)  # 125 Hz
    rng = np.random.default_rng(0)
    ft_log = pd.DataFrame({"log_time_s": f_t})
    for c in ("fx_N", "fy_N", "fz_N", "tx_Nm", "ty_Nm", "tz_Nm"):
        ft_log[c] = np.round(rng.normal(size=len(f_t)), 5)  # a sensor log with 5 decimals
    ft_log["normal_N"] = np.abs(ft_log["fy_N"])
    synced = pd.DataFrame({
        "frame": th["frame"], "time_s": th["time_s"], "log_time_s": VIDEO_START + th["time_s"],
        "theta_deg": th["theta_deg"], "status": th["status"],
        "pressure_bar": np.interp(VIDEO_START + times, p_t, pressure_log["pressure_bar"]),
        "normal_N": np.interp(VIDEO_START + times, f_t, ft_log["normal_N"]),
    })
    events = {
        "onset": {"frame": 15, "time_s": float(times[15]), "theta_deg": float(th.theta_deg[15]),
                  "pressure_bar": 0.4, "preload_N": 1.1},
        "flipout": {"frame": 50, "time_s": float(times[50]), "theta_deg": float(th.theta_deg[50]),
                    "pressure_bar": 0.9, "preload_N": 0.7},
        "rest_angles": [
            {"pressure_bar": 0.2, "preload_N": 1.5, "theta_deg": 5.0, "theta_spread_deg": 0.2,
             "start_s": VIDEO_START + 0.1, "end_s": VIDEO_START + 0.3},
            {"pressure_bar": 0.6, "preload_N": 1.0, "theta_deg": 20.0, "theta_spread_deg": 0.4,
             "start_s": VIDEO_START + 0.9, "end_s": VIDEO_START + 1.2,
             "start_time_s": 0.9, "end_time_s": 1.2},
        ],
        "model": {"mu": 0.5, "k_n_N_per_mm": 0.5},
        "comparison": None,
    }
    model = pd.DataFrame({"time_s": times, "theta_r_deg": np.where(times > 0.3, 30.0, np.nan)})
    return dict(name="exp1", video_path=video, video_codec=codec, theta_df=th, synced=synced,
                pressure_log=pressure_log, ft_log=ft_log, video_start_s=VIDEO_START, events=events,
                model_theta_r=model, recording_id="test-rec")


def _write(path: Path, inp: dict, **kw) -> Path:
    """write_recording of the keyword parts :func:`_inputs` gives (recording_id passed on)."""
    parts = dict(inp)
    rid = parts.pop("recording_id", None)
    return write_recording(path, RecordingInputs(**parts), recording_id=rid, **kw)


def _ns(seconds) -> np.ndarray:
    return np.round(np.asarray(seconds, float) * 1e9).astype(np.int64)


def _read(path: Path) -> dict[str, dict]:
    """entity -> {"static": [batch...], "temporal": [batch...]} as pyarrow RecordBatches."""
    out: dict[str, dict] = defaultdict(lambda: {"static": [], "temporal": []})
    for ch in rc.RrdReader(path).stream():
        out[ch.entity_path]["static" if ch.is_static else "temporal"].append(ch.to_record_batch())
    return out


def _column(batches, name: str) -> list:
    vals = []
    for b in batches:
        if name in b.schema.names:
            vals.extend(b.column(name).to_pylist())
    return vals


def _times(batches, component: str, timeline: str = "video_time") -> np.ndarray:
    t = []
    for b in batches:
        if component in b.schema.names:
            t.extend(b.column(timeline).cast("int64").to_pylist())
    return np.asarray(t, dtype=np.int64)


def _sorted_scalars(batches, component: str = "Scalars:scalars") -> tuple[np.ndarray, np.ndarray]:
    """Times (ns) and values, (N,) for one series or (N, k) for k, sorted by time."""
    t = _times(batches, component)
    rows = [x if len(x) != 1 else x[0] for x in _column(batches, component)]
    v = np.array([np.asarray(r, dtype=float) if isinstance(r, list) else r for r in rows], dtype=float)
    o = np.argsort(t, kind="stable")
    return t[o], v[o]


@pytest.fixture(scope="module")
def h264_recording(h264, tmp_path_factory):
    inp = _inputs(h264, "h264")
    out = tmp_path_factory.mktemp("out") / "rec.rrd"
    assert _write(out, inp) == out
    return out, inp, _read(out)


def test_file_complete_and_no_temp_left(h264_recording):
    out, _, _ = h264_recording
    assert out.is_file() and out.stat().st_size > 0
    assert sorted(p.name for p in out.parent.iterdir()) == [out.name]
    r = rc.RrdReader(out)
    (entry,) = r.recordings()
    assert entry.application_id == "rotrack" and entry.recording_id == "test-rec"
    assert r.blueprints(), "default blueprint stored"
    assert "/plots/theta" in str(r.store().summary())  # needs the footer


def test_entities_exist(h264_recording):
    _, _, ents = h264_recording
    for e in ("/camera/video", "/camera/markers", "/plots/theta", "/plots/pressure", "/plots/ft",
              "/events", "/phase", "/tracking", "/summary"):
        assert e in ents, e


def test_nothing_before_frame_zero_and_one_timeline(h264_recording):
    """The viewer opens at the earliest logged time: that must be video frame 0 (logs start 0.5 s earlier)."""
    out, _, _ = h264_recording
    first = {}
    for ch in rc.RrdReader(out).stream().filter(is_static=False):
        b = ch.to_record_batch()
        idx = [f.name for f in b.schema if f.metadata and f.metadata.get(b"rerun:kind") == b"index"]
        assert idx == ["video_time"], (ch.entity_path, idx)
        first[ch.entity_path] = min(first.get(ch.entity_path, 2**62), min(b.column("video_time").cast("int64").to_pylist()))
    assert min(first.values()) == 0
    assert first["/camera/video"] == 0 and first["/plots/pressure"] >= 0 and first["/plots/ft"] >= 0


def test_video_by_reference(h264_recording, h264):
    _, inp, ents = h264_recording
    static = ents["/camera/video"]["static"]
    assert _column(static, "AssetVideo:media_type") == [["video/mp4"]]
    assert len(_column(static, "AssetVideo:blob")[0][0]) == h264.stat().st_size
    assert _column(static, "Transform3D:translation") == [[[-0.5, -0.5, 0.0]]]
    temporal = ents["/camera/video"]["temporal"]
    assert not _column(temporal, "EncodedImage:blob")
    ts = np.array([x[0] for x in _column(temporal, "VideoFrameReference:timestamp")])
    assert len(ts) == N_FRAMES
    t = _times(temporal, "VideoFrameReference:timestamp")
    np.testing.assert_array_equal(t, ts - ts[0])
    # the video's frame times agree with the tracker's (to < 1 µs: container rounding)
    np.testing.assert_allclose(np.sort(t), _ns(inp["theta_df"].time_s), atol=1000)


def test_theta_and_model_one_row_per_frame(h264_recording):
    _, inp, ents = h264_recording
    th, model = inp["theta_df"], inp["model_theta_r"]
    t, v = _sorted_scalars(ents["/plots/theta"]["temporal"])
    assert v.shape == (N_FRAMES, 2)
    np.testing.assert_array_equal(t, _ns(th.time_s))  # to the nanosecond
    np.testing.assert_array_equal(v[:, 0], th.theta_deg.to_numpy())  # NaN (a gap) on the lost frames
    assert np.isnan(v[10:13, 0]).all()
    np.testing.assert_array_equal(v[:, 1], model.theta_r_deg.to_numpy())
    names = _column(ents["/plots/theta"]["static"], "SeriesLines:names")
    assert names == [["θ measured (deg)", "θ_r model (deg)"]]


def test_logs_on_video_timeline_from_frame_zero(h264_recording):
    _, inp, ents = h264_recording
    pl, ft = inp["pressure_log"], inp["ft_log"]
    t, v = _sorted_scalars(ents["/plots/pressure"]["temporal"])
    after = (pl.log_time_s - VIDEO_START).to_numpy() >= 0
    assert 0 < after.sum() == len(v) < len(pl)  # the samples before the video are not on video_time
    np.testing.assert_array_equal(t, _ns(pl.log_time_s[after] - VIDEO_START))
    np.testing.assert_array_equal(v, pl.pressure_bar[after].to_numpy())
    # the F/T sensor: one entity, one row per sample, force and torque lists (float32: faithful here)
    ftb = ents["/plots/ft"]["temporal"]
    t_ft = _times(ftb, "ft:force")
    after = (ft.log_time_s - VIDEO_START).to_numpy() >= 0
    np.testing.assert_array_equal(np.sort(t_ft), _ns(ft.log_time_s[after] - VIDEO_START))
    force = np.array([r[0] for r in _column(ftb, "ft:force")])
    torque = np.array([r[0] for r in _column(ftb, "ft:torque")])
    assert force.shape == (after.sum(), 3) and torque.shape == (after.sum(), 3)
    np.testing.assert_allclose(force, ft.loc[after, ["fx_N", "fy_N", "fz_N"]].to_numpy(), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(torque, ft.loc[after, ["tx_Nm", "ty_Nm", "tz_Nm"]].to_numpy(), rtol=1e-6, atol=1e-6)
    b = next(iter(ftb))
    assert str(b.schema.field("ft:force").type) == "list<item: fixed_size_list<item: float>[3]>"


def test_markers_all_dots_per_frame_nan_where_unseen(h264_recording):
    _, inp, ents = h264_recording
    th = inp["theta_df"]
    mk = ents["/camera/markers"]["temporal"]
    pos = _column(mk, "Points2D:positions")
    t = _times(mk, "Points2D:positions")
    assert len(pos) == N_FRAMES and all(len(p) == 3 for p in pos)  # one row per frame, all three dots
    by_t = dict(zip(t.tolist(), pos))
    f0 = np.array(by_t[int(_ns(th.time_s[0]))], dtype=float)
    np.testing.assert_allclose(f0, [[th.m0_x_px[0], th.m0_y_px[0]], [th.m1_x_px[0], th.m1_y_px[0]],
                                    [th.m2_x_px[0], th.m2_y_px[0]]], atol=1e-4)
    f31 = np.array(by_t[int(_ns(th.time_s[31]))], dtype=float)
    assert np.isfinite(f31[:2]).all() and np.isnan(f31[2]).all()  # dot 2 not seen
    assert np.isnan(np.array(by_t[int(_ns(th.time_s[11]))], dtype=float)).all()  # lost: nothing drawn
    st = ents["/camera/markers"]["static"]
    assert _column(st, "Points2D:keypoint_ids") == [[0, 1, 2]] and _column(st, "Points2D:class_ids") == [[0]]
    ctx = _column(st, "AnnotationContext:context")[0][0][0]
    kp = {k["id"]: k["label"] for k in ctx["class_description"]["keypoint_annotations"]}
    assert kp == {0: "dot 0", 1: "dot 1", 2: "dot 2"}
    # every pair connected: the stick is drawn through whichever >= 2 dots are seen
    assert sorted((c["keypoint0"], c["keypoint1"]) for c in ctx["class_description"]["keypoint_connections"]) == \
        [(0, 1), (0, 2), (1, 2)]


def test_events_phase_and_tracking(h264_recording):
    _, inp, ents = h264_recording
    ev = inp["events"]
    texts = _column(ents["/events"]["temporal"], "TextLog:text")
    levels = _column(ents["/events"]["temporal"], "TextLog:level")
    assert len(texts) == 4
    flat = [t[0] for t in texts]
    assert any(s.startswith("rotation onset") for s in flat) and any(s.startswith("flip-out") for s in flat)
    assert sum(s.startswith("rest angle") for s in flat) == 2
    assert ["WARN"] in levels
    t_ev = np.sort(_times(ents["/events"]["temporal"], "TextLog:text"))
    # rest plateau 1 placed from its log-clock start, plateau 2 from start_time_s
    np.testing.assert_array_equal(t_ev, np.sort(_ns([ev["onset"]["time_s"], ev["flipout"]["time_s"],
                                                     (VIDEO_START + 0.1) - VIDEO_START, 0.9])))
    ph = ents["/phase"]["temporal"]
    assert [s[0] for s in _column(ph, "StateChange:state")] == ["held", "rotating", "flipped out"]
    np.testing.assert_array_equal(_times(ph, "StateChange:state"),
                                  _ns([0.0, ev["onset"]["time_s"], ev["flipout"]["time_s"]]))
    tr = [s[0] for s in _column(ents["/tracking"]["temporal"], "StateChange:state")]
    assert tr == ["tracked", "lost", "tracked", "interpolated", "tracked"]
    summary = _column(ents["/summary"]["static"], "TextDocument:text")[0][0]
    assert "exp1" in summary and "mu" in summary


def test_mpeg4_falls_back_to_jpeg(mpeg4, tmp_path):
    inp = _inputs(mpeg4, "mpeg4")
    inp.update(pressure_log=None, ft_log=None, video_start_s=None, events=None, model_theta_r=None)
    out = tmp_path / "fallback.rrd"
    _write(out, inp)
    ents = _read(out)
    vid = ents["/camera/video"]
    assert not _column(vid["static"], "AssetVideo:blob")
    blobs = _column(vid["temporal"], "EncodedImage:blob")
    assert len(blobs) == N_FRAMES
    assert all(bytes(b[0][:2]) == b"\xff\xd8" for b in blobs)  # JPEG SOI
    assert set(x[0] for x in _column(vid["temporal"], "EncodedImage:media_type")) == {"image/jpeg"}
    np.testing.assert_array_equal(np.sort(_times(vid["temporal"], "EncodedImage:blob")),
                                  _ns(inp["theta_df"].time_s))
    # pressure / the sensor's normal force from the synced table when no raw logs are given
    t, v = _sorted_scalars(ents["/plots/pressure"]["temporal"])
    np.testing.assert_array_equal(t, _ns(inp["synced"].time_s))
    pre = np.array([r[0] for r in _column(ents["/plots/ft"]["temporal"], "ft:force")])
    np.testing.assert_allclose(pre[:, 0], inp["synced"].normal_N.to_numpy(), rtol=1e-6)  # only normal_N here
    assert "/events" not in ents
    assert [s[0] for s in _column(ents["/phase"]["temporal"], "StateChange:state")] == ["held"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fallback.rrd"]


def test_jpeg_downscaled_and_mapped_to_source_pixels(tmp_path):
    import cv2

    video = _make_video(tmp_path / "wide.mp4", "mpeg4", n=4, w=640, h=480)
    times = _pts_times(video)
    th = pd.DataFrame({"frame": np.arange(4), "time_s": times, "theta_deg": 0.0, "m0_x_px": 1.0, "m0_y_px": 2.0})
    out = tmp_path / "wide.rrd"
    write_recording(out, RecordingInputs(name="w", video_path=video, video_codec="mpeg4", theta_df=th),
                    jpeg_max_width=320)
    ents = _read(out)
    blob = bytes(_column(ents["/camera/video"]["temporal"], "EncodedImage:blob")[0][0])
    img = cv2.imdecode(np.frombuffer(blob, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (240, 320, 3)
    st = ents["/camera/video"]["static"]
    assert _column(st, "Transform3D:scale") == [[[2.0, 2.0, 1.0]]]
    assert _column(st, "Transform3D:translation") == [[[-0.5, -0.5, 0.0]]]


def test_av1_decoder_name_is_embedded_by_reference(tmp_path):
    """probe() may report the decoder (libdav1d); the codec is av1, which the viewer decodes natively."""
    video = _make_video(tmp_path / "clip_av1.mp4", "libsvtav1", n=8)
    th = pd.DataFrame({"frame": np.arange(8), "time_s": _pts_times(video), "theta_deg": 0.0})
    assert viewer.canonical_codec("libdav1d") == "av1" and viewer.canonical_codec("h264") == "h264"
    out = write_recording(tmp_path / "av1.rrd", RecordingInputs(name="a", video_path=video, video_codec="libdav1d",
                                                                theta_df=th))
    ents = _read(out)
    assert len(_column(ents["/camera/video"]["static"], "AssetVideo:blob")[0][0]) == video.stat().st_size
    assert not _column(ents["/camera/video"]["temporal"], "EncodedImage:blob")
    assert "av1" in _column(ents["/summary"]["static"], "TextDocument:text")[0][0]


def test_smallest_faithful_types():
    sensor = np.round(np.random.default_rng(0).normal(0, 5, 1000), 5)  # a 1e-5 N resolution log
    assert viewer.smallest_faithful(sensor).dtype == np.float32
    assert viewer.data_resolution(sensor) == pytest.approx(1e-5)
    fine = np.round(np.random.default_rng(0).normal(0, 5e4, 1000), 9)  # 1e-9 steps on 5e4: float32 would lose them
    assert viewer.smallest_faithful(fine).dtype == np.float64
    assert viewer.smallest_faithful(np.random.default_rng(0).normal(size=10)).dtype == np.float64  # computed values


def test_bad_theta_df_leaves_nothing(h264, tmp_path):
    inp = _inputs(h264, "h264")
    inp["theta_df"] = inp["theta_df"].drop(columns="time_s")
    out = tmp_path / "bad.rrd"
    with pytest.raises(InputError, match="time_s"):
        _write(out, inp)
    assert list(tmp_path.iterdir()) == []


def test_failure_mid_write_leaves_nothing(h264, tmp_path, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(viewer, "_log_events", boom)  # after video, markers and plots are written
    out = tmp_path / "mid.rrd"
    out_prev = tmp_path / "keep.txt"
    out_prev.write_text("x")
    with pytest.raises(RuntimeError, match="disk full"):
        _write(out, _inputs(h264, "h264"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


def test_raw_logs_need_video_start(h264, tmp_path):
    inp = _inputs(h264, "h264")
    inp.update(video_start_s=None, synced=None)
    with pytest.raises(InputError, match="video_start_s"):
        _write(tmp_path / "x.rrd", inp)
    assert list(tmp_path.iterdir()) == []


def test_video_start_read_from_synced(h264, tmp_path):
    inp = _inputs(h264, "h264")
    inp.update(video_start_s=None)
    out = _write(tmp_path / "s.rrd", inp)
    t, _ = _sorted_scalars(_read(out)["/plots/pressure"]["temporal"])
    pl = inp["pressure_log"]
    after = (pl.log_time_s - VIDEO_START).to_numpy() >= 0
    np.testing.assert_allclose(t, _ns(pl.log_time_s[after] - VIDEO_START), atol=1000)


def test_no_markers_no_status_minimal(h264, tmp_path):
    times = _pts_times(h264)
    th = pd.DataFrame({"frame": np.arange(len(times)), "time_s": times, "theta_deg": np.zeros(len(times))})
    out = write_recording(tmp_path / "m.rrd", RecordingInputs(name="m", video_path=h264, video_codec="h264", theta_df=th))
    ents = _read(out)
    assert "/camera/video" in ents and "/plots/theta" in ents and "/phase" in ents
    assert "/camera/markers" not in ents and "/plots/pressure" not in ents and "/plots/ft" not in ents


def test_sample_recording_beyond_the_video_at_most_1_5x_the_logs(tmp_path):
    """Issue 12: the .rrd minus the embedded video <= 1.5 x the raw log CSVs, on the bundled sample."""
    from rotrack.analysis.pipeline import process_experiment

    sample = Path(__file__).resolve().parents[1] / "videos" / "sample"
    res = process_experiment(sample, out_dir=tmp_path)
    beyond = res.recording.stat().st_size - (sample / "video.mp4").stat().st_size
    logs = (sample / "ft.csv").stat().st_size + (sample / "pressure.csv").stat().st_size
    assert beyond <= 1.5 * logs, (beyond, logs, beyond / logs)


def test_stiffness_recording_plots_over_pressure(tmp_path):
    from rerun.chunk import RrdReader

    from rotrack.analysis.viewer import write_stiffness_recording

    rows = [dict(offset_mm=off, pressure_bar=P, preload_N=10 * P, k_x_N_per_mm=0.3, k_y_N_per_mm=0.5 + P,
                 k_z_N_per_mm=0.16 + off / 1000) for off in (20.0, 30.0) for P in (0.2, 0.4, 0.6)]
    path = write_stiffness_recording(tmp_path / "st.rrd", pd.DataFrame(rows))
    counts: dict[str, int] = {}
    for ch in RrdReader(str(path)).stream().filter(is_static=False):
        counts[str(ch.entity_path)] = counts.get(str(ch.entity_path), 0) + ch.to_record_batch().num_rows
    assert counts["/stiffness/k_y/offset_30mm"] == 3
    assert set(counts) >= {f"/stiffness/{k}/offset_{o}mm" for k in ("k_x", "k_y", "k_z", "preload") for o in (20, 30)}
    assert [p.name for p in tmp_path.iterdir()] == ["st.rrd"]
