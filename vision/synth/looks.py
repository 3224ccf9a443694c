"""Named looks: the matrix of footage a tracker is measured on (``docs/synth-looks.md``).

:data:`LOOKS` maps a look's name to the :class:`~vision.synth.SynthSettings`
fields it changes from the defaults (``"ring"``, no change, is today's
look); :func:`look_settings` applies one. Every look keeps the truth exact:
marker centres and joint centres where ``truth.npz`` says.

Examples
--------
>>> look_settings("markerless").markers
False
>>> look_settings("blur", base=SynthSettings(fps=50.0)).exposure_s, look_settings("blur").fps
(0.004, 100.0)
"""

from __future__ import annotations

from types import MappingProxyType

from .scene import SynthSettings, check_settings

__all__ = ["LOOKS", "look_settings"]


def _frozen(table: dict) -> MappingProxyType:
    return MappingProxyType({name: MappingProxyType(fields) for name, fields in table.items()})


#: Look name -> the SynthSettings fields it sets (read-only mappings).
LOOKS = _frozen({
    # markers: today's rings, solid discs, small retro-reflective dots with bloom, dark discs on a white kit,
    # and a mix of kinds, sizes and contrasts per landmark on a textured kit
    "ring": {},
    "disc": {"marker_kind": "disc"},
    "retro": {"marker_kind": "retro", "marker_radius_m": 0.0125},
    "dark": {"marker_kind": "dark", "clothing": "light"},
    "mixed": {"marker_kinds_vary": True, "clothing": "kit"},
    # no markers: the athlete in a textured kit, truth at the joint centres
    "markerless": {"markers": False, "clothing": "kit"},
    # the camera: a 1/250 s shutter, JPEG at quality 40, an MPEG-4 video, film grain, a flat picture
    "blur": {"exposure_s": 0.004},
    "jpeg": {"jpeg_quality": 40},
    "video": {"codec": "mp4v"},
    "grain": {"grain": 0.05},
    "lowcontrast": {"contrast": 0.4},
    # the venue: stands full of spectators; a dark hall under uneven, flickering light; uneven daylight
    "crowd": {"background": "crowd", "lighting": 0.3},
    "night": {"background": "dark", "lighting": 0.5, "flicker": 0.03},
    "uneven": {"lighting": 0.6, "flicker": 0.04},
    # the framing: a 10 m field of view (the athlete at 40 % of the default size, markers ~4 px);
    # one side view and one rear-oblique view 60 deg apart with 40 % thicker limbs
    "small": {"focal_px": 5120.0},
    "occlusion": {"azimuth_deg": -90.0, "angle_deg": 60.0, "limb_girth": 1.4},
})


def look_settings(name: str, *, base: SynthSettings | None = None) -> SynthSettings:
    """The settings of a named look: ``base`` (default ``SynthSettings()``) with the look's fields set.

    Parameters
    ----------
    name : str
        A key of :data:`LOOKS`.
    base : SynthSettings, optional

    Returns
    -------
    SynthSettings
    """
    if not isinstance(name, str) or name not in LOOKS:
        raise ValueError(f"name: expected a look among {', '.join(LOOKS)}, got {name!r}")
    base = SynthSettings() if base is None else check_settings(base)
    return base.replace(**LOOKS[name])
