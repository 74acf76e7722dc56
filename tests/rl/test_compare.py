"""``ortho-gym compare``: files, pairing by seed, and the zero residual equal to its base."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from ortho_gym.cli import main
from ortho_gym.evaluation.results import CSV_COLUMNS, read_episodes
from ortho_gym.rl.compare import PAIRED_METRICS, paired_differences
from ortho_gym.rl.envs import TEST_SEED_START

ENV = "OrthoGym/PlanarCircle-v2"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: No gradient step before step 1000: a shorter run keeps the policy at its initialisation,
#: whose deterministic action is exactly zero. With observation normalisation, so that the
#: saved VecNormalize statistics are loaded and applied by compare.
UNTRAINED_SAC = """\
OrthoGym/PlanarCircle-v2:
  n_timesteps: 150
  policy: 'MlpPolicy'
  buffer_size: 1000
  batch_size: 32
  learning_starts: 1000
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  policy_kwargs: "dict(net_arch=[16, 16])"
"""
#: Gradient steps from step 50: a policy that is no longer zero.
TRAINED_SAC = UNTRAINED_SAC.replace("learning_starts: 1000", "learning_starts: 50")


def train(out: Path, hyperparams: str, tmp: Path) -> Path:
    file = tmp / f"{out.name}.yml"
    file.write_text(hyperparams, encoding="utf-8")
    args = ["train", "--env", ENV, "--hyperparams", str(file), "--out", str(out)]
    args += ["--eval-freq", "50", "--eval-episodes", "2", "--critic-warmup", "0"]
    args += ["--no-progress", "duration=1.0"]
    assert main(args) == 0
    return out


@pytest.fixture(scope="module")
def zero_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(training folder, compare folder) of an untrained residual, two test episodes."""
    tmp = tmp_path_factory.mktemp("zero")
    run = train(tmp / "run", UNTRAINED_SAC, tmp)
    out = tmp / "compare"
    args = ["compare", "--model", str(run), "--episodes", "2", "--out", str(out)]
    assert main(args) == 0
    return run, out


def test_zero_residual_equals_its_base_exactly(zero_run: tuple[Path, Path]) -> None:
    _, out = zero_run
    rows = read_episodes(out / "episodes.csv")
    by = {(r["controller"], r["episode"]): r for r in rows}
    assert set(by) == {(c, e) for c in ("hybrid", "hybrid+residual") for e in (0, 1)}
    for episode in (0, 1):
        base, learned = by[("hybrid", episode)], by[("hybrid+residual", episode)]
        assert base["seed"] == learned["seed"] == TEST_SEED_START + episode
        for column in CSV_COLUMNS:
            if column not in ("controller", "wall_time_s"):
                assert learned[column] == base[column], column
    paired = json.loads((out / "paired.json").read_text())
    for metric in PAIRED_METRICS:
        entry = paired["against"]["hybrid"][metric]
        assert entry["mean_difference"] == 0.0 and entry["n"] == 2


def test_compare_writes_evaluate_files_and_plots(zero_run: tuple[Path, Path]) -> None:
    run, out = zero_run
    summary = json.loads((out / "summary.json").read_text())
    groups = summary["envs"][ENV]
    assert set(groups) == {"hybrid", "hybrid+residual"}
    assert groups["hybrid+residual"]["n"] == 2
    assert "ci95" in groups["hybrid"]["metrics"]["rms_force_error_N"]
    assert "hybrid+residual" in (out / "summary.txt").read_text()
    compare = json.loads((out / "compare.json").read_text())
    assert compare["model"]["model"] == str(run / "best" / "best_model.zip")
    assert compare["model"]["vecnormalize"] == str(run / "best" / "vecnormalize.pkl")
    assert compare["env_kwargs"] == {"duration": 1.0}
    for name in (
        "learning_curve",
        "residual_vs_base",
        "force",
        "metrics",
    ):
        png = out / f"PlanarCircle-v2_{name}.png"
        assert png.read_bytes()[:8] == PNG_MAGIC, name


def test_refuses_another_model_without_overwrite(
    zero_run: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, out = zero_run
    trained = train(tmp_path / "trained", TRAINED_SAC, tmp_path)
    args = ["compare", "--model", str(trained / "model.zip"), "--episodes", "2"]
    assert main([*args, "--out", str(out)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    # A trained policy on a bare model file, with the task given on the command line.
    fresh = tmp_path / "fresh"
    extra = ["--env", ENV, "--controller", "hybrid", "--no-plots", "duration=1.0"]
    assert main([*args, "--out", str(fresh), *extra]) == 0
    rows = read_episodes(fresh / "episodes.csv")
    learned = [r for r in rows if r["controller"] == "hybrid+residual"]
    base = [r for r in rows if r["controller"] == "hybrid"]
    assert len(learned) == len(base) == 2
    assert any(a["episode_cost"] != b["episode_cost"] for a, b in zip(learned, base, strict=True))
    assert (fresh / "paired.json").exists()


def test_paired_difference_statistics() -> None:
    rows = []
    rng = np.random.default_rng(0)
    for seed in range(10):
        base = {
            "episode_cost": 100 + rng.normal(),
            "rms_force_error_N": 1.0,
            "rms_tangential_error_mm": 2.0,
        }
        rows.append({"env_id": ENV, "controller": "hybrid", "seed": seed, **base})
        learned = {k: v * 0.5 for k, v in base.items()}
        rows.append({"env_id": ENV, "controller": "hybrid+residual", "seed": seed, **learned})
    diffs = {d.metric: d for d in paired_differences(rows, "hybrid+residual", "hybrid", ENV)}
    cost = diffs["episode_cost"]
    assert cost.n == 10 and cost.excludes_zero and cost.ci95_high < 0
    assert cost.relative == pytest.approx(-0.5)
    assert diffs["rms_force_error_N"].mean == pytest.approx(-0.5)
