"""Workers end with their parent, however it ends (SIGKILL included)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ortho_gym.processes import end_with_parent

CHILD = """
import sys, time
from ortho_gym.processes import end_with_parent
end_with_parent(use_prctl={use_prctl}, poll_interval=0.1)
print("ready", flush=True)
time.sleep(120)
"""
PARENT = """
import subprocess, sys, time
child = subprocess.Popen([sys.executable, "-c", {child!r}], stdout=subprocess.PIPE, text=True)
assert child.stdout.readline().strip() == "ready"
print(child.pid, flush=True)
time.sleep(120)
"""


def _ended(pid: int) -> bool:
    """True when ``pid`` is gone or a zombie (ended, not yet reaped)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return True
    return state in ("Z", "X")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("use_prctl", [True, False], ids=["prctl", "polling_thread"])
def test_a_child_ends_when_its_parent_is_killed_with_sigkill(use_prctl: bool) -> None:
    child_code = CHILD.format(use_prctl=use_prctl)
    parent = subprocess.Popen(
        [sys.executable, "-c", PARENT.format(child=child_code)], stdout=subprocess.PIPE, text=True
    )
    try:
        child_pid = int(parent.stdout.readline())
        assert not _ended(child_pid)
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)
        deadline = time.monotonic() + 10.0
        while not _ended(child_pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        # before: the child slept on, orphaned, for its full 120 s
        assert _ended(child_pid), f"child {child_pid} outlived its parent"
    finally:
        parent.kill()
        with_pid = locals().get("child_pid")
        if with_pid and not _ended(with_pid):
            os.kill(with_pid, signal.SIGKILL)


def test_bad_poll_interval_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="poll_interval"):
        end_with_parent(poll_interval=0)
