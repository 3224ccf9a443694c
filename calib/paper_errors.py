"""The paper's error analysis of the image scale, derived afresh, and the warnings it implies.

Two effects (the seed paper's Tables 1 and 2; its printed Table 1 has a
misprint at 20 deg, so the functions here follow the derivation, not the print).

**Length distortion near the field margin** (:func:`margin_length_distortion`).
In the plane of the optical axis put the camera centre ``C`` at distance ``D``
from the point ``O`` where the axis meets the object plane ``p``, and let ``p``
be turned by ``beta`` from the perpendicular to the axis (the camera is not
square to the plane of motion). The ray at the angle ``a`` of the field margin
meets ``p`` at ``M``. In the triangle ``C O M`` the angle at ``C`` is ``a``, the
angle at ``O`` is ``pi/2 + beta`` (margin on the side turned towards the
camera) or ``pi/2 - beta`` (the other side), so the angle at ``M`` is
``pi/2 - a - beta`` or ``pi/2 - a + beta`` and the sine theorem gives::

    |OM| = D sin a / sin(pi/2 - a -+ beta) = D sin a / cos(a +- beta).

On the perpendicular plane (``beta = 0``) the same half field is
``l = D tan a``, so the two half fields on the turned plane are::

    l'  = l cos a / cos(a - beta)      (= l sin(pi/2 - a) / sin(pi/2 + a - beta), the paper's form)
    l'' = l cos a / cos(a + beta)      (= l sin(pi/2 + a) / sin(pi/2 - a - beta))

and the relative length distortion between the two margins, the paper's
``d(beta) = (l'' - l') / l``, is::

    d(beta) = cos a [1 / cos(a + beta) - 1 / cos(a - beta)]
            ~ 2 a tan(beta) / cos(beta)      (small a, in rad)

For ``a = 2.5 deg`` (a 120 mm objective): 0, 1.56, 3.38, 5.83, 9.58 % at
``beta = 0, 10, 20, 30, 40 deg`` (the print has 3.7 at 20 deg).

**Scale from a tilted pattern** (:func:`tilt_scale_error`). A pattern of true
length ``L`` (a 1 m rod, the circle's diameter) turned by ``beta`` out of the
plane perpendicular to the line of sight is seen, at a distance large against
``L``, with the length of its projection ``L cos beta``; a scale taken from it
is wrong by the relative amount::

    eps(beta) = 1 - cos(beta)      ~ beta^2 / 2

(0.015, 0.061, 0.38, 1.52, 6.03 % at 1, 2, 5, 10, 20 deg, the paper's Table 2
rounded). Lengths measured with that scale come out ``1 / cos(beta)`` times
too long (:func:`tilt_length_error`).
"""

from __future__ import annotations

import math

import numpy as np

from .camera import Camera

__all__ = [
    "half_field_angle_deg",
    "margin_length_distortion",
    "tilt_scale_error",
    "tilt_length_error",
    "max_tilt_deg",
    "axis_deviation_deg",
    "calibration_warnings",
    "AXIS_WARNING_DEG",
    "SCALE_WARNING",
]

#: Deviation of an optical axis from its intended direction above which the paper advises correction.
AXIS_WARNING_DEG = 10.0
#: Relative scale error of a tilted pattern above which the report warns.
SCALE_WARNING = 0.005


