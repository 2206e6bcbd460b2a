"""Scenario sets: expansion, the off-nominal truth runs, the executors, the static baseline."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from tflm_codegen.config.document import load_config
from tflm_codegen.config.motion import MoveConfig, ScanConfig, TapConfig
from tflm_codegen.model.fe_plant import FEPlant
from tflm_codegen.sim.baselines import static_deflection, static_ratio
from tflm_codegen.sim.executor import DaskExecutor, InProcess
from tflm_codegen.sim.scenario import simulate_truth
from tflm_codegen.sim.scenario_set import (
    ScenarioCase,
    case_config,
    expand,
    simulate_case,
    simulate_cases,
    stack,
)

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_table1.yaml"


@pytest.fixture(scope="module")
def config():
    return load_config(EXAMPLE)


def test_expansion_is_the_product_of_the_levels_with_distinct_seeds(config) -> None:
    spec = config.tuning.scenarios
    cases = expand(config, spec)
    assert len(cases) == spec.size == 48
    assert {c.plant.payload_mass for c in cases} == set(spec.payload_mass)
    assert {c.plant.youngs_modulus for c in cases} == {
        config.plant.youngs_modulus * e for e in spec.youngs_modulus_scale}
    assert {c.plant.coulomb_friction for c in cases} == set(spec.coulomb_friction)
    assert {c.tip_noise for c in cases} == set(spec.tip_noise)
    assert {c.move for c in cases} == set(spec.moves)
    assert len({c.seed for c in cases}) == 48
    assert all(c.plant.fe_elements == spec.fe_elements for c in cases)
    # the observer and the controller keep the nominal arm: only the truth plant differs
    run = case_config(config, cases[-1])
    assert run.plant == config.plant and run.observer == config.observer
    assert run.scenario.move == cases[-1].move
    assert run.scenario.noise.tip_deflection == cases[-1].tip_noise


def test_a_case_runs_its_own_truth_plant(config) -> None:
    case = expand(config, config.tuning.scenarios)[0]
    light = simulate_case(config, case)
    plant = FEPlant(case.plant, config.observer.sample_time)
    assert np.array_equal(light.deflection, simulate_truth(case_config(config, case),
                                                           plant).deflection)
    nominal = simulate_truth(case_config(config, replace(case, plant=config.plant)))
    assert not np.allclose(light.deflection, nominal.deflection)


def test_in_process_and_dask_executors_give_the_same_runs(config) -> None:
    cases = expand(config, config.tuning.scenarios)[:3]
    here = simulate_cases(config, cases, InProcess())
    dask = DaskExecutor(workers=2)
    try:
        assert dask.workers == 2
        there = simulate_cases(config, cases, dask)
    finally:
        dask.close()
    for a, b in zip(here, there, strict=True):
        assert np.array_equal(a.deflection, b.deflection)
        assert np.array_equal(a.measurements, b.measurements)
    data = stack(here)
    assert data.force.shape == (3, here[0].steps) and data.size == 3


def test_static_ratio_is_the_fe_plants_first_slider_locked_mode(config) -> None:
    """φ₁(x)/φ₁(L) of the loaded first mode against the FE eigenvector (40 elements)."""
    fe = FEPlant(replace(config.plant, fe_elements=40), 0.001)
    _, vectors = scipy.linalg.eigh(fe.stiffness_matrix[1:, 1:], fe.mass_matrix[1:, 1:])
    w = fe.deflection_row([*config.observer.points, config.plant.length])[:, 1:] @ vectors[:, 0]
    assert static_ratio(config) == pytest.approx(w[:-1] / w[-1], rel=1e-6)
    truth = simulate_truth(config)
    assert static_deflection(config, truth) == pytest.approx(
        truth.measurements[:, 1:2] * (w[:-1] / w[-1]), rel=1e-6)


def test_case_labels_name_the_motion(config) -> None:
    plant = config.plant
    labels = {move: ScenarioCase(plant, move, 0.0, 0).label(plant) for move in (
        MoveConfig(0.5, 1.0, 30.0, jerk=2000.0, legs=2),
        MoveConfig(-0.3, 0.5, 2.0, legs=3, dwell=0.1),
        ScanConfig(amplitude=1e-3, start_frequency=0.5, end_frequency=30.0),
        TapConfig(impulse=0.01, time=0.8), TapConfig(impulse=-0.004, time=1.0, width=0.001))}
    assert list(labels.values()) == [
        "m_t 0.2 kg, E x1, sigma_w 0 m, move 0.5 m at 1 m/s, 30 m/s2, j 2000, x2 legs",
        "m_t 0.2 kg, E x1, sigma_w 0 m, move -0.3 m at 0.5 m/s, 2 m/s2, x3 legs, dwell 0.1 s",
        "m_t 0.2 kg, E x1, sigma_w 0 m, scan 1 mm 0.5-30 Hz",
        "m_t 0.2 kg, E x1, sigma_w 0 m, tap 0.01 N s at 0.8 s",
        "m_t 0.2 kg, E x1, sigma_w 0 m, tap -0.004 N s at 1 s, 1 ms"]


def test_a_tap_in_a_set_hits_the_cases_own_plant(config) -> None:
    """The tip force goes through the case's (off-nominal, friction) truth plant."""
    tap = TapConfig(impulse=0.01, time=0.8)
    nominal = ScenarioCase(config.plant, tap, 0.0, 0)
    sticky = replace(nominal, plant=replace(config.plant, coulomb_friction=0.6))
    for case in (nominal, sticky):
        truth = simulate_case(config, case)
        after = truth.time > 0.8
        assert np.abs(truth.tip_deflection[after]).max() > 1e-3
        assert np.abs(truth.tip_deflection[~after]).max() < 1e-5
    held = simulate_case(config, sticky)
    assert np.ptp(held.slider_position) < np.ptp(simulate_case(config, nominal).slider_position)
