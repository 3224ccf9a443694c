import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from kinematics import (
    Segment,
    SegmentTable,
    body_com,
    central_difference,
    load_segment_table,
    segment_com,
)

# docs/landmarks.md, in order
LANDMARKS = [
    "head_vertex", "chin", "cervicale", "suprasternale", "navel",
    "r_shoulder", "l_shoulder", "r_elbow", "l_elbow", "r_wrist", "l_wrist",
    "r_hand", "l_hand", "r_hip", "l_hip", "r_knee", "l_knee", "r_ankle", "l_ankle",
    "r_heel", "l_heel", "r_toe", "l_toe",
]  # fmt: skip

# de Leva (1996), J Biomech 29:1223-1230, as transcribed in BMClab/BMC (CC BY 4.0),
# BSPmale_ZdeLeva.txt / BSPfemale_ZdeLeva.txt: (mass fraction, CoM fraction from origin)
PUBLISHED = {
    "male": {
        "VERT-CERV": (0.0694, 0.5002), "CERV-MIDH": (0.4346, 0.5138), "SJC-EJC": (0.0271, 0.5772),
        "EJC-WJC": (0.0162, 0.4574), "WJC-MET3": (0.0061, 0.79), "HJC-KJC": (0.1416, 0.4095),
        "KJC-AJC": (0.0433, 0.4395), "HEEL-TTIP": (0.0137, 0.4415),
    },
    "female": {
        "VERT-CERV": (0.0668, 0.4841), "CERV-MIDH": (0.4257, 0.4964), "SJC-EJC": (0.0255, 0.5754),
        "EJC-WJC": (0.0138, 0.4559), "WJC-MET3": (0.0056, 0.7474), "HJC-KJC": (0.1478, 0.3612),
        "KJC-AJC": (0.0481, 0.4352), "HEEL-TTIP": (0.0129, 0.4014),
    },
}  # fmt: skip
CODES = {
    "head_vertex": "VERT", "cervicale": "CERV", "r_hip+l_hip": "MIDH", "shoulder": "SJC", "elbow": "EJC",
    "wrist": "WJC", "hand": "MET3", "hip": "HJC", "knee": "KJC", "ankle": "AJC", "heel": "HEEL", "toe": "TTIP",
}  # fmt: skip


def _code(endpoint):
    key = "+".join(endpoint)
    return CODES.get(key) or CODES[key.split("_", 1)[1]]


def _standing_pose():
    """A stick figure facing +x, symmetric about y = 0 (metres)."""
    p = {
        "head_vertex": (0.0, 0.0, 1.80), "chin": (0.1, 0.0, 1.58), "cervicale": (0.0, 0.0, 1.50),
        "suprasternale": (0.1, 0.0, 1.45), "navel": (0.12, 0.0, 1.05),
        "r_hip": (0.0, -0.1, 0.95), "l_hip": (0.0, 0.1, 0.95),
        "r_knee": (0.0, -0.1, 0.50), "l_knee": (0.0, 0.1, 0.50),
        "r_ankle": (0.0, -0.1, 0.08), "l_ankle": (0.0, 0.1, 0.08),
        "r_heel": (-0.05, -0.1, 0.0), "l_heel": (-0.05, 0.1, 0.0),
        "r_toe": (0.20, -0.1, 0.0), "l_toe": (0.20, 0.1, 0.0),
    }  # fmt: skip
    for side, y in (("r", -0.2), ("l", 0.2)):
        p[f"{side}_shoulder"] = (0.0, y, 1.45)
        p[f"{side}_elbow"] = (0.0, y, 1.15)
        p[f"{side}_wrist"] = (0.0, y, 0.90)
        p[f"{side}_hand"] = (0.0, y, 0.80)
    return np.array([p[n] for n in LANDMARKS])


