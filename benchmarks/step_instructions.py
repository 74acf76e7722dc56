"""Instructions per control tick (valgrind's callgrind), against the simulator's own: a figure
that does not depend on what else the machine is doing.

``step_cost.py`` times the ticks; on a shared 2-core machine its figures move by ±30 % with
the load of other processes. The number of instructions a tick executes does not: this script
counts them with callgrind (``valgrind --tool=callgrind``) for the same rows as
``step_cost.py`` (the floor's raw PyBullet calls replaying a ``hybrid`` episode's torques, the
``none`` row replaying them through the env, and each controller's env tick), and prints each
as a ratio of the floor.

Each row runs in a child process under callgrind with instrumentation off; the child switches
it on (callgrind's client requests, from a three-line C helper compiled with the system's C
compiler and ``valgrind/callgrind.h``) for exactly the measured ticks, after ``gym.make``, the
reset and a warm-up, so imports and compiling are not counted. (A first version took the
difference of a short and a long run instead: start-up varies by more than 50 M instructions
from run to run, which swamped a few hundred ticks.)
Instructions are not time: Python code runs at a lower rate of instructions per cycle than
PyBullet's solver and evicts its caches (measured: the same PyBullet calls take about 1.8× as
long inside the env's tick as in the floor's loop), so the time ratios of ``step_cost.py``
are larger than these. Run: ``.venv/bin/python benchmarks/step_instructions.py [--env ID]``
(needs ``valgrind`` with its headers and a C compiler; about a minute per row here).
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


_HELPER = """
#include <valgrind/callgrind.h>
void measure_start(void) {
  CALLGRIND_ZERO_STATS; CALLGRIND_START_INSTRUMENTATION; CALLGRIND_TOGGLE_COLLECT;
}
void measure_stop(void) {
  CALLGRIND_TOGGLE_COLLECT; CALLGRIND_STOP_INSTRUMENTATION; CALLGRIND_DUMP_STATS;
}
"""


def build_helper(folder: Path) -> Path:
    """The shared library whose two functions switch callgrind's counting on and off."""
    source, library = folder / "measure.c", folder / "libmeasure.so"
    source.write_text(_HELPER)
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise SystemExit("needs a C compiler (cc) and valgrind's headers (valgrind/callgrind.h)")
    subprocess.run([compiler, "-O2", "-shared", "-fPIC", "-o", str(library), str(source)],
                   check=True)  # fmt: skip
    return library


def child(env_id: str, row: str, steps: int, torque_file: str, helper: str) -> None:
    """Count ``steps`` env steps of ``row`` (the floor: ``20 * steps`` raw ticks); print ticks.

    ``torque_file``: the ``.npy`` of the recorded ``hybrid`` torques (recorded in the parent).
    """
    import ctypes

    import gymnasium as gym
    import numpy as np

    sys.path.insert(0, str(Path(__file__).parent))
    import step_cost

    from ortho_gym.evaluation import contact_env

    measure = ctypes.CDLL(helper)
    torques = list(np.load(torque_file))
    if row == "floor":
        step_cost.floor_tick(env_id, torques[:50])  # warm
        original = step_cost.CLOCK[0]
        calls = iter((measure.measure_start, measure.measure_stop))

        def clock() -> float:  # the floor loop reads the clock right before and after
            next(calls)()
            return original()

        step_cost.CLOCK[0] = clock
        step_cost.floor_tick(env_id, torques[: 20 * steps])
        print(f"ticks {20 * steps}")
        return
    env = gym.make(env_id, controller="none" if row == "none" else row)
    inner = contact_env(env)
    if row == "none":  # as step_cost.env_tick replays them (the compiled loop takes a step's)
        inner.controller.compute = lambda state, reference: torques[state.tick % len(torques)]
        rows = np.array(torques)
        inner._step_torques = lambda residual, count: (
            rows[np.arange(inner._tick, inner._tick + count) % len(rows)] + residual
        )
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(5):
        env.step(zero)
    start = inner._tick
    measure.measure_start()
    for _ in range(steps):
        *_, terminated, truncated, _ = env.step(zero)
        if terminated or truncated:
            break
    measure.measure_stop()
    print(f"ticks {inner._tick - start}")
    env.close()


def per_tick(
    env_id: str, row: str, steps: int, torque_file: str, helper: str, keep: str | None = None
) -> float:
    """Instructions per tick of ``row``, counted by callgrind in a child process (its profile
    written to ``keep``/callgrind.<row>.out for ``callgrind_annotate`` when given)."""
    out = "/dev/null" if keep is None else str(Path(keep) / f"callgrind.{row}.out")
    command = [
        "valgrind", "--tool=callgrind", "--instr-atstart=no", "--collect-atstart=no",
        f"--callgrind-out-file={out}", sys.executable, __file__, "--child", row,
        "--env", env_id, "--steps", str(steps), "--torques", torque_file, "--helper", helper,
    ]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    counts = [int(c) for c in _COLLECTED.findall(done.stderr)]
    ticks = re.search(r"^ticks (\d+)", done.stdout, re.MULTILINE)
    if done.returncode != 0 or not counts or ticks is None:
        raise RuntimeError(f"callgrind run of {row} failed:\n{done.stderr[-2000:]}")
    return max(counts) / max(int(ticks.group(1)), 1)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="OrthoGym/PolishSphere-v2", metavar="ID")
    parser.add_argument("--steps", type=int, default=50, help="env steps counted per row")
    parser.add_argument("--rows", nargs="+", default=list(ROWS), choices=ROWS)
    parser.add_argument(
        "--keep", metavar="DIR", help="keep each row's callgrind profile in DIR (for "
        "callgrind_annotate --inclusive=yes DIR/callgrind.<row>.out)",
    )  # fmt: skip
    parser.add_argument("--child", choices=ROWS, help=argparse.SUPPRESS)
    parser.add_argument("--torques", help=argparse.SUPPRESS)
    parser.add_argument("--helper", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        child(args.env, args.child, args.steps, args.torques, args.helper)
        return
    if shutil.which("valgrind") is None:
        raise SystemExit("needs valgrind on the PATH (e.g. apt install valgrind)")
    import numpy as np

    sys.path.insert(0, str(Path(__file__).parent))
    import step_cost

    rows = ["floor", *[r for r in args.rows if r != "floor"]]
    with tempfile.TemporaryDirectory() as tmp:
        torque_file = str(Path(tmp) / "torques.npy")
        np.save(torque_file, np.array(step_cost.hybrid_torques(args.env, 20 * args.steps + 200)))
        helper = str(build_helper(Path(tmp)))
        print(f"{args.env}: instructions per tick (callgrind, {args.steps} env steps)")
        print(f"  {'row':10s} {'instructions':>13s} {'× floor':>8s}", flush=True)
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            futures = {
                r: pool.submit(per_tick, args.env, r, args.steps, torque_file, helper, args.keep)
                for r in rows
            }
            floor = futures["floor"].result()
            for row in rows:  # each row as soon as it is counted (a long run keeps what it has)
                count = futures[row].result()
                print(f"  {row:10s} {count:13,.0f} {count / floor:7.2f}×", flush=True)


if __name__ == "__main__":
    main()
