r"""MPGA tuning of the tip-feedback gain K_p (paper section 3, Fig. 3, eq. 23).

K_e is fixed (explicit in the config, or from the Riccati equation eq. 16–17); the MPGA of
:mod:`tflm_codegen.tuning.mpga` searches K_p in the box ``tuning.bounds`` to minimize

.. math:: J(K_p) = \int_0^{t_f} |\tilde\omega(L, t)|\,dt \quad\text{(eq. 23, objective ``tip``)}
          \qquad\text{or}\qquad
          J(K_p) = \int_0^{t_f} \sum_l |\tilde w(x_l, t)|\,dt \quad\text{(``points``)},

in m s, where the errors are truth − estimate against the FE truth plant running the
scenario of section 4 (measurement noise as configured). The integral is the rectangle
rule over the samples t_k = k T < t_f, exactly as ``iae`` of the design report: with
t_f = ``scenario.duration`` the ``tip`` objective of the configured K_p equals the
report's ``metrics.ILO.tip_deflection.iae``.

Evaluation (:class:`Fitness`): the truth plant is simulated once; every generation's
candidates are discretized in one batched ZOH, candidates whose discrete observer has
spectral radius >= 1 − ``observer.STABILITY_MARGIN`` get J = inf without being simulated,
and the feasible ones are simulated together by :func:`tflm_codegen.sim.batch.simulate_batch`
(outputs only).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from threadpoolctl import threadpool_limits

from tflm_codegen.config.document import Config
from tflm_codegen.config.tuning import MPGASettings
from tflm_codegen.design.discretize import observer_matrices, spectral_radius
from tflm_codegen.design.observer import (
    STABILITY_MARGIN,
    ObserverDesign,
    design_observer,
    measurement_matrix,
)
from tflm_codegen.sim.batch import simulate_batch
from tflm_codegen.sim.scenario import Trajectory, simulate_truth
from tflm_codegen.tuning.mpga import minimize

__all__ = ["Fitness", "TuningResult", "mpga_settings", "single_threaded_blas", "spread", "tune"]

Progress = Callable[[int, float], None]


class Fitness:
    """J(K_p) of eq. 23 (or its ``points`` variant) for whole populations of K_p.

    Parameters
    ----------
    config : Config
        Plant, observer (sample time, points, K_e or Riccati weights), scenario and
        ``tuning.objective`` / ``tuning.final_time``.
    truth : Trajectory, optional
        The scenario run of the truth plant; simulated here when omitted.
    design : ObserverDesign, optional
        Source of the model and K_e; ``design_observer(config)`` when omitted.

    Attributes
    ----------
    K_e : ndarray (nx,)
        The fixed slider-position gain.
    samples : int
        Samples t_k = k T in [0, t_f) that enter the integral.
    """

    def __init__(self, config: Config, truth: Trajectory | None = None,
                 design: ObserverDesign | None = None) -> None:
        design = design or design_observer(config)
        truth = truth or simulate_truth(config)
        model = design.model
        self.K_e = design.K_e.copy()
        self._A, self._B = model.A, model.B
        self._C = measurement_matrix(model)
        self._T = config.observer.sample_time
        self.samples = min(round(config.tuning.final_time / self._T), truth.time.size)
        n = self.samples
        if config.tuning.objective == "tip":
            self._rows = model.tip_row[None, :]
            self._target = truth.tip_deflection[:n, None]
        else:
            self._rows = model.deflection_rows(config.observer.points)
            self._target = truth.deflection[:n]
        self._u = truth.force[:n]
        self._y = truth.measurements[:n]

    def feasible(self, K_p: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """Which candidates are stable, and the discrete matrices of those that are.

        Parameters
        ----------
        K_p : ndarray (k, nx)
            Candidate tip gains, 1/s per m.

        Returns
        -------
        mask : ndarray (k,) of bool
            Spectral radius of Φ finite and < 1 − STABILITY_MARGIN.
        matrices : tuple
            Φ (f, nx, nx), Γ_u (f, nx), Γ_y (f, nx, 2) of the f feasible candidates.
        """
        gain = np.empty((K_p.shape[0], self.K_e.size, 2))
        gain[:, :, 0] = self.K_e
        gain[:, :, 1] = K_p
        Phi, Gamma_u, Gamma_y = observer_matrices(self._A, self._B, gain, self._C, self._T)
        mask = np.isfinite(Phi).all(axis=(1, 2))
        mask[mask] = spectral_radius(Phi[mask]) < 1.0 - STABILITY_MARGIN
        return mask, (Phi[mask], Gamma_u[mask], Gamma_y[mask])

    def __call__(self, K_p: np.ndarray) -> np.ndarray:
        """J in m s of each candidate (k, nx) -> (k,); inf for infeasible candidates."""
        K_p = np.atleast_2d(np.asarray(K_p, dtype=float))
        values = np.full(K_p.shape[0], np.inf)
        mask, (Phi, Gamma_u, Gamma_y) = self.feasible(K_p)
        if mask.any():
            outputs = simulate_batch(Phi, Gamma_u, Gamma_y, self._u, self._y,
                                     np.zeros(self.K_e.size), rows=self._rows)
            errors = self._target[None] - outputs[:, :self.samples]
            values[mask] = np.abs(errors).sum(axis=(1, 2)) * self._T
        return values


@dataclass(frozen=True)
class TuningResult:
    """Outcome of one MPGA run.

    Attributes
    ----------
    K_p : ndarray (nx,)
        Best tip gain found (always feasible).
    K_e : ndarray (nx,)
        The fixed slider-position gain it was tuned with.
    J : float
        Its fitness in m s.
    J_conventional : float
        Fitness of K_p = 0 (the conventional observer, CO) in m s; inf if CO is unstable.
    seed : int
    objective : str
        ``tip`` or ``points``.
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

    K_p: np.ndarray
    K_e: np.ndarray
    J: float
    J_conventional: float
    seed: int
    objective: str
    final_time: float
    generations: int
    history: np.ndarray
    evaluations: int
    stopped_by: str


