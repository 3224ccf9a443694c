"""The settings tree of a run: every tunable of every stage, in one nested structure.

:class:`RunSettings` is the root; each stage has its section, a small frozen
dataclass whose fields carry their units in their names (per second where
the frame rate is known)::

    tracking              method, rounds (vision.multiview.TrackingSettings)
    tracking.template     the template tracker of one camera (vision.TrackerSettings)
    tracking.joint        the joint 3-D tracker (vision.multiview.JointSettings)
    tracking.multiview    cross-check and re-anchoring (vision.multiview.MultiviewSettings)
    tracking.body_check   the body's rigid pairs against the tracks (vision.multiview.BodyCheckSettings)
    tracking.tracklets    completion from marker tracklets (vision.multiview.TrackletSettings)
    registration          scanned frames registered to the camera's reference geometry (vision.RegistrationSettings)
    sync                  the camera time offsets kinodigit sync measures (kinematics.SyncSettings)
    reconstruction        triangulation, outlier views, gap filling
    smoothing             the smoother and its parameters
    body                  this run's overrides of trial.toml's [body]; the release landmark

The tree in force is what ``kinodigit settings TRIAL`` prints (TOML, each
key with its meaning): the defaults, then ``TRIAL/trial.toml``'s
``[settings]`` tables, then the command's own options (``--smoother``,
``--tracker``, ...), then every ``--set section.key=value``.
``out/summary.json`` and ``out/track_summary.json`` record the tree as used.

Functions: :func:`settings_to_dict` / :func:`settings_from_dict` (a nested
dict of plain values, as TOML holds them), :func:`settings_to_toml` (with
each key's description from the section's docstring), and
:func:`apply_overrides` (``"section.key=value"`` strings).
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass, field

import tomli_w

from kinematics import BODY_MODELS, BodyModel, SyncSettings
from vision import RegistrationSettings
from vision.multiview import TrackingSettings

__all__ = [
    "RECONSTRUCTION_SMOOTHERS",
    "BodySettings",
    "ReconstructionSettings",
    "RunSettings",
    "SmoothingSettings",
    "apply_overrides",
    "run_body",
    "settings_diff",
    "settings_from_dict",
    "settings_to_dict",
    "settings_to_toml",
]

RECONSTRUCTION_SMOOTHERS = ("butterworth", "auto", "gram", "spline", "quintic")


def _number(name: str, v, *, low: float = 0.0, strict: bool = True) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or (v <= low if strict else v < low):
        raise ValueError(f"{name}: expected a finite number {'>' if strict else '>='} {low:g}, got {v!r}")


def _integer(name: str, v, *, low: int) -> None:
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise ValueError(f"{name}: expected a whole number >= {low}, got {v!r}")


def _flag(name: str, v) -> None:
    if not isinstance(v, bool):
        raise ValueError(f"{name}: expected true or false, got {v!r}")


@dataclass(frozen=True)
class ReconstructionSettings:
    """Triangulation and gap filling (:func:`kinodigit.reconstruct`).

    Attributes
    ----------
    triangulation : {"robust", "linear"}
        ``robust``: maximum-likelihood refinement with sigma-scaled
        outlier-view rejection; ``linear``: N-view DLT only. Both report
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
    max_gap_s : float, s
        Longest run of missing 3-D samples filled by cubic interpolation
        before smoothing (0: no gap filling); filled samples carry the status
        ``interpolated``. 0.1 s is 10 frames at 100 frames/s.
    """

    triangulation: str = "robust"
    outlier_alpha: float = 1e-3
    default_sigma_px: float = 0.5
    check_sigma: bool = True
    drop_inconsistent: bool = True
    max_gap_s: float = 0.1

    def __post_init__(self):
        if self.triangulation not in ("robust", "linear"):
            raise ValueError(f"triangulation: expected 'robust' or 'linear', got {self.triangulation!r}")
        if isinstance(self.outlier_alpha, bool) or not isinstance(self.outlier_alpha, float) \
                or not 0.0 < self.outlier_alpha < 1.0:
            raise ValueError(f"outlier_alpha: expected a probability between 0 and 1, got {self.outlier_alpha!r}")
        _number("default_sigma_px", self.default_sigma_px)
        _flag("check_sigma", self.check_sigma)
        _flag("drop_inconsistent", self.drop_inconsistent)
        _number("max_gap_s", self.max_gap_s, strict=False)

    def max_gap_frames(self, fps: float) -> int:
        """``max_gap_s`` in whole frames at ``fps`` (rounded to the nearest; 0.1 s at 100 frames/s: 10)."""
        return int(math.floor(self.max_gap_s * fps + 0.5 + 1e-9))


@dataclass(frozen=True)
class SmoothingSettings:
    """The smoother of the 3-D trajectories (or of the 2-D tracks) and its derivatives.

    Attributes
    ----------
    method : {"quintic", "butterworth", "auto", "gram", "spline"}
        ``quintic`` (default): GCV quintic smoothing spline per landmark
        coordinate, the most accurate accelerations on the synthetic
        benchmark (``benchmarks/results/kinematics.md``); ``butterworth``
        at ``cutoff_hz``; ``auto``: Butterworth with a cut-off per landmark
        coordinate by Winter's residual analysis; ``gram``: Savitzky-Golay
        with ``gram_window``, ``gram_polyorder``; ``spline``: GCV cubic
        smoothing spline.
    space : {"3d", "2d"}
        Smooth the 3-D trajectories after triangulation (default) or the
        2-D tracks of each camera before it.
    cutoff_hz : float, Hz
        Cut-off of the zero-lag Butterworth low-pass (``butterworth``),
        after the dual-pass correction: the -3 dB frequency of the whole
        filter.
    filter_order : int
        Order of each pass of the Butterworth filter.
    gram_window, gram_polyorder : int
        Window (samples, odd) and degree of the Gram smoother.
    gcv_gamma : float
        Degree-of-freedom cost of the splines' GCV (1 classic; the default
        1.4 of Kim and Gu 2004 smooths a little more, which on the synthetic
        benchmark cut the CoM acceleration error by a quarter).
    """

    method: str = "quintic"
    space: str = "3d"
    cutoff_hz: float = 10.0
    filter_order: int = 2
    gram_window: int = 11
    gram_polyorder: int = 3
    gcv_gamma: float = 1.4

    def __post_init__(self):
        if self.method not in RECONSTRUCTION_SMOOTHERS:
            raise ValueError(f"method: expected one of {', '.join(RECONSTRUCTION_SMOOTHERS)}, got {self.method!r}")
        if self.space not in ("3d", "2d"):
            raise ValueError(f"space: expected '3d' or '2d', got {self.space!r}")
        _number("cutoff_hz", self.cutoff_hz)
        _integer("filter_order", self.filter_order, low=1)
        if isinstance(self.gram_window, bool) or not isinstance(self.gram_window, int) or self.gram_window < 3 \
                or self.gram_window % 2 == 0:
            raise ValueError(f"gram_window: expected an odd number of samples >= 3, got {self.gram_window!r}")
        if isinstance(self.gram_polyorder, bool) or not isinstance(self.gram_polyorder, int) \
                or not 0 <= self.gram_polyorder < self.gram_window:
            raise ValueError(f"gram_polyorder: expected an integer from 0 to gram_window - 1, got {self.gram_polyorder!r}")
        _number("gcv_gamma", self.gcv_gamma)


@dataclass(frozen=True)
class BodySettings:
    """This run's overrides of ``trial.toml``'s ``[body]`` table, and the landmark whose release is reported.

    Attributes
    ----------
    model : {"deleva", "dempster", "none"}, optional
        The segment table (or no anatomy); empty (the default): as
        ``[body] model`` says (de Leva if it says nothing).
    sex : {"male", "female"}, optional
        Empty (the default): as ``[body] sex`` says (male if it says
        nothing).
    release_landmark : str, optional
        A landmark whose release parameters (frame of peak speed) go into
        the summary, e.g. ``"r_hand"`` for a throw; empty: none.
    """

    model: str = ""
    sex: str = ""
    release_landmark: str = ""

    def __post_init__(self):
        if self.model and self.model not in BODY_MODELS:
            raise ValueError(f"model: expected one of {', '.join(BODY_MODELS)} or empty (the trial's), "
                             f"got {self.model!r}")
        if self.sex not in ("", "male", "female"):
            raise ValueError(f"sex: expected 'male', 'female' or empty (the trial's), got {self.sex!r}")
        if not isinstance(self.release_landmark, str):
            raise ValueError(f"release_landmark: expected a landmark name or empty, got {self.release_landmark!r}")


@dataclass(frozen=True)
class RunSettings:
    """The root of the settings tree: one section per stage (see the module docstring).

    Attributes
    ----------
    tracking : vision.multiview.TrackingSettings
    registration : vision.RegistrationSettings
    sync : kinematics.SyncSettings
    reconstruction : ReconstructionSettings
    smoothing : SmoothingSettings
    body : BodySettings

    Examples
    --------
    >>> s = apply_overrides(RunSettings(), ["smoothing.method=gram", "tracking.template.min_score=0.8"])
    >>> s.smoothing.method, s.tracking.template.min_score, s.tracking.rounds
    ('gram', 0.8, 3)
    """

    tracking: TrackingSettings = field(default_factory=TrackingSettings)
    registration: RegistrationSettings = field(default_factory=RegistrationSettings)
    sync: SyncSettings = field(default_factory=SyncSettings)
    reconstruction: ReconstructionSettings = field(default_factory=ReconstructionSettings)
    smoothing: SmoothingSettings = field(default_factory=SmoothingSettings)
    body: BodySettings = field(default_factory=BodySettings)


def run_body(body: BodyModel, settings: RunSettings) -> BodyModel:
    """The trial's ``[body]`` with the run's ``body.model`` and ``body.sex`` where they are set.

    Examples
    --------
    >>> run_body(BodyModel(sex="female"), RunSettings(body=BodySettings(model="dempster")))
    BodyModel(model='dempster', sex='female', landmarks=())
    """
    model = settings.body.model or body.model
    return BodyModel(model=model, sex=settings.body.sex or body.sex,
                     landmarks=body.landmarks if model != "none" else ())


# --- the tree as plain values ----------------------------------------------------------------------------------

def _is_section(value) -> bool:
    return dataclasses.is_dataclass(value) and not isinstance(value, type)


def settings_to_dict(settings) -> dict:
    """The tree (or one section) as a nested dict of plain values (tuples as lists).

    Examples
    --------
    >>> settings_to_dict(RunSettings())["smoothing"]["method"]
    'quintic'
    """
    if not _is_section(settings):
        raise TypeError(f"settings: expected a settings section (a dataclass), got {type(settings).__name__}")
    out = {}
    for f in dataclasses.fields(settings):
        v = getattr(settings, f.name)
        out[f.name] = settings_to_dict(v) if _is_section(v) else (list(v) if isinstance(v, tuple) else v)
    return out


def settings_diff(settings, base) -> dict:
    """The keys of ``settings`` whose values differ from ``base``'s, as a nested dict (empty sections left out).

    Examples
    --------
    >>> settings_diff(apply_overrides(RunSettings(), ["smoothing.cutoff_hz=6"]), RunSettings())
    {'smoothing': {'cutoff_hz': 6.0}}
    """
    a, b = settings_to_dict(settings), settings_to_dict(base)

    def diff(x, y):
        out = {}
        for k, v in x.items():
            if isinstance(v, dict):
                d = diff(v, y[k])
                if d:
                    out[k] = d
            elif v != y[k]:
                out[k] = v
        return out

    return diff(a, b)


def _coerce(where: str, value, current):
    """``value`` (from TOML or ``--set``) as the type of the field's ``current`` value, or a ValueError."""
    if isinstance(current, bool):
        if isinstance(value, bool):
            return value
    elif isinstance(current, int):
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif isinstance(current, float):
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
    elif isinstance(current, str):
        if isinstance(value, str):
            return value
    elif isinstance(current, tuple):
        if isinstance(value, list | tuple):
            return tuple(value)
    kind = type(current).__name__.replace("str", "string").replace("bool", "true or false").replace("tuple", "list")
    raise ValueError(f"{where}: expected {'a' if kind[0] not in 'aeiou' else 'an'} {kind}, got {value!r}")


