"""``ortho-gym compare``: a trained residual policy against the analytic baselines.

The baselines (the residual's base controller, and any others asked for, with the zero
action) and the learned policy ``<base>+residual`` are contenders of one evaluation
(:func:`ortho_gym.evaluation.run_evaluation`), on the same held-out seeds
(``TEST_SEED_START + i`` by default, disjoint from the training and validation seeds).
The output directory holds what ``ortho-gym evaluate`` writes (``episodes.csv`` with the
learned policy's rows added, ``summary.json``, ``summary.txt``, ``run.json``, traces and its
plots) and:

* ``paired.json``: per baseline, the paired difference (learned − baseline, seed by seed) of
  :data:`PAIRED_METRICS` — mean, 95 % confidence interval (Student t on the paired
  differences, n − 1 degrees of freedom), the relative change of the mean, the paired t-test
  p value;
* ``compare.json``: the model compared (path, SHA-256, training configuration);
* ``<env>_learning_curve.png``: the validation curve of the training run (from its
  ``eval/evaluations.npz`` and ``eval/metrics.json``), with the baselines' test-seed means;
* ``<env>_residual_vs_base.png``: force, force error and tangential error over the first
  test episode, the learned policy against its base.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .envs import TEST_SEED_START
from .residual import VECNORMALIZE_FILE, ResidualPolicySource, residual_name

#: Metrics of the paired comparison.
PAIRED_METRICS: tuple[str, ...] = ("episode_cost", "rms_force_error_N", "rms_tangential_error_mm")
PAIRED_FILE = "paired.json"
COMPARE_FILE = "compare.json"


@dataclass(frozen=True)
class ResolvedModel:
    """A model to compare and what is known about its training.

    model_path: the ``.zip``; vecnormalize_path: its observation statistics (or None);
    train_dir: the training directory (or None for a bare model file); train_config: its
    ``config.json`` (or None).
    """

    model_path: Path
    vecnormalize_path: Path | None
    train_dir: Path | None
    train_config: Mapping[str, Any] | None


def resolve_model(path: Path, which: str = "best") -> ResolvedModel:
    """The model file of a training folder (``which`` = ``"best"`` or ``"final"``) or a file.

    A folder gives ``best/best_model.zip`` (the best on the validation seeds; ``model.zip``
    when there is none) or ``model.zip``. For a file, the training directory is the first of
    its folder and that folder's parent holding ``config.json``.
    """
    from .train import BEST_DIR, BEST_MODEL_FILE, CONFIG_FILE, MODEL_FILE, checkpoint_companion

    if which not in ("best", "final"):
        raise ValueError(f"which must be 'best' or 'final', got {which!r}")
    path = Path(path)
    if path.is_dir():
        train_dir: Path | None = path
        best = path / BEST_DIR / BEST_MODEL_FILE
        model = best if which == "best" and best.exists() else path / MODEL_FILE
        if not model.exists():
            raise ValueError(f"{path} holds no {BEST_DIR}/{BEST_MODEL_FILE} or {MODEL_FILE}")
    elif path.is_file():
        model = path
        train_dir = next(
            (d for d in (path.parent, path.parent.parent) if (d / CONFIG_FILE).exists()), None
        )
    else:
        raise ValueError(f"no model file or training folder at {path}")
    stats: Path | None = model.with_name(VECNORMALIZE_FILE)
    if model.name.startswith("rl_model_") and model.name.endswith("_steps.zip"):
        stats = checkpoint_companion(model, "vecnormalize")
    if stats is not None and not stats.exists():
        stats = None
    config = None
    if train_dir is not None:
        config = json.loads((train_dir / CONFIG_FILE).read_text(encoding="utf-8"))
    return ResolvedModel(model, stats, train_dir, config)


@dataclass(frozen=True)
class CompareConfig:
    """What ``ortho-gym compare`` runs.

    Parameters
    ----------
    model
        A model ``.zip`` or a training folder.
    out_dir
        Output directory.
    env_id, controller, algo, env_kwargs
        The task, base controller, algorithm and env arguments; None = those of the
        training run (``config.json``; needed for a bare model file). The env arguments of
        the training run are its task arguments (``env_kwargs``), never the training-only
        overrides.
    episodes
        Held-out episodes; episode i uses seed ``seed + i`` for every controller.
    seed
        First test seed (default :data:`~ortho_gym.rl.envs.TEST_SEED_START`).
    baselines
        Analytic controllers besides the base one.
    which
        ``"best"`` (on the validation seeds) or ``"final"`` model of a training folder.
    workers
        Worker processes for the baselines.
    plots, overwrite, progress
        Write PNGs; replace a previous comparison in ``out_dir``; show progress bars.
    """

    model: Path
    out_dir: Path
    env_id: str | None = None
    controller: str | None = None
    algo: str | None = None
    env_kwargs: Mapping[str, Any] | None = None
    episodes: int = 20
    seed: int = TEST_SEED_START
    baselines: tuple[str, ...] = ()
    which: str = "best"
    workers: int = 1
    plots: bool = True
    overwrite: bool = False
    progress: bool = True


@dataclass(frozen=True)
class PairedDifference:
    """Learned − baseline over paired episodes (same seed) of one metric."""

    metric: str
    baseline: str
    n: int
    baseline_mean: float
    learned_mean: float
    mean: float
    std: float
    ci95_low: float
    ci95_high: float
    p_value: float

    @property
    def relative(self) -> float:
        """Change of the mean relative to the baseline's (−0.2 = 20 % lower)."""
        return self.mean / self.baseline_mean if self.baseline_mean else math.nan

    @property
    def excludes_zero(self) -> bool:
        """Whether the 95 % interval lies entirely on one side of zero."""
        return bool(self.ci95_low > 0 or self.ci95_high < 0)

    def as_json(self) -> dict[str, Any]:
        """JSON-able dictionary (NaN → None)."""

        def finite(value: float) -> float | None:
            return float(value) if math.isfinite(value) else None

        return {
            "n": self.n,
            "baseline_mean": finite(self.baseline_mean),
            "learned_mean": finite(self.learned_mean),
            "mean_difference": finite(self.mean),
            "std_difference": finite(self.std),
            "ci95": [finite(self.ci95_low), finite(self.ci95_high)],
            "relative_change": finite(self.relative),
            "ci95_excludes_zero": self.excludes_zero,
            "p_value": finite(self.p_value),
        }


