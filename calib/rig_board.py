"""A camera rig from a board seen by its cameras: every lens and every relative pose, jointly.

:func:`calibrate_board_rig` takes the corners of one board found in the
synchronised frames of ``C`` cameras (``(C, F, N, 2)`` px, NaN where not
seen; the same frame index is the same instant in every camera) and returns
the cameras in the frame of the board's first common pose. The steps:

1. **Lenses.** Each camera whose intrinsics are not given is calibrated
   alone from its own views (:func:`calib.calibrate_lens`: the distortion
   model chosen by the data unless told, the principal point and the aspect
   ratio optionally held).
2. **Board poses per view** by planar PnP (IPPE, :func:`calib.calibrate_pnp`).
3. **Relative poses.** The cameras are joined along a maximum spanning tree
   of the frames they share, from camera 0; each edge is the relative pose,
   among those of the shared frames, that best predicts the other camera's
   corners in all of them (median transfer error): one bad view cannot
   spoil it.
4. **Bundle adjustment** (:func:`calib.adjust_rig`) of every lens (as the
   model of step 1 frees it), every camera pose but camera 0's, and the
   board's pose in every frame, on the reprojection error of every corner
   of every view, with a robust loss (``soft_l1``, ``f_scale_px``). The
   board's size fixes the scale.
5. **Views rejected by their residuals:** a view whose RMS exceeds
   ``max(reject_factor x`` the camera's median view RMS, ``min_reject_px)``
   is dropped and step 4 repeated, until none is (at least 3 views are kept
   per camera whose lens is estimated). The rejected views are reported.
6. **World frame:** the board's pose in the first frame seen by the most
   cameras (all of them when any frame is), so ``z = 0`` is the board's
   plane and the origin its corner 0 (``calib.transform_rig`` moves it
   elsewhere).

:func:`board_spacing_check` triangulates the corners seen by two or more
cameras through a calibration (:func:`calib.triangulate_linear`) and
measures the distances between neighbouring corners against the square:
the check of a rig's scale and of its consistency that does not use its own
residuals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from .calibrate_points import CalibrationError
from .camera import Camera, check_camera, project
from .geometry import triangulate_linear
from .lens import LensCalibration, calibrate_lens
from .pnp import calibrate_pnp
from .rig_bundle import FIXED_LENS, LensModel, adjust_rig
from .world_frame import transform_rig

__all__ = ["BoardRig", "SpacingCheck", "calibrate_board_rig", "board_spacing_check"]

#: Most candidate relative poses scored per pair of cameras.
_MAX_CANDIDATES = 40
#: Rounds of view rejection.
_MAX_ROUNDS = 5


@dataclass(frozen=True)
class BoardRig:
    """Cameras calibrated from a board, with what the fit says of every view.

    Parameters
    ----------
    cameras : tuple of Camera
        World frame: the board at ``reference_frame`` (origin at its corner 0,
        ``z`` into the board), metres.
    board_poses : (F, 6) float
        Board to world ``rvec`` (rad), ``tvec`` (m) per frame; NaN where unused.
    reference_frame : int
    residuals_px : (C, F, N, 2) float, px
        Projected minus detected corners of the views used (NaN elsewhere).
    view_rms_px : (C, F) float, px
        RMS of each view with the final cameras (rejected views included; NaN
        where the board was not found or the view could not be posed).
    used, rejected : (C, F) bool
        Views in the final fit; views found but dropped by their residuals.
    models : tuple of str
        Each camera's distortion model (``"given"`` where the lens was held).
    lens_fits : tuple of LensCalibration or None
        The single-camera lens fits of step 1 (None where the lens was given).
    success : bool
        The last bundle adjustment converged.
    """

    cameras: tuple[Camera, ...]
    board_poses: np.ndarray
    reference_frame: int
    residuals_px: np.ndarray
    view_rms_px: np.ndarray
    used: np.ndarray
    rejected: np.ndarray
    models: tuple[str, ...]
    lens_fits: tuple[LensCalibration | None, ...]
    success: bool

    @property
    def rms_px(self) -> np.ndarray:
        """(C,) float, px: each camera's RMS over the corners of its views used."""
        r = self.residuals_px
        out = []
        for c in range(r.shape[0]):
            e = r[c][np.all(np.isfinite(r[c]), axis=-1)]
            out.append(float(np.sqrt(np.mean(np.sum(e**2, axis=-1)))) if len(e) else math.nan)
        return np.array(out)

    def worst_views(self, n: int = 5) -> list[tuple[int, int, float]]:
        """The ``n`` views of largest RMS, ``(camera index, frame, rms_px)``, rejected ones included."""
        v = np.where(np.isfinite(self.view_rms_px), self.view_rms_px, -np.inf)
        order = np.argsort(-v, axis=None)[:n]
        return [(int(c), int(f), float(self.view_rms_px[c, f])) for c, f in zip(*np.unravel_index(order, v.shape))
                if np.isfinite(self.view_rms_px[c, f])]


