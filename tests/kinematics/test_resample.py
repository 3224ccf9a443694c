"""kinematics.resample: a track at fractional frame positions, with its sigma and provenance carried."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from calib import Status
from kinematics import frame_positions, resample


def test_cubics_are_reproduced_exactly_inside_a_run():
    t = np.arange(12.0)
    track = np.stack([0.5 * t**3 - t**2 + 3, -0.1 * t**3 + 2 * t], axis=-1)[:, None, :]  # (T, 1, 2)
    u = np.array([0.0, 0.3, 1.5, 5.75, 10.2, 11.0])
    r = resample(track, u)
    want = np.stack([0.5 * u**3 - u**2 + 3, -0.1 * u**3 + 2 * u], axis=-1)[:, None, :]
    # a 4-point cubic is exact for cubics (the ends use the quadratic/line through fewer nodes only when the
    # run is shorter than 4; here every position has 4 nodes): only rounding remains
    assert_allclose(r.values, want, rtol=0, atol=1e-9)


def test_a_smooth_track_is_interpolated_to_fourth_order():
    t = np.arange(40.0)
    y = np.sin(0.2 * t)
    u = np.arange(1.0, 38.0) + 0.4
    err = np.abs(resample(y, u).values - np.sin(0.2 * u))
    # the cubic Lagrange error bound: |f''''| h^4 / 4! * max |prod (u - x_i)| <= 0.2^4 / 24 * 0.5625 ~ 3.8e-5
    assert err.max() < 3.8e-5
    assert err.max() > 1e-7  # it is an interpolation, not the function itself (the test can see a difference)


def test_missing_samples_are_never_bridged_and_run_ends_use_fewer_nodes():
    y = np.array([0.0, 1.0, 2.0, np.nan, 4.0, 5.0, np.nan, 7.0])
    r = resample(y, [0.5, 2.5, 3.0, 3.5, 4.5, 5.5, 7.0, 6.0, -0.5, 7.5])
    # 0.5: inside the run 0..2 (quadratic through 3 nodes, exact for a line); 2.5, 3.0, 3.5 and 5.5 would bridge a
    # missing frame; 4.5: the line through 4 and 5; 7.0 is a sample itself; 6.0 missing; -0.5 and 7.5 outside
    assert_allclose(r.values, [0.5, np.nan, np.nan, np.nan, 4.5, np.nan, 7.0, np.nan, np.nan, np.nan],
                    rtol=0, atol=1e-12)


def test_sigma_is_carried_by_the_weights_and_agrees_with_monte_carlo():
    rng = np.random.default_rng(3)
    T, M = 10, 2000
    sigma = np.linspace(0.5, 2.0, T)
    u = np.array([4.3])
    r = resample(np.zeros(T), u, sigma=sigma)
    draws = rng.standard_normal((M, T)) * sigma
    mc = np.array([resample(d, u).values[0] for d in draws])
    # Monte Carlo with 2000 draws: the sample standard deviation is within 3 / sqrt(2 M) = 4.7 % of the truth
    assert_allclose(np.std(mc), r.sigma[0], rtol=0.047)


def test_status_is_the_least_trustworthy_of_the_nodes():
    y = np.arange(6.0)[:, None, None] * np.ones((1, 2, 2))  # (T, K=2, 2)
    status = np.full((6, 2), int(Status.TRACKED), np.int8)
    status[3, 0] = int(Status.INTERPOLATED)
    r = resample(y, [1.5, 0.0, 5.0], status=status)
    # 1.5 uses nodes 0..3 (landmark 0 has an interpolated node 3; landmark 1 not); 0.0 and 5.0 are samples
    assert r.status[:, 0].tolist() == [Status.INTERPOLATED, Status.TRACKED, Status.TRACKED]
    assert r.status[:, 1].tolist() == [Status.TRACKED] * 3


def test_inputs_are_not_changed():
    y = np.array([0.0, 1.0, np.nan, 3.0])
    before = y.copy()
    resample(y, [0.5], sigma=np.ones(4))
    assert_allclose(y, before, equal_nan=True, rtol=0, atol=0)


def test_frame_positions():
    # frame u of a 50 frames/s camera started 0.01 s late was exposed at 0.01 + u / 50
    assert_allclose(frame_positions([0.01, 0.03, 0.0], fps=50.0, offset_s=0.01), [0.0, 1.0, -0.5],
                    rtol=0, atol=1e-12)


@pytest.mark.parametrize("call, match", [
    (lambda: resample(np.zeros(4), [np.nan]), "positions: expected a 1-D array of finite"),
    (lambda: resample(np.zeros(4), [[1.0]]), "positions: expected a 1-D array"),
    (lambda: resample(np.zeros((4, 2, 2)), [1.0], sigma=np.ones(4)), r"sigma: expected shape \(4, 2\)"),
    (lambda: resample(np.zeros((4, 2, 2)), [1.0], status=np.ones((4, 3))), r"status: expected shape \(4, 2\)"),
    (lambda: resample(np.zeros(0), [1.0]), "values: expected an array with time on axis 0"),
    (lambda: frame_positions([0.0], fps=0.0), "fps"),
    (lambda: frame_positions([0.0], fps=100.0, offset_s=np.inf), "offset_s: expected a finite time offset"),
    (lambda: frame_positions([[0.0]], fps=100.0), "times_s: expected a 1-D array"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
