"""Camera intrinsics and lens distortion from checkerboard views.

A :class:`CameraModel` holds the pinhole matrix and OpenCV's distortion
coefficients of one camera at one frame size, measured with
:func:`calibrate_camera` from views of a printed checkerboard (a video of the
board waved in front of the camera, or a folder of stills).  Its one job in
rotrack is :meth:`CameraModel.undistort_points`: image positions in px of the
real (distorted) camera -> px of the ideal pinhole camera with the same
matrix, so that straight lines are straight and a plane homography
(:mod:`calibration.plane`) is exact.

Image coordinates follow ``docs/conventions.md`` (x right, y down, pixel
centres at integer coordinates -- OpenCV's convention).  The JSON file format
is described in ``docs/camera-plane.md``.

This module is the bottom layer: it reads videos with PyAV directly and never
imports :mod:`tracker` or :mod:`analysis`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Iterator

import cv2
import numpy as np

from rotrack.calibration.jsonio import check_header, field_int, field_numbers, nested_floats, read_json, write_json
from rotrack.errors import InputError
from rotrack.validate import check_number

__all__ = [
    "CameraModel",
    "calibrate_camera",
    "frames_from_video",
    "frames_from_images",
    "CAMERA_FORMAT",
]

#: Value of the ``format`` field of a camera JSON file.
CAMERA_FORMAT = "rotrack.camera"
_VERSION = 1

#: The corner finder runs on images no larger than this (longer side, px);
#: larger frames are searched downscaled, corners refined at full size.
_FINDER_MAX_SIDE = 1280
#: Default number of frames sampled from a calibration video.
_VIDEO_SAMPLES = 40
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")


# --------------------------------------------------------------------------
# the model
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class CameraModel:
    """Intrinsics and lens distortion of one camera at one frame size.

    Attributes
    ----------
    image_size : (int, int)
        ``(width, height)`` of the frames the model is valid for, px.
    camera_matrix : 3x3 nested tuple of float
        ``((fx, 0, cx), (0, fy, cy), (0, 0, 1))``, px (OpenCV's camera matrix;
        pixel centres at integer coordinates).
    dist_coeffs : tuple of float
        OpenCV distortion coefficients ``(k1, k2, p1, p2, k3)`` (5 values;
        more if a rational model was used), dimensionless.
    rms_px : float
        RMS reprojection error of the board corners over all used views, px.
    n_views_used : int
        Views in which the board was found and used.
    n_views_skipped : int
        Views searched without finding the board.
    board : (int, int, float)
        ``(cols, rows, square_mm)``: inner corners per row and per column of
        the checkerboard, and the side of one square, mm.
    source : str
        What the views came from (a file or folder name), for information.
    """

    image_size: tuple[int, int]
    camera_matrix: tuple[tuple[float, float, float], ...]
    dist_coeffs: tuple[float, ...]
    rms_px: float
    n_views_used: int
    n_views_skipped: int
    board: tuple[int, int, float]
    source: str = ""

    # ---------------------------------------------------------------- numbers

    @property
    def K(self) -> np.ndarray:
        """The camera matrix as a (3, 3) float64 array (a copy)."""
        return np.array(self.camera_matrix, dtype=float)

    @property
    def D(self) -> np.ndarray:
        """The distortion coefficients as a 1-D float64 array (a copy)."""
        return np.array(self.dist_coeffs, dtype=float)

    @property
    def fx(self) -> float:
        return float(self.camera_matrix[0][0])

    @property
    def fy(self) -> float:
        return float(self.camera_matrix[1][1])

    @property
    def cx(self) -> float:
        return float(self.camera_matrix[0][2])

    @property
    def cy(self) -> float:
        return float(self.camera_matrix[1][2])

    # ---------------------------------------------------------------- use

    def undistort_points(self, xy) -> np.ndarray:
        """Distorted image px -> px of the ideal (distortion-free) pinhole camera.

        Uses ``cv2.undistortPoints(..., P=camera_matrix)`` with an iteration
        that converges also near the frame corners, so the result is in px of
        a camera with the same matrix and no distortion.

        Parameters
        ----------
        xy : array_like, shape (N, 2)
            Image positions (x, y), px.  Rows with a NaN pass through as NaN.

        Returns
        -------
        ndarray, shape (N, 2), float64
        """
        p = np.asarray(xy, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"xy: expected shape (N, 2), got {p.shape}")
        out = np.full(p.shape, np.nan)
        ok = np.isfinite(p).all(axis=1)
        if ok.any():
            out[ok] = _undistort(p[ok], self.K, self.D)
        return out

    def distort_points(self, xy) -> np.ndarray:
        """Inverse of :meth:`undistort_points`: ideal pinhole px -> real camera px.

        Rows with a NaN pass through as NaN.
        """
        p = np.asarray(xy, dtype=float)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValueError(f"xy: expected shape (N, 2), got {p.shape}")
        out = np.full(p.shape, np.nan)
        ok = np.isfinite(p).all(axis=1)
        if ok.any():
            K = self.K
            # pixel -> normalised ray (z = 1), then project through the lens model
            n = (p[ok] - K[:2, 2]) / np.diag(K)[:2]
            obj = np.concatenate([n, np.ones((n.shape[0], 1))], axis=1).reshape(-1, 1, 3)
            img, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), K, self.D)
            out[ok] = img.reshape(-1, 2)
        return out

    # ---------------------------------------------------------------- files

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of :meth:`to_json` (also embedded in plane files)."""
        cols, rows, sq = self.board
        return {
            "format": CAMERA_FORMAT,
            "version": _VERSION,
            "image_size_px": [int(self.image_size[0]), int(self.image_size[1])],
            "camera_matrix": [[float(v) for v in row] for row in self.camera_matrix],
            "dist_coeffs": [float(v) for v in self.dist_coeffs],
            "rms_px": float(self.rms_px),
            "n_views_used": int(self.n_views_used),
            "n_views_skipped": int(self.n_views_skipped),
            "board": {"cols": int(cols), "rows": int(rows), "square_mm": float(sq)},
            "source": str(self.source),
        }

    def to_json(self, path: str | os.PathLike) -> None:
        """Write the model as a JSON file (atomically; see docs/camera-plane.md)."""
        write_json(self.to_dict(), path)

    @classmethod
    def from_dict(cls, d: Any, where: str) -> "CameraModel":
        """Build a model from a parsed JSON object; ``where`` names it in errors."""
        check_header(d, fmt=CAMERA_FORMAT, version=_VERSION, where=where)
        size = field_numbers(d, "image_size_px", where, shape=(2,))
        if not all(v >= 1 and v == int(v) for v in size):
            raise InputError(f"{where}: field 'image_size_px': expected [width, height], positive integers")
        K = field_numbers(d, "camera_matrix", where, shape=(3, 3))
        if not (K[0, 0] > 0 and K[1, 1] > 0 and np.allclose(K[2], [0, 0, 1]) and K[1, 0] == 0):
            raise InputError(f"{where}: field 'camera_matrix': expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]]"
                             " with fx, fy > 0")
        D = field_numbers(d, "dist_coeffs", where)
        if D.ndim != 1 or D.size not in (4, 5, 8, 12, 14):
            raise InputError(f"{where}: field 'dist_coeffs': expected 4, 5, 8, 12 or 14 numbers")
        rms = float(field_numbers(d, "rms_px", where, shape=()))
        used = field_int(d, "n_views_used", where)
        skipped = field_int(d, "n_views_skipped", where)
        b = d.get("board")
        if not isinstance(b, dict):
            raise InputError(f"{where}: field 'board' missing or not an object {{cols, rows, square_mm}}")
        cols = field_int(b, "cols", where, prefix="board.")
        rows = field_int(b, "rows", where, prefix="board.")
        sq = float(field_numbers(b, "square_mm", where, shape=(), prefix="board."))
        src = d.get("source", "")
        return cls(
            image_size=(int(size[0]), int(size[1])),
            camera_matrix=nested_floats(K),
            dist_coeffs=tuple(float(v) for v in D),
            rms_px=rms,
            n_views_used=used,
            n_views_skipped=skipped,
            board=(cols, rows, sq),
            source=str(src),
        )

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> "CameraModel":
        """Read a file written by :meth:`to_json`.

        Raises
        ------
        InputError
            Missing or unreadable file, invalid JSON, a missing or malformed
            field (one line naming the file and the field).
        """
        return cls.from_dict(read_json(path), str(path))


