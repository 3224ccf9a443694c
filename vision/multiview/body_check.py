"""The body's check of tracked samples: markers on one rigid segment keep their distance.

Two cameras that follow the wrong marker can agree with each other: with
two cameras at one height the wrong marker often lies on the right epipolar
line, and the rays meet. :func:`vision.multiview.verify_runs` cannot see
that; the body can. :func:`rigid_check` tests every confident sample against
the trial's rigid segments (the body's rigid pairs, :data:`kinematics.RIGID_PAIRS`
in the trial's names, :func:`kinematics.map_body`) in two ways:

* **in 3-D**: where two or more cameras vouch for both ends of a segment, the
  triangulated distance must be the segment's length within the body
  model's tolerance (:func:`kinematics.rigid_tolerance_m`: three robust
  spreads of the trial's own distances plus
  :data:`kinematics.RIGID_SLACK_M`). A landmark is *to blame* at a frame when it breaks two of its
  segments there, or breaks its only one while the partner keeps its other
  segments (both ends, when neither or both have others).
* **per camera**: the ray of camera *c* through its sample of landmark *k*
  must pass within ``length + tol`` of a partner's 3-D position that is not
  to blame itself. This needs only one camera for *k*, so a wrong sample is
  found where no other camera sees the landmark, and it names the camera
  at fault where the 3-D test only names the landmark.

A segment's length is measured from the clicks: the median distance at the
frames where both ends are triangulated from clicked samples only
(``SEEDED`` or ``CORRECTED``). With no such frame it is the median over the
frames where both ends are triangulated, and when that exceeds the body's
bound (:data:`kinematics.RIGID_MAX_LENGTH_M`, for a 2.10 m athlete)
or there are fewer than five such frames, only the bound is tested.

A landmark blamed in 3-D at a frame where the per-camera test names no
camera gets all its tracked samples there flagged. In each tracked run of a
camera, the span from its first to its last wrong sample is flagged whole
when more than ``span_fraction`` of the span's tested frames are wrong
(:class:`BodyCheckSettings`), and a
wrong stretch extends over the untested frames next to it (a track that went
to the wrong marker stays there until something tests it). Clicks are never
flagged.

Measured (``kinodigit bench``, two cameras, one click per landmark and
camera; the check runs before each re-anchoring round, so what it flags is
looked for again, and in the final cross-check): at 120 degrees the
unflagged errors above 2 px went from 184 to 1 and the visible samples
tracked from 87.0 to 93.9 %; on the first 0.3 s of the base trial from 7 to
0 (95.9 to 97.8 % tracked); the base trial's tracks did not change. Drifts
of 2-5 px that keep the lengths within tolerance (blur 1.4 px: 11 samples)
are below what it can see.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calib import CLICKED, Status, pixel_rays, vouched
from kinematics import rigid_tolerance_m

from .anchors import track_positions_3d

__all__ = ["BodyCheckSettings", "rigid_check", "segment_lengths"]


@dataclass(frozen=True)
class BodyCheckSettings:
    """Settings of :func:`rigid_check` (the module docstring says how each acts).

    Attributes
    ----------
    enabled : bool
        Run the body check before each re-anchoring round (so that what it
        flags is looked for again) and in the final cross-check. On by
        default: on the benchmark's two-camera trial at 120 degrees it took
        the unflagged gross errors from 204 to 1 and coverage from 87.0 to
        93.9 %, and on the base trial it changed nothing.
    span_fraction : float
        A run's span from its first to its last wrong sample is flagged
        whole when more than this fraction of its tested frames are wrong.
    same_px : float, px
        Two landmarks' confident samples this close in one camera and frame
        are one marker with two names (two markers' centres cannot be that
        close unless one hides the other): both are wrong.
    min_frames : int
        Fewest frames with both ends triangulated for a length measured from
        the tracks (without a click).
    """

    enabled: bool = True
    span_fraction: float = 0.5
    same_px: float = 1.0
    min_frames: int = 5

    def __post_init__(self):
        if not isinstance(self.enabled, bool):
            raise ValueError(f"enabled: expected true or false, got {self.enabled!r}")
        for name in ("span_fraction", "same_px"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name}: expected a finite number >= 0, got {v!r}")
        if isinstance(self.min_frames, bool) or not isinstance(self.min_frames, int) or self.min_frames < 1:
            raise ValueError(f"min_frames: expected a whole number >= 1, got {self.min_frames!r}")

def segment_lengths(xy_px, status, cameras, *, segments, min_frames: int = 5) -> dict:
    """Each rigid segment's length and tolerance in a trial: ``{(a, b): (length_m, tol_m, max_m)}``.

    See the module docstring for how the length is measured. ``length_m`` is
    NaN where only the body's bound ``max_m`` is known.

    Parameters
    ----------
    xy_px : (C, T, K, 2) float, px
        Image points; NaN where missing.
    status : (C, T, K) int
        ``calib.Status`` codes.
    cameras : sequence of calib.Camera, length C
    segments : sequence of (int, int, float)
        ``(a, b, max_m)``: landmark index pairs on one rigid segment and the
        largest distance a body allows between them
        (``kinematics.map_body(...).rigid_bounds``).
    min_frames : int
        Fewest frames with both ends triangulated for a length measured from the tracks.

    Returns
    -------
    dict
        ``(a, b) -> (length_m, tol_m, max_m)`` for every segment, in the order given.
    """
    xy = np.asarray(xy_px, dtype=float)
    st = np.asarray(status)
    finite = np.isfinite(xy).all(axis=-1)
    X = track_positions_3d(xy, vouched(st) & finite, cameras)
    Xc = track_positions_3d(xy, np.isin(st, CLICKED) & finite, cameras)
    return _lengths(X, Xc, _segments(segments, xy.shape[2]), min_frames)


def _segments(segments, K: int) -> list[tuple[int, int, float]]:
    """``segments`` checked: ``(a, b, max_m)`` with landmark indices below ``K`` and a positive bound."""
    try:
        out = [(int(a), int(b), float(m)) for a, b, m in segments]
    except (TypeError, ValueError):
        raise TypeError(f"segments: expected a sequence of (a, b, max_m), got {segments!r}") from None
    for a, b, m in out:
        if not (0 <= a < K and 0 <= b < K and a != b and m > 0):
            raise ValueError(f"segments: expected two different landmark indices below {K} and max_m > 0, "
                             f"got {(a, b, m)}")
    return out


def _lengths(X, Xc, segments, min_frames) -> dict:
    ok = np.isfinite(X).all(axis=-1)
    okc = np.isfinite(Xc).all(axis=-1)
    out = {}
    for a, b, max_m in segments:
        both = ok[:, a] & ok[:, b]
        clicked = okc[:, a] & okc[:, b]
        d = np.linalg.norm(X[both, a] - X[both, b], axis=-1)
        if clicked.any():
            length = float(np.median(np.linalg.norm(Xc[clicked, a] - Xc[clicked, b], axis=-1)))
        elif d.size >= min_frames:
            length = float(np.median(d))
        else:
            length = np.nan
        if not length <= max_m:  # unknown, or more than a body allows: the tracks are wrong there
            out[(a, b)] = (np.nan, 0.0, max_m)
            continue
        _, tol = rigid_tolerance_m(d if d.size >= min_frames else (), length_m=length)
        out[(a, b)] = (length, tol, max_m)
    return out


def _blame_3d(X, lengths, K):
    """(T, K) bool: landmarks to blame in 3-D at each frame (see the module docstring)."""
    T = X.shape[0]
    ok = np.isfinite(X).all(axis=-1)
    broken = np.zeros((T, K), dtype=int)
    checked = np.zeros((T, K), dtype=int)
    off = {}
    for (a, b), (length, tol, max_m) in lengths.items():
        both = ok[:, a] & ok[:, b]
        d = np.linalg.norm(X[:, a] - X[:, b], axis=-1)
        wrong = (d > max_m) if np.isnan(length) else (np.abs(d - length) > tol)
        off[(a, b)] = both & wrong
        for k in (a, b):
            checked[:, k] += both
            broken[:, k] += off[(a, b)]
    blame = broken >= 2
    for (a, b), o in off.items():  # a segment broken alone: the end its other segments do not vouch for
        single = o & (broken[:, a] == 1) & (broken[:, b] == 1)
        va, vb = checked[:, a] > 1, checked[:, b] > 1
        blame[:, a] |= single & ~(va & ~vb)  # not a when a keeps its other segments and b has none
        blame[:, b] |= single & ~(vb & ~va)
    return blame


def _ray_test(xy, conf, cameras, X, trusted, lengths):
    """(C, T, K) wrong and tested: a camera's ray through its sample passes too far from a trusted partner."""
    C, T, K, _ = xy.shape
    wrong = np.zeros((C, T, K), dtype=bool)
    tested = np.zeros((C, T, K), dtype=bool)
    rays = np.stack([pixel_rays(np.where(conf[c, ..., None], xy[c], np.nan), cam) for c, cam in enumerate(cameras)])
    for (a, b), (length, tol, max_m) in lengths.items():
        reach = max_m if np.isnan(length) else length + tol
        for k, j in ((a, b), (b, a)):
            for c, cam in enumerate(cameras):
                m = trusted[:, j] & conf[c, :, k]
                if not m.any():
                    continue
                v = X[m, j] - np.asarray(cam.center_m, dtype=float)
                d = rays[c, m, k]
                along = np.sum(v * d, axis=-1)
                dist = np.where(along > 0, np.linalg.norm(v - along[:, None] * d, axis=-1), np.linalg.norm(v, axis=-1))
                idx = np.flatnonzero(m)
                tested[c, idx, k] = True
                wrong[c, idx[dist > reach], k] = True
    return wrong, tested


