"""The result every smoother returns: values and their first two time derivatives."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Smoothed"]


@dataclass(frozen=True)
class Smoothed:
    """Smoothed samples with their first and second time derivatives.

    Attributes
    ----------
    position : (T, ...) float
        Smoothed values, in the unit of the input (m, px, ...); NaN where
        the input was missing or its run too short for the smoother.
    velocity : (T, ...) float
        First time derivative, input unit per second.
    acceleration : (T, ...) float
        Second time derivative, input unit per second squared.
    method : str
        Which smoother made it.
    params : dict
        The smoother's parameters as used, e.g. ``{"cutoff_hz": 6.0}`` or
        the per-column smoothing parameters chosen by GCV.
    n_short : int
        Finite samples left NaN because their run was too short.
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    method: str
    params: dict = field(default_factory=dict)
    n_short: int = 0

    def __post_init__(self):
        for name in ("position", "velocity", "acceleration"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
