"""``kinodigit demo``: render a synthetic trial, seed it like an operator, run it, measure it.

The simulated operator clicks each landmark once per camera (truth plus
0.5 px noise at its first visible frame; 1 px in a markerless trial, where a
person judges where a joint centre is: :func:`click_sigma_for`), lets the
tracker run, then, like a
person stepping through the flagged gaps, clicks again where a landmark in
view has no sample the tracker vouches for (lost or flagged), and re-runs. The table reports the errors of the
last run and how many clicks it took, against the number a fully manual
digitization of every visible sample would need.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calib import vouched

from .evaluate import evaluate_run, format_table, load_truth
from .pipeline import run_trial, write_outputs
from .settings import RunSettings
from .synthtrial import make_synthetic_trial
from .trial import Seed, read_trial, write_seeds

__all__ = ["DemoResult", "MARKER_CLICK_SIGMA_PX", "FEATURE_CLICK_SIGMA_PX", "click_sigma_for", "operator_reclicks",
           "run_demo", "simulated_clicks"]

#: Per-axis error of a simulated click on a marker's centre (px).
MARKER_CLICK_SIGMA_PX = 0.5
#: Per-axis error of a simulated click on a joint centre without a marker (px): a person judging it.
FEATURE_CLICK_SIGMA_PX = 1.0


def click_sigma_for(synth_settings=None) -> float:
    """The simulated operator's click error for a synthetic trial: 0.5 px on markers, 1 px markerless.

    Examples
    --------
    >>> from vision.synth import look_settings
    >>> click_sigma_for(), click_sigma_for(look_settings("markerless"))
    (0.5, 1.0)
    """
    if synth_settings is not None and not synth_settings.markers:
        return FEATURE_CLICK_SIGMA_PX
    return MARKER_CLICK_SIGMA_PX


def simulated_clicks(points2d_px, visible, *, click_sigma_px: float = 0.5, seed: int = 0) -> list[Seed]:
    """Simulated operator clicks: one per landmark and camera, at its first visible frame.

    Parameters
    ----------
    points2d_px : (C, T, K, 2) float, px
        True image positions.
    visible : (C, T, K) bool
    click_sigma_px : float, px
        Standard deviation of the click error per image axis (Gaussian).
    seed : int
        Seed of the ``np.random.default_rng`` that draws the click errors.

    Returns
    -------
    list of Seed
        Landmarks never visible in a camera get no click there.

    Examples
    --------
    >>> pts = np.zeros((1, 3, 1, 2)); vis = np.array([[[False], [True], [True]]])
    >>> [(s.camera, s.frame, s.landmark) for s in simulated_clicks(pts, vis, click_sigma_px=0.0)]
    [(0, 1, 0)]
    """
    pts = np.asarray(points2d_px, dtype=float)
    vis = np.asarray(visible, dtype=bool)
    if pts.ndim != 4 or pts.shape[-1] != 2 or vis.shape != pts.shape[:3]:
        raise ValueError(
            f"points2d_px, visible: expected shapes (C, T, K, 2) and (C, T, K), got {pts.shape} and {vis.shape}"
        )
    if click_sigma_px < 0:
        raise ValueError(f"click_sigma_px: expected >= 0 px, got {click_sigma_px}")
    rng = np.random.default_rng(seed)
    C, T, K, _ = pts.shape
    seeds = []
    for c in range(C):
        for k in range(K):
            frames = np.flatnonzero(vis[c, :, k])
            if frames.size == 0:
                continue
            t = int(frames[0])
            x, y = pts[c, t, k] + rng.normal(0.0, click_sigma_px, 2)
            seeds.append(Seed(c, t, k, float(x), float(y)))
    return seeds


def operator_reclicks(tracks_px, points2d_px, visible, *, click_sigma_px: float = 0.5, seed: int = 0,
                      min_run: int = 3) -> list[Seed]:
    """Clicks a simulated operator adds where the tracker lost a landmark that is in view.

    For every camera and landmark, each run of at least ``min_run`` frames in
    which the landmark is visible but has no tracked position gets one click
    (truth plus Gaussian noise) at the run's first frame, as an operator
    stepping through the flagged gaps would do.

    Parameters
    ----------
    tracks_px : (C, T, K, 2) float, px
        The tracker's output (NaN where lost or missing).
    points2d_px : (C, T, K, 2) float, px
        True image positions.
    visible : (C, T, K) bool
    click_sigma_px : float, px
    seed : int
    min_run : int, frames
        Shorter gaps are left to gap filling.

    Returns
    -------
    list of Seed

    Examples
    --------
    >>> truth = np.zeros((1, 6, 1, 2)); vis = np.ones((1, 6, 1), bool)
    >>> tracks = truth.copy(); tracks[0, 2:5] = np.nan
    >>> [s.frame for s in operator_reclicks(tracks, truth, vis, click_sigma_px=0.0)]
    [2]
    """
    tracks = np.asarray(tracks_px, dtype=float)
    truth = np.asarray(points2d_px, dtype=float)
    vis = np.asarray(visible, dtype=bool)
    if tracks.shape != truth.shape or vis.shape != truth.shape[:3]:
        raise ValueError(
            f"tracks_px, points2d_px, visible: expected shapes (C, T, K, 2) twice and (C, T, K), got "
            f"{tracks.shape}, {truth.shape}, {vis.shape}"
        )
    rng = np.random.default_rng(seed)
    need = vis & ~np.isfinite(tracks).all(axis=-1)
    seeds = []
    C, T, K = vis.shape
    for c in range(C):
        for k in range(K):
            d = np.diff(np.r_[0, need[c, :, k].astype(np.int8), 0])
            for start, stop in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):
                if stop - start >= min_run:
                    x, y = truth[c, start, k] + rng.normal(0.0, click_sigma_px, 2)
                    seeds.append(Seed(c, int(start), k, float(x), float(y)))
    return seeds


@dataclass(frozen=True)
class DemoResult:
    folder: Path
    evaluation: dict
    timings_s: dict
    table: str
    clicks: tuple[int, ...]
    full_manual_clicks: int


def run_demo(out, *, synth_settings=None, run_settings: RunSettings | None = None,
             click_sigma_px: float | None = None, review_rounds: int = 2, seed: int = 0,
             progress=None) -> DemoResult:
    """Render a default trial into ``out``, seed it with simulated clicks, run it and measure its errors.

    Parameters
    ----------
    out : str or os.PathLike
        The trial folder to create: absent, empty, or an earlier synthetic
        trial (which is replaced).
    synth_settings : vision.synth.SynthSettings, optional
    run_settings : RunSettings, optional
    click_sigma_px : float, px, optional
        Click error of the simulated operator (per axis); default
        :func:`click_sigma_for` the trial (0.5 px, or 1 px markerless).
    review_rounds : int
        After the first run, how many times the simulated operator clicks
        the landmarks the tracker lost while in view
        (:func:`operator_reclicks`) and the trial is run again. 0 runs once
        on one click per landmark and camera.
    seed : int
        Seed of the click errors.
    progress : callable, optional
        ``progress(stage, done, total)``.

    Returns
    -------
    DemoResult
    """
    timings = {}
    t0 = time.perf_counter()
    folder = make_synthetic_trial(out, settings=synth_settings, replace=True, progress=progress)
    timings["render synthetic trial"] = time.perf_counter() - t0
    truth = load_truth(folder)
    spec = read_trial(folder)
    if isinstance(review_rounds, bool) or not isinstance(review_rounds, int) or review_rounds < 0:
        raise ValueError(f"review_rounds: expected a whole number >= 0, got {review_rounds!r}")
    if click_sigma_px is None:
        click_sigma_px = click_sigma_for(synth_settings)
    seeds = simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=click_sigma_px, seed=seed)
    clicks = [len(seeds)]
    for round_ in range(review_rounds + 1):
        write_seeds(folder, seeds, spec)
        result = run_trial(folder, settings=run_settings, progress=progress)
        for stage, seconds in result.timings_s.items():
            timings[stage] = timings.get(stage, 0.0) + seconds
        if round_ == review_rounds:
            break
        # the operator steps through what the tracker does not vouch for: lost and flagged samples
        ok = vouched(result.status2d)
        more = operator_reclicks(np.where(ok[..., None], result.tracks_px, np.nan), truth.points2d_px,
                                 truth.visible, click_sigma_px=click_sigma_px, seed=seed + 1 + round_)
        if not more:
            break
        seeds = seeds + more
        clicks.append(len(more))
    t0 = time.perf_counter()
    write_outputs(folder, result)
    timings["write outputs"] = time.perf_counter() - t0
    evaluation = evaluate_run(result, truth)
    full = int(truth.visible.sum())
    table = format_table(evaluation, timings)
    table += (f"\n\nclicks: {sum(clicks)} ({' + '.join(map(str, clicks))} over {len(clicks)} round(s)), "
              f"{100.0 * sum(clicks) / full:.1f}% of the {full} a fully manual digitization needs")
    return DemoResult(Path(folder), evaluation, timings, table, tuple(clicks), full)
