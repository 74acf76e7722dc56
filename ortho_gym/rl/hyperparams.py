"""Hyperparameters of the residual learners, in the rl-zoo3 YAML format.

A hyperparameter file maps env ids to entries, exactly as rl-zoo3's ``hyperparams/<algo>.yml``
(so the same file works with ``python -m rl_zoo3.train -conf FILE``)::

    OrthoGym/PolishSphere-v2:
      n_timesteps: !!float 2e5
      policy: 'MlpPolicy'
      learning_rate: !!float 3e-4
      buffer_size: 200000
      gamma: 0.95
      policy_kwargs: "dict(net_arch=[256, 256])"

The zoo-level keys are :data:`ZOO_KEYS` (``n_timesteps``, ``policy``, ``n_envs``,
``normalize``, ``policy_kwargs``, ``noise_type``/``noise_std``); ``learning_rate`` (and PPO's
``clip_range``) may be a number or an rl-zoo3 linear schedule ``"lin_<initial value>"``. Every
other key is an argument of the algorithm's constructor and is checked against it: an
unknown key is an error listing the valid ones, never silently dropped. ``policy_kwargs`` is
a string as in rl-zoo3 (``"dict(net_arch=[256, 256], activation_fn=nn.ReLU)"``), read by a
restricted parser (literals, ``dict(...)``, lists, ``nn.<Activation>``), not by ``eval``.

Every value is checked when the entry is read (:func:`parse_entry`, before any env is built
or any work starts): the keys of :data:`VALUE_CHECKS` against their ranges (``batch_size`` an
integer ≥ 1, ``gamma`` in [0, 1], ``train_freq`` n or [n, 'step'|'episode'], …), ``policy``
against the algorithm's policy names, ``policy_kwargs`` against the policy's constructor
(``net_arch`` a list of layer widths ≥ 1, or of the networks' lists), and ``n_envs`` at most
:data:`MAX_N_ENVS`. A refusal names the key, the value (abridged) and the valid range.
The algorithms are those of the registry :data:`ortho_gym.rl.algorithms.ALGORITHMS`.
"""

from __future__ import annotations

import ast
import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ortho_gym.untrusted import read_yaml, short_repr

from .algorithms import ALGORITHMS, algorithm_class

#: Algorithms ``ortho-gym train`` knows, by CLI name (the registry's names).
ALGOS: tuple[str, ...] = tuple(ALGORITHMS)
#: Off-policy algorithms (they have a replay buffer, saved with the checkpoints).
OFF_POLICY: frozenset[str] = frozenset(name for name, a in ALGORITHMS.items() if a.off_policy)
#: Most training envs of one run. Beyond ``THREADED_MAX_ENVS`` every env is a process
#: (measured: about 0.4 GB each, the import and one PolishSphere world), so 64 envs are
#: ~25 GB, beyond the machines this runs on; more parallelism is more runs (``--workers``,
#: Ray), not more envs per run.
MAX_N_ENVS = 64

#: Keys of an entry handled by the zoo layer rather than passed to the algorithm.
ZOO_KEYS: frozenset[str] = frozenset(
    {"n_timesteps", "policy", "n_envs", "normalize", "policy_kwargs", "noise_type", "noise_std"}
)
#: rl-zoo3 keys ``ortho-gym train`` does not implement (use rl-zoo3 itself for them).
UNSUPPORTED_ZOO_KEYS: frozenset[str] = frozenset(
    {"env_wrapper", "frame_stack", "callback", "vec_env_wrapper", "normalize_kwargs"}
)
#: Constructor arguments ``ortho-gym train`` sets itself (``residual_l2``: ``--residual-l2``,
#: kept out of the files so that they stay valid for rl-zoo3).
RESERVED_ALGO_ARGS: frozenset[str] = frozenset(
    {
        "self",
        "policy",
        "env",
        "tensorboard_log",
        "verbose",
        "seed",
        "device",
        "_init_setup_model",
        "residual_l2",
    }
)
#: Keys that accept an rl-zoo3 ``"lin_<value>"`` schedule.
SCHEDULE_KEYS: frozenset[str] = frozenset({"learning_rate", "clip_range"})

