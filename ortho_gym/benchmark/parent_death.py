"""Worker processes that end with the process that started them.

A worker of the benchmark's pool calls :func:`end_with_parent` first: on Linux the kernel
sends it SIGTERM when its parent dies (``prctl(PR_SET_PDEATHSIG)``, whatever killed the
parent, ``kill -9`` included), and everywhere a daemon thread checks once a second that the
parent is still the one it started with and ends the process otherwise. Ctrl-C is ignored in
the worker: the driver handles it and stops the pool.

A minimal helper of the benchmark; it gives way to the package-wide one when that exists.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time

#: ``prctl`` option that asks for a signal when the parent dies (linux/prctl.h).
PR_SET_PDEATHSIG = 1
#: Seconds between two checks of the watchdog thread.
CHECK_INTERVAL_S = 1.0


def end_with_parent(parent_pid: int | None = None) -> None:
    """Make this process end when ``parent_pid`` (default: the current parent) dies."""
    parent = os.getppid() if parent_pid is None else parent_pid
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the request was made
        os._exit(1)
    thread = threading.Thread(target=_watch, args=(parent,), name="parent-watchdog", daemon=True)
    thread.start()


def _watch(parent: int) -> None:
    while True:
        time.sleep(CHECK_INTERVAL_S)
        if os.getppid() != parent:
            os._exit(1)
