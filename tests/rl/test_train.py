"""``ortho-gym train``: a short SAC run, its files, loading, resuming; seeds, hyperparameters."""

from __future__ import annotations

import json
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import ortho_gym
from ortho_gym.cli import build_parser, main
from ortho_gym.rl import envs as rl_envs
from ortho_gym.rl.hyperparams import (
    ALGOS,
    load_hyperparams,
    parse_entry,
    parse_policy_kwargs,
    schedule,
)
from ortho_gym.rl.residual import init_residual_policy
from ortho_gym.rl.train import latest_checkpoint

ENV = "OrthoGym/PlanarCircle-v2"
REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "hyperparams" / "ortho_gym.yml"
#: A small SAC for the tests: updates from step 100, every step, on a tiny network.
TINY_SAC = """\
OrthoGym/PlanarCircle-v2:
  n_timesteps: 400
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 5000
  batch_size: 32
  gamma: 0.95
  learning_starts: 100
  policy_kwargs: "dict(net_arch=[16, 16])"
"""


def train_args(out: Path, hyperparams: Path, *extra: str) -> list[str]:
    return [
        "train",
        "--env",
        ENV,
        "--hyperparams",
        str(hyperparams),
        "--out",
        str(out),
        "--eval-freq",
        "200",
        "--eval-episodes",
        "2",
        "--checkpoint-freq",
        "200",
        "--critic-warmup",
        "150",
        "--residual-l2",
        "1.0",
        "--shaped-reward",
        "0.01",
        "100",
        "--no-progress",
        *extra,
        "duration=1.0",
    ]


