"""The ``gains.yaml`` configuration: loading, validation and the typed result.

All physical values are SI (m, kg, N, s, Pa). Every validation failure raises
:class:`~tflm_codegen.errors.ConfigError` naming the dotted key path, what is wrong and
what is allowed; nothing is partially accepted. Each section has its module
(:mod:`~tflm_codegen.config.plant`, :mod:`~tflm_codegen.config.observer`,
:mod:`~tflm_codegen.config.scenario`, :mod:`~tflm_codegen.config.tuning`,
:mod:`~tflm_codegen.config.can`, :mod:`~tflm_codegen.config.pil`); this one holds the whole
document. The schema (keys, units, docs, defaults, ranges) is the dataclasses' field
settings (:mod:`~tflm_codegen.schema`); those of the ``can:`` map are the fields of
:mod:`~tflm_codegen.can.settings`.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from tflm_codegen.can.settings import CanConfig
from tflm_codegen.config.can import parse_can
from tflm_codegen.config.motion import motion_values
from tflm_codegen.config.name import check_name
from tflm_codegen.config.observer import ObserverConfig, parse_observer
from tflm_codegen.config.pil import PilConfig, parse_pil
from tflm_codegen.config.plant import ModelConfig, PlantConfig, parse_model, parse_plant
from tflm_codegen.config.scenario import ScenarioConfig, parse_scenario
from tflm_codegen.config.section import Section
from tflm_codegen.config.tuning import TuningConfig, parse_tuning
from tflm_codegen.config.yaml_loader import load_yaml
from tflm_codegen.errors import ConfigError
from tflm_codegen.schema import setting

__all__ = ["Config", "load_config", "parse_config"]

@dataclass(frozen=True, kw_only=True)
class Config:
    """A validated ``gains.yaml``: one frozen dataclass per section, values in SI units.

    Every key, its unit and default: docs/configuration.md.

    Attributes
    ----------
    name : str
        Prefix of the generated C (``name``).
    plant : PlantConfig
        The arm the observer is designed for (``plant:``).
    model : ModelConfig
        The assumed-modes model: modes, basis, formulation, force disturbance (``model:``).
    observer : ObserverConfig
        Sample time, points x_l, the gains or how to get them, sensor noise (``observer:``).
    scenario : ScenarioConfig
        The move, controller, noise and truth plant of the checked scenario (``scenario:``).
    tuning : TuningConfig
        The MPGA search and its scenario set (``tuning:``).
    can : CanConfig
        The CAN map (``can:``).
    pil : PilConfig
        What the processor-in-the-loop profile is judged against (``pil:``).
    """

    name: str = setting("string", "prefix of the generated C", default="tflm")
    plant: PlantConfig = setting("section", "the arm the observer is designed for",
                                 of=(PlantConfig,))
    model: ModelConfig = setting("section", "the assumed-modes model", of=(ModelConfig,))
    observer: ObserverConfig = setting("section", "sample time, points, gains, sensor noise",
                                       of=(ObserverConfig,))
    scenario: ScenarioConfig = setting("section", "the checked closed-loop scenario",
                                       of=(ScenarioConfig,))
    tuning: TuningConfig = setting("section", "the MPGA search and its scenario set",
                                   of=(TuningConfig,))
    can: CanConfig = setting("section", "the CAN map", default_factory=CanConfig,
                             of=(CanConfig,))
    pil: PilConfig = setting("section", "what the PIL profile is judged against",
                             default_factory=PilConfig, of=(PilConfig,))

    @property
    def truth_plant(self) -> PlantConfig:
        """The arm the scenario simulates (the FE truth plant): ``scenario.truth`` when
        given, else ``plant`` (the arm the observer is designed for)."""
        return self.scenario.truth or self.plant

    @property
    def state_dim(self) -> int:
        """Observer state dimension nx (see :attr:`ModelConfig.state_dim`)."""
        return self.model.state_dim

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict of every value (tuples as lists), sorted by key when dumped.

        Motions (``scenario.move``, ``tuning.scenarios.moves``) are their YAML mappings
        without the keys at their defaults (:func:`~tflm_codegen.config.motion.motion_values`):
        a plain trapezoid move keeps the config hash it had before the newer keys.
        """
        values = asdict(self)
        # a config without a gain schedule, a tip-sensor bias state or a tip-sensor offset
        # keeps the hash it had before those keys
        if self.observer.schedule is None:
            del values["observer"]["schedule"]
        if not self.model.tip_bias:
            del values["model"]["tip_bias"]
            for kalman in (values["observer"]["kalman"],
                           (values["observer"].get("schedule") or {}).get("slow")):
                if kalman is not None:
                    del kalman["tip_bias_drift"]
        if self.scenario.noise.tip_offset == 0.0:
            del values["scenario"]["noise"]["tip_offset"]
        if self.scenario.move is not None:
            values["scenario"]["move"] = motion_values(self.scenario.move)
        scenarios = self.tuning.scenarios
        if scenarios is not None and scenarios.moves is not None:
            values["tuning"]["scenarios"]["moves"] = [motion_values(m) for m in scenarios.moves]
        return json.loads(json.dumps(values))

    @property
    def config_hash(self) -> str:
        """SHA-256 (hex) of the canonical JSON of the validated values.

        Formatting and comments of the YAML do not change it; any value does, except the
        ``tuning`` settings (they say how K_p was searched, not what the observer is), the
        ``pil`` settings (what the processor-in-the-loop profile is judged against) and
        ``scenario.truth`` (the simulated arm, not what the firmware is: a log recorded
        with ``hil`` from a truth override carries the hash of the config without it).
        """
        values = self.to_dict()
        del values["tuning"], values["pil"], values["scenario"]["truth"]
        canonical = json.dumps(values, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()


def load_config(path: str | Path) -> Config:
    """Read and validate a ``gains.yaml`` file.

    Raises
    ------
    ConfigError
        The file is unreadable, is not valid YAML (the message gives line and column) or
        holds an invalid value.
    """
    return parse_config(load_yaml(path))


def parse_config(raw: Any) -> Config:
    """Validate an already-parsed YAML document (a mapping) into a :class:`Config`."""
    top = Section.of(raw, "", Config)
    name = top.value("name")
    check_name(name)
    plant = parse_plant(top.part("plant"))
    model = parse_model(top.part("model"))
    observer = parse_observer(top.part("observer"), plant, model)
    scenario = parse_scenario(top.part("scenario"), plant, observer.sample_time)
    if scenario.duration < observer.sample_time:
        raise ConfigError("scenario.duration", f"{scenario.duration} s is shorter than one sample",
                          f"at least observer.sample_time = {observer.sample_time} s is allowed")
    _check_truth_length(scenario, observer)
    tuning = parse_tuning(top.part("tuning"), plant, observer, scenario, model.state_dim)
    can = parse_can(top.part("can"), observer.points, observer.sample_time)
    return Config(name=name, plant=plant, model=model, observer=observer, scenario=scenario,
                  tuning=tuning, can=can, pil=parse_pil(top.part("pil")))


def _check_truth_length(scenario: ScenarioConfig, observer: ObserverConfig) -> None:
    """Every ``observer.points`` x_l (m) must lie on the simulated arm (``scenario.truth``)."""
    farthest = max(observer.points)
    if scenario.truth is not None and scenario.truth.length < farthest:
        raise ConfigError("scenario.truth.length", f"{scenario.truth.length:g} m does not "
                          "reach every observer.points x_l", f"a length >= {farthest:g} m "
                          "(the farthest point) is allowed")
