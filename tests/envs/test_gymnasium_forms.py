"""The Gymnasium ways to reach the envs work in a fresh interpreter."""

from __future__ import annotations

import subprocess
import sys

FRESH = """
import gymnasium as gym
import numpy as np
env = gym.make("ortho_gym:OrthoGym/PlanarCircle-v2", duration=0.3)  # imports ortho_gym first
obs, info = env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
assert np.isfinite(reward) and obs.shape == env.observation_space.shape
env.close()
print("ok")
"""

REGISTER = """
import gymnasium as gym
import ortho_gym
gym.register_envs(ortho_gym)  # the form linters accept for an import kept for its side effect
assert set(ortho_gym.ENV_IDS) <= set(gym.registry)
print("ok")
"""


def run(code: str) -> str:
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout.strip().splitlines()[-1]


def test_the_module_prefix_form_imports_the_package_in_a_fresh_interpreter() -> None:
    assert run(FRESH) == "ok"


def test_register_envs_with_the_package() -> None:
    assert run(REGISTER) == "ok"


def test_render_fps_is_the_policy_rate_of_the_instance() -> None:
    import gymnasium as gym

    import ortho_gym  # noqa: F401

    for rate in (50.0, 100.0):
        env = gym.make("OrthoGym/PlanarCircle-v2", policy_rate=rate, duration=0.3)
        try:
            assert env.unwrapped.metadata["render_fps"] == rate
        finally:
            env.close()
    from ortho_gym.envs.contact_env import ContactEnv

    assert ContactEnv.metadata["render_fps"] == 50  # the default rate; never changed per instance
