"""The adaptive law's composite torque term with a residual torque: it predicts with the torque
the plant received (base + residual after the torque limits, ``observe_applied``), not with
the law's own u, in the compiled tick loop, the per-tick path and the Python loop alike."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the environments)
from ortho_gym.baselines import ControllerContext, ControlState, make_controller
from ortho_gym.baselines.adaptive import AdaptiveController
from ortho_gym.baselines.protocols import TorqueObservingController

SPHERE = "OrthoGym/PolishSphere-v2"
#: Long enough for the composite term (active from the warm-up's 1 s) to act for 1 s.
DURATION = 2.0
#: The composite term alone moves Θ̂: eq. (39)'s Γ⁻¹ = ρ diag(θ_c²) is 0 (the default law's
#: Yᵀs term adapts Θ̂ to a residual as to any torque error, with the composite term or not).
COMPOSITE_ONLY = {"adaptation_rate": 0.0}
#: Every joint's action (r = a ⊙ τ_scale): constant 0.05 (‖r‖ = 1.15 N·m; 0.1 lifts the tip
#: off before the term acts) and 0.1 sin(2π·2t) (‖r‖ up to 2.30 N·m).
RESIDUALS: dict[str, Callable[[float], float]] = {
    "constant": lambda t: 0.05,
    "2 Hz": lambda t: 0.1 * math.sin(2.0 * math.pi * 2.0 * t),
}
#: The tick loops of the env: one compiled call a policy step (adaptive_ticks); compute in
#: Python then one compiled tick (no Pinocchio C++ handles: tick_arrays is None); the
#: Python loop (World.step_owned).
PATHS = ("compiled", "per_tick", "python")


@dataclass(frozen=True)
class Run:
    """An episode's RMS ‖e‖ over its second half (N·m), final Θ̂ (11 n,), failure."""

    error: float
    estimate: np.ndarray
    failure: str | None


def _episode(action: Callable[[float], float], path: str, monkeypatch: pytest.MonkeyPatch) -> Run:
    """One ``adaptive`` (composite term alone) episode on PolishSphere's exact plant, every
    joint's action ``action(t)``, through the tick loop ``path``."""
    with monkeypatch.context() as patch:
        if path == "per_tick":
            patch.setenv("ORTHO_GYM_PINOCCHIO_CAPI", "0")
        env = gym.make(
            SPHERE, controller="adaptive", controller_params=COMPOSITE_ONLY, randomize=False,
            duration=DURATION,
        )  # fmt: skip
        inner = env.unwrapped
        errors = []
        try:
            env.reset(seed=1)
            done = False
            while not done:
                if path == "python":
                    inner._driven = None
                elif path == "per_tick":
                    assert inner._law_arrays() is None
                a = np.full(env.action_space.shape, action(inner._tick * inner._dt), np.float32)
                _, _, terminated, truncated, info = env.step(a)
                if info["time"] >= DURATION / 2:
                    errors.append(info["torque_prediction_error"])
                done = terminated or truncated
            estimate = inner.controller.parameter_estimate()
        finally:
            env.close()
    rms = math.sqrt(float(np.mean(np.square(errors))))
    return Run(rms, estimate, info["metrics"]["failure"])


