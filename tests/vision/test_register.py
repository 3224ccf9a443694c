"""vision.register: frames registered to the reference geometry; truth by construction (a texture moved by known similarities)."""

import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose

from vision import (
    RegistrationSettings,
    identity_registration,
    register_frames,
    register_points,
    resample_image,
    similarity_matrix,
    unregister_points,
)

W, H = 192, 144


def _texture(seed=0):
    """A still background: smoothed noise with some structure at several scales, grey in [0.2, 0.8]."""
    rng = np.random.default_rng(seed)
    img = np.zeros((H, W), np.float32)
    for sigma, amp in ((8.0, 1.0), (3.0, 0.5), (1.5, 0.25)):
        img += amp * cv2.GaussianBlur(rng.standard_normal((H, W)).astype(np.float32), (0, 0), sigma)
    img = (img - img.min()) / np.ptp(img)
    return 0.2 + 0.6 * img


def _frames(params, *, noise=0.004, seed=1, blob=None):
    """Each frame: the texture moved by ``params[k]`` (reference pixel q -> frame pixel p), noise added."""
    tex = _texture()
    reg = identity_registration(len(params), image_size=(W, H))
    center = reg.center_px
    rng = np.random.default_rng(seed)
    out = []
    for k, p in enumerate(params):
        m = similarity_matrix(p[2:], np.arctan2(p[1], p[0]), np.hypot(p[0], p[1]), center_px=center)
        inv = np.linalg.inv(m[:, :2])
        img = resample_image(tex, np.hstack([inv, -(inv @ m[:, 2])[:, None]]))  # frame pixel p -> q
        if blob is not None:  # something that moves through the scene: a bright disc
            cv2.circle(img, (int(blob[k][0]), int(blob[k][1])), 18, 1.0, -1)
        out.append(np.clip(img + noise * rng.standard_normal(img.shape).astype(np.float32), 0, 1))
    return out, tex


def _jitter(T, shift_px, rot_deg, seed=2):
    rng = np.random.default_rng(seed)
    rot = np.radians(rot_deg) * rng.standard_normal(T)
    return np.stack([np.cos(rot), np.sin(rot), shift_px * rng.standard_normal(T), shift_px * rng.standard_normal(T)],
                    axis=1)


def _relative(params):
    """Each frame's transform relative to the average of all (the reference geometry with reference_frame = -1)."""
    z = params[:, 0] + 1j * params[:, 1]
    t = params[:, 2] + 1j * params[:, 3]
    zr, tr = z.mean(), t.mean()
    zn = z / zr
    tn = t - zn * tr
    return np.stack([zn.real, zn.imag, tn.real, tn.imag], axis=1)


def test_a_similarity_and_its_inverse_round_trip_points():
    T = 4
    reg = identity_registration(T, image_size=(W, H))
    params = _jitter(T, 2.0, 0.5)
    reg = type(reg)(**{**reg.__dict__, "params": params})
    q = np.random.default_rng(0).uniform(0, 150, (T, 5, 2))
    p = unregister_points(q, reg)
    back, _ = register_points(p, reg)
    assert_allclose(back, q, rtol=0, atol=1e-9)  # exact maps: only rounding
    assert not np.allclose(p, q, atol=0.1)  # the frames did move


def test_the_covariance_carries_the_points_and_the_transforms():
    T = 1
    reg = identity_registration(T, image_size=(W, H))
    cov = np.zeros((1, 4, 4))
    cov[0, 2, 2] = cov[0, 3, 3] = 0.04  # shift sigma 0.2 px per axis
    cov[0, 1, 1] = 1e-6  # rotation sigma 1e-3 rad
    reg = type(reg)(**{**reg.__dict__, "cov": cov})
    c = reg.center_px
    pts = np.array([[c, c + [100.0, 0.0]]])  # at the centre, and 100 px right of it
    _, C = register_points(pts, reg, sigma_px=np.full((1, 2), 0.1))
    # at the centre: own 0.1^2 + shift 0.2^2 per axis; 100 px out the rotation adds (100 * 1e-3)^2 along y
    assert_allclose(C[0, 0], np.diag([0.05, 0.05]), rtol=1e-12, atol=1e-15)
    assert_allclose(C[0, 1], np.diag([0.05, 0.05 + 0.01]), rtol=1e-12, atol=1e-15)


def test_jittered_frames_are_registered_sub_pixel_with_an_honest_uncertainty():
    T = 12
    true = _jitter(T, 1.5, 0.3)
    frames, _ = _frames(true)
    reg = register_frames(frames)
    assert reg.moving
    rel = _relative(true)
    err = reg.params - rel
    # noise 1 grey level in 255 on a smooth texture: the dense fit is good to about 0.01 px; 0.03 px is a
    # tenth of the scale and fails for any bias of the cubic-spline warp or the composition
    assert_allclose(reg.params[:, 2:], rel[:, 2:], rtol=0, atol=0.03)
    assert_allclose(reg.rotation_deg, np.degrees(np.arctan2(rel[:, 1], rel[:, 0])), rtol=0, atol=0.01)
    z = err[:, 2:] / reg.shift_sigma_px
    # the shift's sigma: the RMS of the normalised errors over 24 values is 1 +- 0.15 when it is right; the
    # average pose's own error (common to all frames) and the sandwich's small-sample bias are allowed a factor 3
    assert 1 / 3 < np.sqrt(np.mean(z**2)) < 3
    s = reg.summary()
    assert len(s["per_frame"]["shift_x_px"]) == T and s["moving"] is True and s["reference"] == "mean"


