"""Episode datasets survive a process killed while writing them (fault injection).

A run with ``--save-traces all`` is killed (SIGKILL in a forked child: no ``finally`` runs,
as with ``kill -9``) at a hook in the middle of writing episode 1: inside the HDF5 write, before
the temporary file is renamed into place, or after the dataset is in place but before its
row. The same command resumed must leave every episode's dataset present, readable and equal
bit for bit to an uninterrupted run's, no temporary file behind, and one row per episode.
A directory left by an older version (a row whose dataset is missing or unreadable) is
repaired the same way, and :func:`load_traces` names the episodes whose dataset is missing.
"""

from __future__ import annotations

import csv
import os
import signal
from pathlib import Path

import h5py
import numpy as np
import pytest

from ortho_gym.evaluation import (
    EvaluationConfig,
    RunOptions,
    datasets,
    load_traces,
    results,
    run_evaluation,
)
from ortho_gym.evaluation.datasets import DatasetMismatchError, dataset_path, read_dataset

ENV = "OrthoGym/PlanarCircle-v2"
EPISODES = 2
ENV_KWARGS = {"duration": 0.4, "scenario": "payload_random"}


def config() -> EvaluationConfig:
    return EvaluationConfig(
        env_ids=(ENV,), controllers=("hybrid",), episodes=EPISODES, env_kwargs=ENV_KWARGS
    )


def evaluate(out: Path):
    options = RunOptions(out_dir=out, plots=False, progress=False, save_traces="all")
    return run_evaluation(config(), options)


def die() -> None:
    os.kill(os.getpid(), signal.SIGKILL)  # as kill -9: no finally block, no cleanup runs


def install(hook: str) -> None:
    """Make this process kill itself at ``hook`` while episode 1's files are written.

    mid_write: at the third array of its HDF5 file (half the file written); before_rename:
    its file complete, not yet renamed into place; before_row: its row about to be written.
    """
    if hook == "mid_write":
        create_dataset, calls = h5py.Group.create_dataset, []

        def counting(self, name, *args, **kwargs):
            if "ep0001" in self.file.filename:
                calls.append(name)
                if len(calls) == 3:
                    die()
            return create_dataset(self, name, *args, **kwargs)

        h5py.Group.create_dataset = counting
    elif hook == "before_rename":
        publish = datasets.publish

        def publishing(tmp, path):
            if "ep0001" in Path(path).name:
                die()
            return publish(tmp, path)

        datasets.publish = publishing
    elif hook == "before_row":
        write = results.EpisodeWriter.write

        def writing(self, row):
            if int(row["episode"]) == 1:
                die()
            return write(self, row)

        results.EpisodeWriter.write = writing
    else:
        raise ValueError(f"unknown hook {hook!r}")


def killed_run(out: Path, hook: str) -> int:
    """The run of :func:`config` into ``out`` in a forked child killed at ``hook``: the signal
    that ended the child (its exit status, negated, when it ended otherwise)."""
    pid = os.fork()
    if pid == 0:  # the child: patches only its own copy of the modules, never returns
        try:
            install(hook)
            evaluate(out)
        finally:
            os._exit(70)  # the hook was never reached, or something raised first
    _, status = os.waitpid(pid, 0)
    return os.WTERMSIG(status) if os.WIFSIGNALED(status) else -os.WEXITSTATUS(status)


