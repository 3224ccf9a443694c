"""Rigid landmark pairs measured in 3-D: two markers on one segment keep their distance.

The length and tolerance of every pair come from the one rule of the body
model, :func:`kinematics.rigid_tolerance_m` (three robust spreads of the
measured distances plus :data:`kinematics.RIGID_SLACK_M`).
"""

from __future__ import annotations

import numpy as np

from kinematics import rigid_tolerance_m

__all__ = ["rigid_pairs", "pair_lengths"]


def rigid_pairs(X, *, min_frames: int = 10, max_cv: float = 0.03) -> dict:
    """Landmark pairs whose 3-D distance stays constant over the trial: ``{k: [(j, length_m, tol_m)]}``.

    A pair is rigid when it is triangulated together in at least
    ``min_frames`` frames and its distance's robust spread (1.4826 MAD) is
    at most ``max_cv`` of its median (two markers on one segment, or on the
    rigid foot). ``tol_m``: :func:`kinematics.rigid_tolerance_m`.

    Examples
    --------
    >>> t = np.arange(20)[:, None]
    >>> X = np.stack([np.c_[t * 0.01, 0 * t, 0 * t], np.c_[t * 0.01 + 0.3, 0 * t, 0 * t],
    ...               np.c_[0 * t, t * 0.05, 0 * t]], axis=1)  # 0-1 rigid, 2 moves away
    >>> {k: [(j, round(L, 3)) for j, L, _ in v] for k, v in rigid_pairs(X).items()}
    {0: [(1, 0.3)], 1: [(0, 0.3)]}
    """
    T, K, _ = X.shape
    ok = np.isfinite(X).all(axis=-1)
    out: dict[int, list] = {}
    for a in range(K):
        for b in range(a + 1, K):
            both = ok[:, a] & ok[:, b]
            if both.sum() < min_frames:
                continue
            d = np.linalg.norm(X[both, a] - X[both, b], axis=-1)
            med = float(np.median(d))
            spread = 1.4826 * float(np.median(np.abs(d - med)))
            if med > 0 and spread <= max_cv * med:
                _, tol = rigid_tolerance_m(d, length_m=med)
                out.setdefault(a, []).append((b, med, tol))
                out.setdefault(b, []).append((a, med, tol))
    return out


def pair_lengths(X, pairs, *, min_frames: int = 5) -> dict:
    """Lengths of given rigid landmark pairs from 3-D tracks: ``{k: [(j, length_m, tol_m)]}``.

    Like :func:`rigid_pairs` for pairs known to be rigid (two markers on one
    segment): each pair measured together in at least ``min_frames`` frames
    gets its median distance and the tolerance of
    :func:`kinematics.rigid_tolerance_m`.

    Parameters
    ----------
    X : (T, K, 3) float, m
        NaN where not measured.
    pairs : iterable of (int, int)
        Landmark index pairs.

    Examples
    --------
    >>> t = np.arange(6)[:, None]
    >>> X = np.stack([np.c_[t * 0.01, 0 * t, 0 * t], np.c_[t * 0.01 + 0.3, 0 * t, 0 * t]], axis=1)
    >>> {k: [(j, round(L, 3), round(tol, 3)) for j, L, tol in v] for k, v in pair_lengths(X, [(0, 1)]).items()}
    {0: [(1, 0.3, 0.02)], 1: [(0, 0.3, 0.02)]}
    """
    X = np.asarray(X, dtype=float)
    ok = np.isfinite(X).all(axis=-1)
    out: dict[int, list] = {}
    for a, b in pairs:
        both = ok[:, a] & ok[:, b]
        if both.sum() < min_frames:
            continue
        d = np.linalg.norm(X[both, a] - X[both, b], axis=-1)
        med, tol = rigid_tolerance_m(d)
        out.setdefault(a, []).append((b, med, tol))
        out.setdefault(b, []).append((a, med, tol))
    return out
