"""Resuming with more traces asked for, and resuming over a broken trace file.

* ``--save-traces all`` given to the resume of a run made with ``first`` (or ``none``) asks
  for every episode's dataset: the finished episodes are run again for their datasets
  (their rows are kept, none written twice), so the run ends with a dataset per row, each
  equal bit for bit to an uninterrupted ``all`` run's; the count is reported.
* A plot trace (``.npz``) cut short (a disk full, a copy interrupted) is named on resume and
  that episode's trace is made again, instead of every later resume crashing with
  ``BadZipFile``; the plots never crash on one (they skip it with a warning naming it).
"""

from __future__ import annotations

import csv
import warnings
from pathlib import Path

import numpy as np
import pytest

from ortho_gym.cli import main
from ortho_gym.evaluation import load_traces, read_trace
from ortho_gym.evaluation.datasets import dataset_path
from ortho_gym.evaluation.results import TRACE_ARRAYS, read_traces, trace_path

ENV = "OrthoGym/PlanarCircle-v2"
SEED = 1


def evaluate(out: Path, *extra: str, controllers: str = "hybrid") -> int:
    args = ["evaluate", "--env", ENV, "--controllers", controllers, "--seed", str(SEED)]
    return main([*args, "--out", str(out), *extra, "duration=0.4"])


def raw_rows(out: Path) -> list[dict[str, str]]:
    with open(out / "episodes.csv", newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def assert_same_datasets(out: Path, reference: Path) -> None:
    got, want = load_traces(out), load_traces(reference)
    assert [(d.controller, d.episode) for d in got] == [(d.controller, d.episode) for d in want]
    for a, b in zip(got, want, strict=True):
        assert (a.seed, a.trial, a.plant, a.metrics) == (b.seed, b.trial, b.plant, b.metrics)
        assert set(a.arrays) == set(b.arrays)
        for name in b.arrays:
            np.testing.assert_array_equal(a.arrays[name], b.arrays[name], err_msg=name)


@pytest.mark.parametrize("first", ["first", "none"])
def test_save_traces_all_on_a_resume_backfills_the_finished_episodes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], first: str
) -> None:
    out, straight = tmp_path / "resumed", tmp_path / "straight"
    assert evaluate(out, "--episodes", "2", "--no-plots", "--save-traces", first) == 0
    rows = raw_rows(out)
    capsys.readouterr()
    assert evaluate(out, "--episodes", "3", "--no-plots", "--save-traces", "all") == 0
    printed = capsys.readouterr().out
    assert "2 finished episode(s) run again for their datasets" in printed
    assert raw_rows(out)[:2] == rows and len(raw_rows(out)) == 3  # rows kept, not rewritten
    assert evaluate(straight, "--episodes", "3", "--no-plots", "--save-traces", "all") == 0
    assert_same_datasets(out, straight)
    # A resume with nothing missing runs nothing again.
    stamps = [dataset_path(out, ENV, "hybrid", i).stat().st_mtime_ns for i in range(3)]
    capsys.readouterr()
    assert evaluate(out, "--episodes", "3", "--no-plots", "--save-traces", "all") == 0
    assert "run again" not in capsys.readouterr().out
    assert [dataset_path(out, ENV, "hybrid", i).stat().st_mtime_ns for i in range(3)] == stamps


def test_a_learning_contender_backfills_its_datasets_while_replaying(tmp_path: Path) -> None:
    """ilc's finished trials are replayed on a resume anyway; they now keep their datasets."""
    out, straight = tmp_path / "resumed", tmp_path / "straight"
    assert evaluate(out, "--episodes", "1", "--trials", "2", "--no-plots", controllers="ilc") == 0
    extra = ("--episodes", "1", "--trials", "3", "--no-plots", "--save-traces", "all")
    assert evaluate(out, *extra, controllers="ilc") == 0
    assert evaluate(straight, *extra, controllers="ilc") == 0
    assert [d.trial for d in load_traces(out)] == [0, 1, 2]
    assert_same_datasets(out, straight)


def test_datasets_of_the_other_rate_are_made_again_at_the_rate_asked(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, straight = tmp_path / "resumed", tmp_path / "straight"
    step = ("--episodes", "1", "--no-plots", "--save-traces", "all")
    assert evaluate(out, *step) == 0
    assert evaluate(out, *step, "--trace-rate", "tick") == 0
    err = capsys.readouterr().err
    assert f"{dataset_path(out, ENV, 'hybrid', 0)} is at the step rate, 'tick' asked" in err
    assert evaluate(straight, *step, "--trace-rate", "tick") == 0
    assert_same_datasets(out, straight)


def _truncate(path: Path) -> bytes:
    whole = path.read_bytes()
    path.write_bytes(whole[: len(whole) // 2])
    return whole


def test_a_truncated_trace_is_named_and_made_again_on_resume(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert evaluate(tmp_path, "--episodes", "1", "--no-plots") == 0
    path = trace_path(tmp_path, ENV, "hybrid", 0)
    whole = read_trace(path)
    _truncate(path)
    capsys.readouterr()
    assert evaluate(tmp_path, "--episodes", "1") == 0  # with plots: they read every trace
    captured = capsys.readouterr()
    assert f"{path} is unreadable" in captured.err and "made again" in captured.err
    again = read_trace(path)
    for name in TRACE_ARRAYS:
        np.testing.assert_array_equal(getattr(again, name), getattr(whole, name), err_msg=name)
    assert (tmp_path / "PlanarCircle-v2_force.png").stat().st_size > 10_000
    assert len(raw_rows(tmp_path)) == 1


def test_the_plots_skip_a_broken_trace_with_a_warning_naming_it(tmp_path: Path) -> None:
    assert evaluate(tmp_path, "--episodes", "1", "--no-plots") == 0
    path = trace_path(tmp_path, ENV, "hybrid", 0)
    _truncate(path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert read_traces(tmp_path, ENV) == []
    assert any(str(path) in str(w.message) for w in caught)
