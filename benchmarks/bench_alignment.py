#!/usr/bin/env python
"""Benchmark of the frame alignment of issue 23: scanned frames registered, cameras put on one clock.

Run from the repository root::

    python benchmarks/bench_alignment.py            # writes benchmarks/results/alignment.{md,json}
    python benchmarks/bench_alignment.py --quick    # shorter trials, into benchmarks/.cache/results-quick

Every trial is rendered fresh (``vision.synth``, two cameras, 100 frames/s,
a seed of its own) into a temporary folder and seeded with one simulated
click per visible run (``kinodigit.simulated_operator.simulated_clicks``). Each trial is
run twice through ``kinodigit.run_trial``, without and with the
correction:

* **still** and **jittered** trials (each frame shifted by N(0, s px) per
  axis, rotated by N(0, r deg), exposed with a gain 1 + N(0, 0.02)):
  without: ``registration.enabled = false``; with: the default (the
  registration measures the motion and corrects it where it is significant);
* **late** trials (camera B's frame k exposed at ``k / fps + offset``):
  without: ``trial.toml`` as rendered (no ``time_offset_s``); with:
  ``kinodigit sync`` on the tracks of the first run writes the offset into
  ``trial.toml``, then ``run`` again (the tracker's checkpoints reused). The
  offset found, its uncertainty and its error are reported; on the still
  trial too (a correction of zero within its uncertainty).

Figures per run, against ``truth/truth.npz``: *vouched* -- the share of the
truly visible 2-D samples the tracker vouches for (seeded, corrected,
tracked); *3-D RMS* -- RMS error of the triangulated 3-D points (unsmoothed,
not gap-filled: ``Reconstruction.raw_m`` where ``status3d`` is not
``interpolated``) in mm; *coverage* -- the share of landmark-frames with such
a point. (The RMS with the gap-filled points too is in the JSON.) Every
figure is computed in the run; nothing is typed in.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from calib import Status, atomic_write_text  # noqa: E402
from kinodigit import (  # noqa: E402
    RunSettings,
    evaluate_run,
    load_truth,
    make_synthetic_trial,
    read_trial,
    run_trial,
    write_outputs,
    write_seeds,
)
from kinodigit.cli import main as cli_main  # noqa: E402
from kinodigit.simulated_operator import simulated_clicks  # noqa: E402
from kinodigit.htmlreport import machine_info  # noqa: E402
from kinodigit.settings import apply_overrides  # noqa: E402
from vision.synth import SynthSettings  # noqa: E402

#: The trials: name -> (kind, synthetic-trial options beyond BASE).
TRIALS = {
    "still, synchronised": ("still", {}),
    "jitter 1 px, 0.15 deg": ("jitter", {"scan_shift_px": 1.0, "scan_rotation_deg": 0.15, "scan_exposure": 0.02}),
    "jitter 3 px, 0.45 deg": ("jitter", {"scan_shift_px": 3.0, "scan_rotation_deg": 0.45, "scan_exposure": 0.02}),
    "B 0.4 frames late": ("late", {"time_offsets_s": (0.0, 0.004)}),
    "B 10 frames late": ("late", {"time_offsets_s": (0.0, 0.1)}),
}
BASE = {"image_size": (512, 384), "fps": 100.0, "duration_s": 0.5, "turn_duration_s": 0.7}
QUICK = {"duration_s": 0.3, "turn_duration_s": 0.45}
SEED = 2301  # the benchmark's renders: not the tests' seeds
CLICK_SIGMA_PX = 0.5


def log(msg: str) -> None:
    print(f"[{datetime.now(timezone.utc):%H:%M:%S}] {msg}", file=sys.stderr, flush=True)


def figures(result, truth) -> dict:
    ev = evaluate_run(result, truth)
    recon = result.recon
    triangulated = np.isfinite(recon.raw_m).all(axis=-1) & (recon.status3d != Status.INTERPOLATED)
    err_mm = 1000 * np.linalg.norm(recon.raw_m - truth.positions_m, axis=-1)[triangulated]
    return {
        "vouched": 1.0 - ev["lost_fraction"],
        "rms_3d_mm": float(np.sqrt(np.mean(err_mm**2))) if err_mm.size else math.nan,
        "p95_3d_mm": float(np.percentile(err_mm, 95)) if err_mm.size else math.nan,
        "rms_3d_filled_mm": ev["rows"]["3-D unsmoothed (mm)"].rms,
        "coverage": float(triangulated.mean()),
        "n_3d": int(triangulated.sum()),
    }


def registration_figures(result) -> dict:
    out = {}
    for r in result.registrations:
        reg = r.registration
        out[r.camera] = {"applied": bool(r.applied), "moving": None if reg is None else bool(reg.moving),
                         "max_chi2": None if reg is None else float(np.nanmax(reg.chi2)),
                         "frame_limit": None if reg is None else float(reg.frame_limit),
                         "median_residual_px": None if reg is None else float(np.nanmedian(reg.residual_px))}
    return out


def shift_error(result, truth_folder: Path) -> dict:
    """RMS error of the measured shift against the renderer's (each relative to its mean), px, per camera."""
    with np.load(truth_folder / "truth" / "truth.npz", allow_pickle=False) as z:
        true = z["scan_params"]
    out = {}
    for c, r in enumerate(result.registrations):
        if r.registration is None:
            continue
        d = r.registration.params[:, 2:] - true[c, :, 2:]
        d = d - np.nanmean(d, axis=0)
        out[r.camera] = float(np.sqrt(np.nanmean(d**2)))
    return out


