"""The algorithm registry and the JAX learner: CrossQ trains, checkpoints, resumes and loads as
SAC does, with the residual's zero start, its anchor and the critic warm-up."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from ortho_gym.cli import main
from ortho_gym.rl.algorithms import ALGORITHMS, actor_access, algorithm, algorithm_class
from ortho_gym.rl.callbacks import CriticWarmup
from ortho_gym.rl.train import latest_checkpoint

ENV = "OrthoGym/PlanarCircle-v2"
#: A small CrossQ: updates from step 100, every step, one actor update per critic update
#: (policy_delay 1: one compiled update instead of three).
TINY_CROSSQ = """\
OrthoGym/PlanarCircle-v2:
  n_timesteps: 300
  policy: 'MlpPolicy'
  learning_rate: !!float 1e-3
  buffer_size: 5000
  batch_size: 32
  gamma: 0.95
  learning_starts: 100
  policy_delay: 1
  policy_kwargs: "dict(net_arch=[16, 16])"
"""
TINY_SAC = TINY_CROSSQ.replace("  policy_delay: 1\n", "")


@pytest.fixture(scope="module")
def sbx_sac_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 300-step sbx SAC run, resumed to 450 steps."""
    pytest.importorskip("sbx")
    path = tmp_path_factory.mktemp("hyperparams") / "sac.yml"
    path.write_text(TINY_SAC, encoding="utf-8")
    out = tmp_path_factory.mktemp("sbx_sac") / "run"
    assert main(_args(out, path, "sbx_sac")) == 0
    assert main(_args(out, path, "sbx_sac", "--resume", "--timesteps", "450")) == 0
    return out