def _finite(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite numbers, got {value!r}")
    return arr


def half_field_angle_deg(focal_mm, frame_mm):
    """Angle between the optical axis and the margin of the field.

    Parameters
    ----------
    focal_mm : float, mm
        Focal length of the objective.
    frame_mm : float, mm
        Width (or height) of the film frame or sensor across that margin.

    Returns
    -------
    float, deg
        ``atan(frame_mm / 2 / focal_mm)``.

    Examples
    --------
    >>> round(float(half_field_angle_deg(120.0, 10.48)), 2)  # a 120 mm objective, 2.5 deg
    2.5
    """
    f = _finite(focal_mm, "focal_mm")
    w = _finite(frame_mm, "frame_mm")
    if np.any(f <= 0) or np.any(w <= 0):
        raise ValueError(f"focal_mm, frame_mm: expected positive lengths, got {focal_mm!r}, {frame_mm!r}")
    return np.degrees(np.arctan(w / 2.0 / f))


def margin_length_distortion(beta_deg, *, half_field_deg: float = 2.5):
    """The paper's ``d(beta)``: relative length difference between the two margins of the field.

    Parameters
    ----------
    beta_deg : float or ndarray, deg
        Angle between the object plane and the plane perpendicular to the
        optical axis, ``|beta| + half_field_deg < 90``.
    half_field_deg : float, deg
        Angle between the optical axis and the field margin (2.5 deg for the
        paper's 120 mm objective).

    Returns
    -------
    float or ndarray
        ``cos a [1 / cos(a + beta) - 1 / cos(a - beta)]`` (a fraction; times
        100 for per cent). Odd in ``beta``.

    Examples
    --------
    >>> [round(100 * float(margin_length_distortion(b)), 2) for b in (0, 10, 20, 30, 40)]
    [0.0, 1.56, 3.38, 5.83, 9.58]
    """
    b = np.radians(_finite(beta_deg, "beta_deg"))
    a_deg = float(_finite(half_field_deg, "half_field_deg"))
    if not 0.0 < a_deg < 90.0:
        raise ValueError(f"half_field_deg: expected an angle in (0, 90) deg, got {half_field_deg}")
    a = math.radians(a_deg)
    if np.any(np.abs(b) + a >= math.pi / 2):
        raise ValueError(
            f"beta_deg: expected |beta| + half_field_deg < 90 deg (the margin ray must meet the plane), got {beta_deg!r}"
        )
    d = math.cos(a) * (1.0 / np.cos(a + b) - 1.0 / np.cos(a - b))
    return d if np.ndim(d) else float(d)


def tilt_scale_error(tilt_deg):
    """Relative shortening of a pattern turned by ``tilt_deg`` out of the image-parallel plane.

    Parameters
    ----------
    tilt_deg : float or ndarray, deg
        Angle between the pattern and the plane perpendicular to the line of
        sight, ``|tilt| < 90``.

    Returns
    -------
    float or ndarray
        ``1 - cos(tilt)`` (a fraction).

    Examples
    --------
    >>> [round(100 * float(tilt_scale_error(b)), 3) for b in (1, 2, 5, 10, 20)]
    [0.015, 0.061, 0.381, 1.519, 6.031]
    """
    t = np.radians(_finite(tilt_deg, "tilt_deg"))
    if np.any(np.abs(t) >= math.pi / 2):
        raise ValueError(f"tilt_deg: expected |tilt| < 90 deg, got {tilt_deg!r}")
    e = 1.0 - np.cos(t)
    return e if np.ndim(e) else float(e)


def tilt_length_error(tilt_deg):
    """Relative error of lengths measured with the scale of a tilted pattern: ``1 / cos(tilt) - 1``.

    Examples
    --------
    >>> round(100 * tilt_length_error(10.0), 3)
    1.543
    """
    e = 1.0 - tilt_scale_error(tilt_deg)
    return 1.0 / e - 1.0


def max_tilt_deg(scale_error: float = SCALE_WARNING) -> float:
    """The largest pattern tilt whose scale error stays within ``scale_error``: ``acos(1 - eps)``.

    Examples
    --------
    >>> round(max_tilt_deg(0.005), 3)
    5.732
    """
    eps = float(_finite(scale_error, "scale_error"))
    if not 0.0 < eps < 1.0:
        raise ValueError(f"scale_error: expected a fraction in (0, 1), got {scale_error}")
    return math.degrees(math.acos(1.0 - eps))


def axis_deviation_deg(camera: Camera, intended_direction) -> float:
    """Angle between a camera's optical axis and the direction it was meant to look in.

    Parameters
    ----------
    camera : Camera
    intended_direction : (3,) float
        World direction (any length), e.g. horizontal and perpendicular to
        the plane of motion.

    Returns
    -------
    float, deg

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cam = look_at_camera("A", position_m=(0, -20, 1), target_m=(0, 0, 1), image_size=(64, 48), focal_px=100)
    >>> round(axis_deviation_deg(cam, (0, 1, 0)), 9)
    0.0
    """
    if not isinstance(camera, Camera):
        raise TypeError(f"camera: expected a calib.Camera, got {type(camera).__name__}")
    d = _finite(intended_direction, "intended_direction").ravel()
    if d.size != 3 or np.linalg.norm(d) == 0:
        raise ValueError(f"intended_direction: expected a non-zero 3-vector, got {intended_direction!r}")
    axis = camera.R[2]
    c = float(np.dot(axis, d) / np.linalg.norm(d))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def calibration_warnings(cameras, *, intended_directions=None, pattern_tilts_deg=None) -> list[str]:
    """The warnings of the paper's analysis, for a calibration report.

    Parameters
    ----------
    cameras : sequence of Camera
    intended_directions : sequence of (3,) float or None, optional
        Each camera's intended viewing direction; None (or a None entry):
        horizontal, along the camera's own horizontal heading (so only its
        pitch counts).
    pattern_tilts_deg : sequence of float or None, optional
        Tilt of the scale pattern seen by each camera.

    Returns
    -------
    list of str
        One line per camera with its axis more than ``AXIS_WARNING_DEG`` off
        the intended direction, or a pattern tilt implying a scale error
        above ``SCALE_WARNING``.
    """
    out = []
    cams = list(cameras)
    dirs = list(intended_directions) if intended_directions is not None else [None] * len(cams)
    tilts = list(pattern_tilts_deg) if pattern_tilts_deg is not None else [None] * len(cams)
    if len(dirs) != len(cams) or len(tilts) != len(cams):
        raise ValueError("intended_directions, pattern_tilts_deg: expected one entry per camera")
    for cam, d, tilt in zip(cams, dirs, tilts):
        if d is None:
            axis = cam.R[2]
            d = np.array([axis[0], axis[1], 0.0])
            if np.linalg.norm(d) < 1e-9:
                d = np.array([1.0, 0.0, 0.0])
        dev = axis_deviation_deg(cam, d)
        if dev > AXIS_WARNING_DEG:
            out.append(
                f"camera {cam.name}: optical axis {dev:.1f} deg off the intended direction "
                f"(> {AXIS_WARNING_DEG:g} deg): lengths near the field margin are distorted "
                "(paper, Table 1); calibrate with 3-D control points rather than a scale"
            )
        if tilt is not None:
            eps = tilt_scale_error(tilt)
            if eps > SCALE_WARNING:
                out.append(
                    f"camera {cam.name}: scale pattern tilted {tilt:.1f} deg, a {100 * eps:.2f} % scale error "
                    f"(> {100 * SCALE_WARNING:g} %; paper, Table 2)"
                )
    return out
