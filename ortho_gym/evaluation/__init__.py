"""Evaluation: the one episode runner, jobs and workers, resumable result files, plots.

* :func:`run_episode` (:mod:`.episode`): one episode of an env under a policy (None = the
  zero action, the base controller alone); every episode of the package runs through it.
* :class:`EvaluationConfig`, :func:`plan_jobs` (:mod:`.jobs`): contenders (analytic
  controllers and learned :class:`PolicySource` s) × env ids × episodes, on shared seeds.
* :func:`execute` (:mod:`.workers`): jobs in this process or in worker processes.
* :func:`run_evaluation` (:mod:`.run`): a whole run into an output directory, resumable.
* :mod:`.results`: ``episodes.csv``, ``summary.json``, ``run.json``, traces;
  :mod:`.plots`: the figures (matplotlib, imported only when plotting).
"""

from .datasets import DATASET_KEYS, DatasetMismatchError, EpisodeData, load_traces
from .episode import TRACE_KEYS, EpisodeRun, Policy, contact_env, run_episode
from .jobs import (
    EpisodeJob,
    EpisodeSpec,
    EvaluationConfig,
    PolicySource,
    learns_across_episodes,
    plan_jobs,
    settle_time,
)
from .results import RunConfigMismatchError, Trace, read_episodes, read_trace, read_traces
from .run import EvaluationOutcome, RunOptions, run_evaluation
from .workers import EpisodeResult, JobDone, WorkerPoolError, execute

__all__ = [
    "DATASET_KEYS",
    "TRACE_KEYS",
    "DatasetMismatchError",
    "EpisodeData",
    "EpisodeJob",
    "EpisodeResult",
    "EpisodeRun",
    "EpisodeSpec",
    "EvaluationConfig",
    "EvaluationOutcome",
    "JobDone",
    "Policy",
    "PolicySource",
    "RunConfigMismatchError",
    "RunOptions",
    "Trace",
    "WorkerPoolError",
    "contact_env",
    "execute",
    "learns_across_episodes",
    "load_traces",
    "plan_jobs",
    "read_episodes",
    "read_trace",
    "read_traces",
    "run_episode",
    "run_evaluation",
    "settle_time",
]
