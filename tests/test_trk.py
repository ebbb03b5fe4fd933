"""Tracker .trk interop: reading real and synthetic files, θ from two tracks, compare, export."""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rotrack.analysis.trk import read_trk, theta_from_tracks
from rotrack.analysis.trk_compare import compare_trk, format_stats, frame_ranges, run_compare
from rotrack.analysis.trk_export import format_tracker_number, write_tracker_txt, write_trk
from rotrack.errors import InputError

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
DIABOLO = ("tracker_diabolo", "DiaboloChallengeUniOvi_Diabolo Rotation around CM.trk")
CAR = ("tracker_car_loop", "Car in a loop with friction.trk")


def _real(*parts: str) -> Path:
    p = REALDATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real data not available: {p}")
    return p


# --------------------------------------------------------------------------- synthetic .trk
T = "org.opensourcephysics.cabrillo.tracker."
M = "org.opensourcephysics.media.core."


def _trk_xml(tracks: dict[str, dict[int, tuple[float, float]]], *, video: str = "videos/v.mp4",
             coords=(320.0, 240.0, 0.0, 1.0, 1.0), delta_t: float = 40.0, root_class: str = T + "TrackerPanel",
             extra_tracks: str = "") -> str:
    xo, yo, ang, xs, ys = coords
    items = []
    for name, pts in tracks.items():
        fd = "".join(
            f'<property name="[{n}]" type="object"><object class="{T}PointMass$FrameData">'
            f'<property name="x" type="double">{x!r}</property><property name="y" type="double">{y!r}</property>'
            f"</object></property>\n"
            for n, (x, y) in sorted(pts.items())
        )
        items.append(
            f'<property name="item" type="object"><object class="{T}PointMass">'
            f'<property name="mass" type="double">0.5</property><property name="name" type="string">{name}</property>'
            f'<property name="framedata" type="array" class="[L{T}PointMass$FrameData;">\n{fd}</property>'
            f"</object></property>\n"
        )
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<object class="{root_class}">\n'
        '<property name="videoclip" type="object"><object class="' + M + 'VideoClip">'
        '<property name="video" type="object"><object class="org.opensourcephysics.media.xuggle.XuggleVideo">'
        f'<property name="path" type="string">{video}</property></object></property>'
        '<property name="startframe" type="int">0</property><property name="stepsize" type="int">1</property>'
        '<property name="stepcount" type="int">30</property><property name="starttime" type="double">0.0</property>'
        "</object></property>\n"
        '<property name="clipcontrol" type="object"><object class="' + M + 'StepperClipControl">'
        f'<property name="delta_t" type="double">{delta_t!r}</property></object></property>\n'
        '<property name="coords" type="object"><object class="' + M + 'ImageCoordSystem">'
        '<property name="framedata" type="array" class="[L' + M + 'ImageCoordSystem$FrameData;">'
        '<property name="[0]" type="object"><object class="' + M + 'ImageCoordSystem$FrameData">'
        f'<property name="xorigin" type="double">{xo!r}</property><property name="yorigin" type="double">{yo!r}</property>'
        f'<property name="angle" type="double">{ang!r}</property><property name="xscale" type="double">{xs!r}</property>'
        f'<property name="yscale" type="double">{ys!r}</property></object></property></property></object></property>\n'
        '<property name="tracks" type="collection" class="java.util.ArrayList">\n'
        + extra_tracks + "".join(items) + "</property>\n</object>\n"
    )


def _write(tmp_path: Path, text: str | bytes, name: str = "x.trk", video: bool = True) -> Path:
    p = tmp_path / name
    p.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    if video:
        (tmp_path / "videos").mkdir(exist_ok=True)
        (tmp_path / "videos" / "v.mp4").write_bytes(b"")
    return p


def _rotating(frames, theta_deg, *, start_deg=30.0, r=50.0, c=(300.0, 200.0)):
    """A fixed at c, B at angle start+θ (CCW on screen, image y down)."""
    a, b = {}, {}
    for n, th in zip(frames, theta_deg):
        phi = math.radians(start_deg + th)
        a[int(n)] = c
        b[int(n)] = (c[0] + r * math.cos(phi), c[1] - r * math.sin(phi))
    return {"A": a, "B": b}


