"""Exact zero-order-hold discretization of the continuous observer and its float64 reference.

The continuous observer (paper eq. 14) with the measurement y = [Z, ω(L)] and the gain
L_o = [K_e, K_p] reads dx̂/dt = (A - L_o C) x̂ + B u + L_o y. With u and y held over each
sample interval T, its exact discretization is the predictor form

    x̂[k+1] = Φ x̂[k] + Γ_u u[k] + Γ_y y[k],   Φ = exp((A - L_o C) T),

and, equivalently, the innovation form x̂[k+1] = F x̂[k] + Γ_u u[k] + Γ_y (y[k] - C x̂[k])
with F = Φ + Γ_y C, whose correction term stays small where the measurement is large
(better conditioned in float32). Both are computed once here.

A sample whose measurements are missing gets the time update of the model alone (the
predict-only step), x̂[k+1] = A_d x̂[k] + B_d u[k] with A_d = e^{AT}, B_d the ZOH of the
force: no correction. For the ``kalman`` route that is F and Γ_u themselves (its predictor
is A_d x̂ + B_d u + L (y − C x̂)); for the paper's route, whose continuous correction is
discretized with y held, F differs from A_d.

:meth:`DiscreteObserver.simulate` is the float64 reference (rung L0 of the verification
ladder): one observer, one step per sample, exactly the recursion above. Many observers
on the same inputs (the MPGA tuner's populations) run with the blocked algorithm of
:func:`tflm_codegen.sim.batch.simulate_batch`, which equals this reference to ~1e-13
relative.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

__all__ = [
    "DiscreteObserver",
    "GainBlend",
    "Step",
    "discretize_observer",
    "observer_matrices",
    "spectral_radius",
    "zoh",
]

def zoh(A: np.ndarray, B: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretization of dx/dt = A x + B v (v held over T seconds).

    Works on stacks: A (..., n, n), B (..., n, m) give Φ (..., n, n) and Γ (..., n, m),
    from the matrix exponential (``scipy.linalg.expm``, which takes stacks) of the
    augmented matrix [[A, B], [0, 0]] T.
    """
    n, m = A.shape[-1], B.shape[-1]
    aug = np.zeros((*np.broadcast_shapes(A.shape[:-2], B.shape[:-2]), n + m, n + m))
    aug[..., :n, :n] = A * T
    aug[..., :n, n:] = B * T
    exp_aug = expm(aug)
    return exp_aug[..., :n, :n], exp_aug[..., :n, n:]


def spectral_radius(Phi: np.ndarray) -> np.ndarray | float:
    """Largest eigenvalue magnitude of Φ (or of each matrix of a stack)."""
    return np.abs(np.linalg.eigvals(Phi)).max(axis=-1)


@dataclass(frozen=True)
class Step:
    """One step of an observer run: the force held over the step (N) and the sample's
    measurements [Z, ω(L)] (m), or None for a predict-only step (the sample is missing)."""

    force: float
    measurements: np.ndarray | None = None


@dataclass(frozen=True)
class GainBlend:
    """The gain schedule of a discrete observer (``observer.schedule``).

    The gain of every step is L + β ΔL, where β = :meth:`weight` of the estimate before
    the step: 1 at the slow speed and below, 0 at the moving speed and above, linear in
    the estimated slider speed |dẐ/dt| between. With Φ = A_d − L C of the moving gain the
    step is x̂⁺ = Φ x̂ + Γ_u u + Γ_y y + β ΔL (y − C x̂).

    Attributes
    ----------
    gain_step : ndarray (nx, 2)
        ΔL = L_slow − L_moving, state units per m of measurement.
    velocity_state : int
        Index of dẐ/dt in the state.
    speeds : tuple of float
        (v_slow, v_moving), m/s, v_slow < v_moving.
    """

    gain_step: np.ndarray
    velocity_state: int
    speeds: tuple[float, float]

    def weight(self, state: np.ndarray) -> float:
        """β of the estimate ``state`` (the weight of the slow gain, 0..1)."""
        slow, moving = self.speeds
        return min(max((moving - abs(float(state[self.velocity_state]))) / (moving - slow),
                       0.0), 1.0)


