"""Calibration benchmark: the acceptance figures of issue 4, each against a Monte Carlo.

Run ``python benchmarks/bench_calibration.py [--quick]``; writes
``benchmarks/results/calibration.md``. Scene: the synthetic trial's cameras
(``vision.synth.build_cameras``) at 20 m, three cameras 120 deg apart,
1024x768 px, f = 5120 px, k1 = -2 (barrel, ~20 px at the corners); clicks are
the true projections plus Gaussian noise of 0.5 px per axis, drawn as
``vision.synth.simulated_calibration_clicks`` draws those of ``kinodigit synth``
(seed 0 is the trial's own realisation; the Monte Carlo runs seeds 0..N-1).
"""

from __future__ import annotations

import argparse
import math
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from calib import (
    Camera,
    bundle_adjust,
    calibrate_dlt,
    calibrate_lens_from_images,
    calibrate_pnp,
    circle_pose,
    circle_rig,
    find_rim_edges,
    project,
    read_anipose_calibration,
    read_dlt_coefficients,
    read_opencv_yaml,
    write_anipose_calibration,
    write_dlt_coefficients,
    write_opencv_yaml,
)
from kinodigit import reconstruct
from kinodigit.settings import RunSettings
from vision.synth import (
    LANDMARKS,
    SynthSettings,
    body_positions,
    build_cameras,
    checkerboard_poses,
    circle_rim_points_m,
    control_points_m,
    frame_times_s,
    render_background,
    render_calibration_image,
    render_checkerboards,
    simulated_calibration_clicks,
)

SIGMA = 0.5
N_POINTS = 16


def _stats(values):
    v = np.abs(np.asarray(values, float))
    return f"{np.sqrt(np.mean(v**2)):.3f} / {np.percentile(v, 95):.3f} / {v.max():.3f}"


def _scene(distance_m=20.0, k1=-2.0):
    s = SynthSettings(distance_m=distance_m, n_cameras=3, angle_deg=120.0, k1=k1)
    return s, build_cameras(s)


def _clicks(cameras, settings, seed):
    X = control_points_m()
    true_px = np.stack([project(X, c) for c in cameras])
    control, rim = simulated_calibration_clicks(cameras, settings.replace(seed=seed), true_px)
    return X, control, rim


def bench_points(n_mc: int):
    rows = []
    for k1, model, with_rim in ((-2.0, "k1", False), (-2.0, "k1", True), (0.0, "none", False)):
        s, cams = _scene(k1=k1)
        per = {c.name: {"centre": [], "focal": [], "rms": [], "pnp": []} for c in cams}
        first = {}
        for seed in range(n_mc):
            X, control, rims = _clicks(cams, s, seed)
            for cam in cams:
                names, xy = control[cam.name]
                idx = [int(n[1:]) for n in names][:N_POINTS]
                rim = {"rim_px": rims[cam.name], "circle_radius_m": 2.135 / 2} if with_rim else {}
                fit = calibrate_dlt(X[idx], xy[:N_POINTS], name=cam.name, image_size=cam.image_size,
                                    distortion=model, fix_principal_point=True, **rim)
                d = float(np.linalg.norm(cam.center_m))
                e = per[cam.name]
                e["centre"].append(100 * np.linalg.norm(fit.camera.center_m - cam.center_m) / d)
                e["focal"].append(100 * (fit.camera.fx_px / cam.fx_px - 1))
                e["rms"].append(fit.rms_px / math.sqrt(2) / SIGMA)  # per-axis RMS over the per-axis sigma
                pnp = calibrate_pnp(X[idx], xy[:N_POINTS], cam.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 1)))
                e["pnp"].append(100 * np.linalg.norm(pnp.camera.center_m - cam.center_m) / d)
                if seed == 0:
                    first[cam.name] = (e["centre"][0], e["focal"][0], e["rms"][0], e["pnp"][0])
        for cam in cams:
            e = per[cam.name]
            f = first[cam.name]
            label = model + (" + 20 rim clicks" if with_rim else "")
            rows.append(f"| {cam.name} | {label} | {f[0]:.3f} | {_stats(e['centre'])} | {f[1]:+.3f} | "
                        f"{_stats(e['focal'])} | {f[2]:.3f} | {np.sqrt(np.mean(np.square(e['rms']))):.3f} | "
                        f"{f[3]:.3f} | {_stats(e['pnp'])} |")
    head = ("| camera | distortion fitted | centre err % (trial) | centre err % MC rms / p95 / max | "
            "focal err % (trial) | focal err % MC rms / p95 / max | RMS/sigma (trial) | RMS/sigma MC | "
            "PnP centre err % (trial) | PnP MC rms / p95 / max |\n|---|---|---|---|---|---|---|---|---|---|")
    return head + "\n" + "\n".join(rows)


