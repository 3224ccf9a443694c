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
   ``partner_px_per_frame``);
2. **match** in every camera that has a template for the landmark (cut at
   its first key frame in that camera, at the centre of the marker under
   the click; reference and adaptive parts as in :func:`vision.track_camera`):
   ``TM_CCOEFF_NORMED`` in a window around the projected prediction; the
   candidates are the correlation peaks scoring at least
   ``candidate_score`` within the *gate* ``gate_px + coast_px_per_frame2 *
   (gap - 1)**2`` (at most ``max_gate_px``). A landmark followed in one view
   alone, or with no 3-D position yet, is predicted in 2-D from its own
   samples there (:func:`vision.motion.predict_position`). Within
   ``max_single_view_frames`` of a click, a camera's unbroken run from
   that click keeps its own continuation (the one candidate near its 2-D
   prediction, if there is only one) and holds it like a click: the other
   views must agree with it, not overrule it;
3. **choose** (:mod:`vision.joint_assign`): the cheapest hypothesis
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
   ``max_single_view_frames`` frames after two cameras last agreed on it,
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
background thread while this one is matched (``kinodigit.track_trial``
wraps them in :class:`vision.CachedFrames`: each is decoded once). Unreadable frames and bad
seeds are skipped and listed, as in :func:`vision.track_camera`.
"""

from __future__ import annotations

import concurrent.futures
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from calib import Camera, Status

from .frames import FrameError, FrameSource
from .joint_sweep import _run_sweep, _Template, _template
from .track import TrackResult, _parse_seeds, _reconcile
from .track_refine import symmetry_thresholds
from .track_settings import TrackerSettings

__all__ = ["JointSettings", "JointTrackResult", "track_joint"]

logger = logging.getLogger(__name__)



@dataclass(frozen=True)
class JointSettings:
    """Parameters of :func:`track_joint` (the module docstring says how each acts).

    Attributes
    ----------
    tracker : TrackerSettings
        Template sizes, score thresholds, seed snapping, symmetric
        refinement, the reported ``sigma_px`` and the 2-D gating of
        landmarks without a 3-D position.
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
    coast_px_per_frame2 : float
        Gate growth per frame squared since the last 3-D measurement, px
        (an unknown acceleration ``a`` moves a point ``a gap^2 dt^2 / 2``:
        at 100 frames/s and 250 px/m, 1 px per frame squared is
        80 m/s^2).
    max_gate_px : float
        Largest gate, px.
    partner_px_per_frame, max_partner_gate_px : float
        The gate of a landmark unseen for ``gap`` frames and predicted by its
        rigid partners (it keeps the offset it had from each when last
        seen) is ``gate_px + partner_px_per_frame * (gap - 1)``, at most
        ``max_partner_gate_px``, px.
    reacquire_after_frames : int
        A landmark matched again after more than this many frames unseen
        is re-acquired only if no other unaccounted-for landmark (not
        matched this frame) is predicted within its gate of the same
        candidates in every view: identical markers cannot be told apart.
    max_coast_frames : int
        Most frames a landmark no camera matches keeps a 3-D prediction.
    max_single_view_frames : int
        Most frames a landmark matched by one camera only is placed on its
        ray after two cameras last agreed on it.
    consistency_px : float
        Smallest reprojection error that drops a view from a landmark's 3-D
        position, px (the threshold is ``max(consistency_px, 3 sigma)``).
    ambiguity_lr : float
        Likelihood ratio the nearest candidate needs over the next one (and
        a landmark over another claiming the same peak), > 1.
    view_bonus : float
        Cost bonus, in units of ``2 ln(ambiguity_lr)``, of each further view
        that agrees in 3-D (:mod:`vision.joint_assign`).
    min_distance_m : float
        Two landmarks closer than this in 3-D are one marker seen twice, m:
        the one re-acquired (or both, if neither was followed without a
        break) is doubtful.
    require_partner : bool
        With ``rigid`` pairs: a landmark re-acquired after more than
        ``reacquire_after_frames`` unseen needs a rigid partner that two
        views agreed on to vouch for it (False: only partners that
        disagree refuse it).
    rigid_slack_m : float
        Extra tolerance, m, of the rigid-length test of hypotheses against
        the partners' predictions (module docstring).
    anchor_run_frames : int
        The backward sweep starts every landmark also at the last frame of
        each run of at least this many samples the forward sweep tracked
        (0: at the clicks only): a landmark the forward sweep found again
        late is followed back towards where it reappeared, and where both
        sweeps vouch for a sample they must agree.
    history_frames : int
        3-D samples the prediction is fitted to (>= 2).
    """

    tracker: TrackerSettings = field(default_factory=TrackerSettings)
    template_scale: float = 2.0
    candidate_score: float = 0.75
    min_score: float = 0.75
    gate_px: float = 8.0
    initial_gate_px: float = 10.0
    coast_px_per_frame2: float = 1.0
    max_gate_px: float = 20.0
    partner_px_per_frame: float = 2.0
    max_partner_gate_px: float = 40.0
    reacquire_after_frames: int = 2
    max_coast_frames: int = 15
    max_single_view_frames: int = 10
    consistency_px: float = 2.0
    ambiguity_lr: float = 100.0
    view_bonus: float = 3.0
    history_frames: int = 3
    anchor_run_frames: int = 3
    min_distance_m: float = 0.04
    rigid_slack_m: float = 0.015
    require_partner: bool = False

    def __post_init__(self):
        if not isinstance(self.tracker, TrackerSettings):
            raise TypeError(f"tracker: expected a TrackerSettings, got {type(self.tracker).__name__}")
        for name in ("min_score", "candidate_score", "template_scale", "partner_px_per_frame", "max_partner_gate_px",
                     "gate_px", "initial_gate_px", "coast_px_per_frame2", "max_gate_px", "consistency_px",
                     "ambiguity_lr", "view_bonus", "min_distance_m", "rigid_slack_m"):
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
        for name, low in (("max_coast_frames", 0), ("anchor_run_frames", 0), ("reacquire_after_frames", 0), ("max_single_view_frames", 0), ("history_frames", 2)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < low:
                raise ValueError(f"{name}: expected an integer >= {low}, got {v!r}")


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


def track_joint(frames, cameras, seeds, *, n_landmarks: int, rigid=None, settings: JointSettings | None = None,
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
    rigid : sequence of (int, int), optional
        Landmark pairs on one rigid segment (two markers of the forearm,
        the foot, the head). Their lengths are learnt from the tracks as
        they are made (:func:`vision.rigid.pair_lengths`); a landmark
        re-acquired after being unseen must keep them, and an unseen one is
        predicted from them (module docstring). None: no such tests.
    settings : JointSettings, optional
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
    C, K = len(cameras), int(n_landmarks)
    rigid = _check_rigid(rigid, K)
    skipped: list[list[str]] = [[] for _ in range(C)]
    keys = [_parse_seeds(seeds[c], K, T, sizes[c], skipped[c]) for c in range(C)]
    for c in range(C):
        for msg in skipped[c]:
            logger.warning("camera %s: %s", cameras[c].name, msg)
    shapes = [(h, w) for w, h in sizes]
    reader = _Frames(frames, shapes)
    try:
        templates = _first_templates(reader, keys, s.tracker, s.template_scale, C, skipped)
        done, total = [0], 2 * T

        def tick():
            done[0] += 1
            if progress is not None:
                progress(done[0], total)

        fwd = _run_sweep(reader, range(T), cameras, keys, templates, s, skipped, tick, T, K, rigid)
        back_keys, key_sigma = _anchors_from(fwd, keys, s.anchor_run_frames)
        bwd = _run_sweep(reader, range(T - 1, -1, -1), cameras, back_keys, templates, s, skipped, tick, T, K, rigid,
                         key_sigma)
    finally:
        reader.close()
    results = []
    n_flagged = 0
    for c in range(C):
        kk = {k: v for k, v in keys[c].items()}
        arr, gap = _reconcile(fwd.arr[c], bwd.arr[c], kk, s.tracker)
        if s.tracker.refine_symmetric and s.tracker.flag_asymmetric:
            # a marker's match that is not symmetric enough is pulled towards the part that shows: flagged
            # (after tracking: it did not change what was tracked)
            sym = np.fmin(fwd.sym[c], bwd.sym[c])
            tracked = arr.status == Status.TRACKED
            session = _marker_session(templates[c].values(), s.tracker)
            markers = np.array([k in templates[c] and (templates[c][k].marker or session) for k in range(K)])
            found = tracked & np.isfinite(sym) & (sym > -1.0)  # a centre of symmetry was found (else -1)
            limit = symmetry_thresholds(np.where(found, sym, np.nan), found, s.tracker)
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