# --------------------------------------------------------------------------
# calibration
# --------------------------------------------------------------------------

def calibrate_camera(images: Iterable[np.ndarray], *, board: tuple[int, int], square_mm: float,
                     source: str = "images", fix_k3: bool = False) -> CameraModel:
    """Measure a camera's intrinsics and distortion from checkerboard views.

    Per image: ``cv2.findChessboardCorners`` (searched on a copy downscaled
    to at most 1280 px if the image is larger), then ``cv2.cornerSubPix`` at
    full size; images without the (whole) board are skipped and counted.
    Then ``cv2.calibrateCamera`` over all views found.

    Parameters
    ----------
    images : iterable of ndarray
        BGR (H, W, 3) or grey (H, W) uint8 images, all of the same size;
        consumed once (a generator from :func:`frames_from_video` or
        :func:`frames_from_images` keeps memory flat: only the corners are
        kept).
    board : (int, int)
        ``(cols, rows)``: **inner** corners per row and per column (a board
        of 10 x 7 squares has 9 x 6 inner corners).
    square_mm : float
        Side of one square, mm (sets the unit of the board poses only; the
        intrinsics do not depend on it).
    source : str
        Names the views in error messages (a file or folder).
    fix_k3 : bool
        Keep the sixth-order radial coefficient k3 at 0 (helps with few or
        poorly spread views of an ordinary lens).

    Returns
    -------
    CameraModel

    Raises
    ------
    InputError
        No image, images of different sizes, the board never found, or fewer
        than 3 views with the board.
    """
    cols, rows = _check_board(board)
    sq = float(check_number("square_mm", square_mm, gt=0, unit="mm"))
    objp = np.zeros((cols * rows, 3), np.float32)
    objp[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * sq
    obj_pts: list[np.ndarray] = []
    img_pts: list[np.ndarray] = []
    size: tuple[int, int] | None = None
    n_seen = 0
    for k, img in enumerate(images):
        grey = _to_grey(img, source, k)
        h, w = grey.shape
        if size is None:
            size = (w, h)
        elif (w, h) != size:
            raise InputError(f"{source}: image {k} is {w}x{h}, the first was {size[0]}x{size[1]};"
                             " all views must have the same size")
        n_seen += 1
        corners = _find_corners(grey, (cols, rows))
        if corners is not None:
            obj_pts.append(objp)
            img_pts.append(corners)
    if n_seen == 0:
        raise InputError(f"{source}: no image to calibrate from")
    n_found = len(img_pts)
    if n_found == 0:
        raise InputError(f"board {cols}x{rows} never found in {n_seen} frames of {source}"
                         " (board = inner corners per row x per column)")
    if n_found < 3:
        raise InputError(f"{source}: board {cols}x{rows} found in only {n_found} of {n_seen} frames;"
                         " need at least 3 views")
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, K, D, _, _ = cv2.calibrateCamera(obj_pts, img_pts, size, None, None, flags=flags)
    if not (np.isfinite(K).all() and np.isfinite(D).all()):
        raise InputError(f"{source}: calibration did not converge ({n_found} views)")
    return CameraModel(
        image_size=size,
        camera_matrix=nested_floats(K),
        dist_coeffs=tuple(float(v) for v in np.ravel(D)),
        rms_px=float(rms),
        n_views_used=n_found,
        n_views_skipped=n_seen - n_found,
        board=(cols, rows, sq),
        source=str(source),
    )


def frames_from_video(path: str | os.PathLike, *, every: int | None = None,
                      max_frames: int = _VIDEO_SAMPLES) -> Iterator[np.ndarray]:
    """Grey frames of a calibration video, sampled evenly, one at a time.

    Every frame is decoded (PyAV), but only the sampled ones are converted
    and yielded, so memory stays flat and the corner finder runs on a subset.

    Parameters
    ----------
    path : path-like
        The video.
    every : int, optional
        Yield frames 0, every, 2*every, ...  Default: at most ``max_frames``
        frames spread evenly over the video (first and last included).
    max_frames : int
        Number of frames sampled when ``every`` is not given.

    Yields
    ------
    ndarray, shape (H, W), uint8
        Grey frames.

    Raises
    ------
    InputError
        Missing or unreadable video.
    """
    import av

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    if every is not None:
        every = check_number("every", every, ge=1, integer=True)
    else:
        max_frames = check_number("max_frames", max_frames, ge=1, integer=True)
    try:
        container = av.open(str(path))
    except Exception as exc:  # av.error.*
        raise InputError(f"{path}: not a readable video ({getattr(exc, 'strerror', None) or type(exc).__name__})") from None
    with container:
        if not container.streams.video:
            raise InputError(f"{path}: no video stream in this file")
        stream = container.streams.video[0]
        if every is None:
            n = _count_frames(container, stream)
            container.seek(0)
            wanted = set(np.round(np.linspace(0, n - 1, min(n, max_frames))).astype(int).tolist()) if n else set()
        stream.thread_type = "AUTO"
        try:
            for i, frame in enumerate(container.decode(stream)):
                if (i % every == 0) if every is not None else (i in wanted):
                    yield frame.to_ndarray(format="gray")
        except av.error.FFmpegError as exc:
            raise InputError(f"{path}: decoding failed ({getattr(exc, 'strerror', None) or type(exc).__name__})") from None


def frames_from_images(paths: str | os.PathLike | Iterable[str | os.PathLike]) -> Iterator[np.ndarray]:
    """Grey images read one at a time.

    Parameters
    ----------
    paths : path-like or iterable of path-like
        Image files, or one folder (its ``.png .jpg .jpeg .tif .tiff .bmp``
        files in name order).

    Yields
    ------
    ndarray, shape (H, W), uint8

    Raises
    ------
    InputError
        A missing or unreadable image, or a folder without images.
    """
    if isinstance(paths, (str, os.PathLike)):
        folder = Path(paths)
        if not folder.is_dir():
            raise InputError(f"{folder}: not a folder of images")
        files = sorted(p for p in folder.iterdir() if p.suffix.lower() in _IMAGE_SUFFIXES)
        if not files:
            raise InputError(f"{folder}: no images ({', '.join(_IMAGE_SUFFIXES)}) in this folder")
    else:
        files = [Path(p) for p in paths]
    for p in files:
        if not p.is_file():
            raise InputError(f"{p}: no such file")
        img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        if img is None:
            raise InputError(f"{p}: not a readable image")
        yield img


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def _undistort(p: np.ndarray, K: np.ndarray, D: np.ndarray) -> np.ndarray:
    """cv2.undistortPoints with P=K and enough iterations for strong distortion."""
    src = p.reshape(-1, 1, 2).astype(np.float64)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    out = cv2.undistortPoints(src, K, D, None, None, K, crit)
    return out.reshape(-1, 2)


def _check_board(board) -> tuple[int, int]:
    try:
        cols, rows = board
    except (TypeError, ValueError):
        raise InputError(f"board: got {board!r}, expected (cols, rows) inner corners") from None
    if not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) and v >= 2 for v in (cols, rows)):
        raise InputError(f"board: got {board!r}, expected (cols, rows) inner corners, integers >= 2")
    if cols == rows:
        raise InputError(f"board: got {board!r}; use a board with different counts of inner corners"
                         " per row and column (its orientation is then unambiguous)")
    return int(cols), int(rows)


