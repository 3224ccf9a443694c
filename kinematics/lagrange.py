"""The paper's 3rd-order Lagrange formulas P3, Q3 and their derivatives, derived.

With equidistant nodes ``t_j = t_1 + (j - 1) h`` and ``tau = t - t_1``, the
cubic through four samples is ``sum_j f_j L_j(tau)`` with the Lagrange
basis ``L_j = prod_{m != j} (tau - tau_m) / (tau_j - tau_m)``.

**P3** (nodes ``t1 t2 t3 t4``, ``tau_m = 0, h, 2h, 3h``; for ``t2 <= t <= t3``)::

    P3  = -f1/(6h^3) (tau^3 - 6 tau^2 h + 11 tau h^2 - 6 h^3) + f2/(2h^3) (tau^3 - 5 tau^2 h + 6 tau h^2)
          -f3/(2h^3) (tau^3 - 4 tau^2 h + 3 tau h^2)           + f4/(6h^3) (tau^3 - 3 tau^2 h + 2 tau h^2)
    P3' = -f1/(6h^3) (3 tau^2 - 12 tau h + 11 h^2) + f2/(2h^3) (3 tau^2 - 10 tau h + 6 h^2)
          -f3/(2h^3) (3 tau^2 - 8 tau h + 3 h^2)   + f4/(6h^3) (3 tau^2 - 6 tau h + 2 h^2)
    P3''= [-f1 (tau - 2h) + f2 (3 tau - 5h) - f3 (3 tau - 4h) + f4 (tau - h)] / h^3

The printed P3' has ``2h^2`` in the ``f2`` term: a misprint for ``6h^2``
(the derivative of ``tau^3 - 5 tau^2 h + 6 tau h^2``).

**Q3** (nodes ``t1 t2 t4 t5``, ``t3`` left out; ``tau_m = 0, h, 3h, 4h``)::

    Q3  = -f1/(12h^3) (tau^3 - 8 tau^2 h + 19 tau h^2 - 12 h^3) + f2/(6h^3) (tau^3 - 7 tau^2 h + 12 tau h^2)
          -f4/(6h^3)  (tau^3 - 5 tau^2 h + 4 tau h^2)           + f5/(12h^3) (tau^3 - 4 tau^2 h + 3 tau h^2)

The printed ``f4`` term reads ``tau^3 - 5 tau h^2 + 4 tau h^2``: a misprint
for ``tau^3 - 5 tau^2 h + 4 tau h^2`` (``tau (tau - h)(tau - 4h)``). At the
left-out node ``t3`` (``tau = 2h``)::

    Q3(t3)   = (-f1 + 4 f2 + 4 f4 - f5) / 6
    Q3'(t3)  = (f1 - 8 f2 + 8 f4 - f5) / (12 h)
    Q3''(t3) = (f1 - f2 - f4 + f5) / (3 h^2)

(the first is the gap-filling formula, the second the fourth-order central
difference; the paper prints the third, with ``/3h^2`` meaning ``/(3 h^2)``).
All are exact on cubics. The interpolation error is
``E(t) = f''''(xi) Pi(t) / 24`` with ``Pi(t) = prod_j (t - t_j)``, exact for
quartics (``f'''' = 24``): tested.
"""

from __future__ import annotations


import numpy as np

from .sampling import as_real_array, check_fps
from .smoothed import Smoothed

__all__ = [
    "lagrange_derivative_weights",
    "p3_weights",
    "q3_weights",
    "lagrange_interpolate",
    "q3_derivatives",
]


def _check_deriv(deriv) -> int:
    if isinstance(deriv, bool) or deriv not in (0, 1, 2):
        raise ValueError(f"deriv: expected 0 (value), 1 (velocity) or 2 (acceleration), got {deriv!r}")
    return int(deriv)


