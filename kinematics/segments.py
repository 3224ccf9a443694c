"""Body-segment tables and segment and whole-body centres of mass.

The default table (``kinematics/data/deleva1996.csv``) is de Leva's (1996)
adjusted Zatsiorsky-Seluyanov parameters for the 14-segment model whose
endpoints are this project's landmarks (``docs/landmarks.md``):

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
"""

from __future__ import annotations

import csv
import io
import math
import numbers
import os
from dataclasses import dataclass
from importlib import resources
from typing import Mapping

import numpy as np

__all__ = ["Segment", "SegmentTable", "SEGMENT_MODELS", "load_segment_table", "segment_com", "body_com", "com_weights"]

SEGMENT_MODELS = {"deleva": "deleva1996.csv", "dempster": "dempster_winter.csv"}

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
        for field in ("mass_fraction", "com_fraction"):
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise ValueError(f"{field}: expected a finite number for segment {self.name!r}, got {value!r}")
            object.__setattr__(self, field, float(value))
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
