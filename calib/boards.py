"""Calibration boards: their specification, their corners in the board's frame, and finding them in an image.

Two kinds of board, named by a one-line specification (:func:`parse_board_spec`):

* ``checkerboard:COLSxROWS:SQUARE_M`` -- ``COLS x ROWS`` **inner corners**
  (OpenCV's ``patternSize``), squares of ``SQUARE_M`` metres. Corner ``k``
  is ``(i, j) = (k % COLS, k // COLS)`` at ``(i * SQUARE_M, j * SQUARE_M,
  0)`` m: the first corner at the origin, ``x`` along a row (fastest), ``z``
  into the board (away from a camera that sees its printed face).
* ``charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT[:legacy][:ids=N]`` -- an OpenCV
  ChArUco board of ``COLS x ROWS`` **squares** (OpenCV's ``CharucoBoard((COLS,
  ROWS), SQUARE_M, MARKER_M, dictionary)``), ArUco markers of ``MARKER_M``
  from the predefined dictionary ``DICT`` (``DICT_4X4_50``, ``5X5_100``, ...,
  case-insensitive, ``DICT_`` optional). Its ``(COLS - 1) x (ROWS - 1)``
  chessboard corners keep OpenCV's ids and object points exactly
  (``board.getChessboardCorners()[id]``: corner ``id`` at ``((id % (COLS - 1)
  + 1) SQUARE_M, (id // (COLS - 1) + 1) SQUARE_M, 0)``, the origin at the
  board's outer corner next to marker 0). ``legacy`` sets OpenCV's legacy
  pattern (``setLegacyPattern(True)``: boards made with OpenCV before 4.6.0,
  whose layout differs when ``ROWS`` is even, e.g. Anipose's and old
  ``aruco`` boards); the default is the current pattern. ``ids=N`` numbers
  the markers from ``N`` instead of 0 (several boards in one scene).

**Checkerboard detection** (:func:`detect_checkerboard`): OpenCV's
sector-based detector (``findChessboardCornersSB``, exhaustive search), and
where it fails the classic one (``findChessboardCorners``, adaptive
threshold); then one corner order, whichever found the board (see below), and
the same sub-pixel refinement for both (``cornerSubPix``, a window of 0.3
corner spacings). A detection whose refined corners do not form a smooth grid
(:func:`grid_is_regular`: a corner put on the board's edge when part of it is
out of view) is refused and the next detector tried. On the Pose2Sim demo's 28 lens photos the two together find
the board in 26 (the other two show it edge-on and cut by the image border;
``benchmarks/results/rig_calibration.md``).

**Corner order.** A detector may number the corners from either end, so the
same physical corner would get different numbers in different cameras. The
order is made unique: (1) the corners run so that, in the image, a row
(``x`` on the board) turns clockwise into a column (``y``), as a board seen
from its printed face does (``z`` into the board); (2) of the two orders
left, related by a half turn, the one whose first square (between corners
0, 1, ``COLS`` and ``COLS + 1``) is dark. (2) decides only when ``COLS +
ROWS`` is odd (e.g. 9x6, 4x7); a board with ``COLS + ROWS`` even looks the
same after a half turn (:attr:`BoardSpec.symmetric`), and a rig calibration
refuses it.

**ChArUco detection** (:func:`detect_charuco`): ``cv2.aruco.CharucoDetector(
board).detectBoard(image)`` (OpenCV 5), each corner then refined by
``cornerSubPix`` in a window clear of the markers; the ids it returns index
:attr:`BoardSpec.object_points_m`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = [
    "BoardSpec",
    "BoardView",
    "parse_board_spec",
    "checkerboard_object_points",
    "charuco_board",
    "detect_board",
    "detect_checkerboard",
    "detect_charuco",
    "board_views_array",
    "canonical_corner_order",
    "grid_is_regular",
    "grey_uint8",
    "refine_corners",
]

_KINDS = ("checkerboard", "charuco")
#: Frames whose longer side exceeds this are first searched at half size (px).
_HALF_SIZE_ABOVE_PX = 1400


@dataclass(frozen=True)
class BoardSpec:
    """A calibration board.

    Parameters
    ----------
    kind : {"checkerboard", "charuco"}
    cols, rows : int
        Checkerboard: inner corners per row and per column. ChArUco: squares
        along ``x`` and ``y`` (OpenCV's ``CharucoBoard`` size).
    square_m : float, m
        Side of a square.
    marker_m : float, m, optional
        ChArUco: side of a marker.
    dictionary : str, optional
        ChArUco: an OpenCV predefined ArUco dictionary, e.g. ``"DICT_4X4_50"``.
    legacy : bool
        ChArUco: OpenCV's legacy pattern (boards made before OpenCV 4.6.0).
    first_marker_id : int
        ChArUco: the id of the first marker (0 for a single board).

    Examples
    --------
    >>> b = parse_board_spec("checkerboard:9x6:0.03")
    >>> b.inner_corners, b.n_corners, b.symmetric
    ((9, 6), 54, False)
    >>> parse_board_spec("charuco:5x7:0.04:0.03:4x4_50").inner_corners
    (4, 6)
    """

    kind: str
    cols: int
    rows: int
    square_m: float
    marker_m: float | None = None
    dictionary: str | None = None
    legacy: bool = False
    first_marker_id: int = 0

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise ValueError(f"kind: expected one of {', '.join(_KINDS)}, got {self.kind!r}")
        low = 2 if self.kind == "checkerboard" else 3
        for name in ("cols", "rows"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                what = "inner corners" if self.kind == "checkerboard" else "squares"
                raise ValueError(f"{name}: expected an integer >= {low} ({what}), got {v!r}")
            object.__setattr__(self, name, int(v))
        if not (isinstance(self.square_m, (int, float)) and math.isfinite(self.square_m) and self.square_m > 0):
            raise ValueError(f"square_m: expected a positive square size in metres, got {self.square_m!r}")
        object.__setattr__(self, "square_m", float(self.square_m))
        if self.kind == "charuco":
            m = self.marker_m
            if not (isinstance(m, (int, float)) and math.isfinite(m) and 0 < m < self.square_m):
                raise ValueError(f"marker_m: expected a marker size in metres between 0 and the square "
                                 f"({self.square_m}), got {m!r}")
            object.__setattr__(self, "marker_m", float(m))
            object.__setattr__(self, "dictionary", _dictionary_name(self.dictionary))
            if isinstance(self.first_marker_id, bool) or not isinstance(self.first_marker_id, (int, np.integer)) \
                    or self.first_marker_id < 0:
                raise ValueError(f"first_marker_id: expected an integer >= 0, got {self.first_marker_id!r}")
            n_markers = (self.cols * self.rows) // 2
            size = _dictionary_size(self.dictionary)
            if self.first_marker_id + n_markers > size:
                raise ValueError(f"dictionary: {self.dictionary} has {size} markers; a {self.cols}x{self.rows} "
                                 f"board from id {self.first_marker_id} needs {self.first_marker_id + n_markers}")

    @property
    def inner_corners(self) -> tuple[int, int]:
        """``(cols, rows)`` of the corner grid (ChArUco: one fewer than the squares)."""
        if self.kind == "checkerboard":
            return self.cols, self.rows
        return self.cols - 1, self.rows - 1

    @property
    def n_corners(self) -> int:
        """Number of corners ``N`` (the length of :attr:`object_points_m`)."""
        c, r = self.inner_corners
        return c * r

    @property
    def symmetric(self) -> bool:
        """True for a checkerboard that looks the same after a half turn (``cols + rows`` even)."""
        return self.kind == "checkerboard" and (self.cols + self.rows) % 2 == 0

    @property
    def object_points_m(self) -> np.ndarray:
        """(N, 3) float, m: the corners in the board's frame, by corner id (see the module docstring)."""
        if self.kind == "checkerboard":
            return checkerboard_object_points(self.inner_corners, self.square_m)
        return np.asarray(charuco_board(self).getChessboardCorners(), float).reshape(-1, 3)

    @property
    def neighbour_pairs(self) -> np.ndarray:
        """(P, 2) int: ids of corners next to each other along a row or a column (one square apart)."""
        c, r = self.inner_corners
        idx = np.arange(c * r).reshape(r, c)
        return np.concatenate([np.c_[idx[:, :-1].ravel(), idx[:, 1:].ravel()],
                               np.c_[idx[:-1, :].ravel(), idx[1:, :].ravel()]])

    def __str__(self) -> str:
        if self.kind == "checkerboard":
            return f"checkerboard:{self.cols}x{self.rows}:{self.square_m:g}"
        extra = (":legacy" if self.legacy else "") + (f":ids={self.first_marker_id}" if self.first_marker_id else "")
        return f"charuco:{self.cols}x{self.rows}:{self.square_m:g}:{self.marker_m:g}:{self.dictionary}{extra}"


@dataclass(frozen=True)
class BoardView:
    """The corners of a board found in one image.

    Parameters
    ----------
    ids : (n,) int
        Corner ids (indices into :attr:`BoardSpec.object_points_m`), ascending.
    corners_px : (n, 2) float, px
        Their (distorted) image positions.
    detector : str
        Which detector found them: ``"sector"``, ``"classic"`` or ``"charuco"``.
    """

    ids: np.ndarray
    corners_px: np.ndarray
    detector: str


def _dictionary_name(name) -> str:
    if not isinstance(name, str) or not name:
        raise ValueError(f"dictionary: expected an OpenCV ArUco dictionary name such as DICT_4X4_50, got {name!r}")
    full = name.upper()
    if not full.startswith("DICT_"):
        full = "DICT_" + full
    if not isinstance(getattr(cv2.aruco, full, None), int):
        known = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and n == n.upper())
        raise ValueError(f"dictionary: expected one of {', '.join(known)}, got {name!r}")
    return full