#: Built-in defaults per algorithm (used without ``--hyperparams``). The SAC entry is the
#: PolishSphere-v2 entry of ``hyperparams/ortho_gym.yml`` (see docs/residual_rl.md).
DEFAULTS: dict[str, dict[str, Any]] = {
    "sac": {
        "n_timesteps": 200_000,
        "policy": "MlpPolicy",
        "learning_rate": 3e-4,
        "buffer_size": 200_000,
        "batch_size": 256,
        "gamma": 0.95,
        "tau": 0.01,
        "train_freq": 2,
        "gradient_steps": 1,
        "learning_starts": 0,
        "ent_coef": "auto_0.1",
        "policy_kwargs": "dict(net_arch=[128, 128])",
    },
    "td3": {
        "n_timesteps": 200_000,
        "policy": "MlpPolicy",
        "learning_rate": 1e-3,
        "buffer_size": 200_000,
        "batch_size": 256,
        "gamma": 0.95,
        "learning_starts": 1000,
        "noise_type": "normal",
        "noise_std": 0.1,
        "policy_kwargs": "dict(net_arch=[256, 256])",
    },
    "crossq": {
        "n_timesteps": 200_000,
        "policy": "MlpPolicy",
        "learning_rate": 1e-3,
        "buffer_size": 200_000,
        "batch_size": 256,
        "gamma": 0.95,
        "train_freq": 2,
        "gradient_steps": 1,
        "policy_delay": 3,
        "learning_starts": 0,
        "ent_coef": "auto_0.1",
        "policy_kwargs": "dict(net_arch=dict(pi=[128, 128], qf=[128, 128]))",
    },
    "ppo": {
        "n_timesteps": 200_000,
        "policy": "MlpPolicy",
        "normalize": True,
        "learning_rate": 3e-4,
        "n_steps": 1024,
        "batch_size": 64,
        "n_epochs": 10,
        "gamma": 0.95,
        "gae_lambda": 0.95,
        "policy_kwargs": "dict(net_arch=[256, 256], log_std_init=-1.5)",
    },
}
#: sbx's SAC takes the SAC entry as it is (its keys are all sbx SAC arguments too).
DEFAULTS["sbx_sac"] = dict(DEFAULTS["sac"])


#: The entry of an algorithm without built-in defaults: the library's own defaults.
LIBRARY_DEFAULTS: dict[str, Any] = {"n_timesteps": 200_000, "policy": "MlpPolicy"}


def default_entry(algo: str) -> dict[str, Any]:
    """The built-in entry of ``algo`` (:data:`DEFAULTS`, else :data:`LIBRARY_DEFAULTS`)."""
    return dict(DEFAULTS.get(check_algo(algo), LIBRARY_DEFAULTS))


@dataclass(frozen=True)
class Hyperparams:
    """A resolved hyperparameter entry.

    Parameters
    ----------
    algo
        Algorithm name (:data:`ALGOS`).
    n_timesteps
        Training length (environment steps) the entry asks for.
    policy
        SB3 policy name (``"MlpPolicy"``).
    n_envs
        Parallel training environments the entry asks for (the CLI may override).
    normalize
        ``VecNormalize`` arguments (``norm_obs``, ``norm_reward``), or None for none.
    policy_kwargs
        The ``policy_kwargs`` string as written (rl-zoo3 syntax), or None.
    algo_kwargs
        The other constructor arguments, as written (schedules still as strings).
    noise_type, noise_std
        Action noise of an off-policy algorithm (``"normal"``/``"ornstein-uhlenbeck"``).
    source
        Where the entry came from (file and key, or ``"built-in defaults"``).
    """

    algo: str
    n_timesteps: int
    policy: str = "MlpPolicy"
    n_envs: int = 1
    normalize: Mapping[str, bool] | None = None
    policy_kwargs: str | None = None
    algo_kwargs: Mapping[str, Any] = field(default_factory=dict)
    noise_type: str | None = None
    noise_std: float = 0.1
    source: str = "built-in defaults"

    def as_json(self) -> dict[str, Any]:
        """The entry as JSON-able data (what ``config.json`` records)."""
        return {
            "algo": self.algo,
            "n_timesteps": self.n_timesteps,
            "policy": self.policy,
            "n_envs": self.n_envs,
            "normalize": dict(self.normalize) if self.normalize is not None else None,
            "policy_kwargs": self.policy_kwargs,
            "algo_kwargs": _jsonable(dict(self.algo_kwargs)),
            "noise_type": self.noise_type,
            "noise_std": self.noise_std,
            "source": self.source,
        }


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    return repr(value)


