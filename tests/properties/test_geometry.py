"""Property tests (hypothesis): projection, undistortion, rays and triangulation agree for random cameras.

Cameras look at the origin region from 5 to 60 m, with focal lengths of 500
to 8000 px, rolls and mild lens distortion (|k1| <= 0.2, |k2| <= 0.05,
tangential <= 0.002); points lie within 2 m of the target and project inside
the image. Tolerances are a few 1e-6 of the scale (floating point through a
50-step undistortion and a least-squares solve). ``derandomize=True``.
"""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from calib import distort_points, look_at_camera, pixel_rays, project, undistort_points
from kinematics import ray_midpoint, triangulate

SETTINGS = settings(derandomize=True, max_examples=200, deadline=None)
SIZE = (1280, 960)


@st.composite
def cameras(draw, n=2):
    target = np.array([draw(st.floats(-1, 1)), draw(st.floats(-1, 1)), draw(st.floats(0.5, 1.5))])
    out = []
    for i in range(n):
        az = np.radians(draw(st.floats(0, 360)) + 360.0 * i / n)  # spread around, so views are not parallel
        dist = draw(st.floats(5, 60))
        pos = target + dist * np.array([np.cos(az), np.sin(az), draw(st.floats(-0.3, 0.5))])
        dist_coeffs = (draw(st.floats(-0.2, 0.2)), draw(st.floats(-0.05, 0.05)), draw(st.floats(-0.002, 0.002)),
                       draw(st.floats(-0.002, 0.002)), 0.0)
        out.append(look_at_camera(f"C{i}", position_m=pos, target_m=target, image_size=SIZE,
                                  focal_px=draw(st.floats(500, 8000)), roll_deg=draw(st.floats(-20, 20)),
                                  dist=dist_coeffs))
    return out, target


def _points_in_view(cams, target, rng_seed, n=12):
    """Points within 2 m of the target that every camera sees inside its image (margin 5 %)."""
    rng = np.random.default_rng(rng_seed)
    X = target + rng.uniform(-2, 2, (200, 3))
    ok = np.ones(len(X), bool)
    for cam in cams:
        p = project(X, cam)
        depth = (X - cam.center_m) @ cam.R[2]
        ok &= (depth > 0) & np.all((p > 0.05 * np.array(SIZE)) & (p < 0.95 * np.array(SIZE)), axis=1)
    return X[ok][:n]


def _views(cams, target, seed):
    """Points every camera sees, and their exact projections ``(C, N, 2)``."""
    X = _points_in_view(cams, target, seed)
    return X, np.stack([project(X, cam) for cam in cams]) if len(X) else np.zeros((len(cams), 0, 2))


@SETTINGS
@given(cams=cameras(n=1), seed=st.integers(0, 2**32 - 1))
def test_undistort_then_distort_is_the_identity_and_rays_pass_through_the_points(cams, seed):
    (cam,), target = cams
    X = _points_in_view([cam], target, seed)
    if len(X) == 0:
        return
    p = project(X, cam)
    assert_allclose(distort_points(undistort_points(p, cam), cam), p, atol=1e-6)  # px
    rays = pixel_rays(p, cam)
    assert_allclose(np.linalg.norm(rays, axis=-1), 1.0, rtol=1e-12)
    v = X - cam.center_m
    off = np.linalg.norm(v - np.sum(v * rays, axis=-1)[:, None] * rays, axis=-1)  # distance of X from its ray
    assert np.all(off <= 1e-7 * np.linalg.norm(v, axis=-1) + 1e-9)


@SETTINGS
@given(cams=st.integers(2, 4).flatmap(lambda n: cameras(n=n)), seed=st.integers(0, 2**32 - 1))
def test_triangulating_exact_projections_gives_the_points_back(cams, seed):
    cams, target = cams
    X, views = _views(cams, target, seed)
    if len(X) == 0:
        return
    tri = triangulate(views, cams)
    scale = max(float(np.linalg.norm(cam.center_m - target)) for cam in cams)
    assert_allclose(tri.points_m, X, atol=2e-6 * scale)  # m
    assert np.all(tri.reproj_px < 1e-4) and np.all(tri.n_cameras == len(cams))
    mid, gap = ray_midpoint(views[:2], cams[:2])
    assert_allclose(mid, X, atol=2e-6 * scale)
    assert np.all(gap < 2e-6 * scale)


@SETTINGS
@given(cams=cameras(n=2), seed=st.integers(0, 2**32 - 1))
def test_a_missing_view_is_nan_not_a_guess(cams, seed):
    cams, target = cams
    X, views = _views(cams, target, seed)
    if len(X) == 0:
        return
    views[1, 0] = np.nan
    tri = triangulate(views, cams)
    assert np.isnan(tri.points_m[0]).all() and np.isfinite(tri.points_m[1:]).all()
