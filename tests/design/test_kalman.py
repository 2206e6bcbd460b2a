"""The Kalman design route: steady-state discrete Kalman gains of y = [Z, ω(L)]."""

from __future__ import annotations

from pathlib import Path

import control
import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import eigh, expm

from helpers.table1 import with_plant
from tflm_codegen.config.document import load_config, parse_config
from tflm_codegen.design.kalman import (
    discrete_process_noise,
    lyapunov_decrease,
    process_noise_density,
)
from tflm_codegen.design.observer import UNDAMPED_RATIO, conventional_design, design_observer
from tflm_codegen.errors import ConfigError

EXAMPLE = Path(__file__).parents[2] / "examples" / "paper_table1.yaml"


def _config(**kalman: object) -> object:
    weights = {"force": 2e-3, "modes": [0.3, 0.01], "force_drift": 0.5}
    weights.update(kalman)
    return parse_config(with_plant({
        "model": {"modes": 2, "force_disturbance": "force_drift" in weights},
        "observer": {"sample_time": 0.001, "points": [0.4, 0.5],
                     "noise": {"slider_position": 1e-6, "tip_deflection": 1e-4},
                     "kalman": weights},
    }))


def test_gain_is_python_controls_dlqe_of_the_zoh_model() -> None:
    """L, P and the error poles equal control.dlqe on (A_d, I, C, Q_d, R) to dlqe's own
    accuracy (it solves the unscaled equation: ~1e-7), and our P solves the Riccati equation
    to 1e-12 (each entry against sqrt(P_ii P_jj))."""
    cfg = _config()
    design = design_observer(cfg)
    model, disc = design.model, design.discrete
    A_d = expm(model.A * 0.001)
    Qd = discrete_process_noise(model.A, process_noise_density(model, cfg.observer.kalman), 0.001)
    R = np.diag([1e-6, 1e-4]) ** 2
    L, P, poles = control.dlqe(A_d, np.eye(model.state_dim), disc.C, Qd, R)
    gain = np.column_stack((design.K_e, design.K_p))
    assert gain == pytest.approx(np.asarray(L), rel=1e-5)
    assert design.P == pytest.approx(np.asarray(P), rel=1e-5)
    assert np.sort(np.abs(np.linalg.eigvals(disc.Phi))) == pytest.approx(
        np.sort(np.abs(poles)), rel=1e-6)
    C, P = disc.C, design.P
    residual = (A_d @ P @ A_d.T - A_d @ P @ C.T @ np.linalg.solve(C @ P @ C.T + R, C @ P @ A_d.T)
                + Qd - P)
    assert np.abs(residual / np.sqrt(np.outer(np.diag(P), np.diag(P)))).max() < 1e-12
    assert gain == pytest.approx(A_d @ P @ C.T @ np.linalg.inv(C @ P @ C.T + R), rel=1e-12)
    assert disc.Phi == pytest.approx(A_d - gain @ C, rel=1e-12, abs=1e-12)


def test_a_weight_changed_by_one_ulp_moves_the_gain_by_rounding_only() -> None:
    """The scaled Riccati solve: the gain is a smooth function of the weights."""
    cfg = _config()
    weights = np.array(cfg.observer.kalman.weights)
    nudged = cfg.observer.kalman.with_weights(tuple(np.nextafter(weights, np.inf)))
    a, b = design_observer(cfg), design_observer(cfg, kalman=nudged)
    ga, gb = (np.column_stack((d.K_e, d.K_p)) for d in (a, b))
    assert np.abs(ga - gb).max() <= 1e-12 * np.abs(ga).max()


def test_van_loan_noise_is_the_integral_of_the_propagated_density() -> None:
    cfg = _config()
    model = design_observer(cfg).model
    W = process_noise_density(model, cfg.observer.kalman)
    T = 0.001
    integral, _ = quad_vec(lambda s: expm(model.A * s) @ W @ expm(model.A * s).T, 0.0, T,
                           epsabs=0.0, epsrel=1e-10)
    assert discrete_process_noise(model.A, W, T) == pytest.approx(integral, rel=1e-7,
                                                                  abs=1e-22)


