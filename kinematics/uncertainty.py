"""Uncertainty: from 3-D covariances through smoothing, derivatives and any quantity.

Every smoother here is linear in the data once its parameter (cut-off,
``lambda``, window) is fixed, so on a run of ``L`` frames its position,
velocity and acceleration outputs are ``M_d @ x`` for three ``L x L``
matrices ``M_d`` (found by smoothing the identity: column ``i`` is the
response to a unit impulse at frame ``i``). Landmarks are triangulated
independently frame by frame, so with ``Sigma_i`` the 3-D covariance at
frame ``i``,

.. math:: \\mathrm{Cov}(s_{d,a}(t), s_{e,b}(t)) = \\sum_i M^{(a)}_{d,ti}\\,M^{(b)}_{e,ti}\\,\\Sigma_{i,ab}

for outputs ``d, e`` (position, velocity, acceleration) and coordinates
``a, b``. :func:`state_covariance` returns this ``9 x 9`` covariance of
``(position, velocity, acceleration)`` per frame and landmark.

For a derived quantity ``f(x)`` of such states (a speed, an angle, a
radius of curvature) :func:`first_order` applies the first-order law
``var f = g^T Sigma g`` with ``g = df/dx`` by central differences; the
paper's ``delta f = sum E_i |df/dx_i|`` (a worst-case bound for errors
``E_i``) is :func:`worst_case`.
"""

from __future__ import annotations

import warnings

import numpy as np

from .sampling import finite_runs
from .gram import gram_smooth
from .smoothing import butterworth_smooth
from .splines import smoothing_spline

__all__ = ["smoothing_operators", "state_covariance", "first_order", "worst_case"]