def bench_circle(n_mc: int):
    rows = []
    for distance_m in (20.0, 50.0):
        s, cams = _scene(distance_m=distance_m)
        for n_rim in (16, 20):
            scale, tilt, wrong = [], [], 0
            for seed in range(n_mc):
                rng = np.random.default_rng([seed, 7])
                for cam in cams:
                    rim = project(circle_rim_points_m(n_rim, phase_rad=rng.uniform(0, 2 * np.pi)), cam)
                    rim = rim + rng.normal(0, SIGMA, rim.shape)
                    pose = circle_pose(rim, cam.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0)))
                    scale.append(100 * (pose.distance_m / np.linalg.norm(cam.t) - 1))
                    t = math.degrees(math.acos(min(1.0, float(pose.normal_cam @ cam.R[:, 2]))))
                    tilt.append(t)
                    wrong += t > 5
            rows.append(f"| {distance_m:g} | {n_rim} | {_stats(scale)} | {_stats(tilt)} | {wrong} of {len(tilt)} |")
    head = ("| distance m | rim clicks | scale err % rms / p95 / max | tilt deg rms / p95 / max | wrong branch |\n"
            "|---|---|---|---|---|")
    return head + "\n" + "\n".join(rows)


def _crlb_points(cam, X):
    """Cramer-Rao bound of the refinement (pose, f, k1; principal point fixed) from clicks of X at SIGMA."""
    from scipy.spatial.transform import Rotation

    p0 = np.r_[cam.rvec, cam.tvec_m, cam.fx_px, cam.dist12[0]]

    def build(p):
        d = list(cam.dist) if cam.dist else [0.0] * 5
        d[0] = p[7]
        return cam.replace(rvec=tuple(p[:3]), tvec_m=tuple(p[3:6]), fx_px=p[6], fy_px=p[6], dist=tuple(d))

    def centre(p):
        return -Rotation.from_rotvec(p[:3]).as_matrix().T @ p[3:6]

    h = np.r_[1e-6 * np.ones(6), 1e-3, 1e-5]
    J = np.stack([(project(X, build(p0 + e)) - project(X, build(p0 - e))).ravel() / (2 * e[k])
                  for k, e in enumerate(np.diag(h))], axis=1)
    G = np.stack([(centre(p0 + e) - centre(p0 - e)) / (2 * e[k]) for k, e in enumerate(np.diag(h))], axis=1)
    cov = SIGMA**2 * np.linalg.inv(J.T @ J)
    d = float(np.linalg.norm(cam.center_m))
    return 100 * math.sqrt(np.trace(G @ cov @ G.T)) / d, 100 * math.sqrt(cov[6, 6]) / cam.fx_px


