"""Experiments on the paper's own laws (``hybrid_paper``, ``adaptive_paper``, ``ilc_paper``).

Each function runs one small experiment and returns its figures; :func:`main` runs them all,
writes the PNGs ``docs/figures/paper_*.png`` and prints the numbers quoted in
``docs/paper_laws.md``::

    python -m ortho_gym.paper_laws --out docs/figures            # about 8 min on one core
    python -m ortho_gym.paper_laws --only hybrid --out docs/figures

* :func:`hybrid_convergence`: eq. (16) (λ = 0) and the extended ``hybrid`` from the same
  tangential offset; the measured decay rate of V = ½(sᵀHs + βΔF²) against the bound
  c = 2 λ_min(B₀)/λ_max(H) of eqs. (18)–(20).
* :func:`adaptive_payload`: eqs. (35), (39) under an unknown payload on PolishSphere-v2,
  beside ``hybrid`` with the exact and the wrong model and the extended ``adaptive``.
* :func:`ilc_trials`: eqs. (46)–(49) over trials, with the spectrum of each trial's torque
  update Δu_k = u_{k+1} − u_k = −ΦQ(q_k)Δq̇_k (which frequencies grow from trial to trial).
* :func:`passivity_condition`: ρ₀ + γ₀ of eq. (54) evaluated along the reference (see its
  docstring) and the λ that λA ≥ (ρ₀ + γ₀)I needs.

Functions return plain dataclasses, so the validation report can call them.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ortho_gym.evaluation import run_episode

PLANAR = "OrthoGym/PlanarCircle-v2"
SPHERE = "OrthoGym/PolishSphere-v2"


# ---------------------------------------------------------------------------- episodes


@dataclass(frozen=True)
class Trace:
    """Per-tick records of one episode (one tick per policy step)."""

    controller: str
    time: np.ndarray  #: s
    tangential_mm: np.ndarray  #: tangential tip error (mm)
    force_error_n: np.ndarray  #: f_tip − f_d (N)
    lyapunov: np.ndarray  #: the controller's ``lyapunov`` diagnostic (J), NaN if none
    metrics: dict[str, Any]

    def last_quarter(self) -> tuple[float, float]:
        """(RMS tangential error in mm, RMS force error in N) over t ≥ ¾ of the episode."""
        mask = self.time >= 0.75 * self.time[-1]
        return (
            float(np.sqrt(np.mean(self.tangential_mm[mask] ** 2))),
            float(np.sqrt(np.mean(self.force_error_n[mask] ** 2))),
        )


def run_trace(
    env_id: str,
    controller: str,
    *,
    params: Mapping[str, object] | None = None,
    seed: int = 0,
    **env_kwargs: object,
) -> Trace:
    """One episode of ``controller`` at one tick per step, zero residual action."""
    import gymnasium as gym

    import ortho_gym  # noqa: F401  (registers the environments)

    env = gym.make(
        env_id,
        controller=controller,
        controller_params=dict(params or {}),
        policy_rate=1000.0,
        **env_kwargs,
    )
    try:
        keys = ("time", "tangential_error_mm", "force_error_N", "lyapunov")
        run = run_episode(env, seed=seed, record=keys)
        t, e_t, e_f, v = (run.recorded[k][1:] for k in keys)  # from the first step on
        return Trace(controller, t, e_t, e_f, v, dict(run.metrics))
    finally:
        env.close()


# ---------------------------------------------------------------------------- hybrid_paper


@dataclass(frozen=True)
class ConvergenceFigures:
    """Eq. (16) against the extended law from one tangential offset.

    rate: measured decay rate of V (1/s), least-squares slope of −ln V over the fit window.
    bound: c = 2 λ_min(B₀)/max_t λ_max(H(q_d(t))) (1/s), eqs. (18)–(20) with ξ = 0, β γ ΔF²
        dropped.
    tangent_bound: the same with H restricted to the tangent plane, max_t λ_max(QHQ|_T).
    """

    env_id: str
    paper: Trace
    extended: Trace
    rate: float
    extended_rate: float
    bound: float
    tangent_bound: float
    window: tuple[float, float]


def decay_rate(time: np.ndarray, values: np.ndarray, window: tuple[float, float]) -> float:
    """−d ln(values)/dt by least squares over ``window`` (s); NaN if too few positive values."""
    mask = (time >= window[0]) & (time <= window[1]) & (values > 0) & np.isfinite(values)
    if mask.sum() < 10:
        return math.nan
    slope = np.polyfit(time[mask], np.log(values[mask]), 1)[0]
    return float(-slope)


def fit_window(time: np.ndarray, values: np.ndarray, start: float = 0.05) -> tuple[float, float]:
    """(start, the first time V falls below 10⁻⁴ V(start) or the end): V's decay, not its floor.

    Past that point V is held up by what the path excites (the compliant contact, the
    zero-order hold), not by the initial offset.
    """
    v0 = float(values[np.searchsorted(time, start)])
    below = np.flatnonzero((time > start) & (values < 1e-4 * v0))
    return start, float(time[below[0]] if below.size else time[-1])


def inertia_bounds(env_id: str) -> tuple[float, float]:
    """(2 λ_min(B₀)/max λ_max(H), 2 λ_min(B₀)/max λ_max(QHQ on the tangent plane)) along q_d."""
    import gymnasium as gym

    import ortho_gym  # noqa: F401
    from ortho_gym.constraint import normal_row, tangent_projector

    env = gym.make(env_id, controller="hybrid_paper")
    try:
        model, ref = env.unwrapped.model, env.unwrapped.reference
        surface = env.unwrapped.controller.context.tip_surface
        full, tangent = 0.0, 0.0
        for q in ref.q[::50]:
            h = model.mass_matrix(q)
            full = max(full, float(np.linalg.eigvalsh(h)[-1]))
            normal, _ = normal_row(surface.grad(model.tip_position(q)), model.tip_jacobian(q))
            proj = tangent_projector(normal)
            tangent = max(tangent, float(np.linalg.eigvalsh(proj @ h @ proj)[-1]))
        b_min = float(np.min(model.damping))
    finally:
        env.close()
    return 2.0 * b_min / full, 2.0 * b_min / tangent


def hybrid_convergence(
    env_id: str, *, noise: float = 0.02, seed: int = 0, duration: float | None = None
) -> ConvergenceFigures:
    """``hybrid_paper`` and ``hybrid`` from the same offset Q(q_d(0))ε, ε ~ N(0, noise²I)."""
    extra: dict[str, object] = {"randomize": True, "initial_joint_noise": noise}
    if duration is not None:
        extra["duration"] = duration
    paper = run_trace(env_id, "hybrid_paper", seed=seed, **extra)
    extended = run_trace(env_id, "hybrid", seed=seed, **extra)
    window = fit_window(paper.time, paper.lyapunov)
    bound, tangent_bound = inertia_bounds(env_id)
    return ConvergenceFigures(
        env_id=env_id,
        paper=paper,
        extended=extended,
        rate=decay_rate(paper.time, paper.lyapunov, window),
        extended_rate=decay_rate(extended.time, extended.lyapunov, (0.02, 0.3)),
        bound=bound,
        tangent_bound=tangent_bound,
        window=window,
    )


# ---------------------------------------------------------------------------- adaptive_paper


@dataclass(frozen=True)
class PayloadFigures:
    """Last-quarter figures of each controller under a payload the models do not know."""

    env_id: str
    payload_kg: float
    traces: dict[str, Trace]  #: label -> trace
    long_runs: tuple[str, ...] = ()  #: labels of the runs on the longer episode


def adaptive_payload(
    *,
    payload: float = 1.5,
    rhos: Sequence[float] = (20.0, 50.0, 200.0),
    duration: float | None = None,
    long_duration: float = 20.0,
) -> PayloadFigures:
    """PolishSphere-v2 with ``payload`` kg: hybrid exact/wrong, adaptive, adaptive_paper(ρ).

    ``adaptive_paper`` at ρ = 50 also runs a ``long_duration`` episode (the same spiral,
    traversed more slowly), to see whether s → 0 given time.
    """
    extra: dict[str, object] = {"randomize": False}
    if duration is not None:
        extra["duration"] = duration
    traces = {
        "hybrid, exact model": run_trace(SPHERE, "hybrid", **extra),
        "hybrid, wrong model": run_trace(SPHERE, "hybrid", payload_mass=payload, **extra),
        "hybrid_paper, wrong model": run_trace(
            SPHERE, "hybrid_paper", payload_mass=payload, **extra
        ),
        "adaptive (extended)": run_trace(SPHERE, "adaptive", payload_mass=payload, **extra),
    }
    for rho in rhos:
        traces[f"adaptive_paper, ρ = {rho:g}"] = run_trace(
            SPHERE, "adaptive_paper", params={"rho": rho}, payload_mass=payload, **extra
        )
    long_label = f"adaptive_paper, ρ = 50, {long_duration:g} s"
    traces[long_label] = run_trace(
        SPHERE, "adaptive_paper", params={"rho": 50.0}, payload_mass=payload,
        randomize=False, duration=long_duration,
    )  # fmt: skip
    return PayloadFigures(SPHERE, payload, traces, (long_label,))


# ---------------------------------------------------------------------------- ilc_paper


@dataclass(frozen=True)
class LearningFigures:
    """Per-trial figures of ``ilc_paper`` and the spectra of its updates.

    rms_tangential_mm, rms_force_n, failures: episode metrics per trial.
    rms_velocity: RMS ‖Q(q_k)Δq̇_k‖ (rad/s) per trial (the signal of eq. 46).
    force_signal: RMS Δf_k (N·m, joint space) per trial (the signal of eq. 47).
    frequencies: Hz; update_spectra: (trials, frequencies) amplitude of the FFT of the
        torque update Δu_k(t) = −ΦQΔq̇_k over the recorded ticks, √Σ_j |Û_j(f)|² (N·m);
        force_spectra: the same for Δσ_k = ψΔf_k.
    """

    env_id: str
    params: dict[str, object]
    rms_tangential_mm: np.ndarray
    rms_force_n: np.ndarray
    rms_velocity: np.ndarray
    force_signal: np.ndarray
    failures: list[str | None]
    frequencies: np.ndarray
    update_spectra: np.ndarray
    force_spectra: np.ndarray


def ilc_trials(
    env_id: str, n_trials: int, params: Mapping[str, object] | None = None
) -> LearningFigures:
    """``n_trials`` trials of ``ilc_paper`` from cleared memories; spectra of every update."""
    import gymnasium as gym

    import ortho_gym  # noqa: F401

    params = dict(params or {})
    env = gym.make(env_id, controller="ilc_paper", controller_params=params)
    ctrl = env.unwrapped.controller
    n_ticks = env.unwrapped.reference.n_ticks
    dt = env.unwrapped.reference.time_step
    frequencies = np.fft.rfftfreq(n_ticks, dt)
    spectra_u, spectra_s = [], []
    update = ctrl.end_episode

    def recording_update() -> None:
        before_u, before_s, trial = ctrl.torque_memory, ctrl.force_memory, ctrl.trial
        update()
        if ctrl.trial == trial:
            return
        du = ctrl.torque_memory - before_u
        ds = ctrl.force_memory - before_s
        spectra_u.append(np.sqrt(np.sum(np.abs(np.fft.rfft(du, axis=0)) ** 2, axis=1)))
        spectra_s.append(np.abs(np.fft.rfft(ds)))

    ctrl.end_episode = recording_update
    rms_t, rms_f, failures = [], [], []
    try:
        for _ in range(n_trials):
            metrics = run_episode(env).metrics
            rms_t.append(float(metrics["rms_tangential_error_mm"]))
            rms_f.append(float(metrics["rms_force_error_N"]))
            failures.append(metrics["failure"])
        rms_v = np.array([h.rms_velocity_error for h in ctrl.history])
        rms_df = np.array([h.rms_force_error for h in ctrl.history])
    finally:
        env.close()
    return LearningFigures(
        env_id=env_id,
        params=params,
        rms_tangential_mm=np.array(rms_t),
        rms_force_n=np.array(rms_f),
        rms_velocity=rms_v,
        force_signal=rms_df,
        failures=failures,
        frequencies=frequencies,
        update_spectra=np.array(spectra_u),
        force_spectra=np.array(spectra_s),
    )


def band_growth(
    figures: LearningFigures, trials: tuple[int, int], bands: Sequence[tuple[float, float]]
) -> list[float]:
    """Mean per-trial factor of the update's energy in each band (Hz) over ``trials`` (k0, k1).

    ((E_{k1}/E_{k0})^(1/(k1 − k0)))^(1/2), E the band's Σ|Û(f)|²: > 1 means growing.
    """
    k0, k1 = trials
    out = []
    for low, high in bands:
        mask = (figures.frequencies >= low) & (figures.frequencies < high)
        e0 = float(np.sum(figures.update_spectra[k0, mask] ** 2))
        e1 = float(np.sum(figures.update_spectra[k1, mask] ** 2))
        out.append(math.sqrt((e1 / e0) ** (1.0 / (k1 - k0))) if e0 > 0 else math.nan)
    return out


# ---------------------------------------------------------------------------- passivity


@dataclass(frozen=True)
class PassivityFigures:
    """The condition λA ≥ (ρ₀ + γ₀)I of eqs. (55)–(57) for the gains of ``ilc_paper``.

    stiffness: max_t ‖K(t)‖₂ (N·m/rad), K the Jacobian in q of the remainder h of eq. (53).
    normal_rate: max_t ‖∂(J_φ(q) q̇_d)/∂q‖₂ (1/s).
    rho0, gamma0: the constants of eq. (54) as evaluated (N·m/rad).
    a_min, a_max: λ_min(A), λ_max(A) (N·m/rad); b_min: λ_min(B₀ + B₁) (N·m·s/rad).
    required_lambda: λ* = (ρ₀ + γ₀)/λ_min(A) (1/s); duration T (s) of the trial; the
        λ-norm then weights the end of a trial by e^{−λ*T}.
    """

    env_id: str
    stiffness: float
    normal_rate: float
    rho0: float
    gamma0: float
    a_min: float
    a_max: float
    b_min: float
    required_lambda: float
    duration: float


def passivity_condition(
    env_id: str, params: Mapping[str, object] | None = None, *, step: float = 1e-6
) -> PassivityFigures:
    """ρ₀ and γ₀ of eq. (54) along the reference, and the λ that λA ≥ (ρ₀ + γ₀)I needs.

    How they are evaluated (the paper only says "some positive constants", from [7]):

    * ρ₀ bounds the remainder h_k of eq. (53), the terms of the dynamics that differ between
      q_k and q_d at the desired motion: h ≈ K(t)Δq with
      K(t) = ∂/∂q [H(q)q̈_d + (C(q, q̇_d) + B Q(q)) q̇_d + g(q) − J_φᵀ(q) f_φ,d]|_{q_d(t)}
      (central differences, step ``step`` rad). Its cross term with the output is bounded by
      Young's inequality, |Δq̇ᵀQ K Δq| ≤ ½λ_min(B)‖QΔq̇‖² + ‖K‖²/(2λ_min(B))‖Δq‖², which
      spends half of B on ρ₁ and leaves ρ₀ = max_t ‖K(t)‖² / (2 λ_min(B)).
    * γ₀ comes from the projection in the A term: Δq̇ᵀQAΔq = ½ d/dt(ΔqᵀAΔq) −
      Δq̇ᵀJ_φᵀJ_φAΔq, and on the constraint J_φ(q)Δq̇ = −J_φ(q)q̇_d ≈ −N(t)Δq with
      N = ∂(J_φ(q)q̇_d)/∂q, so |Δq̇ᵀ(I − Q)AΔq| ≤ λ_max(A) ‖N‖ ‖Δq‖²: γ₀ = λ_max(A) max_t‖N(t)‖.
    """
    import gymnasium as gym

    import ortho_gym  # noqa: F401
    from ortho_gym.baselines.ilc_paper import PaperLearningController
    from ortho_gym.constraint import normal_row, tangent_projector

    env = gym.make(env_id, controller="ilc_paper", controller_params=dict(params or {}))
    try:
        ctrl: PaperLearningController = env.unwrapped.controller
        model, ref = env.unwrapped.model, env.unwrapped.reference
        surface = ctrl.context.tip_surface
        big_a = ctrl.position_gain
        big_b = ctrl.velocity_gain + np.diag(model.damping)
        n = model.n

        def normal(q: np.ndarray) -> np.ndarray:
            return normal_row(surface.grad(model.tip_position(q)), model.tip_jacobian(q))[0]

        def remainder(q: np.ndarray, k: int) -> np.ndarray:
            dyn = model.dynamics(q, ref.dq[k])
            j_phi = normal(q)
            return (
                dyn.mass_matrix @ ref.ddq[k]
                + (dyn.coriolis_matrix + big_b @ tangent_projector(j_phi)) @ ref.dq[k]
                + dyn.gravity
                - j_phi * ref.joint_force[k]
            )

        stiffness = normal_rate = 0.0
        for k in range(0, ref.n_ticks, 100):
            q_d = ref.q[k]
            jac_k = np.zeros((n, n))
            jac_n = np.zeros((1, n))
            for j in range(n):
                e = np.zeros(n)
                e[j] = step
                jac_k[:, j] = (remainder(q_d + e, k) - remainder(q_d - e, k)) / (2 * step)
                jac_n[0, j] = (normal(q_d + e) @ ref.dq[k] - normal(q_d - e) @ ref.dq[k]) / (
                    2 * step
                )
            stiffness = max(stiffness, float(np.linalg.norm(jac_k, 2)))
            normal_rate = max(normal_rate, float(np.linalg.norm(jac_n, 2)))
        eig_a = np.linalg.eigvalsh(big_a)
        b_min = float(np.linalg.eigvalsh(big_b)[0])
        rho0 = stiffness**2 / (2.0 * b_min)
        gamma0 = float(eig_a[-1]) * normal_rate
        duration = float(ref.time[-1])
    finally:
        env.close()
    return PassivityFigures(
        env_id=env_id,
        stiffness=stiffness,
        normal_rate=normal_rate,
        rho0=rho0,
        gamma0=gamma0,
        a_min=float(eig_a[0]),
        a_max=float(eig_a[-1]),
        b_min=b_min,
        required_lambda=(rho0 + gamma0) / float(eig_a[0]),
        duration=duration,
    )


# ---------------------------------------------------------------------------- figures


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=110)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def plot_hybrid(results: Sequence[ConvergenceFigures], path: Path) -> Path:
    """V(t) and the tangential error of eq. (16) and of the extended law, per task."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 3.6 * len(results)), layout="constrained")
    axes = fig.subplots(len(results), 2, squeeze=False)
    for row, r in zip(axes, results, strict=True):
        for trace, colour, label in (
            (r.paper, "C3", f"hybrid_paper (λ = 0): {r.rate:.2f} 1/s"),
            (r.extended, "C0", f"hybrid (λ = 20): {r.extended_rate:.0f} 1/s"),
        ):
            row[0].semilogy(trace.time, trace.lyapunov, color=colour, label=label)
            row[1].semilogy(trace.time, np.maximum(trace.tangential_mm, 1e-6), color=colour,
                            label=trace.controller)  # fmt: skip
        v0 = float(r.paper.lyapunov[np.searchsorted(r.paper.time, r.window[0])])
        t = r.paper.time
        for rate, style, name in ((r.bound, ":", "2λ_min(B₀)/λ_max(H)"),
                                  (r.tangent_bound, "--", "2λ_min(B₀)/λ_max(QHQ)")):  # fmt: skip
            row[0].semilogy(t, v0 * np.exp(-rate * (t - r.window[0])), "k" + style,
                            linewidth=1, label=f"bound {name} = {rate:.2f} 1/s")  # fmt: skip
        row[0].set_title(f"{r.env_id}: V = ½(sᵀHs + βΔF²)")
        row[0].set_xlabel("t (s)")
        row[0].set_ylabel("V (J)")
        row[0].legend(fontsize=8)
        row[1].set_title("tangential tip error")
        row[1].set_xlabel("t (s)")
        row[1].set_ylabel("mm")
        row[1].legend(fontsize=8)
    return _save(fig, path)


