"""Gap filling on Winter's raw walking data (real digitizing noise), the paper's end-point formula, covariances."""

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from kinematics import butterworth, fill_gaps, fill_gaps_covariance

WINTER = Path(__file__).parents[1] / "data" / "WinterTableA1.txt"
WINTER_FPS = 69.9  # Winter, Table A.1


def winter():
    d = np.loadtxt(WINTER, skiprows=2)
    return d[:, 2:]  # (106, 16) cm


def _gap_errors(x, ref, gap, method):
    errs = []
    for s in range(5, x.shape[0] - gap - 5, 3):  # every third start: 30 gaps per column
        holed = x.copy()
        holed[s : s + gap] = np.nan
        filled, flag = fill_gaps(holed, max_gap=5, method=method)
        assert flag[s : s + gap].all() and flag.sum() == gap * x.shape[1]
        errs.append(filled[s : s + gap] - ref[s : s + gap])
    return np.sqrt(np.mean(np.concatenate(errs) ** 2))


@pytest.mark.parametrize("gap", [3, 4, 5])
def test_winter_gaps_filled_within_three_sigma(gap):
    x = winter()
    ref = butterworth(x, fps=WINTER_FPS, cutoff_hz=6.0)  # Winter's own choice of cut-off for these data
    sigma = np.sqrt(np.mean((x - ref)[5:-5] ** 2))  # the digitizing noise, ~0.23 cm
    cubic = _gap_errors(x, ref, gap, "cubic")
    linear = _gap_errors(x, ref, gap, "linear")
    # acceptance: a 3-5 frame gap is filled within 3 noise sigmas (measured 1.3-1.8 sigma)
    assert cubic <= 3.0 * sigma
    # the cubic is never worse than the line here (measured 1.05x better at 3 frames, 1.6x at 5)
    assert cubic < linear


def test_linear_fill_is_the_line_between_the_bounding_samples():
    x = np.array([0.0, 1.0, np.nan, np.nan, 7.0, 2.0])
    filled, flag = fill_gaps(x, max_gap=2, method="linear")
    assert_allclose(filled[2:4], [3.0, 5.0], atol=1e-12)  # straight line from 1 to 7
    assert flag.tolist() == [False, False, True, True, False, False]


def test_end_point_extrapolation_is_the_papers_quadratic():
    t = np.arange(8.0)
    x = 2.0 - 0.5 * t + 0.25 * t**2  # a quadratic: the 3-node extrapolation is exact
    holed = x.copy()
    holed[0] = holed[-1] = np.nan
    filled, flag = fill_gaps(holed, max_gap=3, end_points=True)
    assert_allclose(filled, x, atol=1e-12)  # exact on quadratics, rounding only
    assert flag[0] and flag[-1] and flag.sum() == 2
    filled, flag = fill_gaps(holed, max_gap=3)  # off by default: nothing extrapolated
    assert np.isnan(filled[[0, -1]]).all() and not flag.any()


def test_fill_covariance_is_the_squared_weight_sum():
    x = np.arange(10.0)[:, None, None] * np.ones((1, 2, 3))
    x[4:6, 1] = np.nan
    cov = np.tile(np.eye(3) * 4.0, (10, 2, 1, 1))
    cov[4:6, 1] = np.nan
    out = fill_gaps_covariance(x, cov, max_gap=2)
    # weights of frame 4 from nodes 2, 3, 6, 7: Lagrange on those nodes
    from kinematics import lagrange_weights

    w = lagrange_weights([2, 3, 6, 7], 4.0)
    assert_allclose(out[4, 1], 4.0 * np.sum(w**2) * np.eye(3), rtol=1e-12)
    assert_allclose(out[:, 0], cov[:, 0])  # untouched where nothing was filled


@pytest.mark.parametrize("kwargs, match", [
    ({"max_gap": -1}, "max_gap"),
    ({"max_gap": 2, "method": "spline"}, "method"),
])
def test_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        fill_gaps(np.zeros(5), **kwargs)
