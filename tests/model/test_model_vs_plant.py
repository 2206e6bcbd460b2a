"""The assumed-modes model against the FE truth plant (independent discretizations)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from helpers.table1 import plant_config
from tflm_codegen.config.plant import ModelConfig
from tflm_codegen.model.fe_plant import FEPlant
from tflm_codegen.model.modal import build_model

PLANT = plant_config()


def test_bare_cantilever_first_frequency_from_model_and_plant() -> None:
    """Payload 0, slider locked: f_1 = 1.8751^2/(2 pi L^2) sqrt(EI/(rho A)), both to 0.05 %."""
    bare = replace(PLANT, payload_mass=0.0)
    expected = 1.8751**2 / (2 * np.pi * bare.length**2) * np.sqrt(
        bare.bending_stiffness / bare.mass_per_length)
    model = build_model(bare, ModelConfig(modes=1, basis="cantilever"))
    assert model.natural_frequencies[0] / (2 * np.pi) == pytest.approx(expected, rel=5e-4)
    fe = FEPlant(bare, 0.001).natural_frequencies_hz(1, slider_locked=True)[0]
    assert fe == pytest.approx(expected, rel=5e-4)


@pytest.mark.parametrize("basis", ["cantilever", "loaded"])
def test_consistent_model_frequencies_are_rayleigh_ritz_upper_bounds_that_converge(
        basis: str) -> None:
    """Ritz (Poincaré separation): the k-th model frequency >= the k-th true one, and the
    first frequency falls monotonically to the plant's as modes are added. The FE plant
    (40 elements) stands in for the exact frequencies of the first three modes: its own
    error (~1e-8 relative) is far below the assumed-modes error measured here."""
    plant_hz = FEPlant(PLANT, 0.001, elements=40).natural_frequencies_hz(6)
    first_errors = []
    for modes in range(1, 7):
        model_hz = build_model(PLANT, ModelConfig(modes=modes, basis=basis)).frequencies_hz()
        # the FE plant is exact to ~1e-8 for the first three modes only; above, the loaded
        # basis can be closer to the exact beam than the 40-element mesh is
        low = slice(0, min(modes, 3))
        assert np.all(model_hz[low] >= plant_hz[low] * (1 - 1e-8))
        first_errors.append(model_hz[0] / plant_hz[0] - 1)
    assert np.all(np.diff(first_errors) <= 1e-12)
    if basis == "cantilever":
        assert first_errors[0] > 1e-2      # one clamped-free mode misses the payload's shape
        assert first_errors[-1] < 5e-4
    else:
        assert first_errors[0] < 2e-4      # the loaded mode carries the payload
        assert first_errors[-1] < 1e-7


def test_paper_formulation_is_not_a_ritz_model() -> None:
    """Eq. 11 as printed drops the payload from 11b: its first frequency is far off."""
    plant_hz = FEPlant(PLANT, 0.001).natural_frequencies_hz(1)[0]
    paper_hz = build_model(PLANT, ModelConfig(modes=1, formulation="paper",
                                              basis="cantilever")).frequencies_hz()[0]
    assert paper_hz > 2 * plant_hz
