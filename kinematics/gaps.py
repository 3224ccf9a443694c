"""Gap filling: a named step of its own, separate from smoothing.

A gap is a run of missing (NaN) samples along the time axis. A gap of at
most ``max_gap`` samples with at least two valid samples on each side is
filled by the cubic polynomial through the two samples before and the two
after it (3rd-order Lagrange interpolation on the four nodes). For a single
missing sample between equidistant nodes ``f1, f2, _, f4, f5`` this is the
paper's formula ``f3 = (4 f2 + 4 f4 - f1 - f5) / 6`` (derived and tested in
``tests/kinematics``). Longer gaps, gaps at either end and gaps with fewer
than two samples on a side are left missing: nothing is invented across a
long occlusion.

Optionally (``end_points=True``) a single missing sample at either end of a
series (or of a run bounded by a long gap) is extrapolated by the quadratic
through its three neighbours, the paper's end-point formula
``f1 = 3 f2 - 3 f3 + f4`` (Lagrange weights of nodes 1, 2, 3 at -1). For
comparison with other tools, ``method="linear"`` fills the same gaps by the
straight line between the two samples that bound them.
"""

from __future__ import annotations

import numpy as np

from .sampling import finite_runs

__all__ = ["fill_gaps", "fill_gaps_covariance", "lagrange_weights"]


def lagrange_weights(nodes, t) -> np.ndarray:
    """Weights ``w`` such that ``sum(w * f(nodes))`` is the interpolating polynomial at ``t``.

    Parameters
    ----------
    nodes : (n,) float
        Distinct abscissae.
    t : float or (m,) float
        Where to evaluate.

    Returns
    -------
    (m, n) float (or (n,) for scalar ``t``)

    Examples
    --------
    >>> (6 * lagrange_weights([-2, -1, 1, 2], 0.0)).round(12).tolist()  # the paper's f3
    [-1.0, 4.0, 4.0, -1.0]
    """
    x = np.asarray(nodes, dtype=float)
    if x.ndim != 1 or x.size < 1 or np.unique(x).size != x.size:
        raise ValueError(f"nodes: expected distinct 1-D abscissae, got {nodes!r}")
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    w = np.ones((tt.size, x.size))
    for j in range(x.size):
        for m in range(x.size):
            if m != j:
                w[:, j] *= (tt - x[m]) / (x[j] - x[m])
    return w[0] if np.ndim(t) == 0 else w


def _plan(missing: np.ndarray, max_gap: int, method: str, end_points: bool):
    """Yield ``(column, target frames, node frames, weights (targets, nodes))`` of every fill."""
    T = missing.shape[0]
    for col in np.flatnonzero(missing.any(axis=0)):
        m = missing[:, col]
        for start, stop in finite_runs(m):
            length = stop - start
            if length > max_gap:
                continue
            if end_points and length == 1 and (start == 0 or stop == T):
                nodes = np.array([1, 2, 3]) if start == 0 else np.array([T - 2, T - 3, T - 4])
                if nodes.min() >= 0 and nodes.max() < T and not m[nodes].any():
                    yield col, np.array([start]), nodes, np.array([[3.0, -3.0, 1.0]])
                continue
            if method == "linear":
                nodes = np.array([start - 1, stop])
            else:
                nodes = np.array([start - 2, start - 1, stop, stop + 1])
            if nodes.min() < 0 or nodes.max() >= T or m[nodes].any():
                continue
            targets = np.arange(start, stop)
            yield col, targets, nodes, lagrange_weights(nodes.astype(float), targets.astype(float))


