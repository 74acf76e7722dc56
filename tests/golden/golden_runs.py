"""Fixed runs whose results are frozen as golden values (see ``record_golden.py``).

The golden values were recorded from the code *before* a refactor or an optimisation; the
tests in this folder rerun the same runs and compare. They go through the stable public
surface only (``gymnasium.make``, ``ortho_gym.cli.main``, the CSV columns), so that a change
of the package's internal layout cannot change what they measure.

* :func:`evaluate_rows`: ``ortho-gym evaluate`` on two envs, every controller that existed
  when the values were recorded, two episodes each (ILC: two trials), 1.0 s episodes.
* :func:`compare_rows`: ``ortho-gym compare`` of a SAC residual whose weights are fixed and
  non-zero (:func:`fixed_residual_model`), against ``hybrid``.
* :func:`trajectories`: per physics tick q, q̇, the applied torque and the measured force of
  each controller on two envs (policy rate = physics rate, so every env step is one tick).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

GOLDEN_DIR = Path(__file__).parent / "data"
EVALUATE_FILE = GOLDEN_DIR / "evaluate_rows.json"
COMPARE_FILE = GOLDEN_DIR / "compare_rows.json"
TRAJECTORY_FILE = GOLDEN_DIR / "trajectories.npz"

#: The controllers registered when the golden values were recorded.
CONTROLLERS: tuple[str, ...] = (
    "hybrid",
    "adaptive",
    "ilc",
    "computed_torque",
    "raibert_craig",
    "impedance",
    "feedforward",
    "none",
)
EVALUATE_ENVS: tuple[str, ...] = ("OrthoGym/PlanarCircle-v2", "OrthoGym/PolishSphere-v2")
EVALUATE_DURATION = 1.0
COMPARE_ENV = "OrthoGym/PlanarCircle-v2"
#: (env id, controllers, duration s) of the per-tick trajectories.
TRAJECTORY_RUNS: tuple[tuple[str, tuple[str, ...], float], ...] = (
    ("OrthoGym/PlanarCircle-v2", CONTROLLERS, 0.4),
    ("OrthoGym/PolishSphere-v2", CONTROLLERS, 0.4),
    ("OrthoGym/GrindCylinder-v2", ("hybrid",), 0.3),
    ("OrthoGym/PolishPanel-v2", ("hybrid",), 0.3),
    # past the 1 s warm-up, so adaptive's composite torque term (v1) acts
    ("OrthoGym/Contact-v2", ("adaptive",), 1.3),
)
#: Columns that change from run to run (not compared).
VOLATILE_COLUMNS = frozenset({"wall_time_s"})


def _cell(value: str) -> Any:
    """A CSV cell as a number when it is one (floats kept exact), else the text or None."""
    if value == "":
        return None
    try:
        number = float(value)
    except ValueError:
        return value
    return number if not math.isnan(number) else "nan"


def read_rows(path: Path) -> list[dict[str, Any]]:
    """Every row of an ``episodes.csv`` as read by the csv module, volatile columns dropped."""
    with open(path, newline="", encoding="utf-8") as handle:
        return [
            {k: _cell(v) for k, v in raw.items() if k not in VOLATILE_COLUMNS}
            for raw in csv.DictReader(handle)
        ]


def keyed(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Rows by ``env_id|controller|episode``."""
    return {f"{r['env_id']}|{r['controller']}|{int(r['episode'])}": r for r in rows}


def evaluate_rows(out: Path) -> dict[str, dict[str, Any]]:
    """Run the golden ``evaluate`` into ``out``; its rows by key."""
    from ortho_gym.cli import main

    args = ["evaluate", "--env", *EVALUATE_ENVS, "--controllers", *CONTROLLERS]
    args += ["--episodes", "2", "--seed", "0", "--out", str(out), "--no-plots"]
    args += [f"duration={EVALUATE_DURATION}"]
    status = main(args)
    if status != 0:
        raise RuntimeError(f"evaluate exited with {status}")
    return keyed(read_rows(out / "episodes.csv"))