def _to_grey(img, source: str, k: int) -> np.ndarray:
    a = np.asarray(img)
    if a.dtype != np.uint8:
        raise InputError(f"{source}: image {k} has dtype {a.dtype}, expected uint8")
    if a.ndim == 3 and a.shape[2] == 3:
        return cv2.cvtColor(a, cv2.COLOR_BGR2GRAY)
    if a.ndim == 3 and a.shape[2] == 1:
        return a[..., 0]
    if a.ndim == 2:
        return a
    raise InputError(f"{source}: image {k} has shape {a.shape}, expected (H, W) or (H, W, 3)")


def _find_corners(grey: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """Sub-pixel inner corners (N, 1, 2) float32, or None when the board is not found."""
    h, w = grey.shape
    scale = min(1.0, _FINDER_MAX_SIDE / max(w, h))
    small = grey if scale == 1.0 else cv2.resize(grey, (round(w * scale), round(h * scale)),
                                                  interpolation=cv2.INTER_AREA)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    found, corners = cv2.findChessboardCorners(small, pattern, flags=flags)
    if not found or corners is None:
        return None
    corners = corners.astype(np.float32)
    if scale != 1.0:  # pixel centres at integers: x_full = (x_small + 0.5) / scale - 0.5
        corners = (corners + 0.5) / scale - 0.5
    # half window: a third of the corner spacing, within 2..11 px
    grid = corners.reshape(pattern[1], pattern[0], 2)
    spacing = min(np.linalg.norm(np.diff(grid, axis=1), axis=2).min(),
                  np.linalg.norm(np.diff(grid, axis=0), axis=2).min())
    win = int(max(2, min(11, spacing / 3)))
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-3)
    return cv2.cornerSubPix(grey, corners, (win, win), (-1, -1), crit)


def _count_frames(container, stream) -> int:
    """Frames in the stream: the declared count, else packets counted by demuxing."""
    if stream.frames:
        return int(stream.frames)
    n = 0
    for pkt in container.demux(stream):
        if pkt.size:
            n += 1
    return n
