"""Which candidate is the landmark, in every camera at once (steps 3 and 4 of :mod:`vision.multiview.joint`).

A *hypothesis* gives a landmark one candidate in some of the cameras. Its
cost is ``sum(d_c**2 / var_c) - view_bonus * two_ln * (views - 1)``: the
squared distance of each candidate from the camera's prediction over the
gate's variance, less a bonus for each view that agrees with the others in
3-D (``two_ln = 2 ln(ambiguity_lr)``; two views of clutter rarely agree) (reprojection within ``max(consistency_px, 3
sigma)``). Hypotheses are every consistent pair of candidates of two
cameras (with the consistent candidates of the other cameras added) and
every single candidate scoring at least ``min_score``. The cheapest is chosen unless a *conflicting* one
(one that is not a subset of it) costs less than ``two_ln`` more: then the
landmark is ambiguous this frame, and only the views that every hypothesis
within ``two_ln`` of the cheapest gives the same candidate are kept (a click,
or a camera whose own track no hypothesis disputes); the other cameras'
nearest candidates are doubtful. Cameras with a candidate that the chosen 3-D point does not
explain are doubtful there (the candidate is another marker, or the chosen
pair is wrong).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from calib import Status, pixel_rays, project

__all__: list[str] = []  # internal to vision.multiview.joint

_TRACKED = int(Status.TRACKED)
_MAX_PER_CAMERA = 3


@dataclass(frozen=True, eq=False)
class Cand:
    """A candidate of a landmark in one camera (compared by identity)."""

    d: float  # distance from the camera's prediction, px
    xy: tuple  # sub-pixel position, px
    score: float
    sigma: float  # peak-shape sigma (or the seed's sigma), px
    var: float  # variance of the prediction, px^2
    code: int = _TRACKED  # SEEDED / CORRECTED for a key frame
    click: tuple | None = None  # the click itself, at a key frame
    ray: np.ndarray | None = None  # unit viewing ray through xy, world (set by with_rays)
    fit: bool = False  # centred by the marker's profile fit (sigma is the reported one)
    vouched: bool = False  # the one continuation of a fresh run from a click in this view (held like a click)

    @property
    def key(self) -> bool:
        """A key frame's sample (a click, or an anchor): never doubted."""
        return self.click is not None

    @property
    def held(self) -> bool:
        """A click, or a fresh click run's continuation: other views must agree with it, not overrule it."""
        return self.click is not None or self.vouched

    def doubt(self) -> tuple:
        return self.xy, self.score, self.sigma

    def moved(self, xy, sigma) -> Cand:
        return replace(self, xy=(float(xy[0]), float(xy[1])), sigma=float(sigma), ray=None)

    def fitted(self, xy, sigma) -> Cand:
        return replace(self, xy=(float(xy[0]), float(xy[1])), sigma=float(sigma), ray=None, fit=True)


def with_rays(cands: list[Cand], camera) -> list[Cand]:
    """The candidates with their viewing rays (one :func:`calib.pixel_rays` call for all)."""
    if not cands:
        return []
    rays = pixel_rays(np.array([v.xy for v in cands], float), camera)
    return [replace(v, ray=r) for v, r in zip(cands, rays)]


