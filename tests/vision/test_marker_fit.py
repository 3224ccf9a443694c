"""vision.marker_fit: centres of partly hidden markers by a robust fit of their radial profile.

Truth by construction: markers drawn with exact area coverage
(``vision.synth.markers.draw_marker``, grey levels 230/25 of 255 on 120)
at known sub-pixel centres, covered in part by a flat straight-edged
occluder (a limb), with seeded noise.
"""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vision import MarkerFit, MarkerProfile, fit_marker, marker_profile
from vision.synth.markers import draw_marker

SIZE = 64
RADIUS = 9.0
NOISE = 3 / 255  # the synthetic trials' noise


def _image(centre, *, radius=RADIUS, cover=None, rng=None, noise=NOISE):
    """A marker at ``centre`` on a flat background; ``cover=(angle_rad, offset_px)`` hides the half-plane
    beyond a straight edge ``offset_px`` from the centre, facing ``angle_rad``."""
    img = draw_marker(np.full((SIZE, SIZE), 120.0), centre, radius) / 255  # drawn in 8-bit grey levels
    if cover is not None:
        angle, offset = cover
        yy, xx = np.mgrid[0:SIZE, 0:SIZE]
        beyond = (xx - centre[0]) * math.cos(angle) + (yy - centre[1]) * math.sin(angle) > offset
        img[beyond] = 150 / 255  # the limb's grey
    if rng is not None:
        img = img + noise * rng.standard_normal(img.shape)
    return img.astype(np.float32)


def _profile(rng):
    return marker_profile(_image((31.0, 32.0), rng=rng), (31.0, 32.0), radius_px=RADIUS + 1.5)


def test_the_centre_of_a_whole_marker_is_found_from_a_start_two_pixels_off():
    rng = np.random.default_rng(1)
    prof = _profile(rng)
    centres = 30 + rng.uniform(0, 3, size=(20, 2))
    errors = []
    for c in centres:
        fit = fit_marker(_image(c, rng=rng), c + (1.4, -1.4), prof, noise=5 / 255)
        assert fit.ok, fit.reason
        errors.append(np.hypot(*(fit.xy_px - c)))
    # measured 0.021 px at most (the profile is the same marker's, noise 3 grey levels); twice that
    assert max(errors) < 0.045


@pytest.mark.parametrize("offset_px", [5.0, 2.0, 1.0])  # about 25, 40 and 45 % of the marker hidden
def test_a_partly_hidden_marker_keeps_its_centre(offset_px):
    rng = np.random.default_rng(2)
    prof = _profile(rng)
    errors, plain = [], []
    for angle in np.linspace(0, 2 * np.pi, 8, endpoint=False):
        c = 30 + rng.uniform(0, 3, size=2)
        img = _image(c, cover=(angle, offset_px), rng=rng)
        fit = fit_marker(img, c, prof, noise=5 / 255)
        assert fit.ok, fit.reason
        errors.append(np.hypot(*(fit.xy_px - c)))
        yy, xx = np.mgrid[0:SIZE, 0:SIZE]  # the bright part's centroid: what a plain match is drawn to
        w = np.clip(img - 0.5, 0, None) * (np.hypot(xx - c[0], yy - c[1]) < RADIUS)
        plain.append(np.hypot((w * xx).sum() / w.sum() - c[0], (w * yy).sum() / w.sum() - c[1]))
    # measured at most 0.03 px (25 % hidden), 0.08 (40 %), 0.08 (45 %), with 0.57 px the centroid's least error:
    # twice the worst measured, for other noise draws
    assert max(errors) < 0.16
    assert min(plain) > 3 * max(errors)


def test_the_inlier_fraction_is_about_the_share_that_shows():
    prof = _profile(np.random.default_rng(3))
    c = np.array([31.3, 30.6])
    fits = [fit_marker(_image(c, cover=(0.0, off)), c, prof, noise=5 / 255) for off in (20.0, 4.0, 0.0)]
    shares = [f.inlier_fraction for f in fits]
    assert shares[0] > 0.95 and shares[0] > shares[1] > shares[2]  # whole, then less and less of it
    assert_allclose(shares[2], 0.5, atol=0.05)  # half of it hidden (the edge through the centre): measured 0.499


