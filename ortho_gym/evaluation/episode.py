"""The one episode runner: every episode the package runs goes through :func:`run_episode`.

``ortho-gym evaluate`` and ``compare`` (through the job planner of :mod:`.jobs`), the
validation report, the ILC learning curves and the demo all call it, so an episode means the
same thing everywhere: ``reset(seed, options)``, then ``step(policy(obs))`` until the episode
terminates or is truncated, and the figures of ``info["metrics"]`` of the last step.

A policy maps an observation to an action; ``None`` is the zero action, i.e. the env's base
controller alone (the residual is zero).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from ortho_gym.envs.contact_env import ContactEnv

from .results import Trace

#: A policy: observation → action (a residual in [−1, 1]ⁿ).
Policy = Callable[[np.ndarray], np.ndarray]

#: Recordable keys that are not ``info`` entries: the measured and desired tip centre (m).
TIP_KEYS: tuple[str, ...] = ("tip", "tip_desired")
#: Recordable keys of the env's state: q, q̇ (rad, rad/s), the applied torque and the
#: residual part of it (N·m), the reference q_d, q̇_d (rad, rad/s).
STATE_KEYS: tuple[str, ...] = ("q", "dq", "torque", "residual_torque", "q_desired", "dq_desired")
#: The ``info`` entries of a :class:`~ortho_gym.evaluation.results.Trace`.
TRACE_INFO_KEYS: tuple[str, ...] = (
    "time",
    "tangential_error_mm",
    "normal_offset_mm",
    "force_N",
    "force_desired_N",
    "force_error_N",
    "in_contact",
)
#: What :func:`run_episode` records for a :class:`~ortho_gym.evaluation.results.Trace`.
TRACE_KEYS: tuple[str, ...] = (*TRACE_INFO_KEYS, *TIP_KEYS)


def contact_env(env: gym.Env) -> ContactEnv:
    """The :class:`~ortho_gym.envs.contact_env.ContactEnv` under ``env``'s wrappers."""
    inner = env.unwrapped
    if not isinstance(inner, ContactEnv):
        raise TypeError(f"expected an ortho-gym ContactEnv, got {type(inner).__name__}")
    return inner


@dataclass(frozen=True)
class EpisodeRun:
    """What one episode gave.

    metrics: ``info["metrics"]`` of the last step (:data:`ortho_gym.envs.metrics.METRIC_KEYS`).
    trial: ``info["trial"]`` at the reset (the learning controller's trial index; else 0).
    seed: the reset seed (None: the env's generator went on from the last episode).
    plant: ``info["plant"]`` at the reset (the perturbations of this episode's plant).
    steps: policy steps taken. wall_time_s: seconds from the reset to the last step.
    recorded: per recorded key, one entry for the reset and one per policy step (shape
    (steps + 1, ...)); an ``info`` key missing from a step's info is NaN there.
    """

    metrics: Mapping[str, Any]
    trial: int
    seed: int | None
    steps: int
    wall_time_s: float
    recorded: Mapping[str, np.ndarray] = field(default_factory=dict)
    plant: Mapping[str, Any] = field(default_factory=dict)
    frames: tuple[np.ndarray, ...] = ()
    ticks: Mapping[str, np.ndarray] = field(default_factory=dict)

    def trace(self, env_id: str, controller: str, episode: int, settle_time: float) -> Trace:
        """The recorded steps as a :class:`~ortho_gym.evaluation.results.Trace`.

        Needs an episode run with ``record=TRACE_KEYS``.
        """
        missing = [k for k in TRACE_KEYS if k not in self.recorded]
        if missing:
            raise ValueError(f"the episode was not recorded with {missing}; use TRACE_KEYS")
        return Trace(
            env_id=env_id,
            controller=controller,
            episode=episode,
            trial=self.trial,
            settle_time=settle_time,
            **{k: self.recorded[k] for k in TRACE_KEYS if k not in TIP_KEYS},
            tip=self.recorded["tip"],
            tip_desired=self.recorded["tip_desired"],
        )


