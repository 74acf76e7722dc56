"""The env's observation: a flat ``float32`` vector of length 6n + 10 (see the env manual).

Joint state, reference, scaled errors, force terms and the phase (and, with
``observe_wrench``, six more entries: the contact wrench); entries are clipped to
±:data:`OBS_CLIP` and non-finite values replaced, so an observation is always finite.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from ortho_gym.reference.task import ReferencePoint
from ortho_gym.type_aliases import JointVector, Vec3

#: Scale of the force terms of the observation (N).
FORCE_SCALE = 10.0
#: Largest magnitude of any observation entry (keeps observations finite).
OBS_CLIP = 1e4
#: Scales of the observed wrench: force / 10 N, moment / 1 N·m.
WRENCH_SCALE = np.array([10.0, 10.0, 10.0, 1.0, 1.0, 1.0])


def observation_space(n_joints: int, wrench: bool = False) -> spaces.Box:
    """``Box(−1e4, 1e4, (6n + 10,), float32)`` (6n + 16 with the wrench)."""
    size = 6 * n_joints + 10 + (6 if wrench else 0)
    return spaces.Box(-OBS_CLIP, OBS_CLIP, shape=(size,), dtype=np.float32)


def observe(
    q: JointVector,
    dq: JointVector,
    reference: ReferencePoint,
    tip: Vec3,
    force: float,
    impulse: float,
    phase: float,
    in_contact: bool,
    wrench: np.ndarray | None = None,
) -> np.ndarray:
    """The observation vector (layout in the env manual) for the measured state.

    q, dq: joint state (rad, rad/s); tip: tip centre x (m); force: measured f (N); impulse:
    F = ∫f dt (N·s); phase: t / T; wrench: the observed contact wrench [F; M] (N, N·m) or
    None (not observed).
    """
    extra = [] if wrench is None else [np.asarray(wrench) / WRENCH_SCALE]
    obs = np.concatenate(
        [
            q,
            dq,
            reference.q,
            reference.dq,
            100.0 * (q - reference.q),
            10.0 * (dq - reference.dq),
            1e3 * (tip - reference.position),
            [
                force / FORCE_SCALE,
                reference.force / FORCE_SCALE,
                (force - reference.force) / FORCE_SCALE,
                impulse - reference.impulse,
                phase,
                reference.pen,
                float(in_contact),
            ],
            *extra,
        ]
    )
    obs = np.nan_to_num(obs, nan=0.0, posinf=OBS_CLIP, neginf=-OBS_CLIP)
    return np.clip(obs, -OBS_CLIP, OBS_CLIP).astype(np.float32)
