"""Bundle adjustment of a camera rig: poses and lenses of several cameras, free points and rigid boards.

:func:`adjust_rig` minimises the reprojection error of

* **free points** -- 3-D points of unknown position seen by two or more
  cameras (a wand's ends in every frame, tracked landmarks), and
* **boards** -- a rigid set of points of known shape (a calibration board's
  corners, in its own frame) in an unknown pose per frame,

over every camera's pose (but those held: the gauge) and what
:class:`LensModel` frees of its lens: one focal length (or ``fx`` and
``fy``), the principal point, distortion coefficients. The solver is
``scipy.optimize.least_squares`` (trust-region reflective) with a sparse
Jacobian pattern (each residual depends on one camera and one point or one
board pose) and a robust loss per image coordinate (``soft_l1`` with
``f_scale_px``: residuals beyond it weigh as their absolute value, so a
mis-detected corner or a tracking blunder does not pull the cameras).

**Gauge.** Reprojection errors do not change when the whole scene is moved,
turned or (without a board) scaled. The poses of ``fixed_cameras`` are held
(camera 0 by default: 6 degrees of freedom); a board of known size fixes the
scale; without one, ``hold_scale`` keeps the distance between the first
held camera and the camera farthest from it at its starting value (one
quadratic residual, outside the robust loss). The callers move the result
into the world frame they want (``calib.transform_rig``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import coo_matrix
from scipy.spatial.transform import Rotation

from .calibrate_points import CalibrationError
from .camera import Camera, check_camera, project
from .lens import DISTORTION_MODELS

__all__ = ["LensModel", "FIXED_LENS", "RigAdjustment", "adjust_rig"]

#: Residual given to a point behind a camera (px): large, finite, so the robust loss grades it linearly.
_BEHIND_PX = 1e4
#: Relative change of the cost that ends an adjustment (the last iterations of the inexact trust-region steps
#: change sub-micro-pixel figures only).
_FTOL = 1e-6
#: Weight of the scale residual: one part in a million of the scale weighs as 0.01 px.
_SCALE_WEIGHT = 1e4


@dataclass(frozen=True)
class LensModel:
    """What a rig adjustment estimates of one camera's lens.

    Parameters
    ----------
    distortion : str or None
        None: the camera's coefficients are held. Otherwise a key of
        :data:`calib.DISTORTION_MODELS` (``"none"``, ``"k1"``, ``"k1k2"``,
        ``"k1k2p"``, ``"k1k2pk3"``): those coefficients are estimated, the
        others of ``k1, k2, p1, p2, k3`` are zero.
    focal : bool
        Estimate the focal length.
    square_pixels : bool
        With ``focal``: one scale for ``fx`` and ``fy`` (their ratio held),
        else two.
    principal_point : bool
        Estimate ``cx, cy``.

    Examples
    --------
    >>> LensModel("k1k2", focal=True).n_params
    3
    """

    distortion: str | None = None
    focal: bool = False
    square_pixels: bool = True
    principal_point: bool = False

    def __post_init__(self):
        if self.distortion is not None and self.distortion not in DISTORTION_MODELS:
            raise ValueError(f"distortion: expected None or one of {', '.join(DISTORTION_MODELS)}, "
                             f"got {self.distortion!r}")

    @property
    def coefficients(self) -> tuple[int, ...]:
        """Indices of the estimated coefficients in OpenCV's ``k1, k2, p1, p2, k3``."""
        return () if self.distortion is None else DISTORTION_MODELS[self.distortion]

    @property
    def n_params(self) -> int:
        """Number of lens parameters estimated."""
        return (0 if not self.focal else 1 if self.square_pixels else 2) + 2 * self.principal_point \
            + len(self.coefficients)


#: A lens held as it is (pose-only adjustment).
FIXED_LENS = LensModel()


