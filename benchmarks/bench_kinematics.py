#!/usr/bin/env python
"""Benchmark of the processing and kinematics stage (issue 5).

Run from the repository root::

    python benchmarks/bench_kinematics.py      # ~1-2 min, writes benchmarks/results/kinematics.md

No frames are rendered: the synthetic athlete's exact 3-D motion
(``vision.synth.body_motion``) is projected through the default demo cameras
(3 cameras at 120 degrees, 1024x768, 100 frames/s, 1.2 s), hidden where the
renderer's geometry says a marker is occluded (``marker_exposure``), and
perturbed by Gaussian pixel noise. This isolates the stages after tracking;
the lead reruns the CoM rows with real tracking.

Sections:

a. triangulation: 3-D RMS error against the first-order propagated error,
   two cameras at 30..178 degrees, 0.5 px noise, 2000 points;
b. gap filling on Winter's raw walking data (real digitizing noise):
   linear vs cubic (the paper's formula for 1-frame gaps), gap lengths 1..5;
c. smoothing choice on 0.15 px noise: automatic (residual analysis, GCV
   splines) against every fixed Butterworth cut-off from 4 to 20 Hz;
d. CoM position, velocity, acceleration errors of the default settings at
   0.15 px (the tracker's target accuracy) over 5 noise seeds, with the
   reconstruct wall time;
e. outlier views (2 % of samples displaced by 5-30 px): linear against robust triangulation.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from calib import Status, look_at_camera, project  # noqa: E402
from kinematics import body_com, butterworth, fill_gaps, load_segment_table, triangulate_robust  # noqa: E402
from kinodigit.reconstruct import reconstruct  # noqa: E402
from kinodigit.settings import RunSettings, settings_from_dict  # noqa: E402
from vision.synth import (  # noqa: E402
    LANDMARKS,
    VISIBLE_EXPOSURE,
    SynthSettings,
    body_motion,
    build_cameras,
    frame_times_s,
    marker_exposure,
)

TRIM = 5  # frames left out at each end for derivative errors (end effects are reported by the max)


def section_a():
    rows = []
    rng = np.random.default_rng(0)
    kw = dict(target_m=(0, 0, 1), image_size=(1024, 768), focal_px=2500.0)
    for ang in (30, 60, 90, 120, 150, 170, 178):
        a = np.deg2rad(ang)
        cams = [look_at_camera("A", position_m=(40, 0, 1.5), dist=(-0.08, 0.01, 0.0, 0.0), **kw),
                look_at_camera("B", position_m=(40 * np.cos(a), 40 * np.sin(a), 1.2), **kw)]
        X = rng.uniform(-1, 1, (2000, 3)) + [0, 0, 1]
        px = np.stack([project(X, c) for c in cams])
        tri = triangulate_robust(px + rng.normal(0, 0.5, px.shape), cams, sigma_px=0.5)
        err = np.sqrt(np.mean(np.sum((tri.points_m - X) ** 2, -1)))
        prop = np.sqrt(np.mean(tri.sigma_m**2))
        med = np.median(np.linalg.norm(tri.points_m - X, axis=-1) / tri.sigma_m)
        rows.append(f"| {ang} | {1000 * err:.2f} | {1000 * prop:.2f} | {err / prop:.3f} | {med:.3f} |")
    return "\n".join([
        "## a. Triangulation: measured vs propagated 3-D error",
        "",
        "Two cameras 40 m from the volume (f = 2500 px, one with k1 = -0.08), 2000 points in a 2 m cube,",
        "0.5 px noise per axis; `triangulate_robust` (ML refinement, first-order covariance).",
        "Acceptance: RMS within 1.2x the propagated error from 30 to 150 degrees.",
        "",
        "| angle (deg) | 3-D RMS error (mm) | propagated (mm) | ratio | median error / own sigma |",
        "|---:|---:|---:|---:|---:|",
        *rows,
        "",
        "At 178 degrees the rays of points near the baseline are nearly parallel: the RMS is dominated by",
        "a few points whose propagated sigma is itself huge (the covariance says so; nothing breaks),",
        "and the per-point median of |error| / sigma stays at its Gaussian value, between 0.67 (one dominant",
        "axis, as for distant cameras) and 0.89 (isotropic).",
        "",
    ])


def section_b():
    d = np.loadtxt(ROOT / "tests" / "data" / "WinterTableA1.txt", skiprows=2)[:, 2:]
    fps = 69.9
    ref = butterworth(d, fps=fps, cutoff_hz=6.0)
    sigma = np.sqrt(np.mean((d - ref)[5:-5] ** 2))
    rows = []
    for gap in (1, 2, 3, 4, 5):
        res = {}
        for method in ("linear", "cubic"):
            errs = []
            for s in range(5, d.shape[0] - gap - 5):
                h = d.copy()
                h[s : s + gap] = np.nan
                f, _ = fill_gaps(h, max_gap=5, method=method)
                errs.append(f[s : s + gap] - ref[s : s + gap])
            res[method] = np.sqrt(np.mean(np.concatenate(errs) ** 2))
        rows.append(f"| {gap} | {res['linear']:.3f} ({res['linear'] / sigma:.2f}) | {res['cubic']:.3f} ({res['cubic'] / sigma:.2f}) "
                    f"| {res['linear'] / res['cubic']:.2f} |")
    # the paper's end-point formula f1 = 3 f2 - 3 f3 + f4 against a linear extrapolation 2 f2 - f3
    e_q, e_l = [], []
    for col in range(d.shape[1]):
        for s in range(0, d.shape[0] - 4):
            f2, f3, f4 = d[s + 1 : s + 4, col]
            e_q.append(3 * f2 - 3 * f3 + f4 - ref[s, col])
            e_l.append(2 * f2 - f3 - ref[s, col])
    eq, el = np.sqrt(np.mean(np.square(e_q))), np.sqrt(np.mean(np.square(e_l)))
    return "\n".join([
        "## b. Gap filling on Winter's raw walking data",
        "",
        f"Winter (Table A.1), 16 coordinates, 106 frames at 69.9 frames/s, digitizing noise sigma = {sigma:.3f} cm",
        "(RMS residual from Winter's 6 Hz Butterworth, also the reference for the errors). Every gap position",
        "5 frames from the ends; error in cm (and in noise sigmas). The 1-frame cubic is the paper's",
        "f3 = (4 f2 + 4 f4 - f1 - f5) / 6. Acceptance: 3-5 frame gaps within 3 sigma.",
        "",
        "| gap (frames) | linear, cm (sigma) | cubic, cm (sigma) | linear / cubic |",
        "|---:|---:|---:|---:|",
        *rows,
        "",
        f"End point (one missing first sample): the paper's quadratic 3 f2 - 3 f3 + f4 errs by {eq:.3f} cm"
        f" ({eq / sigma:.1f} sigma), a linear extrapolation 2 f2 - f3 by {el:.3f} cm ({el / sigma:.1f} sigma):",
        "on noisy data extrapolation amplifies the noise (weights 3, -3, 1: sqrt(19) = 4.4x), which is why",
        "`fill_gaps` extrapolates only when asked (`end_points=True`).",
        "On these noisy data the cubic beats the line by 1.06-1.6x for 3-5 frame gaps and loses for 1-2",
        "frame gaps (its weights amplify the nodes' own noise more than the line's).",
        "",
        *_synthetic_gap_rows(),
        "",
    ])


def _synthetic_gap_rows():
    """Linear vs cubic on the synthetic athlete's exact 3-D motion (no noise): interpolation error only."""
    t = frame_times_s(SynthSettings())
    X = body_motion(t)[0]
    rows = ["Same comparison on the synthetic athlete's exact 3-D trajectories (23 landmarks, 100 frames/s, no noise:",
            "the interpolation error alone), RMS over every second gap position:", "",
            "| gap (frames) | linear (mm) | cubic (mm) | linear / cubic |", "|---:|---:|---:|---:|"]
    for gap in (1, 3, 5):
        res = {}
        for method in ("linear", "cubic"):
            errs = []
            for s in range(3, X.shape[0] - gap - 3, 2):
                h = X.copy()
                h[s : s + gap] = np.nan
                f, _ = fill_gaps(h, max_gap=5, method=method)
                errs.append(np.linalg.norm(f[s : s + gap] - X[s : s + gap], axis=-1).ravel())
            res[method] = 1000 * np.sqrt(np.mean(np.concatenate(errs) ** 2))
        rows.append(f"| {gap} | {res['linear']:.3f} | {res['cubic']:.3f} | {res['linear'] / res['cubic']:.1f} |")
    return rows


