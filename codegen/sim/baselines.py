"""The sceptic's estimate every observer is shown next to: the static mode-shape formula.

The static estimate needs no dynamics at all: the measured tip deflection times the shape
ratio φ₁(x)/φ₁(L) of the first mode of the clamped beam carrying its payload (slider
locked), from the nominal parameters:

    ŵ_static(x_l, t_k) = y_w[k] · φ₁(x_l)/φ₁(L).

The other baseline, the conventional observer (no tip feedback), is a design:
:func:`tflm_codegen.design.observer.conventional_design`.
"""

from __future__ import annotations

import numpy as np

from tflm_codegen.config.document import Config
from tflm_codegen.model.mode_shapes import mode_shapes
from tflm_codegen.sim.scenario import Trajectory

__all__ = ["static_deflection", "static_ratio"]


def static_ratio(config: Config) -> np.ndarray:
    """φ₁(x_l)/φ₁(L) at ``observer.points`` of the loaded first mode (nominal plant)."""
    plant = config.plant
    first = mode_shapes("loaded", 1, plant.length, plant.mass_per_length, plant.payload_mass)
    values = first([*config.observer.points, plant.length])[:, 0]
    return values[:-1] / values[-1]


def static_deflection(config: Config, trajectory: Trajectory) -> np.ndarray:
    """ŵ_static at the points (N, n_points) in m from the measured tip deflection."""
    return trajectory.measurements[:, 1:2] * static_ratio(config)[None, :]
