"""The files of an evaluation run: ``episodes.csv``, ``summary.json``, ``run.json``, traces.

* ``episodes.csv`` has one row per finished episode and controller (columns
  :data:`CSV_COLUMNS`); :class:`EpisodeWriter` appends a row and flushes it as soon as the
  episode is over, so an interrupted run keeps every episode it finished, and
  :func:`read_episodes` reads the file back (dropping a row cut short by a crash).
* ``summary.json`` holds, per env and controller, the mean, standard deviation and the 95 %
  confidence interval of the mean of every numeric metric (Student t with n − 1 degrees of
  freedom), the number of episodes and of failed episodes (:func:`summarize`).
* ``run.json`` records the configuration a directory's rows were made with; a run may resume
  into the directory only with the same configuration (:func:`check_run_record`).
* ``traces/<env>/<controller>_epNNNN.npz`` holds the per-step :class:`Trace` of an episode.

Every JSON file is written atomically (temp file in the same directory, then ``os.replace``).
A process killed while it writes one leaves its temporary file (``.<name>.<random>.tmp``);
:func:`remove_temporaries` deletes those of a run directory when it is resumed.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import warnings
import zipfile
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from scipy import stats

from ortho_gym.envs.metrics import METRIC_KEYS
from ortho_gym.files import read_json_object, write_bytes_atomic, write_json_atomic

#: Columns that identify an episode, before the metrics.
KEY_COLUMNS: tuple[str, ...] = ("env_id", "controller", "episode", "seed", "trial")
#: Columns of ``episodes.csv``: the keys, every key of ``info["metrics"]``, the episode's plant
#: (``info["plant"]`` as JSON: the perturbations that differ from the nominal plant), the
#: wall time.
CSV_COLUMNS: tuple[str, ...] = (*KEY_COLUMNS, *METRIC_KEYS, "plant", "wall_time_s")
#: Columns that hold integers.
INT_COLUMNS: frozenset[str] = frozenset({"episode", "seed", "trial"})
#: Columns that hold text (the rest are numbers).
TEXT_COLUMNS: frozenset[str] = frozenset({"env_id", "controller", "failure", "plant"})

EPISODES_FILE = "episodes.csv"
SUMMARY_FILE = "summary.json"
RUN_FILE = "run.json"
TABLE_FILE = "summary.txt"
TRACES_DIR = "traces"

#: Metrics of the printed table and their headers.
TABLE_METRICS: tuple[tuple[str, str], ...] = (
    ("rms_tangential_error_mm", "rms e_t (mm)"),
    ("rms_force_error_N", "rms Δf (N)"),
    ("contact_ratio", "contact"),
)

#: A row of ``episodes.csv`` as read back: ints, floats, strings, ``None`` for no failure.
Row = dict[str, Any]


class RunConfigMismatchError(ValueError):
    """The output directory holds results made with another configuration."""


# ---------------------------------------------------------------------------- run.json
def check_run_record(out_dir: Path, identity: Mapping[str, Any], overwrite: bool) -> bool:
    """Make ``out_dir`` ready for a run with configuration ``identity``.

    Parameters
    ----------
    out_dir
        The output directory (created if missing).
    identity
        The JSON-able configuration that makes rows comparable (seed, env arguments,
        controller parameters); see :meth:`EvaluationConfig.identity`.
    overwrite
        Delete the results of a previous run instead of resuming or refusing.

    Returns
    -------
    bool
        True when the directory already held rows of the same configuration (a resume).

    Raises
    ------
    RunConfigMismatchError
        The directory holds ``episodes.csv`` from a different (or unrecorded) configuration
        and ``overwrite`` is False.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    episodes = out_dir / EPISODES_FILE
    run_file = out_dir / RUN_FILE
    if overwrite:
        clear_results(out_dir)
        return False
    if not episodes.exists():
        return False
    if not run_file.exists():
        raise RunConfigMismatchError(
            f"{out_dir} holds {EPISODES_FILE} but no {RUN_FILE}, so its configuration is "
            "unknown; pass --overwrite to replace it or choose another --out"
        )
    previous = read_json_object(run_file).get("identity")
    current = json.loads(json.dumps(identity))
    if previous != current:
        raise RunConfigMismatchError(
            f"{out_dir} holds results of a different configuration:\n"
            f"  there: {json.dumps(previous, sort_keys=True)}\n"
            f"  now:   {json.dumps(current, sort_keys=True)}\n"
            "pass --overwrite to replace them or choose another --out"
        )
    header = _csv_header(episodes)
    if header is not None and header != list(CSV_COLUMNS):
        raise RunConfigMismatchError(
            f"{episodes} has columns {header}, expected {list(CSV_COLUMNS)} (made by another "
            "version?); pass --overwrite to replace it or choose another --out"
        )
    return True


