"""Triangulation of image points seen by two or more calibrated cameras, with 3-D covariance.

Three methods, one concept (the geometry they share is ``calib``'s:
:func:`calib.triangulate_linear`, :func:`calib.intersect_rays`,
:func:`calib.ray_gap`):

* :func:`triangulate`, the N-view linear (DLT) method with its residuals
  and ray gaps;
* :func:`triangulate_optimal`, the optimal two-view method;
* :func:`triangulate_robust`, the maximum-likelihood refinement with
  outlier views and covariance (the pipeline's default);
* :func:`ray_midpoint`, the paper's two-view method.

**Linear.**
:func:`triangulate` is the N-view linear (DLT) method: each view that saw a
point contributes two rows ``x P3 - P1`` and ``y P3 - P2`` of a homogeneous
system ``A X = 0``, written in normalised camera coordinates (distortion
removed, then ``K^-1``), with ``P = [R | t]``; the solution is the right
singular vector of ``A`` with the smallest singular value. All points are
solved at once with numpy's batched SVD; a view that did not see a point
contributes zero rows, which change nothing.

The world is normalised before solving (Hartley's conditioning): it is
shifted to the point nearest to all the cameras' optical axes (where the
cameras look) and scaled by the cameras' RMS distance from it, so that the
unknowns are of order 1 wherever the trial takes place.

:func:`ray_midpoint` is the classic two-view method: the midpoint of the
shortest segment between the two viewing rays, whose length (the *ray gap*)
measures how well the two views agree.

**Optimal two-view (Hartley and Sturm 1997).**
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

**Robust.**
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

import cv2
import numpy as np
from scipy import stats

from calib import (
    Camera,
    distort_points,
    fundamental_matrix,
    intersect_rays,
    pixel_rays,
    project,
    ray_gap,
    triangulate_linear,
    undistort_points,
)

__all__ = ["Triangulation", "triangulate", "ray_midpoint", "triangulate_optimal", "RobustTriangulation",
           "triangulate_robust"]


@dataclass(frozen=True)
class Triangulation:
    """The result of :func:`triangulate` (arrays are read-only).

    ``...`` is the point shape of the input (``(N,)`` for ``(C, N, 2)``
    pixels, ``(T, K)`` for ``(C, T, K, 2)`` tracks).

    Attributes
    ----------
    points_m : (..., 3) float, m
        World points; NaN where fewer than ``min_views`` views saw the point.
    reproj_px : (...) float, px
        RMS over the views used of the distance between the observed
        (distorted) pixel and the projection of ``points_m``; NaN where not
        triangulated (or where the point lies behind a camera used).
    n_cameras : (...) int
        How many views saw the point (finite ``x`` and ``y``); the point was
        triangulated from all of them iff ``n_cameras >= min_views``.
    ray_gap_m : (...) float, m
        Shortest distance between the viewing rays of two views; with more
        than two views the largest pairwise gap among the views used. NaN
        where not triangulated.
    residuals_px : (C, ...) float, px
        Per-view reprojection distance; NaN for views not used.
    used : (C, ...) bool
        Which views each point was triangulated from.
    """

    points_m: np.ndarray
    reproj_px: np.ndarray
    n_cameras: np.ndarray
    ray_gap_m: np.ndarray
    residuals_px: np.ndarray
    used: np.ndarray

    def __post_init__(self):
        for field in ("points_m", "reproj_px", "n_cameras", "ray_gap_m", "residuals_px", "used"):
            arr = np.array(getattr(self, field))  # own copy, then frozen
            arr.setflags(write=False)
            object.__setattr__(self, field, arr)


def _check_views(points_px, cameras, *, name_points: str = "points_px") -> tuple[np.ndarray, list[Camera]]:
    if isinstance(cameras, Camera) or not isinstance(cameras, Sequence):
        raise TypeError(
            f"cameras: expected a sequence of calib.Camera (one per view, in trial order), "
            f"got {type(cameras).__name__}"
        )
    cams = list(cameras)
    for i, cam in enumerate(cams):
        if not isinstance(cam, Camera):
            raise TypeError(f"cameras[{i}]: expected a calib.Camera, got {type(cam).__name__}")
    arr = np.asarray(points_px)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"{name_points}: expected real numbers, got an array of dtype {arr.dtype}")
    if arr.ndim < 2 or arr.shape[-1] != 2:
        raise ValueError(
            f"{name_points}: expected an array of shape (C, ..., 2) (camera first, pixels last), "
            f"got shape {arr.shape}"
        )
    if arr.shape[0] != len(cams):
        raise ValueError(
            f"{name_points}, cameras: expected one camera per view, got {arr.shape[0]} views "
            f"(axis 0 of {name_points}) and {len(cams)} cameras"
        )
    return arr.astype(float, copy=False), cams


def triangulate(points_px, cameras: Sequence[Camera], *, min_views: int = 2) -> Triangulation:
    """Linear (DLT) triangulation of image points seen by two or more cameras.

    Parameters
    ----------
    points_px : (C, N, 2) float, px
        Distorted pixel coordinates ``(x, y)`` of ``N`` points in each of the
        ``C`` views (any point shape: ``(C, T, K, 2)`` gives ``(T, K, 3)``).
        NaN means the view did not see the point.
    cameras : sequence of calib.Camera, length C
        The cameras, in the order of axis 0 of ``points_px``.
    min_views : int
        Points seen in fewer views are not triangulated (NaN);
        ``2 <= min_views <= C``.

    Returns
    -------
    Triangulation
        ``points_m (..., 3)`` in m, ``reproj_px (...)``, ``n_cameras (...)``,
        ``ray_gap_m (...)``, ``residuals_px (C, ...)``, ``used (C, ...)``.

    Raises
    ------
    TypeError
        ``cameras`` not a sequence of ``calib.Camera``; ``points_px`` not real.
    ValueError
        Shapes disagree or ``min_views`` is out of range.

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(1920, 1080),
    ...                        focal_px=4000.0, dist=(-0.1, 0.01, 0.0, 0.0))
    ...         for n, p in (("A", (50, 0, 2)), ("B", (0, 50, 2)), ("C", (-40, -30, 5)))]
    >>> truth_m = np.array([[0.3, -0.2, 1.1], [0.0, 0.5, 0.2]])
    >>> px = np.stack([project(truth_m, c) for c in cams])
    >>> px[2, 1] = np.nan                       # camera C missed the second point
    >>> tri = triangulate(px, cams)
    >>> bool(np.allclose(tri.points_m, truth_m, atol=1e-9)), tri.n_cameras.tolist()
    (True, [3, 2])
    """
    pts, cams = _check_views(points_px, cameras)
    n_views = len(cams)
    if n_views < 2:
        raise ValueError(f"cameras: expected at least 2 cameras to triangulate, got {n_views}")
    if isinstance(min_views, bool) or not isinstance(min_views, (int, np.integer)) or not 2 <= min_views <= n_views:
        raise ValueError(f"min_views: expected an integer from 2 to {n_views} (the number of cameras), got {min_views!r}")

    lead = pts.shape[1:-1]
    flat = pts.reshape(n_views, -1, 2)
    n_pts = flat.shape[1]
    seen = np.isfinite(flat).all(axis=-1)  # (C, N)
    n_seen = seen.sum(axis=0)
    ok = n_seen >= min_views
    used = seen & ok[None, :]

    points = triangulate_linear(flat, cams, min_views=min_views)

    residuals = np.full((n_views, n_pts), np.nan)
    rays = []
    for c, cam in enumerate(cams):
        m = used[c]
        if m.any():
            residuals[c, m] = np.linalg.norm(project(points[m], cam) - flat[c, m], axis=-1)
        rays.append(pixel_rays(flat[c], cam))
    with np.errstate(invalid="ignore", divide="ignore"):
        reproj = np.sqrt(np.where(used, residuals**2, 0.0).sum(axis=0) / n_seen)
    reproj[~ok] = np.nan

    gap = np.full(n_pts, -np.inf)
    for i, j in itertools.combinations(range(n_views), 2):
        both = used[i] & used[j]
        if both.any():
            g = ray_gap(cams[i].center_m, rays[i][both], cams[j].center_m, rays[j][both])
            gap[both] = np.maximum(gap[both], g)
    gap[~ok] = np.nan

    return Triangulation(
        points_m=points.reshape(lead + (3,)),
        reproj_px=reproj.reshape(lead),
        n_cameras=n_seen.astype(int).reshape(lead),
        ray_gap_m=gap.reshape(lead),
        residuals_px=residuals.reshape((n_views,) + lead),
        used=used.reshape((n_views,) + lead),
    )


def ray_midpoint(points_px, cameras: Sequence[Camera]) -> tuple[np.ndarray, np.ndarray]:
    """Two-view reconstruction: the midpoint of the common perpendicular of the two rays.

    With rays ``c1 + s u1`` and ``c2 + t u2`` (camera centres ``c``, unit
    directions ``u`` through the undistorted pixels), the closest points are
    at ``s = (b e - d) / (1 - b^2)``, ``t = (e - b d) / (1 - b^2)`` with
    ``b = u1.u2``, ``d = u1.(c1 - c2)``, ``e = u2.(c1 - c2)``; the point is
    their midpoint and the ray gap their distance.

    Parameters
    ----------
    points_px : (2, N, 2) float, px
        Distorted pixels of ``N`` points in the two views (any point shape).
        NaN means not seen.
    cameras : sequence of two calib.Camera

    Returns
    -------
    points_m : (N, 3) float, m
        Midpoints; NaN where a view is missing or the rays are parallel.
    ray_gap_m : (N,) float, m
        Distance between the rays (for parallel rays, their separation);
        NaN where a view is missing.

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cams = [look_at_camera("A", position_m=(50, 0, 2), target_m=(0, 0, 1), image_size=(1920, 1080), focal_px=4000.0),
    ...         look_at_camera("B", position_m=(0, 50, 2), target_m=(0, 0, 1), image_size=(1920, 1080), focal_px=4000.0)]
    >>> px = np.stack([project([[0.2, 0.1, 1.5]], c) for c in cams])
    >>> p_m, gap_m = ray_midpoint(px, cams)
    >>> p_m.round(9).tolist(), bool(gap_m[0] < 1e-9)
    ([[0.2, 0.1, 1.5]], True)
    """
    pts, cams = _check_views(points_px, cameras)
    if len(cams) != 2:
        raise ValueError(f"cameras: expected exactly 2 cameras for the two-ray midpoint, got {len(cams)}")
    origins, (u1, u2) = np.array([c.center_m for c in cams]), (pixel_rays(pts[0], cams[0]), pixel_rays(pts[1], cams[1]))
    seen = np.isfinite(u1).all(axis=-1) & np.isfinite(u2).all(axis=-1)
    gap = ray_gap(origins[0], u1, origins[1], u2)
    mid = intersect_rays(origins, np.stack([u1, u2], axis=-2), np.repeat(seen[..., None], 2, axis=-1).astype(float))
    return mid, np.where(seen, gap, np.nan)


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
            gap[both] = np.maximum(gap[both], ray_gap(cams[i].center_m, rays[i][both], cams[j].center_m, rays[j][both]))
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
