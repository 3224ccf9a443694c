"""The body model: its landmarks, a trial's names for them, segment tables, centres of mass, rigid pairs.

Everything kinodigit knows about anatomy is here, once:

* :data:`MODEL_LANDMARKS`, the 23 landmarks of the body model
  (``docs/landmarks.md``), which the synthetic athlete renders;
* :class:`BodyModel`, what ``trial.toml``'s ``[body]`` table says about the
  subject: the segment table (``"deleva"``, ``"dempster"``, or ``"none"`` for
  a subject that is not a person), the sex, and the trial's own name for each
  model landmark it names differently (``[body.landmarks]``);
* :func:`map_body`, the model resolved against a trial's landmark list
  (:class:`BodyMap`): the segment table in the trial's names, what is missing
  for it and the lines of ``[body.landmarks]`` that would add it, the rigid
  pairs in the trial's indices, the joint angles;
* the body-segment tables (de Leva 1996, Dempster via Winter) and the
  segment and whole-body centres of mass;
* :data:`RIGID_PAIRS`, the landmark pairs on one rigid segment, with the
  largest distance a body allows (:data:`RIGID_MAX_LENGTH_M`), and
  :func:`rigid_tolerance_m`, the one rule for how far a measured distance
  between two such landmarks may stray (:data:`RIGID_SLACK_M`).

The default table (``kinematics/data/deleva1996.csv``) is de Leva's (1996)
adjusted Zatsiorsky-Seluyanov parameters for the 14-segment model whose
endpoints are the model's landmarks:

* ``head``: ``head_vertex`` -> ``cervicale`` (VERT-CERV)
* ``trunk``: ``cervicale`` -> MIDH = ``r_hip+l_hip`` (CERV-MIDH)
* ``r_upper_arm``, ``l_upper_arm``: shoulder -> elbow (SJC-EJC)
* ``r_forearm``, ``l_forearm``: elbow -> wrist (EJC-WJC)
* ``r_hand``, ``l_hand``: wrist -> hand (WJC-MET3)
* ``r_thigh``, ``l_thigh``: hip -> knee (HJC-KJC)
* ``r_shank``, ``l_shank``: knee -> ankle (KJC-AJC)
* ``r_foot``, ``l_foot``: heel -> toe (HEEL-TTIP)

``model="dempster"`` loads Dempster's (1955) parameters as tabulated by
Winter (``kinematics/data/dempster_winter.csv``, 13 segments with one
trunk-head-neck segment from mid-hip to mid-shoulder; its comment lines give
the landmark used for each of Dempster's endpoints). Methods and both tables:
``docs/kinematics.md``.

Source: de Leva P (1996), Adjustments to Zatsiorsky-Seluyanov's segment
inertia parameters, J Biomech 29(9):1223-1230 (adjusted parameters); transcribed from the
BMClab/BMC course repository (CC BY 4.0).

The centre of mass of a segment is ``X_origin + c (X_other - X_origin)``
(de Leva's definition: ``c`` is measured from the origin endpoint as a
fraction of the segment length), and the body's is the mass-weighted mean of
the segments'. Both are fixed *linear* maps of the landmark positions, so the
same functions applied to landmark velocities or accelerations return the
centre-of-mass velocity or acceleration; with finite differences this holds
sample by sample (``body_com(central_difference(x)) ==
central_difference(body_com(x))`` up to rounding).

Heel to toe is not a rigid pair: the toe tip lies beyond the
metatarsophalangeal joint, which bends by tens of degrees at push-off. In
the synthetic athlete, whose foot turns about the ball, the heel-toe distance
changes by 1.4 and 4.1 % (left, right) over the default trial, while every
pair of :data:`RIGID_PAIRS` keeps its length exactly (``docs/landmarks.md``).
"""

from __future__ import annotations

import csv
import io
import math
import numbers
import os
import difflib
import re
from dataclasses import dataclass, field
from importlib import resources
from typing import Mapping

import numpy as np

__all__ = [
    "BODY_MODELS",
    "JOINT_ANGLES",
    "MODEL_LANDMARKS",
    "RIGID_MAX_LENGTH_M",
    "RIGID_PAIRS",
    "RIGID_SLACK_M",
    "BodyMap",
    "BodyModel",
    "Segment",
    "SegmentTable",
    "SEGMENT_MODELS",
    "body_com",
    "com_weights",
    "load_segment_table",
    "map_body",
    "rigid_length_spread",
    "rigid_tolerance_m",
    "segment_com",
]

SEGMENT_MODELS = {"deleva": "deleva1996.csv", "dempster": "dempster_winter.csv"}

#: Values of ``[body] model``: a segment table, or ``"none"`` for a subject that is not a person.
BODY_MODELS = (*SEGMENT_MODELS, "none")

#: The body model's landmarks (``docs/landmarks.md``), in the synthetic athlete's order.
MODEL_LANDMARKS = (
    "head_vertex", "chin", "cervicale", "suprasternale", "navel",
    "r_shoulder", "l_shoulder", "r_elbow", "l_elbow", "r_wrist", "l_wrist", "r_hand", "l_hand",
    "r_hip", "l_hip", "r_knee", "l_knee", "r_ankle", "l_ankle", "r_heel", "l_heel", "r_toe", "l_toe",
)

