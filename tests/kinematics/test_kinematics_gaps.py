import numpy as np
import pytest
from numpy.testing import assert_allclose

from kinematics import fill_gaps, lagrange_weights


def test_paper_single_point_formula_derived():
    # nodes t1, t2, t4, t5 around the missing t3 (h = 1): f3 = (4 f2 + 4 f4 - f1 - f5) / 6
    assert_allclose(lagrange_weights([1, 2, 4, 5], 3.0), np.array([-1, 4, 4, -1]) / 6, atol=1e-15)


def test_paper_end_point_extrapolation_derived():
    # quadratic through t2, t3, t4 evaluated at t1: f1 = 3 f2 - 3 f3 + f4 (the printed formula)
    assert_allclose(lagrange_weights([2, 3, 4], 1.0), [3, -3, 1], atol=1e-15)


@pytest.mark.parametrize("gap", [1, 2, 3, 5])
def test_exact_on_cubics(gap):
    t = np.arange(30) / 100.0
    rng = np.random.default_rng(gap)
    coef = rng.normal(size=(4, 2, 3))
    x = sum(coef[p] * t[:, None, None] ** p for p in range(4))  # (T, 2, 3) cubic trajectories
    holed = x.copy()
    holed[10 : 10 + gap, 1, :] = np.nan
    holed[20, 0, 2] = np.nan  # one coordinate missing: the whole sample is filled
    filled, flag = fill_gaps(holed, max_gap=5)
    # a cubic through 4 exact nodes reproduces a cubic: rounding only
    assert_allclose(filled, x, atol=1e-12)
    assert flag.shape == (30, 2)
    assert flag[10 : 10 + gap, 1].all() and flag[20, 0] and flag.sum() == gap + 1


def test_long_end_and_unsupported_gaps_stay_missing():
    x = np.arange(20.0)
    x[3:10] = np.nan  # 7 > max_gap
    x[0] = np.nan  # at the start
    x[18] = np.nan  # only one valid sample after it
    x[12] = np.nan  # neighbours 10, 11 | 13, 14 valid -> filled
    filled, flag = fill_gaps(x, max_gap=5)
    assert np.isnan(filled[[0, 3, 9, 18]]).all()
    assert flag.nonzero()[0].tolist() == [12]
    assert_allclose(filled[12], 12.0, atol=1e-12)  # linear data: exact


def test_input_not_mutated_and_zero_gap():
    x = np.array([0.0, 1.0, np.nan, 3.0, 4.0])
    before = x.copy()
    filled, flag = fill_gaps(x, max_gap=0)
    assert np.isnan(filled[2]) and not flag.any()
    np.testing.assert_array_equal(x, before)


@pytest.mark.parametrize(
    "kwargs, match",
    [({"max_gap": -1}, "max_gap"), ({"max_gap": 1.5}, "max_gap"), ({"max_gap": True}, "max_gap")],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        fill_gaps(np.zeros(5), **kwargs)


def test_bad_nodes():
    with pytest.raises(ValueError, match="distinct"):
        lagrange_weights([1, 1, 2], 0.5)
