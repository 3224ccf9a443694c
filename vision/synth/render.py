"""Rendering the athlete: shaded capsules, occlusion, markers, camera effects.

Intensities are float grey levels of the 8-bit scale (0-255) until
:func:`finish_image` quantises them; pixel ``(row i, col j)`` has its centre
at ``(x, y) = (j, i)``.

* **Body** (:func:`draw_body`): each :class:`~vision.synth.segments.Segment`
  is a shaded tapered capsule between the projected (distorted) ends of its
  axis, its radius in pixels ``fx * r / depth``; a z-buffer holding the
  capsule's front-surface depth resolves occlusion, and segments are drawn
  far to near so that anti-aliased edges blend over what is behind them.
* **Markers** (:mod:`.markers`): drawn after the segments, far to near, each
  centred exactly on its landmark's true distorted projection with exact
  area coverage. Segments the landmark is not attached to hide it where their
  surface is nearer than the landmark; its own segments never do.
* **Visibility** (:func:`marker_exposure`): the *exposure* of a marker is
  the share of its disk's area that shows in the finished drawing (hidden
  neither by nearer segments it is not attached to, nor by markers drawn
  over it, nor by the image border), computed from the very coverage values
  that are drawn; a landmark is *visible* when its exposure is at least
  :data:`VISIBLE_EXPOSURE` (one half).
* **Scanner** (:mod:`.scan`): where the settings ask for it, the drawing is
  resampled through the frame's similarity and exposed with its gain.
* **Camera effects** (:func:`finish_image`): gain (brightness drift), Gaussian
  blur, Gaussian noise, rounding to 8 or 16 bits. Frames are deterministic:
  each frame's noise comes from ``np.random.default_rng([seed, 1, camera,
  frame])``.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from calib import Camera, check_camera, project

from .body import LANDMARKS
from .markers import (
    NEAR_M,
    check_image,
    check_radius,
    marker_into,
    pixel_window,
    disk_coverage,
    draw_markers,
)
from .scan import apply_scan, scan_jitter
from .scene import SynthSettings, check_settings, control_points_m
from .segments import SEGMENTS, Segment, body_segments, segment_endpoints

__all__ = [
    "draw_body",
    "VISIBLE_EXPOSURE",
    "marker_exposure",
    "marker_radii_px",
    "finish_image",
    "frame_gain",
    "render_frame",
    "render_calibration_image",
]

#: A landmark is visible when at least this share of its marker's area shows.
VISIBLE_EXPOSURE = 0.5
_STREAM_FRAME, _STREAM_CALIBRATION = 1, 2


def _segment_grey(seg: Segment) -> float:
    if seg.name == "head":
        return 165.0
    if seg.name.startswith("l_") and "torso" not in seg.name:
        return 115.0
    if seg.name.startswith("r_") and "torso" not in seg.name:
        return 150.0
    return 135.0


class _Capsule:
    """A segment's projected geometry in one camera (internal helper)."""

    __slots__ = ("pa", "pb", "ra", "rb", "za", "zb", "ra_m", "rb_m", "grey", "attached", "box", "ok")

    def __init__(self, ends_cam, ends_px, seg: Segment, camera: Camera):
        self.za, self.zb = float(ends_cam[0, 2]), float(ends_cam[1, 2])
        self.ok = self.za > NEAR_M and self.zb > NEAR_M
        p = ends_px
        self.pa, self.pb = p[0], p[1]
        f = camera.fx_px
        self.ra_m, self.rb_m = seg.radius_a_m, seg.radius_b_m
        self.ra = f * seg.radius_a_m / self.za if self.ok else 0.0
        self.rb = f * seg.radius_b_m / self.zb if self.ok else 0.0
        self.grey = _segment_grey(seg)
        self.attached = seg.attached
        self.ok = self.ok and bool(np.all(np.isfinite(p)))
        if self.ok:
            r = max(self.ra, self.rb) + 1.0
            self.box = (
                min(self.pa[0], self.pb[0]) - r,
                min(self.pa[1], self.pb[1]) - r,
                max(self.pa[0], self.pb[0]) + r,
                max(self.pa[1], self.pb[1]) + r,
            )
        else:
            self.box = (0.0, 0.0, -1.0, -1.0)

    def overlaps(self, x0, y0, x1, y1) -> bool:
        b = self.box
        return self.ok and b[0] <= x1 and b[2] >= x0 and b[1] <= y1 and b[3] >= y0

    def field(self, X, Y):
        """Coverage (anti-aliased), front-surface depth (m) and ``sqrt(1 - rho^2)`` at pixels."""
        d = self.pb - self.pa
        L2 = float(d @ d)
        if L2 > 1e-12:
            t = np.clip(((X - self.pa[0]) * d[0] + (Y - self.pa[1]) * d[1]) / L2, 0.0, 1.0)
        else:
            t = np.zeros(np.broadcast(X, Y).shape)
        cx = self.pa[0] + t * d[0]
        cy = self.pa[1] + t * d[1]
        dist = np.hypot(X - cx, Y - cy)
        r = self.ra + t * (self.rb - self.ra)
        alpha = np.clip(r - dist + 0.5, 0.0, 1.0)
        cosang = np.sqrt(np.clip(1.0 - (dist / np.maximum(r, 1e-9)) ** 2, 0.0, 1.0))
        depth = self.za + t * (self.zb - self.za) - (self.ra_m + t * (self.rb_m - self.ra_m)) * cosang
        return alpha, depth, cosang


