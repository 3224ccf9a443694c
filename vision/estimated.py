"""A person's estimates of landmarks they cannot see, applied to one camera's tracks.

The paper's operators estimated hidden points; ``seeds.csv`` marks such a
click ``estimated`` (``docs/trial-format.md``). An estimate is not a key
frame: the image under it shows whatever hides the landmark, so it never
gives the tracker a template, and tracking never starts from it (a click on
a hand hidden behind the trunk, tracked as if it were the hand, follows the
trunk). It is a measurement of the position only, with its own, larger
``sigma_px`` (:attr:`vision.TrackerSettings.estimated_sigma_px`), and it
constrains the tracks:

* the sample at the estimate's frame becomes the estimate (status
  ``ESTIMATED``), whatever the tracker had there: the person says the
  landmark is hidden, so an appearance match there is of something else;
* a tracked (vouched-for) run of the landmark through that frame that lies
  farther from the estimate than three combined sigmas,
  ``3 * hypot(estimated_sigma_px, sigma_px)``, followed something else: the
  whole run, out to the next click or the first sample the tracker did not
  vouch for, is flagged (``PREDICTED``, kept for review). For per-axis
  Gaussian errors a radial distance beyond three sigmas has a probability of
  ``exp(-4.5)``, about 1 %: a bound on the errors' own scale, not a tuned
  constant.

:func:`apply_estimates` does this for one camera, ndarrays in and out; the
pipeline (``kinodigit.pipeline``) applies each camera's estimates after
tracking, in the camera's own frames.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from calib import CLICKED, Status

__all__ = ["EstimatedTracks", "RunCut", "apply_estimates"]

#: Combined sigmas beyond which a tracked run disagrees with an estimate (module docstring).
_DISAGREE_SIGMAS = 3.0


@dataclass(frozen=True)
class RunCut:
    """A tracked run flagged because it disagrees with an estimate.

    Attributes
    ----------
    landmark : int
    frame : int
        The estimate's frame.
    first, last : int
        The run's frames, inclusive (the estimate's frame among them).
    distance_px : float, px
        The run's distance from the estimate at its frame.
    """

    landmark: int
    frame: int
    first: int
    last: int
    distance_px: float


@dataclass(frozen=True, eq=False)
class EstimatedTracks:
    """One camera's tracks with its estimates applied (new arrays; the inputs are not changed).

    Attributes
    ----------
    xy_px : (T, K, 2) float ndarray, px
    sigma_px : (T, K) float ndarray, px
    score : (T, K) float ndarray
        NaN at the estimates (nothing was matched there).
    status : (T, K) int8 ndarray
    flagged : (T, K) bool ndarray
        The samples of the runs that were cut (now ``PREDICTED``).
    cuts : tuple of RunCut
    """

    xy_px: np.ndarray
    sigma_px: np.ndarray
    score: np.ndarray
    status: np.ndarray
    flagged: np.ndarray
    cuts: tuple[RunCut, ...]


def _parse(estimates, n_frames: int, n_landmarks: int) -> list[tuple[int, int, float, float]]:
    if not isinstance(estimates, Mapping):
        raise TypeError(f"estimates: expected a mapping landmark index -> (frame, x_px, y_px) estimates, "
                        f"got {type(estimates).__name__}")
    rows = []
    for key, clicks in estimates.items():
        try:
            k = operator.index(key)
        except TypeError:
            raise ValueError(f"estimates: expected integer landmark indices, got {key!r}") from None
        if not 0 <= k < n_landmarks:
            raise ValueError(f"estimates: unknown landmark {k} (expected an index 0..{n_landmarks - 1})")
        for row in clicks:
            vals = np.asarray(row, dtype=float).ravel()
            if vals.size != 3:
                raise ValueError(f"estimates[{k}]: expected (frame, x_px, y_px), got {row!r}")
            t, x, y = vals
            if not (t == round(t) and 0 <= t < n_frames):
                raise ValueError(f"estimates[{k}]: frame {t:g} is not a frame index 0..{n_frames - 1}")
            if not (math.isfinite(x) and math.isfinite(y)):
                raise ValueError(f"estimates[{k}], frame {int(t)}: expected a finite (x_px, y_px), got ({x}, {y})")
            rows.append((k, int(t), float(x), float(y)))
    return rows


def apply_estimates(xy_px, sigma_px, score, status, estimates, *, estimated_sigma_px: float = 3.0) -> EstimatedTracks:
    """Apply a person's estimates of hidden landmarks to one camera's tracks (module docstring).

    Parameters
    ----------
    xy_px : (T, K, 2) float array_like, px
        The tracker's positions; NaN where it has none.
    sigma_px : (T, K) float array_like, px
    score : (T, K) float array_like
    status : (T, K) int array_like
        ``calib.Status`` codes.
    estimates : mapping int -> sequence of (frame, x_px, y_px)
        Per landmark index, the estimated positions, px.
    estimated_sigma_px : float, px
        Per-axis sigma of an estimate.

    Returns
    -------
    EstimatedTracks

    Examples
    --------
    A run tracked on the limb that hides the landmark, 10 px from the
    person's estimate, is flagged; the estimate takes its frame:

    >>> xy = np.zeros((4, 1, 2)); xy[:, 0, 0] = [100.0, 101.0, 102.0, 103.0]
    >>> st = np.array([[1], [3], [3], [3]], np.int8)
    >>> out = apply_estimates(xy, np.full((4, 1), 0.1), np.ones((4, 1)), st, {0: [(2, 112.0, 0.0)]})
    >>> out.status[:, 0].tolist(), out.xy_px[2, 0].tolist()
    ([1, 4, 7, 4], [112.0, 0.0])
    """
    xy = np.array(xy_px, dtype=float)
    if xy.ndim != 3 or xy.shape[-1] != 2:
        raise ValueError(f"xy_px: expected shape (T, K, 2), got {xy.shape}")
    T, K = xy.shape[:2]
    sig = np.array(sigma_px, dtype=float)
    sc = np.array(score, dtype=float)
    st = np.array(status)
    for name, arr in (("sigma_px", sig), ("score", sc), ("status", st)):
        if arr.shape != (T, K):
            raise ValueError(f"{name}: expected shape {(T, K)} (that of xy_px without its last axis), got {arr.shape}")
    if not np.issubdtype(st.dtype, np.integer):
        raise TypeError(f"status: expected an integer array of Status codes, got dtype {st.dtype}")
    st = st.astype(np.int8)
    if isinstance(estimated_sigma_px, bool) or not isinstance(estimated_sigma_px, int | float) \
            or not 0 < estimated_sigma_px < math.inf:
        raise ValueError(f"estimated_sigma_px: expected a positive number of px, got {estimated_sigma_px!r}")
    rows = _parse(estimates, T, K)
    flagged = np.zeros((T, K), dtype=bool)
    cuts = []
    tracked, est = int(Status.TRACKED), int(Status.ESTIMATED)
    for k, t, x, y in rows:
        if st[t, k] in CLICKED:
            raise ValueError(f"estimates[{k}]: frame {t} holds a click (a landmark seen there cannot also be estimated)")
        if st[t, k] == tracked:
            d = math.dist(xy[t, k], (x, y))
            if d > _DISAGREE_SIGMAS * math.hypot(estimated_sigma_px, sig[t, k]):
                first, last = t, t
                while first > 0 and st[first - 1, k] == tracked:
                    first -= 1
                while last < T - 1 and st[last + 1, k] == tracked:
                    last += 1
                st[first:last + 1, k] = int(Status.PREDICTED)
                flagged[first:last + 1, k] = True
                cuts.append(RunCut(k, t, first, last, d))
        xy[t, k], sig[t, k], sc[t, k], st[t, k] = (x, y), estimated_sigma_px, np.nan, est
        flagged[t, k] = False
    return EstimatedTracks(xy, sig, sc, st, flagged, tuple(cuts))
