"""Marker detections over whole frames, linked frame to frame into short, unambiguous 2-D tracklets.

The template trackers follow one landmark from its click and stop where its
identity is in doubt (an occlusion, a neighbour too close). Round markers
are easy to *find* again, though: they are the peaks of one marker
template's correlation over the whole frame. This module finds them
(:func:`detect_markers`) and links them into tracklets
(:func:`link_tracklets`): a detection joins a tracklet only when each is
the other's nearest (the tracklet's prediction to the detection and back),
within the tracklet's gate, and the next-nearest on both sides is at least
``margin_px`` farther. Anything less certain ends the tracklet and starts a
new one, so a tracklet is one marker throughout; which landmark it is, is
decided elsewhere (:mod:`vision.multiview.naming`).

The prediction is the constant-acceleration extrapolation of the last
three samples (constant velocity from two; the position itself for a
tracklet of one sample, with the wide ``first_gate_px``); the gate is
``gate_px + gate_speed_factor * speed``, speed in px per frame. A tracklet
of one sample that fails the nearest test (another marker close by) takes
the candidate within ``first_gate_px`` whose velocity alone leads to one
detection of the next frame, if exactly one does (and no other tracklet of
one sample claims it).

Image points are ``(x, y)`` px, origin at the centre of the top-left
pixel (``docs/conventions.md``); time is the frame index.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from .subpixel import correlation_map, match_near

__all__ = ["Tracklet", "detect_markers", "link_tracklets"]


@dataclass(frozen=True, eq=False)
class Tracklet:
    """One marker followed over consecutive frames.

    Attributes
    ----------
    frames : (n,) int ndarray
        Frame indices, consecutive and increasing.
    xy_px : (n, 2) float ndarray
        Detected centres ``(x, y)`` px.
    score : (n,) float ndarray
        NCC score of the marker template there.
    sigma_px : (n,) float ndarray
        Per-axis uncertainty of the correlation peak, px (:class:`vision.Match`).
    """

    frames: np.ndarray
    xy_px: np.ndarray
    score: np.ndarray
    sigma_px: np.ndarray

    def __len__(self) -> int:
        return int(self.frames.size)

    def at(self, t: int) -> int | None:
        """Index of frame ``t`` in this tracklet, or None."""
        i = int(t) - int(self.frames[0])
        return i if 0 <= i < self.frames.size else None


def detect_markers(image, template, *, min_score: float = 0.75, min_separation_px: float = 3.0,
                   region_px=None, coarse_score: float | None = 0.7) -> np.ndarray:
    """All peaks of a marker template's correlation over a whole frame.

    Parameters
    ----------
    image : (H, W) float array
        Grey frame.
    template : (h, w) float array
        The marker's template (odd sizes), e.g. cut at a click.
    min_score : float
        Peaks scoring less (``TM_CCOEFF_NORMED``, in [-1, 1]) are not markers.
        Windows flatter than 5 % of the template's contrast score 0.
    min_separation_px : float
        Peaks closer than this to a higher one are dropped, px.
    region_px : (4,) float, optional
        ``x_min, y_min, x_max, y_max`` px: look for marker centres in this
        box only (default: the whole frame).
    coarse_score : float or None
        With a template of 11 px or more, the frame is first searched at
        half size (``cv2.pyrDown`` of both) and every peak scoring at least
        this is matched again at full size, within 3 px (3 times faster on
        1024x768 frames, the same markers found on the synthetic trials);
        None searches the full-size frame only.

    Returns
    -------
    (N, 4) float ndarray
        ``x_px, y_px, score, sigma_px`` per detection, sub-pixel (quadratic
        peak fit), highest score first. Peaks on the border of the valid
        correlation area are dropped.

    Examples
    --------
    >>> yy, xx = np.mgrid[0:60, 0:80]
    >>> blob = lambda x, y: np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / 6.0)
    >>> img = (blob(20.3, 30.0) + blob(55.0, 20.6)).astype(np.float32)
    >>> tpl = np.ascontiguousarray(blob(40, 30)[25:36, 35:46], dtype=np.float32)
    >>> np.round(detect_markers(img, tpl, min_score=0.9)[:, :2], 1)
    array([[20.3, 30. ],
           [55. , 20.6]])
    """
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 2:
        raise ValueError(f"image: expected a 2-D grey array, got shape {img.shape}")
    tpl = np.asarray(template, dtype=np.float32)
    if not (-1.0 <= float(min_score) <= 1.0):
        raise ValueError(f"min_score: expected a number in [-1, 1], got {min_score!r}")
    if not float(min_separation_px) >= 0:
        raise ValueError(f"min_separation_px: expected a number >= 0, got {min_separation_px!r}")
    h, w = img.shape
    x0, y0, x1, y1 = (0.0, 0.0, w - 1.0, h - 1.0) if region_px is None else (float(v) for v in region_px)
    x0, y0, x1, y1 = max(x0, 0.0), max(y0, 0.0), min(x1, w - 1.0), min(y1, h - 1.0)
    if not (x1 > x0 and y1 > y0):
        return np.zeros((0, 4))
    th, tw = tpl.shape
    if coarse_score is not None and min(th, tw) >= 11 and min(x1 - x0, y1 - y0) > 4 * max(th, tw):
        return _detect_coarse_to_fine(img, tpl, (x0, y0, x1, y1), min_score, min_separation_px, coarse_score)
    smap = correlation_map(img, tpl, centre_xy_px=(0.5 * (x0 + x1), 0.5 * (y0 + y1)),
                           search_radius_px=max(math.ceil(0.5 * max(x1 - x0, y1 - y0)), 1))
    if smap.failure:
        return np.zeros((0, 4))
    s = smap.scores
    size = 2 * max(math.ceil(min_separation_px), 1) + 1
    local_max = s >= cv2.dilate(s, np.ones((size, size), np.uint8))
    rows, cols = np.nonzero(local_max & (s >= min_score))
    order = np.argsort(-s[rows, cols], kind="stable")
    rows, cols = rows[order], cols[order]
    # each peak's sub-pixel fit and sigma, all at once: a local maximum is the best of its 3x3 square
    xy, score, sigma = match_near(img, tpl, np.c_[smap.origin_xy_px[0] + cols, smap.origin_xy_px[1] + rows],
                                  radius_px=1)
    for i in np.flatnonzero(~np.isfinite(xy[:, 0])):
        # a peak tied with a neighbour to float32 rounding (a marker centred between pixels): numpy's best
        # of the 3x3 square may be the neighbour, on the square's edge; fit at OpenCV's own peak instead
        m = smap.match((int(rows[i]), int(cols[i])))
        if m.found:
            xy[i], score[i], sigma[i] = m.xy_px, m.score, m.sigma_px
    ok = np.flatnonzero(np.isfinite(xy[:, 0]))
    ok = ok[np.argsort(-score[ok], kind="stable")]
    return _keep_rows(np.c_[xy[ok], score[ok], sigma[ok]], min_separation_px)


def _keep_rows(rows: np.ndarray, min_separation_px: float) -> np.ndarray:
    """``rows`` (x, y, score, sigma) highest score first, each dropped within ``min_separation_px`` of a kept higher one."""
    rows = rows[np.argsort(-rows[:, 2], kind="stable")]
    if len(rows) < 2 or not min_separation_px > 0:
        return rows
    pairs = cKDTree(rows[:, :2]).query_pairs(min_separation_px * (1 - 1e-12), output_type="ndarray")
    if not len(pairs):
        return rows
    later: dict[int, list[int]] = {}
    for a, b in np.sort(pairs, axis=1):
        later.setdefault(int(a), []).append(int(b))
    keep = np.ones(len(rows), dtype=bool)
    for a in sorted(later):  # in score order: a dropped row drops nothing
        if keep[a]:
            keep[later[a]] = False
    return rows[keep]


def _detect_coarse_to_fine(img, tpl, box, min_score: float, min_separation_px: float, coarse_score: float):
    """:func:`detect_markers` on a half-size image first, every candidate then matched at full size at once."""
    x0, y0, x1, y1 = box
    small, small_tpl = cv2.pyrDown(img), cv2.pyrDown(tpl)
    if small_tpl.shape[0] % 2 == 0:
        small_tpl = small_tpl[:-1]
    if small_tpl.shape[1] % 2 == 0:
        small_tpl = small_tpl[:, :-1]
    smap = correlation_map(small, small_tpl, centre_xy_px=(0.25 * (x0 + x1), 0.25 * (y0 + y1)),
                           search_radius_px=max(int(math.ceil(0.25 * max(x1 - x0, y1 - y0))) + 1, 1))
    if smap.failure:
        return np.zeros((0, 4))
    s = smap.scores
    local_max = s >= cv2.dilate(s, np.ones((3, 3), np.uint8))
    rows, cols = np.nonzero(local_max & (s >= coarse_score))
    # pyrDown keeps the even pixels: small pixel u is full-size 2u
    centres = 2.0 * np.c_[smap.origin_xy_px[0] + cols, smap.origin_xy_px[1] + rows]
    xy, score, sigma = match_near(img, tpl, centres, radius_px=3)
    ok = (np.isfinite(xy[:, 0]) & (score >= min_score) & (xy[:, 0] >= x0) & (xy[:, 0] <= x1)
          & (xy[:, 1] >= y0) & (xy[:, 1] <= y1))
    return _keep_rows(np.c_[xy[ok], score[ok], sigma[ok]], min_separation_px)


def _predict(xy: list, speed_factor: float, gate_px: float, first_gate_px: float):
    """(prediction, gate) of a tracklet from its last samples (module docstring)."""
    if len(xy) == 1:
        return xy[-1], first_gate_px
    a, b = np.asarray(xy[-2]), np.asarray(xy[-1])
    v = b - a
    p = b + v
    if len(xy) >= 3:
        p = p + (b - 2 * a + np.asarray(xy[-3]))
    return p, gate_px + speed_factor * float(np.hypot(*v))


def _leads_on(first, second, nxt: np.ndarray, gate_px: float, speed_factor: float, margin_px: float) -> bool:
    """Whether the velocity ``second - first`` predicts exactly one detection of the next frame (within the gate)."""
    v = second[:2] - first[:2]
    if not len(nxt):
        return False
    e = np.sort(np.hypot(*(nxt[:, :2] - (second[:2] + v)).T))
    return bool(e[0] <= gate_px + speed_factor * float(np.hypot(*v)) and (e.size == 1 or e[1] >= e[0] + margin_px))


def link_tracklets(detections, *, gate_px: float = 3.0, gate_speed_factor: float = 0.3,
                   first_gate_px: float = 25.0, margin_px: float = 4.0, min_length: int = 3) -> list[Tracklet]:
    """Link per-frame detections into unambiguous tracklets (module docstring).

    Parameters
    ----------
    detections : sequence of (N_t, 4) float arrays, length T
        Per frame ``x_px, y_px, score, sigma_px`` (:func:`detect_markers`);
        an empty array for a frame with none (or one that could not be read).
    gate_px, gate_speed_factor : float
        A detection farther than ``gate_px + gate_speed_factor * speed``
        from the tracklet's prediction does not continue it (px, and px per
        px/frame of speed).
    first_gate_px : float
        The gate of a tracklet of one sample (no velocity yet), px.
    margin_px : float
        The next-nearest detection (and the next-nearest tracklet) must be
        this much farther than the chosen one, px.
    min_length : int
        Shorter tracklets are dropped (the first link, made without a
        velocity, is the least certain).

    Returns
    -------
    list of Tracklet
        In order of their first frame.

    Examples
    --------
    >>> dets = [np.array([[10.0 + 2 * t, 5.0, 0.9, 0.05], [40.0, 30.0 - t, 0.9, 0.05]]) for t in range(5)]
    >>> [(int(tr.frames[0]), len(tr), tr.xy_px[-1].tolist()) for tr in link_tracklets(dets)]
    [(0, 5, [18.0, 5.0]), (0, 5, [40.0, 26.0])]
    """
    for name, v in (("gate_px", gate_px), ("gate_speed_factor", gate_speed_factor),
                    ("first_gate_px", first_gate_px), ("margin_px", margin_px)):
        if not (isinstance(v, int | float | np.floating) and not isinstance(v, bool) and v >= 0):
            raise ValueError(f"{name}: expected a number >= 0, got {v!r}")
    if isinstance(min_length, bool) or not isinstance(min_length, int | np.integer) or min_length < 1:
        raise ValueError(f"min_length: expected an integer >= 1, got {min_length!r}")
    done: list[tuple[int, list]] = []
    active: list[tuple[int, list]] = []  # (first frame, [detection rows])
    dets = [np.asarray(d, dtype=float).reshape(-1, 4) for d in detections]
    for t, d in enumerate(dets):
        keep: list[tuple[int, list]] = []
        used: set[int] = set()
        failed: list[int] = []
        if active and len(d):
            preds = [_predict([r[:2] for r in rows[-3:]], gate_speed_factor, gate_px, first_gate_px)
                     for _, rows in active]
            P = np.array([p for p, _ in preds])
            # per tracklet its nearest detection and the second nearest; per detection the same over
            # tracklets (k-d trees: a cluttered frame has thousands of both; inf where there is no second)
            det_tree = cKDTree(d[:, :2])
            dist, idx = det_tree.query(P, k=2)
            d1, d2, near = dist[:, 0], dist[:, 1], idx[:, 0]
            by_det, best = cKDTree(P).query(d[:, :2], k=2)
            col_best, col_second = best[:, 0], by_det[:, 1]
            gates = np.array([g for _, g in preds])
            ok = ((d1 <= gates) & (col_best[near] == np.arange(len(active)))
                  & (d2 >= d1 + margin_px) & (col_second[near] >= d1 + margin_px))
            for i, (t0, rows) in enumerate(active):
                if ok[i]:
                    j = int(near[i])
                    keep.append((t0, [*rows, d[j]]))
                    used.add(j)
                else:
                    failed.append(i)
            # a tracklet of one sample has no velocity: near other markers the nearest test fails. Its
            # second sample is then the one candidate whose velocity leads to a detection in the next frame
            nxt = dets[t + 1] if t + 1 < len(dets) else np.zeros((0, 4))
            blocked = {j for i in failed if len(active[i][1]) > 1
                       for j in det_tree.query_ball_point(P[i], preds[i][1])}
            second: dict[int, list[int]] = {}
            for i in failed:
                if len(active[i][1]) == 1:
                    ok = [j for j in sorted(det_tree.query_ball_point(P[i], first_gate_px))
                          if j not in used and j not in blocked and _leads_on(active[i][1][0], d[j], nxt,
                                                                                gate_px, gate_speed_factor,
                                                                                margin_px)]
                    if len(ok) == 1:
                        second.setdefault(int(ok[0]), []).append(i)
            for j, (i, *others) in second.items():
                if not others:
                    keep.append((active[i][0], [*active[i][1], d[j]]))
                    used.add(j)
                    failed.remove(i)
            done += [active[i] for i in failed]
        else:
            done += active
        active = keep + [(t, [d[j]]) for j in range(len(d)) if j not in used]
    done += active
    out = []
    for t0, rows in sorted(done, key=lambda r: r[0]):
        if len(rows) < min_length:
            continue
        a = np.array(rows)
        out.append(Tracklet(np.arange(t0, t0 + len(rows)), a[:, :2].copy(), a[:, 2].copy(), a[:, 3].copy()))
    return out
