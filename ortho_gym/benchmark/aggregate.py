"""Aggregation across training seeds and test episodes: IQM, mean, probability of improvement.

The data of a task (env, family): for every contender a (runs × episodes) matrix of each
metric, one row per run and one column per test episode; every contender's column i is
``reset(seed=test_seed + i)``, the same plant and start state (checked: the rows' ``seed``
and ``plant`` must agree across contenders, :func:`check_same_episodes`).

* **runs**: a residual has one run per training seed; a learning controller (``ilc``, kind
  ``learning``) one learned memory per training seed, evaluated frozen; an analytic
  controller one run (nothing is trained).
* **score** (higher is better): s = 1 − C / C_max, with C the ``episode_cost`` and C_max
  the cost no episode of the task can exceed (:func:`episode_cost_bound`: the per-step cap
  plus the largest action cost, over every policy step of the episode; a failure pays the
  cap for every step left, within the bound). Why this score: it is a fixed affine map of
  the cost, the same for every contender of a task, so on one task the score's IQM is
  exactly 1 − IQM(C)/C_max and the two always rank alike (the IQM trims the same
  episodes); it needs no reference controller (the old score, ``hybrid``'s cost over the
  contender's, divided by a reference that sits at the cap on some families and moved
  with the reference's own episodes, so score and cost could rank two contenders in
  opposite orders); and it is in [0, 1] on every task, so scores of different envs and
  families can be averaged. 0 is an episode at the bound (failed at once, or at the cap
  throughout), 1 a perfect one.
* **intervals**: percentile intervals (95 %) of a *crossed* bootstrap: each replication
  draws, with replacement, whole runs (training seeds: a run's policy or memory acts on
  every episode) and, independently, test episodes, and recomputes the statistic. An
  analytic controller's interval then reflects its episodes, a residual's its seeds and
  its episodes, and no interval is zero-width unless the resampled values cannot change
  the statistic (every value equal).
* **probability of improvement** P(X > Y) of contender X over Y (the score, so lower cost
  wins; ties count ½): per test episode the fraction of (run of X, run of Y) pairs that X
  wins, averaged over the episodes (:func:`pairwise_wins`). Its interval is a *paired*
  crossed bootstrap: the same resampled episodes for X and Y (the comparison is paired
  by episode), X's and Y's runs resampled each within its own contender (stratified by
  contender). When every pair of every episode compares alike no resample differs, and the
  interval is Clopper–Pearson's for m of m episodes won or lost (:func:`unanimous_interval`):
  only an all-tied comparison has a zero-width interval. Over several tasks (a family on
  several envs) the point is the mean over the tasks and every task is resampled within
  itself (stratified by task).
* **all tasks**: the IQM and mean of the score stratified per task: the mean over the
  tasks of each task's IQM (or mean), each task resampled within itself, so every
  (env, family) weighs the same whatever its spread (rather than pooling every episode
  column as one sample).

Why not rliable's bootstrap or ``scipy.stats.bootstrap`` for the intervals: rliable's
``StratifiedIndependentBootstrap`` resamples the runs within each column and each
contender independently: with one run (an analytic controller) nothing is resampled and
its probability of improvement had a zero-width interval ([0.6, 0.6] for a 12-of-20
split); its ``task_bootstrap`` resamples the columns, but independently for X and Y, which
breaks the pairing by episode. ``scipy.stats.bootstrap`` resamples one axis of
observations (``paired=True``: jointly across samples of one length), not runs of
different counts crossed with episodes. The crossed bootstrap is a few lines of numpy
(:func:`_resampled`, :func:`_draw_counts`), drawn from
``numpy.random.default_rng(BOOTSTRAP_SEED)`` afresh at every call, so the same inputs
give the same intervals bit for bit. rliable is kept for the performance profiles
(fraction of run × episode scores above τ).

The same statistics of ``episode_cost``, ``rms_tangential_error_mm`` and
``rms_force_error_N`` go into the leaderboard.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .plan import analytic_key, cells, evaluation_kwargs, learner_runs, learning_controllers
from .suite import Suite

#: Metrics of the leaderboard besides the score (lower is better for all three).
METRICS: tuple[str, ...] = ("episode_cost", "rms_tangential_error_mm", "rms_force_error_N")
#: Seed of every bootstrap.
BOOTSTRAP_SEED = 0
#: Confidence of the intervals.
CONFIDENCE = 0.95
#: Points of the performance profiles.
PROFILE_POINTS = 41
#: Kinds of contender: no training, a learned memory (evaluated frozen), a learned residual.
KINDS: tuple[str, ...] = ("analytic", "learning", "residual")
#: The kinds the residuals are judged against (the controllers without a neural network).
BASELINE_KINDS: tuple[str, ...] = ("analytic", "learning")
#: What the score is, in ``aggregate.json`` and the leaderboard.
SCORE_TEXT = (
    "1 − episode_cost / C_max, C_max the task's episode cost bound (cost cap plus the largest "
    "action cost, every policy step); the same affine map of the cost for every contender"
)


@dataclass(frozen=True)
class Contender:
    """One contender of one task: its kind and its (runs × episodes) matrices by metric."""

    name: str
    kind: str  # one of KINDS
    matrices: Mapping[str, np.ndarray]
    failures: int


# ---------------------------------------------------------------------------- the bound
def episode_cost_bound(env_id: str, env_kwargs: Mapping[str, Any]) -> float:
    """C_max: the largest ``episode_cost`` an episode of this env can have.

    Every policy step costs at most c_max (the capped tracking terms) + w_a (the action cost
    w_a ‖a‖²/n with a ∈ [−1, 1]ⁿ), and a failure pays c_max for every step left, so
    C_max = ⌈(n_ticks − 1) / ticks_per_step⌉ · (c_max + w_a). Built from the env's own
    setup (its duration, policy rate and reward), the same for every contender.
    """
    import gymnasium as gym

    import ortho_gym  # noqa: F401 (registers the ids)
    from ortho_gym.evaluation.episode import contact_env

    env = gym.make(env_id, controller="hybrid", **dict(env_kwargs))
    try:
        inner = contact_env(env)
        steps = math.ceil((inner.reference.n_ticks - 1) / inner.setup.ticks_per_step)
        reward = inner.setup.reward
        return float(steps * (reward.cost_cap + reward.action))
    finally:
        env.close()


def score_of(costs: np.ndarray, bound: float) -> np.ndarray:
    """s = 1 − C / C_max (higher is better; in [0, 1] for costs within the bound)."""
    return 1.0 - np.asarray(costs, dtype=float) / bound


# ---------------------------------------------------------------------------- reading
def task_contenders(
    suite: Suite, out_dir: Path
) -> tuple[dict[tuple[str, str], list[Contender]], dict[tuple[str, str], float]]:
    """The contenders of every (env, family) from the evaluations' ``episodes.csv``, and the
    cost bound C_max of every (env, family)."""
    from ortho_gym.evaluation.results import EPISODES_FILE, read_episodes

    out: dict[tuple[str, str], list[Contender]] = {}
    bounds: dict[tuple[str, str], float] = {}
    episodes = suite.test_episodes
    learning = learning_controllers(suite)
    for env_id in suite.envs:
        for family in suite.families:
            raw: dict[str, list[list[Mapping[str, Any]]]] = {}
            kinds: dict[str, str] = {}
            for controller in suite.controllers:
                if controller in learning:
                    continue
                rows = read_episodes(
                    out_dir / analytic_key(env_id, family, controller) / EPISODES_FILE
                )
                raw[controller] = [_ordered(rows, controller, episodes)]
                kinds[controller] = "analytic"
            trained = [(run, run.controller, "learning") for run in learner_runs(suite)]
            trained += [(cell, cell.contender, "residual") for cell in cells(suite)]
            for unit, name, kind in trained:  # one run per training seed
                if unit.env_id != env_id or unit.family != family:
                    continue
                raw[name] = [
                    _ordered(
                        read_episodes(out_dir / unit.eval_key(seed) / EPISODES_FILE),
                        name,
                        episodes,
                    )
                    for seed in suite.seeds
                ]
                kinds[name] = kind
            check_same_episodes(raw, f"{env_id} · {family.name}")
            bound = episode_cost_bound(env_id, evaluation_kwargs(suite, family))
            bounds[(env_id, family.name)] = bound
            out[(env_id, family.name)] = [
                _contender(name, kinds[name], runs, bound) for name, runs in raw.items()
            ]
    return out, bounds


def _contender(
    name: str, kind: str, runs: Sequence[Sequence[Mapping[str, Any]]], bound: float
) -> Contender:
    matrices = {
        metric: np.array([[float(r[metric]) for r in run] for run in runs]) for metric in METRICS
    }
    matrices["score"] = score_of(matrices["episode_cost"], bound)
    failures = sum(1 for run in runs for r in run if r.get("failure"))
    return Contender(name, kind, matrices, failures)


def _ordered(
    rows: Sequence[Mapping[str, Any]], label: str, episodes: int
) -> list[Mapping[str, Any]]:
    """The rows of ``label``, episode 0 … episodes − 1 (``ValueError`` when one is missing)."""
    by_episode = {int(r["episode"]): r for r in rows if r["controller"] == label}
    missing = [i for i in range(episodes) if i not in by_episode]
    if missing:
        raise ValueError(f"the evaluation of {label} lacks episode(s) {missing}")
    return [by_episode[i] for i in range(episodes)]


def check_same_episodes(
    raw: Mapping[str, Sequence[Sequence[Mapping[str, Any]]]], task: str
) -> None:
    """``ValueError`` unless episode i has the same seed and plant for every contender's run."""
    first_name = next(iter(raw))
    first = raw[first_name][0]
    for name, runs in raw.items():
        for k, run in enumerate(runs):
            for i, (row, ref) in enumerate(zip(run, first, strict=True)):
                same_seed = int(row["seed"]) == int(ref["seed"])
                same_plant = _plant(row) == _plant(ref)
                if not (same_seed and same_plant):
                    raise ValueError(
                        f"{task}: test episode {i} of {name} (run {k}) is not {first_name}'s: "
                        f"seed {row['seed']} plant {row.get('plant')} against seed "
                        f"{ref['seed']} plant {ref.get('plant')}"
                    )


