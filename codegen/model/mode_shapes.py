r"""Mode bases of the beam clamped on the slider: the paper's cantilever shapes and the
shapes of the beam carrying its payload.

Both bases are the eigenfunctions of the Euler–Bernoulli beam clamped at x = 0
(w = w' = 0) with a free end at x = L (w'' = 0), for a tip mass m_t at L
(EI w''' = -m_t ω² w); they differ in the tip mass they are computed for:

* ``cantilever`` (paper eq. 2): m_t = 0. Roots of 1 + cos βL cosh βL = 0.
* ``loaded``: m_t = the payload. Roots of

  .. math:: 1 + \cos\beta L\cosh\beta L
            + r\,\beta L\,(\cos\beta L\sinh\beta L - \sin\beta L\cosh\beta L) = 0,
            \qquad r = \frac{m_t}{\rho A L}.

  These are the exact modes of the clamped beam with its payload (slider locked); they
  converge to the FE plant's modes and keep the shape ratio φ_i(x)/φ_i(L) right when the
  payload is comparable to the beam's mass, which the cantilever shapes do not.

Shape (both): φ(x) ∝ (cosh βx − cos βx) − σ (sinh βx − sin βx),
σ = (cosh βL + cos βL)/(sinh βL + sin βL), which satisfies φ''(L) = 0; the frequency
equation gives the shear condition. cosh − σ sinh is evaluated as
½[(1 − σ)e^{βx} + (1 + σ)e^{−βx}] with 1 − σ written without cancellation, so high
modes keep full precision.

Normalization (units m^-1/2, φ_i(L) > 0), orthonormal in the mass of the loaded beam:

.. math:: \int_0^L \phi_i\phi_j\,dx + \mu\,\phi_i(L)\phi_j(L) = \delta_{ij},
          \qquad \mu = m_t/(\rho A)\ \text{(m)},

so ρA ∫φ_iφ_j + m_t φ_i(L)φ_j(L) = ρA δ_ij and EI ∫φ_i''φ_j'' = ρA λ_i² δ_ij with
λ_i = β_i² √(EI/ρA). For m_t = 0 this is the paper's ∫φ_iφ_j = δ_ij.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache, cached_property

import numpy as np
from scipy.optimize import brentq

from tflm_codegen.config.plant import BASES, Basis

__all__ = ["ModeShapes", "clamped_roots", "mode_shapes"]

_QUADRATURE_POINTS = 200
"""Gauss–Legendre points of the shape integrals (exact to rounding for 6 modes)."""


@cache
def _gauss_legendre() -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of :data:`_QUADRATURE_POINTS`-point Gauss–Legendre on [-1, 1],
    read-only. Computed once: they are the eigenvalues of an order-200 matrix (~20 ms),
    which every shape evaluation needs."""
    nodes, weights = np.polynomial.legendre.leggauss(_QUADRATURE_POINTS)
    nodes.flags.writeable = weights.flags.writeable = False
    return nodes, weights

_SCAN_PER_PI = 2000
"""Grid points per π of βL in the sign scan that brackets the frequency-equation roots."""


def clamped_roots(count: int, mass_ratio: float = 0.0) -> np.ndarray:
    """First ``count`` roots βL of the clamped beam with tip-mass ratio r = m_t/(ρAL).

    The frequency equation (module doc) divided by cosh βL is scanned for sign changes
    on a fine grid and each bracket refined with Brent's method.
    """
    def equation(b: np.ndarray | float) -> np.ndarray | float:
        return (1.0 / np.cosh(b) + np.cos(b)
                + mass_ratio * b * (np.cos(b) * np.tanh(b) - np.sin(b)))

    grid = np.linspace(1e-9, (count + 1) * np.pi, _SCAN_PER_PI * (count + 1))
    values = np.asarray(equation(grid))
    brackets = np.flatnonzero(np.sign(values[:-1]) != np.sign(values[1:]))[:count]
    return np.array([brentq(lambda b: float(equation(b)), grid[i], grid[i + 1], xtol=1e-15,
                            rtol=4 * np.finfo(float).eps) for i in brackets])


@dataclass(frozen=True)
class ModeShapes:
    """n normalized mode shapes of the clamped beam (see module doc).

    Attributes
    ----------
    basis : Basis
        ``loaded`` or ``cantilever``.
    length : float
        L in m.
    tip_mass_length : float
        μ = m_t/(ρA) in m of the normalization (0 for ``cantilever``).
    beta : ndarray (n,)
        Wave numbers β_i in 1/m.
    """

    basis: Basis
    length: float
    tip_mass_length: float
    beta: np.ndarray

    @property
    def count(self) -> int:
        return int(self.beta.size)

    def __call__(self, x: float | Sequence[float] | np.ndarray) -> np.ndarray:
        """φ_i(x), shape (len(x), n), in m^-1/2."""
        return self._raw(np.atleast_1d(np.asarray(x, dtype=float))) / self._scale

    def integrals(self) -> np.ndarray:
        """∫_0^L φ_i dx in m^1/2."""
        x, w = self._quadrature()
        return w @ self(x)

    def gram(self) -> np.ndarray:
        """∫_0^L φ_i φ_j dx (dimensionless), shape (n, n)."""
        x, w = self._quadrature()
        shapes = self(x)
        return (shapes.T * w) @ shapes

    @cached_property
    def _scale(self) -> np.ndarray:
        """Signed norms of the raw shapes (tip positive), computed once per instance."""
        x, w = self._quadrature()
        raw = self._raw(x)
        raw_tip = self._raw(np.array([self.length]))[0]
        norm = np.sqrt(w @ raw**2 + self.tip_mass_length * raw_tip**2)
        return norm * np.sign(raw_tip)

    def _quadrature(self) -> tuple[np.ndarray, np.ndarray]:
        nodes, weights = _gauss_legendre()
        half = 0.5 * self.length
        return half * (nodes + 1.0), half * weights

    def _raw(self, x: np.ndarray) -> np.ndarray:
        bl = self.beta * self.length
        bx = np.outer(x, self.beta)
        denominator = np.sinh(bl) + np.sin(bl)
        sigma = (np.cosh(bl) + np.cos(bl)) / denominator
        one_minus_sigma = (np.sin(bl) - np.cos(bl) - np.exp(-bl)) / denominator
        return (0.5 * (one_minus_sigma * np.exp(bx) + (1.0 + sigma) * np.exp(-bx))
                - np.cos(bx) + sigma * np.sin(bx))


def mode_shapes(basis: Basis, count: int, length: float, mass_per_length: float,
                payload_mass: float) -> ModeShapes:
    """The first ``count`` shapes of ``basis`` for a beam of ``length`` m, ρA kg/m and a
    payload of ``payload_mass`` kg (ignored by ``cantilever``)."""
    if basis not in BASES:
        raise ValueError(f"basis must be one of {BASES}, got {basis!r}")
    tip_mass = payload_mass if basis == "loaded" else 0.0
    ratio = tip_mass / (mass_per_length * length)
    return ModeShapes(basis=basis, length=length, tip_mass_length=tip_mass / mass_per_length,
                      beta=clamped_roots(count, ratio) / length)
