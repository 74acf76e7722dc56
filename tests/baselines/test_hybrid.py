"""The hybrid controller, eq. (16) with −λHs: the torque term by term, V, the gains.

The torque is checked against the control law written out by hand from the model's H, C, g
and B₀ and an independent evaluation of the orthogonal decomposition, at random states near
the reference of PlanarCircle (2 joints) and PolishSphere (7 joints), over several ticks so
that the impulse error ΔF is non-zero.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the ids)
from ortho_gym.baselines import ControlState, make_config, make_controller
from ortho_gym.baselines.hybrid import HybridConfig, HybridController
from ortho_gym.baselines.orthogonal import OrthogonalTerms

IDS = ("OrthoGym/PlanarCircle-v2", "OrthoGym/PolishSphere-v2")


@pytest.fixture(scope="module", params=IDS)
def setting(request: pytest.FixtureRequest):
    """(context, reference) of one id, with a known tip friction ξ = 15 N·s/m."""
    env = gym.make(request.param, controller="hybrid", tip_friction=15.0)
    context, reference = env.unwrapped.controller.context, env.unwrapped.reference  # type: ignore[attr-defined]
    env.close()
    return context, reference


def _states(reference, n: int, seed: int) -> list[ControlState]:
    """Consecutive ticks 0, 7, 14 … with perturbed q, q̇ and a varying measured force."""
    rng = np.random.default_rng(seed)
    states = []
    for i in range(4):
        tick = 7 * i
        point = reference.point(tick)
        states.append(
            ControlState(
                tick=tick,
                time=tick * 1e-3,
                q=np.asarray(point.q) + rng.normal(0.0, 0.01, n),
                dq=np.asarray(point.dq) + rng.normal(0.0, 0.2, n),
                force=float(rng.uniform(2.0, 20.0)),
                impulse=0.0,
            )
        )
    return states


def _hand_written_torque(context, config: HybridConfig, terms, state, point, xi: float):
    """u = Hq̈_r + (C + B₀)q̇_r + g − J_φᵀ(f_φ,d − γΔF) − λHs + ξJ_xᵀJ_x q̇_r."""
    model = context.model
    dec, kin = terms.evaluate(state, point)
    h = model.mass_matrix(state.q)
    c = model.coriolis_matrix(state.q, state.dq)
    g = model.gravity(state.q)
    b = np.diag(model.damping)
    jac = kin.jacobian
    return (
        h @ dec.nominal_acceleration
        + (c + b) @ dec.nominal_velocity
        + g
        - dec.normal * (point.joint_force - config.gamma * dec.delta_impulse)
        - config.damping * (h @ dec.residual)
        + xi * jac.T @ (jac @ dec.nominal_velocity)
    ), dec


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"damping": 0.0},
        {"gamma": 7.0, "damping": 3.0, "beta": 0.05, "alpha": 11.0},
        {"compensate_friction": False},
    ],
)
def test_torque_is_eq_16_term_by_term(setting, params: dict) -> None:
    context, reference = setting
    config = HybridConfig(**params)
    controller = HybridController(context, config)
    terms = OrthogonalTerms(context.model, context.tip_surface, context.time_step, config.gains)
    xi = context.tip_friction if config.compensate_friction else 0.0
    impulses = []
    for state in _states(reference, context.model.n, seed=3):
        point = reference.point(state.tick)
        expected, dec = _hand_written_torque(context, config, terms, state, point, xi)
        np.testing.assert_allclose(controller.compute(state, point), expected, rtol=1e-9, atol=1e-9)
        impulses.append(dec.delta_impulse)
        diag = controller.diagnostics()
        h = context.model.mass_matrix(state.q)
        s = dec.residual
        v = 0.5 * (s @ h @ s + config.beta * dec.delta_impulse**2)
        assert diag["lyapunov"] == pytest.approx(v, rel=1e-12)
        assert diag["residual_norm"] == pytest.approx(np.linalg.norm(s), rel=1e-12)
        assert diag["tangent_residual_norm"] == pytest.approx(
            np.linalg.norm(dec.residual_tangent), rel=1e-12
        )
        assert diag["delta_impulse"] == dec.delta_impulse
    assert max(abs(x) for x in impulses[1:]) > 1e-3  # the γΔF term is exercised


def test_reset_restarts_the_impulse_integral(setting) -> None:
    context, reference = setting
    controller = HybridController(context)
    states = _states(reference, context.model.n, seed=5)
    first = [controller.compute(s, reference.point(s.tick)) for s in states]
    controller.reset()
    again = [controller.compute(s, reference.point(s.tick)) for s in states]
    np.testing.assert_array_equal(np.array(first), np.array(again))


def test_default_gains_are_the_documented_ones() -> None:
    """α = 20 1/s, β = 0.01, γ = 20 1/s, λ = 20 1/s (c = 40 1/s), ξ compensated."""
    assert HybridConfig() == HybridConfig(
        alpha=20.0, beta=0.01, gamma=20.0, damping=20.0, compensate_friction=True
    )


def test_design_rate_and_config_validation() -> None:
    assert HybridConfig().design_rate == 40.0
    assert HybridConfig(damping=0.5).design_rate == 1.0
    assert HybridConfig(damping=5.0, gamma=30.0).design_rate == 10.0
    assert HybridConfig(damping=30.0, gamma=5.0).design_rate == 10.0
    assert HybridConfig(damping=0.0).design_rate == 0.0
    gains = HybridConfig(alpha=3.0, beta=0.2).gains
    assert (gains.alpha, gains.beta) == (3.0, 0.2)
    for field, value in (("alpha", 0.0), ("gamma", 0.0), ("beta", -1.0), ("damping", np.nan)):
        with pytest.raises(ValueError, match=field):
            HybridConfig(**{field: value})
    with pytest.raises(ValueError, match="valid parameters"):
        make_config("hybrid", {"lambda": 1.0})


def test_registry_builds_it(setting) -> None:
    context, _ = setting
    controller = make_controller("hybrid", context, {"damping": 4.0})
    assert isinstance(controller, HybridController) and controller.config.damping == 4.0
    assert controller.name == "hybrid"
