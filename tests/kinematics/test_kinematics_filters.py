import math
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import signal

from kinematics import butterworth, butterworth_sos, dual_pass_correction


def _sine_fit(t_s, y, freq_hz):
    """Amplitude and phase (rad) of the least-squares sinusoid at ``freq_hz``."""
    basis = np.c_[np.sin(2 * np.pi * freq_hz * t_s), np.cos(2 * np.pi * freq_hz * t_s)]
    a, b = np.linalg.lstsq(basis, y, rcond=None)[0]
    return math.hypot(a, b), math.atan2(b, a)


def test_dual_pass_correction_is_winters_factor():
    # (sqrt(2) - 1) ** (1/4) = 0.80225...: Winter's 0.802 for a 2nd-order filter run twice
    assert_allclose(dual_pass_correction(2), (math.sqrt(2) - 1) ** 0.25, rtol=1e-15)
    assert round(dual_pass_correction(2), 3) == 0.802
    assert dual_pass_correction(4, n_passes=1) == 1.0


@pytest.mark.parametrize("order", [1, 2, 3, 4])
@pytest.mark.parametrize(
    "fps, cutoff_hz", [(50.0, 6.0), (100.0, 6.0), (240.0, 12.0), (1000.0, 10.0), (100.0, 40.0), (30.0, 14.5)]
)
def test_double_pass_is_minus_3db_at_cutoff(fps, cutoff_hz, order):
    sos = butterworth_sos(fps=fps, cutoff_hz=cutoff_hz, order=order)
    freqs = np.array([0.0, cutoff_hz, min(1.5 * cutoff_hz, 0.49 * fps)])
    _, h = signal.freqz_sos(sos, worN=freqs, fs=fps)
    double = np.abs(h) ** 2  # forward-backward: the single-pass amplitude squared
    # closed-form design (pre-warped correction), so exact up to rounding: 1e-12
    assert_allclose(double[0], 1.0, atol=1e-12)
    assert_allclose(double[1], 1 / math.sqrt(2), atol=1e-12)
    assert double[2] < 1 / math.sqrt(2)


def test_without_correction_the_double_pass_would_be_minus_6db():
    # sanity check of the premise: a single pass designed at the cut-off is -3 dB there,
    # so twice it is -6 dB (amplitude 1/2)
    sos = signal.butter(2, 6.0, output="sos", fs=100.0)
    _, h = signal.freqz_sos(sos, worN=[6.0], fs=100.0)
    assert_allclose(abs(h[0]) ** 2, 0.5, atol=1e-12)


@pytest.mark.parametrize("freq_hz, cutoff_hz", [(6.0, 6.0), (20.0, 20.0)])
def test_filtered_sinusoid_at_cutoff_has_amplitude_one_over_sqrt2(freq_hz, cutoff_hz):
    fps = 100.0
    t_s = np.arange(4000) / fps
    y = butterworth(np.sin(2 * np.pi * freq_hz * t_s), fps=fps, cutoff_hz=cutoff_hz)
    amp, phase = _sine_fit(t_s[500:-500], y[500:-500], freq_hz)
    # steady state, 5 s away from the ends: the transients have decayed to rounding; 1e-9
    assert_allclose(amp, 1 / math.sqrt(2), atol=1e-9)
    assert abs(phase) < 1e-9


def test_dc_gain_is_one():
    x = np.full((300, 4, 3), 2.5)
    for padding in ("odd", "reflect", "constant", None):
        y = butterworth(x, fps=100.0, cutoff_hz=8.0, padding=padding)
        # unit DC gain; rounding only (sosfiltfilt starts from the steady state): 1e-12
        assert_allclose(y, 2.5, atol=1e-12)


def test_zero_lag_on_slow_sinusoid():
    fps = 200.0
    t_s = np.arange(2000) / fps
    x = np.sin(2 * np.pi * 1.5 * t_s + 0.3)
    y = butterworth(x, fps=fps, cutoff_hz=10.0)
    amp, phase = _sine_fit(t_s[200:-200], y[200:-200], 1.5)
    # forward-backward is exactly zero-phase in steady state; rounding only
    assert_allclose(phase, 0.3, atol=1e-9)
    # the gain at 1.5 Hz of a 10 Hz 4th-order zero-lag Butterworth: 1/(1 + r**4) with
    # r = tan(pi 1.5/200) / tan(pi f_d/200), computed independently here
    f_d = fps / math.pi * math.atan(math.tan(math.pi * 10.0 / fps) / dual_pass_correction(2))
    r = math.tan(math.pi * 1.5 / fps) / math.tan(math.pi * f_d / fps)
    assert_allclose(amp, 1 / (1 + r**4), atol=1e-9)
    # the whole record, ends included (odd padding, start-up transients): measured 1.43e-3
    assert np.max(np.abs(y - x)) < 2e-3