#: Landmark pairs on one rigid segment, named: the two ends of a long bone (upper arm, forearm,
#: thigh, shank), wrist and hand (the hand as one segment), ankle and heel (the rear foot), the
#: head's two points, the hip joint centres (pelvis), the shoulders and the suprasternale (the
#: shoulder girdle, through the clavicles), and the cervicale, suprasternale and navel (the thorax).
#: Pairs that a joint bends (elbow to hand, heel to toe, head to neck) are not listed.
RIGID_PAIRS = (
    ("head", "head_vertex", "chin"),
    ("r_upper_arm", "r_shoulder", "r_elbow"), ("l_upper_arm", "l_shoulder", "l_elbow"),
    ("r_forearm", "r_elbow", "r_wrist"), ("l_forearm", "l_elbow", "l_wrist"),
    ("r_hand", "r_wrist", "r_hand"), ("l_hand", "l_wrist", "l_hand"),
    ("r_thigh", "r_hip", "r_knee"), ("l_thigh", "l_hip", "l_knee"),
    ("r_shank", "r_knee", "r_ankle"), ("l_shank", "l_knee", "l_ankle"),
    ("r_rearfoot", "r_ankle", "r_heel"), ("l_rearfoot", "l_ankle", "l_heel"),
    ("pelvis", "r_hip", "l_hip"),
    ("shoulders", "r_shoulder", "l_shoulder"),
    ("r_clavicle", "suprasternale", "r_shoulder"), ("l_clavicle", "suprasternale", "l_shoulder"),
    ("upper_thorax", "cervicale", "suprasternale"), ("front_trunk", "suprasternale", "navel"),
    ("back_trunk", "cervicale", "navel"),
)

#: The largest distance (m) a body allows between the two landmarks of each rigid pair: the
#: segment's length as a fraction of standing height (Drillis & Contini 1966, as tabled in Winter
#: 2009, Fig. 4.1; the trunk pairs from the heights of the shoulder, the suprasternale and the navel)
#: for a 2.10 m athlete, times 1.25 for markers placed off the joint centres and for soft tissue.
RIGID_MAX_LENGTH_M = {
    "head": 0.34,  # head height 0.130 H
    "r_upper_arm": 0.49, "l_upper_arm": 0.49,  # upper arm 0.186 H
    "r_forearm": 0.38, "l_forearm": 0.38,  # forearm 0.146 H
    "r_hand": 0.28, "l_hand": 0.28,  # hand 0.108 H (to the fingertip)
    "r_thigh": 0.64, "l_thigh": 0.64,  # thigh 0.245 H
    "r_shank": 0.65, "l_shank": 0.65,  # shank 0.246 H
    "r_rearfoot": 0.40, "l_rearfoot": 0.40,  # foot length 0.152 H
    "pelvis": 0.50,  # hip width 0.191 H
    "shoulders": 0.68,  # shoulder width 0.259 H
    "r_clavicle": 0.34, "l_clavicle": 0.34,  # half of it
    "upper_thorax": 0.34,  # chest depth, less than half the shoulder width
    "front_trunk": 0.66, "back_trunk": 0.74,  # 0.25 H and 0.28 H of trunk
}

#: How far the distance between the two landmarks of a rigid pair may stray from the pair's length beyond
#: what its measurement's own spread explains, m: skin markers move over the bone (soft-tissue artefact
#: of 1-2 cm on the limbs; Leardini et al. 2005, Gait Posture 21:212-225), and joint centres judged by
#: eye wander as much. A physical bound, not a tuned one: :func:`rigid_tolerance_m` adds it to three
#: robust spreads of the measured distances.
RIGID_SLACK_M = 0.02


def rigid_length_spread(distances_m, *, length_m=None) -> tuple[float, float]:
    """A rigid pair's length and the robust spread of its measured distances: ``(length_m, spread_m)``.

    ``length_m`` is the median of the finite ``distances_m`` (unless given;
    NaN when there are none), ``spread_m`` the robust standard deviation
    (1.4826 MAD about the length) of the distances within half the length
    of it: a rigid segment that seems to change by half its length is a
    wrong track, not a spread (0 when there are none).

    Examples
    --------
    >>> L, sd = rigid_length_spread([0.29, 0.30, 0.31, 0.30, 0.95])  # one wrong track does not widen it
    >>> round(L, 3), round(sd, 4)
    (0.3, 0.0074)
    """
    d = np.asarray(distances_m, dtype=float).ravel()
    d = d[np.isfinite(d)]
    if length_m is None:
        if d.size == 0:
            return math.nan, 0.0
        length_m = float(np.median(d))
    near = d[np.abs(d - length_m) < 0.5 * length_m]
    return float(length_m), (1.4826 * float(np.median(np.abs(near - length_m))) if near.size else 0.0)


