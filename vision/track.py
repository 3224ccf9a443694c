"""Normalised cross-correlation template tracking of one camera's landmarks.

:func:`track_camera` follows every seeded landmark of one camera through its
frames with :func:`vision.subpixel.correlation_map` (``TM_CCOEFF_NORMED``
plus a sub-pixel quadratic peak fit). All landmarks are tracked together
frame by frame, so each frame is decoded once per pass:

* a forward pass from the earliest seed frame to the last frame, and
* a backward pass from the latest *first* seed of any landmark down to
  frame 0 (each landmark is tracked backwards from its own first seed).

At a seed frame the sample is the click itself (``Status.SEEDED``) and the
click's template becomes the landmark's reference template from then on
(a later seed re-anchors the forward pass).

Per frame and landmark (see :class:`TrackerSettings` for the numbers):

1. **predict** the position from the last measured samples
   (:func:`vision.motion.predict_position`: constant acceleration from three
   consecutive samples, else constant velocity, else the last position);
2. **search** the template in a window around the prediction whose half size
   grows with the landmark's speed (``search_radius_px +
   search_speed_factor * speed``), or ``initial_search_radius_px`` while no
   velocity is known (the first frame after a seed or a re-acquisition);
   the template is large (``template_half_px``, several times a marker or a
   joint) so that its surroundings tell apart landmarks that look alike;
3. **classify** the best correlation peak:

   * ``LOST`` (NaN position; the last position is never held): no interior
     peak (window outside the image, peak on the window edge), a score
     ``< lost_score`` or ``lost_drop`` below the landmark's *typical score*
     (the median of its recent confident scores: an occlusion makes the score
     fall even where the absolute level stays high), or a distance from the
     prediction beyond the gate ``max_jump_px + jump_speed_factor * speed``;
   * doubtful, ``PREDICTED``: a score ``< min_score`` or ``doubtful_drop``
     below the typical score, or *ambiguous*: another peak, farther than
     half the template size from the best and within the gate, scores
     within ``ambiguity_margin`` of it (two candidates the appearance cannot
     separate). The sample is the *prediction* (the code's meaning: "the
     tracker's prediction, the match was doubtful"), its ``sigma_px`` the
     match's combined with the match-prediction distance; more than
     ``max_predicted_frames`` doubtful frames in a row are a loss;
   * otherwise ``TRACKED``; the position is refined with the template's
     central ``refine_half_px`` part (the landmark itself, without the
     surroundings that move differently) within 2 px of the peak;

4. **exclusion**: two landmarks cannot be at the same place. When two
   ``TRACKED`` candidates of a frame are closer than ``min_separation_px``
   (one landmark jumped onto another, or one hides the other), the one whose
   score fell more below its typical score is ``LOST``; a seed always wins;
5. **re-acquisition**: after a loss the landmark is searched for
   ``reacquire_frames`` frames around its extrapolated position in a window
   that grows with the frames lost (up to ``reacquire_radius_px``); it is
   re-acquired (``TRACKED``) only on an unambiguous peak scoring at least
   ``reacquire_score`` and no more than ``doubtful_drop`` below its typical
   score (and not on another landmark); after that it stays ``LOST`` until
   the next seed.

Template update policy: the match template is
``w * R + (1 - w) * A`` (``w = reference_weight``), where ``R`` is the
normalised (zero-mean, unit-std) template cut at the latest seed and ``A``
an adaptive template, reset to ``R`` at every seed and updated after every
``TRACKED`` sample as ``A <- (1 - a) A + a P`` (``a = update_rate``, ``P`` the
normalised patch at the matched sub-pixel position). The reference keeps
the adaptive part from drifting; the adaptive part follows slow changes in
appearance (a limb turning). Doubtful and lost samples do not update it.
"""

from __future__ import annotations

import logging
import math
import operator
import statistics
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from calib.provenance import Status

from vision.frames import FrameSource
from vision.motion import Prediction, predict_position
from vision.subpixel import Match, correlation_map, extract_template, find_peaks, normalise_template

