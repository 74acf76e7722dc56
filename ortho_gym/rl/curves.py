"""The learning curve of a training run: validation figures against environment steps."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .callbacks import EVAL_METRICS_FILE

#: Panels of the curve: metrics.json key (episode_cost from evaluations.npz), y label.
CURVE_PANELS: tuple[tuple[str, str], ...] = (
    ("episode_cost", "episode cost (−return)"),
    ("rms_force_error_N", "RMS force error (N)"),
    ("rms_tangential_error_mm", "RMS tangential error (mm)"),
)


def read_curve(train_dir: Path) -> dict[str, np.ndarray] | None:
    """The validation curve of ``train_dir``: timesteps, cost mean/min/max, metric means.

    Returns None when the run has no ``eval/evaluations.npz``.
    """
    npz = Path(train_dir) / "eval" / "evaluations.npz"
    if not npz.exists():
        return None
    with np.load(npz) as data:
        steps = np.asarray(data["timesteps"], dtype=float)
        costs = -np.asarray(data["results"], dtype=float)
    curve = {
        "timesteps": steps,
        "episode_cost": costs.mean(axis=1),
        "episode_cost_min": costs.min(axis=1),
        "episode_cost_max": costs.max(axis=1),
    }
    metrics_file = Path(train_dir) / "eval" / EVAL_METRICS_FILE
    if metrics_file.exists():
        entries = {int(e["timesteps"]): e for e in json.loads(metrics_file.read_text("utf-8"))}
        for key, _ in CURVE_PANELS[1:]:
            curve[key] = np.array(
                [
                    np.nan if entries.get(int(t), {}).get(key) is None else entries[int(t)][key]
                    for t in steps
                ],
                dtype=float,
            )
    return curve


def _critic_warmup(train_dir: Path) -> float:
    """The critic warm-up (steps) recorded in the run's ``config.json`` (0 when none)."""
    path = Path(train_dir) / "config.json"
    if not path.exists():
        return 0.0
    config = json.loads(path.read_text(encoding="utf-8"))
    if config.get("algo") not in ("sac", "td3"):
        return 0.0
    return float(config.get("critic_warmup") or 0)


def plot_learning_curve(
    path: Path,
    train_dir: Path,
    env_id: str,
    rows: Sequence[Mapping[str, Any]],
    base: str,
    learned: str,
) -> Path | None:
    """Validation cost and errors against training steps, with the test-seed means.

    Dashed lines: the base controller's and the learned policy's means over the held-out
    test episodes (``rows``). Returns None when the run has no validation curve.
    """
    from ortho_gym.evaluation.plots import controller_color, save_figure

    curve = read_curve(train_dir)
    if curve is None or curve["timesteps"].size == 0:
        return None
    panels = [(k, label) for k, label in CURVE_PANELS if k in curve]
    fig = Figure(figsize=(4.2 * len(panels) + 2.0, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    steps = curve["timesteps"]
    warmup = _critic_warmup(train_dir)
    for ax, (key, label) in zip(axes, panels, strict=True):
        if warmup > 0:
            ax.axvspan(
                0, min(warmup, float(steps.max())), color="0.88", lw=0, label="critic warm-up"
            )
        ax.plot(steps, curve[key], "o-", ms=3, lw=1.6, color="#9467bd", label="validation mean")
        if key == "episode_cost":
            ax.fill_between(
                steps,
                curve["episode_cost_min"],
                curve["episode_cost_max"],
                color="#9467bd",
                alpha=0.2,
                lw=0,
                label="validation min–max",
            )
        for name, style in ((base, "--"), (learned, ":")):
            values = [float(r[key]) for r in rows if r["controller"] == name]
            values = [v for v in values if math.isfinite(v)]
            if values:
                ax.axhline(
                    float(np.mean(values)),
                    color=controller_color(name) if name == base else "black",
                    ls=style,
                    lw=1.2,
                    label=f"{name}, test mean (n={len(values)})",
                )
        positive = curve[key][np.isfinite(curve[key]) & (curve[key] > 0)]
        if positive.size and positive.max() / positive.min() > 10:
            ax.set_yscale("log")
        ax.set_xlabel("environment steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", fontsize=8, frameon=False)
    fig.suptitle(f"{env_id}: {learned} learning curve (validation seeds, deterministic policy)")
    return save_figure(fig, Path(path))


#: Line colours of :func:`plot_residual_against_base` (base, learned).
PAIR_COLORS: tuple[str, str] = ("#1f77b4", "#ff7f0e")


def plot_residual_against_base(
    path: Path, env_id: str, base: Any, learned: Any, failures: Mapping[tuple[str, int], str]
) -> Path:
    """Force, force error and tangential error over one episode: learned policy vs its base.

    ``base`` and ``learned`` are :class:`~ortho_gym.evaluation.results.Trace` s of the same
    seed. (A figure of its own because ``plots.controller_color`` gives ``hybrid`` and
    ``hybrid+residual`` the same colour.)
    """
    from ortho_gym.evaluation.plots import save_figure

    fig = Figure(figsize=(11.0, 8.0), layout="constrained")
    FigureCanvasAgg(fig)
    top, middle, bottom = fig.subplots(3, 1, sharex=True, height_ratios=(3, 2, 2))
    settle = max(base.settle_time, learned.settle_time)
    for ax in (top, middle, bottom):
        if settle > 0:
            ax.axvspan(0.0, settle, color="0.88", lw=0)
        ax.grid(alpha=0.3)
    for trace, color in zip((base, learned), PAIR_COLORS, strict=True):
        failure = failures.get((trace.controller, trace.episode))
        label = trace.controller + (f" (failed: {failure})" if failure else "")
        top.plot(trace.time, trace.force_N, color=color, lw=1.5, label=label)
        error = np.abs(np.asarray(trace.force_error_N))
        middle.plot(trace.time, np.where(error > 0, error, np.nan), color=color, lw=1.3)
        e_t = np.asarray(trace.tangential_error_mm)
        bottom.plot(trace.time, np.where(e_t > 0, e_t, np.nan), color=color, lw=1.3)
    top.plot(base.time, base.force_desired_N, "k--", lw=1.1, label="desired $f_d$")
    f_max = float(np.max(base.force_desired_N)) if len(base.time) else 1.0
    top.set_ylim(0.0, 1.6 * f_max if f_max > 0 else None)
    top.set_ylabel("normal force $f$ (N)")
    middle.set_yscale("log")
    middle.set_ylabel("$|f - f_d|$ (N)")
    bottom.set_yscale("log")
    bottom.set_ylabel("tangential error $\\|e_t\\|$ (mm)")
    bottom.set_xlabel("time $t$ (s)  (grey: settling window, not in the metrics)")
    bottom.set_xlim(0.0, float(max(base.time[-1], learned.time[-1])))
    top.legend(loc="lower right", fontsize=8)
    top.set_title(
        f"{env_id}, seed of episode {base.episode}: {learned.controller} against {base.controller}"
    )
    return save_figure(fig, Path(path))
