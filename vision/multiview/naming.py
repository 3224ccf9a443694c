"""Which landmark each marker tracklet is: from the trackers' own samples, the other cameras and the body.

:func:`complete_tracks` fills what the trackers (:func:`vision.track_camera`,
:func:`vision.multiview.track_joint`) left lost or flagged in calibrated cameras. Every
camera's markers are detected in every frame and linked into tracklets
(:mod:`vision.tracklets`); a tracklet gets a landmark's name by three rules,
in this order, and keeps none when any of them is in doubt:

1. **votes**: the tracklet passes through confident samples (seeded,
   corrected, tracked) of exactly one landmark (within ``vote_px``), and
   no confident sample of that landmark in that camera is elsewhere
   (farther than ``apart_px``) during the tracklet. A tracklet through two
   landmarks' samples is *conflicted* and never named;
2. **same marker in two cameras**: two tracklets of different cameras
   whose points triangulate with an RMS reprojection error below
   ``pair_rms_px`` over at least ``min_common_frames`` common frames are
   one marker, unless a third tracklet present at the same frames fits
   either of them almost as well (below ``min(rival_rms_px,
   max(rival_ratio * rms, rival_floor_px))``) and is not itself explained
   by a ``rival_ratio`` times better fit elsewhere. Such pairs are joined,
   the best first, into groups, unless the join would put two tracklets of
   one camera at the same frame or two landmarks in one group; a group
   with the votes of one landmark is that landmark;
3. **the body**: a group seen by two or more cameras, with no votes, is a
   3-D trajectory. A landmark it could be must be unseen by those cameras
   at those frames and within ``max_speed_m_s`` of its own 3-D positions
   before and after. If only one landmark is left and the group spans
   ``elimination_frames``, it is that one. Otherwise it is landmark ``k``
   when ``k``'s rigid partners (the ``rigid`` pairs, or pairs whose 3-D
   distance is constant) stay at their lengths (RMS deviation at most
   :data:`kinematics.RIGID_SLACK_M`, the body model's allowance for skin
   and joint-centre movement, over ``rigid_min_tests`` frames times
   partners) and
   every other candidate is ruled out: it breaks a length by
   ``rigid_rival_m``, or breaks the range of distances it has had to the
   other landmarks ``range_margin`` more often than ``k``, or (with no
   length measured) is not a rigid partner of any of ``k``'s partners at
   all. Or when ``k`` keeps within those ranges (at most ``range_accept``
   of at least 30 tests broken) and every other candidate breaks them
   ``range_margin`` more often. Rules 2 and 3 are repeated while they name
   new tracklets.

A named tracklet's samples replace the trackers' lost (and, with
``replace_flagged``, flagged) samples of its landmark; confident ones are
kept. The ends of a tracklet that score more than ``score_drop`` below its
median (a marker coming out from behind a limb) are not used. The samples
are then refined and checked like tracked samples (centre of symmetry, a
marker's radial profile where it is partly hidden, the calibrated
``sigma_px``: :mod:`vision.track`) and are ``TRACKED`` or, where a marker
does not show whole and cannot be fitted, ``PREDICTED`` (flagged).

Measured on the synthetic trials (``benchmarks/results/tracking.md``): with
two cameras the visible samples tracked without a further click go from
38 % to 95 %, with no sample more than 2 px off left unflagged.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from calib import VOUCHED, Camera, Status, project, triangulate_linear, undistort_points
from kinematics import RIGID_SLACK_M

from .rigid import pair_lengths, rigid_pairs
from ..tracklets import Tracklet

__all__ = ["TrackletSettings", "name_tracklets"]




@dataclass(frozen=True)
class TrackletSettings:
    """Parameters of :func:`complete_tracks` (the module docstring says how each acts).

    Attributes
    ----------
    detect_score : float
        Least NCC score of a marker detection (on the synthetic trials, 0.75
        keeps 99.9 % of the visible markers and 7 false peaks in 2400
        frames' textured background).
    gate_px, gate_speed_factor, first_gate_px, margin_px, min_length
        Tracklet linking (:func:`vision.link_tracklets`).
    vote_px, apart_px : float
        A tracklet sample this close to a confident sample is that sample;
        farther than ``apart_px`` it is another marker, px (in between: the
        biased peak of a partly hidden marker, no evidence either way).
    score_drop : float
        The first and last samples of a named tracklet scoring more than
        this below the tracklet's median are not used (a marker coming out
        from behind a limb, or going).
    pair_rms_px, rival_rms_px, rival_ratio, rival_floor_px : float
        Two tracklets of different cameras are one marker below
        ``pair_rms_px`` RMS reprojection error; a third one that fits
        either of them below ``min(rival_rms_px, max(rival_ratio * rms,
        rival_floor_px))`` makes the pair ambiguous, px.
    min_common_frames : int
        Frames two tracklets must share to be compared.
    max_speed_m_s : float
        Fastest a landmark moves between its known 3-D positions and a
        group's, m/s.
    rigid_rival_m : float
        A rival candidate must break a rigid partner's length by this RMS to
        be ruled out, m (a group is named when it keeps them within
        :data:`kinematics.RIGID_SLACK_M`).
    rigid_min_tests : int
        Frames times partners the rigid test needs.
    refute_px, min_distance_m : float
        A named group is un-named when, against what else is known, it
        disagrees with its landmark's samples in another camera by more
        than ``refute_px`` (median, px), breaks one of its rigid lengths by
        ``rigid_rival_m`` or sits within ``min_distance_m`` of another
        landmark in two frames or more (m).
    elimination_frames : int
        A group seen in 3-D in at least this many frames, for which one
        landmark alone is left (every other is seen elsewhere then, or too
        far away), is that landmark.
    range_accept, range_margin : float
        Fractions of distance-range tests (see the module docstring).
    range_reject : float
        A named group seen in 3-D that breaks more than this fraction of
        at least 30 distance-range tests is un-named.
    range_slack_m : float
        A distance more than ``range_slack_m`` plus 10 % of the range outside
        the range a pair has had breaks it, m.
    whole_drop : float
        A filled sample that the refinement finds not symmetric stays
        tracked when it scores at most this below its tracklet's median (the
        marker shows whole; a neighbour is in the symmetry test's patch).
    replace_flagged : bool
        Fill flagged (``PREDICTED``) samples too, not only lost ones.
    extend_frames : int
        Then extend every run of confident samples by up to this many frames
        at each end with marker fits (:func:`vision.extend_runs`; 0: not).
    enabled : bool
        False: :func:`complete_tracks` returns its input unchanged.
    """

    detect_score: float = 0.75
    gate_px: float = 3.0
    gate_speed_factor: float = 0.3
    first_gate_px: float = 25.0
    margin_px: float = 4.0
    min_length: int = 3
    vote_px: float = 1.5
    apart_px: float = 4.0
    score_drop: float = 0.15
    whole_drop: float = 0.05
    replace_flagged: bool = True
    extend_frames: int = 5
    pair_rms_px: float = 0.5
    rival_rms_px: float = 1.5
    rival_ratio: float = 3.0
    rival_floor_px: float = 0.5
    min_common_frames: int = 3
    max_speed_m_s: float = 15.0
    rigid_rival_m: float = 0.06
    range_accept: float = 0.1
    range_reject: float = 0.85
    range_margin: float = 0.3
    range_slack_m: float = 0.03
    rigid_min_tests: int = 5
    refute_px: float = 3.0
    min_distance_m: float = 0.03
    elimination_frames: int = 10
    enabled: bool = True

    def __post_init__(self):
        for name in ("gate_px", "gate_speed_factor", "first_gate_px", "margin_px", "vote_px", "apart_px", "score_drop", "whole_drop", "pair_rms_px",
                     "rival_rms_px", "rival_ratio", "rival_floor_px", "max_speed_m_s", "refute_px", "min_distance_m", "rigid_rival_m", "range_slack_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not v >= 0:
                raise ValueError(f"{name}: expected a number >= 0, got {v!r}")
        for name in ("range_accept", "range_margin", "range_reject"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0 <= v <= 1:
                raise ValueError(f"{name}: expected a fraction in [0, 1], got {v!r}")
        if not -1 <= self.detect_score <= 1:
            raise ValueError(f"detect_score: expected a number in [-1, 1], got {self.detect_score!r}")
        if isinstance(self.extend_frames, bool) or not isinstance(self.extend_frames, int) or self.extend_frames < 0:
            raise ValueError(f"extend_frames: expected an integer >= 0, got {self.extend_frames!r}")
        for name in ("min_length", "min_common_frames", "rigid_min_tests", "elimination_frames"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name}: expected an integer >= 1, got {v!r}")


def _normalised(tr: Tracklet, cam: Camera) -> np.ndarray:
    """(n, 2) normalised image coordinates (lens distortion removed) of a tracklet's points."""
    ideal = undistort_points(tr.xy_px, cam)
    return np.c_[(ideal[:, 0] - cam.cx_px) / cam.fx_px, (ideal[:, 1] - cam.cy_px) / cam.fy_px]


