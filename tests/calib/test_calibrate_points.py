import functools

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import (
    CalibrationError,
    calibrate_dlt,
    calibrate_pnp,
    leave_one_out,
    look_at_camera,
    pair_control_points,
    project,
    refine_camera,
)


@pytest.fixture
def camera():
    return look_at_camera("A", position_m=(14.0, -14.0, 1.5), target_m=(0, 0, 1), image_size=(1024, 768),
                          focal_px=5120.0, dist=(-2.0, 0.0, 0.0, 0.0, 0.0))


@pytest.fixture
def points():
    """18 control points on 6 poles around the circle (as in the synthetic scene)."""
    az = np.radians(np.arange(30, 360, 60))
    return np.array([(1.5 * np.cos(a), 1.5 * np.sin(a), h + 0.1 * (k % 3))
                     for k, a in enumerate(az) for h in (0.25, 0.95, 1.65)])


def test_dlt_exact_without_distortion(camera, points):
    cam = camera.replace(dist=())
    fit = calibrate_dlt(points, project(points, cam), name="A", image_size=cam.image_size, refine=False)
    # noise-free projections: the linear DLT is exact up to rounding (1e-6 px acceptance, 1e-6 m)
    assert fit.rms_px < 1e-6
    assert_allclose(fit.camera.center_m, cam.center_m, atol=1e-6)
    assert_allclose(fit.camera.fx_px, cam.fx_px, rtol=1e-8)
    assert fit.method == "dlt"


def test_dlt_refine_recovers_k1(camera, points):
    fit = calibrate_dlt(points, project(points, camera), name="A", image_size=camera.image_size,
                        distortion="k1")
    # noise-free: the refinement converges to the true camera (LM tolerance ~1e-8 relative)
    assert fit.rms_px < 1e-6
    assert_allclose(fit.camera.dist[0], -2.0, rtol=1e-5)
    assert_allclose(fit.camera.center_m, camera.center_m, atol=1e-4)


def test_dlt_with_circle_rim_exact(camera, points):
    t = np.linspace(0, 2 * np.pi, 20, endpoint=False)
    rim = project(np.c_[1.0675 * np.cos(t), 1.0675 * np.sin(t), 0 * t], camera)
    fit = calibrate_dlt(points, project(points, camera), name="A", image_size=camera.image_size, distortion="k1",
                        fix_principal_point=True, rim_px=rim, circle_radius_m=1.0675)
    # exact clicks of both kinds: the joint refinement converges to the truth (LM tolerance)
    assert fit.method == "dlt+refine+circle"
    assert_allclose(fit.camera.center_m, camera.center_m, atol=1e-4)
    assert fit.rim_residuals_px.shape == (20, 2) and np.abs(fit.rim_residuals_px).max() < 1e-5
    with pytest.raises(CalibrationError, match="circle_radius_m"):
        calibrate_dlt(points, project(points, camera), name="A", image_size=camera.image_size, rim_px=rim)


def test_dlt_noise_figures(camera, points):
    rng = np.random.default_rng(7)
    x = project(points, camera) + rng.normal(0, 0.5, (len(points), 2))
    fit = calibrate_dlt(points, x, name="A", image_size=camera.image_size, distortion="k1",
                        fix_principal_point=True)
    dist_m = np.linalg.norm(camera.center_m)
    # 0.5 px noise at 20 m: Monte Carlo gives ~0.8 % mean centre error, p95 ~2.2 %
    assert np.linalg.norm(fit.camera.center_m - camera.center_m) < 0.03 * dist_m
    assert abs(fit.camera.fx_px / camera.fx_px - 1) < 0.03
    # residual RMS per axis ~ sigma * sqrt((36 - 10) / 36) = 0.85 sigma, allow sampling spread
    assert 0.5 < fit.rms_px / np.sqrt(2) / 0.5 < 1.2
    assert fit.residuals_px.shape == (18, 2) and fit.inliers.all()