def bench_dlt_rim(n_mc: int):
    """DLT + refinement with rim points: clicks, the rim found in the image, and unbiased points (what-if)."""
    s, cams = _scene()
    backgrounds = [render_background(cam, s) for cam in cams]
    kinds = ("none", "clicks", "image", "ideal")
    acc = {(c.name, k): [] for c in cams for k in kinds}
    crlb = {}
    for seed in range(n_mc):
        X, control, rims = _clicks(cams, s, seed)
        rng = np.random.default_rng([seed, 19])
        for c, cam in enumerate(cams):
            names, xy = control[cam.name]
            idx = [int(n[1:]) for n in names][:N_POINTS]
            crlb.setdefault(cam.name, _crlb_points(cam, X[idx]))
            kw = dict(name=cam.name, image_size=cam.image_size, distortion="k1", fix_principal_point=True)
            fit = calibrate_dlt(X[idx], xy[:N_POINTS], **kw)
            img, _ = render_calibration_image(cam, s.replace(seed=seed), background=backgrounds[c], camera_index=c)
            edges = find_rim_edges(img, rims[cam.name], fit.camera)
            ideal = project(circle_rim_points_m(edges.n_points), cam)
            rim = {"clicks": rims[cam.name], "image": edges.points_px,
                   "ideal": ideal + rng.normal(0, 0.1, ideal.shape)}
            for k in kinds:
                f = fit if k == "none" else calibrate_dlt(X[idx], xy[:N_POINTS], rim_px=rim[k],
                                                         circle_radius_m=2.135 / 2, **kw)
                acc[(cam.name, k)].append((100 * np.linalg.norm(f.camera.center_m - cam.center_m)
                                           / np.linalg.norm(cam.center_m), 100 * (f.camera.fx_px / cam.fx_px - 1)))
    labels = {"none": "control points only", "clicks": "+ 20 rim clicks (`--use-circle`)",
              "image": "+ rim found in the image (~180 points)",
              "ideal": "+ ~180 unbiased rim points at 0.1 px (what-if, not an estimator)"}
    rows = []
    for cam in cams:
        for k in kinds:
            v = np.array(acc[(cam.name, k)])
            rows.append(f"| {cam.name} | {labels[k]} | {_stats(v[:, 0])} | {_stats(v[:, 1])} |")
        rows.append(f"| {cam.name} | Cramer-Rao bound, control points only | {crlb[cam.name][0]:.3f} | "
                    f"{crlb[cam.name][1]:.3f} |")
    head = ("| camera | refinement uses | centre err % rms / p95 / max | focal err % rms / p95 / max |\n"
            "|---|---|---|---|")
    return head + "\n" + "\n".join(rows)


def bench_rim_image(n_mc: int):
    """Circle-only pose from 16 clicks vs from the rim found in the calibration image near those clicks."""
    rows = []
    for distance_m in (20.0, 50.0):
        s, cams = _scene(distance_m=distance_m)
        backgrounds = [render_background(cam, s) for cam in cams]
        acc = {k: {"scale": [], "tilt": []} for k in ("clicks", "image")}
        kept, secs = [], []
        for seed in range(n_mc):
            rng = np.random.default_rng([seed, 17])
            for c, cam in enumerate(cams):
                img, _ = render_calibration_image(cam, s.replace(seed=seed), background=backgrounds[c],
                                                  camera_index=c)
                rim = project(circle_rim_points_m(16, phase_rad=rng.uniform(0, 2 * np.pi)), cam)
                rim = rim + rng.normal(0, SIGMA, rim.shape)
                intr = cam.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0))
                t0 = time.perf_counter()
                edges = find_rim_edges(img, rim, intr)
                secs.append(time.perf_counter() - t0)
                kept.append(edges.n_points)
                for key, pts in (("clicks", rim), ("image", edges.points_px)):
                    pose = circle_pose(pts, intr)
                    acc[key]["scale"].append(100 * (pose.distance_m / np.linalg.norm(cam.t) - 1))
                    acc[key]["tilt"].append(math.degrees(math.acos(min(1.0, float(pose.normal_cam @ cam.R[:, 2])))))
        for key, label in (("clicks", "16 clicks"), ("image", f"rim in the image near the 16 clicks "
                                                                f"({np.mean(kept):.0f} points, {np.mean(secs):.2f} s)")):
            e = acc[key]
            rows.append(f"| {distance_m:g} | {label} | {_stats(e['scale'])} | {np.mean(e['scale']):+.3f} | "
                        f"{_stats(e['tilt'])} |")
    head = ("| distance m | rim points | scale err % rms / p95 / max | scale err % mean | tilt deg rms / p95 / max |\n"
            "|---|---|---|---|---|")
    return head + "\n" + "\n".join(rows)


