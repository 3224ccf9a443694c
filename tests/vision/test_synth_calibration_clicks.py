"""The simulated operator's calibration clicks and the checkerboard fixture of vision.synth."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Camera, project
from vision.synth import (
    CIRCLE_RADIUS_M,
    SynthSettings,
    board_corners_m,
    build_cameras,
    checkerboard_poses,
    circle_rim_points_m,
    control_point_names,
    control_points_m,
    render_checkerboard,
    simulated_calibration_clicks,
)


def test_rim_points_on_the_circle():
    p = circle_rim_points_m(7, phase_rad=0.4)
    assert_allclose(np.hypot(p[:, 0], p[:, 1]), CIRCLE_RADIUS_M, rtol=1e-15)  # on the inner rim edge
    assert_allclose(p[:, 2], 0.0)
    assert_allclose(np.arctan2(p[0, 1], p[0, 0]), 0.4, atol=1e-15)


def test_clicks_are_truth_plus_seeded_noise():
    s = SynthSettings(distance_m=20.0, click_sigma_px=0.5, rim_clicks=20, seed=3)
    cams = build_cameras(s)
    true_px = np.stack([project(control_points_m(), c) for c in cams])
    control, rim = simulated_calibration_clicks(cams, s, true_px)
    again, rim2 = simulated_calibration_clicks(cams, s, true_px)
    assert list(control) == ["A", "B"]
    d = []
    for c, cam in enumerate(cams):
        names, xy = control[cam.name]
        assert names == control_point_names()  # all 18 inside the 20 m image
        d.append(xy - true_px[c])
        assert np.array_equal(xy, again[cam.name][1]) and np.array_equal(rim[cam.name], rim2[cam.name])  # seeded
        assert len(rim[cam.name]) == 20
    # 72 noise draws at 0.5 px: sample sigma within +-25 %
    assert 0.375 < np.std(np.concatenate(d)) < 0.625
    exact, _ = simulated_calibration_clicks(cams, s.replace(click_sigma_px=0.0), true_px)
    assert_allclose(exact["A"][1], true_px[0], atol=0)


@pytest.mark.parametrize("field, value, match", [("click_sigma_px", -1.0, "click_sigma_px"),
                                                 ("rim_clicks", 3, "rim_clicks")])
def test_settings_validation(field, value, match):
    with pytest.raises(ValueError, match=match):
        SynthSettings(**{field: value})


def test_checkerboard_fixture_corners_are_exact_projections():
    cam = Camera("L", (160, 120), 200.0, 200.0, 79.5, 59.5, (-0.2, 0.05, 0.0, 0.0))
    (rvec, tvec), = checkerboard_poses(cam, 1, inner_corners=(5, 4), square_m=0.04, distance_m=0.5, seed=1)
    img, corners = render_checkerboard(cam, rvec=rvec, tvec_m=tvec, inner_corners=(5, 4), square_m=0.04)
    posed = cam.replace(rvec=rvec, tvec_m=tvec)
    assert_allclose(corners, project(board_corners_m((5, 4), 0.04), posed), atol=1e-12)
    assert np.all((corners > 4) & (corners < [155, 115]))  # the pose keeps the board inside the image
    # half a square inside the first inner corner (towards the board origin) is the dark square 30,
    # half a square outside diagonally the other way is light (220); allow the 1-grey-level rounding
    inside = project(np.array([[0.04 * 0.5, 0.04 * 0.5, 0.0]]), posed)[0]
    light = project(np.array([[0.04 * 1.5, 0.04 * 0.5, 0.0]]), posed)[0]
    assert img[int(round(inside[1])), int(round(inside[0]))] == 30
    assert img[int(round(light[1])), int(round(light[0]))] == 220
    with pytest.raises(ValueError, match="distance_m"):
        checkerboard_poses(cam, 1, distance_m=0.05)
