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

A gain-scheduled step (``observer.schedule``) adds β̃ ΔG e with the weight β̃ computed in
float32 from x̃'s slider velocity. Its reference (:func:`reference_on_weights`) runs the
float64 step on the weights b_k = β(x̃[k]) of the C's own states (β in float64), so that
the error obeys a linear recursion whose matrix changes with the weight:

    ε[k+1] = A(b_k) ε[k] + (β̃_k − b_k) ΔG ẽ_k + δ_k,    A(b) = F − (G_y + b ΔG) C,

ẽ_k = y[k] − C x̃[k], |β̃_k − b_k| <= η (the float32 rounding of β and of its thresholds).
:func:`blended_state_error_bound` sums it exactly over the last :data:`WINDOW` samples,
|ε[k]| <= Σ_j |A(b_{k-1}) ⋯ A(b_{j+1}) D_j| 1 with D_j = diag(d_j) (the products are
carried as generator columns, so no |A|^m grows where the product itself decays), and the
older part in the norm of the schedule's certificate P, in which every A(b) contracts by
c < 1: a generator dropped from the window adds its P-norm to a radius that shrinks by c
every sample, and |v_i| <= sqrt((P⁻¹)_ii) ‖v‖_P (δ_k with M = 2 nx + 10: the b ΔG e term
adds four roundings).
How far the C's weights may move the estimate from the float64 observer's own (a
trajectory, not a rounding: β depends on the state) is measured, not bounded, by the
tests that run both.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve

from tflm_codegen.design.discretize import DiscreteObserver, GainBlend
from tflm_codegen.design.schedule import BlendCertificate

__all__ = ["FLOAT32_UNIT", "blended_state_error_bound", "output_error_bound",
           "reference_and_bound", "reference_on_weights", "state_error_bound"]

FLOAT32_UNIT = 2.0**-24 + 2.0**-53
"""Unit roundoff of float32 plus that of the float64 reference (first order)."""

_FFT_SLACK = 1e-12

WINDOW = 1000
"""Samples over which :func:`blended_state_error_bound` carries the error's generators
exactly (the example's slowest contraction 0.978 leaves 2e-10 of them after it)."""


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


def _weights(blend: GainBlend, states: np.ndarray) -> np.ndarray:
    """b_k = β(x̃[k]) in float64 for the states before each step (x̃[0] = 0 first)."""
    return np.array([blend.weight(x) for x in states])


def reference_on_weights(F: np.ndarray, G_u: np.ndarray, G_y: np.ndarray, C: np.ndarray,
                         blend: GainBlend, computed: np.ndarray,
                         inputs: np.ndarray) -> np.ndarray:
    """The float64 gain-scheduled step driven by the weights of the C's states.

    Parameters
    ----------
    F, G_u, G_y, C, computed, inputs
        As for :func:`state_error_bound` (F, G_y of the moving gain, β = 0).
    blend : GainBlend
        The schedule.

    Returns
    -------
    ndarray (K, nx)
        x[1..K] from x[0] = 0, x[k+1] = F x + G_u u + (G_y + b_k ΔG)(y − C x).
    """
    nx = F.shape[0]
    before = np.vstack([np.zeros(nx), computed[:-1].astype(float)])
    weights = _weights(blend, before)
    records = inputs.astype(float)
    x = np.zeros(nx)
    states = np.empty((len(records), nx))
    for k, (u, *y) in enumerate(records):
        innovation = np.array(y) - C @ x
        x = F @ x + G_u * u + (G_y + weights[k] * blend.gain_step) @ innovation
        states[k] = x
    return states


