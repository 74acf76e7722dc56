"""The contact-task environment: an arm presses its tool tip on a surface while tracing a path."""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import EnvSpec

from ortho_gym.baselines import ControllerContext, make_controller
from ortho_gym.baselines.adaptive import AdaptiveTickArrays
from ortho_gym.baselines.base import control_state
from ortho_gym.baselines.hybrid import HybridTickArrays
from ortho_gym.baselines.ilc import LearningTickArrays
from ortho_gym.baselines.protocols import (
    EstimatingController,
    LearningController,
    TorqueObservingController,
)
from ortho_gym.reference.task import Reference, ReferencePoint, build_reference
from ortho_gym.sim.config import Perturbations
from ortho_gym.sim.display import available_render_modes
from ortho_gym.sim.render import Overlay, camera_named
from ortho_gym.sim.sensor import SignalChain
from ortho_gym.sim.world import TickDriver, World, WorldClosedError
from ortho_gym.surfaces.base import Pose, Surface

from .metrics import EpisodeAccumulator
from .observation import observation_space, observe
from .plants import sample_plant
from .reward import StepCost
from .setup import RENDER_MODES, plant_description, resolve_setup
from .tasks import Placement, TaskChoice
from .termination import FailureCheck
from .tick_account import FAILURES, account_tick
from .tick_loop import (
    CONTACT,
    FAILED,
    LEFT,
    RAN,
    SERVER_ERROR,
    TORQUE_NOT_FINITE,
    UNSTABLE,
    adaptive_ticks,
    driven_tick,
    hybrid_ticks,
    law_driven_tick,
    learning_ticks,
    planned_ticks,
)
from .variation import task_variant

#: Where _driven_ticks' argument list of the tick kernels holds the torque(s), the tick, the
#: sensing state and the q and q̇ outputs (after the fields of TickDriver).
_DRIVER = len(TickDriver._fields)
_TORQUE, _TICK, _SENSE = _DRIVER, _DRIVER + 1, _DRIVER + 6
_Q, _DQ = -3, -2


#: The World methods of the Python tick loop that the compiled loop does not call.
_TICK_METHODS = ("step_owned", "joint_state", "joint_state_finite", "contact_force",
                 "measured_force")  # fmt: skip


def _render_fps(ticks_per_step: int, time_step: float) -> int | float:
    """The policy rate 1/(ticks_per_step·time_step), Hz: an ``int`` when whole (50, not 50.0).

    Gymnasium's ``utils.play`` refuses a float ``render_fps``; ``RecordVideo`` and
    ``HumanRendering`` pass it on to moviepy and pygame, which take either.
    """
    rate = 1.0 / (ticks_per_step * time_step)
    return round(rate) if math.isclose(rate, round(rate), rel_tol=1e-9) else rate


def _frozen(array: np.ndarray) -> np.ndarray:
    """``array``, made read-only (q and q̇ handed to the controller)."""
    array.setflags(write=False)
    return array


#: Force below which the tip counts as out of contact (N).
CONTACT_THRESHOLD = 1e-3


