"""The synthetic scenarios of ``kinodigit bench``: one factor at a time away from a base trial.

Each :class:`Scenario` is a synthetic trial (``vision.synth.SynthSettings`` fields
changed from the base) and a calibration (the true cameras, or cameras
estimated by DLT from the trial's clicked control points). Seeds are fixed,
so a scenario renders the same frames and clicks on every run.
"""

from __future__ import annotations

from dataclasses import dataclass

from vision.synth import SynthSettings

__all__ = ["Scenario", "scenario_matrix", "BASE_OPTIONS", "QUICK_OPTIONS"]

#: The base trial of the full matrix: the default turn (1.2 s, 1024x768 px, two cameras at 90 degrees,
#: 50 m, k1 = -2, 100 frames/s) filmed with noise 3 grey levels and blur 0.8 px, as the tracking benchmark.
BASE_OPTIONS = {"noise_sigma": 3.0, "blur_sigma_px": 0.8}
#: The quick matrix's base: the base's first 0.3 s, so that the whole quick matrix takes minutes.
QUICK_OPTIONS = {"noise_sigma": 3.0, "blur_sigma_px": 0.8, "duration_s": 0.3}


@dataclass(frozen=True)
class Scenario:
    """One synthetic scenario.

    Attributes
    ----------
    name : str
        Short label (also the trial's folder name).
    factor : str
        What it varies (``"base"``, ``"angle_deg"``, ``"noise_sigma"``, ...).
    value : float or str
        The factor's value here.
    options : tuple of (field, value)
        ``SynthSettings`` fields changed from the defaults (base included).
    calibration : {"true", "estimated"}
        The true cameras, or DLT from the clicked control points.
    """

    name: str
    factor: str
    value: object
    options: tuple
    calibration: str = "true"

    def synth_settings(self) -> SynthSettings:
        return SynthSettings(**dict(self.options))


def _scenario(base: dict, factor: str, value, *, calibration: str = "true", **changes) -> Scenario:
    opts = {**base, **changes}
    label = "base" if factor == "base" else f"{factor}={value}"
    return Scenario(label, factor, value, tuple(sorted(opts.items())), calibration)


def scenario_matrix(*, quick: bool = False) -> tuple[Scenario, ...]:
    """The scenarios, the base first; ``quick`` a smaller matrix of short, small trials.

    Full: the base; camera angle 30, 60, 120 degrees (base 90); camera
    distance 30 m (base 50); noise 1 and 6 grey levels (base 3); blur 1.4 px
    (base 0.8); no lens distortion (base k1 = -2); limbs 1.5 times thicker
    (more and longer occlusions; base 1); 50 frames/s (base 100);
    three cameras at 120 degrees; estimated calibration. Quick: the base,
    angle 45, noise 6, three cameras and estimated calibration, on the first
    0.3 s.

    Examples
    --------
    >>> [s.name for s in scenario_matrix(quick=True)]
    ['base', 'angle_deg=45.0', 'noise_sigma=6.0', 'n_cameras=3', 'calibration=estimated']
    """
    if quick:
        b = QUICK_OPTIONS
        return (_scenario(b, "base", ""), _scenario(b, "angle_deg", 45.0, angle_deg=45.0),
                _scenario(b, "noise_sigma", 6.0, noise_sigma=6.0),
                _scenario(b, "n_cameras", 3, n_cameras=3, angle_deg=120.0),
                _scenario(b, "calibration", "estimated", calibration="estimated"))
    b = BASE_OPTIONS
    return (
        _scenario(b, "base", ""),
        *(_scenario(b, "angle_deg", a, angle_deg=a) for a in (30.0, 60.0, 120.0)),
        _scenario(b, "distance_m", 30.0, distance_m=30.0),
        *(_scenario(b, "noise_sigma", n, noise_sigma=n) for n in (1.0, 6.0)),
        _scenario(b, "blur_sigma_px", 1.4, blur_sigma_px=1.4),
        _scenario(b, "k1", 0.0, k1=0.0),
        _scenario(b, "limb_girth", 1.5, limb_girth=1.5),
        _scenario(b, "fps", 50.0, fps=50.0),
        _scenario(b, "n_cameras", 3, n_cameras=3, angle_deg=120.0),
        _scenario(b, "calibration", "estimated", calibration="estimated"),
    )
