import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import (
    CalibrationError,
    bundle_adjust,
    calibrate_pnp,
    look_at_camera,
    project,
    triangulate_linear,
)


def _scene():
    cams = [look_at_camera(n, position_m=(20 * np.cos(a), 20 * np.sin(a), 1.5), target_m=(0, 0, 1),
                           image_size=(1024, 768), focal_px=5120.0, dist=(-2.0, 0, 0, 0, 0))
            for n, a in zip("ABC", np.radians([-45.0, 75.0, 195.0]))]
    az = np.radians(np.arange(30, 360, 60))
    cp = np.array([(1.5 * np.cos(a), 1.5 * np.sin(a), h + 0.1 * (k % 3))
                   for k, a in enumerate(az) for h in (0.25, 0.95, 1.65)])
    rng = np.random.default_rng(2)
    pts = rng.uniform([-0.8, -0.8, 0.1], [0.8, 0.8, 2.0], (150, 3))  # "landmarks" inside the circle
    return cams, cp, pts, rng


def test_triangulate_linear_exact():
    cams, _, pts, _ = _scene()
    obs = np.stack([project(pts, c) for c in cams])
    obs[0, :10] = np.nan  # seen by two cameras only
    obs[1:, 10] = np.nan  # seen by one camera: NaN
    X = triangulate_linear(obs, cams)
    assert_allclose(X[np.arange(150) != 10], pts[np.arange(150) != 10], atol=1e-6)  # exact data, 1e-6 m
    assert np.all(np.isnan(X[10]))


def test_bundle_improves_pnp_cameras():
    cams, cp, pts, rng = _scene()
    cp_px = np.stack([project(cp, c) for c in cams]) + rng.normal(0, 0.5, (3, len(cp), 2))
    obs = np.stack([project(pts, c) for c in cams]) + rng.normal(0, 0.5, (3, len(pts), 2))
    start = [calibrate_pnp(cp, cp_px[k], c.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 1))).camera
             for k, c in enumerate(cams)]
    res = bundle_adjust(start, obs, control_points_m=cp, control_px=cp_px)
    before = [np.linalg.norm(s.center_m - c.center_m) for s, c in zip(start, cams)]
    after = [np.linalg.norm(s.center_m - c.center_m) for s, c in zip(res.cameras, cams)]
    # 150 shared points add rigidity to the 18 control points: the centres move towards the truth
    # (seeded draw: 15 -> 11 mm mean; Monte Carlo in benchmarks/bench_calibration.py)
    assert np.mean(after) < 0.9 * np.mean(before)
    assert np.all(res.rms_after_px <= res.rms_before_px + 1e-9)
    # 3 of every 6 numbers of a free point are used by its position: length RMS ~ 0.71 * sqrt(1/2) = 0.5 px
    assert np.all(res.rms_after_px < 0.6)
    assert res.converged and res.n_observations.tolist() == [150 + 18] * 3


@pytest.mark.parametrize("engine", ["scipy", "pycolmap"])
def test_bundle_refines_focal_and_k1_exactly(engine):
    cams, cp, pts, _ = _scene()
    cp_px = np.stack([project(cp, c) for c in cams])
    obs = np.stack([project(pts, c) for c in cams])
    start = [c.replace(fx_px=c.fx_px * 1.01, fy_px=c.fy_px * 1.01, dist=(-1.8, 0, 0, 0, 0),
                       tvec_m=tuple(np.array(c.tvec_m) + 0.05)) for c in cams]
    res = bundle_adjust(start, obs, control_points_m=cp, control_px=cp_px, refine_focal=True, refine_k1=True,
                        engine=engine)
    assert res.converged
    for r, c in zip(res.cameras, cams):
        # exact observations: the optimum is the truth (trust-region tolerance ~1e-8 relative); for pycolmap
        # this also checks the half-pixel shift between COLMAP's pixel corner origin and kinodigit's centre
        assert_allclose([r.cx_px, r.cy_px], [c.cx_px, c.cy_px], atol=1e-9)  # the principal point is kept
        assert_allclose(r.fx_px, c.fx_px, rtol=1e-5)
        assert_allclose(r.dist[0], -2.0, rtol=1e-4)
        assert_allclose(r.center_m, c.center_m, atol=1e-3)
    assert np.all(res.rms_after_px < 1e-4)


def test_engines_agree_and_hold_the_gauge():
    cams, cp, pts, rng = _scene()
    cp_px = np.stack([project(cp, c) for c in cams]) + rng.normal(0, 0.5, (3, len(cp), 2))
    obs = np.stack([project(pts, c) for c in cams]) + rng.normal(0, 0.5, (3, len(pts), 2))
    start = [calibrate_pnp(cp, cp_px[k], c.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 1))).camera
             for k, c in enumerate(cams)]
    a = bundle_adjust(start, obs, control_points_m=cp, control_px=cp_px, refine_focal=True, engine="scipy")
    b = bundle_adjust(start, obs, control_points_m=cp, control_px=cp_px, refine_focal=True, engine="pycolmap")
    assert_allclose(b.rms_before_px, a.rms_before_px)  # the same problem, the same start
    for ca, cb in zip(a.cameras, b.cameras):
        # nearly the same cost: soft-l1 per coordinate (scipy) vs per 2-D residual (Ceres) moves the optimum
        # by a few mm of 20 m (measured 5 mm), inside the ~15 mm scatter of the estimate itself
        assert_allclose(cb.center_m, ca.center_m, atol=0.01)
        assert_allclose(cb.fx_px, ca.fx_px, rtol=1e-3)
    assert_allclose(b.points_m, a.points_m, atol=1e-3)  # the points lie 20 times nearer the world origin
    # the scipy engine has no gauge freedom (control points are not parameters), so agreeing with it to 1 cm
    # shows that the constant control points held pycolmap's world frame and scale too


def test_bundle_bad_engine():
    cams, cp, pts, _ = _scene()
    cp_px = np.stack([project(cp, c) for c in cams])
    obs = np.stack([project(pts, c) for c in cams])
    with pytest.raises(CalibrationError, match="engine: expected 'scipy' or 'pycolmap'"):
        bundle_adjust(cams, obs, control_points_m=cp, control_px=cp_px, engine="ceres")
    k3 = [c.replace(dist=(-2.0, 0, 0, 0, 0.1)) for c in cams]
    with pytest.raises(CalibrationError, match="camera 'A': engine 'pycolmap' takes k1, k2, p1, p2 only"):
        bundle_adjust(k3, obs, control_points_m=cp, control_px=cp_px, engine="pycolmap")


def test_bundle_needs_control_points():
    cams, cp, pts, _ = _scene()
    cp_px = np.stack([project(cp, c) for c in cams])
    cp_px[1, 2:] = np.nan
    obs = np.stack([project(pts, c) for c in cams])
    with pytest.raises(CalibrationError, match="camera 'B': 2 control points"):
        bundle_adjust(cams, obs, control_points_m=cp, control_px=cp_px)
    with pytest.raises(CalibrationError, match="observations_px"):
        bundle_adjust(cams, obs[:2], control_points_m=cp, control_px=cp_px)
