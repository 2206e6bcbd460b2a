"""The ``scenario:`` section: the closed-loop simulation observers are judged on.

Two ways to give the motion: the paper's section 4 (``acceleration`` for
``acceleration_time``, then constant velocity), or ``move``: a motion of
:mod:`tflm_codegen.config.motion` (a point-to-point move, a scan or a tap). ``truth``
overrides ``plant:`` values for the simulated arm only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, get_args

from tflm_codegen.config.motion import Motion, parse_motion
from tflm_codegen.config.plant import PLANT_KEYS, PlantConfig, parse_plant_override
from tflm_codegen.config.section import Section
from tflm_codegen.errors import ConfigError

__all__ = ["OBSERVER_STARTS", "SCENARIO_KEYS", "NoiseConfig", "ObserverStart", "ScenarioConfig",
           "parse_scenario"]

ObserverStart = Literal["measured", "zero"]
"""Where the observers start (see :class:`ScenarioConfig`)."""
OBSERVER_STARTS: tuple[ObserverStart, ...] = get_args(ObserverStart)
SCENARIO_KEYS = {"duration", "initial_offset", "acceleration", "acceleration_time", "move",
                 "controller", "noise", "observer_start", "metrics_start", "truth"}


@dataclass(frozen=True)
class NoiseConfig:
    """Zero-mean Gaussian sensor noise of the scenario (standard deviations in m) and its seed."""

    slider_position: float = 0.0
    tip_deflection: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class ScenarioConfig:
    """The closed-loop simulation (paper section 4, or a motion of its own).

    The plant starts at rest with the slider at ``initial_offset`` (m). The observers start
    at x̂ = [first measured Z, 0, ...] (``observer_start: measured``, as firmware would) or
    at x̂ = 0 (``zero``, the paper's initial disturbance). A PD position controller
    (``controller_stiffness`` N/m, ``controller_damping`` N s/m, plus rigid-body and
    friction feed-forward) tracks the move from the start position: the ``move`` motion
    when given (point-to-point, scan or tap), else a uniform-acceleration phase
    (``acceleration`` m/s^2 for ``acceleration_time`` s) followed by constant velocity,
    until ``duration`` s. Errors are scored from ``metrics_start`` s on.

    ``truth`` is the simulated arm (the FE truth plant) when it differs from ``plant:``,
    the arm the observer and the controller's feed-forward are designed for (e.g. a log
    recorded with ``hil`` from an arm carrying another payload); None: the simulated arm is
    ``plant:``.
    """

    duration: float = 2.5
    initial_offset: float = 0.3
    acceleration: float = 1.0
    acceleration_time: float = 0.25
    controller_stiffness: float = 400.0
    controller_damping: float = 40.0
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    move: Motion | None = None
    observer_start: ObserverStart = "measured"
    metrics_start: float = 0.0
    truth: PlantConfig | None = None


def parse_scenario(sec: Section, plant: PlantConfig, sample_time: float) -> ScenarioConfig:
    """The ``scenario:`` section; ``plant`` (``plant:``) gives the values ``truth`` does not
    override, ``sample_time`` (``observer.sample_time``, s) bounds a scan's frequencies."""
    d = ScenarioConfig()
    ctrl = sec.section("controller", {"stiffness", "damping"})
    noise = sec.section("noise", {"slider_position", "tip_deflection", "seed"})
    duration = sec.number("duration", d.duration, minimum=0.0, strict=True, maximum=60.0)
    move = None
    if sec.has("move"):
        for key in ("acceleration", "acceleration_time"):
            if sec.has(key):
                raise ConfigError(sec.path(key), "is given with move",
                                  "either move (a point_to_point, scan or tap motion) or the "
                                  "paper's acceleration and acceleration_time is allowed")
        move = parse_motion(sec.require("move"), sec.path("move"), duration, sample_time)
    metrics_start = sec.number("metrics_start", d.metrics_start, minimum=0.0)
    if metrics_start >= duration:
        raise ConfigError(sec.path("metrics_start"), f"{metrics_start:g} s is not before the "
                          "end", f"0 <= metrics_start < duration = {duration:g} s is allowed")
    return ScenarioConfig(
        duration=duration,
        move=move,
        observer_start=sec.choice("observer_start", d.observer_start, OBSERVER_STARTS,
                                  "an observer start"),
        metrics_start=metrics_start,
        truth=(parse_plant_override(sec.section("truth", set(PLANT_KEYS)), plant)
               if sec.has("truth") else None),
        initial_offset=sec.number("initial_offset", d.initial_offset),
        acceleration=sec.number("acceleration", d.acceleration),
        acceleration_time=sec.number("acceleration_time", d.acceleration_time, minimum=0.0),
        controller_stiffness=ctrl.number("stiffness", d.controller_stiffness, minimum=0.0,
                                         strict=True),
        controller_damping=ctrl.number("damping", d.controller_damping, minimum=0.0,
                                       strict=True),
        noise=NoiseConfig(
            slider_position=noise.number("slider_position", 0.0, minimum=0.0),
            tip_deflection=noise.number("tip_deflection", 0.0, minimum=0.0),
            seed=noise.integer("seed", 0, 0, 2**32 - 1),
        ),
    )
