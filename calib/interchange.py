"""Camera files of other tools: DLTdv/Argus DLT coefficients, Anipose ``calibration.toml``, OpenCV YAML.

* **DLT coefficients** (DLTdv5-8, Argus ``*-dlt-coefficients.csv``): a CSV of
  11 rows ``L1..L11``, one column per camera, no header. The pixel convention
  is the tool's (``"bottom-left"`` for DLTdv5-7 and Argus, ``"dltdv8"`` for
  DLTdv8; see :data:`calib.DLT_CONVENTIONS`). A DLT carries no lens
  distortion, so a distorted camera's DLT maps to *ideal* (undistorted)
  pixels; reading gives cameras without distortion unless ``dist`` is given.
* **Anipose** (aniposelib ``CameraGroup.dump``): one ``[cam_N]`` table per
  camera with ``name``, ``size = [w, h]``, ``matrix`` (3x3), ``distortions``
  (5, OpenCV order), ``rotation`` (Rodrigues, world to camera) and
  ``translation`` (in the unit of the calibration board), plus ``[metadata]``.
  Pixels follow OpenCV, as kinodigit does. The file does not say its length
  unit (Anipose uses the board's: metres or millimetres), so the reader
  needs ``length_unit_m`` or infers it (:func:`anipose_length_unit`): from
  ``[metadata] length_unit_m`` where kinodigit wrote one, else from how far
  apart the cameras are (median distance between centres, in file units:
  below 30 the file is in metres, above 300 in millimetres, in between it
  cannot tell and asks), and warns which it chose.
* **OpenCV YAML** (``cv2.FileStorage``): one camera per file with
  ``image_width``, ``image_height``, ``camera_matrix``,
  ``distortion_coefficients`` (as in OpenCV's calibration sample), and
  ``rvec``, ``tvec`` (world to camera, metres) and ``camera_name``.

Every writer is atomic; cameras keep their order.
"""

from __future__ import annotations

import csv
import io
import math
import tomllib
import warnings
from pathlib import Path

import cv2
import numpy as np
import tomli_w

from .calibfile import CalibrationFileError
from .camera import Camera
from .dlt import camera_from_dlt, camera_to_dlt, dlt_from_convention, dlt_to_convention
from .fileio import atomic_write_text

__all__ = [
    "read_dlt_coefficients",
    "write_dlt_coefficients",
    "anipose_length_unit",
    "read_anipose_calibration",
    "write_anipose_calibration",
    "read_opencv_yaml",
    "write_opencv_yaml",
]


def write_dlt_coefficients(path, cameras, *, convention: str = "bottom-left") -> Path:
    """Write the cameras' 11 DLT coefficients, one column per camera (DLTdv/Argus layout).

    Parameters
    ----------
    path : path
    cameras : sequence of Camera
    convention : {"bottom-left", "dltdv8", "kinodigit"}

    Returns
    -------
    pathlib.Path
    """
    cams = _cameras(cameras)
    cols = [dlt_to_convention(camera_to_dlt(c), convention=convention, image_height=c.image_size[1]) for c in cams]
    rows = np.stack(cols, axis=1)
    text = "\n".join(",".join(repr(float(v)) for v in row) for row in rows) + "\n"
    return atomic_write_text(path, text)