def rigid_tolerance_m(distances_m, *, length_m=None, sigma_m=0.0):
    """The one rule for how far a rigid pair's distance may stray from its length: ``(length_m, tol_m)``.

    ``tol_m = 3 sqrt(spread^2 + sigma_m^2) + RIGID_SLACK_M`` with ``length_m``
    and ``spread`` from :func:`rigid_length_spread` and ``sigma_m`` the
    distance's own propagated uncertainty where known (a number, or an
    array: then ``tol_m`` is one per value). Every stage that tests rigid
    pairs uses it: the trackers, the tracklet naming, the body check and
    the segment-length check.

    Examples
    --------
    >>> rigid_tolerance_m([0.30, 0.30, 0.30])
    (0.3, 0.02)
    >>> L, tol = rigid_tolerance_m([0.29, 0.30, 0.31, 0.30, 0.95])
    >>> round(L, 3), round(tol, 4)
    (0.3, 0.0422)
    """
    length, spread = rigid_length_spread(distances_m, length_m=length_m)
    tol = 3.0 * np.hypot(spread, np.asarray(sigma_m, dtype=float)) + RIGID_SLACK_M
    return length, (float(tol) if tol.ndim == 0 else tol)


#: Joint angles (180 degrees = straight) computed where a trial has their landmarks:
#: (column of ``kinematics.csv``, proximal landmark, vertex, distal landmark), in model names.
JOINT_ANGLES = (
    ("r_elbow_deg", "r_shoulder", "r_elbow", "r_wrist"),
    ("l_elbow_deg", "l_shoulder", "l_elbow", "l_wrist"),
    ("r_knee_deg", "r_hip", "r_knee", "r_ankle"),
    ("l_knee_deg", "l_hip", "l_knee", "l_ankle"),
)

_COLUMNS = (
    "segment",
    "origin",
    "other",
    "mass_fraction_male",
    "com_fraction_male",
    "mass_fraction_female",
    "com_fraction_female",
    "source",
)
_SEXES = ("male", "female")


def _endpoint(value, name: str) -> tuple[str, ...]:
    if isinstance(value, str):
        parts = tuple(p.strip() for p in value.split("+"))
    else:
        parts = tuple(value)
    if not parts or not all(isinstance(p, str) and p for p in parts):
        raise ValueError(
            f"{name}: expected a landmark name, 'a+b' or a non-empty tuple of names, got {value!r}"
        )
    return parts


@dataclass(frozen=True)
class Segment:
    """One body segment: its two endpoints, mass fraction and centre-of-mass fraction.

    Parameters
    ----------
    name : str
        Segment name, e.g. ``"r_thigh"``.
    origin, other : tuple of str
        The endpoints, each the mean of the landmarks named (one name for a
        landmark, two for a midpoint such as ``("r_hip", "l_hip")``). A string
        ``"a+b"`` is accepted and split.
    mass_fraction : float
        Segment mass / body mass, in (0, 1].
    com_fraction : float
        Distance of the centre of mass from ``origin`` as a fraction of the
        ``origin``-``other`` distance.
    source : str
        Where the numbers come from.

    Examples
    --------
    >>> Segment("trunk", "cervicale", "r_hip+l_hip", 0.4346, 0.5138).other
    ('r_hip', 'l_hip')
    """

    name: str
    origin: tuple[str, ...]
    other: tuple[str, ...]
    mass_fraction: float
    com_fraction: float
    source: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise TypeError(f"name: expected a non-empty str, got {self.name!r}")
        object.__setattr__(self, "origin", _endpoint(self.origin, "origin"))
        object.__setattr__(self, "other", _endpoint(self.other, "other"))
        for attr in ("mass_fraction", "com_fraction"):
            value = getattr(self, attr)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise ValueError(f"{attr}: expected a finite number for segment {self.name!r}, got {value!r}")
            object.__setattr__(self, attr, float(value))
        if not 0.0 < self.mass_fraction <= 1.0:
            raise ValueError(
                f"mass_fraction: expected a fraction in (0, 1] for segment {self.name!r}, got {self.mass_fraction}"
            )
        if not isinstance(self.source, str):
            raise TypeError(f"source: expected a str, got {type(self.source).__name__}")

    @property
    def landmarks(self) -> tuple[str, ...]:
        """The landmark names this segment needs (origin first, no repeats)."""
        return tuple(dict.fromkeys(self.origin + self.other))


