"""Per-landmark tracking state and the per-frame decisions of :mod:`vision.track`.

Internal to :func:`vision.track.track_camera` (its module docstring describes
the algorithm): :class:`LandmarkTrack` is one landmark's state machine
(templates, recent samples, typical score, mode) and proposes a sample per
frame (:class:`Proposal`); the decisions that involve several landmarks are
functions: :func:`exclude` (two landmarks cannot be at one place),
:func:`verify` (where did a candidate come from?) and :func:`contest` (could
another unaccounted-for landmark be there instead?).
"""

from __future__ import annotations

import logging
import math
import statistics
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from calib import Status

from .motion import Prediction, predict_position
from .subpixel import (
    Match,
    blob_scale,
    correlation_map,
    expected_match_score,
    extract_template,
    find_peaks,
    image_noise,
    normalise_template,
    round_marker,
    symmetric_centre,
)

if TYPE_CHECKING:  # pragma: no cover
    from vision.track_settings import TrackerSettings

logger = logging.getLogger("vision.track")

OFF, TRACKING, LOST, CONFIRMING, GAVE_UP = range(5)
NAN2 = (math.nan, math.nan)
CONFIDENT = (int(Status.SEEDED), int(Status.TRACKED))
#: The typical score is the median of this many recent confident scores.
TYPICAL_OF = 8
#: Frames since the last confident sample up to which the motion alone vouches for a candidate
#: that emerged from an occlusion; after longer gaps it must also be uncontested.
TRUSTED_GAP = 1
#: How far an unaccounted-for landmark may have gone: this many times its last known speed
#: per frame since its last confident sample, and at least :data:`MIN_REACH_SPEED_PX` px per frame.
REACH_SPEED_FACTOR = 2.0
MIN_REACH_SPEED_PX = 3.0
#: A round marker's template reaches at least this far beyond its edge (:func:`vision.subpixel.round_marker`),
#: px: the edge's blur (about 1 px) and a pixel of what surrounds it, so that the match sees the whole edge.
MARKER_MARGIN_PX = 2
#: The blob scale's template is cut down to a round marker's when it is more than this many times as
#: large: then more than half of its area (1.5 ** 2 = 2.25 times the marker's square) is what surrounds
#: the marker, the limb that slides and turns under it (a solid disk's blob scale is radius / sqrt 2, so
#: its template reached 2.4 radii). Closer sizes are left as they were (a ring's, a retro dot's bloom).
MARKER_SHRINK_RATIO = 1.5
#: A match may lie this many times the landmark's measured RMS prediction error (one frame ahead, times
#: the frames predicted) from the prediction, and the search window reaches that far: a 3-sigma bound
#: on the motion's own unpredictability (a bat's wing beats, a hand's flick), measured on the track.
INNOVATION_GATE = 3.0
#: A landmark's score bar follows the median of this many confident scores after its click (at least 3).
SURE_OF = 5
#: Half size of the window about a seed in which the image's noise is measured, px (at least).
NOISE_WINDOW_PX = 48


@dataclass(frozen=True)
class Region:
    """Where a landmark may be: within ``gate`` px of the segment from ``a`` to ``b``."""

    a: tuple[float, float]
    b: tuple[float, float]
    gate: float

    @staticmethod
    def around(xy, gate: float) -> Region:
        p = (float(xy[0]), float(xy[1]))
        return Region(p, p, float(gate))

    @property
    def centre(self) -> tuple[float, float]:
        return 0.5 * (self.a[0] + self.b[0]), 0.5 * (self.a[1] + self.b[1])

    def excess(self, xy) -> float:
        """Distance from ``xy`` to the region, px (<= 0 inside)."""
        (ax, ay), (bx, by) = self.a, self.b
        dx, dy = bx - ax, by - ay
        n2 = dx * dx + dy * dy
        u = 0.0 if n2 == 0 else min(max(((xy[0] - ax) * dx + (xy[1] - ay) * dy) / n2, 0.0), 1.0)
        return math.hypot(xy[0] - ax - u * dx, xy[1] - ay - u * dy) - self.gate

    def contains(self, xy) -> bool:
        return self.excess(xy) <= 0.0


