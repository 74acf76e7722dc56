"""Every registered id with its defaults: the hybrid controller at zero action keeps contact."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym
from ortho_gym.envs.registration import ENV_VERSION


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
    metrics = _episode_metrics("OrthoGym/PolishSphere-v2")
    assert metrics["rms_tangential_error_mm"] <= 0.08  # measured 0.0268 mm (seed 0)
    assert metrics["rms_force_error_N"] <= 0.0035  # measured 0.00113 N


@pytest.mark.parametrize("env_id", ortho_gym.ENV_IDS)
@pytest.mark.parametrize("version", range(ENV_VERSION))
def test_the_earlier_versions_are_refused_naming_the_current(env_id: str, version: int) -> None:
    """Every bump moves every id at once; gymnasium refuses an earlier one naming the new id."""
    assert env_id.endswith(f"-v{ENV_VERSION}")
    old = env_id.removesuffix(f"-v{ENV_VERSION}") + f"-v{version}"
    with pytest.raises(gym.error.DeprecatedEnv, match=f"{env_id}"):
        gym.make(old)
