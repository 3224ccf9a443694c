"""tracking_accuracy on constructed tracks whose every figure is known."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from calib import Status
from kinodigit import TrackingAccuracy, accuracy_table, tracking_accuracy
from kinodigit.track_eval import RAYLEIGH_1SIGMA, RAYLEIGH_2SIGMA

S, C_, T_, P, I, L, M = (int(x) for x in (Status.SEEDED, Status.CORRECTED, Status.TRACKED, Status.PREDICTED,
                                          Status.INTERPOLATED, Status.LOST, Status.MISSING))


def _arrays(C, T, K):
    truth = np.zeros((C, T, K, 2))
    truth[..., 0] = 100.0 + np.arange(T)[None, :, None]  # a moving point, so errors are not positions
    truth[..., 1] = 50.0 + 10.0 * np.arange(K)[None, None, :]
    return truth, truth.copy(), np.full((C, T, K), T_, np.int8), np.full((C, T, K), 0.5), np.ones((C, T, K), bool)


def test_error_percentiles_on_a_known_ramp():
    # errors 0, 0.01, ..., 1.00 px in random directions: 101 values, so numpy's linear
    # percentiles fall exactly on samples: p50 = 0.50, p95 = 0.95, p99 = 0.99
    T = 101
    truth, xy, st, sig, vis = _arrays(1, T, 1)
    rng = np.random.default_rng(3)
    angle = rng.uniform(0, 2 * np.pi, T)
    e = np.arange(T) / 100.0
    xy[0, :, 0, 0] += e * np.cos(angle)
    xy[0, :, 0, 1] += e * np.sin(angle)
    acc = tracking_accuracy(xy, st, sig, truth, vis)
    # float round-off of cos/sin and of the 100 px offsets only
    assert_allclose([acc.p50_px, acc.p95_px, acc.p99_px, acc.max_px], [0.5, 0.95, 0.99, 1.0], atol=1e-9)
    # mean of (i/100)^2 over i = 0..100 is 100 * 201 / 6 / 1e4
    assert_allclose(acc.rms_px, math.sqrt(100 * 201 / 6) / 100, rtol=1e-9)
    assert (acc.n_visible, acc.n_confident, acc.confident_fraction) == (T, T, 1.0)
    assert acc.n_gross == 0


def test_status_classes_and_gross_errors():
    truth, xy, st, sig, vis = _arrays(1, 10, 1)
    st[0, :, 0] = [S, C_, T_, T_, T_, P, I, L, M, T_]
    xy[0, 7] = np.nan  # lost
    xy[0, 8] = np.nan  # missing
    xy[0, 9] = np.nan  # TRACKED without a position: not a usable sample, not confident
    xy[0, 3, 0, 0] += 2.5  # a confident gross error: counted
    xy[0, 4, 0, 1] += 2.0  # exactly at the threshold: not gross (errors *above* gross_px)
    xy[0, 5, 0, 0] += 9.0  # a flagged (predicted) gross error: not counted
    acc = tracking_accuracy(xy, st, sig, truth, vis)
    assert acc.n_visible == 10
    assert acc.n_confident == 5  # seeded, corrected, three tracked
    assert acc.confident_fraction == 0.5
    assert acc.positioned_fraction == 0.7  # + predicted + interpolated
    assert acc.n_gross == 1
    assert acc.max_px == 2.5
    assert tracking_accuracy(xy, st, sig, truth, vis, gross_px=1.5).n_gross == 2


def test_confident_samples_where_the_landmark_is_hidden_are_counted_apart():
    truth, xy, st, sig, vis = _arrays(2, 5, 2)
    vis[1, 2, 0] = vis[0, 4, 1] = vis[0, 3, 1] = False
    st[0, 4, 1] = P  # a flagged sample while hidden is fine
    acc = tracking_accuracy(xy, st, sig, truth, vis)
    assert acc.n_confident_invisible == 2
    assert acc.n_visible == 17 and acc.n_confident == 17


def test_sigma_calibration_on_constructed_errors():
    truth, xy, st, sig, vis = _arrays(1, 4, 1)
    sig[:] = 0.2
    xy[0, 0, 0] += [0.18, 0.0]   # axes 0.9, 0 sigma; radius 0.9 sigma
    xy[0, 1, 0] += [0.24, 0.24]  # axes 1.2, 1.2; radius 1.70 (> 1.515, < 2.486)
    xy[0, 2, 0] += [0.3, 0.42]   # axes 1.5, 2.1; radius 2.58 (> 2.486)
    sig[0, 3, 0] = np.nan        # no sigma: left out of the calibration only
    acc = tracking_accuracy(xy, st, sig, truth, vis)
    assert acc.n_sigma == 3 and acc.n_confident == 4
    assert_allclose([acc.axis_within_1sigma, acc.axis_within_2sigma], [2 / 6, 5 / 6])
    assert_allclose([acc.radial_within_1sigma, acc.radial_within_2sigma], [1 / 3, 2 / 3])


def test_rayleigh_radii_match_the_chi2_distribution():
    # r^2 / sigma^2 of an isotropic 2-D Gaussian is chi-square with 2 degrees of freedom
    for q, k in ((RAYLEIGH_1SIGMA, 1), (RAYLEIGH_2SIGMA, 2)):
        p = stats.norm.cdf(k) - stats.norm.cdf(-k)
        assert_allclose(q, math.sqrt(stats.chi2.ppf(p, df=2)), rtol=1e-12)  # both closed forms
    assert_allclose([RAYLEIGH_1SIGMA, RAYLEIGH_2SIGMA], [1.515, 2.486], atol=5e-4)  # the rounded values quoted


def test_gaussian_errors_with_their_true_sigma_are_calibrated():
    rng = np.random.default_rng(11)
    T = 50_000
    truth, xy, st, sig, vis = _arrays(1, T, 1)
    sigma = rng.uniform(0.05, 0.3, T)
    sig[0, :, 0] = sigma
    xy[0, :, 0] += rng.normal(0.0, 1.0, (T, 2)) * sigma[:, None]
    acc = tracking_accuracy(xy, st, sig, truth, vis, gross_px=10.0)
    # binomial standard error sqrt(p (1 - p) / n) < 0.0023 for n = 50 000 radial samples: 4.4 of them
    assert_allclose([acc.axis_within_1sigma, acc.radial_within_1sigma], 0.6827, atol=0.01)
    assert_allclose([acc.axis_within_2sigma, acc.radial_within_2sigma], 0.9545, atol=0.01)
    # a tracker that claims half its true sigma is visibly over-confident
    over = tracking_accuracy(xy, st, sig / 2, truth, vis, gross_px=10.0)
    assert over.radial_within_1sigma < 0.4 and over.axis_within_2sigma < 0.75


def test_reacquisition_delays():
    T = 20
    truth, xy, st, sig, vis = _arrays(1, T, 4)
    # landmark 0: hidden 0-2 (first appearance, not an occlusion), 8-9 (found at once), 17-19 (trailing)
    vis[0, [0, 1, 2, 8, 9, 17, 18, 19], 0] = False
    # landmark 1: hidden 5-6, then two frames lost and one predicted: delay 3
    vis[0, 5:7, 1] = False
    st[0, 5:9, 1] = L
    st[0, 9, 1] = P
    xy[0, 5:9, 1] = np.nan
    # landmark 2: hidden 4, lost through the next visible run 5-9; hidden 10-11, found at 13: delay 1 after
    # the second occlusion; the confident samples at 13+ do not re-acquire the first occlusion
    vis[0, [4, 10, 11], 2] = False
    st[0, 4:13, 2] = L
    xy[0, 4:13, 2] = np.nan
    # landmark 3: hidden 15-16 and never confident again (predicted to the end)
    vis[0, 15:17, 3] = False
    st[0, 15:, 3] = P
    acc = tracking_accuracy(xy, st, sig, truth, vis)
    # occlusions: lm0 one, lm1 one, lm2 two, lm3 one; delays 0, 3, 1 (lm2 second), not re-acquired 2
    assert (acc.n_occlusions, acc.n_reacquired, acc.n_not_reacquired) == (5, 3, 2)
    assert acc.reacquire_median_frames == 1.0
    assert acc.reacquire_max_frames == 3.0
    assert acc.reacquired_within_fraction == 3 / 5
    assert tracking_accuracy(xy, st, sig, truth, vis, reacquire_within=2).reacquired_within_fraction == 2 / 5


def test_reacquisition_is_per_camera():
    truth, xy, st, sig, vis = _arrays(2, 6, 1)
    vis[0, 2, 0] = False  # an occlusion in camera 0 only
    st[1, 3, 0] = L      # camera 1 loses a visible sample: no occlusion there, just a miss
    xy[1, 3, 0] = np.nan
    st[0, 3, 0] = L
    xy[0, 3, 0] = np.nan
    acc = tracking_accuracy(xy, st, sig, truth, vis)
    assert (acc.n_occlusions, acc.reacquire_max_frames) == (1, 1.0)
    assert acc.confident_fraction == 9 / 11


def test_nothing_confident_gives_nan_figures_and_dashes():
    truth, xy, st, sig, vis = _arrays(1, 3, 1)
    st[:] = P
    acc = tracking_accuracy(xy, st, sig, truth, vis)
    assert acc.n_confident == 0 and acc.positioned_fraction == 1.0
    assert all(math.isnan(v) for v in (acc.rms_px, acc.p99_px, acc.axis_within_1sigma, acc.reacquire_max_frames))
    table = acc.format_table(title="all predicted")
    assert "all predicted" in table.splitlines()[0]
    assert "RMS error (px)" in table and table.splitlines()[5].split()[-1] == "-"


def test_flag_precision_counts_the_flags_that_point_at_wrong_samples():
    # 10 frames, one landmark: frames 2-5 flagged; 2 of them 6 px off (rightly flagged), one 1 px off
    # (a wasted look), one hidden and 8 px from its hidden truth (rightly), one lost (no position: no flag)
    truth, xy, st, sig, vis = _arrays(1, 10, 1)
    st[0, 2:6] = P
    xy[0, 2, 0, 0] += 6.0
    xy[0, 3, 0, 1] -= 6.0
    xy[0, 4, 0, 0] += 1.0
    vis[0, 5] = False
    xy[0, 5, 0, 0] += 8.0
    st[0, 6] = L
    xy[0, 6] = np.nan
    acc = tracking_accuracy(xy, st, sig, truth, vis)
    assert (acc.n_flagged, acc.n_flagged_wrong) == (4, 3)
    assert acc.flag_precision == 3 / 4
    strict = tracking_accuracy(xy, st, sig, truth, vis, flag_wrong_px=7.0)  # only the hidden one is 7+ px off
    assert (strict.n_flagged_wrong, strict.flag_precision) == (1, 1 / 4)
    assert any(line.startswith("  flags rightly (> N px off)") and line.split()[-2:] == ["75.00", "%"]
               for line in acc.format_table().splitlines())
    truth, xy, st, sig, vis = _arrays(1, 3, 1)
    none = tracking_accuracy(xy, st, sig, truth, vis)
    assert none.n_flagged == 0 and math.isnan(none.flag_precision)


def test_inputs_are_not_modified_and_the_result_is_frozen():
    truth, xy, st, sig, vis = _arrays(1, 4, 2)
    xy[0, 1, 0] += 0.3
    copies = [a.copy() for a in (xy, st, sig, truth, vis)]
    acc = tracking_accuracy(xy, st, sig, truth, vis)
    assert isinstance(acc, TrackingAccuracy)
    for a, b in zip((xy, st, sig, truth, vis), copies):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(AttributeError):
        acc.n_gross = 3
    assert acc.as_dict()["n_confident"] == 8


def test_accuracy_table_puts_results_side_by_side():
    truth, xy, st, sig, vis = _arrays(1, 4, 1)
    a = tracking_accuracy(xy, st, sig, truth, vis)
    st[0, 2] = L
    b = tracking_accuracy(xy, st, sig, truth, vis)
    lines = accuracy_table({"ours": a, "hold-last": b}).splitlines()
    assert lines[0].split() == ["ours", "hold-last"]
    row = next(line for line in lines if line.startswith("tracked without a click"))
    assert row.split()[-4:] == ["100.00", "%", "75.00", "%"]
    assert any(line.startswith("unflagged error > 2 px") for line in lines)
    with pytest.raises(ValueError, match="at least one"):
        accuracy_table({})
    with pytest.raises(TypeError, match=r"results\['x'\]: expected a TrackingAccuracy"):
        accuracy_table({"x": 3})


def _bad(**change):
    truth, xy, st, sig, vis = _arrays(1, 3, 2)
    args = {"xy_px": xy, "status": st, "sigma_px": sig, "truth_xy_px": truth, "visible": vis}
    options = {k: change.pop(k) for k in ("gross_px", "reacquire_within", "flag_wrong_px") if k in change}
    args.update(change)
    return args, options


@pytest.mark.parametrize("change, error, match", [
    ({"xy_px": np.zeros((3, 2, 2))}, ValueError, r"xy_px: expected shape \(C, T, K, 2\)"),
    ({"xy_px": np.zeros((1, 3, 2, 3))}, ValueError, r"xy_px: expected shape \(C, T, K, 2\)"),
    ({"truth_xy_px": np.zeros((1, 4, 2, 2))}, ValueError, r"truth_xy_px: expected shape \(1, 3, 2, 2\)"),
    ({"status": np.zeros((1, 3, 3), np.int8)}, ValueError, r"status: expected shape \(1, 3, 2\)"),
    ({"sigma_px": np.zeros((3, 2))}, ValueError, "sigma_px: expected shape"),
    ({"visible": np.ones((1, 3, 1), bool)}, ValueError, "visible: expected shape"),
    ({"status": np.full((1, 3, 2), 3.0)}, TypeError, "status: expected an integer array"),
    ({"status": np.full((1, 3, 2), 9, np.int8)}, ValueError, r"status: expected codes in 0\.\.7, got 9\.\.9"),
    ({"visible": np.ones((1, 3, 2), int)}, TypeError, "visible: expected a bool array"),
    ({"truth_xy_px": np.full((1, 3, 2, 2), np.nan)}, ValueError,
     "camera 0, frame 0, landmark 0 is visible but NaN"),
    ({"gross_px": 0.0}, ValueError, "gross_px: expected a finite number > 0"),
    ({"gross_px": np.inf}, ValueError, "gross_px"),
    ({"gross_px": "2"}, ValueError, "gross_px"),
    ({"reacquire_within": -1}, ValueError, "reacquire_within: expected an integer >= 0"),
    ({"reacquire_within": 2.5}, ValueError, "reacquire_within"),
    ({"flag_wrong_px": 0.0}, ValueError, "flag_wrong_px: expected a finite number > 0 px, got 0.0"),
    ({"flag_wrong_px": True}, ValueError, "flag_wrong_px: expected a finite number > 0 px, got True"),
])
def test_bad_input(change, error, match):
    args, options = _bad(**change)
    with pytest.raises(error, match=match):
        tracking_accuracy(*args.values(), **options)