def _capsules(positions_m, camera: Camera, segments) -> list[_Capsule]:
    if not isinstance(segments, (tuple, list)) or not all(isinstance(g, Segment) for g in segments):
        raise TypeError("segments: expected a tuple of vision.synth.Segment")
    if not segments:
        return []
    ends = segment_endpoints(positions_m[None], segments=segments)[0]
    ends_cam = ends @ camera.R.T + camera.t
    ends_px = project(ends, camera)
    return [_Capsule(ends_cam[s], ends_px[s], seg, camera) for s, seg in enumerate(segments)]


def _landmark_geometry(positions_m, camera: Camera, marker_radius_m: float):
    q = project(positions_m, camera)
    z = (positions_m @ camera.R.T + camera.t)[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(z > NEAR_M, camera.fx_px * marker_radius_m / z, 0.0)
    ok = (z > NEAR_M) & np.all(np.isfinite(q), axis=1)
    order = np.argsort(-np.where(ok, z, np.inf), kind="stable")  # far to near
    return q, z, r, ok, order


def _check_positions(positions_m) -> np.ndarray:
    x = np.asarray(positions_m, dtype=float)
    if x.shape != (len(LANDMARKS), 3):
        raise ValueError(f"positions_m: expected shape ({len(LANDMARKS)}, 3) (one frame), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("positions_m: expected finite positions (m)")
    return x


def marker_radii_px(positions_m, camera: Camera, *, marker_radius_m: float) -> np.ndarray:
    """Radius in pixels of each landmark's marker (``fx * marker_radius_m / depth``).

    Parameters
    ----------
    positions_m : (..., K, 3) float, m
    camera : calib.Camera
    marker_radius_m : float, m

    Returns
    -------
    (..., K) float, px
        NaN for points behind the camera.
    """
    camera = check_camera(camera)
    r_m = check_radius(marker_radius_m)
    x = np.asarray(positions_m, dtype=float)
    z = (x @ camera.R.T + camera.t)[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(z > NEAR_M, camera.fx_px * r_m / z, np.nan)


def _check_markers(markers, K: int) -> np.ndarray:
    draw = np.zeros(K, dtype=bool)
    if markers is None:
        draw[:] = True
        return draw
    idx = np.asarray(markers)
    if idx.dtype == bool:
        if idx.shape != (K,):
            raise ValueError(
                f"markers: expected {K} booleans or a list of landmark indices, got shape {idx.shape}"
            )
        return idx.copy()
    if idx.ndim != 1 or (idx.size and not np.issubdtype(idx.dtype, np.integer)):
        raise ValueError("markers: expected a list of landmark indices")
    if idx.size and (idx.min() < 0 or idx.max() >= K):
        raise ValueError(f"markers: expected landmark indices in [0, {K}), got {idx.tolist()}")
    draw[idx] = True
    return draw


def _markers_pass(out, q, z, r, ok, order, caps, size, draw) -> np.ndarray:
    """Draw the markers far to near into ``out`` (if given); return their exposure.

    The exposure of marker ``k`` is the share of its disk's area that shows
    in the result: ``sum(cov_k * show_k * prod_j (1 - cov_j * show_j)) / (pi
    r_k^2)`` over its pixels, ``j`` running over the markers drawn after it,
    ``cov`` the exact area coverage and ``show`` the part not hidden by
    segments.
    """
    exposure = np.where(draw, 0.0, np.nan)
    drawn = []  # (k, window, weight)
    for k in order:
        if not (draw[k] and ok[k]):
            continue
        win = pixel_window(q[k, 0], q[k, 1], r[k] + 1.0, size)
        x0, y0, nx, ny = win
        if nx <= 0 or ny <= 0:
            continue
        occ = np.zeros((ny, nx))
        X = np.arange(x0, x0 + nx, dtype=float)[None, :]
        Y = np.arange(y0, y0 + ny, dtype=float)[:, None]
        for cap in caps:
            if k in cap.attached or not cap.overlaps(x0, y0, x0 + nx, y0 + ny):
                continue
            alpha, depth, _ = cap.field(X, Y)
            occ = np.maximum(occ, np.where(depth < z[k], alpha, 0.0))
        if out is not None:
            cov = marker_into(out, q[k], r[k], size, occ=occ)
        else:
            cov = disk_coverage(q[k], r[k], win)
        weight = cov * (1.0 - occ)
        drawn.append((k, win, weight))
    for n, (k, (x0, y0, nx, ny), weight) in enumerate(drawn):
        seen = weight.copy()
        for _, (a0, b0, mx, my), wj in drawn[n + 1 :]:  # the markers drawn over it
            ix0, ix1 = max(x0, a0), min(x0 + nx, a0 + mx)
            iy0, iy1 = max(y0, b0), min(y0 + ny, b0 + my)
            if ix0 < ix1 and iy0 < iy1:
                over = wj[iy0 - b0 : iy1 - b0, ix0 - a0 : ix1 - a0]
                seen[iy0 - y0 : iy1 - y0, ix0 - x0 : ix1 - x0] *= 1.0 - over
        exposure[k] = float(seen.sum()) / (math.pi * r[k] ** 2)
    return np.clip(exposure, 0.0, 1.0)


def marker_exposure(
    positions_m, camera: Camera, *, marker_radius_m: float, segments=SEGMENTS, markers=None
) -> np.ndarray:
    """How much of each landmark's marker a camera sees (geometry only).

    Parameters
    ----------
    positions_m : (K, 3) float, m
        One frame of landmarks (K = 23).
    camera : calib.Camera
    marker_radius_m : float, m
    segments : tuple of Segment
    markers : sequence of int or (K,) bool, optional
        The landmarks that carry a marker (all if not given).

    Returns
    -------
    (K,) float
        The share of each marker's disk area that shows in the image drawn
        by :func:`draw_body`: 1 for a marker fully in view, 0 for one
        hidden by nearer segments it is not attached to, by markers drawn
        over it, or outside the image (pixels outside the image do not
        count); NaN for landmarks without a marker. A landmark is
        *visible* when its exposure is at least :data:`VISIBLE_EXPOSURE`.
    """
    camera = check_camera(camera)
    x = _check_positions(positions_m)
    r_m = check_radius(marker_radius_m)
    draw = _check_markers(markers, len(x))
    q, z, r, ok, order = _landmark_geometry(x, camera, r_m)
    return _markers_pass(None, q, z, r, ok, order, _capsules(x, camera, segments), camera.image_size, draw)


def draw_body(image, positions_m, camera: Camera, *, marker_radius_m: float, segments=SEGMENTS, markers=None):
    """Draw the athlete (shaded capsules) and its landmark markers.

    Parameters
    ----------
    image : (H, W) float
        What is behind the body (e.g. :func:`render_background`); not modified.
    positions_m : (K, 3) float, m
        One frame of landmarks.
    camera : calib.Camera
    marker_radius_m : float, m
    segments : tuple of Segment
    markers : sequence of int or (K,) bool, optional
        The landmarks that carry a marker (all if not given).

    Returns
    -------
    image : (H, W) float32, grey levels
    exposure : (K,) float
        As :func:`marker_exposure`, computed from the very coverage that is
        drawn.
    """
    camera = check_camera(camera)
    out = np.array(check_image(image, camera), dtype=np.float32, copy=True)
    x = _check_positions(positions_m)
    r_m = check_radius(marker_radius_m)
    draw = _check_markers(markers, len(x))
    w, h = camera.image_size
    caps = _capsules(x, camera, segments)
    zbuf = np.full((h, w), np.inf, dtype=np.float64)
    light = np.array([-0.45, -0.6])  # towards the light, in the image plane
    for cap in sorted((c for c in caps if c.ok), key=lambda c: -(c.za + c.zb)):
        b = cap.box
        x0, y0 = max(int(math.floor(b[0])), 0), max(int(math.floor(b[1])), 0)
        x1, y1 = min(int(math.ceil(b[2])) + 1, w), min(int(math.ceil(b[3])) + 1, h)
        if x1 <= x0 or y1 <= y0:
            continue
        X = np.arange(x0, x1, dtype=float)[None, :]
        Y = np.arange(y0, y1, dtype=float)[:, None]
        alpha, depth, cosang = cap.field(X, Y)
        zb = zbuf[y0:y1, x0:x1]
        paint = (alpha > 0) & (depth < zb)
        if not paint.any():
            continue
        # Shading of a cylinder lit from the upper left.
        d = cap.pb - cap.pa
        n = math.hypot(d[0], d[1])
        side = (np.array([-d[1], d[0]]) / n) if n > 1e-9 else np.array([0.0, 0.0])
        across = ((X - cap.pa[0]) * side[0] + (Y - cap.pa[1]) * side[1]) / max(cap.ra, cap.rb, 1e-9)
        across = np.clip(across, -1.0, 1.0)
        shade = cap.grey * (0.45 + 0.4 * cosang + 0.15 * across * float(side @ light))
        box = out[y0:y1, x0:x1]
        a = np.where(paint, alpha, 0.0)
        box[...] = box + a * (shade - box)
        zb[paint] = depth[paint]
    q, z, r, ok, order = _landmark_geometry(x, camera, r_m)
    exposure = _markers_pass(out, q, z, r, ok, order, caps, (w, h), draw)
    return out, exposure


# --- camera effects ----------------------------------------------------------------
def frame_gain(time_s: float, settings: SynthSettings) -> float:
    """Image gain at a time: ``1 + brightness_drift * (time_s / duration_s - 1/2)``.

    Examples
    --------
    >>> frame_gain(0.0, SynthSettings(brightness_drift=0.1))
    0.95
    """
    settings = check_settings(settings)
    return 1.0 + settings.brightness_drift * (float(time_s) / settings.duration_s - 0.5)


def finish_image(image, *, settings: SynthSettings, gain: float = 1.0, rng=None) -> np.ndarray:
    """Apply gain, blur and noise, and quantise.

    Parameters
    ----------
    image : (H, W) float, grey levels (8-bit scale)
        Not modified.
    settings : SynthSettings
        ``blur_sigma_px``, ``noise_sigma`` and ``bit_depth`` are used.
    gain : float
        Multiplies the grey levels (see :func:`frame_gain`).
    rng : numpy.random.Generator, optional
        Source of the noise; required when ``settings.noise_sigma > 0``.

    Returns
    -------
    (H, W) uint8 or uint16
        ``round(255 * v)`` or ``round(65535 * v)`` of the relative grey level
        ``v``, clipped to the range.
    """
    settings = check_settings(settings)
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 2:
        raise ValueError(f"image: expected a 2-D grey image, got shape {img.shape}")
    img = img * np.float32(gain)
    if settings.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), settings.blur_sigma_px, borderType=cv2.BORDER_REFLECT)
    if settings.noise_sigma > 0:
        if not isinstance(rng, np.random.Generator):
            raise TypeError("rng: expected a numpy.random.Generator when noise_sigma > 0")
        img = img + rng.standard_normal(img.shape, dtype=np.float32) * np.float32(settings.noise_sigma)
    if settings.bit_depth == 8:
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)
    return np.clip(np.rint(img * np.float32(257.0)), 0, 65535).astype(np.uint16)


