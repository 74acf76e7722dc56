"""Plug in your own controller: a joint PD law with gravity and force feed-forward.

A controller takes the measured :class:`~ortho_gym.baselines.ControlState` and the
:class:`~ortho_gym.reference.task.ReferencePoint` at every 1 kHz tick and returns joint torques
(N·m); it never touches PyBullet. Registered by name, it is used like the built-in ones::

    u = K_p (q_d − q) + K_d (q̇_d − q̇) + g(q) − J_xᵀ(q) n_d f_d

with K_p = k_p·diag H(q_home), K_d = k_d·diag H(q_home) (gains shaped by the inertia, so one
pair of numbers suits every arm) and n_d the surface normal at the desired point: the last term
presses the tip into the surface with the desired force f_d (N).

    python examples/own_controller.py [--duration SECONDS]
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

import ortho_gym  # noqa: F401  (registers the OrthoGym/ ids)
from ortho_gym.baselines import (
    ControllerBase,
    ControllerContext,
    ControllerEntry,
    ControlState,
    controller_names,
    register_controller,
)
from ortho_gym.reference.task import ReferencePoint


@dataclass(frozen=True)
class PressingPDConfig:
    """Gains of :class:`PressingPD`: stiffness k_p (1/s²) and damping k_d (1/s)."""

    k_p: float = 2500.0
    k_d: float = 100.0


class PressingPD(ControllerBase):
    """Joint PD tracking of q_d with gravity compensation and a force feed-forward."""

    name = "pressing_pd"

    def __init__(self, context: ControllerContext, config: PressingPDConfig) -> None:
        super().__init__()
        self._model = context.model
        inertia = np.diag(self._model.mass_matrix(self._model.home))
        self._kp = config.k_p * inertia
        self._kd = config.k_d * inertia

    def compute(self, state: ControlState, reference: ReferencePoint) -> np.ndarray:
        model = self._model
        press = model.tip_jacobian(state.q).T @ (reference.normal * reference.force)
        tau = (
            self._kp * (reference.q - state.q)
            + self._kd * (reference.dq - state.dq)
            + model.gravity(state.q)
            - press
        )
        self._diagnostics = {"tracking_error_rad": float(np.linalg.norm(reference.q - state.q))}
        return tau


def register() -> None:
    """Add ``pressing_pd`` to the registry (once per process)."""
    if "pressing_pd" not in controller_names():
        register_controller(
            ControllerEntry(
                name="pressing_pd",
                factory=PressingPD,
                config_type=PressingPDConfig,
                family="user",
                description="joint PD with gravity and force feed-forward (examples/)",
            )
        )


def main(duration: float = 4.0) -> dict[str, object]:
    """One episode of ``pressing_pd`` on PolishSphere; returns ``info["metrics"]``."""
    register()
    env = gym.make(
        "OrthoGym/PolishSphere-v2",
        controller="pressing_pd",
        controller_params={"k_p": 2500.0, "k_d": 100.0},
        duration=duration,
    )
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        done = terminated or truncated
    env.close()
    return info["metrics"]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=4.0)
    for key, value in main(parser.parse_args().duration).items():
        print(f"{key:>26}: {value}")