def raw_rows(out: Path) -> list[dict[str, str]]:
    with open(out / "episodes.csv", newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def temporary_files(out: Path) -> list[str]:
    return sorted(p.name for p in out.rglob("*.tmp"))


def assert_same_dataset(path: Path, reference: Path) -> None:
    """The attributes and every array of two dataset files are equal, bit for bit."""
    got, want = read_dataset(path), read_dataset(reference)
    assert (got.env_id, got.controller, got.episode, got.seed, got.trial) == (
        want.env_id,
        want.controller,
        want.episode,
        want.seed,
        want.trial,
    )
    assert got.plant == want.plant and got.metrics == want.metrics
    assert set(got.arrays) == set(want.arrays)
    for name, values in want.arrays.items():
        np.testing.assert_array_equal(got.arrays[name], values, err_msg=name)


@pytest.fixture(scope="module")
def straight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted run."""
    out = tmp_path_factory.mktemp("straight")
    outcome = evaluate(out)
    assert (outcome.ran, outcome.errors) == (EPISODES, ())
    return out


def assert_complete(out: Path, straight: Path) -> None:
    """One row per episode, every dataset equal to the uninterrupted run's, no temp file."""
    rows = raw_rows(out)
    assert sorted(int(r["episode"]) for r in rows) == list(range(EPISODES))
    assert temporary_files(out) == []
    for episode in range(EPISODES):
        path = dataset_path(out, ENV, "hybrid", episode)
        assert path.is_file(), f"episode {episode}'s dataset is missing"
        assert_same_dataset(path, dataset_path(straight, ENV, "hybrid", episode))
    assert [d.episode for d in load_traces(out)] == list(range(EPISODES))


@pytest.mark.parametrize("hook", ["mid_write", "before_rename", "before_row"])
def test_a_run_killed_while_writing_a_dataset_resumes_to_every_dataset(
    tmp_path: Path, straight: Path, hook: str
) -> None:
    out = tmp_path / "out"
    assert killed_run(out, hook) == signal.SIGKILL
    # What the kill left: episode 0 whole; episode 1 without a row (its dataset is written
    # and in place before its row), so the resume runs it again.
    assert [int(r["episode"]) for r in raw_rows(out)] == [0]
    assert dataset_path(out, ENV, "hybrid", 0).is_file()
    if hook != "before_row":
        assert temporary_files(out)  # the kill left the half-written file
    outcome = evaluate(out)
    assert (outcome.resumed, outcome.ran, outcome.skipped, outcome.errors) == (True, 1, 1, ())
    if hook != "before_row":
        assert outcome.notes[0].startswith("removed 1 temporary file(s) left by an interrupted")
    assert_complete(out, straight)


def test_a_row_whose_dataset_is_missing_or_unreadable_is_redone(
    tmp_path: Path, straight: Path
) -> None:
    """What an older version left after a kill: rows whose datasets never arrived."""
    out = tmp_path / "out"
    evaluate(out)
    rows = raw_rows(out)
    missing = dataset_path(out, ENV, "hybrid", 0)
    missing.unlink()
    stale = missing.parent / f".{missing.name}.k3x_9q0z.tmp"
    stale.write_bytes(b"\x89HDF\r\n\x1a\n half a file")
    truncated = dataset_path(out, ENV, "hybrid", 1)
    truncated.write_bytes(truncated.read_bytes()[:500])
    with pytest.raises(DatasetMismatchError, match=r"hybrid episode 0") as error:
        load_traces(out)
    assert "ep0000.h5" in str(error.value)
    outcome = evaluate(out)
    assert (outcome.ran, outcome.skipped, outcome.errors) == (0, EPISODES, ())
    assert outcome.backfilled == EPISODES
    assert raw_rows(out) == rows  # the rows are kept as they were, none written twice
    assert_complete(out, straight)


def test_load_traces_names_the_datasets_that_do_not_match_the_rows(
    tmp_path: Path, straight: Path
) -> None:
    out = tmp_path / "out"
    evaluate(out)
    dataset_path(out, ENV, "hybrid", 1).unlink()
    with pytest.raises(DatasetMismatchError, match=r"no dataset for 1 of 2 rows") as error:
        load_traces(out)
    assert f"{ENV} hybrid episode 1" in str(error.value)
    assert "resume the run with --save-traces all" in str(error.value)
    with pytest.warns(UserWarning, match=r"hybrid episode 1"):
        partial = load_traces(out, missing="warn")
    assert [d.episode for d in partial] == [0]
    # A dataset whose row is missing (a run killed between the two): named too.
    csv_path = out / "episodes.csv"
    lines = csv_path.read_text(encoding="utf-8").splitlines(keepends=True)
    csv_path.write_text("".join(lines[:1]), encoding="utf-8")
    with pytest.raises(DatasetMismatchError, match=r"no row for 1 dataset"):
        load_traces(out)
    assert [d.episode for d in load_traces(out / "traces")] == [0]  # no run to check against
