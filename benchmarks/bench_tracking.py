#!/usr/bin/env python
"""Benchmark of the 2-D tracker (issue 3): accuracy, speed, scaling and memory.

Run from the repository root::

    python benchmarks/bench_tracking.py           # full run, writes benchmarks/results/tracking.{md,json}
    python benchmarks/bench_tracking.py --quick   # about 4 min when it renders its trials, less once they
                                                  # are cached; writes benchmarks/.cache/results-quick/

The full run took 14 min on the shared 2-CPU machine with its trials already
rendered in ``benchmarks/.cache/`` (rendering them all takes about 6 min
more); OpenCV CSRT alone takes 5-9 min: it is timed once.

Synthetic trials are rendered by ``kinodigit.make_synthetic_trial`` into
``benchmarks/.cache/`` (git-ignored) and reused while their settings and the
renderer's source are unchanged. Every trial is seeded like an operator would:
one click per landmark per camera at its first visible frame, truth plus
0.5 px Gaussian noise per axis (``kinodigit.simulated_operator.simulated_clicks``, seed 0).

Sections:

a. accuracy (``kinodigit.tracking_accuracy``) of ``vision.track_camera`` per
   camera, ``vision.multiview.track_trial(rounds=0)`` (cameras independent) and
   ``vision.multiview.track_trial(rounds=3)`` (cross-camera re-acquisition and
   run-level cross-check, the default) side by side on the same clicks, on
   the default 1024x768 two-camera trial and a three-camera trial (120
   degrees apart), with wall time and the anchors added (each checked
   against the truth); then ``track_camera`` versus image noise and blur;
b. speed on one core, every method in the same loop on the same 1280x960 PNG
   frames (decode only, ours, ``skimage.feature.match_template``, OpenCV
   CSRT, hold-last-position), with each method's accuracy;
c. scaling: ``vision.multiview.track_trial(rounds=0)`` with ``workers=2`` (one camera
   per process) against ``workers=1``;
d. peak memory (VmHWM) of tracking 100 versus 1000 frames, each in a fresh
   subprocess.

One-core figures: the script sets ``OMP_NUM_THREADS`` (and the BLAS
variants) to 1 before numpy is imported and calls ``cv2.setNumThreads(1)``
in every process. Timings are the best of several repeats (the machine may
be shared); CSRT, by far the slowest, is timed once in the full run.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse
import dataclasses
import hashlib
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import kinodigit
import numpy as np
import vision
import vision.multiview
import vision.synth
from vision.multiview import TrackingSettings
from calib import Status, atomic_write_text
from kinodigit import (
    accuracy_table,
    load_truth,
    make_synthetic_trial,
    read_trial,
    seeds_by_camera,
    synth_settings_from_options,
    tracking_accuracy,
    write_seeds,
)
from kinodigit.simulated_operator import simulated_clicks
from kinodigit.trial import frames_path
from vision import TrackerSettings, open_frames, track_camera

from bench_constants import (
    BASE_SYNTH,
    CLICK_SEED,
    CLICK_SIGMA_PX,
    GROSS_PX,
    TRACK_TRIAL_ROUNDS,
)
from tracking_baselines import (
    PrimitiveClock,
    run_csrt,
    run_decode,
    run_hold,
    run_ours,
    run_ours_cached,
    run_ours_run_clicks,
    run_skimage,
    run_start_seeds,
    time_primitives,
)
from tracking_report import machine_info, markdown, speed_table

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
CACHE = HERE / ".cache"


FULL = {
    "accuracy_duration_s": 1.2,  # the whole default turn (121 frames)
    "sweep_duration_s": 0.6,
    "speed_duration_s": 1.2,
    "speed_image_size": (1280, 960),
    "repeats": 3,
    "csrt_repeats": 1,
    "memory_frames": (100, 1000),
    "memory_image_size": (640, 480),
    "noise_levels": (1.0, 3.0, 6.0),
    "blur_levels_px": (0.6, 1.2),
    "track_trial_workers": None,  # track_trial's default: min(cameras, CPUs)
}
QUICK = {
    "accuracy_duration_s": 0.4,
    "sweep_duration_s": 0.3,
    "speed_duration_s": 0.15,
    "speed_image_size": (1280, 960),
    "repeats": 2,
    "csrt_repeats": 1,
    "memory_frames": (30, 300),
    "memory_image_size": (640, 480),
    "noise_levels": (1.0, 6.0),
    "blur_levels_px": (1.2,),
    "track_trial_workers": None,
}
#: The trials of section a (options over BASE_SYNTH): the default two cameras, and three at 120 degrees.
ACCURACY_TRIALS = {"accuracy": {}, "accuracy-3cam": {"n_cameras": 3, "angle_deg": 120.0}}
#: The speed section's row for the tracker's cost at full coverage (a click in every visible run).
RUN_CLICKS = "ours, CachedFrames, a click in every visible run"
RENDERED: list[tuple[str, float]] = []  # (trial folder, seconds) rendered by this run (the others were cached)


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


# ----------------------------------------------------------------------------- trials

def _renderer_hash() -> str:
    h = hashlib.sha1()
    for p in sorted((REPO / "vision" / "synth").glob("*.py")) + [REPO / "kinodigit" / "synthtrial.py"]:
        h.update(p.read_bytes())
    return h.hexdigest()[:10]


def synthetic_trial(name: str, options: dict) -> tuple[Path, float]:
    """The cached trial for ``options`` (rendered when absent); returns the folder and the render time (s).

    The folder is ``.cache/<name>-<options hash>-<renderer hash>``; a trial of
    the same options made by an older renderer is removed when the new one is
    rendered.
    """
    settings = synth_settings_from_options(options)
    opt_key = hashlib.sha1(repr(sorted(dataclasses.asdict(settings).items())).encode()).hexdigest()[:8]
    stem = f"{name}-{opt_key}"
    folder = CACHE / f"{stem}-{_renderer_hash()}"
    if (folder / "truth" / "truth.npz").is_file() and (folder / "trial.toml").is_file():
        return folder, 0.0
    for old in CACHE.glob(f"{stem}-*"):
        if old.is_dir() and (old / ".kinodigit-synthetic").is_file():
            shutil.rmtree(old)
    log(f"rendering {name}: {settings.n_frames} frames x {settings.n_cameras} cameras at "
        f"{settings.image_size[0]}x{settings.image_size[1]} -> {folder.relative_to(REPO)}")
    t0 = time.perf_counter()
    make_synthetic_trial(folder, settings=settings, replace=True)
    seconds = time.perf_counter() - t0
    RENDERED.append((folder.name, seconds))
    return folder, seconds


def seeds_for(truth) -> list[dict]:
    clicks = simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=CLICK_SIGMA_PX, seed=CLICK_SEED)
    return seeds_by_camera(clicks, len(truth.cameras))


def camera_frames(folder: Path, c: int):
    spec = read_trial(folder)
    return open_frames(frames_path(folder, spec.cameras[c]), camera=spec.cameras[c].name)


def _accuracy(xy, status, sigma, truth, cams=None):
    cams = slice(None) if cams is None else cams
    return tracking_accuracy(xy, status, sigma, truth.points2d_px[cams], truth.visible[cams])


def track_all(folder: Path) -> tuple[dict, object]:
    """``track_camera`` on every camera of a trial: arrays ``(C, T, K, ...)`` and the truth."""
    truth = load_truth(folder)
    per_cam = seeds_for(truth)
    C, T, K = truth.visible.shape
    out = {"xy": np.full((C, T, K, 2), np.nan), "status": np.zeros((C, T, K), np.int8),
           "sigma": np.full((C, T, K), np.nan), "seconds": []}
    for c in range(C):
        t0 = time.perf_counter()
        r = track_camera(camera_frames(folder, c), per_cam[c], n_landmarks=K)
        out["seconds"].append(time.perf_counter() - t0)
        out["xy"][c], out["status"][c], out["sigma"][c] = r.xy_px, r.status, r.sigma_px
    return out, truth


def worst_landmarks(res: dict, truth, n: int = 5) -> list[dict]:
    """Per camera and landmark, the confident visible samples' error; the ``n`` largest by p99."""
    conf = np.isin(res["status"], [int(Status.SEEDED), int(Status.CORRECTED), int(Status.TRACKED)])
    conf &= truth.visible & np.isfinite(res["xy"]).all(axis=-1)
    err = np.linalg.norm(res["xy"] - truth.points2d_px, axis=-1)
    rows = []
    C, _, K = conf.shape
    for c in range(C):
        for k in range(K):
            e = err[c, conf[c, :, k], k]
            if e.size:
                rows.append({"camera": truth.cameras[c], "landmark": truth.landmarks[k], "n": int(e.size),
                             "rms_px": float(np.sqrt(np.mean(e**2))), "p99_px": float(np.percentile(e, 99)),
                             "max_px": float(e.max()),
                             "confident_fraction": float(conf[c, :, k].sum() / max(truth.visible[c, :, k].sum(), 1))})
    return sorted(rows, key=lambda r: -r["p99_px"])[:n]


