"""The refutable checks of the validation report: each names the outcome that would refute it.

Every check runs the paper's exact law (``hybrid_paper``, eq. 16 with λ = 0) and the extended
law (``hybrid``, λ = 20 1/s) — or, for the tests, any :class:`Law` given in their place — and
returns one :class:`~ortho_gym.validation.Claim` per claim. A deliberately wrong controller
(the sign of γΔF flipped, α ≈ 0, a converging law in the place of eq. (31), B₀ left out of
the balance) makes the corresponding check report "does not hold"
(``tests/validation/test_refutable_checks.py``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ortho_gym import paper_laws
from ortho_gym import validation_signals as signals


@dataclass(frozen=True)
class Claim:
    """One row of the report: what the paper claims, what was measured, whether it holds.

    ``measured`` and ``holds`` are the extended law's figure and verdict (or the one law's,
    for claims about one law; None: a figure reported without a verdict); ``paper`` and
    ``paper_holds`` the paper's exact law's, when it was run (None: not run, the row says
    why). :attr:`verdict` of the row is both verdicts.
    """

    claim: str
    measured: str
    holds: bool | None
    figure: str
    equation: str = ""
    experiment: str = ""
    refuted_if: str = ""
    paper: str = ""
    paper_holds: bool | None = None

    @property
    def verdict(self) -> bool:
        """True when no verdict of the row is "does not hold"."""
        return self.holds is not False and self.paper_holds is not False


PLANAR = "OrthoGym/PlanarCircle-v2"
SPHERE = "OrthoGym/PolishSphere-v2"
#: Initial joint offset σ (rad) of the checks: Δq(0) = Q(q_d(0))ε, ε ~ N(0, σ²I), seed 0.
OFFSET = 0.05


@dataclass(frozen=True)
class Law:
    """A controller of the registry with its parameters, and the gains the checks need."""

    label: str
    controller: str
    params: Mapping[str, object] = field(default_factory=dict)
    alpha: float = 20.0  #: α (1/s) of eq. (9)
    beta: float = 0.01  #: β (rad/(N·m·s²)) of eq. (9)
    gamma: float = 20.0  #: γ (1/s) of eq. (16)
    damping: float = 0.0  #: λ (1/s) of −λHs (0: eq. 16 exactly)


PAPER = Law("hybrid_paper (eq. 16, λ = 0)", "hybrid_paper")
EXTENDED = Law("hybrid (λ = 20 1/s)", "hybrid", damping=20.0)
CONVENTIONAL = Law("feedforward (eq. 31)", "feedforward")


def _claim(**fields: object) -> Claim:
    for key in ("holds", "paper_holds"):  # numpy booleans to bool
        if fields.get(key) is not None:
            fields[key] = bool(fields[key])
    return Claim(**fields)  # type: ignore[arg-type]


def _save(fig: object, path: Path) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()  # type: ignore[attr-defined]
    fig.savefig(path, dpi=110)  # type: ignore[attr-defined]
    plt.close(fig)  # type: ignore[arg-type]
    return path.name


def _value_at(time: np.ndarray, values: np.ndarray, t: float) -> float:
    return float(values[min(int(np.searchsorted(time, t)), len(values) - 1)])


# ---------------------------------------------------------------------------- eq. (31)


def check_conventional(
    figures: Path,
    quick: bool,
    conventional: Law = CONVENTIONAL,
    laws: Sequence[Law] = (PAPER, EXTENDED),
) -> list[Claim]:
    """Eq. (31) against eq. (16) from the same Δq(0) ≠ 0, and eq. (31) from Δq(0) = 0.

    Ratio e_t(T)/e_t(0) of the tangential tip error, T = the end of eq. (31)'s episode (its
    failure, or the episode's end) — the same T for every law. Refuted if eq. (31)'s ratio is
    below 1 (it converged) or within 3× of eq. (16)'s.
    """
    envs = (PLANAR,) if quick else (PLANAR, SPHERE)
    fig, axes = plt.subplots(1, len(envs), figsize=(5.5 * len(envs), 4), squeeze=False)
    texts: dict[str, list[str]] = {law.label: [] for law in laws}
    verdicts = {law.label: True for law in laws}
    drift_parts = []
    for ax, env_id in zip(axes[0], envs, strict=True):
        runs = {
            law.label: paper_laws.run_trace(
                env_id,
                law.controller,
                params=law.params,
                randomize=True,
                initial_joint_noise=OFFSET,
                duration=2.0,
            )
            for law in (conventional, *laws)
        }
        zero = paper_laws.run_trace(
            env_id,
            conventional.controller,
            params=conventional.params,
            randomize=False,
            duration=2.0,
        )
        ff = runs[conventional.label]
        end = float(ff.time[-1])
        ratios = {
            k: _value_at(r.time, r.tangential_mm, end) / r.tangential_mm[0] for k, r in runs.items()
        }
        conv = ratios[conventional.label]
        name = env_id.split("/")[1].rsplit("-v", 1)[0]
        for law in laws:
            verdicts[law.label] &= conv >= 1.0 and conv > 3 * ratios[law.label]
            texts[law.label].append(
                f"{name}, T = {end:.2f} s ({ff.metrics['failure'] or 'episode end'}): "
                f"e_t(T)/e_t(0) {conv:.3g} ({conventional.controller}) against "
                f"{ratios[law.label]:.3g} ({law.controller}), from {ff.tangential_mm[0]:.3g} mm"
            )
        above = np.flatnonzero(zero.tangential_mm > 1.0)
        drift_parts.append(
            f"{name}: e_t passes 1 mm at {zero.time[above[0]]:.2f} s, "
            f"{zero.metrics['failure'] or 'no failure'} at {zero.time[-1]:.2f} s"
            if above.size
            else f"{name}: stays under 1 mm for {zero.time[-1]:.2f} s"
        )
        for label, r in runs.items():
            ax.semilogy(r.time, np.maximum(r.tangential_mm, 1e-5), label=f"{label}, Δq(0) ≠ 0")
        ax.semilogy(
            zero.time,
            np.maximum(zero.tangential_mm, 1e-5),
            "k:",
            label=f"{conventional.label}, Δq(0) = 0",
        )
        ax.axvline(end, color="grey", lw=0.8)
        ax.set_title(f"{name}: eq. (31) against eq. (16)", fontsize=10)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("tangential error (mm)")
        ax.legend(fontsize=7)
    figure = _save(fig, figures / "validation_eq31.png")
    return [
        _claim(
            claim="the conventional computed torque does not converge from Δq(0) ≠ 0 (section 3)",
            equation="(31) against (16)",
            experiment=f"tangential joint offset σ = {OFFSET} rad, seed 0, the same for every "
            "law; e_t(T)/e_t(0) with T the end of eq. (31)'s episode",
            refuted_if="eq. (31)'s ratio < 1, or within 3× of the law's",
            paper="; ".join(texts[laws[0].label]),
            paper_holds=verdicts[laws[0].label],
            measured="; ".join(texts[laws[-1].label]),
            holds=verdicts[laws[-1].label],
            figure=figure,
        ),
        _claim(
            claim="eq. (31) from Δq(0) = 0 (reported, no verdict on the paper's claim)",
            equation="(31)",
            experiment="no offset, randomize=False, 2 s",
            refuted_if="— (the paper says nothing about Δq(0) = 0; the drift is the open "
            "loop's, from the zero-order hold and the compliant contact)",
            measured="; ".join(drift_parts),
            holds=None,
            figure=figure,
        ),
    ]


# ---------------------------------------------------------------------------- joint space


def check_joint_space(
    figures: Path, quick: bool, laws: Sequence[Law] = (PAPER, EXTENDED)
) -> list[Claim]:
    """Δq → 0 over all n joints (the iiwa's null space of J_x included) and at the tip.

    From Δq(0) = Q(q_d(0))ε; refuted if ‖Δq‖ at the end (max over the last 10 %) is above
    20 % of ‖Δq(0)‖, or the null-space part above 20 % of its start.
    """
    cases = [(PLANAR, 2.0 if quick else 4.0), (SPHERE, 2.0 if quick else 20.0)]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    texts: dict[str, list[str]] = {law.label: [] for law in laws}
    verdicts: dict[str, bool] = {law.label: True for law in laws}
    for ax, (env_id, duration) in zip(axes, cases, strict=True):
        name = env_id.split("/")[1].rsplit("-v", 1)[0]
        for i, law in enumerate(laws):
            if quick and env_id == SPHERE and law.damping == 0.0:
                continue  # eq. (16) needs ~20 s on the iiwa (0.46 1/s): full report only
            tr = signals.record_states(
                env_id, law.controller, law.params, duration=duration, initial_joint_noise=OFFSET
            )
            err = signals.joint_errors(tr)
            late = tr.time >= 0.9 * tr.time[-1]
            end, null_end = float(err.total[late].max()), float(err.null_space[late].max())
            tip_end = float(tr.tangential_mm[late].max())
            ok = tr.metrics["failure"] is None and end < 0.2 * err.total[0]
            text = (
                f"{name} ({duration:g} s): ‖Δq‖ {1e3 * err.total[0]:.3g} → "
                f"{1e3 * end:.3g} mrad, tip {tr.tangential_mm[1]:.3g} → {tip_end:.3g} mm"
            )
            if tr.q.shape[1] > 3:
                ok = ok and null_end < 0.2 * err.null_space[0]
                text += f", null space {1e3 * err.null_space[0]:.3g} → {1e3 * null_end:.3g} mrad"
            if tr.metrics["failure"]:
                text += f" ({tr.metrics['failure']})"
            texts[law.label].append(text)
            verdicts[law.label] &= ok
            ax.semilogy(tr.time, err.total, color=f"C{i}", label=f"{law.label}: ‖Δq‖")
            if tr.q.shape[1] > 3:
                ax.semilogy(
                    tr.time,
                    np.maximum(err.null_space, 1e-9),
                    "--",
                    color=f"C{i}",
                    label=f"{law.label}: null space of J_x",
                )
        ax.set_title(f"{name}: joint error, all {tr.q.shape[1]} joints", fontsize=10)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("rad")
        ax.legend(fontsize=7)
    figure = _save(fig, figures / "validation_joint.png")
    paper, extended = laws
    return [
        _claim(
            claim="Δq → 0 in joint space (all n joints) and at the tip, Theorem 1",
            equation="(30), (9)",
            experiment=f"tangential joint offset σ = {OFFSET} rad, seed 0"
            + ("; eq. (16) on PolishSphere only in the full report (20 s)" if quick else ""),
            refuted_if="max ‖Δq‖ over the last 10 % > 20 % of ‖Δq(0)‖ (or its null-space "
            "part > 20 % of its start), or a failure",
            paper="; ".join(texts[paper.label]),
            paper_holds=verdicts[paper.label],
            measured="; ".join(texts[extended.label]),
            holds=verdicts[extended.label],
            figure=figure,
        )
    ]


# ---------------------------------------------------------------------------- eq. (26)

#: Eq. (26) is checked after the contact transient (t ≥ this, s): before it the compliant
#: contact's normal acceleration d(J_φq̇)/dt, zero on the paper's rigid constraint, is of
#: the size of Δf itself (hybrid_paper on PlanarCircle, 0.02–0.1 s: RMS Δf 0.053 N·m, RMS
#: miss of eq. (26) 0.053 N·m, 0.015 N·m with the compliance term added).
EQ26_SETTLED = 0.5
#: Tolerance of eq. (26): RMS(Δf − Δf₍₂₆₎) ≤ this × RMS(Δf) after the transient (measured
#: on PlanarCircle: 0.06 for hybrid_paper, 0.34 for hybrid, whose Δf after the transient is
#: 15× smaller, 4e-5 N·m, so the compliance term it leaves out weighs more).
EQ26_TOLERANCE = 0.75


def check_eq26(figures: Path, quick: bool, laws: Sequence[Law] = (PAPER, EXTENDED)) -> list[Claim]:
    """The Δf of eq. (26) against the measured Δf along a trajectory (joint space, N·m)."""
    env_id = PLANAR
    fig, axes = plt.subplots(1, len(laws), figsize=(5.5 * len(laws), 4), squeeze=False)
    texts, verdicts = [], []
    for ax, law in zip(axes[0], laws, strict=True):
        tr = signals.record_states(
            env_id,
            law.controller,
            law.params,
            duration=1.5 if quick else 3.0,
            initial_joint_noise=OFFSET,
        )
        fp = signals.eq26_prediction(tr, law.alpha, law.beta, law.gamma, law.damping)
        late = fp.time >= EQ26_SETTLED
        if late.sum() < 10:  # the episode ended in the transient
            verdicts.append(False)
            texts.append(
                f"{tr.metrics['failure']} at {tr.time[-1]:.2f} s, before {EQ26_SETTLED:g} s"
            )
            ax.plot(fp.time, fp.measured, label="measured Δf", lw=1)
            ax.plot(fp.time, fp.predicted, "--", label="eq. (26)", lw=1)
            ax.set_title(f"{law.label}", fontsize=10)
            ax.legend(fontsize=7)
            continue
        rms = float(np.sqrt(np.mean(fp.measured[late] ** 2)))
        miss = float(np.sqrt(np.mean((fp.measured - fp.predicted)[late] ** 2)))
        corr = float(np.corrcoef(fp.measured[late], fp.predicted[late])[0, 1])
        ok = tr.metrics["failure"] is None and miss <= EQ26_TOLERANCE * rms
        verdicts.append(ok)
        texts.append(
            f"RMS Δf {rms:.3g} N·m, RMS(Δf − Δf₍₂₆₎) {miss:.3g} N·m "
            f"({miss / max(rms, 1e-300):.2f}×),"
            f" correlation {corr:.3f}"
            + (f" ({tr.metrics['failure']})" if tr.metrics["failure"] else "")
        )
        ax.plot(fp.time, fp.measured, label="measured Δf = ν f_tip − f_φ,d", lw=1)
        ax.plot(fp.time, fp.predicted, "--", label="eq. (26)", lw=1)
        ax.axvline(EQ26_SETTLED, color="grey", lw=0.8)
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.set_title(f"{law.label}", fontsize=10)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("Δf (N·m)")
        ax.legend(fontsize=7)
    figure = _save(fig, figures / "validation_eq26.png")
    return [
        _claim(
            claim="Δf is determined by s and ΔF through the closed loop",
            equation="(26) (from (17), (25))",
            experiment=f"PlanarCircle, tangential offset σ = {OFFSET} rad; Δf₍₂₆₎ from the "
            f"recorded q, q̇, ΔF and the model, for t ≥ {EQ26_SETTLED:g} s (before that the "
            "compliant contact's d(J_φq̇)/dt, absent from eq. (26), is as large as Δf)",
            refuted_if=f"RMS(Δf − Δf₍₂₆₎) > {EQ26_TOLERANCE:g} × RMS(Δf), or a failure "
            "(tolerance: the compliance term the rigid-constraint derivation drops)",
            paper=texts[0],
            paper_holds=verdicts[0],
            measured=texts[-1],
            holds=verdicts[-1],
            figure=figure,
        )
    ]


# ---------------------------------------------------------------------------- Theorem 1's α


def _converges(tr: signals.StateTrace) -> tuple[bool, float]:
    err = signals.joint_errors(tr).total
    ratio = float(err[tr.time >= 0.9 * tr.time[-1]].max() / err[0])
    return tr.metrics["failure"] is None and ratio < 0.2, ratio


def check_alpha_scan(
    figures: Path, quick: bool, laws: Sequence[Law] = (PAPER, EXTENDED)
) -> list[Claim]:
    """Theorem 1's α/2 ≥ c₀ sup‖q̇_d‖ as a scan over α: where convergence of Δq is lost.

    c₀ is the largest ‖∂J_φ/∂q‖₂ along q_d (:func:`~ortho_gym.validation_signals.
    normal_lipschitz`). Convergence: max ‖Δq‖ over the last 10 % below 20 % of ‖Δq(0)‖ and
    no failure. Refuted if an α ≥ 2c₀c₁ does not converge (the condition is sufficient only,
    so convergence below it refutes nothing). The paper's law (its s decays at ~8 1/s on
    PlanarCircle) is scanned on 4 s episodes in the full report only.
    """
    scans = {
        laws[-1].label: (
            (1.0, 5.0, 12.0, 20.0) if quick else (0.5, 1.0, 2.0, 5.0, 10.0, 12.0, 20.0, 40.0),
            2.0,
        ),
    }
    if not quick:
        scans[laws[0].label] = ((1.0, 5.0, 12.0, 20.0, 40.0), 4.0)
    fig, ax = plt.subplots(figsize=(6, 4))
    texts: dict[str, str] = {}
    verdicts: dict[str, bool | None] = {law.label: None for law in laws}
    thresholds: list[float] = []
    c0 = float("nan")
    for i, law in enumerate(laws):
        if law.label not in scans:
            continue
        alphas, duration = scans[law.label]
        results = []
        for alpha in alphas:
            params = {**law.params, "alpha": alpha}
            tr = signals.record_states(
                PLANAR, law.controller, params, duration=duration, initial_joint_noise=OFFSET
            )
            ok, ratio = _converges(tr)
            results.append((alpha, ok, ratio, tr.metrics["failure"]))
        # c₁ = sup‖q̇_d‖ depends on the episode's length (the same path, traversed in it)
        c0, c1 = signals.normal_lipschitz(tr.model, tr.surface, tr.q_d, tr.dq_d)
        threshold = 2.0 * c0 * c1
        thresholds.append(threshold)
        lost = [a for a, ok, *_ in results if not ok]
        text = ", ".join(f"α={a:g}: {r:.2g}{' (' + f + ')' if f else ''}" for a, _, r, f in results)
        texts[law.label] = (
            f"{duration:g} s: c₁ = {c1:.3g} rad/s, 2c₀c₁ = {threshold:.3g} 1/s; ‖Δq‖ end/start: "
            f"{text}; not converged for α ≤ {max(lost) if lost else '— (none)'}"
        )
        verdicts[law.label] = all(ok for a, ok, *_ in results if a >= threshold)
        ax.loglog(
            [a for a, *_ in results],
            [r for _, _, r, _ in results],
            "o-",
            color=f"C{i}",
            label=f"{law.label}, {duration:g} s",
        )
        ax.axvline(threshold, color=f"C{i}", ls="--", label=f"2c₀c₁ = {threshold:.1f} 1/s")
    ax.axhline(0.2, color="grey", lw=0.8)
    ax.set_xlabel("α (1/s)")
    ax.set_ylabel("max ‖Δq‖ over the last 10 % / ‖Δq(0)‖")
    ax.set_title("PlanarCircle: Theorem 1's condition", fontsize=10)
    ax.legend(fontsize=8)
    figure = _save(fig, figures / "validation_alpha.png")
    paper, extended = laws
    return [
        _claim(
            claim="Δq → 0 if α/2 ≥ c₀ sup‖q̇_d‖ (Theorem 1)",
            equation="Theorem 1, (A-2)",
            experiment=f"PlanarCircle, offset σ = {OFFSET} rad, α scanned; c₀ = max_t "
            f"‖∂J_φ/∂q(q_d(t))‖₂ = {c0:.3g} 1/rad (central differences, every 50th tick of "
            "q_d), c₁ = sup‖q̇_d‖ of the episode's reference",
            refuted_if="an α ≥ 2c₀c₁ without convergence (‖Δq‖ over the last 10 % ≥ 20 % of "
            "its start, or a failure); no convergence below it is allowed (sufficient only)",
            paper=texts.get(paper.label, "not run with --quick"),
            paper_holds=verdicts[paper.label],
            measured=texts[extended.label],
            holds=bool(verdicts[extended.label]),
            figure=figure,
        )
    ]


# ---------------------------------------------------------------------------- β = 0


def check_beta_zero(
    figures: Path, quick: bool, laws: Sequence[Law] = (PAPER, EXTENDED)
) -> list[Claim]:
    """The remark after Theorem 1: β = 0 removes ΔF from q̇_r and s; Δq → 0 still, and Δf → 0.

    Refuted if, with β = 0, ‖Δq‖ over the last 10 % is above 20 % of its start, the RMS of
    Δf_tip over the second half above 0.05 N, or a failure.
    """
    duration = 2.0 if quick else 4.0
    fig, ax = plt.subplots(figsize=(6, 4))
    texts, verdicts = [], []
    for i, law in enumerate(laws):
        params = {**law.params, "beta": 0.0}
        tr = signals.record_states(
            PLANAR, law.controller, params, duration=duration, initial_joint_noise=OFFSET
        )
        ok, ratio = _converges(tr)
        err = signals.joint_errors(tr).total
        point = paper_laws.run_trace(
            PLANAR,
            law.controller,
            params=params,
            randomize=True,
            initial_joint_noise=OFFSET,
            duration=duration,
        )
        second_half = point.force_error_n[point.time >= 0.5 * duration]
        # NaN (and so no verdict of convergence) when the episode ended in its first half
        force_rms = float(np.sqrt(np.mean(second_half**2))) if second_half.size else float("nan")
        ok = ok and force_rms <= 0.05
        verdicts.append(ok)
        texts.append(
            f"‖Δq‖ end/start {ratio:.3g}, RMS Δf_tip (2nd half) {force_rms:.3g} N"
            + (f" ({tr.metrics['failure']})" if tr.metrics["failure"] else "")
        )
        ax.semilogy(tr.time, err, color=f"C{i}", label=f"{law.label}, β = 0")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("‖Δq‖ (rad)")
    ax.set_title("PlanarCircle: β = 0", fontsize=10)
    ax.legend(fontsize=8)
    figure = _save(fig, figures / "validation_beta0.png")
    return [
        _claim(
            claim="with β = 0, Δq → 0 and then Δf → 0 (remark after Theorem 1)",
            equation="(9), (14) with β = 0",
            experiment=f"PlanarCircle, offset σ = {OFFSET} rad, {duration:g} s, β = 0",
            refuted_if="‖Δq‖ end/start ≥ 0.2, RMS Δf_tip over the second half > 0.05 N, "
            "or a failure",
            paper=texts[0],
            paper_holds=verdicts[0],
            measured=texts[-1],
            holds=verdicts[-1],
            figure=figure,
        )
    ]


# ---------------------------------------------------------------------------- eqs. (4)-(7)

#: Tolerance of the balance: Σ|residual| ≤ this × Σ(|supplied| + |stored| + |dissipated| +
#: |contact|) over the episode (measured 4e-4 to 8e-4 on PlanarCircle and PolishSphere: the
#: simulator's semi-implicit Euler step against the trapezoid of U and H at the tick's
#: start; leaving B₀ out of the balance gives 3e-2).
PASSIVITY_TOLERANCE = 2e-3


def check_passivity(
    figures: Path, quick: bool, laws: Sequence[Law] = (PAPER, EXTENDED), count_damping: bool = True
) -> list[Claim]:
    """Eq. (4) tick by tick: u·Δq = Δ(K + U) + (q̇ᵀB₀q̇ + ξ‖ẋ‖²)Δt − f_tip n·ẋ Δt.

    The contact's work counts the measured (true) normal contact force and the simulator's
    tip velocity; on the paper's rigid constraint it is zero (J_φq̇ = 0). Refuted if the
    residual's sum of magnitudes exceeds :data:`PASSIVITY_TOLERANCE` of the terms' sum (a
    property of the plant: it holds whatever the law does, an episode that fails included).
    ``count_damping=False`` drops B₀ from the balance (the tests' wrong balance).
    """
    envs = (PLANAR,) if quick else (PLANAR, SPHERE)
    fig, axes = plt.subplots(1, len(envs), figsize=(5.5 * len(envs), 4), squeeze=False)
    texts: dict[str, list[str]] = {law.label: [] for law in laws}
    verdicts = {law.label: True for law in laws}
    for ax, env_id in zip(axes[0], envs, strict=True):
        name = env_id.split("/")[1].rsplit("-v", 1)[0]
        for i, law in enumerate(laws):
            tr = signals.record_states(
                env_id,
                law.controller,
                law.params,
                duration=1.5 if quick else 3.0,
                initial_joint_noise=OFFSET,
            )
            eb = signals.energy_balance(tr, count_damping=count_damping)
            scale = (
                np.abs(eb.supplied) + np.abs(eb.stored) + np.abs(eb.dissipated) + np.abs(eb.contact)
            )
            rel = float(np.abs(eb.residual).sum() / scale.sum())
            worst = float(np.max(np.abs(eb.residual) / np.maximum(scale, 1e-12 * scale.max())))
            ok = rel <= PASSIVITY_TOLERANCE  # a property of the plant, whatever the law does
            verdicts[law.label] &= ok
            texts[law.label].append(
                f"{name}: supplied {eb.supplied.sum():.4g} J = stored {eb.stored.sum():.4g} + "
                f"dissipated {eb.dissipated.sum():.4g} − contact {eb.contact.sum():.3g} J, "
                f"residual {eb.residual.sum():.2g} J, Σ|r|/Σ|terms| {rel:.2g} "
                f"(worst tick {worst:.2g})"
            )
            cumulative = np.cumsum(eb.supplied + eb.contact - eb.dissipated)
            ax.plot(
                eb.time, cumulative, color=f"C{i}", label=f"{law.label}: ∫(u·q̇ − loss + contact)"
            )
            ax.plot(eb.time, np.cumsum(eb.stored), "--", color=f"C{i}", label="Δ(K + U)")
        ax.set_title(f"{name}: energy balance, eq. (4)", fontsize=10)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("J")
        ax.legend(fontsize=7)
    figure = _save(fig, figures / "validation_passivity.png")
    paper, extended = laws
    return [
        _claim(
            claim="passivity of the constrained arm: supplied = stored + dissipated",
            equation="(4)–(7)",
            experiment=f"offset σ = {OFFSET} rad; per tick: u·Δq, Δ(½q̇ᵀHq̇ + U), "
            "(q̇ᵀB₀q̇ + ξ‖ẋ‖²)Δt and the contact's work f_tip n·ẋ Δt (true contact force, "
            "simulator tip velocity)",
            refuted_if=f"Σ|residual| > {PASSIVITY_TOLERANCE:g} × Σ|terms| (the integrator's error)",
            paper="; ".join(texts[paper.label]),
            paper_holds=verdicts[paper.label],
            measured="; ".join(texts[extended.label]),
            holds=verdicts[extended.label],
            figure=figure,
        )
    ]
