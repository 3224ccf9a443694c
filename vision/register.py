"""Registration of a camera's frames: the similarity that maps the reference geometry onto each frame.

Scanned film moves in the scanner's gate: every frame sees the world through
the same camera, but the picture is shifted, rotated and scaled a little from
frame to frame. What does not move in the world (the ground, the throwing
circle, the backdrop, fixed fiducials, the film's perforation edges) moves in
the image by exactly that motion, so it can be measured and undone.

**Model.** A pixel ``q`` of the reference geometry (the geometry the
calibration describes) appears in frame ``k`` at

.. math:: p = c + z_k (q - c) + t_k ,

in complex notation (``p = x + i y``), with ``c`` the image centre
``((w - 1) / 2, (h - 1) / 2)``, ``z_k = s_k e^{i \\phi_k}`` the scale and
rotation and ``t_k`` the displacement of the image centre (px). The
parameters ``theta = (a, b, tx, ty)`` with ``z = a + i b``, ``t = tx + i ty``
make the model linear; the identity is ``(1, 0, 0, 0)``.

**Estimation** (:func:`register_frames`):

1. *Start: features.* Shi-Tomasi corners of the anchor frame (the
   reference frame, or frame 0 when the reference is the average pose),
   spaced one Lucas-Kanade window apart, away from the image border and
   outside the frame's moving region, are found in every frame by pyramidal
   Lucas-Kanade (started from the previous frame's transform, grey levels
   scaled to the anchor's, tracked back to the anchor: a feature that does
   not come back within ``max_fb_px`` or lands in the frame's moving region
   is left out). RANSAC (``cv2.estimateAffinePartial2D``) and a
   Tukey-weighted least-squares fit give each frame's similarity, robust to
   what moves. These are good to a few hundredths of a pixel: corners on a
   smooth background are poorly localised.
2. *Reference image.* Up to 15 frames spread over the trial, resampled into
   the anchor's geometry (cubic spline at exact positions, after a Gaussian
   smoothing of ``smooth_px``: the noise's own gradients would otherwise
   count as texture), their moving regions left out, exposure matched; per
   pixel the mean of those that agree with their median (where the athlete
   passes, it does not).
3. *Dense fit.* Each frame is registered to the reference image by
   inverse-compositional Gauss-Newton over the reference's textured pixels
   (up to ``max_pixels``), with a gain and an offset for the exposure and
   Tukey weights for what moves (and the frame's moving region left out).
   A frame that is one of the reference's is fitted against the reference
   without itself, so that its own noise does not pull the fit. Steps 2 and
   3 run twice: first for the reference's own frames (from the features'
   transforms), then, with the reference rebuilt from those fits, for every
   frame.
4. *Reference geometry.* With ``reference_frame = -1`` (default) the
   reference is the average pose of all frames (``mean theta`` is the
   identity): a calibration made from another image, or from a frame whose
   own jitter is unknown, is best matched by the average, whose error
   shrinks as ``1 / sqrt(T)``. With ``reference_frame = n`` the transforms
   are composed with frame ``n``'s inverse, so frame ``n`` is the identity.
   With a ``reference_image`` (the image the calibration was made from:
   ``calibration_images/<camera>.png`` in a trial) that image is fitted
   like a frame and the transforms are composed with its inverse: the
   reference geometry is the calibration's (on synthetic trials the average
   pose of 31 frames is 0.2-0.3 px from it, which the 3-D points show).

**Significance.** The motion is real when a transform differs from the
identity by more than its own uncertainty says it could: with ``chi2_k =
theta_k'^T Sigma_k^{-1} theta_k'`` (``theta'`` the deviation from the
identity, 4 degrees of freedom), the camera is *moving* when some frame's
``chi2_k`` exceeds the ``1 - p / T`` quantile (Bonferroni over the ``T``
frames), ``p`` the two-sided tail of ``significance_sigma`` standard
deviations (0.0027 at 3 sigma), and that frame's transform displaces some
pixel of the image by more than ``min_motion_px`` (0.1 px). The sum of
the ``chi2_k`` (about ``4 (T - 1)`` on a still camera) is reported as a
check of the covariance: on still synthetic frames it was 1.1-1.3 times
that (seen while developing, not a benchmark figure), which a test over the
sum would take for motion; the largest single frame can still exceed its
limit by chance, hence ``min_motion_px``.

**Uncertainty.** ``Sigma_k`` is the sandwich ``H^{-1} V H^{-1}`` of the
dense fit, ``H`` its Gauss-Newton matrix and ``V`` the outer products of
its score summed over pixel blocks (8-32 px): noise correlated over a few
pixels (grain, blur after noise, compression) counts as it is; no noise
model is assumed.

:func:`register_points` maps tracked points of the frames into the
reference geometry (``q = c + (p - c - t_k) / z_k``) and carries their
covariance: the point's own (``sigma_px`` or a 2x2 covariance) through
``1 / z_k``, plus the transform's through its Jacobian.
:func:`unregister_points` maps the other way.

Examples
--------
>>> reg = identity_registration(3, image_size=(64, 48))
>>> reg.shift_px.shape, bool(reg.moving)
((3, 2), False)
>>> m = similarity_matrix([2.0, 1.0], 0.0, 1.0, center_px=reg.center_px)
>>> m.round(6).tolist()
[[1.0, -0.0, 2.0], [0.0, 1.0, 1.0]]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import stats

__all__ = [
    "Registration",
    "RegistrationSettings",
    "identity_registration",
    "moving_region_distance",
    "register_frames",
    "register_points",
    "similarity_matrix",
    "unregister_points",
    "resample_image",
    "warp_to_reference",
]

#: Parameters of the identity transform ``(a, b, tx, ty)``.
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _number(name: str, v, *, low: float = 0.0, strict: bool = True) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or (v <= low if strict else v < low):
        raise ValueError(f"{name}: expected a finite number {'>' if strict else '>='} {low:g}, got {v!r}")


def _integer(name: str, v, *, low: int) -> None:
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise ValueError(f"{name}: expected a whole number >= {low}, got {v!r}")


@dataclass(frozen=True)
class RegistrationSettings:
    """Registration of scanned frames (:func:`register_frames`): the ``registration`` section of the settings tree.

    Attributes
    ----------
    enabled : bool
        Measure each frame's motion and, where it is significant, map the
        tracked points into the reference geometry before triangulation
        (false: the frames are taken as still).
    significance_sigma : float
        The motion is corrected when it is significant at this many standard
        deviations of its own estimate (two-sided Gaussian tail: 3 is
        p = 0.0027), over the whole camera or in one frame (Bonferroni).
    reference_frame : int
        The frame whose geometry the calibration describes; -1 (default):
        the average pose of all frames. A reference image, where there is
        one, comes first (``calibration_image``).
    calibration_image : bool
        In a trial: register to ``calibration_images/<camera>.png`` where
        the trial has it (the geometry the calibration describes;
        ``register_frames(reference_image=)``).
    min_motion_px : float, px
        A frame counts as moved only where its transform also displaces
        some pixel of the image by more than this: on still synthetic frames
        the covariance of the dense fit is 1.1-1.3 times too small, and a
        false alarm of a few hundredths of a pixel is below the tracker's
        own noise (about 0.1 px).
    max_features : int
        Most background corners followed per camera.
    window_px : int
        Side of the Lucas-Kanade window, px (odd); corners are at least this
        far apart, so that no two share pixels.
    pyramid_levels : int
        Pyramid levels of the Lucas-Kanade search (each halves the image: 3
        finds motions up to about 8 windows).
    max_fb_px : float, px
        Largest forward-backward error of a feature kept in a frame.
    border_px : float, px
        Corners nearer the image border are not used (the border moves in
        and out of the picture).
    mask_margin_px : float, px
        The moving region of a frame is the convex hull of its tracked
        landmarks grown by this margin plus ``mask_margin`` of the hull's
        size (limbs, clothing and hair reach beyond the landmarks).
    mask_margin : float
        The hull's growth as a fraction of its larger side.
    min_features : int
        A frame with fewer inlier features has no dense registration start
        (the previous frame's transform is used).
    max_pixels : int
        Most reference pixels the dense fit samples (the textured half of the
        static region, spread evenly over it).
    smooth_px : float, px
        Gaussian smoothing of the reference and of each frame before the
        dense fit (the image noise's own gradients would otherwise count as
        texture); 0: none.
    """

    enabled: bool = True
    significance_sigma: float = 3.0
    reference_frame: int = -1
    calibration_image: bool = True
    min_motion_px: float = 0.1
    max_features: int = 500
    window_px: int = 21
    pyramid_levels: int = 3
    max_fb_px: float = 0.5
    border_px: float = 16.0
    mask_margin_px: float = 12.0
    mask_margin: float = 0.1
    min_features: int = 12
    max_pixels: int = 30_000
    smooth_px: float = 1.5

    def __post_init__(self):
        if not isinstance(self.enabled, bool):
            raise ValueError(f"enabled: expected true or false, got {self.enabled!r}")
        if not isinstance(self.calibration_image, bool):
            raise ValueError(f"calibration_image: expected true or false, got {self.calibration_image!r}")
        _number("significance_sigma", self.significance_sigma)
        _number("min_motion_px", self.min_motion_px, strict=False)
        _integer("reference_frame", self.reference_frame, low=-1)
        _integer("max_features", self.max_features, low=8)
        _integer("window_px", self.window_px, low=5)
        if self.window_px % 2 == 0:
            raise ValueError(f"window_px: expected an odd number of pixels, got {self.window_px}")
        _integer("pyramid_levels", self.pyramid_levels, low=0)
        _number("max_fb_px", self.max_fb_px)
        _number("border_px", self.border_px, strict=False)
        _number("mask_margin_px", self.mask_margin_px, strict=False)
        _number("mask_margin", self.mask_margin, strict=False)
        _integer("min_features", self.min_features, low=3)
        _integer("max_pixels", self.max_pixels, low=1000)
        _number("smooth_px", self.smooth_px, strict=False)

    @property
    def p_value(self) -> float:
        """The false-alarm probability of ``significance_sigma`` (two-sided Gaussian tail)."""
        return float(2.0 * stats.norm.sf(self.significance_sigma))


@dataclass(frozen=True)
class Registration:
    """Each frame's similarity from the reference geometry to the frame, with its uncertainty.

    Attributes
    ----------
    center_px : (2,) float, px
        The image centre ``c`` the rotation and scale are about.
    params : (T, 4) float
        ``(a, b, tx, ty)`` per frame (module docstring); NaN where a frame
        has no registration.
    cov : (T, 4, 4) float
        Their covariance (px² for the shift, unitless for ``a, b``).
    residual_px : (T,) float, px
        RMS distance (per axis) of the frame's background corners from
        where its transform puts them (the Lucas-Kanade inliers).
    n_features : (T,) int
        Pixels the frame's dense fit used.
    chi2 : (T,) float
        ``theta'^T Sigma^{-1} theta'`` of each frame's deviation from the
        identity (4 degrees of freedom).
    chi2_total : float
        Their sum: about ``chi2_dof`` for a still camera whose uncertainty
        is right (a check of the covariance, reported, not a decision).
    chi2_dof : int
        ``4 (T - 1)`` (the average pose is the reference) or ``4 (T - 1)``
        frames besides the reference frame.
    frame_limit : float
        The ``1 - p / T`` quantile of one frame's ``chi2`` (4 dof).
    moving : bool
        The motion is significant: some frame's ``chi2 > frame_limit``.
    reference_frame : int
        -2: the reference image (``register_frames(reference_image=)``);
        -1: the average pose; else the frame that is the identity.
    image_size : (int, int), px
    residual_grey : (T,) float, grey levels of the 8-bit scale
        RMS of the dense fit's weighted photometric residual.
    notes : tuple of str
        Frames without a registration and other remarks.
    """

    center_px: np.ndarray
    params: np.ndarray
    cov: np.ndarray
    residual_px: np.ndarray
    n_features: np.ndarray
    chi2: np.ndarray
    chi2_total: float
    chi2_dof: int
    frame_limit: float
    moving: bool
    reference_frame: int = -1
    image_size: tuple[int, int] = (0, 0)
    residual_grey: np.ndarray | None = None
    notes: tuple[str, ...] = field(default=())

    @property
    def n_frames(self) -> int:
        return int(self.params.shape[0])

    @property
    def shift_px(self) -> np.ndarray:
        """(T, 2) px: the displacement of the image centre."""
        return self.params[:, 2:4]

    @property
    def rotation_deg(self) -> np.ndarray:
        """(T,) deg: the rotation, counter-clockwise in the image's ``x`` right, ``y`` down axes."""
        return np.degrees(np.arctan2(self.params[:, 1], self.params[:, 0]))

    @property
    def scale(self) -> np.ndarray:
        """(T,): the scale factor."""
        return np.hypot(self.params[:, 0], self.params[:, 1])

    @property
    def shift_sigma_px(self) -> np.ndarray:
        """(T, 2) px: the standard deviations of the shift."""
        return np.sqrt(np.stack([self.cov[:, 2, 2], self.cov[:, 3, 3]], axis=-1))

    @property
    def rotation_sigma_deg(self) -> np.ndarray:
        """(T,) deg: the standard deviation of the rotation (``sigma_b / s``)."""
        return np.degrees(np.sqrt(self.cov[:, 1, 1]) / self.scale)

    @property
    def scale_sigma(self) -> np.ndarray:
        """(T,): the standard deviation of the scale (``sigma_a``)."""
        return np.sqrt(self.cov[:, 0, 0])

    @property
    def matrices(self) -> np.ndarray:
        """(T, 2, 3): the affine matrices reference pixel -> frame pixel (``cv2.warpAffine`` order)."""
        return _matrices(self.params, self.center_px)

    def summary(self) -> dict:
        """A plain-value record for ``summary.json``: the decision and, per frame, the transform and its residual."""
        def col(a, digits):
            return [None if not np.isfinite(v) else round(float(v), digits) for v in a]

        return {
            "moving": bool(self.moving),
            "reference": ("image" if self.reference_frame == -2 else "mean" if self.reference_frame < 0
                          else int(self.reference_frame)),
            "chi2": None if not np.isfinite(self.chi2_total) else round(float(self.chi2_total), 3),
            "chi2_dof": int(self.chi2_dof),
            "frame_chi2_limit": None if not np.isfinite(self.frame_limit) else round(float(self.frame_limit), 3),
            "frames_without_registration": np.flatnonzero(~np.isfinite(self.params[:, 0])).tolist(),
            "notes": list(self.notes),
            "per_frame": {
                "shift_x_px": col(self.shift_px[:, 0], 4),
                "shift_y_px": col(self.shift_px[:, 1], 4),
                "rotation_deg": col(self.rotation_deg, 5),
                "scale": col(self.scale, 6),
                "sigma_shift_x_px": col(self.shift_sigma_px[:, 0], 4),
                "sigma_shift_y_px": col(self.shift_sigma_px[:, 1], 4),
                "sigma_rotation_deg": col(self.rotation_sigma_deg, 5),
                "sigma_scale": col(self.scale_sigma, 6),
                "residual_px": col(self.residual_px, 4),
                "n_features": [int(v) for v in self.n_features],
                "chi2": col(self.chi2, 3),
            },
        }


# --- the similarity ------------------------------------------------------------------------------------------------

def _center(image_size) -> np.ndarray:
    w, h = image_size
    return np.array([(w - 1) / 2.0, (h - 1) / 2.0])


def _matrices(params, center) -> np.ndarray:
    p = np.asarray(params, dtype=float)
    a, b, tx, ty = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    cx, cy = center
    m = np.empty(p.shape[:-1] + (2, 3))
    m[..., 0, 0], m[..., 0, 1] = a, -b
    m[..., 1, 0], m[..., 1, 1] = b, a
    m[..., 0, 2] = cx + tx - a * cx + b * cy
    m[..., 1, 2] = cy + ty - b * cx - a * cy
    return m


def similarity_matrix(shift_px, rotation_rad, scale, *, center_px) -> np.ndarray:
    """The affine matrix of a similarity about ``center_px``: reference pixel -> frame pixel.

    Parameters
    ----------
    shift_px : (..., 2) float, px
        Displacement of the centre.
    rotation_rad : (...) float, rad
        Counter-clockwise in the image axes (``x`` right, ``y`` down).
    scale : (...) float
    center_px : (2,) float, px

    Returns
    -------
    (..., 2, 3) float
        ``p = M[:, :2] q + M[:, 2]``, as ``cv2.warpAffine`` takes it.

    Examples
    --------
    >>> m = similarity_matrix([0.0, 0.0], np.pi / 2, 1.0, center_px=[1.0, 1.0])
    >>> (m[:, :2] @ [2.0, 1.0] + m[:, 2]).round(9).tolist()  # (2, 1) turns a quarter about (1, 1)
    [1.0, 2.0]
    """
    shift = np.asarray(shift_px, dtype=float)
    if shift.shape[-1:] != (2,):
        raise ValueError(f"shift_px: expected shape (..., 2), got {shift.shape}")
    rot = np.asarray(rotation_rad, dtype=float)
    s = np.asarray(scale, dtype=float)
    if np.any(s <= 0):
        raise ValueError(f"scale: expected positive scale factors, got {s.min()}")
    c = np.asarray(center_px, dtype=float)
    if c.shape != (2,):
        raise ValueError(f"center_px: expected (x, y), got shape {c.shape}")
    params = np.stack(np.broadcast_arrays(s * np.cos(rot), s * np.sin(rot), shift[..., 0], shift[..., 1]), axis=-1)
    return _matrices(params, c)


def identity_registration(n_frames: int, *, image_size, reference_frame: int = -1) -> Registration:
    """A :class:`Registration` of ``n_frames`` still frames (identity transforms, zero covariance)."""
    if isinstance(n_frames, bool) or not isinstance(n_frames, int | np.integer) or n_frames < 1:
        raise ValueError(f"n_frames: expected a whole number >= 1, got {n_frames!r}")
    T = int(n_frames)
    return Registration(
        center_px=_center(image_size), params=np.tile(IDENTITY, (T, 1)), cov=np.zeros((T, 4, 4)),
        residual_px=np.zeros(T), n_features=np.zeros(T, dtype=int), chi2=np.zeros(T), chi2_total=0.0,
        chi2_dof=4 * max(T - 1, 1), frame_limit=np.inf, moving=False, reference_frame=reference_frame,
        image_size=tuple(int(v) for v in image_size))


def _cmul_matrix(w) -> np.ndarray:
    """(..., 2, 2): the real matrix of multiplication by the complex ``w``."""
    w = np.asarray(w)
    m = np.empty(w.shape + (2, 2))
    m[..., 0, 0], m[..., 0, 1] = w.real, -w.imag
    m[..., 1, 0], m[..., 1, 1] = w.imag, w.real
    return m


def _check_points(points_px, T: int, name: str = "points_px") -> np.ndarray:
    pts = np.asarray(points_px, dtype=float)
    if pts.ndim < 2 or pts.shape[0] != T or pts.shape[-1] != 2:
        raise ValueError(f"{name}: expected shape ({T}, ..., 2) for {T} frames, got {pts.shape}")
    return pts


def register_points(points_px, registration: Registration, *, sigma_px=None, cov_px2=None):
    """Map points tracked in the frames into the reference geometry, with their covariance.

    Parameters
    ----------
    points_px : (T, ..., 2) float, px
        Points in each frame (time on axis 0, NaN missing).
    registration : Registration
    sigma_px : (T, ...) float, px, optional
        Each point's own standard deviation per axis (isotropic).
    cov_px2 : (T, ..., 2, 2) float, px², optional
        Or its full covariance (not with ``sigma_px``).

    Returns
    -------
    points : (T, ..., 2) float, px
        ``q = c + (p - c - t_k) / z_k``; NaN where the point or the frame's
        transform is missing.
    cov : (T, ..., 2, 2) float, px²
        ``J_p C_p J_p^T + J_theta Sigma_k J_theta^T``: the point's own
        covariance (zero if neither ``sigma_px`` nor ``cov_px2`` is given)
        and the transform's. The transform's part is common to every point
        of a frame (correlated between them).

    Examples
    --------
    >>> reg = identity_registration(1, image_size=(11, 11))
    >>> q, c = register_points([[[7.0, 2.0]]], reg, sigma_px=[[0.5]])
    >>> q.tolist(), c[0, 0].tolist()
    ([[[7.0, 2.0]]], [[0.25, 0.0], [0.0, 0.25]])
    """
    if not isinstance(registration, Registration):
        raise TypeError(f"registration: expected a vision.Registration, got {type(registration).__name__}")
    T = registration.n_frames
    pts = _check_points(points_px, T)
    lead = pts.shape[:-1]
    if sigma_px is not None and cov_px2 is not None:
        raise ValueError("sigma_px, cov_px2: give one of them, not both")
    if sigma_px is not None:
        try:
            sig = np.broadcast_to(np.asarray(sigma_px, dtype=float), lead)
        except ValueError:
            raise ValueError(f"sigma_px: expected shape {lead} (or one value), got {np.shape(sigma_px)}") from None
        own = sig[..., None, None] ** 2 * np.eye(2)
    elif cov_px2 is not None:
        own = np.asarray(cov_px2, dtype=float)
        if own.shape != lead + (2, 2):
            raise ValueError(f"cov_px2: expected shape {lead + (2, 2)}, got {own.shape}")
    else:
        own = np.zeros(lead + (2, 2))
    extra = (1,) * (len(lead) - 1)
    p = registration.params.reshape((T,) + extra + (4,))
    z = (p[..., 0] + 1j * p[..., 1])
    t = (p[..., 2] + 1j * p[..., 3])
    c = complex(*registration.center_px)
    pc = pts[..., 0] + 1j * pts[..., 1]
    u = pc - c - t
    q = c + u / z
    out = np.stack([q.real, q.imag], axis=-1)
    Jp = _cmul_matrix(np.broadcast_to(1.0 / z, lead))  # dq/dp
    dz = -u / z**2  # dq/dz (holomorphic): d/da = dz, d/db = i dz
    Jth = np.empty(lead + (2, 4))
    Jth[..., :, 0] = np.stack([dz.real, dz.imag], axis=-1)
    Jth[..., :, 1] = np.stack([(1j * dz).real, (1j * dz).imag], axis=-1)
    Jth[..., :, 2:] = -Jp
    S = registration.cov.reshape((T,) + extra + (4, 4))
    cov = Jp @ own @ np.swapaxes(Jp, -1, -2) + Jth @ S @ np.swapaxes(Jth, -1, -2)
    bad = ~np.isfinite(out).all(axis=-1)
    cov[bad] = np.nan
    return out, cov


def unregister_points(points_px, registration: Registration) -> np.ndarray:
    """Map points of the reference geometry into the frames: ``p = c + z_k (q - c) + t_k``.

    Parameters
    ----------
    points_px : (T, ..., 2) float, px
    registration : Registration

    Returns
    -------
    (T, ..., 2) float, px
        The inverse of :func:`register_points` (NaN where the frame has no transform).
    """
    if not isinstance(registration, Registration):
        raise TypeError(f"registration: expected a vision.Registration, got {type(registration).__name__}")
    T = registration.n_frames
    pts = _check_points(points_px, T)
    extra = (1,) * (pts.ndim - 2)
    m = registration.matrices.reshape((T,) + extra + (2, 3))
    return np.einsum("...ij,...j->...i", m[..., :2], pts) + m[..., 2]


def resample_image(image, matrix, *, order: int = 3) -> np.ndarray:
    """An image resampled at affine positions: pixel ``p`` of the result is ``image`` at ``M [p, 1]``.

    Cubic-spline interpolation at the exact positions (``scipy.ndimage``;
    OpenCV's warps round positions to 1/32 px, a bias a registration would
    measure), borders mirrored.

    Parameters
    ----------
    image : (H, W) float
    matrix : (2, 3) float
        Output pixel ``(x, y)`` -> input pixel.
    order : int
        Spline order (1: bilinear; 3: cubic).

    Returns
    -------
    (H, W) float32

    Examples
    --------
    >>> img = np.arange(12.0).reshape(3, 4)
    >>> resample_image(img, [[1.0, 0.0, 1.0], [0.0, 1.0, 0.0]], order=1)[0, :3].tolist()  # x + 1
    [1.0, 2.0, 3.0]
    """
    from scipy import ndimage

    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 2:
        raise ValueError(f"image: expected a 2-D grey image, got shape {img.shape}")
    m = np.asarray(matrix, dtype=float)
    if m.shape != (2, 3):
        raise ValueError(f"matrix: expected shape (2, 3), got {m.shape}")
    # scipy maps output (row, col) to input (row, col): swap x and y
    lin = np.array([[m[1, 1], m[1, 0]], [m[0, 1], m[0, 0]]])
    return ndimage.affine_transform(img, lin, offset=(m[1, 2], m[0, 2]), order=order, mode="mirror",
                                    output=np.float32)


def warp_to_reference(image, registration: Registration, frame: int) -> np.ndarray:
    """Frame ``frame``'s image resampled into the reference geometry (:func:`resample_image`).

    Parameters
    ----------
    image : (H, W) float32
    registration : Registration
    frame : int

    Returns
    -------
    (H, W) float32
        Pixel ``q`` of the result is the frame's pixel at ``p = c + z (q - c) + t``;
        the image as it is where the frame has no transform.
    """
    m = registration.matrices[frame]
    if not np.isfinite(m).all():
        return np.array(image, dtype=np.float32)
    return resample_image(image, m)


# --- the moving region ---------------------------------------------------------------------------------------------

def moving_region_distance(landmarks_px, points_px, *, margin_px: float, margin: float) -> np.ndarray:
    """How far each point is outside one frame's moving region (negative or zero: inside it).

    Parameters
    ----------
    landmarks_px : (K, 2) float, px
        The frame's tracked landmarks (NaN: not tracked).
    points_px : (N, 2) float, px
    margin_px : float, px
    margin : float
        The region is the landmarks' convex hull grown by ``margin_px +
        margin * (larger side of its bounding box)``.

    Returns
    -------
    (N,) float, px
        ``inf`` for every point when no landmark is tracked.

    Examples
    --------
    >>> square = np.array([[0.0, 0], [10, 0], [10, 10], [0, 10]])
    >>> moving_region_distance(square, np.array([[5.0, 5], [25, 5]]), margin_px=2.0, margin=0.0).tolist()
    [-7.0, 13.0]
    """
    lm = np.asarray(landmarks_px, dtype=float)
    lm = lm[np.isfinite(lm).all(axis=-1)]
    pts = np.asarray(points_px, dtype=float)
    if lm.size == 0:
        return np.full(len(pts), np.inf)
    grow = margin_px + margin * float(np.ptp(lm, axis=0).max()) if len(lm) > 1 else margin_px
    if len(lm) < 3:
        d = np.min(np.linalg.norm(pts[:, None] - lm[None], axis=-1), axis=1)
        return d - grow
    hull = cv2.convexHull(lm.astype(np.float32))
    if cv2.contourArea(hull) < 1e-6:  # collinear landmarks: distance to the segment
        d = np.min(np.linalg.norm(pts[:, None] - lm[None], axis=-1), axis=1)
        return d - grow
    out = np.array([-cv2.pointPolygonTest(hull, (float(x), float(y)), True) if np.isfinite(x + y) else np.inf
                    for x, y in pts])
    return out - grow


# --- estimation ----------------------------------------------------------------------------------------------------

def _design(src_c) -> np.ndarray:
    """(2n, 4): rows ``[qx, -qy, 1, 0]``, ``[qy, qx, 0, 1]`` for centred reference points."""
    n = len(src_c)
    A = np.zeros((2 * n, 4))
    A[0::2, 0], A[0::2, 1], A[0::2, 2] = src_c[:, 0], -src_c[:, 1], 1.0
    A[1::2, 0], A[1::2, 1], A[1::2, 3] = src_c[:, 1], src_c[:, 0], 1.0
    return A


def _fit(src_c, dst_c, w) -> np.ndarray:
    A = _design(src_c)
    ww = np.repeat(w, 2)
    return np.linalg.solve(A.T @ (A * ww[:, None]), A.T @ (ww * dst_c.reshape(-1)))


def _residuals(theta, src_c, dst_c) -> np.ndarray:
    return dst_c - (_design(src_c) @ theta).reshape(-1, 2)


def _tukey(u) -> np.ndarray:
    return np.where(np.abs(u) < 1.0, (1.0 - u**2) ** 2, 0.0)


def _feature_similarity(src_c, dst_c, *, min_features: int, ransac_px: float):
    """(theta, inlier mask) of one frame from matched features (RANSAC, then Tukey IRLS), or None."""
    if len(src_c) < min_features:
        return None
    M, inl = cv2.estimateAffinePartial2D(src_c.astype(np.float32), dst_c.astype(np.float32), method=cv2.RANSAC,
                                         ransacReprojThreshold=ransac_px, maxIters=2000, confidence=0.999,
                                         refineIters=0)
    if M is None or inl is None or int(inl.sum()) < min_features:
        return None
    w = inl.ravel().astype(float)
    theta = _fit(src_c, dst_c, w)
    for _ in range(5):
        r = np.linalg.norm(_residuals(theta, src_c, dst_c), axis=1)
        # per-axis scale: the norm of a 2-D Gaussian residual has median sigma sqrt(2 ln 2)
        sig = max(float(np.median(r[w > 0])) / math.sqrt(2.0 * math.log(2.0)), 1e-3)
        w = _tukey(r / (4.685 * sig))
        if int((w > 0).sum()) < min_features:
            return None
        theta = _fit(src_c, dst_c, w)
    return theta, w > 0


def _as_uint8(img: np.ndarray, gain: float) -> np.ndarray:
    return np.clip(np.rint(img * (255.0 * gain)), 0, 255).astype(np.uint8)


def _compose(params, delta):
    """``W(theta) o W(delta)^-1``: ``z' = z / z_d``, ``t' = t - z t_d / z_d`` (the inverse-compositional update)."""
    z = params[0] + 1j * params[1]
    t = params[2] + 1j * params[3]
    zd = 1.0 + delta[0] + 1j * delta[1]
    td = delta[2] + 1j * delta[3]
    zn = z / zd
    tn = t - zn * td
    return np.array([zn.real, zn.imag, tn.real, tn.imag])


def _compose_to_reference(params, cov, ref_params, ref_cov):
    """``T_k = S_k o R^-1`` with its covariance (the reference's error added, correlation between them ignored)."""
    z = params[:, 0] + 1j * params[:, 1]
    t = params[:, 2] + 1j * params[:, 3]
    zr = ref_params[0] + 1j * ref_params[1]
    tr = ref_params[2] + 1j * ref_params[3]
    zn = z / zr
    tn = t - zn * tr
    out = np.stack([zn.real, zn.imag, tn.real, tn.imag], axis=-1)
    T = len(params)
    Jk = np.zeros((T, 4, 4))
    Jk[:, 0:2, 0:2] = _cmul_matrix(np.full(T, 1.0 / zr))
    Jk[:, 2:4, 0:2] = _cmul_matrix(np.full(T, -tr / zr))
    Jk[:, 2:4, 2:4] = np.eye(2)
    Jr = np.zeros((T, 4, 4))
    Jr[:, 0:2, 0:2] = _cmul_matrix(-z / zr**2)
    Jr[:, 2:4, 0:2] = _cmul_matrix(z * tr / zr**2)
    Jr[:, 2:4, 2:4] = _cmul_matrix(-zn)
    new_cov = Jk @ cov @ np.swapaxes(Jk, 1, 2) + Jr @ ref_cov @ np.swapaxes(Jr, 1, 2)
    return out, new_cov


def _static_mask(shape, landmarks, s: RegistrationSettings) -> np.ndarray:
    """uint8 (H, W): 255 where a pixel may be used (inside the border, outside the moving region)."""
    h, w = shape
    mask = np.zeros((h, w), np.uint8)
    b = int(math.ceil(s.border_px))
    mask[b:h - b, b:w - b] = 255
    if landmarks is None:
        return mask
    lm = landmarks[np.isfinite(landmarks).all(axis=-1)]
    if len(lm) == 0:
        return mask
    grow = s.mask_margin_px + s.mask_margin * (float(np.ptp(lm, axis=0).max()) if len(lm) > 1 else 0.0)
    r = max(int(math.ceil(grow)), 1)
    if len(lm) >= 3:
        hull = np.rint(cv2.convexHull(lm.astype(np.float32))).astype(np.int32)
        cv2.fillConvexPoly(mask, hull, 0)
        cv2.polylines(mask, [hull], True, 0, thickness=2 * r + 1)
    for x, y in lm:
        cv2.circle(mask, (int(round(x)), int(round(y))), r, 0, -1)
    return mask


def _warp(img, params, center) -> np.ndarray:
    """The frame resampled into the reference geometry."""
    return resample_image(img, _matrices(params, center))


#: The dense fit's score is summed over square pixel blocks for its covariance: about this many blocks
#: per image, of 8 to 32 px a side.
_BLOCKS = 400


class _Dense:
    """The reference image's pixels the dense fit uses, with their steepest-descent images (inverse compositional)."""

    def __init__(self, ref: np.ndarray, ref_mask: np.ndarray, center, *, max_pixels: int, smooth_px: float):
        """``ref``: the reference image, already smoothed by ``smooth_px``; NaN where it has no value."""
        h, w = ref.shape
        self.smooth_px = smooth_px
        self.center = np.asarray(center, dtype=float)
        gx, gy = self._gradients(ref)
        g2 = gx**2 + gy**2
        use = (ref_mask > 0) & np.isfinite(ref) & np.isfinite(g2)
        if use.sum() > 0:  # the smoother half of the image adds little but time
            use &= g2 >= np.quantile(g2[use], 0.5)
        ys, xs = np.nonzero(use)
        stride = max(1, -(-len(xs) // max_pixels))  # spread evenly over the image (raster order)
        self.iy, self.ix = ys[::stride], xs[::stride]
        self.xs, self.ys = self.ix.astype(np.float64), self.iy.astype(np.float64)
        self.R, self.sd = self._at_pixels(ref, gx, gy)
        side = int(np.clip(math.sqrt(h * w / _BLOCKS), 8, 32))
        self.block = (self.iy // side) * ((w + side - 1) // side) + self.ix // side
        self.n_blocks = int(self.block.max()) + 1 if len(self.block) else 0

    @staticmethod
    def _gradients(img):
        clean = np.nan_to_num(img, nan=0.0).astype(np.float32)
        gx = cv2.Scharr(clean, cv2.CV_32F, 1, 0) / 32.0
        gy = cv2.Scharr(clean, cv2.CV_32F, 0, 1) / 32.0
        bad = ~np.isfinite(img)
        if bad.any():  # a gradient that reaches a pixel without value is not one
            near = cv2.dilate(bad.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
            gx[near], gy[near] = np.nan, np.nan
        return gx, gy

    def _at_pixels(self, ref, gx, gy):
        qx, qy = self.xs - self.center[0], self.ys - self.center[1]
        Rx, Ry = gx[self.iy, self.ix].astype(np.float64), gy[self.iy, self.ix].astype(np.float64)
        sd = np.stack([Rx * qx + Ry * qy, -Rx * qy + Ry * qx, Rx, Ry], axis=1)  # (N, 4)
        return ref[self.iy, self.ix].astype(np.float64), sd

    def with_reference(self, ref) -> "_Dense":
        """The same pixels with another reference image (a frame's leave-one-out reference)."""
        other = object.__new__(_Dense)
        other.__dict__.update(self.__dict__)
        gx, gy = self._gradients(ref)
        other.R, other.sd = self._at_pixels(ref, gx, gy)
        return other

    @staticmethod
    def smooth_image(img, smooth_px: float) -> np.ndarray:
        """Both images are smoothed alike: the noise's gradients would otherwise pose as texture."""
        img = np.asarray(img, dtype=np.float32)
        if smooth_px <= 0:
            return img
        return cv2.GaussianBlur(img, (0, 0), smooth_px, borderType=cv2.BORDER_REFLECT101)

    def smooth(self, img) -> np.ndarray:
        return self.smooth_image(img, self.smooth_px)

    def sample(self, coeffs, params):
        """The frame's grey levels at ``W(q; params)`` of every used reference pixel ``q`` (cubic spline)."""
        from scipy import ndimage

        m = _matrices(params, self.center)
        mx = m[0, 0] * self.xs + m[0, 1] * self.ys + m[0, 2]
        my = m[1, 0] * self.xs + m[1, 1] * self.ys + m[1, 2]
        return ndimage.map_coordinates(coeffs, [my, mx], order=3, mode="mirror", prefilter=False), mx, my

    def fit(self, img, frame_mask, params, *, iterations: int = 8):
        """Gauss-Newton (inverse compositional) with a gain and an offset; ``(params, cov, rms grey, n)`` or None."""
        from scipy import ndimage

        h, w = img.shape
        coeffs = ndimage.spline_filter(self.smooth(img).astype(np.float64), order=3, mode="mirror")
        reach = float(np.hypot(*self.center))
        N = len(self.R)
        alpha, beta = 1.0, 0.0
        weights = np.ones(N)
        J = np.empty((N, 6))
        for it in range(iterations):
            F, mx, my = self.sample(coeffs, params)
            ok = (mx >= 0) & (mx <= w - 1) & (my >= 0) & (my <= h - 1) & np.isfinite(self.R) \
                & np.isfinite(self.sd).all(axis=1)
            if frame_mask is not None:
                ix = np.clip(np.rint(mx).astype(int), 0, w - 1)
                iy = np.clip(np.rint(my).astype(int), 0, h - 1)
                ok &= frame_mask[iy, ix] > 0
            r = np.where(ok, F - (alpha * self.R + beta), 0.0)
            if ok.sum() < 100:
                return None
            sig = max(1.4826 * float(np.median(np.abs(r[ok] - np.median(r[ok])))), 1e-6)
            weights = np.where(ok, _tukey(r / (4.685 * sig)), 0.0)
            J[:, :4] = np.where(ok[:, None], alpha * self.sd, 0.0)
            J[:, 4] = np.where(ok, self.R, 0.0)
            J[:, 5] = 1.0
            Jw = J * weights[:, None]
            H = J.T @ Jw
            try:
                step = np.linalg.solve(H, Jw.T @ r)
            except np.linalg.LinAlgError:
                return None
            params = _compose(params, step[:4])
            alpha += step[4]
            beta += step[5]
            if np.hypot(step[2], step[3]) + np.hypot(step[0], step[1]) * reach < 1e-4:  # px at the corners
                break
        # the covariance: the sandwich H^-1 V H^-1, V summed over pixel blocks (noise correlated over a few
        # pixels, and model errors, are counted as they are; no noise model is assumed)
        F, _, _ = self.sample(coeffs, params)
        r = np.where(weights > 0, F - (alpha * self.R + beta), 0.0)
        g = Jw * r[:, None]
        keep = weights > 0
        G = np.stack([np.bincount(self.block[keep], weights=g[keep, j], minlength=self.n_blocks)
                      for j in range(6)], axis=1)
        V = G.T @ G
        Hi = np.linalg.inv(H)
        cov_step = (Hi @ V @ Hi)[:4, :4]
        z = params[0] + 1j * params[1]
        Jc = np.zeros((4, 4))  # d params / d step at step = 0: -z times each complex part
        Jc[0:2, 0:2] = -_cmul_matrix(z)
        Jc[2:4, 2:4] = -_cmul_matrix(z)
        cov = Jc @ cov_step @ Jc.T
        rms = float(np.sqrt(np.sum(weights * r**2) / max(weights.sum(), 1.0)))
        return params, cov, rms, int(keep.sum())

#: Frames averaged into the reference image.
_REFERENCE_FRAMES = 15


def _apply(params, points, center) -> np.ndarray:
    """``p = c + z (q - c) + t`` for (N, 2) points and one transform."""
    m = _matrices(params, center)
    return points @ m[:, :2].T + m[:, 2]


def _nan_median(stack) -> np.ndarray:
    """Per-pixel median over axis 0 of the finite values (NaN where none)."""
    srt = np.sort(stack, axis=0)  # NaN last
    n = np.isfinite(srt).sum(axis=0)
    lo = np.take_along_axis(srt, np.maximum((n - 1) // 2, 0)[None], axis=0)[0]
    hi = np.take_along_axis(srt, np.maximum(n // 2, 0)[None], axis=0)[0]
    return np.where(n > 0, 0.5 * (lo + hi), np.nan).astype(np.float32)


class _Reference:
    """The reference image: up to ``_REFERENCE_FRAMES`` frames resampled into the reference geometry, smoothed.

    Per pixel the mean of the frames that agree with their median there
    (the athlete, where it passes, does not). A frame that is one of them
    is fitted against the reference without itself (:meth:`dense_for`):
    its own noise would pull its fit; the reference's noise is common to
    every other frame.
    """

    def __init__(self, read, mask_of, pick, transforms, center, s: RegistrationSettings):
        first = read(int(pick[0]))
        h, w = first.shape
        self.pick = {int(k): i for i, k in enumerate(pick)}
        stack = np.empty((len(pick), h, w), np.float32)
        for i, k in enumerate(pick):
            img = first if i == 0 else read(int(k))
            # OpenCV's warp rounds positions to 1/32 px: harmless here (a shift of the reference common to
            # every frame, 1/14 of it between leave-one-out references), not in the fit's sampling
            m = _matrices(transforms[k], center)
            stack[i] = cv2.warpAffine(_Dense.smooth_image(img, s.smooth_px), m, (w, h),
                                      flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT101)
            moved = cv2.warpAffine(mask_of(int(k)), m, (w, h), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                                   borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            stack[i][moved == 0] = np.nan
        median = _nan_median(stack)
        self.total = np.zeros((h, w), np.float64)
        self.count = np.zeros((h, w), np.float64)
        self.agree = np.zeros((len(pick), h, w), bool)
        for i in range(len(pick)):
            use = np.isfinite(stack[i]) & np.isfinite(median)
            if use.sum() < 100:
                continue
            x, y = stack[i][use].astype(np.float64), median[use].astype(np.float64)
            gain = float(np.cov(x, y)[0, 1] / max(np.var(x), 1e-12))
            offset = float(y.mean() - gain * x.mean())
            stack[i] = gain * stack[i] + offset  # the exposure matched to the median's
            diff = np.abs(stack[i] - median)
            sig = 1.4826 * float(np.median(diff[use]))
            self.agree[i] = use & (diff <= 4.0 * max(sig, 1e-6))
            self.total[self.agree[i]] += stack[i][self.agree[i]]
            self.count[self.agree[i]] += 1.0
        self.stack = stack
        with np.errstate(invalid="ignore", divide="ignore"):
            image = np.where(self.count >= 1, self.total / self.count, np.nan).astype(np.float32)
        mask = ((self.count >= 2) & (_static_mask((h, w), None, s) > 0)).astype(np.uint8) * 255
        self.dense = _Dense(image, mask, center, max_pixels=s.max_pixels, smooth_px=s.smooth_px)
        if len(self.dense.R) < 100:
            raise ValueError("frames: the frames have too few still, textured pixels to register on")

    def dense_for(self, k: int) -> "_Dense":
        i = self.pick.get(int(k))
        if i is None:
            return self.dense
        rest = self.count - self.agree[i]
        with np.errstate(invalid="ignore", divide="ignore"):
            loo = np.where(rest >= 1, (self.total - np.where(self.agree[i], self.stack[i], 0.0)) / rest, np.nan)
        return self.dense.with_reference(loo.astype(np.float32))


def _fit_frames(read, mask_of, ref: _Reference, start, tick, frames=None):
    """The dense fits of ``frames`` (default all) against the reference, from ``start`` (or the previous fit)."""
    T = len(start)
    params = np.full((T, 4), np.nan)
    cov = np.full((T, 4, 4), np.nan)
    rms = np.full(T, np.nan)
    n = np.zeros(T, dtype=int)
    prev = IDENTITY.copy()
    for k in range(T) if frames is None else frames:
        tick()
        img = read(k)
        if img is None:
            continue
        fit = ref.dense_for(k).fit(img, None if mask_of is None else mask_of(k),
                                   start[k] if np.isfinite(start[k, 0]) else prev)
        if fit is None:
            continue
        params[k], cov[k], rms[k], n[k] = fit
        prev = params[k]
    return params, cov, rms, n


def register_frames(frames, *, moving_px=None, reference_image=None, settings: RegistrationSettings | None = None,
                    progress=None) -> Registration:
    """Each frame's similarity to the reference geometry, from what does not move (module docstring).

    Parameters
    ----------
    frames : vision.FrameSource or sequence of (H, W) float arrays
        One camera's frames, grey in [0, 1]. A frame that cannot be read
        (:class:`vision.FrameError`) gets no registration.
    moving_px : (T, K, 2) float, px, optional
        The tracked landmarks of each frame (any status; NaN where none):
        the convex hull of a frame's landmarks, grown by the settings'
        margins, is its moving region and is not used. Without them the
        robust fit alone rejects what moves.
    reference_image : (H, W) float array, optional
        An image of the same camera whose geometry the calibration
        describes (a trial's ``calibration_images/<camera>.png``): the
        transforms are composed with its own (fitted like a frame, from its
        background corners, against the reference image), so that it is the
        identity, and its uncertainty is added to every frame's. Without it
        (or when it cannot be fitted; a note says so) the reference is
        ``settings.reference_frame``.
    settings : RegistrationSettings, optional
    progress : callable, optional
        ``progress(done, total)`` as frames are done (three passes).

    Returns
    -------
    Registration
        Its ``moving`` says whether the motion is significant; the
        transforms are the estimates either way.

    Raises
    ------
    ValueError
        Fewer than two frames, frames of different sizes, a ``moving_px``
        of the wrong shape, a reference frame the camera does not have, or
        an anchor frame without texture to register on.
    """
    from .frames import FrameError

    s = RegistrationSettings() if settings is None else settings
    if not isinstance(s, RegistrationSettings):
        raise TypeError(f"settings: expected a RegistrationSettings, got {type(s).__name__}")
    T = len(frames)
    if T < 2:
        raise ValueError(f"frames: expected at least 2 frames to register, got {T}")
    if s.reference_frame >= T:
        raise ValueError(f"reference_frame: expected -1 or a frame 0..{T - 1}, got {s.reference_frame}")
    moving = None
    if moving_px is not None:
        moving = np.asarray(moving_px, dtype=float)
        if moving.ndim != 3 or moving.shape[0] != T or moving.shape[2] != 2:
            raise ValueError(f"moving_px: expected shape ({T}, K, 2), got {moving.shape}")

    ref_img = None
    if reference_image is not None:
        ref_img = np.asarray(reference_image, dtype=np.float32)
        if ref_img.ndim != 2:
            raise ValueError(f"reference_image: expected a 2-D grey image, got shape {ref_img.shape}")

    def read(k):
        try:
            img = np.asarray(frames[k], dtype=np.float32)
        except FrameError:
            return None
        if img.shape != (h, w):
            raise ValueError(f"frames: frame {k} is {img.shape[1]}x{img.shape[0]} px, expected {w}x{h} px")
        return img

    def mask_of(k):
        return _static_mask((h, w), None if moving is None else moving[k], s)

    done = [0]
    total = 2 * T + min(T, _REFERENCE_FRAMES)

    def tick():
        done[0] += 1
        if progress is not None:
            progress(done[0], total)

    anchor = max(s.reference_frame, 0)
    first = None
    while first is None and anchor < T:
        try:
            first = np.asarray(frames[anchor], dtype=np.float32)
        except FrameError:
            anchor += 1
    if first is None:
        raise ValueError("frames: no frame could be read")
    h, w = first.shape
    if ref_img is not None and ref_img.shape != (h, w):
        raise ValueError(f"reference_image: expected {w}x{h} px like the frames, got "
                         f"{ref_img.shape[1]}x{ref_img.shape[0]} px")
    center = _center((w, h))
    notes: list[str] = []

    # pass 1: background corners of the anchor followed by Lucas-Kanade, a robust fit per frame
    a_img = first
    a_mask = mask_of(anchor)
    a_med = float(np.median(a_img[a_mask > 0])) if (a_mask > 0).any() else float(np.median(a_img))
    a8 = _as_uint8(a_img, 1.0)
    corners = cv2.goodFeaturesToTrack(a8, maxCorners=s.max_features, qualityLevel=0.001,
                                      minDistance=float(s.window_px), mask=a_mask, blockSize=7)
    if corners is None or len(corners) < s.min_features:
        raise ValueError(f"frames: frame {anchor} has {0 if corners is None else len(corners)} corners in its static "
                         f"region (expected at least {s.min_features}: a textured background, fiducials or the film's "
                         "edges)")
    src = corners.reshape(-1, 2).astype(np.float64)
    lk = dict(winSize=(s.window_px, s.window_px), maxLevel=s.pyramid_levels,
              criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 50, 1e-3))
    ransac_px = max(4.0 * s.max_fb_px, 1.0)
    coarse = np.full((T, 4), np.nan)
    feats: list = [None] * T  # (features used, their frame positions) per frame

    def features(img, mask, prev):
        """The anchor's corners found in ``img`` (Lucas-Kanade from ``prev``), a robust similarity: (theta, idx, pos)."""
        med = float(np.median(img[mask > 0])) if (mask > 0).any() else float(np.median(img))
        img8 = _as_uint8(img, a_med / med if med > 0 else 1.0)
        guess = _apply(prev, src, center)
        fwd, st, _ = cv2.calcOpticalFlowPyrLK(a8, img8, src.astype(np.float32), guess.astype(np.float32),
                                              flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk)
        back, st2, _ = cv2.calcOpticalFlowPyrLK(img8, a8, fwd, src.astype(np.float32).copy(),
                                                flags=cv2.OPTFLOW_USE_INITIAL_FLOW, **lk)
        fwd = fwd.reshape(-1, 2).astype(np.float64)
        ok = (st.ravel() == 1) & (st2.ravel() == 1)
        ok &= np.linalg.norm(back.reshape(-1, 2) - src, axis=1) <= s.max_fb_px
        ok &= (fwd[:, 0] >= 0) & (fwd[:, 0] <= w - 1) & (fwd[:, 1] >= 0) & (fwd[:, 1] <= h - 1)
        idx = np.flatnonzero(ok)
        ok[idx] = mask[np.rint(fwd[idx, 1]).astype(int), np.rint(fwd[idx, 0]).astype(int)] > 0
        fit = _feature_similarity(src[ok] - center, fwd[ok] - center, min_features=s.min_features,
                                  ransac_px=ransac_px)
        if fit is None:
            return None
        return fit[0], np.flatnonzero(ok)[fit[1]], fwd[ok][fit[1]]

    prev = IDENTITY.copy()
    for k in range(T):
        img = a_img if k == anchor else read(k)
        tick()
        if img is None:
            notes.append(f"frame {k}: could not be read; no registration")
            continue
        if k == anchor:
            coarse[k] = IDENTITY
            feats[k] = (np.arange(len(src)), src.copy())
            continue
        found = features(img, mask_of(k), prev)
        if found is None:
            continue
        coarse[k] = prev = found[0]
        feats[k] = found[1:]

    # the reference image: the frames resampled into the anchor's geometry and smoothed, up to 15 of them spread
    # over the trial; per pixel the mean of those that agree with their median (where the athlete passes, it
    # does not). Each of those frames is fitted against the reference without itself (its own noise would
    # pull the fit towards it); the reference's noise is common to all the others.
    good = np.flatnonzero(np.isfinite(coarse[:, 0]))
    if len(good) < 2:
        raise ValueError(f"frames: {len(good)} frame(s) could be registered (expected at least 2; each needs "
                         f"{s.min_features} background features that agree)")
    pick = good[np.unique(np.linspace(0, len(good) - 1, min(len(good), _REFERENCE_FRAMES)).round().astype(int))]
    start = coarse
    frame_masks = mask_of if moving is not None else None
    # first the reference's own frames, from the features' transforms; then the reference again from
    # theirs, and every frame against it
    ref = _Reference(read, mask_of, pick, start, center, s)
    first_fit = _fit_frames(read, frame_masks, ref, start, tick, frames=[int(k) for k in pick])[0]
    start = np.where(np.isfinite(first_fit[:, :1]), first_fit, coarse)
    ref = _Reference(read, mask_of, pick, start, center, s)
    params, cov, rms_grey, n_in = _fit_frames(read, frame_masks, ref, start, tick)
    resid = np.full(T, np.nan)
    for k in range(T):
        if feats[k] is not None and np.isfinite(params[k, 0]):
            i, pos = feats[k]
            resid[k] = float(np.sqrt(np.mean((pos - _apply(params[k], src[i], center)) ** 2)))
    good = np.isfinite(params[:, 0])
    missing = np.flatnonzero(~good)
    if len(missing):
        notes.append(f"{len(missing)} frame(s) without a registration: "
                     f"{', '.join(str(int(k)) for k in missing[:10])}{' ...' if len(missing) > 10 else ''}")
    if good.sum() < 1:
        raise ValueError("frames: no frame could be registered to the reference image")
    # the reference geometry: the reference image's, the chosen frame's, or the average pose
    exclude = s.reference_frame if s.reference_frame >= 0 else None
    by_image = False
    if ref_img is not None:
        found = features(ref_img, _static_mask((h, w), None, s), IDENTITY)
        start_img = found[0] if found is not None else np.nanmean(params[good], axis=0)
        fit = ref.dense.fit(ref_img, None, start_img)
        if fit is None:
            notes.append("reference_image: too little still texture in common with the frames; "
                         "the reference is " + ("the average pose" if exclude is None else f"frame {exclude}"))
        else:
            params[good], cov[good] = _compose_to_reference(params[good], cov[good], fit[0], fit[1])
            by_image, exclude = True, None
    if not by_image and s.reference_frame >= 0 and good[s.reference_frame]:
        r = s.reference_frame
        ref_p, ref_c = params[r].copy(), cov[r].copy()
        params[good], cov[good] = _compose_to_reference(params[good], cov[good], ref_p, ref_c)
        params[r], cov[r] = IDENTITY, np.zeros((4, 4))
    elif not by_image:
        if s.reference_frame >= 0:
            notes.append(f"reference frame {s.reference_frame} has no registration; the reference is the average pose")
            exclude = None
        mean = params[good].mean(axis=0)
        params[good], cov[good] = _compose_to_reference(params[good], cov[good], mean, np.zeros((4, 4)))
    chi2 = np.full(T, np.nan)
    dev = params - IDENTITY
    for k in np.flatnonzero(good):
        if exclude is not None and k == exclude:
            continue
        try:
            chi2[k] = float(dev[k] @ np.linalg.solve(cov[k], dev[k]))
        except np.linalg.LinAlgError:
            pass
    n_good = int(np.isfinite(chi2).sum())
    frame_limit = float(stats.chi2.isf(s.p_value / max(n_good, 1), 4))
    # the largest displacement a frame's transform makes in the image (at its corners), px
    corners = np.array([[0.0, 0.0], [w - 1.0, 0.0], [0.0, h - 1.0], [w - 1.0, h - 1.0]]) - center
    zq = (params[:, 0] - 1.0 + 1j * params[:, 1])[:, None] * (corners[:, 0] + 1j * corners[:, 1])[None]
    reach = np.max(np.abs(zq + (params[:, 2] + 1j * params[:, 3])[:, None]), axis=1)
    significant = (chi2 > frame_limit) & (reach > s.min_motion_px)
    is_moving = bool(n_good >= 1 and significant.any())
    dof = 4 * max(n_good - (1 if (exclude is None and not by_image) else 0), 1)
    reference = -2 if by_image else (exclude if exclude is not None else -1)
    return Registration(center_px=center, params=params, cov=cov, residual_px=resid, n_features=n_in,
                        chi2=chi2, chi2_total=float(np.nansum(chi2)), chi2_dof=dof, frame_limit=frame_limit,
                        moving=is_moving, reference_frame=reference, image_size=(w, h),
                        residual_grey=rms_grey * 255.0, notes=tuple(notes))
