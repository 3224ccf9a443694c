"""Ellipse fitting to image points: a direct conic fit polished by orthogonal distances.

:func:`fit_ellipse` first solves the direct least-squares ellipse fit of
Fitzgibbon, Pilu and Fisher in the numerically stable form of Halir and
Flusser, on points normalised to zero mean and unit mean distance (the
constraint ``4AC - B^2 = 1`` keeps the conic an ellipse). It then minimises
the sum of squared *orthogonal* distances of the points to the ellipse
(centre, semi-axes, angle and one foot-point angle per point, Levenberg-
Marquardt-like trust region with the sparse Jacobian of that structure), which removes the algebraic fit's bias on short, noisy arcs, and
rejects points further than ``outlier_sigma`` robust standard deviations
(at least ``min_outlier_px``) before a final fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .calibrate_points import CalibrationError

__all__ = ["Ellipse", "ellipse_conic", "ellipse_points", "fit_ellipse"]


@dataclass(frozen=True)
class Ellipse:
    """An ellipse in the image, with the residuals of the points it was fitted to.

    Parameters
    ----------
    center_px : (2,) float, px
    semi_axes_px : (2,) float, px
        ``(a, b)``, semi-major first (``a >= b``).
    angle_rad : float, rad
        Angle of the major axis from the image ``+x`` axis, towards ``+y``,
        in ``(-pi/2, pi/2]``.
    residuals_px : (N,) float, px
        Orthogonal distance of each given point from the ellipse.
    inliers : (N,) bool
        The points of the final fit.
    """

    center_px: np.ndarray
    semi_axes_px: np.ndarray
    angle_rad: float
    residuals_px: np.ndarray
    inliers: np.ndarray

    @property
    def rms_px(self) -> float:
        """float, px: RMS orthogonal distance over the inliers."""
        r = self.residuals_px[self.inliers]
        return float(np.sqrt(np.mean(r * r)))

    @property
    def conic(self) -> np.ndarray:
        """(3, 3) float: the symmetric conic matrix ``C`` with ``[x y 1] C [x y 1]^T = 0`` on the ellipse."""
        return ellipse_conic(self.center_px, self.semi_axes_px, self.angle_rad)


def ellipse_conic(center_px, semi_axes_px, angle_rad) -> np.ndarray:
    """The conic matrix of an ellipse given by centre, semi-axes and angle.

    Returns
    -------
    (3, 3) float
        ``C`` with ``x^T C x`` negative inside, zero on, positive outside the ellipse.

    Examples
    --------
    >>> C = ellipse_conic((0.0, 0.0), (2.0, 1.0), 0.0)
    >>> float(np.array([2.0, 0.0, 1.0]) @ C @ np.array([2.0, 0.0, 1.0]))
    0.0
    """
    cx, cy = np.asarray(center_px, float)
    a, b = np.asarray(semi_axes_px, float)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    # x' = R^T (x - c): rows of T map homogeneous pixels to ellipse-frame coordinates
    T = np.array([[c, s, -(c * cx + s * cy)], [-s, c, -(-s * cx + c * cy)], [0.0, 0.0, 1.0]])
    return T.T @ np.diag([1.0 / a**2, 1.0 / b**2, -1.0]) @ T


def ellipse_points(center_px, semi_axes_px, angle_rad, phi_rad) -> np.ndarray:
    """Points of an ellipse at parameter angles ``phi_rad (N,)``: ``(N, 2)`` px."""
    phi = np.asarray(phi_rad, float)
    a, b = semi_axes_px
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    u = a * np.cos(phi)
    v = b * np.sin(phi)
    return np.stack([center_px[0] + c * u - s * v, center_px[1] + s * u + c * v], axis=-1)


def _direct_fit(xy: np.ndarray) -> np.ndarray:
    """Halir-Flusser direct ellipse fit; conic coefficients ``A..F`` (normalised points)."""
    x, y = xy[:, 0], xy[:, 1]
    D1 = np.c_[x * x, x * y, y * y]
    D2 = np.c_[x, y, np.ones_like(x)]
    S1, S2, S3 = D1.T @ D1, D1.T @ D2, D2.T @ D2
    try:
        T = -np.linalg.solve(S3, S2.T)
    except np.linalg.LinAlgError:
        raise CalibrationError("rim points: the ellipse fit is degenerate (points collinear?)") from None
    M = S1 + S2 @ T
    M = np.array([M[2] / 2.0, -M[1], M[0] / 2.0])
    w, v = np.linalg.eig(M)
    v = np.real(v)
    cond = 4 * v[0] * v[2] - v[1] ** 2
    ok = np.nonzero(cond > 0)[0]
    if ok.size == 0:
        raise CalibrationError("rim points: no ellipse fits them (they lie on a hyperbola or a line)")
    a1 = v[:, ok[0]]
    return np.r_[a1, T @ a1]


def _conic_to_parametric(coef: np.ndarray):
    A, B, C, D, E, F = coef
    M = np.array([[A, B / 2], [B / 2, C]])
    center = np.linalg.solve(2 * M, [-D, -E])
    F0 = F + 0.5 * (D * center[0] + E * center[1])
    w, V = np.linalg.eigh(M)
    with np.errstate(invalid="ignore", divide="ignore"):
        axes = np.sqrt(-F0 / w)
    if not np.all(np.isfinite(axes)) or np.any(axes <= 0):
        raise CalibrationError("rim points: the fitted conic is not a real ellipse (check the clicks)")
    order = np.argsort(axes)[::-1]
    axes = axes[order]
    major = V[:, order[0]]
    angle = float(np.arctan2(major[1], major[0]))
    return center, axes, angle


def _wrap_angle(angle: float, a: float, b: float):
    """Angle in (-pi/2, pi/2], axes a >= b (swap and turn when b > a)."""
    if b > a:
        a, b = b, a
        angle += np.pi / 2
    angle = (angle + np.pi / 2) % np.pi - np.pi / 2
    if angle <= -np.pi / 2 + 1e-15:
        angle += np.pi
    return angle, a, b


def _geometric_fit(xy: np.ndarray, center, axes, angle):
    c, s = np.cos(angle), np.sin(angle)
    d = xy - center
    phi0 = np.arctan2((-s * d[:, 0] + c * d[:, 1]) / axes[1], (c * d[:, 0] + s * d[:, 1]) / axes[0])
    scale = float(axes[0])
    p0 = np.r_[center / scale, np.log(axes), angle, phi0]

    def fun(p):
        pts = ellipse_points(p[:2] * scale, np.exp(p[2:4]), p[4], p[5:])
        return (pts - xy).ravel()

    # each point's two residuals depend on the 5 ellipse parameters and its own foot-point angle only
    n = len(xy)
    J = np.zeros((2 * n, 5 + n), bool)
    J[:, :5] = True
    J[np.arange(2 * n), 5 + np.arange(2 * n) // 2] = True
    sol = least_squares(fun, p0, method="trf", jac_sparsity=J, x_scale="jac",
                        max_nfev=100 * len(p0))
    p = sol.x
    return p[:2] * scale, np.exp(p[2:4]), float(p[4]), p[5:]


def ellipse_distances(xy: np.ndarray, center, axes, angle) -> np.ndarray:
    """Distance of each point ``(N, 2)`` to the ellipse (centre, semi-axes, angle), px: the foot point by a
    1-D Newton solve on the angle."""
    c, s = np.cos(angle), np.sin(angle)
    d = xy - center
    u, v = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    a, b = axes
    phi = np.arctan2(v / b, u / a)
    for _ in range(30):
        # minimise (a cos phi - u)^2 + (b sin phi - v)^2 in phi
        g = (a * np.cos(phi) - u) * (-a * np.sin(phi)) + (b * np.sin(phi) - v) * (b * np.cos(phi))
        h = (a * np.sin(phi)) ** 2 + (b * np.cos(phi)) ** 2 + (a * np.cos(phi) - u) * (-a * np.cos(phi)) \
            + (b * np.sin(phi) - v) * (-b * np.sin(phi))
        step = np.where(np.abs(h) > 1e-12, g / np.where(h == 0, 1.0, h), 0.0)
        step = np.clip(step, -0.5, 0.5)
        phi = phi - step
        if np.all(np.abs(step) < 1e-13):
            break
    return np.hypot(a * np.cos(phi) - u, b * np.sin(phi) - v)


def fit_ellipse(points_px, *, outlier_sigma: float = 4.0, min_outlier_px: float = 1.5) -> Ellipse:
    """Fit an ellipse to at least 5 image points (e.g. clicks on the rim of the throwing circle).

    Parameters
    ----------
    points_px : (N, 2) float, px
        N >= 5 points, not collinear; NaN rows are refused.
    outlier_sigma : float
        Points further from the first fit than this many robust standard
        deviations (1.4826 MAD), and further than ``min_outlier_px``, are
        dropped before the final fit (if at least 5 remain).
    min_outlier_px : float, px

    Returns
    -------
    Ellipse

    Raises
    ------
    CalibrationError
        Fewer than 5 points, collinear points, or points that fit no ellipse.

    Examples
    --------
    >>> t = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    >>> pts = np.c_[300 + 200 * np.cos(t), 240 + 50 * np.sin(t)]
    >>> e = fit_ellipse(pts)
    >>> np.round(e.center_px, 6).tolist(), np.round(e.semi_axes_px, 6).tolist(), round(e.angle_rad, 9)
    ([300.0, 240.0], [200.0, 50.0], 0.0)
    """
    xy = np.asarray(points_px, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise CalibrationError(f"rim points: expected shape (N, 2) in pixels, got {xy.shape}")
    if not np.all(np.isfinite(xy)):
        raise CalibrationError("rim points: expected finite pixel coordinates, got NaN or inf")
    if len(xy) < 5:
        raise CalibrationError(
            f"rim points: an ellipse needs at least 5 points, got {len(xy)} (click more points on the rim)"
        )
    mean = xy.mean(axis=0)
    spread = np.linalg.svd(xy - mean, compute_uv=False)
    if spread[0] == 0 or spread[1] < 1e-4 * spread[0]:
        raise CalibrationError(
            "rim points: the points are collinear; click points all around the visible rim"
        )
    scale = np.mean(np.linalg.norm(xy - mean, axis=1))
    inliers = np.ones(len(xy), bool)
    for _ in range(2):
        xn = (xy[inliers] - mean) / scale
        center, axes, angle = _conic_to_parametric(_direct_fit(xn))
        center = center * scale + mean
        axes = axes * scale
        center, axes, angle, _ = _geometric_fit(xy[inliers], center, axes, angle)
        angle, a, b = _wrap_angle(angle, *axes)
        axes = np.array([a, b])
        res = ellipse_distances(xy, center, axes, angle)
        sigma = 1.4826 * np.median(res[inliers])
        keep = res <= max(outlier_sigma * sigma, min_outlier_px)
        if keep.sum() < 5 or np.array_equal(keep, inliers):
            break
        inliers = keep
    if not (np.all(np.isfinite(center)) and np.all(np.isfinite(axes))):
        raise CalibrationError("rim points: the ellipse fit did not converge (check the clicks)")
    return Ellipse(np.asarray(center, float), axes, float(angle), res, inliers)
