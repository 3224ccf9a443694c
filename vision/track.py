"""Normalised cross-correlation template tracking of one camera's landmarks, and re-tracking after a correction.

:func:`track_camera` follows every seeded landmark of one camera through its
frames with :func:`vision.subpixel.correlation_map` (``TM_CCOEFF_NORMED``
plus a sub-pixel quadratic peak fit). All landmarks are tracked together
frame by frame, in two passes:

* a forward pass from the earliest key frame to the last frame, and
* a backward pass from the latest key frame down to frame 0;

each landmark is (re-)anchored at every one of its *key frames* in both
passes: manual clicks (``SEEDED``, ``CORRECTED``) and the positions a
re-acquisition across cameras found (``TRACKED`` key frames, see
``vision.multiview``). Between two key frames a landmark is thus tracked
from both ends and the passes are *reconciled*: where both are confident
they must agree within ``fb_tolerance_px`` (or three of their combined
sigmas), and their mean is kept; where they disagree one of them drifted and
the sample is flagged ``PREDICTED`` at the position of the pass that started
nearer; where only one is confident it is kept, unless the other doubted
(``PREDICTED``) and put the landmark elsewhere: then it is flagged too. Before the first key frame
only the backward pass, after the last only the forward pass, has a sample.
Frames are read through :class:`vision.CachedFrames` by the callers that
track a camera more than once, so each frame is decoded once.

At a key frame the sample is the click itself (``Status.SEEDED``). Tracking
starts from the centre of the point-symmetric feature under the click (a
marker; ``snap_seeds_px``) when there is one, and the patch there becomes
the landmark's reference template (a later seed re-anchors the forward pass).

Two templates per landmark (see :class:`TrackerSettings` for the numbers):
the *matching* template (``template_half_px``: the tracked detail itself)
finds candidates, gives the sub-pixel position and the score; the larger
*context* template (``context_half_px``: the detail's surroundings, e.g. the
limb) only chooses between candidates that the matching template scores
alike, such as two identical markers. By default both sizes follow the size
of the feature under each seed (``template_scale``).

Per frame, first for the landmarks being tracked:

1. **predict** the position from the last measured samples
   (:func:`vision.motion.predict_position`: constant acceleration from three
   consecutive samples, else constant velocity, else the last position);
2. **search** a window around the prediction whose half size grows with the
   speed (``search_radius_px + search_speed_factor * speed``), or
   ``initial_search_radius_px`` while no velocity is known (the first frame
   after a seed or a re-acquisition); the candidates are the peaks within
   the *gate* ``max_jump_px + jump_speed_factor * speed`` of the prediction;
3. **classify** the best candidate:

   * ``LOST`` (NaN position; the last position is never held): no interior
     peak, no peak within the gate, a score ``< lost_score`` or more than
     ``lost_drop`` below the landmark's *typical score* (the median of its
     recent confident scores: an occluder makes the score fall even where
     its absolute level stays high);
   * doubtful, ``PREDICTED``: a score ``< min_score`` or more than
     ``doubtful_drop`` below the typical score, or *ambiguous* (another
     candidate within ``ambiguity_margin`` of the best, matching plus
     context). The sample is the *prediction* (the code's meaning: "the
     tracker's prediction, the match was doubtful"), its ``sigma_px`` the
     match's combined with the match-prediction distance; more than
     ``max_predicted_frames`` doubtful frames in a row are a loss;
   * otherwise ``TRACKED`` (after doubtful frames only if :func:`verify
     <vision.track_state.verify>` does not refute it, see 6.);

4. **exclusion**: two landmarks cannot be at one place. When two ``TRACKED``
   candidates are closer than ``min_separation_px`` (one jumped onto the
   other, or one hides the other), the more surprising one (farther from its
   prediction, further below its typical score) is ``LOST``; seeds and the
   other pass's confident samples always win;

then for the lost landmarks, knowing where the others are:

5. **re-acquisition**: a lost landmark is searched for (up to
   ``reacquire_frames`` frames) around the segment from its last sample to
   its extrapolation (it may have slowed down or kept going), with a gate
   growing with the frames lost up to ``reacquire_radius_px``; peaks on other
   landmarks' confident positions do not count. The best peak scoring at
   least ``reacquire_score`` (and no more than ``doubtful_drop`` below the
   typical score) is a *candidate*; when others are as good (matching plus
   context score within ``ambiguity_margin``) they are candidates too, and
   only a single survivor of the verification is kept;
6. **verification** of every candidate (re-acquisitions, and matches after
   doubtful frames): it is followed back in time, with its own appearance,
   through the frames since the landmark's last confident sample. It is
   refuted if it sat on another landmark's confident sample, if it stayed in
   view all along but away from where the landmark was ("continuous"
   candidates must end there), or if it emerged from an occlusion outside
   the landmark's region. A candidate that emerged more than a frame after
   the last confident sample is moreover withdrawn when another
   unaccounted-for landmark (lost, or doubtful) could have got there too
   (identical markers cannot be told apart after an occlusion, so the
   tracker would rather stay ``LOST``), or when the landmark's own motion is
   not known yet;
7. a surviving re-acquisition is tentative (stored ``LOST``) until the next
   frame confirms it with a confident match; then it and the positions found
   on the way back are ``TRACKED``.

Template update policy: each template is ``w * R + (1 - w) * A``
(``w = reference_weight``), where ``R`` is the normalised (zero-mean,
unit-std) patch at the latest seed and ``A`` an adaptive template, reset to
``R`` at every seed and updated after every ``TRACKED`` sample as
``A <- (1 - a) A + a P`` (``a = update_rate``, ``P`` the normalised patch at
the matched sub-pixel position). The reference keeps the adaptive part from
drifting; the adaptive part follows slow changes in appearance (a limb
turning). Doubtful and lost samples do not update it.

Refinement and uncertainty: after reconciliation every tracked or seeded
(clicked) sample on a point-symmetric feature (a marker) is moved to the feature's centre of
symmetry (``refine_symmetric``; :func:`vision.subpixel.symmetric_centre`):
the template match inherits the offset of wherever the template was cut
(the click), the centre of symmetry does not. Its ``sigma_px`` is
``hypot(sigma_scale * s, sigma_floor_px)`` with ``s`` the peak-shape
uncertainty of the match that placed it (:mod:`vision.subpixel`). A tracked
marker sample that is not symmetric (or much less than at its click) is
partly hidden: it is fitted with the marker's radial profile from the click
(``fit_partial``; :func:`vision.fit_marker`), which ignores the pixels of
what covers it, and kept at the fitted centre when enough of the marker
agrees; else it is flagged (``flag_asymmetric``).

Re-tracking after a person corrects a sample (the review page):
:func:`retrack_camera` changes only the samples between the correction and
the next key frame or confident agreement in each direction (see its
docstring); everything else is kept bit for bit.

Bad input does not stop the camera: a seed outside the image, at a frame
that does not exist, or too close to the border for a template, and a frame
that cannot be read (a missing file in a numbered sequence, a size change),
are skipped with a warning naming the frame and landmark, and listed in
:attr:`TrackResult.skipped`; a seed on a flat patch is tracked (and warned
about).
"""