@dataclass(frozen=True)
class SpacingCheck:
    """Distances between neighbouring board corners triangulated through a calibration.

    Parameters
    ----------
    spacings_m : (F, P) float, m
        Per frame and neighbour pair, NaN where a corner was seen by fewer
        than two cameras.
    square_m : float, m
    """

    spacings_m: np.ndarray
    square_m: float

    @property
    def values_m(self) -> np.ndarray:
        """(n,) float, m: the finite spacings."""
        return self.spacings_m[np.isfinite(self.spacings_m)]

    @property
    def n(self) -> int:
        """Number of spacings measured."""
        return int(self.values_m.size)

    @property
    def mean_m(self) -> float:
        """Mean spacing, m (the scale check: the square's size if the scale is right)."""
        return float(np.mean(self.values_m)) if self.n else math.nan

    @property
    def spread_percent(self) -> float:
        """Standard deviation of the spacings over their mean, % (how much neighbour spacings vary)."""
        v = self.values_m
        return float(100 * np.std(v) / np.mean(v)) if self.n > 1 else math.nan

    @property
    def scale_error_percent(self) -> float:
        """Mean spacing over the square, minus one, %."""
        return float(100 * (self.mean_m / self.square_m - 1))

    @property
    def max_error_percent(self) -> float:
        """Largest ``|spacing / square - 1|``, %."""
        return float(100 * np.max(np.abs(self.values_m / self.square_m - 1))) if self.n else math.nan

    def figures(self) -> dict:
        """The check as plain numbers for a report."""
        return {"spacings": self.n, "mean_spacing_m": self.mean_m, "spacing_spread_percent": self.spread_percent,
                "scale_error_percent": self.scale_error_percent, "max_spacing_error_percent": self.max_error_percent}


def board_spacing_check(corners_px, cameras, *, neighbour_pairs, square_m: float) -> SpacingCheck:
    """Triangulate the board corners seen by two or more cameras and measure neighbouring corners' distances.

    Parameters
    ----------
    corners_px : (C, F, N, 2) float, px
        Detected (distorted) corners, NaN where not seen.
    cameras : sequence of Camera, length C
    neighbour_pairs : (P, 2) int
        Corner ids one square apart (:attr:`calib.BoardSpec.neighbour_pairs`).
    square_m : float, m

    Returns
    -------
    SpacingCheck

    Examples
    --------
    >>> from calib import look_at_camera, parse_board_spec
    >>> b = parse_board_spec("checkerboard:4x3:0.1")
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0.15, 0.1, 0), image_size=(640, 480), focal_px=600)
    ...         for n, p in (("A", (0.5, -1.5, 1.5)), ("B", (-0.5, -1.5, 1.5)))]
    >>> px = np.stack([project(b.object_points_m, c)[None] for c in cams])
    >>> chk = board_spacing_check(px, cams, neighbour_pairs=b.neighbour_pairs, square_m=0.1)
    >>> chk.n, abs(round(chk.scale_error_percent, 9)), round(chk.spread_percent, 9)  # abs: -0.0 on some CPUs
    (17, 0.0, 0.0)
    """
    pts = np.asarray(corners_px, float)
    cams = [check_camera(c, "cameras") for c in cameras]
    if pts.ndim != 4 or pts.shape[0] != len(cams) or pts.shape[3] != 2:
        raise ValueError(f"corners_px: expected shape ({len(cams)}, F, N, 2), got {pts.shape}")
    pairs = np.asarray(neighbour_pairs, int)
    if pairs.ndim != 2 or pairs.shape[1] != 2 or (pairs.size and (pairs.min() < 0 or pairs.max() >= pts.shape[2])):
        raise ValueError(f"neighbour_pairs: expected (P, 2) corner ids 0..{pts.shape[2] - 1}")
    if not (isinstance(square_m, (int, float)) and square_m > 0):
        raise ValueError(f"square_m: expected a positive square size in metres, got {square_m!r}")
    X = triangulate_linear(pts, cams)  # (F, N, 3), NaN where seen by fewer than two cameras
    d = np.linalg.norm(X[:, pairs[:, 0]] - X[:, pairs[:, 1]], axis=-1)
    return SpacingCheck(d, float(square_m))


