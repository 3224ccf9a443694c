"""Lens intrinsics and distortion: checkerboard or ChArUco image sets, or given by hand; undistortion.

* :func:`detect_checkerboard` -- ``cv2.findChessboardCornersSB`` (the
  sector-based detector) refined by ``cv2.cornerSubPix``;
  :func:`detect_charuco` -- ``cv2.aruco.CharucoDetector.detectBoard`` (OpenCV 5
  API).
* :func:`calibrate_lens` -- ``cv2.calibrateCamera`` on the detected views,
  RMS and per-view RMS reprojection error, and automatic rejection of bad
  views (per-view RMS above ``max(reject_factor x median, min_reject_px)``,
  refit until none is rejected).
* :func:`calibrate_lens_from_images` -- detection plus calibration for a list
  of image files or arrays; a board never found raises :class:`CalibrationError`.
* :func:`intrinsics_from_lens` -- ``f_px = f_mm x width_px / sensor_width_mm``
  (e.g. a 120 mm objective on 35 mm film).
* :func:`make_undistorter` -- cached ``cv2.initUndistortRectifyMap`` maps for
  whole frames (:class:`Undistorter`), to the ideal pinhole camera with the
  same ``K``; points are undistorted by :func:`calib.undistort_points`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .calibrate_points import CalibrationError
from .camera import Camera

__all__ = [
    "LensCalibration",
    "Undistorter",
    "detect_checkerboard",
    "detect_charuco",
    "checkerboard_object_points",
    "calibrate_lens",
    "calibrate_lens_from_images",
    "intrinsics_from_lens",
    "make_undistorter",
]

_DIST_MODELS = {
    "k1": cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
    "k1k2": cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
    "k1k2p": cv2.CALIB_FIX_K3,
    "k1k2pk3": 0,
}


@dataclass(frozen=True)
class LensCalibration:
    """Intrinsics and distortion from a board image set.

    Parameters
    ----------
    camera : Camera
        ``K`` and ``dist`` (pose at the origin).
    rms_px : float, px
        RMS reprojection error over the views used.
    view_rms_px : (V,) float, px
        Per-view RMS error (views given, rejected ones included; NaN where the
        board was not found).
    used : (V,) bool
        Views used in the final fit.
    """

    camera: Camera
    rms_px: float
    view_rms_px: np.ndarray
    used: np.ndarray


def checkerboard_object_points(inner_corners, square_m: float) -> np.ndarray:
    """Board corners ``(cols * rows, 3)`` m in OpenCV's order (x fastest), z = 0, first corner at the origin."""
    cols, rows = int(inner_corners[0]), int(inner_corners[1])
    if cols < 2 or rows < 2 or not square_m > 0:
        raise CalibrationError(f"inner_corners, square_m: expected (cols, rows) >= 2 and a positive square, "
                               f"got {inner_corners!r}, {square_m!r}")
    g = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2).astype(float)
    return np.c_[g * square_m, np.zeros(len(g))]