@pytest.mark.parametrize("sex", ["male", "female"])
def test_table_matches_published_values(sex):
    table = load_segment_table(sex=sex)
    assert table.sex == sex and len(table) == 14
    assert "de Leva" in table.source
    assert set(table.landmarks) <= set(LANDMARKS)
    for seg in table:
        key = f"{_code(seg.origin)}-{_code(seg.other)}"
        # transcribed decimals: exact
        assert (seg.mass_fraction, seg.com_fraction) == PUBLISHED[sex][key], seg.name
    for name in ("upper_arm", "forearm", "hand", "thigh", "shank", "foot"):
        r, l = table[f"r_{name}"], table[f"l_{name}"]
        assert (r.mass_fraction, r.com_fraction) == (l.mass_fraction, l.com_fraction)
        assert [n.replace("r_", "l_") for n in r.landmarks] == list(l.landmarks)


def test_mass_fractions_sum_to_one():
    # male: the published percentages sum to 100.00; fsum of the decimals is exact to 1e-15
    assert_allclose(load_segment_table(sex="male").total_mass_fraction, 1.0, rtol=0, atol=1e-15)
    # female: published to 0.01 % they sum to 99.99 %; within that rounding of 1
    female = load_segment_table(sex="female").total_mass_fraction
    assert_allclose(female, 0.9999, rtol=0, atol=1e-15)
    assert abs(female - 1.0) <= 1e-4


def test_segment_com_of_constructed_pose():
    table = load_segment_table(sex="male")
    pose = _standing_pose()
    com = segment_com(pose[None], LANDMARKS, table)
    assert com.shape == (1, 14, 3)
    got = dict(zip(table.names, com[0]))
    # hand-computed: origin + c (other - origin)
    expected = {
        "head": (0.0, 0.0, 1.80 - 0.5002 * 0.30),            # 1.64994
        "trunk": (0.0, 0.0, 1.50 - 0.5138 * 0.55),           # to mid-hip (0, 0, 0.95): 1.21741
        "r_upper_arm": (0.0, -0.2, 1.45 - 0.5772 * 0.30),    # 1.27684
        "r_forearm": (0.0, -0.2, 1.15 - 0.4574 * 0.25),      # 1.03565
        "r_hand": (0.0, -0.2, 0.90 - 0.79 * 0.10),           # 0.821
        "l_thigh": (0.0, 0.1, 0.95 - 0.4095 * 0.45),         # 0.765725
        "l_shank": (0.0, 0.1, 0.50 - 0.4395 * 0.42),         # 0.31541
        "r_foot": (-0.05 + 0.4415 * 0.25, -0.1, 0.0),        # x = 0.060375
    }  # fmt: skip
    for name, value in expected.items():
        # exact arithmetic on decimals of order 1: rounding only
        assert_allclose(got[name], value, rtol=0, atol=1e-14, err_msg=name)


def test_body_com_of_constructed_pose():
    table = load_segment_table(sex="male")
    pose = _standing_pose()
    got = body_com(pose, LANDMARKS, table)  # (K, 3): no time axis is fine too
    assert got.shape == (3,)
    # hand-computed from the segment CoMs above (both sides equal in z; y cancels)
    z = (
        0.0694 * 1.64994 + 0.4346 * 1.21741
        + 2 * (0.0271 * 1.27684 + 0.0162 * 1.03565 + 0.0061 * 0.821
               + 0.1416 * 0.765725 + 0.0433 * 0.31541 + 0.0137 * 0.0)
    )  # fmt: skip
    x = 2 * 0.0137 * 0.060375
    assert_allclose(z, 1.000536036, rtol=0, atol=1e-15)  # the hand sum, done on paper
    # male fractions sum to exactly 1, so the weighted mean is the plain sum; rounding only
    assert_allclose(got, [x, 0.0, z], rtol=0, atol=1e-14)


def test_female_body_com_is_normalised_weighted_mean():
    table = load_segment_table(sex="female")
    pose = _standing_pose()
    seg = segment_com(pose, LANDMARKS, table)
    m = table.mass_fractions
    # the 0.9999 total is divided out: a true weighted mean (constant pose -> that point)
    assert_allclose(body_com(pose, LANDMARKS, table), (m[:, None] * seg).sum(0) / 0.9999, rtol=0, atol=1e-14)
    same = np.tile([1.0, 2.0, 3.0], (len(LANDMARKS), 1))
    assert_allclose(body_com(same, LANDMARKS, table), [1.0, 2.0, 3.0], rtol=0, atol=1e-14)


