r"""Steady-state discrete Kalman design of the two-measurement observer (route ``kalman``).

The observer of eq. 14 corrects the model with the slider-position and tip-deflection
errors; the Kalman route chooses both correction columns from the noise the engineer
states, instead of a Riccati K_e plus a searched K_p:

* measurement noise R = diag(σ_Z², σ_w²): the standard deviations of one sample of the
  slider encoder and of the tip-deflection sensor (``observer.noise``), in m²;
* process noise, white with spectral density W (``observer.kalman``): a force on the
  slider σ_F² B Bᵀ (N²s), an acceleration of the tip deflection in each mode
  (σ_i/φ_i(L))² on q̈_i, with ``model.force_disturbance`` a random walk σ_d² of the
  disturbance state d, and with ``model.tip_bias`` a random walk σ_b² of the tip-sensor
  bias b.

The model is discretized exactly (ZOH of the force, sample time T): A_d = e^{AT}, B_d, and
the process noise over one sample by Van Loan's method, Q_d = ∫₀ᵀ e^{As} W e^{Aᵀs} ds.
The predictor-form steady-state Kalman filter of (A_d, C, Q_d, R) is

.. math:: \hat x[k+1] = A_d\hat x[k] + B_d u[k] + L\,(y[k] - C\hat x[k]),\qquad
          L = A_d P C^T (C P C^T + R)^{-1},

P the stabilizing solution of the discrete Riccati equation
P = A_d P A_dᵀ − A_d P Cᵀ (C P Cᵀ + R)⁻¹ C P A_dᵀ + Q_d (``scipy.linalg.solve_discrete_are``;
python-control's ``dlqe`` gives the same L, checked by the tests). The state variances
span ten decades (a µm encoder, a force disturbance in N), so the equation is solved for
the states scaled by √diag(Q_d) and the measurements by their σ: unscaled, P came out with
a relative residual of 1e-7 and L moved by 1e-7 for a weight changed by one ulp; scaled,
the residual is ~1e-14. The columns of L are the
sampled K_e and K_p of eq. 14 (state change per sample per m of innovation). The C keeps
its form: Φ = A_d − L C, Γ_u = B_d, Γ_y = L.

Why discrete: the encoder's 1 µm and the tip sensor's noise call for a filter whose
bandwidth is not small against the Nyquist frequency; the ZOH of a continuous-time Kalman
filter then differs from the optimal sampled filter (on the shipped example's scenario
set its geometric-mean error against the static estimate was 4x the discrete design's).

Lyapunov (discrete counterpart of eq. 18–22): V = x̃ᵀ P⁻¹ x̃ does not increase along the
noise-free error dynamics x̃[k+1] = Φ x̃[k], because P = Φ P Φᵀ + Q_d + L R Lᵀ ≥ Φ P Φᵀ.
:func:`lyapunov_decrease` returns the smallest eigenvalue of I − (P^{-1/2} Φ P^{1/2})ᵀ
(P^{-1/2} Φ P^{1/2}) (in [0, 1]; > 0: V decreases strictly), i.e. 1 − σ_max(M)² for
M = R⁻¹ Φ R with the Cholesky factor P = R Rᵀ (M is orthogonally similar to P^{-1/2} Φ P^{1/2},
so it has the same singular values). The Cholesky route is used because P spans ten
decades (condition ~5e10): through ``sqrtm`` a relative change of 1e-15 in P (the last-digit
difference between two BLAS builds) moved the result by 3e-8; through Cholesky by 1e-12.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm, solve_discrete_are, svdvals

from tflm_codegen.config.observer import KalmanConfig, SensorNoise
from tflm_codegen.design.discretize import zoh
from tflm_codegen.errors import DesignError
from tflm_codegen.model.modal import ModalModel
from tflm_codegen.model.numerics import checked_numerics

__all__ = ["RICCATI_RESIDUAL", "KalmanGain", "discrete_process_noise", "kalman_gain",
           "lyapunov_decrease", "process_noise_density"]


def process_noise_density(model: ModalModel, kalman: KalmanConfig) -> np.ndarray:
    """W (nx, nx): spectral density of the white process noise of ``kalman`` (module doc)."""
    n = model.modes
    W = kalman.force**2 * np.outer(model.B, model.B)
    modal_velocities = np.arange(n + 2, 2 * n + 2)
    W[modal_velocities, modal_velocities] += (np.asarray(kalman.modes)
                                              / model.tip_values) ** 2
    if model.disturbance:
        assert kalman.force_drift is not None, "set exactly with the force disturbance (config)"
        W[model.disturbance_index, model.disturbance_index] += kalman.force_drift**2
    if model.tip_bias:
        assert kalman.tip_bias_drift is not None, "set exactly with the tip bias (config)"
        W[-1, -1] += kalman.tip_bias_drift**2
    return W


def discrete_process_noise(A: np.ndarray, W: np.ndarray, T: float) -> np.ndarray:
    """Q_d = ∫₀ᵀ e^{As} W e^{Aᵀs} ds by Van Loan's method (symmetrized)."""
    nx = A.shape[0]
    van_loan = np.zeros((2 * nx, 2 * nx))
    van_loan[:nx, :nx] = -A * T
    van_loan[:nx, nx:] = W * T
    van_loan[nx:, nx:] = A.T * T
    exp_vl = expm(van_loan)
    Qd = exp_vl[nx:, nx:].T @ exp_vl[:nx, nx:]
    return 0.5 * (Qd + Qd.T)


