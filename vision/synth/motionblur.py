"""Motion blur: a frame exposed over ``exposure_s`` is the mean of sub-frames of the real motion.

With ``SynthSettings.exposure_s = e > 0`` the frame at time ``t`` is the
mean of ``n`` drawings of the athlete at the times ``t + ((j + 1/2) / n -
1/2) e``, ``j = 0 .. n - 1``: the midpoint rule for the integral of the
image over the open shutter, centred on ``t``. ``n`` is chosen per frame and
camera so that no landmark moves more than :data:`SUBFRAME_STEP_PX` in the
image between two sub-frames (the image path over the exposure, from five
samples), at least 2 and at most :data:`MAX_SUBFRAMES`.

The truth stays the position at ``t``, the middle of the exposure: a marker
moving at constant image velocity ``v`` becomes a streak whose centroid is
its position at ``t`` and whose variance along ``v`` grows by ``(v e)^2 (1 -
1/n^2) / 12`` (a box of length ``v e`` sampled at ``n`` points); curvature
of the path moves the centroid by ``a e^2 / 24`` (``a`` the image
acceleration: below 0.1 px for 4 ms at the default scale).
"""

from __future__ import annotations

import math

import numpy as np

from calib import Camera, check_camera, project

from .body import body_positions
from .scene import SynthSettings, check_settings

__all__ = ["MAX_SUBFRAMES", "SUBFRAME_STEP_PX", "exposure_times_s", "subframe_positions"]

#: Most sub-frames a frame is integrated from.
MAX_SUBFRAMES = 32
#: Largest image motion of a landmark between two sub-frames (px).
SUBFRAME_STEP_PX = 1.0


def exposure_times_s(time_s: float, exposure_s: float, n: int) -> np.ndarray:
    """The ``n`` sub-frame times of a frame at ``time_s`` exposed for ``exposure_s``.

    Examples
    --------
    >>> exposure_times_s(1.0, 0.004, 4).round(4).tolist()
    [0.9985, 0.9995, 1.0005, 1.0015]
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: expected a positive number of sub-frames, got {n!r}")
    return float(time_s) + ((np.arange(n) + 0.5) / n - 0.5) * float(exposure_s)


def subframe_positions(positions_m, camera: Camera, settings: SynthSettings, *, time_s: float) -> np.ndarray:
    """The landmarks at each sub-frame of a frame (the frame itself when ``exposure_s`` is 0).

    Parameters
    ----------
    positions_m : (K, 3) float, m
        The landmarks at ``time_s``.
    camera : calib.Camera
        The camera that exposes the frame (sets the number of sub-frames).
    settings : SynthSettings
        ``exposure_s`` and ``turn_duration_s`` are used.
    time_s : float, s
        The frame's time, the middle of its exposure.

    Returns
    -------
    (S, K, 3) float, m
        ``positions_m`` moved by the athlete's motion from ``time_s`` to each
        sub-frame time (:func:`exposure_times_s`); ``S = 1`` and
        ``positions_m`` itself when ``exposure_s`` is 0.

    Examples
    --------
    >>> from vision.synth import build_cameras
    >>> s = SynthSettings(exposure_s=0.004)
    >>> x = body_positions(0.6)[0]
    >>> sub = subframe_positions(x, build_cameras(s)[0], s, time_s=0.6)
    >>> 2 <= len(sub) <= MAX_SUBFRAMES, bool(np.allclose(sub.mean(axis=0), x, atol=1e-3))
    (True, True)
    """
    s = check_settings(settings)
    camera = check_camera(camera)
    x = np.asarray(positions_m, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"positions_m: expected shape (K, 3) (one frame), got {x.shape}")
    if s.exposure_s == 0:
        return x[None]
    t = float(time_s)
    e, duration = s.exposure_s, s.turn_duration_s
    path = project(body_positions(t + e * np.linspace(-0.5, 0.5, 5), duration_s=duration), camera)
    length = np.nansum(np.linalg.norm(np.diff(path, axis=0), axis=-1), axis=0)
    longest = float(np.max(length)) if np.isfinite(length).any() else 0.0
    n = min(max(int(math.ceil(longest / SUBFRAME_STEP_PX)), 2), MAX_SUBFRAMES)
    times = exposure_times_s(t, e, n)
    return x[None] + (body_positions(times, duration_s=duration) - body_positions(t, duration_s=duration))