def _pair_rms(ta: Tracklet, tb: Tracklet, na, nb, cam_a: Camera, cam_b: Camera, min_common: int):
    """(RMS reprojection error px, first, last common frame) of two tracklets as one marker, or None.

    Linear two-view triangulation in normalised coordinates ``na, nb``
    (:func:`_normalised`, :func:`_frame_errors`).
    """
    lo, hi = max(ta.frames[0], tb.frames[0]), min(ta.frames[-1], tb.frames[-1])
    if hi - lo + 1 < min_common:
        return None
    a = na[lo - ta.frames[0]: hi - ta.frames[0] + 1]
    b = nb[lo - tb.frames[0]: hi - tb.frames[0] + 1]
    e = _frame_errors(a, b, cam_a, cam_b)
    if not np.isfinite(e).all():
        return None
    return float(np.sqrt(np.mean(e**2))), int(lo), int(hi)


def _frame_errors(a, b, cam_a: Camera, cam_b: Camera) -> np.ndarray:
    """(n,) px: per frame, the larger reprojection error of the linear two-view triangulation of ``a``, ``b``.

    ``a``, ``b``: (n, 2) normalised coordinates (:func:`_normalised`) of one
    point per frame in each camera; the errors are scaled to pixels by the
    focal lengths (the lens distortion's local scale is ignored: a check,
    not a measurement). NaN where the point is at infinity.
    """
    Pa, Pb = np.c_[cam_a.R, cam_a.t], np.c_[cam_b.R, cam_b.t]
    A = np.stack([a[:, :1] * Pa[2] - Pa[0], a[:, 1:] * Pa[2] - Pa[1],
                  b[:, :1] * Pb[2] - Pb[0], b[:, 1:] * Pb[2] - Pb[1]], axis=1)  # (n, 4, 4)
    X = np.linalg.svd(A)[2][:, -1]  # (n, 4) homogeneous
    err = []
    for P, q, f in ((Pa, a, cam_a.fx_px), (Pb, b, cam_b.fx_px)):
        x = X @ P.T
        with np.errstate(divide="ignore", invalid="ignore"):
            err.append(f * np.hypot(x[:, 0] / x[:, 2] - q[:, 0], x[:, 1] / x[:, 2] - q[:, 1]))
    return np.maximum(*err)