from __future__ import annotations

import collections
import logging
import math
import operator
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from calib import Status
from .frames import FrameError, FrameSource
from .track_refine import refine_samples
from .track_settings import TrackerSettings
from .track_state import (
    CONFIDENT,
    CONFIRMING,
    GAVE_UP,
    LOST,
    OFF,
    TRACKING,
    LandmarkTrack,
    decide,
)

__all__ = ["KEY_STATUSES", "TrackArrays", "TrackResult", "TrackerSettings", "parse_seeds", "reconcile_passes", "retrack_camera",
           "track_camera"]

logger = logging.getLogger(__name__)

_HISTORY_FRAMES = 12  # frames kept to follow re-acquisition candidates back in time
#: Statuses a key frame may carry: a click, a correction, or a tracker-made anchor.
KEY_STATUSES = (int(Status.SEEDED), int(Status.CORRECTED), int(Status.TRACKED))
#: Nearest a seed may be to the image border, px (a 3 px template must fit inside).
_BORDER_PX = 3.0


@dataclass(frozen=True, eq=False)
class TrackResult:
    """The 2-D tracks of one camera.

    Attributes
    ----------
    xy_px : (T, K, 2) float ndarray
        Distorted image points ``(x, y)`` px; NaN where missing or lost.
    score : (T, K) float ndarray
        NCC score of the match (1 at key frames); NaN where nothing was matched.
    sigma_px : (T, K) float ndarray
        Per-axis RMS position uncertainty, px (see :mod:`vision.track`);
        NaN where missing or lost.
    status : (T, K) int8 ndarray
        ``calib.Status`` codes: SEEDED, CORRECTED, TRACKED, PREDICTED, LOST or MISSING.
    fb_gap_px : (T, K) float ndarray
        Distance between the forward and the backward pass where both were
        confident, px; NaN elsewhere. Above the tolerance the sample is
        ``PREDICTED`` (flagged).
    skipped : tuple of str
        What was skipped and why (bad seeds, unreadable frames).
    """

    xy_px: np.ndarray
    score: np.ndarray
    sigma_px: np.ndarray
    status: np.ndarray
    fb_gap_px: np.ndarray | None = None
    skipped: tuple[str, ...] = ()

    def __post_init__(self):
        t, k = np.shape(self.status)
        if self.fb_gap_px is None:
            object.__setattr__(self, "fb_gap_px", np.full((t, k), np.nan))
        for name, shape in (("xy_px", (t, k, 2)), ("score", (t, k)), ("sigma_px", (t, k)), ("fb_gap_px", (t, k))):
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"{name}: expected shape {shape}, got {np.shape(getattr(self, name))}")

    @property
    def n_frames(self) -> int:
        """Number of frames ``T``."""
        return int(self.status.shape[0])

    @property
    def n_landmarks(self) -> int:
        """Number of landmarks ``K``."""
        return int(self.status.shape[1])


