"""The synthetic athlete: 23 landmarks, a rotational throwing turn, exact derivatives.

The athlete is 1.80 m tall, with segment lengths from body-height
proportions (Drillis & Contini 1966, Winter 2009). The turn is a
shot-put/discus-like rotation inside the 2.135 m throwing circle centred at
the world origin (``z`` up, metres, throwing direction ``+x``):

* the athlete starts at the back of the circle, feet apart, facing away
  from the throwing direction (``-x``);
* the pelvis turns 1.5 times counter-clockwise (seen from above) about a
  vertical axis, its angular velocity growing linearly from about 4 to
  12 rad/s;
* support alternates: double support at the back; the right foot leaves
  first and the athlete pivots on the ball of the left foot; a short flight;
  the right foot lands near the centre and the athlete pivots on it; the
  left foot lands at the front and the trial ends in double support, the
  hips having travelled about 1.2 m towards the front;
* the knees stay bent, the trunk leans forward and sideways and twists
  against the hips (the shoulders lag, then unwind), the right (throwing)
  arm trails extended behind the shoulders and sweeps through at the end,
  the left arm leads and then pulls in.

Every coordinate is a composition of analytic functions of time (logistic
steps, Gaussian bumps, polynomials, trigonometric functions, square roots):
the pelvis pose, the trunk, head and arm joint angles drive forward
kinematics; each foot is placed from its support weights (feet are planted
while they support, and follow the hips while they swing) and each knee is
placed by closed-form two-link inverse kinematics between hip and ankle.
Nothing is clipped or tabulated, so the motion is defined (and analytic) for
every real time, and is evaluated at complex times for exact derivatives:

* velocities by the complex step, ``v(t) = Im x(t + i h) / h`` with
  ``h = 1e-20 s``, exact to rounding (relative error ~1e-15);
* accelerations by an 8th-order central difference (step 0.5 ms) of those
  complex-step velocities; its error is below 1e-9 m/s^2 (peak accelerations
  are ~450 m/s^2): steps of 0.5 and 0.25 ms agree to 5e-10 m/s^2, the
  rounding floor, while 2, 1 and 0.5 ms differ by 2e-6 and 9e-9 m/s^2 (about
  256 times less for each halving: the 8th order).

Examples
--------
>>> len(LANDMARKS), LANDMARKS[0], LANDMARKS[-1]
(23, 'head_vertex', 'l_toe')
>>> x = body_positions([0.0, 0.6])
>>> x.shape
(2, 23, 3)
>>> bool(np.all(x[..., 2] > 0))
True
"""

from __future__ import annotations

import math

import numpy as np

from kinematics import MODEL_LANDMARKS

__all__ = [
    "LANDMARKS",
    "BODY_HEIGHT_M",
    "CIRCLE_RADIUS_M",
    "DEFAULT_DURATION_S",
    "SEGMENT_LENGTHS_M",
    "body_positions",
    "body_velocities",
    "body_accelerations",
    "body_motion",
    "foot_support",
]

#: The 23 landmark names of the body model (``kinematics.MODEL_LANDMARKS``, ``docs/landmarks.md``): the K axis.
LANDMARKS: tuple[str, ...] = MODEL_LANDMARKS
_IDX = {name: k for k, name in enumerate(LANDMARKS)}

#: Standing height of the athlete (m).
BODY_HEIGHT_M = 1.80
#: Inner radius of the throwing circle (m): 2.135 m diameter.
CIRCLE_RADIUS_M = 2.135 / 2.0
#: Default duration of the turn (s).
DEFAULT_DURATION_S = 1.2

