"""Normalised cross-correlation template tracking of one camera's landmarks.

:func:`track_camera` follows every seeded landmark of one camera through its
frames with :func:`vision.subpixel.correlation_map` (``TM_CCOEFF_NORMED``
plus a sub-pixel quadratic peak fit). All landmarks are tracked together
frame by frame, so each frame is decoded once per pass:

* a forward pass from the earliest seed frame to the last frame, and
* a backward pass from the latest *first* seed of any landmark down to
  frame 0 (each landmark is tracked backwards from its own first seed).

At a seed frame the sample is the click itself (``Status.SEEDED``). Tracking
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
"""

from __future__ import annotations

import collections
import logging
import math
import operator
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from calib.provenance import Status

from vision.frames import FrameSource
from vision.track_state import CONFIDENT, CONFIRMING, GAVE_UP, LOST, OFF, TRACKING, LandmarkTrack, decide

__all__ = ["TrackerSettings", "TrackResult", "track_camera"]

logger = logging.getLogger(__name__)

_MOTION_MODELS = ("position", "velocity", "acceleration")
_HISTORY_FRAMES = 12  # frames kept to follow re-acquisition candidates back in time


@dataclass(frozen=True)
class TrackerSettings:
    """Parameters of :func:`track_camera` (the module docstring says how they act).

    The defaults suit landmarks about 10 px in radius (the synthetic trials'
    markers at 1024x768) filmed at 100 frames/s; scale the pixel sizes with
    the landmarks' size in the image.

    Attributes
    ----------
    template_half_px : int
        Half size of the matching template, px (``2 n + 1`` pixels square):
        the tracked detail itself (a marker, a joint) with a small margin. It
        finds the candidates and gives the position and the score (see also
        ``template_scale``).
    context_half_px : int
        Half size of the context template, px: 0 for none, else
        ``> template_half_px``, about twice the tracked detail's size so that
        it holds its surroundings (the limb, the neighbouring landmarks). It
        only chooses between candidates the matching template scores alike.
    template_scale : float
        When > 0, each landmark's template sizes are set at its seed from the
        size of the feature under the click: the matching template's half size
        is ``template_scale`` times the feature's blob scale
        (:func:`vision.subpixel.blob_scale`), between 3 px and
        ``2 * template_half_px``, and the context template keeps its ratio to
        it. 0 uses ``template_half_px`` and ``context_half_px`` as they are.
    candidate_margin : float
        Peaks scoring within this margin of the best one (inside the gate)
        are candidates, compared by matching plus context score, in [0, 1].
    search_radius_px : int
        Half size of the square search window for a landmark at rest, px.
    search_speed_factor : float
        Extra search half size per px/frame of the landmark's speed, >= 0.
    initial_search_radius_px : int
        Search half size while no velocity is known (the first frame after a
        seed), px; ``>= search_radius_px``.
    max_jump_px : float
        Gate at rest: the largest plausible distance between the match and
        the prediction, px (a farther match is a loss). While no velocity is
        known only the search window limits the step.
    jump_speed_factor : float
        Gate growth per px/frame of speed, >= 0.
    min_score : float
        NCC score below which a match is doubtful (``PREDICTED``), in [-1, 1].
    lost_score : float
        NCC score below which the landmark is ``LOST``; ``< min_score``.
    doubtful_drop : float
        A score this far below the landmark's typical score is doubtful, in [0, 1].
    lost_drop : float
        A score this far below the typical score is an occlusion (``LOST``);
        ``> doubtful_drop``.
    ambiguity_margin : float
        A second candidate scoring (matching plus context) within this margin
        of the best makes the match doubtful, in [0, 1]; 0 disables the test.
    min_separation_px : float
        Two landmarks closer than this in one frame are one too many, px;
        also how far from other landmarks' confident positions a
        re-acquisition candidate must be; 0 disables the test.
    reference_weight : float
        Weight in [0, 1] of the seed template in each template (1: never adapt).
    update_rate : float
        Rate in [0, 1] of the adaptive templates' exponential update.
    motion_model : str
        Highest prediction model: ``"position"`` (search around the last
        sample), ``"velocity"`` or ``"acceleration"`` (:mod:`vision.motion`).
    max_predicted_frames : int
        Most doubtful (``PREDICTED``) frames in a row before the landmark is
        declared lost.
    reacquire_frames : int
        Frames after a loss during which the landmark is searched for again
        (0: a lost landmark stays lost until its next seed).
    reacquire_radius_px : int
        Largest gate while re-acquiring (and largest search half size), px;
        ``>= initial_search_radius_px``.
    reacquire_score : float
        NCC score needed to re-acquire a lost landmark (and to follow a
        candidate back in time); ``>= min_score``.
    min_contrast_ratio : float
        Image windows whose intensity standard deviation is below this
        fraction of the seed patch's score 0 (NCC is contrast-invariant and
        would otherwise match noise on a flat occluder), in [0, 1].
    seed_sigma_px : float
        ``sigma_px`` given to seeded (clicked) samples, px.
    snap_seeds_px : float
        Largest correction of a click to the centre of a point-symmetric
        feature under it (a marker; :func:`vision.subpixel.symmetric_centre`),
        px; 0 tracks from the clicks as they are. The seed sample keeps the
        click; the templates and the track start from the centre.
    snap_min_symmetry : float
        Smallest symmetry score (NCC of the patch with its half turn) that
        allows the correction, in [-1, 1].

    Examples
    --------
    >>> TrackerSettings(search_radius_px=12).template_half_px
    12
    >>> TrackerSettings(min_score=0.3)
    Traceback (most recent call last):
    ...
    ValueError: lost_score: expected a value below min_score=0.3, got 0.35
    """

    template_half_px: int = 12
    context_half_px: int = 24
    template_scale: float = 3.4
    candidate_margin: float = 0.15
    search_radius_px: int = 8
    search_speed_factor: float = 0.5
    initial_search_radius_px: int = 40
    max_jump_px: float = 6.0
    jump_speed_factor: float = 0.3
    min_score: float = 0.85
    lost_score: float = 0.35
    doubtful_drop: float = 0.1
    lost_drop: float = 0.25
    ambiguity_margin: float = 0.05
    min_separation_px: float = 6.0
    reference_weight: float = 0.5
    update_rate: float = 0.2
    motion_model: str = "acceleration"
    max_predicted_frames: int = 3
    reacquire_frames: int = 15
    reacquire_radius_px: int = 60
    reacquire_score: float = 0.9
    min_contrast_ratio: float = 0.2
    seed_sigma_px: float = 0.5
    snap_seeds_px: float = 1.5
    snap_min_symmetry: float = 0.8

    def __post_init__(self):
        def integer(name: str, low: int) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < low:
                raise ValueError(f"{name}: expected an integer >= {low}, got {v!r}")

        def real(name: str, low: float, high: float, *, open_low: bool = False) -> None:
            v = getattr(self, name)
            ok = isinstance(v, int | float | np.floating | np.integer) and not isinstance(v, bool)
            ok = ok and math.isfinite(v) and (v > low if open_low else v >= low) and v <= high
            if not ok:
                bracket = "(" if open_low else "["
                raise ValueError(f"{name}: expected a number in {bracket}{low:g}, {high:g}], got {v!r}")

        def at_least(name: str, other: str) -> None:
            if getattr(self, name) < getattr(self, other):
                raise ValueError(f"{name}: expected >= {other}={getattr(self, other):g}, got {getattr(self, name):g}")

        integer("template_half_px", 1)
        integer("context_half_px", 0)
        if 0 < self.context_half_px <= self.template_half_px:
            raise ValueError(f"context_half_px: expected 0 or a value above template_half_px={self.template_half_px}, "
                             f"got {self.context_half_px}")
        real("template_scale", 0.0, math.inf)
        real("candidate_margin", 0.0, 1.0)
        integer("search_radius_px", 1)
        real("search_speed_factor", 0.0, math.inf)
        integer("initial_search_radius_px", 1)
        at_least("initial_search_radius_px", "search_radius_px")
        real("max_jump_px", 0.0, math.inf, open_low=True)
        real("jump_speed_factor", 0.0, math.inf)
        real("min_score", -1.0, 1.0)
        real("lost_score", -1.0, 1.0)
        if not self.lost_score < self.min_score:
            raise ValueError(f"lost_score: expected a value below min_score={self.min_score:g}, got {self.lost_score:g}")
        real("doubtful_drop", 0.0, 1.0)
        real("lost_drop", 0.0, 2.0)
        if not self.lost_drop > self.doubtful_drop:
            raise ValueError(f"lost_drop: expected a value above doubtful_drop={self.doubtful_drop:g}, "
                             f"got {self.lost_drop:g}")
        real("ambiguity_margin", 0.0, 1.0)
        real("min_separation_px", 0.0, math.inf)
        real("reference_weight", 0.0, 1.0)
        real("update_rate", 0.0, 1.0)
        if self.motion_model not in _MOTION_MODELS:
            raise ValueError(f"motion_model: expected one of {', '.join(map(repr, _MOTION_MODELS))}, "
                             f"got {self.motion_model!r}")
        integer("max_predicted_frames", 0)
        integer("reacquire_frames", 0)
        integer("reacquire_radius_px", 1)
        at_least("reacquire_radius_px", "initial_search_radius_px")
        real("reacquire_score", -1.0, 1.0)
        at_least("reacquire_score", "min_score")
        real("min_contrast_ratio", 0.0, 1.0)
        real("seed_sigma_px", 0.0, math.inf, open_low=True)
        real("snap_seeds_px", 0.0, math.inf)
        real("snap_min_symmetry", -1.0, 1.0)


