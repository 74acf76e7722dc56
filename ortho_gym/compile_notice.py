"""One line on standard error when the kernels are about to be compiled (first run only).

The tick's kernels are numba functions cached on disk (``cache=True``): the first env of a
fresh install compiles them, which takes one to three minutes on a 2-core machine and would
otherwise pass in silence. :mod:`ortho_gym.surfaces.linked`, the first of them to compile (its
C callbacks, when it is imported), calls :func:`announce_first_compile` with its own file:
when no cache index of that file exists (next to it in ``__pycache__``, or under
``NUMBA_CACHE_DIR``) it says so, once per process.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import TextIO

#: What the line says.
MESSAGE = (
    "ortho-gym: compiling the simulation kernels for this machine (first run only: about 1-3 "
    "minutes; later runs load them from the disk cache in seconds)"
)

_announced = False


def kernel_cache_is_cold(module_file: str | os.PathLike[str]) -> bool:
    """True when no numba cache index (``<stem>.*.nbi``) of ``module_file`` exists yet."""
    source = Path(module_file)
    pattern = f"{source.stem}.*.nbi"
    places = [source.parent / "__pycache__"]
    user_dir = os.environ.get("NUMBA_CACHE_DIR")
    if user_dir:
        places.append(Path(user_dir))
    for place in places:
        if place.is_dir() and next(place.rglob(pattern), None) is not None:
            return False
    return True


def announce_first_compile(
    module_file: str | os.PathLike[str], stream: TextIO | None = None
) -> bool:
    """Print :data:`MESSAGE` once per process if ``module_file``'s kernels are not cached.

    Returns whether it printed.
    """
    global _announced
    if _announced or not kernel_cache_is_cold(module_file):
        return False
    _announced = True
    print(MESSAGE, file=stream or sys.stderr, flush=True)
    return True
