"""``ortho-gym list`` and ``ortho-gym evaluate``: files, resuming, errors, learning trials."""

from __future__ import annotations

import contextlib
import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

import ortho_gym
from ortho_gym.baselines import registry
from ortho_gym.baselines.hybrid import HybridConfig, HybridController
from ortho_gym.baselines.registry import ControllerEntry, controller_names
from ortho_gym.cli import main
from ortho_gym.cli.common import parse_overrides, split_names
from ortho_gym.envs.contact_env import ContactEnv
from ortho_gym.evaluation.plots import principal_axes
from ortho_gym.evaluation.results import CSV_COLUMNS, read_episodes

ENV = "OrthoGym/PlanarCircle-v2"
SEED = 1  # episodes of seeds 1 and 2 keep contact under hybrid
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def evaluate(out: Path, *extra: str, controllers: str = "hybrid,feedforward") -> int:
    return main(
        [
            "evaluate",
            "--env",
            ENV,
            "--controllers",
            controllers,
            "--out",
            str(out),
            "--seed",
            str(SEED),
            *extra,
            "duration=1.0",
        ]
    )


def row_keys(out: Path) -> list[tuple[str, int]]:
    return sorted((r["controller"], r["episode"]) for r in read_episodes(out / "episodes.csv"))


@pytest.fixture(scope="module")
def full_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """One run with plots, 2 episodes of hybrid and feedforward: (out dir, its stdout)."""
    out = tmp_path_factory.mktemp("evaluate")
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        status = evaluate(out, "--episodes", "2")
    assert status == 0
    return out, stdout.getvalue()


# ---------------------------------------------------------------------------- list
def test_list_prints_env_ids_and_controllers(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for env_id in ortho_gym.ENV_IDS:
        assert env_id in out
    for name in controller_names():
        entry = registry.controller_entry(name)
        line = next(line for line in out.splitlines() if line.split()[:1] == [name])
        assert entry.family in line and entry.description in line


# ---------------------------------------------------------------------------- files
def test_episodes_csv_has_one_row_per_episode_and_controller(full_run) -> None:
    out, _ = full_run
    with open(out / "episodes.csv", newline="") as handle:
        reader = csv.DictReader(handle)
        assert tuple(reader.fieldnames or ()) == CSV_COLUMNS
        raw = list(reader)
    assert len(raw) == 4
    rows = read_episodes(out / "episodes.csv")
    assert row_keys(out) == [("feedforward", 0), ("feedforward", 1), ("hybrid", 0), ("hybrid", 1)]
    for row in rows:
        assert row["env_id"] == ENV
        assert row["seed"] == SEED + row["episode"]
        assert row["trial"] == 0
        assert row["wall_time_s"] > 0
    hybrid = [r for r in rows if r["controller"] == "hybrid"]
    assert all(r["failure"] is None and r["duration_s"] == pytest.approx(1.0) for r in hybrid)


def test_summary_json_has_statistics_per_env_and_controller(full_run) -> None:
    out, _ = full_run
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"] == {
        "seed": SEED,
        "env_kwargs": {"duration": 1.0},
        "controller_params": {},
    }
    entry = summary["envs"][ENV]["hybrid"]
    assert entry["n"] == 2 and entry["failures"] == 0
    stat = entry["metrics"]["rms_tangential_error_mm"]
    assert set(stat) == {"mean", "std", "ci95", "n"}
    assert stat["ci95"][0] <= stat["mean"] <= stat["ci95"][1]
    assert set(summary["envs"][ENV]) == {"hybrid", "feedforward"}
    run = json.loads((out / "run.json").read_text())
    assert run["identity"] == summary["config"]


def test_plots_are_non_empty_pngs(full_run) -> None:
    out, _ = full_run
    names = {p.name for p in out.glob("*.png")}
    assert names == {
        f"PlanarCircle-v2_{kind}.png" for kind in ("force", "tangential_error", "path", "metrics")
    }  # no learning controller, no learning curve
    for name in names:
        data = (out / name).read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000
    traces = sorted(p.name for p in (out / "traces" / "PlanarCircle-v2").glob("*.npz"))
    assert traces == ["feedforward_ep0000.npz", "hybrid_ep0000.npz"]


def test_table_is_printed(full_run) -> None:
    _, stdout = full_run
    assert "rms e_t (mm)" in stdout and "rms Δf (N)" in stdout and "failures" in stdout
    assert any(line.strip().startswith("hybrid") for line in stdout.splitlines())


