"""Sampled signals: the frame rate, ``(T, ...)`` arrays and their runs of finite samples.

Time is axis 0; a column is one coordinate of one landmark. :func:`map_runs`
applies a smoother to each finite run of each column: columns with no
missing sample are processed together (one call), the others run by run;
runs shorter than a smoother's minimum stay NaN and are counted.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["as_real_array", "check_fps", "finite_runs", "map_runs"]


def check_fps(fps) -> float:
    """``fps`` as a float, or a ValueError naming it: a positive finite number of frames per second."""
    if isinstance(fps, bool) or not isinstance(fps, numbers.Real) or not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps: expected a positive finite number of frames per second, got {fps!r}")
    return float(fps)


def as_real_array(x, name: str = "x") -> np.ndarray:
    """``x`` as a float copy with time on axis 0, or a ValueError/TypeError naming ``name``."""
    arr = np.asarray(x)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"{name}: expected real numbers, got an array of dtype {arr.dtype}")
    if arr.ndim == 0 or arr.shape[0] == 0:
        raise ValueError(f"{name}: expected an array of shape (T, ...) with T >= 1, got shape {arr.shape}")
    return arr.astype(float)


def finite_runs(finite: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` of each run of True in a 1-D boolean array."""
    edges = np.diff(np.concatenate([[0], finite.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def map_runs(arr: np.ndarray, func, *, n_out: int, min_len: int) -> tuple[list[np.ndarray], int]:
    """Apply ``func(block (L, M), cols (M,)) -> n_out arrays (L, M)`` to every finite run.

    ``cols`` are the flat column indices of the block's columns.

    Returns the ``n_out`` outputs, each of ``arr``'s shape (NaN outside the
    runs processed), and the number of finite samples left NaN because their
    run was shorter than ``min_len``.
    """
    shape = arr.shape
    flat = arr.reshape(shape[0], -1)
    outs = [np.full(flat.shape, np.nan) for _ in range(n_out)]
    finite = np.isfinite(flat)
    full = finite.all(axis=0)
    n_short = 0
    if full.any():
        if shape[0] >= min_len:
            res = func(flat[:, full], np.flatnonzero(full))
            for o, r in zip(outs, res):
                o[:, full] = r
        else:
            n_short += int(full.sum()) * shape[0]
    for col in np.flatnonzero(~full):
        for start, stop in finite_runs(finite[:, col]):
            if stop - start < min_len:
                n_short += stop - start
                continue
            res = func(flat[start:stop, col : col + 1], np.array([col]))
            for o, r in zip(outs, res):
                o[start:stop, col : col + 1] = r
    return [o.reshape(shape) for o in outs], n_short
