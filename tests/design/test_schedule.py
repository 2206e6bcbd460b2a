"""The gain schedule: its certificate (a common quadratic Lyapunov function), its bound,
the blend in the float64 reference and the refusal of an uncertified design."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import sqrtm

from tflm_codegen.config.document import Config, load_config
from tflm_codegen.design.bound import design_bound, output_map
from tflm_codegen.design.discretize import Step
from tflm_codegen.design.observer import ObserverDesign, design_observer
from tflm_codegen.design.schedule import BlendCertificate, blend_state_bound, common_lyapunov
from tflm_codegen.errors import DesignError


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


EXAMPLE = Path(__file__).parents[2] / "examples" / "paper_table1.yaml"


@pytest.fixture(scope="module")
def scheduled() -> tuple[Config, ObserverDesign]:
    config = load_config(EXAMPLE)
    return config, design_observer(config)


def test_the_example_blends_two_certified_gains(scheduled) -> None:
    """The shipped example's schedule: both gains stable, a common P with both norms < 1,
    the blend's ΔL the difference of the two Kalman gains, the moving gain's matrices on
    top (the design report's gains are observer.kalman's)."""
    config, design = scheduled
    schedule = config.observer.schedule
    assert schedule is not None and design.slow is not None
    assert design.refusal() is None and design.certificate.certified
    assert design.kalman == config.observer.kalman and design.slow.kalman == schedule.slow
    blend = design.discrete.blend
    np.testing.assert_array_equal(blend.gain_step,
                                  design.slow.discrete.Gamma_y - design.discrete.Gamma_y)
    assert blend.speeds == schedule.speeds
    assert design.model.velocity_row[blend.velocity_state] == 1.0
    np.testing.assert_array_equal(design.discrete.A_d, design.slow.discrete.A_d)
    assert [blend.weight(np.eye(7)[3] * v) for v in (0.0, -0.01, 0.02, -0.025, 0.03, 1.0)] \
        == pytest.approx([1.0, 1.0, 0.5, 0.25, 0.0, 0.0])


def test_the_reference_runs_the_blend_every_sample(scheduled) -> None:
    """simulate and run (with a predict-only step) give the explicit recursion
    x⁺ = A_d x + B_d u + L(β(x)) (y − C x); the schedule changes the estimate."""
    _, design = scheduled
    disc, slow = design.discrete, design.slow.discrete
    rng = np.random.default_rng(3)
    steps = 600
    t = np.arange(steps) * disc.sample_time
    force = 3.0 * np.sin(2 * np.pi * 2 * t)
    y = np.column_stack((0.02 * np.sin(2 * np.pi * 0.3 * t), 1e-4 * rng.standard_normal(steps)))
    x = np.zeros(7)
    expected = [x]
    betas = []
    for k in range(steps):
        beta = disc.blend.weight(x)
        betas.append(beta)
        gain = (1 - beta) * disc.Gamma_y + beta * slow.Gamma_y
        x = disc.A_d @ x + disc.B_d * force[k] + gain @ (y[k] - disc.C @ x)
        expected.append(x)
    assert min(betas) == 0.0 and max(betas) == 1.0 and any(0 < b < 1 for b in betas)
    got = disc.simulate(force, y, np.zeros(7))
    np.testing.assert_allclose(got, np.array(expected), rtol=1e-9, atol=1e-12)
    plain = replace(disc, blend=None).simulate(force, y, np.zeros(7))
    assert np.max(np.abs(plain - got)[:, 1]) > 1e-6
    steps_list = [Step(force[k], y[k]) for k in range(steps)]
    steps_list[100] = Step(force[100])
    ran = disc.run(steps_list, np.zeros(7))
    assert np.allclose(ran[:100], got[:100]) and not np.allclose(ran[101], got[101])


def test_a_schedule_without_certificate_is_refused(scheduled) -> None:
    _, design = scheduled
    failed = replace(design, certificate=BlendCertificate(P=np.eye(7), norms=(0.98, 1.02)))
    reason = failed.refusal()
    assert reason.startswith("observer.schedule: no common Lyapunov function of the two "
                             "gains' error dynamics was found (best found: ||Phi||_P = 0.98 "
                             "moving, 1.02 slow)"), reason
    with pytest.raises(DesignError, match=r"observer design refused: observer\.schedule"):
        failed.require_usable()
    unstable = replace(design.slow, discrete=replace(design.slow.discrete,
                                                     Phi=1.01 * np.eye(7)))
    reason = replace(design, slow=unstable, certificate=None).refusal()
    assert reason.startswith("the slow gain of observer.schedule is unstable"), reason


def test_the_schedules_bound_holds_on_blended_runs_at_the_range_edges(scheduled) -> None:
    """The certificate's bound for unlimited operation (states and estimates) holds on
    long runs of the blended float64 observer driven at the DBC range edges."""
    config, design = scheduled
    bound = design_bound(config, design)
    assert bound.method.startswith("P-norm") and bound.contraction < 1.0
    H = output_map(design, config.observer.points)
    rng = np.random.default_rng(11)
    inputs = bound.inputs
    peak_state, peak_estimate = np.zeros(7), np.zeros(H.shape[0])
    for _ in range(3):
        steps = 4000
        signs = rng.choice((-1.0, 1.0), (steps, 3))
        hold = np.repeat(signs[::400], 400, axis=0)       # slow edges keep the slider moving
        records = hold * inputs
        xs = design.discrete.simulate(records[:, 0], records[:, 1:], np.zeros(7))
        peak_state = np.maximum(peak_state, np.abs(xs).max(axis=0))
        peak_estimate = np.maximum(peak_estimate, np.abs(xs @ H.T).max(axis=0))
    assert np.all(peak_state <= bound.state) and np.all(peak_estimate <= bound.estimate)
    assert np.all(bound.state >= design_bound(config, replace(
        design, slow=None, discrete=replace(design.discrete, blend=None))).state)
