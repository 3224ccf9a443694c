"""vision: frames from folders and videos, and tracking landmarks in them.

Builds on ``calib`` and ``kinematics``. Image points are ``(x, y)`` pixels
with the origin at the centre of the top-left pixel
(``docs/conventions.md``). This package holds what one camera's images
show: frame sources and a decode-once cache, template matching, marker
centres and profiles, the template tracker of one camera (with re-tracking
after a correction), marker detection and linking, and the registration of
a camera's frames to its reference geometry (:mod:`vision.register`:
scanned film that moves in the scanner). Everything that
tracks across cameras is :mod:`vision.multiview`; the synthetic trial
renderer is :mod:`vision.synth` (neither is loaded by ``import vision``).
"""

from .cache import CachedFrames
from .estimated import EstimatedTracks, RunCut, apply_estimates
from .frames import (
    IMAGE_SUFFIXES,
    ArrayFrames,
    FrameError,
    FrameSource,
    ImageFolderFrames,
    list_frame_files,
    open_frames,
    to_grey_float32,
)
from .marker_fit import MarkerFit, MarkerProfile, fit_marker, marker_profile
from .register import (
    Registration,
    RegistrationSettings,
    identity_registration,
    moving_region_distance,
    register_frames,
    register_points,
    resample_image,
    similarity_matrix,
    unregister_points,
    warp_to_reference,
)
from .run_extend import extend_runs
from .subpixel import Match, ScoreMap, correlation_map, extract_template, find_peaks, match_template, subpixel_peak
from .track import KEY_STATUSES, TrackResult, retrack_camera, track_camera
from .track_settings import TrackerSettings
from .tracklets import Tracklet, detect_markers, link_tracklets
from .video import VideoFrames

__all__ = [
    "FrameError",
    "FrameSource",
    "ImageFolderFrames",
    "VideoFrames",
    "ArrayFrames",
    "IMAGE_SUFFIXES",
    "list_frame_files",
    "open_frames",
    "to_grey_float32",
    "Match",
    "extract_template",
    "match_template",
    "subpixel_peak",
    "correlation_map",
    "find_peaks",
    "ScoreMap",
    "MarkerProfile",
    "MarkerFit",
    "marker_profile",
    "fit_marker",
    "TrackerSettings",
    "TrackResult",
    "track_camera",
    "retrack_camera",
    "KEY_STATUSES",
    "Tracklet",
    "detect_markers",
    "link_tracklets",
    "extend_runs",
    "CachedFrames",
    "EstimatedTracks",
    "RunCut",
    "apply_estimates",
    "Registration",
    "RegistrationSettings",
    "identity_registration",
    "moving_region_distance",
    "register_frames",
    "register_points",
    "resample_image",
    "similarity_matrix",
    "unregister_points",
    "warp_to_reference",
]
