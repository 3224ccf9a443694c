"""Decode each frame once: a frame source backed by a raw 16-bit cache file.

Tracking runs over a camera's frames several times (forward and backward
passes, re-tracking after a correction or a re-acquisition). Decoding a PNG
or a video frame costs more than the tracking itself, so
:class:`CachedFrames` decodes each frame on first use and keeps it, as
16-bit grey, in a flat binary file: frame ``i`` at byte offset
``i * W * H * 2``. Later reads are plain file reads (``os.pread``, no memory
map), so the process's memory does not grow with the number of frames;
the operating system's page cache keeps recently read frames fast.

16 bits hold 8-bit frames exactly (``v / 255 == (257 v) / 65535``) and
16-bit frames exactly; the cache is lossless for every frame source of this
project. A frame that cannot be read (a missing file in a numbered
sequence, a size change) raises the source's :class:`~vision.FrameError` on
every access; nothing is cached for it.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

from calib import atomic_write_text

from .frames import FrameSource

__all__ = ["CachedFrames"]

_SCALE = np.float32(65535.0)


class CachedFrames(FrameSource):
    """A frame source that decodes each frame of ``source`` once.

    Parameters
    ----------
    source : FrameSource
        The frames to cache (an image folder or a video).
    cache_path : str or os.PathLike, optional
        The cache file. Default: an anonymous temporary file, deleted when
        the source is closed or garbage-collected. A given path is kept,
        with a record ``<cache_path>.json`` of which frames it holds and of
        the source it holds them for (path, frame count, image size, and
        each source file's size and modification time), written on
        :meth:`close`; a later ``CachedFrames`` of the same, unchanged
        source reuses those frames (a process tracking one camera can hand
        its decoded frames to the next).

    Examples
    --------
    >>> from vision import ArrayFrames
    >>> src = ArrayFrames(np.linspace(0, 1, 2 * 3 * 4, dtype=np.float32).reshape(2, 3, 4))
    >>> cached = CachedFrames(src)
    >>> [i for i, _ in cached.iter_frames(step=-1)], cached.decoded
    ([1, 0], 2)
    >>> bool(np.abs(cached[1] - src[1]).max() < 1e-4), cached.decoded  # read back, not decoded again
    (True, 2)
    >>> cached.close()
    """

    def __init__(self, source: FrameSource, *, cache_path=None):
        if not isinstance(source, FrameSource):
            raise TypeError(f"source: expected a FrameSource, got {type(source).__name__}")
        self.source = source
        self.camera = getattr(source, "camera", None)
        self.path = getattr(source, "path", None)
        self.image_size = tuple(source.image_size)
        w, h = self.image_size
        self._frame_bytes = w * h * 2
        self._have = np.zeros(len(source), dtype=bool)
        self.decoded = 0  # frames decoded so far (each at most once)
        self._record = None
        if cache_path is None:
            fd, name = tempfile.mkstemp(prefix="kinodigit-frames-", suffix=".raw")
            self._owned = Path(name)
        else:
            self._owned = None
            cache_path = Path(cache_path)
            cache_path.parent.mkdir(parents=True, exist_ok=True)
            self._record = cache_path.with_name(cache_path.name + ".json")
            have = self._load_record(cache_path)
            fd = os.open(os.fspath(cache_path), os.O_RDWR | os.O_CREAT, 0o644)
            if have is not None and os.fstat(fd).st_size == self._frame_bytes * len(source):
                self._have = have
            self._record.unlink(missing_ok=True)  # rewritten on close: a crash leaves no stale record
        self._fd = fd
        os.ftruncate(fd, self._frame_bytes * len(source))

    def _fingerprint(self) -> dict:
        files = getattr(self.source, "files", None) or ([self.path] if self.path is not None else [])
        stats = []
        for f in files:
            try:
                st = os.stat(f)
                stats.append([os.fspath(f), st.st_size, st.st_mtime_ns])
            except OSError:
                stats.append([os.fspath(f), -1, -1])
        return {"format_version": 1, "source": os.fspath(self.path) if self.path is not None else None,
                "n_frames": len(self.source), "image_size": list(self.image_size), "files": stats}

    def _load_record(self, cache_path: Path):
        try:
            rec = json.loads(self._record.read_text())
        except (OSError, ValueError):
            return None
        fp = self._fingerprint()
        if not fp["files"] or not cache_path.exists() or rec.get("fingerprint") != fp:
            return None  # only sources read from files are recognised again
        have = np.zeros(len(self.source), dtype=bool)
        have[[i for i in rec.get("frames", []) if 0 <= i < len(have)]] = True
        return have

    def __len__(self) -> int:
        return len(self.source)

    def _read(self, index: int) -> np.ndarray:
        w, h = self.image_size
        if self._fd is None:
            raise ValueError("CachedFrames: the cache is closed")
        if self._have[index]:
            data = os.pread(self._fd, self._frame_bytes, index * self._frame_bytes)
            return np.frombuffer(data, dtype=np.uint16).reshape(h, w).astype(np.float32) / _SCALE
        frame = self.source[index]
        raw = np.round(np.clip(frame, 0.0, 1.0) * _SCALE).astype(np.uint16)
        os.pwrite(self._fd, raw.tobytes(), index * self._frame_bytes)
        self._have[index] = True
        self.decoded += 1
        return raw.astype(np.float32) / _SCALE

    def close(self) -> None:
        """Close and (for an anonymous cache) delete the cache file."""
        if self._fd is not None:
            os.fsync(self._fd)
            os.close(self._fd)
            self._fd = None
            if self._owned is not None:
                self._owned.unlink(missing_ok=True)
            elif self._record is not None:
                record = {"fingerprint": self._fingerprint(), "frames": np.flatnonzero(self._have).tolist()}
                atomic_write_text(self._record, json.dumps(record) + "\n")
        self.source.close()

    def __del__(self):  # pragma: no cover - depends on garbage collection
        try:
            self.close()
        except (OSError, AttributeError):
            pass
