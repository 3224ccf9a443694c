"""The pinhole camera with OpenCV lens distortion.

A :class:`Camera` is a small frozen record; the operations on it are
functions, vectorised over any leading axes. Conventions (pixel origin at the
centre of the top-left pixel, world-to-camera ``rvec``/``tvec``, OpenCV
distortion order) are in ``docs/conventions.md``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = [
    "Camera",
    "project",
    "distort_points",
    "undistort_points",
    "pixel_rays",
    "look_at_camera",
]

_DIST_LENGTHS = (0, 4, 5, 8, 12)


def _as_float_tuple(value, name: str, length: int | None = None) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=float).ravel()
    if length is not None and arr.size != length:
        raise ValueError(f"{name}: expected {length} numbers, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite numbers, got {arr.tolist()}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class Camera:
    """A calibrated camera: intrinsics, OpenCV lens distortion and pose.

    Parameters
    ----------
    name : str
        The camera's name in the trial (e.g. ``"A"``).
    image_size : (2,) int, px
        ``(width, height)`` of the image in pixels.
    fx_px, fy_px : float, px
        Focal lengths in pixels.
    cx_px, cy_px : float, px
        Principal point in pixels, origin at the centre of the top-left pixel.
    dist : (0,), (4,), (5,), (8,) or (12,) float
        OpenCV distortion coefficients ``k1, k2, p1, p2, k3, k4, k5, k6,
        s1, s2, s3, s4`` (as many as given; the rest are zero).
    rvec : (3,) float, rad
        World-to-camera rotation as a Rodrigues vector.
    tvec_m : (3,) float, m
        World-to-camera translation: ``X_cam = R @ X_world + tvec_m``.

    Examples
    --------
    >>> cam = Camera("A", (640, 480), 800.0, 800.0, 319.5, 239.5)
    >>> cam.K[0].tolist()
    [800.0, 0.0, 319.5]
    >>> cam.center_m.tolist()
    [0.0, 0.0, 0.0]
    """

    name: str
    image_size: tuple[int, int]
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    dist: tuple[float, ...] = ()
    rvec: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tvec_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"name: expected a non-empty str, got {self.name!r}")
        size = np.asarray(self.image_size).ravel()
        if size.size != 2 or not np.all(np.mod(size, 1) == 0) or np.any(size <= 0):
            raise ValueError(
                f"image_size: expected (width, height) as two positive integers, got {self.image_size!r}"
            )
        object.__setattr__(self, "image_size", (int(size[0]), int(size[1])))
        for field in ("fx_px", "fy_px", "cx_px", "cy_px"):
            value = getattr(self, field)
            if not isinstance(value, (int, float, np.integer, np.floating)) or not math.isfinite(value):
                raise ValueError(f"{field}: expected a finite number, got {value!r}")
            object.__setattr__(self, field, float(value))
        if self.fx_px <= 0 or self.fy_px <= 0:
            raise ValueError(
                f"fx_px, fy_px: expected positive focal lengths, got {self.fx_px}, {self.fy_px}"
            )
        dist = _as_float_tuple(self.dist, "dist")
        if len(dist) not in _DIST_LENGTHS:
            raise ValueError(
                f"dist: expected 0, 4, 5, 8 or 12 OpenCV coefficients, got {len(dist)}"
            )
        object.__setattr__(self, "dist", dist)
        object.__setattr__(self, "rvec", _as_float_tuple(self.rvec, "rvec", 3))
        object.__setattr__(self, "tvec_m", _as_float_tuple(self.tvec_m, "tvec_m", 3))

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float: the intrinsic matrix (px)."""
        return np.array(
            [[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]]
        )

    @property
    def R(self) -> np.ndarray:
        """(3, 3) float: the world-to-camera rotation matrix."""
        return Rotation.from_rotvec(np.asarray(self.rvec)).as_matrix()

    @property
    def t(self) -> np.ndarray:
        """(3,) float, m: the world-to-camera translation."""
        return np.asarray(self.tvec_m, dtype=float)

    @property
    def center_m(self) -> np.ndarray:
        """(3,) float, m: the camera centre (projection centre) in the world."""
        return -self.R.T @ self.t

    @property
    def projection_matrix(self) -> np.ndarray:
        """(3, 4) float: ``K [R | t]``, world metres to ideal (undistorted) pixels."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @property
    def dist12(self) -> np.ndarray:
        """(12,) float: the distortion coefficients padded with zeros."""
        out = np.zeros(12)
        out[: len(self.dist)] = self.dist
        return out

    @property
    def has_distortion(self) -> bool:
        """True where any distortion coefficient is non-zero."""
        return any(v != 0.0 for v in self.dist)

    def replace(self, **changes) -> "Camera":
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)


def _check_points(points, name: str, dim: int) -> np.ndarray:
    arr = np.asarray(points, dtype=float)
    if arr.ndim < 1 or arr.shape[-1] != dim:
        raise ValueError(f"{name}: expected an array of shape (..., {dim}), got shape {arr.shape}")
    return arr


def check_camera(camera, name: str = "camera") -> Camera:
    """``camera`` if it is a :class:`Camera`, else a ``TypeError`` naming the parameter ``name``."""
    if not isinstance(camera, Camera):
        raise TypeError(f"{name}: expected a calib.Camera, got {type(camera).__name__}")
    return camera


def distort_normalized(xy: np.ndarray, d: np.ndarray) -> np.ndarray:
    """OpenCV's distortion model applied to normalised coordinates ``(..., 2)``: ``d`` is the 12-coefficient
    vector (:attr:`Camera.dist12` order)."""
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = d
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    r4 = r2 * r2
    r6 = r4 * r2
    radial = (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6)
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) + s1 * r2 + s2 * r4
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y + s3 * r2 + s4 * r4
    return np.stack([xd, yd], axis=-1)


def _undistort_normalized(xyd: np.ndarray, d: np.ndarray, iterations: int = 50) -> np.ndarray:
    """Invert :func:`distort_normalized` by Newton's method (to ~1e-15)."""
    xy = xyd.copy()
    h = 1e-7
    ex = np.array([h, 0.0])
    ey = np.array([0.0, h])
    for _ in range(iterations):
        f = distort_normalized(xy, d) - xyd
        if np.all(~np.isfinite(f) | (np.abs(f) < 1e-15)):
            break
        jx = (distort_normalized(xy + ex, d) - distort_normalized(xy - ex, d)) / (2 * h)
        jy = (distort_normalized(xy + ey, d) - distort_normalized(xy - ey, d)) / (2 * h)
        a, c = jx[..., 0], jx[..., 1]
        b, e = jy[..., 0], jy[..., 1]
        det = a * e - b * c
        with np.errstate(divide="ignore", invalid="ignore"):
            dx = (e * f[..., 0] - b * f[..., 1]) / det
            dy = (-c * f[..., 0] + a * f[..., 1]) / det
        xy = xy - np.stack([dx, dy], axis=-1)
    return xy


