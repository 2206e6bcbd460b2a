"""Grey-box identification of the arm from a record: the beam first (driven by the measured
slider motion, :mod:`~tflm_codegen.identify.beam_fit`), then the guide (the slider's balance
of forces, :mod:`~tflm_codegen.identify.friction_fit`).

Every freed value gets a 95 % interval (1.96 standard deviations of its covariance) and is
*identified* when the interval's half-width is at most :data:`RELATIVE_LIMIT` of the value
or at most its absolute floor in :data:`PARAMETERS` (what matters for the design: a
Coulomb friction of 0 N is identified as 0 when its interval is ±0.05 N or tighter). A log
that does not excite a value leaves it wide: it is reported as not identified, never as a
confident number.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from tflm_codegen.config.plant import PlantConfig
from tflm_codegen.identify.beam_fit import BEAM_PARAMETERS, BeamModel, SliderMotion, fit_beam
from tflm_codegen.identify.friction_fit import FRICTION_PARAMETERS, fit_friction
from tflm_codegen.identify.record import Record
from tflm_codegen.model.fe_plant import FEPlant
from tflm_codegen.model.numerics import single_threaded_blas

__all__ = ["DEFAULT_FREE", "FREE_PARAMETERS", "PARAMETERS", "RELATIVE_LIMIT", "Estimate",
           "Identification", "fit_percent", "identify", "score"]

PARAMETERS: dict[str, tuple[str, float]] = {
    "payload_mass": ("kg", 0.005),
    "youngs_modulus": ("Pa", 0.0),
    "structural_damping": ("N s/m^2", 0.01),
    "guide_friction": ("N s/m", 0.2),
    "coulomb_friction": ("N", 0.05),
    "slider_mass": ("kg", 0.005),
}
"""Each value ``identify`` can free: its unit and the absolute floor (95 % half-width, in
that unit) under which it counts as identified whatever its size."""
FREE_PARAMETERS = BEAM_PARAMETERS + FRICTION_PARAMETERS
DEFAULT_FREE = ("payload_mass", "youngs_modulus", "structural_damping", "guide_friction",
                "coulomb_friction")
RELATIVE_LIMIT = 0.25
_Z95 = 1.959964


@dataclass(frozen=True)
class Estimate:
    """One freed value: config value, fitted value and 95 % half-width (its unit)."""

    name: str
    unit: str
    nominal: float
    value: float
    half_width: float
    identified: bool

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "unit": self.unit, "config": self.nominal,
                "value": self.value, "interval_95": [self.value - self.half_width,
                                                     self.value + self.half_width],
                "identified": self.identified}


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify`.

    Attributes
    ----------
    estimates : tuple of Estimate
        The freed values, in :data:`FREE_PARAMETERS` order.
    correlation : numpy.ndarray
        Correlation of the beam values among themselves and of the guide values among
        themselves (the two fits are separate; between them 0).
    plant : PlantConfig
        The config's plant with the fitted values.
    frequencies : dict of str to numpy.ndarray
        First two flexible frequencies in Hz of the FE plant, slider free: ``config``,
        ``identified`` and ``half_width`` (95 %, from the beam covariance).
    fit : dict of str to float
        Fit % (100 (1 − |y − ŷ| / |y − mean y|)) of w(L) and of the windows' force
        impulse on this record; ``validation`` the same on the second record or None.
    tip_measured, tip_simulated : numpy.ndarray
        w(L) in m, for the figures.
    tip_residual_rms, encoder_noise : float
        m.
    record : Record
    evaluations : int
        Model simulations of the beam fit.
    """

    estimates: tuple[Estimate, ...]
    correlation: np.ndarray
    plant: PlantConfig
    frequencies: dict[str, np.ndarray]
    fit: dict[str, float]
    validation: dict[str, float] | None
    tip_measured: np.ndarray
    tip_simulated: np.ndarray
    tip_residual_rms: float
    encoder_noise: float
    record: Record
    evaluations: int

    @property
    def unidentified(self) -> list[Estimate]:
        return [e for e in self.estimates if not e.identified]

    def to_json(self) -> dict[str, Any]:
        return {"record": self.record.source, "duration_s": self.record.duration,
                "estimates": [e.to_json() for e in self.estimates],
                "correlation": {"names": [e.name for e in self.estimates],
                                "matrix": np.round(self.correlation, 6).tolist()},
                "frequencies_hz": {k: v.tolist() for k, v in self.frequencies.items()},
                "fit_percent": self.fit, "validation_fit_percent": self.validation,
                "tip_residual_rms_m": self.tip_residual_rms,
                "encoder_noise_m": self.encoder_noise}


