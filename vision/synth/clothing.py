"""The athlete's clothing: textures fixed in the segments' own frames, so they move with them.

:func:`clothing_albedo` gives the renderer (``draw_body(albedo=...)``) the
grey level (albedo, 8-bit scale, before shading) of every pixel of every
segment. A pixel at offset ``(ox, oy)`` from the nearest point of its
capsule's projected axis, where the projected radius is ``r``, sees the
surface point

    P = A + t (B - A) + r_m(t) n,    n = R^T (ox / r, oy / r, -sqrt(1 - (ox^2 + oy^2) / r^2))

(``A, B`` the capsule's ends, ``r_m`` its radius in metres, ``R`` the
camera's rotation; exact for a sphere and, cameras being far, very nearly
so for a cylinder). The albedo is a *solid texture*: a function of ``P``
expressed in a frame that moves with the body part it belongs to, so the
texture rotates and bends with the segments, is continuous across capsules
of one garment, and no camera sees a texture another does not:

* shirt (torso halves and shoulder girdle; the thorax frame: mid-shoulder
  origin, ``z`` up the trunk, ``y`` to the left shoulder, ``x`` forward): a
  diagonal sash, side seams, a bib number on the chest and the back (seven
  segment digits), folds and creases;
* shorts (the pelvis frame, from the hips and the navel; and the top 0.2 m
  of the thighs): waistband, side stripes, hems, folds;
* skin (arms, hands, neck, legs) with a faint mottle; the head has hair on
  the top and back and a darker band at the eyes;
* socks (the lowest 0.13 m of the shanks) and shoes (feet: upper, dark
  sole, three stripes on each side, laces).

Edges are anti-aliased over the pixel's footprint on the surface
(``depth / fx``, divided by the foreshortening ``sqrt(1 - rho^2)``). The
kit's grey levels and the bib number come from ``seed``; ``"light"`` is the
same kit in white (for dark markers).
"""

from __future__ import annotations

import math

import numpy as np

from calib import Camera, check_camera

from .body import LANDMARKS
from .segments import Segment, segment_endpoints

__all__ = ["CLOTHING", "clothing_albedo"]

#: The kinds of clothing (``SynthSettings.clothing``).
CLOTHING = ("plain", "kit", "light")
_IDX = {name: k for k, name in enumerate(LANDMARKS)}
_STREAM_KIT = 7
_SHORTS_LEG_M = 0.20  # shorts cover the top of the thighs
_WAIST_M = 0.10  # waistband height above the hip centres (pelvis frame)
_SOCK_M = 0.13  # sock height above the ankle joint
# Seven-segment digits: which of the segments a, b, c, d, e, f, g are lit.
_DIGITS = ("abcdef", "bc", "abdeg", "abcdg", "bcfg", "acdfg", "acdefg", "abc", "abcdefg", "abcdfg")


def _unit(v):
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _perp(v, axis):
    """The part of ``v`` perpendicular to the unit vector ``axis``, normalised."""
    return _unit(v - (v @ axis) * axis)


def _frame(origin, up, lateral):
    """A frame (origin, rows x forward / y lateral / z up) from an up vector and a lateral hint."""
    z = _unit(up)
    y = _perp(lateral, z)
    return origin, np.stack([np.cross(y, z), y, z])


def _step(d, w):
    """Anti-aliased indicator of ``d > 0`` over an edge of width ``w``."""
    return np.clip(d / w + 0.5, 0.0, 1.0)


def _band(d, half, w):
    """Anti-aliased indicator of ``|d| < half``."""
    return _step(half - np.abs(d), w)


def _mix(base, value, amount):
    return base + amount * (value - base)


class _Kit:
    """The grey levels of one athlete's kit (drawn from the seed)."""

    def __init__(self, kind: str, seed: int):
        rng = np.random.default_rng([int(seed), _STREAM_KIT])
        u = rng.uniform(size=12)
        if kind == "light":
            self.shirt, self.stripe, self.shorts = 205 + 12 * u[0], 120 + 30 * u[1], 190 + 15 * u[2]
        else:
            self.shirt, self.stripe, self.shorts = 55 + 30 * u[0], 165 + 40 * u[1], 35 + 25 * u[2]
        self.skin = 140 + 30 * u[3]
        self.hair = 30 + 25 * u[4]
        self.shoe = 170 + 45 * u[5]
        self.sole = 40 + 25 * u[6]
        self.sock = 200 + 25 * u[7]
        self.bib, self.ink = 222.0, 25.0
        self.number = str(int(rng.integers(10, 1000)))
        self.sash_angle = math.radians(55 + 20 * u[8]) * (1 if u[9] < 0.5 else -1)
        self.folds = rng.uniform(0, 2 * math.pi, (3, 3))  # per fold: phase, wave-vector polar and azimuth angles
        self.fold_lambda = 0.06 + 0.08 * rng.uniform(size=3)