def test_process_noise_density_terms() -> None:
    cfg = _config(force=2.0, modes=[3.0, 4.0], force_drift=5.0)
    model = design_observer(cfg).model
    W = process_noise_density(model, cfg.observer.kalman)
    tip = model.tip_values
    assert W[3, 3] == pytest.approx(4.0 * model.B[3] ** 2)         # force on dZ/dt
    assert W[4, 4] - 4.0 * model.B[4] ** 2 == pytest.approx((3.0 / tip[0]) ** 2)
    assert W[5, 5] - 4.0 * model.B[5] ** 2 == pytest.approx((4.0 / tip[1]) ** 2)
    assert W[6, 6] == 25.0
    assert W == pytest.approx(W.T)


def test_design_is_stable_with_a_decreasing_lyapunov_function() -> None:
    design = design_observer(_config())
    assert design.route == "kalman"
    assert design.spectral_radius < 1.0
    assert 0.0 < design.lyapunov_min_eig <= 1.0
    Phi, P = design.discrete.Phi, design.P
    Pinv = np.linalg.inv(P)
    assert np.linalg.eigvalsh(Pinv - Phi.T @ Pinv @ Phi).min() > 0.0
    assert design.refusal() is None


def test_lyapunov_decrease_is_the_generalized_eigenvalue_and_robust_to_last_digits() -> None:
    """The decrease is min eig of (P⁻¹ − Φᵀ P⁻¹ Φ) relative to P⁻¹ (a generalized symmetric
    eigenproblem, solved here independently), and a relative change of 1e-15 in P (the
    last-digit difference of two BLAS builds) moves it by far less than 1e-9: report.json
    carries it and is compared across machines to 1e-9."""
    design = design_observer(load_config(EXAMPLE))
    Phi, P = design.discrete.Phi, design.P
    Pinv = np.linalg.inv(P)
    reference = eigh(Pinv - Phi.T @ Pinv @ Phi, Pinv, eigvals_only=True).min()
    assert design.lyapunov_min_eig == pytest.approx(reference, rel=1e-6)
    rng = np.random.default_rng(3)
    for _ in range(5):
        noise = rng.standard_normal(P.shape)
        perturbed = P * (1.0 + 1e-15 * (noise + noise.T) / 2.0)
        assert lyapunov_decrease(Phi, perturbed) == pytest.approx(design.lyapunov_min_eig,
                                                                  rel=1e-10)


def test_conventional_observer_uses_the_slider_only() -> None:
    cfg = _config()
    co = conventional_design(cfg, design_observer(cfg))
    assert co.route == "kalman"
    assert np.all(co.K_p == 0.0) and np.any(co.K_e != 0.0)
    assert co.is_conventional
    assert co.spectral_radius < 1.0


def test_shipped_example_error_modes_are_damped_and_reported() -> None:
    design = design_observer(load_config(EXAMPLE))
    modes = design.error_modes
    assert len(modes) == design.model.state_dim
    assert min(zeta for _, zeta in modes) >= UNDAMPED_RATIO
    assert design.undamped_error_modes == []
    s = design.error_eigenvalues
    assert [f for f, _ in modes] == pytest.approx(list(np.abs(s) / (2 * np.pi)))


@pytest.mark.parametrize(("observer", "message"), [
    ({"kalman": {"force": 1.0, "modes": [1.0]}, "K_p": [0.0] * 4},
     "observer.K_p: is given with kalman"),
    ({"kalman": {"force": 1.0, "modes": [1.0]}},
     "observer.noise: is missing"),
    ({"kalman": {"force": 1.0, "modes": [1.0], "force_drift": 1.0},
      "noise": {"slider_position": 1e-6, "tip_deflection": 1e-4}},
     "observer.kalman.force_drift: is given without model.force_disturbance"),
    ({"kalman": {"force": 0.0, "modes": [1.0]},
      "noise": {"slider_position": 1e-6, "tip_deflection": 1e-4}},
     "observer.kalman.force: 0 is out of range"),
    ({"kalman": {"force": 1.0, "modes": [-1.0]},
      "noise": {"slider_position": 1e-6, "tip_deflection": 1e-4}},
     "observer.kalman.modes[0]: -1 is out of range"),
    ({"kalman": {"force": 1.0, "modes": [1.0]}, "riccati": {"Q": [1.0] * 4, "R": 1.0},
      "noise": {"slider_position": 1e-6, "tip_deflection": 1e-4}},
     "observer.kalman: riccati and kalman given"),
])
def test_kalman_config_errors(observer: dict, message: str) -> None:
    raw = with_plant({"observer": {"sample_time": 0.001, "points": [0.4], **observer}})
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_config(raw)
