"""Importing the simulation layer prints nothing, and leaves standard output and error working."""

from __future__ import annotations

import subprocess
import sys

BANNER = "pybullet build time"


def run(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )


def test_plain_pybullet_prints_its_banner() -> None:
    """The control: without the package, pybullet announces its build time."""
    done = run("import pybullet")
    assert BANNER in done.stdout + done.stderr


def test_the_package_imports_pybullet_without_the_banner() -> None:
    code = (
        "import os, sys\n"
        "import ortho_gym.sim\n"
        "print('out'); print('err', file=sys.stderr)\n"
        "os.write(1, b'fd1\\n'); os.write(2, b'fd2\\n')\n"
    )
    done = run(code)
    assert BANNER not in done.stdout + done.stderr
    assert done.stdout.split() == ["out", "fd1"]
    assert done.stderr.split() == ["err", "fd2"]
