"""Batched simulation of many observers against the stepwise recursion and the L0 reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tflm_codegen.config.document import load_config
from tflm_codegen.design.discretize import spectral_radius
from tflm_codegen.design.observer import design_observer
from tflm_codegen.sim import batch as batch_module
from tflm_codegen.sim.batch import batch_error_sums, simulate_batch

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_section4.yaml"
"""The paper's observer: spectral radius 0.997, the slowest test of the blocked algorithm."""


def _stable_observers(count: int, nx: int, seed: int) -> tuple[np.ndarray, ...]:
    """Random observers with spectral radius 0.9..0.999 and clustered slow modes."""
    rng = np.random.default_rng(seed)
    Phi = np.eye(nx) + 0.05 * rng.standard_normal((count, nx, nx))
    Phi *= (rng.uniform(0.9, 0.999, count) / spectral_radius(Phi))[:, None, None]
    return Phi, rng.standard_normal((count, nx)), rng.standard_normal((count, nx, 2))


def _stepwise(Phi: np.ndarray, Gamma_u: np.ndarray, Gamma_y: np.ndarray, u: np.ndarray,
              y: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """x[k+1] = Φ x[k] + Γ_u u[k] + Γ_y y[k], one matrix-vector product per sample."""
    xs = [x0]
    for k in range(u.size):
        xs.append(Phi @ xs[-1] + Gamma_u * u[k] + Gamma_y @ y[k])
    return np.array(xs)


@pytest.mark.parametrize("steps", [0, 1, 15, 16, 17, 31, 200])
def test_simulate_batch_equals_the_stepwise_recursion(steps: int) -> None:
    """Every block-length edge case: N + 1 below, at and above multiples of the block."""
    Phi, Gu, Gy = _stable_observers(5, 4, seed=steps)
    rng = np.random.default_rng(100 + steps)
    u, y, x0 = rng.standard_normal(steps), rng.standard_normal((steps, 2)), rng.standard_normal(4)
    xs = simulate_batch(Phi, Gu, Gy, u, y, x0)
    assert xs.shape == (5, steps + 1, 4)
    for p in range(5):
        ref = _stepwise(Phi[p], Gu[p], Gy[p], u, y, x0)
        assert np.abs(xs[p] - ref).max() <= 1e-13 * np.abs(ref).max()


def test_simulate_batch_rows_give_the_outputs_of_the_states() -> None:
    Phi, Gu, Gy = _stable_observers(3, 6, seed=7)
    rng = np.random.default_rng(8)
    u, y = rng.standard_normal(500), rng.standard_normal((500, 2))
    rows = rng.standard_normal((2, 6))
    states = simulate_batch(Phi, Gu, Gy, u, y, np.zeros(6))
    outputs = simulate_batch(Phi, Gu, Gy, u, y, np.zeros(6), rows=rows)
    assert outputs.shape == (3, 501, 2)
    assert np.abs(outputs - states @ rows.T).max() <= 1e-13 * np.abs(outputs).max()


def test_simulate_batch_matches_the_l0_reference_on_the_scenario() -> None:
    """The shipped observer over 2.5 s (2500 samples, radius 0.997): same trajectory."""
    design = design_observer(load_config(EXAMPLE))
    d = design.discrete
    rng = np.random.default_rng(3)
    u = 20.0 * rng.standard_normal(2500)
    y = np.column_stack((np.linspace(0.3, 0.9, 2500), 1e-3 * rng.standard_normal(2500)))
    ref = d.simulate(u, y, np.zeros(4))
    xs = simulate_batch(d.Phi[None], d.Gamma_u[None], d.Gamma_y[None], u, y, np.zeros(4))[0]
    assert np.all(np.abs(xs - ref).max(axis=0) <= 1e-12 * np.abs(ref).max(axis=0))


def test_stacked_scenarios_equal_one_scenario_at_a_time() -> None:
    """S input sequences with their own x0: the same as S separate runs."""
    Phi, Gu, Gy = _stable_observers(4, 5, seed=11)
    rng = np.random.default_rng(12)
    u, y, x0 = (rng.standard_normal((3, 301)), rng.standard_normal((3, 301, 2)),
                rng.standard_normal((3, 5)))
    rows = rng.standard_normal((2, 5))
    stacked = simulate_batch(Phi, Gu, Gy, u, y, x0, rows=rows)
    assert stacked.shape == (4, 3, 302, 2)
    for s in range(3):
        single = simulate_batch(Phi, Gu, Gy, u[s], y[s], x0[s], rows=rows)
        assert np.abs(stacked[:, s] - single).max() <= 1e-13 * np.abs(single).max()
        for p in range(4):
            ref = _stepwise(Phi[p], Gu[p], Gy[p], u[s], y[s], x0[s]) @ rows.T
            assert np.abs(stacked[p, s] - ref).max() <= 1e-12 * np.abs(ref).max()


@pytest.mark.parametrize(("chunk_values", "start"), [(10**9, 40), (3000, 40), (3000, 0)])
def test_error_sums_are_the_sums_over_the_simulated_outputs(
        monkeypatch: pytest.MonkeyPatch, chunk_values: int, start: int) -> None:
    """Σ e² and Σ |e| over samples start..M-1 of the outputs against a target, per observer,
    scenario and row (the scored window starts inside a block, ends one sample before the
    last output); one chunk of scenarios, and one scenario per chunk."""
    monkeypatch.setattr(batch_module, "_CHUNK_VALUES", chunk_values)
    Phi, Gu, Gy = _stable_observers(4, 5, seed=21)
    rng = np.random.default_rng(22)
    u, y, x0 = (rng.standard_normal((3, 250)), rng.standard_normal((3, 250, 2)),
                rng.standard_normal((3, 5)))
    rows = rng.standard_normal((2, 5))
    target = rng.standard_normal((3, 250, 2))
    outputs = simulate_batch(Phi, Gu, Gy, u, y, x0, rows=rows)
    errors = target[None, :, start:] - outputs[:, :, start:250]
    squares = batch_error_sums(Phi, Gu, Gy, u, y, x0, rows, target, start, power=2)
    magnitudes = batch_error_sums(Phi, Gu, Gy, u, y, x0, rows, target, start, power=1)
    assert squares.shape == magnitudes.shape == (4, 3, 2)
    assert squares == pytest.approx((errors**2).sum(axis=2), rel=1e-12)
    assert magnitudes == pytest.approx(np.abs(errors).sum(axis=2), rel=1e-12)
