"""The certificate of a blended gain: a common quadratic Lyapunov function and its bound."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import sqrtm

from tflm_codegen.design.schedule import BlendCertificate, blend_state_bound, common_lyapunov


def _contractions_in_a_hidden_norm(seed: int, n: int = 4) -> tuple[list[np.ndarray], np.ndarray]:
    """Two vertices that contract in the 2-norm of T⁻¹x (so P = T⁻ᵀT⁻¹ is a common
    Lyapunov matrix), seen through a badly scaled T as the observer's mixed units are."""
    rng = np.random.default_rng(seed)
    T = np.diag(10.0 ** rng.uniform(-3, 3, n)) @ (np.eye(n) + 0.3 * rng.standard_normal((n, n)))
    vertices = []
    for _ in range(2):
        M = rng.standard_normal((n, n))
        M *= 0.95 / np.linalg.norm(M, 2)
        vertices.append(T @ M @ np.linalg.inv(T))
    return vertices, T


def _p_norm(P: np.ndarray, M: np.ndarray) -> float:
    root = np.real(sqrtm(P))
    return float(np.linalg.norm(root @ M @ np.linalg.inv(root), 2))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_common_p_is_found_where_one_exists(seed: int) -> None:
    vertices, _ = _contractions_in_a_hidden_norm(seed)
    certificate = common_lyapunov(vertices)
    assert certificate.certified
    assert np.all(np.linalg.eigvalsh(certificate.P) > 0)
    # the norms it reports are those of the P it returns (computed here another way)
    for Phi, norm in zip(vertices, certificate.norms, strict=True):
        assert _p_norm(certificate.P, Phi) == pytest.approx(norm, rel=1e-6)
    # and every blend contracts in that norm, not only the vertices
    for alpha in np.linspace(0.0, 1.0, 11):
        blend = alpha * vertices[0] + (1 - alpha) * vertices[1]
        assert _p_norm(certificate.P, blend) < 1.0


def test_no_certificate_for_a_pair_whose_switching_diverges() -> None:
    # both stable (eigenvalues 0.5), but alternating them grows: A1 A2 has an eigenvalue
    # above 4, so no P can make both contractions and the search must say so
    A1 = np.array([[0.5, 2.0], [0.0, 0.5]])
    A2 = A1.T
    assert np.max(np.abs(np.linalg.eigvals(A1 @ A2))) > 1.0
    certificate = common_lyapunov([A1, A2])
    assert not certificate.certified
    with pytest.raises(ValueError, match="not certified"):
        blend_state_bound(certificate, [np.ones((2, 3))] * 2, np.ones(3), 1.0)


def test_the_bound_holds_for_every_blend_sequence_and_input_at_its_edges() -> None:
    vertices, _ = _contractions_in_a_hidden_norm(3)
    rng = np.random.default_rng(7)
    drives = [rng.standard_normal((4, 3)) * [1.0, 10.0, 0.1] for _ in vertices]
    inputs, initial = np.array([2.0, 0.5, 0.01]), 0.4
    certificate = common_lyapunov(vertices)
    bound = blend_state_bound(certificate, drives, inputs, initial)
    peak = np.zeros(4)
    for _ in range(40):
        x = np.zeros(4)
        x[0] = initial * rng.choice((-1.0, 1.0))
        for _ in range(300):
            alpha = rng.choice((0.0, 1.0, rng.uniform()))
            Phi = alpha * vertices[0] + (1 - alpha) * vertices[1]
            Gamma = alpha * drives[0] + (1 - alpha) * drives[1]
            x = Phi @ x + Gamma @ (inputs * rng.choice((-1.0, 1.0), 3))
            peak = np.maximum(peak, np.abs(x))
    assert np.all(peak <= bound)
    # not vacuous: the runs reach a sizeable part of it
    assert np.max(peak / bound) > 0.01


def test_contraction_is_the_largest_vertex_norm() -> None:
    certificate = BlendCertificate(P=np.eye(2), norms=(0.5, 0.99))
    assert certificate.contraction == 0.99
    assert certificate.certified
    assert not BlendCertificate(P=np.eye(2), norms=(0.5, 1.0)).certified
