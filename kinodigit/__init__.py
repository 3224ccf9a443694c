"""kinodigit: the trial folder, the end-to-end pipeline and the ``kinodigit`` command.

This package sits on top of ``calib``, ``vision`` and ``kinematics``; nothing
imports it back.
"""

from .demo import DemoResult, operator_reclicks, run_demo, simulated_clicks
from .evaluate import ErrorStats, Truth, error_stats, evaluate_run, format_table, load_truth
from .outputs import read_tracks2d, write_kinematics, write_points3d, write_tracks2d
from .pipeline import INPUT_ERRORS, RunResult, RunSettings, load_trial_inputs, reconstruct, run_trial, write_outputs
from .synthtrial import make_synthetic_trial, synth_settings_from_options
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
    "CameraSource",
    "TrialSpec",
    "Seed",
    "TrialError",
    "read_trial",
    "write_trial",
    "read_seeds",
    "write_seeds",
    "seeds_by_camera",
    "write_tracks2d",
    "read_tracks2d",
    "write_points3d",
    "write_kinematics",
    "RunSettings",
    "RunResult",
    "INPUT_ERRORS",
    "load_trial_inputs",
    "run_trial",
    "reconstruct",
    "write_outputs",
    "make_synthetic_trial",
    "synth_settings_from_options",
    "Truth",
    "load_truth",
    "ErrorStats",
    "error_stats",
    "evaluate_run",
    "format_table",
    "simulated_clicks",
    "operator_reclicks",
    "run_demo",
    "DemoResult",
]
