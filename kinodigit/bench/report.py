"""The benchmark report: ``OUT/report.html`` (self-contained, plots embedded) and the same figures as CSV.

Every number in the report comes from the :class:`ScenarioResult` objects of
the run that writes it; nothing is typed in.
"""

from __future__ import annotations

import html
import json
import math
import warnings
from pathlib import Path

import numpy as np

from calib import atomic_write_bytes
from kinematics import residual_analysis

from ..htmlreport import (
    STYLE,
    figure,
    fmt_cell,
    html_table,
    machine_info,
    png_base64,
    write_csv,
)
from ..simulated_operator import ROUND_COLUMNS, round_rows
from .paper import table1_rows, table2_rows, table3_rows
from .runner import METHODS

__all__ = ["write_report", "machine_info", "operator_section", "scenario_rows"]

_LABELS = {"ours": "kinodigit (tracked, one click per landmark and camera)",
           "manual": "manual digitizing, paper's operator error",
           "paper": "paper's processing of our tracks (ray midpoint, Gram 3-point)",
           "skimage": "skimage match_template from the same clicks, our reconstruction",
           "csrt": "OpenCV CSRT from the same clicks, our reconstruction"}
_COLOURS = {"ours": "#1f77b4", "manual": "#d62728", "paper": "#2ca02c", "skimage": "#9467bd", "csrt": "#ff7f0e"}
#: Lines of the stick figure besides the rigid segments: the trunk and the head.
_TRUNK_LINES = (("r_heel", "r_toe"), ("l_heel", "l_toe"), ("r_shoulder", "r_hip"), ("l_shoulder", "l_hip"),
                ("cervicale", "head_vertex"), ("suprasternale", "navel"))
_COLUMNS = ("scenario", "factor", "value", "calibration", "method", "n_cameras", "n_frames", "clicks",
            "2d_px_rms", "2d_px_p95", "2d_px_max", "lost_fraction", "unflagged_gross", "3d_mm_n", "3d_mm_rms",
            "3d_mm_p95", "3d_mm_max", "3d_measured_mm_n", "3d_measured_mm_rms", "3d_measured_mm_p95",
            "3d_measured_mm_max", "3d_smoothed_mm_rms", "com_mm_rms", "com_mm_max", "velocity_m_s_rms",
            "acceleration_m_s2_rms", "com_velocity_m_s_rms", "com_acceleration_m_s2_rms", "segment_sd_mm",
            "segment_sd_true_mm", "com_frames")


def _methods(*results) -> list[str]:
    """The methods every one of ``results`` ran, in :data:`METHODS` order."""
    return [m for m in METHODS if all(m in r.metrics for r in results)]


def scenario_rows(results) -> list[dict]:
    """One row per scenario and method (the columns of ``scenarios.csv``)."""
    rows = []
    for r in results:
        for m in _methods(r):
            met = r.metrics[m]
            row = {"scenario": r.scenario.name, "factor": r.scenario.factor, "value": r.scenario.value,
                   "calibration": r.scenario.calibration, "method": m, "n_cameras": r.n_cameras,
                   "n_frames": r.n_frames}
            row.update({c: met.get(c, math.nan) for c in _COLUMNS if c not in row})
            rows.append(row)
    return rows


def _versus(results, factor: str, base_value: float, xlabel: str, out: Path, name: str):
    """3-D RMS error of the triangulated points against one factor (its scenarios and the base), per method."""
    pts = [(base_value, r) for r in results if r.scenario.factor == "base"]
    pts += [(float(r.scenario.value), r) for r in results if r.scenario.factor == factor]
    if len(pts) < 2:
        return None
    pts.sort(key=lambda p: p[0])
    fig, ax = figure()
    rows = []
    for m in _methods(*(p[1] for p in pts)):
        y = [p[1].metrics[m]["3d_measured_mm_rms"] for p in pts]
        ax.plot([p[0] for p in pts], y, "o-", color=_COLOURS[m], label=_LABELS[m])
        rows += [{"x": p[0], "method": m, "3d_measured_mm_rms": v} for p, v in zip(pts, y)]
    ax.set_xlabel(xlabel)
    ax.set_ylabel("3-D RMS error (mm), triangulated points")
    ax.set_yscale("log")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower center", bbox_to_anchor=(0.5, 1.01), ncol=2, frameon=False)  # above the data
    write_csv(out / f"{name}.csv", ("x", "method", "3d_measured_mm_rms"), rows)
    return png_base64(fig)