def bench_circle_rig(n_mc: int):
    """Two-fold ambiguity: the vertical hint vs common points (calib.circle_rig) for level, rolled and flipped cameras."""
    rows = []
    for label, roll in (("level (roll 0)", 0.0), ("rolled 90 deg", 90.0), ("upside down (roll 180)", 180.0)):
        s = SynthSettings(distance_m=20.0, n_cameras=3, angle_deg=120.0, k1=-2.0)
        cams = []
        for c in build_cameras(s):  # turned about the optical axis, the centre kept
            rot = Rotation.from_rotvec([0, 0, math.radians(roll)]) * Rotation.from_rotvec(c.rvec)
            cams.append(c.replace(rvec=tuple(rot.as_rotvec()), tvec_m=tuple(-rot.as_matrix() @ c.center_m)))
        wrong_hint = wrong_rig = 0
        tilts, az, secs = [], [], []
        for seed in range(n_mc):
            Xc, control, rims = _clicks(cams, s, seed)
            intr = [c.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0)) for c in cams]
            common = np.full((len(cams), len(Xc), 2), np.nan)
            for k, cam in enumerate(cams):
                names, xy = control[cam.name]
                common[k, [int(n[1:]) for n in names]] = xy
                pose = circle_pose(rims[cam.name], intr[k])
                wrong_hint += math.degrees(math.acos(min(1.0, float(pose.normal_cam @ cam.R[:, 2])))) > 5
            t0 = time.perf_counter()
            rig = circle_rig([rims[c.name] for c in cams], intr, common)
            secs.append(time.perf_counter() - t0)
            for est, cam in zip(rig.cameras, cams):
                t = math.degrees(math.acos(min(1.0, float(est.R[:, 2] @ cam.R[:, 2]))))
                wrong_rig += t > 5
                tilts.append(t)
            az.extend(np.abs(np.abs(rig.azimuth_deg[1:]) - 120.0))
        n = n_mc * len(cams)
        rows.append(f"| {label} | {wrong_hint} of {n} | {wrong_rig} of {n} | {_stats(tilts)} | {_stats(az)} | "
                    f"{np.mean(secs):.2f} |")
    head = ("| cameras | wrong branch, vertical hint | wrong branch, common points | tilt deg rms / p95 / max "
            "(common points) | azimuth err deg rms / p95 / max | s per rig |\n|---|---|---|---|---|---|")
    return head + "\n" + "\n".join(rows)


def bench_checkerboard(seeds):
    lens = Camera("L", (640, 480), 420.0, 420.0, 319.5, 239.5, (-0.28, 0.09, 0.0, 0.0, 0.0))
    rows = []
    for seed in seeds:
        t0 = time.perf_counter()
        poses = checkerboard_poses(lens, 12, distance_m=0.3 * 2, seed=seed)
        images, _ = render_checkerboards(lens, poses, supersample=3, noise_sigma=1.0, seed=seed)
        res = calibrate_lens_from_images(images, inner_corners=(9, 6), square_m=0.03)
        d = np.array(res.camera.dist[:2])
        err = 100 * (d / np.array(lens.dist[:2]) - 1)
        rows.append(f"| {seed} | {int(res.used.sum())} of {len(res.used)} | {d[0]:.4f} ({err[0]:+.2f} %) | "
                    f"{d[1]:.4f} ({err[1]:+.2f} %) | {100 * (res.camera.fx_px / 420 - 1):+.3f} | {res.rms_px:.3f} | "
                    f"{time.perf_counter() - t0:.1f} |")
    head = ("| seed | views used | k1 (true -0.28) | k2 (true 0.09) | fx err % | RMS px | s |\n"
            "|---|---|---|---|---|---|---|")
    return head + "\n" + "\n".join(rows)


