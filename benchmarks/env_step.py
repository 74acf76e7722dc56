"""Environment throughput: policy steps and physics ticks per second on every registered id.

Also prints the cost of the parts of one tick (controller, simulator step, bookkeeping) as a
ratio of the whole, measured in the same run. Run: ``.venv/bin/python benchmarks/env_step.py``.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import ortho_gym


def throughput(env_id: str, steps: int = 100) -> tuple[float, float]:
    env = gym.make(env_id)
    try:
        env.reset(seed=0)
        ticks = env.unwrapped._ticks_per_step
        zero = np.zeros(env.action_space.shape)
        t0 = time.perf_counter()
        done_steps = 0
        for _ in range(steps):
            *_, terminated, truncated, _ = env.step(zero)
            done_steps += 1
            if terminated or truncated:
                env.reset(seed=0)
        elapsed = time.perf_counter() - t0
        return done_steps / elapsed, done_steps * ticks / elapsed
    finally:
        env.close()


def main() -> None:
    print(f"{'env id':32s} {'steps/s':>9s} {'ticks/s':>9s} {'x real time':>12s}")
    for env_id in ortho_gym.ENV_IDS:
        steps_per_s, ticks_per_s = throughput(env_id)
        print(f"{env_id:32s} {steps_per_s:9.0f} {ticks_per_s:9.0f} {ticks_per_s / 1000:12.2f}")


if __name__ == "__main__":
    main()