class _Recorder:
    """Collects the requested entries of every step of one episode."""

    def __init__(self, env: gym.Env, keys: Sequence[str]) -> None:
        self._keys = tuple(dict.fromkeys(keys))  # a key asked twice is recorded once
        needs_env = any(k in TIP_KEYS or k in STATE_KEYS for k in self._keys)
        self._env = contact_env(env) if needs_env else None
        self._rows: dict[str, list[Any]] = {k: [] for k in self._keys}

    def add(self, info: Mapping[str, Any]) -> None:
        if not self._keys:
            return
        tips = self._env.tip_positions() if self._env is not None else None
        for key in self._keys:
            if key in TIP_KEYS:
                assert tips is not None
                value: Any = np.asarray(tips[TIP_KEYS.index(key)], dtype=float)
            elif key in STATE_KEYS:
                value = self._state(key)
            else:
                value = float(info.get(key, math.nan))
            self._rows[key].append(value)

    def _state(self, key: str) -> np.ndarray:
        env = self._env
        assert env is not None
        if key in ("q", "dq"):
            return env.joint_state()[key == "dq"]
        if key == "torque":
            return env.last_torque
        if key == "residual_torque":
            return env.last_residual_torque
        point = env.reference_point()
        return np.array(point.q if key == "q_desired" else point.dq, dtype=float)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, dtype=float) for k, v in self._rows.items()}


def run_episode(
    env: gym.Env,
    policy: Policy | None = None,
    *,
    seed: int | None = None,
    options: Mapping[str, Any] | None = None,
    record: Sequence[str] = (),
    frame_every: int = 0,
    ticks: bool = False,
) -> EpisodeRun:
    """Run one episode of ``env`` and return its figures.

    Parameters
    ----------
    env
        An ortho-gym env (wrappers allowed).
    policy
        Observation → action; None = the zero action (the base controller alone).
    seed, options
        Passed to ``env.reset`` (``options={"reset_learning": True}`` clears a learning
        controller's memory).
    record
        Entries to keep for every step (the reset included): ``info`` keys (for example
        ``"tangential_error_mm"``, ``"lyapunov"``) and ``"tip"``/``"tip_desired"`` (the
        measured and desired tip centre, m). :data:`TRACE_KEYS` gives a full
        :class:`~ortho_gym.evaluation.results.Trace`.
    frame_every
        Keep ``env.render()`` after the reset and every ``frame_every``-th policy step (the
        env made with ``render_mode="rgb_array"``); 0 keeps none.
    ticks
        Also record every physics tick (``EpisodeRun.ticks``, the names of a dataset).
    """
    start = time.perf_counter()
    if ticks:
        contact_env(env).record_ticks(True)
    obs, info = env.reset(seed=seed, options=dict(options) if options is not None else None)
    trial = int(info.get("trial", 0))
    plant = dict(info.get("plant", {}))
    recorder = _Recorder(env, record)
    recorder.add(info)
    frames: list[np.ndarray] = []
    if frame_every:
        frames.append(np.asarray(env.render()))
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    steps = 0
    while True:
        action = zero if policy is None else policy(obs)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        recorder.add(info)
        if frame_every and (steps % frame_every == 0 or terminated or truncated):
            frames.append(np.asarray(env.render()))
        if terminated or truncated:
            break
    tick_arrays: dict[str, np.ndarray] = {}
    if ticks:
        inner = contact_env(env)
        tick_arrays = inner.take_tick_log()
        inner.record_ticks(False)
    return EpisodeRun(
        metrics=dict(info["metrics"]),
        trial=trial,
        seed=seed,
        steps=steps,
        wall_time_s=time.perf_counter() - start,
        recorded=recorder.arrays(),
        plant=plant,
        frames=tuple(frames),
        ticks=tick_arrays,
    )
