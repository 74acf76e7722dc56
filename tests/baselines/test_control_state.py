"""The env's per-tick ControlState constructor makes the same object as the dataclass's."""

from __future__ import annotations

import dataclasses

import numpy as np

from ortho_gym.baselines import ControlState
from ortho_gym.baselines.base import control_state


def test_control_state_equals_the_dataclass_constructor() -> None:
    q, dq = np.arange(3.0), np.ones(3)
    fast = control_state(5, 0.005, q, dq, 1.5, 0.25)
    slow = ControlState(tick=5, time=0.005, q=q, dq=dq, force=1.5, impulse=0.25)
    assert type(fast) is ControlState
    assert dataclasses.asdict(fast).keys() == dataclasses.asdict(slow).keys()
    for field in dataclasses.fields(ControlState):
        assert getattr(fast, field.name) is getattr(slow, field.name) or (
            getattr(fast, field.name) == getattr(slow, field.name)
        )
    try:
        fast.tick = 6  # type: ignore[misc]
    except dataclasses.FrozenInstanceError:
        pass
    else:
        raise AssertionError("control_state() made a mutable ControlState")
