"""The simulated world: one PyBullet client with one robot and one (true) surface.

:class:`World` is the only object in ortho-gym that talks to PyBullet. It loads the robot
from the URDF its :class:`~ortho_gym.robot.spec.RobotSpec` generates (the same file the
Pinocchio model loads) and the *true* surface body once, then is reset by state and stepped
one physics tick at a time with joint torques.

Plant and model
---------------
The plant is made to obey exactly the model the controllers use,

    H(q) q̈ + C(q, q̇) q̇ + g(q) + B₀ q̇ = τ + J_xᵀ f_contact,

with B₀ the joint damping written into the URDF:

* inertias come from the URDF (``URDF_USE_INERTIA_FROM_FILE``);
* PyBullet's default link damping (0.04, a velocity-proportional drag on every link that
  ``calculateInverseDynamics`` ignores) is set to zero;
* the URDF joint damping is applied by PyBullet itself, explicitly, as the joint torque
  −B₀ q̇ of the current velocity (verified to 1e-13 rad/s² against
  ``calculateMassMatrix``/``calculateInverseDynamics``), so the world adds nothing;
  :attr:`World.joint_damping` reports the values PyBullet read;
* the default velocity motors are disabled, and torques are sent with ``TORQUE_CONTROL``
  on every tick (a torque command lasts one tick);
* sleeping (deactivation) of the robot is disabled so that a slow arm keeps simulating;
* every joint speed is clamped at :data:`~ortho_gym.sim.stability.MAX_JOINT_VELOCITY`
  (100 rad/s, PyBullet's default, set explicitly); a joint at the clamp is no longer
  simulated faithfully, and the environments end the episode there (``"velocity_limit"``).

The joint position limits of the URDF remain active in the plant (PyBullet enforces them as
constraints); controllers must keep away from them.

Contact
-------
Only the tool tip touches the surface: collisions between the contact body and every other
robot link are disabled. The contact is compliant with stiffness k and damping c from
:class:`~ortho_gym.sim.config.WorldConfig` (static penetration f/k, PyBullet's contact slop
set to 0), frictionless by default, with rolling and spinning friction zero. The contact
body is either the surface's own body or, for cylinders and meshes, a box re-placed every
tick on the tangent plane of the true surface at the point closest to the tip (see
:attr:`WorldConfig.contact_geometry`); then the surface body is visual only.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import threading
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np
import pybullet
from numpy.typing import NDArray
from pybullet_utils.bullet_client import BulletClient

from ortho_gym.robot.spec import TOOL_LINK, RobotSpec, urdf_load_error
from ortho_gym.sim import bullet_capi
from ortho_gym.sim.collision import create_body
from ortho_gym.sim.config import RENDER_MODES, Perturbations, WorldConfig
from ortho_gym.sim.display import require_display
from ortho_gym.sim.proxy import FAR_AWAY, place_proxy
from ortho_gym.sim.render import (
    DEFAULT_SCALE,
    Overlay,
    camera_named,
    draw_overlay,
    raster_size,
    resample,
)
from ortho_gym.sim.sensor import ForceSensor
from ortho_gym.sim.stability import MAX_JOINT_VELOCITY
from ortho_gym.sim.wrench import wrench_from_rows
from ortho_gym.surfaces.base import CollisionSpec, Pose, Surface
from ortho_gym.surfaces.description import proxy_description
from ortho_gym.type_aliases import JointVector, Vec3

_DEFAULT_CONFIG = WorldConfig()
_NO_PERTURBATIONS = Perturbations()
#: Distance (m) the contact body is moved away on reset to drop stale contact points.
_FAR_AWAY = FAR_AWAY
#: What stands for a proxy world's surface body when nothing renders it (a 1 mm sphere).
_MARKER = CollisionSpec("sphere", Pose(), radius=1e-3)
#: Body kinds whose PyBullet contact is exact; others use the tangent-plane proxy on "auto".
_EXACT_KINDS = ("box", "sphere")
#: Set to ``0`` to make every world use the ``pybullet`` calls instead of the C API kernels
#: of :mod:`.bullet_capi` (for comparison; the results are the same bit for bit).
CAPI_VARIABLE = "ORTHO_GYM_BULLET_CAPI"
#: Rows of the contact-point buffer of a world (grown when a tick reports more points).
_CONTACT_ROWS = 8


class WorldClosedError(RuntimeError):
    """A world was used after :meth:`World.close`, or after its PyBullet client was
    disconnected from outside it (``pybullet.disconnect()``): it has no client to run in."""


def _tangent_quaternion(n: Vec3) -> list[float]:
    """Shortest-arc quaternion (x, y, z, w) turning the local z axis onto the unit vector n."""
    x, y, z = float(n[0]), float(n[1]), float(n[2])
    if z < -1.0 + 1e-12:
        return [1.0, 0.0, 0.0, 0.0]
    w = 1.0 + z
    norm = math.sqrt(y * y + x * x + w * w)
    return [-y / norm, x / norm, 0.0, w / norm]


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence the C-level stdout while connecting (PyBullet prints ``argv[0]=`` there)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        yield  # stdout is not a real file (captured by a test runner, a notebook): leave it
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "wb") as devnull:
            os.dup2(devnull.fileno(), fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


class TickDriver(NamedTuple):
    """A world's ids and buffers for a compiled tick loop (:meth:`World.tick_driver`):
    the C API handle, the robot, its joints' u-indices and indices (int32), the scratch of
    one joint or link state, the contact body and the tool link, the contact-information and
    contact-row buffers, the torque limits (N·m; empty: none) and the tangent-plane proxy's
    surface (:func:`~ortho_gym.surfaces.description.proxy_description`; empty: no proxy,
    the contact body is the surface's)."""

    handle: int
    robot: int
    dofs: NDArray[np.int32]
    joints: NDArray[np.int32]
    scratch: NDArray[np.float64]
    contact_body: int
    tool: int
    contact_info: NDArray[np.int64]
    contact_rows: NDArray[np.float64]
    limit: NDArray[np.float64]
    proxy: NDArray[np.float64]


@dataclass(frozen=True)
class ContactReading:
    """The tip–surface contact after the last physics tick.

    The arrays are read-only (the reading is cached for the tick).

    Attributes
    ----------
    force : float
        Normal contact force on the tip, N (>= 0): the sum of PyBullet's normal forces of
        the tip–surface contact points (the magnitude of their resultant Σ fᵢnᵢ when there
        are several points with different normals).
    in_contact : bool
        Whether the surface pushed on the tip in the last tick (``force > 0``).
    normal : ndarray, shape (3,)
        World unit normal pointing from the surface to the tip: the force-weighted mean of
        the contact normals, or the normal of the closest point when no force acts; zeros
        when PyBullet reports no tip–surface point at all.
    point : ndarray, shape (3,)
        Contact point on the surface (world, m), weighted like ``normal``; zeros when
        there is no point.
    distance : float
        Signed tip–surface distance of the closest point, m (negative: penetration);
        ``inf`` when there is no point within PyBullet's contact-breaking threshold.
    """

    force: float
    in_contact: bool
    normal: Vec3
    point: Vec3
    distance: float


@dataclass(frozen=True)
class ContactWrench:
    """The contact's force on the tool (N) and its moment about the tool centre (N·m), world
    frame, and the friction (tangential) part of the force (N)."""

    force: Vec3
    torque: Vec3
    friction: Vec3

    def as_array(self) -> NDArray[np.float64]:
        """[F_x, F_y, F_z, M_x, M_y, M_z]."""
        return np.concatenate([self.force, self.torque])


#: The tip centre of a tick without contact points (the wrench's moment arm is not used).
_ORIGIN = np.zeros(3)
_ORIGIN.setflags(write=False)

_NO_CONTACT = ContactReading(
    force=0.0, in_contact=False, normal=np.zeros(3), point=np.zeros(3), distance=math.inf
)
_NO_CONTACT.normal.setflags(write=False)
_NO_CONTACT.point.setflags(write=False)


def _read_contact(points: tuple) -> ContactReading:
    """Summarise the tuples of ``getContactPoints(robot, surface, tool_link)``.

    Fields used: 6 positionOnB, 7 contactNormalOnB (from B, the surface, to A, the tip),
    8 contactDistance, 9 normalForce. The force is the magnitude of the resultant
    Σ fᵢ nᵢ, which equals Σ fᵢ when the normals agree (always, with one point).
    """
    if not points:
        return _NO_CONTACT
    if len(points) == 1:
        pt = points[0]
        f = float(pt[9])
        normal, point = np.array(pt[7]), np.array(pt[6])
        normal.setflags(write=False)
        point.setflags(write=False)
        return ContactReading(
            force=f, in_contact=f > 0.0, normal=normal, point=point, distance=float(pt[8])
        )
    forces = np.array([pt[9] for pt in points])
    normals = np.array([pt[7] for pt in points])
    on_surface = np.array([pt[6] for pt in points])
    distances = np.array([pt[8] for pt in points])
    total = float(forces.sum())
    if total > 0.0:
        resultant = forces @ normals
        magnitude = float(np.linalg.norm(resultant))
        normal = resultant / magnitude if magnitude > 0.0 else normals[int(np.argmax(forces))]
        point = (forces / total) @ on_surface
        force = magnitude
    else:
        i = int(np.argmin(distances))
        normal, point, force = normals[i], on_surface[i], 0.0
    normal.setflags(write=False)
    point.setflags(write=False)
    return ContactReading(
        force=force,
        in_contact=force > 0.0,
        normal=normal,
        point=point,
        distance=float(distances.min()),
    )


class World:
    """One PyBullet client holding one robot arm and one constraint surface.

    Parameters
    ----------
    robot : RobotSpec
        The arm; its generated URDF must contain the link :data:`TOOL_LINK`.
    surface : Surface
        The nominal surface (the one the controllers know); the simulated body is
        ``perturbations.true_surface(surface)``.
    config : WorldConfig
        Physics settings.
    perturbations : Perturbations
        Plant-only differences (payload, inertia scale, surface pose error, friction,
        sensor noise, torque limits, delay).
    render_mode : {None, "rgb_array", "human"}
        ``"human"`` opens the PyBullet GUI (one per process); otherwise the client is
        headless (DIRECT) and :meth:`render` uses the software renderer. With None the
        robot's visual shapes are not loaded (a faster construction; the physics is the
        same) and :meth:`render` raises.

    Notes
    -----
    The world resets itself to ``robot.home_vector()`` on construction. Every reading method
    (:meth:`joint_state`, :meth:`contact`, :meth:`tip_position`, :meth:`tip_velocity`)
    queries PyBullet at most once per tick and caches the answer until the next
    :meth:`step` or :meth:`reset`; the arrays returned are read-only.
    """

    def __init__(
        self,
        robot: RobotSpec,
        surface: Surface,
        config: WorldConfig = _DEFAULT_CONFIG,
        perturbations: Perturbations = _NO_PERTURBATIONS,
        render_mode: str | None = None,
    ) -> None:
        self._closed = True  # until connected, so that __del__/close are safe
        # held by close() and by step(), reset() and render(): close() from another thread
        # waits for the call under way (its C API handle is freed by the disconnect)
        self._lock = threading.RLock()
        if render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode={render_mode!r} is not one of {RENDER_MODES}")
        if not isinstance(config, WorldConfig):
            raise ValueError(f"config={config!r} must be a WorldConfig")
        if not isinstance(perturbations, Perturbations):
            raise ValueError(f"perturbations={perturbations!r} must be a Perturbations")
        require_display(render_mode)  # PyBullet's GUI would end the process without one
        self._robot_spec = robot
        self._nominal_surface = surface
        self._true_surface = perturbations.true_surface(surface)
        self._config = config
        self._perturbations = perturbations
        self._sensor = ForceSensor(perturbations.sensor(), config.time_step)
        self._points: tuple = ()
        self._render_mode = render_mode
        self._pid = os.getpid()
        mode = pybullet.GUI if render_mode == "human" else pybullet.DIRECT
        with _quiet_stdout():
            self._client = BulletClient(connection_mode=mode)
        # The numeric id of the connection (BulletClient keeps it privately).
        self._cid: int = int(self._client._client)
        if self._cid < 0:
            raise RuntimeError(f"could not connect to PyBullet (mode {mode})")
        # the client's entry in pybullet's table of handles, to tell that it is still ours
        self._table = bullet_capi.client_table()
        self._entry = 0 if self._table is None else self._table[self._cid]
        self._closed = False
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ construction

    def _build(self) -> None:
        c = self._client
        cfg = self._config
        pert = self._perturbations
        c.setPhysicsEngineParameter(
            fixedTimeStep=cfg.time_step,
            numSubSteps=0,
            numSolverIterations=cfg.solver_iterations,
            deterministicOverlappingPairs=1,
            contactSlop=0.0,  # PyBullet's default 1e-5 m would add 10 µm to every penetration
        )
        c.setGravity(*cfg.gravity)
        if self._render_mode == "human":
            c.configureDebugVisualizer(pybullet.COV_ENABLE_GUI, 0)

        urdf = self._robot_spec.build_urdf()
        # a world that never renders needs no visual meshes (parsing the Panda's takes 40 ms
        # of a 90 ms gym.make); collisions and dynamics do not depend on them
        visuals = pybullet.URDF_IGNORE_VISUAL_SHAPES if self._render_mode is None else 0
        try:
            self._robot = int(
                c.loadURDF(
                    str(urdf),
                    basePosition=[0.0, 0.0, 0.0],
                    baseOrientation=[0.0, 0.0, 0.0, 1.0],
                    useFixedBase=True,
                    flags=pybullet.URDF_USE_INERTIA_FROM_FILE | visuals,
                )
            )
        except pybullet.error as err:
            raise ValueError(urdf_load_error(self._robot_spec, urdf, str(err))) from None
        joints: list[int] = []
        names: list[str] = []
        damping: list[float] = []
        tool = -2
        n_links = c.getNumJoints(self._robot)
        for j in range(n_links):
            info = c.getJointInfo(self._robot, j)
            if info[12].decode() == TOOL_LINK:
                tool = j
            if info[2] != pybullet.JOINT_FIXED:
                joints.append(j)
                names.append(info[1].decode())
                damping.append(float(info[6]))
        if tool == -2:
            raise ValueError(f"URDF {urdf} has no link named {TOOL_LINK!r}")
        expected = tuple(self._robot_spec.joint_names())
        if tuple(names) != expected:
            raise ValueError(
                f"movable joints of {urdf} in PyBullet {tuple(names)} differ from "
                f"robot.joint_names() {expected}"
            )
        self._joints = joints
        self._n = len(joints)
        self._joint_names = tuple(names)
        self._tool = tool
        self._joint_damping = np.array(damping)
        self._joint_damping.setflags(write=False)

        limit = pert.torque_limit
        if limit is not None and len(limit) != self._n:
            raise ValueError(
                f"torque_limit has {len(limit)} entries; the robot has {self._n} joints"
            )
        self._limit = None if limit is None else np.array(limit, dtype=float)

        # Plant == model: no link damping, no velocity motors, no sleeping.
        for link in range(-1, n_links):
            c.changeDynamics(self._robot, link, linearDamping=0.0, angularDamping=0.0)
        for link in range(n_links):  # PyBullet's default clamp, set so that it is known
            c.changeDynamics(self._robot, link, maxJointVelocity=MAX_JOINT_VELOCITY)
        c.changeDynamics(
            self._robot, -1, activationState=pybullet.ACTIVATION_STATE_DISABLE_SLEEPING
        )
        c.setJointMotorControlArray(
            self._robot, joints, pybullet.VELOCITY_CONTROL, forces=[0.0] * self._n
        )

        # The nominal inertial parameters, for set_plant.
        self._nominal_dynamics = [
            (float(info[0]), [float(v) for v in info[2]])
            for info in (c.getDynamicsInfo(self._robot, link) for link in range(-1, n_links))
        ]
        # Plant-only perturbations of the inertial parameters.
        if pert.inertia_scale != 1.0:
            for link in range(-1, n_links):
                info = c.getDynamicsInfo(self._robot, link)
                mass, inertia = float(info[0]), [float(v) for v in info[2]]
                if mass > 0.0:
                    c.changeDynamics(
                        self._robot,
                        link,
                        mass=mass * pert.inertia_scale,
                        localInertiaDiagonal=[v * pert.inertia_scale for v in inertia],
                    )
        if pert.payload_mass > 0.0:
            # A point mass at the tip centre (the tool link's centre of mass): the inertia is
            # passed explicitly, or PyBullet recomputes it from the collision sphere.
            info = c.getDynamicsInfo(self._robot, tool)
            c.changeDynamics(
                self._robot,
                tool,
                mass=float(info[0]) + pert.payload_mass,
                localInertiaDiagonal=[float(v) for v in info[2]],
            )

        # The true surface and the contact parameters. PyBullet combines the two bodies'
        # values as k = 1/(1/k_a + 1/k_b), c = c_a + c_b, mu = mu_a * mu_b.
        body_spec = self._true_surface.collision()
        geometry = cfg.contact_geometry
        if geometry == "auto":
            geometry = "body" if body_spec.kind in _EXACT_KINDS else "tangent_plane"
        self._contact_geometry = geometry
        self._proxy = geometry == "tangent_plane"
        if self._proxy:
            # the true surface, to be seen; without a render mode nobody sees it: a 1 mm marker
            # at its pose instead of its mesh (the panel's took 40 ms of gym.make)
            seen = body_spec
            if self._render_mode is None:
                seen = replace(_MARKER, pose=body_spec.pose)
            self._surface = create_body(c, seen, collision=False)
            size = max(0.05, 5.0 * self._robot_spec.tool_radius)
            self._proxy_depth = 0.5 * size
            proxy = CollisionSpec(
                "box", Pose((0.0, 0.0, -_FAR_AWAY)), half_extents=(size, size, self._proxy_depth)
            )
            self._contact_body = create_body(c, proxy, visual=False)
        else:
            self._surface = create_body(c, body_spec)
            self._contact_body = self._surface
        self._body_pose = body_spec.pose
        # The body's pose relative to the surface's own pose (moves with a set_plant).
        self._body_in_surface = self._true_surface.pose.inverse().compose(body_spec.pose)
        k2, c2 = 2.0 * cfg.contact_stiffness, 0.5 * cfg.contact_damping
        for body, link, mu in (
            (self._robot, tool, cfg.lateral_friction),
            (self._contact_body, -1, 1.0),
        ):
            c.changeDynamics(
                body,
                link,
                contactStiffness=k2,
                contactDamping=c2,
                lateralFriction=mu,
                rollingFriction=0.0,
                spinningFriction=0.0,
                restitution=0.0,
            )
        for link in range(-1, n_links):
            if link != tool:
                c.setCollisionFilterPair(self._robot, self._contact_body, link, -1, 0)

        # Hot-path callables, bound to this client once.
        self._p_motor = c.setJointMotorControlArray
        self._p_step = c.stepSimulation
        self._p_joint_states = c.getJointStates
        self._p_contacts = c.getContactPoints
        self._p_link_state = c.getLinkState
        self._p_force = c.applyExternalForce
        self._p_place = c.resetBasePositionAndOrientation
        self._project = self._true_surface.project
        self._grad = self._true_surface.grad
        self._describe_proxy()
        self._attach_capi(
            [int(c.getJointInfo(self._robot, j)[4]) for j in joints], int(c.getNumBodies())
        )

        self._xi = pert.viscous_tip_friction
        self._delay = pert.actuation_delay
        self._queue: deque[JointVector] = deque()
        self._applied = np.zeros(self._n)
        self._tick = 0
        self._clear_cache()
        self.reset(np.array(self._robot_spec.home_vector(), dtype=float))

    def _attach_capi(self, dofs: list[int], num_bodies: int) -> None:
        """Find this client's C API handle for the tick's kernels (:mod:`.bullet_capi`);
        without one (or with ``ORTHO_GYM_BULLET_CAPI=0``) the world uses ``pybullet``."""
        self._handle: int | None = None
        if os.environ.get(CAPI_VARIABLE, "1") == "0":
            self._capi_reason = f"{CAPI_VARIABLE}=0"
        else:
            self._handle, self._capi_reason = bullet_capi.client_handle(self._cid, num_bodies)
        self._dofs = np.array(dofs, dtype=np.int32)  # PyBullet's u-index of each joint
        self._joint_array = np.array(self._joints, dtype=np.int32)
        # one b3JointSensorState or one b3LinkState (the proxy's placement)
        self._state_scratch = np.zeros(
            max(bullet_capi.JOINT_STATE_DOUBLES, bullet_capi.LINK_STATE_DOUBLES)
        )
        self._contact_info = np.zeros(2, dtype=np.int64)
        self._contact_rows = np.zeros((_CONTACT_ROWS, bullet_capi.CONTACT_COLUMNS))
        self._n_points = 0

    def _clear_cache(self) -> None:
        self._js: tuple[JointVector, JointVector] | None = None
        self._js_finite = True
        self._contact: ContactReading | None = None
        self._force: float | None = None  # the normal force of the last tick's points
        self._link: tuple | None = None

    def _disconnected(self) -> bool:
        """Whether this world's client was disconnected from outside (its entry in
        pybullet's table no longer holds the handle it was connected with, or, without the
        table, ``pybullet.isConnected`` says so). ~0.15 µs with the table."""
        table = self._table
        if table is not None:
            return table[self._cid] != self._entry
        return not pybullet.isConnected(physicsClientId=self._cid)

    def require_open(self) -> None:
        """Raise :class:`WorldClosedError` unless the world can run: :meth:`close` was not
        called and its PyBullet client was not disconnected from outside. Every method that
        sends a command checks it first, so that a freed client never reaches the C API."""
        if self._closed:
            raise WorldClosedError(
                "the World is closed: its PyBullet client was disconnected by close(); "
                "build another World"
            )
        if self._disconnected():
            raise WorldClosedError(
                f"the World's PyBullet client (id {self._cid}) was disconnected outside the "
                "World, e.g. by pybullet.disconnect() without physicsClientId, which "
                "disconnects client 0; nothing can run in it: close() it and build another"
            )

    _require_open = require_open

    def _joint_vector(self, name: str, value: JointVector) -> JointVector:
        v = np.asarray(value, dtype=float)
        if v.shape != (self._n,):
            raise ValueError(f"{name} of shape {v.shape} must have shape ({self._n},)")
        if not np.isfinite(v).all():
            raise ValueError(f"{name}={v!r} must be finite")
        return v

    # ------------------------------------------------------------------ state

    def reset(self, q: JointVector, dq: JointVector | None = None) -> None:
        """Set the joint state (rad, rad/s) and restart the clock; nothing is reloaded.

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint positions, rad.
        dq : array_like, shape (n,), optional
            Joint velocities, rad/s (zeros by default).

        Notes
        -----
        The delay queue is refilled with zeros, and the contact points of the previous
        episode are dropped (the surface is moved away for one collision pass), so a reset
        world behaves bit for bit like a freshly built one.
        """
        q = self._joint_vector("q", q)
        dq = np.zeros(self._n) if dq is None else self._joint_vector("dq", dq)
        with self._lock:
            self._require_open()
            self._reset_state(q, dq)

    def _reset_state(self, q: JointVector, dq: JointVector) -> None:
        """:meth:`reset` for checked ``q``, ``dq`` (rad, rad/s)."""
        c = self._client
        for j, qj, dqj in zip(self._joints, q.tolist(), dq.tolist(), strict=True):
            c.resetJointState(self._robot, j, qj, dqj)
        self._clear_cache()
        body = self._contact_body
        c.resetBasePositionAndOrientation(body, [0.0, 0.0, _FAR_AWAY], [0.0, 0.0, 0.0, 1.0])
        c.performCollisionDetection()
        if self._proxy:
            self._place_proxy()
        else:
            c.resetBasePositionAndOrientation(
                body, list(self._body_pose.position), list(self._body_pose.orientation)
            )
        c.performCollisionDetection()
        self._queue = deque(np.zeros(self._n) for _ in range(self._delay))
        self._sensor.reset()
        self._applied = np.zeros(self._n)
        self._tick = 0
        self._clear_cache()

    def set_plant(self, perturbations: Perturbations, lateral_friction: float) -> None:
        """Change the plant to ``perturbations`` and Coulomb μ ``lateral_friction`` (a new episode).

        Every perturbation is set anew from the nominal plant: link masses and inertias
        (``inertia_scale``, then the ``payload_mass`` at the tool), the tip's friction, the
        true surface's pose, the sensor's noise and bias, the torque limits, the actuation
        delay and the viscous tip friction. Call :meth:`reset` afterwards (the delay line is
        refilled there). The world's configuration otherwise stays (one client, no reload).
        """
        self._require_open()
        if not isinstance(perturbations, Perturbations):
            raise ValueError(f"perturbations={perturbations!r} must be a Perturbations")
        limit = perturbations.torque_limit
        if limit is not None and len(limit) != self._n:
            raise ValueError(
                f"torque_limit has {len(limit)} entries; the robot has {self._n} joints"
            )
        c = self._client
        for link, (mass, inertia) in zip(
            range(-1, len(self._nominal_dynamics) - 1), self._nominal_dynamics, strict=True
        ):
            if mass <= 0.0:
                continue
            scale = perturbations.inertia_scale
            mass, inertia = mass * scale, [v * scale for v in inertia]
            if link == self._tool:
                mass += perturbations.payload_mass
            c.changeDynamics(self._robot, link, mass=mass, localInertiaDiagonal=inertia)
        c.changeDynamics(self._robot, self._tool, lateralFriction=float(lateral_friction))
        self._perturbations = perturbations
        self._sensor = ForceSensor(perturbations.sensor(), self._config.time_step)
        self._true_surface = perturbations.true_surface(self._nominal_surface)
        self._project = self._true_surface.project
        self._grad = self._true_surface.grad
        self._describe_proxy()
        pose = self._true_surface.pose.compose(self._body_in_surface)
        self._body_pose = pose
        if self._proxy:  # the visual body shows the true surface
            c.resetBasePositionAndOrientation(
                self._surface, list(pose.position), list(pose.orientation)
            )
        self._limit = None if limit is None else np.array(limit, dtype=float)
        self._xi = perturbations.viscous_tip_friction
        self._delay = perturbations.actuation_delay
        self._clear_cache()

    def _describe_proxy(self) -> None:
        """The true surface for the compiled placement of the proxy (:mod:`.proxy`): its
        description, or an empty one for a world without a proxy or a surface the kernel
        does not compute (its Python methods place the proxy then)."""
        description = None
        if self._proxy:
            description = proxy_description(self._true_surface, self._proxy_depth)
        self._proxy_description = np.zeros((0, 3)) if description is None else description

    def _place_proxy(self) -> None:
        """Put the proxy box's top face on the tangent plane at the point closest to the tip.

        Compiled (:func:`.proxy.place_proxy`: the same commands with the same values) when
        the world has a C API handle, the surface a description, and the tip's link state of
        this tick was not read yet (it would be read again); otherwise in Python."""
        handle = self._handle
        if handle is not None and self._proxy_description.shape[0] and self._link is None:
            if not place_proxy(
                handle, self._robot, self._tool, self._contact_body, self._proxy_description,
                self._state_scratch,
            ):  # fmt: skip
                raise pybullet.error("the physics server did not take the proxy's pose")
            return
        x = self.tip_position()
        try:
            p = np.asarray(self._project(x), dtype=float)
            n = np.asarray(self._grad(x), dtype=float)
        except (RuntimeError, ValueError, FloatingPointError):
            p = n = np.zeros(3)  # e.g. no closest point found: no contact this tick
        norm = float(np.linalg.norm(n))
        if not (norm > 0.0 and np.isfinite(p).all()):
            self._p_place(self._contact_body, [0.0, 0.0, -_FAR_AWAY], [0.0, 0.0, 0.0, 1.0])
            return
        n = n / norm
        centre = p - self._proxy_depth * n
        self._p_place(self._contact_body, centre.tolist(), _tangent_quaternion(n))

    def step(self, tau: JointVector) -> None:
        """Advance one physics tick with joint torques ``tau`` (N·m, shape (n,)).

        In order: clip to the torque limits, pass through the delay line, apply the
        viscous tip friction −ξẋ if the tip was in contact after the previous tick, step.
        Raises ``ValueError`` for a wrong shape or a non-finite torque, and
        :class:`WorldClosedError` for a world closed or disconnected (see :meth:`require_open`).
        """
        tau = np.array(tau, dtype=float)  # a copy: the delay line keeps it
        if tau.shape != (self._n,) or not np.isfinite(tau).all():
            self._joint_vector("tau", tau)  # raises with the reason
        with self._lock:
            self.step_owned(tau)

    def step_owned(self, tau: JointVector) -> None:
        """:meth:`step` for a torque the caller hands over: a finite float64 array of shape
        (n,) that it will not modify afterwards (the delay line may keep it). It is neither
        copied nor checked again: the env's tick loop, which has checked ‖τ‖² finite, calls
        this to save the copy and the checks of every tick. The caller holds the world
        against a close() from another thread (the env holds its own lock over a step)."""
        self._require_open()
        if self._limit is not None:
            tau = np.clip(tau, -self._limit, self._limit)
        if self._delay:
            self._queue.append(tau)
            tau = self._queue.popleft()
        self._applied = tau
        handle = self._handle
        if handle is not None and not self._proxy and self._xi == 0.0:
            if not bullet_capi.send_torques_and_step(handle, self._robot, self._dofs, tau):
                raise pybullet.error("the physics server did not complete the tick")
        else:
            if handle is None:
                self._p_motor(
                    self._robot, self._joints, pybullet.TORQUE_CONTROL, forces=tau.tolist()
                )
            elif not bullet_capi.send_torques(handle, self._robot, self._dofs, tau):
                raise pybullet.error("the physics server did not take the torques")
            if self._xi > 0.0 and self.contact().in_contact:
                self._apply_tip_force(-self._xi * self.tip_velocity())
            if self._proxy:
                self._place_proxy()
            if handle is None:
                self._p_step()
            elif not bullet_capi.step_simulation(handle):
                raise pybullet.error("the physics server did not complete the tick")
        self._tick += 1
        self._js = None
        self._contact = None
        self._force = None
        self._link = None

    def tick_driver(self) -> TickDriver | None:
        """What a compiled loop needs to run this world's ticks itself (with the kernels of
        :mod:`.bullet_capi`), or None when its ticks must go through :meth:`step_owned`:
        no C API handle, viscous tip friction or an actuation delay. With a tangent-plane
        proxy the driver's ``proxy`` describes the surface and the kernels place the proxy
        themselves; for a surface they do not compute (:attr:`places_proxy`) the loop calls
        :meth:`place_proxy` before every tick. After such a loop, call :meth:`ticks_driven`."""
        self._require_open()
        if self._handle is None or self._xi > 0.0 or self._delay:
            return None
        limit = np.empty(0) if self._limit is None else self._limit
        return TickDriver(
            self._handle, self._robot, self._dofs, self._joint_array, self._state_scratch,
            self._contact_body, self._tool, self._contact_info, self._contact_rows, limit,
            self._proxy_description,
        )  # fmt: skip

    @property
    def places_proxy(self) -> bool:
        """Whether a loop driving the ticks must call :meth:`place_proxy` before every tick:
        the contact body is the tangent-plane proxy and the driver's kernels do not place it
        (a surface without a compiled description)."""
        return self._proxy and not self._proxy_description.shape[0]

    def place_proxy(self) -> None:
        """For a loop driving the ticks (:meth:`tick_driver`): put the proxy on the tangent
        plane at the point closest to the tip for the coming tick, as :meth:`step_owned`
        does before it steps (the order of the two commands does not matter to the server)."""
        self._require_open()
        self._link = None
        self._place_proxy()

    def ticks_driven(
        self, count: int, applied: JointVector, q: JointVector, dq: JointVector,
        finite: bool, points: int,
    ) -> None:  # fmt: skip
        """Take over the state after a compiled loop ran ``count`` ticks through
        :meth:`tick_driver`: the torque ``applied`` at the last one (clipped), the joint state
        read after it (finite or not) and its number of contact points, whose rows are in the
        driver's buffer (−1: not read, or more than the buffer holds)."""
        self._tick += count
        self._applied = applied
        self._clear_cache()
        q.setflags(write=False)
        dq.setflags(write=False)
        self._js = (q, dq)
        self._js_finite = finite
        if 0 <= points <= self._contact_rows.shape[0]:
            self._n_points = points
            self._points = () if points == 0 else None
            if points == 0:
                self._force = 0.0
            elif points == 1:
                self._force = float(self._contact_rows[0, 13])
            else:
                self._points = self._point_tuples()
                self._contact = _read_contact(self._points)
                self._force = self._contact.force

    def _apply_tip_force(self, force: Vec3) -> None:
        """Apply a world-frame force (N) at the tip centre for the coming tick.

        It is applied in the tool link's frame at its origin: with ``WORLD_FRAME``,
        PyBullet's lever arm for a multibody link differs from J_xᵀ f by ~1e-7 relative.
        """
        rot = self._link_state()[5]
        r = np.array(pybullet.getMatrixFromQuaternion(rot)).reshape(3, 3)
        self._p_force(
            self._robot, self._tool, (r.T @ force).tolist(), [0.0, 0.0, 0.0], pybullet.LINK_FRAME
        )

    def joint_state(self) -> tuple[JointVector, JointVector]:
        """Joint positions q (rad) and velocities q̇ (rad/s), each shape (n,), read-only."""
        if self._js is None:
            self._read_joint_state()
        return self._js

    def joint_state_finite(self) -> bool:
        """Whether every entry of :meth:`joint_state` is finite (else the simulation has gone
        unstable). From the reading's sums, so without a numpy call."""
        if self._js is None:
            self._read_joint_state()
        return self._js_finite

    def _read_joint_state(self) -> None:
        self._require_open()
        if self._handle is not None:
            q, dq = np.empty(self._n), np.empty(self._n)
            finite = bullet_capi.read_joint_states(
                self._handle, self._robot, self._joint_array, self._state_scratch, q, dq
            )
            if finite < 0:
                raise pybullet.error("getJointStates failed")
            self._js_finite = finite == 1
            q.setflags(write=False)
            dq.setflags(write=False)
            self._js = (q, dq)
            return
        states = self._p_joint_states(self._robot, self._joints)
        positions = [s[0] for s in states]
        velocities = [s[1] for s in states]
        # a NaN or ±inf anywhere makes the sum NaN or ±inf (finite values overflow only
        # beyond 1e308, far past any joint state)
        self._js_finite = math.isfinite(sum(positions) + sum(velocities))
        q = np.array(positions)
        dq = np.array(velocities)
        q.setflags(write=False)
        dq.setflags(write=False)
        self._js = (q, dq)

    def contact(self) -> ContactReading:
        """The tip–surface contact resulting from the last tick (see :class:`ContactReading`)."""
        if self._contact is None:
            points = self._contact_points()  # with several points it builds the reading
            if self._contact is None:
                self._contact = _read_contact(points)
        return self._contact

    def _read_contacts(self) -> None:
        """Read the last tick's tip–surface contact points, once per tick: into the row
        buffer through the C API, else as ``getContactPoints``'s tuples."""
        if self._force is None:
            self._require_open()
            if self._handle is not None:
                self._read_contact_rows()
            else:
                self._read_contact_tuples()

    def _contact_points(self) -> tuple:
        """PyBullet's tip–surface contact points of the last tick (read once per tick), as
        ``getContactPoints`` gives them."""
        self._read_contacts()
        if self._points is None:  # C API path: the tuples when first asked for
            self._points = self._point_tuples()
        return self._points

    def _read_contact_tuples(self) -> None:
        """The ``pybullet`` path of :meth:`_contact_points`."""
        points = self._p_contacts(self._robot, self._contact_body, self._tool, -1)
        self._points = points
        # the force of :class:`ContactReading`, without its arrays for the common cases
        if not points:
            self._force = 0.0
        elif len(points) == 1:
            self._force = float(points[0][9])
        else:  # several points: the full reading (kept for contact())
            self._contact = _read_contact(points)
            self._force = self._contact.force

    def _read_contact_rows(self) -> None:
        """The C API path of :meth:`_contact_points`: the points into the row buffer, their
        tuples (``getContactPoints``'s) built only when there are several or when asked."""
        rows = self._contact_rows
        args = (self._handle, self._robot, self._contact_body, self._tool, -1, self._contact_info)
        count = bullet_capi.read_contact_points(*args, rows)
        if count > rows.shape[0]:  # more points than rows: a bigger buffer, read again
            self._contact_rows = rows = np.zeros((2 * count, rows.shape[1]))
            count = bullet_capi.read_contact_points(*args, rows)
        if count < 0:
            raise pybullet.error("getContactPoints failed")
        self._n_points = count
        self._points = None  # built by _point_tuples when asked for
        if count == 0:
            self._points = ()
            self._force = 0.0
        elif count == 1:
            self._force = float(rows[0, 13])
        else:  # several points: the full reading (kept for contact())
            self._points = self._point_tuples()
            self._contact = _read_contact(self._points)
            self._force = self._contact.force

    def _point_tuples(self) -> tuple:
        """The rows of the contact buffer as ``getContactPoints``'s tuples."""
        rows = self._contact_rows[: self._n_points]
        ints = rows[:, :3].copy().view(np.int32)[:, : bullet_capi.CONTACT_INT_FIELDS].tolist()
        points = []
        for i, r in zip(ints, rows.tolist(), strict=True):
            on_a, on_b, normal = tuple(r[3:6]), tuple(r[6:9]), tuple(r[9:12])
            first, second = tuple(r[16:19]), tuple(r[19:22])  # the friction directions
            points.append((*i, on_a, on_b, normal, r[12], r[13], r[14], first, r[15], second))
        return tuple(points)

    def contact_force(self) -> float:
        """``contact().force`` (N) without building the reading: the env's per-tick call."""
        if self._force is None:
            self._contact_points()
        return self._force

    def measured_force(self, rng: np.random.Generator) -> float:
        """The force sensor's reading of this tick (N; :mod:`ortho_gym.sim.sensor`).

        Normal contact force + bias + N(0, σ²) noise, then the sensor's filter, sampling and
        delay. ``rng`` is drawn from (one standard normal) only when σ is non-zero. The
        reading is not clipped at zero. Call it once per tick.
        """
        return self._sensor.read(self.contact_force(), rng)

    def contact_wrench(self) -> ContactWrench:
        """The contact force on the tool and its moment about the tool centre, world frame.

        Summed over PyBullet's contact points of the last tick: each contributes its normal
        force along ``contactNormalOnB`` (surface to tip) and its two lateral friction forces
        along their directions (fields 9–13 of ``getContactPoints``); the moment arm runs
        from the tip centre to the point on the tool (field 5). Through the C API the sums
        are compiled (:func:`ortho_gym.sim.wrench.wrench_from_rows`, the same arithmetic).
        """
        self._require_open()  # (the tip centre may be read even when the points are cached)
        if self._handle is None:
            return self._contact_wrench_of_tuples()
        self._read_contacts()
        out = np.empty((3, 3))
        centre = self._tip_centre() if self._n_points else _ORIGIN
        wrench_from_rows(self._contact_rows, self._n_points, centre, out)
        return ContactWrench(force=out[0], torque=out[1], friction=out[2])

    def _tip_centre(self) -> NDArray[np.float64]:
        """The tip centre (the tool link's frame origin, m) as ``_link_state()[4]`` gives it,
        read through the C API (the same command) unless this tick's link state was read."""
        if self._link is not None:
            return np.array(self._link[4])
        centre = np.empty(3)
        if not bullet_capi.read_link_frame_position(
            self._handle, self._robot, self._tool, self._state_scratch, centre
        ):
            raise pybullet.error("getLinkState failed")
        return centre

    def _contact_wrench_of_tuples(self) -> ContactWrench:
        """:meth:`contact_wrench` from ``getContactPoints``'s tuples, in Python floats."""
        points = self._contact_points()
        force, torque, friction = [0.0] * 3, [0.0] * 3, [0.0] * 3
        if points:
            cx, cy, cz = self._link_state()[4]  # the tip centre (tip_position())
            for p in points:
                # in Python floats, the arithmetic of numpy's elementwise ops and np.cross
                # (a × b = [a₁b₂ − a₂b₁, a₂b₀ − a₀b₂, a₀b₁ − a₁b₀]), at a tenth of the cost
                lateral = [p[10] * a + p[12] * b for a, b in zip(p[11], p[13], strict=True)]
                f = [p[9] * n + t for n, t in zip(p[7], lateral, strict=True)]
                rx, ry, rz = p[5][0] - cx, p[5][1] - cy, p[5][2] - cz
                moment = (ry * f[2] - rz * f[1], rz * f[0] - rx * f[2], rx * f[1] - ry * f[0])
                for i in range(3):
                    force[i] += f[i]
                    friction[i] += lateral[i]
                    torque[i] += moment[i]
        return ContactWrench(force=np.array(force), torque=np.array(torque),
                             friction=np.array(friction))  # fmt: skip

    def _link_state(self) -> tuple:
        if self._link is None:
            self._require_open()
            self._link = self._p_link_state(
                self._robot, self._tool, computeLinkVelocity=1, computeForwardKinematics=1
            )
        return self._link

    def tip_position(self) -> Vec3:
        """Tool-tip centre x (world frame, m), shape (3,): the tool link's frame origin."""
        return np.array(self._link_state()[4])

    def tip_velocity(self) -> Vec3:
        """Tool-tip centre velocity ẋ (world frame, m/s), shape (3,)."""
        s = self._link_state()
        (vx, vy, vz), (wx, wy, wz) = s[6], s[7]
        # v_frame = v_com + ω × (p_frame − p_com); zero lever arm for the generated tool link.
        rx, ry, rz = (a - b for a, b in zip(s[4], s[0], strict=True))
        return np.array([vx + wy * rz - wz * ry, vy + wz * rx - wx * rz, vz + wx * ry - wy * rx])

    # ------------------------------------------------------------------ rendering

    def render(
        self,
        width: int = 640,
        height: int = 480,
        camera: str = "default",
        overlay: Overlay | None = None,
        scale: float = DEFAULT_SCALE,
    ) -> NDArray[np.uint8]:
        """An RGB image (height, width, 3) uint8 from a named camera (:mod:`.render`).

        Uses PyBullet's software renderer (``ER_TINY_RENDERER``, no shadows, no segmentation
        mask), so it works headless. The scene is rasterised at ``scale`` times the size
        (0.5: a quarter of the pixels, enlarged bilinearly, the fast default; 2: supersampled
        and box-filtered, for still pictures) and resampled to it; an ``overlay`` (paths,
        force arrow, caption) is then drawn with the camera's own matrices. Raises
        ``ValueError`` for a world made with ``render_mode=None`` (it has no visual shapes)
        and for a bad size or scale.
        """
        with self._lock:
            self._require_open()
            return self._render(width, height, camera, overlay, scale)

    def _render(
        self, width: int, height: int, camera: str, overlay: Overlay | None, scale: float
    ) -> NDArray[np.uint8]:
        """:meth:`render` in an open world."""
        if not (isinstance(width, int) and isinstance(height, int) and width > 0 and height > 0):
            raise ValueError(f"width={width!r}, height={height!r} must be positive ints")
        raster = raster_size((width, height), scale)
        if self._render_mode is None:
            raise ValueError(
                "this world was made with render_mode=None, without the robot's visual "
                "shapes: make it with render_mode='rgb_array' (or 'human') to render"
            )
        view_spec = camera_named(camera)
        c = self._client
        surface_origin = np.asarray(self._true_surface.pose.position, dtype=float)
        if view_spec.target == "tool":
            target = self.tip_position()
            distance = view_spec.distance
        else:
            target = 0.5 * (surface_origin + self.tip_position()) + np.array([0.0, 0.0, 0.15])
            distance = view_spec.distance or max(1.1, 1.6 * float(np.linalg.norm(target)))
        view = c.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=target.tolist(),
            distance=distance,
            yaw=view_spec.yaw,
            pitch=view_spec.pitch,
            roll=0.0,
            upAxisIndex=2,
        )
        proj = c.computeProjectionMatrixFOV(
            fov=view_spec.fov, aspect=width / height, nearVal=0.02, farVal=20.0
        )
        _, _, rgba, _, _ = c.getCameraImage(
            raster[0],
            raster[1],
            viewMatrix=view,
            projectionMatrix=proj,
            renderer=pybullet.ER_TINY_RENDERER,
            shadow=0,
            flags=pybullet.ER_NO_SEGMENTATION_MASK,
        )
        image = np.asarray(rgba, dtype=np.uint8).reshape(raster[1], raster[0], 4)[:, :, :3]
        image = resample(np.ascontiguousarray(image), (width, height))
        if overlay is not None:
            image = draw_overlay(image, overlay, view, proj)
        return image

    # ------------------------------------------------------------------ lifetime

    def close(self) -> None:
        """Disconnect the physics client; safe to call more than once, and from another
        thread (it waits for the :meth:`step`, :meth:`reset` or :meth:`render` under way).
        A client already disconnected from outside is left alone: its id may be another
        client's by now."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._clear_cache()  # nothing cached is read after close(): every read raises
            client = getattr(self, "_client", None)
            if client is None or os.getpid() != self._pid:
                return
            if self._disconnected():
                client._client = -1  # so that BulletClient's __del__ disconnects nothing
                return
            try:
                client.disconnect()  # BulletClient forgets its id, so its __del__ is a no-op
            except pybullet.error:
                pass

    def __reduce_ex__(self, protocol: object) -> object:
        """Refuse to be copied or pickled: a copy would share (alias) this PyBullet client."""
        raise TypeError(
            "a World owns a PyBullet physics client and cannot be copied or pickled (a copy "
            "would share the client, and another process has no such client); build another "
            "World from the same robot, surface, config and perturbations instead"
        )

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: modules may already be gone
            pass

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # ------------------------------------------------------------------ properties

    @property
    def time(self) -> float:
        """Simulated time since the last reset, s."""
        return self._tick * self._config.time_step

    @property
    def ticks(self) -> int:
        """Physics ticks since the last reset."""
        return self._tick

    @property
    def n_joints(self) -> int:
        """Number of movable joints n."""
        return self._n

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the movable joints, in the order of every joint vector."""
        return self._joint_names

    @property
    def joint_damping(self) -> JointVector:
        """B₀ as PyBullet read it from the URDF, N·m·s/rad per joint (read-only)."""
        return self._joint_damping

    @property
    def applied_torque(self) -> JointVector:
        """The torque PyBullet applied in the last tick (after clipping and delay), N·m."""
        return self._applied

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` was called (the client is gone)."""
        return self._closed

    @property
    def is_connected(self) -> bool:
        """Whether the physics client is still connected (not closed, and not disconnected
        from outside the world)."""
        return not self._closed and not self._disconnected()

    @property
    def client(self) -> BulletClient:
        """The PyBullet client (for inspection; do not change the scene through it)."""
        return self._client

    @property
    def capi(self) -> tuple[bool, str]:
        """(whether the ticks go through the C API kernels of :mod:`.bullet_capi`, why not)."""
        return self._handle is not None, self._capi_reason

    @property
    def client_id(self) -> int:
        """The numeric PyBullet physics-client id (stale after :meth:`close`)."""
        return self._cid

    @property
    def robot_id(self) -> int:
        """PyBullet body id of the robot."""
        return self._robot

    @property
    def surface_id(self) -> int:
        """PyBullet body id of the true surface: visual only in tangent-plane mode, and then,
        in a world without a render mode, a 1 mm sphere at the surface's pose (its mesh is
        not loaded: nothing would show it)."""
        return self._surface

    @property
    def contact_body_id(self) -> int:
        """PyBullet body id the tip collides with (the surface body or the proxy box)."""
        return self._contact_body

    @property
    def contact_geometry(self) -> str:
        """``"body"`` or ``"tangent_plane"`` (``"auto"`` resolved)."""
        return self._contact_geometry

    @property
    def tool_link(self) -> int:
        """PyBullet link index of the tool tip."""
        return self._tool

    @property
    def joint_indices(self) -> tuple[int, ...]:
        """PyBullet joint indices of the movable joints."""
        return tuple(self._joints)

    @property
    def nominal_surface(self) -> Surface:
        """The surface the controllers know."""
        return self._nominal_surface

    @property
    def true_surface(self) -> Surface:
        """The simulated surface (the nominal one moved by the surface pose error)."""
        return self._true_surface

    @property
    def robot(self) -> RobotSpec:
        """The robot spec."""
        return self._robot_spec

    @property
    def config(self) -> WorldConfig:
        """The physics settings."""
        return self._config

    @property
    def perturbations(self) -> Perturbations:
        """The plant perturbations."""
        return self._perturbations

    @property
    def render_mode(self) -> str | None:
        """The render mode given at construction."""
        return self._render_mode
