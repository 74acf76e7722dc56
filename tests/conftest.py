"""Test-suite settings: pinned CPU kernels (see ``cpu_kernels.py``), deterministic
property-based tests (same examples on every run)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import cpu_kernels  # before anything imports numpy

cpu_kernels.pin()

from hypothesis import settings  # noqa: E402

settings.register_profile("ortho_gym", derandomize=True, deadline=None, print_blob=True)
settings.load_profile("ortho_gym")