def check_algo(algo: str) -> str:
    """``algo`` lower-cased; ``ValueError`` listing :data:`ALGOS` when unknown."""
    name = str(algo).lower()
    if name not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; valid: {', '.join(ALGOS)}")
    return name


def algo_class(algo: str) -> type[Any]:
    """The class of ``algo`` (the registry's :func:`~ortho_gym.rl.algorithms.algorithm_class`)."""
    return algorithm_class(check_algo(algo))


def constructor_parameters(cls: type[Any]) -> dict[str, inspect.Parameter]:
    """The named parameters of ``cls.__init__``, following ``**kwargs`` up the MRO (a
    subclass that adds one argument and passes the rest on takes its parent's)."""
    parameters: dict[str, inspect.Parameter] = {}
    for klass in cls.__mro__:
        if "__init__" not in vars(klass) or klass is object:
            continue
        signature = inspect.signature(vars(klass)["__init__"])
        for name, parameter in signature.parameters.items():
            if parameter.kind not in (parameter.VAR_POSITIONAL, parameter.VAR_KEYWORD):
                parameters.setdefault(name, parameter)
        if not any(p.kind is p.VAR_KEYWORD for p in signature.parameters.values()):
            break
    return parameters


def algo_arguments(algo: str) -> tuple[str, ...]:
    """Constructor arguments of ``algo`` that a hyperparameter entry may set."""
    parameters = constructor_parameters(algo_class(algo))
    return tuple(p for p in parameters if p not in RESERVED_ALGO_ARGS)


def read_hyperparams_file(path: Path) -> dict[str, dict[str, Any]]:
    """The entries of an rl-zoo3 YAML file, by env id."""
    path = Path(path)
    try:
        data = read_yaml(path)
    except OSError as exc:
        raise ValueError(f"cannot read hyperparameter file {path}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML: {exc}") from exc
    except ValueError as exc:  # too big, not UTF-8, an alias bomb, a repeated key
        raise ValueError(f"{path}: {exc}") from exc
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError(f"{path}: expected a mapping of env ids to mappings of hyperparameters")
    return {str(k): dict(v) for k, v in data.items()}


def load_hyperparams(algo: str, env_id: str, path: Path | None = None) -> Hyperparams:
    """The hyperparameters of ``algo`` on ``env_id``.

    Parameters
    ----------
    algo
        Algorithm name (:data:`ALGOS`).
    env_id
        Env id; with a file, its entry must exist (as in rl-zoo3).
    path
        An rl-zoo3 YAML file, or None for the built-in :data:`DEFAULTS`. A file's entry
        replaces the defaults entirely, as in rl-zoo3 (``policy`` and ``n_timesteps`` are
        required there).

    Raises
    ------
    ValueError
        Unknown algorithm, missing entry, unknown or unsupported key, or a bad value.
    """
    algo = check_algo(algo)
    if path is None:
        entry = default_entry(algo)
        source = "built-in defaults"
    else:
        entries = read_hyperparams_file(path)
        if env_id not in entries:
            raise ValueError(
                f"{path} has no entry for {env_id!r}; its entries: {', '.join(entries) or 'none'}"
            )
        entry = entries[env_id]
        source = f"{path}:{env_id}"
        for required in ("policy", "n_timesteps"):
            if required not in entry:
                raise ValueError(f"{source}: missing required key {required!r}")
    return parse_entry(algo, entry, source)