# --- anthropometry (m), proportions of the 1.80 m body height --------------
_THIGH = 0.245 * BODY_HEIGHT_M  # hip to knee joint centre, 0.441
_SHANK = 0.246 * BODY_HEIGHT_M  # knee to ankle joint centre, 0.443
_UPPER_ARM = 0.186 * BODY_HEIGHT_M  # shoulder to elbow, 0.335
_FOREARM = 0.146 * BODY_HEIGHT_M  # elbow to wrist, 0.263
_HAND = 0.095  # wrist to 3rd metacarpal head
_HIP_HALF = 0.09  # half the distance between the hip joint centres
_SHOULDER_HALF = 0.19  # half the distance between the shoulder joint centres
_LUMBAR_UP = 0.08  # lumbar twist joint above mid-hip (pelvis frame)
# Thorax frame (origin at the lumbar joint): x forward, y left, z up.
_SHOULDER_UP = 0.43
_C7 = (-0.07, 0.0, 0.48)
_SUPR = (0.09, 0.0, 0.43)
_NECK = (-0.01, 0.0, 0.48)
# Head frame (origin at the neck joint).
_CHIN = (0.10, 0.0, 0.06)
_VERTEX = (0.0, 0.0, 0.28)
# Pelvis frame (origin at mid-hip).
_NAVEL = (0.13, 0.0, 0.13)
# Foot, relative to the ball of the foot on the sole: (forward, up) with the
# foot flat; heel and ankle turn about the ball when the heel lifts.
_TOE = (0.07, 0.02)
_HEEL = (-0.21, 0.025)
_ANKLE = (-0.145, 0.08)

#: Segment lengths of the model (m), as ``(name, length)`` pairs.
SEGMENT_LENGTHS_M: tuple[tuple[str, float], ...] = (
    ("thigh", _THIGH),
    ("shank", _SHANK),
    ("upper_arm", _UPPER_ARM),
    ("forearm", _FOREARM),
    ("hand", _HAND),
    ("hip_width", 2 * _HIP_HALF),
    ("shoulder_width", 2 * _SHOULDER_HALF),
    ("foot", _TOE[0] - _HEEL[0]),
)


# --- smooth analytic building blocks (complex-safe) --------------------------
def _sig(x):
    """Logistic step 0 -> 1 (analytic; accepts complex)."""
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def _steps(u, v0: float, *steps: tuple[float, float, float]):
    """``v0`` plus logistic steps ``(centre, change, width)`` in ``u``."""
    v = v0 + 0.0 * u
    for centre, change, width in steps:
        v = v + change * _sig((u - centre) / width)
    return v


def _bump(u, centre: float, width: float):
    return np.exp(-(((u - centre) / width) ** 2))


def _rad(deg: float) -> float:
    return math.radians(deg)


def _stack3(x, y, z):
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    o, i = 0.0 * a, 1.0 + 0.0 * a
    return np.stack([_stack3(c, -s, o), _stack3(s, c, o), _stack3(o, o, i)], axis=-2)


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    o, i = 0.0 * a, 1.0 + 0.0 * a
    return np.stack([_stack3(i, o, o), _stack3(o, c, -s), _stack3(o, s, c)], axis=-2)


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    o, i = 0.0 * a, 1.0 + 0.0 * a
    return np.stack([_stack3(c, o, s), _stack3(o, i, o), _stack3(-s, o, c)], axis=-2)


def _apply(R, v):
    """``R @ v`` for (N, 3, 3) ``R`` and (3,) or (N, 3) ``v``."""
    v = np.asarray(v)
    if v.ndim == 1:
        return R @ v
    return np.einsum("nij,nj->ni", R, v)


def _norm(v):
    """Euclidean norm over the last axis, complex-step safe (no ``abs``)."""
    return np.sqrt(np.sum(v * v, axis=-1))


# --- the motion, as functions of normalised time u = t / duration -----------
_TURNS = 1.5
# Support phases (in u): right foot leaves at the back / lands at the centre,
# left foot leaves at the back / lands at the front.
_R_OFF, _R_ON, _L_OFF, _L_ON = 0.22, 0.60, 0.50, 0.82
_CONTACT_WIDTH = 0.016  # logistic width of lift-off and touch-down (in u)
_BALL_PLANTS = {
    "r_back": (-0.74, 0.28),
    "l_back": (-0.74, -0.28),
    "r_centre": (0.20, -0.06),
    "l_front": (0.84, 0.20),
}