def fit_percent(measured: np.ndarray, simulated: np.ndarray) -> float:
    """100 (1 − |y − ŷ| / |y − mean y|): 100 a perfect fit, 0 no better than the mean."""
    spread = float(np.linalg.norm(measured - np.mean(measured)))
    if spread == 0.0:
        return float("nan")
    return 100.0 * (1.0 - float(np.linalg.norm(measured - simulated)) / spread)


def identify(plant: PlantConfig, record: Record, free: Sequence[str] = DEFAULT_FREE,
             validation: Record | None = None,
             progress: Callable[[str], None] | None = None) -> Identification:
    """Fit the values ``free`` (of :data:`FREE_PARAMETERS`) of ``plant`` to ``record``;
    score the result on ``validation`` too when given."""
    with single_threaded_blas():   # tiny matrices: see single_threaded_blas
        motion = SliderMotion.from_samples(record.slider_position, record.sample_time)
        beam = fit_beam(plant, free, motion, record.tip_deflection, progress)
        guide = fit_friction(beam.plant, free, motion, record.force, beam.momentum)
        fitted = guide.plant
        names = beam.names + guide.names
        values = np.concatenate([beam.values, guide.values])
        covariance = _blocks(beam.covariance, guide.covariance)
        deviations = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
        estimates = tuple(_estimate(n, getattr(plant, n), v, _Z95 * s)
                          for n, v, s in zip(names, values, deviations, strict=True))
        order = sorted(range(len(names)), key=lambda i: FREE_PARAMETERS.index(names[i]))
        with np.errstate(invalid="ignore", divide="ignore"):
            correlation = covariance / np.outer(deviations, deviations)
        correlation = np.nan_to_num(correlation[np.ix_(order, order)])
        fit = {"tip_deflection": fit_percent(record.tip_deflection, beam.simulated),
               "force_impulse": fit_percent(guide.impulse, guide.predicted)}
        return Identification(
            estimates=tuple(estimates[i] for i in order), correlation=correlation, plant=fitted,
            frequencies=_frequencies(plant, beam.plant, beam.names, beam.covariance),
            fit=fit, validation=None if validation is None else score(fitted, validation),
            tip_measured=record.tip_deflection, tip_simulated=beam.simulated,
            tip_residual_rms=beam.residual_rms, encoder_noise=beam.encoder_noise,
            record=record, evaluations=beam.evaluations)


def score(plant: PlantConfig, record: Record) -> dict[str, float]:
    """Fit % of ``plant``'s model on ``record``: w(L) simulated from rest by the measured
    slider motion, and the windows' force impulse."""
    with single_threaded_blas():
        motion = SliderMotion.from_samples(record.slider_position, record.sample_time)
        tip, momentum = BeamModel(plant, record.sample_time).response(motion)
        guide = fit_friction(plant, (), motion, record.force, momentum)
        return {"tip_deflection": fit_percent(record.tip_deflection, tip),
                "force_impulse": fit_percent(guide.impulse, guide.predicted)}


def _estimate(name: str, nominal: float, value: float, half_width: float) -> Estimate:
    unit, floor = PARAMETERS[name]
    bound = max(RELATIVE_LIMIT * abs(value), floor)
    return Estimate(name, unit, float(nominal), float(value), float(half_width),
                    bool(np.isfinite(half_width) and half_width <= bound))


def _blocks(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    size = first.shape[0] + second.shape[0]
    joined = np.zeros((size, size))
    joined[:first.shape[0], :first.shape[0]] = first
    joined[first.shape[0]:, first.shape[0]:] = second
    return joined


def _frequencies(nominal: PlantConfig, fitted: PlantConfig, names: Sequence[str],
                 covariance: np.ndarray) -> dict[str, np.ndarray]:
    """First two flexible frequencies (slider free) and their 95 % half-widths by the delta
    method over the beam covariance."""
    def frequencies(plant: PlantConfig) -> np.ndarray:
        return FEPlant(plant, 1e-3).natural_frequencies_hz(2)

    centre = frequencies(fitted)
    gradient = np.zeros((2, len(names)))
    for i, name in enumerate(names):
        value = getattr(fitted, name)
        step = max(abs(value) * 1e-4, 1e-9)
        gradient[:, i] = (frequencies(replace(fitted, **{name: value + step}))
                          - frequencies(replace(fitted, **{name: value - step}))) / (2 * step)
    variance = np.einsum("ij,jk,ik->i", gradient, covariance, gradient) if names else \
        np.zeros(2)
    return {"config": frequencies(nominal), "identified": centre,
            "half_width": _Z95 * np.sqrt(np.clip(variance, 0.0, None))}
