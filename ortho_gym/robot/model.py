"""The rigid-body model of a robot spec (Pinocchio): H, C, g, tip kinematics, regressor.

The model is built from :meth:`RobotSpec.build_urdf`, the very file the simulator loads, with
a fixed base and gravity (0, 0, −9.81) m/s². Its equations of motion are

    H(q) q̈ + C(q, q̇) q̇ + g(q) + B₀ q̇ = τ,

with C in the Christoffel form (C = ½Ḣ + S, S skew, so Ḣ − 2C is skew-symmetric) and
B₀ = diag(b) the joint viscous damping of the spec. The tool tip is the Pinocchio frame
``ortho_tool_tip`` at the centre of the spherical tip; x(q) is its position in the world
frame and J_x(q) = ∂x/∂q (3×n) its linear Jacobian in world-aligned axes.

Parameter vector Θ (p = 11 n)
-----------------------------
For each movable body k = 1..n (the rigid body moved by joint k, with every link fixed to it
merged in — the tool tip is part of the last body) the ten standard inertial parameters in
Pinocchio's order (``Inertia.toDynamicParameters``), expressed in joint k's frame:

    Θ_k = (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz)

with c the centre of mass and I = I_c + m S(c)ᵀS(c) the rotational inertia about the joint
frame's origin (kg, kg·m, kg·m²). After the 10 n inertial entries come the n damping
coefficients b_k (N·m·s/rad). The Slotine–Li regressor Y(q, q̇, q̇_r, q̈_r) (n × p) satisfies

    Y Θ = H(q) q̈_r + C(q, q̇) q̇_r + g(q) + B₀ q̇_r.

It depends on kinematics only, so it is the same for every parameter set. The 10-per-body
parametrisation is rank-deficient (e.g. about 43 of 70 columns for the iiwa): only Y Θ is
identifiable, not Θ itself.

Performance and threads
-----------------------
Each :class:`RobotModel` owns its Pinocchio ``Data`` workspace, so calls allocate only their
results; a model is therefore not safe to call from several threads at once (use one per
thread, e.g. one per vector-env worker). Every returned array is a fresh copy.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ortho_gym.robot.pinocchio_capi import Handles
from ortho_gym.robot.pinocchio_capi import handles as capi_handles
from ortho_gym.robot.regressor_kernels import assemble_regressors, regressor_inputs
from ortho_gym.robot.spec import TOOL_LINK, RobotSpec
from ortho_gym.type_aliases import Array, JointMatrix, JointVector, Vec3

#: Gravity (m/s²) of every model, world frame, z up.
GRAVITY: tuple[float, float, float] = (0.0, 0.0, -9.81)
#: Names of the ten inertial parameters of a body, in Θ's order.
INERTIAL_PARAMETER_NAMES: tuple[str, ...] = (
    "m",
    "mcx",
    "mcy",
    "mcz",
    "Ixx",
    "Ixy",
    "Iyy",
    "Ixz",
    "Iyz",
    "Izz",
)
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


#: Pinocchio's revolute joints about a frame axis, and that axis (x, y, z).
_AXIS_OF_JOINT = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}


class KinematicChain(NamedTuple):
    """A serial chain of revolute joints for :func:`~.chain_kernels.chain_tip_position`:
    placements (n, 3, 3) and (n, 3) m, axes (n,) 0/1/2, the tip centre (3,) m in the last
    joint's frame."""

    rotations: Array
    translations: Array
    axes: Array
    tip: Array


@dataclass(frozen=True)
class TipKinematics:
    """Tool-tip kinematics at (q, q̇), world frame.

    Attributes
    ----------
    position: x(q) (3,), m.
    velocity: ẋ = J_x q̇ (3,), m/s.
    jacobian: J_x(q) (3, n), m/rad.
    jacobian_dot: J̇_x(q, q̇) (3, n), m/(rad·s).
    bias_acceleration: J̇_x q̇ (3,), m/s²: the tip acceleration when q̈ = 0, so that
        ẍ = J_x q̈ + J̇_x q̇.
    """

    position: Vec3
    velocity: Vec3
    jacobian: Array
    jacobian_dot: Array
    bias_acceleration: Vec3


