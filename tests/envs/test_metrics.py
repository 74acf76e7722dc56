"""``envs/metrics.py`` against figures computed by hand on a synthetic trace.

Almost every accuracy limit of the suite reads these figures, so a bug that makes them smaller
(an RMS without its square root, a max that keeps the first value) would make the other tests
easier to pass; these tests pin each figure to its definition.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ortho_gym.envs.metrics import METRIC_KEYS, EpisodeAccumulator, finite_or, split_error

DT = 0.002

# Five ticks (tangential m, normal offset m, force N, force error N, contact, torque² (N·m)²);
# the first two are inside the settling window (settle_ticks = 2).
TRACE = (
    (9.0e-3, -5.0e-3, 30.0, 7.0, False, 400.0),
    (1.0e-3, 2.0e-3, 12.0, -9.0, True, 100.0),
    (3.0e-3, 4.0e-4, 11.0, -1.0, True, 9.0),
    (4.0e-3, -3.0e-4, 8.0, 2.0, False, 16.0),
    (1.0e-3, 0.0, 10.0, -3.0, True, 1.0),
)


def accumulate(settle_ticks: int, trace=TRACE) -> EpisodeAccumulator:
    acc = EpisodeAccumulator(settle_ticks=settle_ticks, time_step=DT)
    for tick in trace:
        acc.add_tick(*tick)
    return acc


def test_split_error_of_a_hand_made_offset() -> None:
    normal = np.array([0.0, 0.6, 0.8])
    desired = np.array([1.0, 2.0, 3.0])
    # e = (0.3, 0, 0) + 0.5·n: tangential 0.3 m (square root of 0.09), offset +0.5 m.
    position = desired + np.array([0.3, 0.0, 0.0]) + 0.5 * normal
    tangential, offset = split_error(position, desired, normal)
    assert tangential == pytest.approx(0.3, abs=1e-12)
    assert offset == pytest.approx(0.5, abs=1e-12)
    # Pressed in along the normal only: no tangential error, negative offset.
    tangential, offset = split_error(desired - 0.002 * normal, desired, normal)
    assert tangential == pytest.approx(0.0, abs=1e-12)
    assert offset == pytest.approx(-0.002, abs=1e-12)
    # A tangent offset of 3-4-5 shape, off the normal: ‖e_t‖ = 5 mm (not 25e-6).
    t1, t2 = np.array([1.0, 0.0, 0.0]), np.cross(normal, [1.0, 0.0, 0.0])
    tangential, offset = split_error(desired + 3e-3 * t1 + 4e-3 * t2, desired, normal)
    assert tangential == pytest.approx(5e-3, rel=1e-12)
    assert offset == pytest.approx(0.0, abs=1e-15)


def test_metrics_over_the_settled_ticks_match_hand_computed_values() -> None:
    m = accumulate(settle_ticks=2).metrics(failure=None)
    assert tuple(m) == METRIC_KEYS
    # Ticks 3 … 5 only (the first two are the settling window).
    assert m["rms_tangential_error_mm"] == pytest.approx(1e3 * math.sqrt((9 + 16 + 1) / 3 * 1e-6))
    assert m["rms_tangential_error_mm"] == pytest.approx(2.943920288775949)
    assert m["max_tangential_error_mm"] == pytest.approx(4.0)
    assert m["rms_normal_offset_mm"] == pytest.approx(math.sqrt((0.16 + 0.09 + 0.0) / 3))
    assert m["rms_force_error_N"] == pytest.approx(math.sqrt((1 + 4 + 9) / 3))
    assert m["max_abs_force_error_N"] == pytest.approx(3.0)
    assert m["contact_ratio"] == pytest.approx(2 / 3)
    assert m["control_effort"] == pytest.approx(math.sqrt((9 + 16 + 1) / 3))
    # The peak force and the duration cover every tick, the settling window included.
    assert m["max_force_N"] == pytest.approx(30.0)
    assert m["duration_s"] == pytest.approx(5 * DT)
    assert m["episode_cost"] == 0.0
    assert m["failure"] is None


def test_max_figures_take_the_largest_not_the_last_or_first() -> None:
    trace = (
        (1e-3, 0.0, 5.0, 1.0, True, 0.0),
        (6e-3, 0.0, 40.0, -8.0, True, 0.0),
        (2e-3, 0.0, 7.0, 0.5, True, 0.0),
    )
    m = accumulate(0, trace).metrics(None)
    assert m["max_tangential_error_mm"] == pytest.approx(6.0)
    assert m["max_abs_force_error_N"] == pytest.approx(8.0)  # |−8|, not the signed max 1.0
    assert m["max_force_N"] == pytest.approx(40.0)


def test_an_episode_shorter_than_the_settling_window_uses_every_tick() -> None:
    m = accumulate(settle_ticks=10).metrics(failure="lost_contact")
    tangential = [t[0] for t in TRACE]
    assert m["rms_tangential_error_mm"] == pytest.approx(
        1e3 * math.sqrt(sum(x * x for x in tangential) / 5)
    )
    assert m["max_tangential_error_mm"] == pytest.approx(9.0)
    assert m["rms_force_error_N"] == pytest.approx(math.sqrt((49 + 81 + 1 + 4 + 9) / 5))
    assert m["max_abs_force_error_N"] == pytest.approx(9.0)
    assert m["contact_ratio"] == pytest.approx(3 / 5)
    assert m["control_effort"] == pytest.approx(math.sqrt((400 + 100 + 9 + 16 + 1) / 5))
    assert m["failure"] == "lost_contact"


def test_settle_window_boundary_is_exclusive_of_its_last_tick() -> None:
    """Tick number settle_ticks is still settling; tick settle_ticks + 1 is the first counted."""
    acc = accumulate(settle_ticks=4)
    assert acc.settled.count == 1
    m = acc.metrics(None)
    assert m["rms_tangential_error_mm"] == pytest.approx(1.0)
    assert m["contact_ratio"] == 1.0
    assert accumulate(settle_ticks=0).settled.count == 5


def test_episode_cost_is_reported_as_accumulated() -> None:
    acc = accumulate(settle_ticks=2)
    acc.cost += 1.25
    acc.cost += 0.5
    assert acc.metrics(None)["episode_cost"] == pytest.approx(1.75)


def test_no_tick_gives_zero_figures_not_nan() -> None:
    m = EpisodeAccumulator(settle_ticks=3, time_step=DT).metrics("unstable")
    for key in METRIC_KEYS[:-1]:
        assert m[key] == 0.0, key


def test_finite_or() -> None:
    assert finite_or(2.5, 0.0) == 2.5
    assert finite_or(float("nan"), -1.0) == -1.0
    assert finite_or(float("inf"), 3.0) == 3.0