# ----------------------------------------------------------------------------- baselines

def trial_cameras(folder: Path) -> tuple[list, list[Path]]:
    """The true calibration of a synthetic trial (``kinodigit.load_trial_inputs``) and each camera's frames path.

    ``load_trial_inputs`` needs a ``seeds.csv``; a rendered trial has none,
    so the simulated clicks (those every tracker here gets) are written
    there first.
    """
    if not (folder / "seeds.csv").is_file():
        truth = load_truth(folder)
        write_seeds(folder, simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=CLICK_SIGMA_PX,
                                             seed=CLICK_SEED), read_trial(folder))
    inputs = kinodigit.load_trial_inputs(folder)
    return list(inputs.cameras), [frames_path(folder, src) for src in inputs.spec.cameras]


def run_track_trial(folder: Path, truth, *, rounds: int, workers: int | None) -> dict:
    """``vision.multiview.track_trial`` on a trial with the simulated clicks; arrays, wall time and anchor checks.

    Every anchor (a key frame added by the cross-camera re-acquisition) is
    checked against the truth: ``anchors_wrong`` counts those more than
    ``GROSS_PX`` from the true point or where the landmark is hidden.
    """
    cameras, paths = trial_cameras(folder)
    K = truth.visible.shape[2]
    t0 = time.perf_counter()
    spec = read_trial(folder)
    tt = vision.multiview.track_trial(paths, cameras, seeds_for(truth), n_landmarks=K, out_dir=folder / "out",
                                      fps=spec.fps, settings=TrackingSettings(method="template", rounds=rounds),
                                      workers=workers, resume=False, rigid=kinodigit.trial_body(spec).rigid_bounds)
    seconds = time.perf_counter() - t0
    wrong = []
    for c, per in enumerate(tt.anchors):
        for k, rows in per.items():
            for row in rows:
                t, x, y = int(row[0]), float(row[1]), float(row[2])
                err = float(np.hypot(x - truth.points2d_px[c, t, k, 0], y - truth.points2d_px[c, t, k, 1]))
                hidden = not bool(truth.visible[c, t, k])
                if hidden or not err <= GROSS_PX:
                    wrong.append({"camera": truth.cameras[c], "landmark": truth.landmarks[k], "frame": t,
                                  "x_px": x, "y_px": y, "error_px": err if math.isfinite(err) else None,
                                  "hidden": hidden})
    return {"xy": tt.xy_px, "status": tt.status, "sigma": tt.sigma_px, "seconds": seconds,
            "n_anchors": int(sum(len(v) for a in tt.anchors for v in a.values())),
            "anchors_wrong": wrong, "n_flagged": int(tt.flagged.sum()), "rounds_run": int(tt.rounds),
            "timings_s": dict(tt.timings_s), "skipped": list(tt.skipped)}