def _dictionary_size(name: str) -> int:
    return int(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name)).bytesList.shape[0])


def parse_board_spec(text: str) -> BoardSpec:
    """A :class:`BoardSpec` from ``checkerboard:COLSxROWS:SQUARE_M`` or ``charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT``.

    ChArUco specifications may end in ``:legacy`` (OpenCV's legacy pattern)
    and ``:ids=N`` (first marker id); see the module docstring.

    Raises
    ------
    ValueError
        A specification that does not follow this form (the message quotes it
        and shows the form).

    Examples
    --------
    >>> str(parse_board_spec("charuco:5x7:0.04:0.025:dict_5x5_100:legacy"))
    'charuco:5x7:0.04:0.025:DICT_5X5_100:legacy'
    """
    if not isinstance(text, str):
        raise TypeError(f"board: expected a specification string, got {type(text).__name__}")
    forms = ("checkerboard:COLSxROWS:SQUARE_M (inner corners, e.g. checkerboard:9x6:0.03) or "
             "charuco:COLSxROWS:SQUARE_M:MARKER_M:DICT[:legacy][:ids=N] (squares, e.g. "
             "charuco:5x7:0.04:0.03:DICT_4X4_50)")
    parts = [p.strip() for p in text.strip().split(":")]
    kind = parts[0].lower()
    if kind not in _KINDS or len(parts) < 3:
        raise ValueError(f"board: expected {forms}, got {text!r}")
    m = re.fullmatch(r"(\d+)[xX](\d+)", parts[1])
    if not m:
        raise ValueError(f"board: expected COLSxROWS such as 9x6 in {text!r} ({forms})")
    cols, rows = int(m.group(1)), int(m.group(2))
    try:
        square = float(parts[2])
        if kind == "checkerboard":
            if len(parts) != 3:
                raise ValueError(f"board: a checkerboard takes three fields, got {len(parts)} in {text!r} ({forms})")
            return BoardSpec(kind, cols, rows, square)
        if len(parts) < 5:
            raise ValueError(f"board: a ChArUco board takes COLSxROWS, SQUARE_M, MARKER_M and DICT, got {text!r} "
                             f"({forms})")
        legacy, first = False, 0
        for opt in parts[5:]:
            if opt.lower() == "legacy":
                legacy = True
            elif re.fullmatch(r"ids=\d+", opt.lower()):
                first = int(opt.split("=")[1])
            else:
                raise ValueError(f"board: unknown ChArUco option {opt!r} in {text!r} (expected legacy or ids=N)")
        return BoardSpec(kind, cols, rows, square, float(parts[3]), parts[4], legacy, first)
    except ValueError as exc:
        msg = str(exc)
        if msg.startswith("could not convert"):
            msg = f"board: expected numbers for SQUARE_M and MARKER_M in {text!r} ({forms})"
        raise ValueError(msg if msg.startswith("board") else f"board: {msg} (in {text!r})") from None


