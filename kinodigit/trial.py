"""The trial folder: ``trial.toml`` and ``seeds.csv`` (see ``docs/trial-format.md``).

Readers validate everything and raise :class:`TrialError` with a one-line
message that names the file (and line, camera, landmark) and what was
expected. Writers are atomic.
"""

from __future__ import annotations

import csv
import io
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import tomli_w

from calib import Status, atomic_write_text
from kinematics import BodyModel, map_body

from .settings import RunSettings, settings_diff, settings_from_dict

__all__ = [
    "TRIAL_FORMAT_VERSION",
    "CameraSource",
    "SEED_STATUSES",
    "Seed",
    "TrialError",
    "TrialSpec",
    "finite_or_blank",
    "frames_path",
    "read_csv_rows",
    "read_seeds",
    "read_trial",
    "seeds_by_camera",
    "estimates_by_camera",
    "write_seeds",
    "write_trial",
]

TRIAL_FORMAT_VERSION = 1
#: The keys of a ``[[cameras]]`` table.
CAMERA_KEYS = ("name", "frames", "time_offset_s", "fps")
#: The largest time offset ``trial.toml`` takes, s.
MAX_TIME_OFFSET_S = 3600.0
SEEDS_COLUMNS = ("camera", "frame", "landmark", "x_px", "y_px")
#: The values of the optional ``status`` column of ``seeds.csv`` (empty means ``seeded``).
SEED_STATUSES = {"seeded": int(Status.SEEDED), "corrected": int(Status.CORRECTED), "estimated": int(Status.ESTIMATED)}


class TrialError(ValueError):
    """A trial folder file that is missing or wrong; the message says where and what."""


@dataclass(frozen=True)
class CameraSource:
    """Where one camera's frames are, and when they were exposed.

    Parameters
    ----------
    name : str
        Camera name, as in ``calibration.toml``.
    frames : str
        An image folder or a video file, relative to the trial folder (or
        absolute).
    time_offset_s : float, s
        Frame ``k`` of this camera was exposed at ``k / fps + time_offset_s``
        on the trial's clock (0: in step with it; ``kinodigit sync`` measures
        it).
    fps : float or None, frames/s
        The camera's own frame rate; None: the trial's ``fps``.
    """

    name: str
    frames: str
    time_offset_s: float = 0.0
    fps: float | None = None


@dataclass(frozen=True)
class TrialSpec:
    """The content of ``trial.toml``.

    Parameters
    ----------
    name : str
    fps : float, frames/s
    landmarks : tuple of str
        Landmark names in order (the ``K`` axis of every array).
    cameras : tuple of CameraSource
        Cameras in order (the ``C`` axis of every array).
    body : kinematics.BodyModel
        The ``[body]`` table: segment table, sex and the trial's names for
        the body model's landmarks (default: de Leva, male, the model's
        names).
    settings : kinodigit.settings.RunSettings
        The settings tree with the ``[settings]`` tables of ``trial.toml``
        on top of the defaults (the command line may change it further).
    """

    name: str
    fps: float
    landmarks: tuple[str, ...]
    cameras: tuple[CameraSource, ...]
    body: BodyModel = BodyModel()
    settings: RunSettings = RunSettings()

    @property
    def camera_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)

    @property
    def camera_fps(self) -> tuple[float, ...]:
        """Each camera's frame rate (its own ``fps`` or the trial's), frames/s."""
        return tuple(float(c.fps) if c.fps is not None else float(self.fps) for c in self.cameras)

    @property
    def time_offsets_s(self) -> tuple[float, ...]:
        """Each camera's ``time_offset_s``, s."""
        return tuple(float(c.time_offset_s) for c in self.cameras)

    @property
    def synchronised(self) -> bool:
        """Every camera exposes its frames at the trial's own instants (no offset, the trial's frame rate)."""
        return all(o == 0.0 for o in self.time_offsets_s) and all(f == float(self.fps) for f in self.camera_fps)


