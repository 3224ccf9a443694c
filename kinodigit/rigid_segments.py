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

__all__ = ["RIGID_SEGMENTS", "MAX_LENGTH_M", "rigid_segments", "segment_max_lengths"]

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


#: Upper bounds of each pair's marker distance (m): the segment's length as a
#: fraction of standing height (Drillis & Contini 1966, as tabled in Winter
#: 2009, Fig. 4.1; the trunk pairs from the heights of the shoulder, the
#: suprasternale and the navel) for a 2.10 m athlete, times 1.25 for markers
#: placed off the joint centres and for soft tissue. They bound what a body
#: can do when a trial's own length of a pair is not known.
MAX_LENGTH_M = {
    ("head_vertex", "chin"): 0.34,  # head height 0.130 H
    ("r_shoulder", "r_elbow"): 0.49, ("l_shoulder", "l_elbow"): 0.49,  # upper arm 0.186 H
    ("r_elbow", "r_wrist"): 0.38, ("l_elbow", "l_wrist"): 0.38,  # forearm 0.146 H
    ("r_wrist", "r_hand"): 0.28, ("l_wrist", "l_hand"): 0.28,  # hand 0.108 H (to the fingertip)
    ("r_hip", "r_knee"): 0.64, ("l_hip", "l_knee"): 0.64,  # thigh 0.245 H
    ("r_knee", "r_ankle"): 0.65, ("l_knee", "l_ankle"): 0.65,  # shank 0.246 H
    ("r_ankle", "r_heel"): 0.40, ("l_ankle", "l_heel"): 0.40,  # foot length 0.152 H
    ("r_hip", "l_hip"): 0.50,  # hip width 0.191 H
    ("r_shoulder", "l_shoulder"): 0.68,  # shoulder width 0.259 H
    ("suprasternale", "r_shoulder"): 0.34, ("suprasternale", "l_shoulder"): 0.34,  # half of it
    ("cervicale", "suprasternale"): 0.34,  # chest depth, less than half the shoulder width
    ("suprasternale", "navel"): 0.66, ("cervicale", "navel"): 0.74,  # 0.25 H and 0.28 H of trunk
}


def segment_max_lengths(landmarks) -> list[tuple[int, int, float]]:
    """``(a, b, max_m)`` of :data:`RIGID_SEGMENTS` in a trial's landmark list, with :data:`MAX_LENGTH_M`.

    Examples
    --------
    >>> segment_max_lengths(["r_wrist", "r_hand", "chin"])
    [(0, 1, 0.28)]
    """
    index = {name: k for k, name in enumerate(landmarks)}
    return [(index[a], index[b], MAX_LENGTH_M[(a, b)]) for a, b in RIGID_SEGMENTS if a in index and b in index]


def rigid_segments(landmarks) -> list[tuple[int, int]]:
    """Index pairs of :data:`RIGID_SEGMENTS` in a trial's landmark list (in that list's order).

    Examples
    --------
    >>> rigid_segments(["r_elbow", "chin", "r_wrist", "head_vertex"])
    [(3, 1), (0, 2)]
    """
    index = {name: k for k, name in enumerate(landmarks)}
    return [(index[a], index[b]) for a, b in RIGID_SEGMENTS if a in index and b in index]
