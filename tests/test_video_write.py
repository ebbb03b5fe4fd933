"""Tests of the video writer (tracker.video.write_video): real files, read back by PyAV and OpenCV."""

from __future__ import annotations

import datetime as dt

import av
import cv2
import numpy as np
import pytest

from rotrack.errors import InputError
from rotrack.tracker.video import WRITE_CODECS, probe, write_video


def _cv2_times(path) -> list[float]:
    cap = cv2.VideoCapture(str(path))
    got = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        got.append(cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0)
    cap.release()
    return got


def test_write_video_vfr_roundtrip(tmp_path):
    rng = np.random.default_rng(0)
    ticks = np.concatenate([[0], np.cumsum(rng.integers(1500, 6000, 24))])   # 90 kHz ticks
    times = ticks / 90000.0
    frames = (np.full((120, 160, 3), 8 * k, np.uint8) for k in range(times.size))
    path = tmp_path / "vfr.mp4"
    write_video(path, frames, times_s=times)
    assert av.open(str(path)).streams.video[0].codec_context.name == "h264"
    got = _cv2_times(path)
    assert len(got) == times.size
    np.testing.assert_allclose(got, times, rtol=0, atol=1e-6)
    assert [p.name for p in tmp_path.iterdir()] == ["vfr.mp4"]      # no temporary left over


def test_write_video_cfr_and_av1(tmp_path):
    frames = [np.full((64, 96, 3), 20 * k, np.uint8) for k in range(6)]
    write_video(tmp_path / "cfr.mp4", iter(frames), fps=25.0)
    np.testing.assert_allclose(_cv2_times(tmp_path / "cfr.mp4"), np.arange(6) / 25.0, atol=1e-6)
    write_video(tmp_path / "av1.mp4", frames, codec="av1", crf=40)
    with av.open(str(tmp_path / "av1.mp4")) as c:
        assert c.streams.video[0].codec_context.codec.id == av.Codec("libdav1d").id
        assert sum(1 for _ in c.decode(video=0)) == 6


def test_write_video_hevc_vfr_keeps_times_and_pixels(tmp_path):
    times = np.array([0, 3003, 6006, 9300, 12000, 15003, 18006, 21500]) / 90000.0
    frames = [np.full((96, 128, 3), (30 * k, 200 - 20 * k, 90), np.uint8) for k in range(times.size)]
    path = tmp_path / "hevc.mp4"
    write_video(path, frames, times_s=times, codec="hevc", crf=18, preset="ultrafast")
    with av.open(str(path)) as c:
        st = c.streams.video[0]
        assert st.codec_context.name == "hevc"
        dec = [(float(f.pts * st.time_base), f.to_ndarray(format="bgr24")) for f in c.decode(st)]
    np.testing.assert_allclose([t for t, _ in dec], times, atol=1e-9)
    for (_, img), want in zip(dec, frames):            # flat colours survive CRF 18 within a few levels
        assert np.abs(img.astype(int) - want.astype(int)).max() <= 6


def test_write_video_creation_time_and_faststart(tmp_path):
    path = tmp_path / "ct.mp4"
    write_video(path, [np.zeros((64, 64, 3), np.uint8)] * 3, creation_time=dt.datetime(2026, 3, 4, 10, 15, 2))
    assert probe(path).creation_time == dt.datetime(2026, 3, 4, 10, 15, 2, tzinfo=dt.timezone.utc)
    data = path.read_bytes()
    assert data.index(b"moov") < data.index(b"mdat")   # index first: a cut file still opens


def test_write_video_rejects_bad_input_and_leaves_no_file(tmp_path):
    path = tmp_path / "bad.mp4"
    img = np.zeros((120, 160, 3), np.uint8)
    cases = [
        (dict(frames=[np.zeros((120, 161, 3), np.uint8)]),
         "frames = size 161x120 is invalid: expected even width and height (yuv420p)"),
        (dict(frames=[img], codec="vp9"), "codec = 'vp9' is invalid: expected one of 'h264', 'hevc', 'av1'"),
        (dict(frames=[img] * 3, times_s=[0.0, 0.1]),
         "times_s = 2 times is invalid: expected one time per frame (more than 2 frames given)"),
        (dict(frames=[img] * 3, times_s=[0.0, 0.1, 0.2, 0.3]),
         "times_s = 4 times is invalid: expected one time per frame (3 frames given)"),
        (dict(frames=[img] * 2, times_s=[0.0, 0.0]),
         "times_s = t[0] = 0.0, t[1] = 0.0 is invalid: expected strictly increasing times"),
        (dict(frames=[img, np.zeros((120, 162, 3), np.uint8)]),
         "frames[1] = shape (120, 162, 3) is invalid: expected the size of frame 0, (120, 160, 3)"),
        (dict(frames=[img], crf=52), "crf = 52 is invalid: expected an integer >= 0 and <= 51"),
        (dict(frames=[img], codec="hevc", preset="turbo"), "preset = 'turbo' is invalid: expected one of ultrafast"),
        (dict(frames=[img], codec="av1", preset=14), "preset = 14 is invalid: expected an integer >= 0 and <= 13"),
        (dict(frames=[]), "frames = no frames is invalid: expected at least one frame"),
        (dict(frames=[img], fps=0), "fps = 0 is invalid: expected a finite number > 0"),
    ]
    for kwargs, message in cases:
        frames = kwargs.pop("frames")
        with pytest.raises(InputError) as exc:
            write_video(path, frames, **kwargs)
        assert str(exc.value).startswith(message), str(exc.value)
        assert "\n" not in str(exc.value)
    assert list(tmp_path.iterdir()) == []


def test_every_write_codec_is_an_encoder_pyav_has():
    for name, encoder in WRITE_CODECS.items():
        assert av.Codec(encoder, "w").type == "video", name
