"""Rig calibration benchmark (issue 22): synthetic board and wand rigs against truth, and real lens photos.

Run ``python benchmarks/bench_rig_calibration.py`` (``--report-only``: the
markdown again from the recorded JSON); writes
``benchmarks/results/rig_calibration.md`` and ``.json``.

a. **Synthetic rigs** (truth by construction): 2, 3 and 4 cameras 3-4 m from
   a 1 m volume (640x480 px, f = 620 px, barrel distortion); a 9x6
   checkerboard (0.08 m squares) in 24 poses inside every image, and a 10x8
   ChArUco board (0.1 m) in 30 poses partly out of view in every camera
   (f = 1200 px); corners are the true projections plus 0.05 px per axis
   (what ``calib.detect_board`` leaves on rendered boards); a 0.5 m wand in
   300 frames, its ends' projections plus 0.1 px. ``calib.calibrate_board_rig``
   (lenses free, ``distortion="k1k2"``; ChArUco with the principal point held)
   and ``calib.calibrate_wand`` (lenses given). Errors of each camera's pose
   relative to camera 0 (centre error over the baseline, rotation angle) and
   of the scale (board: mean triangulated neighbour spacing; wand: camera
   distances).
b. **The Pose2Sim demo's lens photos** (``../shared/realdata/pose2sim-demo/
   calibration/intrinsics/``, 4 cameras x 7 photos, 1088x1920 px, a 4x7
   inner-corner checkerboard of 60 mm squares; skipped when the folder is
   absent; the photos are read in place, never copied): boards found by
   ``calib.detect_board`` and by OpenCV's classic detector alone, and each
   camera's lens (``calib.calibrate_lens``, model chosen by the data) against
   the Qualisys calibration published with the demo (``Calib_qualisys.toml``).
"""

from __future__ import annotations

import json
import sys
import time
import tomllib
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(HERE))

from calib import (  # noqa: E402
    board_spacing_check,
    calibrate_board_rig,
    calibrate_lens,
    calibrate_wand,
    detect_board,
    look_at_camera,
    parse_board_spec,
    project,
)
from tracking_report import machine_info  # noqa: E402
from vision.synth import rig_board_poses, wand_motion  # noqa: E402

REALDATA = REPO.parent / "shared" / "realdata" / "pose2sim-demo" / "calibration"
#: The Pose2Sim demo's lens board (its Config.toml: intrinsics_corners_nb = [4, 7], 60 mm squares).
P2S_BOARD = "checkerboard:4x7:0.06"
RESULTS = HERE / "results"


def _rig(n, focal_px=620.0):
    spec = [("A", (1.3, -3.2, 1.5), -0.12), ("B", (-1.4, -3.0, 1.2), -0.08), ("C", (0.2, -3.6, 2.4), -0.15),
            ("D", (2.4, -2.2, 0.8), -0.05)][:n]
    return [look_at_camera(name, position_m=p, target_m=(0, 0, 1.0), image_size=(640, 480), focal_px=focal_px,
                           dist=(k1, 0.02, 0, 0, 0)) for name, p, k1 in spec]


def _views(cams, board, poses, sigma, rng):
    obj = board.object_points_m
    out = np.full((len(cams), len(poses), board.n_corners, 2), np.nan)
    for f, (r, t) in enumerate(poses):
        X = obj @ Rotation.from_rotvec(r).as_matrix().T + np.asarray(t)
        for c, cam in enumerate(cams):
            px = project(X, cam) + rng.normal(0, sigma, (len(obj), 2))
            inside = np.all(px >= 3, axis=1) & np.all(px <= np.subtract(cam.image_size, 4), axis=1)
            out[c, f, inside] = px[inside]
    return out


def _relative(est, truth):
    def rel(cams):
        R0, c0 = cams[0].R, cams[0].center_m
        return [(c.R @ R0.T, R0 @ (c.center_m - c0)) for c in cams[1:]]
    pairs = list(zip(rel(est), rel(truth)))
    centre = [100 * np.linalg.norm(ce - ct) / np.linalg.norm(ct) for (_, ce), (_, ct) in pairs]
    rot = [float(np.degrees(Rotation.from_matrix(Re @ Rt.T).magnitude())) for (Re, _), (Rt, _) in pairs]
    return max(centre), max(rot)