def dominant_frequency(trace: Trace, window: tuple[float, float]) -> float:
    """Frequency (Hz) of the largest FFT peak of the force error over ``window`` (s)."""
    mask = (trace.time >= window[0]) & (trace.time <= window[1])
    if mask.sum() < 16:
        return math.nan
    values = trace.force_error_n[mask] - np.mean(trace.force_error_n[mask])
    spectrum = np.abs(np.fft.rfft(values))
    freqs = np.fft.rfftfreq(values.size, float(np.mean(np.diff(trace.time))))
    return float(freqs[1:][np.argmax(spectrum[1:])])


def envelope_rate(trace: Trace, window: tuple[float, float], width: float = 1.0) -> float:
    """Decay rate (1/s) of the force error's RMS over ``width``-second blocks in ``window``."""
    edges = np.arange(window[0], window[1] + 1e-9, width)
    centres, rms = [], []
    for low, high in itertools.pairwise(edges):
        mask = (trace.time >= low) & (trace.time < high)
        if mask.any():
            centres.append(0.5 * (low + high))
            rms.append(float(np.sqrt(np.mean(trace.force_error_n[mask] ** 2))))
    return decay_rate(np.array(centres), np.array(rms), window) if len(rms) >= 10 else math.nan


def plot_adaptive(result: PayloadFigures, path: Path) -> Path:
    """Tangential and force error under the payload: default-length runs, and the long run."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 6.5), layout="constrained")
    (ax_t, ax_tl), (ax_f, ax_fl) = fig.subplots(2, 2, width_ratios=(1.6, 1))
    for i, (label, trace) in enumerate(result.traces.items()):
        rms_t, rms_f = trace.last_quarter()
        text = f"{label}: {rms_t:.3f} mm, {rms_f:.3f} N" + (
            f" ({trace.metrics['failure']})" if trace.metrics["failure"] else ""
        )
        long = label in result.long_runs
        paper = label.startswith("adaptive_paper")
        axes = (ax_tl, ax_fl) if long else (ax_t, ax_f)
        style = {"color": f"C{i}", "linewidth": 0.6 if paper else 1.2,
                 "zorder": 1 if paper else 2}  # fmt: skip
        axes[0].semilogy(trace.time, np.maximum(trace.tangential_mm, 1e-5), label=text, **style)
        axes[1].plot(trace.time, trace.force_error_n, **style)
    ax_t.set_title(
        f"{result.env_id}, unknown {result.payload_kg:g} kg payload (legend: last-quarter RMS)",
        fontsize=10,
    )
    ax_tl.set_title("adaptive_paper on a longer episode", fontsize=10)
    for ax in (ax_t, ax_tl):
        ax.set_ylabel("tangential error (mm)")
        ax.legend(fontsize=7)
    for ax in (ax_f, ax_fl):
        ax.set_ylabel("f − f_d (N)")
        ax.set_xlabel("t (s)")
        ax.set_ylim(-3, 3)
    return _save(fig, path)


def one_mode_factor(
    frequencies: np.ndarray, a: float, b: float, phi: float, time_step: float
) -> np.ndarray:
    """|1 − φ G_v(e^{jωΔt})|: the per-trial factor of eq. (46) on one sampled mode.

    One mode of unit inertia in the S-metric (H = S, so A, B₁, Φ are a, b, φ), integrated as
    the simulator does (semi-implicit Euler: v_{t+1} = v_t + Δt(w_t − a x_t − b v_t),
    x_{t+1} = x_t + Δt v_{t+1}) with the feedforward w_t applied at tick t and the velocity
    v_t measured at tick t, as :class:`~ortho_gym.baselines.ilc_paper.PaperLearningController`
    does. Then G_v(z) = Δt / ((z − 1) + bΔt + aΔt² z/(z − 1)): relative degree one (v_t does
    not depend on w_t), and above the loop's bandwidth |1 − φG_v| ≈ 1 + φΔt/2 > 1.
    """
    z = np.exp(1j * 2.0 * np.pi * np.asarray(frequencies) * time_step)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = time_step / ((z - 1.0) + b * time_step + a * time_step**2 * z / (z - 1.0))
    return np.abs(1.0 - phi * g)


def plot_ilc(
    result: LearningFigures,
    path: Path,
    *,
    prediction: tuple[float, float, float, float] | None = None,
    max_frequency: float = 500.0,
) -> Path:
    """Learning curve, spectrogram of the torque updates over trials, and band growth."""
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 4.2), layout="constrained")
    ax_c, ax_s, ax_g = fig.subplots(1, 3)
    k = np.arange(len(result.rms_tangential_mm))
    ax_c.semilogy(k, result.rms_tangential_mm, "o-", markersize=3, label="RMS e_t (mm)")
    ax_c.semilogy(k, result.rms_force_n, "s-", markersize=3, label="RMS Δf_tip (N)")
    ax_c.semilogy(k, result.rms_velocity, "^-", markersize=3, label="RMS ‖QΔq̇‖ (rad/s)")
    failed = [i for i, f in enumerate(result.failures) if f]
    if failed:
        ax_c.axvline(failed[0], color="k", linestyle=":", label=f"{result.failures[failed[0]]}")
    ax_c.set_xlabel("trial k")
    ax_c.set_title(f"{result.env_id}\nilc_paper {result.params}", fontsize=9)
    ax_c.legend(fontsize=7)
    mask = (result.frequencies > 0) & (result.frequencies <= max_frequency)
    spectra = result.update_spectra[:, mask]
    image = ax_s.pcolormesh(
        result.frequencies[mask],
        np.arange(spectra.shape[0]),
        np.maximum(spectra, 1e-9),
        norm=LogNorm(vmin=max(spectra.max() * 1e-6, 1e-9), vmax=spectra.max()),
        shading="auto",
    )
    fig.colorbar(image, ax=ax_s, label="|FFT of Δu_k| (N·m)")
    ax_s.set_xscale("log")
    ax_s.set_xlabel("frequency (Hz)")
    ax_s.set_ylabel("trial k")
    ax_s.set_title("spectrum of the torque update −ΦQΔq̇_k")
    failed_at = failed[0] if failed else len(result.failures)
    n = min(spectra.shape[0], failed_at)  # updates of whole trials only
    for j, (k0, k1) in enumerate(((0, n // 3), (n // 3, 2 * n // 3), (2 * n // 3, n - 1))):
        if k1 <= k0:
            continue
        ratio = (spectra[k1] / np.maximum(spectra[k0], 1e-300)) ** (1.0 / (k1 - k0))
        smooth = np.convolve(ratio, np.ones(9) / 9, mode="same")
        ax_g.semilogx(result.frequencies[mask], smooth, color=f"C{j}",
                      label=f"trials {k0} → {k1}")  # fmt: skip
    if prediction is not None:
        predicted = one_mode_factor(result.frequencies[mask], *prediction)
        ax_g.semilogx(result.frequencies[mask], predicted, "k--", linewidth=1,
                      label="one sampled mode, H = S")  # fmt: skip
    ax_g.axhline(1.0, color="k", linewidth=1)
    ax_g.set_ylim(0.5, 1.6)
    ax_g.set_xlabel("frequency (Hz)")
    ax_g.set_ylabel("per-trial factor of |Δu_k(f)|")
    ax_g.set_title("> 1: grows from trial to trial")
    ax_g.legend(fontsize=7)
    return _save(fig, path)


def plot_ablation(results: Mapping[str, LearningFigures], path: Path) -> Path:
    """RMS ‖QΔq̇_k‖ and RMS Δf_k per trial with only one of eqs. (46), (47) learning."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 3.8), layout="constrained")
    ax_v, ax_f = fig.subplots(1, 2)
    for i, (label, r) in enumerate(results.items()):
        force = r.force_signal
        k = np.arange(len(r.rms_velocity))
        ax_v.semilogy(k, r.rms_velocity, "o-", color=f"C{i}", markersize=2, label=label)
        ax_f.semilogy(k, force, "o-", color=f"C{i}", markersize=2, label=label)
    ax_v.set_title("signal of eq. (46): RMS ‖Q(q_k)Δq̇_k‖ (rad/s)", fontsize=10)
    ax_f.set_title("signal of eq. (47): RMS Δf_k, joint space (N·m)", fontsize=10)
    for ax in (ax_v, ax_f):
        ax.set_xlabel("trial k")
        ax.legend(fontsize=8)
    return _save(fig, path)


