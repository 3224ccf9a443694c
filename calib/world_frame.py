"""A rig's world frame: moving calibrated cameras into another frame, and the frames that surveys or floors define.

A rig calibrated from a board or a wand comes out in a frame of its own
(the board's first pose, the first camera). These functions move it:

* :func:`similarity_transform` -- the rotation, translation and scale that
  best map one point set onto another (least squares, Umeyama 1991), or the
  rotation and translation alone (``scale=False``);
* :func:`transform_rig` -- the cameras in the new frame ``X' = s R X + t``
  (their lenses unchanged, their centres moved, turned and scaled);
* :func:`floor_frame` -- the frame of three floor points: origin at the
  first, ``x`` towards the second, ``z`` the floor's normal on the cameras'
  side (up), ``y = z x x``.

Every frame is right-handed, metres; see ``docs/conventions.md``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .calibrate_points import CalibrationError
from .camera import Camera, check_camera

__all__ = ["similarity_transform", "transform_rig", "floor_frame"]


def similarity_transform(source_m, target_m, *, scale: bool = True, weights=None) -> tuple[float, np.ndarray, np.ndarray]:
    """The similarity ``target ~ s R source + t`` of least squares (Umeyama).

    Parameters
    ----------
    source_m, target_m : (N, 3) float, m
        Corresponding points (N >= 3, not collinear; NaN rows are left out).
    scale : bool
        Estimate ``s``; else ``s = 1`` (a rigid motion).
    weights : (N,) float, optional

    Returns
    -------
    s : float
    R : (3, 3) float
        A rotation (det +1).
    t : (3,) float, m

    Raises
    ------
    CalibrationError
        Fewer than 3 finite pairs, or points on a line.

    Examples
    --------
    >>> A = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    >>> R = Rotation.from_rotvec([0, 0, np.pi / 2]).as_matrix()
    >>> s, R2, t = similarity_transform(A, 2 * A @ R.T + [1, 2, 3])
    >>> round(s, 9), np.allclose(R2, R), np.round(t, 9).tolist()
    (2.0, True, [1.0, 2.0, 3.0])
    """
    A = np.asarray(source_m, float)
    B = np.asarray(target_m, float)
    if A.shape != B.shape or A.ndim != 2 or A.shape[1] != 3:
        raise CalibrationError(f"source_m, target_m: expected two (N, 3) arrays of the same shape, got {A.shape} "
                               f"and {B.shape}")
    w = np.ones(len(A)) if weights is None else np.asarray(weights, float).ravel()
    if w.shape != (len(A),):
        raise CalibrationError(f"weights: expected ({len(A)},), got {w.shape}")
    ok = np.all(np.isfinite(A), axis=1) & np.all(np.isfinite(B), axis=1) & np.isfinite(w) & (w > 0)
    if ok.sum() < 3:
        raise CalibrationError(f"source_m, target_m: expected at least 3 finite point pairs, got {int(ok.sum())}")
    A, B, w = A[ok], B[ok], w[ok] / w[ok].sum()
    ma, mb = w @ A, w @ B
    a, b = A - ma, B - mb
    cov = (b * w[:, None]).T @ a
    U, S, Vt = np.linalg.svd(cov)
    if S[1] < 1e-12 * max(S[0], 1e-300):
        raise CalibrationError("source_m, target_m: the points lie on a line; a rotation about it is undetermined")
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    R = U @ D @ Vt
    s = float(np.trace(np.diag(S) @ D) / (w @ np.sum(a * a, axis=1))) if scale else 1.0
    t = mb - s * R @ ma
    return s, R, t


def transform_rig(cameras, *, rotation, translation_m, scale: float = 1.0) -> tuple[Camera, ...]:
    """The cameras in the frame ``X' = scale R X + t`` (lenses unchanged).

    Parameters
    ----------
    cameras : sequence of Camera
    rotation : (3, 3) float
        ``R``, a rotation matrix.
    translation_m : (3,) float, m
        ``t``.
    scale : float
        ``s > 0``: lengths in the new frame are ``s`` times the old.

    Returns
    -------
    tuple of Camera
        Each sees the same images: a point ``X`` of the old frame projects as
        ``s R X + t`` does with the new camera.

    Examples
    --------
    >>> from calib import look_at_camera, project
    >>> cam = look_at_camera("A", position_m=(5, 0, 1), target_m=(0, 0, 1), image_size=(640, 480), focal_px=800)
    >>> R = Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix()
    >>> (new,) = transform_rig([cam], rotation=R, translation_m=[1, 2, 3], scale=2.0)
    >>> X = np.array([[0.5, 0.2, 1.1]])
    >>> bool(np.allclose(project(X, cam), project(2 * X @ R.T + [1, 2, 3], new)))
    True
    """
    R = np.asarray(rotation, float)
    if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise ValueError(f"rotation: expected a 3x3 rotation matrix, got {R.tolist()}")
    t = np.asarray(translation_m, float).ravel()
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise ValueError(f"translation_m: expected 3 finite numbers, got {translation_m!r}")
    s = float(scale)
    if not np.isfinite(s) or s <= 0:
        raise ValueError(f"scale: expected a positive number, got {scale!r}")
    out = []
    for cam in cameras:
        cam = check_camera(cam, "cameras")
        Rc = cam.R @ R.T
        tc = s * cam.t - Rc @ t
        out.append(cam.replace(rvec=tuple(Rotation.from_matrix(Rc).as_rotvec()), tvec_m=tuple(tc)))
    return tuple(out)


def floor_frame(origin_m, x_point_m, plane_point_m, *, up_towards_m) -> tuple[np.ndarray, np.ndarray]:
    """The frame of three floor points: ``(R, t)`` with ``X_floor = R X + t``.

    Parameters
    ----------
    origin_m : (3,) float, m
        The new origin, on the floor.
    x_point_m : (3,) float, m
        A floor point in the new ``+x`` direction from the origin.
    plane_point_m : (3,) float, m
        A third floor point, off the line of the first two.
    up_towards_m : (3,) float, m
        A point above the floor (e.g. the cameras' mean centre): ``+z`` points
        to its side.

    Returns
    -------
    R : (3, 3) float
    t : (3,) float, m

    Raises
    ------
    CalibrationError
        Coincident or collinear points, or ``up_towards_m`` on the floor.

    Examples
    --------
    >>> R, t = floor_frame([1, 1, 0], [2, 1, 0], [1, 3, 0], up_towards_m=[0, 0, 5])
    >>> np.round(R @ [2, 1, 0] + t, 9).tolist(), np.round(R @ [0, 0, 5] + t, 9).tolist()
    ([1.0, 0.0, 0.0], [-1.0, -1.0, 5.0])
    """
    o, a, b, up = (np.asarray(v, float).ravel() for v in (origin_m, x_point_m, plane_point_m, up_towards_m))
    if any(v.shape != (3,) or not np.all(np.isfinite(v)) for v in (o, a, b, up)):
        raise CalibrationError("floor points: expected three finite 3-D points and a point above the floor")
    ex = a - o
    if np.linalg.norm(ex) < 1e-9:
        raise CalibrationError("floor points: the origin and the x point coincide")
    ex /= np.linalg.norm(ex)
    n = np.cross(ex, b - o)
    if np.linalg.norm(n) < 1e-6 * np.linalg.norm(b - o):
        raise CalibrationError("floor points: the three floor points lie on a line (the floor's tilt is undetermined)")
    n /= np.linalg.norm(n)
    side = float(n @ (up - o))
    if abs(side) < 1e-9:
        raise CalibrationError("floor points: the point that says where up is lies on the floor")
    ez = n if side > 0 else -n
    ey = np.cross(ez, ex)
    R = np.vstack([ex, ey, ez])
    return R, -R @ o
