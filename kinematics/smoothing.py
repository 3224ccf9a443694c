"""One entry point for every smoother: :func:`smooth` and the Butterworth variant.

=================  ==========================================================  ======================
``method``         what                                                        derivatives
=================  ==========================================================  ======================
``"butterworth"``  zero-lag double 2nd-order Butterworth at ``cutoff_hz``      central differences
``"auto"``         the same, cut-off per column by Winter's residual analysis  central differences
``"gram"``         Gram / Savitzky-Golay, ``window``, ``polyorder``            the local polynomial's
``"spline"``       cubic smoothing spline, ``lam`` or GCV                      the spline's (analytic)
``"quintic"``      quintic smoothing spline (3rd-derivative penalty), GCV      the spline's (analytic)
``"reinsch"``      Reinsch's cubic spline with residual sum ``s``              the spline's (analytic)
=================  ==========================================================  ======================

All work on ``(T, ...)`` arrays (2-D tracks ``(T, K, 2)`` per camera before
triangulation, or 3-D ``(T, K, 3)`` after), each finite run of each column
on its own, and return a :class:`Smoothed`.
"""

from __future__ import annotations

import warnings

import numpy as np

from .sampling import as_real_array, check_fps, map_runs
from .filters import butterworth
from .gram import gram_smooth
from .residual import residual_analysis
from .smoothed import Smoothed
from .splines import reinsch_spline, smoothing_spline

__all__ = ["SMOOTHERS", "butterworth_smooth", "smooth"]

SMOOTHERS = ("butterworth", "auto", "gram", "spline", "quintic", "reinsch")


def _differences(block: np.ndarray, fps: float):
    """Second-order central differences, one-sided at the run's ends (3 frames or more)."""
    v = np.gradient(block, 1.0 / fps, axis=0, edge_order=2)
    if block.shape[0] >= 4:
        a = np.empty_like(block)
        f2 = fps * fps
        a[1:-1] = (block[2:] - 2.0 * block[1:-1] + block[:-2]) * f2
        a[0] = (2.0 * block[0] - 5.0 * block[1] + 4.0 * block[2] - block[3]) * f2
        a[-1] = (2.0 * block[-1] - 5.0 * block[-2] + 4.0 * block[-3] - block[-4]) * f2
    else:
        a = np.full_like(block, np.nan)
    return v, a


def butterworth_smooth(x, *, fps: float, cutoff_hz, order: int = 2, padding: str | None = "odd") -> Smoothed:
    """Zero-lag Butterworth (see :func:`butterworth`) with finite-difference derivatives.

    Parameters
    ----------
    x : (T, ...) float
        Samples, time on axis 0; NaN missing.
    fps : float, Hz
    cutoff_hz : float or array of shape ``x.shape[1:]``, Hz
        -3 dB frequency of the double pass, one for all columns or one per
        column (as :func:`residual_analysis` returns).
    order : int
        Order of one pass.
    padding : {"odd", "reflect", "constant", None}

    Returns
    -------
    Smoothed
        Velocities and accelerations by second-order central differences of
        the filtered values within each finite run (one-sided at run ends).

    Examples
    --------
    >>> t_s = np.arange(100) / 100.0
    >>> s = butterworth_smooth(np.sin(2 * np.pi * t_s), fps=100.0, cutoff_hz=8.0)
    >>> bool(np.allclose(s.velocity[10:-10], 2 * np.pi * np.cos(2 * np.pi * t_s[10:-10]), atol=5e-3))
    True
    """
    fps = check_fps(fps)
    arr = as_real_array(x)
    cut = np.asarray(cutoff_hz, dtype=float)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        if cut.ndim == 0:
            filtered = butterworth(arr, fps=fps, cutoff_hz=float(cut), order=order, padding=padding)
        else:
            if cut.shape != arr.shape[1:]:
                raise ValueError(f"cutoff_hz: expected a number or an array of shape {arr.shape[1:]}, got {cut.shape}")
            flat = arr.reshape(arr.shape[0], -1)
            cflat = cut.ravel()
            out = np.full_like(flat, np.nan)
            for c in np.unique(cflat[np.isfinite(cflat)]):
                cols = cflat == c
                out[:, cols] = butterworth(flat[:, cols], fps=fps, cutoff_hz=float(c), order=order, padding=padding)
            filtered = out.reshape(arr.shape)
    n_short_msgs = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    for w in n_short_msgs:
        warnings.warn(str(w.message), RuntimeWarning, stacklevel=2)
    (vel, acc), _ = map_runs(filtered, lambda b, cols: _differences(b, fps), n_out=2, min_len=3)
    params = {"cutoff_hz": cut.tolist(), "order": order,
              "column_params": np.broadcast_to(cut, arr.shape[1:]).copy()}
    n_short = int(np.isfinite(arr).sum() - np.isfinite(filtered).sum())
    return Smoothed(filtered, vel, acc, "butterworth", params, n_short)


