"""The paper's claims for the modified hybrid computed-torque controller, eqs. (16)-(22), (31).

From an initial error inside Theorem 1's basin, V(s, ΔF) of eq. (19) decays exponentially at a
rate at least close to the design rate c = 2 min(λ, γ), the tangential tracking error and the
force error go to (numerically) zero, and the conventional computed-torque law of eq. (31)
does not converge from the same initial error.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the ids)
from ortho_gym.baselines import HybridConfig

CLAIM_IDS = ("OrthoGym/PlanarCircle-v2", "OrthoGym/PolishSphere-v2")

#: Measured (seed 1, 3 s): V(3 s)/V(0), max e_t(t > 2 s)/e_t(0), RMS Δf(t > 2 s) (N),
#: max |ΔF|(t > 2 s) (N·s). The limits below are 3× these.
MEASURED = {
    "OrthoGym/PlanarCircle-v2": (6.0e-9, 0.0033, 0.00060, 1.19e-5),
    "OrthoGym/PolishSphere-v2": (4.3e-8, 0.0032, 0.00054, 1.60e-4),
}


def _trace(env_id: str, controller: str, duration: float) -> dict[str, np.ndarray]:
    """Run one episode at a policy rate of 1 kHz (one record per physics tick)."""
    env = gym.make(
        env_id,
        controller=controller,
        duration=duration,
        initial_joint_noise=0.02,
        policy_rate=1000.0,
        randomize=True,
    )
    try:
        env.reset(seed=1)
        rows: dict[str, list[float]] = {"t": [], "V": [], "e_t": [], "df": [], "dF": []}
        done = False
        info: dict = {}
        while not done:
            _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            done = terminated or truncated
            rows["t"].append(info["time"])
            rows["V"].append(info.get("lyapunov", np.nan))
            rows["e_t"].append(info["tangential_error_mm"])
            rows["df"].append(info["force_error_N"])
            rows["dF"].append(info.get("delta_impulse", np.nan))
        out = {k: np.asarray(v) for k, v in rows.items()}
        out["failure"] = np.array(info["metrics"]["failure"] or "")
        return out
    finally:
        env.close()


def fitted_decay_rate(t: np.ndarray, v: np.ndarray, floor_factor: float = 1e3) -> float:
    """Least-squares rate c of V ≈ V₀ e^(−ct), from t = 10 ms until V first comes within
    ``floor_factor`` of its floor (the median of V over the second half of the run: tracking
    noise of the moving task, discretisation, contact compliance)."""
    floor = float(np.median(v[t > t[-1] / 2]))
    end = int(np.argmax(v < floor_factor * floor))
    start = int(np.argmax(t >= 0.01))
    assert end > start + 20, "V reached its floor too soon to fit a rate"
    slope, _ = np.polyfit(t[start:end], np.log(v[start:end]), 1)
    return -float(slope)


@pytest.mark.parametrize("env_id", CLAIM_IDS)
def test_lyapunov_function_decays_exponentially_and_errors_vanish(env_id: str) -> None:
    trace = _trace(env_id, "hybrid", duration=3.0)
    assert str(trace["failure"]) == ""
    design = HybridConfig().design_rate
    rate = fitted_decay_rate(trace["t"], trace["V"])
    # The continuous-time bound is dV/dt ≤ −cV with c ≥ 2 min(λ, γ); allow for discretisation
    # and the compliant contact.
    # Measured 43.0 1/s (PlanarCircle) and 41.0 1/s (PolishSphere) for a design 40 1/s.
    assert rate >= 0.8 * design, f"fitted rate {rate:.1f} 1/s against design {design:.1f} 1/s"
    v_ratio, e_ratio, df_rms, dF_max = MEASURED[env_id]
    assert trace["V"][-1] < 3 * v_ratio * trace["V"][0]
    # Δq → 0 (tangentially: the normal part is the contact's static penetration f/k)
    # and Δf, ΔF → 0.
    e_t, df = trace["e_t"], trace["df"]
    assert e_t[0] > 2.0  # mm: the initial error is real (measured 10.9 mm and 11.9 mm)
    late = trace["t"] > 2.0
    assert np.max(e_t[late]) < 3 * e_ratio * e_t[0]
    assert np.sqrt(np.mean(df[late] ** 2)) < 3 * df_rms
    assert np.max(np.abs(trace["dF"][late])) < 3 * dF_max


@pytest.mark.parametrize("env_id", CLAIM_IDS)
def test_conventional_computed_torque_does_not_converge(env_id: str) -> None:
    trace = _trace(env_id, "feedforward", duration=3.0)
    e_t = trace["e_t"]
    diverged = str(trace["failure"]) != ""
    assert diverged or np.mean(e_t[-200:]) > 0.5 * e_t[0], (
        "eq. (31) has no feedback: its error must not converge"
    )
