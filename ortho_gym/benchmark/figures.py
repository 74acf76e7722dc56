"""The benchmark's figures (matplotlib, Agg): interval estimates and performance profiles."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

#: Colour of the residual contenders (as in the evaluation plots: purple).
RESIDUAL_COLOUR = "tab:purple"
ANALYTIC_COLOUR = "tab:blue"
LEARNING_COLOUR = "tab:green"
#: Bar colour of each contender kind.
KIND_COLOURS = {
    "residual": RESIDUAL_COLOUR,
    "analytic": ANALYTIC_COLOUR,
    "learning": LEARNING_COLOUR,
}


def _save(fig: Any, path: Path) -> Path:
    import io

    from ortho_gym.files import write_bytes_atomic

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120, bbox_inches="tight")
    write_bytes_atomic(path, buffer.getvalue())
    return path


def plot_intervals(directory: Path, result: Mapping[str, Any]) -> list[Path]:
    """Per task, IQM score and IQM cost with their 95 % CIs, one bar per contender."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    from ortho_gym.evaluation.results import env_slug

    files = []
    for task in result["per_task"]:
        contenders = task["contenders"]
        names = list(contenders)
        fig, axes = plt.subplots(1, 2, figsize=(10, 0.5 * len(names) + 1.5))
        for ax, metric, label, scale in (
            (axes[0], "score", "IQM score (1 − cost / C_max)", "linear"),
            (axes[1], "episode_cost", "IQM episode cost", "log"),
        ):
            for k, name in enumerate(names):
                stats = contenders[name][metric]
                if stats["iqm"] is None:
                    continue
                low, high = stats["iqm_ci"]
                colour = KIND_COLOURS.get(contenders[name]["kind"], ANALYTIC_COLOUR)
                ax.barh(k, high - low, left=low, height=0.6, color=colour, alpha=0.5)
                ax.plot([stats["iqm"]] * 2, [k - 0.3, k + 0.3], color="black", lw=1.5)
            ax.set_xscale(scale)
            if scale == "log":
                ax.xaxis.set_minor_formatter(NullFormatter())  # labels of 2×10³, 3×10³… overlap
            ax.set_yticks(range(len(names)), names)
            ax.set_xlabel(label)
            ax.grid(axis="x", which="both", alpha=0.3)
        axes[1].set_yticklabels([])
        fig.suptitle(f"{task['env_id']} · {task['family']}: IQM with 95% CIs")
        path = directory / f"{env_slug(task['env_id'])}_{task['family']}_intervals.png"
        files.append(_save(fig, path))
        plt.close(fig)
    return files


def plot_profiles(path: Path, result: Mapping[str, Any]) -> Path:
    """Performance profiles over every task: fraction of scores above τ, with CIs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = result["performance_profiles"]
    tau = data["tau"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, profile in data["profiles"].items():
        line = ax.plot(tau, profile["fraction"], label=name, lw=1.5)[0]
        ax.fill_between(
            tau, profile["ci_low"], profile["ci_high"], color=line.get_color(), alpha=0.2
        )
    ax.set_xlabel("score τ (1 − cost / C_max)")
    ax.set_ylabel("fraction of runs × episodes with score > τ")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Performance profiles (95% CIs)")
    out = _save(fig, path)
    plt.close(fig)
    return out