def _landmarks_figure(r, out: Path):
    K = len(r.landmarks)
    fig, ax = figure(9.5, 3.8)
    methods = _methods(r)
    width = 0.8 / len(methods)
    rows = []
    for i, m in enumerate(methods):
        v = r.per_landmark_mm[m]
        ax.bar(np.arange(K) + (i - (len(methods) - 1) / 2) * width, v, width, color=_COLOURS[m], label=_LABELS[m])
        rows += [{"landmark": n, "method": m, "rms_mm": float(x)} for n, x in zip(r.landmarks, v)]
    ax.set_xticks(np.arange(K))
    ax.set_xticklabels(r.landmarks, rotation=70, fontsize=7)
    ax.set_ylabel("3-D RMS error (mm)")
    ax.set_yscale("log")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="lower center", bbox_to_anchor=(0.5, 1.01), ncol=2, frameon=False)  # above the data
    write_csv(out / "fig_landmarks.csv", ("landmark", "method", "rms_mm"), rows)
    return png_base64(fig)


def _stick_figure(r, out: Path):
    from kinematics import RIGID_PAIRS

    idx = {n: i for i, n in enumerate(r.landmarks)}
    lines = [(a, b) for _, a, b in RIGID_PAIRS] + list(_TRUNK_LINES)
    pairs = [(idx[a], idx[b]) for a, b in lines if a in idx and b in idx]
    fig, ax = figure(7.5, 4.0)
    rows = []
    for n, t in enumerate(r.plots["stick_frames"]):
        shift = 1.5 * n  # side by side
        for label, pts, style in (("truth", r.plots["stick_truth_m"][n], "-"),
                                  ("ours", r.plots["stick_ours_m"][n], "--")):
            colour = "#999999" if label == "truth" else _COLOURS["ours"]
            for a, b in pairs:
                ax.plot([pts[a, 0] - pts[:, 0].mean() + shift, pts[b, 0] - pts[:, 0].mean() + shift],
                        [pts[a, 2], pts[b, 2]], style, color=colour, lw=2 if label == "truth" else 1.2)
            rows += [{"frame": t, "series": label, "landmark": r.landmarks[k], "x_m": pts[k, 0], "y_m": pts[k, 1],
                      "z_m": pts[k, 2]} for k in range(len(r.landmarks))]
        ax.text(shift, -0.15, f"frame {t}", ha="center", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, centred per frame)")
    ax.set_ylabel("z (m)")
    ax.set_title("grey: truth; dashed: kinodigit (smoothed)", fontsize=9)
    write_csv(out / "fig_stick.csv", ("frame", "series", "landmark", "x_m", "y_m", "z_m"), rows)
    return png_base64(fig)