def paired_differences(
    rows: Sequence[Mapping[str, Any]], learned: str, baseline: str, env_id: str
) -> list[PairedDifference]:
    """The :class:`PairedDifference` of every :data:`PAIRED_METRICS` (pairs by seed)."""
    from scipy import stats as sps

    from ortho_gym.evaluation.results import statistic

    by_seed = {
        name: {int(r["seed"]): r for r in rows if r["env_id"] == env_id and r["controller"] == name}
        for name in (learned, baseline)
    }
    seeds = sorted(set(by_seed[learned]) & set(by_seed[baseline]))
    out = []
    for metric in PAIRED_METRICS:
        pairs = [
            (float(by_seed[learned][s][metric]), float(by_seed[baseline][s][metric])) for s in seeds
        ]
        pairs = [(a, b) for a, b in pairs if math.isfinite(a) and math.isfinite(b)]
        diff = statistic([a - b for a, b in pairs])
        p_value = math.nan
        if len(pairs) > 1 and diff.std > 0:
            a, b = np.array(pairs).T
            p_value = float(sps.ttest_rel(a, b).pvalue)
        out.append(
            PairedDifference(
                metric=metric,
                baseline=baseline,
                n=diff.n,
                baseline_mean=float(np.mean([b for _, b in pairs])) if pairs else math.nan,
                learned_mean=float(np.mean([a for a, _ in pairs])) if pairs else math.nan,
                mean=diff.mean,
                std=diff.std,
                ci95_low=diff.ci95_low,
                ci95_high=diff.ci95_high,
                p_value=p_value,
            )
        )
    return out


