"""Pin numpy's and OpenBLAS's CPU kernels, so that results agree to the last bit across machines.

numpy (SIMD dispatch: its AVX-512 loops round transcendentals and reductions differently from
its AVX2 ones) and OpenBLAS (one kernel set per CPU family: the order of a dot product's sums
differs) pick their kernels from the CPU at load time. One ulp of a reference or a torque
grows through the contact solver to ~1e-9 of a trajectory within 0.4 s, so the golden values
(``tests/golden``) hold only on machines that run the same kernels: recorded on an AVX-512
Intel machine they failed on an AVX2 AMD one (torque 1.4e-8 off at the first tick). The test
suite therefore runs every x86-64 machine with AVX2 and FMA on one kernel set, the one an
AVX2 machine picks by itself: OpenBLAS's Haswell kernels, numpy without its X86_V4 (AVX-512)
loops. This must happen before numpy is first imported (the root ``conftest.py`` does it, and
``record_golden.py``); spawned workers inherit the environment. Elsewhere (``make demo``,
benchmarks, training) nothing is pinned: each machine runs its fastest kernels.

The test session's references are cached apart from the user's (``ORTHO_GYM_CACHE``), since a
reference computed with other kernels differs in the last bits.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

PINS: dict[str, str] = {
    "OPENBLAS_CORETYPE": "Haswell",
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
}


def _cpu_flags() -> set[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def can_pin() -> bool:
    """Whether this machine runs the pinned kernels (x86-64 Linux with AVX2 and FMA)."""
    return platform.machine() in ("x86_64", "AMD64") and {"avx2", "fma"} <= _cpu_flags()


def pin() -> None:
    """Set the pins (keeping a value the user set) before numpy loads; a no-op elsewhere."""
    if not can_pin():
        return
    if "numpy" in sys.modules and not pinned():
        raise RuntimeError(
            "numpy was imported before tests/cpu_kernels.pin(): its kernels are not pinned"
        )
    for name, value in PINS.items():
        os.environ.setdefault(name, value)
    os.environ.setdefault(
        "ORTHO_GYM_CACHE", str(Path.home() / ".cache" / "ortho_gym" / "references-tests")
    )


def pinned() -> bool:
    """Whether this process runs the pinned kernels."""
    return all(os.environ.get(name) == value for name, value in PINS.items())
