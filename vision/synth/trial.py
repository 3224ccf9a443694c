"""Writing a whole synthetic trial: frames, calibration images, ground truth.

:func:`render_synthetic_trial` renders every frame of every camera and
writes, under ``out_dir``::

    frames/<camera>/frame_00000.png ...     8- or 16-bit grey PNG, 0-based frame numbers
                                            (frames/<camera>.avi or .mp4 with settings.codec)
    calibration_images/<camera>.png         the control points as markers (no athlete)
    truth/truth.npz                         the ground truth as arrays (keys below)
    truth/points3d.csv                      frame,time_s,landmark,x_m,...,az_m_s2
    truth/points2d.csv                      camera,frame,landmark,x_px,y_px,visible,exposure
    truth/control_points.csv                point,x_m,y_m,z_m
    truth/control_clicks.csv                camera,point,x_px,y_px   (true projections)
    truth/settings.json                     the SynthSettings rendered (every field, JSON)
    control_points.csv                      point,x_m,y_m,z_m        (the trial's calibration input)
    control_clicks.csv                      camera,point,x_px,y_px   (simulated clicks: truth + noise)
    circle_clicks.csv                       camera,x_px,y_px         (simulated clicks on the rim)

The simulated clicks add Gaussian noise of ``settings.click_sigma_px`` per
axis (seeded from ``settings.seed``) to the true projections of the control
points inside the image, and of ``settings.rim_clicks`` points evenly spaced
on the inner edge of the circle's rim (random start; points outside the image
are dropped).

``truth.npz`` holds ``time_s (T,)``, ``positions_m (T,K,3)``,
``velocities_m_s (T,K,3)``, ``accelerations_m_s2 (T,K,3)``, ``points2d_px
(C,T,K,2)`` (true distorted projections, where the landmarks appear in the
frames), ``visible (C,T,K)`` bool,
``exposure (C,T,K)`` (share of each marker that shows), ``marker_radius_px
(C,T,K)`` (times each marker's radius factor; the disk looked at for a
feature), ``landmarks (K,)``, ``kind (K,)`` (``"marker"``, or
``"feature"`` in a markerless trial), ``marker_kind (K,)`` (each marker's
kind, ``"none"`` for a feature), ``cameras (C,)``, ``control_points_m
(P,3)``, ``control_points_px (C,P,2)``, ``control_point_names (P,)``,
``image_size (2,)`` and ``fps`` (scalar); strings are unicode arrays, so
``np.load(..., allow_pickle=False)`` reads it. The alignment of the frames
(issue 23): ``time_offsets_s (C,)`` (frame ``k`` of camera ``c`` was
exposed at ``k / fps + time_offsets_s[c]``; the positions are at camera 0's
times, ``time_s``), ``scan_params (C,T,4)`` (each frame's scanner similarity
``(a, b, tx, ty)``, camera pixel -> frame pixel, :mod:`.scan`),
``scan_exposure (C,T)`` (its gain) and ``points2d_camera_px (C,T,K,2)`` (the
projections before the scanner moved them).

It writes neither ``trial.toml`` nor ``calibration.toml``: the returned
:class:`SynthTrial` holds what they need (cameras in order, landmarks, fps,
frame folders). Every file is written atomically (``calib.atomic_write_*``).
"""

from __future__ import annotations

import dataclasses
import io
import json
import logging
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from calib import (
    Camera,
    atomic_write_bytes,
    atomic_write_text,
    project,
    write_circle_clicks,
    write_control_clicks,
    write_control_points,
)

from .background import render_background
from .body import LANDMARKS, body_motion
from .compression import VIDEO_CODECS, VideoWriter
from .markers import marker_styles
from .render import VISIBLE_EXPOSURE, marker_radii_px, render_calibration_image, render_frame
from .scan import scan_jitter
from .scene import (
    SynthSettings,
    build_cameras,
    circle_rim_points_m,
    control_point_names,
    control_points_m,
    frame_times_s,
)

__all__ = ["SynthTrial", "render_synthetic_trial", "simulated_calibration_clicks", "FRAME_NAME_FORMAT"]

_log = logging.getLogger(__name__)

#: File name of frame ``i`` in a camera's frame folder.
FRAME_NAME_FORMAT = "frame_{:05d}.png"
_FRAME_NAME_RE = re.compile(r"^frame_(\d{5})\.png$")