@dataclass(frozen=True)
class SegmentTable:
    """An ordered set of :class:`Segment` records for one sex.

    Parameters
    ----------
    segments : tuple of Segment
        The segments, in order (the ``S`` axis of :func:`segment_com`).
    sex : str
        ``"male"`` or ``"female"`` for the published tables; free text
        otherwise.
    source : str
        Citation of the table.

    Examples
    --------
    >>> table = load_segment_table(sex="male")
    >>> len(table), table.names[:2], round(table.total_mass_fraction, 12)
    (14, ('head', 'trunk'), 1.0)
    """

    segments: tuple[Segment, ...]
    sex: str = ""
    source: str = ""

    def __post_init__(self):
        segs = tuple(self.segments)
        if not segs or not all(isinstance(s, Segment) for s in segs):
            raise TypeError("segments: expected a non-empty sequence of Segment records")
        names = [s.name for s in segs]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"segments: expected unique segment names, got duplicates {dupes}")
        object.__setattr__(self, "segments", segs)

    def __len__(self) -> int:
        return len(self.segments)

    def __iter__(self):
        return iter(self.segments)

    def __getitem__(self, key: int | str) -> Segment:
        if isinstance(key, str):
            for s in self.segments:
                if s.name == key:
                    return s
            raise KeyError(key)
        return self.segments[key]

    @property
    def names(self) -> tuple[str, ...]:
        """Segment names, in table order."""
        return tuple(s.name for s in self.segments)

    @property
    def mass_fractions(self) -> np.ndarray:
        """(S,) float: segment mass / body mass."""
        return np.array([s.mass_fraction for s in self.segments])

    @property
    def com_fractions(self) -> np.ndarray:
        """(S,) float: centre-of-mass position from the origin, fraction of segment length."""
        return np.array([s.com_fraction for s in self.segments])

    @property
    def total_mass_fraction(self) -> float:
        """Sum of the mass fractions (1 for a whole-body table, up to rounding)."""
        return float(math.fsum(s.mass_fraction for s in self.segments))

    @property
    def landmarks(self) -> tuple[str, ...]:
        """Every landmark name the table needs, in order of first use."""
        return tuple(dict.fromkeys(n for s in self.segments for n in s.landmarks))

    def with_landmark_names(self, mapping: Mapping[str, str]) -> "SegmentTable":
        """A copy whose endpoints use a trial's own landmark names.

        Parameters
        ----------
        mapping : mapping of str to str
            Table landmark name -> trial landmark name; names not in the
            mapping are kept.

        Examples
        --------
        >>> t = load_segment_table(sex="female").with_landmark_names({"r_toe": "RTOE"})
        >>> t["r_foot"].other
        ('RTOE',)
        """
        if not isinstance(mapping, Mapping):
            raise TypeError(f"mapping: expected a mapping of landmark names, got {type(mapping).__name__}")

        def ren(names: tuple[str, ...]) -> tuple[str, ...]:
            return tuple(mapping.get(n, n) for n in names)

        segs = tuple(
            Segment(s.name, ren(s.origin), ren(s.other), s.mass_fraction, s.com_fraction, s.source)
            for s in self.segments
        )
        return SegmentTable(segs, self.sex, self.source)


def _read_table_text(path, model: str = "deleva") -> tuple[str, str]:
    if path is None:
        if model not in SEGMENT_MODELS:
            raise ValueError(f"model: expected one of {sorted(SEGMENT_MODELS)}, got {model!r}")
        name = SEGMENT_MODELS[model]
        ref = resources.files(__package__).joinpath("data", name)
        return ref.read_text(encoding="utf-8"), f"kinematics/data/{name}"
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path: expected a str or os.PathLike, got {type(path).__name__}")
    with open(path, encoding="utf-8") as fh:
        return fh.read(), os.fspath(path)


def load_segment_table(*, sex: str, path=None, model: str = "deleva") -> SegmentTable:
    """Read a body-segment table: de Leva (1996) by default, or Dempster (via Winter).

    Parameters
    ----------
    sex : {"male", "female"}
        Which columns to use. No default: the values differ by sex (not for
        Dempster's table, whose two columns are equal).
    model : {"deleva", "dempster"}
        The packaged table: de Leva's (1996) adjustment of Zatsiorsky-
        Seluyanov's parameters (14 segments, ``deleva1996.csv``) or
        Dempster's (1955) as tabulated by Winter (13 segments, one
        trunk-head-neck segment from mid-hip to mid-shoulder,
        ``dempster_winter.csv``; its comment lines say which landmark stands
        for each of Dempster's endpoints). Ignored when ``path`` is given.
    path : str or os.PathLike, optional
        A CSV in the same format as ``kinematics/data/deleva1996.csv``
        (``#`` comment lines, then the header ``segment, origin, other,
        mass_fraction_male, com_fraction_male, mass_fraction_female,
        com_fraction_female, source``). Default: the packaged de Leva table.

    Returns
    -------
    SegmentTable
        14 segments for the default table, in file order. The published
        mass fractions are kept as published: they sum to 1.0000 (male) and
        0.9999 (female, rounding); :func:`body_com` divides by the sum.

    Examples
    --------
    >>> t = load_segment_table(sex="male")
    >>> s = t["r_thigh"]
    >>> s.origin, s.other, s.mass_fraction, s.com_fraction
    (('r_hip',), ('r_knee',), 0.1416, 0.4095)
    """
    if sex not in _SEXES:
        raise ValueError(f"sex: expected 'male' or 'female', got {sex!r}")
    text, where = _read_table_text(path, model)
    comments = [ln[1:].strip() for ln in text.splitlines() if ln.startswith("#")]
    body = io.StringIO("".join(ln + "\n" for ln in text.splitlines() if ln.strip() and not ln.startswith("#")))
    reader = csv.reader(body)
    header = tuple(next(reader, ()))
    if header != _COLUMNS:
        raise ValueError(f"path: {where}: expected the header {','.join(_COLUMNS)}, got {','.join(header)!r}")
    segs = []
    for lineno, row in enumerate(reader, start=2):
        if len(row) != len(_COLUMNS):
            raise ValueError(f"path: {where}: data row {lineno}: expected {len(_COLUMNS)} fields, got {len(row)}")
        rec = dict(zip(_COLUMNS, row))
        try:
            mass = float(rec[f"mass_fraction_{sex}"])
            com = float(rec[f"com_fraction_{sex}"])
        except ValueError:
            raise ValueError(f"path: {where}: data row {lineno}: fractions must be numbers, got {row}") from None
        segs.append(Segment(rec["segment"], rec["origin"], rec["other"], mass, com, rec["source"]))
    citations = [c for c in comments if "format_version" not in c]
    source = citations[0] if citations else where
    return SegmentTable(tuple(segs), sex, source)


