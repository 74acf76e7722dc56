"""The modified hybrid computed-torque controller, eq. (16), with inertia-shaped damping.

Control law (eq. 16, with the analytic q̈_r of :mod:`ortho_gym.constraint`)::

    u = H(q) q̈_r + {B₀ + C(q, q̇) + ξ J_xᵀJ_x} q̇_r + g(q) − J_φᵀ (f_d − γ ΔF) − λ H(q) s

C is the Christoffel-form Coriolis matrix (C = ½Ḣ + S), B₀ the joint damping of the model and
ξ the viscous tip-friction coefficient the controller is told (N·s/m). Forces are joint-space
forces f_φ = ν(q) f_tip (see :mod:`ortho_gym.baselines.orthogonal`). Substituted into the
dynamics, eq. (1), it gives the closed loop (eq. 17 plus the extension)::

    H ṡ + {B₀ + C + ξ J_xᵀJ_x + λ H} s = J_φᵀ (Δf + γ ΔF)

and along it the Lyapunov function of eq. (19), V = ½ (sᵀH s + β ΔF²), obeys (eq. 18)::

    dV/dt = −sᵀ(B₀ + ξ J_xᵀJ_x) s − λ sᵀH s − β γ ΔF²  ≤  −c V,   c ≥ 2 min(λ, γ)

**Extension.** λ = 0 is the paper exactly; its only damping of s is then B₀, so its rate c is
about λ_min(B₀)/λ_max(H) — seconds on a real arm. The term −λ H s keeps eq. (18)'s argument
(it adds −λ sᵀH s) and, being shaped by H, has the same effective gain λ·Δt on every joint, so
it is stable at 1 kHz even on the iiwa's wrist (H₇₇ ≈ 1e-3 kg·m²), where a diagonal gain K s
with K·Δt/H₇₇ ≥ 2 is not. Default λ = 20 1/s: c ≈ 40 1/s (V falls e-fold in 25 ms), and
λ·Δt = 0.02 at 1 kHz, far from the discrete stability limit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ortho_gym.constraint import MIN_NORMAL_NORM, Gains, TickDecomposition, tick_decomposition
from ortho_gym.kernels import (
    LAW_DELTA_FORCE,
    LAW_DELTA_IMPULSE,
    LAW_IMPULSE,
    LAW_LAST_FORCE,
    LAW_LAST_TICK,
    LAW_NORM,
    LAW_S_H_S,
    hybrid_torque,
)
from ortho_gym.reference.task import ReferencePoint
from ortho_gym.robot.pinocchio_capi import workspace as capi_workspace
from ortho_gym.surfaces.description import law_surface
from ortho_gym.surfaces.primitives import _DEGENERATE
from ortho_gym.type_aliases import JointVector

from .base import ControllerBase, ControllerContext, ControlState, check_finite_gain
from .orthogonal import OrthogonalTerms


class HybridTickArrays(NamedTuple):
    """:meth:`HybridController.tick_arrays`: the model's per-tick terms (q, q̇ ↦ (x, J_x,
    J̇_x, H, C, g), ``RobotModel._tick_terms_now``), the model's Pinocchio objects for
    compiled code (the addresses of :mod:`~ortho_gym.robot.pinocchio_capi`, with its
    ``words``, ``scratch``; None: the terms come from ``tick_terms`` in Python), the tip
    surface (the description of a sphere, a cylinder or a panel, or a plane's constant ∇φ,
    ∇²φ: :func:`~ortho_gym.surfaces.description.law_surface`), then the arrays of
    :func:`~ortho_gym.kernels.hybrid_law`: parameters, B₀, state, rows."""

    tick_terms: Callable[[JointVector, JointVector], tuple]
    pinocchio: tuple[int, int, int, np.ndarray, np.ndarray] | None
    surface: np.ndarray
    grad: np.ndarray
    hess: np.ndarray
    parameters: np.ndarray
    damping: np.ndarray
    state: np.ndarray
    rows: np.ndarray


@dataclass(frozen=True)
class HybridConfig:
    """Gains of the modified hybrid computed-torque controller.

    alpha: α (1/s) of the nominal reference, eq. (9).
    beta: β (rad/(N·m·s²)) of the nominal reference, eq. (9) (ΔF is the joint-space
        impulse, N·m·s).
    gamma: γ (1/s), impulse-error gain of the force term, eq. (16).
    damping: λ (1/s) of the inertia-shaped damping −λ H s (0 = the paper exactly).
    compensate_friction: use the tip-friction coefficient ξ of the context in eq. (16).
    """

    alpha: float = 20.0
    beta: float = 0.01
    gamma: float = 20.0
    damping: float = 20.0
    compensate_friction: bool = True

    def __post_init__(self) -> None:
        check_finite_gain("alpha", self.alpha, positive=True)
        check_finite_gain("beta", self.beta)
        check_finite_gain("gamma", self.gamma, positive=True)
        check_finite_gain("damping", self.damping)

    @property
    def gains(self) -> Gains:
        return Gains(alpha=self.alpha, beta=self.beta)

    @property
    def design_rate(self) -> float:
        """The guaranteed decay rate c ≥ 2 min(λ, γ) of V (1/s), ignoring B₀ and ξ."""
        return 2.0 * min(self.damping, self.gamma) if self.damping > 0 else 0.0


class HybridController(ControllerBase):
    """Eq. (16): the modified hybrid computed-torque method (exact model)."""

    name = "hybrid"

    def __init__(self, context: ControllerContext, config: HybridConfig | None = None) -> None:
        super().__init__()
        self.context = context
        self.config = config or HybridConfig()
        self._model = context.model
        self._terms = OrthogonalTerms(
            context.model, context.tip_surface, context.time_step, self.config.gains
        )
        self._xi = float(context.tip_friction) if self.config.compensate_friction else 0.0
        self._damping = np.asarray(context.model.damping, dtype=np.float64)  # B₀, fixed
        self._last_tick_terms: tuple[float, TickDecomposition] | None = None
        # for tick_arrays: the tip surface and the parameters of the compiled law
        self._law_surface = law_surface(self._terms.tip_surface)
        self._pinocchio: tuple[int, int, int, np.ndarray, np.ndarray] | None = None
        cfg = self.config
        self._law_parameters = np.array([
            cfg.alpha, cfg.beta, cfg.gamma, cfg.damping, self._xi, self._terms.time_step,
            _DEGENERATE, MIN_NORMAL_NORM,
        ])  # fmt: skip

    def reset(self) -> None:
        super().reset()
        self._terms.reset()
        self._last_tick_terms = None

    def compute(self, state: ControlState, reference: ReferencePoint) -> JointVector:
        cfg = self.config
        dec, terms = self._terms.tick(state, reference)
        s = dec.residual
        u, s_h_s = hybrid_torque(
            terms.mass_matrix,
            terms.coriolis_matrix,
            terms.gravity,
            self._damping,
            dec.normal,
            dec.nominal_velocity,
            dec.nominal_acceleration,
            s,
            float(reference.joint_force) - cfg.gamma * dec.delta_impulse,
            cfg.damping,
            self._xi,
            terms.jacobian,
        )
        self._last_tick_terms = (s_h_s, dec)  # the diagnostics, formed when asked
        return u

    def tick_arrays(self) -> HybridTickArrays | None:
        """What a compiled tick loop needs to run :meth:`compute`: the model's Pinocchio
        objects for compiled code (a whole policy step in one call,
        :func:`ortho_gym.envs.tick_loop.hybrid_ticks`; None when they cannot be reached),
        the model's lean ``tick_terms`` for the other path (the same values as a tuple,
        without checks and copies; :func:`ortho_gym.envs.tick_loop.law_driven_tick` a
        tick), the tip surface and the arrays of :func:`~ortho_gym.kernels.hybrid_law` (the
        state holds this controller's impulse integrator). None when the tip surface is
        not one of the package's plane, sphere, cylinder or panel (∇φ, ∇²φ from the surface
        every tick) or the model is not a ``RobotModel``. After the loop, call
        :meth:`ticks_computed` with the same arrays."""
        # the model's per-tick terms as a tuple (x, J_x, J̇_x, H, C, g): RobotModel's lean call
        tick_terms = getattr(self._model, "_tick_terms_now", None)
        if (
            self._law_surface is None
            or tick_terms is None
            or type(self).compute is not HybridController.compute
        ):
            return None  # (a subclass's compute is its own)
        last_tick, last_force, impulse = self._terms.integrator_state()
        state = np.array([last_tick, last_force, impulse, 0.0, 0.0, 0.0, 0.0])
        n = self._damping.shape[0]
        rows = np.empty((8, n))
        if self._pinocchio is None:
            handles = self._model._compiled_handles()
            if handles is not None:
                self._pinocchio = (*handles, *capi_workspace(n))
        return HybridTickArrays(
            tick_terms, self._pinocchio, *self._law_surface, self._law_parameters,
            self._damping, state, rows,
        )  # fmt: skip

    def ticks_computed(self, arrays: HybridTickArrays, last_tick: int | None) -> None:
        """After a compiled loop ran :meth:`compute`'s law with ``arrays``: its impulse
        integrator, and, when it computed a tick (``last_tick``, the last; None: none), that
        tick's diagnostics (kept in ``arrays``), as :meth:`compute` leaves them."""
        state = arrays.state
        self._terms.set_integrator_state(
            int(state[LAW_LAST_TICK]), state[LAW_LAST_FORCE], state[LAW_IMPULSE]
        )
        if last_tick is not None:
            dec = tick_decomposition(
                arrays.rows.copy(), float(state[LAW_NORM]), float(state[LAW_DELTA_IMPULSE]),
                float(state[LAW_DELTA_FORCE]), self.config.beta,
            )  # fmt: skip
            self._last_tick_terms = (float(state[LAW_S_H_S]), dec)

    def diagnostics(self) -> dict[str, float]:
        """V = ½(sᵀHs + βΔF_φ²), ‖s‖, ‖s₀‖ and ΔF_φ of the last :meth:`compute`.

        Formed from that tick's values when asked (the env asks once per policy step, not
        at every tick); the same numbers as if formed in ``compute``.
        """
        if self._last_tick_terms is None:
            return {}
        s_h_s, dec = self._last_tick_terms
        s, s0 = dec.residual, dec.residual_tangent
        return {
            "lyapunov": 0.5 * (s_h_s + self.config.beta * dec.delta_impulse**2),
            "residual_norm": math.sqrt(float(s @ s)),
            "tangent_residual_norm": math.sqrt(float(s0 @ s0)),
            "delta_impulse": dec.delta_impulse,
        }
