"""Worker processes that end when their parent does, however the parent ends.

A worker pool whose parent is killed (``kill -9``, or ``SIGTERM`` from ``timeout`` or a batch
scheduler, which runs no Python clean-up) leaves its workers orphaned: they hold their memory
and CPU until killed by hand. :func:`end_with_parent`, called first thing in a worker,
prevents that in two independent ways:

* on Linux, ``prctl(PR_SET_PDEATHSIG, signal)`` (through ``ctypes``): the kernel sends the
  worker ``signal`` the moment the thread that created it ends;
* everywhere, a daemon thread that polls every ``poll_interval`` seconds whether the parent
  is gone — the worker was re-parented (``os.getppid()`` changed), or, for a
  ``multiprocessing`` worker, its parent's sentinel closed — and then sends the worker
  ``signal`` itself (for platforms without ``prctl``, and for parents that are not the
  creating thread).

The signal is ``SIGTERM`` by default, whose default action ends the process.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import multiprocessing
import os
import signal
import sys
import threading
import time

#: ``PR_SET_PDEATHSIG`` of ``<linux/prctl.h>``.
PR_SET_PDEATHSIG = 1
#: Seconds between two checks of the fallback thread.
POLL_INTERVAL = 0.5


def set_parent_death_signal(signal_number: int = signal.SIGTERM) -> bool:
    """Ask the Linux kernel to send ``signal_number`` when the parent ends; False elsewhere."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        result = libc.prctl(PR_SET_PDEATHSIG, int(signal_number), 0, 0, 0)
    except (OSError, AttributeError):
        return False
    return result == 0


def _parent_gone(original_ppid: int) -> bool:
    if os.getppid() != original_ppid:
        return True  # re-parented: the parent ended
    parent = multiprocessing.parent_process()
    return parent is not None and not parent.is_alive()


def _watch(original_ppid: int, signal_number: int, poll_interval: float) -> None:
    while not _parent_gone(original_ppid):
        time.sleep(poll_interval)
    with contextlib.suppress(OSError):
        os.kill(os.getpid(), signal_number)


def end_with_parent(
    signal_number: int = signal.SIGTERM,
    poll_interval: float = POLL_INTERVAL,
    use_prctl: bool = True,
) -> None:
    """Make this process receive ``signal_number`` when its parent ends (module docstring).

    Call it first thing in a worker process. ``use_prctl=False`` relies on the polling
    thread alone (used by the tests; the thread always runs).
    """
    if not (isinstance(poll_interval, int | float) and poll_interval > 0):
        raise ValueError(f"poll_interval must be a number of seconds > 0, got {poll_interval!r}")
    original_ppid = os.getppid()
    if use_prctl:
        set_parent_death_signal(signal_number)
    if _parent_gone(original_ppid) or original_ppid == 1:
        # the parent ended before the death signal was armed (or we are already an orphan)
        os.kill(os.getpid(), signal_number)
    threading.Thread(
        target=_watch,
        args=(original_ppid, signal_number, poll_interval),
        name="end-with-parent",
        daemon=True,
    ).start()
