"""The compiled tick loop of a zero base torque (envs/tick_loop.py): the same episodes, bit
for bit, as the env's Python tick loop, whatever ends them; and the Python loop wherever
the kernel cannot follow."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the ids)
from ortho_gym.kernels import HYBRID_MIN_NORM
from ortho_gym.sim import bullet_capi


@functools.cache
def _hybrid_torques(env_id: str, kwargs: tuple, steps: int) -> np.ndarray:
    """The torques of every tick of a zero-action ``hybrid`` episode (the arm presses and
    follows the path): a replay keeps a ``none`` episode of the same task in contact."""
    env = gym.make(env_id, controller="hybrid", **dict(kwargs))
    inner = env.unwrapped
    inner.record_ticks(True)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(steps):
        *_, terminated, truncated, _ = env.step(zero)
        if terminated or truncated:
            break
    torques = inner.take_tick_log()["torque"]
    env.close()
    return torques


def _episodes(
    env_id: str, kwargs: dict, compiled: bool, steps: int, scale: float, replay: bool,
    shrink_contact_rows: bool = False, controller: str = "none",
) -> tuple[list[tuple], bool]:  # fmt: skip
    """Every step's (observation bytes, reward, terminated, truncated, info) and whether the
    compiled loop ran. Replayed torques (``replay``) are added to the residual per tick."""
    env = gym.make(env_id, controller=controller, **kwargs)
    inner = env.unwrapped
    if replay:
        rows = _hybrid_torques(env_id, tuple(sorted(kwargs.items())), 400)
        # the Python loop's base torque, and the compiled loop's (the Python loop finishes
        # what the kernel leaves)
        inner.controller.compute = lambda state, reference: rows[state.tick % len(rows)]
        inner._step_torques = lambda residual, count: (
            rows[np.arange(inner._tick, inner._tick + count) % len(rows)] + residual
        )
    rng = np.random.default_rng(7)
    out, used = [], False

    def started() -> None:
        nonlocal used
        if not compiled:
            inner._driven = None
        elif shrink_contact_rows:
            driver, bias, zero = inner._driven
            small = np.zeros((0, bullet_capi.CONTACT_COLUMNS))
            inner._driven = (driver._replace(contact_rows=small), bias, zero)
        used = used or inner._driven is not None

    env.reset(seed=0 if replay else 3)  # the replayed episode's start
    started()
    for _ in range(steps):
        action = rng.uniform(-scale, scale, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        failure = info["metrics"]["failure"] if "metrics" in info else None
        out.append((obs.tobytes(), reward, terminated, truncated, failure,
                    repr(sorted(info.items()))))  # fmt: skip
        if terminated or truncated:
            env.reset()
            started()
    env.close()
    return out, used


def _endings(steps: list[tuple]) -> set[str]:
    """The failures (or "truncated") that ended the episodes of ``steps``."""
    ends = set()
    for _, _, terminated, truncated, failure, _ in steps:
        if truncated:
            ends.add("truncated")
        elif terminated:
            ends.add(failure)
    return ends


# (id, env kwargs, steps, action scale, replay, an ending that must occur)
_CASES = {
    "force_limit": ("OrthoGym/PolishSphere-v2", {}, 60, 1.0, False, "force_limit"),
    "truncated": ("OrthoGym/PolishSphere-v2", {"duration": 1.0}, 60, 0.0, True, "truncated"),
    "tracking_lost": (
        "OrthoGym/PolishPlane-v2",
        {"max_tracking_error": 0.004},
        80,
        0.2,
        True,
        "tracking_lost",
    ),
    "contact_lost": (
        "OrthoGym/WriteBoard-v2",
        {"contact_loss_time": 0.01},
        60,
        0.3,
        True,
        "contact_lost",
    ),
    "bias_payload": (
        "OrthoGym/PolishSphere-v2",
        {"force_bias": 0.1, "payload_mass": 0.3, "torque_limit": 60.0, "duration": 0.6},
        60,
        0.0,
        True,
        "truncated",
    ),
    # the residual alone passes ±20 N·m: the limits clip it
    "torques_clipped": ("OrthoGym/Contact-v2", {"torque_limit": 20.0}, 40, 1.0, False, None),
}


@pytest.mark.parametrize("case", sorted(_CASES))
def test_the_compiled_tick_loop_gives_the_python_loops_episodes(case: str) -> None:
    env_id, kwargs, steps, scale, replay, ending = _CASES[case]
    compiled, used = _episodes(env_id, kwargs, True, steps, scale, replay)
    python, _ = _episodes(env_id, kwargs, False, steps, scale, replay)
    assert used, "the compiled loop did not run"
    assert ending is None or ending in _endings(python), _endings(python)
    for i, (fast, slow) in enumerate(zip(compiled, python, strict=True)):
        assert fast == slow, f"step {i} differs"  # observation, reward, flags, info, metrics


@pytest.mark.parametrize("controller", ["none", "hybrid"])
def test_a_tick_with_more_contact_points_than_rows_is_finished_in_python(controller: str) -> None:
    env_id, kwargs = "OrthoGym/PolishSphere-v2", {"duration": 0.5}
    replay = controller == "none"
    compiled, used = _episodes(
        env_id, kwargs, True, 30, 0.0, replay, shrink_contact_rows=True, controller=controller
    )
    python, _ = _episodes(env_id, kwargs, False, 30, 0.0, replay, controller=controller)
    assert used
    assert compiled == python


_CONTROLLED = {  # controller: (id, env kwargs, steps, action scale)
    "hybrid": ("OrthoGym/PolishSphere-v2", {"duration": 1.0}, 60, 0.05),
    "adaptive": ("OrthoGym/Contact-v2", {"duration": 0.5, "payload_mass": 0.3}, 30, 0.05),
    "ilc": ("OrthoGym/WriteBoard-v2", {"duration": 0.5}, 30, 0.05),
    # the learning law compiled too (a sphere): three trials, the first fills the q_d cache
    "ilc_sphere": ("OrthoGym/PolishSphere-v2", {"duration": 0.3}, 45, 0.05),
    # the compiled laws with a plane's constant ∇φ, ∇²φ (ilc above is on the board)
    "hybrid_plane": ("OrthoGym/PolishPlane-v2", {"duration": 0.5}, 30, 0.05),
    "hybrid_paper": ("OrthoGym/PolishPlane-v2", {"duration": 0.5}, 30, 0.05),
    "adaptive_paper": ("OrthoGym/PolishSphere-v2", {"duration": 0.5}, 30, 0.05),
    "ilc_paper": ("OrthoGym/PolishSphere-v2", {"duration": 0.5}, 30, 0.05),
    "computed_torque": ("OrthoGym/PolishSphere-v2", {"duration": 0.5}, 30, 0.05),
    "raibert_craig": ("OrthoGym/PolishPlane-v2", {"duration": 0.5}, 30, 0.05),
    "impedance": ("OrthoGym/PolishSphere-v2", {"duration": 0.5, "torque_limit": 40.0}, 30, 0.3),
    "feedforward": ("OrthoGym/PolishSphere-v2", {"duration": 0.5}, 30, 0.05),
    # the tangent-plane proxy, placed by the kernels before every tick
    "hybrid_panel": ("OrthoGym/PolishPanel-v2", {"duration": 0.5}, 30, 0.05),
    "ilc_cylinder": ("OrthoGym/GrindCylinder-v2", {"duration": 0.5}, 30, 0.05),
    "adaptive_panel": ("OrthoGym/PolishPanel-v2", {"duration": 0.5}, 30, 0.05),
    # the wrist's limit clips the residual: the composite term is told the clipped torque
    "adaptive_clipped": (
        "OrthoGym/PolishSphere-v2",
        {"duration": 0.5, "policy_rate": 1000.0, "torque_limit": (300.0,) * 6 + (0.3,)},
        300,
        0.3,
    ),
    "none_circle": ("OrthoGym/PlanarCircle-v2", {"duration": 0.5}, 30, 0.3),
}


@pytest.mark.parametrize("controller", sorted(_CONTROLLED))
def test_a_controllers_ticks_through_the_kernel_give_the_python_loops_episodes(
    controller: str,
) -> None:
    env_id, kwargs, steps, scale = _CONTROLLED[controller]
    name = (
        controller.split("_")[0]
        if controller.endswith(("panel", "cylinder", "circle", "sphere", "plane", "clipped"))
        else controller
    )
    compiled, used = _episodes(env_id, kwargs, True, steps, scale, False, controller=name)
    python, _ = _episodes(env_id, kwargs, False, steps, scale, False, controller=name)
    assert used, "the kernel did not run"
    for i, (fast, slow) in enumerate(zip(compiled, python, strict=True)):
        assert fast == slow, f"step {i} differs"


@pytest.mark.parametrize(
    ("env_id", "controller"),
    [("OrthoGym/GrindCylinder-v2", "none"), ("OrthoGym/PolishPanel-v2", "hybrid")],
)
def test_a_proxy_surface_without_a_compiled_placement_is_placed_in_python_between_calls(
    env_id: str, controller: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A surface the placement kernel does not describe: the compiled ticks run one call a
    tick, the proxy placed by the surface's Python methods before each, and the episodes
    are the Python loop's, bit for bit."""
    from ortho_gym.sim import world as world_module

    kernel_placed = []
    original = world_module.place_proxy
    monkeypatch.setattr(world_module, "proxy_description", lambda surface, depth: None)
    monkeypatch.setattr(
        world_module, "place_proxy", lambda *a: kernel_placed.append(1) or original(*a)
    )
    replay = controller == "none"
    kwargs = {"duration": 0.4}
    compiled, used = _episodes(env_id, kwargs, True, 20, 0.05, replay, controller=controller)
    python, _ = _episodes(env_id, kwargs, False, 20, 0.05, replay, controller=controller)
    assert used
    assert not kernel_placed
    assert compiled == python


