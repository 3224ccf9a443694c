"""Rim points found in the image near a few clicks: accuracy on a drawn edge, occluders, bad input."""

import numpy as np
import pytest

from calib import (
    CalibrationError,
    circle_pose,
    find_rim_edges,
    look_at_camera,
    pixel_rays,
    project,
    undistort_points,
)

R_M = 1.0675


@pytest.fixture(scope="module")
def scene():
    """A distorted camera 10 m away and an image of the circle: dark inside, bright outside.

    The edge is drawn in image space (grey level a tanh of the signed pixel distance from the true
    edge, to first order in the ground radius), so it is symmetric and its gradient maximum lies on
    the true projected circle.
    """
    cam = look_at_camera("A", position_m=(0.0, -10.0, 2.5), target_m=(0.0, 0.0, 0.0), image_size=(640, 480),
                         focal_px=800.0, dist=(-0.2, 0.0, 0.0, 0.0, 0.0))
    ys, xs = np.mgrid[0:480, 0:640].astype(float)
    ray = pixel_rays(np.stack([xs, ys], -1), cam)
    g = cam.center_m + ray * (-cam.center_m[2] / ray[..., 2:3])
    rho = np.hypot(g[..., 0], g[..., 1])
    gy, gx = np.gradient(rho)
    d_px = (rho - R_M) / np.hypot(gx, gy)
    img = 140.0 + 80.0 * np.tanh(d_px / 1.2)
    return cam, img


def _clicks(cam, n=12, seed=0, sigma=0.5):
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, 2 * np.pi) + np.arange(n) * 2 * np.pi / n
    return project(np.c_[R_M * np.cos(t), R_M * np.sin(t), 0 * t], cam) + rng.normal(0, sigma, (n, 2))


def _edge_error_px(points_px, cam):
    """Distance (ideal px) of each point from the true projected circle."""
    curve = undistort_points(project(np.c_[R_M * np.cos(np.linspace(0, 2 * np.pi, 20000)),
                                           R_M * np.sin(np.linspace(0, 2 * np.pi, 20000)), np.zeros(20000)], cam), cam)
    ideal = undistort_points(points_px, cam)
    return np.min(np.linalg.norm(ideal[:, None] - curve[None], axis=-1), axis=1)


def test_edges_lie_on_the_true_rim_and_fix_the_scale(scene):
    cam, img = scene
    intr = cam.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0))
    rng = np.random.default_rng(3)
    edges = find_rim_edges(img + rng.normal(0, 2.0, img.shape), _clicks(cam), intr)
    assert edges.n_points == edges.n_samples == 180  # every 2 deg, the whole rim inside the image
    err = _edge_error_px(edges.points_px, cam)
    # a symmetric 160-level edge with 2 levels of noise: the parabola-refined gradient maximum scatters by
    # ~0.09 px (measured; 0.04 px without noise, the first-order edge drawing); far below a click's 0.5 px
    assert np.sqrt(np.mean(err**2)) < 0.12 and err.max() < 0.4
    d_true = float(np.linalg.norm(cam.t))
    clicks_only = circle_pose(_clicks(cam), intr).distance_m
    from_image = circle_pose(edges.points_px, intr).distance_m
    # 180 points at ~0.03 px against 12 clicks at 0.5 px: the scale error falls well below 0.1 %
    assert abs(from_image / d_true - 1) < 1e-3
    assert abs(from_image / d_true - 1) < abs(clicks_only / d_true - 1)


def test_first_ellipse_a_few_pixels_off_still_converges(scene):
    cam, img = scene
    intr = cam.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0))
    edges = find_rim_edges(img, _clicks(cam, n=6, sigma=1.5, seed=5), intr)
    # 6 clicks at 1.5 px: the first ellipse is off by up to ~3 px; the 6 px window finds the edge
    assert edges.n_points > 170 and _edge_error_px(edges.points_px, cam).max() < 0.1


def test_occluded_rim_is_rejected(scene):
    cam, img = scene
    intr = cam.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0))
    occluded = img.copy()
    # an "athlete": a bright upright block over part of the front of the rim, with its own edges
    front = project(np.array([[0.0, -R_M, 0.0]]), cam)[0]
    x0, y0 = int(front[0]) - 25, int(front[1]) - 80
    occluded[y0:y0 + 100, x0:x0 + 50] = 250.0
    occluded[y0 + 30:y0 + 60, x0:x0 + 50] = 30.0
    edges = find_rim_edges(occluded, _clicks(cam), intr)
    assert 120 < edges.n_points < edges.n_samples  # the covered samples are gone, the rest kept
    inside = np.all((edges.points_px >= [x0 - 1, y0 - 1]) & (edges.points_px <= [x0 + 50, y0 + 100]), axis=1)
    assert not inside.any()
    assert _edge_error_px(edges.points_px, cam).max() < 0.1  # noise-free: only the kept true rim
    d_true = float(np.linalg.norm(cam.t))
    assert abs(circle_pose(edges.points_px, intr).distance_m / d_true - 1) < 1e-3


@pytest.mark.parametrize(
    "kwargs, image, match",
    [
        ({"polarity": "up"}, None, "polarity: expected one of rising, falling, any"),
        ({"step_deg": 0.0}, None, "step_deg: expected a positive number"),
        ({"passes": 0}, None, "passes: expected a positive int"),
        ({}, np.zeros((100, 100)), "the image is 100x100 px"),
        ({}, np.full((480, 640), 100.0), "the rim's edge was found at 0 of"),
        ({}, np.zeros((480, 640, 2)), "image: expected a grey"),
    ],
)
def test_bad_input(scene, kwargs, image, match):
    cam, img = scene
    intr = cam.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0))
    with pytest.raises(CalibrationError, match=match):
        find_rim_edges(img if image is None else image, _clicks(cam), intr, **kwargs)


def test_too_few_clicks(scene):
    cam, img = scene
    with pytest.raises(CalibrationError, match="at least 5 points"):
        find_rim_edges(img, _clicks(cam)[:4], cam)