__all__ = ["TrackerSettings", "TrackResult", "track_camera"]

logger = logging.getLogger(__name__)

_MOTION_MODELS = ("position", "velocity", "acceleration")


@dataclass(frozen=True)
class TrackerSettings:
    """Parameters of :func:`track_camera` (module docstring for how they act).

    Attributes
    ----------
    template_half_px : int
        Template half size, px: the template is ``2 n + 1`` pixels square.
        Make it 2-2.5 times the size of the tracked detail (a marker's radius,
        a joint's half width) so that it holds some surroundings.
    refine_half_px : int
        Half size of the central part of the template that refines the
        position, px; ``< template_half_px``; 0 refines with the whole template.
    search_radius_px : int
        Half size of the square search window for a landmark at rest, px.
    search_speed_factor : float
        Extra search half size per px/frame of the landmark's speed, >= 0.
    initial_search_radius_px : int
        Search half size while no velocity is known (the first frame after a
        seed or a re-acquisition), px; ``>= search_radius_px``.
    max_jump_px : float
        Gate at rest: the largest plausible distance between the match and
        the prediction, px; a farther match is a loss. While no velocity is
        known only the search window limits the step.
    jump_speed_factor : float
        Gate growth per px/frame of speed, >= 0.
    min_score : float
        NCC score below which a match is doubtful (``PREDICTED``).
    lost_score : float
        NCC score below which the landmark is ``LOST``; ``< min_score``.
    doubtful_drop : float
        A score this far below the landmark's typical score is doubtful, in [0, 1].
    lost_drop : float
        A score this far below the typical score is an occlusion (``LOST``);
        ``> doubtful_drop``.
    ambiguity_margin : float
        A second peak within the gate scoring within this margin of the best
        makes the match doubtful, in [0, 1] (0 disables the test).
    min_separation_px : float
        Two landmarks tracked closer than this in one frame are one too
        many, px (0 disables the test).
    reference_weight : float
        Weight in [0, 1] of the seed template in the match template (1: never
        adapt).
    update_rate : float
        Rate in [0, 1] of the adaptive template's exponential update.
    motion_model : str
        Highest prediction model: ``"position"`` (search around the last
        sample), ``"velocity"`` or ``"acceleration"`` (:mod:`vision.motion`).
    max_predicted_frames : int
        Most doubtful (``PREDICTED``) frames in a row before the landmark is
        declared lost.
    reacquire_frames : int
        Frames after a loss during which the landmark is searched for again.
    reacquire_radius_px : int
        Largest search half size (also while re-acquiring), px;
        ``>= initial_search_radius_px``.
    reacquire_score : float
        NCC score needed to re-acquire a lost landmark; ``>= min_score``.
    min_contrast_ratio : float
        Image windows whose intensity standard deviation is below this
        fraction of the seed patch's score 0 (NCC is contrast-invariant and
        would otherwise match noise on a flat occluder), in [0, 1].
    seed_sigma_px : float
        ``sigma_px`` given to seeded (clicked) samples, px.

    Examples
    --------
    >>> TrackerSettings(search_radius_px=12).template_half_px
    20
    >>> TrackerSettings(min_score=0.3)
    Traceback (most recent call last):
    ...
    ValueError: lost_score: expected a value below min_score=0.3, got 0.35
    """

    template_half_px: int = 20
    refine_half_px: int = 12
    search_radius_px: int = 8
    search_speed_factor: float = 0.5
    initial_search_radius_px: int = 40
    max_jump_px: float = 6.0
    jump_speed_factor: float = 0.3
    min_score: float = 0.6
    lost_score: float = 0.35
    doubtful_drop: float = 0.1
    lost_drop: float = 0.25
    ambiguity_margin: float = 0.05
    min_separation_px: float = 4.0
    reference_weight: float = 0.5
    update_rate: float = 0.2
    motion_model: str = "acceleration"
    max_predicted_frames: int = 3
    reacquire_frames: int = 10
    reacquire_radius_px: int = 60
    reacquire_score: float = 0.75
    min_contrast_ratio: float = 0.2
    seed_sigma_px: float = 0.5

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
        integer("refine_half_px", 0)
        if self.refine_half_px >= self.template_half_px:
            raise ValueError(f"refine_half_px: expected a value below template_half_px={self.template_half_px}, "
                             f"got {self.refine_half_px}")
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


