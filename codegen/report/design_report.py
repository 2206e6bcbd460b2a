"""The design report: everything ``tflm-codegen check`` prints, as a JSON-ready dict.

Keys (units SI; frequencies in Hz, eigenvalues in 1/s as [real, imag]):

``name``, ``config_hash``, ``generator``
    identification.
``model``
    ``{modes, formulation, basis, force_disturbance, tip_bias, state_order}``.
``model_frequencies_hz``
    flexible natural frequencies of the assumed-modes model, slider free, ascending.
``plant_frequencies_hz``
    first three flexible frequencies of the FE truth plant, slider free.
``observable``, ``observability``
    bool; ``{rank, condition, weakest_eigenvalue, margin}`` (see tflm_codegen.design.observer).
``route``, ``gain_units``
    ``paper`` (Riccati or explicit K_e, K_p) or ``kalman``; the units of K_e and K_p.
``K_e``, ``K_p``, ``P_source``
    observer gains of eq. 14 (state order) and where the Lyapunov matrix P came from.
``error_eigenvalues``
    eigenvalues of A - K_e C_1 - K_p C_tip (``kalman``: ln z / T of the discrete ones).
``error_modes``
    ``[{frequency_hz, damping_ratio}, ...]`` of the error eigenvalues, in their order.
``undamped_error_modes``
    the error modes with damping ratio < ``UNDAMPED_RATIO`` (0.02): their estimates ring.
``spectral_radius``
    of the discrete observer matrix Φ.
``lyapunov_min_eig``, ``eq22_satisfied``
    paper's route: smallest eigenvalue of the eq. 22 matrix (``null`` when no Lyapunov
    matrix P exists) and whether it is >= 0; ``kalman``: the discrete decrease of
    V = x̃ᵀP⁻¹x̃ (:func:`tflm_codegen.design.kalman.lyapunov_decrease`) and whether it is > 0.
``stable``, ``usable``, ``verdict``
    spectral radius < 1 - 1e-9; observable and stable; ``"usable"`` or the refusal reason.
``metrics``
    over the config's scenario from ``scenario.metrics_start`` on (``null`` for a refused
    design): ``ILO`` (the design), ``CO`` (the conventional observer, no tip feedback),
    both started as ``scenario.observer_start`` says, ``CO_measured`` (the CO started at
    the measured slider position) and ``static`` (measured tip × φ₁(x)/φ₁(L),
    deflections only). Each ``{slider_position, slider_velocity, tip_deflection: {rms,
    max, iae, nrms}, points: [{x, rms, max, iae, nrms}, ...]}``; nrms = rms / RMS(truth).
``bound``
    for unlimited operation (MISRA C:2012 Dir 4.1; tflm_codegen.design.bound): ``{method,
    inputs: {force_N, slider_position_m, tip_deflection_m, initial_slider_position_m},
    state: [...] (state order), estimate: {slider_position, slider_velocity,
    tip_deflection, w(x m)...}, terms, contraction, tail}``; bounds on |x̂| and |estimate|
    for every input sequence inside the DBC ranges (``null`` for a refused design).
``error_bars``
    the predicted steady-state standard deviation of every estimate's error
    (tflm_codegen.design.error_bars): ``{sources, sensor_sigma: {slider_position,
    tip_deflection}, estimates: {slider_position, slider_velocity, tip_deflection,
    w(x m)...: {sigma, from_sensor: {...}, noise_gain: {...}, from_process_noise}}}``;
    ``from_sensor`` is each sensor's part (the estimate's unit), ``noise_gain`` that part
    per unit σ of the sensor; ``from_process_noise`` only on the ``kalman`` route
    (``null`` for a refused design or a config without ``observer.noise``).
``schedule``
    the gain schedule (``observer.schedule``; ``null`` without one): ``{speeds_m_s: [slow,
    moving], slow: {K_e, K_p, spectral_radius}, certificate: {norms: [moving, slow],
    contraction, certified}, slow_error_bars}``; the top-level gains, error modes and
    ``error_bars`` are the moving gain's, ``slow_error_bars`` the slow gain's (as
    ``error_bars``, with the process noise of ``observer.kalman``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tflm_codegen import __version__
from tflm_codegen.config.document import Config
from tflm_codegen.design.bound import design_bound, estimate_names
from tflm_codegen.design.error_bars import error_bars, slow_with_moving_noise
from tflm_codegen.design.observer import (
    STABILITY_MARGIN,
    ObserverDesign,
    conventional_design,
    design_observer,
)
from tflm_codegen.errors import ConfigError
from tflm_codegen.model.fe_plant import FEPlant
from tflm_codegen.sim.baselines import static_deflection
from tflm_codegen.sim.scenario import (
    Estimates,
    Trajectory,
    error_metrics,
    estimate,
    scored_rows,
    simulate_truth,
)

__all__ = ["ESTIMATORS", "baseline_estimates", "build_report", "scenario_estimates",
           "scenario_metrics"]

ESTIMATORS = ("ILO", "CO", "CO_measured", "static")
"""The estimators of ``metrics``, in display order."""


def scenario_metrics(config: Config, truth: Trajectory, est: Estimates,
                     rows: np.ndarray | None = None) -> dict[str, Any]:
    """Error metrics (truth - estimate) of one estimator over the scored rows.

    ``rows`` (a boolean mask over the samples) defaults to the one window of every score,
    :func:`tflm_codegen.sim.scenario.scored_rows` (from ``scenario.metrics_start`` on); a
    HIL run passes its own (the window's rows with a valid firmware estimate). Signals the
    estimator does not give on those rows (NaN, the static estimate's slider) are left out.
    """
    T = config.observer.sample_time
    scored = (scored_rows(truth.time, config.scenario.metrics_start, T) if rows is None
              else rows)

    def metrics(true: np.ndarray, estimated: np.ndarray) -> dict[str, float] | None:
        if np.isnan(estimated[scored]).any():
            return None
        return error_metrics(true[scored] - estimated[scored], T, true[scored])

    result: dict[str, Any] = {
        name: metrics(getattr(truth, name), getattr(est, name))
        for name in ("slider_position", "slider_velocity", "tip_deflection")
    }
    result["points"] = [{"x": x, **_given(metrics(truth.deflection[:, i], est.deflection[:, i]),
                                          f"w({x:g} m)")}
                        for i, x in enumerate(config.observer.points)]
    return result


def _given(metrics: dict[str, float] | None, name: str) -> dict[str, float]:
    """The metrics of a signal every estimator gives on the scored rows (the deflection at
    the points).

    Raises
    ------
    ConfigError
        The estimate is NaN there: a finite truth whose values are so large that the
        observer's products overflow float64 (a slider started 1e305 m off).
    """
    if metrics is None:
        raise ConfigError("scenario", f"an estimate of {name} is not finite on the scored rows "
                          "(the scenario's values overflow float64 in the observer)",
                          "a scenario of physical scale is required (scenario.initial_offset "
                          "and the motion within the slider's range)")
    return metrics


def scenario_estimates(config: Config, design: ObserverDesign, plant: FEPlant | None = None
                       ) -> tuple[Trajectory, dict[str, Estimates]]:
    """The config's scenario: truth run and the estimates of every estimator on it.

    Returns the truth trajectory and ``{name: estimates}`` for :data:`ESTIMATORS`: the
    design (ILO), the conventional observer (CO, no tip feedback) started as the scenario
    says and at the measured position, and the static mode-shape estimate.
    """
    truth = simulate_truth(config, plant)
    ilo = estimate(design, truth, config.observer.points, config.scenario.observer_start)
    return truth, {"ILO": ilo, **baseline_estimates(config, design, truth)}


def baseline_estimates(config: Config, design: ObserverDesign, truth: Trajectory
                       ) -> dict[str, Estimates]:
    """``CO``, ``CO_measured`` and ``static`` (see :data:`ESTIMATORS`) on ``truth``."""
    conventional = conventional_design(config, design)
    points = config.observer.points
    nan = np.full(truth.steps, np.nan)
    return {
        "CO": estimate(conventional, truth, points, config.scenario.observer_start),
        "CO_measured": estimate(conventional, truth, points, "measured"),
        "static": Estimates(slider_position=nan, slider_velocity=nan,
                            tip_deflection=truth.measurements[:, 1],
                            deflection=static_deflection(config, truth)),
    }


def build_report(config: Config, design: ObserverDesign | None = None) -> dict[str, Any]:
    """Design, check and simulate ``config``; return the report dict (see module doc)."""
    design = design or design_observer(config)
    plant = FEPlant(config.truth_plant, config.observer.sample_time)
    refusal = design.refusal()
    metrics = None
    if refusal is None:
        truth, estimates = scenario_estimates(config, design, plant)
        metrics = {label: scenario_metrics(config, truth, est) for label, est in estimates.items()}
    obs = design.observability
    lyapunov = design.lyapunov_min_eig
    holds = lyapunov is not None and (lyapunov > 0 if design.route == "kalman" else lyapunov >= 0)
    report: dict[str, Any] = {
        "name": config.name,
        "config_hash": config.config_hash,
        "generator": f"tflm-codegen {__version__}",
        "model": {"modes": config.model.modes, "formulation": config.model.formulation,
                  "basis": config.model.basis,
                  "force_disturbance": config.model.force_disturbance,
                  "tip_bias": config.model.tip_bias,
                  "state_order": design.model.state_order},
        "model_frequencies_hz": design.model.frequencies_hz().tolist(),
        "plant_frequencies_hz": plant.natural_frequencies_hz(3).tolist(),
        "observable": obs.observable,
        "observability": {"rank": obs.rank, "condition": obs.condition,
                          "weakest_eigenvalue": _pair(obs.weakest_eigenvalue),
                          "margin": obs.margin},
        "route": design.route,
        "gain_units": ("state change per sample per m (discrete Kalman gain)"
                       if design.route == "kalman" else "state derivative (1/s) per m"),
        "K_e": design.K_e.tolist(),
        "K_p": design.K_p.tolist(),
        "P_source": design.P_source,
        "error_eigenvalues": [_pair(z) for z in design.error_eigenvalues],
        "error_modes": _modes(design.error_modes),
        "undamped_error_modes": _modes(design.undamped_error_modes),
        "spectral_radius": design.spectral_radius,
        "lyapunov_min_eig": lyapunov,
        "eq22_satisfied": holds,
        "stable": design.spectral_radius < 1.0 - STABILITY_MARGIN,
        "usable": refusal is None,
        "verdict": refusal or "usable",
        "metrics": metrics,
    }
    # the bound first: it refuses error dynamics without a well-conditioned modal basis
    # with its own message, before the error bars' Lyapunov solve meets them
    report["bound"] = None if refusal else design_bound(config, design).report(
        estimate_names(config.observer.points))
    bars = None if refusal else error_bars(config, design)
    report["error_bars"] = None if bars is None else bars.report()
    report["schedule"] = _schedule(config, design, refusal is None)
    return report


def _schedule(config: Config, design: ObserverDesign, usable: bool) -> dict[str, Any] | None:
    """The ``schedule`` entry (module doc)."""
    slow, certificate, blend = design.slow, design.certificate, design.discrete.blend
    if slow is None or blend is None:
        return None
    bars = error_bars(config, slow_with_moving_noise(design)) if usable else None
    return {"speeds_m_s": list(blend.speeds),
            "slow": {"K_e": slow.K_e.tolist(), "K_p": slow.K_p.tolist(),
                     "spectral_radius": slow.spectral_radius},
            "certificate": None if certificate is None else {
                "norms": list(certificate.norms), "contraction": certificate.contraction,
                "certified": certificate.certified},
            "slow_error_bars": None if bars is None else bars.report()}


def _modes(modes: list[tuple[float, float]]) -> list[dict[str, float]]:
    return [{"frequency_hz": f, "damping_ratio": zeta} for f, zeta in modes]


def _pair(z: complex) -> list[float]:
    return [float(np.real(z)), float(np.imag(z))]
