"""Aggregation across training seeds with rliable: IQM, mean, probability of improvement, profiles.

The mapping onto rliable's (runs × tasks) score matrices:

* **score** (higher is better): s = c_ref / c on the same test seed, with c the contender's
  ``episode_cost`` and c_ref the reference controller's (``hybrid`` by default); the
  reference scores 1 on every episode, a contender with half its cost scores 2.
* **runs** are training seeds: a residual has one row per training seed; an analytic
  controller (no training) is one run, one row.
* **tasks** are (env, family); within a task each test episode is a column, so a matrix is
  runs × test episodes, and across tasks the columns of every task are put side by side.
* **IQM and mean** with stratified-bootstrap 95 % CIs (``task_bootstrap=True``: the rows are
  resampled within each column, and the columns too, so an analytic controller's interval
  reflects its test episodes and a residual's its seeds and episodes).
* **probability of improvement** of a residual X over an analytic controller Y: per test
  episode (a column), P(X > Y) over X's training seeds against Y's run (Mann–Whitney, ties
  ½) — paired test episodes per training seed — averaged over the columns; the CI resamples
  the training seeds within each column (rliable's stratified independent bootstrap).
* **performance profiles**: the fraction of (run, episode) scores above τ, with CIs, for τ
  log-spaced over the range of the scores.

The same statistics of ``episode_cost``, ``rms_tangential_error_mm`` and
``rms_force_error_N`` (IQM and mean with CIs) go into the leaderboard. The bootstrap is
seeded (:data:`BOOTSTRAP_SEED`), so the same rows give the same ``aggregate.json``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .plan import analytic_key, cells
from .suite import Suite

#: Metrics of the leaderboard besides the score (lower is better for all three).
METRICS: tuple[str, ...] = ("episode_cost", "rms_tangential_error_mm", "rms_force_error_N")
#: Seed of the bootstrap (rliable draws from numpy's global generator).
BOOTSTRAP_SEED = 0
#: Confidence of the intervals.
CONFIDENCE = 0.95
#: Points of the performance profiles.
PROFILE_POINTS = 41
#: Smallest cost a score divides by (a zero cost would give an infinite score).
MIN_COST = 1e-12


@dataclass(frozen=True)
class Contender:
    """One contender of one task: its kind and its (runs × episodes) matrices by metric."""

    name: str
    kind: str  # "analytic" or "residual"
    matrices: Mapping[str, np.ndarray]
    failures: int


# ---------------------------------------------------------------------------- reading
def task_contenders(suite: Suite, out_dir: Path) -> dict[tuple[str, str], list[Contender]]:
    """The contenders of every (env, family), read from the evaluations' ``episodes.csv``."""
    from ortho_gym.evaluation.results import EPISODES_FILE, read_episodes

    out: dict[tuple[str, str], list[Contender]] = {}
    episodes = suite.test_episodes
    for env_id in suite.envs:
        for family in suite.families:
            task: list[Contender] = []
            raw: dict[str, list[list[Mapping[str, Any]]]] = {}
            for controller in suite.controllers:
                rows = read_episodes(
                    out_dir / analytic_key(env_id, family, controller) / EPISODES_FILE
                )
                raw[controller] = [_ordered(rows, controller, episodes)]
            for cell in cells(suite):
                if cell.env_id != env_id or cell.family != family:
                    continue
                raw[cell.contender] = [
                    _ordered(
                        read_episodes(out_dir / cell.eval_key(seed) / EPISODES_FILE),
                        cell.contender,
                        episodes,
                    )
                    for seed in suite.seeds
                ]
            reference = np.array([[float(r["episode_cost"]) for r in raw[suite.reference][0]]])
            for name, runs in raw.items():
                matrices = {
                    metric: np.array([[float(r[metric]) for r in run] for run in runs])
                    for metric in METRICS
                }
                matrices["score"] = reference / np.maximum(matrices["episode_cost"], MIN_COST)
                failures = sum(1 for run in runs for r in run if r.get("failure"))
                kind = "analytic" if name in suite.controllers else "residual"
                task.append(Contender(name, kind, matrices, failures))
            out[(env_id, family.name)] = task
    return out


def _ordered(
    rows: Sequence[Mapping[str, Any]], label: str, episodes: int
) -> list[Mapping[str, Any]]:
    """The rows of ``label``, episode 0 … episodes − 1 (``ValueError`` when one is missing)."""
    by_episode = {int(r["episode"]): r for r in rows if r["controller"] == label}
    missing = [i for i in range(episodes) if i not in by_episode]
    if missing:
        raise ValueError(f"the evaluation of {label} lacks episode(s) {missing}")
    return [by_episode[i] for i in range(episodes)]


# ---------------------------------------------------------------------------- statistics
def interval_estimates(matrices: Mapping[str, np.ndarray], reps: int) -> dict[str, dict[str, Any]]:
    """IQM and mean with stratified-bootstrap CIs of each (runs × columns) matrix."""
    from rliable import library as rly
    from rliable import metrics

    def both(x: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(x), metrics.aggregate_mean(x)])

    out: dict[str, dict[str, Any]] = {}
    for name, matrix in matrices.items():
        _seed_bootstrap()
        point, interval = rly.get_interval_estimates(
            {name: matrix},
            both,
            reps=reps,
            task_bootstrap=True,
            confidence_interval_size=CONFIDENCE,
        )
        out[name] = {
            "iqm": _finite(point[name][0]),
            "iqm_ci": [_finite(interval[name][0][0]), _finite(interval[name][1][0])],
            "mean": _finite(point[name][1]),
            "mean_ci": [_finite(interval[name][0][1]), _finite(interval[name][1][1])],
        }
    return out