def lagrange_derivative_weights(nodes, t, *, deriv: int = 0) -> np.ndarray:
    """Weights of the ``deriv``-th derivative of the interpolating polynomial at ``t``.

    Parameters
    ----------
    nodes : (n,) float
        Distinct abscissae (any unit; weights are per that unit**deriv).
    t : float or (m,) float
    deriv : int
        0, 1 or 2.

    Returns
    -------
    (n,) or (m, n) float

    Examples
    --------
    >>> (12 * lagrange_derivative_weights([-2, -1, 1, 2], 0.0, deriv=1)).round(12).tolist()
    [1.0, -8.0, 8.0, -1.0]
    """
    deriv = _check_deriv(deriv)
    x = np.asarray(nodes, dtype=float)
    if x.ndim != 1 or x.size < 1 or np.unique(x).size != x.size:
        raise ValueError(f"nodes: expected distinct 1-D abscissae, got {nodes!r}")
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    w = np.empty((tt.size, x.size))
    for j in range(x.size):
        others = np.delete(x, j)
        poly = np.polynomial.Polynomial.fromroots(others) / np.prod(x[j] - others)
        w[:, j] = poly.deriv(deriv)(tt) if deriv else poly(tt)
    return w[0] if np.ndim(t) == 0 else w


def p3_weights(tau, *, deriv: int = 0, h: float = 1.0) -> np.ndarray:
    """The paper's P3 (nodes ``0, h, 2h, 3h``) weights of ``f1..f4`` at ``tau``, corrected.

    Parameters
    ----------
    tau : float or (m,) float
        ``t - t1``, in the unit of ``h``.
    deriv : {0, 1, 2}
    h : float
        Node spacing (``1 / fps`` for seconds).

    Returns
    -------
    (4,) or (m, 4) float

    Examples
    --------
    >>> p3_weights(1.5).tolist()                 # midway between t2 and t3
    [-0.0625, 0.5625, 0.5625, -0.0625]
    """
    deriv = _check_deriv(deriv)
    s = np.atleast_1d(np.asarray(tau, dtype=float))
    h = float(h)
    h3 = h**3
    if deriv == 0:
        w = np.stack([
            -(s**3 - 6 * s**2 * h + 11 * s * h**2 - 6 * h3) / (6 * h3),
            (s**3 - 5 * s**2 * h + 6 * s * h**2) / (2 * h3),
            -(s**3 - 4 * s**2 * h + 3 * s * h**2) / (2 * h3),
            (s**3 - 3 * s**2 * h + 2 * s * h**2) / (6 * h3),
        ], axis=-1)
    elif deriv == 1:
        w = np.stack([
            -(3 * s**2 - 12 * s * h + 11 * h**2) / (6 * h3),
            (3 * s**2 - 10 * s * h + 6 * h**2) / (2 * h3),
            -(3 * s**2 - 8 * s * h + 3 * h**2) / (2 * h3),
            (3 * s**2 - 6 * s * h + 2 * h**2) / (6 * h3),
        ], axis=-1)
    else:
        w = np.stack([-(s - 2 * h), 3 * s - 5 * h, -(3 * s - 4 * h), s - h], axis=-1) / h3
    return w[0] if np.ndim(tau) == 0 else w


def q3_weights(tau, *, deriv: int = 0, h: float = 1.0) -> np.ndarray:
    """The paper's Q3 (nodes ``0, h, 3h, 4h``, ``t3`` left out) weights of ``f1, f2, f4, f5``, corrected.

    Examples
    --------
    >>> (3 * q3_weights(2.0, deriv=2)).round(12).tolist()   # the paper's Q3''(t3)
    [1.0, -1.0, -1.0, 1.0]
    """
    deriv = _check_deriv(deriv)
    s = np.atleast_1d(np.asarray(tau, dtype=float))
    h = float(h)
    h3 = h**3
    if deriv == 0:
        w = np.stack([
            -(s**3 - 8 * s**2 * h + 19 * s * h**2 - 12 * h3) / (12 * h3),
            (s**3 - 7 * s**2 * h + 12 * s * h**2) / (6 * h3),
            -(s**3 - 5 * s**2 * h + 4 * s * h**2) / (6 * h3),
            (s**3 - 4 * s**2 * h + 3 * s * h**2) / (12 * h3),
        ], axis=-1)
    elif deriv == 1:
        w = np.stack([
            -(3 * s**2 - 16 * s * h + 19 * h**2) / (12 * h3),
            (3 * s**2 - 14 * s * h + 12 * h**2) / (6 * h3),
            -(3 * s**2 - 10 * s * h + 4 * h**2) / (6 * h3),
            (3 * s**2 - 8 * s * h + 3 * h**2) / (12 * h3),
        ], axis=-1)
    else:
        w = np.stack([-(6 * s - 16 * h) / 12, (6 * s - 14 * h) / 6, -(6 * s - 10 * h) / 6, (6 * s - 8 * h) / 12], axis=-1) / h3
    return w[0] if np.ndim(tau) == 0 else w


