"""The cameras' agreement over a trial and the sigma it implies (``vision.multiview.residuals``): truth by construction.

Points seen by two or three cameras with known pixel noise: the epipolar
residuals must give back that noise as the factor on a claimed sigma, a
camera moved off its calibration must show as a constant offset (and only
then as a disagreement), and the cross-check must stop flagging right
samples once it allows for the offset it measured.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Status, look_at_camera, project
from vision.multiview import calibrate_sigma, camera_agreement, crosscheck, sigma_factors

CAMS = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(1200, 900), focal_px=2400.0)
        for n, p in (("A", (15, 0, 1.5)), ("B", (0, 15, 1.5)), ("C", (-11, -11, 2.5)))]


def _scene(T=300, K=3, noise_px=(0.5, 2.0, 1.0), seed=0):
    """(xy (C, T, K, 2), status) of points in a 1 m cube, landmark k with ``noise_px[k]`` px of noise per axis."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-0.5, 0.5, (T, K, 3)) + [0, 0, 1]
    xy = np.stack([project(X, c) for c in CAMS])
    xy += rng.normal(0, 1, xy.shape) * np.asarray(noise_px)[None, None, :, None]
    return xy, np.full(xy.shape[:3], int(Status.TRACKED), np.int8)


def test_the_factors_give_back_each_landmarks_noise():
    xy, st = _scene()
    claimed = np.full(st.shape, 0.2)
    f = sigma_factors(xy, st, claimed, CAMS)
    # 3 pairs x 300 residuals per landmark: the robust SD is within ~6 % of the truth; the noise is 0.5, 2, 1 px
    assert_allclose(f * 0.2, [0.5, 2.0, 1.0], rtol=0.12)
    sigma, f2 = calibrate_sigma(xy, st, claimed, CAMS)
    assert_allclose(f2, f) and np.all(claimed == 0.2)  # the input is not changed
    assert_allclose(sigma, claimed * f[None, None, :])
    # a claim too large is kept: residuals cannot prove a sigma too large (an error both cameras share)
    _, up_only = calibrate_sigma(xy, st, np.full(st.shape, 5.0), CAMS)
    assert_allclose(up_only, 1.0)


def test_clicks_keep_their_sigma_and_too_few_residuals_take_the_pooled_factor():
    xy, st = _scene(noise_px=(1.0, 1.0, 1.0))
    st[:, :, 2] = int(Status.LOST)
    st[:, :5, 2] = int(Status.TRACKED)  # 5 frames: fewer than min_pairs residuals
    st[:, 0, :] = int(Status.SEEDED)
    sigma, f = calibrate_sigma(xy, st, np.full(st.shape, 0.1), CAMS, min_pairs=20)
    assert np.all(sigma[:, 0] == 0.1)  # a click's sigma is the person's, not the tracker's
    pooled = sigma_factors(xy, st, np.full(st.shape, 0.1), CAMS, min_pairs=10**6)[0]
    assert_allclose(f[2], pooled)  # the landmark with five frames takes the factor of all of them
    assert_allclose(f[:2] * 0.1, 1.0, rtol=0.12)


def test_a_camera_off_its_calibration_shows_as_a_constant_offset():
    xy, st = _scene(noise_px=(0.3, 0.3, 0.3))
    good = camera_agreement(xy, st, np.full(st.shape, 0.3), CAMS)
    assert [(p.a, p.b) for p in good] == [(0, 1), (0, 2), (1, 2)] and not any(p.disagrees for p in good)
    shifted = xy.copy()
    shifted[1, ..., 1] += 8.0  # camera B's images 8 px lower than its calibration says (a tilt of 0.2 degrees)
    bad = {(p.a, p.b): p for p in camera_agreement(shifted, st, np.full(st.shape, 0.3), CAMS)}
    assert bad[(0, 1)].disagrees and bad[(1, 2)].disagrees and not bad[(0, 2)].disagrees
    assert 4.0 < abs(bad[(0, 1)].offset_px) < 8.5  # the part of 8 px across the epipolar lines
    assert bad[(0, 1)].spread_px < 1.0  # the noise, not the offset
    # tracks that scatter more than the offset (features: 2 px) are the tracks' error, not the calibration's,
    # even though the tracker's own sigma (0.05 px) is far smaller than both
    xy2, st2 = _scene(noise_px=(2.0, 2.0, 2.0))
    xy2[1, ..., 1] += 1.0
    noisy = {(p.a, p.b): p for p in camera_agreement(xy2, st2, np.full(st2.shape, 0.05), CAMS)}
    assert noisy[(0, 1)].spread_px > abs(noisy[(0, 1)].offset_px) and not noisy[(0, 1)].disagrees


