"""MPGA tuning, the paper's route (K_p with K_e fixed, eq. 23): batched fitness,
feasibility, reproducibility, the paper's example. The Kalman search over scenario sets:
``test_robust_tuning.py``."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest

from tflm_codegen.config.document import load_config, parse_config
from tflm_codegen.config.yaml_loader import load_yaml
from tflm_codegen.design.observer import design_observer
from tflm_codegen.report.design_report import build_report
from tflm_codegen.sim.scenario import error_metrics, estimate, simulate_truth
from tflm_codegen.sim.scenario_set import stack
from tflm_codegen.tuning import fitness as fitness_module
from tflm_codegen.tuning.mpga import InfeasibleError
from tflm_codegen.tuning.tune import Fitness, prepare_fitness, spread, tune

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_section4.yaml"
"""The paper's design: Riccati K_e, K_p tuned in [-2000, 2000] (eq. 23, one scenario)."""
SMALL = {"populations": 4, "individuals": 12, "stall_generations": 4, "max_generations": 30}
UNSTABLE = [0.0, -5e4, 0.0, 0.0]


def _example(tuning_keys: dict | None = None, **scenario: float):
    raw = copy.deepcopy(load_yaml(EXAMPLE))
    raw["scenario"].update(scenario)
    raw["tuning"] = dict(tuning_keys or {})
    return parse_config(raw)


def _candidates() -> np.ndarray:
    rng = np.random.default_rng(5)
    return np.vstack(([-2000.0, 2000.0, 2000.0, 2000.0], np.zeros(4), UNSTABLE,
                      rng.uniform(-2000.0, 2000.0, (9, 4))))


def _reference_J(config, truth, K_p: np.ndarray) -> float:
    """Per candidate: design_observer + scenario.estimate + the report's iae."""
    design = design_observer(config, K_p=K_p)
    if design.refusal() is not None:
        return float("inf")
    est = estimate(design, truth, config.observer.points, config.scenario.observer_start)
    T = config.observer.sample_time
    n = round(config.tuning.final_time / T)
    if config.tuning.objective == "tip":
        return error_metrics(truth.tip_deflection[:n] - est.tip_deflection[:n], T)["iae"]
    return sum(error_metrics(truth.deflection[:n, i] - est.deflection[:n, i], T)["iae"]
               for i in range(len(config.observer.points)))


@pytest.mark.parametrize(("objective", "final_time"), [("tip", None), ("points", None),
                                                      ("tip", 0.7)])
def test_batched_fitness_equals_the_per_candidate_reference(objective: str,
                                                            final_time: float | None) -> None:
    keys = {"objective": objective} | ({"final_time": final_time} if final_time else {})
    config = _example(keys, duration=1.0)
    truth = simulate_truth(config)
    K_p = _candidates()
    values = Fitness(config, stack([truth]))(K_p)
    reference = np.array([_reference_J(config, truth, k) for k in K_p])
    assert np.array_equal(np.isinf(values), np.isinf(reference))
    assert np.isinf(values).sum() >= 2 and np.isfinite(values).sum() >= 3
    finite = np.isfinite(reference)
    assert np.abs(values[finite] / reference[finite] - 1.0).max() < 1e-12


def test_fitness_of_the_configured_K_p_is_the_reports_ilo_tip_iae() -> None:
    config = load_config(EXAMPLE)
    report = build_report(config)
    J = prepare_fitness(config)(np.array([config.observer.K_p, np.zeros(4)]))
    assert J[0] == pytest.approx(report["metrics"]["ILO"]["tip_deflection"]["iae"], rel=1e-12)
    assert J[1] == pytest.approx(report["metrics"]["CO"]["tip_deflection"]["iae"], rel=1e-12)


