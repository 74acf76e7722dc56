"""Results equal the golden values recorded before the refactors of this round.

The values in ``data/`` come from ``record_golden.py`` run on the code before the layout
refactor (issue: one episode runner). Episode metrics must be equal; the per-tick trajectories
(q, q̇, torque, force) must agree to 1e-9 relative plus 1e-12 absolute (the force is exactly
zero out of contact). Never loosen these tolerances: fix the code, or re-record on an
intended change and say so in the commit and the env's version history.
"""

from __future__ import annotations

import json
from pathlib import Path

import cpu_kernels
import golden_runs as g
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

RTOL = 1e-9
ATOL = 1e-12


def test_the_cpu_kernels_are_pinned_as_when_the_values_were_recorded() -> None:
    # without the pins an AVX-512 machine runs other numpy/OpenBLAS kernels (cpu_kernels.py)
    if not cpu_kernels.can_pin():
        pytest.skip("not an x86-64 machine with AVX2 and FMA: the golden values may differ")
    assert cpu_kernels.pinned()
    import numpy._core._multiarray_umath as umath

    assert not umath.__cpu_features__.get("X86_V4", False)  # its AVX-512 loops are off


def test_evaluate_rows_equal_the_golden_values(tmp_path: Path) -> None:
    golden = json.loads(g.EVALUATE_FILE.read_text())
    now = g.evaluate_rows(tmp_path / "evaluate")
    assert len(golden) == 2 * len(g.EVALUATE_ENVS) * len(g.CONTROLLERS)
    assert g.differing(golden, now) == []


def test_compare_rows_with_a_fixed_nonzero_residual_equal_the_golden_values(
    tmp_path: Path,
) -> None:
    golden = json.loads(g.COMPARE_FILE.read_text())
    now = g.compare_rows(tmp_path / "compare", tmp_path)
    residual = [r for r in golden.values() if r["controller"] == "hybrid+residual"]
    base = [r for r in golden.values() if r["controller"] == "hybrid"]
    assert len(residual) == len(base) == 2
    # the residual acts: its rows are not its base's
    pairs = zip(residual, base, strict=True)
    assert all(r["episode_cost"] > 2 * b["episode_cost"] for r, b in pairs)
    assert g.differing(golden, now) == []


@pytest.mark.parametrize(
    ("env_id", "controller", "duration"),
    [(e, c, d) for e, cs, d in g.TRAJECTORY_RUNS for c in cs],
)
def test_trajectory_equals_the_golden_one(env_id: str, controller: str, duration: float) -> None:
    golden = np.load(g.TRAJECTORY_FILE)
    now = g.trajectory(env_id, controller, duration, trials=2 if controller == "ilc" else 1)
    for field, values in now.items():
        expected = golden[g.trajectory_key(env_id, controller, field)]
        assert values.shape == expected.shape, field
        np.testing.assert_allclose(values, expected, rtol=RTOL, atol=ATOL, err_msg=field)