def single_threaded_blas() -> threadpool_limits:
    """Context limiting BLAS to one thread while populations are evaluated.

    The evaluator's matrices are tiny (nx <= 14); a multi-threaded OpenBLAS only hands
    them between threads, and on a loaded 2-core machine those hand-offs stall: the full
    default run measured 7.8 s median (30 s worst) with threads, 0.85 s without.
    """
    return threadpool_limits(limits=1, user_api="blas")


def mpga_settings(config: Config, seed: int | None = None) -> MPGASettings:
    """MPGA settings of ``config.tuning``; ``seed`` overrides ``tuning.seed``."""
    settings = config.tuning.mpga
    return settings if seed is None else replace(settings, seed=seed)


def tune(config: Config, seed: int | None = None, fitness: Fitness | None = None,
         progress: Progress | None = None) -> TuningResult:
    """Run the MPGA on ``config`` and return the best K_p.

    Parameters
    ----------
    config : Config
    seed : int, optional
        Overrides ``tuning.seed``.
    fitness : Fitness, optional
        Reuse an evaluator (and its truth run) across several seeds.
    progress : callable, optional
        ``progress(generation, best_J)`` after each generation (see :func:`mpga.minimize`).

    Raises
    ------
    tflm_codegen.tuning.mpga.InfeasibleError
        No candidate in the box gives a stable observer.
    """
    fitness = fitness or Fitness(config)
    settings = mpga_settings(config, seed)
    with single_threaded_blas():
        result = minimize(fitness, config.tuning.lower, config.tuning.upper, settings, progress)
    return TuningResult(
        K_p=result.best, K_e=fitness.K_e.copy(), J=result.best_value,
        J_conventional=float(fitness(np.zeros((1, fitness.K_e.size)))[0]),
        seed=settings.seed, objective=config.tuning.objective,
        final_time=config.tuning.final_time, generations=result.generations,
        history=result.history, evaluations=result.evaluations, stopped_by=result.stopped_by,
    )


def spread(values: Sequence[float]) -> dict[str, float]:
    """Minimum, median, maximum and relative spread (max − min) / median of best J values."""
    v = np.asarray(values, dtype=float)
    median = float(np.median(v))
    return {"min": float(v.min()), "median": median, "max": float(v.max()),
            "relative": float((v.max() - v.min()) / median) if median > 0 else 0.0}
