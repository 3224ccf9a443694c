"""vision: frames from folders and videos, template tracking, synthetic rendered trials.

Builds on ``calib`` only. Image points are ``(x, y)`` pixels with the origin
at the centre of the top-left pixel (``docs/conventions.md``).
"""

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
from .subpixel import Match, extract_template, match_template, subpixel_peak
from .synth import LANDMARKS, SynthSettings, SynthTrial, render_synthetic_trial
from .track import TrackerSettings, TrackResult, track_camera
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
    "TrackerSettings",
    "TrackResult",
    "track_camera",
    "LANDMARKS",
    "SynthSettings",
    "SynthTrial",
    "render_synthetic_trial",
]
