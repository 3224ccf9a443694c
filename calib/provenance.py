"""Provenance codes carried by every 2-D sample and 3-D point.

The codes are small integers so that a whole trial's provenance is an
ndarray with the same leading axes as its coordinates (time first). See
``docs/conventions.md``.
"""

from __future__ import annotations

import enum

import numpy as np

__all__ = ["CLICKED", "VOUCHED", "Status", "combine_status", "status_names", "status_from_names", "vouched"]


class Status(enum.IntEnum):
    """Where a sample came from.

    Examples
    --------
    >>> Status.TRACKED.label
    'tracked'
    >>> Status.from_label("seeded") is Status.SEEDED
    True
    """

    MISSING = 0
    SEEDED = 1
    CORRECTED = 2
    TRACKED = 3
    PREDICTED = 4
    INTERPOLATED = 5
    LOST = 6
    ESTIMATED = 7

    @property
    def label(self) -> str:
        """The lower-case name used in CSV files."""
        return self.name.lower()

    @classmethod
    def from_label(cls, label: str) -> "Status":
        """Parse a lower-case status name as written in CSV files."""
        try:
            return cls[label.strip().upper()]
        except KeyError:
            allowed = ", ".join(s.label for s in cls)
            raise ValueError(f"status: expected one of {allowed}, got {label!r}") from None


#: The statuses of the samples a person or the tracker vouches for (the ones that go into 3-D). An
#: ``ESTIMATED`` sample is a person's estimate of a landmark they cannot see: it goes into 3-D with its
#: own, larger sigma.
VOUCHED = (int(Status.SEEDED), int(Status.CORRECTED), int(Status.TRACKED), int(Status.ESTIMATED))

#: The statuses of a person's clicks on a landmark they see (the key frames that give the tracker a template).
CLICKED = (int(Status.SEEDED), int(Status.CORRECTED))


def vouched(status) -> np.ndarray:
    """Where a status array holds a vouched-for sample (:data:`VOUCHED`): a bool array of its shape.

    Examples
    --------
    >>> vouched([1, 2, 3, 4, 6, 7]).tolist()
    [True, True, True, False, False, True]
    """
    return np.isin(np.asarray(status), VOUCHED)


#: The usable statuses, most trustworthy first (the order :func:`combine_status` ranks by).
_USABLE = (Status.SEEDED, Status.CORRECTED, Status.TRACKED, Status.ESTIMATED, Status.PREDICTED, Status.INTERPOLATED)


def combine_status(status, *, axis: int = 0) -> np.ndarray:
    """Status of a quantity computed from several samples.

    The result is the least trustworthy usable status along ``axis``, in the
    order ``seeded < corrected < tracked < estimated < predicted <
    interpolated``;
    ``missing`` and ``lost`` samples are ignored (they contribute no data),
    and where no sample is usable the result is ``missing``.

    Parameters
    ----------
    status : (..., C, ...) int ndarray
        Status codes, e.g. ``(C, N)`` for ``C`` views of ``N`` points.
    axis : int
        The axis that is combined (the view axis).

    Returns
    -------
    (...) int8 ndarray
        ``status`` with ``axis`` removed.

    Examples
    --------
    >>> combine_status([[1, 3, 0, 7], [3, 4, 6, 4]]).tolist()
    [3, 4, 0, 4]
    """
    s = np.asarray(status)
    if not np.issubdtype(s.dtype, np.integer):
        raise TypeError(f"status: expected an integer array of Status codes, got dtype {s.dtype}")
    rank = np.full(len(Status), -1, dtype=np.int8)  # code -> trust rank (-1: contributes nothing)
    rank[[int(u) for u in _USABLE]] = np.arange(len(_USABLE))
    codes = np.asarray(_USABLE, dtype=np.int8)
    valid = (s >= 0) & (s < len(Status))
    worst = np.where(valid, rank[np.clip(s, 0, len(Status) - 1)], -1).max(axis=axis)
    return np.where(worst < 0, int(Status.MISSING), codes[np.maximum(worst, 0)]).astype(np.int8)


def status_names(status) -> np.ndarray:
    """Lower-case labels for an array of status codes (object ndarray)."""
    s = np.asarray(status)
    labels = np.array([m.label for m in Status], dtype=object)
    if s.size and (s.min() < 0 or s.max() >= len(labels)):
        raise ValueError(f"status: codes must be in 0..{len(labels) - 1}, got {s.min()}..{s.max()}")
    return labels[s.astype(int)]


def status_from_names(names) -> np.ndarray:
    """Status codes (int8 ndarray) from lower-case labels."""
    arr = np.asarray(names, dtype=object)
    out = np.array([int(Status.from_label(str(n))) for n in arr.ravel()], dtype=np.int8)
    return out.reshape(arr.shape)
