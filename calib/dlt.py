"""The 11-parameter DLT (direct linear transformation) and its link to :class:`Camera`.

The DLT of Abdel-Aziz and Karara, as used by DLTdv and Argus, maps world
metres to ideal (undistorted) pixels::

    x = (L1 X + L2 Y + L3 Z + L4) / (L9 X + L10 Y + L11 Z + 1)
    y = (L5 X + L6 Y + L7 Z + L8) / (L9 X + L10 Y + L11 Z + 1)

that is, the 3x4 projection matrix scaled so that its last element is 1. The
coefficients here are in kinodigit's pixel convention (origin at the centre of
the top-left pixel, ``y`` down); :func:`dlt_to_convention` and
:func:`dlt_from_convention` convert to and from the conventions of other tools.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.spatial.transform import Rotation

from .camera import Camera

__all__ = [
    "camera_to_dlt",
    "camera_from_dlt",
    "dlt_project",
    "dlt_to_convention",
    "dlt_from_convention",
    "DLT_CONVENTIONS",
]

#: Pixel conventions of other tools: name -> description.
DLT_CONVENTIONS = {
    "kinodigit": "origin at the centre of the top-left pixel, y down, 0-based (OpenCV)",
    "dltdv8": "origin one pixel up-left of the top-left pixel's centre, y down, 1-based (DLTdv8, MATLAB)",
    "bottom-left": "y up from the bottom, 1-based pixel centres (DLTdv5-7, Argus, older Hedrick-style)",
}


def _check_dlt(coefficients) -> np.ndarray:
    L = np.asarray(coefficients, dtype=float)
    if L.shape != (11,):
        raise ValueError(f"coefficients: expected 11 DLT coefficients L1..L11, got shape {L.shape}")
    if not np.all(np.isfinite(L)):
        raise ValueError("coefficients: expected finite DLT coefficients, got NaN or inf")
    return L


def _matrix(L: np.ndarray) -> np.ndarray:
    return np.append(L, 1.0).reshape(3, 4)


def camera_to_dlt(camera: Camera) -> np.ndarray:
    """The 11 DLT coefficients of a camera (lens distortion is not part of a DLT).

    Parameters
    ----------
    camera : Camera

    Returns
    -------
    (11,) float
        ``L1..L11`` mapping world metres to ideal pixels (kinodigit convention).

    Raises
    ------
    ValueError
        If the world origin lies in the camera's focal plane (the DLT
        normalisation ``P[2, 3] = 1`` is then impossible).

    Examples
    --------
    >>> from calib import look_at_camera
    >>> cam = look_at_camera("A", position_m=(0, -20, 1), target_m=(0, 0, 1),
    ...                      image_size=(640, 480), focal_px=1000)
    >>> L = camera_to_dlt(cam)
    >>> np.round(dlt_project([[0.0, 0.0, 1.0]], L), 9).tolist()
    [[319.5, 239.5]]
    """
    if not isinstance(camera, Camera):
        raise TypeError(f"camera: expected a calib.Camera, got {type(camera).__name__}")
    P = camera.projection_matrix
    scale = P[2, 3]
    if abs(scale) < 1e-12 * np.abs(P).max():
        raise ValueError(
            f"camera {camera.name!r}: the world origin is in the camera's focal plane; "
            "the 11-parameter DLT cannot represent it (move the world origin)"
        )
    return (P / scale).ravel()[:11]


def dlt_project(points_m, coefficients) -> np.ndarray:
    """Project world points with 11 DLT coefficients.

    Parameters
    ----------
    points_m : (..., 3) float, m
    coefficients : (11,) float

    Returns
    -------
    (..., 2) float, px
        Ideal pixels in the convention the coefficients were made for.
    """
    L = _check_dlt(coefficients)
    pts = np.asarray(points_m, dtype=float)
    if pts.ndim < 1 or pts.shape[-1] != 3:
        raise ValueError(f"points_m: expected shape (..., 3), got {pts.shape}")
    h = pts @ _matrix(L)[:, :3].T + _matrix(L)[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        return h[..., :2] / h[..., 2:3]


def camera_from_dlt(
    coefficients,
    *,
    name: str,
    image_size: tuple[int, int],
    dist=(),
    max_skew: float = 1e-3,
) -> Camera:
    """Decompose 11 DLT coefficients into intrinsics and pose.

    The 3x3 left block of the projection matrix is split by an RQ
    decomposition into an upper-triangular ``K`` with a positive diagonal and a
    rotation ``R`` (det +1); the translation follows. :class:`Camera` has no
    skew term, so a DLT whose skew exceeds ``max_skew * fx`` is refused rather
    than silently changed.

    Parameters
    ----------
    coefficients : (11,) float
        ``L1..L11`` in kinodigit's pixel convention (see
        :func:`dlt_from_convention` for other tools' coefficients).
    name : str
        Camera name.
    image_size : (2,) int, px
        ``(width, height)``.
    dist : sequence of float
        Lens distortion to attach (a DLT carries none).
    max_skew : float
        Largest accepted ``|K[0, 1]| / K[0, 0]``.

    Returns
    -------
    Camera
        A camera whose :func:`camera_to_dlt` gives back ``coefficients`` (up
        to the dropped skew).

    Raises
    ------
    ValueError
        If the coefficients are degenerate (singular 3x3 block) or too skewed.
    """
    L = _check_dlt(coefficients)
    P = _matrix(L)
    M = P[:, :3]
    det = np.linalg.det(M)
    if not np.isfinite(det) or abs(det) <= 1e-12 * np.abs(M).max() ** 3:
        raise ValueError("coefficients: the DLT's 3x3 block is singular; these are not a camera")
    if det < 0:
        P = -P
        M = P[:, :3]
    K, R = scipy.linalg.rq(M)
    signs = np.sign(np.diag(K))
    K = K * signs[None, :]
    R = signs[:, None] * R
    lam = K[2, 2]
    t = np.linalg.solve(K, P[:, 3])
    K = K / lam
    skew = K[0, 1] / K[0, 0]
    if abs(skew) > max_skew:
        raise ValueError(
            f"coefficients: the DLT has a skew of {skew:.3g} x fx (more than max_skew={max_skew}); "
            "calib.Camera models square-grid sensors without skew"
        )
    return Camera(
        name,
        tuple(image_size),
        float(K[0, 0]),
        float(K[1, 1]),
        float(K[0, 2]),
        float(K[1, 2]),
        tuple(dist),
        tuple(Rotation.from_matrix(R).as_rotvec()),
        tuple(t),
    )


def _convention_matrix(convention: str, image_height: float) -> np.ndarray:
    """The affine map from kinodigit pixels to ``convention`` pixels."""
    if convention == "kinodigit":
        return np.eye(3)
    if convention == "dltdv8":
        return np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    if convention == "bottom-left":
        return np.array([[1.0, 0.0, 1.0], [0.0, -1.0, float(image_height)], [0.0, 0.0, 1.0]])
    raise ValueError(
        f"convention: expected one of {', '.join(DLT_CONVENTIONS)}, got {convention!r}"
    )


def _check_height(image_height) -> float:
    if not isinstance(image_height, (int, np.integer)) or image_height <= 0:
        raise ValueError(f"image_height: expected a positive integer (px), got {image_height!r}")
    return float(image_height)


def dlt_to_convention(coefficients, *, convention: str, image_height: int) -> np.ndarray:
    """Re-express kinodigit DLT coefficients in another tool's pixel convention.

    Parameters
    ----------
    coefficients : (11,) float
        In kinodigit's convention (origin at the centre of the top-left pixel).
    convention : {"kinodigit", "dltdv8", "bottom-left"}
        ``"dltdv8"``: 1-based, ``y`` down (DLTdv8). ``"bottom-left"``: 1-based
        columns, ``y`` measured up from the bottom so that the bottom row's
        centre is ``y = 1`` (DLTdv5-7 and Argus). See ``DLT_CONVENTIONS``.
    image_height : int, px

    Returns
    -------
    (11,) float

    Examples
    --------
    >>> L = np.array([1000, 0, 0, 319.5, 0, 0, -1000, 239.5 + 1000, 0, 0, 0], float)
    >>> Lb = dlt_to_convention(L, convention="bottom-left", image_height=480)
    >>> dlt_project([[0.0, 0.0, 1.0]], Lb).tolist()  # kinodigit (319.5, 239.5)
    [[320.5, 240.5]]
    """
    L = _check_dlt(coefficients)
    A = _convention_matrix(convention, _check_height(image_height))
    P = A @ _matrix(L)
    return (P / P[2, 3]).ravel()[:11]


def dlt_from_convention(coefficients, *, convention: str, image_height: int) -> np.ndarray:
    """Bring another tool's DLT coefficients into kinodigit's pixel convention.

    The inverse of :func:`dlt_to_convention`; same parameters.
    """
    L = _check_dlt(coefficients)
    A = _convention_matrix(convention, _check_height(image_height))
    P = np.linalg.solve(A, _matrix(L))
    return (P / P[2, 3]).ravel()[:11]
