"""Tracking a whole trial: every camera (in parallel), cross-checked and re-anchored across cameras.

:func:`track_trial` runs :func:`vision.track_camera` on every camera, one
process per camera up to ``workers`` (:mod:`vision.multiview.workers`: they
end with the process that started them), each frame decoded once per camera
(:class:`vision.CachedFrames`, cache files under ``out/.cache/``). Then,
with two or more calibrated cameras, it alternates (``rounds`` times at
most) between

1. :func:`vision.multiview.find_anchors`: where a camera lost a
   landmark that two other cameras see, a single clear match at the point
   they predict becomes a key frame of that camera (status ``TRACKED``);
   :func:`vision.multiview.find_anchors_3d`: where no two cameras see
   it, the landmark's own 3-D motion says where to look in all of them;
2. re-tracking the cameras that got new key frames,

and finally flags (``PREDICTED``) every tracked run that the other
cameras contradict (:func:`vision.multiview.verify_runs`) or that breaks
the body's rigid pairs (:func:`vision.multiview.rigid_check`), then
completes lost and flagged samples from named marker tracklets
(:func:`vision.multiview.complete_tracks`).

With ``method="joint"``, and by default (``"auto"``) with three or more
cameras, the joint 3-D tracker (:func:`vision.multiview.track_joint`,
:func:`run_joint`) replaces the per-camera tracking and the rounds. On the
issue-3 benchmark protocol (one click per landmark per camera, no further
clicks) it follows half again as many visible samples as the per-camera
template tracker with three cameras, with no unflagged gross error either
(``benchmarks/results/track_joint.md``). With two cameras a wrong pair of
markers agrees with itself too often: there ``auto`` keeps the template
tracker.

Every camera's result of every round is saved as it is made
(``out/.tracking/<camera>-r<round>.npz``, atomically, with a key made of
the camera's key frames, the tracker settings and the frame files' sizes
and times), and the joint tracker's as ``out/.tracking/joint.npz`` (keyed
by the frames, seeds, both trackers' settings and the rigid pairs): an
interrupted run started again loads what is done and goes on from there.
The finished result (after the cross-checks and the tracklet completion)
is saved as ``out/.tracking/trial.npz``, keyed by everything it depends on
(frames, cameras, seeds, settings, rigid pairs, fps): ``kinodigit run``
after ``kinodigit track`` loads it instead of completing the tracks again.
"""

from __future__ import annotations

import concurrent.futures
import hashlib
import io
import json
import logging
import math
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from calib import Status, atomic_write_bytes, vouched

from ..cache import CachedFrames
from ..frames import open_frames
from ..track import TrackResult, track_camera
from ..track_settings import TrackerSettings
from .anchors import find_anchors, find_anchors_3d, seed_templates
from .body_check import BodyCheckSettings, rigid_check
from .completion import complete_tracks
from .crosscheck import MultiviewSettings, verify_runs
from .joint import JointSettings, track_joint
from .naming import TrackletSettings
from .residuals import PairAgreement, calibrate_sigma, camera_agreement
from .workers import process_pool

