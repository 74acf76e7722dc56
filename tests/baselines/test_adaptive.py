"""The adaptive hybrid controller, eqs. (34)–(40): update law, Lyapunov function, bounds, figures.

Default-run tests take about 30 s; the PolishSphere comparisons with ``hybrid`` and the 60 s
boundedness run are marked ``slow`` (``pytest -m slow tests/baselines/test_adaptive.py -s``
prints the figures quoted in ``docs/adaptive.md``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the environments)
from ortho_gym.baselines import ControllerContext, ControlState, make_config, make_controller
from ortho_gym.baselines.adaptive import (
    AdaptiveConfig,
    AdaptiveController,
    default_typical_magnitudes,
    parameter_classes,
)
from ortho_gym.baselines.adaptive_kernels import pairwise_sum
from ortho_gym.baselines.hybrid import HybridController
from ortho_gym.reference.paths import PolylinePath

PLANAR = "OrthoGym/PlanarCircle-v2"
SPHERE = "OrthoGym/PolishSphere-v2"
#: Episode length of the PolishSphere comparisons (s): long enough for Θ̂ to settle.
SPHERE_DURATION = 20.0


# ---------------------------------------------------------------------------- helpers


@dataclass
class Episode:
    """Per-tick records of one episode (the env run at one tick per policy step)."""

    time: np.ndarray
    tangential_mm: np.ndarray
    force_error_n: np.ndarray
    delta_impulse: np.ndarray
    metrics: dict[str, object]
    ticks: list[dict[str, object]] = field(default_factory=list)

    def last_quarter(self) -> tuple[float, float]:
        """(RMS tangential error in mm, RMS force error in N) over t ≥ ¾ T."""
        mask = self.time >= 0.75 * self.time[-1]
        return (
            float(np.sqrt(np.mean(self.tangential_mm[mask] ** 2))),
            float(np.sqrt(np.mean(self.force_error_n[mask] ** 2))),
        )


def _make(env_id: str, controller: str, **kwargs: object) -> gym.Env:
    return gym.make(env_id, controller=controller, policy_rate=1000.0, randomize=False, **kwargs)


def _record(env: gym.Env) -> list[dict[str, object]]:
    """Wrap the controller's compute to log what it saw at every tick (V needs q_k, s_k, Θ̂_k)."""
    ctrl = env.unwrapped.controller
    theta_true = env.unwrapped.true_parameters
    log: list[dict[str, object]] = []
    compute = ctrl.compute

    def recording(state: ControlState, reference: object) -> np.ndarray:
        u = compute(state, reference)
        diag = ctrl.diagnostics()
        log.append(
            {
                "q": state.q.copy(),
                "s": ctrl.residual,
                "delta_impulse": diag["delta_impulse"],
                "parameter_term": ctrl.parameter_lyapunov(theta_true),
                "theta_hat": ctrl.parameter_estimate(),
                "time": state.time,
            }
        )
        return u

    ctrl.compute = recording
    return log


def _episode(env: gym.Env, seed: int = 0, log: list[dict[str, object]] | None = None) -> Episode:
    env.reset(seed=seed)
    if log is not None:
        log.clear()
    zero = np.zeros(env.action_space.shape)
    t, et, ef, d_f = [], [], [], []
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        t.append(info["time"])
        et.append(info["tangential_error_mm"])
        ef.append(info["force_error_N"])
        d_f.append(info["delta_impulse"])
        if terminated or truncated:
            break
    return Episode(
        np.array(t), np.array(et), np.array(ef), np.array(d_f), info["metrics"], list(log or [])
    )


def _lyapunov(env: gym.Env, ticks: list[dict[str, object]]) -> np.ndarray:
    """V of eq. (43), ½(sᵀHs + ΔΘᵀΓΔΘ + βΔF²), with the plant's true H and Θ."""
    plant = env.unwrapped.model.with_parameters(env.unwrapped.true_parameters)
    beta = env.unwrapped.controller.config.beta
    return np.array(
        [
            0.5 * float(r["s"] @ plant.mass_matrix(r["q"]) @ r["s"])  # type: ignore[operator]
            + 0.5 * beta * float(r["delta_impulse"]) ** 2  # type: ignore[arg-type]
            + float(r["parameter_term"])  # type: ignore[arg-type]
            for r in ticks
        ]
    )


