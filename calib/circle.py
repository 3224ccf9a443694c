"""The ground plane, origin and scale from the throwing circle seen as an ellipse.

A camera with known intrinsics and distortion sees the rim of a circle of
known diameter. :func:`circle_pose` undistorts the rim clicks, fits an
ellipse (:func:`calib.fit_ellipse`), and solves the pose of the circle's
plane in closed form; a least-squares polish on the clicks follows.

**Closed form.** With ``K`` the intrinsics and ``C`` the ellipse's conic in
ideal pixels, ``Q = K^T C K`` is the cone of viewing rays through the rim,
``X^T Q X = 0`` in camera coordinates. Scale ``Q`` so that it has two positive
eigenvalues and write ``Q = V diag(l1, l2, l3) V^T`` with ``l1 >= l2 > 0 > l3``.
In the eigenframe, ``l1 X^2 + l2 Y^2 + l3 Z^2 - l2 (X^2 + Y^2 + Z^2) =
(l1 - l2) X^2 - (l2 - l3) Z^2`` factors into ``(a X - b Z)(a X + b Z)`` with
``a = sqrt(l1 - l2)``, ``b = sqrt(l2 - l3)``. On a plane ``n . X = d`` with
``n = (a, 0, +-b) / s``, ``s = sqrt(l1 - l3)``, the cone becomes the sphere
``|X|^2 + (s d / l2)(a X -+ b Z) = 0``, so the plane cuts it in a circle: the two
signs are the two-fold ambiguity. Projecting the sphere's centre on the plane
gives the circle's centre ``c = (s d / (2 l2)) (-a, 0, +-b) + (d (l1 + l3) / (2 l2)) n``... in
the code the centre is computed as that projection, and its radius is
``r^2 = -d^2 l1 l3 / l2^2``, so a circle of radius ``r`` lies at
``d = r l2 / sqrt(-l1 l3)``.

**Ambiguity.** Both solutions put the camera above the plane. The default
resolves it by the vertical: the solution whose upward normal is closest to
``up_hint`` (in camera coordinates; default ``(0, -1, 0)``, the image's up
direction of a level camera) wins; a rod of known length lying on the ground
(:func:`ground_length_m`) is the stronger cue when one is visible. The
report carries both candidates' deviations from the hint.

**World frame.** Origin at the circle centre, ``z`` up along the normal,
``x`` towards ``x_direction_px`` (a ground point clicked in the throwing
direction) if given, otherwise along the horizontal projection of the
optical axis (a circle has no azimuth of its own).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from .calibrate_points import CalibrationError
from .camera import Camera, check_camera, pixel_rays, project, undistort_points
from .ellipse import Ellipse, fit_ellipse

__all__ = [
    "CIRCLE_DIAMETERS_M",
    "CIRCLE_EDGE",
    "RigCircle",
    "circle_in_rig",
    "CirclePose",
    "circle_pose",
    "circle_pose_candidates",
    "ground_length_m",
    "ground_tilt_deg",
]

#: Inner diameters of throwing circles (World Athletics rules), m.
CIRCLE_DIAMETERS_M = {"shot": 2.135, "hammer": 2.135, "discus": 2.5}
#: Which edge of the painted (white) band the diameter refers to, for reports.
CIRCLE_EDGE = ("the inner edge of the rim: the edge of the band nearest the centre (the rules' inner diameter); "
               "clicks and the rim found in the image must be on that edge")


@dataclass(frozen=True)
class CirclePose:
    """A camera posed on the ground plane of a throwing circle.

    Parameters
    ----------
    camera : Camera
        The camera in the circle's world frame (origin at the centre, z up, metres).
    ellipse : Ellipse
        The ellipse fitted to the undistorted rim points.
    residuals_px : (N,) float, px
        Distance of each rim click from the projected circle.
    diameter_m : float, m
    normal_cam : (3,) float
        The upward ground normal in camera coordinates.
    center_cam_m : (3,) float, m
        The circle centre in camera coordinates.
    hint_deviation_deg : (2,) float, deg
        Angle between ``up_hint`` and the chosen and the rejected normal.
    alternative : Camera
        The camera of the rejected solution.
    branch : int
        Which closed-form solution this is (0 or 1, the order of
        :func:`circle_pose_candidates`).
    scale_sigma : float
        The fit's own expected relative error of the distance to the centre,
        so of the scale (the covariance ``s^2 (J^T J)^-1`` of the polish, ``s^2``
        from its residuals); NaN without the polish.
    tilt_sigma_deg : float, deg
        Likewise the expected error of the ground normal's direction (the RMS
        of its two tilt angles).
    """

    camera: Camera
    ellipse: Ellipse
    residuals_px: np.ndarray
    diameter_m: float
    normal_cam: np.ndarray
    center_cam_m: np.ndarray
    hint_deviation_deg: np.ndarray
    alternative: Camera
    branch: int = 0
    scale_sigma: float = math.nan
    tilt_sigma_deg: float = math.nan

    @property
    def rms_px(self) -> float:
        """float, px: RMS distance of the rim clicks from the projected circle."""
        return float(np.sqrt(np.mean(self.residuals_px**2)))

    @property
    def distance_m(self) -> float:
        """float, m: distance from the camera centre to the circle centre."""
        return float(np.linalg.norm(self.center_cam_m))

    @property
    def elevation_deg(self) -> float:
        """float, deg: angle of the line of sight to the centre above the ground plane."""
        c = self.center_cam_m / np.linalg.norm(self.center_cam_m)
        return math.degrees(math.asin(float(np.clip(-c @ self.normal_cam, -1, 1))))


def _check_diameter(diameter_m) -> float:
    d = float(diameter_m)
    if not math.isfinite(d) or d <= 0:
        raise CalibrationError(f"diameter_m: expected a positive diameter in metres, got {diameter_m!r}")
    return d


def _cone_solutions(ellipse: Ellipse, camera: Camera, radius_m: float):
    """The two (normal_up, centre) solutions in camera coordinates."""
    K = camera.K
    Q = K.T @ ellipse.conic @ K
    Q = 0.5 * (Q + Q.T)
    w, V = np.linalg.eigh(Q)
    if np.sum(w > 0) == 1:
        w, V = -w[::-1], V[:, ::-1]
    # now w ascending with two positive: w[0] < 0 < w[1] <= w[2]
    l3, l2, l1 = w[0], w[1], w[2]
    V = np.c_[V[:, 2], V[:, 1], V[:, 0]]
    if not (l3 < 0 < l2 <= l1):
        raise CalibrationError("rim points: the ellipse is not the image of a circle in front of the camera")
    a, b, s = math.sqrt(max(l1 - l2, 0.0)), math.sqrt(l2 - l3), math.sqrt(l1 - l3)
    d = radius_m * l2 / math.sqrt(-l1 * l3)
    out = []
    for sign in (1.0, -1.0):
        n = np.array([a, 0.0, sign * b]) / s
        # sphere |X|^2 + (s d / l2)(a X - sign b Z) = 0, centre S = -(s d / 2 l2)(a, 0, -sign b)
        S = -(s * d / (2 * l2)) * np.array([a, 0.0, -sign * b])
        c = S + (d - n @ S) * n
        n_cam, c_cam = V @ n, V @ c
        if c_cam[2] < 0:
            n_cam, c_cam = -n_cam, -c_cam
        if n_cam @ (-c_cam) < 0:  # the upward normal points to the camera's side
            n_cam = -n_cam
        out.append((n_cam / np.linalg.norm(n_cam), c_cam))
    return out


def _basis(n: np.ndarray):
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _intrinsic_camera(camera: Camera) -> Camera:
    return camera.replace(rvec=(0.0, 0.0, 0.0), tvec_m=(0.0, 0.0, 0.0))


def _polish(rim_px, camera: Camera, n0, c0, radius_m):
    """Least squares on the distorted clicks: centre, normal (2 angles) and one rim angle per click."""
    cam0 = _intrinsic_camera(camera)
    u0, v0 = _basis(n0)
    rays = pixel_rays(rim_px, cam0)
    t = (n0 @ c0) / (rays @ n0)
    q = rays * t[:, None] - c0
    phi0 = np.arctan2(q @ v0, q @ u0)
    scale = float(np.linalg.norm(c0))

    def unpack(p):
        rot = Rotation.from_rotvec(p[0] * u0 + p[1] * v0)
        n = rot.apply(n0)
        u, v = rot.apply(u0), rot.apply(v0)
        return n, u, v, p[2:5] * scale

    def fun(p):
        n, u, v, c = unpack(p)
        phi = p[5:]
        X = c + radius_m * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
        return (project(X, cam0) - rim_px).ravel()

    p0 = np.r_[0.0, 0.0, c0 / scale, phi0]
    # each click's two residuals depend on the 5 pose parameters and its own rim angle only
    n = len(rim_px)
    J = np.zeros((2 * n, 5 + n), bool)
    J[:, :5] = True
    J[np.arange(2 * n), 5 + np.arange(2 * n) // 2] = True
    sol = least_squares(fun, p0, method="trf", jac_sparsity=J, x_scale="jac",
                        max_nfev=100 * len(p0))
    n, u, v, c = unpack(sol.x)
    r = fun(sol.x)
    res = np.linalg.norm(r.reshape(-1, 2), axis=1)
    scale_sigma, tilt_sigma = _pose_sigmas(sol.jac, r, c, scale)
    return n, c, res, scale_sigma, tilt_sigma


def _pose_sigmas(jac, r: np.ndarray, c: np.ndarray, scale: float) -> tuple[float, float]:
    """Relative distance and tilt (deg) sigmas of the polish from ``s^2 (J^T J)^-1``, ``s^2 = |r|^2 / dof``."""
    J = jac.toarray() if hasattr(jac, "toarray") else np.asarray(jac)
    dof = J.shape[0] - J.shape[1]
    if dof <= 0:
        return math.nan, math.nan
    s2 = float(r @ r) / dof
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return math.nan, math.nan
    u = c / np.linalg.norm(c)
    var_d = float(u @ cov[2:5, 2:5] @ u) * scale**2
    scale_sigma = math.sqrt(max(var_d, 0.0)) / float(np.linalg.norm(c))
    tilt = math.degrees(math.sqrt(max(float(cov[0, 0] + cov[1, 1]), 0.0)))
    return scale_sigma, tilt


def _world_camera(camera: Camera, n_cam, c_cam, x_dir_cam) -> Camera:
    ez = n_cam / np.linalg.norm(n_cam)
    if x_dir_cam is None:
        x_dir_cam = np.array([0.0, 0.0, 1.0])  # the optical axis
    ex = x_dir_cam - (x_dir_cam @ ez) * ez
    if np.linalg.norm(ex) < 1e-9:
        raise CalibrationError("x_direction_px: the x direction is vertical; click a ground point away from the centre")
    ex /= np.linalg.norm(ex)
    ey = np.cross(ez, ex)
    R = np.c_[ex, ey, ez]  # world axes in camera coordinates: X_cam = R X_world + c
    return camera.replace(rvec=tuple(Rotation.from_matrix(R).as_rotvec()), tvec_m=tuple(c_cam))


def circle_pose_candidates(rim_px, camera: Camera, *, diameter_m: float = 2.135):
    """Both closed-form solutions ``[(normal_up_cam, center_cam_m), ...]`` and the ellipse."""
    camera = check_camera(camera)
    radius = _check_diameter(diameter_m) / 2.0
    ideal = undistort_points(np.asarray(rim_px, float), camera)
    ellipse = fit_ellipse(ideal)
    return _cone_solutions(ellipse, camera, radius), ellipse


def circle_pose(
    rim_px,
    camera: Camera,
    *,
    diameter_m: float = 2.135,
    up_hint=(0.0, -1.0, 0.0),
    x_direction_px=None,
    rod_px=None,
    rod_length_m: float | None = None,
    refine: bool = True,
    branch: int | None = None,
) -> CirclePose:
    """The pose of a camera with known intrinsics from clicks on the rim of a throwing circle.

    Parameters
    ----------
    rim_px : (N, 2) float, px
        N >= 5 clicked (distorted) points on the rim, not collinear.
    camera : Camera
        Intrinsics and distortion (its pose is ignored).
    diameter_m : float, m
        The circle's (inner) diameter: 2.135 shot and hammer, 2.5 discus
        (``CIRCLE_DIAMETERS_M``).
    up_hint : (3,) float
        Roughly the upward direction in camera coordinates (default: image
        up, a level camera); picks one of the two solutions.
    x_direction_px : (2,) float, px, optional
        A ground point in the world ``+x`` direction from the centre.
    rod_px : (2, 2) float, px, optional
        The two ends of a rod of ``rod_length_m`` lying on the ground; if
        given, it picks the solution instead of ``up_hint``.
    rod_length_m : float, m, optional
    refine : bool
        Polish the closed-form pose by least squares on the distorted clicks.
    branch : {0, 1}, optional
        Take this one of the two closed-form solutions (in the order of
        :func:`circle_pose_candidates`) instead of letting ``up_hint`` or the
        rod choose; :func:`calib.circle_rig` tries both with a second camera.

    Returns
    -------
    CirclePose

    Raises
    ------
    CalibrationError
        Fewer than 5 or collinear rim points, a bad diameter, or an ellipse
        that is not a circle's image.

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cam = look_at_camera("A", position_m=(0, -20, 1.5), target_m=(0, 0, 1),
    ...                      image_size=(1024, 768), focal_px=5120)
    >>> t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    >>> rim = project(np.c_[1.0675 * np.cos(t), 1.0675 * np.sin(t), 0 * t], cam)
    >>> pose = circle_pose(rim, cam, diameter_m=2.135)
    >>> round(pose.distance_m, 6) == round(float(np.hypot(20, 1.5)), 6)
    True
    """
    camera = check_camera(camera)
    radius = _check_diameter(diameter_m) / 2.0
    rim = np.asarray(rim_px, float)
    (cands, ellipse) = circle_pose_candidates(rim, camera, diameter_m=diameter_m)
    hint = np.asarray(up_hint, float).ravel()
    if hint.size != 3 or not np.all(np.isfinite(hint)) or np.linalg.norm(hint) == 0:
        raise CalibrationError(f"up_hint: expected a non-zero 3-vector, got {up_hint!r}")
    hint = hint / np.linalg.norm(hint)
    dev = np.array([math.degrees(math.acos(float(np.clip(n @ hint, -1, 1)))) for n, _ in cands])
    order = list(np.argsort(dev))
    x_dir = None
    if x_direction_px is not None:
        x_dir = pixel_rays(np.asarray(x_direction_px, float).reshape(2), _intrinsic_camera(camera))
    cams = []
    for n, c in cands:
        xd = None
        if x_dir is not None:
            xd = x_dir * ((n @ c) / (x_dir @ n)) - c
        cams.append(_world_camera(camera, n, c, xd))
    if rod_px is not None:
        if rod_length_m is None or not float(rod_length_m) > 0:
            raise CalibrationError(f"rod_length_m: expected a positive length with rod_px, got {rod_length_m!r}")
        err = [abs(ground_length_m(rod_px, cam) - float(rod_length_m)) for cam in cams]
        order = list(np.argsort(err))
    if branch is not None:
        if branch not in (0, 1):
            raise CalibrationError(f"branch: expected 0, 1 or None, got {branch!r}")
        order = [int(branch), 1 - int(branch)]
    best, other = order[0], order[1]
    n, c = cands[best]
    res = None
    sigmas = (math.nan, math.nan)
    if refine:
        n, c, res, *sigmas = _polish(rim, camera, n, c, radius)
    xd = None
    if x_dir is not None:
        xd = x_dir * ((n @ c) / (x_dir @ n)) - c
    cam = _world_camera(camera, n, c, xd)
    if res is None:
        res = _rim_distances(rim, cam, radius)
    return CirclePose(cam, ellipse, res, float(diameter_m), n, c, dev[[best, other]], cams[other], int(best),
                      float(sigmas[0]), float(sigmas[1]))


def _rim_distances(rim_px, cam: Camera, radius_m: float) -> np.ndarray:
    phi = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    curve = project(np.c_[radius_m * np.cos(phi), radius_m * np.sin(phi), 0 * phi], cam)
    d = np.linalg.norm(rim_px[:, None, :] - curve[None], axis=-1)
    return d.min(axis=1)


def ground_length_m(ends_px, camera: Camera) -> float:
    """Length on the ground plane ``z = 0`` between two clicked image points.

    Parameters
    ----------
    ends_px : (2, 2) float, px
        The two ends (distorted pixels) of something lying on the ground.
    camera : Camera

    Returns
    -------
    float, m

    Raises
    ------
    CalibrationError
        If a ray does not meet the ground in front of the camera.
    """
    camera = check_camera(camera)
    ends = np.asarray(ends_px, float)
    if ends.shape != (2, 2) or not np.all(np.isfinite(ends)):
        raise CalibrationError(f"rod_px: expected the two ends as a (2, 2) array of pixels, got {ends.tolist()}")
    rays = pixel_rays(ends, camera)
    o = camera.center_m
    with np.errstate(divide="ignore"):
        t = -o[2] / rays[:, 2]
    if not np.all(t > 0):
        raise CalibrationError("rod_px: a rod end does not lie on the ground in front of the camera")
    p = o + rays * t[:, None]
    return float(np.linalg.norm(p[1] - p[0]))


def ground_tilt_deg(camera: Camera, reference: Camera) -> float:
    """Angle between the ground normals (world ``z``) of two poses of the same camera, deg."""
    a = check_camera(camera).R[:, 2]
    b = check_camera(reference, "reference").R[:, 2]
    return math.degrees(math.acos(float(np.clip(a @ b, -1.0, 1.0))))


@dataclass(frozen=True)
class RigCircle:
    """The throwing circle in the frame of a calibrated rig.

    Parameters
    ----------
    centre_m : (3,) float, m
    normal : (3,) float
        The circle plane's unit normal, on the cameras' side (up).
    diameter_m : float, m
        The diameter the rig measures (its scale against the circle's).
    given_diameter_m : float, m
    residuals_px : tuple of (M_c,) float, px
        Each camera's rim points' distances from the projected circle (empty
        for a camera without rim points).
    """

    centre_m: np.ndarray
    normal: np.ndarray
    diameter_m: float
    given_diameter_m: float
    residuals_px: tuple

    @property
    def scale_ratio(self) -> float:
        """Rig diameter over the given diameter (1 when the rig's scale agrees with the circle's)."""
        return self.diameter_m / self.given_diameter_m

    def frame(self, x_direction) -> tuple[np.ndarray, np.ndarray]:
        """``(R, t)`` of the circle's world frame, ``X_circle = R X + t``: origin at the centre, ``z`` up,
        ``x`` along ``x_direction`` (a rig-frame vector, e.g. a camera's optical axis) projected on the plane."""
        ez = self.normal
        d = np.asarray(x_direction, float)
        ex = d - (d @ ez) * ez
        if np.linalg.norm(ex) < 1e-9:
            raise CalibrationError("x_direction: vertical; the circle's azimuth is undetermined")
        ex /= np.linalg.norm(ex)
        R = np.vstack([ex, np.cross(ez, ex), ez])
        return R, -R @ self.centre_m


def circle_in_rig(rims_px, cameras, *, diameter_m: float = 2.135, fit_diameter: bool = True) -> RigCircle:
    """Fit the throwing circle to rim points seen by the posed cameras of a rig.

    The centre, the normal and (with ``fit_diameter``) the diameter are found
    by least squares on every camera's rim points at once (one rim angle per
    point), starting from :func:`circle_pose` of the first camera with rim
    points. With the diameter fitted, :attr:`RigCircle.scale_ratio` checks the
    rig's scale against the circle's.

    Parameters
    ----------
    rims_px : sequence of (M_c, 2) float or None, px
        Each camera's rim points (distorted pixels; None or empty: none).
    cameras : sequence of Camera
        The rig, posed.
    diameter_m : float, m
    fit_diameter : bool

    Returns
    -------
    RigCircle

    Raises
    ------
    CalibrationError
        No camera with 5 or more rim points, or a rim that is not a circle's image.

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 0.5), image_size=(1024, 768), focal_px=1600)
    ...         for n, p in (("A", (0, -9, 3)), ("B", (9, 0, 3)))]
    >>> t = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    >>> rims = [project(np.c_[1.0675 * np.cos(t), 1.0675 * np.sin(t), 0 * t], c) for c in cams]
    >>> rc = circle_in_rig(rims, cams, diameter_m=2.135)
    >>> bool(np.allclose(rc.centre_m, 0, atol=1e-6)), bool(np.allclose(rc.normal, [0, 0, 1])), round(rc.scale_ratio, 6)
    (True, True, 1.0)
    """
    cams = [check_camera(c, "cameras") for c in cameras]
    rims = [np.zeros((0, 2)) if r is None else np.asarray(r, float).reshape(-1, 2) for r in rims_px]
    if len(rims) != len(cams):
        raise CalibrationError(f"rims_px: expected one rim (or None) per camera, {len(cams)}, got {len(rims)}")
    radius0 = _check_diameter(diameter_m) / 2.0
    first = next((c for c, r in enumerate(rims) if len(r) >= 5), None)
    if first is None:
        raise CalibrationError("rims_px: no camera has 5 or more rim points")
    pose = circle_pose(rims[first], cams[first], diameter_m=diameter_m)
    R, t = cams[first].R, cams[first].t
    c0 = R.T @ (pose.center_cam_m - t)
    n0 = R.T @ pose.normal_cam
    u0, v0 = _basis(n0)
    phis, which = [], []
    for c, r in enumerate(rims):
        if not len(r):
            continue
        rays = pixel_rays(r, cams[c])
        o = cams[c].center_m
        lam = ((c0 - o) @ n0) / (rays @ n0)
        q = o + rays * lam[:, None] - c0
        phis.append(np.arctan2(q @ v0, q @ u0))
        which.append(c)
    scale = float(np.linalg.norm(c0 - np.mean([cams[c].center_m for c in which], axis=0))) or 1.0
    sizes = [len(rims[c]) for c in which]
    n_pose = 6 if fit_diameter else 5

    def unpack(p):
        rot = Rotation.from_rotvec(p[0] * u0 + p[1] * v0)
        radius = radius0 * p[5] if fit_diameter else radius0
        return rot.apply(n0), rot.apply(u0), rot.apply(v0), c0 + p[2:5] * scale, radius

    def fun(p):
        n, u, v, c, radius = unpack(p)
        out, k = [], n_pose
        for cam_i, m in zip(which, sizes):
            phi = p[k:k + m]
            k += m
            X = c + radius * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
            out.append((project(X, cams[cam_i]) - rims[cam_i]).ravel())
        return np.nan_to_num(np.concatenate(out), nan=1e4)

    p0 = np.r_[0.0, 0.0, 0.0, 0.0, 0.0, [1.0] if fit_diameter else [], np.concatenate(phis)]
    m = sum(sizes)
    J = np.zeros((2 * m, n_pose + m), bool)
    J[:, :n_pose] = True
    J[np.arange(2 * m), n_pose + np.arange(2 * m) // 2] = True
    sol = least_squares(fun, p0, method="trf", jac_sparsity=J, x_scale="jac", max_nfev=200)
    n, u, v, c, radius = unpack(sol.x)
    mean_centre = np.mean([cam.center_m for cam in cams], axis=0)
    if n @ (mean_centre - c) < 0:
        n = -n
    err = np.linalg.norm(fun(sol.x).reshape(-1, 2), axis=1)
    res, k = [], 0
    for cam_i in range(len(cams)):
        if cam_i in which:
            mm = sizes[which.index(cam_i)]
            res.append(err[k:k + mm])
            k += mm
        else:
            res.append(np.zeros(0))
    return RigCircle(c, n / np.linalg.norm(n), 2.0 * float(radius), float(diameter_m), tuple(res))
