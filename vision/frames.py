"""Frames of one camera: a folder of numbered images or a video file.

Every frame comes back as a 2-D grey ``float32`` ndarray ``(H, W)`` in
``[0, 1]``: 8-bit sources are divided by 255, 16-bit sources by 65535, and
colour images are converted to grey with OpenCV's weights
(``0.299 R + 0.587 G + 0.114 B``) before scaling. Image points on these
frames follow ``docs/conventions.md``: ``(x, y)`` px, the origin at the centre
of the top-left pixel, so pixel ``(row i, col j)`` is centred on ``x = j``,
``y = i``.

The sources:

* :class:`ImageFolderFrames` -- a folder of image files ordered by the number
  in their names (:func:`list_frame_files`). Every access decodes one file;
  random access costs the same as sequential access.
* :class:`vision.video.VideoFrames` -- a video file read with
  ``cv2.VideoCapture``. The frame count is found by decoding the whole file
  once when it is opened (``CAP_PROP_FRAME_COUNT`` is only a container
  estimate). Sequential reads decode each frame once; a jump backwards or
  far ahead seeks (see that class for the cost and how seeks are verified).
* :class:`ArrayFrames` -- frames already in memory (tests, synthetic trials).

All three are :class:`FrameSource`: ``len(source)``, ``source[i]``,
``source.iter_frames(start, stop, step)`` yielding ``(index, frame)`` pairs,
``source.image_size`` ``(width, height)`` px and ``source.path``.
"""

from __future__ import annotations

import abc
import logging
import operator
import os
import re
from collections.abc import Iterator, Sequence
from pathlib import Path

import cv2
import numpy as np

__all__ = [
    "FrameError",
    "FrameSource",
    "ImageFolderFrames",
    "ArrayFrames",
    "IMAGE_SUFFIXES",
    "list_frame_files",
    "open_frames",
    "to_grey_float32",
]

logger = logging.getLogger(__name__)

#: File name suffixes (lower case) read as frame images.
IMAGE_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp"})

_IMAGE_KINDS = "PNG/JPEG/TIFF/BMP"
# Files that file managers leave in image folders; ignored like dot-files.
_HIDDEN_NAMES = frozenset({"thumbs.db", "desktop.ini"})


class FrameError(ValueError):
    """Bad frame input: a missing/empty folder, an undecodable file, a size change.

    The message is one line naming the file (and the frame index and camera
    where known) and what was expected.
    """


def camera_prefix(camera: str | None) -> str:
    """The start of a frame error's message: ``"camera A: "``, or nothing without a camera name."""
    return f"camera {camera}: " if camera is not None else ""


def to_grey_float32(image: np.ndarray, *, name: str = "image") -> np.ndarray:
    """Convert a decoded 8/16-bit grey or colour image to grey ``float32`` in [0, 1].

    Parameters
    ----------
    image : (H, W) or (H, W, C) uint8 or uint16 ndarray
        A decoded image; ``C`` is 1, 3 (BGR) or 4 (BGRA), OpenCV's order.
    name : str
        How to name the image in error messages (a file name).

    Returns
    -------
    (H, W) float32 ndarray
        Grey levels in [0, 1]: 8-bit values / 255, 16-bit values / 65535. A
        new array; ``image`` is not modified.

    Raises
    ------
    FrameError
        For another pixel type or channel count.

    Examples
    --------
    >>> to_grey_float32(np.array([[0, 255]], dtype=np.uint8)).tolist()
    [[0.0, 1.0]]
    >>> bgr = np.zeros((1, 1, 3), dtype=np.uint16); bgr[..., 2] = 65535  # pure red
    >>> round(float(to_grey_float32(bgr)[0, 0]), 3)
    0.299
    """
    img = np.asarray(image)
    if img.dtype == np.uint8:
        scale = 1.0 / 255.0
    elif img.dtype == np.uint16:
        scale = 1.0 / 65535.0
    else:
        raise FrameError(f"{name}: unsupported pixel type {img.dtype} (expected 8-bit or 16-bit samples)")
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim == 2:
        grey = img.astype(np.float32)
    elif img.ndim == 3 and img.shape[2] in (3, 4):
        code = cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        grey = cv2.cvtColor(img.astype(np.float32), code)
    else:
        raise FrameError(f"{name}: unsupported image shape {img.shape} (expected grey, BGR or BGRA)")
    grey *= np.float32(scale)
    return grey


def _is_hidden(name: str) -> bool:
    return name.startswith(".") or name.lower() in _HIDDEN_NAMES


