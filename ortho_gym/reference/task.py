"""A task definition and the reference it produces: x_d, q_d, q̇_d, q̈_d, f_d, F_d on the tick grid.

A :class:`TaskSpec` is a frozen, hashable description (robot, surface, path in the surface's
chart, time scaling, force profile, tick length, preferred posture). :func:`build_reference`
turns it into a :class:`Reference`:

1. u, v (m) = path(s(t)), s(t) the time scaling, t_k = k·Δt for k = 0 … N−1;
2. x_d(t) = chart_r(u, v): the point of the *tip-centre* surface (workpiece offset by the tip
   radius r) at those chart coordinates, so φ_r(x_d) = 0;
   ẋ_d by central differences in t with a step of 1e-5 s (the chart is smooth, so this is
   accurate to ~1e-9 m/s);
3. q_d, q̇_d by inverse kinematics along the path (:func:`ortho_gym.reference.ik.track_path`),
   q̈_d = dq̇_d/dt by second-order finite differences on the tick grid;
4. f_d(t) from the force profile (given the path's pen signal), F_d(t) = ∫₀ᵗ f_d dτ by the
   trapezoidal rule (the environments integrate the measured force with the same rule);
5. the joint-space force of the paper: eq. (1) writes the contact as J_φᵀ f with J_φ a *unit*
   row in joint space, so the paper's f is the magnitude of the joint torque vector the
   contact exerts, f_φ = ‖J_xᵀ∇φ‖ f_tip (N·m), not the tip force f_tip (N). The reference
   carries ν_d(t) = ‖J_xᵀ(q_d)∇φ(x_d)‖ (m/rad), f_φ,d = ν_d f_d and F_φ,d = ∫ f_φ,d dt, which
   the orthogonalization controllers use (they convert the measured tip force with ν(q)).

References are cached in memory and on disk (``$ORTHO_GYM_CACHE`` or
``~/.cache/ortho_gym/references``, one ``.npz`` per task, written atomically), keyed by the
*content* of every input (:func:`task_content_key`): the robot's URDF bytes and the meshes it
names, the definition of the surface, path, timing and force (for an object of the user's own
class: its ``cache_key()`` if it has one, else its repr and its class's source), and a hash of
the source code of the reference, surface and robot packages — so editing any of them never
serves a stale reference. A task part without a reproducible key (its repr holds an object
address, or its class has no readable source) is cached in memory only.

Both caches are least-recently-used with a size bound: ``$ORTHO_GYM_CACHE_MEMORY_MB`` (default
128) and ``$ORTHO_GYM_CACHE_DISK_MB`` (default 512). A cache file that cannot be read (a
truncated or corrupted ``.npz``) is removed, logged once (``logging`` warning) and recomputed.
``build_reference(..., use_cache=False)`` and ``gymnasium.make(..., use_cache=False)`` bypass
both caches.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import inspect
import logging
import math
import os
import tempfile
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from ortho_gym.reference.ik import IKError, solve_position, track_path
from ortho_gym.surfaces.base import Surface
from ortho_gym.type_aliases import Array, JointVector

if TYPE_CHECKING:
    from ortho_gym.robot.model import RobotModel
    from ortho_gym.robot.spec import RobotSpec

CACHE_FORMAT = 2


class PathLike(Protocol):
    """A 2-D path in chart coordinates (see ``ortho_gym.reference.paths``)."""

    @property
    def length(self) -> float: ...

    def evaluate(self, s: Array): ...  # -> PathSample


class TimingLike(Protocol):
    """A time scaling s(t) (see ``ortho_gym.reference.timing``)."""

    @property
    def duration(self) -> float: ...

    def evaluate(self, t: Array) -> tuple[Array, Array, Array]: ...


class ForceLike(Protocol):
    """A force profile f_d(t) (see ``ortho_gym.reference.force``)."""

    def evaluate(self, t: Array, pen: Array | None = None) -> tuple[Array, Array]: ...


@dataclass(frozen=True)
class TaskSpec:
    """A contact task: follow ``path`` on ``surface`` with ``robot`` while pressing ``force``.

    Parameters
    ----------
    robot:
        A :class:`~ortho_gym.robot.spec.RobotSpec`.
    surface:
        The workpiece surface (the one the controllers know); its chart carries the path.
    path, timing, force:
        Path in chart coordinates (m), time scaling (its ``duration`` is the task length, s),
        normal-force profile f_d (N).
    time_step:
        Tick length Δt (s) of the reference grid; the simulator and controllers use the same.
    posture:
        Preferred posture (rad) for the redundancy resolution; ``None`` = the robot's home.
    """

    robot: RobotSpec
    surface: Surface
    path: PathLike
    timing: TimingLike
    force: ForceLike
    time_step: float = 1e-3
    posture: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.time_step) and 0 < self.time_step <= 0.01):
            raise ValueError(f"time_step must be in (0, 0.01] s, got {self.time_step!r}")

    @property
    def duration(self) -> float:
        """Task length T (s)."""
        return float(self.timing.duration)

    @property
    def n_ticks(self) -> int:
        """Number of reference samples N = round(T/Δt) + 1."""
        return round(self.duration / self.time_step) + 1


@dataclass(frozen=True)
class ReferencePoint:
    """The reference at one tick (joint vectors are (n,) arrays)."""

    time: float  #: t (s)
    q: JointVector  #: q_d (rad)
    dq: JointVector  #: q̇_d (rad/s)
    ddq: JointVector  #: q̈_d (rad/s²)
    force: float  #: f_d (N)
    impulse: float  #: F_d (N·s)
    position: Array  #: x_d, tip centre (m)
    normal: Array  #: unit surface normal at x_d
    pen: float  #: 1 while working, 0 on connecting moves
    normal_gain: float  #: ν_d = ‖J_xᵀ(q_d)∇φ(x_d)‖ (m/rad)
    joint_force: float  #: f_φ,d = ν_d f_d (N·m)
    joint_impulse: float  #: F_φ,d = ∫ f_φ,d dt (N·m·s)


@dataclass(frozen=True, eq=False)
class Reference:
    """Reference arrays on the tick grid t_k = k·Δt (row k is tick k)."""

    time: Array  #: (N,) s
    q: Array  #: (N, n) rad
    dq: Array  #: (N, n) rad/s
    ddq: Array  #: (N, n) rad/s²
    position: Array  #: (N, 3) tip-centre x_d, m
    velocity: Array  #: (N, 3) ẋ_d, m/s
    normal: Array  #: (N, 3) unit normal ∇φ(x_d)
    uv: Array  #: (N, 2) chart coordinates, m
    force: Array  #: (N,) f_d, N
    force_rate: Array  #: (N,) ḟ_d, N/s
    impulse: Array  #: (N,) F_d, N·s
    pen: Array  #: (N,)
    normal_gain: Array  #: (N,) ν_d, m/rad
    joint_force: Array  #: (N,) f_φ,d, N·m
    joint_impulse: Array  #: (N,) F_φ,d, N·m·s
    time_step: float = field(default=1e-3)

    def __post_init__(self) -> None:
        # shared by every env of the process (the memory cache): read-only, so that no env
        # can change another's reference, and the per-tick scalars below cannot go stale
        for value in self.__dict__.values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    @property
    def n_ticks(self) -> int:
        return int(self.time.shape[0])

    @functools.cached_property
    def _tick_scalars(self) -> list[tuple[float, ...]]:
        """Per tick (t, f_d, F_d, pen, ν_d, f_φ,d, F_φ,d) as Python floats, for :meth:`point`."""
        columns = (self.time, self.force, self.impulse, self.pen, self.normal_gain,
                   self.joint_force, self.joint_impulse)  # fmt: skip
        return list(zip(*(c.tolist() for c in columns), strict=True))

    def point(self, tick: int) -> ReferencePoint:
        """The reference at tick ``tick`` (clamped to the last sample after the end).

        Called at every tick, so it skips the frozen dataclass's ``__init__`` (twelve
        ``object.__setattr__`` calls), fills the new instance's ``__dict__`` directly, and
        takes the scalars from a per-tick list of Python floats made on the first call
        (``float(array[k])`` seven times cost 3 µs a tick).
        """
        k = min(max(tick, 0), self.time.shape[0] - 1)
        time, force, impulse, pen, normal_gain, joint_force, joint_impulse = self._tick_scalars[k]
        point = object.__new__(ReferencePoint)
        point.__dict__.update(
            time=time,
            q=self.q[k],
            dq=self.dq[k],
            ddq=self.ddq[k],
            force=force,
            impulse=impulse,
            position=self.position[k],
            normal=self.normal[k],
            pen=pen,
            normal_gain=normal_gain,
            joint_force=joint_force,
            joint_impulse=joint_impulse,
        )
        return point

    def arrays(self) -> dict[str, Array]:
        return {
            name: getattr(self, name)
            for name in (
                "time", "q", "dq", "ddq", "position", "velocity", "normal", "uv",
                "force", "force_rate", "impulse", "pen", "normal_gain", "joint_force",
                "joint_impulse",
            )
        }  # fmt: skip


#: Default bound of the in-memory reference cache, MB (``$ORTHO_GYM_CACHE_MEMORY_MB``).
DEFAULT_MEMORY_CACHE_MB = 128.0
#: Default bound of the on-disk reference cache, MB (``$ORTHO_GYM_CACHE_DISK_MB``).
DEFAULT_DISK_CACHE_MB = 512.0

_log = logging.getLogger(__name__)
_MEMORY_CACHE: OrderedDict[object, Reference] = OrderedDict()
_REPORTED: set[str] = set()


def _limit_mb(variable: str, default: float) -> float:
    """A cache bound (MB) from the environment variable ``variable``, else ``default``."""
    text = os.environ.get(variable)
    if text is None or not text.strip():
        return default
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"${variable}={text!r} must be a number of megabytes ≥ 0") from None
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"${variable}={text!r} must be a number of megabytes ≥ 0")
    return value


def memory_cache_limit() -> int:
    """Bound of the in-memory cache, bytes: ``$ORTHO_GYM_CACHE_MEMORY_MB`` (default 128 MB)."""
    return int(_limit_mb("ORTHO_GYM_CACHE_MEMORY_MB", DEFAULT_MEMORY_CACHE_MB) * 1e6)


def disk_cache_limit() -> int:
    """Bound of the on-disk cache, bytes: ``$ORTHO_GYM_CACHE_DISK_MB`` (default 512 MB)."""
    return int(_limit_mb("ORTHO_GYM_CACHE_DISK_MB", DEFAULT_DISK_CACHE_MB) * 1e6)


def _cache_dir() -> Path:
    root = os.environ.get("ORTHO_GYM_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "ortho_gym"
    return base / "references"


@functools.cache
def _code_fingerprint() -> str:
    """Hash of the source of every module a reference depends on.

    Part of the disk-cache key, so that a change to the IK, the paths, the surfaces or the
    robot models never serves a stale reference.
    """
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for package in ("reference", "surfaces", "robot"):
        for source in sorted((root / package).glob("*.py")):
            digest.update(source.name.encode())
            digest.update(source.read_bytes())
    return digest.hexdigest()[:16]


#: Modules whose classes carry no definition of their own worth hashing.
_SKIPPED_MODULES = frozenset({"builtins", "typing", "abc", "collections.abc", "numbers"})


@functools.lru_cache(maxsize=512)
def _class_source_digest(cls: type) -> str | None:
    """Hash of the source of ``cls`` and of every base class it inherits a definition from.

    ``None`` when a source cannot be found (a class typed into an interactive session):
    then no content key can be given and the object is not cached on disk.
    """
    digest = hashlib.sha256()
    for klass in cls.__mro__:
        if klass.__module__ in _SKIPPED_MODULES:
            continue
        try:
            digest.update(inspect.getsource(klass).encode())
        except (OSError, TypeError):
            return None
    return digest.hexdigest()


def object_content_key(obj: object) -> str | None:
    """What defines a task part (surface, path, time scaling, force profile), or ``None``.

    * an object with a ``cache_key()`` method: its class's qualified name and that key (a
      ``str``: the object's author promises it changes whenever the object's geometry does);
    * otherwise its ``repr`` (a frozen dataclass's repr lists every field) and the source of
      its class and base classes, so that editing a user's surface class — its chart, its
      φ — gives another key;
    * ``None`` (no disk caching) when the repr holds an object address, or the class source
      cannot be read.
    """
    cls = type(obj)
    name = f"{cls.__module__}.{cls.__qualname__}"
    key_method = getattr(obj, "cache_key", None)
    if callable(key_method):
        key = key_method()
        if not isinstance(key, str):
            raise TypeError(
                f"{name}.cache_key() must return a str, got {type(key).__name__} {key!r}"
            )
        return f"{name}|cache_key|{key}"
    text = repr(obj)
    if " at 0x" in text:
        return None
    source = _class_source_digest(cls)
    if source is None:
        return None
    return f"{name}|{source}|{text}"


def task_content_key(task: TaskSpec) -> str | None:
    """The disk-cache key of ``task``: a hash of the content of every input of its reference.

    The robot's fields, URDF bytes and meshes (:func:`ortho_gym.robot.spec.content_digest`),
    the key of the surface, path, timing and force (:func:`object_content_key`), the tick,
    the posture, the cache format and the source of the reference, surface and robot
    packages. ``None`` when one part has no reproducible key.
    """
    from ortho_gym.robot.spec import RobotSpec, content_digest

    if not isinstance(task.robot, RobotSpec):
        return None
    parts = [str(CACHE_FORMAT), _code_fingerprint(), content_digest(task.robot)]
    for part in (task.surface, task.path, task.timing, task.force):
        key = object_content_key(part)
        if key is None:
            return None
        parts.append(key)
    parts.append(repr((float(task.time_step), task.posture)))
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:32]


def _report_once(path: Path, problem: str) -> None:
    """Log a discarded cache entry (once per file and process)."""
    if str(path) in _REPORTED:
        return
    _REPORTED.add(str(path))
    _log.warning("discarded the reference cache entry %s (%s); recomputing it", path, problem)


def _load(path: Path, task: TaskSpec) -> Reference | None:
    """The reference stored at ``path``; ``None`` (file removed, logged) when it is unusable."""
    try:
        with np.load(path, allow_pickle=False) as data:
            reference = Reference(
                **{k: np.array(data[k]) for k in data.files}, time_step=task.time_step
            )
        _check_loaded(reference, task)
    except FileNotFoundError:
        return None
    except Exception as err:  # BadZipFile, EOFError, zlib.error, ...: all mean corrupted
        _report_once(path, f"{type(err).__name__}: {err}")
        path.unlink(missing_ok=True)
        return None
    with contextlib.suppress(OSError):
        os.utime(path)  # the disk cache evicts the least recently used entries first
    return reference


def _check_loaded(reference: Reference, task: TaskSpec) -> None:
    """Raise ``ValueError`` unless ``reference`` has the shapes of ``task``'s and is finite."""
    n_ticks = task.n_ticks
    if reference.n_ticks != n_ticks:
        raise ValueError(f"{reference.n_ticks} ticks, the task has {n_ticks}")
    for name, value in reference.arrays().items():
        if value.shape[:1] != (n_ticks,) or not np.all(np.isfinite(value)):
            raise ValueError(f"array {name!r} has shape {value.shape} or non-finite entries")
    n = reference.q.shape[1] if reference.q.ndim == 2 else -1
    for name in ("q", "dq", "ddq"):
        if getattr(reference, name).shape != (n_ticks, n):
            raise ValueError(f"array {name!r} has shape {getattr(reference, name).shape}")


def _save(path: Path, reference: Reference) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, **reference.arrays())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _evict_disk(path.parent, keep=path)


