"""Bundle adjustment: all cameras and the tracked landmark points jointly, the gauge fixed by control points.

:func:`bundle_adjust` minimises the reprojection error of

* free 3-D points (tracked landmarks, one point per frame and landmark) seen
  in two or more cameras, and
* control points of known position (these fix the world frame and the
  scale: the gauge),

over every camera's pose and, optionally, its focal length and ``k1``. The
engine is ``scipy.optimize.least_squares`` (trust-region reflective) with a
sparse Jacobian pattern (each residual depends on one camera and at most one
point) and a robust loss (``soft_l1`` with ``f_scale_px``) against tracking
blunders. ``engine="pycolmap"`` hands the same problem to COLMAP's Ceres
bundle adjuster (``calib.bundle_colmap``: one image per camera, the
control points as constant 3-D points, which fix the gauge). Free points start from a linear N-view triangulation
with the starting cameras unless given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix

from .calibrate_points import CalibrationError
from .camera import Camera, project
from .geometry import triangulate_linear

__all__ = ["BundleResult", "bundle_adjust"]


@dataclass(frozen=True)
class BundleResult:
    """Cameras and points after bundle adjustment, with reprojection errors before and after.

    Parameters
    ----------
    cameras : tuple of Camera
        In the order given.
    points_m : (M, 3) float, m
        Refined free points (NaN where seen by fewer than two cameras).
    rms_before_px, rms_after_px : (C,) float, px
        Per-camera RMS reprojection error (free points and control points).
    n_observations : (C,) int
    converged : bool
    """

    cameras: tuple[Camera, ...]
    points_m: np.ndarray
    rms_before_px: np.ndarray
    rms_after_px: np.ndarray
    n_observations: np.ndarray
    converged: bool


def _camera_params(cam: Camera, refine_focal: bool, refine_k1: bool) -> np.ndarray:
    p = list(cam.rvec) + list(cam.tvec_m)
    if refine_focal:
        p.append(1.0)
    if refine_k1:
        p.append(cam.dist12[0])
    return np.asarray(p, float)


def _camera_from(cam: Camera, p: np.ndarray, refine_focal: bool, refine_k1: bool) -> Camera:
    i = 6
    fx, fy = cam.fx_px, cam.fy_px
    if refine_focal:
        fx, fy = fx * p[i], fy * p[i]
        i += 1
    dist = cam.dist
    if refine_k1:
        d = list(cam.dist) if cam.dist else [0.0] * 5
        d[0] = p[i]
        dist = tuple(d)
    return cam.replace(fx_px=float(fx), fy_px=float(fy), dist=dist, rvec=tuple(p[:3]), tvec_m=tuple(p[3:6]))


def bundle_adjust(
    cameras,
    observations_px,
    *,
    control_points_m,
    control_px,
    points_m=None,
    refine_focal: bool = False,
    refine_k1: bool = False,
    f_scale_px: float = 2.0,
    max_nfev: int = 200,
    engine: str = "scipy",
) -> BundleResult:
    """Refine all cameras and the free points on their reprojection error.

    Parameters
    ----------
    cameras : sequence of Camera
        Starting cameras (e.g. from :func:`calib.calibrate_dlt`).
    observations_px : (C, M, 2) float, px
        Distorted image positions of ``M`` free points (e.g. every landmark
        in every frame), NaN where not seen.
    control_points_m : (P, 3) float, m
        Known points that fix the gauge (world frame and scale); at least 3
        must be seen by every camera.
    control_px : (C, P, 2) float, px
        Their clicks, NaN where not clicked.
    points_m : (M, 3) float, m, optional
        Starting free points; triangulated from the starting cameras if None.
    refine_focal, refine_k1 : bool
        Also refine each camera's focal length (one scale of ``fx, fy``) and ``k1``.
    f_scale_px : float, px
        Soft-l1 loss scale: residuals beyond it weigh as their absolute value.
    max_nfev : int
        Most residual evaluations (scipy) or iterations (pycolmap).
    engine : {"scipy", "pycolmap"}
        ``scipy.optimize.least_squares`` (trust-region reflective, sparse
        Jacobian), or COLMAP's Ceres bundle adjuster through pycolmap with
        the control points as constant 3-D points (``calib.bundle_colmap``;
        ``refine_k1`` then refines all distortion parameters of the COLMAP
        model, ``k`` alone for square-pixel ``k1`` cameras).

    Returns
    -------
    BundleResult

    Raises
    ------
    CalibrationError
        Shapes that do not match, or a camera with fewer than 3 control points
        (the gauge would float).
    """
    if engine not in ("scipy", "pycolmap"):
        raise CalibrationError(f"engine: expected 'scipy' or 'pycolmap', got {engine!r}")
    cams = tuple(cameras)
    if not cams or not all(isinstance(c, Camera) for c in cams):
        raise TypeError("cameras: expected a non-empty sequence of calib.Camera")
    C = len(cams)
    obs = np.asarray(observations_px, float)
    if obs.ndim != 3 or obs.shape[0] != C or obs.shape[2] != 2:
        raise CalibrationError(f"observations_px: expected shape ({C}, M, 2), got {obs.shape}")
    Xc = np.asarray(control_points_m, float).reshape(-1, 3)
    cpx = np.asarray(control_px, float)
    if cpx.shape != (C, len(Xc), 2):
        raise CalibrationError(f"control_px: expected shape ({C}, {len(Xc)}, 2), got {cpx.shape}")
    seen_cp = np.all(np.isfinite(cpx), axis=-1)
    for c, cam in enumerate(cams):
        if seen_cp[c].sum() < 3:
            raise CalibrationError(
                f"camera {cam.name!r}: {int(seen_cp[c].sum())} control points clicked; bundle adjustment needs at "
                "least 3 per camera to fix the world frame and scale"
            )
    M = obs.shape[1]
    X0 = triangulate_linear(obs, cams) if points_m is None else np.asarray(points_m, float).reshape(M, 3).copy()
    seen = np.all(np.isfinite(obs), axis=-1) & np.all(np.isfinite(X0), axis=-1)[None]
    free = np.nonzero(seen.sum(axis=0) >= 2)[0]
    seen[:, np.setdiff1d(np.arange(M), free)] = False
    pidx = -np.ones(M, int)
    pidx[free] = np.arange(len(free))
    ncp = 6 + int(refine_focal) + int(refine_k1)
    p0 = np.concatenate([np.concatenate([_camera_params(c, refine_focal, refine_k1) for c in cams]),
                         X0[free].ravel()])
    obs_c, obs_m = np.nonzero(seen)
    cp_c, cp_p = np.nonzero(seen_cp)

    def unpack(p):
        cs = [_camera_from(cams[c], p[c * ncp:(c + 1) * ncp], refine_focal, refine_k1) for c in range(C)]
        return cs, p[C * ncp:].reshape(-1, 3)

    def residuals(p):
        return _residuals_of(*unpack(p))

    def _residuals_of(cs, X):
        r1 = np.empty((len(obs_c), 2))
        r2 = np.empty((len(cp_c), 2))
        for c in range(C):
            k = obs_c == c
            r1[k] = project(X[pidx[obs_m[k]]], cs[c]) - obs[c, obs_m[k]]
            k = cp_c == c
            r2[k] = project(Xc[cp_p[k]], cs[c]) - cpx[c, cp_p[k]]
        return np.nan_to_num(np.concatenate([r1.ravel(), r2.ravel()]), nan=1e6)

    n_res = 2 * (len(obs_c) + len(cp_c))
    J = lil_matrix((n_res, len(p0)), dtype=int)
    for i, (c, m) in enumerate(zip(obs_c, obs_m)):
        rows = [2 * i, 2 * i + 1]
        for r in rows:
            J[r, c * ncp:(c + 1) * ncp] = 1
            J[r, C * ncp + 3 * pidx[m]:C * ncp + 3 * pidx[m] + 3] = 1
    base = 2 * len(obs_c)
    for i, c in enumerate(cp_c):
        for r in (base + 2 * i, base + 2 * i + 1):
            J[r, c * ncp:(c + 1) * ncp] = 1

    def per_camera_rms(p):
        r = residuals(p)
        return _rms_split(r)

    def _rms_split(r):
        e1 = np.hypot(r[0:base:2], r[1:base:2])
        e2 = np.hypot(r[base::2], r[base + 1::2])
        out = np.empty(C)
        for c in range(C):
            e = np.concatenate([e1[obs_c == c], e2[cp_c == c]])
            out[c] = np.sqrt(np.mean(e**2)) if e.size else np.nan
        return out

    before = per_camera_rms(p0)
    n_obs = np.array([int((obs_c == c).sum() + (cp_c == c).sum()) for c in range(C)])
    if engine == "pycolmap":
        from .bundle_colmap import colmap_bundle

        cs, X, ok = colmap_bundle(cams, np.where(seen[..., None], obs, np.nan), X0, free, Xc,
                                  np.where(seen_cp[..., None], cpx, np.nan), refine_focal=refine_focal,
                                  refine_k1=refine_k1, f_scale_px=float(f_scale_px), max_iterations=max_nfev)
        pts = np.full((M, 3), np.nan)
        pts[free] = X
        return BundleResult(tuple(cs), pts, before, _rms_split(_residuals_of(cs, X)), n_obs, ok)
    sol = least_squares(residuals, p0, jac_sparsity=J.tocsr(), method="trf", loss="soft_l1",
                        f_scale=float(f_scale_px), x_scale="jac", max_nfev=max_nfev)
    cs, X = unpack(sol.x)
    pts = np.full((M, 3), np.nan)
    pts[free] = X
    return BundleResult(tuple(cs), pts, before, per_camera_rms(sol.x), n_obs, bool(sol.success))
