#!/usr/bin/env python
"""Peak memory against trial length: ``kinodigit.run_trial`` on synthetic trials of 1,000 to 10,000 frames.

Run from the repository root::

    python benchmarks/bench_long_trial.py           # writes benchmarks/results/long_trial.{md,json}
    python benchmarks/bench_long_trial.py --quick   # 300 and 1,000 frames

Each trial is the synthetic turn slowed down to the trial's length (two
cameras, 320x240 px, 200 frames/s, noise 2 grey levels; rendered once into
``benchmarks/.cache/long/``), seeded with one simulated click per landmark
and camera. Each run is a fresh process running the whole pipeline
(tracking with the re-anchoring rounds and the completion stage,
triangulation, smoothing, kinematics, the output files) with one worker, so
its peak resident memory is all of it: the largest of the peaks of its
phases (``VmHWM``, reset between them) and ``ru_maxrss`` from ``os.wait4``.
Decoded frames go to the frame cache on disk (``out/.cache/``, 2 bytes per
pixel per frame), not to memory.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CACHE = HERE / ".cache" / "long"
RESULTS = HERE / "results"
FPS = 200.0
SIZE = (320, 240)


def _render(n_frames: int) -> Path:
    from kinodigit import load_truth, make_synthetic_trial, read_trial, write_seeds
    from kinodigit.simulated_operator import simulated_clicks
    from vision.synth import SynthSettings

    folder = CACHE / f"{n_frames}"
    if (folder / "seeds.csv").exists():
        return folder
    seconds = n_frames / FPS
    settings = SynthSettings(image_size=SIZE, fps=FPS, turn_duration_s=seconds, duration_s=seconds,
                             noise_sigma=2.0, seed=3)
    make_synthetic_trial(folder, settings=settings, replace=True)
    truth = load_truth(folder)
    write_seeds(folder, simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=0.5, seed=0),
                read_trial(folder))
    return folder


def _peak_mib(reset: bool = True) -> float:
    """This process's peak resident memory since the last reset (``VmHWM``), MiB; then reset it (Linux)."""
    with open("/proc/self/status") as fh:
        peak = next(int(line.split()[1]) for line in fh if line.startswith("VmHWM:")) / 1024.0
    if reset:
        with open("/proc/self/clear_refs", "w") as fh:  # "5" resets VmHWM to the current RSS
            fh.write("5")
    return peak


def _result_bytes(obj, seen=None) -> int:
    """Bytes of the numpy arrays a result holds (its dataclass fields, recursively)."""
    import dataclasses

    import numpy as np

    seen = set() if seen is None else seen
    if id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return obj.nbytes
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return sum(_result_bytes(getattr(obj, f.name), seen) for f in dataclasses.fields(obj))
    if isinstance(obj, (tuple, list)):
        return sum(_result_bytes(v, seen) for v in obj)
    if isinstance(obj, dict):
        return sum(_result_bytes(v, seen) for v in obj.values())
    return 0


def _child(folder: str) -> None:
    """Run the pipeline on ``folder`` and print its numbers as one JSON line.

    The peak of each phase (tracking, the 3-D stages, writing the files) is
    read from ``VmHWM``, which is reset between phases: the tracking phase
    ends where ``kinodigit.pipeline`` calls ``reconstruct``.
    """
    import kinodigit.pipeline as pipeline
    from calib import vouched
    from kinodigit import run_trial, write_outputs

    phases = {}
    real = pipeline.reconstruct

    def reconstruct(*args, **kw):
        phases["tracking"] = _peak_mib()
        out = real(*args, **kw)
        phases["3-D stages"] = _peak_mib()
        return out

    pipeline.reconstruct = reconstruct
    _peak_mib()  # the imports' peak is not the run's
    t0 = time.perf_counter()
    res = run_trial(folder, workers=1, resume=False)
    write_outputs(folder, res)
    phases["write outputs"] = _peak_mib(reset=False)
    wall = time.perf_counter() - t0
    ok = vouched(res.status2d)
    print(json.dumps({"wall_s": wall, "n_frames": int(res.status2d.shape[1]), "vouched": float(ok.mean()),
                      "phase_peak_mib": phases, "result_mib": _result_bytes(res) / 2**20,
                      "timings_s": res.timings_s}))


