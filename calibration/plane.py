"""Plane rectification: image px -> coordinates on the plane the object turns in.

The camera seldom looks square onto the plane of rotation.  Seen at a tilt, a
rigid rotation of the marker pattern by θ shows in the image as a rotation
bent by the foreshortening (by up to ±1.8° for a 20° tilt).  A
:class:`PlaneMap` is the homography from (undistorted) image px to
coordinates on that plane; angles measured between mapped points are true
rotation angles in the plane.

Two ways to build one:

* :func:`plane_from_points` -- four or more image points whose plane
  coordinates (mm) are known (corners of a plate, marks on the disc rim).
  Exact under full perspective.
* :func:`plane_from_ellipse` / :func:`plane_from_ellipse_params` -- the
  object's circular outline, seen as an ellipse.  The affine map that turns
  the ellipse back into a circle is exact for a weak-perspective (affine)
  view; with the image of the circle's centre (``centre_xy``, e.g. the centre
  dot) the map is the exact projective rectification.

**The plane frame keeps the image's handedness**: x to the right and **y
down** (as in the image), in mm (or px of the circle's radius, see
:attr:`PlaneMap.units`).  A rotation that is counter-clockwise on screen is
counter-clockwise in the plane frame too, so θ keeps its sign: angles are
computed, as everywhere in rotrack, with y flipped (``atan2(-dy, dx)``, see
``docs/conventions.md``).  File formats and measured accuracies:
``docs/camera-plane.md``.

This module is the bottom layer: it never imports :mod:`tracker` or
:mod:`analysis`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from rotrack.calibration.camera import CameraModel
from rotrack.calibration.jsonio import check_header, field_int, field_numbers, nested_floats, read_json, write_json
from rotrack.errors import InputError
from rotrack.validate import check_number

__all__ = [
    "POINT_COLUMNS",
    "read_plane_points",
    "PlaneMap",
    "plane_from_points",
    "plane_from_ellipse",
    "plane_from_ellipse_params",
    "rectified_angle_deg",
    "procrustes_angle_deg",
    "PLANE_FORMAT",
]

#: Value of the ``format`` field of a plane JSON file.
PLANE_FORMAT = "rotrack.plane"
_VERSION = 1
_METHODS = ("points", "ellipse")

#: A point set is collinear when its spread across its main direction is
#: below this fraction of the spread along it (sqrt of the eigenvalue ratio).
_COLLINEAR_RATIO = 0.01
#: The homography is degenerate (no 4 points in general position) when the
#: second-smallest singular value of the normalised DLT system is below this
#: fraction of the largest.
_DEGENERATE_SV = 1e-4
#: ... or when the normalised homography's smallest singular value is below
#: this fraction of its largest (3 of 4 points on a line give a singular map).
_SINGULAR_H = 1e-2
#: Outline points within max(_INLIER_PX, _INLIER_FRACTION x semi-major axis)
#: of the fitted ellipse are inliers; an outline is elliptical when at least
#: _MIN_INLIERS of its points (off the image border) are.
_INLIER_PX = 1.5
_INLIER_FRACTION = 0.01
_MIN_INLIERS = 0.6


@dataclass(frozen=True)
class PlaneMap:
    """Homography from (undistorted) image px to plane coordinates.

    Attributes
    ----------
    homography : 3x3 nested tuple of float
        ``H`` with ``[X, Y, 1] ~ H [x, y, 1]``: image px (after undistortion
        with :attr:`camera`, if any) -> plane coordinates.  Normalised to
        ``H[2][2] = 1``.  The plane frame has x right and **y down** (the
        image's handedness, so θ keeps its sign).
    method : {"points", "ellipse"}
        How it was built.
    units : {"mm", "px"}
        Unit of the plane coordinates: mm, or (ellipse method without
        ``radius_mm``) px such that the circle's radius equals the ellipse's
        semi-major axis in px.
    residual_rms, residual_max : float
        Fit residuals in plane units: for "points", the distance between the
        mapped image points and their given plane coordinates; for
        "ellipse", the radial distance of the mapped outline points from the
        circle (0 when built from known ellipse parameters).
    n_points : int
        Points the fit used (point pairs, or outline points).
    camera : CameraModel or None
        Lens model; when present, :meth:`apply` undistorts points first.
    ellipse : ((cx, cy), (w, h), angle_deg) or None
        Ellipse method: the outline in undistorted image px, in OpenCV's
        ``RotatedRect`` convention (centre, full axis lengths, angle of the
        first axis from +x in image coordinates, i.e. clockwise on screen).
    centre_xy : (x, y) or None
        Ellipse method: the image of the circle's centre used for the exact
        projective map (undistorted px), or None (affine map).
    source : str
        What the map was built from, for information.
    """

    homography: tuple[tuple[float, float, float], ...]
    method: str
    units: str = "mm"
    residual_rms: float = 0.0
    residual_max: float = 0.0
    n_points: int = 0
    camera: CameraModel | None = None
    ellipse: tuple[tuple[float, float], tuple[float, float], float] | None = None
    centre_xy: tuple[float, float] | None = None
    source: str = ""

    @property
    def H(self) -> np.ndarray:
        """The homography as a (3, 3) float64 array (a copy)."""
        return np.array(self.homography, dtype=float)

    @property
    def tilt_deg(self) -> float | None:
        """Ellipse method: tilt of the plane implied by the axis ratio, acos(minor/major), degrees."""
        if self.ellipse is None:
            return None
        w, h = self.ellipse[1]
        return math.degrees(math.acos(min(1.0, min(w, h) / max(w, h))))

    def apply(self, xy) -> np.ndarray:
        """Image px -> plane coordinates.

        Parameters
        ----------
        xy : array_like, shape (N, 2) (or (..., 2))
            Image positions in px of the real camera (undistorted first when
            :attr:`camera` is set).  Rows with a NaN pass through as NaN.

        Returns
        -------
        ndarray, same shape, float64
            Plane coordinates (x right, y down), :attr:`units`.
        """
        p = np.asarray(xy, dtype=float)
        if p.shape[-1:] != (2,):
            raise ValueError(f"xy: expected shape (N, 2), got {p.shape}")
        flat = p.reshape(-1, 2)
        out = np.full(flat.shape, np.nan)
        ok = np.isfinite(flat).all(axis=1)
        if ok.any():
            q = flat[ok]
            if self.camera is not None:
                q = self.camera.undistort_points(q)
            out[ok] = cv2.perspectiveTransform(q.reshape(-1, 1, 2), self.H).reshape(-1, 2)
        return out.reshape(p.shape)

    def to_image(self, xy) -> np.ndarray:
        """Plane coordinates -> image px of the real camera (inverse of :meth:`apply`)."""
        p = np.asarray(xy, dtype=float)
        if p.shape[-1:] != (2,):
            raise ValueError(f"xy: expected shape (N, 2), got {p.shape}")
        flat = p.reshape(-1, 2)
        out = np.full(flat.shape, np.nan)
        ok = np.isfinite(flat).all(axis=1)
        if ok.any():
            q = cv2.perspectiveTransform(flat[ok].reshape(-1, 1, 2), np.linalg.inv(self.H)).reshape(-1, 2)
            if self.camera is not None:
                q = self.camera.distort_points(q)
            out[ok] = q
        return out.reshape(p.shape)

    # ---------------------------------------------------------------- files

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of :meth:`to_json`."""
        ell = None
        if self.ellipse is not None:
            (cx, cy), (w, h), a = self.ellipse
            ell = {"center_px": [float(cx), float(cy)], "axes_px": [float(w), float(h)],
                   "angle_deg": float(a), "tilt_deg": self.tilt_deg}
        return {
            "format": PLANE_FORMAT,
            "version": _VERSION,
            "method": self.method,
            "units": self.units,
            "homography": [[float(v) for v in row] for row in self.homography],
            "residual_rms": float(self.residual_rms),
            "residual_max": float(self.residual_max),
            "n_points": int(self.n_points),
            "ellipse": ell,
            "centre_xy_px": None if self.centre_xy is None else [float(v) for v in self.centre_xy],
            "camera": None if self.camera is None else self.camera.to_dict(),
            "source": str(self.source),
        }

    def to_json(self, path: str | os.PathLike) -> None:
        """Write the map as a JSON file (atomically; see docs/camera-plane.md)."""
        write_json(self.to_dict(), path)

    @classmethod
    def from_dict(cls, d: Any, where: str) -> "PlaneMap":
        """Build a map from a parsed JSON object; ``where`` names it in errors."""
        check_header(d, fmt=PLANE_FORMAT, version=_VERSION, where=where)
        method = d.get("method")
        if method not in _METHODS:
            raise InputError(f"{where}: field 'method' is {method!r}, expected 'points' or 'ellipse'")
        units = d.get("units", "mm")
        if units not in ("mm", "px"):
            raise InputError(f"{where}: field 'units' is {units!r}, expected 'mm' or 'px'")
        H = field_numbers(d, "homography", where, shape=(3, 3))
        if abs(np.linalg.det(H)) < 1e-300 or H[2, 2] == 0:
            raise InputError(f"{where}: field 'homography': singular matrix")
        H = H / H[2, 2]
        rms = float(field_numbers(d, "residual_rms", where, shape=())) if "residual_rms" in d else 0.0
        mx = float(field_numbers(d, "residual_max", where, shape=())) if "residual_max" in d else 0.0
        n = field_int(d, "n_points", where) if "n_points" in d else 0
        ell = None
        e = d.get("ellipse")
        if e is not None:
            if not isinstance(e, dict):
                raise InputError(f"{where}: field 'ellipse': expected an object or null")
            c = field_numbers(e, "center_px", where, shape=(2,), prefix="ellipse.")
            ax = field_numbers(e, "axes_px", where, shape=(2,), prefix="ellipse.")
            ang = float(field_numbers(e, "angle_deg", where, shape=(), prefix="ellipse."))
            if not (ax > 0).all():
                raise InputError(f"{where}: field 'ellipse.axes_px': expected two positive lengths")
            ell = ((float(c[0]), float(c[1])), (float(ax[0]), float(ax[1])), ang)
        centre = None
        if d.get("centre_xy_px") is not None:
            c = field_numbers(d, "centre_xy_px", where, shape=(2,))
            centre = (float(c[0]), float(c[1]))
        cam = None
        if d.get("camera") is not None:
            cam = CameraModel.from_dict(d["camera"], f"{where}: field 'camera'")
        return cls(homography=nested_floats(H), method=method, units=units, residual_rms=rms,
                   residual_max=mx, n_points=n, camera=cam, ellipse=ell, centre_xy=centre,
                   source=str(d.get("source", "")))

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> "PlaneMap":
        """Read a file written by :meth:`to_json`.

        Raises
        ------
        InputError
            Missing or unreadable file, invalid JSON, a missing or malformed
            field (one line naming the file and the field).
        """
        return cls.from_dict(read_json(path), str(path))


# --------------------------------------------------------------------------
# from known points
# --------------------------------------------------------------------------

def plane_from_points(image_xy, plane_mm, *, camera: CameraModel | None = None,
                      source: str = "plane points") -> PlaneMap:
    """Homography from N >= 4 image points with known plane coordinates.

    Parameters
    ----------
    image_xy : array_like, shape (N, 2)
        Image positions, px of the real camera (undistorted with ``camera``
        first, if given).
    plane_mm : array_like, shape (N, 2)
        The same points on the plane, mm, **x right and y down** as seen by
        the camera (the image's handedness; a mirrored set is refused).
    camera : CameraModel, optional
        Lens model, embedded in the map.
    source : str
        Names the points in error messages.

    Returns
    -------
    PlaneMap
        ``method="points"``, ``units="mm"``, residuals in mm.

    Raises
    ------
    InputError
        Fewer than 4 points, different counts, non-finite values, collinear
        points (in the image or on the plane), no 4 points in general
        position, or a mirrored point set.
    """
    img = _points(image_xy, "image_xy", source)
    pln = _points(plane_mm, "plane_mm", source)
    if img.shape[0] != pln.shape[0]:
        raise InputError(f"{source}: image_xy has {img.shape[0]} points but plane_mm has {pln.shape[0]}")
    n = img.shape[0]
    if n < 4:
        raise InputError(f"{source}: needs at least 4 points, got {n}")
    for name, p in (("image_xy", img), ("plane_mm", pln)):
        if _collinear(p):
            raise InputError(f"{source}: the {name} points are collinear (or coincide);"
                             " a plane needs 4 points not on one line")
    if camera is not None:
        img = camera.undistort_points(img)
    if _degenerate(img, pln):
        raise InputError(f"{source}: no 4 of the {n} points are in general position"
                         " (3 of every 4 on one line); add points off the line")
    H, _ = cv2.findHomography(img.reshape(-1, 1, 2), pln.reshape(-1, 1, 2), 0)
    if H is None or not np.isfinite(H).all() or H[2, 2] == 0:
        raise InputError(f"{source}: no homography fits these {n} points")
    H = H / H[2, 2]
    if _orientation(H, img.mean(axis=0)) < 0:
        raise InputError(f"{source}: plane_mm is mirrored relative to the image;"
                         " plane y must point down like the image's (see docs/camera-plane.md)")
    res = np.linalg.norm(_transform(H, img) - pln, axis=1)
    return PlaneMap(homography=nested_floats(H), method="points", units="mm",
                    residual_rms=float(np.sqrt(np.mean(res ** 2))), residual_max=float(res.max()),
                    n_points=n, camera=camera, source=str(source))


# --------------------------------------------------------------------------
# from the circular outline
# --------------------------------------------------------------------------

def plane_from_ellipse_params(center, axes, angle_deg: float, *, radius_mm: float | None = None,
                              centre_xy=None, camera: CameraModel | None = None,
                              source: str = "ellipse") -> PlaneMap:
    """Rectifying map of a known ellipse, the image of a circle on the plane.

    Parameters
    ----------
    center : (float, float)
        Ellipse centre, px.
    axes : (float, float)
        Full axis lengths (w, h), px -- OpenCV's ``RotatedRect`` size, as
        returned by ``cv2.fitEllipse``.
    angle_deg : float
        Angle of the ``w`` axis from +x in image coordinates (y down, so
        clockwise on screen), degrees -- OpenCV's convention.
    radius_mm : float, optional
        The circle's radius, mm: plane units are mm.  Default: plane units
        are px of the ellipse's semi-major axis (``units="px"``).
    centre_xy : (float, float), optional
        Image of the circle's centre (e.g. the centre dot), px.  Given, the
        map is the exact projective rectification: the polar line of this
        point with respect to the ellipse is the plane's vanishing line.
        Without it the map is affine (exact for a weak-perspective view).
        Must lie inside the ellipse, within a quarter of the semi-minor axis
        of its centre.
    camera : CameraModel, optional
        Lens model, embedded in the map.  All positions above are then in
        **undistorted** px.
    source : str
        Names the ellipse in error messages.

    Returns
    -------
    PlaneMap
        ``method="ellipse"``, origin at the circle's centre, residuals 0.
    """
    try:
        (cx, cy), (w, h) = (float(v) for v in center), (float(v) for v in axes)
        ang = float(angle_deg)
    except (TypeError, ValueError):
        raise InputError(f"{source}: expected center (x, y), axes (w, h), angle_deg numbers") from None
    if not all(math.isfinite(v) for v in (cx, cy, w, h, ang)) or w <= 0 or h <= 0:
        raise InputError(f"{source}: ellipse needs a finite centre, positive axes and a finite angle")
    ell = ((cx, cy), (w, h), ang)
    c = None if centre_xy is None else _centre(centre_xy, source)
    H = _ellipse_homography(ell, c, radius_mm, source)
    return PlaneMap(homography=nested_floats(H), method="ellipse", units="px" if radius_mm is None else "mm",
                    camera=camera, ellipse=ell, centre_xy=None if c is None else (c[0], c[1]),
                    source=str(source))


def plane_from_ellipse(image: np.ndarray, *, near_xy=None, radius_mm: float | None = None,
                       centre_xy=None, camera: CameraModel | None = None,
                       source: str = "image") -> PlaneMap:
    """Rectifying map from the object's circular outline in an image.

    The disc is light on a darker background: the grey image (lightly
    smoothed) is thresholded with Otsu's method, the outer contours of the
    light regions are found (``cv2.findContours``) and an ellipse is fitted
    to each (``cv2.fitEllipse``, refitted twice without the points more than
    max(1.5 px, 1 % of the semi-major axis) from it, so a finger across the
    rim does not bend it; points on the image border are left out).  The largest region whose outline is elliptical (at
    least 60 % of its points within that distance and the contour area within
    10 % of the ellipse's) is taken -- among those containing ``near_xy`` when
    given.  Then as :func:`plane_from_ellipse_params`.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3) BGR or (H, W) grey, uint8
    near_xy : (float, float), optional
        A point inside the object (e.g. the centre dot), image px.
    radius_mm : float, optional
        The disc's radius, mm (else plane units are px of the semi-major axis).
    centre_xy : (float, float), optional
        Image of the disc's centre (real camera px): exact projective map.
        See :func:`plane_from_ellipse_params`.
    camera : CameraModel, optional
        Lens model: the outline is undistorted before fitting and the model
        is embedded in the map.
    source : str
        Names the image in error messages.

    Returns
    -------
    PlaneMap
        ``method="ellipse"``; residuals: radial distance of the outline's
        inlier points from the circle, plane units.

    Raises
    ------
    InputError
        No light elliptical outline found (one line naming ``source``).
    """
    grey = _grey(image, source)
    blur = cv2.GaussianBlur(grey, (5, 5), 1.0)
    thr, mask = cv2.threshold(blur, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    min_area = max(200.0, 1e-4 * grey.size)
    near = None if near_xy is None else _centre(near_xy, source, "near_xy")
    best = None
    for cnt in sorted(contours, key=cv2.contourArea, reverse=True):
        area = cv2.contourArea(cnt)
        if area < min_area:
            break
        if len(cnt) < 20:
            continue
        if near is not None and cv2.pointPolygonTest(cnt, (float(near[0]), float(near[1])), False) < 0:
            continue
        pts = cnt.reshape(-1, 2).astype(float)
        # points on the image border are the frame's edge, not the object's
        pts = pts[(pts[:, 0] > 0) & (pts[:, 1] > 0) & (pts[:, 0] < grey.shape[1] - 1)
                  & (pts[:, 1] < grey.shape[0] - 1)]
        if len(pts) < 20:
            continue
        if camera is not None:
            pts = camera.undistort_points(pts)
        fit = _robust_ellipse(pts)
        if fit is None:
            continue
        ell, inl = fit
        (_, _), (w, h), _ = ell
        if inl.mean() < _MIN_INLIERS or not 0.9 < area / (math.pi * w * h / 4) < 1.1:
            continue
        best = (ell, pts[inl])
        break
    if best is None:
        where = " containing near_xy" if near is not None else ""
        raise InputError(f"{source}: no light elliptical outline found{where}"
                         f" (Otsu threshold {thr:.0f} of 255, {len(contours)} light regions)")
    ell, pts = best
    c = None
    if centre_xy is not None:
        c = _centre(centre_xy, source)
        if camera is not None:
            c = camera.undistort_points(c[None])[0]
    H = _ellipse_homography(ell, c, radius_mm, source)
    q = _transform(H, pts)
    scale = float(radius_mm) if radius_mm is not None else max(ell[1]) / 2
    res = np.abs(np.linalg.norm(q, axis=1) - scale)
    return PlaneMap(homography=nested_floats(H), method="ellipse", units="px" if radius_mm is None else "mm",
                    residual_rms=float(np.sqrt(np.mean(res ** 2))), residual_max=float(res.max()),
                    n_points=int(len(pts)), camera=camera,
                    ellipse=tuple((tuple(float(v) for v in ell[0]), tuple(float(v) for v in ell[1]),
                                   float(ell[2]))),
                    centre_xy=None if c is None else (float(c[0]), float(c[1])), source=str(source))


# --------------------------------------------------------------------------
# angles
# --------------------------------------------------------------------------

def procrustes_angle_deg(ref_xy, cur_xy) -> float | np.ndarray:
    """Rotation of the best rigid fit ref -> cur, degrees, counter-clockwise on screen positive.

    Closed-form 2-D Procrustes: both sets centred on their centroids, then
    ``atan2(Σ ref × cur, Σ ref · cur)`` computed with y flipped (y down in
    image and plane coordinates, see ``docs/conventions.md``).  Rows where
    either set has a NaN are left out (per frame).

    Parameters
    ----------
    ref_xy : array_like, shape (N, 2)
    cur_xy : array_like, shape (N, 2) or (T, N, 2)

    Returns
    -------
    float, or ndarray (T,)
        In (-180, 180]; NaN when fewer than 2 points are valid or the points
        coincide.
    """
    ref = np.asarray(ref_xy, dtype=float)
    cur = np.asarray(cur_xy, dtype=float)
    if ref.ndim != 2 or ref.shape[1] != 2:
        raise ValueError(f"ref_xy: expected shape (N, 2), got {ref.shape}")
    single = cur.ndim == 2
    cur3 = cur[None] if single else cur
    if cur3.ndim != 3 or cur3.shape[1:] != ref.shape:
        raise ValueError(f"cur_xy: expected shape {ref.shape} or (T, {ref.shape[0]}, 2), got {cur.shape}")
    ok = np.isfinite(cur3).all(axis=2) & np.isfinite(ref).all(axis=1)[None]   # (T, N)
    w = ok.astype(float)
    cnt = w.sum(axis=1)
    r = np.where(ok[..., None], np.broadcast_to(ref, cur3.shape), 0.0)
    c = np.where(ok[..., None], cur3, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = r - (r.sum(axis=1) / cnt[:, None])[:, None, :]
        c = c - (c.sum(axis=1) / cnt[:, None])[:, None, :]
    r = r * w[..., None]
    c = c * w[..., None]
    rx, ry = r[..., 0], -r[..., 1]         # y up
    qx, qy = c[..., 0], -c[..., 1]
    cross = (rx * qy - ry * qx).sum(axis=1)
    dot = (rx * qx + ry * qy).sum(axis=1)
    ang = np.degrees(np.arctan2(cross, dot))
    bad = (cnt < 2) | ((cross == 0) & (dot == 0)) | ~np.isfinite(ang)
    ang = np.where(bad, np.nan, ang)
    ang = np.where(ang == -180.0, 180.0, ang)
    return float(ang[0]) if single else ang


def rectified_angle_deg(ref_xy, cur_xy, plane: PlaneMap | None) -> float | np.ndarray:
    """Rotation angle ref -> cur measured in the plane, degrees, CCW on screen positive.

    Maps both point sets with ``plane`` (None: raw image px, no
    rectification) and returns :func:`procrustes_angle_deg` of the mapped
    points.  The plane frame has y down like the image, so the sign is that
    of θ (``docs/conventions.md``).

    Parameters
    ----------
    ref_xy : array_like, shape (N, 2)
        Marker positions in the reference frame, image px.
    cur_xy : array_like, shape (N, 2) or (T, N, 2)
        The same markers in the current frame(s), image px (NaN = missing).
    plane : PlaneMap or None

    Returns
    -------
    float, or ndarray (T,)
        In (-180, 180].
    """
    ref = np.asarray(ref_xy, dtype=float)
    cur = np.asarray(cur_xy, dtype=float)
    if plane is not None:
        ref = plane.apply(ref)
        cur = plane.apply(cur)
    return procrustes_angle_deg(ref, cur)


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

def _points(v, name: str, source: str) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{source}: {name} must be numbers, shape (N, 2)") from None
    if a.ndim != 2 or a.shape[1] != 2:
        raise InputError(f"{source}: {name} must have shape (N, 2), got {a.shape}")
    if not np.isfinite(a).all():
        raise InputError(f"{source}: {name} has non-finite values")
    return a


def _centre(v, source: str, name: str = "centre_xy") -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float).reshape(2)
    except (TypeError, ValueError):
        raise InputError(f"{source}: {name} must be (x, y) px") from None
    if not np.isfinite(a).all():
        raise InputError(f"{source}: {name} must be finite (x, y) px")
    return a


def _grey(image, source: str) -> np.ndarray:
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise InputError(f"{source}: image has dtype {a.dtype}, expected uint8")
    if a.ndim == 3 and a.shape[2] == 3:
        return cv2.cvtColor(a, cv2.COLOR_BGR2GRAY)
    if a.ndim == 2:
        return a
    raise InputError(f"{source}: image has shape {a.shape}, expected (H, W, 3) BGR or (H, W) grey")


def _collinear(p: np.ndarray) -> bool:
    d = p - p.mean(axis=0)
    ev = np.linalg.eigvalsh(d.T @ d)          # ascending
    return ev[1] <= 0 or math.sqrt(max(ev[0], 0.0) / ev[1]) < _COLLINEAR_RATIO


def _normaliser(p: np.ndarray) -> np.ndarray:
    c = p.mean(axis=0)
    s = math.sqrt(2) / max(np.sqrt(((p - c) ** 2).sum(axis=1)).mean(), 1e-300)
    return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])