def test_the_cross_check_allows_for_the_offset_it_measured():
    xy, st = _scene(noise_px=(0.3, 0.3, 0.3))
    xy = xy[:2]
    st = st[:2]
    xy[1, ..., 1] += 8.0
    sig = np.full(st.shape, 0.3)
    (p,) = camera_agreement(xy, st, sig, CAMS[:2])
    naive = crosscheck(xy, st, sig, CAMS[:2])
    allowed = crosscheck(xy, st, sig, CAMS[:2], offsets_px={(0, 1): p.offset_px})
    assert naive.mean() > 0.5 and allowed.mean() < 0.05  # right samples no longer flagged for the calibration
    xy[1, 100:110, 0] += 40.0  # a real identity error stays flagged
    assert crosscheck(xy, st, sig, CAMS[:2], offsets_px={(0, 1): p.offset_px})[:, 100:110, 0].all()


@pytest.mark.parametrize("change, match", [
    (lambda a: {**a, "xy_px": a["xy_px"][0]}, r"xy_px: expected shape \(C, T, K, 2\)"),
    (lambda a: {**a, "status": a["status"][:, :5]}, r"status: expected shape"),
    (lambda a: {**a, "cameras": a["cameras"][:2]}, r"cameras: expected 3 calib.Camera"),
])
def test_bad_input(change, match):
    xy, st = _scene(T=10)
    a = change({"xy_px": xy, "status": st, "sigma_px": np.full(st.shape, 0.3), "cameras": CAMS})
    with pytest.raises(ValueError, match=match):
        camera_agreement(a["xy_px"], a["status"], a["sigma_px"], a["cameras"])


def test_the_floor_gives_back_an_error_the_sigmas_leave_out_and_none_where_they_are_honest():
    from vision.multiview import sigma_floor

    rng = np.random.default_rng(4)
    T, K = 600, 2
    X = rng.uniform(-0.5, 0.5, (T, K, 3)) + [0, 0, 1]
    claimed = rng.uniform(0.01, 0.2, (3, T, K))  # what the tracker says, sample by sample
    clean = np.stack([project(X, c) for c in CAMS])
    st = np.full((3, T, K), int(Status.TRACKED), np.int8)
    honest = clean + rng.normal(0, 1, clean.shape) * claimed[..., None]
    # the sigmas explain the residuals: a floor of a few thousandths at most (measured 0.009), against 0.08 below
    assert sigma_floor(honest, st, claimed, CAMS) < 0.02
    noisy = clean + rng.normal(0, 1, clean.shape) * np.hypot(claimed, 0.08)[..., None]
    # 0.08 px on every sample: the lowest quarter (about 900 residuals) gives it back within ~10 %
    assert_allclose(sigma_floor(noisy, st, claimed, CAMS), 0.08, rtol=0.15)
    st[:, 0] = int(Status.SEEDED)
    sigma, _ = calibrate_sigma(noisy, st, claimed, CAMS)
    assert np.all(sigma[:, 0] == claimed[:, 0])  # a click's sigma is the person's
    z = np.abs(noisy - clean)[:, 1:] / sigma[:, 1:, :, None]
    z0 = np.abs(noisy - clean)[:, 1:] / claimed[:, 1:, :, None]
    # calibrated: about 95 % of the per-axis errors within 2 sigma (measured 0.967); before, 0.81
    assert 0.92 <= np.mean(z <= 2) <= 0.98 and np.mean(z0 <= 2) < 0.85
    assert sigma_floor(noisy[:, :5], st[:, :5], claimed[:, :5], CAMS) == 0.0  # too few residuals: none
