"""Rim points of the throwing circle found in the image along the normals of a first ellipse.

A handful of clicks on the rim gives a first ellipse; :func:`find_rim_edges`
then measures the rim's edge in the image itself at many places (by default
every 2 degrees of the ellipse's parameter, where the profile lies inside
the image), each to a fraction of a pixel:

1. The clicks are undistorted with the camera's lens and fitted by
   :func:`calib.fit_ellipse` (ideal pixels).
2. At each sample the grey-level profile is read along the ellipse's
   outward normal (ideal pixels, mapped through the lens distortion to the
   image and sampled by a cubic spline, ``scipy.ndimage.map_coordinates``),
   ``search_px`` either side, in steps of ``step_px``. (Bilinear sampling
   would not do: its derivative is constant between pixel borders and pulls
   the gradient maximum towards them, by up to 0.2 px.)
3. The profile's derivative (central differences of the profile smoothed by
   a Gaussian of ``smooth_px``) is largest where the edge is; its sign is the
   edge's polarity (``"rising"``: brighter outwards, as the white band
   outside a darker circle's inner edge). A parabola through the largest
   sample and its two neighbours places the maximum to a fraction of a step.
4. Samples whose edge is weak (a peak below ``min_contrast`` of the median
   peak, or below 0.1 % of the image's grey range per pixel), lies at the end of the window, or falls outside the image are
   dropped; an ellipse is fitted to the rest, and samples further from it
   than ``outlier_sigma`` robust standard deviations (at least
   ``min_outlier_px``) are dropped and the ellipse refitted, until nothing
   changes. This removes the rim where an athlete, a pole or a shadow
   covers it.
5. The search is repeated once from the refitted ellipse with half the
   window (``passes``), which recovers from a first ellipse a few pixels off.

The points returned are distorted pixels, like clicks, so that
:func:`calib.circle_pose` and ``calibrate_dlt(rim_px=...)`` take them as they
take clicks.

**Bias.** Where the rim's band is seen nearly edge-on (the near and far
sides of a circle filmed from low down: a 5 cm band is ~1 px wide at 20 m
and 1.5 m height), the blur merges its two edges and the gradient maximum
sits ~0.2 px inside the true edge; the ellipse's minor axis, so the tilt,
takes most of it (the scale error stays ~0.03 %; see
``benchmarks/results/calibration.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import map_coordinates, spline_filter

from .calibrate_points import CalibrationError
from .camera import Camera, distort_points, undistort_points
from .ellipse import Ellipse, ellipse_distances, ellipse_points, fit_ellipse

__all__ = ["RimEdges", "find_rim_edges"]

_POLARITIES = {"rising": 1.0, "falling": -1.0, "any": 0.0}


@dataclass(frozen=True)
class RimEdges:
    """Rim points measured in the image.

    Parameters
    ----------
    points_px : (N, 2) float, px
        Distorted image positions of the edge at the kept samples.
    phi_rad : (N,) float, rad
        Ellipse parameter of each kept sample.
    strength : (N,) float, grey levels per px
        Edge gradient at each kept sample.
    residuals_px : (N,) float, px
        Distance of each kept point (ideal pixels) from the final ellipse.
    ellipse : Ellipse
        The final ellipse, in ideal (undistorted) pixels.
    n_samples : int
        Samples searched (inside the image) in the last pass.
    """

    points_px: np.ndarray
    phi_rad: np.ndarray
    strength: np.ndarray
    residuals_px: np.ndarray
    ellipse: Ellipse
    n_samples: int

    @property
    def n_points(self) -> int:
        """int: number of rim points kept."""
        return len(self.points_px)

    @property
    def rms_px(self) -> float:
        """float, px: RMS distance of the kept points from the final ellipse."""
        return float(np.sqrt(np.mean(self.residuals_px**2)))


def _check_image(image) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] in (3, 4):
        img = cv2.cvtColor(img[..., :3].astype(np.float32), cv2.COLOR_BGR2GRAY)
    if img.ndim != 2 or img.size == 0:
        raise CalibrationError(f"image: expected a grey (H, W) or colour (H, W, 3) image, got shape {img.shape}")
    if not np.issubdtype(img.dtype, np.number):
        raise CalibrationError(f"image: expected numbers, got dtype {img.dtype}")
    return img.astype(np.float32)


def _normals(ellipse: Ellipse, phi: np.ndarray) -> np.ndarray:
    """Outward unit normals of the ellipse at parameter angles ``phi`` (ideal pixels)."""
    a, b = ellipse.semi_axes_px
    c, s = np.cos(ellipse.angle_rad), np.sin(ellipse.angle_rad)
    # tangent in the ellipse frame (-a sin, b cos); outward normal (b cos, a sin)
    nu, nv = b * np.cos(phi), a * np.sin(phi)
    n = np.stack([c * nu - s * nv, s * nu + c * nv], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def _search(img, ellipse, camera, phi, *, search_px, step_px, smooth_px, sign):
    """Edge offset along each normal: (offset_px or NaN, peak strength) per sample."""
    h, w = img.shape
    centre = ellipse_points(ellipse.center_px, ellipse.semi_axes_px, ellipse.angle_rad, phi)
    normal = _normals(ellipse, phi)
    s = np.arange(-search_px, search_px + 0.5 * step_px, step_px)
    n_in = len(s)
    ideal = centre[:, None, :] + s[None, :, None] * normal[:, None, :]
    px = distort_points(ideal, camera)
    inside = np.all((px >= 0) & (px <= np.array([w - 1, h - 1])), axis=(1, 2))
    prof = map_coordinates(img, [px[..., 1].ravel(), px[..., 0].ravel()], order=3, mode="nearest",
                           prefilter=False).reshape(px.shape[:2])
    if smooth_px > 0:
        sig = smooth_px / step_px
        half = int(np.ceil(3 * sig))
        k = np.exp(-0.5 * (np.arange(-half, half + 1) / sig) ** 2)
        k /= k.sum()
        prof = np.apply_along_axis(lambda r: np.convolve(np.pad(r, half, mode="edge"), k, mode="valid"), 1, prof)
    grad = np.gradient(prof, step_px, axis=1)
    g = grad * sign if sign != 0 else np.abs(grad)
    i = np.argmax(g[:, 1:n_in - 1], axis=1) + 1
    rows = np.arange(len(phi))
    g0, g1, g2 = g[rows, i - 1], g[rows, i], g[rows, i + 1]
    den = g0 - 2 * g1 + g2
    frac = np.where(den < 0, 0.5 * (g0 - g2) / np.where(den < 0, den, -1.0), 0.0)
    offset = s[i] + np.clip(frac, -0.5, 0.5) * step_px
    edge_of_window = (i <= 1) | (i >= n_in - 2)
    offset = np.where(inside & ~edge_of_window, offset, np.nan)
    return offset, np.where(inside, g1, np.nan), centre + offset[:, None] * normal


def find_rim_edges(
    image,
    rim_px,
    camera: Camera,
    *,
    step_deg: float = 2.0,
    search_px: float = 6.0,
    step_px: float = 0.25,
    smooth_px: float = 0.25,
    polarity: str = "rising",
    min_contrast: float = 0.3,
    outlier_sigma: float = 3.0,
    min_outlier_px: float = 0.3,
    passes: int = 2,
    min_points: int = 12,
) -> RimEdges:
    """Find the rim of the throwing circle in an image near a few rim clicks.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
        The calibration image or a frame of this camera (grey or BGR).
    rim_px : (M, 2) float, px
        M >= 5 clicks (distorted pixels) on the rim's edge, spread round the
        visible rim.
    camera : Camera
        Its intrinsics and distortion map clicks and samples between the
        image and ideal pixels (the pose is not used).
    step_deg : float, deg
        Spacing of the samples in the ellipse's parameter angle.
    search_px : float, px
        Half-length of each profile along the normal (the first pass; later
        passes use half of it); at most 0.4 of the ellipse's semi-minor axis.
    step_px : float, px
        Sample spacing along the profile.
    smooth_px : float, px
        Gaussian smoothing of the profile before differentiation (0: none).
    polarity : {"rising", "falling", "any"}
        Grey level along the outward normal at the edge: ``"rising"`` for a
        bright band outside a darker circle (the inner edge of a white rim).
    min_contrast : float
        Samples whose peak gradient is below this fraction of the median peak
        are dropped.
    outlier_sigma : float
        Samples further from the refitted ellipse than this many robust
        standard deviations (1.4826 MAD) are dropped ...
    min_outlier_px : float, px
        ... if they are also further than this.
    passes : int
        Searches, each from the previous pass's ellipse (>= 1).
    min_points : int
        Fewest rim points accepted.

    Returns
    -------
    RimEdges

    Raises
    ------
    CalibrationError
        Bad clicks (see :func:`calib.fit_ellipse`), an image of the wrong
        size, a bad option, or fewer than ``min_points`` edge points found.

    Examples
    --------
    >>> from calib import circle_pose, look_at_camera, pixel_rays, project
    >>> cam = look_at_camera("A", position_m=(0, -8, 3), target_m=(0, 0, 0),
    ...                      image_size=(320, 240), focal_px=400)
    >>> t = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    >>> ys, xs = np.mgrid[0:240, 0:320]
    >>> ray = pixel_rays(np.stack([xs, ys], -1).astype(float), cam)
    >>> g = cam.center_m + ray * (-cam.center_m[2] / ray[..., 2:3])
    >>> img = 140 + 80 * np.tanh((np.hypot(g[..., 0], g[..., 1]) - 1.0675) / 0.03)  # a soft edge
    >>> clicks = project(np.c_[1.0675 * np.cos(t[::90]), 1.0675 * np.sin(t[::90]), 0 * t[::90]], cam)
    >>> edges = find_rim_edges(img, clicks + 0.8, cam)
    >>> d = circle_pose(edges.points_px, cam).distance_m  # the truth is sqrt(8^2 + 3^2) m
    >>> edges.n_points, bool(abs(d / np.hypot(8, 3) - 1) < 2e-3)
    (180, True)
    """
    if not isinstance(camera, Camera):
        raise TypeError(f"camera: expected a calib.Camera, got {type(camera).__name__}")
    img = _check_image(image)
    if (img.shape[1], img.shape[0]) != tuple(camera.image_size):
        raise CalibrationError(
            f"image: camera {camera.name!r} has image size {tuple(camera.image_size)}, "
            f"the image is {img.shape[1]}x{img.shape[0]} px (is it this camera's image?)"
        )
    if polarity not in _POLARITIES:
        raise CalibrationError(f"polarity: expected one of {', '.join(_POLARITIES)}, got {polarity!r}")
    for name, v in (("step_deg", step_deg), ("search_px", search_px), ("step_px", step_px)):
        if not (np.isfinite(v) and v > 0):
            raise CalibrationError(f"{name}: expected a positive number, got {v!r}")
    if not (isinstance(passes, int) and passes >= 1):
        raise CalibrationError(f"passes: expected a positive int, got {passes!r}")
    sign = _POLARITIES[polarity]
    floor = 1e-3 * float(np.ptp(img)) or np.inf  # an edge rises by >= 0.1 % of the grey range per px
    img = spline_filter(img, order=3, mode="nearest")  # the cubic-spline coefficients, once
    ellipse = fit_ellipse(undistort_points(np.asarray(rim_px, float), camera))
    phi = np.deg2rad(np.arange(0.0, 360.0, float(step_deg)))
    window = float(search_px)
    for _ in range(passes):
        # never reach across to the opposite side of a thin ellipse
        window = min(window, 0.4 * float(ellipse.semi_axes_px[1]))
        offset, strength, pts = _search(img, ellipse, camera, phi, search_px=window, step_px=float(step_px),
                                        smooth_px=float(smooth_px), sign=sign)
        n_samples = int(np.sum(np.isfinite(strength)))
        ok = np.isfinite(offset) & (strength > floor)
        if ok.any():
            ok &= strength >= min_contrast * np.median(strength[ok])
        if ok.sum() < max(min_points, 5):
            raise CalibrationError(
                f"camera {camera.name!r}: the rim's edge was found at {int(ok.sum())} of {n_samples} places "
                f"(need {min_points}); check the clicks, the image and polarity={polarity!r}"
            )
        while True:
            ellipse = fit_ellipse(pts[ok], outlier_sigma=np.inf)
            res = np.full(len(phi), np.inf)
            res[ok] = ellipse_distances(pts[ok], ellipse.center_px, ellipse.semi_axes_px, ellipse.angle_rad)
            sigma = 1.4826 * np.median(res[ok])
            keep = ok & (res <= max(outlier_sigma * sigma, min_outlier_px))
            if keep.sum() < max(min_points, 5):
                raise CalibrationError(
                    f"camera {camera.name!r}: only {int(keep.sum())} rim points agree on one ellipse "
                    f"(need {min_points}); check the clicks and the image"
                )
            if np.array_equal(keep, ok):
                break
            ok = keep
        window = max(0.5 * window, 4 * float(step_px))
    out_px = distort_points(pts[ok], camera)
    return RimEdges(out_px, phi[ok], strength[ok], res[ok], ellipse, n_samples)
