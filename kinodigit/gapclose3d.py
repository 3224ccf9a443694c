"""Closing the gaps of landmarks that every camera lost, by 3-D gap closing (particle-tracking style).

Markers look alike, so after an occlusion a camera's tracker cannot tell
which landmark came back, and where all cameras lost a landmark no other
camera can say either (:func:`kinodigit.multiview.find_anchors`). The
markers themselves can still be seen, anonymously, and followed in 3-D, as
motion-capture labelling and particle tracking do. :func:`close_gaps_3d`:

1. **anonymous detections**: in each camera, the peaks of one marker
   template (NCC ``>= min_score``) within the image of the body's region
   (the box of the confidently triangulated landmarks of nearby frames,
   enlarged by ``margin_m``) that are not within ``exclude_px`` of any
   landmark's confident sample; peaks of two cameras whose rays meet
   (reprojection ``<= max_reproj_px`` in both; with three or more cameras a
   third view agreeing is preferred) give anonymous 3-D points;
2. **tracklets** (:func:`link_tracklets`): points are linked frame to
   frame; a tracklet starts from a unique triple of frames moving with a
   near-constant velocity (steps ``<= step_gate_m``, second difference
   ``<= accel_gate_m``) and goes on while a single point lies within
   ``link_gate_m`` of its constant-velocity prediction (and that point is
   no other tracklet's); tracklets of ``min_length`` frames or more are
   kept, none within ``other_landmark_m`` of a triangulated landmark;
3. **gap closing**: for every landmark whose 3-D track (frames with two or
   more confident cameras) ends at ``t_end`` and every tracklet starting
   within ``max_gap`` frames after it, the cost is the distance between the
   landmark's constant-velocity extrapolation and the tracklet's backward
   extrapolation at the middle of the gap, divided by the error expected
   there, ``base_m + accel_m_per_frame2 * (gap / 2) ** 2`` (for longer gaps,
   the distance from where the nearest landmark seen at both ends of the
   gap carried it, within a fraction of their distance). The assignment
   is solved globally (:func:`scipy.optimize.linear_sum_assignment`, with
   ``max_cost`` as the cost of no link); a link is kept only if it is
   clearly better (``ratio`` times and ``min_difference`` more) than the
   next best choice of both the landmark and the tracklet (every landmark
   not triangulated where the tracklet starts is a rival, however long its
   gap), and if the tracklet does not contradict the landmark's track where
   it resumes. The same is done backwards in time (a tracklet ending before
   the landmark's track begins again); a tracklet given two landmarks is
   given none;
4. **anchors**: the linked tracklet's peaks, refined with the landmark's
   own template, at its first frame and every ``anchor_spacing`` frames
   along it, become key frames (status ``TRACKED``) of every camera that
   lacks the landmark there.

Nothing is changed in place; cameras are taken in the order of axis 0.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, fields

import numpy as np
from scipy.ndimage import maximum_filter
from scipy.optimize import linear_sum_assignment

from calib import Status, pixel_rays, project
from vision import correlation_map, match_template

from .multiview import CONFIDENT_2D, _check, _intersect, read_frame
from .reacquire3d import track_positions_3d

__all__ = ["GapCloseSettings", "close_gaps_3d", "link_tracklets"]


@dataclass(frozen=True)
class GapCloseSettings:
    """Options of :func:`close_gaps_3d` (distances in m, m per frame at the trial's frame rate).

    Attributes
    ----------
    min_score : float
        NCC a template peak needs to be a marker.
    exclude_px : float
        Peaks this near a confident sample of any landmark are that landmark's, px.
    max_reproj_px : float
        Largest reprojection error of an anonymous 3-D point in each of its views, px.
    margin_m : float
        The body's region: the box of nearby triangulated landmarks enlarged by this, m.
    region_frames : int
        Frames either side whose triangulated landmarks make the box (a
        lost landmark was last triangulated up to ``max_gap`` frames ago).
    step_gate_m, accel_gate_m : float
        A tracklet starts from three frames with steps ``<= step_gate_m`` and
        second difference ``<= accel_gate_m`` (m per frame, m per frame^2).
    link_gate_m : float
        Largest distance of the next point from the constant-velocity prediction, m.
    min_length : int
        Shortest tracklet kept, frames.
    other_landmark_m : float
        A tracklet passing this near a triangulated landmark is that landmark's, m.
    max_gap : int
        Longest gap closed, frames.
    base_m, accel_m_per_frame2 : float
        Expected error of the two extrapolations met at mid-gap,
        ``base_m + accel_m_per_frame2 * (gap / 2) ** 2`` m.
    neighbour_gap, turn : int, float
        For gaps longer than ``neighbour_gap`` frames the landmark is
        predicted where its nearest landmark triangulated at both ends of
        the gap carried it (moved by the same displacement), to within
        ``turn`` times their distance (the segment may have turned; at most
        the constant-velocity error).
    max_cost : float
        Largest normalised cost of a link (the cost of no link).
    ratio, min_difference : float
        The second-best choice must cost at least ``ratio`` times and
        ``min_difference`` more than the link.
    anchor_spacing : int
        Anchors along a tracklet, frames apart (and from a camera's key frames).
    """

    min_score: float = 0.8
    exclude_px: float = 4.0
    max_reproj_px: float = 2.0
    margin_m: float = 0.3
    region_frames: int = 25
    step_gate_m: float = 0.2
    accel_gate_m: float = 0.02
    link_gate_m: float = 0.04
    min_length: int = 4
    other_landmark_m: float = 0.03
    max_gap: int = 25
    base_m: float = 0.01
    accel_m_per_frame2: float = 0.002
    neighbour_gap: int = 5
    turn: float = 0.5
    max_cost: float = 3.0
    ratio: float = 2.0
    min_difference: float = 1.0
    anchor_spacing: int = 5

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type == "int":
                if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                    raise ValueError(f"{f.name}: expected an integer >= 1, got {v!r}")
            elif not (isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
                raise ValueError(f"{f.name}: expected a positive number, got {v!r}")


def _detect(frame, template, box_px, taken_px, s: GapCloseSettings):
    """Sub-pixel template peaks (n, 2) px in box ``(x0, y0, x1, y1)``, off ``taken_px``."""
    centre = (0.5 * (box_px[0] + box_px[2]), 0.5 * (box_px[1] + box_px[3]))
    radius = math.ceil(0.5 * max(box_px[2] - box_px[0], box_px[3] - box_px[1])) + 1
    smap = correlation_map(frame, template, centre_xy_px=centre, search_radius_px=radius)
    if smap.failure:
        return np.zeros((0, 2))
    sc = smap.scores
    peak = (sc >= s.min_score) & (sc == maximum_filter(sc, size=5, mode="nearest"))
    out = []
    for i, j in zip(*np.nonzero(peak)):
        m = smap.match((int(i), int(j)))
        if not m.found:
            continue
        p = np.array(m.xy_px)
        if taken_px.size and np.min(np.linalg.norm(taken_px - p, axis=-1)) < s.exclude_px:
            continue
        out.append(p)
    return np.array(out).reshape(-1, 2)


def _triangulate(points, cams, cameras):
    """Least-squares point (3,) of 2-D points (V, 2) in cameras ``cams``, and its largest reprojection error, px."""
    rays = np.stack([pixel_rays(p, cameras[c]) for p, c in zip(points, cams)])
    o = np.stack([cameras[c].center_m for c in cams])
    X = _intersect(o[None], rays[None], np.ones((1, len(cams))))[0]
    if not np.isfinite(X).all():
        return X, math.inf
    err = max(float(np.linalg.norm(project(X, cameras[c]) - p)) for p, c in zip(points, cams))
    return X, err


def _points_3d(peaks, cameras, box_m, s: GapCloseSettings):
    """Anonymous 3-D points of one frame: list of (X (3,), {camera: (x, y) px})."""
    C = len(peaks)
    found = []
    used = [set() for _ in range(C)]
    pairs = []
    for a in range(C):
        for b in range(a + 1, C):
            if not (len(peaks[a]) and len(peaks[b])):
                continue
            ra, rb = pixel_rays(peaks[a], cameras[a]), pixel_rays(peaks[b], cameras[b])
            na, nb = len(ra), len(rb)
            o = np.broadcast_to(np.stack([cameras[a].center_m, cameras[b].center_m]), (na, nb, 2, 3))
            d = np.stack([np.broadcast_to(ra[:, None], (na, nb, 3)), np.broadcast_to(rb[None], (na, nb, 3))], axis=-2)
            X = _intersect(o, d, np.ones((na, nb, 2)))
            ea = np.linalg.norm(project(X, cameras[a]) - peaks[a][:, None], axis=-1)
            eb = np.linalg.norm(project(X, cameras[b]) - peaks[b][None], axis=-1)
            inside = np.all((X >= box_m[0]) & (X <= box_m[1]), axis=-1)
            for i, j in zip(*np.nonzero((ea <= s.max_reproj_px) & (eb <= s.max_reproj_px) & inside)):
                pairs.append((a, int(i), b, int(j), X[i, j]))
    if C >= 3:  # a third view that agrees: prefer these points
        for a, i, b, j, X in pairs:
            if i in used[a] or j in used[b]:
                continue
            views = {a: i, b: j}
            for c in range(C):
                if c in views or not len(peaks[c]):
                    continue
                e = np.linalg.norm(peaks[c] - project(X, cameras[c]), axis=-1)
                cand = [int(q) for q in np.flatnonzero(e <= 2 * s.max_reproj_px) if int(q) not in used[c]]
                if len(cand) == 1:
                    views[c] = cand[0]
            if len(views) < 3:
                continue
            cams = sorted(views)
            X3, err = _triangulate(np.stack([peaks[c][views[c]] for c in cams]), cams, cameras)
            if err <= s.max_reproj_px:
                found.append((X3, {c: peaks[c][views[c]] for c in cams}))
                for c in cams:
                    used[c].add(views[c])
    for a, i, b, j, X in pairs:
        if i not in used[a] and j not in used[b]:
            found.append((X, {a: peaks[a][i], b: peaks[b][j]}))
    return found


def link_tracklets(points, *, settings: GapCloseSettings | None = None):
    """Link anonymous 3-D points of consecutive frames into tracklets (step 2 of the module docstring).

    Parameters
    ----------
    points : sequence of (n_t, 3) float ndarray, m
        Per frame, its anonymous points (frames in order, one entry per frame).

    Returns
    -------
    list of list of (frame, index)
        Each tracklet's frames and the index of its point in that frame,
        ``min_length`` frames or longer, in order of their first frame.

    Examples
    --------
    Two markers moving steadily 0.3 m apart, a third point only in frame 2:

    >>> t = np.arange(6)[:, None]
    >>> a, b = np.c_[0.05 * t, 0 * t, 0 * t + 1.0], np.c_[0.05 * t, 0 * t + 0.3, 0 * t + 1.0]
    >>> pts = [np.stack([a[i], b[i]]) for i in range(6)]
    >>> pts[2] = np.vstack([pts[2], [[2.0, 2.0, 2.0]]])
    >>> [[i for _, i in tr] for tr in link_tracklets(pts)]
    [[0, 0, 0, 0, 0, 0], [1, 1, 1, 1, 1, 1]]
    """
    s = settings or GapCloseSettings()
    T = len(points)
    P = [np.asarray(p, dtype=float).reshape(-1, 3) for p in points]
    claimed = [np.zeros(len(p), dtype=bool) for p in P]
    active: list[list[tuple[int, int]]] = []
    done: list[list[tuple[int, int]]] = []
    for t in range(T):
        # 1. extend tracklets that reached t - 1 by their constant-velocity prediction
        going, ending = [], []
        for tr in active:
            tb = tr[-1][0]
            if tb == t - 1:
                going.append(tr)
            elif tb < t:
                ending.append(tr)
        for tr in ending:
            active.remove(tr)
            done.append(tr)
        if going and len(P[t]):
            pred = np.stack([2 * P[tr[-1][0]][tr[-1][1]] - P[tr[-2][0]][tr[-2][1]] for tr in going])
            d = np.linalg.norm(pred[:, None] - P[t][None], axis=-1)
            ok = (d <= s.link_gate_m) & ~claimed[t][None]
            for g, tr in enumerate(going):  # one point for the tracklet, and the tracklet the point's only one
                js = np.flatnonzero(ok[g])
                if len(js) == 1 and ok[:, js[0]].sum() == 1:
                    tr.append((t, int(js[0])))
                    claimed[t][js[0]] = True
        # 2. start tracklets from unclaimed points with one smooth continuation over t + 1, t + 2
        if t + 2 >= T or not len(P[t]) or not len(P[t + 1]) or not len(P[t + 2]):
            continue
        free = np.flatnonzero(~claimed[t])
        starts = {}
        for i in free:
            p = P[t][i]
            q_ok = np.flatnonzero(np.linalg.norm(P[t + 1] - p, axis=-1) <= s.step_gate_m)
            triples = []
            for j in q_ok:
                if claimed[t + 1][j]:
                    continue
                q = P[t + 1][j]
                sec = np.linalg.norm(P[t + 2] - 2 * q + p, axis=-1)
                for r in np.flatnonzero(sec <= s.accel_gate_m):
                    triples.append((int(j), int(r)))
            if len({j for j, _ in triples}) == 1 and len({r for _, r in triples}) == 1:
                starts[int(i)] = triples[0]
        seconds = [j for j, _ in starts.values()]
        for i, (j, r) in starts.items():
            if seconds.count(j) == 1:
                claimed[t][i] = True
                claimed[t + 1][j] = True
                active.append([(t, i), (t + 1, j)])
    done.extend(active)
    done = [tr for tr in done if len(tr) >= s.min_length]
    return sorted(done, key=lambda tr: tr[0][0])


def _velocity(track, at: int, step: int):
    """Velocity (3,) m per frame at sample ``at`` of ``track`` (T, 3), from up to 3 samples towards ``-step``."""
    idx = [at]
    for _ in range(2):
        u = idx[-1] - step
        if 0 <= u < len(track) and np.isfinite(track[u]).all():
            idx.append(u)
        else:
            break
    if len(idx) == 1:
        return None
    t = np.array(idx, dtype=float)
    A = np.c_[t - t.mean(), np.ones(len(t))]
    coef = np.linalg.lstsq(A, track[idx], rcond=None)[0]
    return coef[0]


def _links(X, tracks, tri, s: GapCloseSettings):
    """Forward-in-time links {tracklet: landmark} of landmark tracks X (T, K, 3) to tracklets (T, 3) NaN-padded."""
    T, K, _ = X.shape
    gaps = []  # (k, t_end, t_resume)
    for k in range(K):
        ok = tri[:, k]
        for t in range(1, T):
            if ok[t - 1] and not ok[t]:
                after = np.flatnonzero(ok[t:])
                gaps.append((k, t - 1, t + int(after[0]) if after.size else T))
    starts = [int(np.flatnonzero(np.isfinite(y).all(axis=-1))[0]) for y in tracks]
    J = len(tracks)
    if not gaps or not J:
        return {}

    def cost(k, t_end, j):
        t0 = starts[j]
        g = t0 - t_end
        vk = _velocity(X[:, k], t_end, 1)
        vj = _velocity(tracks[j], t0, -1)
        if vk is None:
            vk = np.zeros(3)
        tm = 0.5 * (t_end + t0)
        a = X[t_end, k] + vk * (tm - t_end)
        b = tracks[j][t0] - vj * (t0 - tm)
        sigma = s.base_m + s.accel_m_per_frame2 * (0.5 * g) ** 2
        if g > s.neighbour_gap:  # the landmark went where its body segment went
            nb = neighbour(k, t_end, t0)
            if nb is not None:
                return float(np.linalg.norm(tracks[j][t0] - nb[0])) / (s.base_m + min(s.turn * nb[1], sigma - s.base_m))
        return float(np.linalg.norm(a - b)) / sigma

    def neighbour(k, t_end, t0):
        # (where the nearest landmark triangulated at both frames took landmark k, their distance) or None
        both = tri[t_end] & tri[t0]
        both[k] = False
        if not both.any():
            return None
        d = np.linalg.norm(X[t_end][both] - X[t_end, k], axis=-1)
        n = np.flatnonzero(both)[int(np.argmin(d))]
        return X[t_end, k] + X[t0, n] - X[t_end, n], float(np.min(d))

    def far_cost(k, t_end, j):
        # lost for long: anywhere within its distance to its nearest neighbour, which carried it
        nb = neighbour(k, t_end, starts[j])
        if nb is None:
            return 0.0
        return float(np.linalg.norm(tracks[j][starts[j]] - nb[0])) / (s.base_m + nb[1])

    rows = [(k, te, tr) for k, te, tr in gaps]
    M = np.full((len(rows), J), np.inf)
    rival = np.full((len(rows), J), np.inf)  # every landmark not triangulated at the tracklet's start
    for r, (k, te, tres) in enumerate(rows):
        for j in range(J):
            t0 = starts[j]
            if not (te < t0 < tres):
                continue
            end = int(np.flatnonzero(np.isfinite(tracks[j]).all(axis=-1))[-1])
            if t0 - te <= s.max_gap:
                c = cost(k, te, j)
                rival[r, j] = c
                if end < tres:
                    M[r, j] = c
            else:
                rival[r, j] = far_cost(k, te, j)
    starts_a = np.array(starts)
    ends_a = np.array([int(np.flatnonzero(np.isfinite(y).all(axis=-1))[-1]) for y in tracks])
    big = 1e6
    R = len(rows)
    A = np.full((R + J, J + R), big)
    A[:R, :J] = np.where(np.isfinite(M) & (M <= s.max_cost), M, big)
    A[:R, J:] = np.where(np.eye(R, dtype=bool), s.max_cost, big)
    A[R:, :J] = np.where(np.eye(J, dtype=bool), s.max_cost, big)
    A[R:, J:] = 0.0
    ri, ci = linear_sum_assignment(A)
    out = {}
    for r, j in zip(ri, ci):
        if r >= R or j >= J or A[r, j] >= big:
            continue
        c = M[r, j]
        # the landmark's alternatives: tracklets overlapping this one in time (later ones may be its next piece)
        overlap = (starts_a <= ends_a[j]) & (ends_a >= starts_a[j])
        overlap[j] = False
        second = min(np.min(M[r][overlap], initial=np.inf), np.min(np.delete(rival[:, j], r), initial=np.inf))
        if second < max(s.ratio * c, c + s.min_difference):
            continue
        k, te, tres = rows[r]
        if tres < T:  # where the landmark's track resumes, the tracklet must lead there
            end = int(np.flatnonzero(np.isfinite(tracks[j]).all(axis=-1))[-1])
            g = tres - end
            vj = _velocity(tracks[j], end, 1)
            vk = _velocity(X[:, k], tres, -1)
            if g <= s.max_gap and vj is not None and vk is not None:
                tm = 0.5 * (end + tres)
                d = np.linalg.norm(tracks[j][end] + vj * (tm - end) - (X[tres, k] - vk * (tres - tm)))
                if d > s.max_cost * (s.base_m + s.accel_m_per_frame2 * (0.5 * g) ** 2):
                    continue
        out[j] = k
    return out


def close_gaps_3d(frames, xy_px, status, cameras, keys, *, templates, settings: GapCloseSettings | None = None):
    """Key frames for landmarks every camera lost, from anonymous 3-D tracklets (see the module docstring).

    Parameters
    ----------
    frames : sequence of FrameSource, length C
    xy_px : (C, T, K, 2) float, px
    status : (C, T, K) int
    cameras : sequence of calib.Camera, length C
    keys : sequence of mapping int -> set of int, length C
        Per camera, each landmark's key frames (no anchor within ``anchor_spacing`` frames of one).
    templates : mapping (camera, landmark) -> (h, w) float32 ndarray
        The landmarks' appearance per camera; markers look alike, so each
        camera's detections use one of them, and each anchor is refined
        with its landmark's own.
    settings : GapCloseSettings, optional

    Returns
    -------
    list of dict int -> list of (frame, x_px, y_px, status)
        Per camera, the anchors per landmark (status ``TRACKED``).
    """
    s = settings or GapCloseSettings()
    xy, st = _check(xy_px, status, cameras)
    C, T, K, _ = xy.shape
    if len(frames) != C:
        raise ValueError(f"frames: expected one frame source per camera ({C}), got {len(frames)}")
    out: list[dict[int, list]] = [{} for _ in range(C)]
    conf = np.isin(st, CONFIDENT_2D) & np.isfinite(xy).all(axis=-1)
    X = track_positions_3d(xy, conf, cameras)
    tri = np.isfinite(X).all(axis=-1)
    tpl = {c: templates[(c, min(k for cc, k in templates if cc == c))] for c in range(C)
           if any(cc == c for cc, _ in templates)}
    if len(tpl) < 2 or tri.all() or not tri.any():
        return out
    # 1. anonymous 3-D points, frame by frame, where some landmark is not triangulated
    points: list[list] = [[] for _ in range(T)]
    for t in np.flatnonzero(~tri.all(axis=1)):
        lo, hi = max(0, t - s.region_frames), min(T, t + s.region_frames + 1)
        near = X[lo:hi][tri[lo:hi]]
        if not len(near):
            continue
        box = np.stack([near.min(axis=0) - s.margin_m, near.max(axis=0) + s.margin_m])
        corners = np.stack(np.meshgrid(*box.T, indexing="ij"), axis=-1).reshape(-1, 3)
        peaks = []
        for c in range(C):
            frame = read_frame(frames[c], t) if c in tpl else None
            if frame is None:
                peaks.append(np.zeros((0, 2)))
                continue
            pc = project(corners, cameras[c])
            h, w = frame.shape
            x0, y0 = np.maximum(np.nanmin(pc, axis=0), 0)
            x1, y1 = np.minimum(np.nanmax(pc, axis=0), (w - 1, h - 1))
            if not (x1 > x0 and y1 > y0):
                peaks.append(np.zeros((0, 2)))
                continue
            peaks.append(_detect(frame, tpl[c], (x0, y0, x1, y1), xy[c, t][conf[c, t]], s))
        points[t] = [p for p in _points_3d(peaks, cameras, box, s)
                     if not (tri[t].any() and np.min(np.linalg.norm(X[t][tri[t]] - p[0], axis=-1)) < s.other_landmark_m)]
    # 2. tracklets
    tracklets = link_tracklets([np.array([p[0] for p in pts]).reshape(-1, 3) for pts in points], settings=s)
    if not tracklets:
        return out
    tracks = np.full((len(tracklets), T, 3), np.nan)
    for j, tr in enumerate(tracklets):
        for t, i in tr:
            tracks[j, t] = points[t][i][0]
    # 3. gap closing, forwards and backwards in time
    fwd = _links(X, tracks, tri, s)
    bwd = _links(X[::-1], tracks[:, ::-1], tri[::-1], s)
    links = {}
    for j in set(fwd) | set(bwd):
        ks = {fwd.get(j), bwd.get(j)} - {None}
        if len(ks) == 1:
            links[j] = ks.pop()
    taken = {}
    for j, k in links.items():  # a landmark given two overlapping tracklets gets neither
        taken.setdefault(k, []).append(j)
    # 4. anchors
    last = [{k: sorted(keys[c].get(k, ())) for k in range(K)} for c in range(C)]
    for k, js in taken.items():
        spans = sorted((tracklets[j][0][0], tracklets[j][-1][0], j) for j in js)
        if any(a[1] >= b[0] for a, b in itertools.pairwise(spans)):
            continue
        for j in js:
            tr = tracklets[j]
            t_first = tr[0][0]
            for t, i in tr:
                if (t - t_first) % s.anchor_spacing:
                    continue
                for c, p in points[t][i][1].items():
                    if conf[c, t, k] or (c, k) not in templates or any(abs(u - t) < s.anchor_spacing for u in last[c][k]):
                        continue
                    frame = read_frame(frames[c], t)
                    if frame is None:
                        continue
                    m = match_template(frame, templates[(c, k)], centre_xy_px=tuple(p), search_radius_px=2)
                    if not m.found or m.score < s.min_score or math.dist(m.xy_px, p) > s.max_reproj_px:
                        continue
                    out[c].setdefault(k, []).append((int(t), float(m.xy_px[0]), float(m.xy_px[1]), int(Status.TRACKED)))
                    last[c][k] = sorted([*last[c][k], int(t)])
    return out
