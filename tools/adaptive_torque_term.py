"""The (a)(b)(c) grid of the composite *torque* prediction-error term of ``adaptive``.

For the default law (r_τ = 0) and each setting in ``SETTINGS`` it prints, first episode from
Θ̂ = Θ₀, last-quarter RMS tangential (mm) and force (N) errors:

(a) PolishSphere-v1 (8 s, ``randomize=False``), payload 1.5 kg, as ratios to ``hybrid`` on
    the exact model (target ≤ 2 in both);
(b) the same with a 3 kg payload (target: no failure);
(c) every registered id × {nominal, payload 1.5 kg, inertias ×1.3} (target: no worse than
    r_τ = 0 by more than 25 %, no new failure).

    PYTHONPATH=. .venv/bin/python tools/adaptive_torque_term.py      # about 6 minutes
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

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
    print(f"hybrid, exact model, PolishSphere-v1 8 s: {base_t:.4f} mm, {base_f:.5f} N")
    print("\n(a), (b): PolishSphere-v1, ratios to hybrid exact (e_t / Δf)\n")
    print("| setting | payload 1.5 kg | payload 3 kg |")
    print("|---|---|---|")
    for params in SETTINGS:
        cells = []
        for mass in (1.5, 3.0):
            t, f, label = _cell(SPHERE, params, randomize=False, payload_mass=mass)
            cells.append(f"{t / base_t:.2f} / {f / base_f:.2f}{label}")
        print(f"| {params or 'default (r_τ = 0)'} | {cells[0]} | {cells[1]} |")
    print("\n(c): every id, default episode, e_t mm / Δf N (ratio to r_τ = 0 in force)\n")
    head = " | ".join(str(p or "r_τ = 0") for p in SETTINGS)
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
    """(d) PolishSphere-v1 (8 s, ``randomize=False``) under the named scenarios, with and
    without the 1.5 kg payload: e_t mm / Δf N for every setting."""
    print("\n(d): PolishSphere-v1 under the named scenarios, e_t mm / Δf N\n")
    head = " | ".join(str(p or "r_τ = 0") for p in SETTINGS)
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


if __name__ == "__main__":
    main()