#: Tracklet pairs tested at once by :func:`_candidates` (bounds its memory: about 1 kB a pair).
_CHUNK = 1 << 16


def _candidates(tracks_a, tracks_b, norm_a, norm_b, cam_a: Camera, cam_b: Camera, min_common: int, limit_px: float):
    """The tracklet pairs ``(a, b)`` of two cameras whose :func:`_pair_rms` can be below ``limit_px``.

    All pairs are tested at once at the middle of their common frames: an
    RMS over ``n`` frames is at least the error of any one frame over
    ``sqrt(n)``, so a pair whose middle frame is off by ``limit_px *
    sqrt(n)`` or more (or is not finite) cannot fit, and :func:`_pair_rms`
    is not computed for it (in a cluttered scene almost every pair: the
    result is the same as testing them all).
    """
    if not tracks_a or not tracks_b:
        return []
    fa = np.array([[t.frames[0], t.frames[-1]] for t in tracks_a])
    fb = np.array([[t.frames[0], t.frames[-1]] for t in tracks_b])
    lo = np.maximum(fa[:, None, 0], fb[None, :, 0])
    hi = np.minimum(fa[:, None, 1], fb[None, :, 1])
    ia, ib = np.nonzero(hi - lo + 1 >= min_common)
    if ia.size == 0:
        return []
    # every tracklet's points in one array: tracklet i's frame f is row start[i] + f - first frame
    start_a = np.r_[0, np.cumsum([len(n) for n in norm_a])[:-1]]
    start_b = np.r_[0, np.cumsum([len(n) for n in norm_b])[:-1]]
    all_a, all_b = np.concatenate(norm_a), np.concatenate(norm_b)
    keep = np.zeros(ia.size, dtype=bool)
    for c0 in range(0, ia.size, _CHUNK):  # in chunks: a cluttered scene has millions of pairs
        i, j = ia[c0:c0 + _CHUNK], ib[c0:c0 + _CHUNK]
        first, last = lo[i, j], hi[i, j]
        mid = (first + last) // 2
        e = _frame_errors(all_a[start_a[i] + mid - fa[i, 0]], all_b[start_b[j] + mid - fb[j, 0]], cam_a, cam_b)
        keep[c0:c0 + _CHUNK] = np.isfinite(e) & (e < limit_px * np.sqrt(last - first + 1))
    return list(zip(ia[keep].tolist(), ib[keep].tolist()))