def _one_marker_two_names(xy, conf, same_px: float):
    """(C, T, K) bool: confident samples within ``same_px`` of another landmark's in the same camera and frame."""
    C, T, K, _ = xy.shape
    out = np.zeros((C, T, K), dtype=bool)
    p = np.where(conf[..., None], xy, np.nan)
    for k in range(K - 1):
        d = np.linalg.norm(p[:, :, k + 1:] - p[:, :, k:k + 1], axis=-1)  # (C, T, K - k - 1), NaN if either missing
        close = d <= same_px
        out[:, :, k] |= close.any(axis=-1)
        out[:, :, k + 1:] |= close
    return out


def _spread_over_run(wrong, tested, span_fraction):
    """One tracked run's flags (1-D): the wrong span filled when mostly wrong, then grown over untested frames."""
    idx = np.flatnonzero(wrong)
    out = wrong.copy()
    if idx.size == 0:
        return out
    lo, hi = idx[0], idx[-1] + 1
    if wrong[lo:hi].sum() > span_fraction * tested[lo:hi].sum():
        out[lo:hi] = True
    for i in range(1, out.size):
        out[i] |= out[i - 1] and not tested[i]
    for i in range(out.size - 2, -1, -1):
        out[i] |= out[i + 1] and not tested[i]
    return out


