"""Synthetic calibration boards (checkerboards, ChArUco) seen through a known, distorted camera, and board poses
for a rig (lens- and rig-calibration fixtures).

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

__all__ = ["board_corners_m", "render_checkerboard", "render_checkerboards", "checkerboard_poses", "render_charuco",
           "board_to_camera", "rig_board_poses"]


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
    blur_sigma_px: float = 0.0,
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
    blur_sigma_px : float, px
        Gaussian blur before the noise.

    Returns
    -------
    image : (h, w) uint8
        Dark squares 30, light 220, background 128.
    corners_px : (cols * rows, 2) float, px
        True (distorted) positions of the inner corners, OpenCV order.
    """
    images, corners = render_checkerboards(camera, [(rvec, tvec_m)], inner_corners=inner_corners,
                                           square_m=square_m, supersample=supersample,
                                           noise_sigma=noise_sigma, seed=seed, blur_sigma_px=blur_sigma_px)
    return images[0], corners[0]


def _pixel_directions(camera: Camera, supersample: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised camera-frame coordinates ``x/z, y/z`` (two ``(h * ss * w * ss,)`` arrays) of every sub-pixel
    sample, rows of samples first."""
    from scipy.ndimage import map_coordinates

    ss = int(supersample)
    if ss < 1:
        raise ValueError(f"supersample: expected a positive int, got {supersample}")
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
    return sx, sy


def _plane_hits(camera: Camera, rvec, tvec, dirs):
    """Board-plane coordinates ``(x, y)`` m of the samples' rays, and whether each ray meets the plane in front."""
    cam = camera.replace(rvec=tuple(rvec), tvec_m=tuple(tvec))
    o, R = cam.center_m, cam.R
    sx, sy = dirs
    # the rays in the board frame, R^T (sx, sy, 1), a component at a time (a (N, 3) @ (3, 3) product is slower)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[2] / (sx * R[0, 2] + sy * R[1, 2] + R[2, 2])
        x = o[0] + t * (sx * R[0, 0] + sy * R[1, 0] + R[2, 0])
        y = o[1] + t * (sx * R[0, 1] + sy * R[1, 1] + R[2, 1])
    return x, y, t > 0, cam


def _finish(values: np.ndarray, camera: Camera, ss: int, blur_sigma_px: float, noise_sigma: float, rng) -> np.ndarray:
    w, h = camera.image_size
    image = values.reshape(h, ss, w, ss).mean(axis=(1, 3))
    if blur_sigma_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), float(blur_sigma_px))
    if noise_sigma > 0:
        image = image + rng.normal(0.0, noise_sigma, image.shape)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def render_checkerboards(camera: Camera, poses, *, inner_corners=(9, 6), square_m: float = 0.03,
                         supersample: int = 3, noise_sigma: float = 0.0, seed: int = 0, blur_sigma_px: float = 0.0):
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
    blur_sigma_px : float, px
        Gaussian blur of the image (a lens out of focus, motion), before the noise.

    Returns
    -------
    images : list of (h, w) uint8
    corners_px : list of (cols * rows, 2) float, px
    """
    cols, rows = _pattern(inner_corners)
    if not square_m > 0:
        raise ValueError(f"square_m: expected a positive square size, got {square_m}")
    ss = int(supersample)
    dirs = _pixel_directions(camera, ss)
    rng = np.random.default_rng(seed)
    images, corners = [], []
    board = board_corners_m((cols, rows), square_m)
    for rvec, tvec in poses:
        x, y, front, cam = _plane_hits(camera, rvec, tvec, dirs)
        with np.errstate(invalid="ignore"):
            u = np.floor(x / square_m)
            v = np.floor(y / square_m)
        on = front & (u >= 0) & (u <= cols) & (v >= 0) & (v <= rows)
        margin = front & (u >= -1) & (u <= cols + 1) & (v >= -1) & (v <= rows + 1)
        val = np.where(on, np.where((u + v) % 2 == 0, 30.0, 220.0), np.where(margin, 220.0, 128.0))
        images.append(_finish(val, camera, ss, blur_sigma_px, noise_sigma, rng))
        corners.append(project(board, cam))
    return images, corners


def render_charuco(camera: Camera, poses, board, *, supersample: int = 3, noise_sigma: float = 0.0,
                   blur_sigma_px: float = 0.0, seed: int = 0, texture_px: int = 40):
    """Render a ChArUco board (``calib.BoardSpec``) through ``camera`` in each pose, with a white margin.

    The board's texture is OpenCV's own image of it (``CharucoBoard.generateImage``,
    ``texture_px`` pixels per square, so the markers are OpenCV's, with its
    legacy flag and first id) sampled bilinearly at every sub-pixel sample's
    point on the board plane; the board frame is OpenCV's (origin at the
    image's top-left corner, ``x`` right, ``y`` down, ``z`` into the board).

    Parameters
    ----------
    camera : Camera
    poses : sequence of (rvec, tvec_m)
        Board frame to camera.
    board : calib.BoardSpec
        A ChArUco board.
    supersample, noise_sigma, blur_sigma_px, seed
        As :func:`render_checkerboards`.
    texture_px : int
        Texture pixels per square.

    Returns
    -------
    images : list of (h, w) uint8
        Black 20, white 225, background 128.
    corners_px : list of (N, 2) float, px
        True (distorted) positions of the chessboard corners by id, NaN where
        outside the image or behind the camera.
    """
    from scipy.ndimage import map_coordinates

    from calib import charuco_board

    cb = charuco_board(board)
    tex = cb.generateImage((board.cols * texture_px, board.rows * texture_px), marginSize=0, borderBits=1)
    tex = 20.0 + (225.0 - 20.0) * tex.astype(float) / 255.0
    scale = texture_px / board.square_m  # texture pixels per metre
    width_m, height_m = board.cols * board.square_m, board.rows * board.square_m
    ss = int(supersample)
    dirs = _pixel_directions(camera, ss)
    rng = np.random.default_rng(seed)
    obj = board.object_points_m
    w, h = camera.image_size
    images, corners = [], []
    for rvec, tvec in poses:
        x, y, front, cam = _plane_hits(camera, rvec, tvec, dirs)
        on = front & (x >= 0) & (x < width_m) & (y >= 0) & (y < height_m)
        margin = front & (x >= -board.square_m) & (x < width_m + board.square_m) & (y >= -board.square_m) \
            & (y < height_m + board.square_m)
        val = np.where(margin, 225.0, 128.0)
        if on.any():
            val[on] = map_coordinates(tex, np.stack([y[on] * scale - 0.5, x[on] * scale - 0.5]), order=1, mode="nearest")
        images.append(_finish(val, camera, ss, blur_sigma_px, noise_sigma, rng))
        c = project(obj, cam)
        inside = np.all(np.isfinite(c), axis=1) & (c[:, 0] >= 0) & (c[:, 0] <= w - 1) & (c[:, 1] >= 0) \
            & (c[:, 1] <= h - 1)
        c[~inside] = np.nan
        corners.append(c)
    return images, corners


def board_to_camera(camera: Camera, rvec, tvec_m) -> tuple[tuple, tuple]:
    """The pose board -> ``camera`` of a board posed board -> world by ``rvec, tvec_m``."""
    Rb = Rotation.from_rotvec(np.asarray(rvec, float)).as_matrix()
    R = camera.R @ Rb
    t = camera.R @ np.asarray(tvec_m, float) + camera.t
    return tuple(Rotation.from_matrix(R).as_rotvec()), tuple(t)


def rig_board_poses(cameras, n_poses: int, *, board_size_m, centre_m, spread_m: float, max_tilt_deg: float = 35.0,
                    coverage: str = "inside", margin_px: float = 4.0, seed: int = 0, points_m=None,
                    seen_fraction=(0.3, 0.9), max_spin_deg: float = 30.0):
    """Board poses (board -> world ``(rvec, tvec_m)``) that face every camera of a rig.

    The board (``board_size_m = (width, height)``, its frame with ``z`` into
    the board) is centred within ``spread_m`` of ``centre_m``, facing the
    cameras' mean direction with a random tilt up to ``max_tilt_deg`` and a
    random turn about its normal (up to ``max_spin_deg``, 180 for a board turned
    any way up); a pose is drawn again unless every camera
    sees the board's printed face and ``coverage`` holds in every camera:
    ``"inside"`` -- the board's outline stays ``margin_px`` inside the image;
    ``"partial"`` -- of the board's ``points_m`` (its corners, ``(N, 3)`` m
    in the board frame; required), a fraction within ``seen_fraction`` is
    inside the image: part of the board is out of view in every camera.
    """
    if coverage not in ("inside", "partial"):
        raise ValueError(f"coverage: expected 'inside' or 'partial', got {coverage!r}")
    if coverage == "partial" and points_m is None:
        raise ValueError("points_m: expected the board's corners (N, 3) m with coverage='partial'")
    lo, hi = (float(v) for v in seen_fraction)
    rng = np.random.default_rng(seed)
    bw, bh = (float(v) for v in board_size_m)
    outline = np.array([[0, 0, 0], [bw, 0, 0], [0, bh, 0], [bw, bh, 0]], float)
    centre_b = np.array([bw / 2, bh / 2, 0.0])
    centre = np.asarray(centre_m, float)
    towards = np.mean([c.center_m for c in cameras], axis=0) - centre
    towards /= np.linalg.norm(towards)
    # board z (into the board) points away from the cameras: z = -towards; x horizontal where possible
    z = -towards
    x = np.cross([0.0, 0.0, 1.0], z)
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0.0, 0.0])
    base = Rotation.from_matrix(np.c_[x, np.cross(z, x), z])
    out = []
    for _ in range(int(n_poses)):
        for attempt in range(5000):
            axis = rng.uniform(0, 2 * math.pi)
            tilt = math.radians(rng.uniform(0.0, max_tilt_deg))
            rot = base * Rotation.from_rotvec(tilt * np.array([math.cos(axis), math.sin(axis), 0.0])) \
                * Rotation.from_rotvec([0.0, 0.0, math.radians(rng.uniform(-max_spin_deg, max_spin_deg))])
            c = centre + rng.uniform(-spread_m, spread_m, 3)
            t = c - rot.apply(centre_b)
            ok = True
            for cam in cameras:
                if rot.apply([0.0, 0.0, 1.0]) @ (c - cam.center_m) <= 0:
                    ok = False  # the camera would see the board from behind
                    break
                w, h = cam.image_size
                if coverage == "inside":
                    px = project(rot.apply(outline) + t, cam)
                    if not (np.all(np.isfinite(px)) and np.all(px >= margin_px)
                            and np.all(px <= [w - 1 - margin_px, h - 1 - margin_px])):
                        ok = False
                        break
                else:
                    px = project(rot.apply(np.asarray(points_m, float)) + t, cam)
                    seen = np.all(np.isfinite(px), axis=1) & np.all(px >= margin_px, axis=1) \
                        & np.all(px <= [w - 1 - margin_px, h - 1 - margin_px], axis=1)
                    if not lo <= seen.mean() <= hi:
                        ok = False
                        break
            if ok:
                out.append((tuple(rot.as_rotvec()), tuple(t)))
                break
        else:
            raise ValueError("spread_m, centre_m: no board pose satisfies every camera (move the board or the cameras)")
    return out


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