def _explained(pair, edge, rms_pair, fits, s: TrackletSettings, by_a, by_b) -> bool:
    """Whether a rival pair of an edge is explained: its other tracklet fits a third one far better.

    ``edge = (a, b)`` and the rival ``pair = (a, b2)`` (or ``(a2, b)``):
    ``b2`` (``a2``) is not a rival when it fits some other tracklet of the
    first (second) camera, present at the same frames, ``rival_ratio``
    times better than it fits ``a`` (``b``). ``by_a`` / ``by_b``: the pairs of
    ``fits`` by their first / second tracklet.
    """
    (a, b), (a2, b2) = edge, pair
    _, lo, hi = fits[pair]
    if a2 == a:  # b2 competes for a: is b2 someone else's?
        return any(x != a and r * s.rival_ratio < rms_pair and lo2 <= hi and lo <= hi2
                   for x, _y in by_b[b2] for r, lo2, hi2 in (fits[(x, _y)],))
    return any(y != b and r * s.rival_ratio < rms_pair and lo2 <= hi and lo <= hi2
               for _x, y in by_a[a2] for r, lo2, hi2 in (fits[(_x, y)],))


class _Groups:
    """Union-find over tracklets with the two constraints of rule 2."""

    def __init__(self, nodes, tracklets, votes, forbid):
        self.nodes, self.tr, self.votes, self.forbid = nodes, tracklets, votes, forbid
        self.parent = list(range(len(nodes)))
        self.members = {i: [i] for i in range(len(nodes))}

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def labels(self, root: int) -> set:
        return set().union(*(self.votes[u] for u in self.members[root]))

    def forbidden(self, root: int) -> set:
        return set().union(*(self.forbid[u] for u in self.members[root]))

    def join(self, i: int, j: int) -> bool:
        ri, rj = self.find(i), self.find(j)
        if ri == rj:
            return True
        for u in self.members[ri]:
            for w in self.members[rj]:
                (cu, nu), (cw, nw) = self.nodes[u], self.nodes[w]
                if cu == cw:
                    a, b = self.tr[cu][nu], self.tr[cw][nw]
                    if a.frames[0] <= b.frames[-1] and b.frames[0] <= a.frames[-1]:
                        return False
        lab = self.labels(ri) | self.labels(rj)
        if len(lab) > 1 or lab & (self.forbidden(ri) | self.forbidden(rj)):
            return False
        self.parent[rj] = ri
        self.members[ri] += self.members.pop(rj)
        return True


