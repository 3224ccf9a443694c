"""vision: frames from folders and videos, template tracking, synthetic rendered trials.

Builds on ``calib`` only. Image points are ``(x, y)`` pixels with the origin
at the centre of the top-left pixel (``docs/conventions.md``).
"""

from .cache import CachedFrames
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
from .subpixel import Match, ScoreMap, correlation_map, extract_template, find_peaks, match_template, subpixel_peak
from .synth import LANDMARKS, SynthSettings, SynthTrial, render_synthetic_trial
from .retrack import retrack_camera
from .rigid import rigid_pairs
from .track import KEY_STATUSES, TrackResult, track_camera
from .track_settings import TrackerSettings
from .joint import JointSettings, JointTrackResult, track_joint
from .video import VideoFrames
from .tracklets import Tracklet, detect_markers, link_tracklets
from .tracklet_labels import TrackletSettings, name_tracklets
from .tracklet_fill import TrackletReport, complete_tracks
from .run_extend import extend_runs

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
    "track_joint",
    "JointSettings",
    "JointTrackResult",
    "retrack_camera",
    "rigid_pairs",
    "KEY_STATUSES",
    "Tracklet",
    "detect_markers",
    "link_tracklets",
    "TrackletSettings",
    "TrackletReport",
    "complete_tracks",
    "extend_runs",
    "name_tracklets",
    "CachedFrames",
    "LANDMARKS",
    "SynthSettings",
    "SynthTrial",
    "render_synthetic_trial",
]
