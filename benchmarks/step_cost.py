"""Cost of one control tick, against the simulator's own cost, measured in one run.

Prints, for the env ids asked for (default: ``OrthoGym/PolishSphere-v2``):

* **floor**: the raw PyBullet calls of one tick for the same arm and the same tool contact
  (``getJointStates``, ``getContactPoints``, ``setJointMotorControlArray(TORQUE_CONTROL)``,
  ``stepSimulation``, called on the ``pybullet`` module with ``physicsClientId``, their
  cheapest form; for a tangent-plane contact proxy also the proxy placement the world does
  every tick, compiled since ``ortho_gym.sim.proxy``), applying the torques recorded from
  a ``hybrid`` episode, so that the arm presses and slides along the path as in the env
  rows (a constant torque, as in the first version of this script, lets the arm drift off
  the surface);
* **controller**: the controller's ``compute`` alone, on states recorded from an episode;
* **env tick**: ``env.step`` at the default policy rate divided by the ticks it ran, per
  controller. The ``none`` row is the env's own cost: controller ``none`` with its
  ``compute`` replaced by a lookup of the recorded ``hybrid`` torques (plain ``none`` drops the
  arm onto the surface and every episode ends after 12 ticks by ``force_limit``, so its figure
  would be mostly resets);
* env steps per second at the default policy rate;
* ``reset()``; ``gym.make`` with an empty reference cache and with a cached reference;
* the throughput of 2 workers against one worker (the scaling of the workers) and against
  one env stepped in this process (what a user gains over no vector env at all), for
  gymnasium's ``AsyncVectorEnv`` and SB3's ``SubprocVecEnv`` (worker processes) and for the
  residual training's ``ThreadedVecEnv`` (two envs on two threads of this process; its one
  worker is the one env in this process, ``make_training_vec_env``'s ``DummyVecEnv``, so
  both its ratios are the same).

Timings are medians over ``--repeats`` interleaved repetitions (floor, then each controller,
round after round), so a slow moment of the machine hits every row alike; the last table
gives each env tick as a ratio of the floor measured in the same round. Figures, never
assertions. Run: ``.venv/bin/python benchmarks/step_cost.py [--env ID ...] [--quick]``;
``--compute-only [CONTROLLER ...]`` times only the controllers' ``compute``, ``--cpu-time`` times in
CPU time of the process (steadier when other processes share the machine).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np
import pybullet

import ortho_gym
from ortho_gym.baselines import ControlState
from ortho_gym.baselines.registry import BASELINE_FAMILIES, controller_names
from ortho_gym.evaluation import contact_env

CONTROLLERS: tuple[str, ...] = ("none", "hybrid", "adaptive", "ilc")
#: The controllers of ``--compute-only`` by default: the paper's three and the comparators.
COMPUTE_CONTROLLERS: tuple[str, ...] = controller_names(BASELINE_FAMILIES)


#: The clock of the floor, controller and env-tick figures: wall time, or with ``--cpu-time``
#: this process's CPU time (steadier on a machine that other processes keep busy).
CLOCK: list[Callable[[], float]] = [time.perf_counter]


def timed(function: Callable[[], object], count: int) -> float:
    """Seconds per call of ``function`` over ``count`` calls."""
    start = CLOCK[0]()
    for _ in range(count):
        function()
    return (CLOCK[0]() - start) / count


def hybrid_torques(env_id: str, ticks: int) -> list[np.ndarray]:
    """The applied torques of the first ``ticks`` of a zero-action ``hybrid`` episode: the
    motion the floor and the ``none`` row replay (the arm follows the path, pressing)."""
    env = gym.make(env_id, controller="hybrid")
    try:
        inner = contact_env(env)
        inner.record_ticks(True)
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        while inner._tick < ticks:
            *_, terminated, truncated, _ = env.step(zero)
            if terminated or truncated:
                break
        return list(inner.take_tick_log()["torque"][:ticks])
    finally:
        env.close()


def floor_tick(env_id: str, torques: Sequence[np.ndarray]) -> float:
    """Seconds per tick of the raw PyBullet calls for the env's arm and contact body, applying
    ``torques`` (a recorded ``hybrid`` episode, so the arm presses and slides as in the env)."""
    env = gym.make(env_id, controller="none")
    try:
        env.reset(seed=0)
        inner = contact_env(env)
        world = inner.world
        # The world's PyBullet handles (private: a benchmark may look inside).
        cid, robot, joints = world._cid, world._robot, world._joints
        tool, body = world._tool, world._contact_body
        proxy = world._place_proxy if world._proxy else None
        lists = [t.tolist() for t in torques]
        start = CLOCK[0]()
        for torque in lists:
            pybullet.getJointStates(robot, joints, physicsClientId=cid)
            pybullet.getContactPoints(robot, body, tool, -1, physicsClientId=cid)
            pybullet.setJointMotorControlArray(
                robot, joints, pybullet.TORQUE_CONTROL, forces=torque, physicsClientId=cid
            )
            if proxy is not None:
                world._clear_cache()
                proxy()
            pybullet.stepSimulation(physicsClientId=cid)
        return (CLOCK[0]() - start) / len(lists)
    finally:
        env.close()


def env_tick(
    env_id: str, controller: str, steps: int, replay: Sequence[np.ndarray] | None = None
) -> tuple[float, int]:
    """(seconds per physics tick of ``env.step``, ticks per step), zero action.

    The ticks actually run are counted (an episode that fails ends within a step). With
    ``replay`` the controller's ``compute`` is replaced by a lookup of those torques by tick:
    the env's own cost, with the arm moving as in the recorded episode.
    """
    env = gym.make(env_id, controller=controller)
    try:
        inner = contact_env(env)
        if replay is not None:
            held = list(replay)
            inner.controller.compute = lambda state, reference: held[state.tick % len(held)]
            # the compiled tick loop of a zero base torque takes the step's torques at once
            rows = np.array(held)
            inner._step_torques = lambda residual, count: (
                rows[np.arange(inner._tick, inner._tick + count) % len(rows)] + residual
            )
        env.reset(seed=0)
        per_step = inner._ticks_per_step
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        total = 0.0
        ticks = 0
        for _ in range(steps):
            before = inner._tick
            start = CLOCK[0]()
            *_, terminated, truncated, _ = env.step(zero)
            total += CLOCK[0]() - start
            ticks += inner._tick - before
            if terminated or truncated:
                env.reset(seed=0)
        return total / max(ticks, 1), per_step
    finally:
        env.close()


def recorded_ticks(
    env_id: str, controller: str, ticks: int
) -> tuple[gym.Env, list[ControlState], list[object]]:
    """(the env, its states, their reference points) of the first ``ticks`` of an episode."""
    env = gym.make(env_id, controller=controller, policy_rate=1000.0)
    env.reset(seed=0)
    inner = contact_env(env)
    states = []
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(ticks):
        q, dq = inner.world.joint_state()
        states.append(
            ControlState(
                tick=inner._tick,
                time=inner._tick * inner._dt,
                q=q,
                dq=dq,
                force=inner._force,
                impulse=inner._impulse,
            )
        )
        *_, terminated, truncated, _ = env.step(zero)
        if terminated or truncated:
            break
    return env, states, [inner.reference.point(s.tick) for s in states]


def controller_compute(env_id: str, controller: str, ticks: int, passes: int = 1) -> float:
    """Seconds per ``compute`` call on states recorded from the start of an episode.

    With ``passes`` > 1 the recorded ticks are replayed that many times (the controller reset
    before each) and the fastest pass counts, timed in CPU time of this process
    (``time.process_time``): the figure least disturbed by other processes on a busy machine.
    """
    env, states, points = recorded_ticks(env_id, controller, ticks)
    try:
        compute = contact_env(env).controller
        clock = CLOCK[0] if passes == 1 else time.process_time
        best = float("inf")
        for _ in range(passes):
            compute.reset()
            start = clock()
            for state, point in zip(states, points, strict=True):
                compute.compute(state, point)
            best = min(best, (clock() - start) / len(states))
        return best
    finally:
        env.close()


def compute_only(env_id: str, controllers: Sequence[str], repeats: int, ticks: int) -> None:
    """Print each controller's ``compute`` alone (µs per call, best and median of rounds)."""
    costs: dict[str, list[float]] = {c: [] for c in controllers}
    for _ in range(repeats):
        for name in controllers:
            costs[name].append(controller_compute(env_id, name, ticks, passes=10))
    print(
        f"\n{env_id}  compute only ({repeats} interleaved rounds, each the fastest of 10 "
        f"passes over {ticks} recorded ticks; CPU µs per call)"
    )
    print(f"  {'controller':16s} {'best':>8s} {'median':>8s}")
    for name in controllers:
        values = costs[name]
        print(f"  {name:16s} {1e6 * min(values):8.1f} {1e6 * statistics.median(values):8.1f}")


