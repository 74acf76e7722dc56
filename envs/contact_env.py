"""The contact-task environment: an arm presses its tool tip on a surface while tracing a path."""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ortho_gym.baselines import ControllerContext, ControlState, make_controller
from ortho_gym.baselines.registry import controller_entry
from ortho_gym.reference.task import Reference, build_reference
from ortho_gym.robot.model import RobotModel
from ortho_gym.sim.config import Perturbations, WorldConfig
from ortho_gym.sim.display import ALL_RENDER_MODES, available_render_modes, require_display
from ortho_gym.sim.stability import MAX_JOINT_VELOCITY, check_plant_stability
from ortho_gym.sim.world import World
from ortho_gym.surfaces.base import Pose

from .arguments import check_arguments, check_policy_rate
from .metrics import EpisodeAccumulator, split_error
from .scenarios import Scenario, get_scenario
from .tasks import Placement, TaskChoice, resolve_task
from .variation import peak_force_factor, task_variant

#: Scale of the force terms of the observation (N).
FORCE_SCALE = 10.0
#: Largest magnitude of any observation entry (keeps observations finite).
OBS_CLIP = 1e4
#: Force below which the tip counts as out of contact (N).
CONTACT_THRESHOLD = 1e-3
#: Joint speed (rad/s) that ends the episode (``"velocity_limit"``): 99% of the simulator's
#: clamp, where the joint is no longer simulated faithfully.
VELOCITY_LIMIT = 0.99 * MAX_JOINT_VELOCITY
#: Contact loss counts towards termination only while f_d is at least this fraction of its
#: peak: not while the force is still rising from zero at the start, when the tip is barely
#: pressed and may lift off for a few ticks while the initial error converges.
CONTACT_WANTED_FRACTION = 0.2


