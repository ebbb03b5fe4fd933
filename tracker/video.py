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