def _folds(kit, p, amount):
    """Shading of folds and creases at local points ``p`` (3 arrays, m): a factor near 1."""
    out = 1.0
    for j in range(3):
        a, b = kit.folds[j, 1:3]  # the wave vector's polar and azimuthal angles
        k = 2 * math.pi / kit.fold_lambda[j]
        phase = k * (math.sin(a) * math.cos(b) * p[0] + math.sin(a) * math.sin(b) * p[1] + math.cos(a) * p[2])
        wave = np.cos(phase + kit.folds[j, 0])
        out = out * (1.0 + amount * wave) - 2.5 * amount * np.maximum(wave, 0.0) ** 12  # a crease on each ridge
    return out


def _digits(kit, a, b, w, width=0.05, height=0.09, stroke=0.014):
    """Ink of the bib number at bib coordinates ``a`` (right, m, centred) and ``b`` (up, m, centred)."""
    ink = np.zeros(np.broadcast(a, b).shape)
    n = len(kit.number)
    pitch = width + 0.022
    h = height / 2
    for i, ch in enumerate(kit.number):
        ca = a - (i - (n - 1) / 2) * pitch
        lit = _DIGITS[int(ch)]
        bars = {
            "a": (0.0, h, width / 2, stroke / 2), "d": (0.0, -h, width / 2, stroke / 2),
            "g": (0.0, 0.0, width / 2, stroke / 2),
            "b": (width / 2, h / 2, stroke / 2, h / 2), "c": (width / 2, -h / 2, stroke / 2, h / 2),
            "f": (-width / 2, h / 2, stroke / 2, h / 2), "e": (-width / 2, -h / 2, stroke / 2, h / 2),
        }
        for name in lit:
            x0, y0, hx, hy = bars[name]
            ink = np.maximum(ink, _band(ca - x0, hx, w) * _band(b - y0, hy, w))
    return ink


def _shirt(kit, q, w):
    """The shirt at thorax-frame points ``q`` (m)."""
    x, y, z = q
    g = np.full(np.shape(x), kit.shirt)
    ca, sa = math.cos(kit.sash_angle), math.sin(kit.sash_angle)
    g = _mix(g, kit.stripe, _band(ca * y + sa * (z + 0.22), 0.045, w))  # a diagonal sash, front and back
    g = _mix(g, 0.75 * kit.shirt, _band(x, 0.005, w) * _step(np.abs(y) - 0.07, w))  # side seams
    for side in (1.0, -1.0):  # the bib, front and back
        on = _band(y, 0.115, w) * _band(z + 0.23, 0.09, w) * _step(side * x - 0.03, w)
        ink = _digits(kit, side * y, z + 0.23, w)  # read from the front or the back
        g = _mix(g, _mix(kit.bib, kit.ink, ink), on)
    return g * _folds(kit, q, 0.05)


def _shorts(kit, q, w):
    """The shorts at pelvis-frame points ``q`` (m)."""
    x, y, z = q
    g = np.full(np.shape(x), kit.shorts)
    g = _mix(g, kit.stripe, _band(x, 0.012, w) * _step(np.abs(y) - 0.08, w))  # side stripes
    g = _mix(g, 0.6 * kit.shorts + 10.0, _band(z - _WAIST_M, 0.012, w))  # waistband
    return g * _folds(kit, q, 0.06)


def _skin(kit, q, w, base=None):
    """Skin, with a faint low-frequency mottle."""
    base = kit.skin if base is None else base
    x, y, z = q
    mottle = 0.025 * (np.sin(41.0 * x + 3.0 * z + 1.0) + np.sin(37.0 * y - 29.0 * z + 2.0))
    return base * (1.0 + mottle)


class _Part:
    """One segment's geometry in the world and the camera, and its garment."""

    def __init__(self, seg: Segment, ends, ends_cam, garment):
        self.a, self.b = ends[0], ends[1]
        self.za, self.zb = float(ends_cam[0, 2]), float(ends_cam[1, 2])
        self.ra, self.rb = seg.radius_a_m, seg.radius_b_m
        self.length = float(np.linalg.norm(self.b - self.a))
        self.garment = garment


