"""``leaderboard.md``: one table per env and family, from ``aggregate.json``'s content."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

#: Columns of a task's table: (heading, metric, format). The score (in [0, 1]) gets four
#: decimals, so that two scores near 1 that the costs rank apart do not print alike.
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("IQM score", "score", ".4f"),
    ("IQM cost", "episode_cost", ".4g"),
    ("IQM RMS e_t (mm)", "rms_tangential_error_mm", ".3g"),
    ("IQM RMS Δf (N)", "rms_force_error_N", ".3g"),
)
#: Format of a score outside the task tables.
SCORE_FORMAT = ".4f"


def _interval(stats: Mapping[str, Any], spec: str) -> str:
    value, (low, high) = stats["iqm"], stats["iqm_ci"]
    if value is None:
        return "–"
    return f"{value:{spec}} [{low:{spec}}, {high:{spec}}]"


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
        cells = [_interval(record[metric], spec) for _, metric, spec in COLUMNS]
        lines.append(
            f"| {name} | {record['kind']} | {record['runs']} × {record['episodes']} | "
            + " | ".join(cells)
            + f" | {record['failures']} |"
        )
    return lines


def _p_cell(value: Mapping[str, Any]) -> str:
    p, (low, high) = value["probability"], value["ci"]
    mark = " (every pair alike: Clopper–Pearson)" if value.get("unanimous") else ""
    return f"{p:.3f} [{low:.3f}, {high:.3f}]{mark}"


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
            lines.append(f"| {learned} | {other} | {_p_cell(value)} |")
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
                f"{contenders[best]['episode_cost']['iqm']:.4g}, P(improvement) "
                f"{_p_cell(against[best])} (the rule: a lower IQM cost and a 95% CI lower "
                "bound > 0.5)."
            )
    return lines


def family_lines(result: Mapping[str, Any]) -> list[str]:
    """Per family name: the best analytic controller and each residual's P(improvement)."""
    families: Sequence[Mapping[str, Any]] = result.get("per_family", [])
    if not families:
        return []
    lines = [
        "",
        "## Against the best analytic controller, per family",
        "",
        "The best analytic (or learning) controller of each family by IQM score over its envs, "
        "and each residual's probability of improvement over it (stratified per env).",
        "",
        "| family | best analytic [IQM score] | residual [IQM score] | P(improvement) [95% CI] "
        "| verdict |",
        "|---|---|---|---|---|",
    ]
    for family in families:
        best = family["best_analytic"]
        best_cell = f"{best} {_interval(family['best_iqm_score'], SCORE_FORMAT)}"
        for name, verdict in family["residuals"].items():
            word = "beats it" if verdict["beats"] else "does not beat it"
            mine = _interval(verdict["iqm_score"], SCORE_FORMAT)
            lines.append(
                f"| {family['family']} | {best_cell} | {name} {mine} "
                f"| {_p_cell(verdict['improvement'])} | {word} |"
            )
    return lines


def leaderboard(result: Mapping[str, Any]) -> str:
    """The whole leaderboard (markdown)."""
    lines = [
        f"# Benchmark leaderboard: {result['suite']}",
        "",
        f"Score = {result['score']} (higher is better; the score and the cost rank alike). "
        f"Runs = {result['runs']}. Tasks = {result['tasks']}. IQM and P(improvement) with "
        f"{int(100 * result['bootstrap']['confidence'])}% CIs of a "
        f"{result['bootstrap']['method']} ({result['bootstrap']['reps']} replications). "
        f"Budgets per training seed ({_seeds(result['training_seeds'])}): a residual "
        f"{result['timesteps']} steps, a learning controller "
        f"{result.get('learning_trials', '–')} trials. Test seeds "
        f"{_seeds(result['test_seeds'])}.",
    ]
    for task in result["per_task"]:
        lines += ["", f"## {task['env_id']} · {task['family']}", ""]
        if "cost_bound" in task:
            lines += [f"Episode cost bound C_max = {task['cost_bound']:.6g}.", ""]
        lines += task_table(task)
        lines += improvement_lines(task)
    lines += family_lines(result)
    lines += [
        "",
        "## All tasks",
        "",
        "The mean over the tasks of each task's IQM (mean) score, each task resampled within "
        "itself; best first.",
        "",
        "| contender | kind | IQM score [95% CI] | mean score [95% CI] |",
        "|---|---|---|---|",
    ]
    overall: Mapping[str, Mapping[str, Any]] = result["overall"]
    ranked = sorted(overall, key=lambda n: (overall[n]["iqm"] is None, -(overall[n]["iqm"] or 0)))
    for name in ranked:
        stats = overall[name]
        mean, (low, high) = stats["mean"], stats["mean_ci"]
        lines.append(
            f"| {name} | {stats.get('kind', '')} | {_interval(stats, SCORE_FORMAT)} | "
            f"{mean:{SCORE_FORMAT}} [{low:{SCORE_FORMAT}}, {high:{SCORE_FORMAT}}] |"
        )
    return "\n".join(lines) + "\n"


def _seeds(seeds: Sequence[int]) -> str:
    if len(seeds) > 3 and list(seeds) == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}…{seeds[-1]}"
    return ", ".join(str(s) for s in seeds)
