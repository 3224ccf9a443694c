"""Exact sub-pixel markers: disks drawn with their exact pixel-area coverage.

Pixel ``(row i, col j)`` covers ``x in [j - 0.5, j + 0.5]``, ``y in [i - 0.5,
i + 0.5]`` (its centre is ``(x, y) = (j, i)``). A marker is a bright inner
disk (:data:`MARKER_INNER_FRACTION` of the radius) in a dark ring; each pixel
takes each disk's colour in proportion to the exact area of the pixel that
the disk covers (:func:`disk_coverage`, closed form). The intensity centroid
of a marker over a flat background is therefore its centre up to the
difference between a pixel's area integral and its centre sample (measured
over random sub-pixel centres: below 5e-3 px for radii from 3 px, below
1.5e-3 px from 10 px, the default markers' size; the rounding of float32
images included).

A marker is a camera-facing disk of radius ``fx * marker_radius_m / depth``
centred exactly on the true distorted projection of its point
(``calib.project``), not the image of a sphere (a projected sphere's image is
not centred on the projection of its centre).

Kinds (:data:`MARKER_KINDS`, each point-symmetric about the centre, so the
centroid property holds for all): ``"ring"`` (above), ``"disc"`` (a solid
disk of :data:`MARKER_DISC`), ``"dark"`` (a solid disk of
:data:`MARKER_DARK`, for light clothing) and ``"retro"`` (a saturated disk
of :data:`MARKER_RETRO` plus a bloom: a Gaussian glow of peak
:data:`RETRO_BLOOM` grey levels and sigma ``RETRO_BLOOM_SIGMA * r + 0.8``
px, integrated exactly over each pixel and scaled by the share of the dot
that shows). A marker of contrast ``c < 1`` is drawn with opacity ``c``.
:func:`marker_styles` draws a kind, size and contrast per landmark.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import erf

from calib import Camera, check_camera, project

__all__ = [
    "MARKER_BRIGHT",
    "MARKER_RING",
    "MARKER_INNER_FRACTION",
    "MARKER_KINDS",
    "MARKER_DISC",
    "MARKER_DARK",
    "MARKER_RETRO",
    "RETRO_BLOOM",
    "RETRO_BLOOM_SIGMA",
    "MarkerStyle",
    "marker_styles",
    "disk_coverage",
    "draw_marker",
    "draw_markers",
]

#: Grey level of a marker's inner disk (8-bit scale).
MARKER_BRIGHT = 230.0
#: Grey level of a marker's ring.
MARKER_RING = 25.0
#: Radius of the inner bright disk as a fraction of the marker radius.
MARKER_INNER_FRACTION = 0.55
#: Nearest depth in front of a camera at which a point is drawn, m.
NEAR_M = 0.05
#: The kinds of marker (``SynthSettings.marker_kind``).
MARKER_KINDS = ("ring", "disc", "retro", "dark")
#: Grey level of a solid bright disc marker.
MARKER_DISC = 235.0
#: Grey level of a dark disc marker.
MARKER_DARK = 30.0
#: Grey level of a retro-reflective dot (saturated; the bloom adds to it).
MARKER_RETRO = 255.0
#: Peak grey levels the bloom of a fully visible retro dot adds at its centre.
RETRO_BLOOM = 80.0
#: Sigma of the bloom as a multiple of the dot's radius (plus 0.8 px).
RETRO_BLOOM_SIGMA = 1.2
_KIND_GREY = {"disc": MARKER_DISC, "dark": MARKER_DARK, "retro": MARKER_RETRO}
_STREAM_STYLES = 6
_VARY_RADIUS = (0.6, 1.5)
_VARY_RETRO_RADIUS = (0.3, 0.5)
_VARY_CONTRAST = (0.45, 1.0)


@dataclass(frozen=True)
class MarkerStyle:
    """How one landmark's marker looks.

    Parameters
    ----------
    kind : str
        One of :data:`MARKER_KINDS`.
    radius_factor : float
        Factor on ``marker_radius_m``.
    contrast : float
        Opacity of the marker over what is behind it, in ``(0, 1]``.
    """

    kind: str = "ring"
    radius_factor: float = 1.0
    contrast: float = 1.0

    def __post_init__(self):
        if self.kind not in MARKER_KINDS:
            raise ValueError(f"kind: expected one of {', '.join(MARKER_KINDS)}, got {self.kind!r}")
        if not (math.isfinite(self.radius_factor) and self.radius_factor > 0):
            raise ValueError(f"radius_factor: expected a positive factor, got {self.radius_factor!r}")
        if not 0.0 < self.contrast <= 1.0:
            raise ValueError(f"contrast: expected an opacity in (0, 1], got {self.contrast!r}")


def marker_styles(n: int, *, kind: str = "ring", vary: bool = False, seed: int = 0) -> tuple[MarkerStyle, ...]:
    """The style of each of ``n`` landmarks' markers.

    Parameters
    ----------
    n : int
        Number of landmarks.
    kind : str
        The kind of every marker when ``vary`` is False.
    vary : bool
        Draw a kind (uniformly among :data:`MARKER_KINDS`), a radius factor
        (log-uniform in [0.6, 1.5]; [0.3, 0.5] for retro dots, which are
        small) and a contrast (uniform in [0.45, 1]) per landmark.
    seed : int
        Seed of the ``np.random.default_rng`` stream the variation is drawn from.

    Returns
    -------
    tuple of MarkerStyle

    Examples
    --------
    >>> marker_styles(2, kind="disc")
    (MarkerStyle(kind='disc', radius_factor=1.0, contrast=1.0), MarkerStyle(kind='disc', radius_factor=1.0, contrast=1.0))
    >>> len({s.kind for s in marker_styles(23, vary=True)}) > 1
    True
    """
    if kind not in MARKER_KINDS:
        raise ValueError(f"kind: expected one of {', '.join(MARKER_KINDS)}, got {kind!r}")
    for name, value in (("n", n), ("seed", seed)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{name}: expected a non-negative int, got {value!r}")
    if not vary:
        return (MarkerStyle(kind),) * int(n)
    rng = np.random.default_rng([int(seed), _STREAM_STYLES])
    kinds = rng.integers(0, len(MARKER_KINDS), int(n))
    size = rng.uniform(0.0, 1.0, int(n))
    contrast = rng.uniform(*_VARY_CONTRAST, int(n))
    out = []
    for k, u, c in zip(kinds, size, contrast, strict=True):
        low, high = _VARY_RETRO_RADIUS if MARKER_KINDS[k] == "retro" else _VARY_RADIUS
        factor = math.exp(math.log(low) + u * (math.log(high) - math.log(low)))
        out.append(MarkerStyle(MARKER_KINDS[k], factor, float(c)))
    return tuple(out)


def check_image(image, camera: Camera, name: str = "image") -> np.ndarray:
    """``image`` as an array of the camera's ``(height, width)``, or a ValueError naming ``name``."""
    img = np.asarray(image)
    w, h = camera.image_size
    if img.shape != (h, w):
        raise ValueError(
            f"{name}: expected shape (height, width) = {(h, w)} for camera {camera.name!r}, got {img.shape}"
        )
    return img