def synthetic_rigs() -> list[dict]:
    rows = []
    board = parse_board_spec("checkerboard:9x6:0.08")
    charuco = parse_board_spec("charuco:10x8:0.1:0.075:DICT_4X4_50")
    size = tuple(np.ptp(board.object_points_m[:, :2], axis=0))
    for n in (2, 3, 4):
        rng = np.random.default_rng(n)
        cams = _rig(n)
        poses = rig_board_poses(cams, 24, board_size_m=size, centre_m=(0, 0, 1.0), spread_m=0.5, seed=5)
        px = _views(cams, board, poses, 0.05, rng)
        t0 = time.perf_counter()
        rig = calibrate_board_rig(px, board.object_points_m, image_sizes=[c.image_size for c in cams],
                                  distortion="k1k2")
        dt = time.perf_counter() - t0
        chk = board_spacing_check(px, rig.cameras, neighbour_pairs=board.neighbour_pairs, square_m=board.square_m)
        c, r = _relative(rig.cameras, cams)
        rows.append({"case": f"checkerboard, {n} cameras", "centre_error_percent": c, "rotation_error_deg": r,
                     "scale_error_percent": abs(chk.scale_error_percent), "rms_px": float(np.max(rig.rms_px)),
                     "time_s": dt})
        cams_l = _rig(n, focal_px=1200.0)
        poses = rig_board_poses(cams_l, 30, board_size_m=(1.0, 0.8), centre_m=(0, 0, 1.0), spread_m=0.6, seed=3,
                                coverage="partial", points_m=charuco.object_points_m, seen_fraction=(0.4, 0.95),
                                max_spin_deg=180, max_tilt_deg=30)
        px = _views(cams_l, charuco, poses, 0.05, rng)
        t0 = time.perf_counter()
        rig = calibrate_board_rig(px, charuco.object_points_m, image_sizes=[c.image_size for c in cams_l],
                                  distortion="k1k2", fix_principal_point=True)
        dt = time.perf_counter() - t0
        chk = board_spacing_check(px, rig.cameras, neighbour_pairs=charuco.neighbour_pairs, square_m=charuco.square_m)
        c, r = _relative(rig.cameras, cams_l)
        rows.append({"case": f"ChArUco partly out of view, {n} cameras", "centre_error_percent": c,
                     "rotation_error_deg": r, "scale_error_percent": abs(chk.scale_error_percent),
                     "rms_px": float(np.max(rig.rms_px)), "time_s": dt})
        ends = wand_motion(300, centre_m=(0, 0, 1.0), extent_m=(1.0, 1.0, 0.6), length_m=0.5, seed=1)
        obs = np.full((n, 300, 2, 2), np.nan)
        for k, cam in enumerate(cams):
            p = project(ends.reshape(-1, 3), cam).reshape(300, 2, 2) + rng.normal(0, 0.1, (300, 2, 2))
            inside = np.all((p >= 0) & (p <= np.subtract(cam.image_size, 1)), axis=-1)
            obs[k][inside] = p[inside]
        t0 = time.perf_counter()
        rig = calibrate_wand(obs, cams, wand_m=0.5)
        dt = time.perf_counter() - t0
        c, r = _relative(rig.cameras, cams)
        d = [np.linalg.norm(x[-1].center_m - x[0].center_m) for x in (rig.cameras, cams)]
        rows.append({"case": f"wand, {n} cameras", "centre_error_percent": c, "rotation_error_deg": r,
                     "scale_error_percent": float(100 * abs(d[0] / d[1] - 1)), "rms_px": float(np.max(rig.rms_px)),
                     "length_spread_percent": rig.length_spread_percent, "time_s": dt})
    return rows