@pytest.fixture(scope="module")
def planar_context() -> tuple[ControllerContext, object]:
    """The PlanarCircle context and reference (no simulation)."""
    env = gym.make(PLANAR, controller="adaptive")
    ctx = env.unwrapped.controller.context
    reference = env.unwrapped.reference
    env.close()
    return ctx, reference


def _state(tick: int, q: np.ndarray, dq: np.ndarray, force: float = 5.0) -> ControlState:
    return ControlState(tick=tick, time=tick * 1e-3, q=q, dq=dq, force=force, impulse=0.0)


# ---------------------------------------------------------------------------- config


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"alpha": 0.0}, "alpha"),
        ({"gamma": -1.0}, "gamma"),
        ({"damping": math.nan}, "damping"),
        ({"adaptation_rate": -1.0}, "adaptation_rate"),
        ({"adaptation_rate": math.inf}, "adaptation_rate"),
        ({"warmup_time": -0.1}, "warmup_time"),
        ({"max_deviation": 0.0}, "max_deviation"),
        ({"max_deviation": math.nan}, "max_deviation"),
        ({"typical_magnitudes": (1.0, 0.1, 0.01)}, "4 entries"),
        ({"typical_magnitudes": (1.0, 0.0, 0.01, 0.5)}, "first_moment"),
        ({"keep_estimate": 1}, "keep_estimate"),
        ({"torque_adaptation_rate": -1.0}, "torque_adaptation_rate"),
        ({"torque_adaptation_rate": math.nan}, "torque_adaptation_rate"),
        ({"torque_filter_rate": 0.0}, "torque_filter_rate"),
        ({"torque_regularizer": -1.0}, "torque_regularizer"),
    ],
)
def test_bad_config_values_raise(params: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        AdaptiveConfig(**params)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=match):
        make_config("adaptive", params)


def test_unknown_parameter_is_rejected_by_the_registry() -> None:
    with pytest.raises(ValueError, match="valid parameters"):
        make_config("adaptive", {"adaption_rate": 1.0})


def test_zero_class_needs_explicit_magnitudes() -> None:
    theta = np.zeros(22)
    theta[:20] = 1.0
    with pytest.raises(ValueError, match="damping"):
        default_typical_magnitudes(theta, 2)


# ---------------------------------------------------------------------------- the law


def test_registry_builds_it_from_the_nominal_model(planar_context) -> None:
    ctx, _ = planar_context
    ctrl = make_controller("adaptive", ctx, {"adaptation_rate": 2.0})
    assert isinstance(ctrl, AdaptiveController)
    np.testing.assert_array_equal(ctrl.parameter_estimate(), ctx.model.parameters())
    gain_inv = ctrl.adaptation_gain_inverse / ctrl.warmup
    classes = parameter_classes(ctx.model.n)
    mags = np.asarray(ctrl.typical_magnitudes)
    np.testing.assert_allclose(gain_inv, 2.0 * mags[classes] ** 2)
    np.testing.assert_allclose(ctrl.adaptation_gain * ctrl.adaptation_gain_inverse, 1.0)


def test_exact_estimate_gives_the_hybrid_torque(planar_context) -> None:
    """With Θ̂ = Θ₀, YΘ̂ − λH₀s is eq. (16)'s Hq̈_r + (C + B₀)q̇_r + g − λHs: same torque."""
    ctx, reference = planar_context
    adaptive = AdaptiveController(ctx)
    hybrid = HybridController(ctx)
    rng = np.random.default_rng(1)
    for k in (0, 500, 2000):
        ref = reference.point(k)
        state = _state(k, ref.q + rng.normal(0, 1e-3, 2), ref.dq + rng.normal(0, 1e-2, 2))
        adaptive.reset()
        adaptive.reset_learning()
        hybrid.reset()
        np.testing.assert_allclose(
            adaptive.compute(state, ref), hybrid.compute(state, ref), rtol=1e-10, atol=1e-10
        )


