"""Smoothing splines: Reinsch's spline for a given S, and GCV-chosen splines.

For samples ``y_i`` at frames ``i = 0..n-1`` the smoothing spline of order
``m`` minimises

.. math:: \\sum_i (y_i - f(i))^2 + \\lambda \\int (f^{(m)}(t))^2\\,dt .

Its minimiser is a natural spline of degree ``2m - 1`` with knots at the
samples: ``m = 2`` the cubic (Reinsch 1967; ``scipy.interpolate.
make_smoothing_spline``), ``m = 3`` the quintic, whose penalty on the third
derivative leaves accelerations less biased (Woltring 1986). We solve it in
the B-spline basis of degree ``2m - 1`` on those knots (the natural spline
lies in that space, so the minimiser there is the same), with the exact
penalty matrix ``P = int B^{(m)} B^{(m)T}`` by Gauss-Legendre quadrature.

With ``Q = B^T B`` and the generalised eigenproblem ``P v = mu (Q + P) v``
(``V^T (Q + P) V = I``), the fit for *every* ``lambda`` is diagonal
(Demmler-Reinsch): ``c = V diag(1 / (1 - mu + lambda mu)) V^T B^T y``, and
the trace of the hat matrix is ``sum_i |B v_i|^2 / (1 - mu_i + lambda mu_i)``.
This makes the two ways of choosing ``lambda`` cheap:

* Reinsch's ``S``: the paper's ``S = sum (f_i - fbar_i)^2``, the residual
  sum of squares the fit may have; ``lambda`` is found by root finding
  (the residual grows monotonically with ``lambda``).
* Generalised cross-validation (Craven and Wahba 1979): minimise
  ``GCV(lambda) = n RSS / (n - tr H)^2``, per column.

Derivatives are the spline's own (analytic), scaled to per second by ``fps``.
"""

from __future__ import annotations

import functools
import math
import numbers
import warnings

import numpy as np
from scipy import linalg, optimize
from scipy.interpolate import BSpline

from .sampling import as_real_array, check_fps, map_runs
from .smoothed import Smoothed

__all__ = ["smoothing_spline", "reinsch_spline"]

_LOG_LAM_RANGE = (-8.0, 14.0)  # lambda in frames^(2m - 1) units


#: Quadrature points evaluated at once when the penalty matrix is built.
_CHUNK = 512


class _Basis:
    """The Demmler-Reinsch decomposition for ``n`` equally spaced samples and order ``m``."""

    def __init__(self, n: int, m: int):
        k = 2 * m - 1
        x = np.arange(n, dtype=float)
        self.n, self.m, self.k, self.x = n, m, k, x
        self.t = np.r_[[x[0]] * (k + 1), x[1:-1], [x[-1]] * (k + 1)]
        nb = len(self.t) - k - 1
        basis = BSpline(self.t, np.eye(nb), k)
        B = basis(x)  # (n, nb)
        gx, gw = np.polynomial.legendre.leggauss(k - m + 1)
        xq = (x[:-1, None] + 0.5 * (gx[None, :] + 1.0)).ravel()
        wq = np.tile(0.5 * gw, n - 1)
        deriv = basis.derivative(m)
        del basis
        P = np.zeros((nb, nb))
        for i in range(0, xq.size, _CHUNK):  # the (nq, nb) derivative matrix a chunk at a time: memory in nb^2
            D = deriv(xq[i:i + _CHUNK])
            P += D.T @ (D * wq[i:i + _CHUNK, None])
        del deriv  # its (nb, nb) coefficients are not needed during the eigendecomposition
        P = 0.5 * (P + P.T)
        mu, V = linalg.eigh(P, B.T @ B + P, driver="gvd", overwrite_a=True, overwrite_b=True)
        self.mu = np.clip(mu, 0.0, 1.0)
        self.V = V
        self.U = B @ V  # (n, nb)
        self.u2 = np.sum(self.U**2, axis=0)

    def gain(self, lam) -> np.ndarray:
        lam = np.asarray(lam, dtype=float)
        return 1.0 / (1.0 - self.mu + lam[..., None] * self.mu)

    def trace(self, lam) -> np.ndarray:
        return np.sum(self.u2 * self.gain(lam), axis=-1)

    def rss(self, z: np.ndarray, y: np.ndarray, lam: float) -> np.ndarray:
        fit = self.U @ (z * self.gain(lam)[:, None])
        return np.sum((y - fit) ** 2, axis=0)

    def spline(self, z: np.ndarray, lam) -> BSpline:
        lam = np.broadcast_to(np.asarray(lam, dtype=float), (z.shape[1],))
        coef = self.V @ (z * self.gain(lam).T)
        return BSpline(self.t, coef, self.k)


