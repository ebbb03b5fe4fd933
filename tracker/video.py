"""Video reading: stream frames with their presentation timestamps.

Time base: ``time_s`` is the frame's presentation timestamp (PTS) from the
container, relative to frame 0 (see docs/conventions.md).  It is correct for
variable-frame-rate files; it is never ``index / fps``.

Decoding is FFmpeg's, through PyAV, with FFmpeg's own frame/slice threads
decoding ahead while the consumer works; memory stays flat in the video's
length.  Frames stay in the codec's YUV until a caller asks for BGR pixels
of a box (:meth:`Frame.bgr`): the tracker converts only the small crops
around the markers, which is why it can run as fast as a bare decode loop
that converts every whole frame.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from rotrack.errors import InputError

__all__ = ["VideoInfo", "Frame", "probe", "VideoReader", "read_frame"]


@dataclass(frozen=True)
class VideoInfo:
    """What the container says about a video, read without decoding.

    Attributes
    ----------
    path : Path
    width, height : int
        Frame size in px.
    codec : str
        FFmpeg codec name (``"h264"``, ``"hevc"``, ``"av1"`` ...).
    fps_nominal : float
        The stream's average frame rate (frames/s); for information only,
        timestamps come from the PTS.
    n_frames : int or None
        Frame count the container declares (None if it does not say).
    duration_s : float or None
        Stream duration, s.
    creation_time : datetime or None
        ``creation_time`` metadata tag (UTC) if present.
    """

    path: Path
    width: int
    height: int
    codec: str
    fps_nominal: float
    n_frames: int | None
    duration_s: float | None
    creation_time: _dt.datetime | None


class Frame:
    """One decoded frame, converted to BGR lazily and only where asked.

    Attributes
    ----------
    index : int
        0-based decode index.
    time_s : float
        Presentation time, s, relative to frame 0.
    width, height : int
    damaged : bool
        True for a placeholder of a frame the file holds but FFmpeg could not
        decode: it has a place and a time, no pixels.
    time_estimated : bool
        True when ``time_s`` is not the container's timestamp but was filled
        in from the nominal frame rate (missing or non-increasing PTS).

    Notes
    -----
    Converting a whole 1080p frame from the codec's YUV to BGR costs about
    as much as decoding it; the tracker needs BGR only around the markers,
    so :meth:`bgr` converts just the requested box.  YUV 4:2:0 frames
    (``yuv420p``/``yuvj420p``) are converted with OpenCV's I420 conversion
    (BT.601), boxes aligned to even pixels; other pixel formats are
    converted whole once by FFmpeg and then cropped.
    """

    __slots__ = ("index", "time_s", "width", "height", "damaged", "time_estimated", "_av", "_planes", "_full")

    def __init__(self, index: int, time_s: float, av_frame=None, *, image: np.ndarray | None = None,
                 damaged: bool = False, time_estimated: bool = False) -> None:
        self.index = index
        self.time_s = time_s
        #: a placeholder for a frame the file holds but that could not be decoded (no pixels)
        self.damaged = damaged
        #: time_s was filled in from the nominal frame rate, not read from the container
        self.time_estimated = time_estimated
        self._av = av_frame
        self._full = image
        self._planes = None
        if image is not None:
            self.height, self.width = image.shape[:2]
        else:
            self.width, self.height = av_frame.width, av_frame.height
            if av_frame.format.name in ("yuv420p", "yuvj420p"):
                w, h = self.width, self.height
                pl = av_frame.planes
                self._planes = tuple(
                    np.frombuffer(pl[k], np.uint8).reshape(-1, pl[k].line_size)[:hh, :ww]
                    for k, (ww, hh) in enumerate([(w, h), ((w + 1) // 2, (h + 1) // 2), ((w + 1) // 2, (h + 1) // 2)])
                )

    @classmethod
    def from_array(cls, index: int, time_s: float, image: np.ndarray) -> "Frame":
        """Wrap a BGR array (H, W, 3) uint8 as a Frame (tests, synthetic data)."""
        return cls(index, time_s, image=image)

    @property
    def image(self) -> np.ndarray:
        """The whole frame as BGR (H, W, 3) uint8."""
        return self.bgr()

    def bgr(self, box: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """BGR pixels of ``box = (x0, y0, x1, y1)`` (end-exclusive, px), or of the whole frame.

        The box is clipped to the frame.  The returned array starts at
        ``(x0, y0)`` exactly (after clipping).
        """
        if box is None:
            box = (0, 0, self.width, self.height)
        x0, y0, x1, y1 = (int(v) for v in box)
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, self.width), min(y1, self.height)
        if self._full is None and self._planes is None:
            self._full = self._av.to_ndarray(format="bgr24")
        if self._full is not None:
            return self._full[y0:y1, x0:x1]
        # I420 conversion of an even-aligned box covering the request
        ex0, ey0 = x0 & ~1, y0 & ~1
        ex1, ey1 = min((x1 + 1) & ~1, self.width & ~1), min((y1 + 1) & ~1, self.height & ~1)
        if ex1 <= ex0 or ey1 <= ey0 or ex1 < x1 or ey1 < y1:  # odd-sized frame edge
            self._full = self._av.to_ndarray(format="bgr24")
            return self._full[y0:y1, x0:x1]
        h, w = ey1 - ey0, ex1 - ex0
        y, u, v = self._planes
        uv = (slice(ey0 // 2, ey1 // 2), slice(ex0 // 2, ex1 // 2))
        # I420 layout as OpenCV wants it: Y rows, then U and V planes packed w wide
        buf = np.empty(h * w * 3 // 2, np.uint8)
        buf[: h * w] = y[ey0:ey1, ex0:ex1].ravel()
        q = h * w // 4
        buf[h * w : h * w + q] = u[uv].ravel()
        buf[h * w + q :] = v[uv].ravel()
        out = cv2.cvtColor(buf.reshape(h * 3 // 2, w), cv2.COLOR_YUV2BGR_I420)  # h even: 1.5 h rows
        return out[y0 - ey0 : y1 - ey0, x0 - ex0 : x1 - ex0]


def _check_file(path: Path) -> None:
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a video file")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: file is empty (0 bytes)")


def _parse_creation_time(text: str | None) -> _dt.datetime | None:
    if not text:
        return None
    try:
        t = _dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        return None
    if t.tzinfo is None:
        t = t.replace(tzinfo=_dt.timezone.utc)
    return t


def probe(path: str | Path) -> VideoInfo:
    """Read a video's container metadata without decoding it.

    Parameters
    ----------
    path : str or Path
        A video file (MP4, MOV, MKV ... anything FFmpeg opens).

    Returns
    -------
    VideoInfo

    Raises
    ------
    InputError
        Missing, empty, unreadable or non-video file (one line naming it).
    """
    import av  # local: only needed for metadata

    path = Path(path)
    _check_file(path)
    try:
        with av.open(str(path)) as c:
            if not c.streams.video:
                raise InputError(f"{path}: no video stream in this file")
            st = c.streams.video[0]
            cc = st.codec_context
            rate = st.average_rate or st.guessed_rate or 0
            duration = None
            if st.duration is not None and st.time_base is not None:
                duration = float(st.duration * st.time_base)
            elif c.duration is not None:
                duration = c.duration / 1e6
            created = c.metadata.get("creation_time") or st.metadata.get("creation_time")
            return VideoInfo(
                path=path,
                width=int(cc.width),
                height=int(cc.height),
                codec=str(cc.name),
                fps_nominal=float(rate),
                n_frames=int(st.frames) if st.frames else None,
                duration_s=duration,
                creation_time=_parse_creation_time(created),
            )
    except InputError:
        raise
    except Exception as exc:  # av.error.* for truncated / non-video files
        reason = getattr(exc, "strerror", None) or type(exc).__name__
        raise InputError(f"{path}: not a readable video ({reason})") from None


class VideoReader:
    """Stream the frames of a video with their presentation timestamps.

    Iterating yields :class:`Frame` objects in decode order.  Decoding is
    FFmpeg's (through PyAV) with its frame and slice threads, which decode
    ahead while the consumer works; only a handful of frames are alive at
    any time whatever the video's length.

    Parameters
    ----------
    path : str or Path
        The video file.

    Attributes
    ----------
    info : VideoInfo
        Container metadata (see :func:`probe`).
    frames_read : int
        Frames delivered so far.
    truncated : str or None
        After iteration: None when the video decoded to its end, else a one-line
        message saying where decoding stopped (a truncated or damaged file);
        the frames before that point were delivered.

    Examples
    --------
    >>> for frame in VideoReader("video.mp4"):       # doctest: +SKIP
    ...     print(frame.index, frame.time_s, frame.bgr().shape)
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.info = probe(self.path)
        self.frames_read = 0
        self.truncated: str | None = None
        #: (first, last) frame indices of damaged placeholders, inclusive
        self.damaged_ranges: list[tuple[int, int]] = []
        #: one line when some frame times had to be estimated, else None
        self.time_warning: str | None = None

    def __iter__(self) -> Iterator[Frame]:
        import av

        container = av.open(str(self.path))
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        tb = stream.time_base
        t0: float | None = None
        last_t = -np.inf
        error: str | None = None
        try:
            frames = container.decode(stream)
            while True:
                try:
                    f = next(frames)
                except StopIteration:
                    break
                except av.error.FFmpegError as exc:
                    error = getattr(exc, "strerror", None) or type(exc).__name__
                    break
                if f.pts is not None:
                    t_abs = float(f.pts * tb)
                elif f.time is not None:
                    t_abs = float(f.time)
                else:  # no timestamp at all: keep order, mark by a tiny step
                    t_abs = (last_t + (t0 or 0.0) + 1e-6) if np.isfinite(last_t) else 0.0
                if t0 is None:
                    t0 = t_abs
                t = t_abs - t0
                if t <= last_t:  # broken PTS: keep order, nudge forward
                    t = float(np.nextafter(last_t, np.inf))
                last_t = t
                yield Frame(self.frames_read, float(t), f)
                self.frames_read += 1
        finally:
            container.close()
        if self.frames_read == 0:
            raise InputError(f"{self.path}: no frame could be decoded ({error or 'damaged or not a video'})")
        self._check_complete(last_t, error)

    def _check_complete(self, last_t: float, error: str | None) -> None:
        info = self.info
        expected = info.n_frames
        if expected is None and info.duration_s and info.fps_nominal:
            expected = int(round(info.duration_s * info.fps_nominal))
        short = expected and self.frames_read < expected - max(2, int(0.01 * expected))
        if short or error:
            of = f" of {expected} frames the container declares" if expected else ""
            why = f" ({error})" if error else ""
            self.truncated = (
                f"{self.path}: decoding stopped after frame {self.frames_read - 1} "
                f"(t = {max(last_t, 0):.3f} s){of}{why}; file truncated or damaged, the frames before were kept"
            )


