"""A whole evaluation run: plan, execute, write rows as they come, summarize, plot.

:func:`run_evaluation` is what ``ortho-gym evaluate`` and ``ortho-gym compare`` run. It
writes ``episodes.csv`` row by row as episodes finish, then ``summary.json``, ``summary.txt``
(the table), ``run.json`` and the plots, and resumes what a previous run into the same
directory finished (see :mod:`ortho_gym.evaluation.jobs` for the replay of learning trials).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from tqdm import tqdm

import ortho_gym
from ortho_gym.baselines.registry import controller_names
from ortho_gym.files import directory_lock, write_json_atomic, write_text_atomic

from .datasets import dataset_path, write_dataset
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
    row_key,
    summarize,
    summary_json,
    update_run_record,
    write_trace,
)
from .video import require_video
from .workers import JobDone, Message, execute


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
    """What a run did and wrote."""

    out_dir: Path
    groups: tuple[GroupSummary, ...]
    table: str
    resumed: bool
    skipped: int
    ran: int
    errors: tuple[str, ...]
    files: tuple[Path, ...]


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
    if options.trace_rate not in ("step", "tick"):
        raise ValueError(f"trace_rate must be 'step' or 'tick', got {options.trace_rate!r}")
    with directory_lock(options.out_dir, "ortho-gym evaluate"):
        return _run_locked(config, options)


def _run_locked(config: EvaluationConfig, options: RunOptions) -> EvaluationOutcome:
    out_dir = Path(options.out_dir)
    identity = config.identity()
    resumed = check_run_record(out_dir, identity, options.overwrite)
    csv_path = out_dir / EPISODES_FILE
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
    jobs = [
        replace(job, out_dir=str(out_dir), trace_rate=options.trace_rate)
        for job in plan_jobs(config, done, options.save_traces, options.video)
    ]
    wanted = sum(config.episodes_of(c) for c in config.contenders()) * len(config.env_ids)
    new_rows = sum(not s.replay for j in jobs for s in j.episodes)
    errors: list[str] = []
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
            if not message.replay:
                writer.write(message.row())
                if message.trace is not None:
                    write_trace(out_dir, message.trace)
                if message.dataset is not None:
                    data = message.dataset
                    write_dataset(
                        dataset_path(out_dir, data.env_id, data.controller, data.episode), data
                    )
            bar.set_postfix_str(f"{message.controller} ep {message.episode}", refresh=False)
            bar.update(1)

        execute(jobs, options.workers, handle)
    return _finish(config, options, resumed, wanted - new_rows, new_rows, errors)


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
