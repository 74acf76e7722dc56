"""Labels that become directory names, and the check that a directory stays under its root.

A benchmark task's key (``train/<env>/<family>/<base>+<algorithm>/seed_<s>``, see
:mod:`ortho_gym.benchmark.plan`) is a relative path under ``--out`` and ``--storage``; its
parts come from the suite file. :func:`safe_component` admits a label only when it is a
plain file name: 1 to :data:`MAX_LABEL_LENGTH` characters of :data:`LABEL_CHARACTERS`, not
starting with ``.`` or ``-`` (so never ``..``, a path separator, NUL, a newline or any
control character, a hidden file, or an option-like name). ``+`` is not a label character:
it joins the base controller and the algorithm in ``<base>+<algorithm>``, which is then
unambiguous (base controllers are registry names without ``+``).

:func:`safe_key` checks a whole key part by part, and :func:`inside` / :func:`task_directory`
resolve a key under its root and refuse anything that is not strictly inside it — the
defence in depth of code that writes, replaces or deletes a task's directory.
"""

from __future__ import annotations

import re
import string
from pathlib import Path

from ortho_gym.files import path_inside
from ortho_gym.untrusted import short_repr

#: Longest label (characters); a key's longest part (``<base>+<algorithm>``) stays far
#: below the 255 bytes of a file name.
MAX_LABEL_LENGTH = 64
#: The characters of a label.
LABEL_CHARACTERS = string.ascii_letters + string.digits + "_-."
#: What :func:`safe_component`'s refusal says is allowed.
ALLOWED = (
    f"1 to {MAX_LABEL_LENGTH} ASCII letters, digits, '_', '-' or '.', not starting with '.' or '-'"
)

_LABEL = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*")
_KEY_PART = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+\-]*")


class UnsafeNameError(ValueError):
    """A label or a key that is not a plain file name, or a path outside its root."""


def safe_component(name: object, where: str) -> str:
    """``name`` when it is a plain file name (module docstring); :class:`UnsafeNameError`
    naming ``where``, the value and the allowed characters otherwise."""
    if not isinstance(name, str) or len(name) > MAX_LABEL_LENGTH or _LABEL.fullmatch(name) is None:
        raise UnsafeNameError(
            f"{where}: {short_repr(name)} cannot be a directory name; allowed: {ALLOWED}"
        )
    return name


def safe_key(key: str, where: str = "task key") -> str:
    """``key`` when every ``/``-separated part is a plain name (``+`` allowed, joining a base
    controller and an algorithm); :class:`UnsafeNameError` naming it otherwise."""
    parts = key.split("/") if isinstance(key, str) else [key]
    for part in parts:
        if (
            not isinstance(part, str)
            or len(part) > 2 * MAX_LABEL_LENGTH + 1
            or _KEY_PART.fullmatch(part) is None
        ):
            raise UnsafeNameError(
                f"{where} {short_repr(key)}: part {short_repr(part)} is not a plain file name"
            )
    return key


def inside(root: Path, path: Path) -> Path:
    """``path`` resolved, when it lies strictly inside ``root`` (resolved: symbolic links and
    ``..`` followed); :class:`UnsafeNameError` naming both otherwise (``root`` itself too).

    The check is :func:`ortho_gym.files.path_inside`, the one every delete of a run goes
    through; this names the path in the suite's terms.
    """
    try:
        return path_inside(root, path)
    except (OSError, ValueError) as exc:  # outside, or not resolvable (e.g. an embedded NUL)
        raise UnsafeNameError(
            f"{short_repr(str(path))} is not inside {short_repr(str(root))}; refused ({exc})"
        ) from None


def task_directory(root: Path, key: str) -> Path:
    """The directory of task ``key`` under ``root``: :func:`safe_key`, then :func:`inside`."""
    return inside(root, Path(root) / safe_key(key))
