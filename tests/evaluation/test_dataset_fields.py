"""Every field of an episode dataset and its rate, against its definition.

The datasets are made by ``run_evaluation`` (what ``evaluate --save-traces all`` runs) at
both rates, on a plant whose force sensor has a bias b and nothing else (no noise, filter,
sampling or delay), so the sensor's reading is f + b at every tick:

* the tick-rate dataset has one row per physics tick k = 1 … N (time k·Δt), measured − true
  = b at every tick, and the reference, errors and contact flag of tick k;
* the step-rate dataset has the reset then one row per policy step, and row s ≥ 1 is the
  tick-rate row of the step's last tick, s·(ticks per step), field by field.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from ortho_gym.envs.contact_env import CONTACT_THRESHOLD
from ortho_gym.evaluation import (
    DATASET_KEYS,
    EpisodeData,
    EvaluationConfig,
    RunOptions,
    contact_env,
    load_traces,
    run_evaluation,
)

ENV = "OrthoGym/PlanarCircle-v2"
SEED = 3
BIAS = 0.75  # N
DURATION = 0.3  # s
ENV_KWARGS = {"duration": DURATION, "force_bias": BIAS}
FIELDS = frozenset({*DATASET_KEYS, "base_torque"})


def dataset(out: Path, rate: str) -> EpisodeData:
    config = EvaluationConfig(
        env_ids=(ENV,), controllers=("hybrid",), episodes=1, seed=SEED, env_kwargs=ENV_KWARGS
    )
    options = RunOptions(
        out_dir=out, plots=False, progress=False, save_traces="all", trace_rate=rate
    )
    assert run_evaluation(config, options).errors == ()
    (data,) = load_traces(out)
    return data


@pytest.fixture(scope="module")
def datasets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, EpisodeData]:
    return {rate: dataset(tmp_path_factory.mktemp(rate), rate) for rate in ("tick", "step")}


@pytest.fixture(scope="module")
def timing() -> tuple[float, int, int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(Δt s, ticks per step, policy steps, and the episode's reference: position, normal,
    force, q and q̇ of every tick from the reset), from the env of the same seed."""
    env = gym.make(ENV, controller="hybrid", **ENV_KWARGS)
    try:
        env.reset(seed=SEED)
        inner = contact_env(env)
        ref = inner.reference
        dt, per_step = inner.setup.world.time_step, inner.setup.ticks_per_step
        steps = (ref.n_ticks - 1) // per_step
        return dt, per_step, steps, ref.position, ref.normal, ref.force, ref.q, ref.dq
    finally:
        env.close()


def test_every_field_is_there_with_its_shape(datasets, timing) -> None:
    _, per_step, steps, *_ = timing
    n = 2  # PlanarCircle's joints
    for rate, rows in (("tick", steps * per_step), ("step", steps + 1)):
        arrays = datasets[rate].arrays
        assert set(arrays) == FIELDS, rate
        for name, values in arrays.items():
            width = {"tip": (3,), "tip_desired": (3,)}.get(name, (n,))
            scalar = name in ("time", "in_contact") or name.endswith(("_N", "_mm"))
            assert values.shape == (rows, *(() if scalar else width)), (rate, name)
            assert np.isfinite(values).all(), (rate, name)


def test_the_rates(datasets, timing) -> None:
    dt, per_step, steps, *_ = timing
    tick, step = datasets["tick"].arrays["time"], datasets["step"].arrays["time"]
    np.testing.assert_allclose(tick, np.arange(1, steps * per_step + 1) * dt, rtol=0, atol=1e-12)
    np.testing.assert_allclose(step, np.arange(steps + 1) * per_step * dt, rtol=0, atol=1e-12)
    assert tick[-1] == pytest.approx(DURATION) == step[-1]


def test_measured_minus_true_is_the_sensor_bias_at_every_tick(datasets) -> None:
    arrays = datasets["tick"].arrays
    measured, true = arrays["force_measured_N"], arrays["force_true_N"]
    np.testing.assert_allclose(measured - true, BIAS, rtol=0, atol=1e-12)
    contact = arrays["in_contact"]
    assert contact.min() == 0.0 and contact.max() == 1.0  # in contact and out of it
    assert true[contact == 0.0].max() <= CONTACT_THRESHOLD < true[contact == 1.0].min()


def test_the_tick_rows_follow_the_reference_of_their_tick(datasets, timing) -> None:
    """Tick k's desired tip, force, q_d, q̇_d are the reference's at k; the errors are the
    parts of e = x − x_d along the surface normal n_k (normal_offset = 10³ e·n) and across
    it (tangential_error = 10³ ‖e − (e·n) n‖), in mm."""
    _, per_step, steps, position, normal, force, q, dq = timing
    arrays = datasets["tick"].arrays
    k = slice(1, steps * per_step + 1)
    for name, reference in (
        ("tip_desired", position),
        ("force_desired_N", force),
        ("q_desired", q),
        ("dq_desired", dq),
    ):
        np.testing.assert_array_equal(arrays[name], reference[k], err_msg=name)
    e = arrays["tip"] - arrays["tip_desired"]
    along = np.sum(e * normal[k], axis=1)
    across = np.linalg.norm(e - along[:, None] * normal[k], axis=1)
    np.testing.assert_allclose(arrays["normal_offset_mm"], 1e3 * along, rtol=0, atol=1e-9)
    np.testing.assert_allclose(arrays["tangential_error_mm"], 1e3 * across, rtol=0, atol=1e-9)


def test_torques_of_the_zero_residual(datasets) -> None:
    for rate, data in datasets.items():
        arrays = data.arrays
        np.testing.assert_array_equal(arrays["residual_torque"], 0.0, err_msg=rate)
        np.testing.assert_array_equal(arrays["base_torque"], arrays["torque"], err_msg=rate)
        assert np.abs(arrays["torque"]).max() > 0.0, rate


def test_the_step_rows_are_the_tick_rows_of_each_steps_last_tick(datasets, timing) -> None:
    _, per_step, *_ = timing
    tick, step = datasets["tick"].arrays, datasets["step"].arrays
    for name in sorted(FIELDS):
        np.testing.assert_array_equal(step[name][1:], tick[name][per_step - 1 :: per_step], name)
    assert datasets["tick"].metrics == datasets["step"].metrics  # the same episode
    assert datasets["tick"].plant == datasets["step"].plant == {"force_bias": BIAS}