@dataclass(frozen=True, eq=False)
class TrackResult:
    """The 2-D tracks of one camera.

    Attributes
    ----------
    xy_px : (T, K, 2) float ndarray
        Distorted image points ``(x, y)`` px; NaN where missing or lost.
    score : (T, K) float ndarray
        NCC score of the match (1 at seeds; also recorded for lost samples
        where a window was searched); NaN where nothing was matched.
    sigma_px : (T, K) float ndarray
        Per-axis RMS position uncertainty, px (``vision.subpixel``; seeds get
        ``TrackerSettings.seed_sigma_px``); NaN where missing or lost.
    status : (T, K) int8 ndarray
        ``calib.Status`` codes: SEEDED, TRACKED, PREDICTED, LOST or MISSING.
    """

    xy_px: np.ndarray
    score: np.ndarray
    sigma_px: np.ndarray
    status: np.ndarray

    def __post_init__(self):
        t, k = np.shape(self.status)
        for name, shape in (("xy_px", (t, k, 2)), ("score", (t, k)), ("sigma_px", (t, k))):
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


def _parse_seeds(seeds, n_landmarks: int, n_frames: int, size: tuple[int, int]):
    if not isinstance(seeds, Mapping):
        raise TypeError(f"seeds: expected a mapping landmark index -> (frame, x_px, y_px) clicks, got {type(seeds).__name__}")
    w, h = size
    parsed: dict[int, dict[int, tuple[float, float]]] = {}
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
        try:
            arr = np.asarray(clicks, dtype=float)
        except (TypeError, ValueError):
            arr = None
        if arr is not None and arr.size == 0:
            continue  # no clicks: the landmark stays missing
        if arr is None or arr.ndim != 2 or arr.shape[1] != 3:
            raise ValueError(f"seeds[{k}]: expected a sequence of (frame, x_px, y_px) clicks, got {clicks!r}")
        parsed[k] = {}
        for frame, x, y in arr:
            if not (math.isfinite(frame) and frame == round(frame) and 0 <= frame < n_frames):
                raise ValueError(f"seeds[{k}]: frame {frame:g} is not a frame index 0..{n_frames - 1}")
            t = int(frame)
            if not (math.isfinite(x) and math.isfinite(y) and -0.5 <= x <= w - 0.5 and -0.5 <= y <= h - 0.5):
                raise ValueError(f"seeds[{k}] at frame {t}: ({x:g}, {y:g}) px is outside the {w}x{h} px image "
                                 f"(expected -0.5 <= x <= {w - 0.5:g}, -0.5 <= y <= {h - 0.5:g})")
            if t in parsed[k]:
                raise ValueError(f"seeds[{k}]: two clicks at frame {t}")
            parsed[k][t] = (float(x), float(y))
    return parsed