@dataclass(frozen=True)
class Seed:
    """One manual click: ``camera`` and ``landmark`` are indices into the trial's lists.

    ``status`` is ``Status.SEEDED`` (a seed) or ``Status.CORRECTED`` (a
    person's correction of a tracked sample), both key frames, or
    ``Status.ESTIMATED`` (a person's estimate of a landmark they cannot
    see: a position, never a template; :mod:`vision.estimated`).
    """

    camera: int
    frame: int
    landmark: int
    x_px: float
    y_px: float
    line: int = 0
    status: int = int(Status.SEEDED)


def _load_toml(path: Path) -> tuple[dict, str]:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise TrialError(f"{path}: no such file (expected a trial.toml in the trial folder)") from None
    except UnicodeDecodeError as exc:
        raise TrialError(f"{path}: not UTF-8 text ({exc})") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise TrialError(f"{path}: not valid TOML ({exc}; fix the file there)") from None


def _names(value, what: str, path: Path) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v.strip() for v in value):
        raise TrialError(f"{path}: {what}: expected a non-empty list of names, got {value!r}")
    names = tuple(v.strip() for v in value)
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise TrialError(f"{path}: {what}: duplicate names {', '.join(dupes)} (expected each name once)")
    return names


def read_trial(folder) -> TrialSpec:
    """Read and validate ``folder/trial.toml``.

    Parameters
    ----------
    folder : str or os.PathLike
        The trial folder.

    Returns
    -------
    TrialSpec

    Raises
    ------
    TrialError
    """
    path = Path(folder) / "trial.toml"
    data, text = _load_toml(path)
    required = ("format_version", "name", "fps", "landmarks", "cameras")
    missing = [k for k in required if k not in data]
    if missing:
        raise TrialError(f"{path}: missing keys {', '.join(missing)} (expected {', '.join(required)})")
    version = data["format_version"]
    if not isinstance(version, int) or isinstance(version, bool):
        raise TrialError(f"{path}: format_version: expected an integer, got {version!r}")
    if version != TRIAL_FORMAT_VERSION:
        raise TrialError(
            f"{path}: format_version {version} is not supported (this kinodigit reads version {TRIAL_FORMAT_VERSION})"
        )
    name = data["name"]
    if not isinstance(name, str):
        raise TrialError(f"{path}: name: expected a string, got {name!r}")
    fps = data["fps"]
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
        raise TrialError(f"{path}: fps: expected a positive number of frames per second, got {fps!r}")
    landmarks = _names(data["landmarks"], "landmarks", path)
    entries = data["cameras"]
    if not isinstance(entries, list) or not entries:
        raise TrialError(f"{path}: cameras: expected one or more [[cameras]] tables with name and frames")
    cameras = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict) or "name" not in entry or "frames" not in entry:
            raise TrialError(f"{path}: cameras[{i}]: expected keys name and frames, got {entry!r}")
        cname, frames = entry["name"], entry["frames"]
        if not isinstance(cname, str) or not cname.strip():
            raise TrialError(f"{path}: cameras[{i}]: name: expected a non-empty string, got {cname!r}")
        if not isinstance(frames, str) or not frames.strip():
            raise TrialError(
                f"{path}: camera {cname!r}: frames: expected an image folder or video path, got {frames!r}"
            )
        unknown = sorted(set(entry) - set(CAMERA_KEYS))
        if unknown:
            raise TrialError(f"{path}: camera {cname!r}: unknown key {unknown[0]!r} "
                             f"(expected {', '.join(CAMERA_KEYS)})")
        offset = entry.get("time_offset_s", 0.0)
        if isinstance(offset, bool) or not isinstance(offset, (int, float)) or not math.isfinite(offset) \
                or abs(offset) > MAX_TIME_OFFSET_S:
            raise TrialError(f"{path}: camera {cname!r}: time_offset_s: expected a time in seconds within "
                             f"+-{MAX_TIME_OFFSET_S:g} s (when its frame 0 was exposed), got {offset!r}")
        cam_fps = entry.get("fps")
        if cam_fps is not None and (isinstance(cam_fps, bool) or not isinstance(cam_fps, (int, float))
                                    or not math.isfinite(cam_fps) or cam_fps <= 0):
            raise TrialError(f"{path}: camera {cname!r}: fps: expected a positive number of frames per second, "
                             f"got {cam_fps!r}")
        cameras.append(CameraSource(cname.strip(), frames, float(offset), None if cam_fps is None else float(cam_fps)))
    _names([c.name for c in cameras], "cameras", path)
    body = _read_body(data.get("body"), landmarks, path, text=text)
    settings = _read_settings(data.get("settings"), path, text=text)
    return TrialSpec(name, float(fps), landmarks, tuple(cameras), body, settings)


