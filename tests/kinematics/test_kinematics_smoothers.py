"""Smoothers: Gram formulas, the double Butterworth's -3 dB point, splines, residual analysis."""

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.interpolate import make_smoothing_spline

from kinematics import (
    SMOOTHERS,
    butterworth_smooth,
    gram_smooth,
    gram_weights,
    reinsch_spline,
    residual_analysis,
    smooth,
    smoothing_spline,
)

WINTER = Path(__file__).parents[1] / "data" / "WinterTableA1.txt"


@pytest.mark.parametrize("window, degree, centre, first", [
    (3, 1, [1, 1, 1], [5, 2, -1]),
    (5, 1, [1, 1, 1, 1, 1], [3, 2, 1, 0, -1]),
    (5, 2, [-3, 12, 17, 12, -3], [31, 9, -3, -5, 3]),
])
def test_gram_formulas(window, degree, centre, first):
    scale = {(3, 1): 3, (5, 1): 5, (5, 2): 35}[(window, degree)]
    assert_allclose(gram_weights(window, degree) * scale, centre, atol=1e-12)
    assert_allclose(gram_weights(window, degree, pos=0) * (6 if window == 3 else scale), first, atol=1e-12)


@pytest.mark.parametrize("window, degree", [(3, 1), (5, 2), (7, 3), (11, 3)])
def test_gram_exact_on_polynomials_of_its_degree_ends_included(window, degree):
    fps = 50.0
    t = np.arange(30) / fps
    rng = np.random.default_rng(window)
    c = rng.normal(size=degree + 1)
    x = sum(c[p] * t**p for p in range(degree + 1))
    v = sum(p * c[p] * t ** (p - 1) for p in range(1, degree + 1))
    a = sum(p * (p - 1) * c[p] * t ** (p - 2) for p in range(2, degree + 1)) * np.ones_like(t)
    s = gram_smooth(x, fps=fps, window=window, polyorder=degree)
    # a least-squares polynomial of degree p reproduces degree-p data: rounding only (x fps^2 for a)
    assert_allclose(s.position, x, atol=1e-10)
    assert_allclose(s.velocity, v, atol=1e-8)
    assert_allclose(s.acceleration, a, atol=1e-6)


