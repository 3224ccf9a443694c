"""Robust triangulation: covariance against Monte Carlo, sigma-scaled outlier rejection, optimal two-view."""


import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import look_at_camera, project
from kinematics import triangulate, triangulate_optimal, triangulate_robust


def _pair(angle_deg, dist=(-0.08, 0.01, 0.0, 0.0)):
    a = np.deg2rad(angle_deg)
    kw = dict(target_m=(0, 0, 1), image_size=(1024, 768), focal_px=2500.0)
    return [
        look_at_camera("A", position_m=(40, 0, 1.5), dist=dist, **kw),
        look_at_camera("B", position_m=(40 * np.cos(a), 40 * np.sin(a), 1.2), **kw),
    ]


@pytest.mark.parametrize("angle_deg", [30, 60, 90, 120, 150, 170])
def test_propagated_covariance_matches_monte_carlo(angle_deg):
    rng = np.random.default_rng(angle_deg)
    cams = _pair(angle_deg)
    X = rng.uniform(-1, 1, (1500, 3)) + [0, 0, 1]
    sigma = rng.uniform(0.2, 0.8, (2, 1500))  # per-sample pixel sigmas
    px = np.stack([project(X, c) for c in cams])
    noisy = px + rng.normal(size=px.shape) * sigma[..., None]
    tri = triangulate_robust(noisy, cams, sigma_px=sigma)
    err = np.sqrt(np.mean(np.sum((tri.points_m - X) ** 2, axis=-1)))
    prop = np.sqrt(np.mean(tri.sigma_m**2))
    # acceptance: the 3-D RMS within 1.2x of the first-order propagated error (measured 0.98-1.02)
    assert prop / 1.2 < err < 1.2 * prop
    # the covariance also gets the shape right: Mahalanobis distances are chi-square with 3 dof
    d = tri.points_m - X
    m2 = np.einsum("ni,nij,nj->n", d, np.linalg.inv(tri.cov_m2), d)
    assert 2.7 < np.mean(m2) < 3.3  # E = 3; sd of the mean of 1500 ~ 0.06
    assert tri.consistent.mean() > 0.99  # alpha = 1e-3


def test_near_opposed_cameras_do_not_blow_up():
    # 178 degrees: the rays nearly coincide, depth comes from perspective only; nothing breaks
    rng = np.random.default_rng(1)
    cams = _pair(178)
    X = rng.uniform(-1, 1, (500, 3)) + [0, 0, 1]
    px = np.stack([project(X, c) for c in cams])
    tri = triangulate_robust(px, cams, sigma_px=0.5)
    assert np.isfinite(tri.points_m).all()
    assert_allclose(tri.points_m, X, atol=1e-6)  # exact data stays exact
    assert np.isfinite(tri.sigma_m).all() and np.all(tri.sigma_m > 0)


def test_outlier_threshold_scales_with_sigma():
    cams = _pair(90) + [look_at_camera("C", position_m=(-30, -25, 3), target_m=(0, 0, 1), image_size=(1024, 768), focal_px=2500.0)]
    X = np.array([[0.2, -0.1, 1.3]] * 2)
    px = np.stack([project(X, c) for c in cams])
    px[2, :] += (3.0, -2.0)  # the same 3.6 px error in camera C for both points
    sigma = np.array([[0.3, 3.0]] * 3)  # point 0 tracked to 0.3 px, point 1 only to 3 px
    tri = triangulate_robust(px, cams, sigma_px=sigma)
    # 3.6 px is 12 sigma for the first point (rejected) but 1.2 sigma for the second (kept)
    assert tri.rejected[:, 0].tolist() == [False, False, True]
    assert not tri.rejected[:, 1].any() and tri.n_used.tolist() == [2, 3]
    assert_allclose(tri.points_m[0], X[0], atol=1e-9)
    assert tri.residuals_px[2, 0] > 3.0  # the rejected view's residual is still reported


def test_two_view_failure_is_marked_not_hidden():
    cams = _pair(90)
    px = np.stack([project(np.array([[0.0, 0.0, 1.0]]), c) for c in cams])
    px[1, 0, 1] += 20.0  # off the epipolar line: two views cannot say which is wrong
    tri = triangulate_robust(px, cams, sigma_px=0.5)
    assert tri.n_used[0] == 2 and not tri.consistent[0] and tri.chi2[0] > 100


def test_optimal_two_view_is_at_least_as_good_as_linear():
    rng = np.random.default_rng(7)
    cams = _pair(60)
    X = rng.uniform(-1, 1, (2000, 3)) + [0, 0, 1]
    px = np.stack([project(X, c) for c in cams])
    noisy = px + rng.normal(0, 0.5, px.shape)
    e_lin = np.linalg.norm(triangulate(noisy, cams).points_m - X, axis=-1)
    e_opt = np.linalg.norm(triangulate_optimal(noisy, cams).points_m - X, axis=-1)
    e_ml = np.linalg.norm(triangulate_robust(noisy, cams, sigma_px=0.5).points_m - X, axis=-1)
    # Hartley-Sturm and the refined ML point are the same optimum (to the refinement's convergence)
    assert_allclose(e_opt, e_ml, atol=2e-4)
    assert np.sqrt(np.mean(e_opt**2)) <= 1.01 * np.sqrt(np.mean(e_lin**2))


@pytest.mark.parametrize("kwargs, match", [
    ({"sigma_px": np.ones((2, 5))}, "sigma_px"),
    ({"sigma_px": 0.0}, "positive"),
    ({"alpha": 2.0}, "alpha"),
])
def test_bad_input(kwargs, match):
    cams = _pair(90)
    px = np.zeros((2, 3, 2))
    with pytest.raises(ValueError, match=match):
        triangulate_robust(px, cams, **kwargs)


def test_fewer_than_two_cameras_for_a_point_is_nan():
    cams = _pair(90)
    px = np.stack([project(np.array([[0.0, 0.0, 1.0]]), c) for c in cams])
    px[1] = np.nan
    tri = triangulate_robust(px, cams)
    assert np.isnan(tri.points_m).all() and tri.n_used[0] == 0 and tri.n_cameras[0] == 1
    with pytest.raises(ValueError, match="at least 2 cameras"):
        triangulate_robust(px[:1], cams[:1])
