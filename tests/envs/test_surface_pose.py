"""The surface pose error acts on every registered id as the env manual defines it.

``surface_offset`` d moves the true surface along u: the nominal frame's local z where that is
within 45° of the outward normal n₀ at the task's contact point p₀ (where the reference
starts), else n₀ itself (the cylinders: their frame z is their axis, a symmetry, so a shift
along it changed nothing, issue 29 item 4). ``surface_tilt`` turns the true surface about the
nominal frame's local x, then local y axis, through the frame origin, or through p₀ where a
turn about the origin is a symmetry (the spheres: their origin is their centre).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym
from ortho_gym.envs.registration import env_id as named
from ortho_gym.evaluation import contact_env
from ortho_gym.sim.config import Perturbations
from ortho_gym.surfaces.base import Pose

#: The ids whose offset moves the surface along n₀ (else along the frame's z).
ALONG_THE_NORMAL = {named("PlanarCircle"), named("GrindCylinder")}
#: The ids whose tilt turns about the contact point p₀ (else about the frame origin).
ABOUT_THE_CONTACT = {named("PolishSphere"), named("Contact")}
OFFSET = 0.004  # m
TILT = 0.02  # rad


def _contact(env: gym.Env) -> tuple[np.ndarray, np.ndarray]:
    """(p₀, n₀): the task's contact point on the nominal surface and its outward normal."""
    inner = contact_env(env)
    reference = inner.reference
    normal = np.asarray(reference.normal[0], dtype=float)
    return reference.position[0] - inner.model.tool_radius * normal, normal