def read_frame(path: str | Path, index: int, *, what: str = "--frame") -> np.ndarray:
    """Frame ``index`` (decode order, from 0) of a video as a BGR uint8 array (H, W, 3).

    Raises
    ------
    InputError
        ``index`` is not a whole number >= 0 (named ``what``), the video
        cannot be read, or it has fewer frames (the message says how many).
    """
    from rotrack.validate import check_number

    n = check_number(what, index, integer=True, ge=0)
    last = -1
    for fr in VideoReader(path):
        if fr.index == n:
            if getattr(fr, "damaged", False):
                raise InputError(f"{what}: frame {n} of {path} is damaged (it did not decode); choose another frame")
            return fr.bgr().copy()
        last = fr.index
    raise InputError(f"{what}: {path} has no frame {n} (it decodes {last + 1} frames)")


# ==========================================================================
# Writing: BGR frames -> MP4 (H.264, HEVC or AV1 through PyAV)
#
# Appended below the reader (issue 11: video writing beside reading).  The
# reader above does not use anything of this section.
# ==========================================================================

import contextlib  # noqa: E402
import os  # noqa: E402
from fractions import Fraction  # noqa: E402
from typing import Iterable  # noqa: E402

from rotrack.fileio import atomic_path  # noqa: E402
from rotrack.validate import check_number, show  # noqa: E402

