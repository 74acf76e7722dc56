"""The same tiny suite in a local process pool and on Ray: the same aggregate numbers; the
pool's workers end with the driver."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ortho_gym.benchmark import BenchmarkOptions, load_suite, run_benchmark

from .conftest import REPS, numbers
from .suites import write_suite


@pytest.mark.slow
def test_a_process_pool_gives_the_numbers_of_one_process(finished: Path, tmp_path: Path) -> None:
    suite = load_suite(write_suite(tmp_path))
    out = tmp_path / "out"
    outcome = run_benchmark(suite, BenchmarkOptions(out_dir=out, workers=2, reps=REPS))
    assert len(outcome.trained) == 2 and len(outcome.evaluated) == 4
    assert numbers(out) == numbers(finished)


def test_ray_on_a_local_instance_gives_the_numbers_of_one_process(
    finished: Path, tmp_path: Path
) -> None:
    ray = pytest.importorskip("ray", reason="the 'ray' extra is not installed")
    suite = load_suite(write_suite(tmp_path))
    out = tmp_path / "out"
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        outcome = run_benchmark(suite, BenchmarkOptions(out_dir=out, ray_address="auto", reps=REPS))
    finally:
        ray.shutdown()
    assert len(outcome.trained) == 2 and len(outcome.evaluated) == 4
    assert numbers(out) == numbers(finished)


def _children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        text = (task / "children").read_text() if (task / "children").exists() else ""
        found |= {int(p) for p in text.split()}
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_end_when_the_driver_is_killed(tmp_path: Path) -> None:
    suite = write_suite(tmp_path)
    driver = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ortho_gym.cli",
            "benchmark",
            "--suite",
            str(suite),
            "--out",
            str(tmp_path / "out"),
            "--workers",
            "2",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        workers: set[int] = set()
        while time.monotonic() < deadline and len(workers) < 2:
            time.sleep(0.5)
            workers = {p for p in _children(driver.pid) if _alive(p)}
        assert len(workers) >= 2, "the pool did not start"
        time.sleep(2.0)  # the workers are inside their tasks
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait(timeout=10)
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and any(_alive(p) for p in workers):
            time.sleep(0.2)
        assert not [p for p in workers if _alive(p)]
    finally:
        if driver.poll() is None:
            driver.kill()