def _degenerate(src: np.ndarray, dst: np.ndarray) -> bool:
    """True when the points do not fix a non-singular homography.

    Normalised DLT (Hartley): degenerate when its system has a null space of
    dimension > 1, or when its solution is (nearly) singular -- which is what
    4 points with 3 on one line give.
    """
    ts, td = _normaliser(src), _normaliser(dst)
    a = _transform(ts, src)
    b = _transform(td, dst)
    n = len(a)
    A = np.zeros((2 * n, 9))
    xy1 = np.stack([a[:, 0], a[:, 1], np.ones(n)], 1)
    A[0::2, 0:3] = xy1
    A[0::2, 6:9] = -b[:, :1] * xy1
    A[1::2, 3:6] = xy1
    A[1::2, 6:9] = -b[:, 1:2] * xy1
    _, sv, vt = np.linalg.svd(A, full_matrices=True)
    sv = np.concatenate([sv, np.zeros(9 - len(sv))]) if len(sv) < 9 else sv
    if sv[-2] < _DEGENERATE_SV * sv[0]:
        return True
    hs = np.linalg.svd(vt[-1].reshape(3, 3), compute_uv=False)
    return hs[-1] < _SINGULAR_H * hs[0]


def _transform(H: np.ndarray, p: np.ndarray) -> np.ndarray:
    q = np.concatenate([p, np.ones((len(p), 1))], axis=1) @ H.T
    return q[:, :2] / q[:, 2:3]


