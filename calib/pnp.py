"""Cameras from control points with known intrinsics (PnP), and the leave-one-out check of any fit.

Companions of :mod:`calib.calibrate_points` (the DLT and its refinement),
sharing its result records and its :class:`CalibrationError`.
"""

from __future__ import annotations

import cv2
import numpy as np

from .calibrate_points import (
    CalibrationError,
    LeaveOneOut,
    PointCalibration,
    check_control_points,
)
from .camera import Camera, project

__all__ = ["calibrate_pnp", "leave_one_out"]


def calibrate_pnp(
    points_m,
    points_px,
    intrinsics: Camera,
    *,
    ransac: bool = True,
    threshold_px: float = 3.0,
    point_names=(),
) -> PointCalibration:
    """The pose of a camera with known intrinsics and distortion (PnP).

    Parameters
    ----------
    points_m : (N, 3) float, m
        N >= 6 (coplanar points are allowed: PnP does not need depth).
    points_px : (N, 2) float, px
        Clicked (distorted) positions.
    intrinsics : Camera
        Gives ``K``, ``dist``, name and image size; its pose is ignored.
    ransac : bool
        Reject mis-clicked points by ``cv2.solvePnPRansac``.
    threshold_px : float, px
        RANSAC inlier threshold.
    point_names : sequence of str

    Returns
    -------
    PointCalibration
        ``inliers`` marks the points of the final fit.

    Raises
    ------
    CalibrationError
        Too few points, or no pose found.

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cam = look_at_camera("A", position_m=(0, -20, 1.5), target_m=(0, 0, 1),
    ...                      image_size=(1024, 768), focal_px=5000, dist=(-0.3, 0, 0, 0))
    >>> X = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (0, 2)], float)
    >>> fit = calibrate_pnp(X, project(X, cam), cam.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0)))
    >>> np.allclose(fit.camera.center_m, cam.center_m, atol=1e-6)
    True
    """
    if not isinstance(intrinsics, Camera):
        raise TypeError(f"intrinsics: expected a calib.Camera, got {type(intrinsics).__name__}")
    X, x = check_control_points(points_m, points_px, need_3d=False)
    if not threshold_px > 0:
        raise CalibrationError(f"threshold_px: expected a positive threshold, got {threshold_px}")
    K = intrinsics.K
    dist = np.asarray(intrinsics.dist, float) if intrinsics.dist else np.zeros(5)
    Xc = np.ascontiguousarray(X.reshape(-1, 1, 3))
    xc = np.ascontiguousarray(x.reshape(-1, 1, 2))
    inliers = np.ones(len(X), bool)
    if ransac:
        ok, rvec, tvec, idx = cv2.solvePnPRansac(
            Xc, xc, K, dist, reprojectionError=float(threshold_px), iterationsCount=500,
            confidence=0.999, flags=cv2.SOLVEPNP_EPNP,
        )
        if not ok or idx is None or len(idx) < 6:
            raise CalibrationError(
                f"camera {intrinsics.name!r}: PnP-RANSAC found no pose with 6 or more inliers "
                f"within {threshold_px} px (check the clicks and intrinsics)"
            )
        inliers = np.zeros(len(X), bool)
        inliers[idx.ravel()] = True
    else:
        ok, rvec, tvec = cv2.solvePnP(Xc, xc, K, dist, flags=cv2.SOLVEPNP_EPNP)
        if not ok:
            raise CalibrationError(f"camera {intrinsics.name!r}: solvePnP found no pose")
    rvec, tvec = cv2.solvePnPRefineLM(Xc[inliers], xc[inliers], K, dist, rvec.copy(), tvec.copy())
    rvec, tvec = rvec.ravel(), tvec.ravel()
    if not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
        raise CalibrationError(f"camera {intrinsics.name!r}: PnP gave no finite pose")
    cam = intrinsics.replace(rvec=tuple(rvec), tvec_m=tuple(tvec))
    if np.any((X[inliers] @ cam.R.T + cam.t)[:, 2] <= 0):
        raise CalibrationError(f"camera {intrinsics.name!r}: PnP put control points behind the camera")
    res = project(X, cam) - x
    return PointCalibration(cam, "pnp", res, inliers, tuple(point_names))


# -- leave one out ------------------------------------------------------------------------------


def leave_one_out(points_m, points_px, fit, *, point_names=()) -> LeaveOneOut:
    """Prediction error of each point from the camera fitted to the others.

    Parameters
    ----------
    points_m : (N, 3) float, m
    points_px : (N, 2) float, px
    fit : callable
        ``fit(points_m, points_px) -> PointCalibration`` (e.g. a
        ``functools.partial`` of :func:`calibrate_dlt`).
    point_names : sequence of str

    Returns
    -------
    LeaveOneOut
        NaN for a point whose fit without it failed.
    """
    X, x = check_control_points(points_m, points_px, min_points=7, need_3d=False)
    errs = np.full(len(X), np.nan)
    for i in range(len(X)):
        keep = np.arange(len(X)) != i
        try:
            cam = fit(X[keep], x[keep]).camera
        except CalibrationError:
            continue
        errs[i] = float(np.linalg.norm(project(X[i], cam) - x[i]))
    if np.all(np.isnan(errs)):
        raise CalibrationError("leave-one-out: no fit succeeded without any one point (too few points)")
    return LeaveOneOut(errs, tuple(point_names))