@dataclass
class Proposal:
    """What a landmark's search found in a frame, before the checks involving several landmarks."""

    status: Status
    xy_px: tuple[float, float] = NAN2
    score: float = math.nan
    sigma_px: float = math.nan
    why: str = ""
    surprise: float = 0.0  # exclusion ranking: the less surprising match keeps the place
    candidate: bool = False  # not the continuation of a confident track: to be verified
    reacquiring: bool = False  # a lost landmark's candidate (tentative until confirmed)
    backfill: list = field(default_factory=list)  # verified earlier samples (t, xy, score, sigma), pass order
    rivals: list = field(default_factory=list)  # other candidates (Match) as good as this one

    @property
    def sample(self):
        return self.status, self.xy_px, self.score, self.sigma_px

    def withdraw(self, why: str) -> Proposal:
        return Proposal(Status.LOST, score=self.score, why=why)


class Appearance:
    """Reference and adaptive templates of one size (:mod:`vision.track`, template update policy)."""

    def __init__(self, frame, xy, half_px: int, settings: TrackerSettings):
        self.half, self.s = half_px, settings
        patch = extract_template(frame, xy, half_px=half_px)
        self.reference = normalise_template(patch)
        self.adaptive = self.reference.copy()
        self.min_contrast = settings.min_contrast_ratio * float(patch.std())
        self.flat = not self.reference.any()

    def template(self) -> np.ndarray:
        w = np.float32(self.s.reference_weight)
        return w * self.reference + (np.float32(1.0) - w) * self.adaptive

    def update(self, frame, xy) -> None:
        a = np.float32(self.s.update_rate)
        if a > 0:
            patch = normalise_template(extract_template(frame, xy, half_px=self.half))
            self.adaptive = (np.float32(1.0) - a) * self.adaptive + a * patch

    def score_at(self, frame, xy) -> float:
        """NCC of the template with the image patch centred on ``xy``."""
        patch = normalise_template(extract_template(frame, xy, half_px=self.half))
        return float(np.mean(patch * normalise_template(self.template())))


def marker_template_half(frame, xy, half: int, s: TrackerSettings, *, scale_px: float) -> int:
    """The matching template's half size at a seed, cut to the round marker there, px.

    ``half`` is the blob-scale size (``template_scale`` times ``scale_px``,
    :func:`vision.subpixel.blob_scale` at the click); where the feature at ``xy`` (its
    centre) is a round marker (:func:`vision.subpixel.round_marker`) and
    ``half`` is more than :data:`MARKER_SHRINK_RATIO` times what the marker
    needs (its round surround, at least its edge plus
    :data:`MARKER_MARGIN_PX`), that; else ``half`` unchanged.
    """
    radius, extent = round_marker(frame, xy, max_radius_px=max(2 * s.template_half_px, 3))
    if not radius >= scale_px:  # NaN: not round; a disk's own blob scale is radius / sqrt 2,
        return half  # so a larger one belongs to something bigger than this edge
    fit = max(math.floor(extent), math.ceil(radius) + MARKER_MARGIN_PX, 3)
    return fit if MARKER_SHRINK_RATIO * fit < half else half


