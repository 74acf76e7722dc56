"""Per-episode task variation: the same task run backwards and at other force levels.

``task_variants = K`` gives K variants of the task; with randomisation on, each episode draws
one from ``np_random``. Variant k runs the path backwards when k is odd, and scales the force
profile by the (k // 2)-th of ⌈K/2⌉ factors spread evenly over [0.8, 1.2] (1 when there is one).
Variant 0 is always the task itself. Each variant's reference is built once, on first use, and
cached like any other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from ortho_gym.reference.force import ForceProfile
from ortho_gym.reference.paths import Path2D, PathSample
from ortho_gym.reference.task import TaskSpec
from ortho_gym.type_aliases import Array

#: Range of the force factors of the variants.
FORCE_FACTOR_RANGE = (0.8, 1.2)


@dataclass(frozen=True)
class ReversedPath:
    """``path`` traced from its end to its start: uv(s) = uv_path(1 − s)."""

    path: Path2D

    @property
    def length(self) -> float:
        return self.path.length

    def evaluate(self, s: ArrayLike) -> PathSample:
        sample = self.path.evaluate(1.0 - np.asarray(s, dtype=float))
        return PathSample(
            uv=sample.uv,
            duv_ds=-sample.duv_ds,
            d2uv_ds2=sample.d2uv_ds2,
            pen=sample.pen,
            dpen_ds=-sample.dpen_ds,
        )


@dataclass(frozen=True)
class ScaledForce:
    """A force profile times a constant factor (> 0)."""

    profile: ForceProfile
    factor: float

    def evaluate(
        self, t: ArrayLike, pen: ArrayLike | None = None, pen_rate: ArrayLike | None = None
    ) -> tuple[Array, Array]:
        f, df = self.profile.evaluate(t, pen, pen_rate)
        return self.factor * np.asarray(f), self.factor * np.asarray(df)


def force_factors(variants: int) -> tuple[float, ...]:
    """The ⌈K/2⌉ force factors of K variants."""
    count = math.ceil(variants / 2)
    if count == 1:
        return (1.0,)
    return tuple(float(v) for v in np.linspace(*FORCE_FACTOR_RANGE, count))


def task_variant(task: TaskSpec, k: int, variants: int) -> TaskSpec:
    """Variant ``k`` of ``variants`` of ``task`` (see the module docstring)."""
    if not 0 <= k < variants:
        raise ValueError(f"variant index {k} outside 0 … {variants - 1}")
    if k == 0:
        return task
    factor = force_factors(variants)[k // 2]
    path = ReversedPath(task.path) if k % 2 else task.path  # type: ignore[arg-type]
    force = task.force if factor == 1.0 else ScaledForce(task.force, factor)
    return replace(task, path=path, force=force)


def peak_force_factor(variants: int) -> float:
    """The largest force factor among ``variants`` variants."""
    return max(force_factors(variants))
