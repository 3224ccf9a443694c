"""Calibration boards: specifications, object points, and detection with one corner order (rendered truth)."""

import cv2
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

import calib.boards as boards
from calib import (
    BoardSpec,
    BoardView,
    Camera,
    board_views_array,
    detect_board,
    detect_checkerboard,
    look_at_camera,
    parse_board_spec,
)
from vision.synth import board_to_camera, checkerboard_poses, render_charuco, render_checkerboards, rig_board_poses

LENS = Camera("L", (320, 240), 210.0, 210.0, 159.5, 119.5, (-0.28, 0.09, 0.0, 0.0, 0.0))


@pytest.mark.parametrize("text, expected", [
    ("checkerboard:9x6:0.03", BoardSpec("checkerboard", 9, 6, 0.03)),
    ("CHECKERBOARD:4X7:0.06", BoardSpec("checkerboard", 4, 7, 0.06)),
    ("charuco:5x7:0.04:0.03:DICT_4X4_50", BoardSpec("charuco", 5, 7, 0.04, 0.03, "DICT_4X4_50")),
    ("charuco:5x7:0.04:0.03:5x5_100:legacy:ids=17",
     BoardSpec("charuco", 5, 7, 0.04, 0.03, "DICT_5X5_100", legacy=True, first_marker_id=17)),
])
def test_specifications(text, expected):
    assert parse_board_spec(text) == expected
    assert parse_board_spec(str(expected)) == expected  # str() gives a specification back


@pytest.mark.parametrize("text, match", [
    ("chessboard:9x6:0.03", "expected checkerboard:COLSxROWS"),
    ("checkerboard:9-6:0.03", "expected COLSxROWS"),
    ("checkerboard:9x6:-1", "square_m: expected a positive"),
    ("checkerboard:9x6:abc", "expected numbers for SQUARE_M"),
    ("checkerboard:1x6:0.03", "cols: expected an integer >= 2"),
    ("checkerboard:9x6:0.03:0.02", "takes three fields"),
    ("charuco:5x7:0.04:DICT_4X4_50", "takes COLSxROWS, SQUARE_M, MARKER_M and DICT"),
    ("charuco:5x7:0.04:0.05:DICT_4X4_50", "marker_m: expected a marker size"),
    ("charuco:5x7:0.04:0.03:DICT_9X9_50", "dictionary: expected one of"),
    ("charuco:11x10:0.04:0.03:DICT_4X4_50", "DICT_4X4_50 has 50 markers"),
    ("charuco:5x7:0.04:0.03:DICT_4X4_50:mirror", "unknown ChArUco option 'mirror'"),
])
def test_bad_specifications(text, match):
    with pytest.raises(ValueError, match=match):
        parse_board_spec(text)


