"""``evaluate --save-traces all``: every episode's trajectory in HDF5, round-tripped, resumable."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from ortho_gym.cli import main
from ortho_gym.evaluation import DATASET_KEYS, contact_env, load_traces, run_episode
from ortho_gym.evaluation.datasets import (
    EpisodeData,
    dataset_path,
    episode_data,
    read_dataset,
    write_dataset,
)

ENV = "OrthoGym/PlanarCircle-v2"
ARGS = ["evaluate", "--env", ENV, "--controllers", "hybrid", "--no-plots"]
ARGS += ["--save-traces", "all", "duration=0.4", "scenario=payload_random"]


def test_every_field_round_trips(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    arrays = {k: rng.normal(size=(5, 2)) for k in ("q", "dq", "torque")}
    arrays["time"] = np.arange(5) * 0.02
    data = EpisodeData(
        ENV, "hybrid", 3, 12, 1, {"payload_mass": 1.2}, {"rms_force_error_N": 0.5}, arrays
    )
    back = read_dataset(write_dataset(tmp_path / "x.h5", data))
    assert (back.env_id, back.controller, back.episode, back.seed, back.trial) == (
        ENV,
        "hybrid",
        3,
        12,
        1,
    )
    assert back.plant == {"payload_mass": 1.2} and back.metrics == {"rms_force_error_N": 0.5}
    assert set(back.arrays) == set(arrays)
    for name, values in arrays.items():
        np.testing.assert_array_equal(back.arrays[name], values)


def test_a_recorded_episode_holds_the_env_state_of_every_step() -> None:
    env = gym.make(ENV, duration=0.3)
    try:
        run = run_episode(env, seed=0, record=DATASET_KEYS)
        inner = contact_env(env)
        q, dq = inner.joint_state()
        force = inner.world.contact().force  # read before close(): a closed world refuses
        data = episode_data(ENV, "hybrid", 0, 0, run.trial, run.plant, run.metrics, run.recorded)
    finally:
        env.close()
    steps = run.steps + 1  # the reset, then every policy step
    n = inner.n_joints
    assert data.arrays["q"].shape == (steps, n) and data.arrays["tip"].shape == (steps, 3)
    np.testing.assert_array_equal(data.arrays["q"][-1], q)
    np.testing.assert_array_equal(data.arrays["dq"][-1], dq)
    np.testing.assert_array_equal(data.arrays["residual_torque"], 0.0)  # the zero action
    np.testing.assert_array_equal(data.arrays["base_torque"], data.arrays["torque"])
    np.testing.assert_array_equal(data.arrays["torque"][-1], inner.last_torque)
    assert data.arrays["force_true_N"][-1] == pytest.approx(force)


def test_evaluate_writes_one_file_per_episode_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main([*ARGS, "--episodes", "2", "--out", str(out)]) == 0
    first = dataset_path(out, ENV, "hybrid", 0)
    stamp = first.stat().st_mtime_ns
    assert main([*ARGS, "--episodes", "3", "--out", str(out)]) == 0
    assert first.stat().st_mtime_ns == stamp  # a finished episode's file is not rewritten
    episodes = load_traces(out)
    assert [(d.controller, d.episode) for d in episodes] == [("hybrid", i) for i in range(3)]
    rows = {int(r["episode"]): r for r in _rows(out)}
    for data in episodes:
        row = rows[data.episode]
        assert data.seed == int(row["seed"])
        assert json.dumps(data.plant, sort_keys=True) == row["plant"]
        assert data.metrics["rms_force_error_N"] == float(row["rms_force_error_N"])
        assert set(DATASET_KEYS) | {"base_torque"} == set(data.arrays)


def _rows(out: Path) -> list[dict[str, str]]:
    import csv

    with open(out / "episodes.csv", newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def test_a_file_that_is_not_a_dataset_is_named(tmp_path: Path) -> None:
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5")
    with pytest.raises(ValueError, match=r"bad\.h5"):
        load_traces(bad)


def test_datasets_at_the_tick_rate(tmp_path: Path) -> None:
    out = tmp_path / "ticks"
    args = ["evaluate", "--env", ENV, "--controllers", "hybrid", "--episodes", "1", "--no-plots"]
    args += ["--save-traces", "all", "--trace-rate", "tick", "--out", str(out), "duration=0.3"]
    assert main(args) == 0
    (data,) = load_traces(out)
    time = data.arrays["time"]
    assert len(time) == 300 and np.allclose(np.diff(time), 1e-3)  # every 1 ms tick
    assert data.arrays["q"].shape == (300, 2)
    np.testing.assert_array_equal(data.arrays["base_torque"], data.arrays["torque"])
