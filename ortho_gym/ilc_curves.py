"""Learning curves of the iterative learning controller: run trials, plot, tabulate.

``python -m ortho_gym.ilc_curves OrthoGym/PlanarCircle-v2 --trials 30 --out
docs/figures/ilc_planar_circle.png`` runs 30 trials of ``ilc`` (u₀ = 0) and one episode of
``hybrid`` for comparison, saves the figure and prints the per-trial figures as a Markdown
table. :func:`plot_learning_curve` only draws (matplotlib's object API, no global pyplot
state, so it is safe in tests and headless runs).
"""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from ortho_gym.evaluation import run_episode


@dataclass(frozen=True)
class TrialFigures:
    """Episode metrics of one trial (``info["metrics"]`` of its last step).

    Attributes
    ----------
    trial : int
        ``info["trial"]``: index k of the trial since the memory was cleared.
    rms_tangential_error_mm : float
        RMS tangential tip error (mm).
    rms_force_error_N : float
        RMS normal-force error (N).
    failure : str or None
        Why the episode ended early, if it did.
    """

    trial: int
    rms_tangential_error_mm: float
    rms_force_error_N: float
    failure: str | None


def trial_figures(env: gym.Env) -> TrialFigures:
    """Run the next episode of ``env`` with the zero residual action, return its figures.

    No seed and no ``reset_learning``: the trial follows the previous one.
    """
    run = run_episode(env)
    return TrialFigures(
        trial=run.trial,
        rms_tangential_error_mm=float(run.metrics["rms_tangential_error_mm"]),
        rms_force_error_N=float(run.metrics["rms_force_error_N"]),
        failure=run.metrics["failure"],
    )


def run_trials(
    env_id: str,
    n_trials: int,
    controller_params: Mapping[str, object] | None = None,
    duration: float | None = None,
) -> list[TrialFigures]:
    """``n_trials`` consecutive trials of ``ilc`` on ``env_id`` from empty memories."""
    import ortho_gym  # noqa: F401  (registers the environments)

    extra = {} if duration is None else {"duration": duration}
    env = gym.make(
        env_id, controller="ilc", controller_params=dict(controller_params or {}), **extra
    )
    try:
        return [trial_figures(env) for _ in range(n_trials)]
    finally:
        env.close()


def run_hybrid(env_id: str, duration: float | None = None) -> TrialFigures:
    """One episode of ``hybrid`` (exact model) on ``env_id`` with ``randomize=False``."""
    import ortho_gym  # noqa: F401  (registers the environments)

    extra = {} if duration is None else {"duration": duration}
    env = gym.make(env_id, controller="hybrid", randomize=False, **extra)
    try:
        return trial_figures(env)
    finally:
        env.close()


def plot_learning_curve(
    trials: Sequence[int],
    rms_t: Sequence[float],
    rms_f: Sequence[float],
    path: str | os.PathLike[str],
    *,
    hybrid: tuple[float, float] | None = None,
    title: str | None = None,
) -> Path:
    """Save a PNG of the RMS tangential error (mm) and force error (N) against the trial.

    Parameters
    ----------
    trials, rms_t, rms_f:
        Trial indices k and the episode figures RMS e_t (mm) and RMS Δf (N), same length.
    path:
        Output ``.png`` (its directory is created); written atomically.
    hybrid:
        Optional (RMS e_t in mm, RMS Δf in N) of the ``hybrid`` controller, drawn as dashed
        lines, with the 3× band as dotted ones.
    title:
        Figure title.

    Returns
    -------
    The path written.
    """
    from matplotlib.figure import Figure

    k = np.asarray(trials, dtype=float)
    series = (np.asarray(rms_t, dtype=float), np.asarray(rms_f, dtype=float))
    if not (k.ndim == 1 and all(s.shape == k.shape for s in series)) or k.size == 0:
        raise ValueError(
            f"trials, rms_t and rms_f must be non-empty 1-D sequences of one length, got "
            f"{k.shape}, {series[0].shape}, {series[1].shape}"
        )
    if not all(np.all(np.isfinite(s) & (s >= 0)) for s in series):
        raise ValueError("rms_t and rms_f must be finite and ≥ 0 (zeros are not drawn: log axis)")
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    axes = fig.subplots(2, 1, sharex=True)
    labels = ("RMS tangential error (mm)", "RMS normal-force error (N)")
    colours = ("tab:blue", "tab:red")
    for index, (ax, values, label, colour) in enumerate(
        zip(axes, series, labels, colours, strict=True)
    ):
        ax.semilogy(k, values, "o-", color=colour, markersize=4, label="ilc")
        if hybrid is not None:
            ax.axhline(hybrid[index], color="k", linestyle="--", linewidth=1, label="hybrid")
            ax.axhline(
                3.0 * hybrid[index], color="k", linestyle=":", linewidth=1, label="3 × hybrid"
            )
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("trial k (-)")
    if title:
        fig.suptitle(title)
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110, format="png")
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def markdown_table(figures: Sequence[TrialFigures]) -> str:
    """The per-trial figures as a Markdown table."""
    lines = ["| trial | RMS e_t (mm) | RMS Δf (N) | failure |", "|---:|---:|---:|---|"]
    for f in figures:
        lines.append(
            f"| {f.trial} | {f.rms_tangential_error_mm:.3e} | {f.rms_force_error_N:.3e} "
            f"| {f.failure or ''} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Command line: run the trials, save the figure, print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("env_id", help="e.g. OrthoGym/PlanarCircle-v2")
    parser.add_argument("--trials", type=int, default=30)
    parser.add_argument("--duration", type=float, default=None, help="task length (s)")
    parser.add_argument("--out", required=True, help="output .png")
    args = parser.parse_args(argv)
    figures = run_trials(args.env_id, args.trials, duration=args.duration)
    reference = run_hybrid(args.env_id, duration=args.duration)
    plot_learning_curve(
        [f.trial for f in figures],
        [f.rms_tangential_error_mm for f in figures],
        [f.rms_force_error_N for f in figures],
        args.out,
        hybrid=(reference.rms_tangential_error_mm, reference.rms_force_error_N),
        title=f"ilc on {args.env_id} from u₀ = 0",
    )
    print(markdown_table(figures))
    print(
        f"\nhybrid: RMS e_t {reference.rms_tangential_error_mm:.3e} mm, "
        f"RMS Δf {reference.rms_force_error_N:.3e} N"
    )


if __name__ == "__main__":
    main()
