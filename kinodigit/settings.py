"""Options of a whole run: tracking, reconstruction, smoothing, body model."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from kinematics import BODY_MODELS, BodyModel
from vision import TrackerSettings
from vision.multiview import TrackletSettings

__all__ = ["RunSettings", "RECONSTRUCTION_SMOOTHERS", "run_body"]

RECONSTRUCTION_SMOOTHERS = ("butterworth", "auto", "gram", "spline", "quintic")


@dataclass(frozen=True)
class RunSettings:
    """Options of :func:`run_trial`.

    Parameters
    ----------
    cutoff_hz : float, Hz
        Cut-off of the zero-lag Butterworth low-pass (``smoother =
        "butterworth"``), after the dual-pass correction, so this is the -3 dB
        frequency of the whole filter.
    max_gap : int, frames
        Longest run of missing 3-D samples that is filled by cubic
        interpolation before smoothing (0: no gap filling). Filled samples
        carry the status ``interpolated``.
    filter_order : int
        Order of each pass of the Butterworth filter.
    sex : {"male", "female"}, optional
        Which segment parameters to use for the centre of mass; None (the
        default): as ``trial.toml``'s ``[body] sex`` says (male if it says
        nothing).
    smoother : {"quintic", "butterworth", "auto", "gram", "spline"}
        ``"quintic"`` (default): GCV quintic smoothing spline per landmark
        coordinate, the most accurate accelerations on the synthetic
        benchmark (``benchmarks/results/kinematics.md``); ``"butterworth"``
        at ``cutoff_hz``; ``"auto"``: Butterworth with a
        cut-off per landmark coordinate by Winter's residual analysis;
        ``"gram"``: Savitzky-Golay with ``gram_window``, ``gram_polyorder``;
        ``"spline"``: GCV cubic smoothing spline.
    smooth_space : {"3d", "2d"}
        Smooth the 3-D trajectories after triangulation (default) or the
        2-D tracks of each camera before it.
    gram_window, gram_polyorder : int
        Window and degree of the Gram smoother.
    gcv_gamma : float
        Degree-of-freedom cost of the splines' GCV (1 classic; the default
        1.4 of Kim and Gu 2004 smooths a little more, which on the synthetic
        benchmark cut the CoM acceleration error by a quarter).
    triangulation : {"robust", "linear"}
        ``"robust"``: maximum-likelihood refinement with sigma-scaled
        outlier-view rejection; ``"linear"``: N-view DLT only. Both report
        the first-order 3-D covariance.
    outlier_alpha : float
        False-alarm probability of the chi-square test of a point's views.
    default_sigma_px : float, px
        Pixel sigma where the tracker gives none.
    check_sigma : bool
        If the median reprojection chi-square says the pixel sigmas are more
        than 1.5x too small (an uncalibrated tracker), scale them up by that
        a posteriori factor and triangulate again (noted in the summary).
    drop_inconsistent : bool
        Drop points that fail the chi-square test with no view left to
        reject (two disagreeing views): NaN, then gap filling may bridge them.
    segment_model : {"deleva", "dempster", "none"}, optional
        Body-segment table (de Leva 1996 or Dempster via Winter), or
        ``"none"``: no anatomy; None (the default): as ``trial.toml``'s
        ``[body] model`` says (de Leva if it says nothing).
    release_landmark : str, optional
        A landmark whose release parameters (frame of peak speed) go into
        the summary, e.g. ``"r_hand"`` for a throw.
    multiview_rounds : int
        Rounds of cross-camera re-acquisition after tracking (0: cameras tracked
        independently and not cross-checked; see ``vision.multiview.tracking``).
    tracking_method : {"auto", "template", "joint"}
        ``vision.multiview.track_trial``'s ``method`` (auto: the joint 3-D tracker
        with three or more cameras, else per-camera templates; see
        ``vision.multiview.tracking``).
    tracker : vision.TrackerSettings
    tracklets : vision.multiview.TrackletSettings
        Completion of lost and flagged samples from named marker tracklets
        (:func:`vision.multiview.complete_tracks`; ``enabled=False`` turns it off).
    """

    cutoff_hz: float = 10.0
    max_gap: int = 10
    filter_order: int = 2
    sex: str | None = None
    smoother: str = "quintic"
    smooth_space: str = "3d"
    gram_window: int = 11
    gram_polyorder: int = 3
    gcv_gamma: float = 1.4
    triangulation: str = "robust"
    outlier_alpha: float = 1e-3
    default_sigma_px: float = 0.5
    check_sigma: bool = True
    drop_inconsistent: bool = True
    segment_model: str | None = None
    release_landmark: str | None = None
    tracker: TrackerSettings = field(default_factory=TrackerSettings)
    multiview_rounds: int = 3
    tracking_method: str = "auto"
    tracklets: TrackletSettings = field(default_factory=TrackletSettings)

    def __post_init__(self):
        if not (isinstance(self.cutoff_hz, (int, float)) and self.cutoff_hz > 0):
            raise ValueError(f"cutoff_hz: expected a positive frequency in Hz, got {self.cutoff_hz!r}")
        if isinstance(self.max_gap, bool) or not isinstance(self.max_gap, int) or self.max_gap < 0:
            raise ValueError(f"max_gap: expected a whole number of frames >= 0, got {self.max_gap!r}")
        if self.sex not in (None, "male", "female"):
            raise ValueError(f"sex: expected 'male', 'female' or None (the trial's), got {self.sex!r}")
        if self.smoother not in RECONSTRUCTION_SMOOTHERS:
            raise ValueError(f"smoother: expected one of {', '.join(RECONSTRUCTION_SMOOTHERS)}, got {self.smoother!r}")
        if self.smooth_space not in ("3d", "2d"):
            raise ValueError(f"smooth_space: expected '3d' or '2d', got {self.smooth_space!r}")
        if isinstance(self.gram_window, bool) or not isinstance(self.gram_window, int) or self.gram_window < 3 or self.gram_window % 2 == 0:
            raise ValueError(f"gram_window: expected an odd number of frames >= 3, got {self.gram_window!r}")
        if isinstance(self.gram_polyorder, bool) or not isinstance(self.gram_polyorder, int) or not 0 <= self.gram_polyorder < self.gram_window:
            raise ValueError(f"gram_polyorder: expected an integer from 0 to gram_window - 1, got {self.gram_polyorder!r}")
        if not (isinstance(self.gcv_gamma, (int, float)) and not isinstance(self.gcv_gamma, bool)
                and math.isfinite(self.gcv_gamma) and self.gcv_gamma > 0):
            raise ValueError(f"gcv_gamma: expected a positive number, got {self.gcv_gamma!r}")
        if self.triangulation not in ("robust", "linear"):
            raise ValueError(f"triangulation: expected 'robust' or 'linear', got {self.triangulation!r}")
        if not (isinstance(self.outlier_alpha, float) and 0.0 < self.outlier_alpha < 1.0):
            raise ValueError(f"outlier_alpha: expected a probability between 0 and 1, got {self.outlier_alpha!r}")
        if not (isinstance(self.default_sigma_px, (int, float)) and math.isfinite(self.default_sigma_px) and self.default_sigma_px > 0):
            raise ValueError(f"default_sigma_px: expected a positive number of pixels, got {self.default_sigma_px!r}")
        if self.tracking_method not in ("auto", "template", "joint"):
            raise ValueError(f"tracking_method: expected 'auto', 'template' or 'joint', got {self.tracking_method!r}")
        if self.segment_model is not None and self.segment_model not in BODY_MODELS:
            raise ValueError(f"segment_model: expected one of {', '.join(BODY_MODELS)} or None (the trial's), "
                             f"got {self.segment_model!r}")
        if self.release_landmark is not None and not (isinstance(self.release_landmark, str) and self.release_landmark):
            raise ValueError(f"release_landmark: expected a landmark name or None, got {self.release_landmark!r}")


def run_body(body: BodyModel, settings: RunSettings) -> BodyModel:
    """The trial's ``[body]`` with the run's ``segment_model`` and ``sex`` where they are set.

    Examples
    --------
    >>> run_body(BodyModel(sex="female"), RunSettings(segment_model="dempster"))
    BodyModel(model='dempster', sex='female', landmarks=())
    """
    model = settings.segment_model or body.model
    return BodyModel(model=model, sex=settings.sex or body.sex, landmarks=body.landmarks if model != "none" else ())