def _known(xy, status, tracklets, nodes, label):
    """(C, T, K, 2): confident samples plus named tracklets."""
    Q = np.where(np.isin(status, VOUCHED)[..., None], xy, np.nan)
    for u, k in label.items():
        c, n = nodes[u]
        tr = tracklets[c][n]
        Q[c, tr.frames, k] = tr.xy_px
    return Q


def _group_xyz(members, nodes, tracklets, cameras, shape):
    C, T = shape
    Qm = np.full((C, T, 1, 2), np.nan)
    for u in members:
        c, n = nodes[u]
        tr = tracklets[c][n]
        Qm[c, tr.frames, 0] = tr.xy_px
    return triangulate_linear(Qm, cameras)[:, 0]


def _body_scores(Xm, F, k, X3, partners, s: TrackletSettings):
    """(rigid RMS m or None, rigid tests, range-break fraction or None, range tests, partners tested) of group = k."""
    devs, used = [], set()
    for j, L, _ in partners.get(k, ()):
        jj = F[np.isfinite(X3[F, j, 0])]
        devs += list(np.linalg.norm(Xm[jj] - X3[jj, j], axis=1) - L)
        if jj.size:
            used.add(j)
    n_test = n_break = 0
    okk = np.isfinite(X3[:, k, 0])
    for j in range(X3.shape[1]):
        if j == k:
            continue
        both = okk & np.isfinite(X3[:, j, 0])
        jj = F[np.isfinite(X3[F, j, 0])]
        if both.sum() < 10 or not jj.size:
            continue
        d0 = np.linalg.norm(X3[both, k] - X3[both, j], axis=1)
        lo, hi = float(d0.min()), float(d0.max())
        slack = s.range_slack_m + 0.1 * (hi - lo)
        d = np.linalg.norm(Xm[jj] - X3[jj, j], axis=1)
        n_test += d.size
        n_break += int(((d < lo - slack) | (d > hi + slack)).sum())
    rigid = float(np.sqrt(np.mean(np.square(devs)))) if len(devs) >= 3 else None
    rng = n_break / n_test if n_test >= 10 else None
    return rigid, len(devs), rng, n_test, used


def _name_by_body(members, nodes, tracklets, cameras, Q, X3, partners, pairs_of, dt_s, s: TrackletSettings):
    """Rule 3 for one group: the landmark index, or None."""
    C, T, K, _ = Q.shape
    Xm = _group_xyz(members, nodes, tracklets, cameras, (C, T))
    F = np.flatnonzero(np.isfinite(Xm[:, 0]))
    if F.size < s.min_common_frames:
        return None
    scores = {}
    for k in range(K):
        if any(np.isfinite(Q[nodes[u][0], tracklets[nodes[u][0]][nodes[u][1]].frames, k, 0]).any() for u in members):
            continue  # seen elsewhere by one of these cameras at the same time
        known = np.flatnonzero(np.isfinite(X3[:, k, 0]))
        before, after = known[known < F[0]], known[known > F[-1]]
        reach = s.max_speed_m_s * dt_s
        if before.size and np.linalg.norm(Xm[F[0]] - X3[before[-1], k]) > reach * (F[0] - before[-1]) + 0.05:
            continue
        if after.size and np.linalg.norm(Xm[F[-1]] - X3[after[0], k]) > reach * (after[0] - F[-1]) + 0.05:
            continue
        scores[k] = _body_scores(Xm, F, k, X3, partners, s)
    if not scores:
        return None

    if len(scores) == 1 and F.size >= s.elimination_frames:
        return next(iter(scores))  # every other landmark is accounted for at these frames

    def beaten(o, k) -> bool:  # candidate o ruled out against k
        ro, _, vo, _, _ = scores[o]
        vk = scores[k][2]
        return ((ro is not None and ro >= s.rigid_rival_m)
                or (vo is not None and vk is not None and vo >= vk + s.range_margin)
                or (ro is None and not pairs_of.get(o, set()) & scores[k][4]))  # not on k's partners at all

    rigid = [k for k, v in scores.items() if v[0] is not None]
    if rigid:
        k = min(rigid, key=lambda q: scores[q][0])
        if scores[k][0] <= RIGID_SLACK_M and scores[k][1] >= s.rigid_min_tests and all(
                beaten(o, k) for o in scores if o != k):
            return k
    ranged = [k for k, v in scores.items() if v[2] is not None]
    if ranged:
        k = min(ranged, key=lambda q: scores[q][2])
        rk = scores[k][0]
        if scores[k][2] <= s.range_accept and scores[k][3] >= 30 and (rk is None or rk <= RIGID_SLACK_M) and all(
                scores[o][2] is not None and scores[o][2] >= scores[k][2] + s.range_margin
                for o in scores if o != k):
            return k
    return None


