"""Synthetic checkerboard images seen through a known, distorted camera (lens-calibration fixture).

Each output pixel is supersampled on an ``s x s`` grid of sub-pixel points;
every sample is undistorted (``calib.pixel_rays``), its ray intersected with
the board plane and coloured by the parity of the square it hits, so edges
are antialiased by area and the true corner positions are exactly
``calib.project`` of the board corners.

Examples
--------
>>> from calib import Camera
>>> cam = Camera("L", (160, 120), 200.0, 200.0, 79.5, 59.5, (-0.2, 0.05, 0.0, 0.0))
>>> (rvec, tvec), = checkerboard_poses(cam, 1, inner_corners=(5, 4), square_m=0.04, distance_m=0.5)
>>> img, corners = render_checkerboard(cam, rvec=rvec, tvec_m=tvec, inner_corners=(5, 4), square_m=0.04,
...                                    supersample=2)
>>> img.shape, img.dtype.name, corners.shape
((120, 160), 'uint8', (20, 2))
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from calib import Camera, pixel_rays, project

__all__ = ["board_corners_m", "render_checkerboard", "render_checkerboards", "checkerboard_poses"]


def board_corners_m(inner_corners=(9, 6), square_m: float = 0.03) -> np.ndarray:
    """Inner corners of the board in its own frame (z = 0), in OpenCV's order (x fastest).

    Returns
    -------
    (cols * rows, 3) float, m
    """
    cols, rows = _pattern(inner_corners)
    if not square_m > 0:
        raise ValueError(f"square_m: expected a positive square size, got {square_m}")
    g = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) + 1.0  # corners between squares 1..cols
    return np.c_[g * square_m, np.zeros(len(g))]


def _pattern(inner_corners):
    if len(inner_corners) != 2 or min(inner_corners) < 2:
        raise ValueError(f"inner_corners: expected (cols, rows) >= 2, got {inner_corners!r}")
    return int(inner_corners[0]), int(inner_corners[1])


def render_checkerboard(
    camera: Camera,
    *,
    rvec,
    tvec_m,
    inner_corners=(9, 6),
    square_m: float = 0.03,
    supersample: int = 3,
    noise_sigma: float = 0.0,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Render a checkerboard of ``(cols + 1) x (rows + 1)`` squares, with a one-square white margin.

    Parameters
    ----------
    camera : Camera
        Intrinsics and distortion; its pose is replaced by the board's.
    rvec, tvec_m : (3,) float
        Board frame to camera: ``X_cam = R X_board + t`` (metres).
    inner_corners : (int, int)
        ``(cols, rows)`` inner corners (OpenCV's ``patternSize``).
    square_m : float, m
    supersample : int
        Samples per pixel along each axis.
    noise_sigma : float, grey levels (0-255)
    seed : int

    Returns
    -------
    image : (h, w) uint8
        Dark squares 30, light 220, background 128.
    corners_px : (cols * rows, 2) float, px
        True (distorted) positions of the inner corners, OpenCV order.
    """
    images, corners = render_checkerboards(camera, [(rvec, tvec_m)], inner_corners=inner_corners,
                                           square_m=square_m, supersample=supersample,
                                           noise_sigma=noise_sigma, seed=seed)
    return images[0], corners[0]


def render_checkerboards(camera: Camera, poses, *, inner_corners=(9, 6), square_m: float = 0.03,
                         supersample: int = 3, noise_sigma: float = 0.0, seed: int = 0):
    """Render one checkerboard image per pose (the lens is undistorted once for all of them).

    The normalised, undistorted coordinates of every pixel centre are found
    once (Newton); those of the sub-pixel samples are interpolated from them
    by cubic splines (error far below 1e-4 px for smooth lenses).

    Parameters
    ----------
    camera : Camera
    poses : sequence of (rvec, tvec_m)
    inner_corners, square_m, supersample, noise_sigma, seed
        As :func:`render_checkerboard`.

    Returns
    -------
    images : list of (h, w) uint8
    corners_px : list of (cols * rows, 2) float, px
    """
    from scipy.ndimage import map_coordinates

    cols, rows = _pattern(inner_corners)
    ss = int(supersample)
    if ss < 1:
        raise ValueError(f"supersample: expected a positive int, got {supersample}")
    if not square_m > 0:
        raise ValueError(f"square_m: expected a positive square size, got {square_m}")
    w, h = camera.image_size
    cam0 = camera.replace(rvec=(0.0, 0.0, 0.0), tvec_m=(0.0, 0.0, 0.0))
    pad = 2
    gx, gy = np.meshgrid(np.arange(-pad, w + pad, dtype=float), np.arange(-pad, h + pad, dtype=float))
    d = _rays(np.c_[gx.ravel(), gy.ravel()], cam0)
    nx = (d[:, 0] / d[:, 2]).reshape(gx.shape)
    ny = (d[:, 1] / d[:, 2]).reshape(gx.shape)
    offs = (np.arange(ss) + 0.5) / ss - 0.5
    X = (np.arange(w, dtype=float)[:, None] + offs[None, :]).ravel()  # (w * ss,)
    Y = (np.arange(h, dtype=float)[:, None] + offs[None, :]).ravel()  # (h * ss,)
    YY, XX = np.meshgrid(Y + pad, X + pad, indexing="ij")
    coords = np.stack([YY.ravel(), XX.ravel()])
    sx = map_coordinates(nx, coords, order=3, mode="nearest")
    sy = map_coordinates(ny, coords, order=3, mode="nearest")
    dirs = np.c_[sx, sy, np.ones_like(sx)]
    rng = np.random.default_rng(seed)
    images, corners = [], []
    board = board_corners_m((cols, rows), square_m)
    for rvec, tvec in poses:
        cam = camera.replace(rvec=tuple(rvec), tvec_m=tuple(tvec))
        o = cam.center_m
        rays = dirs @ cam.R  # camera-frame directions to the board frame
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -o[2] / rays[:, 2]
            u = np.floor((o[0] + t * rays[:, 0]) / square_m)
            v = np.floor((o[1] + t * rays[:, 1]) / square_m)
        on = (t > 0) & (u >= 0) & (u <= cols) & (v >= 0) & (v <= rows)
        margin = (t > 0) & (u >= -1) & (u <= cols + 1) & (v >= -1) & (v <= rows + 1)
        val = np.where(on, np.where((u + v) % 2 == 0, 30.0, 220.0), np.where(margin, 220.0, 128.0))
        image = val.reshape(h, ss, w, ss).mean(axis=(1, 3))
        if noise_sigma > 0:
            image = image + rng.normal(0.0, noise_sigma, image.shape)
        images.append(np.clip(np.rint(image), 0, 255).astype(np.uint8))
        corners.append(project(board, cam))
    return images, corners


