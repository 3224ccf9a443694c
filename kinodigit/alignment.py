"""Frames aligned in space and time, for a trial: scanned frames registered, cameras put on one clock.

Two corrections stand between the tracker and the triangulation
(``docs/alignment.md``):

* **Registration** (:func:`register_inputs`). Each camera's frames are
  registered to its reference geometry (:func:`vision.register_frames`).
  Where the motion is significant, the tracker follows the landmarks in the
  frames resampled into the reference geometry (``out/.registered/``; in
  the raw frames the moving picture breaks its motion model and its
  cross-camera checks: on a synthetic trial with the issue's jitter it
  vouched for 18 % of the visible samples, RMS 2 px); the seeds are mapped
  into it (:func:`registered_seeds`) and the tracks back into the frames
  (:func:`to_frame_coordinates`) for ``out/tracks2d.csv``. The points used
  for 3-D are the registered ones, with the transform's covariance added
  (:func:`to_reference_coordinates`).
* **Time** (:func:`align_in_time`). Frame ``k`` of camera ``c`` was exposed
  at ``k / fps_c + time_offset_s`` (``trial.toml``); every camera's
  vouched-for samples are resampled (:func:`kinematics.resample`) at the
  trial's common times ``t_j = time_offset_s[0] + j / fps``
  (:func:`common_times`) before triangulation. ``kinodigit sync`` measures
  the offsets (:func:`estimate_trial_offsets`).

Both results are cached: each camera's registration in
``out/.registered/NN-<camera>.npz`` and its registered frames in
``out/.registered/NN-<camera>/``, keyed by the frame files (names, sizes,
modification times) and the ``registration`` settings, so a run started
again (and ``kinodigit sync``) reuses them, and the tracker's own
checkpoints stay valid.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from calib import Status, atomic_write_bytes, atomic_write_text, vouched
from kinematics import TimeOffsets, estimate_time_offsets, resample
from vision import (
    FrameError,
    Registration,
    identity_registration,
    list_frame_files,
    register_frames,
    register_points,
    unregister_points,
    warp_to_reference,
)

from .settings import RunSettings, settings_to_dict
from .trial import Seed, TrialSpec, frames_path

__all__ = [
    "REGISTERED_DIR",
    "CameraRegistration",
    "align_in_time",
    "alignment_summary",
    "common_times",
    "estimate_trial_offsets",
    "register_inputs",
    "registered_seeds",
    "to_frame_coordinates",
    "to_reference_coordinates",
]

logger = logging.getLogger(__name__)

#: Where the registrations and the registered frames are kept, under ``out/``.
REGISTERED_DIR = ".registered"
_CACHE_VERSION = 1


@dataclass(frozen=True)
class CameraRegistration:
    """One camera's registration in a trial.

    Attributes
    ----------
    camera : str
    registration : vision.Registration or None
        None when it was not measured (``registration.enabled = false``) or
        could not be (``note`` says why). Its reference is the camera's
        ``calibration_images/<camera>.png`` where the trial has one (the
        geometry the calibration describes; ``registration.calibration_image``).
    applied : bool
        The motion was significant: the tracker read ``frames`` (the
        registered frames), and the points are mapped.
    frames : pathlib.Path
        The frames the tracker reads.
    note : str
    """

    camera: str
    registration: Registration | None
    applied: bool
    frames: Path
    note: str = ""


def _source_key(path: Path) -> list:
    """What identifies a camera's frames on disk: each file's name, size and modification time."""
    files = list_frame_files(path) if path.is_dir() else [path]
    return [[f.name, f.stat().st_size, f.stat().st_mtime_ns] for f in files]


def _key(path: Path, settings, reference: Path | None) -> str:
    text = json.dumps({"version": _CACHE_VERSION, "frames": _source_key(path),
                       "reference_image": None if reference is None else _source_key(reference),
                       "registration": settings_to_dict(settings.registration)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _save_registration(path: Path, reg: Registration, key: str) -> None:
    buf = io.BytesIO()
    np.savez(buf, key=np.array(key), center_px=reg.center_px, params=reg.params, cov=reg.cov,
             residual_px=reg.residual_px, n_features=reg.n_features, chi2=reg.chi2,
             chi2_total=np.float64(reg.chi2_total), chi2_dof=np.int64(reg.chi2_dof),
             frame_limit=np.float64(reg.frame_limit), moving=np.bool_(reg.moving),
             reference_frame=np.int64(reg.reference_frame), image_size=np.array(reg.image_size),
             residual_grey=reg.residual_grey if reg.residual_grey is not None else np.full(reg.n_frames, np.nan),
             notes=np.array(list(reg.notes) or [""]))
    atomic_write_bytes(path, buf.getvalue())


def _load_registration(path: Path, key: str) -> Registration | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                return None
            return Registration(
                center_px=z["center_px"], params=z["params"], cov=z["cov"], residual_px=z["residual_px"],
                n_features=z["n_features"], chi2=z["chi2"], chi2_total=float(z["chi2_total"]),
                chi2_dof=int(z["chi2_dof"]), frame_limit=float(z["frame_limit"]), moving=bool(z["moving"]),
                reference_frame=int(z["reference_frame"]), image_size=tuple(int(v) for v in z["image_size"]),
                residual_grey=z["residual_grey"], notes=tuple(str(n) for n in z["notes"] if str(n)))
    except (OSError, KeyError, ValueError):
        return None


def _write_registered_frames(folder: Path, record: Path, source, reg: Registration, key: str, *,
                             progress=None) -> list[str]:
    """Each frame resampled into the reference geometry, as numbered PNGs (8-bit for 8-bit frames)."""
    notes = []
    if record.is_file() and record.read_text(encoding="utf-8").strip() == key and \
            len(list(folder.glob("frame_*.png"))) == len(source):
        return notes
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("frame_*.png"):
        old.unlink()
    w, h = source.image_size
    eight_bit = None
    for k in range(len(source)):
        try:
            img = source[k]
        except FrameError as exc:
            notes.append(f"frame {k}: {exc}; its registered frame is blank")
            img = np.zeros((h, w), np.float32)
        if eight_bit is None:  # 8-bit frames stay 8-bit (their rounding is a quarter of a grey level of noise)
            eight_bit = bool(np.allclose(img * 255.0, np.rint(img * 255.0), atol=1e-3))
        out = np.clip(warp_to_reference(img, reg, k), 0.0, 1.0)
        data = np.rint(out * 255.0).astype(np.uint8) if eight_bit else np.rint(out * 65535.0).astype(np.uint16)
        ok, buf = cv2.imencode(".png", data, [cv2.IMWRITE_PNG_COMPRESSION, 3])
        if not ok:  # pragma: no cover - OpenCV failure
            raise RuntimeError("cv2.imencode failed to encode a PNG")
        atomic_write_bytes(folder / f"frame_{k:06d}.png", buf.tobytes())
        if progress is not None:
            progress(k + 1, len(source))
    atomic_write_text(record, key + "\n")
    return notes


def _read_grey(path: Path) -> np.ndarray | None:
    """A calibration image as grey levels in [0, 1] (None when it cannot be read)."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        return None
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    return img.astype(np.float32) / (65535.0 if img.dtype == np.uint16 else 255.0)


