"""Checks and coercions shared by the task definitions (paths, time scalings, force profiles).

Each check returns the value as a float or raises ``ValueError`` naming the field and the
value; :func:`coerce_floats` makes equal configurations equal (and their reprs, used in cache
keys) whether 3, 3.0 or ``np.float64(3)`` was passed.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence


def coerce_floats(obj: object) -> None:
    """Store each ``float``-annotated field of a frozen dataclass as a Python float.

    So that equal configurations have equal reprs and pickles (used as cache keys) whether
    3, 3.0 or ``np.float64(3)`` was passed. Non-numbers are left for validation to reject.
    """
    for f in dataclasses.fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        if f.type == "float" and isinstance(value, numbers.Real) and not isinstance(value, bool):
            object.__setattr__(obj, f.name, float(value))


def check_finite(name: str, value: float) -> float:
    if not isinstance(value, numbers.Real) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"{name}={value!r} must be a finite number")
    return float(value)


def check_positive(name: str, value: float) -> float:
    value = check_finite(name, value)
    if value <= 0.0:
        raise ValueError(f"{name}={value!r} must be > 0")
    return value


def check_non_negative(name: str, value: float) -> float:
    value = check_finite(name, value)
    if value < 0.0:
        raise ValueError(f"{name}={value!r} must be >= 0")
    return value


def check_point(name: str, value: Sequence[float]) -> tuple[float, float]:
    try:
        u, v = value
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} must be a pair (u, v) of finite numbers") from None
    return (check_finite(f"{name}[0]", float(u)), check_finite(f"{name}[1]", float(v)))