def _heading(u):
    """Pelvis heading (rad): pi (facing -x) to pi + 3 pi, omega rising linearly."""
    return math.pi + 2.0 * math.pi * _TURNS * (0.5 * u + 0.5 * u * u)


def _forward(a):
    return _stack3(np.cos(a), np.sin(a), 0.0 * a)


def _left(a):
    return _stack3(-np.sin(a), np.cos(a), 0.0 * a)


def _foot_angles(u, side: str):
    """Foot yaw offset from the pelvis heading and heel lift (rad)."""
    if side == "r":
        yaw = _steps(u, _rad(-10), (0.40, _rad(50), 0.06), (0.80, _rad(-45), 0.08))
        lift = _steps(u, _rad(5), (0.12, _rad(20), 0.05), (0.40, _rad(15), 0.06), (0.90, _rad(20), 0.05))
    else:
        yaw = _steps(u, _rad(10), (0.66, _rad(60), 0.06), (0.90, _rad(-25), 0.05))
        lift = _steps(u, _rad(5), (0.30, _rad(25), 0.06), (0.80, _rad(-25), 0.03))
    return yaw, lift


def _foot_points(ball, yaw, lift):
    """Ankle, heel and toe (N, 3) from the ball of the foot, yaw and heel lift."""
    f = _forward(yaw)
    up = np.array([0.0, 0.0, 1.0])
    c, s = np.cos(lift)[:, None], np.sin(lift)[:, None]

    def pitched(p):
        x, z = p
        return ball + (x * c + z * s) * f + (-x * s + z * c) * up

    toe = ball + _TOE[0] * f + _TOE[1] * up
    return pitched(_ANKLE), pitched(_HEEL), toe


def _planted_ankle(u, side: str, plant: str):
    yaw, lift = _foot_angles(u, side)
    ball = _stack3(*_BALL_PLANTS[plant], 0.0 * u)
    return _foot_points(ball, _heading(u) + yaw, lift)[0]


def _support_weights(u):
    """Support weights (first stance, second stance) of the right and left foot."""
    w = _CONTACT_WIDTH
    r = (1.0 - _sig((u - _R_OFF) / w), _sig((u - _R_ON) / w))
    l_ = (1.0 - _sig((u - _L_OFF) / w), _sig((u - _L_ON) / w))
    return r, l_


def _pelvis(u):
    """Mid-hip position (N, 3) and pelvis rotation (N, 3, 3)."""
    psi = _heading(u)
    right, left = -_left(psi), _left(psi)
    ankle_rb = _planted_ankle(u, "r", "r_back")
    ankle_lb = _planted_ankle(u, "l", "l_back")
    ankle_rc = _planted_ankle(u, "r", "r_centre")
    ankle_lf = _planted_ankle(u, "l", "l_front")
    ex = np.array([1.0, 0.0, 0.0])
    # Anchors of the phases: double support at the back, pivot on the left
    # foot (left hip over the left ankle, driving towards the centre), pivot
    # on the right foot, double support at the front.
    a0 = 0.5 * (ankle_rb + ankle_lb) - 0.06 * ex
    a1 = ankle_lb + _HIP_HALF * right + (0.12 + 0.30 * _sig((u - 0.42) / 0.06))[:, None] * ex
    drive = -0.30 * (1.0 - _sig((u - 0.68) / 0.05)) + 0.22 * _sig((u - 0.80) / 0.04)
    a2 = ankle_rc + _HIP_HALF * left + drive[:, None] * ex
    a3 = 0.4 * ankle_rc + 0.6 * ankle_lf
    s1, s2, s3 = _sig((u - 0.14) / 0.04), _sig((u - 0.55) / 0.045), _sig((u - 0.88) / 0.03)
    w = [1.0 - s1, s1 - s2, s2 - s3, s3]
    xy = sum(wk[:, None] * ak for wk, ak in zip(w, (a0, a1, a2, a3), strict=True))
    z = 0.87 - 0.05 * _bump(u, 0.50, 0.18) + 0.02 * _sig((u - 0.93) / 0.03)
    centre = _stack3(xy[:, 0], xy[:, 1], z)
    lean = _rad(15) + _rad(12) * _bump(u, 0.45, 0.2) - _rad(12) * _sig((u - 0.92) / 0.04)
    tilt = -_rad(8) * _bump(u, 0.40, 0.2) + _rad(8) * _sig((u - 0.9) / 0.04)
    R = _rot_z(psi) @ _rot_x(tilt) @ _rot_y(lean)
    return centre, R


