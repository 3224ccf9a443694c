"""The body's shape for rendering and occlusion: tapered capsules on the landmarks.

Limbs are capsules between two landmarks; the torso is two capsules (right
and left halves, from the hips to just below the shoulders) and a shoulder
girdle; the neck joins the mid-point of cervicale and suprasternale to the
head centre (mid-point of chin and vertex), and the head is a sphere there;
each foot is two capsules from the ankle, to the toe and to the heel.

Landmarks on the skin (chin, cervicale, suprasternale, navel, heel, toe,
vertex) lie just outside the nearby capsules, so they are hidden from behind
and seen from the front, as on a real body; joint centres lie inside their
own capsules, which never hide their markers.

Examples
--------
>>> len(SEGMENTS), SEGMENTS[0].name
(19, 'head')
>>> sorted(LANDMARKS[k] for k in SEGMENTS[0].attached)
['chin', 'head_vertex']
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .body import LANDMARKS

__all__ = ["Segment", "SEGMENTS", "body_segments", "segment_endpoints"]

_IDX = {name: k for k, name in enumerate(LANDMARKS)}


@dataclass(frozen=True)
class Segment:
    """A body part drawn as a tapered capsule (a "round cone").

    Each end of the capsule is a fixed weighted mean of landmarks: a single
    landmark for the limbs (``((k, 1.0),)``), a blend for the torso edges,
    the neck and the head. A sphere is a capsule whose two ends coincide.

    Parameters
    ----------
    name : str
    a, b : tuple of (int, float)
        The two ends as ``(landmark index, weight)`` pairs; weights sum to 1.
    radius_a_m, radius_b_m : float, m
        Radius at each end; the radius varies linearly in between and each
        end is capped by a sphere of its radius.

    Notes
    -----
    A segment never hides the markers of its :attr:`attached` landmarks
    (those it is built from); it hides any other marker behind it.
    """

    name: str
    a: tuple[tuple[int, float], ...]
    b: tuple[tuple[int, float], ...]
    radius_a_m: float
    radius_b_m: float

    @property
    def attached(self) -> frozenset[int]:
        """Indices of the landmarks this segment is built from."""
        return frozenset(k for k, w in self.a + self.b if w != 0.0)


def _limb(name: str, a: str, b: str, ra: float, rb: float) -> Segment:
    return Segment(name, ((_IDX[a], 1.0),), ((_IDX[b], 1.0),), ra, rb)


def _blend(**weights: float) -> tuple[tuple[int, float], ...]:
    return tuple((_IDX[k], float(w)) for k, w in weights.items())


_HEAD_CENTRE = _blend(chin=0.5, head_vertex=0.5)

#: The capsules that make up the body, drawn and used for occlusion. The
#: torso is two capsules (right and left halves, from the hips to just below
#: the shoulders) plus a shoulder girdle; the head is a sphere.
SEGMENTS: tuple[Segment, ...] = (
    Segment("head", _HEAD_CENTRE, _HEAD_CENTRE, 0.10, 0.10),
    Segment("neck", _blend(cervicale=0.5, suprasternale=0.5), _HEAD_CENTRE, 0.05, 0.05),
    Segment(
        "r_torso",
        _blend(r_hip=0.9, l_hip=0.1),
        _blend(r_shoulder=0.648, l_shoulder=0.252, r_hip=0.09, l_hip=0.01),
        0.11,
        0.08,
    ),
    Segment(
        "l_torso",
        _blend(l_hip=0.9, r_hip=0.1),
        _blend(l_shoulder=0.648, r_shoulder=0.252, l_hip=0.09, r_hip=0.01),
        0.11,
        0.08,
    ),
    _limb("shoulders", "r_shoulder", "l_shoulder", 0.05, 0.05),
    _limb("r_upper_arm", "r_shoulder", "r_elbow", 0.05, 0.04),
    _limb("l_upper_arm", "l_shoulder", "l_elbow", 0.05, 0.04),
    _limb("r_forearm", "r_elbow", "r_wrist", 0.04, 0.03),
    _limb("l_forearm", "l_elbow", "l_wrist", 0.04, 0.03),
    _limb("r_hand", "r_wrist", "r_hand", 0.03, 0.025),
    _limb("l_hand", "l_wrist", "l_hand", 0.03, 0.025),
    _limb("r_thigh", "r_hip", "r_knee", 0.075, 0.05),
    _limb("l_thigh", "l_hip", "l_knee", 0.075, 0.05),
    _limb("r_shank", "r_knee", "r_ankle", 0.05, 0.04),
    _limb("l_shank", "l_knee", "l_ankle", 0.05, 0.04),
    _limb("r_instep", "r_ankle", "r_toe", 0.04, 0.025),
    _limb("l_instep", "l_ankle", "l_toe", 0.04, 0.025),
    _limb("r_rearfoot", "r_ankle", "r_heel", 0.04, 0.03),
    _limb("l_rearfoot", "l_ankle", "l_heel", 0.04, 0.03),
)


def body_segments(girth: float = 1.0) -> tuple[Segment, ...]:
    """:data:`SEGMENTS` with every radius multiplied by ``girth`` (1: :data:`SEGMENTS` itself).

    Examples
    --------
    >>> [round(s.radius_a_m / t.radius_a_m, 6) for s, t in zip(body_segments(1.5)[:2], SEGMENTS[:2])]
    [1.5, 1.5]
    """
    girth = float(girth)
    if not (math.isfinite(girth) and girth > 0):
        raise ValueError(f"girth: expected a positive factor, got {girth!r}")
    if girth == 1.0:
        return SEGMENTS
    return tuple(replace(s, radius_a_m=s.radius_a_m * girth, radius_b_m=s.radius_b_m * girth) for s in SEGMENTS)


def segment_endpoints(positions_m, *, segments: tuple[Segment, ...] = SEGMENTS) -> np.ndarray:
    """The two ends of every segment.

    Parameters
    ----------
    positions_m : (..., 23, 3) float, m
        Landmark positions.
    segments : tuple of Segment
        The segments (default :data:`SEGMENTS`).

    Returns
    -------
    (..., S, 2, 3) float, m
        ``out[..., s, 0]`` is end ``a`` of segment ``s``, ``out[..., s, 1]``
        end ``b``.

    Examples
    --------
    >>> from vision.synth import body_positions
    >>> ends = segment_endpoints(body_positions([0.0]))
    >>> ends.shape
    (1, 19, 2, 3)
    """
    x = np.asarray(positions_m, dtype=float)
    if x.ndim < 2 or x.shape[-2:] != (len(LANDMARKS), 3):
        raise ValueError(f"positions_m: expected shape (..., {len(LANDMARKS)}, 3), got {x.shape}")
    weights = np.zeros((len(segments), 2, len(LANDMARKS)))
    for s, seg in enumerate(segments):
        for end, pairs in enumerate((seg.a, seg.b)):
            for k, w in pairs:
                weights[s, end, k] += w
    return np.einsum("sek,...kd->...sed", weights, x)
