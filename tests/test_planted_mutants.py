"""The three bugs that once passed the whole suite, planted again: the suite must see each.

Each mutant is planted by editing the source of one function (found with ``inspect``, so the
test follows the function if its module moves), compiling it in its module's namespace and
monkeypatching it in; the test that guards it must then fail. A mutant whose original text is
gone from the source fails here too: update the snippet together with the code.
"""

from __future__ import annotations

import importlib.util
import inspect
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from ortho_gym.baselines.ilc import LearningController
from ortho_gym.envs.metrics import EpisodeAccumulator
from ortho_gym.evaluation import run as evaluation_run


def _load(relative: str) -> ModuleType:
    """A test module of this suite, by path (the suite's folders are not packages)."""
    path = Path(__file__).parent / relative
    spec = importlib.util.spec_from_file_location(f"_planted_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


resume_tests = _load("evaluation/test_resume.py")
ilc_tests = _load("baselines/test_ilc.py")
metric_tests = _load("envs/test_metrics.py")


def planted(function: Callable[..., Any], original: str, mutant: str) -> Callable[..., Any]:
    """``function`` recompiled with ``original`` replaced by ``mutant`` in its source."""
    source = textwrap.dedent(inspect.getsource(function))
    assert source.count(original) == 1, f"{original!r} is no longer in {function.__qualname__}"
    namespace: dict[str, Any] = dict(function.__globals__)
    exec(compile(source.replace(original, mutant), inspect.getfile(function), "exec"), namespace)
    return namespace[function.__name__]


def test_resume_that_ignores_the_finished_rows_is_caught(tmp_path, monkeypatch) -> None:
    mutant = planted(
        evaluation_run._run_locked,
        "done = {row_key(r) for r in read_episodes(csv_path)}",
        "done = set()",
    )
    monkeypatch.setattr(evaluation_run, "_run_locked", mutant)
    with pytest.raises(AssertionError):
        resume_tests.test_resume_runs_only_the_missing_episodes(tmp_path / "a")
    with pytest.raises(AssertionError):
        resume_tests.test_learning_controller_resume_replays_the_finished_trials(tmp_path / "b")


def test_rms_without_its_square_root_is_caught(monkeypatch) -> None:
    mutant = planted(
        EpisodeAccumulator.metrics,
        "1e3 * math.sqrt(sums.tangential_sq / n)",
        "1e3 * (sums.tangential_sq / n)",
    )
    monkeypatch.setattr(EpisodeAccumulator, "metrics", mutant)
    with pytest.raises(AssertionError):
        metric_tests.test_metrics_over_the_settled_ticks_match_hand_computed_values()


def test_ilc_lead_shift_reversed_is_caught(monkeypatch) -> None:
    mutant = planted(
        LearningController._shifted,
        "shifted[: ticks - lead] = values[lead:ticks]\n"
        "    shifted[ticks - lead : ticks] = values[ticks - 1]",
        "shifted[lead:ticks] = values[: ticks - lead]\n    shifted[:lead] = values[0]",
    )
    monkeypatch.setattr(LearningController, "_shifted", mutant)
    with pytest.raises(AssertionError):
        ilc_tests.test_the_update_at_tick_t_uses_the_errors_recorded_at_t_plus_lead()
