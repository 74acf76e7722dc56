"""Tests of the time scalings and force profiles."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ortho_gym.reference.force import (
    FORCE_NAMES,
    ConstantForce,
    ForceProfile,
    PenForce,
    PiecewiseForce,
    RampForce,
    SinusoidForce,
    make_force,
)
from ortho_gym.reference.paths import PolylinePath
from ortho_gym.reference.text import TextPath
from ortho_gym.reference.timing import (
    Hold,
    MinimumJerk,
    SmoothTrapezoid,
    TimeScaling,
    smoothstep,
)

SCALINGS: dict[str, TimeScaling] = {
    "minjerk": MinimumJerk(4.0),
    "trapezoid": SmoothTrapezoid(6.0, 1.0),
    "trapezoid_no_cruise": SmoothTrapezoid(2.0, 1.0),
    "trapezoid_short_ramp": SmoothTrapezoid(10.0, 0.2),
    "hold": Hold(SmoothTrapezoid(5.0, 1.0), before=0.5, after=0.7),
}


def _check_scaling(scaling: TimeScaling) -> None:
    T = scaling.duration
    s, ds, d2s = scaling.evaluate(np.array([0.0, T]))
    np.testing.assert_allclose(s, (0.0, 1.0), atol=1e-12)
    np.testing.assert_allclose(ds, 0.0, atol=1e-12)
    np.testing.assert_allclose(d2s, 0.0, atol=1e-12)
    t = np.linspace(0.0, T, 200_001)
    s, ds, d2s = scaling.evaluate(t)
    assert np.all(np.diff(s) >= -1e-15) and np.all(ds >= 0.0)
    assert s.min() >= 0.0 and s.max() <= 1.0 + 1e-12
    # Derivatives agree with central differences.
    h = 1e-6
    x = np.linspace(0.0, T, 97)
    s_lo, ds_lo, _ = scaling.evaluate(x - h)
    s_hi, ds_hi, _ = scaling.evaluate(x + h)
    _, ds0, d2s0 = scaling.evaluate(x)
    inside = (x > h) & (x < T - h)
    np.testing.assert_allclose(ds0[inside], ((s_hi - s_lo) / (2 * h))[inside], atol=1e-6)
    np.testing.assert_allclose(d2s0[inside], ((ds_hi - ds_lo) / (2 * h))[inside], atol=1e-5)
    # C²: neither ṡ nor s̈ jumps between neighbours on the fine grid.
    assert np.abs(np.diff(d2s)).max() < 0.01 * np.abs(d2s).max()
    assert np.abs(np.diff(ds)).max() < 0.01 * np.abs(ds).max()


@pytest.mark.parametrize("name", sorted(SCALINGS))
def test_time_scaling_boundary_conditions_and_derivatives(name: str) -> None:
    _check_scaling(SCALINGS[name])


@pytest.mark.parametrize("name", sorted(SCALINGS))
def test_time_scaling_held_outside_range(name: str) -> None:
    scaling = SCALINGS[name]
    s, ds, d2s = scaling.evaluate(np.array([-1.0, scaling.duration + 3.0]))
    np.testing.assert_allclose(s, (0.0, 1.0))
    np.testing.assert_allclose(ds, 0.0)
    np.testing.assert_allclose(d2s, 0.0)
    assert isinstance(scaling, TimeScaling)


def test_smooth_trapezoid_cruise_speed() -> None:
    scaling = SmoothTrapezoid(6.0, 1.0)
    assert scaling.peak_speed == pytest.approx(1.0 / 5.0)
    _, ds, d2s = scaling.evaluate(np.linspace(1.0, 5.0, 101))
    np.testing.assert_allclose(ds, 0.2)
    np.testing.assert_allclose(d2s, 0.0, atol=1e-15)
    # for_speed: a 0.5 m path at 0.05 m/s with 0.5 s ramps.
    fitted = SmoothTrapezoid.for_speed(0.5, 0.05, 0.5)
    assert fitted.duration == pytest.approx(10.5)
    assert 0.5 * fitted.peak_speed == pytest.approx(0.05)


def test_minimum_jerk_is_the_quintic() -> None:
    scaling = MinimumJerk(2.0)
    t = np.linspace(0.0, 2.0, 11)
    tau = t / 2.0
    s, ds, _ = scaling.evaluate(t)
    np.testing.assert_allclose(s, 10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    assert ds.max() == pytest.approx(scaling.peak_speed)
    value, d1, d2 = smoothstep(np.array([-1.0, 0.5, 2.0]))
    np.testing.assert_allclose(value, (0.0, 0.5, 1.0))
    np.testing.assert_allclose(d1, (0.0, 1.875, 0.0))
    np.testing.assert_allclose(d2, 0.0, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(duration=st.floats(0.1, 100.0), ramp_fraction=st.floats(0.01, 0.5))
def test_random_trapezoids(duration: float, ramp_fraction: float) -> None:
    scaling = SmoothTrapezoid(duration, ramp_fraction * duration)
    s, ds, d2s = scaling.evaluate(np.array([0.0, 0.5 * duration, duration]))
    np.testing.assert_allclose(s, (0.0, 0.5, 1.0), atol=1e-9)
    np.testing.assert_allclose(ds[[0, 2]], 0.0, atol=1e-12)
    np.testing.assert_allclose(d2s[[0, 2]], 0.0, atol=1e-9)
    assert ds[1] == pytest.approx(scaling.peak_speed)


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: MinimumJerk(0.0), "duration"),
        (lambda: MinimumJerk(float("nan")), "duration"),
        (lambda: SmoothTrapezoid(2.0, 1.5), r"ramp_time=1.5 must be in \(0, duration/2\]"),
        (lambda: SmoothTrapezoid(2.0, 0.0), "ramp_time"),
        (lambda: SmoothTrapezoid.for_speed(0.1, 1.0, 0.5), "ramp_time"),
        (lambda: Hold(MinimumJerk(1.0), before=-1.0), "before"),
        (lambda: Hold("fast"), "TimeScaling"),  # type: ignore[arg-type]
    ],
)
def test_timing_bad_input_raises(factory, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        factory()


# --------------------------------------------------------------------------------------------
# Force profiles
# --------------------------------------------------------------------------------------------

FORCES: dict[str, ForceProfile] = {name: make_force(name) for name in FORCE_NAMES} | {
    "constant_slow": ConstantForce(20.0, 1.0),
    "ramp_down": RampForce(start=15.0, end=0.0, duration=3.0, ramp_time=0.5),
    "ramp_no_blend": RampForce(start=2.0, end=6.0, duration=1.0, ramp_time=0.0),
    "sinusoid_full": SinusoidForce(mean=5.0, amplitude=5.0, period=0.5, ramp_time=0.2),
    "piecewise_late": PiecewiseForce(times=(0.5, 1.0, 3.0), values=(0.0, 10.0, 0.0)),
}


@pytest.mark.parametrize("name", sorted(FORCES))
def test_force_non_negative_and_starts_at_zero(name: str) -> None:
    force = FORCES[name]
    t = np.linspace(-1.0, 12.0, 20_001)
    f, df = force.evaluate(t)
    assert f.shape == df.shape == t.shape
    assert f.min() >= 0.0
    np.testing.assert_allclose(f[t < 0.0], 0.0, atol=1e-12)
    f0, df0 = force.evaluate(np.array([0.0]))
    if force.ramp_time > 0.0:  # type: ignore[attr-defined]
        assert f0[0] == 0.0 and df0[0] == 0.0
    else:  # a step at t = 0
        assert f0[0] > 0.0
    assert isinstance(force, ForceProfile)


@pytest.mark.parametrize("name", sorted(set(FORCES) - {"ramp_no_blend"}))
def test_force_derivative_matches_finite_differences(name: str) -> None:
    force = FORCES[name]
    t = np.linspace(0.001, 11.0, 4001)
    h = 1e-6
    f_lo, _ = force.evaluate(t - h)
    f_hi, _ = force.evaluate(t + h)
    _, df = force.evaluate(t)
    np.testing.assert_allclose(df, (f_hi - f_lo) / (2 * h), atol=1e-5 * max(1.0, np.abs(df).max()))
    # C¹: no jumps in df/dt on a fine grid.
    tf = np.linspace(0.0, 11.0, 110_001)
    _, dff = force.evaluate(tf)
    assert np.abs(np.diff(dff)).max() < 0.05 * max(1.0, np.abs(dff).max())


def test_force_levels() -> None:
    f, _ = ConstantForce(10.0, 0.3).evaluate(np.array([0.15, 0.3, 5.0]))
    np.testing.assert_allclose(f, (5.0, 10.0, 10.0))
    f, _ = RampForce(start=5.0, end=15.0, duration=5.0, ramp_time=0.3).evaluate(
        np.array([2.5, 5.0, 9.0])
    )
    np.testing.assert_allclose(f, (10.0, 15.0, 15.0))
    f, _ = SinusoidForce(10.0, 4.0, 2.0, 0.3).evaluate(np.array([0.5, 1.5]))
    np.testing.assert_allclose(f, (14.0, 6.0))
    f, _ = PiecewiseForce((0.0, 2.0, 4.0), (5.0, 12.0, 8.0), 0.3).evaluate(
        np.array([1.0, 3.0, 10.0])
    )
    np.testing.assert_allclose(f, (5.0, 12.0, 8.0))
    f, _ = FORCES["ramp_no_blend"].evaluate(np.array([0.5, 2.0]))
    np.testing.assert_allclose(f, (4.0, 6.0))


def test_pen_force_follows_path_pen() -> None:
    path = TextPath()
    scaling = Hold(SmoothTrapezoid.for_speed(path.length, 0.05, 0.5), before=0.5)
    force = PenForce(pressure=8.0, connect=2.0, ramp_time=0.3)
    t = np.linspace(0.0, scaling.duration, 40_001)

    def profile(times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s, ds, _ = scaling.evaluate(times)
        e = path.evaluate(s)
        return force.evaluate(times, pen=e.pen, pen_rate=e.dpen_ds * ds)

    f, df = profile(t)
    assert f.min() >= 0.0 and f[0] == 0.0
    assert f.max() == pytest.approx(8.0)
    assert f[t > 1.0].min() == pytest.approx(2.0, abs=1e-6)
    h = 1e-6
    fd = (profile(t + h)[0] - profile(t - h)[0]) / (2 * h)
    np.testing.assert_allclose(df[1:-1], fd[1:-1], atol=1e-4 * np.abs(df).max())
    # Without a pen signal the pressure applies throughout.
    np.testing.assert_allclose(force.evaluate(np.array([5.0]))[0], 8.0)


def test_pen_force_with_polyline_pen() -> None:
    path = PolylinePath(points=((0, 0), (0.05, 0), (0.05, 0.05)), pen=(1.0, 0.0))
    pen = path.evaluate(np.array([0.0, 1.0])).pen
    f, _ = PenForce(pressure=8.0, connect=2.0).evaluate(np.array([1.0, 1.0]), pen=pen)
    np.testing.assert_allclose(f, (8.0, 2.0))


def test_force_hashable() -> None:
    table = {make_force(name): name for name in FORCE_NAMES}
    for name in FORCE_NAMES:
        assert table[make_force(name)] == name
    assert PiecewiseForce(times=[0, 1], values=[1, 2]) == PiecewiseForce((0.0, 1.0), (1.0, 2.0))
    assert hash(PiecewiseForce(times=[0, 1], values=[1, 2])) == hash(
        PiecewiseForce((0.0, 1.0), (1.0, 2.0))
    )
    assert len({MinimumJerk(1.0), MinimumJerk(1.0), SmoothTrapezoid(4.0, 1.0)}) == 2
    assert hash(Hold(MinimumJerk(2.0))) == hash(Hold(MinimumJerk(2.0)))


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: ConstantForce(-1.0), "value"),
        (lambda: ConstantForce(1.0, ramp_time=-0.1), "ramp_time"),
        (lambda: RampForce(duration=0.0), "duration"),
        (lambda: RampForce(start=-2.0), "start"),
        (lambda: SinusoidForce(mean=2.0, amplitude=3.0), "amplitude=3.0 must be <= mean=2.0"),
        (lambda: SinusoidForce(period=0.0), "period"),
        (lambda: PenForce(pressure=-1.0), "pressure"),
        (lambda: PiecewiseForce(times=(0.0, 0.1), values=(1.0, 2.0), ramp_time=0.3), "gaps"),
        (lambda: PiecewiseForce(times=(0.0, 1.0), values=(1.0,)), "equal length"),
        (lambda: PiecewiseForce(times=(-1.0,), values=(1.0,)), "times"),
        (lambda: PiecewiseForce(times=(0.0,), values=(-1.0,)), "values"),
        (lambda: make_force("impulse"), "constant, ramp, sinusoid, pen, piecewise"),
        (
            lambda: PenForce().evaluate(np.array([1.0]), pen=np.array([1.5])),
            r"pen values must be in \[0, 1\]",
        ),
    ],
)
def test_force_bad_input_raises(factory, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        factory()
