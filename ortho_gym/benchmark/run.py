"""The driver of ``ortho-gym benchmark``: plan, skip what is finished, run the rest, aggregate.

Each finished task's directory holds :data:`DONE_FILE`, written last, with the task's
identity; a task whose directory has it (with the same identity) is never run again, one
without it (never run, or interrupted) runs from the start — a training run with
``storage`` resumes from its newest checkpoint there. A directory whose marker names another
configuration (the suite was edited) is refused, naming it, unless ``overwrite``.

Training runs and the analytic evaluations start at once; a residual's evaluation starts as
soon as its training run is written. The driver writes every file (:mod:`.tasks` send them
back), then the aggregate (:mod:`.aggregate`) once every evaluation is done.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from ortho_gym.files import (
    directory_lock,
    ensure_writable_directory,
    path_inside,
    read_json_object,
    write_bytes_atomic,
    write_json_atomic,
)

from .engines import Engine, check_ray_address, make_engine
from .plan import (
    Cell,
    LearnerRun,
    analytic_tasks,
    cells,
    learner_runs,
    learning_task,
    memory_task,
    residual_task,
    train_task,
)
from .suite import Suite
from .tasks import (
    MEMORY_FILE,
    EvaluationTask,
    LearningTask,
    MemoryFiles,
    PolicyFiles,
    Task,
    TaskResult,
    TrainTask,
)

#: Marker of a finished task, written last into its directory.
DONE_FILE = "benchmark.json"
#: The resolved suite, in the output directory.
SUITE_FILE = "suite.json"


class BenchmarkError(RuntimeError):
    """Tasks failed; the finished ones are kept (run the same command again)."""


class OutputError(ValueError):
    """A result could not be written into the output directory (a full disk, a permission);
    the finished tasks are kept."""


@dataclass(frozen=True)
class BenchmarkOptions:
    """How to run a suite.

    out_dir: the output directory. workers: local worker processes (1 = this process).
    ray_address: run every task on Ray (``auto`` or ``host:port``) instead. storage: a
    directory every node shares for training checkpoints (interrupted runs resume from them).
    overwrite: redo tasks whose finished files belong to another configuration.
    plots: write the PNG figures. reps: bootstrap replications of the aggregate.
    """

    out_dir: Path
    workers: int = 1
    ray_address: str | None = None
    storage: Path | None = None
    overwrite: bool = False
    plots: bool = True
    reps: int = 2000


@dataclass(frozen=True)
class BenchmarkOutcome:
    """What a run did: the keys of the tasks it ran and skipped, and the files it wrote."""

    out_dir: Path
    trained: tuple[str, ...]
    evaluated: tuple[str, ...]
    skipped: tuple[str, ...]
    files: tuple[Path, ...]
    aggregate: Mapping[str, Any]


def run_benchmark(
    suite: Suite, options: BenchmarkOptions, log: Callable[[str], None] | None = None
) -> BenchmarkOutcome:
    """Run ``suite`` into ``options.out_dir``; see the module docstring.

    Before any work: the storage must be a writable directory, a Ray address must accept a
    connection, and the scratch directories of killed tasks on this machine are removed.
    Then, holding the lock of ``out_dir``: the finished tasks are checked against the suite,
    the storage directory of every training run to run is locked, and only then is
    :data:`SUITE_FILE` written and the tasks started.

    Raises ``BenchmarkError`` when tasks failed (the others are finished and kept),
    ``DirectoryLockedError`` while another run writes into the directory or trains in one of
    the storage's directories, ``ValueError`` for a directory of another configuration, an
    unusable storage or an unreachable Ray address, ``OutputError`` when a result cannot be
    written; ``KeyboardInterrupt`` stops every task.
    """
    say = log or (lambda text: print(text, file=sys.stderr))
    out_dir = Path(options.out_dir)
    if options.storage is not None:
        ensure_writable_directory(options.storage, "--storage")
    if options.ray_address is not None:
        check_ray_address(options.ray_address)
    from .tasks import remove_abandoned_scratch

    remove_abandoned_scratch()
    with directory_lock(out_dir, "ortho-gym benchmark"), contextlib.ExitStack() as held:
        trained, evaluated, skipped, failures = _execute(suite, options, out_dir, say, held)
        if failures:
            raise BenchmarkError(
                f"{len(failures)} task(s) failed; the finished ones are kept in {out_dir}, run "
                "the same command again to retry:\n" + "\n".join(failures)
            )
        from .aggregate import aggregate, write_reports

        result = aggregate(suite, out_dir, reps=options.reps)
        files = write_reports(suite, out_dir, result, plots=options.plots)
    return BenchmarkOutcome(
        out_dir, tuple(trained), tuple(evaluated), tuple(skipped), tuple(files), result
    )


def _execute(
    suite: Suite,
    options: BenchmarkOptions,
    out_dir: Path,
    say: Callable[[str], None],
    held: contextlib.ExitStack,
) -> tuple[list[str], list[str], list[str], list[str]]:
    storage = str(Path(options.storage).resolve()) if options.storage else None
    trained: list[str] = []
    evaluated: list[str] = []
    skipped: list[str] = []
    failures: list[str] = []
    # what waits for a training run: its cell and seed
    waiting: dict[str, tuple[Cell, int]] = {}
    ready: list[Task] = []
    for cell in cells(suite):
        for seed in suite.seeds:
            task = train_task(suite, cell, seed, storage)
            if _finished(out_dir, task, options.overwrite):
                skipped.append(task.key)
                ready += _residual_evaluation(suite, out_dir, cell, seed, options, skipped)
            else:
                ready.append(task)
                waiting[task.key] = (cell, seed)
    learning: dict[str, tuple[LearnerRun, int]] = {}
    for run in learner_runs(suite):
        for seed in suite.seeds:
            memory = learning_task(suite, run, seed)
            if _finished(out_dir, memory, options.overwrite):
                skipped.append(memory.key)
                ready += _memory_evaluation(suite, out_dir, run, seed, options, skipped)
            else:
                ready.append(memory)
                learning[memory.key] = (run, seed)
    for evaluation in analytic_tasks(suite):
        if _finished(out_dir, evaluation, options.overwrite):
            skipped.append(evaluation.key)
        else:
            ready.append(evaluation)
    total = len(ready) + len(waiting) + len(learning)
    say(f"benchmark {suite.name}: {len(skipped)} task(s) finished before, {total} to run")
    engine = _start(ready, options, out_dir, held) if ready else None
    # written only now: the suite passed every check against --out and --storage
    write_json_atomic(out_dir / SUITE_FILE, suite_record(suite))
    if engine is None:
        return trained, evaluated, skipped, failures
    try:
        # training runs first: they are the longest and the evaluations wait for them
        for task in sorted(ready, key=lambda t: isinstance(t, EvaluationTask)):
            engine.submit(task)
        while engine.pending():
            task, result, error = engine.next_done()
            if error is not None or result is None:
                failures.append(f"{task.key}:\n{error}")
                say(f"failed: {task.key}: {(error or '').strip().splitlines()[-1:]}")
                continue
            _install(out_dir, task, result)
            if isinstance(task, TrainTask):
                trained.append(task.key)
                say(f"trained: {task.key} ({result.info.get('wall_time_s')} s)")
                cell, seed = waiting.pop(task.key)
                # an evaluation of an earlier model of this run is stale: redo it
                shutil.rmtree(path_inside(out_dir, cell.eval_key(seed)), ignore_errors=True)
                for follow in _residual_evaluation(suite, out_dir, cell, seed, options, skipped):
                    engine.submit(follow)
            elif isinstance(task, LearningTask):
                trained.append(task.key)
                say(f"learned: {task.key} ({result.info.get('wall_time_s')} s)")
                run, seed = learning.pop(task.key)
                shutil.rmtree(path_inside(out_dir, run.eval_key(seed)), ignore_errors=True)
                for follow in _memory_evaluation(suite, out_dir, run, seed, options, skipped):
                    engine.submit(follow)
            else:
                evaluated.append(task.key)
                say(f"evaluated: {task.key}")
    except BaseException:
        engine.stop()
        raise
    close = getattr(engine, "close", None)
    if close is not None:
        close()
    return trained, evaluated, skipped, failures


def _start(
    ready: list[Task], options: BenchmarkOptions, out_dir: Path, held: contextlib.ExitStack
) -> Engine:
    """Lock the storage directory of every training run in ``ready`` (held by ``held``: a
    second run on the same storage is refused naming this one), then start the engine."""
    from .tasks import storage_directory

    stored = [t for t in ready if isinstance(t, TrainTask) and t.storage is not None]
    _reserve_descriptors(len(stored))
    for task in stored:
        held.enter_context(
            directory_lock(
                storage_directory(task),
                f"ortho-gym benchmark --out {out_dir.resolve()}",
                hint="choose another --storage",
            )
        )
    return make_engine(options.workers, options.ray_address)


#: Open files a run needs besides its storage locks (libraries, the workers' pipes).
_OWN_DESCRIPTORS = 1024


def _reserve_descriptors(locks: int) -> None:
    """Make room for ``locks`` more open files (one per storage lock held): the soft limit
    of open files is raised towards the hard one when needed; ``ValueError`` when even the
    hard limit is too low."""
    import resource

    needed = locks + _OWN_DESCRIPTORS
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft == resource.RLIM_INFINITY or soft >= needed:
        return
    if hard != resource.RLIM_INFINITY and hard < needed:
        raise ValueError(
            f"{locks} training runs to lock under --storage need about {needed} open files; "
            f"the limit is {hard} (ulimit -Hn): raise it or run the suite in parts"
        )
    resource.setrlimit(resource.RLIMIT_NOFILE, (needed, hard))


def _residual_evaluation(
    suite: Suite,
    out_dir: Path,
    cell: Cell,
    seed: int,
    options: BenchmarkOptions,
    skipped: list[str],
) -> list[EvaluationTask]:
    """The evaluation of a written training run, unless it is finished already."""
    task = residual_task(
        suite, cell, seed, policy_files(out_dir / cell.train_key(seed), cell, suite)
    )
    if _finished(out_dir, task, options.overwrite):
        skipped.append(task.key)
        return []
    return [task]


def _memory_evaluation(
    suite: Suite,
    out_dir: Path,
    run: LearnerRun,
    seed: int,
    options: BenchmarkOptions,
    skipped: list[str],
) -> list[EvaluationTask]:
    """The frozen evaluation of a written memory, unless it is finished already."""
    data = (out_dir / run.train_key(seed) / MEMORY_FILE).read_bytes()
    task = memory_task(suite, run, seed, MemoryFiles(run.controller, run.controller, data))
    if _finished(out_dir, task, options.overwrite):
        skipped.append(task.key)
        return []
    return [task]


def policy_files(train_dir: Path, cell: Cell, suite: Suite) -> PolicyFiles:
    """The model of a training directory (best on the validation seeds or final)."""
    from ortho_gym.rl.compare import resolve_model

    resolved = resolve_model(train_dir, suite.model)
    stats = resolved.vecnormalize_path
    return PolicyFiles(
        label=cell.contender,
        controller=cell.base,
        algo=cell.algorithm.algo,
        model=resolved.model_path.read_bytes(),
        vecnormalize=stats.read_bytes() if stats is not None else None,
    )


# ---------------------------------------------------------------------------- files
def _finished(out_dir: Path, task: Task, overwrite: bool) -> bool:
    """Whether ``task``'s directory holds its finished files (same identity)."""
    marker = out_dir / task.key / DONE_FILE
    if not marker.exists():
        return False
    try:
        record = read_json_object(marker)
    except ValueError:
        return False
    identity = json.loads(json.dumps(task.identity()))
    if record.get("identity") == identity:
        return True
    if overwrite:
        return False
    differing = sorted(k for k in identity if record.get("identity", {}).get(k) != identity[k])
    raise ValueError(
        f"{out_dir / task.key} holds a finished task of another configuration (differing: "
        f"{', '.join(differing)}); use another --out, or --overwrite to redo it"
    )


