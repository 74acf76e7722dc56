"""Time to build the joint reference of a 10 s task on iiwa7: first time, disk cache, memory cache.

Prints seconds and the ratio of each cached build to the first build, measured in this run.
Run: ``.venv/bin/python benchmarks/reference_build.py``.
"""

from __future__ import annotations

import os
import tempfile
import time

from ortho_gym.reference.force import ConstantForce
from ortho_gym.reference.paths import SpiralPath
from ortho_gym.reference.task import TaskSpec, build_reference, clear_reference_cache
from ortho_gym.reference.timing import SmoothTrapezoid
from ortho_gym.robot.model import RobotModel
from ortho_gym.robot.spec import make_robot_spec
from ortho_gym.surfaces.registry import make_surface


def main() -> None:
    os.environ["ORTHO_GYM_CACHE"] = tempfile.mkdtemp(prefix="ortho_gym_bench_")
    from ortho_gym.envs.tasks import DEFAULT_PLACEMENT, place_under_home_tip

    spec = make_robot_spec("iiwa7")
    model = RobotModel(spec)
    surface = place_under_home_tip(make_surface("sphere"), spec, DEFAULT_PLACEMENT)
    task = TaskSpec(
        robot=spec,
        surface=surface,
        path=SpiralPath(r_start=0.01, r_end=0.05, turns=2.0),
        timing=SmoothTrapezoid(duration=10.0, ramp_time=1.0),
        force=ConstantForce(value=10.0),
    )
    t0 = time.perf_counter()
    reference = build_reference(task, model)
    first = time.perf_counter() - t0
    clear_reference_cache()  # memory only: the next build reads the disk cache
    t0 = time.perf_counter()
    build_reference(task, model)
    disk = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(100):
        build_reference(task, model)
    memory = (time.perf_counter() - t0) / 100
    print(f"10 s task on iiwa7, {reference.n_ticks} ticks at 1 kHz")
    print(f"  first build       {first:8.3f} s")
    print(f"  from disk cache   {disk * 1e3:8.2f} ms   ({disk / first:.4f} of the first build)")
    print(f"  from memory cache {memory * 1e6:8.2f} µs   ({memory / first:.2e} of the first build)")


if __name__ == "__main__":
    main()
