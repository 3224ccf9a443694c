"""kinodigit: the trial folder, the end-to-end pipeline and the ``kinodigit`` command.

This package sits on top of ``calib``, ``vision`` and ``kinematics``; nothing
imports it back.
"""

from .demo import DemoResult, operator_reclicks, run_demo, simulated_clicks
from .evaluate import (
    ErrorStats,
    Truth,
    error_stats,
    evaluate_run,
    format_table,
    load_truth,
)
from .gapclose3d import GapCloseSettings, close_gaps_3d
from .multiview import MultiviewSettings, crosscheck, find_anchors, verify_runs
from .outputs import write_kinematics, write_points3d
from .pipeline import (
    INPUT_ERRORS,
    RunResult,
    load_trial_inputs,
    run_trial,
    track_inputs,
    write_outputs,
)
from .body_check import rigid_check, segment_lengths
from .reacquire3d import find_anchors_3d
from .reconstruct import (
    Reconstruction,
    reconstruct,
    reconstruction_summary,
    write_reconstruction,
)
from .settings import RunSettings
from .synthtrial import make_synthetic_trial, synth_settings_from_options
from .track_eval import TrackingAccuracy, accuracy_table, tracking_accuracy
from .tracking import TrialTracks, track_summary, track_trial
from .tracks_io import read_tracks2d, write_tracks2d
from .trial import (
    CameraSource,
    Seed,
    TrialError,
    TrialSpec,
    read_seeds,
    read_trial,
    seeds_by_camera,
    write_seeds,
    write_trial,
)

__all__ = [
    "INPUT_ERRORS",
    "MultiviewSettings",
    "crosscheck",
    "verify_runs",
    "find_anchors",
    "find_anchors_3d",
    "rigid_check",
    "segment_lengths",
    "GapCloseSettings",
    "close_gaps_3d",
    "track_inputs",
    "TrialTracks",
    "track_trial",
    "track_summary",
    "CameraSource",
    "DemoResult",
    "ErrorStats",
    "Reconstruction",
    "RunResult",
    "RunSettings",
    "Seed",
    "TrialError",
    "TrialSpec",
    "TrackingAccuracy",
    "Truth",
    "error_stats",
    "evaluate_run",
    "format_table",
    "load_trial_inputs",
    "load_truth",
    "make_synthetic_trial",
    "operator_reclicks",
    "read_seeds",
    "read_tracks2d",
    "read_trial",
    "reconstruct",
    "reconstruction_summary",
    "run_demo",
    "run_trial",
    "seeds_by_camera",
    "simulated_clicks",
    "synth_settings_from_options",
    "tracking_accuracy",
    "accuracy_table",
    "write_kinematics",
    "write_outputs",
    "write_points3d",
    "write_reconstruction",
    "write_seeds",
    "write_tracks2d",
    "write_trial",
]
