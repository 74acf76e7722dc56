"""One protocol for every contender: test episode i has the same plant and start state for
an analytic controller, a learning one (its memory learned on training seeds, evaluated
frozen) and a residual; the learned memory does not learn on the test episodes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ortho_gym.benchmark import BenchmarkOptions, load_suite, run_benchmark
from ortho_gym.benchmark import tasks as benchmark_tasks
from ortho_gym.benchmark.plan import learner_runs, memory_task
from ortho_gym.benchmark.tasks import MEMORY_FILE, MemoryFiles, learning_seeds
from ortho_gym.envs.contact_env import ContactEnv
from ortho_gym.evaluation.results import read_episodes

from .conftest import REPS, numbers
from .suites import PROTOCOL_SUITE, write_suite

#: What a reset records: (controller, seed, q₀, info["plant"]).
Reset = tuple[str, int | None, np.ndarray, dict[str, Any]]


@pytest.fixture(scope="module")
def protocol_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Reset]]:
    """The protocol suite run once in this process, every env reset recorded."""
    root = tmp_path_factory.mktemp("protocol")
    suite = load_suite(write_suite(root, PROTOCOL_SUITE, "protocol.yml"))
    resets: list[Reset] = []
    real = ContactEnv.reset

    def recording(self: ContactEnv, *, seed: int | None = None, options: Any = None) -> Any:
        obs, info = real(self, seed=seed, options=options)
        q0 = self.world.joint_state()[0].copy()
        resets.append((self.controller_name, seed, q0, dict(info.get("plant", {}))))
        return obs, info

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(ContactEnv, "reset", recording)
        run_benchmark(suite, BenchmarkOptions(out_dir=root / "out", reps=REPS, plots=False))
    return root / "out", resets


def test_every_kind_meets_the_same_plant_and_start_on_each_test_episode(
    protocol_run: tuple[Path, list[Reset]],
) -> None:
    out, resets = protocol_run
    suite = load_suite(out.parent / "protocol.yml", check_envs=False)
    for seed in suite.test_seeds():
        at = [r for r in resets if r[1] == seed]
        # hybrid (analytic), hybrid (the residual's base), ilc (frozen memory)
        assert sorted(r[0] for r in at) == ["hybrid", "hybrid", "ilc"], seed
        controller, _, q0, plant = at[0]
        assert plant and "lateral_friction" in plant  # a randomized plant: drawn per seed
        for other, _, q, p in at[1:]:
            assert p == plant, (seed, controller, other)
            assert np.array_equal(q, q0), (seed, controller, other, q - q0)
        # a random start, not the reference's q(0) that ilc's env default gives
        assert not np.array_equal(q0, suite_start(out))
    # and the plants differ between test episodes (the comparison is not vacuous)
    plants = {json.dumps(r[3], sort_keys=True) for r in resets if r[1] in suite.test_seeds()}
    assert len(plants) == suite.test_episodes


def suite_start(out: Path) -> np.ndarray:
    """The reference's q(0) of the protocol suite's env (ilc's start without randomize)."""
    import gymnasium as gym

    env = gym.make("OrthoGym/PlanarCircle-v2", controller="ilc", duration=1.0)
    try:
        return np.asarray(env.unwrapped.reference.q[0]).copy()
    finally:
        env.close()


def test_the_learning_controller_trains_on_training_seeds_only(
    protocol_run: tuple[Path, list[Reset]],
) -> None:
    out, resets = protocol_run
    suite = load_suite(out.parent / "protocol.yml", check_envs=False)
    (run,) = learner_runs(suite)
    expected = learning_seeds(0, suite.learning_trials)
    assert [r[1] for r in resets if r[0] == "ilc" and r[1] not in suite.test_seeds()] == expected
    assert all(s < 1_000_000 for s in expected)  # the training range
    trials = (out / run.train_key(0) / "trials.csv").read_text(encoding="utf-8").splitlines()
    assert len(trials) == 1 + suite.learning_trials
    # the frozen memory has learned: its trial count is the training budget
    rows = read_episodes(out / run.eval_key(0) / "episodes.csv")
    assert [r["trial"] for r in rows] == [suite.learning_trials] * suite.test_episodes
    result = numbers(out)
    (task,) = result["per_task"]
    ilc = task["contenders"]["ilc"]
    assert (ilc["kind"], ilc["runs"], ilc["episodes"]) == ("learning", 1, suite.test_episodes)
    assert result["learning_trials"] == suite.learning_trials
    assert "ilc" in task["probability_of_improvement"]["hybrid+sac"]


def test_the_frozen_memory_does_not_learn_on_the_test_episodes(
    protocol_run: tuple[Path, list[Reset]],
) -> None:
    """Episode 1 alone gives the row episode 1 gave after episode 0: nothing carried over."""
    out, _ = protocol_run
    suite = load_suite(out.parent / "protocol.yml", check_envs=False)
    (run,) = learner_runs(suite)
    data = (out / run.train_key(0) / MEMORY_FILE).read_bytes()
    task = memory_task(suite, run, 0, MemoryFiles("ilc", "ilc", data))
    both = read_episodes(out / run.eval_key(0) / "episodes.csv")
    from dataclasses import replace

    alone = benchmark_tasks.run_task(replace(task, seed=task.seed + 1, episodes=1))
    path = out.parent / "alone.csv"
    path.write_bytes(alone.files["episodes.csv"])
    (row,) = read_episodes(path)
    assert row["seed"] == both[1]["seed"]
    assert row["episode_cost"] == both[1]["episode_cost"]
    assert row["rms_tangential_error_mm"] == both[1]["rms_tangential_error_mm"]


def test_a_learning_controller_is_refused_as_a_residual_base(tmp_path: Path) -> None:
    """A residual on ilc would learn on the test episodes: refused when the suite loads."""
    from ortho_gym.benchmark import SuiteError

    text = PROTOCOL_SUITE.replace("base_controllers: [hybrid]", "base_controllers: [ilc]")
    with pytest.raises(SuiteError, match=r"base_controllers\[0\]: 'ilc' learns across episodes"):
        load_suite(write_suite(tmp_path, text), check_envs=False)