def test_midpoint_endpoint_uses_both_hips():
    table = load_segment_table(sex="male")
    pose = _standing_pose()
    pose[LANDMARKS.index("r_hip")] = (0.2, -0.1, 0.90)
    pose[LANDMARKS.index("l_hip")] = (0.0, 0.3, 1.00)
    trunk = segment_com(pose, LANDMARKS, table)[table.names.index("trunk")]
    mid = np.array([0.1, 0.1, 0.95])
    assert_allclose(trunk, pose[2] + 0.5138 * (mid - pose[2]), rtol=0, atol=1e-14)


def test_nan_only_where_required_landmark_missing():
    table = load_segment_table(sex="male")
    pts = np.repeat(_standing_pose()[None], 5, axis=0)
    pts[1, LANDMARKS.index("r_toe")] = np.nan
    pts[2, LANDMARKS.index("chin")] = np.nan  # not used by the table
    pts[3, LANDMARKS.index("navel"), 0] = np.nan  # not used by the table
    before = pts.copy()
    com = body_com(pts, LANDMARKS, table)
    assert np.isnan(com).any(axis=1).tolist() == [False, True, False, False, False]
    seg = segment_com(pts, LANDMARKS, table)
    assert np.flatnonzero(np.isnan(seg[1]).any(axis=1)).tolist() == [table.names.index("r_foot")]
    assert_allclose(pts, before, rtol=0, atol=0, equal_nan=True)


def test_linearity_gives_com_velocity_and_acceleration():
    rng = np.random.default_rng(11)
    table = load_segment_table(sex="female")
    fps = 120.0
    t_s = np.arange(60) / fps
    # smooth random motion: each coordinate a random quadratic in time plus the pose
    coef = rng.normal(size=(3, len(LANDMARKS), 3))
    pts = _standing_pose() + coef[0] * 0.1 + coef[1] * t_s[:, None, None] + coef[2] * t_s[:, None, None] ** 2
    for order in (1, 2):
        d_com = central_difference(body_com(pts, LANDMARKS, table), fps=fps, order=order)
        com_d = body_com(central_difference(pts, fps=fps, order=order), LANDMARKS, table)
        # the same linear combinations in another order: rounding only (values ~1e0..1e1)
        assert_allclose(com_d, d_com, rtol=1e-9, atol=1e-9)
    # and the acceleration of a quadratic motion is the weighted mean of 2 * coef[2]: exact
    seg_acc = segment_com(np.broadcast_to(2 * coef[2], (1,) + coef[2].shape), LANDMARKS, table)[0]
    m = table.mass_fractions
    assert_allclose(com_d[30], (m[:, None] * seg_acc).sum(0) / m.sum(), rtol=0, atol=1e-7)


def test_missing_landmarks_are_named():
    table = load_segment_table(sex="male")
    names = [n for n in LANDMARKS if n not in ("r_toe", "cervicale")]
    pts = np.zeros((2, len(names), 3))
    with pytest.raises(ValueError, match=r"landmarks: the segment table needs landmark\(s\) \['cervicale', 'r_toe'\]"):
        body_com(pts, names, table)


@pytest.mark.parametrize(
    "points, names, error, match",
    [
        (np.zeros((2, 23, 2)), LANDMARKS, ValueError, r"points_m: expected an array of shape \(T, K, 3\)"),
        (np.zeros(3), LANDMARKS, ValueError, "points_m"),
        (np.zeros((2, 22, 3)), LANDMARKS, ValueError, "landmarks: expected 22 names"),
        (np.zeros((2, 23, 3)), LANDMARKS[:-1] + ["r_toe"], ValueError, r"duplicates \['r_toe'\]"),
        (np.zeros((2, 23, 3)), "head_vertex", TypeError, "landmarks: expected a sequence"),
        (np.zeros((2, 23, 3)), 23, TypeError, "landmarks: expected a sequence"),
        (np.zeros((2, 23, 3)), LANDMARKS[:-1] + [None], TypeError, "non-str item"),
        (np.zeros((2, 23, 3), dtype=complex), LANDMARKS, TypeError, "points_m: expected real numbers"),
    ],
)
def test_bad_inputs(points, names, error, match):
    with pytest.raises(error, match=match):
        segment_com(points, names, load_segment_table(sex="male"))


