"""``kinodigit report TRIAL``: a report of a run on a real trial (no truth), from the files in ``TRIAL/out/``.

What a person checks before trusting a trial: the reprojection errors and
ray gaps of the 3-D points, what the tracker flagged and lost per camera and
landmark, the rigid segments' lengths, the trajectories, and the centre of
mass with its propagated uncertainty. Everything is read from
``out/tracks2d.csv``, ``out/points3d.csv``, ``out/kinematics.csv`` and
``out/summary.json`` (as ``kinodigit run`` writes them) and written to
``out/report.html`` (self-contained) with each figure's data as
``out/report_*.csv``.
"""

from __future__ import annotations

import csv
import html
import json
import math
import warnings
from pathlib import Path

import numpy as np

from calib import Status, atomic_write_bytes, vouched

from .htmlreport import STYLE, figure, html_table, png_base64, write_csv
from .tracks_io import read_tracks2d
from .trial import TrialError, read_trial

__all__ = ["write_trial_report", "read_run_outputs"]


def _read_table(path: Path, columns) -> dict:
    """Columns of a CSV file as arrays of strings; a clear error if the file or a column is missing."""
    if not path.is_file():
        raise TrialError(f"{path}: not found (run `kinodigit run` on the trial first)")
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    missing = [c for c in columns if not rows or c not in rows[0]]
    if missing:
        raise TrialError(f"{path}: expected the columns {', '.join(missing)} of docs/trial-format.md")
    return {c: np.array([r[c] for r in rows], dtype=object) for c in columns}


def _num(a) -> np.ndarray:
    return np.array([float(v) if str(v).strip() else np.nan for v in a], dtype=float)


def read_run_outputs(folder) -> dict:
    """The arrays of a run's outputs.

    Returns
    -------
    dict
        ``spec``; ``status2d (C, T, K)``; per 3-D point ``reproj_px``,
        ``ray_gap_m``, ``sigma_m``, ``z_m`` (smoothed height) ``(T, K)``;
        ``time_s (T,)``; CoM ``com_m (T, 3)``, ``com_sigma_m``,
        ``com_speed_m_s``, ``com_sigma_speed_m_s`` ``(T,)``; ``summary``
        (``summary.json``).
    """
    folder = Path(folder)
    spec = read_trial(folder)
    out = folder / "out"
    p3 = _read_table(out / "points3d.csv", ("frame", "time_s", "landmark", "reproj_px", "ray_gap_m", "sigma_m",
                                             "zs_m"))
    frames = _num(p3["frame"]).astype(int)
    T, K = int(frames.max()) + 1, len(spec.landmarks)
    index = {n: i for i, n in enumerate(spec.landmarks)}
    try:
        ks = np.array([index[n] for n in p3["landmark"]])
    except KeyError as exc:
        raise TrialError(f"{out / 'points3d.csv'}: landmark {exc.args[0]!r} is not in trial.toml") from None
    arrays = {}
    for col in ("reproj_px", "ray_gap_m", "sigma_m", "zs_m"):
        a = np.full((T, K), np.nan)
        a[frames, ks] = _num(p3[col])
        arrays[col] = a
    time_s = np.full(T, np.nan)
    time_s[frames] = _num(p3["time_s"])
    kin = _read_table(out / "kinematics.csv", ("frame", "com_x_m", "com_y_m", "com_z_m", "com_sigma_m",
                                               "com_speed_m_s", "com_sigma_speed_m_s"))
    kf = _num(kin["frame"]).astype(int)
    com = np.full((T, 3), np.nan)
    com[kf] = np.stack([_num(kin[c]) for c in ("com_x_m", "com_y_m", "com_z_m")], axis=1)
    extra = {}
    for col in ("com_sigma_m", "com_speed_m_s", "com_sigma_speed_m_s"):
        extra[col] = np.full(T, np.nan)
        extra[col][kf] = _num(kin[col])
    _, _, _, status2d = read_tracks2d(out / "tracks2d.csv", spec, T)
    summary_path = out / "summary.json"
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8")) if summary_path.is_file() else {}
    except ValueError as exc:
        raise TrialError(f"{summary_path}: not valid JSON ({exc})") from None
    return {"spec": spec, "status2d": status2d, "reproj_px": arrays["reproj_px"], "ray_gap_m": arrays["ray_gap_m"],
            "sigma_m": arrays["sigma_m"], "z_m": arrays["zs_m"], "time_s": time_s, "com_m": com, **extra,
            "summary": summary}