# --------------------------------------------------------------------------- real files
def test_read_diabolo_real():
    trk = read_trk(_real(*DIABOLO))
    assert trk.track_names == ["masa A", "masa B"]
    a, b = trk.track("masa A"), trk.track("masa B")
    assert len(a.data) == 172 and len(b.data) == 173
    assert sorted(set(range(174)) - set(a.frames)) == [2, 3]
    assert sorted(set(range(174)) - set(b.frames)) == [3]
    assert a.mass == pytest.approx(0.011)
    assert tuple(a.data.iloc[0]) == (0, 1535.5, 258.0)
    assert tuple(a.data.iloc[-1]) == (173, 65.5, 988.25)
    assert trk.video_path == REALDATA / "tracker_diabolo" / "videos" / "DiaboloChallengeUniOvi_Diabolo Rotation around CM.mp4"
    assert trk.video_class.endswith("XuggleVideo") and not trk.is_image_sequence
    assert (trk.width, trk.height, trk.video_framecount) == (1920.0, 1080.0, 174)
    assert (trk.startframe, trk.stepsize, trk.stepcount) == (0, 1, 174)
    assert trk.starttime_ms == 0.0 and trk.delta_t_ms == 12.5
    assert trk.time_s(8) == pytest.approx(0.1)
    cf = trk.coords.at(100)
    assert cf.xorigin == pytest.approx(1552.1628934505902)
    assert cf.yorigin == pytest.approx(276.6765005719715)
    assert cf.angle_deg == pytest.approx(-0.5)
    assert cf.xscale == cf.yscale == pytest.approx(409.8056734369308)
    assert ("cm A", "CenterOfMass") in trk.other_tracks
    th = theta_from_tracks(trk, "masa A", "masa B")
    assert len(th) == 172 and th["theta_deg"].iloc[0] == 0.0
    assert th["theta_deg"].iloc[-1] < -10 * 360  # spins clockwise on screen, many turns


def test_read_car_real_image_sequence_and_coords():
    trk = read_trk(_real(*CAR))
    assert trk.track_names == ["masa A"]
    d = trk.track("masa A").data
    assert list(d["frame"]) == list(range(53))
    assert tuple(d.iloc[0]) == (0, pytest.approx(737.6674937965261), pytest.approx(539.8511166253102))
    assert trk.is_image_sequence and trk.video_class.endswith("ImageVideo")
    assert trk.video_path.name == "Car in a loop with friction00.jpg" and trk.video_path.is_file()
    assert trk.delta_t_ms == pytest.approx(4.166666666666667)  # 240 fps
    assert (trk.startframe, trk.stepcount, trk.video_framecount) == (0, 53, 53)
    cf = trk.coords.at(0)
    assert (cf.xorigin, cf.yorigin) == (pytest.approx(615.9331476323121), pytest.approx(538.2729805013928))
    assert cf.angle_deg == pytest.approx(1.273030020056704)
    assert cf.xscale == pytest.approx(5763.384311147731)
    # origin -> (0, 0); one scale length along the rotated x axis (CCW on screen) -> (1, 0)
    phi = math.radians(cf.angle_deg)
    X, Y = trk.to_world([cf.xorigin, cf.xorigin + cf.xscale * math.cos(phi)],
                        [cf.yorigin, cf.yorigin - cf.xscale * math.sin(phi)], [0, 0])
    assert np.allclose(X, [0, 1]) and np.allclose(Y, [0, 0], atol=1e-12)


def test_latin1_file_declaring_utf8(tmp_path):
    text = _trk_xml({"masa Á": {0: (1.0, 2.0)}, "B": {0: (3.0, 4.0)}},
                    extra_tracks=f'<property name="item" type="object"><object class="{T}TapeMeasure">'
                    '<property name="name" type="string">vara de calibración</property></object></property>\n')
    p = _write(tmp_path, text.encode("latin-1"))
    with pytest.raises(UnicodeDecodeError):
        p.read_bytes().decode("utf-8")
    trk = read_trk(p)
    assert trk.track_names == ["masa Á", "B"]
    assert trk.other_tracks == (("vara de calibración", "TapeMeasure"),)
    assert tuple(trk.track("masa Á").data.iloc[0]) == (0, 1.0, 2.0)