@dataclass
class TrackArrays:
    """One camera's tracking arrays while they are made (T frames, K landmarks), changed in place.

    ``xy (T, K, 2)`` px, ``score``, ``sigma (T, K)`` px, ``status (T, K)`` int8, and the messages of
    what was skipped.
    """

    xy: np.ndarray
    score: np.ndarray
    sigma: np.ndarray
    status: np.ndarray
    skipped: list = field(default_factory=list)

    @staticmethod
    def empty(n_frames: int, n_landmarks: int) -> TrackArrays:
        return TrackArrays(np.full((n_frames, n_landmarks, 2), np.nan), np.full((n_frames, n_landmarks), np.nan),
                       np.full((n_frames, n_landmarks), np.nan),
                       np.full((n_frames, n_landmarks), int(Status.MISSING), dtype=np.int8))

    def store(self, t, k, st, pos, sc, sg) -> None:
        self.status[t, k] = int(st)
        self.xy[t, k] = pos
        self.score[t, k] = sc
        self.sigma[t, k] = sg


def parse_seeds(seeds, n_landmarks: int, n_frames: int, size: tuple[int, int], skipped: list):
    """Key frames ``{k: {t: (x, y, status)}}``; bad clicks are skipped (listed in ``skipped``)."""
    if not isinstance(seeds, Mapping):
        raise TypeError(f"seeds: expected a mapping landmark index -> (frame, x_px, y_px) clicks, got {type(seeds).__name__}")
    w, h = size
    parsed: dict[int, dict[int, tuple[float, float, int]]] = {}
    for key, clicks in seeds.items():
        try:
            k = operator.index(key)
        except TypeError:
            raise ValueError(f"seeds: expected integer landmark indices, got {key!r}") from None
        if not 0 <= k < n_landmarks:
            raise ValueError(f"seeds: unknown landmark {k} (expected an index 0..{n_landmarks - 1} "
                             f"for n_landmarks={n_landmarks})")
        if k in parsed:
            raise ValueError(f"seeds: landmark {k} given twice")
        rows = list(clicks) if not isinstance(clicks, np.ndarray) else list(clicks)
        out: dict[int, tuple[float, float, int]] = {}
        for row in rows:
            try:
                vals = [float(v) for v in row]
            except (TypeError, ValueError):
                vals = []
            if len(vals) not in (3, 4):
                raise ValueError(f"seeds[{k}]: expected (frame, x_px, y_px) or (frame, x_px, y_px, status) "
                                 f"clicks, got {row!r}")
            frame, x, y = vals[:3]
            code = int(vals[3]) if len(vals) == 4 else int(Status.SEEDED)
            if code not in KEY_STATUSES:
                raise ValueError(f"seeds[{k}]: status {code} is not a key-frame status "
                                 f"(expected one of {KEY_STATUSES}: seeded, corrected, tracked)")
            if not (math.isfinite(frame) and frame == round(frame) and 0 <= frame < n_frames):
                skipped.append(f"landmark {k}: seed at frame {frame:g} skipped: not a frame index 0..{n_frames - 1}")
                continue
            t = int(frame)
            if not (math.isfinite(x) and math.isfinite(y) and -0.5 <= x <= w - 0.5 and -0.5 <= y <= h - 0.5):
                skipped.append(f"landmark {k}, frame {t}: seed ({x:g}, {y:g}) px skipped: outside the {w}x{h} px "
                               f"image (expected -0.5 <= x <= {w - 0.5:g}, -0.5 <= y <= {h - 0.5:g})")
                continue
            if min(x + 0.5, y + 0.5, w - 0.5 - x, h - 0.5 - y) < _BORDER_PX:
                skipped.append(f"landmark {k}, frame {t}: seed ({x:g}, {y:g}) px skipped: within {_BORDER_PX:g} px "
                               "of the image border, where no template fits")
                continue
            if t in out:
                raise ValueError(f"seeds[{k}]: two clicks at frame {t}")
            out[t] = (x, y, code)
        if out:
            parsed[k] = out
    return parsed


