"""The scanner look: each frame of scanned film shifted, rotated, scaled and exposed a little differently.

A film scanner's transport never puts two frames in quite the same place:
frame ``k`` of camera ``c`` is the camera's picture moved by the similarity

.. math:: p = c + s_k e^{i \\phi_k} (q - c) + t_k

about the image centre ``c = ((w - 1) / 2, (h - 1) / 2)`` (the model of
:mod:`vision.register`), and exposed with a gain ``g_k``. The four are drawn
independently for every frame from ``np.random.default_rng([seed, 5,
camera, frame])``:

* ``t_k ~ N(0, scan_shift_px^2)`` per axis (px),
* ``phi_k ~ N(0, scan_rotation_deg^2)`` (deg),
* ``s_k = 1 + N(0, scan_scale^2)``,
* ``g_k = 1 + N(0, scan_exposure^2)`` (at least 0.1).

All zero (the defaults) is a still camera: the frames are not resampled.
:func:`vision.synth.render_frame` draws the frame in the camera's geometry
and resamples it through the similarity (cubic spline, borders mirrored) before
the blur, the gain and the noise; ``truth/truth.npz`` records the
transforms and the gains, and its ``points2d_px`` are where the landmarks
appear in the moved frames.

Examples
--------
>>> from vision.synth import SynthSettings
>>> j = scan_jitter(SynthSettings(scan_shift_px=1.0), camera_index=0, frame_index=3)
>>> j.params.shape, j.rotation_deg == 0.0, j.exposure  # only shifts asked for (a rotation of -0.0 is 0)
((4,), True, 1.0)
>>> scan_jitter(SynthSettings(), camera_index=0, frame_index=3).still
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vision import resample_image, similarity_matrix

from .scene import SynthSettings, check_settings

__all__ = ["ScanJitter", "apply_scan", "scan_jitter"]

_STREAM_SCAN = 5


@dataclass(frozen=True)
class ScanJitter:
    """One frame's scanner motion and exposure.

    Attributes
    ----------
    shift_px : (float, float), px
        Displacement of the image centre.
    rotation_deg : float, deg
    scale : float
    exposure : float
        Gain on the frame's grey levels.
    center_px : (float, float), px
    """

    shift_px: tuple[float, float]
    rotation_deg: float
    scale: float
    exposure: float
    center_px: tuple[float, float]

    @property
    def still(self) -> bool:
        """No motion and no exposure change."""
        return self.shift_px == (0.0, 0.0) and self.rotation_deg == 0.0 and self.scale == 1.0 and self.exposure == 1.0

    @property
    def params(self) -> np.ndarray:
        """``(a, b, tx, ty)`` as :class:`vision.Registration` holds them."""
        phi = math.radians(self.rotation_deg)
        return np.array([self.scale * math.cos(phi), self.scale * math.sin(phi), *self.shift_px])

    @property
    def matrix(self) -> np.ndarray:
        """(2, 3): camera pixel -> scanned frame pixel."""
        return similarity_matrix(self.shift_px, math.radians(self.rotation_deg), self.scale,
                                 center_px=self.center_px)


def scan_jitter(settings: SynthSettings, *, camera_index: int, frame_index: int) -> ScanJitter:
    """The scanner's motion and exposure of one frame (module docstring).

    Parameters
    ----------
    settings : SynthSettings
        ``scan_shift_px``, ``scan_rotation_deg``, ``scan_scale``,
        ``scan_exposure``, ``seed`` and ``image_size`` are used.
    camera_index, frame_index : int
        Non-negative.

    Returns
    -------
    ScanJitter
    """
    s = check_settings(settings)
    for name, v in (("camera_index", camera_index), ("frame_index", frame_index)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"{name}: expected a non-negative int, got {v!r}")
    w, h = s.image_size
    center = ((w - 1) / 2.0, (h - 1) / 2.0)
    if not (s.scan_shift_px or s.scan_rotation_deg or s.scan_scale or s.scan_exposure):
        return ScanJitter((0.0, 0.0), 0.0, 1.0, 1.0, center)
    rng = np.random.default_rng([s.seed, _STREAM_SCAN, int(camera_index), int(frame_index)])
    z = rng.standard_normal(5)
    return ScanJitter(
        shift_px=(float(s.scan_shift_px * z[0]), float(s.scan_shift_px * z[1])),
        rotation_deg=float(s.scan_rotation_deg * z[2]),
        scale=float(1.0 + s.scan_scale * z[3]),
        exposure=float(max(1.0 + s.scan_exposure * z[4], 0.1)),
        center_px=center,
    )


def apply_scan(image, jitter: ScanJitter) -> np.ndarray:
    """The camera's picture as the scanner puts it in the frame: resampled through ``jitter.matrix``.

    Parameters
    ----------
    image : (H, W) float
        Grey levels, before blur, gain and noise.
    jitter : ScanJitter

    Returns
    -------
    (H, W) float32
        Pixel ``p`` holds the picture at ``q`` with ``p = c + s e^{i phi} (q - c) + t``
        (cubic spline at the exact positions, :func:`vision.resample_image`;
        borders mirrored); the exposure is not applied here.
    """
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 2:
        raise ValueError(f"image: expected a 2-D grey image, got shape {img.shape}")
    if not isinstance(jitter, ScanJitter):
        raise TypeError(f"jitter: expected a ScanJitter, got {type(jitter).__name__}")
    if jitter.shift_px == (0.0, 0.0) and jitter.rotation_deg == 0.0 and jitter.scale == 1.0:
        return img
    m = jitter.matrix
    inverse = np.linalg.inv(m[:, :2])
    return resample_image(img, np.hstack([inverse, -(inverse @ m[:, 2])[:, None]]))