def _read_settings(value, path: Path, *, text: str) -> RunSettings:
    """The ``[settings]`` tables of ``trial.toml`` on top of the defaults; an error names the key's line."""
    if value is None:
        return RunSettings()
    try:
        return settings_from_dict(value)
    except ValueError as exc:
        msg = str(exc)
        dotted = msg.split(":", 1)[0]
        table, _, key = f"settings.{dotted}".rpartition(".")
        line = _key_line(text, table, key) if " " not in dotted else None
        where = f"{path}: line {line}: [{table}] {key}" if line else f"{path}: [settings] {dotted}"
        raise TrialError(f"{where}: {msg.split(': ', 1)[1] if ': ' in msg else msg}") from None


def _key_line(text: str, table: str, key: str) -> int | None:
    """The line of ``key = ...`` in the TOML table ``table`` (``[body]``, ``[body.landmarks]`` or inline), if found."""
    current = ""
    header = re.compile(r"^\s*\[([^\[\]]+)\]\s*(#.*)?$")
    pattern = re.compile(r'(^|[{,\s])"?' + re.escape(key) + r'"?\s*=')
    parent, _, leaf = table.rpartition(".")
    for no, line in enumerate(text.splitlines(), start=1):
        m = header.match(line)
        if m:
            current = m.group(1).strip()
            continue
        if current == table and pattern.search(line.split("#")[0]):
            return no
        if parent and current == parent and re.match(r"^\s*" + re.escape(leaf) + r"\s*=", line) \
                and pattern.search(line.split("=", 1)[1]):
            return no
    return None


def _read_body(value, landmarks, path: Path, *, text: str) -> BodyModel:
    """The ``[body]`` table of ``trial.toml`` (absent: the default model), checked against the landmarks."""
    if value is None:
        return BodyModel()

    def where(table: str, key: str) -> str:
        line = _key_line(text, table, key)
        return f"{path}: line {line}: [{table}] {key}" if line else f"{path}: [{table}] {key}"

    if not isinstance(value, dict):
        raise TrialError(f"{path}: body: expected a [body] table (model, sex, [body.landmarks]), got {value!r}")
    unknown = sorted(set(value) - {"model", "sex", "landmarks"})
    if unknown:
        raise TrialError(f"{where('body', unknown[0])}: unknown key (expected model, sex and a [body.landmarks] table)")
    model = value.get("model", "deleva")
    sex = value.get("sex", "male")
    mapping = value.get("landmarks", {})
    try:
        BodyModel(model=model)
    except ValueError as exc:
        raise TrialError(f"{where('body', 'model')}: {str(exc).removeprefix('model: ')}") from None
    try:
        BodyModel(model=model, sex=sex)
    except ValueError as exc:
        raise TrialError(f"{where('body', 'sex')}: {str(exc).removeprefix('sex: ')}") from None
    if not isinstance(mapping, dict):
        raise TrialError(f"{path}: [body] landmarks: expected a table of model name = trial name, got {mapping!r}")
    given: dict = {}
    for key, name in mapping.items():  # one line at a time: the first that does not fit is named
        given[key] = name
        try:
            map_body(BodyModel(model=model, sex=sex, landmarks=given), landmarks)
        except (ValueError, TypeError) as exc:
            msg = str(exc).removeprefix("landmarks: ")
            msg = msg.split(": ", 1)[1] if msg.startswith((f"{key}: ", f"{key} = ")) else msg
            raise TrialError(f"{where('body.landmarks', key)}: {msg}") from None
    return BodyModel(model=model, sex=sex, landmarks=mapping)


def _camera_table(c: CameraSource) -> dict:
    """A ``[[cameras]]`` table: ``time_offset_s`` only when nonzero, ``fps`` only when the camera has its own."""
    table = {"name": c.name, "frames": c.frames}
    if c.time_offset_s != 0.0:
        table["time_offset_s"] = float(c.time_offset_s)
    if c.fps is not None:
        table["fps"] = float(c.fps)
    return table


