"""``leaderboard.md``: one table per env and family, from ``aggregate.json``'s content."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

#: Columns of a task's table: (heading, metric, digits).
COLUMNS: tuple[tuple[str, str, int], ...] = (
    ("IQM score", "score", 3),
    ("IQM cost", "episode_cost", 4),
    ("IQM RMS e_t (mm)", "rms_tangential_error_mm", 3),
    ("IQM RMS Δf (N)", "rms_force_error_N", 3),
)


def _interval(stats: Mapping[str, Any], digits: int) -> str:
    value, (low, high) = stats["iqm"], stats["iqm_ci"]
    if value is None:
        return "–"
    return f"{value:.{digits}g} [{low:.{digits}g}, {high:.{digits}g}]"


def task_table(task: Mapping[str, Any]) -> list[str]:
    """The markdown table of one (env, family), best IQM cost first."""
    contenders: Mapping[str, Mapping[str, Any]] = task["contenders"]
    order = sorted(
        contenders,
        key=lambda n: (
            contenders[n]["episode_cost"]["iqm"] is None,
            contenders[n]["episode_cost"]["iqm"] or 0,
        ),
    )
    lines = [
        "| contender | kind | runs × episodes | "
        + " | ".join(h + " [95% CI]" for h, _, _ in COLUMNS)
        + " | failures |",
        "|" + "---|" * (len(COLUMNS) + 4),
    ]
    for name in order:
        record = contenders[name]
        cells = [_interval(record[metric], digits) for _, metric, digits in COLUMNS]
        lines.append(
            f"| {name} | {record['kind']} | {record['runs']} × {record['episodes']} | "
            + " | ".join(cells)
            + f" | {record['failures']} |"
        )
    return lines


def improvement_lines(task: Mapping[str, Any]) -> list[str]:
    """The probability-of-improvement table of one task, and the verdict against the best."""
    improvement: Mapping[str, Mapping[str, Any]] = task["probability_of_improvement"]
    if not improvement:
        return []
    lines = [
        "",
        "| residual | over | P(improvement) [95% CI] |",
        "|---|---|---|",
    ]
    for learned, against in improvement.items():
        for other, value in against.items():
            p, (low, high) = value["probability"], value["ci"]
            lines.append(f"| {learned} | {other} | {p:.3f} [{low:.3f}, {high:.3f}] |")
    best = task.get("best_analytic")
    if best is not None:
        lines.append("")
        for learned, against in improvement.items():
            contenders = task["contenders"]
            beats_cost = (
                contenders[learned]["episode_cost"]["iqm"] < contenders[best]["episode_cost"]["iqm"]
            )
            low = against[best]["ci"][0]
            verdict = "beats" if beats_cost and low is not None and low > 0.5 else "does not beat"
            lines.append(
                f"{learned} {verdict} the best analytic controller ({best}): IQM cost "
                f"{contenders[learned]['episode_cost']['iqm']:.4g} against "
                f"{contenders[best]['episode_cost']['iqm']:.4g}, P(improvement) 95% CI lower "
                f"bound {low:.3f} (needs > 0.5)."
            )
    return lines


def leaderboard(result: Mapping[str, Any]) -> str:
    """The whole leaderboard (markdown)."""
    lines = [
        f"# Benchmark leaderboard: {result['suite']}",
        "",
        f"Score = {result['score']} (higher is better); runs = {result['runs']}; tasks = "
        f"{result['tasks']}. IQM with stratified-bootstrap "
        f"{int(100 * result['bootstrap']['confidence'])}% CIs "
        f"({result['bootstrap']['reps']} replications). Training seeds "
        f"{_seeds(result['training_seeds'])}, {result['timesteps']} steps each; test seeds "
        f"{_seeds(result['test_seeds'])}.",
    ]
    for task in result["per_task"]:
        lines += ["", f"## {task['env_id']} · {task['family']}", ""]
        lines += task_table(task)
        lines += improvement_lines(task)
        if "ilc" in task["contenders"]:
            lines += [
                "",
                "ilc runs the test episodes as consecutive trials (it learns across them); on a "
                "randomized family the trials are not identical plants.",
            ]
    lines += ["", "## All tasks", "", "| contender | IQM score [95% CI] | mean score [95% CI] |"]
    lines.append("|---|---|---|")
    for name, stats in result["overall"].items():
        mean, (low, high) = stats["mean"], stats["mean_ci"]
        lines.append(f"| {name} | {_interval(stats, 3)} | {mean:.3g} [{low:.3g}, {high:.3g}] |")
    return "\n".join(lines) + "\n"


def _seeds(seeds: Sequence[int]) -> str:
    if len(seeds) > 3 and list(seeds) == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}…{seeds[-1]}"
    return ", ".join(str(s) for s in seeds)