def bench_round_trips():
    _, cams = _scene()
    rng = np.random.default_rng(0)
    pts = rng.uniform([-2, -2, 0], [2, 2, 2.2], (2000, 3))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        out = []
        for conv in ("bottom-left", "dltdv8"):
            write_dlt_coefficients(tmp / "dlt.csv", cams, convention=conv)
            back = read_dlt_coefficients(tmp / "dlt.csv", names=[c.name for c in cams],
                                         image_sizes=[c.image_size for c in cams], convention=conv,
                                         dists=[c.dist for c in cams])
            out.append((f"DLT coefficients ({conv})", back))
        write_anipose_calibration(tmp / "calibration.toml", cams)
        out.append(("Anipose calibration.toml", read_anipose_calibration(tmp / "calibration.toml")))
        back = []
        for c in cams:
            write_opencv_yaml(tmp / f"{c.name}.yml", c)
            back.append(read_opencv_yaml(tmp / f"{c.name}.yml"))
        out.append(("OpenCV YAML", back))
        rows = []
        for name, back in out:
            err = max(float(np.nanmax(np.abs(project(pts, b) - project(pts, c)))) for b, c in zip(back, cams))
            rows.append(f"| {name} | {err:.2e} |")
    return "| format | max projection difference px (2000 points, 3 cameras) |\n|---|---|\n" + "\n".join(rows)


def bench_end_to_end(n_mc: int):
    s, cams = _scene()
    t = frame_times_s(s)
    X = body_positions(t)
    true2d = np.stack([project(X, c) for c in cams])
    settings = RunSettings()
    ratios, e_true, e_est = [], [], []
    for seed in range(n_mc):
        rng = np.random.default_rng([seed, 11])
        tracks = true2d + rng.normal(0, SIGMA, true2d.shape)
        status = np.full(tracks.shape[:3], 3, np.int8)  # tracked
        Xc, control, _ = _clicks(cams, s, seed)
        est = []
        for cam in cams:
            names, xy = control[cam.name]
            idx = [int(n[1:]) for n in names][:N_POINTS]
            est.append(calibrate_dlt(Xc[idx], xy[:N_POINTS], name=cam.name, image_size=cam.image_size,
                                     distortion="k1", fix_principal_point=True).camera)
        errs = []
        for cset in (cams, est):
            rec = reconstruct(tracks, status, cset, fps=s.fps, landmarks=LANDMARKS, settings=settings)
            errs.append(1000 * float(np.sqrt(np.nanmean(np.sum((rec.raw_m - X) ** 2, axis=-1)))))
        e_true.append(errs[0])
        e_est.append(errs[1])
        ratios.append(errs[1] / errs[0])
    return (f"| true cameras | {np.mean(e_true):.2f} |\n| DLT cameras (16 clicks each) | {np.mean(e_est):.2f} |\n"
            f"| ratio (mean over {n_mc}; p95 {np.percentile(ratios, 95):.2f}, max {np.max(ratios):.2f}) | "
            f"{np.mean(ratios):.2f} |")


