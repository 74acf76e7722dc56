"""An env or world used after ``close()`` or after a foreign ``pybullet.disconnect()`` raises a
clear error and never reaches PyBullet's C API with a freed client (which ended the process
with SIGSEGV), with the C API kernels on and off; a ``close()`` from another thread waits for
the step under way.

The probes run in a subprocess (a segfault would end the test run): this file is also the
probe's script, ``python test_closed_env.py ENV_ID PROBE...`` (``env``, ``vec``, ``threads``),
which prints one JSON line per scenario, the outcome of every call (``"ok"`` or
``"ErrorType: message"``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import pybullet
import pytest

import ortho_gym  # noqa: F401  (registers the ids)

SHORT = {"duration": 0.3, "settle_time": 0.1}
#: Episodes of more than LONG_STEPS steps (50 a second), for the closes from another thread.
LONG, LONG_STEPS = {"duration": 3.0, "settle_time": 0.1}, 120
#: The scenarios a probe runs, in this order (the last leaves a foreign client at id 0).
SCENARIOS = ("close", "disconnect", "reconnect")
#: Calls that send a command to the client: they must raise, naming what happened.
COMMANDS = ("step", "render", "world.step", "world.reset", "world.contact_wrench",
            "world.render", "world.tick_driver", "vec.step")  # fmt: skip
#: Calls that read what the env or world already holds: they may answer (no command is sent).
READINGS = ("trial", "true_parameters", "plant", "tip_positions", "last_torque",
            "last_residual_torque", "joint_state", "reference_point", "variant",
            "record_ticks", "take_tick_log", "world.joint_state", "world.contact",
            "world.contact_force", "world.tip_position", "world.is_connected")  # fmt: skip
#: Calls that must work whatever happened: a reset starts over in a new world.
WORKING = ("reset", "step after reset", "render after reset", "close", "close again",
           "vec.reset", "vec.step after reset", "vec.close")  # fmt: skip
ERRORS = {
    "close": "WorldClosedError: the World is closed",
    "disconnect": "WorldClosedError: the World's PyBullet client (id 0) was disconnected "
    "outside the World",
    "reconnect": "WorldClosedError: the World's PyBullet client (id 0) was disconnected "
    "outside the World",
}
NO_CAPI = {"ORTHO_GYM_BULLET_CAPI": "0", "ORTHO_GYM_PINOCCHIO_CAPI": "0"}
#: Rounds of a close() from another thread during an env's steps (half as many of a vec env's).
ROUNDS = 8


def _outcome(call: Callable[[], Any]) -> str:
    try:
        call()
    except Exception as err:  # every error is reported, none ends the probe
        return f"{type(err).__name__}: {err}"
    return "ok"


def _break(env: gym.Env, how: str) -> None:
    """End the env's client as ``how`` says: its own close(), or a foreign disconnect (and a
    new client connected at the freed id)."""
    if how == "close":
        env.close()
        return
    assert env.unwrapped.world.client_id == 0  # the default client of pybullet's functions
    pybullet.disconnect()  # no physicsClientId: client 0, the env's
    if how == "reconnect":
        assert pybullet.connect(pybullet.DIRECT) == 0


def probe_env(env_id: str, how: str) -> dict[str, str]:
    """Every public call of an env (and of its world) after ``_break(env, how)``."""
    env = gym.make(env_id, render_mode="rgb_array", **SHORT)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape)
    env.step(action)
    u = env.unwrapped
    world = u.world
    zeros = np.zeros(world.n_joints)
    home = np.array(world.robot.home_vector(), dtype=float)
    _break(env, how)
    calls: dict[str, Callable[[], Any]] = {
        "step": lambda: env.step(action),
        "render": env.render,
        "world.step": lambda: world.step(zeros),
        "world.reset": lambda: world.reset(home),
        "world.contact_wrench": world.contact_wrench,
        "world.render": world.render,
        "world.tick_driver": world.tick_driver,
        **{
            name: (lambda name=name: getattr(u, name))
            for name in (
                "trial",
                "true_parameters",
                "plant",
                "last_torque",
                "last_residual_torque",
                "variant",
            )
        },
        **{
            name: getattr(u, name)
            for name in ("tip_positions", "joint_state", "reference_point", "take_tick_log")
        },
        "record_ticks": lambda: u.record_ticks(False),
        "world.joint_state": world.joint_state,
        "world.contact": world.contact,
        "world.contact_force": world.contact_force,
        "world.tip_position": world.tip_position,
        "world.is_connected": lambda: world.is_connected and 1 / 0,  # False, or raise
        "reset": lambda: env.reset(seed=0),
        "step after reset": lambda: env.step(action),
        "render after reset": lambda: env.render().shape == (480, 640, 3) or 1 / 0,
        "close": env.close,
        "close again": env.close,
    }
    out = {name: _outcome(call) for name, call in calls.items()}
    if how == "reconnect":  # the env's close() left the foreign client alone
        out["foreign client"] = "ok" if pybullet.isConnected(0) else "disconnected"
    return out


def probe_vec(env_id: str, how: str) -> dict[str, str]:
    """A ``ThreadedVecEnv`` of two envs after ``_break`` of its env 0 (client 0)."""
    from ortho_gym.rl.envs import EnvFactory
    from ortho_gym.rl.vec_env import ThreadedVecEnv

    factories = [EnvFactory(env_id, "hybrid", SHORT, seeds=("train", 3, r)) for r in range(2)]
    vec = ThreadedVecEnv(factories)
    vec.reset()
    actions = np.zeros((2, *vec.action_space.shape), dtype=np.float32)
    vec.step(actions)
    env0 = vec.envs[0]
    _break(env0, how)
    out = {"vec.step": _outcome(lambda: vec.step(actions))}
    out["vec.reset"] = _outcome(vec.reset)  # env 0 starts over in a new world
    out["vec.step after reset"] = _outcome(lambda: vec.step(actions))
    out["vec.close"] = _outcome(vec.close)
    return out


def _run_probe(env_id: str, environ: dict[str, str], probes: tuple[str, ...]) -> dict[str, Any]:
    """The ``probes`` (``"env"``, ``"vec"``: every scenario; ``"threads"``: closes from
    another thread) in one subprocess; fails with its output unless it exited 0."""
    env = {**os.environ, **environ}
    argv = [sys.executable, __file__, env_id, *probes]
    done = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, (
        f"the probe ended with {done.returncode} (-11: SIGSEGV):\n{done.stdout}\n{done.stderr}"
    )
    results: dict[str, Any] = {}
    for line in done.stdout.splitlines():
        if line.startswith("{"):
            result = json.loads(line)
            results.setdefault(result.pop("probe"), []).append(result)
    return results


def _check(outcomes: dict[str, str], how: str) -> None:
    for name, outcome in outcomes.items():
        if name in COMMANDS:
            assert outcome.startswith(ERRORS[how]), (how, name, outcome)
        elif name in READINGS:
            assert outcome == "ok" or outcome.startswith(ERRORS[how]), (how, name, outcome)
        else:
            assert outcome == "ok", (how, name, outcome)


@pytest.mark.parametrize("environ", [{}, NO_CAPI], ids=["capi", "no-capi"])
def test_every_env_call_after_close_or_a_foreign_disconnect_raises_clearly(
    environ: dict[str, str],
) -> None:
    """On an env, a ThreadedVecEnv whose env 0 is ended so, and a close() from another
    thread during steps (one subprocess: the imports dominate its time)."""
    # (without the C API every command holds the GIL: no close() can come during one)
    threads = ("threads",) if not environ else ()
    results = _run_probe("OrthoGym/PolishSphere-v2", environ, ("env", "vec", *threads))
    for kind in ("env", "vec"):
        assert [r.pop("scenario") for r in results[kind]] == list(SCENARIOS)
        for how, result in zip(SCENARIOS, results[kind], strict=True):
            _check(result, how)
    assert set(results["env"][0]) >= set(COMMANDS[:-1]) | set(READINGS) | set(WORKING[:5])
    if threads:
        assert results["threads"] == [{"env": ROUNDS, "vec": ROUNDS // 2}]  # all clean


@pytest.mark.slow
@pytest.mark.parametrize("environ", [{}, NO_CAPI], ids=["capi", "no-capi"])
def test_a_proxy_env_after_close_or_a_foreign_disconnect_raises_clearly(
    environ: dict[str, str],
) -> None:
    """The same on a tangent-plane proxy world (GrindCylinder: the proxy placed per tick)."""
    results = _run_probe("OrthoGym/GrindCylinder-v2", environ, ("env", "threads"))
    assert [r.pop("scenario") for r in results["env"]] == list(SCENARIOS)
    for how, result in zip(SCENARIOS, results["env"], strict=True):
        _check(result, how)
    assert results["threads"] == [{"env": ROUNDS, "vec": ROUNDS // 2}]


def _stepping_until_closed(
    step: Callable[[], Any], close: Callable[[], Any], delay_s: float
) -> str:
    """Step on this thread while another thread calls ``close`` after ``delay_s``: the
    outcome of the last step (``"ok"``, or the error that ended the steps). The episodes
    are longer than the steps, so that none ends (a reset would start over in a new world)."""
    closer = threading.Timer(delay_s, close)
    closer.start()
    outcome = "ok"
    for _ in range(LONG_STEPS):
        outcome = _outcome(step)
        if outcome != "ok":
            break
    closer.join(timeout=60)
    assert not closer.is_alive(), "close() from another thread hung"
    return outcome


def close_during_steps(env_id: str, rounds: int) -> dict[str, int]:
    """``rounds`` times an env, and ``rounds // 2`` times a ThreadedVecEnv of two, stepped on
    this thread while another thread closes it after a random delay: the rounds whose steps
    ended with the closed error (with the locks taken out, the process ended with SIGSEGV
    within the first rounds, 3 runs in 3)."""
    from ortho_gym.rl.envs import EnvFactory
    from ortho_gym.rl.vec_env import ThreadedVecEnv

    rng = np.random.default_rng(0)
    env = gym.make(env_id, **LONG)
    action = np.zeros(env.action_space.shape)
    clean = {"env": 0, "vec": 0}
    for _ in range(rounds):
        env.reset(seed=0)
        delay = float(rng.uniform(0.0, 0.01))
        outcome = _stepping_until_closed(lambda: env.step(action), env.close, delay)
        clean["env"] += outcome.startswith(ERRORS["close"])
    env.close()
    factories = [EnvFactory(env_id, "hybrid", LONG, seeds=("train", 3, r)) for r in range(2)]
    actions = np.zeros((2, *env.action_space.shape), dtype=np.float32)
    for _ in range(rounds // 2):
        vec = ThreadedVecEnv(factories)
        vec.reset()
        delay = float(rng.uniform(0.0, 0.01))
        outcome = _stepping_until_closed(lambda vec=vec: vec.step(actions), vec.close, delay)
        clean["vec"] += outcome.startswith(ERRORS["close"])
    return clean


def _main(env_id: str, probes: list[str]) -> None:
    for kind in probes:
        if kind == "threads":
            print(json.dumps({"probe": kind, **close_during_steps(env_id, ROUNDS)}), flush=True)
            continue
        probe = probe_vec if kind == "vec" else probe_env
        for how in SCENARIOS:
            print(json.dumps({"probe": kind, "scenario": how, **probe(env_id, how)}), flush=True)
            if how == "reconnect":
                pybullet.disconnect(0)  # the foreign client


if __name__ == "__main__":
    _main(sys.argv[1], sys.argv[2:])