class Geometry:
    """The cameras' rays and projections, and the consistency test."""

    def __init__(self, cameras, js):
        self.cameras = list(cameras)
        self.centres = [cam.center_m for cam in self.cameras]
        # OpenCV's projection is calib.project's model (the same coefficients), in C
        self._cv = [(np.asarray(cam.rvec, float), np.asarray(cam.tvec_m, float), cam.K,
                     np.asarray(cam.dist, float)) for cam in self.cameras]
        self.consistency_px = js.consistency_px
        self.two_ln = 2.0 * math.log(js.ambiguity_lr)
        self.view_bonus = js.view_bonus * self.two_ln
        self.min_score = js.min_score

    def ray(self, c: int, xy) -> np.ndarray:
        return pixel_rays(np.asarray(xy, float), self.cameras[c])

    def intersect(self, views: dict) -> np.ndarray | None:
        o = np.array([self.centres[c] for c in views])
        d = np.array([v.ray if v.ray is not None else self.ray(c, v.xy) for c, v in views.items()])
        P = np.eye(3)[None] - d[:, :, None] * d[:, None, :]
        A, b = P.sum(axis=0), (P @ o[:, :, None]).sum(axis=0)[:, 0]
        if abs(np.linalg.det(A)) < 1e-12:
            return None
        return np.linalg.solve(A, b)

    def project(self, c: int, X) -> tuple[float, float]:
        rvec, tvec, K, dist = self._cv[c]
        p = cv2.projectPoints(np.asarray(X, float).reshape(1, 1, 3), rvec, tvec, K, dist)[0]
        return float(p[0, 0, 0]), float(p[0, 0, 1])

    def residual(self, c: int, X, xy) -> float:
        p = self.project(c, X)
        return math.hypot(p[0] - xy[0], p[1] - xy[1])

    def tol(self, cand: Cand) -> float:
        return max(self.consistency_px, 3.0 * cand.sigma)

    def fit(self, views: dict):
        """(X or None, cameras used, cameras dropped): drops the worst view while three or more disagree."""
        views = dict(views)
        dropped = []
        while len(views) >= 2:
            X = self.intersect(views)
            if X is None:
                return None, list(views), dropped
            ratio = {c: self.residual(c, X, v.xy) / self.tol(v) for c, v in views.items()}
            bad = [c for c, r in ratio.items() if r > 1.0]
            if not bad:
                return X, list(views), dropped
            free = [c for c in views if not views[c].held]
            if len(views) >= 3 and free:
                worst = max(free, key=lambda c: ratio[c])
                dropped.append(worst)
                del views[worst]
                continue
            dropped.extend(free)  # two views disagree: neither tracked one is vouched for
            kept = [c for c in views if c not in free]
            return None, kept, dropped
        return None, list(views), dropped

    def on_ray(self, c: int, xy, X_pred) -> np.ndarray:
        """The point of camera ``c``'s ray through ``xy`` nearest ``X_pred``."""
        d = self.ray(c, xy)
        o = self.centres[c]
        return o + d * float(np.dot(np.asarray(X_pred) - o, d))


def _cost(views: dict, bonus: float) -> float:
    return sum(v.d * v.d / v.var for v in views.values()) - bonus * (len(views) - 1)


def _extend(views: dict, X, cands, geo: Geometry) -> dict:
    out = dict(views)
    for c, lst in cands.items():
        if c in out:
            continue
        fits = [v for v in lst[:_MAX_PER_CAMERA] if geo.residual(c, X, v.xy) <= geo.tol(v)]
        if fits:
            out[c] = fits[0]
    return out


def _hypotheses(cands: dict, geo: Geometry):
    """[(cost, views, X)] of every consistent pair (extended) and every single candidate."""
    hyps = {}
    cams = [c for c, lst in cands.items() if lst]
    for c1, c2 in itertools.combinations(cams, 2):
        for a in cands[c1][:_MAX_PER_CAMERA]:
            for b in cands[c2][:_MAX_PER_CAMERA]:
                pair = {c1: a, c2: b}
                X = geo.intersect(pair)
                if X is None or any(geo.residual(c, X, v.xy) > geo.tol(v) for c, v in pair.items()):
                    continue
                views = _extend(pair, X, cands, geo)
                if len(views) > 2:
                    X2 = geo.intersect(views)
                    if X2 is not None and all(geo.residual(c, X2, v.xy) <= geo.tol(v) for c, v in views.items()):
                        X = X2
                    else:
                        views = pair
                key = tuple(sorted((c, id(v)) for c, v in views.items()))
                hyps[key] = (_cost(views, geo.view_bonus), views, X)
    for c in cams:
        for a in cands[c][:_MAX_PER_CAMERA]:
            if a.score >= geo.min_score:  # a weak match cannot be tracked alone
                hyps[((c, id(a)),)] = (_cost({c: a}, geo.view_bonus), {c: a}, None)
    return sorted(hyps.values(), key=lambda h: h[0])


def _subset(small: dict, big: dict) -> bool:
    return all(c in big and big[c] is v for c, v in small.items())


