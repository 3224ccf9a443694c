"""Report formatting of ``benchmarks/bench_tracking.py``: the acceptance table, the speed table, the markdown.

Kept apart from the measuring script; every figure comes from the report
dictionary the script built in its run.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
from pathlib import Path

import cv2
import numpy as np
import skimage

from bench_constants import (
    BASE_SYNTH,
    CLICK_SEED,
    CLICK_SIGMA_PX,
    GROSS_PX,
    REPO,
    TRACK_TRIAL_ROUNDS,
)

__all__ = ["acceptance", "machine_info", "markdown", "speed_table"]


def speed_table(speed: dict) -> str:
    head = ("| method | repeats | s (both cameras) | frames/s | ms/frame | vs decode only | tracked w/o click "
            "| RMS px | p99 px | max px | unflagged > 2 px | confident while hidden |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in speed["rows"]:
        a = r.get("accuracy")
        acc = ("| - | - | - | - | - | - |" if a is None else
               f"| {100 * a['confident_fraction']:.2f} % | {a['rms_px']:.3f} | {a['p99_px']:.3f} | {a['max_px']:.2f} "
               f"| {a['n_gross']} | {a['n_confident_invisible']} |")
        over = "-" if r["method"] == "decode only" else f"{r['overhead_vs_decode_pct']:+.0f} %"
        lines.append(f"| {r['method']} | {r['repeats']} | {r['seconds']:.2f} | {r['frames_per_s']:.1f} "
                     f"| {r['ms_per_frame']:.1f} | {over} " + acc)
    return "\n".join(lines)


def _acceptance_accuracy(a: dict) -> list[tuple[str, str, bool]]:
    return [
        ("RMS error of (confident) visible samples <= 0.15 px", f"{a['rms_px']:.3f} px", a["rms_px"] <= 0.15),
        ("99th percentile <= 0.5 px", f"{a['p99_px']:.3f} px", a["p99_px"] <= 0.5),
        (">= 98 % of visible samples tracked without a further click", f"{100 * a['confident_fraction']:.2f} %",
         a["confident_fraction"] >= 0.98),
        ("re-acquisition within 3 frames after an occlusion",
         f"{100 * a['reacquired_within_fraction']:.1f} % of {a['n_occlusions']} occlusions "
         f"({a['n_occlusions'] - a['n_reacquired']} never)", a["reacquired_within_fraction"] == 1.0),
        ("no confident sample with error > 2 px",
         f"{a['n_gross']} (+{a['n_gross_invisible']} while hidden; {a['n_confident_invisible']} confident samples "
         "of markers less than half showing)", a["n_gross"] == 0 and a["n_gross_invisible"] == 0),
        ("sigma calibrated: per-axis errors within 1 / 2 sigma near 68.3 / 95.4 % (here: +-5 / +-3 points)",
         f"{100 * a['axis_within_1sigma']:.1f} / {100 * a['axis_within_2sigma']:.1f} %",
         abs(a["axis_within_1sigma"] - 0.683) <= 0.05 and abs(a["axis_within_2sigma"] - 0.954) <= 0.03),
    ]


def acceptance(report: dict) -> list[tuple[str, str, bool, str]]:
    """(criterion, measured, met, ``track_camera`` alone): accuracy rows of ``track_trial`` (default rounds), default trial."""
    cols = report["accuracy"]["accuracy"]["columns"]
    ours = _acceptance_accuracy(cols[f"track_trial r={TRACK_TRIAL_ROUNDS[-1]}"])
    alone = _acceptance_accuracy(cols["track_camera"])
    rows = [(c, v, ok, v1) for (c, v, ok), (_, v1, _) in zip(ours, alone)]
    if "speed" in report:
        ours = next(r for r in report["speed"]["rows"] if r["method"].startswith("ours"))
        rows.append(("tracking adds <= 30 % over decoding (one core)", f"{ours['overhead_vs_decode_pct']:+.0f} %",
                     ours["overhead_vs_decode_pct"] <= 30, "(track_camera, section b)"))
    if "memory" in report:
        m = report["memory"]["rows"]
        rows.append(("peak memory does not grow with the number of frames (here: by <= 5 %)",
                     f"{m[0]['peak_rss_kb'] / 1024:.1f} MiB ({m[0]['frames']} fr) vs "
                     f"{m[1]['peak_rss_kb'] / 1024:.1f} MiB ({m[1]['frames']} fr)",
                     report["memory"]["peak_growth_kb"] <= 0.05 * m[0]["peak_rss_kb"], "(track_camera, section d)"))
    return rows


def markdown(report: dict) -> str:
    m, s = report["machine"], report["settings"]
    out = [
        "# Tracking benchmark (issue 3)", "",
        f"Produced by `{report['command']}` on {m['date_utc']} in {report['run_time_s'] / 60:.1f} min "
        f"(git {m['git_commit']}{', uncommitted changes in vision/ or kinodigit/' if m['git_uncommitted_in_vision_or_kinodigit'] else ''}). "
        "Every figure below is computed by the script; none is typed in.", "",
        f"Machine: {m['cpu_model']}, {m['nproc']} CPUs ({m['cpus_usable']} usable), shared with other jobs "
        f"(load average {m['load_average_start'][0]:.2f} at the start, {report['load_average_end'][0]:.2f} at the end); "
        f"Python {m['python']}, numpy {m['numpy']}, OpenCV {m['opencv']}, scikit-image {m['skimage']}; "
        f"one thread per process (OMP_NUM_THREADS={m['omp_num_threads']}, cv2 threads {m['cv2_threads']}).", "",
        f"Trials: `kinodigit.make_synthetic_trial` with {json.dumps(BASE_SYNTH)} and the default motion "
        "(limb occlusions included), other fields default (`vision.synth.SynthSettings`); seeds: one simulated click per "
        f"landmark per camera at its first visible frame, truth + N(0, {CLICK_SIGMA_PX} px) per axis "
        f"(`kinodigit.simulated_operator.simulated_clicks`, seed {CLICK_SEED}). Trackers: `vision.track_camera` and `vision.multiview.track_trial` "
        "with the default `TrackerSettings` and `MultiviewSettings` (recorded in the JSON). "
        f"Trials rendered during this run: {len(report['rendered'])} ({sum(r[1] for r in report['rendered']):.0f} s); "
        "the others were reused from `benchmarks/.cache/` (rendered earlier with the same settings and renderer "
        "source), so the run time excludes their rendering. Definitions: `kinodigit/track_eval.py` (confident = seeded, "
        "corrected or tracked; errors over confident visible samples; an occlusion is an invisible run between "
        "visible frames).", "",
        f"## Acceptance (issue 3): `vision.multiview.track_trial` (rounds={TRACK_TRIAL_ROUNDS[-1]}, the default), "
        "default trial, both cameras", "",
        "| criterion | measured | met | `track_camera` alone |", "|---|---|---|---|",
    ]
    out += [f"| {c} | {v} | {'yes' if ok else 'NO'} | {v1} |" for c, v, ok, v1 in acceptance(report)]
    out += ["", "## a. Accuracy: `track_camera` per camera versus `track_trial`", "",
            "Same trials, same clicks. `track_camera`: `vision.track_camera` on each camera alone (sequentially; "
            "wall time summed). `track_trial r=N`: `vision.multiview.track_trial(frames_paths, cameras, seeds, "
            "n_landmarks=K, out_dir=<trial>/out, rounds=N, workers="
            f"{s['track_trial_workers'] if s['track_trial_workers'] is not None else 'default (min(cameras, CPUs))'}"
            ", resume=False, method='template', fps=spec.fps, landmarks=spec.landmarks)` (the joint 3-D tracker, `method='joint'`, the default "
            "with three cameras, is compared in `results/track_joint.md`) with the trial's true calibration (`kinodigit.load_trial_inputs(folder).cameras`); "
            "rounds=0 tracks the cameras independently (no anchors, no cross-check), rounds=3 (the default) "
            "adds the cross-camera re-acquisition rounds, the completion from named marker tracklets "
            "(`vision.multiview.complete_tracks`, given `fps`) and the run-level cross-check (contradicted runs become "
            "PREDICTED, so they count as flagged here). Anchors: the key frames the re-acquisition added "
            f"(`sum(len(v) for a in tracks.anchors for v in a.values())`); each is checked against the truth "
            f"(> {GROSS_PX:g} px from the true point, or placed where the landmark is hidden). Wall time includes "
            "the frame cache and the machine's other load.", ""]
    for acc in report["accuracy"].values():
        out += [f"### {acc['n_cameras']} cameras ({', '.join(acc['cameras'])}), {acc['n_frames']} frames, "
                f"1024x768, options {json.dumps({k: v for k, v in acc['options'].items() if k != 'duration_s'})}",
                "", "```text", acc["table"], "```", "",
                "`track_trial(rounds=0)` against `track_camera` (it tracks `vision.CachedFrames`: 16-bit cache, the same grey values up to float32 rounding): "
                f"statuses {'identical' if acc['rounds0_vs_track_camera']['same_status'] else 'DIFFERENT'}, missing "
                f"samples {'identical' if acc['rounds0_vs_track_camera']['same_missing'] else 'DIFFERENT'}, positions "
                f"within {acc['rounds0_vs_track_camera']['max_abs_dxy_px']:.1e} px."]
        wrong = [w for r in acc["runs"].values() for w in r["anchors_wrong"]]
        if wrong:
            out += ["", "Anchors off the truth (camera, landmark, frame, error px, hidden): "
                    + "; ".join(f"{w['camera']} {w['landmark']} f{w['frame']} "
                                f"{'-' if w['error_px'] is None else format(w['error_px'], '.2f')}"
                                f"{' hidden' if w['hidden'] else ''}" for w in wrong[:20])
                    + (f" (and {len(wrong) - 20} more)" if len(wrong) > 20 else "") + "."]
        out += ["", f"Largest errors of confident visible samples, `track_trial` rounds={TRACK_TRIAL_ROUNDS[-1]} "
                "(p99 order):", "",
                "| camera | landmark | confident samples | tracked w/o click | RMS px | p99 px | max px |",
                "|---|---|---|---|---|---|---|"]
        out += [f"| {r['camera']} | {r['landmark']} | {r['n']} | {100 * r['confident_fraction']:.1f} % | "
                f"{r['rms_px']:.3f} | {r['p99_px']:.3f} | {r['max_px']:.3f} |"
                for r in acc["worst_landmarks"]["track_trial"]]
        out += [""]
    if "sweep" in report:
        sw = report["sweep"]
        out += [f"### `track_camera` versus noise (grey levels, blur {BASE_SYNTH['blur_sigma_px']} px) and blur "
                f"(noise {BASE_SYNTH['noise_sigma']:g}), {s['sweep_duration_s']} s trials, 2 cameras", "",
                f"Variants: noise {', '.join(f'{v:g}' for v in s['noise_levels'])}; blur "
                f"{', '.join(f'{v:g} px' for v in s['blur_levels_px'])}.", "",
                "```text", sw["table"], "```"]
    if "speed" in report:
        sp = report["speed"]
        out += ["", f"## b. Speed on one core: {sp['n_cameras']} cameras x {sp['n_landmarks']} landmarks x "
                f"{sp['n_frames']} frames, {sp['image_size'][0]}x{sp['image_size'][1]} 8-bit PNG", "",
                "Each method decodes the frames itself in the same loop (decode + track); seconds are the best "
                "of the repeats, summed over cameras; frames/s counts camera frames. Accuracy over both cameras. "
                f"`track_camera` processes {sp['ours_frames_decoded_per_camera']} frames per camera (forward and "
                f"backward passes, each a decode from a plain frame source) for {sp['n_frames']} frames; "
                f"with `vision.CachedFrames` it decodes {sp['cached_frames_decoded_per_camera']}. Baselines start at each landmark's click and run "
                f"forward with a {2 * sp['baseline_template_half_px'] + 1} px square template/box; "
                f"skimage searches {sp['baseline_search_radius_px']} px around the last position, refines with "
                "`vision.subpixel_peak` and never flags; CSRT flags only when its `update` fails.", "",
                speed_table(sp)]
        prim = sp.get("primitives")
        if prim:
            out += ["", "Time inside the OpenCV calls that the matching is made of, measured in one more run of "
                    "each (`cv2.matchTemplate`: the correlation; `cv2.blur`: the contrast check), as a share of "
                    "the decode-only time. The second row clicks every landmark in the middle frame of each of its "
                    f"visible runs ({sp['n_run_clicks']} clicks), so nearly every visible sample is tracked: "
                    "the cost of tracking at the coverage asked for, without the completion stage.", "",
                    "| method | cv2.matchTemplate calls | s | % of decoding | cv2.blur calls | s | % of decoding |",
                    "|---|---|---|---|---|---|---|"]
            for m, p in prim.items():
                out.append(f"| {m} | " + " | ".join(
                    f"{p['calls'][n]} | {p['seconds'][n]:.2f} | {p['pct_of_decode'][n]:.0f} %"
                    for n in ("matchTemplate", "blur")) + " |")
    if "scaling" in report:
        sc = report["scaling"]
        out += ["", "## c. Scaling to 2 processes", "",
                f"{sc['method']}, same trial as b, best of {sc['repeats']}: sequential {sc['sequential_s']:.2f} s "
                f"({sc['sequential_frames_per_s']:.1f} frames/s), 2 processes {sc['parallel_s']:.2f} s "
                f"({sc['parallel_frames_per_s']:.1f} frames/s): speedup {sc['speedup']:.2f} on "
                f"{report['machine']['cpus_usable']} shared CPUs; identical results: {sc['identical_results']}."]
    if "memory" in report:
        me = report["memory"]
        out += ["", "## d. Peak memory versus number of frames", "", me["note"] + ".", "",
                "| frames | RSS after imports (MiB) | RSS before tracking (MiB) | peak RSS (MiB) | tracking s |"
                " tracked w/o click |", "|---|---|---|---|---|---|"]
        out += [f"| {r['frames']} | {r['rss_after_imports_kb'] / 1024:.1f} | {r['rss_before_tracking_kb'] / 1024:.1f} "
                f"| {r['peak_rss_kb'] / 1024:.1f} | {r['seconds']:.1f} | {100 * r['confident_fraction']:.1f} % |"
                for r in me["rows"]]
        out += ["", f"Peak growth from {me['rows'][0]['frames']} to {me['rows'][1]['frames']} frames: "
                f"{me['peak_growth_kb'] / 1024:+.1f} MiB."]
    out += ["", "## Settings", "", "```json", json.dumps(report["settings"], indent=1), "```", ""]
    return "\n".join(out)


def machine_info() -> dict:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    git = {}
    for key, cmd in (("commit", ["git", "rev-parse", "--short", "HEAD"]),
                     ("dirty_tracker_files", ["git", "status", "--porcelain", "vision", "kinodigit"])):
        p = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, check=False)
        git[key] = p.stdout.strip()
    return {
        "date_utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M:%S UTC"),
        "nproc": os.cpu_count(), "cpus_usable": len(os.sched_getaffinity(0)), "cpu_model": model,
        "load_average_start": list(os.getloadavg()), "python": platform.python_version(),
        "numpy": np.__version__, "opencv": cv2.__version__, "skimage": skimage.__version__,
        "cv2_threads": cv2.getNumThreads(), "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
        "git_commit": git["commit"], "git_uncommitted_in_vision_or_kinodigit": bool(git["dirty_tracker_files"]),
    }