@dataclass(frozen=True)
class KalmanGain:
    """A steady-state discrete Kalman design.

    Attributes
    ----------
    A_d, B_d : ndarray
        ZOH model, (nx, nx) and (nx,).
    P : ndarray (nx, nx)
        Steady-state covariance of the predictor error x - x̂[k] in state units².
    L : ndarray (nx, 2)
        Predictor gain; columns act on the slider and tip innovations (per sample, per m).
    """

    A_d: np.ndarray
    B_d: np.ndarray
    P: np.ndarray
    L: np.ndarray


def kalman_gain(model: ModalModel, C: np.ndarray, kalman: KalmanConfig, noise: SensorNoise,
                sample_time: float, measured: slice = slice(None),
                key: str = "observer.kalman") -> KalmanGain:
    """The steady-state predictor gain for the rows ``C[measured]`` (module doc).

    ``measured`` selects the measurements the filter uses (``slice(0, 1)``: the slider
    only, the conventional observer); the returned L always has both columns, zero for a
    measurement left out. ``key`` is the config key of the weights, as an error names it.

    Raises
    ------
    DesignError
        The Riccati equation has no stabilizing solution.
    """
    A_d, B_d = zoh(model.A, model.B[:, None], sample_time)
    sigma = np.array([noise.slider_position, noise.tip_deflection])[measured]
    R = np.diag(sigma**2)
    Cm = C[measured]
    # extreme weights overflow on the way (expm, the Riccati solver): the solution is
    # checked and refused as a DesignError
    with checked_numerics():
        Qd = discrete_process_noise(model.A, process_noise_density(model, kalman), sample_time)
        P = _riccati(A_d, Cm, Qd, sigma, key)
    L = np.zeros((model.state_dim, C.shape[0]))
    L[:, measured] = A_d @ P @ Cm.T @ np.linalg.inv(Cm @ P @ Cm.T + R)
    return KalmanGain(A_d=A_d, B_d=B_d[:, 0], P=P, L=L)


RICCATI_RESIDUAL = 1e-8
"""Largest accepted |residual_ij| / sqrt(P_ii P_jj) of the discrete Riccati solution."""


def _riccati(A_d: np.ndarray, C: np.ndarray, Qd: np.ndarray, sigma: np.ndarray,
             key: str) -> np.ndarray:
    """The stabilizing P, from the scaled equation (module doc) or, should that fail (an
    extreme weight makes √diag(Q_d) itself span too much), the unscaled one; the first
    that solves the equation to :data:`RICCATI_RESIDUAL` is returned (``key``: of the
    weights, for the error)."""
    diagonal = np.diag(Qd)
    scales = (np.sqrt(np.maximum(diagonal, np.finfo(float).eps * diagonal.max())),
              np.ones_like(diagonal))
    R = np.diag(sigma**2)
    problem = "no solution"
    for scale in scales:
        try:
            P = solve_discrete_are((A_d * scale[None, :] / scale[:, None]).T,
                                   (C * scale[None, :] / sigma[:, None]).T,
                                   Qd / np.outer(scale, scale), np.eye(sigma.size))
        except (ValueError, np.linalg.LinAlgError) as exc:
            problem = str(exc)
            continue
        P = P * np.outer(scale, scale)
        gain = A_d @ P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        residual = A_d @ P @ A_d.T - gain @ C @ P @ A_d.T + Qd - P
        norm = np.sqrt(np.abs(np.outer(np.diag(P), np.diag(P))))
        with np.errstate(invalid="ignore", divide="ignore"):
            worst = float(np.nanmax(np.abs(residual) / norm))
        if np.isfinite(P).all() and worst <= RICCATI_RESIDUAL:
            return P
        problem = f"relative residual {worst:.3g}"
    raise DesignError(f"{key}: the discrete Riccati equation has no accurate "
                      f"stabilizing solution for these weights ({problem}); other "
                      f"{key} weights are required")


def lyapunov_decrease(Phi: np.ndarray, P: np.ndarray) -> float:
    """Smallest eigenvalue of I − Mᵀ M, M = P^{-1/2} Φ P^{1/2}: 1 − σ_max² (module doc)."""
    root = np.linalg.cholesky(P)
    largest = float(svdvals(np.linalg.solve(root, Phi @ root))[0])
    return (1.0 - largest) * (1.0 + largest)