def check_radius(marker_radius_m) -> float:
    """A marker radius as a positive float (m), or a TypeError/ValueError naming it."""
    if isinstance(marker_radius_m, bool) or not isinstance(marker_radius_m, (int, float, np.floating)):
        raise TypeError(f"marker_radius_m: expected a number, got {type(marker_radius_m).__name__}")
    r = float(marker_radius_m)
    if not (math.isfinite(r) and r > 0):
        raise ValueError(f"marker_radius_m: expected a positive radius (m), got {marker_radius_m!r}")
    return r


def _corner_area(X, Y, r: float):
    """Area of ``{x <= X, y <= Y}`` inside the disk of radius ``r`` at the origin."""
    rr = r * r

    def H(x):  # antiderivative of sqrt(r^2 - x^2)
        return 0.5 * (x * np.sqrt(np.maximum(rr - x * x, 0.0)) + rr * np.arcsin(np.clip(x / r, -1.0, 1.0)))

    Xc = np.clip(X, -r, r)
    Ya = np.minimum(np.abs(Y), r)
    a = np.sqrt(rr - Ya * Ya)
    m = np.clip(Xc, -a, a)
    base = H(Xc) + 0.25 * math.pi * rr  # integral of the half-chord from -r to Xc
    D = H(m) - H(-a) - Ya * (m + a)
    return base + np.sign(Y) * (base - D)