def _check_inputs(corners_px, board_points_m, image_sizes, names, intrinsics):
    px = np.asarray(corners_px, float)
    if px.ndim != 4 or px.shape[-1] != 2:
        raise CalibrationError(f"corners_px: expected shape (C, F, N, 2) px, got {px.shape}")
    C, F, N, _ = px.shape
    obj = np.asarray(board_points_m, float)
    if obj.shape != (N, 3):
        raise CalibrationError(f"board_points_m: expected shape ({N}, 3) m, got {obj.shape}")
    if np.ptp(obj[:, 2]) > 1e-12:
        raise CalibrationError("board_points_m: expected a flat board (z = 0 for every corner)")
    sizes = [tuple(int(v) for v in s) for s in image_sizes]
    if len(sizes) != C:
        raise CalibrationError(f"image_sizes: expected {C} (width, height), one per camera, got {len(sizes)}")
    names = [f"cam{c}" for c in range(C)] if names is None else [str(n) for n in names]
    if len(names) != C:
        raise CalibrationError(f"names: expected {C} camera names, got {len(names)}")
    given = [None] * C if intrinsics is None else list(intrinsics)
    if len(given) != C or not all(g is None or isinstance(g, Camera) for g in given):
        raise TypeError(f"intrinsics: expected {C} calib.Camera or None, one per camera")
    return px, obj, sizes, names, given


def _spread_ok(obj_xy: np.ndarray) -> bool:
    """Corners that span the board in two directions (not on one line)."""
    if len(obj_xy) < 4:
        return False
    s = np.linalg.svd(obj_xy - obj_xy.mean(axis=0), compute_uv=False)
    return bool(s[1] > 0.1 * s[0])


def _relative(Ra, ta, Rb, tb):
    """Pose of frame b relative to frame a: ``T_b T_a^-1`` (both world to camera)."""
    R = Rb @ Ra.T
    return R, tb - R @ ta


def _choose_edge(poses, views, obj, cam_d: Camera, cam_c: Camera, shared, c: int, d: int):
    """The relative pose camera d -> camera c that best predicts camera c's corners in the shared frames."""
    cand = shared if len(shared) <= _MAX_CANDIDATES else shared[np.linspace(0, len(shared) - 1, _MAX_CANDIDATES)
                                                                 .astype(int)]
    best, best_score = None, math.inf
    cam0 = cam_c.replace(rvec=(0.0, 0.0, 0.0), tvec_m=(0.0, 0.0, 0.0))
    for f in cand:
        R, t = _relative(*poses[d][f], *poses[c][f])
        errs = []
        for g in shared:
            Rd, td = poses[d][g]
            seen = np.all(np.isfinite(views[c, g]), axis=1)
            Xc = (obj[seen] @ Rd.T + td) @ R.T + t
            errs.append(np.median(np.linalg.norm(project(Xc, cam0) - views[c, g, seen], axis=1)))
        score = float(np.median(errs))
        if score < best_score:
            best, best_score = (R, t), score
    return best


