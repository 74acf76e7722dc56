"""The env's arguments resolved into one frozen :class:`EnvSetup`, validated, before any world.

:func:`resolve_setup` takes exactly the keyword arguments of
:class:`~ortho_gym.envs.contact_env.ContactEnv` (so of ``gymnasium.make``), applies the
scenario (explicit perturbation arguments override its values), checks every value (a bad
one raises ``ValueError`` naming it, the value and what is allowed) and builds the task, the
nominal model and the task's reference. The env then only composes the parts.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ortho_gym.baselines.registry import controller_entry
from ortho_gym.reference.task import Reference, TaskSpec, build_reference
from ortho_gym.robot.model import RobotModel
from ortho_gym.sim.config import Perturbations, WorldConfig
from ortho_gym.sim.display import ALL_RENDER_MODES, require_display
from ortho_gym.sim.stability import check_plant_stability
from ortho_gym.surfaces.base import Pose

from .arguments import (
    check_actuation_delay,
    check_arguments,
    check_policy_rate,
    check_sensor_timing,
)
from .plants import FAMILIES, family_ranges
from .reward import RewardConfig
from .scenarios import Scenario, get_scenario
from .tasks import Placement, TaskChoice, resolve_task
from .termination import TerminationLimits
from .variation import peak_force_factor

#: Render modes an env may be made with (``"human"`` only where a display is available).
RENDER_MODES: tuple[str, ...] = ALL_RENDER_MODES
#: Shortest moment arm (m) used for the residual-torque scale of a joint.
MIN_MOMENT_ARM = 0.05


@dataclass(frozen=True)
class EnvSetup:
    """Everything an env is made of, resolved from its arguments.

    task, model, reference: the task, the nominal robot model (what the controllers know)
    and the reference of the task itself (variant 0). controller, controller_params, learns:
    the base controller, its config overrides, whether it learns across episodes.
    time_step (s), ticks_per_step (physics ticks per policy step), settle_ticks (ticks left
    out of the metrics at the start). randomize, initial_joint_noise (rad), task_variants:
    the per-episode start. action_scale: τ_scale (N·m per unit action, per joint). reward,
    limits: the cost and the failure limits. world, perturbations: the simulated plant.
    tip_friction: the viscous ξ (N·s/m) the controllers are told. scenario: the named one.
    use_cache: whether references are read from and written to the caches. plant_ranges: the
    quantities a randomized family draws at every reset, and their ranges.
    """

    task: TaskSpec
    model: RobotModel
    reference: Reference
    controller: str
    controller_params: Mapping[str, Any] | None
    learns: bool
    time_step: float
    ticks_per_step: int
    settle_ticks: int
    randomize: bool
    initial_joint_noise: float
    task_variants: int
    action_scale: np.ndarray
    reward: RewardConfig
    limits: TerminationLimits
    world: WorldConfig
    perturbations: Perturbations
    tip_friction: float
    scenario: Scenario
    render_mode: str | None
    use_cache: bool = True
    observe_wrench: bool = False
    plant_ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    def episode_plant(self, sample: Mapping[str, float]) -> tuple[Perturbations, float]:
        """(perturbations, Coulomb μ) of an episode whose randomized quantities are ``sample``."""
        return plant_of(self.perturbations, self.world.lateral_friction, sample, self.model)


def _check(name: str, value: object, ok: bool, expected: str) -> None:
    if not ok:
        raise ValueError(f"{name} must be {expected}, got {value!r}")


def _finite(value: float) -> bool:
    return bool(np.isfinite(value))


def reward_config(reward_weights: tuple[float, float, float], cost_cap: float) -> RewardConfig:
    """The :class:`~ortho_gym.envs.reward.RewardConfig` of the ``reward_weights``, ``cost_cap``."""
    _check("cost_cap", cost_cap, _finite(cost_cap) and cost_cap > 0, "> 0")
    weights = tuple(float(w) for w in reward_weights)
    _check(
        "reward_weights",
        reward_weights,
        len(weights) == 3 and all(math.isfinite(w) and w >= 0 for w in weights),
        "three finite weights ≥ 0 (tangential, force, action)",
    )
    return RewardConfig(weights[0], weights[1], weights[2], float(cost_cap))


def action_scale_of(
    model: RobotModel, action_scale: float | Sequence[float], raw_torque: bool
) -> np.ndarray:
    """Per-joint residual-torque scale τ_scale (N·m); see the env manual."""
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


def torque_limits_of(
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


def resolve_setup(
    *,
    robot: TaskChoice,
    surface: TaskChoice,
    path: TaskChoice | None,
    force: TaskChoice,
    controller: str,
    controller_params: Mapping[str, Any] | None,
    duration: float | None,
    surface_pose: Pose | None,
    placement: Placement | None,
    time_step: float,
    policy_rate: float,
    settle_time: float,
    randomize: bool | None,
    initial_joint_noise: float,
    task_variants: int,
    action_scale: float | Sequence[float],
    reward_weights: tuple[float, float, float],
    cost_cap: float,
    max_force: float | None,
    contact_loss_time: float,
    max_tracking_error: float,
    contact_stiffness: float,
    contact_damping: float | None,
    tip_friction: float,
    scenario: str,
    lateral_friction: float | None,
    payload_mass: float | None,
    inertia_scale: float | None,
    surface_offset: float | None,
    surface_tilt: tuple[float, float] | None,
    force_noise_std: float | None,
    force_bias: float | None,
    torque_limit: float | Sequence[float] | None,
    actuation_delay: int | None,
    plant_ranges: Mapping[str, tuple[float, float]] | None,
    sensor_cutoff: float | None,
    sensor_delay: int,
    sensor_rate: float | None,
    observe_wrench: bool,
    render_mode: str | None,
    use_cache: bool,
) -> EnvSetup:
    """The :class:`EnvSetup` of the env arguments (see the env manual for each)."""
    check_arguments(locals())  # kinds and ranges of every argument, before any work
    check_render_mode(render_mode)
    entry = controller_entry(controller)  # fail fast on an unknown name, before heavy work
    chosen = get_scenario(scenario)

    def pick(name: str, given: Any, nominal: Any) -> Any:
        if given is not None:
            return given
        value = chosen.value(name)
        return nominal if value is None else value

    plant = {
        "lateral_friction": float(pick("lateral_friction", lateral_friction, 0.0)),
        "payload_mass": float(pick("payload_mass", payload_mass, 0.0)),
        "inertia_scale": float(pick("inertia_scale", inertia_scale, 1.0)),
        "surface_offset": float(pick("surface_offset", surface_offset, 0.0)),
        "surface_tilt": tuple(pick("surface_tilt", surface_tilt, (0.0, 0.0))),
        "force_noise_std": float(pick("force_noise_std", force_noise_std, 0.0)),
        "force_bias": float(pick("force_bias", force_bias, 0.0)),
        "actuation_delay": int(pick("actuation_delay", actuation_delay, 0)),
    }
    _check("policy_rate", policy_rate, _finite(policy_rate) and policy_rate > 0, "> 0")
    _check("settle_time", settle_time, _finite(settle_time) and settle_time >= 0, "≥ 0")
    _check(
        "initial_joint_noise",
        initial_joint_noise,
        _finite(initial_joint_noise) and initial_joint_noise >= 0,
        "≥ 0",
    )
    reward = reward_config(reward_weights, cost_cap)
    task = resolve_task(robot, surface, path, force, duration, surface_pose, time_step, placement)
    episode_ticks = task.n_ticks - 1  # the ticks an episode steps (before any is allocated)
    check_actuation_delay("actuation_delay", plant["actuation_delay"], episode_ticks, time_step)
    check_sensor_timing(int(sensor_delay), sensor_rate, episode_ticks, time_step)
    model = RobotModel(task.robot)
    if isinstance(task_variants, bool) or not (
        isinstance(task_variants, int) and task_variants >= 1
    ):
        raise ValueError(f"task_variants must be an integer ≥ 1, got {task_variants!r}")
    reference = build_reference(task, model, use_cache=use_cache)
    dt = task.time_step
    learns = entry.learns_across_episodes
    if randomize is None:
        randomize = not learns
    elif randomize and learns:
        warnings.warn(
            f"controller {controller!r} learns from trial to trial and assumes identical "
            "resets (same initial state, same task); randomize=True breaks that assumption",
            stacklevel=3,
        )
    peak = float(np.max(reference.force)) * peak_force_factor(task_variants)
    limits = TerminationLimits.resolve(
        max_force, contact_loss_time, max_tracking_error, peak, dt, model.lower, model.upper
    )
    world = WorldConfig(
        time_step=dt,
        contact_stiffness=contact_stiffness,
        **({} if contact_damping is None else {"contact_damping": contact_damping}),
        lateral_friction=plant["lateral_friction"],
    )
    perturbations = Perturbations(
        payload_mass=plant["payload_mass"],
        inertia_scale=plant["inertia_scale"],
        surface_offset=plant["surface_offset"],
        surface_tilt=plant["surface_tilt"],
        viscous_tip_friction=tip_friction,
        force_noise_std=plant["force_noise_std"],
        force_bias=plant["force_bias"],
        torque_limit=torque_limits_of(torque_limit, chosen, model),
        actuation_delay=plant["actuation_delay"],
        sensor_cutoff=None if sensor_cutoff is None else float(sensor_cutoff),
        sensor_delay=int(sensor_delay),
        sensor_rate=None if sensor_rate is None else float(sensor_rate),
    ).anchored(task.surface, contact_point(reference, model))
    ranges: dict[str, tuple[float, float]] = {}
    family = FAMILIES.get(scenario)
    if family is not None:
        given = {
            "payload_mass": payload_mass,
            "inertia_scale": inertia_scale,
            "lateral_friction": lateral_friction,
            "surface_offset": surface_offset,
            "surface_tilt": surface_tilt,
            "force_noise_std": force_noise_std,
            "force_bias": force_bias,
            "actuation_delay": actuation_delay,
            "torque_limit_fraction": torque_limit,
        }
        fixed = {name for name, value in given.items() if value is not None}
        ranges = family_ranges(family, plant_ranges, fixed)
        if "actuation_delay" in ranges:  # its top end, the longest delay drawn
            top = int(ranges["actuation_delay"][1])
            check_actuation_delay("plant_ranges['actuation_delay']", top, episode_ticks, dt)
        for end in (0, 1):  # both ends valid (and stable): every draw between them is too
            ends = {name: bounds[end] for name, bounds in ranges.items()}
            drawn, _ = plant_of(perturbations, world.lateral_friction, ends, model)
            check_plant_stability(plant_model(model, drawn), reference, dt)
    elif plant_ranges:
        raise ValueError(
            f"plant_ranges needs a randomized scenario family ({', '.join(FAMILIES)}), "
            f"got scenario {scenario!r}"
        )
    action = action_scale_of(model, action_scale, controller == "none")
    check_plant_stability(plant_model(model, perturbations), reference, dt)
    return EnvSetup(
        task=task,
        model=model,
        reference=reference,
        controller=controller,
        controller_params=controller_params,
        learns=learns,
        time_step=dt,
        ticks_per_step=check_policy_rate(policy_rate, dt),
        settle_ticks=round(settle_time / dt),
        randomize=bool(randomize),
        initial_joint_noise=float(initial_joint_noise),
        task_variants=task_variants,
        action_scale=action,
        reward=reward,
        limits=limits,
        world=world,
        perturbations=perturbations,
        tip_friction=float(tip_friction),
        scenario=chosen,
        render_mode=render_mode,
        use_cache=bool(use_cache),
        observe_wrench=bool(observe_wrench),
        plant_ranges=ranges,
    )


def contact_point(reference: Reference, model: RobotModel) -> np.ndarray:
    """The task's contact point p₀ (m, world): where the reference starts, on the surface,
    x_d(0) − r n_d(0) with r the tool-tip radius (the surface pose error's anchor)."""
    return reference.position[0] - model.tool_radius * reference.normal[0]


def check_render_mode(render_mode: object) -> None:
    """``ValueError`` for an unknown mode, or ``"human"`` without a display (make time)."""
    if render_mode is not None and render_mode not in ALL_RENDER_MODES:
        raise ValueError(
            f"render_mode {render_mode!r} is not supported; valid: None, "
            + ", ".join(repr(m) for m in ALL_RENDER_MODES)
        )
    require_display(render_mode)  # PyBullet's GUI would end the process without a display


def plant_of(
    base: Perturbations, lateral_friction: float, sample: Mapping[str, float], model: RobotModel
) -> tuple[Perturbations, float]:
    """``base`` with the drawn quantities of ``sample`` (:mod:`ortho_gym.envs.plants`), and μ.

    ``ValueError`` (naming the quantity) for a value the plant cannot take.
    """
    changes: dict[str, Any] = {}
    for name in (
        "payload_mass",
        "inertia_scale",
        "surface_offset",
        "force_noise_std",
        "force_bias",
    ):
        if name in sample:
            changes[name] = float(sample[name])
    if "surface_tilt_x" in sample or "surface_tilt_y" in sample:
        tilt = base.surface_tilt
        changes["surface_tilt"] = (
            float(sample.get("surface_tilt_x", tilt[0])),
            float(sample.get("surface_tilt_y", tilt[1])),
        )
    if "actuation_delay" in sample:
        changes["actuation_delay"] = int(sample["actuation_delay"])
    if "torque_limit_fraction" in sample:
        fraction = float(sample["torque_limit_fraction"])
        if not fraction > 0:
            raise ValueError(f"torque_limit_fraction must be > 0, got {fraction!r}")
        effort = np.asarray(model.effort_limit, dtype=float)
        changes["torque_limit"] = tuple(float(v) for v in fraction * effort)
    friction = float(sample.get("lateral_friction", lateral_friction))
    if not (math.isfinite(friction) and friction >= 0):
        raise ValueError(f"lateral_friction must be ≥ 0, got {friction!r}")
    try:
        return replace(base, **changes), friction
    except ValueError as exc:
        raise ValueError(f"plant {dict(sample)!r}: {exc}") from exc


def plant_model(model: RobotModel, perturbations: Perturbations) -> RobotModel:
    """The rigid-body model of the plant PyBullet integrates (payload and inertia scaling)."""
    if perturbations.payload_mass == 0.0 and perturbations.inertia_scale == 1.0:
        return model
    return model.perturbed(
        payload_mass=perturbations.payload_mass, inertia_scale=perturbations.inertia_scale
    )


def plant_description(perturbations: Perturbations, lateral_friction: float) -> dict[str, Any]:
    """The perturbations of an episode that differ from the nominal plant (``info["plant"]``)."""
    p = perturbations
    out: dict[str, Any] = {}
    if p.payload_mass:
        out["payload_mass"] = p.payload_mass
    if p.inertia_scale != 1.0:
        out["inertia_scale"] = p.inertia_scale
    if lateral_friction:
        out["lateral_friction"] = lateral_friction
    if p.surface_offset:
        out["surface_offset"] = p.surface_offset
    if p.surface_tilt[0]:
        out["surface_tilt_x"] = p.surface_tilt[0]
    if p.surface_tilt[1]:
        out["surface_tilt_y"] = p.surface_tilt[1]
    if p.force_noise_std:
        out["force_noise_std"] = p.force_noise_std
    if p.force_bias:
        out["force_bias"] = p.force_bias
    if p.actuation_delay:
        out["actuation_delay"] = p.actuation_delay
    if p.torque_limit is not None:
        out["torque_limit"] = list(p.torque_limit)
    return out
