import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import (
    Camera,
    distort_points,
    look_at_camera,
    pixel_rays,
    project,
    undistort_points,
)


def test_project_matches_opencv(cameras, scene_points):
    for cam in cameras:
        ours = project(scene_points, cam)
        ref, _ = cv2.projectPoints(scene_points, np.array(cam.rvec), cam.t, cam.K, np.array(cam.dist))
        # same model, same arithmetic up to rounding: 1e-9 px
        assert_allclose(ours, ref[:, 0], atol=1e-9)


def test_project_undistort_round_trip(cameras, scene_points):
    for cam in cameras:
        px = project(scene_points, cam)
        ideal = undistort_points(px, cam)
        pinhole = cam.replace(dist=())
        # undistortion must land where a pinhole camera projects: acceptance 1e-6 px
        assert_allclose(ideal, project(scene_points, pinhole), atol=1e-6)
        assert_allclose(distort_points(ideal, cam), px, atol=1e-6)


def test_undistort_strong_distortion_at_corners():
    cam = Camera("A", (1920, 1080), 1400.0, 1400.0, 959.5, 539.5, (-0.35, 0.15, 0.001, -0.001, -0.03))
    corners = np.array([[-0.5, -0.5], [1919.5, -0.5], [-0.5, 1079.5], [1919.5, 1079.5], [959.5, 539.5]])
    # Newton iteration converges to machine precision: 1e-6 px is the acceptance figure
    assert_allclose(distort_points(undistort_points(corners, cam), cam), corners, atol=1e-6)


def test_pixel_rays_pass_through_points(cameras, scene_points):
    for cam in cameras:
        rays = pixel_rays(project(scene_points, cam), cam)
        expected = scene_points - cam.center_m
        expected /= np.linalg.norm(expected, axis=-1, keepdims=True)
        # unit vectors; 1e-10 rad is far below any physical effect
        assert_allclose(rays, expected, atol=1e-10)


def test_projection_matrix_is_ideal_projection(cameras, scene_points):
    for cam in cameras:
        h = np.c_[scene_points, np.ones(len(scene_points))] @ cam.projection_matrix.T
        # exact algebra, rounding only
        assert_allclose(h[:, :2] / h[:, 2:], undistort_points(project(scene_points, cam), cam), atol=1e-6)


def test_leading_axes_and_nan():
    cam = look_at_camera("A", position_m=(0, -20, 1), target_m=(0, 0, 1), image_size=(640, 480), focal_px=800)
    pts = np.zeros((4, 5, 3))
    pts[1, 2] = np.nan
    out = project(pts, cam)
    assert out.shape == (4, 5, 2)
    assert np.isnan(out[1, 2]).all() and np.isfinite(np.delete(out.reshape(-1, 2), 7, axis=0)).all()
    assert np.isnan(undistort_points(out, cam.replace(dist=(0.1, 0, 0, 0)))[1, 2]).all()


def test_point_behind_camera_is_nan():
    cam = look_at_camera("A", position_m=(0, -20, 1), target_m=(0, 0, 1), image_size=(640, 480), focal_px=800)
    assert np.isnan(project([[0.0, -30.0, 1.0]], cam)).all()


def test_look_at_axes():
    cam = look_at_camera("A", position_m=(0, -20, 1), target_m=(0, 0, 1), image_size=(641, 481), focal_px=1000)
    # a point above the target appears above the image centre (y smaller), one to +x to the right
    up, right = project([[0, 0, 2.0], [1.0, 0, 1]], cam)
    assert up[1] < 240 and abs(up[0] - 320) < 1e-9
    assert right[0] > 320 and abs(right[1] - 240) < 1e-9
    assert_allclose(cam.center_m, [0, -20, 1], atol=1e-12)  # exact construction


def test_camera_is_frozen_and_inputs_not_mutated():
    dist = [0.1, 0.0, 0.0, 0.0]
    cam = Camera("A", (10, 10), 5.0, 5.0, 4.5, 4.5, dist)
    dist[0] = 9.0
    assert cam.dist[0] == 0.1
    with pytest.raises(AttributeError):
        cam.fx_px = 3.0  # type: ignore[misc]
    pts = np.array([[1.0, 2.0, 10.0]])
    before = pts.copy()
    project(pts, cam)
    assert_allclose(pts, before, rtol=0, atol=0)  # untouched


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"name": ""}, "name"),
        ({"image_size": (0, 10)}, "image_size"),
        ({"image_size": (10.5, 10)}, "image_size"),
        ({"fx_px": -1.0}, "fx_px"),
        ({"cx_px": float("nan")}, "cx_px"),
        ({"dist": (0.1, 0.2, 0.3)}, "dist"),
        ({"rvec": (0.0, 0.0)}, "rvec"),
        ({"tvec_m": (0.0, float("inf"), 0.0)}, "tvec_m"),
    ],
)
def test_camera_validation(kwargs, match):
    base = dict(name="A", image_size=(10, 10), fx_px=5.0, fy_px=5.0, cx_px=4.5, cy_px=4.5)
    base.update(kwargs)
    with pytest.raises((ValueError, TypeError), match=match):
        Camera(**base)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda cam: project(np.zeros((3, 2)), cam), r"points_m.*\(\.\.\., 3\)"),
        (lambda cam: undistort_points(np.zeros((3, 3)), cam), r"points_px.*\(\.\.\., 2\)"),
        (lambda cam: project(np.zeros((3, 3)), "A"), "camera"),
        (lambda cam: look_at_camera("A", position_m=(0, 0, 0), target_m=(0, 0, 0), image_size=(9, 9), focal_px=1), "different"),
        (lambda cam: look_at_camera("A", position_m=(0, 0, 9), target_m=(0, 0, 0), image_size=(9, 9), focal_px=1), "straight"),
    ],
)
def test_function_validation(call, match):
    cam = Camera("A", (10, 10), 5.0, 5.0, 4.5, 4.5)
    with pytest.raises((ValueError, TypeError), match=match):
        call(cam)
