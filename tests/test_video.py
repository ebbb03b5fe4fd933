"""tracker/video.py on real encoded files: damage, timestamps, pixel formats, codecs, threads.

Every file here is a real container written by PyAV/FFmpeg (or the bundled
sample with bytes zeroed, cut or appended); the reference is a plain PyAV
decode of the same file.
"""

from __future__ import annotations

import hashlib
import re
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest

from rotrack.errors import InputError
from rotrack.tracker import artificial as A
from rotrack.tracker.video import DamagedFrameError, VideoReader, _Clock, probe, write_video

from tests.helpers import SMALL, ramp, realdata

SAMPLE = Path(__file__).resolve().parents[1] / "videos" / "sample" / "video.mp4"
TINY = A.SceneSpec(width=320, height=240, object_radius_px=60.0, marker_offsets_px=(0.0, 25.0, 46.0),
                   marker_radius_px=4.0)


# --------------------------------------------------------------------------
# helpers: writing files with PyAV, plain PyAV decoding, reading everything
# --------------------------------------------------------------------------

def encode(path: Path, frames, *, codec: str = "libx264", pix_fmt: str = "yuv420p", fmt: str | None = None,
           options: dict | None = None, rate: int = 30, tb: Fraction | None = None, stamps=None) -> Path:
    """Encode BGR frames; ``stamps(k, packet) -> (pts, dts)`` overrides the k-th packet's timestamps."""
    frames = list(frames)
    h, w = frames[0].shape[:2]
    with av.open(str(path), "w", format=fmt) as c:
        s = c.add_stream(codec, rate=rate)
        s.width, s.height, s.pix_fmt = w, h, pix_fmt
        if options:
            s.options = options
        if tb is not None:
            s.time_base = s.codec_context.time_base = tb
        k = 0

        def mux(packets):
            nonlocal k
            for p in packets:
                if stamps is not None:
                    p.pts, p.dts = stamps(k, p)
                k += 1
                c.mux(p)

        for i, img in enumerate(frames):
            vf = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="bgr24").reformat(format=pix_fmt)
            vf.pts = i if tb is None else int(round(i / rate / tb))
            mux(s.encode(vf))
        mux(s.encode(None))
    return path


def scene(n: int, spec=TINY, total_deg: float = 30.0, seed: int = 1):
    truth, frames = A.render_frames(ramp(n, total_deg), spec=spec, fps=30.0, seed=seed)
    return truth, list(frames)


def pyav_decode(path: Path) -> list[int]:
    """PTS of every frame a plain single-threaded PyAV decode gets, going on after errors."""
    out = []
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        for p in c.demux(s):
            try:
                out += [f.pts for f in p.decode()]
            except av.error.FFmpegError:
                pass
    return out


def digest(img: np.ndarray) -> bytes:
    return hashlib.blake2b(np.ascontiguousarray(img).tobytes(), digest_size=16).digest()


def read(path: Path, **kw):
    """(reader, rows): rows = [(index, time_s, damaged, concealed, time_estimated, pixels digest or None)].

    The digest is of the decoded planes (what every BGR box is converted from; cheaper than a whole BGR frame).
    """
    r = VideoReader(path, **kw)
    rows = [(f.index, f.time_s, f.damaged, f.concealed, f.time_estimated,
             None if f.damaged else digest(f._av.to_ndarray())) for f in r]
    return r, rows


def check_contract(rows):
    """Indices consecutive from 0, times finite, from 0, strictly increasing."""
    assert [r[0] for r in rows] == list(range(len(rows)))
    t = np.array([r[1] for r in rows])
    assert np.isfinite(t).all() and t[0] == 0.0
    assert (np.diff(t) > 0).all()


def damage(src: Path, dst: Path, lo: float = 0.45, hi: float = 0.55) -> Path:
    data = bytearray(src.read_bytes())
    a, b = int(lo * len(data)), int(hi * len(data))
    data[a:b] = bytes(b - a)
    dst.write_bytes(bytes(data))
    return dst


def remux(src: Path, dst: Path, fmt: str) -> Path:
    with av.open(str(src)) as i, av.open(str(dst), "w", format=fmt) as o:
        s = i.streams.video[0]
        t = o.add_stream_from_template(s)
        for p in i.demux(s):
            if p.size:
                p.stream = t
                o.mux(p)
    return dst