def _grey(image) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.dtype != np.uint8:
        img = cv2.normalize(img.astype(np.float32), None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    return img


def detect_checkerboard(image, inner_corners) -> np.ndarray | None:
    """Inner corners of a checkerboard, ``(cols * rows, 2)`` px in OpenCV's order, or None if not found.

    ``cv2.findChessboardCornersSB`` finds the board; ``cv2.cornerSubPix`` then
    refines every corner in a window of about 0.3 times the corner spacing
    (half-size 2 to 10 px), which on the synthetic boards is less biased than
    the detector's own accuracy mode (``benchmarks/results/calibration.md``).
    """
    grey = _grey(image)
    size = tuple(int(v) for v in inner_corners)
    ok, corners = cv2.findChessboardCornersSB(grey, size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
    if not ok:
        return None
    c = corners.reshape(size[1], size[0], 2).astype(float)
    spacing = min(np.linalg.norm(np.diff(c, axis=0), axis=-1).min(), np.linalg.norm(np.diff(c, axis=1), axis=-1).min())
    win = int(np.clip(0.3 * spacing, 2, 10))
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    refined = cv2.cornerSubPix(grey, corners.astype(np.float32), (win, win), (-1, -1), crit)
    return refined.reshape(-1, 2).astype(float)


def detect_charuco(image, board) -> tuple[np.ndarray, np.ndarray] | None:
    """ChArUco corners of ``board`` (a ``cv2.aruco.CharucoBoard``): ``(ids (N,), corners (N, 2) px)`` or None."""
    detector = cv2.aruco.CharucoDetector(board)
    corners, ids, _, _ = detector.detectBoard(_grey(image))
    if ids is None or len(ids) < 6:
        return None
    return ids.ravel().astype(int), corners.reshape(-1, 2).astype(float)


def calibrate_lens(
    views_px,
    object_points_m,
    *,
    image_size,
    name: str = "lens",
    model: str = "k1k2",
    reject_factor: float = 3.0,
    min_reject_px: float = 0.5,
    min_views: int = 3,
) -> LensCalibration:
    """Intrinsics and distortion from board corners seen in several views.

    Parameters
    ----------
    views_px : sequence of (N_v, 2) float or None, px
        Detected corners per view (None: board not found in that view).
    object_points_m : (N, 3) float or sequence of (N_v, 3) float, m
        Board corners (one array for all views, or one per view).
    image_size : (int, int), px
    name : str
    model : {"k1", "k1k2", "k1k2p", "k1k2pk3"}
        Distortion coefficients estimated (the rest fixed at zero).
    reject_factor, min_reject_px : float
        A view whose RMS exceeds ``max(reject_factor * median, min_reject_px)``
        is dropped and the fit repeated.
    min_views : int

    Returns
    -------
    LensCalibration

    Raises
    ------
    CalibrationError
        Fewer than ``min_views`` views with the board, or a failed fit.
    """
    if model not in _DIST_MODELS:
        raise CalibrationError(f"model: expected one of {', '.join(_DIST_MODELS)}, got {model!r}")
    views = list(views_px)
    per_view_obj = isinstance(object_points_m, (list, tuple))
    found = [i for i, v in enumerate(views) if v is not None and len(v) >= 6]
    if len(found) < min_views:
        raise CalibrationError(
            f"the calibration board was found in {len(found)} of {len(views)} views; expected at least {min_views} "
            "(check the pattern size, lighting and focus, or add views)"
        )
    w, h = (int(image_size[0]), int(image_size[1]))
    used = np.zeros(len(views), bool)
    used[found] = True
    flags = _DIST_MODELS[model]
    while True:
        idx = np.nonzero(used)[0]
        obj = [np.asarray(object_points_m[i] if per_view_obj else object_points_m, np.float32) for i in idx]
        img = [np.asarray(views[i], np.float32).reshape(-1, 1, 2) for i in idx]
        try:
            rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(obj, img, (w, h), None, None, flags=flags)
        except cv2.error as exc:
            raise CalibrationError(f"cv2.calibrateCamera failed ({exc}); check the detections") from None
        view_rms = np.full(len(views), np.nan)
        for j, i in enumerate(found):
            o = np.asarray(object_points_m[i] if per_view_obj else object_points_m, np.float64)
            if used[i]:
                k = list(idx).index(i)
                r, t = rvecs[k], tvecs[k]
            else:
                ok, r, t = cv2.solvePnP(o, np.asarray(views[i], np.float64), K, dist)
            proj, _ = cv2.projectPoints(o, r, t, K, dist)
            view_rms[i] = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - views[i]) ** 2, axis=1))))
        med = float(np.median(view_rms[used]))
        bad = used & (view_rms > max(reject_factor * med, min_reject_px))
        if not bad.any() or used.sum() - bad.sum() < min_views:
            break
        used &= ~bad
    d = dist.ravel()
    n = 5 if len(d) >= 5 else len(d)
    cam = Camera(name, (w, h), float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), tuple(d[:n]))
    return LensCalibration(cam, float(rms), view_rms, used)


