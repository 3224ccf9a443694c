"""Lens intrinsics and distortion: checkerboard or ChArUco image sets, or given by hand; undistortion.

* Boards and their detection are :mod:`calib.boards` (:func:`calib.detect_board`).
* :func:`calibrate_lens` -- ``cv2.calibrateCamera`` on the detected views,
  RMS and per-view RMS reprojection error, and automatic rejection of bad
  views (per-view RMS above ``max(reject_factor x median, min_reject_px)``,
  refit until none is rejected). The principal point may be held at the
  image centre and the pixels square. ``model="auto"`` lets the data choose
  the distortion model: each of :data:`DISTORTION_MODELS` is fitted to the
  same views and the one with the least Bayesian information criterion
  ``n ln(RSS / n) + k ln(n)`` (``n`` image coordinates, ``k`` parameters)
  wins, so a coefficient is kept only where it lowers the residual by more
  than its share of noise.
* :func:`calibrate_lens_from_images` -- detection plus calibration for a list
  of image files or arrays (a checkerboard or a ChArUco board); a board never
  found raises :class:`CalibrationError`.
* :func:`intrinsics_from_lens` -- ``f_px = f_mm x width_px / sensor_width_mm``
  (e.g. a 120 mm objective on 35 mm film).
* :func:`make_undistorter` -- cached ``cv2.initUndistortRectifyMap`` maps for
  whole frames (:class:`Undistorter`), to the ideal pinhole camera with the
  same ``K``; points are undistorted by :func:`calib.undistort_points`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from .boards import BoardSpec, detect_board, grey_uint8
from .calibrate_points import CalibrationError
from .camera import Camera

__all__ = [
    "DISTORTION_MODELS",
    "LensCalibration",
    "Undistorter",
    "calibrate_lens",
    "calibrate_lens_from_images",
    "read_board_images",
    "intrinsics_from_lens",
    "make_undistorter",
]

_DIST_MODELS = {
    "none": cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
    "k1": cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
    "k1k2": cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
    "k1k2p": cv2.CALIB_FIX_K3,
    "k1k2pk3": 0,
}
#: The distortion models a lens fit knows, simplest first, and the coefficients each estimates
#: (indices into OpenCV's ``k1, k2, p1, p2, k3``).
DISTORTION_MODELS = {"none": (), "k1": (0,), "k1k2": (0, 1), "k1k2p": (0, 1, 2, 3), "k1k2pk3": (0, 1, 2, 3, 4)}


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
    model : str
        The distortion model fitted (a key of :data:`DISTORTION_MODELS`).
    model_scores : dict
        With ``model="auto"``: each model tried -> its information criterion
        (lower is better) on the same views; empty otherwise.
    board_poses : (V, 6) float
        Each view's board pose ``rvec (rad), tvec (m)``, board to camera (NaN
        where the board was not found).
    """

    camera: Camera
    rms_px: float
    view_rms_px: np.ndarray
    used: np.ndarray
    model: str = "k1k2"
    model_scores: dict = field(default_factory=dict)
    board_poses: np.ndarray | None = None


def _lens_flags(model: str, fix_principal_point: bool, fix_aspect_ratio: bool) -> int:
    flags = _DIST_MODELS[model]
    if fix_principal_point:
        flags |= cv2.CALIB_FIX_PRINCIPAL_POINT  # at ((w - 1) / 2, (h - 1) / 2), kinodigit's image centre
    if fix_aspect_ratio:
        flags |= cv2.CALIB_FIX_ASPECT_RATIO  # fx = fy
    return flags


def _fit(obj, img, size, flags):
    try:
        return cv2.calibrateCamera(obj, img, size, None, None, flags=flags)
    except cv2.error as exc:
        raise CalibrationError(f"cv2.calibrateCamera failed ({exc}); check the detections") from None


def _choose_model(views, object_points, idx, size, fix_pp, fix_aspect) -> tuple[str, dict]:
    """The distortion model with the least BIC on the views ``idx`` (see the module docstring)."""
    obj = [np.asarray(object_points[i], np.float32) for i in idx]
    img = [np.asarray(views[i], np.float32).reshape(-1, 1, 2) for i in idx]
    n = 2 * sum(len(o) for o in obj)
    n_intr = (1 if fix_aspect else 2) + (0 if fix_pp else 2)
    scores = {}
    for name, coeffs in DISTORTION_MODELS.items():
        rms = _fit(obj, img, size, _lens_flags(name, fix_pp, fix_aspect))[0]
        rss = max(rms**2 * n / 2.0, 1e-300)  # cv2's RMS is over points: sum of squares / points
        scores[name] = float(n * math.log(rss / n) + (n_intr + len(coeffs)) * math.log(n))
    return min(scores, key=scores.get), scores