def list_frame_files(folder, *, camera: str | None = None) -> list[Path]:
    """Image files of a folder in frame order.

    Files are ordered by the last integer in their name (without the
    suffix), numerically: ``f2.png`` comes before ``f10.png``. Hidden files
    (names starting with ``.``, ``Thumbs.db``, ``desktop.ini``) and
    sub-folders are ignored. Numbers need not be consecutive; a gap is
    logged as a warning because it usually means dropped frames.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder.
    camera : str, optional
        Camera name, quoted in error messages.

    Returns
    -------
    list of pathlib.Path
        The image files, sorted by frame number.

    Raises
    ------
    FrameError
        If the folder is missing, holds no image, holds a file that is not
        an image (by suffix: PNG/JPEG/TIFF/BMP), a file without a number in
        its name, or two files with the same number.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     for n in ("f10.png", "f2.png", "f1.png", ".DS_Store"):
    ...         _ = (Path(d) / n).write_bytes(b"")
    ...     [p.name for p in list_frame_files(d)]
    ['f1.png', 'f2.png', 'f10.png']
    """
    folder = Path(os.fspath(folder))
    pre = camera_prefix(camera)
    if not folder.is_dir():
        what = "is not a folder" if folder.exists() else "folder not found"
        raise FrameError(f"{pre}{folder}: {what} (expected a folder of {_IMAGE_KINDS} frame images)")
    numbered: dict[int, Path] = {}
    for entry in sorted(folder.iterdir()):
        if _is_hidden(entry.name) or entry.is_dir():
            continue
        if entry.suffix.lower() not in IMAGE_SUFFIXES:
            raise FrameError(
                f"{pre}{entry}: not an image file (expected only {_IMAGE_KINDS} frame images in {folder})"
            )
        digits = re.findall(r"\d+", entry.stem)
        if not digits:
            raise FrameError(f"{pre}{entry}: no frame number in the file name (expected e.g. frame_0001{entry.suffix})")
        number = int(digits[-1])
        if number in numbered:
            raise FrameError(
                f"{pre}{entry}: frame number {number} is also used by {numbered[number].name} "
                "(expected one file per frame number)"
            )
        numbered[number] = entry
    if not numbered:
        raise FrameError(f"{pre}{folder}: no image files (expected {_IMAGE_KINDS} frame images)")
    numbers = sorted(numbered)
    steps = np.diff(numbers)
    if steps.size and np.any(steps != steps[0]):
        k = int(np.flatnonzero(steps != steps[0])[0])
        logger.warning(
            "%s%s: frame numbers are not evenly spaced: %s is followed by %s (dropped frames?)",
            pre, folder, numbered[numbers[k]].name, numbered[numbers[k + 1]].name,
        )
    return [numbered[n] for n in numbers]


def _size_text(shape) -> str:
    return f"{shape[1]}x{shape[0]} px"


