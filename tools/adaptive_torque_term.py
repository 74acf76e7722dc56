"""The (a)–(e) grid of the composite *torque* prediction-error term of ``adaptive``.

For the default law (r_τ = 300 1/s since v1) and each setting in ``SETTINGS`` it prints, first
episode from Θ̂ = Θ₀, last-quarter RMS tangential (mm) and force (N) errors:

(a) PolishSphere-v2 (8 s, ``randomize=False``), payload 1.5 kg, as ratios to ``hybrid`` on
    the exact model (target ≤ 2 in both);
(b) the same with a 3 kg payload (target: no failure);
(c) every registered id × {nominal, payload 1.5 kg, inertias ×1.3} (target: no worse than
    the default law by more than 25 %, no new failure);
(d) PolishSphere-v2 under the named scenarios that break an assumption of WΘ = τ_f;
(e) a residual torque on the exact plant (PolishSphere-v2, 8 s, ``randomize=False``): the
    constant action 0.1 (r = 0.1 τ_scale, ‖r‖ = 2.30 N·m) and the 2 Hz one 0.1 sin(2π·2t),
    for the default law, r_τ = 0 and the composite term alone (ρ = 0: eq. (39)'s Yᵀs term
    off, which adapts Θ̂ to a residual as to any torque error, with or without the
    composite term): the last-quarter RMS prediction error ‖e‖ (N·m), the
    estimate's move from the zero-action episode's at the end (in typical magnitudes, and of
    the last link's mass, kg) and the pass-through of the 2 Hz residual: the mean over the
    joints of ⟨Δτ_i, r_i⟩/⟨r_i, r_i⟩ over the last quarter, Δτ the applied torque's change
    from the zero-action episode's (1: the law leaves the residual alone, 0: it cancels it).

    PYTHONPATH=. .venv/bin/python tools/adaptive_torque_term.py      # about 6 minutes
    PYTHONPATH=. .venv/bin/python tools/adaptive_torque_term.py residual   # (e) only, 30 s
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

import ortho_gym  # noqa: F401  (registers the ids)
from ortho_gym.validation import SPHERE, episode, last_quarter_rms

#: controller_params of the compared settings; the first is the default law.
SETTINGS: tuple[dict[str, Any], ...] = (
    {},
    {"torque_adaptation_rate": 300.0, "torque_filter_rate": 30.0},
    {"torque_adaptation_rate": 1000.0, "torque_filter_rate": 30.0},
)
PLANTS: tuple[dict[str, float], ...] = ({}, {"payload_mass": 1.5}, {"inertia_scale": 1.3})


def _cell(env_id: str, params: dict[str, Any], **kwargs: Any) -> tuple[float, float, str]:
    trace = episode(env_id, "adaptive", controller_params=params, **kwargs)
    t, f = last_quarter_rms(trace)
    failure = trace.metrics["failure"]
    return t, f, "" if failure is None else f" ({failure})"


def main() -> None:
    base_t, base_f = last_quarter_rms(episode(SPHERE, "hybrid", randomize=False))
    print(f"hybrid, exact model, PolishSphere-v2 8 s: {base_t:.4f} mm, {base_f:.5f} N")
    print("\n(a), (b): PolishSphere-v2, ratios to hybrid exact (e_t / Δf)\n")
    print("| setting | payload 1.5 kg | payload 3 kg |")
    print("|---|---|---|")
    for params in SETTINGS:
        cells = []
        for mass in (1.5, 3.0):
            t, f, label = _cell(SPHERE, params, randomize=False, payload_mass=mass)
            cells.append(f"{t / base_t:.2f} / {f / base_f:.2f}{label}")
        print(f"| {params or 'default (r_τ = 300)'} | {cells[0]} | {cells[1]} |")
    print("\n(c): every id, default episode, e_t mm / Δf N (ratio to the default in force)\n")
    head = " | ".join(str(p or "default (r_τ = 300)") for p in SETTINGS)
    print(f"| id | plant | {head} |")
    print("|---" * (2 + len(SETTINGS)) + "|")
    for env_id in [i for i in gym.registry if i.startswith("OrthoGym/")]:
        for plant in PLANTS:
            cells = []
            ref_f = None
            for params in SETTINGS:
                t, f, label = _cell(env_id, params, **plant)
                ratio = "" if ref_f is None else f" ({f / ref_f:.2f}×)"
                ref_f = f if ref_f is None else ref_f
                cells.append(f"{t:.4f} / {f:.5f}{ratio}{label}")
            print(f"| {env_id} | {plant or 'nominal'} | {' | '.join(cells)} |", flush=True)
    print("\nReference: hybrid on the exact model (nominal plant), e_t mm / Δf N\n")
    for env_id in [i for i in gym.registry if i.startswith("OrthoGym/")]:
        trace = episode(env_id, "hybrid")
        t, f = last_quarter_rms(trace)
        print(f"| {env_id} | {t:.4f} / {f:.5f} |", flush=True)
    scenarios()


#: Named scenarios of the suite whose plant breaks an assumption of the prediction WΘ = τ_f.
SCENARIOS = (
    "coulomb_friction",
    "surface_pose_error",
    "sensor_noise",
    "actuation_delay",
    "torque_limits",
)


def scenarios() -> None:
    """(d) PolishSphere-v2 (8 s, ``randomize=False``) under the named scenarios, with and
    without the 1.5 kg payload: e_t mm / Δf N for every setting."""
    print("\n(d): PolishSphere-v2 under the named scenarios, e_t mm / Δf N\n")
    head = " | ".join(str(p or "default (r_τ = 300)") for p in SETTINGS)
    print(f"| scenario | payload | {head} |")
    print("|---" * (2 + len(SETTINGS)) + "|")
    for name in SCENARIOS:
        for mass in (None, 1.5):
            cells = []
            for params in SETTINGS:
                t, f, label = _cell(
                    SPHERE, params, randomize=False, scenario=name, payload_mass=mass
                )
                cells.append(f"{t:.4f} / {f:.5f}{label}")
            print(f"| {name} | {mass or 0} kg | {' | '.join(cells)} |", flush=True)


#: (e): the episode, the residual's action amplitude and frequency (Hz) of the periodic one.
RESIDUAL_DURATION, RESIDUAL_ACTION, RESIDUAL_FREQUENCY = 8.0, 0.1, 2.0
#: (e): the default law, r_τ = 0 (the v0 law), the composite term alone (ρ = 0).
RESIDUAL_SETTINGS: tuple[dict[str, Any], ...] = (
    {},
    {"torque_adaptation_rate": 0.0},
    {"adaptation_rate": 0.0},
)


@dataclass(frozen=True)
class ResidualRun:
    """Per policy step of one (e) episode: time (s), ‖e‖ (N·m), the applied torque and the
    residual (N·m, (steps, n)); the final Θ̂ and θ_c (11 n,); the failure (None: none)."""

    time: np.ndarray
    error: np.ndarray
    torque: np.ndarray
    residual: np.ndarray
    estimate: np.ndarray
    scale: np.ndarray
    failure: str | None


def residual_run(action: Callable[[float], float], params: dict[str, Any]) -> ResidualRun:
    """One ``adaptive`` episode on PolishSphere-v2's exact plant, every joint's action
    ``action(t)`` (t the time of the step's first tick, s)."""
    env = gym.make(
        SPHERE, controller="adaptive", controller_params=params, randomize=False,
        duration=RESIDUAL_DURATION,
    )  # fmt: skip
    inner = env.unwrapped
    rows: list[tuple[float, float, np.ndarray, np.ndarray]] = []
    try:
        env.reset(seed=1)
        info: dict[str, Any] = {}
        done = False
        while not done:
            a = np.full(inner.n_joints, action(inner._tick * inner._dt), dtype=np.float32)
            _, _, terminated, truncated, info = env.step(a)
            error = info.get("torque_prediction_error", math.nan)
            rows.append((info["time"], error, inner.last_torque, inner.last_residual_torque))
            done = terminated or truncated
        controller = inner.controller
        estimate, scale = controller.parameter_estimate(), np.array(controller._scale)
    finally:
        env.close()
    return ResidualRun(
        np.array([r[0] for r in rows]), np.array([r[1] for r in rows]),
        np.array([r[2] for r in rows]), np.array([r[3] for r in rows]), estimate, scale,
        info["metrics"]["failure"],
    )  # fmt: skip


def _late(run: ResidualRun) -> np.ndarray:
    """The last quarter of an episode's steps."""
    return run.time >= 0.75 * run.time[-1]


def pass_through(run: ResidualRun, zero: ResidualRun) -> float:
    """Mean over the joints of ⟨Δτ_i, r_i⟩/⟨r_i, r_i⟩ over the last quarter (Δτ = τ − τ_zero)."""
    late = _late(run)
    change = (run.torque - zero.torque[: len(run.torque)])[late]
    residual = run.residual[late]
    gains = [
        float(change[:, i] @ residual[:, i] / (residual[:, i] @ residual[:, i]))
        for i in range(residual.shape[1])
    ]
    return float(np.mean(gains))


def residual_cells(run: ResidualRun, zero: ResidualRun) -> str:
    """RMS ‖e‖ (N·m; — when the term is off) / the estimate's move (typical magnitudes) /
    Δm̂ of the last link (kg)."""
    late = run.error[_late(run)]
    error = f"{float(np.sqrt(np.mean(late**2))):.4g}" if np.isfinite(late).all() else "—"
    move = (run.estimate - zero.estimate) / run.scale
    n = run.torque.shape[1]
    mass = float(run.estimate[10 * (n - 1)] - zero.estimate[10 * (n - 1)])
    label = "" if run.failure is None else f" ({run.failure})"
    return f"{error} / {float(np.sqrt(move @ move)):.4g} / {mass:+.4g}{label}"


def residuals() -> None:
    """(e): a constant and a 2 Hz residual on PolishSphere-v2's exact plant."""
    print("\n(e): PolishSphere-v2 exact plant, 8 s, residual r = a ⊙ τ_scale")
    print("RMS ‖e‖ N·m (last quarter) / ‖Θ̂ − Θ̂_zero‖ in θ_c / Δm̂_7 kg; pass-through\n")
    print("| setting | a = 0 | a = 0.1 | a = 0.1 sin(2π·2t) | pass-through (2 Hz) |")
    print("|---|---|---|---|---|")
    amplitude, omega = RESIDUAL_ACTION, 2.0 * math.pi * RESIDUAL_FREQUENCY
    for params in RESIDUAL_SETTINGS:
        zero = residual_run(lambda t: 0.0, params)
        constant = residual_run(lambda t: amplitude, params)
        periodic = residual_run(lambda t: amplitude * math.sin(omega * t), params)
        cells = [residual_cells(r, zero) for r in (zero, constant, periodic)]
        print(
            f"| {params or 'default (r_τ = 300)'} | {' | '.join(cells)} | "
            f"{pass_through(periodic, zero):+.4f} |",
            flush=True,
        )


if __name__ == "__main__":
    if sys.argv[1:] == ["residual"]:
        residuals()
    else:
        main()
        residuals()