def test_update_is_explicit_euler_of_eq_39(planar_context) -> None:
    ctx, reference = planar_context
    ctrl = AdaptiveController(ctx, AdaptiveConfig(warmup_time=0.01))
    model = ctx.model
    ref = reference.point(300)
    state = _state(300, ref.q + 2e-3, ref.dq - 0.05)
    ctrl.compute(state, ref)
    s = ctrl.residual
    from ortho_gym.baselines.orthogonal import OrthogonalTerms

    dec, _ = OrthogonalTerms(model, ctx.tip_surface, ctx.time_step, ctrl.config.gains).evaluate(
        state, ref
    )
    y = model.regressor(state.q, state.dq, dec.nominal_velocity, dec.nominal_acceleration)
    expected = model.parameters() - ctx.time_step * ctrl.adaptation_gain_inverse * (y.T @ s)
    np.testing.assert_array_equal(ctrl.parameter_estimate(), model.parameters())  # Θ̂_k used
    ctrl.compute(_state(301, state.q, state.dq), reference.point(301))
    np.testing.assert_allclose(ctrl.parameter_estimate(), expected, rtol=1e-12, atol=1e-15)


def test_lyapunov_s_uses_the_estimated_inertia(planar_context) -> None:
    ctx, reference = planar_context
    ctrl = AdaptiveController(ctx, AdaptiveConfig(warmup_time=0.0, adaptation_rate=500.0))
    rng = np.random.default_rng(2)
    for k in range(1, 40):
        ref = reference.point(k)
        q = ref.q + rng.normal(0, 1e-2, 2)
        ctrl.compute(_state(k, q, rng.normal(0, 0.5, 2)), ref)
    theta = ctrl.parameter_estimate()
    assert not np.allclose(theta, ctx.model.parameters())
    s = ctrl.residual
    h_hat = ctx.model.with_parameters(theta).mass_matrix(q)
    expected = 0.5 * (s @ h_hat @ s + ctrl.config.beta * ctrl.diagnostics()["delta_impulse"] ** 2)
    assert ctrl.diagnostics()["lyapunov_s"] == pytest.approx(expected, rel=1e-10)


def test_null_space_is_never_moved_in_the_gamma_metric() -> None:
    """NᵀΓ(Θ̂ − Θ₀) = 0 for the structural null space N of Y, while Θ̂ − Θ₀ has plain
    null-space components (iiwa7: 70 inertial + 7 damping columns)."""
    env = gym.make(SPHERE, controller="adaptive", controller_params={"max_deviation": math.inf})
    ctrl = env.unwrapped.controller
    model = ctrl.context.model
    rng = np.random.default_rng(3)
    lo, hi = np.maximum(model.lower, -np.pi), np.minimum(model.upper, np.pi)
    stacked = np.vstack(
        [
            model.regressor(*(rng.uniform(lo, hi), *rng.uniform(-2, 2, (3, model.n))))
            for _ in range(40)
        ]
    )
    _, sv, vt = np.linalg.svd(stacked)
    rank = int(np.sum(sv > 1e-9 * sv[0]))
    assert rank < model.n_parameters  # rank-deficient
    null = vt[rank:].T
    reference = env.unwrapped.reference
    for k in range(1, 200):
        ref = reference.point(k)
        q = ref.q + rng.normal(0, 1e-2, model.n)
        ctrl.compute(_state(k, q, rng.normal(0, 0.3, model.n)), ref)
    ctrl.compute(_state(200, ref.q, ref.dq), reference.point(200))
    delta = ctrl.parameter_estimate() - ctrl.nominal_parameters
    full_gain = ctrl.adaptation_gain * ctrl.warmup  # Γ at the full rate
    weighted = null.T @ (full_gain * delta)
    assert np.linalg.norm(delta) > 1e-3
    assert np.linalg.norm(null.T @ delta) > 1e-3 * np.linalg.norm(delta)
    assert np.linalg.norm(weighted) < 1e-9 * np.linalg.norm(full_gain * delta)
    env.close()


def test_projection_bounds_the_estimate(planar_context) -> None:
    ctx, reference = planar_context
    ctrl = AdaptiveController(
        ctx, AdaptiveConfig(warmup_time=0.0, adaptation_rate=1e3, max_deviation=0.05)
    )
    rng = np.random.default_rng(4)
    for k in range(1, 300):
        ref = reference.point(k)
        ctrl.compute(_state(k, ref.q + rng.normal(0, 0.05, 2), rng.normal(0, 2.0, 2)), ref)
        assert ctrl.deviation() <= 0.05 * (1 + 1e-12)
    assert ctrl.diagnostics()["projections"] > 0


