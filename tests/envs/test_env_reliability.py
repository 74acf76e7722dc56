"""Reliability of the env: bad actions, copies, headless rendering, sensor-noise reporting."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym

SHORT = {"duration": 0.5, "settle_time": 0.1}


@pytest.fixture
def planar() -> gym.Env:
    env = gym.make("OrthoGym/PlanarCircle-v2", **SHORT)
    yield env
    env.close()


def test_a_nan_action_raises_naming_its_index(planar: gym.Env) -> None:
    planar.reset(seed=0)
    with pytest.raises(ValueError, match=r"NaN at index 1\b"):
        planar.unwrapped.step(np.array([0.0, np.nan]))
    with pytest.raises(ValueError, match=r"NaN at index 0, 1\b"):
        planar.unwrapped.step(np.array([np.nan, np.nan]))
    # infinities clip to the bounds: the same step as ±1
    _, reward_inf, *_ = planar.unwrapped.step(np.array([np.inf, -np.inf]))
    planar.reset(seed=0)
    _, reward_one, *_ = planar.unwrapped.step(np.array([1.0, -1.0]))
    assert reward_inf == reward_one


@pytest.mark.parametrize("how", ["deepcopy", "copy", "pickle"])
def test_copying_or_pickling_the_env_is_a_clear_type_error(planar: gym.Env, how: str) -> None:
    import copy
    import gc
    import pickle

    planar.reset(seed=0)
    copier = {"deepcopy": copy.deepcopy, "copy": copy.copy, "pickle": pickle.dumps}[how]
    # (a shallow copy of a wrapper shares the wrapped env, as every shallow copy does)
    targets = (planar.unwrapped, planar.unwrapped.world) if how == "copy" else (planar,)
    for target in (*targets, planar.unwrapped, planar.unwrapped.world):
        with pytest.raises(TypeError, match="PyBullet physics client"):
            copier(target)
    gc.collect()
    # the original still steps (before the fix, the collected copy disconnected its client)
    planar.step(np.zeros(2))


def _headless() -> dict[str, str]:
    import os

    return {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}


def test_headless_human_rendering_is_a_value_error_at_make_time() -> None:
    import subprocess
    import sys

    script = (
        "import gymnasium as gym, ortho_gym\n"
        "try:\n"
        "    gym.make('OrthoGym/PlanarCircle-v2', render_mode='human')\n"
        "except ValueError as err:\n"
        "    print('ValueError:', err)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], env=_headless(), capture_output=True, text=True, timeout=120
    )
    # before the fix: PyBullet printed "cannot connect to X server" and ended the process (1)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "ValueError: render_mode='human' needs a display" in done.stdout
    assert "rgb_array" in done.stdout


def test_headless_instances_do_not_offer_human_and_the_class_keeps_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from ortho_gym.envs.contact_env import ContactEnv

    monkeypatch.delenv("DISPLAY", raising=False)
    env = gym.make("OrthoGym/PlanarCircle-v2", **SHORT)
    try:
        assert env.unwrapped.metadata["render_modes"] == ["rgb_array"]
        assert ContactEnv.metadata["render_modes"] == ["rgb_array", "human"]
    finally:
        env.close()


def test_reset_after_close_reopens_the_world(planar: gym.Env) -> None:
    planar.reset(seed=3)
    first = planar.step(np.full(2, 0.2))[0]
    planar.close()
    planar.reset(seed=3)
    np.testing.assert_array_equal(planar.step(np.full(2, 0.2))[0], first)


@pytest.mark.parametrize("env_id", ortho_gym.ENV_IDS)
def test_full_gymnasium_and_sb3_checks_pass_headless(
    env_id: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    monkeypatch.delenv("DISPLAY", raising=False)
    env = gym.make(env_id, duration=0.5, settle_time=0.1)
    try:
        gym_check_env(env.unwrapped)  # with the render check: every listed mode is made
        sb3_check_env(env.unwrapped, warn=True, skip_render_check=False)  # resets after close
    finally:
        env.close()


def test_under_sensor_noise_info_reports_the_measured_and_the_true_force() -> None:
    env = gym.make("OrthoGym/PlanarCircle-v2", force_noise_std=2.0, force_bias=0.5, **SHORT)
    try:
        env.reset(seed=0)
        gaps, done = [], False
        while not done:
            _, _, terminated, truncated, info = env.step(np.zeros(2))
            done = terminated or truncated
            assert info["force_N"] == info["force_measured_N"]
            desired = info["force_desired_N"]
            assert info["force_error_true_N"] == pytest.approx(info["force_true_N"] - desired)
            assert info["force_error_measured_N"] == pytest.approx(
                info["force_measured_N"] - desired
            )
            gaps.append(info["force_measured_N"] - info["force_true_N"])
        # the gap is the sensor's bias plus its noise (σ = 2 N over 25 steps: mean within ±1.2)
        assert abs(np.mean(gaps) - 0.5) < 1.2 and 1.0 < np.std(gaps) < 3.0
        # the metrics use the true force: the largest true force, not a noisy reading
        assert info["metrics"]["max_force_N"] >= max(0.0, info["force_true_N"])
    finally:
        env.close()