def _check(name: str, value: float, ok: bool, expected: str) -> None:
    if not ok:
        raise ValueError(f"{name} must be {expected}, got {value!r}")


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

    ==========  ========  ====================================================  ========
    index       size      observation                                           unit
    ==========  ========  ====================================================  ========
    0           n         joint positions q                                     rad
    n           n         joint velocities q̇                                    rad/s
    2n          n         desired joint positions q_d                           rad
    3n          n         desired joint velocities q̇_d                          rad/s
    4n          n         Δq = q − q_d, times 100                               crad
    5n          n         Δq̇ = q̇ − q̇_d, times 10                               0.1 rad/s
    6n          3         tip-centre error x − x_d (world frame)                mm
    6n+3        1         measured normal force f / 10 N                        —
    6n+4        1         desired force f_d / 10 N                              —
    6n+5        1         force error Δf = f − f_d, / 10 N                      —
    6n+6        1         impulse error ΔF = ∫(f − f_d)dt, / 1 N·s              —
    6n+7        1         phase t / T                                           —
    6n+8        1         pen signal (1 working, 0 on a connecting move)        —
    6n+9        1         in contact (1 or 0)                                   —
    ==========  ========  ====================================================  ========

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
    and the reward use the *true* force. Then ``in_contact``, the cost terms, ``time``,
    ``trial`` (for a learning controller, episodes since its memory was last cleared; 0 for
    the others, whose episodes are independent), the base controller's
    diagnostics (for example ``lyapunov``, V of eq. 19), and ``parameter_error`` = ‖Θ − Θ̂‖
    for a controller that estimates the plant's parameters.
    ``reset(options={"reset_learning": True})`` clears the memory of a learning controller.
    When a learning controller cannot write its ``memory_file`` after an episode, the last
    step's info carries ``memory_save_error`` (the trial's update is undone, so memory and
    file agree; a ``RuntimeWarning`` is issued too) and the episode's metrics are kept.

    ## Copies

    ``copy.deepcopy`` and ``pickle`` raise ``TypeError``: the env owns a PyBullet client,
    which a copy would share. Make another env (vector envs pickle a factory, not an env).
    ``env.unwrapped.tip_positions()`` gives the measured and desired tip centre.

    ## Arguments

    Every argument is checked at make time (:mod:`ortho_gym.envs.arguments`): a value of the
    wrong kind raises ``TypeError`` (a string for a number, ``randomize="no"``), one out of
    range ``ValueError`` (``actuation_delay=2.7``); nothing is coerced silently.

    robot, surface, path, force: a name or an object (``RobotSpec``, ``Surface``, ``Path2D``,
        force profile or a number of newtons for a constant force). Named surfaces are placed
        in the robot's workspace by :func:`ortho_gym.envs.tasks.resolve_task`.
    controller: base controller name (:func:`ortho_gym.baselines.controller_names`);
        ``controller_params`` overrides its config fields.
    duration: task length (s), at most :data:`~ortho_gym.envs.arguments.MAX_DURATION` = 600 s
        (the reference holds every tick in memory).
    surface_pose: pose of a named surface, or ``placement``
        (:class:`~ortho_gym.envs.tasks.Placement`): its orientation and offset relative to
        the tool tip at the robot's home posture (the default puts the chart origin under the
        home tip, normal up).
    time_step: physics tick (s); ``policy_rate``: policy steps per second, a divisor of the
        physics rate 1/time_step (a policy step is a whole number of ticks).
    settle_time: seconds excluded from the metrics at the start.
    randomize, initial_joint_noise: per-episode initial offset.
    task_variants: K ≥ 1 variants of the task (:mod:`ortho_gym.envs.variation`: the path run
        backwards, the force profile scaled within [0.8, 1.2]); with ``randomize`` each episode
        draws one from ``np_random``, its index is ``info["variant"]``.
    action_scale, reward_weights, cost_cap: see above.
    max_force (N, default max(50, 5·max f_d)), contact_loss_time (s), max_tracking_error (m).
    contact_stiffness (N/m), contact_damping (N·s/m), tip_friction (viscous ξ, N·s/m, known
    to the controllers), and the plant perturbations the controllers are not told:
    ``scenario`` (a name from :data:`ortho_gym.envs.scenarios.SCENARIO_NAMES`, default
    ``"nominal"``) and, overriding its values, lateral_friction (Coulomb μ), payload_mass (kg),
    inertia_scale, surface_offset (m), surface_tilt (rad, rad), force_noise_std (N),
    force_bias (N), torque_limit (N·m, one value or one per joint), actuation_delay (ticks).
    render_mode: ``None``, ``"rgb_array"`` (software renderer, works headless) or ``"human"``
        (PyBullet GUI; ``ValueError`` at make time when no display is available, and such an
        instance's ``metadata["render_modes"]`` lists ``"rgb_array"`` only). ``reset()``
        after ``close()`` opens a new world.
    use_cache: read and write the reference caches (:mod:`ortho_gym.reference.task`);
        ``False`` computes the reference afresh and stores it nowhere.

    ## Version history

    * v0: initial release.
    * v1 (draft, for the round's one version bump): a joint at the simulator's velocity clamp
      ends the episode with ``failure="velocity_limit"``; a plant that is numerically unstable
      at the chosen time step (Δt·λ_max(H⁻¹B₀) > 1 over the task's postures) and URDF
      inertials that no rigid body has are refused at make time; a NaN action raises
      ``ValueError``; bad arguments raise instead of being coerced (``randomize="no"``,
      ``actuation_delay=2.7``, ``policy_rate`` above 1/``time_step``, strings for numbers);
      ``duration`` is bounded; ``render_mode="human"`` without a display raises ``ValueError``;
      ``info`` reports the true and the measured force; new argument ``use_cache``.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 30}  # noqa: RUF012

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
        render_mode: str | None = None,
        use_cache: bool = True,
    ) -> None:
        check_arguments(locals())  # kinds and ranges of every argument, before any work
        super().__init__()
        # Per instance: without a display "human" is not offered (the class keeps both).
        self.metadata = {**type(self).metadata, "render_modes": available_render_modes()}
        _check_render_mode(render_mode)
        controller_entry(controller)  # fail fast on an unknown name, before any heavy work
        chosen = get_scenario(scenario)

        def pick(name: str, given: Any, nominal: Any) -> Any:
            if given is not None:
                return given
            value = chosen.value(name)
            return nominal if value is None else value

        lateral_friction = float(pick("lateral_friction", lateral_friction, 0.0))
        payload_mass = float(pick("payload_mass", payload_mass, 0.0))
        inertia_scale = float(pick("inertia_scale", inertia_scale, 1.0))
        surface_offset = float(pick("surface_offset", surface_offset, 0.0))
        surface_tilt = tuple(pick("surface_tilt", surface_tilt, (0.0, 0.0)))
        force_noise_std = float(pick("force_noise_std", force_noise_std, 0.0))
        force_bias = float(pick("force_bias", force_bias, 0.0))
        actuation_delay = int(pick("actuation_delay", actuation_delay, 0))
        self.scenario = chosen
        _check("policy_rate", policy_rate, np.isfinite(policy_rate) and policy_rate > 0, "> 0")
        _check("settle_time", settle_time, np.isfinite(settle_time) and settle_time >= 0, "≥ 0")
        _check(
            "initial_joint_noise",
            initial_joint_noise,
            np.isfinite(initial_joint_noise) and initial_joint_noise >= 0,
            "≥ 0",
        )
        _check("cost_cap", cost_cap, np.isfinite(cost_cap) and cost_cap > 0, "> 0")
        _check(
            "contact_loss_time",
            contact_loss_time,
            np.isfinite(contact_loss_time) and contact_loss_time >= 0,
            "≥ 0",
        )
        _check(
            "max_tracking_error",
            max_tracking_error,
            np.isfinite(max_tracking_error) and max_tracking_error > 0,
            "> 0 (m)",
        )
        weights = tuple(float(w) for w in reward_weights)
        _check(
            "reward_weights",
            reward_weights,
            len(weights) == 3 and all(np.isfinite(w) and w >= 0 for w in weights),
            "three finite weights ≥ 0 (tangential, force, action)",
        )
        self.render_mode = render_mode
        task = resolve_task(
            robot,
            surface,
            path,
            force,
            duration,
            surface_pose,
            time_step,
            placement,
        )
        self.task = task
        self.model = RobotModel(task.robot)
        if isinstance(task_variants, bool) or not (
            isinstance(task_variants, int) and task_variants >= 1
        ):
            raise ValueError(f"task_variants must be an integer ≥ 1, got {task_variants!r}")
        self._variants = task_variants
        self._variant = 0
        self._use_cache = use_cache
        self._references: dict[int, Reference] = {
            0: build_reference(task, self.model, use_cache=use_cache)
        }
        self.reference: Reference = self._references[0]
        n = self.model.n
        self.n_joints = n
        self._dt = task.time_step
        self._ticks_per_step = check_policy_rate(policy_rate, self._dt)
        self._last_tick = self.reference.n_ticks - 1
        self._settle_ticks = round(settle_time / self._dt)
        learns = bool(getattr(controller_entry(controller), "learns_across_episodes", False))
        if randomize is None:
            randomize = not learns
        elif randomize and learns:
            warnings.warn(
                f"controller {controller!r} learns from trial to trial and assumes identical "
                "resets (same initial state, same task); randomize=True breaks that assumption",
                stacklevel=2,
            )
        self._randomize = bool(randomize)
        self._learns = learns
        self._noise = float(initial_joint_noise)
        self._weights = weights
        self._cost_cap = float(cost_cap)
        peak = float(np.max(self.reference.force)) * peak_force_factor(task_variants)
        self._max_force = float(max_force) if max_force is not None else max(50.0, 5.0 * peak)
        _check("max_force", self._max_force, self._max_force > peak, f"> max f_d = {peak:.3g} N")
        self._contact_loss_ticks = round(contact_loss_time / self._dt)
        self._lower, self._upper = self.model.lower, self.model.upper  # copies: cache them
        self._contact_wanted = CONTACT_WANTED_FRACTION * peak
        self._max_tracking_error = float(max_tracking_error)

        self._action_scale = _action_scale(self.model, action_scale, controller == "none")
        # the plant PyBullet integrates: with the payload and inertia scaling it is given
        plant = self.model.perturbed(payload_mass=payload_mass, inertia_scale=inertia_scale)
        check_plant_stability(plant, self.reference, self._dt)

        config = WorldConfig(
            time_step=self._dt,
            contact_stiffness=contact_stiffness,
            **({} if contact_damping is None else {"contact_damping": contact_damping}),
            lateral_friction=lateral_friction,
        )
        perturbations = Perturbations(
            payload_mass=payload_mass,
            inertia_scale=inertia_scale,
            surface_offset=surface_offset,
            surface_tilt=tuple(surface_tilt),
            viscous_tip_friction=tip_friction,
            force_noise_std=force_noise_std,
            force_bias=force_bias,
            torque_limit=_torque_limits(torque_limit, chosen, self.model),
            actuation_delay=actuation_delay,
        )
        self.controller_name = controller
        self.controller = make_controller(
            controller,
            ControllerContext(
                model=self.model,
                surface=task.surface,
                time_step=self._dt,
                n_ticks=self.reference.n_ticks,
                tip_friction=float(tip_friction),
                task_id=repr(task),
            ),
            controller_params,
        )
        self._world_parts = (task.robot, task.surface, config, perturbations)
        self.world = World(*self._world_parts, render_mode=render_mode)
        self._tip_surface = task.surface.offset(self.model.tool_radius)
        true_surface = self.world.true_surface
        self._true_tip_surface = (
            self._tip_surface
            if true_surface is task.surface
            else true_surface.offset(self.model.tool_radius)
        )
        self._true_parameters = plant.parameters()

        self.action_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self.observation_space = spaces.Box(
            -OBS_CLIP, OBS_CLIP, shape=(6 * n + 10,), dtype=np.float32
        )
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
        self._acc = EpisodeAccumulator(self._settle_ticks, self._dt)
        self._no_contact_ticks = 0
        self._done = False

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"reset_learning"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; valid: ['reset_learning']")
        if self._episode_started and not self._done:
            self.controller.end_episode()
        if options.get("reset_learning"):
            reset_learning = getattr(self.controller, "reset_learning", None)
            if reset_learning is not None:
                reset_learning()
            self._trial = 0
        elif self._episode_started and self._learns:
            self._trial += 1
        controller_trial = getattr(self.controller, "trial", None)
        if isinstance(controller_trial, int):
            # a memory loaded from a file carries its trial count with it
            self._trial = controller_trial
        self._episode_started = True
        if self.world.closed:  # reset() after close() starts over in a new world
            self.world = World(*self._world_parts, render_mode=self.render_mode)
        if self._randomize and self._variants > 1:
            self._select_variant(int(self.np_random.integers(self._variants)))
        else:
            self._select_variant(0)
        q0 = self.reference.q[0].copy()
        if self._randomize and self._noise > 0:
            q0 = self._initial_offset(q0)
        if self._true_tip_surface is not self._tip_surface:
            # The task starts with the tool touching the workpiece: the true one, when the
            # plant's surface is shifted or tilted against the one the controllers know.
            q0 = self._onto(self._true_tip_surface, q0)
        self.world.reset(q0, np.zeros(self.n_joints))
        self.controller.reset()
        self._tick = 0
        self._q, self._dq = self.world.joint_state()
        contact = self.world.contact()
        self._in_contact = bool(contact.in_contact)
        self._force = self.world.measured_force(self.np_random)
        self._true_force = float(contact.force)
        self._impulse = 0.0
        self._acc = EpisodeAccumulator(self._settle_ticks, self._dt)
        self._no_contact_ticks = 0
        self._done = False
        self._last_torque = np.zeros(self.n_joints)
        return self._observation(), self._step_info(0.0, 0.0, (0.0, 0.0, 0.0))

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._episode_started:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode is over; call reset()")
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (self.n_joints,):
            raise ValueError(f"action must have shape ({self.n_joints},), got {a.shape}")
        a = _checked_action(a)
        residual = a * self._action_scale
        w_t, w_f, w_a = self._weights
        action_cost = w_a * float(a @ a) / self.n_joints
        failure: str | None = None
        sum_t = sum_f = 0.0
        ticks = 0
        tangential = normal_offset = 0.0
        while ticks < self._ticks_per_step and self._tick < self._last_tick:
            state = ControlState(
                tick=self._tick,
                time=self._tick * self._dt,
                q=self._q,
                dq=self._dq,
                force=self._force,
                impulse=self._impulse,
            )
            try:
                base = self.controller.compute(state, self.reference.point(self._tick))
            except (ValueError, FloatingPointError, np.linalg.LinAlgError):
                base = np.full(self.n_joints, np.nan)
            torque = base + residual
            if not np.isfinite(torque).all():
                failure = "unstable"
                break
            self.world.step(torque)
            self._last_torque = torque
            self._tick += 1
            ticks += 1
            q, dq = self.world.joint_state()
            if not (np.isfinite(q).all() and np.isfinite(dq).all()):
                failure = "unstable"
                break
            self._q, self._dq = q, dq
            contact = self.world.contact()
            force = self.world.measured_force(self.np_random)
            self._impulse += 0.5 * (self._force + force) * self._dt
            self._force = force
            self._true_force = contact.force
            self._in_contact = bool(contact.in_contact) and contact.force > CONTACT_THRESHOLD
            ref = self.reference.point(self._tick)
            x = self.model.tip_position(q)
            tangential, normal_offset = split_error(x, ref.position, ref.normal)
            force_error = contact.force - ref.force
            self._acc.add_tick(
                tangential,
                normal_offset,
                contact.force,
                force_error,
                self._in_contact,
                float(torque @ torque),
            )
            c_t = w_t * (tangential * 1e3) ** 2
            c_f = w_f * force_error**2
            scale = min(1.0, self._cost_cap / (c_t + c_f)) if c_t + c_f > 0 else 1.0
            sum_t += c_t * scale
            sum_f += c_f * scale
            failure = self._check_failure(q, dq, contact.force, tangential)
            if failure is not None:
                break
        ticks = max(ticks, 1)
        costs = (sum_t / ticks, sum_f / ticks, action_cost)
        cost = sum(costs)
        terminated = failure is not None
        truncated = not terminated and self._tick >= self._last_tick
        if terminated:
            remaining = math.ceil((self._last_tick - self._tick) / self._ticks_per_step)
            cost += self._cost_cap * remaining
        self._acc.cost += cost
        info = self._step_info(tangential, normal_offset, costs)
        if terminated or truncated:
            self._done = True
            self.controller.end_episode()
            info["metrics"] = self._acc.metrics(failure)
            save_error = getattr(self.controller, "save_error", None)
            if save_error:  # a learning memory that could not be written (see ilc.py)
                info["memory_save_error"] = save_error
        return self._observation(), -float(cost), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self.world.render()
        return None

    def close(self) -> None:
        world = getattr(self, "world", None)
        if world is not None:
            world.close()

    def __reduce_ex__(self, protocol: object) -> object:
        """Refuse ``copy.deepcopy``/``pickle``: a copy would alias this env's PyBullet client."""
        raise TypeError(
            "a ContactEnv cannot be copied or pickled: it owns a PyBullet physics client, which "
            "a copy would share (and another process does not have); make another env with "
            "gymnasium.make(env.spec.id, **env.spec.kwargs), or pickle a factory that does"
        )

    # ------------------------------------------------------------------ helpers
    @property
    def trial(self) -> int:
        """Episodes since the learning memory was last cleared (0 for the first)."""
        return self._trial

    @property
    def true_parameters(self) -> np.ndarray:
        """Θ of the plant (payload and inertia scaling included), as ``RobotModel.parameters``."""
        return self._true_parameters

    def tip_positions(self) -> tuple[np.ndarray, np.ndarray]:
        """(measured tip centre x, desired x_d) at the current tick, metres."""
        return self.model.tip_position(self._q), self.reference.position[self._tick].copy()

    @property
    def last_torque(self) -> np.ndarray:
        """The torque (N·m) applied at the last physics tick (base + residual)."""
        return self._last_torque.copy()

    def _initial_offset(self, q0: np.ndarray) -> np.ndarray:
        """q_d(0) + Q ε (ε ~ N(0, σ² I)), with the tip put back on the nominal surface."""
        from ortho_gym.constraint import normal_row, tangent_projector

        jac = self.model.tip_jacobian(q0)
        normal, _ = normal_row(self._tip_surface.grad(self.model.tip_position(q0)), jac)
        eps = self.np_random.normal(0.0, self._noise, size=self.n_joints)
        return self._onto(self._tip_surface, q0 + tangent_projector(normal) @ eps)

    def _onto(self, tip_surface: object, q: np.ndarray) -> np.ndarray:
        """q moved along the joint-space normal until φ_r(x(q)) = 0 (Newton, ≤ 20 steps)."""
        for _ in range(20):
            x = self.model.tip_position(q)
            phi = tip_surface.phi(x)  # type: ignore[attr-defined]
            if abs(phi) < 1e-10:
                break
            a = self.model.tip_jacobian(q).T @ tip_surface.grad(x)  # type: ignore[attr-defined]
            q = q - a * (phi / float(a @ a))
        return np.clip(q, self.model.lower, self.model.upper)

    @property
    def variant(self) -> int:
        """Index of the task variant of the current episode (0 = the task itself)."""
        return self._variant

    def _select_variant(self, k: int) -> None:
        if k not in self._references:
            self._references[k] = build_reference(
                task_variant(self.task, k, self._variants), self.model, use_cache=self._use_cache
            )
        self._variant = k
        self.reference = self._references[k]

    def _check_failure(
        self, q: np.ndarray, dq: np.ndarray, force: float, tangential: float
    ) -> str | None:
        if force > self._max_force:
            return "force_limit"
        if (q < self._lower).any() or (q > self._upper).any():
            return "joint_limit"
        if float(np.max(np.abs(dq))) >= VELOCITY_LIMIT:
            return "velocity_limit"
        if tangential > self._max_tracking_error:
            return "tracking_lost"
        if self._in_contact:
            self._no_contact_ticks = 0
        elif self.reference.force[self._tick] >= self._contact_wanted:
            self._no_contact_ticks += 1
            if self._no_contact_ticks > self._contact_loss_ticks:
                return "contact_lost"
        return None

    def _observation(self) -> np.ndarray:
        ref = self.reference.point(self._tick)
        x = self.model.tip_position(self._q)
        dq_err = self._dq - ref.dq
        obs = np.concatenate(
            [
                self._q,
                self._dq,
                ref.q,
                ref.dq,
                100.0 * (self._q - ref.q),
                10.0 * dq_err,
                1e3 * (x - ref.position),
                [
                    self._force / FORCE_SCALE,
                    ref.force / FORCE_SCALE,
                    (self._force - ref.force) / FORCE_SCALE,
                    self._impulse - ref.impulse,
                    self._tick / max(self._last_tick, 1),
                    ref.pen,
                    float(self._in_contact),
                ],
            ]
        )
        obs = np.nan_to_num(obs, nan=0.0, posinf=OBS_CLIP, neginf=-OBS_CLIP)
        return np.clip(obs, -OBS_CLIP, OBS_CLIP).astype(np.float32)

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
        }
        info.update(self.controller.diagnostics())
        estimate = getattr(self.controller, "parameter_estimate", None)
        if estimate is not None:
            info["parameter_error"] = float(np.linalg.norm(self.true_parameters - estimate()))
        return info