def _evict_disk(directory: Path, keep: Path) -> None:
    """Remove the least recently used ``.npz`` files until the directory fits its bound."""
    limit = disk_cache_limit()
    entries = []
    for file in directory.glob("*.npz"):
        with contextlib.suppress(OSError):
            info = file.stat()
            entries.append((info.st_mtime_ns, info.st_size, file))
    total = sum(size for _, size, _ in entries)
    for _, size, file in sorted(entries, key=lambda e: e[0]):
        if total <= limit:
            break
        if file == keep:
            continue
        with contextlib.suppress(OSError):
            file.unlink()
            total -= size


def _reference_bytes(reference: Reference) -> int:
    return sum(value.nbytes for value in reference.arrays().values())


def _remember(key: object, reference: Reference) -> None:
    """Put ``reference`` in the in-memory LRU cache, dropping the oldest beyond its bound."""
    limit = memory_cache_limit()
    if _reference_bytes(reference) > limit:
        return
    _MEMORY_CACHE[key] = reference
    _MEMORY_CACHE.move_to_end(key)
    total = sum(_reference_bytes(r) for r in _MEMORY_CACHE.values())
    while total > limit and len(_MEMORY_CACHE) > 1:
        _, dropped = _MEMORY_CACHE.popitem(last=False)
        total -= _reference_bytes(dropped)


