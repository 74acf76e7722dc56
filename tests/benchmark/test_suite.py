"""The suite file: a bad one is refused before any work starts, naming the entry (exit 2)."""

from __future__ import annotations

from pathlib import Path

import pytest

from ortho_gym.benchmark import SuiteError, load_suite
from ortho_gym.benchmark.suite import parse_suite
from ortho_gym.cli import main

from .suites import TINY_SUITE, write_suite

ROOT = Path(__file__).resolve().parents[2]


def test_the_tiny_suite_loads_with_the_defaults_filled_in(tmp_path: Path) -> None:
    suite = load_suite(write_suite(tmp_path))
    assert suite.seeds == (0, 1)
    assert suite.timesteps == 150
    assert suite.test_seeds() == (2_000_000, 2_000_001)
    assert suite.reference == "hybrid"
    assert suite.families[0].scenario == "nominal"
    assert suite.family_kwargs(suite.families[0]) == {"duration": 1.0, "scenario": "nominal"}
    (sac,) = suite.algorithms
    assert sac.algo == "sac" and sac.shaped_reward is not None
    assert sac.hyperparams_entry("OrthoGym/PlanarCircle-v2")["batch_size"] == 32
    assert sac.hyperparams_entry("OrthoGym/PlanarCircle-v2")["gamma"] == 0.95  # default kept


def test_the_default_controllers_are_the_orthogonalization_ones_and_the_comparators(
    tmp_path: Path,
) -> None:
    text = TINY_SUITE.replace("controllers: [hybrid, impedance]\n", "")
    suite = load_suite(write_suite(tmp_path, text), check_envs=False)
    assert suite.controllers == (
        "hybrid",
        "adaptive",
        "ilc",
        "computed_torque",
        "raibert_craig",
        "impedance",
    )


def test_the_shipped_suite_loads() -> None:
    suite = load_suite(ROOT / "benchmarks" / "suites" / "default.yml")
    assert suite.envs == ("OrthoGym/PolishSphere-v2",)
    assert [f.scenario for f in suite.families] == ["friction_random", "payload_random"]
    assert len(suite.families) == 2
    assert suite.base_controllers == ("hybrid",)
    assert [a.algo for a in suite.algorithms] == ["sac"]
    assert len(suite.seeds) == 5 and suite.timesteps == 50_000 and suite.test_episodes == 20


BAD_SUITES = [
    ("OrthoGym/PlanarCircle-v2]", "OrthoGym/Nowhere-v0]", "envs[0]: unknown env id"),
    (
        "families: [nominal]",
        "families: [nominal, windy]",
        "families[1] ('windy'): unknown scenario",
    ),
    ("base_controllers: [hybrid]", "base_controllers: [pid]", "base_controllers[0]: unknown"),
    ("controllers: [hybrid, impedance]", "controllers: [hybrid, lqr]", "controllers[1]: unknown"),
    (
        "  - name: sac\n",
        "  - name: sac\n    algo: dqn\n",
        "algorithms[0] ('sac'): unknown algorithm",
    ),
    ("timesteps: 150\n", "", "missing field(s) ['timesteps']"),
    ("test_episodes: 2", "test_episodes: two", "test_episodes: expected an integer"),
    ("seeds: 2", "seeds: [0, 0]", "seeds: repeated entries"),
    ("critic_warmup: 0", "critic_warmup: -1", "algorithms[0] ('sac').critic_warmup"),
    ("batch_size: 32", "batch_sise: 32", "unknown hyperparameter(s) ['batch_sise']"),
    (
        "families: [nominal]",
        "families:\n  - name: nominal\n    env_kwargs: {payload_mass_range: [2.0, 0.5]}",
        "families[0] ('nominal').env_kwargs.payload_mass_range: a range with min 2.0 > max 0.5",
    ),
    (
        "env_kwargs: {duration: 1.0}",
        "env_kwargs: {duration: 1.0, friction: {min: 0.4, max: 0.1}}",
        "env_kwargs.friction: a range with min 0.4 > max 0.1",
    ),
    ("env_kwargs: {duration: 1.0}", "env_kwargs: {scenario: payload}", "set by the benchmark"),
    ("test_episodes: 2", "test_episodes: 2\ntest_seed: 5", "test_seed: the test seeds 5..6"),
    ("model: final", "model: last", "model: must be 'best' or 'final'"),
    ("name: tiny", "name: tiny\nbudget: 3", "unknown field(s) ['budget']"),
]


@pytest.mark.parametrize(("old", "new", "message"), BAD_SUITES)
def test_a_bad_suite_is_refused_naming_the_entry(old: str, new: str, message: str) -> None:
    import yaml

    assert old in TINY_SUITE
    with pytest.raises(SuiteError) as caught:
        parse_suite(yaml.safe_load(TINY_SUITE.replace(old, new)), base_dir=ROOT)
    assert message in str(caught.value)


def test_an_unknown_env_argument_is_refused_before_any_work(tmp_path: Path) -> None:
    text = TINY_SUITE.replace("{duration: 1.0}", "{duration: 1.0, windiness: 3}")
    with pytest.raises(SuiteError, match="families entry 'nominal' on OrthoGym/PlanarCircle-v2"):
        load_suite(write_suite(tmp_path, text))


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [BAD_SUITES[1], BAD_SUITES[4], BAD_SUITES[5], BAD_SUITES[10]],
)
def test_the_cli_exits_2_naming_the_entry_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, message: str
) -> None:
    suite = write_suite(tmp_path, TINY_SUITE.replace(old, new))
    out = tmp_path / "out"
    status = main(["benchmark", "--suite", str(suite), "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("ortho-gym benchmark: error: suite file ")
    assert message in err
    assert "Traceback" not in err
    assert not out.exists()


def test_a_file_that_is_not_yaml_or_not_a_mapping_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SuiteError, match="not valid YAML"):
        load_suite(write_suite(tmp_path, "envs: [unclosed"))
    with pytest.raises(SuiteError, match="the suite: expected a mapping"):
        load_suite(write_suite(tmp_path, "- a list"))
    with pytest.raises(SuiteError, match="cannot read suite file"):
        load_suite(tmp_path / "missing.yml")