def _check_render_mode(render_mode: object) -> None:
    """``ValueError`` for an unknown mode, or ``"human"`` without a display (make time)."""
    if render_mode is not None and render_mode not in ALL_RENDER_MODES:
        raise ValueError(
            f"render_mode {render_mode!r} is not supported; valid: None, "
            + ", ".join(repr(m) for m in ALL_RENDER_MODES)
        )
    require_display(render_mode)  # PyBullet's GUI would end the process without a display


def _checked_action(a: np.ndarray) -> np.ndarray:
    """The action clipped to [−1, 1] (±∞ to ±1); ``ValueError`` naming the NaN entries.

    A NaN action is the caller's bug (a diverged policy), not an instability of the
    simulation: it stops training loudly instead of running as the zero action.
    """
    nan = np.flatnonzero(np.isnan(a))
    if nan.size:
        raise ValueError(
            f"action has NaN at index {', '.join(str(i) for i in nan)} (action = {a.tolist()}); "
            "every entry must be a number (entries beyond ±1, infinities included, are clipped)"
        )
    return np.clip(a, -1.0, 1.0)


#: Shortest moment arm (m) used for the residual-torque scale of a joint.
MIN_MOMENT_ARM = 0.05


def _action_scale(
    model: RobotModel, action_scale: float | Sequence[float], raw_torque: bool
) -> np.ndarray:
    """Per-joint residual-torque scale τ_scale (N·m); see the class docstring."""
    n = model.n
    if raw_torque:
        return np.asarray(model.effort_limit, dtype=float).copy()
    if isinstance(action_scale, int | float) and not isinstance(action_scale, bool):
        if not (np.isfinite(action_scale) and action_scale >= 0):
            raise ValueError(
                f"action_scale must be a tip force ≥ 0 (N) or {n} torques (N·m), "
                f"got {action_scale!r}"
            )
        arms = np.linalg.norm(model.tip_jacobian(model.home), axis=0)
        return float(action_scale) * np.maximum(arms, MIN_MOMENT_ARM)
    scale = np.asarray(action_scale, dtype=float)
    if scale.shape != (n,) or not np.all(np.isfinite(scale)) or np.any(scale < 0):
        raise ValueError(
            f"action_scale must be a tip force ≥ 0 (N) or {n} torques ≥ 0 (N·m), "
            f"got {action_scale!r}"
        )
    return scale


def _torque_limits(
    value: float | Sequence[float] | None, scenario: Scenario, model: RobotModel
) -> tuple[float, ...] | None:
    """Per-joint torque limits (N·m): the explicit ``value``, else the scenario's, else none."""
    n = model.n
    if value is None:
        if scenario.torque_limit_fraction is None:
            return None
        value = scenario.torque_limit_fraction * np.asarray(model.effort_limit, dtype=float)
    try:
        limits = np.broadcast_to(np.asarray(value, dtype=float), (n,))
    except ValueError:
        raise ValueError(f"torque_limit must be one value or {n}, got {value!r}") from None
    if not np.all(np.isfinite(limits)) or np.any(limits <= 0):
        raise ValueError(f"torque_limit must be > 0 (one value or {n}), got {value!r}")
    return tuple(float(v) for v in limits)
