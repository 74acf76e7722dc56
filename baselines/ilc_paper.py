"""The paper's iterative learning control, eqs. (46)–(49), exactly (D-type, no filter, no lead).

At tick t of trial k the torque is eq. (49)::

    v = u_k(t) − A (q − q_d(t)) − B₁ q̇ + J_φᵀ(q) σ_k(t)                                      (49)

and after the trial the memories are updated from the trial's records (eqs. 46–47)::

    u_{k+1}(t) = u_k(t) − Φ Q(q_k(t)) Δq̇_k(t)                                               (46)
    σ_{k+1}(t) = σ_k(t) + ψ Δf_k(t)                                                         (47)

with Δq̇_k = q̇_k − q̇_d the *measured* joint velocity error of tick t (no differentiation,
no lead, no filter, no forgetting, no projection other than the Q of eq. (46)), Q(q) the
tangent projector of eq. (11) at the measured posture, and Δf_k = f_k − f_d the joint-space
force error f = ν(q) f_tip − f_φ,d (N·m; see :mod:`ortho_gym.baselines.orthogonal`), so σ is
in N·m and ψ is dimensionless. σ acts along J_φ(q) of the measured posture, as printed; by
erratum 8 it pulls the tool back when f > f_d. Nothing else enters the loop: no inertia,
Coriolis or gravity model, no within-trial force feedback (the force is learned only).

**Initial memories (the paper leaves them free).** σ₀ = 0 and u₀(t) is a torque profile fixed
before trial 0 from the reference and the nominal model (``initial_torque``):

* ``"static"`` (default): u₀(t) = g(q_d(t)) − J_xᵀ(q_d(t)) n_d(t) f_d(t), the torque that holds
  the desired posture still while pressing f_d (inverse statics; n_d the unit surface normal
  at x_d, J_xᵀn_d f_d = J_φᵀ(q_d) f_φ,d);
* ``"gravity"``: u₀(t) = g(q_d(t)): the weight is compensated but nothing presses, so trial 0
  runs at f ≈ 0 (``contact_lost`` at 0.15 s on PlanarCircle-v2 and PolishSphere-v2);
* ``"zero"``: u₀ = 0: the arm's weight rests on the tool, held up by A only (trial 0 of
  PolishSphere-v2: RMS force error 18 N, tangential error 4.9 mm).

u₀(t) is evaluated at the first visit of tick t (from the reference point the controller is
given), a fixed function of the reference: the same whichever trial first reaches t.

**Gains (a gain choice).** The joint gains are shaped once by the inertia S of the nominal
model at its home posture (``shaping="full"``: S = H(q_home); ``"diagonal"``: its
diagonal), so that every joint gets the same bandwidth at 1 kHz::

    A = a S (N·m/rad),   B₁ = b₁ S (N·m·s/rad),   Φ = φ S (N·m·s/rad)

What the paper assumes: the task and the initial state repeat exactly from trial to trial
(the env resets to q_d(0) at rest, ``randomize=False`` for a learning controller); continuous
time; a bilateral constraint; the exponentially weighted passivity of eq. (54)–(57): with
λA ≥ (ρ₀ + γ₀)I the error dynamics from Δu to QΔq̇ are passive in the λ-weighted sense and
Δq̇_k, Δq_k → 0 in that (λ-)norm. Sampling (the torque of tick t first shows in q̇ at t + 1)
and the λ-weighting are what ``docs/paper_laws.md`` examines.

Memories persist across :meth:`~PaperLearningController.reset`;
:meth:`~PaperLearningController.reset_learning` clears them;
:meth:`~PaperLearningController.save` / :meth:`~PaperLearningController.load` store them in
``.npz`` with the task identity and the gains.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ortho_gym.constraint import Gains
from ortho_gym.reference.task import ReferencePoint
from ortho_gym.type_aliases import Array, JointMatrix, JointVector

from .base import (
    INERTIA_SHAPINGS,
    ControllerContext,
    ControlState,
    check_finite_gain,
    home_inertia_shaping,
    trial_ticks,
)
from .memory_files import (
    MemoryPersistence,
    read_memory_file,
    write_memory_file,
)
from .orthogonal import OrthogonalTerms

#: Format number written into saved memories.
PAPER_MEMORY_FORMAT = 1

INITIAL_TORQUES = ("static", "gravity", "zero")


@dataclass(frozen=True)
class PaperLearningConfig:
    """Gains of eqs. (46)–(49), the paper's symbols (joint gains are multiples of S).

    a: A = a·S (1/s², so A is in N·m/rad), the position gain of eq. (49).
    b1: B₁ = b₁·S (1/s, N·m·s/rad), the velocity gain of eq. (49).
    phi: Φ = φ·S (1/s, N·m·s/rad), the learning gain of eq. (46).
    psi: ψ ≥ 0 (dimensionless: σ and f are both N·m), the learning gain of eq. (47).
    initial_torque: u₀ (``"static"``, ``"gravity"`` or ``"zero"``, see the module docstring).
    shaping: S = H(q_home) (``"full"``) or its diagonal (``"diagonal"``), nominal model.
    memory_file: ``.npz`` path, loaded at construction when it exists and written
        (atomically) after every update; ``None`` keeps the memories in the process only.
    """

    a: float = 3600.0
    b1: float = 180.0
    phi: float = 180.0
    psi: float = 0.5
    initial_torque: str = "static"
    shaping: str = "full"
    memory_file: str | None = None

    def __post_init__(self) -> None:
        check_finite_gain("a", self.a, positive=True)
        check_finite_gain("b1", self.b1)
        check_finite_gain("phi", self.phi)
        check_finite_gain("psi", self.psi)
        if self.initial_torque not in INITIAL_TORQUES:
            raise ValueError(
                f"initial_torque must be one of {INITIAL_TORQUES}, got {self.initial_torque!r}"
            )
        if self.shaping not in INERTIA_SHAPINGS:
            raise ValueError(f"shaping must be one of {INERTIA_SHAPINGS}, got {self.shaping!r}")
        if self.memory_file is not None and not isinstance(self.memory_file, str):
            raise ValueError(f"memory_file must be a path string or None, got {self.memory_file!r}")

    def gain_vector(self) -> Array:
        """Every setting but ``memory_file`` as numbers: what a saved memory must match."""
        return np.array(
            [
                self.a,
                self.b1,
                self.phi,
                self.psi,
                float(INITIAL_TORQUES.index(self.initial_torque)),
                float(INERTIA_SHAPINGS.index(self.shaping)),
            ]
        )


@dataclass(frozen=True)
class PaperTrialRecord:
    """Figures of one finished trial, from the controller's records.

    trial: index k (0 = the first after the memories were cleared).
    ticks: control ticks recorded (fewer than ``n_ticks`` when the trial ended early).
    rms_velocity_error: RMS over the ticks of ‖Q(q_k)Δq̇_k‖ (rad/s), the signal of eq. (46).
    rms_position_error: RMS of ‖Δq_k‖ (rad), all n joints.
    rms_force_error: RMS of Δf_k (N·m), the signal of eq. (47).
    """

    trial: int
    ticks: int
    rms_velocity_error: float
    rms_position_error: float
    rms_force_error: float


class PaperLearningController(MemoryPersistence):
    """Eqs. (46)–(49) exactly (see the module docstring).

    Parameters
    ----------
    context : ControllerContext
        Uses ``model`` (kinematics for J_φ and Q; H(q_home) once for S; g(q) for u₀),
        ``tip_surface``, ``time_step``, ``n_ticks`` (the memory length) and ``task_id``.
    config : PaperLearningConfig, optional

    Raises
    ------
    ValueError
        On ``n_ticks < 2``, a non-positive-definite S, or a ``memory_file`` that holds a memory
        for another task or other gains.
    """

    name = "ilc_paper"

    def __init__(
        self, context: ControllerContext, config: PaperLearningConfig | None = None
    ) -> None:
        self.context = context
        self.config = config or PaperLearningConfig()
        cfg = self.config
        model = context.model
        self._model = model
        self._n = int(model.n)
        self._n_ticks = trial_ticks(context)
        self._dt = float(context.time_step)
        shaping = home_inertia_shaping(model, cfg.shaping)
        #: S (kg·m², n×n), computed once.
        self.inertia_scale: JointMatrix = shaping
        #: A, B₁, Φ of eqs. (46) and (49) (N·m/rad, N·m·s/rad, N·m·s/rad).
        self.position_gain: JointMatrix = cfg.a * shaping
        self.velocity_gain: JointMatrix = cfg.b1 * shaping
        self.learning_gain: JointMatrix = cfg.phi * shaping
        self._terms = OrthogonalTerms(model, context.tip_surface, self._dt, Gains())
        self.history: list[PaperTrialRecord] = []
        self._diagnostics: dict[str, float] = {}
        self.reset_learning()
        if cfg.memory_file is not None and Path(cfg.memory_file).exists():
            self.load(cfg.memory_file)

    # ------------------------------------------------------------------ memories
    @property
    def torque_memory(self) -> Array:
        """u_k(t) (n_ticks, n), N·m (a copy); ticks not yet visited hold 0 (u₀ comes then)."""
        return self._u.copy()

    @property
    def force_memory(self) -> Array:
        """σ_k(t) (n_ticks,), N·m (a copy)."""
        return self._sigma.copy()

    def initial_torque(self, reference: ReferencePoint) -> JointVector:
        """u₀(t) at the reference point of tick t (N·m), per ``initial_torque``."""
        kind = self.config.initial_torque
        if kind == "zero":
            return np.zeros(self._n)
        q_d = np.asarray(reference.q, dtype=float)
        u0 = np.asarray(self._model.gravity(q_d), dtype=float)
        if kind == "static":
            jac = self._model.tip_jacobian(q_d)
            u0 = u0 - jac.T @ np.asarray(reference.normal, dtype=float) * float(reference.force)
        return u0

    def reset_learning(self) -> None:
        """Clear the memories (u₀ again at the first visit of each tick, σ₀ = 0), count, history."""
        self._u = np.zeros((self._n_ticks, self._n))
        self._initialised = np.zeros(self._n_ticks, dtype=bool)
        self._sigma = np.zeros(self._n_ticks)
        self._trial = 0
        self.history = []
        self.reset()

    # ------------------------------------------------------------------ protocol
    def reset(self) -> None:
        """Start of a trial: the memories are kept, the trial's records are cleared."""
        self._terms.reset()
        self._rec_y = np.zeros((self._n_ticks, self._n))
        self._rec_dq = np.zeros((self._n_ticks, self._n))
        self._rec_df = np.zeros(self._n_ticks)
        self._seen = np.zeros(self._n_ticks, dtype=bool)
        self._diagnostics = {}

    def compute(self, state: ControlState, reference: ReferencePoint) -> JointVector:
        """v of eq. (49) (N·m, shape (n,)); records Q(q)Δq̇, Δq and Δf of tick t."""
        dec, _ = self._terms.evaluate(state, reference)
        k = min(max(int(state.tick), 0), self._n_ticks - 1)
        if not self._initialised[k]:
            self._u[k] = self.initial_torque(reference)
            self._initialised[k] = True
        torque = (
            self._u[k]
            - self.position_gain @ dec.delta_q
            - self.velocity_gain @ state.dq
            + dec.normal * self._sigma[k]
        )
        velocity_error = dec.projector @ dec.delta_dq
        self._rec_y[k] = velocity_error
        self._rec_dq[k] = dec.delta_q
        self._rec_df[k] = dec.delta_force
        self._seen[k] = True
        self._diagnostics = {
            "learned_force_Nm": float(self._sigma[k]),
            "learned_torque_norm_Nm": float(np.linalg.norm(self._u[k])),
            "tangent_velocity_error": float(np.linalg.norm(velocity_error)),
            "joint_force_error_Nm": float(dec.delta_force),
        }
        return torque

    def end_episode(self) -> None:
        """Eqs. (46)–(47) from the trial's records, once per trial.

        Only the recorded prefix (ticks 0 … m−1) is updated; a trial with no recorded tick
        changes nothing, and a second call without a new trial does nothing.
        """
        unseen = np.flatnonzero(~self._seen)
        ticks = int(unseen[0]) if unseen.size else self._n_ticks
        if ticks == 0:
            return
        y = self._rec_y[:ticks]
        df = self._rec_df[:ticks]
        u = self._u.copy()
        sigma = self._sigma.copy()
        u[:ticks] -= y @ self.learning_gain.T
        sigma[:ticks] += self.config.psi * df
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(sigma))):
            # a diverged trial must not raise from the env's last step: keep the memory
            warnings.warn(
                f"the learning update of trial {self._trial} produced a non-finite memory; "
                "the update is skipped (the memory of the trial before is kept)",
                RuntimeWarning,
                stacklevel=3,
            )
            self.reset()
            return
        dq = self._rec_dq[:ticks]
        self.history.append(
            PaperTrialRecord(
                trial=self._trial,
                ticks=ticks,
                rms_velocity_error=float(np.sqrt(np.mean(np.sum(y**2, axis=1)))),
                rms_position_error=float(np.sqrt(np.mean(np.sum(dq**2, axis=1)))),
                rms_force_error=float(np.sqrt(np.mean(df**2))),
            )
        )
        before = (self._u, self._sigma, self._trial)
        self._u, self._sigma = u, sigma
        self._trial += 1
        self.reset()
        if self.config.memory_file is not None:
            self._save_or_roll_back(self.config.memory_file, before)

    def diagnostics(self) -> dict[str, float]:
        """σ_k(t), ‖u_k(t)‖ (N·m), ‖Q(q)Δq̇‖ (rad/s) and Δf (N·m) at the last tick."""
        return dict(self._diagnostics)

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the memories, trial count, task identity and gains to ``path`` (``.npz``).

        Written to a temporary file in the same directory and moved into place with
        :func:`os.replace`, so a reader never sees a partial file.
        """
        write_memory_file(
            Path(path),
            dict(
                format=np.array(PAPER_MEMORY_FORMAT),
                law=np.array(self.name),
                **self._identity_arrays(),
                torque_memory=self._u,
                initialised=self._initialised,
                force_memory=self._sigma,
            ),
        )

    def load(self, path: str | os.PathLike[str]) -> None:
        """Read memories written by :meth:`save` (and their trial count).

        Raises
        ------
        ValueError
            If the file is not an ``ilc_paper`` memory, or was made for another task
            (``task_id``, n, n_ticks, time step), other gains or another robot's inertias.
        """
        name = str(path)
        required = {
            "format", "law", "task_id", "n", "n_ticks", "time_step", "gains", "inertia_scale",
            "trial", "torque_memory", "initialised", "force_memory",
        }  # fmt: skip
        saved = read_memory_file(path, required, "an ilc_paper")
        if int(saved["format"]) != PAPER_MEMORY_FORMAT or str(saved["law"]) != self.name:
            raise ValueError(
                f"{name!r} holds a {str(saved['law'])!r} memory of format "
                f"{int(saved['format'])}, expected {self.name!r} format {PAPER_MEMORY_FORMAT}"
            )
        self._check_identity(path, saved)
        u, init, sigma = saved["torque_memory"], saved["initialised"], saved["force_memory"]
        shapes = (
            u.shape == (self._n_ticks, self._n)
            and init.shape == (self._n_ticks,)
            and sigma.shape == (self._n_ticks,)
        )
        if not shapes:
            raise ValueError(f"{name!r} holds memories of the wrong shape")
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(sigma))):
            raise ValueError(f"{name!r} holds non-finite memories")
        self._u = np.array(u, dtype=float)
        self._initialised = np.array(init, dtype=bool)
        self._sigma = np.array(sigma, dtype=float)
        self._trial = int(saved["trial"])
        self.history = []
        self.reset()
