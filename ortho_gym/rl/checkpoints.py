"""Training checkpoints on disk: written atomically, complete or absent, with a fallback.

A checkpoint at N steps is ``rl_model_<N>_steps.zip`` (the model), for off-policy
algorithms ``rl_model_replay_buffer_<N>_steps.pkl``, with normalisation
``rl_model_vecnormalize_<N>_steps.pkl``, and last the manifest
``rl_model_<N>_steps.complete.json`` listing those files and their sizes. Each file is
written under a temporary name (``.partial-<pid>-<name>``) and moved into place with
:func:`os.replace`; the manifest is written only after all of them, so a checkpoint without a
manifest (a run killed while saving, a full disk) is incomplete and never used. The replay
buffers of the :data:`KEEP_REPLAY_BUFFERS` newest complete checkpoints are kept (they are
large; older ones are deleted once a newer checkpoint is complete), so ``--resume`` can fall
back from a damaged newest checkpoint to the one before (:func:`resumable_checkpoints`).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: Checkpoint file prefix: ``rl_model_<steps>_steps.zip``.
CHECKPOINT_PREFIX = "rl_model"
#: Complete checkpoints whose replay buffer is kept.
KEEP_REPLAY_BUFFERS = 2
MANIFEST_SUFFIX = ".complete.json"
_MODEL = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.zip$")


def checkpoint_file(directory: Path, steps: int, kind: str = "") -> Path:
    """The model (``kind=""``), ``replay_buffer`` or ``vecnormalize`` file at ``steps``."""
    if kind:
        return Path(directory) / f"{CHECKPOINT_PREFIX}_{kind}_{steps}_steps.pkl"
    return Path(directory) / f"{CHECKPOINT_PREFIX}_{steps}_steps.zip"


def manifest_file(directory: Path, steps: int) -> Path:
    return Path(directory) / f"{CHECKPOINT_PREFIX}_{steps}_steps{MANIFEST_SUFFIX}"


def write_atomic(path: Path, write: Callable[[str], None]) -> None:
    """Call ``write(temporary_path)`` and move the result to ``path`` (never a partial file)."""
    path = Path(path)
    temporary = path.with_name(f".partial-{os.getpid()}-{path.name}")
    try:
        write(str(temporary))
        with open(temporary, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_checkpoint(model: Any, directory: Path) -> Path:
    """Write the checkpoint of ``model`` (an SB3 algorithm) at its step count; its model path.

    Order: replay buffer, normalisation statistics, model, manifest; then the replay buffers
    beyond the :data:`KEEP_REPLAY_BUFFERS` newest complete checkpoints are deleted.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    steps = int(model.num_timesteps)
    written: list[Path] = []
    if getattr(model, "replay_buffer", None) is not None:
        buffer = checkpoint_file(directory, steps, "replay_buffer")
        write_atomic(buffer, model.save_replay_buffer)
        written.append(buffer)
    normalization = model.get_vec_normalize_env()
    if normalization is not None:
        stats = checkpoint_file(directory, steps, "vecnormalize")
        write_atomic(stats, normalization.save)
        written.append(stats)
    target = checkpoint_file(directory, steps)
    write_atomic(target, model.save)
    written.append(target)
    manifest = {"steps": steps, "files": {p.name: p.stat().st_size for p in written}}
    write_atomic(
        manifest_file(directory, steps),
        lambda tmp: Path(tmp).write_text(json.dumps(manifest, indent=1), encoding="utf-8"),
    )
    prune_replay_buffers(directory)
    return target


def _manifest(directory: Path, steps: int) -> dict[str, Any] | None:
    try:
        data = json.loads(manifest_file(directory, steps).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("files"), dict) else None


def is_complete(directory: Path, steps: int, needs: tuple[str, ...] = ()) -> bool:
    """Whether the checkpoint at ``steps`` is whole and has the companions ``needs``.

    With a manifest: every file it lists exists with its size. Without one (a checkpoint of
    an earlier version): the model zip opens and passes its CRC check. Either way each kind
    in ``needs`` (``"replay_buffer"``, ``"vecnormalize"``) must be present.
    """
    directory = Path(directory)
    model = checkpoint_file(directory, steps)
    manifest = _manifest(directory, steps)
    if manifest is not None:
        for name, size in manifest["files"].items():
            if "_replay_buffer_" in str(name) and "replay_buffer" not in needs:
                continue  # pruned on purpose: the model is whole without it
            file = directory / str(name)
            if not file.is_file() or file.stat().st_size != size:
                return False
    else:
        try:
            with zipfile.ZipFile(model) as archive:
                if archive.testzip() is not None:
                    return False
        except (OSError, zipfile.BadZipFile, EOFError):
            return False
    return model.is_file() and all(
        checkpoint_file(directory, steps, kind).is_file() for kind in needs
    )


def checkpoint_steps(directory: Path) -> list[int]:
    """Step counts of every model file present (complete or not), newest first."""
    found = []
    for path in Path(directory).glob(f"{CHECKPOINT_PREFIX}_*_steps.zip"):
        match = _MODEL.match(path.name)
        if match:
            found.append(int(match.group(1)))
    return sorted(found, reverse=True)


def resumable_checkpoints(directory: Path, needs: tuple[str, ...] = ()) -> list[tuple[int, Path]]:
    """(steps, model path) of the complete checkpoints having ``needs``, newest first."""
    return [
        (steps, checkpoint_file(directory, steps))
        for steps in checkpoint_steps(directory)
        if is_complete(directory, steps, needs)
    ]


def prune_replay_buffers(directory: Path) -> None:
    """Delete replay buffers not among the :data:`KEEP_REPLAY_BUFFERS` newest complete ones."""
    directory = Path(directory)
    complete = [s for s in checkpoint_steps(directory) if _manifest(directory, s) is not None]
    keep = {checkpoint_file(directory, s, "replay_buffer") for s in complete[:KEEP_REPLAY_BUFFERS]}
    if len(complete) < KEEP_REPLAY_BUFFERS:
        return  # until enough complete checkpoints exist, older buffers are the fallback
    for old in directory.glob(f"{CHECKPOINT_PREFIX}_replay_buffer_*_steps.pkl"):
        if old not in keep:
            with contextlib.suppress(OSError):
                old.unlink()
