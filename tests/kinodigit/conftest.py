import shutil

import pytest

from kinodigit import (
    load_truth,
    make_synthetic_trial,
    read_trial,
    write_seeds,
)
from kinodigit.simulated_operator import simulated_clicks
from vision.synth import SynthSettings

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


@pytest.fixture(scope="session")
def tracked_trial_template(small_trial_template, tmp_path_factory):
    """The small trial with ``out/tracks2d.csv`` from ``vision.track_camera`` per camera (for the review tests)."""
    import numpy as np

    from kinodigit import read_seeds, seeds_by_camera, write_tracks2d
    from kinodigit.trial import frames_path
    from vision import open_frames, track_camera

    dest = tmp_path_factory.mktemp("tracked") / "trial"
    shutil.copytree(small_trial_template, dest)
    spec = read_trial(dest)
    truth = load_truth(dest)
    per_cam = seeds_by_camera(read_seeds(dest, spec), len(spec.cameras))
    C, T, K = truth.visible.shape
    xy, score, sigma = np.full((C, T, K, 2), np.nan), np.full((C, T, K), np.nan), np.full((C, T, K), np.nan)
    status = np.zeros((C, T, K), np.int8)
    for c, src in enumerate(spec.cameras):
        frames = open_frames(frames_path(dest, src), camera=src.name)
        r = track_camera(frames, per_cam[c], n_landmarks=K)
        frames.close()
        xy[c], score[c], sigma[c], status[c] = r.xy_px, r.score, r.sigma_px, r.status
    (dest / "out").mkdir(exist_ok=True)
    write_tracks2d(dest / "out" / "tracks2d.csv", spec, xy, score, sigma, status)
    return dest


@pytest.fixture
def tracked_trial(tracked_trial_template, tmp_path):
    """A private copy of the tracked small trial."""
    dest = tmp_path / "tracked"
    shutil.copytree(tracked_trial_template, dest)
    return dest


@pytest.fixture
def chromium_page():
    """``(page, errors)``: a Playwright page in Debian's Chromium, and the console errors and page errors it logs.

    Skips when Chromium is not installed (``.ci/run`` installs it, and fails without it).
    """
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    from playwright.sync_api import sync_playwright

    errors = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page(viewport={"width": 1280, "height": 860})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        try:
            yield page, errors
        finally:
            browser.close()