class LandmarkTrack:
    """Tracking state of one landmark during one pass."""

    def __init__(self, index: int, settings: TrackerSettings):
        self.index, self.s = index, settings
        self.mode = OFF
        self.samples: list[tuple[int, tuple[float, float]]] = []  # last measured (t, xy), pass order
        self.confident: tuple[int, tuple[float, float]] | None = None  # last seeded or TRACKED sample
        self.scores: list[float] = []  # recent confident scores
        self.core = self.context = None
        self.half = settings.template_half_px
        self.expected = math.nan  # the score a true match can reach (set at each seed)
        self.innovations: list[float] = []  # recent one-frame prediction errors of confident samples, px
        self.sure: list[float] = []  # the first confident scores after the last seed
        self.min_score, self.reacquire_score = settings.min_score, settings.reacquire_score
        self.doubtful_for = self.lost_for = 0
        self.speed_px = 0.0  # last known speed, px/frame
        self.tentative = None  # (t, sample, samples before, backfill, frame): a re-acquisition to confirm

    # -- state ---------------------------------------------------------------------------------
    def seed(self, frame: np.ndarray, t: int, xy: tuple[float, float]) -> None:
        s = self.s
        half, ctx = s.template_half_px, s.context_half_px
        scale = math.nan
        if s.template_scale > 0:  # template sizes from the size of the feature under the click
            scale = blob_scale(frame, xy)
            half = int(min(max(round(s.template_scale * scale), 3), 2 * s.template_half_px))
            ctx = max(round(s.context_half_px * half / s.template_half_px), half + 1) if ctx else 0
        if s.snap_seeds_px > 0:
            snapped, _ = symmetric_centre(frame, xy, half_px=half, max_shift_px=s.snap_seeds_px,
                                          min_symmetry=s.snap_min_symmetry)
            if snapped != tuple(xy):
                logger.debug("landmark %d: the click at frame %d is %.2f px from the centre of the feature",
                             self.index, t, math.dist(snapped, xy))
            xy = snapped
        if s.template_scale > 0:  # a round marker: the template holds it and its round surround, not the limb
            cut = marker_template_half(frame, xy, half, s, scale_px=scale)
            if cut < half:
                half = cut
                ctx = max(round(s.context_half_px * half / s.template_half_px), half + 1) if ctx else 0
        self.half = half
        self._expect(frame, xy)
        self.core = Appearance(frame, xy, half, s)
        self.context = Appearance(frame, xy, ctx, s) if ctx else None
        if self.core.flat:
            logger.warning("landmark %d: the seed at frame %d, (%.1f, %.1f) px, is on a flat patch; "
                           "it cannot be tracked", self.index, t, *xy)
        keep = False
        if self.samples and self.mode == TRACKING:
            pred = self.predict(t)
            keep = math.dist(pred.xy_px, xy) <= self.gate(pred)  # else no velocity across the seed
        self.samples = self.samples if keep else []
        if not keep:
            self.innovations = []
        self._push(t, xy)
        self.confident = (t, (float(xy[0]), float(xy[1])))
        self.scores, self.tentative = [], None
        self.mode = TRACKING
        self.doubtful_for = self.lost_for = 0

    def _expect(self, frame: np.ndarray, xy) -> None:
        """This landmark's score thresholds: the settings', lowered to what a true match of it can reach.

        A faint or tiny target (a blob of a pixel or two) cannot score what a
        large marker does: its true matches score about
        :func:`vision.subpixel.expected_match_score` (the image's noise,
        measured about the seed, and the template's half-pixel phase). That
        is a lower bound: true matches score 0.03-0.13 more (measured), so a
        landmark whose bound is at least ``min_score + doubtful_drop / 2``
        can reach the settings' bar and keeps it (0.91-0.94 for the
        synthetic rings). Below (0.83-0.86 for a 2 px blob in noise), its
        ``min_score`` is ``doubtful_drop`` below what it reaches: the bound,
        or the median of its first :data:`SURE_OF` confident scores after
        the click where that is higher (about 0.89 for the blob); never
        above the settings' nor below ``lost_score``. Its
        ``reacquire_score`` keeps its margin above it (``scores_from_image``).
        """
        s = self.s
        if not s.scores_from_image:
            return
        x, y = int(round(xy[0])), int(round(xy[1]))
        r = max(NOISE_WINDOW_PX, 4 * self.half)
        window = frame[max(y - r, 0) : y + r + 1, max(x - r, 0) : x + r + 1]
        noise = image_noise(window) if min(window.shape) >= 3 else 0.0
        self.expected = expected_match_score(frame, xy, half_px=self.half, noise=noise)
        self.sure = []
        self._thresholds()

    def _thresholds(self) -> None:
        """``min_score`` and ``reacquire_score`` from what this landmark's true matches score (see :meth:`_expect`)."""
        s = self.s
        if not self.expected < s.min_score + 0.5 * s.doubtful_drop:  # it can reach the settings' bar
            self.min_score, self.reacquire_score = s.min_score, s.reacquire_score
            return
        reach = self.expected
        if len(self.sure) >= 3:  # the frames right after a click, where it is surest: what it really scores
            reach = max(reach, statistics.median(self.sure))
        self.min_score = max(min(s.min_score, reach - s.doubtful_drop), s.lost_score)
        self.reacquire_score = self.min_score + (s.reacquire_score - s.min_score)

    def _push(self, t: int, xy) -> None:
        self.samples = [*self.samples[-2:], (t, (float(xy[0]), float(xy[1])))]

    @property
    def typical(self) -> float:
        """Median of the recent confident scores; NaN before two of them."""
        return statistics.median(self.scores) if len(self.scores) >= 2 else math.nan

    def predict(self, t: int) -> Prediction:
        if self.s.motion_model == "position":
            ta, xy = self.samples[-1]
            return Prediction(xy, NAN2, 0, abs(t - ta))
        gap = self.s.max_predicted_frames + 2  # a velocity spans doubtful frames,
        if self.mode == CONFIRMING:  # and the loss before a re-acquisition
            gap += self.s.reacquire_frames
        return predict_position(self.samples, t, use_acceleration=self.s.motion_model == "acceleration",
                                max_velocity_gap=gap)

    @property
    def motion_spread(self) -> float:
        """RMS of the landmark's recent one-frame prediction errors, px; NaN before three of them."""
        e = self.innovations
        return math.sqrt(sum(v * v for v in e) / len(e)) if len(e) >= 3 else math.nan

    def _motion_gate(self, steps: int) -> float:
        """How far the motion's own measured unpredictability lets a match be from the prediction, px (0 if unknown)."""
        spread = self.motion_spread
        return INNOVATION_GATE * spread * max(steps, 1) if math.isfinite(spread) else 0.0

    def gate(self, pred: Prediction) -> float:
        if not pred.has_velocity:
            return math.inf
        return max(self.s.max_jump_px + self.s.jump_speed_factor * pred.speed_px, self._motion_gate(pred.steps))

    def search_radius(self, pred: Prediction) -> int:
        s = self.s
        if not pred.has_velocity:
            return min(s.initial_search_radius_px, s.reacquire_radius_px)
        radius = max(s.search_radius_px + s.search_speed_factor * pred.speed_px, self._motion_gate(pred.steps) + 2)
        return min(math.ceil(radius), s.reacquire_radius_px)

    def lost_region(self, t: int) -> Region:
        """Where a lost landmark may be in frame ``t``.

        Around the segment from its last sample to its extrapolation (it may
        have stopped or kept going), with a gate growing with the frames lost,
        up to ``reacquire_radius_px``.
        """
        s = self.s
        t_last, last = self.samples[-1]
        if t == t_last:
            return Region.around(last, s.max_jump_px)
        pred = self.predict(t)
        speed = pred.speed_px if pred.has_velocity else self.speed_px
        gate = min(max(s.max_jump_px + s.jump_speed_factor * speed * pred.steps, self._motion_gate(pred.steps)),
                   float(s.reacquire_radius_px))
        return Region(last, pred.xy_px, gate)

    # -- one frame -----------------------------------------------------------------------------
    def _search(self, frame, region: Region, radius: int, explained=(), rivals: list | None = None):
        """(match, ambiguous?, excess px) of the best candidate in ``region``.

        The candidates are the matching template's peaks in the region, away
        from the ``explained`` points (other landmarks' confident positions),
        scoring within ``candidate_margin`` of the best of them; with several,
        the highest matching plus context score wins, and the match is
        ambiguous when another is within ``ambiguity_margin`` of it (those
        others are appended to ``rivals``).
        """
        s = self.s
        smap = correlation_map(frame, self.core.template(), centre_xy_px=region.centre, search_radius_px=radius,
                               min_contrast=self.core.min_contrast)
        if smap.failure:
            return smap.match(), False, math.inf
        sep = max(s.min_separation_px, 1.0)
        peaks = [(smap.xy_px(i, j), sc, (i, j))
                 for i, j, sc in find_peaks(smap.scores, min_separation_px=max(self.half, 2))]
        peaks = [p for p in peaks if all(math.dist(p[0], e) >= sep for e in explained)]
        if not peaks:
            return Match(NAN2, math.nan, math.nan, "no peak"), False, math.inf
        near = [p for p in peaks if region.contains(p[0])]
        if not near:
            return smap.match(peaks[0][2]), False, region.excess(peaks[0][0])
        cands = [p for p in near if p[1] >= near[0][1] - s.candidate_margin]
        best, ambiguous = cands[0], False
        if len(cands) > 1:
            ctx = self.context
            keyed = sorted(((p[1] + (ctx.score_at(frame, p[0]) if ctx is not None else 0.0), n)
                            for n, p in enumerate(cands)), reverse=True)
            best = cands[keyed[0][1]]
            ambiguous = s.ambiguity_margin > 0 and keyed[1][0] >= keyed[0][0] - s.ambiguity_margin
            if ambiguous and rivals is not None:
                rivals += [smap.match(cands[n][2]) for key, n in keyed[1:] if key >= keyed[0][0] - s.ambiguity_margin]
        return smap.match(best[2]), ambiguous, region.excess(best[0])

    def _surprise(self, m: Match, centre, radius: float, reacquiring: bool) -> float:
        """How unexpected a match is: jump / window + score drop / lost_drop (+1 while re-acquiring)."""
        drop = self.typical - m.score if len(self.scores) >= 2 else 0.0
        return math.dist(m.xy_px, centre) / max(radius, 1.0) + max(drop, 0.0) / self.s.lost_drop + float(reacquiring)

    def propose(self, frame: np.ndarray, t: int, *, explained=()) -> Proposal:
        """Search frame ``t``; no state changes (see :meth:`commit`)."""
        s = self.s
        if self.mode == GAVE_UP:
            return Proposal(Status.LOST, why="gave up")
        if self.mode == LOST:
            region = self.lost_region(t)
            radius = min(math.ceil(0.5 * math.dist(region.a, region.b) + region.gate + s.search_radius_px),
                         2 * s.reacquire_radius_px)
            rivals = []
            m, ambiguous, excess = self._search(frame, region, radius, explained, rivals)
            typical = self.typical

            def good(c: Match) -> bool:
                return c.found and c.score >= self.reacquire_score and not c.score < typical - s.doubtful_drop

            if excess <= 0 and good(m):
                # several candidates alike: maybe only one survives verify() (see vision.track)
                rivals = [c for c in rivals if good(c)]
                if not ambiguous or rivals:
                    return Proposal(Status.TRACKED, m.xy_px, m.score, m.sigma_px, "candidate",
                                    self._surprise(m, self.samples[-1][1], s.reacquire_radius_px, True),
                                    candidate=True, reacquiring=True, rivals=rivals)
            why = ("no peak" if not m.found else "no peak in the region" if excess > 0 else "ambiguous" if ambiguous
                   else f"score {m.score:.2f}")
            return Proposal(Status.LOST, score=m.score, why=why)
        pred = self.predict(t)
        h, w = frame.shape
        if not (-0.5 <= pred.xy_px[0] <= w - 0.5 and -0.5 <= pred.xy_px[1] <= h - 0.5):
            return Proposal(Status.LOST, why="predicted outside the image")
        gate, radius = self.gate(pred), self.search_radius(pred)
        m, ambiguous, _ = self._search(frame, Region.around(pred.xy_px, gate), radius, explained)
        jump = math.dist(m.xy_px, pred.xy_px) if m.found else math.inf
        return self._classify(m, ambiguous, jump, pred, gate, radius)

    def _classify(self, m: Match, ambiguous: bool, jump: float, pred: Prediction, gate: float, radius: int) -> Proposal:
        """The status of a tracking match (:mod:`vision.track`, step 3)."""
        s, typical = self.s, self.typical
        confirming = self.mode == CONFIRMING
        if not m.found:
            return Proposal(Status.LOST, score=m.score, why=m.failure)
        if jump > gate:
            return Proposal(Status.LOST, score=m.score, why=f"no peak within the gate ({gate:.1f} px)")
        if m.score < s.lost_score:
            return Proposal(Status.LOST, score=m.score, why=f"score {m.score:.2f} < lost_score")
        if m.score < typical - s.lost_drop:
            return Proposal(Status.LOST, score=m.score, why=f"score {m.score:.2f} fell from {typical:.2f}")
        if m.score >= self.min_score and not m.score < typical - s.doubtful_drop and not ambiguous:
            # after doubtful frames the prediction may have drifted: verify the match like a re-acquisition
            candidate = self.doubtful_for > 0 and not confirming
            return Proposal(Status.TRACKED, m.xy_px, m.score, m.sigma_px,
                            surprise=self._surprise(m, pred.xy_px, radius, confirming or candidate),
                            candidate=candidate)
        why = "ambiguous" if ambiguous else f"score {m.score:.2f} doubtful"
        if confirming or self.doubtful_for >= s.max_predicted_frames:
            return Proposal(Status.LOST, score=m.score, why=f"{why} ({self.doubtful_for + 1} in a row)")
        return Proposal(Status.PREDICTED, pred.xy_px, m.score, math.hypot(m.sigma_px, jump), why)

    def _accept(self, frame: np.ndarray, t: int, xy, score: float, *, update: bool = True) -> None:
        if len(self.samples) >= 2:
            pred = self.predict(t)
            if pred.has_velocity:
                self.speed_px = pred.speed_px
                if pred.steps == 1:
                    self.innovations = [*self.innovations[-(TYPICAL_OF - 1):], math.dist(pred.xy_px, xy)]
        self._push(t, xy)
        self.confident = (t, (float(xy[0]), float(xy[1])))
        self.scores = [*self.scores[-(TYPICAL_OF - 1):], score]
        if len(self.sure) < SURE_OF and self.s.scores_from_image:
            self.sure.append(score)
            self._thresholds()
        if update:
            self.core.update(frame, xy)
            if self.context is not None:
                self.context.update(frame, xy)

    def commit(self, frame: np.ndarray, t: int, p: Proposal) -> list[tuple[int, tuple]]:
        """Apply a (possibly withdrawn) proposal: the samples ``(frame, (status, xy, score, sigma))`` to store.

        A re-acquisition is tentative (stored ``LOST``) until the next frame
        confirms it with a confident match; then it, the samples that
        :func:`verify` found on the way back and the confirming match are
        ``TRACKED``.
        """
        out = [(t, p.sample)]
        if self.mode == GAVE_UP:
            return out
        if self.mode == LOST:
            self.lost_for += 1
            if p.status == Status.TRACKED:
                self.tentative = (t, p.sample, list(self.samples), p.backfill, frame)
                for tb, xyb, _, _ in p.backfill:
                    self._push(tb, xyb)
                self._push(t, p.xy_px)
                self.mode = CONFIRMING
                return [(t, (Status.LOST, NAN2, p.score, math.nan))]
            if self.lost_for >= self.s.reacquire_frames:
                self.mode = GAVE_UP
            return out
        if self.mode == CONFIRMING:
            t0, sample0, before, backfill, frame0 = self.tentative
            self.tentative, self.samples = None, before
            if p.status != Status.TRACKED:
                self.lost_for += 1
                self.mode = GAVE_UP if self.lost_for >= self.s.reacquire_frames else LOST
                return [(t, (Status.LOST, NAN2, p.score, math.nan))]
            logger.debug("landmark %d re-acquired at frame %d (score %.2f, %d earlier samples)",
                         self.index, t0, sample0[2], len(backfill))
            for tb, xyb, scb, _ in backfill:
                self._accept(frame0, tb, xyb, scb, update=False)
            self._accept(frame0, t0, sample0[1], sample0[2])
            self._accept(frame, t, p.xy_px, p.score)
            self.mode, self.doubtful_for, self.lost_for = TRACKING, 0, 0
            filled = [(tb, (Status.TRACKED, xyb, scb, sgb)) for tb, xyb, scb, sgb in backfill]
            return [*filled, (t0, sample0), *out]
        if p.status == Status.TRACKED:
            for tb, xyb, scb, _ in p.backfill:
                self._accept(frame, tb, xyb, scb, update=False)
            self._accept(frame, t, p.xy_px, p.score)
            self.doubtful_for = 0
            return [*[(tb, (Status.TRACKED, xyb, scb, sgb)) for tb, xyb, scb, sgb in p.backfill], *out]
        if p.status == Status.PREDICTED:
            self.doubtful_for += 1
        else:
            logger.debug("landmark %d lost at frame %d: %s", self.index, t, p.why)
            self.mode, self.lost_for, self.doubtful_for = LOST, 0, 0
        return out

    def reach(self, t: int) -> Region | None:
        """How far an unaccounted-for landmark may be from its last confident sample (for :func:`contest`)."""
        if self.confident is None or self.mode == OFF or (self.mode == TRACKING and self.doubtful_for == 0):
            return None
        tc, xc = self.confident
        speed = max(REACH_SPEED_FACTOR * self.speed_px, MIN_REACH_SPEED_PX)
        return Region.around(xc, self.s.max_jump_px + speed * abs(t - tc))


