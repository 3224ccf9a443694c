import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import (
    CIRCLE_DIAMETERS_M,
    CalibrationError,
    circle_pose,
    ellipse_conic,
    fit_ellipse,
    ground_length_m,
    ground_tilt_deg,
    look_at_camera,
    project,
)

R_M = 2.135 / 2


@pytest.fixture
def camera():
    return look_at_camera("A", position_m=(14.0, -14.0, 1.5), target_m=(0, 0, 1), image_size=(1024, 768),
                          focal_px=5120.0, dist=(-2.0, 0.0, 0.0, 0.0, 0.0))


def _rim(camera, n=16, radius=R_M, phase=0.3):
    t = phase + np.linspace(0, 2 * np.pi, n, endpoint=False)
    return project(np.c_[radius * np.cos(t), radius * np.sin(t), 0 * t], camera)


def test_fit_ellipse_exact_and_axis_order():
    t = np.linspace(0.2, 2.5, 9)  # a partial arc
    th = 1.2
    p = np.c_[50 * np.cos(t), 180 * np.sin(t)]  # the major axis along y: angle th + pi/2
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    pts = p @ rot.T + (400, 300)
    e = fit_ellipse(pts)
    # exact points: the direct fit is exact, the polish keeps it (LM tolerance)
    assert_allclose(e.center_px, (400, 300), atol=1e-6)
    assert_allclose(e.semi_axes_px, (180, 50), atol=1e-6)
    assert_allclose(e.angle_rad, th + np.pi / 2 - np.pi, atol=1e-9)  # wrapped into (-pi/2, pi/2]
    h = np.c_[pts, np.ones(len(pts))]
    assert_allclose(np.einsum("ni,ij,nj->n", h, e.conic, h), 0, atol=1e-9)  # points lie on the conic
    assert e.rms_px < 1e-6


def test_fit_ellipse_rejects_a_far_outlier():
    rng = np.random.default_rng(5)
    t = np.linspace(0, 2 * np.pi, 20, endpoint=False)
    pts = np.c_[500 + 250 * np.cos(t), 300 + 40 * np.sin(t)] + rng.normal(0, 0.3, (20, 2))
    pts[7] += (0, 12)
    e = fit_ellipse(pts)
    assert not e.inliers[7] and e.inliers.sum() == 19
    assert_allclose(e.semi_axes_px, (250, 40), atol=0.5)  # 0.3 px noise over 19 points


def test_circle_pose_exact(camera):
    pose = circle_pose(_rim(camera), camera)
    # noise-free clicks: closed form + polish reproduce the true pose (1e-6 relative)
    assert_allclose(pose.center_cam_m, camera.t, rtol=1e-6, atol=1e-6)
    assert_allclose(pose.normal_cam, camera.R[:, 2], atol=1e-7)
    assert ground_tilt_deg(pose.camera, camera) < 1e-5
    # the camera height above the ground is recovered (the world frame differs by an azimuth only)
    assert_allclose(pose.camera.center_m[2], 1.5, atol=1e-5)
    assert pose.hint_deviation_deg[0] < 5 < pose.hint_deviation_deg[1]
    assert pose.rms_px < 1e-6


def test_circle_pose_without_refinement_is_exact(camera):
    pose = circle_pose(_rim(camera, n=6), camera, refine=False)
    assert_allclose(pose.distance_m, np.linalg.norm(camera.t), rtol=1e-9)  # closed form, exact data


def test_circle_pose_noise_figures(camera):
    rng = np.random.default_rng(1)
    scale, tilt = [], []
    for _ in range(20):
        rim = _rim(camera, n=20, phase=rng.uniform(0, 6.3)) + rng.normal(0, 0.5, (20, 2))
        pose = circle_pose(rim, camera)
        scale.append(pose.distance_m / np.linalg.norm(camera.t) - 1)
        tilt.append(math.degrees(math.acos(min(1.0, pose.normal_cam @ camera.R[:, 2]))))
    # Monte Carlo (benchmarks/bench_calibration.py): RMS ~0.15 % scale, ~0.05 deg tilt at 20 m
    assert np.sqrt(np.mean(np.square(scale))) < 0.004
    assert np.sqrt(np.mean(np.square(tilt))) < 0.15


def test_x_direction_and_rod(camera):
    rim = _rim(camera)
    toward = project(np.array([2.0, 0.0, 0.0]), camera)
    pose = circle_pose(rim, camera, x_direction_px=toward)
    # with the +x direction clicked the world frame is the true one
    assert_allclose(pose.camera.center_m, camera.center_m, atol=1e-5)
    rod = project(np.array([[-0.5, 1.5, 0.0], [0.5, 1.5, 0.0]]), camera)
    assert_allclose(ground_length_m(rod, pose.camera), 1.0, rtol=1e-6)
    by_rod = circle_pose(rim, camera, rod_px=rod, rod_length_m=1.0, up_hint=(0, 1, 0))
    # a contrary up hint is overruled by the rod
    assert ground_tilt_deg(by_rod.camera, camera) < 1e-5
    assert ground_length_m(rod, by_rod.alternative) != pytest.approx(1.0, rel=1e-3)


def test_discus_diameter(camera):
    assert CIRCLE_DIAMETERS_M["discus"] == 2.5
    pose = circle_pose(_rim(camera, radius=1.25), camera, diameter_m=CIRCLE_DIAMETERS_M["discus"])
    assert_allclose(pose.distance_m, np.linalg.norm(camera.t), rtol=1e-6)


def test_conic_sign():
    C = ellipse_conic((0, 0), (2, 1), 0.3)
    assert np.array([0, 0, 1]) @ C @ np.array([0, 0, 1]) < 0  # inside is negative


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda cam: circle_pose(_rim(cam)[:4], cam), "at least 5"),
        (lambda cam: circle_pose(np.c_[np.arange(8.0), 2 * np.arange(8.0)] + 300, cam), "collinear"),
        (lambda cam: circle_pose(_rim(cam), cam, diameter_m=0), "diameter_m"),
        (lambda cam: circle_pose(_rim(cam), cam, up_hint=(0, 0, 0)), "up_hint"),
        (lambda cam: circle_pose(_rim(cam), cam, rod_px=np.zeros((2, 2))), "rod_length_m"),
        (lambda cam: fit_ellipse(np.full((6, 2), np.nan)), "finite"),
        (lambda cam: ground_length_m(np.zeros(3), cam), "rod_px"),
    ],
)
def test_bad_input(camera, make, match):
    with pytest.raises(CalibrationError, match=match):
        make(camera)
