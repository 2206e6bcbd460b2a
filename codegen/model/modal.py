r"""Assumed-modes model of the TFLM (paper section 2, eq. 1–12).

Conventions
-----------
* Units SI; x in m measured from the clamp on the slider, 0 <= x <= L.
* State x = [Z, q_1..q_n, dZ/dt, dq_1/dt..dq_n/dt] (paper eq. 12).
* Deflection relative to the slider: w(x, t) = sum_i phi_i(x) q_i(t) (eq. 1).

Mode shapes and normalization
-----------------------------
Clamped-free shapes (eq. 2 with the ratio evaluated at L):

.. math::
    \tilde\phi_i(x) = \sin\beta_i x - \sinh\beta_i x
        + \sigma_i(\cosh\beta_i x - \cos\beta_i x),\qquad
    \sigma_i = \frac{\sin\beta_i L + \sinh\beta_i L}{\cos\beta_i L + \cosh\beta_i L},

with :math:`1 + \cos\beta_i L\cosh\beta_i L = 0`. (Eq. 2 as printed evaluates the ratio at
x and subtracts it; neither satisfies phi'' = phi''' = 0 at the free end. The form above
does, and is sigma_i times the textbook shape cosh - cos - s(sinh - sin).)

The shapes are scaled to unit length-normalization and a positive tip value:

.. math:: \int_0^L \phi_i\phi_j\,dx = \delta_{ij}\ \mathrm{(units\ m^{-1/2})},\qquad
          \phi_i(L) > 0,

so q_i has units m^{3/2}. Because :math:`\phi_i'''' = \beta_i^4\phi_i` and the clamped-free
boundary terms vanish, also :math:`\int_0^L \phi_i''\phi_j''\,dx = \beta_i^4\delta_{ij}`.

How eq. 10–11 follow
--------------------
Multiplying eq. 9 by phi_i and integrating over [0, L] with the normalization above turns
:math:`\int\rho A\phi_i\phi_j\ddot q_j` into :math:`\rho A\ddot q_i`, the damping into
:math:`\mu_s\dot q_i` and the stiffness into :math:`\rho A\lambda_i^2 q_i` with
:math:`\lambda_i = \beta_i^2\sqrt{EI/(\rho A)}`; the slider term becomes
:math:`m_i\ddot Z` with :math:`m_i = \rho A\int_0^L\phi_i\,dx`: that is eq. 10 = 11b
(``paper`` formulation, no payload terms in 11b). Eq. 8 with the same m_i is 11a.

The ``consistent`` formulation takes mass and stiffness directly from the energies eq. 3–4
with the payload in every term: the kinetic energy gives the symmetric mass matrix

.. math::
    \mathbf M = \begin{bmatrix} a & b^T \\ b & \rho A\,I + m_t\phi(L)\phi(L)^T\end{bmatrix},
    \quad a = m_b + \rho A L + m_t,\quad b_i = m_i + m_t\phi_i(L),

the potential energy gives :math:`\mathrm{diag}(0, \rho A\lambda_i^2)` and the virtual work
eq. 5 the damping :math:`\mathrm{diag}(v_c, \mu_s)`.

Both formulations are written as eq. 12: :math:`\mathbf M\ddot{\mathbf q} = \mathbf K\mathbf q
+ \mathbf N\dot{\mathbf q} + \Lambda F` with K = -diag(0, d_i), N = -diag(e, g_i).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from tflm_codegen.config.plant import ModelConfig, PlantConfig

__all__ = ["ModalModel", "beta_roots", "build_model"]


def beta_roots(count: int) -> np.ndarray:
    """First ``count`` positive roots of 1 + cos(βL) cosh(βL) = 0 (dimensionless βL).

    Each root lies within 0.5 of (k - 1/2) pi, where cos changes sign.
    """
    def frequency_equation(b: float) -> float:
        return 1.0 + np.cos(b) * np.cosh(b)

    return np.array([
        brentq(frequency_equation, (k - 0.5) * np.pi - 0.5, (k - 0.5) * np.pi + 0.5,
               xtol=1e-15, rtol=4 * np.finfo(float).eps)
        for k in range(1, count + 1)
    ])


@dataclass(frozen=True)
class ModalModel:
    """The n-mode assumed-modes model and its state-space form (eq. 12).

    Attributes
    ----------
    plant : PlantConfig
    formulation : str
        ``consistent`` or ``paper``.
    beta : ndarray (n,)
        Wave numbers β_i in 1/m.
    natural_frequencies : ndarray (n,)
        λ_i = β_i^2 sqrt(EI/(ρA)) in rad/s (clamped-free, no payload).
    tip_values : ndarray (n,)
        φ_i(L) in m^-1/2.
    modal_masses : ndarray (n,)
        m_i = ρA ∫φ_i dx in kg m^-1/2.
    M, K, N : ndarray (n+1, n+1)
        Mass, (negated) stiffness and (negated) damping matrices of eq. 12.
    A : ndarray (2n+2, 2n+2), B : ndarray (2n+2,)
        Continuous state-space matrices; B maps the force F in N.
    """

    plant: PlantConfig
    formulation: str
    beta: np.ndarray
    natural_frequencies: np.ndarray
    tip_values: np.ndarray
    modal_masses: np.ndarray
    M: np.ndarray
    K: np.ndarray
    N: np.ndarray
    A: np.ndarray
    B: np.ndarray

    @property
    def modes(self) -> int:
        return int(self.beta.size)

    @property
    def state_dim(self) -> int:
        return 2 * self.modes + 2

    def mode_shapes(self, x: float | Sequence[float]) -> np.ndarray:
        """φ_i(x) for each x (m), shape (len(x), n), in m^-1/2."""
        return _normalized_shapes(self.beta, self.plant.length, np.atleast_1d(x))

    def deflection_rows(self, x: float | Sequence[float]) -> np.ndarray:
        """Rows mapping the state to w(x) = Σ φ_i(x) q_i, shape (len(x), 2n+2)."""
        shapes = self.mode_shapes(x)
        rows = np.zeros((shapes.shape[0], self.state_dim))
        rows[:, 1:self.modes + 1] = shapes
        return rows

    @property
    def slider_row(self) -> np.ndarray:
        """C_1 = [1, 0, ..., 0]: the slider-position measurement row (eq. 15)."""
        row = np.zeros(self.state_dim)
        row[0] = 1.0
        return row

    @property
    def tip_row(self) -> np.ndarray:
        """Row mapping the state to the tip deflection ω(L) = Σ φ_i(L) q_i."""
        return self.deflection_rows(self.plant.length)[0]

    @property
    def velocity_row(self) -> np.ndarray:
        """Row selecting the slider velocity dZ/dt."""
        row = np.zeros(self.state_dim)
        row[self.modes + 1] = 1.0
        return row

    def frequencies_hz(self) -> np.ndarray:
        """Undamped flexible natural frequencies of the model (Hz), slider free, ascending.

        Eigenvalues of -M^-1 K; the rigid-body (zero) mode of the free slider is dropped.
        """
        omega_sq = np.linalg.eigvals(np.linalg.solve(self.M, -self.K)).real
        omega_sq = np.sort(omega_sq)[1:]
        return np.sqrt(np.clip(omega_sq, 0.0, None)) / (2 * np.pi)


def build_model(plant: PlantConfig, model: ModelConfig) -> ModalModel:
    """Assemble the assumed-modes model of eq. 11–12 for ``model.modes`` modes."""
    n = model.modes
    L = plant.length
    rho_a = plant.mass_per_length
    beta = beta_roots(n) / L
    lam = beta**2 * np.sqrt(plant.bending_stiffness / rho_a)
    tip = _normalized_shapes(beta, L, np.array([L]))[0]
    m_modal = rho_a * _normalized_integrals(beta, L)
    b = m_modal + plant.payload_mass * tip

    M = np.zeros((n + 1, n + 1))
    M[0, 0] = plant.total_mass
    M[0, 1:] = b
    if model.formulation == "paper":
        M[1:, 0] = m_modal
        M[1:, 1:] = rho_a * np.eye(n)
    else:
        M[1:, 0] = b
        M[1:, 1:] = rho_a * np.eye(n) + plant.payload_mass * np.outer(tip, tip)
    K = -np.diag(np.concatenate(([0.0], rho_a * lam**2)))
    N = -np.diag(np.concatenate(([plant.guide_friction], np.full(n, plant.structural_damping))))
    force_input = np.zeros(n + 1)
    force_input[0] = 1.0

    A = np.zeros((2 * n + 2, 2 * n + 2))
    A[: n + 1, n + 1:] = np.eye(n + 1)
    A[n + 1:, : n + 1] = np.linalg.solve(M, K)
    A[n + 1:, n + 1:] = np.linalg.solve(M, N)
    B = np.concatenate((np.zeros(n + 1), np.linalg.solve(M, force_input)))
    return ModalModel(plant=plant, formulation=model.formulation, beta=beta,
                      natural_frequencies=lam, tip_values=tip, modal_masses=m_modal,
                      M=M, K=K, N=N, A=A, B=B)


def _sigma(beta_l: np.ndarray) -> np.ndarray:
    return (np.sin(beta_l) + np.sinh(beta_l)) / (np.cos(beta_l) + np.cosh(beta_l))


def _sigma_minus_one(beta_l: np.ndarray) -> np.ndarray:
    """σ - 1 without cancellation (sinh - cosh = -exp(-βL))."""
    return (np.sin(beta_l) - np.cos(beta_l) - np.exp(-beta_l)) / (np.cos(beta_l)
                                                                    + np.cosh(beta_l))


def _scale(beta: np.ndarray, L: float) -> np.ndarray:
    """Divisor of the raw shape giving ∫φ² = 1 and φ(L) > 0.

    The raw shape is σ times the textbook shape, whose square integrates to L and whose
    tip value is 2 (-1)^(i+1); hence the divisor σ √L (-1)^(i+1).
    """
    signs = (-1.0) ** np.arange(beta.size)
    return _sigma(beta * L) * np.sqrt(L) * signs


def _normalized_shapes(beta: np.ndarray, L: float, x: np.ndarray) -> np.ndarray:
    """Raw shape written as sin - σ cos + (σ cosh - sinh), the last term in exponentials,
    so that the growing parts cancel analytically instead of in floating point."""
    bx = np.outer(x, beta)
    s, sm1 = _sigma(beta * L), _sigma_minus_one(beta * L)
    raw = (np.sin(bx) - s * np.cos(bx)
           + 0.5 * (sm1 * np.exp(bx) + (s + 1.0) * np.exp(-bx)))
    return raw / _scale(beta, L)


def _normalized_integrals(beta: np.ndarray, L: float) -> np.ndarray:
    """∫_0^L φ_i dx in m^1/2 (closed form of the raw shape's integral)."""
    bl = beta * L
    s, sm1 = _sigma(bl), _sigma_minus_one(bl)
    raw = (2.0 - np.cos(bl) - s * np.sin(bl)
           + 0.5 * (sm1 * np.exp(bl) - (s + 1.0) * np.exp(-bl))) / beta
    return raw / _scale(beta, L)
