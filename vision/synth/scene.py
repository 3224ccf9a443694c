"""The synthetic scene: settings, cameras around the throwing circle, control points.

Cameras stand on a circle of radius ``distance_m`` around the throwing
circle's centre, at height ``height_m``, each aimed at ``target_height_m``
above the centre; camera ``c`` stands at azimuth ``azimuth_deg + c *
angle_deg`` (degrees counter-clockwise from ``+x``, the throwing direction),
so neighbouring optical axes meet at ``angle_deg`` in plan view.

The default focal length makes a performance space of 4 m span the image
width at the circle centre (``focal_px = width * distance_m / 4``: 12800 px
for the defaults, so a 0.04 m marker is about 10 px in radius).

Lens distortion uses OpenCV's ``k1, k2, p1, p2`` (and ``k3``) in normalised
coordinates. A 50 m camera with a 4 m field of view sees normalised radii of
at most ~0.05, so its coefficients are large for a visible effect: the
default ``k1 = -2`` moves the image corners ~3 px inwards (barrel
distortion). Settings whose distortion folds over inside the image are
refused.

Examples
--------
>>> s = SynthSettings()
>>> s.n_frames, s.focal_length_px, s.names
(121, 12800.0, ('A', 'B'))
>>> cams = build_cameras(s)
>>> [c.name for c in cams]
['A', 'B']
>>> control_points_m().shape
(18, 3)
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass

import numpy as np

from calib import Camera, look_at_camera

from .backdrops import BACKGROUNDS
from .body import CIRCLE_RADIUS_M, DEFAULT_DURATION_S
from .clothing import CLOTHING
from .compression import VIDEO_CODECS
from .markers import MARKER_KINDS

__all__ = [
    "SynthSettings",
    "build_cameras",
    "control_points_m",
    "control_point_names",
    "circle_rim_points_m",
    "frame_times_s",
]

_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_PERFORMANCE_SPACE_M = 4.0


def _number(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a number, got {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name}: expected a finite number, got {value}")
    return value


def _integer(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name}: expected an int, got {type(value).__name__}")
    return int(value)


@dataclass(frozen=True)
class SynthSettings:
    """Everything that defines a synthetic trial (a frozen, validated bundle).

    Parameters
    ----------
    n_cameras : int, default 2
        Number of cameras, at least 2.
    angle_deg : float, deg, default 90
        Angle between the optical axes of neighbouring cameras (plan view),
        in ``(0, 360)``; no two cameras may stand at the same place.
    azimuth_deg : float, deg, default -45
        Azimuth of camera 0's position, counter-clockwise from ``+x`` (the
        throwing direction): by default the cameras stand front-right and
        front-left of the circle.
    distance_m : float, m, default 50
        Horizontal distance of every camera from the circle centre, at least
        5 m (50 m is about 20 times the performance space).
    height_m : float, m, default 1.5
        Camera height above the ground, in ``[0.05, 100]``.
    target_height_m : float, m, default 1.0
        Height above the circle centre that every optical axis passes through.
    roll_deg : float, deg, default 0
        Roll of every camera about its optical axis.
    image_size : (int, int), px, default (1024, 768)
        ``(width, height)``, each in ``[16, 16384]``.
    focal_px : float or None, px, default None
        Focal length; None for ``width * distance_m / 4`` (a 4 m performance
        space spans the image width).
    k1, k2, p1, p2, k3 : float, default -2, 0, 0, 0, 0
        OpenCV distortion coefficients of every camera (normalised
        coordinates); refused if the distortion folds over in the image.
    fps : float, Hz, default 100
        Frame rate.
    duration_s : float, s, default 1.2
        Duration of the trial, at most ``turn_duration_s``: frames are taken
        at ``i / fps`` for every ``i / fps <= duration_s`` (121 frames for
        the defaults), so a shorter trial films the start of the turn.
    turn_duration_s : float, s, default 1.2
        Duration of the athlete's turn (the motion is time-scaled to it; its
        path does not change).
    marker_radius_m : float, m, default 0.04
        Radius of each landmark's marker (a bright disk inside a dark ring,
        or of ``marker_kind``), about 10 px with the defaults.
    limb_girth : float, default 1
        Factor on the radius of every body segment (:data:`SEGMENTS`), in
        [0.25, 4]: above 1 the limbs and trunk hide markers more often and
        for longer (the benchmark's occlusion factor).
    noise_sigma : float, grey levels, default 2
        Standard deviation of the Gaussian image noise, in grey levels of
        the 8-bit scale (0-255) whatever ``bit_depth``.
    blur_sigma_px : float, px, default 0.6
        Standard deviation of the Gaussian blur (0: none), in ``[0, 20]``.
    brightness_drift : float, default 0.06
        Relative change of the image gain over the trial: the gain goes
        linearly from ``1 - drift / 2`` at the first frame to
        ``1 + drift / 2`` at ``duration_s``; ``|drift| <= 0.5``.
    bit_depth : int, default 8
        8 or 16 (PNG bit depth; 16-bit values are 257 times the 8-bit ones).
    seed : int, default 0
        Seed of the texture and the noise (``np.random.default_rng``).
    camera_names : tuple of str, default ()
        Camera names (letters, digits, ``_ - .``); empty for ``"A", "B",
        ...`` (see :attr:`names`).
    click_sigma_px : float, px, default 0.5
        Standard deviation per axis of the simulated operator's calibration
        clicks (``control_clicks.csv``, ``circle_clicks.csv``), in ``[0, 20]``.
    rim_clicks : int, default 20
        Clicks on the throwing circle's rim per camera (evenly spaced around
        it from a random start; those outside the image are dropped), in
        ``[5, 360]``.

    The fields below set the *look* of the footage (``docs/synth-looks.md``;
    named sets of them: :data:`~vision.synth.LOOKS`); their defaults are
    the look above, exactly.

    marker_kind : str, default "ring"
        The landmarks' markers (:data:`~vision.synth.MARKER_KINDS`):
        ``"ring"`` a bright disk in a dark ring; ``"disc"`` a solid bright
        disk; ``"retro"`` a saturated retro-reflective dot with a bloom
        around it (give it a small ``marker_radius_m``, e.g. 0.0125 m);
        ``"dark"`` a dark disk (for light clothing).
    marker_kinds_vary : bool, default False
        Markers that differ per landmark: kind, radius (x 0.6 to 1.5; retro
        dots x 0.3 to 0.5) and contrast (0.45 to 1) drawn per landmark from
        ``seed`` (:func:`~vision.synth.marker_styles`).
    markers : bool, default True
        False for a markerless trial: no markers at all; the truth is at the
        same joint centres and anatomical points, and a landmark's
        visibility is that of its own segments' surface around it
        (:func:`~vision.synth.feature_exposure`). Wear ``clothing`` then.
    clothing : str, default "plain"
        ``"plain"``: uniform grey capsules; ``"kit"``: shirt with stripes,
        seams, folds and a bib number, shorts, skin, hair, socks and shoes,
        textures fixed in each segment's own frame so that they move with
        it; ``"light"``: the kit in white (:data:`~vision.synth.CLOTHING`).
    background : str, default "today"
        ``"today"``; ``"crowd"``: stands full of spectators, advertising
        boards and marker-like bright blobs; ``"dark"``: a dark hall or a
        night meeting (:data:`~vision.synth.BACKGROUNDS`).
    lighting : float, default 0
        Uneven illumination: a ramp across the image in a random direction
        and a broad pool of light, the gain ranging over about
        ``1 +- lighting / 2`` (per camera, from ``seed``), in ``[0, 0.9]``.
    flicker : float, default 0
        Relative standard deviation of a random per-frame gain (lights,
        auto-exposure), on top of ``brightness_drift``, in ``[0, 0.2]``.
    exposure_s : float, s, default 0
        Shutter time: > 0 integrates the real motion over
        ``[t - exposure_s / 2, t + exposure_s / 2]`` (sub-frames at most
        1 px apart, 2 to 32), so fast segments blur; 0 a still at ``t``.
        At most ``1 / fps``.
    jpeg_quality : int, default 0
        0: lossless frames; 1 to 100: every frame (and calibration image)
        is encoded to JPEG at this quality and decoded before it is
        written. 8-bit only.
    codec : str, default ""
        "": a folder of PNG frames per camera; ``"MJPG"``, ``"FFV1"``
        (``frames/<camera>.avi``) or ``"mp4v"`` (``frames/<camera>.mp4``): a
        video file per camera (:data:`~vision.synth.VIDEO_CODECS`). 8-bit
        only.
    grain : float, default 0
        Film grain: relative standard deviation of a multiplicative,
        spatially correlated (Gaussian, sigma 0.8 px) noise, in ``[0, 0.5]``.
    contrast : float, default 1
        Scale of the image around mid-grey (128 of 255) before blur and
        noise: below 1 a flat, hazy picture; in ``[0.1, 2]``.
    scan_shift_px : float, px, default 0
        The scanner look (:mod:`vision.synth.scan`): standard deviation per
        axis of each frame's shift, in ``[0, 50]``.
    scan_rotation_deg : float, deg, default 0
        Standard deviation of each frame's rotation about the image centre,
        in ``[0, 10]``.
    scan_scale : float, default 0
        Standard deviation of each frame's relative scale change, in
        ``[0, 0.1]``.
    scan_exposure : float, default 0
        Standard deviation of each frame's relative exposure (gain) change,
        in ``[0, 0.5]``.
    time_offsets_s : tuple of float, s, default ()
        Per camera: frame ``k`` of camera ``c`` is exposed at ``k / fps +
        time_offsets_s[c]`` (a camera started late has a positive offset);
        empty: all cameras synchronised. Each in ``[0, turn_duration_s -
        duration_s]``: every frame films the turn.
    """

    n_cameras: int = 2
    angle_deg: float = 90.0
    azimuth_deg: float = -45.0
    distance_m: float = 50.0
    height_m: float = 1.5
    target_height_m: float = 1.0
    roll_deg: float = 0.0
    image_size: tuple[int, int] = (1024, 768)
    focal_px: float | None = None
    k1: float = -2.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0
    fps: float = 100.0
    duration_s: float = DEFAULT_DURATION_S
    turn_duration_s: float = DEFAULT_DURATION_S
    marker_radius_m: float = 0.04
    limb_girth: float = 1.0
    noise_sigma: float = 2.0
    blur_sigma_px: float = 0.6
    brightness_drift: float = 0.06
    bit_depth: int = 8
    seed: int = 0
    camera_names: tuple[str, ...] = ()
    click_sigma_px: float = 0.5
    rim_clicks: int = 20
    marker_kind: str = "ring"
    marker_kinds_vary: bool = False
    markers: bool = True
    clothing: str = "plain"
    background: str = "today"
    lighting: float = 0.0
    flicker: float = 0.0
    exposure_s: float = 0.0
    jpeg_quality: int = 0
    codec: str = ""
    grain: float = 0.0
    contrast: float = 1.0
    scan_shift_px: float = 0.0
    scan_rotation_deg: float = 0.0
    scan_scale: float = 0.0
    scan_exposure: float = 0.0
    time_offsets_s: tuple[float, ...] = ()

    def __post_init__(self):
        n = _integer(self.n_cameras, "n_cameras")
        if n < 2:
            raise ValueError(f"n_cameras: expected at least 2 cameras, got {n}")
        for name in (
            "angle_deg",
            "azimuth_deg",
            "distance_m",
            "height_m",
            "target_height_m",
            "roll_deg",
            "k1",
            "k2",
            "p1",
            "p2",
            "k3",
            "fps",
            "duration_s",
            "turn_duration_s",
            "marker_radius_m",
            "limb_girth",
            "noise_sigma",
            "blur_sigma_px",
            "brightness_drift",
        ):
            object.__setattr__(self, name, _number(getattr(self, name), name))
        if not 0.0 < self.angle_deg < 360.0:
            raise ValueError(f"angle_deg: expected an angle in (0, 360) deg, got {self.angle_deg}")
        for d in range(1, n):
            gap = (d * self.angle_deg) % 360.0
            if min(gap, 360.0 - gap) < 1.0:
                raise ValueError(
                    f"angle_deg: {n} cameras {self.angle_deg} deg apart put two cameras at the same place"
                )
        if self.distance_m < 5.0:
            raise ValueError(
                f"distance_m: expected at least 5 m from the circle centre, got {self.distance_m}"
            )
        if not 0.05 <= self.height_m <= 100.0:
            raise ValueError(f"height_m: expected a camera height in [0.05, 100] m, got {self.height_m}")
        if not -1.0 <= self.target_height_m <= 3.0:
            raise ValueError(f"target_height_m: expected a height in [-1, 3] m, got {self.target_height_m}")
        size = self.image_size
        if (
            not isinstance(size, (tuple, list))
            or len(size) != 2
            or any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) for v in size)
        ):
            raise TypeError(f"image_size: expected (width, height) as two ints, got {size!r}")
        size = (int(size[0]), int(size[1]))
        if min(size) < 16 or max(size) > 16384:
            raise ValueError(f"image_size: expected sides in [16, 16384] px, got {size}")
        object.__setattr__(self, "image_size", size)
        if self.focal_px is not None:
            f = _number(self.focal_px, "focal_px")
            if f <= 0:
                raise ValueError(f"focal_px: expected a positive focal length, got {f}")
            object.__setattr__(self, "focal_px", f)
        if self.fps <= 0 or self.fps > 100000:
            raise ValueError(f"fps: expected a frame rate in (0, 100000] Hz, got {self.fps}")
        if not 0.05 <= self.turn_duration_s <= 60:
            raise ValueError(
                f"turn_duration_s: expected a duration in [0.05, 60] s, got {self.turn_duration_s}"
            )
        if not 0 < self.duration_s <= self.turn_duration_s * (1 + 1e-12):
            raise ValueError(
                f"duration_s: expected a duration in (0, turn_duration_s = {self.turn_duration_s}] s, "
                f"got {self.duration_s}"
            )
        if self.n_frames < 2:
            raise ValueError(
                f"duration_s, fps: expected at least 2 frames, got {self.n_frames} "
                f"({self.duration_s} s at {self.fps} Hz)"
            )
        if not 0.25 <= self.limb_girth <= 4.0:
            raise ValueError(f"limb_girth: expected a factor in [0.25, 4], got {self.limb_girth}")
        if not 0.0 < self.marker_radius_m <= 0.2:
            raise ValueError(f"marker_radius_m: expected a radius in (0, 0.2] m, got {self.marker_radius_m}")
        if self.noise_sigma < 0:
            raise ValueError(f"noise_sigma: expected a non-negative sigma, got {self.noise_sigma}")
        if not 0.0 <= self.blur_sigma_px <= 20.0:
            raise ValueError(f"blur_sigma_px: expected a sigma in [0, 20] px, got {self.blur_sigma_px}")
        if abs(self.brightness_drift) > 0.5:
            raise ValueError(
                f"brightness_drift: expected a relative drift in [-0.5, 0.5], got {self.brightness_drift}"
            )
        if _integer(self.bit_depth, "bit_depth") not in (8, 16):
            raise ValueError(f"bit_depth: expected 8 or 16, got {self.bit_depth}")
        seed = _integer(self.seed, "seed")
        if seed < 0:
            raise ValueError(f"seed: expected a non-negative int, got {seed}")
        object.__setattr__(self, "seed", seed)
        object.__setattr__(self, "bit_depth", int(self.bit_depth))
        object.__setattr__(self, "n_cameras", n)
        names = self.camera_names
        if isinstance(names, str) or not isinstance(names, (tuple, list)):
            raise TypeError(f"camera_names: expected a tuple of str, got {type(names).__name__}")
        names = tuple(names)
        if names:
            if len(names) != n:
                raise ValueError(f"camera_names: expected {n} names (n_cameras), got {len(names)}")
            for name in names:
                if not isinstance(name, str) or not _NAME_RE.match(name):
                    raise ValueError(
                        f"camera_names: expected names of letters, digits, '_', '-', '.', got {name!r}"
                    )
            if len(set(names)) != n:
                raise ValueError(f"camera_names: expected unique names, got {names}")
        elif n > 26:
            raise ValueError(f"camera_names: give names for more than 26 cameras (n_cameras = {n})")
        object.__setattr__(self, "camera_names", names)
        click = _number(self.click_sigma_px, "click_sigma_px")
        if not 0.0 <= click <= 20.0:
            raise ValueError(f"click_sigma_px: expected a sigma in [0, 20] px, got {click}")
        object.__setattr__(self, "click_sigma_px", click)
        rim = _integer(self.rim_clicks, "rim_clicks")
        if not 5 <= rim <= 360:
            raise ValueError(f"rim_clicks: expected 5 to 360 clicks, got {rim}")
        object.__setattr__(self, "rim_clicks", rim)
        for name, top in (("scan_shift_px", 50.0), ("scan_rotation_deg", 10.0), ("scan_scale", 0.1),
                          ("scan_exposure", 0.5)):
            v = _number(getattr(self, name), name)
            if not 0.0 <= v <= top:
                raise ValueError(f"{name}: expected a standard deviation in [0, {top:g}], got {v}")
            object.__setattr__(self, name, v)
        offsets = self.time_offsets_s
        if isinstance(offsets, str) or not isinstance(offsets, (tuple, list)):
            raise TypeError(f"time_offsets_s: expected a tuple of seconds, one per camera, got {type(offsets).__name__}")
        offsets = tuple(_number(v, "time_offsets_s") for v in offsets)
        if offsets and len(offsets) != n:
            raise ValueError(f"time_offsets_s: expected {n} offsets (n_cameras) or none, got {len(offsets)}")
        for c, v in enumerate(offsets):
            if v < -1e-12 or v + self.duration_s > self.turn_duration_s * (1 + 1e-12):
                raise ValueError(
                    f"time_offsets_s: camera {c}'s frames would be exposed from {v:g} to {v + self.duration_s:g} s, "
                    f"outside the turn (0 to turn_duration_s = {self.turn_duration_s:g} s): expected offsets in "
                    f"[0, turn_duration_s - duration_s]"
                )
        object.__setattr__(self, "time_offsets_s", offsets)
        self._check_distortion()
        self._check_look()

    # -- derived values --------------------------------------------------------
    @property
    def names(self) -> tuple[str, ...]:
        """The camera names in order (``camera_names`` or ``"A", "B", ...``)."""
        if self.camera_names:
            return self.camera_names
        return tuple(chr(ord("A") + c) for c in range(self.n_cameras))

    @property
    def n_frames(self) -> int:
        """Number of frames: every ``i / fps <= duration_s``."""
        return int(math.floor(self.duration_s * self.fps * (1 + 1e-12) + 1e-9)) + 1

    @property
    def offsets_s(self) -> tuple[float, ...]:
        """Each camera's time offset, s (``time_offsets_s`` or zeros)."""
        return self.time_offsets_s or (0.0,) * self.n_cameras

    @property
    def focal_length_px(self) -> float:
        """The focal length in use (px)."""
        if self.focal_px is not None:
            return self.focal_px
        return self.image_size[0] * self.distance_m / _PERFORMANCE_SPACE_M

    @property
    def dist(self) -> tuple[float, ...]:
        """OpenCV distortion coefficients ``(k1, k2, p1, p2, k3)``; empty if all are zero."""
        d = (self.k1, self.k2, self.p1, self.p2, self.k3)
        return d if any(v != 0.0 for v in d) else ()

    def replace(self, **changes) -> SynthSettings:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)

    def _check_look(self) -> None:
        for name, vocabulary in (("marker_kind", MARKER_KINDS), ("clothing", CLOTHING),
                                 ("background", BACKGROUNDS), ("codec", ("",) + tuple(VIDEO_CODECS))):
            value = getattr(self, name)
            if not isinstance(value, str) or value not in vocabulary:
                raise ValueError(f"{name}: expected one of {', '.join(map(repr, vocabulary))}, got {value!r}")
        for name in ("marker_kinds_vary", "markers"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise TypeError(f"{name}: expected True or False, got {getattr(self, name)!r}")
            object.__setattr__(self, name, bool(getattr(self, name)))
        for name, low, high in (("lighting", 0.0, 0.9), ("flicker", 0.0, 0.2), ("grain", 0.0, 0.5),
                                ("contrast", 0.1, 2.0), ("exposure_s", 0.0, 1.0 / self.fps)):
            value = _number(getattr(self, name), name)
            if not low <= value <= high:
                raise ValueError(f"{name}: expected a value in [{low:g}, {high:g}], got {value:g}")
            object.__setattr__(self, name, value)
        quality = _integer(self.jpeg_quality, "jpeg_quality")
        if not 0 <= quality <= 100:
            raise ValueError(f"jpeg_quality: expected 0 (lossless) or a quality in [1, 100], got {quality}")
        object.__setattr__(self, "jpeg_quality", quality)
        if self.bit_depth != 8 and (quality or self.codec):
            raise ValueError(f"jpeg_quality, codec: JPEG and video frames are 8-bit (bit_depth = {self.bit_depth})")
        if not self.markers and (self.marker_kinds_vary or self.marker_kind != "ring"):
            raise ValueError("marker_kind, marker_kinds_vary: a markerless trial (markers = False) has no markers")

    def _check_distortion(self) -> None:
        if not self.dist:
            return
        w, h = self.image_size
        f = self.focal_length_px
        # Normalised corner radius (principal point at the image centre), with margin.
        r_max = 1.2 * math.hypot(w / 2.0, h / 2.0) / f
        r = np.linspace(0.0, r_max, 512)
        r2 = r * r
        radial = 1 + self.k1 * r2 + self.k2 * r2**2 + self.k3 * r2**3
        slope = 1 + 3 * self.k1 * r2 + 5 * self.k2 * r2**2 + 7 * self.k3 * r2**3
        tangential = 6.0 * (abs(self.p1) + abs(self.p2)) * r
        if np.any(radial <= 0.5) or np.any(slope - tangential <= 0.2):
            raise ValueError(
                "k1, k2, p1, p2, k3: the lens distortion is too strong (it folds over or "
                f"shrinks the image by half within its corners at focal_px = {f:g})"
            )


def frame_times_s(settings: SynthSettings) -> np.ndarray:
    """Times of the frames.

    Parameters
    ----------
    settings : SynthSettings

    Returns
    -------
    (T,) float, s
        ``i / fps`` for ``i = 0 .. n_frames - 1``.

    Examples
    --------
    >>> frame_times_s(SynthSettings(fps=10.0, duration_s=0.3)).tolist()
    [0.0, 0.1, 0.2, 0.3]
    """
    check_settings(settings)
    return np.arange(settings.n_frames) / settings.fps


def check_settings(settings) -> SynthSettings:
    """``settings`` if it is a :class:`SynthSettings`, else a TypeError."""
    if not isinstance(settings, SynthSettings):
        raise TypeError(f"settings: expected a SynthSettings, got {type(settings).__name__}")
    return settings


def build_cameras(settings: SynthSettings) -> tuple[Camera, ...]:
    """The cameras of the scene, in order.

    Parameters
    ----------
    settings : SynthSettings

    Returns
    -------
    tuple of calib.Camera
        Camera ``c`` stands at azimuth ``azimuth_deg + c * angle_deg``,
        ``distance_m`` from the circle centre and ``height_m`` above the
        ground, aimed at ``(0, 0, target_height_m)``.

    Examples
    --------
    >>> cam = build_cameras(SynthSettings(azimuth_deg=0.0))[0]
    >>> np.round(cam.center_m, 6).tolist()
    [50.0, 0.0, 1.5]
    """
    s = check_settings(settings)
    cams = []
    for c, name in enumerate(s.names):
        az = math.radians(s.azimuth_deg + c * s.angle_deg)
        position = (s.distance_m * math.cos(az), s.distance_m * math.sin(az), s.height_m)
        cams.append(
            look_at_camera(
                name,
                position_m=position,
                target_m=(0.0, 0.0, s.target_height_m),
                image_size=s.image_size,
                focal_px=s.focal_length_px,
                roll_deg=s.roll_deg,
                dist=s.dist,
            )
        )
    return tuple(cams)


_POLE_RADIUS_M = 1.5
_POLE_AZIMUTHS_DEG = (30.0, 90.0, 150.0, 210.0, 270.0, 330.0)
_POLE_HEIGHTS_M = (0.25, 0.95, 1.65)


def control_points_m() -> np.ndarray:
    """The calibration frame: 18 markers on 6 vertical poles around the circle.

    The poles stand 1.5 m from the centre (outside the 1.0675 m circle) at
    azimuths 30, 90, ..., 330 deg; each carries 3 markers, at 0.25, 0.95 and
    1.65 m plus 0.1 m times the pole's index modulo 3, so no two markers are
    at the same height on neighbouring poles and the points are far from
    coplanar.

    Returns
    -------
    (18, 3) float, m
        Pole by pole, bottom to top (names in :func:`control_point_names`).

    Examples
    --------
    >>> p = control_points_m()
    >>> np.round(np.hypot(p[:, 0], p[:, 1]), 6).tolist() == [1.5] * 18
    True
    """
    pts = []
    for k, az_deg in enumerate(_POLE_AZIMUTHS_DEG):
        az = math.radians(az_deg)
        for h in _POLE_HEIGHTS_M:
            pts.append((_POLE_RADIUS_M * math.cos(az), _POLE_RADIUS_M * math.sin(az), h + 0.1 * (k % 3)))
    return np.array(pts)


def control_point_names() -> tuple[str, ...]:
    """Names of the control points: ``"P00"`` .. ``"P17"``, in the order of :func:`control_points_m`."""
    return tuple(f"P{k:02d}" for k in range(len(_POLE_AZIMUTHS_DEG) * len(_POLE_HEIGHTS_M)))


def circle_rim_points_m(n: int, *, phase_rad: float = 0.0) -> np.ndarray:
    """``n`` points evenly spaced on the inner edge of the throwing circle's rim (z = 0).

    Parameters
    ----------
    n : int
        Number of points, at least 1.
    phase_rad : float, rad
        Azimuth of the first point, counter-clockwise from ``+x``.

    Returns
    -------
    (n, 3) float, m
        On the circle of radius ``CIRCLE_RADIUS_M`` (1.0675 m) about the origin.

    Examples
    --------
    >>> np.round(circle_rim_points_m(4), 4).tolist()[1]
    [0.0, 1.0675, 0.0]
    """
    n = _integer(n, "n")
    if n < 1:
        raise ValueError(f"n: expected at least 1 point, got {n}")
    phase = _number(phase_rad, "phase_rad")
    t = phase + 2.0 * math.pi * np.arange(n) / n
    return np.stack([CIRCLE_RADIUS_M * np.cos(t), CIRCLE_RADIUS_M * np.sin(t), np.zeros(n)], axis=-1)
