"""Cameras from control points: the normalised DLT-11, nonlinear refinement, PnP, leave-one-out.

Every estimator takes ``points_m (N, 3)`` world metres and ``points_px (N, 2)``
clicked (distorted) pixels of the same points, in the same order, and returns
a :class:`PointCalibration` holding the camera and its per-point residuals in
pixels; bad input raises :class:`CalibrationError` (a ``ValueError``) naming
the fault and what would fix it. No estimator ever returns a NaN camera.

* :func:`calibrate_dlt` -- the 11-parameter DLT of Abdel-Aziz and Karara from
  at least 6 non-coplanar points, solved by SVD after Hartley's normalisation
  (centroid to the origin, mean distance sqrt(2) in the image and sqrt(3) in
  the world), decomposed to ``K, R, t`` by :func:`calib.camera_from_dlt`
  (skew dropped), then optionally refined.
* :func:`refine_camera` -- Levenberg-Marquardt (``scipy.optimize.least_squares``)
  on the reprojection error of a full :class:`Camera`: pose, focal length
  (square pixels), principal point, and ``k1`` (``k2``) if asked.
* :func:`calib.calibrate_pnp` (in :mod:`calib.pnp`) -- the pose of a camera with known intrinsics and
  distortion (``cv2.solvePnPRansac`` against mis-clicked points, then
  ``cv2.solvePnPRefineLM`` on the inliers).
* :func:`calib.leave_one_out` (in :mod:`calib.pnp`) -- refits without each point in turn and predicts it;
  the point with the largest prediction error is the first suspect.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from .camera import Camera, distort_normalized, project
from .dlt import camera_from_dlt

__all__ = [
    "CalibrationError",
    "PointCalibration",
    "LeaveOneOut",
    "check_control_points",
    "pair_control_points",
    "calibrate_dlt",
    "refine_camera",
]

#: Smallest accepted ratio of the least to the largest spread of the points (coplanarity test).
_PLANARITY_RATIO = 1e-3
_MAX_DECOMPOSITION_SKEW = 0.2


class CalibrationError(ValueError):
    """A calibration that cannot be made from this input; the message says why and what would fix it."""


@dataclass(frozen=True)
class PointCalibration:
    """A camera estimated from control points, with its residuals.

    Parameters
    ----------
    camera : Camera
    method : str
        ``"dlt"``, ``"dlt+refine"``, ``"refine"`` or ``"pnp"``.
    residuals_px : (N, 2) float, px
        Reprojected minus clicked position of every point given (outliers
        included).
    inliers : (N,) bool
        The points the final fit used (all of them except for PnP-RANSAC).
    point_names : tuple of str
        Names of the points, in order (empty if none were given).
    rim_residuals_px : (M, 2) float, px or None
        Residuals of the rim clicks, if the fit used them.
    """

    camera: Camera
    method: str
    residuals_px: np.ndarray
    inliers: np.ndarray
    point_names: tuple[str, ...] = ()
    rim_residuals_px: np.ndarray | None = None

    @property
    def errors_px(self) -> np.ndarray:
        """(N,) float, px: the length of each point's residual."""
        return np.linalg.norm(self.residuals_px, axis=-1)

    @property
    def rms_px(self) -> float:
        """float, px: RMS residual length over the inliers."""
        e = self.errors_px[self.inliers]
        return float(np.sqrt(np.mean(e * e))) if e.size else float("nan")


@dataclass(frozen=True)
class LeaveOneOut:
    """Prediction errors of each control point from a fit without it.

    Parameters
    ----------
    errors_px : (N,) float, px
        Distance between the clicked position of point ``i`` and its
        projection by the camera fitted to all other points.
    point_names : tuple of str
    """

    errors_px: np.ndarray
    point_names: tuple[str, ...]

    @property
    def worst_index(self) -> int:
        """int: index of the point with the largest prediction error."""
        return int(np.nanargmax(self.errors_px))

    @property
    def worst_point(self) -> str:
        """str: name (or ``"#i"``) of the point with the largest prediction error."""
        i = self.worst_index
        return self.point_names[i] if self.point_names else f"#{i}"


# -- input checks -------------------------------------------------------------------------------


