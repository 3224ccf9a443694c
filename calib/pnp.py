"""Cameras from control points with known intrinsics (PnP, IPPE for coplanar points), and the leave-one-out check.

Companions of :mod:`calib.calibrate_points` (the DLT and its refinement),
sharing its result records and its :class:`CalibrationError`.
"""

from __future__ import annotations

import warnings

import cv2
import numpy as np

from .calibrate_points import (
    CalibrationError,
    LeaveOneOut,
    PointCalibration,
    check_control_points,
)
from .camera import Camera, project

__all__ = ["PLANAR_RATIO", "calibrate_pnp", "leave_one_out"]

#: Points whose least spread is below this fraction of their largest are coplanar (IPPE).
PLANAR_RATIO = 1e-3


def _is_planar(X: np.ndarray) -> bool:
    s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    return bool(s[0] > 0 and s[2] < PLANAR_RATIO * s[0])


def _plain_pose(Xc, xc, K, dist, planar: bool):
    """All points, no outlier rejection: IPPE for coplanar points (both of its solutions tried), else EPnP."""
    if planar:
        n, rvecs, tvecs, errs = cv2.solvePnPGeneric(Xc, xc, K, dist, flags=cv2.SOLVEPNP_IPPE)
        if not n:
            return None
        k = int(np.argmin(np.ravel(errs))) if errs is not None else 0
        return rvecs[k], tvecs[k]
    ok, rvec, tvec = cv2.solvePnP(Xc, xc, K, dist, flags=cv2.SOLVEPNP_EPNP)
    if not ok:
        return None
    return rvec, tvec


def _polished(Xc, xc, K, dist, pose, threshold_px: float, *, all_points: bool):
    """LM polish of a pose, on the points within the threshold (twice), or on all points."""
    rvec, tvec = (np.asarray(v, float).reshape(3, 1).copy() for v in pose)
    inl = np.ones(len(Xc), bool)
    for _ in range(1 if all_points else 3):
        if not all_points:
            proj, _ = cv2.projectPoints(Xc, rvec, tvec, K, dist)
            inl = np.linalg.norm(proj.reshape(-1, 2) - xc.reshape(-1, 2), axis=1) <= threshold_px
            if inl.sum() < 4:
                return None
        rvec, tvec = cv2.solvePnPRefineLM(Xc[inl], xc[inl], K, dist, rvec, tvec)
    proj, _ = cv2.projectPoints(Xc, rvec, tvec, K, dist)
    err = np.linalg.norm(proj.reshape(-1, 2) - xc.reshape(-1, 2), axis=1)
    if not all_points:
        inl = err <= threshold_px
    return rvec.ravel(), tvec.ravel(), inl, err