def _plant(row: Mapping[str, Any]) -> Any:
    text = row.get("plant") or "{}"
    return json.loads(text) if isinstance(text, str) else text


# ---------------------------------------------------------------------------- the bootstrap
def _draw_counts(rng: np.random.Generator, size: int, reps: int) -> np.ndarray:
    """(reps, size) times each of ``size`` items is drawn in ``size`` draws with replacement."""
    drawn = rng.integers(0, size, size=(reps, size))
    counts = np.zeros((reps, size), dtype=np.int64)
    np.add.at(counts, (np.arange(reps)[:, None], drawn), 1)
    return counts


def _resampled(matrix: np.ndarray, rng: np.random.Generator, reps: int) -> np.ndarray:
    """(reps, runs · columns) crossed resamples of ``matrix`` (whole runs × episodes)."""
    runs, columns = matrix.shape
    rows = rng.integers(0, runs, size=(reps, runs))
    cols = rng.integers(0, columns, size=(reps, columns))
    return matrix[rows[:, :, None], cols[:, None, :]].reshape(reps, -1)


def _iqm(values: np.ndarray, axis: int | None) -> np.ndarray:
    """Interquartile mean (the mean of the middle 50 %, as rliable's ``aggregate_iqm``)."""
    from scipy.stats import trim_mean

    return np.asarray(trim_mean(values, proportiontocut=0.25, axis=axis))