def _scene():
    s = SynthSettings(n_cameras=3, angle_deg=120.0, image_size=(1024, 768))
    cams = build_cameras(s)
    t = frame_times_s(s)
    X, V, A = body_motion(t)
    vis = np.array([[marker_exposure(X[i], c, marker_radius_m=s.marker_radius_m) >= VISIBLE_EXPOSURE
                     for i in range(len(t))] for c in cams])
    px = np.stack([project(X, c) for c in cams])
    table = load_segment_table(sex="male")
    lm = tuple(LANDMARKS)
    truth = (body_com(X, lm, table), body_com(V, lm, table), body_com(A, lm, table))
    return s, cams, px, vis, truth, X


def _errors(rec, truth):
    sl = slice(TRIM, -TRIM)
    def rms(a, b):
        return float(np.sqrt(np.nanmean(np.sum((a - b) ** 2, -1))))
    return (1000 * rms(rec.com_m, truth[0]), rms(rec.com_velocity_m_s[sl], truth[1][sl]),
            rms(rec.com_acceleration_m_s2[sl], truth[2][sl]))


def _run(scene, settings, noise_px, seed):
    s, cams, px, vis, truth, _ = scene
    rng = np.random.default_rng(seed)
    tracks = np.where(vis[..., None], px + rng.normal(0, noise_px, px.shape), np.nan)
    status = np.where(vis, Status.TRACKED, Status.MISSING).astype(np.int8)
    t0 = time.perf_counter()
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        rec = reconstruct(tracks, status, cams, fps=s.fps, landmarks=tuple(LANDMARKS), settings=settings,
                          sigma_px=np.full(vis.shape, noise_px))
    return rec, time.perf_counter() - t0


