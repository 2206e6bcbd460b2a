"""The ``gains.yaml`` configuration: loading, validation and the typed result.

All physical values are SI (m, kg, N, s, Pa). Every validation failure raises
:class:`~codegen.errors.ConfigError` naming the dotted key path, what is wrong and what
is allowed; nothing is partially accepted.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from codegen.can_map import CAN_KEYS, CanConfig, parse_can
from codegen.errors import ConfigError
from codegen.mpga import MPGASettings

__all__ = [
    "MAX_MODES",
    "Config",
    "ModelConfig",
    "NoiseConfig",
    "ObserverConfig",
    "PlantConfig",
    "RiccatiConfig",
    "ScenarioConfig",
    "TuningConfig",
    "load_config",
    "load_yaml",
    "parse_config",
]

MAX_MODES = 6
FORMULATIONS = ("consistent", "paper")
OBJECTIVES = ("tip", "points")
DEFAULT_BOUND = 2000.0
"""Default MPGA search box of every K_p element: [-DEFAULT_BOUND, DEFAULT_BOUND] (1/s per m)."""
_NAME_PATTERN = re.compile(r"[a-z][a-z0-9_]*")


@dataclass(frozen=True)
class PlantConfig:
    """Physical parameters of the arm (paper Table 1 and eq. 3–5).

    Attributes
    ----------
    length : float
        Beam length L_b in m.
    density : float
        Beam density rho_b in kg/m^3.
    area : float
        Beam cross-section A_b in m^2.
    youngs_modulus : float
        E_b in Pa.
    second_moment : float
        Area moment I_b in m^4.
    slider_mass, payload_mass : float
        m_b and m_t in kg (payload may be 0).
    guide_friction : float
        Viscous slider friction v_c in N s/m (may be 0).
    structural_damping : float
        mu_s in N s/m^2: distributed damping force per unit length per unit
        deflection velocity (eq. 5); may be 0.
    coulomb_friction : float
        Coulomb slider friction in N; truth plant only (the observer model is linear).
    fe_elements : int
        Number of Hermite beam elements of the truth plant.
    """

    length: float = 0.635
    density: float = 7850.0
    area: float = 2.83e-5
    youngs_modulus: float = 197e9
    second_moment: float = 6.3617e-11
    slider_mass: float = 0.5
    payload_mass: float = 0.2
    guide_friction: float = 2.0
    structural_damping: float = 0.01
    coulomb_friction: float = 0.0
    fe_elements: int = 20

    @property
    def mass_per_length(self) -> float:
        """rho_b * A_b in kg/m."""
        return self.density * self.area

    @property
    def bending_stiffness(self) -> float:
        """E_b * I_b in N m^2."""
        return self.youngs_modulus * self.second_moment

    @property
    def total_mass(self) -> float:
        """Slider + beam + payload in kg (the rigid-body mass, paper's ``a``)."""
        return self.slider_mass + self.mass_per_length * self.length + self.payload_mass


@dataclass(frozen=True)
class ModelConfig:
    """Assumed-modes model settings: number of modes, formulation ``consistent`` or ``paper``."""

    modes: int = 1
    formulation: str = "consistent"


@dataclass(frozen=True)
class RiccatiConfig:
    """Weights of the observer Riccati equation (paper eq. 17).

    ``Q`` is the (2n+2, 2n+2) symmetric positive definite state weight, ``R`` the positive
    weight of the slider-position measurement.
    """

    Q: tuple[tuple[float, ...], ...]
    R: float


@dataclass(frozen=True)
class ObserverConfig:
    """Observer settings.

    Exactly one of ``K_e`` (explicit gain, 2n+2 values) and ``riccati`` is set.
    ``K_p`` is the tip-feedback gain of eq. 14 (all zeros: conventional observer).
    ``points`` are the x_l in m where the deflection is estimated.
    """

    sample_time: float
    points: tuple[float, ...]
    K_e: tuple[float, ...] | None
    riccati: RiccatiConfig | None
    K_p: tuple[float, ...]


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


@dataclass(frozen=True)
class TuningConfig:
    """Settings of the MPGA tuning of K_p (``tflm-codegen tune``, paper section 3, eq. 23).

    Attributes
    ----------
    lower, upper : tuple of float
        Search box of K_p, 2n+2 values each (state order, 1/s per m of tip deflection);
        ``lower[i] <= upper[i]`` (equal fixes that element).
    final_time : float
        t_f of eq. 23 in s (0 < t_f <= scenario.duration; default scenario.duration).
    mpga : MPGASettings
        Populations, individuals, crossover and mutation ranges, stall and maximum
        generations and seed of :func:`codegen.mpga.minimize` (``tune --seed`` overrides
        the seed).
    objective : str
        ``tip``: J = ∫ |w̃(L, t)| dt (eq. 23); ``points``: J = ∫ Σ_l |w̃(x_l, t)| dt over
        ``observer.points``; in m s, against the FE truth plant.
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    final_time: float
    mpga: MPGASettings = field(default_factory=MPGASettings)
    objective: str = "tip"


@dataclass(frozen=True)
class Config:
    """A validated ``gains.yaml``."""

    name: str
    plant: PlantConfig
    model: ModelConfig
    observer: ObserverConfig
    scenario: ScenarioConfig
    tuning: TuningConfig
    can: CanConfig = field(default_factory=CanConfig)

    @property
    def state_dim(self) -> int:
        """Observer state dimension 2n+2, ordered [Z, q_1..q_n, dZ/dt, dq_1/dt..dq_n/dt]."""
        return 2 * self.model.modes + 2

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict of every value (tuples as lists), sorted by key when dumped."""
        return json.loads(json.dumps(asdict(self)))

    @property
    def config_hash(self) -> str:
        """SHA-256 (hex) of the canonical JSON of the validated values.

        Formatting and comments of the YAML do not change it; any value does, except the
        ``tuning`` settings: they say how K_p was searched, not what the observer is.
        """
        values = self.to_dict()
        del values["tuning"]
        canonical = json.dumps(values, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats (``197e9`` is a float) and duplicate-key detection."""


_StrictLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def _construct_unique_mapping(loader: _StrictLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node)
        if key in seen:
            mark = key_node.start_mark
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", mark
            )
        seen.add(key)
    return loader.construct_mapping(node)


_StrictLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping
)


def load_config(path: str | Path) -> Config:
    """Read and validate a ``gains.yaml`` file.

    Raises
    ------
    ConfigError
        The file is unreadable, is not valid YAML (the message gives line and column) or
        holds an invalid value.
    """
    return parse_config(load_yaml(path))


def load_yaml(path: str | Path) -> Any:
    """Read a ``gains.yaml`` file into plain Python values, not yet validated.

    YAML 1.2 floats (``197e9``) and duplicate keys are errors as in :func:`load_config`.

    Raises
    ------
    ConfigError
        The file is unreadable or is not valid YAML.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), f"cannot be read ({exc.__class__.__name__})",
                          "a readable UTF-8 YAML file is allowed") from None
    try:
        raw = yaml.load(text, Loader=_StrictLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(str(path), f"YAML syntax error{where}: {problem}",
                          "well-formed YAML is allowed") from None
    return raw


def parse_config(raw: Any) -> Config:
    """Validate an already-parsed YAML document (a mapping) into a :class:`Config`."""
    top = _Section(raw, "", {"name", "plant", "model", "observer", "scenario", "tuning",
                                "can"})
    name = top.string("name", "tflm")
    if not _NAME_PATTERN.fullmatch(name):
        raise ConfigError("name", f"{name!r} is not a C identifier prefix",
                          "[a-z][a-z0-9_]* is allowed")
    plant = _parse_plant(top.section("plant", set(PlantConfig.__dataclass_fields__)))
    model = _parse_model(top.section("model", {"modes", "formulation"}))
    observer = _parse_observer(
        top.section("observer", {"sample_time", "points", "K_e", "riccati", "K_p"}),
        plant, model,
    )
    scenario = _parse_scenario(top.section("scenario", {
        "duration", "initial_offset", "acceleration", "acceleration_time", "controller", "noise",
    }))
    if scenario.duration < observer.sample_time:
        raise ConfigError("scenario.duration", f"{scenario.duration} s is shorter than one sample",
                          f"at least observer.sample_time = {observer.sample_time} s is allowed")
    tuning = _parse_tuning(top.section("tuning", _TUNING_KEYS), 2 * model.modes + 2,
                           scenario.duration, observer.sample_time)
    can = parse_can(top.section("can", CAN_KEYS), observer.points, observer.sample_time)
    return Config(name=name, plant=plant, model=model, observer=observer, scenario=scenario,
                  tuning=tuning, can=can)


def _parse_plant(sec: _Section) -> PlantConfig:
    d = PlantConfig()
    positive = ("length", "density", "area", "youngs_modulus", "second_moment", "slider_mass")
    nonneg = ("payload_mass", "guide_friction", "structural_damping", "coulomb_friction")
    values: dict[str, Any] = {k: sec.number(k, getattr(d, k), minimum=0.0, strict=True)
                              for k in positive}
    values.update({k: sec.number(k, getattr(d, k), minimum=0.0) for k in nonneg})
    values["fe_elements"] = sec.integer("fe_elements", d.fe_elements, 2, 200)
    return PlantConfig(**values)


def _parse_model(sec: _Section) -> ModelConfig:
    d = ModelConfig()
    modes = sec.integer("modes", d.modes, 1, MAX_MODES)
    formulation = sec.string("formulation", d.formulation)
    if formulation not in FORMULATIONS:
        raise ConfigError(sec.path("formulation"), f"{formulation!r} is not a formulation",
                          " or ".join(FORMULATIONS) + " is allowed")
    return ModelConfig(modes=modes, formulation=formulation)


def _parse_observer(sec: _Section, plant: PlantConfig, model: ModelConfig) -> ObserverConfig:
    nx = 2 * model.modes + 2
    sample_time = sec.number("sample_time", None, minimum=0.0, strict=True)
    if sample_time > 0.1:
        raise ConfigError(sec.path("sample_time"), f"{sample_time} s is too long for a vibration "
                          "observer", "0 < sample_time <= 0.1 s is allowed")
    points = sec.vector("points", None)
    if not points:
        raise ConfigError(sec.path("points"), "is empty", "1 to 16 positions in m are allowed")
    if len(points) > 16:
        raise ConfigError(sec.path("points"), f"has {len(points)} entries",
                          "1 to 16 positions in m are allowed")
    for i, x in enumerate(points):
        if not 0.0 <= x <= plant.length:
            raise ConfigError(sec.path(f"points[{i}]"), f"{x} m is outside the beam",
                              f"0 <= x_l <= plant.length = {plant.length} m is allowed")
    has_ke, has_riccati = sec.has("K_e"), sec.has("riccati")
    if has_ke == has_riccati:
        raise ConfigError(sec.path("K_e"), "both K_e and riccati given" if has_ke
                          else "neither K_e nor riccati given",
                          "exactly one of K_e (2*modes+2 values) and riccati {Q, R} is allowed")
    K_e = sec.vector("K_e", None, length=nx) if has_ke else None
    riccati = _parse_riccati(sec.section("riccati", {"Q", "R"}), nx) if has_riccati else None
    K_p = sec.vector("K_p", (0.0,) * nx, length=nx)
    return ObserverConfig(sample_time=sample_time, points=points, K_e=K_e, riccati=riccati,
                          K_p=K_p)


def _parse_riccati(sec: _Section, nx: int) -> RiccatiConfig:
    path = sec.path("Q")
    q_raw = sec.require("Q")
    if isinstance(q_raw, list) and q_raw and all(isinstance(r, list) for r in q_raw):
        rows = tuple(_Section.as_vector(r, f"{path}[{i}]", nx) for i, r in enumerate(q_raw))
        if len(rows) != nx:
            raise ConfigError(path, f"has {len(rows)} rows",
                              f"a {nx}x{nx} matrix or {nx} diagonal values is allowed")
        Q = np.array(rows)
        if not np.allclose(Q, Q.T, rtol=1e-12, atol=0.0):
            raise ConfigError(path, "is not symmetric", "a symmetric positive definite matrix "
                              "is allowed")
    else:
        Q = np.diag(_Section.as_vector(q_raw, path, nx))
    if np.linalg.eigvalsh(Q).min() <= 0.0:
        raise ConfigError(path, f"is not positive definite (smallest eigenvalue "
                          f"{np.linalg.eigvalsh(Q).min():.6g})",
                          "a positive definite weight (all diagonal values > 0) is allowed")
    R = sec.number("R", None)
    if R <= 0.0:
        raise ConfigError(sec.path("R"), f"{R} is not positive definite",
                          "a scalar R > 0 is allowed")
    return RiccatiConfig(Q=tuple(tuple(float(v) for v in row) for row in Q), R=R)


def _parse_scenario(sec: _Section) -> ScenarioConfig:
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


_TUNING_KEYS = {"populations", "individuals", "crossover_range", "mutation_range", "bounds",
                "stall_generations", "max_generations", "seed", "objective", "final_time"}


def _parse_tuning(sec: _Section, nx: int, duration: float, sample_time: float) -> TuningConfig:
    d = TuningConfig(lower=(), upper=(), final_time=duration)
    objective = sec.string("objective", d.objective)
    if objective not in OBJECTIVES:
        raise ConfigError(sec.path("objective"), f"{objective!r} is not an objective",
                          " or ".join(OBJECTIVES) + " is allowed")
    final_time = sec.number("final_time", duration, minimum=0.0, strict=True)
    if not sample_time <= final_time <= duration:
        raise ConfigError(sec.path("final_time"), f"{final_time:g} s is out of range",
                          f"observer.sample_time = {sample_time:g} s <= final_time <= "
                          f"scenario.duration = {duration:g} s is allowed")
    lower, upper = _parse_bounds(sec, nx)
    m = d.mpga
    mpga = MPGASettings(
        populations=sec.integer("populations", m.populations, 1, 100),
        individuals=sec.integer("individuals", m.individuals, 2, 1000),
        crossover_range=_parse_range(sec, "crossover_range", m.crossover_range, 0.0, 1.0),
        mutation_range=_parse_range(sec, "mutation_range", m.mutation_range, 0.0, 1.0),
        stall_generations=sec.integer("stall_generations", m.stall_generations, 1, 1000),
        max_generations=sec.integer("max_generations", m.max_generations, 1, 10000),
        seed=sec.integer("seed", m.seed, 0, 2**32 - 1),
    )
    return TuningConfig(lower=lower, upper=upper, final_time=final_time, mpga=mpga,
                        objective=objective)


def _parse_range(sec: _Section, key: str, default: tuple[float, float], lo: float,
                 hi: float) -> tuple[float, float]:
    """A pair [low, high] with lo <= low <= high <= hi."""
    allowed = f"a list [low, high] with {lo:g} <= low <= high <= {hi:g} is allowed"
    if not sec.has(key):
        return default
    value = sec.require(key)
    if not isinstance(value, list) or len(value) != 2:
        what = f"has {len(value)} values" if isinstance(value, list) else \
            f"is a {_type_name(value)}"
        raise ConfigError(sec.path(key), what, allowed)
    low, high = (_Section.as_number(v, sec.path(f"{key}[{i}]")) for i, v in enumerate(value))
    if not lo <= low <= high <= hi:
        raise ConfigError(sec.path(key), f"[{low:g}, {high:g}] is out of range", allowed)
    return low, high


def _parse_bounds(sec: _Section, nx: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """``bounds: [low, high]`` for every element, or ``{lower: [nx], upper: [nx]}``."""
    path = sec.path("bounds")
    raw = sec.require("bounds") if sec.has("bounds") else [-DEFAULT_BOUND, DEFAULT_BOUND]
    if isinstance(raw, dict):
        box = sec.section("bounds", {"lower", "upper"})
        lower, upper = box.vector("lower", None, length=nx), box.vector("upper", None, length=nx)
    elif isinstance(raw, list) and len(raw) == 2:
        low, high = (_Section.as_number(v, f"{path}[{i}]") for i, v in enumerate(raw))
        lower, upper = (low,) * nx, (high,) * nx
    else:
        what = f"has {len(raw)} values" if isinstance(raw, list) else f"is a {_type_name(raw)}"
        raise ConfigError(path, what, f"a list [low, high] for every K_p element or a mapping "
                          f"{{lower, upper}} of {nx} values each is allowed")
    for i, (low, high) in enumerate(zip(lower, upper, strict=True)):
        if low > high:
            where = f"{path}.lower[{i}]" if isinstance(raw, dict) else path
            raise ConfigError(where, f"lower {low:g} is above upper {high:g}",
                              "lower <= upper is allowed")
    return lower, upper


class _Section:
    """A mapping of the YAML document with its key path, read with typed accessors.

    Unknown keys are rejected on construction; each accessor names the full key path in
    its error.
    """

    def __init__(self, raw: Any, prefix: str, allowed: set[str]) -> None:
        where = prefix or "top level"
        if raw is None:
            raw = {}
        if not isinstance(raw, dict):
            raise ConfigError(where, f"is a {_type_name(raw)}", "a mapping of keys is allowed")
        for key in raw:
            if key not in allowed:
                raise ConfigError(self._join(prefix, str(key)), "unknown key",
                                  "keys allowed here: " + ", ".join(sorted(allowed)))
        self._raw = raw
        self._prefix = prefix

    @staticmethod
    def _join(prefix: str, key: str) -> str:
        return f"{prefix}.{key}" if prefix else key

    def path(self, key: str) -> str:
        """Dotted key path of ``key`` in this section."""
        return self._join(self._prefix, key)

    def has(self, key: str) -> bool:
        return key in self._raw

    def require(self, key: str) -> Any:
        if key not in self._raw:
            raise ConfigError(self.path(key), "is missing", "a value is required here")
        return self._raw[key]

    def section(self, key: str, allowed: set[str]) -> _Section:
        return _Section(self._raw.get(key), self.path(key), allowed)

    def string(self, key: str, default: str | None) -> str:
        value = self._raw.get(key, default) if default is not None else self.require(key)
        if not isinstance(value, str):
            raise ConfigError(self.path(key), f"is a {_type_name(value)}", "a string is allowed")
        return value

    def number(self, key: str, default: float | None, *, minimum: float | None = None,
               strict: bool = False, maximum: float | None = None) -> float:
        """A finite real; ``minimum`` is exclusive when ``strict``, else inclusive."""
        value = self._raw.get(key, default) if default is not None else self.require(key)
        return _Section.as_number(value, self.path(key), minimum=minimum, strict=strict,
                                  maximum=maximum)

    def integer(self, key: str, default: int, lo: int, hi: int) -> int:
        value = self._raw.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(self.path(key), f"is a {_type_name(value)}",
                              f"an integer {lo}..{hi} is allowed")
        if not lo <= value <= hi:
            raise ConfigError(self.path(key), f"{value} is out of range",
                              f"an integer {lo}..{hi} is allowed")
        return value

    def vector(self, key: str, default: tuple[float, ...] | None,
               length: int | None = None) -> tuple[float, ...]:
        if default is not None and key not in self._raw:
            return default
        return _Section.as_vector(self.require(key), self.path(key), length)

    @staticmethod
    def as_number(value: Any, path: str, *, minimum: float | None = None,
                  strict: bool = False, maximum: float | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(path, f"is a {_type_name(value)}", "a number is allowed")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(path, f"{value} is not finite", "a finite number is allowed")
        if minimum is not None and (value <= minimum if strict else value < minimum):
            bound = f"> {minimum:g}" if strict else f">= {minimum:g}"
            raise ConfigError(path, f"{value:g} is out of range", f"a number {bound} is allowed")
        if maximum is not None and value > maximum:
            raise ConfigError(path, f"{value:g} is out of range",
                              f"a number <= {maximum:g} is allowed")
        return value

    @staticmethod
    def as_vector(value: Any, path: str, length: int | None) -> tuple[float, ...]:
        expected = f"a list of {length} numbers" if length else "a list of numbers"
        if not isinstance(value, list):
            raise ConfigError(path, f"is a {_type_name(value)}", f"{expected} is allowed")
        if length is not None and len(value) != length:
            raise ConfigError(path, f"has {len(value)} values", f"{expected} "
                              "(2*modes+2, state order [Z, q_1..q_n, dZ, dq_1..dq_n]) is allowed")
        return tuple(_Section.as_number(v, f"{path}[{i}]") for i, v in enumerate(value))


def _type_name(value: Any) -> str:
    return {dict: "mapping", list: "list", str: "string", bool: "boolean",
            type(None): "null"}.get(type(value), type(value).__name__)