def _endpoint_indices(landmarks, table: SegmentTable, k: int) -> list[tuple[list[int], list[int]]]:
    if not isinstance(table, SegmentTable):
        raise TypeError(f"table: expected a SegmentTable, got {type(table).__name__}")
    try:
        if isinstance(landmarks, str):
            raise TypeError
        landmarks = [str(n) if isinstance(n, np.str_) else n for n in landmarks]
    except TypeError:
        raise TypeError(
            f"landmarks: expected a sequence of landmark names (str), got {type(landmarks).__name__}"
        ) from None
    if not all(isinstance(n, str) for n in landmarks):
        raise TypeError("landmarks: expected a sequence of landmark names (str), got a non-str item")
    if len(landmarks) != k:
        raise ValueError(
            f"landmarks: expected {k} names, one per landmark of points_m (axis -2), got {len(landmarks)}"
        )
    dupes = sorted({n for n in landmarks if landmarks.count(n) > 1})
    if dupes:
        raise ValueError(f"landmarks: expected unique names, got duplicates {dupes}")
    index = {n: i for i, n in enumerate(landmarks)}
    missing = [n for n in table.landmarks if n not in index]
    if missing:
        raise ValueError(
            f"landmarks: the segment table needs landmark(s) {missing}, which are not among the "
            f"{k} given names"
        )
    return [([index[n] for n in s.origin], [index[n] for n in s.other]) for s in table.segments]


def _check_points_m(points_m) -> np.ndarray:
    arr = np.asarray(points_m)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"points_m: expected real numbers, got an array of dtype {arr.dtype}")
    if arr.ndim < 2 or arr.shape[-1] != 3:
        raise ValueError(f"points_m: expected an array of shape (T, K, 3) (or (..., K, 3)), got shape {arr.shape}")
    return arr.astype(float, copy=False)


def segment_com(points_m, landmarks, table: SegmentTable) -> np.ndarray:
    """Centre of mass of every segment: ``X_origin + c (X_other - X_origin)``.

    Parameters
    ----------
    points_m : (T, K, 3) float, m
        Landmark positions (any leading shape ``(..., K, 3)``). Also accepts
        velocities (m/s) or accelerations (m/s²): the map is linear, so the
        result is then the segment CoM velocity or acceleration.
    landmarks : sequence of str, length K
        The names of the ``K`` landmarks, in the order of axis -2.
    table : SegmentTable
        The segments, e.g. ``load_segment_table(sex="male")``.

    Returns
    -------
    (T, S, 3) float, m
        The ``S = len(table)`` segment centres of mass, in table order; NaN
        where an endpoint landmark is NaN.

    Raises
    ------
    ValueError
        Landmarks the table needs are not in ``landmarks`` (they are named),
        or the shapes disagree.

    Examples
    --------
    >>> table = SegmentTable((Segment("shank", "knee", "ankle", 1.0, 0.4395),))
    >>> pts = np.array([[[0.0, 0.0, 0.5], [0.0, 0.0, 0.1]]])  # knee, ankle
    >>> segment_com(pts, ["knee", "ankle"], table).round(6).tolist()
    [[[0.0, 0.0, 0.3242]]]
    """
    pts = _check_points_m(points_m)
    idx = _endpoint_indices(landmarks, table, pts.shape[-2])
    c = table.com_fractions
    out = np.empty(pts.shape[:-2] + (len(table), 3))
    for s, (io_, ix) in enumerate(idx):
        origin = pts[..., io_[0], :] if len(io_) == 1 else pts[..., io_, :].mean(axis=-2)
        other = pts[..., ix[0], :] if len(ix) == 1 else pts[..., ix, :].mean(axis=-2)
        out[..., s, :] = origin + c[s] * (other - origin)
    return out