@dataclass(frozen=True)
class SynthTrial:
    """What :func:`render_synthetic_trial` wrote.

    Parameters
    ----------
    out_dir : pathlib.Path
        The trial folder (absolute).
    settings : SynthSettings
    cameras : tuple of calib.Camera
        The true cameras, in trial order.
    landmarks : tuple of str
        Landmark names, in order (the K axis).
    fps : float, Hz
    n_frames : int
    image_size : (int, int), px
        ``(width, height)``.
    bit_depth : int
    frame_dirs : tuple of str
        Each camera's frame folder, relative to ``out_dir`` (POSIX), e.g.
        ``"frames/A"``; frame ``i`` is ``FRAME_NAME_FORMAT.format(i)`` in it.
        With ``settings.codec``, each camera's video file instead (e.g.
        ``"frames/A.avi"``).
    calibration_images : tuple of str
        Each camera's calibration image, relative to ``out_dir``.
    truth_dir : str
        ``"truth"``, relative to ``out_dir``.
    truth_files : tuple of str
        The files written in ``truth_dir``, relative to ``out_dir``.
    control_point_names : tuple of str
    control_points_m : tuple of (float, float, float), m
    """

    out_dir: Path
    settings: SynthSettings
    cameras: tuple[Camera, ...]
    landmarks: tuple[str, ...]
    fps: float
    n_frames: int
    image_size: tuple[int, int]
    bit_depth: int
    frame_dirs: tuple[str, ...]
    calibration_images: tuple[str, ...]
    truth_dir: str
    truth_files: tuple[str, ...]
    control_point_names: tuple[str, ...]
    control_points_m: tuple[tuple[float, float, float], ...]

    @property
    def camera_names(self) -> tuple[str, ...]:
        """The camera names, in trial order."""
        return tuple(c.name for c in self.cameras)

    def frame_path(self, camera: int, frame: int) -> Path:
        """Absolute path of frame ``frame`` (0-based) of camera number ``camera``; a ValueError for a video trial."""
        if self.settings.codec:
            raise ValueError(f"camera: the frames of camera {camera} are a video file, {self.frame_dirs[camera]}")
        return self.out_dir / self.frame_dirs[camera] / FRAME_NAME_FORMAT.format(frame)


