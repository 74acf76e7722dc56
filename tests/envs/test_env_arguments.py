"""Every bad argument of gymnasium.make raises TypeError/ValueError naming it, the value, the rule.

The table doubles as the record of the bad inputs tried (issue 14, items 11 and 13): before the
fix, the first group crashed deep inside with an unrelated message (``ufunc 'isfinite' not
supported``) or ran silently with a coerced value.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the ids)

PLANAR = "OrthoGym/PlanarCircle-v2"

BAD_ARGUMENTS = [
    # strings where numbers belong
    ({"policy_rate": "50"}, TypeError, r"policy_rate must be a number > 0 \(Hz\).*str '50'"),
    ({"duration": "4"}, TypeError, r"duration must be a number ≥ 0.2 and ≤ 600 \(s\)"),
    ({"time_step": "0.001"}, TypeError, r"time_step must be a number > 0 and ≤ 0.01"),
    ({"settle_time": "0.5"}, TypeError, "settle_time must be a number"),
    ({"contact_stiffness": "1e5"}, TypeError, "contact_stiffness must be a number > 0"),
    ({"payload_mass": "1"}, TypeError, r"payload_mass must be a number ≥ 0 \(kg\)"),
    ({"force_bias": "0.1"}, TypeError, "force_bias must be a finite number"),
    ({"action_scale": "20"}, TypeError, "action_scale must be a number or one number per joint"),
    ({"torque_limit": "5"}, TypeError, "torque_limit must be a number or one number per joint"),
    ({"reward_weights": "111"}, TypeError, "reward_weights must be three numbers"),
    ({"reward_weights": (1, "1", 0)}, TypeError, "reward_weights must be three numbers"),
    ({"surface_tilt": (0.1,)}, TypeError, "surface_tilt must be two angles"),
    # silent coercions
    ({"randomize": "no"}, TypeError, "randomize must be True, False or None, got the str 'no'"),
    ({"randomize": 0}, TypeError, "randomize must be True, False or None"),
    ({"use_cache": "yes"}, TypeError, "use_cache must be True or False"),
    ({"actuation_delay": 2.7}, ValueError, "actuation_delay must be an integer ≥ 0.*2.7"),
    ({"actuation_delay": "2"}, TypeError, "actuation_delay must be an integer"),
    ({"actuation_delay": -1}, ValueError, "actuation_delay must be an integer ≥ 0"),
    ({"policy_rate": 1e9}, ValueError, "policy_rate must divide the physics rate .*1000 Hz"),
    ({"policy_rate": 300.0}, ValueError, "policy_rate must divide the physics rate"),
    # out of range / non-finite
    ({"duration": 1e5}, ValueError, r"duration must be a number ≥ 0.2 and ≤ 600 \(s\)"),
    ({"duration": float("nan")}, ValueError, "duration must be"),
    ({"policy_rate": float("inf")}, ValueError, "policy_rate must be"),
    ({"lateral_friction": 11.0}, ValueError, "lateral_friction must be a number ≥ 0 and ≤ 10"),
    ({"inertia_scale": 0.0}, ValueError, "inertia_scale must be a number > 0"),
    ({"max_force": -1.0}, ValueError, "max_force must be a number > 0"),
    ({"contact_damping": -5.0}, ValueError, "contact_damping must be a number ≥ 0"),
    # other kinds
    ({"controller": 3}, TypeError, "controller must be a name"),
    ({"scenario": None}, TypeError, "scenario must be a name"),
    ({"controller_params": [("alpha", 1.0)]}, TypeError, "controller_params must be a mapping"),
]


@pytest.mark.parametrize(("kwargs", "error", "match"), BAD_ARGUMENTS)
def test_bad_arguments_name_the_argument_value_and_rule(
    kwargs: dict, error: type, match: str
) -> None:
    with pytest.raises(error, match=match):
        gym.make(PLANAR, **kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"policy_rate": np.float32(50.0), "duration": np.int64(1)},
        {"randomize": np.bool_(False), "actuation_delay": np.int64(2)},
        {"policy_rate": 1000.0, "reward_weights": np.array([1.0, 1.0, 0.0])},
        {"policy_rate": 125, "surface_tilt": [0.0, 0.01], "duration": 0.5},
    ],
)
def test_numpy_numbers_and_sequences_are_accepted(kwargs: dict) -> None:
    gym.make(PLANAR, **kwargs).close()


# ------------------------------------------------------------------ bounded by the episode
#: A 1 s episode at 1 kHz: N = 1000 ticks. Before the fix every entry was accepted at make
#: time (issue 29, items 9 and 14): a delay of 1e7 ticks ended in ``SystemError`` (one delay
#: line entry per tick), 1e12 killed the process for memory, a delay range of (2.3, 2.7)
#: failed at ``reset()`` inside numpy (``low >= high``), the sensor read 0 for the whole
#: episode, ``sensor_rate=300`` ran at 333 Hz, and plant_ranges took strings and bools.
EPISODE = {"duration": 1.0}
OUT_OF_EPISODE = [
    ({"actuation_delay": 1000}, r"actuation_delay=1000 ticks .*1000 ticks.*0 … 999"),
    ({"actuation_delay": 10**7}, r"actuation_delay=10000000 ticks .*0 … 999"),
    ({"actuation_delay": 10**12}, r"actuation_delay=1000000000000 ticks"),
    (
        {"scenario": "delay_random", "plant_ranges": {"actuation_delay": (0, 10**7)}},
        r"plant_ranges\['actuation_delay'\].*10000000 ticks .*0 … 999",
    ),
    (
        {"scenario": "delay_random", "plant_ranges": {"actuation_delay": (2.3, 2.7)}},
        r"plant_ranges\['actuation_delay'\] must be two integers.*2\.3, 2\.7",
    ),
    (
        {"scenario": "delay_random", "plant_ranges": {"actuation_delay": (0, 2.5)}},
        r"plant_ranges\['actuation_delay'\] must be two integers",
    ),
    ({"sensor_delay": 1000}, r"sensor_delay=1000 ticks.*1000 ticks.*reads 0"),
    ({"sensor_delay": 10**12}, r"sensor_delay=1000000000000 ticks"),
    ({"sensor_rate": 0.001}, r"sensor_rate=0.001 Hz .*every 1000000 ticks.*1000 ticks"),
    ({"sensor_rate": 2.0, "sensor_delay": 600}, r"500 ticks.*sensor_delay 600.*1000 ticks"),
    ({"sensor_rate": 300.0}, r"sensor_rate must divide the physics rate .*1000 Hz.*500.*300"),
    ({"sensor_rate": 2000.0}, r"sensor_rate must divide the physics rate"),
    (
        {"scenario": "payload_random", "plant_ranges": {"payload_mass": ("0.5", "1")}},
        r"plant_ranges\['payload_mass'\] must be \(low, high\).*'0.5'",
    ),
    (
        {"scenario": "payload_random", "plant_ranges": {"payload_mass": (True, 2)}},
        r"plant_ranges\['payload_mass'\] must be \(low, high\).*True",
    ),
    (
        {"scenario": "payload_random", "plant_ranges": {"payload_mass": "12"}},
        r"plant_ranges\['payload_mass'\] must be \(low, high\).*'12'",
    ),
]


def _label(kwargs: dict) -> str:
    return ",".join(f"{k}={v}" for k, v in kwargs.items())


@pytest.mark.parametrize(
    ("kwargs", "match"), OUT_OF_EPISODE, ids=[_label(k) for k, _ in OUT_OF_EPISODE]
)
def test_delays_and_rates_outside_the_episode_are_refused_naming_value_and_bound(
    kwargs: dict, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make(PLANAR, **EPISODE, **kwargs)


def test_plant_ranges_must_be_a_mapping() -> None:
    with pytest.raises(TypeError, match="plant_ranges must be a mapping"):
        gym.make(PLANAR, scenario="payload_random", plant_ranges=[("payload_mass", (1, 2))])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"actuation_delay": 999},
        {"sensor_delay": 999},
        {"sensor_rate": 1.0},  # a sample at the start and one on the last tick
        {"sensor_rate": 250.0, "sensor_delay": 3},
        {"scenario": "delay_random", "plant_ranges": {"actuation_delay": (0, 999)}},
        {"scenario": "delay_random", "plant_ranges": {"actuation_delay": (np.int64(2), 3)}},
        {"scenario": "payload_random", "plant_ranges": {"payload_mass": (np.float64(1), 2)}},
    ],
    ids=_label,
)
def test_delays_and_rates_within_the_episode_are_accepted(kwargs: dict) -> None:
    env = gym.make(PLANAR, **EPISODE, **kwargs)
    try:
        env.reset(seed=0)
    finally:
        env.close()
