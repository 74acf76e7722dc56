"""Residual reinforcement learning on top of the analytic controllers.

``ortho-gym train`` (:mod:`ortho_gym.rl.train`) trains a stable-baselines3 policy whose action
is the env's residual torque; ``ortho-gym compare`` (:mod:`ortho_gym.rl.compare`) runs it
against the analytic baselines on held-out seeds. Needs the ``rl`` extra
(stable-baselines3, torch, tensorboard, PyYAML); importing this package does not import them.
"""

from __future__ import annotations

from .envs import TEST_SEED_START, TRAIN_SEED_LIMIT, VALIDATION_SEED_START
from .residual import RESIDUAL_SUFFIX, residual_name

__all__ = [
    "RESIDUAL_SUFFIX",
    "TEST_SEED_START",
    "TRAIN_SEED_LIMIT",
    "VALIDATION_SEED_START",
    "residual_name",
]
