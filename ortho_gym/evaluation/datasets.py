"""Episode datasets: every step of every episode of an evaluation, in HDF5 (h5py).

``ortho-gym evaluate --save-traces all`` (``--trace-rate tick`` for every physics tick instead
of every policy step) writes one file per episode,
``traces/<env>/<controller>_epNNNN.h5``, when the episode ends: into a temporary file, flushed
to disk (``fsync``), renamed into place (``os.replace``), the directory flushed, and only then
the episode's row of ``episodes.csv``. A run killed at any point thus leaves every row with its
dataset; what it leaves behind (a temporary file, a dataset whose row was not written yet) is
cleaned or made again by the resume, which also runs a finished episode again when its dataset
is missing or unreadable (an older version wrote the row first) or when a resume asks for
``--save-traces all`` that the first run did not (see :mod:`ortho_gym.evaluation.run`).
Layout of a file (one row per policy step, the reset first; with ``--trace-rate tick`` one row
per physics tick k = 1 … N, at time k·Δt, without the reset):

==================  ===========  ==========================================================
dataset             shape        content (units)
==================  ===========  ==========================================================
``time``            (T,)         time since the reset (s)
``q``, ``dq``       (T, n)       joint positions (rad) and velocities (rad/s)
``torque``          (T, n)       torque applied at the last tick of the step (N·m)
``residual_torque`` (T, n)       the residual part of it, a ⊙ τ_scale (N·m)
``base_torque``     (T, n)       the base controller's part, torque − residual (N·m)
``q_desired``,      (T, n)       the reference q_d (rad), q̇_d (rad/s)
``dq_desired``
``tip``,            (T, 3)       measured and desired tool-tip centre, world frame (m)
``tip_desired``
``force_measured_N``   (T,)      normal force as the sensor reads it (N)
``force_true_N``       (T,)      normal contact force of the simulator (N)
``force_desired_N``    (T,)      f_d (N)
``tangential_error_mm``, ``normal_offset_mm``, ``in_contact``: as in the step ``info``
==================  ===========  ==========================================================

Attributes of the file's root: ``env_id``, ``controller``, ``episode``, ``seed``, ``trial``,
``plant`` (JSON) and ``metrics`` (JSON of ``info["metrics"]``). :func:`load_traces` reads a
file or every file under a directory back as :class:`EpisodeData`, and checks a run
directory's datasets against its rows (:class:`DatasetMismatchError` naming the episodes
without a dataset and the datasets without a row).
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ortho_gym.files import publish

from .episode import STATE_KEYS, TIP_KEYS
from .results import (
    EPISODES_FILE,
    TRACES_DIR,
    Row,
    env_slug,
    read_episodes,
    row_key,
    sync_directory,
)

#: The ``info`` entries a dataset keeps for every step.
DATASET_INFO_KEYS: tuple[str, ...] = (
    "time",
    "force_measured_N",
    "force_true_N",
    "force_desired_N",
    "tangential_error_mm",
    "normal_offset_mm",
    "in_contact",
)
#: What :func:`~ortho_gym.evaluation.episode.run_episode` records for a dataset.
DATASET_KEYS: tuple[str, ...] = (*DATASET_INFO_KEYS, *STATE_KEYS, *TIP_KEYS)
#: The arrays of a dataset file: the recorded ones and the derived ``base_torque``.
DATASET_ARRAYS: frozenset[str] = frozenset({*DATASET_KEYS, "base_torque"})
#: The rates of a dataset (``--trace-rate``).
TRACE_RATES: tuple[str, ...] = ("step", "tick")
#: What :func:`load_traces` does when a run's datasets do not match its rows.
ON_MISMATCH: tuple[str, ...] = ("raise", "warn")
#: How many episodes a mismatch message names before it counts the rest.
_NAMED = 10


class DatasetMismatchError(ValueError):
    """A run directory's datasets do not match its rows (the message names the episodes)."""


@dataclass(frozen=True)
class EpisodeData:
    """One episode of a dataset: its identity, its metrics and its per-step arrays."""

    env_id: str
    controller: str
    episode: int
    seed: int
    trial: int
    plant: Mapping[str, Any]
    metrics: Mapping[str, Any]
    arrays: Mapping[str, np.ndarray]