@dataclass(frozen=True)
class RigAdjustment:
    """The result of :func:`adjust_rig`.

    Parameters
    ----------
    cameras : tuple of Camera
        In the order given, in the frame of the held cameras.
    points_m : (M, 3) float, m
        Free points (NaN where seen by too few cameras).
    board_poses : (F, 6) float
        Each frame's board pose, board to world: ``rvec`` (rad), ``tvec`` (m)
        with ``X_world = R X_board + t`` (NaN where the board was not used).
    point_residuals_px : (C, M, 2) float, px
        Projected minus observed, NaN where not observed or not used.
    board_residuals_px : (C, F, N, 2) float, px
    success : bool
        The solver's convergence flag.
    n_evaluations : int
    """

    cameras: tuple[Camera, ...]
    points_m: np.ndarray
    board_poses: np.ndarray
    point_residuals_px: np.ndarray
    board_residuals_px: np.ndarray
    success: bool
    n_evaluations: int

    def camera_rms_px(self) -> np.ndarray:
        """(C,) float, px: each camera's RMS reprojection error over everything it observed."""
        out = []
        for c in range(len(self.cameras)):
            e = np.concatenate([self.point_residuals_px[c].reshape(-1, 2), self.board_residuals_px[c].reshape(-1, 2)])
            e = e[np.all(np.isfinite(e), axis=1)]
            out.append(float(np.sqrt(np.mean(np.sum(e**2, axis=1)))) if len(e) else np.nan)
        return np.array(out)


class _Layout:
    """Where each camera's, point's and board pose's parameters sit in the parameter vector."""

    def __init__(self, cams, lenses, fixed, free_points, free_frames):
        self.cams, self.lenses = cams, lenses
        self.pose_free = [c not in fixed for c in range(len(cams))]
        sizes = [6 * free + lens.n_params for free, lens in zip(self.pose_free, lenses)]
        self.cam_start = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        self.n_cam = int(self.cam_start[-1])
        self.free_points = free_points
        self.free_frames = free_frames
        self.pt_start = self.n_cam
        self.fr_start = self.n_cam + 3 * len(free_points)
        self.n = self.fr_start + 6 * len(free_frames)

    def camera_vector(self, c: int) -> np.ndarray:
        cam, lens = self.cams[c], self.lenses[c]
        p = list(cam.rvec) + list(cam.tvec_m) if self.pose_free[c] else []
        if lens.focal:
            p += [1.0] if lens.square_pixels else [1.0, 1.0]
        if lens.principal_point:
            p += [cam.cx_px, cam.cy_px]
        d = cam.dist12
        p += [d[i] for i in lens.coefficients]
        return np.asarray(p, float)

    def camera(self, c: int, p: np.ndarray) -> Camera:
        cam, lens = self.cams[c], self.lenses[c]
        q = p[self.cam_start[c]:self.cam_start[c + 1]]
        i = 0
        changes = {}
        if self.pose_free[c]:
            changes["rvec"], changes["tvec_m"] = tuple(q[:3]), tuple(q[3:6])
            i = 6
        if lens.focal:
            sx = q[i]
            sy = q[i] if lens.square_pixels else q[i + 1]
            i += 1 if lens.square_pixels else 2
            changes["fx_px"], changes["fy_px"] = float(cam.fx_px * sx), float(cam.fy_px * sy)
        if lens.principal_point:
            changes["cx_px"], changes["cy_px"] = float(q[i]), float(q[i + 1])
            i += 2
        if lens.distortion is not None:
            d = np.zeros(5)
            d[list(lens.coefficients)] = q[i:i + len(lens.coefficients)]
            changes["dist"] = tuple(d) if lens.coefficients else ()
        return cam.replace(**changes) if changes else cam


def _as_camera_list(cameras) -> list[Camera]:
    try:
        cams = [check_camera(c) for c in cameras]
    except TypeError:
        raise TypeError("cameras: expected a sequence of calib.Camera") from None
    if not cams:
        raise CalibrationError("cameras: expected at least one camera, got none")
    return cams


