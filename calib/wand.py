"""A camera rig from a wand: two markers a known distance apart, waved through the volume (easyWand's method).

Every camera sees the wand's two ends ``a`` and ``b`` in the same
synchronised frames (``(C, T, 2, 2)`` px: camera, frame, end, ``x y``; NaN
where not seen). The lenses are known (a lens calibration), the poses are
not. :func:`calibrate_wand`:

1. **First pair.** The camera sharing the most frames with camera 0 is
   related to it by the essential matrix of their common wand ends
   (``cv2.findEssentialMat``, RANSAC on normalised, undistorted points, then
   ``cv2.recoverPose``: the rotation and the direction of the baseline).
2. **Ray bundle.** The ends seen by the posed cameras are triangulated
   (:func:`calib.triangulate_linear`); each further camera is posed on those
   points by PnP with RANSAC (:func:`calib.calibrate_pnp`), most shared points
   first, and the points triangulated again.
3. **Bundle adjustment** (:func:`calib.adjust_rig`) of all poses (camera 0
   held, the distance to the farthest camera held) and every wand end in
   every frame, robust loss; observations further than ``reject_px`` (and 4
   robust sigmas) from their reprojection are dropped and the adjustment
   repeated.
4. **Scale** from the wand: the rig is scaled so that the median distance
   between the two ends is ``wand_m``. The spread of that distance over the
   frames (its standard deviation over its mean) is the check: it is what
   the rig gets wrong in the volume (easyWand's "wand score"), measured on
   every frame, none of which fixed it.

The world frame is camera 0's (``z`` along its optical axis), in metres;
:func:`calib.transform_rig` and :func:`calib.floor_frame` (or the throwing
circle) give it a floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from .calibrate_points import CalibrationError
from .camera import Camera, check_camera, undistort_points
from .geometry import triangulate_linear
from .pnp import calibrate_pnp
from .rig_bundle import FIXED_LENS, LensModel, adjust_rig
from .world_frame import transform_rig

__all__ = ["WandRig", "calibrate_wand"]


@dataclass(frozen=True)
class WandRig:
    """Cameras calibrated from a wand.

    Parameters
    ----------
    cameras : tuple of Camera
        World frame: camera 0's, metres (scale from the wand).
    points_m : (T, 2, 3) float, m
        The wand's two ends per frame (NaN where not triangulated).
    lengths_m : (T,) float, m
        Distance between the ends per frame (NaN where either is missing).
    wand_m : float, m
    residuals_px : (C, T, 2, 2) float, px
        Reprojected minus observed, NaN where not used.
    used, rejected : (C, T, 2) bool
        Observations in the final fit; observations dropped by their residual.
    success : bool
    """

    cameras: tuple[Camera, ...]
    points_m: np.ndarray
    lengths_m: np.ndarray
    wand_m: float
    residuals_px: np.ndarray
    used: np.ndarray
    rejected: np.ndarray
    success: bool

    @property
    def n_frames(self) -> int:
        """Frames whose wand length was measured."""
        return int(np.isfinite(self.lengths_m).sum())

    @property
    def length_spread_percent(self) -> float:
        """Standard deviation of the wand's measured length over its mean, %."""
        v = self.lengths_m[np.isfinite(self.lengths_m)]
        return float(100 * np.std(v) / np.mean(v)) if v.size > 1 else math.nan

    @property
    def rms_px(self) -> np.ndarray:
        """(C,) float, px: each camera's RMS reprojection error."""
        out = []
        for c in range(self.residuals_px.shape[0]):
            e = self.residuals_px[c].reshape(-1, 2)
            e = e[np.all(np.isfinite(e), axis=1)]
            out.append(float(np.sqrt(np.mean(np.sum(e**2, axis=1)))) if len(e) else math.nan)
        return np.array(out)


