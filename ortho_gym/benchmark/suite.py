"""The benchmark suite: what ``ortho-gym benchmark`` trains, evaluates and compares.

A suite file (YAML) declares envs × scenario families × base controllers × algorithms ×
training seeds, the training budget, the held-out test episodes and the analytic controllers
to compare with::

    envs: [OrthoGym/PolishSphere-v2]
    env_kwargs: {duration: 4.0}          # optional: every env, every family
    families:                            # scenario names (ortho_gym.envs.scenarios)
      - coulomb_friction                 # short form
      - name: payload                    # long form, with env arguments of the family
        env_kwargs: {payload_mass: 2.0}  # (e.g. the ranges of a randomized family)
    base_controllers: [hybrid]
    algorithms:
      - name: sac                        # label of the cell; algo defaults to the name
        algo: sac
        hyperparams: {batch_size: 256}   # rl-zoo3 keys over the built-in defaults, or
        # hyperparams_file: hyperparams/ortho_gym.yml   (relative to the suite file)
        shaped_reward: {scale: 0.01, failure_penalty: 100}
        critic_warmup: 10000
        residual_l2: 5.0
        initial_std: 0.1
    seeds: [0, 1, 2, 3, 4]               # training seeds (or a count: 5 → 0..4)
    timesteps: 50000                     # training budget per run
    test_episodes: 20
    test_seed: 2000000                   # optional; episode i uses test_seed + i
    controllers: [hybrid, adaptive]      # optional; default: every orthogonalization
                                         # controller and every comparator
    learning_trials: 20                  # optional; the trials a learning controller
                                         # (ilc) learns its memory on, per training seed
    reference: hybrid                    # optional; kept for old suites (not the score's)
    model: best                          # optional; best (validation) or final model

:func:`load_suite` refuses a bad suite (unknown env, scenario, controller or algorithm, a
missing field, a wrong type, a range with min > max, a bad hyperparameter) with a
:class:`SuiteError` naming the entry, before any work starts. Scenario names are checked
against :data:`ortho_gym.envs.scenarios.SCENARIO_NAMES` as it is when the suite is loaded,
algorithm names against the registry :data:`ortho_gym.rl.algorithms.ALGORITHMS`.

What a suite file may hold is bounded, since it may come from anyone: the file is read by
:func:`ortho_gym.untrusted.read_yaml` (UTF-8, a size bound, no repeated key, no alias bomb,
bounded nesting), the labels that become directories (families and algorithms: see
:mod:`ortho_gym.benchmark.names`) are plain file names, distinct ignoring case, a seed count
is at most :data:`MAX_SEEDS` and an episode count :data:`MAX_EPISODES`, and a message
quotes a value abridged (:func:`~ortho_gym.untrusted.short_repr`) and is itself bounded.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ortho_gym.baselines.registry import BASELINE_FAMILIES
from ortho_gym.untrusted import clip, short_repr

from .names import UnsafeNameError, safe_component

#: Keys of a suite file: required, then optional.
REQUIRED_KEYS: tuple[str, ...] = (
    "envs",
    "families",
    "base_controllers",
    "algorithms",
    "seeds",
    "timesteps",
    "test_episodes",
)
OPTIONAL_KEYS: tuple[str, ...] = (
    "name",
    "env_kwargs",
    "test_seed",
    "controllers",
    "reference",
    "model",
    "learning_trials",
)
#: Keys of an algorithm entry (besides ``name``): the options ``ortho-gym train`` takes.
ALGORITHM_KEYS: tuple[str, ...] = (
    "algo",
    "hyperparams",
    "hyperparams_file",
    "shaped_reward",
    "critic_warmup",
    "residual_l2",
    "initial_std",
    "residual_init",
    "n_envs",
    "train_env_kwargs",
    "eval_freq",
    "eval_episodes",
    "checkpoint_freq",
)
#: Trials a learning controller (``ilc``) learns its memory on per training seed, by default.
DEFAULT_LEARNING_TRIALS = 20
#: Registry families of the analytic controllers compared by default.
DEFAULT_CONTROLLER_FAMILIES: tuple[str, ...] = BASELINE_FAMILIES
#: Most training seeds of a suite (a count beyond it is refused before the seeds are built).
MAX_SEEDS = 100_000
#: Most test (and validation) episodes of a suite: their seeds are built as a tuple.
MAX_EPISODES = 100_000


class SuiteError(ValueError):
    """A suite that cannot run; the message names the file and the entry (at most
    :data:`~ortho_gym.untrusted.MESSAGE_LIMIT` characters)."""

    def __init__(self, message: object) -> None:
        super().__init__(clip(str(message)))


@dataclass(frozen=True)
class Family:
    """A scenario family: the named scenario and the env arguments that go with it.

    name: the label in the results (default: the scenario). scenario: a name of
    :data:`~ortho_gym.envs.scenarios.SCENARIO_NAMES`. env_kwargs: more ``gymnasium.make``
    arguments of this family (e.g. the ranges of a randomized family).
    """

    name: str
    scenario: str
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ShapedReward:
    """``ortho-gym train --shaped-reward SCALE FAILURE_PENALTY``."""

    scale: float
    failure_penalty: float


@dataclass(frozen=True)
class Algorithm:
    """A learner and every option ``ortho-gym train`` takes.

    name: the label of the cell (``<base>+<name>`` in the results). algo: a name of the
    registry :data:`ortho_gym.rl.algorithms.ALGORITHMS` (``sac``, ``td3``, ``ppo``, …).
    hyperparams: the rl-zoo3 entry (the built-in defaults updated by the inline keys, or the
    entry of ``hyperparams_file`` for each env), resolved per env by :meth:`hyperparams_entry`.
    The other fields are :class:`~ortho_gym.rl.train.TrainConfig`'s.
    """

    name: str
    algo: str
    hyperparams: Mapping[str, Any] = field(default_factory=dict)
    hyperparams_file: Path | None = None
    shaped_reward: ShapedReward | None = None
    critic_warmup: int = 10_000
    residual_l2: float = 0.0
    initial_std: float | None = 0.1
    residual_init: bool = True
    n_envs: int = 1
    train_env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    eval_freq: int = 10_000
    eval_episodes: int = 5
    checkpoint_freq: int = 20_000

    def hyperparams_entry(self, env_id: str) -> dict[str, Any]:
        """The rl-zoo3 entry of ``env_id``: the file's entry, or the defaults with the keys."""
        from ortho_gym.rl.hyperparams import default_entry, read_hyperparams_file

        if self.hyperparams_file is not None:
            entries = read_hyperparams_file(self.hyperparams_file)
            if env_id not in entries:
                raise SuiteError(
                    f"algorithm {self.name!r}: {self.hyperparams_file} has no entry for "
                    f"{env_id!r}; its entries: {', '.join(entries) or 'none'}"
                )
            return {**entries[env_id], **dict(self.hyperparams)}
        return {**default_entry(self.algo), **dict(self.hyperparams)}


