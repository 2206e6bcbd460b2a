"""Many discrete observers run side by side on the same inputs (the MPGA tuner's populations),
on one scenario or on a whole scenario set.

:func:`simulate_batch` computes the same predictor recursion as the float64 reference
:meth:`tflm_codegen.design.discretize.DiscreteObserver.simulate` with a blocked algorithm
whose Python loop has about N/16 instead of N iterations and whose arithmetic is mostly two
large matrix products; it equals the reference to ~1e-13 relative (``tests/sim/test_batch.py``).
:func:`batch_error_sums` runs the same algorithm and returns only the sums of the errors
against a target, as the tuner's fitness needs them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

__all__ = ["batch_error_sums", "simulate_batch"]

_BLOCK = 16
"""Samples per block of :func:`simulate_batch` (cost balance of its loop and its product)."""

_CHUNK_VALUES = 2_000_000
"""Outputs (observers × scenarios × samples × rows) :func:`batch_error_sums` holds at once:
a chunk of scenarios stays in the caches instead of streaming 300 MB through memory."""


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

    The sums of every block, observer and scenario are matrix products of the blocked
    inputs (shared by all observers) with a block-Toeplitz matrix of the Markov
    parameters c Φ^k Γ; only the ~N/b block starts are a Python loop. The powers of Φ
    are formed in extended precision (``numpy.longdouble``) and rounded once, because
    their rounding errors are applied again in every block and would otherwise add up
    coherently along the slow modes.
    """
    stacked = np.ndim(u) == 2
    u, y, x0, Phi, gamma, out_rows = _prepared(Phi, Gamma_u, Gamma_y, u, y, x0, rows)
    steps = u.shape[1]
    b = min(_BLOCK, steps + 1)
    operators = _block_operators(Phi, gamma, out_rows, b)
    outputs = _blocked_outputs(operators, _blocked_inputs(u, y, b), x0)
    blocks, n_obs, n_sc = outputs.shape[:3]
    outputs = outputs.transpose(1, 2, 0, 3, 4).reshape(n_obs, n_sc, blocks * b, -1)
    outputs = outputs[:, :, :steps + 1]
    return outputs if stacked else outputs[:, 0]