def section_c(scene, seeds=(1, 2, 3)):
    noise = 0.15
    results = {}
    for fc in (4, 6, 8, 10, 12, 15, 20):
        results[f"butterworth {fc} Hz"] = np.mean([_errors(_run(scene, settings_from_dict({"smoothing": {"method": "butterworth", "cutoff_hz": float(fc)}}), noise, sd)[0], scene[4]) for sd in seeds], axis=0)
    for name in ("auto", "spline", "quintic"):
        results[name] = np.mean([_errors(_run(scene, settings_from_dict({"smoothing": {"method": name}}), noise, sd)[0], scene[4]) for sd in seeds], axis=0)
    results["quintic, classic GCV (gamma 1)"] = np.mean([_errors(_run(scene, settings_from_dict({"smoothing": {"method": "quintic", "gcv_gamma": 1.0}}), noise, sd)[0], scene[4]) for sd in seeds], axis=0)
    results["quintic on the 2-D tracks"] = np.mean([_errors(_run(scene, settings_from_dict({"smoothing": {"space": "2d"}}), noise, sd)[0], scene[4]) for sd in seeds], axis=0)
    results["butterworth 15 Hz on the 2-D tracks"] = np.mean([_errors(_run(scene, settings_from_dict({"smoothing": {"method": "butterworth", "cutoff_hz": 15.0, "space": "2d"}}), noise, sd)[0], scene[4]) for sd in seeds], axis=0)
    results["gram 11/3"] = np.mean([_errors(_run(scene, settings_from_dict({"smoothing": {"method": "gram"}}), noise, sd)[0], scene[4]) for sd in seeds], axis=0)
    fixed = {k: v for k, v in results.items() if k.startswith("butterworth") and "2-D" not in k}
    best = [min(fixed.values(), key=lambda v: v[i])[i] for i in range(3)]
    best_name = [min(fixed, key=lambda k: fixed[k][i]) for i in range(3)]
    rows = [f"| {k} | {v[0]:.3f} | {v[1]:.4f} | {v[2]:.3f} |" for k, v in results.items()]
    lines = [
        "## c. Automatic smoothing against the best hand-tuned cut-off",
        "",
        f"True projections + {noise} px noise (seeds {list(seeds)}, mean of the RMS), 3 cameras, 100 frames/s,",
        "occlusion from the renderer's geometry, gaps <= 10 frames filled. CoM errors over the trial",
        f"(velocity and acceleration without {TRIM} frames at each end).",
        "",
        "`auto` is Butterworth with a cut-off per coordinate by residual analysis; `spline`/`quintic` are GCV",
        "splines with the pipeline's default GCV gamma 1.4 (Kim and Gu 2004; 1.0, 1.4 and 2.0 were tried, the",
        "published 1.4 was best and is the default). \"On the 2-D tracks\": each camera's tracks smoothed before",
        "triangulation, the 3-D result then differentiated by a 5-frame cubic Gram fit.",
        "",
        "| smoother | CoM (mm) | CoM velocity (m/s) | CoM acceleration (m/s^2) |",
        "|---|---:|---:|---:|",
        *rows,
        "",
        "Best fixed cut-off per quantity: " + ", ".join(f"{q} {n} ({b:.4g})" for q, n, b in zip(("position", "velocity", "acceleration"), best_name, best)) + ".",
        "",
    ]
    for name in ("auto", "quintic"):
        ratio = results[name] / np.array(best)
        lines.append(f"`{name}` / best fixed: position {ratio[0]:.2f}, velocity {ratio[1]:.2f}, acceleration {ratio[2]:.2f}.")
    lines.append("")
    return "\n".join(lines), results


