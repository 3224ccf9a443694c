"""Winter's residual analysis: an automatic cut-off for the Butterworth filter.

For a noisy signal ``x`` and its filtered version ``x_f(f_c)``, the RMS
residual ``R(f_c) = sqrt(mean (x - x_f)^2)`` falls as the cut-off rises.
Above the signal's bandwidth only noise is removed, and for white noise
``R`` falls almost linearly with ``f_c`` (exactly ``sigma sqrt(1 - 2 f_c /
f_s)`` for an ideal low-pass). The straight line fitted to that noise tail,
extended to ``f_c = 0``, meets the axis at ``a``, an estimate of the noise
RMS; the cut-off is where the residual curve falls to ``a``: there the
signal passed equals the noise admitted (Winter 2009, section 3.4.4.3).
"""

from __future__ import annotations

import numbers
import warnings
from dataclasses import dataclass

import numpy as np

from .sampling import as_real_array, check_fps
from .filters import butterworth

__all__ = ["ResidualAnalysis", "residual_analysis"]


@dataclass(frozen=True)
class ResidualAnalysis:
    """Result of :func:`residual_analysis` (``M`` columns of ``x`` flattened).

    Attributes
    ----------
    cutoff_hz : (...) float, Hz
        Chosen cut-off per column (shape ``x.shape[1:]``); NaN for a column
        with too few finite samples.
    freqs_hz : (F,) float, Hz
        Cut-offs tried.
    residuals : (F, ...) float
        RMS residual per cut-off and column, unit of ``x``.
    noise_rms : (...) float
        The intercept ``a`` of the tail line (estimated noise RMS).
    """

    cutoff_hz: np.ndarray
    freqs_hz: np.ndarray
    residuals: np.ndarray
    noise_rms: np.ndarray


def residual_analysis(
    x,
    *,
    fps: float,
    freqs_hz=None,
    tail_hz: tuple[float, float] | None = None,
    order: int = 2,
) -> ResidualAnalysis:
    """Choose a Butterworth cut-off per column by Winter's residual analysis.

    Parameters
    ----------
    x : (T, ...) float
        Raw samples, time on axis 0; NaN missing (runs too short to filter
        are ignored).
    fps : float, Hz
        Sampling rate.
    freqs_hz : (F,) float, optional
        Cut-offs to try; default 0.5 Hz steps (at most ``fps / 200``) from
        ``fps / 200`` to ``0.4 fps``.
    tail_hz : (float, float), optional
        The band where the residual is taken to be noise only and fitted by
        a line; default ``(0.2 fps, 0.4 fps)``.
    order : int
        Order of one pass of the filter (2: the usual zero-lag 4th order).

    Returns
    -------
    ResidualAnalysis

    Examples
    --------
    >>> rng = np.random.default_rng(3)
    >>> t_s = np.arange(300) / 100.0
    >>> x = np.sin(2 * np.pi * 1.5 * t_s) + rng.normal(0.0, 0.01, 300)
    >>> ra = residual_analysis(x, fps=100.0)
    >>> bool(3.0 < float(ra.cutoff_hz) < 9.0), bool(0.007 < float(ra.noise_rms) < 0.013)
    (True, True)
    """
    fps = check_fps(fps)
    arr = as_real_array(x)
    if freqs_hz is None:
        step = min(0.5, fps / 200.0)
        freqs = np.arange(fps / 200.0, 0.4 * fps + 1e-9, step)
    else:
        freqs = np.asarray(freqs_hz, dtype=float).ravel()
        if freqs.size < 3 or not np.all(np.isfinite(freqs)) or np.any(freqs <= 0) or np.any(freqs >= fps / 2):
            raise ValueError(
                f"freqs_hz: expected at least 3 cut-offs between 0 and fps/2 = {fps / 2:g} Hz, got {freqs_hz!r}"
            )
        freqs = np.sort(freqs)
    lo, hi = tail_hz if tail_hz is not None else (0.2 * fps, 0.4 * fps)
    if not (isinstance(lo, numbers.Real) and isinstance(hi, numbers.Real) and 0 < lo < hi < fps / 2):
        raise ValueError(f"tail_hz: expected (low, high) with 0 < low < high < fps/2, got {tail_hz!r}")
    in_tail = (freqs >= lo) & (freqs <= hi)
    if in_tail.sum() < 2:
        raise ValueError(f"tail_hz: fewer than 2 of the cut-offs tried lie in {tail_hz!r}")
    shape = arr.shape[1:]
    flat = arr.reshape(arr.shape[0], -1)
    res = np.full((freqs.size, flat.shape[1]), np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # short runs: ignored, counted as NaN
        for i, f in enumerate(freqs):
            d = butterworth(flat, fps=fps, cutoff_hz=float(f), order=order) - flat
            n = np.isfinite(d).sum(axis=0)
            with np.errstate(invalid="ignore", divide="ignore"):
                res[i] = np.sqrt(np.nansum(d**2, axis=0) / n)
    cut = np.full(flat.shape[1], np.nan)
    noise = np.full(flat.shape[1], np.nan)
    for j in range(flat.shape[1]):
        r = res[:, j]
        if not np.isfinite(r[in_tail]).all():
            continue
        slope, intercept = np.polyfit(freqs[in_tail], r[in_tail], 1)
        noise[j] = intercept
        below = np.flatnonzero(r <= intercept)
        if below.size == 0:
            cut[j] = freqs[-1]
        elif below[0] == 0:
            cut[j] = freqs[0]
        else:
            i = below[0]  # interpolate the crossing between freqs[i-1] and freqs[i]
            r0, r1 = r[i - 1], r[i]
            cut[j] = freqs[i - 1] + (freqs[i] - freqs[i - 1]) * (r0 - intercept) / (r0 - r1)
    return ResidualAnalysis(
        cutoff_hz=cut.reshape(shape), freqs_hz=freqs, residuals=res.reshape((freqs.size,) + shape),
        noise_rms=noise.reshape(shape),
    )
