"""Error bars: predicted steady-state σ of every estimate and each sensor's noise gain."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from helpers.table1 import with_plant
from tflm_codegen.config.document import load_config, parse_config
from tflm_codegen.config.observer import SensorNoise
from tflm_codegen.design.bound import output_map
from tflm_codegen.design.error_bars import error_bars, slow_with_moving_noise
from tflm_codegen.design.observer import design_observer

ROOT = Path(__file__).parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
PAPER = ROOT / "examples" / "paper_section4.yaml"


def _paper_route(noise: dict[str, float] | None) -> object:
    observer = {"sample_time": 0.001, "points": [0.4, 0.5],
                "riccati": {"Q": [1.0] * 4, "R": 1e-6}, "K_p": [0.0, 0.0, 40.0, 0.0]}
    if noise is not None:
        observer["noise"] = noise
    return parse_config(with_plant({"model": {"modes": 1}, "observer": observer}))


def test_kalman_bars_are_the_designs_covariance() -> None:
    """On the Kalman route the sensor and process parts add up to P of the Riccati
    equation: σ² = diag(H P Hᵀ) for every estimate, to 1e-9 relative."""
    config = load_config(EXAMPLE)
    design = design_observer(config)
    bars = error_bars(config, design)
    H = output_map(design, config.observer.points)
    assert bars.process_part is not None
    assert bars.sigma**2 == pytest.approx(np.diag(H @ design.P @ H.T), rel=1e-9)
    assert bars.names == ("slider_position", "slider_velocity", "tip_deflection",
                          "w(0.4 m)", "w(0.5 m)")


def _monte_carlo_sensor_parts(design, H: np.ndarray, sensor_sigma: np.ndarray) -> np.ndarray:
    """σ of each estimate of the float64 observer at rest under each sensor's noise alone
    (60 000 samples, 2 000 to settle), column per sensor."""
    rng = np.random.default_rng(7)
    steps, settle = 60_000, 2_000
    parts = []
    for j, sigma in enumerate(sensor_sigma):
        y = np.zeros((steps, 2))
        y[:, j] = rng.standard_normal(steps) * sigma
        xs = design.discrete.simulate(np.zeros(steps), y, np.zeros(design.model.state_dim))
        parts.append((xs[settle:] @ H.T).std(axis=0))
    return np.column_stack(parts)


def test_sensor_parts_match_a_monte_carlo_run_of_the_observer() -> None:
    """The arm at rest, only sensor noise: the float64 observer's estimates have the
    predicted standard deviation of each sensor's part (within 4 %). The example's gain
    schedule holds the slow gain at rest (the estimated speed stays far below 0.01 m/s),
    so its run has the slow gain's bars; the moving gain alone has the top-level ones."""
    config = load_config(EXAMPLE)
    design = design_observer(config)
    assert design.slow is not None
    H = output_map(design, config.observer.points)
    moving_alone = replace(design, discrete=replace(design.discrete, blend=None), slow=None)
    for observer, bars in ((moving_alone, error_bars(config, design)),
                           (design, error_bars(config, slow_with_moving_noise(design)))):
        measured = _monte_carlo_sensor_parts(observer, H, bars.sensor_sigma)
        assert measured == pytest.approx(bars.sensor_part, rel=0.04)
    # the two gains' bars differ by more than the tolerance: the check tells them apart
    slow_bars = error_bars(config, slow_with_moving_noise(design))
    assert np.max(np.abs(slow_bars.sensor_part / error_bars(config, design).sensor_part
                         - 1)) > 0.2


def test_paper_route_states_sensor_noise_only_and_gains_scale() -> None:
    """The paper's route: no process part; a fixed-gain observer's parts scale with the
    sensor σ while its noise gains stay."""
    first = _paper_route({"slider_position": 1e-6, "tip_deflection": 1e-4})
    bars = error_bars(first, design_observer(first))
    assert bars.process_part is None
    assert bars.sigma == pytest.approx(np.hypot(bars.sensor_part[:, 0], bars.sensor_part[:, 1]))
    doubled = replace(first, observer=replace(first.observer, noise=SensorNoise(2e-6, 1e-4)))
    again = error_bars(doubled, design_observer(doubled))
    assert again.sensor_part[:, 0] == pytest.approx(2 * bars.sensor_part[:, 0], rel=1e-9)
    assert again.sensor_part[:, 1] == pytest.approx(bars.sensor_part[:, 1], rel=1e-9)
    assert again.noise_gain == pytest.approx(bars.noise_gain, rel=1e-9)


def test_no_sensor_noise_no_bars() -> None:
    config = _paper_route(None)
    assert error_bars(config, design_observer(config)) is None