def make_and_reset(env_id: str) -> tuple[float, float, float]:
    """(gym.make with an empty cache, gym.make with a cached reference (the median of 5),
    reset()) in seconds."""
    from ortho_gym.reference import task as task_module

    previous = os.environ.get("ORTHO_GYM_CACHE")
    with tempfile.TemporaryDirectory() as cache:
        os.environ["ORTHO_GYM_CACHE"] = cache
        task_module._MEMORY_CACHE.clear()
        start = time.perf_counter()
        env = gym.make(env_id)
        cold = time.perf_counter() - start
        warms = []
        for _ in range(5):  # one make is at the mercy of a GC pause or the page cache
            env.close()
            task_module._MEMORY_CACHE.clear()  # a new process: only the disk cache is warm
            start = time.perf_counter()
            env = gym.make(env_id)
            warms.append(time.perf_counter() - start)
        warm = statistics.median(warms)
        env.reset(seed=0)
        reset = timed(lambda: env.reset(seed=1), 50)
        env.close()
    if previous is None:
        os.environ.pop("ORTHO_GYM_CACHE", None)
    else:
        os.environ["ORTHO_GYM_CACHE"] = previous
    return cold, warm, reset


def _single_rate(env: gym.Env, steps: int) -> float:
    """Env steps per second of ``env`` stepped ``steps`` times with the zero action."""
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    start = time.perf_counter()
    for _ in range(steps):
        *_, terminated, truncated, _ = env.step(zero)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def _vector_rate(vector: gym.vector.VectorEnv, steps: int) -> float:
    """Env steps per second (all workers counted) of a gymnasium vector env."""
    actions = np.zeros(vector.action_space.shape, dtype=np.float32)
    start = time.perf_counter()
    for _ in range(steps):
        vector.step(actions)
    return vector.num_envs * steps / (time.perf_counter() - start)


