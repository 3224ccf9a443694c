"""A rig from a board seen by its cameras: truth by construction (known cameras, known board poses, projected corners)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from calib import (
    CalibrationError,
    Camera,
    board_spacing_check,
    calibrate_board_rig,
    look_at_camera,
    parse_board_spec,
    project,
    transform_rig,
)
from vision.synth import rig_board_poses

from .conftest import relative_errors

BOARD = parse_board_spec("checkerboard:9x6:0.08")
CHARUCO = parse_board_spec("charuco:10x8:0.1:0.075:DICT_4X4_50")
#: Corner detection noise, px per axis: what calib.detect_board leaves on a sharp rendered board (~0.04-0.08 px).
SIGMA_PX = 0.05


def _rig(n: int) -> list[Camera]:
    """2-4 cameras 3-4 m from the board's volume, with barrel distortion of differing strength."""
    spec = [("A", (1.3, -3.2, 1.5), -0.12), ("B", (-1.4, -3.0, 1.2), -0.08), ("C", (0.2, -3.6, 2.4), -0.15),
            ("D", (2.4, -2.2, 0.8), -0.05)][:n]
    return [look_at_camera(name, position_m=p, target_m=(0, 0, 1.0), image_size=(640, 480), focal_px=620,
                           dist=(k1, 0.02, 0, 0, 0)) for name, p, k1 in spec]


def _views(cams, board, poses, *, sigma=SIGMA_PX, seed=0, margin_px=3.0):
    """Projected corners (C, F, N, 2) with detection noise; NaN off the image (a partly seen board)."""
    rng = np.random.default_rng(seed)
    obj = board.object_points_m
    out = np.full((len(cams), len(poses), board.n_corners, 2), np.nan)
    for f, (r, t) in enumerate(poses):
        X = obj @ Rotation.from_rotvec(r).as_matrix().T + np.asarray(t)
        for c, cam in enumerate(cams):
            px = project(X, cam) + rng.normal(0, sigma, (len(obj), 2))
            w, h = cam.image_size
            inside = np.all(px >= margin_px, axis=1) & np.all(px <= [w - 1 - margin_px, h - 1 - margin_px], axis=1)
            out[c, f, inside] = px[inside]
    return out


def _truth_in_board_frame(cams, pose):
    """The true cameras in the frame of the board posed ``pose`` (board -> world): the rig's world frame."""
    Rb = Rotation.from_rotvec(pose[0]).as_matrix()
    return transform_rig(cams, rotation=Rb.T, translation_m=-Rb.T @ np.asarray(pose[1]))


def _errors(est, truth):
    """Centre errors over each camera's distance from the origin (the board), and rotation errors (deg)."""
    centre = np.array([np.linalg.norm(e.center_m - t.center_m) / np.linalg.norm(t.center_m)
                       for e, t in zip(est, truth)])
    rot = np.array([np.degrees((Rotation.from_matrix(e.R) * Rotation.from_matrix(t.R).inv()).magnitude())
                    for e, t in zip(est, truth)])
    return centre, rot


@pytest.fixture(scope="module")
def three_camera_rig():
    cams = _rig(3)
    size = tuple(np.ptp(BOARD.object_points_m[:, :2], axis=0))
    poses = rig_board_poses(cams, 24, board_size_m=size, centre_m=(0, 0, 1.0), spread_m=0.5, seed=5)
    px = _views(cams, BOARD, poses)
    rig = calibrate_board_rig(px, BOARD.object_points_m, image_sizes=[c.image_size for c in cams],
                              names=[c.name for c in cams], distortion="k1k2")
    return cams, poses, px, rig


