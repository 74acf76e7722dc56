"""The refutable checks fail for a deliberately wrong controller or a wrong balance.

A hybrid variant with the sign of γΔF flipped (``u = … − J_φᵀ(f_d + γΔF)``) and eq. (16)
with α ≈ 0 are registered for the test; a converging law in the place of eq. (31) and the
energy balance without B₀ are passed to the checks directly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ortho_gym import validation_checks as checks
from ortho_gym.baselines import registry
from ortho_gym.baselines.base import ControlState
from ortho_gym.baselines.hybrid_paper import HybridPaperController
from ortho_gym.reference.task import ReferencePoint


class FlippedForceController(HybridPaperController):
    """Eq. (16) with the sign of the γΔF term flipped: the impulse error is fed back positively."""

    name = "hybrid_flipped"

    def compute(self, state: ControlState, reference: ReferencePoint) -> np.ndarray:
        u = super().compute(state, reference)
        dec, _ = self._terms.evaluate(state, reference)
        return u - 2.0 * self.config.gamma * dec.delta_impulse * dec.normal


@pytest.fixture
def flipped(monkeypatch: pytest.MonkeyPatch) -> checks.Law:
    entry = registry.ControllerEntry(
        "hybrid_flipped",
        FlippedForceController,  # type: ignore[arg-type]
        "ortho_gym.baselines.hybrid_paper:HybridPaperConfig",
        "test",
        "eq. (16) with +γΔF in the force term (wrong on purpose)",
    )
    monkeypatch.setitem(registry._REGISTRY, entry.name, entry)
    return checks.Law("flipped γΔF", "hybrid_flipped")


def test_flipped_force_feedback_fails_eq26(tmp_path: Path, flipped: checks.Law) -> None:
    # The prediction uses +γ as the paper's law; the flipped loop's Δf does not follow it.
    (claim,) = checks.check_eq26(tmp_path, True, laws=(checks.PAPER, flipped))
    assert claim.paper_holds is True
    assert claim.holds is False, claim.measured


def test_flipped_force_feedback_fails_beta_zero(tmp_path: Path, flipped: checks.Law) -> None:
    (claim,) = checks.check_beta_zero(tmp_path, True, laws=(checks.PAPER, flipped))
    assert claim.holds is False, claim.measured


def test_alpha_near_zero_fails_joint_space(tmp_path: Path) -> None:
    wrong = checks.Law("α ≈ 0", "hybrid", {"alpha": 1e-6}, alpha=1e-6, damping=20.0)
    (claim,) = checks.check_joint_space(tmp_path, True, laws=(checks.PAPER, wrong))
    assert claim.paper_holds is True
    assert claim.holds is False, claim.measured


def test_a_converging_law_in_place_of_eq31_fails(tmp_path: Path) -> None:
    claim = checks.check_conventional(tmp_path, True, conventional=checks.EXTENDED)[0]
    assert claim.holds is False, claim.measured


def test_balance_without_damping_fails(tmp_path: Path) -> None:
    (right,) = checks.check_passivity(tmp_path, True)
    (wrong,) = checks.check_passivity(tmp_path, True, count_damping=False)
    assert right.holds and right.paper_holds
    assert wrong.holds is False and wrong.paper_holds is False