# --------------------------------------------------------------------------- θ from tracks
def test_theta_from_two_tracks_known_rotation(tmp_path):
    frames = [n for n in range(30) if n != 7]
    truth = [25.0 * n for n in frames]  # 725° in all: crosses ±180 several times
    tracks = _rotating(frames, truth)
    del tracks["B"][12]  # B unmarked on 12: not a common frame
    p = _write(tmp_path, _trk_xml(tracks, coords=(100.0, 50.0, 20.0, 2.0, 2.0)))
    th = theta_from_tracks(read_trk(p), "A", "B")
    exp_frames = [n for n in frames if n != 12]
    assert list(th["frame"]) == exp_frames
    assert np.allclose(th["theta_deg"], [25.0 * n for n in exp_frames], atol=1e-9)
    assert np.allclose(th["tracker_time_s"], np.array(exp_frames) * 0.040)
    # B -> A is the same rotation (relative); world frame with a fixed axes angle too
    assert np.allclose(theta_from_tracks(p, "B", "A")["theta_deg"], th["theta_deg"], atol=1e-9)
    assert np.allclose(theta_from_tracks(p, "A", "B", world=True)["theta_deg"], th["theta_deg"], atol=1e-9)


def test_theta_clockwise_is_negative(tmp_path):
    p = _write(tmp_path, _trk_xml(_rotating(range(5), [-10.0 * n for n in range(5)])))
    assert np.allclose(theta_from_tracks(p, "A", "B")["theta_deg"], [0, -10, -20, -30, -40])


# --------------------------------------------------------------------------- compare
def _auto_table(frames, theta, status):
    return pd.DataFrame({"frame": frames, "time_s": np.asarray(frames) / 25.0, "theta_deg": theta,
                         "status": status, "dots_used": 2, "residual_px": 0.1})


def test_compare_known_offset_and_missing_frames(tmp_path):
    ref_frames = [n for n in range(20) if n != 5]
    p = _write(tmp_path, _trk_xml(_rotating(ref_frames, [10.0 * n for n in ref_frames])))
    frames = np.arange(25)
    theta = 10.0 * (frames - 3) + 0.0  # rotrack: first tracked frame 3, θ relative to it
    theta[10] += 0.5                     # one frame off by 0.5°
    status = np.array(["tracked"] * 25, dtype=object)
    theta[:3] = np.nan
    status[:3] = "lost"
    theta[12] = np.nan
    status[12] = "lost"
    status[15] = "interpolated"
    pf, st = compare_trk(p, tracks=("A", "B"), auto_df=_auto_table(frames, theta, status))
    assert st["align_frame"] == 3
    assert st["n_ref"] == 19 and st["n_auto"] == 21
    assert st["n_common"] == 15  # 3..19 without 5 and 12
    assert st["offset_deg"] == pytest.approx(-30.0)
    assert st["rmse_deg"] == pytest.approx(math.sqrt(0.25 / 15))
    assert st["max_abs_deg"] == pytest.approx(0.5) and st["max_abs_frame"] == 10
    assert st["mean_deg"] == pytest.approx(0.5 / 15)
    assert st["n_ref_only"] == 4 and st["ref_only_ranges"] == [(0, 2), (12, 12)]
    assert st["n_auto_only"] == 6 and st["auto_only_ranges"] == [(5, 5), (20, 24)]
    row = pf.set_index("frame")
    assert row.loc[3, "theta_ref_deg"] == 0 and row.loc[3, "theta_auto_deg"] == 0
    assert row.loc[19, "diff_deg"] == pytest.approx(0.0, abs=1e-9)
    assert row.loc[15, "status"] == "interpolated" and row.loc[12, "side"] == "ref_only"
    assert np.isnan(row.loc[22, "diff_deg"]) and row.loc[22, "side"] == "auto_only"
    text = format_stats(st)
    assert "15 common frames" in text and "0-2, 12" in text and "20-24" in text
    # tracked only
    _, st2 = compare_trk(p, tracks=("A", "B"), auto_df=_auto_table(frames, theta, status), statuses=("tracked",))
    assert st2["n_common"] == 14


def test_compare_without_common_frames(tmp_path):
    p = _write(tmp_path, _trk_xml(_rotating(range(10), [5.0 * n for n in range(10)])))
    pf, st = compare_trk(p, tracks=("A", "B"), auto_df=None, auto_error="v.mp4: no marker pattern found")
    assert st["n_common"] == 0 and math.isnan(st["rmse_deg"]) and st["align_frame"] is None
    assert st["ref_only_ranges"] == [(0, 9)] and st["n_auto_only"] == 0
    assert pf["diff_deg"].isna().all() and len(pf) == 10
    text = format_stats(st)
    assert "0 common frames" in text and "no marker pattern found" in text
    # disjoint frames
    auto = _auto_table(np.arange(20, 25), np.zeros(5), ["tracked"] * 5)
    _, st = compare_trk(p, tracks=("A", "B"), auto_df=auto)
    assert st["n_common"] == 0 and st["auto_only_ranges"] == [(20, 24)]


