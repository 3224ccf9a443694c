import itertools

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import look_at_camera, pixel_rays, project
from kinematics import Triangulation, ray_midpoint, triangulate

SIZE = (1920, 1080)


def _cameras(offset_m=(0.0, 0.0, 0.0)):
    """Three cameras ~50 m from the capture volume, two with lens distortion."""
    offset = np.asarray(offset_m)
    specs = [
        ("A", (50.0, 0.0, 1.5), (-0.12, 0.05, 0.0004, -0.0003, 0.01), 0.0),
        ("B", (0.0, 50.0, 2.0), (0.08, -0.02, -0.0002, 0.0005), 3.0),
        ("C", (-35.0, -35.0, 6.0), (), -2.0),
    ]
    return [
        look_at_camera(
            name, position_m=np.asarray(pos) + offset, target_m=offset + (0.0, 0.0, 1.0), image_size=SIZE,
            focal_px=6000.0, dist=dist, roll_deg=roll,
        )
        for name, pos, dist, roll in specs
    ]  # fmt: skip


def _points(n=500, seed=5):
    return np.random.default_rng(seed).uniform([-2.0, -2.0, 0.0], [2.0, 2.0, 2.2], size=(n, 3))


def _line_distance(c1, u1, c2, u2):
    """Independent reference: min over (s, t) of |c1 + s u1 - c2 - t u2| by least squares."""
    a = np.c_[u1, -u2]
    st = np.linalg.lstsq(a, c2 - c1, rcond=None)[0]
    return np.linalg.norm(c1 + st[0] * u1 - c2 - st[1] * u2)


def test_noise_free_projections_are_recovered():
    cams = _cameras()
    truth = _points()
    px = np.stack([project(truth, c) for c in cams])
    before = px.copy()
    tri = triangulate(px, cams)
    assert isinstance(tri, Triangulation)
    # exact data: the DLT is exact; undistortion converges to ~1e-15 => measured 3e-14 m; brief: 1e-6 m
    assert_allclose(tri.points_m, truth, rtol=0, atol=1e-6)
    assert np.max(np.abs(tri.points_m - truth)) < 1e-9
    assert_allclose(tri.reproj_px, 0.0, rtol=0, atol=1e-6)  # measured 3e-12 px
    assert_allclose(tri.ray_gap_m, 0.0, rtol=0, atol=1e-9)  # rays meet: measured 4e-15 m
    assert tri.n_cameras.tolist() == [3] * len(truth) and tri.used.all()
    assert tri.residuals_px.shape == (3, len(truth))
    assert np.array_equal(px, before)  # input not mutated
    with pytest.raises(ValueError, match="read-only"):
        tri.points_m[0, 0] = 1.0


@pytest.mark.parametrize("pair", list(itertools.combinations(range(3), 2)))
def test_every_camera_pair_and_ray_midpoint(pair):
    cams = [_cameras()[i] for i in pair]
    truth = _points(200)
    px = np.stack([project(truth, c) for c in cams])
    tri = triangulate(px, cams)
    mid, gap = ray_midpoint(px, cams)
    # exact data, two views: both methods exact up to rounding (measured <= 4e-14 m)
    assert_allclose(tri.points_m, truth, rtol=0, atol=1e-9)
    assert_allclose(mid, truth, rtol=0, atol=1e-9)
    assert_allclose(gap, 0.0, rtol=0, atol=1e-9)


def test_far_from_the_world_origin():
    # world normalisation keeps the DLT conditioned 360 m from the origin
    offset = (300.0, 200.0, 0.0)
    cams = _cameras(offset)
    truth = _points(200) + offset
    tri = triangulate(np.stack([project(truth, c) for c in cams]), cams)
    assert_allclose(tri.points_m, truth, rtol=0, atol=1e-9)  # measured 6e-14 m