def _residual_figure(r, out: Path):
    raw = r.plots["raw_ours_m"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ra = residual_analysis(raw.reshape(raw.shape[0], -1), fps=r.plots["fps"])
        mean_res = 1000.0 * np.nanmean(ra.residuals, axis=1)
    fig, ax = figure()
    ax.plot(ra.freqs_hz, mean_res, color=_COLOURS["ours"])
    cut = float(np.nanmedian(ra.cutoff_hz))
    ax.axvline(cut, color="k", ls=":", label=f"median chosen cut-off {cut:.1f} Hz")
    ax.set_xlabel("Butterworth cut-off (Hz)")
    ax.set_ylabel("RMS residual (mm), mean over coordinates")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    write_csv(out / "fig_residual.csv", ("cutoff_hz", "mean_residual_mm"),
               [{"cutoff_hz": float(f), "mean_residual_mm": float(v)} for f, v in zip(ra.freqs_hz, mean_res)])
    return png_base64(fig)


def _reprojection_figure(r, out: Path):
    rms = r.plots["reproj_rms_px"]
    fig, ax = figure()
    ax.plot(np.arange(rms.size), rms, color=_COLOURS["ours"])
    ax.set_xlabel("frame")
    ax.set_ylabel("RMS reprojection error over landmarks (px)")
    ax.grid(True, alpha=0.3)
    write_csv(out / "fig_reprojection.csv", ("frame", "reproj_rms_px"),
               [{"frame": t, "reproj_rms_px": float(v)} for t, v in enumerate(rms)])
    return png_base64(fig)


def operator_section(review, scenario: str) -> str:
    """The report's section on the simulated operator's rounds (:class:`kinodigit.simulated_operator.OperatorRounds`)."""
    rows = round_rows(review)
    last = review.rounds[-1]
    verdict = ("complete" if last.coverage >= review.coverage_target else "incomplete") + " coverage, " + (
        "no gross error" if last.clean else f"{last.gross_visible + last.gross_hidden} gross error(s)")
    return (
        f"<h2>Simulated operator ({html.escape(scenario)})</h2>"
        f"<p>A copy of the scenario's trial, seeded with one click per landmark and camera (round 0), then reviewed "
        f"round after round: a click at the first frame of every run of visible samples with no vouched-for one, "
        f"and a correction (truth plus click noise) at every visible vouched-for sample that is not a click and is "
        f"more than {review.max_error_px:g} px off; the trial is re-run after each round "
        f"(<code>kinodigit.simulated_operator.operator_rounds</code>, docs/bench.md). clicks_pct: all clicks so far "
        f"over the {review.full_manual_clicks} of a fully manual digitization (every visible sample); coverage_pct: "
        f"visible samples vouched for and within {review.max_error_px:g} px; gross: vouched-for samples more than "
        f"{review.max_error_px:g} px off, visible and hidden; wrong_outside: those away from the round's clicks, "
        f"wrong_outside_before: the same samples in the run before. After round {last.round}: "
        f"{html.escape(verdict)} (target {100 * review.coverage_target:g} %).</p>"
        + html_table(ROUND_COLUMNS, [["" if row[c] is None else row[c] for c in ROUND_COLUMNS] for row in rows])
    )


def write_report(results, out_dir, *, command: str, wall_s: float, machine: dict | None = None,
                 operator=None, operator_scenario: str | None = None) -> Path:
    """Write ``report.html``, ``scenarios.csv``, ``calibration.csv``, ``timings.csv`` and ``fig_*.csv``.

    Parameters
    ----------
    results : sequence of ScenarioResult
        The run's scenarios, the base first.
    out_dir : path
    command : str
        The command that made the run (shown in the report).
    wall_s : float, s
        The run's wall time.
    machine : dict, optional
        Default :func:`machine_info`.
    operator : kinodigit.simulated_operator.OperatorRounds, optional
        The simulated operator's rounds: a section of the report and ``operator.csv``.
    operator_scenario : str, optional
        The scenario they ran on (named in the report; default the first).

    Returns
    -------
    pathlib.Path
        The report's path.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    machine = machine or machine_info()
    rows = scenario_rows(results)
    write_csv(out / "scenarios.csv", _COLUMNS, rows)
    cal_rows = [{"scenario": r.scenario.name, "camera": cam, **v} for r in results for cam, v in r.calibration.items()]
    cal_cols = ("scenario", "camera", "centre_error_m", "centre_error_pct", "focal_error_pct",
                "landmark_reprojection_rms_px")
    write_csv(out / "calibration.csv", cal_cols, cal_rows)
    stages = sorted({s for r in results for s in r.timings_s})
    write_csv(out / "timings.csv", ("scenario", *stages),
               [{"scenario": r.scenario.name, **{s: r.timings_s.get(s, math.nan) for s in stages}} for r in results])
    base = results[0]
    figures = [("3-D error against the angle between the cameras",
                _versus(results, "angle_deg", 90.0, "angle between the cameras (deg)", out, "fig_angle")),
               ("3-D error against image noise",
                _versus(results, "noise_sigma", 3.0, "image noise (grey levels of 255)", out, "fig_noise")),
               (f"3-D error per landmark ({base.scenario.name})", _landmarks_figure(base, out)),
               (f"Reconstructed motion over the truth ({base.scenario.name})", _stick_figure(base, out)),
               (f"Residual analysis of the raw 3-D trajectories ({base.scenario.name})", _residual_figure(base, out)),
               (f"Reprojection error per frame ({base.scenario.name})", _reprojection_figure(base, out))]
    main_cols = ("scenario", "method", "clicks", "2d_px_rms", "lost_fraction", "unflagged_gross", "3d_mm_n",
                 "3d_mm_rms", "3d_mm_p95", "3d_mm_max", "3d_measured_mm_n", "3d_measured_mm_rms", "com_frames",
                 "com_mm_rms", "velocity_m_s_rms", "acceleration_m_s2_rms",
                 "com_velocity_m_s_rms", "com_acceleration_m_s2_rms", "segment_sd_mm", "segment_sd_true_mm")
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'><title>kinodigit benchmark</title>",
        f"<link rel='icon' href='data:,'><style>{STYLE}</style></head><body>",
        "<h1>kinodigit benchmark</h1>",
        f"<p>Command: <code>{html.escape(command)}</code>; {len(results)} scenarios in {wall_s / 60:.1f} min. "
        f"Machine: {html.escape(json.dumps(machine))}. Every number below was computed in this run.</p>",
        "<h2>Errors against the ground truth</h2>",
        "<p>Per scenario (one factor changed from the base) and method. 2-D: the samples each method vouches for; "
        "3-D: unsmoothed points, gap-filled ones included (3d_mm, n points) and left out (3d_measured_mm: the "
        "triangulated points only, to compare methods with and without gap filling); velocity and acceleration: smoothed; segment SD: the standard "
        "deviation of rigid segment lengths over the frames, mean over segments (the paper's Table 3 statistic; "
        "the truth's own is the last column). Methods: " + "; ".join(f"<b>{m}</b>: {html.escape(_LABELS[m])}"
                                                                      for m in METHODS) + ". The tracker "
        "baselines (skimage, csrt) ran on " + ("every scenario" if len(_methods(*results)) == len(METHODS) else
                                               "the scenarios that list them") + ".</p>",
        html_table(main_cols, [[row[c] for c in main_cols] for row in rows]),
    ]
    if operator is not None:
        write_csv(out / "operator.csv", ROUND_COLUMNS, round_rows(operator))
        parts.append(operator_section(operator, operator_scenario or base.scenario.name))
    if cal_rows:
        parts += ["<h2>Estimated calibration</h2><p>DLT from the trial's clicked control points (0.5 px click "
                  "noise) against the true cameras; reprojection: the true 3-D landmarks through both.</p>",
                  html_table(cal_cols, [[r[c] for c in cal_cols] for r in cal_rows])]
    parts += ["<h2>Wall time per stage (s)</h2>",
              html_table(("scenario", *stages), [[r.scenario.name, *[r.timings_s.get(s, math.nan) for s in stages]]
                                            for r in results])]
    t3 = base.plots.get("table3", {})
    parts += [
        "<h2>The paper's tables, recomputed</h2>",
        "<p>Table 1: relative length distortion between the two field margins of a plane turned by beta from the "
        "perpendicular to the optical axis, half field a = 2.5 deg (<code>calib.margin_length_distortion</code>). "
        "Table 2: scale error of a pattern tilted by beta (<code>calib.tilt_scale_error</code>, 1 - cos beta). "
        "A misprint is more than one unit of the printed last digit away.</p>",
        html_table(("beta (deg)", "printed d (%)", "computed d (%)", "rounds to the print", "misprint"),
               [[r["beta_deg"], r["printed_pct"], r["computed_pct"], r["rounds_to_print"], r["misprint"]]
                for r in table1_rows()]),
        html_table(("tilt (deg)", "printed eps (%)", "computed eps (%)", "rounds to the print", "misprint"),
               [[r["tilt_deg"], r["printed_pct"], r["computed_pct"], r["rounds_to_print"], r["misprint"]]
                for r in table2_rows()]),
        "<p>Table 3: the left forearm's length over the frames (mm). The paper's digitized film (14 frames, 8 of "
        "them printed) beside this run's base scenario (every frame with both points; the synthetic forearm is "
        f"rigid, {fmt_cell(t3.get('truth', (math.nan,) * 2)[0])} mm). The printed sigma cannot be the spread of the "
        "printed values: the 8 shown alone spread 2 to 4 times more, and the paper's own maximal deviations are "
        "7 to 9 printed sigmas.</p>",
        html_table(("column", "paper: mean", "paper: sigma", "paper: SD of the 8 printed values",
                "paper: max deviation (mm)", "max deviation / sigma", "ours: mean", "ours: SD"),
               [[r["column"], r["printed_mean_mm"], r["printed_sigma_mm"], r["shown_sd_mm"], r["max_dev_mm"],
                 r["max_dev_over_sigma"], r["ours_mean_mm"], r["ours_sd_mm"]] for r in table3_rows(t3)]),
    ]
    parts.append("<h2>Figures</h2><p>The data of each figure is in the <code>fig_*.csv</code> beside this file.</p>")
    for title, png in figures:
        if png is not None:
            parts.append(f"<h3>{html.escape(title)}</h3><img alt='{html.escape(title)}' "
                         f"src='data:image/png;base64,{png}'>")
    parts.append("</body></html>")
    path = out / "report.html"
    atomic_write_bytes(path, "\n".join(parts).encode("utf-8"))
    return path