def _group_errors(mem, k, nodes, tracklets, cameras, Q, X3, partners, s: TrackletSettings) -> str:
    """Why a group named ``k`` contradicts what else is known (empty if nothing does).

    ``Q``, ``X3``: the 2-D and 3-D positions it is checked against (not its
    own). The group, seen in 3-D or through one camera, must agree with
    ``k``'s samples in the other cameras (``refute_px``), keep ``k``'s rigid
    lengths (``rigid_rival_m``) and its distance ranges to the other
    landmarks (``range_reject``), and not sit on another landmark
    (``min_distance_m``).
    """
    C, T, K, _ = Q.shape
    Xm = _group_xyz(mem, nodes, tracklets, cameras, (C, T))
    own = np.full((C, T, 2), np.nan)
    for u in mem:
        c, n = nodes[u]
        own[c, tracklets[c][n].frames] = tracklets[c][n].xy_px
    for c in range(C):  # against k's samples in cameras the group is not seen by at those frames
        for o in range(C):
            both = np.flatnonzero(np.isfinite(own[c, :, 0]) & np.isfinite(Q[o, :, k, 0]) & ~np.isfinite(own[o, :, 0]))
            if o == c or both.size < 2:
                continue
            X = triangulate_linear(np.stack([own[c, both], Q[o, both, k]]), [cameras[c], cameras[o]])
            e = np.maximum(np.hypot(*(project(X, cameras[c]) - own[c, both]).T),
                           np.hypot(*(project(X, cameras[o]) - Q[o, both, k]).T))
            if np.median(e) > s.refute_px:
                return f"disagrees with camera {cameras[o].name!r} by {np.median(e):.1f} px"
    F = np.flatnonzero(np.isfinite(Xm[:, 0]))
    if F.size:
        devs = []
        for j, L, _ in partners.get(k, ()):
            jj = F[np.isfinite(X3[F, j, 0])]
            devs += list(np.linalg.norm(Xm[jj] - X3[jj, j], axis=1) - L)
        if len(devs) >= s.rigid_min_tests and np.sqrt(np.mean(np.square(devs))) > s.rigid_rival_m:
            return f"breaks a rigid length by {np.sqrt(np.mean(np.square(devs))):.3f} m"
        _, _, rng, n_rng, _ = _body_scores(Xm, F, k, X3, partners, s)
        if rng is not None and n_rng >= 30 and rng > s.range_reject:
            return f"breaks {100 * rng:.0f} % of its distance ranges to the other landmarks"
        d = np.linalg.norm(X3[F] - Xm[F, None], axis=-1)  # (F, K)
        d[:, k] = np.inf
        if (np.nanmin(np.where(np.isfinite(d), d, np.inf), axis=1) < s.min_distance_m).sum() >= 2:
            return "sits on another landmark"
    return ""