def exclude(proposals: dict[int, Proposal], taken: dict[int, tuple[float, float]], min_sep: float) -> None:
    """Withdraw the more surprising of every two TRACKED proposals closer than ``min_sep``.

    ``taken`` places (seeds, samples already decided) always win.
    """
    if min_sep <= 0:
        return
    kept = list(taken.items())
    for k in sorted((k for k, p in proposals.items() if p.status == Status.TRACKED),
                    key=lambda k: (proposals[k].surprise, -proposals[k].score)):
        p = proposals[k]
        other = next((j for j, xy in kept if math.dist(p.xy_px, xy) < min_sep), None)
        if other is None:
            kept.append((k, p.xy_px))
        else:
            logger.debug("landmark %d: its match at (%.1f, %.1f) px is landmark %d's", k, *p.xy_px, other)
            proposals[k] = p.withdraw(f"on landmark {other}")


def verify(lm: LandmarkTrack, p: Proposal, frame, t: int, history, xy: np.ndarray, status: np.ndarray):
    """Follow a candidate back in time: ``("continuous" | "emerged", backfill)``, or ``(why it is not lm, [])``.

    The candidate is tracked back through the frames since ``lm``'s last
    confident sample (``history``: ``(frame index, image)`` pairs of this
    pass, the latest last) with its own appearance, one clear peak at a time
    where its motion expects it. If it stays in view back to that sample it
    must end where the landmark was ("continuous"); else it emerged from an
    occlusion (or the history ran out) on the way and must have emerged inside
    the landmark's region then ("emerged"). It must never sit on another
    landmark's confident sample. ``backfill`` lists the positions found on the
    way, ``(t, xy, score, sigma)`` in pass order, the confident sample excluded.
    """
    s = lm.s
    t_last, xy_last = lm.confident
    d = 1 if t > t_last else -1
    back = [(ti, f) for ti, f in reversed(history) if 0 <= (ti - t_last) * d < (t - t_last) * d]
    template = normalise_template(extract_template(frame, p.xy_px, half_px=lm.half))
    sep = max(s.min_separation_px, 1.0)
    pos, prev, t_pos, found = p.xy_px, None, t, []
    for ti, f in back:
        vx, vy = (pos[0] - prev[0], pos[1] - prev[1]) if prev is not None else (0.0, 0.0)
        speed = math.hypot(vx, vy) if prev is not None else 2.0 * lm.speed_px
        gate = s.max_jump_px + s.jump_speed_factor * speed
        guess = (pos[0] + vx, pos[1] + vy)
        h, w = f.shape
        m = None
        if -0.5 <= guess[0] <= w - 0.5 and -0.5 <= guess[1] <= h - 0.5:
            smap = correlation_map(f, template, centre_xy_px=guess, min_contrast=lm.core.min_contrast,
                                   search_radius_px=math.ceil(gate) + 2 * lm.half)
            if not smap.failure:
                peaks = find_peaks(smap.scores, min_separation_px=max(lm.half, 2))
                near = [pk for pk in peaks if math.dist(smap.xy_px(pk[0], pk[1]), guess) <= gate]
                rivals = [pk for pk in peaks if near and pk[2] >= near[0][2] - s.candidate_margin]
                if near and len(rivals) == 1:
                    m = smap.match(near[0][:2])
        if m is None or not m.found or m.score < lm.min_score:
            break  # it emerged from an occlusion at t_pos (or cannot be followed further)
        for j in np.flatnonzero(np.isin(status[ti], CONFIDENT)):
            if int(j) != lm.index and math.dist(m.xy_px, xy[ti, j]) < sep:
                return f"it was landmark {int(j)} at frame {ti}", []
        prev, pos, t_pos = pos, m.xy_px, ti
        if ti == t_last:
            jump = math.dist(pos, xy_last)
            if jump > s.max_jump_px + s.jump_speed_factor * lm.speed_px:
                return f"it was in view {jump:.1f} px from the landmark at frame {ti}", []
            return "continuous", found[::-1]
        found.append((ti, m.xy_px, m.score, m.sigma_px))
    if not lm.lost_region(t_pos).contains(pos):
        return f"it emerged outside the landmark's region at frame {t_pos}", []
    if len(lm.samples) < 2 and abs(t - t_last) > TRUSTED_GAP:
        return "it emerged, and the landmark's motion is not known yet", []
    return "emerged", found[::-1]