def update_run_record(out_dir: Path, identity: Mapping[str, Any], run: Mapping[str, Any]) -> None:
    """Write ``run.json``: the identity, and the union of what was run into the directory."""
    path = Path(out_dir) / RUN_FILE
    previous = read_json_object(path) if path.exists() else {}
    envs = list(previous.get("env_ids", []))
    controllers = list(previous.get("controllers", []))
    envs += [e for e in run["env_ids"] if e not in envs]
    controllers += [c for c in run["controllers"] if c not in controllers]
    record = {
        "identity": dict(identity),
        "env_ids": envs,
        "controllers": controllers,
        "episodes": max(int(previous.get("episodes", 0)), int(run["episodes"])),
        "trials": max(int(previous.get("trials", 0)), int(run["trials"])),
        "ortho_gym_version": run.get("ortho_gym_version"),
    }
    write_json_atomic(path, record)


def clear_results(out_dir: Path) -> None:
    """Delete the files an evaluation writes into ``out_dir`` (nothing else)."""
    out_dir = Path(out_dir)
    for name in (EPISODES_FILE, SUMMARY_FILE, RUN_FILE, TABLE_FILE):
        (out_dir / name).unlink(missing_ok=True)
    for png in out_dir.glob("*.png"):
        png.unlink()
    traces = out_dir / TRACES_DIR
    if traces.is_dir():
        for trace in (*traces.glob("*/*.npz"), *traces.glob("*/*.h5")):
            trace.unlink()
        for sub in sorted(traces.glob("*"), reverse=True):
            if sub.is_dir() and not any(sub.iterdir()):
                sub.rmdir()
        if not any(traces.iterdir()):
            traces.rmdir()
    remove_temporaries(out_dir)


#: The name of a temporary file of an atomic write (:mod:`ortho_gym.files`,
#: :mod:`.datasets`, :mod:`.video`): ``.<name>.<8 random characters>.tmp`` (``.mp4``).
_TEMPORARY = re.compile(r"^\..+\.[a-z0-9_]{8}\.(tmp|mp4)$")
#: The folders of a run where files are written atomically: one per env of these.
_TEMPORARY_FOLDERS: tuple[str, ...] = (TRACES_DIR, "videos")


def remove_temporaries(out_dir: Path) -> list[Path]:
    """Delete the temporary files a killed run left in ``out_dir``; the deleted paths.

    Only while the directory is locked (no other run writes there): a temporary file is
    then always a dead process's, never one being written.
    """
    out_dir = Path(out_dir)
    folders = [out_dir, *(p for f in _TEMPORARY_FOLDERS for p in sorted(out_dir.glob(f"{f}/*")))]
    removed = []
    for folder in folders:
        if not folder.is_dir():
            continue
        for path in sorted(folder.iterdir()):
            if _TEMPORARY.match(path.name) and path.is_file():
                path.unlink()
                removed.append(path)
    return removed


# ---------------------------------------------------------------------------- episodes.csv
def _csv_header(path: Path) -> list[str] | None:
    with open(path, newline="", encoding="utf-8") as handle:
        return next(csv.reader(handle), None)