def test_reset_keeps_or_restores_the_estimate(planar_context) -> None:
    ctx, reference = planar_context
    theta0 = ctx.model.parameters()
    for keep in (True, False):
        ctrl = AdaptiveController(ctx, AdaptiveConfig(keep_estimate=keep, warmup_time=0.0))
        for k in range(1, 20):
            ref = reference.point(k)
            ctrl.compute(_state(k, ref.q + 1e-2, ref.dq + 0.1), ref)
        learnt = ctrl.parameter_estimate()
        assert not np.allclose(learnt, theta0)
        ctrl.reset()
        after = ctrl.parameter_estimate()
        if keep:
            assert np.linalg.norm(after - theta0) >= np.linalg.norm(learnt - theta0) * 0.99
            ctrl.reset_learning()
        np.testing.assert_array_equal(ctrl.parameter_estimate(), theta0)


def test_non_finite_state_does_not_poison_the_estimate(planar_context) -> None:
    ctx, reference = planar_context
    ctrl = AdaptiveController(ctx, AdaptiveConfig(warmup_time=0.0))
    ref = reference.point(10)
    ctrl.compute(_state(10, ref.q, np.array([np.nan, 0.0])), ref)
    ctrl.compute(_state(11, ref.q, ref.dq), reference.point(11))
    assert np.all(np.isfinite(ctrl.parameter_estimate()))


def test_frozen_damping_is_not_adapted(planar_context) -> None:
    ctx, reference = planar_context
    ctrl = AdaptiveController(ctx, AdaptiveConfig(adapt_damping=False, warmup_time=0.0))
    for k in range(1, 20):
        ref = reference.point(k)
        ctrl.compute(_state(k, ref.q + 1e-2, ref.dq + 0.1), ref)
    n = ctx.model.n
    np.testing.assert_array_equal(ctrl.parameter_estimate()[10 * n :], ctx.model.damping)
    assert np.all(np.isinf(ctrl.adaptation_gain[10 * n :]))
    assert math.isfinite(ctrl.parameter_lyapunov(ctx.model.parameters()))


def test_pairwise_sum_is_numpys_sum() -> None:
    """The compiled kernels' Σ is np.sum's pairwise summation, bit for bit (1-d and (n, p))."""
    rng = np.random.default_rng(3)
    for count in [*range(300), 539, 1000, 4099]:
        values = rng.normal(size=count) * 10.0 ** rng.uniform(-6, 6, count)
        assert pairwise_sum(values, 0, count) == np.sum(values)
    matrix = rng.normal(size=(7, 77)) * 10.0 ** rng.uniform(-6, 6, (7, 77))
    assert pairwise_sum(matrix.ravel(), 0, matrix.size) == np.sum(matrix)


class _PublicModel:
    """A DynamicsModel that is not a RobotModel: only its public methods are seen."""

    def __init__(self, model: object) -> None:
        self._inner = model

    def __getattr__(self, name: str) -> object:
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._inner, name)


@pytest.mark.parametrize(
    "params", [{}, {"adapt_damping": False, "max_deviation": 1e-4}, {"torque_adaptation_rate": 0}]
)
def test_any_dynamics_model_gives_the_same_values(planar_context, params) -> None:
    """Through the public regressor methods of another DynamicsModel the controller computes
    what the RobotModel fast path computes, bit for bit (torque, Θ̂ and diagnostics)."""
    ctx, reference = planar_context
    config = AdaptiveConfig(warmup_time=0.02, **params)
    fast = AdaptiveController(ctx, config)
    public = AdaptiveController(dataclasses.replace(ctx, model=_PublicModel(ctx.model)), config)
    assert fast._fast_regressors and not public._fast_regressors
    rng = np.random.default_rng(4)
    for k in [*range(60), 30, *range(31, 40)]:  # 30: a new episode without reset()
        ref = reference.point(k)
        state = _state(k, ref.q + rng.normal(0, 1e-2, 2), ref.dq + rng.normal(0, 0.1, 2))
        np.testing.assert_array_equal(fast.compute(state, ref), public.compute(state, ref))
        np.testing.assert_array_equal(fast.parameter_estimate(), public.parameter_estimate())
        assert fast.diagnostics() == public.diagnostics()
    assert (fast.diagnostics()["projections"] > 0) == ("max_deviation" in params)


