"""Camera poses refined on matched tracks with the gauge held; epipolar residuals (truth by construction)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from calib import (
    CalibrationError,
    epipolar_residuals,
    hold_gauge,
    look_at_camera,
    project,
    refine_rig_poses,
    transform_rig,
)

SIGMA_PX = 0.3  # a tracked marker's centre


def _rig():
    """Four cameras ~3-4 m round a 2 m volume (the Pose2Sim demo's scale), 1088x1920 px portrait frames."""
    spec = [("A", (3.0, 0.5, 1.5)), ("B", (0.3, 3.2, 1.4)), ("C", (-3.1, -0.4, 1.6)), ("D", (-0.2, -3.3, 1.3))]
    return [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(1088, 1920), focal_px=1680,
                           dist=(-0.01, 0.0, 0, 0, 0)) for n, p in spec]


def _tracks(cams, seed=0, n=400):
    rng = np.random.default_rng(seed)
    X = rng.uniform([-0.6, -0.6, 0.1], [0.6, 0.6, 1.9], (n, 3))
    return np.stack([project(X, c) + rng.normal(0, SIGMA_PX, (n, 2)) for c in cams])


def _nudged(cams):
    """The issue's published-camera case: rotations 0.1-0.4 deg and centres 4-11 mm off."""
    out = [cams[0]]
    for cam, (ax, deg, dc) in zip(cams[1:], [((1, 0, 0), 0.3, (0.004, 0, 0.006)), ((0, 1, 1), 0.4, (0, 0.011, 0)),
                                             ((1, 1, 0), 0.1, (-0.005, 0.004, 0))]):
        R = Rotation.from_rotvec(np.radians(deg) * np.asarray(ax, float) / np.linalg.norm(ax)).as_matrix() @ cam.R
        centre = cam.center_m + dc
        out.append(cam.replace(rvec=tuple(Rotation.from_matrix(R).as_rotvec()), tvec_m=tuple(-R @ centre)))
    return out


def test_the_disagreement_is_found_and_removed():
    cams = _rig()
    tracks = _tracks(cams)
    fit = refine_rig_poses(_nudged(cams), tracks)
    assert fit.success and fit.n_points == 400
    before = max(abs(r.median_px) for r in fit.before)
    after = max(r.median_abs_px for r in fit.after)
    # constant epipolar offsets of several px before (the issue saw 8-21 px); after, the noise: the median
    # |residual| of a symmetric distance of 0.3 px noise per axis is ~0.3 px (the bound: 0.6 px)
    assert before > 3.0 and after < 0.6
    assert_allclose(fit.rms_after_px, SIGMA_PX, rtol=0.25)  # reprojection of 4 views less 3 point coordinates
    # the gauge: the truth's mean centre, spread and orientation are the calibration's, so the refined cameras
    # are the truth moved by the (small) similarity between nudged and true rigs; the poses come back to
    # within 1.5 mm and 0.03 deg of the truth so moved
    truth_in_gauge = hold_gauge(cams, _nudged(cams))
    for e, t in zip(fit.cameras, truth_in_gauge):
        assert np.linalg.norm(e.center_m - t.center_m) < 1.5e-3
        assert np.degrees((Rotation.from_matrix(e.R) * Rotation.from_matrix(t.R).inv()).magnitude()) < 0.03
    assert fit.rotation_change_deg.max() > 0.05 and fit.centre_change_m.max() > 2e-3  # it did move them


def test_a_right_rig_is_left_alone():
    cams = _rig()
    fit = refine_rig_poses(cams, _tracks(cams, seed=1))
    # already right: the changes are the noise's (sub-millimetre, hundredths of a degree)
    assert fit.rotation_change_deg.max() < 0.03 and fit.centre_change_m.max() < 1.5e-3
    assert max(r.median_abs_px for r in fit.before) < 0.6


def test_hold_gauge_undoes_a_similarity_and_projects_alike():
    cams = _rig()
    R = Rotation.from_rotvec([0.2, -0.1, 0.3]).as_matrix()
    moved = transform_rig(cams, rotation=R, translation_m=[0.5, -1.0, 2.0], scale=1.3)
    back = hold_gauge(moved, cams)
    assert_allclose([c.center_m for c in back], [c.center_m for c in cams], atol=1e-9)
    assert_allclose([c.R for c in back], [c.R for c in cams], atol=1e-9)
    with pytest.raises(ValueError, match="expected two equal-length rigs of 2 or more cameras, got 4 and 3"):
        hold_gauge(cams, cams[:3])
    with pytest.raises(ValueError, match="the camera centres coincide"):
        hold_gauge([cams[0], cams[0]], cams[:2])


def test_epipolar_residuals_measure_a_pose_error():
    cams = _rig()
    X = np.random.default_rng(2).uniform(-0.5, 0.5, (50, 3)) + [0, 0, 1]
    exact = np.stack([project(X, c) for c in cams])
    res = epipolar_residuals(cams, exact)
    assert [r.cameras for r in res] == [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    assert max(r.median_abs_px for r in res) < 1e-6  # exact projections: on the lines
    turned = list(cams)
    tilt = Rotation.from_rotvec([np.radians(0.3), 0, 0]).as_matrix() @ cams[1].R  # 0.3 deg about its image x
    turned[1] = cams[1].replace(rvec=tuple(Rotation.from_matrix(tilt).as_rotvec()))
    res = {r.cameras: r for r in epipolar_residuals(turned, exact)}
    # pairs with camera 1 are off by pixels (0.3 deg x 1680 px ~ 9 px of image shift, part of it across the
    # epipolar lines), the others exact
    assert min(res[p].median_abs_px for p in ((0, 1), (1, 2), (1, 3))) > 0.2  # measured 0.29 px at least
    assert max(res[p].median_abs_px for p in ((0, 2), (0, 3), (2, 3))) < 1e-6
    missing = exact.copy()
    missing[1, :20] = np.nan
    assert {r.cameras: r.n for r in epipolar_residuals(cams, missing)}[(0, 1)] == 30
    with pytest.raises(ValueError, match=r"tracks_px: expected shape \(4, ..., 2\)"):
        epipolar_residuals(cams, exact[:3])


@pytest.mark.parametrize("make, match", [
    (lambda c, t: (c[:1], t[:1]), "cameras: expected two or more cameras, got 1"),
    (lambda c, t: (c, t[:3]), "tracks_px"),
    (lambda c, t: (c, np.where(np.arange(400)[None, :, None] < 385, np.nan, t)), "camera 'A': 15 samples seen by another camera too, expected at least 20"),
])
def test_bad_input(make, match):
    cams = _rig()
    c, t = make(cams, _tracks(cams))
    with pytest.raises((CalibrationError, ValueError), match=match):
        refine_rig_poses(c, t)