def test_frame_ranges():
    assert frame_ranges([5, 1, 2, 3, 9, 10]) == [(1, 3), (5, 5), (9, 10)]
    assert frame_ranges([]) == []


def test_run_compare_on_diabolo_runs():
    """rotrack on the real diabolo: the machinery runs; agreement is not asserted (no dots)."""
    trk = _real(*DIABOLO)
    pf, st = run_compare(trk, "masa A,masa B", colour="red", roi=(1440, 170, 240, 220))
    assert st["n_ref"] == 172
    assert st["n_common"] + st["n_ref_only"] == 172
    assert st["roi"] == (1440, 170, 240, 220)
    assert "masa A" in format_stats(st)


# --------------------------------------------------------------------------- export
def _theta_df(n=12):
    frames = np.arange(n)
    df = pd.DataFrame({"frame": frames, "time_s": frames / 30.0, "theta_deg": frames * 3.0,
                       "status": "tracked", "dots_used": 3, "residual_px": 0.2})
    rng = np.random.default_rng(1)
    for i in range(3):
        df[f"m{i}_x_px"] = 100 + 40 * i + rng.uniform(-1, 1, n) + 1e-7 * np.pi
        df[f"m{i}_y_px"] = 200 - 10 * i + rng.uniform(-1, 1, n)
    df.loc[4, ["m1_x_px", "m1_y_px"]] = np.nan
    df.loc[[0, 1], ["m2_x_px", "m2_y_px"]] = np.nan
    return df


def test_write_trk_round_trip(tmp_path):
    (tmp_path / "videos").mkdir()
    video = tmp_path / "videos" / "clip.mp4"
    video.write_bytes(b"")
    (tmp_path / "out").mkdir()
    out = tmp_path / "out" / "rotrack.trk"
    df = _theta_df()
    write_trk(out, df, video_path=video, fps_or_times=df["time_s"], size=(640, 480))
    text = out.read_text(encoding="utf-8")
    assert '<property name="path" type="string">../videos/clip.mp4</property>' in text
    for cls in ("TrackerPanel", "media.core.VideoClip", "StepperClipControl", "ImageCoordSystem$FrameData",
                "cabrillo.tracker.PointMass", "PointMass$FrameData", "xuggle.XuggleVideo"):
        assert cls in text
    trk = read_trk(out)
    assert trk.video_path.resolve() == video.resolve()
    assert trk.track_names == ["m0", "m1", "m2"]
    assert trk.delta_t_ms == pytest.approx(1000 / 30)
    assert (trk.startframe, trk.stepsize, trk.stepcount, trk.starttime_ms) == (0, 1, 12, 0.0)
    assert (trk.width, trk.height) == (640, 480)
    assert trk.coords.at(0).xorigin == 320 and trk.coords.at(0).yorigin == 240
    for i in range(3):
        d = trk.track(f"m{i}").data.set_index("frame")
        ok = df[f"m{i}_x_px"].notna()
        assert list(d.index) == list(df.loc[ok, "frame"])
        assert np.abs(d["x_px"].to_numpy() - df.loc[ok, f"m{i}_x_px"].to_numpy()).max() < 1e-6
        assert np.abs(d["y_px"].to_numpy() - df.loc[ok, f"m{i}_y_px"].to_numpy()).max() < 1e-6
    # θ of two exported dots equals the rotation of the line through them
    th = theta_from_tracks(trk, "m0", "m2")
    assert th["frame"].iloc[0] == 2
    # fps as a number, image sequence video
    img = tmp_path / "videos" / "f00.jpg"
    img.write_bytes(b"")
    write_trk(tmp_path / "seq.trk", df, video_path=img, fps_or_times=240.0, size=(640, 480))
    seq = read_trk(tmp_path / "seq.trk")
    assert seq.is_image_sequence and seq.delta_t_ms == pytest.approx(1000 / 240)


