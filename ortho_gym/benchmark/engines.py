"""Where the benchmark's tasks run: this process, a local process pool, or Ray.

Every engine takes :class:`~ortho_gym.benchmark.tasks.Task` s with :meth:`submit` and hands
back each one's result (or its error) with :meth:`next_done`, in the order they finish; the
driver alone writes files. :meth:`stop` ends whatever still runs (the driver calls it on any
exception, Ctrl-C included).

* :class:`InlineEngine`: one task after the other in this process (``--workers 1``).
* :class:`PoolEngine`: a pool of ``spawn`` worker processes that end with the driver on any
  signal (:func:`ortho_gym.processes.end_with_parent`). A worker that dies (``kill -9``, the
  OOM killer) breaks the pool: :class:`WorkerDiedError` names the task it was running.
* :class:`RayEngine`: each task a Ray task with one CPU (``ray.init(address=...)``); tasks
  are owned by the driver, so Ray ends them when the driver ends; each result's ``info``
  names the Ray node that ran it (``ray_node``, in the task's ``benchmark.json``). The
  address is checked first (:func:`check_ray_address`: a TCP connection within
  :data:`RAY_CONNECT_TIMEOUT_S`), so an unreachable one is an error naming it, not a wait
  on Ray's retries.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import multiprocessing as mp
import os
import signal
import socket
import threading
import traceback
from collections import deque
from typing import Any, Protocol

from ortho_gym.processes import end_with_parent

from .tasks import Task, TaskResult, run_task

#: Seconds a ``--ray`` address has to accept a TCP connection (name resolution included).
RAY_CONNECT_TIMEOUT_S = 10.0


class TaskFailedError(RuntimeError):
    """A task raised; the message holds its traceback."""


class WorkerDiedError(TaskFailedError):
    """A pool worker process died (killed); the message names its task (one line)."""


class Engine(Protocol):
    """Runs tasks and reports each as it finishes."""

    def submit(self, task: Task) -> None:
        """Start ``task`` (or queue it)."""
        ...

    def pending(self) -> int:
        """Tasks submitted and not yet reported by :meth:`next_done`."""
        ...

    def next_done(self) -> tuple[Task, TaskResult | None, str | None]:
        """Wait for a task to finish: (task, result, None) or (task, None, traceback)."""
        ...

    def stop(self) -> None:
        """End every running task now."""
        ...


class InlineEngine:
    """Runs each task in this process when its result is asked for."""

    def __init__(self) -> None:
        self._queue: deque[Task] = deque()

    def submit(self, task: Task) -> None:
        self._queue.append(task)

    def pending(self) -> int:
        return len(self._queue)

    def next_done(self) -> tuple[Task, TaskResult | None, str | None]:
        task = self._queue.popleft()
        try:
            return task, run_task(task), None
        except Exception:
            return task, None, traceback.format_exc()

    def stop(self) -> None:
        self._queue.clear()


#: In a pool worker: where it says which task it starts (its pid and the task's key).
_started: Any = None


def _init_worker(started: Any) -> None:
    global _started
    end_with_parent()
    _started = started


def _run_in_worker(task: Task) -> TaskResult:
    """:func:`run_task` in a pool worker, after telling the driver which task it runs."""
    if _started is not None:
        _started.put((os.getpid(), task.key))
    return run_task(task)


def _death(exitcode: int | None) -> str:
    """How a worker process ended, from its exit code (``-N``: signal N)."""
    if exitcode is None:
        return "ended"
    if exitcode < 0:
        with contextlib.suppress(ValueError):
            return f"was killed by {signal.Signals(-exitcode).name}"
        return f"was killed by signal {-exitcode}"
    return f"exited with status {exitcode}"


class PoolEngine:
    """A pool of ``workers`` spawn processes, each ending with the driver."""

    def __init__(self, workers: int) -> None:
        context = mp.get_context("spawn")
        self._started = context.SimpleQueue()
        self._executor = cf.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=context,
            initializer=_init_worker,
            initargs=(self._started,),
        )
        self._futures: dict[cf.Future[TaskResult], Task] = {}
        self._running: dict[int, str] = {}  # worker pid → key of the task it started last
        self._workers: dict[int, Any] = {}  # worker pid → its Process (exit codes)

    def submit(self, task: Task) -> None:
        self._futures[self._executor.submit(_run_in_worker, task)] = task

    def pending(self) -> int:
        return len(self._futures)

    def next_done(self) -> tuple[Task, TaskResult | None, str | None]:
        self._note_workers()
        done, _ = cf.wait(self._futures, return_when=cf.FIRST_COMPLETED)
        self._note_workers()
        future = min(done, key=lambda f: list(self._futures).index(f))
        task = self._futures.pop(future)
        error = future.exception()
        if error is None:
            return task, future.result(), None
        text = "".join(traceback.format_exception(error))
        if isinstance(error, cf.process.BrokenProcessPool):
            raise WorkerDiedError(self._died(task))
        return task, None, text

    def _note_workers(self) -> None:
        """Read which worker started which task, and keep each worker's Process."""
        self._workers.update(getattr(self._executor, "_processes", None) or {})
        with contextlib.suppress(OSError, EOFError):
            while not self._started.empty():
                pid, key = self._started.get()
                self._running[pid] = key

    def _died(self, reported: Task) -> str:
        """One line: which worker died, how, and the task it was running (``reported``: the
        task whose future reported the broken pool, already taken from the pending ones)."""
        self._note_workers()
        pending = {task.key for task in self._futures.values()} | {reported.key}
        for process in self._workers.values():
            with contextlib.suppress(Exception):
                process.join(timeout=5)
        # the pool terminates its other workers (SIGTERM) once one dies: the dead one is
        # the one that ended otherwise, when there is one
        ended = {pid: p.exitcode for pid, p in self._workers.items() if p.exitcode is not None}
        culprits = [pid for pid, code in ended.items() if code != -signal.SIGTERM] or list(ended)
        described = [
            f"pid {pid} {_death(ended[pid])} while running {self._running[pid]}"
            for pid in culprits
            if self._running.get(pid) in pending
        ]
        if not described:
            described = [f"pid {pid} {_death(ended[pid])}" for pid in culprits[:1]] or ["?"]
        return (
            f"a worker process died ({'; '.join(described)}); the finished tasks are kept, run "
            "the same command again to redo the others"
        )

    def stop(self) -> None:
        processes = dict(getattr(self._executor, "_processes", None) or {})
        self._executor.shutdown(wait=False, cancel_futures=True)
        for process in processes.values():
            with contextlib.suppress(Exception):
                process.terminate()
        for process in processes.values():
            with contextlib.suppress(Exception):
                process.join(timeout=5)
        self._futures.clear()

    def close(self) -> None:
        """Wait for the workers to exit (after the last task)."""
        self._executor.shutdown(wait=True)