@pytest.fixture(scope="module")
def sample_rows():
    return read(SAMPLE)[1]


def same_pixels_where_clean(rows, ref_rows):
    """Indices of frames delivered with pixels, not concealed, that differ from the undamaged file's."""
    return [r[0] for r in rows if r[5] is not None and not r[3] and r[5] != ref_rows[r[0]][5]]


# --------------------------------------------------------------------------
# damaged files (issue 10)
# --------------------------------------------------------------------------

def test_zeroed_middle_goes_on_and_never_delivers_wrong_pixels(tmp_path, sample_rows):
    bad = damage(SAMPLE, tmp_path / "zeroed.mp4")
    r, rows = read(bad)
    check_contract(rows)
    # one row per frame the file holds, at the original frame's time
    assert len(rows) == len(sample_rows) == 386
    assert max(abs(a[1] - b[1]) for a, b in zip(rows, sample_rows)) < 1e-12
    # every frame delivered with pixels (and not concealed) is the undamaged file's frame
    assert same_pixels_where_clean(rows, sample_rows) == []
    clean = [x[0] for x in rows if x[5] is not None]
    assert clean == list(range(len(clean))) and len(clean) > 200   # the frames before the damage
    damaged = [x[0] for x in rows if x[2]]
    assert r.damaged_ranges == [(damaged[0], damaged[-1])] == [(len(clean), 385)]
    # the sample's next keyframe is inside the damage: what FFmpeg decodes after it is built on lost
    # frames and is withheld; with keep_concealed those pixels are there, and some are wrong
    assert "could not be decoded" in r.damage_warning and "built on lost frames" in r.damage_warning
    assert re.search(rf"decoding stopped after frame {len(clean) - 1} \(t = [0-9.]+ s\) of 386 frames", r.truncated)
    r2, rows2 = read(bad, keep_concealed=True)
    check_contract(rows2)
    with_pixels = [x for x in rows2 if x[5] is not None]
    assert len(with_pixels) == len(pyav_decode(bad)) == 359   # everything FFmpeg can decode
    assert same_pixels_where_clean(rows2, sample_rows) == []
    concealed = [x for x in with_pixels if x[3]]
    assert sum(x[5] != sample_rows[x[0]][5] for x in concealed) > 100
    assert "may show wrong pixels" in r2.damage_warning


def short_gop_file(tmp_path: Path) -> tuple[Path, Path]:
    _, frames = scene(150)
    # x264's output depends on its thread count (by default from the machine's cores): one thread makes
    # the same file everywhere, and it is the one whose damage the decoder's threads reorder (see below)
    good = encode(tmp_path / "gop.mp4", frames, options={"g": "30", "crf": "20", "threads": "1"})
    return good, damage(good, tmp_path / "gop_zeroed.mp4", 0.40, 0.50)


def test_zeroed_middle_resumes_at_the_next_keyframe(tmp_path):
    good, bad = short_gop_file(tmp_path)
    _, ref = read(good)
    r, rows = read(bad)
    check_contract(rows)
    assert len(rows) == len(ref) == 150
    assert same_pixels_where_clean(rows, ref) == []
    first, last = r.damaged_ranges[0]
    assert len(r.damaged_ranges) == 1 and 0 < first and last < 149
    # decoding picks up cleanly at the keyframe after the damage (keyframes every 30 frames)
    assert last + 1 in (60, 90, 120) and all(x[5] is not None for x in rows[last + 1:])
    assert r.truncated is None
    assert r.damage_warning.startswith(f"{bad}: damaged video: ")
    for threads in (1, 2, 3, 8):   # the same rows whatever the decoder threads ...
        other = read(bad, threads=threads)[1]
        assert [x[:4] + x[5:] for x in other] == [x[:4] + x[5:] for x in rows]
        # ... except where a placeholder's time comes from: after the damage the decoder puts out frame 88
        # before packets 85-87 are even sent (with 1 thread; after 86 with 3), so those placeholders fill a
        # gap at the nominal rate (time_estimated) instead of taking their lost packets' PTS; the times agree
        assert all(a[4] == b[4] for a, b in zip(other, rows) if not a[2])
        assert max(abs(a[1] - b[1]) for a, b in zip(other, rows)) < 1e-9