# ---------------------------------------------------------------------------- closed loop


def test_lyapunov_function_is_non_increasing_on_planar_circle() -> None:
    """V of eq. (43) with the plant's true H and Θ (unknown 0.5 kg payload) never rises by
    more than discretisation, and s → 0; ΔF falls far below the hybrid controller's."""
    env = _make(PLANAR, "adaptive", payload_mass=0.5)
    log = _record(env)
    episode = _episode(env, log=log)
    assert episode.metrics["failure"] is None
    v = _lyapunov(env, episode.ticks)
    rises = np.diff(v)
    assert v[-1] < 0.01 * v[0]  # mostly the warm-up: Γ(t) = Γ/w(t) falls as w rises
    assert rises.max() <= 1e-5 * v[-1]
    # after the warm-up (Γ constant) it is the pure eq. (39) law: what V gains back on the
    # ticks where it rises is under 1 % of what it loses
    t = np.array([r["time"] for r in episode.ticks])
    late = np.diff(v[t >= env.unwrapped.controller.config.warmup_time])
    assert late[late > 0].sum() <= 0.01 * -late.sum()
    s = np.array([np.linalg.norm(r["s"]) for r in episode.ticks])
    tail = t >= t[-1] - 0.5
    assert s[tail].mean() < 0.01 * s.max()
    env.close()

    hybrid = _make(PLANAR, "hybrid", payload_mass=0.5)
    wrong = _episode(hybrid)
    hybrid.close()
    late = episode.time >= episode.time[-1] - 0.5
    late_hybrid = wrong.time >= wrong.time[-1] - 0.5
    assert (
        np.abs(episode.delta_impulse[late]).mean()
        < 0.25 * np.abs(wrong.delta_impulse[late_hybrid]).mean()
    )


def test_s_and_impulse_error_converge_on_a_held_point() -> None:
    """PlanarCircle with a 1 mm path (a nearly static configuration): s → 0 and ΔF → 0.

    With the composite torque term (v1) ΔF_φ is down to 1.3e-6 N·m·s at t = 4 s and 3.9e-7 at
    the end; eq. (39) alone (r_τ = 0) took it from 0.171 to 4.8e-4 only, falling 2.2× per
    second (docs/adaptive.md)."""
    env = _make(
        PLANAR,
        "adaptive",
        payload_mass=0.5,
        duration=8.0,
        path=PolylinePath(points=((-0.0005, 0.0), (0.0005, 0.0))),
    )
    log = _record(env)
    episode = _episode(env, log=log)
    assert episode.metrics["failure"] is None
    t = np.array([r["time"] for r in episode.ticks])
    s = np.array([np.linalg.norm(r["s"]) for r in episode.ticks])
    d_f = np.abs([r["delta_impulse"] for r in episode.ticks])
    end = t >= t[-1] - 0.1
    assert s[end].max() < 0.01 * s.max()
    assert d_f[end].max() < 0.01 * d_f.max()
    mid = (t >= 3.9) & (t <= 4.0)
    print(f"\nΔF peak {d_f.max():.3g}, at 4 s {d_f[mid].max():.3g}, end {d_f[end].max():.3g}")
    assert d_f[mid].max() < 3e-5 * d_f.max()  # converged by mid-episode (7.4e-6 measured)
    assert d_f[end].max() < d_f[mid].max()
    env.close()


def test_iiwa_with_unknown_payload_is_stable_at_1khz() -> None:
    """iiwa7 (wrist H₇₇ ≈ 1e-3 kg·m²) at 1 kHz without knowing H or the 1.5 kg payload."""
    env = gym.make(SPHERE, controller="adaptive", payload_mass=1.5, duration=3.0)
    env.reset(seed=0)
    zero = np.zeros(7)
    first = None
    while True:
        *_, terminated, truncated, info = env.step(zero)
        first = first if first is not None else info["parameter_error"]
        if terminated or truncated:
            break
    assert info["metrics"]["failure"] is None
    for key in ("lyapunov_s", "residual_norm", "parameter_deviation", "parameter_error"):
        assert math.isfinite(info[key])
    # Measured: ‖ΔΘ‖ 1.501 → 1.064 over 3 s (ratio 0.709); residual 3.0e-4.
    assert info["parameter_error"] < 0.8 * first
    assert info["residual_norm"] < 1e-3
    env.close()