def project(points_m, camera: Camera) -> np.ndarray:
    """Project world points to (distorted) image pixels.

    Parameters
    ----------
    points_m : (..., 3) float, m
        World points.
    camera : Camera
        The camera.

    Returns
    -------
    (..., 2) float, px
        Image points ``(x, y)``, origin at the centre of the top-left pixel,
        lens distortion applied. Points on or behind the camera plane and
        NaN inputs give NaN.

    Examples
    --------
    >>> cam = Camera("A", (640, 480), 800.0, 800.0, 319.5, 239.5, tvec_m=(0, 0, 10))
    >>> project([[0.5, 0.0, 0.0]], cam).tolist()
    [[359.5, 239.5]]
    """
    camera = check_camera(camera)
    pts = _check_points(points_m, "points_m", 3)
    pc = pts @ camera.R.T + camera.t
    z = pc[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = pc[..., :2] / np.where(z > 0, z, np.nan)[..., None]
    if camera.has_distortion:
        xy = distort_normalized(xy, camera.dist12)
    out = np.empty_like(xy)
    out[..., 0] = camera.fx_px * xy[..., 0] + camera.cx_px
    out[..., 1] = camera.fy_px * xy[..., 1] + camera.cy_px
    return out


def _to_normalized(points_px: np.ndarray, camera: Camera) -> np.ndarray:
    out = np.empty_like(points_px)
    out[..., 0] = (points_px[..., 0] - camera.cx_px) / camera.fx_px
    out[..., 1] = (points_px[..., 1] - camera.cy_px) / camera.fy_px
    return out


def _from_normalized(xy: np.ndarray, camera: Camera) -> np.ndarray:
    out = np.empty_like(xy)
    out[..., 0] = camera.fx_px * xy[..., 0] + camera.cx_px
    out[..., 1] = camera.fy_px * xy[..., 1] + camera.cy_px
    return out


def undistort_points(points_px, camera: Camera) -> np.ndarray:
    """Remove lens distortion: distorted pixels to ideal pinhole pixels.

    Parameters
    ----------
    points_px : (..., 2) float, px
        Image points as seen (distorted).
    camera : Camera

    Returns
    -------
    (..., 2) float, px
        Where an ideal pinhole camera with the same ``K`` would see them.
        NaN stays NaN. Inverse of :func:`distort_points` to ~1e-9 px within
        the image.
    """
    camera = check_camera(camera)
    pts = _check_points(points_px, "points_px", 2)
    if not camera.has_distortion:
        return pts.copy()
    xy = _undistort_normalized(_to_normalized(pts, camera), camera.dist12)
    return _from_normalized(xy, camera)


def distort_points(ideal_px, camera: Camera) -> np.ndarray:
    """Apply lens distortion: ideal pinhole pixels to distorted pixels.

    Parameters
    ----------
    ideal_px : (..., 2) float, px
    camera : Camera

    Returns
    -------
    (..., 2) float, px
    """
    camera = check_camera(camera)
    pts = _check_points(ideal_px, "ideal_px", 2)
    if not camera.has_distortion:
        return pts.copy()
    xy = distort_normalized(_to_normalized(pts, camera), camera.dist12)
    return _from_normalized(xy, camera)


def pixel_rays(points_px, camera: Camera) -> np.ndarray:
    """Unit viewing rays, in world coordinates, through image points.

    The ray of pixel ``p`` starts at ``camera.center_m`` and passes through
    every world point that projects to ``p``.

    Parameters
    ----------
    points_px : (..., 2) float, px
        Distorted image points.
    camera : Camera

    Returns
    -------
    (..., 3) float
        Unit direction vectors in the world frame. NaN stays NaN.
    """
    camera = check_camera(camera)
    pts = _check_points(points_px, "points_px", 2)
    xy = _to_normalized(pts, camera)
    if camera.has_distortion:
        xy = _undistort_normalized(xy, camera.dist12)
    d_cam = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1)
    d_world = d_cam @ camera.R  # R.T @ d for each row
    return d_world / np.linalg.norm(d_world, axis=-1, keepdims=True)


