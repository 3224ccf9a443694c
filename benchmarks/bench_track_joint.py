#!/usr/bin/env python
"""Benchmark of the two tracking methods of ``vision.multiview.track_trial``: per-camera templates and joint 3-D.

Run from the repository root::

    python benchmarks/bench_track_joint.py     # writes benchmarks/results/track_joint.{md,json}

Same trials and clicks as section a of ``benchmarks/bench_tracking.py``
(its ``ACCURACY_TRIALS``, cached in ``benchmarks/.cache/``; rendered when
absent): the default two-camera trial and the three-camera trial, noise 3
grey levels and blur 0.8 px, one simulated click per landmark per camera.
Both trackers run in this one process, one after the other, on the same
frames, with the trial's true calibration; accuracy is
``kinodigit.tracking_accuracy`` (confident = seeded, corrected, tracked).
Every figure is computed in the run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import cv2

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_tracking as bt  # noqa: E402  (the shared trials, clicks and machine description)

import kinodigit  # noqa: E402
import vision.multiview  # noqa: E402
from vision.multiview import TrackingSettings  # noqa: E402
from calib import atomic_write_text  # noqa: E402
from vision import open_frames  # noqa: E402
from kinodigit.track_eval import accuracy_table  # noqa: E402


METHODS = ("template", "joint")


def run_trial(name: str, options: dict) -> dict:
    folder, _ = bt.synthetic_trial(name, options)
    truth = kinodigit.load_truth(folder)
    cameras, paths = bt.trial_cameras(folder)
    spec = kinodigit.read_trial(folder)
    K = truth.visible.shape[2]
    seeds = bt.seeds_for(truth)
    cols, seconds = {}, {}
    t0 = time.perf_counter()  # decoding alone, the same frames, same process: the speed reference
    for p, cam in zip(paths, cameras):
        with open_frames(p, camera=cam.name) as frames:
            for _ in frames.iter_frames():
                pass
    decode_s = time.perf_counter() - t0
    for method in METHODS:
        bt.log(f"{name}: track_trial(method={method!r})")
        t0 = time.perf_counter()
        tt = vision.multiview.track_trial(paths, cameras, seeds, n_landmarks=K, out_dir=folder / "out",
                                          fps=spec.fps, settings=TrackingSettings(method=method, rounds=3),
                                          resume=False, rigid=kinodigit.trial_body(spec).rigid_bounds)
        seconds[method] = time.perf_counter() - t0
        cols[f"track_trial {method}"] = bt._accuracy(tt.xy_px, tt.status, tt.sigma_px, truth)
    table = accuracy_table(cols) + "\n" + bt._extra_rows(cols, [
        ("wall time (s)", [f"{v:.1f}" for v in seconds.values()]),
        ("  / decoding every frame once", [f"{v / decode_s:.2f}" for v in seconds.values()])])
    table += f"\n(decoding every frame of every camera once: {decode_s:.1f} s)"
    print(f"{name}:\n{table}", flush=True)
    return {"trial": str(folder.relative_to(bt.REPO)), "options": options, "n_cameras": len(cameras),
            "columns": {m: a.as_dict() for m, a in cols.items()}, "seconds": seconds, "decode_s": decode_s,
            "table": table}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=HERE / "results")
    args = p.parse_args(argv)
    cv2.setNumThreads(1)
    t0 = time.perf_counter()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=bt.REPO).stdout.strip()
    report = {"machine": bt.machine_info(), "git": commit,
              "trials": {n: run_trial(n, {**bt.BASE_SYNTH, **o}) for n, o in bt.ACCURACY_TRIALS.items()}}
    report["run_time_s"] = time.perf_counter() - t0
    when = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    lines = ["# Tracking methods of track_trial: per-camera templates and joint 3-D (issue 3)", "",
             f"Produced by `python benchmarks/bench_track_joint.py` on {when} in {report['run_time_s'] / 60:.1f} min "
             f"(git {commit}). Every figure is computed by the script.", "",
             f"Machine: {json.dumps(report['machine'])}", "",
             "Trials and clicks: those of `benchmarks/bench_tracking.py` section a, with the trial's true "
             "calibration. `track_trial template`: `vision.multiview.track_trial(..., rounds=3, method='template')` "
             "(each camera by `vision.track_camera`, cross-camera re-anchoring rounds, run cross-check). "
             "`track_trial joint`: `method='joint'` (`vision.multiview.track_joint` with the default `JointSettings` and "
             "the rigid pairs of `kinematics.body`: every landmark followed in 3-D and matched in "
             "every view at once; then the same run cross-check). Speed: each method's wall time over the time "
             "to decode every frame of every camera once, measured first in the same process (the joint "
             "tracker decodes every frame twice, once per sweep; the template method once, into a cache). `method='auto'`, the default, is joint "
             "with three or more cameras, else template. Wall time: one after the other in this process (the template "
             "method uses a process per camera).", ""]
    for name, r in report["trials"].items():
        lines += [f"## {name}: {r['n_cameras']} cameras, options {json.dumps(r['options'])}", "", "```text",
                  r["table"], "```", ""]
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "track_joint.md", "\n".join(lines))
    atomic_write_text(args.out / "track_joint.json", json.dumps(bt._finite(report), indent=1,
                                                               default=bt._json_default) + "\n")
    bt.log(f"wrote {args.out / 'track_joint.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
