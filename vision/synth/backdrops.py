"""What stands behind the circle: the backdrop and the light of the venue (``SynthSettings.background``).

:func:`dress_background` changes the ground and the backdrop that
:func:`~vision.synth.render_background` computed:

* ``"today"``: unchanged (a textured wall and ground);
* ``"crowd"``: the backdrop cylinder carries stands (rows 0.8 m high, seats
  0.55 m apart, three in four taken by a spectator, one in seven of them
  standing: a shirt of any grey, a head, hair or a white cap), advertising
  boards 1.1 m high along the bottom
  (panels of block letters) and, in one seat in eight, a marker-like blob
  (a bright disk in a dark ring, 0.1 to 0.2 m in radius: a flag, a lamp, a
  white cap), all painted on the world (the same in every camera), softened
  a little (out of focus) and hazed 20 % towards grey 130;
* ``"dark"``: a dark hall or a night meeting: the backdrop at 15 % and the
  ground at 45 % of their grey levels.

Shapes are anti-aliased over each pixel's footprint on the backdrop. Each
seat's content comes from a hash of its row, its seat and ``seed``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BACKGROUNDS", "dress_background"]

#: The kinds of background (``SynthSettings.background``).
BACKGROUNDS = ("today", "crowd", "dark")
_BOARD_TOP_M, _STANDS_BASE_M, _ROW_M, _SEAT_M, _ROOF_M = 1.1, 1.3, 0.8, 0.55, 14.0
_PANEL_M, _LETTER_M = 6.0, 0.55
_HAZE = 0.2  # the stands are 150 m or more away
_M1, _M2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)


def _hash(i, j, channel: int, seed: int):
    """Uniform numbers in [0, 1) from integer cells ``i, j`` (splitmix64)."""
    z = (np.asarray(i, dtype=np.int64).view(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
         + np.asarray(j, dtype=np.int64).view(np.uint64) * np.uint64(0xD1B54A32D192ED03)
         + np.uint64((channel * 0x632BE59BD9B4E019 + seed * 0x8CB92BA72F3D8DD7) % 2**64))
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) * 2.0**-53


def _step(d, w):
    return np.clip(d / w + 0.5, 0.0, 1.0)


def _box(a, b, half_a, half_b, w):
    return _step(half_a - np.abs(a), w) * _step(half_b - np.abs(b), w)


def _disk(a, b, r, w):
    return _step(r - np.hypot(a, b), w)


def _blob(a, b, half_a, half_b, w):
    """A rounded box (superellipse of power 4), anti-aliased."""
    rho = ((a / half_a) ** 4 + (b / half_b) ** 4) ** 0.25
    return _step((1.0 - rho) * np.minimum(half_a, half_b), w)


def _mix(base, value, amount):
    return base + amount * (value - base)


def _boards(s, z, w, seed):
    panel = np.floor(s / _PANEL_M)
    grey = 30.0 + 200.0 * _hash(panel, 0, 1, seed)
    ink = np.where(grey > 130.0, grey - 110.0, grey + 110.0)
    letter = np.floor(s / _LETTER_M)
    a = s - (letter + 0.5) * _LETTER_M
    b = z - 0.55
    shape = _hash(letter, 0, 2, seed)
    strokes = _box(a + 0.12, b, 0.035, 0.3, w)  # every letter has a left stem
    strokes = np.maximum(strokes, _box(a, b - 0.265, 0.15, 0.035, w) * (shape > 0.3))
    strokes = np.maximum(strokes, _box(a, b, 0.15, 0.035, w) * (shape > 0.55))
    strokes = np.maximum(strokes, _box(a + 0.03, b + 0.265, 0.15, 0.035, w) * (shape < 0.7))
    strokes = np.maximum(strokes, _box(a - 0.12, b + 0.13, 0.035, 0.17, w) * (shape > 0.8))
    used = _step(_PANEL_M / 2 - 0.4 - np.abs(s - (panel + 0.5) * _PANEL_M), w)
    g = _mix(grey, ink, strokes * used)
    edge = _step(0.04 - np.abs(s - panel * _PANEL_M), w)  # dark joints between panels
    return _mix(g, 20.0, edge)


def _stands(s, z, w, seed):
    row = np.floor((z - _STANDS_BASE_M) / _ROW_M)
    cz = z - _STANDS_BASE_M - row * _ROW_M
    shift = 0.5 * _SEAT_M * np.mod(row, 2)
    seat = np.floor((s + shift) / _SEAT_M)
    cs = s + shift - (seat + 0.5) * _SEAT_M
    h = [_hash(seat, row, c, seed) for c in range(10)]
    g = 80.0 + 25.0 * h[0]  # seats and steps
    g = _mix(g, 30.0, _step(0.05 - cz, w))
    taken = h[1] < 0.75
    dx = 0.08 * (h[2] - 0.5)
    lift = np.where(h[3] < 0.15, 0.25, 0.0)  # one in seven stands up
    body = _blob(cs - dx, cz - 0.3 - 0.5 * lift, 0.17 + 0.05 * h[3], 0.3 + 0.5 * lift, w) * taken
    g = _mix(g, 25.0 + 210.0 * h[4], body)
    r_head = 0.095 + 0.025 * h[5]
    hx, hz = cs - dx - 0.04 * (h[6] - 0.5), cz - 0.66 - lift
    head = _disk(hx, hz, r_head, w) * taken
    skin = 100.0 + 80.0 * h[7]
    top = np.where(h[8] < 0.15, 240.0, 35.0)  # a white cap, or hair
    g = _mix(g, _mix(skin, top, _step(hz - 0.2 * r_head, w)), head)
    blob = h[9] < 0.125
    rb = 0.10 + 0.10 * _hash(seat, row, 11, seed)
    bx = cs - 0.35 * _SEAT_M * (_hash(seat, row, 12, seed) - 0.5)
    bz = cz - 0.25 - 0.35 * _hash(seat, row, 13, seed)
    g = _mix(g, 25.0, _disk(bx, bz, rb, w) * blob)
    g = _mix(g, 240.0, _disk(bx, bz, 0.6 * rb, w) * blob)
    return g


def dress_background(kind: str, ground, back, s_m, z_m, footprint_m, *, seed: int = 0):
    """The ground and the backdrop of a venue.

    Parameters
    ----------
    kind : str
        One of :data:`BACKGROUNDS`.
    ground, back : (H, W) float, grey levels
        The ground and the backdrop as every pixel would see them.
    s_m, z_m : (H, W) float, m
        Where each pixel's ray meets the backdrop cylinder: arc length
        around it (clockwise seen from above, so that writing reads left to
        right from inside) and height.
    footprint_m : (H, W) float, m
        Size of each pixel on the backdrop (for anti-aliasing).
    seed : int

    Returns
    -------
    ground, back : (H, W) float
        ``ground`` and ``back`` themselves for ``"today"``.

    Examples
    --------
    >>> s, z = np.meshgrid(np.linspace(0, 20, 400), np.linspace(0, 8, 160))
    >>> g, b = dress_background("crowd", np.zeros_like(s), np.zeros_like(s), s, z, np.full_like(s, 0.05))
    >>> round(float(b.std()), 0) > 20
    True
    """
    if kind not in BACKGROUNDS:
        raise ValueError(f"kind: expected one of {', '.join(BACKGROUNDS)}, got {kind!r}")
    if kind == "today":
        return ground, back
    if kind == "dark":
        return 0.45 * ground, 0.15 * back
    s = np.asarray(s_m, dtype=float)
    z = np.asarray(z_m, dtype=float)
    w = np.maximum(1.5 * np.asarray(footprint_m, dtype=float), 1e-6)  # a little out of focus
    stands = _stands(s, z, w, seed)
    stands = _mix(stands, 35.0, _step(z - _ROOF_M, w))  # the shade under the roof
    g = _mix(_boards(s, z, w, seed), 40.0, _step(z - _BOARD_TOP_M, w))  # the wall above the boards
    g = _mix(g, stands, _step(z - _STANDS_BASE_M, w))
    g = _mix(g, 130.0, _HAZE)
    g = _mix(np.asarray(back, dtype=float), g, _step(z, w))
    return ground, g
