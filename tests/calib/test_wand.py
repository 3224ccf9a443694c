"""A rig from a wand: truth by construction (known cameras, a wand of known length, its ends projected)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import CalibrationError, LensModel, calibrate_wand, look_at_camera, project, transform_rig
from vision.synth import wand_motion

from .conftest import relative_errors

WAND_M = 0.5
#: Centroid noise of a tracked marker, px per axis.
SIGMA_PX = 0.1


def _rig(n: int):
    """2-4 cameras round a 2 x 2 x 1.2 m volume, 4-5 m away, with distortion."""
    spec = [("A", (4.0, -2.0, 1.6), -0.1), ("B", (-3.5, -3.0, 1.4), -0.05), ("C", (0.5, 4.5, 2.2), -0.15),
            ("D", (-4.0, 2.5, 0.6), 0.0)][:n]
    return [look_at_camera(name, position_m=p, target_m=(0, 0, 1.0), image_size=(800, 600), focal_px=700,
                           dist=(k1, 0.0, 0, 0, 0)) for name, p, k1 in spec]


def _observe(cams, ends, *, sigma=SIGMA_PX, seed=0):
    """(C, T, 2, 2) px: each end projected with centroid noise, NaN off the image."""
    rng = np.random.default_rng(seed)
    out = np.full((len(cams), len(ends), 2, 2), np.nan)
    for c, cam in enumerate(cams):
        px = project(ends.reshape(-1, 3), cam).reshape(len(ends), 2, 2) + rng.normal(0, sigma, (len(ends), 2, 2))
        w, h = cam.image_size
        inside = np.all((px >= 0) & (px <= [w - 1, h - 1]), axis=-1)
        out[c][inside] = px[inside]
    return out


@pytest.fixture(scope="module")
def wand_rig():
    cams = _rig(3)
    ends = wand_motion(300, centre_m=(0, 0, 1.0), extent_m=(1.0, 1.0, 0.6), length_m=WAND_M, seed=1)
    obs = _observe(cams, ends)
    lenses = [c.replace(rvec=(0.3, 0.1, 0.2), tvec_m=(1.0, 2.0, 3.0)) for c in cams]  # poses ignored
    return cams, ends, obs, calibrate_wand(obs, lenses, wand_m=WAND_M)


def test_three_cameras_against_truth(wand_rig):
    cams, ends, obs, rig = wand_rig
    assert rig.success
    centre, rot = relative_errors(rig.cameras, cams)
    # the acceptance: centres within 0.1 % of their distance, rotations within 0.05 deg (300 wand frames
    # at 0.1 px: measured a few hundredths of that)
    assert centre.max() < 1e-3 and rot.max() < 0.05
    # the world frame is camera 0's: camera 0 stays at the origin, unrotated
    assert_allclose(rig.cameras[0].center_m, 0, atol=1e-12)
    assert_allclose(rig.cameras[0].R, np.eye(3), atol=1e-12)
    # scale: the rig's camera distances against truth within 0.1 % (acceptance)
    d_est = np.linalg.norm(rig.cameras[1].center_m - rig.cameras[2].center_m)
    d_true = np.linalg.norm(cams[1].center_m - cams[2].center_m)
    assert abs(d_est / d_true - 1) < 1e-3


def test_points_and_wand_spread(wand_rig):
    cams, ends, obs, rig = wand_rig
    truth = transform_rig(cams, rotation=cams[0].R, translation_m=cams[0].t)  # truth in camera 0's frame
    assert_allclose([c.center_m for c in truth], [c.center_m for c in rig.cameras], atol=5e-3)
    # the ends in camera 0's frame against truth: 0.1 px at 4-5 m is ~0.6 mm, triangulated from 2-3 cameras
    X_true = ends @ cams[0].R.T + cams[0].t
    seen = np.isfinite(rig.points_m[..., 0])
    assert seen.mean() > 0.9
    err = np.linalg.norm(rig.points_m[seen] - X_true[seen], axis=-1)
    assert np.median(err) < 1e-3
    # the wand's length spread is the check: ~0.1 % from the noise alone; the median is the wand by construction
    assert_allclose(np.nanmedian(rig.lengths_m), WAND_M, rtol=1e-9)
    assert 0.01 < rig.length_spread_percent < 0.3
    # the residuals are the centroid noise less what the free points absorb: a point seen by 3 cameras has 6
    # residuals and 3 coordinates, RMS sigma sqrt(2) sqrt(1/2) = sigma (seen by 2: 0.7 sigma)
    assert_allclose(rig.rms_px, SIGMA_PX, rtol=0.15)


def test_the_spread_finds_a_wrong_lens(wand_rig):
    """A focal length 10 % long in one camera (a wrong sensor size) bends the volume: the spread shows it."""
    cams, ends, obs, rig = wand_rig
    wrong = [cams[0], cams[1].replace(fx_px=cams[1].fx_px * 1.1, fy_px=cams[1].fy_px * 1.1), cams[2]]
    bad = calibrate_wand(obs, wrong, wand_m=WAND_M)
    assert bad.length_spread_percent > 3 * rig.length_spread_percent  # measured 0.59 % against 0.15 %
    # let the adjustment free that lens's focal length: the spread comes back to the noise
    lenses = [LensModel(), LensModel(focal=True), LensModel()]
    fixed = calibrate_wand(obs, wrong, wand_m=WAND_M, lenses=lenses)
    assert fixed.length_spread_percent < 1.5 * rig.length_spread_percent
    assert_allclose(fixed.cameras[1].fx_px, cams[1].fx_px, rtol=3e-3)  # 10 % off at the start


def test_outliers_are_dropped():
    cams = _rig(3)  # with two cameras a jump along the epipolar line is absorbed by the point: it needs a third
    ends = wand_motion(200, centre_m=(0, 0, 1.0), extent_m=(1.0, 1.0, 0.6), length_m=WAND_M, seed=2)
    obs = _observe(cams, ends, seed=3)
    rng = np.random.default_rng(0)
    hit = rng.choice(200, 8, replace=False)
    obs[1, hit, 0] += rng.uniform(15, 30, (8, 2))  # a tracker that jumped to a reflection in eight frames
    rig = calibrate_wand(obs, cams, wand_m=WAND_M)
    assert rig.rejected[1, hit, 0].all() and rig.rejected.sum() <= 10
    centre, rot = relative_errors(rig.cameras, cams)
    assert centre.max() < 1e-3 and rot.max() < 0.05  # the acceptance bounds, the jumps left out


OBS = np.zeros((2, 20, 2, 2))


@pytest.mark.parametrize("make, error, match", [
    (lambda c: (np.zeros((2, 20, 2)), c, {}), CalibrationError, r"points_px: expected shape \(2, T, 2, 2\)"),
    (lambda c: (OBS[:1], c[:1], {}), CalibrationError, "needs two or more cameras, got 1"),
    (lambda c: (OBS, c, {"wand_m": 0.0}), CalibrationError, "wand_m: expected the wand's length"),
    (lambda c: (OBS, c, {"wand_m": float("nan")}), CalibrationError, "wand_m: expected"),
    (lambda c: (OBS, c, {"lenses": [LensModel()]}), TypeError, "lenses: expected 2 calib.LensModel"),
    (lambda c: (np.where(np.arange(20)[None, :, None, None] < 5, OBS, np.nan), c, {}), CalibrationError,
     "camera 'A': sees both wand ends together with another camera in 5 frames, expected at least 10"),
    (lambda c: (OBS, ["A", "B"], {}), TypeError, "intrinsics"),
])
def test_bad_input(make, error, match):
    obs, cams, kw = make(_rig(2))
    with pytest.raises(error, match=match):
        calibrate_wand(obs, cams, **({"wand_m": WAND_M} | kw))