def test_zeroed_keyframe_in_matroska_is_caught(tmp_path, sample_rows):
    """In MKV the zeroed bytes fall inside a keyframe FFmpeg decodes without a word: the zero run betrays it."""
    mkv = remux(SAMPLE, tmp_path / "sample.mkv", "matroska")
    bad = damage(mkv, tmp_path / "zeroed.mkv")
    assert len(pyav_decode(bad)) == 386   # FFmpeg decodes every frame, no error ...
    r, rows = read(bad)
    check_contract(rows)
    assert len(rows) == 386
    assert same_pixels_where_clean(rows, sample_rows) == []   # ... but rotrack delivers no wrong pixels
    _, kept = read(bad, keep_concealed=True)
    assert sum(x[3] and x[5] != sample_rows[x[0]][5] for x in kept if x[5] is not None) > 100


def test_zeroed_mpegts_fills_the_resync_gap(tmp_path, sample_rows):
    """The TS demuxer skips the zeroed packets altogether: the gap in time is filled at the nominal rate."""
    ts = remux(SAMPLE, tmp_path / "sample.ts", "mpegts")
    bad = damage(ts, tmp_path / "zeroed.ts")
    r, rows = read(bad)
    check_contract(rows)
    assert abs(len(rows) - 386) <= 2
    n_clean = sum(x[5] is not None for x in rows)
    assert same_pixels_where_clean(rows[:n_clean], sample_rows) == []
    est = [x[0] for x in rows if x[4]]
    assert est and all(rows[i][2] for i in est)   # estimated times only on placeholders
    assert "estimated from the nominal rate" in r.time_warning


def test_truncated_tail_keeps_every_frame_ffmpeg_decodes(tmp_path, sample_rows):
    data = SAMPLE.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) // 2])
    r, rows = read(cut)
    check_contract(rows)
    decoded = [x for x in rows if x[5] is not None]
    # 249 = a single-threaded PyAV decode; PyAV's threaded container.decode loses the 2 frames still
    # in its frame threads when the cut packet fails (247), the reader does not send that packet
    assert len(decoded) == len(pyav_decode(cut)) == 249
    assert same_pixels_where_clean(rows, sample_rows) == []
    assert [x[0] for x in decoded] == list(range(249))
    assert r.damaged_ranges == [(249, 249)]   # the cut packet itself: a frame the file holds in part
    assert "decoding stopped after frame 248" in r.truncated and "of 386 frames the container declares" in r.truncated


def test_garbage_appended_changes_nothing(tmp_path, sample_rows):
    longer = tmp_path / "garbage.mp4"
    longer.write_bytes(SAMPLE.read_bytes() + bytes(range(256)) * 64)
    r, rows = read(longer)
    check_contract(rows)
    assert len(rows) == 386 and same_pixels_where_clean(rows, sample_rows) == [] and not any(x[3] for x in rows)
    assert r.damaged_ranges == [] and r.truncated is None and r.time_warning is None and r.damage_warning is None


def test_placeholder_has_no_pixels(tmp_path):
    _, bad = short_gop_file(tmp_path)
    reader = VideoReader(bad)
    ph = next(f for f in reader if f.damaged)
    assert (ph.width, ph.height) == (320, 240) and np.isfinite(ph.time_s)
    with pytest.raises(DamagedFrameError) as e:
        ph.bgr((0, 0, 10, 10))
    msg = str(e.value)
    assert "\n" not in msg and str(bad) in msg and f"frame {ph.index} " in msg and "could not decode" in msg
    assert isinstance(e.value, InputError)


# --------------------------------------------------------------------------
# timestamps (issue 8)
# --------------------------------------------------------------------------

