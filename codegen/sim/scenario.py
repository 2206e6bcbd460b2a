"""The closed-loop scenario: truth plant under position control, observers on its data.

Sampling convention: sample k is taken at t_k = k T. The controller and the observers
read the sample-k measurements; the force computed at k is held over [t_k, t_k+1). An
observer's estimate compared with the truth at t_k is x̂[k], i.e. the predictor state
before it consumes sample k (what ``<name>_estimate`` returns before ``<name>_step``).
The observer starts at x̂[0] = [first measured Z, 0, ...] or at 0
(``scenario.observer_start``).

The truth plant (FE model of :attr:`~tflm_codegen.config.document.Config.truth_plant`:
``scenario.truth`` over ``plant:``) is simulated once; observers only read its force and
measurements, so any number of them can be run on the same trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tflm_codegen.config.document import Config
from tflm_codegen.config.scenario import ObserverStart
from tflm_codegen.design.observer import ObserverDesign
from tflm_codegen.errors import ConfigError
from tflm_codegen.model.fe_plant import FEPlant
from tflm_codegen.sim.motion import motion_profile, tip_force

__all__ = [
    "ClosedLoop",
    "Estimates",
    "Sample",
    "Trajectory",
    "error_metrics",
    "estimate",
    "initial_estimate",
    "reference_motion",
    "scored_rows",
    "simulate_truth",
]


@dataclass(frozen=True)
class Trajectory:
    """Truth and measurements of one scenario run, at samples k = 0..N-1.

    Attributes
    ----------
    time : ndarray (N,)
        t_k in s.
    force : ndarray (N,)
        Force in N held over [t_k, t_k+1).
    slider_position, slider_velocity : ndarray (N,)
        True Z (m) and dZ/dt (m/s).
    tip_deflection : ndarray (N,)
        True w(L) in m (relative to the slider).
    deflection : ndarray (N, n_points)
        True w(x_l) in m at the configured points.
    measurements : ndarray (N, 2)
        [Z, w(L)] as the sensors report them (with the configured noise).
    """

    time: np.ndarray
    force: np.ndarray
    slider_position: np.ndarray
    slider_velocity: np.ndarray
    tip_deflection: np.ndarray
    deflection: np.ndarray
    measurements: np.ndarray

    @classmethod
    def unfilled(cls, steps: int, points: int) -> Trajectory:
        """``steps`` samples of ``points`` deflections, all NaN until :meth:`store` fills them."""
        return cls(time=np.full(steps, np.nan), force=np.full(steps, np.nan),
                   slider_position=np.full(steps, np.nan),
                   slider_velocity=np.full(steps, np.nan),
                   tip_deflection=np.full(steps, np.nan),
                   deflection=np.full((steps, points), np.nan),
                   measurements=np.full((steps, 2), np.nan))

    @property
    def steps(self) -> int:
        """Number N of samples."""
        return int(self.time.size)

    def store(self, k: int, sample: Sample) -> None:
        """Write sample k into the arrays (in place; the arrays are shared, not copied)."""
        self.time[k] = sample.time
        self.force[k] = sample.force
        self.slider_position[k] = sample.slider_position
        self.slider_velocity[k] = sample.slider_velocity
        self.tip_deflection[k] = sample.tip_deflection
        self.deflection[k] = sample.deflection
        self.measurements[k] = sample.measurements


@dataclass(frozen=True)
class Estimates:
    """Observer outputs x̂[k] mapped to physical signals, aligned with the trajectory.

    Attributes
    ----------
    slider_position, slider_velocity : ndarray (N,)
        Ẑ (m) and dẐ/dt (m/s); NaN for an estimator without them (the static estimate).
    tip_deflection : ndarray (N,)
        ω̂(L) in m.
    deflection : ndarray (N, n_points)
        ω̂(x_l) in m at the configured points.
    """

    slider_position: np.ndarray
    slider_velocity: np.ndarray
    tip_deflection: np.ndarray
    deflection: np.ndarray


def reference_motion(config: Config, t: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                              np.ndarray]:
    """Reference position (m), velocity (m/s) and acceleration (m/s^2) of the move.

    ``scenario.move``: its profile (:func:`tflm_codegen.sim.motion.motion_profile`; a tap's
    reference rests); otherwise the paper's profile, uniform acceleration a for t < t_a,
    then constant velocity a t_a. Both start at the plant's initial slider position
    ``initial_offset``.
    """
    sc = config.scenario
    if sc.move is not None:
        position, velocity, acceleration = motion_profile(sc.move, t, sc.duration)
        return sc.initial_offset + position, velocity, acceleration
    a, ta, z0 = sc.acceleration, sc.acceleration_time, sc.initial_offset
    accelerating = t < ta
    tc = np.minimum(t, ta)
    position = z0 + 0.5 * a * tc**2 + a * ta * (t - tc)
    velocity = a * tc
    acceleration = np.where(accelerating, a, 0.0)
    return position, velocity, acceleration


@dataclass(frozen=True)
class Sample:
    """One sample k of the closed loop (see :class:`Trajectory` for units)."""

    time: float
    force: float
    slider_position: float
    slider_velocity: float
    tip_deflection: float
    deflection: np.ndarray
    measurements: np.ndarray


class ClosedLoop:
    """The FE truth plant under the scenario's PD position controller, sample by sample.

    ``plant`` defaults to the FE plant of the arm the scenario simulates
    (:attr:`~tflm_codegen.config.document.Config.truth_plant`); the tip sensor reads its
    w(L) at that arm's length, which an explicit ``plant`` must have too. The controller
    sees the measured slider position and its backward difference; it adds rigid-body and
    viscous-friction feed-forward of the reference, computed from the config's (nominal)
    ``plant:`` even when the simulated arm is another one (``scenario.truth`` or a
    scenario set's off-nominal plant: the controller does not know it). :meth:`sample` reads
    sample k (truth, measurements and the force computed from them); :meth:`advance` holds
    that force over [t_k, t_k+1), and with a tap the sample's tip force
    (:func:`tflm_codegen.sim.motion.tip_force`; neither the controller nor the observers
    see it). The hardware-in-the-loop plant node and :func:`simulate_truth` both run this
    loop.
    """

    def __init__(self, config: Config, plant: FEPlant | None = None) -> None:
        sc, truth = config.scenario, config.truth_plant
        self.sample_time = config.observer.sample_time
        self.plant = plant or FEPlant(truth, self.sample_time)
        self.steps = round(sc.duration / self.sample_time)
        self._gains = (sc.controller_stiffness, sc.controller_damping)
        time = np.arange(self.steps) * self.sample_time
        self._z_ref, self._v_ref, a_ref = reference_motion(config, time)
        self._tip_force = tip_force(sc.move, time, self.sample_time)
        self._feed_forward = (config.plant.total_mass * a_ref
                              + config.plant.guide_friction * self._v_ref)
        self._rows = self.plant.deflection_row([*config.observer.points, truth.length])
        rng = np.random.default_rng(sc.noise.seed)
        self._noise = rng.standard_normal((self.steps, 2)) * [sc.noise.slider_position,
                                                              sc.noise.tip_deflection]
        self._tip_offset = sc.noise.tip_offset
        self._state = self.plant.initial_state(sc.initial_offset)
        self._z_meas_prev = sc.initial_offset + self._noise[0, 0]
        self.k = 0
        self._current: Sample | None = None

    def sample(self) -> Sample:
        """Sample k: truth, sensor readings and the controller's force (idempotent)."""
        if self._current is None:
            k, state, T = self.k, self._state, self.sample_time
            w = self._rows @ state[: self.plant.n_dof]
            measured = np.array([state[0], w[-1] + self._tip_offset]) + self._noise[k]
            v_meas = (measured[0] - self._z_meas_prev) / T if k else 0.0
            kp, kd = self._gains
            force = (self._feed_forward[k] + kp * (self._z_ref[k] - measured[0])
                     + kd * (self._v_ref[k] - v_meas))
            self._current = Sample(time=k * T, force=float(force),
                                   slider_position=float(state[0]),
                                   slider_velocity=float(state[self.plant.n_dof]),
                                   tip_deflection=float(w[-1]), deflection=w[:-1],
                                   measurements=measured)
        return self._current

    def advance(self) -> None:
        """Hold sample k's forces over one sample time; move on to sample k + 1."""
        current = self.sample()
        self._z_meas_prev = current.measurements[0]
        self._state = self.plant.step(self._state, current.force, self._tip_force[self.k])
        self._current = None
        self.k += 1


def simulate_truth(config: Config, plant: FEPlant | None = None) -> Trajectory:
    """Run the whole scenario (:class:`ClosedLoop`) and return its trajectory.

    Raises
    ------
    ConfigError
        On ``scenario.controller`` when the closed loop diverges (the PD gains are too
        high for the loop sampled at ``observer.sample_time``, or the plant is far outside
        a physical scale): a measurement overflows.
    """
    loop = ClosedLoop(config, plant)
    truth = Trajectory.unfilled(loop.steps, len(config.observer.points))
    with np.errstate(over="ignore", invalid="ignore"):      # checked at every sample
        for k in range(loop.steps):
            sample = loop.sample()
            if not np.isfinite(sample.measurements).all():
                raise ConfigError("scenario.controller", f"the simulated closed loop of the FE "
                                  f"plant diverges (non-finite at t = {sample.time:g} s)",
                                  "a stiffness and damping that the PD loop, sampled at "
                                  "observer.sample_time, holds stable (and plant values of a "
                                  "physical scale) are required")
            truth.store(k, sample)
            loop.advance()
    return truth


def initial_estimate(state_dim: int, first_measurement: np.ndarray,
                     start: ObserverStart) -> np.ndarray:
    """x̂[0]: [measured Z, 0, ...] for ``start = "measured"``, zeros for ``"zero"``."""
    x0 = np.zeros(state_dim)
    if start == "measured":
        x0[0] = first_measurement[0]
    return x0


def estimate(design: ObserverDesign, trajectory: Trajectory, points: tuple[float, ...],
             start: ObserverStart) -> Estimates:
    """Run the float64 discrete observer on a trajectory from :func:`initial_estimate`."""
    x0 = initial_estimate(design.model.state_dim, trajectory.measurements[0], start)
    xs = design.discrete.simulate(trajectory.force, trajectory.measurements, x0)[:-1]
    model = design.model
    return Estimates(slider_position=xs[:, 0], slider_velocity=xs @ model.velocity_row,
                     tip_deflection=xs @ model.tip_row,
                     deflection=xs @ model.deflection_rows(points).T)


def scored_rows(time: np.ndarray, metrics_start: float, sample_time: float) -> np.ndarray:
    """The one window of every score (check, report, tuning, robustness maps, hil).

    Parameters
    ----------
    time : ndarray (N,)
        t_k of the rows, s (rows of a HIL run may be a subset of the samples).
    metrics_start : float
        ``scenario.metrics_start``, s.
    sample_time : float
        T, s.

    Returns
    -------
    ndarray of bool (N,)
        The rows with t_k >= metrics_start (to half a sample, so a t_k that is
        metrics_start up to rounding counts). Applying it to rows it already selected
        selects them all again.
    """
    return np.asarray(time) >= metrics_start - 0.5 * sample_time


def error_metrics(error: np.ndarray, sample_time: float,
                  truth: np.ndarray | None = None) -> dict[str, float]:
    """RMS, max |e| and ∫|e| dt (rectangle rule over the samples) of an error signal, and
    with ``truth`` the normalized RMS ``nrms`` = RMS(e) / RMS(truth) (NaN when the truth is
    0 over the rows: nothing to normalize by, e.g. a run of one sample at rest)."""
    magnitude = np.abs(error)
    rms = float(np.sqrt(np.mean(error**2)))
    metrics = {"rms": rms, "max": float(magnitude.max()),
               "iae": float(magnitude.sum() * sample_time)}
    if truth is not None:
        truth_rms = float(np.sqrt(np.mean(truth**2)))
        metrics["nrms"] = rms / truth_rms if truth_rms > 0.0 else float("nan")
    return metrics
