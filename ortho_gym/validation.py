"""The paper's claims, measured: regenerates ``docs/validation.md`` and its figures.

Run ``python -m ortho_gym.validation`` (or ``make validation``); ``--out DIR`` writes elsewhere,
``--quick`` shortens the experiments whose claims a shorter run still tests (about 1 min, run by
the default tests). The exit status is 1 when a claim fails. Each claim of the paper becomes one
experiment, one row of the table and one figure:

1. V(s, ΔF) of eq. (19) decays exponentially under eq. (16) (fitted rate against the design
   rate c = 2 min(λ, γ) of the inertia-shaped extension);
2. Δq → 0 and Δf → 0 from initial errors inside Theorem 1's basin, and where the basin ends;
3. the conventional computed-torque law of eq. (31) does not converge from the same error;
4. the adaptive controller, eqs. (34)-(40), converges under parameter error (unknown payload,
   inertias 30% off) where the exact-model controller given the wrong model does not;
5. the learning controller, eqs. (46)-(50), converges over trials from u₀ = 0;
6. Raibert-Craig hybrid control with its constraint frame fixed at the start of the task,
   against the orthogonalization on curved surfaces.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import ortho_gym  # noqa: F401  (registers the ids)
from ortho_gym import evaluation as runner
from ortho_gym.baselines import HybridConfig
from ortho_gym.files import write_text_atomic

PLANAR = "OrthoGym/PlanarCircle-v0"
SPHERE = "OrthoGym/PolishSphere-v0"


@dataclass(frozen=True)
class Claim:
    """One row of the report: what the paper claims, what was measured, whether it holds."""

    claim: str
    measured: str
    holds: bool
    figure: str


@dataclass(frozen=True)
class Trace:
    """Per-policy-step records of one episode."""

    time: np.ndarray
    tangential_mm: np.ndarray
    force_error: np.ndarray
    lyapunov: np.ndarray
    metrics: dict[str, Any]


#: What :func:`run_episode` records of every policy step.
RECORDED: tuple[str, ...] = ("time", "tangential_error_mm", "force_error_N", "lyapunov")


def run_episode(env: gym.Env, seed: int, options: dict[str, Any] | None = None) -> Trace:
    """One zero-action episode (the package's runner), the info of every policy step.

    The reset's own entry is left out: the series start after the first policy step.
    """
    run = runner.run_episode(env, seed=seed, options=options, record=RECORDED)
    t, e_t, e_f, v = (run.recorded[k][1:] for k in RECORDED)
    return Trace(t, e_t, e_f, v, dict(run.metrics))


def episode(env_id: str, controller: str, seed: int = 1, **kwargs: Any) -> Trace:
    env = gym.make(env_id, controller=controller, **kwargs)
    try:
        return run_episode(env, seed)
    finally:
        env.close()


def fitted_rate(t: np.ndarray, v: np.ndarray, floor_factor: float = 1e3) -> float:
    """Rate c of V ≈ V₀e^(−ct), fitted from 10 ms until V nears its floor (median, 2nd half)."""
    floor = float(np.median(v[t > t[-1] / 2]))
    end = int(np.argmax(v < floor_factor * floor))
    start = int(np.argmax(t >= 0.01))
    if end <= start + 5:
        return math.nan
    slope, _ = np.polyfit(t[start:end], np.log(v[start:end]), 1)
    return -float(slope)


def last_quarter_rms(trace: Trace) -> tuple[float, float]:
    """RMS tangential error (mm) and RMS force error (N) over the last quarter of an episode."""
    late = trace.time >= 0.75 * trace.time[-1]
    return (
        float(np.sqrt(np.mean(trace.tangential_mm[late] ** 2))),
        float(np.sqrt(np.mean(trace.force_error[late] ** 2))),
    )


def _save(fig: Any, path: Path) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


# ------------------------------------------------------------------------------ experiments
def claim_decay(figures: Path, quick: bool) -> list[Claim]:
    """Claims 1-3: exponential decay of V, Δq, Δf → 0, and eq. (31) for contrast."""
    duration = 1.5 if quick else 3.0
    design = HybridConfig().design_rate
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    rows: list[Claim] = []
    rates, finals, forces, ff_results = [], [], [], []
    for column, env_id in enumerate((PLANAR, SPHERE)):
        kwargs = dict(duration=duration, initial_joint_noise=0.02, policy_rate=1000.0)
        hybrid = episode(env_id, "hybrid", randomize=True, **kwargs)
        feedforward = episode(env_id, "feedforward", randomize=True, **kwargs)
        rate = fitted_rate(hybrid.time, hybrid.lyapunov)
        rates.append(rate)
        late = hybrid.time > 0.6 * duration
        finals.append((hybrid.tangential_mm[0], float(np.max(hybrid.tangential_mm[late]))))
        forces.append(float(np.sqrt(np.mean(hybrid.force_error[late] ** 2))))
        ff_results.append((feedforward.metrics["failure"], float(feedforward.tangential_mm[-1])))
        name = env_id.split("/")[1]
        ax = axes[0, column]
        ax.semilogy(hybrid.time, hybrid.lyapunov, label="V(s, ΔF), eq. (19)")
        v0 = hybrid.lyapunov[0]
        ax.semilogy(
            hybrid.time,
            v0 * np.exp(-design * hybrid.time),
            "k--",
            label=f"design rate c = {design:.0f} 1/s",
        )
        ax.set_ylim(max(hybrid.lyapunov.min() / 3, 1e-12), v0 * 3)
        ax.set_title(f"{name}: hybrid, fitted rate {rate:.1f} 1/s")
        ax.set_ylabel("V (J)")
        ax.legend(fontsize=8)
        ax = axes[1, column]
        ax.semilogy(hybrid.time, np.maximum(hybrid.tangential_mm, 1e-5), label="hybrid, eq. (16)")
        ax.semilogy(
            feedforward.time,
            np.maximum(feedforward.tangential_mm, 1e-5),
            label="conventional computed torque, eq. (31)",
        )
        ax.set_ylabel("tangential error (mm)")
        ax.set_xlabel("time t (s)")
        ax.legend(fontsize=8)
    figure = _save(fig, figures / "validation_decay.png")
    rows.append(
        Claim(
            "V(s, ΔF) decays exponentially, eqs. (20)-(21)",
            f"fitted rate {rates[0]:.1f} 1/s (PlanarCircle), {rates[1]:.1f} 1/s "
            f"(PolishSphere); design {design:.0f} 1/s",
            all(r >= 0.8 * design for r in rates),
            figure,
        )
    )
    rows.append(
        Claim(
            "Δq → 0 inside Theorem 1's basin, eq. (30)",
            f"tangential error {finals[0][0]:.2f} mm → {finals[0][1]:.3f} mm (PlanarCircle), "
            f"{finals[1][0]:.2f} mm → {finals[1][1]:.3f} mm "
            "(PolishSphere)",
            all(f < 0.05 * i for i, f in finals),
            figure,
        )
    )
    rows.append(
        Claim(
            "Δf → 0, eq. (27)",
            f"RMS force error after the transient {forces[0]:.4f} N (PlanarCircle), "
            f"{forces[1]:.4f} N (PolishSphere)",
            all(f < 0.1 for f in forces),
            figure,
        )
    )
    rows.append(
        Claim(
            "eq. (31) does not converge from Δq(0) ≠ 0",
            "; ".join(
                f"{name}: {fail or 'no failure'}, final error {err:.2f} mm"
                for name, (fail, err) in zip(
                    ("PlanarCircle", "PolishSphere"), ff_results, strict=True
                )
            ),
            all(
                fail is not None or err > finals[i][0] * 0.5
                for i, (fail, err) in enumerate(ff_results)
            ),
            figure,
        )
    )
    return rows


def claim_basin(figures: Path, quick: bool) -> list[Claim]:
    """Where Theorem 1's basin ends on PlanarCircle: convergence against the initial offset."""
    noises = (0.01, 0.03, 0.1) if quick else (0.01, 0.02, 0.05, 0.1, 0.2, 0.3)
    seeds = range(2) if quick else range(5)
    table: list[tuple[float, float, float]] = []
    for noise in noises:
        converged = 0
        errors = []
        for seed in seeds:
            trace = episode(
                PLANAR, "hybrid", seed=seed, duration=2.0, randomize=True, initial_joint_noise=noise
            )
            ok = trace.metrics["failure"] is None and trace.metrics["max_tangential_error_mm"] < 1
            converged += int(ok)
            errors.append(trace.tangential_mm[0])
        table.append((noise, float(np.mean(errors)), converged / len(seeds)))
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot([e for _, e, _ in table], [c for _, _, c in table], "o-")
    ax.set_xscale("log")
    ax.set_xlabel("initial tangential error (mm, mean over seeds)")
    ax.set_ylabel("fraction of episodes converged")
    ax.set_title("PlanarCircle-v0, hybrid: Theorem 1's basin")
    ax.set_ylim(-0.05, 1.05)
    figure = _save(fig, figures / "validation_basin.png")
    inside = [c for n, _, c in table if n <= 0.05]
    return [
        Claim(
            "convergence for initial errors inside a basin (Theorem 1)",
            "converged fraction by initial joint offset σ: "
            + ", ".join(f"σ={n:g} rad ({e:.0f} mm): {c:.0%}" for n, e, c in table),
            all(c == 1.0 for c in inside),
            figure,
        )
    ]


#: Episode length (s) of the adaptive claims, also with ``--quick``: under the 1.5 kg payload
#: Θ̂ needs about 15-20 s to converge at the default rate ρ, so a shorter episode measures the
#: transient, not the claim (at 6 s the last-quarter force error is 0.0126 N, 20× that of
#: hybrid with the exact model; at 20 s 0.0012 N, 1.6×).
ADAPTIVE_DURATION = 20.0


def claim_adaptive(figures: Path, quick: bool) -> list[Claim]:
    """Claim 4: the adaptive controller under parameter error (20 s episodes, quick or not)."""
    del quick  # see ADAPTIVE_DURATION: the claim needs the full episode
    duration = ADAPTIVE_DURATION
    rows: list[Claim] = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    exact = episode(SPHERE, "hybrid", randomize=False, duration=duration)
    base_t, base_f = last_quarter_rms(exact)
    for ax, (label, kwargs) in zip(
        axes,
        (
            ("unknown 1.5 kg payload", {"payload_mass": 1.5}),
            ("link inertias 30% off", {"inertia_scale": 1.3}),
        ),
        strict=True,
    ):
        wrong = episode(SPHERE, "hybrid", randomize=False, duration=duration, **kwargs)
        adaptive = episode(SPHERE, "adaptive", randomize=False, duration=duration, **kwargs)
        wrong_t, wrong_f = last_quarter_rms(wrong)
        ada_t, ada_f = last_quarter_rms(adaptive)
        for trace, name in (
            (exact, "hybrid, exact model"),
            (wrong, "hybrid, wrong model"),
            (adaptive, "adaptive, wrong model"),
        ):
            ax.semilogy(trace.time, np.maximum(trace.tangential_mm, 1e-5), label=name)
        ax.set_title(f"PolishSphere-v0, {label}")
        ax.set_xlabel("time t (s)")
        ax.legend(fontsize=8)
        rows.append(
            Claim(
                f"adaptive control converges under parameter error ({label}), eqs. (41)-(45)",
                f"last quarter of {duration:g} s: RMS e_t / Δf = {ada_t:.4f} mm / {ada_f:.5f} N "
                f"(adaptive), {wrong_t:.3f} mm / {wrong_f:.4f} N (hybrid, wrong model), "
                f"{base_t:.4f} mm / {base_f:.5f} N (hybrid, exact model)",
                ada_t <= 2 * base_t
                and ada_f <= 2 * base_f
                and wrong_t >= 3 * ada_t
                and wrong_f >= 3 * ada_f,
                "validation_adaptive.png",
            )
        )
    axes[0].set_ylabel("tangential error (mm)")
    _save(fig, figures / "validation_adaptive.png")
    return rows


def claim_learning(figures: Path, quick: bool) -> list[Claim]:
    """Claim 5: the learning controller over trials."""
    trials = 6 if quick else 30
    rows: list[Claim] = []
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, env_id in zip(axes, (PLANAR, SPHERE), strict=True):
        env = gym.make(env_id, controller="ilc")
        try:
            curve = []
            for trial in range(trials):
                options = {"reset_learning": True} if trial == 0 else None
                metrics = run_episode(env, seed=0, options=options).metrics
                curve.append((metrics["rms_tangential_error_mm"], metrics["rms_force_error_N"]))
        finally:
            env.close()
        data = np.asarray(curve)
        hybrid = episode(env_id, "hybrid", randomize=False).metrics
        index = np.arange(trials)
        ax.semilogy(index, data[:, 0], "o-", label="RMS tangential error (mm)")
        ax.semilogy(index, data[:, 1], "s-", label="RMS force error (N)")
        ax.axhline(hybrid["rms_tangential_error_mm"], color="C0", ls=":", label="hybrid (mm)")
        ax.axhline(hybrid["rms_force_error_N"], color="C1", ls=":", label="hybrid (N)")
        ax.set_xlabel("trial k")
        ax.set_title(f"{env_id.split('/')[1]}: ilc from u₀ = 0")
        ax.legend(fontsize=8)
        fall_t, fall_f = data[0, 0] / data[-1, 0], data[0, 1] / data[-1, 1]
        worse = np.max(data[4:] / data[3:-1], axis=0) if trials > 4 else np.ones(2)
        rows.append(
            Claim(
                f"learning control converges over trials ({env_id.split('/')[1]}), eqs. (55)-(57)",
                f"over {trials} trials: RMS e_t {data[0, 0]:.3g} → {data[-1, 0]:.3g} mm "
                f"({fall_t:.3g}×), RMS Δf {data[0, 1]:.3g} → {data[-1, 1]:.3g} N ({fall_f:.3g}×); "
                f"worst trial-to-trial rise after trial 3: {100 * (worse.max() - 1):+.1f}%; "
                f"hybrid {hybrid['rms_tangential_error_mm']:.4f} mm, "
                f"{hybrid['rms_force_error_N']:.4f} N",
                fall_t >= 10 and fall_f >= 10 and worse.max() <= 1.05,
                "validation_learning.png",
            )
        )
    _save(fig, figures / "validation_learning.png")
    return rows


def claim_raibert_craig(figures: Path, quick: bool) -> list[Claim]:
    """Claim 6: a fixed constraint frame against the orthogonalization on curved surfaces."""
    duration = 3.0 if quick else None
    cases = (
        ("plane", "OrthoGym/PolishPlane-v0"),
        ("sphere", SPHERE),
        ("cylinder", "OrthoGym/GrindCylinder-v0"),
        ("panel", "OrthoGym/PolishPanel-v0"),
    )
    controllers = (
        ("hybrid", "hybrid", None),
        ("raibert_craig (fixed frame)", "raibert_craig", None),
        ("raibert_craig (rotating frame)", "raibert_craig", {"rotate_frame": True}),
    )
    results: dict[str, list[float]] = {label: [] for label, _, _ in controllers}
    for _, env_id in cases:
        for label, name, params in controllers:
            kwargs: dict[str, Any] = {"randomize": False}
            if duration is not None:
                kwargs["duration"] = duration
            if params is not None:
                kwargs["controller_params"] = params
            results[label].append(
                episode(env_id, name, **kwargs).metrics["rms_tangential_error_mm"]
            )
    fig, ax = plt.subplots(figsize=(8, 4))
    width = 0.27
    for i, (label, values) in enumerate(results.items()):
        ax.bar(np.arange(len(cases)) + (i - 1) * width, values, width, label=label)
    ax.set_xticks(np.arange(len(cases)), [name for name, _ in cases])
    ax.set_yscale("log")
    ax.set_ylabel("RMS tangential error (mm)")
    ax.set_title("fixed constraint frame against the orthogonalization")
    ax.legend(fontsize=8)
    figure = _save(fig, figures / "validation_raibert_craig.png")
    fixed = results["raibert_craig (fixed frame)"]
    hybrid = results["hybrid"]
    text = ", ".join(
        f"{name}: {f:.3f} mm vs {h:.3f} mm"
        for (name, _), f, h in zip(cases, fixed, hybrid, strict=True)
    )
    return [
        Claim(
            "Raibert-Craig's fixed selection frame suits flat surfaces only (section 1)",
            f"RMS tangential error, fixed-frame Raibert-Craig vs hybrid: {text}",
            fixed[0] < 3 * max(hybrid[0], 0.01)
            and all(f > 10 * h for f, h in zip(fixed[1:], hybrid[1:], strict=True)),
            figure,
        )
    ]


EXPERIMENTS: tuple[Callable[[Path, bool], list[Claim]], ...] = (
    claim_decay,
    claim_basin,
    claim_adaptive,
    claim_learning,
    claim_raibert_craig,
)


def run_claims(figures: Path, quick: bool) -> list[Claim]:
    """Every experiment of :data:`EXPERIMENTS`, in order, its figures written to ``figures``."""
    claims: list[Claim] = []
    for experiment in EXPERIMENTS:
        print(f"running {experiment.__name__} …", flush=True)
        claims.extend(experiment(figures, quick))
    return claims


def render(claims: Sequence[Claim], seconds: float, quick: bool) -> str:
    lines = [
        "# The paper's claims, measured",
        "",
        "Generated by `python -m ortho_gym.validation` (`make validation`)"
        + (" with `--quick`" if quick else "")
        + f" in {seconds:.0f} s. Do not edit by hand: rerun the command.",
        "",
        *(
            [
                f"`--quick` shortens every experiment except the adaptive claims, which run "
                f"{ADAPTIVE_DURATION:g} s episodes as the full report does: Θ̂ converges over "
                "about 15-20 s under the payload, so a shorter episode would test the transient.",
                "",
            ]
            if quick
            else []
        ),
        "| # | claim | measured | holds | figure |",
        "|---|---|---|---|---|",
    ]
    for i, c in enumerate(claims, 1):
        mark = "yes" if c.holds else "**no**"
        lines.append(
            f"| {i} | {c.claim} | {c.measured} | {mark} | [{c.figure}](figures/{c.figure}) |"
        )
    lines += ["", "Figures:", ""]
    for name in dict.fromkeys(c.figure for c in claims):
        lines.append(f"![{name}](figures/{name})")
        lines.append("")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m ortho_gym.validation",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", type=Path, default=Path("docs"), help="folder of validation.md")
    parser.add_argument("--quick", action="store_true", help="shorter experiments")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    claims = run_claims(args.out / "figures", args.quick)
    text = render(claims, time.perf_counter() - start, args.quick)
    args.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out / "validation.md", text + "\n")
    for c in claims:
        print(f"[{'holds' if c.holds else 'FAILS'}] {c.claim}: {c.measured}")
    print(f"wrote {args.out / 'validation.md'}")
    failed = [c.claim for c in claims if not c.holds]
    if failed:
        print(f"{len(failed)} of {len(claims)} claims FAIL", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
