"""Optimal two-view triangulation (Hartley and Sturm 1997).

Under Gaussian image noise the maximum-likelihood 3-D point from two views
is the one whose projections are the closest pair of pixels that satisfy
the epipolar constraint ``x2^T F x1 = 0``. Hartley and Sturm find that pair
exactly (a degree-6 polynomial); OpenCV implements it as
``cv2.correctMatches``. The corrected pair is then triangulated linearly,
and since its rays intersect exactly the linear solution is the optimum.

The fundamental matrix comes from the two calibrated cameras:
``F = K2^-T [t]_x R K1^-1`` with the relative pose ``R = R2 R1^T``,
``t = t2 - R t1``. ``cv2.correctMatches`` works on ideal (undistorted)
pixels, so distortion is removed first and put back before triangulating.
"""

from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np

from calib import Camera, distort_points, project, undistort_points

from .triangulate import Triangulation, _check_views, triangulate

__all__ = ["fundamental_matrix", "triangulate_optimal"]


def fundamental_matrix(camera1: Camera, camera2: Camera) -> np.ndarray:
    """The fundamental matrix ``F`` with ``x2^T F x1 = 0`` for ideal pixels ``x1, x2``.

    Examples
    --------
    >>> from calib import look_at_camera, project
    >>> a = look_at_camera("A", position_m=(30, 0, 2), target_m=(0, 0, 1), image_size=(1000, 800), focal_px=3000.0)
    >>> b = look_at_camera("B", position_m=(0, 30, 2), target_m=(0, 0, 1), image_size=(1000, 800), focal_px=3000.0)
    >>> X = np.array([0.3, -0.2, 1.4])
    >>> x1, x2 = np.r_[project(X, a), 1.0], np.r_[project(X, b), 1.0]
    >>> bool(abs(x2 @ fundamental_matrix(a, b) @ x1) < 1e-9)
    True
    """
    for name, cam in (("camera1", camera1), ("camera2", camera2)):
        if not isinstance(cam, Camera):
            raise TypeError(f"{name}: expected a calib.Camera, got {type(cam).__name__}")
    R = camera2.R @ camera1.R.T
    t = camera2.t - R @ camera1.t
    tx = np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])
    F = np.linalg.inv(camera2.K).T @ tx @ R @ np.linalg.inv(camera1.K)
    return F / np.linalg.norm(F)


def triangulate_optimal(points_px, cameras: Sequence[Camera]) -> Triangulation:
    """Maximum-likelihood triangulation of points seen by exactly two cameras.

    Parameters
    ----------
    points_px : (2, N, 2) float, px
        Distorted pixels in the two views (any point shape); NaN missing.
    cameras : sequence of two calib.Camera

    Returns
    -------
    Triangulation
        As :func:`triangulate`; ``reproj_px`` and ``residuals_px`` are
        measured against the pixels given (not the corrected ones), and the
        ray gap is that of the given pixels.

    Examples
    --------
    >>> from calib import look_at_camera, project
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(1000, 800), focal_px=3000.0)
    ...         for n, p in (("A", (30, 0, 2)), ("B", (0, 30, 2)))]
    >>> X = np.array([[0.3, -0.2, 1.4]])
    >>> px = np.stack([project(X, c) for c in cams])
    >>> bool(np.allclose(triangulate_optimal(px, cams).points_m, X, atol=1e-9))
    True
    """
    pts, cams = _check_views(points_px, cameras)
    if len(cams) != 2:
        raise ValueError(f"cameras: expected exactly 2 cameras for optimal two-view triangulation, got {len(cams)}")
    lead = pts.shape[1:-1]
    flat = pts.reshape(2, -1, 2)
    both = np.isfinite(flat).all(axis=-1).all(axis=0)
    corrected = np.full_like(flat, np.nan)
    if both.any():
        ideal = [undistort_points(flat[c, both], cams[c]) for c in range(2)]
        F = fundamental_matrix(cams[0], cams[1])
        n1, n2 = cv2.correctMatches(F, ideal[0][None].astype(np.float64), ideal[1][None].astype(np.float64))
        for c, n in enumerate((n1, n2)):
            corrected[c, both] = distort_points(np.asarray(n, dtype=float).reshape(-1, 2), cams[c])
    tri = triangulate(corrected, cams)
    base = triangulate(flat, cams)  # for the ray gap and the observed-pixel residuals
    residuals = np.full((2, flat.shape[1]), np.nan)
    for c in range(2):
        residuals[c, both] = np.linalg.norm(project(tri.points_m[both], cams[c]) - flat[c, both], axis=-1)
    reproj = np.sqrt(np.mean(residuals**2, axis=0))
    return Triangulation(
        points_m=tri.points_m.reshape(lead + (3,)),
        reproj_px=reproj.reshape(lead),
        n_cameras=base.n_cameras.reshape(lead),
        ray_gap_m=base.ray_gap_m.reshape(lead),
        residuals_px=residuals.reshape((2,) + lead),
        used=base.used.reshape((2,) + lead),
    )
