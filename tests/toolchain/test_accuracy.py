"""The shipped example's generated C beats the sceptic's baselines off its tuning set.

The host build of the generated folder runs through its C API on FE truths (a 30-element
mesh; the tuning used 10) of cases inside the example's envelope that the tuning did not
see: intermediate payloads and stiffness, other moves, noise levels, friction, damping
and seeds. Targets of issue 9: geometric mean ILO/static <= 0.6, no case worse than 1.1x
static, geometric mean ILO/CO <= 0.5, every error <= 10 % (normalized RMS at the points
after t = 0.5 s). ``benchmarks/accuracy.py`` runs a wider spread.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from tflm_codegen.config.document import load_config
from tflm_codegen.config.motion import MoveConfig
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


@pytest.fixture(scope="module")
def scores(tmp_path_factory: pytest.TempPathFactory) -> list:
    config = load_config(EXAMPLE)
    design = design_observer(config)
    cases = [ScenarioCase(replace(config.plant, payload_mass=m,
                                  youngs_modulus=config.plant.youngs_modulus * e,
                                  structural_damping=mu, coulomb_friction=fc, fe_elements=30),
                          MoveConfig(*move), sigma, 7000 + i)
             for i, (m, e, mu, fc, sigma, move) in enumerate(CASES)]
    truths = simulate_cases(config, cases)
    work = tmp_path_factory.mktemp("accuracy")
    generate(EXAMPLE, work / "out")
    executable = programs.build_host(programs.OBSERVER_REPLAY, work / "out", work / "host")
    return [score_case(config, design, executable, work, t, 0.5) for t in truths]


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