def body_com(points_m, landmarks, table: SegmentTable) -> np.ndarray:
    """Whole-body centre of mass: the mass-weighted mean of the segment CoMs.

    ``sum_s m_s X_s / sum_s m_s``, with ``m_s`` the table's mass fractions
    (dividing by their sum makes the result a true weighted mean even when
    the published fractions sum to 0.9999).

    Parameters
    ----------
    points_m : (T, K, 3) float, m
        Landmark positions (any leading shape ``(..., K, 3)``). Applied to
        landmark velocities (m/s) or accelerations (m/s²) it returns the CoM
        velocity or acceleration, since the map is linear.
    landmarks : sequence of str, length K
        The names of the ``K`` landmarks, in the order of axis -2.
    table : SegmentTable

    Returns
    -------
    (T, 3) float, m
        NaN at every frame where any landmark the table needs is NaN.
        Landmarks the table does not use (e.g. ``chin``) have no effect.

    Examples
    --------
    >>> table = SegmentTable((Segment("a", "p", "q", 0.25, 0.5), Segment("b", "q", "r", 0.75, 0.0)))
    >>> pts = np.array([[0.0, 0, 0], [2.0, 0, 0], [9.0, 0, 0]])  # p, q, r
    >>> body_com(pts, ["p", "q", "r"], table).tolist()  # 0.25 * 1 + 0.75 * 2
    [1.75, 0.0, 0.0]
    """
    com = segment_com(points_m, landmarks, table)
    m = table.mass_fractions
    return np.tensordot(com, m / m.sum(), axes=([-2], [0]))


def com_weights(landmarks, table: SegmentTable) -> np.ndarray:
    """Weights ``w`` (K,) with ``body_com(X) = sum_k w_k X_k``: the body CoM as a linear map.

    They sum to 1; landmarks the table does not use get 0. With independent
    landmark errors of covariance ``Sigma_k`` the CoM covariance is
    ``sum_k w_k^2 Sigma_k``.

    Examples
    --------
    >>> table = SegmentTable((Segment("a", "p", "q", 0.25, 0.5), Segment("b", "q", "r", 0.75, 0.0)))
    >>> com_weights(["p", "q", "r"], table).tolist()
    [0.125, 0.875, 0.0]
    """
    names = list(landmarks) if not isinstance(landmarks, str) else landmarks
    idx = _endpoint_indices(names, table, len(names))
    m = table.mass_fractions / table.mass_fractions.sum()
    w = np.zeros(len(names))
    for s, (io_, ix) in enumerate(idx):
        c = table.com_fractions[s]
        for i in io_:
            w[i] += m[s] * (1.0 - c) / len(io_)
        for i in ix:
            w[i] += m[s] * c / len(ix)
    return w


# --- the subject of a trial and the trial's names for the model's landmarks --------------------------------

_SIDE_WORDS = {"r": "r", "l": "l", "right": "r", "left": "l", "rt": "r", "lt": "l"}

#: Other names labs give the model's landmarks (lower case, letters and digits only; ``{s}`` is the
#: side, ``r`` or ``l``): Plug-in Gait, Qualisys, OpenPose/COCO and plain-English spellings. Used only
#: to suggest ``[body.landmarks]`` lines, never to map anything unasked.
_SYNONYMS = {
    "head_vertex": ("headvertex", "vertex", "vert", "head", "headtop", "tophead", "top", "crown", "htop"),
    "chin": ("chin", "menton", "jaw"),
    "cervicale": ("cervicale", "c7", "neck", "cerv", "nape"),
    "suprasternale": ("suprasternale", "supr", "sternum", "clav", "jugular", "jugularnotch", "sternalnotch"),
    "navel": ("navel", "omph", "umbilicus", "belly", "umb"),
    "shoulder": ("{s}shoulder", "{s}sho", "{s}sjc", "{s}shoulderjc", "{s}acromion"),
    "elbow": ("{s}elbow", "{s}elb", "{s}ejc", "{s}elbowjc"),
    "wrist": ("{s}wrist", "{s}wri", "{s}wjc", "{s}wristjc"),
    "hand": ("{s}hand", "{s}fin", "{s}met3", "{s}mcp3", "{s}knuckle"),
    "hip": ("{s}hip", "{s}hjc", "{s}hipjc"),
    "knee": ("{s}knee", "{s}kne", "{s}kjc", "{s}kneejc"),
    "ankle": ("{s}ankle", "{s}ank", "{s}ajc", "{s}anklejc", "{s}malleolus"),
    "heel": ("{s}heel", "{s}hee", "{s}calcaneus", "{s}cal"),
    "toe": ("{s}toe", "{s}ttip", "{s}toetip", "{s}bigtoe"),
}


def _synonyms(model_name: str) -> set[str]:
    side, _, part = model_name.partition("_")
    if side in ("r", "l") and part in _SYNONYMS:
        return {v.format(s=side) for v in _SYNONYMS[part]}
    return set(_SYNONYMS.get(model_name, (model_name.replace("_", ""),)))