def _rays(px: np.ndarray, cam: Camera) -> np.ndarray:
    """World rays of distorted pixels; OpenCV's iterative undistortion (C++) for speed, refined by Newton."""
    if not cam.has_distortion:
        return pixel_rays(px, cam)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
    xy = cv2.undistortPoints(px.reshape(-1, 1, 2), cam.K, np.asarray(cam.dist, float), R=None, P=None, criteria=crit)
    d = np.c_[xy.reshape(-1, 2), np.ones(len(px))] @ cam.R
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def checkerboard_poses(camera: Camera, n_views: int, *, distance_m: float = 0.3, max_tilt_deg: float = 40.0,
                       inner_corners=(9, 6), square_m: float = 0.03, margin_px: float = 4.0, seed: int = 0):
    """Board poses ``[(rvec, tvec_m), ...]`` that fill the field of ``camera`` and stay inside its image.

    The board centre is aimed in turn at the 9 points of a 3 x 3 grid over
    the image (at 30, 50 and 70 % of each side, so boards reach the corners
    where the distortion is largest) at about ``distance_m``, tilted 10 deg to
    ``max_tilt_deg`` about a random in-plane axis and turned about its normal
    by up to 20 deg; a pose whose board (with its one-square margin) leaves
    the image by less than ``margin_px`` is drawn again (smaller, after
    repeated failures).
    """
    rng = np.random.default_rng(seed)
    cols, rows = _pattern(inner_corners)
    w, h = camera.image_size
    centre = np.array([(cols + 1) * square_m / 2, (rows + 1) * square_m / 2, 0.0])
    outline = np.array([[x, y, 0.0] for x in (0.0, (cols + 1) * square_m) for y in (0.0, (rows + 1) * square_m)])
    cam0 = camera.replace(rvec=(0.0, 0.0, 0.0), tvec_m=(0.0, 0.0, 0.0))
    out = []
    for k in range(int(n_views)):
        gx, gy = (0.3, 0.5, 0.7)[k % 3], (0.3, 0.5, 0.7)[(k // 3) % 3]
        for attempt in range(200):
            d = distance_m * (1.0 + 0.02 * attempt) * rng.uniform(0.95, 1.05)
            target = np.array([gx * (w - 1), gy * (h - 1)]) + rng.normal(0, 0.02 * w, 2)
            ray = pixel_rays(target, cam0)
            axis_angle = rng.uniform(0, 2 * math.pi)
            tilt = math.radians(rng.uniform(10.0, max_tilt_deg))
            spin = math.radians(rng.uniform(-20.0, 20.0))
            rot = Rotation.from_rotvec(tilt * np.array([math.cos(axis_angle), math.sin(axis_angle), 0.0])) \
                * Rotation.from_rotvec([0.0, 0.0, spin])
            t = ray / ray[2] * d - rot.apply(centre)
            px = project(outline, camera.replace(rvec=tuple(rot.as_rotvec()), tvec_m=tuple(t)))
            if np.all(np.isfinite(px)) and np.all(px >= margin_px) and np.all(px <= np.array([w - 1, h - 1]) - margin_px):
                out.append((tuple(rot.as_rotvec()), tuple(t)))
                break
        else:
            raise ValueError(f"distance_m: no board pose fits the image at {distance_m} m (move the board away)")
    return out
