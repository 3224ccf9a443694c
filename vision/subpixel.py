"""Template extraction and sub-pixel normalised cross-correlation matching.

The building blocks of :mod:`vision.track`: cut a template centred on a
sub-pixel point (:func:`extract_template`), find it in a search window with
``cv2.matchTemplate(..., cv2.TM_CCOEFF_NORMED)`` and refine the integer
correlation peak to sub-pixel precision (:func:`match_template`,
:func:`subpixel_peak`). :func:`correlation_map` keeps the whole score map so
that several peaks (:func:`find_peaks`) can be compared and any of them
refined (:meth:`ScoreMap.match`). Three helpers look at the feature under a
click: :func:`symmetric_centre` (the centre of a point-symmetric feature such
as a marker), :func:`blob_scale` (its size) and :func:`round_marker` (the
radius of a round marker and how far round surroundings reach, NaN for
anything else).

Image points are ``(x, y)`` px with the origin at the centre of the top-left
pixel (pixel ``(row i, col j)`` is centred on ``x = j``, ``y = i``).

Sub-pixel peak
--------------
The 3x3 correlation values around the integer maximum are fitted in the
least-squares sense by a 2-D quadratic
``f(u, v) = a + b u + c v + d u^2 + e u v + g v^2`` (``u``, ``v`` in
``{-1, 0, 1}`` px). The fit has closed-form coefficients (the basis
``1, u, v, u^2 - 2/3, u v, v^2 - 2/3`` is orthogonal on the 3x3 grid); the
peak is where the gradient vanishes, ``delta = -H^-1 (b, c)`` with the
Hessian ``H = [[2d, e], [e, 2g]]``. If ``H`` is not negative definite or the
offset leaves the central pixel's neighbourhood (``|delta| > 1`` px on an
axis) each axis falls back to the three-point parabola through the central
row/column, which always stays within 0.5 px.

Measured bias (``tests/vision/test_track.py``, noise-free, a 17x17 px
template cut at an integer position, the image shifted by 33 known
sub-pixel offsets in ``[-0.5, 0.5]`` px): Gaussian blob (sigma 2.5 px) max
error 0.007 px, RMS 0.002 px; antialiased disk (radius 4 px) max 0.033 px,
RMS 0.011 px; spline-shifted smooth texture max 0.022 px, RMS 0.012 px.

Uncertainty
-----------
``sigma_px`` is a first-order model, not yet calibrated. For a template of
``N`` pixels matched under additive noise, the NCC peak drops to
``s ~ 1 - (noise variance / signal variance) / 2`` and the position
covariance of a least-squares registration is
``(noise var / signal var) / N * (-H)^-1`` with ``H`` the Hessian of the NCC
surface (per px^2). Hence the per-axis RMS uncertainty

    sigma_px = sqrt((1 - s) / N * trace((-H)^-1) + 0.02^2)

where 0.02 px is a floor for the peak-fit bias. Curvatures are clipped to
at least 1e-3 per px^2 so flat (aperture-problem) peaks give a large but
finite sigma.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = [
    "match_near",
    "Match",
    "ScoreMap",
    "extract_template",
    "subpixel_peak",
    "find_peaks",
    "correlation_map",
    "match_template",
    "normalise_template",
    "symmetric_centre",
    "blob_scale",
    "round_marker",
    "image_noise",
    "expected_match_score",
]

_SIGMA_FLOOR_PX = 0.02
_MIN_CURVATURE = 1e-3  # per px^2
# Default contrast guard: windows whose std is below this fraction of the
# template's score 0 (NCC is meaningless on nearly flat windows).
_MIN_CONTRAST_RATIO = 0.05


def _as_point(xy_px, name: str) -> tuple[float, float]:
    arr = np.asarray(xy_px, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected a finite (x, y) point in px, got {xy_px!r}")
    return float(arr[0]), float(arr[1])


def _as_image(image, name: str = "image") -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 2:
        raise ValueError(f"{name}: expected a 2-D grey image (H, W), got shape {img.shape}")
    if not np.issubdtype(img.dtype, np.floating):
        raise TypeError(f"{name}: expected a float image, got dtype {img.dtype}")
    return img.astype(np.float32, copy=False)


def extract_template(image, xy_px, *, half_px: int) -> np.ndarray:
    """Cut a square template centred on a sub-pixel point (bilinear interpolation).

    Parameters
    ----------
    image : (H, W) float ndarray
        Grey image.
    xy_px : (2,) array_like
        Template centre ``(x, y)`` px; must lie in the image
        (``-0.5 <= x <= W - 0.5``, same for ``y``). Parts of the template
        outside the image replicate the border pixels (``cv2.getRectSubPix``).
    half_px : int
        Half size; the template is ``(2 half_px + 1, 2 half_px + 1)``.

    Returns
    -------
    (2 half_px + 1, 2 half_px + 1) float32 ndarray
        Element ``[half_px, half_px]`` is the image value at ``xy_px``.

    Examples
    --------
    >>> img = np.arange(25, dtype=np.float32).reshape(5, 5)
    >>> extract_template(img, (2.0, 1.0), half_px=1).tolist()
    [[1.0, 2.0, 3.0], [6.0, 7.0, 8.0], [11.0, 12.0, 13.0]]
    >>> float(extract_template(img, (2.5, 1.0), half_px=1)[1, 1])
    7.5
    """
    img = _as_image(image)
    x, y = _as_point(xy_px, "xy_px")
    if isinstance(half_px, bool) or not isinstance(half_px, int | np.integer) or half_px < 1:
        raise ValueError(f"half_px: expected an integer >= 1, got {half_px!r}")
    h, w = img.shape
    if not (-0.5 <= x <= w - 0.5 and -0.5 <= y <= h - 0.5):
        raise ValueError(f"xy_px: expected a point inside the {w}x{h} px image, got ({x:g}, {y:g})")
    n = 2 * int(half_px) + 1
    return cv2.getRectSubPix(img, (n, n), (x, y))


def normalise_template(template) -> np.ndarray:
    """Zero-mean, unit-standard-deviation copy of a template (all zeros if flat).

    Examples
    --------
    >>> normalise_template(np.array([[1.0, 3.0]])).tolist()
    [[-1.0, 1.0]]
    """
    t = np.asarray(template, dtype=np.float32)
    std = float(t.std())
    if not std > 1e-12:
        return np.zeros_like(t)
    return (t - t.mean()) / np.float32(std)


def subpixel_peak(scores, at=None) -> tuple[float, float, np.ndarray] | None:
    """Sub-pixel maximum of a correlation map (2-D quadratic fit on the 3x3 neighbourhood).

    Parameters
    ----------
    scores : (M, N) float ndarray
        Correlation map, e.g. from ``cv2.matchTemplate``.
    at : (row, col) pair of int, optional
        Integer peak to refine; default the map's maximum. Any local maximum
        may be refined, e.g. one of :func:`find_peaks`.

    Returns
    -------
    (u_px, v_px, hessian) or None
        ``u_px`` (column) and ``v_px`` (row) of the peak in map pixels, and
        the (2, 2) Hessian of the fitted quadratic in ``(u, v)`` order (per
        px^2; negative definite at a proper peak). ``None`` when the
        integer peak lies on the border of the map (no 3x3 neighbourhood:
        the true peak may be outside) or the map is not finite there.

    Examples
    --------
    >>> v, u = np.mgrid[0:5, 0:5]
    >>> u_px, v_px, hess = subpixel_peak(-((u - 2.3) ** 2) - 2 * (v - 1.8) ** 2)
    >>> round(u_px, 6), round(v_px, 6), hess.round(6).tolist()
    (2.3, 1.8, [[-2.0, 0.0], [0.0, -4.0]])
    """
    r = np.asarray(scores, dtype=float)
    if r.ndim != 2 or r.size == 0:
        raise ValueError(f"scores: expected a non-empty 2-D array, got shape {r.shape}")
    if at is None:
        i, j = np.unravel_index(int(np.nanargmax(r)) if np.any(np.isfinite(r)) else 0, r.shape)
    else:
        i, j = (int(a) for a in at)
    if not (0 < i < r.shape[0] - 1 and 0 < j < r.shape[1] - 1):
        return None
    (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = r[i - 1 : i + 2, j - 1 : j + 2].tolist()
    if not all(math.isfinite(v) for v in (p00, p01, p02, p10, p11, p12, p20, p21, p22)):
        return None
    c0, c1, c2 = p00 + p10 + p20, p01 + p11 + p21, p02 + p12 + p22  # sums over v for u = -1, 0, 1
    r0, r1, r2 = p00 + p01 + p02, p10 + p11 + p12, p20 + p21 + p22  # sums over u for v = -1, 0, 1
    b = (c2 - c0) / 6.0
    c = (r2 - r0) / 6.0
    d = (c0 - 2.0 * c1 + c2) / 6.0
    g = (r0 - 2.0 * r1 + r2) / 6.0
    e = (p00 - p02 - p20 + p22) / 4.0
    hxx, hyy = 2.0 * d, 2.0 * g
    hess = np.array([[hxx, e], [e, hyy]])
    det = hxx * hyy - e * e
    delta = None
    if hxx < 0 and det > 0:
        du = -(hyy * b - e * c) / det  # -H^-1 (b, c), Cramer's rule
        dv = -(hxx * c - e * b) / det
        if abs(du) <= 1.0 and abs(dv) <= 1.0:
            delta = (du, dv)
    if delta is None:  # separable three-point parabolas through the centre
        delta = [0.0, 0.0]
        for axis, (lo, mid, hi) in enumerate(((p10, p11, p12), (p01, p11, p21))):
            curv = lo - 2.0 * mid + hi
            if curv < 0:
                delta[axis] = min(max(0.5 * (lo - hi) / curv, -0.5), 0.5)
    return float(j + delta[0]), float(i + delta[1]), hess


def find_peaks(scores, *, min_separation_px: float, max_peaks: int = 8) -> list[tuple[int, int, float]]:
    """The highest local maxima of a correlation map, at least ``min_separation_px`` apart.

    A local maximum is a finite value no smaller than its 8 neighbours (map
    border values count: a peak may continue outside the map). Greedy
    non-maximum suppression keeps the best and drops every maximum within
    ``min_separation_px`` (Euclidean, map pixels) of a kept one.

    Returns
    -------
    list of (row, col, score)
        Best first; at most ``max_peaks``.

    Examples
    --------
    >>> m = np.zeros((5, 9), np.float32); m[2, 1] = 0.9; m[2, 3] = 0.5; m[2, 7] = 0.8
    >>> [(i, j, round(s, 2)) for i, j, s in find_peaks(m, min_separation_px=3)[:3]]
    [(2, 1, 0.9), (2, 7, 0.8), (0, 4, 0.0)]
    """
    r = np.asarray(scores, dtype=np.float32)
    if r.ndim != 2 or r.size == 0:
        raise ValueError(f"scores: expected a non-empty 2-D array, got shape {r.shape}")
    finite = np.isfinite(r)
    r = np.where(finite, r, -np.inf).astype(np.float32)
    is_max = (r >= cv2.dilate(r, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)) & finite
    ii, jj = np.nonzero(is_max)
    order = np.argsort(-r[ii, jj], kind="stable")
    kept: list[tuple[int, int, float]] = []
    sep2 = float(min_separation_px) ** 2
    for n in order:
        i, j = int(ii[n]), int(jj[n])
        if all((i - a) ** 2 + (j - b) ** 2 >= sep2 for a, b, _ in kept):
            kept.append((i, j, float(r[i, j])))
            if len(kept) >= max_peaks:
                break
    return kept


@dataclass(frozen=True)
class Match:
    """Result of :func:`match_template`.

    Attributes
    ----------
    xy_px : (2,) tuple of float
        Sub-pixel position ``(x, y)`` px of the template centre in the image;
        NaN when no peak was found.
    score : float
        NCC score at the integer peak, in [-1, 1]; NaN when there was no
        search window.
    sigma_px : float
        Per-axis RMS position uncertainty, px (module docstring); NaN when no
        peak was found.
    failure : str
        Empty when a peak was found, else why not (``"window outside image"``,
        ``"peak on window edge"``, ``"flat template"``).
    """

    xy_px: tuple[float, float]
    score: float
    sigma_px: float
    failure: str = ""

    @property
    def found(self) -> bool:
        """Whether a proper (interior) correlation peak was found."""
        return not self.failure


_NAN2 = (math.nan, math.nan)


def _window_std(window: np.ndarray, th: int, tw: int) -> np.ndarray:
    """Standard deviation of every (th, tw) sub-window (the valid correlation positions)."""
    w32 = window.astype(np.float32) - np.float32(np.mean(window))  # centred, so float32 keeps the precision
    hh, hw = th // 2, tw // 2
    rows, cols = window.shape[0] - th + 1, window.shape[1] - tw + 1
    mean = cv2.blur(w32, (tw, th), borderType=cv2.BORDER_CONSTANT)[hh : hh + rows, hw : hw + cols]
    mean_sq = cv2.blur(w32 * w32, (tw, th), borderType=cv2.BORDER_CONSTANT)[hh : hh + rows, hw : hw + cols]
    return np.sqrt(np.maximum(mean_sq - mean * mean, 0.0))


@dataclass(frozen=True, eq=False)
class ScoreMap:
    """NCC scores of a template at every integer position of a search window (:func:`correlation_map`).

    Attributes
    ----------
    scores : (M, N) float32 ndarray
        ``scores[i, j]`` is the score with the template centre at
        ``(x, y) = (origin_xy_px[0] + j, origin_xy_px[1] + i)`` px; empty
        when ``failure`` is set.
    origin_xy_px : (2,) tuple of int
        Image position of ``scores[0, 0]``.
    n_pixels : int
        Number of template pixels (for ``sigma_px``).
    failure : str
        Empty, or why there is no map (``"window outside image"``,
        ``"flat template"``).
    """

    scores: np.ndarray
    origin_xy_px: tuple[int, int]
    n_pixels: int
    failure: str = ""

    def xy_px(self, row: float, col: float) -> tuple[float, float]:
        """Image point ``(x, y)`` px of map position ``(row, col)``."""
        return self.origin_xy_px[0] + float(col), self.origin_xy_px[1] + float(row)

    def match(self, at=None) -> Match:
        """Sub-pixel :class:`Match` at the integer peak ``at = (row, col)`` (default the maximum)."""
        if self.failure:
            return Match(_NAN2, 0.0 if self.failure == "flat template" else math.nan, math.nan, self.failure)
        best = float(np.max(self.scores)) if at is None else float(self.scores[at[0], at[1]])
        peak = subpixel_peak(self.scores, at)
        if peak is None:
            return Match(_NAN2, best, math.nan, "peak on window edge")
        u, v, hess = peak
        curv = -hess
        if curv[0, 0] > 0 and np.linalg.det(curv) > 0:
            cov_trace = float(np.trace(np.linalg.inv(curv)))
        else:
            cov_trace = float(np.sum(1.0 / np.maximum(np.diag(curv), _MIN_CURVATURE)))
        cov_trace = min(cov_trace, 2.0 / _MIN_CURVATURE)
        sigma = math.sqrt(max(1.0 - best, 0.0) / self.n_pixels * cov_trace + _SIGMA_FLOOR_PX**2)
        return Match(self.xy_px(v, u), best, sigma)


def correlation_map(image, template, *, centre_xy_px, search_radius_px: int,
                    min_contrast: float | None = None) -> ScoreMap:
    """``TM_CCOEFF_NORMED`` scores of a template around a point (see :func:`match_template`).

    Parameters and the window rules are those of :func:`match_template`;
    the whole map is returned so that callers can look at several peaks
    (:func:`find_peaks`) and refine any of them (:meth:`ScoreMap.match`).

    Examples
    --------
    >>> yy, xx = np.mgrid[0:40, 0:40]
    >>> img = (np.exp(-((xx - 12) ** 2 + (yy - 20) ** 2) / 8.0) + np.exp(-((xx - 27) ** 2 + (yy - 20) ** 2) / 8.0))
    >>> tpl = extract_template(img.astype(np.float32), (12, 20), half_px=4)
    >>> smap = correlation_map(img, tpl, centre_xy_px=(20, 20), search_radius_px=12)
    >>> [smap.xy_px(i, j) for i, j, _ in find_peaks(smap.scores, min_separation_px=3)[:2]]
    [(12.0, 20.0), (27.0, 20.0)]
    """
    img = _as_image(image)
    tpl = _as_image(template, "template")
    th, tw = tpl.shape
    if th % 2 == 0 or tw % 2 == 0:
        raise ValueError(f"template: expected odd height and width, got shape {tpl.shape}")
    cx, cy = _as_point(centre_xy_px, "centre_xy_px")
    if isinstance(search_radius_px, bool) or not isinstance(search_radius_px, int | np.integer) or search_radius_px < 1:
        raise ValueError(f"search_radius_px: expected an integer >= 1, got {search_radius_px!r}")
    empty = np.zeros((0, 0), np.float32)
    tpl_std = float(tpl.std())
    if not tpl_std > 1e-12:
        return ScoreMap(empty, (0, 0), th * tw, "flat template")
    hh, hw, r = th // 2, tw // 2, int(search_radius_px)
    h, w = img.shape
    icx, icy = int(round(cx)), int(round(cy))
    x0, x1 = max(icx - r - hw, 0), min(icx + r + hw + 1, w)
    y0, y1 = max(icy - r - hh, 0), min(icy + r + hh + 1, h)
    if x1 - x0 < tw + 2 or y1 - y0 < th + 2:
        return ScoreMap(empty, (0, 0), th * tw, "window outside image")
    window = img[y0:y1, x0:x1]
    scores = cv2.matchTemplate(window, tpl, cv2.TM_CCOEFF_NORMED)
    if min_contrast is None:
        min_contrast = _MIN_CONTRAST_RATIO * tpl_std
    elif not (isinstance(min_contrast, int | float | np.floating) and min_contrast >= 0):
        raise ValueError(f"min_contrast: expected a number >= 0, got {min_contrast!r}")
    if min_contrast > 0:
        scores[_window_std(window, th, tw) < min_contrast] = 0.0
    return ScoreMap(scores, (x0 + hw, y0 + hh), th * tw)


def match_template(image, template, *, centre_xy_px, search_radius_px: int,
                   min_contrast: float | None = None) -> Match:
    """Find a template near a point by normalised cross-correlation, to sub-pixel precision.

    The template centre is tried at every integer position within
    ``search_radius_px`` (per axis) of ``round(centre_xy_px)``; the window
    is clipped to the image, so positions where the template would leave
    the image are not tried. The best ``TM_CCOEFF_NORMED`` score is refined
    by :func:`subpixel_peak`. Windows with a standard deviation below
    ``min_contrast`` score 0: NCC is contrast-invariant, so it would match
    noise on a flat region as well as the real landmark.

    Parameters
    ----------
    image : (H, W) float ndarray
        Grey image.
    template : (h, w) float ndarray
        Template with odd ``h`` and ``w``; its centre pixel is the tracked point.
    centre_xy_px : (2,) array_like
        Centre ``(x, y)`` px of the search.
    search_radius_px : int
        Half size of the square search region, px (>= 1).
    min_contrast : float, optional
        Smallest standard deviation of an image window worth matching, in
        image intensity units; default 5 % of the template's standard
        deviation (pass an explicit value for a normalised template).

    Returns
    -------
    Match
        Position, score, uncertainty, or the failure reason.

    Examples
    --------
    >>> yy, xx = np.mgrid[0:40, 0:40]
    >>> blob = lambda x0, y0: np.exp(-((xx - x0) ** 2 + (yy - y0) ** 2) / 8.0).astype(np.float32)
    >>> tpl = extract_template(blob(20, 20), (20, 20), half_px=6)
    >>> m = match_template(blob(22.3, 18.6), tpl, centre_xy_px=(20, 20), search_radius_px=5)
    >>> [round(v, 2) for v in m.xy_px], m.score > 0.95, m.found
    ([22.3, 18.6], True, True)
    """
    return correlation_map(image, template, centre_xy_px=centre_xy_px, search_radius_px=search_radius_px,
                           min_contrast=min_contrast).match()


def symmetric_centre(image, xy_px, *, half_px: int, max_shift_px: float, min_symmetry: float = 0.8,
                     iterations: int = 2) -> tuple[tuple[float, float], float]:
    """The centre of a point-symmetric feature (a marker) near a point, or the point itself.

    The patch centred on a point ``c`` is turned by half a turn and matched
    near ``c``: when the feature's centre of symmetry is at ``c + e`` the
    turned patch fits best at ``c + 2 e``, so ``e`` is half the match's
    offset (sub-pixel, :func:`match_template`). Repeated ``iterations`` times.

    Parameters
    ----------
    image : (H, W) float ndarray
        Grey image.
    xy_px : (2,) array_like
        Starting point ``(x, y)`` px (a click).
    half_px : int
        Half size of the patch, px (about the feature's radius plus a margin).
    max_shift_px : float
        Largest accepted correction, px; a farther centre leaves the point
        unchanged.
    min_symmetry : float
        Smallest NCC between the patch and its half turn for the feature to
        count as symmetric (a disk marker scores about 0.95, a marker half
        hidden by a limb about 0.6, most natural features much less).

    Returns
    -------
    ((x, y), symmetry)
        The centre (or ``xy_px`` unchanged) and the last symmetry score.

    Examples
    --------
    >>> yy, xx = np.mgrid[0:40, 0:40]
    >>> img = np.exp(-((xx - 20.3) ** 2 + (yy - 19.6) ** 2) / 8.0).astype(np.float32)
    >>> (x, y), sym = symmetric_centre(img, (21.0, 19.0), half_px=6, max_shift_px=1.5)
    >>> round(x, 2), round(y, 2), sym > 0.95
    (20.3, 19.6, True)
    """
    img = _as_image(image)
    x0, y0 = _as_point(xy_px, "xy_px")
    c = (x0, y0)
    sym = math.nan
    for _ in range(int(iterations)):
        patch = extract_template(img, c, half_px=half_px)
        turned = np.ascontiguousarray(patch[::-1, ::-1])
        m = match_template(img, turned, centre_xy_px=c, search_radius_px=math.ceil(2 * max_shift_px) + 1)
        sym = m.score
        if not m.found or not m.score >= min_symmetry:
            return (x0, y0), sym
        c = (0.5 * (c[0] + m.xy_px[0]), 0.5 * (c[1] + m.xy_px[1]))
    if math.dist(c, (x0, y0)) > max_shift_px:
        return (x0, y0), sym
    return c, sym


#: Gaussian scales (px) tried by :func:`blob_scale`.
BLOB_SCALES_PX = (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0, 7.0, 8.0, 10.0)


def blob_scale(image, xy_px) -> float:
    """Characteristic size of the feature at a point: the scale-normalised Laplacian's best scale, px.

    The Gaussian standard deviation ``s`` in :data:`BLOB_SCALES_PX` that
    maximises ``s^2 |LoG_s * image|`` at ``xy_px`` (Lindeberg's scale
    selection): about ``sigma`` for a Gaussian blob of standard deviation
    ``sigma``, ``r / sqrt(2)`` for a disk of radius ``r``.

    Examples
    --------
    >>> yy, xx = np.mgrid[0:80, 0:80]
    >>> blob_scale(np.exp(-((xx - 40) ** 2 + (yy - 40) ** 2) / (2 * 4.0**2)), (40, 40))
    4.0
    >>> blob_scale((np.hypot(xx - 40, yy - 40) < 7.0).astype(float), (40.2, 39.8))
    5.0
    """
    img = _as_image(np.asarray(image, dtype=np.float32))
    x, y = _as_point(xy_px, "xy_px")
    h, w = img.shape
    ix, iy = min(max(int(round(x)), 0), w - 1), min(max(int(round(y)), 0), h - 1)
    r = int(3 * BLOB_SCALES_PX[-1]) + 2
    y0, x0 = max(iy - r, 0), max(ix - r, 0)
    patch = np.ascontiguousarray(img[y0 : iy + r + 1, x0 : ix + r + 1])
    best = (-1.0, BLOB_SCALES_PX[0])
    for s in BLOB_SCALES_PX:
        lap = cv2.Laplacian(cv2.GaussianBlur(patch, (0, 0), s, borderType=cv2.BORDER_REPLICATE), cv2.CV_32F)
        best = max(best, (s * s * abs(float(lap[iy - y0, ix - x0])), s))
    return best[1]


#: A normal law's standard deviation from its median absolute deviation.
_MAD_SD = 1.4826
#: The Laplacian-like mask of Immerkaer's noise estimate (its squared coefficients sum to 36).
_NOISE_MASK = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], dtype=np.float32)


def image_noise(image) -> float:
    """Standard deviation of the image's pixel noise, in its grey units (a robust Immerkaer estimate).

    The image is filtered with the difference of two Laplacians
    (``[[1, -2, 1], [-2, 4, -2], [1, -2, 1]]``), which cancels any locally
    linear picture and multiplies white noise's standard deviation by 6;
    the median absolute response (times 1.4826, for a normal law) rather
    than its mean, so that edges and texture, sparse in most pictures, do
    not count as noise. Blurred or compressed noise is smoother than white
    noise and reads lower: what matters to a template match is the noise
    left at the pixel scale.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> yy, xx = np.mgrid[0:200, 0:200]
    >>> img = (xx > 100) * 0.5 + 0.002 * yy + rng.normal(0.0, 0.02, (200, 200))
    >>> round(image_noise(img), 2)
    0.02
    """
    img = _as_image(image)
    if min(img.shape) < 3:
        raise ValueError(f"image: expected at least 3x3 pixels, got {img.shape[1]}x{img.shape[0]}")
    response = cv2.filter2D(img, cv2.CV_32F, _NOISE_MASK, borderType=cv2.BORDER_REFLECT)[1:-1, 1:-1]
    return float(_MAD_SD * np.median(np.abs(response)) / 6.0)


def expected_match_score(image, xy_px, *, half_px: int, noise: float) -> float:
    """The NCC score a true match of the template cut at ``xy_px`` can be expected to reach, in [0, 1].

    Two things keep a right match below 1, and both are measured on the
    image itself:

    * **noise**: two independent noisy views of a patch whose signal has
      variance ``S`` correlate by ``S / (S + noise**2)``; ``S`` is the
      template's variance less the noise's;
    * **sub-pixel phase**: the score is read at the integer peak, up to
      half a pixel from the true position, where the patch correlates with
      itself by the lower of its NCCs with the patch cut half a pixel
      along ``x`` and along ``y``: near 1 for a marker many pixels wide,
      about 0.9 for a blob of a pixel or two (a distant target).

    Their product is a lower bound of what a true match of this landmark
    scores (the worst phase; measured: true matches score 0.02-0.13 more),
    so that a tracker does not demand more of a small, faint target than
    it can give.

    Parameters
    ----------
    image : (H, W) float ndarray
    xy_px : (2,) array_like
        The template's centre, px.
    half_px : int
        The template's half size, px.
    noise : float
        The image's noise standard deviation (:func:`image_noise`), grey units, >= 0.

    Examples
    --------
    >>> yy, xx = np.mgrid[0:60, 0:60]
    >>> blob = np.exp(-((xx - 30) ** 2 + (yy - 30) ** 2) / (2 * 0.8**2)).astype(np.float32)
    >>> round(expected_match_score(blob, (30, 30), half_px=3, noise=0.0), 2)
    0.9
    >>> disk = np.clip(8.5 - np.hypot(xx - 30, yy - 30), 0, 1).astype(np.float32)
    >>> round(expected_match_score(disk, (30, 30), half_px=10, noise=0.0), 2)
    0.98
    """
    if isinstance(noise, bool) or not isinstance(noise, int | float | np.floating) or not noise >= 0:
        raise ValueError(f"noise: expected a standard deviation >= 0, got {noise!r}")
    x, y = _as_point(xy_px, "xy_px")
    t = normalise_template(extract_template(image, (x, y), half_px=half_px))
    if not t.any():
        return 0.0
    h, w = np.asarray(image).shape[:2]
    phase = 1.0
    for dx, dy in ((0.5, 0.0), (0.0, 0.5)):
        p = (min(x + dx, w - 0.5), min(y + dy, h - 0.5))
        phase = min(phase, float(np.mean(t * normalise_template(extract_template(image, p, half_px=half_px)))))
    var = float(np.var(extract_template(image, (x, y), half_px=half_px)))
    signal = max(var - noise * noise, 0.0)
    rho = signal / (signal + noise * noise) if signal > 0 else 0.0
    return max(phase, 0.0) * rho


#: :func:`round_marker`: a feature is round when some disk about it matches its quarter turn this well (NCC).
ROUND_MIN_NCC = 0.5
#: ... and it stays round out to the last radius whose quarter-turn NCC is at least this share of the best.
ROUND_EXTENT_SHARE = 0.75
#: An edge of the radial profile counts when its slope is at least this share of the steepest one.
EDGE_MIN_SHARE = 0.15
#: The surroundings stop being round where the sectors' grey levels spread (standard deviation) by more
#: than this share of the marker's own contrast.
ROUND_SPREAD_SHARE = 0.1
_SECTORS = 8


def _disk_ncc(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    x, y = a[mask] - a[mask].mean(), b[mask] - b[mask].mean()
    den = math.sqrt(float((x * x).sum()) * float((y * y).sum()))
    return float((x * y).sum()) / den if den > 0 else math.nan


def round_marker(image, xy_px, *, max_radius_px: int, step_px: float = 0.5) -> tuple[float, float]:
    """``(radius_px, extent_px)`` of the round marker centred at a point; ``(nan, nan)`` if none is there.

    A round marker looks the same turned about its centre; what surrounds it
    (a limb, clothing, the background) need not, and it moves and turns with
    the limb while the marker stays round. Three measures of the picture
    about ``xy_px`` (a marker's centre, e.g. from :func:`symmetric_centre`),
    each normalised by the picture's own contrast, so that they do not
    depend on the image's brightness, noise or compression:

    1. the NCC ``q(h)`` of the disk of radius ``h`` with its quarter turn,
       for ``h = 2 .. max_radius_px``: the feature is round when the best
       ``q`` is at least :data:`ROUND_MIN_NCC` (natural features, clothing
       and texture score near 0); the edge is looked for out to the last
       ``h`` (from the best one outward) where ``q`` keeps
       :data:`ROUND_EXTENT_SHARE` of its best;
    2. the mean grey level against the distance from the centre (bins of
       ``step_px``) in each of 8 sectors of the circle: an edge that runs
       all round (a marker's) is steep in nearly every sector, one that
       crosses the circle (a limb's, a neighbour's) in a few, so the slope
       at each radius is the one that three quarters of the sectors reach.
       The marker's **radius** is its outermost edge, the last local
       maximum of that slope that is at least :data:`EDGE_MIN_SHARE` of the
       steepest (a ring marker has two edges, the inner disk's and the
       ring's; a ring on a limb of nearly its own grey has a faint outer
       edge);
    3. the **extent**: the first radius beyond the edge (plus a pixel) at
       which the sectors' grey levels spread by more than
       :data:`ROUND_SPREAD_SHARE` of the marker's contrast (the range of
       the mean profile out to the edge): out to there the picture is as
       round as the marker (its blur, a retro-reflective marker's bloom, a
       uniform surround); beyond it lies what turns with the limb.
       ``max_radius_px`` if it never does.

    Parameters
    ----------
    image : (H, W) float ndarray
    xy_px : (2,) array_like
        The marker's centre ``(x, y)``, px.
    max_radius_px : int
        Largest radius looked at, px (>= 3).
    step_px : float
        Width of the radial profile's bins, px, in (0, 1].

    Returns
    -------
    (float, float), px
        The edge's radius (within about half a pixel plus the blur) and the
        extent (``>= radius``), or NaN for both when the feature is not round.

    Examples
    --------
    A disk of radius 8.5 px on a limb whose edges pass 14 px from its centre:

    >>> yy, xx = np.mgrid[0:80, 0:80]
    >>> disk = np.clip(8.5 - np.hypot(xx - 40.3, yy - 39.6), 0, 1)
    >>> limb = 0.4 * (np.abs(yy - 40 - 0.3 * (xx - 40)) < 14)
    >>> radius, extent = round_marker(np.maximum(disk, limb), (40.3, 39.6), max_radius_px=24)
    >>> round(radius), round(extent)
    (8, 14)
    >>> rng = np.random.default_rng(0)
    >>> texture = cv2.GaussianBlur(rng.random((80, 80)).astype(np.float32), (0, 0), 2.0)
    >>> round_marker(texture, (40, 40), max_radius_px=24)
    (nan, nan)
    """
    img = _as_image(image)
    c = _as_point(xy_px, "xy_px")
    if isinstance(max_radius_px, bool) or not isinstance(max_radius_px, int | np.integer) or max_radius_px < 3:
        raise ValueError(f"max_radius_px: expected an integer >= 3, got {max_radius_px!r}")
    if isinstance(step_px, bool) or not isinstance(step_px, int | float) or not 0 < step_px <= 1:
        raise ValueError(f"step_px: expected a number in (0, 1], got {step_px!r}")
    none = (math.nan, math.nan)
    n = int(max_radius_px)
    patch = extract_template(img, c, half_px=n).astype(np.float64)
    yy, xx = np.mgrid[-n : n + 1, -n : n + 1]
    dist = np.hypot(xx, yy)
    radii = np.arange(2, n + 1)
    turned = np.rot90(patch)
    q = np.array([_disk_ncc(patch, turned, dist <= h + 0.5) for h in radii])
    if not np.isfinite(q).any() or not np.nanmax(q) >= ROUND_MIN_NCC:
        return none
    best = int(np.nanargmax(q))
    last = best
    while last + 1 < len(q) and q[last + 1] >= ROUND_EXTENT_SHARE * q[best]:
        last += 1
    q_extent = float(radii[last])
    inside = dist <= n
    d, v = dist[inside], patch[inside]
    sector = ((np.arctan2(yy, xx)[inside] + math.pi) * (_SECTORS / (2 * math.pi))).astype(int) % _SECTORS
    b = (d / step_px).astype(int)
    nb = int(b.max()) + 1
    r = (np.arange(nb) + 0.5) * step_px
    profiles = np.zeros((_SECTORS, nb))
    for k in range(_SECTORS):
        m = sector == k
        count = np.bincount(b[m], minlength=nb)
        if (count > 0).sum() < 2:
            return none
        prof = np.bincount(b[m], v[m], nb) / np.maximum(count, 1)
        profiles[k] = np.interp(r, r[count > 0], prof[count > 0])  # bins no pixel centre falls in
    # an edge all round (a marker's) shows in nearly every sector; a limb's or a neighbour's in a few
    slope = np.sort(np.abs(np.gradient(profiles, step_px, axis=1)), axis=0)[_SECTORS // 4]
    slope[(r < 1.0) | (r > q_extent)] = 0.0
    top = float(slope.max())
    if not top > 0:
        return none
    edges = [i for i in range(1, nb - 1)
             if slope[i] >= EDGE_MIN_SHARE * top and slope[i] >= slope[i - 1] and slope[i] >= slope[i + 1]]
    if not edges:
        return none
    radius = float(r[max(edges)])
    mean = profiles.mean(axis=0)
    within = r <= radius + 1.0
    contrast = float(mean[within].max() - mean[within].min())
    beyond = np.flatnonzero((r > radius + 1.0) & (profiles.std(axis=0) > ROUND_SPREAD_SHARE * contrast))
    extent = float(r[beyond[0]]) if beyond.size else float(n)
    return radius, max(extent, radius)


def match_near(image, template, centres_xy_px, *, radius_px: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The best sub-pixel match of one template near each of many points, all at once.

    For every centre, what ``correlation_map(image, template,
    centre_xy_px=c, search_radius_px=radius_px).match()`` gives for the
    map's maximum (``TM_CCOEFF_NORMED``, windows flatter than 5 % of the
    template's contrast scoring 0, the quadratic peak fit and its sigma),
    computed for all centres in one pass of numpy instead of one OpenCV
    call each (the detection of markers over a whole frame matches about
    a thousand candidates a frame).

    Parameters
    ----------
    image : (H, W) float array
    template : (h, w) float array, odd sizes
    centres_xy_px : (N, 2) float, px
    radius_px : int
        Half size of the square of integer positions searched around each
        (rounded) centre.

    Returns
    -------
    xy_px : (N, 2) float, px
        NaN where there is no match (a flat template, the best position on
        the edge of the square, a window off the image).
    score : (N,) float
    sigma_px : (N,) float, px

    Examples
    --------
    >>> yy, xx = np.mgrid[0:40, 0:60]
    >>> img = np.exp(-((xx - 20.3) ** 2 + (yy - 15.6) ** 2) / 6.0).astype(np.float32)
    >>> tpl = np.ascontiguousarray(img[11:21, 16:26][:-1, :-1])  # 9 x 9 around (20, 15)
    >>> xy, score, _ = match_near(img, tpl, [[21.0, 15.0], [45.0, 30.0]], radius_px=3)
    >>> np.round(xy[0], 1).tolist(), round(float(score[0]), 3), bool(np.isnan(xy[1, 0]))
    ([20.0, 15.0], 1.0, True)
    """
    img = _as_image(image)
    tpl = _as_image(template, "template")
    th, tw = tpl.shape
    if th % 2 == 0 or tw % 2 == 0:
        raise ValueError(f"template: expected odd height and width, got shape {tpl.shape}")
    if isinstance(radius_px, bool) or not isinstance(radius_px, int | np.integer) or radius_px < 1:
        raise ValueError(f"radius_px: expected an integer >= 1, got {radius_px!r}")
    c = np.asarray(centres_xy_px, dtype=float).reshape(-1, 2)
    n = c.shape[0]
    xy, score, sigma = np.full((n, 2), np.nan), np.full(n, np.nan), np.full(n, np.nan)
    tpl_std = float(tpl.std())
    if n == 0 or not tpl_std > 1e-12:
        return xy, np.zeros(n) if n else score, sigma
    r, hh, hw = int(radius_px), th // 2, tw // 2
    h, w = img.shape
    icx, icy = np.round(c[:, 0]).astype(int), np.round(c[:, 1]).astype(int)
    inside = (icx - r - hw >= 0) & (icx + r + hw + 1 <= w) & (icy - r - hh >= 0) & (icy + r + hh + 1 <= h)
    for i in np.flatnonzero(~inside):  # near the border: the window is cut as correlation_map cuts it
        m = correlation_map(img, tpl, centre_xy_px=tuple(c[i]), search_radius_px=r).match()
        xy[i], score[i], sigma[i] = m.xy_px, m.score, m.sigma_px
    idx = np.flatnonzero(inside)
    if idx.size == 0:
        return xy, score, sigma
    size_y, size_x = 2 * r + th, 2 * r + tw
    oy = np.arange(size_y)[None, :, None] + (icy[idx] - r - hh)[:, None, None]
    ox = np.arange(size_x)[None, None, :] + (icx[idx] - r - hw)[:, None, None]
    patches = img[oy, ox].astype(np.float64)  # (M, 2r + th, 2r + tw)
    win = np.lib.stride_tricks.sliding_window_view(patches, (th, tw), axis=(1, 2))  # (M, 2r+1, 2r+1, th, tw)
    tn = (tpl - tpl.mean()) / tpl_std
    npx = th * tw
    dot = np.einsum("mijkl,kl->mij", win, tn)  # sum of window * zero-mean template
    csum = np.cumsum(np.cumsum(np.pad(patches, ((0, 0), (1, 0), (1, 0))), axis=1), axis=2)
    csq = np.cumsum(np.cumsum(np.pad(patches * patches, ((0, 0), (1, 0), (1, 0))), axis=1), axis=2)

    def box(cs):  # sums over every (th, tw) window, (M, 2r+1, 2r+1)
        return cs[:, th:, tw:] - cs[:, :-th, tw:] - cs[:, th:, :-tw] + cs[:, :-th, :-tw]

    mean = box(csum) / npx
    std = np.sqrt(np.maximum(box(csq) / npx - mean * mean, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        sc = np.where(std > 0, dot / (npx * std), 0.0)
    sc[std < _MIN_CONTRAST_RATIO * tpl_std] = 0.0
    k = sc.shape[1]
    flat = sc.reshape(len(idx), -1)
    best = np.argmax(flat, axis=1)
    bi, bj = np.divmod(best, k)
    score[idx] = flat[np.arange(len(idx)), best]
    ok = (bi > 0) & (bi < k - 1) & (bj > 0) & (bj < k - 1)
    m = np.flatnonzero(ok)
    if m.size:
        rows = bi[m][:, None, None] + np.arange(-1, 2)[None, :, None]
        cols = bj[m][:, None, None] + np.arange(-1, 2)[None, None, :]
        q = sc[m[:, None, None], rows, cols]  # (n, 3, 3)
        p00, p01, p02, p10, p11, p12, p20, p21, p22 = (q[:, i, j] for i in range(3) for j in range(3))
        c0, c1, c2 = p00 + p10 + p20, p01 + p11 + p21, p02 + p12 + p22
        r0, r1, r2 = p00 + p01 + p02, p10 + p11 + p12, p20 + p21 + p22
        b, cc = (c2 - c0) / 6.0, (r2 - r0) / 6.0
        hxx, hyy = 2.0 * (c0 - 2.0 * c1 + c2) / 6.0, 2.0 * (r0 - 2.0 * r1 + r2) / 6.0
        e = (p00 - p02 - p20 + p22) / 4.0
        det = hxx * hyy - e * e
        with np.errstate(invalid="ignore", divide="ignore"):
            du, dv = -(hyy * b - e * cc) / det, -(hxx * cc - e * b) / det
        full = (hxx < 0) & (det > 0) & (np.abs(du) <= 1.0) & (np.abs(dv) <= 1.0)
        with np.errstate(invalid="ignore", divide="ignore"):  # else separable three-point parabolas
            cu, cv = p10 - 2.0 * p11 + p12, p01 - 2.0 * p11 + p21
            su = np.where(cu < 0, np.clip(0.5 * (p10 - p12) / cu, -0.5, 0.5), 0.0)
            sv = np.where(cv < 0, np.clip(0.5 * (p01 - p21) / cv, -0.5, 0.5), 0.0)
        du, dv = np.where(full, du, su), np.where(full, dv, sv)
        ax, ay = -hxx, -hyy  # the curvature (negated Hessian): its inverse's trace is the peak's spread
        with np.errstate(invalid="ignore", divide="ignore"):
            inv_trace = np.where((ax > 0) & (ax * ay - e * e > 0), (ax + ay) / (ax * ay - e * e),
                                 1.0 / np.maximum(ax, _MIN_CURVATURE) + 1.0 / np.maximum(ay, _MIN_CURVATURE))
        inv_trace = np.minimum(inv_trace, 2.0 / _MIN_CURVATURE)
        g = idx[m]
        xy[g, 0] = icx[g] - r + bj[m] + du
        xy[g, 1] = icy[g] - r + bi[m] + dv
        sigma[g] = np.sqrt(np.maximum(1.0 - score[g], 0.0) / npx * inv_trace + _SIGMA_FLOOR_PX ** 2)
    return xy, score, sigma