def dataset_path(out_dir: Path, env_id: str, controller: str, episode: int) -> Path:
    """Where the dataset file of an episode goes."""
    return Path(out_dir) / TRACES_DIR / env_slug(env_id) / f"{controller}_ep{episode:04d}.h5"


def write_dataset(path: Path, data: EpisodeData) -> Path:
    """Write ``data`` to ``path`` atomically (HDF5, gzip-compressed arrays)."""
    import h5py

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as handle:
            for name in ("env_id", "controller"):
                handle.attrs[name] = getattr(data, name)
            for name in ("episode", "seed", "trial"):
                handle.attrs[name] = int(getattr(data, name))
            handle.attrs["plant"] = json.dumps(dict(data.plant), sort_keys=True)
            handle.attrs["metrics"] = json.dumps(_jsonable(data.metrics), sort_keys=True)
            for name, values in data.arrays.items():
                handle.create_dataset(name, data=np.asarray(values), compression="gzip")
        _flush_to_disk(Path(tmp))
        publish(Path(tmp), path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    sync_directory(path.parent)
    return path


def _flush_to_disk(path: Path) -> None:
    """``fsync`` a closed file, so that its content is on disk before it is renamed."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def episode_data(
    env_id: str,
    controller: str,
    episode: int,
    seed: int,
    trial: int,
    plant: Mapping[str, Any],
    metrics: Mapping[str, Any],
    recorded: Mapping[str, np.ndarray],
) -> EpisodeData:
    """The dataset of an episode recorded with :data:`DATASET_KEYS` (base torque derived)."""
    missing = [k for k in DATASET_KEYS if k not in recorded]
    if missing:
        raise ValueError(f"the episode was not recorded with {missing}; use DATASET_KEYS")
    arrays = {k: np.asarray(recorded[k]) for k in DATASET_KEYS}
    arrays["base_torque"] = arrays["torque"] - arrays["residual_torque"]
    return EpisodeData(env_id, controller, episode, seed, trial, plant, metrics, arrays)


def read_dataset(path: Path) -> EpisodeData:
    """The :class:`EpisodeData` stored at ``path`` (``ValueError`` naming a bad file)."""
    import h5py

    try:
        with h5py.File(path, "r") as handle:
            attrs = handle.attrs
            return EpisodeData(
                env_id=str(attrs["env_id"]),
                controller=str(attrs["controller"]),
                episode=int(attrs["episode"]),
                seed=int(attrs["seed"]),
                trial=int(attrs["trial"]),
                plant=json.loads(str(attrs["plant"])),
                metrics=json.loads(str(attrs["metrics"])),
                arrays={name: np.asarray(handle[name]) for name in handle},
            )
    except (OSError, KeyError, ValueError) as exc:
        raise ValueError(f"{path} is not an episode dataset file ({exc})") from exc


def dataset_problem(path: Path, row: Row, rate: str | None = None) -> str | None:
    """Why the file at ``path`` is not the dataset of the ``episodes.csv`` row ``row``, or None.

    Reads the file's attributes and array shapes only (not the arrays): a missing or
    unreadable file, an identity (env, controller, episode, seed, trial) other than the
    row's, a missing array or arrays of different lengths; with ``rate``, a dataset of the
    other rate (a step-rate dataset starts with the reset, at time 0; a tick-rate one at Δt).
    """
    import h5py

    if not Path(path).is_file():
        return "missing"
    try:
        with h5py.File(path, "r") as handle:
            attrs = handle.attrs
            identity = tuple(str(attrs[k]) for k in ("env_id", "controller"))
            numbers = tuple(int(attrs[k]) for k in ("episode", "seed", "trial"))
            lengths = {len(handle[name]) for name in DATASET_ARRAYS}
            first_time = float(handle["time"][0]) if lengths != {0} else None
    except (OSError, KeyError, ValueError, TypeError) as exc:
        return f"unreadable ({exc})"
    expected = (str(row["env_id"]), str(row["controller"]))
    expected_numbers = tuple(int(row[k]) for k in ("episode", "seed", "trial"))
    if identity != expected or numbers != expected_numbers:
        return f"of another episode ({(*identity, *numbers)}, the row: {expected_numbers})"
    if len(lengths) != 1 or first_time is None:
        return f"arrays of lengths {sorted(lengths)}"
    if rate is not None and (first_time == 0.0) != (rate == "step"):
        return f"at the {'step' if first_time == 0.0 else 'tick'} rate, {rate!r} asked"
    return None


def load_traces(path: Path, missing: str = "raise") -> list[EpisodeData]:
    """Every episode dataset in ``path`` (a ``.h5`` file, or a directory), sorted.

    For every run directory at or under ``path`` (one holding ``episodes.csv``), the
    datasets under its ``traces/`` are checked against its rows: a row without a readable
    dataset (a run with ``--save-traces first``, a dataset lost or cut short) and a dataset
    without a row (a run killed between the two) are named. ``missing="raise"`` (default)
    raises :class:`DatasetMismatchError` listing them (and every unreadable file);
    ``"warn"`` warns (``UserWarning``) and returns the readable datasets. A single file is
    read as it is (``ValueError`` naming it when it is not a dataset).
    """
    if missing not in ON_MISMATCH:
        raise ValueError(f"missing must be one of {ON_MISMATCH}, got {missing!r}")
    path = Path(path)
    if path.is_file():
        return [read_dataset(path)]
    loaded: dict[Path, EpisodeData] = {}
    problems: list[str] = []
    for file in sorted(path.rglob("*.h5")):
        try:
            loaded[file] = read_dataset(file)
        except ValueError as exc:
            problems.append(str(exc))
    for run in _run_directories(path):
        problems += _mismatches(run, loaded)
    if problems:
        text = "\n".join(problems)
        if missing == "raise":
            raise DatasetMismatchError(text)
        warnings.warn(text, UserWarning, stacklevel=2)
    return sorted(loaded.values(), key=lambda d: (d.env_id, d.controller, d.episode))


def _run_directories(path: Path) -> list[Path]:
    """The run directories at or under ``path`` (the folders that hold ``episodes.csv``)."""
    if (path / EPISODES_FILE).is_file():
        return [path]
    return sorted(csv.parent for csv in path.rglob(EPISODES_FILE) if csv.is_file())


def _mismatches(run: Path, loaded: Mapping[Path, EpisodeData]) -> list[str]:
    """What does not match between ``run``'s rows and the datasets loaded under its traces."""
    traces = run / TRACES_DIR
    have = {
        (d.env_id, d.controller, d.episode): file
        for file, d in loaded.items()
        if file.is_relative_to(traces)
    }
    rows = {row_key(r): r for r in read_episodes(run / EPISODES_FILE)}
    problems = []
    without = [key for key in rows if key not in have]
    if without:
        names = [
            f"{env} {controller} episode {episode} "
            f"({dataset_path(run, env, controller, episode).relative_to(run)})"
            for env, controller, episode in without
        ]
        problems.append(
            f"{run}: no dataset for {len(without)} of {len(rows)} rows: {_listed(names)}; "
            "resume the run with --save-traces all to make them"
        )
    orphans = [key for key in have if key not in rows]
    if orphans:
        names = [f"{e} {c} episode {i} ({have[(e, c, i)].relative_to(run)})" for e, c, i in orphans]
        problems.append(
            f"{run}: no row for {len(orphans)} dataset(s): {_listed(names)} (a run stopped "
            "between an episode's dataset and its row; resuming it writes the row)"
        )
    return problems


def _listed(names: Iterable[str]) -> str:
    """The first :data:`_NAMED` of ``names``, then how many more."""
    names = list(names)
    shown = ", ".join(names[:_NAMED])
    return shown + (f" and {len(names) - _NAMED} more" if len(names) > _NAMED else "")


def _jsonable(metrics: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        if isinstance(value, float) and not np.isfinite(value):
            out[key] = None
        else:
            out[key] = value
    return out
