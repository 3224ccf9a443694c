"""A calibration checked against the footage: camera poses refined on matched tracks, the gauge held.

A rig's published cameras can disagree with its videos (a camera nudged
after the calibration, a calibration of another session): the tracks of the
same markers in two cameras then miss each other's epipolar lines by
pixels. :func:`refine_rig_poses` moves the cameras (rotations and
translations; intrinsics and distortion held) to fit the tracks:

1. The samples seen by two or more cameras are triangulated
   (:func:`calib.triangulate_linear`) and, the cameras held, refined
   (:func:`calib.adjust_rig`): the *before* residuals.
2. All poses but camera 0's and the points are adjusted together, robust
   loss (``soft_l1``, ``f_scale_px``), the distance from camera 0 to the
   farthest camera held.
3. **Gauge.** Tracks say nothing about where the world is or how big it is,
   so the result is moved back by the similarity that keeps the calibration's
   own: the cameras' mean centre, the RMS distance of the centres from it
   (the scale), and the rotation that best turns the new centres' offsets and
   optical and image-``x`` axes onto the old (least squares). The world
   frame and the scale are the calibration's; the changes reported are the
   smallest motion of the cameras that fits the tracks.

:func:`calib.epipolar_residuals` of the tracks before and after are part of
the result, per camera pair.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .calibrate_points import CalibrationError
from .camera import Camera, check_camera
from .epipolar import PairResiduals, epipolar_residuals
from .geometry import triangulate_linear
from .rig_bundle import adjust_rig
from .world_frame import similarity_transform, transform_rig

__all__ = ["PoseRefinement", "refine_rig_poses", "hold_gauge"]


@dataclass(frozen=True)
class PoseRefinement:
    """Camera poses refined on matched tracks.

    Parameters
    ----------
    cameras : tuple of Camera
        The refined cameras, in the calibration's gauge.
    before, after : tuple of PairResiduals
        Epipolar residuals of the tracks per camera pair, with the given and the
        refined cameras.
    rotation_change_deg : (C,) float, deg
        Angle of each camera's rotation change.
    centre_change_m : (C,) float, m
        Distance each camera's centre moved.
    rms_before_px, rms_after_px : (C,) float, px
        Reprojection RMS of the triangulated tracks per camera.
    n_points : int
        Samples seen by two or more cameras (the points adjusted).
    success : bool
    """

    cameras: tuple[Camera, ...]
    before: tuple[PairResiduals, ...]
    after: tuple[PairResiduals, ...]
    rotation_change_deg: np.ndarray
    centre_change_m: np.ndarray
    rms_before_px: np.ndarray
    rms_after_px: np.ndarray
    n_points: int
    success: bool


def _axes(cam: Camera) -> np.ndarray:
    """The camera's optical axis and image-x axis in the world (2, 3)."""
    return np.vstack([cam.R[2], cam.R[0]])


def hold_gauge(cameras, reference) -> tuple[Camera, ...]:
    """``cameras`` moved by the similarity that keeps ``reference``'s mean centre, centre spread and orientation.

    The scale makes the RMS distance of the centres from their mean equal to
    ``reference``'s; the translation makes the mean centres equal; the
    rotation best turns the centres' offsets (over their spread) and each
    camera's optical and image-``x`` axes onto ``reference``'s (least
    squares). Projections do not change (:func:`calib.transform_rig`).

    Parameters
    ----------
    cameras, reference : sequence of Camera, the same length C >= 2

    Returns
    -------
    tuple of Camera

    Examples
    --------
    >>> from calib import look_at_camera
    >>> ref = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(640, 480), focal_px=800)
    ...        for n, p in (("A", (5, 0, 1)), ("B", (0, 5, 1)))]
    >>> from scipy.spatial.transform import Rotation
    >>> moved = transform_rig(ref, rotation=Rotation.from_rotvec([0.1, 0, 0.2]).as_matrix(), translation_m=[1, 2, 3],
    ...                       scale=1.5)
    >>> back = hold_gauge(moved, ref)
    >>> bool(np.allclose([c.center_m for c in back], [c.center_m for c in ref]))
    True
    """
    new = [check_camera(c, "cameras") for c in cameras]
    old = [check_camera(c, "reference") for c in reference]
    if len(new) != len(old) or len(new) < 2:
        raise ValueError(f"cameras, reference: expected two equal-length rigs of 2 or more cameras, got {len(new)} "
                         f"and {len(old)}")
    cn = np.array([c.center_m for c in new])
    co = np.array([c.center_m for c in old])
    mn, mo = cn.mean(axis=0), co.mean(axis=0)
    sn = math.sqrt(np.mean(np.sum((cn - mn) ** 2, axis=1)))
    so = math.sqrt(np.mean(np.sum((co - mo) ** 2, axis=1)))
    if not (sn > 0 and so > 0):
        raise ValueError("cameras, reference: the camera centres coincide; there is no scale to hold")
    src = np.vstack([(cn - mn) / sn] + [_axes(c) for c in new])
    dst = np.vstack([(co - mo) / so] + [_axes(c) for c in old])
    _, R, _ = similarity_transform(np.vstack([src, np.zeros((1, 3))]), np.vstack([dst, np.zeros((1, 3))]),
                                   scale=False)
    # the rotation about the origin of the offsets; then scale and translate the centres
    s = so / sn
    return transform_rig(new, rotation=R, translation_m=mo - s * R @ mn, scale=s)


