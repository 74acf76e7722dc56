"""The scripts of ``examples/`` run as a user would run them (short episodes, few steps)."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path
from types import ModuleType

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def load(name: str) -> ModuleType:
    """Import ``examples/<name>.py`` as a module (the directory is not a package)."""
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_every_example_is_tested() -> None:
    tested = {"quickstart", "own_controller", "own_task", "train_residual"}
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


def test_quickstart_tracks_and_presses() -> None:
    metrics = load("quickstart").main(duration=1.5)
    assert metrics["failure"] is None
    assert metrics["contact_ratio"] == 1.0
    assert metrics["rms_tangential_error_mm"] < 1.0


def test_own_controller_is_registered_and_runs() -> None:
    example = load("own_controller")
    metrics = example.main(duration=1.5)
    from ortho_gym.baselines import controller_entry

    assert controller_entry("pressing_pd").family == "user"
    assert metrics["failure"] is None and metrics["contact_ratio"] == 1.0
    example.register()  # a second registration is a no-op


def test_own_task_runs_on_a_user_robot_surface_path_and_force() -> None:
    metrics = load("own_task").main(duration=1.5)
    assert metrics["failure"] is None and metrics["contact_ratio"] == 1.0
    assert metrics["rms_force_error_N"] < 1.0


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_train_residual_trains_and_compares() -> None:
    costs = load("train_residual").main(timesteps=200, duration=1.0)
    assert set(costs) == {"zero_residual_cost", "learned_residual_cost"}
    assert all(math.isfinite(c) and c >= 0.0 for c in costs.values())