def _sb3_rate(vector: object, steps: int) -> float:
    """Env steps per second (all envs counted) of an SB3 ``VecEnv`` (it resets by itself)."""
    n = vector.num_envs  # type: ignore[attr-defined]
    actions = np.zeros((n, *vector.action_space.shape), dtype=np.float32)  # type: ignore[attr-defined]
    start = time.perf_counter()
    for _ in range(steps):
        vector.step(actions)  # type: ignore[attr-defined]
    return n * steps / (time.perf_counter() - start)


def vector_throughput(env_id: str, steps: int, repeats: int = 3) -> dict[str, tuple[float, ...]]:
    """Steps/s of one env in this process, of one worker and of two workers, over ``repeats``
    interleaved rounds, for gymnasium's ``AsyncVectorEnv``, SB3's ``SubprocVecEnv`` and the
    training's ``ThreadedVecEnv`` (whose one worker is the one env in this process, as
    ``make_training_vec_env`` builds one env: ``DummyVecEnv``): ``{"gymnasium":
    (in_process, one_worker, two_workers, two/one, two/in_process), "sb3": (...),
    "threads": (...)}``, rates as medians and ratios as medians of the per-round ratios."""
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from ortho_gym.rl.envs import EnvFactory, make_training_vec_env

    def async_vector(n: int) -> gym.vector.AsyncVectorEnv:
        return gym.vector.AsyncVectorEnv(
            [lambda: gym.make(f"ortho_gym:{env_id}")] * n, context="spawn"
        )

    def training(n: int, kind: str) -> object:
        return make_training_vec_env(env_id, "hybrid", {}, n, seed=0, vec_env=kind)

    single = gym.make(env_id)
    single.reset(seed=0)
    vectors = {"one": async_vector(1), "two": async_vector(2)}
    sb3 = {
        "in_process": training(1, "auto"),  # one env: DummyVecEnv, whatever the kind
        "one": SubprocVecEnv(
            [EnvFactory(env_id, "hybrid", {}, seeds=("train", 0, 0), end_with_parent=True)],
            start_method="spawn",
        ),
        "two": training(2, "process"),
        "threads_two": training(2, "thread"),
    }
    rates: dict[str, list[float]] = {}
    try:
        for name, vector in vectors.items():
            vector.reset(seed=0)
            _vector_rate(vector, 1)  # workers warm
            rates[name] = []
        for name, vector in sb3.items():
            vector.reset()  # type: ignore[attr-defined]
            _sb3_rate(vector, 1)
            rates[f"sb3_{name}"] = []
        rates["in_process"] = []
        for _ in range(repeats):
            rates["in_process"].append(_single_rate(single, steps))
            for name, vector in vectors.items():
                rates[name].append(_vector_rate(vector, steps))
            for name, vector in sb3.items():
                rates[f"sb3_{name}"].append(_sb3_rate(vector, steps))
    finally:
        single.close()
        for vector in (*vectors.values(), *sb3.values()):
            vector.close()  # type: ignore[attr-defined]

    def figures(local: list[float], one: list[float], two: list[float]) -> tuple[float, ...]:
        scaling = [t / o for o, t in zip(one, two, strict=True)]
        net = [t / s for s, t in zip(local, two, strict=True)]
        return (
            *(statistics.median(r) for r in (local, one, two)),
            statistics.median(scaling),
            statistics.median(net),
        )

    in_process = rates["sb3_in_process"]
    return {
        "gymnasium": figures(rates["in_process"], rates["one"], rates["two"]),
        "sb3": figures(in_process, rates["sb3_one"], rates["sb3_two"]),
        "threads": figures(in_process, in_process, rates["sb3_threads_two"]),
    }


