"""The trackers compared in ``bench_tracking.py``'s speed section, each in the same decode-and-track loop.

``run_decode`` only decodes; ``run_ours`` / ``run_ours_cached`` are
``vision.track_camera`` on a plain and a decode-once frame source
(``run_ours_run_clicks``: with a click in every visible run), and
:class:`PrimitiveClock` times the OpenCV calls inside a run; the
baselines start at each landmark's click and run forward: ``run_hold``
holds the click, ``run_skimage`` matches the click's template with
``skimage.feature.match_template`` around the last position (sub-pixel by
``vision.subpixel_peak``), ``run_csrt`` runs one OpenCV CSRT tracker per
landmark. Each returns ``(xy (T, K, 2), status (T, K))`` or ``None``.
"""

from __future__ import annotations

import cv2
import numpy as np
from skimage.feature import match_template as sk_match_template

import vision
from calib import Status
from vision import subpixel_peak, track_camera


def _empty(T, K):
    return np.full((T, K, 2), np.nan), np.zeros((T, K), np.int8), np.full((T, K), np.nan)


def _first_seeds(seeds: dict) -> dict:
    """Each landmark's earliest click ``(frame, x, y)``: the baselines start from one click and go forward."""
    return {k: clicks[0] for k, clicks in seeds.items() if clicks}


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


def run_hold(frames, seeds, K):
    """Hold-last-position: the click, held for every later frame (decoding the frames like the others)."""
    T = len(frames)
    xy, st, sig = _empty(T, K)
    first = _first_seeds(seeds)
    for t, _img in frames.iter_frames():
        for k, (t0, x, y) in first.items():
            if t >= t0:
                xy[t, k] = (x, y)
                st[t, k] = Status.SEEDED if t == t0 else Status.TRACKED
    return xy, st, sig


def run_skimage(frames, seeds, K, *, half_px: int, radius_px: int):
    """``skimage.feature.match_template`` (NCC) of the seed's patch in a window around the last position.

    The template is the ``2 half_px + 1`` square patch at the rounded click,
    never updated; the window extends ``radius_px`` around the last position;
    the peak is refined with ``vision.subpixel_peak`` (the tracker's 3x3
    quadratic fit). Every match is reported TRACKED: this baseline has no
    failure test.
    """
    T = len(frames)
    W, H = frames.image_size
    xy, st, sig = _empty(T, K)
    first = _first_seeds(seeds)
    tpl, last, offset = {}, {}, {}
    for t, img in frames.iter_frames():
        for k, (t0, x, y) in first.items():
            if t == t0:
                cx, cy = int(round(x)), int(round(y))
                if half_px <= cx < W - half_px and half_px <= cy < H - half_px:
                    tpl[k] = img[cy - half_px:cy + half_px + 1, cx - half_px:cx + half_px + 1].copy()
                    last[k], offset[k] = (cx, cy), (x - cx, y - cy)
                xy[t, k], st[t, k] = (x, y), Status.SEEDED
            elif t > t0 and k in tpl:
                lx, ly = last[k]
                x0, y0 = max(lx - radius_px - half_px, 0), max(ly - radius_px - half_px, 0)
                x1, y1 = min(lx + radius_px + half_px + 1, W), min(ly + radius_px + half_px + 1, H)
                win = img[y0:y1, x0:x1]
                if win.shape[0] <= 2 * half_px or win.shape[1] <= 2 * half_px:
                    st[t, k] = Status.LOST
                    continue
                scores = sk_match_template(win, tpl[k])
                v, u = np.unravel_index(int(np.argmax(scores)), scores.shape)
                peak = subpixel_peak(scores, at=(int(v), int(u)))
                uf, vf = (float(u), float(v)) if peak is None else (peak[0], peak[1])
                cxf, cyf = x0 + uf + half_px, y0 + vf + half_px
                xy[t, k] = (cxf + offset[k][0], cyf + offset[k][1])
                st[t, k] = Status.TRACKED
                last[k] = (int(round(cxf)), int(round(cyf)))
    return xy, st, sig


def run_csrt(frames, seeds, K, *, half_px: int):
    """OpenCV's CSRT tracker, one per landmark, initialised with a ``2 half_px + 1`` box at the click.

    CSRT returns whole-pixel boxes; the point is the box centre plus the
    click's sub-pixel offset. A failed ``update`` is LOST, otherwise TRACKED.
    """
    T = len(frames)
    W, H = frames.image_size
    xy, st, sig = _empty(T, K)
    first = _first_seeds(seeds)
    trackers, offset = {}, {}
    size = 2 * half_px + 1
    for t, img in frames.iter_frames():
        u8 = cv2.convertScaleAbs(img, alpha=255.0)
        for k, (t0, x, y) in first.items():
            if t == t0:
                cx, cy = int(round(x)), int(round(y))
                if half_px <= cx < W - half_px and half_px <= cy < H - half_px:
                    tr = cv2.TrackerCSRT.create()
                    tr.init(u8, (cx - half_px, cy - half_px, size, size))
                    trackers[k], offset[k] = tr, (x - cx, y - cy)
                xy[t, k], st[t, k] = (x, y), Status.SEEDED
            elif t > t0 and k in trackers:
                ok, box = trackers[k].update(u8)
                if ok:
                    bx, by, bw, bh = box
                    xy[t, k] = (bx + (bw - 1) / 2 + offset[k][0], by + (bh - 1) / 2 + offset[k][1])
                    st[t, k] = Status.TRACKED
                else:
                    st[t, k] = Status.LOST
    return xy, st, sig


# ----------------------------------------------------------------------------- sections