def _orientation(H: np.ndarray, at: np.ndarray) -> float:
    """Sign of the Jacobian determinant of the homography at ``at``."""
    x, y = at
    w = H[2, 0] * x + H[2, 1] * y + H[2, 2]
    # det J = det(H) / w^3 for a 2-D homography
    return float(np.sign(np.linalg.det(H) / w ** 3))


def _conic(ell) -> np.ndarray:
    """3x3 conic matrix C (x^T C x = 0 on the ellipse) from a RotatedRect ((cx, cy), (w, h), angle)."""
    (cx, cy), (w, h), ang = ell
    t = math.radians(ang)
    R = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
    M = R @ np.diag([4.0 / w ** 2, 4.0 / h ** 2]) @ R.T
    c = np.array([cx, cy])
    C = np.empty((3, 3))
    C[:2, :2] = M
    C[:2, 2] = C[2, :2] = -M @ c
    C[2, 2] = c @ M @ c - 1.0
    return C


def _ellipse_homography(ell, centre: np.ndarray | None, radius_mm, source: str) -> np.ndarray:
    """Homography mapping the ellipse onto a circle centred at the origin.

    Without ``centre``: translate the ellipse centre to the origin, then the
    symmetric stretch ``(M / -f)^(1/2)`` that makes the ellipse a unit circle
    (a pure stretch along the minor axis: no rotation, no reflection).  With
    ``centre`` (the image of the circle's centre): translate it to the origin
    and first send its polar line (the plane's vanishing line) to infinity,
    which makes the map the exact projective rectification.  Scaled to
    ``radius_mm``, or to the semi-major axis in px.
    """
    if radius_mm is not None:
        check_number("radius_mm", radius_mm, gt=0, unit="mm")
    C = _conic(ell)
    (cx, cy), (w, h), _ = ell
    a, b = max(w, h) / 2, min(w, h) / 2
    o = np.array([cx, cy]) if centre is None else np.asarray(centre, float)
    if centre is not None:
        d = o - np.array([cx, cy])
        inside = np.array([*o, 1.0]) @ C @ np.array([*o, 1.0]) < 0
        if not inside or np.hypot(*d) > 0.25 * b:
            raise InputError(f"{source}: centre_xy ({o[0]:.1f}, {o[1]:.1f}) is {np.hypot(*d):.1f} px from the"
                             f" ellipse centre ({cx:.1f}, {cy:.1f}): not the image of the circle's centre")
    T = np.array([[1.0, 0, -o[0]], [0, 1.0, -o[1]], [0, 0, 1.0]])
    Ti = np.linalg.inv(T)
    Ct = Ti.T @ C @ Ti
    Hp = np.eye(3)
    if centre is not None:
        l = Ct[:, 2] / Ct[2, 2]           # polar line of the origin, scaled to l3 = 1
        Hp[2, :2] = l[:2]
    Hpi = np.linalg.inv(Hp)
    C2 = Hpi.T @ Ct @ Hpi
    M, f = C2[:2, :2], C2[2, 2]
    if f > 0:
        M, f = -M, -f
    ev, V = np.linalg.eigh(M / -f)
    if not (ev > 0).all():
        raise InputError(f"{source}: not an ellipse")
    A = V @ np.diag(np.sqrt(ev)) @ V.T     # unit circle
    scale = float(radius_mm) if radius_mm is not None else a
    S = np.eye(3)
    S[:2, :2] = scale * A
    H = S @ Hp @ T
    return H / H[2, 2]


