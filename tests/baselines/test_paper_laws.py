"""The paper's own laws: hybrid_paper (eq. 16), adaptive_paper (eqs. 35, 39), ilc_paper (46–49).

Each torque is checked term by term against the equation written out here by hand (J_φ, Q,
their derivatives, q̇_r, q̈_r from the surface and the tip kinematics, not from
``ortho_gym.constraint``), at random states on the planar arm and on the iiwa; the adaptation
rate against −Γ⁻¹Yᵀs; the learning memories after a trial against eqs. (46)–(47). The default
run takes about 20 s.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the environments)
from ortho_gym.baselines import (
    ControllerContext,
    ControlState,
    controller_entry,
    make_config,
    make_controller,
)
from ortho_gym.baselines.adaptive import default_typical_magnitudes, parameter_classes
from ortho_gym.baselines.adaptive_paper import AdaptivePaperConfig, AdaptivePaperController
from ortho_gym.baselines.hybrid import HybridConfig, HybridController
from ortho_gym.baselines.hybrid_paper import HybridPaperConfig, HybridPaperController
from ortho_gym.baselines.ilc_paper import PaperLearningConfig, PaperLearningController

PLANAR = "OrthoGym/PlanarCircle-v2"
SPHERE = "OrthoGym/PolishSphere-v2"
PAPER_LAWS = ("hybrid_paper", "adaptive_paper", "ilc_paper")
TIP_FRICTION = 3.0  # ξ (N·s/m), non-zero so that the ξJ_xᵀJ_x q̇_r term is checked


# ---------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module", params=[PLANAR, SPHERE])
def task(request: pytest.FixtureRequest) -> tuple[ControllerContext, object]:
    """The context (with ξ ≠ 0) and the reference of a registered task (no simulation)."""
    env = gym.make(request.param, controller="hybrid_paper")
    base = env.unwrapped.controller.context
    reference = env.unwrapped.reference
    env.close()
    ctx = ControllerContext(
        model=base.model,
        surface=base.surface,
        time_step=base.time_step,
        n_ticks=base.n_ticks,
        tip_friction=TIP_FRICTION,
        task_id=base.task_id,
    )
    return ctx, reference


def _state(tick: int, q: np.ndarray, dq: np.ndarray, force: float) -> ControlState:
    return ControlState(tick=tick, time=tick * 1e-3, q=q, dq=dq, force=force, impulse=0.0)


def _random_state(rng: np.random.Generator, tick: int, ref: object) -> ControlState:
    n = ref.q.shape[0]  # type: ignore[attr-defined]
    return _state(
        tick,
        ref.q + rng.normal(0.0, 2e-3, n),  # type: ignore[attr-defined]
        ref.dq + rng.normal(0.0, 5e-2, n),  # type: ignore[attr-defined]
        float(rng.uniform(2.0, 15.0)),
    )


def _by_hand(ctx: ControllerContext, state: ControlState, ref: object, alpha: float, beta: float):
    """J_φ, ν, Q, q̇_r, q̈_r, s, ΔF, f_φ of eqs. (2), (9), (11), (14) written out.

    The controller integrates F itself from its first tick, so at a first call ΔF = −F_φ,d.
    """
    model = ctx.model
    kin = model.tip_kinematics(state.q, state.dq)
    surface = ctx.tip_surface
    grad, hess = surface.grad(kin.position), surface.hess(kin.position)
    jx, jx_dot = kin.jacobian, kin.jacobian_dot
    a = jx.T @ grad
    nu = float(np.linalg.norm(a))
    j_phi = a / nu
    a_dot = jx_dot.T @ grad + jx.T @ (hess @ (jx @ state.dq))
    j_phi_dot = (a_dot - j_phi * (j_phi @ a_dot)) / nu
    n = state.q.shape[0]
    proj = np.eye(n) - np.outer(j_phi, j_phi)
    proj_dot = -(np.outer(j_phi_dot, j_phi) + np.outer(j_phi, j_phi_dot))
    delta_q = state.q - ref.q
    delta_dq = state.dq - ref.dq
    f_phi = nu * state.force
    delta_f = f_phi - ref.joint_force
    delta_impulse = 0.0 - ref.joint_impulse
    dq_r = proj @ (ref.dq - alpha * delta_q) + beta * delta_impulse * j_phi
    ddq_r = (
        proj_dot @ (ref.dq - alpha * delta_q)
        + proj @ (ref.ddq - alpha * delta_dq)
        + beta * (delta_impulse * j_phi_dot + delta_f * j_phi)
    )
    return {
        "j_phi": j_phi,
        "jx": jx,
        "proj": proj,
        "dq_r": dq_r,
        "ddq_r": ddq_r,
        "s": state.dq - dq_r,
        "delta_q": delta_q,
        "delta_dq": delta_dq,
        "delta_impulse": delta_impulse,
        "delta_f": delta_f,
    }


def _eq16(model: object, ctx: ControllerContext, state: ControlState, ref: object, t: dict,
          gamma: float) -> np.ndarray:  # fmt: skip
    """u = H q̈_r + {B₀ + C + ξJ_xᵀJ_x} q̇_r + g − J_φᵀ(f_d − γΔF), eq. (16), for ``model``."""
    h = model.mass_matrix(state.q)
    c = model.coriolis_matrix(state.q, state.dq)
    b0 = np.diag(model.damping)
    jx = t["jx"]
    return (
        h @ t["ddq_r"]
        + (b0 + c + ctx.tip_friction * jx.T @ jx) @ t["dq_r"]
        + model.gravity(state.q)
        - t["j_phi"] * (ref.joint_force - gamma * t["delta_impulse"])
    )


# ---------------------------------------------------------------------------- hybrid_paper


def test_hybrid_paper_is_eq_16_term_by_term(task) -> None:
    ctx, reference = task
    cfg = HybridPaperConfig(alpha=15.0, beta=0.02, gamma=7.0)
    ctrl = HybridPaperController(ctx, cfg)
    rng = np.random.default_rng(0)
    for k in rng.integers(1, reference.n_ticks - 1, size=6):
        ref = reference.point(int(k))
        state = _random_state(rng, int(k), ref)
        ctrl.reset()
        u = ctrl.compute(state, ref)
        t = _by_hand(ctx, state, ref, cfg.alpha, cfg.beta)
        np.testing.assert_allclose(u, _eq16(ctx.model, ctx, state, ref, t, cfg.gamma),
                                   rtol=1e-9, atol=1e-9)  # fmt: skip
        s, h = t["s"], ctx.model.mass_matrix(state.q)
        v = 0.5 * (s @ h @ s + cfg.beta * t["delta_impulse"] ** 2)
        assert ctrl.diagnostics()["lyapunov"] == pytest.approx(v, rel=1e-9)


def test_hybrid_paper_is_the_extended_law_at_zero_damping(task) -> None:
    ctx, reference = task
    paper = HybridPaperController(ctx)
    extended = HybridController(ctx, HybridConfig(damping=0.0))
    rng = np.random.default_rng(1)
    for k in (0, 700, 1900):
        ref = reference.point(k)
        state = _random_state(rng, k, ref)
        paper.reset()
        extended.reset()
        np.testing.assert_allclose(
            paper.compute(state, ref), extended.compute(state, ref), rtol=1e-12, atol=1e-10
        )


# ---------------------------------------------------------------------------- adaptive_paper


def test_adaptive_paper_is_eq_35_and_its_rate_is_eq_39(task) -> None:
    ctx, reference = task
    cfg = AdaptivePaperConfig(alpha=12.0, beta=0.015, gamma=9.0, rho=20.0)
    ctrl = AdaptivePaperController(ctx, cfg)
    model = ctx.model
    theta0 = model.parameters()
    classes = parameter_classes(model.n)
    mags = np.asarray(default_typical_magnitudes(theta0, model.n))
    gain_inv = cfg.rho * mags[classes] ** 2
    np.testing.assert_allclose(ctrl.adaptation_gain_inverse, gain_inv, rtol=1e-15)
    rng = np.random.default_rng(2)
    ctrl.reset()
    theta = theta0.copy()
    for k in (50, 900, 1700):
        ref = reference.point(k)
        # tick 0: the controller's impulse integral starts afresh (ΔF = −F_φ,d of tick k),
        # while Θ̂ keeps the updates of the calls before
        state = _random_state(rng, 0, ref)
        t = _by_hand(ctx, state, ref, cfg.alpha, cfg.beta)
        u = ctrl.compute(state, ref)
        estimated = model.with_parameters(theta)
        # Y(q, q̇, q̇_r, q̈_r)Θ̂ = Ĥq̈_r + (B̂₀ + Ĉ)q̇_r + ĝ, eq. (34), with Θ̂ the current estimate
        expected = _eq16(estimated, ctx, state, ref, t, cfg.gamma)
        np.testing.assert_allclose(u, expected, rtol=1e-8, atol=1e-8)
        y = model.regressor(state.q, state.dq, t["dq_r"], t["ddq_r"])
        rate = (ctrl.parameter_estimate() - theta) / ctx.time_step
        np.testing.assert_allclose(rate, -gain_inv * (y.T @ t["s"]), rtol=1e-7, atol=1e-9)
        theta = ctrl.parameter_estimate()
    assert not np.allclose(theta, theta0)
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.parameter_estimate(), theta0)  # Θ̂(0) = Θ₀ per episode


def test_adaptive_paper_with_zero_rate_is_eq_16_with_the_nominal_model(task) -> None:
    ctx, reference = task
    adaptive = AdaptivePaperController(ctx, AdaptivePaperConfig(rho=0.0))
    hybrid = HybridPaperController(ctx)
    rng = np.random.default_rng(3)
    for k in range(40, 60):
        ref = reference.point(k)
        state = _random_state(rng, k, ref)
        np.testing.assert_allclose(
            adaptive.compute(state, ref), hybrid.compute(state, ref), rtol=1e-9, atol=1e-9
        )
    np.testing.assert_array_equal(adaptive.parameter_estimate(), ctx.model.parameters())


# ---------------------------------------------------------------------------- ilc_paper


def test_ilc_paper_torque_is_eq_49_and_memories_follow_eqs_46_47(task, tmp_path) -> None:
    ctx, reference = task
    cfg = PaperLearningConfig(a=900.0, b1=60.0, phi=45.0, psi=0.3, initial_torque="static")
    ctrl = PaperLearningController(ctx, cfg)
    model = ctx.model
    s_mat = model.mass_matrix(model.home)
    big_a, big_b1, big_phi = cfg.a * s_mat, cfg.b1 * s_mat, cfg.phi * s_mat
    rng = np.random.default_rng(4)
    m = 25  # a short trial: ticks 0 … m−1 recorded, as when an episode ends early
    states = [_random_state(rng, k, reference.point(k)) for k in range(m)]
    u0, y, df = [], [], []
    for k, state in enumerate(states):
        ref = reference.point(k)
        t = _by_hand(ctx, state, ref, 1.0, 0.0)
        jac_d = model.tip_jacobian(ref.q)
        u0.append(model.gravity(ref.q) - jac_d.T @ ref.normal * ref.force)  # static u₀
        v = ctrl.compute(state, ref)
        expected = u0[-1] - big_a @ t["delta_q"] - big_b1 @ state.dq  # σ₀ = 0
        np.testing.assert_allclose(v, expected, rtol=1e-10, atol=1e-10)
        y.append(t["proj"] @ t["delta_dq"])
        df.append(t["delta_f"])
    ctrl.end_episode()
    assert ctrl.trial == 1
    u1 = ctrl.torque_memory
    np.testing.assert_allclose(
        u1[:m], np.array(u0) - np.array(y) @ big_phi.T, rtol=1e-10, atol=1e-10
    )  # fmt: skip  (eq. 46)
    np.testing.assert_allclose(ctrl.force_memory[:m], cfg.psi * np.array(df), rtol=1e-12)  # (47)
    assert not u1[m:].any() and not ctrl.force_memory[m:].any()  # unrecorded ticks untouched
    ctrl.end_episode()  # a second call without a new trial changes nothing
    assert ctrl.trial == 1
    np.testing.assert_array_equal(ctrl.torque_memory, u1)
    # trial 1: v = u₁ − AΔq − B₁q̇ + J_φᵀ(q)σ₁, σ along the measured normal (eq. 49)
    k = 7
    ref = reference.point(k)
    state = _random_state(rng, k, ref)
    t = _by_hand(ctx, state, ref, 1.0, 0.0)
    expected = u1[k] - big_a @ t["delta_q"] - big_b1 @ state.dq + t["j_phi"] * ctrl.force_memory[k]
    np.testing.assert_allclose(ctrl.compute(state, ref), expected, rtol=1e-10, atol=1e-10)
    # save / load round trip, and a memory of other gains is refused
    path = tmp_path / "memory.npz"
    ctrl.save(path)
    other = PaperLearningController(ctx, cfg)
    other.load(path)
    assert other.trial == 1
    np.testing.assert_array_equal(other.torque_memory, u1)
    np.testing.assert_array_equal(other.force_memory, ctrl.force_memory)
    with pytest.raises(ValueError, match="other PaperLearningConfig settings"):
        PaperLearningController(ctx, PaperLearningConfig(psi=0.7)).load(path)
    ctrl.reset_learning()
    assert ctrl.trial == 0 and not ctrl.torque_memory.any() and not ctrl.force_memory.any()


def test_ilc_paper_memory_file_resumes_learning(task, tmp_path) -> None:
    ctx, reference = task
    path = tmp_path / "sub" / "memory.npz"
    cfg = PaperLearningConfig(memory_file=str(path))
    first = PaperLearningController(ctx, cfg)
    rng = np.random.default_rng(5)
    for k in range(10):
        ref = reference.point(k)
        first.compute(_random_state(rng, k, ref), ref)
    first.end_episode()
    assert path.exists() and not list(path.parent.glob(".*.tmp"))  # written atomically
    resumed = PaperLearningController(ctx, cfg)  # loads the file at construction
    assert resumed.trial == 1
    np.testing.assert_array_equal(resumed.torque_memory, first.torque_memory)
    np.testing.assert_array_equal(resumed.force_memory, first.force_memory)


@pytest.mark.parametrize("kind", ["gravity", "zero"])
def test_ilc_paper_initial_torque_choices(task, kind: str) -> None:
    ctx, reference = task
    ctrl = PaperLearningController(ctx, PaperLearningConfig(initial_torque=kind))
    ref = reference.point(300)
    expected = ctx.model.gravity(ref.q) if kind == "gravity" else np.zeros(ctx.model.n)
    np.testing.assert_allclose(ctrl.initial_torque(ref), expected, rtol=1e-15, atol=0)


def test_memory_of_another_law_is_refused(tmp_path) -> None:
    env = gym.make(PLANAR, controller="ilc", duration=0.5)
    try:
        env.unwrapped.controller.save(tmp_path / "ilc.npz")
        ctx = env.unwrapped.controller.context
    finally:
        env.close()
    with pytest.raises(ValueError, match="not an ilc_paper memory"):
        PaperLearningController(ctx).load(tmp_path / "ilc.npz")


# ---------------------------------------------------------------------------- registry, config


def test_registry_family_and_learning_flag() -> None:
    for name in PAPER_LAWS:
        entry = controller_entry(name)
        assert entry.family == "orthogonalization (paper)"
        assert entry.learns_across_episodes == (name == "ilc_paper")
    assert controller_entry("ilc").learns_across_episodes


@pytest.mark.parametrize(
    ("name", "params", "match"),
    [
        ("hybrid_paper", {"alpha": 0.0}, "alpha"),
        ("hybrid_paper", {"beta": -1.0}, "beta"),
        ("hybrid_paper", {"gamma": math.nan}, "gamma"),
        ("hybrid_paper", {"damping": 1.0}, "valid parameters"),
        ("adaptive_paper", {"rho": -1.0}, "rho"),
        ("adaptive_paper", {"rho": math.inf}, "rho"),
        ("adaptive_paper", {"typical_magnitudes": (1.0, 0.1)}, "4 entries"),
        ("adaptive_paper", {"typical_magnitudes": (1.0, 0.1, 0.0, 0.5)}, "inertia"),
        ("adaptive_paper", {"adapt_damping": 1}, "adapt_damping"),
        ("adaptive_paper", {"warmup_time": 1.0}, "valid parameters"),
        ("ilc_paper", {"a": 0.0}, "a must be > 0"),
        ("ilc_paper", {"phi": -1.0}, "phi"),
        ("ilc_paper", {"psi": math.nan}, "psi"),
        ("ilc_paper", {"initial_torque": "hover"}, "initial_torque"),
        ("ilc_paper", {"shaping": "none"}, "shaping"),
        ("ilc_paper", {"memory_file": 3}, "memory_file"),
        ("ilc_paper", {"filter_cutoff": 10.0}, "valid parameters"),
    ],
)
def test_bad_config_raises_naming_the_field(name: str, params: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_config(name, params)


def test_bad_params_raise_at_make_time() -> None:
    with pytest.raises(ValueError, match="rho"):
        gym.make(PLANAR, controller="adaptive_paper", controller_params={"rho": -2.0})


def test_registry_builds_the_classes(task) -> None:
    ctx, _ = task
    assert isinstance(make_controller("hybrid_paper", ctx), HybridPaperController)
    assert isinstance(make_controller("adaptive_paper", ctx, {"rho": 5.0}), AdaptivePaperController)
    ilc = make_controller("ilc_paper", ctx, PaperLearningConfig(psi=0.2))
    assert isinstance(ilc, PaperLearningController) and ilc.config.psi == 0.2


# ---------------------------------------------------------------------------- through gym.make


@pytest.mark.parametrize("name", PAPER_LAWS)
def test_runs_through_gym_make_on_planar_circle(name: str) -> None:
    env = gym.make(PLANAR, controller=name, duration=1.0)
    try:
        trials = []
        for _ in range(2 if name == "ilc_paper" else 1):
            _, info = env.reset(seed=0)
            zero = np.zeros(env.action_space.shape)
            while True:
                _, reward, terminated, truncated, info = env.step(zero)
                assert np.isfinite(reward)
                if terminated or truncated:
                    break
            assert info["metrics"]["failure"] is None
            assert np.isfinite(info["metrics"]["rms_tangential_error_mm"])
            trials.append(info["trial"])
        assert trials == ([0, 1] if name == "ilc_paper" else [0])
    finally:
        env.close()


# ---------------------------------------------------------------------------- the paper's claims
# Figures of docs/paper_laws.md (``python -m ortho_gym.paper_laws``); limits within 3× of them.


def test_hybrid_paper_decays_at_least_at_the_b0_bound_on_planar_circle() -> None:
    from ortho_gym.paper_laws import PLANAR as TASK
    from ortho_gym.paper_laws import hybrid_convergence

    r = hybrid_convergence(TASK)
    assert r.paper.metrics["failure"] is None
    assert r.bound == pytest.approx(1.695, rel=1e-3)  # 2·0.5 / 0.590
    assert r.rate >= r.bound  # eq. (20) with c the bound; measured 7.82 1/s
    assert 7.82 / 3 < r.rate < 7.82 * 3
    assert r.paper.tangential_mm[-1] < 0.1  # measured 0.032 mm, from 0.81 mm
    assert r.extended_rate > 2 * r.rate  # −λHs: measured 29.4 against 7.82 1/s


@pytest.mark.slow
def test_adaptive_paper_converges_under_the_payload_given_20_s() -> None:
    from ortho_gym.paper_laws import SPHERE as TASK
    from ortho_gym.paper_laws import run_trace

    trace = run_trace(TASK, "adaptive_paper", params={"rho": 50.0}, payload_mass=1.5,
                      randomize=False, duration=20.0)  # fmt: skip
    assert trace.metrics["failure"] is None
    rms_t, rms_f = trace.last_quarter()
    assert rms_t < 3 * 0.0194 and rms_f < 3 * 0.0088  # measured 0.0194 mm, 0.0088 N


@pytest.mark.slow
def test_ilc_paper_learns_then_its_high_frequencies_grow() -> None:
    from ortho_gym.paper_laws import PLANAR as TASK
    from ortho_gym.paper_laws import band_growth, ilc_trials

    r = ilc_trials(TASK, 45, {"phi": 360.0})
    assert all(f is None for f in r.failures)
    best = float(np.min(r.rms_tangential_mm))
    assert best < 3 * 0.0589 and r.rms_tangential_mm[0] > 10 * best  # 2.44 → 0.0589 mm
    low, high = band_growth(r, (0, 27), ((0.0, 1.0), (100.0, 500.0)))
    assert low < 1.0 and high > 1.02  # measured 0.97 and 1.06 per trial


def test_a_corrupted_paper_memory_file_is_named(tmp_path) -> None:
    env = gym.make(PLANAR, controller="ilc_paper", duration=0.5)
    try:
        ctx = env.unwrapped.controller.context
    finally:
        env.close()
    broken = tmp_path / "memory.npz"
    broken.write_bytes(b"PK\x03\x04 truncated")  # a zip header and nothing else
    with pytest.raises(ValueError, match=r"cannot read an ilc_paper memory from .*memory\.npz"):
        PaperLearningController(ctx).load(broken)
