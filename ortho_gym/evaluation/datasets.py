"""Episode datasets: every step of every episode of an evaluation, in HDF5 (h5py).

``ortho-gym evaluate --save-traces all`` (``--trace-rate tick`` for every physics tick instead
of every policy step) writes one file per episode,
``traces/<env>/<controller>_epNNNN.h5``, when the episode ends (atomically: a temporary file,
then ``os.replace``), so an interrupted run loses at most the running episodes, and a resumed
one writes only the missing ones. Layout of a file (one row per policy step, the reset first):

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
file or every file under a directory back as :class:`EpisodeData`.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ortho_gym.files import publish

from .episode import STATE_KEYS, TIP_KEYS
from .results import TRACES_DIR, env_slug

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
        publish(Path(tmp), path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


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


def load_traces(path: Path) -> list[EpisodeData]:
    """Every episode dataset in ``path`` (a ``.h5`` file, or a run's directory), sorted."""
    path = Path(path)
    files = [path] if path.is_file() else sorted(path.rglob("*.h5"))
    data = [read_dataset(f) for f in files]
    return sorted(data, key=lambda d: (d.env_id, d.controller, d.episode))


def _jsonable(metrics: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        if isinstance(value, float) and not np.isfinite(value):
            out[key] = None
        else:
            out[key] = value
    return out
