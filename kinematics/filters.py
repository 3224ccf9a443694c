"""Zero-lag low-pass Butterworth smoothing of trajectories.

The filter runs forward and backward (``scipy.signal.sosfiltfilt``), which
cancels the phase lag and squares the magnitude response. A filter applied
twice attenuates by -3 dB at a lower frequency than one pass does, so the
single pass is designed at a higher cut-off, chosen such that the
**double pass** is at -3 dB exactly at the requested ``cutoff_hz``.

Derivation of the correction
----------------------------
A digital Butterworth low-pass of order ``n`` obtained from the analogue
prototype by the bilinear transform with pre-warping has, at frequency ``f``
(``fs`` the sampling rate, ``f_d`` the design cut-off),

.. math:: |H(f)|^2 = 1 / (1 + r^{2n}),\\qquad
          r = \\tan(\\pi f / f_s) / \\tan(\\pi f_d / f_s).

After ``p`` passes the amplitude is ``|H|^p``; asking for ``|H(f_c)|^p =
2^{-1/2}`` (-3 dB) gives ``1 + r^{2n} = 2^{1/p}``, i.e.

.. math:: r = C = (2^{1/p} - 1)^{1/(2n)},\\qquad
          f_d = \\frac{f_s}{\\pi}\\arctan\\!\\left(\\frac{\\tan(\\pi f_c/f_s)}{C}\\right).

For ``p = 2`` and ``n = 2``, ``C = 0.802`` (Winter's correction factor). The
pre-warped form (rather than ``f_d = f_c / C``) is exact at any ``f_c / f_s``
and always gives ``f_d < f_s / 2``. ``scipy.signal.butter`` pre-warps so that
its single-pass -3 dB point is exactly at the ``Wn`` it is given, so ``f_d``
is passed to it directly.
"""

from __future__ import annotations

import math
import numbers
import warnings

import numpy as np
from scipy import signal

from .sampling import check_fps, finite_runs

__all__ = ["butterworth", "butterworth_sos", "dual_pass_correction"]

_PADTYPES = {"odd": "odd", "reflect": "even", "constant": "constant", None: None}


def _check_order(order) -> int:
    if isinstance(order, bool) or not isinstance(order, numbers.Integral) or order < 1:
        raise ValueError(f"order: expected a positive integer filter order, got {order!r}")
    return int(order)


def dual_pass_correction(order: int, *, n_passes: int = 2) -> float:
    """The cut-off correction factor ``C`` for a Butterworth applied ``n_passes`` times.

    Parameters
    ----------
    order : int
        Order of the filter in one pass.
    n_passes : int
        How many times the filter is applied (2 for forward-backward).

    Returns
    -------
    float
        ``C = (2**(1/n_passes) - 1) ** (1/(2*order))``; the single pass is
        designed where ``tan(pi f_d / fs) = tan(pi f_c / fs) / C``.

    Examples
    --------
    >>> round(dual_pass_correction(2), 4)
    0.8022
    >>> dual_pass_correction(3, n_passes=1)
    1.0
    """
    order = _check_order(order)
    if isinstance(n_passes, bool) or not isinstance(n_passes, numbers.Integral) or n_passes < 1:
        raise ValueError(f"n_passes: expected a positive integer, got {n_passes!r}")
    return float((2.0 ** (1.0 / n_passes) - 1.0) ** (1.0 / (2.0 * order)))