def test_all_pts_zero_gets_the_nominal_rate_and_a_finite_theta(tmp_path):
    from rotrack.tracker.track import track_video

    truth, frames = A.render_frames(ramp(45, 25.0), spec=SMALL, fps=30.0, seed=4)
    path = encode(tmp_path / "pts0.mp4", frames, stamps=lambda k, p: (0, 0))
    assert {f for f in pyav_decode(path)} == {0}   # really all zero
    r, rows = read(path)
    check_contract(rows)
    t = np.array([x[1] for x in rows])
    assert np.allclose(t, np.arange(45) / 30.0, atol=1e-12, rtol=0)
    assert [x[4] for x in rows] == [False] + [True] * 44
    assert r.time_warning == (f"{path}: 44 frame times estimated from the nominal rate 30 frames/s (frames 1-44): "
                              "the file's timestamps are repeated")
    df, _ = track_video(path)
    assert np.isfinite(df["time_s"]).all() and np.isfinite(df["theta_deg"]).all()
    ok = (df["status"] == "tracked").to_numpy()
    assert ok.mean() > 0.9
    assert np.abs(df["theta_deg"].to_numpy()[ok] - truth["theta_deg"].to_numpy()[ok]).max() < 0.5


def test_repeated_and_backward_pts_keep_every_sane_pts(tmp_path):
    _, frames = scene(40)
    tick = 3000   # 1/30 s in 1/90000
    bad = {10: 9 * tick, 20: 15 * tick, 21: 15 * tick}   # repeated once, then back twice

    def stamps(k, p):
        return bad.get(k, k * tick), (k - 10) * tick   # dts: evenly spaced, never after the pts

    path = encode(tmp_path / "steps.mp4", frames, tb=Fraction(1, 90000), options={"bf": "0"}, stamps=stamps)
    r, rows = read(path)
    check_contract(rows)
    t = np.array([x[1] for x in rows])
    good = [k for k in range(40) if k not in bad]
    assert np.allclose(t[good], np.array(good) / 30.0, atol=1e-9, rtol=0)   # every sane PTS kept
    assert [x[0] for x in rows if x[4]] == sorted(bad)
    assert np.allclose(t[sorted(bad)], np.array(sorted(bad)) / 30.0, atol=1e-9)   # nominal steps fit here
    assert "frames 10, 20-21" in r.time_warning and "going back or repeated" in r.time_warning


def test_missing_pts_raw_h264(tmp_path):
    _, frames = scene(20)
    path = encode(tmp_path / "raw.h264", frames, fmt="h264")
    r, rows = read(path)
    check_contract(rows)
    fps = r.info.fps_nominal
    assert fps == pytest.approx(30.0)
    assert np.allclose([x[1] for x in rows], np.arange(20) / fps, atol=1e-12, rtol=0)
    assert all(x[4] for x in rows) and "timestamps are missing" in r.time_warning


def test_variable_frame_rate_times_are_the_pts(tmp_path):
    rng = np.random.default_rng(3)
    times = np.round(np.concatenate([[0.0], np.cumsum(rng.choice([1 / 30, 1 / 60, 1 / 24], 29))]) * 90000) / 90000
    path = tmp_path / "vfr.mp4"
    A.render_video(path, ramp(30, 10.0), spec=TINY, times_s=times, seed=2)
    r, rows = read(path)
    check_contract(rows)
    assert np.abs(np.array([x[1] for x in rows]) - times).max() < 1e-9
    assert r.time_warning is None and not any(x[4] for x in rows)


@pytest.mark.parametrize("seed", range(20))
def test_clock_keeps_times_increasing_whatever_the_pts(seed):
    """Random raw times (None, repeats, jumps back, NaN): released times are finite and strictly increasing,
    and every time not marked estimated is the raw time."""
    from rotrack.tracker.video import Frame

    rng = np.random.default_rng(seed)
    n = 300
    raw = np.cumsum(rng.choice([1 / 30, 1 / 60, 0.0, -0.2, 0.5], n, p=[0.6, 0.1, 0.1, 0.1, 0.1]))
    vals = [None if rng.random() < 0.05 else (float("nan") if rng.random() < 0.02 else float(x)) for x in raw]
    clock = _Clock(30.0)
    out = []
    for k, v in enumerate(vals):
        out += clock.push(Frame.placeholder(k, 0.0, (4, 4)), v)
    out += clock.flush()
    assert [f.index for f in out] == list(range(n))
    t = np.array([f.time_s for f in out])
    assert np.isfinite(t).all() and (np.diff(t) > 0).all()
    for f in out:   # a time not estimated is the raw time itself
        assert f.time_estimated or f.time_s == vals[f.index]
    assert 0 < sum(not f.time_estimated for f in out) < n


