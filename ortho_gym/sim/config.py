"""Configuration of the simulated world: physics settings and plant perturbations.

Both classes are frozen dataclasses validated on construction; a bad value raises
``ValueError`` naming the value and the valid range. Nothing here imports pybullet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ortho_gym.surfaces.base import Pose, Surface
from ortho_gym.type_aliases import Vec3

from .sensor import SensorConfig

#: Render modes accepted by :class:`ortho_gym.sim.World`.
RENDER_MODES: tuple[str | None, ...] = (None, "rgb_array", "human")
#: Values of :attr:`WorldConfig.contact_geometry`.
CONTACT_GEOMETRIES: tuple[str, ...] = ("auto", "body", "tangent_plane")


def _finite(name: str, value: float) -> None:
    if not math.isfinite(value):
        raise ValueError(f"{name}={value!r} must be a finite number")


def _positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}={value!r} must be a finite number > 0")


def _non_negative(name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name}={value!r} must be a finite number >= 0")


@dataclass(frozen=True)
class WorldConfig:
    """Physics settings of a :class:`~ortho_gym.sim.World`.

    Parameters
    ----------
    time_step : float
        Physics tick Δt in s (1 kHz by default); every :meth:`World.step` advances this much.
    gravity : tuple of 3 float
        Gravity acceleration in the world frame, m/s².
    contact_stiffness : float
        Normal stiffness k of the tip–surface contact, N/m. The static penetration at a
        normal force f is f/k (0.1 mm at 10 N for the default).
    contact_damping : float
        Normal damping c of the tip–surface contact, N·s/m. The default 200 N·s/m is
        critical damping 2√(k m) of the default stiffness for the default 0.1 kg tool tip
        (the arm behind the tip adds effective mass, so the contact is somewhat
        under-damped in practice; PyBullet's implicit soft-contact integration adds
        numerical damping on top).
    lateral_friction : float
        Coulomb friction coefficient μ between tip and surface (dimensionless); 0 is the
        frictionless contact of the paper. The paper's viscous friction −ξẋ is a
        perturbation (:attr:`Perturbations.viscous_tip_friction`).
    solver_iterations : int
        Maximum iterations of PyBullet's constraint solver per tick (>= 1).
    contact_geometry : {"auto", "body", "tangent_plane"}
        What the tool tip collides with.

        * ``"body"``: the surface's own PyBullet body (:func:`~ortho_gym.sim.collision.create_body`
          of ``surface.collision()``). Exact for boxes (planes) and spheres; PyBullet's
          GJK contact on a cylinder is off by up to 0.7° and 7 µm, and on a triangle mesh the
          contact normal is off by up to 2.7° (probe) to 3° (sliding), with force jumps,
          because contacts with neighbouring triangles' edges replace each other in the
          contact manifold.
        * ``"tangent_plane"``: every tick, a static collision box is placed with its top face
          on the tangent plane of the true surface at the point closest to the tip centre
          (``surface.project``/``surface.grad``); the surface body is then visual only.
          PyBullet's exact sphere–box contact with this proxy gives the analytic normal and
          the penetration −(φ(x) − r) exactly (up to the surface's curvature times the
          distance the tip travels in one tick), with PyBullet's implicit, stable
          soft-contact solver. Works for any :class:`~ortho_gym.surfaces.base.Surface`.
        * ``"auto"`` (default): ``"body"`` for box and sphere bodies, ``"tangent_plane"``
          for cylinders and meshes.

    Notes
    -----
    PyBullet combines the per-body contact parameters of the two touching bodies as
    k = 1/(1/k_a + 1/k_b), c = c_a + c_b and μ = μ_a μ_b; the world sets them on the tool
    link and the surface body so that the combination equals the values given here.
    """

    time_step: float = 1e-3
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    contact_stiffness: float = 1e5
    contact_damping: float = 200.0
    lateral_friction: float = 0.0
    solver_iterations: int = 50
    contact_geometry: str = "auto"

    def __post_init__(self) -> None:
        _positive("time_step", self.time_step)
        if self.time_step > 0.01:
            raise ValueError(f"time_step={self.time_step!r} s must be <= 0.01 s")
        if len(self.gravity) != 3:
            raise ValueError(f"gravity={self.gravity!r} must have 3 components (m/s²)")
        for g in self.gravity:
            _finite("gravity component", g)
        _positive("contact_stiffness", self.contact_stiffness)
        _non_negative("contact_damping", self.contact_damping)
        _non_negative("lateral_friction", self.lateral_friction)
        if self.lateral_friction > 10.0:
            raise ValueError(
                f"lateral_friction={self.lateral_friction!r} must be in [0, 10] "
                "(PyBullet clamps the combined coefficient at 10)"
            )
        if isinstance(self.solver_iterations, bool) or not isinstance(self.solver_iterations, int):
            raise ValueError(f"solver_iterations={self.solver_iterations!r} must be an int >= 1")
        if self.solver_iterations < 1:
            raise ValueError(f"solver_iterations={self.solver_iterations!r} must be >= 1")
        if self.contact_geometry not in CONTACT_GEOMETRIES:
            raise ValueError(
                f"contact_geometry={self.contact_geometry!r} is not one of {CONTACT_GEOMETRIES}"
            )


#: Smallest cosine between the nominal frame's z and the surface normal at the task's contact
#: point for which the offset moves the surface along that z (:meth:`Perturbations.anchored`).
FRAME_Z_MIN_COSINE = math.cos(math.radians(45.0))
#: The probe turn (rad) and the tolerance (m, and on the unit normal) of the test whether a
#: turn about the frame origin leaves the surface at a point in place.
_PROBE_TURN = 0.01
_SYMMETRY_TOLERANCE = 1e-9


def _check_anchor(
    direction: tuple[float, float, float] | None, pivot: tuple[float, float, float] | None
) -> None:
    """``ValueError`` unless ``direction`` is a unit 3-vector and ``pivot`` 3 finite numbers."""
    if direction is not None:
        u = np.asarray(direction, dtype=float)
        if u.shape != (3,) or not np.all(np.isfinite(u)) or abs(float(u @ u) - 1.0) > 1e-9:
            raise ValueError(f"offset_direction={direction!r} must be a unit vector (3,) or None")
    if pivot is not None:
        c = np.asarray(pivot, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            raise ValueError(f"tilt_pivot={pivot!r} must be a point (3 finite numbers, m) or None")


def _turn_is_symmetry(nominal: Surface, point: NDArray[np.float64], normal: Vec3) -> bool:
    """Whether a turn about the nominal frame's x or y axis through its origin leaves the
    surface at ``point`` in place: φ there still 0 and the normal still ``normal``."""
    for tilt in ((_PROBE_TURN, 0.0), (0.0, _PROBE_TURN)):
        turned = nominal.with_pose(Perturbations(surface_tilt=tilt).true_pose(nominal.pose))
        height = float(turned.phi(point))
        moved = float(np.linalg.norm(np.asarray(turned.grad(point), dtype=float) - normal))
        if abs(height) <= _SYMMETRY_TOLERANCE and moved <= _SYMMETRY_TOLERANCE:
            return True
    return False


def _quat_mul(
    a: tuple[float, float, float, float], b: tuple[float, float, float, float]
) -> tuple[float, float, float, float]:
    """Hamilton product a ⊗ b of (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


@dataclass(frozen=True)
class Perturbations:
    """Differences between the simulated plant and the model the controllers use.

    All default to "no perturbation"; the controllers' model (Pinocchio, nominal surface)
    never sees any of them.

    Parameters
    ----------
    payload_mass : float
        Point mass added at the tool-tip centre, kg (tool link mass only; a point mass at
        the link's centre of mass leaves its rotational inertia unchanged).
    inertia_scale : float
        Factor (> 0) on every link's mass and rotational inertia in the plant.
    surface_offset : float
        Shift d of the true surface, m, along ``offset_direction`` (by default the local z
        axis of the nominal surface frame: the normal of a plane, the pole of a sphere).
    surface_tilt : tuple of 2 float
        Rotation of the true surface about the nominal frame's local x then local y axis,
        rad, through ``tilt_pivot`` (by default the frame origin).
    offset_direction : tuple of 3 float or None
        World unit vector u the offset moves the surface along; None: the nominal frame's
        local z. :meth:`anchored` sets it where a shift along the frame's z would not move
        the surface along its normal (a cylinder's axis).
    tilt_pivot : tuple of 3 float or None
        World point the tilt turns the surface about; None: the nominal frame's origin.
        :meth:`anchored` sets it where a turn about the origin is a symmetry (a sphere's
        centre).
    viscous_tip_friction : float
        ξ, N·s/m: a force −ξẋ at the tip centre (ẋ its world velocity) while the tip is in
        contact, the paper's friction model (the model term ξJ_xᵀJ_x q̇).
    force_noise_std : float
        Standard deviation of white Gaussian noise on the measured normal force, N.
    force_bias : float
        Constant offset on the measured normal force, N.
    torque_limit : tuple of float or None
        Per-joint actuator limits, N·m (> 0); commanded torques are clipped to ±limit.
        ``None`` means unlimited. Its length is checked against the robot by the world.
    actuation_delay : int
        Delay of the applied torque, in physics ticks (>= 0); zeros are applied during the
        first ``actuation_delay`` ticks after a reset.
    sensor_cutoff, sensor_delay, sensor_rate : float or None, int, float or None
        The force sensor's first-order low-pass cut-off (Hz), transport delay (ticks) and
        sampling rate (Hz); with ``force_noise_std`` and ``force_bias`` they are the sensor
        model of :mod:`ortho_gym.sim.sensor` (None, 0, None: no filter, delay or sampling).
    """

    payload_mass: float = 0.0
    inertia_scale: float = 1.0
    surface_offset: float = 0.0
    surface_tilt: tuple[float, float] = (0.0, 0.0)
    viscous_tip_friction: float = 0.0
    force_noise_std: float = 0.0
    force_bias: float = 0.0
    torque_limit: tuple[float, ...] | None = None
    actuation_delay: int = 0
    sensor_cutoff: float | None = None
    sensor_delay: int = 0
    sensor_rate: float | None = None
    offset_direction: tuple[float, float, float] | None = None
    tilt_pivot: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        self.sensor()  # validates the sensor fields (ValueError naming the bad one)
        _check_anchor(self.offset_direction, self.tilt_pivot)
        _non_negative("payload_mass", self.payload_mass)
        _positive("inertia_scale", self.inertia_scale)
        _finite("surface_offset", self.surface_offset)
        if len(self.surface_tilt) != 2:
            raise ValueError(
                f"surface_tilt={self.surface_tilt!r} must be 2 angles (rad about local x, y)"
            )
        for angle in self.surface_tilt:
            _finite("surface_tilt angle", angle)
            if abs(angle) >= math.pi / 2:
                raise ValueError(f"surface_tilt angle {angle!r} rad must be in (-π/2, π/2)")
        _non_negative("viscous_tip_friction", self.viscous_tip_friction)
        _non_negative("force_noise_std", self.force_noise_std)
        _finite("force_bias", self.force_bias)
        if self.torque_limit is not None:
            if len(self.torque_limit) == 0:
                raise ValueError("torque_limit=() must be None or one limit per joint (N·m)")
            for limit in self.torque_limit:
                _positive("torque_limit entry", limit)
        if isinstance(self.actuation_delay, bool) or not isinstance(self.actuation_delay, int):
            raise ValueError(f"actuation_delay={self.actuation_delay!r} must be an int >= 0")
        if self.actuation_delay < 0:
            raise ValueError(f"actuation_delay={self.actuation_delay!r} must be >= 0 ticks")

    def sensor(self) -> SensorConfig:
        """The force sensor's model (:mod:`ortho_gym.sim.sensor`)."""
        return SensorConfig(
            noise_std=self.force_noise_std,
            bias=self.force_bias,
            cutoff=self.sensor_cutoff,
            delay=self.sensor_delay,
            rate=self.sensor_rate,
        )

    @property
    def moves_surface(self) -> bool:
        """Whether the true surface differs from the nominal one."""
        return self.surface_offset != 0.0 or any(a != 0.0 for a in self.surface_tilt)

    def true_pose(self, nominal: Pose) -> Pose:
        """The true surface pose: ``nominal`` turned by Rx(θ_x)·Ry(θ_y) about the pivot c and
        shifted by d·u.

        With R the nominal rotation and W = R Rx Ry Rᵀ the tilt as a world rotation, the
        position is c + W (p − c) + d u and the rotation R Rx Ry. With neither anchor
        (:attr:`offset_direction`, :attr:`tilt_pivot`) this is ``nominal`` ∘
        translation(0, 0, d) ∘ Rx ∘ Ry.

        Parameters
        ----------
        nominal : Pose
            The pose of the surface the controllers know.

        Returns
        -------
        Pose
            The pose of the simulated surface body.
        """
        if self.offset_direction is None:
            shift = nominal.rotation @ np.array([0.0, 0.0, self.surface_offset])
        else:
            shift = self.surface_offset * np.asarray(self.offset_direction, dtype=float)
        p = np.asarray(nominal.position, dtype=float) + shift
        tx, ty = self.surface_tilt
        qx = (math.sin(tx / 2), 0.0, 0.0, math.cos(tx / 2))
        qy = (0.0, math.sin(ty / 2), 0.0, math.cos(ty / 2))
        orientation = _quat_mul(_quat_mul(nominal.orientation, qx), qy)
        if self.tilt_pivot is not None and (tx != 0.0 or ty != 0.0):
            pivot = np.asarray(self.tilt_pivot, dtype=float)
            turn = Pose(orientation=orientation).rotation @ nominal.rotation.T
            p = pivot + turn @ (np.asarray(nominal.position, dtype=float) - pivot) + shift
        return Pose(position=(float(p[0]), float(p[1]), float(p[2])), orientation=orientation)

    def anchored(self, nominal: Surface, point: Vec3) -> Perturbations:
        """These perturbations with the surface pose error anchored at ``point`` (m, world), a
        point of ``nominal`` (the task's contact point), so that the offset and the tilt act
        on the surface there.

        With n₀ the outward normal at ``point`` and z the nominal frame's local z axis:

        * the offset moves the surface along z when n₀·z ≥ cos 45° (there the surface moves
          by d·n₀·z along n₀), else along n₀ (:attr:`offset_direction`): a shift along z
          that is tangent to the surface (a cylinder's axis) would move nothing;
        * the tilt turns about ``point`` instead of the frame origin (:attr:`tilt_pivot`)
          when a turn about the origin leaves the surface at ``point`` in place, its height
          and normal there unchanged (a sphere's centre is its origin).

        Elsewhere the defaults stay, and the true pose is the same, bit for bit.
        """
        x = np.asarray(point, dtype=float)
        normal = np.asarray(nominal.grad(x), dtype=float)
        length = float(np.linalg.norm(normal))
        if not (math.isfinite(length) and length > 0.0):
            return self  # no normal there (a degenerate point): the frame's z and origin
        normal = normal / length
        z = nominal.pose.rotation[:, 2]
        direction = None
        if float(normal @ z) < FRAME_Z_MIN_COSINE:
            direction = (float(normal[0]), float(normal[1]), float(normal[2]))
        pivot = None
        if _turn_is_symmetry(nominal, x, normal):
            pivot = (float(x[0]), float(x[1]), float(x[2]))
        return replace(self, offset_direction=direction, tilt_pivot=pivot)

    def true_surface(self, nominal: Surface) -> Surface:
        """The simulated (true) surface: ``nominal`` at :meth:`true_pose`.

        Returns ``nominal`` itself when the pose is unperturbed.
        """
        if not self.moves_surface:
            return nominal
        return nominal.with_pose(self.true_pose(nominal.pose))
