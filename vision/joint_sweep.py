"""One sweep of :func:`vision.track_joint` over the frames (its module docstring, steps 1-4)."""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from calib import Status, project

from .joint_assign import (
    Cand,
    Geometry,
    choose,
    crowded,
    exclude_3d,
    exclude_shared,
    unproven,
    with_rays,
    without_taken,
)
from .marker_fit import MarkerProfile, fit_marker, marker_profile
from .motion import predict_position
from .rigid import pair_lengths
from .subpixel import blob_scale, correlation_map, find_peaks, symmetric_centre
from .track import _Arrays
from .track_refine import _symmetric, fitted_sigma
from .track_settings import TrackerSettings
from .track_state import Appearance

__all__: list[str] = []  # internal to vision.joint

_CORRECTED = int(Status.CORRECTED)
_NOT_SYMMETRIC = -1.0  # the symmetry score recorded where no centre of symmetry was found near the match

if TYPE_CHECKING:  # pragma: no cover
    from .joint import JointSettings, _Frames


@dataclass
class _Template:
    app: Appearance  # reference and adaptive matching templates
    sym_half: int
    marker: bool  # the key-frame patch is point-symmetric: a marker
    profile: MarkerProfile | None = None  # its radial profile, to fit where it is partly hidden
    profile_sym: float = math.nan  # the symmetry score of the click that gave the profile
    click_sym: float = math.nan  # the symmetry score of the snap at the click (its template-sized patch)


class _Sweep:
    """State of one sweep over the frames (3-D histories, 2-D histories, arrays)."""

    def __init__(self, C: int, T: int, K: int):
        self.arr = [_Arrays.empty(T, K) for _ in range(C)]
        self.X = np.full((T, K, 3), np.nan)
        self.nv = np.zeros((T, K), dtype=np.int16)
        self.hist3: list[list] = [[] for _ in range(K)]
        self.agreed = [None] * K  # last frame two views agreed
        self.hist2: list[list[list]] = [[[] for _ in range(K)] for _ in range(C)]
        self.active = [[False] * K for _ in range(C)]
        # frame of the last sample of an unbroken run of accepted samples from a click, per camera and landmark:
        # such a run vouches for its identity in that view without the other cameras (as vision.track_camera)
        self.from_click: list[list] = [[None] * K for _ in range(C)]
        self.click_at: list[list] = [[None] * K for _ in range(C)]  # the frame of the click that began that run
        self.sym = [np.full((T, K), np.nan) for _ in range(C)]  # symmetry score of each refined match
        self.rigid: dict = {}  # the given rigid pairs with their lengths so far (vision.rigid.pair_lengths)
        self.doubts: collections.Counter = collections.Counter()  # why samples were doubtful


def _predict3(hist, t: int, n: int):
    """(prediction (3,), frames since the last sample, samples used) from ``hist`` [(t, X)]."""
    if not hist:
        return None, math.inf, 0
    h = hist[-n:]
    ts = np.array([p[0] for p in h], float)
    Xs = np.array([p[1] for p in h])
    gap = abs(t - ts[-1])
    if len(h) == 1 or abs(ts[-1] - ts[-2]) > 3:
        return Xs[-1], gap, 1
    deg = 2 if len(h) >= 3 and gap <= 2 else 1  # coasting: no acceleration extrapolated
    if deg == 1:
        h, ts, Xs = h[-2:], ts[-2:], Xs[-2:]
    tt = ts - ts[-1]
    V = np.vander(tt, deg + 1)
    coef, *_ = np.linalg.lstsq(V, Xs, rcond=None)
    return (np.vander(np.array([t - ts[-1]], float), deg + 1) @ coef)[0], gap, len(h)


def _template(frame, xy, s: TrackerSettings, scale: float) -> tuple[_Template, tuple[float, float]]:
    blob = blob_scale(frame, xy)
    half = s.template_half_px
    if scale > 0:
        half = int(min(max(round(scale * blob), 3), 2 * s.template_half_px))
    marker = False
    sym_half = max(3, round(1.5 * blob))
    profile, profile_sym, click_sym = None, math.nan, math.nan
    if s.snap_seeds_px > 0:
        snapped, click_sym = symmetric_centre(frame, xy, half_px=half, max_shift_px=s.snap_seeds_px,
                                              min_symmetry=s.snap_min_symmetry)
        marker = bool(click_sym >= s.snap_min_symmetry)
        xy = snapped
        if s.refine_symmetric and s.fit_partial and click_sym >= s.fit_min_symmetry:
            _, _, profile_sym = _symmetric(frame, xy, sym_half, s)  # the refinement's test, for later samples
            if profile_sym >= s.fit_min_symmetry:
                try:
                    profile = marker_profile(frame, xy, radius_px=2.0 * sym_half)
                except ValueError:  # too near the border for the whole marker
                    profile = None
    return _Template(Appearance(frame, xy, half, s), sym_half, marker, profile, profile_sym, click_sym), xy


