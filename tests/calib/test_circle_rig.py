"""Several cameras on one throwing circle: the two-fold ambiguity resolved by common points, no vertical hint."""

import math

import numpy as np
import pytest

from calib import (
    CalibrationError,
    circle_pose,
    circle_rig,
    ground_tilt_deg,
    look_at_camera,
    project,
)

R_M = 1.0675


def _cameras(rolls_deg, distance_m=20.0, height_m=1.5):
    cams = []
    for k, roll in enumerate(rolls_deg):
        a = math.radians(-90 + 120 * k)
        cams.append(look_at_camera(chr(65 + k), position_m=(distance_m * math.cos(a), distance_m * math.sin(a), height_m),
                                   target_m=(0, 0, 1.0), image_size=(1024, 768), focal_px=5120.0,
                                   dist=(-2.0, 0.0, 0.0, 0.0, 0.0), roll_deg=roll))
    return cams


def _poles():
    """18 points on 6 poles 1.5 m from the centre (as the synthetic calibration frame), 0.25-1.85 m high."""
    az = np.radians(np.arange(30, 360, 60))
    return np.array([[1.5 * math.cos(a), 1.5 * math.sin(a), 0.25 + 0.7 * j + 0.1 * (i % 3)]
                     for i, a in enumerate(az) for j in range(3)])


def _data(cams, seed, n_rim=20, sigma=0.5):
    rng = np.random.default_rng(seed)
    rims = []
    for cam in cams:
        t = rng.uniform(0, 2 * np.pi) + np.arange(n_rim) * 2 * np.pi / n_rim
        rims.append(project(np.c_[R_M * np.cos(t), R_M * np.sin(t), 0 * t], cam) + rng.normal(0, sigma, (n_rim, 2)))
    X = _poles()
    common = np.stack([project(X, c) for c in cams]) + rng.normal(0, sigma, (len(cams), len(X), 2))
    return rims, [c.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0)) for c in cams], common


def _relative_geometry(cams):
    """Distances between camera centres and the centres' heights: invariant to the azimuth of the frame."""
    c = np.array([cam.center_m for cam in cams])
    return np.linalg.norm(c[:, None] - c[None], axis=-1), c[:, 2]


@pytest.mark.parametrize("rolls, hint_wrong", [((180.0, 180.0), [True, True]), ((0.0, 90.0, 180.0), None)])
def test_common_points_resolve_the_ambiguity(rolls, hint_wrong):
    truth = _cameras(rolls)
    rims, intr, common = _data(truth, seed=1)
    if hint_wrong is not None:
        # upside-down cameras: the image's up is the ground's down, so the vertical hint picks the mirror plane
        for r, cam, t in zip(rims, intr, truth):
            assert ground_tilt_deg(circle_pose(r, cam).camera, t) > 5.0
    rig = circle_rig(rims, intr, common)
    for est, t in zip(rig.cameras, truth):
        # the right branch: 20 clicks at 0.5 px leave ~0.05 deg of tilt (benchmark); 0.3 deg is 6 sigma
        assert ground_tilt_deg(est, t) < 0.3
    if hint_wrong is not None:
        assert rig.hint_agrees.tolist() == [not w for w in hint_wrong]
    d_est, h_est = _relative_geometry(rig.cameras)
    d_true, h_true = _relative_geometry(truth)
    # the circle's scale error (~0.2 % of 20 m with 20 clicks, benchmark) bounds the geometry: 1 % is loose
    np.testing.assert_allclose(d_est, d_true, rtol=0.01, atol=1e-9)
    np.testing.assert_allclose(h_est, h_true, atol=0.05)  # 1.5 m high, 0.2 % of 20 m = 0.04 m
    assert np.all(rig.rms_px[1:] < 1.0)  # the common points reproject at the click noise (0.5 px per axis)
    assert rig.margin > 3.0  # the wrong branches leave many pixels


def test_azimuths_match_the_cameras():
    truth = _cameras((0.0, 0.0, 0.0))
    rims, intr, common = _data(truth, seed=2)
    rig = circle_rig(rims, intr, common)
    # the cameras stand 120 deg apart; each frame's x follows its own optical axis, so the azimuths are +-120.
    # Weakly observed at 20 m (1 deg moves the poles ~0.3 px relative to the centre): measured 0.06 and
    # 1.0 deg off with 18 points at 0.5 px; 2 deg is about 3 sigma
    np.testing.assert_allclose(np.sort(np.abs(rig.azimuth_deg[1:])), [120.0, 120.0], atol=2.0)
    rims, intr, common = _data(truth, seed=2, sigma=0.0)
    # noise-free: exact
    np.testing.assert_allclose(circle_rig(rims, intr, common).azimuth_deg, [0.0, 120.0, -120.0], atol=1e-6)


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda r, i, c: (r[:1], i[:1], c[:1]), "at least 2 cameras"),
        (lambda r, i, c: (r, i[:2], c[:2]), "expected one per camera"),
        (lambda r, i, c: (r, i, c[:, :, :1]), r"common_px: expected shape \(3, N, 2\)"),
        (lambda r, i, c: (r, i, np.where(np.arange(18)[None, :, None] < 3, c, np.nan)),
         "camera 'B': 3 points in common with camera 'A', need 4"),
    ],
)
def test_bad_input(mutate, match):
    rims, intr, common = _data(_cameras((0.0, 0.0, 0.0)), seed=3)
    with pytest.raises(CalibrationError, match=match):
        circle_rig(*mutate(rims, intr, common))