# ---------------------------------------------------------------------------- resuming
def test_more_episodes_into_the_same_dir_keep_the_first(tmp_path) -> None:
    assert evaluate(tmp_path, "--episodes", "1", "--no-plots") == 0
    first = read_episodes(tmp_path / "episodes.csv")
    assert evaluate(tmp_path, "--episodes", "2", "--no-plots") == 0
    rows = read_episodes(tmp_path / "episodes.csv")
    assert rows[: len(first)] == first  # same rows, same wall times: not run again
    assert row_keys(tmp_path) == [
        ("feedforward", 0),
        ("feedforward", 1),
        ("hybrid", 0),
        ("hybrid", 1),
    ]


def test_an_interrupted_run_keeps_its_episodes_and_continues(tmp_path, monkeypatch) -> None:
    original_reset, original_step = ContactEnv.reset, ContactEnv.step
    count = {"resets": 0, "steps": 0}

    def counting_reset(self, **kwargs):
        count["resets"] += 1
        count["steps"] = 0
        return original_reset(self, **kwargs)

    def interrupting_step(self, action):
        count["steps"] += 1
        if count["resets"] == 2 and count["steps"] == 10:  # Ctrl-C in the second episode
            raise KeyboardInterrupt
        return original_step(self, action)

    monkeypatch.setattr(ContactEnv, "reset", counting_reset)
    monkeypatch.setattr(ContactEnv, "step", interrupting_step)
    status = evaluate(tmp_path, "--episodes", "2", "--no-plots", controllers="hybrid")
    assert status == 130
    kept = read_episodes(tmp_path / "episodes.csv")
    assert [(r["controller"], r["episode"]) for r in kept] == [("hybrid", 0)]
    monkeypatch.setattr(ContactEnv, "step", original_step)
    assert evaluate(tmp_path, "--episodes", "2", "--no-plots", controllers="hybrid") == 0
    rows = read_episodes(tmp_path / "episodes.csv")
    assert rows[0] == kept[0]
    assert [(r["controller"], r["episode"]) for r in rows] == [("hybrid", 0), ("hybrid", 1)]


def test_another_configuration_in_the_same_dir_needs_overwrite(tmp_path, capsys) -> None:
    assert evaluate(tmp_path, "--episodes", "1", "--no-plots", controllers="feedforward") == 0
    status = main(
        [
            "evaluate",
            "--env",
            ENV,
            "--controllers",
            "feedforward",
            "--out",
            str(tmp_path),
            "--episodes",
            "1",
            "--no-plots",
            "duration=0.8",
        ]
    )
    assert status == 2
    assert "different configuration" in capsys.readouterr().err
    status = main(
        [
            "evaluate",
            "--env",
            ENV,
            "--controllers",
            "feedforward",
            "--out",
            str(tmp_path),
            "--episodes",
            "1",
            "--no-plots",
            "--overwrite",
            "duration=0.8",
        ]
    )
    assert status == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["config"]["env_kwargs"] == {"duration": 0.8}


# ---------------------------------------------------------------------------- bad input
def test_bad_controller_name_lists_the_valid_ones(tmp_path, capsys) -> None:
    assert evaluate(tmp_path, controllers="hybrid,hybird") == 2
    err = capsys.readouterr().err
    assert "unknown controller 'hybird'" in err
    assert all(name in err for name in controller_names())
    assert not (tmp_path / "episodes.csv").exists()


def test_bad_env_id_lists_the_valid_ones(tmp_path, capsys) -> None:
    status = main(
        ["evaluate", "--env", "OrthoGym/Nope-v0", "--controllers", "hybrid", "--out", str(tmp_path)]
    )
    assert status == 2
    err = capsys.readouterr().err
    assert "OrthoGym/Nope-v0" in err and all(e in err for e in ortho_gym.ENV_IDS)


def test_bad_env_argument_and_json_are_usage_errors(tmp_path, capsys) -> None:
    assert evaluate(tmp_path, "durration=2") == 2
    assert "durration" in capsys.readouterr().err
    assert evaluate(tmp_path, "--env-kwargs", "{not json") == 2
    assert "--env-kwargs" in capsys.readouterr().err
    assert evaluate(tmp_path, "--controller-params", '{"hybrid": {"nope": 1}}') == 2
    assert "nope" in capsys.readouterr().err