def _extra_rows(cols: dict, rows: list[tuple[str, list[str]]]) -> str:
    """Rows in the layout of ``kinodigit.accuracy_table`` (label 30 wide, columns ``max(12, len + 2)``)."""
    width = max(12, *(len(str(n)) + 2 for n in cols))
    return "\n".join(f"{label:<30}" + "".join(f"{v:>{width}}" for v in values) for label, values in rows)


def compare_trackers(name: str, options: dict, cfg: dict) -> dict:
    """``track_camera`` per camera, ``track_trial(rounds=0)`` and ``track_trial(rounds=3)`` on one trial."""
    folder, rt = synthetic_trial(name, options)
    res_cam, truth = track_all(folder)
    runs = {"track_camera": {**res_cam, "seconds": float(sum(res_cam["seconds"])), "n_anchors": 0,
                             "anchors_wrong": [], "n_flagged": 0, "rounds_run": 0}}
    for rounds in TRACK_TRIAL_ROUNDS:
        log(f"  {name}: track_trial(rounds={rounds}, workers={cfg['track_trial_workers']})")
        runs[f"track_trial r={rounds}"] = run_track_trial(folder, truth, rounds=rounds,
                                                          workers=cfg["track_trial_workers"])
    cols = {m: _accuracy(r["xy"], r["status"], r["sigma"], truth) for m, r in runs.items()}
    extra = [("wall time (s)", [f"{r['seconds']:.1f}" for r in runs.values()]),
             ("anchors", [f"{r['n_anchors']:d}" for r in runs.values()]),
             (f"  > {GROSS_PX:g} px off or hidden", [f"{len(r['anchors_wrong']):d}" for r in runs.values()]),
             ("flagged by the cross-check", [f"{r['n_flagged']:d}" for r in runs.values()]),
             ("re-anchoring rounds run", [f"{r['rounds_run']:d}" for r in runs.values()])]
    r0 = runs[f"track_trial r={TRACK_TRIAL_ROUNDS[0]}"]
    same_status = bool(np.array_equal(r0["status"], res_cam["status"]))
    same_nan = bool(np.array_equal(np.isnan(r0["xy"]), np.isnan(res_cam["xy"])))
    both = np.isfinite(r0["xy"]) & np.isfinite(res_cam["xy"])
    max_dxy = float(np.max(np.abs(r0["xy"] - res_cam["xy"])[both])) if both.any() else 0.0
    per_cam = {cam: _accuracy(res_cam["xy"][c:c + 1], res_cam["status"][c:c + 1], res_cam["sigma"][c:c + 1],
                              truth, slice(c, c + 1)).as_dict() for c, cam in enumerate(truth.cameras)}
    best = runs[f"track_trial r={TRACK_TRIAL_ROUNDS[-1]}"]
    out = {"trial": str(folder.relative_to(REPO)), "options": options, "render_s": rt,
           "n_cameras": int(truth.visible.shape[0]), "n_frames": int(truth.visible.shape[1]),
           "n_landmarks": int(truth.visible.shape[2]), "cameras": list(truth.cameras),
           "columns": {m: a.as_dict() for m, a in cols.items()},
           "runs": {m: {k: v for k, v in r.items() if k not in ("xy", "status", "sigma")} for m, r in runs.items()},
           "track_camera_per_camera": per_cam, "rounds0_vs_track_camera": {"same_status": same_status, "same_missing": same_nan, "max_abs_dxy_px": max_dxy},
           "table": accuracy_table(cols) + "\n" + _extra_rows(cols, extra),
           "worst_landmarks": {"track_camera": worst_landmarks(res_cam, truth), "track_trial": worst_landmarks(best, truth)}}
    print(f"{name} ({out['n_cameras']} cameras):\n{out['table']}", flush=True)
    return out


