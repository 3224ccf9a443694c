import shutil

import pytest

from kinodigit import (
    load_truth,
    make_synthetic_trial,
    read_trial,
    simulated_clicks,
    write_seeds,
)
from vision import SynthSettings

# A small trial: big enough for the tracker (markers ~6 px radius), small enough to render in seconds.
SMALL = SynthSettings(image_size=(512, 384), duration_s=0.3, fps=100.0, seed=7)


@pytest.fixture(scope="session")
def small_trial_template(tmp_path_factory):
    """A rendered and seeded synthetic trial, made once per session; tests copy it."""
    folder = tmp_path_factory.mktemp("template") / "trial"
    make_synthetic_trial(folder, settings=SMALL)
    truth = load_truth(folder)
    write_seeds(folder, simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=0.5, seed=1),
                read_trial(folder))
    return folder


@pytest.fixture
def small_trial(small_trial_template, tmp_path):
    """A private copy of the small trial that a test may change."""
    dest = tmp_path / "trial"
    shutil.copytree(small_trial_template, dest)
    return dest
