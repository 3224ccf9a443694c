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
