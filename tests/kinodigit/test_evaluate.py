import numpy as np
from numpy.testing import assert_allclose

from kinodigit import error_stats


def test_error_stats_by_hand():
    st = error_stats([1.0, 2.0, 2.0, np.nan, 7.0])
    assert_allclose(st.rms, np.sqrt((1 + 4 + 4 + 49) / 4), rtol=1e-15)  # exact arithmetic
    assert st.max == 7.0 and st.n == 4
    assert np.isnan(error_stats([np.nan]).rms) and error_stats([]).n == 0
