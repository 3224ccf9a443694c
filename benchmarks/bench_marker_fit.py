#!/usr/bin/env python
"""Benchmark of ``vision.fit_marker``: centres of partly hidden markers on the synthetic trial.

Run from the repository root::

    python benchmarks/bench_marker_fit.py     # writes benchmarks/results/marker_fit.{md,json}

The default two-camera trial of ``benchmarks/bench_tracking.py`` section a
(noise 3 grey levels, blur 0.8 px, limb occlusions; cached in
``benchmarks/.cache/``). Each landmark's profile is measured in each camera
at its first fully exposed frame, around its true centre, with the radius
the trackers use (twice the symmetry test's half size). Every visible
sample whose marker is partly hidden (exposure below 1, from the renderer's
truth) is fitted from a start N(0, start_px) off the truth per axis, as a
biased match would be. Errors are against the true projection. The
symmetric-centre baseline (the trackers' refinement before the fit) is run
on the same samples from the same starts.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_tracking as bt  # noqa: E402  (the shared trials and machine description)

import kinodigit  # noqa: E402
from calib import atomic_write_text  # noqa: E402
from vision import TrackerSettings, fit_marker, marker_profile  # noqa: E402
from vision.subpixel import blob_scale, symmetric_centre  # noqa: E402

BANDS = ((0.5, 0.7), (0.7, 0.9), (0.9, 1.0))


def _exposure(folder: Path, truth) -> np.ndarray:
    C, T, K = truth.visible.shape
    cams = [c.name for c in kinodigit.read_trial(folder).cameras]
    lms = list(truth.landmarks)
    ex = np.zeros((C, T, K))
    with open(folder / "truth" / "points2d.csv", newline="") as f:
        for r in csv.DictReader(f):
            ex[cams.index(r["camera"]), int(r["frame"]), lms.index(r["landmark"])] = float(r["exposure"])
    return ex


def run(start_px: float, seed: int) -> dict:
    folder, _ = bt.synthetic_trial("accuracy", {**bt.BASE_SYNTH, **bt.ACCURACY_TRIALS["accuracy"]})
    truth = kinodigit.load_truth(folder)
    P, vis = truth.points2d_px, truth.visible
    ex = _exposure(folder, truth)
    s = TrackerSettings()
    rng = np.random.default_rng(seed)
    rows, fit_s, n_fit = [], 0.0, 0
    C, T, K = vis.shape
    for c in range(C):
        frames = bt.camera_frames(folder, c)
        profiles: dict[int, object] = {}
        for t in range(T):
            img = np.asarray(frames[t], dtype=np.float32)
            for k in range(K):
                if not vis[c, t, k]:
                    continue
                half = max(3, round(1.5 * blob_scale(img, P[c, t, k])))
                if k not in profiles and ex[c, t, k] >= 0.999:
                    profiles[k] = marker_profile(img, P[c, t, k], radius_px=2.0 * half)
                    continue
                if k not in profiles or ex[c, t, k] >= 0.999:
                    continue
                start = P[c, t, k] + rng.normal(0.0, start_px, 2)
                t0 = time.perf_counter()
                fit = fit_marker(img, start, profiles[k], noise=s.fit_noise, min_inliers=s.fit_min_inliers)
                fit_s += time.perf_counter() - t0
                n_fit += 1
                sym, score = symmetric_centre(img, start, half_px=half, max_shift_px=s.snap_seeds_px + start_px * 3,
                                              min_symmetry=s.snap_min_symmetry)
                rows.append((ex[c, t, k], fit.ok, math.dist(fit.xy_px, P[c, t, k]) if fit.ok else math.nan,
                             fit.sigma_px, fit.inlier_fraction, math.dist(sym, P[c, t, k])))
        if hasattr(frames, "close"):
            frames.close()
    a = np.array(rows, dtype=float)
    out = {"trial": str(folder.relative_to(bt.REPO)), "start_px": start_px, "seed": seed, "n_fits": n_fit,
           "ms_per_fit": 1000.0 * fit_s / max(n_fit, 1), "bands": []}
    for lo, hi in BANDS:
        m = (a[:, 0] >= lo) & (a[:, 0] < hi)
        ok = m & (a[:, 1] > 0)
        e, base = a[ok, 2], a[m, 5]
        ratio = e / np.hypot(s.fit_sigma_scale * a[ok, 3] / np.maximum(a[ok, 4], 1e-3), s.sigma_floor_px)
        out["bands"].append({
            "exposure": [lo, hi], "samples": int(m.sum()), "kept": int(ok.sum()),
            "median_px": float(np.median(e)) if e.size else math.nan,
            "p99_px": float(np.percentile(e, 99)) if e.size else math.nan,
            "max_px": float(e.max()) if e.size else math.nan,
            "over_0_5_px": int((e > 0.5).sum()),
            "within_68": float(np.mean(ratio <= 1.515)) if e.size else math.nan,
            "symmetric_median_px": float(np.median(base)), "symmetric_p99_px": float(np.percentile(base, 99))})
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=HERE / "results")
    p.add_argument("--start-px", type=float, default=1.0)
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=bt.REPO).stdout.strip()
    report = {"machine": bt.machine_info(), "git": commit, "result": run(args.start_px, seed=0)}
    report["run_time_s"] = time.perf_counter() - t0
    r = report["result"]
    when = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    lines = ["# Centres of partly hidden markers: `vision.fit_marker` (issue 3)", "",
             f"Produced by `python benchmarks/bench_marker_fit.py` on {when} in {report['run_time_s']:.0f} s "
             f"(git {commit}). Every figure is computed by the script.", "",
             f"Machine: {json.dumps(report['machine'])}", "",
             f"Trial `{r['trial']}` (2 cameras, noise 3, blur 0.8 px, limb occlusions). Each partly hidden visible "
             f"sample fitted from a start N(0, {r['start_px']} px) per axis off the truth (seed {r['seed']}), with "
             "the default `TrackerSettings` (noise, inliers); profile at the landmark's first fully exposed frame. "
             "'kept': the fit's `ok`; errors of kept fits. Calibration: the share of radial errors within 1.515 "
             "times the trackers' reported per-axis sigma (`hypot(fit_sigma_scale * sigma / inliers, "
             "sigma_floor_px)`), 68.3 % for a calibrated sigma. Baseline: "
             "`vision.subpixel.symmetric_centre` from the same start.", "",
             f"{r['n_fits']} fits, {r['ms_per_fit']:.1f} ms each (one core).", "",
             "| share of the marker showing | samples | kept | median px | p99 px | max px | > 0.5 px | "
             "radial <= 1.515 sigma (68.3) | centre of symmetry: median / p99 px |",
             "|---|---|---|---|---|---|---|---|---|"]
    for b in r["bands"]:
        lo, hi = b["exposure"]
        lines.append(f"| {100 * lo:.0f}-{100 * hi:.0f} % | {b['samples']} | {b['kept']} | {b['median_px']:.3f} | "
                     f"{b['p99_px']:.3f} | {b['max_px']:.3f} | {b['over_0_5_px']} | {100 * b['within_68']:.0f} % | "
                     f"{b['symmetric_median_px']:.3f} / {b['symmetric_p99_px']:.3f} |")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "marker_fit.md", "\n".join(lines) + "\n")
    atomic_write_text(out / "marker_fit.json", json.dumps(bt._finite(report), indent=1, default=bt._json_default) + "\n")
    bt.log(f"wrote {out / 'marker_fit.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