def parse_entry(algo: str, entry: Mapping[str, Any], source: str) -> Hyperparams:
    """A :class:`Hyperparams` from the raw mapping of one YAML entry (every value checked:
    the module docstring)."""
    algo = check_algo(algo)
    unsupported = sorted(UNSUPPORTED_ZOO_KEYS & set(entry))
    if unsupported:
        raise ValueError(
            f"{source}: key(s) {unsupported} are not supported by ortho-gym train; "
            "run rl_zoo3 itself for them"
        )
    valid = algo_arguments(algo)
    unknown = sorted(str(k) for k in set(entry) - ZOO_KEYS - set(valid))
    if unknown:
        raise ValueError(
            f"{source}: unknown hyperparameter(s) {short_repr(unknown)} for {algo}; valid: "
            f"{', '.join(sorted(ZOO_KEYS))}, {', '.join(valid)}"
        )
    for key in ("action_noise", "replay_buffer_class", "rollout_buffer_class"):
        if key in entry:
            raise ValueError(f"{source}: {key!r} cannot be set from a file; use noise_type")
    check_values(algo, entry, source)
    noise_type = entry.get("noise_type")
    if noise_type is not None and (
        algo not in OFF_POLICY or noise_type not in ("normal", "ornstein-uhlenbeck")
    ):
        raise ValueError(
            f"{source}: noise_type must be 'normal' or 'ornstein-uhlenbeck' (off-policy "
            f"algorithms only), got {short_repr(noise_type)}"
        )
    policy = entry.get("policy", "MlpPolicy")
    policy_kwargs = entry.get("policy_kwargs")
    if isinstance(policy_kwargs, Mapping):
        policy_kwargs = repr(dict(policy_kwargs))
    if policy_kwargs is not None:  # fail now, not after the envs are built
        check_policy_kwargs(
            algo, policy, parse_policy_kwargs(str(policy_kwargs)), f"{source}: policy_kwargs"
        )
    algo_kwargs = {k: v for k, v in entry.items() if k not in ZOO_KEYS}
    return Hyperparams(
        algo=algo,
        n_timesteps=_timesteps(entry.get("n_timesteps", default_entry(algo)["n_timesteps"])),
        policy=str(policy),
        n_envs=int(entry.get("n_envs", 1)),
        normalize=parse_normalize(entry.get("normalize", False), source),
        policy_kwargs=None if policy_kwargs is None else str(policy_kwargs),
        algo_kwargs=algo_kwargs,
        noise_type=noise_type,
        noise_std=float(entry.get("noise_std", 0.1)),
        source=source,
    )


# ---------------------------------------------------------------------------- value checks
@dataclass(frozen=True)
class ValueCheck:
    """The valid values of one hyperparameter: ``accepts(value)``, and ``valid`` in words."""

    accepts: Callable[[Any], bool]
    valid: str


def _is_integer(value: Any, minimum: int, maximum: int | None = None) -> bool:
    """``value`` is an int (not a bool) in [minimum, maximum]."""
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        return False
    return maximum is None or value <= maximum


def _is_real(value: Any) -> bool:
    """``value`` is a finite int or float (not a bool)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _is_within(value: Any, low: float, high: float, open_low: bool = False) -> bool:
    """``value`` is a real number in [low, high] (or (low, high] with ``open_low``)."""
    return _is_real(value) and (low < value if open_low else low <= value) and value <= high


def _is_rate(value: Any) -> bool:
    """A number > 0, or rl-zoo3's linear schedule ``"lin_<v>"`` with v > 0."""
    if isinstance(value, str) and value.startswith("lin_"):
        try:
            value = float(value[4:])
        except ValueError:
            return False
    return _is_real(value) and value > 0


def _is_train_freq(value: Any) -> bool:
    """n ≥ 1 (steps), or ``[n, 'step' | 'episode']``."""
    if isinstance(value, list | tuple):
        return len(value) == 2 and _is_integer(value[0], 1) and value[1] in ("step", "episode")
    return _is_integer(value, 1)


def _is_timesteps(value: Any) -> bool:
    """An integer ≥ 1, written as a number or a number string (rl-zoo3's ``2e5``)."""
    try:
        return not isinstance(value, bool) and _timesteps(value) >= 1
    except (TypeError, ValueError, OverflowError):
        return False


