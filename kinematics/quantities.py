"""Kinematic quantities with their uncertainty: distances, angles, path components, release.

Every function takes ``(T, 3)`` (or ``(..., 3)``) arrays and, optionally,
their covariances, and returns the quantity with its first-order standard
deviation (NaN when no covariance is given). Positions in m, velocities in
m/s, accelerations in m/s², angles in degrees.

Tangential and normal components along a path (for throws): with speed
``v = |v|`` and unit tangent ``e_t = v / |v|``,

.. math:: a_t = a \\cdot e_t, \\qquad a_n = |a - a_t e_t| = |v \\times a| / v,
          \\qquad \\rho = v^2 / a_n = v^3 / |v \\times a| ,

``rho`` the radius of curvature of the path. Release parameters: speed
``|v|``, angle to the horizontal ``atan2(v_z, sqrt(v_x^2 + v_y^2))``,
azimuth ``atan2(v_y, v_x)`` and height ``z`` at the release frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .uncertainty import first_order

__all__ = [
    "PathComponents",
    "Release",
    "distance",
    "joint_angle",
    "segment_angles",
    "path_components",
    "release_parameters",
]


def _vec(x, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim < 1 or arr.shape[-1] != 3:
        raise ValueError(f"{name}: expected an array of shape (..., 3), got {arr.shape}")
    return arr


def _blockdiag(covs, shape) -> np.ndarray | None:
    if all(c is None for c in covs):
        return None
    n = 3 * len(covs)
    out = np.zeros(shape + (n, n))
    for i, c in enumerate(covs):
        if c is not None:
            out[..., 3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = np.asarray(c, dtype=float)
    return out


def _with_sigma(func, x, cov):
    if cov is None:
        return np.asarray(func(x)), np.full(x.shape[:-1], np.nan)
    return first_order(func, x, cov)


def distance(a, b, *, cov_a=None, cov_b=None):
    """Distance ``|b - a|`` (m) and its sigma.

    Examples
    --------
    >>> d, s = distance([0.0, 0, 0], [3.0, 4, 0], cov_a=np.eye(3) * 1e-4, cov_b=np.eye(3) * 1e-4)
    >>> round(float(d), 9), round(float(s), 6)      # sqrt(2) cm along the line
    (5.0, 0.014142)
    """
    a, b = _vec(a, "a"), _vec(b, "b")
    a, b = np.broadcast_arrays(a, b)
    x = np.concatenate([a, b], axis=-1)
    return _with_sigma(lambda z: np.linalg.norm(z[..., 3:] - z[..., :3], axis=-1), x, _blockdiag([cov_a, cov_b], a.shape[:-1]))


def joint_angle(a, b, c, *, cov_a=None, cov_b=None, cov_c=None):
    """The angle at ``b`` between ``b->a`` and ``b->c``, degrees (0..180), and its sigma.

    Examples
    --------
    >>> float(joint_angle([1.0, 0, 0], [0.0, 0, 0], [0.0, 2, 0])[0])
    90.0
    """
    a, b, c = np.broadcast_arrays(_vec(a, "a"), _vec(b, "b"), _vec(c, "c"))

    def f(z):
        u, w = z[..., :3] - z[..., 3:6], z[..., 6:] - z[..., 3:6]
        return np.degrees(np.arctan2(np.linalg.norm(np.cross(u, w), axis=-1), np.sum(u * w, axis=-1)))

    return _with_sigma(f, np.concatenate([a, b, c], axis=-1), _blockdiag([cov_a, cov_b, cov_c], a.shape[:-1]))


def segment_angles(a, b, *, cov_a=None, cov_b=None):
    """Elevation (above the horizontal) and azimuth (from +x towards +y) of ``a->b``, degrees.

    Returns
    -------
    elevation_deg, sigma_elevation_deg, azimuth_deg, sigma_azimuth_deg : (...) float

    Examples
    --------
    >>> [round(float(v), 6) for v in segment_angles([0.0, 0, 0], [0.0, 1, 1])[::2]]
    [45.0, 90.0]
    """
    a, b = np.broadcast_arrays(_vec(a, "a"), _vec(b, "b"))
    x = np.concatenate([a, b], axis=-1)
    cov = _blockdiag([cov_a, cov_b], a.shape[:-1])

    def elev(z):
        d = z[..., 3:] - z[..., :3]
        return np.degrees(np.arctan2(d[..., 2], np.hypot(d[..., 0], d[..., 1])))

    def azim(z):
        d = z[..., 3:] - z[..., :3]
        return np.degrees(np.arctan2(d[..., 1], d[..., 0]))

    e, se = _with_sigma(elev, x, cov)
    z, sz = _with_sigma(azim, x, cov)
    return e, se, z, sz


@dataclass(frozen=True)
class PathComponents:
    """Tangential and normal components along a path (``(...)`` per sample), with sigmas."""

    speed_m_s: np.ndarray
    tangential_m_s2: np.ndarray
    normal_m_s2: np.ndarray
    radius_m: np.ndarray
    sigma_speed_m_s: np.ndarray
    sigma_tangential_m_s2: np.ndarray
    sigma_normal_m_s2: np.ndarray
    sigma_radius_m: np.ndarray


def path_components(velocity_m_s, acceleration_m_s2, *, cov_va=None) -> PathComponents:
    """Speed, tangential and normal acceleration and radius of curvature of a path.

    Parameters
    ----------
    velocity_m_s, acceleration_m_s2 : (..., 3) float
    cov_va : (..., 6, 6) float, optional
        Joint covariance of ``(v, a)`` (e.g. ``state_covariance(...)[..., 3:, 3:]``).

    Returns
    -------
    PathComponents

    Examples
    --------
    Uniform circular motion, radius 2 m at 3 m/s: ``a_n = 4.5``, ``a_t = 0``:

    >>> pc = path_components([0.0, 3.0, 0.0], [-4.5, 0.0, 0.0])
    >>> [round(float(v), 9) for v in (pc.speed_m_s, pc.tangential_m_s2, pc.normal_m_s2, pc.radius_m)]
    [3.0, 0.0, 4.5, 2.0]
    """
    v, a = np.broadcast_arrays(_vec(velocity_m_s, "velocity_m_s"), _vec(acceleration_m_s2, "acceleration_m_s2"))
    x = np.concatenate([v, a], axis=-1)

    def speed(z):
        return np.linalg.norm(z[..., :3], axis=-1)

    def tang(z):
        return np.sum(z[..., :3] * z[..., 3:], axis=-1) / np.linalg.norm(z[..., :3], axis=-1)

    def norm_(z):
        return np.linalg.norm(np.cross(z[..., :3], z[..., 3:]), axis=-1) / np.linalg.norm(z[..., :3], axis=-1)

    def radius(z):
        s = np.linalg.norm(z[..., :3], axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            return s**3 / np.linalg.norm(np.cross(z[..., :3], z[..., 3:]), axis=-1)

    with np.errstate(divide="ignore", invalid="ignore"):
        out = [_with_sigma(f, x, cov_va) for f in (speed, tang, norm_, radius)]
    return PathComponents(*(o[0] for o in out), *(o[1] for o in out))


@dataclass(frozen=True)
class Release:
    """Release parameters of a throw at one frame, with first-order sigmas."""

    frame: int
    speed_m_s: float
    angle_deg: float
    azimuth_deg: float
    height_m: float
    sigma_speed_m_s: float
    sigma_angle_deg: float
    sigma_azimuth_deg: float
    sigma_height_m: float


def release_parameters(position_m, velocity_m_s, *, frame: int | None = None, state_cov=None, search=None) -> Release:
    """Speed, angle, azimuth and height of a landmark (the hand, an implement) at release.

    Parameters
    ----------
    position_m, velocity_m_s : (T, 3) float
    frame : int, optional
        The release frame; default: detected as the frame of peak speed
        (within ``search``), which for a throw is the instant the implement
        leaves the hand to within a frame or two.
    state_cov : (T, 6, 6) float, optional
        Joint covariance of ``(position, velocity)`` per frame.
    search : slice, optional
        Frames where the release is sought.

    Returns
    -------
    Release

    Examples
    --------
    >>> p = np.zeros((5, 3)); p[:, 2] = 2.0
    >>> v = np.array([[1.0, 0, 1], [2, 0, 2], [9, 0, 9], [3, 0, 0], [1, 0, 0]])
    >>> r = release_parameters(p, v)
    >>> r.frame, round(r.speed_m_s, 6), round(r.angle_deg, 6), r.height_m
    (2, 12.727922, 45.0, 2.0)
    """
    p = _vec(position_m, "position_m")
    v = _vec(velocity_m_s, "velocity_m_s")
    if p.ndim != 2 or p.shape != v.shape:
        raise ValueError(f"position_m, velocity_m_s: expected two (T, 3) arrays, got {p.shape} and {v.shape}")
    T = p.shape[0]
    if frame is None:
        speed = np.linalg.norm(v, axis=-1)
        window = np.arange(T)[search if search is not None else slice(None)]
        sub = speed[window]
        if not np.isfinite(sub).any():
            raise ValueError("velocity_m_s: no finite velocity in the frames searched for the release")
        frame = int(window[np.nanargmax(sub)])
    if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)) or not 0 <= frame < T:
        raise ValueError(f"frame: expected a frame index from 0 to {T - 1}, got {frame!r}")
    x = np.concatenate([p[frame], v[frame]])
    cov = None if state_cov is None else np.asarray(state_cov, dtype=float)[frame]
    funcs = (
        lambda z: np.linalg.norm(z[..., 3:], axis=-1),
        lambda z: np.degrees(np.arctan2(z[..., 5], np.hypot(z[..., 3], z[..., 4]))),
        lambda z: np.degrees(np.arctan2(z[..., 4], z[..., 3])),
        lambda z: z[..., 2],
    )
    vals = [_with_sigma(f, x, cov) for f in funcs]
    return Release(int(frame), *(float(v_[0]) for v_ in vals), *(float(v_[1]) for v_ in vals))
