"""Reference motions: S-curves, reversing moves, scans and taps against numerical checks.

The profiles are checked by finite differences, numerical integration and closed-form
durations, not by the module's own numbers; the trapezoid against its formula as it was
before the other motions (the results tuned and golden files depend on it).
"""

from __future__ import annotations

import numpy as np
import pytest

from tflm_codegen.config.motion import MoveConfig, ScanConfig, TapConfig
from tflm_codegen.sim.motion import (
    SCAN_FADE_SHARE,
    motion_profile,
    move_duration,
    point_to_point,
    s_curve,
    scan,
    tip_force,
    trapezoid,
)

DT = 1e-5
T = np.arange(0.0, 3.0, DT)


def _old_trapezoid(t, distance, velocity, acceleration):
    """The trapezoid as ``tflm_codegen.sim.scenario.trapezoid`` computed it (commit 17d210b)."""
    sign, d = np.sign(distance), abs(distance)
    ramp = min(velocity / acceleration, np.sqrt(d / acceleration))
    peak = acceleration * ramp
    cruise = d / peak - ramp
    t1, t2, t3 = ramp, ramp + cruise, 2.0 * ramp + cruise
    a = np.select([t < t1, t < t2, t < t3], [acceleration, 0.0, -acceleration], 0.0)
    before = np.clip(t, 0.0, t1)
    during = np.clip(t - t1, 0.0, cruise)
    braking = np.clip(t - t2, 0.0, ramp)
    position = (0.5 * acceleration * before**2 + peak * during
                + peak * braking - 0.5 * acceleration * braking**2)
    v = acceleration * before - acceleration * braking
    return sign * position, sign * v, sign * a


def _assert_derivatives(z: np.ndarray, v: np.ndarray, a: np.ndarray, dt: float,
                        rel: float) -> None:
    """v = dz/dt and a = dv/dt by central differences, relative to each signal's peak
    (a = dv/dt away from the steps of a trapezoid's acceleration)."""
    interior = np.zeros(a.size, dtype=bool)
    interior[1:-1] = True
    smooth = interior.copy()
    steps = np.flatnonzero(np.abs(np.diff(a)) > 0.1 * np.abs(a).max())
    smooth[steps] = smooth[steps + 1] = False
    for f, df, rows in ((z, v, interior), (v, a, smooth)):
        difference = np.gradient(f, dt)[rows] - df[rows]
        assert np.abs(difference).max() <= rel * np.abs(df).max()


@pytest.mark.parametrize(("distance", "velocity", "acceleration"), [
    (0.5, 0.5, 2.0), (-0.4, 1.0, 100.0), (0.1, 1.0, 2.0), (0.3, 0.7, 13.0)])
def test_trapezoid_and_a_one_leg_move_are_the_trapezoid_as_before(
        distance: float, velocity: float, acceleration: float) -> None:
    t = np.arange(2000) * 1e-3
    old = _old_trapezoid(t, distance, velocity, acceleration)
    for new in (trapezoid(t, distance, velocity, acceleration),
                point_to_point(t, MoveConfig(distance, velocity, acceleration)),
                motion_profile(MoveConfig(distance, velocity, acceleration), t, 2.0)):
        for a, b in zip(old, new, strict=True):
            assert np.array_equal(a, b)         # bit for bit


@pytest.mark.parametrize(("distance", "velocity", "acceleration", "jerk"), [
    (0.5, 1.0, 30.0, 2000.0),        # both limits reached, cruise
    (-0.5, 0.2, 30.0, 100.0),        # the velocity comes before the acceleration limit
    (0.02, 1.0, 30.0, 2000.0),       # short: the distance limits the velocity, a reached
    (0.001, 1.0, 30.0, 2000.0),      # shorter: neither limit reached
    (0.3, 1.0, 100.0, 1e4),          # short jerk phases (10 ms), near the trapezoid
])
def test_s_curve_reaches_the_distance_with_limited_velocity_acceleration_and_jerk(
        distance: float, velocity: float, acceleration: float, jerk: float) -> None:
    z, v, a = s_curve(T, distance, velocity, acceleration, jerk)
    move = MoveConfig(distance, velocity, acceleration, jerk=jerk)
    end = move_duration(move)
    assert end < T[-1]
    assert z[-1] == distance and v[-1] == 0.0 and a[-1] == 0.0
    rest = T >= end
    assert np.all(z[rest] == distance) and not v[rest].any() and not a[rest].any()
    assert np.abs(v).max() <= velocity * (1 + 1e-12)
    assert np.abs(a).max() <= acceleration * (1 + 1e-12)
    assert np.abs(np.diff(a)).max() <= jerk * DT * (1 + 1e-6)     # |da/dt| <= jerk
    _assert_derivatives(z, v, a, DT, 1e-3)
    # integrating the acceleration twice gives the distance
    v_int = np.concatenate(([0.0], np.cumsum(0.5 * (a[1:] + a[:-1])) * DT))
    z_int = np.concatenate(([0.0], np.cumsum(0.5 * (v_int[1:] + v_int[:-1])) * DT))
    assert z_int[-1] == pytest.approx(distance, rel=1e-6)
    assert np.all(np.sign(z[1:]) == np.sign(distance))
    assert np.array_equal(point_to_point(T, move)[0], z)