def trial_to_toml(spec: TrialSpec) -> str:
    """The text of ``trial.toml`` for ``spec`` (a ``[body]`` table only where it is not the default)."""
    data = {
        "format_version": TRIAL_FORMAT_VERSION,
        "name": spec.name,
        "fps": float(spec.fps),
        "landmarks": list(spec.landmarks),
        "cameras": [_camera_table(c) for c in spec.cameras],
    }
    diff = settings_diff(spec.settings, RunSettings())
    if diff:
        data["settings"] = diff
    if spec.body != BodyModel():
        body = {"model": spec.body.model}
        if spec.body.model != "none":
            body["sex"] = spec.body.sex
        if spec.body.landmarks:
            body["landmarks"] = dict(spec.body.landmarks)
        data["body"] = body
    return tomli_w.dumps(data)


def write_trial(folder, spec: TrialSpec) -> Path:
    """Write ``folder/trial.toml`` atomically; :func:`read_trial` gives ``spec`` back."""
    if not isinstance(spec, TrialSpec):
        raise TypeError(f"spec: expected a TrialSpec, got {type(spec).__name__}")
    return atomic_write_text(Path(folder) / "trial.toml", trial_to_toml(spec))


def read_csv_rows(path, columns) -> list[tuple[int, dict[str, str]]]:
    """Rows of a CSV file with a required header, as ``(line_number, row)`` pairs.

    A UTF-8 byte-order mark and Windows line ends are accepted; blank lines are
    skipped. Extra columns are allowed and kept.

    Raises
    ------
    TrialError
        Missing file, a header without the required ``columns``, or a row with
        the wrong number of fields.
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except FileNotFoundError:
        raise TrialError(f"{path}: no such file") from None
    except UnicodeDecodeError as exc:
        raise TrialError(f"{path}: not UTF-8 text ({exc})") from None
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise TrialError(f"{path}: empty file (expected a header line {','.join(columns)})") from None
    missing = [c for c in columns if c not in header]
    if missing:
        raise TrialError(
            f"{path}: line 1: missing columns {', '.join(missing)} (expected header {','.join(columns)})"
        )
    rows = []
    for fields in reader:
        line = reader.line_num
        if not fields or all(not f.strip() for f in fields):
            continue
        if len(fields) != len(header):
            raise TrialError(f"{path}: line {line}: expected {len(header)} fields, got {len(fields)}")
        rows.append((line, {h: f.strip() for h, f in zip(header, fields)}))
    return rows


def _float(text: str, column: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise TrialError(f"{where}: {column}: expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise TrialError(f"{where}: {column}: expected a finite number, got {text!r}")
    return value


def _int(text: str, column: str, where: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise TrialError(f"{where}: {column}: expected a whole number, got {text!r}") from None
    if value < 0:
        raise TrialError(f"{where}: {column}: expected a frame index >= 0, got {value}")
    return value


def read_seeds(folder, spec: TrialSpec) -> tuple[Seed, ...]:
    """Read ``folder/seeds.csv`` (``camera,frame,landmark,x_px,y_px``).

    Returns
    -------
    tuple of Seed
        With camera and landmark as indices into ``spec``.

    Raises
    ------
    TrialError
        Unknown camera or landmark, bad numbers, or two clicks for the same
        camera, frame and landmark; the message gives the line.
    """
    path = Path(folder) / "seeds.csv"
    cams = {n: i for i, n in enumerate(spec.camera_names)}
    lms = {n: i for i, n in enumerate(spec.landmarks)}
    seen: dict[tuple[int, int, int], int] = {}
    seeds = []
    for line, row in read_csv_rows(path, SEEDS_COLUMNS):
        where = f"{path}: line {line}"
        if row["camera"] not in cams:
            raise TrialError(
                f"{where}: camera {row['camera']!r} is not in trial.toml (expected one of {', '.join(cams)})"
            )
        if row["landmark"] not in lms:
            raise TrialError(
                f"{where}: landmark {row['landmark']!r} is not in trial.toml (expected one of {', '.join(lms)})"
            )
        kind = row.get("status", "") or "seeded"
        if kind not in SEED_STATUSES:
            raise TrialError(f"{where}: status: expected {', '.join(SEED_STATUSES)} (or empty), got {kind!r}")
        seed = Seed(
            cams[row["camera"]],
            _int(row["frame"], "frame", where),
            lms[row["landmark"]],
            _float(row["x_px"], "x_px", where),
            _float(row["y_px"], "y_px", where),
            line,
            SEED_STATUSES[kind],
        )
        key = (seed.camera, seed.frame, seed.landmark)
        if key in seen:
            raise TrialError(
                f"{where}: a second click for camera {row['camera']!r}, frame {seed.frame}, "
                f"landmark {row['landmark']!r} (first on line {seen[key]})"
            )
        seen[key] = line
        seeds.append(seed)
    if not seeds:
        raise TrialError(f"{path}: no seeds (expected at least one click per landmark to track)")
    return tuple(seeds)


def write_seeds(folder, seeds, spec: TrialSpec) -> Path:
    """Write ``folder/seeds.csv`` atomically, sorted by camera (trial order), frame, landmark.

    The ``status`` column (``seeded``, ``corrected`` or ``estimated``) is
    written when any seed is not a plain seed.
    """
    names = {v: k for k, v in SEED_STATUSES.items()}
    bad = [s.status for s in seeds if s.status not in names]
    if bad:
        raise ValueError(f"seeds: status: expected Status.SEEDED, Status.CORRECTED or Status.ESTIMATED, got {bad[0]!r}")
    with_status = any(s.status != Status.SEEDED for s in seeds)  # the column is written once it says something
    lines = [",".join((*SEEDS_COLUMNS, "status") if with_status else SEEDS_COLUMNS)]
    for s in sorted(seeds, key=lambda s: (s.camera, s.frame, s.landmark)):
        lines.append(
            f"{spec.cameras[s.camera].name},{s.frame},{spec.landmarks[s.landmark]},{float(s.x_px)!r},"
            f"{float(s.y_px)!r}" + (f",{names[s.status]}" if with_status else "")
        )
    return atomic_write_text(Path(folder) / "seeds.csv", "\n".join(lines) + "\n")


def seeds_by_camera(seeds, n_cameras: int) -> list[dict[int, list[tuple]]]:
    """Group seeds for the tracker: per camera, ``landmark -> [(frame, x_px, y_px), ...]``.

    A correction is ``(frame, x_px, y_px, Status.CORRECTED)``: the tracker
    keeps that status for the key frame. Estimates (``Status.ESTIMATED``) are
    not key frames and are left out: :func:`estimates_by_camera` has them.
    """
    out: list[dict[int, list[tuple]]] = [{} for _ in range(n_cameras)]
    for s in seeds:
        if s.status == Status.ESTIMATED:
            continue
        key = (s.frame, s.x_px, s.y_px) if s.status == Status.SEEDED else (s.frame, s.x_px, s.y_px, int(s.status))
        out[s.camera].setdefault(s.landmark, []).append(key)
    for per_cam in out:
        for clicks in per_cam.values():
            clicks.sort()
    return out


def estimates_by_camera(seeds, n_cameras: int) -> list[dict[int, list[tuple[int, float, float]]]]:
    """The estimated clicks: per camera, ``landmark -> [(frame, x_px, y_px), ...]`` (for :func:`vision.apply_estimates`)."""
    out: list[dict[int, list[tuple[int, float, float]]]] = [{} for _ in range(n_cameras)]
    for s in seeds:
        if s.status == Status.ESTIMATED:
            out[s.camera].setdefault(s.landmark, []).append((s.frame, s.x_px, s.y_px))
    for per_cam in out:
        for rows in per_cam.values():
            rows.sort()
    return out


def frames_path(folder, source: CameraSource) -> Path:
    """The absolute path of a camera's frames (folder or video)."""
    p = Path(source.frames)
    return p if p.is_absolute() else Path(folder) / p


def finite_or_blank(value: float) -> str:
    """A CSV cell: ``repr`` of a finite float, empty for NaN."""
    return "" if not np.isfinite(value) else repr(float(value))
