"""The simulation of paper section 4: truth plant under position control, CO vs ILO.

Sampling convention: sample k is taken at t_k = k T. The controller and the observers
read the sample-k measurements; the force computed at k is held over [t_k, t_k+1). An
observer's estimate compared with the truth at t_k is x̂[k], i.e. the predictor state
before it consumes sample k (what ``<name>_estimate`` returns before ``<name>_step``).

The truth plant (FE model) is simulated once; observers only read its force and
measurements, so any number of them can be run on the same trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from codegen.config import Config
from codegen.fe_plant import FEPlant
from codegen.observer import ObserverDesign

__all__ = [
    "Estimates",
    "Trajectory",
    "error_metrics",
    "estimate",
    "reference_motion",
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


@dataclass(frozen=True)
class Estimates:
    """Observer outputs x̂[k] mapped to physical signals, aligned with the trajectory."""

    slider_position: np.ndarray
    slider_velocity: np.ndarray
    tip_deflection: np.ndarray
    deflection: np.ndarray


def reference_motion(config: Config, t: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                              np.ndarray]:
    """Reference position (m), velocity (m/s) and acceleration (m/s^2) of the move.

    Uniform acceleration a for t < t_a, then constant velocity a t_a; it starts at the
    plant's initial slider position ``initial_offset``.
    """
    sc = config.scenario
    a, ta, z0 = sc.acceleration, sc.acceleration_time, sc.initial_offset
    accelerating = t < ta
    tc = np.minimum(t, ta)
    position = z0 + 0.5 * a * tc**2 + a * ta * (t - tc)
    velocity = a * tc
    acceleration = np.where(accelerating, a, 0.0)
    return position, velocity, acceleration


def simulate_truth(config: Config, plant: FEPlant | None = None) -> Trajectory:
    """Run the FE truth plant under the scenario's PD position controller.

    The controller sees the measured slider position and its backward difference;
    it adds rigid-body and viscous-friction feed-forward of the reference.
    """
    sc = config.scenario
    T = config.observer.sample_time
    plant = plant or FEPlant(config.plant, T)
    steps = round(sc.duration / T)
    time = np.arange(steps) * T
    z_ref, v_ref, a_ref = reference_motion(config, time)
    rows = plant.deflection_row([*config.observer.points, config.plant.length])
    rng = np.random.default_rng(sc.noise.seed)
    noise = rng.standard_normal((steps, 2)) * [sc.noise.slider_position, sc.noise.tip_deflection]
    feed_forward = config.plant.total_mass * a_ref + config.plant.guide_friction * v_ref

    n_dof = plant.n_dof
    state = plant.initial_state(sc.initial_offset)
    states = np.empty((steps, state.size))
    force = np.empty(steps)
    z_meas_prev = sc.initial_offset + noise[0, 0]
    for k in range(steps):
        states[k] = state
        z_meas = state[0] + noise[k, 0]
        v_meas = (z_meas - z_meas_prev) / T if k else 0.0
        z_meas_prev = z_meas
        force[k] = (feed_forward[k] + sc.controller_stiffness * (z_ref[k] - z_meas)
                    + sc.controller_damping * (v_ref[k] - v_meas))
        state = plant.step(state, force[k])

    w = states[:, :n_dof] @ rows.T
    measurements = np.column_stack((states[:, 0], w[:, -1])) + noise
    return Trajectory(time=time, force=force, slider_position=states[:, 0].copy(),
                      slider_velocity=states[:, n_dof].copy(), tip_deflection=w[:, -1].copy(),
                      deflection=w[:, :-1].copy(), measurements=measurements)


def estimate(design: ObserverDesign, trajectory: Trajectory,
             points: tuple[float, ...]) -> Estimates:
    """Run the float64 discrete observer on a trajectory; x̂[0] = 0 (the observer start)."""
    xs = design.discrete.simulate(trajectory.force, trajectory.measurements,
                                  np.zeros(design.model.state_dim))[:-1]
    model = design.model
    return Estimates(slider_position=xs[:, 0], slider_velocity=xs @ model.velocity_row,
                     tip_deflection=xs @ model.tip_row,
                     deflection=xs @ model.deflection_rows(points).T)


def error_metrics(error: np.ndarray, sample_time: float) -> dict[str, float]:
    """RMS, max |e| and ∫|e| dt (rectangle rule over the samples) of an error signal."""
    magnitude = np.abs(error)
    return {"rms": float(np.sqrt(np.mean(error**2))), "max": float(magnitude.max()),
            "iae": float(magnitude.sum() * sample_time)}