def test_too_little_showing_is_refused_with_the_reason():
    prof = _profile(np.random.default_rng(4))
    c = np.array([31.3, 30.6])
    fit = fit_marker(_image(c, cover=(0.0, -4.0)), c, prof, noise=5 / 255)  # about 70 % hidden
    assert not fit.ok
    assert "agrees with its profile" in fit.reason or "moved more than" in fit.reason


def test_a_marker_grown_by_a_fifth_is_fitted_with_its_scale():
    prof = _profile(np.random.default_rng(5))
    c = np.array([31.7, 31.2])
    fit = fit_marker(_image(c, radius=RADIUS * 1.2), c + 0.8, prof, noise=5 / 255)
    assert fit.ok, fit.reason
    assert_allclose(fit.scale, 1.2, atol=0.02)  # the size is a fitted parameter
    assert_allclose(fit.xy_px, c, atol=0.05)


def test_the_sigma_grows_as_less_of_the_marker_shows():
    rng = np.random.default_rng(6)
    prof = _profile(rng)
    c = np.array([31.2, 31.9])
    sig = [fit_marker(_image(c, cover=(1.0, off), rng=rng), c, prof, noise=5 / 255).sigma_px for off in (20, 2, -1)]
    assert sig[0] < sig[1] < sig[2]


def test_near_the_border_the_fit_is_refused_not_raised():
    prof = _profile(np.random.default_rng(7))
    fit = fit_marker(_image((31.0, 32.0)), (3.0, 32.0), prof, noise=5 / 255)
    assert not fit.ok and fit.reason == "near the image border"
    assert np.isnan(fit.xy_px).all()


def test_inputs_are_not_modified():
    img = _image((31.0, 32.0), cover=(0.0, 2.0))
    before = img.copy()
    prof = marker_profile(img, (31.0, 32.0), radius_px=10.0)
    values = prof.values.copy()
    fit_marker(img, (31.5, 32.0), prof, noise=0.02)
    assert (img == before).all() and (prof.values == values).all()
    assert isinstance(prof, MarkerProfile)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"image": np.zeros((5, 5, 3))}, ValueError, "image: expected a 2-D grey image"),
        ({"image": np.zeros((64, 64), dtype=bool)}, TypeError, "image: expected a numeric array"),
        ({"xy_px": (np.nan, 3.0)}, ValueError, "xy_px: expected a finite"),
        ({"xy_px": (1.0, 2.0, 3.0)}, ValueError, "xy_px: expected a finite"),
        ({"profile": "ring"}, TypeError, "profile: expected a vision.MarkerProfile"),
        ({"noise": 0.0}, ValueError, "noise: expected a positive number"),
        ({"noise": True}, ValueError, "noise: expected a positive number"),
        ({"search_px": -1.0}, ValueError, "search_px: expected a positive number"),
        ({"min_inliers": 1.5}, ValueError, r"min_inliers: expected a number in \(0, 1\]"),
        ({"max_iter": 0}, ValueError, "max_iter: expected an integer >= 1"),
    ],
)
def test_bad_input_to_fit_marker_is_named(kwargs, error, match):
    args = {"image": _image((31.0, 32.0)), "xy_px": (31.0, 32.0),
            "profile": marker_profile(_image((31.0, 32.0)), (31.0, 32.0), radius_px=10.0), "noise": 0.02}
    args.update(kwargs)
    with pytest.raises(error, match=match):
        fit_marker(args.pop("image"), args.pop("xy_px"), args.pop("profile"), **args)


@pytest.mark.parametrize(
    ("centre", "kwargs", "match"),
    [
        ((31.0, 32.0), {"radius_px": 0.0}, "radius_px: expected a positive number"),
        ((31.0, 32.0), {"radius_px": 10.0, "step_px": -0.25}, "step_px: expected a positive number"),
        ((4.0, 32.0), {"radius_px": 10.0}, "does not fit in an image of 64x64 px"),
        ((np.inf, 32.0), {"radius_px": 10.0}, "xy_px: expected a finite"),
    ],
)
def test_bad_input_to_marker_profile_is_named(centre, kwargs, match):
    with pytest.raises(ValueError, match=match):
        marker_profile(_image((31.0, 32.0)), centre, **kwargs)


def test_a_fit_result_is_a_frozen_record():
    fit = fit_marker(_image((31.0, 32.0)), (31.0, 32.0), _profile(None), noise=0.02)
    assert isinstance(fit, MarkerFit)
    with pytest.raises(AttributeError):
        fit.ok = False