def register_inputs(inputs, *, settings: RunSettings, progress=None) -> tuple[CameraRegistration, ...]:
    """Register every camera of a loaded trial (``kinodigit.load_trial_inputs``) and prepare what the tracker reads.

    Parameters
    ----------
    inputs : TrialInputs
    settings : RunSettings
        Its ``registration`` section.
    progress : callable (stage, done, total), optional

    Returns
    -------
    tuple of CameraRegistration
        In camera order. A camera whose frames cannot be registered (too
        little still texture) is taken as still, with a note.
    """
    out = Path(inputs.folder) / "out" / REGISTERED_DIR
    result = []
    for c, src in enumerate(inputs.spec.cameras):
        path = frames_path(inputs.folder, src)
        if not settings.registration.enabled:
            result.append(CameraRegistration(src.name, None, False, path, "registration.enabled = false"))
            continue
        tag = f"{c:02d}-{src.name}"
        reference = Path(inputs.folder) / "calibration_images" / f"{src.name}.png"
        reference = reference if settings.registration.calibration_image and reference.is_file() else None
        key = _key(path, settings, reference)
        cache = out / f"{tag}.npz"
        reg = _load_registration(cache, key) if cache.is_file() else None
        screened = reg is not None and not np.isfinite(reg.frame_limit)
        if reg is None:
            cb = None if progress is None else (lambda d, t, name=src.name: progress(f"register {name}", d, t))
            try:
                ref_img = None if reference is None else _read_grey(reference)
                if ref_img is not None and ref_img.shape[::-1] != tuple(inputs.frame_sources[c].image_size):
                    ref_img = None  # another camera set-up: the frames' own reference
                reg = _screened(inputs.frame_sources[c], reference_image=ref_img, settings=settings.registration)
                screened = reg is not None
                if reg is None:  # the screen saw motion: every frame
                    reg = register_frames(inputs.frame_sources[c], reference_image=ref_img,
                                          settings=settings.registration, progress=cb)
            except ValueError as exc:
                msg = f"camera {src.name!r}: frames not registered ({exc}); taken as still"
                logger.warning("%s", msg)
                result.append(CameraRegistration(src.name, None, False, path, msg))
                continue
            out.mkdir(parents=True, exist_ok=True)
            _save_registration(cache, reg, key)
        if not reg.moving:
            result.append(CameraRegistration(src.name, reg, False, path, "no significant motion" + (
                f" in {SCREEN_FRAMES} frames spread over the trial (the rest not registered)" if screened else "")))
            continue
        cb = None if progress is None else (lambda d, t, name=src.name: progress(f"registered {name}", d, t))
        notes = _write_registered_frames(out / tag, out / f"{tag}.frames", inputs.frame_sources[c], reg, key,
                                         progress=cb)
        result.append(CameraRegistration(src.name, reg, True, out / tag, "; ".join(notes)))
    return tuple(result)