def choose(cands: dict, geo: Geometry, X_pred, *, min_views: int = 1, fits=None) -> tuple[dict, object, dict, bool]:
    """(chosen ``{camera: Cand}``, 3-D point or None, doubtful ``{camera: (xy, score, sigma)}``, ambiguous).

    ``cands``: per camera its candidates, nearest its prediction first (a
    key frame's click is the only candidate of its camera). A choice with
    fewer than ``min_views`` views (and no click) is doubtful. ``fits(X)``:
    whether a 3-D point keeps the landmark's rigid distances; hypotheses
    that do not are dropped.
    """
    cams = [c for c, lst in cands.items() if lst]
    if not cams:
        return {}, None, {}, False
    # fast path: every camera's nearest candidate clearly nearest, and all of them agree in 3-D
    nearest = {c: cands[c][0] for c in cams}
    clear = all(len(cands[c]) == 1 or cands[c][1].d ** 2 - cands[c][0].d ** 2 >= geo.two_ln * cands[c][0].var
                for c in cams)
    if clear and len(cams) >= min_views:
        if len(cams) == 1:
            return nearest, None, {}, False
        X = geo.intersect(nearest)
        if X is not None and all(geo.residual(c, X, v.xy) <= geo.tol(v) for c, v in nearest.items()) and (
                fits is None or fits(X)):
            return nearest, X, {}, False
    hyps = _hypotheses(cands, geo)
    if fits is not None:
        hyps = [h for h in hyps if h[2] is None or fits(h[2])]
    if not hyps:
        return {}, None, {c: cands[c][0].doubt() for c in cams}, True
    cost, views, X = hyps[0]
    keyed = {c: cands[c][0] for c in cams if cands[c][0].held}
    if len(views) < min_views and not keyed:
        return {}, None, {c: cands[c][0].doubt() for c in cams}, False
    rival = next((h for h in hyps[1:] if not _subset(h[1], views)), None)
    if rival is not None and rival[0] - cost < geo.two_ln:
        # ambiguous: keep only the views every near-best hypothesis gives the same candidate (undisputed)
        near = [h[1] for h in hyps if h[0] - cost < geo.two_ln]
        sure = {c: v for c, v in views.items() if not v.held and all(h.get(c) is v for h in near)}
        if len(sure) < min_views:
            sure = {}
        kept = {**sure, **keyed}
        doubt = {c: cands[c][0].doubt() for c in cams if c not in kept}
        return kept, None, doubt, True
    doubt = {}
    for c in cams:
        if c in views:
            continue
        if X is not None:
            doubt[c] = (geo.project(c, X), cands[c][0].score, cands[c][0].sigma)
        else:
            doubt[c] = cands[c][0].doubt()
    for c, v in keyed.items():  # a click is never overruled
        views.setdefault(c, v)
        doubt.pop(c, None)
    return dict(views), X, doubt, False


def without_taken(cands: dict, taken: list, min_sep_px: float) -> dict:
    """``cands`` less the candidates within ``min_sep_px`` of a peak another landmark took (per camera)."""
    return {c: [v for v in lst if v.held
                or all(math.dist(v.xy, p) >= min_sep_px for p in taken[c])] for c, lst in cands.items()}


def exclude_shared(c: int, accepted: dict, doubtful: dict, min_sep_px: float, two_ln: float, near: dict,
                   geo: Geometry) -> None:
    """Two landmarks on one peak of camera ``c``: the one in front keeps it (in place).

    With both 3-D positions known (``near``) the landmark nearer the camera
    shows, the other is behind it; else the far likelier one keeps it, and
    neither when none is; a click always wins.
    """
    if min_sep_px <= 0 or len(accepted) < 2:
        return
    centre = geo.centres[c]
    depth = {k: float(np.linalg.norm(X - centre)) for k, X in near.items()}
    ks = sorted(accepted, key=lambda k: accepted[k].d ** 2 / accepted[k].var)
    kept: list[int] = []
    for k in ks:
        v = accepted[k]
        rival = next((j for j in kept if math.dist(accepted[j].xy, v.xy) < min_sep_px), None)
        if rival is None:
            kept.append(k)
            continue
        r = accepted[rival]
        if v.held or (not r.held and k in depth and rival in depth and depth[k] < depth[rival]):
            if not r.held:  # a click (or its fresh run), or the landmark in front, wins
                doubtful[rival] = accepted.pop(rival).doubt()
                kept.remove(rival)
            kept.append(k)
            continue
        if not r.held and not (k in depth and rival in depth) and v.d ** 2 / v.var - r.d ** 2 / r.var < two_ln:
            doubtful[rival] = accepted.pop(rival).doubt()
            kept.remove(rival)
        doubtful[k] = accepted.pop(k).doubt()


