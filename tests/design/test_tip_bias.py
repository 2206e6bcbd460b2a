"""The tip-sensor bias state (``model.tip_bias``): the tip sensor reads ω(L) + b.

The scenario of the shipped example with its tip sensor offset by 0.2 mm (an eighth of the
tip's RMS deflection, 1.7 mm): the observer without the bias state passes the offset into
every deflection estimate (11.6 % at 0.4 m, as the static estimate does), the one with it
estimates the offset and the deflections (2.6 %), and the conventional observer, which
reads no tip sensor, is designed without the state (it could not detect it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from helpers.paper_variants import with_tip_bias
from tflm_codegen.config.document import Config, load_config
from tflm_codegen.design.observer import conventional_design, design_observer, measurement_matrix
from tflm_codegen.errors import ConfigError
from tflm_codegen.sim.scenario import estimate, scored_rows, simulate_truth

EXAMPLE = Path(__file__).parents[2] / "examples" / "paper_table1.yaml"
OFFSET = 2e-4
"""The tip sensor's offset in the scenario, m."""


def _load(tmp_path: Path, text: str, name: str) -> Config:
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return load_config(path)


def _error_at_points(config: Config, design_config: Config) -> np.ndarray:
    """Normalized RMS errors of the design of ``design_config`` on the scenario of
    ``config``, at the observer's points."""
    truth = simulate_truth(config)
    design = design_observer(design_config)
    points = config.observer.points
    est = estimate(design, truth, points, config.scenario.observer_start)
    rows = scored_rows(truth.time, config.scenario.metrics_start, config.observer.sample_time)
    error = est.deflection[rows] - truth.deflection[rows]
    return np.sqrt((error**2).mean(axis=0) / (truth.deflection[rows] ** 2).mean(axis=0))


def test_the_bias_state_takes_the_offset_out_of_the_estimates(tmp_path: Path) -> None:
    biased = _load(tmp_path, with_tip_bias(EXAMPLE.read_text(), OFFSET), "biased")
    plain_text = EXAMPLE.read_text().replace("    seed: 0\n",
                                             f"    seed: 0\n    tip_offset: {OFFSET}\n", 1)
    plain = _load(tmp_path, plain_text, "plain")
    assert plain.scenario.noise.tip_offset == OFFSET
    with_state = _error_at_points(biased, biased)
    without = _error_at_points(plain, plain)
    print("w(points) error with the bias state:", with_state, "without:", without)
    assert np.all(without > 0.09)                 # measured 11.6 %: the offset passes
    assert np.all(with_state < 0.3 * without)     # measured 2.6 %


def test_the_bias_is_in_the_tip_measurement_only(tmp_path: Path) -> None:
    config = _load(tmp_path, with_tip_bias(EXAMPLE.read_text()), "biased")
    design = design_observer(config)
    model = design.model
    assert config.state_dim == model.state_dim == 2 * 2 + 2 + 2
    assert model.state_order.endswith(", d, b]")
    C = measurement_matrix(model)
    assert C[1, -1] == 1.0 and C[0, -1] == 0.0
    assert model.tip_row[-1] == 0.0 and np.all(model.deflection_rows([0.4, 0.5])[:, -1] == 0)
    assert design.refusal() is None and design.observability.observable
    co = conventional_design(config, design)
    assert co.model.state_dim == model.state_dim and co.spectral_radius < 1.0
    assert np.all(co.discrete.Phi[-1] == 0.0) and np.all(co.discrete.Gamma_y[-1] == 0.0)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace("  tip_bias: true\n", ""),
     "observer.kalman.tip_bias_drift: is given without model.tip_bias; tip_bias_drift "
     "exactly when model.tip_bias is true is allowed"),
    (lambda t: t.replace("    tip_bias_drift: 0.001\n", ""),
     "observer.kalman.tip_bias_drift: is missing although model.tip_bias is true"),
    (lambda t: t.replace("    tip_offset: 0.0\n", "    tip_offset: 2.0\n"),
     "scenario.noise.tip_offset: 2 is out of range; a number <= 1 is allowed"),
])
def test_bias_settings_are_checked(tmp_path: Path, edit, message: str) -> None:
    text = edit(with_tip_bias(EXAMPLE.read_text()))
    with pytest.raises(ConfigError, match=message.replace(".", r"\.")):
        _load(tmp_path, text, "bad")


def test_the_bias_state_needs_the_kalman_route(tmp_path: Path) -> None:
    text = (EXAMPLE.parent / "paper_section4.yaml").read_text()
    text = text.replace("model:\n", "model:\n  tip_bias: true\n", 1)
    with pytest.raises(ConfigError, match=r"model\.tip_bias: is true with observer\."):
        _load(tmp_path, text, "paper")