def _refute(groups, label, nodes, tracklets, cameras, xy_px, status, partners_fixed, edges,
            s: TrackletSettings) -> set:
    """Un-name every named group that contradicts the groups better supported than it (:func:`_group_errors`).

    A group one of whose tracklets is one marker with a tracklet of a kept
    group named otherwise (a rule-2 pair) is refuted. Groups are checked in
    order of support (cameras, then samples); each against the groups kept
    before it and the trackers' samples that no
    group still to check passes through, so that of two named alike that
    disagree, the one seen by more cameras for longer stays. The
    trackers' tracked samples that named a refuted group (it passes through
    them) are doubtful too: they are set ``PREDICTED`` in ``status``, in
    place (clicks are never overruled). Returns the refuted groups' roots.
    """
    named = []
    for root, mem in groups.members.items():
        ks = {label[u] for u in mem if u in label}
        if len(ks) == 1:
            support = (len({nodes[u][0] for u in mem}), sum(len(tracklets[nodes[u][0]][nodes[u][1]]) for u in mem))
            named.append((support, root, next(iter(ks))))
    named.sort(key=lambda r: r[0], reverse=True)
    voters = {}  # root -> [(camera, frames)] of the tracked samples its tracklets pass through
    for _, root, k in named:
        voters[root] = []
        for u in groups.members[root]:
            c, n = nodes[u]
            tr = tracklets[c][n]
            on = np.hypot(*(xy_px[c, tr.frames, k] - tr.xy_px).T) < s.vote_px
            voters[root].append((c, tr.frames[on & (status[c, tr.frames, k] == int(Status.TRACKED))]))
    pending = status.copy()  # what a group is checked against: not the samples of groups still to check
    for _, root, k in named:
        for c, frames in voters[root]:
            pending[c, frames, k] = int(Status.LOST)
    kept: dict[int, int] = {}
    out = set()
    for _, root, k in named:
        mem = groups.members[root]
        Q = _known(xy_px, pending, tracklets, nodes, kept)
        X3 = triangulate_linear(Q, cameras)
        partners = pair_lengths(X3, partners_fixed) if partners_fixed is not None else rigid_pairs(X3)
        mine = set(mem)
        other_marker = any((i in mine and kept.get(j, k) != k) or (j in mine and kept.get(i, k) != k)
                           for _, i, j in edges)  # one marker with a kept group named otherwise
        if not other_marker and not _group_errors(mem, k, nodes, tracklets, cameras, Q, X3, partners, s):
            kept.update({u: k for u in mem})
            for c, frames in voters[root]:
                pending[c, frames, k] = status[c, frames, k]
            continue
        for u in mem:
            label.pop(u, None)
            groups.votes[u] = {-1}
        for c, frames in voters[root]:
            status[c, frames, k] = int(Status.PREDICTED)
        out.add(root)
    return out