def _arm(shoulder, R_thorax, side: float, abduction, horizontal, elbow):
    """Elbow, wrist, hand (N, 3) from the arm's joint angles (rad)."""
    sa, ca = np.sin(abduction), np.cos(abduction)
    sh, ch = np.sin(horizontal), np.cos(horizontal)
    d1 = _stack3(sa * sh, side * sa * ch, -ca)
    n = _stack3(ch, -side * sh, 0.0 * sh)  # horizontal, perpendicular to d1
    d2 = np.cos(elbow)[:, None] * d1 + np.sin(elbow)[:, None] * n
    e = shoulder + _UPPER_ARM * _apply(R_thorax, d1)
    w = e + _FOREARM * _apply(R_thorax, d2)
    h = w + _HAND * _apply(R_thorax, d2)
    return e, w, h


def _knee(hip, ankle, pole):
    """Closed-form two-link inverse kinematics (knee towards ``pole``)."""
    d = ankle - hip
    L = _norm(d)
    u = d / L[:, None]
    a = (_THIGH**2 - _SHANK**2 + L * L) / (2.0 * L)
    b = np.sqrt(_THIGH**2 - a * a)
    p = pole - np.sum(pole * u, axis=-1)[:, None] * u
    p = p / _norm(p)[:, None]
    return hip + a[:, None] * u + b[:, None] * p