def blended_state_error_bound(F: np.ndarray, G_u: np.ndarray, G_y: np.ndarray,
                              C: np.ndarray, blend: GainBlend, P: np.ndarray,
                              contraction: float, computed: np.ndarray, inputs: np.ndarray,
                              F_emitted: np.ndarray | None = None) -> np.ndarray:
    """Componentwise bound on |x̃[k] - x[k]| for k = 1..K of a gain-scheduled step, x the
    :func:`reference_on_weights` (module doc).

    Parameters
    ----------
    F, G_u, G_y, C, computed, inputs, F_emitted
        As for :func:`state_error_bound` (F, G_y of the moving gain, β = 0).
    blend : GainBlend
        The schedule (ΔG, the velocity state, the two speeds).
    P : ndarray (nx, nx)
        The certificate's common Lyapunov matrix.
    contraction : float
        c = max ‖A(β)‖_P < 1 over the vertices.

    Returns
    -------
    ndarray (K, nx)
    """
    nx = F.shape[0]
    x_prev = np.abs(np.vstack([np.zeros(nx), computed[:-1].astype(float)]))
    u = np.abs(inputs[:, :1].astype(float))
    y = np.abs(inputs[:, 1:].astype(float))
    gains = np.abs(G_y) + np.abs(blend.gain_step)
    local = _gamma(2 * nx + 10) * (x_prev @ np.abs(F).T + u @ np.abs(G_u)[None, :]
                                   + (y + x_prev @ np.abs(C).T) @ gains.T)
    if F_emitted is not None:
        local += x_prev @ np.abs(F - F_emitted).T
    slow, moving = blend.speeds
    eta = _gamma(3) + 2 * FLOAT32_UNIT * moving / (moving - slow) * (1 + _gamma(3))
    innovation = y + x_prev @ np.abs(C).T                        # >= |ẽ_k|
    local += eta * innovation @ np.abs(blend.gain_step).T
    root = np.linalg.cholesky(P).T                               # ‖v‖_P = ‖root v‖₂
    spread = np.sqrt(np.diag(np.linalg.inv(P)))                  # |v_i| <= spread_i ‖v‖_P
    before = np.vstack([np.zeros(nx), computed[:-1].astype(float)])
    weights = _weights(blend, before)
    generators = np.zeros((nx, WINDOW * nx))                     # ring of diag(d_j) images
    radius = 0.0
    bound = np.empty((len(local), nx))
    for k, d in enumerate(local):
        slot = slice((k % WINDOW) * nx, (k % WINDOW + 1) * nx)
        radius *= contraction
        if k >= WINDOW:                                          # the oldest leaves the window
            radius += float(np.linalg.norm(root @ generators[:, slot], axis=0).sum())
        generators[:, slot] = np.diag(d)
        bound[k] = np.abs(generators).sum(axis=1) + spread * radius
        step = F - (G_y + weights[min(k + 1, len(local) - 1)] * blend.gain_step) @ C
        generators = step @ generators
    return bound


def reference_and_bound(discrete: DiscreteObserver, certificate: BlendCertificate | None,
                        computed: np.ndarray, inputs: np.ndarray,
                        F_emitted: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The float64 reference the C's states are compared with and the bound on the
    difference: the time-invariant step and :func:`state_error_bound`, or, with a gain
    schedule, :func:`reference_on_weights` and :func:`blended_state_error_bound` in the
    norm of ``certificate`` (required then).

    Parameters
    ----------
    discrete : DiscreteObserver
        The emitted observer (Φ, Γ of its moving gain and its blend, if any).
    certificate : BlendCertificate or None
        The gain schedule's certificate.
    computed, inputs, F_emitted
        As for :func:`state_error_bound`, from x̂[0] = 0.

    Returns
    -------
    tuple of ndarray (K, nx)
        x[1..K] of the reference, and the bound on |x̃[k] − x[k]|.
    """
    records = inputs.astype(float)
    if discrete.blend is None:
        reference = discrete.simulate(records[:, 0], records[:, 1:],
                                      np.zeros(discrete.Phi.shape[0]))[1:]
        return reference, state_error_bound(discrete.F, discrete.Gamma_u, discrete.Gamma_y,
                                            discrete.C, computed, inputs, F_emitted)
    if certificate is None:
        raise ValueError("a gain-scheduled observer's bound needs its certificate")
    matrices = (discrete.F, discrete.Gamma_u, discrete.Gamma_y, discrete.C, discrete.blend)
    return (reference_on_weights(*matrices, computed, inputs),
            blended_state_error_bound(*matrices, certificate.P, certificate.contraction,
                                      computed, inputs, F_emitted))


def output_error_bound(H: np.ndarray, state_bound: np.ndarray,
                       computed: np.ndarray) -> np.ndarray:
    """Bound on |z̃ - z| for z = H x, from the state bound and the output's own rounding."""
    absH = np.abs(H)
    return state_bound @ absH.T + _gamma(H.shape[1]) * np.abs(computed.astype(float)) @ absH.T