__all__ += ["WRITE_CODECS", "X264_PRESETS", "check_frame_times", "write_video"]

#: Codecs :func:`write_video` writes: rotrack's name -> FFmpeg encoder.
WRITE_CODECS = {"h264": "libx264", "hevc": "libx265", "av1": "libsvtav1"}
#: Preset names of x264 (and x265, which uses the same names), fastest first.
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium",
                "slow", "slower", "veryslow", "placebo")
#: x264 preset names mapped onto SVT-AV1 presets (0 slowest .. 13 fastest).
_AV1_PRESET_FROM_X264 = {"ultrafast": 13, "superfast": 12, "veryfast": 10, "faster": 9,
                         "fast": 8, "medium": 6, "slow": 5, "slower": 4, "veryslow": 2,
                         "placebo": 0}
_CRF_MAX = {"h264": 51, "hevc": 51, "av1": 63}
#: Time base of variable-frame-rate files: 90 kHz, as MPEG-TS and most phones use.
_VFR_CLOCK_HZ = 90000


def _invalid(name: str, value: str, expected: str) -> InputError:
    """The one-line message of :func:`rotrack.validate.check_number` for non-numeric checks."""
    return InputError(f"{name} = {value} is invalid: expected {expected}")


def check_frame_times(times_s, n: int | None = None, *, name: str = "times_s") -> np.ndarray:
    """Frame presentation times as a float64 array, checked.

    Parameters
    ----------
    times_s : array_like, shape (T,)
        Times, s: finite, >= 0, strictly increasing.
    n : int, optional
        Required length T.
    name : str
        What the times are called in messages.

    Returns
    -------
    ndarray, shape (T,), float64

    Raises
    ------
    InputError
        One line naming ``name``, what was received and what was expected.
    """
    t = np.asarray(times_s, dtype=float)
    if t.ndim != 1 or (n is not None and t.shape[0] != n):
        raise _invalid(name, f"an array of shape {t.shape}", f"a 1-D array of {n if n is not None else 'T'} times, s")
    if not np.isfinite(t).all() or (t.size and t[0] < 0):
        raise _invalid(name, "non-finite or negative times", "finite times >= 0 s")
    if t.size > 1 and not (np.diff(t) > 0).all():
        i = int(np.argmin(np.diff(t) > 0))
        raise _invalid(name, f"t[{i}] = {show(t[i])}, t[{i + 1}] = {show(t[i + 1])}", "strictly increasing times")
    return t