def disk_coverage(center_px, radius_px: float, window) -> np.ndarray:
    """Exact fraction of each pixel of a window covered by a disk.

    Parameters
    ----------
    center_px : (2,) float, px
        Disk centre ``(x, y)``.
    radius_px : float, px
        Disk radius (0 gives zeros).
    window : (x0, y0, width, height) int
        The window: image columns ``x0 .. x0 + width - 1``, rows ``y0 ..
        y0 + height - 1``.

    Returns
    -------
    (height, width) float
        Area of each pixel inside the disk (pixels are 1 x 1), exact to
        rounding (~1e-13).

    Examples
    --------
    >>> cov = disk_coverage((2.0, 2.0), 1.5, (0, 0, 5, 5))
    >>> round(float(cov.sum()), 12) == round(math.pi * 1.5 ** 2, 12)
    True
    >>> float(cov[2, 2])
    1.0
    """
    cx, cy = (float(v) for v in np.asarray(center_px, dtype=float).ravel()[:2])
    x0, y0, nx, ny = (int(v) for v in window)
    r = float(radius_px)
    if not (math.isfinite(r) and r >= 0):
        raise ValueError(f"radius_px: expected a non-negative radius, got {radius_px!r}")
    if nx <= 0 or ny <= 0:
        return np.zeros((max(ny, 0), max(nx, 0)))
    if r == 0:
        return np.zeros((ny, nx))
    X = (x0 - 0.5 + np.arange(nx + 1) - cx)[None, :]
    Y = (y0 - 0.5 + np.arange(ny + 1) - cy)[:, None]
    F = _corner_area(X, Y, r)
    cov = F[1:, 1:] - F[1:, :-1] - F[:-1, 1:] + F[:-1, :-1]
    return np.clip(cov, 0.0, 1.0)


def pixel_window(cx: float, cy: float, half: float, size: tuple[int, int]):
    """``(x0, y0, width, height)`` of the pixels within ``half`` of ``(cx, cy)``, clipped to the image ``size``."""
    w, h = size
    x0 = max(int(math.floor(cx - half)), 0)
    x1 = min(int(math.ceil(cx + half)) + 1, w)
    y0 = max(int(math.floor(cy - half)), 0)
    y1 = min(int(math.ceil(cy + half)) + 1, h)
    return x0, y0, x1 - x0, y1 - y0


def draw_marker(image, center_px, radius_px: float, *, mask=None) -> np.ndarray:
    """Draw one marker (bright disk in a dark ring) with exact area coverage.

    Parameters
    ----------
    image : (H, W) float
        Grey levels; not modified.
    center_px : (2,) float, px
    radius_px : float, px
        Outer radius; the bright disk has :data:`MARKER_INNER_FRACTION` of it.
    mask : (H, W) float, optional
        Fraction of each pixel where the marker shows (1 everywhere if not
        given); used for occlusion.

    Returns
    -------
    (H, W) float32
        A new image.

    Examples
    --------
    >>> img = draw_marker(np.zeros((21, 21)), (10.3, 9.8), 6.0)
    >>> y, x = np.mgrid[:21, :21]
    >>> round(float((img * x).sum() / img.sum()), 2), round(float((img * y).sum() / img.sum()), 2)
    (10.3, 9.8)
    """
    out = np.array(image, dtype=np.float32, copy=True)
    if out.ndim != 2:
        raise ValueError(f"image: expected a 2-D grey image, got shape {out.shape}")
    h, w = out.shape
    marker_into(out, np.asarray(center_px, dtype=float), float(radius_px), (w, h), mask)
    return out


