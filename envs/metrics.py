"""Per-tick error bookkeeping and the end-of-episode ``info["metrics"]`` figures.

Every physics tick after the settling window contributes, so the figures do not depend on the
policy rate. Tangential error: the component of e = x − x_d in the tangent plane at the desired
point (normal n_d = ∇φ_r(x_d)), ‖e − (e·n_d) n_d‖; normal offset: e·n_d (positive = above the
tip-centre surface, negative = pressed into the workpiece).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ortho_gym.type_aliases import Vec3

#: Keys of ``info["metrics"]`` (the contract in ARCHITECTURE.md, plus episode bookkeeping).
METRIC_KEYS: tuple[str, ...] = (
    "rms_tangential_error_mm",
    "max_tangential_error_mm",
    "rms_normal_offset_mm",
    "rms_force_error_N",
    "max_abs_force_error_N",
    "max_force_N",
    "contact_ratio",
    "control_effort",
    "episode_cost",
    "duration_s",
    "failure",
)


def split_error(position: Vec3, desired: Vec3, normal: Vec3) -> tuple[float, float]:
    """(tangential error ‖e_t‖, normal offset e·n) in metres for e = position − desired."""
    e = position - desired
    offset = float(e @ normal)
    tangential = e - offset * normal
    return float(math.sqrt(float(tangential @ tangential))), offset


@dataclass
class _Sums:
    count: int = 0
    tangential_sq: float = 0.0
    max_tangential: float = 0.0
    normal_sq: float = 0.0
    force_error_sq: float = 0.0
    max_abs_force_error: float = 0.0
    in_contact: int = 0
    torque_sq: float = 0.0

    def add(
        self, tangential: float, normal: float, force_error: float, contact: bool, tau_sq: float
    ) -> None:
        self.count += 1
        self.tangential_sq += tangential * tangential
        self.max_tangential = max(self.max_tangential, tangential)
        self.normal_sq += normal * normal
        self.force_error_sq += force_error * force_error
        self.max_abs_force_error = max(self.max_abs_force_error, abs(force_error))
        self.in_contact += int(contact)
        self.torque_sq += tau_sq


@dataclass
class EpisodeAccumulator:
    """Running sums for the episode metrics (mutable, one per episode).

    Figures are taken over the ticks after ``settle_ticks``; an episode that ends before the
    settling window is over is summarised over all its ticks instead (so no figure is NaN).
    Each tick goes into exactly one of the two sums: ``everything`` holds the ticks of the
    settling window, which is all of the episode whenever it is used.
    """

    settle_ticks: int
    time_step: float
    ticks: int = 0
    max_force: float = 0.0
    cost: float = 0.0
    settled: _Sums = field(default_factory=_Sums)
    everything: _Sums = field(default_factory=_Sums)

    def add_tick(
        self,
        tangential: float,
        normal_offset: float,
        force: float,
        force_error: float,
        contact: bool,
        torque_sq: float,
    ) -> None:
        """Record one physics tick (errors in m and N, torque² in (N·m)²)."""
        self.ticks += 1
        self.max_force = max(self.max_force, force)
        sums = self.settled if self.ticks > self.settle_ticks else self.everything
        sums.add(tangential, normal_offset, force_error, contact, torque_sq)

    def metrics(self, failure: str | None) -> dict[str, float | str | None]:
        """The ``info["metrics"]`` dictionary (keys :data:`METRIC_KEYS`)."""
        sums = self.settled if self.settled.count else self.everything
        n = max(sums.count, 1)
        return {
            "rms_tangential_error_mm": 1e3 * math.sqrt(sums.tangential_sq / n),
            "max_tangential_error_mm": 1e3 * sums.max_tangential,
            "rms_normal_offset_mm": 1e3 * math.sqrt(sums.normal_sq / n),
            "rms_force_error_N": math.sqrt(sums.force_error_sq / n),
            "max_abs_force_error_N": sums.max_abs_force_error,
            "max_force_N": self.max_force,
            "contact_ratio": sums.in_contact / n,
            "control_effort": math.sqrt(sums.torque_sq / n),
            "episode_cost": self.cost,
            "duration_s": self.ticks * self.time_step,
            "failure": failure,
        }


def finite_or(value: float, fallback: float) -> float:
    """``value`` when finite, else ``fallback`` (keeps NaN out of observations and rewards)."""
    return value if np.isfinite(value) else fallback