def _frames_in(frames, start: int, stop: int, step: int, shape: tuple[int, int], skipped: list):
    """(t, float32 frame) pairs of ``range(start, stop, step)``; unreadable frames are skipped."""
    for t in range(start, stop, step):
        try:
            img = np.asarray(frames[t])
        except FrameError as exc:
            skipped.append(f"frame {t} skipped: {exc}")
            logger.warning("frame %d skipped: %s", t, exc)
            continue
        if img.shape != shape:
            skipped.append(f"frame {t} skipped: it is {img.shape[1] if img.ndim > 1 else '?'}x{img.shape[0]} px, "
                           f"expected {shape[1]}x{shape[0]} px (the size of frame 0)")
            logger.warning("%s", skipped[-1])
            continue
        if not np.issubdtype(img.dtype, np.floating):
            raise TypeError(f"frames[{t}]: expected a float image in [0, 1], got dtype {img.dtype}")
        yield t, img.astype(np.float32, copy=False)


def _run_pass(frames, keys, *, start: int, step: int, shape, settings: TrackerSettings, other: TrackArrays | None,
              tick=None, stop=None, skipped: list) -> TrackArrays:
    """One pass over frames ``start, start + step, ...`` with every landmark of ``keys``.

    ``other``: samples already known (the other pass, or the rest of an
    earlier result) whose confident positions are places taken. ``stop(k, t,
    arrays)`` may end landmark ``k``'s pass after frame ``t``.
    """
    s = settings
    n_frames = len(frames)
    out = TrackArrays.empty(n_frames, other.status.shape[1] if other is not None else max(keys) + 1)
    tracks = {k: LandmarkTrack(k, s) for k in sorted(keys)}
    history: collections.deque = collections.deque(maxlen=_HISTORY_FRAMES)
    finished: set[int] = set()
    end = n_frames if step > 0 else -1
    for t, frame in _frames_in(frames, start, end, step, shape, skipped):
        seeded = {k: keys[k][t] for k in tracks if t in keys[k] and k not in finished}
        for k, (x, y, code) in seeded.items():
            tracks[k].seed(frame, t, (x, y))
            out.store(t, k, code, (x, y), 1.0, s.seed_sigma_px)
            if tracks[k].core.flat:
                skipped.append(f"landmark {k}, frame {t}: seed ({x:g}, {y:g}) px is on a flat patch (no texture "
                               "to match): not tracked from there")
        taken = {int(k): tuple(out.xy[t, k]) for k in np.flatnonzero(np.isin(out.status[t], CONFIDENT + (2,)))}
        if other is not None:
            for k in np.flatnonzero(np.isin(other.status[t], CONFIDENT + (2,))):
                k = int(k)
                if k not in tracks or tracks[k].mode == OFF or k in finished:
                    taken.setdefault(k, tuple(other.xy[t, k]))
        tracking = [k for k, lm in tracks.items()
                    if k not in seeded and k not in finished and lm.mode in (TRACKING, CONFIRMING)]
        lost = [k for k, lm in tracks.items() if k not in seeded and k not in finished and lm.mode in (LOST, GAVE_UP)]
        decide(tracking, tracks, frame, t, history, taken, out.xy, out.status, out.store, s.min_separation_px)
        taken.update({k: tuple(out.xy[t, k]) for k in tracking if out.status[t, k] == Status.TRACKED})
        decide(lost, tracks, frame, t, history, taken, out.xy, out.status, out.store, s.min_separation_px)
        history.append((t, frame))
        if stop is not None:
            finished.update(k for k in tracks if k not in finished and tracks[k].mode != OFF and stop(k, t, out))
            if len(finished) == len(tracks):
                break
        if tick is not None:
            tick()
    return out