@dataclass(frozen=True)
class DiscreteObserver:
    """Discrete observer x̂[k+1] = Φ x̂[k] + Γ_u u[k] + Γ_y y[k], and its predict-only step.

    Attributes
    ----------
    sample_time : float
        T in s.
    Phi : ndarray (nx, nx)
    Gamma_u : ndarray (nx,)
        Force input column (per N).
    Gamma_y : ndarray (nx, 2)
        Measurement columns for y = [Z (m), ω(L) (m)].
    C : ndarray (2, nx)
        Measurement rows (slider position, tip deflection).
    A_d : ndarray (nx, nx)
        The model's transition over one sample, e^{AT} (the predict-only step).
    B_d : ndarray (nx,)
        The model's force column over one sample (ZOH, per N).
    blend : GainBlend or None
        A gain schedule: Φ, Γ_y are then those of the moving gain (β = 0), and every step
        adds β ΔL (y − C x̂) (:class:`GainBlend`).
    """

    sample_time: float
    Phi: np.ndarray
    Gamma_u: np.ndarray
    Gamma_y: np.ndarray
    C: np.ndarray
    A_d: np.ndarray
    B_d: np.ndarray
    blend: GainBlend | None = None

    @property
    def F(self) -> np.ndarray:
        """Innovation-form transition Φ + Γ_y C."""
        return self.Phi + self.Gamma_y @ self.C

    @property
    def spectral_radius(self) -> float:
        return float(spectral_radius(self.Phi))

    def simulate(self, u: np.ndarray, y: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """Run the observer in float64 over N samples (the L0 reference).

        Parameters
        ----------
        u : ndarray (N,)
            Force in N held over [k, k+1).
        y : ndarray (N, 2)
            Measurements [Z, ω(L)] in m at sample k.
        x0 : ndarray (nx,)
            x̂[0].

        Returns
        -------
        ndarray (N+1, nx)
            x̂[0..N]; row k+1 is the state after the step that consumed sample k.
        """
        steps = u.shape[0]
        drive = self.Gamma_u[None, :] * u[:, None] + np.einsum("ij,kj->ki", self.Gamma_y, y)
        xs = np.empty((steps + 1, self.Phi.shape[0]))
        xs[0] = x0
        PhiT = self.Phi.T
        # inputs beyond float64's scale overflow to inf and NaN in the result, without a
        # warning line: the design report refuses a non-finite estimate in one line
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(steps):
                xs[k + 1] = np.einsum("i,ij->j", xs[k], PhiT) + drive[k]
                if self.blend is not None:
                    xs[k + 1] += self._blended(xs[k], y[k])
        return xs

    def _blended(self, state: np.ndarray, measurements: np.ndarray) -> np.ndarray:
        """The schedule's part of a step, β ΔL (y − C x̂) (zero without a blend)."""
        if self.blend is None:
            return np.zeros_like(state)
        weight = self.blend.weight(state)
        if weight == 0.0:
            return np.zeros_like(state)
        return weight * (self.blend.gain_step @ (measurements - self.C @ state))

    def run(self, steps: list[Step], x0: np.ndarray) -> np.ndarray:
        """The float64 reference of a sequence of update and predict-only steps.

        Parameters
        ----------
        steps : list of Step
            In order; ``measurements`` None is a predict-only step
            (x̂ ← A_d x̂ + B_d u), else the observer step of :meth:`simulate`.
        x0 : ndarray (nx,)
            x̂ before the first step.

        Returns
        -------
        ndarray (len(steps) + 1, nx)
            x̂ before the first step and after each one.
        """
        xs = np.empty((len(steps) + 1, self.Phi.shape[0]))
        xs[0] = x0
        for k, step in enumerate(steps):
            if step.measurements is None:
                xs[k + 1] = self.A_d @ xs[k] + self.B_d * step.force
            else:
                y = np.asarray(step.measurements, dtype=float)
                xs[k + 1] = (self.Phi @ xs[k] + self.Gamma_u * step.force
                             + self.Gamma_y @ y + self._blended(xs[k], y))
        return xs


def observer_matrices(A: np.ndarray, B: np.ndarray, gain: np.ndarray, C: np.ndarray,
                      sample_time: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Φ, Γ_u, Γ_y of the exact ZOH of dx̂/dt = (A - gain C) x̂ + B u + gain y.

    Parameters
    ----------
    A : ndarray (nx, nx)
        Model matrix in 1/s.
    B : ndarray (nx,)
        Force input column (per N and s^2).
    gain : ndarray (..., nx, 2)
        Columns K_e (slider position) and K_p (tip deflection) of eq. 14 in 1/s per m of
        measurement; a stack of gains gives stacks of matrices (one ZOH per gain).
    C : ndarray (2, nx)
        Measurement rows [C_1; C_tip].
    sample_time : float
        T in s.

    Returns
    -------
    Phi : ndarray (..., nx, nx)
    Gamma_u : ndarray (..., nx)
    Gamma_y : ndarray (..., nx, 2)
    """
    gain = np.asarray(gain, dtype=float)
    force_column = np.broadcast_to(B[:, None], (*gain.shape[:-1], 1))
    Phi, Gamma = zoh(A - gain @ C, np.concatenate((force_column, gain), axis=-1), sample_time)
    return Phi, Gamma[..., 0], Gamma[..., 1:]


def discretize_observer(A: np.ndarray, B: np.ndarray, gain: np.ndarray, C: np.ndarray,
                        sample_time: float) -> DiscreteObserver:
    """Exact ZOH of dx̂/dt = (A - gain C) x̂ + B u + gain y (see :func:`observer_matrices`).

    Parameters
    ----------
    A : ndarray (nx, nx)
    B : ndarray (nx,)
    gain : ndarray (nx, 2)
        Columns K_e (slider position) and K_p (tip deflection), eq. 14.
    C : ndarray (2, nx)
    sample_time : float
        T in s.
    """
    Phi, Gamma_u, Gamma_y = observer_matrices(A, B, gain, C, sample_time)
    A_d, B_d = zoh(A, B[:, None], sample_time)
    return DiscreteObserver(sample_time=sample_time, Phi=Phi, Gamma_u=Gamma_u,
                            Gamma_y=Gamma_y, C=C, A_d=A_d, B_d=B_d[:, 0])