def cached_reference_count() -> int:
    """How many references this process holds in memory."""
    return len(_MEMORY_CACHE)


def cached_reference_bytes() -> int:
    """Bytes of the references this process holds in memory (bounded by the LRU limit)."""
    return sum(_reference_bytes(r) for r in _MEMORY_CACHE.values())


def clear_reference_cache(disk: bool = False) -> None:
    """Forget the in-memory references (and the disk cache when ``disk``)."""
    _MEMORY_CACHE.clear()
    if disk:
        for file in _cache_dir().glob("*.npz"):
            file.unlink(missing_ok=True)


def build_reference(
    task: TaskSpec, model: RobotModel | None = None, use_cache: bool = True
) -> Reference:
    """The reference of ``task`` (from the cache when it was built before).

    ``model`` is the :class:`~ortho_gym.robot.model.RobotModel` of ``task.robot``; it is built
    when not given. ``use_cache=False`` neither reads nor writes a cache. Raises
    :class:`~ortho_gym.reference.ik.IKError` (a ``ValueError``) when the path is not
    reachable.
    """
    if not use_cache:
        return _compute(task, model)
    content = task_content_key(task)
    try:
        memory_key: object = ("content", content) if content is not None else ("task", task)
        hash(memory_key)
    except TypeError:
        memory_key = None
    if memory_key is not None and memory_key in _MEMORY_CACHE:
        _MEMORY_CACHE.move_to_end(memory_key)
        return _MEMORY_CACHE[memory_key]
    path = _cache_dir() / f"{content}.npz" if content is not None else None
    if path is not None and path.exists():
        loaded = _load(path, task)
        if loaded is not None:
            if memory_key is not None:
                _remember(memory_key, loaded)
            return loaded
    reference = _compute(task, model)
    if memory_key is not None:
        _remember(memory_key, reference)
    if path is not None:
        try:
            _save(path, reference)
        except OSError:
            pass  # a read-only cache directory only costs recomputation
    return reference