def contest(proposals: dict[int, Proposal], tracks: dict[int, LandmarkTrack], t: int) -> None:
    """Withdraw the candidates that emerged long after their last confident sample where another
    unaccounted-for landmark (lost, or doubtful) may have gone as well (:meth:`LandmarkTrack.reach`)."""
    reach = {j: r for j, lm in tracks.items() if (r := lm.reach(t)) is not None}
    for k, p in proposals.items():
        if not (p.status == Status.TRACKED and p.why == "emerged" and abs(t - tracks[k].confident[0]) > TRUSTED_GAP):
            continue
        rival = next((j for j, r in reach.items() if j != k and r.contains(p.xy_px)), None)
        if rival is not None:
            logger.debug("landmark %d: candidate at (%.1f, %.1f) px could be landmark %d as well", k, *p.xy_px, rival)
            proposals[k] = p.withdraw(f"could be landmark {rival}")


def decide(stage, tracks, frame, t: int, history, taken, xy: np.ndarray, status: np.ndarray, store,
           min_sep: float) -> None:
    """Propose, check and commit the samples of frame ``t`` for the landmarks ``stage`` of ``tracks``.

    The checks are :func:`exclude` (against ``taken``, the places already
    decided), :func:`verify` and :func:`contest`; ``store(t, k, *sample)``
    records a sample.
    """
    if not stage:
        return
    explained = tuple(taken.values())
    proposals = {k: tracks[k].propose(frame, t, explained=() if tracks[k].mode == TRACKING else explained)
                 for k in stage}
    exclude(proposals, taken, min_sep)
    for k, p in proposals.items():
        if p.candidate and p.status == Status.TRACKED:
            # the candidate and the ones it cannot be told from: only one may survive
            alike = [p, *(Proposal(Status.TRACKED, m.xy_px, m.score, m.sigma_px, surprise=p.surprise, candidate=True,
                                   reacquiring=True) for m in p.rivals)]
            kept = []
            for c in alike:
                verdict, backfill = verify(tracks[k], c, frame, t, history, xy, status)
                if verdict in ("continuous", "emerged"):
                    c.why, c.backfill, c.rivals = verdict, backfill, []
                    kept.append(c)
                else:
                    logger.debug("landmark %d: candidate at (%.1f, %.1f) px, frame %d, refuted: %s", k, *c.xy_px, t,
                                 verdict)
            if len(kept) == 1:
                proposals[k] = kept[0]
            else:
                proposals[k] = p.withdraw("candidate refuted" if not kept else f"{len(kept)} candidates alike")
    contest(proposals, tracks, t)
    for k, p in proposals.items():
        for tk, sample in tracks[k].commit(frame, t, p):
            store(tk, k, *sample)