def bench_bundle(n_mc: int):
    """Bundle adjustment of DLT and PnP cameras with tracked landmarks (every 10th frame) and the control points."""
    s, cams = _scene()
    t = frame_times_s(s)
    X = body_positions(t)
    true2d = np.stack([project(X, c) for c in cams])
    sub = slice(0, None, 10)
    settings = RunSettings()
    rows = []
    for start_kind in ("dlt", "pnp"):
        acc = {e: {"before": [], "after": [], "c_before": [], "c_after": [], "e_true": [], "e_start": [], "e_ba": [],
                   "s": []} for e in ("scipy", "pycolmap")}
        for seed in range(n_mc):
            rng = np.random.default_rng([seed, 13])
            tracks = true2d + rng.normal(0, SIGMA, true2d.shape)
            Xc, control, _ = _clicks(cams, s, seed)
            start, cp_px = [], np.full((len(cams), len(Xc), 2), np.nan)
            for c, cam in enumerate(cams):
                names, xy = control[cam.name]
                idx = [int(n[1:]) for n in names][:N_POINTS]
                cp_px[c, idx] = xy[:N_POINTS]
                if start_kind == "dlt":
                    start.append(calibrate_dlt(Xc[idx], xy[:N_POINTS], name=cam.name, image_size=cam.image_size,
                                               distortion="k1", fix_principal_point=True).camera)
                else:
                    start.append(calibrate_pnp(Xc[idx], xy[:N_POINTS],
                                               cam.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 1))).camera)
            obs = tracks[:, sub].reshape(len(cams), -1, 2)
            status = np.full(tracks.shape[:3], 3, np.int8)
            d = np.array([np.linalg.norm(c.center_m) for c in cams])
            for engine, a in acc.items():
                t0 = time.perf_counter()
                res = bundle_adjust(start, obs, control_points_m=Xc, control_px=cp_px, engine=engine,
                                    refine_focal=start_kind == "dlt", refine_k1=start_kind == "dlt")
                a["s"].append(time.perf_counter() - t0)
                a["before"].append(res.rms_before_px)
                a["after"].append(res.rms_after_px)
                a["c_before"].append([100 * np.linalg.norm(p.center_m - q.center_m) for p, q in zip(start, cams)] / d)
                a["c_after"].append([100 * np.linalg.norm(p.center_m - q.center_m)
                                     for p, q in zip(res.cameras, cams)] / d)
                sets = (("e_ba", res.cameras),) if engine == "pycolmap" else (
                    ("e_true", cams), ("e_start", start), ("e_ba", res.cameras))
                for key, cset in sets:
                    rec = reconstruct(tracks, status, cset, fps=s.fps, landmarks=LANDMARKS, settings=settings)
                    a[key].append(1000 * float(np.sqrt(np.nanmean(np.sum((rec.raw_m - X) ** 2, axis=-1)))))
        for engine, a in acc.items():
            b, af = np.mean(a["before"], axis=0), np.mean(a["after"], axis=0)
            cb = np.sqrt(np.mean(np.square(a["c_before"]), axis=0))
            ca = np.sqrt(np.mean(np.square(a["c_after"]), axis=0))
            for c, cam in enumerate(cams):
                rows.append(f"| {start_kind} | {engine} | {cam.name} | {b[c]:.3f} | {af[c]:.3f} | {cb[c]:.3f} | "
                            f"{ca[c]:.3f} | {np.mean(a['s']):.2f} |")
            true_e = np.mean(acc["scipy"]["e_true"])
            rows.append(f"| {start_kind} | {engine} | 3-D error mm: true {true_e:.2f}, start "
                        f"{np.mean(acc['scipy']['e_start']):.2f}, after BA {np.mean(a['e_ba']):.2f} | | | | | |")
    head = ("| start | engine | camera | RMS before px | RMS after px | centre err % before (rms) | "
            "centre err % after (rms) | s per adjustment |\n|---|---|---|---|---|---|---|---|")
    return head + "\n" + "\n".join(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small Monte Carlo (for a smoke test)")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "calibration.md")
    args = parser.parse_args(argv)
    n = 20 if args.quick else 200
    t0 = time.perf_counter()
    parts = [
        "# Calibration benchmark (issue 4)",
        "",
        f"Produced by `python benchmarks/bench_calibration.py` on {platform.machine()} / Python "
        f"{platform.python_version()}; Monte Carlo of {n} click realisations (seed 0 = the synthetic trial's own).",
        "Scene: 3 cameras 120 deg apart, 20 m from the circle centre, 1.5 m high, 1024x768 px, f = 5120 px, "
        "k1 = -2; 16 of the 18 control points (6 poles, 0.25-1.85 m high), 0.5 px click noise per axis.",
        "",
        "## Cameras from control points (DLT-11 + refinement, principal point at the image centre) and PnP",
        "",
        "Acceptance: centre within 1 % of the camera distance, focal length within 1 %, RMS within 1.2x the "
        "click noise; PnP centre within 0.15 %. RMS/sigma is the per-axis reprojection RMS of the control "
        "points over the per-axis click sigma (a least-squares fit of 10 parameters to 32 numbers leaves "
        "sqrt(22/32) = 0.83). '+ 20 rim clicks': the refinement also fits the trial's rim clicks "
        "(`calibrate_dlt(..., rim_px=, circle_radius_m=)`, `kinodigit calibrate --use-circle`).",
        "",
        bench_points(n),
        "",
        "### What more the refinement can use (DLT-11 + refinement, k1, principal point at the centre)",
        "",
        "The same 16 clicks per camera; the refinement also fits rim points of the circle (horizontal, centred "
        "at the control points' origin, 2.135 m). Rows: no rim; the trial's 20 rim clicks; the rim found in the "
        "calibration image near those clicks (`calib.find_rim_edges`); and, as a what-if, the same number of "
        "rim points without the edge finder's bias (true projections + 0.1 px noise). The Cramer-Rao bound "
        "(sqrt of the trace of the centre's covariance, sigma^2 (J^T J)^-1 at the truth) is what any unbiased "
        f"estimator from these 16 clicks can reach. {max(n // 20, 3)} seeds.",
        "",
        bench_dlt_rim(max(n // 20, 3)),
        "",
        "## Throwing circle alone (known intrinsics, 2.135 m)",
        "",
        "Acceptance: scale <= 0.2 %, tilt <= 0.2 deg. Scale error: estimated over true camera-to-centre "
        "distance; tilt: angle between the estimated and true ground normals. 'wrong branch': the "
        "vertical hint chose the other solution of the two-fold ambiguity (tilt > 5 deg).",
        "",
        bench_circle(max(n // 2, 10)),
        "",
        "### Rim found in the image (`calib.find_rim_edges`, `kinodigit calibrate --rim-image`)",
        "",
        "The same cameras' calibration images (`vision.synth.render_calibration_image`: the rim is a 5 cm "
        "white band outside the circle's inner edge, 0.6 px blur, 2 grey levels noise, a new noise realisation "
        f"per seed); 16 clicks at 0.5 px give the first ellipse, the edge is then measured every 2 deg along "
        f"its normals (gradient maximum, parabola-refined, outliers rejected). {max(n // 20, 3)} seeds x 3 cameras.",
        "",
        bench_rim_image(max(n // 20, 3)),
        "",
        "### Two-fold ambiguity with a second camera (`calib.circle_rig`)",
        "",
        "The three cameras, turned about their optical axes (so that the image's up is no longer the "
        "ground's up), 20 rim clicks each; the common points are the trial's control-point clicks (all 18, "
        "0.5 px; their surveyed positions are not used). Vertical hint: `circle_pose` alone; common points: "
        "the branch pair whose triangulation of the common points agrees, and the azimuth (true +-120 deg). "
        f"{max(n // 20, 3)} seeds x 3 cameras.",
        "",
        bench_circle_rig(max(n // 20, 3)),
        "",
        "## Lens from a synthetic checkerboard set",
        "",
        "640x480 px, f = 420 px, k1 = -0.28, k2 = 0.09, 12 views of a 9x6-corner, 3 cm board ~0.6 m away, "
        "rendered by 3x3 supersampling through the distorted camera, 1 grey level noise. Acceptance: k1, k2 "
        "within 2 %, RMS < 0.2 px.",
        "",
        bench_checkerboard((1,) if args.quick else (1, 2, 3)),
        "",
        "## Interchange round trips (acceptance: 1e-6 px)",
        "",
        bench_round_trips(),
        "",
        "## End to end: 3-D landmark error, true vs estimated cameras",
        "",
        "The true projections of the 23 landmarks over the 121 frames plus 0.5 px noise, reconstructed by "
        "`kinodigit.reconstruct` (default settings) with the true cameras and with the DLT cameras from the "
        "same seed's clicks; error = RMS of the raw triangulated points against the truth (mm). "
        "Acceptance: ratio <= 1.3.",
        "",
        "| cameras | 3-D RMS error mm |\n|---|---|",
        bench_end_to_end(max(n // 20, 3)),
        "",
        "## Bundle adjustment (calib.bundle_adjust: scipy least_squares with a sparse Jacobian, or pycolmap)",
        "",
        "Starting cameras from the same 16 control clicks (DLT: focal and k1 refined too; PnP: pose only), "
        "free points = the 23 landmarks in every 10th frame (299 points, tracks = truth + 0.5 px), the control "
        "points fixed (the gauge; pycolmap: constant 3-D points). Both engines minimise soft-l1 with a 2 px scale "
        "(scipy per coordinate, Ceres per 2-D residual). RMS = per-camera reprojection error (length) over free and control points, "
        f"mean over {max(n // 40, 2)} seeds; the 3-D error is over all 121 frames with `kinodigit.reconstruct`.",
        "",
        bench_bundle(max(n // 40, 2)),
        "",
        f"Total time {time.perf_counter() - t0:.0f} s.",
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(parts))
    print("\n".join(parts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