def look_at_camera(
    name: str,
    *,
    position_m,
    target_m,
    image_size: tuple[int, int],
    focal_px: float,
    roll_deg: float = 0.0,
    dist=(),
    principal_px=None,
) -> Camera:
    """A camera at ``position_m`` whose optical axis passes through ``target_m``.

    The image ``y`` axis points as close to world ``-z`` (down) as the viewing
    direction allows; ``roll_deg`` then turns the camera about its optical
    axis (positive turns the image clockwise as seen by the camera).

    Parameters
    ----------
    name : str
    position_m, target_m : (3,) float, m
        Camera centre and a point on its optical axis.
    image_size : (2,) int, px
        ``(width, height)``.
    focal_px : float, px
        Focal length (square pixels).
    roll_deg : float, deg
    dist : sequence of float
        OpenCV distortion coefficients.
    principal_px : (2,) float, px, optional
        Principal point; the image centre ``((w - 1) / 2, (h - 1) / 2)`` if
        not given.

    Examples
    --------
    >>> cam = look_at_camera("A", position_m=(0, -20, 1), target_m=(0, 0, 1),
    ...                      image_size=(640, 480), focal_px=1000)
    >>> np.round(project([[0, 0, 1]], cam), 9).tolist()
    [[319.5, 239.5]]
    """
    pos = np.asarray(_as_float_tuple(position_m, "position_m", 3))
    tgt = np.asarray(_as_float_tuple(target_m, "target_m", 3))
    forward = tgt - pos
    norm = np.linalg.norm(forward)
    if norm == 0:
        raise ValueError("position_m, target_m: expected two different points, got the same one")
    forward /= norm
    down = np.array([0.0, 0.0, -1.0])
    right = np.cross(down, forward)
    if np.linalg.norm(right) < 1e-9:
        raise ValueError(
            "target_m: the camera looks straight up or down; the image axes are undefined"
        )
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    R = np.vstack([right, down, forward])
    if roll_deg:
        R = Rotation.from_rotvec([0.0, 0.0, math.radians(roll_deg)]).as_matrix() @ R
    t = -R @ pos
    w, h = image_size
    if principal_px is None:
        principal_px = ((w - 1) / 2.0, (h - 1) / 2.0)
    cx, cy = _as_float_tuple(principal_px, "principal_px", 2)
    return Camera(
        name,
        (w, h),
        float(focal_px),
        float(focal_px),
        cx,
        cy,
        tuple(dist),
        tuple(Rotation.from_matrix(R).as_rotvec()),
        tuple(t),
    )
