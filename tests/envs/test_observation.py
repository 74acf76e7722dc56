"""The compiled observation equals numpy's concatenate / nan_to_num / clip / astype, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from ortho_gym.envs.observation import FORCE_SCALE, OBS_CLIP, WRENCH_SCALE, observe
from ortho_gym.reference.task import ReferencePoint


def numpy_observation(q, dq, ref, tip, force, impulse, phase, in_contact, wrench=None):
    """The numpy formulation the kernel replaced (the layout of the env manual)."""
    extra = [] if wrench is None else [np.asarray(wrench) / WRENCH_SCALE]
    obs = np.concatenate(
        [
            q, dq, ref.q, ref.dq, 100.0 * (q - ref.q), 10.0 * (dq - ref.dq),
            1e3 * (tip - ref.position),
            [
                force / FORCE_SCALE, ref.force / FORCE_SCALE, (force - ref.force) / FORCE_SCALE,
                impulse - ref.impulse, phase, ref.pen, float(in_contact),
            ],
            *extra,
        ]
    )  # fmt: skip
    obs = np.nan_to_num(obs, nan=0.0, posinf=OBS_CLIP, neginf=-OBS_CLIP)
    return np.clip(obs, -OBS_CLIP, OBS_CLIP).astype(np.float32)


def reference_point(rng: np.random.Generator, n: int) -> ReferencePoint:
    return ReferencePoint(
        time=0.1, q=rng.normal(size=n), dq=rng.normal(size=n), ddq=rng.normal(size=n),
        force=float(rng.uniform(0, 10)), impulse=float(rng.uniform(0, 1)),
        position=rng.normal(size=3), normal=np.array([0.0, 0.0, 1.0]), pen=1.0,
        normal_gain=0.5, joint_force=1.0, joint_impulse=0.1,
    )  # fmt: skip


@pytest.mark.parametrize("with_wrench", [False, True])
@pytest.mark.parametrize("n", [2, 7])
def test_the_observation_equals_the_numpy_formulation(n: int, with_wrench: bool) -> None:
    rng = np.random.default_rng(n)
    for trial in range(50):
        scale = 10.0 ** rng.integers(-3, 8)  # up to far beyond the clip
        q, dq = scale * rng.normal(size=n), scale * rng.normal(size=n)
        if trial % 5 == 0:
            q[rng.integers(n)] = rng.choice([np.nan, np.inf, -np.inf])
        ref = reference_point(rng, n)
        tip = ref.position + 1e-3 * scale * rng.normal(size=3)
        wrench = scale * rng.normal(size=6) if with_wrench else None
        args = (q, dq, ref, tip, float(rng.normal()), float(rng.normal()), 0.3, trial % 2 == 0)
        got = observe(*args, wrench)
        expected = numpy_observation(*args, wrench)
        assert got.dtype == np.float32 and got.shape == expected.shape
        np.testing.assert_array_equal(got, expected)
        assert np.isfinite(got).all()
