"""The static background of a camera: textured ground, throwing circle, backdrop.

Computed once per camera. Every pixel's viewing ray (``calib.pixel_rays``,
so lens distortion included) meets the ground ``z = 0`` or a vertical
cylindrical backdrop (150 m, or 3 camera distances, from the circle centre).
Both carry a smooth random texture painted on the world (the same in every
camera): a sum of
sinusoids, each attenuated by the Gaussian (sigma 0.5 px) response at its
local image frequency, which the Jacobian of the pixel-to-surface map gives,
so that nothing aliases even at grazing angles. The ground is concrete inside
the throwing circle (2.135 m inner diameter), whose rim is a 5 cm white band;
these edges and the horizon are anti-aliased with a box filter of their local
pixel scale. Grey levels are floats of the 8-bit scale. ``settings.background``
turns the venue into stands full of spectators or a dark hall
(:func:`~vision.synth.dress_background`).
"""

from __future__ import annotations

import math

import numpy as np

from calib import Camera, check_camera, pixel_rays

from .backdrops import dress_background
from .body import CIRCLE_RADIUS_M
from .scene import SynthSettings, check_settings

__all__ = ["render_background", "RIM_WIDTH_M"]

#: Width of the white rim band outside the circle's inner edge (m).
RIM_WIDTH_M = 0.05
_RIM_GREY = 235.0
_BACKDROP_RADIUS_M = 150.0  # at least; 3 camera distances for far cameras
_AA_SIGMA_PX = 0.5
_STREAM_TEXTURE = 0


def _texture_params(seed: int, backdrop_radius_m: float):
    rng = np.random.default_rng([seed, _STREAM_TEXTURE])
    n = 32
    lam = np.exp(rng.uniform(math.log(0.06), math.log(3.0), n))
    theta = rng.uniform(0, 2 * math.pi, n)
    ground = (
        2 * math.pi / lam * np.cos(theta),
        2 * math.pi / lam * np.sin(theta),
        rng.uniform(0, 2 * math.pi, n),
        np.sqrt(lam / lam.sum()) * 30.0,
    )
    lam_b = np.exp(rng.uniform(math.log(0.5), math.log(30.0), n))
    theta_b = rng.uniform(0, 2 * math.pi, n)
    m = np.round(2 * math.pi * backdrop_radius_m * np.cos(theta_b) / lam_b)  # integer: seamless in azimuth
    backdrop = (
        m,
        2 * math.pi / lam_b * np.sin(theta_b),
        rng.uniform(0, 2 * math.pi, n),
        np.sqrt(lam_b / lam_b.sum()) * 36.0,
    )
    return ground, backdrop


def _sinusoids(s1, s2, J, params, where):
    """Sum of anti-aliased sinusoids at surface coordinates ``s1, s2`` where ``where``.

    Each sinusoid is attenuated by the Gaussian (sigma 0.5 px) response at
    its local image frequency, so that no component aliases.
    """
    k1s, k2s, phases, amps = params
    out = np.zeros(s1.shape, dtype=np.float32)
    idx = np.flatnonzero(where)
    if idx.size == 0:
        return out
    f32 = np.float32
    a1 = s1.ravel()[idx].astype(f32)
    a2 = s2.ravel()[idx].astype(f32)
    j = [g.ravel()[idx].astype(f32) for g in J]
    acc = np.zeros(idx.size, dtype=f32)
    c = f32(-0.5 * _AA_SIGMA_PX**2)
    for k1, k2, ph, a in zip(k1s, k2s, phases, amps, strict=True):
        k1, k2, ph, a = f32(k1), f32(k2), f32(ph), f32(a)
        fx = k1 * j[0] + k2 * j[2]  # image angular frequency (rad/px) along x
        fy = k1 * j[1] + k2 * j[3]  # and along y
        att = np.exp(c * (fx * fx + fy * fy))
        acc += a * att * np.cos(k1 * a1 + k2 * a2 + ph)
    out.ravel()[idx] = acc
    return out