def _spellings(trial_name: str) -> set[str]:
    """A trial's landmark name in the forms :data:`_SYNONYMS` uses: ``RShoulder``, ``shoulder_R`` -> ``rshoulder``."""
    tokens = [t.lower() for t in re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|\d+", trial_name)]
    if not tokens:
        return set()
    out = {"".join(tokens)}
    if tokens[0] in _SIDE_WORDS:
        out.add(_SIDE_WORDS[tokens[0]] + "".join(tokens[1:]))
    if tokens[-1] in _SIDE_WORDS and len(tokens) > 1:
        out.add(_SIDE_WORDS[tokens[-1]] + "".join(tokens[:-1]))
    return out


def _check_name(value, what: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"{what}: expected a non-empty landmark name, got {value!r}")
    return value.strip()


@dataclass(frozen=True)
class BodyModel:
    """Who was filmed, as ``trial.toml``'s ``[body]`` table says.

    Parameters
    ----------
    model : {"deleva", "dempster", "none"}
        The body-segment table (:data:`SEGMENT_MODELS`), or ``"none"``: the
        subject is not a person (an animal, an implement, a ball), and no
        anatomy is assumed anywhere (no centre of mass, no rigid pairs, no
        joint angles).
    sex : {"male", "female"}
        Which columns of the table (Dempster's two are equal).
    landmarks : mapping of str to str, or tuple of (str, str)
        Model landmark name (:data:`MODEL_LANDMARKS`) -> the trial's name for
        it, for the landmarks the trial names differently. Model names the
        trial uses as they are need no entry. Kept as a tuple of pairs.

    Raises
    ------
    ValueError
        An unknown model or sex, a key that is not a model landmark, a name
        given twice, or a mapping with ``model="none"``.

    Examples
    --------
    >>> BodyModel(landmarks={"head_vertex": "vertex"}).landmarks
    (('head_vertex', 'vertex'),)
    >>> BodyModel(model="giraffe")
    Traceback (most recent call last):
    ...
    ValueError: model: expected one of deleva, dempster, none, got 'giraffe'
    """

    model: str = "deleva"
    sex: str = "male"
    landmarks: tuple[tuple[str, str], ...] = field(default=())

    def __post_init__(self):
        if self.model not in BODY_MODELS:
            raise ValueError(f"model: expected one of {', '.join(BODY_MODELS)}, got {self.model!r}")
        if self.sex not in _SEXES:
            raise ValueError(f"sex: expected 'male' or 'female', got {self.sex!r}")
        pairs = self.landmarks
        if isinstance(pairs, Mapping):
            pairs = tuple(pairs.items())
        try:
            pairs = tuple((k, v) for k, v in pairs)
        except (TypeError, ValueError):
            raise TypeError(f"landmarks: expected a mapping of model landmark names to the trial's names, "
                            f"got {self.landmarks!r}") from None
        seen_keys, seen_values = set(), {}
        for key, value in pairs:
            if key not in MODEL_LANDMARKS:
                close = difflib.get_close_matches(str(key), MODEL_LANDMARKS, n=1)
                hint = f"; did you mean {close[0]}?" if close else ""
                raise ValueError(f"landmarks: {key!r} is not a landmark of the body model (expected one of "
                                 f"{', '.join(MODEL_LANDMARKS)}{hint})")
            value = _check_name(value, f"landmarks: {key}")
            if key in seen_keys:
                raise ValueError(f"landmarks: {key} is given twice")
            if value in seen_values:
                raise ValueError(f"landmarks: {seen_values[value]} and {key} both map to {value!r} "
                                 "(expected one model landmark per trial landmark)")
            seen_keys.add(key)
            seen_values[value] = key
        if pairs and self.model == "none":
            raise ValueError('landmarks: model = "none" assumes no anatomy, so it takes no landmark mapping '
                             "(remove the [body.landmarks] lines or name a segment table)")
        object.__setattr__(self, "landmarks", tuple((k, v.strip()) for k, v in pairs))

    @property
    def mapping(self) -> dict[str, str]:
        """Model landmark name -> trial name, for the names given (a new dict)."""
        return dict(self.landmarks)


@dataclass(frozen=True)
class BodyMap:
    """A :class:`BodyModel` resolved against a trial's landmark list (made by :func:`map_body`).

    Attributes
    ----------
    body : BodyModel
    landmarks : tuple of str
        The trial's landmark names (the ``K`` axis).
    index : dict of str to int
        Model landmark name -> its index in ``landmarks``, for the model
        landmarks the trial has (empty for ``model="none"``).
    table : SegmentTable or None
        The segment table in the trial's names; None for ``model="none"`` or
        when a landmark it needs is missing.
    missing : tuple of str
        Model landmarks the segment table needs that the trial lacks.
    suggestions : tuple of str
        For each of ``missing``, the ``[body.landmarks]`` line that would
        add it: ``head_vertex = "vertex"`` where one of the trial's names is
        a known spelling of it, else ``head_vertex = "..."``.
    rigid_pairs : tuple of (str, int, int, float)
        ``(name, a, b, max_m)``: the rigid pairs (:data:`RIGID_PAIRS`) whose
        two landmarks the trial has, as indices into ``landmarks``, with
        :data:`RIGID_MAX_LENGTH_M`.
    joint_angles : tuple of (str, int, int, int)
        ``(column, a, vertex, c)`` of :data:`JOINT_ANGLES` the trial has.
    notes : tuple of str
        What is left out and why, one sentence each.
    """

    body: BodyModel
    landmarks: tuple[str, ...]
    index: dict
    table: SegmentTable | None
    missing: tuple[str, ...]
    suggestions: tuple[str, ...]
    rigid_pairs: tuple[tuple[str, int, int, float], ...]
    joint_angles: tuple[tuple[str, int, int, int], ...]
    notes: tuple[str, ...]

    @property
    def rigid_bounds(self) -> list[tuple[int, int, float]]:
        """``[(a, b, max_m), ...]`` of :attr:`rigid_pairs`, for the trackers and the body check (a new list)."""
        return [(a, b, m) for _, a, b, m in self.rigid_pairs]

    def summary(self) -> dict:
        """The ``body`` entry of ``summary.json``: model, mapping, what is missing and the rigid pairs in force."""
        names = self.landmarks
        return {
            "model": self.body.model,
            "sex": self.body.sex if self.body.model != "none" else None,
            "landmarks": {m: names[k] for m, k in self.index.items() if names[k] != m},
            "centre_of_mass": self.table is not None,
            "missing": list(self.missing),
            "add_to_body_landmarks": list(self.suggestions),
            "rigid_pairs": [{"segment": n, "landmarks": [names[a], names[b]], "max_m": m}
                            for n, a, b, m in self.rigid_pairs],
            "notes": list(self.notes),
        }


def _suggestion(model_name: str, candidates: list[str]) -> str:
    want = _synonyms(model_name)
    hits = [n for n in candidates if _spellings(n) & want]
    return f'{model_name} = "{hits[0]}"' if len(hits) == 1 else f'{model_name} = "..."'


def map_body(body: BodyModel, landmarks) -> BodyMap:
    """Resolve a body model against a trial's landmark names.

    Parameters
    ----------
    body : BodyModel
    landmarks : sequence of str, length K
        The trial's landmark names.

    Returns
    -------
    BodyMap

    Raises
    ------
    ValueError
        A mapped name that is not among ``landmarks``, or a trial name that
        two model landmarks would share (one as it is, one mapped).

    Examples
    --------
    >>> bm = map_body(BodyModel(), ["vertex", "chin", "r_elbow", "r_wrist"])
    >>> bm.table is None, bm.missing[:2], bm.suggestions[0]
    (True, ('head_vertex', 'cervicale'), 'head_vertex = "vertex"')
    >>> [(n, a, b) for n, a, b, _ in bm.rigid_pairs]
    [('r_forearm', 2, 3)]
    >>> bm = map_body(BodyModel(landmarks={"head_vertex": "vertex"}), ["vertex", "chin"])
    >>> bm.index, [(n, a, b) for n, a, b, _ in bm.rigid_pairs]
    ({'head_vertex': 0, 'chin': 1}, [('head', 0, 1)])
    """
    if not isinstance(body, BodyModel):
        raise TypeError(f"body: expected a BodyModel, got {type(body).__name__}")
    if isinstance(landmarks, str):
        raise TypeError("landmarks: expected a sequence of landmark names, got a str")
    names = tuple(str(n) for n in landmarks)
    position = {n: k for k, n in enumerate(names)}
    if body.model == "none":
        return BodyMap(body, names, {}, None, (), (), (), (),
                       ('model = "none": no anatomy assumed (no centre of mass, joint angles or rigid pairs)',))
    mapping = body.mapping
    for model_name, trial_name in mapping.items():
        if trial_name not in position:
            raise ValueError(f"landmarks: {model_name} = {trial_name!r}: {trial_name!r} is not among the trial's "
                             f"landmarks (expected one of {', '.join(names)})")
    index, owner = {}, {}
    for model_name in MODEL_LANDMARKS:
        trial_name = mapping.get(model_name, model_name)
        if trial_name in position:
            if trial_name in owner:
                raise ValueError(f"landmarks: {owner[trial_name]} and {model_name} would both be the trial's "
                                 f"{trial_name!r} (map one of them to another name)")
            owner[trial_name] = model_name
            index[model_name] = position[trial_name]
    full = load_segment_table(sex=body.sex, model=body.model)
    missing = tuple(n for n in full.landmarks if n not in index)
    table = full.with_landmark_names({m: names[k] for m, k in index.items()}) if not missing else None
    unused = [n for n in names if n not in owner]
    suggestions = tuple(_suggestion(m, unused) for m in missing)
    rigid = tuple((seg, index[a], index[b], RIGID_MAX_LENGTH_M[seg]) for seg, a, b in RIGID_PAIRS
                  if a in index and b in index)
    angles = tuple((col, index[a], index[v], index[c]) for col, a, v, c in JOINT_ANGLES
                   if a in index and v in index and c in index)
    notes = []
    if missing:
        notes.append(f"no centre of mass: the {body.model} segment table needs {', '.join(missing)}, which the "
                     f"trial lacks; add to [body.landmarks] in trial.toml: {'; '.join(suggestions)} "
                     '(or [body] model = "none" if the subject is not a person)')
    if not rigid:
        notes.append("no rigid pairs: no two landmarks of one rigid segment are among the trial's names "
                     "(the body check and the trackers' rigid tests check nothing; map the names in "
                     "[body.landmarks])")
    return BodyMap(body, names, index, table, missing, suggestions, rigid, angles, tuple(notes))
