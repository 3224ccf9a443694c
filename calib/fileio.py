"""Atomic file writes: a file on disk is either the old one or the whole new one."""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Iterable
from pathlib import Path

__all__ = ["atomic_write_text", "atomic_write_bytes", "atomic_write_lines"]


def _umask() -> int:
    """The process's umask, read without changing it (Linux ``/proc``; 0o022 where that is not available)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return 0o022


def _atomic_write(path, write) -> Path:
    """Call ``write(fh)`` on a temporary file beside ``path``, then fsync and rename it over ``path``."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        try:  # mkstemp makes the file private (0600): give it the old file's mode, or what open() would
            mode = stat.S_IMODE(os.stat(path).st_mode)
        except FileNotFoundError:
            mode = 0o666 & ~_umask()
        os.fchmod(fd, mode)
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:
        dir_fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return path
    try:
        os.fsync(dir_fd)
    except OSError:
        pass
    finally:
        os.close(dir_fd)
    return path


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically.

    The bytes go to a temporary file in the same folder, which is flushed,
    fsynced and renamed over ``path``; the folder is fsynced too, so that after
    a crash the file is either absent, the old version, or the complete new
    version, never a part. The file gets the mode of the file it replaces,
    or, for a new file, the mode ``open()`` would give it (``0o666`` less the
    umask).

    Parameters
    ----------
    path : str or os.PathLike
        Destination file. Its folder must exist.
    data : bytes
        The whole content.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"data: expected bytes, got {type(data).__name__}")
    return _atomic_write(path, lambda fh: fh.write(data))


def atomic_write_lines(path, lines: Iterable[str], *, encoding: str = "utf-8", chunk_lines: int = 4096) -> Path:
    """Write ``lines`` (each without its line end) to ``path`` atomically, as they come.

    Like :func:`atomic_write_text` with ``"\\n".join(lines) + "\\n"``, but
    the lines are written ``chunk_lines`` at a time, so a long file never
    has to be held in memory whole. If the iterable raises, the temporary
    file is removed and ``path`` is untouched.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = atomic_write_lines(d / "a.csv", (f"{i},{i * i}" for i in range(3)))
    >>> (d / "a.csv").read_text()
    '0,0\\n1,1\\n2,4\\n'
    """
    if isinstance(lines, (str, bytes)):
        raise TypeError(f"lines: expected an iterable of str lines, got {type(lines).__name__}")
    if isinstance(chunk_lines, bool) or not isinstance(chunk_lines, int) or chunk_lines < 1:
        raise ValueError(f"chunk_lines: expected a positive int, got {chunk_lines!r}")

    def write(fh):
        chunk: list[str] = []
        for line in lines:
            if not isinstance(line, str):
                raise TypeError(f"lines: expected str lines, got {type(line).__name__}")
            chunk.append(line)
            if len(chunk) >= chunk_lines:
                fh.write(("\n".join(chunk) + "\n").encode(encoding))
                chunk.clear()
        if chunk:
            fh.write(("\n".join(chunk) + "\n").encode(encoding))

    return _atomic_write(path, write)


def atomic_write_text(path, text: str, *, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`).

    Lines end in ``\\n`` whatever the platform.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = atomic_write_text(d / "a.txt", "hello\\n")
    >>> (d / "a.txt").read_text()
    'hello\\n'
    """
    if not isinstance(text, str):
        raise TypeError(f"text: expected str, got {type(text).__name__}")
    return atomic_write_bytes(path, text.encode(encoding))
