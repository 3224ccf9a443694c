"""calib: cameras, projection, DLT, calibration files and the shared base of kinodigit.

``calib`` imports neither ``vision`` nor ``kinematics``; both build on it.
"""

from .calibfile import CalibrationFileError, calibration_to_toml, read_calibration, write_calibration
from .camera import Camera, distort_points, look_at_camera, pixel_rays, project, undistort_points
from .dlt import (
    DLT_CONVENTIONS,
    camera_from_dlt,
    camera_to_dlt,
    dlt_from_convention,
    dlt_project,
    dlt_to_convention,
)
from .fileio import atomic_write_bytes, atomic_write_text
from .provenance import Status, combine_status, status_from_names, status_names

__all__ = [
    "Camera",
    "project",
    "distort_points",
    "undistort_points",
    "pixel_rays",
    "look_at_camera",
    "camera_to_dlt",
    "camera_from_dlt",
    "dlt_project",
    "dlt_to_convention",
    "dlt_from_convention",
    "DLT_CONVENTIONS",
    "CalibrationFileError",
    "read_calibration",
    "write_calibration",
    "calibration_to_toml",
    "atomic_write_text",
    "atomic_write_bytes",
    "Status",
    "combine_status",
    "status_names",
    "status_from_names",
]
