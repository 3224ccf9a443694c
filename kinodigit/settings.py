"""Options of a whole run: tracking, reconstruction, smoothing, body model."""

from __future__ import annotations

from dataclasses import dataclass, field

from vision import TrackerSettings

__all__ = ["RunSettings"]


@dataclass(frozen=True)
class RunSettings:
    """Options of :func:`run_trial`.

    Parameters
    ----------
    cutoff_hz : float, Hz
        Cut-off of the zero-lag Butterworth low-pass applied to the 3-D
        trajectories (after the dual-pass correction, so this is the -3 dB
        frequency of the whole filter).
    max_gap : int, frames
        Longest run of missing 3-D samples that is filled by cubic
        interpolation before smoothing (0: no gap filling). Filled samples
        carry the status ``interpolated``.
    filter_order : int
        Order of each pass of the Butterworth filter.
    sex : {"male", "female"}
        Which de Leva (1996) segment parameters to use for the centre of mass.
    tracker : vision.TrackerSettings
    """

    cutoff_hz: float = 10.0
    max_gap: int = 10
    filter_order: int = 2
    sex: str = "male"
    tracker: TrackerSettings = field(default_factory=TrackerSettings)

    def __post_init__(self):
        if not (isinstance(self.cutoff_hz, (int, float)) and self.cutoff_hz > 0):
            raise ValueError(f"cutoff_hz: expected a positive frequency in Hz, got {self.cutoff_hz!r}")
        if isinstance(self.max_gap, bool) or not isinstance(self.max_gap, int) or self.max_gap < 0:
            raise ValueError(f"max_gap: expected a whole number of frames >= 0, got {self.max_gap!r}")
        if self.sex not in ("male", "female"):
            raise ValueError(f"sex: expected 'male' or 'female', got {self.sex!r}")