def run_one(name: str, kind: str, options: dict, root: Path, quick: bool, seed: int) -> dict:
    folder = root / f"trial-{seed}"
    s = SynthSettings(**{**BASE, **(QUICK if quick else {}), **options, "seed": seed})
    t0 = time.perf_counter()
    make_synthetic_trial(folder, settings=s)
    truth = load_truth(folder)
    write_seeds(folder, simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=CLICK_SIGMA_PX, seed=seed),
                read_trial(folder))
    rec = {"trial": name, "kind": kind, "options": {k: list(v) if isinstance(v, tuple) else v
                                                    for k, v in options.items()},
           "seed": seed, "n_frames": s.n_frames}
    log(f"{name}: rendered in {time.perf_counter() - t0:.0f} s")
    spec = read_trial(folder)
    off = apply_overrides(spec.settings, ["registration.enabled=false"])
    t0 = time.perf_counter()
    if kind == "jitter":
        without = run_trial(folder, settings=off, workers=1)
        rec["without"] = figures(without, truth)
        shutil.rmtree(folder / "out")
        with_ = run_trial(folder, workers=1)
        rec["with"] = figures(with_, truth)
        rec["registration"] = registration_figures(with_)
        rec["shift_rms_error_px"] = shift_error(with_, folder)
    else:
        without = run_trial(folder, workers=1)
        rec["without"] = figures(without, truth)
        rec["registration"] = registration_figures(without)
        write_outputs(folder, without)
        code = cli_main(["--quiet", "sync", str(folder)])
        if code != 0:
            raise RuntimeError(f"kinodigit sync {folder}: exit {code}")
        spec = read_trial(folder)
        found = spec.time_offsets_s[1] - spec.time_offsets_s[0]
        true = s.offsets_s[1] - s.offsets_s[0]
        summary_sigma = _sync_sigma(folder, without, spec)
        rec["sync"] = {"true_offset_ms": 1e3 * true, "found_offset_ms": 1e3 * found,
                       "error_ms": 1e3 * (found - true), "sigma_ms": 1e3 * summary_sigma}
        with_ = run_trial(folder, workers=1)
        rec["with"] = figures(with_, truth)
    rec["run_time_s"] = time.perf_counter() - t0
    log(f"{name}: {json.dumps({k: rec[k] for k in ('without', 'with')})} {rec.get('sync', '')}")
    shutil.rmtree(folder)
    return rec


def _sync_sigma(folder: Path, result, spec) -> float:
    """The uncertainty of camera B's offset, as ``kinodigit sync`` measured it (recomputed from the same tracks)."""
    from kinodigit.alignment import estimate_trial_offsets, to_reference_coordinates

    xy_ref, _ = to_reference_coordinates(result.tracks_px, result.sigma_px, result.registrations)
    est = estimate_trial_offsets(spec, result.cameras, xy_ref, result.status2d, RunSettings())
    return float(est.sigma_s[1])