@contextlib.contextmanager
def _quiet_svt() -> Iterator[None]:
    """SVT-AV1 logs its configuration to stderr unless SVT_LOG says otherwise."""
    if "SVT_LOG" in os.environ:
        yield
        return
    os.environ["SVT_LOG"] = "1"   # errors only
    try:
        yield
    finally:
        os.environ.pop("SVT_LOG", None)


def _encoder_options(codec: str, crf, preset) -> dict[str, str]:
    """PyAV stream options for ``codec`` (checked)."""
    crf = check_number("crf", crf, ge=0, le=_CRF_MAX[codec], integer=True)
    if codec in ("h264", "hevc"):
        if preset not in X264_PRESETS:
            raise _invalid("preset", show(preset), f"one of {', '.join(X264_PRESETS)}")
        opts = {"crf": str(crf), "preset": str(preset)}
        if codec == "hevc":
            opts["x265-params"] = "log-level=error"   # x265 prints its settings otherwise
        return opts
    if isinstance(preset, str):
        if preset not in _AV1_PRESET_FROM_X264:
            raise _invalid("preset", show(preset), f"0..13 or one of {', '.join(_AV1_PRESET_FROM_X264)}")
        return {"crf": str(crf), "preset": str(_AV1_PRESET_FROM_X264[preset])}
    return {"crf": str(crf), "preset": str(check_number("preset", preset, ge=0, le=13, integer=True))}


