"""``kinodigit synth``: a synthetic trial folder that the pipeline reads like a real one.

``vision.synth.render_synthetic_trial`` renders the frames, the calibration images
and the ground truth; this module adds what makes the folder a trial:
``trial.toml`` and ``calibration.toml`` (the true cameras, also kept as
``truth/cameras.toml``).
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

from calib import write_calibration
from kinematics import MODEL_LANDMARKS, BodyModel
from vision.synth import LOOKS, SynthSettings, render_synthetic_trial

from .trial import CameraSource, TrialError, TrialSpec, write_trial

__all__ = ["make_synthetic_trial", "read_landmark_names", "synth_settings_from_options"]


def synth_settings_from_options(options: dict, *, look: str | None = None) -> SynthSettings:
    """A :class:`vision.synth.SynthSettings` with the given fields changed from the defaults.

    Parameters
    ----------
    options : dict
        Field name -> value.
    look : str, optional
        A named look (``vision.synth.LOOKS``) whose fields are set first;
        ``options`` change them further.

    Raises
    ------
    ValueError
        For an unknown option or look, or a bad value (the message names it).

    Examples
    --------
    >>> synth_settings_from_options({"n_cameras": 3}).n_cameras
    3
    >>> s = synth_settings_from_options({"exposure_s": 0.002}, look="blur")
    >>> s.exposure_s, synth_settings_from_options({}, look="markerless").markers
    (0.002, False)
    """
    fields = {f.name for f in dataclasses.fields(SynthSettings)}
    unknown = sorted(set(options) - fields)
    if unknown:
        raise ValueError(f"unknown synthetic-trial options {', '.join(unknown)} (expected some of {', '.join(sorted(fields))})")
    if look is not None and look not in LOOKS:
        raise ValueError(f"look: expected one of {', '.join(LOOKS)}, got {look!r}")
    return SynthSettings(**{**(LOOKS[look] if look is not None else {}), **options})


MARKER_FILE = ".kinodigit-synthetic"


def read_landmark_names(path) -> dict[str, str]:
    """A ``--names`` file: TOML lines ``model_name = "trial name"`` (the form of ``[body.landmarks]``).

    Raises
    ------
    TrialError
        The file is missing or not TOML, a key is not a landmark of the body
        model, a value is not a name, or two landmarks would get one name.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "names.toml"
    >>> _ = f.write_text('head_vertex = "vertex"\\ncervicale = "neck"\\n')
    >>> read_landmark_names(f)
    {'head_vertex': 'vertex', 'cervicale': 'neck'}
    """
    import tomllib

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise TrialError(f"{path}: no such file (expected TOML lines model_name = \"trial name\")") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise TrialError(f"{path}: not valid TOML ({exc})") from None
    data = data.get("body", {}).get("landmarks", data) if isinstance(data.get("body"), dict) else data
    try:
        BodyModel(landmarks=data)
    except (TypeError, ValueError) as exc:
        raise TrialError(f"{path}: {exc}") from None
    names = [data.get(n, n) for n in MODEL_LANDMARKS]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise TrialError(f"{path}: {', '.join(twice)} would name two landmarks (expected one name per landmark)")
    return {k: str(v).strip() for k, v in data.items()}


def make_synthetic_trial(out, *, settings: SynthSettings | None = None, replace: bool = False,
                         progress=None, names=None) -> Path:
    """Render a synthetic trial into the folder ``out`` and make it a complete trial folder.

    Parameters
    ----------
    out : str or os.PathLike
        A folder that does not exist or is empty (a user's files are never
        overwritten).
    settings : vision.synth.SynthSettings, optional
    replace : bool
        Allow ``out`` to be a synthetic trial made earlier by this function
        (it carries a ``.kinodigit-synthetic`` marker file); it is replaced
        as a whole once the new trial is complete. Any other non-empty
        folder is still refused.
    progress : callable, optional
        ``progress(stage, done, total)``.
    names : mapping of str to str, optional
        The trial's own names for some of the athlete's landmarks (model
        name -> trial name, as :func:`read_landmark_names` reads them): the
        frames, ``trial.toml`` and the truth use them, and ``trial.toml``
        gets the ``[body.landmarks]`` lines that map them back.

    Returns
    -------
    pathlib.Path
        The trial folder, with ``trial.toml``, ``calibration.toml``,
        ``frames/``, ``calibration_images/`` and ``truth/``.

    Raises
    ------
    TrialError
        If ``out`` exists and is not an empty folder.
    """
    out = Path(out)
    previous = out.is_dir() and (out / MARKER_FILE).is_file()
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not (replace and previous):
        hint = " or pass --replace" if previous else ""
        raise TrialError(
            f"{out}: exists and is not an empty folder (choose a new folder for the synthetic trial{hint})"
        )
    settings = settings or SynthSettings()
    names = {k: v for k, v in (names or {}).items() if v != k}
    body = BodyModel(landmarks=names)  # checks the names
    # half-rendered folders are not left behind: render into a sibling, then rename
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = out.parent / f".{out.name}.partial"
    if staging.exists():
        shutil.rmtree(staging)
    cb = None
    if progress is not None:
        def cb(done: int) -> None:
            progress("render", done, settings.n_frames)
    try:
        trial = render_synthetic_trial(staging, settings, progress=cb,
                                       landmark_names=[names.get(n, n) for n in MODEL_LANDMARKS])
        write_calibration(staging / "calibration.toml", trial.cameras)
        write_calibration(staging / "truth" / "cameras.toml", trial.cameras)
        spec = TrialSpec(
            name="synthetic throwing turn",
            fps=trial.fps,
            landmarks=tuple(trial.landmarks),
            cameras=tuple(CameraSource(c.name, d) for c, d in zip(trial.cameras, trial.frame_dirs)),
            body=body,
        )
        write_trial(staging, spec)
        (staging / MARKER_FILE).write_text("made by kinodigit synth; may be replaced by kinodigit demo\n")
        if out.exists():
            old = out.parent / f".{out.name}.old"
            shutil.rmtree(old, ignore_errors=True)
            out.rename(old)
            staging.rename(out)
            shutil.rmtree(old)
        else:
            staging.rename(out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return out
