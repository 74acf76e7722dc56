"""Hyperparameter values are checked when the entry is read, naming key, value and range."""

from __future__ import annotations

from pathlib import Path

import pytest

from ortho_gym.rl.algorithms import ALGORITHMS
from ortho_gym.rl.hyperparams import (
    ALGOS,
    DEFAULTS,
    MAX_N_ENVS,
    OFF_POLICY,
    default_entry,
    load_hyperparams,
    parse_entry,
    read_hyperparams_file,
)

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "hyperparams" / "ortho_gym.yml"

#: (key, bad value, words of the valid range in the message).
BAD_VALUES = [
    ("batch_size", -5, "an integer ≥ 1"),
    ("batch_size", 32.5, "an integer ≥ 1"),
    ("batch_size", True, "an integer ≥ 1"),
    ("buffer_size", "lots", "an integer ≥ 1"),
    ("gamma", 5, "a number in [0, 1]"),
    ("gamma", float("nan"), "a number in [0, 1]"),
    ("tau", 0, "a number in (0, 1]"),
    ("learning_rate", -1e-3, "a number > 0 or 'lin_<number > 0>'"),
    ("learning_rate", "lin_x", "'lin_<number > 0>'"),
    ("learning_starts", -1, "an integer ≥ 0"),
    ("gradient_steps", 0, "an integer ≥ 1, or -1"),
    ("policy", "os.system", "one of MlpPolicy"),
    ("policy", 3, "one of MlpPolicy"),
    ("policy_kwargs", "dict(net_arch=[-4])", "a list of layer widths ≥ 1"),
    ("policy_kwargs", "dict(net_arch=dict(pi=[8], qf=[0]))", "a list of layer widths ≥ 1"),
    ("policy_kwargs", "dict(n_critics=1.5)", "an integer"),
    ("policy_kwargs", "dict(net_arh=[8])", "unknown key 'net_arh' for MlpPolicy; valid: net_arch"),
    ("train_freq", [1, "fortnight"], "[n ≥ 1, 'step' | 'episode']"),
    ("train_freq", 0, "an integer ≥ 1"),
    ("n_envs", 100_000, f"an integer in [1, {MAX_N_ENVS}]"),
    ("n_envs", 0, f"an integer in [1, {MAX_N_ENVS}]"),
    ("n_envs", "2", f"an integer in [1, {MAX_N_ENVS}]"),
    ("n_timesteps", ".inf", "an integer ≥ 1"),
    ("n_timesteps", 0, "an integer ≥ 1"),
    ("ent_coef", "auto_-1", "a number ≥ 0, 'auto' or 'auto_<initial value > 0>'"),
    ("ent_coef", -0.1, "a number ≥ 0"),
    ("use_sde", "yes", "true or false"),
    ("noise_std", -0.1, "a number ≥ 0"),
]


@pytest.mark.parametrize(("key", "value", "valid"), BAD_VALUES)
def test_a_bad_value_is_refused_naming_key_value_and_range(
    key: str, value: object, valid: str
) -> None:
    with pytest.raises(ValueError) as caught:
        parse_entry("sac", {**DEFAULTS["sac"], key: value}, "the entry")
    message = str(caught.value)
    assert message.startswith("the entry: ")
    assert key in message
    assert valid in message


def test_ppo_ranges_are_checked_too() -> None:
    for key, value in [("n_epochs", 0), ("gae_lambda", 1.5), ("clip_range", 0), ("vf_coef", -1)]:
        with pytest.raises(ValueError, match=f"{key}: "):
            parse_entry("ppo", {**DEFAULTS["ppo"], key: value}, "ppo entry")
    with pytest.raises(ValueError, match="ent_coef: 'auto' is invalid; expected a number ≥ 0"):
        parse_entry("ppo", {**DEFAULTS["ppo"], "ent_coef": "auto"}, "ppo entry")


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("train_freq", [4, "episode"]),
        ("train_freq", [1, "step"]),
        ("gradient_steps", -1),
        ("ent_coef", "auto_0.1"),
        ("ent_coef", 0.05),
        ("learning_rate", "lin_3e-4"),
        ("policy_kwargs", "dict(net_arch=dict(pi=[8], qf=[8]), log_std_init=-1.5)"),
        ("n_envs", MAX_N_ENVS),
        ("n_timesteps", "2e5"),
    ],
)
def test_valid_values_are_kept(key: str, value: object) -> None:
    parse_entry("sac", {**DEFAULTS["sac"], key: value}, "the entry")


def test_every_registered_algorithm_and_the_shipped_file_parse() -> None:
    assert ALGOS == tuple(ALGORITHMS)
    assert {name for name, a in ALGORITHMS.items() if a.off_policy} == OFF_POLICY
    for algo in ALGOS:
        assert parse_entry(algo, default_entry(algo), "built-in defaults").algo == algo
    for env_id in read_hyperparams_file(SHIPPED):
        assert load_hyperparams("sac", env_id, SHIPPED).algo_kwargs["gamma"] == 0.95


def test_an_unknown_algorithm_lists_the_registry() -> None:
    with pytest.raises(ValueError, match=f"valid: {', '.join(ALGORITHMS)}"):
        parse_entry("dqn", {}, "x")


def test_a_repeated_key_in_a_hyperparameter_file_is_refused_naming_both_lines(
    tmp_path: Path,
) -> None:
    path = tmp_path / "hp.yml"
    path.write_text(
        "OrthoGym/PlanarCircle-v2:\n  policy: MlpPolicy\n  n_timesteps: 100\n  gamma: 0.9\n"
        "  gamma: 0.5\n",
        encoding="utf-8",
    )
    with pytest.raises(
        ValueError, match=r"hp\.yml: duplicate key 'gamma' at line 5 \(first at line 4\)"
    ):
        load_hyperparams("sac", "OrthoGym/PlanarCircle-v2", path)