_OFF, _TRACKING, _LOST, _GAVE_UP = range(4)
_NAN2 = (math.nan, math.nan)
_TYPICAL_OF = 8  # the typical score is the median of this many recent confident scores
_REFINE_RADIUS_PX = 2


@dataclass
class _Proposal:
    """What a landmark's search found in a frame, before the exclusion test."""

    status: Status
    xy_px: tuple[float, float] = _NAN2
    score: float = math.nan
    sigma_px: float = math.nan
    why: str = ""
    surprise: float = 0.0  # exclusion ranking: the less surprising match keeps the place

    @property
    def sample(self):
        return self.status, self.xy_px, self.score, self.sigma_px


class _Landmark:
    """Tracking state of one landmark during one pass."""

    def __init__(self, index: int, settings: TrackerSettings):
        self.index = index
        self.s = settings
        self.mode = _OFF
        self.samples: list[tuple[int, tuple[float, float]]] = []  # last measured (t, xy)
        self.scores: list[float] = []  # recent confident scores
        self.reference = self.adaptive = None
        self.min_contrast = 0.0
        self.doubtful_for = self.lost_for = 0
        self.speed_px = 0.0  # last known speed, px/frame

    # -- state ---------------------------------------------------------------------------------
    def seed(self, frame: np.ndarray, t: int, xy: tuple[float, float]) -> None:
        patch = extract_template(frame, xy, half_px=self.s.template_half_px)
        self.reference = normalise_template(patch)
        self.min_contrast = self.s.min_contrast_ratio * float(patch.std())
        if not self.reference.any():
            logger.warning("landmark %d: the seed at frame %d, (%.1f, %.1f) px, is on a flat patch; "
                           "it cannot be tracked", self.index, t, *xy)
        self.adaptive = self.reference.copy()
        if self.samples and self.mode == _TRACKING:
            pred = self.predict(t)
            if math.dist(pred.xy_px, xy) > self.gate(pred):
                self.samples = []  # the track before this seed disagrees with it: no velocity across
        else:
            self.samples = []
        self._push(t, xy)
        self.scores = []
        self.mode = _TRACKING
        self.doubtful_for = self.lost_for = 0

    def _push(self, t: int, xy) -> None:
        self.samples = [*self.samples[-2:], (t, (float(xy[0]), float(xy[1])))]

    @property
    def typical(self) -> float:
        """Median of the recent confident scores; NaN before two of them."""
        return statistics.median(self.scores) if len(self.scores) >= 2 else math.nan

    def predict(self, t: int) -> Prediction:
        model = self.s.motion_model
        if model == "position":
            ta, xy = self.samples[-1]
            return Prediction(xy, _NAN2, 0, abs(t - ta))
        return predict_position(self.samples, t, use_acceleration=model == "acceleration")

    def search_radius(self, pred: Prediction) -> int:
        s = self.s
        if not pred.has_velocity:
            r = s.initial_search_radius_px
        else:
            r = s.search_radius_px + s.search_speed_factor * pred.speed_px
        return int(min(math.ceil(r), s.reacquire_radius_px))

    def gate(self, pred: Prediction) -> float:
        if not pred.has_velocity:
            return math.inf
        return self.s.max_jump_px + self.s.jump_speed_factor * pred.speed_px

    def template(self) -> np.ndarray:
        w = np.float32(self.s.reference_weight)
        return w * self.reference + (np.float32(1.0) - w) * self.adaptive

    # -- one frame -----------------------------------------------------------------------------
    def _surprise(self, m: Match, pred: Prediction, radius: int, reacquired: bool) -> float:
        """How unexpected a match is: jump / window + score drop / lost_drop (+1 for a re-acquisition)."""
        drop = self.typical - m.score if len(self.scores) >= 2 else 0.0
        return math.dist(m.xy_px, pred.xy_px) / radius + max(drop, 0.0) / self.s.lost_drop + float(reacquired)

    def _search(self, frame, pred: Prediction, radius: int, gate: float):
        """(best match, ambiguous?) of the template around the prediction."""
        tpl = self.template()
        smap = correlation_map(frame, tpl, centre_xy_px=pred.xy_px, search_radius_px=radius,
                               min_contrast=self.min_contrast)
        if smap.failure:
            return smap.match(), False
        neighbourhood = max(self.s.template_half_px / 2.0, 2.0)
        peaks = find_peaks(smap.scores, min_separation_px=neighbourhood, max_peaks=6)
        m = smap.match(peaks[0][:2])
        ambiguous = False
        if self.s.ambiguity_margin > 0:
            for i, j, sc in peaks[1:]:
                if sc >= m.score - self.s.ambiguity_margin and math.dist(smap.xy_px(i, j), pred.xy_px) <= gate:
                    ambiguous = True
                    break
        if m.found and self.s.refine_half_px > 0:
            c, n = self.s.template_half_px, self.s.refine_half_px
            core = tpl[c - n : c + n + 1, c - n : c + n + 1]
            fine = correlation_map(frame, core, centre_xy_px=m.xy_px, search_radius_px=_REFINE_RADIUS_PX,
                                   min_contrast=self.min_contrast).match()
            if fine.found and math.dist(fine.xy_px, m.xy_px) <= _REFINE_RADIUS_PX - 0.5:
                m = Match(fine.xy_px, m.score, fine.sigma_px)
        return m, ambiguous

    def propose(self, frame: np.ndarray, t: int) -> _Proposal:
        """Search frame ``t``; no state changes (see :meth:`commit`)."""
        s = self.s
        if self.mode == _GAVE_UP or self.mode == _LOST and self.lost_for >= s.reacquire_frames:
            return _Proposal(Status.LOST, why="gave up")
        pred = self.predict(t)
        h, w = frame.shape
        inside = -0.5 <= pred.xy_px[0] <= w - 0.5 and -0.5 <= pred.xy_px[1] <= h - 0.5
        typical = self.typical
        if self.mode == _LOST:
            if not inside:
                return _Proposal(Status.LOST, why="predicted outside the image")
            speed = pred.speed_px if pred.has_velocity else self.speed_px
            grow = s.max_jump_px + s.jump_speed_factor * speed  # per frame since the last sample
            radius = int(min(math.ceil(s.search_radius_px + s.search_speed_factor * speed + pred.steps * grow),
                             s.reacquire_radius_px))
            m, ambiguous = self._search(frame, pred, radius, math.inf)
            if (m.found and not ambiguous and m.score >= s.reacquire_score
                    and not m.score < typical - s.doubtful_drop):
                return _Proposal(Status.TRACKED, m.xy_px, m.score, m.sigma_px, "re-acquired",
                                 self._surprise(m, pred, radius, True))
            return _Proposal(Status.LOST, score=m.score, why="not re-acquired")
        if not inside:
            return _Proposal(Status.LOST, why="predicted outside the image")
        gate, radius = self.gate(pred), self.search_radius(pred)
        m, ambiguous = self._search(frame, pred, radius, gate)
        if not m.found:
            return _Proposal(Status.LOST, score=m.score, why=m.failure)
        if m.score < s.lost_score:
            return _Proposal(Status.LOST, score=m.score, why=f"score {m.score:.2f} < lost_score")
        if m.score < typical - s.lost_drop:
            return _Proposal(Status.LOST, score=m.score, why=f"score {m.score:.2f} fell from {typical:.2f}")
        jump = math.dist(m.xy_px, pred.xy_px)
        if jump > gate:
            return _Proposal(Status.LOST, score=m.score, why=f"jump of {jump:.1f} px > gate {gate:.1f} px")
        if m.score >= s.min_score and not m.score < typical - s.doubtful_drop and not ambiguous:
            return _Proposal(Status.TRACKED, m.xy_px, m.score, m.sigma_px,
                             surprise=self._surprise(m, pred, radius, False))
        why = "ambiguous" if ambiguous else f"score {m.score:.2f} doubtful"
        if self.doubtful_for >= s.max_predicted_frames:
            return _Proposal(Status.LOST, score=m.score, why=f"{self.doubtful_for + 1} doubtful frames in a row")
        return _Proposal(Status.PREDICTED, pred.xy_px, m.score, math.hypot(m.sigma_px, jump), why)

    def commit(self, frame: np.ndarray, t: int, p: _Proposal):
        """Apply a (possibly demoted) proposal; returns the sample (status, xy_px, score, sigma_px)."""
        if p.status == Status.TRACKED:
            if len(self.samples) >= 1:
                pred = self.predict(t)
                if pred.has_velocity:
                    self.speed_px = pred.speed_px
            if self.mode == _LOST:
                logger.debug("landmark %d re-acquired at frame %d (score %.2f)", self.index, t, p.score)
            self.mode = _TRACKING
            self._push(t, p.xy_px)
            self.scores = [*self.scores[-(_TYPICAL_OF - 1):], p.score]
            self.doubtful_for = self.lost_for = 0
            a = np.float32(self.s.update_rate)
            if a > 0:
                patch = normalise_template(extract_template(frame, p.xy_px, half_px=self.s.template_half_px))
                self.adaptive = (np.float32(1.0) - a) * self.adaptive + a * patch
        elif p.status == Status.PREDICTED:
            self.doubtful_for += 1
        elif self.mode == _TRACKING:
            logger.debug("landmark %d lost at frame %d: %s", self.index, t, p.why)
            self.mode, self.lost_for = _LOST, 0
        elif self.mode == _LOST:
            self.lost_for += 1
            if self.lost_for > self.s.reacquire_frames:
                self.mode = _GAVE_UP
        return p.sample


