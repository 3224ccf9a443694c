"""Gram (Savitzky-Golay) smoothing: local least-squares polynomials.

The paper's "3-point and 5-point Gram formulae" are moving least-squares
polynomial fits, which Gram's orthogonal polynomials make cheap: fit a
polynomial of degree ``p`` to the ``n = 2m + 1`` samples around each frame
and take its value (or derivative) at the centre. The weights are the
Savitzky-Golay coefficients (``scipy.signal.savgol_coeffs``):

=================  ===================================  =========================================
window, degree     centre weights                       first-frame (end-point) weights
=================  ===================================  =========================================
3, linear          ``(1, 1, 1) / 3``                    ``(5, 2, -1) / 6``
5, linear          ``(1, 1, 1, 1, 1) / 5``              ``(3, 2, 1, 0, -1) / 5``
5, quadratic       ``(-3, 12, 17, 12, -3) / 35``        ``(31, 9, -3, -5, 3) / 35``
=================  ===================================  =========================================

A degree-``p`` fit reproduces polynomials of degree ``p`` exactly, at the
centre and at the ends. The first and last ``m`` frames of a run use the
same polynomial as the first (last) full window, evaluated at their own
position (the end-point weights), so no sample is lost and nothing is
padded. Derivatives are those of the local polynomial, scaled by ``fps``.
"""

from __future__ import annotations

import numbers
import warnings

import numpy as np
from scipy import signal

from .sampling import as_real_array, check_fps, map_runs
from .smoothed import Smoothed

__all__ = ["gram_smooth", "gram_weights"]


def _check_window(window, polyorder) -> tuple[int, int]:
    if isinstance(window, bool) or not isinstance(window, numbers.Integral) or window < 3 or window % 2 == 0:
        raise ValueError(f"window: expected an odd number of frames >= 3, got {window!r}")
    if isinstance(polyorder, bool) or not isinstance(polyorder, numbers.Integral) or not 0 <= polyorder < window:
        raise ValueError(f"polyorder: expected an integer from 0 to window - 1 = {window - 1}, got {polyorder!r}")
    return int(window), int(polyorder)


def gram_weights(window: int, polyorder: int, *, deriv: int = 0, pos: int | None = None, fps: float = 1.0) -> np.ndarray:
    """Weights of the Gram / Savitzky-Golay formula at position ``pos`` of the window.

    Parameters
    ----------
    window : int
        Odd number of samples ``n``.
    polyorder : int
        Degree ``p < n`` of the local polynomial.
    deriv : int
        Derivative order (0 value, 1 velocity, 2 acceleration).
    pos : int, optional
        Where in the window (0 first sample ... n-1 last) the polynomial is
        evaluated; default the centre. ``pos = 0`` gives the first-frame
        (end-point) weights.
    fps : float, Hz
        Sampling rate; derivative weights are per second (``fps**deriv``).

    Returns
    -------
    (n,) float
        ``w`` with ``estimate = w @ x[window]`` (first sample first).

    Examples
    --------
    >>> (35 * gram_weights(5, 2)).round(9).tolist()
    [-3.0, 12.0, 17.0, 12.0, -3.0]
    >>> (6 * gram_weights(3, 1, pos=0)).round(9).tolist()
    [5.0, 2.0, -1.0]
    """
    window, polyorder = _check_window(window, polyorder)
    fps = check_fps(fps)
    if pos is None:
        pos = window // 2
    if isinstance(pos, bool) or not isinstance(pos, numbers.Integral) or not 0 <= pos < window:
        raise ValueError(f"pos: expected an integer from 0 to {window - 1}, got {pos!r}")
    if isinstance(deriv, bool) or not isinstance(deriv, numbers.Integral) or deriv < 0:
        raise ValueError(f"deriv: expected a derivative order >= 0, got {deriv!r}")
    if deriv > polyorder:
        return np.zeros(window)
    return signal.savgol_coeffs(window, polyorder, deriv=int(deriv), delta=1.0 / fps, pos=int(pos), use="dot")


def gram_smooth(x, *, fps: float, window: int = 5, polyorder: int = 2) -> Smoothed:
    """Gram / Savitzky-Golay smoothing with end-point weights, and derivatives.

    Parameters
    ----------
    x : (T, ...) float
        Samples, time on axis 0, any unit; NaN missing. Each finite run of
        each column is smoothed on its own.
    fps : float, Hz
        Sampling rate.
    window : int
        Odd window length (3 and 5 are the paper's formulas).
    polyorder : int
        Degree of the local polynomial (``< window``). With degree 1 the
        acceleration is zero (a line has none): use >= 2 for accelerations.

    Returns
    -------
    Smoothed
        Values, velocities (unit/s), accelerations (unit/s²). Runs shorter
        than ``window`` stay NaN (RuntimeWarning).

    Examples
    --------
    >>> t = np.arange(12) / 50.0
    >>> s = gram_smooth(2.0 + 3.0 * t - 4.0 * t**2, fps=50.0)   # a quadratic is kept exactly
    >>> bool(np.allclose(s.velocity, 3.0 - 8.0 * t)), bool(np.allclose(s.acceleration, -8.0))
    (True, True)
    """
    fps = check_fps(fps)
    window, polyorder = _check_window(window, polyorder)
    arr = as_real_array(x)

    def run(block: np.ndarray, cols):
        return tuple(
            signal.savgol_filter(block, window, polyorder, deriv=d, delta=1.0 / fps, axis=0, mode="interp")
            if d <= polyorder
            else np.zeros_like(block)
            for d in (0, 1, 2)
        )

    (pos, vel, acc), n_short = map_runs(arr, run, n_out=3, min_len=window)
    if n_short:
        warnings.warn(
            f"gram_smooth: {n_short} finite sample(s) lie in runs shorter than the {window}-frame window; "
            "they were set to NaN",
            RuntimeWarning,
            stacklevel=2,
        )
    return Smoothed(pos, vel, acc, "gram", {"window": window, "polyorder": polyorder}, n_short)