def section_accuracy(cfg: dict, report: dict) -> None:
    log("a. accuracy")
    report["accuracy"] = {}
    for name, extra in ACCURACY_TRIALS.items():
        report["accuracy"][name] = compare_trackers(name, {**BASE_SYNTH, **extra,
                                                           "duration_s": cfg["accuracy_duration_s"]}, cfg)

    sweep = {}
    for noise in cfg["noise_levels"]:
        sweep[f"noise {noise:g}"] = {**BASE_SYNTH, "noise_sigma": noise}
    for blur in cfg["blur_levels_px"]:
        sweep[f"blur {blur:g} px"] = {**BASE_SYNTH, "blur_sigma_px": blur}
    cols, meta = {}, {}
    for name, options in sweep.items():
        opts = {**options, "duration_s": cfg["sweep_duration_s"]}
        folder, rt = synthetic_trial("sweep", opts)
        res, truth = track_all(folder)
        cols[name] = _accuracy(res["xy"], res["status"], res["sigma"], truth)
        meta[name] = {"options": opts, "trial": str(folder.relative_to(REPO)), "render_s": rt}
    if cols:
        report["sweep"] = {"columns": {k: v.as_dict() for k, v in cols.items()}, "trials": meta,
                           "table": accuracy_table(cols)}
        print(report["sweep"]["table"], flush=True)


def _timed(fn, *args, **kw):
    t0 = time.perf_counter()
    out = fn(*args, **kw)
    return time.perf_counter() - t0, out


