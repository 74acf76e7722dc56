"""The paper's adaptive hybrid control, eqs. (35) and (39), exactly (no damping, no warm-up).

Control law (eq. 35 with the sign of erratum 3) and update law (eq. 39, erratum 5)::

    u = Y(q, q̇, q̇_r, q̈_r) Θ̂ − J_φᵀ(q) (f_d − γ ΔF)                                       (35)

    dΘ̂/dt = −Γ⁻¹ Yᵀ(q, q̇, q̇_r, q̈_r) s,     Θ̂(0) = Θ₀                                      (39)

Y is the Slotine–Li regressor of :meth:`RobotModel.regressor` (eq. 34, erratum 2):
Y Θ = H q̈_r + {B₀ + ½Ḣ + S} q̇_r + g, with Θ the ten inertial parameters per body followed by
the n joint-damping coefficients. The contact-friction part ξ J_xᵀJ_x q̇_r of eq. (34) uses
the known ξ of the context (the paper allows ξ to join Θ when it is unknown; here it is
known, as in section 3). Θ₀ is the nominal model's :meth:`~RobotModel.parameters`; q̇_r and
q̈_r are the analytic ones of :mod:`ortho_gym.constraint`; f, F are the joint-space force and
impulse (N·m, N·m·s) of :mod:`ortho_gym.baselines.orthogonal`. Closed loop (eq. 36–38)::

    H ṡ + {B₀ + C + ξ J_xᵀJ_x} s = −Y ΔΘ + J_φᵀ (Δf + γ ΔF),     ΔΘ = Θ − Θ̂

and V = ½(sᵀHs + ΔΘᵀΓΔΘ + βΔF²) of eq. (43) obeys eq. (42),
dV/dt = −sᵀ(B₀ + ξJ_xᵀJ_x)s − βγΔF² ≤ 0, so s → 0 and ΔF → 0 (eq. 44); Θ̂ → Θ is not claimed.

**Gain Γ (a gain choice).** Γ⁻¹ = ρ diag(θ_c(j)²): one typical magnitude θ_c per parameter
class (mass kg, first moment kg·m, inertia kg·m², damping N·m·s/rad; by default the RMS of
the class in Θ₀, :func:`~ortho_gym.baselines.adaptive.default_typical_magnitudes`) and one
rate ρ (1/J). Any constant positive-definite Γ keeps eq. (42); this is one.

**Discretisation.** Explicit Euler on the tick grid: u_k uses Θ̂_k, then
Θ̂_{k+1} = Θ̂_k − Δt Γ⁻¹ Y_kᵀ s_k. Every episode starts from Θ̂ = Θ₀ (the paper's Θ̂(0)).

What the paper assumes and this law does not add: the plant is eq. (1) with Θ constant and
linear in Y (true for a rigid payload), continuous time, a bilateral constraint, and nothing
that keeps Θ̂ bounded beyond V (no projection, no leakage), no damping of s beyond B₀ (the
extended :mod:`ortho_gym.baselines.adaptive` adds −λH₀s, a warm-up of Γ⁻¹ and a projection).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ortho_gym.constraint import Gains
from ortho_gym.reference.task import ReferencePoint
from ortho_gym.type_aliases import Array, JointVector

from .adaptive import check_typical_magnitudes, parameter_scaling
from .base import ControllerBase, ControllerContext, ControlState, check_finite_gain
from .orthogonal import OrthogonalTerms


@dataclass(frozen=True)
class AdaptivePaperConfig:
    """Gains of eqs. (35) and (39), the paper's symbols.

    alpha: α > 0 (1/s) of the nominal reference, eq. (9).
    beta: β ≥ 0 (rad/(N·m·s²)) of the nominal reference, eq. (9).
    gamma: γ > 0 (1/s), impulse-error gain of the force term, eq. (35).
    rho: ρ ≥ 0 (1/J), the rate of the adaptation gain Γ⁻¹ = ρ diag(θ_c²) (0 freezes Θ̂ = Θ₀,
        which is eq. (16) with the nominal model).
    typical_magnitudes: θ_c of the classes (mass kg, first moment kg·m, inertia kg·m²,
        damping N·m·s/rad); ``None`` takes the RMS of each class in Θ₀.
    adapt_damping: whether the n joint-damping coefficients of Θ adapt (Γ⁻¹ = 0 for them
        otherwise).
    """

    alpha: float = 20.0
    beta: float = 0.01
    gamma: float = 20.0
    rho: float = 50.0
    typical_magnitudes: tuple[float, float, float, float] | None = None
    adapt_damping: bool = True

    def __post_init__(self) -> None:
        check_finite_gain("alpha", self.alpha, positive=True)
        check_finite_gain("beta", self.beta)
        check_finite_gain("gamma", self.gamma, positive=True)
        check_finite_gain("rho", self.rho)
        check_typical_magnitudes(self.typical_magnitudes)
        if not isinstance(self.adapt_damping, bool):
            raise ValueError(f"adapt_damping must be True or False, got {self.adapt_damping!r}")

    @property
    def gains(self) -> Gains:
        return Gains(alpha=self.alpha, beta=self.beta)


class AdaptivePaperController(ControllerBase):
    """Eqs. (35) and (39) exactly (see the module docstring).

    ``context.model`` is the nominal model: Θ̂ starts from its parameters.
    """

    name = "adaptive_paper"

    def __init__(
        self, context: ControllerContext, config: AdaptivePaperConfig | None = None
    ) -> None:
        super().__init__()
        self.context = context
        self.config = config or AdaptivePaperConfig()
        cfg = self.config
        model = context.model
        self._model = model
        self._n = int(model.n)
        self._dt = float(context.time_step)
        self._terms = OrthogonalTerms(model, context.tip_surface, self._dt, cfg.gains)
        self._xi = float(context.tip_friction)
        scaling = parameter_scaling(model, cfg.typical_magnitudes, cfg.adapt_damping)
        self._theta0 = scaling.nominal
        self._magnitudes = scaling.magnitudes
        self._scale = scaling.scale  # θ_c(j)
        self._gain_inv = scaling.gain_inverse(cfg.rho)
        self._theta_hat = self._theta0.copy()
        self._residual = np.zeros(self._n)

    @property
    def adaptation_gain_inverse(self) -> Array:
        """Diagonal of Γ⁻¹ (11 n,), units [θ_j]²/J (0 for entries that do not adapt)."""
        return self._gain_inv.copy()

    @property
    def nominal_parameters(self) -> Array:
        """Θ₀ = Θ̂(0) (11 n,)."""
        return self._theta0.copy()

    @property
    def residual(self) -> JointVector:
        """s = q̇ − q̇_r (rad/s) of the last :meth:`compute`."""
        return self._residual.copy()

    def parameter_estimate(self) -> Array:
        """Θ̂ (11 n,) that the *next* :meth:`compute` uses (the last one's Θ̂ plus its update)."""
        return self._theta_hat.copy()

    def reset(self) -> None:
        """Start of an episode: Θ̂(0) = Θ₀."""
        super().reset()
        self._terms.reset()
        self._theta_hat = self._theta0.copy()
        self._residual = np.zeros(self._n)

    def compute(self, state: ControlState, reference: ReferencePoint) -> JointVector:
        """u of eq. (35) with Θ̂_k (N·m), then Θ̂_{k+1} = Θ̂_k − Δt Γ⁻¹ Y_kᵀ s_k (eq. 39)."""
        cfg = self.config
        dec, kin = self._terms.evaluate(state, reference)
        dq_r = dec.nominal_velocity
        s = dec.residual
        y = self._model.regressor(state.q, state.dq, dq_r, dec.nominal_acceleration)
        jac = kin.jacobian
        u = (
            y @ self._theta_hat
            + self._xi * (jac.T @ (jac @ dq_r))
            - dec.normal * (reference.joint_force - cfg.gamma * dec.delta_impulse)
        )
        rate = -self._gain_inv * (y.T @ s)  # dΘ̂/dt, eq. (39)
        if np.all(np.isfinite(rate)):
            self._theta_hat = self._theta_hat + self._dt * rate
        self._residual = s.copy()
        deviation = (self._theta_hat - self._theta0) / self._scale
        self._diagnostics = {
            "residual_norm": float(np.linalg.norm(s)),
            "tangent_residual_norm": float(np.linalg.norm(dec.residual_tangent)),
            "delta_impulse": dec.delta_impulse,
            "parameter_deviation": float(np.sqrt(deviation @ deviation)),
        }
        return u
