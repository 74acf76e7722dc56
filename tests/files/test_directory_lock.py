"""The output-directory lock: one writer at a time, the holder named, never stale."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from ortho_gym.cli import main
from ortho_gym.files import LOCK_FILE, DirectoryLockedError, directory_lock

HOLDER = """
import sys, time
from ortho_gym.files import directory_lock
with directory_lock(sys.argv[1], "test holder"):
    print("locked", flush=True)
    time.sleep(60)
"""


@pytest.fixture
def held(tmp_path: Path):
    """A directory whose lock another process holds; yields (directory, process)."""
    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(out)], stdout=subprocess.PIPE, text=True
    )
    assert process.stdout is not None and process.stdout.readline().strip() == "locked"
    yield out, process
    process.kill()
    process.wait(timeout=10)


def test_a_second_writer_is_refused_naming_the_holder(held) -> None:
    out, process = held
    with pytest.raises(DirectoryLockedError, match=f"pid {process.pid} .*test holder"):
        with directory_lock(out, "second"):
            pass


def test_evaluate_into_a_locked_directory_exits_2_and_overwrite_deletes_nothing(
    held, capsys: pytest.CaptureFixture[str]
) -> None:
    out, process = held
    (out / "episodes.csv").write_text("kept\n", encoding="utf-8")
    args = ["evaluate", "--env", "OrthoGym/PlanarCircle-v2", "--controllers", "hybrid"]
    args += ["--episodes", "1", "--out", str(out), "--no-plots", "duration=0.3"]
    for extra in ([], ["--overwrite"]):
        assert main([*args, *extra]) == 2
        err = capsys.readouterr().err
        assert f"pid {process.pid}" in err and err.count("\n") == 1, err
    assert (out / "episodes.csv").read_text(encoding="utf-8") == "kept\n"


def test_the_lock_dies_with_its_holder(held) -> None:
    out, process = held
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout=10)
    with directory_lock(out, "after the holder died"):
        assert "after the holder died" in (out / LOCK_FILE).read_text(encoding="utf-8")


def test_nested_locks_in_one_process_are_free(tmp_path: Path) -> None:
    with directory_lock(tmp_path, "outer"), directory_lock(tmp_path, "inner"):
        pass
    with directory_lock(tmp_path, "again"):  # released: taken again (it never waits)
        pass