def _timesteps(value: Any) -> int:
    number = float(value)
    if not number.is_integer():
        raise ValueError(f"not an integer: {value!r}")
    return int(number)


_AT_LEAST_1 = ValueCheck(lambda v: _is_integer(v, 1), "an integer ≥ 1")
_AT_LEAST_0 = ValueCheck(lambda v: _is_integer(v, 0), "an integer ≥ 0")
_RATE = ValueCheck(_is_rate, "a number > 0 or 'lin_<number > 0>'")
_UNIT = ValueCheck(lambda v: _is_within(v, 0.0, 1.0), "a number in [0, 1]")
_NON_NEGATIVE = ValueCheck(lambda v: _is_real(v) and v >= 0, "a number ≥ 0")
_POSITIVE = ValueCheck(lambda v: _is_real(v) and v > 0, "a number > 0")

#: The valid values of the hyperparameters that have a range (any algorithm that takes them).
VALUE_CHECKS: dict[str, ValueCheck] = {
    "n_timesteps": ValueCheck(_is_timesteps, "an integer ≥ 1"),
    "n_envs": ValueCheck(
        lambda v: _is_integer(v, 1, MAX_N_ENVS), f"an integer in [1, {MAX_N_ENVS}]"
    ),
    "noise_std": _NON_NEGATIVE,
    "batch_size": _AT_LEAST_1,
    "buffer_size": _AT_LEAST_1,
    "learning_starts": _AT_LEAST_0,
    "n_steps": _AT_LEAST_1,
    "n_epochs": _AT_LEAST_1,
    "policy_delay": _AT_LEAST_1,
    "target_update_interval": _AT_LEAST_1,
    "stats_window_size": _AT_LEAST_1,
    "sde_sample_freq": ValueCheck(lambda v: _is_integer(v, -1), "an integer ≥ -1 (-1: never)"),
    "gradient_steps": ValueCheck(
        lambda v: _is_integer(v, 1) or (v == -1 and not isinstance(v, bool)),
        "an integer ≥ 1, or -1 (as many as env steps)",
    ),
    "train_freq": ValueCheck(_is_train_freq, "an integer ≥ 1 or [n ≥ 1, 'step' | 'episode']"),
    "gamma": _UNIT,
    "gae_lambda": _UNIT,
    "tau": ValueCheck(lambda v: _is_within(v, 0.0, 1.0, open_low=True), "a number in (0, 1]"),
    "learning_rate": _RATE,
    "qf_learning_rate": ValueCheck(lambda v: v is None or _is_rate(v), "null or a number > 0"),
    "clip_range": _RATE,
    "clip_range_vf": ValueCheck(lambda v: v is None or _is_rate(v), "null or a number > 0"),
    "vf_coef": _NON_NEGATIVE,
    "max_grad_norm": _POSITIVE,
    "target_kl": ValueCheck(lambda v: v is None or (_is_real(v) and v > 0), "null or a number > 0"),
    "target_policy_noise": _NON_NEGATIVE,
    "target_noise_clip": _NON_NEGATIVE,
}


def check_values(algo: str, entry: Mapping[str, Any], source: str) -> None:
    """Every value of ``entry`` valid (:data:`VALUE_CHECKS`, ``ent_coef``, ``policy``, and
    for other constructor arguments the type of their default: bool, int or number);
    ``ValueError`` naming the key, the value and the valid ones otherwise."""
    parameters = constructor_parameters(algo_class(algo))
    for key, value in entry.items():
        check = VALUE_CHECKS.get(key)
        if check is None and key == "ent_coef":
            check = _ent_coef_check(parameters[key].default)
        if check is None and key == "policy":
            check = _policy_check(algo)
        if check is None and key in parameters:
            check = _default_type_check(parameters[key].default)
        if check is not None and not check.accepts(value):
            raise ValueError(
                f"{source}: {key}: {short_repr(value)} is invalid; expected {check.valid}"
            )


