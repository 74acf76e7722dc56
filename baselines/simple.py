"""Two reference controllers without feedback of their own.

* ``none``: zero torque — with the environment's residual action this is raw torque control.
* ``feedforward``: the conventional computed-torque law of eq. (31), evaluated along the
  reference, with the force feedforward that keeps the tip pressed::

      u = H(q_d) q̈_d + {B₀ + C(q_d, q̇_d)} q̇_d + g(q_d) − J_φᵀ(q_d) f_φ,d

  with f_φ,d = ν(q_d) f_d the joint-space force (so the tip presses with f_d).

  The paper shows it does not make the tracking error converge from Δq(0) ≠ 0 or Δq̇(0) ≠ 0,
  which is what eq. (32) and the orthogonalization fix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ortho_gym.constraint import normal_row
from ortho_gym.reference.task import ReferencePoint
from ortho_gym.type_aliases import JointVector

from .base import ControllerBase, ControllerContext, ControlState


@dataclass(frozen=True)
class NoConfig:
    """This controller has no parameters."""


class ZeroController(ControllerBase):
    """u = 0 (raw torque control through the residual action)."""

    name = "none"
    zero_torque = True

    def __init__(self, context: ControllerContext, config: NoConfig | None = None) -> None:
        super().__init__()
        self._n = int(context.model.n)

    def compute(self, state: ControlState, reference: ReferencePoint) -> JointVector:
        return np.zeros(self._n)


class FeedforwardController(ControllerBase):
    """Eq. (31): computed torque along the reference, no feedback (with force feedforward)."""

    name = "feedforward"

    def __init__(self, context: ControllerContext, config: NoConfig | None = None) -> None:
        super().__init__()
        self._model = context.model
        self._tip_surface = context.tip_surface

    def compute(self, state: ControlState, reference: ReferencePoint) -> JointVector:
        model = self._model
        q_d, dq_d = reference.q, reference.dq
        dyn = model.dynamics(q_d, dq_d)
        jac = model.tip_jacobian(q_d)
        normal, _ = normal_row(self._tip_surface.grad(reference.position), jac)
        return (
            dyn.mass_matrix @ reference.ddq
            + dyn.coriolis_matrix @ dq_d
            + model.damping * dq_d
            + dyn.gravity
            - normal * reference.joint_force
        )
