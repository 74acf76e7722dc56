"""Test-suite settings: deterministic property-based tests (same examples on every run)."""

from __future__ import annotations

from hypothesis import settings

settings.register_profile("ortho_gym", derandomize=True, deadline=None, print_blob=True)
settings.load_profile("ortho_gym")
