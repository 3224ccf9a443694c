"""The joint 3-D tracker (:func:`vision.track_joint`) as a step of :func:`kinodigit.track_trial`.

Used for ``method="joint"`` (``kinodigit run/track --tracker joint``) and by
``method="auto"``, the default, with three or more cameras. On the issue-3
benchmark protocol (one click per landmark per camera, no further clicks)
it follows half again as many visible samples as the per-camera template
tracker with three cameras, with no unflagged gross error either; in the
demo (three cameras, two review rounds of an operator's clicks) it leaves
fewer unflagged gross errors and four times as many frames with a complete
centre of mass, for a slightly larger lost fraction
(``benchmarks/results/track_joint.md``, the README). With two cameras a
wrong pair of markers agrees with itself too often: there ``auto`` keeps the
template tracker.

The result is saved as it is made (``out/.tracking/joint.npz``, atomically,
with a key made of the frame files, the seeds, the settings and the rigid
pairs), so that an interrupted or repeated run with the same inputs loads it.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from calib import atomic_write_bytes
from vision import CachedFrames, JointSettings, open_frames, track_joint

__all__ = ["JOINT_METHODS", "run_joint"]

logger = logging.getLogger(__name__)

#: Values of ``track_trial(method=...)``.
JOINT_METHODS = ("auto", "template", "joint")


def _key(fingerprints, seeds, n_landmarks, settings: JointSettings, rigid) -> str:
    blob = json.dumps({"frames": fingerprints, "seeds": [{str(k): sorted(v) for k, v in s.items()} for s in seeds],
                       "n_landmarks": n_landmarks, "settings": asdict(settings), "rigid": rigid},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def run_joint(frames_paths, cameras, seeds, *, n_landmarks: int, out_dir, fingerprints, rigid=(),
              settings: JointSettings | None = None, resume: bool = True, progress=None, frames=None):
    """(xy, score, sigma, status, fb_gap, skipped, seconds) of :func:`vision.track_joint` on a trial's cameras.

    ``rigid``: ``[(a, b), ...]`` landmark pairs on one rigid segment (the
    body's, ``kinematics.map_body``); empty: no rigid tests.
    """
    s = settings or JointSettings()
    rigid = [(int(a), int(b)) for a, b in rigid]
    key = _key(fingerprints, seeds, n_landmarks, s, rigid)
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
        res = track_joint(frames, cameras, seeds, n_landmarks=n_landmarks, rigid=rigid, settings=s, progress=tick)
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