def crowded(c: int, accepted: dict, doubtful: dict, near: dict, geo: Geometry, sep_px: float) -> int:
    """Doubt the tracked samples of camera ``c`` that a nearer landmark's 3-D position projects onto (in place).

    ``near``: each landmark's 3-D position this frame (chosen or
    predicted). Where two landmarks overlap in a view the one in front
    hides the other: the match of the one behind is the front marker, or
    pulled towards it. Returns how many.
    """
    if sep_px <= 0 or len(near) < 2:
        return 0
    ks = list(near)
    pts = np.array([near[k] for k in ks])
    Q = project(pts, geo.cameras[c])
    depth = np.linalg.norm(pts - geo.centres[c], axis=1)
    where = {k: i for i, k in enumerate(ks)}
    n = 0
    for k, v in list(accepted.items()):
        if v.key:
            continue
        d = np.hypot(Q[:, 0] - v.xy[0], Q[:, 1] - v.xy[1])
        mine = depth[where[k]] if k in where else np.inf
        if any(d[i] < sep_px and depth[i] < mine for i, j in enumerate(ks) if j != k):  # one in front of it
            doubtful[k] = accepted.pop(k).doubt()
            n += 1
    return n


def exclude_3d(measured: dict, predicted: list, gaps: list, min_distance_m: float, after: int) -> list[int]:
    """Landmarks whose 3-D position is another's: one marker taken for two.

    ``measured``: ``k -> (X, views)`` this frame; ``predicted[k]``, ``gaps[k]``:
    the prediction and the frames since the last measurement. Of two
    measured landmarks closer than ``min_distance_m`` the one re-acquired
    (gap > 1) goes, or both when neither was followed without a break; a
    landmark re-acquired (gap > ``after``) where another unmeasured
    landmark is predicted goes too.
    """
    if min_distance_m <= 0:
        return []
    out: set[int] = set()
    ks = list(measured)
    for i, k in enumerate(ks):
        for j in ks[i + 1:]:
            if np.linalg.norm(measured[k][0] - measured[j][0]) >= min_distance_m:
                continue
            if gaps[k] <= 1 < gaps[j]:
                out.add(j)
            elif gaps[j] <= 1 < gaps[k]:
                out.add(k)
            else:
                out.update((k, j))
    for k in ks:
        if gaps[k] <= after:
            continue
        for j, X in enumerate(predicted):
            if j != k and j not in measured and X is not None and np.linalg.norm(measured[k][0] - X) < min_distance_m:
                out.add(k)
    return sorted(out)


def unproven(measured: dict, gaps: list, rigid: dict, after: int, *, require: bool = True) -> list[int]:
    """Re-acquired landmarks (gap > ``after``) that no rigid partner vouches for.

    ``rigid``: ``k -> [(j, length_m, tol_m)]`` (:func:`vision.multiview.rigid_pairs`).
    A partner vouches when it was followed without a break (gap <= 1) in
    two or more views this frame; every such partner must find the
    landmark at the pair's length within its tolerance, and (``require``)
    there must be at least one.
    """
    out = []
    for k, (X, views) in measured.items():
        if gaps[k] <= after:
            continue
        checks = [abs(float(np.linalg.norm(X - measured[j][0])) - length) <= tol
                  for j, length, tol in rigid.get(k, ())
                  if j in measured and len(measured[j][1]) >= 2 and gaps[j] <= 1]
        if (require and not checks) or not all(checks):
            out.append(k)
    return out
