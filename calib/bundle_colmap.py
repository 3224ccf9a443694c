"""The pycolmap engine of :func:`calib.bundle_adjust`: COLMAP's Ceres bundle adjuster, control points constant.

The problem is handed to pycolmap (4.2) as a ``pycolmap.Reconstruction``:

* one camera per kinodigit camera, added with ``add_camera_with_trivial_rig``:
  model ``SIMPLE_RADIAL`` (``f, cx, cy, k``) for square pixels and ``k1``
  only (what the DLT refinement estimates), ``RADIAL`` (``k1, k2``) or
  ``OPENCV`` (``fx, fy, cx, cy, k1, k2, p1, p2``) otherwise; other
  distortion terms are refused. COLMAP puts the image's top-left *corner*
  at (0, 0), kinodigit the top-left pixel's *centre*: pixels and the
  principal point are shifted by 0.5 px on the way in and out;
* one image per camera (``add_image_with_trivial_frame`` with its
  ``cam_from_world`` pose) holding every observation of that camera;
* one 3-D point per free point (a landmark in a frame) and per control point;
  the control points are made constant (``BundleAdjustmentConfig.add_constant_point``),
  which fixes the world frame and the scale (the gauge) as in the scipy
  engine; the free points are variable.

The options map as follows: ``refine_focal`` -> ``refine_focal_length``,
``refine_k1`` -> ``refine_extra_params`` (all distortion parameters of the
model: ``k`` alone for ``SIMPLE_RADIAL``), the principal point is kept;
the loss is Ceres' ``SOFT_L1`` with scale ``f_scale_px``.
"""

from __future__ import annotations

import numpy as np

from .calibrate_points import CalibrationError
from .camera import Camera

__all__: list[str] = []  # used through calib.bundle_adjust(engine="pycolmap")


def _colmap_camera(pycolmap, cam: Camera, camera_id: int):
    d = np.zeros(12)
    d[: len(cam.dist)] = cam.dist
    if np.any(d[4:] != 0):
        raise CalibrationError(
            f"camera {cam.name!r}: engine 'pycolmap' takes k1, k2, p1, p2 only (k3 and beyond are set); "
            "use engine='scipy'"
        )
    cx, cy = cam.cx_px + 0.5, cam.cy_px + 0.5
    w, h = cam.image_size
    if cam.fx_px == cam.fy_px and np.all(d[1:4] == 0):
        model, params = "SIMPLE_RADIAL", [cam.fx_px, cx, cy, d[0]]
    elif cam.fx_px == cam.fy_px and np.all(d[2:4] == 0):
        model, params = "RADIAL", [cam.fx_px, cx, cy, d[0], d[1]]
    else:
        model, params = "OPENCV", [cam.fx_px, cam.fy_px, cx, cy, d[0], d[1], d[2], d[3]]
    return pycolmap.Camera(model=model, width=int(w), height=int(h), params=params, camera_id=camera_id), model


def _back(cam: Camera, pc, model: str, pose) -> Camera:
    p = np.asarray(pc.params, float)
    if model == "SIMPLE_RADIAL":
        fx = fy = p[0]
        cx, cy, dist = p[1], p[2], (p[3],)
    elif model == "RADIAL":
        fx = fy = p[0]
        cx, cy, dist = p[1], p[2], (p[3], p[4])
    else:
        fx, fy, cx, cy = p[:4]
        dist = tuple(p[4:8])
    n = max(len(cam.dist), len(dist))
    full = list(cam.dist) + [0.0] * (n - len(cam.dist))
    full[: len(dist)] = dist
    M = np.asarray(pose.matrix(), float)
    from scipy.spatial.transform import Rotation

    return cam.replace(fx_px=float(fx), fy_px=float(fy), cx_px=float(cx) - 0.5, cy_px=float(cy) - 0.5,
                       dist=tuple(float(v) for v in full), rvec=tuple(Rotation.from_matrix(M[:, :3]).as_rotvec()),
                       tvec_m=tuple(M[:, 3]))


def colmap_bundle(cams, obs, X0, free, Xc, cpx, *, refine_focal: bool, refine_k1: bool, f_scale_px: float,
                  max_iterations: int):
    """Run COLMAP's bundle adjuster; returns (cameras, free points (len(free), 3), usable)."""
    try:
        import pycolmap
    except ImportError:  # pragma: no cover - pycolmap is a dependency of the project
        raise CalibrationError("engine 'pycolmap': pycolmap is not installed (pip install pycolmap)") from None
    from scipy.spatial.transform import Rotation

    rec = pycolmap.Reconstruction()
    models = []
    for c, cam in enumerate(cams):
        pc, model = _colmap_camera(pycolmap, cam, c + 1)
        models.append(model)
        rec.add_camera_with_trivial_rig(pc)
    # observations per camera: free points first, then control points
    keypoints, owners = [], []
    for c in range(len(cams)):
        rows_f = [m for m in free if np.all(np.isfinite(obs[c, m]))]
        rows_c = [p for p in range(len(Xc)) if np.all(np.isfinite(cpx[c, p]))]
        kp = np.array([obs[c, m] for m in rows_f] + [cpx[c, p] for p in rows_c], float).reshape(-1, 2) + 0.5
        keypoints.append(kp)
        owners.append([("f", m) for m in rows_f] + [("c", p) for p in rows_c])
    for c, cam in enumerate(cams):
        image = pycolmap.Image(name=cam.name, keypoints=keypoints[c], camera_id=c + 1, image_id=c + 1)
        pose = pycolmap.Rigid3d(pycolmap.Rotation3d(Rotation.from_rotvec(cam.rvec).as_matrix()),
                                np.asarray(cam.tvec_m, float))
        rec.add_image_with_trivial_frame(image, pose)
    tracks = {}
    for c in range(len(cams)):
        for idx, key in enumerate(owners[c]):
            tracks.setdefault(key, []).append((c + 1, idx))
    free_ids, const_ids = {}, []
    for key, elems in tracks.items():
        kind, i = key
        if kind == "f" and len(elems) < 2:
            continue
        track = pycolmap.Track()
        for image_id, idx in elems:
            track.add_element(image_id, idx)
        xyz = X0[i] if kind == "f" else Xc[i]
        pid = rec.add_point3D(np.asarray(xyz, float), track)
        if kind == "f":
            free_ids[i] = pid
        else:
            const_ids.append(pid)
    config = pycolmap.BundleAdjustmentConfig()
    for c in range(len(cams)):
        config.add_image(c + 1)
        if not (refine_focal or refine_k1):
            config.set_constant_cam_intrinsics(c + 1)
    for pid in const_ids:
        config.add_constant_point(pid)
    opts = pycolmap.BundleAdjustmentOptions()
    opts.refine_focal_length = bool(refine_focal)
    opts.refine_extra_params = bool(refine_k1)
    opts.refine_principal_point = False
    opts.ceres.loss_function_type = pycolmap.LossFunctionType.SOFT_L1
    opts.ceres.loss_function_scale = float(f_scale_px)
    opts.ceres.solver_options.max_num_iterations = int(max_iterations)
    opts.print_summary = False
    adjuster = pycolmap.create_default_bundle_adjuster(opts, config, rec)
    summary = adjuster.solve()
    out = []
    for c, cam in enumerate(cams):
        img = rec.images[c + 1]
        out.append(_back(cam, rec.cameras[c + 1], models[c], img.cam_from_world()))
    pts = np.array([rec.points3D[free_ids[m]].xyz if m in free_ids else np.full(3, np.nan) for m in free], float)
    return tuple(out), pts.reshape(-1, 3), bool(summary.is_solution_usable())