@pytest.mark.parametrize(
    ("env_id", "controller", "kwargs"),
    [
        ("OrthoGym/PolishSphere-v2", "none", {"force_noise_std": 0.1}),  # draws from the rng
        ("OrthoGym/PolishSphere-v2", "none", {"sensor_cutoff": 50.0}),  # the sensor's filter
        ("OrthoGym/PolishSphere-v2", "none", {"tip_friction": 0.5}),  # applied in Python
        ("OrthoGym/PolishSphere-v2", "none", {"actuation_delay": 2}),
    ],
)
def test_what_the_kernels_cannot_follow_runs_the_python_loop(
    env_id: str, controller: str, kwargs: dict
) -> None:
    env = gym.make(env_id, controller=controller, **kwargs)
    env.reset(seed=0)
    assert env.unwrapped._driven is None
    env.close()


def test_recording_the_ticks_runs_the_python_loop_and_records_every_tick() -> None:
    env = gym.make("OrthoGym/PolishSphere-v2", controller="none", duration=0.3)
    inner = env.unwrapped
    env.reset(seed=0)
    assert inner._driven is not None
    inner.record_ticks(True)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    ticks = 0
    for _ in range(3):
        before = inner._tick
        *_, terminated, truncated, _ = env.step(zero)
        ticks += inner._tick - before
        if terminated or truncated:
            break
    assert len(inner.take_tick_log()["time"]) == ticks > 0
    env.close()