def read_dlt_coefficients(path, *, names, image_sizes, convention: str = "bottom-left", dists=None):
    """Read a DLTdv/Argus coefficient file into cameras.

    Parameters
    ----------
    path : path
    names : sequence of str
        One name per column.
    image_sizes : sequence of (int, int)
        Each camera's ``(width, height)`` px (the file has none).
    convention : {"bottom-left", "dltdv8", "kinodigit"}
    dists : sequence of sequences of float, optional
        Lens distortion to attach to each camera.

    Returns
    -------
    tuple of Camera

    Raises
    ------
    CalibrationFileError
        Not 11 rows, a column count that differs from ``names``, a non-number.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise CalibrationFileError(f"{path}: no such DLT coefficient file") from None
    rows = [r for r in csv.reader(io.StringIO(text)) if any(cell.strip() for cell in r)]
    if len(rows) != 11:
        raise CalibrationFileError(f"{path}: expected 11 rows of DLT coefficients (L1..L11), got {len(rows)}")
    try:
        L = np.array([[float(cell) for cell in r if cell.strip()] for r in rows], float)
    except ValueError as exc:
        raise CalibrationFileError(f"{path}: expected numbers, {exc}") from None
    names = list(names)
    sizes = list(image_sizes)
    if L.ndim != 2 or L.shape[1] != len(names) or len(sizes) != len(names):
        raise CalibrationFileError(
            f"{path}: expected {len(names)} columns (one per camera name, with one image size each), got shape {L.shape}"
        )
    if not np.all(np.isfinite(L)):
        raise CalibrationFileError(f"{path}: expected finite DLT coefficients")
    dists = list(dists) if dists is not None else [()] * len(names)
    out = []
    for k, (name, size) in enumerate(zip(names, sizes)):
        try:
            Lk = dlt_from_convention(L[:, k], convention=convention, image_height=int(size[1]))
            out.append(camera_from_dlt(Lk, name=name, image_size=tuple(size), dist=tuple(dists[k])))
        except ValueError as exc:
            raise CalibrationFileError(f"{path}: camera {name!r} (column {k + 1}): {exc}") from None
    return tuple(out)


def write_anipose_calibration(path, cameras, *, length_unit_m: float = 1.0, error_px: float | None = None) -> Path:
    """Write an Anipose (aniposelib) ``calibration.toml``.

    Parameters
    ----------
    path : path
    cameras : sequence of Camera
        At most 5 distortion coefficients each (Anipose stores ``k1, k2, p1, p2, k3``).
    length_unit_m : float, m
        The file's length unit (1 for metres, 0.001 for a board measured in mm).
    error_px : float, optional
        Reprojection error for ``[metadata]``.
    """
    cams = _cameras(cameras)
    unit = _unit(length_unit_m)
    doc = {}
    for i, c in enumerate(cams):
        if len(c.dist) > 5:
            raise ValueError(f"cameras: camera {c.name!r} has {len(c.dist)} distortion coefficients; Anipose keeps 5")
        d = list(c.dist) + [0.0] * (5 - len(c.dist))
        doc[f"cam_{i}"] = {
            "name": c.name,
            "size": list(c.image_size),
            "matrix": [list(map(float, r)) for r in c.K],
            "distortions": [float(v) for v in d],
            "rotation": [float(v) for v in c.rvec],
            "translation": [float(v) / unit for v in c.tvec_m],
        }
    meta = {"adjusted": False, "length_unit_m": unit}
    if error_px is not None:
        meta["error"] = float(error_px)
    doc["metadata"] = meta
    return atomic_write_text(path, tomli_w.dumps(doc))


#: Median camera distances (file units) below which an Anipose file is read as metres, above which as mm.
ANIPOSE_METRES_BELOW = 30.0
ANIPOSE_MILLIMETRES_ABOVE = 300.0


def _anipose_cameras(path: Path) -> tuple[list[Camera], dict]:
    """The cameras of an Anipose file with translations in file units, and its ``[metadata]``."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise CalibrationFileError(f"{path}: no such Anipose calibration file") from None
    except tomllib.TOMLDecodeError as exc:
        raise CalibrationFileError(f"{path}: not valid TOML ({exc})") from None
    keys = ("name", "size", "matrix", "distortions", "rotation", "translation")
    out = []
    for table, entry in data.items():
        if table == "metadata":
            continue
        if not isinstance(entry, dict):
            raise CalibrationFileError(f"{path}: [{table}]: expected a camera table")
        missing = [k for k in keys if k not in entry]
        if missing:
            raise CalibrationFileError(f"{path}: [{table}]: missing keys {', '.join(missing)}")
        try:
            K = np.asarray(entry["matrix"], float)
            if K.shape != (3, 3) or abs(K[0, 1]) > 1e-9 * abs(K[0, 0]):
                raise ValueError(f"matrix: expected a 3x3 camera matrix without skew, got {entry['matrix']!r}")
            out.append(Camera(str(entry["name"]), tuple(entry["size"]), K[0, 0], K[1, 1], K[0, 2], K[1, 2],
                              tuple(entry["distortions"]), tuple(entry["rotation"]), tuple(entry["translation"])))
        except (ValueError, TypeError) as exc:
            raise CalibrationFileError(f"{path}: [{table}]: {exc}") from None
    if not out:
        raise CalibrationFileError(f"{path}: no [cam_N] tables")
    meta = data.get("metadata", {})
    return out, meta if isinstance(meta, dict) else {}


def _infer_unit(path: Path, cams: list[Camera], meta: dict) -> tuple[float, str]:
    if "length_unit_m" in meta:
        try:
            return _unit(meta["length_unit_m"]), "file"
        except ValueError as exc:
            raise CalibrationFileError(f"{path}: [metadata] {exc}") from None
    c = np.array([cam.center_m for cam in cams])
    if len(c) > 1:
        d = float(np.median([np.linalg.norm(a - b) for i, a in enumerate(c) for b in c[i + 1:]]))
        what = "distance between camera centres"
    else:
        d = float(np.linalg.norm(c[0]))
        what = "distance of the camera from the origin"
    if d < ANIPOSE_METRES_BELOW:
        return 1.0, f"inferred: metres (median {what} {d:.4g} file units)"
    if d > ANIPOSE_MILLIMETRES_ABOVE:
        return 0.001, f"inferred: millimetres (median {what} {d:.4g} file units)"
    raise CalibrationFileError(f"{path}: cannot tell its length unit: the median {what} is {d:.4g} file units "
                               f"(metres below {ANIPOSE_METRES_BELOW:g}, millimetres above "
                               f"{ANIPOSE_MILLIMETRES_ABOVE:g}); pass length_unit_m")


