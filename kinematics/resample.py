"""Samples of a track at other times: a camera's 2-D track resampled to the trial's common times.

A camera whose frame ``k`` was exposed at ``k / fps_c + offset_c`` sees the
athlete at other instants than the trial's common times ``t_j``; its
samples there are at the fractional frame positions ``u_j = (t_j -
offset_c) fps_c`` (:func:`frame_positions`). :func:`resample` evaluates a
track at such positions by cubic interpolation through the four nearest
samples of the run of finite samples that holds ``u`` (the cubic Lagrange
polynomial, the interpolation :func:`kinematics.fill_gaps` uses; fewer
nodes at a run's ends: the quadratic through three, the line through two).
It never bridges a missing sample: ``u`` must lie between two finite
samples of the run (or on one). At an integer ``u`` the sample itself is
returned.

Each value is ``sum_i w_i y_i`` over its nodes, so its variance is ``sum_i
w_i^2 sigma_i^2`` for independent samples, and its provenance the least
trustworthy of its nodes' (``calib.combine_status``).

Why not a global interpolating spline: a 4-point cubic is exact for cubics,
as accurate as the natural cubic spline away from a run's ends (both are
fourth order), and its weights are local, so the covariance is carried
exactly and cheaply for any trial length.

Examples
--------
>>> y = np.arange(6.0) ** 3
>>> r = resample(y, [1.5, 2.25, 4.0])
>>> bool(np.allclose(r.values, np.array([1.5, 2.25, 4.0]) ** 3))
True
>>> frame_positions([0.0, 0.01], fps=100.0, offset_s=0.004).tolist()
[-0.4, 0.6]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calib import Status, combine_status

from .gaps import lagrange_weights
from .sampling import check_fps

__all__ = ["Resampled", "frame_positions", "resample"]


@dataclass(frozen=True)
class Resampled:
    """A track evaluated at fractional frame positions.

    Attributes
    ----------
    values : (M, ...) float
        NaN where a position is outside every run of finite samples.
    sigma : (M, ...) float or None
        ``sqrt(sum w_i^2 sigma_i^2)`` where ``sigma`` was given.
    status : (M, ...) int8 or None
        The least trustworthy status of the nodes (``missing`` where no
        value), where ``status`` was given.
    """

    values: np.ndarray
    sigma: np.ndarray | None = None
    status: np.ndarray | None = None


def frame_positions(times_s, *, fps: float, offset_s: float = 0.0) -> np.ndarray:
    """Fractional frame positions ``(t - offset_s) * fps`` of times on a camera's clock.

    Parameters
    ----------
    times_s : (M,) float, s
        The common times.
    fps : float, frames/s
        The camera's frame rate.
    offset_s : float, s
        When its frame 0 was exposed.

    Returns
    -------
    (M,) float
        Frame ``u`` of the camera was exposed at ``times_s``.
    """
    fps = check_fps(fps)
    off = float(offset_s)
    if not np.isfinite(off):
        raise ValueError(f"offset_s: expected a finite time offset in seconds, got {offset_s!r}")
    t = np.asarray(times_s, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"times_s: expected a 1-D array of times, got shape {t.shape}")
    return (t - off) * fps


def _runs(finite: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every ``(t, col)``: the start and stop (exclusive) of the run of finite samples that holds it."""
    T = finite.shape[0]
    t = np.arange(T)[:, None]
    before = np.vstack([np.zeros((1, finite.shape[1]), bool), finite[:-1]])
    after = np.vstack([finite[1:], np.zeros((1, finite.shape[1]), bool)])
    start = np.maximum.accumulate(np.where(finite & ~before, t, -1), axis=0)
    stop = np.minimum.accumulate(np.where(finite & ~after, t + 1, T + 1)[::-1], axis=0)[::-1]
    return start, stop


