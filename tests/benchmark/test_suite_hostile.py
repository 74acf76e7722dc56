"""Hostile suite files: refused at load, naming the entry, in bounded time and message size.

Labels that become directories (families, algorithms) are plain file names, so no task of a
suite writes or deletes outside ``--out`` or ``--storage`` and no two tasks share a directory;
a duplicate YAML key is an error naming both lines; an alias bomb, deep nesting or a file
that is not UTF-8 is refused with a short message naming the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ortho_gym.benchmark import SuiteError, load_suite
from ortho_gym.benchmark.names import UnsafeNameError, inside, safe_key, task_directory
from ortho_gym.benchmark.plan import analytic_tasks, cells, learner_runs
from ortho_gym.benchmark.suite import parse_suite

from .suites import TINY_SUITE, write_suite

ROOT = Path(__file__).resolve().parents[2]
#: The longest message a refusal may print (the cause in full, never a whole value).
MESSAGE_LIMIT = 2000


def tiny(**changes: Any) -> dict[str, Any]:
    """The tiny suite as parsed YAML, with top-level ``changes``."""
    data = yaml.safe_load(TINY_SUITE)
    data.update(changes)
    return dict(data)


def refusal(data: object) -> str:
    """The message of the :class:`SuiteError` that ``data`` raises."""
    with pytest.raises(SuiteError) as caught:
        parse_suite(data, base_dir=ROOT)
    message = str(caught.value)
    assert len(message) <= MESSAGE_LIMIT
    return message


# ---------------------------------------------------------------------------- labels (item 1)
BAD_LABELS = [
    "../../../../escape_fam",
    "..",
    "a/b",
    "a\\b",
    "line\nbreak",
    "nul\x00byte",
    "tab\tname",
    ".hidden",
    "x" * 65,
    "sac+td3",
    "space name",
]


@pytest.mark.parametrize("label", BAD_LABELS)
def test_a_family_label_that_is_not_a_plain_name_is_refused_naming_it(label: str) -> None:
    data = tiny(families=[{"name": label, "scenario": "nominal"}])
    message = refusal(data)
    assert "families[0].name" in message
    assert repr(label)[:40] in message
    assert "allowed" in message


@pytest.mark.parametrize("label", BAD_LABELS)
def test_an_algorithm_label_that_is_not_a_plain_name_is_refused_naming_it(label: str) -> None:
    data = tiny()
    data["algorithms"][0].update(name=label, algo="sac")
    message = refusal(data)
    assert "algorithms[0].name" in message
    assert repr(label)[:40] in message


def test_an_empty_label_is_refused() -> None:
    assert "families[0].name" in refusal(tiny(families=[{"name": "", "scenario": "nominal"}]))


def test_labels_that_differ_only_in_case_are_refused() -> None:
    """On a case-insensitive filesystem they would share a directory."""
    data = tiny(families=[{"name": "Nominal", "scenario": "nominal"}, "nominal"])
    assert "families: repeated entries" in refusal(data)


def _plan_keys(data: dict[str, Any]) -> list[str]:
    """Every task directory of the suite: training runs, memories, evaluations."""
    suite = parse_suite(data, base_dir=ROOT)
    keys = [task.key for task in analytic_tasks(suite)]
    for run in [*cells(suite), *learner_runs(suite)]:
        for seed in suite.seeds:
            keys += [run.train_key(seed), run.eval_key(seed)]
    return keys


_LABELS = st.one_of(
    st.text(max_size=80),
    st.text(alphabet="./\\+-_aZ0\n\x00 ", max_size=12),
    st.sampled_from([*BAD_LABELS, "nominal", "sac", "a.b", "a..b", "-x", "_"]),
)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(family=_LABELS, second=_LABELS, algorithm=_LABELS)
def test_every_label_maps_inside_out_and_storage_or_is_refused_naming_it(
    tmp_path_factory: pytest.TempPathFactory, family: str, second: str, algorithm: str
) -> None:
    """Property: a label is refused at load (the message names its entry), or every task's
    directory lies inside ``--out`` and ``--storage``, and no two tasks share one or nest."""
    data = tiny(
        families=[{"name": family, "scenario": "nominal"}, {"name": second, "scenario": "nominal"}],
        controllers=["hybrid", "impedance", "ilc"],
    )
    data["algorithms"][0].update(name=algorithm, algo="sac")
    try:
        keys = _plan_keys(data)
    except SuiteError as exc:
        message = str(exc)
        assert len(message) <= MESSAGE_LIMIT
        assert any(
            where in message for where in ("families[0]", "families[1]", "algorithms[0]")
        ) or ("families: repeated entries" in message)
        return
    root = tmp_path_factory.getbasetemp()
    out, storage = root / "out", root / "storage"
    for base in (out, storage / "train"):
        for key in keys:
            assert (base / key).resolve().is_relative_to(base.resolve()), key
            assert task_directory(base, key) == (base / key).resolve()  # the run's own check
    parts = [tuple(key.split("/")) for key in keys]
    assert len(set(parts)) == len(parts)
    for a in parts:
        for b in parts:
            assert a == b or b[: len(a)] != a, (a, b)  # no task directory inside another's


# ---------------------------------------------------------------------------- duplicate keys (6)
def test_a_duplicate_top_level_key_is_refused_naming_both_lines(tmp_path: Path) -> None:
    text = TINY_SUITE.replace("timesteps: 150\n", "timesteps: 150\ntimesteps: 999999\n")
    lines = text.splitlines()
    first = lines.index("timesteps: 150") + 1
    with pytest.raises(SuiteError) as caught:
        load_suite(write_suite(tmp_path, text), check_envs=False)
    message = str(caught.value)
    assert "duplicate key 'timesteps'" in message
    assert f"line {first}" in message and f"line {first + 1}" in message
    assert "tiny.yml" in message


def test_a_duplicate_nested_key_is_refused(tmp_path: Path) -> None:
    text = TINY_SUITE.replace(
        "      batch_size: 32\n", "      batch_size: 32\n      batch_size: 7\n"
    )
    with pytest.raises(SuiteError, match="duplicate key 'batch_size'"):
        load_suite(write_suite(tmp_path, text), check_envs=False)


def test_a_duplicate_key_in_a_hyperparameter_file_is_refused(tmp_path: Path) -> None:
    (tmp_path / "hp.yml").write_text(
        "OrthoGym/PlanarCircle-v2:\n  policy: MlpPolicy\n  n_timesteps: 100\n  gamma: 0.9\n"
        "  gamma: 0.5\n",
        encoding="utf-8",
    )
    text = TINY_SUITE.replace(
        "    hyperparams:\n      batch_size: 32\n      buffer_size: 1000\n"
        '      policy_kwargs: "dict(net_arch=[16, 16])"\n',
        "    hyperparams_file: hp.yml\n",
    )
    with pytest.raises(SuiteError, match=r"duplicate key 'gamma' at line 5 \(first at line 4\)"):
        load_suite(write_suite(tmp_path, text), check_envs=False)


def test_merge_keys_and_overrides_after_them_are_not_duplicates() -> None:
    load_suite(ROOT / "benchmarks" / "suites" / "default.yml", check_envs=False)


# ---------------------------------------------------------------------------- bounds (12, 14)
def _alias_bomb(levels: int = 8, width: int = 10) -> str:
    """``levels`` anchors, each a list of ``width`` aliases of the previous one (width**levels
    leaves once expanded), as one flow list."""
    anchors = [f"&a0 [{', '.join(['x'] * width)}]"]
    anchors += [f"&a{k} [{', '.join([f'*a{k - 1}'] * width)}]" for k in range(1, levels)]
    return f"[{', '.join(anchors)}]"


def test_an_alias_bomb_is_refused_with_a_short_message(tmp_path: Path) -> None:
    bomb = _alias_bomb()
    assert len(bomb.encode()) < 900
    text = TINY_SUITE.replace("test_episodes: 2", f"test_episodes: {bomb}")
    with pytest.raises(SuiteError) as caught:
        load_suite(write_suite(tmp_path, text), check_envs=False)
    message = str(caught.value)
    assert len(message) <= MESSAGE_LIMIT
    assert "tiny.yml" in message and "alias" in message


def test_a_recursive_alias_is_refused(tmp_path: Path) -> None:
    text = TINY_SUITE.replace("envs: [OrthoGym/PlanarCircle-v2]", "envs: &a [*a]")
    with pytest.raises(SuiteError, match=r"tiny\.yml.*alias"):
        load_suite(write_suite(tmp_path, text), check_envs=False)


def test_a_huge_value_is_quoted_in_short(tmp_path: Path) -> None:
    """A value with 5,000 items (under the loader's bounds) is quoted, not printed whole."""
    items = ", ".join(["0.5"] * 5000)
    message = refusal(tiny(test_episodes=yaml.safe_load(f"[{items}]")))
    assert "test_episodes" in message


def test_deep_nesting_is_refused_naming_the_file(tmp_path: Path) -> None:
    text = "envs: " + "[" * 5000 + "]" * 5000 + "\n"
    with pytest.raises(SuiteError, match=r"tiny\.yml.*nest"):
        load_suite(write_suite(tmp_path, text), check_envs=False)


def test_a_file_that_is_not_utf8_is_refused_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "latin1.yml"
    path.write_bytes(TINY_SUITE.replace("name: tiny", "name: caf\xe9").encode("latin-1"))
    with pytest.raises(SuiteError, match=r"latin1\.yml.*UTF-8"):
        load_suite(path, check_envs=False)


def test_the_cli_refuses_a_non_utf8_suite_with_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from ortho_gym.cli import main

    path = tmp_path / "latin1.yml"
    path.write_bytes(b"name: caf\xe9\n")
    status = main(["benchmark", "--suite", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2
    assert "latin1.yml" in err and "Traceback" not in err


# ---------------------------------------------------------------------------- plant_ranges (14)
@pytest.mark.parametrize(
    "value",
    [["0.5", "3.0"], "12", [True, 3.0], [0.5, False], [0.5], [0.5, 1.0, 2.0], {"low": 1}],
)
def test_plant_ranges_that_are_not_two_numbers_are_refused_naming_the_quantity(
    value: object,
) -> None:
    data = tiny(
        families=[
            {
                "name": "payload_random",
                "env_kwargs": {"plant_ranges": {"payload_mass": value}},
            }
        ]
    )
    message = refusal(data)
    assert "plant_ranges.payload_mass" in message
    assert "two numbers" in message


def test_plant_ranges_of_numbers_load() -> None:
    data = tiny(
        families=[
            {"name": "payload_random", "env_kwargs": {"plant_ranges": {"payload_mass": [1, 2.5]}}}
        ]
    )
    suite = parse_suite(data, base_dir=ROOT)
    assert suite.families[0].env_kwargs["plant_ranges"] == {"payload_mass": [1, 2.5]}


# ---------------------------------------------------------------------------- seeds (14)
def test_twenty_thousand_seeds_as_a_count_load() -> None:
    """The duplicate check is linear (it was quadratic: 17.6 s for this suite)."""
    suite = parse_suite(tiny(seeds=20_000), base_dir=ROOT)
    assert suite.seeds == tuple(range(20_000))


def test_a_seed_count_beyond_the_bound_is_refused_without_building_it() -> None:
    message = refusal(tiny(seeds=10**12))
    assert "seeds" in message and "100000" in message


def test_an_episode_count_beyond_the_bound_is_refused_without_building_it() -> None:
    assert "test_episodes: expected an integer in [1, 100000]" in refusal(
        tiny(test_episodes=10**12)
    )
    data = tiny()
    data["algorithms"][0]["eval_episodes"] = 10**12
    assert "eval_episodes: expected an integer in [1, 100000]" in refusal(data)


def test_repeated_seeds_in_a_long_list_are_named() -> None:
    message = refusal(tiny(seeds=[*range(5000), 17, 4999]))
    assert "seeds: repeated entries [17, 4999]" in message


# ---------------------------------------------------------------------------- hyperparameters (13)
ISSUE_HYPERPARAMS = [
    ("batch_size", -5, "an integer ≥ 1"),
    ("buffer_size", "lots", "an integer ≥ 1"),
    ("gamma", 5, "a number in [0, 1]"),
    ("policy", "os.system", "one of MlpPolicy"),
    ("policy_kwargs", "dict(net_arch=[-4])", "a list of layer widths ≥ 1"),
    ("train_freq", [1, "fortnight"], "[n ≥ 1, 'step' | 'episode']"),
    ("n_envs", 100_000, "an integer in [1, 64]"),
]


@pytest.mark.parametrize(("key", "value", "valid"), ISSUE_HYPERPARAMS)
def test_a_bad_hyperparameter_is_refused_at_load_naming_key_value_and_range(
    key: str, value: object, valid: str
) -> None:
    data = tiny()
    data["algorithms"][0]["hyperparams"][key] = value
    message = refusal(data)
    assert "algorithms[0] ('sac').hyperparams" in message
    assert f"{key}: " in message and valid in message


def test_an_algorithm_n_envs_beyond_the_bound_is_refused() -> None:
    data = tiny()
    data["algorithms"][0]["n_envs"] = 100_000
    assert "algorithms[0] ('sac').n_envs: expected an integer in [1, 64]" in refusal(data)


def test_the_cli_refuses_a_bad_hyperparameter_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from ortho_gym.cli import main

    suite = write_suite(tmp_path, TINY_SUITE.replace("batch_size: 32", "batch_size: -5"))
    out = tmp_path / "out"
    status = main(["benchmark", "--suite", str(suite), "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2
    assert "batch_size: -5 is invalid; expected an integer ≥ 1" in err
    assert "Traceback" not in err
    assert not out.exists()


# ---------------------------------------------------------------------------- the run's checks
@pytest.mark.parametrize(
    "key", ["train/../x", "eval/a/../../b", "/abs/path", "a//b", "a/.hidden", "a/b\x00", ""]
)
def test_a_key_that_is_not_plain_names_is_refused(tmp_path: Path, key: str) -> None:
    with pytest.raises(UnsafeNameError):
        task_directory(tmp_path, key)


def test_inside_refuses_the_root_itself_and_anything_outside_it(tmp_path: Path) -> None:
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "link").symlink_to(tmp_path)
    assert inside(tmp_path / "out", tmp_path / "out" / "a" / "b") == tmp_path / "out" / "a" / "b"
    for path in (tmp_path / "out", tmp_path / "out" / "..", tmp_path / "out" / "link" / "x"):
        with pytest.raises(UnsafeNameError, match="not inside"):
            inside(tmp_path / "out", path)
    assert safe_key("train/PlanarCircle-v2/nominal/hybrid+sac/seed_0")