def _nearest_key_distance(keys_k: dict, t: int, direction: int) -> int:
    """Frames from ``t`` back to the key frame a pass in ``direction`` started from (inf if none)."""
    before = [tk for tk in keys_k if (t - tk) * direction >= 0]
    return min((abs(t - tk) for tk in before), default=math.inf)


def reconcile_passes(fwd: TrackArrays, bwd: TrackArrays | None, keys, s: TrackerSettings):
    """Merge the two passes (:mod:`vision.track`); returns (arrays, fb_gap_px)."""
    T, K = fwd.status.shape
    gap = np.full((T, K), np.nan)
    if bwd is None:
        return fwd, gap
    out = TrackArrays(fwd.xy.copy(), fwd.score.copy(), fwd.sigma.copy(), fwd.status.copy())
    conf_codes = (int(Status.TRACKED),)
    for k in range(K):
        keys_k = keys.get(k, {})
        for t in range(T):
            if t in keys_k:
                continue
            sf, sb = int(fwd.status[t, k]), int(bwd.status[t, k])
            if sb == Status.MISSING:
                continue
            if sf == Status.MISSING:
                out.store(t, k, sb, bwd.xy[t, k], bwd.score[t, k], bwd.sigma[t, k])
                continue
            nearer_fwd = _nearest_key_distance(keys_k, t, 1) <= _nearest_key_distance(keys_k, t, -1)
            near, far = (fwd, bwd) if nearer_fwd else (bwd, fwd)
            if sf in conf_codes and sb in conf_codes:
                d = float(np.hypot(*(fwd.xy[t, k] - bwd.xy[t, k])))
                gap[t, k] = d
                tol = max(s.fb_tolerance_px, 3.0 * math.hypot(fwd.sigma[t, k], bwd.sigma[t, k]))
                if d <= tol:
                    out.store(t, k, Status.TRACKED, 0.5 * (fwd.xy[t, k] + bwd.xy[t, k]),
                              max(fwd.score[t, k], bwd.score[t, k]), 0.5 * (fwd.sigma[t, k] + bwd.sigma[t, k]))
                else:
                    out.store(t, k, Status.PREDICTED, near.xy[t, k], near.score[t, k], max(d, near.sigma[t, k]))
            elif sf in conf_codes or sb in conf_codes:
                one, other = (fwd, bwd) if sf in conf_codes else (bwd, fwd)
                d = float(np.hypot(*(one.xy[t, k] - other.xy[t, k])))  # NaN unless the other predicted a place
                if d > max(s.fb_tolerance_px, 3.0 * math.hypot(one.sigma[t, k], other.sigma[t, k])):
                    gap[t, k] = d  # the other pass doubted, and put it elsewhere: flag
                    out.store(t, k, Status.PREDICTED, one.xy[t, k], one.score[t, k], d)
                else:
                    out.store(t, k, Status.TRACKED, one.xy[t, k], one.score[t, k], one.sigma[t, k])
            elif Status.PREDICTED in (sf, sb):
                one = near if int(near.status[t, k]) == Status.PREDICTED else far
                out.store(t, k, Status.PREDICTED, one.xy[t, k], one.score[t, k], one.sigma[t, k])
            else:
                out.store(t, k, Status.LOST, (math.nan, math.nan), near.score[t, k], math.nan)
    return out, gap


def _check_common(frames, settings, n_landmarks, progress):
    s = TrackerSettings() if settings is None else settings
    if not isinstance(s, TrackerSettings):
        raise TypeError(f"settings: expected a TrackerSettings, got {type(settings).__name__}")
    if isinstance(n_landmarks, bool) or not isinstance(n_landmarks, int | np.integer) or n_landmarks < 1:
        raise ValueError(f"n_landmarks: expected an integer >= 1, got {n_landmarks!r}")
    if progress is not None and not callable(progress):
        raise TypeError(f"progress: expected a callable (done, total), got {type(progress).__name__}")
    try:
        n_frames = len(frames)
    except TypeError:
        raise TypeError(f"frames: expected a FrameSource or a sequence of 2-D images, got {type(frames).__name__}") from None
    if n_frames < 1:
        raise ValueError("frames: expected at least one frame, got none")
    if isinstance(frames, FrameSource):
        size = tuple(frames.image_size)
    else:
        first = np.asarray(frames[0])
        if first.ndim != 2:
            raise ValueError(f"frames[0]: expected a 2-D grey image (H, W), got shape {first.shape}")
        size = (first.shape[1], first.shape[0])
    return s, n_frames, size