def _normalised(px: np.ndarray, cam: Camera) -> np.ndarray:
    ideal = undistort_points(px, cam)
    return np.c_[(ideal[:, 0] - cam.cx_px) / cam.fx_px, (ideal[:, 1] - cam.cy_px) / cam.fy_px]


def _first_pair(obs, cams, a: int, b: int, threshold_px: float):
    both = np.all(np.isfinite(obs[a]), axis=-1) & np.all(np.isfinite(obs[b]), axis=-1)
    pa, pb = _normalised(obs[a][both], cams[a]), _normalised(obs[b][both], cams[b])
    f = 0.5 * (cams[a].fx_px + cams[b].fx_px)
    E, mask = cv2.findEssentialMat(pa, pb, np.eye(3), method=cv2.RANSAC, prob=0.9999, threshold=threshold_px / f)
    if E is None or E.shape != (3, 3):
        raise CalibrationError(f"cameras {cams[a].name!r}, {cams[b].name!r}: no essential matrix from their "
                               f"{len(pa)} common wand points (is the wand tracked, and moved through the volume?)")
    _, R, t, mask = cv2.recoverPose(E, pa, pb, np.eye(3), mask=mask)
    return R, t.ravel()


def calibrate_wand(
    points_px,
    intrinsics,
    *,
    wand_m: float,
    lenses=None,
    threshold_px: float = 2.0,
    reject_px: float = 3.0,
    f_scale_px: float = 1.0,
    min_frames: int = 10,
    max_nfev: int = 100,
) -> WandRig:
    """Every camera's pose from a wand of known length seen in synchronised frames (module docstring).

    Parameters
    ----------
    points_px : (C, T, 2, 2) float, px
        The wand's two ends per camera and frame (distorted pixels), NaN
        where not seen. End 0 must be the same end in every camera.
    intrinsics : sequence of Camera, length C
        Each camera's lens (``K``, ``dist``; poses ignored).
    wand_m : float, m
        The distance between the two markers' centres.
    lenses : sequence of LensModel, optional
        What the bundle adjustment may also estimate of each lens (default:
        nothing).
    threshold_px : float, px
        RANSAC threshold of the essential matrix and of PnP.
    reject_px : float, px
        Observations further than this (and 4 robust sigmas) from their
        reprojection are dropped.
    f_scale_px : float, px
        Robust loss scale.
    min_frames : int
        Fewest frames in which each camera must see both ends together with
        another camera.
    max_nfev : int

    Returns
    -------
    WandRig

    Raises
    ------
    CalibrationError
        Bad shapes or length, fewer than two cameras, a camera that shares too
        few wand frames with the others (naming it), or a geometry that
        cannot be solved.
    """
    cams = [check_camera(c, "intrinsics").replace(rvec=(0.0, 0.0, 0.0), tvec_m=(0.0, 0.0, 0.0)) for c in intrinsics]
    C = len(cams)
    obs = np.asarray(points_px, float)
    if obs.ndim != 4 or obs.shape[0] != C or obs.shape[2:] != (2, 2):
        raise CalibrationError(f"points_px: expected shape ({C}, T, 2, 2) px (camera, frame, end, x y), got {obs.shape}")
    if C < 2:
        raise CalibrationError(f"intrinsics: a wand calibration needs two or more cameras, got {C}")
    if not (isinstance(wand_m, (int, float)) and math.isfinite(wand_m) and wand_m > 0):
        raise CalibrationError(f"wand_m: expected the wand's length in metres (> 0), got {wand_m!r}")
    T = obs.shape[1]
    lenses = [FIXED_LENS] * C if lenses is None else list(lenses)
    if len(lenses) != C or not all(isinstance(m, LensModel) for m in lenses):
        raise TypeError(f"lenses: expected {C} calib.LensModel, one per camera")
    whole = np.all(np.isfinite(obs), axis=(-1, -2))  # (C, T): both ends seen
    shared = np.array([[int((whole[a] & whole[b]).sum()) for b in range(C)] for a in range(C)])
    for c in range(C):
        best = max(shared[c, d] for d in range(C) if d != c)
        if best < min_frames:
            raise CalibrationError(f"camera {cams[c].name!r}: sees both wand ends together with another camera in "
                                   f"{best} frames, expected at least {min_frames} (wave the wand where the cameras "
                                   "overlap, or track it in more frames)")
    flat = obs.reshape(C, 2 * T, 2)
    # 1. the first pair
    partner = int(np.argmax([shared[0, d] if d else -1 for d in range(C)]))
    R, t = _first_pair(flat, cams, 0, partner, threshold_px)
    cams[partner] = cams[partner].replace(rvec=tuple(Rotation.from_matrix(R).as_rotvec()), tvec_m=tuple(t))
    posed = [0, partner]
    X = triangulate_linear(flat[posed], [cams[i] for i in posed])
    lengths = np.linalg.norm(X[0::2] - X[1::2], axis=-1)
    if not np.isfinite(lengths).any():
        raise CalibrationError("the first two cameras triangulate no wand (check that end 0 is the same end in both)")
    s = wand_m / float(np.nanmedian(lengths))
    cams[partner] = cams[partner].replace(tvec_m=tuple(s * cams[partner].t))
    X = X * s
    # 2. the other cameras by PnP on the triangulated ends
    while len(posed) < C:
        rest = [c for c in range(C) if c not in posed]
        ok = np.all(np.isfinite(X), axis=-1)
        counts = [int((ok & np.all(np.isfinite(flat[c]), axis=-1)).sum()) for c in rest]
        c = rest[int(np.argmax(counts))]
        k = ok & np.all(np.isfinite(flat[c]), axis=-1)
        if k.sum() < 2 * min_frames:
            raise CalibrationError(f"camera {cams[c].name!r}: {int(k.sum())} wand points in common with the cameras "
                                   f"posed so far, expected at least {2 * min_frames}")
        try:
            fit = calibrate_pnp(X[k], flat[c][k], cams[c], threshold_px=max(threshold_px, 3.0))
        except CalibrationError as exc:
            raise CalibrationError(f"camera {cams[c].name!r}: {exc}") from None
        cams[c] = fit.camera
        posed.append(c)
        X = triangulate_linear(flat[posed], [cams[i] for i in posed]) if len(posed) < C else \
            triangulate_linear(flat, cams)
    # 3. bundle adjustment with rejection of outlying observations
    used = np.all(np.isfinite(flat), axis=-1)
    rejected = np.zeros_like(used)
    for _ in range(3):
        data = np.where(used[..., None], flat, np.nan)
        adj = adjust_rig(cams, points_px=data, points_m=X, lenses=lenses,
                         fixed_cameras=(0,), hold_scale=True, f_scale_px=f_scale_px, max_nfev=max_nfev)
        cams, X = list(adj.cameras), adj.points_m
        err = np.linalg.norm(adj.point_residuals_px, axis=-1)
        finite = err[np.isfinite(err)]
        sigma = 1.4826 * float(np.median(finite)) if finite.size else 0.0
        bad = used & np.isfinite(err) & (err > max(reject_px, 4.0 * sigma))
        if not bad.any():
            break
        used &= ~bad
        rejected |= bad
    # 4. scale from the wand
    lengths = np.linalg.norm(X[0::2] - X[1::2], axis=-1)
    if not np.isfinite(lengths).any():
        raise CalibrationError("no frame has both wand ends triangulated after the adjustment")
    s = wand_m / float(np.nanmedian(lengths))
    cams = list(transform_rig(cams, rotation=np.eye(3), translation_m=np.zeros(3), scale=s))
    X = X * s
    residuals = np.where(used[..., None], adj.point_residuals_px, np.nan).reshape(C, T, 2, 2)
    return WandRig(tuple(cams), X.reshape(T, 2, 3), lengths * s, float(wand_m), residuals,
                   used.reshape(C, T, 2), rejected.reshape(C, T, 2), adj.success)
