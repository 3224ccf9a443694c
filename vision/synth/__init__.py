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
* :mod:`.checkerboard`, :mod:`.wand` -- calibration boards and a wand (calibration fixtures);
* :mod:`.scan` -- the scanner look: each frame shifted, rotated, scaled and
  exposed a little differently (:class:`ScanJitter`);
* :mod:`.trial` -- :func:`render_synthetic_trial` writes a trial folder
  (frames, calibration images, ground truth) and returns a :class:`SynthTrial`.

The looks of the footage (``docs/synth-looks.md``), each a group of
:class:`SynthSettings` fields whose defaults are the look above:

* :mod:`.looks` -- :data:`LOOKS`, the named matrix of looks;
* :mod:`.markers` -- marker kinds (ring, disc, retro, dark) and per-landmark styles;
* :mod:`.clothing` -- the athlete's kit, textured in the segments' own frames;
* :mod:`.backdrops` -- the venue: stands full of spectators, a dark hall;
* :mod:`.motionblur` -- the exposure time: sub-frames of the real motion;
* :mod:`.film` -- uneven lighting, flicker, contrast, grain;
* :mod:`.compression` -- JPEG round trip and video files per camera.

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

from .backdrops import BACKGROUNDS, dress_background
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
from .checkerboard import (
    board_corners_m,
    board_to_camera,
    checkerboard_poses,
    render_charuco,
    render_checkerboard,
    render_checkerboards,
    rig_board_poses,
)
from .clothing import CLOTHING, clothing_albedo
from .compression import VIDEO_CODECS, VideoWriter, jpeg_roundtrip
from .film import GRAIN_SIGMA_PX, MID_GREY, add_grain, apply_contrast, illumination
from .looks import LOOKS, look_settings
from .markers import (
    MARKER_BRIGHT,
    MARKER_DARK,
    MARKER_DISC,
    MARKER_INNER_FRACTION,
    MARKER_KINDS,
    MARKER_RETRO,
    MARKER_RING,
    RETRO_BLOOM,
    RETRO_BLOOM_SIGMA,
    MarkerStyle,
    disk_coverage,
    draw_marker,
    draw_markers,
    marker_styles,
)
from .motionblur import MAX_SUBFRAMES, SUBFRAME_STEP_PX, exposure_times_s, subframe_positions
from .render import (
    VISIBLE_EXPOSURE,
    draw_body,
    feature_exposure,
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
from .segments import SEGMENTS, Segment, body_segments, segment_endpoints
from .wand import render_wand, wand_motion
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
    "body_segments",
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
    "feature_exposure",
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
    "render_charuco",
    "board_to_camera",
    "rig_board_poses",
    # wand (rig-calibration fixture)
    "wand_motion",
    "render_wand",
    # trial
    "SynthTrial",
    "render_synthetic_trial",
    "simulated_calibration_clicks",
    "FRAME_NAME_FORMAT",
    # looks
    "LOOKS",
    "look_settings",
    "MARKER_KINDS",
    "MARKER_DISC",
    "MARKER_DARK",
    "MARKER_RETRO",
    "RETRO_BLOOM",
    "RETRO_BLOOM_SIGMA",
    "MarkerStyle",
    "marker_styles",
    "CLOTHING",
    "clothing_albedo",
    "BACKGROUNDS",
    "dress_background",
    "MAX_SUBFRAMES",
    "SUBFRAME_STEP_PX",
    "exposure_times_s",
    "subframe_positions",
    "MID_GREY",
    "GRAIN_SIGMA_PX",
    "illumination",
    "apply_contrast",
    "add_grain",
    "VIDEO_CODECS",
    "VideoWriter",
    "jpeg_roundtrip",
]
