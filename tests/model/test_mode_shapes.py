"""The loaded mode basis: exact modes of the clamped beam carrying its payload."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg

from helpers.table1 import plant_config
from tflm_codegen.config.plant import ModelConfig, PlantConfig
from tflm_codegen.model.fe_plant import FEPlant
from tflm_codegen.model.modal import build_model
from tflm_codegen.model.mode_shapes import clamped_roots, mode_shapes

PLANT = plant_config()
POINTS = [0.2, 0.4, 0.5]


def _fe_locked_modes(plant: PlantConfig, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Slider-locked FE frequencies (Hz) and shape ratios w(x)/w(L) at POINTS (40 elements)."""
    fe = FEPlant(plant, 0.001, elements=40)
    w2, vectors = scipy.linalg.eigh(fe.stiffness_matrix[1:, 1:], fe.mass_matrix[1:, 1:])
    values = fe.deflection_row([*POINTS, plant.length])[:, 1:] @ vectors[:, :count]
    return np.sqrt(w2[:count]) / (2 * np.pi), values[:-1] / values[-1]


@pytest.mark.parametrize("payload", [0.0, 0.1, 0.2, 0.4])
def test_loaded_frequencies_and_shape_ratios_match_the_fe_plant(payload: float) -> None:
    """Slider locked and slider free, first 3 modes: within 0.5 % of the FE plant (the
    issue's bound; measured ~1e-5, the FE discretization error)."""
    plant = replace(PLANT, payload_mass=payload)
    fe_hz, fe_ratio = _fe_locked_modes(plant, 3)
    model = build_model(plant, ModelConfig(modes=3, basis="loaded"))
    assert model.natural_frequencies / (2 * np.pi) == pytest.approx(fe_hz, rel=5e-3)
    shapes = model.mode_shapes([*POINTS, plant.length])
    assert shapes[:-1] / shapes[-1] == pytest.approx(fe_ratio, rel=5e-3)
    free = FEPlant(plant, 0.001, elements=40).natural_frequencies_hz(3)
    assert model.frequencies_hz() == pytest.approx(free, rel=5e-3)


def test_loaded_basis_without_payload_is_the_cantilever_basis() -> None:
    loaded = mode_shapes("loaded", 4, PLANT.length, PLANT.mass_per_length, 0.0)
    cantilever = mode_shapes("cantilever", 4, PLANT.length, PLANT.mass_per_length, 0.2)
    x = np.linspace(0.0, PLANT.length, 9)
    assert loaded.beta == pytest.approx(cantilever.beta, rel=1e-12)
    assert loaded(x) == pytest.approx(cantilever(x), abs=1e-10)


def test_loaded_shapes_meet_the_tip_mass_boundary_conditions() -> None:
    """φ(0) = φ'(0) = 0, φ''(L) = 0 and EI φ'''(L) = -m_t ω² φ(L), i.e.
    φ'''(L) = -(m_t/ρA) β⁴ φ(L) (finite differences; the shapes are analytic)."""
    shapes = mode_shapes("loaded", 4, PLANT.length, PLANT.mass_per_length, PLANT.payload_mass)
    beta, L, h = shapes.beta, PLANT.length, 1e-3
    mu = PLANT.payload_mass / PLANT.mass_per_length

    def f(x: float) -> np.ndarray:
        return shapes(x)[0]

    tip = f(L)
    second = (-f(L + 2 * h) + 16 * f(L + h) - 30 * f(L) + 16 * f(L - h) - f(L - 2 * h)) / (
        12 * h**2)
    third = (-f(L + 3 * h) + 8 * f(L + 2 * h) - 13 * f(L + h) + 13 * f(L - h)
             - 8 * f(L - 2 * h) + f(L - 3 * h)) / (8 * h**3)
    scale = beta**3 * np.abs(tip) * np.maximum(1.0, mu * beta)
    assert np.abs(f(0.0)).max() < 1e-12
    assert np.abs(second / (beta**2 * np.abs(tip))).max() < 1e-4
    assert np.abs((third + mu * beta**4 * tip) / scale).max() < 1e-3


def test_loaded_shapes_are_orthonormal_in_the_loaded_mass() -> None:
    """∫φ_iφ_j + μ φ_i(L)φ_j(L) = δ_ij, so the consistent model's modal mass is ρA I."""
    shapes = mode_shapes("loaded", 6, PLANT.length, PLANT.mass_per_length, PLANT.payload_mass)
    mu = PLANT.payload_mass / PLANT.mass_per_length
    tip = shapes(PLANT.length)[0]
    assert shapes.gram() + mu * np.outer(tip, tip) == pytest.approx(np.eye(6), abs=1e-9)
    assert np.all(tip > 0)
    model = build_model(PLANT, ModelConfig(modes=6, basis="loaded"))
    assert model.M[1:, 1:] == pytest.approx(PLANT.mass_per_length * np.eye(6), abs=1e-12)


def test_roots_of_the_tip_mass_frequency_equation() -> None:
    """Each root solves 1 + cos cosh + r βL (cos sinh − sin cosh) = 0; roots fall as r grows."""
    for ratio in (0.0, 0.5, 1.42, 10.0):
        roots = clamped_roots(5, ratio)
        b = roots
        residual = 1 + np.cos(b) * np.cosh(b) + ratio * b * (np.cos(b) * np.sinh(b)
                                                            - np.sin(b) * np.cosh(b))
        assert np.abs(residual / np.cosh(b)).max() < 1e-9
        assert np.all(np.diff(roots) > 2.0)
    assert np.all(clamped_roots(5, 1.0) < clamped_roots(5, 0.0))
