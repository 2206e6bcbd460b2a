"""Tests of the finite-element truth plant (tflm_codegen.model.fe_plant)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from helpers.table1 import plant_config
from tflm_codegen.config.plant import PlantConfig
from tflm_codegen.errors import DesignError
from tflm_codegen.model.fe_plant import MAX_SUBSTEPS, V_EPS, FEPlant

DT = 1e-3
CANTILEVER_BETA_L = np.array([1.8751040687, 4.6940911330, 7.8547574382])
PLANT = plant_config()
UNDAMPED = dataclasses.replace(PLANT, guide_friction=0.0, structural_damping=0.0)


def _frequency_scale(plant: PlantConfig) -> float:
    """f = (βL)² * scale in Hz for a uniform clamped beam."""
    return math.sqrt(plant.bending_stiffness / plant.mass_per_length) / (
        2.0 * math.pi * plant.length**2)


def _hermite_frequency_tolerance(beta_l: np.ndarray, elements: int) -> np.ndarray:
    """Relative frequency-error bound of Hermite cubic elements with consistent mass.

    The leading eigenvalue error is (β h)^4 / 720, i.e. (β h)^4 / 1440 in frequency; the
    bound is the eigenvalue figure, a factor 2 margin on the leading term.
    """
    return (beta_l / elements) ** 4 / 720.0


def _tip_mass_roots(mass_ratio: float, count: int) -> np.ndarray:
    """First βL roots of the clamped beam with a tip mass (mass_ratio = m_t / (ρ A L))."""

    def equation(b: float) -> float:
        return (1.0 + math.cos(b) * math.cosh(b)
                + mass_ratio * b * (math.cos(b) * math.sinh(b) - math.sin(b) * math.cosh(b)))

    grid = np.linspace(0.05, 15.0, 3000)
    values = [equation(b) for b in grid]
    brackets = [(a, b) for a, b, fa, fb in zip(grid, grid[1:], values, values[1:], strict=False)
                if fa * fb < 0.0]
    return np.array([brentq(equation, a, b, xtol=1e-14) for a, b in brackets[:count]])


def _discrete_matrices(fe: FEPlant) -> tuple[np.ndarray, np.ndarray]:
    """(Φ, Γ) of a friction-free plant, read back from ``step`` (it is linear)."""
    m = 2 * fe.n_dof
    phi = np.column_stack([fe.step(column, 0.0) for column in np.eye(m)])
    return phi, fe.step(np.zeros(m), 1.0)


def _energy(fe: FEPlant, state: np.ndarray) -> float:
    q, qdot = state[: fe.n_dof], state[fe.n_dof:]
    return 0.5 * qdot @ fe.mass_matrix @ qdot + 0.5 * q @ fe.stiffness_matrix @ q


def _tip_load_shape(fe: FEPlant, load: float) -> np.ndarray:
    """q of the slider-locked beam under a static tip load (N), Z = 0."""
    f = np.zeros(fe.n_dof)
    f[fe.n_dof - 2] = load
    q = np.zeros(fe.n_dof)
    q[1:] = np.linalg.solve(fe.stiffness_matrix[1:, 1:], f[1:])
    return q


def _rigid_motion(fe: FEPlant, velocity: float) -> np.ndarray:
    """Undeformed state at Z = 0 translating at ``velocity`` m/s."""
    state = fe.initial_state(0.0)
    state[fe.n_dof] = velocity
    return state


def test_matrix_structure():
    fe = FEPlant(PLANT, DT, elements=7)
    M, K, C = fe.mass_matrix, fe.stiffness_matrix, fe.damping_matrix
    assert fe.n_dof == 15
    assert FEPlant(PLANT, DT).n_dof == 1 + 2 * PLANT.fe_elements
    for matrix in (M, K, C):
        assert matrix.shape == (15, 15)
        np.testing.assert_allclose(matrix, matrix.T, rtol=0, atol=1e-12 * abs(matrix).max())
    assert np.linalg.eigvalsh(M).min() > 0.0
    assert M[0, 0] == pytest.approx(PLANT.total_mass, rel=1e-14)
    assert not K[0].any() and not K[:, 0].any()
    # Z row r = ∫ρA N dx + m_t e: r @ q = ∫ρA w dx + m_t w(L), exact for the cubic tip-load
    # shape w = P x² (3L − x) / (6EI) (P = 1 N)
    ei, length = PLANT.bending_stiffness, PLANT.length
    expected = (PLANT.mass_per_length * length**4 / (8.0 * ei)
                + PLANT.payload_mass * length**3 / (3.0 * ei))
    assert M[0] @ _tip_load_shape(fe, 1.0) == pytest.approx(expected, rel=1e-12)
    tip = np.zeros(15)
    tip[13] = 1.0
    beam_mass = M[1:, 1:] - PLANT.payload_mass * np.outer(tip[1:], tip[1:])
    np.testing.assert_allclose(C[1:, 1:], PLANT.structural_damping / PLANT.mass_per_length
                               * beam_mass, rtol=1e-13, atol=0)
    assert C[0, 0] == PLANT.guide_friction and not C[0, 1:].any()


def test_bare_cantilever_frequencies():
    plant = dataclasses.replace(PLANT, payload_mass=0.0)
    fe = FEPlant(plant, DT)
    exact = CANTILEVER_BETA_L**2 * _frequency_scale(plant)
    fem = fe.natural_frequencies_hz(3, slider_locked=True)
    error = fem / exact - 1.0
    # measured (20 elements): 5.4e-8, 2.1e-6, 1.6e-5
    assert error[0] < 5e-4
    assert np.all(error > 0.0)
    assert np.all(error < _hermite_frequency_tolerance(CANTILEVER_BETA_L, fe.n_dof // 2))


def test_tip_mass_cantilever_frequencies():
    fe = FEPlant(PLANT, DT)
    ratio = PLANT.payload_mass / (PLANT.mass_per_length * PLANT.length)
    beta_l = _tip_mass_roots(ratio, 3)
    assert beta_l[0] < CANTILEVER_BETA_L[0]
    exact = beta_l**2 * _frequency_scale(PLANT)
    error = fe.natural_frequencies_hz(3, slider_locked=True) / exact - 1.0
    # measured: 1.4e-9, 1.0e-6, 1.1e-5
    assert np.all(error > 0.0)
    assert np.all(error < _hermite_frequency_tolerance(beta_l, 20))


def test_mesh_convergence():
    plant = dataclasses.replace(PLANT, payload_mass=0.0)
    exact = CANTILEVER_BETA_L[0] ** 2 * _frequency_scale(plant)
    errors = np.array([FEPlant(plant, DT, elements=ne).natural_frequencies_hz(1, True)[0]
                       for ne in (2, 4, 8, 16)]) / exact - 1.0
    # measured: 4.8e-4, 3.3e-5, 2.1e-6, 1.3e-7 (order 4)
    assert np.all(errors > 0.0)
    assert np.all(np.diff(errors) < 0.0)
    assert np.all(np.log2(errors[:-1] / errors[1:]) > 3.5)


def test_free_slider_excludes_rigid_mode():
    fe = FEPlant(PLANT, DT, elements=10)
    eigenvalues = scipy.linalg.eigh(fe.stiffness_matrix, fe.mass_matrix, eigvals_only=True)
    first_flexible = (2.0 * np.pi * fe.natural_frequencies_hz(1)[0]) ** 2
    assert np.sum(np.abs(eigenvalues) < 1e-8 * first_flexible) == 1
    free = fe.natural_frequencies_hz(20)
    np.testing.assert_allclose(free, np.sqrt(eigenvalues[1:]) / (2.0 * np.pi), rtol=1e-12)
    locked = fe.natural_frequencies_hz(3, slider_locked=True)
    # interlacing: releasing the slider raises each flexible frequency (4.86 vs 3.99 Hz)
    assert np.all(free[:3] > locked)
    heavy = FEPlant(dataclasses.replace(PLANT, slider_mass=1e6), DT, elements=10)
    np.testing.assert_allclose(heavy.natural_frequencies_hz(3), locked, rtol=1e-5)
    with pytest.raises(ValueError):
        fe.natural_frequencies_hz(21)


def test_tip_load_static_deflection():
    fe = FEPlant(PLANT, DT, elements=5)
    load, ei, length = 2.0, PLANT.bending_stiffness, PLANT.length
    q = _tip_load_shape(fe, load)
    assert fe.deflection_row(length) @ q == pytest.approx(load * length**3 / (3.0 * ei),
                                                          rel=1e-12)
    # the exact shape P x² (3L − x) / (6EI) is cubic: Hermite interpolation is exact everywhere
    x = np.linspace(0.0, length, 23)
    np.testing.assert_allclose(fe.deflection_row(x) @ q,
                               load * x**2 * (3.0 * length - x) / (6.0 * ei),
                               rtol=1e-11, atol=1e-16)


def test_steady_acceleration_deflection():
    """Constant force on the free slider: the beam settles to the inertial-load static shape."""
    plant = dataclasses.replace(PLANT, guide_friction=0.0, structural_damping=20.0)
    fe = FEPlant(plant, DT)
    force, samples = 1.0, 3000
    states = fe.simulate(np.full(samples, force), 0.0)
    accel = force / plant.total_mass
    ei, length = plant.bending_stiffness, plant.length
    expected = -accel * (plant.mass_per_length * length**4 / (8.0 * ei)
                         + plant.payload_mass * length**3 / (3.0 * ei))
    tip = fe.outputs(states[-1], [length]).deflection[0]
    assert tip == pytest.approx(expected, rel=1e-8)  # measured 5e-11
    assert states[-1, fe.n_dof] == pytest.approx(accel * samples * DT, rel=1e-10)


def test_step_is_stable():
    for plant in (PLANT, UNDAMPED):
        fe = FEPlant(plant, DT)
        assert fe.substeps == 1
        phi, _ = _discrete_matrices(fe)
        assert np.abs(np.linalg.eigvals(phi)).max() <= 1.0 + 1e-12


def test_undamped_energy_and_momentum_conserved():
    fe = FEPlant(UNDAMPED, DT)
    n = fe.n_dof
    state = fe.initial_state(0.0)
    state[:n] = _tip_load_shape(fe, 1.0)
    state[n] = 0.05
    state[n + 3] = 0.01  # a spike of element-level velocity excites the stiff modes
    energy0 = _energy(fe, state)
    row = fe.mass_matrix[0]
    momentum0, centre0 = row @ state[n:], row @ state[:n]
    steps = 10000
    for _ in range(steps):
        state = fe.step(state, 0.0)
    # measured after 10 s: energy 2.6e-10, momentum 2.1e-11, centre of mass 2.7e-13 relative
    assert _energy(fe, state) == pytest.approx(energy0, rel=1e-8)
    assert row @ state[n:] == pytest.approx(momentum0, rel=1e-9)
    # the centre of mass (M[0] @ q / total mass) moves uniformly
    assert row @ state[:n] == pytest.approx(centre0 + momentum0 * steps * DT, rel=1e-10)


def test_zero_friction_matches_exact_zoh():
    fe = FEPlant(PLANT, DT, elements=8)
    samples, force = 200, 1.5
    n = fe.n_dof
    states = fe.simulate(np.full(samples, force), 0.3)
    solved = np.linalg.solve(fe.mass_matrix, np.column_stack(
        [fe.stiffness_matrix, fe.damping_matrix, np.eye(n)[0]]))
    augmented = np.zeros((2 * n + 1, 2 * n + 1))
    augmented[:n, n:2 * n] = np.eye(n)
    augmented[n:2 * n] = -solved
    augmented[n:2 * n, 2 * n] *= -1.0
    # one exponential over the whole horizon (diagonally balanced for accuracy)
    balanced, similarity = scipy.linalg.matrix_balance(augmented * samples * DT, permute=False)
    d = np.diag(similarity)
    horizon = scipy.linalg.expm(balanced) * d[:, None] / d[None, :]
    expected = horizon[:2 * n] @ np.r_[fe.initial_state(0.3), force]
    scale = np.r_[np.full(n, np.abs(expected[:n]).max()), np.full(n, np.abs(expected[n:]).max())]
    # measured: 1.4e-11 of the velocity scale
    np.testing.assert_allclose(states[-1] / scale, expected / scale, rtol=0, atol=1e-10)


def test_coulomb_sliding_matches_zoh_with_constant_friction():
    """While sliding (|Ż| ≫ V_EPS) the friction is the constant −F_c of a ZOH input."""
    friction = 1.0
    sliding = FEPlant(dataclasses.replace(PLANT, coulomb_friction=friction), DT, elements=6)
    smooth = FEPlant(PLANT, DT, elements=6)
    assert sliding.substeps > 1 and smooth.substeps == 1
    a = b = _rigid_motion(sliding, 1.0)
    for _ in range(100):
        a = sliding.step(a, 0.5)
        b = smooth.step(b, 0.5 - friction)
        assert a[sliding.n_dof] > 1e3 * V_EPS
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * np.abs(b).max())  # measured 1.5e-11


def test_coulomb_friction_sticks():
    """F < F_c: the slider stops and stays, creeping at most ~V_EPS (tanh regularization)."""
    plant = dataclasses.replace(PLANT, coulomb_friction=2.0)
    fe = FEPlant(plant, DT, elements=6)
    n = fe.n_dof
    state = _rigid_motion(fe, 0.2)
    velocity, position = [], []
    for _ in range(2000):
        state = fe.step(state, 0.5)
        out = fe.outputs(state, [plant.length])
        velocity.append(out.slider_velocity)
        position.append(out.slider_position)
    velocity, position = np.array(velocity), np.array(position)
    # measured: stops after 0.1 s; then |Ż| <= 1.2 V_EPS and the slider creeps 5e-5 m in 1.5 s
    assert np.abs(velocity[500:]).max() < 3.0 * V_EPS
    assert np.ptp(position[500:]) < 1e-4
    free = FEPlant(PLANT, DT, elements=6).simulate(np.full(2000, 0.5), 0.0)
    assert free[-1, 0] > 0.3  # without Coulomb friction the same force moves it ~0.4 m
    assert np.all(np.isfinite(state)) and state.shape == (2 * n,)


def test_friction_sticking_linearization_is_stable():
    """Jacobian of one sample about rest (friction slope F_c / V_EPS): spectral radius <= 1."""
    fe = FEPlant(dataclasses.replace(PLANT, coulomb_friction=0.5), DT)
    m, delta = 2 * fe.n_dof, 1e-9
    jacobian = np.column_stack([(fe.step(delta * e, 0.0) - fe.step(-delta * e, 0.0)) / (2 * delta)
                                for e in np.eye(m)])
    assert np.abs(np.linalg.eigvals(jacobian)).max() <= 1.0 + 1e-9


def test_deflection_row_and_outputs():
    fe = FEPlant(PLANT, DT, elements=4)
    h = PLANT.length / 4
    rows = fe.deflection_row([k * h for k in range(5)])
    assert rows.shape == (5, fe.n_dof)
    assert not rows[0].any() and not rows[:, 0].any()
    np.testing.assert_allclose(rows[1:, 1::2], np.eye(4), atol=1e-15)
    np.testing.assert_allclose(rows[1:, 2::2], 0.0, atol=1e-15)
    assert fe.deflection_row(0.1).shape == (1, fe.n_dof)
    for bad in (-1e-9, PLANT.length * (1 + 1e-12), [0.1, 1.0], float("nan")):
        with pytest.raises(ValueError):
            fe.deflection_row(bad)
    state = fe.initial_state(0.3)
    assert state.shape == (2 * fe.n_dof,)
    state[fe.n_dof] = 0.2
    state[: fe.n_dof] += _tip_load_shape(fe, 1.0)
    out = fe.outputs(state, [0.0, PLANT.length])
    assert (out.slider_position, out.slider_velocity) == (0.3, 0.2)
    np.testing.assert_allclose(out.deflection,
                               [0.0, PLANT.length**3 / (3 * PLANT.bending_stiffness)], rtol=1e-12)
    z, zdot, w = out
    assert w.shape == (2,) and (z, zdot) == (0.3, 0.2)


def test_invalid_arguments():
    with pytest.raises(ValueError):
        FEPlant(PLANT, 0.0)
    with pytest.raises(ValueError):
        FEPlant(PLANT, DT, elements=0)
    fe = FEPlant(PLANT, DT, elements=3)
    with pytest.raises(ValueError):
        fe.step(np.zeros(5), 0.0)


def _zoh_before_the_tip_input(fe: FEPlant, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(Φ, Γ) over ``dt`` as FEPlant computed them before it had a tip input (17d210b)."""
    n = fe.n_dof
    force_input = np.zeros(n)
    force_input[0] = 1.0
    solved = np.linalg.solve(fe.mass_matrix, np.column_stack([fe.stiffness_matrix,
                                                              fe.damping_matrix, force_input]))
    augmented = np.zeros((2 * n + 1, 2 * n + 1))
    augmented[:n, n:2 * n] = np.eye(n)
    augmented[n:2 * n, :n] = -solved[:, :n]
    augmented[n:2 * n, n:2 * n] = -solved[:, n:2 * n]
    augmented[n:2 * n, 2 * n] = solved[:, 2 * n]
    balanced, similarity = scipy.linalg.matrix_balance(augmented * dt, permute=False)
    scale = np.diag(similarity)
    discrete = scipy.linalg.expm(balanced) * scale[:, None] / scale[None, :]
    return discrete[:2 * n, :2 * n], discrete[:2 * n, 2 * n].copy()