def test_missing_views_and_min_views():
    cams = _cameras()
    truth = _points(6)
    px = np.stack([project(truth, c) for c in cams])
    px[0, 1] = np.nan  # point 1: views B, C
    px[1, 2, 0] = np.nan  # point 2: half a coordinate missing is missing -> views A, C
    px[:2, 3] = np.nan  # point 3: only C
    px[:, 4] = np.nan  # point 4: nowhere
    tri = triangulate(px, cams)
    assert tri.n_cameras.tolist() == [3, 2, 2, 1, 0, 3]
    ok = np.array([True, True, True, False, False, True])
    assert np.isnan(tri.points_m[~ok]).all() and np.isnan(tri.reproj_px[~ok]).all()
    assert np.isnan(tri.ray_gap_m[~ok]).all() and not tri.used[:, ~ok].any()
    assert_allclose(tri.points_m[ok], truth[ok], rtol=0, atol=1e-9)  # exact data
    assert tri.used[:, 1].tolist() == [False, True, True]
    assert np.isnan(tri.residuals_px[0, 1]) and np.isfinite(tri.residuals_px[1:, 1]).all()

    strict = triangulate(px, cams, min_views=3)
    assert np.flatnonzero(np.isfinite(strict.points_m[:, 0])).tolist() == [0, 5]
    assert strict.n_cameras.tolist() == [3, 2, 2, 1, 0, 3]


def test_leading_shape_tracks():
    cams = _cameras()
    truth = _points(4 * 5).reshape(4, 5, 3)  # (T, K, 3)
    px = np.stack([project(truth, c) for c in cams])  # (C, T, K, 2)
    px[1, 2, 3] = np.nan
    tri = triangulate(px, cams)
    assert tri.points_m.shape == (4, 5, 3) and tri.reproj_px.shape == (4, 5)
    assert tri.residuals_px.shape == (3, 4, 5) and tri.used.shape == (3, 4, 5)
    assert tri.n_cameras[2, 3] == 2 and tri.n_cameras.dtype.kind == "i"
    assert_allclose(tri.points_m, truth, rtol=0, atol=1e-9)  # exact data


def test_ray_gap_equals_constructed_offset():
    # Two skew lines with a known common perpendicular: line A through X along a, line B
    # through X + g n along b, with n = a x b / |a x b|; their distance is g exactly.
    x = np.array([0.4, -0.3, 1.2])
    a = np.array([-1.0, 0.05, 0.01])
    b = np.array([0.1, -1.0, -0.02])
    a /= np.linalg.norm(a)
    b /= np.linalg.norm(b)
    n = np.cross(a, b)
    n /= np.linalg.norm(n)
    gap_m = 0.037
    y = x + gap_m * n
    dist = [(-0.1, 0.02, 0.0, 0.0), (0.05, 0.0, 0.0001, 0.0)]
    cam_a = look_at_camera("A", position_m=x - 50 * a, target_m=(0, 0, 1), image_size=SIZE, focal_px=6000.0, dist=dist[0])
    cam_b = look_at_camera("B", position_m=y - 48 * b, target_m=(0, 0, 1), image_size=SIZE, focal_px=6000.0, dist=dist[1])
    px = np.stack([project(x[None], cam_a), project(y[None], cam_b)])
    mid, gap = ray_midpoint(px, [cam_a, cam_b])
    # exact construction; undistortion to ~1e-15 over 50 m lever arms: 1e-9 m
    assert_allclose(gap, [gap_m], rtol=0, atol=1e-9)
    assert_allclose(mid, [x + 0.5 * gap_m * n], rtol=0, atol=1e-9)
    tri = triangulate(px, [cam_a, cam_b])
    assert_allclose(tri.ray_gap_m, [gap_m], rtol=0, atol=1e-9)
    # inconsistent views: a non-zero reprojection error, the RMS of the per-view residuals
    res = np.array([np.linalg.norm(project(tri.points_m, c) - p, axis=-1) for c, p in zip((cam_a, cam_b), px)])
    assert_allclose(tri.residuals_px, res, rtol=1e-12)
    assert_allclose(tri.reproj_px, np.sqrt(np.mean(res**2, axis=0)), rtol=1e-12)
    assert tri.reproj_px[0] > 1.0  # 37 mm at 50 m with f = 6000 px: ~2 px apart


def test_largest_pairwise_gap_for_three_views():
    cams = _cameras()
    truth = _points(50)
    rng = np.random.default_rng(9)
    px = np.stack([project(truth, c) for c in cams]) + rng.normal(scale=2.0, size=(3, 50, 2))
    px[2, :10] = np.nan  # first 10 points: only A and B
    tri = triangulate(px, cams)
    rays = [pixel_rays(px[i], c) for i, c in enumerate(cams)]
    for k in range(50):
        pairs = [(0, 1)] if k < 10 else list(itertools.combinations(range(3), 2))
        ref = max(_line_distance(cams[i].center_m, rays[i][k], cams[j].center_m, rays[j][k]) for i, j in pairs)
        # closed form vs least squares on millimetre gaps: 1e-9 m
        assert_allclose(tri.ray_gap_m[k], ref, rtol=0, atol=1e-9)