def test_table_type_checked():
    with pytest.raises(TypeError, match="table: expected a SegmentTable"):
        body_com(np.zeros((23, 3)), LANDMARKS, {"head": 1.0})


@pytest.mark.parametrize("sex", ["m", "Male", None, ""])
def test_bad_sex(sex):
    with pytest.raises(ValueError, match="sex: expected 'male' or 'female'"):
        load_segment_table(sex=sex)


def test_rename_landmarks_for_a_real_trial():
    table = load_segment_table(sex="male").with_landmark_names({"r_hip": "RHJC", "l_hip": "LHJC"})
    assert table["trunk"].other == ("RHJC", "LHJC")
    assert table["r_thigh"].origin == ("RHJC",)
    names = [{"r_hip": "RHJC", "l_hip": "LHJC"}.get(n, n) for n in LANDMARKS]
    pose = _standing_pose()
    renamed = body_com(pose, np.array(names), table)  # an ndarray of names is fine too
    # the same arithmetic on the same numbers: identical
    assert_allclose(renamed, body_com(pose, LANDMARKS, load_segment_table(sex="male")), rtol=0, atol=0)


def test_custom_table_file(tmp_path):
    path = tmp_path / "two.csv"
    path.write_text(
        "# my table\n"
        "segment,origin,other,mass_fraction_male,com_fraction_male,mass_fraction_female,com_fraction_female,source\n"
        "a,p,q+r,0.4,0.5,0.3,0.25,x\n"
        "b,q,r,0.6,0.0,0.7,1.0,y\n"
    )
    table = load_segment_table(sex="female", path=path)
    assert table.source == "my table" and table["a"].other == ("q", "r")
    pts = np.array([[0.0, 0, 0], [2.0, 0, 0], [4.0, 0, 0]])
    # a: 0 + 0.25 * (3 - 0) = 0.75; b: 4. Mass 0.3 and 0.7: 0.225 + 2.8 = 3.025
    assert_allclose(body_com(pts, ["p", "q", "r"], table), [3.025, 0, 0], rtol=0, atol=1e-15)
    bad = tmp_path / "bad.csv"
    bad.write_text("segment,origin,other,mass,com\n")
    with pytest.raises(ValueError, match="path: .*bad.csv: expected the header"):
        load_segment_table(sex="male", path=bad)
    short = tmp_path / "short.csv"
    short.write_text(path.read_text().replace(",x\n", "\n"))
    with pytest.raises(ValueError, match="data row 2: expected 8 fields, got 7"):
        load_segment_table(sex="male", path=short)


@pytest.mark.parametrize(
    "args, error, match",
    [
        (("a", "p", "q", 0.0, 0.5), ValueError, r"mass_fraction: expected a fraction in \(0, 1\]"),
        (("a", "p", "q", 1.5, 0.5), ValueError, "mass_fraction"),
        (("a", "p", "q", 0.5, math.nan), ValueError, "com_fraction: expected a finite number"),
        (("a", "", "q", 0.5, 0.5), ValueError, "origin: expected a landmark name"),
        (("a", "p", "q+", 0.5, 0.5), ValueError, "other: expected a landmark name"),
        (("", "p", "q", 0.5, 0.5), TypeError, "name: expected a non-empty str"),
    ],
)
def test_bad_segment(args, error, match):
    with pytest.raises(error, match=match):
        Segment(*args)


def test_bad_table():
    seg = Segment("a", "p", "q", 0.5, 0.5)
    with pytest.raises(ValueError, match=r"duplicates \['a'\]"):
        SegmentTable((seg, seg))
    with pytest.raises(TypeError, match="segments: expected a non-empty sequence"):
        SegmentTable(())