class EpisodeWriter:
    """Appends rows to ``episodes.csv``, flushing each one to disk as it is written.

    Use as a context manager; the header is written when the file is new or empty.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._handle: TextIO | None = None
        self._writer: csv.DictWriter[str] | None = None

    def __enter__(self) -> EpisodeWriter:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        _drop_partial_last_line(self.path)
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._handle = open(self.path, "a", newline="", encoding="utf-8")
        self._writer = csv.DictWriter(self._handle, fieldnames=CSV_COLUMNS)
        if new:
            self._writer.writeheader()
            self._sync()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._handle is not None:
            self._handle.close()
        self._handle = self._writer = None

    def write(self, row: Mapping[str, Any]) -> None:
        """Append one row (keys :data:`CSV_COLUMNS`; ``None`` is written as empty)."""
        if self._writer is None:
            raise RuntimeError("EpisodeWriter is not open; use it in a with block")
        missing = [c for c in CSV_COLUMNS if c not in row]
        if missing:
            raise ValueError(f"row is missing columns {missing}")
        self._writer.writerow({c: _cell(row[c]) for c in CSV_COLUMNS})
        self._sync()

    def _sync(self) -> None:
        assert self._handle is not None
        self._handle.flush()
        os.fsync(self._handle.fileno())


def _cell(value: object) -> object:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return value


def _drop_partial_last_line(path: Path) -> None:
    """Cut a last line without its newline (a row cut short by a crash)."""
    if not path.exists() or path.stat().st_size == 0:
        return
    data = path.read_bytes()
    if data.endswith(b"\n"):
        return
    cut = data.rfind(b"\n") + 1
    with open(path, "r+b") as handle:
        handle.truncate(cut)


def parse_row(raw: Mapping[str, str | None]) -> Row | None:
    """A CSV row with its cells converted, or None when it is incomplete or malformed."""
    row: Row = {}
    for column in CSV_COLUMNS:
        cell = raw.get(column)
        if cell is None:
            return None
        try:
            if column in INT_COLUMNS:
                row[column] = int(cell)
            elif column in TEXT_COLUMNS:
                row[column] = cell if (cell or column != "failure") else None
            else:
                row[column] = float(cell) if cell != "" else math.nan
        except ValueError:
            return None
    if not row["env_id"] or not row["controller"]:
        return None
    return row


def read_episodes(path: Path) -> list[Row]:
    """The rows of ``episodes.csv`` (empty when missing); malformed rows are dropped.

    When the same (env, controller, episode) appears twice the first row is kept.
    """
    path = Path(path)
    if not path.exists():
        return []
    with open(path, newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        rows: list[Row] = []
        seen: set[tuple[str, str, int]] = set()
        for raw in reader:
            row = parse_row(raw)
            if row is None:
                continue
            key = row_key(row)
            if key in seen:
                continue
            seen.add(key)
            rows.append(row)
    return rows


def row_key(row: Mapping[str, Any]) -> tuple[str, str, int]:
    """(env_id, controller, episode): what identifies a row within a run."""
    return (str(row["env_id"]), str(row["controller"]), int(row["episode"]))


# ---------------------------------------------------------------------------- summary
@dataclass(frozen=True)
class Statistic:
    """Mean, sample standard deviation and 95 % confidence interval of the mean.

    ``std`` and the interval are NaN for a single value; the interval of n values is
    mean ± t₀.₉₇₅(n − 1) · std / √n.
    """

    mean: float
    std: float
    ci95_low: float
    ci95_high: float
    n: int

    @property
    def half_width(self) -> float:
        """Half the width of the 95 % interval (NaN for n < 2)."""
        return 0.5 * (self.ci95_high - self.ci95_low)

    def as_json(self) -> dict[str, Any]:
        """JSON-able dictionary (NaN → None)."""
        return {
            "mean": _finite(self.mean),
            "std": _finite(self.std),
            "ci95": [_finite(self.ci95_low), _finite(self.ci95_high)],
            "n": self.n,
        }


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def statistic(values: Sequence[float]) -> Statistic:
    """The :class:`Statistic` of the finite ``values``."""
    data = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    n = int(data.size)
    if n == 0:
        return Statistic(math.nan, math.nan, math.nan, math.nan, 0)
    mean = float(data.mean())
    if n < 2:
        return Statistic(mean, math.nan, math.nan, math.nan, n)
    std = float(data.std(ddof=1))
    half = float(stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n)
    return Statistic(mean, std, mean - half, mean + half, n)


#: Numeric columns summarised in ``summary.json``.
NUMERIC_COLUMNS: tuple[str, ...] = tuple(
    c for c in CSV_COLUMNS if c not in TEXT_COLUMNS and c not in INT_COLUMNS
)


@dataclass(frozen=True)
class GroupSummary:
    """The figures of one env × controller."""

    env_id: str
    controller: str
    n: int
    failures: int
    failure_reasons: dict[str, int]
    metrics: dict[str, Statistic]

    def as_json(self) -> dict[str, Any]:
        """JSON-able dictionary."""
        return {
            "n": self.n,
            "failures": self.failures,
            "failure_reasons": dict(self.failure_reasons),
            "metrics": {name: s.as_json() for name, s in self.metrics.items()},
        }


def summarize(rows: Iterable[Mapping[str, Any]], order: Sequence[str] = ()) -> list[GroupSummary]:
    """One :class:`GroupSummary` per env × controller.

    Envs come in order of first appearance; controllers in the order of ``order`` (the
    others after them, in order of first appearance).
    """
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for row in rows:
        groups.setdefault((str(row["env_id"]), str(row["controller"])), []).append(row)
    envs = list(dict.fromkeys(env for env, _ in groups))
    rank = {name: k for k, name in enumerate(order)}
    keys = sorted(groups, key=lambda key: (envs.index(key[0]), rank.get(key[1], len(rank))))
    out = []
    for env_id, controller in keys:
        members = groups[(env_id, controller)]
        reasons = Counter(str(r["failure"]) for r in members if r.get("failure"))
        metrics = {c: statistic([float(r[c]) for r in members]) for c in NUMERIC_COLUMNS}
        out.append(
            GroupSummary(
                env_id,
                controller,
                len(members),
                sum(reasons.values()),
                dict(reasons),
                metrics,
            )
        )
    return out


def summary_json(groups: Sequence[GroupSummary], identity: Mapping[str, Any]) -> dict[str, Any]:
    """The content of ``summary.json``: ``{"config", "metrics", "envs": {env: {ctrl: …}}}``."""
    envs: dict[str, dict[str, Any]] = {}
    for g in groups:
        envs.setdefault(g.env_id, {})[g.controller] = g.as_json()
    return {
        "config": dict(identity),
        "metrics": list(NUMERIC_COLUMNS),
        "confidence": "95% CI of the mean, Student t with n-1 degrees of freedom",
        "envs": envs,
    }


#: The line under every table: what its "±" is.
TABLE_NOTE = (
    "mean ± half-width of its 95 % confidence interval (Student t with n − 1 degrees of "
    "freedom) over the episodes"
)


def format_table(groups: Sequence[GroupSummary]) -> str:
    """An aligned text table per env: controller × main metrics (mean ± 95 % half width)."""
    header = ["controller", "n", *(title for _, title in TABLE_METRICS), "failures"]
    blocks = []
    for env_id in dict.fromkeys(g.env_id for g in groups):
        lines = [header]
        for g in (g for g in groups if g.env_id == env_id):
            cells = [g.controller, str(g.n)]
            cells += [_mean_ci(g.metrics[name]) for name, _ in TABLE_METRICS]
            reasons = ", ".join(f"{k}×{v}" for k, v in sorted(g.failure_reasons.items()))
            cells.append(f"{g.failures}" + (f" ({reasons})" if reasons else ""))
            lines.append(cells)
        widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
        text = io.StringIO()
        text.write(f"{env_id}\n")
        for k, line in enumerate(lines):
            cells = [
                cell.ljust(w) if i in (0, len(header) - 1) else cell.rjust(w)
                for i, (cell, w) in enumerate(zip(line, widths, strict=True))
            ]
            text.write("  " + "  ".join(cells).rstrip() + "\n")
            if k == 0:
                text.write("  " + "  ".join("-" * w for w in widths) + "\n")
        blocks.append(text.getvalue())
    return "\n".join(blocks) + "\n" + TABLE_NOTE + "\n"


def _mean_ci(s: Statistic) -> str:
    if s.n == 0:
        return "-"
    if not math.isfinite(s.half_width):
        return f"{s.mean:.4g}"
    return f"{s.mean:.4g} ± {s.half_width:.2g}"


# ---------------------------------------------------------------------------- traces
#: Arrays of a :class:`Trace`, one entry per recorded policy step.
TRACE_ARRAYS: tuple[str, ...] = (
    "time",
    "tangential_error_mm",
    "normal_offset_mm",
    "force_N",
    "force_desired_N",
    "force_error_N",
    "in_contact",
    "tip",
    "tip_desired",
)


@dataclass(frozen=True)
class Trace:
    """Per-step record of one episode (the reset and every policy step after it).

    The scalar series are the ``info`` entries of the same names; ``tip`` and
    ``tip_desired`` (shape (T, 3), metres, world frame) are
    ``env.unwrapped.tip_positions()``.
    """

    env_id: str
    controller: str
    episode: int
    trial: int
    settle_time: float
    time: np.ndarray
    tangential_error_mm: np.ndarray
    normal_offset_mm: np.ndarray
    force_N: np.ndarray
    force_desired_N: np.ndarray
    force_error_N: np.ndarray
    in_contact: np.ndarray
    tip: np.ndarray
    tip_desired: np.ndarray


def trace_path(out_dir: Path, env_id: str, controller: str, episode: int) -> Path:
    """Where the trace of an episode is stored."""
    return Path(out_dir) / TRACES_DIR / env_slug(env_id) / f"{controller}_ep{episode:04d}.npz"


def sync_directory(path: Path) -> None:
    """``fsync`` the directory ``path``: the files renamed into it stay after a power cut."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_trace(out_dir: Path, trace: Trace) -> Path:
    """Store ``trace`` as a compressed ``.npz`` (atomically, its directory synced); the path."""
    path = trace_path(out_dir, trace.env_id, trace.controller, trace.episode)
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    np.savez_compressed(
        buffer,
        env_id=np.array(trace.env_id),
        controller=np.array(trace.controller),
        episode=np.array(trace.episode),
        trial=np.array(trace.trial),
        settle_time=np.array(trace.settle_time),
        **{name: np.asarray(getattr(trace, name)) for name in TRACE_ARRAYS},
    )
    write_bytes_atomic(path, buffer.getvalue())
    sync_directory(path.parent)
    return path


