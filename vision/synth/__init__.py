"""vision.synth: the synthetic throwing trial, rendered with exact ground truth.

The project's test fixture and benchmark source. Pure functions, one concept
per module:

* :mod:`.body` -- the 23-landmark athlete and its rotational turn in the
  throwing circle, with exact velocities and accelerations;
* :mod:`.segments` -- the capsules that make up the body (drawing, occlusion);
* :mod:`.scene` -- :class:`SynthSettings`, the cameras around the circle and
  the calibration frame's control points;
* :mod:`.markers` -- landmark markers drawn with exact pixel-area coverage;
* :mod:`.background` -- each camera's static background (ground, circle, backdrop);
* :mod:`.render` -- frames: shaded body, occlusion, marker exposure and
  visibility, noise, blur, brightness drift;
* :mod:`.scan` -- the scanner look: each frame shifted, rotated, scaled and
  exposed a little differently (:class:`ScanJitter`);
* :mod:`.trial` -- :func:`render_synthetic_trial` writes a trial folder
  (frames, calibration images, ground truth) and returns a :class:`SynthTrial`.

Examples
--------
>>> s = SynthSettings(image_size=(160, 120))
>>> cam = build_cameras(s)[0]
>>> x = body_positions(frame_times_s(s))
>>> image, exposure = render_frame(x[40], cam, s, background=render_background(cam, s),
...                                frame_index=40, camera_index=0)
>>> image.shape, image.dtype.name, exposure.shape
((120, 160), 'uint8', (23,))
"""

from .background import RIM_WIDTH_M, render_background
from .body import (
    BODY_HEIGHT_M,
    CIRCLE_RADIUS_M,
    DEFAULT_DURATION_S,
    LANDMARKS,
    SEGMENT_LENGTHS_M,
    body_accelerations,
    body_motion,
    body_positions,
    body_velocities,
    foot_support,
)
from .checkerboard import board_corners_m, checkerboard_poses, render_checkerboard, render_checkerboards
from .markers import (
    MARKER_BRIGHT,
    MARKER_INNER_FRACTION,
    MARKER_RING,
    disk_coverage,
    draw_marker,
    draw_markers,
)
from .render import (
    VISIBLE_EXPOSURE,
    draw_body,
    finish_image,
    frame_gain,
    marker_exposure,
    marker_radii_px,
    render_calibration_image,
    render_frame,
)
from .scan import ScanJitter, apply_scan, scan_jitter
from .scene import (
    SynthSettings,
    build_cameras,
    circle_rim_points_m,
    control_point_names,
    control_points_m,
    frame_times_s,
)
from .segments import SEGMENTS, Segment, segment_endpoints
from .trial import FRAME_NAME_FORMAT, SynthTrial, render_synthetic_trial, simulated_calibration_clicks

__all__ = [
    # body
    "LANDMARKS",
    "BODY_HEIGHT_M",
    "CIRCLE_RADIUS_M",
    "DEFAULT_DURATION_S",
    "SEGMENT_LENGTHS_M",
    "Segment",
    "SEGMENTS",
    "segment_endpoints",
    "body_positions",
    "body_velocities",
    "body_accelerations",
    "body_motion",
    "foot_support",
    # scene
    "SynthSettings",
    "build_cameras",
    "control_points_m",
    "control_point_names",
    "circle_rim_points_m",
    "frame_times_s",
    # render
    "MARKER_BRIGHT",
    "MARKER_RING",
    "MARKER_INNER_FRACTION",
    "disk_coverage",
    "draw_marker",
    "draw_markers",
    "render_background",
    "RIM_WIDTH_M",
    "draw_body",
    "VISIBLE_EXPOSURE",
    "marker_exposure",
    "marker_radii_px",
    "finish_image",
    "frame_gain",
    "render_frame",
    "render_calibration_image",
    # the scanner look
    "ScanJitter",
    "scan_jitter",
    "apply_scan",
    # checkerboard (lens calibration fixture)
    "board_corners_m",
    "render_checkerboard",
    "render_checkerboards",
    "checkerboard_poses",
    # trial
    "SynthTrial",
    "render_synthetic_trial",
    "simulated_calibration_clicks",
    "FRAME_NAME_FORMAT",
]
