"""The Python API (tflm_codegen.api) gives what the commands give: the same config, report,
files and tuning, the command line's one-line errors, and a light import."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tflm_codegen import api
from tflm_codegen.cli import main
from tflm_codegen.config.document import Config
from tflm_codegen.errors import ConfigError, DesignError
from tflm_codegen.sim.scenario import scored_rows
from tflm_codegen.tuning.tune import tune

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper_table1.yaml"


@pytest.fixture(scope="module")
def config() -> Config:
    return api.load_config(EXAMPLE)


@pytest.fixture(scope="module")
def report(config: Config) -> dict:
    return api.check(config)


def _small_tuning(text: str, schedule: bool = False) -> Config:
    """``text`` with a two-generation tuning of its own scenario (and without the gain
    schedule unless ``schedule``: so short a tuning's gain need not certify with it)."""
    raw = api.read_yaml(text)
    del raw["tuning"]["scenarios"]
    if not schedule:
        raw["observer"].pop("schedule", None)
    raw["tuning"].update(populations=2, individuals=6, max_generations=2, stall_generations=2)
    return api.config_from_dict(raw)


def test_import_is_light_and_not_done_by_the_package() -> None:
    code = ("import sys, tflm_codegen; assert 'tflm_codegen.api' not in sys.modules; "
            "import tflm_codegen.api; "
            "print(sorted(m for m in ('numpy', 'scipy', 'casadi', 'yaml') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_the_returned_types_are_the_stages_classes() -> None:
    from tflm_codegen.design.observer import ObserverDesign
    from tflm_codegen.sim.scenario import Trajectory

    assert api.ObserverDesign is ObserverDesign and api.Trajectory is Trajectory
    assert api.Config is Config and api.ConfigError is ConfigError
    with pytest.raises(AttributeError, match="has no attribute 'Desing'"):
        _ = api.Desing


def test_example_config_is_the_shipped_file_and_loads_as_the_file(config: Config) -> None:
    text = api.example_config()
    assert text == EXAMPLE.read_text(encoding="utf-8")
    assert api.loads_config(text) == config
    assert api.config_from_dict(api.read_yaml(text)).config_hash == config.config_hash
    assert api.example_config("paper_section4").startswith("#")
    with pytest.raises(ConfigError, match=r"^name: 'paper' is not a shipped example; one of "
                                          r"paper_table1, paper_section4 is allowed$"):
        api.example_config("paper")


def test_read_yaml_reads_yaml_12_floats_and_refuses_duplicates() -> None:
    assert api.read_yaml("youngs_modulus: 197e9\nn: 3\n") == {"youngs_modulus": 197e9, "n": 3}
    with pytest.raises(ConfigError, match=r"^<text>: YAML syntax error at line 2, column 1: "
                                          r"duplicate key 'a'; well-formed YAML is allowed$"):
        api.read_yaml("a: 1\na: 2\n")


def test_errors_are_the_command_lines_one_line_errors(tmp_path: Path) -> None:
    text = api.example_config().replace("points: [0.4, 0.5]", "points: [0.4, 0.7]")
    assert text != api.example_config()
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as from_text:
        api.loads_config(text)
    with pytest.raises(ConfigError) as from_file:
        api.load_config(path)
    assert str(from_text.value) == str(from_file.value)
    assert str(from_text.value).startswith("observer.points[1]: 0.7 m is outside the beam")
    with pytest.raises(ConfigError, match=r"^<text>: YAML syntax error at line 1"):
        api.loads_config("plant: [")


def test_check_is_check_json(config: Config, report: dict,
                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(EXAMPLE), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(report))
    assert report["usable"] and report["verdict"] == "usable"


def test_design_is_the_reported_design(config: Config, report: dict) -> None:
    observer = api.design(config)
    assert observer.refusal() is None
    assert observer.K_e.tolist() == report["K_e"] and observer.K_p.tolist() == report["K_p"]
    assert observer.spectral_radius == report["spectral_radius"]
    assert observer.discrete.Phi.shape == (config.state_dim, config.state_dim)


def test_simulate_gives_the_reported_metrics_and_its_arrays(config: Config,
                                                            report: dict) -> None:
    run = api.simulate(config)
    assert json.loads(json.dumps(run.metrics)) == report["metrics"]
    assert set(run.estimates) == {"ILO", "CO", "CO_measured", "static"}
    rows = run.scored
    assert rows.tolist() == scored_rows(run.time, config.scenario.metrics_start,
                                        config.observer.sample_time).tolist()
    assert 0 < rows.sum() < rows.size      # metrics_start cuts the start
    error = run.truth.deflection[rows, 0] - run.estimates["ILO"].deflection[rows, 0]
    assert np.sqrt(np.mean(error**2)) == pytest.approx(report["metrics"]["ILO"]["points"][0]["rms"])


def test_simulate_refuses_an_unusable_design(config: Config) -> None:
    observer = api.design(config)
    discrete = dataclasses.replace(observer.discrete, Phi=1.5 * np.eye(config.state_dim))
    with pytest.raises(DesignError, match="observer design refused: unstable"):
        api.simulate(config, dataclasses.replace(observer, discrete=discrete))


def test_generate_writes_what_the_command_writes(config: Config, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = api.generate(config, str(tmp_path / "api"))
    assert out == tmp_path / "api"
    assert main(["generate", str(EXAMPLE), "-o", str(tmp_path / "cli")]) == 0
    capsys.readouterr()
    files = {p.relative_to(out) for p in out.rglob("*") if p.is_file()}
    assert Path(".tflm-codegen-manifest") in files and Path("tflm.h") in files
    assert files == {p.relative_to(tmp_path / "cli")
                     for p in (tmp_path / "cli").rglob("*") if p.is_file()}
    for name in files:
        assert (out / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name


def test_tune_is_the_best_of_the_stages_runs_and_feeds_design() -> None:
    """The runs of seeds 5 and 6 of the tuning stage (what ``tune --seed 5 --runs 2``
    runs), the best of them returned."""
    small = _small_tuning(api.example_config())
    result = api.tune(small, seed=5, runs=2)
    runs = [tune(small, seed=seed) for seed in (5, 6)]
    assert runs[0].J != runs[1].J          # else the seeds would not be told apart
    assert result.J == min(r.J for r in runs)
    assert result.seed == min(runs, key=lambda r: r.J).seed
    assert result.kalman is not None and result.J <= result.J_conventional
    tuned = api.design(small, tuned=result)
    assert tuned.kalman == result.kalman and tuned.refusal() is None
    assert not np.array_equal(tuned.K_p, api.design(small).K_p)
    with pytest.raises(ConfigError, match=r"^runs: 0 is not positive"):
        api.tune(small, runs=0)
    with pytest.raises(ConfigError, match=r"^seed: the seeds 4294967295..4294967296 leave "):
        api.tune(small, seed=2**32 - 1, runs=2)
    with pytest.raises(ConfigError, match=r"^seed: the seeds -1..-1 leave the seed range"):
        api.tune(small, seed=-1)