def _percentiles(values: np.ndarray) -> list[float | None]:
    tail = 100 * (1 - CONFIDENCE) / 2
    low, high = np.percentile(values, [tail, 100 - tail])
    return [_finite(low), _finite(high)]


def _finite(value: Any) -> float | None:
    number = float(value)
    return number if math.isfinite(number) else None


# ---------------------------------------------------------------------------- statistics
def stratified_estimates(matrices: Sequence[np.ndarray], reps: int) -> dict[str, Any]:
    """IQM and mean over tasks, stratified: the mean over the tasks of each task's IQM (or
    mean) of its (runs × episodes) matrix, with crossed-bootstrap 95 % CIs (each task
    resampled within itself)."""
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    iqm_point = float(np.mean([_iqm(m.ravel(), None) for m in matrices]))
    mean_point = float(np.mean([np.mean(m) for m in matrices]))
    iqm_reps = np.zeros(reps)
    mean_reps = np.zeros(reps)
    for matrix in matrices:
        sample = _resampled(np.asarray(matrix, dtype=float), rng, reps)
        iqm_reps += _iqm(sample, axis=1) / len(matrices)
        mean_reps += sample.mean(axis=1) / len(matrices)
    return {
        "iqm": _finite(iqm_point),
        "iqm_ci": _percentiles(iqm_reps),
        "mean": _finite(mean_point),
        "mean_ci": _percentiles(mean_reps),
    }