def anipose_length_unit(path) -> tuple[float, str]:
    """The length unit of an Anipose ``calibration.toml`` and how it is known.

    Returns
    -------
    length_unit_m : float, m
        1.0 (metres) or 0.001 (millimetres).
    source : str
        ``"file"`` (``[metadata] length_unit_m``) or a sentence saying what it
        was inferred from.

    Raises
    ------
    CalibrationFileError
        A malformed file, or camera distances that fit neither metres nor
        millimetres.
    """
    path = Path(path)
    return _infer_unit(path, *_anipose_cameras(path))


def read_anipose_calibration(path, *, length_unit_m: float | None = None) -> tuple[Camera, ...]:
    """Read an Anipose ``calibration.toml`` (cameras in file order).

    Parameters
    ----------
    path : path
    length_unit_m : float, m, optional
        The file's length unit (1 for metres, 0.001 for millimetres). If not
        given it is taken from the file or inferred (:func:`anipose_length_unit`),
        with a ``UserWarning`` saying which when inferred.

    Raises
    ------
    CalibrationFileError
        Invalid TOML, a ``cam_N`` table with missing keys, skew in a matrix, or
        a length unit that cannot be inferred.
    """
    path = Path(path)
    cams, meta = _anipose_cameras(path)
    if length_unit_m is None:
        unit, source = _infer_unit(path, cams, meta)
        if source != "file":
            warnings.warn(f"{path}: length unit {source}; pass length_unit_m to say", stacklevel=2)
    else:
        unit = _unit(length_unit_m)
    return tuple(c.replace(tvec_m=tuple(c.t * unit)) for c in cams)


def write_opencv_yaml(path, camera: Camera) -> Path:
    """Write one camera as an OpenCV YAML file (``cv2.FileStorage``), atomically."""
    if not isinstance(camera, Camera):
        raise TypeError(f"camera: expected a calib.Camera, got {type(camera).__name__}")
    fs = cv2.FileStorage(str(Path(path).name), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | cv2.FILE_STORAGE_FORMAT_YAML)
    fs.write("camera_name", camera.name)
    fs.write("image_width", int(camera.image_size[0]))
    fs.write("image_height", int(camera.image_size[1]))
    fs.write("camera_matrix", camera.K)
    fs.write("distortion_coefficients", np.asarray(camera.dist if camera.dist else (), float).reshape(1, -1)
             if camera.dist else np.zeros((1, 5)))
    fs.write("rvec", np.asarray(camera.rvec, float).reshape(3, 1))
    fs.write("tvec", np.asarray(camera.tvec_m, float).reshape(3, 1))
    fs.write("units", "m")
    return atomic_write_text(path, fs.releaseAndGetString())


def read_opencv_yaml(path, *, name: str | None = None) -> Camera:
    """Read a camera from an OpenCV YAML/XML file.

    ``camera_matrix`` and ``distortion_coefficients`` are required; a file
    without ``rvec``/``tvec`` gives the camera at the world origin; a file
    without ``image_width``/``image_height`` is refused.
    """
    path = Path(path)
    if not path.is_file():
        raise CalibrationFileError(f"{path}: no such OpenCV camera file")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        if not fs.isOpened():
            raise CalibrationFileError(f"{path}: OpenCV cannot read it as YAML/XML")

        def mat(key, required=True):
            node = fs.getNode(key)
            if node.empty():
                if required:
                    raise CalibrationFileError(f"{path}: missing {key}")
                return None
            m = node.mat()
            if m is None:
                raise CalibrationFileError(f"{path}: {key}: expected a matrix")
            return np.asarray(m, float)

        K = mat("camera_matrix")
        d = mat("distortion_coefficients").ravel()
        rvec = mat("rvec", required=False)
        tvec = mat("tvec", required=False)
        w, h = fs.getNode("image_width"), fs.getNode("image_height")
        if w.empty() or h.empty():
            raise CalibrationFileError(f"{path}: missing image_width or image_height")
        stored = fs.getNode("camera_name")
        cam_name = name or (stored.string() if not stored.empty() else path.stem)
        size = (int(w.real()), int(h.real()))
    finally:
        fs.release()
    if K.shape != (3, 3) or abs(K[0, 1]) > 1e-9 * abs(K[0, 0]):
        raise CalibrationFileError(f"{path}: camera_matrix: expected a 3x3 matrix without skew")
    if not np.any(d):
        d = np.zeros(0)
    try:
        return Camera(cam_name, size, K[0, 0], K[1, 1], K[0, 2], K[1, 2], tuple(d),
                      tuple(rvec.ravel()) if rvec is not None else (0.0, 0.0, 0.0),
                      tuple(tvec.ravel()) if tvec is not None else (0.0, 0.0, 0.0))
    except (ValueError, TypeError) as exc:
        raise CalibrationFileError(f"{path}: {exc}") from None


def _cameras(cameras) -> tuple[Camera, ...]:
    cams = tuple(cameras)
    if not cams or not all(isinstance(c, Camera) for c in cams):
        raise TypeError("cameras: expected a non-empty sequence of calib.Camera")
    return cams


def _unit(length_unit_m) -> float:
    u = float(length_unit_m)
    if not math.isfinite(u) or u <= 0:
        raise ValueError(f"length_unit_m: expected a positive length in metres, got {length_unit_m!r}")
    return u
