"""Robust tuning: the Kalman weights searched over a scenario set (issue 9).

The fitness is checked against an independent per-candidate reference (design, float64
run, static estimate, the aggregate's formula), every candidate is stable, the executors
agree, and the shipped example's weights are a tuned, interior optimum.
"""

from __future__ import annotations

import copy
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tflm_codegen.config.document import load_config, parse_config
from tflm_codegen.config.yaml_loader import load_yaml
from tflm_codegen.design.observer import design_observer
from tflm_codegen.errors import DesignError
from tflm_codegen.model.numerics import single_threaded_blas
from tflm_codegen.sim.baselines import static_deflection
from tflm_codegen.sim.executor import DaskExecutor
from tflm_codegen.sim.scenario import estimate
from tflm_codegen.sim.scenario_set import expand, simulate_cases, stack
from tflm_codegen.tuning.fitness import Fitness
from tflm_codegen.tuning.tune import prepare_fitness, tune

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_table1.yaml"
SMALL_SET = {"payload_mass": [0.1, 0.4], "tip_noise": [0.0, 1e-4],
             "moves": [{"distance": 0.5, "velocity": 1.0, "acceleration": 60.0}],
             "fe_elements": 8}


def _config(tuning: dict | None = None, **scenario: object):
    raw = copy.deepcopy(load_yaml(EXAMPLE))
    raw["scenario"].update(scenario)
    if tuning is not None:
        raw["tuning"].update(tuning)
    return parse_config(raw)


def _reference(config, runs, weights) -> float:
    """The relative aggregate of one candidate, the slow way: the float64 reference of its
    gain alone (the example's gain schedule is kept in the config, and the tuner scores
    observer.kalman's gain as a time-invariant observer)."""
    design = design_observer(config, kalman=config.observer.kalman.with_weights(weights))
    assert design.slow is not None
    design = design.without_schedule()
    T = config.observer.sample_time
    start = round(config.scenario.metrics_start / T)
    n = round(config.tuning.final_time / T)
    ratios, errors = [], []
    for truth in runs:
        true = truth.deflection[start:n]
        est = estimate(design, truth, config.observer.points, "measured").deflection[start:n]
        static = static_deflection(config, truth)[start:n]

        def nrms(e, true=true):
            return np.sqrt(np.mean((e - true) ** 2, axis=0)) / np.sqrt(np.mean(true**2, axis=0))

        errors.append(nrms(est))
        ratios.append(nrms(est) / nrms(static))
    ratios, errors = np.concatenate(ratios), np.concatenate(errors)
    limit = max(1.0, errors.max() / config.tuning.error_limit) ** 3
    return float(np.exp(np.log(ratios).mean()) * ratios.max() * limit)


@pytest.fixture(scope="module")
def small():
    config = _config({"scenarios": SMALL_SET}, duration=1.2)
    runs = simulate_cases(config, expand(config, config.tuning.scenarios))
    return config, runs, Fitness(config, stack(runs))


def test_relative_fitness_equals_the_per_candidate_reference(small) -> None:
    config, runs, fitness = small
    rng = np.random.default_rng(3)
    base = np.log10(config.observer.kalman.weights)
    candidates = base + rng.uniform(-1.5, 1.5, (5, base.size))
    values = fitness(candidates)
    reference = [_reference(config, runs, tuple(10.0**c)) for c in candidates]
    assert values == pytest.approx(reference, rel=1e-9)


def test_mean_and_worst_aggregates_are_eq_23_per_scenario(small) -> None:
    config, runs, _ = small
    x = np.log10(config.observer.kalman.weights)[None]
    design = design_observer(config).without_schedule()
    T = config.observer.sample_time
    start = round(config.scenario.metrics_start / T)
    per_scenario = [np.abs(t.deflection[start:] - estimate(design, t, config.observer.points,
                                                           "measured").deflection[start:]
                           ).sum() * T for t in runs]
    for aggregate, expected in (("mean", np.mean(per_scenario)), ("worst", max(per_scenario))):
        cfg = _config({"scenarios": SMALL_SET, "aggregate": aggregate}, duration=1.2)
        assert Fitness(cfg, stack(runs))(x)[0] == pytest.approx(expected, rel=1e-9)