def lagrange_interpolate(x, t_frames, *, fps: float, deriv: int = 0) -> np.ndarray:
    """Value or derivative of a sampled trajectory at any instants, by P3.

    The cubic through the four frames ``i - 1, i, i + 1, i + 2`` around
    ``i <= t < i + 1`` (the paper's P3 with ``t`` between ``t2`` and ``t3``);
    at the first and last interval the four frames at that end are used.

    Parameters
    ----------
    x : (T, ...) float
        Samples at frames ``0..T-1``, time on axis 0 (T >= 4).
    t_frames : (M,) float
        Instants in frames (``t_s * fps``), ``0 <= t <= T - 1``.
    fps : float, Hz
    deriv : {0, 1, 2}
        0 value, 1 per second, 2 per second squared.

    Returns
    -------
    (M, ...) float
        NaN where a node used is NaN.

    Examples
    --------
    >>> t = np.arange(6) / 10.0
    >>> lagrange_interpolate(t**3, [2.5], fps=10.0, deriv=1).round(12).tolist()  # 3 t^2 at 0.25 s
    [0.1875]
    """
    fps = check_fps(fps)
    deriv = _check_deriv(deriv)
    arr = as_real_array(x)
    T = arr.shape[0]
    if T < 4:
        raise ValueError(f"x: expected at least 4 frames for a cubic, got {T}")
    tf = np.atleast_1d(np.asarray(t_frames, dtype=float))
    if tf.ndim != 1 or not np.all(np.isfinite(tf)) or np.any(tf < 0) or np.any(tf > T - 1):
        raise ValueError(f"t_frames: expected instants between frame 0 and {T - 1}, got {t_frames!r}")
    first = np.clip(np.floor(tf).astype(int) - 1, 0, T - 4)  # node t1
    w = p3_weights(tf - first, deriv=deriv) * fps**deriv  # (M, 4)
    nodes = first[:, None] + np.arange(4)  # (M, 4)
    return np.einsum("mj,mj...->m...", w, arr[nodes])


def q3_derivatives(x, *, fps: float) -> Smoothed:
    """Velocity and acceleration at the nodes by the paper's Q3 formulas.

    Interior frames ``2..T-3``: ``Q3'(t3) = (f1 - 8 f2 + 8 f4 - f5) / (12 h)``
    and ``Q3''(t3) = (f1 - f2 - f4 + f5) / (3 h^2)``; the first and last two
    frames use P3 on the four end frames. No smoothing: the position is the
    input. Exact on cubics.

    Parameters
    ----------
    x : (T, ...) float
        Time on axis 0, ``T >= 5``; NaN propagates to every formula touching it.
    fps : float, Hz

    Returns
    -------
    Smoothed

    Examples
    --------
    >>> t = np.arange(8) / 10.0
    >>> d = q3_derivatives(t**3, fps=10.0)
    >>> bool(np.allclose(d.velocity, 3 * t**2)), bool(np.allclose(d.acceleration, 6 * t))
    (True, True)
    """
    fps = check_fps(fps)
    arr = as_real_array(x)
    T = arr.shape[0]
    if T < 5:
        raise ValueError(f"x: expected at least 5 frames for the Q3 formulas, got {T}")
    h = 1.0 / fps
    v = np.empty_like(arr)
    a = np.empty_like(arr)
    v[2:-2] = (arr[:-4] - 8 * arr[1:-3] + 8 * arr[3:-1] - arr[4:]) / (12 * h)
    a[2:-2] = (arr[:-4] - arr[1:-3] - arr[3:-1] + arr[4:]) / (3 * h * h)
    for idx, first, tau in ((0, 0, 0.0), (1, 0, 1.0), (T - 2, T - 4, 2.0), (T - 1, T - 4, 3.0)):
        block = arr[first : first + 4]
        v[idx] = np.tensordot(p3_weights(tau * h, deriv=1, h=h), block, axes=1)
        a[idx] = np.tensordot(p3_weights(tau * h, deriv=2, h=h), block, axes=1)
    return Smoothed(arr, v, a, "q3", {}, 0)