def _pose(u):
    """All 23 landmarks (N, 23, 3) at normalised times ``u`` (real or complex)."""
    u = np.asarray(u).ravel()
    psi = _heading(u)
    centre, Rp = _pelvis(u)
    out = {}
    out["r_hip"] = centre + _apply(Rp, (0.0, -_HIP_HALF, 0.0))
    out["l_hip"] = centre + _apply(Rp, (0.0, _HIP_HALF, 0.0))
    out["navel"] = centre + _apply(Rp, _NAVEL)
    # Thorax: twist against the pelvis (shoulders lag, then unwind) and a
    # little side bend.
    twist = (
        -_rad(30) * _sig((u - 0.35) / 0.1)
        - _rad(15) * _bump(u, 0.8, 0.08)
        + _rad(45) * _sig((u - 0.92) / 0.035)
    )
    bend = _rad(6) * np.sin(2 * math.pi * u)
    Rt = Rp @ _rot_z(twist) @ _rot_x(bend)
    lumbar = centre + _apply(Rp, (0.0, 0.0, _LUMBAR_UP))
    out["r_shoulder"] = lumbar + _apply(Rt, (0.0, -_SHOULDER_HALF, _SHOULDER_UP))
    out["l_shoulder"] = lumbar + _apply(Rt, (0.0, _SHOULDER_HALF, _SHOULDER_UP))
    out["cervicale"] = lumbar + _apply(Rt, _C7)
    out["suprasternale"] = lumbar + _apply(Rt, _SUPR)
    Rh = Rt @ _rot_z(-0.4 * twist) @ _rot_y(_rad(5) + _rad(5) * np.sin(3 * u))
    neck = lumbar + _apply(Rt, _NECK)
    out["chin"] = neck + _apply(Rh, _CHIN)
    out["head_vertex"] = neck + _apply(Rh, _VERTEX)
    # Arms: the right arm trails behind the shoulder line and sweeps through
    # at the end; the left arm leads across the chest, then pulls in.
    r_abd = _rad(85) + _rad(5) * np.sin(2 * math.pi * u)
    r_hor = _steps(u, _rad(-30), (0.40, _rad(-25), 0.1), (0.93, _rad(75), 0.035))
    r_elb = _rad(12) + _rad(5) * _bump(u, 0.5, 0.2)
    l_abd = _steps(u, _rad(80), (0.85, _rad(-25), 0.05))
    l_hor = _steps(u, _rad(30), (0.40, _rad(20), 0.1), (0.88, _rad(-80), 0.04))
    l_elb = _steps(u, _rad(35), (0.85, _rad(55), 0.05))
    out["r_elbow"], out["r_wrist"], out["r_hand"] = _arm(out["r_shoulder"], Rt, -1.0, r_abd, r_hor, r_elb)
    out["l_elbow"], out["l_wrist"], out["l_hand"] = _arm(out["l_shoulder"], Rt, 1.0, l_abd, l_hor, l_elb)
    # Feet: planted while supporting, following the hip while swinging.
    (r1, r2), (l1, l2) = _support_weights(u)
    for side, (w1, w2), plants, hip, offset in (
        ("r", (r1, r2), ("r_back", "r_centre"), out["r_hip"], (0.10, -0.08)),
        ("l", (l1, l2), ("l_back", "l_front"), out["l_hip"], (0.10, 0.08)),
    ):
        yaw, lift = _foot_angles(u, side)
        yaw = psi + yaw
        swing = 1.0 - w1 - w2
        target = hip[:, :2] + offset[0] * _forward(psi)[:, :2] + offset[1] * _left(psi)[:, :2]
        p1 = np.asarray(_BALL_PLANTS[plants[0]])
        p2 = np.asarray(_BALL_PLANTS[plants[1]])
        ball_xy = w1[:, None] * p1 + w2[:, None] * p2 + swing[:, None] * target
        ball = _stack3(ball_xy[:, 0], ball_xy[:, 1], 0.16 * swing)
        ankle, heel, toe = _foot_points(ball, yaw, lift)
        out[f"{side}_ankle"], out[f"{side}_heel"], out[f"{side}_toe"] = ankle, heel, toe
        pole = _forward(yaw) + 0.5 * _forward(psi)
        out[f"{side}_knee"] = _knee(hip, ankle, pole)
    return np.stack([out[name] for name in LANDMARKS], axis=1)


# --- public functions ---------------------------------------------------------
def _check_times(t_s, duration_s) -> tuple[np.ndarray, float]:
    t = np.asarray(t_s, dtype=float)
    if t.ndim > 1:
        raise ValueError(f"t_s: expected a scalar or a 1-D array of times, got shape {t.shape}")
    t = np.atleast_1d(t)
    if not np.all(np.isfinite(t)):
        raise ValueError("t_s: expected finite times (s)")
    if isinstance(duration_s, bool) or not isinstance(duration_s, (int, float, np.integer, np.floating)):
        raise TypeError(f"duration_s: expected a number, got {type(duration_s).__name__}")
    duration_s = float(duration_s)
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s: expected a positive duration (s), got {duration_s}")
    return t, duration_s


_COMPLEX_STEP_S = 1e-20
# 8th-order central first-difference weights for offsets 1..4 (antisymmetric).
_D1_WEIGHTS = (4.0 / 5.0, -1.0 / 5.0, 4.0 / 105.0, -1.0 / 280.0)
_ACC_STEP_S = 5e-4


def _velocity(t: np.ndarray, duration_s: float) -> np.ndarray:
    h = _COMPLEX_STEP_S
    return _pose((t + 1j * h) / duration_s).imag / h


