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
* **Looks** (``SynthSettings``' look fields, ``docs/synth-looks.md``):
  :func:`render_frame` draws the markers in their kinds
  (:func:`~vision.synth.marker_styles`), the clothing
  (:func:`~vision.synth.clothing_albedo`), the motion over the exposure
  (:func:`~vision.synth.subframe_positions`: the mean of the sub-frames'
  drawings and exposures) and the light (:func:`~vision.synth.illumination`);
  :func:`finish_image` the contrast, the grain and the JPEG round trip.
* **Markerless visibility** (:func:`feature_exposure`): without markers, the
  *exposure* of a landmark is, of the part of the disk of radius
  ``marker_radius_m`` around its projection that the landmark's *own*
  segments cover (at least half of a pixel), the share where the
  front-most surface is one of them (pixels outside the image do not
  show); and 0 if its own segments hide the point itself: on the ray to it,
  their front surface lies more than ``d + 2 cm`` in front of it (``d`` how
  deep the landmark lies inside them, 0 for a point on or outside their
  surface). Its own segments are those built
  from it with a weight of at least one half at one end (the limbs either
  side of a joint, the torso half of a hip or shoulder, head and neck for
  chin and vertex) and those whose surface comes within 2 cm of the
  nearest surface to it (the torso halves for the navel, the shoulder
  girdle for the suprasternale). So a joint centre is visible where the
  limb around it shows, a skin point where the side of the body it lies on
  faces the camera, and a point on the outline (the vertex seen from the
  side) counts the body part inside the outline only.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from calib import Camera, check_camera, project

from .body import LANDMARKS
from .clothing import clothing_albedo
from .film import add_grain, apply_contrast, illumination
from .compression import jpeg_roundtrip
from .markers import (
    NEAR_M,
    MarkerStyle,
    check_image,
    check_radius,
    marker_into,
    marker_styles,
    pixel_window,
    disk_coverage,
    draw_markers,
)
from .motionblur import subframe_positions
from .scan import apply_scan, scan_jitter
from .scene import SynthSettings, check_settings, control_points_m
from .segments import SEGMENTS, Segment, body_segments, segment_endpoints

__all__ = [
    "draw_body",
    "VISIBLE_EXPOSURE",
    "marker_exposure",
    "feature_exposure",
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

    def axis(self, X, Y):
        """Nearest point of the projected axis: parameter ``t`` (0 at a, 1 at b), offset ``(X, Y) - it`` and radius (px)."""
        d = self.pb - self.pa
        L2 = float(d @ d)
        if L2 > 1e-12:
            t = np.clip(((X - self.pa[0]) * d[0] + (Y - self.pa[1]) * d[1]) / L2, 0.0, 1.0)
        else:
            t = np.zeros(np.broadcast(X, Y).shape)
        cx = self.pa[0] + t * d[0]
        cy = self.pa[1] + t * d[1]
        return t, X - cx, Y - cy, self.ra + t * (self.rb - self.ra)

    def field(self, X, Y):
        """Coverage (anti-aliased), front-surface depth (m) and ``sqrt(1 - rho^2)`` at pixels."""
        t, ox, oy, r = self.axis(X, Y)
        dist = np.hypot(ox, oy)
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
    if idx.size == 0:  # no markers at all
        return draw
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


def _check_styles(styles, K: int):
    if styles is None:
        return None
    styles = tuple(styles)
    if len(styles) != K or not all(isinstance(v, MarkerStyle) for v in styles):
        raise TypeError(f"styles: expected {K} vision.synth.MarkerStyle (one per landmark) or None")
    return styles


def _styled_radii(r, styles):
    return r if styles is None else r * np.array([v.radius_factor for v in styles])


def _markers_pass(out, q, z, r, ok, order, caps, size, draw, styles=None) -> np.ndarray:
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
            cov = marker_into(out, q[k], r[k], size, occ=occ, style=None if styles is None else styles[k])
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
    positions_m, camera: Camera, *, marker_radius_m: float, segments=SEGMENTS, markers=None, styles=None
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
    styles : sequence of K MarkerStyle, optional
        Each marker's style (:func:`~vision.synth.marker_styles`; its
        radius factor counts here).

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
    styles = _check_styles(styles, len(x))
    q, z, r, ok, order = _landmark_geometry(x, camera, r_m)
    r = _styled_radii(r, styles)
    return _markers_pass(None, q, z, r, ok, order, _capsules(x, camera, segments), camera.image_size, draw,
                         styles)


def _own_segments(x, segments):
    """Each landmark's own segments (index sets) and depth tolerance (m); see the module docstring."""
    weight = np.zeros((len(segments), len(x)))
    for s, seg in enumerate(segments):
        for pairs in (seg.a, seg.b):
            w = np.zeros(len(x))
            for k, wk in pairs:
                w[k] += wk
            weight[s] = np.maximum(weight[s], w)
    own, tol = [], np.zeros(len(x))
    if not segments:
        return [set() for _ in x], tol
    ends = segment_endpoints(x[None], segments=tuple(segments))[0]
    a, d = ends[:, 0], ends[:, 1] - ends[:, 0]
    ra = np.array([g.radius_a_m for g in segments])
    rb = np.array([g.radius_b_m for g in segments])
    for k in range(len(x)):
        t = np.clip(np.einsum("sd,sd->s", x[k] - a, d) / np.maximum(np.einsum("sd,sd->s", d, d), 1e-12), 0.0, 1.0)
        gap = np.linalg.norm(x[k] - (a + t[:, None] * d), axis=1) - (ra + t * (rb - ra))
        mine = np.flatnonzero((weight[:, k] >= 0.5) | (gap <= gap.min() + 0.02))
        own.append(set(mine.tolist()))
        tol[k] = max(0.0, -float(gap[mine].min())) + 0.02
    return own, tol


def feature_exposure(positions_m, camera: Camera, *, marker_radius_m: float, segments=SEGMENTS) -> np.ndarray:
    """How much of each landmark's own surface around it a camera sees (markerless visibility).

    Parameters
    ----------
    positions_m : (K, 3) float, m
        One frame of landmarks (K = 23).
    camera : calib.Camera
    marker_radius_m : float, m
        Radius of the disk around each landmark that is looked at.
    segments : tuple of Segment

    Returns
    -------
    (K,) float
        Of the part of the disk (radius ``fx * marker_radius_m / depth``
        about the landmark's projection) that the landmark's own segments
        cover, the share where one of them is the front-most surface
        (pixels outside the image do not show); 0 where its own segments do
        not cover the disk or hide the point itself (more than ``d + 2 cm``
        in front of it: module docstring). Visible when at least
        :data:`VISIBLE_EXPOSURE`.

    Examples
    --------
    >>> from vision.synth import SynthSettings, build_cameras, body_positions
    >>> cam = build_cameras(SynthSettings())[0]
    >>> e = feature_exposure(body_positions(0.6)[0], cam, marker_radius_m=0.04)
    >>> e.shape, bool(0.5 < np.mean(e >= VISIBLE_EXPOSURE) < 1.0)
    ((23,), True)
    """
    camera = check_camera(camera)
    x = _check_positions(positions_m)
    r_m = check_radius(marker_radius_m)
    q, z, r, ok, _ = _landmark_geometry(x, camera, r_m)
    caps = _capsules(x, camera, segments)
    own, tol = _own_segments(x, segments)
    w, h = camera.image_size
    exposure = np.zeros(len(x))
    for k in np.flatnonzero(ok):
        x0, y0 = int(math.floor(q[k, 0] - r[k] - 1.0)), int(math.floor(q[k, 1] - r[k] - 1.0))
        n = int(math.ceil(2.0 * r[k] + 2.0)) + 2
        X = np.arange(x0, x0 + n, dtype=float)[None, :]
        Y = np.arange(y0, y0 + n, dtype=float)[:, None]
        front = np.full((n, n), np.inf)
        mine = np.zeros((n, n), dtype=bool)
        covered = np.zeros((n, n), dtype=bool)
        for s, cap in enumerate(caps):
            if not cap.overlaps(x0, y0, x0 + n, y0 + n):
                continue
            alpha, depth, _ = cap.field(X, Y)
            nearer = (alpha >= 0.5) & (depth < front)
            front = np.where(nearer, depth, front)
            mine = np.where(nearer, s in own[k], mine)
            if s in own[k]:
                covered |= alpha >= 0.5
        inside = (X >= 0) & (X < w) & (Y >= 0) & (Y < h)
        disk = disk_coverage(q[k], r[k], (x0, y0, n, n))
        area = float((disk * covered).sum())
        hidden = False  # by its own segments, on the ray to the landmark itself
        for s in own[k]:
            if caps[s].ok:
                alpha, depth, _ = caps[s].field(np.array(q[k, 0]), np.array(q[k, 1]))
                hidden = hidden or bool(alpha >= 0.5 and depth < z[k] - tol[k])
        if area > 0 and not hidden:
            exposure[k] = float((disk * (mine & inside)).sum()) / area
    return np.clip(exposure, 0.0, 1.0)


def draw_body(image, positions_m, camera: Camera, *, marker_radius_m: float, segments=SEGMENTS, markers=None,
              styles=None, albedo=None):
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
    styles : sequence of K MarkerStyle, optional
        Each marker's kind, size and contrast (default: today's rings).
    albedo : callable, optional
        ``albedo(s, t, ox, oy, r_px)`` -> grey levels of segment ``s`` at its
        pixels (:func:`~vision.synth.clothing_albedo`), shaded like the
        default uniform grey of each segment.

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
    styles = _check_styles(styles, len(x))
    if albedo is not None and not callable(albedo):
        raise TypeError(f"albedo: expected a callable or None, got {type(albedo).__name__}")
    w, h = camera.image_size
    caps = _capsules(x, camera, segments)
    zbuf = np.full((h, w), np.inf, dtype=np.float64)
    light = np.array([-0.45, -0.6])  # towards the light, in the image plane
    for s, cap in sorted(((s, c) for s, c in enumerate(caps) if c.ok), key=lambda sc: -(sc[1].za + sc[1].zb)):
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
        grey = cap.grey if albedo is None else albedo(s, *cap.axis(X, Y))
        shade = grey * (0.45 + 0.4 * cosang + 0.15 * across * float(side @ light))
        box = out[y0:y1, x0:x1]
        a = np.where(paint, alpha, 0.0)
        box[...] = box + a * (shade - box)
        zb[paint] = depth[paint]
    q, z, r, ok, order = _landmark_geometry(x, camera, r_m)
    r = _styled_radii(r, styles)
    exposure = _markers_pass(out, q, z, r, ok, order, caps, (w, h), draw, styles)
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
        ``contrast`` (before the blur), ``blur_sigma_px``, ``noise_sigma``,
        ``grain`` (after the noise), ``bit_depth`` and ``jpeg_quality`` (the
        JPEG round trip of the result) are used.
    gain : float or (H, W) float
        Multiplies the grey levels (see :func:`frame_gain`,
        :func:`~vision.synth.illumination`).
    rng : numpy.random.Generator, optional
        Source of the noise and the grain; required when
        ``settings.noise_sigma > 0`` or ``settings.grain > 0``.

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
    img = apply_contrast(img, settings.contrast)
    if settings.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), settings.blur_sigma_px, borderType=cv2.BORDER_REFLECT)
    if settings.noise_sigma > 0:
        if not isinstance(rng, np.random.Generator):
            raise TypeError("rng: expected a numpy.random.Generator when noise_sigma > 0")
        img = img + rng.standard_normal(img.shape, dtype=np.float32) * np.float32(settings.noise_sigma)
    img = add_grain(img, settings.grain, rng)
    if settings.bit_depth == 8:
        return jpeg_roundtrip(np.clip(np.rint(img), 0, 255).astype(np.uint8), settings.jpeg_quality)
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
        gain, the noise stream, the motion over the exposure and the scanner look).
    camera_index : int
        Position of the camera in the trial (sets the noise stream).

    Returns
    -------
    image : (H, W) uint8 or uint16
        With the scanner look (:mod:`.scan`) where the settings ask for it:
        the drawing resampled through the frame's similarity and its gain
        times the frame's exposure.
    exposure : (K,) float
        Share of each marker that shows (:func:`marker_exposure`, in the camera's own geometry; in a
        markerless look :func:`feature_exposure`; the mean over the
        sub-frames of an exposure); visible where ``exposure >=
        VISIBLE_EXPOSURE``.

    Notes
    -----
    The look fields of ``settings`` apply (module docstring); with their
    defaults the frame is the original look, bit for bit.
    """
    settings = check_settings(settings)
    for name, v in (("frame_index", frame_index), ("camera_index", camera_index)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"{name}: expected a non-negative int, got {v!r}")
    time_s = frame_index / settings.fps + settings.offsets_s[int(camera_index)] if camera_index < settings.n_cameras \
        else frame_index / settings.fps  # this camera's own exposure time (time_offsets_s)
    img, exposure = _draw_look(background, positions_m, camera, settings, time_s=time_s)
    jitter = scan_jitter(settings, camera_index=int(camera_index), frame_index=int(frame_index))
    img = apply_scan(img, jitter)
    rng = np.random.default_rng([settings.seed, _STREAM_FRAME, int(camera_index), int(frame_index)])
    gain = (frame_gain(frame_index / settings.fps, settings)
            * illumination(settings, camera_index, frame_index=frame_index) * jitter.exposure)
    return finish_image(img, settings=settings, gain=gain, rng=rng), exposure


def _draw_look(background, positions_m, camera: Camera, settings: SynthSettings, *, time_s: float):
    """:func:`draw_body` in the settings' look: marker kinds or none, clothing, the mean over the exposure."""
    s = settings
    segments = body_segments(s.limb_girth)
    styles = None
    if s.marker_kinds_vary or s.marker_kind != "ring":
        styles = marker_styles(len(LANDMARKS), kind=s.marker_kind, vary=s.marker_kinds_vary, seed=s.seed)
    image = exposure = None
    subframes = subframe_positions(positions_m, camera, s, time_s=time_s)
    for x in subframes:
        albedo = clothing_albedo(s.clothing, x, camera, segments=segments, seed=s.seed)
        img, e = draw_body(background, x, camera, marker_radius_m=s.marker_radius_m, segments=segments,
                           markers=None if s.markers else (), styles=styles, albedo=albedo)
        if not s.markers:
            e = feature_exposure(x, camera, marker_radius_m=s.marker_radius_m, segments=segments)
        image, exposure = (img, e) if image is None else (image + img, exposure + e)
    if len(subframes) == 1:
        return image, exposure
    return image / np.float32(len(subframes)), exposure / len(subframes)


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
        No athlete; gain 1 (times the ``lighting`` map, no flicker).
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
    return finish_image(out, settings=settings, gain=illumination(settings, camera_index), rng=rng), q
