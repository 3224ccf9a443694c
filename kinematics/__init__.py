"""kinematics: gap filling, smoothing, differentiation, triangulation, body model, quantities, time alignment, export.

Builds on ``calib`` only. Arrays follow ``docs/conventions.md``: time on
axis 0, cameras first for multi-view data, metres and seconds, NaN missing.
Methods and derivations: ``docs/kinematics.md``.
"""

from .c3d_io import read_c3d, write_c3d
from .derivatives import central_difference
from .filters import butterworth, butterworth_sos, dual_pass_correction
from .gaps import fill_gaps, fill_gaps_covariance, lagrange_weights
from .gram import gram_smooth, gram_weights
from .lagrange import lagrange_derivative_weights, lagrange_interpolate, p3_weights, q3_derivatives, q3_weights
from .quantities import (
    PathComponents,
    Release,
    distance,
    joint_angle,
    path_components,
    release_parameters,
    segment_angles,
)
from .residual import ResidualAnalysis, residual_analysis
from .segment_lengths import SegmentLengthCheck, check_segment_lengths
from .body import (
    BODY_MODELS,
    JOINT_ANGLES,
    MODEL_LANDMARKS,
    RIGID_MAX_LENGTH_M,
    RIGID_PAIRS,
    RIGID_SLACK_M,
    BodyMap,
    BodyModel,
    map_body,
    rigid_length_spread,
    rigid_tolerance_m,
    SEGMENT_MODELS,
    Segment,
    SegmentTable,
    body_com,
    com_weights,
    load_segment_table,
    segment_com,
)
from .resample import Resampled, frame_positions, resample
from .smoothed import Smoothed
from .smoothing import SMOOTHERS, butterworth_smooth, smooth
from .splines import reinsch_spline, smoothing_spline
from .sync import PairOffset, SyncSettings, TimeOffsets, estimate_time_offsets
from .trc_io import TRC_AXES, read_trc, write_trc
from .triangulate import (
    RobustTriangulation,
    Triangulation,
    ray_midpoint,
    triangulate,
    triangulate_optimal,
    triangulate_robust,
)
from .uncertainty import first_order, smoothing_operators, state_covariance, worst_case

__all__ = [
    # gaps
    "fill_gaps",
    "fill_gaps_covariance",
    "lagrange_weights",
    # smoothing
    "Smoothed",
    "SMOOTHERS",
    "smooth",
    "butterworth",
    "butterworth_sos",
    "butterworth_smooth",
    "dual_pass_correction",
    "gram_smooth",
    "gram_weights",
    "smoothing_spline",
    "reinsch_spline",
    "ResidualAnalysis",
    "residual_analysis",
    # derivatives
    "central_difference",
    "lagrange_derivative_weights",
    "lagrange_interpolate",
    "p3_weights",
    "q3_weights",
    "q3_derivatives",
    # triangulation
    "Triangulation",
    "triangulate",
    "ray_midpoint",
    "triangulate_optimal",
    "RobustTriangulation",
    "triangulate_robust",
    # body model
    "BODY_MODELS",
    "MODEL_LANDMARKS",
    "BodyModel",
    "BodyMap",
    "map_body",
    "RIGID_PAIRS",
    "RIGID_MAX_LENGTH_M",
    "RIGID_SLACK_M",
    "rigid_length_spread",
    "rigid_tolerance_m",
    "JOINT_ANGLES",
    "Segment",
    "SegmentTable",
    "SEGMENT_MODELS",
    "load_segment_table",
    "segment_com",
    "body_com",
    "com_weights",
    "SegmentLengthCheck",
    "check_segment_lengths",
    # uncertainty and quantities
    "smoothing_operators",
    "state_covariance",
    "first_order",
    "worst_case",
    "distance",
    "joint_angle",
    "segment_angles",
    "PathComponents",
    "path_components",
    "Release",
    "release_parameters",
    # time alignment
    "Resampled",
    "frame_positions",
    "resample",
    "PairOffset",
    "SyncSettings",
    "TimeOffsets",
    "estimate_time_offsets",
    # export
    "write_c3d",
    "read_c3d",
    "write_trc",
    "read_trc",
    "TRC_AXES",
]
