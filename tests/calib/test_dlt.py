import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import (
    Camera,
    camera_from_dlt,
    camera_to_dlt,
    dlt_from_convention,
    dlt_project,
    dlt_to_convention,
    project,
    undistort_points,
)


def test_dlt_reproduces_projections(cameras, scene_points):
    for cam in cameras:
        L = camera_to_dlt(cam)
        ideal = undistort_points(project(scene_points, cam), cam)
        # acceptance: DLT coefficients reproduce projections to 1e-6 px
        assert_allclose(dlt_project(scene_points, L), ideal, atol=1e-6)


def test_camera_from_dlt_round_trip(cameras, scene_points):
    for cam in cameras:
        back = camera_from_dlt(camera_to_dlt(cam), name=cam.name, image_size=cam.image_size, dist=cam.dist)
        # acceptance: 1e-6 px; the decomposition is exact up to rounding
        assert_allclose(project(scene_points, back), project(scene_points, cam), atol=1e-6)
        assert_allclose(back.center_m, cam.center_m, atol=1e-6)  # metres, same algebra
        assert_allclose([back.fx_px, back.fy_px, back.cx_px, back.cy_px],
                        [cam.fx_px, cam.fy_px, cam.cx_px, cam.cy_px], rtol=1e-9)


def test_camera_from_scaled_negative_dlt_matrix():
    """A DLT matrix known only up to a negative scale still gives the camera in front."""
    cam = Camera("A", (640, 480), 900.0, 950.0, 300.0, 250.0, (), (0.3, -0.2, 0.1), (0.2, 0.1, 12.0))
    L = camera_to_dlt(cam)
    back = camera_from_dlt(L, name="A", image_size=(640, 480))
    pts = np.array([[0.1, 0.2, 0.3], [-1.0, 0.5, 2.0]])
    assert_allclose(project(pts, back), project(pts, cam), atol=1e-6)  # acceptance figure


@pytest.mark.parametrize("convention", ["kinodigit", "dltdv8", "bottom-left"])
def test_convention_round_trip(cameras, scene_points, convention):
    cam = cameras[0]
    L = camera_to_dlt(cam)
    Lc = dlt_to_convention(L, convention=convention, image_height=cam.image_size[1])
    ours = dlt_project(scene_points, L)
    theirs = dlt_project(scene_points, Lc)
    h = cam.image_size[1]
    expected = {
        "kinodigit": ours,
        "dltdv8": ours + 1.0,
        "bottom-left": np.c_[ours[:, 0] + 1.0, h - ours[:, 1]],
    }[convention]
    assert_allclose(theirs, expected, atol=1e-6)  # exact affine change of pixel axes
    assert_allclose(dlt_from_convention(Lc, convention=convention, image_height=h), L, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: camera_to_dlt("A"), "camera"),
        (lambda: dlt_project([[0, 0, 0]], np.ones(10)), "11 DLT"),
        (lambda: dlt_project([[0, 0]], np.ones(11)), "points_m"),
        (lambda: camera_from_dlt(np.zeros(11), name="A", image_size=(9, 9)), "singular"),
        (lambda: camera_from_dlt(np.r_[1000, 300, 0, 0, 0, 1000, 0, 0, 0, 0, 0.1], name="A", image_size=(9, 9)), "skew"),
        (lambda: dlt_to_convention(np.ones(11), convention="matlab", image_height=9), "convention"),
        (lambda: dlt_to_convention(np.ones(11), convention="bottom-left", image_height=0), "image_height"),
        (lambda: camera_to_dlt(Camera("A", (9, 9), 5.0, 5.0, 4.0, 4.0)), "focal plane"),
    ],
)
def test_dlt_validation(call, match):
    with pytest.raises((ValueError, TypeError), match=match):
        call()
