"""Learning across episodes, side by side: ILC trials, a residual's learning curve, analytic bands.

One task with one fixed perturbed plant (e.g. ``scenario=payload``). The x axis is *episodes of
experience* on that task:

* the iterative learning controllers (``ilc``, ``ilc_paper``): trial k has had k earlier
  trials, so its point is at x = k; its error is that of trial k itself (the ILC learns on the
  trial it is judged on; its env defaults to identical resets, ``randomize=False``);
* a trained residual: its validation during training (``eval/metrics.json`` of the training
  run, the mean over the held-out validation seeds 1 000 000 + i) at x = training steps /
  steps per episode (duration × policy rate);
* each analytic controller, which does not learn: a horizontal band, the interquartile range
  of its held-out episodes on the same validation seeds, with its median as a line.

The y axes are the RMS tangential tip error (mm) and the RMS normal-force error (N) of the
episode, both logarithmic. ::

    python -m ortho_gym.experience --residual-run RUN_DIR --trials 30 \\
        --out docs/figures/experience_polish_sphere_payload.png

prints the figures as Markdown tables too. The env and its arguments come from the training
run's ``config.json``, so the ILC, the residual and the bands see the same plant.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from matplotlib.figure import Figure

from ortho_gym.evaluation import run_episode
from ortho_gym.files import ensure_directory, write_text_atomic

#: First validation seed of ``ortho-gym train`` (the residual's curve); the bands use the same.
VALIDATION_SEED = 1_000_000
#: The analytic controllers drawn as bands by default.
DEFAULT_BANDS: tuple[str, ...] = ("hybrid", "adaptive", "impedance", "raibert_craig")
#: The learning controllers drawn as trial-by-trial curves by default.
DEFAULT_LEARNERS: tuple[str, ...] = ("ilc", "ilc_paper")


@dataclass(frozen=True)
class CurvePoint:
    """One point of a learning curve.

    episodes: episodes of experience before this one (trials, or training steps / steps per
        episode). rms_tangential_error_mm (mm), rms_force_error_N (N): the episode's (or the
        mean over the validation episodes). failures: episodes that ended early.
    """

    episodes: float
    rms_tangential_error_mm: float
    rms_force_error_N: float
    failures: int


@dataclass(frozen=True)
class Band:
    """An analytic controller's held-out errors: (25 %, 50 %, 75 %) quantiles, mm and N."""

    controller: str
    tangential_mm: tuple[float, float, float]
    force_N: tuple[float, float, float]
    failures: int


@dataclass(frozen=True)
class Task:
    """The task of a training run: env id, env arguments, steps per episode, and the name of
    the run's policy (``<base>+residual``)."""

    env_id: str
    env_kwargs: Mapping[str, Any]
    steps_per_episode: int
    policy_name: str


def task_of_run(run_dir: Path) -> Task:
    """The env id and arguments of a training run (``config.json``) and its episode length."""
    import ortho_gym  # noqa: F401  (registers the ids)

    config = json.loads((run_dir / "config.json").read_text())
    env_kwargs = dict(config.get("env_kwargs") or {})
    env = gym.make(config["env_id"], **env_kwargs)
    try:
        setup = env.unwrapped.setup  # type: ignore[attr-defined]
        steps = round(setup.task.duration / (setup.time_step * setup.ticks_per_step))
    finally:
        env.close()
    policy = config.get("policy_name", f"{config['controller']}+residual")
    return Task(config["env_id"], env_kwargs, int(steps), policy)


def residual_curve(run_dir: Path, steps_per_episode: int) -> list[CurvePoint]:
    """The validation curve of a training run, x in episodes of training experience."""
    rows = json.loads((run_dir / "eval" / "metrics.json").read_text())
    return [
        CurvePoint(
            episodes=float(row["timesteps"]) / steps_per_episode,
            rms_tangential_error_mm=float(row["rms_tangential_error_mm"]),
            rms_force_error_N=float(row["rms_force_error_N"]),
            failures=int(row["failures"]),
        )
        for row in rows
    ]


def learner_curve(task: Task, controller: str, n_trials: int) -> list[CurvePoint]:
    """``n_trials`` consecutive trials of a learning controller from an empty memory."""
    env = gym.make(task.env_id, controller=controller, **dict(task.env_kwargs))
    try:
        points = []
        for k in range(n_trials):
            options = {"reset_learning": True} if k == 0 else None
            run = run_episode(env, seed=VALIDATION_SEED if k == 0 else None, options=options)
            points.append(
                CurvePoint(
                    episodes=float(k),
                    rms_tangential_error_mm=float(run.metrics["rms_tangential_error_mm"]),
                    rms_force_error_N=float(run.metrics["rms_force_error_N"]),
                    failures=int(run.metrics["failure"] is not None),
                )
            )
        return points
    finally:
        env.close()


def _quartiles(values: Sequence[float]) -> tuple[float, float, float]:
    q = np.quantile(np.asarray(values, dtype=float), [0.25, 0.5, 0.75])
    return (float(q[0]), float(q[1]), float(q[2]))


