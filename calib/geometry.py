"""Multi-view geometry, once: ray bundles, their intersection, ray gaps and linear N-view triangulation.

Every stage that meets rays or triangulates (the trackers' cross-camera
checks, the tracklet naming, the bundle adjustment's start, the robust
triangulation of ``kinematics``) uses these functions; none has a copy.

* :func:`ray_bundle`: the viewing rays of image points in several cameras
  (origins at the camera centres, unit directions through the distorted
  pixels, lens distortion removed);
* :func:`intersect_rays`: the weighted least-squares point nearest to a set
  of rays (for two rays with equal weights, the midpoint of their common
  perpendicular);
* :func:`ray_gap`: the distance between two rays;
* :func:`triangulate_linear`: the normalised linear (DLT) N-view
  triangulation of distorted pixels (Hartley and Zisserman, ch. 12: the
  unknowns are centred and scaled to order 1 before the SVD).

Arrays follow ``docs/conventions.md``: cameras first, ``(C, ..., 2)`` px,
NaN missing.
"""

from __future__ import annotations

import numpy as np

from .camera import Camera, check_camera, pixel_rays, undistort_points

__all__ = ["intersect_rays", "ray_bundle", "ray_gap", "triangulate_linear"]


def _cameras(cameras) -> list[Camera]:
    try:
        cams = [check_camera(c) for c in cameras]
    except TypeError:
        raise TypeError("cameras: expected a sequence of calib.Camera") from None
    if not cams:
        raise ValueError("cameras: expected at least one camera, got none")
    return cams


def _views(points_px, cams: list[Camera]) -> np.ndarray:
    pts = np.asarray(points_px, dtype=float)
    if pts.ndim < 2 or pts.shape[0] != len(cams) or pts.shape[-1] != 2:
        raise ValueError(f"points_px: expected shape ({len(cams)}, ..., 2) for {len(cams)} cameras, got {pts.shape}")
    return pts


def ray_bundle(points_px, cameras) -> tuple[np.ndarray, np.ndarray]:
    """The viewing rays of image points seen by several cameras.

    Parameters
    ----------
    points_px : (C, ..., 2) float, px
        Distorted image points, one set per camera; NaN where not seen.
    cameras : sequence of Camera, length C

    Returns
    -------
    origins_m : (C, 3) float, m
        The camera centres.
    directions : (C, ..., 3) float
        Unit directions in the world frame; NaN where the point is NaN.

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cam = look_at_camera("A", position_m=(0, -10, 1), target_m=(0, 0, 1), image_size=(640, 480), focal_px=800.0)
    >>> o, d = ray_bundle([[[319.5, 239.5]]], [cam])
    >>> o.round(9).tolist(), d.round(9).tolist()
    ([[0.0, -10.0, 1.0]], [[[0.0, 1.0, 0.0]]])
    """
    cams = _cameras(cameras)
    pts = _views(points_px, cams)
    origins = np.array([c.center_m for c in cams], dtype=float)
    return origins, np.stack([pixel_rays(pts[c], cam) for c, cam in enumerate(cams)])


def intersect_rays(origins, directions, weights) -> np.ndarray:
    """Weighted least-squares intersection of rays: the point nearest to all of them.

    Solves ``sum_v w_v (I - d_v d_v^T) X = sum_v w_v (I - d_v d_v^T) o_v``
    for unit directions ``d_v``, with the sums formed directly (no
    ``(..., V, 3, 3)`` projector array: on two views of 3,000 frames x 23
    landmarks the peak memory went from 23.7 to 15.7 MiB). For two rays of
    equal weight the point is the midpoint of their common perpendicular.

    Parameters
    ----------
    origins : (..., V, 3) float, m
        A point of each ray (broadcast against ``directions``).
    directions : (..., V, 3) float
        Unit directions.
    weights : (..., V) float
        Each ray's weight; 0 leaves it out (NaN rays must get 0).

    Returns
    -------
    (..., 3) float, m
        NaN where the rays with weight do not fix a point (fewer than two,
        or parallel).

    Examples
    --------
    >>> o = np.array([[0.0, 0, 0], [1.0, 0, 1]])
    >>> d = np.array([[1.0, 0, 0], [0.0, 1, 0]])  # two skew lines 1 m apart
    >>> intersect_rays(o, d, [1.0, 1.0]).tolist()
    [1.0, 0.0, 0.5]
    """
    d = np.asarray(directions, dtype=float)
    o = np.broadcast_to(np.asarray(origins, dtype=float), d.shape)
    w = np.asarray(weights, dtype=float)
    d = np.where(w[..., None] > 0, d, 0.0)  # NaN rays with weight 0 drop out of the sums
    o = np.where(w[..., None] > 0, o, 0.0)
    A = np.einsum("...v,...vi,...vj->...ij", w, d, d)
    A = w.sum(axis=-1)[..., None, None] * np.eye(3) - A
    along = np.einsum("...vi,...vi->...v", d, o)  # d . o of each ray
    b = np.einsum("...v,...vi->...i", w, o) - np.einsum("...v,...vi->...i", w * along, d)
    out = np.full(A.shape[:-1], np.nan)
    ok = np.linalg.det(A) > 1e-12
    out[ok] = np.linalg.solve(A[ok], b[ok][..., None])[..., 0]
    return out


