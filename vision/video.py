"""Frames of a video file, decoded with OpenCV (FFmpeg).

:class:`VideoFrames` is the video :class:`vision.frames.FrameSource`
(:func:`vision.frames.open_frames` returns one for a video file): frames are
2-D grey ``float32`` arrays in [0, 1] (8-bit video / 255, colour converted
to grey).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from .frames import FrameError, FrameSource, camera_prefix, to_grey_float32

__all__ = ["VideoFrames"]

logger = logging.getLogger(__name__)

# A forward jump of at most this many frames is decoded through (grab)
# instead of seeking: a seek restarts decoding at a key frame anyway.
_VIDEO_GRAB_AHEAD = 16
# Memory budget for the decoded frames buffered by a backward pass.
_VIDEO_BLOCK_BYTES = 128 * 2**20


class VideoFrames(FrameSource):
    """Frames of a video file, decoded with ``cv2.VideoCapture`` (FFmpeg).

    Opening decodes the whole file once (``grab`` only, no colour
    conversion) to count the frames and record each frame's time stamp;
    ``CAP_PROP_FRAME_COUNT`` is a container estimate and is only compared
    (a mismatch is logged).

    Cost of access:

    * sequential reads (``source[i]`` then ``source[i + 1]``, or
      :meth:`iter_frames` with ``step=1``) decode each frame once;
    * a short jump ahead (up to 16 frames) decodes through the frames
      between;
    * any other jump seeks with ``CAP_PROP_POS_FRAMES`` (FFmpeg restarts at
      the previous key frame and decodes forward, so the cost is up to one
      key-frame interval). The landed frame's time stamp is checked against
      the one recorded when the file was opened; if it differs (inexact
      seeking, e.g. some variable-frame-rate files) the source stops
      seeking and from then on decodes through to jumps ahead and reopens
      the file and decodes from frame 0 for jumps back, which is exact but
      costs ``O(i)``;
    * :meth:`iter_frames` with a negative step decodes blocks of frames
      forwards (one seek per block, blocks sized to about 128 MB of decoded
      frames) and yields each block in reverse: each frame is decoded once.

    Parameters
    ----------
    path : str or os.PathLike
        The video file.
    camera : str, optional
        Camera name quoted in error messages.

    Raises
    ------
    FrameError
        If the file is missing, cannot be opened or its first frame cannot
        be decoded.
    """

    def __init__(self, path, *, camera: str | None = None):
        self.camera = camera
        self.path = Path(os.fspath(path))
        self._where = f"{camera_prefix(camera)}{self.path}"
        if not self.path.is_file():
            raise FrameError(f"{self._where}: video file not found")
        cap = self._open()
        try:
            ok, img = cap.read()
            if not ok or img is None:
                raise FrameError(f"{self._where}: cannot decode the first frame (expected a readable video)")
            first = to_grey_float32(img, name=f"{self._where} (frame 0)")
            self.image_size = (int(first.shape[1]), int(first.shape[0]))
            self._frame_bytes = int(img.nbytes)
            stamps = [cap.get(cv2.CAP_PROP_POS_MSEC)]
            while cap.grab():
                stamps.append(cap.get(cv2.CAP_PROP_POS_MSEC))
            declared = cap.get(cv2.CAP_PROP_FRAME_COUNT)
        finally:
            cap.release()
        self._stamps_ms = np.asarray(stamps, dtype=float)
        if declared > 0 and int(round(declared)) != len(stamps):
            logger.warning("%s: container declares %d frames, %d decoded; using %d",
                           self._where, int(round(declared)), len(stamps), len(stamps))
        # Seeks can only be verified with distinct, increasing time stamps.
        self._seek_ok = bool(np.all(np.diff(self._stamps_ms) > 0))
        self._cap: cv2.VideoCapture | None = None
        self._next = 0  # index of the frame the open capture decodes next

    def _open(self) -> cv2.VideoCapture:
        cap = cv2.VideoCapture(str(self.path))
        if not cap.isOpened():
            cap.release()
            raise FrameError(f"{self._where}: cannot open video (expected a video file FFmpeg can decode)")
        return cap

    def __len__(self) -> int:
        return int(self._stamps_ms.size)

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
        self._cap = None
        self._next = 0

    def _fail(self, index: int):
        return FrameError(f"{self._where}: frame {index}: cannot decode (the file may be truncated or corrupt)")

    def _position(self, index: int) -> np.ndarray | None:
        """Make the capture's next frame ``index``; return frame ``index`` if a seek decoded it."""
        if self._cap is not None and self._next <= index <= self._next + _VIDEO_GRAB_AHEAD:
            return None
        if self._cap is None:
            self._cap, self._next = self._open(), 0
            if index <= _VIDEO_GRAB_AHEAD:
                return None
        if self._seek_ok:
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, index)
            ok, img = self._cap.read()
            if ok and img is not None and abs(self._cap.get(cv2.CAP_PROP_POS_MSEC) - self._stamps_ms[index]) < 1e-3:
                self._next = index + 1
                return img
            logger.info("%s: seeking to frame %d is inexact; decoding from the start for every jump back",
                        self._where, index)
            self._seek_ok = False  # the capture's position is now unknown: reopen
        elif index >= self._next:
            return None  # without seeking, a jump ahead decodes through
        self.close()
        self._cap, self._next = self._open(), 0
        return None

    def _read_raw(self, index: int) -> np.ndarray:
        img = self._position(index)
        if img is not None:
            return img
        while self._next < index:
            if not self._cap.grab():
                raise self._fail(self._next)
            self._next += 1
        ok, img = self._cap.read()
        if not ok or img is None:
            raise self._fail(index)
        self._next = index + 1
        return img

    def _convert(self, img: np.ndarray, index: int) -> np.ndarray:
        frame = to_grey_float32(img, name=f"{self._where} (frame {index})")
        self._check_size(frame, index, str(self.path))
        return frame

    def _read(self, index: int) -> np.ndarray:
        return self._convert(self._read_raw(index), index)

    def iter_frames(self, start: int | None = None, stop: int | None = None, step: int = 1
                    ) -> Iterator[tuple[int, np.ndarray]]:
        indices = self._range(start, stop, step)
        if step > 0:
            for i in indices:
                yield i, self._read(i)
            return
        block = int(np.clip(_VIDEO_BLOCK_BYTES // max(self._frame_bytes, 1), 1, 256))
        wanted = list(indices)  # descending
        for b in range(0, len(wanted), block):
            chunk = wanted[b : b + block]
            raws = {i: self._read_raw(i) for i in reversed(chunk)}  # decoded forwards
            for i in chunk:
                yield i, self._convert(raws.pop(i), i)