def test_clock_isolated_glitches_cost_one_frame_each():
    """A clean 30 frames/s sequence with a missing, a repeated, a backward and a NaN stamp: only those four
    frames are estimated (at the nominal step, which fits), every other raw time is kept."""
    from rotrack.tracker.video import Frame

    vals: list = [k / 30 for k in range(60)]
    vals[7], vals[20], vals[33], vals[47] = None, vals[19], vals[30], float("nan")
    clock = _Clock(30.0)
    out = []
    for k, v in enumerate(vals):
        out += clock.push(Frame.placeholder(k, 0.0, (4, 4)), v)
    out += clock.flush()
    assert [f.index for f in out if f.time_estimated] == [7, 20, 33, 47]
    assert np.allclose([f.time_s for f in out], np.arange(60) / 30, atol=1e-12, rtol=0)
    assert clock.why == {"missing", "repeated", "going back"}


# --------------------------------------------------------------------------
# probe, threads
# --------------------------------------------------------------------------

def test_probe_names_the_codec_not_the_decoder(tmp_path):
    av1 = tmp_path / "av1.mp4"
    A.render_video(av1, ramp(6, 5.0), spec=TINY, codec="av1", seed=1)
    info = probe(av1)
    assert info.codec == "av1" and info.decoder in ("libdav1d", "av1", "libaom-av1")
    hevc = tmp_path / "hevc.mp4"
    A.render_video(hevc, ramp(6, 5.0), spec=TINY, codec="hevc", seed=1)
    assert probe(hevc).codec == "hevc"
    assert probe(SAMPLE).codec == "h264" and probe(SAMPLE).pixel_format == "yuv420p"
    assert len(list(VideoReader(av1))) == 6 and len(list(VideoReader(hevc))) == 6


def test_threads_option(sample_rows):
    for threads in (1, 2):
        r = VideoReader(SAMPLE, threads=threads)
        got = [(f.index, f.time_s, digest(f._av.to_ndarray())) for f in r]
        assert len(got) == 386
        assert all(t == sample_rows[i][1] and d == sample_rows[i][5] for i, t, d in got)
    for bad in (0, -1, 1.5, "x", True):
        with pytest.raises(InputError, match=r"^threads = .* is invalid: expected an integer >= 1"):
            VideoReader(SAMPLE, threads=bad)


def test_reader_iterates_again_from_the_start():
    r = VideoReader(SAMPLE)
    a = [f.time_s for f in r]
    b = [f.time_s for f in r]
    assert a == b and len(a) == r.frames_read == 386


# --------------------------------------------------------------------------
# pixel formats: BGR of a box, never the whole frame
# --------------------------------------------------------------------------

PIXEL_FORMATS = [
    # (encoder, pixel format, frame size, container, options)
    ("libx264", "yuv420p", (320, 240), "mp4", {"crf": "18"}),
    ("libx264", "yuv422p", (320, 240), "mp4", {"crf": "18"}),
    ("libx264", "yuv444p", (320, 240), "mp4", {"crf": "18"}),
    ("libx264", "yuvj420p", (320, 240), "mp4", {"crf": "18"}),
    ("libx264", "yuv420p", (320, 240), "mp4", {"crf": "18", "x264-params": "colormatrix=bt709"}),
    ("libx265", "yuv420p10le", (320, 240), "mp4", {"crf": "18", "x265-params": "log-level=error"}),
    ("libx265", "yuv422p10le", (320, 240), "mp4", {"crf": "18", "x265-params": "log-level=error"}),
    ("ffv1", "yuv420p", (321, 241), "mkv", None),       # odd-sized 4:2:0
    ("ffv1", "yuv444p", (323, 239), "mkv", None),
    ("ffv1", "gray", (320, 240), "mkv", None),
    ("ffv1", "gray10le", (320, 240), "mkv", None),
    ("ffv1", "bgr0", (320, 240), "mkv", None),          # RGB: FFmpeg converts it whole
]


