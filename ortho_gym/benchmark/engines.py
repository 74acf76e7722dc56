"""Where the benchmark's tasks run: this process, a local process pool, or Ray.

Every engine takes :class:`~ortho_gym.benchmark.tasks.Task` s with :meth:`submit` and hands
back each one's result (or its error) with :meth:`next_done`, in the order they finish; the
driver alone writes files. :meth:`stop` ends whatever still runs (the driver calls it on any
exception, Ctrl-C included).

* :class:`InlineEngine`: one task after the other in this process (``--workers 1``).
* :class:`PoolEngine`: a pool of ``spawn`` worker processes that end with the driver on any
  signal (:func:`ortho_gym.processes.end_with_parent`).
* :class:`RayEngine`: each task a Ray task with one CPU (``ray.init(address=...)``); tasks
  are owned by the driver, so Ray ends them when the driver ends.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing as mp
import traceback
from collections import deque
from typing import Any, Protocol

from ortho_gym.processes import end_with_parent

from .tasks import Task, TaskResult, run_task


class TaskFailedError(RuntimeError):
    """A task raised; the message holds its traceback."""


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


def _init_worker() -> None:
    end_with_parent()


class PoolEngine:
    """A pool of ``workers`` spawn processes, each ending with the driver."""

    def __init__(self, workers: int) -> None:
        self._executor = cf.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=mp.get_context("spawn"),
            initializer=_init_worker,
        )
        self._futures: dict[cf.Future[TaskResult], Task] = {}

    def submit(self, task: Task) -> None:
        self._futures[self._executor.submit(run_task, task)] = task

    def pending(self) -> int:
        return len(self._futures)

    def next_done(self) -> tuple[Task, TaskResult | None, str | None]:
        done, _ = cf.wait(self._futures, return_when=cf.FIRST_COMPLETED)
        future = min(done, key=lambda f: list(self._futures).index(f))
        task = self._futures.pop(future)
        error = future.exception()
        if error is None:
            return task, future.result(), None
        text = "".join(traceback.format_exception(error))
        if isinstance(error, cf.process.BrokenProcessPool):
            raise TaskFailedError(f"a worker process died: {error}")
        return task, None, text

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
        try:
            import ray
        except ImportError as exc:
            raise ValueError(
                f"--ray needs the 'ray' extra ({exc}); install it with "
                'pip install -e ".[ray]" -c constraints.txt'
            ) from exc
        self._ray = ray
        if not ray.is_initialized():
            ray.init(address=address, log_to_driver=False)
        self._remote = ray.remote(num_cpus=1, max_retries=0)(run_task)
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


def make_engine(workers: int, ray_address: str | None) -> Engine:
    """The engine for ``--workers K`` / ``--ray ADDRESS``."""
    if ray_address is not None:
        return RayEngine(ray_address)
    if workers <= 1:
        return InlineEngine()
    return PoolEngine(workers)