def _partner_prediction(k: int, sw: _Sweep, pred3, since):
    """Landmark ``k`` where its rigid partners followed without a break carry it, or None.

    Each partner ``j`` predicts ``pred3[j] + X_k(t0) - X_j(t0)``, ``t0`` the
    last frame two or more cameras agreed on ``k`` (with ``j`` measured
    too); the mean of the predictions is returned.
    """
    t0 = sw.agreed[k]
    preds = [pred3[j] + (sw.X[t0, k] - sw.X[t0, j]) for j, _, _ in sw.rigid.get(k, ())
             if pred3[j] is not None and since[j] <= 1 and sw.nv[t0, j] >= 2 and np.isfinite(sw.X[t0, j]).all()]
    return np.mean(preds, axis=0) if preds else None


def _rigid_test(k: int, rigid: dict, pred3, since, slack_m: float):
    """``fits(X)``: X is at every rigid partner's length from its prediction (partners two views agreed on last frame)."""
    partners = [(pred3[j], length, tol + slack_m) for j, length, tol in rigid.get(k, ())
                if pred3[j] is not None and since[j] <= 1]
    if not partners:
        return None
    return lambda X: all(abs(float(np.linalg.norm(X - P)) - length) <= tol for P, length, tol in partners)


def _gate2d(hist, t, s: TrackerSettings, initial_px: float):
    """(predicted point, gate) of a landmark followed in one view, in 2-D (gate ``initial_px`` without a velocity)."""
    pred = predict_position(hist, t, use_acceleration=s.motion_model == "acceleration")
    speed = pred.speed_px if pred.has_velocity else 0.0
    gate = s.max_jump_px + s.jump_speed_factor * speed if pred.has_velocity else float(initial_px)
    return pred.xy_px, gate


def _candidates(img, tp: _Template, centre, gate: float, s: TrackerSettings, min_score: float):
    """[(distance px, (x, y), score, sigma)] of the peaks scoring ``min_score`` within ``gate`` of ``centre``, nearest first."""
    h, w = img.shape
    half = tp.app.half
    if not (half <= centre[0] <= w - 1 - half and half <= centre[1] <= h - 1 - half):
        return None
    smap = correlation_map(img, tp.app.template(), centre_xy_px=centre, search_radius_px=math.ceil(gate) + 2,
                           min_contrast=tp.app.min_contrast)
    if smap.failure:
        return None
    out = []
    for i, j, sc in find_peaks(smap.scores, min_separation_px=max(s.min_separation_px, 2.0), max_peaks=6):
        if sc < min_score:
            break
        x0, y0 = smap.xy_px(i, j)
        if math.hypot(x0 - centre[0], y0 - centre[1]) > gate + 1.5:
            continue
        m = smap.match((i, j))
        if not m.found:
            continue
        d = math.hypot(m.xy_px[0] - centre[0], m.xy_px[1] - centre[1])
        if d <= gate:
            out.append((d, m.xy_px, m.score, m.sigma_px))
    out.sort(key=lambda r: r[0])
    return out