def check_control_points(points_m, points_px, *, min_points: int = 6, need_3d: bool = True):
    """Validate paired control points; return them as float arrays.

    Parameters
    ----------
    points_m : (N, 3) float, m
    points_px : (N, 2) float, px
    min_points : int
        Fewest points accepted.
    need_3d : bool
        Refuse coplanar (or collinear) points, as a DLT needs.

    Returns
    -------
    (N, 3) float, (N, 2) float

    Raises
    ------
    CalibrationError
        Wrong shapes, NaN, fewer than ``min_points`` points, or coplanar points.
    """
    X = np.asarray(points_m, dtype=float)
    x = np.asarray(points_px, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3:
        raise CalibrationError(f"points_m: expected shape (N, 3) in metres, got {X.shape}")
    if x.ndim != 2 or x.shape[1] != 2:
        raise CalibrationError(f"points_px: expected shape (N, 2) in pixels, got {x.shape}")
    if len(X) != len(x):
        raise CalibrationError(
            f"points_m, points_px: expected the same number of points, got {len(X)} and {len(x)}"
        )
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(x))):
        raise CalibrationError("points_m, points_px: expected finite numbers, got NaN or inf (drop unclicked points)")
    if len(X) < min_points:
        raise CalibrationError(
            f"expected at least {min_points} control points, got {len(X)} (click more control points)"
        )
    if need_3d:
        s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
        if s[0] == 0 or s[2] < _PLANARITY_RATIO * s[0]:
            raise CalibrationError(
                f"the {len(X)} control points are coplanar (spread ratio {s[2] / max(s[0], 1e-300):.2g}); "
                "a DLT needs points off one plane (add points at other heights or depths)"
            )
    return X, x


def pair_control_points(control_names, points_m, click_names, clicks_px, *, camera: str = ""):
    """Pair clicked points with their surveyed positions by name.

    Parameters
    ----------
    control_names : sequence of str
        Names of the surveyed points (unique).
    points_m : (P, 3) float, m
    click_names : sequence of str
        Names of the clicked points (unique, each one of ``control_names``).
    clicks_px : (N, 2) float, px
    camera : str
        Camera name for the messages.

    Returns
    -------
    names : tuple of str
        The clicked names, in click order.
    (N, 3) float, m and (N, 2) float, px

    Raises
    ------
    CalibrationError
        For a clicked point that is not surveyed, or a point clicked twice.

    Examples
    --------
    >>> names, X, x = pair_control_points(["a", "b"], [[0, 0, 0], [1, 0, 0]], ["b"], [[5.0, 6.0]])
    >>> names, X.tolist(), x.tolist()
    (('b',), [[1.0, 0.0, 0.0]], [[5.0, 6.0]])
    """
    where = f"camera {camera!r}: " if camera else ""
    table = {}
    for name, p in zip(control_names, np.asarray(points_m, dtype=float)):
        if name in table:
            raise CalibrationError(f"control point {name!r} is surveyed twice")
        table[name] = p
    seen = set()
    X = []
    for name in click_names:
        if name not in table:
            raise CalibrationError(
                f"{where}clicked point {name!r} is not a surveyed control point "
                f"(expected one of {', '.join(sorted(table))})"
            )
        if name in seen:
            raise CalibrationError(f"{where}control point {name!r} is clicked twice")
        seen.add(name)
        X.append(table[name])
    return tuple(click_names), np.array(X, dtype=float).reshape(-1, 3), np.asarray(clicks_px, float).reshape(-1, 2)


def _check_size(image_size) -> tuple[int, int]:
    size = np.asarray(image_size).ravel()
    if size.size != 2 or np.any(size <= 0) or not np.all(np.mod(size, 1) == 0):
        raise CalibrationError(f"image_size: expected (width, height) as positive integers, got {image_size!r}")
    return int(size[0]), int(size[1])


# -- DLT ----------------------------------------------------------------------------------------


def _normaliser(points: np.ndarray) -> np.ndarray:
    """Hartley's similarity: centroid to the origin, mean distance sqrt(dim)."""
    dim = points.shape[1]
    c = points.mean(axis=0)
    d = np.mean(np.linalg.norm(points - c, axis=1))
    s = np.sqrt(dim) / d if d > 0 else 1.0
    T = np.eye(dim + 1)
    T[:dim, :dim] *= s
    T[:dim, dim] = -s * c
    return T