def _law_episodes(
    controller: str, kernel: str, duration: float, steps: int, seed: int,
    parameter: tuple[int, float] | None, python_terms: bool = False,
) -> tuple[list[tuple], list[tuple], list]:  # fmt: skip
    """(compiled, Python) steps of zero-mean random-action ``controller`` episodes on
    PolishSphere (reset on every ending), and what every call of the compiled ``kernel`` of
    :mod:`ortho_gym.envs.contact_env` returned. ``parameter`` (index, value) changes the
    kernel's copy of one of the law's parameters (so that some ticks are left to Python);
    ``python_terms`` drops the law's Pinocchio handles (the model's terms from Python)."""
    from ortho_gym.envs import contact_env

    results: list = []
    original = getattr(contact_env, kernel)

    def recording(*args):
        result = original(*args)
        results.append(result)
        return result

    def run(compiled: bool) -> list[tuple]:
        env = gym.make("OrthoGym/PolishSphere-v2", controller=controller, duration=duration)
        inner = env.unwrapped
        if parameter is not None or python_terms:
            arrays = inner._law_arrays

            def patched():
                law = arrays()
                if python_terms:
                    law = law._replace(pinocchio=None)
                if parameter is not None:
                    parameters = law.parameters.copy()
                    parameters[parameter[0]] = parameter[1]
                    law = law._replace(parameters=parameters)
                return law

            inner._law_arrays = patched
        rng = np.random.default_rng(seed)
        out = []
        env.reset(seed=0)
        for _ in range(steps):
            if not compiled:
                inner._driven = None
            action = rng.uniform(-0.05, 0.05, env.action_space.shape).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            out.append((obs.tobytes(), reward, terminated, truncated, repr(sorted(info.items()))))
            if terminated or truncated:
                env.reset()
        env.close()
        return out

    setattr(contact_env, kernel, recording)
    try:
        compiled = run(True)
    finally:
        setattr(contact_env, kernel, original)
    return compiled, run(False), results