def test_write_tracker_txt_layout(tmp_path):
    df = _theta_df(6)
    p = tmp_path / "dots.txt"
    write_tracker_txt(p, df, fps_or_times=25.0, size=(640, 480))
    lines = p.read_text(encoding="utf-8").splitlines()
    # Tracker's Export Data / DataTool layout (../shared/notes/tracker-formats.md): one shared t column,
    # the names line with a leading delimiter, each name above its track's first data column
    assert lines[0] == "#multi:"
    assert lines[1] == "\tm0\t\tm1\t\tm2\t"
    assert lines[2] == "t\tx\ty\tx\ty\tx\ty"
    assert len(lines) == 3 + 6
    cells = [line.split("\t") for line in lines[1:]]
    assert {len(c) for c in cells} == {7}  # every line has the header's cells: no stray or trailing cell
    first = cells[2]
    assert first[0] == "0.000000E0"
    assert float(first[1]) == pytest.approx(df.loc[0, "m0_x_px"] - 320, abs=1e-4)
    assert float(first[2]) == pytest.approx(240 - df.loc[0, "m0_y_px"], abs=1e-4)
    assert first[5:7] == ["", ""]  # m2 not seen on frame 0
    assert float(first[3]) == pytest.approx(df.loc[0, "m1_x_px"] - 320, abs=1e-4)
    assert cells[3][0] == "4.000000E-2"
    # DataTool reads column 0 as the shared time and track k from column 1 + 2k: m1 of frame 1
    assert float(cells[3][1 + 2 * 1]) == pytest.approx(df.loc[1, "m1_x_px"] - 320, abs=1e-4)
    # one track: no #multi line, same layout
    write_tracker_txt(p, df[["frame", "time_s", "m0_x_px", "m0_y_px"]])
    lines = p.read_text(encoding="utf-8").splitlines()
    assert lines[:2] == ["\tm0\t", "t\tx\ty"]


def test_format_tracker_number():
    assert format_tracker_number(0.0) == "0.000000E0"
    assert format_tracker_number(123.4567891) == "1.234568E2"
    assert format_tracker_number(-0.001) == "-1.000000E-3"
    assert format_tracker_number(float("nan")) == ""
    assert format_tracker_number(2.5, decimal=",") == "2,500000E0"


# --------------------------------------------------------------------------- bad input
def test_errors(tmp_path):
    p = _write(tmp_path, "this is not xml <", "a.trk")
    with pytest.raises(InputError, match=r"a\.trk: not a Tracker \.trk file \(not XML"):
        read_trk(p)
    p = _write(tmp_path, '<?xml version="1.0"?><object class="org.example.Other"/>', "b.trk")
    with pytest.raises(InputError, match=r"b\.trk: not a Tracker \.trk file \(root is org\.example\.Other"):
        read_trk(p)
    axes = f'<property name="item" type="object"><object class="{T}CoordAxes"><property name="name" type="string">ejes</property></object></property>'
    p = _write(tmp_path, _trk_xml({}, extra_tracks=axes), "c.trk")
    with pytest.raises(InputError, match=r"c\.trk: no PointMass tracks \(tracks in the file: 'ejes' \(CoordAxes\)\)"):
        read_trk(p)
    p = _write(tmp_path, _trk_xml({"masa A": {0: (1, 2)}, "masa B": {0: (3, 4)}}), "d.trk")
    with pytest.raises(InputError, match=r"d\.trk: no PointMass track 'A'; the file has 'masa A', 'masa B'"):
        theta_from_tracks(p, "A", "B")
    with pytest.raises(InputError, match="no PointMass track 'X'"):
        compare_trk(p, tracks=("masa A", "X"), auto_df=None)
    p = _write(tmp_path, _trk_xml({"A": {0: (1, 2)}}, video="gone/missing.mp4"), "e.trk", video=False)
    with pytest.raises(InputError, match=r"e\.trk: video not found: .*gone/missing\.mp4"):
        read_trk(p)
    assert read_trk(p, check_video=False).video_path == tmp_path / "gone" / "missing.mp4"
    with pytest.raises(InputError, match="no such file"):
        read_trk(tmp_path / "nope.trk")
    z = tmp_path / "f.trz"
    with zipfile.ZipFile(z, "w") as zf:
        zf.writestr("f.trk", "x")
    with pytest.raises(InputError, match="zip"):
        read_trk(z)
    with pytest.raises(InputError, match="--tracks"):
        run_compare(tmp_path / "d.trk", "A")