@pytest.mark.parametrize("fps, cutoff", [(100.0, 6.0), (100.0, 30.0), (69.9, 6.0), (250.0, 12.0)])
def test_double_butterworth_is_minus_3_db_at_the_requested_cutoff(fps, cutoff):
    # a long pure tone at the cut-off through the zero-lag filter: amplitude 1/sqrt(2) in the middle
    t = np.arange(int(60 * fps)) / fps
    x = np.sin(2 * np.pi * cutoff * t)
    y = butterworth_smooth(x, fps=fps, cutoff_hz=cutoff).position
    mid = slice(len(t) // 4, 3 * len(t) // 4)
    gain = np.sqrt(2 * np.mean(y[mid] ** 2))
    # the steady-state gain of the double pass is exact; the finite window adds < 1e-3
    assert_allclose(gain, 2**-0.5, rtol=2e-3)


def test_butterworth_per_column_cutoff_and_derivatives():
    fps = 100.0
    t = np.arange(200) / fps
    x = np.c_[np.sin(2 * np.pi * t), np.cos(2 * np.pi * t)]
    s = butterworth_smooth(x, fps=fps, cutoff_hz=np.array([8.0, 12.0]))
    inner = slice(20, -20)
    # a 1 Hz tone passes a 8-12 Hz low-pass unchanged to < 1e-4; second differences add O(h^2) ~ 0.3 %
    assert_allclose(s.velocity[inner, 0], 2 * np.pi * np.cos(2 * np.pi * t[inner]), atol=0.02)
    assert_allclose(s.acceleration[inner, 1], -(2 * np.pi) ** 2 * np.cos(2 * np.pi * t[inner]), atol=0.2)


@pytest.mark.parametrize("lam", [0.3, 30.0, 3000.0])
def test_cubic_spline_matches_scipy(lam):
    rng = np.random.default_rng(2)
    x = np.arange(80.0)
    y = np.sin(x / 9.0) + rng.normal(0, 0.05, 80)
    ours = smoothing_spline(y, fps=1.0, lam=lam)
    ref = make_smoothing_spline(x, y, lam=lam)
    # the same minimiser by two methods (Demmler-Reinsch vs scipy's banded solve): rounding only
    assert_allclose(ours.position, ref(x), atol=1e-9)
    assert_allclose(ours.velocity, ref.derivative(1)(x), atol=1e-9)
    assert_allclose(ours.acceleration, ref.derivative(2)(x), atol=1e-9)


def test_gcv_matches_scipy_gcv():
    rng = np.random.default_rng(3)
    x = np.arange(100.0)
    y = np.cos(x / 12.0) + rng.normal(0, 0.03, 100)
    ours = smoothing_spline(y, fps=1.0)
    # both minimise the same GCV score; the optimisers stop at slightly different lambda
    assert_allclose(ours.position, make_smoothing_spline(x, y)(x), atol=1e-4)


def test_quintic_spline_keeps_quadratics_and_smooths():
    fps = 100.0
    t = np.arange(60) / fps
    x = 1.0 + 2.0 * t - 3.0 * t**2  # in the null space of the 3rd-derivative penalty
    s = smoothing_spline(x, fps=fps, order=3, lam=1e4)
    assert_allclose(s.position, x, atol=1e-9)  # exact for any lambda, rounding only
    assert_allclose(s.acceleration, -6.0, atol=1e-5)


def test_reinsch_spline_meets_s():
    rng = np.random.default_rng(4)
    y = np.sin(np.arange(70) / 6.0)[:, None] + rng.normal(0, 0.02, (70, 2))
    S = 70 * 0.02**2
    s = reinsch_spline(y, fps=50.0, s=S)
    # Reinsch's constraint sum (f - y)^2 = S is met to the root finder's tolerance
    assert_allclose(np.sum((s.position - y) ** 2, axis=0), S, rtol=1e-6)
    line = reinsch_spline(y, fps=50.0, s=1e9)  # S above the line's residual: the straight line
    assert_allclose(line.acceleration, 0.0, atol=1e-6)


def test_residual_analysis_on_winter_data():
    d = np.loadtxt(WINTER, skiprows=2)[:, 2:]
    ra = residual_analysis(d, fps=69.9)
    # Winter chooses ~6 Hz for these markers; per coordinate we find 4-9 Hz
    assert np.all((ra.cutoff_hz > 3.5) & (ra.cutoff_hz < 9.0))
    # the tail intercept estimates the digitizing noise, ~0.2 cm
    assert np.all((ra.noise_rms > 0.1) & (ra.noise_rms < 0.35))


def test_auto_smoothing_recovers_a_known_signal():
    rng = np.random.default_rng(5)
    fps = 100.0
    t = np.arange(300) / fps
    truth = 0.5 * np.sin(2 * np.pi * 1.2 * t) + 0.2 * np.sin(2 * np.pi * 3.1 * t)
    x = truth + rng.normal(0, 0.002, t.size)
    s = smooth(x, fps=fps, method="auto")
    inner = slice(20, -20)
    # 2 mm noise: the chosen cut-off (8.4 Hz) keeps the signal and removes a third of the noise
    # (measured 1.34 mm; the best hand-tuned cut-off, ~10 Hz, gives 1.04 mm)
    assert np.sqrt(np.mean((s.position - truth)[inner] ** 2)) < 0.75 * 0.002


@pytest.mark.parametrize("method", SMOOTHERS)
def test_every_smoother_handles_gaps_and_2d_tracks(method):
    fps = 100.0
    t = np.arange(80) / fps
    x = np.stack([np.c_[100 + 50 * t, 200 - 30 * t**2]] * 3, axis=1)  # (T, K=3, 2) px
    x[30:35, 1] = np.nan
    opts = {"butterworth": {"cutoff_hz": 10.0}, "reinsch": {"s": 1e-4}}.get(method, {})
    s = smooth(x, fps=fps, method=method, **opts)
    assert s.position.shape == x.shape
    assert np.isnan(s.position[30:35, 1]).all() and np.isfinite(s.position[:, 0]).all()
    # a quadratic track: smoothers leave it nearly unchanged (Butterworth's end effects < 0.05 px)
    assert np.nanmax(np.abs(s.position - x)) < 0.05


@pytest.mark.parametrize("call, match", [
    (lambda: smooth(np.zeros(20), fps=100.0, method="magic"), "method"),
    (lambda: smooth(np.zeros(20), fps=100.0, method="butterworth"), "cutoff_hz"),
    (lambda: smooth(np.zeros(20), fps=100.0, method="gram", cutoff_hz=5.0), "do not apply"),
    (lambda: butterworth_smooth(np.zeros(20), fps=100.0, cutoff_hz=50.0), "Nyquist"),
    (lambda: gram_smooth(np.zeros(20), fps=100.0, window=4), "odd"),
    (lambda: gram_smooth(np.zeros(20), fps=100.0, window=5, polyorder=5), "polyorder"),
    (lambda: smoothing_spline(np.zeros(20), fps=100.0, order=4), "order"),
    (lambda: smoothing_spline(np.zeros(20), fps=0.0), "fps"),
    (lambda: reinsch_spline(np.zeros(20), fps=10.0, s=-1.0), "s:"),
    (lambda: residual_analysis(np.zeros(50), fps=100.0, tail_hz=(10.0, 60.0)), "tail_hz"),
])
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_nan_only_and_short_series_are_reported_not_invented():
    with pytest.warns(RuntimeWarning, match="shorter"):
        s = gram_smooth(np.r_[np.nan, 1.0, 2.0, np.nan], fps=10.0, window=5)
    assert np.isnan(s.position).all() and s.n_short == 2
    s = smoothing_spline(np.full(10, np.nan), fps=10.0)
    assert np.isnan(s.position).all()


def test_long_runs_are_fitted_in_windows_that_give_the_whole_run_fit(monkeypatch):
    """A 1400-frame run (windows of 1024, overlapping by 256) against one fit of the whole run, fixed lambda."""
    import kinematics.splines as S

    rng = np.random.default_rng(8)
    t = np.arange(1400) / 100.0
    x = np.c_[np.sin(2 * np.pi * 0.7 * t), np.cos(2 * np.pi * 1.3 * t)] + 0.001 * rng.normal(size=(1400, 2))
    windowed = S.smoothing_spline(x, fps=100.0, order=3, lam=282.0)
    monkeypatch.setattr(S, "WINDOW_FRAMES", 10**9)
    whole = S.smoothing_spline(x, fps=100.0, order=3, lam=282.0)
    for q in ("position", "velocity", "acceleration"):
        ref = getattr(whole, q)
        # the quintic's response at GCV-sized lambdas falls to ~1e-12 within the blend margin: round-off level
        assert_allclose(getattr(windowed, q), ref, atol=1e-7 * np.abs(ref).max())