def section_speed(cfg: dict, report: dict) -> tuple[Path, object]:
    log("b. speed on one core")
    folder, rt = synthetic_trial("speed", {**BASE_SYNTH, "duration_s": cfg["speed_duration_s"],
                                           "image_size": tuple(cfg["speed_image_size"])})
    truth = load_truth(folder)
    per_cam = seeds_for(truth)
    C, T, K = truth.visible.shape
    width = cfg["speed_image_size"][0]
    half = int(round(TrackerSettings().template_half_px * width / 1024))  # the tracker's default, scaled
    radius = int(round(0.025 * width))  # 32 px at 1280: above the fastest landmark's 22 px/frame
    totals: list[list] = [[] for _ in range(C)]
    decoded: list[list] = [[] for _ in range(C)]
    methods = {
        "decode only": (run_decode, {}),
        "ours (track_camera)": (run_ours, {"totals": None}),
    }
    run_seeds = run_start_seeds(truth, click_sigma_px=CLICK_SIGMA_PX, click_seed=CLICK_SEED)
    methods["ours, CachedFrames"] = (run_ours_cached, {"decoded": None})
    methods[RUN_CLICKS] = (run_ours_run_clicks, {"decoded": None, "run_seeds": None})
    methods |= {
        "skimage match_template": (run_skimage, {"half_px": half, "radius_px": radius}),
        "OpenCV CSRT": (run_csrt, {"half_px": half}),
        "hold last position": (run_hold, {}),
    }
    best = {m: [math.inf] * C for m in methods}
    results = {m: _empty_cams(C, T, K) for m in methods if m != "decode only"}
    n_decoded = [0] * C
    for rep in range(cfg["repeats"]):
        for c in range(C):
            for m, (fn, kw) in methods.items():
                if m == "OpenCV CSRT" and rep >= cfg["csrt_repeats"]:
                    continue
                frames = camera_frames(folder, c)  # opened afresh: frame 0 is decoded on opening, each time
                kw = {k: (totals[c] if k == "totals" else decoded[c] if k == "decoded"
                          else run_seeds[c] if k == "run_seeds" else v) for k, v in kw.items()}
                seconds, out = _timed(fn, frames, per_cam[c], K, **kw)
                best[m][c] = min(best[m][c], seconds)
                if out is not None and rep == 0:
                    for arr, val in zip(results[m], out):
                        arr[c] = val
            log(f"  repeat {rep + 1}/{cfg['repeats']} camera {truth.cameras[c]}: "
                + ", ".join(f"{m} {best[m][c]:.2f} s" for m in methods))
    for c in range(C):  # frames the tracker processes (forward and backward passes), from its progress total
        n_decoded[c] = totals[c][-1] if totals[c] else 0
    decode_s = sum(best["decode only"])
    rows = []
    for m in methods:
        seconds = sum(best[m])
        row = {"method": m, "seconds": seconds, "per_camera_s": best[m], "frames_per_s": C * T / seconds,
               "ms_per_frame": 1000 * seconds / (C * T),
               "overhead_vs_decode_pct": 100 * (seconds - decode_s) / decode_s,
               "repeats": cfg["csrt_repeats"] if m == "OpenCV CSRT" else cfg["repeats"]}
        if m in results:
            xy, st, sig = results[m]
            row["accuracy"] = _accuracy(xy, st, sig, truth).as_dict()
        rows.append(row)
    primitives = {m: time_primitives(methods[m], [camera_frames(folder, c) for c in range(C)], per_cam, run_seeds,
                                     K, decode_s) for m in ("ours, CachedFrames", RUN_CLICKS)}
    for m, p in primitives.items():
        log(f"  {m}: " + ", ".join(f"cv2.{n} {p['calls'][n]} calls {p['seconds'][n]:.2f} s "
                                    f"({p['pct_of_decode'][n]:.0f} % of decoding)" for n in PrimitiveClock.NAMES))
    report["speed"] = {"trial": str(folder.relative_to(REPO)), "render_s": rt, "n_cameras": C, "n_frames": T,
                       "primitives": primitives, "n_run_clicks": sum(len(v) for d in run_seeds for v in d.values()),
                       "n_landmarks": K, "image_size": list(cfg["speed_image_size"]),
                       "baseline_template_half_px": half, "baseline_search_radius_px": radius,
                       "ours_frames_decoded_per_camera": n_decoded,
                       "cached_frames_decoded_per_camera": [d[-1] if d else None for d in decoded], "rows": rows}
    print(speed_table(report["speed"]), flush=True)
    return folder, truth


def _empty_cams(C, T, K):
    return np.full((C, T, K, 2), np.nan), np.zeros((C, T, K), np.int8), np.full((C, T, K), np.nan)


