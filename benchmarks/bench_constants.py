"""Constants shared by the tracking benchmark and its report (``bench_tracking.py``, ``tracking_report.py``)."""

from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CLICK_SIGMA_PX = 0.5
CLICK_SEED = 0
BASE_SYNTH = {"noise_sigma": 3.0, "blur_sigma_px": 0.8}  # the trials: noise 3 grey levels, mild blur
TRACK_TRIAL_ROUNDS = (0, 3)  # cameras independent; the default re-anchoring rounds
GROSS_PX = 2.0  # tracking_accuracy's default gross-error threshold
