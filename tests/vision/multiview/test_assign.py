"""The joint tracker's per-frame decisions (vision.multiview.assign): hypotheses, ambiguity, shared peaks, rigid tests.

Truth by construction: two cameras at right angles look at known 3-D
points; the candidates are their exact projections (or a deliberate decoy).
"""

import math

import numpy as np
from numpy.testing import assert_allclose

from calib import look_at_camera, project
from vision.multiview import JointSettings
from vision.multiview.assign import Cand, Geometry, choose, exclude_3d, exclude_shared, unproven, with_rays

SIZE = (640, 480)


def _geo():
    a = look_at_camera("A", position_m=(0.0, -4.0, 1.0), target_m=(0.0, 0.0, 1.0), image_size=SIZE, focal_px=800.0)
    b = look_at_camera("B", position_m=(4.0, 0.0, 1.0), target_m=(0.0, 0.0, 1.0), image_size=SIZE, focal_px=800.0)
    return Geometry([a, b], JointSettings())


def _cand(geo, c, xy, pred_xy, var=4.0, **kw):
    d = math.dist(xy, pred_xy)
    return with_rays([Cand(d, (float(xy[0]), float(xy[1])), 0.99, 0.05, var, **kw)], geo.cameras[c])[0]


def test_consistent_nearest_candidates_are_chosen_and_triangulated():
    geo = _geo()
    X = np.array([0.1, 0.2, 1.1])
    p = [project(X, cam) for cam in geo.cameras]
    cands = {c: [_cand(geo, c, p[c] + 0.3, p[c])] for c in range(2)}
    chosen, Xc, doubt, ambiguous = choose(cands, geo, X)
    assert set(chosen) == {0, 1} and not doubt and not ambiguous
    # 0.3 px per axis at 800 px focal length and 4 m is 1.5 mm per axis in each view: 3 mm bounds it
    assert_allclose(Xc, X, atol=3e-3)


def test_two_equally_near_candidates_are_ambiguous_but_a_view_no_hypothesis_disputes_is_kept():
    geo = _geo()
    X = np.array([0.0, 0.0, 1.0])
    p = [project(X, cam) for cam in geo.cameras]
    # camera B: the marker 3 px off its prediction and a decoy 3 px off on the other side, both consistent
    # with A's candidate within the 2 px test or not: either way two hypotheses are about as good
    decoy = (p[1][0] + 3.0, p[1][1])
    cands = {0: [_cand(geo, 0, p[0], p[0])], 1: [_cand(geo, 1, p[1] + (0.0, 3.0), p[1]), _cand(geo, 1, decoy, p[1])]}
    chosen, Xc, doubt, ambiguous = choose(cands, geo, X)
    assert ambiguous and Xc is None
    assert set(doubt) == {1}  # which of B's two is it? doubtful
    assert set(chosen) == {0}  # A's own candidate is in every near-best hypothesis: kept


def test_a_click_is_never_overruled():
    geo = _geo()
    X = np.array([0.0, 0.0, 1.0])
    p = [project(X, cam) for cam in geo.cameras]
    click = _cand(geo, 0, p[0] + 5.0, p[0], var=1.0, code=1, click=tuple(p[0] + 5.0))
    cands = {0: [click], 1: [_cand(geo, 1, p[1], p[1])]}
    chosen, _, doubt, _ = choose(cands, geo, X)
    assert chosen[0] is click and 0 not in doubt


def test_shared_peak_goes_to_the_landmark_in_front_when_both_overlap():
    geo = _geo()
    near = {0: np.array([0.0, -0.5, 1.0]), 1: np.array([0.0, 0.5, 1.0])}  # 0 is nearer camera A (at y = -4)
    xy = project(near[0], geo.cameras[0])
    accepted = {0: _cand(geo, 0, xy, xy), 1: _cand(geo, 0, xy + 0.5, xy)}
    doubtful = {}
    exclude_shared(0, accepted, doubtful, 6.0, geo.two_ln, near, geo)
    assert set(accepted) == {0} and set(doubtful) == {1}


def test_reacquisition_needs_its_rigid_partner_to_agree():
    X_elbow = np.array([0.0, 0.0, 1.0])
    rigid = {1: [(0, 0.26, 0.01)], 0: [(1, 0.26, 0.01)]}
    gaps = [1.0, 5.0]  # the elbow followed without a break, the wrist unseen for 5 frames
    right = {0: (X_elbow, [0, 1]), 1: (X_elbow + (0.26, 0.0, 0.0), [0, 1])}
    wrong = {0: (X_elbow, [0, 1]), 1: (X_elbow + (0.40, 0.0, 0.0), [0, 1])}  # a marker 40 cm away: not the wrist
    assert unproven(right, gaps, rigid, 2) == []
    assert unproven(wrong, gaps, rigid, 2) == [1]
    # no partner followed: proven only when a partner is not required
    alone = {1: (X_elbow, [0, 1])}
    assert unproven(alone, gaps, rigid, 2, require=True) == [1]
    assert unproven(alone, gaps, rigid, 2, require=False) == []


def test_one_marker_taken_for_two_landmarks_leaves_the_reacquired_one_doubtful():
    X = np.array([0.0, 0.0, 1.0])
    measured = {0: (X, [0, 1]), 1: (X + 0.01, [0, 1])}  # 1 cm apart: one marker
    assert exclude_3d(measured, [None, None], [1.0, 6.0], 0.04, 2) == [1]
    assert exclude_3d(measured, [None, None], [1.0, 1.0], 0.04, 2) == [0, 1]  # neither broke: both doubtful