@dataclass(frozen=True)
class Suite:
    """A whole benchmark; see the module docstring for the fields."""

    name: str
    envs: tuple[str, ...]
    families: tuple[Family, ...]
    base_controllers: tuple[str, ...]
    algorithms: tuple[Algorithm, ...]
    seeds: tuple[int, ...]
    timesteps: int
    test_episodes: int
    test_seed: int
    controllers: tuple[str, ...]
    reference: str
    model: str = "best"
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    learning_trials: int = DEFAULT_LEARNING_TRIALS

    def family_kwargs(self, family: Family) -> dict[str, Any]:
        """The ``gymnasium.make`` arguments of ``family`` (suite's, family's, the scenario)."""
        return {**dict(self.env_kwargs), **dict(family.env_kwargs), "scenario": family.scenario}

    def test_seeds(self) -> tuple[int, ...]:
        """The held-out test seeds, the same for every contender."""
        return tuple(self.test_seed + i for i in range(self.test_episodes))


# ---------------------------------------------------------------------------- loading
def load_suite(path: Path, check_envs: bool = True) -> Suite:
    """Read and validate the suite file ``path`` (:class:`SuiteError` naming the entry).

    ``check_envs`` builds every env × family × base controller once, so an unknown env
    argument is refused now rather than in a worker.
    """
    import yaml

    from ortho_gym.untrusted import YamlInputError, read_yaml

    path = Path(path)
    try:
        data = read_yaml(path)
    except OSError as exc:
        raise SuiteError(f"cannot read suite file {path}: {exc}") from exc
    except YamlInputError as exc:
        raise SuiteError(f"suite file {path}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise SuiteError(f"suite file {path}: not valid YAML: {exc}") from exc
    try:
        suite = parse_suite(data, base_dir=path.parent, default_name=path.stem)
        check_hyperparams(suite)
        if check_envs:
            check_suite_envs(suite)
    except SuiteError as exc:
        raise SuiteError(f"suite file {path}: {exc}") from exc
    return suite


def parse_suite(data: object, base_dir: Path, default_name: str = "suite") -> Suite:
    """A :class:`Suite` from the parsed YAML ``data`` (names and types checked)."""
    import ortho_gym
    from ortho_gym.baselines.registry import controller_entry, controller_names
    from ortho_gym.envs.scenarios import SCENARIO_NAMES
    from ortho_gym.evaluation.results import env_slug
    from ortho_gym.rl.envs import TEST_SEED_START, TRAIN_SEED_LIMIT, VALIDATION_SEED_START

    top = _mapping(data, "the suite")
    missing = [k for k in REQUIRED_KEYS if k not in top]
    if missing:
        raise SuiteError(f"missing field(s) {missing}; a suite needs {list(REQUIRED_KEYS)}")
    unknown = sorted(set(top) - set(REQUIRED_KEYS) - set(OPTIONAL_KEYS))
    if unknown:
        raise SuiteError(
            f"unknown field(s) {unknown}; valid: {', '.join((*REQUIRED_KEYS, *OPTIONAL_KEYS))}"
        )
    envs = _names(top["envs"], "envs")
    for k, env_id in enumerate(envs):
        if env_id not in ortho_gym.ENV_IDS:
            raise SuiteError(
                f"envs[{k}]: unknown env id {short_repr(env_id)}; valid: "
                f"{', '.join(ortho_gym.ENV_IDS)}"
            )
        _label(env_slug(env_id), f"envs[{k}]")
    env_kwargs = _env_kwargs(top.get("env_kwargs", {}), "env_kwargs")
    families = tuple(
        _family(entry, f"families[{k}]", SCENARIO_NAMES)
        for k, entry in enumerate(_list(top["families"], "families"))
    )
    _distinct([f.name for f in families], "families", fold_case=True)
    known = controller_names()
    base_controllers = _names(top["base_controllers"], "base_controllers")
    for k, name in enumerate(base_controllers):
        if name not in known:
            raise SuiteError(
                f"base_controllers[{k}]: unknown controller {short_repr(name)}; valid: "
                f"{', '.join(known)}"
            )
        _label(name, f"base_controllers[{k}]")
        if controller_entry(name).learns_across_episodes:
            raise SuiteError(
                f"base_controllers[{k}]: {name!r} learns across episodes, so a residual on it "
                "would learn on the test episodes; the benchmark compares it as a controller "
                "(its memory learned on training trials, evaluated frozen), not as a base"
            )
    if "controllers" in top:
        controllers = _names(top["controllers"], "controllers")
    else:
        controllers = controller_names(DEFAULT_CONTROLLER_FAMILIES)
    for k, name in enumerate(controllers):
        if name not in known:
            raise SuiteError(
                f"controllers[{k}]: unknown controller {short_repr(name)}; valid: "
                f"{', '.join(known)}"
            )
        _label(name, f"controllers[{k}]")
    reference = _string(top.get("reference", "hybrid"), "reference")
    if reference not in known:
        raise SuiteError(
            f"reference: unknown controller {short_repr(reference)}; valid: {', '.join(known)}"
        )
    if reference not in controllers:
        controllers = (reference, *controllers)
    algorithms = tuple(
        _algorithm(entry, f"algorithms[{k}]", base_dir)
        for k, entry in enumerate(_list(top["algorithms"], "algorithms"))
    )
    _distinct([a.name for a in algorithms], "algorithms", fold_case=True)
    seeds = _seeds(top["seeds"])
    timesteps = _integer(top["timesteps"], "timesteps", minimum=1)
    test_episodes = _integer(top["test_episodes"], "test_episodes", minimum=1, maximum=MAX_EPISODES)
    test_seed = _integer(top.get("test_seed", TEST_SEED_START), "test_seed", minimum=0)
    longest_validation = max(a.eval_episodes for a in algorithms)
    held_out = range(test_seed, test_seed + test_episodes)
    if held_out.start < TRAIN_SEED_LIMIT or (
        held_out.start < VALIDATION_SEED_START + longest_validation
        and VALIDATION_SEED_START < held_out.stop
    ):
        raise SuiteError(
            f"test_seed: the test seeds {held_out.start}..{held_out.stop - 1} overlap the "
            f"training seeds [0, {TRAIN_SEED_LIMIT}) or the validation seeds "
            f"{VALIDATION_SEED_START}..{VALIDATION_SEED_START + longest_validation - 1}; "
            f"use the test range (default {TEST_SEED_START})"
        )
    model = _string(top.get("model", "best"), "model")
    if model not in ("best", "final"):
        raise SuiteError(f"model: must be 'best' or 'final', got {short_repr(model)}")
    name = _string(top.get("name", default_name), "name")
    learning_trials = _integer(
        top.get("learning_trials", DEFAULT_LEARNING_TRIALS), "learning_trials", minimum=1
    )
    return Suite(
        name=name,
        envs=envs,
        families=families,
        base_controllers=base_controllers,
        algorithms=algorithms,
        seeds=seeds,
        timesteps=timesteps,
        test_episodes=test_episodes,
        test_seed=test_seed,
        controllers=controllers,
        reference=reference,
        model=model,
        env_kwargs=env_kwargs,
        learning_trials=learning_trials,
    )


def check_suite_envs(suite: Suite) -> None:
    """Build every env × family × base controller once (:class:`SuiteError` naming it)."""
    from ortho_gym.rl.envs import check_env_kwargs

    for env_id in suite.envs:
        for family in suite.families:
            for base in suite.base_controllers:
                kwargs = suite.family_kwargs(family)
                try:
                    check_env_kwargs(env_id, base, kwargs)
                    for algorithm in suite.algorithms:
                        if algorithm.train_env_kwargs:
                            check_env_kwargs(
                                env_id, base, {**kwargs, **dict(algorithm.train_env_kwargs)}
                            )
                except (ValueError, TypeError) as exc:
                    raise SuiteError(
                        f"families entry {family.name!r} on {env_id} with base {base!r}: {exc}"
                    ) from exc


# ---------------------------------------------------------------------------- entries
def _family(entry: object, where: str, scenarios: Sequence[str]) -> Family:
    if isinstance(entry, str):
        entry = {"name": entry}
    data = _mapping(entry, where)
    unknown = sorted(set(data) - {"name", "scenario", "env_kwargs"})
    if unknown:
        raise SuiteError(
            f"{where}: unknown field(s) {short_repr(unknown)}; valid: name, scenario, env_kwargs"
        )
    if "name" not in data:
        raise SuiteError(f"{where}: missing field 'name'")
    name = _label(data["name"], f"{where}.name")
    scenario = _string(data.get("scenario", name), f"{where} ({name!r}).scenario")
    if scenario not in scenarios:
        raise SuiteError(
            f"{where} ({name!r}): unknown scenario {short_repr(scenario)}; valid: "
            f"{', '.join(scenarios)}"
        )
    kwargs = _env_kwargs(data.get("env_kwargs", {}), f"{where} ({name!r}).env_kwargs")
    return Family(name=name, scenario=scenario, env_kwargs=kwargs)


def _algorithm(entry: object, where: str, base_dir: Path) -> Algorithm:
    from ortho_gym.rl.algorithms import ALGORITHMS
    from ortho_gym.rl.hyperparams import ALGOS, MAX_N_ENVS, parse_entry

    data = _mapping(entry, where)
    if "name" not in data:
        raise SuiteError(f"{where}: missing field 'name'")
    name = _label(data["name"], f"{where}.name")
    label = f"{where} ({name!r})"
    unknown = sorted(set(data) - {"name", *ALGORITHM_KEYS})
    if unknown:
        raise SuiteError(
            f"{label}: unknown field(s) {short_repr(unknown)}; valid: name, "
            f"{', '.join(ALGORITHM_KEYS)}"
        )
    algo = _string(data.get("algo", name), f"{label}.algo")
    if algo not in ALGOS:
        raise SuiteError(
            f"{label}: unknown algorithm {short_repr(algo)}; valid: {', '.join(ALGOS)}"
        )
    hyperparams = dict(_mapping(data.get("hyperparams", {}), f"{label}.hyperparams"))
    file = data.get("hyperparams_file")
    hyperparams_file = None
    if file is not None:
        hyperparams_file = Path(_string(file, f"{label}.hyperparams_file"))
        if not hyperparams_file.is_absolute():
            hyperparams_file = base_dir / hyperparams_file
        if not hyperparams_file.is_file():
            raise SuiteError(f"{label}.hyperparams_file: no file at {hyperparams_file}")
    shaped = data.get("shaped_reward")
    shaped_reward = None
    if shaped is not None:
        shaped_data = _mapping(shaped, f"{label}.shaped_reward")
        if set(shaped_data) != {"scale", "failure_penalty"}:
            raise SuiteError(
                f"{label}.shaped_reward: needs exactly 'scale' and 'failure_penalty', got "
                f"{short_repr(sorted(shaped_data))}"
            )
        shaped_reward = ShapedReward(
            scale=_number(shaped_data["scale"], f"{label}.shaped_reward.scale", positive=True),
            failure_penalty=_number(
                shaped_data["failure_penalty"], f"{label}.shaped_reward.failure_penalty"
            ),
        )
        if shaped_reward.failure_penalty < 0:
            raise SuiteError(f"{label}.shaped_reward.failure_penalty: must be ≥ 0")
    initial_std = data.get("initial_std", 0.1)
    residual_init = data.get("residual_init", True)
    if not isinstance(residual_init, bool):
        raise SuiteError(
            f"{label}.residual_init: must be true or false, got {short_repr(residual_init)}"
        )
    residual_l2 = _number(data.get("residual_l2", 0.0), f"{label}.residual_l2")
    anchored = [a.name for a in ALGORITHMS.values() if a.residual_l2]
    if residual_l2 < 0 or (residual_l2 > 0 and algo not in anchored):
        raise SuiteError(f"{label}.residual_l2: must be ≥ 0, and is for {', '.join(anchored)} only")
    algorithm = Algorithm(
        name=name,
        algo=algo,
        hyperparams=hyperparams,
        hyperparams_file=hyperparams_file,
        shaped_reward=shaped_reward,
        critic_warmup=_integer(data.get("critic_warmup", 10_000), f"{label}.critic_warmup", 0),
        residual_l2=residual_l2,
        initial_std=None
        if initial_std is None
        else _number(initial_std, f"{label}.initial_std", positive=True),
        residual_init=residual_init,
        n_envs=_integer(data.get("n_envs", 1), f"{label}.n_envs", minimum=1, maximum=MAX_N_ENVS),
        train_env_kwargs=_env_kwargs(data.get("train_env_kwargs", {}), f"{label}.train_env_kwargs"),
        eval_freq=_integer(data.get("eval_freq", 10_000), f"{label}.eval_freq", minimum=1),
        eval_episodes=_integer(
            data.get("eval_episodes", 5), f"{label}.eval_episodes", minimum=1, maximum=MAX_EPISODES
        ),
        checkpoint_freq=_integer(
            data.get("checkpoint_freq", 20_000), f"{label}.checkpoint_freq", minimum=1
        ),
    )
    try:
        if hyperparams_file is None:
            parse_entry(algo, algorithm.hyperparams_entry(""), f"{label}.hyperparams")
    except ValueError as exc:
        raise SuiteError(str(exc)) from exc
    return algorithm


def check_hyperparams(suite: Suite) -> None:
    """Parse every algorithm's entry for every env (:class:`SuiteError` naming it)."""
    from ortho_gym.rl.hyperparams import parse_entry

    for algorithm in suite.algorithms:
        for env_id in suite.envs:
            source = f"algorithm {algorithm.name!r} on {env_id}"
            try:
                parse_entry(algorithm.algo, algorithm.hyperparams_entry(env_id), source)
            except SuiteError:
                raise
            except ValueError as exc:
                raise SuiteError(str(exc)) from exc


def check_ranges(kwargs: Mapping[str, Any], where: str) -> None:
    """A range (``{min: a, max: b}``, or ``[a, b]`` under a key ending in ``_range``) has
    a ≤ b; :class:`SuiteError` naming the entry otherwise."""
    for key, value in kwargs.items():
        bounds: tuple[object, object] | None = None
        if isinstance(value, Mapping) and set(value) == {"min", "max"}:
            bounds = (value["min"], value["max"])
        elif key.endswith("_range") and isinstance(value, list | tuple) and len(value) == 2:
            bounds = (value[0], value[1])
        if bounds is None:
            continue
        low = _number(bounds[0], f"{where}.{key} (min)")
        high = _number(bounds[1], f"{where}.{key} (max)")
        if low > high:
            raise SuiteError(f"{where}.{key}: a range with min {low} > max {high}")


# ---------------------------------------------------------------------------- values
def _mapping(value: object, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise SuiteError(f"{where}: expected a mapping, got {short_repr(value)}")
    return value


def _list(value: object, where: str) -> list[Any]:
    if not isinstance(value, list) or not value:
        raise SuiteError(f"{where}: expected a non-empty list, got {short_repr(value)}")
    return value


def _string(value: object, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise SuiteError(f"{where}: expected a non-empty string, got {short_repr(value)}")
    return value


def _label(value: object, where: str) -> str:
    """A label that becomes a directory name (:func:`~.names.safe_component`)."""
    try:
        return safe_component(_string(value, where), where)
    except UnsafeNameError as exc:
        raise SuiteError(str(exc)) from None


def _names(value: object, where: str) -> tuple[str, ...]:
    names = tuple(_string(v, f"{where}[{k}]") for k, v in enumerate(_list(value, where)))
    _distinct(list(names), where)
    return names


def _distinct(names: Sequence[Any], where: str, fold_case: bool = False) -> None:
    """No entry twice (O(n)); with ``fold_case``, not even in another case (on a
    case-insensitive filesystem two such labels would share a directory)."""
    groups: dict[Any, list[Any]] = {}
    for name in names:
        groups.setdefault(name.casefold() if fold_case else name, []).append(name)
    repeated = sorted({n for group in groups.values() if len(group) > 1 for n in group})
    if repeated:
        note = " (compared ignoring case)" if len(set(repeated)) > 1 and fold_case else ""
        raise SuiteError(f"{where}: repeated entries {short_repr(repeated)}{note}")


def _seeds(value: object) -> tuple[int, ...]:
    """The training seeds: a count n (0..n-1, n ≤ :data:`MAX_SEEDS`) or a list of distinct
    integers in [0, 2**31)."""
    if isinstance(value, int) and not isinstance(value, bool):
        return tuple(range(_integer(value, "seeds", minimum=1, maximum=MAX_SEEDS)))
    raw = _list(value, "seeds")
    if len(raw) > MAX_SEEDS:
        raise SuiteError(f"seeds: {len(raw)} seeds; at most {MAX_SEEDS}")
    seeds = tuple(
        _integer(s, f"seeds[{k}]", minimum=0, maximum=2**31 - 1) for k, s in enumerate(raw)
    )
    _distinct(list(seeds), "seeds")
    return seeds


def _integer(value: object, where: str, minimum: int, maximum: int | None = None) -> int:
    if isinstance(value, float) and value.is_integer():
        value = int(value)  # YAML's 5e4 is a float
    if (
        not isinstance(value, int)
        or isinstance(value, bool)
        or value < minimum
        or (maximum is not None and value > maximum)
    ):
        bound = f"≥ {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise SuiteError(f"{where}: expected an integer {bound}, got {short_repr(value)}")
    return value


def _number(value: object, where: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise SuiteError(f"{where}: expected a finite number, got {short_repr(value)}")
    if positive and value <= 0:
        raise SuiteError(f"{where}: expected a number > 0, got {short_repr(value)}")
    return float(value)


def _env_kwargs(value: object, where: str) -> dict[str, Any]:
    from ortho_gym.rl.envs import RESERVED_ENV_KWARGS

    kwargs = dict(_mapping(value, where))
    reserved = sorted((RESERVED_ENV_KWARGS | {"scenario"}) & set(kwargs))
    if reserved:
        raise SuiteError(
            f"{where}: {reserved} are set by the benchmark (families name the scenario, "
            "base_controllers the controller)"
        )
    check_ranges(kwargs, where)
    if "plant_ranges" in kwargs:
        check_plant_ranges(kwargs["plant_ranges"], f"{where}.plant_ranges")
    return kwargs


def check_plant_ranges(value: object, where: str) -> None:
    """``plant_ranges`` = {quantity: [low, high]}: two finite numbers (not strings, not
    booleans) with low ≤ high each; :class:`SuiteError` naming the quantity otherwise.
    (Which quantities a family draws is checked when its env is built.)"""
    for quantity, bounds in _mapping(value, where).items():
        entry = f"{where}.{quantity}"
        if not isinstance(bounds, list | tuple) or len(bounds) != 2:
            raise SuiteError(f"{entry}: expected two numbers [low, high], got {short_repr(bounds)}")
        try:
            low = _number(bounds[0], f"{entry} (low)")
            high = _number(bounds[1], f"{entry} (high)")
        except SuiteError as exc:
            raise SuiteError(f"{exc}; a range is two numbers [low, high]") from None
        if low > high:
            raise SuiteError(f"{entry}: a range with low {low} > high {high}")
