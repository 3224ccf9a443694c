"""Joint tracking in all calibrated cameras: every landmark followed in 3-D, matched in every view.

:func:`track_joint` tracks the landmarks of two or more calibrated cameras
together, frame by frame. Where :func:`vision.track_camera` must guess a
lost landmark's identity from its own camera alone, here its 3-D track says
where it is in every camera, even in the one that cannot see it: when it
comes out from behind a limb it is looked for exactly where the other
cameras (or its own 3-D motion) put it, and identical markers are told
apart by where they are in 3-D, not by how they look.

Per frame ``t`` of a sweep (forward from the first frame, then backward
from the last; a landmark of a camera joins a sweep at its key frames, and
the backward sweep also at the last frame of every run the forward sweep
tracked, ``anchor_run_frames``):

1. **predict** each landmark in 3-D: a least-squares polynomial (degree 2
   through the last ``history_frames`` positions two or more views agreed
   on, degree 1 once it has been unseen for more than two frames);
   ``gap`` is the number of frames since the last of them. A landmark
   unseen for two frames or more and with ``rigid`` partners that two
   views agreed on last frame moves with them instead: each partner ``j``
   predicts ``pred_j + X_k(t0) - X_j(t0)``, ``t0`` the last frame the
   landmark was seen (the mean is used, with a gate growing by
   ``partner_px_s``);
2. **match** in every camera that has a template for the landmark (cut at
   its first key frame in that camera, at the centre of the marker under
   the click; reference and adaptive parts as in :func:`vision.track_camera`):
   ``TM_CCOEFF_NORMED`` in a window around the projected prediction; the
   candidates are the correlation peaks scoring at least
   ``candidate_score`` within the *gate* ``gate_px + coast_px_s2 *
   ((gap - 1) / fps)**2`` (at most ``max_gate_px``). A landmark followed in one view
   alone, or with no 3-D position yet, is predicted in 2-D from its own
   samples there (:func:`vision.motion.predict_position`). Within
   ``max_single_view_s`` of a click, a camera's unbroken run from
   that click keeps its own continuation (the one candidate near its 2-D
   prediction, if there is only one) and holds it like a click: the other
   views must agree with it, not overrule it;
3. **choose** (:mod:`vision.multiview.assign`): the cheapest hypothesis
   (one candidate in some of the cameras; consistent views earn a bonus,
   distance from the prediction costs) unless a conflicting one is nearly
   as cheap (*ambiguous*: only the views no near-best hypothesis disputes
   are kept, such as a click or a camera's own track); hypotheses
   whose 3-D point breaks a rigid partner's length are dropped first.
   Peaks that another landmark took are removed and the ambiguous
   landmarks try again (three rounds). Then per camera: two landmarks on
   one peak, or a landmark whose match a nearer landmark's projection
   covers (*crowded*): the one in front keeps it; a match scoring below
   ``min_score`` is doubtful; every accepted match is moved to the marker's
   centre of symmetry, and a marker's match that is not symmetric (partly
   hidden) is fitted with the marker's radial profile from its click
   (:func:`vision.fit_marker`; ``tracker.fit_partial``) and doubtful only
   when the fit fails;
4. **triangulate** the accepted matches (least-squares ray intersection):
   a view whose reprojection error exceeds ``max(consistency_px, 3 sigma)``
   is dropped (the worst first, while three or more remain); two views
   that disagree are both doubtful. A landmark matched in one camera only
   is placed on that ray, nearest its prediction, for at most
   ``max_single_view_s`` after two cameras last agreed on it,
   or for as long as its unbroken run in that camera started at a click.
   A landmark seen again after more than ``reacquire_after_frames`` is
   kept only if no unaccounted-for landmark is predicted at its candidates
   and no rigid partner two views agree on puts it elsewhere
   (``require_partner``: and one does vouch for it); two landmarks closer
   than ``min_distance_m`` are one marker taken twice.

A click far from the landmark's predicted 3-D position restarts its motion
history (the motion before it was another marker's). A click on a whole
marker is kept at the marker's centre, one on a marker that is not whole
there where it was made (``tracker.fit_min_symmetry``).

Statuses per camera sample: ``SEEDED`` / ``CORRECTED`` at key frames;
``TRACKED`` for an accepted, consistent match; ``PREDICTED`` (flagged) for a
doubtful one (position: the match, or the projected prediction when the
match was ambiguous); ``LOST`` (NaN) where no candidate was found. The two
sweeps are reconciled as in :func:`vision.track_camera` (where both are
confident they must agree within ``fb_tolerance_px``), and a marker sample
whose symmetry score drops below its marker's typical score is flagged
(``tracker.flag_min_symmetry``, ``flag_symmetry_drop``; in a camera where
``tracker.marker_session_share`` of the landmarks are markers, every
landmark counts as one).

Frames are read once per sweep, the next frame of every camera in a
background thread while this one is matched (``vision.multiview.track_trial``
wraps them in :class:`vision.CachedFrames`: each is decoded once). Unreadable frames and bad
seeds are skipped and listed, as in :func:`vision.track_camera`.
"""