def calibrate_lens(
    views_px,
    object_points_m,
    *,
    image_size,
    name: str = "lens",
    model: str = "k1k2",
    fix_principal_point: bool = False,
    fix_aspect_ratio: bool = False,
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
    model : {"auto", "none", "k1", "k1k2", "k1k2p", "k1k2pk3"}
        Distortion coefficients estimated (the rest fixed at zero); ``"auto"``
        chooses by the information criterion (module docstring).
    fix_principal_point : bool
        Hold the principal point at the image centre ``((w - 1) / 2, (h - 1) / 2)``.
    fix_aspect_ratio : bool
        Square pixels (``fx = fy``).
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
    if model != "auto" and model not in _DIST_MODELS:
        raise CalibrationError(f"model: expected auto or one of {', '.join(_DIST_MODELS)}, got {model!r}")
    views = list(views_px)
    per_view_obj = isinstance(object_points_m, (list, tuple))
    obj_of = [np.asarray(object_points_m[i] if per_view_obj else object_points_m, np.float64) for i in range(len(views))]
    found = [i for i, v in enumerate(views) if v is not None and len(v) >= 6]
    if len(found) < min_views:
        raise CalibrationError(
            f"the calibration board was found in {len(found)} of {len(views)} views; expected at least {min_views} "
            "(check the pattern size, lighting and focus, or add views)"
        )
    w, h = (int(image_size[0]), int(image_size[1]))
    used = np.zeros(len(views), bool)
    used[found] = True
    scores: dict = {}
    chosen = "k1k2" if model == "auto" else model
    while True:
        idx = np.nonzero(used)[0]
        if model == "auto":
            chosen, scores = _choose_model(views, obj_of, idx, (w, h), fix_principal_point, fix_aspect_ratio)
        obj = [obj_of[i].astype(np.float32) for i in idx]
        img = [np.asarray(views[i], np.float32).reshape(-1, 1, 2) for i in idx]
        rms, K, dist, rvecs, tvecs = _fit(obj, img, (w, h), _lens_flags(chosen, fix_principal_point, fix_aspect_ratio))
        view_rms = np.full(len(views), np.nan)
        poses = np.full((len(views), 6), np.nan)
        for i in found:
            o = obj_of[i]
            if used[i]:
                k = list(idx).index(i)
                r, t = rvecs[k], tvecs[k]
            else:
                ok, r, t = cv2.solvePnP(o, np.asarray(views[i], np.float64), K, dist,
                                        flags=cv2.SOLVEPNP_IPPE if np.ptp(o[:, 2]) == 0 else cv2.SOLVEPNP_ITERATIVE)
            poses[i] = np.r_[np.ravel(r), np.ravel(t)]
            proj, _ = cv2.projectPoints(o, r, t, K, dist)
            view_rms[i] = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - views[i]) ** 2, axis=1))))
        med = float(np.median(view_rms[used]))
        bad = used & (view_rms > max(reject_factor * med, min_reject_px))
        if not bad.any() or used.sum() - bad.sum() < min_views:
            break
        used &= ~bad
    d = dist.ravel()
    n = 5 if len(d) >= 5 else len(d)
    d = tuple(d[:n]) if chosen != "none" else ()
    cam = Camera(name, (w, h), float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), d)
    return LensCalibration(cam, float(rms), view_rms, used, chosen, scores, poses)


def read_board_images(images) -> tuple[list[np.ndarray], tuple[int, int]]:
    """8-bit grey arrays of image paths or arrays, all of one size.

    Raises
    ------
    CalibrationError
        An image OpenCV cannot read, images of different sizes, or none.
    """
    arrays, size = [], None
    for item in images:
        if isinstance(item, (str, Path)):
            img = cv2.imread(str(item), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise CalibrationError(f"{item}: not an image OpenCV can read")
        else:
            img = grey_uint8(item)
        s = (img.shape[1], img.shape[0])
        if size is not None and s != size:
            raise CalibrationError(f"board images differ in size: {size[0]}x{size[1]} and {s[0]}x{s[1]} px"
                                   + (f" ({item})" if isinstance(item, (str, Path)) else ""))
        size = s
        arrays.append(img)
    if not arrays:
        raise CalibrationError("no board images given")
    return arrays, size


def calibrate_lens_from_images(images, *, inner_corners=None, square_m: float | None = None, board=None,
                               name: str = "lens", model: str = "k1k2", **options) -> LensCalibration:
    """Detect a board in each image (paths or arrays) and calibrate the lens.

    Parameters
    ----------
    images : sequence of path or array
    inner_corners, square_m : (int, int), float
        A checkerboard's inner corners and square (m), if ``board`` is not given.
    board : BoardSpec, optional
        The board (checkerboard or ChArUco).
    name, model, **options
        As :func:`calibrate_lens`.

    Raises
    ------
    CalibrationError
        If no image can be read, the images differ in size, or the board is
        found in too few of them.
    """
    if board is None:
        if inner_corners is None or square_m is None:
            raise CalibrationError("board: expected a BoardSpec, or inner_corners and square_m of a checkerboard")
        board = BoardSpec("checkerboard", int(inner_corners[0]), int(inner_corners[1]), float(square_m))
    if not isinstance(board, BoardSpec):
        raise TypeError(f"board: expected a calib.BoardSpec, got {type(board).__name__}")
    arrays, size = read_board_images(images)
    found = [detect_board(a, board) for a in arrays]
    if all(v is None for v in found):
        hint = (" (COLSxROWS counts inner corners, e.g. 9x6 for a 10x7-square board)" if board.kind == "checkerboard"
                else " (check the dictionary, the square count and the legacy flag)")
        raise CalibrationError(f"the board {board} was never found in {len(arrays)} images{hint}")
    obj_all = board.object_points_m
    views = [None if v is None else v.corners_px for v in found]
    obj = [obj_all if v is None else obj_all[v.ids] for v in found]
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
