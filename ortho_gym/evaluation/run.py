"""A whole evaluation run: plan, execute, write rows as they come, summarize, plot.

:func:`run_evaluation` is what ``ortho-gym evaluate`` and ``ortho-gym compare`` run. It
writes ``episodes.csv`` row by row as episodes finish, then ``summary.json``, ``summary.txt``
(the table), ``run.json`` and the plots, and resumes what a previous run into the same
directory finished (see :mod:`ortho_gym.evaluation.jobs` for the replay of learning trials).

An episode's files are written in an order that a kill at any point cannot break: its trace
and dataset first (each renamed into place once complete and on disk), then its row. A
resume deletes the temporary files a killed run left, and runs a finished episode again
(without writing its row) when its dataset is missing or unreadable and ``--save-traces all``
is asked (the resume of a run made with ``first`` thus gets every episode's dataset, as
asked), or when its plot trace is unreadable; the outcome counts them and names the files.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from tqdm import tqdm

import ortho_gym
from ortho_gym.baselines.registry import controller_names
from ortho_gym.files import directory_lock, write_json_atomic, write_text_atomic

from .datasets import TRACE_RATES, dataset_path, dataset_problem, write_dataset
from .jobs import EvaluationConfig, learns_across_episodes, plan_jobs
from .results import (
    EPISODES_FILE,
    SUMMARY_FILE,
    TABLE_FILE,
    EpisodeWriter,
    GroupSummary,
    check_run_record,
    format_table,
    read_episodes,
    read_traces,
    remove_temporaries,
    row_key,
    summarize,
    summary_json,
    trace_files,
    trace_problem,
    update_run_record,
    write_trace,
)
from .video import require_video
from .workers import EpisodeResult, JobDone, Message, execute


@dataclass(frozen=True)
class RunOptions:
    """How to run an evaluation.

    out_dir: where the files go. overwrite: replace a previous run's files there instead of
    resuming. plots: write the PNG figures. workers: worker processes (1 = this process).
    progress: show a progress bar (on stderr, when it is a terminal). save_traces:
    ``"first"`` (plot traces of the first episodes), ``"all"`` (also every episode's
    dataset, :mod:`ortho_gym.evaluation.datasets`) or ``"none"``. video: film the first
    ``video`` episodes of every contender (:mod:`ortho_gym.evaluation.video`). trace_rate:
    the datasets' rate, ``"step"`` (every policy step) or ``"tick"`` (every physics tick).
    """

    out_dir: Path
    overwrite: bool = False
    plots: bool = True
    workers: int = 1
    progress: bool = True
    save_traces: str = "first"
    video: int = 0
    trace_rate: str = "step"


@dataclass(frozen=True)
class EvaluationOutcome:
    """What a run did and wrote.

    skipped: rows kept from a previous run; ran: new rows. backfilled: finished episodes run
    again (or replayed) for a dataset or trace they lacked, their rows kept. notes: what the
    resume cleaned or made again; warnings: the damaged files it found (one line each).
    """

    out_dir: Path
    groups: tuple[GroupSummary, ...]
    table: str
    resumed: bool
    skipped: int
    ran: int
    errors: tuple[str, ...]
    files: tuple[Path, ...]
    backfilled: int = 0
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class _Repairs:
    """What a resume makes again: finished episodes' datasets and traces, and the damaged
    files it found (one line each)."""

    datasets: frozenset[tuple[str, str, int]]
    traces: frozenset[tuple[str, str, int]]
    warnings: tuple[str, ...]


def run_evaluation(config: EvaluationConfig, options: RunOptions) -> EvaluationOutcome:
    """Run ``config`` into ``options.out_dir``, resuming what a previous run there finished.

    Writes ``episodes.csv`` row by row as episodes finish, then ``summary.json``,
    ``summary.txt`` (the table), ``run.json`` and the plots. ``ValueError`` for a bad
    configuration (before anything runs), ``RunConfigMismatchError`` for a directory of
    another configuration, ``DirectoryLockedError`` while another process writes into the
    directory (``--overwrite`` included); ``KeyboardInterrupt`` leaves the finished rows in
    place.
    """
    config.validate()
    config.check_envs()
    if not (isinstance(options.video, int) and options.video >= 0):
        raise ValueError(f"video must be a number of episodes ≥ 0, got {options.video!r}")
    if options.video:
        require_video()
    if options.trace_rate not in TRACE_RATES:
        raise ValueError(f"trace_rate must be one of {TRACE_RATES}, got {options.trace_rate!r}")
    with directory_lock(options.out_dir, "ortho-gym evaluate"):
        return _run_locked(config, options)


def _run_locked(config: EvaluationConfig, options: RunOptions) -> EvaluationOutcome:
    out_dir = Path(options.out_dir)
    identity = config.identity()
    resumed = check_run_record(out_dir, identity, options.overwrite)
    csv_path = out_dir / EPISODES_FILE
    stale = remove_temporaries(out_dir)
    done = {row_key(r) for r in read_episodes(csv_path)}
    update_run_record(
        out_dir,
        identity,
        {
            "env_ids": config.env_ids,
            "controllers": config.contenders(),
            "episodes": config.episodes,
            "trials": config.trials or config.episodes,
            "ortho_gym_version": ortho_gym.__version__,
        },
    )
    repairs = _repairs(config, options, done)
    jobs = [
        replace(job, out_dir=str(out_dir), trace_rate=options.trace_rate)
        for job in plan_jobs(
            config, done, options.save_traces, options.video, repairs.datasets, repairs.traces
        )
    ]
    wanted = sum(config.episodes_of(c) for c in config.contenders()) * len(config.env_ids)
    new_rows = sum(not s.replay for j in jobs for s in j.episodes)
    errors: list[str] = []
    backfilled = 0
    total = sum(len(j.episodes) for j in jobs)
    with (
        EpisodeWriter(csv_path) as writer,
        tqdm(
            total=total,
            unit="episode",
            desc="evaluate",
            disable=not options.progress or None,
            dynamic_ncols=True,
        ) as bar,
    ):

        def handle(message: Message) -> None:
            nonlocal backfilled
            if isinstance(message, JobDone):
                if message.error is not None:
                    errors.append(
                        f"{message.env_id} / {message.controller} raised:\n{message.error}"
                    )
                    bar.write(
                        f"error: {message.env_id} / {message.controller} raised "
                        f"{message.error.strip().splitlines()[-1]}"
                    )
                return
            if _write_files(out_dir, message) and message.replay:
                backfilled += 1
            if not message.replay:  # the row last: its files are in place when it is read
                writer.write(message.row())
            bar.set_postfix_str(f"{message.controller} ep {message.episode}", refresh=False)
            bar.update(1)

        execute(jobs, options.workers, handle)
    notes = (*_stale_note(stale), *_backfill_note(repairs, backfilled))
    outcome = _finish(config, options, resumed, wanted - new_rows, new_rows, errors)
    return replace(outcome, backfilled=backfilled, notes=notes, warnings=repairs.warnings)


def _write_files(out_dir: Path, message: EpisodeResult) -> bool:
    """Write the trace and the dataset an episode carries (each complete, on disk and in
    place when this returns); whether it carried any."""
    if message.trace is not None:
        write_trace(out_dir, message.trace)
    data = message.dataset
    if data is not None:
        write_dataset(dataset_path(out_dir, data.env_id, data.controller, data.episode), data)
    return message.trace is not None or data is not None


def _repairs(
    config: EvaluationConfig, options: RunOptions, done: set[tuple[str, str, int]]
) -> _Repairs:
    """The finished episodes of ``config`` to run again for their files.

    With ``save_traces="all"``: every finished episode whose dataset is missing, unreadable,
    of another episode or of the other rate (an older version wrote the row before the
    dataset; or the run that wrote it did not ask for datasets, or another rate). With
    plot traces asked for: every finished episode whose trace file is unreadable.
    """
    warnings: list[str] = []
    labels = set(config.contenders())
    datasets: set[tuple[str, str, int]] = set()
    if options.save_traces == "all":
        for row in read_episodes(Path(options.out_dir) / EPISODES_FILE):
            key = row_key(row)
            if key[0] not in config.env_ids or key[1] not in labels:
                continue
            path = dataset_path(options.out_dir, *key)
            problem = dataset_problem(path, row, options.trace_rate)
            if problem is None:
                continue
            datasets.add(key)
            if problem != "missing":
                warnings.append(f"{path} is {problem}: the dataset is made again")
    traces: set[tuple[str, str, int]] = set()
    if options.save_traces != "none":
        for env_id in config.env_ids:
            for key, path in trace_files(options.out_dir, env_id).items():
                if key not in done or key[1] not in labels:
                    continue
                problem = trace_problem(path)
                if problem is not None:
                    traces.add(key)
                    warnings.append(
                        f"{path} is unreadable ({problem}): the trace is made again from its "
                        "episode"
                    )
    return _Repairs(frozenset(datasets), frozenset(traces), tuple(warnings))


def _stale_note(stale: list[Path]) -> tuple[str, ...]:
    """The line that says which temporary files a resume removed."""
    if not stale:
        return ()
    names = ", ".join(str(p) for p in stale[:5]) + (" …" if len(stale) > 5 else "")
    return (f"removed {len(stale)} temporary file(s) left by an interrupted run: {names}",)


def _backfill_note(repairs: _Repairs, backfilled: int) -> tuple[str, ...]:
    """The line that says how many finished episodes ran again, and for what."""
    if not backfilled:
        return ()
    what = [w for w, keys in (("datasets", repairs.datasets), ("traces", repairs.traces)) if keys]
    return (
        f"{backfilled} finished episode(s) run again for their {' and '.join(what)} "
        "(their rows are kept)",
    )


def _finish(
    config: EvaluationConfig,
    options: RunOptions,
    resumed: bool,
    skipped: int,
    ran: int,
    errors: list[str],
) -> EvaluationOutcome:
    """Summary, table and plots from every row in the directory."""
    out_dir = Path(options.out_dir)
    rows = read_episodes(out_dir / EPISODES_FILE)
    order = tuple(dict.fromkeys((*controller_names(), *config.contenders())))
    groups = summarize(rows, order=order)
    write_json_atomic(out_dir / SUMMARY_FILE, summary_json(groups, config.identity()))
    table = format_table(groups)
    write_text_atomic(out_dir / TABLE_FILE, table)
    files = [out_dir / EPISODES_FILE, out_dir / SUMMARY_FILE, out_dir / TABLE_FILE]
    if options.plots:
        from . import plots  # matplotlib: only here, never in the workers

        for env_id in dict.fromkeys(r["env_id"] for r in rows):
            env_rows = [r for r in rows if r["env_id"] == env_id]
            files += plots.plot_env(
                out_dir,
                env_id,
                env_rows,
                read_traces(out_dir, env_id),
                learning={r["controller"] for r in env_rows if _learns(config, r["controller"])},
            )
    return EvaluationOutcome(
        out_dir, tuple(groups), table, resumed, skipped, ran, tuple(errors), tuple(files)
    )


def _learns(config: EvaluationConfig, name: str) -> bool:
    """Whether the contender of rows labelled ``name`` learns across episodes."""
    if name in config.contenders():
        return config.learns(name)
    try:
        return learns_across_episodes(name)
    except ValueError:  # a row of a controller that is no longer registered
        return False
