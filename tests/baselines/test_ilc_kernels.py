"""The ILC's compiled tick (baselines/ilc_kernels.py): its fast paths equal the generic ones.

The goldens pin the default path (a sphere, RobotModel's x and J_x) to the numpy code it
replaced; these tests pin the other paths to it bit for bit: ∇φ asked of the surface, x and
J_x from ``tip_kinematics``, the direct dgelsd call against numba's ``np.linalg.lstsq``, the
errors, and the diagnostics formed on demand.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the environments)
from ortho_gym.baselines import ControlState
from ortho_gym.baselines.ilc import LearningController
from ortho_gym.baselines.ilc_kernels import (
    IMPULSE,
    LAST_TICK,
    lstsq_workspace,
    tip_tangent_error,
)
from ortho_gym.kernels import oblique_tangent_error

SPHERE = "OrthoGym/PolishSphere-v2"


@pytest.mark.parametrize("n", [2, 3, 6, 7])
def test_direct_dgelsd_equals_numbas_lstsq_bit_for_bit(n: int) -> None:
    rng = np.random.default_rng(n)
    floats, ints = lstsq_workspace(3, n)
    for trial in range(300):
        jacobian = rng.normal(size=(3, n)) * rng.uniform(1e-3, 2.0)
        if trial % 10 == 0 and n >= 3:
            jacobian[2] = 0.5 * jacobian[0]  # rank deficient
        tip_normal = rng.normal(size=3)
        tip_normal /= np.linalg.norm(tip_normal)
        a = jacobian.T @ rng.normal(size=3)
        normal = a / np.linalg.norm(a)
        delta = 1e-3 * rng.normal(size=n)
        expected = oblique_tangent_error(jacobian, tip_normal, normal, delta)
        got = tip_tangent_error(jacobian, tip_normal, normal, delta, floats, ints)
        np.testing.assert_array_equal(got, expected)


def test_direct_dgelsd_rejects_a_non_finite_jacobian() -> None:
    floats, ints = lstsq_workspace(3, 7)
    jacobian = np.ones((3, 7))
    jacobian[1, 2] = np.nan
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        tip_tangent_error(jacobian, np.ones(3), np.ones(7), np.ones(7), floats, ints)


def _episode(ticks: int = 300) -> tuple[gym.Env, LearningController, list, list]:
    """An env whose ILC ran one trial (so its memories are non-zero), and the states and
    reference points of the first ``ticks`` of the next one."""
    env = gym.make(SPHERE, controller="ilc", duration=1.0, policy_rate=1000.0)
    controller = env.unwrapped.controller  # type: ignore[attr-defined]
    inner = env.unwrapped  # type: ignore[attr-defined]
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    states, points = [], []
    for trial in range(2):
        env.reset(seed=0)
        for _ in range(ticks):
            if trial == 1:
                q, dq = inner.world.joint_state()
                states.append(
                    ControlState(inner._tick, inner._tick * inner._dt, q, dq, inner._force, 0.0)
                )
                points.append(inner.reference.point(inner._tick))
            *_, terminated, truncated, _ = env.step(zero)
            if terminated or truncated:
                break
    assert controller.trial >= 1 and np.abs(controller.force_memory).max() > 0.0
    return env, controller, states, points


def _replay(controller: LearningController, states: list, points: list) -> tuple:
    controller.reset()
    torques, diagnostics = [], []
    for state, point in zip(states, points, strict=True):
        torques.append(controller.compute(state, point))
        diagnostics.append(controller.diagnostics())
    records = (controller._rec_e.copy(), controller._rec_normal.copy(), controller._rec_f.copy())
    return np.array(torques), diagnostics, records


def test_the_fast_paths_equal_the_generic_ones_bit_for_bit() -> None:
    env, controller, states, points = _episode()
    try:
        fast = _replay(controller, states, points)
        controller._sphere = None  # ∇φ asked of the surface (grad_hess) every tick
        surface = _replay(controller, states, points)
        controller._kinematics = None  # x, J_x from tip_kinematics
        generic = _replay(controller, states, points)
        controller._desired_postures[:] = np.nan  # J_φ(q_d) computed again at every tick
        uncached = _replay(controller, states, points)
        for other in (surface, generic, uncached):
            np.testing.assert_array_equal(other[0], fast[0])
            assert other[1] == fast[1]
            for got, expected in zip(other[2], fast[2], strict=True):
                np.testing.assert_array_equal(got, expected)
    finally:
        env.close()


def test_diagnostics_are_those_of_the_last_tick() -> None:
    env, controller, states, points = _episode(50)
    try:
        controller.reset()
        assert controller.diagnostics() == {}
        for state, point in zip(states, points, strict=True):
            controller.compute(state, point)
        k = states[-1].tick
        expected = {
            "learned_force_Nm": float(controller.force_memory[k]),
            "learned_torque_norm_Nm": float(np.linalg.norm(controller.torque_memory[k])),
            "tangent_error_rad": float(np.linalg.norm(controller._rec_e[k])),
            "force_learning_signal_Nm": float(controller._rec_f[k]),
        }
        assert controller.diagnostics() == expected
        assert all(isinstance(value, float) for value in expected.values())
        controller.reset()
        assert controller.diagnostics() == {}
    finally:
        env.close()


def test_an_undefined_normal_raises_after_advancing_the_impulse_and_records_nothing() -> None:
    env, controller, states, points = _episode(20)
    try:
        controller.reset()
        for state, point in zip(states[:10], points[:10], strict=True):
            controller.compute(state, point)
        before = controller.diagnostics()
        position, jacobian = controller._model.tip_position_jacobian(states[10].q)
        controller._kinematics = lambda q: (position, np.zeros_like(jacobian))  # J_xᵀ∇φ = 0
        with pytest.raises(ValueError, match="joint-space normal undefined"):
            controller.compute(states[10], points[10])
        assert controller._state[LAST_TICK] == states[10].tick  # as OrthogonalTerms did
        assert controller._state[IMPULSE] > 0.0
        assert not controller._seen[states[10].tick]
        assert controller.diagnostics() == before
    finally:
        env.close()


def test_a_point_the_surface_has_no_normal_at_is_the_surfaces_error() -> None:
    env, controller, states, points = _episode(5)
    try:
        controller.reset()
        _, jacobian = controller._model.tip_position_jacobian(states[0].q)
        centre = controller._sphere[1].copy()
        for point, message in ((centre, "sphere's centre"), (np.full(3, np.nan), "finite")):
            controller._kinematics = lambda q, point=point: (point, jacobian)
            with pytest.raises(ValueError, match=message):
                controller.compute(states[0], points[0])
            assert not controller._seen.any()
    finally:
        env.close()


def test_every_tick_returns_a_fresh_torque() -> None:
    env, controller, states, points = _episode(5)
    try:
        controller.reset()
        first = controller.compute(states[0], points[0])
        kept = first.copy()
        second = controller.compute(states[1], points[1])
        assert second is not first and not np.shares_memory(first, second)
        np.testing.assert_array_equal(first, kept)
        assert first.dtype == np.float64 and first.shape == (controller.torque_memory.shape[1],)
    finally:
        env.close()
