import numpy as np
import pytest

from calib import Status, combine_status, status_from_names, status_names


def test_combine_takes_least_trustworthy_usable_view():
    s = np.array([[Status.SEEDED, Status.TRACKED, Status.LOST, Status.MISSING, Status.CORRECTED],
                  [Status.TRACKED, Status.PREDICTED, Status.LOST, Status.SEEDED, Status.INTERPOLATED]])
    out = combine_status(s)
    assert out.tolist() == [Status.TRACKED, Status.PREDICTED, Status.MISSING, Status.SEEDED, Status.INTERPOLATED]


def test_combine_ranks_an_estimate_between_tracked_and_predicted():
    # ESTIMATED has the highest code but is not the least trustworthy: the rank is by trust, not by code
    s = np.array([[Status.ESTIMATED, Status.ESTIMATED, Status.ESTIMATED, Status.ESTIMATED],
                  [Status.TRACKED, Status.PREDICTED, Status.INTERPOLATED, Status.LOST]])
    assert combine_status(s).tolist() == [Status.ESTIMATED, Status.PREDICTED, Status.INTERPOLATED, Status.ESTIMATED]


def test_names_round_trip():
    codes = np.array([[0, 1, 2, 7], [3, 4, 6, 5]], dtype=np.int8)
    names = status_names(codes)
    assert names[1, 2] == "lost"
    assert (status_from_names(names) == codes).all()


@pytest.mark.parametrize(
    "call, exc, match",
    [
        (lambda: Status.from_label("good"), ValueError, "expected one of missing"),
        (lambda: combine_status(np.array([1.0, 2.0])), TypeError, "integer"),
        (lambda: status_names(np.array([9])), ValueError, "codes must be in"),
        (lambda: status_names(np.array([-1])), ValueError, "codes must be in"),
    ],
)
def test_bad_status(call, exc, match):
    with pytest.raises(exc, match=match):
        call()