def batch_error_sums(Phi: np.ndarray, Gamma_u: np.ndarray, Gamma_y: np.ndarray,
                     u: np.ndarray, y: np.ndarray, x0: np.ndarray, rows: np.ndarray,
                     target: np.ndarray, start: int, power: Literal[1, 2]) -> np.ndarray:
    """Σ |e|^power over the samples k = start..M−1 of the errors e = target − c x̂[k] of P
    observers on S stacked scenarios, per row: (P, S, r).

    The observers and inputs are :func:`simulate_batch`'s (u (S, N), y (S, N, 2), x0
    (S, nx), ``rows`` (r, nx)), ``target`` is (S, M, r) with M <= N + 1. The (P, S, N + 1,
    r) outputs are never formed: the scenarios go through in chunks of about
    :data:`_CHUNK_VALUES` outputs, each reduced in its blocked layout, and the blocks
    before ``start`` give block starts only.
    """
    u, y, x0, Phi, gamma, out_rows = _prepared(Phi, Gamma_u, Gamma_y, u, y, x0, rows)
    n_sc, steps = u.shape
    n_obs, n_out = Phi.shape[0], out_rows.shape[0]
    b = min(_BLOCK, steps + 1)
    blocks = steps // b + 1
    first = min(start // b, blocks - 1)
    operators = _block_operators(Phi, gamma, out_rows, b)
    samples = np.arange(first * b, blocks * b).reshape(-1, b)
    scored = ((samples >= start) & (samples < target.shape[1])).astype(float)
    scored = scored[:, None, None, :, None]                        # (blocks', 1, 1, b, 1)
    padded = np.zeros((n_sc, blocks * b, n_out))
    padded[:, :target.shape[1]] = target
    truth = padded.reshape(n_sc, blocks, b, n_out)[:, first:].transpose(1, 0, 2, 3)[:, None]
    sums = np.empty((n_obs, n_sc, n_out))
    chunk = max(1, _CHUNK_VALUES // (n_obs * blocks * b * n_out))
    for low in range(0, n_sc, chunk):
        part = slice(low, low + chunk)
        errors = _blocked_outputs(operators, _blocked_inputs(u[part], y[part], b), x0[part],
                                  first)                           # (blocks', P, s, b, r)
        np.subtract(truth[:, :, part], errors, out=errors)
        errors *= scored
        if power == 2:
            sums[:, part] = np.einsum("jpsir,jpsir->psr", errors, errors)
        else:
            sums[:, part] = np.abs(errors, out=errors).sum(axis=(0, 3))
    return sums


def _prepared(Phi: np.ndarray, Gamma_u: np.ndarray, Gamma_y: np.ndarray, u: np.ndarray,
              y: np.ndarray, x0: np.ndarray, rows: np.ndarray | None
              ) -> tuple[np.ndarray, ...]:
    """Float arrays: u (S, N), y (S, N, 2), x0 (S, nx), Φ, Γ = [Γ_u, Γ_y] (P, nx, 3) and
    the output rows (identity when None)."""
    u = np.atleast_2d(np.asarray(u, dtype=float))
    y = np.asarray(y, dtype=float).reshape(*u.shape, np.shape(Gamma_y)[-1])
    Phi = np.asarray(Phi, dtype=float)
    nx = Phi.shape[-1]
    x0 = np.broadcast_to(np.asarray(x0, dtype=float), (u.shape[0], nx))
    out_rows = np.eye(nx) if rows is None else np.atleast_2d(np.asarray(rows, dtype=float))
    gamma = np.concatenate((np.asarray(Gamma_u, dtype=float)[:, :, None],
                            np.asarray(Gamma_y, dtype=float)), axis=2)
    return u, y, x0, Phi, gamma, out_rows


def _blocked_inputs(u: np.ndarray, y: np.ndarray, b: int) -> np.ndarray:
    """v = [u, y] zero-padded to whole blocks, (S, blocks, b · inputs)."""
    n_sc, steps = u.shape
    blocks = steps // b + 1
    inputs = np.zeros((n_sc, blocks * b, 1 + y.shape[2]))
    inputs[:, :steps, 0] = u
    inputs[:, :steps, 1:] = y
    return inputs.reshape(n_sc, blocks, -1)


def _blocked_outputs(operators: _Operators, inputs: np.ndarray, x0: np.ndarray,
                     first: int = 0) -> np.ndarray:
    """The outputs c x̂[j b + i] of every observer in blocks j >= ``first``, (blocks − first,
    P, S, b, r), from :func:`_block_operators` and :func:`_blocked_inputs`."""
    n_sc, blocks, width = inputs.shape
    n_obs, nx, b_out = operators.free_rows.shape
    state_sums = (inputs.reshape(n_sc * blocks, width) @ operators.forced_state).reshape(
        n_sc, blocks, n_obs, nx).transpose(1, 2, 0, 3)            # (blocks, P, S, nx)
    starts = _block_starts(operators.phi_b, state_sums, x0)[first:]
    forced = (inputs[:, first:].reshape(-1, width) @ operators.forced_outputs).reshape(
        n_sc, blocks - first, n_obs, b_out).transpose(1, 2, 0, 3)  # (blocks', P, S, b r)
    outputs = np.matmul(starts, operators.free_rows[None]) + forced
    return outputs.reshape(blocks - first, n_obs, n_sc, operators.b, b_out // operators.b)


@dataclass(frozen=True)
class _Operators:
    """The blocked recursion's operators (:func:`_block_operators`) for blocks of ``b``."""

    phi_b: np.ndarray
    forced_outputs: np.ndarray
    forced_state: np.ndarray
    free_rows: np.ndarray
    b: int


def _block_operators(Phi: np.ndarray, gamma: np.ndarray, out_rows: np.ndarray,
                     b: int) -> _Operators:
    """Φ^b (P, nx, nx), the block-Toeplitz input operators and the free-response rows.

    The input operators have (b m) rows, row block m being input sample m of a block: the
    outputs' (b m, P b r) hold in column block p the outputs c Φ^{i-1-m} Γ of observer p
    for i = 0..b-1 (zero for i <= m), the state's (b m, P nx) the block-end state
    Φ^{b-1-m} Γ. The free-response rows (P, nx, b r) map a block start to c Φ^i,
    i = 0..b-1.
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
    forced_outputs = toeplitz.transpose(0, 4, 2, 1, 3).reshape(b * n_in, n_obs * b * n_out)
    forced_state = powers_gamma[::-1].astype(float).transpose(0, 3, 1, 2).reshape(
        b * n_in, n_obs * nx)
    free_rows = powers_rows.transpose(1, 3, 0, 2).reshape(n_obs, nx, b * n_out)
    return _Operators(phi_b=powers[b].astype(float), forced_outputs=forced_outputs,
                      forced_state=forced_state, free_rows=free_rows, b=b)


def _block_starts(phi_b: np.ndarray, block_sums: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """x̂ at every block start (blocks, P, S, nx): x̂_{j+1} = Φ^b x̂_j + s_j, x̂_0 = x0 (S, nx).

    One stacked matrix product per block, x̂_j (P, S, nx) times (Φ^b)ᵀ (P, nx, nx) into
    the next start (2.7x the nx multiply-adds on (P, S, nx) arrays it replaced).
    """
    blocks, n_obs, n_sc, nx = block_sums.shape
    transposed = np.ascontiguousarray(phi_b.transpose(0, 2, 1))
    starts = np.empty((blocks, n_obs, n_sc, nx))
    starts[0] = x0
    for j in range(blocks - 1):
        np.matmul(starts[j], transposed, out=starts[j + 1])
        starts[j + 1] += block_sums[j]
    return starts