def report(env_id: str, repeats: int, steps: int, ticks: int, controllers: Sequence[str]) -> None:
    floors: list[float] = []
    envs: dict[str, list[float]] = {c: [] for c in controllers}
    computes: dict[str, list[float]] = {c: [] for c in controllers}
    per_step = 1
    torques = hybrid_torques(env_id, max(ticks, 20 * steps))
    for _ in range(repeats):
        floors.append(floor_tick(env_id, torques[:ticks]))
        for name in controllers:
            replay = torques if name == "none" else None
            cost, per_step = env_tick(env_id, name, steps, replay)
            envs[name].append(cost)
            computes[name].append(controller_compute(env_id, name, ticks))
    floor = statistics.median(floors)
    print(f"\n{env_id}  (median of {repeats} interleaved rounds; µs per physics tick)")
    print(f"  floor (raw PyBullet calls of one tick): {1e6 * floor:8.1f} µs")
    print(f"  {'controller':16s} {'compute µs':>11s} {'env tick µs':>12s} {'steps/s':>9s}")
    for name in controllers:
        tick = statistics.median(envs[name])
        print(
            f"  {name:16s} {1e6 * statistics.median(computes[name]):11.1f} "
            f"{1e6 * tick:12.1f} {1.0 / (tick * per_step):9.0f}"
        )
    cold, warm, reset = make_and_reset(env_id)
    print(
        f"  gym.make: {1e3 * cold:.0f} ms with an empty reference cache, {1e3 * warm:.0f} ms "
        f"with a cached reference; reset(): {1e3 * reset:.3f} ms"
    )
    print("  env tick / floor (same rounds):")
    for name in controllers:
        ratios = [e / f for e, f in zip(envs[name], floors, strict=True)]
        print(f"    {name:16s} {statistics.median(ratios):5.1f}×")


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", nargs="+", default=["OrthoGym/PolishSphere-v2"], metavar="ID")
    parser.add_argument("--all", action="store_true", help="every registered id")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="fewer steps (a rough figure)")
    parser.add_argument("--no-vector", action="store_true", help="skip the vector-env figure")
    parser.add_argument(
        "--vector-only", action="store_true", help="only the vector-env figure (first --env)"
    )
    parser.add_argument(
        "--compute-only",
        nargs="*",
        metavar="CONTROLLER",
        help="only the controllers' compute (default: every controller with a compute cost)",
    )
    parser.add_argument(
        "--cpu-time",
        action="store_true",
        help="time the ticks in CPU time of this process (for a machine busy with others)",
    )
    args = parser.parse_args(argv)
    if args.cpu_time:
        CLOCK[0] = time.process_time
    steps, ticks = (20, 300) if args.quick else (60, 1000)
    env_ids = list(ortho_gym.ENV_IDS) if args.all else args.env
    clock = "CPU time of this process" if args.cpu_time else "wall time"
    print(f"machine: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f} (1 min); {clock}")
    if args.compute_only is not None:
        chosen = args.compute_only or list(COMPUTE_CONTROLLERS)
        for env_id in env_ids:
            compute_only(env_id, chosen, args.repeats, ticks)
        return
    for env_id in [] if args.vector_only else env_ids:
        report(env_id, args.repeats, steps, ticks, CONTROLLERS)
    if args.vector_only or not args.no_vector:
        load = os.getloadavg()[0]
        # Many short rounds: this VM's speed drifts by tens of % within seconds.
        rounds = 4 * args.repeats
        figures = vector_throughput(env_ids[0], steps, rounds)
        print(
            f"\nvector env on {env_ids[0]}, hybrid (median of {rounds} interleaved "
            f"rounds; load {load:.2f} before, {os.getloadavg()[0]:.2f} after), env steps/s:"
        )
        names = {
            "gymnasium": "AsyncVectorEnv",
            "sb3": "SubprocVecEnv (vec_env='process')",
            "threads": "ThreadedVecEnv (the training's, vec_env='thread')",
        }
        for key, name in names.items():
            local, one, two, scaling, net = figures[key]
            print(
                f"  {name}: 1 env in this process {local:.0f}, 1 worker {one:.0f}, 2 workers "
                f"{two:.0f}; 2 workers / 1 worker {scaling:.2f}×, / 1 env in this process "
                f"{net:.2f}×"
            )
    print(f"\nlegend: ratios against the floor measured in the same round; {Path(__file__).name}")


if __name__ == "__main__":
    main()
