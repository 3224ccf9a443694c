"""Run one benchmark scenario end to end and measure every stage against the ground truth.

:func:`run_scenario` renders the scenario's trial, calibrates it (or keeps
the true cameras), seeds it with one simulated click per landmark and camera,
runs the whole pipeline (:func:`kinodigit.run_trial`) and evaluates it
(:func:`kinodigit.evaluate_run`); on the same trial it runs two baselines:

``manual``
    Simulated manual digitizing: every visible sample clicked, at the truth
    plus the paper's operator error. The paper reports operator errors "up
    to 2 mm" on the digitizer, with a 10.4 mm wide film window projected 50
    times larger (520 mm); 2 mm is taken as the 95th percentile of the
    radial error of a Gaussian (per-axis sigma ``2 / 2.448 = 0.817 mm``),
    i.e. ``0.817 / 520`` of the image width: 1.61 px at 1024 px. The same
    reconstruction as ours follows.
``paper``
    The paper's own processing of our tracks: two-ray midpoint (the first
    two cameras that see the point), 3-point Gram smoothing (degree 1) of
    positions and velocities, 5-point Gram (degree 2) for accelerations.
``skimage``, ``csrt``
    Two simple trackers on the same frames and clicks
    (:mod:`kinodigit.bench.trackers`): ``skimage.feature.match_template`` of
    the click's patch around the last position, and OpenCV's CSRT tracker,
    each from every landmark's first click in a camera, forward. The
    template is the tracker's default size scaled to the image (25 px
    square at 1024 px), the skimage window 2.5 % of the image width either
    way. They report no confidence, so everything they track counts as
    vouched for; the same reconstruction as ours follows.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from calib import Status, project, read_calibration, vouched
from vision import TrackerSettings, open_frames
from kinematics import (
    RIGID_PAIRS,
    body_com,
    butterworth_smooth,
    gram_smooth,
    ray_midpoint,
)

from ..calibrate import calibrate_trial, write_calibration_outputs
from ..simulated_operator import simulated_clicks
from ..evaluate import error_stats, evaluate_run, load_truth
from ..pipeline import RunResult, run_trial, write_outputs
from ..reconstruct import Reconstruction, reconstruct
from ..settings import RunSettings
from ..synthtrial import make_synthetic_trial
from ..trial import frames_path, read_trial, seeds_by_camera, write_seeds
from .scenarios import Scenario
from .trackers import run_csrt, run_skimage

__all__ = ["ScenarioResult", "run_scenario", "operator_sigma_px", "METHODS"]

#: The paper's operator error on the digitizer (mm), its film window width (mm) and projector magnification.
OPERATOR_ERROR_MM, FILM_WINDOW_MM, PROJECTOR_MAGNIFICATION = 2.0, 10.4, 50.0
METHODS = ("ours", "manual", "paper", "skimage", "csrt")
CLICK_SIGMA_PX, CLICK_SEED = 0.5, 0


def operator_sigma_px(image_width_px: float) -> float:
    """Per-axis sigma of the paper's operator error in the image, px (see the module docstring).

    Examples
    --------
    >>> round(operator_sigma_px(1024), 2)
    1.61
    """
    sigma_mm = OPERATOR_ERROR_MM / math.sqrt(-2.0 * math.log(0.05))  # 95 % of radial errors within 2 mm
    return sigma_mm * image_width_px / (FILM_WINDOW_MM * PROJECTOR_MAGNIFICATION)


@dataclass(frozen=True)
class ScenarioResult:
    """What :func:`run_scenario` measured.

    Attributes
    ----------
    scenario : Scenario
    metrics : dict method -> dict name -> float
        Errors per method (``METHODS``); names in :func:`_metrics`.
    per_landmark_mm : dict method -> (K,) float
        RMS 3-D error (unsmoothed) per landmark, mm.
    timings_s : dict stage -> s
    calibration : dict
        Errors of the estimated cameras (empty with the true ones).
    n_frames, n_cameras : int
    clicks : int
        Simulated clicks given to the tracker.
    landmarks : tuple of str
    plots : dict
        Arrays for the report's figures (stick figure, residuals, reprojection).
    """

    scenario: Scenario
    metrics: dict
    per_landmark_mm: dict
    timings_s: dict
    calibration: dict
    n_frames: int
    n_cameras: int
    clicks: int
    landmarks: tuple
    plots: dict = field(default_factory=dict)


def _segment_sd_mm(points_m, landmarks) -> float:
    """Mean over rigid segments of the standard deviation of their length over the frames, mm (Table 3)."""
    index = {n: i for i, n in enumerate(landmarks)}
    sds = []
    for _, a, b in RIGID_PAIRS:
        if a in index and b in index:
            length = np.linalg.norm(points_m[:, index[a]] - points_m[:, index[b]], axis=-1)
            length = length[np.isfinite(length)]
            if length.size >= 3:
                sds.append(float(np.std(length, ddof=1)))
    return 1000.0 * float(np.mean(sds)) if sds else math.nan


def _metrics(ev: dict, recon, truth, landmarks) -> dict:
    rows = ev["rows"]
    out = {"lost_fraction": ev["lost_fraction"], "unflagged_gross": ev["unflagged_gross"],
           "com_frames": ev["com_frames"]}
    for key, row in (("2d_px", "2-D vouched-for (px)"), ("3d_mm", "3-D unsmoothed (mm)"),
                     ("3d_smoothed_mm", "3-D smoothed (mm)"), ("com_mm", "CoM (mm)"), ("velocity_m_s", "velocity (m/s)"),
                     ("acceleration_m_s2", "acceleration (m/s^2)"), ("com_velocity_m_s", "CoM velocity (m/s)"),
                     ("com_acceleration_m_s2", "CoM acceleration (m/s^2)")):
        st = rows[row]
        out.update({f"{key}_rms": st.rms, f"{key}_p95": st.p95, f"{key}_max": st.max, f"{key}_n": st.n})
    # over the triangulated points only (gap-filled ones left out), so methods with and without gap filling compare
    measured = np.isfinite(recon.raw_m).all(axis=-1) & (np.asarray(recon.status3d) != int(Status.INTERPOLATED))
    err = np.where(measured, 1000.0 * np.linalg.norm(recon.raw_m - truth.positions_m, axis=-1), np.nan)
    st = error_stats(err)
    out.update({"3d_measured_mm_rms": st.rms, "3d_measured_mm_p95": st.p95, "3d_measured_mm_max": st.max,
                "3d_measured_mm_n": st.n})
    out["segment_sd_mm"] = _segment_sd_mm(recon.points_m, landmarks)
    out["segment_sd_true_mm"] = _segment_sd_mm(truth.positions_m, landmarks)
    return out


def _per_landmark_mm(raw_m, truth) -> np.ndarray:
    err = np.linalg.norm(raw_m - truth.positions_m, axis=-1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a landmark never reconstructed: NaN
        return 1000.0 * np.sqrt(np.nanmean(err**2, axis=0))


def _paper_processing(tracks, status, cameras, fps, landmarks, table) -> Reconstruction:
    """Ray midpoint of the first two views that see each point; Gram 3-point (and 5-point) smoothing."""
    C, T, K, _ = tracks.shape
    ok = vouched(status) & np.isfinite(tracks[..., 0])
    raw, gap = np.full((T, K, 3), np.nan), np.full((T, K), np.nan)
    n_cams = ok.sum(axis=0)
    done = np.zeros((T, K), bool)
    for i in range(C):
        for j in range(i + 1, C):
            use = ok[i] & ok[j] & ~done
            if use.any():
                pts, g = ray_midpoint(np.stack([tracks[i][use], tracks[j][use]]), [cameras[i], cameras[j]])
                raw[use], gap[use] = pts, g
                done |= use
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # runs shorter than the window stay NaN
        s3 = gram_smooth(raw, fps=fps, window=3, polyorder=1)
        s5 = gram_smooth(raw, fps=fps, window=5, polyorder=2)
    st3 = np.where(done, int(Status.TRACKED), int(Status.MISSING)).astype(np.int8)
    return Reconstruction(
        time_s=np.arange(T) / fps, raw_m=raw, reproj_px=np.full((T, K), np.nan), ray_gap_m=gap,
        n_cameras=n_cams, status3d=st3, points_m=s3.position, velocity_m_s=s3.velocity,
        acceleration_m_s2=s5.acceleration, com_m=body_com(s3.position, landmarks, table),
        com_velocity_m_s=body_com(s3.velocity, landmarks, table),
        com_acceleration_m_s2=body_com(s5.acceleration, landmarks, table), notes=(), timings_s={})


def _tracker_baseline(fn, folder, spec, seeds, result, settings) -> RunResult:
    """One of :mod:`kinodigit.bench.trackers` on every camera of the trial, then our reconstruction."""
    C = len(spec.cameras)
    per_cam = seeds_by_camera(seeds, C)
    width = float(result.cameras[0].image_size[0])
    half = int(round(TrackerSettings().template_half_px * width / 1024))
    kw = {"half_px": half, "radius_px": int(round(0.025 * width))} if fn is run_skimage else {"half_px": half}
    K = len(spec.landmarks)
    out = []
    for c, cam in enumerate(spec.cameras):
        with open_frames(frames_path(folder, cam), camera=cam.name) as frames:
            out.append(fn(frames, per_cam[c], K, **kw))
    xy = np.stack([o[0] for o in out])
    st = np.stack([o[1] for o in out]).astype(np.int8)
    rec = reconstruct(xy, st, result.cameras, fps=spec.fps, landmarks=spec.landmarks, settings=settings,
                      body=spec.body)
    T = xy.shape[1]
    return RunResult(spec, result.cameras, xy, np.ones((C, T, K)), np.full((C, T, K), np.nan), st, rec, settings, {})


def _table3(raw_m, truth, landmarks, fps: float, cutoff_hz: float) -> dict:
    """The paper's Table 3 statistic on our points: the left forearm's length over the frames, mean and SD (mm).

    Unsmoothed, 3-point Gram (degree 1) and zero-lag Butterworth at ``cutoff_hz``, each of our raw 3-D
    points; and the truth's (the synthetic forearm is rigid: its SD is 0 up to rounding).
    """
    i, j = landmarks.index("l_elbow"), landmarks.index("l_wrist")

    def stats(points):
        length = 1000.0 * np.linalg.norm(points[:, i] - points[:, j], axis=-1)
        length = length[np.isfinite(length)]
        return (float(np.mean(length)), float(np.std(length, ddof=1))) if length.size >= 3 else (math.nan, math.nan)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # runs shorter than a window stay NaN
        gram = gram_smooth(raw_m, fps=fps, window=3, polyorder=1).position
        butter = butterworth_smooth(raw_m, fps=fps, cutoff_hz=cutoff_hz).position
    return {"no smoothing": stats(raw_m), "3-point Gram": stats(gram), "Butterworth": stats(butter),
            "truth": stats(truth.positions_m)}


def _calibration_errors(estimated, true, truth) -> dict:
    """Centre, focal and reprojection errors of estimated cameras against the true ones."""
    out = {}
    for c, (e, t) in enumerate(zip(estimated, true)):
        dist = float(np.linalg.norm(t.center_m))
        pts = truth.positions_m.reshape(-1, 3)
        reproj = np.linalg.norm(project(pts, e) - project(pts, t), axis=-1)
        out[t.name] = {"centre_error_m": float(np.linalg.norm(e.center_m - t.center_m)),
                       "centre_error_pct": 100.0 * float(np.linalg.norm(e.center_m - t.center_m)) / dist,
                       "focal_error_pct": 100.0 * (e.fx_px - t.fx_px) / t.fx_px,
                       "landmark_reprojection_rms_px": float(np.sqrt(np.mean(reproj**2)))}
    return out


def run_scenario(scenario: Scenario, folder, *, settings: RunSettings | None = None, progress=None,
                 trackers: bool = True) -> ScenarioResult:
    """Render, calibrate, seed, run and evaluate one scenario in ``folder`` (replaced if it exists).

    Parameters
    ----------
    scenario : Scenario
    folder : path
        The trial folder to make.
    settings : RunSettings, optional
        The pipeline's settings (default ``RunSettings()``).
    progress : callable (stage, done, total), optional
    trackers : bool
        Also run the ``skimage`` and ``csrt`` baselines (CSRT takes about
        10 ms per landmark and frame on this machine).

    Returns
    -------
    ScenarioResult
    """
    if scenario.calibration not in ("true", "estimated"):
        raise ValueError(f"scenario.calibration: expected 'true' or 'estimated', got {scenario.calibration!r}")
    settings = settings or RunSettings()
    timings = {}
    t0 = time.perf_counter()
    folder = make_synthetic_trial(folder, settings=scenario.synth_settings(), replace=True, progress=progress)
    timings["render"] = time.perf_counter() - t0
    truth = load_truth(folder)
    spec = read_trial(folder)
    true_cams = read_calibration(Path(folder) / "truth" / "cameras.toml")
    calib_errors = {}
    if scenario.calibration == "estimated":
        t0 = time.perf_counter()
        cal = calibrate_trial(folder, method="dlt")
        write_calibration_outputs(folder, cal)
        timings["calibrate"] = time.perf_counter() - t0
        calib_errors = _calibration_errors(cal.cameras, true_cams, truth)
    seeds = simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=CLICK_SIGMA_PX, seed=CLICK_SEED)
    write_seeds(folder, seeds, spec)
    result = run_trial(folder, settings=settings, progress=progress, resume=False)
    timings.update(result.timings_s)
    t0 = time.perf_counter()
    write_outputs(folder, result)  # the trial can be opened in kinodigit review
    timings["write outputs"] = time.perf_counter() - t0
    lm = truth.landmarks
    metrics, per_lm = {}, {}
    ev = evaluate_run(result, truth)
    metrics["ours"], per_lm["ours"] = _metrics(ev, result.recon, truth, lm), _per_landmark_mm(result.recon.raw_m, truth)

    # manual digitizing: every visible sample clicked with the paper's operator error
    rng = np.random.default_rng(CLICK_SEED + 1)
    C, T, K = truth.visible.shape
    sig = operator_sigma_px(float(result.cameras[0].image_size[0]))
    manual = np.where(truth.visible[..., None], truth.points2d_px + rng.normal(0.0, sig, truth.points2d_px.shape),
                      np.nan)
    st_manual = np.where(truth.visible, int(Status.SEEDED), int(Status.MISSING)).astype(np.int8)
    t0 = time.perf_counter()
    rec_m = reconstruct(manual, st_manual, result.cameras, fps=spec.fps, landmarks=lm, settings=settings,
                        sigma_px=np.full((C, T, K), sig))
    timings["manual baseline"] = time.perf_counter() - t0
    run_m = RunResult(spec, result.cameras, manual, np.ones((C, T, K)), np.full((C, T, K), sig), st_manual, rec_m,
                      settings, {})
    metrics["manual"], per_lm["manual"] = (_metrics(evaluate_run(run_m, truth), rec_m, truth, lm),
                                           _per_landmark_mm(rec_m.raw_m, truth))
    metrics["manual"]["clicks"] = int(truth.visible.sum())
    metrics["manual"]["operator_sigma_px"] = sig

    # the paper's processing of our tracks
    t0 = time.perf_counter()
    rec_p = _paper_processing(result.tracks_px, result.status2d, result.cameras, spec.fps, lm,
                              result.recon.body.table)
    timings["paper baseline"] = time.perf_counter() - t0
    run_p = RunResult(spec, result.cameras, result.tracks_px, result.score, result.sigma_px, result.status2d, rec_p,
                      settings, {})
    metrics["paper"], per_lm["paper"] = (_metrics(evaluate_run(run_p, truth), rec_p, truth, lm),
                                         _per_landmark_mm(rec_p.raw_m, truth))
    for name, fn in (("skimage", run_skimage), ("csrt", run_csrt)) if trackers else ():
        t0 = time.perf_counter()
        run_b = _tracker_baseline(fn, folder, spec, seeds, result, settings)
        timings[f"{name} baseline"] = time.perf_counter() - t0
        metrics[name], per_lm[name] = (_metrics(evaluate_run(run_b, truth), run_b.recon, truth, lm),
                                       _per_landmark_mm(run_b.recon.raw_m, truth))
        metrics[name]["clicks"] = len(seeds)
    metrics["ours"]["clicks"] = metrics["paper"]["clicks"] = len(seeds)
    n_views = C * T
    metrics["ours"]["flagged_fraction"] = float((result.status2d == Status.PREDICTED).sum() / max(n_views * K, 1))
    track_s = sum(v for k, v in result.timings_s.items() if k.startswith("track") or k == "tracklets")
    metrics["ours"]["track_frames_per_s"] = n_views / track_s if track_s > 0 else math.nan

    table3 = _table3(result.recon.raw_m, truth, lm, spec.fps, settings.smoothing.cutoff_hz)
    mid = [T // 4, T // 2, (3 * T) // 4]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        reproj_rms = np.sqrt(np.nanmean(result.recon.reproj_px**2, axis=1))
    plots = {"stick_frames": mid, "stick_truth_m": truth.positions_m[mid], "stick_ours_m": result.recon.points_m[mid],
             "raw_ours_m": result.recon.raw_m, "fps": spec.fps, "reproj_rms_px": reproj_rms, "table3": table3}
    return ScenarioResult(scenario, metrics, per_lm, timings, calib_errors, T, C, len(seeds), lm, plots)