@functools.lru_cache(maxsize=8)
def _cached_basis(n: int, m: int) -> _Basis:
    """A pure function of ``(n, m)``: cached, so repeated fits of one run length share it."""
    return _Basis(n, m)


def spline_basis(n: int, m: int) -> _Basis:
    """The decomposition for a run of ``n`` frames; the last 8 of up to 512 frames, or of ``WINDOW_FRAMES``, are cached.

    The coordinates of one landmark share their runs, so they are fitted one
    after another with one decomposition; a larger cache grew with the
    number of distinct run lengths, i.e. with the trial's length. Every
    window of a long run has ``WINDOW_FRAMES`` frames (16 MB at 1024), so that one
    is kept too.
    """
    return _cached_basis(n, m) if n <= 512 or n == WINDOW_FRAMES else _Basis(n, m)


def _check_order(m) -> int:
    if isinstance(m, bool) or m not in (2, 3):
        raise ValueError(f"order: expected 2 (cubic spline) or 3 (quintic spline), got {m!r}")
    return int(m)


def _derivatives(basis: _Basis, z: np.ndarray, lam, fps: float):
    spl = basis.spline(z, lam)
    x = basis.x
    return spl(x), spl.derivative(1)(x) * fps, spl.derivative(2)(x) * fps**2


def _gcv_lambda(basis: _Basis, z: np.ndarray, y: np.ndarray, gamma: float = 1.0) -> np.ndarray:
    n = basis.n
    grid = np.linspace(*_LOG_LAM_RANGE, 89)
    gains = basis.gain(10.0**grid)  # (G, nb)
    tr = gains @ basis.u2  # (G,)
    scores = np.empty((grid.size, y.shape[1]))
    for g in range(grid.size):
        fit = basis.U @ (z * gains[g][:, None])
        scores[g] = n * np.sum((y - fit) ** 2, axis=0) / np.maximum(n - gamma * tr[g], 1e-12) ** 2
    best = np.argmin(scores, axis=0)
    lam = np.empty(y.shape[1])
    step = grid[1] - grid[0]
    for j in range(y.shape[1]):
        lo = grid[max(best[j] - 1, 0)]
        hi = grid[min(best[j] + 1, grid.size - 1)]
        if hi - lo < step:  # minimum at the edge of the grid
            lam[j] = 10.0 ** grid[best[j]]
            continue
        zj, yj = z[:, j : j + 1], y[:, j : j + 1]

        def score(loglam):
            lv = 10.0**loglam
            return n * basis.rss(zj, yj, lv)[0] / max(n - gamma * float(basis.trace(lv)), 1e-12) ** 2

        res = optimize.minimize_scalar(score, bounds=(lo, hi), method="bounded", options={"xatol": 1e-4})
        lam[j] = 10.0 ** res.x
    return lam


#: Runs longer than this many frames are fitted in windows of this length overlapping by ``_OVERLAP``
#: (the decomposition costs n^2 memory and n^3 time); see :func:`_windowed`.
#: Frames of one window of a long run (splines longer than this are fitted window by window).
WINDOW_FRAMES, _OVERLAP = 1024, 256