def name_tracklets(tracklets, cameras, xy_px, status, *, fps: float, rigid=None,
                   settings: TrackletSettings | None = None):
    """The landmark of every tracklet (module docstring, rules 1-3).

    Returns ``(labels, counts, doubted)``: per camera a list of landmark
    indices (-1: unnamed), the counts of :class:`vision.TrackletReport`, and
    the (C, T, K) bool mask of tracked samples that named a group found
    wrong (refuted; they are doubtful too).
    """
    s = settings or TrackletSettings()
    given = np.asarray(status)
    status = given.astype(np.int8, copy=True)  # refuted groups' tracked voters become PREDICTED here
    C, _, K = status.shape
    nodes = [(c, n) for c in range(C) for n in range(len(tracklets[c]))]
    conf = np.isin(status, VOUCHED)
    votes, forbid, conflicted = [], [], 0
    for c, n in nodes:
        tr = tracklets[c][n]
        d = np.hypot(*(xy_px[c, tr.frames] - tr.xy_px[:, None]).transpose(2, 0, 1))  # (n, K)
        near = conf[c, tr.frames] & (d < s.vote_px)
        far = conf[c, tr.frames] & (d > s.apart_px)  # between the two: a partly hidden marker's biased peak
        v, f = set(np.flatnonzero(near.any(axis=0)).tolist()), set(np.flatnonzero(far.any(axis=0)).tolist())
        if len(v) > 1 or v & f:
            conflicted += 1
            v = {-1}  # through two landmarks' samples, or leaves its own: never named
        votes.append(v)
        forbid.append(f)
    groups = _Groups(nodes, tracklets, votes, forbid)
    for u, v in enumerate(votes):
        if v == {-1}:
            groups.forbid[u] = set(range(-1, K))
    index = {nd: u for u, nd in enumerate(nodes)}
    edges = []
    norm = [[_normalised(tr, cameras[c]) for tr in tracklets[c]] for c in range(C)]
    for c, o in itertools.combinations(range(C), 2):
        fits = {}
        for a, b in _candidates(tracklets[c], tracklets[o], norm[c], norm[o], cameras[c], cameras[o],
                                s.min_common_frames, s.rival_rms_px):
            r = _pair_rms(tracklets[c][a], tracklets[o][b], norm[c][a], norm[o][b], cameras[c], cameras[o],
                          s.min_common_frames)
            if r is not None and r[0] < s.rival_rms_px:
                fits[(a, b)] = r
        by_a: dict[int, list] = {}
        by_b: dict[int, list] = {}
        for pair in fits:
            by_a.setdefault(pair[0], []).append(pair)
            by_b.setdefault(pair[1], []).append(pair)
        for (a, b), (rms, lo, hi) in fits.items():
            if rms >= s.pair_rms_px:
                continue
            worst = min(s.rival_rms_px, max(s.rival_ratio * rms, s.rival_floor_px))
            # a rival shares exactly one of the two tracklets: only those pairs are looked at
            rival = any(lo2 <= hi and lo <= hi2 and rms2 < worst
                        and not _explained(p2, (a, b), rms2, fits, s, by_a, by_b)
                        for p2 in [q for q in by_a[a] if q[1] != b] + [q for q in by_b[b] if q[0] != a]
                        for rms2, lo2, hi2 in (fits[p2],))
            if not rival:
                edges.append((rms, index[(c, a)], index[(o, b)]))
    for _, i, j in sorted(edges):
        groups.join(i, j)
    label: dict[int, int] = {}
    how = {"by_votes": 0, "by_cameras": 0, "by_body": 0}

    def name_groups():
        for root, mem in list(groups.members.items()):
            lab = groups.labels(root) - {-1}
            if len(lab) == 1:
                k = next(iter(lab))
                for u in mem:
                    if u not in label:
                        label[u] = k
                        how["by_votes" if votes[u] == {k} else "by_cameras"] += 1

    name_groups()
    partners_fixed = None
    if rigid is not None:
        partners_fixed = list(rigid)
    refuted = _refute(groups, label, nodes, tracklets, cameras, xy_px, status, partners_fixed, edges, s)
    for _ in range(10):
        Q = _known(xy_px, status, tracklets, nodes, label)
        X3 = triangulate_linear(Q, cameras)
        partners = pair_lengths(X3, partners_fixed) if partners_fixed is not None else rigid_pairs(X3)
        pairs_of: dict[int, set] = {}  # rigid partners known by name, measured or not
        named = partners_fixed if partners_fixed is not None else [(p, q) for p, v in partners.items() for q, _, _ in v]
        for p, q in named:
            pairs_of.setdefault(p, set()).add(q)
            pairs_of.setdefault(q, set()).add(p)
        new = 0
        for root, mem in list(groups.members.items()):
            if (any(u in label for u in mem) or groups.labels(root) - {-1} or -1 in groups.labels(root)
                    or root in refuted):
                continue
            if len({nodes[u][0] for u in mem}) < 2:
                continue
            k = _name_by_body(mem, nodes, tracklets, cameras, Q, X3, partners, pairs_of, 1.0 / fps, s)
            if k is None or k in groups.forbidden(root):
                continue
            for u in mem:
                label[u] = k
                groups.votes[u] = {k}
            how["by_body"] += len(mem)
            new += 1
            Q = _known(xy_px, status, tracklets, nodes, label)  # the next group must not take it too
        if not new:
            break
        refuted |= _refute(groups, label, nodes, tracklets, cameras, xy_px, status, partners_fixed, edges, s)
    labels = [[-1] * len(tracklets[c]) for c in range(C)]
    for u, k in label.items():
        c, n = nodes[u]
        labels[c][n] = k
    doubted = (status == int(Status.PREDICTED)) & (given == int(Status.TRACKED))
    counts = {"tracklets": len(nodes), **how, "refuted": sum(len(groups.members[r]) for r in refuted),
              "unnamed": len(nodes) - len(label), "conflicted": conflicted, "doubted": int(doubted.sum())}
    return labels, counts, doubted
