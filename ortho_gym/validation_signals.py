"""Per-tick state of one episode and the closed-loop quantities the refutable checks need.

:func:`record_states` runs one episode through the package's runner at one tick per policy
step and keeps, at every tick k, the state the controller saw: q, q̇, the reference (q_d, q̇_d,
the joint-space desired force f_φ,d), the tip velocity ẋ of the simulator, the true normal
contact force f_tip, the torque applied over the tick k → k+1 and the controller's ΔF. The
other functions compute from it what eqs. (4)–(7), (9), (26) and Theorem 1 speak of:

* :func:`joint_errors`: ‖Δq‖ over all n joints and its part in the null space of J_x;
* :func:`eq26_prediction`: the Δf that eq. (26) predicts from s, ΔF and the model;
* :func:`energy_balance`: the per-tick energy balance of eq. (4);
* :func:`normal_lipschitz`: c₀ and c₁ = sup‖q̇_d‖ of Theorem 1 (Appendix A).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ortho_gym import evaluation as runner
from ortho_gym.constraint import normal_row, tangent_projector
from ortho_gym.robot.model import RobotModel
from ortho_gym.surfaces import Surface


@dataclass(frozen=True)
class StateTrace:
    """One episode, one row per tick k (the state before the step k → k+1).

    time (s); q, dq, q_d, dq_d (rad, rad/s), shape (N, n); joint_force_d: f_φ,d (N·m);
    force_tip: true normal contact force at tick k (N); tip_velocity: ẋ (m/s), (N, 3);
    torque: the torque applied over k → k+1 (N·m); delta_impulse: the controller's ΔF
    at tick k (N·m·s, NaN if it reports none); tangential_mm: tangential tip error.
    model, surface: the controller's model and tip surface (exact here: ``randomize=False``
    or a joint offset only); time_step Δt (s); tip_friction ξ (N·s/m).
    """

    controller: str
    time: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_d: np.ndarray
    dq_d: np.ndarray
    joint_force_d: np.ndarray
    force_tip: np.ndarray
    tip_velocity: np.ndarray
    torque: np.ndarray
    delta_impulse: np.ndarray
    tangential_mm: np.ndarray
    metrics: dict[str, Any]
    model: RobotModel
    surface: Surface
    time_step: float
    tip_friction: float


def record_states(
    env_id: str,
    controller: str,
    params: Mapping[str, object] | None = None,
    *,
    seed: int = 0,
    duration: float = 2.0,
    initial_joint_noise: float = 0.0,
) -> StateTrace:
    """One episode of ``controller`` (zero residual), every tick recorded (see StateTrace).

    ``initial_joint_noise`` > 0 starts from Δq(0) = Q(q_d(0))ε, ε ~ N(0, σ²I) (``randomize``
    then only draws that offset: no other perturbation is on by default).
    """
    import gymnasium as gym

    import ortho_gym  # noqa: F401  (registers the ids)

    env = gym.make(
        env_id,
        controller=controller,
        controller_params=dict(params or {}),
        policy_rate=1000.0,
        duration=duration,
        randomize=initial_joint_noise > 0,
        initial_joint_noise=initial_joint_noise,
    )
    inner = runner.contact_env(env)
    rows: dict[str, list[np.ndarray]] = {k: [] for k in ("q", "dq", "q_d", "dq_d", "fd", "v")}
    torques: list[np.ndarray] = []

    def observe(obs: np.ndarray) -> np.ndarray:
        """The zero action; keeps the state of the tick the step starts from."""
        q, dq = inner.joint_state()
        point = inner.reference_point()
        rows["q"].append(q)
        rows["dq"].append(dq)
        rows["q_d"].append(np.array(point.q, dtype=float))
        rows["dq_d"].append(np.array(point.dq, dtype=float))
        rows["fd"].append(np.array(point.joint_force, dtype=float))
        rows["v"].append(np.asarray(inner.world.tip_velocity(), dtype=float))
        if len(rows["q"]) > 1:
            torques.append(inner.last_torque)
        return np.zeros(env.action_space.shape, dtype=np.float32)

    try:
        run = runner.run_episode(
            env,
            observe,
            seed=seed,
            record=("time", "force_true_N", "delta_impulse", "tangential_error_mm"),
        )
        torques.append(inner.last_torque)
        ctx = inner.controller.context
        model, surface, dt, xi = ctx.model, ctx.tip_surface, float(ctx.time_step), 0.0
        xi = float(ctx.tip_friction)
    finally:
        env.close()
    n_rows = len(rows["q"])  # one per step; the recorded series have one more (the last step)
    rec = run.recorded
    # The controller's diagnostics of a step were computed at the state the step started from.
    impulse = rec["delta_impulse"][1 : n_rows + 1]
    return StateTrace(
        controller=controller,
        time=rec["time"][:n_rows],
        q=np.asarray(rows["q"]),
        dq=np.asarray(rows["dq"]),
        q_d=np.asarray(rows["q_d"]),
        dq_d=np.asarray(rows["dq_d"]),
        joint_force_d=np.asarray(rows["fd"]).reshape(n_rows),
        force_tip=rec["force_true_N"][:n_rows],
        tip_velocity=np.asarray(rows["v"]),
        torque=np.asarray(torques),
        delta_impulse=impulse,
        tangential_mm=rec["tangential_error_mm"][:n_rows],
        metrics=dict(run.metrics),
        model=model,
        surface=surface,
        time_step=dt,
        tip_friction=xi,
    )


# ---------------------------------------------------------------------------- joint space


@dataclass(frozen=True)
class JointErrors:
    """‖Δq‖ (rad) over all n joints, and ‖P_N Δq‖ its part in the null space of J_x (rad)."""

    total: np.ndarray
    null_space: np.ndarray


def joint_errors(trace: StateTrace) -> JointErrors:
    """‖q − q_d‖ and ‖(I − J_x⁺J_x)(q − q_d)‖ at every tick (J_x at q_d; zero if n ≤ 3)."""
    dq_err = trace.q - trace.q_d
    total = np.linalg.norm(dq_err, axis=1)
    null = np.zeros_like(total)
    if trace.q.shape[1] > 3:
        for k in range(len(total)):
            jac = trace.model.tip_jacobian(trace.q_d[k])
            proj = np.eye(jac.shape[1]) - np.linalg.pinv(jac) @ jac
            null[k] = float(np.linalg.norm(proj @ dq_err[k]))
    return JointErrors(total, null)


# ---------------------------------------------------------------------------- eq. (26)


@dataclass(frozen=True)
class ForcePrediction:
    """Measured Δf against eq. (26), joint space (N·m), at ticks 1 … N−2.

    measured: Δf = ν(q) f_tip − f_φ,d. predicted: eq. (26) from s, ΔF, H, G, J̇_φ.
    compliance: the term eq. (26) drops because the contact is compliant,
    d(J_φq̇)/dt / (β + J_φH⁻¹J_φᵀ) (J_φq̇ = 0 on the paper's rigid constraint).
    """

    time: np.ndarray
    measured: np.ndarray
    predicted: np.ndarray
    compliance: np.ndarray


def eq26_prediction(
    trace: StateTrace, alpha: float, beta: float, gamma: float, damping: float = 0.0
) -> ForcePrediction:
    """Δf of eq. (26): (β + m)Δf = (J_φH⁻¹G − J̇_φ)s − γ m ΔF, m = J_φH⁻¹J_φᵀ.

    s = q̇ − q̇_r, q̇_r = Q(q̇_d − αΔq) + βJ_φᵀΔF (eq. 9); G = B₀ + C(q, q̇) + ξJ_xᵀJ_x
    (eq. 24), plus λH for the extended law's −λHs (``damping`` = λ). J̇_φ by central
    differences along the trajectory. The closed loop (17) with J_φs = J_φq̇ − βΔF gives
    exactly (β + m)Δf = (J_φH⁻¹G − J̇_φ)s − γmΔF + d(J_φq̇)/dt: ``compliance`` is the last
    term, which the paper's rigid constraint sets to zero.
    """
    model, n_ticks = trace.model, len(trace.time)
    normals = np.zeros_like(trace.q)
    nu = np.zeros(n_ticks)
    for k in range(n_ticks):
        x = model.tip_position(trace.q[k])
        normals[k], nu[k] = normal_row(trace.surface.grad(x), model.tip_jacobian(trace.q[k]))
    dt = trace.time_step
    normal_rate = (normals[2:] - normals[:-2]) / (2 * dt)
    normal_velocity = np.einsum("ij,ij->i", normals, trace.dq)
    normal_accel = (normal_velocity[2:] - normal_velocity[:-2]) / (2 * dt)
    measured, predicted, compliance = [], [], []
    for i, k in enumerate(range(1, n_ticks - 1)):
        q, dq, j_phi = trace.q[k], trace.dq[k], normals[k]
        dyn = model.dynamics(q, dq)
        jac = model.tip_jacobian(q)
        big_f = trace.delta_impulse[k]
        dq_r = tangent_projector(j_phi) @ (trace.dq_d[k] - alpha * (q - trace.q_d[k]))
        s = dq - dq_r - beta * j_phi * big_f
        g = dyn.coriolis_matrix + np.diag(model.damping) + trace.tip_friction * jac.T @ jac
        g = g + damping * dyn.mass_matrix
        h_inv_n = np.linalg.solve(dyn.mass_matrix, j_phi)
        m = float(j_phi @ h_inv_n)
        rhs = float(h_inv_n @ (g @ s)) - float(normal_rate[i] @ s) - gamma * m * big_f
        predicted.append(rhs / (beta + m))
        compliance.append(float(normal_accel[i]) / (beta + m))
        measured.append(nu[k] * trace.force_tip[k] - trace.joint_force_d[k])
    return ForcePrediction(
        trace.time[1:-1], np.array(measured), np.array(predicted), np.array(compliance)
    )


# ---------------------------------------------------------------------------- eq. (4)


@dataclass(frozen=True)
class EnergyBalance:
    """Per-tick terms of eq. (4) (J), ticks k → k+1.

    stored: Δ(½q̇ᵀHq̇ + U); supplied: the torque's work u·(q_{k+1} − q_k); dissipated:
    q̇ᵀB₀q̇Δt + ξ‖ẋ‖²Δt; contact: the contact force's work f_tip n·ẋ Δt (zero on a rigid
    constraint); residual = supplied + contact − dissipated − stored.
    """

    time: np.ndarray
    stored: np.ndarray
    supplied: np.ndarray
    dissipated: np.ndarray
    contact: np.ndarray

    @property
    def residual(self) -> np.ndarray:
        return self.supplied + self.contact - self.dissipated - self.stored


def energy_balance(trace: StateTrace, count_damping: bool = True) -> EnergyBalance:
    """The terms of eq. (4) tick by tick, from the recorded state and the true contact force.

    Kinetic energy from the model's H at each tick; ΔU = ½(g_k + g_{k+1})·(q_{k+1} − q_k)
    (the trapezoid of g = ∂U/∂q); velocities at the end of the tick (the simulator's
    semi-implicit Euler moves q by Δt·q̇_{k+1}); the contact normal n = ∇φ/‖∇φ‖ at the tip.
    ``count_damping=False`` leaves B₀ out of the dissipation (a deliberately wrong balance).
    """
    model, dt = trace.model, trace.time_step
    n_ticks = len(trace.time)
    kinetic = np.array(
        [0.5 * trace.dq[k] @ model.mass_matrix(trace.q[k]) @ trace.dq[k] for k in range(n_ticks)]
    )
    gravity = np.array([model.gravity(q) for q in trace.q])
    step = np.diff(trace.q, axis=0)
    potential = np.einsum("ij,ij->i", 0.5 * (gravity[1:] + gravity[:-1]), step)
    stored = np.diff(kinetic) + potential
    supplied = np.einsum("ij,ij->i", trace.torque[: n_ticks - 1], step)
    v_end = trace.dq[1:]
    b0 = model.damping if count_damping else np.zeros(model.n)
    speed_sq = np.einsum("ij,ij->i", trace.tip_velocity[1:], trace.tip_velocity[1:])
    dissipated = (np.einsum("ij,j,ij->i", v_end, b0, v_end) + trace.tip_friction * speed_sq) * dt
    grads = np.array([trace.surface.grad(model.tip_position(q)) for q in trace.q[1:]])
    unit = grads / np.linalg.norm(grads, axis=1, keepdims=True)
    contact = trace.force_tip[1:] * np.einsum("ij,ij->i", unit, trace.tip_velocity[1:]) * dt
    return EnergyBalance(trace.time[1:], stored, supplied, dissipated, contact)


# ---------------------------------------------------------------------------- Theorem 1


def normal_lipschitz(
    model: RobotModel, surface: Surface, q_d: np.ndarray, dq_d: np.ndarray, every: int = 50
) -> tuple[float, float]:
    """(c₀, c₁) of Theorem 1: c₀ = max_t ‖∂J_φ/∂q(q_d(t))‖₂ (1/rad), c₁ = sup_t ‖q̇_d‖ (rad/s).

    Appendix A asks for ‖J_φ(q) − J_φ(q_d)‖ ≤ c₀‖Δq‖ near q_d; its smallest value for small
    Δq is the norm of the Jacobian of q ↦ J_φ(q) (central differences, step 1e-6 rad), taken
    at every ``every``-th tick of the reference.
    """
    n = q_d.shape[1]

    def row(q: np.ndarray) -> np.ndarray:
        return normal_row(surface.grad(model.tip_position(q)), model.tip_jacobian(q))[0]

    c0 = 0.0
    for q in q_d[::every]:
        jac = np.zeros((n, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1e-6
            jac[:, j] = (row(q + e) - row(q - e)) / 2e-6
        c0 = max(c0, float(np.linalg.norm(jac, 2)))
    return c0, float(np.max(np.linalg.norm(dq_d, axis=1)))
