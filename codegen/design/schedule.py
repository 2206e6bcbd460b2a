r"""Certificate of a gain-scheduled observer: a common quadratic Lyapunov function.

A ``kalman``-route observer x̂⁺ = A_d x̂ + B_d u + L (y − C x̂) whose gain is blended
between two designs, L(α) = α L_1 + (1 − α) L_2 with α ∈ [0, 1] chosen anew every sample
(e.g. from the estimated slider speed), has the error dynamics x̃⁺ = Φ(α) x̃ with
Φ(α) = α Φ_1 + (1 − α) Φ_2, Φ_i = A_d − L_i C. Each Φ_i being stable is not enough for an
arbitrary sequence of α; a matrix P > 0 with ‖Φ_i‖_P < 1 for both vertices is, because
the induced norm ‖M‖_P = ‖P^½ M P^-½‖₂ is convex:

.. math:: \|\Phi(\alpha)\|_P \le \alpha \|\Phi_1\|_P + (1 - \alpha) \|\Phi_2\|_P
          \le c := \max_i \|\Phi_i\|_P < 1,

so V = x̃ᵀ P x̃ falls by at least c² every sample, whatever α does. The same P bounds every
state for unlimited operation (:func:`blend_state_bound`), in the role that the exact
bound of :mod:`tflm_codegen.design.bound` has for a time-invariant observer.

:func:`common_lyapunov` searches P with SciPy alone; it reports the norms it reached, and
the caller decides (all < 1: certified). Not finding P does not prove that none exists.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgWarning, matrix_balance, solve_discrete_lyapunov
from scipy.optimize import minimize

__all__ = ["BlendCertificate", "blend_state_bound", "common_lyapunov"]

_SMOOTHNESS = 200.0
"""Sharpness of the log-sum-exp stand-in for the largest vertex norm (its excess over the
true maximum is at most ln(vertices) / 200)."""

_MAX_ITERATIONS = 3000
"""BFGS iterations of the search (the shipped example's pair converges in ~400)."""


@dataclass(frozen=True)
class BlendCertificate:
    """The outcome of :func:`common_lyapunov`.

    Attributes
    ----------
    P : ndarray (nx, nx)
        Symmetric positive definite, in the states' own units (SI, state order).
    norms : tuple of float
        ‖Φ_i‖_P of each vertex, in the order given.
    """

    P: np.ndarray
    norms: tuple[float, ...]

    @property
    def contraction(self) -> float:
        """c = max_i ‖Φ_i‖_P: every blend's error shrinks by at least this per sample in
        the P-norm when it is < 1."""
        return max(self.norms)

    @property
    def certified(self) -> bool:
        """Whether every blend of the vertices is a contraction (c < 1)."""
        return self.contraction < 1.0


def common_lyapunov(vertices: Sequence[np.ndarray]) -> BlendCertificate:
    """Search P > 0 that makes every vertex a contraction in ‖·‖_P.

    The largest ‖Φ_i‖_P is minimized over the Cholesky factor of P (BFGS on a smooth
    maximum), started from the sum of the vertices' own Lyapunov solutions, in the
    coordinates in which ``scipy.linalg.matrix_balance`` balances Σ Φ_i (the states mix m,
    m/s and modal units; unbalanced, the search fails on the conditioning).

    Parameters
    ----------
    vertices : sequence of ndarray (nx, nx)
        The error transitions Φ_i (each stable).

    Returns
    -------
    BlendCertificate
        P in the original coordinates and each vertex's norm.
    """
    _, (scale, _) = matrix_balance(np.sum(np.asarray(vertices), axis=0), permute=False,
                                   separate=True)
    balanced = [np.asarray(Phi) / scale[:, None] * scale[None, :] for Phi in vertices]
    n = balanced[0].shape[0]
    lower = np.tril_indices(n)

    def factor_of(theta: np.ndarray) -> np.ndarray:
        factor = np.zeros((n, n))
        factor[lower] = theta
        return factor

    def norms(theta: np.ndarray) -> np.ndarray:
        factor = factor_of(theta)
        inverse = np.linalg.inv(factor.T)
        return np.array([np.linalg.norm(factor.T @ Phi @ inverse, 2) for Phi in balanced])

    def smooth_max(theta: np.ndarray) -> tuple[float, np.ndarray]:
        """The log-sum-exp of the vertex norms and its gradient: with M = Fᵀ Φ F⁻ᵀ = σ u vᵀ
        + ..., dσ = aᵀ dF u − σ bᵀ dF v, a = Φ F⁻ᵀ v, b = F⁻ᵀ v (the top singular pair)."""
        factor = factor_of(theta)
        inverse = np.linalg.inv(factor.T)
        sigmas, gradients = [], []
        for Phi in balanced:
            left, singular, right = np.linalg.svd(factor.T @ Phi @ inverse)
            u, v = left[:, 0], right[0]
            b = inverse @ v
            sigmas.append(singular[0])
            gradients.append(np.outer(Phi @ b, u) - singular[0] * np.outer(b, v))
        shifted = np.exp(_SMOOTHNESS * (np.array(sigmas) - max(sigmas)))
        weights = shifted / shifted.sum()
        value = max(sigmas) + float(np.log(shifted.sum())) / _SMOOTHNESS
        return value, np.tensordot(weights, np.array(gradients), axes=1)[lower]

    theta = minimize(smooth_max, _start(balanced)[lower], jac=True, method="BFGS",
                     options={"maxiter": _MAX_ITERATIONS}).x
    factor = factor_of(theta)
    P = (factor @ factor.T) / scale[:, None] / scale[None, :]
    return BlendCertificate(P=(P + P.T) / 2.0, norms=tuple(float(v) for v in norms(theta)))


def _start(vertices: Sequence[np.ndarray]) -> np.ndarray:
    """The Cholesky factor of Σ_i P_i, P_i the vertices' own Lyapunov solutions (Φᵀ P Φ − P
    = −I); the identity when that sum is too ill-conditioned to factor. Only a starting
    point: the search's result is judged by its norms, so SciPy's conditioning warnings on
    a far-apart pair say nothing the norms do not."""
    n = vertices[0].shape[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LinAlgWarning)
        start = sum(solve_discrete_lyapunov(Phi.T, np.eye(n)) for Phi in vertices)
    try:
        return np.linalg.cholesky(start)
    except np.linalg.LinAlgError:
        return np.eye(n)


def blend_state_bound(certificate: BlendCertificate, drives: Sequence[np.ndarray],
                      inputs: np.ndarray, initial: float,
                      rows: np.ndarray | None = None) -> np.ndarray:
    r"""A bound on every state (or every row ``rows`` x̂) of the blended observer for all time.

    With the input columns Γ_i = [Γ_u, Γ_y] of each vertex and inputs |w_j| ≤ w̄_j, from
    x̂[0] = (z_0, 0, ..., 0), |z_0| ≤ z̄:

    .. math:: \|\hat x[k]\|_P \le \bar z \|e_0\|_P
              + \frac{\sum_j \bar w_j \max_i \|\Gamma_{i,j}\|_P}{1 - c},
              \qquad |h \hat x| \le \sqrt{h P^{-1} h^T}\, \|\hat x\|_P.

    Parameters
    ----------
    certificate : BlendCertificate
        Certified (c < 1).
    drives : sequence of ndarray (nx, 3)
        Γ_i of each vertex: the force column, then the measurement columns.
    inputs : ndarray (3,)
        w̄: |force| (N), |Z| (m), |ω(L)| (m).
    initial : float
        z̄, m.
    rows : ndarray (r, nx), optional
        The rows h bounded (default the identity: every state).

    Returns
    -------
    ndarray (nx,) or (r,)
        Bound on |x̂_s[k]| (or |h x̂[k]|) for all k, SI, state order.

    Raises
    ------
    ValueError
        If the certificate is not certified.
    """
    if not certificate.certified:
        raise ValueError(f"no bound: the blend is not certified (c = "
                         f"{certificate.contraction:.6g} >= 1)")
    root = np.linalg.cholesky(certificate.P).T        # ‖v‖_P = ‖root v‖₂
    drive = sum(w * max(float(np.linalg.norm(root @ g[:, j])) for g in drives)
                for j, w in enumerate(np.asarray(inputs, dtype=float)))
    radius = initial * float(np.linalg.norm(root[:, 0])) + drive / (1.0 - certificate.contraction)
    rows = np.eye(certificate.P.shape[0]) if rows is None else np.asarray(rows, dtype=float)
    spread = np.einsum("ij,jk,ik->i", rows, np.linalg.inv(certificate.P), rows)
    return np.sqrt(spread) * radius