def settings_from_dict(data, base=None, *, where: str = ""):
    """A settings tree with the values of a nested dict on top of ``base`` (default: the defaults).

    Parameters
    ----------
    data : dict
        ``{section: {key: value, ...}, ...}``, any subset of the tree (as
        :func:`settings_to_dict` gives, or a TOML ``[settings]`` table).
    base : RunSettings or a section, optional
    where : str
        The prefix of error messages (a file and table).

    Raises
    ------
    ValueError
        An unknown section or key, a value of the wrong type, or one the
        section refuses; the message names the dotted key.

    Examples
    --------
    >>> settings_from_dict({"tracking": {"rounds": 1}}).tracking.rounds
    1
    >>> settings_from_dict({"tracking": {"roundz": 1}})
    Traceback (most recent call last):
    ...
    ValueError: tracking.roundz: unknown setting (expected one of method, rounds, template, joint, multiview, body_check, tracklets)
    """
    base = RunSettings() if base is None else base
    return _merge(base, data, where)


def _merge(section, data, path: str):
    if not isinstance(data, dict):
        raise ValueError(f"{path or 'settings'}: expected a table of settings, got {data!r}")
    names = [f.name for f in dataclasses.fields(section)]
    changes = {}
    for key, value in data.items():
        dotted = f"{path}.{key}" if path else key
        if key not in names:
            raise ValueError(f"{dotted}: unknown setting (expected one of {', '.join(names)})")
        current = getattr(section, key)
        changes[key] = _merge(current, value, dotted) if _is_section(current) else _coerce(dotted, value, current)
    try:
        return dataclasses.replace(section, **changes)
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        key = msg.split(":", 1)[0]
        dotted = f"{path}.{key}" if path and key in names else path
        raise ValueError(f"{dotted}: {msg.split(': ', 1)[1] if key in names else msg}" if dotted else msg) from None


