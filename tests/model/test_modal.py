"""Assumed-modes model (eq. 1–12): roots, shapes, matrices (cantilever basis: eq. 2)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from helpers.table1 import plant_config
from tflm_codegen.config.plant import ModelConfig
from tflm_codegen.model.modal import build_model
from tflm_codegen.model.mode_shapes import clamped_roots

PLANT = plant_config()
CANTILEVER = {"basis": "cantilever"}
# Textbook clamped-free roots of 1 + cos(x) cosh(x) = 0 (e.g. Blevins, Table 8-1).
TEXTBOOK_ROOTS = [1.87510407, 4.69409113, 7.85475744, 10.99554073, 14.13716839, 17.27875953]


def test_beta_roots_match_the_textbook_values() -> None:
    roots = clamped_roots(6)
    assert roots == pytest.approx(TEXTBOOK_ROOTS, abs=1e-8)
    assert np.abs(1 + np.cos(roots) * np.cosh(roots)).max() < 1e-6


def _derivative(f, x: float, order: int, h: float = 1e-3) -> np.ndarray:
    """Central finite difference of a vector-valued f (4th-order accurate stencils)."""
    if order == 1:
        return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)
    if order == 2:
        return (-f(x + 2 * h) + 16 * f(x + h) - 30 * f(x) + 16 * f(x - h) - f(x - 2 * h)) / (
            12 * h**2)
    return (-f(x + 3 * h) + 8 * f(x + 2 * h) - 13 * f(x + h) + 13 * f(x - h)
            - 8 * f(x - 2 * h) + f(x - 3 * h)) / (8 * h**3)


def test_mode_shapes_satisfy_clamped_free_boundary_conditions() -> None:
    """w(0) = w'(0) = 0, w''(L) = w'''(L) = 0 (shapes are analytic, so extend past [0, L])."""
    model = build_model(PLANT, ModelConfig(modes=4, **CANTILEVER))
    L = PLANT.length

    def shapes(x: float) -> np.ndarray:
        return model.mode_shapes(x)[0]

    scale = model.beta**2 * np.abs(model.tip_values)
    assert np.abs(shapes(0.0)).max() < 1e-12
    assert np.abs(_derivative(shapes, 0.0, 1) / (model.beta * model.tip_values)).max() < 1e-6
    assert np.abs(_derivative(shapes, L, 2) / scale).max() < 1e-5
    assert np.abs(_derivative(shapes, L, 3, h=1e-3) / (scale * model.beta)).max() < 1e-4


def test_mode_shapes_are_orthonormal_with_positive_tip_and_textbook_tip_values() -> None:
    model = build_model(PLANT, ModelConfig(modes=6, **CANTILEVER))
    x, w = np.polynomial.legendre.leggauss(200)
    x = 0.5 * PLANT.length * (x + 1)
    w = 0.5 * PLANT.length * w
    shapes = model.mode_shapes(x)
    gram = shapes.T @ (w[:, None] * shapes)
    assert gram == pytest.approx(np.eye(6), abs=1e-9)
    assert np.all(model.tip_values > 0)
    assert model.tip_values == pytest.approx(2 / np.sqrt(PLANT.length), rel=1e-9)
    assert model.modal_masses == pytest.approx(PLANT.mass_per_length * (w @ shapes), rel=1e-9)


def test_bare_cantilever_frequency_with_locked_slider() -> None:
    """Payload 0, slider locked: f_1 = 1.8751^2/(2 pi L^2) sqrt(EI/(rho A)) to 0.05 %."""
    bare = replace(PLANT, payload_mass=0.0)
    expected = 1.8751**2 / (2 * np.pi * bare.length**2) * np.sqrt(
        bare.bending_stiffness / bare.mass_per_length)
    for formulation in ("consistent", "paper"):
        model = build_model(bare, ModelConfig(modes=3, formulation=formulation, **CANTILEVER))
        locked = np.linalg.eigvals(np.linalg.solve(model.M[1:, 1:], -model.K[1:, 1:])).real
        f1 = np.sqrt(np.sort(locked)[0]) / (2 * np.pi)
        assert f1 == pytest.approx(expected, rel=5e-4)


def test_matrices_of_both_formulations() -> None:
    n = 3
    rho_a = PLANT.mass_per_length
    cons = build_model(PLANT, ModelConfig(modes=n, formulation="consistent", **CANTILEVER))
    paper = build_model(PLANT, ModelConfig(modes=n, formulation="paper", **CANTILEVER))
    b = cons.modal_masses + PLANT.payload_mass * cons.tip_values
    # eq. 12 coefficients: a, b_i, c, d_i, e, g_i
    for model in (cons, paper):
        assert model.M[0, 0] == pytest.approx(PLANT.slider_mass + rho_a * PLANT.length
                                              + PLANT.payload_mass)
        assert model.M[0, 1:] == pytest.approx(b)
        assert np.diag(model.K) == pytest.approx(
            np.concatenate(([0.0], -rho_a * model.natural_frequencies**2)))
        assert model.N == pytest.approx(
            np.diag([-PLANT.guide_friction] + [-PLANT.structural_damping] * n), abs=1e-12)
    assert paper.M[1:, 0] == pytest.approx(paper.modal_masses)  # eq. 11b: m_i, no payload
    assert paper.M[1:, 1:] == pytest.approx(rho_a * np.eye(n))
    assert cons.M == pytest.approx(cons.M.T)                      # symmetric
    assert np.linalg.eigvalsh(cons.M).min() > 0
    assert cons.M[1:, 1:] == pytest.approx(
        rho_a * np.eye(n) + PLANT.payload_mass * np.outer(cons.tip_values, cons.tip_values),
        abs=1e-12)


def test_paper_formulation_needs_the_cantilever_basis() -> None:
    with pytest.raises(ValueError, match="cantilever"):
        build_model(PLANT, ModelConfig(modes=1, formulation="paper", basis="loaded"))


@pytest.mark.parametrize("basis", ["cantilever", "loaded"])
def test_force_disturbance_state_acts_like_the_force(basis: str) -> None:
    """x = [.., d]: dd/dt = 0 and d enters every acceleration exactly as F does."""
    plain = build_model(PLANT, ModelConfig(modes=2, basis=basis))
    model = build_model(PLANT, ModelConfig(modes=2, basis=basis, force_disturbance=True))
    assert model.state_dim == plain.state_dim + 1 == 7
    assert model.A[:6, :6] == pytest.approx(plain.A)
    assert model.A[:6, 6] == pytest.approx(plain.B)
    assert model.A[6] == pytest.approx(np.zeros(7))
    assert model.B == pytest.approx(np.concatenate((plain.B, [0.0])))
    assert model.tip_row == pytest.approx(np.concatenate((plain.tip_row, [0.0])))
    assert model.state_order.endswith(", d]")


@pytest.mark.parametrize("basis", ["cantilever", "loaded"])
def test_state_space_form_of_eq_12(basis: str) -> None:
    model = build_model(PLANT, ModelConfig(modes=2, basis=basis))
    n1 = 3
    assert model.A[:n1, :n1] == pytest.approx(np.zeros((n1, n1)))
    assert model.A[:n1, n1:] == pytest.approx(np.eye(n1))
    assert model.M @ model.A[n1:, :n1] == pytest.approx(model.K, abs=1e-9)
    assert model.M @ model.A[n1:, n1:] == pytest.approx(model.N)
    assert model.M @ model.B[n1:] == pytest.approx([1.0, 0.0, 0.0])
    assert model.B[:n1] == pytest.approx(np.zeros(n1))
    # one rigid-body mode at zero, every other eigenvalue damped
    eig = np.linalg.eigvals(model.A)
    assert np.sum(np.abs(eig) < 1e-9) == 1
    assert np.all(eig.real[np.abs(eig) >= 1e-9] < 0)


def test_output_rows() -> None:
    model = build_model(PLANT, ModelConfig(modes=2))
    x = np.array([0.1, -0.02, 0.003, 0.5, 0.1, 0.2])
    assert model.slider_row @ x == 0.1
    assert model.velocity_row @ x == 0.5
    assert model.tip_row @ x == pytest.approx(model.tip_values @ x[1:3])
    rows = model.deflection_rows([0.0, 0.3])
    assert rows @ x == pytest.approx([0.0, model.mode_shapes(0.3)[0] @ x[1:3]])