def format_paired(differences: Sequence[PairedDifference], learned: str) -> str:
    """An aligned table of paired differences."""
    header = ["metric", "baseline", "n", "baseline", learned, "Δ mean [95% CI]", "change", "p"]
    lines = [header]
    for d in differences:
        interval = f"{d.mean:+.4g} [{d.ci95_low:+.4g}, {d.ci95_high:+.4g}]"
        lines.append(
            [
                d.metric,
                d.baseline,
                str(d.n),
                f"{d.baseline_mean:.4g}",
                f"{d.learned_mean:.4g}",
                interval + ("" if d.excludes_zero else " (includes 0)"),
                f"{100 * d.relative:+.1f}%" if math.isfinite(d.relative) else "-",
                f"{d.p_value:.2g}" if math.isfinite(d.p_value) else "-",
            ]
        )
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    text = []
    for k, line in enumerate(lines):
        text.append("  " + "  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)))
        if k == 0:
            text.append("  " + "  ".join("-" * w for w in widths))
    return "\n".join(t.rstrip() for t in text) + "\n"


@dataclass(frozen=True)
class CompareOutcome:
    """What a comparison wrote: the summary table, the paired differences, the files."""

    out_dir: Path
    table: str
    paired_table: str
    differences: tuple[PairedDifference, ...]
    files: tuple[Path, ...]
    errors: tuple[str, ...] = field(default_factory=tuple)


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


# ---------------------------------------------------------------------------- the run
def compare(config: CompareConfig) -> CompareOutcome:
    """Run the comparison of ``config``; see the module docstring.

    The baselines and the learned policy are contenders of one evaluation
    (:func:`ortho_gym.evaluation.run_evaluation`): the same seeds, workers, resume (with the
    finished trials of a learning base controller replayed) and result files.

    Raises
    ------
    ValueError
        Bad arguments, a missing model, or an output directory holding the comparison of
        another model or configuration (without ``overwrite``).
    """
    from ortho_gym import evaluation as ev
    from ortho_gym.baselines.registry import controller_names
    from ortho_gym.evaluation import results as res
    from ortho_gym.files import directory_lock, read_json_object, write_json_atomic

    from .hyperparams import check_algo

    resolved = resolve_model(config.model, config.which)
    trained = dict(resolved.train_config or {})
    env_id = config.env_id or trained.get("env_id")
    controller = config.controller or trained.get("controller")
    algo = check_algo(config.algo or trained.get("algo") or "sac")
    if env_id is None or controller is None:
        raise ValueError(
            f"{resolved.model_path} has no training config.json next to it; give --env and "
            "--controller"
        )
    env_kwargs = dict(
        config.env_kwargs if config.env_kwargs is not None else trained.get("env_kwargs", {})
    )
    if not isinstance(config.episodes, int) or config.episodes < 1:
        raise ValueError(f"episodes must be an integer ≥ 1, got {config.episodes!r}")
    learned = residual_name(controller)
    baselines = tuple(dict.fromkeys((controller, *config.baselines)))
    if "all" in baselines:
        baselines = tuple(dict.fromkeys((controller, *controller_names())))
    baselines = tuple(b for b in baselines if b != "none")
    out_dir = Path(config.out_dir)
    model_record = {
        "model": str(resolved.model_path),
        "sha256": _sha256(resolved.model_path),
        "vecnormalize": str(resolved.vecnormalize_path) if resolved.vecnormalize_path else None,
        "algo": algo,
        "which": config.which,
        "train_dir": str(resolved.train_dir) if resolved.train_dir else None,
    }
    with directory_lock(out_dir, "ortho-gym compare"):
        previous = out_dir / COMPARE_FILE
        if previous.exists() and not config.overwrite:
            before = read_json_object(previous)
            if before.get("model", {}).get("sha256") != model_record["sha256"]:
                other = before["model"]["model"]
                raise ValueError(
                    f"{out_dir} holds the comparison of another model ({other}); "
                    "pass --overwrite to replace it or choose another --out"
                )
        if config.overwrite:
            (out_dir / PAIRED_FILE).unlink(missing_ok=True)
            previous.unlink(missing_ok=True)
            for png in out_dir.glob("*.png"):
                png.unlink()
        policy = ResidualPolicySource(
            name=learned,
            controller=controller,
            model_path=str(resolved.model_path),
            algo=algo,
            vecnormalize_path=model_record["vecnormalize"],
            sha256=str(model_record["sha256"]),
        )
        eval_config = ev.EvaluationConfig(
            env_ids=(env_id,),
            controllers=baselines,
            episodes=config.episodes,
            seed=config.seed,
            env_kwargs=env_kwargs,
            policies=(policy,),
        )
        outcome = ev.run_evaluation(
            eval_config,
            ev.RunOptions(
                out_dir=out_dir,
                overwrite=config.overwrite,
                plots=False,
                workers=config.workers,
                progress=config.progress,
            ),
        )
        write_json_atomic(
            out_dir / COMPARE_FILE,
            {
                "model": model_record,
                "env_id": env_id,
                "controller": controller,
                "learned": learned,
                "baselines": list(baselines),
                "episodes": config.episodes,
                "seeds": [config.seed + i for i in range(config.episodes)],
                "env_kwargs": env_kwargs,
                "train_config": trained or None,
            },
        )
        rows = [
            r
            for r in res.read_episodes(out_dir / res.EPISODES_FILE)
            if r["env_id"] == env_id and r["episode"] < config.episodes
        ]
        differences = [d for b in baselines for d in paired_differences(rows, learned, b, env_id)]
        write_json_atomic(
            out_dir / PAIRED_FILE,
            {
                "env_id": env_id,
                "learned": learned,
                "seeds": [config.seed + i for i in range(config.episodes)],
                "difference": "learned - baseline, paired by seed",
                "confidence": "95% CI of the mean paired difference, Student t, n-1 dof",
                "against": {
                    b: {d.metric: d.as_json() for d in differences if d.baseline == b}
                    for b in baselines
                },
            },
        )
        files = [*outcome.files, out_dir / PAIRED_FILE, out_dir / COMPARE_FILE]
        if config.plots:
            files += _plots(out_dir, env_id, controller, learned, rows, resolved.train_dir)
        return CompareOutcome(
            out_dir,
            outcome.table,
            format_paired(differences, learned),
            tuple(differences),
            tuple(files),
            outcome.errors,
        )


def _plots(
    out_dir: Path,
    env_id: str,
    controller: str,
    learned: str,
    rows: Sequence[Mapping[str, Any]],
    train_dir: Path | None,
) -> list[Path]:
    from ortho_gym.evaluation import plots
    from ortho_gym.evaluation.results import env_slug, read_traces

    from .curves import plot_learning_curve, plot_residual_against_base

    slug = env_slug(env_id)
    traces = read_traces(out_dir, env_id)
    files = plots.plot_env(out_dir, env_id, rows, traces, learning=set())
    failures = {
        (str(r["controller"]), int(r["episode"])): str(r["failure"]) for r in rows if r["failure"]
    }
    pair = [
        t
        for name in (controller, learned)
        for t in traces
        if t.controller == name and t.episode == 0
    ]
    if len(pair) == 2:
        files.append(
            plot_residual_against_base(
                out_dir / f"{slug}_residual_vs_base.png", env_id, pair[0], pair[1], failures
            )
        )
    if train_dir is not None:
        curve = plot_learning_curve(
            out_dir / f"{slug}_learning_curve.png", train_dir, env_id, rows, controller, learned
        )
        if curve is not None:
            files.append(curve)
    return files
