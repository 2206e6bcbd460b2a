"""The closed-loop scenario: the paper's section 4 (CO vs ILO) and the trapezoid move."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tflm_codegen.config.document import load_config
from tflm_codegen.design.observer import design_observer
from tflm_codegen.report.design_report import scenario_metrics
from tflm_codegen.sim.scenario import (
    error_metrics,
    estimate,
    initial_estimate,
    reference_motion,
    simulate_truth,
    trapezoid,
)

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PAPER = EXAMPLES / "paper_section4.yaml"


@pytest.fixture(scope="module")
def config():
    return load_config(PAPER)


@pytest.fixture(scope="module")
def truth(config):
    return simulate_truth(config)


def test_reference_motion_has_both_phases(config) -> None:
    t = np.array([0.0, 0.1, 0.25, 1.0])
    z, v, a = reference_motion(config, t)
    sc = config.scenario
    assert z[0] == sc.initial_offset
    assert v[1] == pytest.approx(sc.acceleration * 0.1) and a[1] == sc.acceleration
    assert v[3] == pytest.approx(sc.acceleration * sc.acceleration_time) and a[3] == 0.0
    assert z[3] == pytest.approx(sc.initial_offset + 0.5 * 0.25**2 + 0.25 * 0.75)


def test_truth_follows_the_move_and_vibrates(config, truth) -> None:
    assert truth.time.size == 2500
    assert truth.slider_position[0] == config.scenario.initial_offset
    z_ref, v_ref, _ = reference_motion(config, truth.time)
    assert np.abs(truth.slider_position - z_ref).max() < 2e-3
    assert np.abs(truth.slider_velocity[-500:] - v_ref[-500:]).max() < 1e-2
    assert 1e-4 < np.abs(truth.tip_deflection).max() < 1e-2
    # the beam lags the acceleration: the deflection is opposite to it at first
    assert truth.tip_deflection[100] < 0
    assert np.abs(truth.deflection[:, 0]).max() < np.abs(truth.deflection[:, 1]).max()


def test_noise_is_seeded(config) -> None:
    noisy = replace(config, scenario=replace(config.scenario, noise=replace(
        config.scenario.noise, slider_position=1e-5, tip_deflection=1e-6, seed=7)))
    a, b = simulate_truth(noisy), simulate_truth(noisy)
    assert np.array_equal(a.measurements, b.measurements)
    residual = a.measurements[:, 1] - a.tip_deflection
    assert np.std(residual) == pytest.approx(1e-6, rel=0.1)


def test_improved_observer_beats_the_conventional_one(config, truth) -> None:
    """The paper's claim (Figs. 7–8): tip feedback shrinks the vibration error at x_l."""
    ilo = design_observer(config)
    co = design_observer(config, ilo.model, K_p=np.zeros(4))
    points = config.observer.points
    m_ilo = scenario_metrics(config, truth, estimate(ilo, truth, points, "zero"))
    m_co = scenario_metrics(config, truth, estimate(co, truth, points, "zero"))
    assert m_ilo["tip_deflection"]["iae"] < 0.1 * m_co["tip_deflection"]["iae"]
    for c, i in zip(m_co["points"], m_ilo["points"], strict=True):
        assert i["rms"] < 0.1 * c["rms"] and i["max"] < 0.1 * c["max"]
    # both remove the 0.3 m initial disturbance: slider error small after 0.5 s
    for design in (co, ilo):
        est = estimate(design, truth, points, "zero")
        assert np.abs(truth.slider_position - est.slider_position)[500:].max() < 1e-3


def test_error_metrics_definitions() -> None:
    e = np.array([1.0, -2.0, 2.0, -1.0])
    m = error_metrics(e, 0.5)
    assert m == {"rms": pytest.approx(np.sqrt(2.5)), "max": 2.0, "iae": 3.0}
    truth = np.array([2.0, 2.0, -2.0, 2.0])
    assert error_metrics(e, 0.5, truth)["nrms"] == pytest.approx(np.sqrt(2.5) / 2.0)


def test_trapezoid_move_integrates_to_the_distance_and_rests() -> None:
    """Numerically integrated acceleration and velocity reproduce velocity and position."""
    t = np.linspace(0.0, 2.0, 200001)
    for distance, velocity, acceleration in ((0.5, 0.5, 2.0), (-0.4, 1.0, 100.0),
                                             (0.1, 1.0, 2.0)):          # the last: a triangle
        z, v, a = trapezoid(t, distance, velocity, acceleration)
        dt = t[1] - t[0]
        assert np.cumsum(a)[:-1] * dt == pytest.approx(v[1:], abs=acceleration * 2 * dt)
        assert np.cumsum(v)[:-1] * dt == pytest.approx(z[1:], abs=1e-4)
        assert z[-1] == pytest.approx(distance) and v[-1] == 0.0 and a[-1] == 0.0
        assert np.abs(v).max() <= velocity + 1e-12 and np.abs(a).max() == acceleration
        assert np.all(np.sign(z[1:]) == np.sign(distance))
    _, v, _ = trapezoid(t, 0.1, 1.0, 2.0)
    assert np.abs(v).max() == pytest.approx(np.sqrt(0.1 * 2.0), rel=1e-4)   # never reaches 1


def test_shipped_scenario_is_a_trapezoid_from_rest_observed_from_the_measured_start() -> None:
    config = load_config(EXAMPLES / "paper_table1.yaml")
    truth = simulate_truth(config)
    z_ref, _, _ = reference_motion(config, truth.time)
    assert z_ref[-1] == pytest.approx(config.scenario.move.distance)
    assert np.abs(truth.slider_position - z_ref).max() < 5e-3
    assert np.abs(truth.slider_velocity[-200:]).max() < 5e-3        # at rest again
    x0 = initial_estimate(7, truth.measurements[0], "measured")
    assert x0[0] == truth.measurements[0, 0] and not x0[1:].any()
    assert not initial_estimate(7, truth.measurements[0], "zero").any()