def _install(out_dir: Path, task: Task, result: TaskResult) -> None:
    """Write ``result``'s files into the task's directory, then the marker.

    The directory and every file must lie inside ``out_dir`` (``ValueError`` otherwise,
    before anything is deleted); a failed write (a full disk) is an :class:`OutputError`
    naming the file, with the marker not written, so the task is redone by the next run.
    """
    directory = path_inside(out_dir, task.key)
    targets = [(path_inside(directory, name), data) for name, data in sorted(result.files.items())]
    try:
        if directory.exists():
            shutil.rmtree(directory)  # an interrupted install or another configuration's files
        for path, data in targets:
            write_bytes_atomic(path, data)
        write_json_atomic(
            directory / DONE_FILE,
            {
                "identity": json.loads(json.dumps(task.identity())),
                "info": dict(result.info),
                "finished": datetime.now(UTC).isoformat(timespec="seconds"),
            },
        )
    except OSError as exc:
        raise OutputError(
            f"cannot write {exc.filename or directory}: {exc.strerror or exc}; {task.key} is "
            f"not finished, the finished tasks are kept in {out_dir}: free space (or fix the "
            "directory) and run the same command again"
        ) from exc


def suite_record(suite: Suite) -> dict[str, Any]:
    """The resolved suite as JSON."""
    from dataclasses import asdict

    return json.loads(json.dumps(asdict(suite), default=str))
