"""Landmark pairs on one rigid segment, for the joint tracker's rigid-length tests.

The pairs are named with the standard landmark set (``docs/landmarks.md``):
the two markers of a long bone (upper arm, forearm, thigh, shank), the
wrist and hand markers (the hand as one segment), the ankle and heel (the
rear foot), the head's two markers, the hip joint centres (pelvis), the
shoulders and the suprasternale (shoulder girdle, through the clavicles),
and the cervicale, suprasternale and navel (the thorax). Pairs that a joint
bends (elbow to hand, heel to toe, head to neck) are not listed. A trial
with other landmark names gets only the pairs whose two names it has.
"""

from __future__ import annotations

__all__ = ["RIGID_SEGMENTS", "rigid_segments"]

#: Landmark name pairs on one rigid segment.
RIGID_SEGMENTS = (
    ("head_vertex", "chin"),
    ("r_shoulder", "r_elbow"), ("l_shoulder", "l_elbow"),
    ("r_elbow", "r_wrist"), ("l_elbow", "l_wrist"),
    ("r_wrist", "r_hand"), ("l_wrist", "l_hand"),
    ("r_hip", "r_knee"), ("l_hip", "l_knee"),
    ("r_knee", "r_ankle"), ("l_knee", "l_ankle"),
    ("r_ankle", "r_heel"), ("l_ankle", "l_heel"),
    ("r_hip", "l_hip"),
    ("r_shoulder", "l_shoulder"), ("suprasternale", "r_shoulder"), ("suprasternale", "l_shoulder"),
    ("cervicale", "suprasternale"), ("suprasternale", "navel"), ("cervicale", "navel"),
)


def rigid_segments(landmarks) -> list[tuple[int, int]]:
    """Index pairs of :data:`RIGID_SEGMENTS` in a trial's landmark list (in that list's order).

    Examples
    --------
    >>> rigid_segments(["r_elbow", "chin", "r_wrist", "head_vertex"])
    [(3, 1), (0, 2)]
    """
    index = {name: k for k, name in enumerate(landmarks)}
    return [(index[a], index[b]) for a, b in RIGID_SEGMENTS if a in index and b in index]
