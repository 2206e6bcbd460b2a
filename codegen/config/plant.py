"""The ``plant:`` and ``model:`` sections: the arm's physics and the assumed-modes model."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any, Literal, get_args

from tflm_codegen.config.section import Section
from tflm_codegen.errors import ConfigError

__all__ = ["BASES", "FORMULATIONS", "MAX_MODES", "MODEL_KEYS", "PHYSICAL_KEYS", "PLANT_KEYS",
           "Basis", "Formulation", "ModelConfig", "PlantConfig", "parse_model", "parse_plant",
           "parse_plant_override"]

MAX_MODES = 6
Formulation = Literal["consistent", "paper"]
"""The assumed-modes formulations (see :class:`ModelConfig`)."""
Basis = Literal["loaded", "cantilever"]
"""The mode bases (see :class:`ModelConfig`)."""
FORMULATIONS: tuple[Formulation, ...] = get_args(Formulation)
BASES: tuple[Basis, ...] = get_args(Basis)
MODEL_KEYS = {"modes", "formulation", "basis", "force_disturbance"}

PHYSICAL_KEYS: dict[str, str] = {
    "length": "the beam length L_b in m (> 0)",
    "density": "the beam density rho_b in kg/m^3 (> 0)",
    "area": "the beam cross-section A_b in m^2 (> 0)",
    "youngs_modulus": "the beam's Young's modulus E_b in Pa (> 0)",
    "second_moment": "the beam's area moment I_b in m^4 (> 0)",
    "slider_mass": "the slider mass m_b in kg (> 0)",
    "payload_mass": "the payload mass m_t in kg (>= 0)",
    "guide_friction": "the viscous guide friction v_c in N s/m (>= 0)",
    "structural_damping": "the structural damping mu_s in N s/m^2 (>= 0)",
}
"""The arm's physical parameters: required in ``plant:`` (no defaults: a forgotten key must
not give the observer of another arm), with what each one is."""

_POSITIVE = frozenset({"length", "density", "area", "youngs_modulus", "second_moment",
                       "slider_mass"})
"""The physical parameters that must be > 0 (the others may be 0)."""


@dataclass(frozen=True)
class PlantConfig:
    """Physical parameters of the arm (paper Table 1 and eq. 3–5), all SI.

    Every physical parameter is required; only ``coulomb_friction`` (truth plant only, 0:
    the paper's viscous guide) and the truth plant's mesh ``fe_elements`` have defaults.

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

    length: float
    density: float
    area: float
    youngs_modulus: float
    second_moment: float
    slider_mass: float
    payload_mass: float
    guide_friction: float
    structural_damping: float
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

    def with_values(self, values: Mapping[str, float]) -> PlantConfig:
        """This plant with the real-valued parameters ``values`` (field name -> value in the
        field's SI unit) replaced, e.g. the ones an identification fitted."""
        changes: dict[str, Any] = dict(values)          # field names known only at run time
        return replace(self, **changes)


PLANT_KEYS = tuple(PlantConfig.__dataclass_fields__)
"""The keys of ``plant:`` and of ``scenario.truth``: the fields of :class:`PlantConfig`, in
their order."""


@dataclass(frozen=True)
class ModelConfig:
    """Assumed-modes model settings (:mod:`tflm_codegen.model.modal`).

    Attributes
    ----------
    modes : int
        Assumed modes n (1..MAX_MODES).
    formulation : Formulation
        ``consistent`` (energies eq. 3–4, payload in every term) or ``paper`` (eq. 11 as
        printed; cantilever basis only).
    basis : Basis
        ``loaded``: modes of the clamped beam carrying its payload; ``cantilever``: the
        paper's eq. 2 (no tip mass).
    force_disturbance : bool
        Append the slider force disturbance d (N) to the state.
    """

    modes: int = 1
    formulation: Formulation = "consistent"
    basis: Basis = "loaded"
    force_disturbance: bool = False

    @property
    def state_dim(self) -> int:
        """nx = 2n+2, plus 1 with the force disturbance."""
        return 2 * self.modes + 2 + int(self.force_disturbance)


def parse_plant(sec: Section) -> PlantConfig:
    """Validate ``plant:``; every key of :data:`PHYSICAL_KEYS` is required.

    Raises
    ------
    ConfigError
        E.g. ``plant.payload_mass: is missing; the payload mass m_t in kg (>= 0) is
        required (no defaults for the arm; tflm-codegen init writes a complete config)``.
    """
    missing = [key for key in PHYSICAL_KEYS if not sec.has(key)]
    if missing:
        also = (f"; {', '.join(sec.path(k) for k in missing[1:])} missing too"
                if missing[1:] else "")
        raise ConfigError(sec.path(missing[0]), "is missing",
                          f"{PHYSICAL_KEYS[missing[0]]} is required (no defaults for the arm"
                          f"{also}; tflm-codegen init writes a complete config)")
    return _read_plant(sec, {**dict.fromkeys(PHYSICAL_KEYS),
                             "coulomb_friction": PlantConfig.coulomb_friction,
                             "fe_elements": PlantConfig.fe_elements})


def parse_plant_override(sec: Section, plant: PlantConfig) -> PlantConfig:
    """Validate a mapping of :data:`PLANT_KEYS` that overrides ``plant`` (``scenario.truth``).

    Every key is optional (a missing one keeps ``plant``'s value) and is validated as in
    ``plant:`` (:func:`parse_plant`), in the same units.

    Raises
    ------
    ConfigError
        E.g. ``scenario.truth.payload_mass: -0.1 is out of range; a number >= 0 is allowed``.
    """
    return _read_plant(sec, asdict(plant))


def _read_plant(sec: Section, defaults: dict[str, Any]) -> PlantConfig:
    """The :class:`PlantConfig` of ``sec`` under the one set of rules of the arm's values.

    Every value is a finite number >= 0 (> 0 for :data:`_POSITIVE`), ``fe_elements`` an
    integer 2..200. A key ``sec`` does not give takes ``defaults[key]`` (SI; None: the key
    is required).
    """
    values: dict[str, Any] = {k: sec.number(k, defaults[k], minimum=0.0, strict=k in _POSITIVE)
                              for k in PLANT_KEYS if k != "fe_elements"}
    values["fe_elements"] = sec.integer("fe_elements", defaults["fe_elements"], 2, 200)
    return PlantConfig(**values)


def parse_model(sec: Section) -> ModelConfig:
    d = ModelConfig()
    modes = sec.integer("modes", d.modes, 1, MAX_MODES)
    formulation = sec.choice("formulation", d.formulation, FORMULATIONS, "a formulation")
    basis = sec.choice("basis", d.basis, BASES, "a mode basis")
    if formulation == "paper" and basis != "cantilever":
        raise ConfigError(sec.path("formulation"), "paper (eq. 11 as printed) is written for "
                          f"the cantilever shapes, not the {basis} basis",
                          "formulation: paper with basis: cantilever, or formulation: "
                          "consistent is allowed")
    return ModelConfig(modes=modes, formulation=formulation, basis=basis,
                       force_disturbance=sec.boolean("force_disturbance", d.force_disturbance))
