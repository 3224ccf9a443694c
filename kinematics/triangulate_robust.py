"""Triangulation with nonlinear refinement, outlier views, and 3-D covariance.

:func:`triangulate_robust` does, for every point at once (vectorised):

1. **Start**: the N-view linear solution (:func:`triangulate`).
2. **Refine**: Gauss-Newton (Levenberg-Marquardt damped) on the reprojection
   residuals weighted by each sample's ``sigma_px``, i.e. the
   maximum-likelihood point under independent Gaussian pixel noise, lens
   distortion included (Jacobians by forward differences of ``calib.project``).
3. **Test**: ``chi2 = sum_c |r_c|^2 / sigma_c^2`` has ``2 n - 3`` degrees of
   freedom for ``n`` views. If it exceeds the ``1 - alpha`` quantile and
   ``n >= 3``, each view is left out in turn and the subset with the lowest
   chi2 is kept; repeated while the test fails and at least three views
   remain. The threshold is thus scaled to each sample's own ``sigma_px``,
   not a fixed pixel count. A two-view point that fails is kept but marked
   inconsistent (two views cannot say which one is wrong).
4. **Covariance**: first-order propagation of the pixel sigmas,
   ``Sigma_X = (J^T W J)^-1`` with ``J`` the ``2n x 3`` projection Jacobian at
   the solution and ``W = diag(1 / sigma^2)``: the paper's ``delta f = sum
   E_i df/dx_i`` in its covariance (root-sum-square) form.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import stats

from calib import Camera, pixel_rays, project

from .triangulate import _check_views, _ray_gap, triangulate

__all__ = ["RobustTriangulation", "triangulate_robust"]

_STEP_M = 1e-6


@dataclass(frozen=True)
class RobustTriangulation:
    """Result of :func:`triangulate_robust` (``...`` the input's point shape).

    Attributes
    ----------
    points_m : (..., 3) float, m
    cov_m2 : (..., 3, 3) float, m²
        First-order covariance of ``points_m`` from the pixel sigmas.
    sigma_m : (...) float, m
        ``sqrt(trace(cov_m2))``: the expected 3-D RMS error.
    reproj_px : (...) float, px
        RMS reprojection distance over the views used.
    chi2 : (...) float
        ``sum |r|^2 / sigma^2`` over the views used.
    consistent : (...) bool
        The chi2 test passed (False also where not triangulated).
    n_cameras : (...) int
        Views that saw the point.
    n_used : (...) int
        Views kept after outlier rejection.
    ray_gap_m : (...) float, m
        Largest pairwise ray gap among the views used.
    residuals_px : (C, ...) float, px
        Reprojection distance in every view that saw the point (rejected
        views too, so a reviewer sees how far off they were).
    used : (C, ...) bool
    rejected : (C, ...) bool
        Seen but rejected as outliers.
    """

    points_m: np.ndarray
    cov_m2: np.ndarray
    sigma_m: np.ndarray
    reproj_px: np.ndarray
    chi2: np.ndarray
    consistent: np.ndarray
    n_cameras: np.ndarray
    n_used: np.ndarray
    ray_gap_m: np.ndarray
    residuals_px: np.ndarray
    used: np.ndarray
    rejected: np.ndarray

    def __post_init__(self):
        for name in self.__dataclass_fields__:
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


def _residuals_and_jacobian(X, obs, cams, use):
    """Residuals (C, N, 2) px and Jacobians (C, N, 2, 3) px/m of the views in ``use``."""
    C, N = use.shape
    r = np.zeros((C, N, 2))
    J = np.zeros((C, N, 2, 3))
    for c, cam in enumerate(cams):
        m = use[c]
        if not m.any():
            continue
        x = X[m]
        p0 = project(x, cam)
        r[c, m] = p0 - obs[c, m]
        for k in range(3):
            dx = x.copy()
            dx[:, k] += _STEP_M
            J[c, m, :, k] = (project(dx, cam) - p0) / _STEP_M
    bad = ~np.isfinite(r).all(axis=-1) & use  # behind a camera
    r[~use] = 0.0
    J[~use] = 0.0
    r[bad] = 0.0
    J[bad] = 0.0
    return r, J, bad


def _refine(X0, obs, cams, use, sigma, iterations: int = 8):
    """Weighted Gauss-Newton with LM damping, all points at once."""
    X = X0.copy()
    w = np.where(use, 1.0 / sigma**2, 0.0)  # (C, N)
    ok = np.isfinite(X).all(axis=-1) & (use.sum(axis=0) >= 2)
    lam = np.full(X.shape[0], 1e-6)
    r, J, _ = _residuals_and_jacobian(np.where(ok[:, None], X, 0.0), obs, cams, use & ok)
    cost = np.einsum("cn,cni,cni->n", w, r, r)
    for _ in range(iterations):
        A = np.einsum("cn,cnij,cnik->njk", w, J, J)
        g = np.einsum("cn,cnij,cni->nj", w, J, r)
        diag = np.einsum("njj->nj", A)
        Ad = A + (lam[:, None] * np.maximum(diag, 1e-12))[:, :, None] * np.eye(3)
        Ad[~ok] = np.eye(3)
        step = -np.linalg.solve(Ad, g[..., None])[..., 0]
        step[~ok] = 0.0
        Xn = X + step
        rn, Jn, _ = _residuals_and_jacobian(np.where(ok[:, None], Xn, 0.0), obs, cams, use & ok)
        cn = np.einsum("cn,cni,cni->n", w, rn, rn)
        better = ok & (cn <= cost)
        X[better] = Xn[better]
        r[:, better], J[:, better], cost[better] = rn[:, better], Jn[:, better], cn[better]
        lam = np.where(better, lam * 0.3, lam * 10.0)
        if np.all(np.abs(step[ok]) < 1e-10):
            break
    A = np.einsum("cn,cnij,cnik->njk", w, J, J)
    return X, cost, A, r


def triangulate_robust(
    points_px,
    cameras: Sequence[Camera],
    *,
    sigma_px=1.0,
    alpha: float = 1e-3,
    reject_outliers: bool = True,
    refine: bool = True,
) -> RobustTriangulation:
    """Maximum-likelihood triangulation with sigma-scaled outlier rejection and covariance.

    Parameters
    ----------
    points_px : (C, N, 2) float, px
        Distorted pixels (any point shape ``(C, ..., 2)``); NaN not seen.
    cameras : sequence of calib.Camera, length C
    sigma_px : float or (C, N) float, px
        Standard deviation of each image coordinate of each sample (the
        tracker's ``sigma_px``); a number applies to all. Must be > 0 where a
        point is seen.
    alpha : float
        False-alarm probability of the chi2 test for a consistent point.
    reject_outliers : bool
        Leave out views that fail the test (see the module docstring).
    refine : bool
        Nonlinear refinement; without it the linear points are returned
        (their covariance still from the Jacobian at them).

    Returns
    -------
    RobustTriangulation

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(1000, 800), focal_px=3000.0)
    ...         for n, p in (("A", (30, 0, 2)), ("B", (0, 30, 2)), ("C", (-25, -15, 3)))]
    >>> X = np.array([[0.3, -0.2, 1.4], [0.0, 0.1, 0.5]])
    >>> px = np.stack([project(X, c) for c in cams])
    >>> px[1, 0] += (40.0, -25.0)                      # a wrong match in camera B
    >>> tri = triangulate_robust(px, cams, sigma_px=0.5)
    >>> bool(np.allclose(tri.points_m, X, atol=1e-9)), tri.rejected[:, 0].tolist()
    (True, [False, True, False])
    """
    pts, cams = _check_views(points_px, cameras)
    C = len(cams)
    if C < 2:
        raise ValueError(f"cameras: expected at least 2 cameras to triangulate, got {C}")
    if not (isinstance(alpha, float) and 0.0 < alpha < 1.0):
        raise ValueError(f"alpha: expected a probability between 0 and 1, got {alpha!r}")
    lead = pts.shape[1:-1]
    obs = pts.reshape(C, -1, 2)
    N = obs.shape[1]
    sig = np.asarray(sigma_px, dtype=float)
    try:
        sig = np.broadcast_to(sig.reshape(sig.shape[:1] + (-1,)) if sig.ndim >= 2 else sig, (C, N)).copy()
    except ValueError:
        raise ValueError(f"sigma_px: expected a number or an array of shape (C, N) = {(C, N)}, got shape {np.shape(sigma_px)}") from None
    seen = np.isfinite(obs).all(axis=-1)
    if np.any(~(sig[seen] > 0)):
        c, n = np.argwhere(seen & ~(sig > 0))[0]
        raise ValueError(f"sigma_px: expected a positive finite sigma for every seen sample; camera {c}, point {n} has {sig[c, n]!r}")
    sig[~seen] = 1.0

    def solve(use):
        masked = np.where(use[..., None], obs, np.nan)
        X0 = np.array(triangulate(masked, cams).points_m) if use.any() else np.full((N, 3), np.nan)
        if refine:
            return _refine(X0, obs, cams, use, sig)
        X, cost, A, r = _refine(X0, obs, cams, use, sig, iterations=0)
        return X0.copy(), cost, A, r

    use = seen & (seen.sum(axis=0) >= 2)[None]
    X, cost, A, _ = solve(use)
    n_used = use.sum(axis=0)
    with np.errstate(invalid="ignore"):
        limit = np.where(n_used >= 2, stats.chi2.ppf(1.0 - alpha, np.maximum(2 * n_used - 3, 1)), np.inf)
    if reject_outliers:
        for _ in range(C - 2):
            fail = (cost > limit) & (n_used >= 3)
            if not fail.any():
                break
            best_cost = np.full(N, np.inf)
            best_c = np.full(N, -1)
            trials = {}
            for c in range(C):
                cand = fail & use[c]
                if not cand.any():
                    continue
                u = use.copy()
                u[:, ~cand] = False
                u[c, cand] = False
                Xc, cc, Ac, _ = solve(u)
                better = cand & (cc < best_cost)
                best_cost[better], best_c[better] = cc[better], c
                trials[c] = (Xc, cc, Ac)
            for c, (Xc, cc, Ac) in trials.items():
                pick = best_c == c
                X[pick], cost[pick], A[pick] = Xc[pick], cc[pick], Ac[pick]
                use[c, pick] = False
            n_used = use.sum(axis=0)
            limit = np.where(n_used >= 2, stats.chi2.ppf(1.0 - alpha, np.maximum(2 * n_used - 3, 1)), np.inf)
    ok = (n_used >= 2) & np.isfinite(X).all(axis=-1)
    cov = np.full((N, 3, 3), np.nan)
    good = ok & (np.abs(np.linalg.det(A)) > 0)
    cov[good] = np.linalg.inv(A[good])
    X[~ok] = np.nan
    residuals = np.full((C, N), np.nan)
    for c, cam in enumerate(cams):
        m = seen[c] & ok
        if m.any():
            residuals[c, m] = np.linalg.norm(project(X[m], cam) - obs[c, m], axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        reproj = np.sqrt(np.where(use, residuals**2, 0.0).sum(axis=0) / n_used)
    reproj[~ok] = np.nan
    rays = [pixel_rays(obs[c], cam) for c, cam in enumerate(cams)]
    gap = np.full(N, -np.inf)
    for i, j in itertools.combinations(range(C), 2):
        both = use[i] & use[j] & ok
        if both.any():
            gap[both] = np.maximum(gap[both], _ray_gap(cams[i].center_m, rays[i][both], cams[j].center_m, rays[j][both]))
    gap[~ok] = np.nan
    chi2 = np.where(ok, cost, np.nan)
    return RobustTriangulation(
        points_m=X.reshape(lead + (3,)),
        cov_m2=cov.reshape(lead + (3, 3)),
        sigma_m=np.sqrt(np.trace(cov, axis1=-2, axis2=-1)).reshape(lead),
        reproj_px=reproj.reshape(lead),
        chi2=chi2.reshape(lead),
        consistent=(ok & (cost <= limit)).reshape(lead),
        n_cameras=seen.sum(axis=0).reshape(lead),
        n_used=np.where(ok, n_used, 0).reshape(lead),
        ray_gap_m=gap.reshape(lead),
        residuals_px=residuals.reshape((C,) + lead),
        used=(use & ok).reshape((C,) + lead),
        rejected=(seen & ~use & ok).reshape((C,) + lead),
    )
