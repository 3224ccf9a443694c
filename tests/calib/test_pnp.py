"""Planar PnP (IPPE) and a RANSAC that cannot lose to the plain fit: flat boards posed through a known camera."""

import warnings

import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from calib import (
    CalibrationError,
    PLANAR_RATIO,
    calibrate_pnp,
    look_at_camera,
    parse_board_spec,
    project,
)

CAM = look_at_camera("A", position_m=(0, -1, 0), target_m=(0, 0, 0), image_size=(1280, 720), focal_px=1000,
                     dist=(-0.2, 0.05, 0, 0, 0))
LENS = CAM.replace(rvec=(0.0, 0.0, 0.0), tvec_m=(0.0, 0.0, 0.0))
BOARD = parse_board_spec("checkerboard:9x6:0.03")
SIGMA_PX = 0.3


def _board_views(n=21, seed=0):
    """A flat board 0.4-1.0 m away, tilted up to 60 deg, as a hand holds one for a lens calibration."""
    rng = np.random.default_rng(seed)
    obj = BOARD.object_points_m - BOARD.object_points_m.mean(axis=0)
    out = []
    for _ in range(n):
        R = Rotation.from_euler("xyz", rng.uniform([-60, -60, -180], [60, 60, 180]), degrees=True)
        t = np.r_[rng.uniform(-0.1, 0.1, 2), rng.uniform(0.4, 1.0)]
        px = project(R.apply(obj) + t, LENS) + rng.normal(0, SIGMA_PX, (len(obj), 2))  # t, R: board -> camera
        out.append((obj, px, R, t))
    return out


@pytest.mark.parametrize("ransac", [True, False])
def test_a_flat_board_is_posed_in_every_view(ransac):
    """The issue's case: 17 of 21 flat-board frames raised, and without RANSAC a 41 px pose came back."""
    for obj, px, R, t in _board_views():
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a plain fit within the threshold must not warn
            fit = calibrate_pnp(obj, px, LENS, ransac=ransac)
        assert fit.inliers.all()
        # the residuals are the noise: 0.3 px per axis, RMS 0.42 px over 54 corners less 6 pose parameters
        assert np.sqrt(np.mean(np.sum(fit.residuals_px**2, axis=1))) < 0.55
        # the pose against truth: a board ~1 m away posed from 54 corners at 0.3 px (measured: under 1 mm,
        # 0.1 deg)
        assert_allclose(fit.camera.t, t, atol=5e-3)
        assert np.degrees((Rotation.from_matrix(fit.camera.R) * R.inv()).magnitude()) < 0.5


def test_no_worse_than_opencv_ippe():
    for obj, px, R, t in _board_views(seed=1):
        fit = calibrate_pnp(obj, px, LENS)
        ok, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, px, LENS.K, np.asarray(LENS.dist), flags=cv2.SOLVEPNP_IPPE)
        ippe = min(float(np.sqrt(np.mean(np.sum((project(obj, LENS.replace(rvec=tuple(r.ravel()), tvec_m=tuple(
            tt.ravel()))) - px) ** 2, axis=1)))) for r, tt in zip(rvecs, tvecs))  # the better of OpenCV's two
        rms = float(np.sqrt(np.mean(np.sum(fit.residuals_px**2, axis=1))))
        assert rms <= ippe + 1e-6  # polished by Levenberg-Marquardt from IPPE: never worse


def test_misclicked_board_corners_are_left_out():
    obj, px, R, t = _board_views(1, seed=2)[0]
    bad = px.copy()
    bad[[3, 20, 41]] += [[25, -10], [-12, 30], [40, 40]]
    fit = calibrate_pnp(obj, bad, LENS, threshold_px=2.0)
    assert np.flatnonzero(~fit.inliers).tolist() == [3, 20, 41]
    assert_allclose(fit.camera.t, t, atol=5e-3)  # as without the misclicks
    with pytest.warns(UserWarning, match="leaves an RMS of .* px, more than 2.0 px"):
        calibrate_pnp(obj, bad, LENS, ransac=False, threshold_px=2.0)  # every point used: it says so


def test_planar_is_decided_by_the_spread():
    obj = BOARD.object_points_m.copy()
    cam = look_at_camera("A", position_m=(0.3, -0.2, -0.8), target_m=(0.12, 0.08, 0), image_size=(1280, 720),
                         focal_px=1000)
    lens = cam.replace(rvec=(0.0, 0.0, 0.0), tvec_m=(0.0, 0.0, 0.0))
    for dz in (0.0, 0.5 * PLANAR_RATIO * 0.2, 0.05):  # flat, flat within the ratio, a 3-D field
        X = obj + np.c_[np.zeros((len(obj), 2)), dz * (np.arange(len(obj)) % 2)]
        fit = calibrate_pnp(X, project(X, cam), lens)
        # exact projections: the pose to round-off, whichever solver
        assert_allclose(fit.camera.center_m, cam.center_m, atol=1e-6)


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(intrinsics="A"), TypeError, "intrinsics: expected a calib.Camera, got str"),
    (dict(min_points=3), CalibrationError, "min_points: expected an integer >= 4, got 3"),
    (dict(min_points=True), CalibrationError, "min_points: expected an integer >= 4"),
    (dict(threshold_px=0.0), CalibrationError, "threshold_px: expected a positive threshold"),
    (dict(points_m=np.zeros((4, 3)), points_px=np.zeros((4, 2))), CalibrationError, "6"),
    (dict(points_px=np.zeros((54, 3))), CalibrationError, "points_px"),
])
def test_bad_input(kwargs, error, match):
    obj, px, _, _ = _board_views(1)[0]
    args = dict(points_m=obj, points_px=px, intrinsics=LENS) | kwargs
    with pytest.raises(error, match=match):
        calibrate_pnp(args.pop("points_m"), args.pop("points_px"), args.pop("intrinsics"), **args)


def test_no_pose_is_an_error_not_a_bad_pose():
    obj, px, _, _ = _board_views(1)[0]
    noise = np.random.default_rng(0).uniform(0, 700, px.shape)  # nothing of a board in these clicks
    with pytest.raises(CalibrationError, match="camera 'A': PnP found no pose"):
        calibrate_pnp(obj, noise, LENS)