def test_noisy_pixels_give_small_errors():
    cams = _cameras()
    truth = _points(2000)
    rng = np.random.default_rng(21)
    px = np.stack([project(truth, c) for c in cams]) + rng.normal(scale=0.5, size=(3, 2000, 2))
    tri = triangulate(px, cams)
    rms_m = np.sqrt(np.mean(np.sum((tri.points_m - truth) ** 2, axis=-1)))
    # 0.5 px at 50 m with f = 6000 px is ~4 mm per view; measured RMS 5.6 mm
    assert rms_m < 0.01
    # 6 coordinates, 3 unknowns: the squared residuals sum to ~sigma^2 chi2(3) and reproj_px
    # is sqrt(that / 3 views); median sqrt(0.25 * 2.366 / 3) = 0.444 px (measured 0.442)
    assert 0.41 < np.median(tri.reproj_px) < 0.48


def test_parallel_rays_midpoint_is_nan():
    cam_a = look_at_camera("A", position_m=(0, -50, 1), target_m=(0, 0, 1), image_size=SIZE, focal_px=6000.0)
    cam_b = look_at_camera("B", position_m=(3, -50, 1), target_m=(3, 0, 1), image_size=SIZE, focal_px=6000.0)
    centre = np.array([[[(SIZE[0] - 1) / 2, (SIZE[1] - 1) / 2]]] * 2)  # both optical axes
    mid, gap = ray_midpoint(centre, [cam_a, cam_b])
    assert np.isnan(mid).all()
    assert_allclose(gap, [3.0], rtol=0, atol=1e-12)  # the baseline: exact geometry
    missing = centre.copy()
    missing[1] = np.nan
    mid, gap = ray_midpoint(missing, [cam_a, cam_b])
    assert np.isnan(mid).all() and np.isnan(gap).all()


@pytest.mark.parametrize(
    "points, cams, kwargs, error, match",
    [
        (np.zeros((3, 4, 2)), "dict", {}, TypeError, "cameras: expected a sequence of calib.Camera"),
        (np.zeros((3, 4, 2)), "one", {}, TypeError, "cameras: expected a sequence"),
        (np.zeros((3, 4, 2)), "with_none", {}, TypeError, r"cameras\[2\]: expected a calib.Camera"),
        (np.zeros((2, 4, 2)), "cams", {}, ValueError, "got 2 views .* and 3 cameras"),
        (np.zeros((3, 4, 3)), "cams", {}, ValueError, r"points_px: expected an array of shape \(C, \.\.\., 2\)"),
        (np.zeros(2), "cams", {}, ValueError, "points_px: expected"),
        (np.zeros((3, 4, 2), dtype=complex), "cams", {}, TypeError, "points_px: expected real numbers"),
        (np.zeros((3, 4, 2)), "cams", {"min_views": 1}, ValueError, "min_views: expected an integer from 2 to 3"),
        (np.zeros((3, 4, 2)), "cams", {"min_views": 4}, ValueError, "min_views"),
        (np.zeros((3, 4, 2)), "cams", {"min_views": 2.0}, ValueError, "min_views"),
        (np.zeros((1, 4, 2)), "single", {}, ValueError, "cameras: expected at least 2 cameras"),
    ],
)
def test_bad_input(points, cams, kwargs, error, match):
    cameras = _cameras()
    arg = {
        "cams": cameras, "dict": {c.name: c for c in cameras}, "one": cameras[0], "with_none": cameras[:2] + [None], "single": cameras[:1],
    }[cams]  # fmt: skip
    with pytest.raises(error, match=match):
        triangulate(points, arg, **kwargs)


def test_ray_midpoint_needs_two_cameras():
    cams = _cameras()
    with pytest.raises(ValueError, match="cameras: expected exactly 2 cameras"):
        ray_midpoint(np.zeros((3, 4, 2)), cams)
