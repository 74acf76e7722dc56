"""The paper's claims, measured: regenerates ``docs/validation.md`` and its figures.

Run ``python -m ortho_gym.validation`` (or ``make validation``); ``--out DIR`` writes elsewhere,
``--quick`` shortens the experiments whose claims a shorter run still tests (about 1 min, run by
the default tests). The exit status is 1 when a verdict is "does not hold". Each claim becomes
one row: its equation, the experiment, the outcome that would refute it, the figure of the
paper's exact law (``hybrid_paper``, ``adaptive_paper``) and of the extended law, a verdict
for each. The claims:

1. V(s, ΔF) of eq. (19) decays exponentially (eq. (16) against the bound of eq. (18), the
   extended law against its design rate 2 min(λ, γ)), and Δf → 0, eq. (27);
2. the refutable checks of :mod:`ortho_gym.validation_checks`: eq. (31) against eq. (16) from
   the same Δq(0) ≠ 0 (and eq. (31) from Δq(0) = 0, reported), Δq → 0 in joint space (all n
   joints, the iiwa's null space of J_x) and at the tip, the Δf relation eq. (26) along a
   trajectory, Theorem 1's α/2 ≥ c₀ sup‖q̇_d‖ as a scan over α, the β = 0 remark, and the
   passivity balance of eqs. (4)–(7) per tick;
3. Theorem 1's basin: convergence against the initial offset;
4. the adaptive controller, eqs. (34)-(45), under parameter error (unknown payload, inertias
   30% off), on the default 8 s episode;
5. the learning controller, eqs. (46)-(50), over trials from u₀ = 0;
6. Raibert-Craig hybrid control with its constraint frame fixed at the start of the task,
   against the orthogonalization on curved surfaces.

β is in rad/(N·m·s²) (the joint-space impulse ΔF is in N·m·s), α and γ in 1/s.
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
from ortho_gym import paper_laws
from ortho_gym import validation_checks as checks
from ortho_gym.baselines import HybridConfig
from ortho_gym.files import write_text_atomic
from ortho_gym.validation_checks import Claim

PLANAR = "OrthoGym/PlanarCircle-v2"
SPHERE = "OrthoGym/PolishSphere-v2"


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
    """V of eq. (19) decays exponentially and Δf → 0, the paper's law and the extended one.

    The paper's law (``hybrid_paper``) from :func:`ortho_gym.paper_laws.hybrid_convergence`
    on PlanarCircle: its measured rate against the bound 2λ_min(B₀)/λ_max(H) of eq. (18).
    The extended ``hybrid`` on both tasks against its design rate 2 min(λ, γ).
    """
    duration = 1.5 if quick else 3.0
    design = HybridConfig().design_rate
    paper = paper_laws.hybrid_convergence(PLANAR, duration=2.0 if quick else 4.0)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    rates, forces = [], []
    for ax, env_id in zip(axes[:2], (PLANAR, SPHERE), strict=True):
        kwargs = dict(duration=duration, initial_joint_noise=0.02, policy_rate=1000.0)
        hybrid = episode(env_id, "hybrid", randomize=True, **kwargs)
        rate = fitted_rate(hybrid.time, hybrid.lyapunov)
        rates.append(rate)
        late = hybrid.time > 0.6 * duration
        forces.append(float(np.sqrt(np.mean(hybrid.force_error[late] ** 2))))
        ax.semilogy(hybrid.time, hybrid.lyapunov, label="V(s, ΔF), eq. (19)")
        v0 = hybrid.lyapunov[0]
        ax.semilogy(
            hybrid.time,
            v0 * np.exp(-design * hybrid.time),
            "k--",
            label=f"design rate c = {design:.0f} 1/s",
        )
        ax.set_ylim(max(hybrid.lyapunov.min() / 3, 1e-12), v0 * 3)
        ax.set_title(f"{env_id.split('/')[1]}: hybrid, fitted rate {rate:.1f} 1/s", fontsize=10)
        ax.set_ylabel("V (J)")
        ax.set_xlabel("time t (s)")
        ax.legend(fontsize=8)
    ax = axes[2]
    ax.semilogy(
        paper.paper.time,
        paper.paper.lyapunov,
        color="C3",
        label=f"hybrid_paper: {paper.rate:.2f} 1/s",
    )
    t = paper.paper.time
    v0 = float(paper.paper.lyapunov[np.searchsorted(t, paper.window[0])])
    ax.semilogy(
        t,
        v0 * np.exp(-paper.bound * (t - paper.window[0])),
        "k:",
        label=f"bound 2λ_min(B₀)/λ_max(H) = {paper.bound:.2f} 1/s",
    )
    ax.set_title("PlanarCircle: hybrid_paper (λ = 0)", fontsize=10)
    ax.set_xlabel("time t (s)")
    ax.legend(fontsize=8)
    figure = _save(fig, figures / "validation_decay.png")
    late = paper.paper.time > 0.6 * paper.paper.time[-1]
    paper_force = float(np.sqrt(np.mean(paper.paper.force_error_n[late] ** 2)))
    return [
        Claim(
            "V(s, ΔF) decays exponentially",
            f"hybrid: fitted rate {rates[0]:.1f} 1/s (PlanarCircle), {rates[1]:.1f} 1/s "
            f"(PolishSphere); design 2 min(λ, γ) = {design:.0f} 1/s",
            all(r >= 0.8 * design for r in rates),
            figure,
            equation="(18)–(21)",
            experiment="tangential joint offset σ = 0.02 rad; rate = least-squares slope of "
            "−ln V until V nears its floor",
            refuted_if="paper law: rate below 2λ_min(B₀)/λ_max(H) (the c eq. (18) guarantees); "
            "extended: below 0.8 × 2 min(λ, γ)",
            paper=f"hybrid_paper (paper_laws.hybrid_convergence), PlanarCircle: {paper.rate:.2f} "
            f"1/s (fit {paper.window[0]:g}–{paper.window[1]:.2f} s); bound {paper.bound:.2f} 1/s",
            paper_holds=bool(paper.rate >= paper.bound),
        ),
        Claim(
            "Δf → 0",
            f"hybrid: RMS Δf_tip after the transient {forces[0]:.4f} N (PlanarCircle), "
            f"{forces[1]:.4f} N (PolishSphere)",
            all(f < 0.1 for f in forces),
            figure,
            equation="(27)",
            experiment="as the row above; RMS of f_tip − f_d over the last 40 % of the episode",
            refuted_if="RMS above 0.1 N",
            paper=f"hybrid_paper, PlanarCircle: {paper_force:.4f} N",
            paper_holds=paper_force < 0.1,
        ),
    ]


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
    ax.set_title("PlanarCircle-v2, hybrid: Theorem 1's basin")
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
            equation="Theorem 1",
            experiment="hybrid, PlanarCircle, 2 s, random joint offsets of growing σ",
            refuted_if="an episode with σ ≤ 0.05 rad that fails or ends above 1 mm",
            paper="not run: the basin's edge is set by the contact and the joint limits, the "
            "same for both laws; eq. (16)'s slow s (8 1/s) would need longer episodes",
        )
    ]


#: Episode length (s) of the adaptive claims, also with ``--quick``: the default 8 s episode of
#: PolishSphere. With the composite torque term (v1) Θ̂ converges within it under the 1.5 kg
#: payload (last quarter 1.34× / 1.75× hybrid's exact-model errors); eq. (39) alone, the v0
#: law, needed about 15-20 s (at 8 s its force error was 8.5× hybrid's).
ADAPTIVE_DURATION = 8.0
#: Episode length (s) of the paper's exact law in the same claim: eq. (39) alone converges over
#: about 15-20 s under the payload (at 8 s its force error is 1.12 N), so it is judged at 20 s,
#: against hybrid with the wrong model over the same 20 s.
PAPER_ADAPTIVE_DURATION = 20.0


def claim_adaptive(figures: Path, quick: bool) -> list[Claim]:
    """Claim 4: the adaptive controller under parameter error (8 s episodes, quick or not)."""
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
        paper_text, paper_ok = "not run with --quick", None
        if not quick:
            long = PAPER_ADAPTIVE_DURATION
            paper = episode(SPHERE, "adaptive_paper", randomize=False, duration=long, **kwargs)
            wrong_long = episode(SPHERE, "hybrid", randomize=False, duration=long, **kwargs)
            pap_t, pap_f = last_quarter_rms(paper)
            wl_t, wl_f = last_quarter_rms(wrong_long)
            paper_ok = paper.metrics["failure"] is None and wl_t >= 3 * pap_t and wl_f >= 3 * pap_f
            paper_text = (
                f"adaptive_paper, last quarter of {long:g} s: {pap_t:.4f} mm / {pap_f:.5f} N"
                + (f" ({paper.metrics['failure']})" if paper.metrics["failure"] else "")
                + f" (hybrid, wrong model: {wl_t:.3f} mm / {wl_f:.4f} N)"
            )
        for trace, name in (
            (exact, "hybrid, exact model"),
            (wrong, "hybrid, wrong model"),
            (adaptive, "adaptive, wrong model"),
        ):
            ax.semilogy(trace.time, np.maximum(trace.tangential_mm, 1e-5), label=name)
        ax.set_title(f"PolishSphere-v2, {label}")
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
                equation="(35), (39), (41)–(45)",
                experiment=f"PolishSphere, {label}, the default {duration:g} s episode for the "
                f"extended law, {PAPER_ADAPTIVE_DURATION:g} s for the paper's (eq. (39) alone "
                "converges over 15-20 s), randomize=False",
                refuted_if="extended: last-quarter RMS e_t or Δf above 2× hybrid's with the exact "
                "model, or the wrong-model hybrid within 3× of it; paper law: within 3× of the "
                "wrong-model hybrid, or a failure",
                paper=paper_text,
                paper_holds=paper_ok,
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
                equation="(46)–(50), (55)–(57)",
                experiment=f"ilc from u₀ = 0, {trials} trials, seed 0",
                refuted_if="RMS e_t or Δf falling less than 10×, or a rise of more than 5 % "
                "from one trial to the next after trial 3",
                paper="ilc_paper not rerun here (100+ trials, ~4 min): see docs/paper_laws.md",
            )
        )
    _save(fig, figures / "validation_learning.png")
    return rows


def claim_raibert_craig(figures: Path, quick: bool) -> list[Claim]:
    """Claim 6: a fixed constraint frame against the orthogonalization on curved surfaces."""
    duration = 3.0 if quick else None
    cases = (
        ("plane", "OrthoGym/PolishPlane-v2"),
        ("sphere", SPHERE),
        ("cylinder", "OrthoGym/GrindCylinder-v2"),
        ("panel", "OrthoGym/PolishPanel-v2"),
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
            equation="section 1",
            experiment="hybrid against raibert_craig with its frame fixed at the start",
            refuted_if="fixed frame above 3× hybrid on the plane, or within 10× on a curved "
            "surface",
            paper="not run: the claim is about the constraint frame, which both laws share",
        )
    ]


EXPERIMENTS: tuple[Callable[[Path, bool], list[Claim]], ...] = (
    claim_decay,
    checks.check_conventional,
    checks.check_joint_space,
    checks.check_eq26,
    checks.check_alpha_scan,
    checks.check_beta_zero,
    checks.check_passivity,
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


def _verdict(holds: bool | None) -> str:
    return "—" if holds is None else ("holds" if holds else "**does not hold**")


def render(claims: Sequence[Claim], seconds: float, quick: bool) -> str:
    lines = [
        "# The paper's claims, measured",
        "",
        "Generated by `python -m ortho_gym.validation` (`make validation`)"
        + (" with `--quick`" if quick else "")
        + f" in {seconds:.0f} s. Do not edit by hand: rerun the command.",
        "",
        "Each row: the claim and its equation, the experiment, the outcome that would refute "
        "it, the figure of the paper's exact law (`hybrid_paper`: eq. (16) with λ = 0; "
        "`adaptive_paper`; —: not run here) and of the extended law, and a verdict for each. "
        "The adaptive claims run the default 8 s episode for the extended law, which converges "
        "within it under the payload through its composite torque term (v1), and 20 s for the "
        "paper's law (eq. (39) alone needs about 15-20 s). β is in rad/(N·m·s²), γ and α in 1/s.",
        "",
        "| # | claim | equation | experiment | refuted if | paper law | verdict | extended law "
        "| verdict | figure |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for i, c in enumerate(claims, 1):
        lines.append(
            f"| {i} | {c.claim} | {c.equation or '—'} | {c.experiment or '—'} | "
            f"{c.refuted_if or '—'} | {c.paper or '—'} | {_verdict(c.paper_holds)} | "
            f"{c.measured} | {_verdict(c.holds)} | [{c.figure}](figures/{c.figure}) |"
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
        print(f"[{'holds' if c.verdict else 'FAILS'}] {c.claim}: {c.paper} | {c.measured}")
    print(f"wrote {args.out / 'validation.md'}")
    failed = [c.claim for c in claims if not c.verdict]
    if failed:
        print(f"{len(failed)} of {len(claims)} claims FAIL", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
