"""The tiny suite end to end in this process; resume after an interrupt redoes nothing finished."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ortho_gym.benchmark import BenchmarkOptions, load_suite, run_benchmark
from ortho_gym.benchmark import tasks as benchmark_tasks
from ortho_gym.benchmark.run import DONE_FILE
from ortho_gym.cli import main

from .conftest import REPS, numbers
from .suites import write_suite

#: Keys of the tiny suite's tasks.
TRAININGS = [f"train/PlanarCircle-v2/nominal/hybrid+sac/seed_{s}" for s in (0, 1)]
ANALYTIC = [f"eval/PlanarCircle-v2/nominal/{c}" for c in ("hybrid", "impedance")]
RESIDUAL = [f"eval/PlanarCircle-v2/nominal/hybrid+sac/seed_{s}" for s in (0, 1)]


def test_the_tiny_suite_writes_every_file(finished: Path) -> None:
    for key in (*TRAININGS, *ANALYTIC, *RESIDUAL):
        assert (finished / key / DONE_FILE).is_file(), key
    for key in TRAININGS:
        for name in ("config.json", "model.zip", "eval/evaluations.npz", "eval/metrics.json"):
            assert (finished / key / name).is_file(), (key, name)
        assert not (finished / key / "checkpoints").exists()  # stays with the task
        config = json.loads((finished / key / "config.json").read_text(encoding="utf-8"))
        assert config["timesteps_done"] == 150
        assert config["shaped_reward"] == {"scale": 0.01, "failure_penalty": 100.0}
        assert config["critic_warmup"] == 0
    for key in (*ANALYTIC, *RESIDUAL):
        for name in ("episodes.csv", "summary.json", "run.json"):
            assert (finished / key / name).is_file(), (key, name)
    for name in (
        "aggregate.json",
        "leaderboard.md",
        "suite.json",
        "plots/PlanarCircle-v2_nominal_intervals.png",
        "plots/performance_profiles.png",
    ):
        assert (finished / name).is_file(), name


def test_the_aggregate_maps_runs_to_training_seeds(finished: Path) -> None:
    result = numbers(finished)
    (task,) = result["per_task"]
    assert (task["env_id"], task["family"]) == ("OrthoGym/PlanarCircle-v2", "nominal")
    contenders = task["contenders"]
    assert set(contenders) == {"hybrid", "impedance", "hybrid+sac"}
    assert (contenders["hybrid+sac"]["runs"], contenders["hybrid+sac"]["episodes"]) == (2, 2)
    assert (contenders["hybrid"]["runs"], contenders["hybrid"]["episodes"]) == (1, 2)
    # the score is 1 − cost / C_max on every episode (C_max: 50 steps × (cap 10 + 0.01))
    bound = task["cost_bound"]
    assert bound == pytest.approx(500.5)
    for record in contenders.values():
        assert record["score"]["iqm"] == pytest.approx(1 - record["episode_cost"]["iqm"] / bound)
    assert set(task["probability_of_improvement"]["hybrid+sac"]) == {"hybrid", "impedance"}
    # impedance costs about 3.3x hybrid's on this task (measured 32.5 against 9.74)
    ratio = (
        contenders["impedance"]["episode_cost"]["iqm"] / contenders["hybrid"]["episode_cost"]["iqm"]
    )
    assert ratio == pytest.approx(3.3, abs=1.0)
    leaderboard = (finished / "leaderboard.md").read_text(encoding="utf-8")
    assert "## OrthoGym/PlanarCircle-v2 · nominal" in leaderboard
    assert "| hybrid+sac | residual | 2 × 2 |" in leaderboard


def test_the_trained_residual_is_not_the_base(finished: Path) -> None:
    """A residual that acts (critic_warmup 0): otherwise the comparisons prove nothing."""
    import csv

    costs = {}
    for key in (ANALYTIC[0], *RESIDUAL):
        with open(finished / key / "episodes.csv", encoding="utf-8") as handle:
            costs[key] = [float(r["episode_cost"]) for r in csv.DictReader(handle)]
    assert costs[RESIDUAL[0]] != costs[ANALYTIC[0]]
    assert costs[RESIDUAL[1]] != costs[ANALYTIC[0]]


def test_a_second_run_redoes_nothing(finished: Path, capsys: pytest.CaptureFixture[str]) -> None:
    suite = load_suite(finished.parent / "tiny.yml")
    before = numbers(finished)
    outcome = run_benchmark(suite, BenchmarkOptions(out_dir=finished, reps=REPS, plots=False))
    assert outcome.trained == () and outcome.evaluated == ()
    assert sorted(outcome.skipped) == sorted((*TRAININGS, *ANALYTIC, *RESIDUAL))
    assert numbers(finished) == before


def test_resume_after_an_interrupt_redoes_nothing_finished(
    finished: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    suite = load_suite(write_suite(tmp_path))
    out = tmp_path / "out"
    real = benchmark_tasks.run_evaluation_task
    calls: list[str] = []

    def interrupted(task: benchmark_tasks.EvaluationTask) -> benchmark_tasks.TaskResult:
        calls.append(task.key)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(benchmark_tasks, "run_evaluation_task", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_benchmark(suite, BenchmarkOptions(out_dir=out, reps=REPS, plots=False))
    monkeypatch.setattr(benchmark_tasks, "run_evaluation_task", real)
    # the trainings and one evaluation finished; the second evaluation was interrupted
    assert all((out / key / DONE_FILE).exists() for key in TRAININGS)
    assert (out / calls[0] / DONE_FILE).exists()
    assert not (out / calls[1] / DONE_FILE).exists()
    # a half-written training run (no marker) restarts from the start
    (out / TRAININGS[1] / DONE_FILE).unlink()
    outcome = run_benchmark(suite, BenchmarkOptions(out_dir=out, reps=REPS, plots=False))
    assert outcome.trained == (TRAININGS[1],)
    assert sorted(outcome.evaluated) == sorted(k for k in (*ANALYTIC, *RESIDUAL) if k != calls[0])
    assert calls[0] in outcome.skipped and TRAININGS[0] in outcome.skipped
    # the same numbers as the uninterrupted run
    assert numbers(out)["per_task"] == numbers(finished)["per_task"]


def test_a_directory_of_another_configuration_is_refused(
    finished: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = (finished.parent / "tiny.yml").read_text(encoding="utf-8")
    suite = write_suite(tmp_path, text.replace("timesteps: 150", "timesteps: 200"))
    status = main(["benchmark", "--suite", str(suite), "--out", str(finished)])
    err = capsys.readouterr().err
    assert status == 2
    assert "holds a finished task of another configuration (differing: " in err
    assert "timesteps" in err


def test_with_storage_an_interrupted_training_resumes_from_its_checkpoint(
    tmp_path: Path,
) -> None:
    """The working directory under the storage keeps the checkpoints: a rerun continues."""
    from dataclasses import replace

    from ortho_gym.benchmark.plan import cells, train_task

    suite = load_suite(write_suite(tmp_path), check_envs=False)
    (cell,) = cells(suite)
    storage = tmp_path / "storage"
    task = train_task(suite, cell, 0, str(storage))
    # a run stopped after its checkpoint at step 100 (checkpoint_freq 100) ...
    first = benchmark_tasks.run_training(replace(task, timesteps=100))
    assert first.info["resumed_from"] is None
    assert (storage / task.key / "checkpoints" / "rl_model_100_steps.zip").exists()
    # ... continues from it, and only the checkpoints stay in the storage
    second = benchmark_tasks.run_training(task)
    assert second.info["resumed_from"] == 100
    assert second.info["timesteps"] == 150
    assert not any(name.startswith(("checkpoints/", "tb/")) for name in second.files)
    # without storage nothing is kept: the same task starts from step 0
    scratch = benchmark_tasks.run_training(replace(task, storage=None))
    assert scratch.info["resumed_from"] is None
