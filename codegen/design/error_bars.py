r"""Error bars: the predicted steady-state standard deviation of every estimate.

The estimate x̂[k] the firmware returns is the predictor state before it consumes sample k
(:mod:`tflm_codegen.sim.scenario`). Its error x̃ = x − x̂ is a linear function of the
sensor noise v = [v_Z, v_w] (standard deviations σ_Z, σ_w of ``observer.noise``, white from
sample to sample) and, when the design states one, of the process noise w[k] of the
Kalman route (covariance Q_d over one sample, :func:`.kalman.discrete_process_noise`):

.. math:: \tilde x[k+1] = \Phi\,\tilde x[k] + w[k] - \Gamma_y v[k].

Each source j contributes its own steady-state covariance, the solution of the discrete
Lyapunov equation X_j = Φ X_j Φᵀ + G_j with G_w = Q_d for the process noise and
G_j = σ_j² γ_j γ_jᵀ for sensor j (γ_j the column of Γ_y). The sources are independent,
so the error covariance is their sum and the error bar of an estimate with output row h
(:func:`.bound.output_map`) is σ = sqrt(h (Σ_j X_j) hᵀ). For the Kalman route the sum is
the design's steady-state covariance P itself (the Riccati equation is this Lyapunov
equation with Φ = A_d − L C; the tests hold the two equal).

The noise gain of sensor j to an estimate is its share per unit σ_j, sqrt(h X_j hᵀ) / σ_j
(m per m for a position, 1/s for the velocity): how much of one sensor's noise reaches
that estimate.

What the error bar is not: the paper's route states no process noise (its Riccati Q is a
design weight, not a noise spectrum), so there the bar holds the sensor noise only; and
no route's bar holds the model's errors (an arm off the nominal plant, Coulomb friction,
a force the model does not know), which on real moves are often the larger part. The
accuracy benchmark prints predicted against measured σ for that reason.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import solve_discrete_lyapunov

from tflm_codegen.config.document import Config
from tflm_codegen.design.bound import estimate_names, output_map
from tflm_codegen.design.kalman import discrete_process_noise, process_noise_density
from tflm_codegen.design.observer import ObserverDesign
from tflm_codegen.errors import DesignError
from tflm_codegen.model.numerics import checked_numerics

__all__ = ["LYAPUNOV_RESIDUAL", "SENSORS", "ErrorBars", "error_bars", "error_covariance",
           "slow_with_moving_noise"]

LYAPUNOV_RESIDUAL = 1e-8
"""Largest accepted |residual_ij| / sqrt(X_ii X_jj) of an error covariance."""

SENSORS = ("slider_position", "tip_deflection")
"""The sensors of y = [Z, ω(L)], in their order."""


def error_covariance(Phi: np.ndarray, G: np.ndarray) -> np.ndarray:
    """X = Φ X Φᵀ + G (Φ stable), solved for the states scaled by sqrt(diag G).

    The state variances span many decades (a µm encoder, a force in N); the equation is
    solved for S⁻¹ X S⁻¹ with S = diag(sqrt(diag G)) (floored at ε of the largest), which
    keeps its relative accuracy near float64's, and scaled back.

    Raises
    ------
    DesignError
        No solution to :data:`LYAPUNOV_RESIDUAL` (Φ too close to instability).
    """
    diagonal = np.diag(G)
    scale = np.sqrt(np.maximum(diagonal, np.finfo(float).eps * max(diagonal.max(), 1e-300)))
    with checked_numerics():
        X = solve_discrete_lyapunov(Phi * scale[None, :] / scale[:, None],
                                    G / np.outer(scale, scale)) * np.outer(scale, scale)
        X = 0.5 * (X + X.T)
        norm = np.sqrt(np.abs(np.outer(np.diag(X), np.diag(X))))
        worst = float(np.nanmax(np.abs(Phi @ X @ Phi.T + G - X) / norm))
    if not (np.isfinite(X).all() and worst <= LYAPUNOV_RESIDUAL):
        raise DesignError(f"observer: the error covariance of the design (the error bars) "
                          f"has no accurate solution (relative residual {worst:.3g}): its "
                          "error dynamics are too close to instability; other gains or "
                          "observer.kalman weights are required")
    return X


@dataclass(frozen=True)
class ErrorBars:
    """Predicted steady-state error standard deviations of the estimates.

    Attributes
    ----------
    names : tuple of str
        The estimates (:func:`.bound.estimate_names`): slider position (m), velocity (m/s),
        tip deflection and the deflections at the points (m).
    sensor_sigma : ndarray (2,)
        σ_Z, σ_w of ``observer.noise``, m.
    sensor_part : ndarray (n_estimates, 2)
        Standard deviation each sensor's noise alone gives each estimate (its unit).
    process_part : ndarray (n_estimates,) or None
        The Kalman route's process noise alone; None for the paper's route (no process
        noise stated).
    """

    names: tuple[str, ...]
    sensor_sigma: np.ndarray
    sensor_part: np.ndarray
    process_part: np.ndarray | None

    @property
    def sigma(self) -> np.ndarray:
        """The error bar of each estimate: the root sum of squares of every part."""
        total = (self.sensor_part**2).sum(axis=1)
        if self.process_part is not None:
            total = total + self.process_part**2
        return np.sqrt(total)

    @property
    def noise_gain(self) -> np.ndarray:
        """(n_estimates, 2): each sensor's part per unit σ of that sensor (σ > 0 always:
        the config refuses a zero sensor σ)."""
        return self.sensor_part / self.sensor_sigma[None, :]

    def report(self) -> dict[str, object]:
        """The ``error_bars`` entry of report.json (see the design report's module doc)."""
        gain = self.noise_gain
        estimates = {}
        for i, name in enumerate(self.names):
            entry: dict[str, object] = {
                "sigma": float(self.sigma[i]),
                "from_sensor": dict(zip(SENSORS, self.sensor_part[i].tolist(), strict=True)),
                "noise_gain": dict(zip(SENSORS, gain[i].tolist(), strict=True)),
            }
            if self.process_part is not None:
                entry["from_process_noise"] = float(self.process_part[i])
            estimates[name] = entry
        return {"sources": ("sensor noise and the observer.kalman process noise"
                            if self.process_part is not None else
                            "sensor noise only (the paper's route states no process noise)"),
                "sensor_sigma": dict(zip(SENSORS, self.sensor_sigma.tolist(), strict=True)),
                "estimates": estimates}


def error_bars(config: Config, design: ObserverDesign) -> ErrorBars | None:
    """The error bars of a usable ``design``; None when the config states no sensor noise
    (``observer.noise`` is optional on the paper's route)."""
    noise = config.observer.noise
    if noise is None:
        return None
    disc = design.discrete
    H = output_map(design, config.observer.points)
    sigma = np.array([noise.slider_position, noise.tip_deflection])
    sensor_part = np.column_stack([
        _row_sigma(H, error_covariance(disc.Phi, np.outer(column, column)))
        for column in (disc.Gamma_y * sigma[None, :]).T])
    process_part = None
    if design.kalman is not None:
        Qd = discrete_process_noise(design.model.A,
                                    process_noise_density(design.model, design.kalman),
                                    disc.sample_time)
        process_part = _row_sigma(H, error_covariance(disc.Phi, Qd))
    return ErrorBars(names=estimate_names(config.observer.points), sensor_sigma=sigma,
                     sensor_part=sensor_part, process_part=process_part)


def slow_with_moving_noise(design: ObserverDesign) -> ObserverDesign:
    """A gain-scheduled design's slow gain under the process noise of its moving gain's
    weights (``observer.kalman``): the error bars of the slow gain in the same world."""
    assert design.slow is not None, "a gain-scheduled design"
    return replace(design.slow, kalman=design.kalman)


def _row_sigma(H: np.ndarray, X: np.ndarray) -> np.ndarray:
    """sqrt(diag(H X Hᵀ)), clipped at 0 against rounding."""
    return np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", H, X, H), 0.0))
