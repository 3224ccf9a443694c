import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import (
    axis_deviation_deg,
    calibration_warnings,
    half_field_angle_deg,
    look_at_camera,
    margin_length_distortion,
    max_tilt_deg,
    project,
    tilt_length_error,
    tilt_scale_error,
)


def _half_fields(beta_deg, a_deg, D=20.0):
    """Lengths from O along a plane turned by beta to where the +-a rays meet it (ray casting)."""
    b, a = math.radians(beta_deg), math.radians(a_deg)
    u = np.array([math.cos(b), math.sin(b)])  # plane direction; camera at the origin looking along +y
    O = np.array([0.0, D])
    out = []
    for s in (+1, -1):
        ray = np.array([math.sin(s * a), math.cos(s * a)])
        # O + t u = r ray  ->  solve for t
        t, r = np.linalg.solve(np.c_[u, -ray], -O)
        out.append(abs(t))
    return out, D * math.tan(a)


@pytest.mark.parametrize("beta", [0.0, 5.0, 10.0, 20.0, 30.0, 40.0, -15.0])
def test_margin_distortion_matches_ray_casting(beta):
    (l_far, l_near), l = _half_fields(beta, 2.5)  # the +a margin is on the side turned away
    # independent construction (intersection of rays with the turned plane): exact up to rounding
    assert_allclose(margin_length_distortion(beta, half_field_deg=2.5), (l_far - l_near) / l, atol=1e-12)


def test_margin_distortion_table_and_small_angle_limit():
    d = margin_length_distortion(np.array([10.0, 20.0, 30.0, 40.0]))
    # derived values (the paper's print has 3.7 % at 20 deg; its other entries agree to rounding)
    assert_allclose(100 * d, [1.5636, 3.3831, 5.8252, 9.5778], atol=1e-4)
    # small field angle: d ~ 2 a tan(b) / cos(b), relative error O(a^2) ~ 1e-5 at a = 0.2 deg
    a = math.radians(0.2)
    b = np.radians([10.0, 30.0])
    assert_allclose(margin_length_distortion(np.degrees(b), half_field_deg=0.2), 2 * a * np.tan(b) / np.cos(b),
                    rtol=1e-4)


def test_tilt_scale_error_against_projection():
    """A 2.135 m pattern seen 200 m away, turned by beta about a vertical axis through its centre."""
    cam = look_at_camera("A", position_m=(0, -200, 1), target_m=(0, 0, 1), image_size=(1000, 1000), focal_px=1e5)
    for beta in (1.0, 5.0, 10.0, 20.0):
        b = math.radians(beta)
        half = 2.135 / 2 * np.array([math.cos(b), math.sin(b), 0.0])
        ends = project(np.array([[0, 0, 1.0] - half, [0, 0, 1.0] + half]), cam)
        seen = np.linalg.norm(ends[1] - ends[0]) / 1e5 * 200  # metres on the perpendicular plane
        # perspective residue ~ (L/2D)^2 * sin^2(b) < 3e-5 relative at 200 m
        assert_allclose(1 - seen / 2.135, tilt_scale_error(beta), atol=3e-5)
    assert_allclose(100 * tilt_scale_error(np.array([1, 2, 5, 10, 20.0])), [0.0152, 0.0609, 0.3805, 1.5192, 6.0307],
                    atol=1e-4)  # 1 - cos(b), the paper's Table 2 to its rounding
    assert_allclose(tilt_length_error(10.0), 1 / math.cos(math.radians(10)) - 1, rtol=1e-12)
    assert_allclose(tilt_scale_error(max_tilt_deg(0.005)), 0.005, rtol=1e-12)  # inverse functions


def test_half_field_angle():
    assert_allclose(half_field_angle_deg(120.0, 2 * 120 * math.tan(math.radians(2.5))), 2.5, rtol=1e-12)


def test_warnings():
    level = look_at_camera("A", position_m=(0, -20, 1), target_m=(0, 0, 1), image_size=(64, 48), focal_px=100)
    steep = look_at_camera("B", position_m=(0, -20, 6), target_m=(0, 0, 1), image_size=(64, 48), focal_px=100)
    assert axis_deviation_deg(steep, (0, 1, 0)) == pytest.approx(math.degrees(math.atan2(5, 20)), abs=1e-9)
    w = calibration_warnings([level, steep], pattern_tilts_deg=[3.0, 7.0])
    assert len(w) == 2
    assert w[0].startswith("camera B: optical axis 14.0 deg")
    assert "camera B: scale pattern tilted 7.0 deg" in w[1]
    assert calibration_warnings([level]) == []


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: margin_length_distortion(89.0), "beta_deg"),
        (lambda: margin_length_distortion(5.0, half_field_deg=0.0), "half_field_deg"),
        (lambda: tilt_scale_error(90.0), "tilt_deg"),
        (lambda: tilt_scale_error(float("nan")), "finite"),
        (lambda: half_field_angle_deg(0.0, 10.0), "positive"),
        (lambda: max_tilt_deg(1.5), "scale_error"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