def apply_overrides(settings, assignments, *, where: str = "--set"):
    """The tree with ``"section.key=value"`` assignments applied, in order.

    ``value`` is read as a TOML value (``0.8``, ``true``, ``"gram"``, ``[1, 2]``);
    a bare word that is not TOML is taken as a string (``smoothing.method=gram``).

    Raises
    ------
    ValueError
        A malformed assignment, an unknown key or a bad value; the message
        names the assignment.
    """
    for text in assignments:
        if not isinstance(text, str) or "=" not in text:
            raise ValueError(f"{where} {text!r}: expected section.key=value (e.g. tracking.template.min_score=0.8)")
        key, raw = (part.strip() for part in text.split("=", 1))
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*", key):
            raise ValueError(f"{where} {text!r}: expected section.key=value (e.g. tracking.template.min_score=0.8)")
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        nested: dict = {}
        node = nested
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
        try:
            settings = _merge(settings, nested, "")
        except ValueError as exc:
            raise ValueError(f"{where} {text}: {exc}") from None
    return settings


# --- the tree as TOML, with each key's meaning ----------------------------------------------------------------

def _field_docs(cls) -> dict[str, str]:
    """``{field: first sentence}`` from a section's numpydoc ``Attributes``/``Parameters``."""
    doc = cls.__doc__ or ""
    m = re.search(r"\n\s*(Attributes|Parameters)\n\s*-+\n(.*?)(\n\s*(Examples|Notes|Raises|Returns)\n\s*-+|\Z)", doc, re.S)
    if not m:
        return {}
    out: dict[str, str] = {}
    lines = m.group(2).splitlines()
    indent = None
    current: list[str] = []
    text: list[str] = []
    for line in lines + [""]:
        stripped = line.strip()
        if stripped and (indent is None or len(line) - len(line.lstrip()) <= indent) and not line.startswith(" " * 8):
            for name in current:
                out[name] = " ".join(text)
            head = stripped.split(" : ")
            current = [n.strip() for n in head[0].split(",")]
            unit = head[1] if len(head) > 1 else ""
            text = [f"({unit})"] if unit else []
            indent = len(line) - len(line.lstrip())
        elif stripped:
            text.append(stripped)
    for name in current:
        out[name] = " ".join(text)
    def plain(text: str) -> str:  # the docstring's markup, for a TOML comment
        text = re.sub(r":(func|mod|class|data|attr|meth):`~?([^`]+)`", r"\2", text)
        return re.sub(r"\s+", " ", text.replace("``", "")).strip()

    return {k: plain(v) for k, v in out.items()}