class RayEngine:
    """Each task a Ray task with one CPU, on the cluster at ``address`` (or ``auto``).

    When Ray is already initialised in this process (a test's ``ray.init(num_cpus=2)``),
    that instance is used.
    """

    def __init__(self, address: str) -> None:
        ray = _import_ray()
        self._ray = ray
        if not ray.is_initialized():
            check_ray_address(address)
            try:
                ray.init(address=address, log_to_driver=False)
            except ConnectionError as exc:
                raise ValueError(f"--ray {address}: cannot connect ({exc})") from exc
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_run_on_ray)
        self._refs: dict[Any, Task] = {}

    def submit(self, task: Task) -> None:
        self._refs[self._remote.remote(task)] = task

    def pending(self) -> int:
        return len(self._refs)

    def next_done(self) -> tuple[Task, TaskResult | None, str | None]:
        ready, _ = self._ray.wait(list(self._refs), num_returns=1)
        ref = ready[0]
        task = self._refs.pop(ref)
        try:
            return task, self._ray.get(ref), None
        except Exception as exc:
            return task, None, str(exc)

    def stop(self) -> None:
        for ref in list(self._refs):
            with contextlib.suppress(Exception):
                self._ray.cancel(ref, force=True)
        self._refs.clear()


def _run_on_ray(task: Task) -> TaskResult:
    """:func:`run_task` in a Ray task; ``info`` gains ``ray_node``, the hex id of the node
    it ran on (the files, and so the aggregate, are those of any other engine)."""
    import ray

    result = run_task(task)
    node = ray.get_runtime_context().get_node_id()
    return dataclasses.replace(result, info={**result.info, "ray_node": node})


