"""Files replaced atomically, and output directories locked while a run writes into them.

Every file the package writes as a whole (JSON records, tables, traces, figures, learning
memories) goes through :func:`write_bytes_atomic`: a temporary file in the same directory,
``fsync``, then ``os.replace``: a reader sees the old content or the new, never a part.
:func:`directory_lock` keeps two runs from writing into one directory at once.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically: a temp file in the same directory, fsync,
    then ``os.replace`` (readers see the old file or the new one, never a part)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def publish(tmp: Path, path: Path) -> None:
    """Move a finished temporary file onto ``path`` atomically, with the usual permissions.

    For writers that need a file name (HDF5, ffmpeg): write to a temporary file in the same
    directory, then publish it.
    """
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, path)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: Path, data: object) -> None:
    """Write ``data`` as JSON to ``path`` atomically (temp file, fsync, ``os.replace``).

    Non-finite floats are not valid JSON: callers turn them into ``None`` first
    (``allow_nan=False`` makes a forgotten one an error rather than a corrupt file).
    """
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    write_text_atomic(path, text)


def read_json(path: Path) -> Any:
    """The JSON content of ``path``; ``ValueError`` naming the file when it is not JSON."""
    try:
        with open(path, encoding="utf-8") as handle:
            return json.load(handle)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path} is not a valid JSON file ({exc})") from exc


def read_json_object(path: Path) -> dict[str, Any]:
    """The JSON object in ``path``; ``ValueError`` naming the file for anything else."""
    value = read_json(path)
    if not isinstance(value, dict):
        raise ValueError(
            f"{path} must hold a JSON object, got a {type(value).__name__}; delete it or "
            "choose another directory"
        )
    return value


def ensure_directory(path: Path, what: str = "output directory") -> Path:
    """``path`` as an existing directory (created with its parents when missing).

    ``ValueError`` naming ``what`` and the path when a file stands there or on the way to
    it, or the directory cannot be made.
    """
    path = Path(path)
    for part in (path, *path.parents):
        if part.exists() and not part.is_dir():
            where = "is a file" if part == path else f"is under {part}, which is a file"
            raise ValueError(f"{what} {path} {where}; choose a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create the {what} {path}: {exc.strerror}") from exc
    return path


def ensure_writable_directory(path: Path, what: str) -> Path:
    """``path`` as an existing directory this process can create files in (resolved).

    Checked by creating and removing a hidden temporary file there (permission bits do not
    tell for root, read-only mounts or network filesystems). ``ValueError`` naming ``what``
    and the path otherwise.
    """
    path = ensure_directory(path, what).resolve()
    try:
        fd, probe = tempfile.mkstemp(dir=path, prefix=".ortho_gym_write_test.")
    except OSError as exc:
        raise ValueError(f"{what} {path} is not writable: {exc.strerror}") from exc
    os.close(fd)
    Path(probe).unlink(missing_ok=True)
    return path


def path_inside(root: Path, relative: str | Path) -> Path:
    """``root / relative`` resolved, when it lies inside ``root`` (resolved; ``root`` itself
    excluded); ``ValueError`` naming both otherwise.

    Every directory a run deletes or replaces goes through it: a key such as ``../x``, an
    absolute path or a symbolic link out of ``root`` never reaches ``rmtree``.
    """
    base = Path(root).resolve()
    target = (base / relative).resolve()
    if target == base or not target.is_relative_to(base):
        raise ValueError(
            f"refusing {relative!r}: it resolves to {target}, outside {base}; the suite's "
            "labels must be plain names"
        )
    return target


# ---------------------------------------------------------------------------- output locks
#: Name of the lock file a run keeps in its output directory while it writes there.
LOCK_FILE = ".ortho_gym.lock"


class DirectoryLockedError(ValueError):
    """Another process is writing into the directory (its holder is named in the message)."""


_held: dict[Path, tuple[int, int]] = {}  # directory → (file descriptor, nesting depth)


@contextlib.contextmanager
def directory_lock(
    directory: Path, purpose: str, hint: str = "choose another --out"
) -> Iterator[None]:
    """Hold an advisory lock on ``directory`` (created if missing) while the block runs.

    The lock is ``flock`` on :data:`LOCK_FILE` inside the directory, released when the
    block ends or the process dies (even by ``kill -9``), so a stale lock never blocks a
    later run. The lock file records who holds it (pid, host, ``purpose``, start time); a
    second process that asks for the lock gets :class:`DirectoryLockedError` naming the
    holder at once (and ``hint``: what to do), never waits. Nested locks of one directory
    in one process are free.
    """
    import fcntl
    import socket
    import time

    path = ensure_directory(Path(directory)).resolve()
    if path in _held:
        fd, depth = _held[path]
        _held[path] = (fd, depth + 1)
        try:
            yield
        finally:
            fd, depth = _held[path]
            _held[path] = (fd, depth - 1)
        return
    fd = os.open(path / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip() or "another process"
        os.close(fd)
        raise DirectoryLockedError(
            f"{path} is being written by {holder}; wait for it to finish or {hint}"
        ) from None
    record = (
        f"pid {os.getpid()} on {socket.gethostname()} ({purpose}), since "
        f"{time.strftime('%Y-%m-%d %H:%M:%S')}"
    )
    os.ftruncate(fd, 0)
    os.pwrite(fd, record.encode("utf-8"), 0)
    _held[path] = (fd, 1)
    try:
        yield
    finally:
        del _held[path]
        os.ftruncate(fd, 0)
        os.close(fd)  # closing the descriptor releases the flock


def remove_if_abandoned(directory: Path, min_age_s: float = 0.0) -> bool:
    """Remove ``directory`` when it holds a :data:`LOCK_FILE` that no process holds, last
    written at least ``min_age_s`` seconds ago.

    The rule for scratch directories: their process keeps :func:`directory_lock` on them
    while it works there, and the kernel releases the lock when it dies (``kill -9``
    included), so an unlocked lock file marks a directory nobody will come back to. A
    directory without a lock file (being created, or not ours) or locked by a live process
    is left alone, and so is one whose lock file is younger than ``min_age_s`` (its creator
    may be between creating the lock file and locking it). Returns whether it was removed.
    """
    import fcntl
    import shutil
    import time

    try:
        fd = os.open(Path(directory) / LOCK_FILE, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return False
    try:
        if time.time() - os.fstat(fd).st_mtime < min_age_s:
            return False
        shutil.rmtree(directory, ignore_errors=True)
    finally:
        os.close(fd)
    return not Path(directory).exists()
