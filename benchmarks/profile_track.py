#!/usr/bin/env python
"""Profile of the whole ``kinodigit track`` (issue 24): where the wall time goes, against decoding once.

Run from the repository root::

    python benchmarks/profile_track.py            # writes benchmarks/results/track_profile.{md,json}

Trials:

* ``accuracy``: the two-camera synthetic trial of ``benchmarks/bench_tracking.py``
  section a (rendered into ``benchmarks/.cache/`` when absent), one simulated
  click per landmark and camera;
* ``pose2sim``: the real four-camera Pose2Sim demo trial (H.264, 1080x1920,
  100 frames, 19 markers a few pixels wide) read from
  ``../shared/realdata/pose2sim-demo/`` with the clicks and the camera poses
  refined on the markers kept in ``benchmarks/data/pose2sim/`` (our own
  clicks; the footage is never copied). Skipped, saying so, where the footage
  is absent. Its tracklet completion is off (``POSE2SIM_OVERRIDES``): on
  this footage's clutter it does not finish in useful time (tens of millions
  of tracklet pairs per camera pair), which is itself a finding of issue 24.

Each trial is decoded once (every frame of every camera, the speed
reference), then tracked by :func:`vision.multiview.track_trial` exactly as
``kinodigit track`` does (three rounds, cross-checks, tracklet completion), in
this one process, one worker, under :mod:`cProfile`. The table gives each
stage's wall time (``timings_s``) and share, then the functions that cost
most (cumulative time, calls, cost per call). Every figure is computed in the
run.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import cv2

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_tracking as bt  # noqa: E402  (the shared trials, clicks and machine description)

import kinodigit  # noqa: E402
from calib import atomic_write_text  # noqa: E402
from kinodigit.settings import apply_overrides  # noqa: E402
from vision import open_frames  # noqa: E402

#: What the Pose2Sim profile changes from the defaults (see main).
POSE2SIM_OVERRIDES = ("tracking.tracklets.enabled=false",)
REALDATA = bt.REPO.parent / "shared" / "realdata" / "pose2sim-demo"
POSE2SIM = HERE / "data" / "pose2sim"
#: Packages whose functions are reported, and OpenCV's calls (the top ``N_FUNCTIONS`` by cumulative time).
PACKAGES = ("calib", "vision", "kinematics", "kinodigit")
N_FUNCTIONS = 20


def pose2sim_trial(root: Path) -> Path | None:
    """A trial folder for the Pose2Sim demo under ``root``, or None where the footage is absent."""
    videos = REALDATA / "S00_P00_T01_BalancingTrial" / "videos"
    if not videos.is_dir():
        return None
    folder = root / "pose2sim"
    folder.mkdir(parents=True, exist_ok=True)
    text = (POSE2SIM / "trial.toml").read_text(encoding="utf-8").replace("@VIDEOS@", str(videos))
    (folder / "trial.toml").write_text(text, encoding="utf-8")
    for name in ("seeds.csv", "calibration.toml"):
        (folder / name).write_bytes((POSE2SIM / name).read_bytes())
    return folder


def decode_once(paths, cameras) -> float:
    t0 = time.perf_counter()
    for p, cam in zip(paths, cameras):
        with open_frames(p, camera=cam.name) as frames:
            for _ in frames.iter_frames():
                pass
    return time.perf_counter() - t0


def profile_trial(name: str, folder: Path, *, overrides=()) -> dict:
    cameras, paths = bt.trial_cameras(folder)  # writes a synthetic trial's simulated clicks as seeds.csv
    shutil.rmtree(folder / "out", ignore_errors=True)  # nothing saved by an earlier run (registration, rounds)
    inputs = kinodigit.load_trial_inputs(folder)
    spec = inputs.spec
    decode_s = decode_once(paths, cameras)
    bt.log(f"{name}: decoding {decode_s:.1f} s; tracking under cProfile")
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    settings = apply_overrides(spec.settings, list(overrides))
    tt = kinodigit.track_inputs(inputs, settings=settings, workers=1, resume=False)  # what kinodigit track runs
    prof.disable()
    wall = time.perf_counter() - t0
    stats = pstats.Stats(prof).stats  # (file, line, name) -> (cc, nc, tt, ct, callers)
    funcs = []
    for (f, _, n), v in stats.items():
        rel = Path(f).resolve().relative_to(bt.REPO) if Path(f).is_absolute() and bt.REPO in Path(f).resolve().parents else None
        if rel is not None and rel.parts[0] in PACKAGES:
            fname = f"{'.'.join(rel.with_suffix('').parts)}.{n}"
        elif f == "~" and "cv2" in n:
            fname = n
        else:
            continue
        funcs.append({"function": fname, "calls": v[1], "cumulative_s": v[3], "per_call_ms": 1e3 * v[3] / max(v[1], 1)})
    funcs.sort(key=lambda r: -r["cumulative_s"])
    funcs = [r for r in funcs if not r["function"].endswith((".<module>", ".<lambda>"))][:N_FUNCTIONS]
    n_frames = tt.status.shape[1] * tt.status.shape[0]
    return {"trial": name, "overrides": list(overrides), "cameras": len(cameras), "frames_per_camera": int(tt.status.shape[1]),
            "landmarks": len(spec.landmarks), "decode_s": decode_s, "wall_s": wall,
            "wall_over_decode": wall / decode_s, "ms_per_camera_frame": 1e3 * wall / n_frames,
            "stages_s": dict(tt.timings_s), "functions": funcs}


def table(r: dict) -> list[str]:
    lines = [f"## {r['trial']}: {r['cameras']} cameras x {r['frames_per_camera']} frames, {r['landmarks']} landmarks",
             "", f"Settings changed from the trial's: {', '.join(r['overrides']) or 'none'}.", "", f"Wall time of track_trial under cProfile: {r['wall_s']:.1f} s = **{r['wall_over_decode']:.1f}x** "
             f"decoding every frame once ({r['decode_s']:.1f} s); {r['ms_per_camera_frame']:.0f} ms per camera-frame.",
             "", "| stage | wall, s | share |", "|---|---:|---:|"]
    lines += [f"| {k} | {v:.1f} | {100 * v / r['wall_s']:.1f} % |" for k, v in r["stages_s"].items()]
    rest = r["wall_s"] - sum(r["stages_s"].values())
    lines += [f"| outside the tracker's stages (frame registration, loading, writing) | {rest:.1f} | "
              f"{100 * rest / r['wall_s']:.1f} % |"]
    lines += ["", "| function | calls | cumulative, s | share | per call, ms |", "|---|---:|---:|---:|---:|"]
    lines += [f"| `{f['function']}` | {f['calls']} | {f['cumulative_s']:.2f} | {100 * f['cumulative_s'] / r['wall_s']:.1f} % "
              f"| {f['per_call_ms']:.3f} |" for f in r["functions"]]
    return lines + [""]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=HERE / "results")
    p.add_argument("--only", choices=("accuracy", "pose2sim"), help="profile one trial only")
    args = p.parse_args(argv)
    cv2.setNumThreads(1)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=bt.REPO).stdout.strip()
    results, notes = [], []
    with tempfile.TemporaryDirectory() as tmp:
        if args.only in (None, "accuracy"):
            folder, _ = bt.synthetic_trial("accuracy", {**bt.BASE_SYNTH, **bt.ACCURACY_TRIALS["accuracy"]})
            results.append(profile_trial("accuracy (synthetic, 2 cameras)", folder))
        if args.only in (None, "pose2sim"):
            folder = pose2sim_trial(Path(tmp))
            if folder is None:
                notes.append(f"pose2sim skipped: {REALDATA} is absent (the footage is not part of the project).")
                bt.log(notes[-1])
            else:
                # the tracklet completion does not finish in useful time on this footage (its clutter gives tens of
                # millions of tracklet pairs per camera pair): profiled without it, and said so
                results.append(profile_trial("pose2sim (real, 4 cameras), tracklet completion off", folder,
                                             overrides=POSE2SIM_OVERRIDES))
    when = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    lines = ["# Profile of the whole kinodigit track (issue 24)", "",
             f"Produced by `python benchmarks/profile_track.py` on {when} (git {commit}). "
             "Every figure is computed by the script; cProfile adds its own overhead to Python-heavy stages.", "",
             f"Machine: {json.dumps(bt.machine_info())}", ""] + [f"*{n}*" for n in notes] + [""]
    for r in results:
        lines += table(r)
    args.out.mkdir(parents=True, exist_ok=True)
    name = "track_profile" if args.only is None else f"track_profile_{args.only}"
    atomic_write_text(args.out / f"{name}.md", "\n".join(lines))
    atomic_write_text(args.out / f"{name}.json", json.dumps({"git": commit, "date": when, "machine": bt.machine_info(),
                                                             "results": results, "notes": notes}, indent=1) + "\n")
    bt.log(f"wrote {args.out / name}.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
