"""The ``scenario:`` section: the simulation of paper section 4 and its sensor noise."""

from __future__ import annotations

from dataclasses import dataclass, field

from tflm_codegen.config.section import Section

__all__ = ["NoiseConfig", "ScenarioConfig", "parse_scenario"]


@dataclass(frozen=True)
class NoiseConfig:
    """Zero-mean Gaussian sensor noise of the scenario (standard deviations in m) and its seed."""

    slider_position: float = 0.0
    tip_deflection: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class ScenarioConfig:
    """The simulation of paper section 4.

    The plant starts at rest with the slider at ``initial_offset`` (m); the observers start
    at zero. A PD position controller (``controller_stiffness`` N/m,
    ``controller_damping`` N s/m, plus rigid-body feed-forward) tracks a move from the
    start position with a uniform-acceleration phase (``acceleration`` m/s^2 for
    ``acceleration_time`` s) followed by constant velocity until ``duration`` s.
    """

    duration: float = 2.5
    initial_offset: float = 0.3
    acceleration: float = 1.0
    acceleration_time: float = 0.25
    controller_stiffness: float = 400.0
    controller_damping: float = 40.0
    noise: NoiseConfig = field(default_factory=NoiseConfig)


def parse_scenario(sec: Section) -> ScenarioConfig:
    d = ScenarioConfig()
    ctrl = sec.section("controller", {"stiffness", "damping"})
    noise = sec.section("noise", {"slider_position", "tip_deflection", "seed"})
    return ScenarioConfig(
        duration=sec.number("duration", d.duration, minimum=0.0, strict=True, maximum=60.0),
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