def _png(image: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:  # pragma: no cover - OpenCV failure
        raise RuntimeError("cv2.imencode failed to encode a PNG")
    return buf.tobytes()


def _fmt(v: float, digits: int) -> str:
    """Fixed-point text; an empty cell for a missing (non-finite) value."""
    return f"{v:.{digits}f}" if np.isfinite(v) else ""


def _truth_csvs(trial_names, landmarks, t, pos, vel, acc, pts2d, visible, exposure, cp_names, cp, cp_px):
    K = len(landmarks)
    lines = ["frame,time_s,landmark,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,ax_m_s2,ay_m_s2,az_m_s2"]
    for f in range(len(t)):
        for k in range(K):
            vals = [*pos[f, k], *vel[f, k], *acc[f, k]]
            lines.append(f"{f},{_fmt(t[f], 9)},{landmarks[k]}," + ",".join(_fmt(v, 9) for v in vals))
    points3d = "\n".join(lines) + "\n"
    lines = ["camera,frame,landmark,x_px,y_px,visible,exposure"]
    for c, name in enumerate(trial_names):
        for f in range(len(t)):
            for k in range(K):
                x, y = pts2d[c, f, k]
                lines.append(
                    f"{name},{f},{landmarks[k]},{_fmt(x, 6)},{_fmt(y, 6)},"
                    f"{int(visible[c, f, k])},{_fmt(exposure[c, f, k], 4)}"
                )
    points2d = "\n".join(lines) + "\n"
    lines = ["point,x_m,y_m,z_m"]
    for p, name in enumerate(cp_names):
        lines.append(f"{name}," + ",".join(_fmt(v, 9) for v in cp[p]))
    control = "\n".join(lines) + "\n"
    lines = ["camera,point,x_px,y_px"]
    for c, cam in enumerate(trial_names):
        for p, name in enumerate(cp_names):
            lines.append(f"{cam},{name},{_fmt(cp_px[c, p, 0], 6)},{_fmt(cp_px[c, p, 1], 6)}")
    clicks = "\n".join(lines) + "\n"
    return {
        "points3d.csv": points3d,
        "points2d.csv": points2d,
        "control_points.csv": control,
        "control_clicks.csv": clicks,
    }


def _inside(px: np.ndarray, camera: Camera, margin_px: float = 2.0) -> np.ndarray:
    w, h = camera.image_size
    return np.all(np.isfinite(px), axis=-1) & np.all(
        (px >= -0.5 + margin_px) & (px <= np.array([w - 0.5, h - 0.5]) - margin_px), axis=-1
    )


def simulated_calibration_clicks(cameras, settings: SynthSettings, control_px: np.ndarray):
    """The operator's calibration clicks: control points and circle rim, truth plus noise.

    Parameters
    ----------
    cameras : sequence of calib.Camera
    settings : SynthSettings
        ``click_sigma_px``, ``rim_clicks`` and ``seed`` are used.
    control_px : (C, P, 2) float, px
        True projections of the control points.

    Returns
    -------
    control : dict
        ``{camera: (point names, (N, 2) px)}``, points inside the image only.
    rim : dict
        ``{camera: (M, 2) px}``.
    """
    rng = np.random.default_rng([settings.seed, 4])
    names = control_point_names()
    control, rim = {}, {}
    for c, cam in enumerate(cameras):
        ok = _inside(control_px[c], cam)
        noisy = control_px[c] + rng.normal(0.0, settings.click_sigma_px, control_px[c].shape)
        control[cam.name] = (tuple(n for n, k in zip(names, ok) if k), noisy[ok])
        ring = project(circle_rim_points_m(settings.rim_clicks, phase_rad=rng.uniform(0, 2 * np.pi)), cam)
        ring = ring[_inside(ring, cam)]
        rim[cam.name] = ring + rng.normal(0.0, settings.click_sigma_px, ring.shape)
    return control, rim


def render_synthetic_trial(out_dir, settings: SynthSettings | None = None, *, progress=None,
                           landmark_names=None) -> SynthTrial:
    """Render a synthetic trial and write its frames and ground truth.

    Parameters
    ----------
    out_dir : str or os.PathLike
        The trial folder; created if missing. Files already there with the
        same names are replaced, and frames of an earlier, longer trial
        (``frames/<camera>/frame_NNNNN.png`` beyond the last frame) are
        removed so that every frame folder holds exactly this trial.
    settings : SynthSettings, optional
        The scene (defaults: ``SynthSettings()``).
    progress : callable, optional
        Called as ``progress(n)`` after each frame (all cameras) with the
        number of frames done so far, ``1 .. n_frames``.
    landmark_names : sequence of str, optional
        The names the truth files give the athlete's landmarks, one per
        entry of :data:`LANDMARKS` in that order (default: those names), as a
        lab's own marker set would name them.

    Returns
    -------
    SynthTrial

    Examples
    --------
    >>> import tempfile
    >>> s = SynthSettings(image_size=(96, 64), fps=10.0, duration_s=0.1, distance_m=20.0)
    >>> trial = render_synthetic_trial(tempfile.mkdtemp(), s)
    >>> trial.n_frames, trial.frame_dirs
    (2, ('frames/A', 'frames/B'))
    >>> trial.frame_path(1, 1).name
    'frame_00001.png'
    """
    if settings is None:
        settings = SynthSettings()
    if not isinstance(settings, SynthSettings):
        raise TypeError(f"settings: expected a SynthSettings, got {type(settings).__name__}")
    if progress is not None and not callable(progress):
        raise TypeError(f"progress: expected a callable or None, got {type(progress).__name__}")
    try:
        out = Path(out_dir).expanduser().resolve()
    except TypeError:
        raise TypeError(f"out_dir: expected a path, got {type(out_dir).__name__}") from None
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir: {out} exists and is not a folder")
    landmarks = LANDMARKS if landmark_names is None else tuple(landmark_names)
    if len(landmarks) != len(LANDMARKS) or not all(isinstance(n, str) and n for n in landmarks) \
            or len(set(landmarks)) != len(landmarks):
        raise ValueError(f"landmark_names: expected {len(LANDMARKS)} different non-empty names, one per landmark of "
                         f"the athlete (in the order of LANDMARKS), got {landmark_names!r}")
    s = settings
    cameras = build_cameras(s)
    names = tuple(c.name for c in cameras)
    video = VIDEO_CODECS.get(s.codec)
    frame_dirs = tuple(f"frames/{n}{video or ''}" for n in names)
    cal_images = tuple(f"calibration_images/{n}.png" for n in names)
    for d in (("frames",) if video else frame_dirs) + ("calibration_images", "truth"):
        (out / d).mkdir(parents=True, exist_ok=True)
    _log.info("rendering a synthetic trial: %d cameras, %d frames, into %s", len(cameras), s.n_frames, out)

    offsets = s.offsets_s
    t = frame_times_s(s) + offsets[0]  # the trial's clock: camera 0's exposures
    pos, vel, acc = body_motion(t, duration_s=s.turn_duration_s)
    T, K, C = len(t), len(LANDMARKS), len(cameras)
    # each camera sees the athlete at its own exposure times
    cam_pos = [pos if off == offsets[0] else body_motion(t - offsets[0] + off, duration_s=s.turn_duration_s)[0]
               for off in offsets]
    jitter = [[scan_jitter(s, camera_index=c, frame_index=f) for f in range(T)] for c in range(C)]
    scan_params = np.array([[j.params for j in per] for per in jitter]).reshape(C, T, 4)
    scan_gain = np.array([[j.exposure for j in per] for per in jitter]).reshape(C, T)
    cp = control_points_m()
    cp_names = control_point_names()
    cp_px = np.empty((C, len(cp), 2))
    backgrounds = []
    for c, cam in enumerate(cameras):
        bg = render_background(cam, s)
        backgrounds.append(bg)
        img, cp_px[c] = render_calibration_image(cam, s, background=bg, camera_index=c)
        atomic_write_bytes(out / cal_images[c], _png(img))
        w, h = cam.image_size
        outside = ~((cp_px[c] >= -0.5) & (cp_px[c] <= np.array([w - 0.5, h - 0.5]))).all(axis=1)
        if outside.any():
            _log.warning(
                "camera %s: %d control points project outside the image", cam.name, int(outside.sum())
            )
    exposure = np.zeros((C, T, K))
    writers = [VideoWriter(out / d, s.codec, s.fps, s.image_size) for d in frame_dirs] if video else []
    try:
        for f in range(T):
            for c, cam in enumerate(cameras):
                img, exposure[c, f] = render_frame(
                    cam_pos[c][f], cam, s, background=backgrounds[c], frame_index=f, camera_index=c
                )
                if video:
                    writers[c].write(img)
                else:
                    atomic_write_bytes(out / frame_dirs[c] / FRAME_NAME_FORMAT.format(f), _png(img))
            if progress is not None:
                progress(f + 1)
    except BaseException:
        for writer in writers:
            writer.abort()
        raise
    for writer in writers:
        writer.close()
    for d in () if video else frame_dirs:
        for path in (out / d).iterdir():
            m = _FRAME_NAME_RE.match(path.name)
            if m and int(m.group(1)) >= T:
                _log.info("removing %s, a frame of an earlier trial", path)
                path.unlink()
    exposure = np.nan_to_num(exposure, nan=0.0)
    visible = exposure >= VISIBLE_EXPOSURE
    pts_camera = np.stack([project(cam_pos[c], cam) for c, cam in enumerate(cameras)])
    m = np.array([[j.matrix for j in per] for per in jitter]).reshape(C, T, 1, 2, 3)
    pts2d = np.einsum("ctkij,ctkj->ctki", m[..., :2], pts_camera) + m[..., 2]
    styles = marker_styles(K, kind=s.marker_kind, vary=s.marker_kinds_vary, seed=s.seed)
    factors = np.array([v.radius_factor for v in styles])
    radii = np.stack([marker_radii_px(cam_pos[c], cam, marker_radius_m=s.marker_radius_m)
                      for c, cam in enumerate(cameras)]) * factors
    kind = np.array(["marker" if s.markers else "feature"] * K)
    marker_kind = np.array([v.kind if s.markers else "none" for v in styles])

    buf = io.BytesIO()
    np.savez(
        buf,
        time_s=t,
        positions_m=pos,
        velocities_m_s=vel,
        accelerations_m_s2=acc,
        points2d_px=pts2d,
        visible=visible,
        exposure=exposure,
        marker_radius_px=radii,
        landmarks=np.array(landmarks),
        kind=kind,
        marker_kind=marker_kind,
        cameras=np.array(names),
        control_points_m=cp,
        control_points_px=cp_px,
        control_point_names=np.array(cp_names),
        image_size=np.array(s.image_size),
        fps=np.float64(s.fps),
        time_offsets_s=np.array(offsets, dtype=float),
        scan_params=scan_params,
        scan_exposure=scan_gain,
        points2d_camera_px=pts_camera,
    )
    atomic_write_bytes(out / "truth" / "truth.npz", buf.getvalue())
    csvs = _truth_csvs(names, landmarks, t, pos, vel, acc, pts2d, visible, exposure, cp_names, cp, cp_px)
    csvs["settings.json"] = json.dumps(dataclasses.asdict(s), indent=1, sort_keys=True) + "\n"
    for fname, text in csvs.items():
        atomic_write_text(out / "truth" / fname, text)
    truth_files = ("truth/truth.npz",) + tuple(f"truth/{n}" for n in csvs)
    control, rim = simulated_calibration_clicks(cameras, s, cp_px)
    write_control_points(out / "control_points.csv", cp_names, cp)
    write_control_clicks(out / "control_clicks.csv", control)
    write_circle_clicks(out / "circle_clicks.csv", rim)
    _log.info("synthetic trial written: %s", out)
    return SynthTrial(
        out_dir=out,
        settings=s,
        cameras=cameras,
        landmarks=landmarks,
        fps=s.fps,
        n_frames=T,
        image_size=s.image_size,
        bit_depth=s.bit_depth,
        frame_dirs=frame_dirs,
        calibration_images=cal_images,
        truth_dir="truth",
        truth_files=truth_files,
        control_point_names=cp_names,
        control_points_m=tuple(tuple(float(v) for v in p) for p in cp),
    )
