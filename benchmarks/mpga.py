"""Fitness evaluations per second of the batched MPGA evaluator against per-individual baselines.

The tuner (:class:`tflm_codegen.tuning.tune.Fitness`) scores a whole population at once: one
stacked ZOH for all candidates, a stability screen, then one blocked simulation of the
feasible ones (:func:`tflm_codegen.sim.batch.batch_error_sums`). The baselines score the same
population one individual at a time, as a straightforward implementation would:

* ``dlsim``: ``design_observer`` + ``scipy.signal.dlsim`` of the discrete observer;
* ``estimate``: ``design_observer`` + ``scenario.estimate`` (the float64 L0 reference);
* ``stepwise batch``: the batched evaluator with the previous ``simulate_batch`` (one
  vectorized step per sample) instead of the blocked one.

All run in the same process on the same candidates (feasible K_p drawn uniformly from the
default box, as in a converged population) over the shipped example's scenario
(2.5 s at 1 kHz); every J is checked against the ``estimate`` baseline first. Times are
medians over :data:`REPEATS` repeats. Then the full default run (10 x 40 individuals,
stall 10, t_f 2.5 s, truth simulation included) is timed over :data:`REPEATS` seeds
against the 5 s target. Exit status 1 when the target is missed.

Run: ``python3 benchmarks/mpga.py``.
"""

from __future__ import annotations

import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.signal import dlsim

from tflm_codegen.config.document import load_config
from tflm_codegen.design.discretize import observer_matrices
from tflm_codegen.design.observer import design_observer, measurement_matrix
from tflm_codegen.model.numerics import single_threaded_blas
from tflm_codegen.sim.scenario import estimate, simulate_truth
from tflm_codegen.sim.scenario_set import stack
from tflm_codegen.tuning.tune import Fitness, tune

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_section4.yaml"
"""The paper's K_p search on its section 4 scenario (one scenario; observer started at 0)."""
POPULATION = 360
"""Candidates per batched call (the children of one default generation)."""
NAIVE = 24
"""Candidates scored by the per-individual baselines (their rate does not depend on it)."""
REPEATS = 5
TARGET_S = 5.0


def _median_time(run: Callable[[], object]) -> float:
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _stepwise_fitness(config, truth, K_p: np.ndarray) -> np.ndarray:
    """The batched evaluator with the previous one-step-per-sample ``simulate_batch``."""
    design = design_observer(config)
    model, T = design.model, config.observer.sample_time
    gain = np.empty((K_p.shape[0], 4, 2))
    gain[:, :, 0], gain[:, :, 1] = design.K_e, K_p
    Phi, Gu, Gy = observer_matrices(model.A, model.B, gain, measurement_matrix(model), T)
    drive = (Gu[:, None, :] * truth.force[None, :, None]
             + np.einsum("pij,kj->pki", Gy, truth.measurements))
    xs = np.zeros((Phi.shape[0], truth.force.size, 4))
    PhiT = np.swapaxes(Phi, 1, 2)
    for k in range(truth.force.size - 1):
        xs[:, k + 1] = np.einsum("pi,pij->pj", xs[:, k], PhiT) + drive[:, k]
    return np.abs(truth.tip_deflection - xs @ model.tip_row).sum(axis=1) * T


def _dlsim_fitness(config, truth, K_p: np.ndarray) -> np.ndarray:
    values = []
    inputs = np.column_stack((truth.force, truth.measurements))
    for k in K_p:
        d = design_observer(config, K_p=k).discrete
        system = (d.Phi, np.column_stack((d.Gamma_u, d.Gamma_y)), d.C[1:], np.zeros((1, 3)),
                  d.sample_time)
        _, tip, _ = dlsim(system, inputs)
        values.append(np.abs(truth.tip_deflection - tip[:, 0]).sum() * d.sample_time)
    return np.array(values)


def _estimate_fitness(config, truth, K_p: np.ndarray) -> np.ndarray:
    values = []
    for k in K_p:
        est = estimate(design_observer(config, K_p=k), truth, config.observer.points, "zero")
        values.append(np.abs(truth.tip_deflection - est.tip_deflection).sum()
                      * config.observer.sample_time)
    return np.array(values)


def _feasible_population(fitness: Fitness, count: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    candidates = rng.uniform(-2000.0, 2000.0, (20 * count, 4))
    return candidates[np.isfinite(fitness(candidates))][:count]


def main() -> int:
    config = load_config(EXAMPLE)
    truth = simulate_truth(config)
    fitness = Fitness(config, stack([truth]))
    K_p = _feasible_population(fitness, POPULATION)
    few = K_p[:NAIVE]

    reference = _estimate_fitness(config, truth, few)
    for name, values in (("batched", fitness(few)), ("dlsim", _dlsim_fitness(config, truth, few)),
                         ("stepwise batch", _stepwise_fitness(config, truth, few))):
        worst = float(np.abs(values / reference - 1.0).max())
        if worst > 1e-9:
            print(f"FAIL: {name} J differs from the estimate baseline by {worst:.3g} relative")
            return 1

    with single_threaded_blas():  # as tune() runs it; every evaluator alike
        rates = {
            "batched (blocked error sums)": POPULATION / _median_time(lambda: fitness(K_p)),
            "batched, stepwise simulation": POPULATION / _median_time(
                lambda: _stepwise_fitness(config, truth, K_p)),
            "per individual: scipy.signal.dlsim": NAIVE / _median_time(
                lambda: _dlsim_fitness(config, truth, few)),
            "per individual: scenario.estimate": NAIVE / _median_time(
                lambda: _estimate_fitness(config, truth, few)),
        }
    batched = rates["batched (blocked error sums)"]
    print(f"fitness evaluations per second, {POPULATION} feasible K_p, 2500 samples "
          f"(median of {REPEATS})\n")
    print("| evaluator | evaluations/s | batched / this |")
    print("|---|---:|---:|")
    for name, rate in rates.items():
        print(f"| {name} | {rate:,.0f} | {batched / rate:.1f} |")

    runs = []
    for seed in range(REPEATS):
        start = time.perf_counter()
        result = tune(config, seed=seed)
        runs.append((time.perf_counter() - start, result))
    elapsed = statistics.median(t for t, _ in runs)
    evaluations = statistics.median(r.evaluations for _, r in runs)
    naive = evaluations / rates["per individual: scipy.signal.dlsim"]
    print(f"\nfull default run (10 x 40, stall 10, t_f 2.5 s, truth included), seeds "
          f"0..{REPEATS - 1}:")
    print(f"  median {elapsed:.2f} s for {evaluations:.0f} evaluations "
          f"(min {min(t for t, _ in runs):.2f} s, max {max(t for t, _ in runs):.2f} s)")
    print(f"  dlsim baseline at its measured rate: {naive:.1f} s; ratio {naive / elapsed:.1f}")
    verdict = "PASS" if elapsed <= TARGET_S else "FAIL"
    print(f"{verdict}: full run {elapsed:.2f} s <= target {TARGET_S:g} s "
          f"(ratio {TARGET_S / elapsed:.1f})")
    return 0 if verdict == "PASS" else 1


if __name__ == "__main__":
    sys.exit(main())