def test_argument_parsing_helpers() -> None:
    assert split_names(["hybrid,ilc", "none", " ilc ,  feedforward"]) == [
        "hybrid",
        "ilc",
        "none",
        "feedforward",
    ]
    assert parse_overrides(
        ["duration=2.0", "surface=plane", "surface_tilt=[0.1, 0]", "randomize=false", "label=a=b"]
    ) == {
        "duration": 2.0,
        "surface": "plane",
        "surface_tilt": [0.1, 0],
        "randomize": False,
        "label": "a=b",
    }


def test_principal_axes_of_a_tilted_planar_path() -> None:
    t = np.linspace(0, 2 * np.pi, 50)
    plane = np.stack([3 * np.cos(t), np.sin(t), np.zeros_like(t)], axis=1)
    rotation = np.array([[1, 0, 0], [0, np.cos(0.7), -np.sin(0.7)], [0, np.sin(0.7), np.cos(0.7)]])
    centre, axes = principal_axes(plane @ rotation.T + 1.0)
    np.testing.assert_allclose(centre, 1.0, atol=0.1)
    normal = np.cross(axes[0], axes[1])
    np.testing.assert_allclose(abs(normal @ (rotation @ [0, 0, 1])), 1.0, atol=1e-9)


# ---------------------------------------------------------------------------- learning
class _CountingLearner(HybridController):
    """The hybrid controller that claims to learn (a LearningController): it counts trials."""

    name = "counting_learner"
    trials_seen = 0
    save_error = None

    @property
    def trial(self) -> int:
        return type(self).trials_seen

    def reset_learning(self) -> None:
        type(self).trials_seen = 0

    def end_episode(self) -> None:
        type(self).trials_seen += 1

    def save(self, path: object) -> None:
        raise NotImplementedError

    def load(self, path: object) -> None:
        raise NotImplementedError


def test_learning_controller_runs_trials_in_order_and_replays_on_resume(
    tmp_path, monkeypatch
) -> None:
    entry = ControllerEntry(
        "counting_learner",
        _CountingLearner,
        HybridConfig,
        "orthogonalization",
        "test learner",
        learns_across_episodes=True,
    )
    monkeypatch.setitem(registry._REGISTRY, entry.name, entry)
    status = evaluate(
        tmp_path, "--episodes", "1", "--trials", "3", controllers="hybrid,counting_learner"
    )
    assert status == 0
    rows = read_episodes(tmp_path / "episodes.csv")
    learner = [r for r in rows if r["controller"] == "counting_learner"]
    assert [(r["episode"], r["trial"]) for r in learner] == [(0, 0), (1, 1), (2, 2)]
    assert len([r for r in rows if r["controller"] == "hybrid"]) == 1  # --episodes for others
    assert (tmp_path / "PlanarCircle-v2_learning.png").read_bytes().startswith(PNG_MAGIC)
    traces = sorted(p.name for p in (tmp_path / "traces" / "PlanarCircle-v2").glob("*.npz"))
    assert traces == [
        "counting_learner_ep0000.npz",
        "counting_learner_ep0002.npz",
        "hybrid_ep0000.npz",
    ]
    # One more trial: the three finished ones are replayed to rebuild the memory first.
    status = evaluate(
        tmp_path,
        "--episodes",
        "1",
        "--trials",
        "4",
        "--no-plots",
        controllers="hybrid,counting_learner",
    )
    assert status == 0
    learner = [
        r for r in read_episodes(tmp_path / "episodes.csv") if r["controller"] == "counting_learner"
    ]
    assert [(r["episode"], r["trial"]) for r in learner] == [(0, 0), (1, 1), (2, 2), (3, 3)]
    assert _CountingLearner.trials_seen == 4


# ---------------------------------------------------------------------------- workers
def test_two_workers_give_the_rows_of_one(tmp_path, full_run) -> None:
    out, _ = full_run
    assert evaluate(tmp_path, "--episodes", "2", "--workers", "2", "--no-plots") == 0
    serial = {(r["controller"], r["episode"]): r for r in read_episodes(out / "episodes.csv")}
    parallel = {
        (r["controller"], r["episode"]): r for r in read_episodes(tmp_path / "episodes.csv")
    }
    assert set(serial) == set(parallel)
    for key, row in serial.items():
        for column in ("rms_tangential_error_mm", "rms_force_error_N", "failure"):
            assert parallel[key][column] == pytest.approx(row[column]), (key, column)
