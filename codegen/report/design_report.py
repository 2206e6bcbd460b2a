"""The design report: everything ``tflm-codegen check`` prints, as a JSON-ready dict.

Keys (units SI; frequencies in Hz, eigenvalues in 1/s as [real, imag]):

``name``, ``config_hash``, ``generator``
    identification.
``model``
    ``{modes, formulation, state_order}``.
``model_frequencies_hz``
    flexible natural frequencies of the assumed-modes model, slider free, ascending.
``plant_frequencies_hz``
    first three flexible frequencies of the FE truth plant, slider free.
``observable``, ``observability``
    bool; ``{rank, condition, weakest_eigenvalue, margin}`` (see tflm_codegen.design.observer).
``K_e``, ``K_p``, ``P_source``
    observer gains of eq. 14 (state order) and where the Lyapunov matrix P came from.
``error_eigenvalues``
    eigenvalues of A - K_e C_1 - K_p C_tip.
``spectral_radius``
    of the discrete observer matrix Φ.
``lyapunov_min_eig``, ``eq22_satisfied``
    smallest eigenvalue of the eq. 22 matrix (``null`` when no Lyapunov matrix P exists)
    and whether it is >= 0.
``stable``, ``usable``, ``verdict``
    spectral radius < 1 - 1e-9; observable and stable; ``"usable"`` or the refusal reason.
``metrics``
    ``{"CO": ..., "ILO": ...}`` each ``{slider_position, slider_velocity, tip_deflection:
    {rms, max, iae}, points: [{x, rms, max, iae}, ...]}`` over the section 4 scenario
    (``null`` for a refused design).
``bound``
    for unlimited operation (MISRA C:2012 Dir 4.1; tflm_codegen.design.bound): ``{method,
    inputs: {force_N, slider_position_m, tip_deflection_m, initial_slider_position_m},
    state: [...] (state order), estimate: {slider_position, slider_velocity,
    tip_deflection, w(x m)...}, terms, contraction, tail}``; bounds on |x̂| and |estimate|
    for every input sequence inside the DBC ranges (``null`` for a refused design).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tflm_codegen import __version__
from tflm_codegen.config.document import Config
from tflm_codegen.design.bound import design_bound, estimate_names
from tflm_codegen.design.observer import STABILITY_MARGIN, ObserverDesign, design_observer
from tflm_codegen.model.fe_plant import FEPlant
from tflm_codegen.sim.scenario import Estimates, Trajectory, error_metrics, estimate, simulate_truth

__all__ = ["STATE_ORDER", "build_report", "scenario_estimates", "scenario_metrics"]

STATE_ORDER = "[Z, q_1..q_n, dZ/dt, dq_1/dt..dq_n/dt]"


def scenario_metrics(config: Config, truth: Trajectory, est: Estimates) -> dict[str, Any]:
    """Error metrics (truth - estimate) of one observer over the scenario."""
    T = config.observer.sample_time
    return {
        "slider_position": error_metrics(truth.slider_position - est.slider_position, T),
        "slider_velocity": error_metrics(truth.slider_velocity - est.slider_velocity, T),
        "tip_deflection": error_metrics(truth.tip_deflection - est.tip_deflection, T),
        "points": [
            {"x": x, **error_metrics(truth.deflection[:, i] - est.deflection[:, i], T)}
            for i, x in enumerate(config.observer.points)
        ],
    }


def scenario_estimates(config: Config, design: ObserverDesign, plant: FEPlant | None = None
                       ) -> tuple[Trajectory, dict[str, Estimates]]:
    """The section 4 scenario: truth run and the estimates of CO and ILO on it.

    Returns the truth trajectory and ``{"CO": ..., "ILO": ...}``: the conventional observer
    (same K_e, K_p = 0) and ``design`` (the improved observer with its K_p).
    """
    truth = simulate_truth(config, plant)
    conventional = design_observer(config, design.model, K_p=np.zeros_like(design.K_p))
    points = config.observer.points
    return truth, {"CO": estimate(conventional, truth, points),
                   "ILO": estimate(design, truth, points)}


def build_report(config: Config, design: ObserverDesign | None = None) -> dict[str, Any]:
    """Design, check and simulate ``config``; return the report dict (see module doc)."""
    design = design or design_observer(config)
    plant = FEPlant(config.plant, config.observer.sample_time)
    refusal = design.refusal()
    metrics = None
    if refusal is None:
        truth, estimates = scenario_estimates(config, design, plant)
        metrics = {label: scenario_metrics(config, truth, est) for label, est in estimates.items()}
    obs = design.observability
    return {
        "name": config.name,
        "config_hash": config.config_hash,
        "generator": f"tflm-codegen {__version__}",
        "model": {"modes": config.model.modes, "formulation": config.model.formulation,
                  "state_order": STATE_ORDER},
        "model_frequencies_hz": design.model.frequencies_hz().tolist(),
        "plant_frequencies_hz": plant.natural_frequencies_hz(3).tolist(),
        "observable": obs.observable,
        "observability": {"rank": obs.rank, "condition": obs.condition,
                          "weakest_eigenvalue": _pair(obs.weakest_eigenvalue),
                          "margin": obs.margin},
        "K_e": design.K_e.tolist(),
        "K_p": design.K_p.tolist(),
        "P_source": design.P_source,
        "error_eigenvalues": [_pair(z) for z in design.error_eigenvalues],
        "spectral_radius": design.spectral_radius,
        "lyapunov_min_eig": design.lyapunov_min_eig,
        "eq22_satisfied": design.lyapunov_min_eig is not None and design.lyapunov_min_eig >= 0,
        "stable": design.spectral_radius < 1.0 - STABILITY_MARGIN,
        "usable": refusal is None,
        "verdict": refusal or "usable",
        "metrics": metrics,
        "bound": None if refusal else design_bound(config, design).report(
            estimate_names(config.observer.points)),
    }


def _pair(z: complex) -> list[float]:
    return [float(np.real(z)), float(np.imag(z))]
