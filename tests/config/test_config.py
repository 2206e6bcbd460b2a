"""Validation of gains.yaml: every error class gives one precise line."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from helpers.table1 import PLANT, PLANT_YAML, plant_config
from tflm_codegen.config.document import load_config, parse_config
from tflm_codegen.config.motion import MoveConfig, ScanConfig, TapConfig
from tflm_codegen.errors import ConfigError

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_table1.yaml"
PAPER = EXAMPLE.with_name("paper_section4.yaml")

MINIMAL = {
    "plant": dict(PLANT),
    "observer": {"sample_time": 0.001, "points": [0.4, 0.5],
                 "riccati": {"Q": [1.0, 1.0, 1.0, 1.0], "R": 1e-6}},
}


def _with(path: str, value: object) -> dict:
    raw = copy.deepcopy(MINIMAL)
    *parents, leaf = path.split(".")
    node = raw
    for key in parents:
        node = node.setdefault(key, {})
    node[leaf] = value
    return raw


def test_example_loads_with_table1_values() -> None:
    cfg = load_config(EXAMPLE)
    assert cfg.plant.length == 0.635
    assert cfg.plant.density == 7850.0
    assert cfg.plant.area == 2.83e-5
    assert cfg.plant.youngs_modulus == 197e9
    assert (cfg.plant.slider_mass, cfg.plant.payload_mass) == (0.5, 0.2)
    assert cfg.observer.points == (0.4, 0.5)
    assert cfg.observer.kalman is not None and cfg.observer.route == "kalman"
    assert cfg.model.basis == "loaded" and cfg.model.force_disturbance
    assert cfg.state_dim == 7
    paper = load_config(PAPER)
    assert paper.plant == cfg.plant
    assert paper.observer.riccati is not None and any(paper.observer.K_p)
    assert paper.model.basis == "cantilever" and paper.scenario.observer_start == "zero"


def test_defaults_fill_a_minimal_config() -> None:
    cfg = parse_config(MINIMAL)
    assert cfg.name == "tflm"
    assert cfg.model.modes == 1 and cfg.model.formulation == "consistent"
    assert cfg.observer.K_p == (0.0, 0.0, 0.0, 0.0)
    assert cfg.scenario.duration == 2.5 and cfg.scenario.initial_offset == 0.3


@pytest.mark.parametrize("missing", ["payload_mass", "structural_damping", "length"])
def test_every_physical_parameter_is_required(missing: str) -> None:
    raw = _with("plant.fe_elements", 8)
    del raw["plant"][missing]
    with pytest.raises(ConfigError) as info:
        parse_config(raw)
    assert str(info.value).startswith(f"plant.{missing}: is missing; the ")
    assert str(info.value).endswith(" is required (no defaults for the arm; tflm-codegen init "
                                    "writes a complete config)")


def test_only_numerical_settings_and_the_truth_plants_coulomb_friction_default() -> None:
    plant = parse_config(MINIMAL).plant
    assert (plant.fe_elements, plant.coulomb_friction) == (20, 0.0)
    with pytest.raises(ConfigError, match=r"^plant\.length: is missing; .* plant\.density, "
                       r"plant\.area, .*plant\.structural_damping missing too; "):
        parse_config({k: v for k, v in MINIMAL.items() if k != "plant"})


def test_yaml_12_floats_without_a_dot(tmp_path: Path) -> None:
    path = tmp_path / "g.yaml"
    path.write_text(PLANT_YAML.replace("197000000000.0", "197e9")
                    + "observer: {sample_time: 1e-3, points: [0.4], K_e: [1, 2, 3, 4]}\n")
    cfg = load_config(path)
    assert cfg.plant.youngs_modulus == 197e9 and cfg.observer.sample_time == 1e-3


@pytest.mark.parametrize(("raw", "message"), [
    (_with("plant.colour", 1), "plant.colour: unknown key; keys allowed here: area, "),
    (_with("extra", 1), "extra: unknown key; keys allowed here: can, model, name, observer, "),
    (_with("plant.length", "long"), "plant.length: is a string; a number is allowed"),
    (_with("plant.length", True), "plant.length: is a boolean; a number is allowed"),
    (_with("plant.length", -0.6), "plant.length: -0.6 is out of range; a number > 0 is allowed"),
    (_with("plant.density", 0), "plant.density: 0 is out of range; a number > 0 is allowed"),
    (_with("plant.area", float("nan")), "plant.area: nan is not finite; a finite number"),
    (_with("plant.youngs_modulus", float("inf")), "plant.youngs_modulus: inf is not finite"),
    (_with("plant.payload_mass", -1), "plant.payload_mass: -1 is out of range; a number >= 0"),
    (_with("plant", [1, 2]), "plant: is a list; a mapping of keys is allowed"),
    (_with("model.modes", 0), "model.modes: 0 is out of range; an integer 1..6 is allowed"),
    (_with("model.modes", 7), "model.modes: 7 is out of range; an integer 1..6 is allowed"),
    (_with("model.modes", 1.5), "model.modes: is a float; an integer 1..6 is allowed"),
    (_with("model.formulation", "exact"),
     "model.formulation: 'exact' is not a formulation; consistent or paper is allowed"),
    (_with("name", "Tflm"), "name: 'Tflm' is not a C identifier prefix; [a-z] then"),
    # CasADi refuses x__casadi_step and a__b_casadi_step (a traceback before)
    (_with("name", "x_"), "name: 'x_' is not a C identifier prefix"),
    (_with("name", "a__b"), "name: 'a__b' is not a C identifier prefix"),
    (_with("name", "vibration_observer"), "name: 'vibration_observer' has 18 characters: the "
                                          "generated external identifiers would not differ"),
    (_with("name", "stdint"), "name: 'stdint' is a standard header (<stdint.h> would be"),
    (_with("name", "features"), "name: 'features' is a standard header"),
    (_with("name", "unistd"), "name: 'unistd' is a standard header"),
    (_with("name", "while"), "name: 'while' is a C keyword"),
    (_with("name", "install"), "name: 'install' is a target CMake reserves"),
    (_with("name", "all"), "name: 'all' is a target CMake reserves"),
    (_with("name", "strain"), "name: 'strain' starts a name space the C standard reserves to"),
    (_with("name", "encoder"), "name: 'encoder' starts a name space the C standard reserves"),
    (_with("name", "lc"), "name: 'lc' starts a name space the C standard reserves"),
    (_with("observer.points", [0.4, 0.7]),
     "observer.points[1]: 0.7 m is outside the beam; 0 < x_l <= plant.length = 0.635 m"),
    # the relative error at the clamp divided by 0 (a traceback before)
    (_with("observer.points", [0.0, 0.5]),
     "observer.points[0]: 0.0 m is the clamp, where the deflection is 0 by construction; 0 <"),
    (_with("observer.points", [-0.1]), "observer.points[0]: -0.1 m is outside the beam"),
    (_with("observer.points", []), "observer.points: is empty"),
    (_with("observer.points", 0.4), "observer.points: is a float; a list of numbers is allowed"),
    (_with("observer.sample_time", 0), "observer.sample_time: 0 is out of range; a number > 0"),
    (_with("observer.K_p", [1, 2, 3]),
     "observer.K_p: has 3 values; a list of 4 numbers (2*modes+2"),
    (_with("observer.K_p", [1, 2, "x", 4]), "observer.K_p[2]: is a string; a number is allowed"),
    (_with("observer.K_e", [1, 2, 3, 4]),
     "observer.riccati: K_e and riccati given; exactly one of K_e (4 values), riccati {Q, R} "
     "and kalman {force, modes, force_drift} is allowed"),
    (_with("observer.riccati", None) | {"observer": {"sample_time": 0.001, "points": [0.4]}},
     "observer.K_e: none of K_e, riccati and kalman given; exactly one of K_e"),
    (_with("model.basis", "free"),
     "model.basis: 'free' is not a mode basis; loaded or cantilever is allowed"),
    (_with("model.formulation", "paper"),
     "model.formulation: paper (eq. 11 as printed) is written for the cantilever shapes, not "
     "the loaded basis"),
    (_with("model.force_disturbance", 1),
     "model.force_disturbance: is a int; true or false is allowed"),
    (_with("scenario.move", {"distance": 0.5, "velocity": 0.5}),
     "scenario.move.acceleration: is missing"),
    (_with("scenario.move", {"distance": 0, "velocity": 0.5, "acceleration": 2}),
     "scenario.move.distance: is 0; a non-zero distance in m is allowed"),
    (_with("scenario.move", {"distance": 0.5, "velocity": -1, "acceleration": 2}),
     "scenario.move.velocity: -1 is out of range; a number > 0 is allowed"),
    (_with("scenario", {"move": {"distance": 0.5, "velocity": 1, "acceleration": 2},
                        "acceleration": 1.0}),
     "scenario.acceleration: is given with move"),
    (_with("scenario.observer_start", "guess"),
     "scenario.observer_start: 'guess' is not an observer start; measured or zero is allowed"),
    (_with("scenario.metrics_start", 2.5),
     "scenario.metrics_start: 2.5 s is not before the end; 0 <= metrics_start < duration"),
    (_with("tuning.search", "kalman"),
     "tuning.search: kalman does not fit the observer's design route"),
    (_with("tuning.aggregate", "relative"),
     "tuning.aggregate: relative needs objective: points"),
    (_with("tuning.aggregate", "median"),
     "tuning.aggregate: 'median' is not an aggregate; mean or worst or relative is allowed"),
    (_with("tuning.scenarios", {"payload_mass": []}),
     "tuning.scenarios.payload_mass: is empty"),
    (_with("tuning.scenarios", {"payload_mass": [-0.1]}),
     "tuning.scenarios.payload_mass[0]: -0.1 is out of range"),
    (_with("tuning.scenarios", {"youngs_modulus_scale": [0.0]}),
     "tuning.scenarios.youngs_modulus_scale[0]: 0 is out of range; a number > 0"),
    (_with("tuning.scenarios", {"moves": [{"distance": 0.5}]}),
     "tuning.scenarios.moves[0].velocity: is missing"),
    (_with("tuning.scenarios", {"moves": []}),
     "tuning.scenarios.moves: is not a non-empty list"),
    (_with("tuning.scenarios", {"wind": [1]}), "tuning.scenarios.wind: unknown key"),
    (_with("scenario.move", {"kind": "ramp"}),
     "scenario.move.kind: 'ramp' is not a motion kind; point_to_point or scan or tap is "
     "allowed"),
    (_with("scenario.move", [0.5, 1.0, 2.0]),
     "scenario.move: is a list; a mapping of keys is allowed"),
    (_with("scenario.move", {"distance": 0.5, "velocity": 1, "acceleration": 2, "jerk": 0}),
     "scenario.move.jerk: 0 is out of range; a number > 0 is allowed"),
    (_with("scenario.move", {"distance": 0.5, "velocity": 1, "acceleration": 2, "legs": 0}),
     "scenario.move.legs: 0 is out of range; an integer 1..1000 is allowed"),
    (_with("scenario.move", {"distance": 0.5, "velocity": 1, "acceleration": 2, "legs": 1.5}),
     "scenario.move.legs: is a float; an integer 1..1000 is allowed"),
    (_with("scenario.move", {"distance": 0.5, "velocity": 1, "acceleration": 2, "dwell": -1}),
     "scenario.move.dwell: -1 is out of range; a number >= 0 is allowed"),
    (_with("scenario.move", {"kind": "scan", "amplitude": 1e-3, "start_frequency": 1,
                             "end_frequency": 30, "distance": 0.5}),
     "scenario.move.distance: unknown key; keys allowed here: amplitude, end_frequency, kind, "
     "start_frequency"),
    (_with("scenario.move", {"kind": "scan", "amplitude": 1e-3, "start_frequency": 1,
                             "end_frequency": 500}),
     "scenario.move.end_frequency: 500 Hz is out of range; start_frequency = 1 Hz < "
     "end_frequency < 500 Hz (the Nyquist frequency of observer.sample_time) is allowed"),
    (_with("scenario.move", {"kind": "scan", "amplitude": 1e-3, "start_frequency": 30,
                             "end_frequency": 20}),
     "scenario.move.end_frequency: 20 Hz is out of range; start_frequency = 30 Hz <"),
    (_with("scenario.move", {"kind": "scan", "amplitude": 0, "start_frequency": 1,
                             "end_frequency": 20}),
     "scenario.move.amplitude: 0 is out of range; a number > 0 is allowed"),
    (_with("scenario.move", {"kind": "scan", "start_frequency": 1, "end_frequency": 20}),
     "scenario.move.amplitude: is missing"),
    (_with("scenario.move", {"kind": "tap", "impulse": 0, "time": 1.0}),
     "scenario.move.impulse: is 0; a non-zero impulse in N s is allowed"),
    (_with("scenario.move", {"kind": "tap", "impulse": 0.01, "time": 2.499}),
     "scenario.move.time: 2.499 s is not within the scenario; 0 <= time <= "
     "scenario.duration - width = 2.498 s is allowed"),
    (_with("scenario.move", {"kind": "tap", "impulse": 0.01, "time": 1.0, "width": 0}),
     "scenario.move.width: 0 is out of range; a number > 0 is allowed"),
    (_with("scenario.move", {"kind": "tap", "impulse": 0.01, "time": 1.0, "jerk": 5}),
     "scenario.move.jerk: unknown key; keys allowed here: impulse, kind, time, width"),
    (_with("tuning.scenarios", {"moves": [
        {"distance": 0.5, "velocity": 1, "acceleration": 2},
        {"kind": "tap", "impulse": 0.01, "time": 1.0},
        {"distance": 0.5, "velocity": 1, "acceleration": 2, "amplitude": 1e-3}]}),
     "tuning.scenarios.moves[2].amplitude: unknown key; keys allowed here: acceleration, "
     "distance, dwell, jerk, kind, legs, velocity"),
    (_with("tuning.scenarios", {"moves": [{"kind": "tap", "impulse": 0.01, "time": -0.1}]}),
     "tuning.scenarios.moves[0].time: -0.1 s is not within the scenario"),
    (_with("tuning.scenarios", {"moves": [{"kind": "sweep"}]}),
     "tuning.scenarios.moves[0].kind: 'sweep' is not a motion kind"),
    (_with("observer.riccati", {"Q": [1, 1, 0, 1], "R": 1}),
     "observer.riccati.Q: is not positive definite (smallest eigenvalue 0); a positive definite"),
    (_with("observer.riccati", {"Q": [[1, 2, 0, 0], [2, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
                                "R": 1}),
     "observer.riccati.Q: is not positive definite (smallest eigenvalue -1)"),
    (_with("observer.riccati", {"Q": [[1, 2, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
                                "R": 1}),
     "observer.riccati.Q: is not symmetric; a symmetric positive definite matrix is allowed"),
    (_with("observer.riccati", {"Q": [1, 1, 1, 1], "R": -1}),
     "observer.riccati.R: -1.0 is not positive definite; a scalar R > 0 is allowed"),
    (_with("observer.riccati", {"Q": [1, 1, 1]}), "observer.riccati.Q: has 3 values"),
    (_with("observer.riccati", {"Q": [1, 1, 1, 1]}),
     "observer.riccati.R: is missing; a value is required here"),
    (_with("scenario.noise", {"seed": -1}), "scenario.noise.seed: -1 is out of range"),
    (_with("scenario.controller", {"gain": 1}), "scenario.controller.gain: unknown key"),
    (_with("scenario.duration", 1e-4),
     "scenario.duration: 0.0001 s is shorter than one sample"),
    (_with("tuning", [1]), "tuning: is a list; a mapping of keys is allowed"),
    (_with("tuning.colour", 1),
     "tuning.colour: unknown key; keys allowed here: aggregate, bounds, crossover_range, "
     "error_limit, final_time, "),
    (_with("tuning.populations", 0),
     "tuning.populations: 0 is out of range; an integer 1..100 is allowed"),
    (_with("tuning.individuals", 1.5),
     "tuning.individuals: is a float; an integer 2..1000 is allowed"),
    (_with("tuning.crossover_range", [0.9, 0.7]),
     "tuning.crossover_range: [0.9, 0.7] is out of range; a list [low, high] with "
     "0 <= low <= high <= 1 is allowed"),
    (_with("tuning.mutation_range", 0.01),
     "tuning.mutation_range: is a float; a list [low, high] with 0 <= low <= high <= 1"),
    (_with("tuning.mutation_range", [0.0, 0.5, 1.0]),
     "tuning.mutation_range: has 3 values; a list [low, high]"),
    (_with("tuning.mutation_range", [0.0, "x"]),
     "tuning.mutation_range[1]: is a string; a number is allowed"),
    (_with("tuning.bounds", [1, 2, 3]),
     "tuning.bounds: has 3 values; a list [low, high] for every searched element or a "
     "mapping {lower, upper} of 4 values each is allowed"),
    (_with("tuning.bounds", "wide"), "tuning.bounds: is a string; a list [low, high]"),
    (_with("tuning.bounds", [10, -10]),
     "tuning.bounds: lower 10 is above upper -10; lower <= upper is allowed"),
    (_with("tuning.bounds", [float("inf"), 1]), "tuning.bounds[0]: inf is not finite"),
    (_with("tuning.bounds", {"lower": [0, 0, 0], "upper": [1, 1, 1, 1]}),
     "tuning.bounds.lower: has 3 values; a list of 4 numbers"),
    (_with("tuning.bounds", {"lower": [0, 0, 0, 5], "upper": [1, 1, 1, 1]}),
     "tuning.bounds.lower[3]: lower 5 is above upper 1; lower <= upper is allowed"),
    (_with("tuning.bounds", {"lower": [0, 0, 0, 0]}),
     "tuning.bounds.upper: is missing; a value is required here"),
    (_with("tuning.bounds", {"low": [0, 0, 0, 0]}),
     "tuning.bounds.low: unknown key; keys allowed here: lower, upper"),
    (_with("tuning.stall_generations", 0),
     "tuning.stall_generations: 0 is out of range; an integer 1..1000 is allowed"),
    (_with("tuning.max_generations", 0),
     "tuning.max_generations: 0 is out of range; an integer 1..10000 is allowed"),
    (_with("tuning.seed", -1), "tuning.seed: -1 is out of range; an integer 0..4294967295"),
    (_with("tuning.objective", "rms"),
     "tuning.objective: 'rms' is not an objective; tip or points is allowed"),
    (_with("tuning.final_time", 3.0),
     "tuning.final_time: 3 s is out of range; observer.sample_time = 0.001 s <= final_time "
     "<= scenario.duration = 2.5 s is allowed"),
    (_with("tuning.final_time", 0.0005), "tuning.final_time: 0.0005 s is out of range"),
    (_with("tuning.final_time", 0), "tuning.final_time: 0 is out of range; a number > 0"),
    (_with("scenario.truth", {"payload_mass": -0.1}),
     "scenario.truth.payload_mass: -0.1 is out of range; a number >= 0 is allowed"),
    (_with("scenario.truth", {"length": 0}),
     "scenario.truth.length: 0 is out of range; a number > 0 is allowed"),
    (_with("scenario.truth", {"fe_elements": 1}),
     "scenario.truth.fe_elements: 1 is out of range; an integer 2..200 is allowed"),
    (_with("scenario.truth", {"colour": 1}),
     "scenario.truth.colour: unknown key; keys allowed here: area, coulomb_friction, density, "
     "fe_elements, guide_friction, length, "),
    (_with("scenario.truth", [0.35]), "scenario.truth: is a list; a mapping of keys is allowed"),
    (_with("scenario.truth", {"length": 0.45}),
     "scenario.truth.length: 0.45 m does not reach every observer.points x_l; a length >= 0.5 m "
     "(the farthest point) is allowed"),
])
def test_validation_errors(raw: dict, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_config(raw)
    text = str(info.value)
    assert text.startswith(message), text
    assert "\n" not in text
    assert "; " in text


def test_tuning_defaults_and_bounds() -> None:
    t = parse_config(MINIMAL).tuning
    m = t.mpga
    assert (m.populations, m.individuals, m.stall_generations, m.seed) == (10, 40, 10, 0)
    assert m.crossover_range == (0.7, 0.9) and m.mutation_range == (0.001, 0.05)
    assert t.lower == (-2000.0,) * 4 and t.upper == (2000.0,) * 4
    assert t.objective == "tip" and t.final_time == 2.5
    assert parse_config(_with("scenario.duration", 1.2)).tuning.final_time == 1.2
    box = parse_config(_with("tuning.bounds", [-5, 7])).tuning
    assert box.lower == (-5.0,) * 4 and box.upper == (7.0,) * 4
    per = parse_config(_with("tuning.bounds", {"lower": [0, -1, -2, -3],
                                               "upper": [0, 1, 2, 3]})).tuning
    assert per.lower == (0.0, -1.0, -2.0, -3.0) and per.upper == (0.0, 1.0, 2.0, 3.0)


def test_tuning_settings_do_not_change_the_config_hash() -> None:
    tuned = _with("tuning", {"populations": 3, "seed": 9, "objective": "points"})
    assert parse_config(tuned).config_hash == parse_config(MINIMAL).config_hash
    assert parse_config(tuned).to_dict()["tuning"]["mpga"]["populations"] == 3


def test_yaml_syntax_error_gives_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("plant:\n  length: 0.635\n  density: [7850\nmodel: {}\n")
    with pytest.raises(ConfigError, match=r"YAML syntax error at line 4, column 6"):
        load_config(path)


def test_duplicate_key_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "dup.yaml"
    path.write_text("plant:\n  length: 0.6\n  length: 0.7\n")
    with pytest.raises(ConfigError, match=r"at line 3, column 3: duplicate key 'length'"):
        load_config(path)


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"cannot be read"):
        load_config(tmp_path / "absent.yaml")


def test_config_hash_ignores_formatting_but_not_values(tmp_path: Path) -> None:
    a = tmp_path / "a.yaml"
    b = tmp_path / "b.yaml"
    a.write_text(PLANT_YAML + "observer: {sample_time: 0.001, points: [0.4], K_e: [1, 2, 3, 4]}\n")
    b.write_text(PLANT_YAML + "# comment\nobserver:\n  sample_time: 1.0e-3\n  points: [0.4]\n"
                 "  K_e: [1.0, 2, 3, 4]\n")
    assert load_config(a).config_hash == load_config(b).config_hash
    c = tmp_path / "c.yaml"
    c.write_text(PLANT_YAML + "observer: {sample_time: 0.001, points: [0.4], K_e: [1, 2, 3, 5]}\n")
    assert load_config(c).config_hash != load_config(a).config_hash


def test_example_tunes_the_kalman_weights_over_its_scenario_set() -> None:
    cfg = load_config(EXAMPLE)
    tuning = cfg.tuning
    assert (tuning.search, tuning.aggregate, tuning.objective) == ("kalman", "relative", "points")
    assert tuning.scenarios.size == len(tuning.scenarios.payload_mass) * 2 * 2 * 2 * 3 >= 24
    assert [m.acceleration for m in tuning.scenarios.moves] == [2.0, 30.0, 100.0]
    assert len(tuning.lower) == len(cfg.observer.kalman.weights) == 4
    assert all(low > 0 for low in tuning.lower)


def test_scenario_set_levels_default_to_the_nominal_arm() -> None:
    cfg = parse_config(_with("tuning.scenarios", {"tip_noise": [0.0, 1e-4]}))
    spec = cfg.tuning.scenarios
    assert spec.payload_mass == (0.2,) and spec.youngs_modulus_scale == (1.0,)
    assert spec.coulomb_friction == (0.0,) and spec.structural_damping == (0.01,)
    assert spec.moves is None and spec.fe_elements == 20 and spec.size == 2
    assert cfg.tuning.aggregate == "mean"   # objective tip: no static estimate to compare


def test_kalman_bounds_default_to_three_decades_around_each_weight() -> None:
    raw = copy.deepcopy(MINIMAL)
    raw["model"] = {"modes": 1}
    raw["observer"] = {"sample_time": 0.001, "points": [0.4],
                       "noise": {"slider_position": 1e-6, "tip_deflection": 1e-4},
                       "kalman": {"force": 0.5, "modes": [2.0]}}
    tuning = parse_config(raw).tuning
    assert tuning.search == "kalman"
    assert tuning.lower == pytest.approx((0.5e-3, 2e-3)) and tuning.upper == pytest.approx(
        (500.0, 2000.0))
    raw["tuning"] = {"bounds": [0.0, 1.0]}
    with pytest.raises(ConfigError, match="lower bound 0 of weight 0 is not positive"):
        parse_config(raw)


def test_pil_section_defaults_errors_and_hash() -> None:
    cfg = parse_config(MINIMAL)
    assert (cfg.pil.cpu_hz, cfg.pil.load_warning) == (168e6, 0.5)
    custom = parse_config(_with("pil", {"cpu_hz": 80e6, "load_warning": 0.25}))
    assert (custom.pil.cpu_hz, custom.pil.load_warning) == (80e6, 0.25)
    assert custom.config_hash == cfg.config_hash          # the observer is the same
    for key, value, message in (("cpu_hz", 0, "pil.cpu_hz"), ("load_warning", 1.5,
                                "pil.load_warning"), ("clock", 1, "pil.clock")):
        with pytest.raises(ConfigError, match=message):
            parse_config(_with(f"pil.{key}", value))


def test_motions_of_every_kind_parse_with_their_defaults() -> None:
    moves = [{"distance": -0.5, "velocity": 1, "acceleration": 30, "jerk": 2000, "legs": 2,
              "dwell": 0.1},
             {"kind": "point_to_point", "distance": 0.5, "velocity": 1, "acceleration": 30},
             {"kind": "scan", "amplitude": 1e-3, "start_frequency": 0.5, "end_frequency": 30},
             {"kind": "tap", "impulse": -0.01, "time": 0.8}]
    cfg = parse_config(_with("tuning.scenarios", {"moves": moves}))
    assert cfg.tuning.scenarios.moves == (
        MoveConfig(-0.5, 1.0, 30.0, jerk=2000.0, legs=2, dwell=0.1),
        MoveConfig(0.5, 1.0, 30.0, jerk=None, legs=1, dwell=0.0),
        ScanConfig(amplitude=1e-3, start_frequency=0.5, end_frequency=30.0),
        TapConfig(impulse=-0.01, time=0.8, width=0.002))
    assert cfg.tuning.scenarios.size == 4
    scan = parse_config(_with("scenario.move", moves[2])).scenario.move
    assert scan == cfg.tuning.scenarios.moves[2]


def test_a_plain_move_keeps_its_config_hash_and_the_new_keys_change_it() -> None:
    plain = {"distance": 0.5, "velocity": 1, "acceleration": 30}
    base = parse_config(_with("scenario.move", plain))
    # the canonical values of a plain move are the three keys it always had
    assert base.to_dict()["scenario"]["move"] == {"distance": 0.5, "velocity": 1.0,
                                                  "acceleration": 30.0}
    spelled_out = plain | {"kind": "point_to_point", "legs": 1, "dwell": 0}
    assert parse_config(_with("scenario.move", spelled_out)).config_hash == base.config_hash
    hashes = {base.config_hash}
    for extra in ({"jerk": 2000}, {"legs": 2}, {"legs": 2, "dwell": 0.1}):
        hashes.add(parse_config(_with("scenario.move", plain | extra)).config_hash)
    for other in ({"kind": "scan", "amplitude": 1e-3, "start_frequency": 1, "end_frequency": 30},
                  {"kind": "tap", "impulse": 0.01, "time": 1.0},
                  {"kind": "tap", "impulse": 0.01, "time": 1.0, "width": 0.001}):
        cfg = parse_config(_with("scenario.move", other))
        assert cfg.to_dict()["scenario"]["move"]["kind"] == other["kind"]
        hashes.add(cfg.config_hash)
    assert len(hashes) == 7


def test_a_truth_override_takes_its_values_and_the_rest_from_plant() -> None:
    cfg = parse_config(_with("scenario.truth", {"payload_mass": 0.35, "fe_elements": 30}))
    assert cfg.plant == plant_config()
    assert cfg.scenario.truth == plant_config(payload_mass=0.35, fe_elements=30)
    assert cfg.truth_plant == cfg.scenario.truth
    nominal = parse_config(MINIMAL)
    assert nominal.scenario.truth is None and nominal.truth_plant == nominal.plant
    assert parse_config(_with("scenario.truth", {})).truth_plant == nominal.plant


def test_the_truth_override_is_not_in_the_config_hash() -> None:
    nominal = parse_config(MINIMAL).config_hash
    for truth in ({"payload_mass": 0.35}, {"length": 0.7, "coulomb_friction": 0.5}):
        assert parse_config(_with("scenario.truth", truth)).config_hash == nominal
    assert parse_config(_with("plant.payload_mass", 0.35)).config_hash != nominal


SLOW = {"force": 0.0065, "modes": [0.29, 0.0049], "force_drift": 2.46}


def _example_observer(**schedule: object) -> dict:
    """The example's YAML with ``observer.schedule`` replaced (absent when empty)."""
    from tflm_codegen.config.yaml_loader import load_yaml

    raw = load_yaml(EXAMPLE)
    raw["observer"].pop("schedule", None)
    if schedule:
        raw["observer"]["schedule"] = schedule
    return raw