def _windowed(fit, block: np.ndarray, cols):
    """``fit(block, cols)`` on a long run in overlapping windows, blended linearly across each overlap.

    A smoothing spline's response decays within tens of frames (below 1e-11
    of its peak at 64 frames for the cubic at GCV ``lambda``s of 1 mm
    noise, 2e-12 at 128 frames for the quintic), so a window's ends change
    the fit only near them; the blend gives a window no weight within 64
    frames of its ends and ramps linearly over the next 128. Each window
    chooses its own ``lambda`` by GCV.
    """
    n = block.shape[0]
    if n <= WINDOW_FRAMES:
        return fit(block, cols)
    step = WINDOW_FRAMES - _OVERLAP
    starts = list(range(0, n - WINDOW_FRAMES, step)) + [n - WINDOW_FRAMES]
    outs = [np.zeros(block.shape) for _ in range(3)]
    weight = np.zeros(n)
    for a in starts:
        w = np.ones(WINDOW_FRAMES)
        margin = _OVERLAP // 4  # no weight within a quarter overlap of a window's end, then a linear ramp
        ramp = np.clip((np.arange(_OVERLAP) + 0.5 - margin) / (_OVERLAP - 2 * margin), 0.0, 1.0)
        if a > 0:
            w[:_OVERLAP] = ramp
        if a + WINDOW_FRAMES < n:
            w[-_OVERLAP:] = ramp[::-1]
        for o, r in zip(outs, fit(block[a:a + WINDOW_FRAMES], cols)):
            o[a:a + WINDOW_FRAMES] += w[:, None] * r
        weight[a:a + WINDOW_FRAMES] += w
    return tuple(o / weight[:, None] for o in outs)


def smoothing_spline(x, *, fps: float, order: int = 2, lam: float | None = None, gamma: float = 1.0) -> Smoothed:
    """Smoothing spline of order ``m`` (cubic 2, quintic 3), ``lambda`` given or by GCV.

    Parameters
    ----------
    x : (T, ...) float
        Equally spaced samples, time on axis 0; NaN missing (each finite run
        of each column is fitted on its own).
    fps : float, Hz
        Sampling rate.
    order : {2, 3}
        Penalty on the ``order``-th derivative: 2 gives the cubic smoothing
        spline, 3 the quintic (better for accelerations).
    lam : float, optional
        Smoothing parameter ``lambda`` in frame units (``t`` counted in
        frames); ``None`` chooses it per column and run by generalised
        cross-validation.
    gamma : float
        GCV's cost per degree of freedom: ``GCV = n RSS / (n - gamma tr H)^2``.
        1 is the classic criterion; ``gamma = 1.4`` (Kim and Gu 2004,
        after Cummins, Filloon and Nychka 2001) counters GCV's known
        tendency to undersmooth, which matters most for derivatives.

    Returns
    -------
    Smoothed
        ``params["lam"]`` holds the ``lambda`` of each fit (a list). Runs
        shorter than ``order + 2`` frames stay NaN (RuntimeWarning). Runs
        longer than 1024 frames are fitted in overlapping windows of 1024,
        each with its own ``lambda`` (memory and time stay bounded).

    Examples
    --------
    A cubic spline reproduces a straight line for any ``lambda``:

    >>> t = np.arange(20) / 10.0
    >>> s = smoothing_spline(1.0 + 2.0 * t, fps=10.0, lam=5.0)
    >>> bool(np.allclose(s.position, 1.0 + 2.0 * t)), bool(np.allclose(s.velocity, 2.0))
    (True, True)
    """
    fps = check_fps(fps)
    m = _check_order(order)
    if isinstance(gamma, bool) or not isinstance(gamma, numbers.Real) or not (math.isfinite(gamma) and gamma > 0):
        raise ValueError(f"gamma: expected a positive number (1 classic GCV, 1.4 modified), got {gamma!r}")
    if lam is not None and (
        isinstance(lam, bool) or not isinstance(lam, numbers.Real) or not math.isfinite(lam) or lam <= 0
    ):
        raise ValueError(f"lam: expected a positive finite smoothing parameter or None (GCV), got {lam!r}")
    arr = as_real_array(x)
    used: list[float] = []
    per_col = np.full(int(np.prod(arr.shape[1:], dtype=int)), np.nan)
    longest = np.zeros(per_col.shape, dtype=int)

    def fit(block: np.ndarray, cols):
        n = block.shape[0]
        basis = spline_basis(n, m)
        z = basis.U.T @ block
        lv = np.full(block.shape[1], float(lam)) if lam is not None else _gcv_lambda(basis, z, block, gamma)
        used.extend(lv.tolist())
        take = n > longest[cols]
        per_col[cols[take]], longest[cols[take]] = lv[take], n
        return _derivatives(basis, z, lv, fps)

    (pos, vel, acc), n_short = map_runs(arr, lambda block, cols: _windowed(fit, block, cols), n_out=3, min_len=m + 2)
    if n_short:
        warnings.warn(
            f"smoothing_spline: {n_short} finite sample(s) lie in runs shorter than {m + 2} frames; "
            "they were set to NaN",
            RuntimeWarning,
            stacklevel=2,
        )
    method = "spline" if m == 2 else "quintic spline"
    params = {"order": m, "lam": used, "gcv": lam is None, "gamma": float(gamma), "column_params": per_col.reshape(arr.shape[1:])}
    return Smoothed(pos, vel, acc, method, params, n_short)


