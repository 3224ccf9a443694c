"""Compressed footage: the JPEG round trip of a frame and video files per camera.

* ``SynthSettings.jpeg_quality`` > 0: every finished 8-bit frame goes
  through :func:`jpeg_roundtrip` (OpenCV's encoder at that quality, then its
  decoder), so the PNG written holds exactly the JPEG's pixels: 8 x 8 block
  artefacts, ringing at edges, flattened texture.
* ``SynthSettings.codec``: the frames of each camera are written as one
  video file (:class:`VideoWriter`; grey, at the trial's frame rate) with one
  of :data:`VIDEO_CODECS` (OpenCV's FFmpeg writes these; H.264 is not
  available to it here). MJPG is JPEG per frame, FFV1 lossless, mp4v
  MPEG-4 part 2 with motion-compensated inter frames.
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

__all__ = ["VIDEO_CODECS", "VideoWriter", "jpeg_roundtrip"]

#: Video codecs (``SynthSettings.codec``) and the file suffix each is written with.
VIDEO_CODECS = {"MJPG": ".avi", "FFV1": ".avi", "mp4v": ".mp4"}


def _check_frame(image) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 2 or img.dtype != np.uint8:
        raise ValueError(f"image: expected a 2-D uint8 grey image, got shape {img.shape} of {img.dtype}")
    return img


def jpeg_roundtrip(image, quality: int) -> np.ndarray:
    """``image`` encoded to JPEG at ``quality`` and decoded again (``quality`` 0: ``image`` itself).

    Parameters
    ----------
    image : (H, W) uint8
    quality : int
        0 (no compression) or 1 to 100 (OpenCV's ``IMWRITE_JPEG_QUALITY``).

    Returns
    -------
    (H, W) uint8

    Examples
    --------
    >>> img = np.tile(np.arange(64, dtype=np.uint8) * 4, (48, 1))
    >>> out = jpeg_roundtrip(img, 30)
    >>> out.shape, out.dtype.name, bool(np.any(out != img)), int(np.abs(out.astype(int) - img).max()) < 20
    ((48, 64), 'uint8', True, True)
    """
    if isinstance(quality, bool) or not isinstance(quality, (int, np.integer)) or not 0 <= quality <= 100:
        raise ValueError(f"quality: expected 0 or a JPEG quality in [1, 100], got {quality!r}")
    if quality == 0:
        return image
    img = _check_frame(image)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - OpenCV failure
        raise RuntimeError("cv2.imencode failed to encode a JPEG")
    return cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE)


class VideoWriter:
    """The frames of one camera as a video file, written atomically.

    Frames go to a hidden partial file beside ``path`` (same suffix, so the
    container is the same); :meth:`close` fsyncs it and renames it over
    ``path``; :meth:`abort` (or leaving a ``with`` block by an exception)
    removes it.

    Parameters
    ----------
    path : str or os.PathLike
        The video file; its suffix must be the codec's (:data:`VIDEO_CODECS`).
    codec : str
        A key of :data:`VIDEO_CODECS`.
    fps : float, Hz
    image_size : (int, int), px
        ``(width, height)`` of every frame.

    Examples
    --------
    >>> import tempfile
    >>> path = Path(tempfile.mkdtemp()) / "A.avi"
    >>> with VideoWriter(path, "FFV1", 25.0, (32, 16)) as video:
    ...     for v in (10, 20):
    ...         video.write(np.full((16, 32), v, dtype=np.uint8))
    >>> cap = cv2.VideoCapture(str(path)); frames = [cap.read() for _ in range(3)]; cap.release()
    >>> [f[0] for f in frames], int(frames[1][1][..., 0].mean())
    ([True, True, False], 20)
    """

    def __init__(self, path, codec: str, fps: float, image_size):
        if codec not in VIDEO_CODECS:
            raise ValueError(f"codec: expected one of {', '.join(VIDEO_CODECS)}, got {codec!r}")
        self.path = Path(path)
        if self.path.suffix != VIDEO_CODECS[codec]:
            raise ValueError(f"path: a {codec} video is a {VIDEO_CODECS[codec]} file, got {self.path.name!r}")
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self._partial = self.path.with_name(f".{self.path.stem}.partial{self.path.suffix}")
        self._video = cv2.VideoWriter(str(self._partial), cv2.VideoWriter_fourcc(*codec), float(fps),
                                      self.image_size, isColor=False)
        if not self._video.isOpened():
            raise OSError(f"{self.path}: OpenCV cannot write a {codec} video here")

    def write(self, image) -> None:
        """Append one frame ((H, W) uint8)."""
        img = _check_frame(image)
        if img.shape != (self.image_size[1], self.image_size[0]):
            raise ValueError(f"image: expected shape {(self.image_size[1], self.image_size[0])}, got {img.shape}")
        self._video.write(img)

    def close(self) -> None:
        """Finish the file and move it into place."""
        self._video.release()
        with open(self._partial, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(self._partial, self.path)
        fd = os.open(self.path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)

    def abort(self) -> None:
        """Drop the partial file."""
        self._video.release()
        self._partial.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
