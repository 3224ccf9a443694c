"""The renderer: exact marker coverage and centroids, occlusion and visibility, background, effects."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Camera, look_at_camera, project
from vision.synth import (
    CIRCLE_RADIUS_M,
    LANDMARKS,
    MARKER_BRIGHT,
    RIM_WIDTH_M,
    VISIBLE_EXPOSURE,
    SynthSettings,
    body_positions,
    build_cameras,
    disk_coverage,
    draw_body,
    draw_marker,
    draw_markers,
    finish_image,
    frame_gain,
    frame_times_s,
    marker_exposure,
    marker_radii_px,
    render_background,
    render_calibration_image,
    render_frame,
)

IDX = {name: k for k, name in enumerate(LANDMARKS)}


def _centroid(img, center, radius, background=0.0):
    """Intensity centroid of ``img - background`` over the pixels within ``radius + 1.5`` of ``center``.

    The marker covers no pixel beyond ``radius + 0.71`` and the background
    contributes nothing, so the window does not bias the centroid.
    """
    h = int(math.ceil(radius)) + 3
    x0, y0 = int(round(center[0])) - h, int(round(center[1])) - h
    ys, xs = np.mgrid[y0 : y0 + 2 * h + 1, x0 : x0 + 2 * h + 1]
    win = img[y0 : y0 + 2 * h + 1, x0 : x0 + 2 * h + 1].astype(float) - background
    win = np.where(np.hypot(xs - center[0], ys - center[1]) <= radius + 1.5, win, 0.0)
    return np.array([(win * xs).sum() / win.sum(), (win * ys).sum() / win.sum()])


# --- exact coverage and centroids ------------------------------------------------------
def test_disk_coverage_is_exact():
    rng = np.random.default_rng(0)
    for _ in range(20):
        c = rng.uniform(10, 11, 2)
        r = rng.uniform(0.3, 8)
        cov = disk_coverage(c, r, (0, 0, 22, 22))
        assert cov.min() >= 0 and cov.max() <= 1
        # The areas add up to the disk's (closed-form areas: rounding only).
        assert_allclose(cov.sum(), math.pi * r * r, rtol=1e-12)
        # Brute force: 64 x 64 samples per pixel; the sampling error of an
        # edge pixel is at most ~1/64 of its area.
        s = (np.arange(64) + 0.5) / 64 - 0.5
        for i, j in [(int(c[1]), int(c[0] + r)), (int(c[1] + r * 0.7), int(c[0] - r * 0.7))]:
            yy, xx = np.meshgrid(i + s, j + s, indexing="ij")
            brute = np.mean((xx - c[0]) ** 2 + (yy - c[1]) ** 2 < r * r)
            assert abs(cov[i, j] - brute) < 2.0 / 64
    # A window partly outside the disk, and a zero radius.
    assert disk_coverage((0.0, 0.0), 0.0, (0, 0, 3, 3)).sum() == 0
    # A quadrant: the window starts at the pixel edge through the centre.
    assert_allclose(disk_coverage((-0.5, -0.5), 2.0, (0, 0, 4, 4)).sum(), math.pi, rtol=1e-12)


@pytest.mark.parametrize("radius_px", [4.0, 10.5])
def test_marker_centroid_is_its_centre(radius_px):
    rng = np.random.default_rng(1)
    for _ in range(25):
        c = 20 + rng.uniform(-0.5, 0.5, 2)  # sub-pixel offsets
        img = draw_marker(np.zeros((41, 41)), c, radius_px)
        # Exact area coverage: the residual is the pixel-centre sampling of the
        # area integral (< 5e-3 px for these radii); the requirement is 0.05 px.
        assert_allclose(_centroid(img, c, radius_px), c, rtol=0, atol=0.01)
        # Over a flat bright background too (weights: intensity minus
        # background, negative in the dark ring; their sum stays far from 0).
        img = draw_marker(np.full((41, 41), 200.0), c, radius_px)
        assert_allclose(_centroid(img, c, radius_px, background=200.0), c, rtol=0, atol=0.05)


@pytest.mark.parametrize("dist", [(), (-8.0, 0.0, 0.002, -0.003)])
def test_projected_markers_are_centred_on_the_distorted_projection(dist):
    cam = look_at_camera(
        "A", position_m=(20, -20, 1.5), target_m=(0, 0, 1), image_size=(640, 480), focal_px=4000.0, dist=dist
    )
    rng = np.random.default_rng(2)
    # Points spread over the image, to its corners (where distortion is largest).
    pix = np.stack([rng.uniform(40, 600, 12), rng.uniform(40, 440, 12)], axis=1)
    from calib import pixel_rays

    pts = cam.center_m + 28.3 * pixel_rays(pix, cam)
    img = draw_markers(np.zeros((480, 640)), pts, cam, marker_radius_m=0.05)
    q = project(pts, cam)
    r = marker_radii_px(pts, cam, marker_radius_m=0.05)
    assert np.all(r > 5)
    for k in range(len(pts)):
        # The requirement: within 0.05 px of the true distorted projection.
        assert_allclose(_centroid(img, q[k], r[k]), q[k], rtol=0, atol=0.05)
    if dist:
        ideal = project(pts, cam.replace(dist=()))
        assert np.abs(ideal - q).max() > 5  # distortion matters here: the test discriminates


def test_body_markers_over_flat_background_are_centred():
    s = SynthSettings(k1=-20.0, k2=0.0, p1=0.001, p2=-0.001)
    cam = build_cameras(s)[0]
    x = body_positions(frame_times_s(s)[::30])
    n = 0
    for xf in x:
        img, exposure = draw_body(np.zeros((768, 1024)), xf, cam, marker_radius_m=0.04, segments=())
        q = project(xf, cam)
        r = marker_radii_px(xf, cam, marker_radius_m=0.04)
        for k in np.flatnonzero(exposure > 1 - 1e-9):
            # Only markers apart from all others (no overlap of their windows).
            d = np.hypot(*(q - q[k]).T)
            if np.all((d > r + r[k] + 3) | (np.arange(23) == k)):
                assert_allclose(_centroid(img, q[k], r[k]), q[k], rtol=0, atol=0.05)
                n += 1
    assert n > 40


# --- occlusion and visibility ---------------------------------------------------------------
@pytest.fixture(scope="module")
def small_scene():
    # A small image (markers ~3.5 px in radius) keeps the many renders fast.
    s = SynthSettings(image_size=(352, 264), noise_sigma=0.0, blur_sigma_px=0.0)
    return s, build_cameras(s), body_positions(frame_times_s(s)[5::30])


def test_exposure_is_what_is_drawn(small_scene):
    s, cams, x = small_scene
    bg = np.full((264, 352), 60.0)
    seen = {"hidden": 0, "full": 0, "partial": 0}
    for cam in cams:
        for xf in x:
            img, exposure = draw_body(bg, xf, cam, marker_radius_m=s.marker_radius_m)
            assert_allclose(exposure, marker_exposure(xf, cam, marker_radius_m=s.marker_radius_m), atol=1e-12)
            q = project(xf, cam)
            r = marker_radii_px(xf, cam, marker_radius_m=s.marker_radius_m)
            for k in range(23):
                without, _ = draw_body(
                    bg, xf, cam, marker_radius_m=s.marker_radius_m, markers=[j for j in range(23) if j != k]
                )
                if exposure[k] < 1e-9:
                    # Hidden: the marker leaves no trace at all (float32 rounding only).
                    assert np.abs(img - without).max() < 1e-3
                    seen["hidden"] += 1
                elif exposure[k] > 1 - 1e-9:
                    # Fully exposed: exactly an unoccluded marker drawn on the rest.
                    assert np.abs(img - draw_marker(without, q[k], r[k])).max() < 1e-3
                    seen["full"] += 1
                else:
                    if exposure[k] > 0.05:  # partly shown: it does show
                        assert np.abs(img - without).max() > 1.0
                    seen["partial"] += 1
    assert min(seen.values()) > 5, seen  # every case occurs


def test_own_segments_never_hide_a_marker_and_others_do(small_scene):
    s, cams, _ = small_scene
    x = body_positions(frame_times_s(s)[::5])
    ex = np.array([[marker_exposure(xf, cam, marker_radius_m=s.marker_radius_m) for xf in x] for cam in cams])
    # Joint centres lie inside their own capsules yet are seen most of the time.
    for name in ("r_knee", "l_knee", "l_elbow", "head_vertex"):
        assert np.mean(ex[..., IDX[name]] >= VISIBLE_EXPOSURE) > 0.75, name
    # The navel is on the front of the trunk: hidden from behind some of the time.
    assert np.any(ex[..., IDX["navel"]] < 1e-9)
    # Without segments nothing hides the navel.
    cam = cams[0]
    for xf in x:
        e = marker_exposure(xf, cam, marker_radius_m=s.marker_radius_m, segments=())
        assert e[IDX["navel"]] > 0.2


def test_marker_outside_the_image_is_not_visible():
    cam = look_at_camera("A", position_m=(0, -20, 1), target_m=(0, 0, 1), image_size=(64, 48), focal_px=500.0)
    x = body_positions(0.0)[0] + np.array([5.0, 0.0, 0.0])  # off to the side, out of view
    e = marker_exposure(x, cam, marker_radius_m=0.04)
    assert np.all(e == 0)


# --- background and camera effects -------------------------------------------------------
def test_background_shows_the_rim_and_is_deterministic():
    s = SynthSettings(image_size=(320, 240), k1=-2.0, height_m=10.0)  # the circle seen from above
    cam = build_cameras(s)[0]
    bg = render_background(cam, s)
    assert bg.shape == (240, 320) and bg.dtype == np.float32
    assert_allclose(bg, render_background(cam, s))  # same seed, same image
    assert np.abs(bg - render_background(cam, s.replace(seed=1))).max() > 10
    # Rim band seen across (perpendicular to the line of sight): its full 5 cm width.
    view = -cam.center_m[:2] / np.linalg.norm(cam.center_m[:2])
    side = np.array([-view[1], view[0]])
    for sign in (1, -1):
        p = np.append(sign * side * (CIRCLE_RADIUS_M + RIM_WIDTH_M / 2), 0.0)
        x, y = np.round(project(p, cam)).astype(int)
        assert bg[y, x] > 200
    cx, cy = np.round(project([0.0, 0.0, 0.0], cam)).astype(int)
    assert bg[cy, cx] < 150  # concrete inside the circle


def test_finish_image_noise_gain_and_depth():
    flat = np.full((200, 200), 100.0)
    rng = np.random.default_rng(3)
    s = SynthSettings(noise_sigma=2.0, blur_sigma_px=0.0)
    img = finish_image(flat, settings=s, gain=1.1, rng=rng)
    assert img.dtype == np.uint8
    # 40000 samples: the mean is known to 0.01 grey levels; sigma (with the
    # 1/12 of rounding) to ~1 %.
    assert abs(img.mean() - 110.0) < 0.05
    assert abs(img.std() - math.sqrt(4 + 1 / 12)) < 0.05
    s16 = s.replace(bit_depth=16, noise_sigma=0.0)
    img16 = finish_image(flat, settings=s16)
    assert img16.dtype == np.uint16 and int(img16[0, 0]) == 25700
    assert frame_gain(0.0, s.replace(brightness_drift=0.1)) == pytest.approx(0.95)
    assert frame_gain(s.duration_s, s.replace(brightness_drift=0.1)) == pytest.approx(1.05)
    with pytest.raises(TypeError, match="rng"):
        finish_image(flat, settings=s)


def test_blur_keeps_a_marker_centroid():
    c = np.array([30.3, 29.6])
    img = draw_marker(np.zeros((61, 61)), c, 8.0)
    out = finish_image(img, settings=SynthSettings(noise_sigma=0.0, blur_sigma_px=1.5, bit_depth=16))
    # Gaussian blur is symmetric and 16-bit rounding is ~1e-5 of the signal.
    assert_allclose(_centroid(out.astype(float), c, 14.0), c, atol=0.01)


def test_frames_are_deterministic_from_the_seed():
    s = SynthSettings(image_size=(160, 120))
    cam = build_cameras(s)[1]
    bg = render_background(cam, s)
    x = body_positions(0.5)[0]
    a, ea = render_frame(x, cam, s, background=bg, frame_index=7, camera_index=1)
    b, eb = render_frame(x, cam, s, background=bg, frame_index=7, camera_index=1)
    assert np.array_equal(a, b) and np.array_equal(ea, eb)
    c, _ = render_frame(x, cam, s, background=bg, frame_index=8, camera_index=1)
    assert not np.array_equal(a, c)  # another frame: other noise
    d, _ = render_frame(x, cam, s.replace(seed=5), background=bg, frame_index=7, camera_index=1)
    assert not np.array_equal(a, d)


def test_calibration_image_shows_every_control_point():
    s = SynthSettings(image_size=(512, 384), noise_sigma=0.0, blur_sigma_px=0.0)
    for c, cam in enumerate(build_cameras(s)):
        img, q = render_calibration_image(cam, s, background=render_background(cam, s), camera_index=c)
        assert img.shape == (384, 512) and q.shape == (18, 2)
        assert np.all((q > 5) & (q < [507, 379]))
        ij = np.round(q).astype(int)
        assert np.all(img[ij[:, 1], ij[:, 0]] >= MARKER_BRIGHT - 1)  # a bright marker on every point


def test_render_time_full_size_frame():
    s = SynthSettings()
    cam = build_cameras(s)[0]
    bg = render_background(cam, s)
    x = body_positions(frame_times_s(s))
    times = []
    for f in (10, 60, 110):
        t0 = time.perf_counter()
        render_frame(x[f], cam, s, background=bg, frame_index=f, camera_index=0)
        times.append(time.perf_counter() - t0)
    assert np.median(times) < 0.2  # measured ~0.05 s


def test_bad_inputs_raise():
    s = SynthSettings(image_size=(64, 48))
    cam = build_cameras(s)[0]
    x = body_positions(0.0)[0]
    with pytest.raises(ValueError, match="positions_m"):
        draw_body(np.zeros((48, 64)), x[:5], cam, marker_radius_m=0.04)
    with pytest.raises(ValueError, match="image"):
        draw_body(np.zeros((10, 10)), x, cam, marker_radius_m=0.04)
    with pytest.raises(ValueError, match="marker_radius_m"):
        draw_body(np.zeros((48, 64)), x, cam, marker_radius_m=-1.0)
    with pytest.raises(TypeError, match="camera"):
        marker_exposure(x, "A", marker_radius_m=0.04)
    with pytest.raises(ValueError, match="markers"):
        marker_exposure(x, cam, marker_radius_m=0.04, markers=[30])
    with pytest.raises(ValueError, match="frame_index"):
        render_frame(x, cam, s, background=np.zeros((48, 64)), frame_index=-1, camera_index=0)
    with pytest.raises(ValueError, match="radius_px"):
        disk_coverage((0, 0), -1.0, (0, 0, 2, 2))
    assert isinstance(cam, Camera)


def test_inputs_are_not_mutated():
    s = SynthSettings(image_size=(64, 48), noise_sigma=0.0)
    cam = build_cameras(s)[0]
    bg = np.full((48, 64), 50.0)
    x = body_positions(0.0)[0]
    x0 = x.copy()
    draw_body(bg, x, cam, marker_radius_m=0.04)
    finish_image(bg, settings=s)
    assert np.all(bg == 50.0) and np.array_equal(x, x0)
