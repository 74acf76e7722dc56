"""The force sensor model against its definition (ortho_gym.sim.sensor)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ortho_gym.sim.sensor import ForceSensor, SensorConfig, SignalChain

DT = 1e-3


def test_the_default_sensor_is_force_plus_bias_plus_noise_with_one_draw_per_tick() -> None:
    sensor = ForceSensor(SensorConfig(noise_std=0.5, bias=1.0), DT)
    rng, twin = np.random.default_rng(3), np.random.default_rng(3)
    for f in (0.0, 2.0, 10.0):
        assert sensor.read(f, rng) == f + 1.0 + 0.5 * float(twin.standard_normal())
    quiet = ForceSensor(SensorConfig(), DT)
    untouched = np.random.default_rng(4)
    state = untouched.bit_generator.state
    assert quiet.read(7.0, untouched) == 7.0
    assert untouched.bit_generator.state == state  # no noise: no draw


def test_noise_and_bias_statistics() -> None:
    sensor = ForceSensor(SensorConfig(noise_std=0.5, bias=-0.3), DT)
    rng = np.random.default_rng(0)
    readings = np.array([sensor.read(10.0, rng) for _ in range(20000)])
    assert readings.mean() == pytest.approx(9.7, abs=0.02)  # 4 standard errors: 0.014
    assert readings.std() == pytest.approx(0.5, rel=0.03)


def test_low_pass_step_response() -> None:
    cutoff = 20.0
    chain = SignalChain(SensorConfig(cutoff=cutoff), DT)
    a = 1.0 - math.exp(-2 * math.pi * cutoff * DT)
    chain.push(0.0)
    out = [chain.push(1.0) for _ in range(200)]
    expected = [1.0 - (1.0 - a) ** (k + 1) for k in range(200)]
    np.testing.assert_allclose(out, expected, rtol=1e-12)
    # the time constant 1/(2π f_c): 63% of the step after 8 ms at 20 Hz
    assert out[round(1.0 / (2 * math.pi * cutoff * DT)) - 1] == pytest.approx(0.632, abs=0.02)


def test_delay_and_sampling() -> None:
    delayed = SignalChain(SensorConfig(delay=3), DT)
    assert [delayed.push(float(k)) for k in range(1, 7)] == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]
    sampled = SignalChain(SensorConfig(rate=250.0), DT)  # every 4 ticks
    assert [sampled.push(float(k)) for k in range(9)] == [0, 0, 0, 0, 4, 4, 4, 4, 8]
    vector = SignalChain(SensorConfig(delay=1), DT)
    np.testing.assert_array_equal(vector.push(np.ones(6)), np.zeros(6))
    np.testing.assert_array_equal(vector.push(2 * np.ones(6)), np.ones(6))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"noise_std": -1.0}, "force_noise_std"),
        ({"cutoff": 0.0}, "sensor_cutoff"),
        ({"rate": -5.0}, "sensor_rate"),
        ({"delay": 1.5}, "sensor_delay"),
        ({"delay": -1}, "sensor_delay"),
    ],
)
def test_bad_sensor_parameters_are_named(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        SensorConfig(**kwargs)
