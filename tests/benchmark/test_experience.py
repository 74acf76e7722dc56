"""The learning-across-episodes figure (ortho_gym.experience) on a tiny training run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ortho_gym import experience

ENV = "OrthoGym/PlanarCircle-v2"


def _fake_run(directory: Path) -> Path:
    """A training run's config.json and validation curve, as ``ortho-gym train`` writes them."""
    run = directory / "run"
    (run / "eval").mkdir(parents=True)
    config = {
        "env_id": ENV,
        "controller": "hybrid",
        "env_kwargs": {"duration": 0.5, "scenario": "payload"},
        "policy_name": "hybrid+residual",
    }
    (run / "config.json").write_text(json.dumps(config))
    rows = [
        {
            "timesteps": t,
            "episode_cost": 1.0,
            "rms_tangential_error_mm": e,
            "rms_force_error_N": f,
            "contact_ratio": 1.0,
            "failures": 0,
        }
        for t, e, f in ((0, 2.0, 0.5), (50, 1.0, 0.25), (100, 0.5, 0.2))
    ]
    (run / "eval" / "metrics.json").write_text(json.dumps(rows))
    return run


def test_residual_curve_counts_episodes_of_experience(tmp_path: Path) -> None:
    run = _fake_run(tmp_path)
    task = experience.task_of_run(run)
    assert task.env_kwargs == {"duration": 0.5, "scenario": "payload"}
    assert task.steps_per_episode == 25  # 0.5 s at the default 50 Hz policy rate
    curve = experience.residual_curve(run, task.steps_per_episode)
    assert [p.episodes for p in curve] == [0.0, 2.0, 4.0]
    assert [p.rms_force_error_N for p in curve] == [0.5, 0.25, 0.2]


def test_ilc_trials_start_from_an_empty_memory_and_improve(tmp_path: Path) -> None:
    task = experience.task_of_run(_fake_run(tmp_path))
    first = experience.learner_curve(task, "ilc", 3)
    again = experience.learner_curve(task, "ilc", 3)
    assert [p.episodes for p in first] == [0.0, 1.0, 2.0]
    assert first == again  # deterministic: same plant, same empty memory
    assert first[-1].rms_tangential_error_mm < first[0].rms_tangential_error_mm


def test_main_writes_the_figure_and_the_table(tmp_path: Path, capsys) -> None:
    run = _fake_run(tmp_path)
    out = tmp_path / "fig" / "experience.png"
    table = tmp_path / "experience.md"
    experience.main(
        [
            "--residual-run",
            str(run),
            "--trials",
            "2",
            "--episodes",
            "2",
            "--learners",
            "ilc",
            "--bands",
            "hybrid",
            "--out",
            str(out),
            "--table",
            str(table),
        ]
    )
    assert out.stat().st_size > 10_000
    text = table.read_text()
    assert "| ilc | 1 |" in text and "| hybrid |" in text and "(validation)" in text
    assert text in capsys.readouterr().out


def test_main_refuses_zero_trials(tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as exc:
        experience.main(
            [
                "--residual-run",
                str(_fake_run(tmp_path)),
                "--trials",
                "0",
                "--out",
                str(tmp_path / "x.png"),
            ]
        )
    assert exc.value.code == 2