def dlt_matrix(points_m, ideal_px) -> np.ndarray:
    """The 3x4 projection matrix by the normalised linear DLT (no checks; scaled so ``P[2, 3] = 1``)."""
    X = np.asarray(points_m, float)
    x = np.asarray(ideal_px, float)
    T3, T2 = _normaliser(X), _normaliser(x)
    Xn = np.c_[X, np.ones(len(X))] @ T3.T
    xn = np.c_[x, np.ones(len(x))] @ T2.T
    A = np.zeros((2 * len(X), 12))
    A[0::2, 0:4] = Xn
    A[0::2, 8:12] = -xn[:, 0:1] * Xn
    A[1::2, 4:8] = Xn
    A[1::2, 8:12] = -xn[:, 1:2] * Xn
    _, _, vt = np.linalg.svd(A)
    P = np.linalg.solve(T2, vt[-1].reshape(3, 4)) @ T3
    return P / P[2, 3]


def _residuals(camera: Camera, X: np.ndarray, x: np.ndarray) -> np.ndarray:
    return project(X, camera) - x


def calibrate_dlt(
    points_m,
    points_px,
    *,
    name: str,
    image_size,
    dist=(),
    refine: bool = True,
    distortion: str = "none",
    fix_principal_point: bool = False,
    point_names=(),
    rim_px=None,
    circle_radius_m: float | None = None,
    circle_center_m=(0.0, 0.0, 0.0),
) -> PointCalibration:
    """A camera from at least 6 non-coplanar control points, by the normalised DLT-11.

    Parameters
    ----------
    points_m : (N, 3) float, m
        Surveyed positions, N >= 6, not on one plane.
    points_px : (N, 2) float, px
        Their clicked (distorted) image positions.
    name : str
    image_size : (2,) int, px
    dist : sequence of float
        Lens distortion to start the refinement from (the linear DLT itself
        models none; needs ``refine``).
    refine : bool
        Follow the DLT by :func:`refine_camera` (square pixels, no skew).
    distortion : {"none", "k1", "k1k2"}
        Distortion coefficients to estimate in the refinement (needs
        ``refine``; ``dist`` is then the starting value).
    fix_principal_point : bool
        Put the principal point at the image centre ``((w - 1) / 2, (h - 1) / 2)``
        and keep it there in the refinement (needs ``refine``): steadier
        focal lengths from few, distant points.
    point_names : sequence of str
    rim_px, circle_radius_m, circle_center_m
        Rim clicks of the throwing circle to add to the refinement (see
        :func:`refine_camera`).

    Returns
    -------
    PointCalibration

    Raises
    ------
    CalibrationError
        Too few or coplanar points, a degenerate or skewed DLT.

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cam = look_at_camera("A", position_m=(0, -20, 1.5), target_m=(0, 0, 1),
    ...                      image_size=(1024, 768), focal_px=5000)
    >>> X = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (0, 2)] + [[0, 0, 1]], float)
    >>> fit = calibrate_dlt(X, project(X, cam), name="A", image_size=(1024, 768))
    >>> round(fit.camera.fx_px, 6), fit.rms_px < 1e-6
    (5000.0, True)
    """
    X, x = check_control_points(points_m, points_px)
    size = _check_size(image_size)
    names = tuple(point_names)
    if any(float(v) != 0.0 for v in dist) and not refine:
        raise CalibrationError(
            "dist: a DLT models no distortion; pass refine=True to fit with it (or use calibrate_pnp)"
        )
    P = dlt_matrix(X, x)
    if not np.all(np.isfinite(P)):
        raise CalibrationError(f"camera {name!r}: the DLT is degenerate (check the control points and clicks)")
    try:
        cam = camera_from_dlt(P.ravel()[:11], name=name, image_size=size, dist=tuple(dist),
                              max_skew=_MAX_DECOMPOSITION_SKEW)
    except ValueError as exc:
        raise CalibrationError(f"camera {name!r}: the DLT is not a camera ({exc}); check the clicks") from None
    # the decomposition may put the points behind the camera only for a wrong sign of P
    if np.any((X @ cam.R.T + cam.t)[:, 2] <= 0):
        raise CalibrationError(
            f"camera {name!r}: the DLT puts control points behind the camera (are clicks paired with the right points?)"
        )
    method = "dlt"
    rim_res = None
    if refine:
        if fix_principal_point:
            cam = _recentre(cam, X, x)
        fit = refine_camera(cam, X, x, distortion=distortion, fix_principal_point=fix_principal_point,
                            rim_px=rim_px, circle_radius_m=circle_radius_m, circle_center_m=circle_center_m)
        cam, rim_res = fit.camera, fit.rim_residuals_px
        method = "dlt+refine" if rim_px is None else "dlt+refine+circle"
    elif distortion != "none" or fix_principal_point or rim_px is not None:
        raise CalibrationError("distortion, fix_principal_point, rim_px: these need refine=True")
    res = _residuals(cam, X, x)
    return PointCalibration(cam, method, res, np.ones(len(X), bool), names, rim_res)