def test_still_frames_are_not_moving():
    frames, _ = _frames(np.tile([1.0, 0.0, 0.0, 0.0], (10, 1)))
    reg = register_frames(frames)
    assert not reg.moving  # noise alone: no frame's chi2 above the Bonferroni limit
    assert np.nanmax(reg.chi2) < reg.frame_limit
    assert_allclose(reg.shift_px, 0.0, rtol=0, atol=0.01)  # and the estimates are near zero anyway


def test_a_reference_image_sets_the_reference_geometry():
    T = 10
    true = _jitter(T, 1.5, 0.3, seed=4)
    frames, tex = _frames(true)
    reg = register_frames(frames, reference_image=tex)
    assert reg.reference_frame == -2 and reg.summary()["reference"] == "image"
    # the texture itself is the identity: the transforms are the true ones, not relative to their average
    assert_allclose(reg.params[:, 2:], true[:, 2:], rtol=0, atol=0.03)  # as above


def test_a_reference_frame_is_the_identity():
    T = 8
    true = _jitter(T, 1.0, 0.2, seed=5)
    frames, _ = _frames(true)
    reg = register_frames(frames, settings=RegistrationSettings(reference_frame=3))
    assert_allclose(reg.params[3], [1, 0, 0, 0], rtol=0, atol=0)
    # frame k relative to frame 3: t_k - z_k t_3 / z_3 for the shift (here to first order t_k - t_3)
    z = true[:, 0] + 1j * true[:, 1]
    t = true[:, 2] + 1j * true[:, 3]
    tn = t - (z / z[3]) * t[3]
    assert_allclose(reg.params[:, 2], tn.real, rtol=0, atol=0.03)  # as above
    assert_allclose(reg.params[:, 3], tn.imag, rtol=0, atol=0.03)


def test_what_moves_is_masked_out_by_the_landmarks():
    T = 10
    true = _jitter(T, 1.0, 0.2, seed=6)
    path = np.stack([np.linspace(40, 150, T), np.full(T, 70.0)], axis=1)
    frames, _ = _frames(true, blob=path)
    landmarks = np.stack([path + [-15, -15], path + [15, -15], path + [0, 15]], axis=1)  # (T, 3, 2) around the disc
    reg = register_frames(frames, moving_px=landmarks)
    rel = _relative(true)
    assert_allclose(reg.params[:, 2:], rel[:, 2:], rtol=0, atol=0.03)  # as above: the disc does not pull the fit


def test_inputs_are_not_changed():
    frames, _ = _frames(_jitter(4, 1.0, 0.1))
    before = [f.copy() for f in frames]
    lm = np.full((4, 2, 2), 50.0)
    register_frames(frames, moving_px=lm)
    for a, b in zip(frames, before):
        assert_allclose(a, b, rtol=0, atol=0)
    assert_allclose(lm, 50.0, rtol=0, atol=0)


@pytest.mark.parametrize("kwargs, match", [
    ({"window_px": 20}, "window_px: expected an odd number of pixels, got 20"),
    ({"window_px": 3}, "window_px: expected a whole number >= 5"),
    ({"significance_sigma": 0.0}, "significance_sigma: expected a finite number > 0"),
    ({"reference_frame": -3}, "reference_frame: expected a whole number >= -1"),
    ({"enabled": "yes"}, "enabled: expected true or false"),
    ({"calibration_image": 1}, "calibration_image: expected true or false"),
    ({"max_fb_px": float("nan")}, "max_fb_px: expected a finite number"),
    ({"max_pixels": 10}, "max_pixels: expected a whole number >= 1000"),
])
def test_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RegistrationSettings(**kwargs)


@pytest.mark.parametrize("call, match", [
    (lambda f: register_frames(f[:1]), "frames: expected at least 2 frames to register, got 1"),
    (lambda f: register_frames(f, moving_px=np.zeros((3, 2, 2))), r"moving_px: expected shape \(4, K, 2\)"),
    (lambda f: register_frames(f, reference_image=np.zeros((10, 10))), "reference_image: expected 192x144 px"),
    (lambda f: register_frames(f, settings=RegistrationSettings(reference_frame=7)),
     "reference_frame: expected -1 or a frame 0..3, got 7"),
    (lambda f: register_frames([f[0], f[1][:100]]), "frames: frame 1 is 192x100 px, expected 192x144 px"),
    (lambda f: register_frames([np.full((H, W), 0.5, np.float32)] * 3), "frames: frame 0 has 0 corners"),
    (lambda f: register_points(np.zeros((3, 2)), identity_registration(4, image_size=(W, H))),
     r"points_px: expected shape \(4, ..., 2\)"),
    (lambda f: register_points(np.zeros((4, 2)), identity_registration(4, image_size=(W, H)), sigma_px=np.ones(3)),
     "sigma_px"),
    (lambda f: similarity_matrix([0.0, 0.0], 0.0, -1.0, center_px=[0, 0]), "scale: expected positive"),
    (lambda f: identity_registration(0, image_size=(W, H)), "n_frames: expected a whole number >= 1"),
])
def test_bad_input(call, match):
    frames, _ = _frames(_jitter(4, 1.0, 0.1))
    with pytest.raises(ValueError, match=match):
        call(frames)


def test_bad_types():
    with pytest.raises(TypeError, match="registration: expected a vision.Registration, got dict"):
        register_points(np.zeros((1, 2)), {})
    with pytest.raises(TypeError, match="settings: expected a RegistrationSettings, got dict"):
        register_frames([np.zeros((H, W))] * 2, settings={})