def _ent_coef_check(default: Any) -> ValueCheck:
    """A number ≥ 0; also ``'auto'`` / ``'auto_<v > 0>'`` where the default is ``'auto'``."""
    if not isinstance(default, str):
        return _NON_NEGATIVE

    def accepts(value: Any) -> bool:
        if isinstance(value, str) and (value == "auto" or value.startswith("auto_")):
            return value == "auto" or _is_rate(f"lin_{value[5:]}")
        return _is_real(value) and value >= 0

    return ValueCheck(accepts, "a number ≥ 0, 'auto' or 'auto_<initial value > 0>'")


def _policy_check(algo: str) -> ValueCheck:
    """One of the algorithm's policy names (its ``policy_aliases``)."""
    names = tuple(getattr(algo_class(algo), "policy_aliases", {}) or ("MlpPolicy",))
    return ValueCheck(lambda v: isinstance(v, str) and v in names, f"one of {', '.join(names)}")


def _default_type_check(default: Any) -> ValueCheck | None:
    """A value of the type of ``default`` (bool, int or a number), or None for no check."""
    if isinstance(default, bool):
        return ValueCheck(lambda v: isinstance(v, bool), "true or false")
    if isinstance(default, int):
        return ValueCheck(lambda v: _is_integer(v, -(2**63)), "an integer")
    if isinstance(default, float):
        return ValueCheck(_is_real, "a finite number")
    return None


def check_policy_kwargs(algo: str, policy: Any, kwargs: Mapping[str, Any], source: str) -> None:
    """``kwargs`` are arguments of the policy's constructor, ``net_arch`` a list of widths
    ≥ 1 (or a dict of such lists), the others of their default's type; ``ValueError``
    naming the key and the value otherwise."""
    aliases = getattr(algo_class(algo), "policy_aliases", {})
    policy_cls = aliases.get(policy) if isinstance(policy, str) else None
    if policy_cls is None:
        return  # the policy itself is refused by check_values
    parameters = constructor_parameters(policy_cls)
    valid = [p for p in parameters if p not in ("self", "observation_space", "action_space")]
    valid = [p for p in valid if p != "lr_schedule"]
    for key, value in kwargs.items():
        if key not in parameters:
            raise ValueError(
                f"{source}: unknown key {short_repr(key)} for {policy}; valid: {', '.join(valid)}"
            )
        if key == "net_arch":
            check: ValueCheck | None = ValueCheck(
                _is_net_arch, "a list of layer widths ≥ 1, or a dict of such lists (pi, qf, vf)"
            )
        elif key == "log_std_init":  # an int default (SAC's -3), a real value
            check = ValueCheck(_is_real, "a finite number")
        else:
            check = _default_type_check(parameters[key].default)
        if check is not None and not check.accepts(value):
            raise ValueError(
                f"{source}: {key}: {short_repr(value)} is invalid; expected {check.valid}"
            )


def _is_net_arch(value: Any) -> bool:
    """A list of ints ≥ 1, or a dict of such lists (one per network)."""

    def widths(layers: Any) -> bool:
        return isinstance(layers, list | tuple) and all(_is_integer(w, 1) for w in layers)

    if isinstance(value, Mapping):
        return all(isinstance(k, str) and widths(v) for k, v in value.items())
    return widths(value)


def parse_normalize(value: Any, source: str = "normalize") -> dict[str, bool] | None:
    """rl-zoo3's ``normalize``: ``true``/``false`` or a string/mapping of VecNormalize flags."""
    if value is None or value is False:
        return None
    if value is True:
        return {"norm_obs": True, "norm_reward": True}
    if isinstance(value, str):
        value = _literal(value, source)
    if not isinstance(value, Mapping) or not set(value) <= {"norm_obs", "norm_reward"}:
        raise ValueError(
            f"{source}: normalize must be true, false or a dict of norm_obs/norm_reward, "
            f"got {value!r}"
        )
    flags = {"norm_obs": True, "norm_reward": True}
    flags.update({k: bool(v) for k, v in value.items()})
    return flags


