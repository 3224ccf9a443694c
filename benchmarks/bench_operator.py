"""The operator measure (issue 20, build items 3 and 6): how many clicks a simulated operator needs.

For each look of the matrix (``vision.synth.LOOKS``, ``docs/synth-looks.md``)
a short trial is rendered (0.5 s at 100 frames/s, 1024x768 px, two cameras,
render seed ``SEED``, used nowhere else in ``benchmarks/``), and the simulated
operator (:func:`kinodigit.simulated_operator.operator_rounds`) seeds it with
one click per landmark and camera, runs it, then for up to ``ROUNDS`` review
rounds clicks at the first frame of every run of visible samples with no
vouched-for one, corrects every visible vouched-for sample (not a click) more
than 2 px off, and re-runs. Click error: 0.5 px per axis on markers, 1 px
markerless (``click_sigma_for``).

Acceptance (issue 20): on every look, complete coverage (>= 99 % of the
visible samples vouched for within 2 px) with no gross error after at most 4
rounds and at most 3 % of the clicks of a manual digitization (every visible
sample once). The tables say for each look whether it was met.

Run: ``PYTHONPATH=. python3 benchmarks/bench_operator.py [--looks ring markerless ...] [--rounds 4]
[--duration-s 0.5] [--name operator]``.
Writes ``benchmarks/results/operator.md`` and ``operator.json``; trials in
``benchmarks/.cache/operator/``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))

from calib import atomic_write_text  # noqa: E402
from kinodigit import make_synthetic_trial  # noqa: E402
from kinodigit.simulated_operator import ROUND_COLUMNS, click_sigma_for, operator_rounds, round_rows  # noqa: E402
from vision.synth import LOOKS, look_settings  # noqa: E402

SEED = 2611  # the renders: not used elsewhere in benchmarks/
CLICK_SEED = 2612
DURATION_S, FPS = 0.5, 100.0
ROUNDS = 4
#: A marker look, the markerless look and camera looks.
DEFAULT_LOOKS = ("ring", "markerless", "blur", "jpeg")
#: The acceptance of issue 20.
COVERAGE, MAX_CLICKS_SHARE, MAX_ROUNDS = 0.99, 0.03, 4


def log(msg: str) -> None:
    print(f"[{datetime.now(timezone.utc):%H:%M:%S}] {msg}", file=sys.stderr, flush=True)


def machine() -> dict:
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "calib", "kinematics", "vision", "kinodigit"], cwd=REPO,
                           capture_output=True, text=True).stdout.strip()
    return {"date_utc": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC"), "nproc": os.cpu_count(),
            "platform": platform.platform(), "python": platform.python_version(), "git_commit": commit,
            "uncommitted_library_changes": bool(dirty), "load_average_start": list(os.getloadavg())}


def run_look(name: str, rounds: int, duration_s: float = DURATION_S) -> dict:
    settings = look_settings(name).replace(duration_s=duration_s, fps=FPS, seed=SEED)
    folder = REPO / "benchmarks" / ".cache" / "operator" / name
    t0 = time.perf_counter()
    make_synthetic_trial(folder, settings=settings, replace=True)
    render_s = time.perf_counter() - t0
    sigma = click_sigma_for(settings)
    t0 = time.perf_counter()
    res = operator_rounds(folder, rounds=rounds, click_sigma_px=sigma, seed=CLICK_SEED)
    rows = round_rows(res)
    met = next((r for r in res.rounds if r.round <= MAX_ROUNDS and r.coverage >= COVERAGE and r.clean), None)
    return {"look": name, "fields": dict(LOOKS[name]), "click_sigma_px": sigma,
            "full_manual_clicks": res.full_manual_clicks, "rounds": rows, "render_s": render_s,
            "rounds_s": time.perf_counter() - t0,
            "complete_clean_at_round": None if met is None else met.round,
            "clicks_pct_then": None if met is None else 100.0 * met.clicks_share,
            "accepted": met is not None and met.clicks_share <= MAX_CLICKS_SHARE}


def markdown(report: dict) -> str:
    m = report["machine"]
    out = ["# The operator measure (issue 20, build items 3 and 6)", "",
           f"Produced by `PYTHONPATH=. python3 {report['command']}` on {m['date_utc']} at commit "
           f"`{m['git_commit']}`" + (" (with uncommitted library changes)" if m["uncommitted_library_changes"] else "")
           + f"; machine: {m['nproc']} CPUs, {m['platform']}, Python {m['python']}, load average at the start "
           f"{', '.join(f'{v:.2f}' for v in m['load_average_start'])}. Every figure is computed by the script.", "",
           f"Trials: `look_settings(look)` with `duration_s={report['duration_s']}`, `fps={FPS}`, `seed={SEED}` "
           "(two cameras, "
           "1024x768 px, the default turn); the simulated operator `kinodigit.simulated_operator.operator_rounds` "
           f"(click seed {CLICK_SEED}, click error per axis 0.5 px on markers, 1 px markerless; up to "
           f"{report['rounds_max']} review rounds). Round 0: one click per landmark and camera at its first visible "
           "frame. Each review round: a click at the first frame of every run of visible samples with no "
           "vouched-for one (lost or flagged), a correction at every visible vouched-for sample that is not a click "
           "and is more than 2 px off; then the trial is run again. Hidden (not visible) vouched-for samples get "
           "no click (seeds.csv cannot delete one); they count as hidden gross errors when more than 2 px off.", "",
           "Columns: **seeds** and **corr.** the clicks added before that round's run (new seeds, corrections); "
           "**clicks %** all clicks so far over a fully manual digitization (every visible sample once); "
           "**coverage %** visible samples vouched for and within 2 px; **gross vis./hid.** vouched-for samples "
           "more than 2 px off where the landmark is visible / hidden; **wrong outside** those away from the "
           "samples clicked in that round, **(before)** the same samples' count in the run before (a round "
           "converges where wrong outside <= before).", "",
           f"Acceptance: coverage >= {100 * COVERAGE:g} % and no gross error after at most {MAX_ROUNDS} rounds, "
           f"with at most {100 * MAX_CLICKS_SHARE:g} % of the manual clicks.", "",
           "| look | met at round | clicks % then | accepted |", "|---|---:|---:|---|"]
    for r in report["looks"]:
        at = "not met" if r["complete_clean_at_round"] is None else str(r["complete_clean_at_round"])
        pct = "" if r["clicks_pct_then"] is None else f"{r['clicks_pct_then']:.2f}"
        out.append(f"| {r['look']} | {at} | {pct} | {'yes' if r['accepted'] else '**no**'} |")
    for r in report["looks"]:
        out += ["", f"## {r['look']} ({json.dumps(r['fields'])}; click error {r['click_sigma_px']:g} px; "
                f"{r['full_manual_clicks']} manual clicks; rounds {r['rounds_s']:.0f} s)", "",
                "| round | seeds | corr. | clicks | clicks % | coverage % | gross vis. | gross hid. | wrong outside "
                "| (before) |", "|" + "---:|" * 10]
        for row in r["rounds"]:
            b = row["wrong_outside_before"]
            out.append(f"| {row['round']} | {row['new_seeds']} | {row['corrections']} | {row['clicks']} | "
                       f"{row['clicks_pct']:.2f} | {row['coverage_pct']:.2f} | {row['gross_visible']} | "
                       f"{row['gross_hidden']} | {row['wrong_outside']} | {'-' if b is None else b} |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--looks", nargs="+", default=list(DEFAULT_LOOKS), choices=list(LOOKS))
    ap.add_argument("--rounds", type=int, default=ROUNDS)
    ap.add_argument("--duration-s", type=float, default=DURATION_S, help="trial length (default 0.5 s)")
    ap.add_argument("--name", default="operator", help="results file name, without .md/.json (default operator)")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    args = ap.parse_args(argv)
    report = {"machine": machine(), "command": " ".join(["benchmarks/bench_operator.py", *(argv or sys.argv[1:])]),
              "rounds_max": args.rounds, "seed": SEED, "click_seed": CLICK_SEED,
              "duration_s": args.duration_s, "fps": FPS, "columns": list(ROUND_COLUMNS), "looks": []}
    for name in args.looks:
        log(f"look {name}")
        r = run_look(name, args.rounds, args.duration_s)
        last = r["rounds"][-1]
        log(f"  round {last['round']}: clicks {last['clicks_pct']:.2f} %, coverage {last['coverage_pct']:.2f} %, "
            f"gross {last['gross_visible']}/{last['gross_hidden']}, {r['rounds_s']:.0f} s")
        report["looks"].append(r)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / f"{args.name}.json", json.dumps(report, indent=1) + "\n")
    atomic_write_text(args.out / f"{args.name}.md", markdown(report))
    log(f"wrote {args.out / (args.name + '.md')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