def smoothing_operators(n: int, *, fps: float, method: str, param=None, window: int = 5, polyorder: int = 2) -> np.ndarray:
    """The ``(3, n, n)`` matrices of a smoother's position, velocity, acceleration outputs.

    Parameters
    ----------
    n : int
        Run length, frames.
    fps : float, Hz
    method : {"butterworth", "auto", "gram", "spline", "quintic", "reinsch"}
        ``param`` is the cut-off in Hz (butterworth, auto) or ``lambda``
        (spline, reinsch: cubic; quintic).
    param : float
    window, polyorder : int
        For ``"gram"``.

    Examples
    --------
    >>> M = smoothing_operators(20, fps=10.0, method="gram", window=5, polyorder=2)
    >>> x = np.arange(20.0) ** 2
    >>> bool(np.allclose(M[2] @ x, 200.0))          # d2/dt2 of (10 t)^2 = 200
    True
    """
    if method in ("spline", "reinsch", "quintic"):
        direct = _spline_operators(n, fps=fps, order=3 if method == "quintic" else 2, lam=float(param))
        if direct is not None:
            return direct
    eye = np.eye(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if method in ("butterworth", "auto"):
            s = butterworth_smooth(eye, fps=fps, cutoff_hz=float(param))
        elif method == "gram":
            s = gram_smooth(eye, fps=fps, window=window, polyorder=polyorder)
        elif method in ("spline", "reinsch"):
            s = smoothing_spline(eye, fps=fps, order=2, lam=float(param))
        elif method == "quintic":
            s = smoothing_spline(eye, fps=fps, order=3, lam=float(param))
        else:
            raise ValueError(f"method: expected a linear smoother name, got {method!r}")
    return np.stack([s.position, s.velocity, s.acceleration])


def _spline_operators(n: int, *, fps: float, order: int, lam: float):
    """A smoothing spline's ``(3, n, n)`` operators from its Demmler-Reinsch basis, or None to smooth the identity.

    The fit of ``y`` is ``B V diag(g) U^T y`` (:mod:`kinematics.splines`),
    so the operators are ``B^(d) V diag(g) U^T`` times ``fps**d``: three
    ``n x n`` products instead of smoothing ``n`` unit impulses (several
    ``n x n`` arrays more). Runs too short to fit and runs that
    :func:`kinematics.smoothing_spline` fits in windows are left to it.
    """
    from scipy.interpolate import BSpline

    from .splines import WINDOW_FRAMES, spline_basis

    if n < order + 2 or n > WINDOW_FRAMES or not (np.isfinite(lam) and lam > 0):
        return None
    basis = spline_basis(n, order)
    spl = BSpline(basis.t, basis.V * basis.gain(lam)[None, :], basis.k)
    out = np.empty((3, n, n))
    for d in range(3):
        out[d] = (spl(basis.x) if d == 0 else spl.derivative(d)(basis.x)) @ basis.U.T * fps**d
    return out


def state_covariance(cov_m2, *, fps: float, method: str, column_params=None, window: int = 5, polyorder: int = 2,
                     dtype=np.float64) -> np.ndarray:
    """Covariance of smoothed position, velocity and acceleration per frame and landmark.

    Parameters
    ----------
    cov_m2 : (T, K, 3, 3) float, m²
        3-D covariance of each raw point (NaN where missing); independent
        across frames and landmarks.
    fps : float, Hz
    method : str
        The smoother (see :func:`smoothing_operators`).
    column_params : (K, 3) float, optional
        Its parameter per landmark coordinate (``Smoothed.params
        ["column_params"]``: for GCV splines the ``lambda`` of the
        coordinate's longest run, applied to all its runs); not needed for
        ``"gram"``. Data-driven parameters are treated as fixed.
    window, polyorder : int
        For ``"gram"``.
    dtype : numpy float dtype
        Of the result (computed in float64 either way): ``np.float32``
        halves its memory (648 to 324 bytes per frame and landmark) and
        keeps 7 significant digits, plenty for an error bar.

    Returns
    -------
    (T, K, 9, 9) float
        Rows/columns ``(x, y, z, vx, vy, vz, ax, ay, az)`` in m, m/s, m/s²;
        NaN where the point is missing or its run too short.

    Examples
    --------
    >>> cov = np.tile(np.eye(3) * 1e-6, (30, 1, 1, 1))        # 1 mm per axis
    >>> S = state_covariance(cov, fps=100.0, method="gram", window=5, polyorder=2)
    >>> round(float(np.sqrt(S[15, 0, 0, 0]) * 1000), 4)       # sqrt(17/35) mm at the centre
    0.6969
    """
    cov = np.asarray(cov_m2, dtype=float)
    if cov.ndim != 4 or cov.shape[2:] != (3, 3):
        raise ValueError(f"cov_m2: expected shape (T, K, 3, 3), got {cov.shape}")
    T, K = cov.shape[:2]
    dtype = np.dtype(dtype)
    if dtype.kind != "f":
        raise TypeError(f"dtype: expected a float dtype (np.float64 or np.float32), got {dtype}")
    if method != "gram":
        params = np.broadcast_to(np.asarray(column_params, dtype=float), (K, 3))
    out = np.full((T, K, 9, 9), np.nan, dtype=dtype)
    cache: dict = {}  # within one run only: the operators of long runs are large, and lambdas differ

    def local(L: int, param, n_min: int = 0):
        """(ops (3, n, n), h): exact when ``n == L``, else a length-n run whose middle row is the interior's."""
        key = (L, param, n_min)
        if key not in cache:
            if param is not None and not np.isfinite(param):
                n = min(L, max(n_min, _BANDED_FROM))
                cache[key] = (np.full((3, n, n), np.nan), None if n >= L else n // 2)
            else:
                cache[key] = _local_operators(L, lambda n: smoothing_operators(
                    n, fps=fps, method=method, param=param, window=window, polyorder=polyorder), n_min=n_min)
        return cache[key]

    for k in range(K):
        finite = np.isfinite(cov[:, k]).all(axis=(1, 2))
        for start, stop in finite_runs(finite):
            L = stop - start
            cache.clear()
            cols = [None if method == "gram" else float(params[k, a]) for a in range(3)]
            ops = [local(L, p) for p in cols]
            n = max(o.shape[1] for o, _ in ops)
            if any(o.shape[1] != n for o, _ in ops):  # the three coordinates on one local run length
                ops = [local(L, p, n_min=n) for p in cols]
            out[start:stop, k] = _run_covariance([o for o, _ in ops], [h for _, h in ops], cov[start:stop, k])
    return out


#: Relative size (of the operator's largest weight) below which a smoother's response is taken as zero.
_SUPPORT_TOL = 1e-9
#: The shortest run the banded form starts from (shorter runs use the exact L x L operators), and its largest
#: local run: 1024 frames hold 3 x 1024^2 weights (25 MB) whatever the trial's length.
_BANDED_FROM, _BANDED_MAX = 384, 1024


def _local_operators(L: int, make, *, n_min: int = 0):
    """A smoother's operators on a run of ``L`` frames, in memory that does not grow with ``L``.

    Returns ``(M, None)`` with the exact ``(3, L, L)`` operators for runs of
    up to ``_BANDED_FROM`` frames. For longer runs it returns ``(M, h)``: the
    operators of an ``n``-frame run whose first ``h = n // 2`` rows are the
    run's first outputs, whose middle row is every interior output's (far
    from the ends a linear smoother's response depends only on the distance
    from the output) and whose last rows are the run's last outputs. ``n``
    is doubled from ``_BANDED_FROM`` until, in the last eighth of the
    columns, the rows used have weights below ``_SUPPORT_TOL`` of the
    operator's largest (the smoothers here, Butterworth, splines and Gram,
    have responses that decay exponentially or end), up to ``L`` (then exact)
    or ``_BANDED_MAX`` (what is left there is dropped: a relative error of
    that size on an error bar). ``n_min``: start from this length instead.
    """
    n = min(L, max(_BANDED_FROM, n_min))
    while True:
        M = make(n)
        if n >= L:
            return M, None
        h = n // 2
        tail = max(1, n // 8)
        scale = np.nanmax(np.abs(M), axis=(1, 2))[:, None]  # (3, 1): each output's largest weight
        with np.errstate(invalid="ignore", divide="ignore"):
            head = np.abs(M[:, :h + 1, -tail:]).max(axis=(1, 2)) / scale[:, 0]
            mid = np.abs(np.concatenate([M[:, h, :tail], M[:, h, -tail:]], axis=1)) / scale
        if (np.nanmax(head, initial=0.0) < _SUPPORT_TOL and np.nanmax(mid, initial=0.0) < _SUPPORT_TOL) \
                or n >= _BANDED_MAX:
            return M, h
        n = min(2 * n, L, _BANDED_MAX)


def _run_covariance(ops, hs, cov) -> np.ndarray:
    """(L, 9, 9) state covariance of one run from its three coordinates' operators (see ``_local_operators``)."""
    L = cov.shape[0]
    if all(h is None for h in hs):
        G = np.transpose(np.stack(ops, axis=1), (2, 3, 0, 1))  # (t, i, d, a)
        return np.einsum("tida,tieb,iab->tdaeb", G, G, cov).reshape(L, 9, 9)
    from scipy.signal import fftconvolve

    n = ops[0].shape[1]
    h = n // 2
    S = np.empty((L, 3, 3, 3, 3))
    for a in range(3):  # coordinate pairs one at a time: no (n, n, 3, 3) array
        for b in range(3):
            A, B = ops[a], ops[b]
            S[:h, :, a, :, b] = np.einsum("dti,eti,i->tde", A[:, :h], B[:, :h], cov[:n, a, b])  # the first outputs
            S[L - n + h + 1:, :, a, :, b] = np.einsum("dti,eti,i->tde", A[:, h + 1:], B[:, h + 1:],
                                                      cov[L - n:, a, b])  # the last outputs
    w = np.stack([o[:, h, :] for o in ops], axis=1)  # (d, a, i): every interior output's weights on t - h + i
    kern = np.einsum("dai,ebi->daebi", w, w)  # (3, 3, 3, 3, n)
    series = np.transpose(cov, (1, 2, 0))[None, :, None, :, :]  # (1, a, 1, b, L)
    inner = fftconvolve(series, kern[..., ::-1], mode="valid", axes=-1)  # correlation: (3, 3, 3, 3, L - n + 1)
    S[h:L - n + h + 1] = np.moveaxis(inner, -1, 0)
    return S.reshape(L, 9, 9)


def _jacobian(func, x: np.ndarray, step) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    f0 = np.asarray(func(x))
    J = np.empty(f0.shape + (n,))
    for i in range(n):
        h = step * np.maximum(1.0, np.abs(x[..., i]))
        xp, xm = x.copy(), x.copy()
        xp[..., i] += h
        xm[..., i] -= h
        J[..., i] = (np.asarray(func(xp)) - np.asarray(func(xm))) / (2 * h)
    return f0, J


def first_order(func, x, cov, *, step: float = 1e-6):
    """Value and standard deviation of ``func(x)`` by first-order propagation.

    Parameters
    ----------
    func : callable
        ``(..., n) -> (...)``, vectorised over the leading axes.
    x : (..., n) float
    cov : (..., n, n) float
        Covariance of ``x``.
    step : float
        Relative central-difference step.

    Returns
    -------
    value : (...) float
    sigma : (...) float

    Examples
    --------
    >>> v, s = first_order(lambda x: np.hypot(x[..., 0], x[..., 1]), np.array([3.0, 4.0]), np.diag([0.01, 0.04]))
    >>> round(float(v), 6), round(float(s), 6)            # sqrt((0.6*0.1)^2 + (0.8*0.2)^2)
    (5.0, 0.17088)
    """
    f0, J = _jacobian(func, x, step)
    var = np.einsum("...i,...ij,...j->...", J, np.asarray(cov, dtype=float), J)
    return f0, np.sqrt(np.maximum(var, 0.0))


def worst_case(func, x, errors, *, step: float = 1e-6):
    """The paper's error bound ``delta f = sum_i E_i |df/dx_i|``.

    Examples
    --------
    >>> v, d = worst_case(lambda x: x[..., 0] * x[..., 1], np.array([2.0, 3.0]), np.array([0.1, 0.1]))
    >>> round(float(d), 9)                                # 0.1 * 3 + 0.1 * 2
    0.5
    """
    f0, J = _jacobian(func, x, step)
    return f0, np.sum(np.abs(J) * np.asarray(errors, dtype=float), axis=-1)