def interval_estimates(matrices: Mapping[str, np.ndarray], reps: int) -> dict[str, dict[str, Any]]:
    """IQM and mean with crossed-bootstrap CIs of each (runs × episodes) matrix.

    Every matrix is resampled with the same draws (the bootstrap restarts from its seed),
    so the score's and the cost's intervals are images of each other.
    """
    return {name: stratified_estimates([matrix], reps) for name, matrix in matrices.items()}


def pairwise_wins(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """W[a, b, j] = 1 if x[a, j] > y[b, j], ½ if equal, 0 otherwise (runs a of X, b of Y)."""
    xa = np.asarray(x, dtype=float)[:, None, :]
    yb = np.asarray(y, dtype=float)[None, :, :]
    return (xa > yb) + 0.5 * (xa == yb)


def probability_of_improvement(
    x: np.ndarray | Sequence[np.ndarray], y: np.ndarray | Sequence[np.ndarray], reps: int
) -> dict[str, Any]:
    """P(X > Y) with its paired crossed-bootstrap 95 % CI (see the module docstring).

    ``x``, ``y``: (runs × episodes) score matrices of one task (the same episodes in the
    same columns), or lists of them, one pair per task (the point is then the mean over the
    tasks, each task resampled within itself). On one task
    P = (1/m) Σ_j (1/(n_x n_y)) Σ_a Σ_b W[a, b, j].

    ``unanimous``: every pair of every episode compared the same way. Every resample then
    gives the point, so the bootstrap's interval would be zero-width although only m
    episodes were seen; the interval is instead :func:`unanimous_interval` (Clopper–Pearson
    for m of m episodes won, or lost). Only when every pair ties is it [0.5, 0.5].
    """
    xs = [x] if isinstance(x, np.ndarray) else list(x)
    ys = [y] if isinstance(y, np.ndarray) else list(y)
    if len(xs) != len(ys) or not xs:
        raise ValueError(f"P(improvement) needs pairs of tasks, got {len(xs)} and {len(ys)}")
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    point = 0.0
    replicated = np.zeros(reps)
    outcomes: set[float] = set()
    episodes = 0
    for xt, yt in zip(xs, ys, strict=True):
        if xt.shape[1] != yt.shape[1]:
            raise ValueError(f"X has {xt.shape[1]} episodes, Y {yt.shape[1]}: not paired")
        wins = pairwise_wins(xt, yt)
        point += float(wins.mean()) / len(xs)
        outcomes.update(float(v) for v in np.unique(wins))
        episodes += xt.shape[1]
        cx = _draw_counts(rng, xt.shape[0], reps)
        cy = _draw_counts(rng, yt.shape[0], reps)
        cc = _draw_counts(rng, xt.shape[1], reps)  # the same episodes for X and Y: paired
        # in halves, integers: the sums are exact, so a unanimous comparison gives its point
        halves = np.einsum("ra,rb,rj,abj->r", cx, cy, cc, np.rint(2 * wins).astype(np.int64))
        replicated += halves / (2 * wins.size) / len(xs)
    unanimous = len(outcomes) == 1
    ci = unanimous_interval(outcomes.pop(), episodes) if unanimous else _percentiles(replicated)
    return {"probability": _finite(point), "ci": ci, "unanimous": unanimous}


def unanimous_interval(outcome: float, episodes: int) -> list[float | None]:
    """The 95 % interval of P when every pair of ``episodes`` episodes gave ``outcome``.

    Clopper–Pearson for ``episodes`` of ``episodes`` won: [(α/2)^(1/m), 1] (m = 20:
    [0.832, 1]); lost: [0, 1 − (α/2)^(1/m)]; tied: [0.5, 0.5] (nothing tells X from Y).
    """
    if outcome == 0.5:
        return [0.5, 0.5]
    bound = ((1 - CONFIDENCE) / 2) ** (1 / episodes)
    return [bound, 1.0] if outcome == 1.0 else [0.0, 1.0 - bound]


def performance_profiles(scores: Mapping[str, np.ndarray], reps: int) -> dict[str, Any]:
    """Score distributions (fraction of run × episode scores > τ) with rliable's CIs."""
    from rliable import library as rly

    values = np.concatenate([m.ravel() for m in scores.values()])
    low, high = float(values.min()), float(values.max())
    pad = 0.05 * max(high - low, 1e-3)
    tau = np.linspace(low - pad, high + pad, PROFILE_POINTS)
    np.random.seed(BOOTSTRAP_SEED)  # noqa: NPY002 (rliable draws from numpy's global generator)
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


# ---------------------------------------------------------------------------- the aggregate
def aggregate(suite: Suite, out_dir: Path, reps: int = 2000) -> dict[str, Any]:
    """The content of ``aggregate.json`` (see the module docstring for the mapping)."""
    tasks, bounds = task_contenders(suite, out_dir)
    task_records = [
        _task_record(env_id, family, contenders, bounds[(env_id, family)], reps)
        for (env_id, family), contenders in tasks.items()
    ]
    overall_scores = _overall(tasks)
    overall = {
        name: {"kind": kind, **stratified_estimates(matrices, reps)}
        for name, (kind, matrices) in overall_scores.items()
    }
    pooled = {name: np.concatenate(m, axis=1) for name, (_, m) in overall_scores.items()}
    return {
        "suite": suite.name,
        "score": SCORE_TEXT,
        "runs": "training seeds (a residual: one trained policy each; a learning controller: "
        "one memory learned on its training trials each, evaluated frozen; an analytic "
        "controller: one run)",
        "tasks": "(env, family); within a task one column per test episode, the same episode "
        "(seed, plant, start state) for every contender",
        "test_seeds": list(suite.test_seeds()),
        "training_seeds": list(suite.seeds),
        "timesteps": suite.timesteps,
        "learning_trials": suite.learning_trials,
        "bootstrap": {
            "reps": reps,
            "confidence": CONFIDENCE,
            "seed": BOOTSTRAP_SEED,
            "method": "crossed bootstrap (whole runs × test episodes, each with replacement), "
            "paired by episode for P(improvement), stratified per task across tasks; "
            "percentile intervals",
        },
        "per_task": task_records,
        "per_family": _family_verdicts(suite, tasks, reps),
        "overall": overall,
        "performance_profiles": performance_profiles(pooled, reps),
    }


def _task_record(
    env_id: str, family: str, contenders: Sequence[Contender], bound: float, reps: int
) -> dict[str, Any]:
    records = {
        c.name: {
            "kind": c.kind,
            "runs": int(c.matrices["score"].shape[0]),
            "episodes": int(c.matrices["score"].shape[1]),
            "failures": c.failures,
            **interval_estimates({k: c.matrices[k] for k in ("score", *METRICS)}, reps),
        }
        for c in contenders
    }
    baselines = [c for c in contenders if c.kind in BASELINE_KINDS]
    improvement = {
        learned.name: {
            other.name: probability_of_improvement(
                learned.matrices["score"], other.matrices["score"], reps
            )
            for other in baselines
        }
        for learned in contenders
        if learned.kind == "residual"
    }
    return {
        "env_id": env_id,
        "family": family,
        "cost_bound": bound,
        "contenders": records,
        "probability_of_improvement": improvement,
        "best_analytic": best_baseline(records),
    }


def _overall(
    tasks: Mapping[tuple[str, str], list[Contender]],
) -> dict[str, tuple[str, list[np.ndarray]]]:
    """Per contender present in every task: its kind and its score matrices, task by task."""
    names = [c.name for c in next(iter(tasks.values()))]
    out: dict[str, tuple[str, list[np.ndarray]]] = {}
    for name in names:
        found = [next((c for c in task if c.name == name), None) for task in tasks.values()]
        present = [c for c in found if c is not None]
        if len(present) == len(found):
            out[name] = (present[0].kind, [c.matrices["score"] for c in present])
    return out


def best_baseline(records: Mapping[str, Mapping[str, Any]]) -> str | None:
    """The analytic or learning controller with the lowest IQM cost (the highest IQM score)."""
    costs = {
        name: r["episode_cost"]["iqm"]
        for name, r in records.items()
        if r["kind"] in BASELINE_KINDS and r["episode_cost"]["iqm"] is not None
    }
    return min(costs, key=lambda n: costs[n]) if costs else None


def _family_verdicts(
    suite: Suite,
    tasks: Mapping[tuple[str, str], list[Contender]],
    reps: int,
) -> list[dict[str, Any]]:
    """Per family name (over its envs): the best baseline by stratified IQM score, and every
    residual's P(improvement) over it with its interval (stratified per env)."""
    out = []
    for family in suite.families:
        keys = [key for key in tasks if key[1] == family.name]
        members = [{c.name: c for c in tasks[key]} for key in keys]
        common = [n for n in members[0] if all(n in m for m in members)]
        baselines = [n for n in common if members[0][n].kind in BASELINE_KINDS]
        if not baselines:
            continue
        iqm = {
            n: stratified_estimates([m[n].matrices["score"] for m in members], reps)
            for n in baselines
        }
        best = max(baselines, key=lambda n: iqm[n]["iqm"] or -math.inf)
        residuals = [n for n in common if members[0][n].kind == "residual"]
        verdicts = {}
        for name in residuals:
            mine = stratified_estimates([m[name].matrices["score"] for m in members], reps)
            p = probability_of_improvement(
                [m[name].matrices["score"] for m in members],
                [m[best].matrices["score"] for m in members],
                reps,
            )
            low = p["ci"][0]
            beats = (mine["iqm"] or -math.inf) > (iqm[best]["iqm"] or -math.inf) and (
                low is not None and low > 0.5
            )
            verdicts[name] = {"iqm_score": mine, "improvement": p, "beats": beats}
        out.append(
            {
                "family": family.name,
                "envs": [key[0] for key in keys],
                "best_analytic": best,
                "best_iqm_score": iqm[best],
                "residuals": verdicts,
            }
        )
    return out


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
