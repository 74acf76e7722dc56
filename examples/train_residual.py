"""Train a residual policy on top of the hybrid controller with stable-baselines3, from Python.

The env's action *is* the residual torque (scaled per joint to [−1, 1]) added to the base
controller's at every tick, so any SB3 algorithm trains on it as it is; the zero action is the
analytic controller. Here SAC under an unknown payload, then the learned residual against the
zero residual on one held-out episode. For the full pipeline (the residual's anchor, critic
warm-up, validation, checkpoints, resume) use ``ortho-gym train`` or
:func:`ortho_gym.rl.train.train`; see docs/residual_rl.md.

    python examples/train_residual.py [--timesteps N] [--duration SECONDS]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
from stable_baselines3 import SAC

import ortho_gym  # noqa: F401  (registers the OrthoGym/ ids)

ENV_ID = "OrthoGym/PolishSphere-v2"


def episode_cost(env: gym.Env, policy: SAC | None, seed: int) -> float:
    """Σ −reward over one episode: the learned residual (``policy``) or the zero residual."""
    obs, _ = env.reset(seed=seed)
    cost, done = 0.0, False
    while not done:
        if policy is None:
            action = np.zeros(env.action_space.shape, dtype=np.float32)
        else:
            action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(action)
        cost -= float(reward)
        done = terminated or truncated
    return cost


def main(timesteps: int = 20_000, duration: float = 2.0) -> dict[str, float]:
    """Train SAC for ``timesteps`` env steps; the held-out episode's cost with and without it."""
    kwargs = {"controller": "hybrid", "scenario": "payload", "duration": duration}
    env = gym.make(ENV_ID, **kwargs)
    model = SAC(
        "MlpPolicy",
        env,
        learning_starts=min(1000, timesteps // 2),
        policy_kwargs={"net_arch": [64, 64]},
        seed=0,
        verbose=0,
    )
    model.learn(total_timesteps=timesteps)
    env.close()
    test = gym.make(ENV_ID, **kwargs)
    try:
        return {
            "zero_residual_cost": episode_cost(test, None, seed=10_000),
            "learned_residual_cost": episode_cost(test, model, seed=10_000),
        }
    finally:
        test.close()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=20_000)
    parser.add_argument("--duration", type=float, default=2.0)
    args = parser.parse_args()
    for key, value in main(args.timesteps, args.duration).items():
        print(f"{key:>22}: {value:.2f}")