@pytest.fixture(scope="module")
def tiny_hyperparams(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("hyperparams") / "tiny.yml"
    path.write_text(TINY_SAC, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory, tiny_hyperparams: Path) -> Path:
    """A 400-step SAC run on PlanarCircle (1 s episodes = 50 steps)."""
    out = tmp_path_factory.mktemp("train") / "run"
    assert main(train_args(out, tiny_hyperparams)) == 0
    return out


def test_train_writes_model_config_checkpoints_logs(trained: Path) -> None:
    assert (trained / "model.zip").is_file()
    assert (trained / "best" / "best_model.zip").is_file()
    config = json.loads((trained / "config.json").read_text())
    assert config["env_id"] == ENV and config["controller"] == "hybrid" and config["algo"] == "sac"
    assert config["env_kwargs"] == {"duration": 1.0}
    assert config["timesteps_done"] == 400
    assert config["hyperparams"]["algo_kwargs"]["batch_size"] == 32
    assert config["versions"]["stable-baselines3"] and config["versions"]["torch"]
    assert config["seeds"]["validation"] == [rl_envs.VALIDATION_SEED_START + i for i in (0, 1)]
    zips = (trained / "checkpoints").glob("rl_model_*_steps.zip")
    steps = sorted(int(p.name.split("_")[2]) for p in zips)
    assert 200 in steps and 400 in steps
    assert (trained / "checkpoints" / "rl_model_replay_buffer_400_steps.pkl").is_file()
    assert list((trained / "tb").glob("sac_1/events.out.tfevents.*"))
    with np.load(trained / "eval" / "evaluations.npz") as data:
        assert list(data["timesteps"]) == [0, 200, 400]
        assert data["results"].shape == (3, 2)
    metrics = json.loads((trained / "eval" / "metrics.json").read_text())
    assert [m["timesteps"] for m in metrics] == [0, 200, 400]
    assert {"rms_force_error_N", "rms_tangential_error_mm", "episode_cost"} <= set(metrics[0])


def test_saved_model_loads_and_acts(trained: Path) -> None:
    from stable_baselines3 import SAC

    from ortho_gym.rl.algorithms import ResidualSAC

    assert ResidualSAC.load(trained / "model.zip", device="cpu").residual_l2 == 1.0
    model = SAC.load(trained / "model.zip", device="cpu")  # a plain SB3 load works too
    env = gym.make(ENV, duration=1.0)
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == env.action_space.shape and np.all(np.abs(action) <= 1)
    assert model.num_timesteps == 400
    env.close()


def test_resume_continues_the_step_count(
    trained: Path, tiny_hyperparams: Path, tmp_path: Path
) -> None:
    import shutil

    from stable_baselines3 import SAC

    run = tmp_path / "run"
    shutil.copytree(trained, run)
    assert main(train_args(run, tiny_hyperparams, "--resume", "--timesteps", "600")) == 0
    model = SAC.load(run / "model.zip", device="cpu")
    assert model.num_timesteps == 600
    assert latest_checkpoint(run) is not None and latest_checkpoint(run)[0] == 600
    config = json.loads((run / "config.json").read_text())
    assert [s["start_steps"] for s in config["segments"]] == [0, 400]
    assert config["segments"][-1]["end_steps"] == 600
    with np.load(run / "eval" / "evaluations.npz") as data:
        assert list(data["timesteps"]) == [0, 200, 400, 600]
    # The replay buffer was carried over: it holds every step of both segments.
    model.load_replay_buffer(run / "checkpoints" / "rl_model_replay_buffer_600_steps.pkl")
    assert model.replay_buffer.size() == 600
    assert len(list((run / "tb").iterdir())) == 1  # the same TensorBoard run continues


def test_refuses_another_run_or_configuration(
    trained: Path, tiny_hyperparams: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(train_args(trained, tiny_hyperparams)) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(train_args(trained, tiny_hyperparams, "--resume", "--seed", "5")) == 2
    assert "seed" in capsys.readouterr().err


def test_bad_arguments_are_usage_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["train", "--out", str(tmp_path / "x"), "--no-progress"]
    assert main([*base, "--env", "OrthoGym/Nope-v0"]) == 2
    assert "valid env ids" in capsys.readouterr().err
    assert main([*base, "--env", ENV, "--controller", "nope"]) == 2
    assert main([*base, "--env", ENV, "--resume"]) == 2


@pytest.mark.parametrize("algo", ALGOS)
def test_initial_residual_is_exactly_zero(algo: str) -> None:
    from ortho_gym.rl.algorithms import algorithm
    from ortho_gym.rl.hyperparams import algo_class, algo_constructor_kwargs
    from ortho_gym.rl.residual import init_residual_policy

    if algorithm(algo).extra == "rl-jax":
        pytest.importorskip("sbx")

    env = gym.make(ENV, duration=1.0)
    params = load_hyperparams(algo, ENV)
    kwargs = algo_constructor_kwargs(params, n_actions=env.action_space.shape[0])
    kwargs["policy_kwargs"] = {**kwargs.get("policy_kwargs", {}), "net_arch": [8, 8]}
    if algo == "ppo":
        kwargs.update(n_steps=64, batch_size=32)
    model = algo_class(algo)("MlpPolicy", env, device="cpu", seed=0, **kwargs)
    init_residual_policy(model, algo, initial_std=0.2)
    obs = np.random.default_rng(0).normal(0, 10, size=(32, *env.observation_space.shape))
    actions, _ = model.predict(obs.astype(np.float32), deterministic=True)
    assert np.array_equal(actions, np.zeros_like(actions))
    if algo != "td3":  # the exploration noise starts at the requested std
        stochastic, _ = model.predict(obs.astype(np.float32), deterministic=False)
        assert 0.05 < float(np.std(stochastic)) < 0.4
    env.close()


def test_init_rejects_unknown_algo() -> None:
    with pytest.raises(ValueError, match="valid"):
        init_residual_policy(object(), "dqn", None)


def test_residual_l2_is_sac_only(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["train", "--env", ENV, "--algo", "td3", "--residual-l2", "1", "--out", str(tmp_path)]
    assert main([*args, "--no-progress"]) == 2
    assert "sac, crossq, sbx_sac only" in capsys.readouterr().err


def test_shaped_reward_replaces_the_cap_and_the_failure_term() -> None:
    config = rl_envs.ShapedRewardConfig(scale=0.5, failure_penalty=7.0)
    env = rl_envs.EnvFactory(ENV, "hybrid", {"duration": 1.0}, shaped_reward=config)()
    assert env.unwrapped.setup.reward.cost_cap == rl_envs.UNCAPPED
    env.reset(seed=1)
    action = np.full(env.action_space.shape, 0.5, dtype=np.float32)
    _, reward, terminated, _, info = env.step(action)
    cost = info["cost_tangential"] + info["cost_force"] + info["cost_action"]
    assert not terminated and reward == pytest.approx(-0.5 * cost)
    # Push the tool off the surface: the episode fails and the penalty is the configured one.
    away = np.full(env.action_space.shape, -1.0, dtype=np.float32)
    for _ in range(50):
        _, reward, terminated, truncated, info = env.step(away)
        if terminated or truncated:
            break
    assert terminated and info["metrics"]["failure"]
    cost = info["cost_tangential"] + info["cost_force"] + info["cost_action"]
    assert reward == pytest.approx(-0.5 * cost - 7.0)
    env.close()
    with pytest.raises(ValueError):
        rl_envs.ShapedRewardConfig(scale=0.0)


# ---------------------------------------------------------------------------- seeds
def test_training_validation_and_test_seeds_are_disjoint() -> None:
    env = gym.make(ENV, duration=1.0)
    train = rl_envs.TrainingSeeds(env, seed=3, rank=1)
    seen = [train.reset(seed=rl_envs.TEST_SEED_START)[1]["episode_seed"] for _ in range(50)]
    assert all(0 <= s < rl_envs.TRAIN_SEED_LIMIT for s in seen)
    again = rl_envs.TrainingSeeds(env, seed=3, rank=1)
    assert [again.reset()[1]["episode_seed"] for _ in range(50)] == seen
    other_rank = rl_envs.TrainingSeeds(env, seed=3, rank=0)
    assert [other_rank.reset()[1]["episode_seed"] for _ in range(50)] != seen
    assert rl_envs.TRAIN_SEED_LIMIT <= rl_envs.VALIDATION_SEED_START
    assert max(rl_envs.validation_seeds(1000)) < rl_envs.TEST_SEED_START
    cycle = rl_envs.CycleSeeds(env, [7, 8])
    assert [cycle.reset()[1]["episode_seed"] for _ in range(3)] == [7, 8, 7]
    cycle.restart()
    assert cycle.reset(seed=99)[1]["episode_seed"] == 7
    env.close()


def test_env_factory_builds_in_a_fresh_process() -> None:
    import pickle

    factory = rl_envs.EnvFactory(ENV, "hybrid", {"duration": 1.0}, seeds=("train", 0, 0))
    env = pickle.loads(pickle.dumps(factory))()
    obs, info = env.reset()
    assert obs.shape == env.observation_space.shape and "episode_seed" in info
    env.close()


def test_threaded_training_envs(tmp_path: Path, tiny_hyperparams: Path) -> None:
    out = tmp_path / "run"
    args = train_args(out, tiny_hyperparams, "--n-envs", "2", "--timesteps", "200")
    assert main(args) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["n_envs"] == 2 and config["timesteps_done"] == 200


@pytest.mark.slow
def test_subprocess_training_envs(tmp_path: Path, tiny_hyperparams: Path) -> None:
    out = tmp_path / "run"
    args = train_args(
        out, tiny_hyperparams, "--n-envs", "2", "--vec-env", "process", "--timesteps", "200"
    )
    assert main(args) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["n_envs"] == 2 and config["timesteps_done"] == 200


# ---------------------------------------------------------------------------- hyperparameters
def test_shipped_file_has_an_entry_for_every_id() -> None:
    for env_id in ortho_gym.ENV_IDS:
        params = load_hyperparams("sac", env_id, SHIPPED)
        assert params.policy == "MlpPolicy" and params.n_timesteps >= 1
        assert parse_policy_kwargs(params.policy_kwargs or "dict()")["net_arch"]
    assert load_hyperparams("sac", "OrthoGym/PolishSphere-v2", SHIPPED).n_timesteps <= 200_000


def test_entry_validation() -> None:
    with pytest.raises(ValueError, match="unknown hyperparameter"):
        parse_entry("sac", {"learning_rat": 1e-3}, "test")
    with pytest.raises(ValueError, match="not supported"):
        parse_entry("sac", {"frame_stack": 4}, "test")
    with pytest.raises(ValueError, match="noise_type"):
        parse_entry("ppo", {"noise_type": "normal"}, "test")
    with pytest.raises(ValueError, match="no entry"):
        load_hyperparams("sac", "OrthoGym/Nope-v0", SHIPPED)
    params = parse_entry("sac", {"normalize": "{'norm_obs': True, 'norm_reward': False}"}, "t")
    assert params.normalize == {"norm_obs": True, "norm_reward": False}
    assert parse_entry("sac", {"normalize": True}, "t").normalize == {
        "norm_obs": True,
        "norm_reward": True,
    }


def test_policy_kwargs_and_schedules() -> None:
    from torch import nn

    kwargs = parse_policy_kwargs("dict(net_arch=[64, 64], activation_fn=nn.Tanh, log_std_init=-2)")
    assert kwargs == {"net_arch": [64, 64], "activation_fn": nn.Tanh, "log_std_init": -2}
    assert parse_policy_kwargs("{'net_arch': dict(pi=[8], qf=[8])}") == {
        "net_arch": {"pi": [8], "qf": [8]}
    }
    with pytest.raises(ValueError, match="unsupported"):
        parse_policy_kwargs("dict(net_arch=__import__('os').getcwd())")
    lin = schedule("lin_1e-3")
    assert callable(lin) and lin(1.0) == pytest.approx(1e-3) and lin(0.5) == pytest.approx(5e-4)
    assert schedule(3e-4) == 3e-4
    with pytest.raises(ValueError):
        schedule("exp_3")


def test_commands_are_wired_into_the_cli() -> None:
    parser = build_parser()
    choices = next(a for a in parser._actions if a.dest == "command").choices
    assert {"train", "compare"} <= set(choices)


def test_resume_falls_back_from_a_truncated_newest_checkpoint(
    trained: Path, tiny_hyperparams: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import shutil

    from stable_baselines3 import SAC

    run = tmp_path / "run"
    shutil.copytree(trained, run)
    checkpoints = run / "checkpoints"
    # the previous checkpoint's replay buffer is kept for the fallback (before: newest only)
    assert (checkpoints / "rl_model_replay_buffer_200_steps.pkl").is_file()
    newest = checkpoints / "rl_model_400_steps.zip"
    newest.write_bytes(newest.read_bytes()[:1000])  # a kill or a full disk while it was written
    # before the fix: AssertionError "No data found" from SB3's load
    assert main(train_args(run, tiny_hyperparams, "--resume", "--timesteps", "600")) == 0
    assert "resuming from step 200" in capsys.readouterr().err
    model = SAC.load(run / "model.zip", device="cpu")
    assert model.num_timesteps == 600
    config = json.loads((run / "config.json").read_text())
    assert [s["start_steps"] for s in config["segments"]] == [0, 200]


@pytest.mark.slow  # ~20 s, two workers busy for 6 s each
def test_subprocess_training_workers_end_when_the_trainer_is_killed() -> None:
    """SIGKILL the trainer while its two workers build their envs (a 120 s reference, ~30 s).

    An idle SubprocVecEnv worker ends at the closed pipe anyway; a busy one, before the fix,
    ran on orphaned until its work was done (measured: ~30 s here, without end).
    """
    import signal
    import subprocess
    import sys
    import time

    script = (
        "from ortho_gym.rl.envs import make_training_vec_env\n"
        "make_training_vec_env('OrthoGym/PolishSphere-v2', 'hybrid', "
        "{'duration': 120.0, 'use_cache': False}, 2, 0, vec_env='process')\n"
    )
    trainer = subprocess.Popen([sys.executable, "-c", script])
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 60.0
        while len(workers) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
            workers = _spawned_children(trainer.pid)
        assert len(workers) == 2
        time.sleep(6.0)  # imports done: the workers are building the reference
        assert not any(map(_process_ended, workers))
        trainer.send_signal(signal.SIGKILL)
        trainer.wait(timeout=10)
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and not all(map(_process_ended, workers)):
            time.sleep(0.1)
        assert all(map(_process_ended, workers)), workers
    finally:
        trainer.kill()
        for pid in workers:
            if not _process_ended(pid):
                os.kill(pid, signal.SIGKILL)


def _spawned_children(pid: int) -> list[int]:
    """The multiprocessing (spawn) worker processes whose parent is ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (entry / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid and b"spawn_main" in cmdline:
            found.append(int(entry.name))
    return found


def _process_ended(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return True
    return state in ("Z", "X")
