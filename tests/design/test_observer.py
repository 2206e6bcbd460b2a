"""Observer design (eq. 14–22) and its exact discretization."""

from __future__ import annotations

from dataclasses import replace

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from helpers.table1 import PLANT
from tflm_codegen.config.document import parse_config
from tflm_codegen.design.discretize import zoh
from tflm_codegen.design.observer import (
    STABILITY_MARGIN,
    design_observer,
    measurement_matrix,
    observability,
)
from tflm_codegen.errors import DesignError
from tflm_codegen.model.modal import build_model
from tflm_codegen.sim.batch import simulate_batch


def _config(modes: int = 1, **observer: object):
    nx = 2 * modes + 2
    obs = {"sample_time": 0.001, "points": [0.4, 0.5],
           "riccati": {"Q": [1e2] * (modes + 1) + [1e4] * (modes + 1), "R": 1e-6}}
    obs.update(observer)
    if "K_e" in observer:
        del obs["riccati"]
    obs.setdefault("K_p", [0.0] * nx)
    return parse_config({"plant": dict(PLANT), "model": {"modes": modes}, "observer": obs})


@pytest.mark.parametrize("modes", [1, 3])
def test_riccati_gain_solves_eq_16_and_17(modes: int) -> None:
    cfg = _config(modes)
    design = design_observer(cfg)
    A, P = design.model.A, design.P
    C1 = design.model.slider_row[None, :]
    R = cfg.observer.riccati.R
    Q = np.array(cfg.observer.riccati.Q)
    residual = A @ P + P @ A.T - P @ C1.T @ C1 @ P / R + Q
    assert np.abs(residual).max() < 1e-6 * np.abs(Q).max()
    assert design.K_e == pytest.approx((C1 @ P / R)[0], rel=1e-9)
    assert np.linalg.eigvalsh(P).min() > 0
    assert design.P_source == "riccati"
    assert np.all(design.error_eigenvalues.real < 0)
    L, P_lqe, _ = control.lqe(A, np.eye(A.shape[0]), C1, Q, np.array([[R]]))
    assert design.K_e == pytest.approx(np.asarray(L)[:, 0], rel=1e-8)
    assert P == pytest.approx(np.asarray(P_lqe), rel=1e-8)


def test_error_dynamics_follow_eq_15_with_the_sign_of_eq_14() -> None:
    """x̃ = x - x̂ obeys dx̃/dt = (A - K_e C_1 - K_p C_tip) x̃."""
    K_p = [5.0, -300.0, 40.0, 2000.0]
    design = design_observer(_config(K_p=K_p))
    model = design.model
    expected = model.A - np.outer(design.K_e, model.slider_row) - np.outer(K_p, model.tip_row)
    assert np.sort_complex(design.error_eigenvalues) == pytest.approx(
        np.sort_complex(np.linalg.eigvals(expected)), rel=1e-9)


def test_explicit_K_e_takes_P_from_the_lyapunov_equation() -> None:
    ref = design_observer(_config())
    design = design_observer(_config(K_e=ref.K_e.tolist()))
    assert design.P_source == "lyapunov"
    A_ke = design.model.A - np.outer(design.K_e, design.model.slider_row)
    assert A_ke @ design.P + design.P @ A_ke.T == pytest.approx(-np.eye(4), abs=1e-6)


def test_eq_22_value() -> None:
    """Eq. 22 holds exactly when S = K_p C_tip P + (.)^T is PSD: K_p = 0 or K_p ∥ P C_tip^T."""
    base = design_observer(_config())
    assert base.lyapunov_min_eig == 0.0
    aligned = base.P @ base.model.tip_row
    design = design_observer(_config(K_p=(aligned / np.abs(aligned).max()).tolist()))
    assert design.lyapunov_min_eig >= -1e-12 * np.abs(aligned).max()
    other = design_observer(_config(K_p=[1.0, 0.0, 0.0, -1.0]))
    S = np.outer(other.K_p, other.model.tip_row) @ other.P
    assert other.lyapunov_min_eig == pytest.approx(np.linalg.eigvalsh(S + S.T).min())
    assert other.lyapunov_min_eig < 0


def test_zoh_matches_numerical_integration() -> None:
    design = design_observer(_config(K_p=[0.0, 100.0, 0.0, 3000.0]))
    model, T = design.model, 0.001
    gain = np.column_stack((design.K_e, design.K_p))
    C = measurement_matrix(model)
    disc = design.discrete
    A_o = model.A - gain @ C
    x0 = np.array([0.1, 1e-4, -0.2, 3e-3])
    u, y = 2.5, np.array([0.3, -1e-3])
    sol = solve_ivp(lambda _t, x: A_o @ x + model.B * u + gain @ y, (0, T), x0,
                    method="DOP853", rtol=1e-12, atol=1e-15)
    assert disc.Phi @ x0 + disc.Gamma_u * u + disc.Gamma_y @ y == pytest.approx(
        sol.y[:, -1], rel=1e-8, abs=1e-12)
    assert disc.Phi == pytest.approx(expm(A_o * T), rel=1e-12)
    # innovation form is the same map
    innovation = disc.F @ x0 + disc.Gamma_u * u + disc.Gamma_y @ (y - C @ x0)
    assert innovation == pytest.approx(disc.Phi @ x0 + disc.Gamma_u * u + disc.Gamma_y @ y)