@dataclass(frozen=True)
class RigidBodyTerms:
    """H(q) (n, n, kg·m²), C(q, q̇) (n, n, Christoffel form, kg·m²/s) and g(q) (n, N·m)."""

    mass_matrix: JointMatrix
    coriolis_matrix: JointMatrix
    gravity: JointVector


class TickTerms(NamedTuple):
    """Everything a controller needs of the model at (q, q̇), from one kinematic pass.

    The fields of :class:`TipKinematics` and :class:`RigidBodyTerms` together, equal to
    :meth:`RobotModel.tip_kinematics` and :meth:`RobotModel.dynamics` at the same (q, q̇).
    An immutable named tuple rather than a frozen dataclass: it is built every tick, and a
    tuple costs a quarter of a frozen dataclass to build (0.5 µs against 2 µs, measured).

    Attributes
    ----------
    position: x(q) (3,), m.
    jacobian: J_x(q) (3, n), m/rad.
    jacobian_dot: J̇_x(q, q̇) (3, n), m/(rad·s).
    mass_matrix: H(q) (n, n), kg·m².
    coriolis_matrix: C(q, q̇) (n, n), Christoffel form, kg·m²/s.
    gravity: g(q) (n,), N·m.
    dq: q̇ (n,), rad/s; ``velocity`` ẋ = J_x q̇ and ``bias_acceleration`` J̇_x q̇ are
        properties computed from it when asked (the controllers rarely need them).
    """

    position: Vec3
    jacobian: Array
    jacobian_dot: Array
    mass_matrix: JointMatrix
    coriolis_matrix: JointMatrix
    gravity: JointVector
    dq: JointVector  #: q̇ (rad/s) the terms were evaluated at

    @property
    def velocity(self) -> Vec3:
        """ẋ = J_x q̇ (3,), m/s (computed when asked, as :meth:`RobotModel.tip_kinematics`)."""
        return self.jacobian @ self.dq

    @property
    def bias_acceleration(self) -> Vec3:
        """J̇_x q̇ (3,), m/s² (computed when asked)."""
        return self.jacobian_dot @ self.dq

    @property
    def kinematics(self) -> TipKinematics:
        """The tip fields as a :class:`TipKinematics` (arrays shared, not copied)."""
        return TipKinematics(
            position=self.position,
            velocity=self.velocity,
            jacobian=self.jacobian,
            jacobian_dot=self.jacobian_dot,
            bias_acceleration=self.bias_acceleration,
        )

    @property
    def dynamics(self) -> RigidBodyTerms:
        """H, C and g as a :class:`RigidBodyTerms` (arrays shared, not copied)."""
        return RigidBodyTerms(
            mass_matrix=self.mass_matrix, coriolis_matrix=self.coriolis_matrix, gravity=self.gravity
        )


def _frozen(values: Array) -> Array:
    out = np.array(values, dtype=np.float64)
    out.flags.writeable = False
    return out


def _inertia_from_parameters(theta: Array, body: int) -> pin.Inertia:
    """The spatial inertia of ten dynamic parameters (about the joint frame), unchecked.

    Physically inconsistent values (negative mass, indefinite inertia) are kept as they are,
    as an adaptive estimate may hold them; only a zero mass with a non-zero first moment
    cannot be represented.
    """
    if theta[0] != 0.0:
        return pin.Inertia.FromDynamicParameters(np.ascontiguousarray(theta))
    if np.any(theta[1:4] != 0.0):
        raise ValueError(
            f"body {body}: mass 0 with first moment {theta[1:4].tolist()!r} is not a rigid "
            "body; give a non-zero mass or a zero first moment"
        )
    ixx, ixy, iyy, ixz, iyz, izz = (float(v) for v in theta[4:10])
    inertia = pin.Inertia.Zero()
    inertia.inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return inertia


