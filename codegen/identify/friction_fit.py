"""Fit of the guide friction (and, when freed, the slider mass) to the slider's balance of
forces over windows of the log.

The slider row of the FE equations (:mod:`tflm_codegen.model.fe_plant`) integrated over a
window [t_a, t_b] is linear in the friction:

    ∫ F dt − M (Ż_b − Ż_a) − (p_b − p_a) = v_c (Z_b − Z_a) + F_c ∫ sign(Ż) dt,

with M = m_b + ρ A L + m_t the arm's mass, p the beam's momentum relative to the slider
(from the fitted beam, :mod:`tflm_codegen.identify.beam_fit`) and the force held over each
sample (zero-order hold, as the bus carries it: F_k over [t_k, t_k+1)). Only windows of
:data:`WINDOW_S` in which the slider moves one way at more than :data:`MIN_SPEED` throughout
count (then ∫ sign(Ż) dt = ±(t_b − t_a); a stuck slider's friction is any force up to F_c
and tells nothing), with a gap of one sample between windows so that no two share an end.
:func:`scipy.optimize.lsq_linear` solves the least squares with every value >= 0; the
covariance comes from a moving-block bootstrap over the windows (blocks of 5).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from tflm_codegen.config.plant import PlantConfig
from tflm_codegen.identify.beam_fit import SliderMotion

__all__ = ["FRICTION_PARAMETERS", "MIN_SPEED", "WINDOW_S", "FrictionFit", "fit_friction"]

FRICTION_PARAMETERS = ("guide_friction", "coulomb_friction", "slider_mass")
"""The plant values this fit can free (``PlantConfig`` fields, SI)."""
WINDOW_S = 0.05
"""Length of one window of the balance, s."""
_BLOCK = 5
"""Windows per block of the bootstrap."""
_BOOTSTRAP_DRAWS = 400
MIN_SPEED = 0.005
"""Slider speed in m/s above which a window counts (the truth plant's sign(Ż) is within
1e-20 of ±1 there)."""


@dataclass(frozen=True)
class FrictionFit:
    """The fitted guide.

    Attributes
    ----------
    names : tuple of str
        The freed parameters (of :data:`FRICTION_PARAMETERS`), in this order below.
    values, covariance : numpy.ndarray
        Fitted values (SI) and their covariance.
    plant : PlantConfig
        The input plant with the fitted values.
    impulse, predicted : numpy.ndarray
        Per window the measured ∫F dt and the fitted model's, N s.
    """

    names: tuple[str, ...]
    values: np.ndarray
    covariance: np.ndarray
    plant: PlantConfig
    impulse: np.ndarray
    predicted: np.ndarray


def fit_friction(plant: PlantConfig, names: Sequence[str], motion: SliderMotion,
                 force: np.ndarray, beam_momentum: np.ndarray) -> FrictionFit:
    """Fit ``names`` (of :data:`FRICTION_PARAMETERS`) from the force ``force`` (N, held over
    each sample), the slider motion and the beam's relative momentum (N s, at every sample)
    of ``plant`` (whose beam values are already the fitted ones)."""
    names = tuple(n for n in FRICTION_PARAMETERS if n in names)
    starts, ends = _windows(motion)
    dt = motion.sample_time
    cumulative = np.concatenate([[0.0], np.cumsum(np.asarray(force, dtype=float)) * dt])
    impulse = cumulative[ends] - cumulative[starts]
    d_velocity = motion.velocity[ends] - motion.velocity[starts]
    regressors = {"guide_friction": motion.samples[ends] - motion.samples[starts],
                  "coulomb_friction": np.sign(motion.velocity[starts]) * (ends - starts) * dt,
                  "slider_mass": d_velocity}
    beam_mass = plant.total_mass - plant.slider_mass
    known = beam_mass * d_velocity + beam_momentum[ends] - beam_momentum[starts]
    for name in FRICTION_PARAMETERS:
        if name not in names:
            known = known + getattr(plant, name) * regressors[name]
    target = impulse - known
    design = np.column_stack([regressors[n] for n in names]) if names else \
        np.zeros((impulse.size, 0))
    values, covariance = _solve(design, target, names)
    fitted = plant.with_values({n: float(v) for n, v in zip(names, values, strict=True)})
    predicted = known + design @ values
    return FrictionFit(names, values, covariance, fitted, impulse, predicted)


def _windows(motion: SliderMotion) -> tuple[np.ndarray, np.ndarray]:
    """Start and end sample of every window of one-way motion faster than MIN_SPEED."""
    length = max(2, round(WINDOW_S / motion.sample_time))
    moving = np.abs(motion.velocity) > MIN_SPEED
    direction = np.sign(motion.velocity)
    starts = []
    k = 0
    while k + length < motion.samples.size:
        span = slice(k, k + length + 1)
        if moving[span].all() and (direction[span] == direction[k]).all():
            starts.append(k)
            k += length + 1
        else:
            k += 1
    starts_array = np.array(starts, dtype=int)
    return starts_array, starts_array + length


def _solve(design: np.ndarray, target: np.ndarray, names: Sequence[str]
           ) -> tuple[np.ndarray, np.ndarray]:
    """Nonnegative least squares and its covariance by a moving-block bootstrap over the
    windows (neighbouring windows share the beam's and the encoder's errors, so their
    residuals are not independent); infinite variances when there are too few windows or
    the regressors are degenerate (nothing identified)."""
    count = len(names)
    if count == 0:
        return np.zeros(0), np.zeros((0, 0))
    if target.size < max(2 * _BLOCK, count + 2) or np.linalg.cond(design.T @ design) > 1e12:
        solution = np.zeros(count) if target.size <= count else \
            scipy.optimize.lsq_linear(design, target, bounds=(0.0, np.inf)).x
        return solution, np.diag(np.full(count, np.inf))
    solution = scipy.optimize.lsq_linear(design, target, bounds=(0.0, np.inf)).x
    rng = np.random.default_rng(0)
    starts = np.arange(target.size - _BLOCK + 1)
    blocks = -(-target.size // _BLOCK)
    draws = []
    for _ in range(_BOOTSTRAP_DRAWS):
        rows = (rng.choice(starts, blocks)[:, None] + np.arange(_BLOCK)).ravel()
        draws.append(np.linalg.lstsq(design[rows], target[rows], rcond=None)[0])
    return solution, np.atleast_2d(np.cov(np.array(draws).T))
