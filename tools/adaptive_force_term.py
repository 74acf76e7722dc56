"""Figures of docs/adaptive.md, "Within one episode: the composite force term".

Prints, for the extended ``adaptive`` with the composite force-error term off (r = 0, the
default) and on (r = 300 1/s):

1. PolishSphere-v0 (8 s), last-quarter RMS tangential and force errors as ratios of
   ``hybrid`` on the exact model, for a 1.5 kg and a 3 kg payload and link inertias ×1.3;
2. the same ratios over consecutive episodes with ``keep_estimate=True``;
3. every registered id with its default episode, nominal plant, 1.5 kg payload, inertias ×1.3.

    .venv/bin/python tools/adaptive_force_term.py        # about 2 minutes
"""

from __future__ import annotations

import gymnasium as gym

import ortho_gym  # noqa: F401  (registers the ids)
from ortho_gym.validation import SPHERE, episode, last_quarter_rms, run_episode

RATES = (0.0, 300.0)
MISMATCHES = ({"payload_mass": 1.5}, {"payload_mass": 3.0}, {"inertia_scale": 1.3})


def _label(metrics: dict[str, object]) -> str:
    return "" if metrics["failure"] is None else f" ({metrics['failure']})"


def main(episodes: int = 4) -> None:
    base_t, base_f = last_quarter_rms(episode(SPHERE, "hybrid", randomize=False))
    print(f"hybrid, exact model, PolishSphere-v0 8 s: {base_t:.4f} mm, {base_f:.5f} N")
    print("\n| r (1/s) | mismatch | episode 1, 2, ... (e_t ratio / Δf ratio) |")
    print("|---|---|---|")
    for rate in RATES:
        for mismatch in MISMATCHES:
            params = {"force_adaptation_rate": rate, "keep_estimate": True}
            env = gym.make(
                SPHERE,
                controller="adaptive",
                randomize=False,
                controller_params=params,
                **mismatch,
            )
            cells = []
            for _ in range(episodes):
                trace = run_episode(env, seed=1)
                t, f = last_quarter_rms(trace)
                cells.append(f"{t / base_t:.2f} / {f / base_f:.2f}{_label(trace.metrics)}")
            env.close()
            print(f"| {rate:g} | {mismatch} | {', '.join(cells)} |")
    print("\n| id | plant | r = 0: e_t mm / Δf N | r = 300: e_t mm / Δf N |")
    print("|---|---|---|---|")
    ids = [i for i in gym.registry if i.startswith("OrthoGym/")]
    for env_id in ids:
        for mismatch in ({}, {"payload_mass": 1.5}, {"inertia_scale": 1.3}):
            cells = []
            for rate in RATES:
                trace = episode(
                    env_id,
                    "adaptive",
                    controller_params={"force_adaptation_rate": rate},
                    **mismatch,
                )
                t, f = last_quarter_rms(trace)
                cells.append(f"{t:.4f} / {f:.5f}{_label(trace.metrics)}")
            print(f"| {env_id} | {mismatch or 'nominal'} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()