def test_infeasible_candidates_get_inf_and_are_never_simulated(
        monkeypatch: pytest.MonkeyPatch) -> None:
    config = _example(duration=0.3)
    simulated: list[int] = []
    real = fitness_module.batch_error_sums

    def recording(Phi, *args, **kwargs):
        simulated.append(Phi.shape[0])
        return real(Phi, *args, **kwargs)

    monkeypatch.setattr(fitness_module, "batch_error_sums", recording)
    K_p = _candidates()
    fitness = prepare_fitness(config)
    values = fitness(K_p)
    stable = np.array([design_observer(config, K_p=k).refusal() is None for k in K_p])
    assert np.array_equal(np.isfinite(values), stable)
    assert simulated == [int(stable.sum())]
    fitness(np.array([UNSTABLE, UNSTABLE]))
    assert simulated == [int(stable.sum())]


def test_tuned_K_p_is_always_feasible() -> None:
    """In the default box about 70 % of K_p are unstable; none may come back."""
    config = _example(SMALL, duration=0.5)
    result = tune(config, seed=1)
    assert np.isfinite(result.J)
    assert design_observer(config, K_p=result.K_p).refusal() is None
    assert np.all(result.K_p >= -2000.0) and np.all(result.K_p <= 2000.0)
    assert np.all(np.diff(result.history) <= 0.0)


def test_a_box_without_stable_K_p_raises() -> None:
    config = _example(SMALL | {"max_generations": 3, "bounds": {
        "lower": [0.0, -6e4, 0.0, 0.0], "upper": [0.0, -5e4, 0.0, 0.0]}}, duration=0.2)
    with pytest.raises(InfeasibleError, match="no feasible candidate"):
        tune(config)


def test_tune_is_reproducible_for_a_seed() -> None:
    config = _example(SMALL, duration=0.5)
    fitness = prepare_fitness(config)
    first, again = tune(config, seed=7, fitness=fitness), tune(config, seed=7, fitness=fitness)
    assert np.array_equal(first.K_p, again.K_p) and first.J == again.J
    assert np.array_equal(first.history, again.history)
    from_config = tune(_example(SMALL | {"seed": 7}, duration=0.5))
    assert np.array_equal(from_config.K_p, first.K_p) and from_config.seed == 7
    other = tune(config, seed=8, fitness=fitness)
    assert not np.array_equal(other.history, first.history)


def test_tuned_ilo_beats_co_on_the_papers_example() -> None:
    config = _example(SMALL)
    result = tune(config, seed=0)
    assert result.J < result.J_conventional / 5.0
    raw = load_yaml(EXAMPLE)
    raw["observer"]["K_p"] = result.K_p.tolist()
    metrics = build_report(parse_config(raw))["metrics"]
    assert metrics["ILO"]["tip_deflection"]["iae"] == pytest.approx(result.J, rel=1e-12)
    for co, ilo in zip(metrics["CO"]["points"], metrics["ILO"]["points"], strict=True):
        assert ilo["rms"] < co["rms"] and ilo["iae"] < co["iae"] and ilo["max"] < co["max"]


def test_the_papers_K_p_is_as_good_as_a_fresh_tune_and_a_local_minimum() -> None:
    """examples/paper_section4.yaml: no run of its tune command, and no neighbour, does better."""
    config = load_config(EXAMPLE)
    fitness = prepare_fitness(config)
    shipped = np.array(config.observer.K_p)
    J_shipped = fitness(shipped)[0]
    assert J_shipped <= tune(config, seed=0, fitness=fitness).J * (1.0 + 1e-12)
    lower, upper = np.array(config.tuning.lower), np.array(config.tuning.upper)
    steps = 0.01 * (upper - lower) * np.vstack((np.eye(4), -np.eye(4), [[1, -1, 1, -1]],
                                                 [[-1, 1, -1, 1]]))
    neighbours = np.clip(shipped + steps, lower, upper)
    neighbours = neighbours[np.any(neighbours != shipped, axis=1)]
    assert neighbours.shape[0] >= 4
    assert np.all(fitness(neighbours) > J_shipped)


def test_spread_of_best_values() -> None:
    assert spread([4.0, 1.0, 2.0]) == {"min": 1.0, "median": 2.0, "max": 4.0, "relative": 1.5}
    assert spread([3.0, 3.0])["relative"] == 0.0
