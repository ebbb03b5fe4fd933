"""Video reading: stream frames with their presentation timestamps.

Time base: ``time_s`` is the frame's presentation timestamp (PTS) from the
container, relative to frame 0 (see docs/conventions.md).  It is correct for
variable-frame-rate files; it is never ``index / fps`` -- except for the
frames whose PTS is missing, repeated or going back, which get a time from the
nominal frame rate and say so (``Frame.time_estimated``).

Decoding is FFmpeg's, through PyAV, with FFmpeg's own frame/slice threads
decoding ahead while the consumer works; memory stays flat in the video's
length.  Frames stay in the codec's YUV until a caller asks for BGR pixels
of a box (:meth:`Frame.bgr`): the tracker converts only the small crops
around the markers, which is why it can run as fast as a bare decode loop
that converts every whole frame.

Damaged files: a packet FFmpeg cannot decode does not end the video.  The
reader goes on demuxing, the decoder resumes by itself (cleanly at the next
keyframe), and every frame the file holds but that could not be decoded is
delivered as a placeholder (``Frame.damaged``: an index and a time, no
pixels).  Frames decoded after damage but before the next keyframe are built
on lost reference frames: they are marked ``Frame.concealed`` and, unless
asked for, delivered without their pixels too.  See docs/video.md.
"""

from __future__ import annotations

import datetime as _dt
import heapq
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from rotrack.errors import InputError
from rotrack.validate import check_number, fmt_g

__all__ = ["VideoInfo", "Frame", "DamagedFrameError", "probe", "VideoReader", "read_frame"]


@dataclass(frozen=True)
class VideoInfo:
    """What the container says about a video, read without decoding.

    Attributes
    ----------
    path : Path
    width, height : int
        Frame size in px.
    codec : str
        FFmpeg's canonical codec name (``"h264"``, ``"hevc"``, ``"av1"``,
        ``"vp9"`` ...), whichever decoder reads it.
    fps_nominal : float
        The stream's frame rate, frames/s: its average rate where FFmpeg's
        own guess agrees within 5 %, else that guess (see docs/video.md);
        0.0 if the file gives none.  For information only, and for the
        frames whose timestamps must be estimated: times come from the PTS.
    n_frames : int or None
        Frame count the container declares (None if it does not say).
    duration_s : float or None
        Stream duration, s.
    creation_time : datetime or None
        ``creation_time`` metadata tag (UTC) if present.
    decoder : str
        The FFmpeg decoder that reads the stream (``"h264"``, ``"libdav1d"`` ...).
    pixel_format : str
        The decoder's pixel format (``"yuv420p"``, ``"yuv422p10le"`` ...).
    """

    path: Path
    width: int
    height: int
    codec: str
    fps_nominal: float
    n_frames: int | None
    duration_s: float | None
    creation_time: _dt.datetime | None
    decoder: str = ""
    pixel_format: str = ""


class DamagedFrameError(InputError):
    """Pixels were asked of a placeholder frame (one the file holds but FFmpeg could not decode)."""


# --------------------------------------------------------------------------
# YUV -> BGR of a box
# --------------------------------------------------------------------------

#: (Kr, Kb) luma coefficients of the YUV matrices by FFmpeg's AVColorSpace
#: number; anything else (unspecified, 601 variants) is BT.601 as in FFmpeg.
_KRKB = {1: (0.2126, 0.0722), 9: (0.2627, 0.0593), 10: (0.2627, 0.0593), 7: (0.212, 0.087), 4: (0.30, 0.11)}
_BT601 = (0.299, 0.114)
#: pixel formats FFmpeg marks full range ("JPEG") by their name
_FULL_RANGE_FORMATS = ("yuvj420p", "yuvj422p", "yuvj444p", "yuvj440p", "yuvj411p")
#: AVCOL_RANGE_JPEG
_RANGE_FULL = 2


class _Layout:
    """How to read one pixel format's planes as numpy (None where FFmpeg must convert).

    ``kind`` is ``"i420"`` (8-bit limited-range BT.601 4:2:0, OpenCV's
    conversion), ``"yuv"`` (any other planar YCbCr 4:2:0/4:2:2/4:4:0/4:4:4/4:1:1,
    8 to 16 bit, one ``cv2.transform`` by ``matrix``), ``"gray"`` or ``None`` (not planar
    YCbCr: FFmpeg converts the whole frame once).
    """

    __slots__ = ("kind", "dtype", "bits", "sx", "sy", "krkb", "full", "matrix")

    def __init__(self, av_frame) -> None:
        fmt = av_frame.format
        name = fmt.name
        comps = fmt.components
        self.kind = None
        self.dtype = np.uint8
        self.bits = comps[0].bits if comps else 8
        self.sx = self.sy = 0
        self.krkb = _KRKB.get(int(av_frame.colorspace), _BT601)
        self.full = name in _FULL_RANGE_FORMATS or int(av_frame.color_range) == _RANGE_FULL
        if fmt.is_rgb or fmt.has_palette or fmt.is_bayer or fmt.is_big_endian or not comps:
            return
        if self.bits > 16 or any(c.bits != self.bits for c in comps):
            return
        if self.bits > 8:
            if not name.endswith("le") or av_frame.planes[0].line_size < 2 * av_frame.width:
                return
            self.dtype = np.dtype("<u2")
        planes = [c.plane for c in comps]
        w, h = av_frame.width, av_frame.height
        if planes == [0] and name.startswith("gray"):
            self.kind = "gray"
            return
        if not fmt.is_planar or planes[:3] != [0, 1, 2] or len(planes) > 4 or name.startswith(("gbr", "xyz")):
            return
        sx, sy = _subsampling(w, fmt.chroma_width(w)), _subsampling(h, fmt.chroma_height(h))
        if sx is None or sy is None:
            return
        self.sx, self.sy = sx, sy
        if (self.sx, self.sy) == (1, 1) and self.bits == 8 and not self.full and self.krkb == _BT601:
            self.kind = "i420"
        else:
            self.kind = "yuv"
            self.matrix = _ycbcr_matrix(self.bits, self.full, self.krkb)


