"""Many discrete observers run side by side on the same inputs (the MPGA tuner's populations),
on one scenario or on a whole scenario set.

:func:`simulate_batch` computes the same predictor recursion as the float64 reference
:meth:`tflm_codegen.design.discretize.DiscreteObserver.simulate` with a blocked algorithm
whose Python loop has about N/16 instead of N iterations and whose arithmetic is one large
matrix product; it equals the reference to ~1e-13 relative (``tests/sim/test_batch.py``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["simulate_batch"]

_BLOCK = 16
"""Samples per block of :func:`simulate_batch` (cost balance of its loop and its product)."""


def simulate_batch(Phi: np.ndarray, Gamma_u: np.ndarray, Gamma_y: np.ndarray,
                   u: np.ndarray, y: np.ndarray, x0: np.ndarray, *,
                   rows: np.ndarray | None = None) -> np.ndarray:
    r"""Run P observers x̂[k+1] = Φ x̂[k] + Γ_u u[k] + Γ_y y[k] side by side on the same inputs.

    Parameters
    ----------
    Phi : ndarray (P, nx, nx)
    Gamma_u : ndarray (P, nx)
    Gamma_y : ndarray (P, nx, 2)
    u : ndarray (N,) or (S, N)
        Force in N held over [k, k+1); a 2-D array stacks S scenarios of equal length.
    y : ndarray (N, 2) or (S, N, 2)
        Measurements [Z, ω(L)] in m at sample k.
    x0 : ndarray (nx,) or (S, nx)
        x̂[0] of every observer (per scenario when stacked).
    rows : ndarray (r, nx), optional
        Output rows (e.g. the tip-deflection row); when given only the outputs
        rows @ x̂[k] are returned, which is cheaper than the whole state.

    Returns
    -------
    ndarray (P, N+1, nx) or (P, S, N+1, nx); (..., r) instead of nx with ``rows``
        x̂[0..N] (or its outputs); entry k+1 follows the step that consumed sample k.

    Notes
    -----
    Blocked algorithm, block length b = min(16, N+1). With the inputs v = [u, y] and
    Γ = [Γ_u, Γ_y], the state at the start of block j obeys the short recursion
    x̂[(j+1)b] = Φ^b x̂[jb] + Σ_{m<b} Φ^{b-1-m} Γ v[jb+m], and inside the block

    .. math:: c\,\hat x[jb+i] = c\,\Phi^i \hat x[jb] + \sum_{m<i} c\,\Phi^{i-1-m}\Gamma\, v[jb+m].

    The sums of every block, observer and scenario are one matrix product of the blocked
    inputs (shared by all observers) with a block-Toeplitz matrix of the Markov
    parameters c Φ^k Γ; only the ~N/b block starts are a Python loop. The powers of Φ
    are formed in extended precision (``numpy.longdouble``) and rounded once, because
    their rounding errors are applied again in every block and would otherwise add up
    coherently along the slow modes.
    """
    stacked = np.ndim(u) == 2
    u = np.atleast_2d(np.asarray(u, dtype=float))
    y = np.asarray(y, dtype=float).reshape(*u.shape, np.shape(Gamma_y)[-1])
    x0 = np.broadcast_to(np.asarray(x0, dtype=float), (u.shape[0], np.shape(Phi)[-1]))
    Phi = np.asarray(Phi, dtype=float)
    n_obs, nx = Phi.shape[0], Phi.shape[-1]
    n_sc, steps = u.shape
    out_rows = np.eye(nx) if rows is None else np.atleast_2d(np.asarray(rows, dtype=float))
    n_out = out_rows.shape[0]
    gamma = np.concatenate((np.asarray(Gamma_u, dtype=float)[:, :, None],
                            np.asarray(Gamma_y, dtype=float)), axis=2)
    n_in = gamma.shape[2]
    b = min(_BLOCK, steps + 1)
    blocks = steps // b + 1
    inputs = np.zeros((n_sc, blocks * b, n_in))
    inputs[:, :steps, 0] = u
    inputs[:, :steps, 1:] = y
    phi_b, forced, free_rows = _block_operators(Phi, gamma, out_rows, b)
    sums = (inputs.reshape(n_sc * blocks, b * n_in) @ forced).reshape(
        n_sc, blocks, n_obs, b * n_out + nx).transpose(1, 2, 0, 3)   # (blocks, P, S, .)
    starts = _block_starts(phi_b, sums[..., b * n_out:], x0)
    outputs = np.matmul(starts, free_rows[None]) + sums[..., :b * n_out]
    outputs = outputs.transpose(1, 2, 0, 3).reshape(n_obs, n_sc, blocks * b, n_out)
    outputs = outputs[:, :, :steps + 1]
    return outputs if stacked else outputs[:, 0]


def _block_operators(Phi: np.ndarray, gamma: np.ndarray, out_rows: np.ndarray,
                     b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Φ^b (P, nx, nx), the block-Toeplitz input operator and the free-response rows.

    The input operator has shape (b m, P (b r + nx)): row block m (input sample m of a
    block) and column block p hold the outputs c Φ^{i-1-m} Γ of observer p for
    i = 0..b-1 (zero for i <= m), followed by the block-end state Φ^{b-1-m} Γ. The
    free-response rows (P, nx, b r) map a block start to c Φ^i, i = 0..b-1.
    """
    n_obs, nx, n_in = gamma.shape
    n_out = out_rows.shape[0]
    phi = Phi.astype(np.longdouble)
    powers = np.empty((b + 1, n_obs, nx, nx), dtype=np.longdouble)
    powers[0] = np.eye(nx)
    for k in range(1, b + 1):
        powers[k] = powers[k - 1] @ phi
    powers_gamma = powers[:b] @ gamma.astype(np.longdouble)             # Φ^k Γ
    powers_rows = (out_rows.astype(np.longdouble) @ powers[:b]).astype(float)   # c Φ^k
    markov = np.zeros((b, n_obs, n_out, n_in))                        # last slot stays 0
    markov[:b - 1] = out_rows.astype(np.longdouble) @ powers_gamma[:b - 1]
    sample = np.arange(b)
    lag = sample[None, :] - 1 - sample[:, None]                       # [m, i] -> i - 1 - m
    toeplitz = markov[np.where(lag >= 0, lag, b - 1)]                 # (m, i, P, r, in)
    forced = np.empty((b, n_in, n_obs, b * n_out + nx))
    forced[..., :b * n_out] = toeplitz.transpose(0, 4, 2, 1, 3).reshape(
        b, n_in, n_obs, b * n_out)
    forced[..., b * n_out:] = powers_gamma[::-1].astype(float).transpose(0, 3, 1, 2)
    free_rows = powers_rows.transpose(1, 3, 0, 2).reshape(n_obs, nx, b * n_out)
    return (powers[b].astype(float), forced.reshape(b * n_in, n_obs * (b * n_out + nx)),
            free_rows)


def _block_starts(phi_b: np.ndarray, block_sums: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """x̂ at every block start (blocks, P, S, nx): x̂_{j+1} = Φ^b x̂_j + s_j, x̂_0 = x0 (S, nx).

    Written as nx multiply-adds on contiguous (P, S, nx) arrays, the fastest numpy form of
    P S small matrix-vector products.
    """
    blocks, n_obs, n_sc, nx = block_sums.shape
    columns = [np.ascontiguousarray(phi_b[:, None, :, n]) for n in range(nx)]
    sums = np.ascontiguousarray(block_sums)
    starts = np.empty((blocks, n_obs, n_sc, nx))
    starts[0] = x0
    for j in range(blocks - 1):
        x = starts[j]
        acc = sums[j] + columns[0] * x[..., :1]
        for n in range(1, nx):
            acc += columns[n] * x[..., n:n + 1]
        starts[j + 1] = acc
    return starts
