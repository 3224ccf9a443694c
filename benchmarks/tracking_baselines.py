"""The trackers compared in ``bench_tracking.py``'s speed section, each in the same decode-and-track loop.

``run_decode`` only decodes; ``run_ours`` / ``run_ours_cached`` are
``vision.track_camera`` on a plain and a decode-once frame source
(``run_ours_run_clicks``: with a click in every visible run), and
:class:`PrimitiveClock` times the OpenCV calls inside a run; the
baselines (``run_hold``, ``run_skimage``, ``run_csrt``) are
:mod:`kinodigit.bench.trackers`'s, so that ``kinodigit bench`` runs the same
code. Each returns ``(xy (T, K, 2), status (T, K), sigma (T, K))`` or ``None``.
"""

from __future__ import annotations

import cv2
import numpy as np

import vision
from kinodigit.bench.trackers import run_csrt, run_hold, run_skimage  # noqa: F401 (re-exported)
from vision import track_camera


def run_decode(frames, seeds, K) -> None:
    for _t, _img in frames.iter_frames():
        pass


def run_ours(frames, seeds, K, *, totals: list):
    """``vision.track_camera`` on the frame source as opened; ``totals`` gets the frames it processed."""
    r = track_camera(frames, seeds, n_landmarks=K, progress=lambda done, total: totals.append(total))
    return r.xy_px, r.status, r.sigma_px


def run_ours_cached(frames, seeds, K, *, decoded: list):
    """``vision.track_camera`` on ``vision.CachedFrames`` (each frame decoded once, as ``track_trial`` does)."""
    cached = vision.CachedFrames(frames)  # an anonymous temporary cache file, deleted on close
    try:
        r = track_camera(cached, seeds, n_landmarks=K)
        decoded.append(cached.decoded)
    finally:
        cached.close()
    return r.xy_px, r.status, r.sigma_px


def run_ours_run_clicks(frames, seeds, K, *, decoded: list, run_seeds: dict):
    """``run_ours_cached`` seeded with a click in every visible run (``run_seeds``), not ``seeds``.

    Nearly every visible sample is then tracked, so this is the tracker's
    cost at the coverage the issue asks for, without the completion stage.
    """
    return run_ours_cached(frames, run_seeds, K, decoded=decoded)


class PrimitiveClock:
    """Time spent inside the OpenCV calls the tracker's matching is made of, while the context is open.

    ``cv2.matchTemplate`` (the correlation) and ``cv2.blur`` (the contrast
    check's window means) are wrapped for the duration; ``calls`` and
    ``seconds`` per name. The wrapper's own cost (two ``perf_counter``
    calls) is well under a microsecond per call.
    """

    NAMES = ("matchTemplate", "blur")

    def __enter__(self):
        import time

        self.calls = dict.fromkeys(self.NAMES, 0)
        self.seconds = dict.fromkeys(self.NAMES, 0.0)
        self._orig = {n: getattr(cv2, n) for n in self.NAMES}

        def wrap(name, fn):
            def timed(*a, **kw):
                t0 = time.perf_counter()
                try:
                    return fn(*a, **kw)
                finally:
                    self.seconds[name] += time.perf_counter() - t0
                    self.calls[name] += 1
            return timed

        for n, fn in self._orig.items():
            setattr(cv2, n, wrap(n, fn))
        return self

    def __exit__(self, *exc):
        for n, fn in self._orig.items():
            setattr(cv2, n, fn)
        return False


def run_start_seeds(truth, *, click_sigma_px: float, click_seed: int) -> list[dict]:
    """Per camera, a simulated click (truth + N(0, click_sigma_px)) in the middle frame of every visible run.

    The middle, not the first frame: at a run's first frame the marker is
    often still half behind a limb, where an operator would not click.
    """
    rng = np.random.default_rng(click_seed)
    vis = truth.visible
    C, T, K = vis.shape
    out: list[dict] = [{} for _ in range(C)]
    for c in range(C):
        for k in range(K):
            padded = np.concatenate([[False], vis[c, :, k], [False]])
            edges = np.flatnonzero(padded[1:] != padded[:-1])
            for a, b in zip(edges[::2], edges[1::2]):
                t = int((a + b - 1) // 2)
                x, y = truth.points2d_px[c, t, k] + rng.normal(0.0, click_sigma_px, 2)
                out[c].setdefault(k, []).append((t, float(x), float(y)))
    return out


def time_primitives(method, frames_per_camera, seeds_per_camera, run_seeds, K, decode_s: float) -> dict:
    """One more run of ``method`` (``(fn, kw)``) per camera with :class:`PrimitiveClock`: calls, s, % of decoding."""
    fn, kw = method
    calls, secs = {}, {}
    for c, frames in enumerate(frames_per_camera):
        kw_c = {k: (run_seeds[c] if k == "run_seeds" else []) for k in kw}
        with PrimitiveClock() as clock:
            fn(frames, seeds_per_camera[c], K, **kw_c)
        for n in clock.NAMES:
            calls[n] = calls.get(n, 0) + clock.calls[n]
            secs[n] = secs.get(n, 0.0) + clock.seconds[n]
    return {"calls": calls, "seconds": secs, "pct_of_decode": {n: 100 * v / decode_s for n, v in secs.items()}}


# ----------------------------------------------------------------------------- sections