def calibrate_board_rig(
    corners_px,
    board_points_m,
    *,
    image_sizes,
    names=None,
    intrinsics=None,
    distortion: str = "auto",
    fix_principal_point: bool = False,
    fix_aspect_ratio: bool = False,
    reject_factor: float = 3.0,
    min_reject_px: float = 0.5,
    f_scale_px: float = 1.0,
    min_corners: int = 6,
    max_nfev: int = 100,
) -> BoardRig:
    """Every camera's lens and pose from a board seen in synchronised frames (module docstring).

    Parameters
    ----------
    corners_px : (C, F, N, 2) float, px
        Board corners by corner id (:func:`calib.board_views_array`), NaN
        where not seen; frame ``f`` is the same instant in every camera.
    board_points_m : (N, 3) float, m
        The corners in the board's frame (``z = 0``;
        :attr:`calib.BoardSpec.object_points_m`).
    image_sizes : sequence of (int, int), px
        Each camera's ``(width, height)``.
    names : sequence of str, optional
        Camera names (default ``cam0``, ``cam1``, ...).
    intrinsics : sequence of Camera or None, optional
        A camera's known lens (``K`` and ``dist``: held, poses ignored), or
        None to estimate it.
    distortion : str
        ``"auto"`` (chosen by the data) or a key of
        :data:`calib.DISTORTION_MODELS`, for the lenses estimated.
    fix_principal_point, fix_aspect_ratio : bool
        Hold the principal point at the image centre, the pixels square.
    reject_factor, min_reject_px : float
        View rejection (step 5).
    f_scale_px : float, px
        Robust loss scale.
    min_corners : int
        Fewest corners (not on one line) a view needs.
    max_nfev : int
        Residual evaluations per bundle adjustment.

    Returns
    -------
    BoardRig

    Raises
    ------
    CalibrationError
        Bad shapes; a camera with too few views to calibrate its lens; a
        camera that shares no frame with the others (naming it).
    """
    px, obj, sizes, names, given = _check_inputs(corners_px, board_points_m, image_sizes, names, intrinsics)
    C, F, N, _ = px.shape
    if C < 1:
        raise CalibrationError("corners_px: expected at least one camera")
    seen = np.all(np.isfinite(px), axis=-1)
    usable = np.zeros((C, F), bool)
    for c in range(C):
        for f in range(F):
            usable[c, f] = seen[c, f].sum() >= min_corners and _spread_ok(obj[seen[c, f], :2])
    # 1. lenses
    lens_fits, lens_cams, models = [], [], []
    for c in range(C):
        if given[c] is not None:
            cam = given[c].replace(name=names[c], rvec=(0.0, 0.0, 0.0), tvec_m=(0.0, 0.0, 0.0))
            if cam.image_size != sizes[c]:
                raise CalibrationError(f"camera {names[c]!r}: the given lens is for {cam.image_size[0]}x"
                                       f"{cam.image_size[1]} px images, the board images are {sizes[c][0]}x{sizes[c][1]}")
            lens_fits.append(None)
            lens_cams.append(cam)
            models.append("given")
            continue
        idx = np.nonzero(usable[c])[0]
        try:
            fit = calibrate_lens([px[c, f][seen[c, f]] for f in idx], [obj[seen[c, f]] for f in idx],
                                 image_size=sizes[c], name=names[c], model=distortion,
                                 fix_principal_point=fix_principal_point, fix_aspect_ratio=fix_aspect_ratio,
                                 reject_factor=reject_factor, min_reject_px=min_reject_px)
        except CalibrationError as exc:
            raise CalibrationError(f"camera {names[c]!r}: {exc}") from None
        lens_fits.append(fit)
        lens_cams.append(fit.camera)
        models.append(fit.model)
    # 2. board pose per view (board -> camera)
    poses: list[dict] = [{} for _ in range(C)]
    for c in range(C):
        for f in np.nonzero(usable[c])[0]:
            k = seen[c, f]
            try:
                fit = calibrate_pnp(obj[k], px[c, f][k], lens_cams[c], threshold_px=max(3.0, 4 * f_scale_px),
                                    min_points=min(min_corners, int(k.sum())))
            except CalibrationError:
                continue
            poses[c][int(f)] = (fit.camera.R, fit.camera.t)
    # 3. relative poses along a maximum spanning tree of shared frames
    shared = np.array([[len(set(poses[c]) & set(poses[d])) for d in range(C)] for c in range(C)])
    cam_R, cam_t = [None] * C, [None] * C
    cam_R[0], cam_t[0] = np.eye(3), np.zeros(3)
    posed = {0}
    while len(posed) < C:
        best = max(((shared[d, c], d, c) for d in posed for c in range(C) if c not in posed), default=(0, 0, 0))
        if best[0] == 0:
            lonely = [names[c] for c in range(C) if c not in posed]
            raise CalibrationError(f"cameras {', '.join(lonely)}: no frame in which the board is found by them and by "
                                   f"one of {', '.join(names[c] for c in sorted(posed))} (film the board where "
                                   "neighbouring cameras see it at once)")
        _, d, c = best
        frames = np.array(sorted(set(poses[c]) & set(poses[d])))
        R, t = _choose_edge(poses, px, obj, lens_cams[d], lens_cams[c], frames, c, d)
        cam_R[c], cam_t[c] = R @ cam_R[d], R @ cam_t[d] + t
        posed.add(c)
    cams = [lens_cams[c].replace(rvec=tuple(Rotation.from_matrix(cam_R[c]).as_rotvec()), tvec_m=tuple(cam_t[c]))
            for c in range(C)]
    B0 = np.full((F, 6), np.nan)
    for f in range(F):
        have = [c for c in range(C) if f in poses[c]]
        if not have:
            continue
        c = max(have, key=lambda k: seen[k, f].sum())
        Rv, tv = poses[c][f]
        Rb = cam_R[c].T @ Rv  # board -> camera-0 frame
        tb = cam_R[c].T @ (tv - cam_t[c])
        B0[f] = np.r_[Rotation.from_matrix(Rb).as_rotvec(), tb]
    # 4.-5. bundle adjustment with view rejection
    lenses = [FIXED_LENS if given[c] is not None else
              LensModel(models[c], focal=True, square_pixels=fix_aspect_ratio,
                        principal_point=not fix_principal_point) for c in range(C)]
    used = np.zeros((C, F), bool)
    for c in range(C):
        used[c, list(poses[c])] = True
    rejected = np.zeros((C, F), bool)
    for _ in range(_MAX_ROUNDS):
        data = np.where(used[..., None, None], px, np.nan)
        fit = adjust_rig(cams, boards_px=data, board_points_m=obj, board_poses=np.where(used.any(0)[:, None], B0, np.nan),
                         lenses=lenses, fixed_cameras=(0,), f_scale_px=f_scale_px, max_nfev=max_nfev)
        cams, B0 = list(fit.cameras), np.where(np.isfinite(fit.board_poses), fit.board_poses, B0)
        vr = _view_rms(px, cams, B0, obj, seen, used | rejected)
        bad = np.zeros_like(used)
        for c in range(C):
            med = np.nanmedian(vr[c][used[c]]) if used[c].any() else np.nan
            worse = used[c] & (vr[c] > max(reject_factor * med, min_reject_px))
            if given[c] is None and used[c].sum() - worse.sum() < 3:
                continue
            bad[c] = worse
        if not bad.any():
            break
        used &= ~bad
        rejected |= bad
    residuals = np.where(used[..., None, None], fit.board_residuals_px, np.nan)
    # 6. world frame: the board's first pose seen by the most cameras
    n_cams = used.sum(axis=0)
    ref = int(np.nonzero(n_cams == n_cams.max())[0][0])
    Rr = Rotation.from_rotvec(B0[ref, :3]).as_matrix()
    tr = B0[ref, 3:]
    world = transform_rig(cams, rotation=Rr.T, translation_m=-Rr.T @ tr)
    poses_w = np.full((F, 6), np.nan)
    for f in np.nonzero(used.any(axis=0))[0]:
        Rf = Rotation.from_rotvec(B0[f, :3]).as_matrix()
        poses_w[f] = np.r_[Rotation.from_matrix(Rr.T @ Rf).as_rotvec(), Rr.T @ (B0[f, 3:] - tr)]
    view_rms = _view_rms(px, cams, B0, obj, seen, used | rejected)
    return BoardRig(world, poses_w, ref, residuals, view_rms, used, rejected, tuple(models), tuple(lens_fits),
                    fit.success)


def _view_rms(px, cams, poses, obj, seen, which) -> np.ndarray:
    """RMS reprojection error of the views ``which`` (C, F) with board poses ``poses`` (F, 6) in the rig frame."""
    C, F = which.shape
    out = np.full((C, F), np.nan)
    for c, f in zip(*np.nonzero(which)):
        if not np.all(np.isfinite(poses[f])):
            continue
        k = seen[c, f]
        X = obj[k] @ Rotation.from_rotvec(poses[f, :3]).as_matrix().T + poses[f, 3:]
        e = project(X, cams[c]) - px[c, f][k]
        out[c, f] = float(np.sqrt(np.mean(np.sum(e**2, axis=1))))
    return out
