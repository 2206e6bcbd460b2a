r"""MPGA tuning of the observer gains (paper section 3, Fig. 3, eq. 23), over a scenario set.

Two searches (``tuning.search``):

* ``K_p`` (the paper's route): K_e is fixed (explicit, or from the Riccati equation eq.
  16–17) and the MPGA of :mod:`tflm_codegen.tuning.mpga` searches K_p in the box
  ``tuning.bounds`` (1/s per m);
* ``kalman``: the MPGA searches the process-noise weights of ``observer.kalman`` in log10
  within ``tuning.bounds``; each candidate is the steady-state Kalman filter of those
  weights, so every candidate is stable.

The fitness (:mod:`tflm_codegen.tuning.fitness`) is eq. 23 on the config's scenario, or an
aggregate over the scenario set ``tuning.scenarios`` (simulated once, on the executor).
With one scenario, objective ``tip`` and t_f = ``scenario.duration``, J of the configured
K_p equals the design report's ``metrics.ILO.tip_deflection.iae``.

An optimum on (or within 1 % of the box width of) a bound is reported: the bound, not the
fitness, may then decide the result (:meth:`TuningResult.on_bounds`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from tflm_codegen.config.document import Config
from tflm_codegen.config.observer import KalmanConfig
from tflm_codegen.config.tuning import MAX_SEED, Aggregate, MPGASettings, Objective, Search
from tflm_codegen.errors import ConfigError
from tflm_codegen.model.numerics import single_threaded_blas
from tflm_codegen.sim.executor import Executor
from tflm_codegen.sim.scenario import simulate_truth
from tflm_codegen.sim.scenario_set import expand, simulate_cases, stack
from tflm_codegen.tuning.fitness import Fitness
from tflm_codegen.tuning.mpga import minimize

__all__ = ["BOUND_MARGIN", "Fitness", "TuningResult", "mpga_settings", "prepare_fitness",
           "run_seeds", "spread", "tune"]

Progress = Callable[[int, float], None]

BOUND_MARGIN = 0.01
"""An optimum element closer to a bound than this share of the box width is on the bound."""


@dataclass(frozen=True)
class TuningResult:
    """Outcome of one MPGA run.

    Attributes
    ----------
    search : Search
        ``K_p`` or ``kalman``.
    point : ndarray (d,)
        Best candidate as searched: K_p (1/s per m) or log10 of the Kalman weights.
    lower, upper : ndarray (d,)
        The box it was searched in (same units as ``point``).
    K_p : ndarray (nx,) or None
        Best tip gain (``search: K_p``).
    K_e : ndarray (nx,) or None
        The fixed slider-position gain it was tuned with (``search: K_p``).
    kalman : KalmanConfig or None
        Best process-noise weights (``search: kalman``).
    J : float
        Its fitness (m s, or dimensionless for ``aggregate: relative``).
    J_conventional : float
        Fitness of the conventional observer (no tip feedback); inf if it is unstable.
    seed : int
    objective, aggregate : Objective, Aggregate
    scenarios : int
        Scenarios the fitness was computed on.
    final_time : float
        t_f in s.
    generations : int
        Generations after the initial population.
    history : ndarray (generations + 1,)
        Best J so far after each generation (the paper's Fig. 4).
    evaluations : int
        Fitness values computed.
    stopped_by : str
        ``stall`` or ``max_generations``.
    """

    search: Search
    point: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    K_p: np.ndarray | None
    K_e: np.ndarray | None
    kalman: KalmanConfig | None
    J: float
    J_conventional: float
    seed: int
    objective: Objective
    aggregate: Aggregate
    scenarios: int
    final_time: float
    generations: int
    history: np.ndarray
    evaluations: int
    stopped_by: str

    def bound_distances(self) -> np.ndarray:
        """(d, 2): distance of each element to its lower and upper bound, as a share of the
        box width (0 on the bound; NaN for a fixed element)."""
        width = self.upper - self.lower
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.column_stack(((self.point - self.lower) / width,
                                    (self.upper - self.point) / width))

    def on_bounds(self) -> list[tuple[int, str]]:
        """(element, ``lower``/``upper``) of every element within :data:`BOUND_MARGIN`."""
        found = []
        for i, (low, high) in enumerate(self.bound_distances()):
            if low < BOUND_MARGIN:
                found.append((i, "lower"))
            elif high < BOUND_MARGIN:
                found.append((i, "upper"))
        return found


def mpga_settings(config: Config, seed: int | None = None) -> MPGASettings:
    """MPGA settings of ``config.tuning``; ``seed`` overrides ``tuning.seed``."""
    settings = config.tuning.mpga
    return settings if seed is None else replace(settings, seed=seed)


def run_seeds(config: Config, seed: int | None, runs: int, option: str) -> range:
    """The MPGA seeds of ``runs`` runs, counting up from ``seed`` (default ``tuning.seed``).

    Raises
    ------
    ConfigError
        Named ``option``: a seed of the runs outside 0..:data:`MAX_SEED`, the range of
        ``tuning.seed`` (so that a config can repeat any run).
    """
    first = config.tuning.mpga.seed if seed is None else seed
    if not 0 <= first <= first + runs - 1 <= MAX_SEED:
        raise ConfigError(option, f"the seeds {first}..{first + runs - 1} leave the seed range",
                          f"seeds 0..{MAX_SEED} (as tuning.seed) are allowed")
    return range(first, first + runs)


def prepare_fitness(config: Config, executor: Executor | None = None,
                    progress: Callable[[int, int], None] | None = None) -> Fitness:
    """Simulate the truth of the scenario set (or the config's scenario) and build J;
    ``progress(done, total)`` counts the set's simulations (none for one scenario)."""
    spec = config.tuning.scenarios
    with single_threaded_blas():
        if spec is None:
            runs = [simulate_truth(config)]
        else:
            cases = expand(config, spec)
            if progress is not None:
                progress(0, len(cases))
            done = None if progress is None else (lambda k: progress(k, len(cases)))
            runs = simulate_cases(config, cases, executor, done)
        return Fitness(config, stack(runs), executor=executor)


def _box(config: Config) -> tuple[np.ndarray, np.ndarray]:
    lower, upper = np.array(config.tuning.lower), np.array(config.tuning.upper)
    if config.tuning.search == "kalman":
        return np.log10(lower), np.log10(upper)
    return lower, upper


def tune(config: Config, seed: int | None = None, fitness: Fitness | None = None,
         progress: Progress | None = None) -> TuningResult:
    """Run the MPGA on ``config`` and return the best candidate.

    Parameters
    ----------
    config : Config
    seed : int, optional
        Overrides ``tuning.seed``.
    fitness : Fitness, optional
        Reuse an evaluator (and its truth runs) across several seeds.
    progress : callable, optional
        ``progress(generation, best_J)`` after each generation (see :func:`mpga.minimize`).

    Raises
    ------
    tflm_codegen.tuning.mpga.InfeasibleError
        No candidate in the box gives a stable observer.
    """
    fitness = fitness or prepare_fitness(config)
    settings = mpga_settings(config, seed)
    lower, upper = _box(config)
    with single_threaded_blas():
        result = minimize(fitness, lower, upper, settings, progress)
        conventional = fitness.conventional()
    kalman = fitness.kalman(result.best) if fitness.search == "kalman" else None
    t = config.tuning
    return TuningResult(
        search=fitness.search, point=result.best, lower=lower, upper=upper,
        K_p=result.best if fitness.search == "K_p" else None,
        K_e=fitness.K_e, kalman=kalman, J=result.best_value, J_conventional=conventional,
        seed=settings.seed, objective=t.objective, aggregate=t.aggregate,
        scenarios=1 if t.scenarios is None else t.scenarios.size, final_time=t.final_time,
        generations=result.generations, history=result.history,
        evaluations=result.evaluations, stopped_by=result.stopped_by,
    )


def spread(values: Sequence[float]) -> dict[str, float]:
    """Minimum, median, maximum and relative spread (max − min) / median of best J values."""
    v = np.asarray(values, dtype=float)
    median = float(np.median(v))
    return {"min": float(v.min()), "median": median, "max": float(v.max()),
            "relative": float((v.max() - v.min()) / median) if median > 0 else 0.0}