@pytest.mark.parametrize("friction", [0.0, 0.5])
def test_a_step_without_tip_force_is_the_step_before_the_tip_input_bit_for_bit(
        friction: float) -> None:
    """Golden files and tuned gains depend on the drive-force-only step: not one bit moves,
    also after a tip force has been applied once."""
    fe = FEPlant(dataclasses.replace(PLANT, coulomb_friction=friction), DT, elements=8)
    phi, gamma = _zoh_before_the_tip_input(fe, DT / fe.substeps)
    rng = np.random.default_rng(5)
    state = rng.standard_normal(2 * fe.n_dof) * 1e-3
    fe.step(state, 1.0, 2.0)
    for _ in range(50):
        force = float(rng.standard_normal())
        expected = state
        for _ in range(fe.substeps):
            drag = friction * math.tanh(expected[fe.n_dof] / V_EPS)
            expected = phi @ expected + gamma * (force - drag)
        stepped = fe.step(state, force)
        assert np.array_equal(stepped, expected)
        assert np.array_equal(fe.step(state, force, 0.0), expected)
        state = stepped


def test_a_tip_impulse_gives_its_momentum_and_rings_at_the_beams_frequency() -> None:
    """Hammer blow on the free undamped arm: the momentum ∂T/∂Ż = M[0] q̇ jumps by the
    impulse; the tip deflection rings at the first flexible frequency (slider free)."""
    fe = FEPlant(UNDAMPED, DT, elements=10)
    n, impulse, width = fe.n_dof, 0.01, 2
    state = fe.initial_state(0.0)
    tip = []
    for k in range(5000):
        state = fe.step(state, 0.0, impulse / (width * DT) if k < width else 0.0)
        tip.append(fe.outputs(state, [PLANT.length]).deflection[0])
    assert fe.mass_matrix[0] @ state[n:] == pytest.approx(impulse, rel=1e-9)
    w = np.array(tip)
    assert np.abs(w).max() > 1e-4
    crossings = np.flatnonzero(np.diff(np.signbit(w[width:])))
    frequency = 0.5 * (crossings.size - 1) / ((crossings[-1] - crossings[0]) * DT)
    assert frequency == pytest.approx(fe.natural_frequencies_hz(1)[0], rel=2e-3)


