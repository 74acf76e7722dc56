"""The env's reward: minus the capped per-tick cost of tracking and force errors.

Per physics tick, with e_t the tangential error (m) and Δf the force error (N),

    c_t = w_t (e_t / 1 mm)²,   c_f = w_f (Δf / 1 N)²,

and the pair is scaled down together so that c_t + c_f ≤ c_max (the cap). Per policy step the
cost is the mean of the capped terms over its ticks plus the action cost w_a ‖a‖²/n; the
reward is minus that. An episode that terminates on a failure pays c_max for every policy step
it did not run, so failing early never pays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .tick_account import add_step_cost_tick


@dataclass(frozen=True)
class RewardConfig:
    """Weights (w_t, w_f, w_a) of the cost terms and the cap c_max of the tracking terms."""

    tangential: float = 1.0
    force: float = 1.0
    action: float = 0.01
    cost_cap: float = 10.0

    def __post_init__(self) -> None:
        for name in ("tangential", "force", "action"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(
                    "reward_weights must be three finite weights ≥ 0 (tangential, force, "
                    f"action), got {self.weights!r}"
                )
        if not (math.isfinite(self.cost_cap) and self.cost_cap > 0):
            raise ValueError(f"cost_cap must be > 0, got {self.cost_cap!r}")

    @property
    def weights(self) -> tuple[float, float, float]:
        """(w_t, w_f, w_a)."""
        return (self.tangential, self.force, self.action)

    def action_cost(self, action: np.ndarray) -> float:
        """w_a ‖a‖² / n."""
        return self.action * float(action @ action) / action.shape[0]

    def failure_cost(self, steps_left: int) -> float:
        """What an episode ended by a failure pays for its ``steps_left`` unrun policy steps."""
        return self.cost_cap * steps_left


class StepCost:
    """The capped tracking cost of one policy step, accumulated tick by tick.

    The two sums live in ``sums`` (tangential, force), which the env's compiled tick
    bookkeeping (:func:`~ortho_gym.envs.tick_account.account_tick`) updates in place with
    the weights of :attr:`kernel_weights`.
    """

    def __init__(self, config: RewardConfig) -> None:
        self._config = config
        self.sums = np.zeros(2)
        self.kernel_weights = np.array([config.tangential, config.force, config.cost_cap, 2.0])

    def reset(self) -> None:
        """Start a new policy step (zero sums)."""
        self.sums[:] = 0.0

    def add_tick(self, tangential: float, force_error: float) -> None:
        """Add one tick's capped (c_t, c_f) for errors e_t (m) and Δf (N)."""
        w = self.kernel_weights
        add_step_cost_tick(self.sums, tangential, force_error, w[0], w[1], w[2], w[3])

    def terms(self, ticks: int, action_cost: float) -> tuple[float, float, float]:
        """(cost_tangential, cost_force, cost_action) of the step: tick means, action cost."""
        ticks = max(ticks, 1)
        return (float(self.sums[0]) / ticks, float(self.sums[1]) / ticks, action_cost)