def _nanstat(fn, a, axis=None):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slices: NaN
        return fn(a, axis=axis)


def write_trial_report(folder) -> Path:
    """Write ``TRIAL/out/report.html`` and ``report_*.csv`` from a run's outputs; returns the report's path."""
    folder = Path(folder)
    r = read_run_outputs(folder)
    spec, out = r["spec"], folder / "out"
    C, T, K = r["status2d"].shape
    st = r["status2d"]
    cams = spec.camera_names

    # per camera and landmark: what the tracker vouched for, flagged, lost
    conf = vouched(st)
    rows2d = []
    for c in range(C):
        for k in range(K):
            had = st[c, :, k] != Status.MISSING
            if had.any():
                rows2d.append({"camera": cams[c], "landmark": spec.landmarks[k], "frames": int(had.sum()),
                               "vouched_for": float(conf[c, :, k].sum() / had.sum()),
                               "flagged": float((st[c, :, k] == Status.PREDICTED).sum() / had.sum()),
                               "lost": float((st[c, :, k] == Status.LOST).sum() / had.sum())})
    write_csv(out / "report_tracks.csv", ("camera", "landmark", "frames", "vouched_for", "flagged", "lost"), rows2d)
    # per landmark: 3-D quality
    rows3d = []
    for k in range(K):
        rp, gap, sg = r["reproj_px"][:, k], r["ray_gap_m"][:, k], r["sigma_m"][:, k]
        rows3d.append({"landmark": spec.landmarks[k], "points": int(np.isfinite(sg).sum()),
                       "reproj_median_px": float(_nanstat(np.nanmedian, rp)), "reproj_max_px": float(_nanstat(np.nanmax, rp)),
                       "ray_gap_median_mm": 1000 * float(_nanstat(np.nanmedian, gap)),
                       "ray_gap_max_mm": 1000 * float(_nanstat(np.nanmax, gap)),
                       "sigma_median_mm": 1000 * float(_nanstat(np.nanmedian, sg))})
    cols3d = ("landmark", "points", "reproj_median_px", "reproj_max_px", "ray_gap_median_mm", "ray_gap_max_mm",
              "sigma_median_mm")
    write_csv(out / "report_points.csv", cols3d, rows3d)
    seg = r["summary"].get("segment_lengths") or {}
    rows_seg = [{"segment": n, "median_mm": 1000 * (v.get("median_m") or math.nan),
                 "robust_sd_mm": 1000 * (v.get("robust_sd_m") or math.nan),
                 "flagged_frames": len(v.get("flagged_frames", []))} for n, v in seg.items()]
    write_csv(out / "report_segments.csv", ("segment", "median_mm", "robust_sd_mm", "flagged_frames"), rows_seg)

    frames = np.arange(T)
    figs = []
    fig, ax = figure()
    rms = np.sqrt(_nanstat(np.nanmean, r["reproj_px"] ** 2, axis=1))
    gap_med = 1000 * _nanstat(np.nanmedian, r["ray_gap_m"], axis=1)
    gap_max = 1000 * _nanstat(np.nanmax, r["ray_gap_m"], axis=1)
    ax.plot(frames, rms, label="RMS reprojection error (px)")
    ax2 = ax.twinx()
    ax2.plot(frames, gap_med, color="#2ca02c", label="median ray gap (mm)")
    ax2.plot(frames, gap_max, color="#2ca02c", ls=":", label="largest ray gap (mm)")
    ax.set_xlabel("frame")
    ax.set_ylabel("reprojection RMS over landmarks (px)")
    ax2.set_ylabel("ray gap (mm)")
    ax.legend(loc="upper left", fontsize=7)
    ax2.legend(loc="upper right", fontsize=7)
    figs.append(("Reprojection error and ray gap per frame", png_base64(fig)))
    write_csv(out / "report_quality.csv", ("frame", "reproj_rms_px", "ray_gap_median_mm", "ray_gap_max_mm"),
              [{"frame": int(t), "reproj_rms_px": float(rms[t]), "ray_gap_median_mm": float(gap_med[t]),
                "ray_gap_max_mm": float(gap_max[t])} for t in frames])

    fig, ax = figure()
    rows_fl = []
    for c in range(C):
        fl = (st[c] == Status.PREDICTED).sum(axis=1)
        lo = (st[c] == Status.LOST).sum(axis=1)
        ax.plot(frames, fl, label=f"{cams[c]}: flagged")
        ax.plot(frames, lo, ls="--", label=f"{cams[c]}: lost")
        rows_fl += [{"camera": cams[c], "frame": int(t), "flagged": int(fl[t]), "lost": int(lo[t])} for t in frames]
    ax.set_xlabel("frame")
    ax.set_ylabel("landmarks")
    ax.legend(fontsize=7)
    figs.append(("Flagged and lost landmarks per frame and camera", png_base64(fig)))
    write_csv(out / "report_flags.csv", ("camera", "frame", "flagged", "lost"), rows_fl)

    t = r["time_s"]
    com, sig = r["com_m"], r["com_sigma_m"]
    have_com = bool(np.isfinite(com).all(axis=1).any())
    v, sv = r["com_speed_m_s"], r["com_sigma_speed_m_s"]
    if have_com:
        fig, ax = figure()
        ax.plot(t, com[:, 2], label="CoM height")
        ax.fill_between(t, com[:, 2] - sig, com[:, 2] + sig, alpha=0.3, label="+- sigma (3-D, sqrt trace)")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("z (m)")
        ax.legend(fontsize=7)
        figs.append(("Centre of mass height with its uncertainty", png_base64(fig)))
        fig, ax = figure()
        ax.plot(t, v, label="CoM speed")
        ax.fill_between(t, v - sv, v + sv, alpha=0.3, label="+- sigma")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("speed (m/s)")
        ax.legend(fontsize=7)
        figs.append(("Centre of mass speed with its uncertainty", png_base64(fig)))
        fig, ax = figure(6.4, 4.0)
        ax.plot(com[:, 0], com[:, 1])
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        figs.append(("Centre of mass path, seen from above", png_base64(fig)))
    write_csv(out / "report_com.csv", ("time_s", "com_x_m", "com_y_m", "com_z_m", "com_sigma_m", "com_speed_m_s",
                                       "com_sigma_speed_m_s"),
              [{"time_s": float(t[i]), "com_x_m": float(com[i, 0]), "com_y_m": float(com[i, 1]),
                "com_z_m": float(com[i, 2]), "com_sigma_m": float(sig[i]), "com_speed_m_s": float(v[i]),
                "com_sigma_speed_m_s": float(sv[i])} for i in range(T)])
    fig, ax = figure(8.0, 4.0)
    for k in range(K):
        ax.plot(t, r["z_m"][:, k], lw=1, label=spec.landmarks[k])
    ax.set_xlabel("time (s)")
    ax.set_ylabel("smoothed height z (m)")
    ax.legend(fontsize=6, ncol=4)
    figs.append(("Landmark heights (smoothed)", png_base64(fig)))

    counts = r["summary"].get("status_counts_2d", {})
    parts = [
        f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>kinodigit report: "
        f"{html.escape(spec.name)}</title><link rel='icon' href='data:,'><style>{STYLE}</style></head><body>",
        f"<h1>{html.escape(spec.name)}</h1>",
        f"<p>{C} cameras ({html.escape(', '.join(cams))}), {T} frames at {spec.fps:g} frames/s, {K} landmarks. "
        f"2-D samples by status: {html.escape(json.dumps(counts))}. Every number below is read from "
        "<code>out/</code> or computed from it.</p>",
        "<h2>Tracking per camera and landmark</h2>",
        html_table(("camera", "landmark", "frames", "vouched for", "flagged", "lost"),
                   [[x["camera"], x["landmark"], x["frames"], x["vouched_for"], x["flagged"], x["lost"]]
                    for x in rows2d]),
        "<h2>3-D points per landmark</h2>", html_table(cols3d, [[x[c] for c in cols3d] for x in rows3d]),
    ]
    if rows_seg:
        parts += ["<h2>Rigid segment lengths</h2>",
                  html_table(("segment", "median (mm)", "robust SD (mm)", "frames flagged"),
                             [[x["segment"], x["median_mm"], x["robust_sd_mm"], x["flagged_frames"]] for x in rows_seg])]
    parts.append("<h2>Figures</h2><p>Their data: <code>out/report_*.csv</code>.</p>")
    if not have_com:
        parts.append("<p>No centre of mass: in every frame some landmark the segment table needs is missing "
                     "(see the tables above), so its figures are left out.</p>")
    for title, png in figs:
        parts.append(f"<h3>{html.escape(title)}</h3><img alt='{html.escape(title)}' src='data:image/png;base64,{png}'>")
    parts.append("</body></html>")
    path = out / "report.html"
    atomic_write_bytes(path, "\n".join(parts).encode("utf-8"))
    return path
