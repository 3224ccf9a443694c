"""Short-term motion prediction of a 2-D image track (used by :mod:`vision.track`).

:func:`predict_position` extrapolates a landmark's recent *measured* samples
(seeds and confident matches; never predictions) to another frame:

* three samples in consecutive frames and a target at most
  :data:`MAX_ACCELERATION_STEPS` frames ahead: constant acceleration (the
  parabola through the three samples);
* otherwise two samples at most ``max_velocity_gap`` frames apart:
  constant velocity (the velocity at the last sample; from the parabola when
  there is one);
* otherwise the last sample itself, with an unknown velocity.

Time may run either way (the tracker's backward pass predicts frame
``t - 1`` from frames ``t, t + 1, t + 2``); velocities are per frame in the
direction of the samples' time.

On the synthetic throwing trial (100 frames/s, hands up to 48 px/frame) the
constant-acceleration prediction one frame ahead is off by at most 3 px
(constant velocity: 11 px), which is why the tracker can keep its search
windows small once a landmark has three samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["Prediction", "predict_position", "MAX_ACCELERATION_STEPS"]

#: Farthest extrapolation (frames) that keeps the acceleration term; farther
#: predictions use constant velocity (a parabola's error grows with the square
#: of the distance, and an acceleration seldom lasts).
MAX_ACCELERATION_STEPS = 2


@dataclass(frozen=True)
class Prediction:
    """Where a landmark is expected in a frame.

    Attributes
    ----------
    xy_px : (2,) tuple of float
        Predicted image point ``(x, y)`` px.
    velocity_px : (2,) tuple of float
        Velocity at the last sample, px per frame (NaN when unknown).
    order : int
        Motion model used: 0 (last position), 1 (constant velocity) or 2
        (constant acceleration).
    steps : int
        Frames from the last sample to the predicted frame.
    """

    xy_px: tuple[float, float]
    velocity_px: tuple[float, float]
    order: int
    steps: int

    @property
    def speed_px(self) -> float:
        """Speed at the last sample, px per frame (NaN when unknown)."""
        return math.hypot(*self.velocity_px)

    @property
    def has_velocity(self) -> bool:
        """Whether a velocity is known (``order >= 1``)."""
        return self.order >= 1


def predict_position(samples: Sequence[tuple[int, tuple[float, float]]], t: int, *,
                     max_velocity_gap: int = 2, use_acceleration: bool = True) -> Prediction:
    """Extrapolate a track's last samples to frame ``t``.

    Parameters
    ----------
    samples : sequence of (frame, (x_px, y_px))
        Measured samples in the order they were made (the last one latest),
        frames strictly monotonic; at least one. Only the last three are used.
    t : int
        Frame to predict (``!=`` the last sample's frame).
    max_velocity_gap : int
        Largest frame gap between the last two samples that still gives a
        velocity (>= 1).
    use_acceleration : bool
        Allow the constant-acceleration model.

    Returns
    -------
    Prediction

    Examples
    --------
    >>> p = predict_position([(0, (0.0, 0.0)), (1, (1.0, 0.0)), (2, (4.0, 0.0))], 3)
    >>> p.xy_px, p.velocity_px, p.order
    ((9.0, 0.0), (4.0, 0.0), 2)
    >>> predict_position([(5, (10.0, 0.0)), (4, (12.0, 1.0))], 3).xy_px  # backwards in time
    (14.0, 2.0)
    >>> predict_position([(0, (1.0, 2.0))], 1).order
    0
    """
    if len(samples) < 1:
        raise ValueError("samples: expected at least one (frame, (x, y)) sample, got none")
    ta, (xa, ya) = samples[-1]
    steps = int(t) - int(ta)
    if steps == 0:
        raise ValueError(f"t: expected a frame other than the last sample's ({ta}), got {t}")
    unknown = (math.nan, math.nan)
    if len(samples) < 2:
        return Prediction((float(xa), float(ya)), unknown, 0, abs(steps))
    tb, (xb, yb) = samples[-2]
    gap = int(ta) - int(tb)
    direction = 1 if gap > 0 else -1
    if abs(gap) > max_velocity_gap or (steps > 0) != (gap > 0):
        return Prediction((float(xa), float(ya)), unknown, 0, abs(steps))
    d = steps * direction  # frames ahead, in the samples' own time direction
    if use_acceleration and len(samples) >= 3 and abs(gap) == 1:
        tc, (xc, yc) = samples[-3]
        if int(tb) - int(tc) == gap:
            ax, ay = xa - 2.0 * xb + xc, ya - 2.0 * yb + yc
            vx, vy = xa - xb + 0.5 * ax, ya - yb + 0.5 * ay  # parabola's slope at the last sample
            if d <= MAX_ACCELERATION_STEPS:
                k = 0.5 * d * d
                return Prediction((xa + d * vx + k * ax, ya + d * vy + k * ay), (vx, vy), 2, d)
            return Prediction((xa + d * vx, ya + d * vy), (vx, vy), 1, d)
    vx, vy = (xa - xb) / abs(gap), (ya - yb) / abs(gap)
    return Prediction((xa + d * vx, ya + d * vy), (vx, vy), 1, d)