def _scaling_runs_track_trial(folder: Path, per_cam: list, K: int):
    """``vision.multiview.track_trial`` with ``rounds=0`` (cameras tracked independently), a fresh ``out_dir`` each run."""
    cameras, paths = trial_cameras(folder)

    def run(workers: int):
        with tempfile.TemporaryDirectory(dir=CACHE, prefix="track_trial-") as tmp:
            t0 = time.perf_counter()
            tt = vision.multiview.track_trial(paths, cameras, per_cam, n_landmarks=K, out_dir=tmp,
                                              fps=read_trial(folder).fps,
                                              settings=TrackingSettings(method="template", rounds=0),
                                              workers=workers, resume=False)
            seconds = time.perf_counter() - t0
        return seconds, list(zip(tt.xy_px, tt.status))
    return run


def section_scaling(cfg: dict, report: dict, folder: Path, truth) -> None:
    log("c. scaling to 2 processes")
    per_cam = seeds_for(truth)
    C, T, K = truth.visible.shape
    used = "vision.multiview.track_trial(..., rounds=0, resume=False, workers=1 or 2, method='template'), a fresh out_dir per run"
    run = _scaling_runs_track_trial(folder, per_cam, K)
    seq_best, par_best, same = math.inf, math.inf, True
    for _rep in range(cfg["repeats"]):
        seq_s, seq = run(1)
        par_s, par = run(2)
        seq_best, par_best = min(seq_best, seq_s), min(par_best, par_s)
        same &= all(np.array_equal(a[0], b[0], equal_nan=True) and np.array_equal(a[1], b[1])
                    for a, b in zip(seq, par))
    report["scaling"] = {"method": used, "n_cameras": C, "n_frames": T, "repeats": cfg["repeats"],
                         "sequential_s": seq_best, "parallel_s": par_best,
                         "speedup": seq_best / par_best, "identical_results": bool(same),
                         "parallel_frames_per_s": C * T / par_best, "sequential_frames_per_s": C * T / seq_best}
    s = report["scaling"]
    log(f"  {used}: sequential {s['sequential_s']:.2f} s, 2 processes {s['parallel_s']:.2f} s: "
        f"speedup {s['speedup']:.2f}, identical results: {s['identical_results']}")