#: Frames of a camera registered first to see whether it moves at all (spread over the trial).
SCREEN_FRAMES = 12


class _Every:
    """Every ``step``-th frame of a frame source (``len`` and indexing), for the screen."""

    def __init__(self, frames, index):
        self.frames, self.index = frames, [int(i) for i in index]

    def __len__(self):
        return len(self.index)

    def __getitem__(self, k):
        return self.frames[self.index[k]]


def _screened(frames, *, reference_image, settings) -> Registration | None:
    """A still camera's registration from a screen of :data:`SCREEN_FRAMES` frames, or None where it moves.

    Registering every frame costs about as much as tracking. Scanner jitter
    and camera shake move every frame on its own, so frames spread over the
    trial show them as surely as all the frames do (each frame's own test,
    ``chi2`` against its limit, is the same); a slow drift shows between the
    first and the last. Only where the screen finds no significant motion is
    the camera taken as still without registering the rest (identity
    transforms); otherwise None, and every frame is registered. With a
    chosen ``reference_frame`` there is no screen.
    """
    T = len(frames)
    if settings.reference_frame != -1 or T <= 2 * SCREEN_FRAMES:
        return None
    index = np.unique(np.linspace(0, T - 1, SCREEN_FRAMES).round().astype(int))
    reg = register_frames(_Every(frames, index), reference_image=reference_image, settings=settings)
    if reg.moving:
        return None
    return identity_registration(T, image_size=frames.image_size, reference_frame=settings.reference_frame)


def registered_seeds(seeds, registrations) -> tuple[Seed, ...]:
    """The seeds of cameras whose registration is applied, mapped into the reference geometry (the tracker's frames)."""
    out = []
    for s in seeds:
        r = registrations[s.camera]
        if not r.applied:
            out.append(s)
            continue
        pts = np.full((r.registration.n_frames, 1, 2), np.nan)
        pts[s.frame, 0] = (s.x_px, s.y_px)
        q = register_points(pts, r.registration)[0][s.frame, 0]
        if not np.isfinite(q).all():  # the frame has no transform: the seed is kept where it was clicked
            out.append(s)
            continue
        out.append(dataclasses.replace(s, x_px=float(q[0]), y_px=float(q[1])))
    return tuple(out)


def to_frame_coordinates(xy_px, registrations) -> np.ndarray:
    """(C, T, K, 2) tracks of the tracker's frames mapped back into each camera's own frames."""
    xy = np.array(xy_px, dtype=float)
    for c, r in enumerate(registrations):
        if r.applied:
            xy[c] = unregister_points(xy[c], r.registration)
    return xy


