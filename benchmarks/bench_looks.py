#!/usr/bin/env python
"""The look matrix (issue 20, build 4): ``kinodigit track`` from one click per landmark and camera on every look.

Run from the repository root::

    PYTHONPATH=. python benchmarks/bench_looks.py              # every look of vision.synth.LOOKS
    PYTHONPATH=. python benchmarks/bench_looks.py --looks ring,markerless --seed 62
    PYTHONPATH=. python benchmarks/bench_looks.py --looks disc,dark --with exposure_s=0.004 --seed 65 \
        --out benchmarks/results/looks_blur_s65     # looks combined: fresh looks for a rule fixed before

For each look (``vision.synth.look_settings``: the look's fields on the
default two-camera trial, ``--duration-s`` long, rendered with ``--seed``, a
seed no other benchmark renders with: a look measured after a change of rule
is rendered afresh, leave-one-look-out), the simulated operator clicks every
landmark once per camera at its first visible frame
(``kinodigit.simulated_operator.simulated_clicks``, the demo's click error:
0.5 px on markers, 1 px on features), and the trial is tracked as
``kinodigit track`` does (``kinodigit.track_inputs``: default settings, the
trial's true calibration, one worker). Beside it, the plain NCC tracker of
the issue (``kinodigit.bench.trackers.run_skimage``: a 21 px template of the
click, a 61 px window around the last position, no failure test) from the
same clicks. Accuracy is ``kinodigit.tracking_accuracy`` against the exact
truth: vouched-for = seeded, corrected, tracked, estimated.

Writes ``benchmarks/results/looks.md`` and ``looks.json`` (``--out``); every
figure is computed in the run. Trials are rendered into ``benchmarks/.cache/looks/``.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from calib import atomic_write_text, vouched
from kinodigit import load_trial_inputs, load_truth, make_synthetic_trial, read_trial, seeds_by_camera, track_inputs
from kinodigit.bench.trackers import run_skimage
from kinodigit.simulated_operator import click_sigma_for, simulated_clicks
from kinodigit.track_eval import tracking_accuracy
from kinodigit.trial import frames_path, write_seeds
from vision import open_frames
from vision.synth import LOOKS, SynthSettings, look_settings

REPO = Path(__file__).resolve().parent.parent
CACHE = REPO / "benchmarks" / ".cache" / "looks"
CLICK_SEED = 0
#: The plain NCC tracker of issue 20: a 21 px template, a 61 px window.
NCC_HALF_PX, NCC_RADIUS_PX = 10, 30


def render(look: str, seed: int, duration_s: float, extra: dict | None = None) -> tuple[Path, SynthSettings, float]:
    settings = look_settings(look, base=SynthSettings(duration_s=duration_s, seed=seed))
    extra = extra or {}
    if extra:  # a look combined with more fields: a fresh look for a rule fixed before
        settings = dataclasses.replace(settings, **extra)
    tag = "".join(f"-{k}{v}" for k, v in sorted(extra.items()))
    folder = CACHE / f"{look}-s{seed}-d{duration_s:g}{tag}"
    if (folder / "truth" / "truth.npz").is_file() and (folder / "trial.toml").is_file():
        return folder, settings, 0.0
    t0 = time.perf_counter()
    make_synthetic_trial(folder, settings=settings, replace=True)
    return folder, settings, time.perf_counter() - t0


def measure(look: str, seed: int, duration_s: float, extra: dict | None = None) -> dict:
    folder, settings, render_s = render(look, seed, duration_s, extra)
    truth = load_truth(folder)
    spec = read_trial(folder)
    clicks = simulated_clicks(truth.points2d_px, truth.visible, click_sigma_px=click_sigma_for(settings),
                              seed=CLICK_SEED)
    write_seeds(folder, clicks, spec)
    inputs = load_trial_inputs(folder)
    t0 = time.perf_counter()
    tracks = track_inputs(inputs, workers=1, resume=False)
    track_s = time.perf_counter() - t0
    ours = tracking_accuracy(tracks.xy_px, tracks.status, tracks.sigma_px, truth.points2d_px, truth.visible)
    per_cam = seeds_by_camera(clicks, len(spec.cameras))
    K = len(spec.landmarks)
    xy = np.full(truth.points2d_px.shape, np.nan)
    t0 = time.perf_counter()
    for c, src in enumerate(spec.cameras):
        with open_frames(frames_path(folder, src), camera=src.name) as frames:
            xy[c] = run_skimage(frames, per_cam[c], K, half_px=NCC_HALF_PX, radius_px=NCC_RADIUS_PX)[0]
    ncc_s = time.perf_counter() - t0
    err = np.linalg.norm(xy - truth.points2d_px, axis=-1)
    vis = truth.visible
    n_vis = int(vis.sum())
    ncc = {"within_2px": float((vis & (err <= 2.0)).sum() / n_vis), "within_5px": float((vis & (err <= 5.0)).sum() / n_vis),
           "positioned_off_2px_visible": int((vis & (err > 2.0)).sum()),
           "positioned_hidden": int((~vis & np.isfinite(err)).sum()), "seconds": ncc_s}
    off = ~np.isfinite(tracks.xy_px).all(-1)
    return {"look": look, "fields": {**dict(LOOKS[look]), **(extra or {})}, "folder": str(folder.relative_to(REPO)), "render_s": render_s,
            "track_s": track_s, "n_clicks": len(clicks), "ours": ours.as_dict(),
            "ours_within_2px": float((vis & ~off & (np.linalg.norm(tracks.xy_px - truth.points2d_px, axis=-1) <= 2.0)
                                      & vouched(tracks.status)).sum() / n_vis),
            "ncc": ncc, "agreement": [a.__dict__ if hasattr(a, "__dict__") else str(a) for a in tracks.agreement]}


def machine() -> dict:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=REPO, capture_output=True, text=True,
                            check=False).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "vision", "kinodigit", "calib", "kinematics"], cwd=REPO,
                           capture_output=True, text=True, check=False).stdout.strip()
    return {"date_utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M:%S UTC"), "commit": commit,
            "uncommitted_changes_in_code": bool(dirty), "nproc": os.cpu_count(),
            "load_average_start": list(os.getloadavg()), "python": platform.python_version(),
            "numpy": np.__version__, "opencv": cv2.__version__}


def pct(v: float) -> str:
    return "" if not np.isfinite(v) else f"{100 * v:.1f}"


def table(rows: list[dict]) -> str:
    head = ("| look | vouched for, % of visible | vouched > 2 px off, visible / hidden | RMS of vouched, px | "
            "axis errors within 1 / 2 sigma, % | occlusions re-acquired, % | plain NCC within 2 / 5 px, % | "
            "flagged: samples, % > 5 px off | plain NCC > 2 px off (visible) | track s |")
    out = [head, "|" + "---|" * 10]
    for r in rows:
        o, n = r["ours"], r["ncc"]
        reacq = o["n_reacquired"] / o["n_occlusions"] if o["n_occlusions"] else float("nan")
        out.append(f"| `{r['look']}` | {pct(o['confident_fraction'])} | {o['n_gross']} / {o['n_gross_invisible']} | "
                   f"{o['rms_px']:.3f} | {pct(o['axis_within_1sigma'])} / {pct(o['axis_within_2sigma'])} | "
                   f"{pct(reacq)} | {pct(n['within_2px'])} / {pct(n['within_5px'])} | "
                   f"{o.get('n_flagged', '')}, {pct(o.get('flag_precision', float('nan')))} | "
                   f"{n['positioned_off_2px_visible']} | {r['track_s']:.0f} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--looks", default=",".join(LOOKS), help="comma-separated look names (default: all)")
    ap.add_argument("--seed", type=int, default=64,
                    help="render seed (default 64: used by no other benchmark, and new since the round-marker "
                         "templates and the per-landmark score and motion thresholds)")
    ap.add_argument("--duration-s", type=float, default=0.6)
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "looks")
    ap.add_argument("--with", dest="extra", action="append", default=[], metavar="FIELD=VALUE",
                    help="a vision.synth.SynthSettings field set on top of every look (repeat as needed; "
                         "e.g. --with exposure_s=0.004 for the looks with motion blur)")
    args = ap.parse_args(argv)
    names = {f.name for f in dataclasses.fields(SynthSettings)}
    extra = {}
    for item in args.extra:
        key, sep, text = item.partition("=")
        if not sep or key not in names:
            ap.error(f"--with {item!r}: expected FIELD=VALUE with a field of vision.synth.SynthSettings")
        try:
            extra[key] = json.loads(text)
        except json.JSONDecodeError:
            extra[key] = text
    looks = [s.strip() for s in args.looks.split(",") if s.strip()]
    bad = [s for s in looks if s not in LOOKS]
    if bad:
        ap.error(f"--looks: unknown look(s) {', '.join(bad)} (expected some of {', '.join(LOOKS)})")
    info = machine()
    t0 = time.perf_counter()
    rows = []
    for look in looks:
        rows.append(measure(look, args.seed, args.duration_s, extra))
        r = rows[-1]
        sys.stderr.write(f"{look}: vouched {pct(r['ours']['confident_fraction'])} %, gross {r['ours']['n_gross']}/"
                         f"{r['ours']['n_gross_invisible']}, NCC within 2 px {pct(r['ncc']['within_2px'])} % "
                         f"({r['track_s']:.0f} s)\n")
    info["minutes"] = (time.perf_counter() - t0) / 60
    doc = {"format_version": 1, "machine": info, "seed": args.seed, "duration_s": args.duration_s, "with": extra,
           "click_seed": CLICK_SEED, "ncc": {"template_half_px": NCC_HALF_PX, "window_radius_px": NCC_RADIUS_PX},
           "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out.with_suffix(".json"), json.dumps(doc, indent=1, default=str) + "\n")
    md = ["# The look matrix: `kinodigit track` from one click per landmark and camera (issue 20)", "",
          f"Produced by `python benchmarks/bench_looks.py` on {info['date_utc']} in {info['minutes']:.1f} min "
          f"(git {info['commit']}{', with uncommitted code changes' if info['uncommitted_changes_in_code'] else ''}); "
          f"{info['nproc']} CPUs, shared (load average {info['load_average_start'][0]:.2f} at the start); "
          f"Python {info['python']}, numpy {info['numpy']}, OpenCV {info['opencv']}. Every figure is computed by "
          "the script.", "",
          f"Trials: the default two-camera trial, {args.duration_s:g} s at 100 frames/s, each look's fields "
          f"(`vision.synth.LOOKS`, `docs/synth-looks.md`)"
          f"{' with ' + ', '.join(f'`{k} = {v}`' for k, v in extra.items()) + ' on top' if extra else ''}, "
          f"rendered with seed {args.seed}. Clicks: one per landmark "
          "and camera at its first visible frame, truth + N(0, 0.5 px) on markers, N(0, 1 px) on features. "
          "Tracked as `kinodigit track` does (default settings, true calibration, one worker). Plain NCC: "
          f"a {2 * NCC_HALF_PX + 1} px template of the click, a {2 * NCC_RADIUS_PX + 1} px window around the last "
          "position, every sample reported (no failure test).", "",
          "Acceptance of issue 20 on every look: >= 95 % vouched for, no vouched-for sample > 2 px off (visible "
          "or hidden), RMS <= 0.15 px, axis errors within 2 sigma 90-97 %. Flags (issue 21): the share of the "
          "flagged (`predicted`) samples more than 5 px from the truth, which should be most of them.", "",
          table(rows), ""]
    atomic_write_text(args.out.with_suffix(".md"), "\n".join(md))
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