def fixed_residual_model(path: Path) -> Path:
    """A SAC model for :data:`COMPARE_ENV` whose every weight is a fixed non-zero value.

    The weights are w_i = 0.2·sin(0.7·i + k) for the i-th entry of the k-th tensor of the
    policy (actor and critics), so the residual acts and the model is the same on every
    machine (no random initialisation, no training).
    """
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import SAC

    import ortho_gym  # noqa: F401

    env = gym.make(COMPARE_ENV, duration=EVALUATE_DURATION)
    try:
        model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": [16, 16]}, learning_starts=10**9)
    finally:
        env.close()
    with th.no_grad():
        for k, tensor in enumerate(model.policy.parameters()):
            i = th.arange(tensor.numel(), dtype=th.float64)
            tensor.copy_((0.2 * th.sin(0.7 * i + k)).reshape(tensor.shape).to(tensor.dtype))
    model.save(str(path))
    return path


def compare_rows(out: Path, tmp: Path) -> dict[str, dict[str, Any]]:
    """Run the golden ``compare`` (fixed residual vs hybrid, 2 episodes) into ``out``."""
    from ortho_gym.cli import main

    model = fixed_residual_model(tmp / "fixed_residual.zip")
    args = ["compare", "--model", str(model), "--env", COMPARE_ENV, "--controller", "hybrid"]
    args += ["--algo", "sac", "--episodes", "2", "--out", str(out), "--no-plots"]
    args += [f"duration={EVALUATE_DURATION}"]
    status = main(args)
    if status != 0:
        raise RuntimeError(f"compare exited with {status}")
    return keyed(read_rows(out / "episodes.csv"))


def trajectory(env_id: str, controller: str, duration: float, trials: int = 1) -> dict[str, Any]:
    """Per tick q, q̇ (rad, rad/s), applied torque (N·m) and force (N) of one run.

    Seed 0; for a learning controller ``trials`` trials in a row, concatenated.
    """
    import gymnasium as gym

    import ortho_gym  # noqa: F401

    env = gym.make(env_id, controller=controller, duration=duration, policy_rate=1000.0)
    world = env.unwrapped.world
    qs, dqs, torques, forces = [], [], [], []
    try:
        for trial in range(trials):
            _, info = env.reset(seed=0, options={"reset_learning": trial == 0})
            action = np.zeros(env.action_space.shape, dtype=np.float32)
            done = False
            while not done:
                _, _, terminated, truncated, info = env.step(action)
                q, dq = world.joint_state()
                qs.append(np.array(q, dtype=float))
                dqs.append(np.array(dq, dtype=float))
                torques.append(np.array(env.unwrapped.last_torque, dtype=float))
                forces.append(float(info["force_N"]))
                done = terminated or truncated
    finally:
        env.close()
    return {
        "q": np.array(qs),
        "dq": np.array(dqs),
        "torque": np.array(torques),
        "force": np.array(forces),
    }


def trajectory_key(env_id: str, controller: str, field: str) -> str:
    return f"{env_id.split('/')[-1]}|{controller}|{field}"


def trajectories() -> dict[str, np.ndarray]:
    """Every run of :data:`TRAJECTORY_RUNS` (ILC over two trials), flat by key."""
    out: dict[str, np.ndarray] = {}
    for env_id, controllers, duration in TRAJECTORY_RUNS:
        for name in controllers:
            trials = 2 if name == "ilc" else 1
            for field, values in trajectory(env_id, name, duration, trials).items():
                out[trajectory_key(env_id, name, field)] = values
    return out


def differing(
    golden: Mapping[str, Mapping[str, Any]],
    now: Mapping[str, Mapping[str, Any]],
    rtol: float = 0.0,
    atol: float = 0.0,
) -> list[str]:
    """Descriptions of every cell where ``now`` differs from ``golden`` (beyond tolerance)."""
    problems = []
    if set(golden) != set(now):
        missing, extra = set(golden) - set(now), set(now) - set(golden)
        problems.append(f"rows differ: missing {missing}, extra {extra}")
    for key in sorted(set(golden) & set(now)):
        for column, expected in golden[key].items():
            got = now[key].get(column, "<missing>")
            if isinstance(expected, float) and isinstance(got, float):
                if not abs(got - expected) <= atol + rtol * abs(expected):
                    problems.append(f"{key} {column}: {got!r} != {expected!r}")
            elif got != expected:
                problems.append(f"{key} {column}: {got!r} != {expected!r}")
    return problems
