"""``calibration.toml``: the cameras of a trial, in order, with units.

Format (``format_version = 1``)::

    format_version = 1
    units = "m"
    pixel_origin = "center of top-left pixel"

    [[cameras]]
    name = "A"
    image_size = [1024, 768]              # width, height in px
    K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]   # px
    dist = [k1, k2, p1, p2, k3]           # OpenCV order, 0, 4, 5, 8 or 12 values
    rvec = [rx, ry, rz]                   # world -> camera Rodrigues vector, rad
    tvec = [tx, ty, tz]                   # world -> camera translation, m

Cameras are kept in the order of the file. Free-form notes may go in an
``[extra]`` table, which the reader ignores; any other unknown key is an error,
so that typos are caught.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import tomli_w

from .camera import Camera
from .fileio import atomic_write_text

__all__ = ["CalibrationFileError", "read_calibration", "write_calibration", "FORMAT_VERSION"]

FORMAT_VERSION = 1
_TOP_KEYS = {"format_version", "units", "pixel_origin", "cameras", "extra"}
_CAMERA_KEYS = {"name", "image_size", "K", "dist", "rvec", "tvec"}


class CalibrationFileError(ValueError):
    """A calibration file that cannot be read; the message names the file and the fault."""


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _numbers(value, where: str, length: int | None, path: Path) -> list[float]:
    if not isinstance(value, list) or not all(_is_number(v) for v in value):
        raise CalibrationFileError(f"{path}: {where}: expected a list of finite numbers, got {value!r}")
    if length is not None and len(value) != length:
        raise CalibrationFileError(f"{path}: {where}: expected {length} numbers, got {len(value)}")
    return [float(v) for v in value]


def _parse_camera(entry, index: int, path: Path) -> Camera:
    where = f"cameras[{index}]"
    if not isinstance(entry, dict):
        raise CalibrationFileError(f"{path}: {where}: expected a table, got {type(entry).__name__}")
    name = entry.get("name")
    if isinstance(name, str) and name:
        where = f"camera {name!r}"
    missing = sorted(_CAMERA_KEYS - set(entry))
    if missing:
        raise CalibrationFileError(f"{path}: {where}: missing keys {', '.join(missing)}")
    unknown = sorted(set(entry) - _CAMERA_KEYS)
    if unknown:
        raise CalibrationFileError(
            f"{path}: {where}: unknown keys {', '.join(unknown)} (expected {', '.join(sorted(_CAMERA_KEYS))})"
        )
    if not isinstance(name, str) or not name:
        raise CalibrationFileError(f"{path}: {where}: name: expected a non-empty string, got {name!r}")
    size = entry["image_size"]
    if (
        not isinstance(size, list)
        or len(size) != 2
        or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)
    ):
        raise CalibrationFileError(
            f"{path}: {where}: image_size: expected [width, height] as positive integers, got {size!r}"
        )
    K = entry["K"]
    if not isinstance(K, list) or len(K) != 3:
        raise CalibrationFileError(f"{path}: {where}: K: expected a 3x3 matrix, got {K!r}")
    rows = [_numbers(row, f"K[{i}]", 3, path) for i, row in enumerate(K)]
    if rows[0][1] != 0.0 or rows[1][0] != 0.0 or rows[2] != [0.0, 0.0, 1.0]:
        raise CalibrationFileError(
            f"{path}: {where}: K: expected [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew), got {K!r}"
        )
    if rows[0][0] <= 0 or rows[1][1] <= 0:
        raise CalibrationFileError(
            f"{path}: {where}: K: expected positive focal lengths fx, fy (px), got {rows[0][0]}, {rows[1][1]}"
        )
    dist = _numbers(entry["dist"], "dist", None, path)
    if len(dist) not in (0, 4, 5, 8, 12):
        raise CalibrationFileError(
            f"{path}: {where}: dist: expected 0, 4, 5, 8 or 12 OpenCV coefficients, got {len(dist)}"
        )
    rvec = _numbers(entry["rvec"], "rvec", 3, path)
    tvec = _numbers(entry["tvec"], "tvec", 3, path)
    return Camera(
        name, tuple(size), rows[0][0], rows[1][1], rows[0][2], rows[1][2], tuple(dist), tuple(rvec), tuple(tvec)
    )


def read_calibration(path) -> tuple[Camera, ...]:
    """Read the cameras of a ``calibration.toml``, in file order.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    tuple of Camera

    Raises
    ------
    CalibrationFileError
        Missing file, invalid TOML, missing or mistyped keys, a
        ``format_version`` other than 1, units other than metres, duplicate
        camera names. The message names the file, the camera and the key.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise CalibrationFileError(f"{path}: no such calibration file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CalibrationFileError(f"{path}: not valid TOML ({exc}; fix the file there)") from None
    missing = sorted({"format_version", "units", "cameras"} - set(data))
    if missing:
        raise CalibrationFileError(f"{path}: missing keys {', '.join(missing)} (expected format_version, units, "
                                   "pixel_origin and [[cameras]]; see docs/trial-format.md)")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise CalibrationFileError(f"{path}: unknown top-level keys {', '.join(unknown)}")
    version = data["format_version"]
    if not isinstance(version, int) or isinstance(version, bool):
        raise CalibrationFileError(f"{path}: format_version: expected an integer, got {version!r}")
    if version != FORMAT_VERSION:
        raise CalibrationFileError(
            f"{path}: format_version {version} is not supported (this kinodigit reads version {FORMAT_VERSION})"
        )
    if data["units"] != "m":
        raise CalibrationFileError(f"{path}: units: expected \"m\", got {data['units']!r}")
    entries = data["cameras"]
    if not isinstance(entries, list) or not entries:
        raise CalibrationFileError(f"{path}: cameras: expected one or more [[cameras]] tables")
    cameras = []
    for i, entry in enumerate(entries):
        try:
            cameras.append(_parse_camera(entry, i, path))
        except (ValueError, TypeError) as exc:
            if isinstance(exc, CalibrationFileError):
                raise
            raise CalibrationFileError(f"{path}: cameras[{i}]: {exc}") from None
    names = [c.name for c in cameras]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise CalibrationFileError(f"{path}: duplicate camera names {', '.join(dupes)}")
    return tuple(cameras)


def calibration_to_toml(cameras, *, extra: dict | None = None) -> str:
    """The text of a ``calibration.toml`` for ``cameras`` (in their order), with an optional ``[extra]`` table of notes."""
    cameras = tuple(cameras)
    if not cameras or not all(isinstance(c, Camera) for c in cameras):
        raise TypeError("cameras: expected a non-empty sequence of calib.Camera")
    doc = {
        "format_version": FORMAT_VERSION,
        "units": "m",
        "pixel_origin": "center of top-left pixel",
        "cameras": [
            {
                "name": c.name,
                "image_size": list(c.image_size),
                "K": [list(map(float, row)) for row in c.K],
                "dist": list(c.dist),
                "rvec": list(c.rvec),
                "tvec": list(c.tvec_m),
            }
            for c in cameras
        ],
    }
    if extra:
        if not isinstance(extra, dict):
            raise TypeError(f"extra: expected a dict of notes, got {type(extra).__name__}")
        doc["extra"] = extra
    return tomli_w.dumps(doc)


def write_calibration(path, cameras, *, extra: dict | None = None) -> Path:
    """Write ``cameras`` to ``path`` as ``calibration.toml``, atomically.

    Floats are written with full precision, so a write and a read give back
    equal cameras. ``extra``: free notes for the ``[extra]`` table (TOML
    values: numbers, strings, lists, tables), which the reader ignores.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> cam = Camera("A", (640, 480), 800.0, 801.0, 319.5, 239.5, (0.1, 0, 0, 0), (0.1, 0.2, 0.3), (1, 2, 30))
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "calibration.toml"
    >>> _ = write_calibration(p, [cam])
    >>> read_calibration(p) == (cam,)
    True
    """
    return atomic_write_text(path, calibration_to_toml(cameras, extra=extra))
