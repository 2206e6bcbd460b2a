r"""The fitness J of observer candidates over a scenario set (paper eq. 23, generalized).

Candidates are K_p vectors (``search: K_p``, K_e fixed; the paper's route) or log10 of
the Kalman process-noise weights (``search: kalman``; every candidate is stable by
construction). Each candidate's discrete observer runs on every scenario of the set
(:func:`tflm_codegen.sim.batch.batch_error_sums`, all candidates and scenarios at once), from
x̂[0] of ``scenario.observer_start``, and is scored on the samples t_k in
[``scenario.metrics_start``, t_f) against the FE truth:

* per scenario s, J_s = Σ_k |e(t_k)| T in m s, e the error of ω(L) (objective ``tip``, eq.
  23) or the sum over ``observer.points`` (``points``);
* ``aggregate: mean`` / ``worst``: the mean / largest J_s (one scenario: eq. 23 itself);
* ``aggregate: relative`` (objective ``points``): with the normalized RMS error
  ε_{s,l} = RMS(e)/RMS(w) at point l and ε^st_{s,l} that of the static estimate
  (measured tip × φ₁(x_l)/φ₁(L), :mod:`tflm_codegen.sim.baselines`) on the same run,

  .. math:: J = \Big(\prod_{s,l} \frac{\varepsilon_{s,l}}{\varepsilon^{st}_{s,l}}\Big)^{1/(S P)}
            \cdot \max_{s,l} \frac{\varepsilon_{s,l}}{\varepsilon^{st}_{s,l}}
            \cdot \max\Big(1, \frac{\max_{s,l}\varepsilon_{s,l}}{\varepsilon_{lim}}\Big)^3 :

  the geometric-mean ratio to the sceptic's estimate, times the worst ratio, times a
  soft limit ``tuning.error_limit`` on the largest error. Dimensionless; < 1 beats the
  static estimate.

Unstable candidates (spectral radius >= 1 − ``STABILITY_MARGIN``) get J = inf without
being simulated. The scoring of a population is split into one chunk per worker of the
executor (:mod:`tflm_codegen.sim.executor`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tflm_codegen.config.document import Config
from tflm_codegen.config.observer import KalmanConfig, SensorNoise
from tflm_codegen.config.tuning import Aggregate
from tflm_codegen.design.discretize import observer_matrices, spectral_radius
from tflm_codegen.design.kalman import kalman_gain
from tflm_codegen.design.observer import (
    STABILITY_MARGIN,
    ObserverDesign,
    conventional_design,
    design_observer,
    measurement_matrix,
)
from tflm_codegen.errors import DesignError
from tflm_codegen.model.modal import ModalModel
from tflm_codegen.sim.baselines import static_ratio
from tflm_codegen.sim.batch import batch_error_sums
from tflm_codegen.sim.executor import Executor, InProcess
from tflm_codegen.sim.scenario import initial_estimate, scored_rows
from tflm_codegen.sim.scenario_set import ScenarioData

__all__ = ["Fitness", "KalmanCandidates", "KpCandidates", "Problem"]


@dataclass(frozen=True)
class Problem:
    """Everything a worker needs to score observers on the scenario set.

    Attributes
    ----------
    force, measurements : ndarray (S, N), (S, N, 2)
        Inputs of the first N samples (t_k < t_f).
    x0 : ndarray (S, nx)
        Observer start per scenario.
    rows : ndarray (r, nx)
        Output rows scored (tip, or the points).
    target : ndarray (S, N, r)
        True outputs.
    start : int
        First scored sample (``scenario.metrics_start``).
    sample_time : float
    aggregate : Aggregate
    static_nrms : ndarray (S, r) or None
        ε^st of the ``relative`` aggregate.
    error_limit : float
    """

    force: np.ndarray
    measurements: np.ndarray
    x0: np.ndarray
    rows: np.ndarray
    target: np.ndarray
    start: int
    sample_time: float
    aggregate: Aggregate
    static_nrms: np.ndarray | None
    error_limit: float

    def score(self, Phi: np.ndarray, Gamma_u: np.ndarray, Gamma_y: np.ndarray) -> np.ndarray:
        """J of each observer (P,), inf where unstable."""
        values = np.full(Phi.shape[0], np.inf)
        stable = np.isfinite(Phi).all(axis=(1, 2))
        stable[stable] = spectral_radius(Phi[stable]) < 1.0 - STABILITY_MARGIN
        if not stable.any():
            return values
        relative = self.aggregate == "relative"
        sums = batch_error_sums(Phi[stable], Gamma_u[stable], Gamma_y[stable], self.force,
                                self.measurements, self.x0, self.rows, self.target,
                                self.start, power=2 if relative else 1)
        values[stable] = self._aggregate(sums)
        return values

    def _aggregate(self, sums: np.ndarray) -> np.ndarray:
        """The error sums (P, S, r) of the scored samples (Σ e² for the relative aggregate,
        else Σ |e|) -> J (P,)."""
        if self.aggregate != "relative":
            per_scenario = sums.sum(axis=2) * self.sample_time
            return per_scenario.max(axis=1) if self.aggregate == "worst" \
                else per_scenario.mean(axis=1)
        truth_rms = np.sqrt(np.mean(self.target[:, self.start:] ** 2, axis=1))
        scored = self.target.shape[1] - self.start
        nrms = np.sqrt(sums / scored) / truth_rms[None]
        assert self.static_nrms is not None, "set for the relative aggregate"
        ratio = nrms / self.static_nrms[None]
        geometric = np.exp(np.log(ratio).mean(axis=(1, 2)))
        limit = np.maximum(1.0, nrms.max(axis=(1, 2)) / self.error_limit) ** 3
        return geometric * ratio.max(axis=(1, 2)) * limit


@dataclass(frozen=True)
class KpCandidates:
    """K_p vectors (k, nx) → discrete observers with the fixed K_e (one stacked ZOH)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    K_e: np.ndarray
    sample_time: float

    def observers(self, candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        gain = np.empty((candidates.shape[0], self.K_e.size, 2))
        gain[:, :, 0] = self.K_e
        gain[:, :, 1] = candidates
        return observer_matrices(self.A, self.B, gain, self.C, self.sample_time)


@dataclass(frozen=True)
class KalmanCandidates:
    """log10 Kalman weights (k, m) → the steady-state Kalman observers."""

    model: ModalModel
    C: np.ndarray
    template: KalmanConfig
    noise: SensorNoise
    sample_time: float

    def weights(self, candidate: np.ndarray) -> KalmanConfig:
        return self.template.with_weights(tuple(float(v) for v in 10.0 ** candidate))

    def observers(self, candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Φ, Γ_u, Γ_y of each candidate; all NaN where the Riccati equation has no accurate
        solution (scored as unusable, J = inf)."""
        nx = self.model.state_dim
        Phi = np.full((candidates.shape[0], nx, nx), np.nan)
        Gamma_u, Gamma_y = np.full((candidates.shape[0], nx), np.nan), np.full(
            (candidates.shape[0], nx, 2), np.nan)
        for i, candidate in enumerate(candidates):
            try:
                gain = kalman_gain(self.model, self.C, self.weights(candidate), self.noise,
                                   self.sample_time)
            except DesignError:
                continue
            Phi[i], Gamma_u[i], Gamma_y[i] = gain.A_d - gain.L @ self.C, gain.B_d, gain.L
        return Phi, Gamma_u, Gamma_y


def _score_chunk(problem: Problem, builder: KpCandidates | KalmanCandidates,
                 candidates: np.ndarray) -> np.ndarray:
    return problem.score(*builder.observers(candidates))


class Fitness:
    """J of whole populations of candidates (module doc) over a scenario set.

    Parameters
    ----------
    config : Config
    data : ScenarioData
        The truth runs of the set (one scenario: the config's own).
    design : ObserverDesign, optional
        Source of the model and, for ``search: K_p``, of K_e; ``design_observer(config)``.
    executor : Executor, optional
        Where the chunks of a population are scored (default in-process).

    Attributes
    ----------
    search : Search
        ``K_p`` or ``kalman``.
    K_e : ndarray (nx,) or None
        The fixed slider-position gain of ``search: K_p``.
    samples : int
        Samples t_k < t_f that enter J (from ``scenario.metrics_start`` on).
    """

    def __init__(self, config: Config, data: ScenarioData,
                 design: ObserverDesign | None = None,
                 executor: Executor | None = None) -> None:
        design = design or design_observer(config)
        model = design.model
        self.config = config
        self.search = config.tuning.search
        self._design = design
        self._executor = executor or InProcess()
        C = measurement_matrix(model)
        T = config.observer.sample_time
        tuning = config.tuning
        self.samples = min(round(tuning.final_time / T), data.time.size)
        n = self.samples
        if tuning.objective == "tip":
            rows, target = model.tip_row[None, :], data.tip_deflection[:, :n, None]
        else:
            rows = model.deflection_rows(config.observer.points)
            target = data.deflection[:, :n]
        start = int(np.argmax(scored_rows(data.time[:n], config.scenario.metrics_start, T)))
        static = None
        if tuning.aggregate == "relative":
            estimate = data.measurements[:, :n, 1:2] * static_ratio(config)[None, None, :]
            static = (np.sqrt(np.mean((estimate - target)[:, start:] ** 2, axis=1))
                      / np.sqrt(np.mean(target[:, start:] ** 2, axis=1)))
        x0 = np.stack([initial_estimate(model.state_dim, y[0], config.scenario.observer_start)
                       for y in data.measurements])
        problem = Problem(force=data.force[:, :n], measurements=data.measurements[:, :n],
                          x0=x0, rows=rows, target=target, start=start, sample_time=T,
                          aggregate=tuning.aggregate, static_nrms=static,
                          error_limit=tuning.error_limit)
        self._problem = problem
        self._shared = self._executor.share(problem)
        self.K_e: np.ndarray | None = None
        self._builder: KpCandidates | KalmanCandidates
        if self.search == "K_p":
            self.K_e = K_e = design.K_e.copy()
            self._builder = KpCandidates(A=model.A, B=model.B, C=C, K_e=K_e, sample_time=T)
        else:
            kalman, noise = design.kalman, config.observer.noise
            assert kalman is not None and noise is not None, \
                "the config allows search kalman on the kalman route only, which needs noise"
            self._builder = KalmanCandidates(model=model, C=C, template=kalman, noise=noise,
                                             sample_time=T)

    @property
    def dimension(self) -> int:
        """Number of searched values per candidate."""
        if self.search == "K_p":
            return self._design.model.state_dim
        kalman = self._design.kalman
        assert kalman is not None, "a kalman search tunes a kalman design"
        return len(kalman.weights)

    def kalman(self, candidate: np.ndarray) -> KalmanConfig:
        """The Kalman weights of a ``search: kalman`` candidate (log10 values)."""
        assert isinstance(self._builder, KalmanCandidates)
        return self._builder.weights(np.asarray(candidate, dtype=float))

    def __call__(self, candidates: np.ndarray) -> np.ndarray:
        """J of each candidate (k, d) -> (k,); inf for unstable candidates."""
        candidates = np.atleast_2d(np.asarray(candidates, dtype=float))
        chunks = [c for c in np.array_split(candidates, self._executor.workers) if c.size]
        values = self._executor.map(_score_chunk, [(self._shared, self._builder, chunk)
                                                   for chunk in chunks])
        return np.concatenate(values)

    def conventional(self) -> float:
        """J of the conventional observer (CO: no tip feedback) next to the design."""
        co = conventional_design(self.config, self._design).discrete
        return float(self._problem.score(co.Phi[None], co.Gamma_u[None], co.Gamma_y[None])[0])
