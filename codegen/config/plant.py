"""The ``plant:`` and ``model:`` sections: the arm's physics and the assumed-modes model."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, Literal, get_args

from tflm_codegen.config.section import Section
from tflm_codegen.errors import ConfigError
from tflm_codegen.schema import default_of, setting, setting_of

__all__ = ["BASES", "FORMULATIONS", "MAX_MODES", "PHYSICAL_KEYS", "PLANT_KEYS",
           "Basis", "Formulation", "ModelConfig", "PlantConfig", "parse_model", "parse_plant",
           "parse_plant_override"]

MAX_MODES = 6
Formulation = Literal["consistent", "paper"]
"""The assumed-modes formulations (see :class:`ModelConfig`)."""
Basis = Literal["loaded", "cantilever"]
"""The mode bases (see :class:`ModelConfig`)."""
FORMULATIONS: tuple[Formulation, ...] = get_args(Formulation)
BASES: tuple[Basis, ...] = get_args(Basis)


def _physical(doc: str, unit: str, strict: bool) -> Any:
    """A physical parameter of the arm: a number >= 0 (> 0 when ``strict``), required."""
    return setting("number", doc, unit, minimum=0.0, strict=strict)


@dataclass(frozen=True)
class PlantConfig:
    """Physical parameters of the arm (paper Table 1 and eq. 3–5), all SI.

    Every physical parameter (:data:`PHYSICAL_KEYS`) is required; only
    ``coulomb_friction`` (truth plant only, 0: the paper's viscous guide) and the truth
    plant's mesh ``fe_elements`` have defaults.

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

    length: float = _physical("beam length L_b", "m", True)
    density: float = _physical("beam density rho_b", "kg/m^3", True)
    area: float = _physical("beam cross-section A_b", "m^2", True)
    youngs_modulus: float = _physical("beam's Young's modulus E_b", "Pa", True)
    second_moment: float = _physical("beam's area moment I_b", "m^4", True)
    slider_mass: float = _physical("slider mass m_b", "kg", True)
    payload_mass: float = _physical("payload mass m_t", "kg", False)
    guide_friction: float = _physical("viscous guide friction v_c", "N s/m", False)
    structural_damping: float = _physical("structural damping mu_s", "N s/m^2", False)
    coulomb_friction: float = setting("number", "Coulomb slider friction (truth plant only)",
                                      "N", default=0.0, minimum=0.0)
    fe_elements: int = setting("integer", "Hermite elements of the FE truth plant",
                               default=20, minimum=2, maximum=200)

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
"""The fields of :class:`PlantConfig` (the keys of ``plant:`` and of ``scenario.truth``), in
their order."""

PHYSICAL_KEYS = tuple(k for k in PLANT_KEYS if default_of(PlantConfig, k) is None)
"""The arm's physical parameters: required in ``plant:`` (no defaults: a forgotten key must
not give the observer of another arm)."""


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
    tip_bias : bool
        Append the tip-sensor bias b (m) to the state: the tip sensor reads ω(L) + b (an
        offset or slow drift its data sheet states); ``observer.kalman`` gives it a random
        walk (``tip_bias_drift``).
    """

    modes: int = setting("integer", "assumed modes n", default=1, minimum=1,
                         maximum=MAX_MODES)
    formulation: Formulation = setting("choice", "assumed-modes formulation",
                                       default="consistent", choices=FORMULATIONS,
                                       what="a formulation")
    basis: Basis = setting("choice", "mode basis", default="loaded", choices=BASES,
                           what="a mode basis")
    force_disturbance: bool = setting("boolean", "append the slider force disturbance d "
                                      "(N) to the state", default=False)
    tip_bias: bool = setting("boolean", "append the tip-sensor bias b (m) to the state",
                             default=False)

    @property
    def state_dim(self) -> int:
        """nx = 2n+2, plus 1 with the force disturbance, plus 1 with the tip-sensor bias."""
        return 2 * self.modes + 2 + int(self.force_disturbance) + int(self.tip_bias)


def parse_plant(sec: Section) -> PlantConfig:
    """Validate ``plant:`` (a section of :class:`PlantConfig`); every key of
    :data:`PHYSICAL_KEYS` is required.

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
        s = setting_of(PlantConfig, missing[0])
        raise ConfigError(sec.path(missing[0]), "is missing",
                          f"the {s.doc} in {s.unit} ({'>' if s.strict else '>='} 0) is "
                          f"required (no defaults for the arm{also}; tflm-codegen init "
                          "writes a complete config)")
    return PlantConfig(**{k: sec.value(k) for k in PLANT_KEYS})


def parse_plant_override(sec: Section, plant: PlantConfig) -> PlantConfig:
    """Validate a mapping of :data:`PLANT_KEYS` that overrides ``plant`` (``scenario.truth``,
    a section of :class:`PlantConfig`).

    Every key is optional (a missing one keeps ``plant``'s value) and is validated as in
    ``plant:`` (:func:`parse_plant`), in the same units.

    Raises
    ------
    ConfigError
        E.g. ``scenario.truth.payload_mass: -0.1 is out of range; a number >= 0 is allowed``.
    """
    return PlantConfig(**{k: sec.value(k, getattr(plant, k)) for k in PLANT_KEYS})


def parse_model(sec: Section) -> ModelConfig:
    """Validate ``model:`` (a section of :class:`ModelConfig`)."""
    modes = sec.value("modes")
    formulation = sec.value("formulation")
    basis = sec.value("basis")
    if formulation == "paper" and basis != "cantilever":
        raise ConfigError(sec.path("formulation"), "paper (eq. 11 as printed) is written for "
                          f"the cantilever shapes, not the {basis} basis",
                          "formulation: paper with basis: cantilever, or formulation: "
                          "consistent is allowed")
    return ModelConfig(modes=modes, formulation=formulation, basis=basis,
                       force_disturbance=sec.value("force_disturbance"),
                       tip_bias=sec.value("tip_bias"))