def _result(arr: TrackArrays, gap, skipped) -> TrackResult:
    return TrackResult(arr.xy, arr.score, arr.sigma, arr.status, gap, tuple(dict.fromkeys(skipped)))


def track_camera(frames, seeds, *, n_landmarks: int, settings: TrackerSettings | None = None,
                 progress: Callable[[int, int], object] | None = None, previous: TrackResult | None = None,
                 landmarks=None) -> TrackResult:
    """Track the seeded landmarks of one camera through all its frames.

    See the module docstring for the passes, the reconciliation, the
    statuses and the template policy.

    Parameters
    ----------
    frames : FrameSource or sequence of (H, W) float ndarray
        The camera's frames (``len`` and indexing). Each is read up to three
        times (forward, backward, refinement): wrap a decoding source in
        :class:`vision.CachedFrames` to decode each frame once.
    seeds : mapping int -> sequence of (frame, x_px, y_px[, status])
        Key frames per landmark index: frame index and distorted image
        point ``(x, y)`` px, and optionally the status the key carries
        (:data:`KEY_STATUSES`; default ``SEEDED``, a click). Any frames;
        landmarks without keys stay ``MISSING``.
    n_landmarks : int
        Number of landmarks ``K`` of the result (>= 1).
    settings : TrackerSettings, optional
        Tracker parameters; default ``TrackerSettings()``.
    progress : callable (done, total) -> None, optional
        Called after each processed frame with the frames done so far and
        the total over all passes.
    previous : TrackResult, optional
        With ``landmarks``: an earlier result of these frames. Only the
        given landmarks are tracked again (from their keys in ``seeds``);
        every other landmark's samples are copied from ``previous`` and its
        confident positions are places taken, as if it were tracked too.
    landmarks : iterable of int, optional
        The landmarks to track again (requires ``previous``).

    Returns
    -------
    TrackResult
        ``(T, K, 2)`` positions px, ``(T, K)`` scores, uncertainties px,
        status codes and forward-backward gaps px, and what was skipped.

    Raises
    ------
    ValueError, TypeError
        For an unknown landmark index, malformed seeds, or frames that are
        not 2-D float images. Seeds outside the image or the frame range
        and unreadable frames are skipped instead (``TrackResult.skipped``).

    Examples
    --------
    A Gaussian blob moving 1.5 px per frame to the right:

    >>> yy, xx = np.mgrid[0:40, 0:60]
    >>> frames = [np.exp(-((xx - 20 - 1.5 * t) ** 2 + (yy - 20) ** 2) / 8.0) for t in range(4)]
    >>> res = track_camera(frames, {0: [(0, 20.0, 20.0)]}, n_landmarks=2)
    >>> res.status.tolist()
    [[1, 0], [3, 0], [3, 0], [3, 0]]
    >>> res.xy_px[:, 0, 0].round(2).tolist()
    [20.0, 21.5, 23.0, 24.5]
    """
    s, n_frames, size = _check_common(frames, settings, n_landmarks, progress)
    shape = (size[1], size[0])
    skipped: list[str] = []
    keys = parse_seeds(seeds, int(n_landmarks), n_frames, size, skipped)
    subset = None
    if landmarks is not None or previous is not None:
        if landmarks is None or not isinstance(previous, TrackResult):
            raise TypeError("previous, landmarks: expected both (a TrackResult and landmark indices) or neither")
        if previous.status.shape != (n_frames, int(n_landmarks)):
            raise ValueError(f"previous: expected a result of shape {(n_frames, int(n_landmarks))}, "
                             f"got {previous.status.shape}")
        subset = sorted({operator.index(k) for k in landmarks})
        keys = {k: v for k, v in keys.items() if k in subset}
        skipped = []  # the other landmarks' messages are in previous.skipped
        if not keys:
            return previous
    for msg in skipped:
        logger.warning("%s", msg)
    if not keys:
        logger.info("track_camera: no usable seeds, every landmark stays missing")
        return _result(TrackArrays.empty(n_frames, int(n_landmarks)), np.full((n_frames, int(n_landmarks)), np.nan),
                       skipped)
    first = min(min(v) for v in keys.values())
    last = max(max(v) for v in keys.values())
    total = (n_frames - first) + (last + 1 if last > 0 else 0) + (n_frames if s.refine_symmetric else 0)
    done = [0]

    def tick():
        done[0] += 1
        if progress is not None:
            progress(min(done[0], total), total)

    tic = time.perf_counter()
    base = TrackArrays.empty(n_frames, int(n_landmarks))
    if subset is not None:  # the other landmarks, as they were
        base = TrackArrays(previous.xy_px.copy(), previous.score.copy(), previous.sigma_px.copy(),
                       previous.status.copy())
        base.status[:, list(keys)] = int(Status.MISSING)
    fwd = _run_pass(frames, keys, start=first, step=1, shape=shape, settings=s, other=base, tick=tick,
                    skipped=skipped)
    bwd = None
    if last > 0:
        other = fwd
        if subset is not None:
            other = TrackArrays(base.xy.copy(), base.score.copy(), base.sigma.copy(), base.status.copy())
            cols = list(keys)
            other.xy[:, cols], other.status[:, cols] = fwd.xy[:, cols], fwd.status[:, cols]
        bwd = _run_pass(frames, keys, start=last, step=-1, shape=shape, settings=s, other=other, tick=tick,
                        skipped=skipped)
    arr, gap = reconcile_passes(fwd, bwd, keys, s)
    refine_samples(frames, arr, keys, s, shape, skipped, tick=tick)
    if subset is not None:
        out = TrackArrays(previous.xy_px.copy(), previous.score.copy(), previous.sigma_px.copy(), previous.status.copy())
        full_gap = previous.fb_gap_px.copy()
        for k in subset:
            out.xy[:, k], out.score[:, k], out.sigma[:, k], out.status[:, k] = (
                arr.xy[:, k], arr.score[:, k], arr.sigma[:, k], arr.status[:, k])
            full_gap[:, k] = gap[:, k]
        return _result(out, full_gap, [*previous.skipped, *skipped])
    elapsed = time.perf_counter() - tic
    logger.info("track_camera: %d frames, %d landmarks in %.1f s", n_frames, len(keys), elapsed)
    return _result(arr, gap, skipped)