# ---------------------------------------------------------------------------- Ray addresses
def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:
        raise ValueError(
            f"--ray needs the 'ray' extra ({exc}); install it with "
            'pip install -e ".[ray]" -c constraints.txt'
        ) from exc
    return ray


def check_ray_address(address: str, timeout: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """Check that ``--ray ADDRESS`` leads to a cluster before ``ray.init`` (which retries for
    many minutes); ``ValueError`` naming the address otherwise.

    ``auto`` is resolved as Ray does (``RAY_ADDRESS``, the cluster of the last ``ray
    start`` on this machine, a running local cluster); then the cluster's ``host:port``
    (for ``ray://host:port`` the client server's) must accept a TCP connection within
    ``timeout`` seconds, name resolution included. Nothing is checked when Ray is already
    initialised in this process or for ``local`` (which starts a Ray instance here).
    """
    ray = _import_ray()
    if ray.is_initialized() or address == "local":
        return
    target = _resolve_auto() if address == "auto" else address
    host, port = _host_port(address, target)
    problem = _tcp_problem(host, port, timeout)
    if problem is not None:
        via = "" if target == address else f" (resolved to {target})"
        raise ValueError(
            f"--ray {address}{via}: no Ray cluster reachable at {host}:{port} ({problem}); "
            "check the address of the head node and that `ray start --head` runs there"
        )


def _resolve_auto() -> str:
    """The ``host:port`` Ray's ``auto`` means here; ``ValueError`` when there is none."""
    try:
        from ray._private.services import canonicalize_bootstrap_address_or_die
    except ImportError:  # Ray moved it: let ray.init resolve it (its ConnectionError is caught)
        return "auto"
    try:
        return str(canonicalize_bootstrap_address_or_die("auto"))
    except ConnectionError:
        raise ValueError(
            "--ray auto: no running Ray cluster found (RAY_ADDRESS is not set, no `ray start` "
            "on this machine); start one with `ray start --head` or give its address as "
            "--ray HOST:PORT"
        ) from None


def _host_port(address: str, target: str) -> tuple[str, int]:
    """``(host, port)`` of ``target`` (``host:port``, ``[v6]:port``, ``ray://host:port``)."""
    if target == "auto":
        return "", 0
    bare = target.split("://", 1)[-1].rstrip("/")
    host, sep, port = bare.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(
            f"--ray {address}: expected auto, local, HOST:PORT or ray://HOST:PORT, got {target!r}"
        )
    return host.strip("[]"), int(port)


def _tcp_problem(host: str, port: int, timeout: float) -> str | None:
    """Why a TCP connection to ``host:port`` fails within ``timeout`` s; None when it opens.

    The connection (and the name lookup before it, which has no timeout of its own) runs on
    a daemon thread that is abandoned at the deadline.
    """
    if not host:
        return None
    outcome: list[str | None] = []

    def connect() -> None:
        try:
            with socket.create_connection((host, port), timeout=timeout):
                outcome.append(None)
        except socket.gaierror as exc:
            outcome.append(f"cannot resolve the host name: {exc.strerror}")
        except OSError as exc:
            outcome.append(exc.strerror or str(exc) or type(exc).__name__)

    thread = threading.Thread(target=connect, name="ray-address-check", daemon=True)
    thread.start()
    thread.join(timeout)
    if not outcome:
        return f"no answer within {timeout:g} s"
    return outcome[0]


def make_engine(workers: int, ray_address: str | None) -> Engine:
    """The engine for ``--workers K`` / ``--ray ADDRESS``."""
    if ray_address is not None:
        return RayEngine(ray_address)
    if workers <= 1:
        return InlineEngine()
    return PoolEngine(workers)