def reinsch_spline(x, *, fps: float, s: float, order: int = 2) -> Smoothed:
    """Reinsch's smoothing spline: the smoothest spline with ``sum (f_i - y_i)^2 <= S``.

    Parameters
    ----------
    x : (T, ...) float
        Equally spaced samples, time on axis 0; NaN missing.
    fps : float, Hz
        Sampling rate.
    s : float
        The paper's ``S``: allowed residual sum of squares **per column and
        run**, in the squared unit of ``x`` (e.g. ``n * sigma**2`` for noise
        of standard deviation ``sigma``). ``S = 0`` interpolates; an ``S``
        at least the residual of the least-squares polynomial of degree
        ``order - 1`` (a straight line for the cubic) gives that polynomial.
    order : {2, 3}
        2 for Reinsch's cubic spline, 3 for the quintic.

    Returns
    -------
    Smoothed
        ``params["lam"]`` holds the ``lambda`` found for each fit.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> y = np.sin(np.arange(50) / 8.0) + rng.normal(0, 0.05, 50)
    >>> sm = reinsch_spline(y, fps=100.0, s=50 * 0.05**2)
    >>> round(float(np.sum((sm.position - y) ** 2)), 6) == round(50 * 0.05**2, 6)
    True
    """
    fps = check_fps(fps)
    m = _check_order(order)
    if isinstance(s, bool) or not isinstance(s, numbers.Real) or not math.isfinite(s) or s < 0:
        raise ValueError(f"s: expected a residual sum of squares >= 0, got {s!r}")
    arr = as_real_array(x)
    used: list[float] = []
    per_col = np.full(int(np.prod(arr.shape[1:], dtype=int)), np.nan)
    longest = np.zeros(per_col.shape, dtype=int)
    lo_log, hi_log = _LOG_LAM_RANGE[0], _LOG_LAM_RANGE[1] + 6.0

    def run(block: np.ndarray, cols):
        n = block.shape[0]
        basis = spline_basis(n, m)
        z = basis.U.T @ block
        lv = np.empty(block.shape[1])
        for j in range(block.shape[1]):
            zj, yj = z[:, j : j + 1], block[:, j : j + 1]

            def excess(loglam):
                return basis.rss(zj, yj, 10.0**loglam)[0] - s

            if excess(lo_log) >= 0:
                lv[j] = 10.0**lo_log
            elif excess(hi_log) <= 0:
                lv[j] = 10.0**hi_log
            else:
                lv[j] = 10.0 ** optimize.brentq(excess, lo_log, hi_log, xtol=1e-10)
        used.extend(lv.tolist())
        take = n > longest[cols]
        per_col[cols[take]], longest[cols[take]] = lv[take], n
        return _derivatives(basis, z, lv, fps)

    (pos, vel, acc), n_short = map_runs(arr, run, n_out=3, min_len=m + 2)
    if n_short:
        warnings.warn(
            f"reinsch_spline: {n_short} finite sample(s) lie in runs shorter than {m + 2} frames; "
            "they were set to NaN",
            RuntimeWarning,
            stacklevel=2,
        )
    params = {"order": m, "s": float(s), "lam": used, "column_params": per_col.reshape(arr.shape[1:])}
    return Smoothed(pos, vel, acc, "reinsch", params, n_short)
