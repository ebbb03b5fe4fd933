"""Video reading: stream frames with their presentation timestamps.

Time base: ``time_s`` is the frame's presentation timestamp (PTS) from the
container, relative to frame 0 (see docs/conventions.md).  It is correct for
variable-frame-rate files; it is never ``index / fps``.

Decoding is done by OpenCV's FFmpeg backend in a background thread that stays
a few frames ahead of the consumer (a bounded queue), so decoding and
processing overlap and memory stays flat in the video's length.  Container
metadata (codec, nominal rate, creation time, expected frame count) is read
with PyAV without decoding.
"""

from __future__ import annotations

import datetime as _dt
import queue
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, NamedTuple

import cv2
import numpy as np

from calibration.errors import InputError

__all__ = ["VideoInfo", "Frame", "probe", "VideoReader"]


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


class Frame(NamedTuple):
    """One decoded frame: 0-based decode index, PTS time in s from frame 0, BGR image (H, W, 3) uint8."""

    index: int
    time_s: float
    image: np.ndarray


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


_END = object()


class VideoReader:
    """Stream the frames of a video with their presentation timestamps.

    Iterating yields :class:`Frame` tuples in decode order.  A background
    thread decodes up to ``prefetch`` frames ahead, so at most
    ``prefetch + 2`` frames are in memory whatever the video's length.

    Parameters
    ----------
    path : str or Path
        The video file.
    prefetch : int, default 4
        Frames decoded ahead of the consumer (>= 1).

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
    ...     print(frame.index, frame.time_s, frame.image.shape)
    """

    def __init__(self, path: str | Path, *, prefetch: int = 4) -> None:
        if prefetch < 1:
            raise ValueError(f"prefetch: got {prefetch!r}, expected an integer >= 1")
        self.path = Path(path)
        self.info = probe(self.path)
        self.prefetch = int(prefetch)
        self.frames_read = 0
        self.truncated: str | None = None

    def __iter__(self) -> Iterator[Frame]:
        cap = cv2.VideoCapture(str(self.path), cv2.CAP_FFMPEG)
        if not cap.isOpened():
            raise InputError(f"{self.path}: OpenCV/FFmpeg cannot open this video")
        q: queue.Queue = queue.Queue(maxsize=self.prefetch)
        stop = threading.Event()

        def decode() -> None:
            try:
                while not stop.is_set():
                    ok, img = cap.read()
                    if not ok:
                        break
                    q.put((cap.get(cv2.CAP_PROP_POS_MSEC) / 1000.0, img))
            finally:
                q.put(_END)

        worker = threading.Thread(target=decode, name="rotrack-decode", daemon=True)
        worker.start()
        t0: float | None = None
        last_t = -np.inf
        try:
            while True:
                item = q.get()
                if item is _END:
                    break
                t_abs, img = item
                if t0 is None:
                    t0 = t_abs
                t = t_abs - t0
                if t <= last_t:  # broken PTS: keep order, nudge forward
                    t = np.nextafter(last_t, np.inf)
                last_t = t
                yield Frame(self.frames_read, float(t), img)
                self.frames_read += 1
        finally:
            stop.set()
            while worker.is_alive():  # unblock a producer waiting on a full queue
                try:
                    q.get_nowait()
                except queue.Empty:
                    worker.join(timeout=0.05)
            cap.release()
        self._check_complete(last_t)
        if self.frames_read == 0:
            raise InputError(f"{self.path}: no frame could be decoded (damaged or not a video)")

    def _check_complete(self, last_t: float) -> None:
        info = self.info
        expected = info.n_frames
        if expected is None and info.duration_s and info.fps_nominal:
            expected = int(round(info.duration_s * info.fps_nominal))
        if expected and self.frames_read < expected - max(2, int(0.01 * expected)):
            self.truncated = (
                f"{self.path}: decoding stopped after frame {self.frames_read - 1} "
                f"(t = {max(last_t, 0):.3f} s) of {expected} frames the container declares; "
                "file truncated or damaged, the frames before were kept"
            )