def _run_sweep(reader: _Frames, order, cameras, keys, templates, js: JointSettings, skipped, tick, T: int,
               K: int, rigid, key_sigma=None) -> _Sweep:
    """One sweep over the frames in ``order`` (module docstring, steps 1-4)."""
    s = js.tracker
    C = len(cameras)
    sw = _Sweep(C, T, K)
    geo = Geometry(cameras, js)
    n_done = 0
    tpl = [dict(t) for t in templates]
    prev = None  # the previous frame of the sweep
    for t, imgs in reader.sweep(order):
        tick()
        pred3, gap3, n3 = [None] * K, [math.inf] * K, [0] * K
        P = np.full((K, 3), np.nan)
        for k in range(K):
            pred3[k], gap3[k], n3[k] = _predict3(sw.hist3[k], t, js.history_frames)
        by_partner = [False] * K
        since = [abs(t - sw.agreed[k]) if sw.agreed[k] is not None else math.inf for k in range(K)]
        for k in range(K):
            if sw.hist3[k] and gap3[k] >= 2 and since[k] < math.inf:  # unseen:
                Xp = _partner_prediction(k, sw, pred3, since)  # it moves with its rigid partners
                if Xp is not None:
                    pred3[k], by_partner[k] = Xp, True
                elif gap3[k] > js.max_coast_frames:  # lost too long to extrapolate: look where it was last
                    pred3[k] = sw.hist3[k][-1][1]
            if pred3[k] is not None:
                P[k] = pred3[k]
        proj = [project(P, cam) for cam in cameras]
        cands: list[dict[int, list[Cand]]] = [{} for _ in range(K)]  # k -> c -> candidates
        tracked_somewhere = [set() for _ in range(C)]
        gates: list[dict[int, tuple]] = [{} for _ in range(C)]
        for c in range(C):
            img = imgs[c]
            if isinstance(img, str):
                skipped[c].append(img)
                continue
            need: list[int] = []
            for k in range(K):
                kf = keys[c].get(k, {})
                if t in kf:  # a key frame: the click (re-)anchors the landmark in this camera
                    x, y, code = kf[t]
                    new, xy = _template(img, (x, y), s, js.template_scale)
                    if not new.app.flat:
                        old = tpl[c].get(k)
                        if new.profile is None and old is not None and old.profile is not None:
                            new = replace(new, profile=old.profile, profile_sym=old.profile_sym)  # keep the whole view
                        tpl[c][k] = new
                    ks = key_sigma.get((c, k, t), s.seed_sigma_px) if key_sigma else s.seed_sigma_px
                    if not new.click_sym >= s.fit_min_symmetry:  # not a whole marker there: the click as it is
                        xy = (x, y)
                    cands[k][c] = [Cand(0.0, xy, 1.0, ks, 1.0, code, (x, y))]
                    need.append(k)
                    sw.active[c][k] = True
                    continue
                tp = tpl[c].get(k)
                if tp is None:
                    continue
                h2 = sw.hist2[c][k]
                click_run = (sw.from_click[c][k] == prev and h2 and abs(t - h2[-1][0]) == 1
                             and sw.click_at[c][k] is not None
                             and abs(t - sw.click_at[c][k]) <= js.max_single_view_frames)
                if click_run:  # a fresh run from a click in this view: its own continuation, held against the others
                    centre, gate = _gate2d(h2, t, s, js.initial_gate_px)
                    found = _candidates(img, tp, centre, min(gate, js.gate_px), s, js.candidate_score)
                    if found and (len(found) == 1 or found[1][0] - found[0][0] >= s.min_separation_px):
                        d, xy, sc, sg = found[0]
                        gates[c][k] = (centre, min(gate, js.gate_px))
                        tracked_somewhere[c].add(k)
                        cands[k][c] = [Cand(d, xy, sc, sg, (gate / 3.0) ** 2, vouched=True)]
                        need.append(k)
                        continue
                if gap3[k] >= 2 and h2 and abs(t - h2[-1][0]) == 1:  # followed in this view alone: in 2-D
                    centre, gate = _gate2d(h2, t, s, js.initial_gate_px)
                    gate = min(gate, js.max_gate_px)
                elif pred3[k] is not None and np.isfinite(proj[c][k]).all():
                    centre = (float(proj[c][k][0]), float(proj[c][k][1]))
                    g0 = js.gate_px if n3[k] >= 2 else js.initial_gate_px
                    gap = gap3[k]
                    if not (h2 and abs(t - h2[-1][0]) == 1) and sw.agreed[k] is not None:
                        gap = max(gap, abs(t - sw.agreed[k]))  # placed on another camera's ray since: depth unsure
                    if by_partner[k]:  # the segment turns while unseen
                        gate = min(js.gate_px + js.partner_px_per_frame * (abs(t - sw.agreed[k]) - 1),
                                   js.max_partner_gate_px)
                    else:
                        gate = min(g0 + js.coast_px_per_frame2 * (gap - 1) ** 2, js.max_gate_px)
                elif sw.active[c][k] and sw.hist2[c][k]:
                    centre, gate = _gate2d(sw.hist2[c][k], t, s, js.initial_gate_px)
                    gate = min(gate, js.max_gate_px)
                else:
                    continue
                gates[c][k] = (centre, gate)
                found = _candidates(img, tp, centre, gate, s, js.candidate_score)
                if found is None:
                    continue
                tracked_somewhere[c].add(k)
                var = (gate / 3.0) ** 2
                cands[k][c] = [Cand(d, xy, sc, sg, var) for d, xy, sc, sg in found]
                need.append(k)
            flat = with_rays([v for k in need for v in cands[k][c]], cameras[c])  # one call per camera
            for k in need:
                n = len(cands[k][c])
                cands[k][c], flat = flat[:n], flat[n:]
        accepted: list[dict[int, Cand]] = [{} for _ in range(C)]
        doubtful: list[dict[int, tuple]] = [{} for _ in range(C)]
        todo = list(range(K))
        chosen_X: dict[int, np.ndarray] = {}
        for _ in range(3):  # peaks a landmark took are not another's: the ambiguous ones try again without them
            taken = [[v.xy for v in acc.values()] for acc in accepted]
            again = []
            for k in todo:
                chosen, X, doubt, ambiguous = choose(without_taken(cands[k], taken, s.min_separation_px), geo,
                                                     pred3[k], min_views=2 if sw.hist3[k] and gap3[k] > js.max_coast_frames else 1,
                                                     fits=_rigid_test(k, sw.rigid, pred3, since, js.rigid_slack_m))
                if not ambiguous and X is not None and js.reacquire_after_frames < gap3[k] < math.inf:
                    # re-acquired after frames unseen: another unaccounted-for landmark could be there too
                    others = [j for j in range(K) if j != k and all(j not in acc for acc in accepted)]
                    if any(all(j in gates[c] and math.dist(v.xy, gates[c][j][0]) <= gates[c][j][1]
                               for c, v in chosen.items()) for j in others):
                        ambiguous = True
                        doubt = {c: v.doubt() for c, v in chosen.items() if not v.held}
                        chosen = {c: v for c, v in chosen.items() if v.held}
                        sw.doubts['rival_landmark'] += 1
                if ambiguous:
                    again.append(k)
                    for c, d in doubt.items():
                        doubtful[c][k] = d
                        sw.doubts['ambiguous'] += 1
                    for c, cand in chosen.items():  # the clicks: never doubted
                        accepted[c][k] = cand
                    continue
                for c in range(C):
                    doubtful[c].pop(k, None)
                chosen_X[k] = X
                for c, cand in chosen.items():
                    accepted[c][k] = cand
                for c, d in doubt.items():
                    doubtful[c][k] = d
                    sw.doubts['inconsistent_view'] += 1
            if len(again) == len(todo):
                break
            todo = again
        near = {k: chosen_X[k] if chosen_X.get(k) is not None else pred3[k] for k in range(K)}
        near = {k: X for k, X in near.items() if X is not None and gap3[k] <= js.max_coast_frames}
        for c in range(C):
            exclude_shared(c, accepted[c], doubtful[c], s.min_separation_px, geo.two_ln, near, geo)
            sw.doubts['crowded'] += crowded(c, accepted[c], doubtful[c], near, geo, s.min_separation_px)
            img = imgs[c]
            for k, cand in list(accepted[c].items()):
                if cand.key:
                    continue
                if cand.score < js.min_score:
                    doubtful[c][k] = accepted[c].pop(k).doubt()
                    sw.doubts['low_score'] += 1
                    continue
                if s.refine_symmetric:
                    centre_sym, sg_sym, sym = _symmetric(img, cand.xy, tpl[c][k].sym_half, s)
                    sw.sym[c][t, k] = sym if centre_sym is not None else _NOT_SYMMETRIC
                    prof = tpl[c][k].profile
                    if prof is not None and not (centre_sym is not None
                                                 and sym >= tpl[c][k].profile_sym - s.fit_symmetry_drop):
                        fit = fit_marker(img, cand.xy, prof, noise=s.fit_noise, min_inliers=s.fit_min_inliers)
                        if fit.ok:  # partly hidden: centred on the part that shows, exempt from the symmetry flag
                            sw.sym[c][t, k] = np.inf
                            accepted[c][k] = cand.fitted(fit.xy_px, fitted_sigma(fit, s))
                            sw.doubts['fitted'] += 1
                            continue
                    if prof is None and s.fit_partial and centre_sym is not None and sym >= s.fit_track_symmetry:
                        try:  # no whole view at the click: the first whole one tracked gives the profile
                            tpl[c][k] = replace(tpl[c][k], profile=marker_profile(
                                img, centre_sym, radius_px=2.0 * tpl[c][k].sym_half), profile_sym=sym)
                        except ValueError:  # too near the border for the whole marker
                            pass
                    if centre_sym is None:
                        if tpl[c][k].marker and s.flag_asymmetric:
                            doubtful[c][k] = accepted[c].pop(k).doubt()
                            sw.doubts['asymmetric'] += 1
                        continue
                    accepted[c][k] = cand.moved(centre_sym, sg_sym)
            moved = [k for k, v in accepted[c].items() if v.ray is None]
            for k, v in zip(moved, with_rays([accepted[c][k] for k in moved], cameras[c])):
                accepted[c][k] = v
        measured: dict[int, tuple] = {}
        for k in range(K):
            views = {c: accepted[c][k] for c in range(C) if k in accepted[c]}
            X, used, dropped = geo.fit(views)
            for c in dropped:
                doubtful[c][k] = accepted[c].pop(k).doubt()
                sw.doubts['dropped_in_fit'] += 1
            if X is None and len(used) == 1 and pred3[k] is not None:
                c = used[0]
                fresh = sw.agreed[k] is not None and abs(t - sw.agreed[k]) <= js.max_single_view_frames
                if fresh or accepted[c][k].key or sw.from_click[c][k] == prev:
                    X = geo.on_ray(c, accepted[c][k].xy, pred3[k])
                else:  # one view, its 3-D too stale to vouch for the identity
                    doubtful[c][k] = accepted[c].pop(k).doubt()
                    sw.doubts['stale_single'] += 1
                    used = []
            if X is not None:
                measured[k] = (X, used)
        # frames since the last 3-D sample, for the re-acquisition tests: 0 for a first 3-D position
        # (each view tracked from its own click) and at key frames (a click is not re-acquired)
        regap = [0.0 if not sw.hist3[k] or any(accepted[c][k].key for c in used if k in accepted[c])
                 else gap3[k] for k, (X, used) in ((k, measured.get(k, (None, ()))) for k in range(K))]
        if rigid and n_done % 5 == 0:
            sw.rigid = pair_lengths(np.where((sw.nv >= 2)[..., None], sw.X, np.nan), rigid)
        n_done += 1
        if rigid:
            for k in unproven(measured, regap, sw.rigid, js.reacquire_after_frames, require=js.require_partner):
                for c in measured.pop(k)[1]:
                    if k in accepted[c] and not accepted[c][k].held:
                        doubtful[c][k] = accepted[c].pop(k).doubt()
                        sw.doubts['rigid'] += 1
        for k in exclude_3d(measured, pred3, regap, js.min_distance_m, js.reacquire_after_frames):
            for c in measured.pop(k)[1]:
                if k in accepted[c] and not accepted[c][k].held:
                    doubtful[c][k] = accepted[c].pop(k).doubt()
                    sw.doubts['same_place_3d'] += 1
        for k, (X, used) in measured.items():
            sw.X[t, k] = X
            sw.nv[t, k] = len(used)
            clicked = any(k in accepted[c] and accepted[c][k].key for c in used)
            if clicked and pred3[k] is not None and np.linalg.norm(X - pred3[k]) > js.min_distance_m:
                sw.hist3[k].clear()  # a click that puts it elsewhere: the motion before it was another's
            if len(used) >= 2:  # the predictions follow what two views agree on, not one ray's guessed depth
                sw.hist3[k].append((t, X))
                del sw.hist3[k][:-js.history_frames]
                sw.agreed[k] = t
        for c in range(C):
            a = sw.arr[c]
            for k, cand in accepted[c].items():
                if not cand.key:
                    tpl[c][k].app.update(imgs[c], cand.xy)
                if cand.key or cand.fit:  # a click's sigma, or a fit's reported one
                    sigma = cand.sigma
                else:
                    sigma = math.hypot(s.sigma_scale * cand.sigma, s.sigma_floor_px)
                # a click on a marker is kept at the marker's centre (cand.xy, as vision.track_camera does);
                # a correction exactly where it was made
                at = cand.click if cand.code == _CORRECTED else cand.xy
                a.store(t, k, cand.code, at, cand.score, sigma)
                if cand.key:
                    sw.click_at[c][k] = t
                if cand.key or sw.from_click[c][k] == prev:
                    sw.from_click[c][k] = t
                h = sw.hist2[c][k]
                if h and (abs(t - h[-1][0]) > 2 or (cand.key and math.dist(cand.xy, h[-1][1]) > js.max_gate_px)):
                    h.clear()  # a break, or a click far from where the view's track was
                h.append((t, cand.xy))
                del h[:-3]
            for k, (xy, sc, sg) in doubtful[c].items():
                a.store(t, k, Status.PREDICTED, xy, sc, sg)
            for k in tracked_somewhere[c]:
                if k not in accepted[c] and k not in doubtful[c]:
                    a.store(t, k, Status.LOST, (math.nan, math.nan), math.nan, math.nan)
        prev = t
    return sw