@pytest.mark.parametrize("path", PATHS)
def test_a_residual_leaves_the_prediction_and_the_estimate_where_they_are(
    path: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The exact plant: with a residual the prediction error stays within 2× of the
    zero-action one and Θ̂ ends where the zero-action episode's does, its last link's mass
    (the payload's parameter) within 1 %. (Predicting with the law's own u: ‖e‖ 7.8e-4 →
    0.75 N·m constant, → 1.35 N·m at 2 Hz, the mass moved by 26 % and 46 %.)"""
    zero = _episode(lambda t: 0.0, path, monkeypatch)
    mass = 10 * (len(zero.estimate) // 11 - 1)  # the last body's m in Θ
    assert zero.failure is None
    for name, action in RESIDUALS.items():
        pushed = _episode(action, path, monkeypatch)
        assert pushed.failure is None, name
        assert pushed.error < 2.0 * zero.error, (name, zero.error, pushed.error)
        moved = abs(pushed.estimate[mass] - zero.estimate[mass])
        assert moved < 0.01 * zero.estimate[mass], (name, moved, zero.estimate[mass])


#: Limits that bind on the wrist only (its residual reaches 0.6 N·m, its base torque is small).
WRIST_LIMITS = (300.0,) * 6 + (0.3,)


@pytest.mark.parametrize(
    ("path", "plant"),
    [
        ("compiled", {"torque_limit": WRIST_LIMITS}),
        ("per_tick", {"torque_limit": WRIST_LIMITS}),
        ("python", {"torque_limit": WRIST_LIMITS}),
        ("python", {"actuation_delay": 2}),
    ],
)
def test_the_law_is_told_the_torque_the_plant_received(
    path: str, plant: dict, monkeypatch: pytest.MonkeyPatch
) -> None:
    """After every step the torque the law takes as applied is the world's, bit for bit:
    clipped to the limits (which bind here), or out of the delay line."""
    with monkeypatch.context() as patch:
        if path == "per_tick":
            patch.setenv("ORTHO_GYM_PINOCCHIO_CAPI", "0")
        # a step a tick: the torque at the end of a step is every tick's
        env = gym.make(
            SPHERE, controller="adaptive", randomize=False, duration=0.2, policy_rate=1000.0,
            **plant,
        )  # fmt: skip
        inner = env.unwrapped
        rng = np.random.default_rng(0)
        changed = steps = 0
        try:
            env.reset(seed=0)
            done = False
            while not done:
                if path == "python":
                    inner._driven = None
                action = np.zeros(env.action_space.shape, dtype=np.float32)
                action[-1] = rng.uniform(-0.6, 0.6)
                *_, terminated, truncated, _ = env.step(action)
                applied = inner.world.applied_torque
                assert np.array_equal(inner.controller.applied_torque, applied)
                changed += not np.array_equal(applied, inner.last_torque)
                steps += 1
                done = terminated or truncated
        finally:
            env.close()
    assert changed > steps // 4, (changed, steps)


def _context() -> ControllerContext:
    env = gym.make(SPHERE, controller="hybrid", randomize=False)
    inner = env.unwrapped
    context = ControllerContext(
        model=inner.model, surface=inner.task.surface, time_step=inner._dt,
        n_ticks=inner.reference.n_ticks,
    )  # fmt: skip
    env.close()
    return context


def _ticks(told: np.ndarray | None, ticks: int = 10) -> tuple[list[np.ndarray], list[float]]:
    """u and ‖e‖ of ``ticks`` ticks of the law at the reference's states, told the torque
    u + ``told`` after each (None: not told)."""
    context = _context()
    controller = make_controller("adaptive", context, {"warmup_time": 0.0})
    env = gym.make(SPHERE, controller="hybrid", randomize=False)
    reference = env.unwrapped.reference
    env.close()
    torques, errors = [], []
    for k in range(ticks):
        point = reference.point(k)
        state = ControlState(k, k * context.time_step, point.q, point.dq, 1.0, 0.001 * k)
        u = controller.compute(state, point)
        if told is not None:
            controller.observe_applied(u + told)
        torques.append(u.copy())
        errors.append(controller.diagnostics().get("torque_prediction_error", math.nan))
    return torques, errors


def test_telling_the_law_its_own_torque_changes_nothing_and_another_changes_the_prediction() -> (
    None
):
    """observe_applied(u) leaves every torque and ‖e‖ bit for bit; u + r after tick 0 moves
    the filtered torque, so ‖e‖ at tick 1 and, through Θ̂, the torque of tick 2 (not that of
    tick 1, formed from tick 0's update, to which the term adds nothing on its first tick)."""
    alone, alone_errors = _ticks(None)
    same, same_errors = _ticks(np.zeros(7))
    assert all(np.array_equal(a, b) for a, b in zip(alone, same, strict=True))
    assert np.array_equal(alone_errors, same_errors, equal_nan=True)
    pushed, pushed_errors = _ticks(np.full(7, 2.0))
    assert np.array_equal(alone[1], pushed[1])
    assert pushed_errors[1] != alone_errors[1]
    assert not np.array_equal(alone[2], pushed[2])


def test_the_adaptive_law_observes_the_applied_torque_and_checks_its_shape() -> None:
    controller = make_controller("adaptive", _context(), None)
    assert isinstance(controller, AdaptiveController)
    assert isinstance(controller, TorqueObservingController)
    assert not isinstance(make_controller("hybrid", _context(), None), TorqueObservingController)
    with pytest.raises(ValueError, match=r"shape \(7,\), got \(6,\)"):
        controller.observe_applied(np.zeros(6))