def body_positions(t_s, *, duration_s: float = DEFAULT_DURATION_S) -> np.ndarray:
    """Landmark positions of the synthetic athlete.

    Parameters
    ----------
    t_s : float or (T,) float, s
        Times; the turn runs from 0 to ``duration_s`` (the motion is defined
        for any time, but only that interval is checked for plausibility).
    duration_s : float, s
        Duration of the turn; the motion is time-scaled, its path does not
        change.

    Returns
    -------
    (T, 23, 3) float, m
        World positions, in the order of :data:`LANDMARKS`.

    Examples
    --------
    >>> x = body_positions(0.0)
    >>> round(float(x[0, 0, 2]), 2)  # head vertex height at the start (leaning forward)
    1.68
    """
    t, duration_s = _check_times(t_s, duration_s)
    return _pose(t / duration_s).real


def body_velocities(t_s, *, duration_s: float = DEFAULT_DURATION_S) -> np.ndarray:
    """Exact landmark velocities (complex-step derivative of :func:`body_positions`).

    Parameters
    ----------
    t_s : float or (T,) float, s
    duration_s : float, s

    Returns
    -------
    (T, 23, 3) float, m/s
        Exact to rounding (relative error ~1e-15).
    """
    t, duration_s = _check_times(t_s, duration_s)
    return _velocity(t, duration_s)


def body_accelerations(
    t_s, *, duration_s: float = DEFAULT_DURATION_S, step_s: float | None = None
) -> np.ndarray:
    """Landmark accelerations, differentiating the exact velocities.

    Parameters
    ----------
    t_s : float or (T,) float, s
    duration_s : float, s
    step_s : float, s, optional
        Step of the 8th-order central difference of the complex-step
        velocities; the default, 0.5 ms scaled by ``duration_s / 1.2``, gives
        an error below 1e-9 m/s^2 for the default duration (the error scales
        as the acceleration does).

    Returns
    -------
    (T, 23, 3) float, m/s^2
    """
    t, duration_s = _check_times(t_s, duration_s)
    if step_s is None:
        step_s = _ACC_STEP_S * duration_s / DEFAULT_DURATION_S
    if (
        isinstance(step_s, bool)
        or not isinstance(step_s, (int, float))
        or not (math.isfinite(step_s) and 0 < step_s <= 0.01 * duration_s)
    ):
        raise ValueError(f"step_s: expected a step in (0, duration_s / 100] s, got {step_s!r}")
    acc = np.zeros(t.shape + (len(LANDMARKS), 3))
    for k, wk in enumerate(_D1_WEIGHTS, start=1):
        acc += wk * (_velocity(t + k * step_s, duration_s) - _velocity(t - k * step_s, duration_s))
    return acc / step_s


def body_motion(t_s, *, duration_s: float = DEFAULT_DURATION_S) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, velocities and accelerations at once.

    Parameters
    ----------
    t_s : float or (T,) float, s
    duration_s : float, s

    Returns
    -------
    positions : (T, 23, 3) float, m
    velocities : (T, 23, 3) float, m/s
    accelerations : (T, 23, 3) float, m/s^2
    """
    return (
        body_positions(t_s, duration_s=duration_s),
        body_velocities(t_s, duration_s=duration_s),
        body_accelerations(t_s, duration_s=duration_s),
    )


def foot_support(t_s, *, duration_s: float = DEFAULT_DURATION_S) -> np.ndarray:
    """How much each foot is planted (1) or swinging (0).

    Parameters
    ----------
    t_s : float or (T,) float, s
    duration_s : float, s

    Returns
    -------
    (T, 2) float
        Support weight of the right (column 0) and left (column 1) foot,
        in ``[0, 1]``; above 0.5 the foot is on the ground.

    Examples
    --------
    >>> np.round(foot_support([0.0, 0.4, 0.66, 1.2]), 2).tolist()  # double, left, flight, double
    [[1.0, 1.0], [0.0, 1.0], [0.04, 0.04], [1.0, 1.0]]
    """
    t, duration_s = _check_times(t_s, duration_s)
    (r1, r2), (l1, l2) = _support_weights(t / duration_s)
    return np.stack([r1 + r2, l1 + l2], axis=-1)