def _exclude(proposals: dict[int, _Proposal], seeded: dict[int, tuple[float, float]], min_sep: float) -> None:
    """Demote to LOST the more surprising of every two TRACKED proposals closer than ``min_sep`` (seeds win)."""
    if min_sep <= 0:
        return
    tracked = sorted((k for k, p in proposals.items() if p.status == Status.TRACKED),
                     key=lambda k: (proposals[k].surprise, -proposals[k].score))
    kept = list(seeded.items())
    for k in tracked:
        p = proposals[k]
        other = next((j for j, xy in kept if math.dist(p.xy_px, xy) < min_sep), None)
        if other is not None:
            proposals[k] = _Proposal(Status.LOST, score=p.score, why=f"on landmark {other}")
        else:
            kept.append((k, p.xy_px))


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
        tracks = {k: _Landmark(k, s) for k in sorted(clicks)}
        tic, count = time.perf_counter(), 0
        for t, frame in _iterate(frames, start, step, shape):
            seeded = {k: clicks[k][t] for k in tracks
                      if (step > 0 and t in clicks[k]) or (step < 0 and t == first_seed[k])}
            for k, xy0 in seeded.items():
                tracks[k].seed(frame, t, xy0)
                store(t, k, Status.SEEDED, xy0, 1.0, s.seed_sigma_px)
            proposals = {k: lm.propose(frame, t) for k, lm in tracks.items()
                         if k not in seeded and lm.mode != _OFF}
            _exclude(proposals, seeded, s.min_separation_px)
            for k, p in proposals.items():
                store(t, k, *tracks[k].commit(frame, t, p))
            count += 1
            done += 1
            if progress is not None:
                progress(done, total)
        elapsed = time.perf_counter() - tic
        logger.info("track_camera: %s pass over %d frames, %d landmarks, %.1f frames/s",
                    name, count, len(tracks), count / elapsed if elapsed > 0 else math.inf)
    return result