def _expected_pose(
    nominal: Pose, point: np.ndarray, normal: np.ndarray, env_id: str, offset: float,
    tilt: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(position, rotation) of the true surface by the definition of the module docstring."""
    rotation = nominal.rotation
    cx, sx, cy, sy = math.cos(tilt[0]), math.sin(tilt[0]), math.cos(tilt[1]), math.sin(tilt[1])
    rot_x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    rot_y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    true_rotation = rotation @ rot_x @ rot_y
    turn = true_rotation @ rotation.T  # the world rotation of the tilt
    pivot = point if env_id in ABOUT_THE_CONTACT else np.asarray(nominal.position)
    direction = normal if env_id in ALONG_THE_NORMAL else rotation[:, 2]
    position = pivot + turn @ (np.asarray(nominal.position) - pivot) + offset * direction
    return position, true_rotation


@pytest.mark.parametrize("env_id", ortho_gym.ENV_IDS)
def test_the_true_pose_is_the_one_info_plant_describes(env_id: str) -> None:
    tilt = (0.03, -0.02)
    env = gym.make(env_id, duration=0.3, surface_offset=OFFSET, surface_tilt=tilt)
    try:
        _, info = env.reset(seed=0)
        assert info["plant"] == {
            "surface_offset": OFFSET,
            "surface_tilt_x": tilt[0],
            "surface_tilt_y": tilt[1],
        }
        inner = contact_env(env)
        point, normal = _contact(env)
        nominal = inner.task.surface.pose
        position, rotation = _expected_pose(nominal, point, normal, env_id, OFFSET, tilt)
        true = inner.world.true_surface.pose
        np.testing.assert_allclose(true.position, position, rtol=0, atol=1e-12)
        np.testing.assert_allclose(true.rotation, rotation, rtol=0, atol=1e-12)
        body = inner.world.client.getBasePositionAndOrientation(inner.world.surface_id)[0]
        np.testing.assert_allclose(body, inner.world.true_surface.collision().pose.position,
                                   atol=1e-9)  # fmt: skip
    finally:
        env.close()


def _run(env_id: str, steps: int, **kwargs: object) -> tuple[gym.Env, list[dict]]:
    env = gym.make(env_id, duration=0.4, randomize=False, **kwargs)
    env.reset(seed=0)
    infos = []
    for _ in range(steps):
        _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
        infos.append(info)
        assert not terminated, info.get("metrics")
    return env, infos


def _direction(env: gym.Env, env_id: str) -> np.ndarray:
    """u: the direction the offset moves the surface (the module docstring)."""
    if env_id in ALONG_THE_NORMAL:
        return _contact(env)[1]
    return contact_env(env).task.surface.pose.rotation[:, 2]


@pytest.mark.parametrize("env_id", ortho_gym.ENV_IDS)
def test_a_positive_offset_moves_the_contact_out_by_the_offset(env_id: str) -> None:
    """At p₀ the true surface stands d·(n₀·u) out along n₀ (n₀·u ≥ 0.99 on every id), PyBullet's
    contact point lies d·(n·u) above the nominal surface, and under force control the measured
    normal offset grows by as much (the force, so the penetration f/k, is the same)."""
    nominal, nominal_infos = _run(env_id, 12)
    moved, moved_infos = _run(env_id, 12, surface_offset=OFFSET)
    try:
        point, normal = _contact(moved)
        inner = contact_env(moved)
        u = _direction(moved, env_id)
        assert float(normal @ u) >= 0.99
        assert -inner.world.true_surface.phi(point) == pytest.approx(
            OFFSET * float(normal @ u), rel=1e-3
        )
        reading = inner.world.contact()
        assert reading.force > 5.0
        # h: how far out the true surface stands along the nominal normal n there (first
        # order: −φ_true(x)/(n_true·n) at the nominal point x; d·n·u to first order in d)
        nominal_surface, true_surface = inner.task.surface, inner.world.true_surface
        x = np.asarray(nominal_surface.project(reading.point), dtype=float)
        n = np.asarray(nominal_surface.grad(x), dtype=float)
        h = -true_surface.phi(x) / float(np.asarray(true_surface.grad(x)) @ n)
        assert h == pytest.approx(OFFSET * float(n @ u), rel=0.05)
        assert nominal_surface.phi(reading.point) == pytest.approx(h, rel=0.01)
        shift = moved_infos[-1]["normal_offset_mm"] - nominal_infos[-1]["normal_offset_mm"]
        assert shift == pytest.approx(1e3 * h, rel=0.03)
        assert moved_infos[-1]["plant"] == {"surface_offset": OFFSET}
    finally:
        nominal.close()
        moved.close()


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("env_id", ortho_gym.ENV_IDS)
def test_a_tilt_turns_the_surface_at_the_contact(env_id: str, axis: int) -> None:
    """The true normal near p₀ turns by at least half the tilt (on the spheres it turned by
    nothing before: a turn about the centre), and PyBullet's contact normal is the true one."""
    tilt = (TILT, 0.0) if axis == 0 else (0.0, TILT)
    env = gym.make(env_id, duration=0.4, randomize=False, surface_tilt=tilt)
    try:
        _, info = env.reset(seed=0)
        key = "surface_tilt_x" if axis == 0 else "surface_tilt_y"
        assert info["plant"] == {key: TILT}
        point, normal = _contact(env)
        world = contact_env(env).world
        true_surface = world.true_surface
        turned = np.asarray(true_surface.grad(true_surface.project(point)), dtype=float)
        angle = math.acos(min(1.0, float(turned @ normal)))
        assert angle >= 0.5 * TILT, angle
        pressed = 0
        for _ in range(12):  # a tilted plane may end the episode early (the contact lost)
            _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
            reading = world.contact()
            if reading.force > 1.0:
                expected = np.asarray(true_surface.grad(reading.point), dtype=float)
                assert math.acos(min(1.0, float(reading.normal @ expected))) < 1e-4
                pressed += 1
            if terminated or truncated:
                break
        assert pressed > 0
    finally:
        env.close()


@pytest.mark.parametrize("env_id", sorted(set(ortho_gym.ENV_IDS) - ALONG_THE_NORMAL))
def test_where_the_frame_z_is_kept_the_true_pose_is_bit_for_bit_the_previous_one(
    env_id: str,
) -> None:
    """The offset along the frame's z and the tilt about its origin: the arithmetic of
    ``Perturbations`` without an anchor, the same bits."""
    env = gym.make(env_id, duration=0.3, surface_offset=-0.003, surface_tilt=(0.05, 0.0))
    try:
        inner = contact_env(env)
        free = Perturbations(surface_offset=-0.003, surface_tilt=(0.05, 0.0))
        nominal = inner.task.surface.pose
        if env_id in ABOUT_THE_CONTACT:  # only the offset: the tilt turns about p₀ there
            free = Perturbations(surface_offset=-0.003)
            anchored = Perturbations(
                surface_offset=-0.003, tilt_pivot=inner.setup.perturbations.tilt_pivot
            )
            assert anchored.true_pose(nominal) == free.true_pose(nominal)
        else:
            assert inner.world.true_surface.pose == free.true_pose(nominal)
    finally:
        env.close()


@pytest.mark.parametrize("env_id", [named("GrindCylinder"), named("PolishSphere")])
def test_a_drawn_surface_pose_is_anchored_like_a_fixed_one(env_id: str) -> None:
    """``surface_pose_random`` draws offset and tilt per reset; the simulation has what
    ``info["plant"]`` reports, by the same definition."""
    env = gym.make(env_id, scenario="surface_pose_random", duration=0.3)
    try:
        for seed in (0, 1):
            _, info = env.reset(seed=seed)
            plant = info["plant"]
            tilt = (plant["surface_tilt_x"], plant["surface_tilt_y"])
            inner = contact_env(env)
            point, normal = _contact(env)
            position, rotation = _expected_pose(
                inner.task.surface.pose, point, normal, env_id, plant["surface_offset"], tilt
            )
            true = inner.world.true_surface.pose
            np.testing.assert_allclose(true.position, position, rtol=0, atol=1e-12)
            np.testing.assert_allclose(true.rotation, rotation, rtol=0, atol=1e-12)
    finally:
        env.close()