def write_video(path: str | os.PathLike, frames: Iterable[np.ndarray], *, fps: float = 30.0,
                times_s=None, codec: str = "h264", crf: int = 24,
                preset: str | int = "veryfast", creation_time: _dt.datetime | None = None) -> None:
    """Encode BGR frames to an MP4 file (H.264, HEVC or AV1, yuv420p), streaming.

    Frames are consumed one at a time (memory stays flat).  The file appears
    at ``path`` only when complete (written beside it, then renamed).  The
    index (``moov``) is written at the front (``+faststart``), as in most
    phone files, so a file cut short still opens and decodes up to the cut.

    Parameters
    ----------
    path : path-like
        Output ``.mp4``; its folder must exist.
    frames : iterable of ndarray, shape (H, W, 3), uint8
        BGR images, all the same size; H and W even (yuv420p).
    fps : float
        Nominal frame rate, frames/s.  Without ``times_s`` frame k is shown
        at k / fps (constant frame rate, time base 1/fps).
    times_s : array_like, shape (T,), optional
        Presentation time of every frame, s (variable frame rate): written as
        pts = round(t * 90000) in a 1/90000 s time base, so times are exact to
        1/90000 s.  Strictly increasing after rounding, >= 0; T must equal the
        number of frames.  Readers report times relative to the first frame,
        so start at 0 to read back the same numbers.
    codec : {"h264", "hevc", "av1"}
        libx264, libx265 or libsvtav1 (:data:`WRITE_CODECS`).
    crf : int
        Constant rate factor: 0..51 for H.264 and HEVC, 0..63 for AV1 (lower
        = better).
    preset : str or int
        x264/x265 preset name (:data:`X264_PRESETS`).  For AV1 an SVT-AV1
        preset 0..13, or an x264 name mapped onto one (``"veryfast"`` -> 10).
    creation_time : datetime, optional
        Written as the container's ``creation_time`` tag (UTC, ISO 8601), as
        cameras do; naive datetimes are taken as UTC.  MP4 keeps whole
        seconds only.

    Raises
    ------
    InputError (a ValueError)
        Bad option, odd or inconsistent frame size, wrong dtype, or a frame
        count different from ``len(times_s)``.
    """
    import av  # heavy import, only needed here

    if codec not in WRITE_CODECS:
        raise _invalid("codec", show(codec), f"one of {', '.join(map(repr, WRITE_CODECS))}")
    fps = check_number("fps", fps, gt=0, le=10000)
    options = _encoder_options(codec, crf, preset)
    pts = None
    if times_s is not None:
        pts = np.rint(check_frame_times(times_s) * _VFR_CLOCK_HZ).astype(np.int64)
        if pts.size > 1 and not (np.diff(pts) > 0).all():
            raise _invalid("times_s", "times closer than 1/90000 s", "times distinct at 90 kHz")
    if creation_time is not None and not isinstance(creation_time, _dt.datetime):
        raise _invalid("creation_time", show(creation_time), "a datetime")
    rate = Fraction(fps).limit_denominator(100000)
    it = iter(frames)
    first = next(it, None)
    if first is None:
        raise _invalid("frames", "no frames", "at least one frame")

    def check(img, k: int, shape) -> np.ndarray:
        a = np.asarray(img)
        if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
            raise _invalid(f"frames[{k}]", f"a {a.dtype} array of shape {a.shape}", "uint8 BGR of shape (H, W, 3)")
        if shape is not None and a.shape != shape:
            raise _invalid(f"frames[{k}]", f"shape {a.shape}", f"the size of frame 0, {shape}")
        return np.ascontiguousarray(a)

    first = check(first, 0, None)
    hgt, wid = first.shape[:2]
    if hgt % 2 or wid % 2:
        raise _invalid("frames", f"size {wid}x{hgt}", "even width and height (yuv420p)")
    quiet = _quiet_svt() if codec == "av1" else contextlib.nullcontext()
    with atomic_path(path) as tmp, quiet:
        with av.open(str(tmp), mode="w", format="mp4", options={"movflags": "+faststart"}) as container:
            if creation_time is not None:
                ct = creation_time if creation_time.tzinfo else creation_time.replace(tzinfo=_dt.timezone.utc)
                container.metadata["creation_time"] = ct.astimezone(_dt.timezone.utc).strftime(
                    "%Y-%m-%dT%H:%M:%S.%fZ")
            stream = container.add_stream(WRITE_CODECS[codec], rate=rate)
            stream.width, stream.height, stream.pix_fmt = wid, hgt, "yuv420p"
            stream.options = options
            tb = Fraction(1, _VFR_CLOCK_HZ) if pts is not None else 1 / rate
            stream.time_base = tb
            stream.codec_context.time_base = tb
            k = 0
            img = first
            while img is not None:
                if pts is not None and k >= pts.size:
                    raise _invalid("times_s", f"{pts.size} times", f"one time per frame (more than {pts.size} frames given)")
                vf = av.VideoFrame.from_ndarray(img, format="bgr24")
                vf.pts = int(pts[k]) if pts is not None else k
                vf.time_base = tb
                for packet in stream.encode(vf):
                    container.mux(packet)
                k += 1
                nxt = next(it, None)
                img = None if nxt is None else check(nxt, k, first.shape)
            if pts is not None and k != pts.size:
                raise _invalid("times_s", f"{pts.size} times", f"one time per frame ({k} frames given)")
            for packet in stream.encode(None):
                container.mux(packet)
