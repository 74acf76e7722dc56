"""The contact wrench in info and the observation, and the sensor model through the env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401
from ortho_gym.evaluation import contact_env

ENV = "OrthoGym/PolishSphere-v2"


def _points_wrench(env: gym.Env) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(force, moment, friction, normal force) from PyBullet's contact points, independently."""
    world = contact_env(env).world
    points = world._client.getContactPoints(world._robot, world._contact_body, world._tool, -1)
    centre = np.array(world._client.getLinkState(world._robot, world._tool)[4])
    force, moment, friction, normal = np.zeros(3), np.zeros(3), np.zeros(3), 0.0
    for p in points:
        lateral = p[10] * np.array(p[11]) + p[12] * np.array(p[13])
        f = p[9] * np.array(p[7]) + lateral
        force += f
        moment += np.cross(np.array(p[5]) - centre, f)
        friction += lateral
        normal += p[9]
    return force, moment, friction, normal


def test_the_wrench_is_what_pybullet_reports_with_friction_tangential() -> None:
    env = gym.make(ENV, scenario="coulomb_friction", duration=1.5)
    try:
        env.reset(seed=0)
        checked = 0
        for _ in range(60):
            _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            force, moment, friction, normal = _points_wrench(env)
            np.testing.assert_array_equal(info["wrench"][:3], force)  # the same arithmetic
            np.testing.assert_array_equal(info["wrench"][3:], moment)
            np.testing.assert_array_equal(info["friction_force_N"], friction)
            if normal > 1.0:
                unit = (force - friction) / np.linalg.norm(force - friction)
                assert abs(friction @ unit) < 1e-9 * max(1.0, np.linalg.norm(friction))
                assert np.linalg.norm(force - friction) == pytest.approx(info["force_true_N"])
                checked += 1
            if terminated or truncated:
                break
        assert checked > 30
    finally:
        env.close()


def test_the_wrench_can_be_observed() -> None:
    plain = gym.make(ENV, duration=0.5)
    env = gym.make(ENV, duration=0.5, observe_wrench=True)
    try:
        assert env.observation_space.shape[0] == plain.observation_space.shape[0] + 6
        obs, _ = env.reset(seed=0)
        for _ in range(10):
            obs, _, _, _, info = env.step(np.zeros(env.action_space.shape))
        scale = np.array([10, 10, 10, 1, 1, 1])
        np.testing.assert_allclose(obs[-6:], info["wrench"] / scale, rtol=1e-6, atol=1e-7)
        assert env.observation_space.contains(obs)
    finally:
        env.close()
        plain.close()


def test_a_delayed_sensor_reads_the_true_force_k_ticks_late() -> None:
    env = gym.make(ENV, duration=0.5, sensor_delay=4, policy_rate=1000.0)
    try:
        env.reset(seed=0)
        true, measured = [], []
        for _ in range(200):
            _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
            true.append(info["force_true_N"])
            measured.append(info["force_measured_N"])
        assert measured[4:] == true[:-4]
    finally:
        env.close()


def test_a_filtered_sensor_smooths_the_noise_and_the_metrics_keep_the_true_force() -> None:
    kwargs = {"duration": 1.0, "force_noise_std": 0.5, "policy_rate": 1000.0}
    raw = gym.make(ENV, **kwargs)
    filtered = gym.make(ENV, sensor_cutoff=20.0, **kwargs)
    try:
        spreads = []
        for env in (raw, filtered):
            env.reset(seed=0)
            errors = []
            for _ in range(800):
                _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
                errors.append(info["force_measured_N"] - info["force_true_N"])
            spreads.append(np.std(errors[300:]))
            assert info["force_true_N"] == pytest.approx(10.0, abs=0.5)
        # a first-order filter at 20 Hz passes ~ (π·20·Δt)^½ ≈ 0.25 of white noise's spread
        assert spreads[1] < 0.4 * spreads[0]
    finally:
        raw.close()
        filtered.close()


def test_bad_sensor_arguments_fail_at_make_time() -> None:
    with pytest.raises(ValueError, match="sensor_delay"):
        gym.make(ENV, sensor_delay=-1)
    with pytest.raises(TypeError, match="sensor_cutoff"):
        gym.make(ENV, sensor_cutoff="20")
    with pytest.raises(TypeError, match="observe_wrench"):
        gym.make(ENV, observe_wrench="yes")


def _chain_by_definition(
    inputs: np.ndarray, cutoff: float, rate: float, delay: int, dt: float
) -> np.ndarray:
    """The sensor chain of :mod:`ortho_gym.sim.sensor` at the tick rate, from its definitions:
    y_k = y_{k−1} + a (x_k − y_{k−1}) with a = 1 − exp(−2π f_c Δt) (y_0 = x_0); held every
    1/(rate·Δt) ticks; out_k = held_{k−delay} (zeros before)."""
    gain = 1.0 - np.exp(-2.0 * np.pi * cutoff * dt)
    hold = round(1.0 / (rate * dt))
    filtered, held = inputs.copy(), inputs.copy()
    for k in range(1, len(inputs)):
        filtered[k] = filtered[k - 1] + gain * (inputs[k] - filtered[k - 1])
        held[k] = filtered[k] if k % hold == 0 else held[k - 1]
    out = np.zeros_like(inputs)
    out[delay:] = held[: len(inputs) - delay]
    return out


def test_the_observed_wrench_passes_the_sensor_chain_at_the_tick_rate() -> None:
    """Filter, sampling and delay act per physics tick on the observed wrench (the chain built
    with the policy step instead, 20 ticks, acted 20× too slow and passed every other test:
    issue 30's second survivor). Policy at 50 Hz, so a step is 20 ticks."""
    cutoff, rate, delay = 30.0, 250.0, 7
    env = gym.make(
        ENV, duration=0.5, observe_wrench=True, sensor_cutoff=cutoff, sensor_rate=rate,
        sensor_delay=delay,
    )  # fmt: skip
    try:
        world = contact_env(env).world
        seen: dict[int, np.ndarray] = {}
        read = world.contact_wrench

        def spy():  # type: ignore[no-untyped-def]
            wrench = read()
            seen.setdefault(world.ticks, wrench.as_array())
            return wrench

        world.contact_wrench = spy  # the tick's wrench, once per tick (cached in the tick)
        obs, _ = env.reset(seed=0)
        observed = {0: obs[-6:]}
        for _ in range(12):
            obs, _, _, _, _ = env.step(np.zeros(env.action_space.shape))
            observed[world.ticks] = obs[-6:]
        assert sorted(seen) == list(range(world.ticks + 1))
        inputs = np.array([seen[k] for k in sorted(seen)])
        assert np.ptp(inputs[:, 2]) > 5.0  # the force rises: the chain has something to shape
        expected = _chain_by_definition(inputs, cutoff, rate, delay, 1e-3)
        scale = np.array([10, 10, 10, 1, 1, 1])
        for tick, value in observed.items():
            np.testing.assert_allclose(value, expected[tick] / scale, rtol=1e-5, atol=1e-6)
    finally:
        env.close()
