import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from calib import look_at_camera


@pytest.fixture
def cameras():
    """Three cameras ~50 m from a 4 m performance space, with lens distortion."""
    target = (0.0, 0.0, 1.0)
    specs = [
        ("A", (50.0, 0.0, 1.5), (-0.12, 0.05, 0.0004, -0.0003, 0.01), 0.0),
        ("B", (0.0, 50.0, 2.0), (0.08, -0.02, -0.0002, 0.0005), 3.0),
        ("C", (-35.0, -35.0, 6.0), (), -2.0),
    ]
    return [
        look_at_camera(
            name, position_m=pos, target_m=target, image_size=(1024, 768), focal_px=11000.0,
            dist=dist, roll_deg=roll,
        )
        for name, pos, dist, roll in specs
    ]


@pytest.fixture
def scene_points():
    rng = np.random.default_rng(20261213)
    return rng.uniform([-1.5, -1.5, 0.0], [1.5, 1.5, 2.2], size=(500, 3))


def relative_errors(est, truth):
    """Each camera's pose relative to camera 0 against truth: centre error over the baseline, rotation error (deg).

    The rig itself, apart from where its world frame is (one board's pose, which has its own noise).
    """
    def rel(cams):
        R0, c0 = cams[0].R, cams[0].center_m
        return [(c.R @ R0.T, R0 @ (c.center_m - c0)) for c in cams[1:]]
    pairs = list(zip(rel(est), rel(truth)))
    centre = np.array([np.linalg.norm(ce - ct) / np.linalg.norm(ct) for (_, ce), (_, ct) in pairs])
    rot = np.array([np.degrees(Rotation.from_matrix(Re @ Rt.T).magnitude()) for (Re, _), (Rt, _) in pairs])
    return centre, rot
