r"""Rigorous bound on the float32 error of the emitted observer step (rung L0 → L1).

The emitted C computes, in float32,

    x̃[k+1] = F x̃[k] + G_u u[k] + G_y (y[k] - C x̃[k]),

where the float64 reference runs the same map exactly (to 2^-53). Every float32 operation
returns (a ∘ b)(1 + θ), |θ| <= u = 2^-24. Row i of the step is a sum of t <= nx + 3
products c_j v_j with coefficients rounded once to float32, so by the standard
dot-product bound its error is at most γ_{t+1} Σ_j |c_j||v_j|, γ_m = m u / (1 - m u);
the innovation e = y - C x̃ (p <= nx terms) adds γ_{p+2} (|y| + |C||x̃|) per unit of |G_y|.
With M = 2 nx + 6 >= (t + 1) + (p + 2) the computed step is exactly

    x̃[k+1] = A x̃[k] + G_u u[k] + G_y y[k] + δ_k,     A = F - G_y C,
    |δ_k| <= γ_M (|F||x̃[k]| + |G_u||u[k]| + |G_y|(|y[k]| + |C||x̃[k]|)) + |ΔF||x̃[k]| =: d_k,

where ΔF is any difference between the reference's F and the emitted one (the emitter
drops entries below float64 resolution). The reference's own rounding (same form with
2^-53) is covered to first order by u = 2^-24 + 2^-53. The error ε[k] = x̃[k] - x[k]
obeys ε[k+1] = A ε[k] + δ_k, ε[0] = 0, hence

    |ε[k]| <= Σ_{j<k} |A^{k-1-j}| d_j.

The conditioning factor is Σ_m |A^m| (about 1/(1 - ρ(A)) for the slowest observer pole);
d_j is evaluated on the computed float32 trajectory, so the bound is a posteriori but
rigorous. The convolution is done by FFT; its own rounding (relative 1e-12 of the largest
term, far below the bound) is added explicitly. Outputs z = H x get
|H||ε| + γ_{nx} |H||x̃|.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve

__all__ = ["FLOAT32_UNIT", "output_error_bound", "state_error_bound"]

FLOAT32_UNIT = 2.0**-24 + 2.0**-53
"""Unit roundoff of float32 plus that of the float64 reference (first order)."""

_FFT_SLACK = 1e-12


def _gamma(m: int) -> float:
    return m * FLOAT32_UNIT / (1.0 - m * FLOAT32_UNIT)


def state_error_bound(F: np.ndarray, G_u: np.ndarray, G_y: np.ndarray, C: np.ndarray,
                      computed: np.ndarray, inputs: np.ndarray,
                      F_emitted: np.ndarray | None = None) -> np.ndarray:
    """Componentwise bound on |x̃[k] - x[k]| for k = 1..K.

    Parameters
    ----------
    F, G_u, G_y, C : ndarray
        The reference's innovation-form matrices, (nx, nx), (nx,), (nx, 2), (2, nx).
    computed : ndarray (K, nx)
        The float32 states x̃[1..K] the C code produced (x̃[0] = x[0], error-free).
    inputs : ndarray (K, 3)
        The float32 records (u, y_0, y_1) both computations consumed.
    F_emitted : ndarray (nx, nx), optional
        The F baked into the C, when it differs from ``F``.

    Returns
    -------
    ndarray (K, nx)
    """
    nx, steps = F.shape[0], computed.shape[0]
    x_prev = np.abs(np.vstack([np.zeros(nx), computed[:-1].astype(float)]))
    u = np.abs(inputs[:, :1].astype(float))
    y = np.abs(inputs[:, 1:].astype(float))
    local = _gamma(2 * nx + 6) * (x_prev @ np.abs(F).T + u @ np.abs(G_u)[None, :]
                                  + (y + x_prev @ np.abs(C).T) @ np.abs(G_y).T)
    if F_emitted is not None:
        local += x_prev @ np.abs(F - F_emitted).T
    A = F - G_y @ C
    powers = np.empty((steps, nx, nx))
    power = np.eye(nx)
    for m in range(steps):
        powers[m] = np.abs(power)
        power = A @ power
    bound = np.zeros((steps, nx))
    for i in range(nx):
        for j in range(nx):
            bound[:, i] += fftconvolve(powers[:, i, j], local[:, j])[:steps]
    return np.maximum(bound, 0.0) * (1 + _FFT_SLACK) + _FFT_SLACK * bound.max()


def output_error_bound(H: np.ndarray, state_bound: np.ndarray,
                       computed: np.ndarray) -> np.ndarray:
    """Bound on |z̃ - z| for z = H x, from the state bound and the output's own rounding."""
    absH = np.abs(H)
    return state_bound @ absH.T + _gamma(H.shape[1]) * np.abs(computed.astype(float)) @ absH.T
