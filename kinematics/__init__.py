"""kinematics: triangulation, smoothing, differentiation and centres of mass.

Builds on ``calib`` only. Arrays follow ``docs/conventions.md``: time on
axis 0, cameras first for multi-view data, metres and seconds, NaN missing.
"""

from .derivatives import central_difference
from .gaps import fill_gaps, lagrange_weights
from .filters import butterworth, butterworth_sos, dual_pass_correction
from .segments import Segment, SegmentTable, body_com, load_segment_table, segment_com
from .triangulate import Triangulation, ray_midpoint, triangulate

__all__ = [
    "fill_gaps",
    "lagrange_weights",
    "butterworth",
    "butterworth_sos",
    "dual_pass_correction",
    "central_difference",
    "Segment",
    "SegmentTable",
    "load_segment_table",
    "segment_com",
    "body_com",
    "Triangulation",
    "triangulate",
    "ray_midpoint",
]
