"""The tick-cost benchmark runs and prints its rows (figures are never asserted)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_step_cost_prints_every_row_and_the_ratios() -> None:
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "step_cost.py"), "--quick", "--repeats", "1",
         "--no-vector", "--env", "OrthoGym/PlanarCircle-v2"],
        capture_output=True, text=True, check=True, timeout=600,
    )  # fmt: skip
    out = done.stdout
    assert re.search(r"floor \(raw PyBullet calls of one tick\):\s+[\d.]+ µs", out)
    for row in ("none", "hybrid", "adaptive", "ilc"):
        assert re.search(rf"^\s+{row}\s+[\d.]+\s+[\d.]+\s+\d+$", out, re.MULTILINE), row
        assert re.search(rf"^\s+{row}\s+[\d.]+×$", out, re.MULTILINE), row
    assert "reset():" in out


def test_step_cost_compute_only_runs() -> None:
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "step_cost.py"), "--quick", "--repeats", "1",
         "--compute-only", "hybrid", "ilc", "--env", "OrthoGym/PlanarCircle-v2"],
        capture_output=True, text=True, check=True, timeout=600,
    )  # fmt: skip
    assert re.search(r"^\s+hybrid\s+[\d.]+\s+[\d.]+$", done.stdout, re.MULTILINE)
    assert re.search(r"^\s+ilc\s+[\d.]+\s+[\d.]+$", done.stdout, re.MULTILINE)


def test_learners_prints_a_row_per_learner_with_its_ratio_and_split() -> None:
    learners = ["sb3-sac", "sb3-sac tf=4", "contrib-crossq"]
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "learners.py"), "--steps", "30",
         "--rounds", "1", "--warmup", "10", "--envs", "1", "--learners", *learners],
        capture_output=True, text=True, check=True, timeout=600,
    )  # fmt: skip
    for name in learners:
        row = rf"^\| {re.escape(name)} \| 1 \| \d+ \| [\d.]+ \|( \d+ % \|){{4}} [\d.]+ \|$"
        assert re.search(row, done.stdout, re.MULTILINE), name
    assert re.search(r"^\| sb3-sac \| 1 \| \d+ \| 1\.00 \|", done.stdout, re.MULTILINE)
