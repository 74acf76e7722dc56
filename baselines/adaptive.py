"""Adaptive hybrid control, eqs. (34)–(40), with inertia-shaped damping and a bounded estimate.

Control law (eq. 35 with the sign of erratum 3, the analytic q̈_r of
:mod:`ortho_gym.constraint` and joint-space forces f_φ = ν(q) f_tip of
:mod:`ortho_gym.baselines.orthogonal`)::

    u = Y(q, q̇, q̇_r, q̈_r) Θ̂ − J_φᵀ (f_φ,d − γ ΔF_φ) − λ H₀(q) s + ξ J_xᵀJ_x q̇_r      (N·m)

    dΘ̂/dt = −Γ⁻¹ Yᵀ(q, q̇, q̇_r, q̈_r) s  −  r_τ θ_c² Wᵀe / (c_τ + ‖W diag θ_c‖²),   Θ̂(0) = Θ₀

The first term of the update is eq. (39); the second, the composite torque term of Slotine and
Li (e the filtered torque prediction error; see "Composite torque term" below), is an extension
that brings in the directions eq. (39) reaches only through βΔF (on by default since v1).

Y is the Slotine–Li regressor of :meth:`RobotModel.regressor` (eq. 34, erratum 2):
Y Θ = H q̈_r + {B₀ + C} q̇_r + g, with Θ the 11 n vector of ten inertial parameters per body
followed by the n joint-damping coefficients (so B₀ is adapted too). Θ₀ is the nominal
model's :meth:`~RobotModel.parameters`. The tip-friction term ξ J_xᵀJ_x q̇_r uses the known ξ of
the context, as in :mod:`ortho_gym.baselines.hybrid`.

Closed loop and Lyapunov function
---------------------------------
With ΔΘ = Θ − Θ̂, substituting u in eq. (1) gives (eq. 36, erratum 4)::

    H ṡ + {B₀ + C + ξ J_xᵀJ_x + λ H₀} s = −Y ΔΘ + J_φᵀ (Δf_φ + γ ΔF_φ)

and along it, with the update law (39), the function of eq. (43)::

    V = ½ (sᵀ H s + ΔΘᵀ Γ ΔΘ + β ΔF_φ²)

obeys dV/dt = −sᵀ(B₀ + ξ J_xᵀJ_x)s − λ sᵀH₀s − βγ ΔF_φ² ≤ 0 (the −sᵀYΔΘ of the closed loop
cancels the +ΔΘᵀYᵀs of the update). V is bounded, so Θ̂ is; s → 0 and ΔF_φ → 0 (Barbalat).

Design choices
--------------
**Damping −λ H₀(q) s.** The controller does not know H. It uses the *nominal* inertia
H₀(q) = H(q; Θ₀), which is positive definite whatever Θ̂ is (H(q; Θ̂) need not be), so the
Lyapunov argument above holds for any plant: −λ sᵀH₀s ≤ −λ μ sᵀHs with μ = λ_min(H⁻¹H₀) > 0.
Being shaped by an inertia it gives the same effective discrete gain λ·Δt·(H⁻¹H₀) ≈ λ·Δt on
every joint, so it is stable at 1 kHz on the iiwa's wrist (H₇₇ ≈ 1e-3 kg·m²) exactly as the
hybrid controller's −λ H s is, as long as the plant is not many times lighter than the model.

**Adaptation gain Γ⁻¹ = ρ diag(θ_c²).** The entries of Θ span five orders of magnitude (masses
~1 kg, first moments ~0.1 kg·m, inertias ~1e-2 kg·m², damping ~0.5 N·m·s/rad). Units force the
form: Y_j has units N·m/[θ_j], so Γ⁻¹_jj has units [θ_j]²/J. Each entry gets the square of the
typical magnitude θ_c of its class c ∈ {mass, first moment, inertia, damping} (by default the
RMS of that class's entries in Θ₀), and one overall rate ρ (1/J) sets the speed. Then
ΔΘᵀΓΔΘ = (1/ρ) Σ_j (ΔΘ_j/θ_c(j))²: every class moves at the same *relative* speed. The
typical magnitudes are class-wide (not per link) on purpose: an unknown payload changes the
light last link's mass and first moment by several times their nominal values, which per-link
scaling would make the slowest entries to adapt.

**Rank deficiency.** Only YΘ is identifiable: Y(·)N = 0 at every state for the vectors N of
the structural null space (27 of 70 inertial directions on the iiwa). Since Γ dΘ̂/dt = −Yᵀs
lies in the row space of Y, NᵀΓ(Θ̂ − Θ₀) = 0 for ever: in the Γ-metric the estimate never
moves along the null space (in plain coordinates it moves along Γ⁻¹·row(Y), which has
Euclidean null-space components that change no torque). Along one task only the directions
the trajectory excites move; weakly excited ones can creep under the effects the proof
ignores (compliant contact, zero-order hold, sensor noise). To keep Θ̂ bounded on any run the
update is followed by a projection onto the Γ-ball
{Θ̂ : Σ_j ((Θ̂_j − Θ₀_j)/θ_c(j))² ≤ R²}, R = ``max_deviation``. Projection in the Γ-metric onto
a convex set is radial scaling toward Θ₀, it stays in the same subspace, and it never
increases ΔΘᵀΓΔΘ when the true Θ (or any Θ with the same YΘ) is inside the ball, so the
Lyapunov property survives it, also in discrete time.

**Rate and warm-up.** ρ = 50 1/J by default. On the iiwa at 1 kHz the loop was measured to
go unstable between ρ = 200 and 400 (the adaptation loop H s̈ ≈ −Y Γ⁻¹ Yᵀ s gets too fast for
the tick), so the default keeps a factor 4–8. Within each episode the rate ramps up as
ρ(t) = ρ·min(1, t/T_w) (``warmup_time`` T_w = 1 s): the arm is released at rest with f_d ≈ 0
and a wrong Θ̂, falls into or lifts off the surface, and the full rate would integrate that
transient into Θ̂ and bounce the tip off the surface (contact lost at ρ = 15–30 without it).
Γ(t) = Γ/w(t) only decreases, so ½ΔΘᵀΓ̇ΔΘ ≤ 0 joins dV/dt and the Lyapunov argument holds.

**What adapts fast, what slowly.** A direction of Θ whose torque shows in the tangent plane
is corrected through s₀ ≈ (λH)⁻¹YΔΘ at a rate ~ρσ²/(λH), σ its torque per typical magnitude
along the task. A direction that only changes the *normal* torque (e.g. the weight of a
payload on top of a dome) is seen only through s₁ = −βJ_φᵀΔF_φ with ΔF_φ ≈ J_φYΔΘ/γ, at a rate
~ρσ²β/γ, a factor βλH/γ ≈ 0.005 slower. The force loop absorbs it meanwhile (ΔF_φ ≠ 0, a
small force error that follows the path). A larger β speeds it up but makes the release
transient lose contact (see ``docs/adaptive.md``); β = 0.01 is the hybrid controller's.

**Composite torque term (on by default since v1).** ``torque_adaptation_rate`` r_τ > 0 adds
the prediction error of the *filtered torque*, the composite adaptation of Slotine and Li
(1989), which needs no acceleration. With the momentum p = Hq̇ = Y_p(q, q̇)Θ and
Ḣ = C + Cᵀ, eq. (1) reads

    ṗ + Y_r(q, q̇)Θ = u + J_φᵀ f_φ − ξ J_xᵀJ_x q̇,      Y_rΘ = −Cᵀq̇ + g + B₀q̇

(:meth:`RobotModel.momentum_regressor`, :meth:`~RobotModel.momentum_rate_regressor`; the
contact enters with the measured f_φ, the tip friction with the known ξ). Through the filter
λ_f/(p + λ_f) both sides give WΘ = τ_f with W = λ_f(Y_p − LPF[Y_p]) + LPF[Y_r] and τ_f the
filtered right-hand side (:class:`_TorqueFilter`, exact in discrete time with the sensor
reading of the next tick), so e = WΘ̂ − τ_f = −WΔΘ sees *every* direction of ΔΘ, the normal
ones included, and the update becomes

    dΘ̂/dt = −Γ⁻¹Yᵀs − r_τ θ_c² Wᵀe / (c_τ + ‖W diag(θ_c)‖²_F),

the second term active from t = T_w (from the release, r_τ = 150 1/s lost contact at
t = 0.15 s). With Θ̂ = Θ the prediction error is what the simulator does differently from
eq. (1): 5e-4 N·m RMS on PolishSphere against 11 N·m with a 1.5 kg payload. The torque of
the relation is the one the plant received, not the law's u: the env adds a residual torque
(residual RL) and clips to the torque limits after :meth:`AdaptiveController.compute`, and
tells the law the torque it applied after every tick (:meth:`~AdaptiveController
.observe_applied`: base + residual after the limits and the actuation delay line, as the
plant took it); a law not told (run outside an env) takes its own u. Were the law's u used
with a residual r, e = −WΔΘ − LPF[r] would bend Θ̂ to explain r (the term alone, ρ = 0, on
PolishSphere's exact plant with r = 0.1 τ_scale sin(2π·2t): ‖e‖ 7e-6 → 1.26 N·m RMS and the
last link's mass estimate +0.57 kg; told the applied torque, 5e-5 N·m and 7e-6 kg;
``tools/adaptive_torque_term.py`` (e)). The Yᵀs term of eq. (39) still adapts Θ̂ to a
residual as to any torque error: s ≠ 0 under it. Lyapunov: the
added term is κ Γ(t)⁻¹Wᵀe with the scalar κ = r_τ/(wρ(c_τ + ‖W diag(θ_c)‖²_F)) ≥ 0 (for
ρ > 0), so with e = −WΔΘ the dV/dt of V above gains the term −κ‖e‖² ≤ 0: the argument of
eq. (43) holds, up to the residual of the prediction (compliant contact, zero-order hold,
sensor bias: a biased force reading is a phantom normal force that Θ̂ is bent to explain).
Figures in ``docs/adaptive.md``.

**Discretisation.** Θ̂ is integrated by explicit Euler on the tick grid:
Θ̂_{k+1} = Π(Θ̂_k − Δt Γ_k⁻¹ Y_kᵀ s_k); u_k uses Θ̂_k.

**Across episodes.** By default (``keep_estimate=False``) every episode starts from Θ̂ = Θ₀,
so episodes are independent and evaluation statistics are over i.i.d. episodes whatever the
order or the worker that runs them. With ``keep_estimate=True`` Θ̂ persists across
:meth:`reset` (the same arm, next episode); :meth:`reset_learning` (called by
``env.reset(options={"reset_learning": True})``) restores Θ̂ = Θ₀.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ortho_gym.constraint import MIN_NORMAL_NORM, Gains
from ortho_gym.reference.task import ReferencePoint
from ortho_gym.robot.model import RobotModel
from ortho_gym.robot.pinocchio_capi import workspace as capi_workspace
from ortho_gym.surfaces.description import law_surface
from ortho_gym.surfaces.primitives import _DEGENERATE
from ortho_gym.type_aliases import Array, JointVector

from . import adaptive_kernels as kernels
from .base import ControllerContext, ControlState, check_finite_gain
from .orthogonal import OrthogonalTerms
from .protocols import DynamicsModel


class AdaptiveTickArrays(NamedTuple):
    """:meth:`AdaptiveController.tick_arrays`: what
    :func:`~ortho_gym.baselines.adaptive_kernels.adaptive_law` takes after the env's
    arguments, in its order (from ``model``, the Pinocchio objects of the nominal model and
    of the one without gravity, to ``torque``'s predecessor ``filter_vectors``)."""

    model: int
    data: int
    free_model: int
    free_data: int
    frame: int
    words: np.ndarray
    scratch: np.ndarray
    surface: np.ndarray
    grad: np.ndarray
    hess: np.ndarray
    parameters: np.ndarray
    state: np.ndarray
    terms: np.ndarray
    mass: np.ndarray
    rows: np.ndarray
    inputs: np.ndarray
    blocks: np.ndarray
    zeros: np.ndarray
    work: np.ndarray
    parameter_table: np.ndarray
    gains: np.ndarray
    thetas: np.ndarray
    pending: np.ndarray
    filter_vectors: np.ndarray
    last_q: np.ndarray


#: The parameter classes of Θ, in the order of :attr:`AdaptiveConfig.typical_magnitudes`.
PARAMETER_CLASSES: tuple[str, ...] = ("mass", "first_moment", "inertia", "damping")
#: Units of the classes' typical magnitudes.
PARAMETER_CLASS_UNITS: tuple[str, ...] = ("kg", "kg·m", "kg·m²", "N·m·s/rad")
#: Class index of the ten inertial parameters of a body (m, m c, I).
_BODY_CLASSES = (0, 1, 1, 1, 2, 2, 2, 2, 2, 2)
_CLASS_LIST = ", ".join(
    f"{c} in {u}" for c, u in zip(PARAMETER_CLASSES, PARAMETER_CLASS_UNITS, strict=True)
)


def parameter_classes(n: int) -> np.ndarray:
    """Class index (0 mass, 1 first moment, 2 inertia, 3 damping) of each entry of Θ (11 n,)."""
    return np.array(list(_BODY_CLASSES) * n + [3] * n, dtype=np.int64)


def default_typical_magnitudes(theta: Array, n: int) -> tuple[float, float, float, float]:
    """RMS of each class's entries of Θ: (kg, kg·m, kg·m², N·m·s/rad).

    Raises
    ------
    ValueError
        If a class is identically zero (e.g. a model without joint damping): give
        :attr:`AdaptiveConfig.typical_magnitudes` explicitly then.
    """
    classes = parameter_classes(n)
    theta = np.asarray(theta, dtype=np.float64)
    out = []
    for c, name in enumerate(PARAMETER_CLASSES):
        rms = float(np.sqrt(np.mean(theta[classes == c] ** 2)))
        if not (np.isfinite(rms) and rms > 0):
            raise ValueError(
                f"the nominal model's {name} parameters are all zero, so no typical magnitude "
                f"can be derived; pass typical_magnitudes=(mass, first_moment, inertia, "
                f"damping) in {', '.join(PARAMETER_CLASS_UNITS)}"
            )
        out.append(rms)
    return (out[0], out[1], out[2], out[3])


def check_typical_magnitudes(values: tuple[float, float, float, float] | None) -> None:
    """``ValueError`` unless ``values`` is None or 4 finite positive θ_c, one per class."""
    if values is None:
        return
    entries = tuple(values)
    if len(entries) != len(PARAMETER_CLASSES):
        raise ValueError(
            f"typical_magnitudes must have {len(PARAMETER_CLASSES)} entries "
            f"({_CLASS_LIST}), got {values!r}"
        )
    for name, value in zip(PARAMETER_CLASSES, entries, strict=True):
        check_finite_gain(f"typical_magnitudes[{name}]", value, positive=True)


@dataclass(frozen=True)
class ParameterScaling:
    """What both adaptive laws derive from the nominal model before the first tick.

    nominal: Θ₀ (11 n,), read-only. magnitudes: θ_c of the classes (kg, kg·m, kg·m²,
    N·m·s/rad). scale: θ_c(j) of every entry (11 n,). adapted: which entries adapt (11 n,).
    """

    nominal: Array
    magnitudes: tuple[float, float, float, float]
    scale: Array
    adapted: Array

    def gain_inverse(self, rate: float) -> Array:
        """Diagonal of Γ⁻¹ = ρ diag(θ_c²) (read-only), 0 for the entries that do not adapt."""
        gain_inv = np.where(self.adapted, rate * self.scale**2, 0.0)
        gain_inv.flags.writeable = False
        return gain_inv


def parameter_scaling(
    model: DynamicsModel,
    typical_magnitudes: tuple[float, float, float, float] | None,
    adapt_damping: bool,
) -> ParameterScaling:
    """Θ₀ of ``model``, the class magnitudes (given, or the RMS of each class) and the mask."""
    n = int(model.n)
    theta0 = np.asarray(model.parameters(), dtype=np.float64)
    theta0.flags.writeable = False
    magnitudes = typical_magnitudes or default_typical_magnitudes(theta0, n)
    values = tuple(float(v) for v in magnitudes)
    adapted = np.ones(theta0.shape, dtype=bool)
    if not adapt_damping:
        adapted[10 * n :] = False
    return ParameterScaling(
        nominal=theta0,
        magnitudes=(values[0], values[1], values[2], values[3]),
        scale=np.asarray(values)[parameter_classes(n)],
        adapted=adapted,
    )


@dataclass(frozen=True)
class AdaptiveConfig:
    """Gains of the adaptive hybrid controller.

    alpha: α (1/s) of the nominal reference, eq. (9).
    beta: β (rad/(N·m·s²)) of the nominal reference, eq. (9) (ΔF is the joint-space
        impulse, N·m·s).
    gamma: γ (1/s), impulse-error gain of the force term, eq. (35).
    damping: λ (1/s) of the inertia-shaped damping −λ H₀(q) s, H₀ the nominal inertia
        (0 = the paper exactly).
    adaptation_rate: ρ (1/J), overall rate of the update law: Γ⁻¹ = ρ diag(θ_c²).
    typical_magnitudes: θ_c of the classes (mass kg, first moment kg·m, inertia kg·m²,
        damping N·m·s/rad); ``None`` takes the RMS of each class in the nominal Θ₀.
    torque_adaptation_rate: r_τ (1/s) of the composite *torque* prediction-error term of
        Slotine and Li (see the module docstring), active from t = ``warmup_time`` (its
        filters run from the first tick); 0 turns it off (eq. (39) with the projection alone,
        the law of the ids' v0). Default 300 1/s: r_τΔt = 0.3 at 1 kHz, a factor 6.7 under the
        explicit Euler step's limit of 2 (3000 1/s diverges on PolishSphere).
    torque_filter_rate: λ_f (1/s) of the first-order filter λ_f/(p + λ_f) that the
        torque prediction is built with.
    torque_regularizer: c_τ ((N·m)²) of the normalisation r_τ/(c_τ + ‖W diag(θ_c)‖²_F) of
        the torque term, which bounds it where the filtered regressor W vanishes.
    max_deviation: R (dimensionless), radius of the ball around Θ₀ that Θ̂ is projected on,
        in typical magnitudes: Σ_j ((Θ̂_j − Θ₀_j)/θ_c(j))² ≤ R². ``math.inf`` turns the
        projection off.
    adapt_damping: whether the n joint-damping coefficients join the adapted Θ (otherwise
        they stay at the nominal B₀).
    keep_estimate: keep Θ̂ across :meth:`AdaptiveController.reset` (same arm, next episode);
        off by default so that episodes are independent.
    compensate_friction: use the tip-friction coefficient ξ of the context.
    """

    alpha: float = 20.0
    beta: float = 0.01
    gamma: float = 20.0
    damping: float = 20.0
    adaptation_rate: float = 50.0
    typical_magnitudes: tuple[float, float, float, float] | None = None
    max_deviation: float = 10.0
    warmup_time: float = 1.0
    torque_adaptation_rate: float = 300.0
    torque_filter_rate: float = 30.0
    torque_regularizer: float = 1.0
    adapt_damping: bool = True
    keep_estimate: bool = False
    compensate_friction: bool = True

    def __post_init__(self) -> None:
        check_finite_gain("alpha", self.alpha, positive=True)
        check_finite_gain("beta", self.beta)
        check_finite_gain("gamma", self.gamma, positive=True)
        check_finite_gain("damping", self.damping)
        check_finite_gain("adaptation_rate", self.adaptation_rate)
        check_finite_gain("warmup_time", self.warmup_time)
        check_finite_gain("torque_adaptation_rate", self.torque_adaptation_rate)
        check_finite_gain("torque_filter_rate", self.torque_filter_rate, positive=True)
        check_finite_gain("torque_regularizer", self.torque_regularizer, positive=True)
        check_typical_magnitudes(self.typical_magnitudes)
        if math.isnan(self.max_deviation) or not self.max_deviation > 0:
            raise ValueError(
                f"max_deviation must be > 0 (math.inf disables the projection), "
                f"got {self.max_deviation!r}"
            )
        for flag in (
            "adapt_damping",
            "keep_estimate",
            "compensate_friction",
        ):
            if not isinstance(getattr(self, flag), bool):
                raise ValueError(f"{flag} must be True or False, got {getattr(self, flag)!r}")

    @property
    def gains(self) -> Gains:
        return Gains(alpha=self.alpha, beta=self.beta)


class AdaptiveController:
    """Eqs. (34)–(40): adaptive hybrid control with an unknown Θ (see the module docstring).

    Parameters
    ----------
    context:
        ``context.model`` is the nominal model; Θ̂ starts from its parameters and H₀(q) of the
        damping term comes from it.
    config:
        The gains (defaults: :class:`AdaptiveConfig`).
    """

    name = "adaptive"

    def __init__(self, context: ControllerContext, config: AdaptiveConfig | None = None) -> None:
        self.context = context
        self.config = config or AdaptiveConfig()
        cfg = self.config
        model = context.model
        self._model = model
        self._n = int(model.n)
        self._dt = float(context.time_step)
        self._terms = OrthogonalTerms(model, context.tip_surface, self._dt, cfg.gains)
        self._xi = context.tip_friction if cfg.compensate_friction else 0.0

        scaling = parameter_scaling(model, cfg.typical_magnitudes, cfg.adapt_damping)
        theta0 = scaling.nominal
        self._theta0 = theta0
        self._magnitudes = scaling.magnitudes
        self._adapted = scaling.adapted
        # every entry adapted (the default): x[adapted] is x itself, so skip the masks
        self._all_adapted = bool(np.all(scaling.adapted))
        self._scale = scaling.scale  # θ_c(j)
        self._gain_inv = scaling.gain_inverse(cfg.adaptation_rate)  # Γ⁻¹ at the full rate
        self._warmup = self._warmup_factor(0)
        self._theta_hat = theta0.copy()
        p = theta0.shape[0]
        # Θ̂ is never changed in place (a diagnostics record may hold the last tick's): each
        # update writes the one of these two buffers that is not the current Θ̂
        # (rows 1 and 2 of one table: a compiled loop takes them with a copy of Θ̂ in row 0)
        self._theta_table = np.empty((3, p))
        self._theta_buffers = (self._theta_table[1], self._theta_table[2])
        self._pending_buffer = np.zeros(p)
        self._pending: Array | None = None  # Γ⁻¹Yᵀs of the last tick, applied at the next
        self._pending_tick = -1
        self._projections = 0
        self._residual = np.zeros(self._n)
        self._diagnostics: dict[str, float] | None = {}  # None: build from _diagnostic_record
        self._diagnostic_record: tuple | None = None
        self._torque_on = cfg.torque_adaptation_rate > 0
        # the compiled tick's matrices (n, p): Y, two slots of Y_p and Y_r, P, R, W
        self._work = np.zeros((kernels.WORKSPACE_MATRICES, self._n, p))
        self._torque_filter = _TorqueFilter(self._work, self._n)
        self._torque_error = 0.0
        # what the compiled tick reads (baselines/adaptive_kernels.py): Θ₀, θ_c, θ_c², Γ⁻¹ and
        # the mask as rows of one table, the constant gains as one vector
        self._parameter_table = np.stack(
            [theta0, self._scale, self._scale**2, self._gain_inv, scaling.adapted.astype(float)]
        )
        self._gain_vector = np.array(
            [
                cfg.damping,
                self._xi,
                min(1.0, cfg.torque_filter_rate * self._dt),
                cfg.torque_filter_rate,
                cfg.torque_adaptation_rate,
                cfg.torque_regularizer,
                cfg.max_deviation,
            ],
            dtype=np.float64,
        )
        # the nominal RobotModel gives Pinocchio's blocks of Y, Y_p, Y_r, which the compiled
        # tick assembles; any other DynamicsModel gives them through its public methods
        self._fast_regressors = isinstance(model, RobotModel)
        self._flags = (kernels.ALL_ADAPTED if self._all_adapted else 0) | (
            kernels.TORQUE_ON if self._torque_on else 0
        )
        # for tick_arrays: the tip surface, the law's parameters, its buffers (made once)
        self._law_surface = law_surface(self._terms.tip_surface)
        self._law_parameters = np.array([
            cfg.gains.alpha, cfg.gains.beta, cfg.gamma, self._dt, cfg.warmup_time,
            _DEGENERATE, MIN_NORMAL_NORM, 1e-6, float(self._flags),
        ])  # fmt: skip
        self._law_buffers: tuple | None = None

    # ------------------------------------------------------------------ read-only views

    @property
    def nominal_parameters(self) -> Array:
        """Θ₀ (11 n,): the nominal model's parameters, where Θ̂ starts."""
        return self._theta0.copy()

    @property
    def typical_magnitudes(self) -> tuple[float, float, float, float]:
        """θ_c of the classes (mass kg, first moment kg·m, inertia kg·m², damping N·m·s/rad)."""
        return self._magnitudes  # type: ignore[return-value]

    @property
    def warmup(self) -> float:
        """w = min(1, t/T_w) of the last :meth:`compute` (Γ⁻¹ = w ρ diag(θ_c²))."""
        return self._warmup

    @property
    def adaptation_gain_inverse(self) -> Array:
        """Diagonal of Γ⁻¹ (11 n,) of the last :meth:`compute`, units [θ_j]²/J.

        0 for entries that are not adapted. Within the warm-up it is w times its full value.
        """
        return self._warmup * self._gain_inv

    @property
    def adaptation_gain(self) -> Array:
        """Diagonal of Γ (11 n,) of the last :meth:`compute`, units J/[θ_j]².

        ``inf`` for entries that are not adapted.
        """
        gain_inv = self.adaptation_gain_inverse
        gain = np.full(gain_inv.shape, np.inf)
        free = gain_inv > 0
        gain[free] = 1.0 / gain_inv[free]
        return gain

    @property
    def residual(self) -> JointVector:
        """s = q̇ − q̇_r (rad/s) of the last :meth:`compute`."""
        return self._residual.copy()

    @property
    def applied_torque(self) -> JointVector:
        """τ_a (N·m, (n,)): the torque the composite term takes as applied at the last tick,
        the env's report (:meth:`observe_applied`) or, without one, the last u (a copy)."""
        return self._torque_filter.vectors[kernels.LAST_APPLIED].copy()

    def parameter_estimate(self) -> Array:
        """Θ̂ (11 n,) used by the last :meth:`compute` (the layout of ``RobotModel.parameters``)."""
        return self._theta_hat.copy()

    def parameter_lyapunov(self, theta: Array) -> float:
        """½ ΔΘᵀΓΔΘ (J) with ΔΘ = ``theta`` − Θ̂: the parameter term of V, eq. (43).

        Entries that are not adapted contribute 0 if they are exact and ``inf`` otherwise.
        """
        delta = np.asarray(theta, dtype=np.float64) - self._theta_hat
        if delta.shape != self._theta0.shape:
            raise ValueError(f"theta must have shape {self._theta0.shape}, got {delta.shape}")
        gain_inv = self.adaptation_gain_inverse
        free = gain_inv > 0
        if np.any(delta[~free] != 0.0):
            return math.inf
        d = delta[free]
        return 0.5 * float(np.sum(d * d / gain_inv[free]))

    def deviation(self) -> float:
        """‖Θ̂ − Θ₀‖ in typical magnitudes, √Σ_j((Θ̂_j − Θ₀_j)/θ_c(j))² (dimensionless, ≤ R)."""
        return self._deviation(self._theta_hat)

    def _deviation(self, theta: Array) -> float:
        if self._all_adapted:
            d = (theta - self._theta0) / self._scale
        else:
            d = (theta - self._theta0)[self._adapted] / self._scale[self._adapted]
        return math.sqrt(float(d @ d))

    # ------------------------------------------------------------------ episode protocol

    def reset(self) -> None:
        """Start of an episode: Θ̂ is kept (``keep_estimate``) or set back to Θ₀."""
        if self.config.keep_estimate:
            self._apply_pending(1)
        else:
            self._theta_hat = self._theta0.copy()
        self._pending = None
        self._pending_tick = -1
        self._warmup = self._warmup_factor(0)
        self._terms.reset()
        self._residual = np.zeros(self._n)
        self._diagnostics = {}
        self._diagnostic_record = None
        self._torque_filter.reset()

    def reset_learning(self) -> None:
        """Forget what was learnt: Θ̂ = Θ₀ (``env.reset(options={"reset_learning": True})``)."""
        self._theta_hat = self._theta0.copy()
        self._pending = None
        self._pending_tick = -1
        self._projections = 0

    def end_episode(self) -> None:
        return None

    def diagnostics(self) -> dict[str, float]:
        """Scalars of the last :meth:`compute`.

        lyapunov_s: ½(sᵀĤs + βΔF_φ²) (J), Ĥ = H(q; Θ̂): V of eq. (43) without the ΔΘ term,
            which needs the true Θ (see :meth:`parameter_lyapunov`).
        residual_norm, tangent_residual_norm: ‖s‖, ‖s₀‖ (rad/s).
        delta_impulse: ΔF_φ (N·m·s).
        parameter_deviation: :meth:`deviation` (dimensionless).
        projections: number of ticks so far on which the projection was active.
        torque_prediction_error: ‖e‖ (N·m) of the composite torque term (when it is on).

        Built here from what :meth:`compute` kept (the env asks once per policy step, the
        controller computes every tick), with the values computing them at the tick gives.
        """
        if self._diagnostics is None:
            self._diagnostics = self._build_diagnostics()
        return dict(self._diagnostics)

    def _build_diagnostics(self) -> dict[str, float]:
        """The diagnostics of the last :meth:`compute` from its record."""
        assert self._diagnostic_record is not None
        q, s, s_s, s0_s0, delta_impulse, theta, projections, torque_error = self._diagnostic_record
        kinetic = self._model.kinetic_energy_regressor(q, s)
        s_h_s = 2.0 * float(kinetic @ theta[: 10 * self._n])
        diagnostics = {
            "lyapunov_s": 0.5 * (s_h_s + self.config.beta * delta_impulse**2),
            "residual_norm": math.sqrt(s_s),  # = np.linalg.norm(s), bit for bit
            "tangent_residual_norm": math.sqrt(s0_s0),
            "delta_impulse": delta_impulse,
            "parameter_deviation": self._deviation(theta),
            "projections": float(projections),
        }
        if torque_error is not None:
            diagnostics["torque_prediction_error"] = torque_error
        return diagnostics

    # ------------------------------------------------------------------ control

    def _warmup_factor(self, tick: int) -> float:
        """w_k = min(1, (k + 1)Δt / T_w): positive from the first tick, non-decreasing."""
        warmup = self.config.warmup_time
        return 1.0 if warmup <= 0 else min(1.0, (tick + 1) * self._dt / warmup)

    def _apply_pending(self, ticks: int) -> None:
        """Θ̂ ← Π(Θ̂ − ticks·Δt·Γ⁻¹Yᵀs), eq. (39) by explicit Euler, then the projection."""
        if self._pending is None or ticks <= 0:
            return
        theta = self._next_theta_buffer()
        table = self._parameter_table
        projected = kernels.apply_update(
            self._theta_hat,
            self._pending,
            ticks * self._dt,
            table[kernels.NOMINAL],
            table[kernels.SCALE],
            table[kernels.ADAPTED],
            self._all_adapted,
            self.config.max_deviation,
            theta,
        )
        if projected:
            self._projections += 1
        self._theta_hat = theta
        self._pending = None

    def _next_theta_buffer(self) -> Array:
        """The buffer the next Θ̂ is written to (never the current Θ̂)."""
        first, second = self._theta_buffers
        return second if self._theta_hat is first else first

    def compute(self, state: ControlState, reference: ReferencePoint) -> JointVector:
        """u = YΘ̂ − J_φᵀ(f_φ,d − γΔF_φ) − λH₀s + ξJ_xᵀJ_x q̇_r (N·m), and the update of Θ̂.

        The arithmetic after the decomposition and the regressors is one compiled call
        (:func:`~ortho_gym.baselines.adaptive_kernels.adaptive_tick`, bit-identical to the
        numpy it replaces), which also makes the last tick's update of Θ̂ first. In an env
        on a plane, a sphere, a cylinder or a panel the whole of this method runs compiled
        instead, a policy step in one call (:meth:`tick_arrays`,
        :func:`~ortho_gym.baselines.adaptive_kernels.adaptive_law`), with the same values.
        """
        tick = state.tick
        ticks = 0  # ticks of the last tick's update still to apply to Θ̂
        if self._pending is not None:
            if tick > self._pending_tick:
                ticks = tick - self._pending_tick
            elif tick < self._pending_tick:  # a new episode without reset()
                ticks = 1
        cfg = self.config
        flt = self._torque_filter
        flags = self._flags | (kernels.SLOT if flt.slot else 0)
        if not self._fast_regressors:
            self._apply_pending(ticks)
            ticks = 0
        try:
            if self._fast_regressors:
                # x, J_x, J̇_x and H₀ without the C and g that tick_terms adds (not needed)
                q, dq, x, jac, jac_dot, mass = self._model._tick_inertia_terms(state.q, state.dq)
                dec = self._terms.decompose(state, reference, x, jac, jac_dot)
                dq_r = dec.nominal_velocity
                eps, *blocks = self._model._tick_regressor_blocks(
                    q, dq, dq_r, dec.nominal_acceleration, self._torque_on
                )
                flags |= kernels.ASSEMBLE
            else:
                dec, terms = self._terms.tick(state, reference)
                q, dq, jac, mass = (
                    np.asarray(state.q, float),
                    terms.dq,
                    terms.jacobian,
                    terms.mass_matrix,
                )
                dq_r = dec.nominal_velocity
                eps, blocks = 0.0, [dq_r.reshape(1, -1)] * 6  # blocks not read
                self._public_regressors(q, dq, dq_r, dec.nominal_acceleration, flt.slot)
        except BaseException:
            self._apply_pending(ticks)  # the last tick's update is made whatever happens
            raise
        warmup_time = cfg.warmup_time  # _warmup_factor(tick), inline
        self._warmup = 1.0 if warmup_time <= 0 else min(1.0, (tick + 1) * self._dt / warmup_time)
        # the filters run from the first tick; the term acts from t = T_w
        if self._torque_on and (tick + 1) * self._dt >= warmup_time:
            flags |= kernels.TORQUE_ACTIVE
        started = flt.started
        if started:
            flags |= kernels.FILTER_STARTED
        theta = self._next_theta_buffer() if ticks > 0 else self._theta_hat
        s = dec.residual
        u, projected, finite, error_norm, s_s, s0_s0 = kernels.adaptive_tick(
            self._work,
            flags,
            *blocks,
            eps,
            self._theta_hat,
            theta,
            ticks * self._dt,
            self._pending_buffer,
            self._parameter_table,
            self._gain_vector,
            mass,  # the nominal model's H₀(q)
            jac,
            dq,
            dec.normal,
            dq_r,
            s,
            dec.residual_tangent,
            float(reference.joint_force) - cfg.gamma * dec.delta_impulse,
            dec.normal_norm,
            float(state.force),
            self._warmup,
            flt.vectors,
        )
        if ticks > 0:
            self._theta_hat = theta
            if projected:
                self._projections += 1
        if self._torque_on:
            flt.started = True
            flt.slot = not flt.slot
            if started:
                self._torque_error = error_norm
        # a non-finite state must not poison an estimate that outlives the episode
        self._pending = self._pending_buffer if finite else None
        self._pending_tick = tick
        self._residual = s.copy()
        self._diagnostics = None
        self._diagnostic_record = (
            q.copy(),
            self._residual,
            s_s,
            s0_s0,
            dec.delta_impulse,
            self._theta_hat,
            self._projections,
            self._torque_error if self._torque_on else None,
        )
        return u

    def observe_applied(self, torque: JointVector) -> None:
        """The env's report of the torque τ_a (N·m, (n,)) the plant received at the tick it
        just ran (:meth:`compute`'s u plus the residual, after the torque limits and the
        actuation delay line): the composite term's filtered torque at the next tick uses
        τ_a − ξJ_xᵀJ_x q̇ + f J_φ instead of u − ξJ_xᵀJ_x q̇ + f J_φ (see the module
        docstring). Without a report the law takes its own u; τ_a = u leaves every value
        unchanged, bit for bit. Raises ``ValueError`` for a shape other than (n,)."""
        if np.shape(torque) != (self._n,):
            raise ValueError(
                f"the applied torque must have shape ({self._n},), got {np.shape(torque)}"
            )
        self._torque_filter.vectors[kernels.LAST_APPLIED] = torque

    def tick_arrays(self) -> AdaptiveTickArrays | None:
        """What a compiled tick loop needs to run :meth:`compute` with Pinocchio's C++
        functions (:func:`~ortho_gym.baselines.adaptive_kernels.adaptive_law`): the nominal
        model's objects for compiled code, the tip surface, the law's parameters, its state
        (what ``compute`` keeps between ticks) and buffers, and the controller's own arrays
        (workspace, Θ̂ buffers, pending update, filter vectors), which the loop updates in
        place. None when the tip surface is not one of the package's plane, sphere, cylinder
        or panel, the model is not a ``RobotModel`` whose C++ objects can be reached, or
        ``compute`` is overridden. After the loop, call :meth:`ticks_computed` with the same
        arrays."""
        if (
            self._law_surface is None
            or not self._fast_regressors
            or type(self).compute is not AdaptiveController.compute
        ):
            return None
        if self._law_buffers is None:
            model = self._model
            handles, free = model._compiled_handles(), model._compiled_handles(free=True)
            if handles is None or free is None:
                return None
            n = self._n
            self._law_buffers = (
                handles.model, handles.data, free.model, free.data, handles.frame,
                *capi_workspace(n),
            )  # fmt: skip
            self._law_work = (
                np.empty((6, n)), np.empty((n, n)), np.empty((8, n)), np.empty((4, n)),
                np.empty((6, n, 10 * n)), np.zeros(n),
            )  # fmt: skip
            self._law_q = np.zeros(n)
        first, second = self._theta_buffers
        theta_row = 1 if self._theta_hat is first else 2 if self._theta_hat is second else 0
        if theta_row == 0:
            self._theta_table[0] = self._theta_hat
        flt = self._torque_filter
        last_tick, last_force, impulse = self._terms.integrator_state()
        state = np.zeros(kernels.STATE_SIZE)
        state[kernels.STATE_LAST_TICK : kernels.STATE_IMPULSE + 1] = last_tick, last_force, impulse
        state[kernels.STATE_PENDING_TICK] = self._pending_tick
        state[kernels.STATE_PENDING] = 1.0 if self._pending is not None else 0.0
        state[kernels.STATE_THETA] = theta_row
        state[kernels.STATE_PROJECTIONS] = self._projections
        state[kernels.STATE_STARTED] = 1.0 if flt.started else 0.0
        state[kernels.STATE_SLOT] = 1.0 if flt.slot else 0.0
        state[kernels.STATE_TORQUE_ERROR] = self._torque_error
        return AdaptiveTickArrays(
            *self._law_buffers, *self._law_surface, self._law_parameters, state,
            *self._law_work, self._work, self._parameter_table, self._gain_vector,
            self._theta_table, self._pending_buffer, flt.vectors, self._law_q,
        )  # fmt: skip

    def ticks_computed(self, arrays: AdaptiveTickArrays, last_tick: int | None) -> None:
        """After a compiled loop ran :meth:`compute`'s law with ``arrays``: what ``compute``
        keeps between ticks (integrator, pending update, Θ̂, projections, torque filter)
        and, when it computed a tick (``last_tick``, the last; None: none), that tick's
        diagnostics record, as :meth:`compute` leaves them."""
        state = arrays.state
        self._terms.set_integrator_state(
            int(state[kernels.STATE_LAST_TICK]),
            float(state[kernels.STATE_LAST_FORCE]),
            float(state[kernels.STATE_IMPULSE]),
        )
        self._pending = self._pending_buffer if state[kernels.STATE_PENDING] != 0.0 else None
        self._pending_tick = int(state[kernels.STATE_PENDING_TICK])
        theta_row = int(state[kernels.STATE_THETA])
        if theta_row:  # (row 0: Θ̂ is unchanged, the copy's original stays)
            self._theta_hat = self._theta_buffers[theta_row - 1]
        self._projections = int(state[kernels.STATE_PROJECTIONS])
        flt = self._torque_filter
        flt.started = state[kernels.STATE_STARTED] != 0.0
        flt.slot = state[kernels.STATE_SLOT] != 0.0
        self._torque_error = float(state[kernels.STATE_TORQUE_ERROR])
        if last_tick is None:
            return
        self._warmup = float(state[kernels.STATE_WARMUP])
        self._residual = arrays.rows[6].copy()
        self._diagnostics = None
        self._diagnostic_record = (
            self._law_q.copy(),
            self._residual,
            float(state[kernels.STATE_S_S]),
            float(state[kernels.STATE_S0_S0]),
            float(state[kernels.STATE_DELTA_IMPULSE]),
            self._theta_hat,
            self._projections,
            self._torque_error if self._torque_on else None,
        )

    def _public_regressors(
        self, q: JointVector, dq: JointVector, dq_r: JointVector, ddq_r: JointVector, slot: bool
    ) -> None:
        """Y, and Y_p, Y_r into their slot, from a DynamicsModel's public methods."""
        model, work = self._model, self._work
        work[kernels.REGRESSOR] = model.regressor(q, dq, dq_r, ddq_r)
        if self._torque_on:
            k = 2 if slot else 0
            work[kernels.SLOT_MOMENTUM + k] = model.momentum_regressor(q, dq)
            work[kernels.SLOT_RATE + k] = model.momentum_rate_regressor(q, dq)


class _TorqueFilter:
    """The filtered regressor W and torque τ_f of the composite torque term, in discrete time.

    With a = λ_f Δt and the tick-k quantities p_k = Y_p,k Θ (momentum), Y_r,k, and the torque
    τ_k = τ_a,k − ξ J_xᵀJ_x q̇_k + J_xᵀ∇φ f_{k+1} that acts over tick k (τ_a,k the torque the
    plant received, :meth:`AdaptiveController.observe_applied`, else u_k; f_{k+1} is the
    sensor reading of the next tick), the plant obeys (p_{k+1} − p_k)/Δt + Y_r,k Θ ≈ τ_k. The
    first-order filter y_k = (1 − a) y_{k−1} + a x_{k−1} of both sides gives exactly

        W_k Θ = τ_f,k,   W_k = λ_f (Y_p,k − P_k) + R_k,

    P, R, τ_f the filters of Y_p, Y_r, τ (started at P = Y_p, R = 0, τ_f = 0 on the first
    tick of an episode): no acceleration is needed.
    """

    def __init__(self, work: Array, n: int) -> None:
        #: the controller's workspace, whose P and R rows this filter owns
        self.work = work
        #: τ_f, the last tick's applied torque, contact row and tip-friction torque (rows
        #: :data:`~ortho_gym.baselines.adaptive_kernels.TORQUE_FILTER` …)
        self.vectors = np.zeros((kernels.FILTER_VECTORS, n))
        self.started = False
        #: which slot of the workspace this tick's Y_p, Y_r go to (the other holds the last)
        self.slot = False

    def reset(self) -> None:
        """A new episode: the filters start again at the next tick (P = Y_p, R = 0, τ_f = 0)."""
        self.started = False
        self.work[kernels.RATE_FILTER] = 0.0
        self.vectors[kernels.TORQUE_FILTER] = 0.0
