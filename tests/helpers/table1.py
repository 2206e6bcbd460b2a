"""The arm of the paper's Table 1 (Ju et al., JVE 2015), for configs written by tests.

A config must give every physical parameter of the arm (``plant:`` has no defaults), so a
test that varies something else starts from these values.
"""

from __future__ import annotations

import copy
from typing import Any

from tflm_codegen.config.plant import PlantConfig

__all__ = ["PLANT", "PLANT_YAML", "plant_config", "with_plant"]

PLANT: dict[str, float] = {
    "length": 0.635,             # L_b m
    "density": 7850.0,           # rho_b kg/m^3
    "area": 2.83e-5,             # A_b m^2
    "youngs_modulus": 197e9,     # E_b Pa
    "second_moment": 6.3617e-11,  # I_b m^4 (a 6 mm round rod)
    "slider_mass": 0.5,          # m_b kg
    "payload_mass": 0.2,         # m_t kg
    "guide_friction": 2.0,       # v_c N s/m
    "structural_damping": 0.01,  # mu_s N s/m^2
}
"""``plant:`` of Table 1 (SI)."""

PLANT_YAML = "plant: {" + ", ".join(f"{k}: {v!r}" for k, v in PLANT.items()) + "}\n"
"""The same as one line of YAML."""


def plant_config(**changes: float) -> PlantConfig:
    """:class:`PlantConfig` of Table 1 with ``changes``."""
    return PlantConfig(**{**PLANT, **changes})


def with_plant(raw: dict[str, Any]) -> dict[str, Any]:
    """A copy of the config mapping ``raw`` whose ``plant:`` starts from Table 1."""
    result = copy.deepcopy(raw)
    result["plant"] = {**PLANT, **(result.get("plant") or {})}
    return result