@pytest.mark.parametrize("codec,pix_fmt,size,ext,options", PIXEL_FORMATS,
                         ids=[f"{c}-{p}-{s[0]}x{s[1]}{'-709' if o and 'colormatrix' in str(o) else ''}"
                              for c, p, s, _, o in PIXEL_FORMATS])
def test_bgr_of_a_box_matches_ffmpeg(tmp_path, codec, pix_fmt, size, ext, options):
    _, frames = scene(4, spec=A.SceneSpec(width=320, height=240, object_radius_px=60.0, noise_sigma=0.0,
                                          marker_offsets_px=(0.0, 25.0, 46.0), marker_radius_px=4.0))
    w, h = size
    frames = [np.pad(f, ((0, max(0, h - 240)), (0, max(0, w - 320)), (0, 0)), mode="edge")[:h, :w] for f in frames]
    path = encode(tmp_path / f"f.{ext}", frames, codec=codec, pix_fmt=pix_fmt, options=options)
    fr = [f for f in VideoReader(path)][2]
    assert fr._av.format.name == pix_fmt and (fr.width, fr.height) == (w, h)
    box = (w - 101, h - 77, w + 5, h)            # odd corner, running past the right edge
    crop = fr.bgr(box)
    assert crop.shape == (77, 101, 3) and crop.dtype == np.uint8
    planar = pix_fmt != "bgr0"
    assert (fr._full is None) == planar          # the box alone was converted
    whole = fr.bgr()
    assert np.array_equal(crop, whole[h - 77:, w - 101:])
    assert np.array_equal(fr.bgr((5, 7, 60, 50)), whole[7:50, 5:60])
    ref = fr._av.to_ndarray(format="bgr24").astype(int)   # FFmpeg's conversion of the whole frame
    d = np.abs(whole.astype(int) - ref)
    # same colours; chroma upsampling differs at sharp colour edges only (repetition vs FFmpeg's filter)
    assert d.mean() < 2.0 and np.percentile(d, 95) <= 6, (d.mean(), np.percentile(d, 95))
    flat = d[130:160, 5:30]     # a flat patch of background
    assert flat.max() <= 3
    assert fr.bgr((10, 10, 10, 30)).shape == (20, 0, 3)
    # many windows in one conversion: exactly the pixels of each box converted alone, at odd and
    # even corners and sides, up to the frame's edges
    fr2 = [f for f in VideoReader(path)][2]
    rng = np.random.default_rng(5)
    for side in (5, 6, 29, 30):
        origins = [(int(rng.integers(0, w - side + 1)), int(rng.integers(0, h - side + 1))) for _ in range(5)]
        origins += [(0, 0), (w - side, h - side), (w - side - 1, 1)]
        wins = fr2.bgr_windows(origins, side)
        assert wins.shape == (len(origins), side, side, 3) and wins.dtype == np.uint8
        for (x, y), win in zip(origins, wins):
            assert np.array_equal(win, fr2.bgr((x, y, x + side, y + side))), (side, x, y)
    with pytest.raises(ValueError, match=r"not inside the"):
        fr2.bgr_windows([(w - 4, 0)], 5)


# --------------------------------------------------------------------------
# real footage
# --------------------------------------------------------------------------

@pytest.mark.parametrize("parts", [
    ("phystrack_pivot_disc", "R1.MP4"),
    ("phystrack_carom_puck", "Rotation.MP4"),
    ("tracker_diabolo", "videos", "DiaboloChallengeUniOvi_Diabolo Rotation around CM.mp4"),
])
def test_real_clips_read_like_pyav(parts):
    path = realdata(*parts)
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        s.thread_type = "AUTO"
        tb = float(s.time_base)
        pts = [f.pts for f in c.decode(s)]
    r = VideoReader(path)
    got = [(f.index, f.time_s, f.damaged, f.concealed, f.time_estimated) for f in r]
    assert len(got) == len(pts)
    assert np.allclose([g[1] for g in got], (np.array(pts) - pts[0]) * tb, atol=1e-9, rtol=0)
    assert not any(g[2] or g[3] or g[4] for g in got)
    assert r.truncated is None and r.time_warning is None and r.damage_warning is None


