"""Suite files of the benchmark tests."""

from __future__ import annotations

from pathlib import Path

#: Two training seeds, 150 steps, two test episodes of 1 s on PlanarCircle-v2: the smallest
#: suite that runs every stage (about 20 s in one process on this machine).
TINY_SUITE = """\
name: tiny
envs: [OrthoGym/PlanarCircle-v2]
env_kwargs: {duration: 1.0}
families: [nominal]
base_controllers: [hybrid]
algorithms:
  - name: sac
    hyperparams:
      batch_size: 32
      buffer_size: 1000
      policy_kwargs: "dict(net_arch=[16, 16])"
    shaped_reward: {scale: 0.01, failure_penalty: 100}
    critic_warmup: 0
    eval_freq: 100
    eval_episodes: 1
    checkpoint_freq: 100
seeds: 2
timesteps: 150
test_episodes: 2
controllers: [hybrid, impedance]
model: final
"""


def write_suite(directory: Path, text: str = TINY_SUITE, name: str = "tiny.yml") -> Path:
    """Write ``text`` as a suite file in ``directory``."""
    path = directory / name
    path.write_text(text, encoding="utf-8")
    return path


#: The tiny suite on a randomized family with every kind of contender: analytic (hybrid),
#: learning (ilc: a memory learned on 2 training trials, evaluated frozen) and residual.
PROTOCOL_SUITE = (
    TINY_SUITE.replace("families: [nominal]", "families: [friction_random]")
    .replace("seeds: 2\n", "seeds: 1\n")
    .replace("controllers: [hybrid, impedance]", "controllers: [hybrid, ilc]\nlearning_trials: 2")
)
