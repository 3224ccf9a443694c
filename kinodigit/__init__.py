"""kinodigit: the trial folder, the end-to-end pipeline and the ``kinodigit`` command.

This package sits on top of ``calib``, ``kinematics`` and ``vision``;
nothing imports it back. It holds the trial folder (``trial.toml``,
``seeds.csv``, ``out/``), the settings tree of a run, the pipeline that
runs the other packages' stages on a trial, the review page, the
benchmark, the report and the command line (``docs/architecture.md``).
Tracking across cameras is :mod:`vision.multiview`.
"""

from .evaluate import ErrorStats, Truth, error_stats, evaluate_run, load_truth
from .outputs import write_kinematics, write_points3d
from .pipeline import (
    INPUT_ERRORS,
    RunResult,
    load_trial_inputs,
    run_trial,
    track_inputs,
    trial_body,
    write_outputs,
)
from .reconstruct import (
    Reconstruction,
    reconstruct,
    reconstruction_summary,
    write_reconstruction,
)
from .settings import RunSettings
from .synthtrial import make_synthetic_trial, synth_settings_from_options
from .track_eval import TrackingAccuracy, accuracy_table, tracking_accuracy
from .tracks_io import read_tracks2d, write_tracks2d
from .trial import (
    CameraSource,
    Seed,
    TrialError,
    TrialSpec,
    estimates_by_camera,
    read_seeds,
    read_trial,
    seeds_by_camera,
    write_seeds,
    write_trial,
)

__all__ = [
    "INPUT_ERRORS",
    "CameraSource",
    "ErrorStats",
    "Reconstruction",
    "RunResult",
    "RunSettings",
    "Seed",
    "TrackingAccuracy",
    "TrialError",
    "TrialSpec",
    "Truth",
    "accuracy_table",
    "error_stats",
    "evaluate_run",
    "load_trial_inputs",
    "load_truth",
    "make_synthetic_trial",
    "read_seeds",
    "read_trial",
    "read_tracks2d",
    "reconstruct",
    "reconstruction_summary",
    "run_trial",
    "seeds_by_camera",
    "estimates_by_camera",
    "synth_settings_from_options",
    "track_inputs",
    "tracking_accuracy",
    "trial_body",
    "write_kinematics",
    "write_outputs",
    "write_points3d",
    "write_reconstruction",
    "write_seeds",
    "write_tracks2d",
    "write_trial",
]