def _robust_ellipse(pts: np.ndarray):
    """Ellipse fit with two outlier-rejecting refits: (RotatedRect, inlier mask) or None.

    Inliers are the points within max(1.5 px, 1 % of the semi-major axis) of
    the previous fit.
    """
    inl = np.ones(len(pts), bool)
    ell = None
    for _ in range(3):
        if inl.sum() < 20:
            return None
        e = cv2.fitEllipse(pts[inl].astype(np.float32).reshape(-1, 1, 2))
        (cx, cy), (w, h), ang = e
        if not (np.isfinite([cx, cy, w, h, ang]).all() and w > 0 and h > 0):
            return None
        ell = ((float(cx), float(cy)), (float(w), float(h)), float(ang))
        inl = _ellipse_distance(ell, pts) < max(_INLIER_PX, _INLIER_FRACTION * max(w, h) / 2)
    return ell, inl


def _ellipse_distance(ell, pts: np.ndarray) -> np.ndarray:
    """Approximate distance of points from the ellipse, px (radial, in the ellipse's frame)."""
    (cx, cy), (w, h), ang = ell
    t = math.radians(ang)
    d = pts - [cx, cy]
    u = d[:, 0] * math.cos(t) + d[:, 1] * math.sin(t)
    v = -d[:, 0] * math.sin(t) + d[:, 1] * math.cos(t)
    a, b = w / 2, h / 2
    rho = np.hypot(u / a, v / b)               # 1 on the ellipse
    r = np.hypot(u, v)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.abs(r - np.where(rho > 0, r / rho, 0.0))


