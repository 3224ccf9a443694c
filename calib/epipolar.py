"""Epipolar geometry: where a point seen by one camera can be in another camera's image.

:func:`fundamental_matrix` of two calibrated cameras (ideal pixels);
:func:`epipolar_distances`, how far matched points lie from each other's
epipolar lines (signed, px: the cameras' agreement with the footage);
:func:`epipolar_curve`, the curve itself with lens distortion.

Epipolar curves: a point at ``(x, y)`` px in camera A lies on A's viewing ray; every world
point of that ray projects into camera B onto A's epipolar line in B. With
lens distortion the "line" is a curve, so it is returned as a polyline. The
part of the ray from ``near_m`` to ``far_m`` that is in front of B has a
straight ideal (undistorted) image in B; that segment is clipped to the
field where B's distortion model holds (1.2 times the ideal radius of the
image corners: the polynomial folds back beyond), sampled evenly, distorted
and kept where it falls in B's image.

**Residuals of matched tracks** (:func:`epipolar_residuals`): for every pair
of cameras ``(a, b)`` and every sample seen by both, the signed distance of
each point from the other's epipolar line (:func:`epipolar_distances` both
ways), averaged over the two images, px. A calibration that fits the footage
leaves residuals of the size of the tracking noise, centred on zero; a pose
error shifts them (a median away from zero) and a wrong match scatters them.
:class:`PairResiduals` keeps them with their median and robust spread (1.4826
times the median absolute deviation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .camera import Camera, check_camera, distort_points, pixel_rays, undistort_points

__all__ = ["distance_to_curve", "epipolar_curve", "epipolar_distances", "fundamental_matrix", "PairResiduals",
           "epipolar_residuals", "symmetric_epipolar_distances"]


def epipolar_curve(point_px, camera_from: Camera, camera_to: Camera, *, near_m: float = 0.5,
                   far_m: float = 1000.0, n_points: int = 200, margin_px: float = 0.0) -> np.ndarray:
    """Epipolar curve in ``camera_to`` of a point seen by ``camera_from``.

    Parameters
    ----------
    point_px : (2,) float, px
        Distorted image point ``(x, y)`` in ``camera_from`` (origin at the
        centre of the top-left pixel).
    camera_from, camera_to : Camera
        The camera that sees the point and the camera to draw in.
    near_m, far_m : float, m
        Range of distances along the viewing ray (``0 < near_m < far_m``).
    n_points : int
        Samples along the ray (>= 2).
    margin_px : float, px
        Keep projected samples up to this far outside ``camera_to``'s image.

    Returns
    -------
    (N, 2) float ndarray, px
        Distorted image points of ``camera_to`` in order of increasing
        distance; empty (``(0, 2)``) when no part of the ray is seen.

    Examples
    --------
    >>> from calib import look_at_camera, project
    >>> a = look_at_camera("A", position_m=(10, 0, 1), target_m=(0, 0, 1), focal_px=800, image_size=(640, 480))
    >>> b = look_at_camera("B", position_m=(0, 10, 1), target_m=(0, 0, 1), focal_px=800, image_size=(640, 480))
    >>> pt = project(np.array([[0.0, 0.0, 1.0]]), a)[0]   # the origin, seen by A
    >>> curve = epipolar_curve(pt, a, b)
    >>> q = project(np.array([[0.0, 0.0, 1.0]]), b)[0]    # ... and by B: on the curve (a line, no distortion)
    >>> (u, v), w = curve[-1] - curve[0], q - curve[0]
    >>> round(float(abs(u * w[1] - v * w[0]) / np.hypot(u, v)), 6)
    0.0
    """
    cam_a, cam_b = check_camera(camera_from), check_camera(camera_to)
    p = np.asarray(point_px, dtype=float)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ValueError(f"point_px: expected a finite (x, y) point in px, got {point_px!r}")
    if not (math.isfinite(near_m) and math.isfinite(far_m) and 0 < near_m < far_m):
        raise ValueError(f"near_m, far_m: expected 0 < near_m < far_m, got {near_m!r}, {far_m!r}")
    if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 2:
        raise ValueError(f"n_points: expected an integer >= 2, got {n_points!r}")
    if not (math.isfinite(margin_px) and margin_px >= 0):
        raise ValueError(f"margin_px: expected a number >= 0, got {margin_px!r}")
    direction = pixel_rays(p, cam_a)
    P0 = cam_b.R @ cam_a.center_m + cam_b.t  # the ray in camera B coordinates: P0 + lam * D
    D = cam_b.R @ direction
    lo, hi, eps = near_m, far_m, 1e-6
    if abs(D[2]) < 1e-15:
        if P0[2] <= eps:
            return np.zeros((0, 2))
    elif D[2] > 0:
        lo = max(lo, (eps - P0[2]) / D[2])
    else:
        hi = min(hi, (eps - P0[2]) / D[2])
    if not lo < hi:
        return np.zeros((0, 2))  # the ray is behind camera B
    # between lo and hi the ray's ideal image in B is the straight segment n0 -> n1 (no pole: z > 0)
    n0, n1 = (P0[:2] + lo * D[:2]) / (P0[2] + lo * D[2]), (P0[:2] + hi * D[:2]) / (P0[2] + hi * D[2])
    # keep the part within 1.2 times the widest ideal radius of B's image corners: the distortion
    # polynomial folds back farther out, and nothing there is in the image
    w, h = cam_b.image_size
    corners = undistort_points(np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]]), cam_b)
    r_max = 1.2 * np.max(np.hypot((corners[:, 0] - cam_b.cx_px) / cam_b.fx_px,
                                  (corners[:, 1] - cam_b.cy_px) / cam_b.fy_px))
    d = n1 - n0
    qa, qb, qc = d @ d, 2.0 * (n0 @ d), n0 @ n0 - r_max**2
    if qa < 1e-30:
        s0, s1 = (0.0, 1.0) if qc <= 0 else (1.0, 0.0)
    else:
        disc = qb * qb - 4 * qa * qc
        if disc <= 0:
            return np.zeros((0, 2))
        root = math.sqrt(disc)
        s0, s1 = max((-qb - root) / (2 * qa), 0.0), min((-qb + root) / (2 * qa), 1.0)
    if not s0 < s1:
        return np.zeros((0, 2))
    ideal = n0 + np.linspace(s0, s1, n_points)[:, None] * d  # normalised, undistorted
    img = distort_points(np.c_[cam_b.fx_px * ideal[:, 0] + cam_b.cx_px, cam_b.fy_px * ideal[:, 1] + cam_b.cy_px], cam_b)
    inside = ((img[:, 0] >= -0.5 - margin_px) & (img[:, 0] <= w - 0.5 + margin_px)
              & (img[:, 1] >= -0.5 - margin_px) & (img[:, 1] <= h - 0.5 + margin_px) & np.all(np.isfinite(img), 1))
    return img[inside]


def distance_to_curve(point_px, curve_px) -> float:
    """Distance from an image point to a polyline (e.g. an :func:`epipolar_curve`), px.

    Parameters
    ----------
    point_px : (2,) float, px
    curve_px : (N, 2) float, px
        The polyline's vertices in order (N >= 1).

    Returns
    -------
    float, px
        The shortest distance to any of its segments; ``inf`` for an empty
        curve.

    Examples
    --------
    >>> distance_to_curve((1.0, 1.0), np.array([[0.0, 0.0], [2.0, 0.0]]))
    1.0
    """
    q = np.asarray(point_px, dtype=float)
    c = np.asarray(curve_px, dtype=float)
    if q.shape != (2,) or not np.all(np.isfinite(q)):
        raise ValueError(f"point_px: expected a finite (x, y) point in px, got {point_px!r}")
    if c.ndim != 2 or c.shape[1] != 2:
        raise ValueError(f"curve_px: expected shape (N, 2), got {c.shape}")
    if c.shape[0] == 0:
        return math.inf
    if c.shape[0] == 1:
        return float(np.hypot(*(c[0] - q)))
    a, seg = c[:-1], c[1:] - c[:-1]
    n2 = np.einsum("ij,ij->i", seg, seg)
    u = np.clip(np.einsum("ij,ij->i", q - a, seg) / np.where(n2 > 0, n2, 1.0), 0.0, 1.0)
    return float(np.min(np.hypot(*(a + u[:, None] * seg - q).T)))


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


def epipolar_distances(points_a_px, points_b_px, camera_a: Camera, camera_b: Camera) -> np.ndarray:
    """Signed distance of each point of camera B from the epipolar line of its match in camera A, px.

    Both points are undistorted first; the distance is measured in B's
    ideal pixels (within a fraction of a percent of its distorted pixels
    near the point), positive on the side of the line its normal ``(l1,
    l2)`` points to. With exact cameras and points it is 0; a constant
    offset over many matches is a disagreement of the calibration with the
    footage (a rotation or a translation off), its spread the points' own
    error.

    Parameters
    ----------
    points_a_px, points_b_px : (..., 2) float, px
        Distorted image points of the same world points in cameras A and B;
        NaN where missing.
    camera_a, camera_b : Camera

    Returns
    -------
    (...) float, px
        NaN where either point is missing.

    Examples
    --------
    >>> from calib import look_at_camera, project
    >>> a = look_at_camera("A", position_m=(30, 0, 2), target_m=(0, 0, 1), image_size=(1000, 800), focal_px=3000.0)
    >>> b = look_at_camera("B", position_m=(0, 30, 2), target_m=(0, 0, 1), image_size=(1000, 800), focal_px=3000.0)
    >>> X = np.array([[0.3, -0.2, 1.4], [0.0, 0.1, 0.9]])
    >>> d = epipolar_distances(project(X, a), project(X, b) + [0.0, 2.0], a, b)  # B's points 2 px lower
    >>> np.round(np.abs(d), 2).tolist()  # the epipolar lines are nearly horizontal here
    [2.0, 2.0]
    """
    pa = undistort_points(points_a_px, check_camera(camera_a, "camera_a"))
    pb = undistort_points(points_b_px, check_camera(camera_b, "camera_b"))
    if pa.shape != pb.shape:
        raise ValueError(f"points_b_px: expected the shape of points_a_px {pa.shape}, got {pb.shape}")
    F = fundamental_matrix(camera_a, camera_b)
    ha = np.concatenate([pa, np.ones(pa.shape[:-1] + (1,))], axis=-1)
    hb = np.concatenate([pb, np.ones(pb.shape[:-1] + (1,))], axis=-1)
    lines = ha @ F.T  # (..., 3): F x_a
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sum(lines * hb, axis=-1) / np.hypot(lines[..., 0], lines[..., 1])


@dataclass(frozen=True)
class PairResiduals:
    """The epipolar residuals of one camera pair's matched samples.

    Parameters
    ----------
    cameras : (int, int)
        The pair's camera indices ``(a, b)``, ``a < b``.
    residuals_px : (n,) float, px
        Signed symmetric epipolar distance of each sample both cameras see.
    """

    cameras: tuple[int, int]
    residuals_px: np.ndarray

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.residuals_px.size)

    @property
    def median_px(self) -> float:
        """Median residual, px (a pose error shifts it away from 0)."""
        return float(np.median(self.residuals_px)) if self.n else math.nan

    @property
    def spread_px(self) -> float:
        """Robust spread: 1.4826 x the median absolute deviation from the median, px."""
        if not self.n:
            return math.nan
        return float(1.4826 * np.median(np.abs(self.residuals_px - np.median(self.residuals_px))))

    @property
    def median_abs_px(self) -> float:
        """Median of the absolute residuals, px."""
        return float(np.median(np.abs(self.residuals_px))) if self.n else math.nan

    def figures(self) -> dict:
        """The distribution as plain numbers for a report."""
        return {"samples": self.n, "median_px": self.median_px, "spread_px": self.spread_px,
                "median_abs_px": self.median_abs_px}


def epipolar_residuals(cameras, tracks_px) -> tuple[PairResiduals, ...]:
    """Epipolar residuals of matched image points for every pair of cameras (module docstring).

    Parameters
    ----------
    cameras : sequence of Camera, length C
    tracks_px : (C, ..., 2) float, px
        The same points (e.g. landmarks in frames) seen by every camera,
        distorted pixels, NaN where not seen.

    Returns
    -------
    tuple of PairResiduals
        One per pair ``(a, b)``, ``a < b``, in the order ``(0, 1), (0, 2), ...``.

    Examples
    --------
    >>> from calib import look_at_camera, project
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), focal_px=800, image_size=(640, 480))
    ...         for n, p in (("A", (5, 0, 1)), ("B", (0, 5, 1)), ("C", (-4, -3, 2)))]
    >>> X = np.random.default_rng(0).uniform(-0.5, 0.5, (20, 3)) + [0, 0, 1]
    >>> res = epipolar_residuals(cams, np.stack([project(X, c) for c in cams]))
    >>> [r.cameras for r in res], max(abs(r.median_px) for r in res) < 1e-9
    ([(0, 1), (0, 2), (1, 2)], True)
    """
    cams = [check_camera(c, "cameras") for c in cameras]
    pts = np.asarray(tracks_px, dtype=float)
    if pts.ndim < 2 or pts.shape[0] != len(cams) or pts.shape[-1] != 2:
        raise ValueError(f"tracks_px: expected shape ({len(cams)}, ..., 2) for {len(cams)} cameras, got {pts.shape}")
    flat = pts.reshape(len(cams), -1, 2)
    out = []
    for a in range(len(cams)):
        for b in range(a + 1, len(cams)):
            both = np.all(np.isfinite(flat[a]), axis=1) & np.all(np.isfinite(flat[b]), axis=1)
            d = symmetric_epipolar_distances(flat[a][both], flat[b][both], cams[a], cams[b])
            out.append(PairResiduals((a, b), d[np.isfinite(d)]))
    return tuple(out)


def symmetric_epipolar_distances(xy_a_px, xy_b_px, camera_a, camera_b) -> np.ndarray:
    """(N,) px: the signed epipolar residual of matched points, the mean of both ways.

    The mean of the distance of each point in ``b`` from the epipolar line
    of its match in ``a`` and of the point in ``a`` from the line of its
    match in ``b`` (:func:`epipolar_distances`; ``F(b, a) = F(a, b)^T``, so
    both share the sign of ``x_b^T F x_a``): the residual
    :func:`epipolar_residuals` and ``vision.multiview.camera_agreement``
    report.

    Examples
    --------
    >>> from calib import look_at_camera, project
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), focal_px=800, image_size=(640, 480))
    ...         for n, p in (("A", (5, 0, 1)), ("B", (0, 5, 1)))]
    >>> X = np.array([[0.1, 0.2, 1.0], [-0.2, 0.1, 1.3]])
    >>> a, b = project(X, cams[0]), project(X, cams[1])
    >>> np.abs(symmetric_epipolar_distances(a, b, *cams)).max() < 1e-9
    np.True_
    """
    pa, pb = np.asarray(xy_a_px, dtype=float), np.asarray(xy_b_px, dtype=float)
    return 0.5 * (epipolar_distances(pa, pb, camera_a, camera_b) + epipolar_distances(pb, pa, camera_b, camera_a))
