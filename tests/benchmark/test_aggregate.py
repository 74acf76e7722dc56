"""Aggregation against hand-computed values on synthetic scores and synthetic episode rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from ortho_gym.benchmark.aggregate import (
    aggregate,
    episode_cost_bound,
    interval_estimates,
    performance_profiles,
    probability_of_improvement,
    stratified_estimates,
)
from ortho_gym.benchmark.plan import analytic_key, cells, evaluation_kwargs, learner_runs
from ortho_gym.benchmark.report import leaderboard, task_table
from ortho_gym.benchmark.suite import Suite, parse_suite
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
    # every pair won on 3 episodes: Clopper–Pearson [0.025^(1/3), 1], not a zero width
    assert probability_of_improvement(x, y, reps=200) == {
        "probability": 1.0,
        "ci": [pytest.approx(0.025 ** (1 / 3)), 1.0],
        "unanimous": True,
    }
    assert probability_of_improvement(y, x, reps=200)["ci"] == [
        0.0,
        pytest.approx(1 - 0.025 ** (1 / 3)),
    ]
    assert probability_of_improvement(y, y, reps=200)["probability"] == 0.5


def test_probability_of_improvement_is_paired_by_episode() -> None:
    # episode 0: one seed of two beats y (½); episode 1: both do (1) → mean 0.75
    x = np.array([[1.0, 5.0], [3.0, 6.0]])
    y = np.array([[2.0, 4.0]])
    assert probability_of_improvement(x, y, reps=200)["probability"] == pytest.approx(0.75)


def test_a_12_of_20_split_of_single_runs_has_an_interval_near_040_080() -> None:
    """One run each (analytic against analytic): the test episodes alone give the interval."""
    x = np.array([[1.0] * 12 + [0.0] * 8])
    y = np.full((1, 20), 0.5)
    result = probability_of_improvement(x, y, reps=2000)
    assert result["probability"] == pytest.approx(0.6)
    low, high = result["ci"]
    # the binomial 12/20: 0.6 ± 1.96 · √(0.6 · 0.4 / 20) = [0.385, 0.815]
    assert low == pytest.approx(0.40, abs=0.05)
    assert high == pytest.approx(0.80, abs=0.05)
    assert not result["unanimous"]


def test_no_zero_width_interval_unless_every_pair_compares_alike() -> None:
    rng = np.random.default_rng(3)
    for runs_x, runs_y in ((1, 1), (3, 1), (5, 5)):
        x = rng.normal(size=(runs_x, 20))
        y = rng.normal(size=(runs_y, 20))
        low, high = probability_of_improvement(x, y, reps=500)["ci"]
        assert high - low > 0.05, (runs_x, runs_y, low, high)
    tied = probability_of_improvement(np.ones((3, 20)), np.ones((1, 20)), reps=500)
    assert tied == {"probability": 0.5, "ci": [0.5, 0.5], "unanimous": True}
    # twenty of twenty won: [0.832, 1]; one of twenty the other way: the bootstrap's interval
    won = probability_of_improvement(np.ones((1, 20)), np.zeros((1, 20)), reps=500)["ci"]
    assert won == [pytest.approx(0.025**0.05), 1.0] and won[0] == pytest.approx(0.832, abs=1e-3)
    x = np.array([[1.0] * 19 + [-1.0]])
    low, high = probability_of_improvement(x, np.zeros((1, 20)), reps=2000)["ci"]
    assert low < high == 1.0
    # two tasks, one won and one lost throughout: not unanimous, the bootstrap's interval
    mixed = probability_of_improvement(
        [np.ones((1, 5)), -np.ones((1, 5))], [np.zeros((1, 5))] * 2, 200
    )
    assert mixed["probability"] == 0.5 and not mixed["unanimous"]


def test_the_point_estimate_of_fixed_episode_costs_by_hand() -> None:
    """Scores of 2 runs × 4 episodes against 1 run: P = mean over episodes of the won pairs."""
    x = np.array([[5.0, 1.0, 3.0, 2.0], [4.0, 1.0, 1.0, 2.0]])
    y = np.array([[4.0, 2.0, 2.0, 2.0]])
    # episode 0: 5 > 4, 4 = 4 → (1 + ½)/2 = 0.75; 1: 0, 0 → 0; 2: 1, 0 → 0.5; 3: ½, ½ → 0.5
    assert probability_of_improvement(x, y, reps=100)["probability"] == pytest.approx(
        (0.75 + 0.0 + 0.5 + 0.5) / 4
    )
    # two tasks: the mean of their probabilities
    both = probability_of_improvement([x, y], [y, x], reps=100)
    assert both["probability"] == pytest.approx(((0.4375) + (1 - 0.4375)) / 2)


def test_the_bootstrap_is_seeded_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    x, y = rng.normal(size=(3, 20)), rng.normal(size=(1, 20))
    first = probability_of_improvement(x, y, reps=300)
    assert probability_of_improvement(x.copy(), y.copy(), reps=300) == first
    matrices = [rng.normal(size=(3, 20)), rng.normal(size=(1, 10))]
    assert stratified_estimates(matrices, reps=300) == stratified_estimates(
        [m.copy() for m in matrices], reps=300
    )


def test_the_all_tasks_iqm_is_stratified_per_task() -> None:
    """The mean of the tasks' IQMs, not the IQM of their pooled episode columns."""
    easy = np.full((1, 20), 0.9)
    hard = np.linspace(0.0, 0.475, 20).reshape(1, 20)  # 0, 0.025, …, 0.475
    stats = stratified_estimates([easy, hard], reps=500)
    # per task: IQM 0.9, and of the hard one the middle ten (0.125 … 0.35): 0.2375
    assert stats["iqm"] == pytest.approx((0.9 + 0.2375) / 2)
    pooled = interval_estimates({"x": np.concatenate([easy, hard], axis=1)}, reps=500)["x"]
    # pooled, the middle twenty of forty: ten 0.9 and the hard task's top ten (0.25 … 0.475)
    assert pooled["iqm"] == pytest.approx((10 * 0.9 + np.sum(hard[0, 10:])) / 20)
    assert pooled["iqm"] != pytest.approx(stats["iqm"])
    low, high = stats["iqm_ci"]
    assert low < stats["iqm"] < high  # the hard task's episodes vary: a real interval


