"""3-D reconstruction of image points seen by two or more calibrated cameras.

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
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from calib import Camera, pixel_rays, project, undistort_points

__all__ = ["Triangulation", "triangulate", "ray_midpoint"]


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


def _normalising_similarity(cams: list[Camera]) -> tuple[np.ndarray, float]:
    """World centre and scale that make the DLT unknowns of order 1."""
    centres = np.array([c.center_m for c in cams])
    axes = np.array([c.R[2] for c in cams])  # optical axes in the world
    proj = np.eye(3)[None] - axes[:, :, None] * axes[:, None, :]
    lhs = proj.sum(axis=0)
    rhs = np.einsum("cij,cj->i", proj, centres)
    if np.linalg.cond(lhs) < 1e8:
        centre = np.linalg.solve(lhs, rhs)
    else:  # (nearly) parallel optical axes: no convergence point
        centre = centres.mean(axis=0)
    scale = float(np.sqrt(np.mean(np.sum((centres - centre) ** 2, axis=1))))
    return centre, (scale if scale > 0 else 1.0)


def _ray_gap(c1, u1, c2, u2) -> np.ndarray:
    """Distance between the lines ``c1 + s u1`` and ``c2 + t u2`` (unit ``u``)."""
    w = c2 - c1
    n = np.cross(u1, u2)
    n_norm = np.linalg.norm(n, axis=-1)
    parallel = n_norm < 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        skew = np.abs(np.sum(w * n, axis=-1)) / n_norm
    along = np.linalg.norm(np.cross(w, u1), axis=-1)
    return np.where(parallel, along, skew)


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

    centre, scale = _normalising_similarity(cams)
    rows = np.zeros((n_pts, 2 * n_views, 4))
    for c, cam in enumerate(cams):
        ideal = undistort_points(flat[c], cam)
        xn = (ideal[:, 0] - cam.cx_px) / cam.fx_px  # K^-1 (zero skew)
        yn = (ideal[:, 1] - cam.cy_px) / cam.fy_px
        # P = [R | t] in the normalised world X = centre + scale * X'
        p = np.hstack([cam.R, ((cam.R @ centre + cam.t) / scale)[:, None]])
        m = used[c]
        rows[m, 2 * c] = xn[m, None] * p[2] - p[0]
        rows[m, 2 * c + 1] = yn[m, None] * p[2] - p[1]

    points = np.full((n_pts, 3), np.nan)
    if ok.any():
        _, _, vh = np.linalg.svd(rows[ok])
        h = vh[:, -1, :]
        w = h[:, 3]
        finite_w = np.abs(w) > 1e-12
        sol = np.full((h.shape[0], 3), np.nan)
        sol[finite_w] = centre + scale * h[finite_w, :3] / w[finite_w, None]
        points[ok] = sol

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
            g = _ray_gap(cams[i].center_m, rays[i][both], cams[j].center_m, rays[j][both])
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
    c1, c2 = cams[0].center_m, cams[1].center_m
    u1 = pixel_rays(pts[0], cams[0])
    u2 = pixel_rays(pts[1], cams[1])
    w0 = c1 - c2
    b = np.sum(u1 * u2, axis=-1)
    d = u1 @ w0
    e = u2 @ w0
    denom = 1.0 - b * b
    gap = _ray_gap(c1, u1, c2, u2)
    parallel = ~(np.linalg.norm(np.cross(u1, u2), axis=-1) >= 1e-12)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (b * e - d) / denom
        t = (e - b * d) / denom
    mid = 0.5 * ((c1 + s[..., None] * u1) + (c2 + t[..., None] * u2))
    mid[parallel] = np.nan
    return mid, gap