def marker_into(out, q, r_o: float, size, mask=None, occ=None, style: MarkerStyle | None = None):
    """Draw a marker into ``out`` in place; return its outer coverage in its window.

    ``style`` (default: a ring of contrast 1) sets the kind and the
    contrast; its ``radius_factor`` is the caller's to apply to ``r_o``.
    """
    win = pixel_window(q[0], q[1], r_o + 1.0, size)
    x0, y0, nx, ny = win
    if nx <= 0 or ny <= 0 or not r_o > 0:
        return np.zeros((max(ny, 0), max(nx, 0)))
    kind, c = ("ring", 1.0) if style is None else (style.kind, style.contrast)
    cov_o = disk_coverage(q, r_o, win)
    show = np.ones_like(cov_o)
    if mask is not None:
        show = np.asarray(mask, dtype=float)[y0 : y0 + ny, x0 : x0 + nx]
    if occ is not None:
        show = show * (1.0 - occ)
    box = out[y0 : y0 + ny, x0 : x0 + nx]
    if kind == "ring":
        cov_i = disk_coverage(q, MARKER_INNER_FRACTION * r_o, win)
        value = MARKER_RING * cov_o + (MARKER_BRIGHT - MARKER_RING) * cov_i
    else:
        value = _KIND_GREY[kind] * cov_o
    box[...] = box * (1.0 - c * cov_o * show) + c * value * show
    if kind == "retro":
        share = float((cov_o * show).sum()) / (math.pi * r_o * r_o)
        _bloom_into(out, q, RETRO_BLOOM_SIGMA * r_o + 0.8, c * share * RETRO_BLOOM, size)
    return cov_o


def _bloom_into(out, q, sigma_px: float, peak: float, size) -> None:
    """Add a Gaussian glow of ``peak`` grey levels at ``q``, integrated exactly over each pixel."""
    if not peak > 0:
        return
    x0, y0, nx, ny = pixel_window(q[0], q[1], 3.5 * sigma_px, size)
    if nx <= 0 or ny <= 0:
        return
    s = math.sqrt(2.0) * sigma_px

    def cells(start, count, centre):
        edges = erf((start - 0.5 + np.arange(count + 1) - centre) / s)
        return 0.5 * np.diff(edges)

    gx, gy = cells(x0, nx, q[0]), cells(y0, ny, q[1])
    out[y0 : y0 + ny, x0 : x0 + nx] += (peak * 2.0 * math.pi * sigma_px**2) * (gy[:, None] * gx[None, :])


def draw_markers(image, points_m, camera: Camera, *, marker_radius_m: float) -> np.ndarray:
    """Draw 3-D points as markers (far to near), with nothing to hide them.

    Parameters
    ----------
    image : (H, W) float
        Not modified.
    points_m : (P, 3) float, m
        World points; each marker is centred on ``calib.project(point)``.
    camera : calib.Camera
    marker_radius_m : float, m

    Returns
    -------
    (H, W) float32
    """
    camera = check_camera(camera)
    out = np.array(check_image(image, camera), dtype=np.float32, copy=True)
    pts = np.asarray(points_m, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_m: expected shape (P, 3), got {pts.shape}")
    r_m = check_radius(marker_radius_m)
    q = project(pts, camera)
    z = (pts @ camera.R.T + camera.t)[:, 2]
    for k in np.argsort(-np.where(np.isfinite(z), z, np.inf), kind="stable"):
        if z[k] > NEAR_M and np.all(np.isfinite(q[k])):
            marker_into(out, q[k], camera.fx_px * r_m / z[k], camera.image_size)
    return out