def _recentre(cam: Camera, X: np.ndarray, x: np.ndarray) -> Camera:
    """The camera with its principal point moved to the image centre, pose re-fitted to the clicks."""
    w, h = cam.image_size
    moved = cam.replace(cx_px=(w - 1) / 2.0, cy_px=(h - 1) / 2.0)
    return refine_camera(moved, X, x, fix_intrinsics=True).camera


# -- refinement ---------------------------------------------------------------------------------

_DISTORTION_MODELS = {"none": 0, "k1": 1, "k1k2": 2}


def refine_camera(
    camera: Camera,
    points_m,
    points_px,
    *,
    distortion: str = "none",
    fix_intrinsics: bool = False,
    fix_principal_point: bool = False,
    point_names=(),
    rim_px=None,
    circle_radius_m: float | None = None,
    circle_center_m=(0.0, 0.0, 0.0),
) -> PointCalibration:
    """Refine a camera by least squares on the reprojection error.

    Parameters estimated: rotation and translation; unless ``fix_intrinsics``
    a common focal length ``f = fx = fy`` (start: their mean) and, unless
    ``fix_principal_point``, the principal point; and the radial distortion
    named by ``distortion`` (other coefficients of ``camera.dist`` are kept).

    Parameters
    ----------
    camera : Camera
        Starting point (e.g. from :func:`calibrate_dlt`).
    points_m : (N, 3) float, m
    points_px : (N, 2) float, px
    distortion : {"none", "k1", "k1k2"}
    fix_intrinsics, fix_principal_point : bool
        Keep all intrinsics (and distortion unless ``distortion`` names some),
        or only the principal point, at the values of ``camera``.
    point_names : sequence of str
    rim_px : (M, 2) float, px, optional
        Clicks on a horizontal circle of known radius and centre in the world
        frame (the throwing circle's rim): each adds its distance from the
        projected circle (one rim angle per click is estimated too), which
        stiffens the depth-focal trade-off of distant cameras.
    circle_radius_m : float, m
        Needed with ``rim_px`` (1.0675 for shot and hammer).
    circle_center_m : (3,) float, m
        Centre of the circle (its plane is horizontal, ``z = circle_center_m[2]``).

    Returns
    -------
    PointCalibration
        ``rim_residuals_px`` holds the rim clicks' residuals when given.

    Raises
    ------
    CalibrationError
        Too few points for the parameters, or a fit that does not converge to
        a camera with the points in front of it.
    """
    if not isinstance(camera, Camera):
        raise TypeError(f"camera: expected a calib.Camera, got {type(camera).__name__}")
    if distortion not in _DISTORTION_MODELS:
        raise CalibrationError(f"distortion: expected one of {', '.join(_DISTORTION_MODELS)}, got {distortion!r}")
    n_k = _DISTORTION_MODELS[distortion]
    n_params = 6 + (0 if fix_intrinsics else (1 if fix_principal_point else 3)) + n_k
    X, x = check_control_points(points_m, points_px, min_points=max(4, (n_params + 1) // 2 + 1),
                                need_3d=not fix_intrinsics)
    d0 = camera.dist12
    n_dist = max(len(camera.dist), 5 if n_k else 0)
    f0 = 0.5 * (camera.fx_px + camera.fy_px)
    tz = max(abs(camera.tvec_m[2]), 1.0)

    def unpack(p):
        rvec, tvec = p[:3], p[3:6] * tz
        i = 6
        fx, fy, cx, cy = camera.fx_px, camera.fy_px, camera.cx_px, camera.cy_px
        if not fix_intrinsics:
            fx = fy = p[i] * f0
            i += 1
            if not fix_principal_point:
                cx, cy = camera.cx_px + p[i] * f0 * 1e-3, camera.cy_px + p[i + 1] * f0 * 1e-3
                i += 2
        d = d0.copy()
        d[:n_k] = p[i:i + n_k]
        return fx, fy, cx, cy, rvec, tvec, d[:n_dist]

    def build(p):
        fx, fy, cx, cy, rvec, tvec, d = unpack(p)
        return Camera(camera.name, camera.image_size, fx, fy, cx, cy, tuple(d), tuple(rvec), tuple(tvec))

    p0 = list(np.asarray(camera.rvec)) + list(np.asarray(camera.tvec_m) / tz)
    if not fix_intrinsics:
        p0.append(1.0)
        if not fix_principal_point:
            p0 += [0.0, 0.0]
    p0 += list(d0[:n_k])
    n_cam = len(p0)
    rim, centre, radius = _rim_inputs(camera, rim_px, circle_radius_m, circle_center_m)
    if rim is not None:
        p0 += list(_rim_angles(camera, rim, centre))
    p0 = np.asarray(p0, float)

    def world(p):
        if rim is None:
            return X
        phi = p[n_cam:]
        ring = centre + radius * np.c_[np.cos(phi), np.sin(phi), np.zeros_like(phi)]
        return np.vstack([X, ring])

    target = x if rim is None else np.vstack([x, rim])

    def fun(p):
        fx, fy, cx, cy, rvec, tvec, d = unpack(p)
        if fx <= 0:
            return np.full(2 * len(target), 1e6)
        R = Rotation.from_rotvec(rvec).as_matrix()
        pc = world(p) @ R.T + tvec
        z = np.where(pc[:, 2] > 1e-9, pc[:, 2], 1e-9)
        xy = pc[:, :2] / z[:, None]
        if n_dist:
            dd = np.zeros(12)
            dd[: len(d)] = d
            xy = distort_normalized(xy, dd)
        u = np.c_[fx * xy[:, 0] + cx, fy * xy[:, 1] + cy]
        return (u - target).ravel()

    if rim is None:
        sol = least_squares(fun, p0, method="lm", x_scale="jac", max_nfev=200 * (len(p0) + 1))
    else:  # each rim click depends on the camera and its own rim angle only: a sparse Jacobian
        n_x, n_r = len(X), len(rim)
        J = np.zeros((2 * (n_x + n_r), len(p0)), bool)
        J[:, :n_cam] = True
        J[2 * n_x + np.arange(2 * n_r), n_cam + np.arange(2 * n_r) // 2] = True
        sol = least_squares(fun, p0, method="trf", jac_sparsity=J, x_scale="jac", max_nfev=200 * (len(p0) + 1))
    if not np.all(np.isfinite(sol.x)):
        raise CalibrationError(f"camera {camera.name!r}: the refinement diverged (check the clicks)")
    try:
        cam = build(sol.x)
    except ValueError as exc:
        raise CalibrationError(f"camera {camera.name!r}: the refinement gave no camera ({exc})") from None
    if np.any((X @ cam.R.T + cam.t)[:, 2] <= 0):
        raise CalibrationError(f"camera {camera.name!r}: the refinement put control points behind the camera")
    res = _residuals(cam, X, x)
    rim_res = None if rim is None else fun(sol.x).reshape(-1, 2)[len(X):]
    return PointCalibration(cam, "refine", res, np.ones(len(X), bool), tuple(point_names), rim_res)


def _rim_inputs(camera, rim_px, radius, centre):
    if rim_px is None:
        return None, None, None
    rim = np.asarray(rim_px, float)
    if rim.ndim != 2 or rim.shape[1] != 2 or not np.all(np.isfinite(rim)):
        raise CalibrationError(f"rim_px: expected finite clicks of shape (M, 2), got shape {rim.shape}")
    if radius is None or not float(radius) > 0:
        raise CalibrationError(f"circle_radius_m: expected a positive radius with rim_px, got {radius!r}")
    c = np.asarray(centre, float).ravel()
    if c.size != 3 or not np.all(np.isfinite(c)):
        raise CalibrationError(f"circle_center_m: expected a 3-vector in metres, got {centre!r}")
    return rim, c, float(radius)


def _rim_angles(camera: Camera, rim: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Starting rim angles: each click's ray met with the circle's plane."""
    from .camera import pixel_rays

    rays = pixel_rays(rim, camera)
    o = camera.center_m
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (centre[2] - o[2]) / rays[:, 2]
    q = o + rays * t[:, None] - centre
    phi = np.arctan2(q[:, 1], q[:, 0])
    return np.where(np.isfinite(phi), phi, 0.0)


# -- PnP ----------------------------------------------------------------------------------------
