"""Lens calibration on synthetic checkerboards rendered through a known distorted camera."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import (
    CalibrationError,
    Camera,
    calibrate_lens,
    calibrate_lens_from_images,
    checkerboard_object_points,
    detect_checkerboard,
    intrinsics_from_lens,
    make_undistorter,
    project,
    undistort_points,
)
from vision.synth import board_corners_m, checkerboard_poses, render_checkerboards

LENS = Camera("L", (320, 240), 210.0, 210.0, 159.5, 119.5, (-0.28, 0.09, 0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def board_set():
    poses = checkerboard_poses(LENS, 9, distance_m=0.3, seed=4)
    images, corners = render_checkerboards(LENS, poses, supersample=2, noise_sigma=1.0, seed=3)
    return images, corners


def test_detection_is_subpixel(board_set):
    images, corners = board_set
    errs = []
    for img, true in zip(images, corners):
        found = detect_checkerboard(img, (9, 6))
        assert found is not None
        if np.linalg.norm(found[0] - true[0]) > np.linalg.norm(found[0] - true[-1]):
            found = found[::-1]  # the symmetric board may be found in reverse order
        errs.append(np.linalg.norm(found - true, axis=1))
    # rendered by exact-area supersampling: the detector is sub-pixel (RMS well under 0.2 px)
    assert np.sqrt(np.mean(np.concatenate(errs) ** 2)) < 0.2


def test_calibrate_lens_recovers_k1_k2(board_set):
    images, _ = board_set
    res = calibrate_lens_from_images(images, inner_corners=(9, 6), square_m=0.03, name="L")
    cam = res.camera
    # a small 320x240 set (9 views) for speed: k1 within 2 %, k2 within 8 %, RMS below 0.2 px; the issue's
    # 2 % on both is met at 640x480 (benchmarks/bench_calibration.py)
    assert_allclose(cam.dist[0], LENS.dist[0], rtol=0.02)
    assert_allclose(cam.dist[1], LENS.dist[1], rtol=0.08)
    assert res.rms_px < 0.2
    assert_allclose([cam.fx_px, cam.fy_px], [210.0, 210.0], rtol=0.01)
    assert res.used.all() and np.all(res.view_rms_px < 0.2)


def test_bad_view_is_rejected(board_set):
    images, corners = board_set
    obj = board_corners_m((9, 6), 0.03) - [0.03, 0.03, 0.0]  # same geometry, first corner at the origin
    views = [detect_checkerboard(img, (9, 6)) for img in images]
    views[4] = views[4] + np.random.default_rng(0).normal(0, 3.0, views[4].shape)  # a blurred, mis-detected view
    views[6] = None  # board not found
    res = calibrate_lens(views, obj, image_size=(320, 240))
    assert not res.used[4] and not res.used[6] and res.used.sum() == 7
    assert np.isnan(res.view_rms_px[6]) and res.view_rms_px[4] > 1.0
    assert_allclose(checkerboard_object_points((9, 6), 0.03), obj, atol=1e-12)


def test_undistorter_matches_point_undistortion(board_set):
    images, corners = board_set
    und = make_undistorter(LENS)
    flat = und(images[0])
    ideal = undistort_points(corners[0], LENS)
    found = detect_checkerboard(flat, (9, 6))
    if np.linalg.norm(found[0] - ideal[0]) > np.linalg.norm(found[0] - ideal[-1]):
        found = found[::-1]
    # the remapped frame puts the corners where point undistortion does (interpolation blur: 0.3 px)
    assert np.sqrt(np.mean(np.sum((found - ideal) ** 2, axis=1))) < 0.3
    assert und.map1.shape == (240, 320)
    with pytest.raises(ValueError, match="expected a 320x240 frame"):
        und(np.zeros((10, 10), np.uint8))


def test_intrinsics_from_lens():
    cam = intrinsics_from_lens("A", focal_mm=120.0, sensor_mm=(36.0, 24.0), image_size=(1800, 1200))
    assert (cam.fx_px, cam.fy_px, cam.cx_px, cam.cy_px) == (6000.0, 6000.0, 899.5, 599.5)
    # a point at the film edge's direction (18 mm off-axis at 120 mm) lands on the image edge, + 0.5 px
    assert_allclose(project(np.array([[0.018, 0.0, 0.120]]), cam), [[899.5 + 900.0, 599.5]], atol=1e-9)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: intrinsics_from_lens("A", focal_mm=0.0, sensor_mm=(36, 24), image_size=(10, 10)), "focal_mm"),
        (lambda: intrinsics_from_lens("A", focal_mm=50.0, sensor_mm=(-36, 24), image_size=(10, 10)), "sensor_mm"),
        (lambda: calibrate_lens_from_images([np.full((60, 80), 128, np.uint8)] * 3, inner_corners=(9, 6),
                                            square_m=0.03), "never found"),
        (lambda: calibrate_lens([None, None], np.zeros((54, 3)), image_size=(80, 60)), "found in 0 of 2"),
        (lambda: calibrate_lens([], np.zeros((54, 3)), image_size=(80, 60), model="fisheye"), "model"),
        (lambda: calibrate_lens_from_images(["/nonexistent.png"], inner_corners=(9, 6), square_m=0.03), "not an image"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(CalibrationError, match=match):
        call()


def test_zero_focal_camera_refused():
    with pytest.raises(ValueError, match="positive focal"):
        Camera("A", (10, 10), 0.0, 10.0, 5.0, 5.0)


def _projected_views(lens, n=12, seed=0, sigma=0.1):
    """Board corners projected through ``lens`` from tilted poses filling the image, with detection noise."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    obj = checkerboard_object_points((9, 6), 0.03)
    centred = obj - obj.mean(axis=0)
    views = []
    w, h = lens.image_size
    while len(views) < n:
        R = Rotation.from_euler("xyz", rng.uniform([-40, -40, -20], [40, 40, 20]), degrees=True)
        t = np.r_[rng.uniform(-0.06, 0.06, 2), rng.uniform(0.25, 0.35)]
        px = project(R.apply(centred) + t, lens) + rng.normal(0, sigma, (len(obj), 2))
        if np.all((px > 2) & (px < [w - 3, h - 3])):
            views.append(px)
    return views, obj