@pytest.mark.parametrize("degenerate_at_path", [False, True])
def test_the_compiled_learning_law_gives_the_python_loops_trials(degenerate_at_path: bool) -> None:
    """Three ILC trials. With ``degenerate_at_path`` the kernel's copy of the sphere's
    degenerate distance is the radius of the path's sphere, so the ticks that sink below it
    are left to Python (status LEFT) and the others run compiled."""
    from ortho_gym.baselines.ilc_kernels import DEGENERATE
    from ortho_gym.envs.tick_loop import LEFT

    parameter = None
    if degenerate_at_path:
        env = gym.make("OrthoGym/PolishSphere-v2", controller="ilc", duration=0.3)
        _, origin = env.unwrapped.controller._sphere
        parameter = (
            DEGENERATE,
            float(np.linalg.norm(env.unwrapped.reference.position[0] - origin)),
        )
        env.close()
    compiled, python, results = _law_episodes("ilc", "learning_ticks", 0.3, 45, 5, parameter)
    calls = [result[:2] for result in results]
    for i, (fast, slow) in enumerate(zip(compiled, python, strict=True)):
        assert fast == slow, f"step {i} differs"
    ran = sum(ticks for ticks, _ in calls)
    left = [ticks for ticks, status in calls if status == LEFT]
    if degenerate_at_path:  # both kinds of tick, and a step left to Python halfway
        assert left and ran > 0 and any(0 < ticks < 20 for ticks in left)
    else:
        assert not left and ran > 600  # every tick of the trials (fewer when one fails)


def _median_normal_norm() -> float:
    """The median ‖J_xᵀ∇φ‖ over the first steps of the hybrid episode (from the law's state)."""
    from ortho_gym.kernels import LAW_NORM

    env = gym.make("OrthoGym/PolishSphere-v2", controller="hybrid", duration=0.4)
    inner = env.unwrapped
    env.reset(seed=0)
    norms = []
    arrays = inner._law_arrays

    def keeping():
        law = arrays()
        norms.append(law.state)
        return law

    inner._law_arrays = keeping
    for _ in range(20):
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    env.close()
    return float(np.median([state[LAW_NORM] for state in norms]))


@pytest.mark.parametrize("left", [False, True])
@pytest.mark.parametrize("kernel", ["hybrid_ticks", "law_driven_tick"])
def test_the_compiled_hybrid_law_gives_the_python_loops_episodes(left: bool, kernel: str) -> None:
    """Hybrid episodes, each step in one call with Pinocchio's C++ called from the kernel
    (``hybrid_ticks``), or one call a tick after the model's terms from the bindings
    (``law_driven_tick``: the path when the C++ objects cannot be reached); with ``left``
    the kernel's copy of the minimum ‖J_xᵀ∇φ‖ is the path's median, so that the ticks at or
    below it are left to Python (status LEFT) and the Python loop goes on from them."""
    from ortho_gym.envs.tick_loop import LEFT

    parameter = (HYBRID_MIN_NORM, _median_normal_norm()) if left else None
    per_tick = kernel == "law_driven_tick"
    compiled, python, results = _law_episodes(
        "hybrid", kernel, 0.4, 40, 9, parameter, python_terms=per_tick
    )
    for i, (fast, slow) in enumerate(zip(compiled, python, strict=True)):
        assert fast == slow, f"step {i} differs"
    if per_tick:  # (status, code) a tick: a tick ran or was left
        results = [(1 if status != LEFT else 0, status, code) for status, code in results]
    ran = sum(ticks for ticks, _, _ in results)
    left_calls = [ticks for ticks, status, _ in results if status == LEFT]
    if left:  # both kinds of tick (in one call a step: one left halfway through it)
        assert ran > 50 and len(left_calls) > 5, (ran, left_calls)
        assert per_tick or any(0 < ticks < 20 for ticks in left_calls), left_calls
    else:
        assert not left_calls and ran > 700