def _measure(folder: Path) -> dict:
    """Run :func:`_child` in a fresh process; its numbers and its peak resident memory (MiB)."""
    shutil.rmtree(folder / "out", ignore_errors=True)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    p = subprocess.Popen([sys.executable, __file__, "--child", str(folder)], stdout=subprocess.PIPE,
                         stderr=subprocess.DEVNULL, env=env, cwd=ROOT)
    out = p.stdout.read()
    p.stdout.close()
    _, status, usage = os.wait4(p.pid, 0)
    if status != 0:
        raise RuntimeError(f"{folder}: the run failed (wait status {status})")
    row = json.loads(out.decode().strip().splitlines()[-1])
    # the child resets its high-water mark between phases, and ru_maxrss follows it: the run's peak is the
    # largest of the phases' (and of ru_maxrss, the last phase's)
    row["peak_rss_mib"] = max(usage.ru_maxrss / 1024.0, *row["phase_peak_mib"].values())  # KiB on Linux
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="300 and 1,000 frames")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(args.child)
        return 0
    counts = (300, 1000) if args.quick else (1000, 3000, 10000)
    started = time.perf_counter()
    rows = []
    for n in counts:
        t0 = time.perf_counter()
        folder = _render(n)
        render_s = time.perf_counter() - t0
        row = _measure(folder)
        row["render_s"] = render_s
        rows.append(row)
        print(f"{n} frames: peak {row['peak_rss_mib']:.1f} MiB, {row['wall_s']:.0f} s", flush=True)
    machine = {"cpu": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
               "python": platform.python_version()}
    doc = {"date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), "machine": machine,
           "image_size": SIZE, "fps": FPS, "rows": rows, "wall_s": time.perf_counter() - started}
    RESULTS.mkdir(exist_ok=True)
    name = "long_trial_quick" if args.quick else "long_trial"
    (RESULTS / f"{name}.json").write_text(json.dumps(doc, indent=1) + "\n")
    first, last = rows[0], rows[-1]
    lines = [
        "# Peak memory against trial length (issue 8)",
        "",
        f"Produced by `python benchmarks/bench_long_trial.py{' --quick' if args.quick else ''}` on {doc['date']} "
        f"in {doc['wall_s'] / 60:.1f} min; {machine['cpus']} CPUs, Python {machine['python']}. "
        "`kinodigit.run_trial` (the whole pipeline, one worker) in a fresh process per trial; its peak resident "
        "memory is the largest of its phases' (`VmHWM`, reset between phases). "
        f"Two cameras, {SIZE[0]}x{SIZE[1]} px, {FPS:g} frames/s, the synthetic turn slowed to the trial's length, "
        "one click per landmark and camera.",
        "",
        "| frames | peak memory (MiB) | per 1,000 frames more (MiB) | peak while tracking (MiB) | "
        "peak in the 3-D stages (MiB) | peak writing the files (MiB) | arrays of the result (MiB) | wall time (s) | "
        "vouched-for samples |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        slope = ("" if r is first else
                 f"{1000 * (r['peak_rss_mib'] - first['peak_rss_mib']) / (r['n_frames'] - first['n_frames']):.2f}")
        ph = r["phase_peak_mib"]
        lines.append(f"| {r['n_frames']} | {r['peak_rss_mib']:.1f} | {slope} | {ph['tracking']:.1f} | "
                     f"{ph['3-D stages']:.1f} | {ph['write outputs']:.1f} | {r['result_mib']:.1f} | {r['wall_s']:.0f} | "
                     f"{100 * r['vouched']:.1f} % |")
    growth = last["peak_rss_mib"] / first["peak_rss_mib"]
    per_frame = 1024 * (last["result_mib"] - first["result_mib"]) / (last["n_frames"] - first["n_frames"])
    lines += ["", f"From {first['n_frames']} to {last['n_frames']} frames ({last['n_frames'] / first['n_frames']:.0f} "
              f"times as many) the peak grows {growth:.2f} times. The arrays of the result (tracks, 3-D points, "
              f"covariances, kinematics) take {per_frame:.1f} kB per frame. Phase peaks are `VmHWM`, reset between "
              "phases; the tracking phase ends where `run_trial` calls `reconstruct`.", ""]
    (RESULTS / f"{name}.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
