"""The closed-loop scenario: the paper's section 4 (CO vs ILO), the trapezoid move, and the
other motions (S-curve, reversing, scan, tap) in the loop."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tflm_codegen.config.document import load_config
from tflm_codegen.config.motion import MoveConfig, ScanConfig, TapConfig
from tflm_codegen.design.observer import design_observer
from tflm_codegen.model.fe_plant import FEPlant
from tflm_codegen.report.design_report import scenario_metrics
from tflm_codegen.sim.motion import trapezoid
from tflm_codegen.sim.scenario import (
    ClosedLoop,
    error_metrics,
    estimate,
    initial_estimate,
    reference_motion,
    simulate_truth,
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


def _with_move(config, move):
    return replace(config, scenario=replace(config.scenario, move=move))


def test_a_trapezoid_scenario_reference_is_the_trapezoid_bit_for_bit() -> None:
    """The shipped scenario's reference, hence its closed loop (the plant step without a
    tip force is unchanged too: tests/model), is what it was before the other motions."""
    config = load_config(EXAMPLES / "paper_table1.yaml")
    move = config.scenario.move
    assert move == MoveConfig(0.5, 0.5, 2.0)              # jerk None, one leg, no dwell
    offset = _with_move(config, move)
    offset = replace(offset, scenario=replace(offset.scenario, initial_offset=0.3))
    t = np.arange(2000) * config.observer.sample_time
    z, v, a = trapezoid(t, move.distance, move.velocity, move.acceleration)
    z_ref, v_ref, a_ref = reference_motion(offset, t)
    assert np.array_equal(z_ref, 0.3 + z) and np.array_equal(v_ref, v)
    assert np.array_equal(a_ref, a)


@pytest.mark.parametrize("move", [
    MoveConfig(0.3, 1.0, 30.0, jerk=2000.0, legs=3, dwell=0.1),
    ScanConfig(amplitude=1e-3, start_frequency=1.0, end_frequency=30.0)])
def test_the_slider_tracks_s_curves_reversing_moves_and_scans(move) -> None:
    config = _with_move(load_config(EXAMPLES / "paper_table1.yaml"), move)
    truth = simulate_truth(config)
    z_ref, v_ref, _ = reference_motion(config, truth.time)
    error = np.abs(truth.slider_position - z_ref)
    assert np.abs(truth.tip_deflection).max() > 1e-4
    if isinstance(move, MoveConfig):
        assert error.max() < 0.05 * move.distance
        assert z_ref[-1] == pytest.approx(move.distance)       # three legs end away
        assert np.count_nonzero(np.diff(np.sign(v_ref[np.abs(v_ref) > 1e-9]))) == 2
    else:
        # the rigid PD loop follows the slow start (below 2 Hz); through the beam's
        # resonance and above, the slider stays within the amplitude's order
        assert error[truth.time < 0.45].max() < 0.1 * move.amplitude
        assert np.abs(truth.slider_position).max() < 2.0 * move.amplitude


def test_a_tap_rings_the_held_beam_and_only_the_plant_feels_it() -> None:
    config = load_config(EXAMPLES / "paper_table1.yaml")
    tapped = _with_move(config, TapConfig(impulse=0.01, time=0.8))
    later = _with_move(config, TapConfig(impulse=0.01, time=1.5))
    truth, other = simulate_truth(tapped), simulate_truth(later)
    z_ref, v_ref, a_ref = reference_motion(tapped, truth.time)
    assert np.all(z_ref == config.scenario.initial_offset) and not v_ref.any()
    assert not a_ref.any()
    before = truth.time < 0.8
    for name in ("force", "slider_position", "tip_deflection", "measurements"):
        assert np.array_equal(getattr(truth, name)[before], getattr(other, name)[before])
    assert np.abs(truth.tip_deflection[before]).max() < 1e-5
    ringing = truth.tip_deflection[(truth.time > 0.8) & (truth.time < 1.5)]
    assert np.abs(ringing).max() > 1e-3
    # the frequency lies between the slider-free and slider-locked first modes (PD-held)
    crossings = np.flatnonzero(np.diff(np.signbit(ringing)))
    frequency = 0.5 * (crossings.size - 1) / ((crossings[-1] - crossings[0]) * 1e-3)
    plant = FEPlant(config.plant, config.observer.sample_time)
    free, locked = (plant.natural_frequencies_hz(1, held)[0] for held in (False, True))
    assert min(free, locked) * 0.98 < frequency < max(free, locked) * 1.02
    # sample 800 (t = 0.8 s) is the first to hold the pulse: the truth differs from 0.801 s
    changed = np.flatnonzero(truth.tip_deflection != other.tip_deflection)
    assert truth.time[changed[0]] == pytest.approx(0.801)


def test_a_truth_override_is_the_simulated_arm_and_the_controller_stays_nominal(
        config, truth) -> None:
    heavy = replace(config.plant, payload_mass=0.35)
    override = replace(config, scenario=replace(config.scenario, truth=heavy))
    assert ClosedLoop(override).plant.mass_matrix[0, 0] == pytest.approx(heavy.total_mass)
    run = simulate_truth(override)
    assert np.abs(run.tip_deflection - truth.tip_deflection).max() > 1e-4
    # the same as the nominal config's loop on the heavy arm: the feed-forward stays nominal
    same = simulate_truth(config, FEPlant(heavy, config.observer.sample_time))
    for name in ("force", "slider_position", "slider_velocity", "tip_deflection",
                 "deflection", "measurements"):
        assert np.array_equal(getattr(run, name), getattr(same, name)), name