def rigid_check(xy_px, status, cameras, *, segments, settings: BodyCheckSettings | None = None) -> np.ndarray:
    """Tracked samples that break the body's rigid segments (see the module docstring).

    Parameters
    ----------
    xy_px : (C, T, K, 2) float, px
        Image points; NaN where missing.
    status : (C, T, K) int
        ``calib.Status`` codes; ``SEEDED``, ``CORRECTED`` and ``TRACKED`` are
        tested, and only ``TRACKED`` samples are flagged.
    cameras : sequence of calib.Camera, length C
    segments : sequence of (int, int, float)
        ``(a, b, max_m)`` of the body's rigid pairs in this trial
        (``kinematics.map_body(...).rigid_bounds``); with none only the
        one-marker-two-names test runs.
    settings : BodyCheckSettings, optional
        ``enabled`` is not read here: the caller decides whether to run it.

    Returns
    -------
    (C, T, K) bool
        The ``TRACKED`` samples to flag.

    Examples
    --------
    Two cameras follow a hand marker 0.5 m from its wrist (the hand is 0.1 m
    long, as the clicks at frame 0 say):

    >>> from calib import look_at_camera, project
    >>> cams = [look_at_camera(n, position_m=p, target_m=(0, 0, 1), image_size=(1000, 1000), focal_px=1000.0)
    ...         for n, p in (("A", (0, -10, 1)), ("B", (10, 0, 1)))]
    >>> X = np.zeros((3, 2, 3)); X[:, 1, 0] = 0.1; X[2, 1, 0] = 0.5
    >>> xy = np.stack([project(X, cam) for cam in cams])
    >>> st = np.full((2, 3, 2), 3); st[:, 0] = 1
    >>> rigid_check(xy, st, cams, segments=[(0, 1, 0.28)])[:, :, 1].astype(int).tolist()
    [[0, 0, 1], [0, 0, 1]]
    """
    xy = np.asarray(xy_px, dtype=float)
    st = np.asarray(status)
    if xy.ndim != 4 or xy.shape[-1] != 2:
        raise ValueError(f"xy_px: expected shape (C, T, K, 2), got {xy.shape}")
    C, T, K, _ = xy.shape
    if st.shape != (C, T, K):
        raise ValueError(f"status: expected shape {(C, T, K)} to match xy_px, got {st.shape}")
    if len(cameras) != C:
        raise ValueError(f"cameras: expected {C} to match xy_px, got {len(cameras)}")
    bs = settings or BodyCheckSettings()
    if not isinstance(bs, BodyCheckSettings):
        raise TypeError(f"settings: expected a BodyCheckSettings, got {type(bs).__name__}")
    conf = vouched(st) & np.isfinite(xy).all(axis=-1)
    X = track_positions_3d(xy, conf, cameras)
    Xc = track_positions_3d(xy, np.isin(st, CLICKED) & conf, cameras)
    lengths = _lengths(X, Xc, _segments(segments, K), bs.min_frames)
    blame = _blame_3d(X, lengths, K)
    trusted = np.isfinite(X).all(axis=-1) & ~blame
    wrong, tested = _ray_test(xy, conf, cameras, X, trusted, lengths)
    unnamed = blame & ~wrong.any(axis=0)  # blamed in 3-D, no camera named: all of them
    wrong |= unnamed[None] & conf
    tested |= blame[None] & conf
    shared = _one_marker_two_names(xy, conf, bs.same_px)
    wrong |= shared
    tested |= shared
    tracked = st == int(Status.TRACKED)
    flagged = np.zeros(st.shape, dtype=bool)
    for c in range(C):
        for k in range(K):
            d = np.diff(np.r_[0, tracked[c, :, k].astype(np.int8), 0])
            for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)):
                flagged[c, a:b, k] = _spread_over_run(wrong[c, a:b, k], tested[c, a:b, k], bs.span_fraction)
    return flagged & tracked