def test_object_points_follow_opencv():
    cb = parse_board_spec("checkerboard:4x3:0.5")
    assert_allclose(cb.object_points_m[[0, 1, 4, 11]], [[0, 0, 0], [0.5, 0, 0], [0, 0.5, 0], [1.5, 1.0, 0]])
    ch = parse_board_spec("charuco:5x7:0.04:0.03:DICT_4X4_50")
    # OpenCV's ChArUco corner id k sits at ((k % 4 + 1) s, (k // 4 + 1) s): 4 x 6 corners, x fastest
    k = np.arange(ch.n_corners)
    assert_allclose(ch.object_points_m, np.c_[(k % 4 + 1) * 0.04, (k // 4 + 1) * 0.04, 0 * k], atol=1e-12)
    assert cb.n_corners == 12 and ch.inner_corners == (4, 6)
    assert not cb.symmetric and parse_board_spec("checkerboard:8x6:0.02").symmetric
    pairs = cb.neighbour_pairs  # one square apart: 3 x 3 along rows + 4 x 2 along columns
    assert len(pairs) == 17
    assert_allclose(np.linalg.norm(np.diff(cb.object_points_m[pairs], axis=1)[:, 0], axis=1), 0.5)


@pytest.fixture(scope="module")
def turned_boards():
    """Boards turned by 0, 90, 180 and 270 deg in the image: a detector may number them from any end."""
    out = {}
    for pattern in ((9, 6), (4, 7)):
        poses = []
        for r, t in checkerboard_poses(LENS, 3, distance_m=0.3, seed=4, inner_corners=pattern):
            for spin in (0, 90, 180, 270):
                turn = Rotation.from_rotvec([0, 0, np.radians(spin)])
                poses.append((tuple((turn * Rotation.from_rotvec(r)).as_rotvec()), tuple(turn.apply(t))))
        out[pattern] = render_checkerboards(LENS, poses, inner_corners=pattern, supersample=2, noise_sigma=1.0,
                                            seed=3)
    return out


@pytest.mark.parametrize("pattern", [(9, 6), (4, 7)])
def test_one_corner_order_whatever_the_turn(turned_boards, pattern):
    images, corners = turned_boards[pattern]
    w, h = LENS.image_size
    inside = [bool(np.all(np.isfinite(t)) and np.all(t >= 2) and np.all(t <= [w - 3, h - 3])) for t in corners]
    assert sum(inside) >= 8  # the fixture keeps most turned boards in view: each turn is tested
    for img, true, whole in zip(images, corners, inside):
        got = detect_checkerboard(img, pattern)
        if not whole:
            continue  # a turned board may leave the image; every board in view must be found
        assert got is not None
        # the corner numbered k is the board's corner k (no reversal allowed); the noise (1 grey level) and the
        # area rendering leave ~0.4 px at worst
        assert np.linalg.norm(got - true, axis=1).max() < 0.5


def test_classic_fallback_has_the_same_order_and_refinement(turned_boards, monkeypatch):
    images, corners = turned_boards[(9, 6)]
    sector = [detect_checkerboard(img, (9, 6)) for img in images]
    monkeypatch.setattr(boards.cv2, "findChessboardCornersSB", lambda *a, **k: (False, None))
    for img, true, sb in zip(images, corners, sector):
        got = detect_checkerboard(img, (9, 6), with_detector=True)
        if got is None or sb is None:
            continue
        assert got[1] == "classic"
        # both detectors' corners are refined alike from their own starts: they agree far below the noise
        assert_allclose(got[0], sb, atol=0.02)
    assert detect_checkerboard(images[0], (9, 6), fallback=False) is None


def test_a_corner_off_the_grid_is_refused():
    g = np.mgrid[0:6, 0:9].transpose(1, 2, 0)[..., ::-1].reshape(-1, 2) * 20.0 + 30
    assert boards.grid_is_regular(g, (9, 6))
    bad = g.copy()
    bad[40] += [8.0, 0.0]  # 0.4 of a square: a corner found on a neighbouring edge
    assert not boards.grid_is_regular(bad, (9, 6))


@pytest.fixture(scope="module")
def charuco_views():
    board = parse_board_spec("charuco:7x5:0.06:0.045:DICT_4X4_50")
    cam = look_at_camera("C", position_m=(0, -1.0, 0.5), target_m=(0, 0, 0.5), image_size=(480, 360), focal_px=700,
                         dist=(-0.12, 0.03, 0, 0, 0))
    poses = rig_board_poses([cam], 4, board_size_m=(0.42, 0.30), centre_m=(0, 0, 0.5), spread_m=0.15, seed=2,
                            coverage="partial", points_m=board.object_points_m, max_spin_deg=180)
    images, truth = render_charuco(cam, [board_to_camera(cam, r, t) for r, t in poses], board, supersample=2,
                                   noise_sigma=1.5, blur_sigma_px=0.5, seed=1)
    return board, images, truth


def test_charuco_ids_index_the_object_points(charuco_views):
    board, images, truth = charuco_views
    errs = []
    for img, true in zip(images, truth):
        v = detect_board(img, board)
        assert v is not None and v.detector == "charuco"
        assert np.all(np.diff(v.ids) > 0)
        assert np.all(np.isfinite(true[v.ids]))  # only corners in the image are found: the board is partly out
        assert np.isnan(true).any()
        errs.append(np.linalg.norm(v.corners_px - true[v.ids], axis=1))
    e = np.concatenate(errs)
    # refined clear of the markers: a few hundredths of a pixel (OpenCV's own refinement: ~0.17 px RMS here)
    assert np.sqrt(np.mean(e**2)) < 0.08 and e.max() < 0.4


def test_charuco_legacy_layout_must_be_said(charuco_views):
    board = parse_board_spec("charuco:5x6:0.06:0.045:DICT_4X4_50")  # an even row count: the layouts differ
    legacy = parse_board_spec("charuco:5x6:0.06:0.045:DICT_4X4_50:legacy")
    cam = look_at_camera("C", position_m=(0, -1.0, 0.2), target_m=(0, 0, 0.2), image_size=(480, 360), focal_px=450)
    pose = (tuple(Rotation.from_euler("xyz", [10, -15, 5], degrees=True).as_rotvec()), (-0.15, -0.18, 1.0))
    img, truth = render_charuco(cam.replace(rvec=(0, 0, 0), tvec_m=(0, 0, 0)), [pose], legacy, supersample=2)
    assert detect_board(img[0], board) is None
    v = detect_board(img[0], legacy)
    assert v is not None and len(v.ids) == legacy.n_corners
    assert np.linalg.norm(v.corners_px - truth[0][v.ids], axis=1).max() < 0.3


def test_views_array():
    v = BoardView(np.array([0, 2]), np.array([[1.0, 2.0], [3.0, 4.0]]), "charuco")
    arr = board_views_array([[v, None], [None, v]], 3)
    assert arr.shape == (2, 2, 3, 2)
    assert_allclose(arr[0, 0, 2], [3.0, 4.0]) and np.isnan(arr[0, 0, 1]).all() and np.isnan(arr[0, 1]).all()
    with pytest.raises(ValueError, match="corner ids must be 0..1"):
        board_views_array([v], 2)


def test_detect_board_refuses_a_non_board():
    with pytest.raises(TypeError, match="expected a calib.BoardSpec"):
        detect_board(np.zeros((10, 10), np.uint8), "checkerboard:9x6:0.03")
    assert detect_board(np.full((60, 80), 128, np.uint8), parse_board_spec("checkerboard:9x6:0.03")) is None
    assert cv2.__version__  # OpenCV's classic and sector detectors are both there