class FrameSource(abc.ABC):
    """The frames of one camera, as 2-D grey ``float32`` arrays in [0, 1].

    Attributes
    ----------
    path : pathlib.Path or None
        The folder or video file (``None`` for in-memory frames).
    image_size : (2,) tuple of int
        ``(width, height)`` px, as in OpenCV.
    camera : str or None
        Camera name used in error messages.
    """

    path: Path | None
    image_size: tuple[int, int]
    camera: str | None = None

    @abc.abstractmethod
    def __len__(self) -> int:
        """Number of frames."""

    @abc.abstractmethod
    def _read(self, index: int) -> np.ndarray:
        """Frame ``index`` (already range-checked, non-negative)."""

    def _index(self, index) -> int:
        try:
            i = operator.index(index)
        except TypeError:
            raise TypeError(f"frame index: expected an integer, got {type(index).__name__}") from None
        n = len(self)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"frame index: expected -{n}..{n - 1} for {n} frames, got {index}")
        return i

    def __getitem__(self, index) -> np.ndarray:
        """Frame ``index`` as a (H, W) float32 array (negative indices count from the end)."""
        return self._read(self._index(index))

    def _range(self, start, stop, step) -> range:
        def integer(name, value) -> int:
            try:
                return operator.index(value)
            except TypeError:
                raise TypeError(f"{name}: expected an integer, got {type(value).__name__}") from None

        n = len(self)
        step = integer("step", step)
        if step == 0:
            raise ValueError("step: expected a non-zero integer, got 0")
        start = integer("start", (0 if step > 0 else n - 1) if start is None else start)
        if not 0 <= start < n:
            raise ValueError(f"start: expected a frame index 0..{n - 1}, got {start}")
        if stop is None:
            stop = n if step > 0 else -1
        else:
            stop = integer("stop", stop)
            if not 0 <= stop <= n:
                raise ValueError(f"stop: expected None or 0..{n}, got {stop}")
        return range(start, stop, step)

    def iter_frames(self, start: int | None = None, stop: int | None = None, step: int = 1
                    ) -> Iterator[tuple[int, np.ndarray]]:
        """Iterate over frames, forwards or backwards, decoding each frame once.

        Parameters
        ----------
        start : int, optional
            First frame index; default 0 for ``step > 0``, the last frame for
            ``step < 0``.
        stop : int, optional
            End index, excluded (as in ``range``); default: run to the end
            in the direction of ``step`` (frame 0 included when going back).
        step : int
            Non-zero index increment; ``-1`` iterates backwards.

        Yields
        ------
        index : int
            Frame index.
        frame : (H, W) float32 ndarray
            The frame, grey in [0, 1].
        """
        for i in self._range(start, stop, step):
            yield i, self._read(i)

    def close(self) -> None:
        """Release any open file handle (the source stays usable and reopens on demand)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _check_size(self, frame: np.ndarray, index: int, name: str) -> None:
        w, h = self.image_size
        if frame.shape != (h, w):
            raise FrameError(
                f"{camera_prefix(self.camera)}{name}: frame {index} is {_size_text(frame.shape)}, "
                f"expected {w}x{h} px (the size of frame 0)"
            )

    def __repr__(self) -> str:
        w, h = self.image_size
        return f"{type(self).__name__}({str(self.path)!r}, {len(self)} frames, {w}x{h} px)"


def _decode_image_file(path: Path, *, camera: str | None, index: int | None, expect: str | None = None):
    """(grey float32 frame, its file's sample format) of one image file; ``expect``: the format it must have."""
    where = f"{camera_prefix(camera)}{path}" + (f" (frame {index})" if index is not None else "")
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except OSError as exc:
        raise FrameError(f"{where}: cannot read file ({exc.strerror or exc})") from None
    if data.size == 0:
        raise FrameError(f"{where}: empty file (0 bytes; expected {_IMAGE_KINDS}): copy the frame again")
    try:
        img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        reason = ("more pixels than OpenCV decodes (2^30)" if "MAX_IMAGE_PIXELS" in str(exc)
                  else str(exc).strip().splitlines()[-1])
        raise FrameError(f"{where}: cannot decode image: {reason}") from None
    if img is None:
        raise FrameError(f"{where}: cannot decode image (expected {_IMAGE_KINDS}; a truncated or damaged file?)")
    fmt = sample_format(img)
    if expect is not None and fmt != expect:
        raise FrameError(f"{where}: {fmt}, but frame 0 is {expect} (expected every frame of a camera in one "
                         "format: export them alike)")
    return to_grey_float32(img, name=where), fmt


def sample_format(image: np.ndarray) -> str:
    """A decoded image's sample format in words: bit depth and grey or colour.

    Examples
    --------
    >>> sample_format(np.zeros((2, 2), np.uint8)), sample_format(np.zeros((2, 2, 3), np.uint16))
    ('8-bit grey', '16-bit colour')
    """
    img = np.asarray(image)
    bits = {np.dtype(np.uint8): "8-bit", np.dtype(np.uint16): "16-bit"}.get(img.dtype, str(img.dtype))
    colour = img.ndim == 3 and img.shape[2] > 1
    return f"{bits} {'colour' if colour else 'grey'}"


def _frame_slots(files: list[Path]):
    """Frame index -> file (None for a number missing from an evenly numbered sequence), and the missing numbers.

    The numbering step is the most common difference between consecutive
    numbers; a gap that is a whole multiple of it is a dropped frame: its
    index is kept (reading it raises :class:`FrameError`), so the cameras of
    a trial stay in step. Any other spacing keeps the files as they are.
    """
    numbers = [int(re.findall(r"\d+", f.stem)[-1]) for f in files]
    if len(numbers) < 3:
        return list(files), {}
    diffs = np.diff(numbers)
    step = int(np.bincount(diffs).argmax()) if diffs.min() > 0 else 0
    if step <= 0 or np.any(diffs % step):
        return list(files), {}
    slots: list[Path | None] = []
    missing: dict[int, int] = {}
    for f, n, nxt in zip(files, numbers, numbers[1:] + [None]):
        slots.append(f)
        if nxt is not None:
            for m in range(n + step, nxt, step):
                missing[len(slots)] = m
                slots.append(None)
    return slots, missing


class ImageFolderFrames(FrameSource):
    """Frames stored as numbered image files in one folder.

    Every access decodes one file (no caching), so ``source[i]`` costs the
    same in any order. Frame 0 is decoded when the source is created, to
    know the image size; any later frame of another size raises
    :class:`FrameError`. A number missing from an evenly numbered sequence
    (a dropped frame) keeps its frame index, and reading it raises
    :class:`FrameError` naming it, so the cameras stay in step.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder (see :func:`list_frame_files` for which files count).
    camera : str, optional
        Camera name quoted in error messages.
    """

    def __init__(self, folder, *, camera: str | None = None):
        self.camera = camera
        files = list_frame_files(folder, camera=camera)
        self.path = Path(os.fspath(folder))
        self.slots, self.missing = _frame_slots(files)
        self.files: tuple[Path, ...] = tuple(f for f in self.slots if f is not None)
        first, self.sample_format = _decode_image_file(self.files[0], camera=camera, index=0)
        self.image_size = (int(first.shape[1]), int(first.shape[0]))

    def __len__(self) -> int:
        return len(self.slots)

    def _read(self, index: int) -> np.ndarray:
        path = self.slots[index]
        if path is None:
            raise FrameError(f"{camera_prefix(self.camera)}{self.path}: frame {index} is missing (no file numbered "
                             f"{self.missing[index]} between its neighbours; expected one file per frame)")
        frame, _ = _decode_image_file(path, camera=self.camera, index=index, expect=self.sample_format)
        self._check_size(frame, index, str(path))
        return frame


class ArrayFrames(FrameSource):
    """Frames already in memory: a ``(T, H, W)`` array or a sequence of ``(H, W)`` arrays.

    Frames are returned as ``float32``, converted on access when needed
    (the input is never modified): float frames are used as they are,
    ``uint8``/``uint16`` frames are scaled to [0, 1] as files are.

    Parameters
    ----------
    frames : (T, H, W) array_like or sequence of (H, W) array_like
        Grey frames, intensities nominally in [0, 1].

    Examples
    --------
    >>> src = ArrayFrames(np.zeros((3, 4, 5)))
    >>> len(src), src.image_size, src[2].dtype
    (3, (5, 4), dtype('float32'))
    >>> [i for i, _ in src.iter_frames(step=-1)]
    [2, 1, 0]
    """

    def __init__(self, frames: Sequence | np.ndarray):
        self.path = None
        if isinstance(frames, np.ndarray):
            if frames.ndim != 3:
                raise FrameError(f"frames: expected a (T, H, W) array, got shape {frames.shape}")
            self._frames: Sequence = frames
        else:
            self._frames = list(frames)
        if len(self._frames) == 0:
            raise FrameError("frames: expected at least one frame, got none")
        first = np.asarray(self._frames[0])
        if first.ndim != 2:
            raise FrameError(f"frames[0]: expected a 2-D grey image (H, W), got shape {first.shape}")
        self.image_size = (int(first.shape[1]), int(first.shape[0]))

    def __len__(self) -> int:
        return len(self._frames)

    def _read(self, index: int) -> np.ndarray:
        frame = np.asarray(self._frames[index])
        if frame.ndim != 2 or frame.shape != (self.image_size[1], self.image_size[0]):
            raise FrameError(
                f"frames[{index}]: expected a {self.image_size[0]}x{self.image_size[1]} px 2-D image "
                f"(the size of frame 0), got shape {frame.shape}"
            )
        if frame.dtype in (np.uint8, np.uint16):
            return to_grey_float32(frame, name=f"frames[{index}]")
        if not np.issubdtype(frame.dtype, np.floating):
            raise FrameError(f"frames[{index}]: expected float, uint8 or uint16 samples, got {frame.dtype}")
        return frame.astype(np.float32, copy=False)

    def __repr__(self) -> str:
        w, h = self.image_size
        return f"ArrayFrames({len(self)} frames, {w}x{h} px)"


def open_frames(path, *, camera: str | None = None) -> FrameSource:
    """Open a camera's frames: a folder of numbered images or a video file.

    Parameters
    ----------
    path : str or os.PathLike
        A folder (-> :class:`ImageFolderFrames`) or a video file
        (-> :class:`vision.video.VideoFrames`).
    camera : str, optional
        Camera name quoted in error messages.

    Returns
    -------
    FrameSource
        Frames as 2-D grey float32 arrays in [0, 1].

    Raises
    ------
    FrameError
        If ``path`` does not exist, is a single image, or cannot be read
        (see the classes).
    """
    p = Path(os.fspath(path))
    if p.is_dir():
        return ImageFolderFrames(p, camera=camera)
    if not p.exists():
        raise FrameError(f"{camera_prefix(camera)}{p}: not found (expected a folder of frame images or a video file)")
    if p.suffix.lower() in IMAGE_SUFFIXES:
        raise FrameError(
            f"{camera_prefix(camera)}{p}: a single image (expected a folder of frame images or a video file)"
        )
    from vision.video import VideoFrames  # here: vision.video builds on this module

    return VideoFrames(p, camera=camera)