def ray_gap(origin1, direction1, origin2, direction2, *, signed: bool = False) -> np.ndarray:
    """Distance between the lines ``o1 + s u1`` and ``o2 + t u2`` (unit ``u``), m.

    Parallel lines give their separation. ``signed=True`` gives the
    component of ``o2 - o1`` along ``u1 x u2 / |u1 x u2|`` instead: the same
    magnitude, with a sign that says on which side of the first ray the
    second passes (consistent for one pair of cameras; parallel lines: NaN).

    Examples
    --------
    >>> float(ray_gap([0, 0, 0], [1.0, 0, 0], [1, 0, 1], [0, 1.0, 0]))
    1.0
    >>> float(ray_gap([0, 0, 0], [1.0, 0, 0], [1, 0, -1], [0, 1.0, 0], signed=True))
    -1.0
    """
    o1, u1 = np.asarray(origin1, dtype=float), np.asarray(direction1, dtype=float)
    o2, u2 = np.asarray(origin2, dtype=float), np.asarray(direction2, dtype=float)
    w = o2 - o1
    n = np.cross(u1, u2)
    n_norm = np.linalg.norm(n, axis=-1)
    parallel = n_norm < 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        skew = np.sum(w * n, axis=-1) / n_norm
    if signed:
        return np.where(parallel, np.nan, skew)
    along = np.linalg.norm(np.cross(w, u1), axis=-1)
    return np.where(parallel, along, np.abs(skew))


def _normalising_similarity(cams: list[Camera]) -> tuple[np.ndarray, float]:
    """World centre and scale that make the DLT unknowns of order 1."""
    centres = np.array([c.center_m for c in cams])
    axes = np.array([c.R[2] for c in cams])  # optical axes in the world
    proj = np.eye(3)[None] - axes[:, :, None] * axes[:, None, :]
    lhs = proj.sum(axis=0)
    rhs = np.einsum("cij,cj->i", proj, centres)
    if np.linalg.cond(lhs) < 1e8:
        centre = np.linalg.solve(lhs, rhs)
    else:  # (nearly) parallel optical axes, or one camera: no convergence point
        centre = centres.mean(axis=0)
    scale = float(np.sqrt(np.mean(np.sum((centres - centre) ** 2, axis=1))))
    return centre, (scale if scale > 0 else 1.0)


def triangulate_linear(points_px, cameras, *, min_views: int = 2) -> np.ndarray:
    """Normalised linear (DLT) N-view triangulation of distorted pixels.

    Each view seeing a point adds the two rows ``x p3 - p1``, ``y p3 - p2``
    of its normalised camera ``[R | t]`` (lens distortion removed, ``K``
    divided out) in a world centred on the cameras' convergence point and
    scaled by their distance from it; the point is the right singular vector
    of the smallest singular value.

    Parameters
    ----------
    points_px : (C, ..., 2) float, px
        Distorted image points, one set per camera; NaN where not seen.
    cameras : sequence of Camera, length C
    min_views : int
        Points seen by fewer cameras are NaN (>= 2).

    Returns
    -------
    (..., 3) float, m

    Examples
    --------
    >>> from calib import look_at_camera, project
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(1920, 1080), focal_px=4000.0,
    ...                        dist=(-0.1, 0.01, 0.0, 0.0)) for n, p in (("A", (50, 0, 2)), ("B", (0, 50, 2)))]
    >>> X = np.array([[0.3, -0.2, 1.1]])
    >>> bool(np.allclose(triangulate_linear(np.stack([project(X, c) for c in cams]), cams), X, atol=1e-9))
    True
    """
    cams = _cameras(cameras)
    pts = _views(points_px, cams)
    if isinstance(min_views, bool) or not isinstance(min_views, (int, np.integer)) or min_views < 2:
        raise ValueError(f"min_views: expected an integer >= 2, got {min_views!r}")
    C = len(cams)
    lead = pts.shape[1:-1]
    flat = pts.reshape(C, -1, 2)
    seen = np.isfinite(flat).all(axis=-1)
    ok = seen.sum(axis=0) >= min_views
    used = seen & ok[None]
    centre, scale = _normalising_similarity(cams)
    rows = np.zeros((flat.shape[1], 2 * C, 4))
    for c, cam in enumerate(cams):
        ideal = undistort_points(flat[c], cam)
        xn = (ideal[:, 0] - cam.cx_px) / cam.fx_px  # K^-1 (zero skew)
        yn = (ideal[:, 1] - cam.cy_px) / cam.fy_px
        p = np.hstack([cam.R, ((cam.R @ centre + cam.t) / scale)[:, None]])  # [R | t] for X = centre + scale X'
        m = used[c]
        rows[m, 2 * c] = xn[m, None] * p[2] - p[0]
        rows[m, 2 * c + 1] = yn[m, None] * p[2] - p[1]
    out = np.full((flat.shape[1], 3), np.nan)
    if ok.any():
        _, _, vh = np.linalg.svd(rows[ok])
        h = vh[:, -1, :]
        finite = np.abs(h[:, 3]) > 1e-12
        sol = np.full((h.shape[0], 3), np.nan)
        sol[finite] = centre + scale * h[finite, :3] / h[finite, 3:4]
        out[ok] = sol
    return out.reshape(lead + (3,))