def test_every_kalman_candidate_is_stable(small) -> None:
    """Spectral radius < 1 for every weight in the box; a candidate whose drift weight is so
    small that d is corrected more slowly than the refusal margin (|z| >= 1 - 1e-9) allows
    gets J = inf like any unusable design, and so does one whose Riccati equation has no
    accurate solution (an extreme corner of the box); only those.

    The radii are those of the time-invariant design of each candidate (the gain the fitness
    scores, ``design.without_schedule()`` in :func:`_reference`): designed from the config
    without its gain schedule, which gives the same moving gain and the same DesignError
    without the schedule's certificate (a BFGS search, 0.8 s per candidate here)."""
    config, _, fitness = small
    time_invariant = replace(config, observer=replace(config.observer, schedule=None))
    rng = np.random.default_rng(4)
    candidates = rng.uniform(np.log10(config.tuning.lower), np.log10(config.tuning.upper),
                             (40, 4))
    values = fitness(candidates)
    radii = []
    for c in candidates:
        try:
            design = design_observer(time_invariant, kalman=config.observer.kalman.with_weights(
                tuple(10.0**c)))
        except DesignError:          # no accurate Riccati solution for these weights
            radii.append(np.inf)
            continue
        radii.append(design.spectral_radius)
    radii = np.array(radii)
    solved = np.isfinite(radii)
    assert np.all(radii[solved] < 1.0)
    assert np.array_equal(np.isinf(values), ~solved | (radii >= 1.0 - 1e-9))
    assert np.isfinite(values).sum() >= 30


def test_dask_workers_score_a_population_like_this_process(small) -> None:
    """Bit for bit, with BLAS single-threaded here as while tuning (the workers are)."""
    config, runs, fitness = small
    candidates = np.log10(config.observer.kalman.weights) + np.linspace(-1, 1, 6)[:, None]
    executor = DaskExecutor(workers=2)
    try:
        remote = Fitness(config, stack(runs), executor=executor)
        with single_threaded_blas():
            local = fitness(candidates)
        assert np.array_equal(remote(candidates), local)
    finally:
        executor.close()


def test_tune_improves_on_a_poor_start_and_reports_the_bounds(small) -> None:
    _, runs, fitness = small
    settings = {"populations": 3, "individuals": 10, "stall_generations": 4,
                "max_generations": 12}
    cfg = _config({"scenarios": SMALL_SET} | settings, duration=1.2)
    result = tune(cfg, seed=1, fitness=fitness)
    assert result.search == "kalman" and result.K_p is None and result.scenarios == 4
    poor = np.log10([1e-1, 1e-3, 1e-3, 1e-1])        # trusts the model's modes far too much
    assert result.J < 0.5 * fitness(poor[None])[0]
    assert result.J < result.J_conventional
    assert design_observer(cfg, kalman=result.kalman).refusal() is None
    distances = result.bound_distances()
    assert distances.shape == (4, 2) and np.all(distances >= 0) and np.all(distances <= 1)
    # a box whose mode-1 weight ends far below its optimum (~0.3): the optimum is pushed
    # onto bounds, which the result names (and tune's summary warns about)
    pinned = _config({"scenarios": SMALL_SET, **settings,
                      "bounds": {"lower": [1e-5, 1e-6, 1e-4, 1e-2],
                                 "upper": [1e-1, 1e-4, 1e1, 1e2]}}, duration=1.2)
    on_bound = tune(pinned, seed=1, fitness=Fitness(pinned, stack(runs)))
    found = on_bound.on_bounds()
    assert any(element == 1 for element, _ in found)
    shares = on_bound.bound_distances()
    for element, side in found:
        assert shares[element, 0 if side == "lower" else 1] < 0.01


GA_SPREAD = 0.02
"""Relative spread of J between the end points of the same seeded tune on different BLAS
builds. The MPGA is chaotic in the last digits of J (a sum over 48 x 2,000 simulated
samples): on one machine the kernels of four CPU types (``OPENBLAS_CORETYPE`` SkylakeX,
Haswell, Sandybridge, Nehalem) took the shipped example's tune to four end points, J
0.34659 .. 0.34705, and the machine that tuned the shipped weights ended at 0.35065 (1.2 %
above the best of them). Rounding J to 6 digits before the comparisons did not make them
agree (candidates at the edges of the box differ by far more than 1e-10)."""


def test_the_shipped_weights_are_a_tuned_interior_optimum() -> None:
    """examples/paper_table1.yaml over its own 48-scenario set: a fresh run of its tune
    command here does no better than the weights it ships by more than the spread of end
    points between BLAS builds (:data:`GA_SPREAD`), and both lie inside the box."""
    config = load_config(EXAMPLE)
    assert config.tuning.scenarios.size >= 24
    fitness = prepare_fitness(config)
    shipped = np.log10(config.observer.kalman.weights)
    with single_threaded_blas():
        J_shipped = fitness(shipped[None])[0]
    result = tune(config, fitness=fitness)
    assert J_shipped <= result.J * (1.0 + GA_SPREAD), (J_shipped, result.J)
    assert result.on_bounds() == []
    box = np.log10(config.tuning.lower), np.log10(config.tuning.upper)
    assert np.all(shipped > box[0] + 0.5) and np.all(shipped < box[1] - 0.5)