def _args(out: Path, hyperparams: Path, algo: str, *extra: str) -> list[str]:
    return [
        "train",
        "--env",
        ENV,
        "--algo",
        algo,
        "--hyperparams",
        str(hyperparams),
        "--out",
        str(out),
        "--eval-freq",
        "150",
        "--eval-episodes",
        "1",
        "--checkpoint-freq",
        "150",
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
def crossq_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("hyperparams") / "crossq.yml"
    path.write_text(TINY_CROSSQ, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def crossq_run(tmp_path_factory: pytest.TempPathFactory, crossq_file: Path) -> Path:
    """A 300-step CrossQ run on PlanarCircle (1 s episodes = 50 steps)."""
    pytest.importorskip("sbx")
    out = tmp_path_factory.mktemp("crossq") / "run"
    assert main(_args(out, crossq_file, "crossq")) == 0
    return out


def test_registry_is_the_one_list() -> None:
    from ortho_gym.rl import hyperparams

    assert hyperparams.ALGOS == tuple(ALGORITHMS)
    assert {"sac", "td3", "ppo", "crossq", "sbx_sac"} <= set(ALGORITHMS)
    assert algorithm("CrossQ").name == "crossq"
    with pytest.raises(ValueError, match=r"'dqn'.*valid: sac, td3, ppo, crossq, sbx_sac"):
        algorithm("dqn")


def test_cli_refuses_an_unknown_algo_naming_the_choices(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        code = main(["train", "--env", ENV, "--algo", "dqn", "--out", str(tmp_path)])
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert "dqn" in err and all(name in err for name in ALGORITHMS)


def test_residual_l2_refused_where_the_loss_lacks_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["train", "--env", ENV, "--algo", "td3", "--residual-l2", "1", "--out", str(tmp_path)]
    assert main([*args, "--no-progress"]) == 2
    assert "sac, crossq, sbx_sac only" in capsys.readouterr().err


@pytest.mark.slow  # CrossQ's 300-step run (~1 min here); sbx_sac_run is the fast variant
def test_crossq_run_writes_what_a_sac_run_writes(crossq_run: Path) -> None:
    config = json.loads((crossq_run / "config.json").read_text())
    assert config["algo"] == "crossq" and config["timesteps_done"] == 300
    assert config["residual_l2"] == 1.0
    assert config["versions"]["sbx-rl"] and config["versions"]["jax"]
    newest = latest_checkpoint(crossq_run)
    assert newest is not None and newest[0] == 300
    for name in ("rl_model_150_steps.zip", "rl_model_300_steps.zip"):
        assert (crossq_run / "checkpoints" / name).is_file()
    assert (crossq_run / "checkpoints" / "rl_model_replay_buffer_300_steps.pkl").is_file()
    assert list((crossq_run / "tb").glob("crossq_1/events.out.tfevents.*"))
    with np.load(crossq_run / "eval" / "evaluations.npz") as data:
        assert list(data["timesteps"]) == [0, 150, 300]
    assert (crossq_run / "best" / "best_model.zip").is_file()


@pytest.mark.slow  # CrossQ's 300-step run (~1 min here); sbx_sac_run is the fast variant
def test_crossq_model_loads_and_acts(crossq_run: Path) -> None:
    from ortho_gym.rl.residual import load_policy

    cls = algorithm_class("crossq")
    model = cls.load(crossq_run / "model.zip", device="cpu")
    assert model.residual_l2 == 1.0 and model.num_timesteps == 300
    assert float(model.policy.actor_state.residual_l2) == 1.0
    env = gym.make(ENV, duration=1.0)
    obs, _ = env.reset(seed=0)
    policy = load_policy(crossq_run / "model.zip", "crossq", None)
    action = policy.act(obs)
    assert action.shape == env.action_space.shape and np.all(np.abs(action) <= 1)
    assert np.any(action != 0)  # trained past the warm-up: no longer the zero residual
    env.close()


@pytest.mark.slow  # CrossQ's 300-step run (~1 min here); sbx_sac_run is the fast variant
def test_crossq_resume_continues(crossq_run: Path, crossq_file: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    shutil.copytree(crossq_run, run)
    assert main(_args(run, crossq_file, "crossq", "--resume", "--timesteps", "450")) == 0
    model = algorithm_class("crossq").load(run / "model.zip", device="cpu")
    assert model.num_timesteps == 450
    config = json.loads((run / "config.json").read_text())
    assert [s["start_steps"] for s in config["segments"]] == [0, 300]
    model.load_replay_buffer(run / "checkpoints" / "rl_model_replay_buffer_450_steps.pkl")
    assert model.replay_buffer.size() == 450
    with np.load(run / "eval" / "evaluations.npz") as data:
        assert list(data["timesteps"]) == [0, 150, 300, 450]


def _crossq(beta: float) -> object:
    pytest.importorskip("sbx")
    env = gym.make(ENV, duration=1.0)
    return algorithm_class("crossq")(
        "MlpPolicy",
        env,
        seed=0,
        policy_delay=1,
        policy_kwargs={"net_arch": [8, 8]},
        residual_l2=beta,
    )


def test_crossq_starts_at_the_zero_residual_with_its_noise() -> None:
    model = _crossq(0.0)
    actor_access(model).zero_residual(model, 0.2)
    obs = np.random.default_rng(0).normal(0, 10, size=(32, *model.observation_space.shape))
    actions, _ = model.predict(obs.astype(np.float32), deterministic=True)
    assert np.array_equal(actions, np.zeros_like(actions))
    stochastic, _ = model.predict(obs.astype(np.float32), deterministic=False)
    assert 0.1 < float(np.std(stochastic)) < 0.3


def test_crossq_anchor_adds_beta_times_the_mean_square() -> None:
    """The actor loss with β minus the one with β = 0 is β E‖μ‖²/n on the same batch."""
    import jax
    import jax.numpy as jnp

    from ortho_gym.rl.jax_algorithms import ResidualCrossQ

    model = _crossq(2.0)
    state = model.policy.actor_state
    obs = jnp.asarray(np.random.default_rng(1).normal(size=(16, *model.observation_space.shape)))
    key = jax.random.PRNGKey(3)
    qf, ent = model.policy.qf_state, model.ent_coef_state
    loss = {}
    for beta in (0.0, 2.0):
        tried = state.replace(residual_l2=jnp.asarray(beta, dtype=jnp.float32))
        loss[beta] = float(ResidualCrossQ.update_actor(tried, qf, ent, obs, key)[2])
    variables = {"params": state.params, "batch_stats": state.batch_stats}
    dist, _ = state.apply_fn(variables, obs, train=True, mutable=["batch_stats"])
    mean_square = float(jnp.mean(dist.distribution.mean() ** 2))
    assert mean_square > 0
    assert loss[2.0] - loss[0.0] == pytest.approx(2.0 * mean_square, rel=1e-4)


def test_critic_warmup_restores_a_jax_actor_exactly() -> None:
    model = _crossq(0.0)
    access = actor_access(model)
    saved = access.snapshot(model)
    before = access.mean_head(model).copy()
    model.learn(120, progress_bar=False)  # updates from step 100
    assert not np.array_equal(access.mean_head(model), before)
    access.restore(model, saved)
    assert np.array_equal(access.mean_head(model), before)


def _final_actor_equals_the_initial(tmp_path: Path, algo: str, text: str) -> bool:
    """Train ``timesteps`` = ``critic_warmup`` = 150 steps; is model.zip's actor the initial?"""
    hyperparams = tmp_path / "tiny.yml"
    hyperparams.write_text(text, encoding="utf-8")
    out = tmp_path / algo
    args = _args(out, hyperparams, algo, "--timesteps", "150", "--eval-freq", "1000")
    assert main(args) == 0
    model = algorithm_class(algo).load(out / "model.zip", device="cpu")
    obs = np.random.default_rng(0).normal(0, 3, size=(8, *model.observation_space.shape))
    actions, _ = model.predict(obs.astype(np.float32), deterministic=True)
    return bool(np.array_equal(actions, np.zeros_like(actions)))


@pytest.mark.parametrize("algo", ["sac", "crossq", "sbx_sac"])
def test_final_model_inside_the_warmup_is_the_actor_as_restored(tmp_path: Path, algo: str) -> None:
    """With timesteps ≤ critic_warmup the saved actor is the initial one (the zero
    residual), not one update past the last restore."""
    if algo != "sac":
        pytest.importorskip("sbx")
    text = TINY_CROSSQ if algo == "crossq" else TINY_SAC
    assert _final_actor_equals_the_initial(tmp_path, algo, text)


def test_final_model_inside_the_warmup_without_the_end_restore(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The same run without the restore at the end of training: the actor has moved (what
    the end restore fixes)."""
    monkeypatch.setattr(CriticWarmup, "_on_training_end", lambda self: None)
    assert not _final_actor_equals_the_initial(tmp_path, "sac", TINY_SAC)


def test_shipped_crossq_file_has_an_entry_for_every_id() -> None:
    pytest.importorskip("sbx")
    import ortho_gym
    from ortho_gym.rl.hyperparams import load_hyperparams

    files = Path(__file__).resolve().parents[2] / "hyperparams"
    for env_id in ortho_gym.ENV_IDS:
        params = load_hyperparams("crossq", env_id, files / "ortho_gym_crossq.yml")
        assert params.algo_kwargs["policy_delay"] == 3 and "tau" not in params.algo_kwargs
        # sbx's SAC takes the SAC file as it is
        sac = load_hyperparams("sac", env_id, files / "ortho_gym.yml")
        sbx_sac = load_hyperparams("sbx_sac", env_id, files / "ortho_gym.yml")
        assert sbx_sac.algo_kwargs == sac.algo_kwargs


def test_sbx_sac_trains_resumes_and_loads(sbx_sac_run: Path) -> None:
    from ortho_gym.rl.residual import load_policy

    config = json.loads((sbx_sac_run / "config.json").read_text())
    assert config["algo"] == "sbx_sac" and config["timesteps_done"] == 450
    assert [s["start_steps"] for s in config["segments"]] == [0, 300]
    model = algorithm_class("sbx_sac").load(sbx_sac_run / "model.zip", device="cpu")
    assert model.num_timesteps == 450 and model.residual_l2 == 1.0
    model.load_replay_buffer(sbx_sac_run / "checkpoints" / "rl_model_replay_buffer_450_steps.pkl")
    assert model.replay_buffer.size() == 450
    assert list((sbx_sac_run / "tb").glob("sbx_sac_1/events.out.tfevents.*"))
    obs, _ = gym.make(ENV, duration=1.0).reset(seed=0)
    action = load_policy(sbx_sac_run / "model.zip", "sbx_sac", None).act(obs)
    assert np.all(np.abs(action) <= 1) and np.any(action != 0)


@pytest.mark.parametrize(
    ("algo", "file"), [("sbx_sac", "ortho_gym.yml"), ("crossq", "ortho_gym_crossq.yml")]
)
def test_a_suite_selects_a_jax_learner(tmp_path: Path, algo: str, file: str) -> None:
    pytest.importorskip("sbx")
    from ortho_gym.benchmark.suite import load_suite

    root = Path(__file__).resolve().parents[2]
    text = (root / "benchmarks" / "suites" / "default.yml").read_text(encoding="utf-8")
    text = text.replace("algo: sac", f"algo: {algo}").replace(
        "../../hyperparams/ortho_gym.yml", str(root / "hyperparams" / file)
    )
    path = tmp_path / "suite.yml"
    path.write_text(text, encoding="utf-8")
    suite = load_suite(path, check_envs=False)
    assert [a.algo for a in suite.algorithms] == [algo]