def checkerboard_object_points(inner_corners, square_m: float) -> np.ndarray:
    """Board corners ``(cols * rows, 3)`` m in OpenCV's order (x fastest), z = 0, first corner at the origin.

    Examples
    --------
    >>> checkerboard_object_points((3, 2), 0.5)[[0, 1, 3]].tolist()
    [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, 0.5, 0.0]]
    """
    from .calibrate_points import CalibrationError

    cols, rows = int(inner_corners[0]), int(inner_corners[1])
    if cols < 2 or rows < 2 or not square_m > 0:
        raise CalibrationError(f"inner_corners, square_m: expected (cols, rows) >= 2 and a positive square, "
                               f"got {inner_corners!r}, {square_m!r}")
    g = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2).astype(float)
    return np.c_[g * square_m, np.zeros(len(g))]


def charuco_board(board: BoardSpec):
    """The ``cv2.aruco.CharucoBoard`` of a ChArUco :class:`BoardSpec` (legacy pattern and first id applied)."""
    if not isinstance(board, BoardSpec) or board.kind != "charuco":
        raise TypeError(f"board: expected a ChArUco BoardSpec, got {board!r}")
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, board.dictionary))
    n = (board.cols * board.rows) // 2
    ids = np.arange(board.first_marker_id, board.first_marker_id + n, dtype=np.int32)
    cb = cv2.aruco.CharucoBoard((board.cols, board.rows), board.square_m, board.marker_m, dictionary, ids)
    if board.legacy:
        cb.setLegacyPattern(True)
    return cb


