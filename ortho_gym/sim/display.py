"""Whether a display is available for PyBullet's GUI (``render_mode="human"``).

On Linux, PyBullet's GUI needs an X server: without one, ``pybullet.connect(pybullet.GUI)``
prints "cannot connect to X server" and *ends the process* (exit status 1), and hangs with
some libraries loaded. So the display is probed before connecting: ``$DISPLAY`` must be set
and Xlib's ``XOpenDisplay`` must open it. Other platforms (macOS, Windows) have their own
window systems and are assumed to have a display.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
import sys

#: Render modes that work without a display.
HEADLESS_RENDER_MODES: tuple[str, ...] = ("rgb_array",)
#: Render modes with a display.
ALL_RENDER_MODES: tuple[str, ...] = ("rgb_array", "human")


@functools.lru_cache(maxsize=8)
def _x_display_opens(name: str) -> bool:
    library = ctypes.util.find_library("X11")
    if library is None:
        return False  # no Xlib: PyBullet's GUI cannot open a window either
    try:
        xlib = ctypes.CDLL(library)
    except OSError:
        return False
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = xlib.XOpenDisplay(name.encode())
    if not handle:
        return False
    xlib.XCloseDisplay(handle)
    return True


def display_available() -> bool:
    """Whether PyBullet's GUI can open a window in this process (see the module docstring)."""
    if not sys.platform.startswith(("linux", "freebsd")):
        return True
    name = os.environ.get("DISPLAY", "")
    return bool(name) and _x_display_opens(name)


def available_render_modes() -> list[str]:
    """``["rgb_array", "human"]`` with a display, ``["rgb_array"]`` without."""
    return list(ALL_RENDER_MODES if display_available() else HEADLESS_RENDER_MODES)


def require_display(render_mode: str | None) -> None:
    """``ValueError`` for ``render_mode="human"`` when no display is available."""
    if render_mode == "human" and not display_available():
        shown = os.environ.get("DISPLAY")
        why = "$DISPLAY is not set" if not shown else f"the X display {shown!r} cannot be opened"
        raise ValueError(
            f"render_mode='human' needs a display for PyBullet's GUI, and none is available "
            f"({why}); use render_mode='rgb_array', which renders headless, or None"
        )