def settings_to_toml(settings, *, comments: bool = True) -> str:
    """The tree as TOML text: one table per section (``[tracking.template]``), each key with its meaning.

    The text reads back to the same tree with :func:`settings_from_dict`
    (under a ``[settings]`` table in ``trial.toml``, or as a file of its own).

    Examples
    --------
    >>> text = settings_to_toml(RunSettings())
    >>> "[smoothing]" in text and 'method = "quintic"' in text
    True
    >>> settings_from_dict(tomllib.loads(text)) == RunSettings()
    True
    """
    lines: list[str] = []

    def section(obj, path: str) -> None:
        docs = _field_docs(type(obj)) if comments else {}
        plain = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if not _is_section(getattr(obj, f.name))}
        if plain:
            lines.append(f"[{path}]")
            for key, value in plain.items():
                text = tomli_w.dumps({key: list(value) if isinstance(value, tuple) else value}).strip()
                note = docs.get(key, "")
                if note:
                    note = note if len(note) <= 160 else note[:157].rsplit(" ", 1)[0] + " ..."
                    lines.append(f"{text}  # {note}")
                else:
                    lines.append(text)
            lines.append("")
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if _is_section(v):
                section(v, f"{path}.{f.name}" if path else f.name)

    section(settings, "")
    return "\n".join(lines).rstrip("\n") + "\n"