# --------------------------------------------------------------------------
# bad input: one line naming the file
# --------------------------------------------------------------------------

def test_bad_inputs_one_line(tmp_path):
    wav = tmp_path / "sound.wav"
    with av.open(str(wav), "w") as c:
        s = c.add_stream("pcm_s16le", rate=8000)
        frame = av.AudioFrame.from_ndarray(np.zeros((1, 800), np.int16), format="s16", layout="mono")
        frame.sample_rate = 8000
        for p in s.encode(frame):
            c.mux(p)
        for p in s.encode(None):
            c.mux(p)
    (tmp_path / "empty.mp4").write_bytes(b"")
    (tmp_path / "text.mp4").write_text("not a video\n")
    with av.open(str(SAMPLE)) as c:
        first = next(c.demux(c.streams.video[0]))
    (tmp_path / "head.mp4").write_bytes(SAMPLE.read_bytes()[: first.pos + 200])   # the index, no whole frame
    cases = {
        tmp_path / "missing.mp4": "missing.mp4: no such file",
        tmp_path: ": is a folder, expected a video file",
        tmp_path / "empty.mp4": "empty.mp4: file is empty (0 bytes)",
        tmp_path / "text.mp4": "text.mp4: not a readable video (",
        wav: "sound.wav: no video stream in this file",
    }
    for path, msg in cases.items():
        for fn in (probe, VideoReader):
            with pytest.raises(InputError) as e:
                fn(path)
            assert msg in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(InputError, match=r"head\.mp4: no frame could be decoded"):
        list(VideoReader(tmp_path / "head.mp4"))


# --------------------------------------------------------------------------
# decoding ahead in a background thread
# --------------------------------------------------------------------------

def test_default_prefetch_is_bounded_in_bytes_and_a_short_video_ends(tmp_path):
    """The default decodes ahead as many frames as fit in PREFETCH_BYTES (4 to 16); fewer frames than a
    batch still reach the consumer (the end wakes it)."""
    from rotrack.tracker.video import PREFETCH, PREFETCH_BYTES, PREFETCH_MAX

    assert VideoReader(SAMPLE).prefetch == PREFETCH_MAX == 16        # 1280x720: 1.4 MB a frame
    big = tmp_path / "big.mp4"
    write_video(big, [np.zeros((2160, 3840, 3), np.uint8)] * 3, fps=30.0, preset="ultrafast")
    r = VideoReader(big)
    assert r.prefetch == int(PREFETCH_BYTES // (1.5 * 3840 * 2160)) == 5 and r.prefetch >= PREFETCH
    assert [f.index for f in r] == [0, 1, 2]                             # 3 frames < a batch of 2 + the end
    assert VideoReader(big, prefetch=2).prefetch == 2
    assert [f.index for f in VideoReader(big, prefetch=1)] == [0, 1, 2]


def test_prefetch_gives_the_same_frames_and_cleans_up(tmp_path, sample_rows):
    import threading

    def decoding_threads():
        return [t for t in threading.enumerate() if t.name.startswith("rotrack-decode")]

    for prefetch in (0, 1, 16):
        assert read(SAMPLE, prefetch=prefetch)[1] == sample_rows
    _, bad = short_gop_file(tmp_path)
    assert read(bad, prefetch=0)[1] == read(bad, prefetch=3)[1]
    # stopping early stops the decoding thread and closes the file
    r = VideoReader(SAMPLE, prefetch=4)
    for fr in r:
        if fr.index == 10:
            break
    assert r.frames_read == 11
    del fr
    assert decoding_threads() == []
    # an error in the decoding thread reaches the consumer
    with av.open(str(SAMPLE)) as c:
        first = next(c.demux(c.streams.video[0]))
    head = tmp_path / "head.mp4"
    head.write_bytes(SAMPLE.read_bytes()[: first.pos + 200])
    with pytest.raises(InputError, match="no frame could be decoded"):
        list(VideoReader(head, prefetch=4))
    assert decoding_threads() == []
    with pytest.raises(InputError, match=r"^prefetch = -1 is invalid"):
        VideoReader(SAMPLE, prefetch=-1)