def _frames(x):
    """The thorax, pelvis and head frames of one pose (``x``: (23, 3) m)."""
    rs, ls, rh, lh = (x[_IDX[n]] for n in ("r_shoulder", "l_shoulder", "r_hip", "l_hip"))
    mid_s, mid_h = 0.5 * (rs + ls), 0.5 * (rh + lh)
    thorax = _frame(mid_s, mid_s - mid_h, ls - rs)
    y = _unit(lh - rh)
    e = _perp(x[_IDX["navel"]] - mid_h, y)  # 45 deg between forward and up in the pelvis
    ye = np.cross(y, e)
    pelvis = (mid_h, np.stack([(e + ye) / math.sqrt(2), y, (e - ye) / math.sqrt(2)]))
    chin, vertex = x[_IDX["chin"]], x[_IDX["head_vertex"]]
    head = _frame(0.5 * (chin + vertex), vertex - chin, thorax[1][1])
    return thorax, pelvis, head


def _local(frame, p):
    o, F = frame
    d = [p[i] - o[i] for i in range(3)]
    return [F[r, 0] * d[0] + F[r, 1] * d[1] + F[r, 2] * d[2] for r in range(3)]


def _limb_frame(x, seg_a, seg_b, toward):
    """A limb's frame: origin at end ``a``, ``z`` along the limb, ``x`` towards a third landmark."""
    a, b, c = x[_IDX[seg_a]], x[_IDX[seg_b]], x[_IDX[toward]]
    z = _unit(b - a)
    xx = _perp(c - a, z)
    return a, np.stack([xx, np.cross(z, xx), z])


def _garments(kit, x):
    """The garment function of each named segment: ``f(P, u_m, w_m) -> grey``."""
    thorax, pelvis, head = _frames(x)

    def torso(p, u, w):
        qs, qp = _local(thorax, p), _local(pelvis, p)
        shorts = _step(_WAIST_M + 0.012 - qp[2], w)
        return _mix(_shirt(kit, qs, w), _shorts(kit, qp, w), shorts)

    def girdle(p, u, w):
        return _shirt(kit, _local(thorax, p), w)

    def head_fn(p, u, w):
        q = _local(head, p)
        r = np.maximum(np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2), 1e-6)
        fwd, up = q[0] / r, q[2] / r
        hair = _step(np.maximum(0.25 + 0.35 * up - fwd, up - 0.6), 0.08 + w / r)
        eyes = _band(up - 0.08, 0.09, w / r) * _step(fwd - 0.75, w / r)
        g = _mix(_skin(kit, q, w), kit.hair, hair)
        return _mix(g, 0.7 * kit.skin, eyes * (1 - hair))

    def skin(frame, base=None):
        return lambda p, u, w: _skin(kit, _local(frame, p), w, base)

    def thigh(side):
        frame = _limb_frame(x, f"{side}_hip", f"{side}_knee", f"{side}_ankle")
        sign = 1.0 if side == "l" else -1.0

        def fn(p, u, w):
            q = _local(frame, p)
            shorts = _step(_SHORTS_LEG_M - u, w)
            g = _mix(kit.shorts, kit.stripe, _band(q[0], 0.012, w) * _step(sign * q[1], w))
            g = _mix(g, kit.stripe, _band(u - _SHORTS_LEG_M + 0.012, 0.008, w)) * _folds(kit, q, 0.05)
            return _mix(_skin(kit, q, w), g, shorts)
        return fn

    def shank(side):
        frame = _limb_frame(x, f"{side}_knee", f"{side}_ankle", f"{side}_hip")
        length = float(np.linalg.norm(x[_IDX[f"{side}_ankle"]] - x[_IDX[f"{side}_knee"]]))

        def fn(p, u, w):
            q = _local(frame, p)
            sock = _step(u - (length - _SOCK_M), w)
            g = _mix(kit.sock, 0.8 * kit.sock, _band(u - (length - _SOCK_M) - 0.015, 0.008, w))
            return _mix(_skin(kit, q, w), g, sock)
        return fn

    def shoe(side, end):
        frame = _limb_frame(x, f"{side}_ankle", f"{side}_{end}", f"{side}_knee")

        def fn(p, u, w):
            q = _local(frame, p)
            r = np.maximum(np.hypot(q[0], q[1]), 1e-6)
            g = np.full(np.shape(u), kit.shoe)
            stripes = _band(np.mod(u + 0.8 * q[0] + 0.0175, 0.035) - 0.0175, 0.006, w)
            g = _mix(g, kit.sole + 20.0, stripes * _step(np.abs(q[1]) / r - 0.45, 0.1) * _band(u - 0.09, 0.05, w))
            if end == "toe":
                g = _mix(g, kit.sole, _band(np.mod(u + 0.01, 0.02) - 0.01, 0.003, w) * _step(q[0] / r - 0.8, 0.1)
                         * _band(u - 0.07, 0.04, w))  # laces
            return _mix(g, kit.sole, _step(-q[0] / r - 0.55, 0.1))  # the sole
        return fn

    out = {"head": head_fn, "neck": skin(head), "r_torso": torso, "l_torso": torso, "shoulders": girdle}
    for side in ("r", "l"):
        out[f"{side}_upper_arm"] = skin(_limb_frame(x, f"{side}_shoulder", f"{side}_elbow", f"{side}_wrist"))
        out[f"{side}_forearm"] = skin(_limb_frame(x, f"{side}_elbow", f"{side}_wrist", f"{side}_shoulder"))
        out[f"{side}_hand"] = skin(_limb_frame(x, f"{side}_wrist", f"{side}_hand", f"{side}_elbow"),
                                   kit.skin * 1.05)
        out[f"{side}_thigh"] = thigh(side)
        out[f"{side}_shank"] = shank(side)
        out[f"{side}_instep"] = shoe(side, "toe")
        out[f"{side}_rearfoot"] = shoe(side, "heel")
    return out