def test_under_a_payload_improves_on_hybrid_with_the_wrong_model() -> None:
    """Reduced form of the 20 s acceptance run below: one default 8 s PolishSphere episode.

    Last quarter under the unknown 1.5 kg payload, measured: adaptive 0.0212 mm / 0.00567 N,
    hybrid (same wrong model) 5.26 mm / 0.0687 N (248× and 12× worse).
    """
    out = {}
    for name in ("hybrid", "adaptive"):
        env = _make(SPHERE, name, duration=8.0, payload_mass=1.5)
        episode = _episode(env)
        env.close()
        assert episode.metrics["failure"] is None, name
        out[name] = episode.last_quarter()
    assert out["adaptive"][0] < 3 * 0.0212
    assert out["adaptive"][1] < 3 * 0.00567
    assert out["hybrid"][0] > (248 / 3) * out["adaptive"][0]
    assert out["hybrid"][1] > (12 / 3) * out["adaptive"][1]


# ---------------------------------------------------------------------------- slow: figures


@pytest.fixture(scope="module")
def hybrid_unperturbed() -> tuple[float, float]:
    env = _make(SPHERE, "hybrid", duration=SPHERE_DURATION)
    figures = _episode(env).last_quarter()
    env.close()
    print(f"\nhybrid, exact model: last-quarter RMS {figures[0]:.4f} mm, {figures[1]:.5f} N")
    return figures


@pytest.mark.slow
@pytest.mark.parametrize("mismatch", [{"payload_mass": 1.5}, {"inertia_scale": 1.3}])
def test_polish_sphere_last_quarter_against_hybrid(
    hybrid_unperturbed: tuple[float, float], mismatch: dict[str, float]
) -> None:
    """Last quarter of a 20 s episode: adaptive ≤ 2× hybrid on the exact model and ≥ 3×
    better than hybrid with the same wrong model."""
    out = {}
    for name in ("hybrid", "adaptive"):
        env = _make(SPHERE, name, duration=SPHERE_DURATION, **mismatch)
        episode = _episode(env)
        env.close()
        assert episode.metrics["failure"] is None
        out[name] = episode.last_quarter()
        print(
            f"{name} with {mismatch}: last-quarter RMS {out[name][0]:.4f} mm, {out[name][1]:.5f} N"
        )
    for i in (0, 1):
        assert out["adaptive"][i] <= 2.0 * hybrid_unperturbed[i]
        assert out["adaptive"][i] * 3.0 <= out["hybrid"][i]


@pytest.mark.slow
def test_estimate_stays_bounded_over_60_s() -> None:
    env = _make(SPHERE, "adaptive", duration=60.0, payload_mass=1.5)
    log = _record(env)
    episode = _episode(env, log=log)
    assert episode.metrics["failure"] is None
    ctrl = env.unwrapped.controller
    t = np.array([r["time"] for r in episode.ticks])
    theta = np.array([r["theta_hat"] for r in episode.ticks])
    scale = np.asarray(ctrl.typical_magnitudes)[parameter_classes(7)]
    dev = np.linalg.norm((theta - ctrl.nominal_parameters) / scale, axis=1)
    quarters = [dev[(t >= a) & (t < a + 15.0)].max() for a in (0.0, 15.0, 30.0, 45.0)]
    print(f"\ndeviation ‖(Θ̂ − Θ₀)/θ_c‖ max per 15 s: {np.round(quarters, 4)}")
    print(f"max |Θ̂_j| {np.abs(theta).max():.3f}, projections {ctrl.diagnostics()['projections']}")
    assert ctrl.diagnostics()["projections"] == 0  # bounded without touching the ball
    assert max(quarters[1:]) <= 1.2 * quarters[0] + 0.05
    assert quarters[3] <= quarters[2] + 0.05
    env.close()
