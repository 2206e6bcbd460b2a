"""The experiment to record for ``identify`` (``tflm-codegen identify --plan``).

Back-and-forth trapezoid moves excite both beam modes (every step of the acceleration is a
jerk impulse that rings the second mode; the moves themselves swing the first) and sweep
the slider speed through every value up to the peak in both directions (the guide
friction's two terms grow differently with speed). The acceleration is the largest of
:data:`ACCELERATIONS` whose run keeps |w(L)| within :data:`RANGE_SHARE` of the CAN range of
``tip_deflection`` on the config's arm with its payload x0.5, x1 and x1.75 (simulated with
the config's controller: the back-and-forth moves can build the first mode up, so the peak
is not monotonic in the acceleration).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from tflm_codegen.config.document import Config
from tflm_codegen.config.motion import MoveConfig
from tflm_codegen.sim.scenario import simulate_truth

__all__ = ["ACCELERATIONS", "PLAN_DURATION_S", "RANGE_SHARE", "plan_move", "plan_text"]

PLAN_DURATION_S = 5.0
ACCELERATIONS = (30.0, 20.0, 15.0, 10.0, 7.0, 5.0, 3.0, 2.0)
"""Candidate peak accelerations of the plan, m/s², tried from the largest."""
RANGE_SHARE = 0.7
_DISTANCE = 0.4
_VELOCITY = 1.0
_DWELL = 0.2
_PAYLOAD_FACTORS = (0.5, 1.0, 1.75)


def plan_move(config: Config) -> MoveConfig:
    """The plan's move for ``config`` (module doc; the smallest candidate if none fits)."""
    limit = RANGE_SHARE * config.can.signals["tip_deflection"].maximum
    for acceleration in ACCELERATIONS:
        move = _move(acceleration)
        if all(_peak(config, move, factor) <= limit for factor in _PAYLOAD_FACTORS):
            return move
    return _move(ACCELERATIONS[-1])


def _move(acceleration: float) -> MoveConfig:
    leg = _DISTANCE / _VELOCITY + _VELOCITY / acceleration
    legs = int((PLAN_DURATION_S - 0.3) / (leg + _DWELL)) + 1
    return MoveConfig(_DISTANCE, _VELOCITY, acceleration, legs=legs, dwell=_DWELL)


def _peak(config: Config, move: MoveConfig, payload_factor: float) -> float:
    arm = replace(config.plant, payload_mass=config.plant.payload_mass * payload_factor)
    scenario = replace(config.scenario, duration=PLAN_DURATION_S, move=move, truth=arm,
                       initial_offset=0.0)
    return float(np.abs(simulate_truth(replace(config, scenario=scenario)).tip_deflection).max())


def plan_text(config: Config) -> str:
    """The plan as YAML text: comment lines and the ``scenario`` keys for ``hil`` (or the
    drive's own motion program)."""
    move = plan_move(config)
    return "\n".join([
        f"# Experiment for tflm-codegen identify ({config.name}): record {PLAN_DURATION_S:g} s",
        "# of Sensor frames (Z, w(L), force) starting with the arm at rest, the slider",
        f"# moving {move.legs} times {move.distance:g} m back and forth from where it starts "
        f"(peak {move.velocity:g} m/s,",
        f"# {move.acceleration:g} m/s^2, {move.dwell:g} s at rest between moves; a shorter "
        "guide: less distance,",
        "# as many moves). With tflm-codegen hil, put these keys in the config's scenario",
        "# section (and scenario.truth, the arm to simulate, when it is not the config's).",
        "scenario:",
        f"  duration: {PLAN_DURATION_S:g}",
        f"  move: {{kind: point_to_point, distance: {move.distance:g}, velocity: "
        f"{move.velocity:g}, acceleration: {move.acceleration:g}, legs: {move.legs}, "
        f"dwell: {move.dwell:g}}}",
        "",
    ])
