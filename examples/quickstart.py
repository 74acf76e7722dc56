"""Run the hybrid controller on PolishSphere for one episode and print its figures.

python examples/quickstart.py [--duration SECONDS]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import ortho_gym  # noqa: F401  (registers the OrthoGym/ ids)


def main(duration: float = 8.0) -> dict[str, object]:
    """One episode of ``hybrid`` with the zero residual: ``info["metrics"]`` and the return."""
    env = gym.make("OrthoGym/PolishSphere-v2", controller="hybrid", duration=duration)
    obs, info = env.reset(seed=0)
    episode_return, done = 0.0, False
    while not done:  # the zero action is exactly the analytic controller
        action = np.zeros(env.action_space.shape, dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        episode_return += float(reward)
        done = terminated or truncated
    env.close()
    assert env.observation_space.contains(obs)
    return {**info["metrics"], "return": episode_return}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=8.0)
    for key, value in main(parser.parse_args().duration).items():
        print(f"{key:>26}: {value}")