from __future__ import annotations

import collections
import concurrent.futures
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from calib import Camera, Status, project

from ..frames import FrameError, FrameSource
from ..marker_fit import MarkerProfile, fit_marker, marker_profile
from ..motion import predict_position
from ..subpixel import blob_scale, correlation_map, find_peaks, symmetric_centre
from ..track import TrackArrays, TrackResult, parse_seeds, reconcile_passes
from ..track_refine import fitted_sigma, symmetric_at, symmetry_thresholds
from ..track_settings import TrackerSettings
from ..track_state import Appearance, marker_template_half
from .assign import (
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
from .rigid import pair_lengths

__all__ = ["JointSettings", "JointTrackResult", "track_joint"]

logger = logging.getLogger(__name__)



@dataclass(frozen=True)
class JointSettings:
    """Parameters of :func:`track_joint` (the module docstring says how each acts).

    The settings it shares with the template tracker (template sizes, score
    thresholds, seed snapping, symmetric refinement, the reported
    ``sigma_px``) are :class:`TrackerSettings`, passed beside these
    (:func:`track_joint`'s ``tracker``).

    Attributes
    ----------
    template_scale : float
        The matching template's half size is this times the blob scale of
        the feature under the click (:func:`vision.subpixel.blob_scale`;
        2 holds a marker and its ring); 0 uses ``tracker.template_half_px``.
        Identity comes from the 3-D track here, so the template need not
        hold the landmark's surroundings.
    candidate_score : float
        Correlation peaks scoring less are not candidates at all (texture,
        a marker mostly hidden), in [-1, 1]; those between it and
        ``min_score`` can be chosen but are doubtful.
    min_score : float
        Correlation score a match needs to be vouched for, in [-1, 1]
        (``tracker.min_score`` is the template tracker's, whose context
        templates and loss tests differ; with the marker-sized template here
        and identity from 3-D, 0.75 keeps 85 % of the visible samples of the
        three-camera synthetic trial against 70 % at 0.85, with no more
        gross errors).
    gate_px : float
        Gate around a landmark's projected 3-D prediction, px.
    initial_gate_px : float
        The gate while the landmark's 3-D velocity is not known yet (one
        3-D sample), px.
    coast_px_s2 : float, px/s^2
        Gate growth with the squared time since the last 3-D measurement
        (an unknown acceleration ``a`` moves a point ``a gap^2 / 2``: at
        250 px/m, 10,000 px/s^2 is 80 m/s^2; 1 px per frame squared at 100
        frames/s).
    max_gate_px : float
        Largest gate, px.
    partner_px_s, max_partner_gate_px : float
        The gate of a landmark unseen for ``gap`` frames and predicted by its
        rigid partners (it keeps the offset it had from each when last
        seen) is ``gate_px + partner_px_s * (gap - 1) / fps``, at most
        ``max_partner_gate_px``, px (px/s for the growth).
    reacquire_after_frames : int
        A landmark matched again after more than this many frames unseen
        is re-acquired only if no other unaccounted-for landmark (not
        matched this frame) is predicted within its gate of the same
        candidates in every view: identical markers cannot be told apart.
    max_coast_s : float, s
        Longest a landmark no camera matches keeps a 3-D prediction.
    max_single_view_s : float, s
        Longest a landmark matched by one camera only is placed on its ray
        after two cameras last agreed on it.
    consistency_px : float
        Smallest reprojection error that drops a view from a landmark's 3-D
        position, px (the threshold is ``max(consistency_px, 3 sigma)``).
    ambiguity_lr : float
        Likelihood ratio the nearest candidate needs over the next one (and
        a landmark over another claiming the same peak), > 1.
    view_bonus : float
        Cost bonus, in units of ``2 ln(ambiguity_lr)``, of each further view
        that agrees in 3-D (:mod:`vision.multiview.assign`).
    min_distance_m : float
        Two landmarks closer than this in 3-D are one marker seen twice, m:
        the one re-acquired (or both, if neither was followed without a
        break) is doubtful.
    require_partner : bool
        With ``rigid`` pairs: a landmark re-acquired after more than
        ``reacquire_after_frames`` unseen needs a rigid partner that two
        views agreed on to vouch for it (False: only partners that
        disagree refuse it).
    anchor_run_frames : int
        The backward sweep starts every landmark also at the last frame of
        each run of at least this many samples the forward sweep tracked
        (0: at the clicks only): a landmark the forward sweep found again
        late is followed back towards where it reappeared, and where both
        sweeps vouch for a sample they must agree.
    history_frames : int
        3-D samples the prediction is fitted to (>= 2).
    """

    template_scale: float = 2.0
    candidate_score: float = 0.75
    min_score: float = 0.75
    gate_px: float = 8.0
    initial_gate_px: float = 10.0
    coast_px_s2: float = 10_000.0
    max_gate_px: float = 20.0
    partner_px_s: float = 200.0
    max_partner_gate_px: float = 40.0
    reacquire_after_frames: int = 2
    max_coast_s: float = 0.15
    max_single_view_s: float = 0.10
    consistency_px: float = 2.0
    ambiguity_lr: float = 100.0
    view_bonus: float = 3.0
    history_frames: int = 3
    anchor_run_frames: int = 3
    min_distance_m: float = 0.04
    require_partner: bool = False

    def __post_init__(self):
        for name in ("min_score", "candidate_score", "template_scale", "partner_px_s", "max_partner_gate_px",
                     "gate_px", "initial_gate_px", "coast_px_s2", "max_gate_px", "consistency_px",
                     "ambiguity_lr", "view_bonus", "min_distance_m", "max_coast_s", "max_single_view_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating) or not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: expected a finite number >= 0, got {v!r}")
        if not (self.candidate_score <= self.min_score <= 1):
            raise ValueError(f"min_score, candidate_score: expected candidate_score <= min_score <= 1, got "
                             f"{self.min_score!r} and {self.candidate_score!r}")
        if self.gate_px <= 0 or self.max_gate_px < self.gate_px:
            raise ValueError(f"gate_px, max_gate_px: expected 0 < gate_px <= max_gate_px, got {self.gate_px!r} "
                             f"and {self.max_gate_px!r}")
        if self.ambiguity_lr <= 1:
            raise ValueError(f"ambiguity_lr: expected a ratio > 1, got {self.ambiguity_lr!r}")
        for name in ("require_partner",):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: expected True or False, got {getattr(self, name)!r}")
        for name, low in (("anchor_run_frames", 0), ("reacquire_after_frames", 0), ("history_frames", 2)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < low:
                raise ValueError(f"{name}: expected an integer >= {low}, got {v!r}")


@dataclass(frozen=True)
class _PerFrame:
    """The per-second settings of :class:`JointSettings` in frames of one trial (``fps``)."""

    coast_px: float  # gate growth per frame squared, px
    partner_px: float  # gate growth per frame, px
    max_coast: int  # frames
    max_single_view: int  # frames


@dataclass(frozen=True)
class JointTrackResult:
    """The tracks of :func:`track_joint`.

    Attributes
    ----------
    cameras : tuple of TrackResult, length C
        Per camera ``(T, K, 2)`` positions px, ``(T, K)`` scores, sigma px,
        status codes and forward-backward gaps px, and what was skipped.
    points_m : (T, K, 3) float, m
        The forward sweep's 3-D positions (measured or placed on one ray);
        NaN elsewhere. For prediction only: the 3-D reconstruction is done
        later from the vouched-for 2-D samples.
    n_views : (T, K) int
        Cameras whose matches gave ``points_m``.
    doubts : dict
        How many camera samples of both sweeps were made doubtful, by
        reason (``ambiguous``, ``rival_landmark``, ``low_score``,
        ``asymmetric``, ``inconsistent_view``, ``dropped_in_fit``,
        ``stale_single``).
    """

    cameras: tuple
    points_m: np.ndarray
    n_views: np.ndarray
    doubts: dict


class _Frames:
    """Reads frame ``t`` of every camera, the next one in a background thread."""

    def __init__(self, frames, shapes):
        self.frames, self.shapes = frames, shapes
        self.pool = concurrent.futures.ThreadPoolExecutor(max_workers=1)

    def _read_all(self, t):
        out = []
        for c, f in enumerate(self.frames):
            try:
                img = np.asarray(f[t])
            except FrameError as exc:
                out.append(f"frame {t} skipped: {exc}")
                continue
            if img.shape != self.shapes[c]:
                out.append(f"frame {t} skipped: it is {img.shape[1] if img.ndim > 1 else '?'}x{img.shape[0]} px, "
                           f"expected {self.shapes[c][1]}x{self.shapes[c][0]} px")
                continue
            out.append(img.astype(np.float32, copy=False))
        return out

    def sweep(self, order):
        order = list(order)
        nxt = self.pool.submit(self._read_all, order[0]) if order else None
        for i, t in enumerate(order):
            imgs = nxt.result()
            nxt = self.pool.submit(self._read_all, order[i + 1]) if i + 1 < len(order) else None
            yield t, imgs

    def close(self):
        self.pool.shutdown(wait=True)

def _check_inputs(frames, cameras, seeds, n_landmarks, settings):
    s = JointSettings() if settings is None else settings
    if not isinstance(s, JointSettings):
        raise TypeError(f"settings: expected a JointSettings, got {type(settings).__name__}")
    cameras = list(cameras)
    if len(cameras) < 2 or not all(isinstance(c, Camera) for c in cameras):
        raise ValueError(f"cameras: expected two or more calib.Camera, got {len(cameras)} "
                         f"({', '.join(type(c).__name__ for c in cameras)})")
    frames, seeds = list(frames), list(seeds)
    if len(frames) != len(cameras) or len(seeds) != len(cameras):
        raise ValueError(f"frames, seeds: expected one per camera ({len(cameras)}), got {len(frames)} and {len(seeds)}")
    if isinstance(n_landmarks, bool) or not isinstance(n_landmarks, int | np.integer) or n_landmarks < 1:
        raise ValueError(f"n_landmarks: expected an integer >= 1, got {n_landmarks!r}")
    lengths = [len(f) for f in frames]
    if len(set(lengths)) != 1 or lengths[0] < 1:
        raise ValueError("frames: expected the same number (>= 1) of frames in every camera, got "
                         + ", ".join(f"{cam.name!r}: {n}" for cam, n in zip(cameras, lengths)))
    sizes = []
    for cam, f in zip(cameras, frames):
        size = tuple(f.image_size) if isinstance(f, FrameSource) else np.asarray(f[0]).shape[::-1]
        if tuple(size) != tuple(cam.image_size):
            raise ValueError(f"frames of camera {cam.name!r}: expected {cam.image_size[0]}x{cam.image_size[1]} px "
                             f"(its calibration), got {size[0]}x{size[1]} px")
        sizes.append(tuple(size))
    return s, cameras, frames, seeds, lengths[0], sizes


def _check_rigid(rigid, K: int) -> list[tuple[int, int]]:
    if rigid is None:
        return []
    out = []
    for pair in rigid:
        try:
            a, b = (int(v) for v in pair)
        except (TypeError, ValueError):
            raise ValueError(f"rigid: expected landmark index pairs (k, j), got {pair!r}") from None
        if not (0 <= a < K and 0 <= b < K) or a == b:
            raise ValueError(f"rigid: expected two different landmark indices in 0..{K - 1}, got {pair!r}")
        out.append((a, b))
    return out


def track_joint(frames, cameras, seeds, *, n_landmarks: int, fps: float, rigid=None,
                settings: JointSettings | None = None, tracker: TrackerSettings | None = None,
                progress: Callable[[int, int], object] | None = None) -> JointTrackResult:
    """Track the seeded landmarks of two or more calibrated cameras together, in 3-D.

    Parameters
    ----------
    frames : sequence of FrameSource (or of sequences of (H, W) float ndarray), length C
        Every camera's frames, all of the same length ``T``.
    cameras : sequence of calib.Camera, length C
        In the same order; their image sizes must be the frames'.
    seeds : sequence of mapping, length C
        Per camera ``landmark -> [(frame, x_px, y_px[, status]), ...]`` key
        frames, as for :func:`vision.track_camera`.
    n_landmarks : int
        ``K`` (>= 1).
    fps : float, frames/s
        The frame rate: the settings' times and rates are per second.
    rigid : sequence of (int, int), optional
        Landmark pairs on one rigid segment (two markers of the forearm,
        the foot, the head). Their lengths are learnt from the tracks as
        they are made (:func:`vision.multiview.rigid.pair_lengths`); a landmark
        re-acquired after being unseen must keep them, and an unseen one is
        predicted from them (module docstring). None: no such tests.
    settings : JointSettings, optional
    tracker : TrackerSettings, optional
        The template tracker's settings this tracker shares: template sizes,
        score thresholds, seed snapping, symmetric refinement, the reported
        ``sigma_px`` and the 2-D gating of landmarks without a 3-D position.
    progress : callable (done, total), optional
        Called after each frame of each sweep.

    Returns
    -------
    JointTrackResult

    Raises
    ------
    ValueError, TypeError
        For fewer than two cameras, frame counts or sizes that differ from
        the cameras', malformed seeds or settings. Bad seeds and unreadable
        frames are skipped instead (``TrackResult.skipped`` of the camera).
    """
    s, cameras, frames, seeds, T, sizes = _check_inputs(frames, cameras, seeds, n_landmarks, settings)
    if tracker is not None and not isinstance(tracker, TrackerSettings):
        raise TypeError(f"tracker: expected a TrackerSettings, got {type(tracker).__name__}")
    ts = tracker or TrackerSettings()
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a positive number of frames per second, got {fps!r}")
    fr = _PerFrame(coast_px=s.coast_px_s2 / fps ** 2, partner_px=s.partner_px_s / fps,
                   max_coast=round(s.max_coast_s * fps), max_single_view=round(s.max_single_view_s * fps))
    C, K = len(cameras), int(n_landmarks)
    rigid = _check_rigid(rigid, K)
    skipped: list[list[str]] = [[] for _ in range(C)]
    keys = [parse_seeds(seeds[c], K, T, sizes[c], skipped[c]) for c in range(C)]
    for c in range(C):
        for msg in skipped[c]:
            logger.warning("camera %s: %s", cameras[c].name, msg)
    shapes = [(h, w) for w, h in sizes]
    reader = _Frames(frames, shapes)
    try:
        templates = _first_templates(reader, keys, ts, s.template_scale, C, skipped)
        done, total = [0], 2 * T

        def tick():
            done[0] += 1
            if progress is not None:
                progress(done[0], total)

        fwd = _run_sweep(reader, range(T), cameras, keys, templates, s, ts, fr, skipped, tick, T, K, rigid)
        back_keys, key_sigma = _anchors_from(fwd, keys, s.anchor_run_frames)
        bwd = _run_sweep(reader, range(T - 1, -1, -1), cameras, back_keys, templates, s, ts, fr, skipped, tick, T, K,
                         rigid,
                         key_sigma)
    finally:
        reader.close()
    results = []
    n_flagged = 0
    for c in range(C):
        kk = {k: v for k, v in keys[c].items()}
        arr, gap = reconcile_passes(fwd.arr[c], bwd.arr[c], kk, ts)
        if ts.refine_symmetric and ts.flag_asymmetric:
            # a marker's match that is not symmetric enough is pulled towards the part that shows: flagged
            # (after tracking: it did not change what was tracked)
            sym = np.fmin(fwd.sym[c], bwd.sym[c])
            tracked = arr.status == Status.TRACKED
            session = _marker_session(templates[c].values(), ts)
            markers = np.array([k in templates[c] and (templates[c][k].marker or session) for k in range(K)])
            found = tracked & np.isfinite(sym) & (sym > -1.0)  # a centre of symmetry was found (else -1)
            limit = symmetry_thresholds(np.where(found, sym, np.nan), found, ts)
            low = tracked & ~(sym >= limit[None, :]) & np.isfinite(sym) & markers[None, :]
            arr.status[low] = int(Status.PREDICTED)
            n_flagged += int(low.sum())
        results.append(TrackResult(arr.xy, arr.score, arr.sigma, arr.status, gap, tuple(dict.fromkeys(skipped[c]))))
    doubts = fwd.doubts + bwd.doubts
    doubts["low_symmetry"] = n_flagged
    return JointTrackResult(tuple(results), fwd.X, fwd.nv.astype(int), dict(doubts))


def _marker_session(templates, s: TrackerSettings) -> bool:
    """Whether a camera's landmarks are all to be taken for markers (``s.marker_session_share`` of them are)."""
    flags = [tp.marker for tp in templates]
    return bool(flags) and sum(flags) >= s.marker_session_share * len(flags)


def _anchors_from(sweep, keys, min_run: int):
    """The backward sweep's key frames: the clicks, and the last frame of every run of ``min_run`` or more
    samples the forward sweep tracked (status TRACKED), with their sigmas."""
    out = [{k: dict(v) for k, v in kc.items()} for kc in keys]
    sigma: dict[tuple[int, int, int], float] = {}
    if min_run <= 0:
        return out, sigma
    for c, arr in enumerate(sweep.arr):
        tracked = arr.status == Status.TRACKED
        for k in range(tracked.shape[1]):
            col = tracked[:, k]
            ends = np.flatnonzero(col & ~np.r_[col[1:], False])
            starts = np.flatnonzero(col & ~np.r_[False, col[:-1]])
            for t0, t1 in zip(starts, ends):
                at = int(t1)
                if t1 - t0 + 1 >= min_run and at not in out[c].get(k, {}):
                    out[c].setdefault(k, {})[at] = (float(arr.xy[at, k, 0]), float(arr.xy[at, k, 1]),
                                                    int(Status.TRACKED))
                    sigma[(c, k, at)] = float(arr.sigma[at, k])
    return out, sigma


def _first_templates(reader: _Frames, keys, s: TrackerSettings, scale: float, C: int, skipped):
    """Each camera's template of each landmark, cut at its first key frame (decoded here once)."""
    out: list[dict[int, _Template]] = [{} for _ in range(C)]
    need: dict[int, list[tuple[int, int]]] = {}
    for c in range(C):
        for k, kf in keys[c].items():
            need.setdefault(min(kf), []).append((c, k))
    for t in sorted(need):
        imgs = reader._read_all(t)
        for c, k in need[t]:
            if isinstance(imgs[c], str):
                skipped[c].append(imgs[c])
                continue
            x, y, _ = keys[c][k][t]
            tpl, _ = _template(imgs[c], (x, y), s, scale)
            if tpl.app.flat:
                skipped[c].append(f"landmark {k}, frame {t}: seed ({x:g}, {y:g}) px is on a flat patch (no texture "
                                  "to match): not tracked")
                continue
            out[c][k] = tpl
    return out


# --- one sweep over the frames (the module docstring, steps 1-4) ---------------------------------------------

_CORRECTED = int(Status.CORRECTED)
_NOT_SYMMETRIC = -1.0  # the symmetry score recorded where no centre of symmetry was found near the match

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
        self.arr = [TrackArrays.empty(T, K) for _ in range(C)]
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
        self.rigid: dict = {}  # the given rigid pairs with their lengths so far (vision.multiview.rigid.pair_lengths)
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
            _, _, profile_sym = symmetric_at(frame, xy, sym_half, s)  # the refinement's test, for later samples
            if profile_sym >= s.fit_min_symmetry:
                try:
                    profile = marker_profile(frame, xy, radius_px=2.0 * sym_half)
                except ValueError:  # too near the border for the whole marker
                    profile = None
    if scale > 0:  # a round marker: the template holds it and its round surround, not the limb
        half = marker_template_half(frame, xy, half, s, scale_px=blob)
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


def _rigid_test(k: int, rigid: dict, pred3, since):
    """``fits(X)``: X is at every rigid partner's length from its prediction (partners two views agreed on last frame),
    within the pair's tolerance (:func:`kinematics.rigid_tolerance_m`)."""
    partners = [(pred3[j], length, tol) for j, length, tol in rigid.get(k, ())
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


def _run_sweep(reader: _Frames, order, cameras, keys, templates, js: JointSettings, s: TrackerSettings,
               fr: _PerFrame, skipped, tick, T: int, K: int, rigid, key_sigma=None) -> _Sweep:
    """One sweep over the frames in ``order`` (module docstring, steps 1-4).

    ``s``: the shared tracker settings; ``fr``: the per-second settings in frames of this trial.
    """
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
                elif gap3[k] > fr.max_coast:  # lost too long to extrapolate: look where it was last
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
                             and abs(t - sw.click_at[c][k]) <= fr.max_single_view)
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
                        gate = min(js.gate_px + fr.partner_px * (abs(t - sw.agreed[k]) - 1),
                                   js.max_partner_gate_px)
                    else:
                        gate = min(g0 + fr.coast_px * (gap - 1) ** 2, js.max_gate_px)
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
                                                     pred3[k], min_views=2 if sw.hist3[k] and gap3[k] > fr.max_coast else 1,
                                                     fits=_rigid_test(k, sw.rigid, pred3, since))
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
        near = {k: X for k, X in near.items() if X is not None and gap3[k] <= fr.max_coast}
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
                    centre_sym, sg_sym, sym = symmetric_at(img, cand.xy, tpl[c][k].sym_half, s)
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
                fresh = sw.agreed[k] is not None and abs(t - sw.agreed[k]) <= fr.max_single_view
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