def test_s_curve_durations_are_the_closed_forms() -> None:
    # both limits: T = d/v + v/a + a/j
    assert move_duration(MoveConfig(0.5, 1.0, 30.0, jerk=2000.0)) == pytest.approx(
        0.5 / 1.0 + 1.0 / 30.0 + 30.0 / 2000.0, rel=1e-14)
    # no limit reached: four jerk phases of (d / (2 j))^(1/3)
    assert move_duration(MoveConfig(0.001, 1.0, 30.0, jerk=2000.0)) == pytest.approx(
        4.0 * (0.001 / (2.0 * 2000.0)) ** (1 / 3), rel=1e-12)
    # a very large jerk tends to the trapezoid
    trapezoid_time = 0.5 / 1.0 + 1.0 / 30.0
    assert move_duration(MoveConfig(0.5, 1.0, 30.0, jerk=1e9)) == pytest.approx(
        trapezoid_time, rel=1e-6)


def _sign_changes(v: np.ndarray) -> int:
    signs = np.sign(v[np.abs(v) > 1e-9])
    return int(np.count_nonzero(np.diff(signs)))


@pytest.mark.parametrize(("legs", "dwell", "jerk"), [
    (2, 0.0, None), (2, 0.2, 2000.0), (3, 0.1, None), (4, 0.0, 500.0), (4, 0.05, None)])
def test_reversing_move_returns_to_the_start_and_reverses_legs_minus_one_times(
        legs: int, dwell: float, jerk: float | None) -> None:
    move = MoveConfig(0.2, 1.0, 20.0, jerk=jerk, legs=legs, dwell=dwell)
    one = MoveConfig(0.2, 1.0, 20.0, jerk=jerk)
    leg = move_duration(one)
    assert move_duration(move) == pytest.approx(legs * leg + (legs - 1) * dwell)
    z, v, a = point_to_point(T, move)
    assert _sign_changes(v) == legs - 1
    end = T >= move_duration(move)
    final = 0.0 if legs % 2 == 0 else 0.2
    assert np.abs(z[end] - final).max() < 1e-12 and np.abs(v[end]).max() < 1e-12
    assert z.min() > -1e-12 and z.max() < 0.2 + 1e-12
    _assert_derivatives(z, v, a, DT, 2e-3 if jerk else 1e-2)
    # leg 2 is leg 1 mirrored: from 0.2 m back to the start, after the dwell
    first = point_to_point(T, one)[0]
    back = (T >= leg + dwell) & (T < 2 * leg + dwell)
    shift = round((leg + dwell) / DT)
    assert np.abs(z[back] - (0.2 - first[np.flatnonzero(back) - shift])).max() < 1e-6
    if dwell:
        dwelling = (T > leg + 1e-9) & (T < leg + dwell - 1e-9)
        assert np.abs(z[dwelling] - 0.2).max() < 1e-12 and not v[dwelling].any()


def test_scan_is_a_smooth_bounded_chirp_from_start_to_end_frequency() -> None:
    motion = ScanConfig(amplitude=1e-3, start_frequency=2.0, end_frequency=30.0)
    duration = 2.0
    t = np.arange(0.0, duration, DT)
    z, v, a = scan(t, motion, duration)
    assert z[0] == v[0] == a[0] == 0.0
    assert np.abs(z).max() <= 1e-3 and np.abs(z).max() > 0.99e-3
    _assert_derivatives(z, v, a, DT, 1e-4)
    # continuous at the end of the fade-in (position, velocity and acceleration)
    fade = min(1.0 / motion.start_frequency, SCAN_FADE_SHARE * duration)
    around = scan(np.array([fade - 1e-9, fade + 1e-9]), motion, duration)
    for signal, peak in zip(around, (1e-3, 0.2, 40.0), strict=True):
        assert abs(signal[1] - signal[0]) < 1e-6 * peak
    # the zero crossings (the fade-in scales, it does not move them): half periods of
    # f(t) = f0 (f1/f0)^(t/D), from 2 Hz up to 30 Hz
    i = np.flatnonzero(np.diff(np.signbit(z)))
    crossings = t[i] - z[i] * DT / (z[i + 1] - z[i])
    middles = 0.5 * (crossings[1:] + crossings[:-1])
    measured = 0.5 / np.diff(crossings)
    expected = 2.0 * 15.0 ** (middles / duration)
    np.testing.assert_allclose(measured, expected, rtol=0.01)
    assert np.all(np.diff(measured) > 0) and measured[0] < 3.1 and measured[-1] > 28.0


def test_tap_reference_rests_and_its_samples_carry_the_impulse() -> None:
    sample_time = 1e-3
    t = np.arange(2000) * sample_time
    tap = TapConfig(impulse=-0.01, time=0.8)
    assert not np.any(motion_profile(tap, t, 2.0))
    for start in (0.8, 0.80037, 1.2):
        force = tip_force(TapConfig(impulse=-0.01, time=start, width=0.002), t, sample_time)
        assert force.sum() * sample_time == pytest.approx(-0.01, rel=1e-12)
        touched = np.flatnonzero(force)
        assert t[touched[0]] <= start < t[touched[0]] + sample_time
        assert t[touched[-1]] < start + 0.002 <= t[touched[-1]] + sample_time
        assert np.abs(force).max() == pytest.approx(0.01 / 0.002)
    assert not tip_force(MoveConfig(0.5, 1.0, 2.0), t, sample_time).any()
    assert not tip_force(None, t, sample_time).any()
