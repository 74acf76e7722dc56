"""The env's observation: a flat ``float32`` vector of length 6n + 10 (see the env manual).

Joint state, reference, scaled errors, force terms and the phase (and, with
``observe_wrench``, six more entries: the contact wrench); entries are clipped to
±:data:`OBS_CLIP` and non-finite values replaced, so an observation is always finite.
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces
from numba import njit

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
    None (not observed). One compiled call (:func:`_observation_kernel`), once per policy
    step: the numpy version's concatenate, nan_to_num and clip cost 25 µs.
    """
    scalars = np.array(
        [
            force / FORCE_SCALE,
            reference.force / FORCE_SCALE,
            (force - reference.force) / FORCE_SCALE,
            impulse - reference.impulse,
            phase,
            reference.pen,
            float(in_contact),
        ]
    )
    return _observation_kernel(
        np.asarray(q, dtype=np.float64),
        np.asarray(dq, dtype=np.float64),
        np.asarray(reference.q, dtype=np.float64),
        np.asarray(reference.dq, dtype=np.float64),
        np.asarray(tip, dtype=np.float64),
        np.asarray(reference.position, dtype=np.float64),
        scalars,
        _NO_WRENCH if wrench is None else np.asarray(wrench, dtype=np.float64),
    )


_NO_WRENCH = np.zeros(0)


@njit(cache=True, error_model="numpy", nogil=True)
def _observation_kernel(
    q: np.ndarray,
    dq: np.ndarray,
    q_d: np.ndarray,
    dq_d: np.ndarray,
    tip: np.ndarray,
    tip_d: np.ndarray,
    scalars: np.ndarray,
    wrench: np.ndarray,
) -> np.ndarray:
    """[q, q̇, q_d, q̇_d, 100 Δq, 10 Δq̇, 1e3 (x − x_d), scalars, wrench / scale] as float32:
    NaN → 0, ±inf → ±OBS_CLIP, then clipped to ±OBS_CLIP (the arithmetic of numpy's
    concatenate, nan_to_num, clip and astype, entry by entry)."""
    n = q.shape[0]
    out = np.empty(6 * n + 3 + scalars.shape[0] + wrench.shape[0])
    for i in range(n):
        out[i] = q[i]
        out[n + i] = dq[i]
        out[2 * n + i] = q_d[i]
        out[3 * n + i] = dq_d[i]
        out[4 * n + i] = 100.0 * (q[i] - q_d[i])
        out[5 * n + i] = 10.0 * (dq[i] - dq_d[i])
    for i in range(3):
        out[6 * n + i] = 1e3 * (tip[i] - tip_d[i])
    k = 6 * n + 3
    for i in range(scalars.shape[0]):
        out[k + i] = scalars[i]
    k += scalars.shape[0]
    for i in range(wrench.shape[0]):
        out[k + i] = wrench[i] / WRENCH_SCALE[i]
    result = np.empty(out.shape[0], dtype=np.float32)
    for i in range(out.shape[0]):
        v = out[i]
        if math.isnan(v):
            v = 0.0
        elif v > OBS_CLIP:
            v = OBS_CLIP
        elif v < -OBS_CLIP:
            v = -OBS_CLIP
        result[i] = v
    return result