def to_reference_coordinates(xy_px, sigma_px, registrations) -> tuple[np.ndarray, np.ndarray]:
    """(C, T, K, 2) frame points in each camera's reference geometry, and their (C, T, K) sigma, px.

    Where a camera's registration is applied the points go through
    :func:`vision.register_points` and their sigma becomes ``sqrt(trace /
    2)`` of the carried covariance (the sample's own plus the transform's);
    elsewhere they are as they are.
    """
    xy = np.array(xy_px, dtype=float)
    sigma = np.array(sigma_px, dtype=float)
    for c, r in enumerate(registrations):
        if r.applied:
            q, cov = register_points(xy[c], r.registration, sigma_px=np.nan_to_num(sigma[c], nan=0.0))
            xy[c] = q
            sigma[c] = np.where(np.isfinite(sigma[c]), np.sqrt(0.5 * np.trace(cov, axis1=-2, axis2=-1)), np.nan)
    return xy, sigma


def common_times(spec: TrialSpec, n_frames: int) -> np.ndarray:
    """The trial's common times, s: ``time_offset_s`` of the first camera ``+ j / fps`` over its span.

    With the first camera at the trial's frame rate these are its own
    exposures, ``n_frames`` of them.
    """
    fps0 = spec.camera_fps[0]
    span = (n_frames - 1) / fps0
    n = int(np.floor(span * spec.fps + 1e-9)) + 1
    return spec.time_offsets_s[0] + np.arange(n) / spec.fps


def align_in_time(xy_px, sigma_px, status, spec: TrialSpec, times_s):
    """Every camera's vouched-for samples at the common times (module docstring).

    Parameters
    ----------
    xy_px : (C, T, K, 2) float, px
    sigma_px, status : (C, T, K)
    spec : TrialSpec
        Each camera's ``time_offset_s`` and frame rate.
    times_s : (M,) float, s

    Returns
    -------
    xy : (C, M, K, 2) float, px
    sigma : (C, M, K) float, px
    status : (C, M, K) int8
        Samples that are not vouched for are left out before resampling; a
        resampled sample carries the least trustworthy status of the
        samples it was interpolated from. A synchronised trial's samples are
        returned as they are.
    """
    xy = np.asarray(xy_px, dtype=float)
    ok = vouched(status)
    xy = np.where(ok[..., None], xy, np.nan)
    if spec.synchronised and len(times_s) == xy.shape[1]:
        return xy, np.array(sigma_px, dtype=float), np.where(ok, status, np.int8(Status.MISSING)).astype(np.int8)
    C, _, K, _ = xy.shape
    M = len(times_s)
    out = np.full((C, M, K, 2), np.nan)
    out_sig = np.full((C, M, K), np.nan)
    out_st = np.full((C, M, K), int(Status.MISSING), dtype=np.int8)
    for c, (off, fps) in enumerate(zip(spec.time_offsets_s, spec.camera_fps)):
        r = resample(xy[c], (np.asarray(times_s) - off) * fps, sigma=np.nan_to_num(sigma_px[c], nan=0.0),
                     status=np.where(ok[c], status[c], np.int8(Status.MISSING)))
        out[c], out_sig[c], out_st[c] = r.values, r.sigma, r.status
    out_sig = np.where(np.isfinite(out).all(axis=-1), out_sig, np.nan)
    return out, out_sig, out_st


def estimate_trial_offsets(spec: TrialSpec, cameras, xy_px, status, settings: RunSettings) -> TimeOffsets:
    """The cameras' time offsets relative to the first from vouched-for samples (:func:`kinematics.estimate_time_offsets`)."""
    ok = vouched(status)
    tracks = [np.where(ok[c][..., None], xy_px[c], np.nan) for c in range(len(cameras))]
    return estimate_time_offsets(tracks, cameras, fps=spec.camera_fps, settings=settings.sync)


def alignment_summary(registrations, spec: TrialSpec, times_s) -> dict:
    """The ``alignment`` entry of ``summary.json``: each camera's registration and the clock."""
    return {
        "registration": {
            r.camera: {"applied": bool(r.applied), "note": r.note,
                       **(r.registration.summary() if r.registration is not None else {})}
            for r in registrations
        },
        "time": {
            "synchronised": bool(spec.synchronised),
            "time_offset_s": {c.name: float(c.time_offset_s) for c in spec.cameras},
            "fps": {c.name: f for c, f in zip(spec.cameras, spec.camera_fps)},
            "common_times": f"t_j = {spec.time_offsets_s[0]!r} + j / {float(spec.fps)!r} s, j = 0..{len(times_s) - 1}",
        },
    }