def probability_of_improvement(x: np.ndarray, y: np.ndarray, reps: int) -> dict[str, Any]:
    """P(X > Y) averaged over the columns, with its stratified-bootstrap CI."""
    from rliable import library as rly
    from rliable import metrics

    _seed_bootstrap()
    point, interval = rly.get_interval_estimates(
        {"pair": [x, y]},
        metrics.probability_of_improvement,
        reps=reps,
        confidence_interval_size=CONFIDENCE,
    )
    low, high = np.ravel(interval["pair"])
    return {"probability": _finite(point["pair"]), "ci": [_finite(low), _finite(high)]}


def performance_profiles(scores: Mapping[str, np.ndarray], reps: int) -> dict[str, Any]:
    """Score distributions (fraction of scores > τ) of each contender, with CIs."""
    from rliable import library as rly

    values = np.concatenate([m.ravel() for m in scores.values()])
    # scores are ratios spread over decades: τ evenly in log, a little beyond the extremes
    tau = np.geomspace(0.9 * float(values.min()), 1.1 * float(values.max()), PROFILE_POINTS)
    _seed_bootstrap()
    profiles, intervals = rly.create_performance_profile(
        dict(scores), tau, reps=reps, task_bootstrap=True, confidence_interval_size=CONFIDENCE
    )
    return {
        "tau": [float(t) for t in tau],
        "profiles": {
            name: {
                "fraction": [float(v) for v in profiles[name]],
                "ci_low": [float(v) for v in intervals[name][0]],
                "ci_high": [float(v) for v in intervals[name][1]],
            }
            for name in scores
        },
    }


def _seed_bootstrap() -> None:
    """Seed numpy's global generator: rliable's stratified bootstrap draws from it."""
    np.random.seed(BOOTSTRAP_SEED)  # noqa: NPY002 (rliable uses np.random.choice)


def _finite(value: Any) -> float | None:
    number = float(value)
    return number if math.isfinite(number) else None


# ---------------------------------------------------------------------------- the aggregate
def aggregate(suite: Suite, out_dir: Path, reps: int = 2000) -> dict[str, Any]:
    """The content of ``aggregate.json`` (see the module docstring for the mapping)."""
    tasks = task_contenders(suite, out_dir)
    task_records = []
    for (env_id, family), contenders in tasks.items():
        records = {}
        for contender in contenders:
            records[contender.name] = {
                "kind": contender.kind,
                "runs": int(contender.matrices["score"].shape[0]),
                "episodes": int(contender.matrices["score"].shape[1]),
                "failures": contender.failures,
                **interval_estimates({k: contender.matrices[k] for k in ("score", *METRICS)}, reps),
            }
        analytic = [c for c in contenders if c.kind == "analytic"]
        improvement = {
            learned.name: {
                other.name: probability_of_improvement(
                    learned.matrices["score"], other.matrices["score"], reps
                )
                for other in analytic
            }
            for learned in contenders
            if learned.kind == "residual"
        }
        task_records.append(
            {
                "env_id": env_id,
                "family": family,
                "contenders": records,
                "probability_of_improvement": improvement,
                "best_analytic": _best_analytic(records),
            }
        )
    overall_scores = _overall(tasks)
    overall = {
        name: interval_estimates({"score": matrix}, reps)["score"]
        for name, matrix in overall_scores.items()
    }
    return {
        "suite": suite.name,
        "reference": suite.reference,
        "score": f"{suite.reference}'s episode_cost on the same test seed / the contender's",
        "runs": "training seeds (an analytic controller: one run)",
        "tasks": "(env, family); within a task one column per test episode",
        "test_seeds": list(suite.test_seeds()),
        "training_seeds": list(suite.seeds),
        "timesteps": suite.timesteps,
        "bootstrap": {
            "reps": reps,
            "confidence": CONFIDENCE,
            "seed": BOOTSTRAP_SEED,
            "method": "stratified bootstrap (rliable), percentile intervals",
        },
        "per_task": task_records,
        "overall": overall,
        "performance_profiles": performance_profiles(overall_scores, reps),
    }


def _overall(tasks: Mapping[tuple[str, str], list[Contender]]) -> dict[str, np.ndarray]:
    """Score matrices over every task (columns side by side), contenders present in all."""
    names = [c.name for c in next(iter(tasks.values()))]
    return {
        name: np.concatenate(
            [next(c for c in task if c.name == name).matrices["score"] for task in tasks.values()],
            axis=1,
        )
        for name in names
        if all(any(c.name == name for c in task) for task in tasks.values())
    }


def _best_analytic(records: Mapping[str, Mapping[str, Any]]) -> str | None:
    """The analytic controller with the lowest IQM cost."""
    costs = {
        name: r["episode_cost"]["iqm"]
        for name, r in records.items()
        if r["kind"] == "analytic" and r["episode_cost"]["iqm"] is not None
    }
    return min(costs, key=lambda n: costs[n]) if costs else None


def write_reports(
    suite: Suite, out_dir: Path, result: Mapping[str, Any], plots: bool
) -> list[Path]:
    """``aggregate.json``, ``leaderboard.md`` and (with ``plots``) the PNG figures."""
    from ortho_gym.files import write_json_atomic, write_text_atomic

    from .report import leaderboard

    files = [out_dir / "aggregate.json", out_dir / "leaderboard.md"]
    write_json_atomic(files[0], result)
    write_text_atomic(files[1], leaderboard(result))
    if plots:
        from .figures import plot_intervals, plot_profiles

        files += plot_intervals(out_dir / "plots", result)
        files.append(plot_profiles(out_dir / "plots" / "performance_profiles.png", result))
    return files
