import numpy as np
import pytest
from numpy.testing import assert_allclose

from kinematics import central_difference


@pytest.mark.parametrize("fps", [10.0, 100.0, 240.0])
def test_exact_on_quadratics(fps):
    t_s = np.arange(30) / fps
    a, b, c = 1.3, -2.0, 4.5
    x = a + b * t_s + c * t_s**2
    # second-order formulas are exact on degree-2 polynomials; only rounding remains.
    # Rounding of x (~1e-15 m) is amplified by fps (velocity) and fps**2 (acceleration).
    assert_allclose(central_difference(x, fps=fps), b + 2 * c * t_s, rtol=0, atol=1e-12 * fps)
    assert_allclose(central_difference(x, fps=fps, order=2), 2 * c, rtol=0, atol=1e-11 * fps**2)


def test_second_derivative_exact_on_cubics_and_leading_axes():
    fps = 50.0
    t_s = np.arange(20) / fps
    coef = np.array([[0.5, -1.0, 2.0], [1.0, 0.0, -3.0]])  # (K=2, 3) per landmark coordinate
    x = 1.0 + t_s[:, None, None] * coef + 0.7 * t_s[:, None, None] ** 3 * coef
    acc = central_difference(x, fps=fps, order=2)
    assert acc.shape == (20, 2, 3)
    # 3-point central and 4-point one-sided second differences are exact on cubics; rounding
    assert_allclose(acc, 6 * 0.7 * t_s[:, None, None] * coef, rtol=0, atol=1e-10)


@pytest.mark.parametrize("order", [1, 2])
def test_second_order_convergence_on_sin(order):
    errors = []
    for fps in (200.0, 400.0, 800.0):
        t_s = np.arange(int(fps) + 1) / fps  # one second
        x = np.sin(3.0 * t_s)
        exact = 3.0 * np.cos(3.0 * t_s) if order == 1 else -9.0 * np.sin(3.0 * t_s)
        err = np.abs(central_difference(x, fps=fps, order=order) - exact)
        errors.append((err[1:-1].max(), max(err[0], err[-1])))
    errors = np.array(errors)
    ratios = errors[:-1] / errors[1:]
    # halving h divides an O(h**2) error by 4. Interior: the next term is O(h**4), so the
    # ratio is 4 to 1 %. Ends: the 4-point second difference has an O(h**3) term that is
    # still visible (measured 4.22 and 4.11 for order 2), hence 10 %.
    assert_allclose(ratios[:, 0], 4.0, rtol=0.01)
    assert_allclose(ratios[:, 1], 4.0, rtol=0.1)


def test_nan_propagates_next_to_gaps():
    x = np.arange(12.0) ** 2
    x[5] = np.nan
    v = central_difference(x, fps=1.0)
    assert np.flatnonzero(np.isnan(v)).tolist() == [4, 5, 6]
    a = central_difference(x, fps=1.0, order=2)
    assert np.flatnonzero(np.isnan(a)).tolist() == [4, 5, 6]
    # away from the gap the values are untouched (x = t**2: v = 2 t, a = 2)
    assert_allclose(v[[1, 2, 3, 7, 8, 9, 10]], [2, 4, 6, 14, 16, 18, 20], rtol=0, atol=1e-12)
    # the one-sided end formulas reach 3 (velocity) or 4 (acceleration) frames in
    y = np.arange(10.0)
    y[3] = np.nan
    assert np.isnan(central_difference(y, fps=1.0, order=2)[0])
    assert np.isfinite(central_difference(y, fps=1.0, order=1)[0])


def test_input_not_mutated_and_units():
    x = np.linspace(0.0, 1.0, 11)  # 1 m in 10 frames at 20 fps: 2 m/s
    before = x.copy()
    v = central_difference(x, fps=20.0)
    assert_allclose(v, 2.0, rtol=0, atol=1e-12)
    assert np.array_equal(x, before)


@pytest.mark.parametrize(
    "x, kwargs, error, match",
    [
        (np.zeros(10), dict(fps=100.0, order=3), ValueError, "order: expected 1"),
        (np.zeros(10), dict(fps=100.0, order=True), ValueError, "order"),
        (np.zeros(10), dict(fps=0.0), ValueError, "fps: expected a positive"),
        (np.zeros(10), dict(fps=float("inf")), ValueError, "fps"),
        (np.zeros(2), dict(fps=100.0), ValueError, "x: expected .* T >= 3"),
        (np.zeros(3), dict(fps=100.0, order=2), ValueError, "x: expected .* T >= 4"),
        (np.float64(0.0), dict(fps=100.0), ValueError, "x: expected"),
        (np.zeros(10, dtype=complex), dict(fps=100.0), TypeError, "x: expected real numbers"),
    ],
)
def test_bad_input(x, kwargs, error, match):
    with pytest.raises(error, match=match):
        central_difference(x, **kwargs)
