"""Every registered id with its defaults: the hybrid controller at zero action keeps contact."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym


def _episode_metrics(env_id: str, **kwargs: object) -> dict:
    env = gym.make(env_id, **kwargs)
    try:
        env.reset(seed=0)
        done = False
        info: dict = {}
        while not done:
            *_, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            done = terminated or truncated
        return info["metrics"]
    finally:
        env.close()


@pytest.mark.parametrize("env_id", ortho_gym.ENV_IDS)
def test_hybrid_keeps_contact_on_every_id(env_id: str) -> None:
    metrics = _episode_metrics(env_id)
    assert metrics["failure"] is None
    assert metrics["contact_ratio"] >= 0.99
    assert metrics["duration_s"] == pytest.approx(gym.spec(env_id).kwargs.get("duration", 8.0))


def test_polish_sphere_accuracy() -> None:
    metrics = _episode_metrics("OrthoGym/PolishSphere-v1")
    assert metrics["rms_tangential_error_mm"] <= 0.08  # measured 0.0268 mm (seed 0)
    assert metrics["rms_force_error_N"] <= 0.0035  # measured 0.00113 N


@pytest.mark.parametrize("env_id", ortho_gym.ENV_IDS)
def test_the_v0_ids_are_refused_naming_v1(env_id: str) -> None:
    """v1 bumped every id at once; gymnasium refuses the old -v0 and names the new id."""
    assert env_id.endswith("-v1")
    old = env_id.removesuffix("-v1") + "-v0"
    with pytest.raises(gym.error.DeprecatedEnv, match=f"{env_id}"):
        gym.make(old)
