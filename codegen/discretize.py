"""Exact zero-order-hold discretization of the continuous observer and its float64 reference.

The continuous observer (paper eq. 14) with the measurement y = [Z, ω(L)] and the gain
L_o = [K_e, K_p] reads dx̂/dt = (A - L_o C) x̂ + B u + L_o y. With u and y held over each
sample interval T, its exact discretization is the predictor form

    x̂[k+1] = Φ x̂[k] + Γ_u u[k] + Γ_y y[k],   Φ = exp((A - L_o C) T),

and, equivalently, the innovation form x̂[k+1] = F x̂[k] + Γ_u u[k] + Γ_y (y[k] - C x̂[k])
with F = Φ + Γ_y C, whose correction term stays small where the measurement is large
(better conditioned in float32). Both are computed once here; the simulation helpers run
either form on whole batches of observers at once (used by the MPGA tuner).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

__all__ = ["DiscreteObserver", "discretize_observer", "simulate_batch", "spectral_radius", "zoh"]


def zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretization of dx/dt = A x + B v (v held over T seconds).

    Works on stacks: A (..., n, n), B (..., n, m) give Φ (..., n, n) and Γ (..., n, m),
    from the matrix exponential of the augmented matrix [[A, B], [0, 0]] T.
    """
    n, m = A.shape[-1], B.shape[-1]
    aug = np.zeros((*A.shape[:-2], n + m, n + m))
    aug[..., :n, :n] = A * T
    aug[..., :n, n:] = B * T
    exp_aug = expm(aug)
    return exp_aug[..., :n, :n], exp_aug[..., :n, n:]


def spectral_radius(Phi: np.ndarray) -> np.ndarray | float:
    """Largest eigenvalue magnitude of Φ (or of each matrix of a stack)."""
    return np.abs(np.linalg.eigvals(Phi)).max(axis=-1)


@dataclass(frozen=True)
class DiscreteObserver:
    """Discrete observer x̂[k+1] = Φ x̂[k] + Γ_u u[k] + Γ_y y[k].

    Attributes
    ----------
    sample_time : float
        T in s.
    Phi : ndarray (nx, nx)
    Gamma_u : ndarray (nx,)
        Force input column (per N).
    Gamma_y : ndarray (nx, 2)
        Measurement columns for y = [Z (m), ω(L) (m)].
    C : ndarray (2, nx)
        Measurement rows (slider position, tip deflection).
    """

    sample_time: float
    Phi: np.ndarray
    Gamma_u: np.ndarray
    Gamma_y: np.ndarray
    C: np.ndarray

    @property
    def F(self) -> np.ndarray:
        """Innovation-form transition Φ + Γ_y C."""
        return self.Phi + self.Gamma_y @ self.C

    @property
    def spectral_radius(self) -> float:
        return float(spectral_radius(self.Phi))

    def simulate(self, u: np.ndarray, y: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """Run the observer in float64 over N samples (the L0 reference).

        Parameters
        ----------
        u : ndarray (N,)
            Force in N held over [k, k+1).
        y : ndarray (N, 2)
            Measurements [Z, ω(L)] in m at sample k.
        x0 : ndarray (nx,)
            x̂[0].

        Returns
        -------
        ndarray (N+1, nx)
            x̂[0..N]; row k+1 is the state after the step that consumed sample k.
        """
        return simulate_batch(self.Phi[None], self.Gamma_u[None], self.Gamma_y[None],
                              u, y, x0)[0]


def discretize_observer(A: np.ndarray, B: np.ndarray, gain: np.ndarray, C: np.ndarray,
                        sample_time: float) -> DiscreteObserver:
    """Exact ZOH of dx̂/dt = (A - gain C) x̂ + B u + gain y.

    Parameters
    ----------
    A : ndarray (nx, nx)
    B : ndarray (nx,)
    gain : ndarray (nx, 2)
        Columns K_e (slider position) and K_p (tip deflection), eq. 14.
    C : ndarray (2, nx)
    sample_time : float
        T in s.
    """
    Phi, Gamma = zoh(A - gain @ C, np.column_stack((B, gain)), sample_time)
    return DiscreteObserver(sample_time=sample_time, Phi=Phi, Gamma_u=Gamma[:, 0],
                            Gamma_y=Gamma[:, 1:], C=C)


def simulate_batch(Phi: np.ndarray, Gamma_u: np.ndarray, Gamma_y: np.ndarray,
                   u: np.ndarray, y: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """Run P observers side by side on the same inputs.

    Phi (P, nx, nx), Gamma_u (P, nx), Gamma_y (P, nx, 2), u (N,), y (N, 2), x0 (nx,);
    returns x̂ of shape (P, N+1, nx).
    """
    steps = u.shape[0]
    drive = Gamma_u[:, None, :] * u[None, :, None] + np.einsum("pij,kj->pki", Gamma_y, y)
    xs = np.empty((Phi.shape[0], steps + 1, Phi.shape[-1]))
    xs[:, 0] = x0
    PhiT = np.swapaxes(Phi, 1, 2)
    for k in range(steps):
        xs[:, k + 1] = np.einsum("pi,pij->pj", xs[:, k], PhiT) + drive[:, k]
    return xs
