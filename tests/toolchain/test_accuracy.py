"""The shipped example's generated C beats the sceptic's baselines off its tuning set.

The host build of the generated folder runs through its C API on FE truths (a 30-element
mesh; the tuning used 10) of cases inside the example's envelope that the tuning did not
see: intermediate payloads and stiffness, other moves, noise levels, friction, damping
and seeds. Targets of issue 9: geometric mean ILO/static <= 0.6, no case worse than 1.1x
static, geometric mean ILO/CO <= 0.5, every error <= 10 % (normalized RMS at the points
after t = 0.5 s). Of the motions of issue 20 (not tuned on either): a reversing S-curve
move within 5 % and a 1 mm scan with Coulomb friction within 15 %, both beating static;
and on every case the error bar's sensor part is a floor of the measured error.
``benchmarks/accuracy.py`` runs a wider spread.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tflm_codegen.config.document import load_config
from tflm_codegen.config.motion import MoveConfig, ScanConfig
from tflm_codegen.design.error_bars import error_bars
from tflm_codegen.design.observer import design_observer
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.toolchain import programs
from tflm_codegen.firmware_sim.toolchain.accuracy import score_case, summarize
from tflm_codegen.sim.scenario_set import ScenarioCase, simulate_cases

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"

# (payload kg, E scale, mu_s, Coulomb N, sigma_w m, move (distance, velocity, acceleration))
CASES = [
    (0.15, 1.05, 0.01, 0.0, 5e-5, (0.5, 0.5, 2.0)),
    (0.30, 0.95, 0.03, 0.3, 0.0, (0.4, 0.8, 10.0)),
    (0.25, 1.00, 0.01, 0.0, 1e-4, (-0.5, 1.0, 60.0)),
    (0.12, 1.08, 0.02, 0.2, 2e-5, (0.5, 1.0, 100.0)),
    (0.35, 0.92, 0.01, 0.0, 7e-5, (0.3, 0.6, 5.0)),
    (0.20, 1.00, 0.005, 0.5, 1e-4, (0.5, 1.0, 30.0)),
    (0.10, 0.90, 0.02, 0.0, 0.0, (-0.4, 0.7, 80.0)),
    (0.40, 1.10, 0.04, 0.6, 5e-5, (0.6, 1.0, 20.0)),
]


MOTIONS = [   # (payload kg, Coulomb N, sigma_w m, motion, largest ILO error)
    (0.25, 0.2, 5e-5, MoveConfig(0.2, 0.6, 20.0, jerk=1000.0, legs=3, dwell=0.05), 0.05),
    (0.18, 0.3, 2e-5, ScanConfig(amplitude=1e-3, start_frequency=0.8,
                                 end_frequency=28.0), 0.15),
]
"""Measured when written: ILO 0.22 / 0.19 % and 3.4 / 2.0 %, static 0.65 / 0.40 % and
18.7 / 8.9 %."""


def _case(config, index: int, payload: float, e_scale: float, damping: float,
          coulomb: float, sigma_w: float, motion) -> ScenarioCase:
    plant = replace(config.plant, payload_mass=payload,
                    youngs_modulus=config.plant.youngs_modulus * e_scale,
                    structural_damping=damping, coulomb_friction=coulomb, fe_elements=30)
    return ScenarioCase(plant, motion, sigma_w, 7000 + index)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[list, list]:
    """(cases, scores) of :data:`CASES` followed by :data:`MOTIONS`."""
    config = load_config(EXAMPLE)
    design = design_observer(config)
    cases = [_case(config, i, m, e, mu, fc, sigma, MoveConfig(*move))
             for i, (m, e, mu, fc, sigma, move) in enumerate(CASES)]
    cases += [_case(config, len(CASES) + i, m, 1.0, 0.01, fc, sigma, motion)
              for i, (m, fc, sigma, motion, _) in enumerate(MOTIONS)]
    truths = simulate_cases(config, cases)
    work = tmp_path_factory.mktemp("accuracy")
    generate(EXAMPLE, work / "out")
    executable = programs.build_host(programs.OBSERVER_REPLAY, work / "out", work / "host")
    return cases, [score_case(config, design, executable, work, t, 0.5) for t in truths]


@pytest.fixture(scope="module")
def scores(runs: tuple[list, list]) -> list:
    return runs[1][:len(CASES)]


def test_generated_c_meets_the_accuracy_targets(scores: list) -> None:
    summary = summarize(scores)
    assert summary["gmean_ilo_static"] <= 0.6
    assert summary["worst_ilo_static"] <= 1.1
    assert summary["gmean_ilo_co"] <= 0.5
    assert summary["max_ilo"] <= 0.10


def test_every_case_beats_the_static_estimate_at_every_point(scores: list) -> None:
    """Stricter than the issue's 1.1x: on these cases the C is never worse than static."""
    for score in scores:
        assert (score.ilo < score.static).all()


def test_reversing_moves_and_scans_off_the_tuning_set(runs: tuple[list, list]) -> None:
    for score, (*_, limit) in zip(runs[1][len(CASES):], MOTIONS, strict=True):
        assert (score.ilo < score.static).all()
        assert score.ilo.max() <= limit


def test_the_error_bars_sensor_part_is_a_floor_of_the_measured_error(
        runs: tuple[list, list]) -> None:
    """Each case's RMS error at each point is at least half the error bar's sensor part at
    the case's own noise (the noise gains times σ_Z and the case's σ_w): the ILO does not
    beat the noise the bar predicts (the benchmark finds no case below it)."""
    config = load_config(EXAMPLE)
    gains = error_bars(config, design_observer(config)).noise_gain[3:]
    for case, score in zip(*runs, strict=True):
        floor = np.hypot(gains[:, 0] * config.scenario.noise.slider_position,
                         gains[:, 1] * case.tip_noise)
        assert (score.ilo_rms >= 0.5 * floor).all(), (case.label(config.plant), floor)
