"""Per-call cost of the RobotModel functions a 1 kHz controller calls, on every named robot.

Prints, for each robot, the median over repeats of the per-call time (µs) of each function
and its ratio to a bare ``pinocchio.rnea`` call on the same model measured in the same run.
A figure, not an assertion: run ``python benchmarks/model_functions.py [--number N]``.
"""

from __future__ import annotations

import argparse
import statistics
import timeit
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ortho_gym.robot import ROBOT_NAMES, RobotModel, make_robot_spec


def per_call_us(func: Callable[[], object], number: int, repeat: int) -> float:
    """Median over ``repeat`` runs of the mean time (µs) of ``number`` calls of ``func``."""
    func()  # warm up
    times = timeit.repeat(func, number=number, repeat=repeat)
    return statistics.median(times) / number * 1e6


def bench_robot(name: str, number: int, repeat: int) -> list[tuple[str, float]]:
    """(function, µs per call) rows for robot ``name``; the first row is bare ``pin.rnea``."""
    model = RobotModel(make_robot_spec(name))
    rng = np.random.default_rng(0)
    q, dq, dq_r, ddq_r = (rng.uniform(-1.0, 1.0, model.n) for _ in range(4))
    pm = model.pinocchio_model
    data = pm.createData()
    cases: list[tuple[str, Callable[[], object]]] = [
        ("pin.rnea (bare)", lambda: pin.rnea(pm, data, q, dq, ddq_r)),
        ("mass_matrix", lambda: model.mass_matrix(q)),
        ("coriolis_matrix", lambda: model.coriolis_matrix(q, dq)),
        ("gravity", lambda: model.gravity(q)),
        ("dynamics", lambda: model.dynamics(q, dq)),
        ("inverse_dynamics", lambda: model.inverse_dynamics(q, dq, ddq_r)),
        ("forward_dynamics", lambda: model.forward_dynamics(q, dq, ddq_r)),
        ("tip_position", lambda: model.tip_position(q)),
        ("tip_jacobian", lambda: model.tip_jacobian(q)),
        ("tip_kinematics", lambda: model.tip_kinematics(q, dq)),
        ("regressor", lambda: model.regressor(q, dq, dq_r, ddq_r)),
    ]
    return [(label, per_call_us(func, number, repeat)) for label, func in cases]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--number", type=int, default=2000, help="calls per repeat")
    parser.add_argument("--repeat", type=int, default=7, help="repeats (median taken)")
    args = parser.parse_args()
    print(f"pinocchio {pin.__version__}; median of {args.repeat} × {args.number} calls")
    for name in ROBOT_NAMES:
        rows = bench_robot(name, args.number, args.repeat)
        base = rows[0][1]
        print(f"\n{name}")
        print(f"  {'function':<20}{'µs/call':>10}{'× rnea':>9}")
        for label, us in rows:
            print(f"  {label:<20}{us:>10.2f}{us / base:>9.1f}")


if __name__ == "__main__":
    main()