def _jacobian(a1, a2):
    """``(da1/dx, da1/dy, da2/dx, da2/dy)`` per pixel by central differences."""
    g1y, g1x = np.gradient(a1)
    g2y, g2x = np.gradient(a2)
    return g1x, g1y, g2x, g2y


def _edge(value, level, gx, gy):
    """Box-filtered fraction of each pixel where ``value < level``."""
    scale = np.hypot(gx, gy) + 1e-12
    return np.clip((level - value) / scale + 0.5, 0.0, 1.0)


def render_background(camera: Camera, settings: SynthSettings) -> np.ndarray:
    """The static background of one camera (ground, circle rim, backdrop).

    Parameters
    ----------
    camera : calib.Camera
    settings : SynthSettings
        ``seed`` sets the texture (the same in every camera: it is painted on
        the world) and ``distance_m`` the backdrop (a cylinder of radius
        ``max(150 m, 3 distance_m)``); ``background`` the venue.

    Returns
    -------
    (H, W) float32, grey levels
        No noise, blur or gain (see :func:`finish_image`).
    """
    camera = check_camera(camera)
    settings = check_settings(settings)
    w, h = camera.image_size
    radius = max(_BACKDROP_RADIUS_M, 3.0 * settings.distance_m, 3.0 * float(np.hypot(*camera.center_m[:2])))
    ground_p, backdrop_p = _texture_params(settings.seed, radius)
    ys, xs = np.mgrid[0:h, 0:w].astype(float)
    rays = pixel_rays(np.stack([xs, ys], axis=-1), camera)
    C = camera.center_m
    dz = rays[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        s_ground = np.where(dz < -1e-9, -C[2] / dz, np.inf)
    gx = C[0] + s_ground * rays[..., 0]
    gy = C[1] + s_ground * rays[..., 1]
    rho = np.hypot(gx, gy)
    finite = np.isfinite(rho) & (rho < 2 * radius)
    # Replace unusable ground coordinates so that gradients stay finite.
    gx = np.where(finite, gx, 0.0)
    gy = np.where(finite, gy, 0.0)
    rho_f = np.where(finite, rho, 2 * radius)
    J = _jacobian(gx, gy)
    # Ground texture: concrete inside the circle, a coarser surface outside.
    tex = _sinusoids(gx, gy, J, ground_p, finite & (rho_f < radius + 1.0))
    rgx = (gx * J[0] + gy * J[2]) / np.maximum(rho_f, 1e-9)
    rgy = (gx * J[1] + gy * J[3]) / np.maximum(rho_f, 1e-9)
    inside = _edge(rho_f, CIRCLE_RADIUS_M, rgx, rgy)
    rim = _edge(rho_f, CIRCLE_RADIUS_M + RIM_WIDTH_M, rgx, rgy) - inside
    ground = (1 - inside) * (95.0 + tex) + inside * (70.0 + 0.35 * tex)
    ground = ground * (1 - rim) + _RIM_GREY * rim
    # Backdrop: a cylinder around the circle, textured in (azimuth, height).
    a = rays[..., 0] ** 2 + rays[..., 1] ** 2
    b = 2 * (C[0] * rays[..., 0] + C[1] * rays[..., 1])
    c = C[0] ** 2 + C[1] ** 2 - radius**2
    s_back = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)
    px = C[0] + s_back * rays[..., 0]
    py = C[1] + s_back * rays[..., 1]
    pz = C[2] + s_back * rays[..., 2]
    phi = np.unwrap(np.unwrap(np.arctan2(py, px), axis=1), axis=0)
    Jb = _jacobian(phi, pz)
    on_ground = np.where(finite, _edge(rho_f, radius, rgx, rgy), 0.0)
    back = 125.0 + _sinusoids(phi, pz, Jb, backdrop_p, on_ground < 1.0) - 8.0 * np.tanh(pz / 5.0)
    footprint = np.maximum(np.hypot(radius * Jb[0], Jb[2]), np.hypot(radius * Jb[1], Jb[3]))
    ground, back = dress_background(settings.background, ground, back, -radius * phi, pz, footprint,
                                    seed=settings.seed)
    out = on_ground * ground + (1 - on_ground) * back
    return np.clip(out, 0.0, 255.0).astype(np.float32)
