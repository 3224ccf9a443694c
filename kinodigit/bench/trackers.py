"""Other trackers on the same frames and clicks, for the benchmarks: hold, skimage NCC, OpenCV CSRT.

Each starts at every landmark's first click in a camera and runs forward
over a frame source (``vision.open_frames``), the way a user of a simple
tracker would: ``run_hold`` holds the click, ``run_skimage`` matches the
click's patch with ``skimage.feature.match_template`` around the last
position (sub-pixel by ``vision.subpixel_peak``), ``run_csrt`` runs one
OpenCV CSRT tracker per landmark. None of them reports a confidence, so
every position they give is ``TRACKED`` (CSRT's failed ``update`` is
``LOST``). Each returns ``(xy (T, K, 2) px, status (T, K), sigma (T, K) px)``
with NaN sigma. ``kinodigit bench`` and ``benchmarks/bench_tracking.py``
both use them.
"""

from __future__ import annotations

import cv2
import numpy as np
from skimage.feature import match_template as sk_match_template

from calib import Status
from vision import subpixel_peak

__all__ = ["run_hold", "run_skimage", "run_csrt"]


def _empty(T, K):
    return np.full((T, K, 2), np.nan), np.zeros((T, K), np.int8), np.full((T, K), np.nan)


def _first_seeds(seeds: dict) -> dict:
    """Each landmark's earliest click ``(frame, x, y)``: the baselines start from one click and go forward."""
    return {k: tuple(min(clicks)[:3]) for k, clicks in seeds.items() if clicks}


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
