"""Completing tracks from named marker tracklets (:func:`complete_tracks`).

Markers are detected and linked (:mod:`vision.tracklets`), the tracklets
named (:mod:`vision.multiview.naming`, which also says how their samples are
used), and every run is then extended into the frames around it with
marker fits (:func:`vision.extend_runs`).

Only the detections where a lost landmark may be are kept
(:func:`lost_regions`): near its own samples in that camera, within the
distance the camera's fastest tracked motion covers in the frames between.
Marker-like blobs far from every lost landmark (a lab's furniture, blinds
and wall charts; spectators) are not tracklets to name, and a landmark never
identified in a camera is not completed there (click it once): on real
footage, blobs were where completion "found" landmarks a camera cannot see.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from calib import VOUCHED, Status

from ..frames import FrameError
from ..run_extend import extend_runs
from ..subpixel import blob_scale, extract_template, symmetric_centre
from ..track import TrackArrays
from ..track_refine import refine_samples
from ..track_settings import TrackerSettings
from ..tracklets import detect_markers, link_tracklets
from .naming import TrackletSettings, name_tracklets

__all__ = ["TrackletReport", "complete_tracks", "lost_regions"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True, eq=False)
class TrackletReport:
    """What :func:`complete_tracks` did.

    Attributes
    ----------
    xy_px : (C, T, K, 2) float ndarray
    status : (C, T, K) int8 ndarray
    sigma_px : (C, T, K) float ndarray
    score : (C, T, K) float ndarray
        The completed tracks (copies; the inputs are not changed).
    filled : (C, T, K) bool ndarray
        Samples that came from a named tracklet or a run's extension.
    counts : dict of str to int
        ``tracklets``, ``by_votes``, ``by_cameras``, ``by_body``,
        ``refuted``, ``unnamed`` (tracklets), ``conflicted`` (tracklets through
        two landmarks' samples), ``doubted`` (the trackers' tracked samples
        flagged because a tracklet they named was refuted), ``samples_filled`` (all added samples),
        ``samples_flagged`` (of the tracklets' samples, by the refinement),
        ``samples_extended`` (by :func:`vision.extend_runs`), ``detections``
        (marker detections in all frames) and ``detections_near_lost`` (those
        kept, :func:`lost_regions`).
    skipped : tuple of str
        Frames that could not be read.
    """

    xy_px: np.ndarray
    status: np.ndarray
    sigma_px: np.ndarray
    score: np.ndarray
    filled: np.ndarray
    counts: dict = field(default_factory=dict)
    skipped: tuple = ()


def _marker_template(frames, status_c, xy_c):
    """(template, half size) of a camera's markers: cut at the click of median blob scale, centred; or None."""
    clicks = np.argwhere(np.isin(status_c, (int(Status.SEEDED), int(Status.CORRECTED))))
    cand = []  # (blob scale, frame, landmark); the frames are read again, not kept
    for t, k in clicks[:64]:
        try:
            img = np.asarray(frames[int(t)], dtype=np.float32)
        except FrameError:
            continue
        cand.append((blob_scale(img, tuple(xy_c[t, k])), int(t), int(k)))
    if not cand:
        return None
    med = float(np.median([c[0] for c in cand]))
    _, t, k = min(cand, key=lambda c: abs(c[0] - med))
    img = np.asarray(frames[t], dtype=np.float32)
    half = int(max(3, round(2 * med)))
    centre, _ = symmetric_centre(img, tuple(xy_c[t, k]), half_px=half, max_shift_px=2.0)
    h, w = img.shape
    if not (half <= centre[0] <= w - 1 - half and half <= centre[1] <= h - 1 - half):
        return None
    return extract_template(img, centre, half_px=half), half


def lost_regions(xy_px, status, *, margin_px: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Where a camera's lost landmarks may be, frame by frame: a disk around each one's nearest own sample.

    Parameters
    ----------
    xy_px : (T, K, 2) float, px
        One camera's tracks.
    status : (T, K) int
        ``calib.Status`` codes (vouched for: :data:`calib.VOUCHED`).
    margin_px : float, px
        The radius at zero frames (the marker's size).

    Returns
    -------
    list (T) of ((n, 2) float ndarray, (n,) float ndarray)
        Per frame, disk centres and radii, px: for each landmark vouched for
        in some frames of this camera and not in others, its nearest
        vouched-for sample in time (its own sample where it is vouched for:
        a tracklet is named by the samples it runs through), radius
        ``margin_px + speed * frames between``, ``speed`` the camera's
        vouched-for samples' fastest motion per frame (99th percentile of
        the frame-to-frame steps: a few wrong samples do not set it). A
        landmark never vouched for in the camera has no disk: it was never
        identified there, and a blob that looks like a marker cannot say it
        is that one.

    Examples
    --------
    A landmark moving 2 px a frame, lost in frames 2-4, found again in frame 5:

    >>> xy = np.full((6, 1, 2), np.nan); xy[[0, 1, 5], 0] = [[100.0, 100.0], [102.0, 100.0], [110.0, 100.0]]
    >>> st = np.array([[3], [3], [6], [6], [6], [3]])
    >>> [r.tolist() for _, r in lost_regions(xy, st, margin_px=2.0)]
    [[2.0], [2.0], [4.0], [6.0], [4.0], [2.0]]
    """
    xy = np.asarray(xy_px, dtype=float)
    ok = np.isin(np.asarray(status), VOUCHED) & np.isfinite(xy).all(axis=-1)
    T, K = ok.shape
    steps = np.linalg.norm(xy[1:] - xy[:-1], axis=-1)[ok[1:] & ok[:-1]]
    speed = float(np.percentile(steps, 99)) if steps.size else 0.0
    t_idx = np.arange(T)
    seen = [t_idx[ok[:, k]] for k in range(K)]
    gaps = [k for k in range(K) if 0 < seen[k].size < T]  # identified here, and lost somewhere
    out = []
    for t in range(T):
        near = [int(seen[k][np.argmin(np.abs(seen[k] - t))]) for k in gaps]
        centres = np.array([xy[tk, k] for tk, k in zip(near, gaps)], dtype=float).reshape(-1, 2)
        out.append((centres, np.array([margin_px + speed * abs(t - tk) for tk in near], dtype=float)))
    return out


def _near_lost(dets: np.ndarray, region) -> np.ndarray:
    """The rows of a frame's detections within one of ``region``'s disks (centres, radii)."""
    centres, radii = region
    if not len(dets) or not len(centres):
        return dets[:0]
    d = np.linalg.norm(dets[:, None, :2] - centres[None], axis=-1) - radii[None]
    return dets[d.min(axis=1) <= 0.0]


def _trimmed(score: np.ndarray, drop: float) -> np.ndarray:
    """(n,) bool: all but the ends of a tracklet that score more than ``drop`` below its median."""
    ok = score >= np.median(score) - drop
    keep = np.zeros(score.size, dtype=bool)
    if ok.any():
        i, j = int(np.argmax(ok)), score.size - int(np.argmax(ok[::-1]))
        keep[i:j] = True
    return keep


def complete_tracks(frames, cameras, xy_px, status, sigma_px, score, *, fps: float, rigid=None,
                    settings: TrackletSettings | None = None,
                    tracker: TrackerSettings | None = None) -> TrackletReport:
    """Fill lost and flagged samples of calibrated cameras from named marker tracklets (module docstring).

    Parameters
    ----------
    frames : sequence of vision.FrameSource, length C
        Each camera's frames (a :class:`vision.CachedFrames` reads each once more without decoding).
    cameras : sequence of calib.Camera, length C
    xy_px : (C, T, K, 2) float, px
    status : (C, T, K) int
        ``calib.Status`` codes; clicks (seeded, corrected) give the marker template.
    sigma_px, score : (C, T, K) float
    fps : float
        Frame rate, for the speed test of rule 3.
    rigid : iterable of (int, int), optional
        Landmark pairs on one rigid segment; default: pairs whose 3-D distance is constant.
    settings : TrackletSettings, optional
    tracker : vision.TrackerSettings, optional
        Refinement and ``sigma_px`` of the filled samples (as in :func:`vision.track_camera`).

    Returns
    -------
    TrackletReport
    """
    s = settings or TrackletSettings()
    ts = tracker or TrackerSettings()
    xy = np.array(xy_px, dtype=float)
    st = np.array(status, dtype=np.int8)
    sg = np.array(sigma_px, dtype=float)
    sc = np.array(score, dtype=float)
    C = len(cameras)
    if st.ndim != 3 or st.shape[0] != C or xy.shape != (*st.shape, 2) or sg.shape != st.shape or sc.shape != st.shape:
        raise ValueError(f"xy_px, status, sigma_px, score: expected (C, T, K, 2) and (C, T, K) with C = {C} "
                         f"cameras, got {xy.shape}, {st.shape}, {sg.shape}, {sc.shape}")
    if len(frames) != C:
        raise ValueError(f"frames: expected one frame source per camera ({C}), got {len(frames)}")
    if not (isinstance(fps, int | float) and not isinstance(fps, bool) and fps > 0):
        raise ValueError(f"fps: expected a frame rate > 0, got {fps!r}")
    _, T, K = st.shape
    if rigid is not None:
        rigid = [tuple(int(v) for v in pair) for pair in rigid]
        bad = [pair for pair in rigid if len(pair) != 2 or not all(0 <= v < K for v in pair) or pair[0] == pair[1]]
        if bad:
            raise ValueError(f"rigid: expected pairs of two different landmark indices in 0..{K - 1}, got {bad[0]}")
    filled = np.zeros(st.shape, dtype=bool)
    if not s.enabled or C < 2:
        return TrackletReport(xy, st, sg, sc, filled, {"tracklets": 0})
    skipped: list[str] = []
    tracklets = []
    n_found = n_kept = 0
    for c in range(C):
        tpl = _marker_template(frames[c], st[c], xy[c])
        regions = lost_regions(xy[c], st[c], margin_px=tpl[1]) if tpl is not None else []
        dets = []
        for t in range(T if tpl is not None else 0):
            try:
                img = np.asarray(frames[c][t], dtype=np.float32)
            except FrameError as exc:
                skipped.append(f"camera {cameras[c].name!r}, frame {t}: {exc}")
                dets.append(np.zeros((0, 4)))
                continue
            found = detect_markers(img, tpl[0], min_score=s.detect_score, min_separation_px=max(tpl[1], 2))
            dets.append(_near_lost(found, regions[t]))
            n_found, n_kept = n_found + len(found), n_kept + len(dets[-1])
        tracklets.append(link_tracklets(dets, gate_px=s.gate_px, gate_speed_factor=s.gate_speed_factor,
                                        first_gate_px=s.first_gate_px, margin_px=s.margin_px,
                                        min_length=s.min_length) if dets else [])
    logger.info("tracklets: %d of %d marker detections where a lost landmark may be", n_kept, n_found)
    labels, counts, doubted = name_tracklets(tracklets, cameras, xy, st, fps=fps, rigid=rigid, settings=s)
    counts.update(detections=n_found, detections_near_lost=n_kept)
    st[doubted] = int(Status.PREDICTED)  # the trackers' samples that named a group found wrong
    n_flag = n_ext = 0
    for c in range(C):
        new = TrackArrays.empty(T, K)
        clicks = np.isin(st[c], (int(Status.SEEDED), int(Status.CORRECTED)))
        new.status[clicks], new.xy[clicks] = st[c][clicks], xy[c][clicks]  # their profiles
        mine = np.zeros((T, K), dtype=bool)
        usual = np.zeros((T, K), dtype=bool)  # the marker scores as it usually does in its tracklet
        for tr, k in zip(tracklets[c], labels[c]):
            if k < 0:
                continue
            free = ~np.isin(st[c, tr.frames, k], VOUCHED if s.replace_flagged else (*VOUCHED, int(Status.PREDICTED)))
            todo = free & _trimmed(tr.score, s.score_drop)
            med = float(np.median(tr.score))
            for t, p, q, g in zip(tr.frames[todo], tr.xy_px[todo], tr.score[todo], tr.sigma_px[todo]):
                new.store(t, k, Status.TRACKED, p, q, g)
                mine[t, k] = True
                usual[t, k] = q >= med - s.whole_drop
        if mine.any():
            shape = (frames[c].image_size[1], frames[c].image_size[0])
            todo = np.flatnonzero(mine.any(axis=1) | clicks[:, mine.any(axis=0)].any(axis=1))  # clicks: profiles
            refine_samples(frames[c], new, None, ts, shape, new.skipped, frames_to_do=todo.tolist())
            # not symmetric but matching the marker as well as it usually does: a neighbour in the
            # symmetry test's patch, not a hidden part (a partly hidden marker scores lower)
            new.status[mine & usual & (new.status == int(Status.PREDICTED))] = int(Status.TRACKED)
            xy[c][mine], st[c][mine], sg[c][mine], sc[c][mine] = new.xy[mine], new.status[mine], \
                new.sigma[mine], new.score[mine]
            n_flag += int((new.status[mine] != int(Status.TRACKED)).sum())
        filled[c] = mine
        if s.extend_frames:  # then every run, the trackers' and the tracklets', into the frames around it
            xy[c], st[c], sg[c], sc[c], more = extend_runs(frames[c], xy[c], st[c], sg[c], sc[c],
                                                           max_frames=s.extend_frames, settings=ts)
            filled[c] |= more
            n_ext += int(more.sum())
    counts.update(samples_filled=int(filled.sum()), samples_flagged=n_flag, samples_extended=n_ext)
    logger.info("tracklets: %s", counts)
    return TrackletReport(xy, st, sg, sc, filled, counts, tuple(skipped))