def schedule(value: Any) -> float | Callable[[float], float]:
    """A number, or rl-zoo3's ``"lin_<v>"``: a linear schedule from v (start) to 0 (end)."""
    if isinstance(value, str):
        if value.startswith("lin_"):
            try:
                initial = float(value[4:])
            except ValueError as exc:
                raise ValueError(f"bad linear schedule {value!r}") from exc
            return _LinearSchedule(initial)
        try:
            return float(value)
        except ValueError as exc:
            raise ValueError(f"expected a number or 'lin_<value>', got {value!r}") from exc
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    raise ValueError(f"expected a number or 'lin_<value>', got {value!r}")


@dataclass(frozen=True)
class _LinearSchedule:
    """progress_remaining (1 → 0) ↦ initial · progress_remaining (picklable)."""

    initial: float

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial


def algo_constructor_kwargs(params: Hyperparams, n_actions: int) -> dict[str, Any]:
    """The keyword arguments for the algorithm's constructor (schedules, noise, policy_kwargs)."""
    kwargs: dict[str, Any] = {}
    for key, value in params.algo_kwargs.items():
        if key in SCHEDULE_KEYS:
            kwargs[key] = schedule(value)
        elif key == "train_freq" and isinstance(value, list):
            kwargs[key] = (int(value[0]), str(value[1]))
        else:
            kwargs[key] = value
    if params.policy_kwargs is not None:
        kwargs["policy_kwargs"] = parse_policy_kwargs(params.policy_kwargs)
    if params.noise_type is not None:
        import numpy as np
        from stable_baselines3.common.noise import (
            NormalActionNoise,
            OrnsteinUhlenbeckActionNoise,
        )

        mean = np.zeros(n_actions)
        sigma = params.noise_std * np.ones(n_actions)
        noise_cls = (
            NormalActionNoise if params.noise_type == "normal" else (OrnsteinUhlenbeckActionNoise)
        )
        kwargs["action_noise"] = noise_cls(mean=mean, sigma=sigma)
    return kwargs


# ---------------------------------------------------------------------------- policy_kwargs
#: Activation names allowed in ``policy_kwargs`` (as ``nn.<name>`` or ``th.nn.<name>``).
ACTIVATIONS: tuple[str, ...] = ("ReLU", "Tanh", "ELU", "LeakyReLU", "SiLU", "GELU", "Softplus")


def parse_policy_kwargs(text: str) -> dict[str, Any]:
    """Read an rl-zoo3 ``policy_kwargs`` string without ``eval``.

    Accepts ``dict(key=value, ...)`` or ``{'key': value}``; values are Python literals,
    lists/tuples/dicts of them, or ``nn.<Activation>`` (:data:`ACTIVATIONS`).
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"policy_kwargs: not a Python expression: {text!r}") from exc
    value = _node_value(tree.body, text)
    if not isinstance(value, dict):
        raise ValueError(f"policy_kwargs must be a dict, got {text!r}")
    return value


def _literal(text: str, source: str) -> Any:
    try:
        return _node_value(ast.parse(text.strip(), mode="eval").body, text)
    except SyntaxError as exc:
        raise ValueError(f"{source}: cannot read {text!r}") from exc


def _node_value(node: ast.AST, text: str) -> Any:
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        operand = _node_value(node.operand, text)
        if isinstance(operand, int | float):
            return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.List):
        return [_node_value(e, text) for e in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_node_value(e, text) for e in node.elts)
    if isinstance(node, ast.Dict) and all(k is not None for k in node.keys):
        return {
            _node_value(k, text): _node_value(v, text)
            for k, v in zip(node.keys, node.values, strict=True)
            if k is not None
        }
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict":
        if node.args or any(k.arg is None for k in node.keywords):
            raise ValueError(f"policy_kwargs: only dict(key=value, ...) is supported: {text!r}")
        return {str(k.arg): _node_value(k.value, text) for k in node.keywords}
    if isinstance(node, ast.Attribute) and node.attr in ACTIVATIONS:
        owner = ast.unparse(node.value)
        if owner in ("nn", "th.nn", "torch.nn"):
            import torch.nn as nn

            return getattr(nn, node.attr)
    raise ValueError(
        f"policy_kwargs: unsupported expression {ast.unparse(node)!r} in {text!r} (literals, "
        f"dict(...), lists and nn.{{{', '.join(ACTIVATIONS)}}} only)"
    )
