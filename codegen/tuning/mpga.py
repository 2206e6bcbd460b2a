"""Multiple-population genetic algorithm (MPGA) minimizer, vectorized and seeded.

The paper tunes the tip-feedback observer gain ``K_p`` with an MPGA (section 3, Fig. 3,
fitness J of eq. 23): several populations with their own crossover and mutation
probabilities evolve side by side, exchange their best individuals by *immigration* and
feed an *elite population* (artificial selection) that no genetic operator ever touches.
The optimization stops when the best individual has been retained for a number of
generations. This module implements that scheme generically for any real vector in a box.

Algorithm
---------
Populations ``i = 0..M-1`` hold ``N`` real vectors of dimension ``d`` inside
``[lower, upper]``. Each population draws (from the seeded generator, once) its crossover
probability ``pc_i`` from ``crossover_range`` and its mutation probability ``pm_i`` from
``mutation_range``. Generation 0 is ``M*N`` points uniform in the box. Each further
generation does, for every population at once (arrays of shape ``(M, N, d)``):

1. **Ranking selection** — individuals are sorted by objective value, infeasible ones
   (NaN or ±inf) last. Feasible individuals get Baker's (1985) linear-ranking fitness
   with selective pressure ``SP =`` :data:`SELECTIVE_PRESSURE` (``SP`` for the best,
   ``2 - SP`` for the worst feasible); infeasible individuals get fitness 0 (a population
   without any feasible individual selects uniformly). ``G = N - K`` parents are drawn by
   **stochastic universal sampling** (SUS, Baker 1987: one random offset, ``G`` equally
   spaced pointers on the cumulative fitness), then shuffled to form pairs.
   ``K = max(1, round((1 - GENERATION_GAP) * N))`` (4 for ``N = 40``).
2. **Crossover** — each pair is recombined with the population's probability ``pc_i`` by
   **BLX-alpha blend crossover** (Eshelman & Schaffer 1993), ``alpha =``
   :data:`BLX_ALPHA`: every gene of each of the two children is drawn independently and
   uniformly from the parents' interval extended by ``alpha`` times its length on both
   sides, then clipped to the bounds. The spread is proportional to the parents' distance,
   so the search step shrinks automatically as a population converges (down to machine
   precision) and, with ``alpha = 0.5``, the population variance is roughly preserved
   under neutral selection, so a low mutation rate suffices. Clipping (rather than
   reflection) puts probability mass exactly on the bounds, which matters here: the
   paper's optimal ``K_p`` has a component at the bound ``-2000``. Pairs not crossed are
   copied.
3. **Mutation** — each gene mutates with the population's probability ``pm_i`` by
   Michalewicz's (1992) **non-uniform mutation** with shape ``b =`` :data:`NONUNIFORM_B`:
   the gene moves towards the upper or the lower bound (coin flip) by
   ``Δ = s (1 - r^((1 - t/T)^b))`` of its distance ``s`` to that bound, ``r ~ U(0, 1)``,
   ``t`` the generation and ``T = max_generations``. Early it can jump anywhere in the
   box, late it only fine-tunes; it never leaves the box.
4. **Reinsertion** — the ``G`` children replace the ``G`` worst individuals, i.e. the ``K``
   best parents survive (generation gap :data:`GENERATION_GAP`, as ``reins`` of
   Chipperfield's GA toolbox used by classic MPGA codes). Only the ``M*G`` children are
   evaluated, in one objective call per generation; survivors keep their values (the
   objective must be deterministic).
5. **Immigration** (ring) — the best individual of population ``i`` replaces the worst of
   population ``(i + 1) mod M``, for all ``i`` simultaneously (skipped when ``M = 1``).
6. **Artificial selection** — the elite population holds, per population, the best
   individual that population ever contained; no operator touches it. The overall best is
   the best elite member, hence the best-so-far value is monotone non-increasing.

The constants above were chosen on sphere, shifted sphere, Rastrigin and Rosenbrock
(``tests/tuning/test_mpga.py``): ``SP = 1.6`` keeps enough diversity to find Rastrigin's global
basin in a ``±2000`` box, which ``SP = 2`` misses in some seeds.

Termination and counting
------------------------
``generations`` counts evolution steps (1.–6.) after the initial population, so the
history holds ``generations + 1`` values (``history[0]`` is the initial population's best)
and the objective is called ``generations + 1`` times with ``M*N`` then ``M*G`` rows.
A generation *improves* when the best-so-far value strictly decreases. The stall counter
starts at the first generation that has a feasible best (generations whose best-so-far
is still ``inf`` do not count, so an all-infeasible run searches for ``max_generations``
generations before raising); the run stops with
``stopped_by == "stall"`` after ``stall_generations`` consecutive non-improving
generations, else with ``"max_generations"`` after ``max_generations`` generations. A flat
objective therefore stops at ``generations == stall_generations``. If no feasible point was
ever found, :class:`InfeasibleError` is raised.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tflm_codegen.config.tuning import MPGASettings
from tflm_codegen.errors import TflmError

__all__ = [
    "BLX_ALPHA",
    "GENERATION_GAP",
    "NONUNIFORM_B",
    "SELECTIVE_PRESSURE",
    "InfeasibleError",
    "MPGAResult",
    "minimize",
]

SELECTIVE_PRESSURE = 1.6
"""Linear-ranking selective pressure: fitness 1.6 for the best, 0.4 for the worst feasible."""

GENERATION_GAP = 0.9
"""Fraction of each population replaced by children every generation."""

BLX_ALPHA = 0.5
"""Extension factor of the BLX-alpha blend crossover (0.5: Eshelman & Schaffer's choice)."""

NONUNIFORM_B = 5.0
"""Shape exponent of Michalewicz's non-uniform mutation."""

Objective = Callable[[NDArray[np.float64]], ArrayLike]
Progress = Callable[[int, float], None]


class InfeasibleError(TflmError, RuntimeError):
    """No candidate with a finite objective value was found during the whole run.

    Parameters
    ----------
    generations : int
        Generations run.
    evaluations : int
        Objective values computed.
    """

    def __init__(self, generations: int, evaluations: int) -> None:
        self.generations = generations
        self.evaluations = evaluations
        super().__init__(
            f"MPGA found no feasible candidate (objective finite) in {evaluations} "
            f"evaluations over {generations} generations; widen the bounds or check "
            "the objective"
        )


@dataclass(frozen=True)
class MPGAResult:
    """Outcome of :func:`minimize`.

    Attributes
    ----------
    best : numpy.ndarray
        Best feasible point found, shape ``(d,)``.
    best_value : float
        Its (finite) objective value.
    generations : int
        Generations run after the initial population.
    history : numpy.ndarray
        Best-so-far value after each generation, shape ``(generations + 1,)``;
        monotone non-increasing; ``inf`` while nothing feasible was found.
    evaluations : int
        Objective values computed (rows passed to the objective).
    stopped_by : {'stall', 'max_generations'}
        Which termination criterion ended the run.
    """

    best: NDArray[np.float64]
    best_value: float
    generations: int
    history: NDArray[np.float64]
    evaluations: int
    stopped_by: Literal["stall", "max_generations"]


def _bounds(lower: ArrayLike, upper: ArrayLike) -> tuple[NDArray[np.float64], ...]:
    lo = np.atleast_1d(np.asarray(lower, dtype=float))
    hi = np.atleast_1d(np.asarray(upper, dtype=float))
    if lo.ndim != 1 or hi.shape != lo.shape or lo.size == 0:
        raise ValueError(
            f"lower and upper must be 1-D of the same non-zero length, "
            f"got shapes {lo.shape} and {hi.shape}"
        )
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError("lower and upper must be finite")
    if np.any(lo > hi):
        raise ValueError(f"lower must be <= upper element-wise, got {lo} and {hi}")
    return lo, hi


def _evaluate(objective: Objective, x: NDArray[np.float64]) -> NDArray[np.float64]:
    """One batch call; non-finite values (NaN, ±inf) become +inf (infeasible)."""
    values = np.asarray(objective(x.copy()), dtype=float)
    if values.shape != (x.shape[0],):
        raise ValueError(
            f"objective must return shape ({x.shape[0]},) for input {x.shape}, got {values.shape}"
        )
    return np.where(np.isfinite(values), values, np.inf)


def _rank_fitness(order: NDArray[np.intp], values: NDArray[np.float64]) -> NDArray[np.float64]:
    """Linear-ranking fitness (M, N) of sorted populations; infeasible get 0."""
    n = values.shape[1]
    sorted_values = np.take_along_axis(values, order, axis=1)
    feasible = np.isfinite(sorted_values)
    n_feasible = feasible.sum(axis=1, keepdims=True)
    rank = np.arange(n)[None, :]
    span = np.maximum(n_feasible - 1, 1)
    sp = SELECTIVE_PRESSURE
    fit_sorted = np.where(feasible, sp - 2.0 * (sp - 1.0) * rank / span, 0.0)
    # No feasible individual (or SP = 2 with one feasible at fitness 0): select uniformly.
    fit_sorted = np.where(fit_sorted.sum(axis=1, keepdims=True) > 0.0, fit_sorted, 1.0)
    fitness = np.empty_like(fit_sorted)
    np.put_along_axis(fitness, order, fit_sorted, axis=1)
    return fitness


def _sus(rng: np.random.Generator, fitness: NDArray[np.float64], count: int) -> NDArray[np.intp]:
    """Stochastic universal sampling of ``count`` indices per row of ``fitness``."""
    m, n = fitness.shape
    cum = np.cumsum(fitness, axis=1)
    cum /= cum[:, -1:]
    cum[:, -1] = 1.0
    pointers = (rng.random((m, 1)) + np.arange(count)[None, :]) / count
    rows = np.arange(m)[:, None]
    flat = np.searchsorted((cum + rows).ravel(), (pointers + rows).ravel(), side="right")
    picks = flat.reshape(m, count) - rows * n
    picks = np.clip(picks, 0, n - 1)
    # SUS returns indices in fitness order: shuffle each row so pairs are random.
    perm = np.argsort(rng.random((m, count)), axis=1)
    return np.take_along_axis(picks, perm, axis=1)


def _blend_crossover(
    rng: np.random.Generator,
    p1: NDArray[np.float64],
    p2: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    do_pair: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """BLX-alpha crossover of parent arrays (M, P, d), children clipped to the box.

    Pairs with ``do_pair`` False are copied unchanged.
    """
    a = BLX_ALPHA
    diff = p2 - p1
    u1 = rng.random(p1.shape) * (1.0 + 2.0 * a) - a
    u2 = rng.random(p1.shape) * (1.0 + 2.0 * a) - a
    c1 = np.clip(p1 + u1 * diff, lo, hi)
    c2 = np.clip(p1 + u2 * diff, lo, hi)
    cross = do_pair[..., None]
    return np.where(cross, c1, p1), np.where(cross, c2, p2)


def _nonuniform_mutation(
    rng: np.random.Generator,
    x: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    pm: NDArray[np.float64],
    progress: float,
) -> NDArray[np.float64]:
    """Michalewicz non-uniform mutation of (M, G, d) with per-population rate ``pm``."""
    mutate = rng.random(x.shape) < pm[:, None, None]
    up = rng.random(x.shape) < 0.5
    r = rng.random(x.shape)
    shrink = 1.0 - r ** ((1.0 - progress) ** NONUNIFORM_B)
    moved = np.where(up, x + shrink * (hi - x), x - shrink * (x - lo))
    return np.where(mutate, np.clip(moved, lo, hi), x)


def _update_elite(
    elite: NDArray[np.float64],
    elite_val: NDArray[np.float64],
    pop: NDArray[np.float64],
    values: NDArray[np.float64],
) -> None:
    """Artificial selection, in place: elite[i] becomes population i's best if better."""
    rows = np.arange(pop.shape[0])
    idx = np.argmin(values, axis=1)
    cand = values[rows, idx]
    better = cand < elite_val
    elite[better] = pop[rows[better], idx[better]]
    elite_val[better] = cand[better]


def minimize(
    objective: Objective,
    lower: ArrayLike,
    upper: ArrayLike,
    settings: MPGASettings | None = None,
    progress: Progress | None = None,
) -> MPGAResult:
    """Minimize ``objective`` over the box ``[lower, upper]`` with an MPGA.

    Parameters
    ----------
    objective : callable
        Maps an array ``(k, d)`` of candidates (a copy; may be modified) to ``k`` values
        to minimize. Called once per generation with all new candidates. NaN and ±inf
        mark infeasible candidates. Must be deterministic.
    lower, upper : array_like
        Per-element bounds, 1-D of length ``d`` (scalars mean ``d = 1``),
        ``lower <= upper``.
    settings : MPGASettings, optional
        Algorithm settings; ``MPGASettings()`` when omitted.
    progress : callable, optional
        Called as ``progress(generation, best_value)`` after each generation, including
        generation 0 (the initial population); ``best_value`` is ``inf`` while nothing
        feasible has been found.

    Returns
    -------
    MPGAResult
        Best feasible point, its value, history and counters.

    Raises
    ------
    InfeasibleError
        No candidate had a finite objective value.
    ValueError
        Bad bounds, or the objective returned the wrong shape.

    Examples
    --------
    >>> r = minimize(lambda x: (x**2).sum(axis=1), [-1.0, -1.0], [1.0, 1.0])
    >>> bool(r.best_value < 1e-6)
    True
    """
    s = MPGASettings() if settings is None else settings
    lo, hi = _bounds(lower, upper)
    d = lo.size
    m, n = s.populations, s.individuals
    keep = max(1, round((1.0 - GENERATION_GAP) * n))
    keep = min(keep, n - 1)
    g_off = n - keep
    pairs = math.ceil(g_off / 2)

    rng = np.random.default_rng(s.seed)
    pc = rng.uniform(*s.crossover_range, size=m)
    pm = rng.uniform(*s.mutation_range, size=m)

    pop = lo + rng.random((m, n, d)) * (hi - lo)
    values = _evaluate(objective, pop.reshape(m * n, d)).reshape(m, n)
    evaluations = m * n
    rows = np.arange(m)

    elite = pop[rows, np.argmin(values, axis=1)].copy()
    elite_val = np.full(m, np.inf)
    _update_elite(elite, elite_val, pop, values)
    best_value = float(elite_val.min())
    history = [best_value]
    if progress is not None:
        progress(0, best_value)

    stall = 0
    generation = 0
    stopped_by: Literal["stall", "max_generations"] = "max_generations"
    while generation < s.max_generations:
        generation += 1
        # 1. ranking + SUS (stable sort: ties keep index order, inf last).
        order = np.argsort(values, axis=1, kind="stable")
        fitness = _rank_fitness(order, values)
        parents_idx = _sus(rng, fitness, 2 * pairs)
        parents = pop[rows[:, None], parents_idx]
        # 2. crossover per pair with the population's pc.
        do_pair = rng.random((m, pairs)) < pc[:, None]
        c1, c2 = _blend_crossover(rng, parents[:, :pairs], parents[:, pairs:], lo, hi, do_pair)
        children = np.concatenate([c1, c2], axis=1)[:, :g_off]
        # 3. mutation with the population's pm.
        children = _nonuniform_mutation(rng, children, lo, hi, pm, generation / s.max_generations)
        child_values = _evaluate(objective, children.reshape(m * g_off, d)).reshape(m, g_off)
        evaluations += m * g_off
        # 4. reinsertion: the `keep` best parents survive.
        survivors = order[:, :keep]
        pop = np.concatenate([pop[rows[:, None], survivors], children], axis=1)
        values = np.concatenate(
            [np.take_along_axis(values, survivors, axis=1), child_values], axis=1
        )
        # 5. ring immigration: best of i replaces worst of i+1.
        if m > 1:
            best_idx = np.argmin(values, axis=1)
            worst_idx = np.argmax(values, axis=1)
            migrants = np.roll(pop[rows, best_idx], 1, axis=0)
            migrant_values = np.roll(values[rows, best_idx], 1)
            pop[rows, worst_idx] = migrants
            values[rows, worst_idx] = migrant_values
        # 6. artificial selection into the elite population.
        _update_elite(elite, elite_val, pop, values)
        new_best = float(elite_val.min())
        if new_best < best_value:
            stall = 0
        elif math.isfinite(best_value):
            stall += 1
        best_value = new_best
        history.append(best_value)
        if progress is not None:
            progress(generation, best_value)
        if stall >= s.stall_generations:
            stopped_by = "stall"
            break

    if not math.isfinite(best_value):
        raise InfeasibleError(generation, evaluations)
    i_best = int(np.argmin(elite_val))
    return MPGAResult(
        best=elite[i_best].copy(),
        best_value=best_value,
        generations=generation,
        history=np.asarray(history, dtype=float),
        evaluations=evaluations,
        stopped_by=stopped_by,
    )