def butterworth_sos(*, fps: float, cutoff_hz: float, order: int = 2) -> np.ndarray:
    """Second-order sections of the single pass used by :func:`butterworth`.

    The single pass is designed at the corrected cut-off (see the module
    docstring), so that running it forward and backward puts the -3 dB point
    at ``cutoff_hz``.

    Parameters
    ----------
    fps : float, Hz
        Sampling rate (frames per second).
    cutoff_hz : float, Hz
        Cut-off of the double (forward-backward) pass; ``0 < cutoff_hz <
        fps / 2``.
    order : int
        Order of one pass (the zero-lag result has twice this order).

    Returns
    -------
    (ceil(order / 2), 6) float
        ``sos`` for ``scipy.signal.sosfilt`` / ``sosfiltfilt``.

    Examples
    --------
    >>> sos = butterworth_sos(fps=100.0, cutoff_hz=6.0)
    >>> _, h = signal.freqz_sos(sos, worN=[6.0], fs=100.0)
    >>> round(float(abs(h[0]) ** 2), 6)  # amplitude of the double pass at the cut-off
    0.707107
    """
    fps = check_fps(fps)
    order = _check_order(order)
    nyquist_hz = fps / 2.0
    if (
        isinstance(cutoff_hz, bool)
        or not isinstance(cutoff_hz, numbers.Real)
        or not math.isfinite(cutoff_hz)
        or not 0.0 < cutoff_hz < nyquist_hz
    ):
        raise ValueError(
            f"cutoff_hz: expected a number between 0 and the Nyquist frequency fps/2 = "
            f"{nyquist_hz:g} Hz (exclusive), got {cutoff_hz!r}"
        )
    c = dual_pass_correction(order, n_passes=2)
    design_hz = fps / math.pi * math.atan(math.tan(math.pi * cutoff_hz / fps) / c)
    return signal.butter(order, design_hz, btype="low", output="sos", fs=fps)


