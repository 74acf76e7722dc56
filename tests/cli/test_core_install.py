"""Without the extras (stable-baselines3, torch, PyYAML, rliable, ray), list and evaluate work.

The extras are hidden in a fresh interpreter (an import hook makes their import fail as on a
machine without them); train then says which extra to install, in one line, exit status 2.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HIDE = """
import sys
HIDDEN = {"stable_baselines3", "torch", "yaml", "rliable", "ray", "tensorboard"}
class Hide:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in HIDDEN:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, Hide())
from ortho_gym.cli import main
"""


def run(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", HIDE + code], capture_output=True, text=True, timeout=300
    )


def test_list_and_evaluate_work_without_the_extras(tmp_path: Path) -> None:
    out = tmp_path / "out"
    code = f"""
assert main(["list"]) == 0
args = ["evaluate", "--env", "OrthoGym/PlanarCircle-v2", "--controllers", "hybrid",
        "--episodes", "1", "--no-plots", "--out", {str(out)!r}, "duration=0.3"]
assert main(args) == 0
"""
    result = run(code)
    assert result.returncode == 0, result.stderr[-2000:]
    assert (out / "episodes.csv").exists()


def test_train_says_which_extra_is_missing(tmp_path: Path) -> None:
    code = f"""
status = main(["train", "--env", "OrthoGym/PlanarCircle-v2", "--out", {str(tmp_path)!r}])
sys.exit(status)
"""
    result = run(code)
    assert result.returncode == 2, result.stderr[-2000:]
    assert "'rl' extra" in result.stderr and "Traceback" not in result.stderr