# ---------------------------------------------------------------------------- main

#: Gains of the learning runs (the registry default φ = 180 learns about 2× slower).
ILC_RUNS: dict[str, tuple[int, dict[str, object]]] = {
    PLANAR: (100, {"phi": 360.0}),
    SPHERE: (110, {"phi": 360.0}),
}


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/figures", help="directory of the PNGs")
    parser.add_argument("--only", choices=("hybrid", "adaptive", "ilc", "ablation", "passivity"),
                        action="append", help="run only these experiments")  # fmt: skip
    args = parser.parse_args(argv)
    out = Path(args.out)
    only = set(args.only or ("hybrid", "adaptive", "ilc", "ablation", "passivity"))
    if "hybrid" in only:
        results = [hybrid_convergence(PLANAR), hybrid_convergence(SPHERE, duration=20.0)]
        for r in results:
            print(
                f"{r.env_id}: V rate hybrid_paper {r.rate:.3f} 1/s (fit {r.window[0]:g}–"
                f"{r.window[1]:g} s), hybrid {r.extended_rate:.1f} 1/s; bound "
                f"2λmin(B0)/λmax(H) {r.bound:.3f}, tangent {r.tangent_bound:.3f} 1/s; "
                f"e_t start {r.paper.tangential_mm[0]:.3f} mm, end paper "
                f"{r.paper.tangential_mm[-1]:.4f} mm, extended "
                f"{r.extended.tangential_mm[-1]:.4f} mm; failures "
                f"{r.paper.metrics['failure']}, {r.extended.metrics['failure']}"
            )
        print(plot_hybrid(results, out / "paper_hybrid_convergence.png"))
    if "adaptive" in only:
        payload = adaptive_payload()
        for label, trace in payload.traces.items():
            rms_t, rms_f = trace.last_quarter()
            print(
                f"{label}: last quarter {rms_t:.4f} mm, {rms_f:.4f} N; failure "
                f"{trace.metrics['failure']}; contact ratio {trace.metrics['contact_ratio']:.3f}; "
                f"force-error peak over 2-8 s at {dominant_frequency(trace, (2.0, 8.0)):.1f} Hz"
            )
        long = payload.traces[payload.long_runs[0]]
        print(f"force-error envelope of the long run decays at "
              f"{envelope_rate(long, (5.0, 16.0), width=0.5):.3f} 1/s over 5-16 s")  # fmt: skip
        print(plot_adaptive(payload, out / "paper_adaptive_payload.png"))
    if "ilc" in only:
        for env_id, (n_trials, params) in ILC_RUNS.items():
            r = ilc_trials(env_id, n_trials, params)
            best = int(np.argmin(r.rms_tangential_mm))
            failed = next((i for i, f in enumerate(r.failures) if f), None)
            print(
                f"{env_id} {params}: trial 0 {r.rms_tangential_mm[0]:.3f} mm "
                f"{r.rms_force_n[0]:.3f} N; best trial {best} {r.rms_tangential_mm[best]:.4f} mm "
                f"{r.rms_force_n[best]:.4f} N; last {r.rms_tangential_mm[-1]:.4f} mm "
                f"{r.rms_force_n[-1]:.4f} N; first failure {failed} "
                f"({r.failures[failed] if failed is not None else None})"
            )
            bands = ((0.0, 1.0), (1.0, 5.0), (5.0, 20.0), (20.0, 100.0), (100.0, 500.0))
            n = min(len(r.update_spectra), failed if failed is not None else len(r.failures))
            for span in ((0, n // 3), (n // 3, 2 * n // 3), (2 * n // 3, n - 1)):
                growth = band_growth(r, span, bands)
                print(f"  band growth per trial {span}: "
                      + ", ".join(f"{lo:g}-{hi:g} Hz {g:.3f}"
                                  for (lo, hi), g in zip(bands, growth, strict=True)))  # fmt: skip
            peak = r.frequencies[1:][np.argmax(r.update_spectra[-1, 1:])]
            print(f"  spectrum peak of the last update: {peak:.2f} Hz")
            name = "planar" if env_id == PLANAR else "sphere"
            a, b1, phi = (float(params.get(key, default)) for key, default in
                          (("a", 3600.0), ("b1", 180.0), ("phi", 180.0)))  # fmt: skip
            factor = one_mode_factor(r.frequencies, a, b1, phi, 1e-3)
            print(f"  one-mode factor: max {np.nanmax(factor):.3f} at "
                  f"{r.frequencies[np.nanargmax(factor)]:.1f} Hz, > 1 above "
                  f"{r.frequencies[np.argmax(factor > 1.0)]:.2f} Hz")  # fmt: skip
            print(plot_ilc(r, out / f"paper_ilc_{name}.png", prediction=(a, b1, phi, 1e-3)))
    if "ablation" in only:
        runs = {
            "both (φ = 360, ψ = 0.5)": {"phi": 360.0},
            "torque only (ψ = 0)": {"phi": 360.0, "psi": 0.0},
            "force only (φ = 0)": {"phi": 0.0},
        }
        results = {label: ilc_trials(PLANAR, 90, params) for label, params in runs.items()}
        for label, r in results.items():
            v, f = r.rms_velocity, r.force_signal
            kv, kf = int(np.argmin(v)), int(np.argmin(f))
            print(
                f"{PLANAR} {label}: min RMS ‖QΔq̇‖ {v[kv]:.3g} rad/s at trial {kv}, then "
                f"{v[-1]:.3g} at {len(v) - 1}; min RMS Δf {f[kf]:.3g} N·m at trial {kf}, then "
                f"{f[-1]:.3g}; e_t min {np.min(r.rms_tangential_mm):.4f} mm; first failure "
                f"{next((i for i, x in enumerate(r.failures) if x), None)}"
            )
        print(plot_ablation(results, out / "paper_ilc_ablation.png"))
    if "passivity" in only:
        for env_id, (_, params) in ILC_RUNS.items():
            p = passivity_condition(env_id, params)
            print(
                f"{env_id}: ‖K‖ {p.stiffness:.3g} N·m/rad, ‖N‖ {p.normal_rate:.3g} 1/s, "
                f"ρ0 {p.rho0:.3g}, γ0 {p.gamma0:.3g} N·m/rad; λ(A) ∈ [{p.a_min:.3g}, "
                f"{p.a_max:.3g}], λmin(B) {p.b_min:.3g}; λ* {p.required_lambda:.3g} 1/s, "
                f"e^(−λ*T) = e^(−{p.required_lambda * p.duration:.3g}) over T = {p.duration:g} s"
            )


if __name__ == "__main__":
    main()
