"""``evaluate --workers 2`` killed (SIGKILL, SIGTERM): its worker processes end with it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def children(pid: int) -> list[int]:
    """Live processes whose parent is ``pid``."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == pid and fields[0] not in ("Z", "X"):
            found.append(int(stat.parent.name))
    return found


def ended(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state in ("Z", "X")


@pytest.mark.parametrize("signal_number", [signal.SIGKILL, signal.SIGTERM], ids=["KILL", "TERM"])
def test_workers_end_when_evaluate_is_killed(tmp_path: Path, signal_number: int) -> None:
    args = [sys.executable, "-m", "ortho_gym.cli", "evaluate", "--env", "OrthoGym/PolishSphere-v2"]
    args += ["--controllers", "hybrid", "--episodes", "6", "--workers", "2", "--no-plots"]
    args += ["--out", str(tmp_path / "out")]
    parent = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:  # the pool: two workers (and a resource tracker)
            workers = children(parent.pid)
            if len(workers) >= 2:
                break
            time.sleep(0.2)
        assert len(workers) >= 2, "the worker pool did not start"
        time.sleep(2.0)  # the workers are running episodes
        parent.send_signal(signal_number)
        parent.wait(timeout=30)
        deadline = time.monotonic() + 20.0
        while any(not ended(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        alive = [w for w in workers if not ended(w)]
        assert alive == [], (
            f"workers {alive} outlived evaluate ({signal.Signals(signal_number).name})"
        )
    finally:
        parent.kill()
        for worker in workers:
            if not ended(worker):
                os.kill(worker, signal.SIGKILL)
