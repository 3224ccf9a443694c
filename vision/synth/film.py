"""The light on the scene and the film it falls on: uneven lighting, flicker, contrast, grain.

* **Lighting** (``SynthSettings.lighting``, per camera): a gain map over the
  image, ``(1 - lighting / 2) + lighting * (0.65 ramp + 0.35 pool)``: a
  linear ramp from 0 to 1 across the image in a random direction and a
  broad Gaussian pool of light (sigma 30 % of the half-diagonal) at a random
  place, both drawn from ``np.random.default_rng([seed, 8, camera])``.
* **Flicker** (``SynthSettings.flicker``, per frame): a gain ``1 + flicker
  * N(0, 1)`` (clipped to 3 sigma) from ``np.random.default_rng([seed, 9,
  camera, frame])``.
* **Contrast** (``SynthSettings.contrast``): grey levels scaled about
  :data:`MID_GREY`, before the blur and the noise.
* **Grain** (``SynthSettings.grain``): after the noise, each pixel is
  multiplied by ``1 + grain * g``, ``g`` white Gaussian noise filtered by a
  Gaussian of :data:`GRAIN_SIGMA_PX` and scaled back to a standard deviation
  of 1 (its correlation between neighbouring pixels is about 0.7).

Each is the identity at its default value (the arrays pass through
untouched).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from .scene import SynthSettings, check_settings

__all__ = ["MID_GREY", "GRAIN_SIGMA_PX", "illumination", "apply_contrast", "add_grain"]

#: Grey level (8-bit scale) that ``contrast`` scales the image about.
MID_GREY = 128.0
#: Correlation length of the film grain (sigma of its Gaussian filter), px.
GRAIN_SIGMA_PX = 0.8
_STREAM_LIGHT, _STREAM_FLICKER = 8, 9


def illumination(settings: SynthSettings, camera_index: int, *, frame_index: int | None = None):
    """The gain of the light on one camera's image (lighting times flicker).

    Parameters
    ----------
    settings : SynthSettings
        ``lighting``, ``flicker``, ``image_size`` and ``seed`` are used.
    camera_index : int
    frame_index : int, optional
        The frame (for the flicker); None for a still (the calibration
        image: no flicker).

    Returns
    -------
    float or (H, W) float32
        1.0 when neither applies; a scalar when only the flicker does.

    Examples
    --------
    >>> illumination(SynthSettings(), 0, frame_index=3)
    1.0
    >>> g = illumination(SynthSettings(image_size=(64, 48), lighting=0.4), 0)
    >>> g.shape, bool(0.8 <= g.min() < g.max() <= 1.2)
    ((48, 64), True)
    """
    s = check_settings(settings)
    for name, value in (("camera_index", camera_index), ("frame_index", 0 if frame_index is None else frame_index)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{name}: expected a non-negative int, got {value!r}")
    gain = 1.0
    if s.flicker > 0 and frame_index is not None:
        rng = np.random.default_rng([s.seed, _STREAM_FLICKER, int(camera_index), int(frame_index)])
        gain = 1.0 + s.flicker * float(np.clip(rng.standard_normal(), -3.0, 3.0))
    if s.lighting == 0:
        return gain
    rng = np.random.default_rng([s.seed, _STREAM_LIGHT, int(camera_index)])
    theta = rng.uniform(0.0, 2.0 * math.pi)
    w, h = s.image_size
    px, py = rng.uniform(0.15, 0.85) * w, rng.uniform(0.15, 0.85) * h
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    half = math.hypot(w / 2.0, h / 2.0)
    ramp = 0.5 + 0.5 * ((xs - w / 2.0) * math.cos(theta) + (ys - h / 2.0) * math.sin(theta)) / half
    pool = np.exp(-((xs - px) ** 2 + (ys - py) ** 2) / (2.0 * (0.3 * half) ** 2))
    light = (1.0 - s.lighting / 2.0) + s.lighting * (0.65 * ramp + 0.35 * pool)
    return (gain * light).astype(np.float32)


def apply_contrast(image, contrast: float):
    """``MID_GREY + contrast * (image - MID_GREY)``; ``image`` itself when ``contrast`` is 1.

    Examples
    --------
    >>> apply_contrast(np.array([0.0, 128.0, 255.0], dtype=np.float32), 0.5).tolist()
    [64.0, 128.0, 191.5]
    """
    if contrast == 1.0:
        return image
    c = np.float32(contrast)
    return np.float32(MID_GREY) + c * (np.asarray(image, dtype=np.float32) - np.float32(MID_GREY))


def add_grain(image, grain: float, rng=None):
    """Multiply ``image`` by ``1 + grain * g`` (correlated unit Gaussian ``g``); ``image`` itself if ``grain`` is 0.

    Parameters
    ----------
    image : (H, W) float32
    grain : float
        Relative standard deviation of the grain.
    rng : numpy.random.Generator
        Source of the grain; required when ``grain > 0``.

    Examples
    --------
    >>> out = add_grain(np.full((64, 64), 100.0, dtype=np.float32), 0.1, np.random.default_rng(0))
    >>> round(float(out.std()), 0)
    10.0
    """
    if grain == 0:
        return image
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng: expected a numpy.random.Generator when grain > 0")
    img = np.asarray(image, dtype=np.float32)
    half = int(math.ceil(4.0 * GRAIN_SIGMA_PX))
    k = cv2.getGaussianKernel(2 * half + 1, GRAIN_SIGMA_PX, cv2.CV_32F)
    white = rng.standard_normal(img.shape, dtype=np.float32)
    g = cv2.sepFilter2D(white, cv2.CV_32F, k, k, borderType=cv2.BORDER_REFLECT) / np.float32((k**2).sum())
    return img * (np.float32(1.0) + np.float32(grain) * g)
