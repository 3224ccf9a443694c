"""A synthetic calibration wand: two markers a fixed distance apart, waved smoothly through a volume.

:func:`wand_motion` gives the two ends' positions frame by frame (the
centre on a Lissajous path through a box, the wand turning smoothly, so a
tracker can follow each marker), :func:`render_wand` draws them through a
camera as the trial's markers are drawn (``draw_markers``: exact area
coverage, centred on ``calib.project`` of each end) on a grey background
with noise and blur.

Examples
--------
>>> from calib import look_at_camera
>>> ends = wand_motion(5, centre_m=(0, 0, 1), extent_m=(0.5, 0.5, 0.3), length_m=0.4)
>>> ends.shape, bool(np.allclose(np.linalg.norm(ends[:, 0] - ends[:, 1], axis=1), 0.4))
((5, 2, 3), True)
>>> cam = look_at_camera("A", position_m=(0, -4, 1), target_m=(0, 0, 1), image_size=(160, 120), focal_px=200)
>>> render_wand(cam, ends, marker_radius_m=0.02).shape
(5, 120, 160)
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from calib import Camera, check_camera

from .markers import check_radius, draw_markers

__all__ = ["wand_motion", "render_wand"]


def wand_motion(n_frames: int, *, centre_m, extent_m, length_m: float, turns: float = 1.5,
                seed: int = 0) -> np.ndarray:
    """The two ends of a wand waved through a box, ``(T, 2, 3)`` m.

    Parameters
    ----------
    n_frames : int
    centre_m : (3,) float, m
        Centre of the box.
    extent_m : (3,) float, m
        Half sizes of the box the wand's centre sweeps.
    length_m : float, m
        Distance between the ends.
    turns : float
        How many times the wand's direction goes round over the recording.
    seed : int
        Phases of the path.
    """
    T = int(n_frames)
    if T < 1:
        raise ValueError(f"n_frames: expected a positive number of frames, got {n_frames!r}")
    L = float(length_m)
    if not (math.isfinite(L) and L > 0):
        raise ValueError(f"length_m: expected a positive length, got {length_m!r}")
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, 1.0, T)
    phase = rng.uniform(0, 2 * math.pi, 5)
    c = np.asarray(centre_m, float) + np.asarray(extent_m, float) * np.c_[
        np.sin(2 * math.pi * 1.0 * s + phase[0]), np.sin(2 * math.pi * 1.5 * s + phase[1]),
        np.sin(2 * math.pi * 2.0 * s + phase[2])]
    az = 2 * math.pi * turns * s + phase[3]
    el = 0.6 * np.sin(2 * math.pi * 0.7 * s + phase[4])
    d = np.c_[np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)]
    return np.stack([c - 0.5 * L * d, c + 0.5 * L * d], axis=1)


def render_wand(camera: Camera, ends_m, *, marker_radius_m: float, background: float = 90.0,
                noise_sigma: float = 2.0, blur_sigma_px: float = 0.6, seed: int = 0) -> np.ndarray:
    """The wand's frames seen by ``camera``: ``(T, H, W)`` uint8.

    Parameters
    ----------
    camera : Camera
    ends_m : (T, 2, 3) float, m
        From :func:`wand_motion`.
    marker_radius_m : float, m
    background : float, grey level
    noise_sigma : float, grey levels
    blur_sigma_px : float, px
    seed : int
    """
    camera = check_camera(camera)
    ends = np.asarray(ends_m, float)
    if ends.ndim != 3 or ends.shape[1:] != (2, 3):
        raise ValueError(f"ends_m: expected shape (T, 2, 3), got {ends.shape}")
    r = check_radius(marker_radius_m)
    w, h = camera.image_size
    rng = np.random.default_rng(seed)
    base = np.full((h, w), float(background), np.float32)
    out = np.empty((len(ends), h, w), np.uint8)
    for t, pair in enumerate(ends):
        img = draw_markers(base, pair, camera, marker_radius_m=r)
        if blur_sigma_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), float(blur_sigma_px))
        if noise_sigma > 0:
            img = img + rng.normal(0.0, noise_sigma, img.shape)
        out[t] = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return out