class RobotModel:
    """The Pinocchio rigid-body model of a :class:`RobotSpec`, with B₀ and the tool tip.

    Parameters
    ----------
    spec: the robot; the model loads ``spec.build_urdf()``.

    Notes
    -----
    All inputs q, q̇, q̈, τ are float64 vectors of length ``n`` (rad, rad/s, rad/s², N·m);
    a wrong length raises ``ValueError``. Joint order is ``joint_names`` (base outwards),
    the same as PyBullet's movable-joint order.
    """

    def __init__(self, spec: RobotSpec) -> None:
        urdf = spec.build_urdf()
        model = pin.buildModelFromUrdf(str(urdf))
        model.gravity = pin.Motion(np.array(GRAVITY), np.zeros(3))
        names = tuple(model.names[i] for i in range(1, model.njoints))
        expected = spec.joint_names()
        if names != expected or model.nq != model.nv:
            raise ValueError(
                f"Pinocchio joints {names!r} (nq={model.nq}, nv={model.nv}) of {urdf} do not "
                f"match the spec's movable joints {expected!r}"
            )
        if not model.existFrame(TOOL_LINK):
            raise ValueError(f"{urdf} has no frame {TOOL_LINK!r}")
        self._spec = spec
        self._n = int(model.nv)
        self._joint_names = names
        self._tip = int(model.getFrameId(TOOL_LINK))
        self._damping = _frozen(np.array(spec.damping_vector()))
        self._home = _frozen(np.array(spec.home_vector()))
        model.damping[:] = 0.0  # B₀ is applied by this class, never by Pinocchio
        self._set_model(model)
        # Kinematically identical copy without gravity: two regressor calls give Slotine–Li.
        free = pin.Model(model)
        free.gravity = pin.Motion.Zero()
        self._free_model = free
        self._free_data = free.createData()
        self._zeros = _frozen(np.zeros(self._n))
        #: flat indices of the damping block's diagonal in an (n, 11 n) regressor
        self._damping_diagonal = np.arange(self._n) * (11 * self._n + 1) + 10 * self._n
        self._regressor_rows = np.empty((4, self._n))  # inputs of _tick_regressors

    def _set_model(self, model: pin.Model) -> None:
        self._model = model
        self._data = model.createData()
        self._handles_cache: dict[bool, tuple[pin.Data, Handles | None]] = {}

    # ------------------------------------------------------------------ description

    @property
    def spec(self) -> RobotSpec:
        """The robot spec (URDF, tool, home); Θ may differ, see :meth:`with_parameters`."""
        return self._spec

    @property
    def n(self) -> int:
        """Number of movable joints (= nq = nv)."""
        return self._n

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Movable joint names, base outwards."""
        return self._joint_names

    @property
    def lower(self) -> JointVector:
        """Lower position limits (rad), shape (n,)."""
        return self._model.lowerPositionLimit.copy()

    @property
    def upper(self) -> JointVector:
        """Upper position limits (rad), shape (n,)."""
        return self._model.upperPositionLimit.copy()

    @property
    def velocity_limit(self) -> JointVector:
        """Velocity limits (rad/s) from the URDF, shape (n,)."""
        return self._model.velocityLimit.copy()

    @property
    def effort_limit(self) -> JointVector:
        """Torque limits (N·m) from the URDF, shape (n,)."""
        return self._model.effortLimit.copy()

    @property
    def damping(self) -> JointVector:
        """Joint viscous damping b (N·m·s/rad), B₀ = diag(b), shape (n,)."""
        return self._damping.copy()

    @property
    def tool_radius(self) -> float:
        """Radius r (m) of the spherical tool tip."""
        return self._spec.tool_radius

    @property
    def home(self) -> JointVector:
        """Home posture (rad), shape (n,)."""
        return self._home.copy()

    @property
    def pinocchio_model(self) -> pin.Model:
        """The underlying Pinocchio model (read-only by convention: never mutate it)."""
        return self._model

    @property
    def tip_frame_id(self) -> int:
        """Pinocchio frame index of ``ortho_tool_tip``."""
        return self._tip

    def _vec(self, value: Array, what: str) -> Array:
        x = np.asarray(value, dtype=np.float64)
        if x.shape != (self._n,):
            raise ValueError(
                f"{what} has shape {x.shape}; robot {self._spec.name!r} needs shape ({self._n},)"
            )
        return x

    # ------------------------------------------------------------------ dynamics

    def mass_matrix(self, q: JointVector) -> JointMatrix:
        """H(q) (n, n), kg·m²: the symmetric joint-space inertia matrix (CRBA)."""
        return pin.crba(self._model, self._data, self._vec(q, "q")).copy()

    def coriolis_matrix(self, q: JointVector, dq: JointVector) -> JointMatrix:
        """C(q, q̇) (n, n) in the Christoffel form: C q̇ are the Coriolis/centrifugal torques
        and Ḣ − 2C is skew-symmetric (Ḣ = C + Cᵀ)."""
        m, d = self._model, self._data
        return pin.computeCoriolisMatrix(m, d, self._vec(q, "q"), self._vec(dq, "dq")).copy()

    def gravity(self, q: JointVector) -> JointVector:
        """g(q) = ∂U/∂q (n,), N·m: the torque that holds the arm still against gravity."""
        return pin.computeGeneralizedGravity(self._model, self._data, self._vec(q, "q")).copy()

    def dynamics(self, q: JointVector, dq: JointVector) -> RigidBodyTerms:
        """H(q), C(q, q̇) and g(q) together (what a controller needs each tick)."""
        m, d = self._model, self._data
        q = self._vec(q, "q")
        mass = pin.crba(m, d, q).copy()
        coriolis = pin.computeCoriolisMatrix(m, d, q, self._vec(dq, "dq")).copy()
        grav = pin.computeGeneralizedGravity(m, d, q).copy()
        return RigidBodyTerms(mass_matrix=mass, coriolis_matrix=coriolis, gravity=grav)

    def inverse_dynamics(self, q: JointVector, dq: JointVector, ddq: JointVector) -> JointVector:
        """τ = H q̈ + C q̇ + g + B₀ q̇ (n,), N·m (RNEA plus damping)."""
        dq = self._vec(dq, "dq")
        tau = pin.rnea(self._model, self._data, self._vec(q, "q"), dq, self._vec(ddq, "ddq"))
        return tau + self._damping * dq

    def forward_dynamics(self, q: JointVector, dq: JointVector, tau: JointVector) -> JointVector:
        """q̈ = H⁻¹(τ − C q̇ − g − B₀ q̇) (n,), rad/s² (ABA)."""
        dq = self._vec(dq, "dq")
        effective = self._vec(tau, "tau") - self._damping * dq
        return pin.aba(self._model, self._data, self._vec(q, "q"), dq, effective).copy()

    # ------------------------------------------------------------------ tool tip

    def kinematic_chain(self) -> KinematicChain | None:
        """The joint placements and axes of :func:`~.chain_kernels.chain_tip_position`, or
        None when a joint is not a revolute joint about a frame axis (RX, RY, RZ) or the tip
        is not a frame of the last joint."""
        m = self._model
        axes = []
        for i in range(1, m.njoints):
            kind = m.joints[i].shortname()
            if kind not in _AXIS_OF_JOINT or m.parents[i] != i - 1:
                return None
            axes.append(_AXIS_OF_JOINT[kind])
        frame = m.frames[self._tip]
        if frame.parentJoint != m.njoints - 1:
            return None
        placements = [m.jointPlacements[i] for i in range(1, m.njoints)]
        return KinematicChain(
            rotations=np.array([p.rotation for p in placements]),
            translations=np.array([p.translation for p in placements]),
            axes=np.array(axes, dtype=np.int64),
            tip=np.array(frame.placement.translation),  # the frame's rotation plays no part
        )

    def tip_position(self, q: JointVector) -> Vec3:
        """x(q) (3,), m: the tool-tip centre in the world frame."""
        m, d = self._model, self._data
        pin.forwardKinematics(m, d, self._vec(q, "q"))
        return pin.updateFramePlacement(m, d, self._tip).translation.copy()

    def tip_jacobian(self, q: JointVector) -> Array:
        """J_x(q) = ∂x/∂q (3, n), m/rad: linear velocity of the tip centre, world axes."""
        m, d = self._model, self._data
        return pin.computeFrameJacobian(m, d, self._vec(q, "q"), self._tip, _LWA)[:3].copy()

    def tip_position_jacobian(self, q: JointVector) -> tuple[Vec3, Array]:
        """(x(q) (3,), J_x(q) (3, n)): the position and Jacobian of :meth:`tip_kinematics`,
        bit-identical to them, without J̇_x (one cheaper pass, for a controller that needs no
        J̇_x). J_x is a view of a fresh (6, n) array."""
        m, d, tip = self._model, self._data, self._tip
        pin.computeJointJacobians(m, d, self._vec(q, "q"))
        position = pin.updateFramePlacement(m, d, tip).translation.copy()
        return position, pin.getFrameJacobian(m, d, tip, _LWA)[:3]

    def tip_kinematics(self, q: JointVector, dq: JointVector) -> TipKinematics:
        """x, ẋ, J_x, J̇_x and J̇_x q̇ from one kinematic pass.

        J̇_x is the time derivative of J_x along the motion (Pinocchio's frame Jacobian time
        variation in LOCAL_WORLD_ALIGNED axes, linear rows); J̇_x q̇ is the classical
        acceleration of the tip centre at q̈ = 0 (not the spatial one: it includes the
        ω × v term).
        """
        m, d = self._model, self._data
        dq = self._vec(dq, "dq")
        pin.computeJointJacobiansTimeVariation(m, d, self._vec(q, "q"), dq)
        position = pin.updateFramePlacement(m, d, self._tip).translation.copy()
        jac = pin.getFrameJacobian(m, d, self._tip, _LWA)[:3].copy()
        jac_dot = pin.getFrameJacobianTimeVariation(m, d, self._tip, _LWA)[:3].copy()
        return TipKinematics(
            position=position,
            velocity=jac @ dq,
            jacobian=jac,
            jacobian_dot=jac_dot,
            bias_acceleration=jac_dot @ dq,
        )

    def tick_terms(self, q: JointVector, dq: JointVector) -> TickTerms:
        """x, ẋ, J_x, J̇_x, J̇_x q̇, H, C and g at (q, q̇): what a controller needs each tick.

        One kinematic pass (``computeCoriolisMatrix``, whose forward sweep leaves the joint
        placements, Jacobians and their time variation in the workspace) gives C and the tip
        terms; CRBA and the gravity RNEA add H and g. The values are exactly those of
        :meth:`tip_kinematics` and :meth:`dynamics` (the same Pinocchio algorithms on the same
        inputs), with one forward pass and the wrappers' overhead fewer.
        """
        m, d, tip = self._model, self._data, self._tip
        q = self._vec(q, "q")
        dq = self._vec(dq, "dq")
        # computeCoriolisMatrix's forward pass also fills the joint placements, Jacobians and
        # their time variation: the frame getters below read them (checked equal in tests).
        coriolis = pin.computeCoriolisMatrix(m, d, q, dq).copy()
        position = pin.updateFramePlacement(m, d, tip).translation.copy()
        # the getters return fresh (6, n) arrays: their first three rows need no copy
        jac = pin.getFrameJacobian(m, d, tip, _LWA)[:3]
        jac_dot = pin.getFrameJacobianTimeVariation(m, d, tip, _LWA)[:3]
        mass = pin.crba(m, d, q).copy()
        gravity = pin.computeGeneralizedGravity(m, d, q).copy()
        return TickTerms(position, jac, jac_dot, mass, coriolis, gravity, dq.copy())

    def _tick_terms_now(self, q: JointVector, dq: JointVector) -> tuple:
        """(x, J_x, J̇_x, H, C, g) of :meth:`tick_terms`, bit for bit, for a compiled law that
        uses them before the next call into this model (internal: q, q̇ are float64 arrays of
        shape (n,), not checked; H, C and g are Pinocchio's own workspace, not copies)."""
        m, d, tip = self._model, self._data, self._tip
        coriolis = pin.computeCoriolisMatrix(m, d, q, dq)
        position = pin.updateFramePlacement(m, d, tip).translation.copy()
        jac = pin.getFrameJacobian(m, d, tip, _LWA)[:3]
        jac_dot = pin.getFrameJacobianTimeVariation(m, d, tip, _LWA)[:3]
        mass = pin.crba(m, d, q)
        return position, jac, jac_dot, mass, coriolis, pin.computeGeneralizedGravity(m, d, q)

    def __getstate__(self) -> dict:
        """A copy or a pickle leaves the C++ addresses behind (they are of these objects, in
        this process): the copy finds its own when it needs them."""
        state = self.__dict__.copy()
        state["_handles_cache"] = {}
        return state

    def _compiled_handles(self, free: bool = False) -> Handles | None:
        """The C++ addresses of this model's Pinocchio ``Model`` and ``Data`` (``free``: of
        the model without gravity of the regressors) and the tip frame, for the kernels of
        :mod:`~ortho_gym.robot.pinocchio_capi` (internal); None when they cannot be used
        there (then the Python calls are made). Found and checked once per pair."""
        model, data = (self._free_model, self._free_data) if free else (self._model, self._data)
        entry = self._handles_cache.get(free)
        if entry is None or entry[0] is not data:  # (a derived model gets its own data)
            entry = self._handles_cache[free] = (data, capi_handles(model, data, self._tip)[0])
        return entry[1]

    def _tick_inertia_terms(
        self, q: JointVector, dq: JointVector
    ) -> tuple[JointVector, JointVector, Vec3, Array, Array, JointMatrix]:
        """(q, q̇, x, J_x, J̇_x, H) at (q, q̇): what the adaptive controller takes of
        :meth:`tick_terms` each tick (it needs no C and g), bit for bit, at a lower cost.

        ``computeJointJacobiansTimeVariation`` (the pass of :meth:`tip_kinematics`) instead
        of ``computeCoriolisMatrix`` leaves the same placements, Jacobians and their time
        variation in the workspace for the frame getters (checked equal in tests), and no
        gravity pass is made. q and q̇ are checked as every method checks them and returned
        as float64 arrays (the inputs themselves when they are); x, J_x, J̇_x and H are fresh
        arrays (Pinocchio returns copies).
        """
        m, d, tip = self._model, self._data, self._tip
        q = self._vec(q, "q")
        dq = self._vec(dq, "dq")
        pin.computeJointJacobiansTimeVariation(m, d, q, dq)
        position = pin.updateFramePlacement(m, d, tip).translation.copy()
        jac = pin.getFrameJacobian(m, d, tip, _LWA)[:3]
        jac_dot = pin.getFrameJacobianTimeVariation(m, d, tip, _LWA)[:3]
        return q, dq, position, jac, jac_dot, pin.crba(m, d, q)

    # ------------------------------------------------------------------ parameters

    @property
    def n_parameters(self) -> int:
        """p = 11 n: the length of Θ."""
        return 11 * self._n

    def parameters(self) -> Array:
        """Θ (11 n,): 10 inertial parameters per body, then n damping coefficients.

        See the module docstring for the layout and units.
        """
        inertial = [self._model.inertias[k].toDynamicParameters() for k in range(1, self._n + 1)]
        return np.concatenate([*inertial, self._damping])

    def parameter_names(self) -> tuple[str, ...]:
        """Names of Θ's entries: ``"link3.m"``, ``"link3.Ixy"``, …, ``"joint3.damping"``
        (bodies and joints numbered 1..n from the base)."""
        inertial = tuple(
            f"link{k}.{name}" for k in range(1, self._n + 1) for name in INERTIAL_PARAMETER_NAMES
        )
        return inertial + tuple(f"joint{k}.damping" for k in range(1, self._n + 1))

    def regressor(
        self, q: JointVector, dq: JointVector, dq_r: JointVector, ddq_r: JointVector
    ) -> Array:
        """The Slotine–Li regressor Y(q, q̇, q̇_r, q̈_r) (n, 11 n).

        Y Θ = H(q) q̈_r + C(q, q̇) q̇_r + g(q) + B₀ q̇_r for every parameter vector Θ.

        With N(v) = C(q, v) v (quadratic) and the bilinear, symmetric C(q, v) w, the RNEA
        regressor Y_g(q, v, a) Θ = H a + N(v) + g gives exactly

            Y = Y_g(q, (q̇ + q̇_r)/2, q̈_r) − Y_0(q, (q̇ − q̇_r)/2, 0)   (inertial block),

        where Y_0 is the regressor without gravity, since N(v + w) − N(v − w) = 4 C(q, v) w;
        the damping block is diag(q̇_r).
        """
        q = self._vec(q, "q")
        dq = self._vec(dq, "dq")
        dq_r = self._vec(dq_r, "dq_r")
        n = self._n
        out = np.zeros((n, 11 * n))
        inertial = out[:, : 10 * n]
        inertial[...] = pin.computeJointTorqueRegressor(
            self._model, self._data, q, 0.5 * (dq + dq_r), self._vec(ddq_r, "ddq_r")
        )
        inertial -= pin.computeJointTorqueRegressor(
            self._free_model, self._free_data, q, 0.5 * (dq - dq_r), self._zeros
        )
        out.flat[self._damping_diagonal] = dq_r  # diag(q̇_r), without building it
        return out

    def momentum_regressor(self, q: JointVector, dq: JointVector) -> Array:
        """Y_p(q, q̇) (n, 11 n): the generalized momentum H(q) q̇ = Y_p Θ (N·m·s).

        The RNEA regressor without gravity at zero velocity and acceleration q̇; the damping
        block is zero.
        """
        n = self._n
        out = np.zeros((n, 11 * n))
        out[:, : 10 * n] = pin.computeJointTorqueRegressor(
            self._free_model, self._free_data, self._vec(q, "q"), self._zeros, self._vec(dq, "dq")
        )
        return out

    def momentum_rate_regressor(self, q: JointVector, dq: JointVector, step: float = 1e-6) -> Array:
        """Y_r(q, q̇) (n, 11 n): −Cᵀ(q, q̇) q̇ + g(q) + B₀ q̇ = Y_r Θ (N·m).

        With the momentum p = H q̇ of :meth:`momentum_regressor`, the equation of motion
        H q̈ + C q̇ + g + B₀ q̇ = τ reads ṗ + Y_r Θ = τ, since Ḣ = C + Cᵀ (no q̈ needed). It is
        computed as −Cᵀq̇ = C q̇ − Ḣ q̇ with three regressor passes: C(q, q̇) q̇ + g from the
        RNEA regressor at (q, q̇, 0), and Ḣ q̇ = d/dε [H(q + ε q̇) q̇] at ε = 0, the derivative
        of the momentum along q̇, by a central difference with ε‖q̇‖ = ``step`` (rad; relative
        error ~1e-9). The damping block is diag(q̇).
        """
        q = self._vec(q, "q")
        dq = self._vec(dq, "dq")
        n = self._n
        out = np.zeros((n, 11 * n))
        inertial = out[:, : 10 * n]
        inertial[...] = pin.computeJointTorqueRegressor(self._model, self._data, q, dq, self._zeros)
        speed = math.sqrt(float(dq @ dq))
        if speed > 0.0:
            eps = step / speed
            plus = pin.computeJointTorqueRegressor(
                self._free_model, self._free_data, q + eps * dq, self._zeros, dq
            )
            inertial -= plus / (2.0 * eps)
            minus = pin.computeJointTorqueRegressor(
                self._free_model, self._free_data, q - eps * dq, self._zeros, dq
            )
            inertial += minus / (2.0 * eps)
        out.flat[self._damping_diagonal] = dq
        return out

    def _tick_regressor_blocks(
        self, q: JointVector, dq: JointVector, dq_r: JointVector, ddq_r: JointVector, momentum: bool
    ) -> tuple[float, Array, Array, Array, Array, Array, Array]:
        """Pinocchio's blocks of Y, Y_p and Y_r at one state, for
        :func:`~ortho_gym.robot.regressor_kernels.assemble_regressors` (the adaptive
        controller's per-tick call; internal: the inputs are not checked).

        (ε, Y_g, Y_0, Y_p block, R, R₊, R₋) as ``assemble_regressors`` takes them: the same
        Pinocchio calls on the same inputs as :meth:`regressor`, :meth:`momentum_regressor`
        and :meth:`momentum_rate_regressor`, whose values the assembly gives bit for bit; the
        inputs' arithmetic is one compiled call. With ``momentum`` False only Y's two blocks
        are computed (the others are Y_0 again, not to be read); R± are R when ε = 0. q, q̇,
        q̇_r, q̈_r must be float64 arrays of shape (n,).
        """
        m, d, zeros = self._model, self._data, self._zeros
        fm, fd = self._free_model, self._free_data
        rows = self._regressor_rows
        eps = regressor_inputs(q, dq, dq_r, 1e-6, rows)  # the default step of the rate regressor
        regress = pin.computeJointTorqueRegressor
        gravity_part = regress(m, d, q, rows[0], ddq_r)
        free_part = regress(fm, fd, q, rows[1], zeros)
        if not momentum:
            return eps, gravity_part, free_part, free_part, free_part, free_part, free_part
        momentum_part = regress(fm, fd, q, zeros, dq)
        rate = regress(m, d, q, dq, zeros)
        if eps > 0.0:
            plus = regress(fm, fd, rows[2], zeros, dq)
            minus = regress(fm, fd, rows[3], zeros, dq)
        else:
            plus = minus = rate
        return eps, gravity_part, free_part, momentum_part, rate, plus, minus

    def _tick_regressors(
        self,
        q: JointVector,
        dq: JointVector,
        dq_r: JointVector,
        ddq_r: JointVector,
        out: Array,
        momentum: bool,
    ) -> None:
        """Y, Y_p and Y_r at one state into ``out`` (3, n, 11 n): :meth:`_tick_regressor_blocks`
        assembled (out[0] = :meth:`regressor`, out[1] = :meth:`momentum_regressor`, out[2] =
        :meth:`momentum_rate_regressor` bit for bit; only out[0] when ``momentum`` is False).
        """
        blocks = self._tick_regressor_blocks(q, dq, dq_r, ddq_r, momentum)
        assemble_regressors(out[0], out[1], out[2], *blocks[1:], dq, dq_r, blocks[0], momentum)

    def kinetic_energy_regressor(self, q: JointVector, v: JointVector) -> Array:
        """Y_T(q, v) (10 n,): the kinetic energy ½ vᵀH(q)v = Y_T · Θ[:10 n] (J).

        The inertial parameters only (joint damping stores no energy).
        """
        return np.ravel(
            pin.computeKineticEnergyRegressor(
                self._model, self._data, self._vec(q, "q"), self._vec(v, "v")
            )
        )

    def with_parameters(self, theta: Array) -> RobotModel:
        """The same robot with inertias and damping set from Θ (see :meth:`parameters`).

        Used for an adaptive controller's estimate Θ̂ and for plant/model mismatch. Θ need
        not be physically consistent (H may then be indefinite); a body with zero mass must
        have a zero first moment.

        Raises
        ------
        ValueError
            If Θ does not have 11 n finite entries, or has a massless body with m c ≠ 0.
        """
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape != (self.n_parameters,):
            raise ValueError(
                f"theta has shape {theta.shape}; robot {self._spec.name!r} needs "
                f"({self.n_parameters},) = 11 × {self._n} joints"
            )
        if not np.all(np.isfinite(theta)):
            bad = [self.parameter_names()[i] for i in np.flatnonzero(~np.isfinite(theta))]
            raise ValueError(f"theta must be finite; non-finite entries: {bad!r}")
        n = self._n
        inertias = [_inertia_from_parameters(theta[10 * k : 10 * k + 10], k + 1) for k in range(n)]
        return self._derive(inertias, theta[10 * n :])

    def perturbed(self, payload_mass: float = 0.0, inertia_scale: float = 1.0) -> RobotModel:
        """The robot with every body's inertia scaled and a point payload at the tool tip.

        Every body's ten inertial parameters (mass, first moment, inertia — the tool tip
        included) are multiplied by ``inertia_scale``, then a point mass of ``payload_mass``
        (kg) is added at the tip centre. :meth:`parameters` of the result is that plant's
        true Θ. In PyBullet the same plant is ``changeDynamics`` of every link with mass and
        local inertia × ``inertia_scale``, and the tip link's mass + ``payload_mass``.

        Raises
        ------
        ValueError
            If ``payload_mass`` < 0 or ``inertia_scale`` ≤ 0, or either is not finite.
        """
        payload, scale = float(payload_mass), float(inertia_scale)
        if not (np.isfinite(payload) and payload >= 0.0):
            raise ValueError(f"payload_mass {payload_mass!r} must be finite and >= 0 (kg)")
        if not (np.isfinite(scale) and scale > 0.0):
            raise ValueError(f"inertia_scale {inertia_scale!r} must be finite and > 0")
        theta = self.parameters()
        theta[: 10 * self._n] *= scale
        inertias = [
            _inertia_from_parameters(theta[10 * k : 10 * k + 10], k + 1) for k in range(self._n)
        ]
        frame = self._model.frames[self._tip]
        point = pin.Inertia(payload, frame.placement.translation.copy(), np.zeros((3, 3)))
        inertias[frame.parentJoint - 1] = inertias[frame.parentJoint - 1] + point
        return self._derive(inertias, theta[10 * self._n :])

    def _derive(self, inertias: list[pin.Inertia], damping: Array) -> RobotModel:
        new = copy.copy(self)
        model = pin.Model(self._model)
        for k, inertia in enumerate(inertias, start=1):
            model.inertias[k] = inertia
        new._set_model(model)
        new._free_data = self._free_model.createData()
        new._regressor_rows = np.empty((4, self._n))
        new._damping = _frozen(damping)
        return new

    def __repr__(self) -> str:
        return f"RobotModel({self._spec.name!r}, n={self._n})"
