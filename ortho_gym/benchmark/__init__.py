"""``ortho-gym benchmark``: learned residuals against the analytic controllers, across seeds.

* :mod:`.suite`: the suite file (YAML) and its validation (:func:`load_suite`).
* :mod:`.plan`: the training runs and evaluations of a suite, and their directories.
* :mod:`.tasks`: what a worker runs (training, evaluation), returning files to the driver.
* :mod:`.engines`: this process, a local process pool, or Ray.
* :mod:`.run`: the driver (:func:`run_benchmark`): resumable, the only writer.
* :mod:`.aggregate`, :mod:`.report`, :mod:`.figures`: rliable statistics, ``aggregate.json``,
  ``leaderboard.md``, the figures.

Needs the ``rl`` extra (training) and the ``benchmark`` extra (rliable); ``ray`` for ``--ray``.
"""

from .run import BenchmarkError, BenchmarkOptions, BenchmarkOutcome, run_benchmark
from .suite import Algorithm, Family, Suite, SuiteError, load_suite

__all__ = [
    "Algorithm",
    "BenchmarkError",
    "BenchmarkOptions",
    "BenchmarkOutcome",
    "Family",
    "Suite",
    "SuiteError",
    "load_suite",
    "run_benchmark",
]