class ContactEnv(gym.Env):
    r"""An arm presses a spherical tool tip onto a smooth surface and traces a path on it.

    A robot arm simulated in PyBullet (1 kHz by default) must move its tool tip along a path on
    a workpiece surface (a dome, a pipe, a plate, a freeform panel, a board) while pressing
    with a prescribed normal force f_d(t). An analytic *base controller* — by default the
    modified hybrid computed-torque controller of the orthogonalization principle (eq. 16 of
    Arimoto et al.) — runs at every physics tick; the agent adds a residual torque on top of it,
    held over each policy step (50 Hz by default). The zero action is exactly the base
    controller.

    ## Action space

    ``Box(-1, 1, (n,), float32)``, n = number of arm joints; entries beyond ±1 (±∞
    included) are clipped, a NaN entry raises ``ValueError`` naming its index. Action a
    gives the residual torque τ_res = a ⊙ τ_scale (N·m) added to the base controller's
    torque at every tick of the policy step. A number ``action_scale`` = F (N, default 20)
    sets τ_scale,j = F·max(‖∂x/∂q_j‖, 0.05 m) at the home posture: the torque a tip force F
    exerts at joint j through its moment arm, so that every joint, the light wrist included,
    gets authority of the same physical size. A sequence of n values sets τ_scale in N·m
    directly. With ``controller="none"`` the
    action is the whole torque and τ_scale is the effort limit.

    ## Observation space

    A flat ``float32`` vector of length 6n + 10 (entries clipped to ±1e4):

    | index | size | observation                                         | unit      |
    | ----- | ---- | --------------------------------------------------- | --------- |
    | 0     | n    | joint positions q                                   | rad       |
    | n     | n    | joint velocities q̇                                 | rad/s     |
    | 2n    | n    | desired joint positions q_d                         | rad       |
    | 3n    | n    | desired joint velocities q̇_d                       | rad/s     |
    | 4n    | n    | Δq = q − q_d, times 100                             | crad      |
    | 5n    | n    | Δq̇ = q̇ − q̇_d, times 10                           | 0.1 rad/s |
    | 6n    | 3    | tip-centre error x − x_d (world frame)              | mm        |
    | 6n+3  | 1    | measured normal force f / 10 N                      | —         |
    | 6n+4  | 1    | desired force f_d / 10 N                            | —         |
    | 6n+5  | 1    | force error Δf = f − f_d, / 10 N                    | —         |
    | 6n+6  | 1    | impulse error ΔF = ∫(f − f_d)dt, / 1 N·s            | —         |
    | 6n+7  | 1    | phase t / T                                         | —         |
    | 6n+8  | 1    | pen signal (1 working, 0 on a connecting move)      | —         |
    | 6n+9  | 1    | in contact (1 or 0)                                 | —         |
    | 6n+10 | 6    | with ``observe_wrench``: contact wrench [F/10 N; M] | —         |

    The observed wrench is the one of ``info["wrench"]`` passed through the sensor's filter,
    sampling and delay (not its noise and bias, which are those of the normal force).

    ## Rewards

    Per policy step, the reward is minus the mean over its physics ticks of the cost

    c = min(w_t (e_t / 1 mm)² + w_f (Δf / 1 N)², c_max) + w_a ‖a‖² / n

    with e_t the tangential tracking error (the part of x − x_d in the tangent plane at the
    desired point), Δf the force error, ``reward_weights = (w_t, w_f, w_a) = (1, 1, 0.01)`` and
    c_max = ``cost_cap`` = 10. Each term is in ``info`` as ``cost_tangential``,
    ``cost_force``, ``cost_action``. When the episode terminates on a failure the last reward
    also carries c_max for every policy step left, so failing early never pays.

    ## Starting state

    The arm starts at rest at q_d(0) — the tip on the surface at the start of the path, with no
    force (f_d rises smoothly from 0). With ``randomize=True`` a tangential joint offset
    Q(q_d(0))·ε, ε ~ N(0, initial_joint_noise² I) (rad), is added and the tip is put back on the
    surface; all randomness comes from ``np_random`` (``reset(seed=...)``). When the plant's
    surface is shifted or tilted (``surface_offset``, ``surface_tilt``), the start is moved
    along the joint-space normal until the tip touches the *true* surface, as after an
    approach move. ``randomize``
    defaults to True, except with a controller that learns across episodes (``ilc``), whose
    method assumes identical resets: there it defaults to False and turning it on warns.

    ## Checks at make time

    The plant must be simulable at ``time_step``: PyBullet applies the joint damping B₀
    explicitly, so Δt·λ_max(H(q)⁻¹B₀) must stay ≤ 1 over the postures of the task
    (:func:`ortho_gym.sim.stability.check_plant_stability`; a light wrist behind a damped
    joint fails it, with a message naming the joint and the largest time step that works),
    and no joint of the reference may reach the simulator's velocity clamp. The URDF's
    inertials are validated when the robot spec is read (positive mass of every moving body,
    positive definite inertias obeying the triangle inequality).

    ## Episode end

    Truncation when the task's time is over (``duration`` seconds). Termination, with
    ``info["metrics"]["failure"]`` set, on: contact lost for longer than ``contact_loss_time``
    while f_d is at least 20% of its peak (``"contact_lost"``), a force above ``max_force``
    (``"force_limit"``), a joint outside its limits (``"joint_limit"``), a joint at 99% of the
    simulator's velocity clamp of 100 rad/s (``"velocity_limit"``), a tangential error
    above ``max_tracking_error`` (``"tracking_lost"``), or a non-finite state or torque
    (``"unstable"``). The episode's figures are in ``info["metrics"]`` on its last step (keys
    in :data:`ortho_gym.envs.metrics.METRIC_KEYS`), taken over every physics tick after
    ``settle_time``.

    ## Info

    Every step: ``tangential_error_mm``, ``normal_offset_mm``, ``force_desired_N``, the
    force both as the sensor measures it (``force_measured_N``, ``force_error_measured_N``;
    with ``force_noise_std``/``force_bias`` it carries the noise and bias, and it is what the
    controllers and the observation see) and as it truly acts (``force_true_N``,
    ``force_error_true_N``: the contact force of the simulator); ``force_N`` and
    ``force_error_N`` are the measured ones (kept for compatibility). The episode metrics
    and the reward use the *true* force. ``wrench``: the true contact force on the tool and
    its moment about the tool centre, world frame, [F_x, F_y, F_z, M_x, M_y, M_z] (N, N·m),
    summed over PyBullet's contact points; ``friction_force_N``: its friction (tangential)
    part (3,). Then ``in_contact``, the cost terms, ``time``,
    ``trial`` (for a learning controller, episodes since its memory was last cleared; 0 for
    the others, whose episodes are independent), the base controller's
    diagnostics (for example ``lyapunov``, V of eq. 19), and ``parameter_error`` = ‖Θ − Θ̂‖
    for a controller that estimates the plant's parameters; ``plant``: the perturbations of
    this episode's plant that differ from the nominal one (drawn at the reset for a
    randomized family, fixed otherwise; ``{}`` for the nominal plant).
    ``reset(options={"reset_learning": True})`` clears the memory of a learning controller.
    When a learning controller cannot write its ``memory_file`` after an episode, the last
    step's info carries ``memory_save_error`` (the trial's update is undone, so memory and
    file agree; a ``RuntimeWarning`` is issued too) and the episode's metrics are kept.
    ``env.unwrapped.tip_positions()`` gives the measured and desired tip centre.

    ## Copies

    ``copy.deepcopy`` and ``pickle`` raise ``TypeError``: the env owns a PyBullet client,
    which a copy would share. Make another env (vector envs pickle a factory, not an env).

    ## Arguments

    Every argument is checked at make time (:mod:`ortho_gym.envs.arguments`): a value of the
    wrong kind raises ``TypeError`` (a string for a number, ``randomize="no"``), one out of
    range ``ValueError`` (``actuation_delay=2.7``); nothing is coerced silently.

    - robot, surface, path, force: a name or an object (``RobotSpec``, ``Surface``, ``Path2D``,
      force profile or a number of newtons for a constant force). Named surfaces are placed
      in the robot's workspace by :func:`ortho_gym.envs.tasks.resolve_task`.
    - controller: base controller name (:func:`ortho_gym.baselines.controller_names`);
      ``controller_params`` overrides its config fields.
    - duration: task length (s), at most :data:`~ortho_gym.envs.arguments.MAX_DURATION` = 600 s
      (the reference holds every tick in memory).
    - surface_pose: pose of a named surface, or ``placement``
      (:class:`~ortho_gym.envs.tasks.Placement`): its orientation and offset relative to
      the tool tip at the robot's home posture (the default puts the chart origin under the
      home tip, normal up).
    - time_step: physics tick (s); ``policy_rate``: policy steps per second, a divisor of the
      physics rate 1/time_step (a policy step is a whole number of ticks).
    - settle_time: seconds excluded from the metrics at the start.
    - randomize, initial_joint_noise: per-episode initial offset.
    - task_variants: K ≥ 1 variants of the task (:mod:`ortho_gym.envs.variation`: the path run
      backwards, the force profile scaled within [0.8, 1.2]); with ``randomize`` each episode
      draws one from ``np_random``, its index is ``info["variant"]``.
    - action_scale, reward_weights, cost_cap: see above.
    - max_force (N, default max(50, 5·max f_d)), contact_loss_time (s), max_tracking_error (m).
    - contact_stiffness (N/m), contact_damping (N·s/m), tip_friction (viscous ξ, N·s/m, known
      to the controllers), and the plant perturbations the controllers are not told:
      ``scenario`` (a name from :data:`ortho_gym.envs.scenarios.SCENARIO_NAMES`, default
      ``"nominal"``) and, overriding its values, lateral_friction (Coulomb μ), payload_mass (kg),
      inertia_scale, surface_offset (m), surface_tilt (rad, rad), force_noise_std (N),
      force_bias (N), torque_limit (N·m, one value or one per joint), actuation_delay (ticks).
    - ``surface_offset`` d moves the true surface so that at the task's contact point p₀ (where
      the reference starts: x_d(0) − r n_d(0)) it stands d·n₀·u further out along its outward
      normal n₀ there (d < 0: lower). The direction u is the surface frame's local z where that
      is within 45° of n₀ (a plane's normal: d exactly; the sphere's pole and the panel's
      mid-plane normal on the registered ids: 0.9992 d and 0.9917 d), else n₀ itself (the
      cylinders, whose frame z is their axis, along which a shift would change nothing). It is
      a rigid displacement (a misplaced workpiece, not a resized one): where the normal n
      differs from n₀ the surface moves by d·n·u (on PlanarCircle, whose path turns the
      normal by ±43°, from d at the start to about 0.06 d at the end).
    - ``surface_tilt`` (θ_x, θ_y) turns the true surface by θ_x about the surface frame's local
      x axis, then by θ_y about its local y axis, through the frame origin (a plane's and a
      panel's chart origin, a cylinder's axis midpoint), except where a turn about the origin is
      a symmetry (a sphere's centre): there through p₀. For a named surface placed by
      ``placement`` the frame's x and y are the chart's u and v directions at the chart origin
      (a cylinder's x is its normal there, y the u direction and z its axis).
    - The controllers keep the nominal surface
      (:meth:`ortho_gym.sim.config.Perturbations.anchored`).
    - The delays are bounded by the episode (N ticks = ``duration``/``time_step``): an
      ``actuation_delay`` (or the top of its ``plant_ranges`` range, two integers) must be < N,
      so that a commanded torque is applied, and the sensor's first sample after the start
      must reach its output within the episode (the ``sensor_rate`` period in ticks plus
      ``sensor_delay`` ≤ N); ``sensor_rate``, like ``policy_rate``, must divide the physics
      rate.
    - The force sensor (:mod:`ortho_gym.sim.sensor`): ``force_noise_std`` and ``force_bias``
      (N), a first-order low-pass ``sensor_cutoff`` (Hz), a ``sensor_rate`` (Hz, sample and
      hold) and a ``sensor_delay`` (ticks); what the controllers, the observation and
      ``force_measured_N`` see, never the metrics. ``observe_wrench``: add the contact wrench
      to the observation.
    - A randomized scenario family (``payload_random``, ``inertia_random``, ``friction_random``,
      ``surface_pose_random``, ``sensor_random``, ``delay_random``, ``torque_limits_random``;
      :mod:`ortho_gym.envs.plants`) draws its perturbations from ``np_random`` at every
      ``reset()``; ``plant_ranges`` = {quantity: (low, high)} overrides its ranges, and an
      explicit perturbation argument fixes that quantity instead.
    - render_mode: ``None``, ``"rgb_array"`` (software renderer, works headless; one frame per
      policy step, ``metadata["render_fps"]`` is the policy rate) or ``"human"``
      (PyBullet GUI; ``ValueError`` at make time when no display is available, and such an
      instance's ``metadata["render_modes"]`` lists ``"rgb_array"`` only). ``reset()``
      after ``close()`` opens a new world.
    - camera: the view of ``render()`` (:data:`ortho_gym.sim.render.CAMERAS`: ``"default"``,
      the arm, the tool and the surface; ``"scene"``; ``"tool"``, the tool up close;
      ``"side"``; ``"top"``).
    - use_cache: read and write the reference caches (:mod:`ortho_gym.reference.task`);
      ``False`` computes the reference afresh and stores it nowhere.

    ## Version history

    * v0: initial release.
    * v1: every id at once (the ids' ``-v0`` are no longer registered: gymnasium refuses them
      with ``DeprecatedEnv`` naming ``-v1``). On valid input: ``controller="adaptive"`` adds
      the composite torque term of Slotine and Li to its update (``torque_adaptation_rate``
      300 1/s from the end of its 1 s warm-up; 0 gives the v0 law), so it converges within
      the episode under an unknown payload; a joint at the simulator's velocity clamp
      ends the episode with ``failure="velocity_limit"``; ``info`` reports the true and the
      measured force, the episode's ``plant``, the contact ``wrench`` and its friction part;
      ``metadata["render_fps"]`` is the policy rate. Refused now at make time or at the call
      (was accepted or coerced): a plant numerically unstable at the chosen time step
      (Δt·λ_max(H⁻¹B₀) > 1 over the task's postures), URDF inertials that no rigid body has,
      a NaN action (``ValueError``), ``randomize="no"``, ``actuation_delay=2.7``, a
      ``policy_rate`` not dividing 1/``time_step``, strings for numbers, an unbounded
      ``duration``, ``render_mode="human"`` without a display. New arguments: ``use_cache``,
      ``plant_ranges`` (randomized scenario families), the sensor model's ``sensor_cutoff``,
      ``sensor_rate``, ``sensor_delay`` and ``observe_wrench`` (their defaults keep the v0
      observation and sensor).
    * v2: every id at once (``-v1`` is refused by gymnasium naming ``-v2``). On valid input:
      ``controller="adaptive"``'s composite torque term predicts with the torque the plant
      received (the law's u plus the residual, after the torque limits and the actuation
      delay line), which the env reports after every tick, instead of the law's own u:
      episodes with a non-zero action, binding torque limits or an actuation delay change,
      zero-action episodes within the limits and without delay are bit-identical
      (``adaptive_paper`` has no composite term). ``surface_offset`` moves a cylinder along
      the outward normal at the task's contact point (PlanarCircle, GrindCylinder: it moved
      them along their axis and changed nothing) and ``surface_tilt`` turns a sphere about
      that point (PolishSphere, Contact: a turn about its centre changed nothing); the other
      surfaces' true pose is unchanged. Refused at make time (was accepted): an
      ``actuation_delay``, or the top of its range, not shorter than the episode; a delay range
      that is not two integers; a sensor whose first sample after the start does not reach
      its output within the episode; a ``sensor_rate`` that does not divide the physics rate
      (it was rounded); ``plant_ranges`` of strings or bools, or not a mapping. A closed env,
      or one whose PyBullet client was disconnected from outside, raises ``WorldClosedError``
      from ``step`` and ``render`` (with the C API it could crash the process); ``reset()``
      then starts over in a new world.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 50}  # noqa: RUF012
    _spec: EnvSpec | None = None

    def __init__(
        self,
        robot: TaskChoice = "iiwa7",
        surface: TaskChoice = "sphere",
        path: TaskChoice | None = None,
        force: TaskChoice = 10.0,
        controller: str = "hybrid",
        controller_params: Mapping[str, Any] | None = None,
        duration: float | None = None,
        surface_pose: Pose | None = None,
        placement: Placement | None = None,
        time_step: float = 1e-3,
        policy_rate: float = 50.0,
        settle_time: float = 0.5,
        randomize: bool | None = None,
        initial_joint_noise: float = 0.005,
        task_variants: int = 1,
        action_scale: float | Sequence[float] = 20.0,
        reward_weights: tuple[float, float, float] = (1.0, 1.0, 0.01),
        cost_cap: float = 10.0,
        max_force: float | None = None,
        contact_loss_time: float = 0.05,
        max_tracking_error: float = 0.05,
        contact_stiffness: float = 1e5,
        contact_damping: float | None = None,
        tip_friction: float = 0.0,
        scenario: str = "nominal",
        lateral_friction: float | None = None,
        payload_mass: float | None = None,
        inertia_scale: float | None = None,
        surface_offset: float | None = None,
        surface_tilt: tuple[float, float] | None = None,
        force_noise_std: float | None = None,
        force_bias: float | None = None,
        torque_limit: float | Sequence[float] | None = None,
        actuation_delay: int | None = None,
        plant_ranges: Mapping[str, tuple[float, float]] | None = None,
        sensor_cutoff: float | None = None,
        sensor_delay: int = 0,
        sensor_rate: float | None = None,
        observe_wrench: bool = False,
        render_mode: str | None = None,
        camera: str = "default",
        use_cache: bool = True,
    ) -> None:
        super().__init__()
        setup = resolve_setup(
            robot=robot,
            surface=surface,
            path=path,
            force=force,
            controller=controller,
            controller_params=controller_params,
            duration=duration,
            surface_pose=surface_pose,
            placement=placement,
            time_step=time_step,
            policy_rate=policy_rate,
            settle_time=settle_time,
            randomize=randomize,
            initial_joint_noise=initial_joint_noise,
            task_variants=task_variants,
            action_scale=action_scale,
            reward_weights=reward_weights,
            cost_cap=cost_cap,
            max_force=max_force,
            contact_loss_time=contact_loss_time,
            max_tracking_error=max_tracking_error,
            contact_stiffness=contact_stiffness,
            contact_damping=contact_damping,
            tip_friction=tip_friction,
            scenario=scenario,
            lateral_friction=lateral_friction,
            payload_mass=payload_mass,
            inertia_scale=inertia_scale,
            surface_offset=surface_offset,
            surface_tilt=surface_tilt,
            force_noise_std=force_noise_std,
            force_bias=force_bias,
            torque_limit=torque_limit,
            actuation_delay=actuation_delay,
            plant_ranges=plant_ranges,
            sensor_cutoff=sensor_cutoff,
            sensor_delay=sensor_delay,
            sensor_rate=sensor_rate,
            observe_wrench=observe_wrench,
            render_mode=render_mode,
            use_cache=use_cache,
        )
        camera_named(camera)  # ValueError listing the named cameras
        self.camera = camera
        self._traced: list[np.ndarray] = []  # tip positions of the episode, for rendering
        # Per instance: without a display "human" is not offered (the class keeps both), and
        # a frame per policy step plays at the policy rate (a recorded video in real time).
        self.metadata = {
            **type(self).metadata,
            "render_modes": available_render_modes(),
            "render_fps": _render_fps(setup.ticks_per_step, setup.time_step),
        }
        self.setup = setup
        self.render_mode = render_mode
        self.scenario = setup.scenario
        self.task = task = setup.task
        self.model = model = setup.model
        self.n_joints = n = model.n
        self._references: dict[int, Reference] = {0: setup.reference}
        self.reference: Reference = setup.reference
        self._variant = 0
        self._dt = setup.time_step
        self._ticks_per_step = setup.ticks_per_step
        self._last_tick = self.reference.n_ticks - 1
        self._action_scale = setup.action_scale
        self.controller_name = controller
        self.controller = make_controller(
            controller,
            ControllerContext(
                model=model,
                surface=task.surface,
                time_step=self._dt,
                n_ticks=self.reference.n_ticks,
                tip_friction=setup.tip_friction,
                task_id=repr(task),
            ),
            controller_params,
        )
        controller_object = self.controller
        self._learning = (
            controller_object if isinstance(controller_object, LearningController) else None
        )
        self._estimating = (
            controller_object if isinstance(controller_object, EstimatingController) else None
        )
        # told the torque the plant received after every tick (the adaptive law's composite
        # term): base + residual, after the torque limits and the actuation delay line
        self._observe_applied = (
            controller_object.observe_applied
            if isinstance(controller_object, TorqueObservingController)
            else None
        )
        # held by step, reset, render and close: a close() from another thread waits for
        # the call under way, whose compiled ticks use the client's C API handle
        self._lock = threading.RLock()
        # Python's locks are not fair: a thread stepping in a loop would take the lock again
        # before a close() waiting on it. close() sets _closing first, and step, reset and
        # render then wait for _closed before they take the lock.
        self._closing = threading.Event()
        self._closed = threading.Event()
        self.world = self._new_world()
        self._tip_surface = task.surface.offset(model.tool_radius)
        self._plant_changed(setup.perturbations, setup.world.lateral_friction)

        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self.observation_space = observation_space(n, setup.observe_wrench)
        # the observed wrench passes the sensor's filter, sampling and delay (no noise)
        sensor = setup.perturbations.sensor()
        self._wrench_chain = (
            SignalChain(sensor, self._dt) if setup.observe_wrench and sensor.shapes_signal else None
        )
        self._observed_wrench = np.zeros(6)
        self._failures = FailureCheck(setup.limits)
        self._step_cost = StepCost(setup.reward)
        self._trial = 0
        self._episode_started = False
        self._tick = 0
        self._q = np.zeros(n)
        self._dq = np.zeros(n)
        self._force = 0.0
        self._true_force = 0.0
        self._impulse = 0.0
        self._in_contact = False
        self._last_torque = np.zeros(n)
        self._last_residual = np.zeros(n)
        self._tick_log: list[tuple] | None = None
        self._chain = model.kinematic_chain()  # for the compiled tick loop's estimate of x(q)
        self._driven: tuple | None = None  # what the compiled tick loop needs (_plan_ticks)
        self._point = self.reference.point(0)  # the reference at the current tick
        self._acc = EpisodeAccumulator(setup.settle_ticks, self._dt)
        self._done = False

    # ------------------------------------------------------------------ gymnasium API
    @property
    def spec(self) -> EnvSpec | None:
        """What ``gymnasium.make`` made, ``max_episode_steps`` = this instance's episode length.

        The registered ids carry no ``max_episode_steps`` (``ortho_gym.envs.registration``
        says why: a ``TimeLimit`` from the registry ignores a ``duration`` or ``policy_rate``
        override); the instance reports ⌈N/k⌉ policy steps (N physics ticks of ``duration``,
        k ticks per policy step), the step at which it truncates itself, so
        ``TimeAwareObservation``, sb3-contrib's ``TimeFeatureWrapper`` and
        ``gymnasium.make(env.spec)`` see the true length.
        """
        return self._spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        if value is not None and value.max_episode_steps is None:
            steps = math.ceil(self._last_tick / self._ticks_per_step)
            value = dataclasses.replace(value, max_episode_steps=steps)
        self._spec = value

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode: ``(observation, info)``.

        ``seed`` seeds the env's generator (the start offset, a randomized plant's draw, the
        sensor noise); the same seed gives the same episode bit for bit. ``options``:
        ``{"reset_learning": True}`` clears a learning controller's memory (it is kept across
        resets otherwise). After ``close()`` or a foreign disconnect it starts over in a new
        world. ``info`` holds the step keys of the class docstring at t = 0 and ``trial``.
        """
        self._after_pending_close()
        with self._lock:
            return self._reset_locked(seed, options)

    def _reset_locked(
        self, seed: int | None, options: dict[str, Any] | None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"reset_learning"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; valid: ['reset_learning']")
        self._start_trial(bool(options.get("reset_learning")))
        setup = self.setup
        if not self.world.is_connected:  # after close() (or a foreign disconnect): a new world
            self.world.close()
            self.world = self._new_world()
            self._closing.clear()
            self._closed.clear()
            self._plant_changed(setup.perturbations, setup.world.lateral_friction)
        if setup.plant_ranges:  # a randomized family: this episode's plant
            plant, friction = setup.episode_plant(sample_plant(setup.plant_ranges, self.np_random))
            self.world.set_plant(plant, friction)
            self._plant_changed(plant, friction)
        randomize = setup.randomize
        if randomize and setup.task_variants > 1:
            self._select_variant(int(self.np_random.integers(setup.task_variants)))
        else:
            self._select_variant(0)
        q0 = self.reference.q[0].copy()
        if randomize and setup.initial_joint_noise > 0:
            q0 = self._initial_offset(q0)
        if self._true_tip_surface is not self._tip_surface:
            # The task starts with the tool touching the workpiece: the true one, when the
            # plant's surface is shifted or tilted against the one the controllers know.
            q0 = self._onto(self._true_tip_surface, q0)
        self.world.reset(q0, np.zeros(self.n_joints))
        self.controller.reset()
        self._tick = 0
        self._point = self.reference.point(0)
        self._q, self._dq = self.world.joint_state()
        contact = self.world.contact()
        self._in_contact = bool(contact.in_contact)
        self._force = self.world.measured_force(self.np_random)
        self._true_force = float(contact.force)
        if self._wrench_chain is not None:
            self._wrench_chain.reset()
        self._observe_wrench_now()
        self._traced = []
        self._impulse = 0.0
        self._acc = EpisodeAccumulator(setup.settle_ticks, self._dt)
        self._failures.reset()
        self._done = False
        self._last_torque = np.zeros(self.n_joints)
        self._last_residual = np.zeros(self.n_joints)
        self._plan_ticks()
        return self._observation(), self._step_info(0.0, 0.0, (0.0, 0.0, 0.0))

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One policy step: ``(observation, reward, terminated, truncated, info)``.

        ``action`` (n,) in [−1, 1] is the residual torque (scaled per joint) added to the base
        controller's at each of the step's physics ticks; the zero action is exactly the
        analytic controller, a NaN action is a ``ValueError``. Reward, termination and the
        ``info`` keys (``info["metrics"]`` on the last step) are in the class docstring; a
        closed env raises ``WorldClosedError``.
        """
        self._after_pending_close()
        with self._lock:
            try:  # a closed or disconnected client must not reach the compiled ticks
                self.world.require_open()
            except WorldClosedError as err:
                raise WorldClosedError(f"{err} (reset() starts the env over in one)") from None
            return self._step_locked(action)

    def _step_locked(
        self, action: np.ndarray
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._episode_started:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode is over; call reset()")
        a = self._checked_action(action)
        residual = a * self._action_scale
        self._last_residual = residual
        reward = self.setup.reward
        step_cost = self._step_cost
        step_cost.reset()
        failure: str | None = None
        ticks = 0
        tangential = normal_offset = 0.0
        # The tick loop: one compiled call does the bookkeeping of a tick (errors, episode
        # sums, step cost, failure checks; see tick_account.py); locals save attribute reads.
        world, model, reference = self.world, self.model, self.reference
        desired, normals, desired_force = reference.position, reference.normal, reference.force
        last_row = reference.n_ticks - 1
        sums, settle_ticks = self._acc.sums, self._acc.settle_ticks
        cost_sums, weights = step_cost.sums, step_cost.kernel_weights
        checks = self._failures
        check_state, limits, lower, upper = (
            checks.state,
            checks.kernel_limits,
            checks.lower,
            checks.upper,
        )
        driven = self._driven if self._tick_log is None else None
        if driven is not None:
            failure, ticks, tangential, normal_offset = self._driven_ticks(driven, residual)
        while failure is None and ticks < self._ticks_per_step and self._tick < self._last_tick:
            torque = self._base_torque() + residual
            torque_sq = float(torque @ torque)
            if not math.isfinite(torque_sq):  # NaN or ±inf in any entry
                failure = "unstable"
                break
            world.step_owned(torque)
            if self._observe_applied is not None:
                self._observe_applied(world.applied_torque)
            self._last_torque = torque
            self._tick += 1
            ticks += 1
            if not self._sense():
                failure = "unstable"
                break
            tip = model.tip_position(self._q)
            k = min(self._tick, last_row)  # the row of self._point
            code, tangential, normal_offset = account_tick(
                tip, desired[k], normals[k], float(desired_force[k]), self._true_force,
                self._in_contact, torque_sq, self._q, self._dq, sums, settle_ticks,
                cost_sums, weights, check_state, limits, lower, upper,
            )  # fmt: skip
            if self._tick_log is not None:
                self._log_tick(tip, tangential, normal_offset, self._true_force)
            if code:
                failure = FAILURES[code]
                break
        if self.setup.observe_wrench and self._wrench_chain is None:
            self._observe_wrench_now()  # no chain: the wrench at the end of the step
        costs = step_cost.terms(ticks, reward.action_cost(a))
        cost = sum(costs)
        terminated = failure is not None
        truncated = not terminated and self._tick >= self._last_tick
        if terminated:
            remaining = math.ceil((self._last_tick - self._tick) / self._ticks_per_step)
            cost += reward.failure_cost(remaining)
        self._acc.cost += cost
        if self.render_mode is not None:
            self._traced.append(self.model.tip_position(self._q))
        info = self._step_info(tangential, normal_offset, costs)
        if terminated or truncated:
            self._done = True
            self.controller.end_episode()
            info["metrics"] = self._acc.metrics(failure)
            save_error = self._learning.save_error if self._learning is not None else None
            if save_error:  # a learning memory that could not be written (see ilc.py)
                info["memory_save_error"] = save_error
        return self._observation(), -float(cost), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``: the camera's RGB frame (480, 640, 3) of now, with
        the desired path (blue), the path traced so far (orange) and the contact force as an
        arrow from the tip (green at Δf = 0 to red at |Δf| ≥ 2 N) drawn on it."""
        if self.render_mode != "rgb_array":
            return None
        self._after_pending_close()
        with self._lock:
            return self._render_locked()

    def _render_locked(self) -> np.ndarray:
        """:meth:`render` of an ``"rgb_array"`` env."""
        tip, _ = self.tip_positions()
        desired = self.reference.position[:: max(1, self.setup.ticks_per_step // 2)]
        traced = np.array([*self._traced, tip])
        overlay = Overlay(
            desired=desired,
            traced=traced,
            tip=tip,
            force=self.world.contact_wrench().force,
            force_error=float(self._true_force - self._point.force),
            time=self._tick * self._dt,
            normal_force=float(self._true_force),
            desired_force=float(self._point.force),
            controller=self.controller_name,
        )
        return self.world.render(camera=self.camera, overlay=overlay)

    def close(self) -> None:
        """Disconnect the world's client; from another thread, once the call under way ends.

        A close() waiting for the call under way goes before the next step, reset or render
        of the thread that made it (:meth:`_after_pending_close`).
        """
        world = getattr(self, "world", None)
        if world is not None:
            self._closing.set()
            try:
                with self._lock:
                    world.close()
            finally:
                self._closed.set()

    def _after_pending_close(self) -> None:
        """Wait for a close() from another thread that is waiting for the lock (if any)."""
        if self._closing.is_set():
            self._closed.wait()

    def __reduce_ex__(self, protocol: object) -> object:
        """Refuse ``copy.deepcopy``/``pickle``: a copy would alias this env's PyBullet client."""
        raise TypeError(
            "a ContactEnv cannot be copied or pickled: it owns a PyBullet physics client, which "
            "a copy would share (and another process does not have); make another env with "
            "gymnasium.make(env.spec.id, **env.spec.kwargs), or pickle a factory that does"
        )

    # ------------------------------------------------------------------ the tick
    def _checked_action(self, action: np.ndarray) -> np.ndarray:
        """The action as float64 (n,) clipped to [−1, 1] (±∞ to ±1); NaN is a ``ValueError``.

        A NaN action is the caller's bug (a diverged policy), not an instability of the
        simulation: it stops training loudly instead of running as the zero action.
        """
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (self.n_joints,):
            raise ValueError(f"action must have shape ({self.n_joints},), got {a.shape}")
        if math.isnan(float(a.sum())):  # a NaN, or +∞ and −∞ together: look closer
            nan = np.flatnonzero(np.isnan(a))
            if nan.size:
                raise ValueError(
                    f"action has NaN at index {', '.join(str(i) for i in nan)} (action = "
                    f"{a.tolist()}); every entry must be a number (entries beyond ±1, "
                    "infinities included, are clipped)"
                )
        # np.minimum/np.maximum: the values of np.clip, without its Python-level dispatch
        return np.minimum(np.maximum(a, -1.0), 1.0)

    def record_ticks(self, enabled: bool) -> None:
        """Keep (or stop keeping) a record of every physics tick, for episode datasets.

        :meth:`take_tick_log` returns and clears it. Off by default (it costs a few
        microseconds per tick).
        """
        self._tick_log = [] if enabled else None

    def take_tick_log(self) -> dict[str, np.ndarray]:
        """The ticks recorded since the last call, as arrays named as in a dataset."""
        rows = self._tick_log or []
        if self._tick_log is not None:
            self._tick_log = []
        names = (
            "time", "q", "dq", "torque", "residual_torque", "force_measured_N", "force_true_N",
            "force_desired_N", "tangential_error_mm", "normal_offset_mm", "in_contact", "tip",
            "tip_desired", "q_desired", "dq_desired",
        )  # fmt: skip
        if not rows:
            return {}
        return {name: np.array([row[i] for row in rows]) for i, name in enumerate(names)}

    def _log_tick(self, tip: np.ndarray, tangential: float, offset: float, true: float) -> None:
        ref = self._point
        assert self._tick_log is not None
        self._tick_log.append(
            (
                self._tick * self._dt,
                self._q.copy(),
                self._dq.copy(),
                self._last_torque.copy(),
                self._last_residual.copy(),
                self._force,
                true,
                ref.force,
                1e3 * tangential,
                1e3 * offset,
                float(self._in_contact),
                np.array(tip, dtype=float),
                np.array(ref.position, dtype=float),
                np.array(ref.q, dtype=float),
                np.array(ref.dq, dtype=float),
            )
        )

    def _observe_wrench_now(self) -> None:
        """Update the observed wrench from this tick's contact (through the sensor chain)."""
        if not self.setup.observe_wrench:
            return
        wrench = self.world.contact_wrench().as_array()
        if self._wrench_chain is not None:
            wrench = np.asarray(self._wrench_chain.push(wrench), dtype=float)
        self._observed_wrench = wrench

    def _new_world(self) -> World:
        """A world of this env's plant (at construction, and after ``close()``)."""
        setup = self.setup
        return World(
            self.task.robot,
            self.task.surface,
            setup.world,
            setup.perturbations,
            render_mode=self.render_mode,
        )

    def _plan_ticks(self) -> None:
        """At a reset: whether this episode's ticks can run in compiled code
        (:mod:`.tick_loop`): a world whose ticks a kernel can drive
        (:meth:`World.tick_driver`), a force sensor that only adds its bias, the wrench
        observed without a sensor chain, and a serial chain for x(q). With a controller whose
        torque is zero, a whole policy step is one call; otherwise one call per tick follows
        the controller's (Python) ``compute``. A world whose tick methods were replaced on the
        instance (a spy or wrapper of :data:`_TICK_METHODS`) keeps the Python loop, which
        calls them.
        """
        self._driven: tuple | None = None
        sensor = self.world.perturbations.sensor()
        wrapped = any(name in vars(self.world) for name in _TICK_METHODS)
        if not (
            not wrapped
            and self._chain is not None
            and self._wrench_chain is None
            and sensor.noise_std == 0.0
            and not sensor.shapes_signal
        ):
            return
        driver = self.world.tick_driver()
        if driver is not None:
            # a whole step in one call needs a zero base torque and no proxy to place
            zero = bool(getattr(self.controller, "zero_torque", False))  # ControllerBase's
            self._driven = (driver, sensor.bias, zero and not self.world.places_proxy)

    def _step_torques(self, residual: np.ndarray, count: int) -> np.ndarray:
        """The torques (count, n) of the next ``count`` ticks when the base torque is zero:
        ``0 + residual`` (the sum the Python loop makes, signed zeros included)."""
        torque = np.zeros(self.n_joints) + residual
        return np.broadcast_to(torque, (count, self.n_joints))

    def _driven_ticks(
        self, driven: tuple, residual: np.ndarray
    ) -> tuple[str | None, int, float, float]:
        """The tick loop of :meth:`step` through the kernels of :mod:`.tick_loop`: (failure,
        ticks run, ‖e_t‖ m and e·n m of the last tick accounted).

        With a zero base torque the step's ticks are one call (:func:`.tick_loop.planned_ticks`);
        otherwise each tick is the controller's ``compute`` then one call
        (:func:`.tick_loop.driven_tick`). Every tick does what the Python loop does, in its
        order (tested bit for bit). A tick the kernel leaves to Python (several contact points)
        is finished here as the Python loop does; the loop of :meth:`step` then runs the
        remaining ticks.
        """
        driver, bias, zero = driven
        reference, checks, acc, cost = self.reference, self._failures, self._acc, self._step_cost
        sense = np.array([self._impulse, self._force, self._true_force, self._in_contact, 0, 0])
        applied = np.empty(self.n_joints)
        args = [
            *driver, None, 0, reference.n_ticks - 1, reference.position, reference.normal,
            reference.force, sense, bias, self._dt, CONTACT_THRESHOLD, *self._chain, acc.sums,
            acc.settle_ticks, cost.sums, cost.kernel_weights, checks.state, checks.kernel_limits,
            checks.lower, checks.upper, None, None, applied,
        ]  # fmt: skip
        count = min(self._ticks_per_step, self._last_tick - self._tick)
        law = self._law_arrays() if not zero else None
        if zero:
            ticks, status, code, q, dq = self._planned_step(args, residual, count)
        elif isinstance(law, HybridTickArrays):
            ticks, status, code, q, dq = self._hybrid_step(args, residual, count, law)
        elif isinstance(law, LearningTickArrays):
            inputs = (reference.q, reference.joint_impulse, reference.joint_force, *law)
            ticks, status, code, q, dq = self._one_call_step(
                learning_ticks, args, residual, count, law, inputs
            )
        elif isinstance(law, AdaptiveTickArrays):
            inputs = (reference.q, reference.dq, reference.ddq, reference.joint_impulse,
                      reference.joint_force, *law)  # fmt: skip
            ticks, status, code, q, dq = self._one_call_step(
                adaptive_ticks, args, residual, count, law, inputs
            )
        else:
            ticks, status, code, q, dq = self._controlled_ticks(args, residual, count)
        if status == SERVER_ERROR:
            raise RuntimeError("the physics server did not answer a command of the tick loop")
        impulse, force, true_force, in_contact, tangential, offset = sense.tolist()
        # the sensing state of the last tick sensed (the one before an unstable tick)
        self._impulse, self._force, self._true_force = impulse, force, true_force
        self._in_contact = in_contact > 0.0
        if ticks:
            # the world's view of the ticks run: the contact points of the last tick are in
            # the driver's rows unless the kernel stopped before them or left them to Python
            left = status in (UNSTABLE, CONTACT)
            points = -1 if left else int(driver.contact_info[0] & 0xFFFFFFFF)
            self.world.ticks_driven(ticks, applied.copy(), q, dq, status != UNSTABLE, points)
        if status in (TORQUE_NOT_FINITE, UNSTABLE):
            return "unstable", ticks, tangential, offset
        if status == CONTACT:  # the Python loop's sensing and bookkeeping of the last tick
            self._sense()
            k = min(self._tick, reference.n_ticks - 1)
            torque = self._last_torque
            code, tangential, offset = account_tick(
                self.model.tip_position(self._q), reference.position[k], reference.normal[k],
                float(reference.force[k]), self._true_force, self._in_contact,
                float(torque @ torque), self._q, self._dq, acc.sums, acc.settle_ticks,
                cost.sums, cost.kernel_weights, checks.state, checks.kernel_limits,
                checks.lower, checks.upper,
            )  # fmt: skip
        return (FAILURES[code] if code else None), ticks, tangential, offset

    def _planned_step(self, args: list, residual: np.ndarray, count: int) -> tuple:
        """:meth:`_driven_ticks` of a zero base torque: the step's ticks in one call.
        (ticks, status, code, q and q̇ after the last tick run)."""
        n = self.n_joints
        torques = np.ascontiguousarray(self._step_torques(residual, count))
        q_log, dq_log = np.empty((count, n)), np.empty((count, n))
        args[_TORQUE], args[_TICK], args[_Q], args[_DQ] = torques, self._tick, q_log, dq_log
        ticks, status, code = planned_ticks(*args)
        return self._logged_ticks(ticks, status, code, torques, q_log, dq_log)

    def _law_ran(self, law: tuple, start: int, ticks: int, status: int) -> None:
        """Tell the controller whose law a kernel ran from the env tick ``start`` which tick
        it computed last: the last tick run, or the one whose torque was not finite (its law
        ran); None when none (LEFT before the first: Python computes that tick)."""
        computed = ticks if status == TORQUE_NOT_FINITE else ticks - 1
        self.controller.ticks_computed(law, start + computed if computed >= 0 else None)

    def _logged_ticks(
        self, ticks: int, status: int, code: int, torques: np.ndarray, q_log: np.ndarray,
        dq_log: np.ndarray,
    ) -> tuple:  # fmt: skip
        """After a kernel ran ``ticks`` ticks from the env tick ``self._tick`` with their
        torques and states in the logs: the env's tick, last torque, and the q, q̇ and
        reference of the last tick sensed, as :meth:`_sense` sets them. (ticks, status,
        code, q and q̇ after the last tick run.)"""
        if not ticks:
            return ticks, status, code, self._q, self._dq
        start = self._tick
        self._tick += ticks
        self._last_torque = torques[ticks - 1].copy()
        sensed = ticks - 1 if status in (UNSTABLE, CONTACT) else ticks
        if sensed:
            self._q, self._dq = _frozen(q_log[sensed - 1]), _frozen(dq_log[sensed - 1])
            self._point = self.reference.point(start + sensed)
        return ticks, status, code, q_log[ticks - 1].copy(), dq_log[ticks - 1].copy()

    def _law_arrays(self) -> tuple | None:
        """The controller's arrays for a compiled law (``tick_arrays``: the learning and the
        hybrid controllers') when this world needs nothing placed in Python each tick, else
        None."""
        tick_arrays = getattr(self.controller, "tick_arrays", None)
        if tick_arrays is None or self.world.places_proxy or "compute" in vars(self.controller):
            return None  # (a compute replaced on the instance, a spy, is called instead)
        return tick_arrays()

    def _one_call_step(
        self, kernel: Callable[..., tuple], args: list, residual: np.ndarray, count: int,
        law: tuple, inputs: tuple,
    ) -> tuple:  # fmt: skip
        """:meth:`_driven_ticks` with the controller's law compiled into ``kernel``
        (:func:`.tick_loop.learning_ticks`, :func:`.tick_loop.hybrid_ticks`,
        :func:`.tick_loop.adaptive_ticks`): the step's ticks in one call, as
        :meth:`_planned_step`, the kernel's arguments after the env's, q, q̇ and the torque log
        being ``inputs`` (the reference's arrays, then the law's); then the controller is told
        which tick its law computed last. (ticks, status, code, q and q̇ after the last tick
        run)."""
        n, start = self.n_joints, self._tick
        q_log, dq_log, torques = np.empty((count, n)), np.empty((count, n)), np.empty((count, n))
        args[_TORQUE], args[_TICK], args[_Q], args[_DQ] = residual, start, q_log, dq_log
        ticks, status, code = kernel(*args, self._q, self._dq, torques, *inputs)
        self._law_ran(law, start, ticks, status)
        return self._logged_ticks(ticks, status, code, torques, q_log, dq_log)

    def _hybrid_step(
        self, args: list, residual: np.ndarray, count: int, law: HybridTickArrays
    ) -> tuple:
        """:meth:`_driven_ticks` with the hybrid controller's law compiled in: the step's
        ticks in one call (:func:`.tick_loop.hybrid_ticks`, Pinocchio's C++ functions called
        from the kernel) or, when the model's C++ objects cannot be reached, one call per
        tick (:func:`.tick_loop.law_driven_tick`) after the model's terms from Pinocchio in
        Python. (ticks, status, code, q and q̇ after the last tick run)."""
        reference = self.reference
        fixed = (reference.q, reference.dq, reference.ddq, reference.joint_impulse,
                 reference.joint_force)  # fmt: skip
        constants = law[2:]
        if law.pinocchio is not None:
            inputs = (*fixed, *law.pinocchio, *constants)
            return self._one_call_step(hybrid_ticks, args, residual, count, law, inputs)
        n, start = self.n_joints, self._tick
        q_log, dq_log, torques = np.empty((count, n)), np.empty((count, n)), np.empty((count, n))
        tick_terms = law.tick_terms
        q, dq = np.array(self._q), np.array(self._dq)  # writable, as the rows after
        ticks, status, code = 0, RAN, 0
        while ticks < count:
            terms = tick_terms(q, dq)
            args[_TORQUE], args[_TICK] = torques[ticks], start + ticks + 1
            args[_Q], args[_DQ] = q_log[ticks], dq_log[ticks]
            status, code = law_driven_tick(*args, residual, q, dq, *fixed, *terms, *constants)
            if status == LEFT or status == TORQUE_NOT_FINITE:
                break
            ticks += 1
            if status != RAN:  # failed, unstable, or left to Python
                break
            q, dq = q_log[ticks - 1], dq_log[ticks - 1]
        self._law_ran(law, start, ticks, status)
        return self._logged_ticks(ticks, status, code, torques, q_log, dq_log)

    def _controlled_ticks(self, args: list, residual: np.ndarray, count: int) -> tuple:
        """:meth:`_driven_ticks` with the controller: its ``compute``, then one call, per tick.
        (ticks, status, code, q and q̇ after the last tick run)."""
        n, reference, sense = self.n_joints, self.reference, args[_SENSE]
        place = self.world.place_proxy if self.world.places_proxy else None
        ticks, status, code = 0, RAN, 0
        last_q, last_dq = self._q, self._dq
        while ticks < count:
            torque = self._base_torque() + residual
            if place is not None:
                if not math.isfinite(float(torque @ torque)):
                    status = TORQUE_NOT_FINITE  # the Python loop places nothing then
                    break
                place()  # from the server's tip position of now, as step_owned does
            q, dq = np.empty(n), np.empty(n)
            args[_TORQUE], args[_TICK], args[_Q], args[_DQ] = torque, self._tick + 1, q, dq
            status, code = driven_tick(*args)
            if status == TORQUE_NOT_FINITE:
                break
            if self._observe_applied is not None:
                self._observe_applied(args[-1])  # the torque sent, clipped (driven_tick's)
            ticks += 1
            self._tick += 1
            self._last_torque = torque
            last_q, last_dq = q, dq
            if status != RAN and status != FAILED:  # unstable, or left to Python
                break
            self._q, self._dq = _frozen(q), _frozen(dq)
            self._impulse, self._force = sense[0].item(), sense[1].item()
            self._point = reference.point(self._tick)
            if status == FAILED:
                break
        return ticks, status, code, last_q, last_dq

    def _base_torque(self) -> np.ndarray:
        """The base controller's torque at the current tick (NaN when it cannot compute)."""
        tick = self._tick
        state = control_state(tick, tick * self._dt, self._q, self._dq, self._force, self._impulse)
        try:
            return self.controller.compute(state, self._point)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError):
            return np.full(self.n_joints, np.nan)

    def _sense(self) -> bool:
        """Read the state and the force sensor after a tick; False when the state is not finite.

        F = ∫f dt is integrated with the trapezoidal rule over the measured force. The
        reference point of the new tick is looked up once here, for the errors of this tick
        and the controller of the next.
        """
        world = self.world
        q, dq = world.joint_state()
        if not world.joint_state_finite():  # NaN or ±inf in any entry
            return False
        self._point = self.reference.point(self._tick)
        self._q, self._dq = q, dq
        true_force = world.contact_force()
        force = world.measured_force(self.np_random)
        self._impulse += 0.5 * (self._force + force) * self._dt
        self._force = force
        self._true_force = true_force
        if self._wrench_chain is not None:  # the chain needs every tick's wrench
            self._observe_wrench_now()
        # a reading's in_contact is force > 0, implied by force > CONTACT_THRESHOLD ≥ 0
        self._in_contact = true_force > CONTACT_THRESHOLD
        return True

    def _start_trial(self, reset_learning: bool) -> None:
        """Episode bookkeeping at a reset: end the last episode, count or clear the trials."""
        if self._episode_started and not self._done:
            self.controller.end_episode()
        if reset_learning:
            for memory in (self._learning, self._estimating):
                if memory is not None:
                    memory.reset_learning()
            self._trial = 0
        elif self._episode_started and self.setup.learns:
            self._trial += 1
        if self._learning is not None:
            # a memory loaded from a file carries its trial count with it
            self._trial = self._learning.trial
        self._episode_started = True

    # ------------------------------------------------------------------ helpers
    @property
    def trial(self) -> int:
        """Episodes since the learning memory was last cleared (0 for the first)."""
        return self._trial

    @property
    def true_parameters(self) -> np.ndarray:
        """Θ of the plant (payload and inertia scaling included), as ``RobotModel.parameters``."""
        if self._true_parameters is None:
            self._true_parameters = self.model.perturbed(
                payload_mass=self._plant_inertial[0], inertia_scale=self._plant_inertial[1]
            ).parameters()
        return self._true_parameters

    @property
    def plant(self) -> dict[str, Any]:
        """The perturbations of the current episode's plant (``info["plant"]``)."""
        return dict(self._plant)

    def _plant_changed(self, perturbations: Perturbations, lateral_friction: float) -> None:
        """Bookkeeping after the world's plant was set: true surface, Θ, ``info["plant"]``."""
        true_surface = self.world.true_surface
        self._true_tip_surface = (
            self._tip_surface
            if true_surface is self.task.surface
            else true_surface.offset(self.model.tool_radius)
        )
        inertial = (perturbations.payload_mass, perturbations.inertia_scale)
        if getattr(self, "_plant_inertial", None) != inertial:
            self._plant_inertial = inertial
            self._true_parameters: np.ndarray | None = None  # computed when asked for
        self._plant = plant_description(perturbations, lateral_friction)

    def tip_positions(self) -> tuple[np.ndarray, np.ndarray]:
        """(measured tip centre x, desired x_d) at the current tick, metres."""
        return self.model.tip_position(self._q), self.reference.position[self._tick].copy()

    @property
    def last_torque(self) -> np.ndarray:
        """The torque (N·m) applied at the last physics tick (base + residual)."""
        return self._last_torque.copy()

    @property
    def last_residual_torque(self) -> np.ndarray:
        """The residual torque a ⊙ τ_scale (N·m) of the last policy step (zeros after a reset)."""
        return self._last_residual.copy()

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇) at the current tick (rad, rad/s), copies."""
        return self._q.copy(), self._dq.copy()

    def reference_point(self) -> ReferencePoint:
        """The reference at the current tick (q_d, q̇_d, x_d, f_d, ...)."""
        return self._point

    def _initial_offset(self, q0: np.ndarray) -> np.ndarray:
        """q_d(0) + Q ε (ε ~ N(0, σ² I)), with the tip put back on the nominal surface."""
        from ortho_gym.constraint import normal_row, tangent_projector

        jac = self.model.tip_jacobian(q0)
        normal, _ = normal_row(self._tip_surface.grad(self.model.tip_position(q0)), jac)
        eps = self.np_random.normal(0.0, self.setup.initial_joint_noise, size=self.n_joints)
        return self._onto(self._tip_surface, q0 + tangent_projector(normal) @ eps)

    def _onto(self, tip_surface: Surface, q: np.ndarray) -> np.ndarray:
        """q moved along the joint-space normal until φ_r(x(q)) = 0 (Newton, ≤ 20 steps)."""
        for _ in range(20):
            x = self.model.tip_position(q)
            phi = tip_surface.phi(x)
            if abs(phi) < 1e-10:
                break
            a = self.model.tip_jacobian(q).T @ tip_surface.grad(x)
            q = q - a * (phi / float(a @ a))
        return np.clip(q, self.model.lower, self.model.upper)

    @property
    def variant(self) -> int:
        """Index of the task variant of the current episode (0 = the task itself)."""
        return self._variant

    def _select_variant(self, k: int) -> None:
        if k not in self._references:
            self._references[k] = build_reference(
                task_variant(self.task, k, self.setup.task_variants),
                self.model,
                use_cache=self.setup.use_cache,
            )
        self._variant = k
        self.reference = self._references[k]

    def _observation(self) -> np.ndarray:
        return observe(
            self._q,
            self._dq,
            self._point,
            self.model.tip_position(self._q),
            self._force,
            self._impulse,
            self._tick / max(self._last_tick, 1),
            self._in_contact,
            self._observed_wrench if self.setup.observe_wrench else None,
        )

    def _step_info(
        self, tangential: float, normal_offset: float, costs: tuple[float, float, float]
    ) -> dict[str, Any]:
        ref_force = float(self.reference.force[min(self._tick, self._last_tick)])
        info: dict[str, Any] = {
            "tangential_error_mm": 1e3 * tangential,
            "normal_offset_mm": 1e3 * normal_offset,
            "force_N": float(self._force),
            "force_desired_N": ref_force,
            "force_error_N": float(self._force - ref_force),
            "force_measured_N": float(self._force),
            "force_true_N": float(self._true_force),
            "force_error_measured_N": float(self._force - ref_force),
            "force_error_true_N": float(self._true_force - ref_force),
            "in_contact": bool(self._in_contact),
            "cost_tangential": costs[0],
            "cost_force": costs[1],
            "cost_action": costs[2],
            "time": self._tick * self._dt,
            "trial": self._trial,
            "variant": self._variant,
            "plant": dict(self._plant),
        }
        wrench = self.world.contact_wrench()
        info["wrench"] = wrench.as_array()
        info["friction_force_N"] = wrench.friction
        info.update(self.controller.diagnostics())
        if self._estimating is not None:
            error = self.true_parameters - self._estimating.parameter_estimate()
            info["parameter_error"] = float(np.linalg.norm(error))
        return info