def analytic_band(task: Task, controller: str, n_episodes: int) -> Band:
    """``controller`` on the validation seeds VALIDATION_SEED + i, i < ``n_episodes``."""
    env = gym.make(task.env_id, controller=controller, **dict(task.env_kwargs))
    try:
        runs = [run_episode(env, seed=VALIDATION_SEED + i) for i in range(n_episodes)]
    finally:
        env.close()
    return Band(
        controller=controller,
        tangential_mm=_quartiles([float(r.metrics["rms_tangential_error_mm"]) for r in runs]),
        force_N=_quartiles([float(r.metrics["rms_force_error_N"]) for r in runs]),
        failures=sum(r.metrics["failure"] is not None for r in runs),
    )


def plot_experience(
    path: Path,
    learners: Mapping[str, Sequence[CurvePoint]],
    residual: tuple[str, Sequence[CurvePoint]] | None,
    bands: Sequence[Band],
    title: str,
) -> Path:
    """Two panels (tangential mm, force N) against episodes of experience; PNG at ``path``."""
    fig = Figure(figsize=(12, 4.6))
    axes = fig.subplots(1, 2)
    colors = [f"C{i}" for i in range(10)]
    for ax, attr, band_attr, label in (
        (axes[0], "rms_tangential_error_mm", "tangential_mm", "RMS tangential error (mm)"),
        (axes[1], "rms_force_error_N", "force_N", "RMS force error (N)"),
    ):
        for i, band in enumerate(bands):
            low, mid, high = getattr(band, band_attr)
            color = colors[(i + 3) % 10]
            ax.axhspan(low, high, color=color, alpha=0.15, lw=0)
            ax.axhline(mid, color=color, ls="--", lw=1, label=f"{band.controller} (IQR)")
        for i, (name, points) in enumerate(learners.items()):
            ax.plot(
                [p.episodes for p in points],
                [getattr(p, attr) for p in points],
                "o-",
                ms=3,
                color=colors[i],
                label=f"{name} (trial k)",
            )
        if residual is not None:
            name, points = residual
            ax.plot(
                [p.episodes for p in points],
                [getattr(p, attr) for p in points],
                "s-",
                ms=4,
                color=colors[2],
                label=f"{name} (validation)",
            )
        ax.set_yscale("log")
        ax.set_xlabel("episodes of experience on the task")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[1].legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    ensure_directory(path.parent)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    tmp.replace(path)
    return path


def markdown(
    learners: Mapping[str, Sequence[CurvePoint]],
    residual: tuple[str, Sequence[CurvePoint]] | None,
    bands: Sequence[Band],
) -> str:
    """The figures as Markdown: one table of curves, one of bands."""
    lines = [
        "| curve | episodes of experience | RMS e_t (mm) | RMS Δf (N) | failures |",
        "|---|---|---|---|---|",
    ]
    curves = dict(learners)
    if residual is not None:
        curves[f"{residual[0]} (validation)"] = residual[1]
    for name, points in curves.items():
        for p in points:
            lines.append(
                f"| {name} | {p.episodes:g} | {p.rms_tangential_error_mm:.3g} | "
                f"{p.rms_force_error_N:.3g} | {p.failures} |"
            )
    lines += [
        "",
        "| analytic controller | RMS e_t (mm): 25 / 50 / 75 % | RMS Δf (N): 25 / 50 / 75 % "
        "| failures |",
        "|---|---|---|---|",
    ]
    for band in bands:
        t = " / ".join(f"{v:.3g}" for v in band.tangential_mm)
        f = " / ".join(f"{v:.3g}" for v in band.force_N)
        lines.append(f"| {band.controller} | {t} | {f} | {band.failures} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        prog="python -m ortho_gym.experience",
        description="Learning across episodes: ILC trials, a residual's validation curve and "
        "the analytic controllers as bands, on the task of a training run.",
    )
    parser.add_argument("--residual-run", type=Path, required=True, help="ortho-gym train --out")
    parser.add_argument("--trials", type=int, default=30, help="ILC trials (default 30)")
    parser.add_argument("--episodes", type=int, default=10, help="held-out episodes per band")
    parser.add_argument("--learners", nargs="*", default=list(DEFAULT_LEARNERS))
    parser.add_argument("--bands", nargs="*", default=list(DEFAULT_BANDS))
    parser.add_argument("--out", type=Path, required=True, help="PNG path")
    parser.add_argument("--table", type=Path, default=None, help="also write the Markdown here")
    args = parser.parse_args(argv)
    for name, value in (("--trials", args.trials), ("--episodes", args.episodes)):
        if value < 1:
            parser.error(f"{name} must be ≥ 1, got {value}")
    task = task_of_run(args.residual_run)
    residual = (task.policy_name, residual_curve(args.residual_run, task.steps_per_episode))
    learners = {name: learner_curve(task, name, args.trials) for name in args.learners}
    bands = [analytic_band(task, name, args.episodes) for name in args.bands]
    plant = ", ".join(f"{k}={v}" for k, v in task.env_kwargs.items()) or "nominal plant"
    title = (
        f"{task.env_id} ({plant}): learning across episodes "
        f"({task.steps_per_episode} policy steps per episode)"
    )
    plot_experience(args.out, learners, residual, bands, title)
    table = markdown(learners, residual, bands)
    if args.table is not None:
        write_text_atomic(args.table, table)
    print(table)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
