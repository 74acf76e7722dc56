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

from .tick_account import EPISODE_FIELDS, EVERYTHING, SETTLED, add_episode_tick, split_error_kernel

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
    tangential, offset = split_error_kernel(
        np.asarray(position, dtype=np.float64),
        np.asarray(desired, dtype=np.float64),
        np.asarray(normal, dtype=np.float64),
    )
    return float(tangential), float(offset)


class _Sums:
    """One block of tick sums (:data:`~ortho_gym.envs.tick_account.SUM_FIELDS`), read from the
    episode-sums array that :func:`~ortho_gym.envs.tick_account.add_episode_tick` updates."""

    __slots__ = ("_at", "_sums")

    def __init__(self, sums: np.ndarray, at: int) -> None:
        self._sums, self._at = sums, at

    def _get(self, k: int) -> float:
        return float(self._sums[self._at + k])

    count = property(lambda self: int(self._sums[self._at]))
    tangential_sq = property(lambda self: self._get(1))
    max_tangential = property(lambda self: self._get(2))
    normal_sq = property(lambda self: self._get(3))
    force_error_sq = property(lambda self: self._get(4))
    max_abs_force_error = property(lambda self: self._get(5))
    in_contact = property(lambda self: int(self._sums[self._at + 6]))
    torque_sq = property(lambda self: self._get(7))


@dataclass
class EpisodeAccumulator:
    """Running sums for the episode metrics (mutable, one per episode).

    Figures are taken over the ticks after ``settle_ticks``; an episode that ends before the
    settling window is over is summarised over all its ticks instead (so no figure is NaN).
    Each tick goes into exactly one of the two sums: ``everything`` holds the ticks of the
    settling window, which is all of the episode whenever it is used. The sums live in one
    float array (``sums``, layout in :mod:`ortho_gym.envs.tick_account`) that the env's
    compiled tick bookkeeping updates in place; ``cost`` is added once per policy step.
    """

    settle_ticks: int
    time_step: float
    cost: float = 0.0
    sums: np.ndarray = field(default_factory=lambda: np.zeros(EPISODE_FIELDS))

    @property
    def ticks(self) -> int:
        """Ticks recorded."""
        return int(self.sums[0])

    @property
    def max_force(self) -> float:
        """The largest true force of the recorded ticks (N)."""
        return float(self.sums[1])

    @property
    def settled(self) -> _Sums:
        return _Sums(self.sums, SETTLED)

    @property
    def everything(self) -> _Sums:
        return _Sums(self.sums, EVERYTHING)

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
        add_episode_tick(
            self.sums, self.settle_ticks, tangential, normal_offset, force, force_error,
            bool(contact), torque_sq,
        )  # fmt: skip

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