def test_nan_runs_are_filtered_separately_and_gaps_not_filled():
    rng = np.random.default_rng(7)
    fps, cutoff_hz = 100.0, 6.0
    x = np.cumsum(rng.normal(size=(200, 2, 3)), axis=0)
    x[50:60, 0, :] = np.nan  # a gap in landmark 0
    x[120:121, 1, 2] = np.nan  # a single missing coordinate
    original = x.copy()
    y = butterworth(x, fps=fps, cutoff_hz=cutoff_hz)
    assert_allclose(x, original, equal_nan=True, rtol=0, atol=0)  # input not mutated
    assert np.array_equal(np.isnan(y), np.isnan(x))
    # each run equals the filter applied to that run alone: same arithmetic, exact
    for run in (slice(0, 50), slice(60, 200)):
        assert_allclose(y[run, 0], butterworth(x[run, 0], fps=fps, cutoff_hz=cutoff_hz), rtol=0, atol=0)
    assert_allclose(y[:120, 1, 2], butterworth(x[:120, 1, 2], fps=fps, cutoff_hz=cutoff_hz), rtol=0, atol=0)
    # complete columns are filtered together with the same result as alone
    assert_allclose(y[:, 1, 0], butterworth(x[:, 1, 0], fps=fps, cutoff_hz=cutoff_hz), rtol=0, atol=1e-12)


def test_short_runs_become_nan_or_are_kept_with_a_warning():
    x = np.linspace(0.0, 1.0, 60)
    x[5] = np.nan  # run 0..4 is 5 frames, shorter than the 10 needed for order 2
    with pytest.warns(RuntimeWarning, match="5 finite sample"):
        y = butterworth(x, fps=100.0, cutoff_hz=6.0)
    assert np.isnan(y[:6]).all() and np.isfinite(y[6:]).all()
    with pytest.warns(RuntimeWarning, match="left unfiltered"):
        kept = butterworth(x, fps=100.0, cutoff_hz=6.0, short_runs="keep")
    assert_allclose(kept[:5], x[:5], rtol=0, atol=0)
    assert np.isnan(kept[5])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        butterworth(np.ones(10), fps=100.0, cutoff_hz=6.0)  # 10 frames: long enough, no warning


def test_pad_frames_and_padding_options():
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=300))
    a = butterworth(x, fps=100.0, cutoff_hz=5.0, pad_frames=100)
    b = signal.sosfiltfilt(butterworth_sos(fps=100.0, cutoff_hz=5.0), x, padtype="odd", padlen=100)
    # the same scipy call: identical
    assert_allclose(a, b, rtol=0, atol=0)
    c = butterworth(x, fps=100.0, cutoff_hz=5.0, padding="reflect", pad_frames=30)
    d = signal.sosfiltfilt(butterworth_sos(fps=100.0, cutoff_hz=5.0), x, padtype="even", padlen=30)
    assert_allclose(c, d, rtol=0, atol=0)
    # default padding is one period of the cut-off (20 frames here)
    e = butterworth(x, fps=100.0, cutoff_hz=5.0)
    f = signal.sosfiltfilt(butterworth_sos(fps=100.0, cutoff_hz=5.0), x, padtype="odd", padlen=20)
    assert_allclose(e, f, rtol=0, atol=0)


def test_integer_input_and_shape():
    y = butterworth(np.arange(40).reshape(20, 2), fps=50.0, cutoff_hz=5.0)
    assert y.shape == (20, 2) and y.dtype == float


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(fps=100.0, cutoff_hz=50.0), ValueError, "cutoff_hz: expected a number between 0 and the Nyquist"),
        (dict(fps=100.0, cutoff_hz=60.0), ValueError, "cutoff_hz"),
        (dict(fps=100.0, cutoff_hz=0.0), ValueError, "cutoff_hz"),
        (dict(fps=100.0, cutoff_hz=float("nan")), ValueError, "cutoff_hz"),
        (dict(fps=0.0, cutoff_hz=6.0), ValueError, "fps: expected a positive"),
        (dict(fps=-100.0, cutoff_hz=6.0), ValueError, "fps"),
        (dict(fps=True, cutoff_hz=6.0), ValueError, "fps"),
        (dict(fps=100.0, cutoff_hz=6.0, order=0), ValueError, "order: expected a positive integer"),
        (dict(fps=100.0, cutoff_hz=6.0, order=2.0), ValueError, "order"),
        (dict(fps=100.0, cutoff_hz=6.0, padding="even"), ValueError, "padding: expected one of"),
        (dict(fps=100.0, cutoff_hz=6.0, pad_frames=-1), ValueError, "pad_frames"),
        (dict(fps=100.0, cutoff_hz=6.0, short_runs="drop"), ValueError, "short_runs"),
    ],
)
def test_bad_parameters(kwargs, error, match):
    with pytest.raises(error, match=match):
        butterworth(np.zeros(50), **kwargs)


@pytest.mark.parametrize(
    "x, error, match",
    [
        (np.float64(1.0), ValueError, r"x: expected an array of shape \(T, \.\.\.\)"),
        (np.zeros((0, 3)), ValueError, "x: expected"),
        (np.zeros(20, dtype=complex), TypeError, "x: expected real numbers"),
        (np.array(["a"] * 20), TypeError, "x: expected real numbers"),
    ],
)
def test_bad_x(x, error, match):
    with pytest.raises(error, match=match):
        butterworth(x, fps=100.0, cutoff_hz=6.0)


def test_fps_is_required():
    with pytest.raises(TypeError):
        butterworth(np.zeros(50), cutoff_hz=6.0)  # no default frame rate
