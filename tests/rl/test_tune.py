"""``ortho-gym tune``: a tiny Optuna search (2 trials × 200 steps on PlanarCircle with SAC)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("optuna")
pytest.importorskip("stable_baselines3")

from ortho_gym.cli import main
from ortho_gym.rl import envs as rl_envs
from ortho_gym.rl.hyperparams import load_hyperparams
from ortho_gym.rl.tune import (
    PARAMS,
    TuneConfig,
    applicable,
    check_seed_ranges,
    segment_ends,
)

ENV = "OrthoGym/PlanarCircle-v2"
#: A small SAC: updates from step 50 on a tiny network.
TINY_SAC = """\
OrthoGym/PlanarCircle-v2:
  n_timesteps: 400
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 5000
  batch_size: 32
  gamma: 0.95
  learning_starts: 50
  policy_kwargs: "dict(net_arch=[16, 16])"
"""


def tune_args(out: Path, hyperparams: Path, trials: int, *extra: str) -> list[str]:
    return [
        "tune",
        "--env",
        ENV,
        "--hyperparams",
        str(hyperparams),
        "--trials",
        str(trials),
        "--timesteps",
        "200",
        "--report-every",
        "100",
        "--eval-episodes",
        "1",
        "--critic-warmup",
        "50",
        "--out",
        str(out),
        *extra,
        "duration=1.0",
    ]


@pytest.fixture(scope="module")
def tiny_hyperparams(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("hyperparams") / "tiny.yml"
    path.write_text(TINY_SAC, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory, tiny_hyperparams: Path) -> Path:
    """A 2-trial study, then a second call adding one trial to it."""
    out = tmp_path_factory.mktemp("tune") / "study"
    assert main(tune_args(out, tiny_hyperparams, 2)) == 0
    first = json.loads((out / "study.json").read_text(encoding="utf-8"))
    (out / "first_study.json").write_text(json.dumps(first), encoding="utf-8")
    assert main(tune_args(out, tiny_hyperparams, 1)) == 0
    return out


def test_tune_writes_the_study_and_best_file(study: Path) -> None:
    record = json.loads((study / "study.json").read_text(encoding="utf-8"))
    assert record["study_name"] == "PlanarCircle-v2_hybrid_sac"
    assert record["direction"] == "MINIMIZE"
    for trial in record["trials"]:
        assert trial["state"] in ("COMPLETE", "PRUNED")
        assert set(trial["params"]) == set(PARAMS)
        assert set(trial["intermediate_values"]) <= {"100", "200"}
    done = [t for t in record["trials"] if t["state"] == "COMPLETE"]
    assert done and record["best"]["value"] == min(t["value"] for t in done)
    text = (study / "best.yml").read_text(encoding="utf-8")
    assert "study 'PlanarCircle-v2_hybrid_sac'" in text and "3 trials" in text
    assert f"validation cost {record['best']['value']:.6g}" in text
    run = study / "trials" / "PlanarCircle-v2_hybrid_sac" / "0" / "run"
    config = json.loads((run / "config.json").read_text(encoding="utf-8"))
    assert config["seeds"]["validation"] == [rl_envs.VALIDATION_SEED_START]
    assert config["timesteps_done"] == 200
    assert (run / "model.zip").is_file()
    assert not list((run / "checkpoints").glob("rl_model_replay_buffer_*"))  # dropped at the end


def test_a_second_call_adds_trials_to_the_study(study: Path) -> None:
    first = json.loads((study / "first_study.json").read_text(encoding="utf-8"))
    second = json.loads((study / "study.json").read_text(encoding="utf-8"))
    assert [t["number"] for t in first["trials"]] == [0, 1]
    assert [t["number"] for t in second["trials"]] == [0, 1, 2]
    assert second["trials"][:2] == first["trials"]  # kept, not restarted
    # the resumed sampler does not draw the first point again
    assert second["trials"][2]["params"] != first["trials"][0]["params"]


def test_best_file_loads_through_hyperparams(study: Path) -> None:
    record = json.loads((study / "study.json").read_text(encoding="utf-8"))
    best = next(t for t in record["trials"] if t["number"] == record["best"]["number"])
    params = load_hyperparams("sac", ENV, study / "best.yml")
    assert params.algo_kwargs["learning_rate"] == pytest.approx(best["params"]["learning_rate"])
    freq, steps = best["params"]["train_freq_gradient_steps"].split("x")
    assert params.algo_kwargs["train_freq"] == int(freq)
    assert params.algo_kwargs["gradient_steps"] == int(steps)
    assert params.algo_kwargs["batch_size"] == 32  # the rest of the base entry


def test_bad_algo_is_refused_naming_the_choices(
    tmp_path: Path, tiny_hyperparams: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(tune_args(tmp_path, tiny_hyperparams, 1, "--algo", "dqn")) == 2
    err = capsys.readouterr().err
    assert "'dqn'" in err and "sac" in err and "crossq" in err
    assert not (tmp_path / "study.json").exists()


@pytest.mark.parametrize(
    ("extra", "named"),
    [
        (("--params", "momentum"), "'momentum'"),
        (("--algo", "ppo", "--params", "residual_l2"), "'residual_l2'"),
        (("--timesteps", "0"), "timesteps"),
        (("--eval-episodes", "1000"), "eval_episodes"),
        (("--report-every", "500"), "report_every"),
        (("--study-name", "../up"), "'../up'"),
    ],
)
def test_bad_input_exits_2_naming_the_value(
    tmp_path: Path,
    tiny_hyperparams: Path,
    capsys: pytest.CaptureFixture[str],
    extra: tuple[str, ...],
    named: str,
) -> None:
    args = tune_args(tmp_path, tiny_hyperparams, 1)
    assert main(args[:-1] + list(extra) + ["duration=1.0"]) == 2
    assert named in capsys.readouterr().err


def test_the_search_never_reaches_the_test_seeds() -> None:
    check_seed_ranges(100)
    assert rl_envs.TRAIN_SEED_LIMIT <= rl_envs.VALIDATION_SEED_START
    assert rl_envs.VALIDATION_SEED_START + 100 < rl_envs.TEST_SEED_START
    with pytest.raises(ValueError, match="eval_episodes"):
        TuneConfig(env_id=ENV, out_dir=Path("."), eval_episodes=101).validate()


def test_params_choose_the_searched_parameters(tmp_path: Path, tiny_hyperparams: Path) -> None:
    """``--params a,b`` (before the env's KEY=VALUE items) narrows the search; the trial's
    other values are train's defaults."""
    args = tune_args(tmp_path, tiny_hyperparams, 1, "--params", "learning_rate,action_scale")
    args[args.index("200")] = "100"  # --timesteps 100
    assert main(args) == 0
    record = json.loads((tmp_path / "study.json").read_text(encoding="utf-8"))
    assert set(record["trials"][0]["params"]) == {"learning_rate", "action_scale"}


def test_the_space_follows_the_algorithm() -> None:
    assert applicable("sac") == PARAMS
    assert "residual_l2" not in applicable("ppo")
    assert "train_freq_gradient_steps" not in applicable("ppo")
    assert "initial_std" not in applicable("td3")


def test_segments_end_at_the_budget() -> None:
    assert segment_ends(200, 100) == [100, 200]
    assert segment_ends(250, 100) == [100, 200, 250]
    assert segment_ends(100, 100) == [100]


def test_tune_says_which_extra_is_missing(tmp_path: Path) -> None:
    """Without optuna and the rl extra, the command names the extras (exit 2, no traceback)."""
    import subprocess
    import sys

    code = f"""
import sys
HIDDEN = {{"optuna", "stable_baselines3", "torch", "yaml"}}
class Hide:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in HIDDEN:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None
sys.meta_path.insert(0, Hide())
from ortho_gym.cli import main
sys.exit(main(["tune", "--env", "{ENV}", "--out", {str(tmp_path)!r}]))
"""
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 2, result.stderr[-2000:]
    assert "'tune'" in result.stderr and "Traceback" not in result.stderr