def test_pnp_rejects_a_misclick(camera, points):
    rng = np.random.default_rng(3)
    x = project(points, camera) + rng.normal(0, 0.5, (len(points), 2))
    x[4] += (25.0, -10.0)
    start = camera.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 1))
    fit = calibrate_pnp(points, x, start, threshold_px=3.0)
    assert not fit.inliers[4] and fit.inliers.sum() >= 16
    # known intrinsics: centre within 0.15 % of the 20 m distance (acceptance figure of issue 4)
    assert np.linalg.norm(fit.camera.center_m - camera.center_m) < 0.0015 * 19.8
    assert fit.errors_px[4] > 20


def test_pnp_exact(camera, points):
    fit = calibrate_pnp(points, project(points, camera), camera.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 1)),
                        ransac=False)
    assert fit.rms_px < 1e-6  # noise-free: exact up to LM tolerance
    assert_allclose(fit.camera.center_m, camera.center_m, atol=1e-6)


def test_leave_one_out_names_the_misclicked_point(camera, points):
    rng = np.random.default_rng(11)
    x = project(points, camera) + rng.normal(0, 0.3, (len(points), 2))
    x[9] += (6.0, 4.0)
    names = [f"P{k:02d}" for k in range(len(points))]
    fit = functools.partial(calibrate_dlt, name="A", image_size=camera.image_size, distortion="k1",
                            fix_principal_point=True)
    loo = leave_one_out(points, x, fit, point_names=names)
    assert loo.worst_point == "P09"
    assert loo.errors_px[9] > 3 * np.median(loo.errors_px)


def test_refine_from_perturbed_start(camera, points):
    start = camera.replace(fx_px=5400.0, fy_px=5400.0, rvec=tuple(np.array(camera.rvec) + 0.01))
    fit = refine_camera(start, points, project(points, camera))
    assert fit.rms_px < 1e-6  # exact data, same model: converges to the truth
    assert_allclose(fit.camera.fx_px, 5120.0, rtol=1e-6)


def test_pair_control_points_order():
    names, X, x = pair_control_points(["a", "b", "c"], np.eye(3), ["c", "a"], [[1, 2], [3, 4]])
    assert names == ("c", "a")
    assert_allclose(X, [[0, 0, 1], [1, 0, 0]])


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda P, x: calibrate_dlt(P[:5], x[:5], name="A", image_size=(1024, 768)), "at least 6"),
        (lambda P, x: calibrate_dlt(np.c_[P[:, :2], np.zeros(len(P))], x, name="A", image_size=(1024, 768)),
         "coplanar"),
        (lambda P, x: calibrate_dlt(P, x[:-1], name="A", image_size=(1024, 768)), "same number"),
        (lambda P, x: calibrate_dlt(P, np.where(np.arange(len(x))[:, None] == 2, np.nan, x), name="A",
                                    image_size=(1024, 768)), "finite"),
        (lambda P, x: calibrate_dlt(P, x, name="A", image_size=(0, 768)), "image_size"),
        (lambda P, x: calibrate_dlt(P, x, name="A", image_size=(1024, 768), distortion="k9"), "distortion"),
        (lambda P, x: calibrate_dlt(P, x, name="A", image_size=(1024, 768), refine=False, distortion="k1"),
         "need refine=True"),
        (lambda P, x: pair_control_points(["a"], [[0, 0, 0]], ["b"], [[1, 1]], camera="B"), "'b' is not a surveyed"),
        (lambda P, x: pair_control_points(["a"], [[0, 0, 0]], ["a", "a"], [[1, 1], [2, 2]]), "clicked twice"),
        (lambda P, x: calibrate_pnp(P, x, look_at_camera("A", position_m=(0, -20, 1), target_m=(0, 0, 1),
                                                         image_size=(9, 9), focal_px=9), threshold_px=0),
         "threshold_px"),
    ],
)
def test_bad_input(camera, points, call, match):
    with pytest.raises(CalibrationError, match=match):
        call(points, project(points, camera))


def test_calibration_error_is_value_error():
    assert issubclass(CalibrationError, ValueError)