def render_frame(
    positions_m,
    camera: Camera,
    settings: SynthSettings,
    *,
    background,
    frame_index: int,
    camera_index: int,
) -> tuple[np.ndarray, np.ndarray]:
    """One finished frame of one camera.

    Parameters
    ----------
    positions_m : (K, 3) float, m
        The landmarks at this frame.
    camera : calib.Camera
    settings : SynthSettings
    background : (H, W) float
        :func:`render_background` of this camera.
    frame_index : int
        0-based frame number (sets the time ``frame_index / fps`` for the
        gain, the noise stream and the scanner look).
    camera_index : int
        Position of the camera in the trial (sets the noise stream).

    Returns
    -------
    image : (H, W) uint8 or uint16
        With the scanner look (:mod:`.scan`) where the settings ask for it:
        the drawing resampled through the frame's similarity and its gain
        times the frame's exposure.
    exposure : (K,) float
        Share of each marker that shows (:func:`marker_exposure`, in the
        camera's own geometry); visible where ``exposure >= VISIBLE_EXPOSURE``.
    """
    settings = check_settings(settings)
    for name, v in (("frame_index", frame_index), ("camera_index", camera_index)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"{name}: expected a non-negative int, got {v!r}")
    img, exposure = draw_body(background, positions_m, camera, marker_radius_m=settings.marker_radius_m,
                              segments=body_segments(settings.limb_girth))
    jitter = scan_jitter(settings, camera_index=int(camera_index), frame_index=int(frame_index))
    img = apply_scan(img, jitter)
    rng = np.random.default_rng([settings.seed, _STREAM_FRAME, int(camera_index), int(frame_index)])
    gain = frame_gain(frame_index / settings.fps, settings) * jitter.exposure
    return finish_image(img, settings=settings, gain=gain, rng=rng), exposure


def render_calibration_image(
    camera: Camera, settings: SynthSettings, *, background, camera_index: int
) -> tuple[np.ndarray, np.ndarray]:
    """The calibration image of one camera: the control points as markers.

    Parameters
    ----------
    camera : calib.Camera
    settings : SynthSettings
    background : (H, W) float
        :func:`render_background` of this camera (shows the circle).
    camera_index : int

    Returns
    -------
    image : (H, W) uint8 or uint16
        No athlete; gain 1.
    points_px : (P, 2) float, px
        True distorted projections of :func:`~vision.synth.scene.control_points_m`.
    """
    camera = check_camera(camera)
    settings = check_settings(settings)
    check_image(background, camera, "background")
    pts = control_points_m()
    out = draw_markers(background, pts, camera, marker_radius_m=settings.marker_radius_m)
    q = project(pts, camera)
    rng = np.random.default_rng([settings.seed, _STREAM_CALIBRATION, int(camera_index)])
    return finish_image(out, settings=settings, gain=1.0, rng=rng), q
