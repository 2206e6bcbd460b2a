"""The ``scenario:`` section: the closed-loop simulation observers are judged on.

Two ways to give the motion: the paper's section 4 (``acceleration`` for
``acceleration_time``, then constant velocity), or ``move``: a motion of
:mod:`tflm_codegen.config.motion` (a point-to-point move, a scan or a tap). ``truth``
overrides ``plant:`` values for the simulated arm only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

from tflm_codegen.config.motion import KIND, MOTIONS, Motion, parse_motion
from tflm_codegen.config.plant import PlantConfig, parse_plant_override
from tflm_codegen.config.section import Section
from tflm_codegen.errors import ConfigError
from tflm_codegen.schema import setting

__all__ = ["OBSERVER_STARTS", "NoiseConfig", "ObserverStart", "ScenarioConfig",
           "parse_scenario"]

ObserverStart = Literal["measured", "zero"]
"""Where the observers start (see :class:`ScenarioConfig`)."""
OBSERVER_STARTS: tuple[ObserverStart, ...] = get_args(ObserverStart)


@dataclass(frozen=True)
class NoiseConfig:
    """Zero-mean Gaussian sensor noise of the scenario (standard deviations in m), its seed,
    and a constant offset of the tip-deflection sensor (its bias, m: the sensor reads
    ω(L) + tip_offset + noise)."""

    slider_position: float = setting("number", "sigma of the Z sensor noise", "m", default=0.0,
                                     minimum=0.0)
    tip_deflection: float = setting("number", "sigma of the tip-deflection sensor noise", "m",
                                    default=0.0, minimum=0.0)
    seed: int = setting("integer", "seed of the noise generator", default=0, minimum=0,
                        maximum=2**32 - 1)
    tip_offset: float = setting("number", "constant offset (bias) of the tip-deflection "
                                "sensor", "m", default=0.0, minimum=-1.0, maximum=1.0)


@dataclass(frozen=True)
class ScenarioConfig:
    """The closed-loop simulation (paper section 4, or a motion of its own).

    The plant starts at rest with the slider at ``initial_offset`` (m). The observers start
    at x̂ = [first measured Z, 0, ...] (``observer_start: measured``, as firmware would) or
    at x̂ = 0 (``zero``, the paper's initial disturbance). A PD position controller
    (``controller_stiffness`` N/m, ``controller_damping`` N s/m, the YAML's
    ``controller.stiffness`` and ``.damping``, plus rigid-body and friction feed-forward)
    tracks the move from the start position: the ``move`` motion when given
    (point-to-point, scan or tap), else a uniform-acceleration phase
    (``acceleration`` m/s^2 for ``acceleration_time`` s) followed by constant velocity,
    until ``duration`` s. Errors are scored from ``metrics_start`` s on.

    ``truth`` is the simulated arm (the FE truth plant) when it differs from ``plant:``,
    the arm the observer and the controller's feed-forward are designed for (e.g. a log
    recorded with ``hil`` from an arm carrying another payload); None: the simulated arm is
    ``plant:``.
    """

    duration: float = setting("number", "simulated time", "s", default=2.5, minimum=0.0,
                              strict=True, maximum=60.0)
    initial_offset: float = setting("number", "plant Z(0)", "m", default=0.3)
    acceleration: float = setting("number", "the paper's profile: acceleration", "m/s^2",
                                  default=1.0)
    acceleration_time: float = setting("number", "the paper's profile: uniform-acceleration "
                                       "phase", "s", default=0.25, minimum=0.0)
    controller_stiffness: float = setting("number", "PD position controller stiffness", "N/m",
                                          key="controller.stiffness", default=400.0,
                                          minimum=0.0, strict=True)
    controller_damping: float = setting("number", "PD position controller damping", "N s/m",
                                        key="controller.damping", default=40.0, minimum=0.0,
                                        strict=True)
    noise: NoiseConfig = setting("section", "sensor noise of the scenario",
                                 default_factory=NoiseConfig, of=(NoiseConfig,))
    move: Motion | None = setting("section", "a motion instead of the paper's profile",
                                  default=None, of=MOTIONS, tag=KIND)
    observer_start: ObserverStart = setting("choice", "where the observers start",
                                            default="measured", choices=OBSERVER_STARTS,
                                            what="an observer start")
    metrics_start: float = setting("number", "errors are scored from this time on", "s",
                                   default=0.0, minimum=0.0)
    truth: PlantConfig | None = setting("section", "the simulated arm, where it differs from "
                                        "plant:", default=None, of=(PlantConfig,))


def parse_scenario(sec: Section, plant: PlantConfig, sample_time: float) -> ScenarioConfig:
    """The ``scenario:`` section (of :class:`ScenarioConfig`); ``plant`` (``plant:``) gives
    the values ``truth`` does not override, ``sample_time`` (``observer.sample_time``, s)
    bounds a scan's frequencies."""
    ctrl = sec.group("controller")
    noise = sec.part("noise")
    duration = sec.value("duration")
    move = None
    if sec.has("move"):
        for key in ("acceleration", "acceleration_time"):
            if sec.has(key):
                raise ConfigError(sec.path(key), "is given with move",
                                  "either move (a point_to_point, scan or tap motion) or the "
                                  "paper's acceleration and acceleration_time is allowed")
        move = parse_motion(sec.require("move"), sec.path("move"), duration, sample_time)
    metrics_start = sec.value("metrics_start")
    if metrics_start >= duration:
        raise ConfigError(sec.path("metrics_start"), f"{metrics_start:g} s is not before the "
                          "end", f"0 <= metrics_start < duration = {duration:g} s is allowed")
    return ScenarioConfig(
        duration=duration,
        move=move,
        observer_start=sec.value("observer_start"),
        metrics_start=metrics_start,
        truth=parse_plant_override(sec.part("truth"), plant) if sec.has("truth") else None,
        initial_offset=sec.value("initial_offset"),
        acceleration=sec.value("acceleration"),
        acceleration_time=sec.value("acceleration_time"),
        controller_stiffness=ctrl.value("controller_stiffness"),
        controller_damping=ctrl.value("controller_damping"),
        noise=NoiseConfig(slider_position=noise.value("slider_position"),
                          tip_deflection=noise.value("tip_deflection"),
                          seed=noise.value("seed"),
                          tip_offset=noise.value("tip_offset")),
    )
