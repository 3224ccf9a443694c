"""Parameters of the template tracker (:mod:`vision.track` describes how each acts)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["TrackerSettings"]

_MOTION_MODELS = ("position", "velocity", "acceleration")


@dataclass(frozen=True)
class TrackerSettings:
    """Parameters of :func:`vision.track_camera` (:mod:`vision.track` says how they act).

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
        it. When the feature is a round marker
        (:func:`vision.subpixel.round_marker`) and that template would be
        more than 1.5 times what the marker needs (its round surround, at
        least its edge plus 2 px), it is cut to that: a solid disk's blob
        scale is its radius over sqrt 2, so its template reached 2.4 radii,
        mostly the limb and the ground that turn and slide under it. 0 uses
        ``template_half_px`` and ``context_half_px`` as they are.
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
        known only the search window limits the step. Once a landmark has
        three one-frame prediction errors the gate (and the search window
        with it) is at least 3 times their RMS per frame predicted: a
        motion less predictable than the model (a bat's wing beats) widens
        its own gate.
    jump_speed_factor : float
        Gate growth per px/frame of speed, >= 0.
    min_score : float
        NCC score below which a match is doubtful (``PREDICTED``), in [-1, 1].
        A landmark whose true matches cannot score that much (a faint or
        tiny target: :func:`vision.subpixel.expected_match_score`, from the
        image's noise about the seed and the template's half-pixel phase, a
        lower bound, is below ``min_score + doubtful_drop / 2``) has its
        own: ``doubtful_drop`` below what it reaches (that bound, or the
        median of its first confident scores; never below ``lost_score``);
        its ``reacquire_score`` keeps the same margin above (unless
        ``scores_from_image`` is false; :mod:`vision.track_state`).
    scores_from_image : bool
        Lower ``min_score`` and ``reacquire_score`` per landmark to what its
        true matches can reach (above); false: every landmark uses them as set.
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
    estimated_sigma_px : float
        ``sigma_px`` of a person's estimate of a landmark they cannot see
        (``seeds.csv`` status ``estimated``; :mod:`vision.estimated`), px. The
        default, 3 px, is a few times a click on a visible point (about 1 cm on
        an athlete 2 m tall filling 400 px); a lab that measured its
        operators' estimates sets its own.
    snap_seeds_px : float
        Largest correction of a click to the centre of a point-symmetric
        feature under it (a marker; :func:`vision.subpixel.symmetric_centre`),
        px; 0 tracks from the clicks as they are. The seed sample keeps the
        click; the templates and the track start from the centre.
    snap_min_symmetry : float
        Smallest symmetry score (NCC of the patch with its half turn) that
        allows the correction, in [-1, 1].
    fb_tolerance_px : float
        Between two key frames a landmark is tracked from both ends; where
        both passes are confident and farther apart than
        ``max(fb_tolerance_px, 3 * hypot(sigma_f, sigma_b))`` the sample is
        flagged (``PREDICTED``: one of them drifted), px.
    refine_symmetric : bool
        Refine every confident sample to the centre of the point-symmetric
        feature under it (a marker) when its symmetry score is at least
        ``snap_min_symmetry`` and the shift at most ``snap_seeds_px``: the
        template match is biased by wherever the template was cut; the
        centre of symmetry is not. Natural landmarks (not symmetric) keep
        the template match.
    flag_asymmetric : bool
        With ``refine_symmetric``: a landmark that is a marker (at least half
        of its samples are point-symmetric, or every landmark of a marker
        session: ``marker_session_share``) is flagged ``PREDICTED`` in the
        frames where it is not, or where its symmetry score is below
        ``flag_min_symmetry``: partly hidden, its template match is pulled
        towards the visible part.
    flag_min_symmetry, flag_symmetry_drop : float
        A tracked marker sample is flagged (``flag_asymmetric``) when its
        symmetry score is below ``max(flag_min_symmetry, median -
        flag_symmetry_drop)``, the median over the landmark's symmetric
        samples in that camera: how symmetric a marker looks depends on its
        size, blur and background, so a partly hidden one is told by its
        drop below its own typical score. ``flag_min_symmetry`` in [-1, 1]
        and at least ``snap_min_symmetry``; the drop in [0, 2]. It only
        flags; it does not change what is tracked. Measured with the
        template tracker on two renderings of the default synthetic trial
        (noise 3, blur 0.8 px): fully visible markers score 0.93 or more in
        95 % of frames (median about 0.96); the vouched-for samples more
        than 0.5 px off (partly hidden markers) scored 0.66 to 0.93, so
        some of them pass any threshold that spares visible markers (the
        benchmark's 99th percentile stays about 0.66 px; small sharp disks
        on texture dip 0.07 below their median with the sub-pixel phase,
        hence the drop of 0.08).
    marker_session_share : float
        When at least this share (in (0, 1]; above 1: never) of a camera's
        tracked landmarks are markers (at least half of their samples
        symmetric), every landmark there is taken for a marker, so one that
        is never symmetric in that camera (a marker partly hidden from its
        click on) is flagged too (``flag_asymmetric``) instead of being
        trusted as a natural landmark.
    fit_partial : bool
        With ``refine_symmetric``: a marker sample that is not symmetric, or
        whose symmetry score is more than ``fit_symmetry_drop`` below that
        of the click that gave the marker's radial profile, is fitted with
        that profile (:func:`vision.fit_marker`): the pixels of whatever
        covers part of the marker are ignored, so a partly hidden marker
        keeps an unbiased centre and its status. A sample the fit rejects
        is flagged as before.
    fit_min_symmetry, fit_symmetry_drop : float
        A click scoring at least ``fit_min_symmetry`` in [-1, 1] is on a
        whole marker: it is moved to the marker's centre (below, a click
        stays where it was made) and the first such click (or correction)
        in frame order gives its marker's profile; the drop in [0, 2].
    fit_track_symmetry : float
        Without such a click, the first tracked sample scoring at least
        this (in [-1, 1], at least ``fit_min_symmetry``) gives the profile:
        fully visible markers score about 0.96 (median), partly hidden ones
        less.
    fit_min_inliers : float
        Share of the marker's disk that must agree with its profile for a
        fit to be kept, in (0, 1].
    fit_noise : float
        Image noise assumed by the fit, in grey levels of the frames as
        read (``[0, 1]``), > 0: a residual beyond 4.685 times it is taken
        for the occluder.
    fit_sigma_scale : float
        Factor on the fit's own uncertainty divided by the share of the
        marker that agrees, in the reported ``sigma_px`` of a fitted sample
        (``sigma_floor_px`` added in quadrature), >= 0.
    sigma_scale : float
        Factor on the peak-shape uncertainty (:mod:`vision.subpixel`) in
        the reported ``sigma_px``, >= 0.
    sigma_floor_px : float
        Added in quadrature to every tracked sample's ``sigma_px``: errors
        the peak shape does not show (template mismatch, blur, partial
        occlusion), px. ``sigma_scale`` and ``sigma_floor_px`` are
        calibrated on synthetic trials so that about 68 % of the per-axis
        errors are within 1 sigma (``benchmarks/results/tracking.md``).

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
    scores_from_image: bool = True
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
    estimated_sigma_px: float = 3.0
    snap_seeds_px: float = 1.5
    snap_min_symmetry: float = 0.8
    fb_tolerance_px: float = 1.0
    refine_symmetric: bool = True
    flag_asymmetric: bool = True
    flag_min_symmetry: float = 0.85
    flag_symmetry_drop: float = 0.08
    marker_session_share: float = 0.8
    fit_partial: bool = True
    fit_min_symmetry: float = 0.9
    fit_symmetry_drop: float = 0.04
    fit_track_symmetry: float = 0.95
    fit_min_inliers: float = 0.5
    fit_noise: float = 0.02
    fit_sigma_scale: float = 2.0
    sigma_scale: float = 0.35
    sigma_floor_px: float = 0.005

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
        real("estimated_sigma_px", 0.0, math.inf, open_low=True)
        real("snap_seeds_px", 0.0, math.inf)
        real("snap_min_symmetry", -1.0, 1.0)
        real("flag_min_symmetry", -1.0, 1.0)
        real("flag_symmetry_drop", 0.0, 2.0)
        at_least("flag_min_symmetry", "snap_min_symmetry")
        real("fb_tolerance_px", 0.0, math.inf, open_low=True)
        real("marker_session_share", 0.0, math.inf, open_low=True)
        real("fit_min_symmetry", -1.0, 1.0)
        real("fit_symmetry_drop", 0.0, 2.0)
        real("fit_track_symmetry", -1.0, 1.0)
        at_least("fit_track_symmetry", "fit_min_symmetry")
        real("fit_min_inliers", 0.0, 1.0, open_low=True)
        real("fit_noise", 0.0, math.inf, open_low=True)
        real("fit_sigma_scale", 0.0, math.inf)
        for name in ("refine_symmetric", "flag_asymmetric", "fit_partial", "scores_from_image"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: expected True or False, got {getattr(self, name)!r}")
        real("sigma_scale", 0.0, math.inf)
        real("sigma_floor_px", 0.0, math.inf)