def section_d(scene, seeds=(11, 12, 13, 14, 15)):
    rows, times = [], []
    errs = []
    for sd in seeds:
        rec, dt = _run(scene, RunSettings(), 0.15, sd)
        errs.append(_errors(rec, scene[4]))
        times.append(dt)
    e = np.array(errs)
    rec = _run(scene, RunSettings(), 0.15, seeds[0])[0]
    com_sigma = np.sqrt(np.trace(rec.com_state_cov[:, :3, :3], axis1=-2, axis2=-1))
    acc_sigma = np.sqrt(np.trace(rec.com_state_cov[:, 6:, 6:], axis1=-2, axis2=-1))
    for name, i, target, unit in (("CoM position", 0, 5.0, "mm"), ("CoM velocity", 1, 0.05, "m/s"), ("CoM acceleration", 2, 1.0, "m/s^2")):
        rows.append(f"| {name} ({unit}) | {e[:, i].mean():.4g} | {e[:, i].max():.4g} | {target} | {'yes' if e[:, i].max() <= target else 'no'} |")
    return "\n".join([
        "## d. Default settings at the tracker's target accuracy",
        "",
        f"`RunSettings()` (smoother `quintic`, GCV gamma 1.4, robust triangulation), 0.15 px noise, seeds {list(seeds)}.",
        "",
        "| quantity | mean RMS | worst seed | target | met |",
        "|---|---:|---:|---:|---|",
        *rows,
        "",
        f"Propagated CoM position sigma (median over frames): {1000 * np.nanmedian(com_sigma):.3f} mm; "
        f"CoM acceleration sigma: {np.nanmedian(acc_sigma[TRIM:-TRIM]):.3f} m/s^2 (the noise part only; the",
        "smoother's bias is not in it).",
        f"`reconstruct` wall time (69 coordinates x 121 frames, 3 cameras): median {np.median(times):.2f} s.",
        "",
    ])