def read_trace(path: Path) -> Trace:
    """The :class:`Trace` stored at ``path``."""
    with np.load(path, allow_pickle=False) as data:
        return Trace(
            env_id=str(data["env_id"]),
            controller=str(data["controller"]),
            episode=int(data["episode"]),
            trial=int(data["trial"]),
            settle_time=float(data["settle_time"]),
            **{name: data[name] for name in TRACE_ARRAYS},
        )


#: What reading a damaged ``.npz`` raises (a cut file: ``BadZipFile``, ``EOFError``, …).
TRACE_ERRORS: tuple[type[Exception], ...] = (
    OSError,
    ValueError,
    KeyError,
    EOFError,
    zipfile.BadZipFile,
)


def trace_problem(path: Path) -> str | None:
    """Why the file at ``path`` is not a readable trace (``"missing"``, the error), or None."""
    if not Path(path).is_file():
        return "missing"
    try:
        read_trace(path)
    except TRACE_ERRORS as exc:
        return f"{type(exc).__name__}: {exc}"
    return None


def trace_files(out_dir: Path, env_id: str) -> dict[tuple[str, str, int], Path]:
    """The trace files of ``env_id`` in ``out_dir`` by (env id, controller, episode)."""
    folder = Path(out_dir) / TRACES_DIR / env_slug(env_id)
    files = {}
    for path in sorted(folder.glob("*.npz")):
        controller, _, episode = path.stem.rpartition("_ep")
        if controller and episode.isdigit():
            files[(env_id, controller, int(episode))] = path
    return files


def read_traces(out_dir: Path, env_id: str) -> list[Trace]:
    """Every stored trace of ``env_id``, by controller, episode.

    An unreadable file is skipped with a ``UserWarning`` naming it (a resume makes it again).
    """
    folder = Path(out_dir) / TRACES_DIR / env_slug(env_id)
    traces = []
    for path in sorted(folder.glob("*.npz")):
        try:
            traces.append(read_trace(path))
        except TRACE_ERRORS as exc:
            warnings.warn(
                f"{path} is unreadable ({type(exc).__name__}: {exc}); skipped (resuming the "
                "run makes it again)",
                UserWarning,
                stacklevel=2,
            )
    return traces


def env_slug(env_id: str) -> str:
    """A file-name form of an env id: ``OrthoGym/PolishSphere-v2`` → ``PolishSphere-v2``."""
    return env_id.rsplit("/", 1)[-1].replace(" ", "_")