__all__ = ["JOINT_METHODS", "TrackingSettings", "TrialTracks", "run_joint", "track_trial", "track_summary"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrialTracks:
    """The 2-D tracks of every camera of a trial (C cameras, T frames, K landmarks).

    Attributes
    ----------
    xy_px : (C, T, K, 2) float, px
    score, sigma_px, fb_gap_px : (C, T, K) float
    status : (C, T, K) int8
    flagged : (C, T, K) bool
        Samples flagged by the cross-check (their status is ``PREDICTED``).
    anchors : tuple of dict
        Per camera, the key frames the cross-camera re-acquisition added.
    skipped : tuple of str
        What was skipped and why, each naming its camera.
    rounds : int
        Re-anchoring rounds run.
    timings_s : dict
    agreement : tuple of PairAgreement
        Every camera pair's epipolar agreement over the vouched-for samples
        (:func:`vision.multiview.camera_agreement`; empty with one camera).
    sigma_factors : (K,) float ndarray or None
        The factors each landmark's ``sigma_px`` was calibrated by
        (:func:`vision.multiview.calibrate_sigma`), or None where it was not.
    """

    xy_px: np.ndarray
    score: np.ndarray
    sigma_px: np.ndarray
    status: np.ndarray
    fb_gap_px: np.ndarray
    flagged: np.ndarray
    anchors: tuple
    skipped: tuple
    rounds: int
    timings_s: dict
    agreement: tuple = ()
    sigma_factors: np.ndarray | None = None


def _fingerprint(path: Path) -> list:
    p = Path(path)
    files = sorted(p.iterdir()) if p.is_dir() else [p]
    return [[f.name, f.stat().st_size, f.stat().st_mtime_ns] for f in files if f.is_file()]


def _job_key(frames_path, seeds_c, n_landmarks, settings) -> str:
    blob = json.dumps({"frames": _fingerprint(frames_path), "seeds": {str(k): sorted(v) for k, v in seeds_c.items()},
                       "n_landmarks": n_landmarks, "settings": asdict(settings)}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def _save(path: Path, key: str, res: TrackResult) -> None:
    buf = io.BytesIO()
    np.savez(buf, key=np.array(key), xy_px=res.xy_px, score=res.score, sigma_px=res.sigma_px, status=res.status,
             fb_gap_px=res.fb_gap_px, skipped=np.array(res.skipped, dtype=str))
    atomic_write_bytes(path, buf.getvalue())


def _load(path: Path, key: str) -> TrackResult | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                return None
            return TrackResult(z["xy_px"], z["score"], z["sigma_px"], z["status"].astype(np.int8), z["fb_gap_px"],
                               tuple(str(s) for s in z["skipped"]))
    except (OSError, ValueError, KeyError):
        return None


#: Changed whenever what happens after the per-camera tracking changes: an older ``trial.npz`` is then redone.
_TRIAL_CACHE_VERSION = 1


def _trial_key(frames_paths, cameras, seeds, n_landmarks, ts: TrackingSettings, rigid, fps) -> str:
    blob = json.dumps({"version": _TRIAL_CACHE_VERSION,
                       "frames": [_fingerprint(p) for p in frames_paths], "cameras": [asdict(c) for c in cameras],
                       "seeds": [{str(k): sorted(v) for k, v in sc.items()} for sc in seeds],
                       "n_landmarks": n_landmarks, "settings": asdict(ts), "rigid": rigid, "fps": fps},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def _save_trial(path: Path, key: str, tt: TrialTracks) -> None:
    meta = {"anchors": [{str(k): [list(map(float, a)) for a in v] for k, v in d.items()} for d in tt.anchors],
            "skipped": list(tt.skipped), "rounds": tt.rounds, "timings_s": tt.timings_s,
            "agreement": [asdict(p) for p in tt.agreement]}
    buf = io.BytesIO()
    arrays = dict(xy_px=tt.xy_px, score=tt.score, sigma_px=tt.sigma_px, status=tt.status, fb_gap_px=tt.fb_gap_px,
                  flagged=tt.flagged)
    if tt.sigma_factors is not None:
        arrays["sigma_factors"] = tt.sigma_factors
    np.savez(buf, key=np.array(key), meta=np.array(json.dumps(meta, default=float)), **arrays)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, buf.getvalue())


def _load_trial(path: Path, key: str) -> TrialTracks | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                return None
            meta = json.loads(str(z["meta"]))
            anchors = tuple({int(k): [(int(a[0]), *a[1:-1], int(a[-1])) if len(a) > 3 else tuple(a) for a in v]
                             for k, v in d.items()} for d in meta["anchors"])
            return TrialTracks(z["xy_px"], z["score"], z["sigma_px"], z["status"].astype(np.int8), z["fb_gap_px"],
                               z["flagged"].astype(bool), anchors, tuple(meta["skipped"]), int(meta["rounds"]),
                               dict(meta["timings_s"]), tuple(PairAgreement(**p) for p in meta["agreement"]),
                               z["sigma_factors"] if "sigma_factors" in z.files else None)
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _camera_job(frames_path, camera: str, cache_path, seeds_c, n_landmarks: int, settings: TrackerSettings,
                previous: TrackResult | None = None, landmarks=None):
    """Track one camera (runs in a worker process): (TrackResult, seconds, frames decoded).

    With ``previous`` and ``landmarks`` only those landmarks are tracked again.
    """
    t0 = time.perf_counter()
    frames = CachedFrames(open_frames(frames_path, camera=camera), cache_path=cache_path)
    try:
        res = track_camera(frames, seeds_c, n_landmarks=n_landmarks, settings=settings, previous=previous,
                           landmarks=landmarks)
        decoded = frames.decoded
    finally:
        frames.close()
    return res, time.perf_counter() - t0, decoded


@dataclass(frozen=True)
class TrackingSettings:
    """How a trial's landmarks are tracked: the ``tracking`` section of the settings tree.

    Attributes
    ----------
    method : {"auto", "template", "joint"}
        ``template``: each camera alone (:func:`vision.track_camera`), then
        the cross-camera rounds; ``joint``: every landmark in 3-D in all
        cameras at once (:func:`vision.multiview.track_joint`); ``auto``:
        joint with three or more cameras, else template (the module
        docstring says why).
    rounds : int
        Most cross-camera re-anchoring rounds after the template tracker (0:
        cameras tracked independently and not cross-checked).
    template : vision.TrackerSettings
        The template tracker of one camera (the joint tracker shares its
        template, snapping, refinement and sigma settings).
    joint : JointSettings
    multiview : MultiviewSettings
        The cross-check and the re-anchoring.
    body_check : BodyCheckSettings
    tracklets : TrackletSettings
        The completion from marker tracklets (``enabled = false`` turns it off).
    """

    method: str = "auto"
    rounds: int = 3
    template: TrackerSettings = field(default_factory=TrackerSettings)
    joint: JointSettings = field(default_factory=JointSettings)
    multiview: MultiviewSettings = field(default_factory=MultiviewSettings)
    body_check: BodyCheckSettings = field(default_factory=BodyCheckSettings)
    tracklets: TrackletSettings = field(default_factory=TrackletSettings)

    def __post_init__(self):
        if self.method not in JOINT_METHODS:
            raise ValueError(f"method: expected one of {', '.join(JOINT_METHODS)}, got {self.method!r}")
        if isinstance(self.rounds, bool) or not isinstance(self.rounds, int) or self.rounds < 0:
            raise ValueError(f"rounds: expected an integer >= 0, got {self.rounds!r}")
        for name, cls in (("template", TrackerSettings), ("joint", JointSettings), ("multiview", MultiviewSettings),
                          ("body_check", BodyCheckSettings), ("tracklets", TrackletSettings)):
            if not isinstance(getattr(self, name), cls):
                raise TypeError(f"{name}: expected a {cls.__name__}, got {type(getattr(self, name)).__name__}")


def track_trial(frames_paths, cameras, seeds, *, n_landmarks: int, out_dir, fps: float,
                settings: TrackingSettings | None = None, rigid=None, workers: int | None = None,
                resume: bool = True, keep_cache: bool = False, progress=None) -> TrialTracks:
    """Track every camera of a trial, re-anchor lost landmarks across cameras, cross-check, complete.

    Parameters
    ----------
    frames_paths : sequence of path, length C
        Each camera's frames (folder or video).
    cameras : sequence of calib.Camera, length C
        In the same order.
    seeds : sequence of mapping, length C
        Per camera ``landmark -> [(frame, x_px, y_px[, status]), ...]``.
    n_landmarks : int
    out_dir : path
        The trial's ``out/`` folder (``.cache/`` and ``.tracking/`` go there).
    fps : float, frames/s
        The frame rate (the settings' speeds, accelerations and times are
        per second).
    settings : TrackingSettings, optional
        The ``tracking`` section of the settings tree: the method, the
        rounds and every stage's settings.
    rigid : sequence of (int, int, float), optional
        ``(a, b, max_m)``: the landmark pairs on one rigid segment, as
        indices, with the largest distance a body allows between them
        (``kinematics.map_body(...).rigid_bounds``). They drive the joint
        tracker's rigid tests, the body check (:func:`vision.multiview.rigid_check`)
        and the tracklet naming. An empty sequence: no anatomy is assumed
        (``[body] model = "none"``); None: no body check, and the tracklet
        naming finds rigid pairs from the trial's own 3-D distances.
    workers : int, optional
        Processes tracking cameras at once (default: ``min(C, CPUs)``; 1 runs in this process).
    resume : bool
        Load the results saved by an earlier, interrupted run with the same inputs.
    keep_cache : bool
        Keep the decoded frames (``out/.cache/``, 2 bytes per pixel per
        frame) for later re-tracking; by default they are deleted at the end.
    progress : callable (stage, done, total), optional

    Returns
    -------
    TrialTracks
        With two or more cameras (and ``rounds`` > 0, or the joint method)
        the lost and flagged samples are completed from marker tracklets
        named by the cameras and the body (:func:`vision.multiview.complete_tracks`)
        before the final cross-check, unless ``settings.tracklets.enabled``
        is false.
    """
    ts = settings or TrackingSettings()
    if not isinstance(ts, TrackingSettings):
        raise TypeError(f"settings: expected a TrackingSettings, got {type(ts).__name__}")
    if isinstance(fps, bool) or not isinstance(fps, int | float) or not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a positive number of frames per second, got {fps!r}")
    if len(frames_paths) != len(cameras) or len(seeds) != len(cameras):
        raise ValueError(f"frames_paths, seeds: expected one per camera ({len(cameras)}), got {len(frames_paths)} "
                         f"and {len(seeds)}")
    final = Path(out_dir) / ".tracking" / "trial.npz"
    key = _trial_key(frames_paths, cameras, seeds, n_landmarks, ts, rigid, fps)
    t0 = time.perf_counter()
    done = _load_trial(final, key) if resume else None
    if done is not None:
        logger.info("tracking: loaded the finished result %s", final)
        return replace(done, timings_s={**done.timings_s, "loaded": time.perf_counter() - t0})
    tracks = _track_trial(frames_paths, cameras, seeds, n_landmarks=n_landmarks, out_dir=out_dir, fps=fps, ts=ts,
                          rigid=rigid, workers=workers, resume=resume, keep_cache=keep_cache, progress=progress)
    _save_trial(final, key, tracks)
    return tracks


def _track_trial(frames_paths, cameras, seeds, *, n_landmarks, out_dir, fps, ts: TrackingSettings, rigid, workers,
                 resume, keep_cache, progress) -> TrialTracks:
    """:func:`track_trial` itself, its inputs checked, no finished result loaded."""
    s, mv, rounds, method, tracklets = ts.template, ts.multiview, ts.rounds, ts.method, ts.tracklets
    C = len(cameras)
    if method == "joint" and C < 2:
        raise ValueError(f"method: 'joint' needs two or more calibrated cameras, got {C}")
    if method == "joint" or (method == "auto" and C >= 3):
        return _joint_trial(frames_paths, cameras, seeds, n_landmarks=n_landmarks, out_dir=Path(out_dir), ts=ts,
                            rigid=rigid, resume=resume, progress=progress, fps=fps)
    workers = min(C, os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers: expected an integer >= 1, got {workers}")
    out_dir = Path(out_dir)
    (out_dir / ".tracking").mkdir(parents=True, exist_ok=True)
    names = [cam.name for cam in cameras]
    caches = [out_dir / ".cache" / f"{i:02d}-{n}.raw" for i, n in enumerate(names)]
    keys = [{k: list(v) for k, v in seeds[c].items()} for c in range(C)]
    timings: dict[str, float] = {}
    results: list[TrackResult | None] = [None] * C

    def finish(c: int, key: str, path: Path, res: TrackResult, sec: float) -> None:
        _save(path, key, res)  # saved as soon as made: an interrupted run resumes from here
        results[c] = res
        logger.info("camera %s tracked in %.1f s", names[c], sec)

    def run_round(round_no: int, todo: list[int], changed: dict | None = None) -> None:
        t0 = time.perf_counter()
        stage = f"track round {round_no}"
        def _partial(c):  # re-track only the landmarks that got new key frames
            if changed is None or results[c] is None:
                return None, None
            return results[c], sorted(changed[c])

        jobs = {}
        for c in todo:
            key = _job_key(frames_paths[c], keys[c], n_landmarks, s)
            path = out_dir / ".tracking" / f"{c:02d}-{names[c]}-r{round_no}.npz"
            done = _load(path, key) if resume else None
            if done is not None:
                logger.info("camera %s, round %d: loaded %s", names[c], round_no, path)
                results[c] = done
            else:
                jobs[c] = (key, path)
        n_done = len(todo) - len(jobs)
        if progress is not None:
            progress(stage, n_done, len(todo))
        if workers > 1 and len(jobs) > 1:
            with process_pool(min(workers, len(jobs))) as pool:
                futures = {pool.submit(_camera_job, frames_paths[c], names[c], caches[c], keys[c], n_landmarks, s,
                                       *_partial(c)): c for c in jobs}
                for fut in concurrent.futures.as_completed(futures):
                    c = futures[fut]
                    res, sec, _ = fut.result()
                    finish(c, *jobs[c], res, sec)
                    n_done += 1
                    if progress is not None:
                        progress(stage, n_done, len(todo))
        else:
            for c in jobs:
                res, sec, _ = _camera_job(frames_paths[c], names[c], caches[c], keys[c], n_landmarks, s, *_partial(c))
                finish(c, *jobs[c], res, sec)
                n_done += 1
                if progress is not None:
                    progress(stage, n_done, len(todo))
        timings[stage] = time.perf_counter() - t0

    run_round(0, list(range(C)))
    anchors: list[dict[int, list]] = [{} for _ in range(C)]
    done_rounds = 0
    if C >= 2 and rounds > 0:
        t0 = time.perf_counter()
        frames = [CachedFrames(open_frames(p, camera=n), cache_path=cp) for p, n, cp in zip(frames_paths, names, caches)]
        try:
            templates = seed_templates(frames, keys)
            timings["anchor templates"] = time.perf_counter() - t0
            for r in range(1, rounds + 1):
                t0 = time.perf_counter()
                xy, st = _stack(results, "xy_px"), _stack(results, "status").copy()
                st[verify_runs(xy, st, _stack(results, "sigma_px"), cameras, settings=mv)] = int(Status.PREDICTED)
                if ts.body_check.enabled and rigid is not None:
                    st[rigid_check(xy, st, cameras, segments=rigid, settings=ts.body_check)] = int(Status.PREDICTED)
                key_frames = [{k: {int(row[0]) for row in v} for k, v in keys[c].items()} for c in range(C)]
                new = find_anchors(frames, xy, st, cameras, key_frames, templates=templates, fps=fps, settings=mv)
                for c in range(C):  # the landmark's own 3-D motion, where no two cameras see it
                    for k, rows in new[c].items():
                        key_frames[c].setdefault(k, set()).update(r[0] for r in rows)
                more = find_anchors_3d(frames, xy, st, cameras, key_frames, templates=templates, fps=fps,
                                       settings=mv)
                for c in range(C):
                    for k, rows in more[c].items():
                        new[c].setdefault(k, []).extend(rows)
                        key_frames[c].setdefault(k, set()).update(r[0] for r in rows)
                timings[f"find anchors {r}"] = time.perf_counter() - t0
                todo = [c for c in range(C) if new[c]]
                n_new = sum(len(v) for a in new for v in a.values())
                logger.info("round %d: %d anchors in %d cameras", r, n_new, len(todo))
                if not todo:
                    break
                for c in todo:
                    for k, rows in new[c].items():
                        keys[c].setdefault(k, []).extend(rows)
                        keys[c][k].sort()
                        anchors[c].setdefault(k, []).extend(rows)
                for f in frames:  # hand the decoded frames to the workers
                    f.close()
                run_round(r, todo, {c: set(new[c]) for c in todo})
                frames = [CachedFrames(open_frames(p, camera=n), cache_path=cp)
                          for p, n, cp in zip(frames_paths, names, caches)]
                done_rounds = r
        finally:
            for f in frames:
                f.close()
    xy, st = _stack(results, "xy_px"), _stack(results, "status").copy()
    sigma, score = _stack(results, "sigma_px"), _stack(results, "score")
    flagged = np.zeros(st.shape, dtype=bool)
    agreement, factors = (), None
    if C >= 2 and rounds > 0:
        raw = sigma
        sigma, factors, agreement = _calibrated(xy, st, raw, cameras, ts)
        flagged = _cross_check(xy, st, sigma, cameras, ts, rigid=rigid, agreement=agreement)
        if tracklets.enabled:
            t0 = time.perf_counter()
            frames = [CachedFrames(open_frames(p, camera=n), cache_path=cp)
                      for p, n, cp in zip(frames_paths, names, caches)]
            try:
                done = complete_tracks(frames, cameras, xy, st, raw, score, fps=fps, rigid=_pairs(rigid),
                                       settings=tracklets, tracker=s)
            finally:
                for f in frames:
                    f.close()
            xy, st, raw, score = done.xy_px, done.status, done.sigma_px, done.score
            sigma, factors, agreement = _calibrated(xy, st, raw, cameras, ts)
            flagged = (flagged & ~done.filled) | _cross_check(xy, st, sigma, cameras, ts, rigid=rigid,
                                                              agreement=agreement)
            timings["tracklets"] = time.perf_counter() - t0
    if not keep_cache:
        for cp in caches:
            cp.unlink(missing_ok=True)
            cp.with_name(cp.name + ".json").unlink(missing_ok=True)
    skipped = tuple(_camera_message(names[c], msg) for c in range(C) for msg in results[c].skipped)
    return TrialTracks(xy, score, sigma, st, _stack(results, "fb_gap_px"), flagged,
                       tuple(anchors), skipped, done_rounds, timings, agreement, factors)


def _joint_trial(frames_paths, cameras, seeds, *, n_landmarks, out_dir: Path, ts: TrackingSettings, rigid, resume,
                 progress, fps) -> TrialTracks:
    """``track_trial`` with the joint 3-D tracker, then the run-level cross-check and the completion."""
    (out_dir / ".tracking").mkdir(parents=True, exist_ok=True)
    complete = ts.tracklets.enabled
    # the tracker's sweeps and the completion read every frame: decode each once
    frames = [CachedFrames(open_frames(p, camera=cam.name)) for p, cam in zip(frames_paths, cameras)] if complete \
        else None
    try:
        xy, score, sigma, st, gap, skipped, sec = run_joint(
            frames_paths, cameras, seeds, n_landmarks=n_landmarks, out_dir=out_dir, fps=fps,
            fingerprints=[_fingerprint(p) for p in frames_paths], rigid=_pairs(rigid) or [], settings=ts.joint,
            tracker=ts.template, resume=resume, progress=progress, frames=frames)
        st = st.copy()
        timings = {"track joint": sec}
        raw = sigma
        sigma, factors, agreement = _calibrated(xy, st, raw, cameras, ts)
        flagged = _cross_check(xy, st, sigma, cameras, ts, rigid=rigid, agreement=agreement)
        if complete:
            t0 = time.perf_counter()
            done = complete_tracks(frames, cameras, xy, st, raw, score, fps=fps, rigid=_pairs(rigid),
                                   settings=ts.tracklets, tracker=ts.template)
            xy, st, raw, score = done.xy_px, done.status, done.sigma_px, done.score
            sigma, factors, agreement = _calibrated(xy, st, raw, cameras, ts)
            flagged = (flagged & ~done.filled) | _cross_check(xy, st, sigma, cameras, ts, rigid=rigid,
                                                              agreement=agreement)
            timings["tracklets"] = time.perf_counter() - t0
    finally:
        for f in frames or ():
            f.close()
    return TrialTracks(xy, score, sigma, st, gap, flagged, tuple({} for _ in cameras), skipped, 0, timings,
                       agreement, factors)


def _pairs(rigid):
    """``[(a, b), ...]`` of the ``(a, b, max_m)`` rigid pairs (None stays None)."""
    return None if rigid is None else [(int(a), int(b)) for a, b, _ in rigid]


def _calibrated(xy, st, raw_sigma, cameras, ts: TrackingSettings):
    """(sigma, factors, agreement): the tracker's sigma calibrated by the trial's epipolar residuals, if asked."""
    agreement = camera_agreement(xy, st, raw_sigma, cameras)
    if not ts.multiview.calibrate_sigma:
        return raw_sigma, None, agreement
    sigma, factors = calibrate_sigma(xy, st, raw_sigma, cameras)
    return sigma, factors, agreement


def _cross_check(xy, st, sigma, cameras, ts: TrackingSettings, *, rigid, agreement=()) -> np.ndarray:
    """The run-level cross-check (``verify_runs``, then ``rigid_check``): the samples it flags, set ``PREDICTED`` in ``st``."""
    offsets = {(p.a, p.b): p.offset_px for p in agreement if ts.multiview.calibrate_sigma and np.isfinite(p.offset_px)}
    flagged = verify_runs(xy, st, sigma, cameras, settings=ts.multiview, offsets_px=offsets)  # clicks never overruled
    st[flagged] = int(Status.PREDICTED)
    if ts.body_check.enabled and rigid is not None:  # two cameras on one wrong marker agree; the body does not
        flagged |= rigid_check(xy, st, cameras, segments=rigid, settings=ts.body_check)
        st[flagged] = int(Status.PREDICTED)
    return flagged


def _camera_message(camera: str, msg: str) -> str:
    """``msg`` prefixed with the camera's name, once (frame errors already name it)."""
    return f"camera {camera!r}: {msg.replace(f'camera {camera}: ', '')}"


def _stack(results, name):
    return np.stack([getattr(r, name) for r in results])


def track_summary(tracks: TrialTracks, camera_names, landmarks, *, n_first: int = 10) -> dict:
    """Per camera and landmark the fractions tracked, flagged and lost, and the frames to look at first.

    The fractions are of the frames where the landmark has any sample
    (not ``MISSING``). "Look at first": the frames with the most flagged or
    lost samples across cameras and landmarks, most first.
    """
    st = tracks.status
    C, T, K = st.shape
    per = {}
    for c, cname in enumerate(camera_names):
        per[cname] = {}
        for k, lname in enumerate(landmarks):
            s = st[c, :, k]
            n = int((s != Status.MISSING).sum())
            if n == 0:
                continue
            per[cname][lname] = {
                "frames": n,
                "tracked": round(float(vouched(s).sum() / n), 4),
                "flagged": round(float((s == Status.PREDICTED).sum() / n), 4),
                "lost": round(float((s == Status.LOST).sum() / n), 4),
            }
    bad = np.isin(st, (Status.PREDICTED, Status.LOST)).sum(axis=(0, 2))
    order = [int(t) for t in np.argsort(-bad, kind="stable") if bad[t] > 0][:n_first]
    return {"per_camera": per, "look_first": [{"frame": t, "flagged_or_lost": int(bad[t])} for t in order],
            "anchors": int(sum(len(v) for a in tracks.anchors for v in a.values())), "rounds": tracks.rounds,
            "camera_agreement": [p.summary(camera_names) for p in tracks.agreement],
            "sigma_factors": (None if tracks.sigma_factors is None else
                              {lm: round(float(f), 4) for lm, f in zip(landmarks, tracks.sigma_factors)}),
            "skipped": list(tracks.skipped)}


# --- the joint 3-D tracker as a step of track_trial ----------------------------------------------------------

#: Values of ``track_trial(method=...)``.
JOINT_METHODS = ("auto", "template", "joint")


def _joint_key(fingerprints, seeds, n_landmarks, settings: JointSettings, tracker: TrackerSettings, rigid,
               fps: float) -> str:
    blob = json.dumps({"frames": fingerprints, "seeds": [{str(k): sorted(v) for k, v in s.items()} for s in seeds],
                       "n_landmarks": n_landmarks, "settings": asdict(settings), "tracker": asdict(tracker),
                       "rigid": rigid, "fps": fps}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def run_joint(frames_paths, cameras, seeds, *, n_landmarks: int, out_dir, fps: float, fingerprints, rigid=(),
              settings: JointSettings | None = None, tracker: TrackerSettings | None = None, resume: bool = True,
              progress=None, frames=None):
    """(xy, score, sigma, status, fb_gap, skipped, seconds) of :func:`vision.multiview.track_joint` on a trial's cameras.

    ``rigid``: ``[(a, b), ...]`` landmark pairs on one rigid segment (the
    body's, ``kinematics.map_body``); empty: no rigid tests.
    """
    s = settings or JointSettings()
    ts = tracker or TrackerSettings()
    rigid = [(int(a), int(b)) for a, b in rigid]
    key = _joint_key(fingerprints, seeds, n_landmarks, s, ts, rigid, fps)
    path = Path(out_dir) / ".tracking" / "joint.npz"
    t0 = time.perf_counter()
    if resume:
        try:
            with np.load(path, allow_pickle=False) as z:
                if str(z["key"]) == key:
                    logger.info("joint tracking: loaded %s", path)
                    return (z["xy"], z["score"], z["sigma"], z["status"].astype(np.int8), z["fb_gap"],
                            tuple(str(m) for m in z["skipped"]), time.perf_counter() - t0)
        except (OSError, ValueError, KeyError):
            pass
    # two sweeps read every frame: decode it once (a temporary 16-bit cache per camera, removed on close),
    # unless the caller hands its own (cached) frames
    own = frames is None
    if own:
        frames = [CachedFrames(open_frames(p, camera=cam.name)) for p, cam in zip(frames_paths, cameras)]
    try:
        tick = (lambda done, total: progress("track joint", done, total)) if progress is not None else None
        res = track_joint(frames, cameras, seeds, n_landmarks=n_landmarks, fps=fps, rigid=rigid, settings=s,
                          tracker=ts, progress=tick)
    finally:
        for f in frames if own else ():
            f.close()
    xy = np.stack([r.xy_px for r in res.cameras])
    score = np.stack([r.score for r in res.cameras])
    sigma = np.stack([r.sigma_px for r in res.cameras])
    status = np.stack([r.status for r in res.cameras])
    gap = np.stack([r.fb_gap_px for r in res.cameras])
    skipped = tuple(f"camera {cam.name!r}: {m}" for cam, r in zip(cameras, res.cameras) for m in r.skipped)
    buf = io.BytesIO()
    np.savez(buf, key=np.array(key), xy=xy, score=score, sigma=sigma, status=status, fb_gap=gap,
             skipped=np.array(skipped, dtype=str))
    atomic_write_bytes(path, buf.getvalue())
    logger.info("joint tracking: %d cameras in %.1f s; doubtful samples by reason %s", len(cameras),
                time.perf_counter() - t0, res.doubts)
    return xy, score, sigma, status, gap, skipped, time.perf_counter() - t0