def calibrate_lens_from_images(images, *, inner_corners, square_m: float, name: str = "lens", model: str = "k1k2",
                               **options) -> LensCalibration:
    """Detect a checkerboard in each image (paths or arrays) and calibrate the lens.

    Raises
    ------
    CalibrationError
        If no image can be read, the images differ in size, or the board is
        found in too few of them.
    """
    arrays, size = [], None
    for item in images:
        if isinstance(item, (str, Path)):
            img = cv2.imread(str(item), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise CalibrationError(f"{item}: not an image OpenCV can read")
        else:
            img = _grey(item)
        s = (img.shape[1], img.shape[0])
        if size is not None and s != size:
            raise CalibrationError(f"checkerboard images differ in size: {size} and {s}")
        size = s
        arrays.append(img)
    if not arrays:
        raise CalibrationError("no checkerboard images given")
    views = [detect_checkerboard(a, inner_corners) for a in arrays]
    if all(v is None for v in views):
        raise CalibrationError(
            f"the {inner_corners[0]}x{inner_corners[1]} checkerboard was never found in {len(arrays)} images "
            "(inner_corners counts inner corners, e.g. (9, 6) for a 10x7-square board)"
        )
    obj = checkerboard_object_points(inner_corners, square_m)
    return calibrate_lens(views, obj, image_size=size, name=name, model=model, **options)


def intrinsics_from_lens(name: str, *, focal_mm: float, sensor_mm, image_size, dist=()) -> Camera:
    """A camera whose focal length comes from the lens and the film or sensor size.

    Parameters
    ----------
    name : str
    focal_mm : float, mm
        Focal length of the objective (e.g. 120).
    sensor_mm : (float, float), mm
        Width and height of the film frame or sensor area the image covers
        (e.g. 36 x 24 for 35 mm film, scanned edge to edge).
    image_size : (int, int), px
    dist : sequence of float

    Returns
    -------
    Camera
        ``fx = f_mm * w_px / sensor_w_mm``, ``fy = f_mm * h_px / sensor_h_mm``,
        principal point at the image centre, pose at the origin.

    Raises
    ------
    CalibrationError
        A zero or negative focal length or sensor size.

    Examples
    --------
    >>> cam = intrinsics_from_lens("A", focal_mm=120, sensor_mm=(36, 24), image_size=(3600, 2400))
    >>> cam.fx_px, cam.fy_px
    (12000.0, 12000.0)
    """
    f = float(focal_mm)
    sw, sh = (float(v) for v in sensor_mm)
    if not (math.isfinite(f) and f > 0):
        raise CalibrationError(f"focal_mm: expected a positive focal length in mm, got {focal_mm!r}")
    if not (sw > 0 and sh > 0 and math.isfinite(sw) and math.isfinite(sh)):
        raise CalibrationError(f"sensor_mm: expected a positive width and height in mm, got {sensor_mm!r}")
    w, h = int(image_size[0]), int(image_size[1])
    return Camera(name, (w, h), f * w / sw, f * h / sh, (w - 1) / 2.0, (h - 1) / 2.0, tuple(dist))


@dataclass(frozen=True)
class Undistorter:
    """Cached remap tables that undistort whole frames of one camera (``cv2.remap``)."""

    camera: Camera
    map1: np.ndarray
    map2: np.ndarray

    def __call__(self, image, *, interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
        """The frame as the ideal pinhole camera with the same ``K`` would see it (same size)."""
        img = np.asarray(image)
        w, h = self.camera.image_size
        if img.shape[:2] != (h, w):
            raise ValueError(f"image: expected a {w}x{h} frame of camera {self.camera.name!r}, got shape {img.shape}")
        return cv2.remap(img, self.map1, self.map2, interpolation, borderMode=cv2.BORDER_CONSTANT)


def make_undistorter(camera: Camera) -> Undistorter:
    """Build the remap tables once for a camera (reuse the result for every frame)."""
    if not isinstance(camera, Camera):
        raise TypeError(f"camera: expected a calib.Camera, got {type(camera).__name__}")
    dist = np.asarray(camera.dist, float) if camera.dist else np.zeros(5)
    map1, map2 = cv2.initUndistortRectifyMap(camera.K, dist, None, camera.K, camera.image_size, cv2.CV_32FC1)
    return Undistorter(camera, map1, map2)