@pytest.mark.parametrize("modes", [1, 2, 4])
def test_discretization_preserves_stability(modes: int) -> None:
    design = design_observer(_config(modes))
    z = np.linalg.eigvals(design.discrete.Phi)
    s = design.error_eigenvalues
    assert np.sort(np.abs(z)) == pytest.approx(np.sort(np.exp(s.real * 0.001)), rel=1e-9)
    assert design.spectral_radius < 1.0 - STABILITY_MARGIN
    assert design.refusal() is None


def test_batched_zoh_and_simulation_match_single() -> None:
    rng = np.random.default_rng(1)
    A = rng.standard_normal((3, 4, 4))
    B = rng.standard_normal((3, 4, 2))
    Phi, Gamma = zoh(A, B, 0.01)
    for i in range(3):
        p1, g1 = zoh(A[i], B[i], 0.01)
        assert Phi[i] == pytest.approx(p1) and Gamma[i] == pytest.approx(g1)
    design = design_observer(_config())
    d = design.discrete
    u = rng.standard_normal(50)
    y = rng.standard_normal((50, 2))
    xs = simulate_batch(np.stack([d.Phi, d.Phi]), np.stack([d.Gamma_u] * 2),
                        np.stack([d.Gamma_y] * 2), u, y, np.ones(4))
    x = np.ones(4)
    for k in range(50):
        x = d.Phi @ x + d.Gamma_u * u[k] + d.Gamma_y @ y[k]
    assert xs[0, -1] == pytest.approx(x) and xs[1, -1] == pytest.approx(x)


def test_unstable_design_is_refused_with_the_offending_eigenvalue() -> None:
    design = design_observer(_config(K_e=[0.0, 0.0, 0.0, 0.0]))
    assert design.P is None and design.lyapunov_min_eig is None
    reason = design.refusal()
    assert reason is not None and reason.startswith("unstable: discrete observer eigenvalue 1 ")
    with pytest.raises(DesignError, match=r"refused: unstable: .*\|z\| = 1\.0000"):
        design.require_usable()
    growing = design_observer(_config(K_p=[0.0, -5e4, 0.0, 0.0]))
    assert growing.spectral_radius > 1
    assert "unstable" in growing.refusal()


def test_unobservable_pair_is_detected_and_refused() -> None:
    """Two decoupled oscillators, only the first measured: the second is invisible."""
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -np.diag([4.0, 9.0])
    result = observability(A, np.array([[1.0, 0.0, 0.0, 0.0]]))
    assert not result.observable and result.rank == 2
    assert abs(result.weakest_eigenvalue.imag) == pytest.approx(3.0)
    full = observability(A, np.array([[1.0, 1.0, 0.0, 0.0]]))
    assert full.observable and full.rank == 4
    singular = np.linalg.svd(control.obsv(A / 3.0, np.array([[1.0, 1.0, 0.0, 0.0]])),
                             compute_uv=False)
    assert full.condition == pytest.approx(singular[0] / singular[-1], rel=1e-9)
    design = replace(design_observer(_config()), observability=result)
    with pytest.raises(DesignError, match=r"unobservable: the mode at eigenvalue 0[+-]3j"):
        design.require_usable()


@pytest.mark.parametrize("modes", [1, 3, 6])
def test_tflm_is_observable_from_slider_position_alone(modes: int) -> None:
    """Section 3: 'the TFLM system is completely observable' (from Z, as eq. 16 needs)."""
    config = _config(modes)
    model = build_model(config.plant, config.model)  # 6 modes reach past 500 Hz: no design
    assert observability(model.A, model.slider_row[None, :]).observable


@pytest.mark.parametrize("R", [1e-300, 1e-16])
def test_riccati_weights_beyond_float64_are_a_design_error(R: float) -> None:
    """The solver's answer is checked: at R = 1e-16 it silently returns a P that neither
    solves eq. 17 nor stabilizes; at 1e-300 the gains overflowed later (a traceback)."""
    config = _config(1, riccati={"Q": [1e-2, 1e-6, 1.0, 1e-6], "R": R})
    with pytest.raises(DesignError) as info:
        design_observer(config)
    text = str(info.value)
    assert text.startswith(f"observer.riccati: eq. 17 has no accurate stabilizing solution for "
                           f"R = {R:g} ("), text
    assert "; weights whose ratio keeps eq. 17 well conditioned are allowed" in text


def test_gains_that_overflow_the_discretization_are_a_design_error() -> None:
    with pytest.raises(DesignError, match=r"^observer: the discrete observer of these gains is "
                       r"not finite .*largest gain 1e\+300\); "):
        design_observer(_config(1, K_e=[1e300] * 4))


def test_a_mode_above_the_nyquist_frequency_is_refused() -> None:
    """Table 1 with E = 1e16 Pa: the one modelled (cantilever-basis) mode is at 1,110 Hz,
    sampled at 1 kHz."""
    config = _config(1)
    stiff = replace(config, plant=replace(config.plant, youngs_modulus=1e16),
                    model=replace(config.model, basis="cantilever"))
    with pytest.raises(DesignError) as info:
        design_observer(stiff)
    assert str(info.value) == (
        "observer design refused: mode 1 of the model (1110.17 Hz) lies above the Nyquist "
        "frequency 500 Hz of observer.sample_time = 0.001 s, so the discrete observer would "
        "alias it; observer.sample_time < 1/(2 f) = 0.00045 s (or fewer model.modes) is "
        "required")
    fast = replace(stiff, observer=replace(stiff.observer, sample_time=0.0004))
    assert design_observer(fast).refusal() is None