@pytest.mark.parametrize("truth, expected", [
    ((), "none"),
    ((-0.28, 0.0, 0.0, 0.0, 0.0), "k1"),
    ((-0.28, 0.09, 0.0, 0.0, 0.0), "k1k2"),
])
def test_the_data_choose_the_distortion_model(truth, expected):
    lens = LENS.replace(dist=truth)
    views, obj = _projected_views(lens)
    res = calibrate_lens(views, obj, image_size=lens.image_size, model="auto")
    assert res.model == expected  # the least BIC: a coefficient is kept only where the data need it
    assert set(res.model_scores) == {"none", "k1", "k1k2", "k1k2p", "k1k2pk3"}
    assert_allclose(res.camera.fx_px, 210.0, rtol=5e-3)  # 12 views at 0.1 px


def test_principal_point_and_aspect_ratio_held():
    lens = LENS.replace(fy_px=212.0, cx_px=165.0)  # pixels not square, centre off the image centre
    views, obj = _projected_views(lens, seed=1)
    free = calibrate_lens(views, obj, image_size=lens.image_size)
    # free: the truth back (12 views at 0.1 px: measured 0.8 px on the centre, 0.01 % on the aspect ratio)
    assert_allclose(free.camera.cx_px, 165.0, atol=1.5)
    assert_allclose(free.camera.fy_px / free.camera.fx_px, 212.0 / 210.0, rtol=1e-3)
    held = calibrate_lens(views, obj, image_size=lens.image_size, fix_principal_point=True, fix_aspect_ratio=True)
    assert (held.camera.cx_px, held.camera.cy_px) == (159.5, 119.5)
    assert held.camera.fx_px == held.camera.fy_px
    # what holding costs where the truth differs: the fit can tell, its residuals grow above the noise
    # (measured 0.22 px against 0.14 px)
    assert held.rms_px > 1.4 * free.rms_px


def test_charuco_images_map_ids_to_object_points():
    from calib import look_at_camera, parse_board_spec
    from vision.synth import board_to_camera, render_charuco, rig_board_poses

    board = parse_board_spec("charuco:7x5:0.04:0.03:DICT_4X4_50")
    cam = look_at_camera("C", position_m=(0, -0.7, 0.3), target_m=(0, 0, 0.3), image_size=(480, 360), focal_px=520,
                         dist=(-0.2, 0.05, 0, 0, 0))
    poses = rig_board_poses([cam], 8, board_size_m=(0.28, 0.2), centre_m=(0, 0, 0.3), spread_m=0.12, seed=3,
                            coverage="partial", points_m=board.object_points_m, seen_fraction=(0.5, 0.95),
                            max_spin_deg=180)
    images, _ = render_charuco(cam, [board_to_camera(cam, r, t) for r, t in poses], board, supersample=2,
                               noise_sigma=1.0, seed=2)
    res = calibrate_lens_from_images(list(images), board=board, name="C", fix_principal_point=True)
    # partial ChArUco views, ids mapped to their corners: the lens back (8 views, ~0.05 px corners)
    assert res.used.all() and res.rms_px < 0.15
    assert_allclose(res.camera.fx_px, 520.0, rtol=3e-3)
    assert_allclose(res.camera.dist[0], -0.2, atol=0.02)
    with pytest.raises(TypeError, match="board: expected a calib.BoardSpec, got str"):
        calibrate_lens_from_images(list(images), board="charuco:7x5:0.04:0.03:DICT_4X4_50")
