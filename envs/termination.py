"""When an episode ends early: the failure checks run after every physics tick.

In order: a force above ``max_force`` (``"force_limit"``), a joint outside its limits
(``"joint_limit"``), a joint at :data:`VELOCITY_LIMIT` (``"velocity_limit"``: 99 % of the
simulator's velocity clamp, where the joint is no longer simulated faithfully), a tangential
error above ``max_tracking_error`` (``"tracking_lost"``), and
contact lost for longer than ``contact_loss_time`` while the desired force is at least
:data:`CONTACT_WANTED_FRACTION` of its peak (``"contact_lost"``). A non-finite torque or state
(``"unstable"``) is caught by the tick loop itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ortho_gym.sim.stability import MAX_JOINT_VELOCITY
from ortho_gym.type_aliases import JointVector

from .tick_account import FAILURES, failure_after_tick

#: Joint speed (rad/s) that ends the episode (``"velocity_limit"``): 99% of the simulator's
#: clamp, where the joint is no longer simulated faithfully.
VELOCITY_LIMIT = 0.99 * MAX_JOINT_VELOCITY

#: Contact loss counts towards termination only while f_d is at least this fraction of its
#: peak: not while the force is still rising from zero at the start, when the tip is barely
#: pressed and may lift off for a few ticks while the initial error converges.
CONTACT_WANTED_FRACTION = 0.2


@dataclass(frozen=True)
class TerminationLimits:
    """The limits of one env, resolved: N, ticks, N, m, rad."""

    max_force: float
    contact_loss_ticks: int
    contact_wanted: float
    max_tracking_error: float
    lower: JointVector
    upper: JointVector

    @classmethod
    def resolve(
        cls,
        max_force: float | None,
        contact_loss_time: float,
        max_tracking_error: float,
        peak_force: float,
        time_step: float,
        lower: JointVector,
        upper: JointVector,
    ) -> TerminationLimits:
        """Limits from the env arguments; ``max_force`` defaults to max(50, 5·peak f_d)."""
        force_limit = float(max_force) if max_force is not None else max(50.0, 5.0 * peak_force)
        if not force_limit > peak_force:
            raise ValueError(
                f"max_force must be > max f_d = {peak_force:.3g} N, got {force_limit!r}"
            )
        if not (math.isfinite(contact_loss_time) and contact_loss_time >= 0):
            raise ValueError(f"contact_loss_time must be ≥ 0, got {contact_loss_time!r}")
        if not (math.isfinite(max_tracking_error) and max_tracking_error > 0):
            raise ValueError(f"max_tracking_error must be > 0 (m), got {max_tracking_error!r}")
        return cls(
            max_force=force_limit,
            contact_loss_ticks=round(contact_loss_time / time_step),
            contact_wanted=CONTACT_WANTED_FRACTION * peak_force,
            max_tracking_error=float(max_tracking_error),
            lower=np.asarray(lower, dtype=float),
            upper=np.asarray(upper, dtype=float),
        )


class FailureCheck:
    """The failure checks of one episode (it counts the ticks without contact).

    The count lives in ``state`` and the limits in ``kernel_limits`` (layout
    :data:`~ortho_gym.envs.tick_account.LIMIT_FIELDS`), so that the env's compiled tick
    bookkeeping (:func:`~ortho_gym.envs.tick_account.account_tick`) runs the same checks.
    """

    def __init__(self, limits: TerminationLimits) -> None:
        self.limits = limits
        self.state = np.zeros(1)
        self.kernel_limits = np.array(
            [
                limits.max_force,
                limits.contact_wanted,
                limits.max_tracking_error,
                limits.contact_loss_ticks,
                VELOCITY_LIMIT,
            ]
        )
        self.lower = np.ascontiguousarray(limits.lower, dtype=np.float64)
        self.upper = np.ascontiguousarray(limits.upper, dtype=np.float64)

    def reset(self) -> None:
        """Start of an episode."""
        self.state[0] = 0.0

    def after_tick(
        self,
        q: JointVector,
        dq: JointVector,
        force: float,
        tangential: float,
        in_contact: bool,
        force_desired: float,
    ) -> str | None:
        """The failure of this tick, or None.

        q (rad), q̇ (rad/s), the true force (N), the tangential error (m), f_d (N).
        """
        code = failure_after_tick(
            self.state, self.kernel_limits, self.lower, self.upper,
            np.asarray(q, dtype=np.float64), np.asarray(dq, dtype=np.float64),
            force, tangential, bool(in_contact), force_desired,
        )  # fmt: skip
        return FAILURES[code]
