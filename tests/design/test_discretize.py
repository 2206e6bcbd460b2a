"""Stacked zero-order-hold discretization against the per-matrix one and exact solutions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from tflm_codegen.design.discretize import zoh


@pytest.mark.parametrize("scale", [1e-3, 1.0, 5.0, 60.0])
def test_stacked_zoh_equals_the_per_matrix_one(scale: float) -> None:
    """Norms from far below to ~10x above 1 (0 to several scaling-and-squaring steps)."""
    rng = np.random.default_rng(int(scale * 1000))
    A = rng.standard_normal((6, 5, 5)) * scale / 5.0
    B = rng.standard_normal((6, 5, 2))
    Phi, Gamma = zoh(A, B, 0.5)
    for i in range(6):
        p1, g1 = zoh(A[i], B[i], 0.5)
        assert np.abs(Phi[i] - p1).max() <= 1e-12 * np.abs(p1).max()
        assert np.abs(Gamma[i] - g1).max() <= 1e-12 * np.abs(g1).max()
        assert np.abs(Phi[i] - expm(A[i] * 0.5)).max() <= 1e-12 * np.abs(p1).max()


def test_stacked_zoh_of_an_oscillator_is_exact() -> None:
    """dx/dt = [[0, w], [-w, 0]] x + [0, 1] v: Φ is a rotation, Γ its integral."""
    w = np.array([0.5, 3.0, 40.0])
    A = np.zeros((3, 2, 2))
    A[:, 0, 1], A[:, 1, 0] = w, -w
    B = np.broadcast_to(np.array([[0.0], [1.0]]), (3, 2, 1))
    T = 0.1
    Phi, Gamma = zoh(A, B, T)
    c, s = np.cos(w * T), np.sin(w * T)
    # scipy's scaling and squaring: ~1e-14 relative after the squarings of wT = 4
    assert Phi[:, 0, 0] == pytest.approx(c, rel=1e-13, abs=1e-15)
    assert Phi[:, 0, 1] == pytest.approx(s, rel=1e-13, abs=1e-15)
    assert Phi[:, 1, 0] == pytest.approx(-s, rel=1e-13, abs=1e-15)
    assert Gamma[:, 0, 0] == pytest.approx((1 - c) / w, rel=1e-13)
    assert Gamma[:, 1, 0] == pytest.approx(s / w, rel=1e-13)