def load_point_map(camera=None, plane=None):
    """Image px → object plane from optional ``camera.json`` / ``plane.json`` paths.

    Returns a function mapping (N, 2) image px to the plane (or to ideal,
    undistorted px with a camera alone), or None when neither is given.  A
    plane map without an embedded camera is combined with ``camera`` (lens
    undistortion first).  For :class:`tracker.track.TrackParams.point_map`.
    """
    cam = CameraModel.from_json(camera) if camera else None
    pl = PlaneMap.from_json(plane) if plane else None
    if pl is not None and cam is not None and pl.camera is None:
        return lambda xy: pl.apply(cam.undistort_points(xy))
    if pl is not None:
        return pl.apply
    if cam is not None:
        return cam.undistort_points
    return None


#: Columns of a known-points CSV (``rotrack calibrate plane --points``, docs/camera-plane.md).
POINT_COLUMNS = ("image_x_px", "image_y_px", "plane_x_mm", "plane_y_mm")


def read_plane_points(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Known points from a CSV with :data:`POINT_COLUMNS`: (image px (N, 2), plane mm (N, 2)).

    Raises
    ------
    InputError
        One line naming the file and the line or column (via
        :func:`calibration.logs.read_columns`).
    """
    from rotrack.calibration.logs import read_columns

    df = read_columns(path, list(POINT_COLUMNS))
    vals = df[list(POINT_COLUMNS)].to_numpy(np.float64)
    return vals[:, :2], vals[:, 2:]
