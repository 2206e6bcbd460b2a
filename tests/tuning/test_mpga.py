"""Tests of the multiple-population genetic algorithm (:mod:`tflm_codegen.tuning.mpga`).

Tolerances are relative to the paper's use: K_p is searched in ``[-2000, 2000]`` (box
width 4000) and reported to 0.1, i.e. 2.5e-5 of the width. The sphere tests demand a
distance of 1e-3 (2.5e-7 of the width, 100 times finer than the paper needs). Every
generation bound below is the maximum measured over seeds 0..49 with the default
settings, plus a margin (numbers in the comments); the tests run seeds 0..2.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tflm_codegen.config.tuning import MPGASettings
from tflm_codegen.errors import TflmError
from tflm_codegen.tuning.mpga import GENERATION_GAP, InfeasibleError, MPGAResult, minimize

SEEDS = (0, 1, 2)
SHIFT = np.array([1234.5, -777.7, 10.0, -1999.0])  # last component 1 from the bound


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum(x**2, axis=1)


def shifted_sphere(x: np.ndarray) -> np.ndarray:
    return np.sum((x - SHIFT) ** 2, axis=1)


def rastrigin(x: np.ndarray) -> np.ndarray:
    return 10.0 * x.shape[1] + np.sum(x**2 - 10.0 * np.cos(2.0 * np.pi * x), axis=1)


def rosenbrock(x: np.ndarray) -> np.ndarray:
    return 100.0 * (x[:, 1] - x[:, 0] ** 2) ** 2 + (1.0 - x[:, 0]) ** 2


def box(half_width: float, d: int) -> tuple[np.ndarray, np.ndarray]:
    return -half_width * np.ones(d), half_width * np.ones(d)


def first_generation_below(result: MPGAResult, value: float) -> int:
    """Generation at which the best-so-far value first reached ``value``."""
    hits = np.flatnonzero(result.history <= value)
    assert hits.size, f"never reached {value}; best {result.best_value}"
    return int(hits[0])


def children_per_population(n: int) -> int:
    return n - min(max(1, round((1.0 - GENERATION_GAP) * n)), n - 1)


class CallRecorder:
    """Wraps an objective; records every batch passed to it."""

    def __init__(self, fn) -> None:
        self.fn = fn
        self.batches: list[np.ndarray] = []

    def __call__(self, x: np.ndarray) -> np.ndarray:
        self.batches.append(x.copy())
        return self.fn(x)


# --- convergence on standard test functions -------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_sphere_d4_wide_bounds(seed: int) -> None:
    lo, hi = box(2000.0, 4)
    result = minimize(sphere, lo, hi, MPGASettings(seed=seed))
    # distance 1e-3 <=> value 1e-6; measured: reached by generation <= 59, final <= 2e-17.
    assert np.linalg.norm(result.best) <= 1e-3
    assert first_generation_below(result, 1e-6) <= 100
    assert result.best_value == sphere(result.best[None])[0]


@pytest.mark.parametrize("seed", SEEDS)
def test_shifted_sphere_optimum_near_bound(seed: int) -> None:
    lo, hi = box(2000.0, 4)
    result = minimize(shifted_sphere, lo, hi, MPGASettings(seed=seed))
    # measured: value 1e-6 reached by generation <= 56; the optimum is found exactly.
    assert np.linalg.norm(result.best - SHIFT) <= 1e-3
    assert first_generation_below(result, 1e-6) <= 100


@pytest.mark.parametrize(("d", "half_width", "max_generation"), [(2, 5.12, 50), (4, 2000.0, 150)])
@pytest.mark.parametrize("seed", SEEDS)
def test_rastrigin_global_basin(seed: int, d: int, half_width: float, max_generation: int) -> None:
    # Every non-global local minimum of Rastrigin has f >= 0.995, so f < 0.5 proves the
    # global basin; f <= 1e-6 means |x| <~ 7e-5 (f ~ (1 + 20 pi^2) |x|^2 near 0).
    lo, hi = box(half_width, d)
    result = minimize(rastrigin, lo, hi, MPGASettings(seed=seed))
    assert result.best_value < 0.5
    assert np.linalg.norm(result.best) <= 1e-4
    # measured first generation with f <= 1e-6: d=2 +-5.12 <= 26, d=4 +-2000 <= 105.
    assert first_generation_below(result, 1e-6) <= max_generation


@pytest.mark.parametrize("seed", SEEDS)
def test_rosenbrock_d2(seed: int) -> None:
    lo, hi = box(2.048, 2)
    result = minimize(rosenbrock, lo, hi, MPGASettings(seed=seed))
    # measured over 50 seeds: f <= 1e-4 by generation <= 55; final f <= 6.5e-6 and
    # distance <= 5.7e-3 (the valley floor is flat: Hessian eigenvalues 0.4 and 1002).
    assert first_generation_below(result, 1e-4) <= 100
    assert result.best_value <= 1e-5
    assert np.linalg.norm(result.best - 1.0) <= 1e-2


def test_optimum_on_the_bound_is_reached_exactly() -> None:
    # Like the paper's K_p = [-2000, ...]: clipping places children exactly on a bound.
    lo, hi = box(2000.0, 4)
    result = minimize(lambda x: np.sum(x, axis=1), lo, hi, MPGASettings(seed=0))
    np.testing.assert_array_equal(result.best, lo)
    assert first_generation_below(result, -8000.0) <= 30  # measured <= 12


# --- history, termination, counting ---------------------------------------------------


@pytest.mark.parametrize("populations", [1, 2, 10])
def test_history_is_monotone_and_matches_progress(populations: int) -> None:
    calls: list[tuple[int, float]] = []
    lo, hi = box(2000.0, 4)
    settings = MPGASettings(populations=populations, individuals=20, seed=3)
    result = minimize(rastrigin, lo, hi, settings, progress=lambda g, v: calls.append((g, v)))
    assert result.history.shape == (result.generations + 1,)
    assert np.all(np.diff(result.history) <= 0.0)
    assert result.history[-1] == result.best_value
    assert [g for g, _ in calls] == list(range(result.generations + 1))
    np.testing.assert_array_equal([v for _, v in calls], result.history)
    assert all(isinstance(v, float) for _, v in calls)


@pytest.mark.parametrize("stall", [1, 4, 10])
def test_flat_objective_stops_after_exactly_stall_generations(stall: int) -> None:
    settings = MPGASettings(populations=3, individuals=10, stall_generations=stall, seed=0)
    result = minimize(lambda x: np.zeros(len(x)), [-1.0, -1.0], [1.0, 1.0], settings)
    assert result.stopped_by == "stall"
    assert result.generations == stall
    np.testing.assert_array_equal(result.history, np.zeros(stall + 1))
    assert result.evaluations == 3 * 10 + stall * 3 * children_per_population(10)


def test_stall_counts_generations_since_last_strict_improvement() -> None:
    lo, hi = box(5.12, 2)
    settings = MPGASettings(stall_generations=6, seed=1)
    result = minimize(rastrigin, lo, hi, settings)
    assert result.stopped_by == "stall"
    last = result.generations - settings.stall_generations  # last improving generation
    assert last >= 1
    assert result.history[last] < result.history[last - 1]
    assert np.all(result.history[last:] == result.history[last])


def test_max_generations_respected() -> None:
    lo, hi = box(2000.0, 4)
    settings = MPGASettings(max_generations=5, stall_generations=10, seed=0)
    result = minimize(sphere, lo, hi, settings)
    assert result.stopped_by == "max_generations"
    assert result.generations == 5
    assert result.history.shape == (6,)
    assert result.evaluations == 400 + 5 * 10 * children_per_population(40)


def test_one_batch_call_per_generation() -> None:
    recorder = CallRecorder(sphere)
    lo, hi = box(2000.0, 3)
    settings = MPGASettings(populations=5, individuals=12, seed=4)
    result = minimize(recorder, lo, hi, settings)
    assert len(recorder.batches) == result.generations + 1
    sizes = [b.shape for b in recorder.batches]
    assert sizes[0] == (5 * 12, 3)
    assert set(sizes[1:]) == {(5 * children_per_population(12), 3)}
    assert sum(s[0] for s in sizes) == result.evaluations
    every = np.concatenate(recorder.batches)
    assert np.all(every >= lo) and np.all(every <= hi)


def test_zero_probabilities_only_recombine_existing_individuals() -> None:
    # crossover_range = mutation_range = (0, 0): pc_i = pm_i = 0, so every child is a copy
    # of an initial individual (selection, reinsertion and immigration only move them).
    recorder = CallRecorder(sphere)
    settings = MPGASettings(
        populations=3, individuals=8, crossover_range=(0, 0), mutation_range=(0, 0), seed=2
    )
    result = minimize(recorder, *box(10.0, 2), settings)
    initial = {tuple(row) for row in recorder.batches[0]}
    later = {tuple(row) for b in recorder.batches[1:] for row in b}
    assert later <= initial
    assert tuple(result.best) in initial


# --- reproducibility ------------------------------------------------------------------


def test_same_seed_identical_result() -> None:
    lo, hi = box(2000.0, 4)
    rec_a, rec_b = CallRecorder(rastrigin), CallRecorder(rastrigin)
    a = minimize(rec_a, lo, hi, MPGASettings(seed=7))
    b = minimize(rec_b, lo, hi, MPGASettings(seed=7))
    np.testing.assert_array_equal(a.best, b.best)
    np.testing.assert_array_equal(a.history, b.history)
    assert (a.best_value, a.generations, a.evaluations, a.stopped_by) == (
        b.best_value,
        b.generations,
        b.evaluations,
        b.stopped_by,
    )
    assert len(rec_a.batches) == len(rec_b.batches)
    for xa, xb in zip(rec_a.batches, rec_b.batches, strict=True):
        np.testing.assert_array_equal(xa, xb)


def test_different_seed_different_trajectory() -> None:
    lo, hi = box(2000.0, 4)
    rec_a, rec_b = CallRecorder(rastrigin), CallRecorder(rastrigin)
    a = minimize(rec_a, lo, hi, MPGASettings(seed=7))
    b = minimize(rec_b, lo, hi, MPGASettings(seed=8))
    assert not np.array_equal(rec_a.batches[0], rec_b.batches[0])
    assert a.history.shape != b.history.shape or not np.array_equal(a.history, b.history)


def test_default_settings_are_reproducible() -> None:
    lo, hi = box(1.0, 2)
    a = minimize(sphere, lo, hi)
    b = minimize(sphere, lo, hi, MPGASettings())
    np.testing.assert_array_equal(a.history, b.history)


# --- infeasibility --------------------------------------------------------------------


def constrained(x: np.ndarray) -> np.ndarray:
    """Sphere around (3, 0), infeasible (inf) for x0 > 1 and NaN for x1 > 1500.

    The constrained optimum (1, 0) lies on the infeasible boundary.
    """
    values = (x[:, 0] - 3.0) ** 2 + x[:, 1] ** 2
    values = np.where(x[:, 0] > 1.0, np.inf, values)
    return np.where(x[:, 1] > 1500.0, np.nan, values)


@pytest.mark.parametrize("seed", SEEDS)
def test_infeasible_candidates_never_returned(seed: int) -> None:
    recorder = CallRecorder(constrained)
    lo, hi = box(2000.0, 2)
    result = minimize(recorder, lo, hi, MPGASettings(seed=seed))
    assert result.best[0] <= 1.0 and result.best[1] <= 1500.0
    assert math.isfinite(result.best_value)
    assert result.best_value == constrained(result.best[None])[0]
    assert np.all(np.isfinite(result.history))
    np.testing.assert_allclose(result.best, [1.0, 0.0], atol=1e-3)
    # the search did meet infeasible points, as intended
    every = np.concatenate(recorder.batches)
    assert np.any(every[:, 0] > 1.0) and np.any(every[:, 1] > 1500.0)


def test_few_feasible_points_initially() -> None:
    # Only x0 < -1900 is feasible (2.5 % of the box): ranking puts the infeasible last.
    def objective(x: np.ndarray) -> np.ndarray:
        return np.where(x[:, 0] < -1900.0, np.sum((x - [-1900.0, 5.0]) ** 2, axis=1), np.inf)

    lo, hi = box(2000.0, 2)
    result = minimize(objective, lo, hi, MPGASettings(seed=0))
    assert result.best[0] < -1900.0
    np.testing.assert_allclose(result.best, [-1900.0, 5.0], atol=1e-3)


@pytest.mark.parametrize("bad", [np.inf, np.nan, -np.inf])
def test_all_infeasible_raises(bad: float) -> None:
    lo, hi = box(1.0, 2)
    settings = MPGASettings(populations=2, individuals=6, max_generations=7, seed=0)
    with pytest.raises(InfeasibleError, match="no feasible candidate") as info:
        minimize(lambda x: np.full(len(x), bad), lo, hi, settings)
    assert isinstance(info.value, TflmError)
    # stall counting starts only at the first feasible best: the whole budget is spent
    assert info.value.generations == 7
    assert info.value.evaluations == 12 + 7 * 2 * children_per_population(6)


def test_first_feasible_point_late_starts_stall_counter() -> None:
    calls = []

    def objective(x: np.ndarray) -> np.ndarray:
        calls.append(len(x))
        if len(calls) <= 4:  # generations 0..3 entirely infeasible
            return np.full(len(x), np.inf)
        return np.zeros(len(x))

    settings = MPGASettings(populations=2, individuals=6, stall_generations=3, seed=0)
    result = minimize(objective, [0.0], [1.0], settings)
    assert result.stopped_by == "stall"
    assert result.generations == 4 + 3
    assert np.all(np.isinf(result.history[:4]))
    assert np.all(result.history[4:] == 0.0)


# --- argument and settings validation -------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("populations", 0),
        ("populations", 2.0),
        ("populations", True),
        ("individuals", 1),
        ("crossover_range", (0.9, 0.7)),
        ("crossover_range", (-0.1, 0.5)),
        ("crossover_range", (0.5,)),
        ("crossover_range", "ab"),
        ("mutation_range", (0.0, 1.5)),
        ("mutation_range", None),
        ("stall_generations", 0),
        ("max_generations", 0),
        ("seed", -1),
        ("seed", 1.5),
        ("seed", None),
    ],
)
def test_settings_validation_names_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=f"MPGASettings.{field}"):
        MPGASettings(**{field: value})


def test_settings_frozen_and_normalized() -> None:
    s = MPGASettings(crossover_range=[0.5, 0.6], mutation_range=(0, 1))
    assert s.crossover_range == (0.5, 0.6)
    assert s.mutation_range == (0.0, 1.0)
    hash(s)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.seed = 3  # type: ignore[misc]


@pytest.mark.parametrize(
    ("lower", "upper"),
    [([0.0, 1.0], [1.0]), ([2.0], [1.0]), ([np.nan], [1.0]), ([], []), ([[0.0]], [[1.0]])],
)
def test_bad_bounds_raise(lower: list, upper: list) -> None:
    with pytest.raises(ValueError, match="lower"):
        minimize(sphere, lower, upper)


def test_objective_wrong_shape_raises() -> None:
    with pytest.raises(ValueError, match="objective must return shape"):
        minimize(lambda x: np.sum(x), [0.0, 0.0], [1.0, 1.0])


def test_degenerate_bounds_and_scalar_bounds() -> None:
    result = minimize(sphere, [3.0, -1.0], [3.0, 1.0], MPGASettings(seed=0))
    assert result.best[0] == 3.0
    assert abs(result.best[1]) <= 1e-6
    scalar = minimize(sphere, -1.0, 1.0, MPGASettings(seed=0))
    assert scalar.best.shape == (1,)
