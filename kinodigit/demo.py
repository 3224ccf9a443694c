"""``kinodigit demo``: render a synthetic trial, seed it like an operator, run it, measure it."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .evaluate import evaluate_run, format_table, load_truth
from .pipeline import RunSettings, run_trial, write_outputs
from .synthtrial import make_synthetic_trial
from .trial import Seed, read_trial, write_seeds

__all__ = ["simulated_clicks", "run_demo", "DemoResult"]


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


@dataclass(frozen=True)
class DemoResult:
    folder: Path
    evaluation: dict
    timings_s: dict
    table: str


def run_demo(out, *, synth_settings=None, run_settings: RunSettings | None = None, click_sigma_px: float = 0.5,
             seed: int = 0, progress=None) -> DemoResult:
    """Render a default trial into ``out``, seed it with simulated clicks, run it and measure its errors.

    Parameters
    ----------
    out : str or os.PathLike
        The trial folder to create: absent, empty, or an earlier synthetic
        trial (which is replaced).
    synth_settings : vision.SynthSettings, optional
    run_settings : RunSettings, optional
    click_sigma_px : float, px
        Click error of the simulated operator (per axis).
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
    seeds = simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=click_sigma_px, seed=seed)
    write_seeds(folder, seeds, spec)
    result = run_trial(folder, settings=run_settings, progress=progress)
    t0 = time.perf_counter()
    write_outputs(folder, result)
    timings.update(result.timings_s)
    timings["write outputs"] = time.perf_counter() - t0
    evaluation = evaluate_run(result, truth)
    return DemoResult(Path(folder), evaluation, timings, format_table(evaluation, timings))