def fmt(v, digits=2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "--"
    return f"{v:.{digits}f}"


def markdown(report: dict) -> str:
    m = report["machine"]
    lines = [
        "# Frames aligned in space and time (issue 23)",
        "",
        f"Produced by `{report['command']}` on {report['date_utc']} in {report['run_time_s'] / 60:.1f} min "
        f"(git {m['git_commit']}). Every figure is computed by the script.",
        "",
        f"Machine: {m['cpu']}, {m['cpus']} CPUs, Python {m['python']}, numpy {m['numpy']}, OpenCV {m['opencv']}; "
        f"load average at the start {report['load_average_start']}.",
        "",
        f"Trials: `vision.synth` renders, two cameras, {report['base']['fps']:g} frames/s, "
        f"{report['base']['image_size'][0]}x{report['base']['image_size'][1]} px, "
        f"{report['results'][0]['n_frames']} frames, a fresh seed per trial; one simulated click per visible run "
        f"(sigma {CLICK_SIGMA_PX} px). *vouched*: visible 2-D samples vouched for; *3-D RMS*: triangulated 3-D "
        "points (unsmoothed, not gap-filled) against the truth, mm; *coverage*: landmark-frames with a triangulated 3-D point. Without: "
        "registration off / no time offsets; with: the defaults / after `kinodigit sync`.",
        "",
        "| trial | vouched without | vouched with | 3-D RMS without, mm | 3-D RMS with, mm | coverage without "
        "| coverage with |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in report["results"]:
        a, b = r["without"], r["with"]
        lines.append(f"| {r['trial']} | {100 * a['vouched']:.1f} % | {100 * b['vouched']:.1f} % | "
                     f"{fmt(a['rms_3d_mm'])} | {fmt(b['rms_3d_mm'])} | {100 * a['coverage']:.1f} % | "
                     f"{100 * b['coverage']:.1f} % |")
    lines += ["", "## Registration", "",
              "| trial | camera | applied | max frame chi2 | its limit | median corner residual, px "
              "| shift error RMS, px |", "|---|---|---|---|---|---|---|"]
    for r in report["results"]:
        for cam, g in r.get("registration", {}).items():
            lines.append(f"| {r['trial']} | {cam} | {g['applied']} | {fmt(g['max_chi2'], 1)} | "
                         f"{fmt(g['frame_limit'], 1)} | {fmt(g['median_residual_px'], 3)} | "
                         f"{fmt(r.get('shift_rms_error_px', {}).get(cam), 3)} |")
    lines += ["", "Shift error: the measured centre shift minus the renderer's, each relative to its mean over the "
              "trial (the reference is the average pose), RMS over frames and axes.", "",
              "## Time offsets (`kinodigit sync`)", "",
              "| trial | B's true offset, ms | found, ms | error, ms | sigma, ms |", "|---|---|---|---|---|"]
    for r in report["results"]:
        if "sync" in r:
            g = r["sync"]
            lines.append(f"| {r['trial']} | {g['true_offset_ms']:.3f} | {g['found_offset_ms']:.3f} | "
                         f"{g['error_ms']:+.3f} | {g['sigma_ms']:.3f} |")
    lines += ["", "## Against the issue's acceptance", ""]
    ref = report["results"][0]["with"]
    for r in report["results"][1:]:
        b = r["with"]
        lines.append(f"- {r['trial']}: 3-D RMS {b['rms_3d_mm'] / ref['rms_3d_mm']:.2f}x the still trial's "
                     f"(expected <= 1.2x), coverage {b['coverage'] / ref['coverage']:.2f}x (expected >= 0.9x)"
                     + (f"; offset error {r['sync']['error_ms']:+.3f} ms (expected within 0.5 ms)"
                        if "sync" in r else ""))
    lines.append("")
    return "\n".join(lines)


def main(argv=None) -> int:
    import cv2

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="shorter trials (development)")
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--trials", default=None, help="comma-separated indices into TRIALS (default all)")
    args = p.parse_args(argv)
    cv2.setNumThreads(1)
    out_dir = args.out or (HERE / ".cache" / "results-quick" if args.quick else HERE / "results")
    t_start = time.perf_counter()
    report = {"command": "python benchmarks/bench_alignment.py" + (" --quick" if args.quick else ""),
              "machine": machine_info(), "date_utc": f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M:%S} UTC",
              "load_average_start": [round(v, 2) for v in os.getloadavg()],
              "base": {**BASE, **(QUICK if args.quick else {})}, "results": []}
    picked = list(TRIALS.items())
    if args.trials:
        picked = [picked[int(i)] for i in args.trials.split(",")]
    with tempfile.TemporaryDirectory(prefix="bench-alignment-") as tmp:
        for n, (name, (kind, options)) in enumerate(picked):
            report["results"].append(run_one(name, kind, options, Path(tmp), args.quick, SEED + n))
    report["run_time_s"] = time.perf_counter() - t_start
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out_dir / "alignment.md", markdown(report))
    atomic_write_text(out_dir / "alignment.json", json.dumps(report, indent=1, default=float) + "\n")
    log(f"wrote {out_dir / 'alignment.md'} in {report['run_time_s'] / 60:.1f} min")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