def grey_uint8(image) -> np.ndarray:
    """An image as 8-bit grey: colour (BGR) converted, 16-bit and float scaled to 0-255 by their range."""
    img = np.asarray(image)
    if img.ndim == 3:
        if img.dtype != np.uint8:
            img = cv2.normalize(img.astype(np.float32), None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if img.ndim != 2:
        raise ValueError(f"image: expected a grey (H, W) or colour (H, W, 3) image, got shape {img.shape}")
    if img.dtype != np.uint8:
        img = cv2.normalize(img.astype(np.float32), None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    return img


def _square_grey(grey: np.ndarray, quad: np.ndarray) -> float:
    """Mean grey level of the inner half of the quadrilateral ``quad`` (4, 2) px."""
    centre = quad.mean(axis=0)
    inner = centre + 0.5 * (quad - centre)
    mask = np.zeros(grey.shape, np.uint8)
    cv2.fillConvexPoly(mask, np.round(inner[[0, 1, 3, 2]] * 16).astype(np.int32), 1, shift=4)
    if not mask.any():
        x, y = np.clip(np.round(centre).astype(int), 0, [grey.shape[1] - 1, grey.shape[0] - 1])
        return float(grey[y, x])
    return float(grey[mask > 0].mean())


def canonical_corner_order(grey, corners_px, inner_corners) -> np.ndarray:
    """The corners of a checkerboard detection in the one order of the module docstring.

    Parameters
    ----------
    grey : (H, W) uint8
    corners_px : (cols * rows, 2) float, px
        A detector's corners, rows of ``cols``.
    inner_corners : (int, int)

    Returns
    -------
    (cols * rows, 2) float, px
    """
    cols, rows = int(inner_corners[0]), int(inner_corners[1])
    c = np.asarray(corners_px, float).reshape(rows, cols, 2)
    u, v = c[0, 1] - c[0, 0], c[1, 0] - c[0, 0]
    if u[0] * v[1] - u[1] * v[0] < 0:  # a row turns anticlockwise into a column: the mirror order
        c = c[:, ::-1]
    if (cols + rows) % 2:
        first = _square_grey(grey, np.array([c[0, 0], c[0, 1], c[1, 0], c[1, 1]]))
        second = _square_grey(grey, np.array([c[0, 1], c[0, 2], c[1, 1], c[1, 2]]) if cols > 2
                              else np.array([c[1, 0], c[1, 1], c[2, 0], c[2, 1]]))
        if first > second:  # the first square is light: the order from the other end
            c = c[::-1, ::-1]
    return c.reshape(-1, 2)


def refine_corners(grey, corners_px, inner_corners) -> np.ndarray:
    """``cv2.cornerSubPix`` in a window of 0.3 corner spacings (half-size 2 to 10 px), for both checkerboard detectors."""
    cols, rows = int(inner_corners[0]), int(inner_corners[1])
    c = np.asarray(corners_px, float).reshape(rows, cols, 2)
    spacing = min(np.linalg.norm(np.diff(c, axis=0), axis=-1).min(), np.linalg.norm(np.diff(c, axis=1), axis=-1).min())
    win = int(np.clip(0.3 * spacing, 2, 10))
    return _subpix(grey, c.reshape(-1, 2), np.full(cols * rows, win))


def grid_is_regular(corners_px, inner_corners, *, tolerance: float = 0.3) -> bool:
    """Whether the corners form a smooth grid: every second difference along a row or a column is below
    ``tolerance`` times the local corner spacing (perspective and lens distortion bend a grid far less; a
    corner put on the board's outer edge or on a neighbouring square does not).
    """
    cols, rows = int(inner_corners[0]), int(inner_corners[1])
    c = np.asarray(corners_px, float).reshape(rows, cols, 2)
    for g in (c, c.transpose(1, 0, 2)):
        if g.shape[1] < 3:
            continue
        d2 = np.linalg.norm(g[:, :-2] - 2 * g[:, 1:-1] + g[:, 2:], axis=-1)
        step = 0.5 * (np.linalg.norm(g[:, 1:-1] - g[:, :-2], axis=-1) + np.linalg.norm(g[:, 2:] - g[:, 1:-1], axis=-1))
        if np.any(~np.isfinite(d2)) or np.any(d2 > tolerance * step):
            return False
    return True


def detect_checkerboard(image, inner_corners, *, fallback: bool = True, with_detector: bool = False):
    """Inner corners of a checkerboard, ``(cols * rows, 2)`` px in the board's one order, or None if not found.

    The sector-based detector first, the classic one where it fails (unless
    ``fallback=False``); the corners are put in the order of the module
    docstring and refined by :func:`refine_corners` whichever detector found
    them.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
    inner_corners : (int, int)
        ``(cols, rows)`` inner corners.
    fallback : bool
        Try the classic detector where the sector-based one fails.
    with_detector : bool
        Return ``(corners, detector)`` (``"sector"`` or ``"classic"``) instead.

    Returns
    -------
    (cols * rows, 2) float or None
    """
    grey = grey_uint8(image)
    size = tuple(int(v) for v in inner_corners)
    if len(size) != 2 or min(size) < 2:
        raise ValueError(f"inner_corners: expected (cols, rows) >= 2, got {inner_corners!r}")
    sb_flags = cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE
    attempts = []
    if max(grey.shape) > _HALF_SIZE_ABOVE_PX:  # big frames: search at half size first (4x faster), refine at full
        half = cv2.resize(grey, (grey.shape[1] // 2, grey.shape[0] // 2), interpolation=cv2.INTER_AREA)

        def at_half():
            ok, c = cv2.findChessboardCornersSB(half, size, flags=sb_flags)
            return ok, (None if c is None else 2.0 * c.astype(float) + 0.5)  # half-size pixel centres at full size
        attempts.append(("sector", at_half))
    attempts.append(("sector", lambda: cv2.findChessboardCornersSB(grey, size, flags=sb_flags)))
    if fallback:
        attempts.append(("classic", lambda: cv2.findChessboardCorners(
            grey, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)))
    for detector, find in attempts:
        ok, corners = find()
        if not ok or corners is None:
            continue
        ordered = canonical_corner_order(grey, corners.reshape(-1, 2), size)
        refined = refine_corners(grey, ordered, size)
        if grid_is_regular(refined, size):
            return (refined, detector) if with_detector else refined
    return None


def _subpix(grey: np.ndarray, corners: np.ndarray, windows: np.ndarray) -> np.ndarray:
    """``cv2.cornerSubPix`` of each corner in its own half-window (px), corners of one window size at a time."""
    out = np.asarray(corners, float).copy()
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
    for win in np.unique(windows):
        k = windows == win
        pts = np.ascontiguousarray(out[k].reshape(-1, 1, 2), np.float32)
        out[k] = cv2.cornerSubPix(grey, pts, (int(win), int(win)), (-1, -1), crit).reshape(-1, 2)
    return out


def detect_charuco(image, board) -> tuple[np.ndarray, np.ndarray] | None:
    """ChArUco corners: ``(ids (n,), corners (n, 2) px)`` with ascending ids, or None (fewer than 4 found).

    ``cv2.aruco.CharucoDetector(board).detectBoard`` finds the markers and
    interpolates the chessboard corners; each corner is then refined by
    ``cv2.cornerSubPix`` in a window that stays clear of the markers (0.8 of
    the gap between a corner and the nearest marker, ``(1 - marker/square) /
    2`` of the local corner spacing, at least 2 px): the detector's own
    refinement is 5-6 times less accurate on the synthetic boards (0.17 against
    0.03 px RMS, ``tests/calib/test_boards.py``).

    Parameters
    ----------
    image : (H, W) or (H, W, 3) array
    board : BoardSpec or cv2.aruco.CharucoBoard
    """
    cb = charuco_board(board) if isinstance(board, BoardSpec) else board
    detector = cv2.aruco.CharucoDetector(cb)
    grey = grey_uint8(image)
    corners, ids, _, _ = detector.detectBoard(grey)
    if ids is None or len(ids) < 4:
        return None
    ids = ids.ravel().astype(int)
    order = np.argsort(ids, kind="stable")
    ids, xy = ids[order], corners.reshape(-1, 2).astype(float)[order]
    cols = int(cb.getChessboardSize()[0]) - 1
    gap = 0.5 * (1.0 - float(cb.getMarkerLength()) / float(cb.getSquareLength()))
    where = {int(i): k for k, i in enumerate(ids)}
    spacing = np.full(len(ids), np.nan)
    for k, i in enumerate(ids):
        nb = [i - 1, i + 1] if cols > 1 else []
        nb = [j for j in nb if j // cols == i // cols] + [i - cols, i + cols]
        d = [np.linalg.norm(xy[where[j]] - xy[k]) for j in nb if j in where]
        if d:
            spacing[k] = min(d)
    if np.all(np.isnan(spacing)):
        return ids, xy
    spacing = np.where(np.isnan(spacing), np.nanmedian(spacing), spacing)
    windows = np.clip(np.floor(0.8 * gap * spacing), 2, 10).astype(int)
    return ids, _subpix(grey, xy, windows)


def detect_board(image, board: BoardSpec) -> BoardView | None:
    """The corners of ``board`` in ``image`` (:func:`detect_checkerboard` or :func:`detect_charuco`), or None."""
    if not isinstance(board, BoardSpec):
        raise TypeError(f"board: expected a calib.BoardSpec, got {type(board).__name__}")
    if board.kind == "checkerboard":
        found = detect_checkerboard(image, board.inner_corners, with_detector=True)
        if found is None:
            return None
        return BoardView(np.arange(board.n_corners), found[0], found[1])
    found = detect_charuco(image, board)
    if found is None:
        return None
    return BoardView(found[0], found[1], "charuco")


def board_views_array(views, n_corners: int) -> np.ndarray:
    """Detections as one array ``(..., N, 2)`` px, NaN where a corner was not found.

    Parameters
    ----------
    views : nested sequences of BoardView or None
        E.g. one list of frames per camera.
    n_corners : int
        ``N``, the board's corner count.

    Examples
    --------
    >>> v = BoardView(np.array([1]), np.array([[5.0, 6.0]]), "charuco")
    >>> board_views_array([[v, None]], 3)[0, 0].tolist()
    [[nan, nan], [5.0, 6.0], [nan, nan]]
    """
    def fill(item):
        if item is None:
            return np.full((n_corners, 2), np.nan)
        if isinstance(item, BoardView):
            out = np.full((n_corners, 2), np.nan)
            ids = np.asarray(item.ids, int)
            if ids.size and (ids.min() < 0 or ids.max() >= n_corners):
                raise ValueError(f"views: corner ids must be 0..{n_corners - 1}, got {ids.min()}..{ids.max()}")
            out[ids] = item.corners_px
            return out
        return np.stack([fill(x) for x in item]) if len(item) else np.zeros((0, n_corners, 2))
    return fill(views)
