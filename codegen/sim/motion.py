"""Reference motions of the closed-loop scenario (the motions of :mod:`tflm_codegen.config.motion`).

Every profile is given relative to the start position at times t >= 0 (s): position (m,
from 0), velocity (m/s) and acceleration (m/s²), each the exact derivative of the one
before (the feed-forward uses the acceleration):

* :func:`trapezoid`: piecewise-constant acceleration ±a (velocity continuous);
* :func:`s_curve`: piecewise-constant jerk ±j in seven phases (acceleration continuous):
  jerk up to the peak acceleration, hold it, jerk down to the peak velocity, cruise, and
  the mirror image to rest at the distance;
* :func:`point_to_point`: one of those per leg, legs alternating in direction with a dwell
  at rest between them (:func:`move_duration`);
* :func:`scan`: the logarithmic chirp z = A e(t) sin φ(t), with instantaneous frequency
  f(t) = f₀ (f₁/f₀)^(t/D) over the scenario duration D and the fade-in
  e = s − sin(2π s)/(2π), s = t/t_fade on [0, t_fade] (1 after; e, ė and ë continuous);
  t_fade is one period of f₀ but at most :data:`SCAN_FADE_SHARE` of D;
* a tap: the reference rests (zeros) and :func:`tip_force` is the pulse on the tip.
"""

from __future__ import annotations

import math

import numpy as np

from tflm_codegen.config.motion import Motion, MoveConfig, ScanConfig, TapConfig

__all__ = ["SCAN_FADE_SHARE", "motion_profile", "move_duration", "point_to_point", "s_curve",
           "scan", "tip_force", "trapezoid"]

SCAN_FADE_SHARE = 0.1
"""Longest fade-in of a scan, as a share of the scenario duration."""

Profile = tuple[np.ndarray, np.ndarray, np.ndarray]
"""Position (m), velocity (m/s) and acceleration (m/s²) at the requested times."""


def _trapezoid_times(distance: float, velocity: float, acceleration: float
                     ) -> tuple[float, float, float]:
    """Ramp time (s), peak velocity (m/s) and cruise time (s) of a trapezoid over
    ``distance`` >= 0."""
    ramp = min(velocity / acceleration, np.sqrt(distance / acceleration))
    peak = acceleration * ramp
    return ramp, peak, distance / peak - ramp


def trapezoid(t: np.ndarray, distance: float, velocity: float, acceleration: float
              ) -> Profile:
    """Position (m, from 0), velocity (m/s) and acceleration (m/s²) of a trapezoid move.

    Accelerate at ``acceleration`` to ``velocity``, cruise, decelerate, rest at
    ``distance`` (signed); a triangle when the distance does not allow the velocity.
    """
    sign, d = np.sign(distance), abs(distance)
    ramp, peak, cruise = _trapezoid_times(d, velocity, acceleration)
    t1, t2, t3 = ramp, ramp + cruise, 2.0 * ramp + cruise
    a = np.select([t < t1, t < t2, t < t3], [acceleration, 0.0, -acceleration], 0.0)
    before = np.clip(t, 0.0, t1)
    during = np.clip(t - t1, 0.0, cruise)
    braking = np.clip(t - t2, 0.0, ramp)
    position = (0.5 * acceleration * before**2 + peak * during
                + peak * braking - 0.5 * acceleration * braking**2)
    v = acceleration * before - acceleration * braking
    return sign * position, sign * v, sign * a


def _s_curve_phases(distance: float, velocity: float, acceleration: float, jerk: float
                    ) -> list[tuple[float, float]]:
    """(duration s, jerk m/s³) of the seven phases of an S-curve over ``distance`` > 0."""
    # the peak velocity of a move without cruise: v (v/a + a/j) = d while the acceleration
    # limit is reached (d >= 2 a³/j²), else 2 v sqrt(v/j) = d
    if distance >= 2.0 * acceleration**3 / jerk**2:
        reachable = 0.5 * (math.sqrt(acceleration**4 / jerk**2 + 4.0 * distance * acceleration)
                           - acceleration**2 / jerk)
    else:
        reachable = (0.25 * distance**2 * jerk) ** (1.0 / 3.0)
    peak_velocity = min(velocity, reachable)
    peak_acceleration = min(acceleration, math.sqrt(peak_velocity * jerk))
    ramp = peak_acceleration / jerk
    hold = max(0.0, peak_velocity / peak_acceleration - ramp)
    cruise = max(0.0, distance / peak_velocity - (2.0 * ramp + hold))
    return [(ramp, jerk), (hold, 0.0), (ramp, -jerk), (cruise, 0.0),
            (ramp, -jerk), (hold, 0.0), (ramp, jerk)]


def s_curve(t: np.ndarray, distance: float, velocity: float, acceleration: float,
            jerk: float) -> Profile:
    """Position (m, from 0), velocity (m/s) and acceleration (m/s²) of a jerk-limited move.

    From rest to rest at ``distance`` (signed) with |v| <= ``velocity``, |a| <=
    ``acceleration`` and |da/dt| = ``jerk`` or 0: the acceleration ramps at ±jerk to its
    peak (the limit, or less when the velocity or distance is reached first), holds,
    ramps back; cruise; the mirror image. After the end it rests at exactly ``distance``.
    """
    phases = _s_curve_phases(abs(distance), velocity, acceleration, jerk)
    starts = np.concatenate(([0.0], np.cumsum([duration for duration, _ in phases])))
    jerks = np.array([j for _, j in phases] + [0.0])
    p0, v0, a0 = np.zeros(starts.size), np.zeros(starts.size), np.zeros(starts.size)
    for i, (duration, phase_jerk) in enumerate(phases):
        p0[i + 1] = (p0[i] + v0[i] * duration + a0[i] * duration**2 / 2.0
                     + phase_jerk * duration**3 / 6.0)
        v0[i + 1] = v0[i] + a0[i] * duration + phase_jerk * duration**2 / 2.0
        a0[i + 1] = a0[i] + phase_jerk * duration
    p0[-1], v0[-1], a0[-1] = abs(distance), 0.0, 0.0
    t = np.asarray(t, dtype=float)
    phase = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(phases))
    tau = np.where(phase < len(phases), np.maximum(t - starts[phase], 0.0), 0.0)
    j = jerks[phase]
    position = p0[phase] + v0[phase] * tau + a0[phase] * tau**2 / 2.0 + j * tau**3 / 6.0
    v = v0[phase] + a0[phase] * tau + j * tau**2 / 2.0
    a = a0[phase] + j * tau
    sign = np.sign(distance)
    return sign * position, sign * v, sign * a