def clothing_albedo(kind: str, positions_m, camera: Camera, *, segments, seed: int = 0):
    """The grey level of each segment's surface at one frame, for ``draw_body(albedo=...)``.

    Parameters
    ----------
    kind : str
        One of :data:`CLOTHING`; ``"plain"`` gives None (the renderer's
        uniform grey capsules).
    positions_m : (23, 3) float, m
        The landmarks at this frame.
    camera : calib.Camera
    segments : tuple of Segment
        The capsules drawn (their names choose the garments; a segment of
        another name is skin).
    seed : int
        Seed of the kit's grey levels and bib number.

    Returns
    -------
    callable or None
        ``albedo(s, t, ox, oy, r_px)`` -> grey levels (8-bit scale) at the
        pixels of segment ``s`` whose nearest point on the projected axis
        is at parameter ``t`` (0 at end ``a``, 1 at ``b``), offset ``(ox,
        oy)`` px from it where the projected radius is ``r_px``.

    Examples
    --------
    >>> from vision.synth import SynthSettings, body_positions, build_cameras, SEGMENTS
    >>> cam = build_cameras(SynthSettings())[0]
    >>> f = clothing_albedo("kit", body_positions(0.0)[0], cam, segments=SEGMENTS)
    >>> g = f(2, np.full((2, 2), 0.5), np.zeros((2, 2)), np.zeros((2, 2)), np.full((2, 2), 20.0))
    >>> g.shape, bool(np.all((g > 0) & (g < 255)))
    ((2, 2), True)
    """
    if kind not in CLOTHING:
        raise ValueError(f"kind: expected one of {', '.join(CLOTHING)}, got {kind!r}")
    if kind == "plain":
        return None
    camera = check_camera(camera)
    x = np.asarray(positions_m, dtype=float)
    if x.shape != (len(LANDMARKS), 3):
        raise ValueError(f"positions_m: expected shape ({len(LANDMARKS)}, 3) (one frame), got {x.shape}")
    if not isinstance(segments, (tuple, list)) or not all(isinstance(g, Segment) for g in segments):
        raise TypeError("segments: expected a tuple of vision.synth.Segment")
    kit = _Kit(kind, seed)
    garments = _garments(kit, x)
    ends = segment_endpoints(x[None], segments=tuple(segments))[0]
    ends_cam = ends @ camera.R.T + camera.t
    fallback = garments["neck"]
    parts = [_Part(seg, ends[s], ends_cam[s], garments.get(seg.name, fallback)) for s, seg in enumerate(segments)]
    R, fx = camera.R, camera.fx_px

    def albedo(s, t, ox, oy, r_px):
        part = parts[s]
        inv = 1.0 / np.maximum(r_px, 1e-9)
        nx, ny = ox * inv, oy * inv
        nz = -np.sqrt(np.clip(1.0 - nx * nx - ny * ny, 0.0, 1.0))
        r_m = part.ra + t * (part.rb - part.ra)
        p = [part.a[i] + t * (part.b[i] - part.a[i]) + r_m * (R[0, i] * nx + R[1, i] * ny + R[2, i] * nz)
             for i in range(3)]
        footprint = (part.za + t * (part.zb - part.za)) / fx / np.maximum(-nz, 0.25)
        return part.garment(p, t * part.length, footprint)

    return albedo