def refine_rig_poses(cameras, tracks_px, *, f_scale_px: float = 1.0, max_nfev: int = 100,
                     min_points: int = 20) -> PoseRefinement:
    """Refine the poses of calibrated cameras on matched 2-D tracks (module docstring).

    Parameters
    ----------
    cameras : sequence of Camera, length C >= 2
        The calibration (intrinsics and distortion are held).
    tracks_px : (C, ..., 2) float, px
        Distorted image positions of the same points in every camera (e.g.
        ``(C, T, K, 2)`` tracks of vouched-for samples), NaN where not seen.
    f_scale_px : float, px
        Soft-l1 loss scale (residuals beyond it count as their absolute value).
    max_nfev : int
    min_points : int
        Fewest samples each camera must share with another camera.

    Returns
    -------
    PoseRefinement

    Raises
    ------
    CalibrationError
        Fewer than two cameras, a shape that does not fit, or a camera with
        fewer than ``min_points`` samples seen by another camera too.

    Examples
    --------
    >>> from calib import look_at_camera, project
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(640, 480), focal_px=800)
    ...         for n, p in (("A", (6, 0, 1.5)), ("B", (0, 6, 1.5)), ("C", (-4, -4, 2.0)))]
    >>> X = np.random.default_rng(0).uniform(-1, 1, (60, 3)) + [0, 0, 1]
    >>> obs = np.stack([project(X, c) for c in cams])
    >>> nudged = [cams[0], cams[1].replace(rvec=tuple(np.add(cams[1].rvec, 0.01))), cams[2]]
    >>> fit = refine_rig_poses(nudged, obs)
    >>> bool(max(r.median_abs_px for r in fit.before) > 0.3), bool(max(r.median_abs_px for r in fit.after) < 1e-6)
    (True, True)
    """
    cams = [check_camera(c, "cameras") for c in cameras]
    C = len(cams)
    if C < 2:
        raise CalibrationError(f"cameras: expected two or more cameras, got {C}")
    pts = np.asarray(tracks_px, float)
    if pts.ndim < 2 or pts.shape[0] != C or pts.shape[-1] != 2:
        raise CalibrationError(f"tracks_px: expected shape ({C}, ..., 2) px, got {pts.shape}")
    flat = pts.reshape(C, -1, 2)
    seen = np.all(np.isfinite(flat), axis=-1)
    multi = seen.sum(axis=0) >= 2
    for c in range(C):
        n = int((seen[c] & multi).sum())
        if n < min_points:
            raise CalibrationError(f"camera {cams[c].name!r}: {n} samples seen by another camera too, expected at "
                                   f"least {min_points} (track the same landmarks in more cameras)")
    flat = np.where((seen & multi[None])[..., None], flat, np.nan)
    X0 = triangulate_linear(flat, cams)
    held = adjust_rig(cams, points_px=flat, points_m=X0, fixed_cameras=range(C), f_scale_px=f_scale_px,
                      max_nfev=max_nfev)
    fit = adjust_rig(cams, points_px=flat, points_m=held.points_m, fixed_cameras=(0,), hold_scale=True,
                     f_scale_px=f_scale_px, max_nfev=max_nfev)
    new = hold_gauge(fit.cameras, cams)
    rot = np.array([math.degrees(np.arccos(np.clip((np.trace(n.R @ o.R.T) - 1) / 2, -1.0, 1.0)))
                    for n, o in zip(new, cams)])
    moved = np.array([float(np.linalg.norm(n.center_m - o.center_m)) for n, o in zip(new, cams)])
    return PoseRefinement(tuple(new), epipolar_residuals(cams, flat), epipolar_residuals(new, flat), rot, moved,
                          held.camera_rms_px(), fit.camera_rms_px(), int(multi.sum()), fit.success)
