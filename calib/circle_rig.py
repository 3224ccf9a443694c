"""Several cameras posed on one throwing circle: the two-fold ambiguity and the azimuths from shared points.

One camera sees the circle's rim as an ellipse, which fixes the ground
plane, the centre and the scale up to two things (:func:`calib.circle_pose`):
the two-fold ambiguity (two planes through the centre cut the viewing cone
in circles) and the azimuth (a circle has none). With two or more cameras
that also see some common points (control points whose positions are not
surveyed, tracked landmarks), both are found:

* every camera's two branches are posed on the circle (:func:`calib.circle_pose`
  with ``branch=0`` and ``1``), each in its own frame: origin at the centre,
  ``z`` up, ``x`` along the horizontal projection of its optical axis;
* all cameras share the circle, hence the ground plane, its centre and the
  scale; what is left of camera ``c``'s pose in the first camera's frame is
  one angle, the rotation ``theta_c`` about the vertical through the centre;
* for each branch of the first camera, each branch of camera ``c`` and each
  ``theta_c`` (a 2 deg grid, then a bounded 1-D minimisation), the common
  points are triangulated from the two cameras (linear, on undistorted
  normalised coordinates) and reprojected; the RMS reprojection error (ideal pixels) (each point's error capped at
  ``cap_px`` against blunders) scores the choice. With the wrong branch of
  either camera the rays of a point do not meet (the two cameras disagree
  on where the ground is), so the error is many pixels; with the right
  ones it is the click noise;
* the first camera's branch is the one with the smaller sum over the other
  cameras of their best scores.

The world frame is the first camera's circle frame, so the cameras come out
related to one another (up to the circle's own uncertainty); the vertical
hint is not used (:class:`CircleRig` says where it would have chosen
otherwise).

**How well.** The branch decision is clear-cut (wrong branches leave many
pixels). The azimuth is weaker for distant cameras and a small scene: turning
a camera 20 m away by 1 deg about the centre moves points 1.5 m from the
centre by only ~0.3 px relative to the centre, so 18 common points clicked at
0.5 px leave ~0.5-1 deg (a bundle adjustment with the tracked landmarks is
the place to tighten it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from .calibrate_points import CalibrationError
from .camera import Camera, undistort_points
from .circle import CirclePose, circle_pose

__all__ = ["CircleRig", "circle_rig"]


@dataclass(frozen=True)
class CircleRig:
    """Cameras posed on one circle, in the first camera's circle frame.

    Parameters
    ----------
    cameras : tuple of Camera
        In the order given; world origin at the circle centre, ``z`` up, ``x``
        along the first camera's optical axis projected on the ground.
    poses : tuple of CirclePose
        The chosen branch of each camera, in its own frame.
    azimuth_deg : (C,) float, deg
        Rotation about the vertical of each camera's own frame into the first
        camera's (0 for the first).
    rms_px : (C,) float, px
        RMS reprojection error (ideal pixels) of the common points of camera ``c`` and the
        first camera, triangulated from both (NaN for the first).
    branch_rms_px : (C, 2, 2) float, px
        The best RMS for each choice ``[c, branch of the first, branch of c]``
        (NaN for ``c = 0``).
    hint_agrees : (C,) bool
        Whether the vertical hint of :func:`calib.circle_pose` picks the same
        branch.
    margin : float
        The second-best total score over the best (>> 1: a clear decision).
    azimuth_sigma_deg : (C,) float, deg
        The fit's own expected error of each camera's azimuth (NaN for the
        first): ``2 s^2 / S''`` with ``S(theta)`` the sum of squared
        reprojection errors of the common points and ``s^2 = S / (N - 1)``
        (``4N`` coordinates, ``3N`` point coordinates and the angle fitted).
    """

    cameras: tuple[Camera, ...]
    poses: tuple[CirclePose, ...]
    azimuth_deg: np.ndarray
    rms_px: np.ndarray
    branch_rms_px: np.ndarray
    hint_agrees: np.ndarray
    margin: float
    azimuth_sigma_deg: np.ndarray | None = None


def _turned(cam: Camera, theta: float) -> Camera:
    """The camera with its world frame turned by ``theta`` about z (X_new = Rz(theta) X_old)."""
    Rz = Rotation.from_rotvec([0.0, 0.0, theta])
    rot = Rotation.from_rotvec(np.asarray(cam.rvec, float)) * Rz.inv()
    return cam.replace(rvec=tuple(rot.as_rotvec()))


def _normalised(points_px: np.ndarray, cam: Camera) -> np.ndarray:
    ideal = undistort_points(points_px, cam)
    return np.c_[(ideal[:, 0] - cam.cx_px) / cam.fx_px, (ideal[:, 1] - cam.cy_px) / cam.fy_px]


def _score(ref: Camera, cam: Camera, xn: tuple, cap_px: float) -> float:
    """RMS reprojection error (ideal px) of the points triangulated from normalised coordinates ``xn``."""
    Ps = [np.hstack([c.R, c.t[:, None]]) for c in (ref, cam)]
    A = np.concatenate([xn[k][:, [0]][:, :, None] * Ps[k][2][None, None, :] - Ps[k][0][None, None, :]
                        for k in (0, 1)] + [xn[k][:, [1]][:, :, None] * Ps[k][2][None, None, :] - Ps[k][1][None, None, :]
                                            for k in (0, 1)], axis=1)
    X = np.linalg.svd(A)[2][:, -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        X = X[:, :3] / X[:, 3:4]
    errs = []
    for k, c in enumerate((ref, cam)):
        pc = X @ c.R.T + c.t
        with np.errstate(divide="ignore", invalid="ignore"):
            proj = pc[:, :2] / pc[:, 2:3]
        e = np.linalg.norm(proj - xn[k], axis=1) * c.fx_px
        errs.append(np.where(pc[:, 2] > 0, e, np.inf))
    e = np.concatenate(errs)
    e = np.where(np.isfinite(e), np.minimum(e, cap_px), cap_px)
    return float(np.sqrt(np.mean(e**2)))


def _azimuth_sigma_deg(ref: Camera, cam: Camera, xn: tuple, cap_px: float, theta: float) -> float:
    """Expected error of the azimuth from the curvature of the sum of squares at its minimum (deg)."""
    n = len(xn[0])
    if n < 2:
        return math.nan
    h = 1e-4
    S = [2 * n * _score(ref, _turned(cam, theta + k * h), xn, cap_px) ** 2 for k in (-1, 0, 1)]
    curv = (S[0] - 2 * S[1] + S[2]) / h**2
    if not curv > 0:
        return math.nan
    return math.degrees(math.sqrt(2.0 * (S[1] / (n - 1)) / curv))


def _best_azimuth(ref: Camera, cam: Camera, xn: tuple, cap_px: float):
    grid = np.deg2rad(np.arange(0.0, 360.0, 2.0))
    scores = np.array([_score(ref, _turned(cam, t), xn, cap_px) for t in grid])
    t0 = grid[int(np.argmin(scores))]
    sol = minimize_scalar(lambda t: _score(ref, _turned(cam, t), xn, cap_px),
                          bounds=(t0 - math.radians(2.5), t0 + math.radians(2.5)), method="bounded",
                          options={"xatol": 1e-7})
    if sol.fun <= scores.min():
        return float(sol.x), float(sol.fun)
    return float(t0), float(scores.min())


def circle_rig(
    rims_px,
    intrinsics,
    common_px,
    *,
    diameter_m: float = 2.135,
    min_common: int = 4,
    cap_px: float = 20.0,
) -> CircleRig:
    """Pose several cameras on one throwing circle, the ambiguity and azimuths resolved by common points.

    Parameters
    ----------
    rims_px : sequence of (M_c, 2) float, px
        Rim points of each camera (clicks or :func:`calib.find_rim_edges`).
    intrinsics : sequence of Camera
        Each camera's intrinsics and distortion (poses ignored), same order.
    common_px : (C, N, 2) float, px
        Distorted image positions of N points seen by several cameras (NaN
        where not seen); the first camera must share at least ``min_common``
        of them with every other camera, and most should be off the ground.
    diameter_m : float, m
    min_common : int
        Fewest points the first camera must share with each other camera.
    cap_px : float, px
        Each point's reprojection error counts at most this much.

    Returns
    -------
    CircleRig

    Raises
    ------
    CalibrationError
        Fewer than two cameras, mismatched lengths or shapes, too few common
        points (naming the camera), or a circle pose that fails.

    Examples
    --------
    >>> from calib import look_at_camera, project
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 0.5), image_size=(1024, 768), focal_px=1600,
    ...                        roll_deg=180) for n, p in (("A", (0, -9, 3)), ("B", (9, 0, 3)))]
    >>> t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    >>> rims = [project(np.c_[1.0675 * np.cos(t), 1.0675 * np.sin(t), 0 * t], c) for c in cams]
    >>> X = np.random.default_rng(0).uniform([-1, -1, 0], [1, 1, 2], (10, 3))
    >>> rig = circle_rig(rims, [c.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0)) for c in cams],
    ...                  np.stack([project(X, c) for c in cams]))
    >>> rig.hint_agrees.tolist(), round(float(rig.azimuth_deg[1]), 3), float(rig.rms_px[1]) < 1e-6
    ([False, False], 90.0, True)
    """
    rims = list(rims_px)
    intr = list(intrinsics)
    if len(rims) != len(intr):
        raise CalibrationError(f"rims_px, intrinsics: expected one per camera, got {len(rims)} and {len(intr)}")
    C = len(intr)
    if C < 2:
        raise CalibrationError(f"intrinsics: circle_rig needs at least 2 cameras, got {C} (use calib.circle_pose)")
    if not all(isinstance(c, Camera) for c in intr):
        raise TypeError("intrinsics: expected a sequence of calib.Camera")
    common = np.asarray(common_px, float)
    if common.ndim != 3 or common.shape[0] != C or common.shape[2] != 2:
        raise CalibrationError(f"common_px: expected shape ({C}, N, 2) in pixels, got {common.shape}")
    seen = np.all(np.isfinite(common), axis=-1)
    shared = []
    for c in range(1, C):
        k = seen[0] & seen[c]
        if k.sum() < min_common:
            raise CalibrationError(
                f"camera {intr[c].name!r}: {int(k.sum())} points in common with camera {intr[0].name!r}, need "
                f"{min_common} (click the same points in both, or track landmarks first)"
            )
        shared.append(k)
    poses = [[circle_pose(r, cam, diameter_m=diameter_m, branch=b) for b in (0, 1)] for r, cam in zip(rims, intr)]
    hint = [circle_pose(r, cam, diameter_m=diameter_m, refine=False).branch for r, cam in zip(rims, intr)]
    table = np.full((C, 2, 2), np.nan)
    theta = np.zeros((C, 2, 2))
    for c in range(1, C):
        pts = common[[0, c]][:, shared[c - 1]]
        xn = (_normalised(pts[0], intr[0]), _normalised(pts[1], intr[c]))
        for b0 in (0, 1):
            for bc in (0, 1):
                theta[c, b0, bc], table[c, b0, bc] = _best_azimuth(poses[0][b0].camera, poses[c][bc].camera,
                                                                   xn, float(cap_px))
    best_c = np.nanargmin(table[1:], axis=2)  # (C-1, 2): the best branch of c for each branch of the first
    totals = np.array([sum(table[c, b0, best_c[c - 1, b0]] for c in range(1, C)) for b0 in (0, 1)])
    b0 = int(np.argmin(totals))
    branches = [b0] + [int(best_c[c - 1, b0]) for c in range(1, C)]
    az = np.array([0.0] + [theta[c, b0, branches[c]] for c in range(1, C)])
    cams = tuple(_turned(poses[c][branches[c]].camera, az[c]) for c in range(C))
    rms = np.array([np.nan] + [table[c, b0, branches[c]] for c in range(1, C)])
    # the decision's margin: the best alternative choice of any one camera's branch
    alts = [totals[1 - b0]] + [totals[b0] - table[c, b0, branches[c]] + table[c, b0, 1 - branches[c]]
                               for c in range(1, C)]
    margin = float(min(alts) / totals[b0]) if totals[b0] > 0 else math.inf
    chosen = tuple(poses[c][branches[c]] for c in range(C))
    sig = [math.nan]
    for c in range(1, C):
        pts = common[[0, c]][:, shared[c - 1]]
        xn = (_normalised(pts[0], intr[0]), _normalised(pts[1], intr[c]))
        sig.append(_azimuth_sigma_deg(poses[0][b0].camera, poses[c][branches[c]].camera, xn, float(cap_px), az[c]))
    return CircleRig(cams, chosen, np.degrees(np.angle(np.exp(1j * az))), rms, table,
                     np.array([hint[c] == branches[c] for c in range(C)]), margin, np.array(sig))
