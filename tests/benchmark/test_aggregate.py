"""Aggregation against hand-computed values on synthetic scores and synthetic episode rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ortho_gym.benchmark.aggregate import (
    aggregate,
    interval_estimates,
    performance_profiles,
    probability_of_improvement,
)
from ortho_gym.benchmark.plan import analytic_key, cells
from ortho_gym.benchmark.report import leaderboard
from ortho_gym.benchmark.suite import parse_suite
from ortho_gym.envs.metrics import METRIC_KEYS
from ortho_gym.evaluation.results import EpisodeWriter

from .suites import TINY_SUITE

ROOT = Path(__file__).resolve().parents[2]


def test_rliable_imports() -> None:
    """rliable 1.2.0 imports (it does not with pandas 3: the pin in constraints.txt)."""
    import pandas
    from rliable import library, metrics

    assert int(pandas.__version__.split(".")[0]) < 3
    assert callable(library.get_interval_estimates) and callable(metrics.aggregate_iqm)


def test_iqm_and_mean_of_known_numbers() -> None:
    # 1..8: the IQM keeps the middle half 3, 4, 5, 6 → 4.5; the mean is 4.5 too
    stats = interval_estimates({"x": np.arange(1.0, 9.0).reshape(1, 8)}, reps=200)["x"]
    assert stats["iqm"] == pytest.approx(4.5)
    assert stats["mean"] == pytest.approx(4.5)
    # skewed: 1, 1, 1, 1, 2, 2, 2, 100 → IQM of 1, 1, 2, 2 = 1.5, mean 13.75
    skewed = np.array([[1.0, 1, 1, 1, 2, 2, 2, 100]])
    stats = interval_estimates({"x": skewed}, reps=200)["x"]
    assert stats["iqm"] == pytest.approx(1.5)
    assert stats["mean"] == pytest.approx(13.75)
    low, high = stats["iqm_ci"]
    assert 1.0 <= low <= 1.5 <= high <= 100.0


def test_a_constant_matrix_has_a_zero_width_interval() -> None:
    stats = interval_estimates({"x": np.full((3, 4), 2.0)}, reps=100)["x"]
    assert stats == {"iqm": 2.0, "iqm_ci": [2.0, 2.0], "mean": 2.0, "mean_ci": [2.0, 2.0]}


def test_probability_of_improvement_of_a_dominating_run_is_one() -> None:
    x = np.array([[2.0, 3.0, 4.0], [2.5, 3.5, 4.5]])  # two training seeds
    y = np.array([[1.0, 2.0, 3.0]])  # one analytic run
    assert probability_of_improvement(x, y, reps=200) == {"probability": 1.0, "ci": [1.0, 1.0]}
    assert probability_of_improvement(y, x, reps=200) == {"probability": 0.0, "ci": [0.0, 0.0]}
    assert probability_of_improvement(y, y, reps=200)["probability"] == 0.5


def test_probability_of_improvement_is_paired_by_episode() -> None:
    # episode 0: one seed of two beats y (½); episode 1: both do (1) → mean 0.75
    x = np.array([[1.0, 5.0], [3.0, 6.0]])
    y = np.array([[2.0, 4.0]])
    assert probability_of_improvement(x, y, reps=200)["probability"] == pytest.approx(0.75)


def test_performance_profile_counts_the_scores_above_tau() -> None:
    result = performance_profiles({"a": np.array([[1.0, 2.0, 3.0, 4.0]])}, reps=50)
    tau = np.array(result["tau"])
    fraction = np.array(result["profiles"]["a"]["fraction"])
    assert tau[0] == pytest.approx(0.9) and tau[-1] == pytest.approx(4.4)
    assert np.diff(np.log(tau)) == pytest.approx(np.full(len(tau) - 1, np.log(tau[1] / tau[0])))
    assert fraction[0] == 1.0 and fraction[-1] == 0.0
    expected = [np.mean(np.array([1.0, 2, 3, 4]) > t) for t in tau]
    assert fraction.tolist() == pytest.approx(expected)


def _row(label: str, episode: int, cost: float, rms_t: float, rms_f: float) -> dict[str, object]:
    row: dict[str, object] = {k: 0.0 for k in METRIC_KEYS}
    row.update(
        env_id="OrthoGym/PlanarCircle-v1",
        controller=label,
        episode=episode,
        seed=2_000_000 + episode,
        trial=0,
        failure=None,
        episode_cost=cost,
        rms_tangential_error_mm=rms_t,
        rms_force_error_N=rms_f,
        plant="{}",
        wall_time_s=0.0,
    )
    return row


def test_the_aggregate_of_synthetic_rows(tmp_path: Path) -> None:
    """Scores = hybrid's cost / the contender's on the same seed, runs = training seeds."""
    import yaml

    suite = parse_suite(yaml.safe_load(TINY_SUITE), base_dir=ROOT)
    (family,) = suite.families
    (cell,) = cells(suite)
    costs = {
        "hybrid": [[10.0, 20.0]],
        "impedance": [[40.0, 40.0]],
        cell.contender: [[5.0, 10.0], [10.0, 10.0]],  # seeds 0, 1
    }
    for label, runs in costs.items():
        for s, run in enumerate(runs):
            if label == cell.contender:
                directory = tmp_path / cell.eval_key(s)
            else:
                directory = tmp_path / analytic_key(cell.env_id, family, label)
            with EpisodeWriter(directory / "episodes.csv") as writer:
                for episode, cost in enumerate(run):
                    writer.write(_row(label, episode, cost, cost / 10, cost / 100))
    result = aggregate(suite, tmp_path, reps=200)
    (task,) = result["per_task"]
    records = task["contenders"]
    # impedance: 10/40, 20/40 → 0.25, 0.5; mean 0.375 (IQM of two numbers: their mean)
    assert records["impedance"]["score"]["mean"] == pytest.approx(0.375)
    # the residual: seed 0 scores 2, 2; seed 1 scores 1, 2 → mean 1.75
    assert records[cell.contender]["score"]["mean"] == pytest.approx(1.75)
    # IQM of the four numbers 1, 2, 2, 2: the middle half (2, 2) → 2
    assert records[cell.contender]["score"]["iqm"] == pytest.approx(2.0)
    assert records[cell.contender]["episode_cost"]["mean"] == pytest.approx(8.75)
    assert records["hybrid"]["rms_force_error_N"]["mean"] == pytest.approx(0.15)
    improvement = task["probability_of_improvement"][cell.contender]
    # over hybrid (score 1), per episode: ep 0 seeds score (2, 1) → (1 + ½)/2 = 0.75; ep 1
    # (2, 2) → 1; mean 0.875. Resampling the seeds: ep 0 gives 0.5 at worst → CI [0.75, 1]
    assert improvement["hybrid"]["probability"] == pytest.approx(0.875)
    assert improvement["impedance"] == {"probability": 1.0, "ci": [1.0, 1.0]}
    assert task["best_analytic"] == "hybrid"
    assert result["overall"][cell.contender]["mean"] == pytest.approx(1.75)
    assert improvement["hybrid"]["ci"] == pytest.approx([0.75, 1.0])
    # IQM cost 10 (of 5, 10, 10, 10) against hybrid's 15, CI low 0.75 > 0.5: it beats it
    text = leaderboard(result)
    assert "hybrid+sac beats the best analytic controller (hybrid): IQM cost 10 against 15" in text
