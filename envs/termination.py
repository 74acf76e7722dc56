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
    """The failure checks of one episode (it counts the ticks without contact)."""

    def __init__(self, limits: TerminationLimits) -> None:
        self.limits = limits
        self._no_contact_ticks = 0

    def reset(self) -> None:
        """Start of an episode."""
        self._no_contact_ticks = 0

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
        limits = self.limits
        if force > limits.max_force:
            return "force_limit"
        if (q < limits.lower).any() or (q > limits.upper).any():
            return "joint_limit"
        if float(np.max(np.abs(dq))) >= VELOCITY_LIMIT:
            return "velocity_limit"
        if tangential > limits.max_tracking_error:
            return "tracking_lost"
        if in_contact:
            self._no_contact_ticks = 0
        elif force_desired >= limits.contact_wanted:
            self._no_contact_ticks += 1
            if self._no_contact_ticks > limits.contact_loss_ticks:
                return "contact_lost"
        return None