def section_e(scene, seeds=(21, 22, 23)):
    """Outlier views: 2 % of the 2-D samples displaced by 5-30 px (wrong re-acquisitions)."""
    s, cams, px, vis, truth, X = scene
    rows = []
    cases = (
        ("linear (DLT)", settings_from_dict({"reconstruction": {"triangulation": "linear"}}), 0.15),
        ("robust, views only (keep inconsistent points)", settings_from_dict({"reconstruction": {"drop_inconsistent": False}}), 0.15),
        ("robust (default: reject views, drop inconsistent points)", RunSettings(), 0.15),
        ("robust, true noise 0.45 px but 0.15 claimed", RunSettings(), 0.45),
        ("robust, 0.45 px, 0.15 claimed, no sigma check", settings_from_dict({"reconstruction": {"check_sigma": False}}), 0.45),
    )
    for name, settings, noise in cases:
        e3, ecom, eacc, rej = [], [], [], []
        for sd in seeds:
            rng = np.random.default_rng(sd)
            tracks = np.where(vis[..., None], px + rng.normal(0, noise, px.shape), np.nan)
            bad = vis & (rng.random(vis.shape) < 0.02)
            ang = rng.uniform(0, 2 * np.pi, bad.sum())
            mag = rng.uniform(5, 30, bad.sum())
            tracks[bad] += np.c_[mag * np.cos(ang), mag * np.sin(ang)]
            status = np.where(vis, Status.TRACKED, Status.MISSING).astype(np.int8)
            import warnings
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                rec = reconstruct(tracks, status, cams, fps=s.fps, landmarks=tuple(LANDMARKS), settings=settings,
                                  sigma_px=np.full(vis.shape, 0.15))
            e3.append(1000 * np.sqrt(np.nanmean(np.sum((rec.raw_m - X) ** 2, -1))))
            c = _errors(rec, truth)
            ecom.append(c[0])
            eacc.append(c[2])
            rej.append(int(rec.rejected.sum()) / max(int(bad.sum()), 1))
        rows.append(f"| {name} | {np.mean(e3):.2f} | {np.mean(ecom):.3f} | {np.mean(eacc):.3f} | {np.mean(rej):.2f} |")
    return "\n".join([
        "## e. Outlier views",
        "",
        f"As d, plus 2 % of the visible 2-D samples displaced by 5-30 px in a random direction (seeds {list(seeds)});",
        "every sample claims sigma = 0.15 px. Rejected / displaced counts views rejected per displaced sample",
        "(a displaced sample in a point seen by two views only cannot be rejected: the default drops such",
        "inconsistent points, and gap filling bridges them). The last two rows claim sigma 3x too small: the",
        "a posteriori variance factor (`check_sigma`) finds it and rescales the sigmas before testing.",
        "",
        "| triangulation | raw 3-D RMS (mm) | CoM (mm) | CoM acceleration (m/s^2) | rejected / displaced |",
        "|---|---:|---:|---:|---:|",
        *rows,
        "",
    ])


def main() -> int:
    t0 = time.perf_counter()
    parts = ["# Kinematics benchmark (issue 5)", "",
             "Produced by `python benchmarks/bench_kinematics.py` (no rendering; see its docstring).", ""]
    parts.append(section_a())
    parts.append(section_b())
    scene = _scene()
    c_text, _ = section_c(scene)
    parts.append(c_text)
    parts.append(section_d(scene))
    parts.append(section_e(scene))
    parts.append(f"Total benchmark time {time.perf_counter() - t0:.0f} s on this machine.\n")
    out = ROOT / "benchmarks" / "results" / "kinematics.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(parts))
    print(out.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