def test_three_cameras_against_truth(three_camera_rig):
    cams, poses, px, rig = three_camera_rig
    assert rig.success and not rig.rejected.any()
    assert rig.used.all()  # every board was posed inside every camera's image
    centre, rot = relative_errors(rig.cameras, cams)
    # the acceptance: centres within 0.1 % of their distance, rotations within 0.05 deg. Measured here
    # 0.06 % and 0.04 deg: the free principal points dominate (held, 0.002 deg; the errors grow with the noise,
    # 3x at 0.15 px, so they are noise, not bias)
    assert centre.max() < 1e-3 and rot.max() < 0.05
    # the world frame is one board's pose, with that board's noise on top: a few times looser
    centre_w, rot_w = _errors(rig.cameras, _truth_in_board_frame(cams, poses[rig.reference_frame]))
    assert centre_w.max() < 2e-3 and rot_w.max() < 0.1
    for est, true in zip(rig.cameras, cams):
        # focal length and principal point from the joint fit of ~1300 corners per camera (measured 0.1 %, 1 px)
        assert_allclose([est.fx_px, est.fy_px], [true.fx_px, true.fy_px], rtol=3e-3)
        assert_allclose([est.cx_px, est.cy_px], [true.cx_px, true.cy_px], atol=2.0)
        assert_allclose(est.dist[0], true.dist[0], atol=0.01)  # k1 of a mild barrel (k2 is weakly seen mid-image)
    # the residuals are the noise: the RMS of a 2-D Gaussian of sigma per axis is sigma sqrt(2) (less the dof)
    assert_allclose(rig.rms_px, SIGMA_PX * np.sqrt(2), rtol=0.1)
    assert rig.models == ("k1k2",) * 3


def test_scale_from_the_board(three_camera_rig):
    cams, poses, px, rig = three_camera_rig
    chk = board_spacing_check(px, rig.cameras, neighbour_pairs=BOARD.neighbour_pairs, square_m=BOARD.square_m)
    assert chk.n == len(poses) * len(BOARD.neighbour_pairs)
    # scale within 0.1 % (acceptance); the spread of neighbour spacings is the triangulation noise of corners
    # ~0.05 px on ~20 px squares (0.37 % measured)
    assert abs(chk.scale_error_percent) < 0.1 and chk.spread_percent < 0.6
    # the same check through cameras 1 % too large fails it: the check can fail
    big = transform_rig(rig.cameras, rotation=np.eye(3), translation_m=np.zeros(3), scale=1.01)
    bad = board_spacing_check(px, big, neighbour_pairs=BOARD.neighbour_pairs, square_m=BOARD.square_m)
    assert_allclose(bad.scale_error_percent, 1.0 + chk.scale_error_percent, atol=0.02)


def test_world_frame_is_the_reference_board(three_camera_rig):
    cams, poses, px, rig = three_camera_rig
    assert_allclose(rig.board_poses[rig.reference_frame], 0, atol=1e-9)  # the board of that frame is the world
    # the other boards' poses in that frame against truth: their corner 0 within 2 mm (0.05 px noise on boards
    # ~3.5 m away; 1 px is ~6 mm there)
    Rr = Rotation.from_rotvec(poses[rig.reference_frame][0]).as_matrix()
    tr = np.asarray(poses[rig.reference_frame][1])
    for f, (r, t) in enumerate(poses):
        assert_allclose(rig.board_poses[f, 3:], Rr.T @ (np.asarray(t) - tr), atol=2e-3)


def test_a_bad_view_is_rejected_and_reported():
    cams = _rig(2)
    size = tuple(np.ptp(BOARD.object_points_m[:, :2], axis=0))
    poses = rig_board_poses(cams, 14, board_size_m=size, centre_m=(0, 0, 1.0), spread_m=0.5, seed=8)
    px = _views(cams, BOARD, poses, seed=2, sigma=0.15)
    px[1, 4] += np.random.default_rng(1).normal(0, 3.0, px[1, 4].shape)  # a blurred view: corners 3 px off
    rig = calibrate_board_rig(px, BOARD.object_points_m, image_sizes=[c.image_size for c in cams],
                              intrinsics=cams)
    assert rig.rejected[1, 4] and rig.rejected.sum() == 1
    assert rig.worst_views(1)[0][:2] == (1, 4)
    assert rig.models == ("given", "given")
    assert_allclose([c.K for c in rig.cameras], [c.K for c in cams])  # given lenses are held
    centre, rot = relative_errors(rig.cameras, cams)
    assert centre.max() < 1e-3 and rot.max() < 0.05  # the acceptance bounds, the bad view left out (lens given)