def adjust_rig(
    cameras,
    *,
    points_px=None,
    points_m=None,
    boards_px=None,
    board_points_m=None,
    board_poses=None,
    lenses=None,
    fixed_cameras=(0,),
    hold_scale: bool = False,
    f_scale_px: float = 1.0,
    max_nfev: int = 100,
    min_views: int = 2,
) -> RigAdjustment:
    """Refine a rig's cameras with free points and/or boards on their reprojection error.

    Parameters
    ----------
    cameras : sequence of Camera, length C
        Starting cameras (poses in one frame, intrinsics and distortion).
    points_px : (C, M, 2) float, px, optional
        Distorted image positions of ``M`` free points, NaN where not seen.
    points_m : (M, 3) float, m
        Their starting positions (required with ``points_px``); a point seen by
        fewer than ``min_views`` cameras, or with a NaN start, is left out.
    boards_px : (C, F, N, 2) float, px, optional
        Distorted image positions of the ``N`` board points in ``F`` frames,
        NaN where not seen.
    board_points_m : (N, 3) float, m
        The board points in the board's frame.
    board_poses : (F, 6) float
        Starting board poses (board to world ``rvec, tvec``); a frame with a
        NaN pose is left out.
    lenses : sequence of LensModel, optional
        What to estimate of each camera's lens (default: nothing, poses only).
    fixed_cameras : sequence of int
        Cameras whose poses are held (the gauge; may be empty when boards are
        held in another way by the caller).
    hold_scale : bool
        Keep the distance between the first held camera and the farthest
        camera (for free points without a board).
    f_scale_px : float, px
        Soft-l1 loss scale.
    max_nfev : int
        Most residual evaluations (beyond those of the numerical Jacobian).
    min_views : int
        Fewest cameras a free point must be seen by.

    Returns
    -------
    RigAdjustment

    Raises
    ------
    CalibrationError
        Shapes that do not fit the cameras, nothing to adjust, or a held
        camera index out of range.

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(640, 480), focal_px=800)
    ...         for n, p in (("A", (6, 0, 1.5)), ("B", (0, 6, 1.5)), ("C", (-4, -4, 2.0)))]
    >>> X = np.random.default_rng(0).uniform(-1, 1, (40, 3)) + [0, 0, 1]
    >>> obs = np.stack([project(X, c) for c in cams])
    >>> moved = [cams[0], cams[1].replace(tvec_m=tuple(cams[1].t + 0.02)), cams[2]]
    >>> fit = adjust_rig(moved, points_px=obs, points_m=X + 0.01, hold_scale=True)
    >>> bool(np.all(fit.camera_rms_px() < 1e-6))
    True
    """
    cams = _as_camera_list(cameras)
    C = len(cams)
    lenses = [FIXED_LENS] * C if lenses is None else list(lenses)
    if len(lenses) != C or not all(isinstance(m, LensModel) for m in lenses):
        raise TypeError(f"lenses: expected {C} calib.LensModel, one per camera")
    fixed = sorted({int(c) for c in fixed_cameras})
    if any(not 0 <= c < C for c in fixed):
        raise CalibrationError(f"fixed_cameras: expected indices 0..{C - 1}, got {list(fixed_cameras)}")
    if not f_scale_px > 0:
        raise CalibrationError(f"f_scale_px: expected a positive loss scale in px, got {f_scale_px!r}")
    # -- free points
    if points_px is not None:
        obs = np.asarray(points_px, float)
        if obs.ndim != 3 or obs.shape[0] != C or obs.shape[2] != 2:
            raise CalibrationError(f"points_px: expected shape ({C}, M, 2), got {obs.shape}")
        if points_m is None:
            raise CalibrationError("points_m: expected starting positions (M, 3) with points_px")
        X0 = np.asarray(points_m, float)
        if X0.shape != (obs.shape[1], 3):
            raise CalibrationError(f"points_m: expected shape ({obs.shape[1]}, 3), got {X0.shape}")
    else:
        obs, X0 = np.zeros((C, 0, 2)), np.zeros((0, 3))
    seen = np.all(np.isfinite(obs), axis=-1) & np.all(np.isfinite(X0), axis=-1)[None]
    free_points = np.nonzero(seen.sum(axis=0) >= min_views)[0]
    seen[:, np.setdiff1d(np.arange(obs.shape[1]), free_points)] = False
    # -- boards
    if boards_px is not None:
        bpx = np.asarray(boards_px, float)
        if bpx.ndim != 4 or bpx.shape[0] != C or bpx.shape[3] != 2:
            raise CalibrationError(f"boards_px: expected shape ({C}, F, N, 2), got {bpx.shape}")
        obj = np.asarray(board_points_m, float)
        if obj.shape != (bpx.shape[2], 3):
            raise CalibrationError(f"board_points_m: expected shape ({bpx.shape[2]}, 3), got {obj.shape}")
        B0 = np.asarray(board_poses, float)
        if B0.shape != (bpx.shape[1], 6):
            raise CalibrationError(f"board_poses: expected shape ({bpx.shape[1]}, 6), got {B0.shape}")
    else:
        bpx, obj, B0 = np.zeros((C, 0, 0, 2)), np.zeros((0, 3)), np.zeros((0, 6))
    bseen = np.all(np.isfinite(bpx), axis=-1) & np.all(np.isfinite(B0), axis=-1)[None, :, None]
    free_frames = np.nonzero(bseen.any(axis=(0, 2)))[0]
    if not seen.any() and not bseen.any():
        raise CalibrationError("nothing to adjust: no point seen by enough cameras and no board seen")
    lay = _Layout(cams, lenses, fixed, free_points, free_frames)
    pslot = -np.ones(obs.shape[1], int)
    pslot[free_points] = np.arange(len(free_points))
    fslot = -np.ones(bpx.shape[1], int)
    fslot[free_frames] = np.arange(len(free_frames))
    p0 = np.concatenate([lay.camera_vector(c) for c in range(C)] + [X0[free_points].ravel(),
                                                                    B0[free_frames].ravel()])
    oc, om = np.nonzero(seen)
    bc, bf, bn = np.nonzero(bseen)
    obs_xy, b_xy = obs[oc, om], bpx[bc, bf, bn]
    by_cam = [(np.nonzero(oc == c)[0], np.nonzero(bc == c)[0]) for c in range(C)]
    n_pt, n_bd = len(oc), len(bc)
    scale_pair = None
    if hold_scale:
        ref = fixed[0] if fixed else 0
        d = [float(np.linalg.norm(c.center_m - cams[ref].center_m)) for c in cams]
        far = int(np.argmax(d))
        if d[far] <= 0:
            raise CalibrationError("hold_scale: the cameras are all at one place; there is no scale to hold")
        scale_pair = (ref, far, d[far])

    def unpack(p):
        cs = [lay.camera(c, p) for c in range(C)]
        X = p[lay.pt_start:lay.fr_start].reshape(-1, 3)
        B = p[lay.fr_start:].reshape(-1, 6)
        return cs, X, B

    def world_points(X, B):
        """World positions of every camera's observations, ``[(points, board corners), ...]``, and the frames'
        rotation matrices."""
        R = Rotation.from_rotvec(B[:, :3]).as_matrix() if len(B) else np.zeros((0, 3, 3))
        out = []
        for c in range(C):
            ki, kb = by_cam[c]
            s_ = fslot[bf[kb]]
            out.append((X[pslot[om[ki]]], np.einsum("kij,kj->ki", R[s_], obj[bn[kb]]) + B[s_, 3:]))
        return out, R

    def model(p):
        cs, X, B = unpack(p)
        r_pt = np.empty((n_pt, 2))
        r_bd = np.empty((n_bd, 2))
        pts, _ = world_points(X, B)
        for c in range(C):
            ki, kb = by_cam[c]
            if ki.size:
                r_pt[ki] = project(pts[c][0], cs[c]) - obs_xy[ki]
            if kb.size:
                r_bd[kb] = project(pts[c][1], cs[c]) - b_xy[kb]
        return cs, r_pt, r_bd

    def scale_residual(cs):
        i, j, d0 = scale_pair
        return _SCALE_WEIGHT * (np.linalg.norm(cs[j].center_m - cs[i].center_m) / d0 - 1.0)

    def residuals(p):
        cs, r_pt, r_bd = model(p)
        r = np.nan_to_num(np.concatenate([r_pt.ravel(), r_bd.ravel()]), nan=_BEHIND_PX)
        if scale_pair is not None:
            r = np.append(r, scale_residual(cs))
        return r

    n_res = 2 * (n_pt + n_bd) + (scale_pair is not None)
    if lay.n == 0:
        raise CalibrationError("nothing to adjust: every camera is held and there are no points or boards")
    n_reproj = 2 * (n_pt + n_bd)

    def jacobian(p):
        """The analytic Jacobian: ``cv2.projectPoints`` gives each observation's derivatives by the camera's pose
        and lens and by its world point; a board corner's world point moves with its frame's pose through
        ``cv2.Rodrigues``'s derivative."""
        cs, X, B = unpack(p)
        pts, _ = world_points(X, B)
        rows, cols, vals = [], [], []

        def put(r, c, v):
            rows.append(r.ravel())
            cols.append(c.ravel())
            vals.append(v.ravel())

        dR = np.stack([cv2.Rodrigues(b[:3])[1].reshape(3, 3, 3) for b in B]) if len(B) else np.zeros((0, 3, 3, 3))
        for c in range(C):
            ki, kb = by_cam[c]
            Xw = np.concatenate([pts[c][0], pts[c][1]])
            if not len(Xw):
                continue
            cam, lens = cs[c], lenses[c]
            d = np.asarray(cam.dist, float) if len(cam.dist) >= 5 else np.r_[cam.dist, np.zeros(5 - len(cam.dist))] \
                if cam.dist else np.zeros(5)
            _, J = cv2.projectPoints(Xw.reshape(-1, 1, 3), np.asarray(cam.rvec), np.asarray(cam.tvec_m), cam.K, d)
            J = J.reshape(len(Xw), 2, -1)
            res_rows = np.concatenate([2 * ki, 2 * (n_pt + kb)])[:, None] + np.arange(2)[None, :]  # (n, 2)
            start = lay.cam_start[c]
            blocks = []
            if lay.pose_free[c]:
                blocks.append(J[:, :, 0:6])
            if lens.focal:
                if lens.square_pixels:
                    blocks.append((J[:, :, 6] * fx0[c] + J[:, :, 7] * fy0[c])[..., None])
                else:
                    blocks.append(np.stack([J[:, :, 6] * fx0[c], J[:, :, 7] * fy0[c]], axis=-1))
            if lens.principal_point:
                blocks.append(J[:, :, 8:10])
            if lens.coefficients:
                blocks.append(J[:, :, [10 + i for i in lens.coefficients]])
            if blocks:
                Jc = np.concatenate(blocks, axis=-1)
                width = Jc.shape[-1]
                put(np.repeat(res_rows[..., None], width, axis=-1),
                    np.broadcast_to(start + np.arange(width), Jc.shape), Jc)
            dX = J[:, :, 3:6] @ cam.R  # (n, 2, 3): by the world point
            npt = len(ki)
            if npt:
                colp = lay.pt_start + 3 * pslot[om[ki]][:, None, None] + np.arange(3)[None, None, :]
                put(np.repeat(res_rows[:npt, :, None], 3, axis=-1), np.broadcast_to(colp, (npt, 2, 3)), dX[:npt])
            if len(kb):
                s_ = fslot[bf[kb]]
                q = obj[bn[kb]]
                dXdr = np.einsum("kjab,kb->kaj", dR[s_], q)  # (n, 3 xyz, 3 rvec components)
                Jr = np.einsum("kia,kaj->kij", dX[npt:], dXdr)
                Jf = np.concatenate([Jr, dX[npt:]], axis=-1)  # by the frame's rvec, tvec
                colf = lay.fr_start + 6 * s_[:, None, None] + np.arange(6)[None, None, :]
                put(np.repeat(res_rows[npt:, :, None], 6, axis=-1), np.broadcast_to(colf, (len(kb), 2, 6)), Jf)
        if scale_pair is not None:
            i, j, _ = scale_pair
            r0 = scale_residual(cs)
            for c in (i, j):
                width = lay.cam_start[c + 1] - lay.cam_start[c]
                for w in range(width):
                    q = p.copy()
                    q[lay.cam_start[c] + w] += 1e-7
                    put(np.array([n_res - 1]), np.array([lay.cam_start[c] + w]),
                        np.array([(scale_residual([lay.camera(k, q) for k in range(C)]) - r0) / 1e-7]))
        r_all = np.concatenate(rows) if rows else np.zeros(0, int)
        return coo_matrix((np.concatenate(vals), (r_all, np.concatenate(cols))), shape=(n_res, lay.n)).tocsr()

    fx0 = [c.fx_px for c in cams]
    fy0 = [c.fy_px for c in cams]

    def loss(z):
        # soft_l1 on the reprojection residuals, plain squares on the scale residual (scipy scales z by f_scale)
        out = np.empty((3, z.size))
        zz = z[:n_reproj]
        t = 1.0 + zz
        out[0, :n_reproj] = 2.0 * (np.sqrt(t) - 1.0)
        out[1, :n_reproj] = t ** -0.5
        out[2, :n_reproj] = -0.5 * t ** -1.5
        out[0, n_reproj:] = z[n_reproj:]
        out[1, n_reproj:] = 1.0
        out[2, n_reproj:] = 0.0
        return out

    sol = least_squares(residuals, p0, jac=jacobian, method="trf", loss=loss, f_scale=float(f_scale_px),
                        x_scale="jac", max_nfev=int(max_nfev), tr_solver="lsmr", ftol=_FTOL)
    cs, r_pt, r_bd = model(sol.x)
    _, X, B = unpack(sol.x)
    pts = np.full((obs.shape[1], 3), np.nan)
    pts[free_points] = X
    poses = np.full((bpx.shape[1], 6), np.nan)
    poses[free_frames] = B
    pres = np.full(obs.shape, np.nan)
    pres[oc, om] = r_pt
    bres = np.full(bpx.shape, np.nan)
    bres[bc, bf, bn] = r_bd
    return RigAdjustment(tuple(cs), pts, poses, pres, bres, bool(sol.success), int(sol.nfev))