def test_a_gain_schedule_parses_and_is_part_of_the_hash() -> None:
    plain = parse_config(_example_observer())
    scheduled = parse_config(_example_observer(slow=SLOW, speeds=[0.01, 0.03]))
    assert plain.observer.schedule is None
    schedule = scheduled.observer.schedule
    assert schedule is not None and schedule.speeds == (0.01, 0.03)
    assert schedule.slow.weights == (0.0065, 0.29, 0.0049, 2.46)
    assert "schedule" not in plain.to_dict()["observer"]     # the hash of a config without one
    other = parse_config(_example_observer(slow=SLOW, speeds=[0.01, 0.04]))
    assert len({plain.config_hash, scheduled.config_hash, other.config_hash}) == 3


@pytest.mark.parametrize(("schedule", "message"), [
    ({"slow": SLOW}, "observer.schedule.speeds: is missing"),
    ({"speeds": [0.01, 0.03]}, "observer.schedule.slow.modes: is missing"),
    ({"slow": SLOW, "speeds": [0.03, 0.01]},
     "observer.schedule.speeds: [0.03, 0.01] is out of range; [v_slow, v_moving] in m/s with "
     "0 <= v_slow, v_slow + 1e-06 <= v_moving <= 100 is allowed"),
    ({"slow": SLOW, "speeds": [1e-300, 2e-300]}, "observer.schedule.speeds: [1e-300, 2e-300] "
     "is out of range"),
    ({"slow": SLOW, "speeds": [0.01, 0.0100001]}, "observer.schedule.speeds: [0.01, 0.0100001] "
     "is out of range"),
    ({"slow": SLOW, "speeds": [0.01, 100.5]}, "observer.schedule.speeds: [0.01, 100.5] is out"),
    ({"slow": SLOW, "speeds": [-0.01, 0.03]}, "observer.schedule.speeds: [-0.01, 0.03] is out"),
    ({"slow": SLOW, "speeds": 0.02}, "observer.schedule.speeds: is not a list of two numbers"),
    ({"slow": SLOW, "speeds": [0.01, "fast"]}, "observer.schedule.speeds[1]: is a string"),
    ({"slow": SLOW | {"modes": [0.29]}, "speeds": [0.01, 0.03]},
     "observer.schedule.slow.modes: has 1 values"),
    ({"slow": {k: v for k, v in SLOW.items() if k != "force_drift"}, "speeds": [0.01, 0.03]},
     "observer.schedule.slow.force_drift: is missing although model.force_disturbance is true"),
    ({"slow": SLOW, "speeds": [0.01, 0.03], "gain": 2}, "observer.schedule.gain: unknown key"),
])
def test_gain_schedule_errors(schedule: dict, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_config(_example_observer(**schedule))
    assert str(info.value).startswith(message), str(info.value)
    assert "\n" not in str(info.value)


def test_a_gain_schedule_needs_the_kalman_route() -> None:
    with pytest.raises(ConfigError) as info:
        parse_config(_with("observer.schedule", {"slow": SLOW, "speeds": [0.01, 0.03]}))
    assert str(info.value).startswith(
        "observer.schedule: is given with riccati; a gain schedule with kalman only"), info.value