def _leg(t: np.ndarray, move: MoveConfig) -> Profile:
    """One leg of ``move``: its trapezoid, or its S-curve with ``jerk``."""
    if move.jerk is None:
        return trapezoid(t, move.distance, move.velocity, move.acceleration)
    return s_curve(t, move.distance, move.velocity, move.acceleration, move.jerk)


def _leg_duration(move: MoveConfig) -> float:
    d = abs(move.distance)
    if move.jerk is None:
        ramp, _, cruise = _trapezoid_times(d, move.velocity, move.acceleration)
        return 2.0 * ramp + cruise
    return sum(duration for duration, _ in _s_curve_phases(d, move.velocity, move.acceleration,
                                                           move.jerk))


def move_duration(move: MoveConfig) -> float:
    """Time (s) from the start to rest after the last leg, dwells between legs included."""
    return move.legs * _leg_duration(move) + (move.legs - 1) * move.dwell


def point_to_point(t: np.ndarray, move: MoveConfig) -> Profile:
    """The reference of a point-to-point move (m from the start, m/s, m/s²).

    Leg i (from 0) starts at i (leg duration + ``dwell``) s and goes ``distance`` forward
    for even i, back for odd i; one leg is :func:`trapezoid` (or :func:`s_curve`) itself.
    """
    if move.legs == 1:
        return _leg(t, move)
    t = np.asarray(t, dtype=float)
    period = _leg_duration(move) + move.dwell
    total = [np.zeros(t.shape) for _ in range(3)]
    for i in range(move.legs):
        local = t - i * period
        started = local >= 0.0
        sign = 1.0 if i % 2 == 0 else -1.0
        for sum_, part in zip(total, _leg(np.maximum(local, 0.0), move), strict=True):
            sum_ += np.where(started, sign * part, 0.0)
    return total[0], total[1], total[2]


def _fade_in(t: np.ndarray, length: float) -> Profile:
    """e, de/dt and d²e/dt² of the fade-in s − sin(2π s)/(2π), s = t / ``length`` <= 1."""
    s = np.clip(t / length, 0.0, 1.0)
    fading = t < length
    angle = 2.0 * np.pi * s
    e = np.where(fading, s - np.sin(angle) / (2.0 * np.pi), 1.0)
    de = np.where(fading, (1.0 - np.cos(angle)) / length, 0.0)
    dde = np.where(fading, 2.0 * np.pi * np.sin(angle) / length**2, 0.0)
    return e, de, dde


def scan(t: np.ndarray, motion: ScanConfig, duration: float) -> Profile:
    """The chirp of a scan over ``duration`` s (m about the start, m/s, m/s²; module doc)."""
    t = np.asarray(t, dtype=float)
    f0, ratio = motion.start_frequency, motion.end_frequency / motion.start_frequency
    rate = math.log(ratio) / duration                       # d ln f / dt, 1/s
    growth = np.exp(rate * t)                               # f(t) / f0
    phase = 2.0 * np.pi * f0 * (growth - 1.0) / rate
    d_phase = 2.0 * np.pi * f0 * growth
    dd_phase = rate * d_phase
    e, de, dde = _fade_in(t, min(1.0 / f0, SCAN_FADE_SHARE * duration))
    sin, cos = np.sin(phase), np.cos(phase)
    amplitude = motion.amplitude
    position = amplitude * e * sin
    velocity = amplitude * (de * sin + e * d_phase * cos)
    acceleration = amplitude * (dde * sin + 2.0 * de * d_phase * cos
                                + e * (dd_phase * cos - d_phase**2 * sin))
    return position, velocity, acceleration


def motion_profile(motion: Motion, t: np.ndarray, duration: float) -> Profile:
    """The reference of ``motion`` relative to the start (m, m/s, m/s²) at ``t`` (s).

    ``duration`` is the scenario's (s): a scan sweeps over it.
    """
    if isinstance(motion, MoveConfig):
        return point_to_point(t, motion)
    if isinstance(motion, ScanConfig):
        return scan(t, motion, duration)
    rest = np.zeros(np.shape(t))
    return rest, rest.copy(), rest.copy()


def tip_force(motion: Motion | None, t: np.ndarray, sample_time: float) -> np.ndarray:
    """Force (N) on the tip held over each sample [t_k, t_k + T): the tap's pulse.

    Each sample holds the pulse's mean over it (impulse / width times the overlap of
    [t_k, t_k + T) with [time, time + width), over T), so the samples carry the whole
    impulse however the pulse and the samples are aligned. Zero for other motions.
    """
    t = np.asarray(t, dtype=float)
    if not isinstance(motion, TapConfig):
        return np.zeros(t.shape)
    overlap = np.clip(np.minimum(t + sample_time, motion.time + motion.width)
                      - np.maximum(t, motion.time), 0.0, None)
    return motion.impulse / motion.width * overlap / sample_time
