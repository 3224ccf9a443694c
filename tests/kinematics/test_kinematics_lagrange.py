"""The paper's P3 and Q3 formulas, derived: exact on cubics, the misprints caught, the error term."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from kinematics import (
    central_difference,
    lagrange_derivative_weights,
    lagrange_interpolate,
    p3_weights,
    q3_derivatives,
    q3_weights,
)

TAU = np.linspace(0.0, 4.0, 17)


@pytest.mark.parametrize("deriv", [0, 1, 2])
def test_p3_closed_form_is_the_lagrange_cubic(deriv):
    h = 0.02
    assert_allclose(p3_weights(TAU * h, deriv=deriv, h=h),
                    lagrange_derivative_weights([0, h, 2 * h, 3 * h], TAU * h, deriv=deriv), rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("deriv", [0, 1, 2])
def test_q3_closed_form_is_the_lagrange_cubic(deriv):
    h = 0.02
    assert_allclose(q3_weights(TAU * h, deriv=deriv, h=h),
                    lagrange_derivative_weights([0, h, 3 * h, 4 * h], TAU * h, deriv=deriv), rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("deriv", [0, 1, 2])
def test_p3_and_q3_exact_on_cubics(deriv):
    h = 0.01
    c = np.array([0.3, -1.0, 2.0, 5.0])
    f = np.polynomial.Polynomial(c)
    tau = TAU * h
    want = f.deriv(deriv)(tau) if deriv else f(tau)
    assert_allclose(p3_weights(tau, deriv=deriv, h=h) @ f(np.arange(4) * h), want, rtol=1e-9, atol=1e-9)
    assert_allclose(q3_weights(tau, deriv=deriv, h=h) @ f(np.array([0, 1, 3, 4]) * h), want, rtol=1e-9, atol=1e-9)


def test_printed_misprints_fail_on_a_cubic_and_the_corrections_pass():
    tau, f = 0.5, lambda s: s**3  # h = 1
    nodes = np.arange(4.0)
    # P3' as printed: the f2 term (3 tau^2 - 10 tau h + 2 h^2) / (2 h^3)
    printed = np.array([
        -(3 * tau**2 - 12 * tau + 11) / 6, (3 * tau**2 - 10 * tau + 2) / 2,
        -(3 * tau**2 - 8 * tau + 3) / 2, (3 * tau**2 - 6 * tau + 2) / 6,
    ])
    assert abs(printed @ f(nodes) - 3 * tau**2) > 1.0
    assert_allclose(p3_weights(tau, deriv=1) @ f(nodes), 3 * tau**2, atol=1e-12)
    # Q3 as printed: the f4 term (tau^3 - 5 tau h^2 + 4 tau h^2) / (6 h^3)
    qn = np.array([0.0, 1.0, 3.0, 4.0])
    w = q3_weights(tau)
    w_printed = w.copy()
    w_printed[2] = -(tau**3 - 5 * tau + 4 * tau) / 6
    assert abs(w_printed @ f(qn) - f(tau)) > 0.1
    assert_allclose(w @ f(qn), f(tau), atol=1e-12)


def test_q3_at_the_left_out_node():
    assert_allclose(6 * q3_weights(2.0), [-1, 4, 4, -1], atol=1e-12)  # the gap-filling formula
    assert_allclose(12 * q3_weights(2.0, deriv=1), [1, -8, 8, -1], atol=1e-12)  # 4th-order central difference
    assert_allclose(3 * q3_weights(2.0, deriv=2), [1, -1, -1, 1], atol=1e-12)  # the paper's Q3''(t3)


def test_interpolation_error_term_exact_for_quartics():
    # f = t^4 has f'''' = 24, so E(t) = Pi(t) exactly: f(t) - P3(t) = prod (t - t_j)
    tau = TAU[(TAU >= 0) & (TAU <= 3)]
    err = tau**4 - p3_weights(tau) @ np.arange(4.0) ** 4
    assert_allclose(err, tau * (tau - 1) * (tau - 2) * (tau - 3), atol=1e-10)
    # the derivative's error is Pi'(t) (with f'''' constant)
    derr = 4 * tau**3 - p3_weights(tau, deriv=1) @ np.arange(4.0) ** 4
    assert_allclose(derr, np.polynomial.Polynomial.fromroots([0, 1, 2, 3]).deriv()(tau), atol=1e-9)


def test_interpolate_between_nodes_and_q3_derivatives_on_a_cubic():
    fps = 50.0
    t = np.arange(12) / fps
    x = np.stack([t**3 - t, 2 * t**2], axis=1)
    at = np.array([0.0, 0.25, 3.5, 10.9, 11.0])
    ts = at / fps
    assert_allclose(lagrange_interpolate(x, at, fps=fps), np.c_[ts**3 - ts, 2 * ts**2], atol=1e-12)
    assert_allclose(lagrange_interpolate(x, at, fps=fps, deriv=1), np.c_[3 * ts**2 - 1, 4 * ts], atol=1e-9)
    assert_allclose(lagrange_interpolate(x, at, fps=fps, deriv=2), np.c_[6 * ts, np.full_like(ts, 4)], atol=1e-7)
    d = q3_derivatives(x, fps=fps)
    assert_allclose(d.velocity, np.c_[3 * t**2 - 1, 4 * t], atol=1e-9)
    assert_allclose(d.acceleration, np.c_[6 * t, np.full_like(t, 4)], atol=1e-7)


def test_central_differences_exact_on_quadratics():
    t = np.arange(7) / 10.0
    x = 1 + 2 * t + 3 * t**2
    assert_allclose(central_difference(x, fps=10.0), 2 + 6 * t, atol=1e-12)
    assert_allclose(central_difference(x, fps=10.0, order=2), 6.0, atol=1e-9)


@pytest.mark.parametrize("call, match", [
    (lambda: p3_weights(0.5, deriv=3), "deriv"),
    (lambda: lagrange_interpolate(np.zeros(3), [0.5], fps=10.0), "at least 4"),
    (lambda: lagrange_interpolate(np.zeros(8), [7.5], fps=10.0), "t_frames"),
    (lambda: q3_derivatives(np.zeros(4), fps=10.0), "at least 5"),
    (lambda: lagrange_derivative_weights([0, 0, 1], 0.5), "distinct"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()