def smooth(x, *, fps: float, method: str = "butterworth", **options) -> Smoothed:
    """Smooth samples and differentiate them, by the named method.

    Parameters
    ----------
    x : (T, ...) float
        Samples, time on axis 0 (e.g. ``(T, K, 3)`` m or ``(T, K, 2)`` px).
    fps : float, Hz
    method : str
        One of :data:`SMOOTHERS` (table in the module docstring).
    **options
        ``cutoff_hz``, ``order`` (butterworth); ``order``, ``freqs_hz``,
        ``tail_hz`` (auto); ``window``, ``polyorder`` (gram); ``lam``,
        ``gamma`` (spline, quintic); ``s`` (reinsch).

    Returns
    -------
    Smoothed

    Examples
    --------
    >>> t_s = np.arange(60) / 50.0
    >>> x = np.c_[t_s**2, 1 - t_s]
    >>> [bool(np.allclose(smooth(x, fps=50.0, method=m).acceleration[:, 0], 2.0, atol=1e-6))
    ...  for m in ("gram", "quintic")]
    [True, True]
    """
    if method not in SMOOTHERS:
        raise ValueError(f"method: expected one of {', '.join(SMOOTHERS)}, got {method!r}")
    allowed = {
        "butterworth": {"cutoff_hz", "order", "padding"},
        "auto": {"order", "freqs_hz", "tail_hz", "padding"},
        "gram": {"window", "polyorder"},
        "spline": {"lam", "gamma"},
        "quintic": {"lam", "gamma"},
        "reinsch": {"s"},
    }[method]
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise ValueError(f"options: {unknown} do not apply to method {method!r} (it takes {sorted(allowed)})")
    if method == "butterworth":
        if "cutoff_hz" not in options:
            raise ValueError("cutoff_hz: method 'butterworth' needs a cut-off in Hz")
        return butterworth_smooth(x, fps=fps, **options)
    if method == "auto":
        order = options.get("order", 2)
        ra = residual_analysis(x, fps=fps, freqs_hz=options.get("freqs_hz"), tail_hz=options.get("tail_hz"), order=order)
        cut = np.where(np.isfinite(ra.cutoff_hz), ra.cutoff_hz, np.nanmedian(ra.cutoff_hz) if np.isfinite(ra.cutoff_hz).any() else np.nan)
        s = butterworth_smooth(x, fps=fps, cutoff_hz=cut, order=order, padding=options.get("padding", "odd"))
        return Smoothed(s.position, s.velocity, s.acceleration, "auto", {**s.params, "noise_rms": ra.noise_rms.tolist()}, s.n_short)
    if method == "gram":
        return gram_smooth(x, fps=fps, **options)
    if method == "spline":
        return smoothing_spline(x, fps=fps, order=2, **options)
    if method == "quintic":
        return smoothing_spline(x, fps=fps, order=3, **options)
    return reinsch_spline(x, fps=fps, **options)
