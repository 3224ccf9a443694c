"""Worker processes that end with the process that started them.

A ``kinodigit run`` killed with SIGKILL cannot tell its workers to stop, and
a worker of :class:`concurrent.futures.ProcessPoolExecutor` waiting on its
task queue would wait forever (it holds its own copy of the queue's pipe, so
it never sees end-of-file). :func:`process_pool` starts each worker with an
initializer that ties it to its parent: on Linux the parent-death signal
(``prctl(PR_SET_PDEATHSIG, SIGKILL)``), and everywhere a watchdog thread that
ends the worker (``os._exit``) within ``poll_s`` of the parent's pid
changing (the worker is re-parented when its parent dies).
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import ctypes.util
import os
import signal
import threading
import time

__all__ = ["process_pool"]

#: Linux's ``PR_SET_PDEATHSIG`` (``<linux/prctl.h>``).
_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int, poll_s: float) -> None:
    """Worker initializer: end this process when ``parent_pid`` is no longer its parent."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the watchdog below does it
        pass
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="kinodigit-parent-watch", daemon=True).start()


def process_pool(max_workers: int, *, poll_s: float = 0.5) -> concurrent.futures.ProcessPoolExecutor:
    """A :class:`~concurrent.futures.ProcessPoolExecutor` whose workers exit when this process dies.

    Parameters
    ----------
    max_workers : int
        Worker processes, >= 1.
    poll_s : float, s
        How often each worker's watchdog checks its parent.

    Examples
    --------
    >>> with process_pool(1) as pool:
    ...     pool.submit(abs, -3).result()
    3
    """
    if isinstance(max_workers, bool) or not isinstance(max_workers, int) or max_workers < 1:
        raise ValueError(f"max_workers: expected an integer >= 1, got {max_workers!r}")
    if not (isinstance(poll_s, (int, float)) and poll_s > 0):
        raise ValueError(f"poll_s: expected a positive number of seconds, got {poll_s!r}")
    return concurrent.futures.ProcessPoolExecutor(max_workers=max_workers, initializer=_die_with_parent,
                                                  initargs=(os.getpid(), float(poll_s)))