def butterworth(
    x,
    *,
    fps: float,
    cutoff_hz: float,
    order: int = 2,
    padding: str | None = "odd",
    pad_frames: int | None = None,
    short_runs: str = "nan",
) -> np.ndarray:
    """Zero-lag low-pass Butterworth filter along the time axis.

    The filter of order ``order`` is run forward and backward
    (``scipy.signal.sosfiltfilt``): no phase lag, twice the order, and the
    single pass is designed at a corrected cut-off so that the double pass
    attenuates by -3 dB (amplitude 1/sqrt(2)) exactly at ``cutoff_hz`` (see the
    module docstring for the derivation). DC gain is 1.

    Each column (each landmark coordinate) is filtered separately, and each
    contiguous run of finite samples in it is filtered on its own, padded at
    both of its ends. NaN samples stay NaN (so do infinities, which become
    NaN); gaps are **never filled** here (gap filling is a separate step,
    done before filtering if wanted).

    Parameters
    ----------
    x : (T, ...) float
        Samples, time on axis 0, any unit (the result has the same unit).
        NaN means missing.
    fps : float, Hz
        Sampling rate (frames per second). No default.
    cutoff_hz : float, Hz
        -3 dB frequency of the zero-lag result; ``0 < cutoff_hz < fps / 2``.
    order : int
        Order of one pass; the default 2 gives the usual fourth-order zero-lag
        Butterworth of biomechanics (Winter).
    padding : {"odd", "reflect", "constant", None}
        How each run is extended at its ends before filtering, to limit the
        start-up transients: ``"odd"`` point-reflects about the end sample
        (``2 x[0] - x[k]``; keeps position and slope, the usual choice),
        ``"reflect"`` mirrors (``x[k]``; keeps position, zero slope),
        ``"constant"`` repeats the end sample, ``None`` does not pad.
    pad_frames : int, optional
        Frames of padding at each end of a run. Default: one period of the
        cut-off, ``ceil(fps / cutoff_hz)``, but at least scipy's default
        ``3 * (2 * n_sections + 1)``. A run of ``L`` frames is padded with at
        most ``L - 1`` frames.
    short_runs : {"nan", "keep"}
        What happens to runs of fewer than ``3 * (2 * n_sections + 1) + 1``
        finite frames (10 for ``order`` 1 or 2, 16 for 3 or 4), which are too
        short to filter meaningfully: ``"nan"`` (default) sets them to NaN,
        ``"keep"`` leaves them unfiltered. Either way a ``RuntimeWarning``
        says how many samples were affected.

    Returns
    -------
    (T, ...) float
        The filtered samples, a new array (``x`` is not modified).

    Raises
    ------
    ValueError
        ``x`` empty or zero-dimensional, or a parameter out of range.
    TypeError
        ``x`` not real-valued numbers.

    Warns
    -----
    RuntimeWarning
        Some finite runs were too short to filter (see ``short_runs``).

    Examples
    --------
    A slow sinusoid passes unchanged, with no lag; noise is removed (away from
    the ends: ``"odd"`` padding pins each end to its raw sample, noise included):

    >>> fps = 100.0
    >>> t_s = np.arange(500) / fps
    >>> clean = np.sin(2 * np.pi * 1.0 * t_s)
    >>> noisy = clean + 0.01 * np.cos(2 * np.pi * 40.0 * t_s)
    >>> y = butterworth(noisy, fps=fps, cutoff_hz=6.0)
    >>> bool(np.max(np.abs(y - clean)[50:-50]) < 1e-3)
    True

    NaN gaps stay NaN, and each side is filtered on its own:

    >>> x = np.ones((40, 2))
    >>> x[15:18, 0] = np.nan
    >>> y = butterworth(x, fps=fps, cutoff_hz=6.0)
    >>> np.isnan(y[:, 0]).sum().item(), np.allclose(y[~np.isnan(y)], 1.0)
    (3, True)
    """
    sos = butterworth_sos(fps=fps, cutoff_hz=cutoff_hz, order=order)
    fps = float(fps)
    if padding not in _PADTYPES:
        raise ValueError(
            f"padding: expected one of 'odd', 'reflect', 'constant' or None, got {padding!r}"
        )
    padtype = _PADTYPES[padding]
    if short_runs not in ("nan", "keep"):
        raise ValueError(f"short_runs: expected 'nan' or 'keep', got {short_runs!r}")
    n_sections = sos.shape[0]
    min_run = 3 * (2 * n_sections + 1) + 1
    if pad_frames is None:
        pad = max(min_run - 1, math.ceil(fps / float(cutoff_hz)))
    else:
        if isinstance(pad_frames, bool) or not isinstance(pad_frames, numbers.Integral) or pad_frames < 0:
            raise ValueError(f"pad_frames: expected a non-negative integer or None, got {pad_frames!r}")
        pad = int(pad_frames)
    if padtype is None:
        pad = 0

    arr = np.asarray(x)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"x: expected real numbers, got an array of dtype {arr.dtype}")
    if arr.ndim == 0 or arr.shape[0] == 0:
        raise ValueError(f"x: expected an array of shape (T, ...) with T >= 1, got shape {arr.shape}")
    arr = arr.astype(float)  # always a copy: the input is never modified
    shape = arr.shape
    flat = arr.reshape(shape[0], -1)
    out = np.full_like(flat, np.nan)
    finite = np.isfinite(flat)

    def run_filter(block: np.ndarray) -> np.ndarray:
        length = block.shape[0]
        padlen = min(pad, length - 1)
        return signal.sosfiltfilt(sos, block, axis=0, padtype=padtype, padlen=padlen if padtype else 0)

    n_short = 0
    all_finite = finite.all(axis=0)
    if shape[0] >= min_run and all_finite.any():
        out[:, all_finite] = run_filter(flat[:, all_finite])
    elif all_finite.any():
        n_short += int(all_finite.sum()) * shape[0]
        if short_runs == "keep":
            out[:, all_finite] = flat[:, all_finite]
    for col in np.flatnonzero(~all_finite):
        for start, stop in finite_runs(finite[:, col]):
            if stop - start >= min_run:
                out[start:stop, col] = run_filter(flat[start:stop, col])
            else:
                n_short += stop - start
                if short_runs == "keep":
                    out[start:stop, col] = flat[start:stop, col]
    if n_short:
        what = "left unfiltered" if short_runs == "keep" else "set to NaN"
        warnings.warn(
            f"butterworth: {n_short} finite sample(s) lie in runs shorter than {min_run} frames, "
            f"too short to filter; they were {what} (short_runs={short_runs!r})",
            RuntimeWarning,
            stacklevel=2,
        )
    return out.reshape(shape)