def fill_gaps_covariance(x, cov, *, max_gap: int, method: str = "cubic", end_points: bool = False) -> np.ndarray:
    """Covariance of the samples :func:`fill_gaps` fills: ``sum_j w_j^2 Sigma_j``.

    A filled sample is ``sum_j w_j X_j`` over its nodes, whose errors are
    independent (frame by frame triangulation), so its covariance is the
    squared-weight sum of theirs.

    Parameters
    ----------
    x : (T, K, 3) float
        The trajectories given to :func:`fill_gaps` (same options).
    cov : (T, K, 3, 3) float
        Their covariances (NaN where missing).

    Returns
    -------
    (T, K, 3, 3) float
        ``cov`` with the filled samples' covariances filled in.

    Examples
    --------
    >>> x = np.arange(7.0)[:, None, None] * np.ones((1, 1, 3)); x[3] = np.nan
    >>> cov = np.tile(np.eye(3), (7, 1, 1, 1)); cov[3] = np.nan
    >>> round(float(fill_gaps_covariance(x, cov, max_gap=1)[3, 0, 0, 0]), 12)   # (1 + 16 + 16 + 1) / 36
    0.944444444444
    """
    arr = np.asarray(x, dtype=float)
    c = np.array(cov, dtype=float)
    if arr.ndim != 3 or arr.shape[-1] != 3 or c.shape != arr.shape + (3,):
        raise ValueError(f"x, cov: expected shapes (T, K, 3) and (T, K, 3, 3), got {arr.shape} and {c.shape}")
    if method not in ("cubic", "linear"):
        raise ValueError(f"method: expected 'cubic' or 'linear', got {method!r}")
    missing = ~np.isfinite(arr).all(axis=-1)
    for col, targets, nodes, w in _plan(missing, max_gap, method, end_points):
        c[targets, col] = np.einsum("tj,jab->tab", w**2, c[nodes, col])
    return c


def fill_gaps(x, *, max_gap: int, method: str = "cubic", end_points: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Fill short gaps by cubic interpolation through two samples on each side.

    Parameters
    ----------
    x : (T, ...) float
        Time on axis 0; NaN marks a missing sample. For ``(T, K, 3)``
        trajectories a sample (all three coordinates) is missing when any
        coordinate is NaN, and is filled as a whole.
    max_gap : int
        Longest gap (samples) that is filled; 0 fills nothing.
    method : {"cubic", "linear"}
        ``"cubic"`` (default): the cubic through two samples on each side;
        ``"linear"``: the line between the two samples bounding the gap
        (kept for comparison; 5-7 times worse on 3-5 frame gaps).
    end_points : bool
        Also extrapolate a *single* missing sample next to three valid ones
        at an end of the series by the paper's quadratic ``3 f2 - 3 f3 + f4``
        (only when ``max_gap >= 1``).

    Returns
    -------
    filled : (T, ...) float
        A copy of ``x`` with the short gaps filled.
    was_filled : (T, ...) bool
        True where a value was filled; for ``(T, K, 3)`` input its shape is
        ``(T, K)`` (one flag per sample).

    Examples
    --------
    >>> t = np.arange(8.0)
    >>> x = t**3 - 2 * t; x[3:5] = np.nan
    >>> filled, flag = fill_gaps(x, max_gap=2)
    >>> np.allclose(filled, t**3 - 2 * t), flag.nonzero()[0].tolist()
    (True, [3, 4])
    """
    if method not in ("cubic", "linear"):
        raise ValueError(f"method: expected 'cubic' or 'linear', got {method!r}")
    arr = np.asarray(x, dtype=float)
    if arr.ndim < 1 or arr.shape[0] < 1:
        raise ValueError(f"x: expected an array with time on axis 0, got shape {arr.shape}")
    if isinstance(max_gap, bool) or not isinstance(max_gap, (int, np.integer)) or max_gap < 0:
        raise ValueError(f"max_gap: expected a whole number of samples >= 0, got {max_gap!r}")
    vector = arr.ndim == 3 and arr.shape[-1] == 3
    samples = arr.reshape(arr.shape[0], -1, 3) if vector else arr.reshape(arr.shape[0], -1, 1)
    out = samples.copy()
    missing = ~np.isfinite(samples).all(axis=-1)  # (T, M)
    flag = np.zeros(missing.shape, dtype=bool)
    for col, targets, nodes, w in _plan(missing, max_gap, method, end_points):
        out[targets, col] = w @ samples[nodes, col]
        flag[targets, col] = True
    filled = out.reshape(arr.shape)
    was_filled = flag.reshape(arr.shape[:-1]) if vector else flag.reshape(arr.shape)
    return filled, was_filled
