"""The compiled per-tick bookkeeping: its arithmetic, the order of the failure checks, and the
episode figures it accumulates against a recomputation from the tick log."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401
from ortho_gym.envs.metrics import EpisodeAccumulator
from ortho_gym.envs.reward import RewardConfig, StepCost
from ortho_gym.envs.termination import VELOCITY_LIMIT, FailureCheck, TerminationLimits
from ortho_gym.envs.tick_account import FAILURES, account_tick, add_step_cost_tick


def limits(n: int = 3) -> TerminationLimits:
    return TerminationLimits.resolve(
        max_force=50.0,
        contact_loss_time=0.003,
        max_tracking_error=0.02,
        peak_force=10.0,
        time_step=1e-3,
        lower=-np.ones(n),
        upper=np.ones(n),
    )


def test_the_cost_square_is_pythons_x_squared_to_the_last_bit() -> None:
    rng = np.random.default_rng(1)
    values = [v for v in (rng.standard_normal(20000) * 1e-3).tolist() if v**2 != v * v]
    assert values  # values where x ** 2 and x * x round differently exist
    for v in values[:50]:
        cost = np.zeros(2)
        add_step_cost_tick(cost, v * 1e-3, v, 1.0, 1.0, 1e300, 2.0)
        assert cost[0] == (v * 1e-3 * 1e3) ** 2
        assert cost[1] == v**2


def test_the_step_cost_is_capped_per_tick() -> None:
    config = RewardConfig()
    step = StepCost(config)
    step.add_tick(1.0, 1e3)  # far above the cap: c_t + c_f scaled down to the cap
    total = step.sums.sum()
    assert total == pytest.approx(config.cost_cap, rel=1e-12)
    step.reset()
    step.add_tick(1e-4, 0.01)  # 0.1 mm, 0.01 N: below the cap, unscaled
    assert step.sums[0] == pytest.approx(config.tangential * 0.1**2, rel=1e-12)
    assert step.sums[1] == pytest.approx(config.force * 0.01**2, rel=1e-12)


@pytest.mark.parametrize(
    ("q", "dq", "force", "tangential", "expected"),
    [
        (np.array([2.0, 0.0, 0.0]), np.full(3, VELOCITY_LIMIT), 60.0, 1.0, "force_limit"),
        (np.array([0.0, -1.5, 0.0]), np.full(3, VELOCITY_LIMIT), 10.0, 1.0, "joint_limit"),
        (np.zeros(3), np.array([0.0, 0.0, -VELOCITY_LIMIT]), 10.0, 1.0, "velocity_limit"),
        (np.zeros(3), np.zeros(3), 10.0, 0.03, "tracking_lost"),
        (np.zeros(3), np.zeros(3), 10.0, 0.01, None),
    ],
)
def test_the_failure_checks_run_in_their_documented_order(
    q: np.ndarray, dq: np.ndarray, force: float, tangential: float, expected: str | None
) -> None:
    check = FailureCheck(limits())
    assert check.after_tick(q, dq, force, tangential, True, 10.0) == expected


def test_contact_loss_counts_ticks_while_the_force_is_wanted_and_resets_on_contact() -> None:
    check = FailureCheck(limits())  # 3 ticks allowed without contact
    still = np.zeros(3)
    assert [check.after_tick(still, still, 0.0, 0.0, False, 10.0) for _ in range(3)] == [None] * 3
    assert check.after_tick(still, still, 0.0, 0.0, True, 10.0) is None  # contact: count reset
    results = [check.after_tick(still, still, 0.0, 0.0, False, 10.0) for _ in range(4)]
    assert results == [None, None, None, "contact_lost"]
    check.reset()
    # f_d below CONTACT_WANTED_FRACTION of its peak: lost contact does not count
    assert all(check.after_tick(still, still, 0.0, 0.0, False, 1.0) is None for _ in range(10))


def test_the_fused_tick_equals_its_three_parts() -> None:
    rng = np.random.default_rng(0)
    fused_acc, parts_acc = EpisodeAccumulator(5, 1e-3), EpisodeAccumulator(5, 1e-3)
    config = RewardConfig()
    fused_cost, parts_cost = StepCost(config), StepCost(config)
    fused_check, parts_check = FailureCheck(limits()), FailureCheck(limits())
    for _ in range(40):
        tip, desired = rng.normal(0, 0.01, 3), rng.normal(0, 0.01, 3)
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        q, dq = rng.uniform(-0.9, 0.9, 3), rng.normal(size=3)
        force, force_d = float(rng.uniform(0, 20)), float(rng.uniform(0, 12))
        contact, torque_sq = bool(rng.integers(2)), float(rng.uniform(0, 100))
        code, tangential, offset = account_tick(
            tip, desired, normal, force_d, force, contact, torque_sq, q, dq, fused_acc.sums, 5,
            fused_cost.sums, fused_cost.kernel_weights, fused_check.state,
            fused_check.kernel_limits, fused_check.lower, fused_check.upper,
        )  # fmt: skip
        e = tip - desired
        assert offset == pytest.approx(float(e @ normal), abs=1e-15)
        assert tangential == pytest.approx(float(np.linalg.norm(e - (e @ normal) * normal)))
        parts_acc.add_tick(tangential, offset, force, force - force_d, contact, torque_sq)
        parts_cost.add_tick(tangential, force - force_d)
        expected = parts_check.after_tick(q, dq, force, tangential, contact, force_d)
        assert FAILURES[code] == expected
    np.testing.assert_array_equal(fused_acc.sums, parts_acc.sums)
    np.testing.assert_array_equal(fused_cost.sums, parts_cost.sums)
    assert fused_acc.metrics(None) == parts_acc.metrics(None)


def test_the_episode_metrics_equal_a_recomputation_from_the_tick_log() -> None:
    env = gym.make("OrthoGym/PolishSphere-v2", controller="hybrid", duration=0.6)
    inner = env.unwrapped
    inner.record_ticks(True)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    done, info = False, {}
    while not done:
        _, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    log = inner.take_tick_log()
    env.close()
    settle = inner.setup.settle_ticks
    settled = slice(settle, None)
    tangential = log["tangential_error_mm"][settled]
    force_error = (log["force_true_N"] - log["force_desired_N"])[settled]
    torque = log["torque"][settled]
    metrics = info["metrics"]
    assert metrics["rms_tangential_error_mm"] == pytest.approx(
        math.sqrt(np.mean(tangential**2)), rel=1e-12
    )
    assert metrics["max_tangential_error_mm"] == pytest.approx(tangential.max(), rel=1e-12)
    assert metrics["rms_normal_offset_mm"] == pytest.approx(
        math.sqrt(np.mean(log["normal_offset_mm"][settled] ** 2)), rel=1e-12
    )
    assert metrics["rms_force_error_N"] == pytest.approx(
        math.sqrt(np.mean(force_error**2)), rel=1e-12
    )
    assert metrics["max_abs_force_error_N"] == pytest.approx(np.abs(force_error).max(), rel=1e-12)
    assert metrics["max_force_N"] == pytest.approx(log["force_true_N"].max(), rel=1e-12)
    assert metrics["contact_ratio"] == pytest.approx(log["in_contact"][settled].mean(), rel=1e-12)
    assert metrics["control_effort"] == pytest.approx(
        math.sqrt(np.mean(np.sum(torque**2, axis=1))), rel=1e-12
    )
    assert metrics["duration_s"] == pytest.approx(len(log["time"]) * 1e-3, rel=1e-12)