def retrack_camera(frames, result: TrackResult, seeds, *, landmark: int, frame: int, xy_px,
                   status: int = int(Status.CORRECTED), settings: TrackerSettings | None = None,
                   progress=None) -> TrackResult:
    """Re-track one landmark from a corrected point, leaving every other sample as it was.

    The correction becomes a key frame (``status``, default ``CORRECTED``).
    From it the landmark is tracked forwards and backwards until the next
    key frame of that landmark in each direction, or until the new track
    agrees with the old one (both confident, within ``fb_tolerance_px``)
    in two consecutive frames; those two and the samples beyond are kept as
    they were. Other landmarks' confident samples are places taken, as
    during tracking.

    Parameters
    ----------
    frames : FrameSource or sequence of (H, W) float ndarray
        The camera's frames, as given to :func:`track_camera`.
    result : TrackResult
        The camera's current tracks.
    seeds : mapping int -> sequence of (frame, x_px, y_px[, status])
        The key frames the result was tracked from (the correction is added
        to them; a key of ``landmark`` at ``frame`` is replaced).
    landmark, frame : int
        Which sample was corrected.
    xy_px : (2,) float, px
        The corrected point.
    status : int
        ``Status.CORRECTED`` (a person's correction) or another key status.
    settings : TrackerSettings, optional
    progress : callable (done, total), optional
        Called after each frame a pass processes (``total`` is the number
        of frames: an upper bound, since the passes stop early).

    Returns
    -------
    TrackResult
        A new result; ``result`` is not modified.

    Examples
    --------
    >>> from vision import track_camera
    >>> yy, xx = np.mgrid[0:40, 0:60]
    >>> frames = [np.exp(-((xx - 20 - 1.5 * t) ** 2 + (yy - 20) ** 2) / 8.0) for t in range(6)]
    >>> res = track_camera(frames, {0: [(0, 20.0, 20.0)]}, n_landmarks=1)
    >>> drift = np.zeros((6, 1, 2)); drift[3:, 0, 0] = 5.0  # the track jumped 5 px at frame 3
    >>> bad = TrackResult(res.xy_px + drift, res.score, res.sigma_px, res.status)
    >>> new = retrack_camera(frames, bad, {0: [(0, 20.0, 20.0)]}, landmark=0, frame=3, xy_px=(24.5, 20.0))
    >>> new.status[:, 0].tolist(), new.xy_px[:, 0, 0].round(2).tolist()
    ([1, 3, 3, 2, 3, 3], [20.0, 21.5, 23.0, 24.5, 26.0, 27.5])
    """
    s, n_frames, size = _check_common(frames, settings, result.n_landmarks, progress)
    if not isinstance(result, TrackResult):
        raise TypeError(f"result: expected a TrackResult, got {type(result).__name__}")
    if result.n_frames != n_frames:
        raise ValueError(f"result: expected {n_frames} frames (as frames), got {result.n_frames}")
    k, f = operator.index(landmark), operator.index(frame)
    if not 0 <= k < result.n_landmarks:
        raise ValueError(f"landmark: expected an index 0..{result.n_landmarks - 1}, got {k}")
    x, y = (float(v) for v in xy_px)
    shape = (size[1], size[0])
    skipped = list(result.skipped)
    keys = parse_seeds({j: c for j, c in seeds.items()}, result.n_landmarks, n_frames, size, skipped)
    fixed = parse_seeds({k: [(f, x, y, int(status))]}, result.n_landmarks, n_frames, size, [])
    if not fixed:
        raise ValueError(f"xy_px: the correction ({x:g}, {y:g}) px at frame {f} is outside frames 0..{n_frames - 1} "
                         f"or the {size[0]}x{size[1]} px image (or within {_BORDER_PX:g} px of its border)")
    keys_k = {**keys.get(k, {}), **fixed[k]}
    old = TrackArrays(result.xy_px.copy(), result.score.copy(), result.sigma_px.copy(), result.status.copy())
    new = TrackArrays(old.xy.copy(), old.score.copy(), old.sigma.copy(), old.status.copy())
    new.store(f, k, int(status), (x, y), 1.0, s.seed_sigma_px)
    others = TrackArrays(old.xy.copy(), old.score.copy(), old.sigma.copy(), old.status.copy())
    others.status[:, k] = int(Status.MISSING)
    changed = [f]
    done = [0]

    def tick():
        done[0] += 1
        if progress is not None:
            progress(min(done[0], n_frames), n_frames)

    for step in (1, -1):
        agree = [0, None]  # frames in a row the new track agrees with the old one, and the first of them

        def stop(j, t, arr, step=step, agree=agree):
            if t == f:
                return False
            if t in keys_k:
                return True
            ok = (arr.status[t, j] == Status.TRACKED and old.status[t, j] in CONFIDENT
                  and math.dist(arr.xy[t, j], old.xy[t, j]) <= s.fb_tolerance_px)
            agree[0] = agree[0] + 1 if ok else 0
            agree[1] = (t if agree[0] == 1 else agree[1]) if ok else None
            return agree[0] >= 2

        part = _run_pass(frames, {k: keys_k}, start=f, step=step, shape=shape, settings=s, other=others,
                         stop=stop, skipped=skipped, tick=tick)
        kept_from = agree[1] if agree[0] >= 2 else None  # the old samples it agreed with stay as they were
        t = f + step
        while (0 <= t < n_frames and t not in keys_k and t != kept_from
               and part.status[t, k] != Status.MISSING):
            new.store(t, k, part.status[t, k], part.xy[t, k], part.score[t, k], part.sigma[t, k])
            changed.append(t)
            t += step
    redo = TrackArrays(new.xy, new.score, new.sigma, new.status.copy())
    redo.status[[t for t in range(n_frames) if t not in changed], :] = int(Status.MISSING)
    redo.status[:, [j for j in range(result.n_landmarks) if j != k]] = int(Status.MISSING)
    refine_samples(frames, redo, {k: keys_k}, s, shape, skipped, frames_to_do=changed)
    gap = result.fb_gap_px.copy()
    gap[changed, k] = np.nan
    return _result(new, gap, skipped)
