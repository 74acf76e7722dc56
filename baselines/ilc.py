"""Iterative learning control under a geometric endpoint constraint, eqs. (46)–(50).

The controller repeats one task trial after trial and improves a torque memory u_k(t) (n per
tick) and a force memory σ_k(t) (one per tick) from the errors of the trial before. It uses no
inertia, Coriolis or gravity model in the loop: only the surface geometry through the model's
*kinematics* (x(q), J_x(q), hence J_φ and Q), the measured joint state and the measured
contact force. Equation numbers are those of Arimoto et al. (``docs/ilc.md`` has the full
derivation, the measurements behind every default and the ablations).

Control law
-----------
Forces are joint-space forces f_φ = ν(q) f_tip (N·m), ν(q) = ‖J_xᵀ∇φ‖ (m/rad), as in
:mod:`ortho_gym.baselines.orthogonal`. At tick t of trial k::

    v = u_k(t) − A Δq − B₁ q̇ + J_φᵀ(q_d(t)) σ_k(t) + J_φᵀ(q) (γ ΔF_φ − f_φ,d(t))      (49′)

* ``u_k − AΔq − B₁q̇ + J_φᵀσ_k`` is eq. (49); B₁ acts on q̇ as printed, so that B = B₀ + B₁ is
  the damping of eq. (50).
* σ_k acts along the joint-space normal of the *desired* posture, J_φ(q_d(t)) (kinematics of
  the reference), not of the measured one: σ learns the normal share of the gravity load, a
  joint-space torque that does not turn with J_φ(q); applied along J_φ(q) it adds the
  tangential stiffness −σ Q ∂J_φ/∂q, of the size of that load times the curvature of the
  joint-space normal, which the update does not know about (``force_direction="measured"``,
  eq. (49) as printed, is 400× worse at trial 10 of PolishSphere).
* −J_φᵀ f_φ,d is the task's force as a feedforward (no dynamics): in the paper's variables it
  is σ₀ = −f_φ,d, and the stored memory σ_k is the learned correction (0 at the first trial;
  ``force_feedforward=False`` starts from σ₀ = 0). It acts along J_φ(q), like the contact
  force it balances.
* γΔF_φ, ΔF_φ = ∫(f_φ − f_φ,d)dt (N·m·s), is a within-trial impulse feedback, the force
  counterpart of A (γ = 0 is eq. 49). With u₀ = 0 the arm's weight rests on the tip (52 N at
  the start of PolishSphere): without γ, trials 1–29 of PolishSphere end on the 50 N limit.

Learning updates (at :meth:`LearningController.end_episode`)
-------------------------------------------------------------
With e_k(t) = P(q_k) Δq_k the tangent position error recorded during trial k (P below),
ė_k = de_k/dt (central differences of the record), Q(q_k) the tangent projector of eq. (11),
Q_S = I − J_φᵀ(J_φS⁻¹J_φᵀ)⁻¹J_φS⁻¹ its force-neutral (S⁻¹-metric) counterpart (below) and the
records read δ ticks ahead (``lead``)::

    u_{k+1}(t) = 𝒬[(1 − ε) u_k(t) − Q_S(q_k) (Φ ė_k + Φ_p e_k)(t + δ)]                   (46′)
    σ_{k+1}(t) = 𝒬[(1 − ε) σ_k(t) + ψ (Δf_φ,k + γ ΔF_φ,k)(t + δ)]                         (47′)

No setting of this controller is eqs. (46)–(47) exactly: ė is always the derivative of the
recorded PΔq (central differences), not the measured Q(q_k)Δq̇_k, the outer projection
(``"inertia"`` or ``"euclidean"``) is always applied, and −J_φᵀf_φ,d is a feedforward
outside σ. The closest settings (``tangent_error="joint"``, ``position_learning=0``,
``impulse_feedback=0``, ``forgetting=0``, ``lead=0``, ``filter_cutoff=0``,
``update_projection="euclidean"``) differ from eq. (46) by the term ṖΔq and from eq. (49)
by the force feedforward and, with ``force_direction="desired"``, by the direction of σ.
The paper's law exactly is ``ilc_paper`` (:mod:`ortho_gym.baselines.ilc_paper`, measured in
``docs/paper_laws.md``). The extensions, each measured in ``docs/ilc.md``:

* **PD-type update Φ_p.** QΔq̇ cannot see a constant error (the gravity sag). For one mode of
  the linearised plant G(s) = (H s² + B s + A)⁻¹ (torque → Δq), Φ = B₁ and Φ_p = A map the
  memory error through 1 − (A + B₁s)G = (H s² + B₀s)G, of modulus < 1 at every frequency
  when B² − B₀² ≥ 2AH (ζ ≥ 1/√2 per mode) and ≈ (ω_signal/ω)² at low frequencies; scaling
  both by κ ∈ (0, 1] keeps the bound (a convex combination with 1). The update learns the
  trial's feedback torque ("feedback-error learning"), and eq. (47′) does the same for the
  impulse feedback, so the feedback does not slow the learning.
* **ė = d(PΔq)/dt, not PΔq̇.** The two differ by ṖΔq, and Δq has a normal part (the tip sinks
  f/k into the compliant surface), so PΔq̇ carries a spurious velocity error at which the PD
  update stops with PΔq ≠ 0 (a 2.5 µm floor on PlanarCircle).
* **Tip-consistent tangent error P** (``tangent_error="tip"``): the oblique projector
  P = I − w J_φ with J_x w ∥ n_d (w = J_x⁺ n_d scaled to J_φ w = 1) removes from Δq exactly a
  motion of the tip along the surface normal, so J_x PΔq is the tangential tip error the
  metrics measure. The Euclidean Q (``"joint"``) leaves the sinking's tangential image
  J_x J_φᵀ(J_φΔq): the learning stops at ``hybrid``'s floor (0.055 mm on PlanarCircle).
* **Outer, force-neutral projection** (``update_projection="inertia"``): the update is
  projected once more, u ← u − a (aᵀS⁻¹u)/(aᵀS⁻¹a), a = J_φᵀ(q_k)/‖J_φ‖, so that
  J_φ S⁻¹ u = 0: with A = ω²S the quasi-static contact force does not respond to u (near home,
  S = H, the constrained dynamics neither), and the normal direction is left to σ alone. The
  PD update S(2ζω ė + ω² e), J_φ e = 0, is already (nearly) of this form. The Euclidean
  u − a(aᵀu) (``"euclidean"``, the earlier default) instead *removes* a normal torque aᵀu that
  the next trial then misses as a force: harmless on PlanarCircle/PolishSphere, but on the
  Panda (WriteBoard: u ≈ 100 N·m on the nearly parallel joints 1 and 3) trial 1 pressed 28 N
  and lost contact, and on GrindCylinder trial 1 hit the 50 N limit at 7 ms.
* **Zero-phase Q-filter 𝒬**: a Butterworth low-pass run forwards and backwards
  (``scipy.signal.sosfiltfilt``, even extension at the ends) over the whole memory after each
  update. Its gain is real and in [0, 1], so it keeps the bound above where it holds and cuts
  the high frequencies (contact resonance, discretisation, the one-tick delay, sensor noise)
  where |1 − LG| ≥ 1 and a plain update accumulates from trial to trial. A 4th-order 10 Hz
  cut-off is flat enough below 2 Hz for the standard form 𝒬[u + Le] to leave no visible
  error (a 2nd-order 5 Hz one left 0.46 µm and 1.1 mN on PlanarCircle).
* **Forgetting ε** (default 0) trades a steady error for robustness; **lead δ** (default 1
  tick): the torque applied at tick t first shows in the state at t + 1 (δ = 0 changes the
  figures by about 1 %).

Gains
-----
The joint gains are shaped once, at construction, by the inertia S = H(q_home) of the *nominal*
model (a constant symmetric positive-definite gain matrix: a gain design choice, like tuning a
PD gain per joint; no dynamics model runs in the loop)::

    A = ω² S (N·m/rad),  B₁ = 2 ζ ω S (N·m·s/rad),  Φ = κ_d B₁,  Φ_p = κ_p A

so that every *mode* near the home posture, the iiwa wrist (H₇₇ ≈ 1e-3 kg·m²) included, gets
the bandwidth ω and the damping ratio ζ: the closed loop H q̈ + B₁ q̇ + A q has the rates
ω²μ⁻¹, 2ζωμ⁻¹ with μ the generalised eigenvalues of (H(q), S), 0.84–1.29 along PolishSphere
(constrained), so B₁Δt/H ≤ 0.21 at 1 kHz. ``inertia_shaping="diagonal"`` (S = diag H(q_home))
learns as well on both tasks but leaves μ ∈ [0.10, 2.05] on the iiwa: its most coupled mode
gets B₁Δt/μS ≈ 1.7, a tick-to-tick alternating mode near the explicit limit 2.
ψ is dimensionless (σ and f_φ are both N·m); the quasi-static response of f_φ to σ is −1,
so 1 − ψ is the per-trial factor of the force error.

Memories persist across :meth:`~LearningController.reset`;
:meth:`~LearningController.reset_learning` clears them;
:meth:`~LearningController.save` / :meth:`~LearningController.load` store them in ``.npz``
together with the task identity.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.signal import butter, sosfiltfilt

from ortho_gym.constraint import MIN_NORMAL_NORM, check_normal_norm
from ortho_gym.reference.task import ReferencePoint
from ortho_gym.surfaces.base import grad_hess
from ortho_gym.surfaces.description import law_surface
from ortho_gym.surfaces.primitives import _DEGENERATE, sphere_of
from ortho_gym.type_aliases import Array, JointMatrix, JointVector, Vec3

from .base import (
    INERTIA_SHAPINGS,
    ControllerContext,
    ControlState,
    check_finite_gain,
    home_inertia_shaping,
    trial_ticks,
)
from .ilc_kernels import (
    DONE,
    MISSED,
    NEEDS_DESIRED,
    NEEDS_GRADIENT,
    NORM,
    ilc_parameters,
    ilc_state,
    ilc_tick,
    lstsq_workspace,
)
from .memory_files import (
    MemoryPersistence,
    read_memory_file,
    write_memory_file,
)

#: Format number written into saved memories.
MEMORY_FORMAT = 1

_FORCE_DIRECTIONS = ("desired", "measured")
_TANGENT_ERRORS = ("tip", "joint")
_UPDATE_PROJECTIONS = ("inertia", "euclidean")


@dataclass(frozen=True)
class LearningConfig:
    """Gains and learning options of the iterative learning controller.

    Attributes
    ----------
    bandwidth : float
        ω (rad/s) of the joint PD loop: A = ω² S, B₁ = 2ζω S, S the inertia shaping.
    damping_ratio : float
        ζ (-) of the joint PD loop. The PD update is monotone for ζ ≥ √(μ/2) per mode, μ the
        ratio of the constrained inertia to S (μ ≤ 1.29 with ``"full"`` shaping on the iiwa7,
        2.05 with ``"diagonal"``).
    velocity_learning : float
        κ_d ∈ [0, 1]: Φ = κ_d B₁ (N·m·s/rad), the gain of eq. (46).
    position_learning : float
        κ_p ∈ [0, 1]: Φ_p = κ_p A (N·m/rad), the PD-type extension (0 = eq. 46).
    force_learning : float
        ψ ∈ [0, 2) of eq. (47) (-): the force error is multiplied by about 1 − ψ per trial.
    force_feedforward : bool
        Apply −J_φᵀ f_φ,d (σ₀ = −f_φ,d in the paper's variables); False starts from σ₀ = 0.
    impulse_feedback : float
        γ ≥ 0 (1/s) of the within-trial impulse feedback +J_φᵀ γ ΔF_φ (0 = eq. 49).
    filter_cutoff : float
        Cut-off (Hz) of the zero-phase Butterworth Q-filter, below the Nyquist frequency;
        0 turns the filter off.
    filter_order : int
        Order (1–8) of the Butterworth filter (run twice, forwards and backwards).
    forgetting : float
        ε ∈ [0, 1): the memories are multiplied by 1 − ε at every update.
    lead : int
        δ ≥ 0 (ticks): the update at tick t uses the errors recorded at t + δ.
    inertia_shaping : str
        ``"full"``: S = H(q_home); ``"diagonal"``: S = diag H(q_home) (both computed once).
    force_direction : str
        ``"desired"``: σ acts along J_φ(q_d(t)); ``"measured"``: along J_φ(q), as printed.
    tangent_error : str
        ``"tip"``: the oblique, tip-consistent projection of Δq; ``"joint"``: QΔq, eq. (46).
    update_projection : str
        ``"inertia"``: the outer projection removes a normal torque so that J_φ S⁻¹ u = 0
        (force-neutral for A = ω²S); ``"euclidean"``: J_φ u = 0 (Q u, the earlier default).
    memory_file : str or None
        ``.npz`` path: loaded at construction when it exists, written (atomically) after
        every update, so that learning resumes in another process.
    """

    bandwidth: float = 60.0
    damping_ratio: float = 1.5
    velocity_learning: float = 1.0
    position_learning: float = 1.0
    force_learning: float = 0.4
    force_feedforward: bool = True
    impulse_feedback: float = 20.0
    filter_cutoff: float = 10.0
    filter_order: int = 4
    forgetting: float = 0.0
    lead: int = 1
    inertia_shaping: str = "full"
    force_direction: str = "desired"
    tangent_error: str = "tip"
    update_projection: str = "inertia"
    memory_file: str | None = None

    def __post_init__(self) -> None:
        check_finite_gain("bandwidth", self.bandwidth, positive=True)
        check_finite_gain("damping_ratio", self.damping_ratio, positive=True)
        for name in ("velocity_learning", "position_learning"):
            _check_range(name, getattr(self, name), 0.0, 1.0, upper_open=False)
        _check_range("force_learning", self.force_learning, 0.0, 2.0, upper_open=True)
        check_finite_gain("impulse_feedback", self.impulse_feedback)
        check_finite_gain("filter_cutoff", self.filter_cutoff)
        _check_int("filter_order", self.filter_order, 1, 8)
        _check_range("forgetting", self.forgetting, 0.0, 1.0, upper_open=True)
        _check_int("lead", self.lead, 0, None)
        if not isinstance(self.force_feedforward, bool):
            raise ValueError(f"force_feedforward must be a bool, got {self.force_feedforward!r}")
        if self.inertia_shaping not in INERTIA_SHAPINGS:
            raise ValueError(
                f"inertia_shaping must be one of {INERTIA_SHAPINGS}, got {self.inertia_shaping!r}"
            )
        if self.force_direction not in _FORCE_DIRECTIONS:
            raise ValueError(
                f"force_direction must be one of {_FORCE_DIRECTIONS}, got {self.force_direction!r}"
            )
        if self.tangent_error not in _TANGENT_ERRORS:
            raise ValueError(
                f"tangent_error must be one of {_TANGENT_ERRORS}, got {self.tangent_error!r}"
            )
        if self.update_projection not in _UPDATE_PROJECTIONS:
            raise ValueError(
                f"update_projection must be one of {_UPDATE_PROJECTIONS}, "
                f"got {self.update_projection!r}"
            )
        if self.memory_file is not None and not isinstance(self.memory_file, str):
            raise ValueError(f"memory_file must be a path string or None, got {self.memory_file!r}")

    def gain_vector(self) -> Array:
        """Every setting but ``memory_file`` as numbers: what a saved memory must match."""
        return np.array(
            [
                self.bandwidth,
                self.damping_ratio,
                self.velocity_learning,
                self.position_learning,
                self.force_learning,
                float(self.force_feedforward),
                self.impulse_feedback,
                self.filter_cutoff,
                float(self.filter_order),
                self.forgetting,
                float(self.lead),
                float(INERTIA_SHAPINGS.index(self.inertia_shaping)),
                float(_FORCE_DIRECTIONS.index(self.force_direction)),
                float(_TANGENT_ERRORS.index(self.tangent_error)),
                float(_UPDATE_PROJECTIONS.index(self.update_projection)),
            ]
        )


def _check_range(name: str, value: float, low: float, high: float, *, upper_open: bool) -> None:
    check_finite_gain(name, value)
    if value < low or value > high or (upper_open and value == high):
        bracket = ")" if upper_open else "]"
        raise ValueError(f"{name} must be in [{low:g}, {high:g}{bracket}, got {value!r}")


def _check_int(name: str, value: object, low: int, high: int | None) -> None:
    if not isinstance(value, int) or isinstance(value, bool):
        raise ValueError(f"{name} must be an int, got {value!r}")
    if value < low or (high is not None and value > high):
        limits = f"in [{low}, {high}]" if high is not None else f"≥ {low}"
        raise ValueError(f"{name} must be {limits}, got {value!r}")


class LearningTickArrays(NamedTuple):
    """:meth:`LearningController.tick_arrays`: the model's kinematic chain (the fields of
    :class:`~ortho_gym.robot.model.KinematicChain`), the tip surface (a sphere's R, p, or a
    plane's constant ∇φ, or for a cylinder or a panel its description, empty otherwise:
    the loop computes ∇φ with :func:`~ortho_gym.surfaces.compiled.surface_grad_hess`), then
    the arrays of :func:`~.ilc_kernels.ilc_tick` in its order."""

    rotations: Array
    translations: Array
    axes: Array
    tip: Array
    use_sphere: bool
    sphere_rotation: Array
    sphere_origin: Array
    gradient: Array
    surface: Array
    parameters: Array
    state: Array
    torque_memory: Array
    force_memory: Array
    stiffness: Array
    damping: Array
    desired_postures: Array
    desired_normals: Array
    rec_e: Array
    rec_normal: Array
    rec_f: Array
    seen: Array
    lapack: Array
    lapack_int: Array


@dataclass(frozen=True)
class TrialRecord:
    """Figures of one finished trial, from the controller's own records.

    Attributes
    ----------
    trial : int
        Index k of the trial (0 = the first after the memories were cleared).
    ticks : int
        Control ticks recorded (fewer than ``n_ticks`` when the trial ended early).
    rms_tangent_error : float
        RMS over the ticks of ‖PΔq‖ (rad).
    rms_force_signal : float
        RMS of the force learning signal Δf_φ + γΔF_φ (N·m).
    """

    trial: int
    ticks: int
    rms_tangent_error: float
    rms_force_signal: float


class LearningController(MemoryPersistence):
    """Eqs. (46)–(50): iterative learning of the torque and force memories u_k(t), σ_k(t).

    Parameters
    ----------
    context : ControllerContext
        Uses ``model`` (kinematics; ``home`` and H(q_home) once, for the gains),
        ``tip_surface``, ``time_step``, ``n_ticks`` (the memory length) and ``task_id``.
    config : LearningConfig, optional
        Gains and options (defaults: :class:`LearningConfig`).

    Raises
    ------
    ValueError
        On ``n_ticks < 2``, an episode too short for the Q-filter, a cut-off above the Nyquist
        frequency, or a ``memory_file`` that holds a memory for another task.
    """

    name = "ilc"

    def __init__(self, context: ControllerContext, config: LearningConfig | None = None) -> None:
        self.context = context
        self.config = config or LearningConfig()
        cfg = self.config
        model = context.model
        self._model = model
        self._n = int(model.n)
        self._n_ticks = trial_ticks(context)
        self._dt = float(context.time_step)
        shaping = home_inertia_shaping(model, cfg.inertia_shaping)
        #: The gain shaping S (kg·m², n×n): H(q_home) or its diagonal, computed once.
        self.inertia_scale: JointMatrix = shaping
        #: A = ω²S (N·m/rad), B₁ = 2ζωS (N·m·s/rad); Φ_p = κ_p A, Φ = κ_d B₁.
        self.stiffness: JointMatrix = cfg.bandwidth**2 * shaping
        self.damping: JointMatrix = 2.0 * cfg.damping_ratio * cfg.bandwidth * shaping
        self.position_gain: JointMatrix = cfg.position_learning * self.stiffness
        self.velocity_gain: JointMatrix = cfg.velocity_learning * self.damping
        self._inverse_scale: JointMatrix = np.linalg.inv(shaping)
        self._sos = self._design_filter()
        self._tip_surface = context.tip_surface
        self._kinematics = getattr(model, "tip_position_jacobian", None)
        self._sphere = sphere_of(self._tip_surface)
        # for tick_arrays: the tip surface of the compiled law and the model's chain
        self._law_surface = law_surface(self._tip_surface)
        chain_of = getattr(model, "kinematic_chain", None)
        self._chain = chain_of() if chain_of is not None else None
        self._no_sphere = (np.eye(3), np.zeros(3))
        self._no_gradient = np.zeros(3)
        self._no_surface = np.zeros((0, 3))
        self._no_jacobian = np.zeros((3, self._n))
        self._lapack, self._lapack_int = lstsq_workspace(3, self._n)
        self._desired_direction = cfg.force_direction == "desired"
        self._parameters = ilc_parameters(
            self._dt,
            MIN_NORMAL_NORM,
            _DEGENERATE,
            cfg.impulse_feedback,
            cfg.force_feedforward,
            self._desired_direction,
            cfg.tangent_error == "tip",
        )
        self._desired_postures = np.full((self._n_ticks, self._n), np.nan)
        self._desired_normals = np.zeros((self._n_ticks, self._n))
        self.history: list[TrialRecord] = []
        #: The last tick computed, whose records :meth:`diagnostics` reports (None: none).
        self._last_tick: int | None = None
        self.reset_learning()
        if cfg.memory_file is not None and Path(cfg.memory_file).exists():
            self.load(cfg.memory_file)

    # ------------------------------------------------------------------ memories
    @property
    def torque_memory(self) -> Array:
        """u_k(t) (n_ticks, n), N·m (a copy)."""
        return self._u.copy()

    @property
    def force_memory(self) -> Array:
        """σ_k(t) (n_ticks,), N·m (a copy); with ``force_feedforward`` σ₀ = −f_φ,d is not in it."""
        return self._sigma.copy()

    def reset_learning(self) -> None:
        """Clear the memories (u₀ = 0, σ₀ = 0 plus the feedforward), the trial count, history."""
        self._u = np.zeros((self._n_ticks, self._n))
        self._sigma = np.zeros(self._n_ticks)
        self._trial = 0
        self.history = []
        self.reset()

    # ------------------------------------------------------------------ protocol
    def reset(self) -> None:
        """Start of a trial: the memories are kept, the trial's records are cleared."""
        # the impulse integrator of OrthogonalTerms (no tick seen), the kernel's last ‖a‖ and
        # its guess whether the next tick misses the desired-normal cache
        self._state = ilc_state()
        self._rec_e = np.zeros((self._n_ticks, self._n))
        self._rec_normal = np.zeros((self._n_ticks, self._n))
        self._rec_f = np.zeros(self._n_ticks)
        self._seen = np.zeros(self._n_ticks, dtype=bool)
        self._last_tick = None

    def compute(self, state: ControlState, reference: ReferencePoint) -> JointVector:
        """Joint torque v of eq. (49′) (N·m, shape (n,)); records the errors of tick t.

        One compiled call (:func:`~ortho_gym.baselines.ilc_kernels.ilc_tick`) after the
        model's x(q), J_x(q) (and J_x(q_d) the first time a tick meets its q_d).
        """
        tick = int(state.tick)
        q_d = reference.q
        kernel_state = self._state
        desired_jacobian, have_desired = self._no_jacobian, False
        if self._desired_direction and kernel_state[MISSED]:  # this tick likely misses too
            desired_jacobian, have_desired = self._model.tip_jacobian(q_d), True
        if self._kinematics is not None:
            position, jacobian = self._kinematics(state.q)
        else:
            kin = self._model.tip_kinematics(state.q, state.dq)
            position, jacobian = kin.position, kin.jacobian
        use_sphere = self._sphere is not None
        rotation, origin = self._sphere if use_sphere else self._no_sphere
        gradient = self._no_gradient if use_sphere else self._gradient(position)
        torque = np.empty(self._n)
        while True:
            status = ilc_tick(
                state.q,
                state.dq,
                q_d,
                np.asarray(reference.normal, dtype=float),
                position,
                jacobian,
                gradient,
                rotation,
                origin,
                use_sphere,
                tick,
                float(state.force),
                float(reference.joint_impulse),
                float(reference.joint_force),
                self._parameters,
                kernel_state,
                self._u,
                self._sigma,
                self.stiffness,
                self.damping,
                desired_jacobian,
                have_desired,
                self._desired_postures,
                self._desired_normals,
                self._rec_e,
                self._rec_normal,
                self._rec_f,
                self._seen,
                self._lapack,
                self._lapack_int,
                torque,
            )
            if status == DONE:
                break
            if status == NEEDS_DESIRED:  # the first sight of this tick's q_d
                desired_jacobian, have_desired = self._model.tip_jacobian(q_d), True
            elif status == NEEDS_GRADIENT:  # a sphere's centre or a non-finite x: the
                gradient, use_sphere = self._gradient(position), False  # surface's error
            else:
                check_normal_norm(float(kernel_state[NORM]))  # raises: J_φ undefined
                raise AssertionError(f"ilc_tick status {status}")  # pragma: no cover
        self._last_tick = tick
        return torque

    def tick_arrays(self) -> LearningTickArrays | None:
        """What a compiled tick loop needs to run :meth:`compute` itself
        (:func:`ortho_gym.envs.tick_loop.learning_ticks`): the model's kinematic chain, the
        tip surface (:func:`~ortho_gym.surfaces.description.law_surface`), and the arrays
        :meth:`compute` passes to :func:`~.ilc_kernels.ilc_tick` (the loop updates them in
        place, as ``compute`` does).
        None when ``compute`` needs Python every tick: a tip surface that is not one of the
        package's plane, sphere, cylinder or panel (∇φ from the surface) or a model without
        a chain. Valid until the next
        :meth:`reset` (which makes new records); after the loop, call :meth:`ticks_computed`.
        """
        if (
            self._chain is None
            or self._law_surface is None
            or self._kinematics is None
            or type(self).compute is not LearningController.compute
        ):
            return None  # (a subclass's compute is its own)
        description, gradient, _ = self._law_surface
        use_sphere = self._sphere is not None  # (ilc_tick's own ∇φ of a sphere)
        rotation, origin = self._sphere if use_sphere else self._no_sphere
        surface = self._no_surface if use_sphere else description
        return LearningTickArrays(
            *self._chain, use_sphere, rotation, origin, gradient, surface, self._parameters,
            self._state, self._u, self._sigma, self.stiffness, self.damping,
            self._desired_postures, self._desired_normals, self._rec_e, self._rec_normal,
            self._rec_f, self._seen, self._lapack, self._lapack_int,
        )  # fmt: skip

    def ticks_computed(self, arrays: LearningTickArrays, last_tick: int | None) -> None:
        """After a compiled loop ran :meth:`compute`'s law with ``arrays`` (updated in place):
        the tick :meth:`diagnostics` reports, the last it computed (None: none, nothing
        changes), as :meth:`compute` would have left it."""
        if last_tick is not None:
            self._last_tick = int(last_tick)

    def end_episode(self) -> None:
        """Eqs. (46′)–(47′): update the memories from the trial's records, once per trial.

        Only the recorded prefix of the trial (ticks 0 … m−1; m < ``n_ticks`` when it ended
        early) contributes; later ticks get no correction before the filter. A trial with no
        recorded tick changes nothing; a second call without a new trial does nothing.
        """
        ticks = self._recorded_ticks()
        if ticks == 0:
            return
        cfg = self.config
        error = self._rec_e[:ticks]
        rate = np.gradient(error, self._dt, axis=0) if ticks >= 2 else np.zeros_like(error)
        raw = rate @ self.velocity_gain.T + error @ self.position_gain.T
        normals = self._rec_normal[:ticks]
        torque_signal = np.zeros((self._n_ticks, self._n))
        torque_signal[:ticks] = self._project_update(raw, normals)
        force_signal = np.zeros(self._n_ticks)
        force_signal[:ticks] = self._rec_f[:ticks]
        keep = 1.0 - cfg.forgetting
        u = self._filtered(keep * self._u - self._shifted(torque_signal, ticks))
        sigma = self._filtered(
            keep * self._sigma + cfg.force_learning * self._shifted(force_signal, ticks)
        )
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(sigma))):
            raise FloatingPointError(
                f"the learning update of trial {self._trial} produced a non-finite memory"
            )
        self.history.append(
            TrialRecord(
                trial=self._trial,
                ticks=ticks,
                rms_tangent_error=float(np.sqrt(np.mean(np.sum(error**2, axis=1)))),
                rms_force_signal=float(np.sqrt(np.mean(self._rec_f[:ticks] ** 2))),
            )
        )
        before = (self._u, self._sigma, self._trial)
        self._u, self._sigma = u, sigma
        self._trial += 1
        self.reset()
        if cfg.memory_file is not None:
            self._save_or_roll_back(cfg.memory_file, before)

    def diagnostics(self) -> dict[str, float]:
        """σ_k(t) and ‖u_k(t)‖ (N·m), ‖PΔq‖ (rad) and Δf_φ + γΔF_φ (N·m) at the last tick."""
        if self._last_tick is None:
            return {}
        k = min(max(self._last_tick, 0), self._n_ticks - 1)  # the row compute wrote
        return {
            "learned_force_Nm": float(self._sigma[k]),
            "learned_torque_norm_Nm": float(np.linalg.norm(self._u[k])),
            "tangent_error_rad": float(np.linalg.norm(self._rec_e[k])),
            "force_learning_signal_Nm": float(self._rec_f[k]),
        }

    # ------------------------------------------------------------------ helpers
    def _gradient(self, x: Vec3) -> Vec3:
        """∇φ(x) of the tip surface, as the decomposition asks it (:func:`grad_hess`)."""
        return np.asarray(grad_hess(self._tip_surface, x)[0], dtype=float)

    def _project_update(self, raw: Array, normals: Array) -> Array:
        """Remove the normal share of the update, row by row (one row per recorded tick).

        ``"inertia"``: u − a (aᵀS⁻¹u)/(aᵀS⁻¹a), a = J_φᵀ/‖J_φ‖, the projector for which
        J_φ S⁻¹ u = 0: the torques that leave the contact force unchanged quasi-statically
        (A = ω²S) and, near home, dynamically (S = H(q_home)). ``"euclidean"``: u − a (aᵀu).
        """
        if self.config.update_projection == "euclidean":
            return raw - normals * np.sum(normals * raw, axis=1, keepdims=True)
        scaled = normals @ self._inverse_scale  # rows S⁻¹a (S symmetric)
        share = np.sum(scaled * raw, axis=1, keepdims=True) / np.sum(
            scaled * normals, axis=1, keepdims=True
        )
        return raw - normals * share

    def _recorded_ticks(self) -> int:
        """Length m of the recorded prefix 0 … m−1 (the environment runs ticks in order)."""
        unseen = np.flatnonzero(~self._seen)
        return int(unseen[0]) if unseen.size else self._n_ticks

    def _shifted(self, values: Array, ticks: int) -> Array:
        """values(t + δ) over the recorded prefix, the last recorded value held at its end."""
        lead = min(self.config.lead, ticks - 1)
        if lead <= 0:
            return values
        shifted = values.copy()
        shifted[: ticks - lead] = values[lead:ticks]
        shifted[ticks - lead : ticks] = values[ticks - 1]
        return shifted

    def _design_filter(self) -> Array | None:
        cutoff = self.config.filter_cutoff
        if cutoff == 0.0:
            return None
        nyquist = 0.5 / self._dt
        if not cutoff < nyquist:
            raise ValueError(
                f"filter_cutoff must be below the Nyquist frequency {nyquist:g} Hz, got {cutoff!r}"
            )
        sos = np.asarray(butter(self.config.filter_order, cutoff / nyquist, output="sos"))
        padlen = 3 * (2 * len(sos) + 1)
        if self._n_ticks <= padlen:
            raise ValueError(
                f"an episode of {self._n_ticks} ticks is too short for the Q-filter "
                f"(needs more than {padlen}); use filter_cutoff=0"
            )
        return sos

    def _filtered(self, values: Array) -> Array:
        """𝒬: zero-phase Butterworth along time (even extension: memories start at rest)."""
        if self._sos is None:
            return values
        return np.asarray(sosfiltfilt(self._sos, values, axis=0, padtype="even"))

    # ------------------------------------------------------------------ persistence

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the memories, trial count and task identity to ``path`` (``.npz``).

        The file is written to a temporary file in the same directory and moved into place
        with :func:`os.replace`, so a reader never sees a partial file.
        """
        write_memory_file(
            Path(path),
            dict(
                format=np.array(MEMORY_FORMAT),
                **self._identity_arrays(),
                torque_memory=self._u,
                force_memory=self._sigma,
            ),
        )

    def load(self, path: str | os.PathLike[str]) -> None:
        """Read memories written by :meth:`save` (and their trial count).

        Raises
        ------
        ValueError
            If the file is not a learning memory, or was made for another task (``task_id``,
            n, n_ticks, time step), other gains or another robot's inertias.
        """
        name = str(path)
        required = {
            "format", "task_id", "n", "n_ticks", "time_step", "gains", "inertia_scale",
            "trial", "torque_memory", "force_memory",
        }  # fmt: skip
        saved = read_memory_file(path, required, "a learning")
        if int(saved["format"]) != MEMORY_FORMAT:
            raise ValueError(
                f"{name!r} has memory format {int(saved['format'])}, expected {MEMORY_FORMAT}"
            )
        self._check_identity(path, saved)
        u, sigma = saved["torque_memory"], saved["force_memory"]
        if u.shape != (self._n_ticks, self._n) or sigma.shape != (self._n_ticks,):
            raise ValueError(f"{name!r} holds memories of the wrong shape")
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(sigma))):
            raise ValueError(f"{name!r} holds non-finite memories")
        self._u = np.array(u, dtype=float)
        self._sigma = np.array(sigma, dtype=float)
        self._trial = int(saved["trial"])
        self.history = []
        self.reset()
