"""Files replaced atomically: a reader sees the old content or the new, never a part.

Every file the package writes as a whole (JSON records, tables, traces, figures, learning
memories) goes through :func:`write_bytes_atomic`: a temporary file in the same directory,
``fsync``, then ``os.replace``.
"""

from __future__ import annotations

import json
import os
import tempfile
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
    """The JSON content of ``path``."""
    with open(path, encoding="utf-8") as handle:
        return json.load(handle)
