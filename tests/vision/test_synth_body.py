"""The synthetic athlete: landmark order, plausibility of the turn, exact derivatives."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from vision.synth import (
    CIRCLE_RADIUS_M,
    LANDMARKS,
    SEGMENTS,
    body_accelerations,
    body_motion,
    body_positions,
    body_velocities,
    foot_support,
    segment_endpoints,
)

IDX = {name: k for k, name in enumerate(LANDMARKS)}
T_S = np.linspace(0.0, 1.2, 241)  # the default turn, every 5 ms
FEET = [IDX[f"{s}_{p}"] for s in "rl" for p in ("ankle", "heel", "toe")]


@pytest.fixture(scope="module")
def x():
    return body_positions(T_S)


def test_landmarks_are_those_of_the_docs_in_order():
    doc = (Path(__file__).parents[2] / "docs" / "landmarks.md").read_text()
    names = re.findall(r"^\|\s*\d+\s*\|\s*`([a-z_]+)`\s*\|", doc, flags=re.MULTILINE)
    assert tuple(names) == LANDMARKS
    assert len(LANDMARKS) == 23


def test_shapes_and_finite(x):
    assert x.shape == (len(T_S), 23, 3)
    assert np.all(np.isfinite(x))
    assert body_positions(0.3).shape == (1, 23, 3)
    # Defined (finite) a little outside the turn, where the difference stencils reach.
    assert np.all(np.isfinite(body_accelerations([-0.05, 1.25])))


def test_segment_lengths_are_rigid(x):
    pairs = [
        ("r_hip", "r_knee"),
        ("l_hip", "l_knee"),
        ("r_knee", "r_ankle"),
        ("l_knee", "l_ankle"),
        ("r_shoulder", "r_elbow"),
        ("l_shoulder", "l_elbow"),
        ("r_elbow", "r_wrist"),
        ("l_elbow", "l_wrist"),
        ("r_wrist", "r_hand"),
        ("l_wrist", "l_hand"),
        ("r_hip", "l_hip"),
        ("r_shoulder", "l_shoulder"),
        ("r_ankle", "r_heel"),
        ("l_ankle", "l_heel"),
    ]
    for a, b in pairs:
        d = np.linalg.norm(x[:, IDX[a]] - x[:, IDX[b]], axis=-1)
        # Rigid by construction (forward and closed-form inverse kinematics): rounding only.
        assert_allclose(d, d[0], atol=1e-12, err_msg=f"{a}-{b}")
    # Anthropometry of a 1.80 m athlete (Drillis & Contini proportions).
    thigh = np.linalg.norm(x[0, IDX["r_hip"]] - x[0, IDX["r_knee"]])
    assert 0.40 < thigh < 0.48


def test_feet_inside_circle_and_everything_above_ground(x):
    r = np.hypot(x[:, FEET, 0], x[:, FEET, 1])
    assert r.max() < CIRCLE_RADIUS_M - 0.05  # 5 cm of margin to the rim
    assert x[..., 2].min() >= 0.019  # toe markers sit 2 cm above the sole
    assert x[:, [IDX["r_ankle"], IDX["l_ankle"]], 2].min() > 0.05


def test_the_athlete_turns_and_travels(x):
    mid = 0.5 * (x[:, IDX["r_hip"]] + x[:, IDX["l_hip"]])
    assert mid[0, 0] < -0.5  # starts at the back of the circle
    travel = np.hypot(*(mid[-1, :2] - mid[0, :2]))
    assert 1.1 < travel < 1.5
    hips = x[:, IDX["l_hip"]] - x[:, IDX["r_hip"]]
    heading = np.unwrap(np.arctan2(hips[:, 1], hips[:, 0]))
    turns = (heading[-1] - heading[0]) / (2 * np.pi)
    assert 1.25 <= turns <= 1.5 + 1e-9
    omega = np.gradient(heading, T_S)
    assert omega[-20:].mean() > 2 * omega[:20].mean() > 0  # spins up
    # Upright and of plausible height: head above shoulders above hips above knees.
    z = x[..., 2]
    assert np.all(z[:, IDX["head_vertex"]] > z[:, IDX["r_shoulder"]])
    assert np.all(z[:, IDX["r_shoulder"]] > z[:, IDX["r_hip"]])
    assert np.all(z[:, IDX["r_hip"]] > z[:, IDX["r_knee"]])
    assert 1.5 < z[:, IDX["head_vertex"]].max() < 1.85


def test_knees_stay_bent(x):
    for s in "rl":
        thigh = x[:, IDX[f"{s}_knee"]] - x[:, IDX[f"{s}_hip"]]
        shank = x[:, IDX[f"{s}_ankle"]] - x[:, IDX[f"{s}_knee"]]
        cos = np.sum(thigh * shank, axis=-1) / np.linalg.norm(thigh, axis=-1) / np.linalg.norm(shank, axis=-1)
        flexion_deg = np.degrees(np.arccos(cos))
        assert flexion_deg.min() > 15.0
        assert flexion_deg.max() > 60.0


def test_support_alternates_and_feet_touch_the_ground(x):
    sup = foot_support(T_S)
    assert np.all((sup >= 0) & (sup <= 1))
    # Double support, left pivot, flight, right pivot, double support.
    phases = [(0.05, (1, 1)), (0.40, (0, 1)), (0.66, (0, 0)), (0.85, (1, 0)), (1.2, (1, 1))]
    for t, expected in phases:
        assert tuple((foot_support(t)[0] > 0.5).astype(int)) == expected, t
    for k, s in enumerate("rl"):
        toe_z = x[:, IDX[f"{s}_toe"], 2]
        planted = sup[:, k] > 0.99
        assert toe_z[planted].max() < 0.025  # on the ground: 2 cm marker height + < 5 mm
        assert toe_z[sup[:, k] < 0.01].max() > 0.1  # lifted while swinging


def test_velocity_is_the_derivative_of_position():
    t = np.linspace(0.0, 1.2, 61)
    v = body_velocities(t)
    d = 1e-6
    fd = (body_positions(t + d) - body_positions(t - d)) / (2 * d)
    # Central difference: truncation d^2/6 |x'''| ~ 2e-9 m/s plus rounding 1e-16/d ~ 1e-10 m/s.
    assert_allclose(v, fd, rtol=0, atol=2e-8)
    assert np.abs(v).max() > 10  # the hands move fast: the comparison is not trivial


def test_acceleration_is_accurate_and_the_derivative_of_velocity():
    t = np.linspace(0.0, 1.2, 61)
    a = body_accelerations(t)  # 0.5 ms step
    # Halving the step of the 8th-order difference changes the result by its
    # truncation error (~3e-11 here, 256x less each halving) plus rounding
    # (~5e-10 m/s^2, from 1e-15 relative velocity errors over the step).
    assert_allclose(a, body_accelerations(t, step_s=2.5e-4), rtol=0, atol=2e-9)
    # A coarser step is visibly worse: the comparison is sensitive.
    assert np.abs(a - body_accelerations(t, step_s=2e-3)).max() > 1e-7
    d = 1e-6
    fd = (body_velocities(t + d) - body_velocities(t - d)) / (2 * d)
    # Central difference of the exact velocity: truncation d^2/6 |v'''| < 1e-6 m/s^2.
    assert_allclose(a, fd, rtol=0, atol=1e-6)
    assert np.abs(a).max() > 100


def test_body_motion_and_duration_scaling():
    t = np.array([0.0, 0.3, 0.9])
    x, v, a = body_motion(t)
    x2, v2, a2 = body_motion(2 * t, duration_s=2.4)
    # The same path, twice as slow: exact up to rounding and the difference step.
    assert_allclose(x2, x, rtol=0, atol=1e-12)
    assert_allclose(v2, v / 2, rtol=0, atol=1e-12)
    assert_allclose(a2, a / 4, rtol=0, atol=1e-9)


def test_segments_refer_to_landmarks(x):
    ends = segment_endpoints(x[:3])
    assert ends.shape == (3, len(SEGMENTS), 2, 3)
    for seg in SEGMENTS:
        assert seg.attached and max(seg.attached) < 23
        assert abs(sum(w for _, w in seg.a) - 1) < 1e-12 and abs(sum(w for _, w in seg.b) - 1) < 1e-12
        assert 0 < seg.radius_a_m < 0.2 and 0 < seg.radius_b_m < 0.2


def test_inputs_are_not_mutated():
    t = np.array([0.1, 0.2])
    body_motion(t)
    assert t.tolist() == [0.1, 0.2]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(t_s=np.zeros((2, 2))), "t_s"),
        (dict(t_s=[0.0, np.nan]), "t_s"),
        (dict(t_s=[0.0], duration_s=0.0), "duration_s"),
        (dict(t_s=[0.0], duration_s=-1.0), "duration_s"),
    ],
)
def test_bad_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        body_positions(**kwargs)


def test_bad_step_raises():
    with pytest.raises(ValueError, match="step_s"):
        body_accelerations([0.0], step_s=0.5)
    with pytest.raises(TypeError, match="duration_s"):
        body_velocities([0.0], duration_s="1.2")