def _iterate(frames, start: int, step: int, shape: tuple[int, int]):
    """(t, float32 frame) pairs from ``start`` to the end in the direction of ``step``."""
    if isinstance(frames, FrameSource) or hasattr(frames, "iter_frames"):
        pairs = frames.iter_frames(start, None, step)
    else:
        stop = len(frames) if step > 0 else -1
        pairs = ((t, frames[t]) for t in range(start, stop, step))
    for t, frame in pairs:
        img = np.asarray(frame)
        if img.shape != shape:
            raise ValueError(f"frames[{t}]: expected a 2-D grey image of shape {shape} (as frame 0), got {img.shape}")
        if not np.issubdtype(img.dtype, np.floating):
            raise TypeError(f"frames[{t}]: expected a float image in [0, 1], got dtype {img.dtype}")
        yield t, img.astype(np.float32, copy=False)


def track_camera(frames, seeds, *, n_landmarks: int, settings: TrackerSettings | None = None,
                 progress: Callable[[int, int], object] | None = None) -> TrackResult:
    """Track the seeded landmarks of one camera through all its frames.

    See the module docstring for the passes, the statuses and the template
    policy.

    Parameters
    ----------
    frames : FrameSource or sequence of (H, W) float ndarray
        The camera's frames (``len`` and indexing, or a ``FrameSource`` whose
        ``iter_frames`` is used so each frame is decoded once per pass).
    seeds : mapping int -> sequence of (frame, x_px, y_px)
        Manual clicks per landmark index: frame index and distorted image
        point ``(x, y)`` px. Any frames, at least one click per tracked
        landmark; landmarks without clicks stay ``MISSING``.
    n_landmarks : int
        Number of landmarks ``K`` of the result (>= 1).
    settings : TrackerSettings, optional
        Tracker parameters; default ``TrackerSettings()``.
    progress : callable (done, total) -> None, optional
        Called after each processed frame with the frames done so far and
        the total over both passes.

    Returns
    -------
    TrackResult
        ``(T, K, 2)`` positions px, ``(T, K)`` scores, uncertainties px and
        status codes.

    Raises
    ------
    ValueError
        For an unknown landmark, a seed frame outside ``0..T-1``, a seed
        outside the image, or frames of different shapes.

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
    shape = (size[1], size[0])
    clicks = _parse_seeds(seeds, int(n_landmarks), n_frames, size)

    xy = np.full((n_frames, n_landmarks, 2), np.nan)
    score = np.full((n_frames, n_landmarks), np.nan)
    sigma = np.full((n_frames, n_landmarks), np.nan)
    status = np.full((n_frames, n_landmarks), int(Status.MISSING), dtype=np.int8)
    result = TrackResult(xy, score, sigma, status)
    if not clicks:
        logger.info("track_camera: no seeds, every landmark stays missing")
        return result

    first_seed = {k: min(c) for k, c in clicks.items()}
    fwd_start = min(first_seed.values())
    bwd_start = max(first_seed.values())
    total = (n_frames - fwd_start) + (bwd_start + 1 if bwd_start > 0 else 0)
    done = 0

    def store(t, k, st, pos, sc, sg):
        status[t, k] = int(st)
        xy[t, k] = pos
        score[t, k] = sc
        sigma[t, k] = sg

    passes = [("forward", fwd_start, 1)] + ([("backward", bwd_start, -1)] if bwd_start > 0 else [])
    for name, start, step in passes:
        tracks = {k: LandmarkTrack(k, s) for k in sorted(clicks)}
        history: collections.deque = collections.deque(maxlen=_HISTORY_FRAMES)
        tic, count = time.perf_counter(), 0
        for t, frame in _iterate(frames, start, step, shape):
            seeded = {k: clicks[k][t] for k in tracks
                      if (step > 0 and t in clicks[k]) or (step < 0 and t == first_seed[k])}
            for k, xy0 in seeded.items():
                tracks[k].seed(frame, t, xy0)
                store(t, k, Status.SEEDED, xy0, 1.0, s.seed_sigma_px)
            # places already taken: this frame's seeds and the other pass's confident samples
            taken = {int(k): tuple(xy[t, k]) for k in np.flatnonzero(np.isin(status[t], CONFIDENT))
                     if int(k) not in tracks or tracks[int(k)].mode == OFF or int(k) in seeded}
            tracking = [k for k, lm in tracks.items() if k not in seeded and lm.mode in (TRACKING, CONFIRMING)]
            lost = [k for k, lm in tracks.items() if k not in seeded and lm.mode in (LOST, GAVE_UP)]
            decide(tracking, tracks, frame, t, history, taken, xy, status, store, s.min_separation_px)
            taken.update({k: tuple(xy[t, k]) for k in tracking if status[t, k] == Status.TRACKED})
            decide(lost, tracks, frame, t, history, taken, xy, status, store, s.min_separation_px)
            history.append((t, frame))
            count += 1
            done += 1
            if progress is not None:
                progress(done, total)
        elapsed = time.perf_counter() - tic
        logger.info("track_camera: %s pass over %d frames, %d landmarks, %.1f frames/s",
                    name, count, len(tracks), count / elapsed if elapsed > 0 else math.inf)
    return result