def test_performance_profile_counts_the_scores_above_tau() -> None:
    result = performance_profiles({"a": np.array([[1.0, 2.0, 3.0, 4.0]])}, reps=50)
    tau = np.array(result["tau"])
    fraction = np.array(result["profiles"]["a"]["fraction"])
    # τ evenly spaced over the scores' range, 5 % beyond each end
    assert tau[0] == pytest.approx(0.85) and tau[-1] == pytest.approx(4.15)
    assert np.diff(tau) == pytest.approx(np.full(len(tau) - 1, tau[1] - tau[0]))
    assert fraction[0] == 1.0 and fraction[-1] == 0.0
    expected = [np.mean(np.array([1.0, 2, 3, 4]) > t) for t in tau]
    assert fraction.tolist() == pytest.approx(expected)


def _row(
    label: str, episode: int, cost: float, rms_t: float, rms_f: float, plant: str = "{}"
) -> dict[str, object]:
    row: dict[str, object] = {k: 0.0 for k in METRIC_KEYS}
    row.update(
        env_id="OrthoGym/PlanarCircle-v2",
        controller=label,
        episode=episode,
        seed=2_000_000 + episode,
        trial=0,
        failure=None,
        episode_cost=cost,
        rms_tangential_error_mm=rms_t,
        rms_force_error_N=rms_f,
        plant=plant,
        wall_time_s=0.0,
    )
    return row


#: The tiny suite's cost bound: 50 policy steps of 1 s at 50 Hz × (cap 10 + action 0.01).
TINY_BOUND = 50 * 10.01


def _write_costs(root: Path, suite: Suite, costs: dict[str, list[list[float]]]) -> None:
    """episodes.csv of every contender of the suite's one task (runs = training seeds)."""
    (family,) = suite.families
    contenders = {cell.contender: cell.eval_key for cell in cells(suite)}
    contenders.update({run.controller: run.eval_key for run in learner_runs(suite)})
    for label, runs in costs.items():
        for s, run in enumerate(runs):
            if label in contenders:
                directory = root / contenders[label](s)
            else:
                directory = root / analytic_key(suite.envs[0], family, label)
            with EpisodeWriter(directory / "episodes.csv") as writer:
                for episode, cost in enumerate(run):
                    cost = float(cost)
                    writer.write(_row(label, episode, cost, cost / 10, cost / 100))


def test_the_cost_bound_of_the_tiny_suite() -> None:
    suite = parse_suite(yaml.safe_load(TINY_SUITE), base_dir=ROOT)
    (family,) = suite.families
    bound = episode_cost_bound(suite.envs[0], evaluation_kwargs(suite, family))
    assert bound == pytest.approx(TINY_BOUND)