def test_a_held_tip_force_deflects_the_clamped_beam_statically() -> None:
    """Slider held by its mass, beam damped: w(L) settles at P L³ / (3 EI)."""
    plant = dataclasses.replace(PLANT, slider_mass=1e9, structural_damping=20.0)
    fe = FEPlant(plant, DT, elements=10)
    state = fe.initial_state(0.0)
    for _ in range(4000):
        state = fe.step(state, 0.0, 0.5)
    static = 0.5 * PLANT.length**3 / (3.0 * PLANT.bending_stiffness)
    assert fe.outputs(state, [PLANT.length]).deflection[0] == pytest.approx(static, rel=1e-6)


def test_sub_steps_hold_the_tip_force_with_the_sub_step_column() -> None:
    """With (negligible) Coulomb friction a sample is many sub-steps; a tap gives the
    same response as on the friction-free plant of one step per sample."""
    sub_stepped = FEPlant(dataclasses.replace(UNDAMPED, coulomb_friction=1e-9), DT, elements=8)
    single = FEPlant(UNDAMPED, DT, elements=8)
    assert sub_stepped.substeps > 1 and single.substeps == 1
    a = b = single.initial_state(0.0)
    for k in range(300):
        tip_force = 5.0 if k < 2 else 0.0
        a, b = sub_stepped.step(a, 0.0, tip_force), single.step(b, 0.0, tip_force)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-7 * np.abs(b).max())


@pytest.mark.parametrize("friction", [1e308, 2047.0])
def test_a_friction_beyond_any_sub_step_count_is_refused_with_the_largest_allowed(
        friction: float) -> None:
    # 1e308 N made the sub-step count infinite (an OverflowError traceback from `check`
    # before), 2047 N finite (81,542 sub-steps) but a 0.3 s scenario ran for 8 minutes
    with pytest.raises(DesignError, match=r"Coulomb friction .* N needs more sub-steps per "
                                          r"sample than the 10000 allowed; a friction up "
                                          r"to (\S+) N is allowed") as refused:
        FEPlant(dataclasses.replace(PLANT, coulomb_friction=friction), DT)
    largest = float(refused.value.args[0].split("up to ")[1].split(" N")[0])
    # the largest friction it names is taken (just below it), not refused
    near = FEPlant(dataclasses.replace(PLANT, coulomb_friction=0.99 * largest), DT, elements=2)
    assert 0.9 * MAX_SUBSTEPS < near.substeps <= MAX_SUBSTEPS