def test_charuco_partly_out_of_view_four_cameras():
    """The acceptance's ChArUco case: part of the board out of view in every frame, four cameras."""
    cams = [c.replace(fx_px=1200.0, fy_px=1200.0) for c in _rig(4)]  # a longer lens: the board leaves the image
    poses = rig_board_poses(cams, 30, board_size_m=(1.0, 0.8), centre_m=(0, 0, 1.0), spread_m=0.6, seed=3,
                            coverage="partial", points_m=CHARUCO.object_points_m, seen_fraction=(0.4, 0.95),
                            max_spin_deg=180, max_tilt_deg=30)
    px = _views(cams, CHARUCO, poses, seed=4)
    seen = np.isfinite(px[..., 0])
    assert (seen.sum(axis=-1) < CHARUCO.n_corners).all()  # no view holds the whole board
    rig = calibrate_board_rig(px, CHARUCO.object_points_m, image_sizes=[c.image_size for c in cams],
                              names=[c.name for c in cams], distortion="k1k2", fix_principal_point=True)
    assert not rig.rejected.any()
    centre, rot = relative_errors(rig.cameras, cams)
    assert centre.max() < 1e-3 and rot.max() < 0.05  # acceptance (measured 0.03 %, 0.002 deg)
    # focal length with the centre held at the true centre: measured within 0.02 %
    assert_allclose([c.fx_px for c in rig.cameras], 1200, rtol=1e-3)
    assert all((c.cx_px, c.cy_px) == (319.5, 239.5) for c in rig.cameras)


def test_a_camera_sharing_no_frame_is_named():
    cams = _rig(3)
    size = tuple(np.ptp(BOARD.object_points_m[:, :2], axis=0))
    poses = rig_board_poses(cams, 12, board_size_m=size, centre_m=(0, 0, 1.0), spread_m=0.4, seed=1)
    px = _views(cams, BOARD, poses)
    px[2, :6] = np.nan  # camera C sees the board only in frames 6-11 ...
    px[:2, 6:] = np.nan  # ... which A and B do not see
    with pytest.raises(CalibrationError, match="cameras C: no frame in which the board is found"):
        calibrate_board_rig(px, BOARD.object_points_m, image_sizes=[c.image_size for c in cams],
                            names=["A", "B", "C"], intrinsics=cams)


PX = np.zeros((2, 3, 54, 2))
OBJ = BOARD.object_points_m
SIZES = [(640, 480)] * 2


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(corners_px=np.zeros((2, 3, 54))), CalibrationError, r"corners_px: expected shape \(C, F, N, 2\)"),
    (dict(board_points_m=OBJ[:50]), CalibrationError, r"board_points_m: expected shape \(54, 3\)"),
    (dict(board_points_m=OBJ + [0, 0, 1e-3] * (np.arange(54) % 2)[:, None]), CalibrationError, "a flat board"),
    (dict(image_sizes=[(640, 480)]), CalibrationError, "image_sizes: expected 2"),
    (dict(names=["A"]), CalibrationError, "names: expected 2 camera names"),
    (dict(intrinsics=["A", "B"]), TypeError, "intrinsics: expected 2 calib.Camera or None"),
])
def test_bad_input(kwargs, error, match):
    args = dict(corners_px=PX, board_points_m=OBJ, image_sizes=SIZES) | kwargs
    with pytest.raises(error, match=match):
        calibrate_board_rig(args.pop("corners_px"), args.pop("board_points_m"), **args)


@pytest.mark.parametrize("kwargs, match", [
    (dict(corners_px=np.zeros((2, 1, 54, 2)), cameras=_rig(3)), r"corners_px: expected shape \(3, F, N, 2\)"),
    (dict(neighbour_pairs=[[0, 54]]), "neighbour_pairs: expected"),
    (dict(square_m=0.0), "square_m: expected a positive"),
])
def test_spacing_check_bad_input(kwargs, match):
    args = dict(corners_px=np.zeros((2, 1, 54, 2)), cameras=_rig(2), neighbour_pairs=BOARD.neighbour_pairs,
                square_m=0.08) | kwargs
    with pytest.raises(ValueError, match=match):
        board_spacing_check(args.pop("corners_px"), args.pop("cameras"), **args)