def calibrate_pnp(
    points_m,
    points_px,
    intrinsics: Camera,
    *,
    ransac: bool = True,
    threshold_px: float = 3.0,
    point_names=(),
    min_points: int = 6,
) -> PointCalibration:
    """The pose of a camera with known intrinsics and distortion (PnP).

    Coplanar points (a board, a flat control field) are solved by IPPE
    (``cv2.solvePnPGeneric(..., SOLVEPNP_IPPE)``, the better of its two
    solutions), others by EPnP; either is polished by Levenberg-Marquardt
    (``cv2.solvePnPRefineLM``). With ``ransac``, two candidates compete: the
    plain fit of all points, polished on the points within ``threshold_px``
    of it, and ``cv2.solvePnPRansac`` (IPPE inside for coplanar points),
    polished likewise; the one with more inliers (then the lower RMS) wins, so
    RANSAC never fails where the plain fit succeeds.

    Parameters
    ----------
    points_m : (N, 3) float, m
        N >= ``min_points`` (coplanar points are allowed: PnP does not need depth).
    points_px : (N, 2) float, px
        Clicked (distorted) positions.
    intrinsics : Camera
        Gives ``K``, ``dist``, name and image size; its pose is ignored.
    ransac : bool
        Reject mis-clicked points (above). Without it every point is used and
        a fit whose RMS exceeds ``threshold_px`` warns.
    threshold_px : float, px
        Inlier threshold.
    point_names : sequence of str
    min_points : int
        Fewest points (and inliers) accepted (at least 4).

    Returns
    -------
    PointCalibration
        ``inliers`` marks the points of the final fit.

    Raises
    ------
    CalibrationError
        Too few points, or no pose with ``min_points`` inliers.

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cam = look_at_camera("A", position_m=(0, -20, 1.5), target_m=(0, 0, 1),
    ...                      image_size=(1024, 768), focal_px=5000, dist=(-0.3, 0, 0, 0))
    >>> X = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (0, 2)], float)
    >>> fit = calibrate_pnp(X, project(X, cam), cam.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0)))
    >>> np.allclose(fit.camera.center_m, cam.center_m, atol=1e-6)
    True
    >>> flat = np.c_[np.mgrid[0:4, 0:3].T.reshape(-1, 2) * 0.5, np.zeros(12)]  # a board: coplanar
    >>> fit = calibrate_pnp(flat, project(flat, cam), cam.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0)))
    >>> np.allclose(fit.camera.center_m, cam.center_m, atol=1e-6)
    True
    """
    if not isinstance(intrinsics, Camera):
        raise TypeError(f"intrinsics: expected a calib.Camera, got {type(intrinsics).__name__}")
    if isinstance(min_points, bool) or not isinstance(min_points, int) or min_points < 4:
        raise CalibrationError(f"min_points: expected an integer >= 4, got {min_points!r}")
    X, x = check_control_points(points_m, points_px, min_points=min_points, need_3d=False)
    if not threshold_px > 0:
        raise CalibrationError(f"threshold_px: expected a positive threshold, got {threshold_px}")
    K = intrinsics.K
    dist = np.asarray(intrinsics.dist, float) if intrinsics.dist else np.zeros(5)
    Xc = np.ascontiguousarray(X.reshape(-1, 1, 3))
    xc = np.ascontiguousarray(x.reshape(-1, 1, 2))
    planar = _is_planar(X)
    plain = _plain_pose(Xc, xc, K, dist, planar)
    candidates = []
    if plain is not None:
        candidates.append(_polished(Xc, xc, K, dist, plain, threshold_px, all_points=not ransac))
    if ransac:
        try:
            ok, rvec, tvec, idx = cv2.solvePnPRansac(
                Xc, xc, K, dist, reprojectionError=float(threshold_px), iterationsCount=500, confidence=0.999,
                flags=cv2.SOLVEPNP_IPPE if planar else cv2.SOLVEPNP_EPNP)
        except cv2.error:
            ok = False
        if ok and idx is not None and len(idx) >= 4:
            candidates.append(_polished(Xc, xc, K, dist, (rvec, tvec), threshold_px, all_points=False))
    candidates = [c for c in candidates if c is not None and np.all(np.isfinite(c[0])) and np.all(np.isfinite(c[1]))]
    if not candidates:
        raise CalibrationError(f"camera {intrinsics.name!r}: PnP found no pose (check the clicks and intrinsics)")
    rvec, tvec, inliers, err = max(candidates, key=lambda c: (int(c[2].sum()), -float(np.sqrt(np.mean(c[3][c[2]] ** 2)))))
    if inliers.sum() < min_points:
        raise CalibrationError(
            f"camera {intrinsics.name!r}: PnP found no pose with {min_points} or more points within {threshold_px} px "
            f"(best: {int(inliers.sum())} of {len(X)}; check the clicks and intrinsics)"
        )
    cam = intrinsics.replace(rvec=tuple(rvec), tvec_m=tuple(tvec))
    if np.any((X[inliers] @ cam.R.T + cam.t)[:, 2] <= 0):
        raise CalibrationError(f"camera {intrinsics.name!r}: PnP put control points behind the camera")
    res = project(X, cam) - x
    if not ransac:
        rms = float(np.sqrt(np.mean(np.sum(res**2, axis=1))))
        if rms > threshold_px:
            warnings.warn(f"camera {intrinsics.name!r}: the PnP fit of all {len(X)} points leaves an RMS of {rms:.2f} px, "
                          f"more than {threshold_px} px (mis-clicked points? use ransac=True)", stacklevel=2)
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
