"""Import pybullet without its build-time banner.

pybullet prints ``pybullet build time: …`` through C's stdio when it is first imported, so
the line shows up in every program. This module imports it with file descriptors 1 and 2
pointed at ``/dev/null`` and C's buffers flushed before the descriptors are restored.
:mod:`ortho_gym.sim` imports this module first; everything else then finds pybullet in
``sys.modules``.
"""

from __future__ import annotations

import ctypes
import os
import sys


def _flush_c_stdio() -> None:
    """``fflush(NULL)``: write out every C stdio buffer (no-op where libc is not found)."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def import_pybullet_quietly() -> None:
    """Import pybullet once with its C-level standard output and error sent to ``/dev/null``."""
    if "pybullet" in sys.modules:
        return
    try:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        saved = (os.dup(1), os.dup(2))
    except (OSError, ValueError, AttributeError):  # no descriptors 1, 2 (an embedded host)
        import pybullet

        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            os.dup2(devnull.fileno(), 2)
            import pybullet  # noqa: F401

            _flush_c_stdio()
    finally:
        for descriptor, copy in zip((1, 2), saved, strict=True):
            os.dup2(copy, descriptor)
            os.close(copy)


import_pybullet_quietly()
