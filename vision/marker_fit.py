"""Centres of partly hidden round markers: a robust fit of the marker's radial profile.

A limb or another marker that covers part of a marker pulls a template match
(and the centre of symmetry) towards the part that shows. A round marker,
however, is known from its radial profile: the grey level as a function of
the distance from its centre, measured once where it shows whole
(:func:`marker_profile`, at a key frame). :func:`fit_marker` fits that
profile to an image,

    I(x) ~ a * p(|x - c| / s) + b        for |x - c| <= s * radius_px,

for the centre ``c`` (px), the scale ``s`` (the marker's size changes with
depth) and the grey gain and offset ``a, b``, by iteratively reweighted
Gauss-Newton with Tukey's biweight: pixels whose residual exceeds
``4.685 * noise`` (the occluder) get no weight, so the centre comes from the
part of the marker that shows. A coarse search of the robust cost over a
grid of centres (1 px apart within ``search_px`` of the start, then 0.5 px
around the best) comes first, so that a start a few pixels off (a biased match) does not end in a
false minimum (the ring fitted to the inner disk's edge).

Measured on the default synthetic trial (``benchmarks/bench_marker_fit.py``,
``benchmarks/results/marker_fit.md``: noise 3 grey levels, blur 0.8 px,
markers about 9 px in radius, starts N(0, 1 px) off, the trackers'
settings): for markers with 50-70 % of their area showing the error's
median is 0.045 px and its 99th percentile 0.20 px (one fit of 174 was
2.5 px off); for 70-90 %, 0.024 and 0.058 px; for 90-100 %, 0.010 and 0.027
px; about 3 ms a fit.

Conventions (``docs/conventions.md``): images are 2-D grey arrays, points
``(x, y)`` px with the origin at the centre of the top-left pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["MarkerFit", "MarkerProfile", "fit_marker", "marker_profile"]

_TUKEY = 4.685
_GRID_STEP_PX = 0.5
_SCALE_RANGE = (0.8, 1.25)


@dataclass(frozen=True)
class MarkerProfile:
    """A round marker's mean grey level against the distance from its centre.

    Attributes
    ----------
    radius_px : float
        The fitted disk's radius, px: the marker and a little margin.
    step_px : float
        Width of the distance bins, px.
    values : (N,) float ndarray
        Mean grey level of bin ``i`` (distances ``[i, i + 1) * step_px``),
        in the image's grey units; ``N * step_px`` reaches beyond
        ``radius_px`` so that a marker grown by ``s <= 1.25`` is covered.
    """

    radius_px: float
    step_px: float
    values: np.ndarray


@dataclass(frozen=True)
class MarkerFit:
    """The result of :func:`fit_marker`.

    Attributes
    ----------
    ok : bool
        The fit converged, within ``search_px + 1`` px of the start, with at
        least ``min_inliers`` of the disk's pixels agreeing with the profile.
    xy_px : (2,) float ndarray
        Fitted centre ``(x, y)``, px (NaN when the fit could not be made).
    sigma_px : float
        Standard deviation of each coordinate of the centre from the fit's
        covariance (residuals of the inliers), px. It omits the profile's
        own error; trackers scale it (``TrackerSettings.fit_sigma_scale``).
    inlier_fraction : float
        Weighted share of the disk's pixels that agree with the profile
        (Tukey weights), in [0, 1]: about the share of the marker that shows.
    scale : float
        Fitted size relative to the profile.
    reason : str
        Why ``ok`` is False ("" when it is True).
    """

    ok: bool
    xy_px: np.ndarray
    sigma_px: float
    inlier_fraction: float
    scale: float
    reason: str


def _as_image(image) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 2 or img.size == 0:
        raise ValueError(f"image: expected a 2-D grey image, got shape {img.shape}")
    if not np.issubdtype(img.dtype, np.number) or img.dtype == bool:
        raise TypeError(f"image: expected a numeric array, got dtype {img.dtype}")
    return img


def _as_xy(xy_px) -> tuple[float, float]:
    xy = np.asarray(xy_px, dtype=float)
    if xy.shape != (2,) or not np.all(np.isfinite(xy)):
        raise ValueError(f"xy_px: expected a finite (x, y) pair, got {xy_px!r}")
    return float(xy[0]), float(xy[1])


def _positive(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating) or not (
        math.isfinite(v) and v > 0
    ):
        raise ValueError(f"{name}: expected a positive number, got {v!r}")
    return float(v)


def _box(img: np.ndarray, xy, half: int):
    """Pixel coordinates and values of the square of half size ``half`` around ``xy``, or None at the border."""
    x0, y0 = int(round(xy[0])), int(round(xy[1]))
    h, w = img.shape
    if x0 - half < 0 or y0 - half < 0 or x0 + half >= w or y0 + half >= h:
        return None
    ys, xs = np.mgrid[y0 - half : y0 + half + 1, x0 - half : x0 + half + 1]
    vals = img[y0 - half : y0 + half + 1, x0 - half : x0 + half + 1].astype(float)
    return xs.ravel().astype(float), ys.ravel().astype(float), vals.ravel()


def marker_profile(image, centre_xy_px, *, radius_px: float, step_px: float = 0.25) -> MarkerProfile:
    """The radial profile of the round marker centred at ``centre_xy_px``.

    Parameters
    ----------
    image : (H, W) array
        Grey image in which the marker shows whole.
    centre_xy_px : (2,) float, px
        Its centre (e.g. the centre of symmetry of a click).
    radius_px : float, px
        Radius of the disk to fit later: the marker with a small margin
        (what lies beyond the marker within it changes as the marker
        moves, and counts against the fit's inliers).
    step_px : float, px
        Width of the distance bins.

    Returns
    -------
    MarkerProfile

    Raises
    ------
    ValueError
        A bad argument, or a disk that does not fit in the image.

    Examples
    --------
    >>> import numpy as np
    >>> yy, xx = np.mgrid[0:41, 0:41]
    >>> img = (np.hypot(xx - 20.3, yy - 19.8) < 6).astype(float)
    >>> p = marker_profile(img, (20.3, 19.8), radius_px=9)
    >>> float(p.values[0]), float(p.values[30])
    (1.0, 0.0)
    """
    img = _as_image(image)
    c = _as_xy(centre_xy_px)
    radius = _positive("radius_px", radius_px)
    step = _positive("step_px", step_px)
    reach = _SCALE_RANGE[1] * radius + 2.0
    box = _box(img, c, int(math.ceil(reach)) + 1)
    if box is None:
        raise ValueError(f"centre_xy_px: a marker of radius {reach:.1f} px at {c} does not fit in an image of "
                         f"{img.shape[1]}x{img.shape[0]} px")
    xs, ys, vals = box
    n = int(math.ceil(reach / step))
    b = np.minimum((np.hypot(xs - c[0], ys - c[1]) / step).astype(int), n)
    sums = np.bincount(b, vals, n + 1)[:n]
    counts = np.bincount(b, minlength=n + 1)[:n]
    centres = (np.arange(n) + 0.5) * step
    have = counts > 0
    values = np.interp(centres, centres[have], sums[have] / counts[have])
    return MarkerProfile(radius, step, values)


def _grid(profile: MarkerProfile) -> np.ndarray:
    """Distances of the profile's bin centres, px."""
    return (np.arange(profile.values.size) + 0.5) * profile.step_px


def _costs(xs, ys, vals, cx, cy, profile: MarkerProfile, k: float) -> np.ndarray:
    """Mean Tukey cost of the profile centred at each ``(cx[i], cy[i])`` (scale 1, no gain)."""
    rho = np.hypot(xs[None, :] - cx[:, None], ys[None, :] - cy[:, None])
    inside = rho <= profile.radius_px
    p = np.interp(rho, _grid(profile), profile.values)
    z = np.where(inside, (vals[None, :] - p) / k, 0.0)
    cost = np.where(np.abs(z) < 1.0, 1.0 - (1.0 - z * z) ** 3, 1.0) * inside
    return cost.sum(axis=1) / np.maximum(inside.sum(axis=1), 1)


def _coarse(xs, ys, vals, start, profile: MarkerProfile, search: float, k: float):
    """The centre of least Tukey cost within ``search`` px of ``start``: a 1 px grid, then 0.5 px around its best."""
    near = np.hypot(xs - start[0], ys - start[1]) <= profile.radius_px + search + 1.0
    xs, ys, vals = xs[near], ys[near], vals[near]
    off = np.arange(-math.floor(search), math.floor(search) + 1, 1.0)
    ox, oy = (a.ravel() for a in np.meshgrid(off, off))
    keep = np.hypot(ox, oy) <= search + 1e-9
    cx, cy = start[0] + ox[keep], start[1] + oy[keep]
    i = int(np.argmin(_costs(xs, ys, vals, cx, cy, profile, k)))
    fine = np.array([-_GRID_STEP_PX, 0.0, _GRID_STEP_PX])
    fx, fy = (a.ravel() for a in np.meshgrid(cx[i] + fine, cy[i] + fine))
    j = int(np.argmin(_costs(xs, ys, vals, fx, fy, profile, k)))
    return np.array([fx[j], fy[j]])


def fit_marker(image, xy_px, profile: MarkerProfile, *, noise: float, search_px: float = 2.5,
               min_inliers: float = 0.5, max_iter: int = 40) -> MarkerFit:
    """Fit a marker's radial profile near ``xy_px``, ignoring what covers part of it.

    Parameters
    ----------
    image : (H, W) array
        Grey image, in the units of the profile.
    xy_px : (2,) float, px
        Start, e.g. a template match.
    profile : MarkerProfile
        From :func:`marker_profile` of the same marker in the same camera.
    noise : float
        Image noise in grey units (a little above the true standard
        deviation); residuals beyond ``4.685 * noise`` count as occluder.
    search_px : float, px
        Radius of the coarse search around the start.
    min_inliers : float
        Share of the disk's pixels that must agree for ``ok``, in (0, 1].
    max_iter : int
        Gauss-Newton iterations at most.

    Returns
    -------
    MarkerFit
        ``ok`` False (with the reason) when the disk does not fit in the
        image, the fit did not converge, wandered off or too little agreed.

    Examples
    --------
    >>> import numpy as np
    >>> yy, xx = np.mgrid[0:61, 0:61]
    >>> def disk(x, y):
    ...     r = np.hypot(xx - x, yy - y)
    ...     return np.clip(6.5 - r, 0, 1) * 0.8 + np.clip(9.5 - r, 0, 1) * -0.5 + 0.6
    >>> prof = marker_profile(disk(30.0, 30.0), (30.0, 30.0), radius_px=11)
    >>> img = disk(31.3, 29.6)
    >>> img[:, 36:] = 0.45  # an edge covers the right quarter of the marker
    >>> fit = fit_marker(img, (30.5, 30.0), prof, noise=0.02)
    >>> bool(fit.ok), np.round(fit.xy_px, 1).tolist(), round(fit.inlier_fraction, 1)
    (True, [31.3, 29.6], 0.7)
    """
    img = _as_image(image)
    start = _as_xy(xy_px)
    if not isinstance(profile, MarkerProfile):
        raise TypeError(f"profile: expected a vision.MarkerProfile, got {type(profile).__name__}")
    k = _TUKEY * _positive("noise", noise)
    search = _positive("search_px", search_px)
    if not (isinstance(min_inliers, int | float) and 0 < min_inliers <= 1):
        raise ValueError(f"min_inliers: expected a number in (0, 1], got {min_inliers!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter: expected an integer >= 1, got {max_iter!r}")
    nan = np.full(2, np.nan)
    box = _box(img, start, int(math.ceil(_SCALE_RANGE[1] * profile.radius_px + search)) + 2)
    if box is None:
        return MarkerFit(False, nan, math.nan, 0.0, math.nan, "near the image border")
    xs, ys, vals = box
    c = _coarse(xs, ys, vals, start, profile, search, k)
    near = np.hypot(xs - c[0], ys - c[1]) <= _SCALE_RANGE[1] * profile.radius_px + 2.0
    xs, ys, vals = xs[near], ys[near], vals[near]
    s, a, b = 1.0, 1.0, 0.0
    grid = _grid(profile)
    slope = np.gradient(profile.values, profile.step_px)  # once per fit, not per iteration
    converged = False
    A = w = inside = res = None
    for _ in range(max_iter):
        dx, dy = xs - c[0], ys - c[1]
        rho = np.hypot(dx, dy)
        u = rho / s
        inside = u <= profile.radius_px
        p = np.interp(u, grid, profile.values)
        dp = np.interp(u, grid, slope)
        res = vals - (a * p + b)
        z = res / k
        w = np.where(inside & (np.abs(z) < 1.0), (1.0 - z * z) ** 2, 0.0)
        r = np.maximum(rho, 1e-9)
        J = -np.stack([a * dp * dx / (r * s), a * dp * dy / (r * s), a * dp * rho / (s * s), -p,
                       -np.ones_like(p)], axis=1)
        Jw = J * w[:, None]
        A = Jw.T @ J
        try:
            step = np.linalg.solve(A, Jw.T @ res)
        except np.linalg.LinAlgError:
            return MarkerFit(False, nan, math.nan, 0.0, math.nan, "singular fit (too little of the marker shows)")
        move = math.hypot(step[0], step[1])
        if move > 1.0:  # at most 1 px a step: the linearisation holds within the profile's edges
            step = step / move
        c = c + step[:2]
        s = float(np.clip(s + step[2], *_SCALE_RANGE))
        a, b = a + float(step[3]), b + float(step[4])
        if math.hypot(c[0] - start[0], c[1] - start[1]) > search + 1.0:
            return MarkerFit(False, nan, math.nan, 0.0, math.nan, f"moved more than {search + 1.0:g} px")
        if move < 1e-3:
            converged = True
            break
    n_in = int(inside.sum())
    inliers = float(w[inside].sum() / n_in) if n_in else 0.0
    dof = max(float(w.sum()) - 5.0, 1.0)
    try:
        cov = np.linalg.inv(A) * float(np.sum(w * res * res)) / dof
        sigma = math.sqrt(max(0.5 * (cov[0, 0] + cov[1, 1]), 0.0))
    except np.linalg.LinAlgError:
        sigma = math.nan
    if not converged:
        reason = f"no convergence in {max_iter} iterations"
    elif not inliers >= min_inliers:
        reason = f"only {100 * inliers:.0f} % of the marker agrees with its profile (needs {100 * min_inliers:.0f} %)"
    elif not (math.isfinite(sigma) and a > 0):
        reason = "degenerate fit"
    else:
        reason = ""
    return MarkerFit(reason == "", c, sigma, inliers, s, reason)