def _memory_child(frames_dir: str, truth_folder: str, n: int) -> None:
    """Child process of section d: track camera 0's first ``n`` frames and print its peak memory as JSON."""
    cv2.setNumThreads(1)
    before = _proc_status()
    truth = load_truth(truth_folder)
    per_cam = seeds_by_camera(simulated_clicks(truth.points2d_px[:, :n], truth.visible[:, :n],
                                               click_sigma_px=CLICK_SIGMA_PX, seed=CLICK_SEED), len(truth.cameras))
    frames = open_frames(frames_dir)
    assert len(frames) == n, (len(frames), n)  # a benchmark self-check, not input validation
    ready = _proc_status()
    t0 = time.perf_counter()
    r = track_camera(frames, per_cam[0], n_landmarks=len(truth.landmarks))
    seconds = time.perf_counter() - t0
    after = _proc_status()
    import resource
    acc = tracking_accuracy(r.xy_px[None], r.status[None], r.sigma_px[None], truth.points2d_px[:1, :n],
                            truth.visible[:1, :n])
    print(json.dumps({"frames": n, "seconds": seconds, "rss_before_tracking_kb": ready["VmRSS"],
                      "rss_after_imports_kb": before["VmRSS"], "peak_rss_kb": after["VmHWM"],
                      "ru_maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                      "confident_fraction": acc.confident_fraction, "rms_px": acc.rms_px}))


def _proc_status() -> dict:
    out = {}
    for line in Path("/proc/self/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            out[key] = int(value.split()[0])
    return out


def section_memory(cfg: dict, report: dict) -> None:
    log("d. peak memory vs number of frames")
    n_small, n_big = cfg["memory_frames"]
    fps = 100.0
    duration = n_big / fps
    folder, rt = synthetic_trial("memory", {**BASE_SYNTH, "image_size": tuple(cfg["memory_image_size"]),
                                            "duration_s": duration, "turn_duration_s": duration, "fps": fps})
    spec = read_trial(folder)
    src = frames_path(folder, spec.cameras[0])
    files = vision.list_frame_files(src)
    rows = []
    for n in (n_small, n_big):
        sub = folder / "subsets" / f"{n}" / spec.cameras[0].name
        if not sub.is_dir() or len(list(sub.iterdir())) != n:
            sub.mkdir(parents=True, exist_ok=True)
            for f in files[:n]:
                link = sub / f.name
                if not link.exists():
                    link.symlink_to(f)
        cmd = [sys.executable, str(Path(__file__).resolve()), "--memory-child", str(sub), str(folder), str(n)]
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise RuntimeError(f"memory child failed ({' '.join(cmd)}):\n{proc.stderr[-3000:]}")
        rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        log(f"  {n} frames: peak RSS {rows[-1]['peak_rss_kb'] / 1024:.1f} MiB, {rows[-1]['seconds']:.1f} s")
    report["memory"] = {"trial": str(folder.relative_to(REPO)), "render_s": rt,
                        "image_size": list(cfg["memory_image_size"]), "camera": spec.cameras[0].name,
                        "note": f"a {duration:g} s trial at {fps:g} frames/s (the turn slowed to {duration:g} s), "
                                f"{cfg['memory_image_size'][0]}x{cfg['memory_image_size'][1]} px to keep the "
                                "rendering short; camera 0's first N frames (symlinked), each N in a fresh "
                                "subprocess; peak = VmHWM of /proc/self/status",
                        "rows": rows,
                        "peak_growth_kb": rows[1]["peak_rss_kb"] - rows[0]["peak_rss_kb"]}


# ----------------------------------------------------------------------------- report

def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="short trials for development (< 3 min)")
    p.add_argument("--out", type=Path, default=None, help="results folder (default benchmarks/results, "
                   "or benchmarks/.cache/results-quick with --quick)")
    p.add_argument("--sections", default="abcd", help="which sections to run (default abcd)")
    p.add_argument("--memory-child", nargs=3, metavar=("FRAMES_DIR", "TRIAL", "N"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    cv2.setNumThreads(1)
    if args.memory_child:
        _memory_child(args.memory_child[0], args.memory_child[1], int(args.memory_child[2]))
        return 0
    cfg = QUICK if args.quick else FULL
    out_dir = args.out or (CACHE / "results-quick" if args.quick else HERE / "results")
    t_start = time.perf_counter()
    report = {"command": "python benchmarks/bench_tracking.py" + (" --quick" if args.quick else "")
              + (f" --sections {args.sections}" if args.sections != "abcd" else ""),
              "machine": machine_info()}
    report["settings"] = {**cfg, "base_synth_options": BASE_SYNTH, "accuracy_trials": ACCURACY_TRIALS,
                          "track_trial_rounds": TRACK_TRIAL_ROUNDS, "click_sigma_px": CLICK_SIGMA_PX,
                          "click_seed": CLICK_SEED, "synth_defaults": dataclasses.asdict(vision.synth.SynthSettings()),
                          "tracker_settings": dataclasses.asdict(TrackerSettings()),
                          "multiview_settings": dataclasses.asdict(vision.multiview.MultiviewSettings())}
    log(f"machine: {report['machine']}")
    if "a" in args.sections:
        section_accuracy(cfg, report)
    if "b" in args.sections or "c" in args.sections:
        folder, truth = section_speed(cfg, report) if "b" in args.sections else (None, None)
        if "c" in args.sections:
            if folder is None:
                folder, _ = synthetic_trial("speed", {**BASE_SYNTH, "duration_s": cfg["speed_duration_s"],
                                                      "image_size": tuple(cfg["speed_image_size"])})
                truth = load_truth(folder)
            section_scaling(cfg, report, folder, truth)
    if "d" in args.sections:
        section_memory(cfg, report)
    report["run_time_s"] = time.perf_counter() - t_start
    report["rendered"] = list(RENDERED)
    report["load_average_end"] = list(os.getloadavg())
    out_dir.mkdir(parents=True, exist_ok=True)
    if "accuracy" in report:
        atomic_write_text(out_dir / "tracking.md", markdown(report))
    atomic_write_text(out_dir / "tracking.json", json.dumps(_finite(report), indent=1, default=_json_default,
                                                              allow_nan=False) + "\n")
    log(f"wrote {out_dir / 'tracking.md'} and tracking.json in {report['run_time_s'] / 60:.1f} min")
    return 0


def _finite(o):
    """``o`` with NaN and infinite floats as ``None`` (strict JSON)."""
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_finite(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def _json_default(o):
    if isinstance(o, np.integer | np.floating):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")


if __name__ == "__main__":
    sys.exit(main())
