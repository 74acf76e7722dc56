"""Instructions per control tick (valgrind's callgrind), against the simulator's own: a figure
that does not depend on what else the machine is doing.

``step_cost.py`` times the ticks; on a shared 2-core machine its figures move by ±30 % with
the load of other processes. The number of instructions a tick executes does not: this script
counts them with callgrind (``valgrind --tool=callgrind``) for the same rows as
``step_cost.py`` (the floor's raw PyBullet calls replaying a ``hybrid`` episode's torques, the
``none`` row replaying them through the env, and each controller's env tick), and prints each
as a ratio of the floor.

Each row runs twice in a child process under callgrind, for ``--steps`` and twice as many env
steps (the floor: as many ticks); the difference of the two totals divided by the difference
of the ticks is the per-tick count, so the start-up (imports, ``gym.make``, compiling) cancels.
Instructions are not time: Python code runs at a lower rate of instructions per cycle than
PyBullet's solver and evicts its caches (measured: the same PyBullet calls take about 1.8× as
long inside the env's tick as in the floor's loop), so the time ratios of ``step_cost.py``
are larger than these. Run: ``.venv/bin/python benchmarks/step_instructions.py [--env ID]``
(needs ``valgrind`` on the PATH; about 30 s per child on this machine).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROWS: tuple[str, ...] = ("floor", "none", "hybrid", "adaptive", "ilc")
_COLLECTED = re.compile(r"Collected\s*:\s*(\d+)")


def child(env_id: str, row: str, steps: int, torque_file: str) -> None:
    """Run ``steps`` env steps of ``row`` (the floor: ``20 * steps`` raw ticks), print ticks.

    ``torque_file``: the ``.npy`` of the recorded ``hybrid`` torques (recorded once, in the
    parent, so that recording them is not counted)."""
    import gymnasium as gym
    import numpy as np

    sys.path.insert(0, str(Path(__file__).parent))
    import step_cost

    from ortho_gym.evaluation import contact_env

    torques = list(np.load(torque_file))
    if row == "floor":
        step_cost.floor_tick(env_id, torques[: 20 * steps])
        print(f"ticks {20 * steps}")
        return
    controller = "none" if row == "none" else row
    env = gym.make(env_id, controller=controller)
    inner = contact_env(env)
    if row == "none":
        inner.controller.compute = lambda state, reference: torques[state.tick % len(torques)]
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    ticks = 0
    for _ in range(steps):
        before = inner._tick
        *_, terminated, truncated, _ = env.step(zero)
        ticks += inner._tick - before
        if terminated or truncated:
            env.reset(seed=0)
    env.close()
    print(f"ticks {ticks}")


def counted(env_id: str, row: str, steps: int, torque_file: str) -> tuple[int, int]:
    """(instructions, ticks) of one child run under callgrind."""
    command = [
        "valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null",
        sys.executable, __file__, "--child", row, "--env", env_id, "--steps", str(steps),
        "--torques", torque_file,
    ]  # fmt: skip
    environment = {**os.environ, "PYTHONHASHSEED": "0"}
    done = subprocess.run(command, capture_output=True, text=True, env=environment, check=False)
    found = _COLLECTED.search(done.stderr)
    ticks = re.search(r"^ticks (\d+)", done.stdout, re.MULTILINE)
    if done.returncode != 0 or found is None or ticks is None:
        raise RuntimeError(f"callgrind run of {row} failed:\n{done.stderr[-2000:]}")
    return int(found.group(1)), int(ticks.group(1))


def per_tick(env_id: str, row: str, steps: int, torque_file: str) -> float:
    """Instructions per tick of ``row``: the difference of a run of ``steps`` and ``2 steps``.

    A first run without callgrind fills numba's disk cache and the reference cache, so that
    both counted runs load them (a run that compiles executes billions of instructions more:
    without it the differences came out negative).
    """
    warm = [sys.executable, __file__, "--child", row, "--env", env_id, "--steps", "1",
            "--torques", torque_file]  # fmt: skip
    subprocess.run(warm, capture_output=True, check=True)
    (short, short_ticks), (long, long_ticks) = (
        counted(env_id, row, steps, torque_file),
        counted(env_id, row, 2 * steps, torque_file),
    )
    return (long - short) / max(long_ticks - short_ticks, 1)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="OrthoGym/PolishSphere-v1", metavar="ID")
    parser.add_argument("--steps", type=int, default=25, help="env steps of the short run")
    parser.add_argument("--rows", nargs="+", default=list(ROWS), choices=ROWS)
    parser.add_argument("--child", choices=ROWS, help=argparse.SUPPRESS)
    parser.add_argument("--torques", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        child(args.env, args.child, args.steps, args.torques)
        return
    if shutil.which("valgrind") is None:
        raise SystemExit("needs valgrind on the PATH (e.g. apt install valgrind)")
    import numpy as np

    sys.path.insert(0, str(Path(__file__).parent))
    import step_cost

    rows = ["floor", *[r for r in args.rows if r != "floor"]]
    with tempfile.TemporaryDirectory() as tmp:
        torque_file = str(Path(tmp) / "torques.npy")
        np.save(torque_file, np.array(step_cost.hybrid_torques(args.env, 40 * args.steps + 200)))
        print(f"{args.env}: instructions per tick (callgrind; short run {args.steps} steps)")
        print(f"  {'row':10s} {'instructions':>13s} {'× floor':>8s}", flush=True)
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            futures = {r: pool.submit(per_tick, args.env, r, args.steps, torque_file) for r in rows}
            floor = futures["floor"].result()
            for row in rows:  # each row as soon as it is counted (a long run keeps what it has)
                count = futures[row].result()
                print(f"  {row:10s} {count:13,.0f} {count / floor:7.2f}×", flush=True)


if __name__ == "__main__":
    main()
