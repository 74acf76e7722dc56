"""A resumed ``compare`` on a learning base controller replays the finished trials."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from ortho_gym.cli import main

ENV = "OrthoGym/PlanarCircle-v2"
EPISODES = 5


def fixed_residual(path: Path) -> Path:
    """A SAC model whose weights are fixed, small and non-zero (no training, no randomness)."""
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import SAC

    env = gym.make(ENV, duration=1.0)
    try:
        model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, learning_starts=10**9)
    finally:
        env.close()
    with th.no_grad():
        for k, tensor in enumerate(model.policy.parameters()):
            i = th.arange(tensor.numel(), dtype=th.float64)
            tensor.copy_((0.05 * th.cos(0.9 * i + k)).reshape(tensor.shape).to(tensor.dtype))
    model.save(str(path))
    return path


def rows(out: Path) -> list[dict[str, str]]:
    with open(out / "episodes.csv", newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def figures(table: list[dict[str, str]]) -> dict[tuple[str, str], dict[str, str]]:
    """Rows by (controller, episode) without the wall time; duplicates are an error."""
    out: dict[tuple[str, str], dict[str, str]] = {}
    for row in table:
        key = (row["controller"], row["episode"])
        assert key not in out, f"row {key} written twice"
        out[key] = {k: v for k, v in row.items() if k != "wall_time_s"}
    return out


def test_resumed_ilc_residual_compare_equals_an_uninterrupted_one(tmp_path: Path) -> None:
    model = fixed_residual(tmp_path / "residual.zip")
    args = ["compare", "--model", str(model), "--env", ENV, "--controller", "ilc"]
    args += ["--algo", "sac", "--episodes", str(EPISODES), "--no-plots", "duration=1.0"]
    whole = tmp_path / "whole"
    assert main([*args, "--out", str(whole)]) == 0
    reference = figures(rows(whole))
    learned = [reference[("ilc+residual", str(i))] for i in range(EPISODES)]
    assert [r["trial"] for r in learned] == [str(i) for i in range(EPISODES)]
    # the residual acts: its trials differ from the base's
    assert learned[0]["episode_cost"] != reference[("ilc", "0")]["episode_cost"]
    # and the memory learns: later trials differ from the first
    assert learned[-1]["rms_tangential_error_mm"] != learned[0]["rms_tangential_error_mm"]

    # Interrupted after trial 2 of the learned policy: its later rows are missing.
    cut = tmp_path / "cut"
    shutil.copytree(whole, cut)
    kept = [
        r for r in rows(cut) if not (r["controller"] == "ilc+residual" and int(r["episode"]) >= 3)
    ]
    with open(cut / "episodes.csv", "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(kept[0]))
        writer.writeheader()
        writer.writerows(kept)
    assert len(kept) == 2 * EPISODES - 2
    assert main([*args, "--out", str(cut)]) == 0
    resumed = rows(cut)
    assert len(resumed) == 2 * EPISODES  # trials 0-2 replayed, not written again
    assert figures(resumed) == reference