def test_the_aggregate_of_synthetic_rows(tmp_path: Path) -> None:
    """Scores = 1 − cost / C_max on every episode, runs = training seeds."""
    suite = parse_suite(yaml.safe_load(TINY_SUITE), base_dir=ROOT)
    (cell,) = cells(suite)
    costs = {
        "hybrid": [[10.0, 20.0]],
        "impedance": [[40.0, 40.0]],
        cell.contender: [[5.0, 10.0], [10.0, 10.0]],  # seeds 0, 1
    }
    _write_costs(tmp_path, suite, costs)
    result = aggregate(suite, tmp_path, reps=200)
    (task,) = result["per_task"]
    assert task["cost_bound"] == pytest.approx(TINY_BOUND)
    records = task["contenders"]
    assert records["impedance"]["score"]["mean"] == pytest.approx(1 - 40 / TINY_BOUND)
    # the residual's costs 5, 10, 10, 10: mean 8.75, IQM (middle half 10, 10) 10
    assert records[cell.contender]["episode_cost"]["mean"] == pytest.approx(8.75)
    assert records[cell.contender]["episode_cost"]["iqm"] == pytest.approx(10.0)
    assert records[cell.contender]["score"]["iqm"] == pytest.approx(1 - 10 / TINY_BOUND)
    assert records["hybrid"]["rms_force_error_N"]["mean"] == pytest.approx(0.15)
    improvement = task["probability_of_improvement"][cell.contender]
    # over hybrid, per episode: ep 0 seeds cost (5, 10) against 10 → (1 + ½)/2 = 0.75;
    # ep 1 (10, 10) against 20 → 1; mean 0.875
    assert improvement["hybrid"]["probability"] == pytest.approx(0.875)
    assert improvement["impedance"] == {
        "probability": 1.0,
        "ci": [pytest.approx(0.025**0.5), 1.0],  # Clopper–Pearson, 2 of 2 episodes won
        "unanimous": True,
    }
    assert task["best_analytic"] == "hybrid"
    low, high = improvement["hybrid"]["ci"]
    assert 0.5 <= low < 0.875 < high <= 1.0  # the episodes are resampled too
    (family,) = result["per_family"]
    assert family["best_analytic"] == "hybrid"
    verdict = family["residuals"][cell.contender]
    assert verdict["improvement"] == improvement["hybrid"]
    text = leaderboard(result)
    assert "hybrid+sac does not beat the best analytic controller (hybrid): IQM cost 10 " in text
    assert "| nominal | hybrid " in text


def _ranks(records: dict[str, dict[str, object]], metric: str, sign: float) -> list[str]:
    return sorted(records, key=lambda n: (sign * records[n][metric]["iqm"], n))  # type: ignore[index]


def test_the_score_and_the_cost_rank_alike_in_every_table(tmp_path: Path) -> None:
    """The case the old score got wrong: a reference at the cap, contenders that swap."""
    suite = parse_suite(
        yaml.safe_load(TINY_SUITE.replace("[hybrid, impedance]", "[hybrid, impedance, adaptive]")),
        base_dir=ROOT,
    )
    (cell,) = cells(suite)
    rng = np.random.default_rng(11)
    costs = {
        "hybrid": [[TINY_BOUND * 0.95] * 6],  # at the cap on every episode
        "impedance": [list(rng.uniform(20, 400, 6))],
        "adaptive": [list(rng.uniform(50, 300, 6))],
        cell.contender: [list(rng.uniform(10, 450, 6)) for _ in suite.seeds],
    }
    suite = replace_episodes(suite, 6)
    _write_costs(tmp_path, suite, costs)
    result = aggregate(suite, tmp_path, reps=200)
    for task in result["per_task"]:
        records = task["contenders"]
        assert _ranks(records, "score", -1.0) == _ranks(records, "episode_cost", 1.0)
        text = "\n".join(task_table(task))
        rows = [line.split(" | ")[0].strip("| ") for line in text.splitlines()[2:]]
        assert rows == _ranks(records, "episode_cost", 1.0)  # the table's order is both
    overall = result["overall"]
    by_score = sorted(overall, key=lambda n: -overall[n]["iqm"])
    (task,) = result["per_task"]
    assert by_score == _ranks(task["contenders"], "episode_cost", 1.0)
    text = leaderboard(result)
    table = text[text.index("## All tasks") :].splitlines()[6:]
    assert [line.split(" | ")[0].strip("| ") for line in table if line] == by_score


def replace_episodes(suite: Suite, episodes: int) -> Suite:
    from dataclasses import replace

    return replace(suite, test_episodes=episodes)


def test_episodes_of_another_plant_are_refused(tmp_path: Path) -> None:
    suite = parse_suite(yaml.safe_load(TINY_SUITE), base_dir=ROOT)
    (family,) = suite.families
    (cell,) = cells(suite)
    _write_costs(tmp_path, suite, {"hybrid": [[1.0, 2.0]], cell.contender: [[1, 2], [1, 2]]})
    with EpisodeWriter(
        tmp_path / analytic_key(suite.envs[0], family, "impedance") / "episodes.csv"
    ) as w:
        w.write(_row("impedance", 0, 1.0, 0.1, 0.1))
        w.write(_row("impedance", 1, 1.0, 0.1, 0.1, plant='{"payload_mass": 1.0}'))
    with pytest.raises(ValueError, match="test episode 1 of impedance"):
        aggregate(suite, tmp_path, reps=50)