def pose2sim_lenses() -> dict | None:
    folder = REALDATA / "intrinsics"
    if not folder.is_dir():
        return None
    board = parse_board_spec(P2S_BOARD)
    published = tomllib.loads((REALDATA / "Calib_qualisys.toml").read_text())
    rows = []
    for cam_dir in sorted(p for p in folder.iterdir() if p.is_dir()):
        files = sorted(cam_dir.glob("*.jpg"))
        views, classic, detectors, size = [], 0, [], None
        t0 = time.perf_counter()
        for f in files:
            grey = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
            size = (grey.shape[1], grey.shape[0])
            v = detect_board(grey, board)
            views.append(None if v is None else v.corners_px)
            detectors.append(None if v is None else v.detector)
            ok, _ = cv2.findChessboardCorners(grey, board.inner_corners,
                                              flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
            classic += bool(ok)
        dt = time.perf_counter() - t0
        key = "cam_" + cam_dir.name.split("_")[1][-2:]
        ref = published.get(key)
        row = {"camera": cam_dir.name, "images": len(files), "found": sum(v is not None for v in views),
               "found_classic_opencv": classic,
               "detectors": {d: detectors.count(d) for d in set(detectors) if d},
               "detection_time_s": dt}
        try:
            fit = calibrate_lens(views, board.object_points_m, image_size=size, model="auto")
            row |= {"rms_px": fit.rms_px, "views_used": int(fit.used.sum()), "model": fit.model,
                    "fx_px": fit.camera.fx_px, "fy_px": fit.camera.fy_px}
            if ref is not None:
                fq = ref["matrix"][0][0], ref["matrix"][1][1]
                row |= {"qualisys_fx_px": fq[0], "qualisys_fy_px": fq[1],
                        "focal_error_percent": float(100 * (fit.camera.fx_px / fq[0] - 1))}
        except Exception as exc:  # noqa: BLE001 - a benchmark records a failure and goes on
            row["lens_error"] = str(exc)
        rows.append(row)
    return {"board": P2S_BOARD, "cameras": rows}


def _table(rows, keys, fmt):
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        out.append("| " + " | ".join(fmt.get(k, "{}").format(r[k]) if k in r else "" for k in keys) + " |")
    return out


def main() -> int:
    if "--report-only" in sys.argv[1:]:  # the markdown again from the recorded JSON
        report = json.loads((RESULTS / "rig_calibration.json").read_text())
    else:
        t0 = time.perf_counter()
        report = {"machine": machine_info(), "synthetic": synthetic_rigs(), "pose2sim": pose2sim_lenses()}
        report["run_time_s"] = time.perf_counter() - t0
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / "rig_calibration.json").write_text(json.dumps(report, indent=1, default=float) + "\n")
    m = report["machine"]
    lines = ["# Rig calibration (issue 22)", "",
             f"Produced by `python benchmarks/bench_rig_calibration.py` on {m['date_utc']} (git {m['git_commit']}), "
             f"{m['cpu_model']} ({m['cpus_usable']} usable CPUs, shared), Python {m['python']}, OpenCV {m['opencv']}; "
             f"{report['run_time_s']:.0f} s. Definitions in the script's docstring.", "",
             "## a. Synthetic rigs against truth", "",
             "Acceptance: camera centres within 0.1 % of their distance, rotations within 0.05 deg, scale within "
             "0.1 %. Worst camera of each rig (relative to camera 0).", ""]
    f3 = {"centre_error_percent": "{:.4f}", "rotation_error_deg": "{:.4f}", "scale_error_percent": "{:.4f}",
          "rms_px": "{:.3f}", "time_s": "{:.1f}", "length_spread_percent": "{:.3f}"}
    lines += _table(report["synthetic"], ["case", "centre_error_percent", "rotation_error_deg",
                                          "scale_error_percent", "rms_px", "length_spread_percent", "time_s"], f3)
    lines += ["", "## b. Pose2Sim demo lens photos", ""]
    if report["pose2sim"] is None:
        lines.append(f"Skipped: {REALDATA / 'intrinsics'} is absent.")
    else:
        rows = report["pose2sim"]["cameras"]
        found = sum(r["found"] for r in rows)
        classic = sum(r["found_classic_opencv"] for r in rows)
        total = sum(r["images"] for r in rows)
        lines += [f"Board `{report['pose2sim']['board']}`. Found by `calib.detect_board` in {found} of {total} "
                  f"images (OpenCV's classic detector alone: {classic}; the issue's acceptance: 26 of 28). Lens: "
                  "`calib.calibrate_lens(model=\"auto\")` on the views found; focal error against the Qualisys "
                  "calibration (acceptance: within 1 %).", ""]
        lines += _table(rows, ["camera", "images", "found", "found_classic_opencv", "detectors", "views_used",
                               "model", "rms_px", "fx_px", "qualisys_fx_px", "focal_error_percent", "lens_error"],
                        {"rms_px": "{:.3f}", "fx_px": "{:.1f}", "qualisys_fx_px": "{:.1f}",
                         "focal_error_percent": "{:+.2f}"})
    (RESULTS / "rig_calibration.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