def _subsampling(n: int, chroma_n: int) -> int | None:
    """log2 of the chroma subsampling that gives ``chroma_n`` samples for ``n`` (0, 1, 2), or None."""
    return next((s for s in range(3) if -((-n) >> s) == chroma_n), None)


_LAYOUTS: dict[tuple, _Layout] = {}


def _layout(av_frame) -> _Layout:
    key = (av_frame.format.name, av_frame.width, av_frame.height, int(av_frame.colorspace), int(av_frame.color_range))
    lay = _LAYOUTS.get(key)
    if lay is None:
        lay = _LAYOUTS[key] = _Layout(av_frame)
    return lay


def _plane(p, dtype, width: int, height: int) -> np.ndarray:
    """A PyAV plane as a (height, width) array view (no copy)."""
    item = 1 if dtype is np.uint8 else np.dtype(dtype).itemsize
    a = np.frombuffer(p, dtype)
    return a.reshape(-1, p.line_size // item)[:height, :width]


def _ycbcr_matrix(bits: int, full: bool, krkb: tuple[float, float]) -> np.ndarray:
    """The 3x4 affine map (float32) from (Y, Cb, Cr, 1) samples of ``bits`` bits to (B, G, R) in 0..255."""
    s = float(1 << (bits - 8))
    kr, kb = krkb
    kg = 1.0 - kr - kb
    ys, y0, cs = (1 / (255 * s), 0.0, 1 / (255 * s)) if full else (1 / (219 * s), 16 * s, 1 / (224 * s))
    rcr, bcb = 2 * (1 - kr), 2 * (1 - kb)
    m = 255.0 * np.array([[ys, bcb * cs, 0.0],
                          [ys, -kb * bcb / kg * cs, -kr * rcr / kg * cs],
                          [ys, 0.0, rcr * cs]])
    offset = -m @ np.array([y0, 128 * s, 128 * s])
    return np.hstack([m, offset[:, None]]).astype(np.float32)


def _ycbcr_to_bgr(y: np.ndarray, u: np.ndarray, v: np.ndarray, lay: _Layout) -> np.ndarray:
    """BGR uint8 (h, w, 3) of full-resolution Y, Cb, Cr samples (same shape) of ``lay.bits`` bits.

    One ``cv2.transform`` of the merged samples (rounded and saturated by OpenCV).
    """
    out = cv2.transform(cv2.merge([np.ascontiguousarray(c) for c in (y, u, v)]), lay.matrix)
    if out.dtype != np.uint8:   # 9-16 bit samples: the result is in 0..255 already, saturated at 0
        out = np.minimum(out, 255).astype(np.uint8)
    return out


class Frame:
    """One frame of a video, converted to BGR lazily and only where asked.

    Attributes
    ----------
    index : int
        0-based index over all frames the file holds, decoded or not
        (consecutive).
    time_s : float
        Presentation time, s, relative to frame 0; finite and strictly
        increasing from frame to frame.
    width, height : int
        Frame size, px.
    damaged : bool
        True for a placeholder of a frame the file holds but FFmpeg could not
        decode: it has a place and a time, no pixels (:meth:`bgr` raises
        :class:`DamagedFrameError`).
    concealed : bool
        True for a frame FFmpeg decoded after damage, before the next keyframe
        (or flagged corrupt by the decoder): it is built on reference frames
        that were lost, so its pixels may be wrong where the scene moved.
    time_estimated : bool
        True when ``time_s`` is not the container's timestamp but was filled
        in from the nominal frame rate (the PTS was missing, repeated or went
        back).

    Notes
    -----
    Converting a whole 1080p frame from the codec's YUV to BGR costs about
    as much as decoding it; the tracker needs BGR only around the markers,
    so :meth:`bgr` converts just the requested box, from views on the
    decoder's planes.  8-bit YUV 4:2:0 in limited range with the BT.601
    matrix (``yuv420p``, what most H.264 files and rotrack's generator give)
    is converted with OpenCV's I420 conversion; every other planar YCbCr
    format (4:2:2, 4:4:4, 4:4:0, 4:1:1, full range ``yuvj*``, BT.709/BT.2020
    matrices as the frame is tagged, 9 to 16 bit such as the 10-bit HEVC of
    phones) is converted box only, chroma upsampled by repetition as OpenCV
    does, with one ``cv2.transform`` by the frame's matrix; grey is the box's
    luma; any other pixel format (RGB, packed or
    semi-planar YUV, palettes) is converted whole by FFmpeg once and then
    cropped.
    """

    __slots__ = ("index", "time_s", "width", "height", "damaged", "concealed", "time_estimated",
                 "_av", "_full", "_planes", "_source")

    def __init__(self, index: int, time_s: float, av_frame=None, *, image: np.ndarray | None = None,
                 damaged: bool = False, concealed: bool = False, time_estimated: bool = False,
                 size: tuple[int, int] | None = None, source: str = "") -> None:
        self.index = index
        self.time_s = time_s
        #: a placeholder for a frame the file holds but that could not be decoded (no pixels)
        self.damaged = damaged
        #: decoded after damage, before the next keyframe: the pixels may be wrong
        self.concealed = concealed
        #: time_s was filled in from the nominal frame rate, not read from the container
        self.time_estimated = time_estimated
        self._av = av_frame
        self._full = image
        self._planes = None
        self._source = source
        if image is not None:
            self.height, self.width = image.shape[:2]
        elif av_frame is not None:
            self.width, self.height = av_frame.width, av_frame.height
        else:
            self.width, self.height = size if size is not None else (0, 0)

    @classmethod
    def from_array(cls, index: int, time_s: float, image: np.ndarray) -> "Frame":
        """Wrap a BGR array (H, W, 3) uint8 as a Frame (tests, synthetic data)."""
        return cls(index, time_s, image=image)

    @classmethod
    def placeholder(cls, index: int, time_s: float, size: tuple[int, int], *, time_estimated: bool = False,
                    source: str = "") -> "Frame":
        """A damaged frame: a place and a time, no pixels (``size`` = (width, height), px)."""
        return cls(index, time_s, damaged=True, time_estimated=time_estimated, size=size, source=source)

    @property
    def image(self) -> np.ndarray:
        """The whole frame as BGR (H, W, 3) uint8."""
        return self.bgr()

    def bgr(self, box: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """BGR pixels of ``box = (x0, y0, x1, y1)`` (end-exclusive, px), or of the whole frame.

        The box is clipped to the frame.  The returned array, shape
        (y1 - y0, x1 - x0, 3) uint8 after clipping, starts at ``(x0, y0)``
        exactly.

        Raises
        ------
        DamagedFrameError
            On a placeholder (``damaged``) frame, which has no pixels.
        """
        if box is None:
            box = (0, 0, self.width, self.height)
        x0, y0, x1, y1 = (int(v) for v in box)
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = max(min(x1, self.width), x0), max(min(y1, self.height), y0)
        if self._full is not None:
            return self._full[y0:y1, x0:x1]
        if self._av is None:
            where = f"{self._source}: " if self._source else ""
            raise DamagedFrameError(
                f"{where}frame {self.index} (t = {self.time_s:.3f} s) is damaged: FFmpeg could not decode it, "
                "it has no pixels"
            )
        lay, planes = self._planes or self._views()
        if lay.kind is None:
            self._full = self._av.to_ndarray(format="bgr24")
            return self._full[y0:y1, x0:x1]
        if x1 <= x0 or y1 <= y0:
            return np.empty((y1 - y0, x1 - x0, 3), np.uint8)
        if lay.kind == "i420":
            return _i420_box(planes, x0, y0, x1, y1)
        y = planes[0][y0:y1, x0:x1]
        if lay.kind == "gray":
            if lay.bits > 8:
                y = np.rint(y * (255.0 / ((1 << lay.bits) - 1))).astype(np.uint8)
            return cv2.cvtColor(np.ascontiguousarray(y), cv2.COLOR_GRAY2BGR)
        sx, sy = lay.sx, lay.sy
        cx0, cx1 = x0 >> sx, ((x1 - 1) >> sx) + 1
        cy0, cy1 = y0 >> sy, ((y1 - 1) >> sy) + 1
        uv = []
        for c in planes[1:3]:
            c = c[cy0:cy1, cx0:cx1]
            if sx or sy:  # nearest-neighbour upsampling of the box's chroma, then crop to the box
                c = np.repeat(np.repeat(c, 1 << sy, axis=0), 1 << sx, axis=1)
                c = c[y0 - (cy0 << sy): y1 - (cy0 << sy), x0 - (cx0 << sx): x1 - (cx0 << sx)]
            uv.append(c)
        return _ycbcr_to_bgr(y, uv[0], uv[1], lay)

    def bgr_windows(self, origins, side: int) -> np.ndarray:
        """BGR pixels of N square windows at once: (N, side, side, 3) uint8.

        Window i is ``bgr((x, y, x + side, y + side))`` for ``(x, y) =
        origins[i]`` (its top-left pixel, px); every window must lie inside
        the frame.  On ``yuv420p`` frames the windows' planes are stacked
        into one buffer and converted with one OpenCV call (the same pixels
        as converting each window alone: the conversion is per 2 x 2 block);
        the tracker's per-frame windows come from here.

        Raises
        ------
        ValueError
            A window not inside the frame.
        DamagedFrameError
            On a placeholder (``damaged``) frame.
        """
        w, h = self.width, self.height
        for x, y in origins:
            if x < 0 or y < 0 or x + side > w or y + side > h:
                raise ValueError(f"window ({x}, {y}) of side {side} px is not inside the {w}x{h} frame")
        if self._full is None and self._av is not None:
            lay, planes = self._planes or self._views()
            if lay.kind == "i420":
                out = _i420_windows(planes, origins, side, w, h)
                if out is not None:
                    return out
        out = np.empty((len(origins), side, side, 3), np.uint8)
        for i, (x, y) in enumerate(origins):
            out[i] = self.bgr((x, y, x + side, y + side))
        return out

    def _views(self) -> tuple:
        """(layout, plane views): what :meth:`bgr` reads, made once per frame."""
        f = self._av
        lay = _layout(f)
        planes: tuple = ()
        if lay.kind is not None:
            w, h = self.width, self.height
            avp = f.planes  # PyAV builds the plane list on every access
            planes = (_plane(avp[0], lay.dtype, w, h),)
            if lay.kind != "gray":
                cw, ch = -((-w) >> lay.sx), -((-h) >> lay.sy)
                planes += (_plane(avp[1], lay.dtype, cw, ch), _plane(avp[2], lay.dtype, cw, ch))
        self._planes = (lay, planes)
        return self._planes


def _i420_box(planes: tuple, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    """OpenCV's I420 conversion of an even-aligned box covering the request (odd frame edges padded)."""
    yp, up, vp = planes
    ex0, ey0 = x0 & ~1, y0 & ~1
    ex1, ey1 = (x1 + 1) & ~1, (y1 + 1) & ~1   # may pass an odd frame's last column/row by one
    bw, bh = ex1 - ex0, ey1 - ey0
    # I420 layout as OpenCV wants it: bh rows of Y, then the U and V planes packed bw wide
    buf = np.empty((bh * 3 // 2, bw), np.uint8)
    ys = yp[ey0:ey1, ex0:ex1]
    if ys.shape != (bh, bw):   # odd-sized frame: repeat the last column/row into the padding
        ys = np.pad(ys, ((0, bh - ys.shape[0]), (0, bw - ys.shape[1])), mode="edge")
    buf[:bh] = ys
    n = (bh // 2) * (bw // 2)
    flat = buf[bh:].reshape(-1)
    flat[:n].reshape(bh // 2, bw // 2)[:] = up[ey0 // 2: ey1 // 2, ex0 // 2: ex1 // 2]
    flat[n:].reshape(bh // 2, bw // 2)[:] = vp[ey0 // 2: ey1 // 2, ex0 // 2: ex1 // 2]
    out = cv2.cvtColor(buf, cv2.COLOR_YUV2BGR_I420)
    return out[y0 - ey0: y1 - ey0, x0 - ex0: x1 - ex0]


def _i420_windows(planes: tuple, origins, side: int, width: int, height: int) -> np.ndarray | None:
    """:func:`_i420_box` of N equal windows in one OpenCV call, or None where one's even box leaves the frame.

    Each window's even-aligned box (side ``e``, the smallest even side that
    covers the window wherever it starts) is copied into one I420 buffer,
    the boxes side by side (Y, then U, then V, as OpenCV lays I420 out):
    4:2:0 chroma is per 2 x 2 block, so converting them together gives each
    box the pixels it gets alone, and OpenCV's row-wise vector code runs on
    rows N boxes long (a tall stack of narrow boxes converts ~4x slower).
    """
    yp, up, vp = planes
    n = len(origins)
    e = (side + 2) & ~1
    he = e // 2
    buf = np.empty((e * 3 // 2, n * e), np.uint8)
    ys = buf[:e]
    flat = buf[e:].reshape(-1)
    us = flat[:he * n * he].reshape(he, n * he)
    vs = flat[he * n * he:].reshape(he, n * he)
    crops = []
    for i, (x, y) in enumerate(origins):
        ex, ey = x & ~1, y & ~1
        if ex + e > width or ey + e > height:
            return None
        ys[:, i * e:(i + 1) * e] = yp[ey:ey + e, ex:ex + e]
        cx, cy = ex >> 1, ey >> 1
        us[:, i * he:(i + 1) * he] = up[cy:cy + he, cx:cx + he]
        vs[:, i * he:(i + 1) * he] = vp[cy:cy + he, cx:cx + he]
        crops.append((y - ey, i * e + x - ex))
    conv = cv2.cvtColor(buf, cv2.COLOR_YUV2BGR_I420)
    out = np.empty((n, side, side, 3), np.uint8)
    for i, (dy, dx) in enumerate(crops):
        out[i] = conv[dy:dy + side, dx:dx + side]
    return out


# --------------------------------------------------------------------------
# probe
# --------------------------------------------------------------------------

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


def _reason(exc: BaseException) -> str:
    """FFmpeg's reason for an av error, one line, without PyAV's errno prefix."""
    return getattr(exc, "strerror", None) or type(exc).__name__


def _open(path: Path):
    import av

    try:
        return av.open(str(path))
    except Exception as exc:  # av.error.* for truncated / non-video files
        raise InputError(f"{path}: not a readable video ({_reason(exc)})") from None


def _nominal_rate(stream) -> float:
    """The stream's frame rate, frames/s (0.0 if unknown).

    The average rate (frames over duration) where FFmpeg's own guess
    (``av_guess_frame_rate``) agrees with it within 5 %, else the guess: with
    broken timestamps the average is garbage (all PTS 0 gives 900 frames/s)
    while the guess also uses the codec's and the container's declared rate.
    """
    def rate(r):
        try:
            x = float(r) if r else 0.0
        except (TypeError, ValueError, ZeroDivisionError):
            return 0.0
        return x if math.isfinite(x) and 0.0 < x < 1e6 else 0.0

    avg, guess = rate(stream.average_rate), rate(stream.guessed_rate)
    if avg and guess:
        return avg if abs(avg / guess - 1.0) < 0.05 else guess
    return avg or guess or rate(stream.base_rate)


def _info(path: Path, c) -> VideoInfo:
    """The :class:`VideoInfo` of an open container."""
    try:
        if not c.streams.video:
            raise InputError(f"{path}: no video stream in this file")
        st = c.streams.video[0]
        cc = st.codec_context
        duration = None
        if st.duration is not None and st.time_base is not None:
            duration = float(st.duration * st.time_base)
        elif c.duration is not None:
            duration = c.duration / 1e6
        created = c.metadata.get("creation_time") or st.metadata.get("creation_time")
        codec = cc.codec
        return VideoInfo(
            path=path,
            width=int(cc.width),
            height=int(cc.height),
            codec=str(codec.canonical_name),
            fps_nominal=_nominal_rate(st),
            n_frames=int(st.frames) if st.frames else None,
            duration_s=duration,
            creation_time=_parse_creation_time(created),
            decoder=str(codec.name),
            pixel_format=str(cc.pix_fmt or ""),
        )
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"{path}: not a readable video ({_reason(exc)})") from None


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
    path = Path(path)
    _check_file(path)
    c = _open(path)
    try:
        return _info(path, c)
    finally:
        c.close()


# --------------------------------------------------------------------------
# the reader
# --------------------------------------------------------------------------

#: Frames held back at most while waiting for a sane timestamp after a broken
#: one (only ever when timestamps are broken); beyond it the nominal rate is used.
_TIME_LOOKAHEAD = 8
#: Assumed frame rate, frames/s, when a file with broken timestamps declares none.
_FALLBACK_FPS = 30.0
#: How often a demuxer error is retried (each time from where reading stopped)
#: before the rest of the file is given up.
_DEMUX_RETRIES = 16
#: A run of zero bytes no H.264/HEVC packet can hold (their NAL payloads escape
#: any 00 00 0x with emulation prevention, length prefixes hold at most 3 zero bytes):
#: the mark of zeroed sectors, which the decoders often do not notice.
_ZERO_RUN = bytes(32)
_ZERO_RUN_CODECS = ("h264", "hevc")
#: At most this many placeholders fill one gap in time after damage.
_MAX_GAP_FRAMES = 100_000


def _ranges(indices: list[int]) -> list[tuple[int, int]]:
    """Sorted indices -> inclusive (first, last) runs."""
    out: list[tuple[int, int]] = []
    for i in indices:
        if out and i == out[-1][1] + 1:
            out[-1] = (out[-1][0], i)
        else:
            out.append((i, i))
    return out


def _show_ranges(ranges: list[tuple[int, int]], limit: int = 4) -> str:
    parts = [f"{a}" if a == b else f"{a}-{b}" for a, b in ranges[:limit]]
    more = len(ranges) - limit
    return ", ".join(parts) + (f" and {more} more range{'s' * (more > 1)}" if more > 0 else "")


class _Clock:
    """Frame times: the PTS where sane, the nominal rate where not.

    A time is sane when it is later than the previous frame's (by at least
    ``eps``, a thousandth of the nominal frame interval).  Frames with a
    missing, repeated or decreasing PTS are held (at most ``_TIME_LOOKAHEAD``)
    until a sane one arrives that leaves them room (a tenth of the nominal
    interval each); they get the nominal step after the last sane time when
    that fits below the next sane time, else are spread evenly between the
    two -- so every sane PTS is kept and times stay strictly increasing.
    Held too long (or at the end), they get the nominal step.
    """

    __slots__ = ("step", "eps", "last", "last_raw", "pending", "estimated", "why")

    def __init__(self, fps: float) -> None:
        self.step = 1.0 / fps
        self.eps = 1e-3 * self.step
        self.last: float | None = None      # time_s of the last frame released
        self.last_raw = -math.inf          # the last sane raw (container) time
        self.pending: list[Frame] = []      # frames waiting for a sane time
        self.estimated: list[int] = []      # indices whose time was estimated
        self.why: set[str] = set()

    def push(self, fr: Frame, raw: float | None) -> list[Frame]:
        """Give ``fr`` its time; returns the frames now ready, in order."""
        if raw is not None and math.isfinite(raw) and raw > self.last_raw \
                and (self.last is None or raw - self.last > self.eps + 0.1 * self.step * len(self.pending)):
            out = self._release(raw) if self.pending else []
            fr.time_s = raw
            self.last = self.last_raw = raw
            out.append(fr)
            return out
        if raw is None or not math.isfinite(raw):
            self.why.add("missing")
        elif raw == self.last_raw:
            self.why.add("repeated")
        else:
            self.why.add("going back")
        if self.last is None:   # the very first frame has no usable time: it is time 0
            fr.time_s = 0.0
            fr.time_estimated = True
            self.estimated.append(fr.index)
            self.last = 0.0
            return [fr]
        self.pending.append(fr)
        if len(self.pending) >= _TIME_LOOKAHEAD:
            return self._release(None)
        return []

    def _release(self, nxt: float | None) -> list[Frame]:
        n = len(self.pending)
        a = self.last
        if nxt is None or a + n * self.step < nxt:
            times = [a + (k + 1) * self.step for k in range(n)]
        else:
            d = (nxt - a) / (n + 1)
            times = [a + (k + 1) * d for k in range(n)]
        out = self.pending
        for fr, t in zip(out, times):
            fr.time_s = t
            fr.time_estimated = True
            self.estimated.append(fr.index)
        self.pending = []
        self.last = times[-1]
        return out

    def flush(self) -> list[Frame]:
        return self._release(None) if self.pending else []


class _Failure:
    """An exception raised in the decoding thread, carried to the consumer."""

    __slots__ = ("exc",)

    def __init__(self, exc: BaseException) -> None:
        self.exc = exc


#: Fewest frames decoded ahead in a background thread by default (see ``VideoReader(prefetch=)``).
PREFETCH = 4
#: Most frames decoded ahead by default.
PREFETCH_MAX = 16
#: Decoded bytes the default prefetch may hold (16 frames of 1080p 4:2:0, 5 of 4K).
PREFETCH_BYTES = 64 << 20


class VideoReader:
    """Stream the frames of a video with their presentation timestamps.

    Iterating yields :class:`Frame` objects in presentation order.
    Decoding is FFmpeg's (through PyAV) with its frame and slice threads,
    which decode ahead while the consumer works; only a handful of frames
    are alive at any time whatever the video's length.

    Parameters
    ----------
    path : str or Path
        The video file.
    threads : int or None
        Decoder threads; None lets FFmpeg choose (one per core, plus one).
        Give a smaller number when several readers share the cores (batch
        workers): ``threads=1`` decodes on one core.
    keep_concealed : bool
        Deliver the pixels of concealed frames (decoded after damage before
        the next keyframe, see :class:`Frame`) with ``concealed=True``.  By
        default they are delivered as placeholders (``damaged=True`` and
        ``concealed=True``, no pixels): where the scene moved while frames
        were lost, their pixels show it in the wrong place.
    prefetch : int or None
        Frames decoded ahead in a background thread (0: decode in the
        consumer's thread).  FFmpeg's frame threads decode only as far ahead
        as packets are handed to them; the background thread keeps handing
        them over while the consumer works on a frame.  Costs ``prefetch``
        decoded frames of memory.  None (the default): as many as fit in
        :data:`PREFETCH_BYTES` of decoded frames, from :data:`PREFETCH` to
        :data:`PREFETCH_MAX` (16 at 1080p, 5 at 4K).

    Attributes
    ----------
    info : VideoInfo
        Container metadata (see :func:`probe`).
    frames_read : int
        Frames delivered so far (placeholders included).
    damaged_ranges : list of (int, int)
        After iteration: inclusive ``(first, last)`` frame indices of the
        placeholder (``damaged``) frames.
    concealed_ranges : list of (int, int)
        After iteration: inclusive ranges of ``concealed`` frames.
    damage_warning : str or None
        After iteration: one line saying which frames could not be decoded
        or were concealed, None when every frame decoded cleanly.
    truncated : str or None
        After iteration: None when the video reads to its end, else a one-line
        message saying after which frame decoding stopped (a file cut short,
        a read error, or a tail without decodable frames); every frame before
        that point was delivered.
    time_warning : str or None
        After iteration: one line when some frame times had to be estimated
        from the nominal frame rate (which frames, why), else None.

    Notes
    -----
    What the reader guarantees: indices run 0, 1, 2 ... over all delivered
    frames (decoded and placeholders, in presentation order); ``time_s``
    starts at 0, is finite and strictly increasing; every sane PTS is kept;
    every frame FFmpeg decodes is delivered (damage in the middle does not
    end the video, the frames still in the decoder at the end of a cut file
    are not lost).  See docs/video.md.

    Examples
    --------
    >>> for frame in VideoReader("video.mp4"):       # doctest: +SKIP
    ...     if not frame.damaged:
    ...         print(frame.index, frame.time_s, frame.bgr((0, 0, 64, 64)).shape)
    """

    def __init__(self, path: str | Path, *, threads: int | None = None, keep_concealed: bool = False,
                 prefetch: int | None = None) -> None:
        self.path = Path(path)
        if threads is not None:
            threads = int(check_number("threads", threads, ge=1, le=64, integer=True))
        self.threads = threads
        if prefetch is not None:
            prefetch = int(check_number("prefetch", prefetch, ge=0, le=256, integer=True))
        self.keep_concealed = bool(keep_concealed)
        _check_file(self.path)
        container = _open(self.path)
        try:
            self.info = _info(self.path, container)
        except BaseException:
            container.close()
            raise
        if prefetch is None:  # by the decoded size (8-bit 4:2:0: 1.5 bytes a pixel)
            size = max(1.5 * self.info.width * self.info.height, 1.0)
            prefetch = min(max(int(PREFETCH_BYTES // size), PREFETCH), PREFETCH_MAX)
        self.prefetch = prefetch
        self._container = container   # opening costs 10-30 ms (stream probing): reused by the first iteration
        self._reset()

    def _reset(self) -> None:
        self.frames_read = 0
        self.truncated: str | None = None
        #: (first, last) frame indices of damaged placeholders, inclusive
        self.damaged_ranges: list[tuple[int, int]] = []
        #: (first, last) frame indices of concealed frames, inclusive
        self.concealed_ranges: list[tuple[int, int]] = []
        #: one line when some frame times had to be estimated, else None
        self.time_warning: str | None = None
        #: packets the decoder refused (or the demuxer marked corrupt, or zeroed)
        self.decode_errors = 0
        #: frames that came out of the decoder after their place was given to a placeholder (dropped)
        self.late_frames = 0

    def close(self) -> None:
        """Close the file if it is still open (an iteration closes it by itself)."""
        if self._container is not None:
            self._container.close()
            self._container = None

    def __enter__(self) -> "VideoReader":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def damage_warning(self) -> str | None:
        """One line saying which frames could not be decoded or were concealed (None when all decoded cleanly)."""
        if not self.damaged_ranges and not self.concealed_ranges:
            return None
        hidden = {i for a, b in self.concealed_ranges for i in range(a, b + 1)}
        lost = _ranges([i for a, b in self.damaged_ranges for i in range(a, b + 1) if i not in hidden])
        n = sum(b - a + 1 for a, b in lost)
        m = len(hidden)
        parts = []
        if n:
            parts.append(f"{n} frame{'s' * (n != 1)} could not be decoded (frames {_show_ranges(lost)})")
        if m:
            what = "may show wrong pixels" if self.keep_concealed else "were left without pixels"
            parts.append(f"{m} frame{'s' * (m != 1)} decoded after the damage before the next keyframe are built on "
                         f"lost frames and {what} (frames {_show_ranges(self.concealed_ranges)})")
        return f"{self.path}: damaged video: " + "; ".join(parts)

    def __iter__(self) -> Iterator[Frame]:
        self._reset()
        frames = self._decode()
        if self.prefetch:
            yield from self._prefetched(frames)
            return
        for fr in frames:
            self.frames_read += 1
            yield fr

    def _prefetched(self, frames: Iterator[Frame]) -> Iterator[Frame]:
        """``frames`` decoded in a background thread, up to ``prefetch`` ahead of the consumer.

        The hand-over is a deque under one lock; a side that has to wait is
        woken only when there is a batch for it: the consumer (which found
        no frame waiting) once half of ``prefetch`` frames are waiting or the
        video has ended, the producer (once ``prefetch`` frames are waiting)
        once the consumer has taken half of them.  Both then run through a
        batch without sleeping: a tracker woken for every frame starts every
        frame on a core the decoder's threads have just used, its caches
        cold (measured at 1080p: the tracking thread's CPU 0.77 → 0.62 s for
        1200 frames, docs/benchmarks.md).
        """
        import threading
        from collections import deque

        buf: deque = deque()
        cond = threading.Condition(threading.Lock())
        hi = self.prefetch
        lo = max(hi // 2, 1)
        flags = [False, False, False]  # consumer waiting, producer waiting, stop
        end = object()

        def put(item) -> None:
            with cond:
                while len(buf) >= hi and not flags[2]:
                    flags[1] = True
                    cond.wait()
                    flags[1] = False
                buf.append(item)
                if flags[0] and (len(buf) >= lo or not isinstance(item, Frame)):
                    cond.notify()  # a batch, the end or a failure

        def produce() -> None:
            try:
                for fr in frames:
                    put(fr)
                    if flags[2]:
                        break
            except BaseException as exc:  # handed over to the consumer, raised there
                put(_Failure(exc))
                return
            finally:
                frames.close()   # an early stop closes the file
            put(end)

        th = threading.Thread(target=produce, name=f"rotrack-decode {self.path.name}", daemon=True)
        th.start()
        try:
            while True:
                with cond:
                    while not buf:
                        flags[0] = True
                        cond.wait()
                        flags[0] = False
                    fr = buf.popleft()
                    if flags[1] and len(buf) <= lo:
                        cond.notify()
                if fr is end:
                    break
                if isinstance(fr, _Failure):
                    raise fr.exc
                self.frames_read += 1
                yield fr
        finally:
            with cond:
                flags[2] = True   # a producer waiting for room sees the stop
                buf.clear()
                cond.notify_all()
            th.join()

    def _decode(self) -> Iterator[Frame]:
        import av

        info = self.info
        container, self._container = self._container, None
        if container is None:
            container = _open(self.path)
        size = (info.width, info.height)
        src = str(self.path)
        keep = self.keep_concealed
        clock = _Clock(info.fps_nominal or _FALLBACK_FPS)
        damaged: list[int] = []
        concealed: list[int] = []
        error: str | None = None          # the last decode/demux error (FFmpeg's reason)
        read_error: str | None = None     # the demuxer failed before the end
        n_decoded = 0
        n_rows = 0                        # frames delivered (placeholders included)
        last_good = (-1, 0.0)             # index and time of the last decoded frame delivered
        k = 0                             # the next frame index
        pts0: int | None = None           # PTS of time 0
        base = 0.0                        # time of pts0 (0 unless frames without PTS came first)
        tbf = 0.0

        armed = [False]   # after damage, until a clean keyframe: a gap in time means frames were lost

        def place(rows: list) -> list[Frame]:
            """Index ``rows`` [(frame, pts)], time them; the frames now ready, in order."""
            nonlocal k, pts0, base
            ready: list[Frame] = []
            for fr, p in rows:
                if p is None or not tbf:
                    raw = None
                else:
                    if pts0 is None:
                        pts0 = p
                        base = clock.last + clock.step * (1 + len(clock.pending)) if clock.last is not None else 0.0
                    raw = (p - pts0) * tbf + base
                if armed[0] and raw is not None and clock.last is not None and not clock.pending \
                        and raw - clock.last > 1.5 * clock.step:
                    # frames the demuxer skipped while resynchronising (no packet, no PTS):
                    # placeholders at the nominal rate across the gap
                    n = min(int(round((raw - clock.last) / clock.step)) - 1, _MAX_GAP_FRAMES)
                    for j in range(n):
                        ph = Frame.placeholder(k, clock.last + (raw - clock.last) * (j + 1) / (n + 1), size,
                                               time_estimated=True, source=src)
                        k += 1
                        damaged.append(ph.index)
                        clock.estimated.append(ph.index)
                        ready.append(ph)
                    if n > 0:
                        clock.last = ready[-1].time_s
                fr.index = k
                k += 1
                if fr.damaged:
                    damaged.append(fr.index)
                if fr.concealed:
                    concealed.append(fr.index)
                elif not fr.damaged and fr._av.key_frame:
                    armed[0] = False
                ready += clock.push(fr, raw)
            return ready

        try:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            if self.threads is not None:
                stream.codec_context.thread_count = self.threads
            tbf = float(stream.time_base) if stream.time_base else 0.0
            zero_check = info.codec in _ZERO_RUN_CODECS
            heap: list[int] = []       # PTS of packets sent whose frame has not come out yet
            damage = False             # damage seen: frames missing from the decoder's output are placeholders
            # Concealment, in decode order: after damage every packet sent until the next keyframe
            # packet is built on lost references, and so are the packets still in the decoder when an
            # error surfaces (with frame threads an error can come out a few packets late).
            tainted: set[int] = set()  # PTS of packets whose frames are concealed
            sent: dict[int, tuple[int, bool]] = {}  # PTS -> (decode-order number, keyframe) of packets in the decoder
            n_sent = 0
            taint_send = False         # packets sent now are tainted
            lead_below: int | None = None  # after that keyframe, packets with an earlier PTS still are
            taint_frames = False       # the same in output order, for frames without PTS
            last_pts: int | None = None    # the latest PTS that came out of the decoder
            placed: set[int] = set()       # PTS given to placeholders
            lost_unplaced = 0          # frames lost in packets without PTS (placed before the next frame)
            packets = container.demux(stream)
            retries = 0
            while True:
                try:
                    packet = next(packets)
                except StopIteration:
                    break
                except av.error.FFmpegError as exc:
                    # a read error: go on from where the demuxer stopped, a few times
                    error = read_error = _reason(exc)
                    damage = taint_send = taint_frames = armed[0] = True
                    lead_below = None
                    retries += 1
                    if retries > _DEMUX_RETRIES:
                        break
                    packets = container.demux(stream)
                    continue
                p = packet.pts
                if packet.is_corrupt or (zero_check and _ZERO_RUN in bytes(packet)):
                    # A packet the demuxer knows is incomplete (a cut file), or one holding a run of
                    # zero bytes (zeroed sectors: H.264/HEVC payloads never hold one, their
                    # emulation prevention forbids it) is not sent: it cannot decode right, and with
                    # frame threads an undecodable packet takes frames still in flight with it.
                    self.decode_errors += 1
                    damage = taint_send = taint_frames = armed[0] = True
                    lead_below = None
                    if p is not None:
                        heapq.heappush(heap, p)
                    else:
                        lost_unplaced += 1
                    continue
                if p is not None and packet.size and not packet.is_discard:
                    heapq.heappush(heap, p)
                    sent[p] = (n_sent, packet.is_keyframe)
                    n_sent += 1
                    if taint_send:
                        if packet.is_keyframe:
                            taint_send = False
                            lead_below = p
                        else:
                            tainted.add(p)
                    elif lead_below is not None and p < lead_below:
                        tainted.add(p)
                try:
                    frames = packet.decode()
                except av.error.FFmpegError as exc:
                    error = _reason(exc)
                    self.decode_errors += 1
                    damage = taint_send = taint_frames = armed[0] = True
                    lead_below = None
                    tainted.update(heap)
                    if p is None:
                        lost_unplaced += 1
                    continue
                for f in frames:
                    q = f.pts
                    lost = None
                    mine = None
                    if q is not None:
                        if placed and q in placed and (last_pts is None or q <= last_pts):
                            # a frame out late (after damage) whose place was given to a placeholder
                            placed.discard(q)
                            self.late_frames += 1
                            continue
                        mine = sent.pop(q, None)
                        if heap:
                            h = heap[0]
                            if h == q:
                                heapq.heappop(heap)
                            elif h < q:   # frames that never came out: placeholders if damage explains them
                                lost = []
                                while heap and heap[0] < q:
                                    h = heapq.heappop(heap)
                                    tainted.discard(h)
                                    sent.pop(h, None)
                                    if damage and (last_pts is None or h > last_pts):
                                        lost.append((Frame.placeholder(0, 0.0, size, source=src), h))
                                        placed.add(h)
                                if heap and heap[0] == q:
                                    heapq.heappop(heap)
                        if last_pts is None or q > last_pts:
                            last_pts = q
                        hide = False
                        if tainted and q in tainted:
                            tainted.discard(q)
                            hide = True
                    else:
                        if lost_unplaced:
                            lost = [(Frame.placeholder(0, 0.0, size, source=src), None) for _ in range(lost_unplaced)]
                            lost_unplaced = 0
                            taint_frames = True
                        hide = taint_frames and not f.key_frame
                        if f.key_frame:
                            taint_frames = False
                    n_decoded += 1
                    if f.is_corrupt:
                        # the decoder concealed errors in this frame: the frames that follow it in
                        # decode order, up to the next keyframe, are built on it
                        hide = damage = taint_frames = armed[0] = True
                        after = sorted((n, key, h) for h, (n, key) in sent.items() if mine is None or n > mine[0])
                        restart = next((i for i, (n, key, h) in enumerate(after) if key), None)
                        if restart is None:
                            tainted.update(h for n, key, h in after)
                            taint_send, lead_below = True, None
                        else:   # the next keyframe is already in the decoder
                            kp = after[restart][2]
                            tainted.update(h for n, key, h in after[:restart])
                            tainted.update(h for n, key, h in after[restart + 1:] if h < kp)
                            if not taint_send:
                                lead_below = kp
                    if hide:
                        if keep:
                            fr = Frame(0, 0.0, f, concealed=True, source=src)
                        else:
                            fr = Frame.placeholder(0, 0.0, size, source=src)
                            fr.concealed = True
                    else:
                        fr = Frame(0, 0.0, f, source=src)
                    if lost or clock.pending or pts0 is None or q is None or armed[0]:
                        for out in place(lost + [(fr, q)] if lost else [(fr, q)]):
                            n_rows += 1
                            if not out.damaged:
                                last_good = (out.index, out.time_s)
                            yield out
                        continue
                    # the common case: a frame with a sane PTS, nothing held back
                    fr.index = k
                    k += 1
                    if hide:
                        concealed.append(fr.index)
                        if not keep:
                            damaged.append(fr.index)
                    raw = (q - pts0) * tbf + base
                    if raw - clock.last > clock.eps and raw > clock.last_raw:
                        fr.time_s = clock.last = clock.last_raw = raw
                        ready = (fr,)
                    else:
                        ready = clock.push(fr, raw)
                    for out in ready:
                        n_rows += 1
                        if not out.damaged:
                            last_good = (out.index, out.time_s)
                        yield out
            # the end: frames the file holds that never came out of the decoder
            rows = [(Frame.placeholder(0, 0.0, size, source=src), h)
                    for h in sorted(h for h in heap if last_pts is not None and h > last_pts)]
            if n_decoded:
                rows += [(Frame.placeholder(0, 0.0, size, source=src), None) for _ in range(lost_unplaced)]
            for out in place(rows) + clock.flush():
                n_rows += 1
                if not out.damaged:
                    last_good = (out.index, out.time_s)
                yield out
        finally:
            container.close()
        if n_decoded == 0:
            raise InputError(f"{self.path}: no frame could be decoded ({error or 'damaged or not a video'})")
        self.damaged_ranges = _ranges(damaged)
        self.concealed_ranges = _ranges(concealed)
        if clock.estimated:
            est = _ranges(sorted(clock.estimated))
            n = len(clock.estimated)
            rate = f"{fmt_g(info.fps_nominal)} frames/s" if info.fps_nominal else \
                f"{fmt_g(_FALLBACK_FPS)} frames/s (assumed: the file declares no rate)"
            self.time_warning = (
                f"{self.path}: {n} frame time{'s' * (n != 1)} estimated from the nominal rate {rate} "
                f"(frames {_show_ranges(est)}): the file's timestamps are {' or '.join(sorted(clock.why))}"
            )
        self._check_complete(last_good, read_error, n_rows)

    def _check_complete(self, last_good: tuple[int, float], read_error: str | None, n_rows: int) -> None:
        info = self.info
        expected = info.n_frames
        if expected is None and info.duration_s and info.fps_nominal:
            expected = int(round(info.duration_s * info.fps_nominal))
        short = expected and n_rows < expected - max(2, int(0.01 * expected))
        tail_lost = bool(self.damaged_ranges) and self.damaged_ranges[-1][1] == n_rows - 1
        if short or read_error or tail_lost:
            of = f" of {expected} frames the container declares" if expected else ""
            why = f" ({read_error})" if read_error else ""
            if tail_lost:
                a, b = self.damaged_ranges[-1]
                why += f"; frames {a}-{b} at the end have no pixels" if b > a else f"; frame {a} at the end has no pixels"
            self.truncated = (
                f"{self.path}: decoding stopped after frame {last_good[0]} "
                f"(t = {last_good[1]:.3f} s){of}{why}; file truncated or damaged, the frames before were kept"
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
            if fr.damaged:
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