def _tip_targets(task: TaskSpec, t: Array) -> tuple[Array, Array, Array, Array]:
    """uv (N×2), pen (N,), dpen/dt (N,), tip-centre x_d (N×3) at times ``t``."""
    s, ds_dt, _ = task.timing.evaluate(np.clip(t, 0.0, task.duration))
    sample = task.path.evaluate(np.clip(s, 0.0, 1.0))
    uv = np.asarray(sample.uv, dtype=float)
    radius = float(task.robot.tool_radius)
    surface = task.surface.offset(radius)
    x = np.array([surface.chart(float(u), float(v)) for u, v in uv])
    pen_rate = np.asarray(getattr(sample, "dpen_ds", np.zeros_like(sample.pen))) * ds_dt
    return uv, np.asarray(sample.pen, dtype=float), pen_rate, x


def _compute(task: TaskSpec, model: RobotModel | None) -> Reference:
    if model is None:
        from ortho_gym.robot.model import RobotModel

        model = RobotModel(task.robot)  # type: ignore[arg-type]
    dt = task.time_step
    t = np.arange(task.n_ticks) * dt
    uv, pen, pen_rate, x = _tip_targets(task, t)
    h1 = 1e-5
    x_plus = _tip_targets(task, t + h1)[3]
    x_minus = _tip_targets(task, t - h1)[3]
    velocity = (x_plus - x_minus) / (2 * h1)
    # Clamping at the ends makes the one-sided difference exact to O(h) there; the time
    # scaling has zero velocity at both ends, so no correction is needed.
    posture = np.asarray(
        task.posture if task.posture is not None else model.home,
        dtype=float,
    )
    q0 = solve_position(model, x[0], posture, posture)  # type: ignore[arg-type]
    q, dq = track_path(model, x, velocity, q0, posture, dt)  # type: ignore[arg-type]
    ddq = np.gradient(dq, dt, axis=0, edge_order=2)
    lower = np.asarray(model.lower)
    upper = np.asarray(model.upper)
    outside = (q < lower - 1e-9) | (q > upper + 1e-9)
    if outside.any():
        k, j = np.argwhere(outside)[0]
        raise IKError(
            f"reference leaves the limits of joint {j} at t = {t[k]:.3f} s "
            f"(q = {q[k, j]:.3f} rad, limits [{lower[j]:.3f}, {upper[j]:.3f}])"
        )
    surface_r = task.surface.offset(float(task.robot.tool_radius))
    normal = np.array([surface_r.grad(xk) for xk in x])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    force, force_rate = task.force.evaluate(t, pen, pen_rate)
    force = np.asarray(force, dtype=float)
    impulse = _cumulative_trapezoid(force, dt)
    normal_gain = np.array(
        [
            float(np.linalg.norm(model.tip_jacobian(qk).T @ nk))
            for qk, nk in zip(q, normal, strict=True)
        ]
    )
    joint_force = normal_gain * force
    return Reference(
        time=t,
        q=q,
        dq=dq,
        ddq=ddq,
        position=x,
        velocity=velocity,
        normal=normal,
        uv=uv,
        force=force,
        force_rate=np.asarray(force_rate, dtype=float),
        impulse=impulse,
        pen=pen,
        normal_gain=normal_gain,
        joint_force=joint_force,
        joint_impulse=_cumulative_trapezoid(joint_force, dt),
        time_step=dt,
    )


def _cumulative_trapezoid(values: Array, dt: float) -> Array:
    """∫₀^{t_k} by the trapezoidal rule on the tick grid, starting at 0."""
    return np.concatenate(([0.0], np.cumsum(0.5 * (values[1:] + values[:-1]) * dt)))


__all__ = [
    "IKError",
    "Reference",
    "ReferencePoint",
    "TaskSpec",
    "build_reference",
    "cached_reference_bytes",
    "cached_reference_count",
    "clear_reference_cache",
    "disk_cache_limit",
    "memory_cache_limit",
    "object_content_key",
    "task_content_key",
]
