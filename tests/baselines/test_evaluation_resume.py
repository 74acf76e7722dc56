"""Resuming an evaluation: the raw ``episodes.csv`` and the outcome's ran/skipped counts.

``read_episodes`` keeps the first of duplicate rows, so these tests read the file with the
``csv`` module: a resume that runs finished episodes again writes more rows than there are
episodes, which only the raw file shows.
"""

from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path

import pytest

from ortho_gym.baselines.evaluation import EvaluationConfig, RunOptions, run_evaluation

ENV = "OrthoGym/PlanarCircle-v0"
SEED = 1  # episodes of seeds 1 … 3 keep contact under hybrid and ilc


def config(episodes: int, trials: int | None = None, controllers=("hybrid",)) -> EvaluationConfig:
    return EvaluationConfig(
        env_ids=(ENV,),
        controllers=tuple(controllers),
        episodes=episodes,
        seed=SEED,
        trials=trials,
        env_kwargs={"duration": 1.0},
    )


def run(out: Path, cfg: EvaluationConfig):
    return run_evaluation(cfg, RunOptions(out_dir=out, plots=False, progress=False))


def raw_rows(out: Path) -> list[dict[str, str]]:
    """Every data row of ``episodes.csv`` as written, duplicates included."""
    with open(out / "episodes.csv", newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def keys(rows: list[dict[str, str]]) -> list[tuple[str, str, int]]:
    return [(r["env_id"], r["controller"], int(r["episode"])) for r in rows]


def assert_no_duplicates(rows: list[dict[str, str]]) -> None:
    counts = Counter(keys(rows))
    assert all(n == 1 for n in counts.values()), {k: n for k, n in counts.items() if n > 1}


def test_resume_runs_only_the_missing_episodes(tmp_path) -> None:
    first = run(tmp_path, config(episodes=2))
    assert (first.resumed, first.ran, first.skipped) == (False, 2, 0)
    before = raw_rows(tmp_path)
    assert len(before) == 2

    second = run(tmp_path, config(episodes=3))
    assert (second.resumed, second.ran, second.skipped) == (True, 1, 2)
    rows = raw_rows(tmp_path)
    assert len(rows) == 3  # not 5: the two finished episodes are not written again
    assert_no_duplicates(rows)
    assert rows[:2] == before  # the finished rows untouched (same wall times)
    assert [(r["controller"], int(r["episode"])) for r in rows] == [
        ("hybrid", 0),
        ("hybrid", 1),
        ("hybrid", 2),
    ]


def test_resume_of_a_finished_run_runs_nothing(tmp_path) -> None:
    run(tmp_path, config(episodes=2))
    before = raw_rows(tmp_path)
    again = run(tmp_path, config(episodes=2))
    assert (again.resumed, again.ran, again.skipped) == (True, 0, 2)
    assert raw_rows(tmp_path) == before


def test_learning_controller_resume_replays_the_finished_trials(tmp_path) -> None:
    """ilc with 2 trials then 3: trial 2 runs on the memory rebuilt by replaying 0 and 1.

    Its row equals trial 2 of an uninterrupted 3-trial run (the replay rebuilt the memory
    exactly), and trials 0 and 1 are not written again.
    """
    resumed_dir, straight_dir = tmp_path / "resumed", tmp_path / "straight"
    first = run(resumed_dir, config(episodes=1, trials=2, controllers=("ilc",)))
    assert (first.ran, first.skipped) == (2, 0)
    before = raw_rows(resumed_dir)
    assert [int(r["trial"]) for r in before] == [0, 1]

    second = run(resumed_dir, config(episodes=1, trials=3, controllers=("ilc",)))
    assert (second.resumed, second.ran, second.skipped) == (True, 1, 2)
    rows = raw_rows(resumed_dir)
    assert len(rows) == 3
    assert_no_duplicates(rows)
    assert rows[:2] == before
    assert [int(r["trial"]) for r in rows] == [0, 1, 2]

    run(straight_dir, config(episodes=1, trials=3, controllers=("ilc",)))
    straight = raw_rows(straight_dir)
    for column in ("rms_tangential_error_mm", "rms_force_error_N", "max_force_N", "failure"):
        assert rows[2][column] == straight[2][column], column
    # Trial 2 learned from trials 0 and 1: its error differs from trial 0's (a re-run from an
    # empty memory would repeat trial 0's figures).
    assert float(rows[2]["rms_tangential_error_mm"]) != pytest.approx(
        float(rows[0]["rms_tangential_error_mm"]), rel=1e-3
    )
