"""Section 4 scenario: truth plant under position control, CO vs ILO."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tflm_codegen.config.document import load_config
from tflm_codegen.design.observer import design_observer
from tflm_codegen.report.design_report import scenario_metrics
from tflm_codegen.sim.scenario import error_metrics, estimate, reference_motion, simulate_truth

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_table1.yaml"


@pytest.fixture(scope="module")
def config():
    return load_config(EXAMPLE)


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
    m_ilo = scenario_metrics(config, truth, estimate(ilo, truth, points))
    m_co = scenario_metrics(config, truth, estimate(co, truth, points))
    assert m_ilo["tip_deflection"]["iae"] < 0.1 * m_co["tip_deflection"]["iae"]
    for c, i in zip(m_co["points"], m_ilo["points"], strict=True):
        assert i["rms"] < 0.1 * c["rms"] and i["max"] < 0.1 * c["max"]
    # both remove the 0.3 m initial disturbance: slider error small after 0.5 s
    for design in (co, ilo):
        est = estimate(design, truth, points)
        assert np.abs(truth.slider_position - est.slider_position)[500:].max() < 1e-3


def test_error_metrics_definitions() -> None:
    e = np.array([1.0, -2.0, 2.0, -1.0])
    m = error_metrics(e, 0.5)
    assert m == {"rms": pytest.approx(np.sqrt(2.5)), "max": 2.0, "iae": 3.0}