@pytest.mark.parametrize("left", [False, True])
def test_the_compiled_adaptive_law_gives_the_python_loops_episodes(left: bool) -> None:
    """Adaptive episodes (the composite torque term on, Θ̂ updated every tick, the warm-up
    crossed), each step in one call with Pinocchio's C++ called from the kernel; with
    ``left`` the kernel's copy of the minimum ‖J_xᵀ∇φ‖ is the hybrid path's median, so that
    some ticks are left to Python (status LEFT) and the Python law goes on from them."""
    from ortho_gym.baselines.adaptive_kernels import LAW_MIN_NORM
    from ortho_gym.envs.tick_loop import LEFT

    parameter = (LAW_MIN_NORM, _median_normal_norm()) if left else None
    compiled, python, results = _law_episodes("adaptive", "adaptive_ticks", 1.2, 70, 4, parameter)
    for i, (fast, slow) in enumerate(zip(compiled, python, strict=True)):
        assert fast == slow, f"step {i} differs"
    ran = sum(ticks for ticks, _, _ in results)
    left_steps = [ticks for ticks, status, _ in results if status == LEFT]
    if left:  # both kinds of tick, and a step left to Python halfway
        assert ran > 50 and any(0 < ticks < 20 for ticks in left_steps), (ran, left_steps)
    else:
        assert not left_steps and ran > 1300


@pytest.mark.parametrize("controller", ["hybrid", "adaptive"])
def test_without_pinocchios_compiled_calls_the_episodes_are_the_same(
    controller: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """ORTHO_GYM_PINOCCHIO_CAPI=0 (or a Pinocchio whose C++ objects cannot be reached): the
    hybrid law one kernel call a tick, the adaptive compute in Python; the same steps."""

    def run() -> list[tuple]:
        env = gym.make("OrthoGym/PolishSphere-v2", controller=controller, duration=0.3)
        rng = np.random.default_rng(2)
        env.reset(seed=1)
        out = []
        for _ in range(15):
            action = rng.uniform(-0.05, 0.05, env.action_space.shape).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            out.append((obs.tobytes(), reward, terminated, truncated, repr(sorted(info.items()))))
            if terminated or truncated:
                break
        law = env.unwrapped._law_arrays()
        env.close()
        return out, law

    compiled, law = run()
    assert law is not None and getattr(law, "pinocchio", 1) is not None
    monkeypatch.setenv("ORTHO_GYM_PINOCCHIO_CAPI", "0")
    python, law = run()
    assert law is None or law.pinocchio is None  # adaptive: no compiled law; hybrid: per tick
    assert compiled == python


@pytest.mark.parametrize(
    "env_id", ["OrthoGym/GrindCylinder-v2", "OrthoGym/PolishPanel-v2", "OrthoGym/PlanarCircle-v2"]
)
@pytest.mark.parametrize(
    ("controller", "kernel"),
    [("hybrid", "hybrid_ticks"), ("adaptive", "adaptive_ticks"), ("ilc", "learning_ticks")],
)
def test_the_laws_run_compiled_on_the_cylinder_and_the_panel(
    env_id: str, controller: str, kernel: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The proxy ids (a cylinder, a panel, the planar arm's cylinder): each step of the three
    controllers is one call of their compiled law, ∇φ, ∇²φ from the surface kernels."""
    from ortho_gym.envs import contact_env

    calls = []
    original = getattr(contact_env, kernel)
    monkeypatch.setattr(contact_env, kernel, lambda *a: calls.append(1) or original(*a))
    env = gym.make(env_id, controller=controller, duration=0.2)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(3):
        env.step(zero)
    env.close()
    assert len(calls) == 3, calls
