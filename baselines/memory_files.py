"""Reading a learning controller's memory file: one set of checks for every learning law.

A memory file is an ``.npz`` written by a learning controller's ``save``; loading checks that
it is readable (a truncated or corrupted file is a ``ValueError`` naming it, never a
``BadZipFile`` or ``EOFError``), that it holds the fields the law needs, and that it was
learned for this task (task identity, joint count, episode length, time step), with these
gains and for this robot's inertias.
"""

from __future__ import annotations

import io
import os
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ortho_gym.files import write_bytes_atomic


def read_memory_file(
    path: str | os.PathLike[str], required: Iterable[str], what: str
) -> dict[str, np.ndarray]:
    """The arrays of the memory file ``path``; ``ValueError`` naming it when unreadable.

    ``what`` names the kind of memory in the messages (``"a learning"``, ``"an ilc_paper"``).
    """
    name = str(path)
    try:
        with np.load(Path(path), allow_pickle=False) as data:
            saved = {key: data[key] for key in data.files}
    except Exception as err:  # BadZipFile, EOFError, zlib.error, OSError ...: not readable
        raise ValueError(
            f"cannot read {what} memory from {name!r} ({type(err).__name__}: {err}); "
            "delete the file to start learning afresh"
        ) from err
    missing = sorted(set(required) - set(saved))
    if missing:
        raise ValueError(f"{name!r} is not {what} memory (missing {missing})")
    return saved


def check_memory_identity(
    path: str | os.PathLike[str],
    saved: dict[str, np.ndarray],
    task_id: str,
    n: int,
    n_ticks: int,
    time_step: float,
    gains: np.ndarray,
    config_name: str,
    inertia_scale: np.ndarray,
) -> None:
    """``ValueError`` unless ``saved`` was learned for this task, these gains and inertias."""
    name = str(path)
    identity = (
        ("task_id", str(saved["task_id"]), task_id),
        ("n", int(saved["n"]), n),
        ("n_ticks", int(saved["n_ticks"]), n_ticks),
        ("time_step", float(saved["time_step"]), time_step),
    )
    for field, found, expected in identity:
        if found != expected:
            raise ValueError(
                f"{name!r} holds a memory for another task: its {field} is "
                f"{_short(found)}, this controller's is {_short(expected)}"
            )
    if saved["gains"].shape != gains.shape or not np.allclose(saved["gains"], gains):
        raise ValueError(
            f"{name!r} was learned with other {config_name} settings "
            f"{saved['gains'].tolist()}, this controller has {gains.tolist()}"
        )
    if saved["inertia_scale"].shape != inertia_scale.shape or not np.allclose(
        saved["inertia_scale"], inertia_scale
    ):
        raise ValueError(f"{name!r} was learned for a robot with other inertias")


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def write_memory_file(path: str | os.PathLike[str], arrays: Mapping[str, np.ndarray]) -> None:
    """Write ``arrays`` to the ``.npz`` ``path`` atomically (a reader never sees a part)."""
    buffer = io.BytesIO()
    np.savez(buffer, **{name: np.asarray(value) for name, value in arrays.items()})
    write_bytes_atomic(Path(path), buffer.getvalue())


class MemoryPersistence:
    """Saving after a trial, for a learning controller with memories ``_u``, ``_sigma``.

    A full disk or a read-only directory must not end the episode with an exception (its
    metrics would be lost): the update of the trial is undone instead, so that the trial
    count and the memories in the controller equal those on disk, and the error is kept in
    :attr:`save_error` (the env puts it in ``info["memory_save_error"]``) and issued as a
    ``RuntimeWarning``. Subclasses provide ``save(path)``, ``_u``, ``_sigma``, ``_trial`` and
    ``history``.
    """

    #: Why the last automatic save to ``memory_file`` failed (None after a successful one).
    save_error: str | None = None
    _u: np.ndarray
    _sigma: np.ndarray
    _trial: int
    _n: int
    _n_ticks: int
    _dt: float
    history: list[Any]
    context: Any  # the ControllerContext (its task_id)
    config: Any  # the frozen config (its gain_vector())
    inertia_scale: np.ndarray

    @property
    def trial(self) -> int:
        """Index k of the coming trial: memory updates since the memories were cleared."""
        return self._trial

    def save(self, path: str | os.PathLike[str]) -> None:
        raise NotImplementedError

    def _identity_arrays(self) -> dict[str, np.ndarray]:
        """What a saved memory records of the task, the gains, the inertias and the trial."""
        return {
            "task_id": np.array(self.context.task_id),
            "n": np.array(self._n),
            "n_ticks": np.array(self._n_ticks),
            "time_step": np.array(self._dt),
            "gains": self.config.gain_vector(),
            "inertia_scale": self.inertia_scale,
            "trial": np.array(self._trial),
        }

    def _check_identity(self, path: str | os.PathLike[str], saved: dict[str, np.ndarray]) -> None:
        """``ValueError`` unless ``saved`` was learned for this task, gains and inertias."""
        check_memory_identity(
            path,
            saved,
            self.context.task_id,
            self._n,
            self._n_ticks,
            self._dt,
            self.config.gain_vector(),
            type(self.config).__name__,
            self.inertia_scale,
        )

    def _save_or_roll_back(self, path: str, before: tuple[np.ndarray, np.ndarray, int]) -> None:
        """Save after a trial; if that fails, keep the memory the file still holds."""
        try:
            self.save(path)
        except OSError as err:
            self._u, self._sigma, self._trial = before
            if self.history:
                self.history.pop()
            self.save_error = (
                f"cannot save the learning memory to {path!r} ({type(err).__name__}: {err}); "
                f"the update of trial {self._trial} was undone, so the controller and the file "
                "agree"
            )
            warnings.warn(self.save_error, RuntimeWarning, stacklevel=3)
        else:
            self.save_error = None