def _weights(x: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(..., 4) Lagrange weights at ``x`` of the nodes ``0 .. n - 1`` (``n`` in 1..4; unused nodes 0)."""
    w = np.zeros(x.shape + (4,))
    for size in (1, 2, 3, 4):
        sel = n == size
        if sel.any():
            w[sel, :size] = lagrange_weights(np.arange(size, dtype=float), x[sel]).reshape(-1, size)
    return w


def resample(values, positions, *, sigma=None, status=None) -> Resampled:
    """A track at fractional frame positions, by local cubic interpolation (module docstring).

    Parameters
    ----------
    values : (T, ..., D) or (T,) float
        The track, time on axis 0, a sample's ``D`` coordinates on the last
        axis (``(T, K, 2)``: ``K`` landmarks in pixels); a sample is missing
        when any coordinate is NaN. A 1-D array is a track of single values.
    positions : (M,) float
        Fractional frame positions ``u`` (e.g. :func:`frame_positions`).
    sigma : (T, ...) float, optional
        Per-sample standard deviation: ``values``' shape without its last
        axis (``(T, K)`` for a ``(T, K, 2)`` track; ``(T,)`` for ``(T,)``).
    status : (T, ...) int, optional
        Provenance codes (``calib.Status``), shaped like ``sigma``.

    Returns
    -------
    Resampled

    Raises
    ------
    ValueError
        Positions that are not finite, or ``sigma`` / ``status`` of the
        wrong shape.

    Examples
    --------
    >>> track = np.array([[0.0, 0.0], [1.0, 2.0], [np.nan, np.nan], [3.0, 6.0]])
    >>> resample(track, [0.5, 1.5, 3.0]).values.tolist()   # 1.5 would bridge the missing frame 2
    [[0.5, 1.0], [nan, nan], [3.0, 6.0]]
    >>> r = resample(np.zeros(5), [1.5], sigma=np.ones(5))
    >>> round(float(r.sigma[0]), 6)   # sqrt(1 + 81 + 81 + 1) / 16
    0.800391
    """
    y = np.asarray(values, dtype=float)
    if y.ndim < 1 or y.shape[0] < 1:
        raise ValueError(f"values: expected an array with time on axis 0, got shape {y.shape}")
    u = np.asarray(positions, dtype=float)
    if u.ndim != 1 or not np.isfinite(u).all():
        raise ValueError(f"positions: expected a 1-D array of finite frame positions, got shape {u.shape}")
    T = y.shape[0]
    vector = y.ndim >= 2
    lead = y.shape[1:-1]
    samples = y.reshape(T, -1, y.shape[-1]) if vector else y.reshape(T, -1, 1)
    cols = samples.shape[1]
    sig = None
    if sigma is not None:
        sig = np.asarray(sigma, dtype=float)
        if sig.shape != (T,) + lead:
            raise ValueError(f"sigma: expected shape {(T,) + lead}, got {sig.shape}")
        sig = sig.reshape(T, cols)
    st = None
    if status is not None:
        st = np.asarray(status)
        if st.shape != (T,) + lead:
            raise ValueError(f"status: expected shape {(T,) + lead}, got {st.shape}")
        st = st.reshape(T, cols)
    M = len(u)
    finite = np.isfinite(samples).all(axis=-1)  # (T, cols)
    start, stop = _runs(finite)
    lo = np.floor(u + 1e-9).astype(int)
    exact = np.abs(u - np.rint(u)) < 1e-9
    at = np.where(exact, np.rint(u).astype(int), lo)
    inside = (at >= 0) & (at < T)
    atc = np.clip(at, 0, T - 1)
    nxt = np.clip(lo + 1, 0, T - 1)
    ok = inside[:, None] & finite[atc] & (exact[:, None] | ((lo + 1 < T)[:, None] & finite[nxt]
                                                             & (stop[atc] > (lo + 1)[:, None])))  # (M, cols)
    a, b = start[atc], stop[atc]
    n = np.where(exact[:, None], 1, np.minimum(4, b - a))
    first = np.where(exact[:, None], atc[:, None], np.clip(lo[:, None] - 1, a, b - n))
    n = np.where(ok, n, 1)
    first = np.where(ok, first, 0)
    w = _weights(u[:, None] - first, n)  # (M, cols, 4)
    idx = np.clip(first[..., None] + np.arange(4), 0, T - 1)  # (M, cols, 4)
    col = np.arange(cols)[None, :, None]
    nodes_y = np.where((w != 0)[..., None], samples[idx, col], 0.0)
    out = np.where(ok[..., None], np.einsum("mcj,mcjd->mcd", w, nodes_y), np.nan)
    out_sig = out_st = None
    if sig is not None:
        s2 = np.where(w != 0, sig[idx, col] ** 2, 0.0)
        out_sig = np.where(ok, np.sqrt(np.sum(w**2 * s2, axis=-1)), np.nan)
    if st is not None:
        nodes_st = np.where(w != 0, st[idx, col], int(Status.MISSING))
        out_st = np.where(ok, combine_status(nodes_st, axis=-1), int(Status.MISSING)).astype(np.int8)
    shape = (M,) + lead
    return Resampled(
        values=out.reshape(shape + ((y.shape[-1],) if vector else ())),
        sigma=None if out_sig is None else out_sig.reshape(shape),
        status=None if out_st is None else out_st.reshape(shape),
    )
