"""Resuming an evaluation: the raw ``episodes.csv`` and the outcome's ran/skipped counts.

``read_episodes`` keeps the first of duplicate rows, so these tests read the file with the
``csv`` module: a resume that runs finished episodes again writes more rows than there are
episodes, which only the raw file shows.
"""

from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path
from typing import ClassVar

import pytest

from ortho_gym.evaluation import EvaluationConfig, RunOptions, plan_jobs, run_evaluation, workers
from ortho_gym.evaluation import run as run_module
from ortho_gym.evaluation.results import trace_path

ENV = "OrthoGym/PlanarCircle-v2"
SEED = 1  # episodes of seeds 1 … 3 keep contact under hybrid and ilc


def config(
    episodes: int, trials: int | None = None, controllers=("hybrid",), env_ids=(ENV,)
) -> EvaluationConfig:
    return EvaluationConfig(
        env_ids=tuple(env_ids),
        controllers=tuple(controllers),
        episodes=episodes,
        seed=SEED,
        trials=trials,
        env_kwargs={"duration": 1.0},
    )


def run(out: Path, cfg: EvaluationConfig, progress: bool = False):
    return run_evaluation(cfg, RunOptions(out_dir=out, plots=False, progress=progress))


def traces(out: Path) -> dict[str, int]:
    """Trace file name → modification time (ns), every env."""
    return {p.name: p.stat().st_mtime_ns for p in sorted((out / "traces").rglob("*.npz"))}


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


def test_seeds_and_recorded_traces_of_a_resumed_learning_run(tmp_path) -> None:
    """Episode i runs reset(seed=seed + i); traces: the first episode of each controller and
    the last trial of a learning one, recorded once (a resume records only its new ones)."""
    cfg = config(episodes=2, trials=2, controllers=("hybrid", "ilc"))
    run(tmp_path, cfg)
    rows = raw_rows(tmp_path)
    assert sorted((r["controller"], int(r["episode"]), int(r["seed"])) for r in rows) == [
        ("hybrid", 0, SEED),
        ("hybrid", 1, SEED + 1),
        ("ilc", 0, SEED),
        ("ilc", 1, SEED + 1),
    ]
    first = traces(tmp_path)
    assert sorted(first) == ["hybrid_ep0000.npz", "ilc_ep0000.npz", "ilc_ep0001.npz"]
    run(tmp_path, config(episodes=3, trials=3, controllers=("hybrid", "ilc")))
    second = traces(tmp_path)
    assert sorted(second) == sorted([*first, "ilc_ep0002.npz"])  # not hybrid_ep0002
    assert all(second[name] == mtime for name, mtime in first.items())  # not written again
    rows = raw_rows(tmp_path)
    assert all(int(r["seed"]) == SEED + int(r["episode"]) for r in rows)
    assert trace_path(tmp_path, ENV, "ilc", 2).exists()


def test_ran_and_skipped_count_every_env(tmp_path) -> None:
    envs = (ENV, "OrthoGym/PolishPlane-v2")
    first = run(tmp_path, config(episodes=1, env_ids=envs))
    assert (first.ran, first.skipped) == (2, 0)
    second = run(tmp_path, config(episodes=2, env_ids=envs))
    assert (second.ran, second.skipped) == (2, 2)
    assert isinstance(second.skipped, int)
    rows = raw_rows(tmp_path)
    assert len(rows) == 4
    assert_no_duplicates(rows)


class _RecordingBar:
    """Stands in for tqdm: records how it was made and every update."""

    made: ClassVar[list[dict]] = []
    updates: ClassVar[list[int]] = []

    def __init__(self, **kwargs) -> None:
        type(self).made.append(kwargs)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def update(self, n: int) -> None:
        type(self).updates.append(n)

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        pass

    @staticmethod
    def write(text: str) -> None:
        print(text)


def test_progress_counts_every_episode_replays_included(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(run_module, "tqdm", _RecordingBar)
    _RecordingBar.made, _RecordingBar.updates = [], []
    run(tmp_path, config(episodes=1, trials=2, controllers=("ilc",)), progress=True)
    run(tmp_path, config(episodes=1, trials=3, controllers=("ilc",)), progress=False)
    assert [m["total"] for m in _RecordingBar.made] == [2, 3]  # 2 trials, then 2 replays + 1
    assert [m["disable"] for m in _RecordingBar.made] == [None, True]
    assert _RecordingBar.updates == [1] * 5


def test_an_error_in_a_job_is_reported_with_its_last_traceback_line(
    tmp_path, monkeypatch, capsys
) -> None:
    def failing(env, job, spec, first):
        raise RuntimeError("the arm fell off")

    monkeypatch.setattr(workers, "run_one", failing)
    outcome = run(tmp_path, config(episodes=1))
    assert len(outcome.errors) == 1 and "RuntimeError: the arm fell off" in outcome.errors[0]
    assert outcome.errors[0].startswith(f"{ENV} / hybrid raised:\n")
    printed = capsys.readouterr().out
    assert f"error: {ENV} / hybrid raised RuntimeError: the arm fell off" in printed


def test_plan_jobs_runs_finished_episodes_again_only_for_their_files() -> None:
    """A finished episode named in redo_datasets/redo_traces runs again as a replay (no row)
    keeping only what is named; a learning contender replays up to its last such trial."""
    cfg = config(episodes=3, trials=3, controllers=("hybrid", "ilc"))
    done = {(ENV, label, i) for label in ("hybrid", "ilc") for i in range(3)}
    assert plan_jobs(cfg, done, "all") == []
    jobs = plan_jobs(
        cfg, done, "first", redo_datasets={(ENV, "hybrid", 1), (ENV, "ilc", 1)},
        redo_traces={(ENV, "hybrid", 2)},
    )  # fmt: skip
    specs = {(j.label, s.episode): s for j in jobs for s in j.episodes}
    assert sorted(specs) == [("hybrid", 1), ("hybrid", 2), ("ilc", 0), ("ilc", 1)]
    assert all(s.replay and not s.video for s in specs.values())
    assert [(k, s.record, s.dataset) for k, s in sorted(specs.items())] == [
        (("hybrid", 1), False, True),
        (("hybrid", 2), True, False),
        (("ilc", 0), False, False),  # replayed for the memory only
        (("ilc", 1), False, True),
    ]
    (ilc,) = [j for j in jobs if j.label == "ilc"]
    assert [s.episode for s in ilc.episodes] == [0, 1]  # one job, in order
    # A missing episode besides: it runs as before, with its row and files.
    jobs = plan_jobs(cfg, done - {(ENV, "hybrid", 0)}, "all", redo_traces={(ENV, "hybrid", 2)})
    specs = {(j.label, s.episode): s for j in jobs for s in j.episodes}
    assert (specs["hybrid", 0].replay, specs["hybrid", 0].record, specs["hybrid", 0].dataset) == (
        False,
        True,
        True,
    )
    assert (specs["hybrid", 2].replay, specs["hybrid", 2].dataset) == (True, False)
