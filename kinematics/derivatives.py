"""Finite-difference time derivatives of sampled trajectories."""

from __future__ import annotations

import numpy as np

from .sampling import check_fps


__all__ = ["central_difference"]


def central_difference(x, *, fps: float, order: int = 1) -> np.ndarray:
    """First or second time derivative by second-order finite differences.

    Interior frames use the central formulas, the first and last frames the
    one-sided second-order formulas (``h = 1 / fps``):

    ============  =====================================  =========================================
    ``order``     interior ``i``                         first frame
    ============  =====================================  =========================================
    1             ``(x[i+1] - x[i-1]) / (2 h)``          ``(-3 x[0] + 4 x[1] - x[2]) / (2 h)``
    2             ``(x[i+1] - 2 x[i] + x[i-1]) / h**2``  ``(2 x[0] - 5 x[1] + 4 x[2] - x[3]) / h**2``
    ============  =====================================  =========================================

    The last frame uses ``(3 x[-1] - 4 x[-2] + x[-3]) / (2 h)`` and
    ``(2 x[-1] - 5 x[-2] + 4 x[-3] - x[-4]) / h**2``. All are accurate to
    ``O(h**2)`` and exact on polynomials of degree 2 (the second-derivative
    formulas also on degree 3).

    Parameters
    ----------
    x : (T, ...) float
        Samples, time on axis 0 (e.g. ``(T, K, 3)`` positions in m). NaN
        means missing.
    fps : float, Hz
        Sampling rate (frames per second). No default.
    order : {1, 2}
        1 for the velocity, 2 for the acceleration.

    Returns
    -------
    (T, ...) float
        The derivative in units of ``x`` per second (``order`` 1) or per
        second squared (``order`` 2), e.g. m/s or m/s². It is NaN wherever
        ``x`` is missing and wherever the formula's stencil touches a missing
        sample, i.e. next to every gap: gaps are not bridged.

    Raises
    ------
    ValueError
        ``fps`` not positive, ``order`` not 1 or 2, or ``T`` shorter than the
        stencil (3 frames for ``order`` 1, 4 for ``order`` 2).
    TypeError
        ``x`` not real-valued numbers.

    Examples
    --------
    >>> t_s = np.arange(5) / 10.0
    >>> x_m = 3.0 * t_s ** 2          # x'' = 6 m/s², x' = 6 t m/s
    >>> central_difference(x_m, fps=10.0).round(12).tolist()
    [0.0, 0.6, 1.2, 1.8, 2.4]
    >>> central_difference(x_m, fps=10.0, order=2).round(9).tolist()
    [6.0, 6.0, 6.0, 6.0, 6.0]
    """
    fps = check_fps(fps)
    if isinstance(order, bool) or order not in (1, 2):
        raise ValueError(f"order: expected 1 (velocity) or 2 (acceleration), got {order!r}")
    arr = np.asarray(x)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"x: expected real numbers, got an array of dtype {arr.dtype}")
    arr = arr.astype(float)  # a copy; the input is never modified
    need = order + 2
    if arr.ndim == 0 or arr.shape[0] < need:
        raise ValueError(
            f"x: expected an array of shape (T, ...) with T >= {need} frames for order {order}, "
            f"got shape {arr.shape}"
        )
    out = np.empty_like(arr)
    if order == 1:
        out[1:-1] = (arr[2:] - arr[:-2]) * (fps / 2.0)
        out[0] = (-3.0 * arr[0] + 4.0 * arr[1] - arr[2]) * (fps / 2.0)
        out[-1] = (3.0 * arr[-1] - 4.0 * arr[-2] + arr[-3]) * (fps / 2.0)
    else:
        f2 = fps * fps
        out[1:-1] = (arr[2:] - 2.0 * arr[1:-1] + arr[:-2]) * f2
        out[0] = (2.0 * arr[0] - 5.0 * arr[1] + 4.0 * arr[2] - arr[3]) * f2
        out[-1] = (2.0 * arr[-1] - 5.0 * arr[-2] + 4.0 * arr[-3] - arr[-4]) * f2
    # the central first difference skips x[i] itself; a missing sample has no derivative
    out[~np.isfinite(arr)] = np.nan
    return out
