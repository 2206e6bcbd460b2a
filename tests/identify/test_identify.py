"""``tflm-codegen identify`` on logs recorded by ``tflm-codegen hil`` from arms that are not
the config's (``scenario.truth``), and its refusals.

The six arms of issue 21: payload 0.12 and 0.35 kg, Young's modulus x0.9 and x1.08, Coulomb
friction 0.4 N, structural damping x3; tip noise 5e-5 m and the 1 µm encoder of the shipped
example's scenario, the plan's run (``identify --plan``).
"""

from __future__ import annotations

import contextlib
import io
import json
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from helpers.cli_runs import run_in_turn
from tflm_codegen.cli import main
from tflm_codegen.config.document import load_config
from tflm_codegen.config.yaml_loader import load_yaml
from tflm_codegen.identify.record import CSV_COLUMNS
from tflm_codegen.model.fe_plant import FEPlant
from tflm_codegen.sim.scenario import simulate_truth

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
PAPER = ROOT / "examples" / "paper_section4.yaml"
"""A config without tuning.scenarios (the paper's K_p route)."""
NOMINAL_E = 197e9
ARMS = {"payload 0.12 kg": {"payload_mass": 0.12}, "payload 0.35 kg": {"payload_mass": 0.35},
        "E x0.9": {"youngs_modulus": 0.9 * NOMINAL_E},
        "E x1.08": {"youngs_modulus": 1.08 * NOMINAL_E},
        "Coulomb 0.4 N": {"coulomb_friction": 0.4},
        "damping x3": {"structural_damping": 0.03}}


def _run(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main(argv)
    return status, out.getvalue()


@pytest.fixture(scope="module")
def plan_config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The shipped example with the scenario keys that ``identify --plan`` prints."""
    folder = tmp_path_factory.mktemp("plan")
    status, plan = _run(["identify", str(EXAMPLE), "--plan"])
    assert status == 0
    keys = plan[plan.index("\nscenario:\n") + len("\nscenario:\n"):]
    text = EXAMPLE.read_text(encoding="utf-8")
    text = text.replace("  duration: 2.0             # s\n", "")
    text = text.replace("  move: {distance: 0.5, velocity: 0.5, acceleration: 2.0}\n", keys)
    assert text.count("duration:") == 1 and "legs:" in text
    path = folder / "plan.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def _truth_config(plan: Path, folder: Path, truth: dict[str, float]) -> Path:
    text = plan.read_text(encoding="utf-8").replace(
        "\nscenario:\n", "\nscenario:\n  truth: {" + ", ".join(f"{k}: {v!r}" for k, v in
                                                          truth.items()) + "}\n", 1)
    path = folder / "truth.yaml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def identified(plan_config: Path, tmp_path_factory: pytest.TempPathFactory
               ) -> dict[str, tuple[dict, Path]]:
    """Per arm: identify's JSON on the hil log of that arm, and the identified config.

    The six arms are independent (hil then identify, each ~7 s): two processes run them,
    three arms each, with the same command lines as in this process."""
    jobs, outs = [], {}
    for label, truth in ARMS.items():
        folder = tmp_path_factory.mktemp("arm")
        recording = _truth_config(plan_config, folder, truth)
        outs[label] = folder / "identified.yaml"
        jobs.append([["hil", str(recording), "--lane", "inproc", "--out", str(folder / "hil"),
                      "--exit-zero"],
                     ["identify", str(plan_config), str(folder / "hil" / "bus.log"),
                      "-o", str(outs[label]), "--json"]])
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        done = list(pool.map(run_in_turn, jobs))
    results = {}
    for label, ((hil_status, _), (status, printed)) in zip(ARMS, done, strict=True):
        assert hil_status == 0
        assert status == 0, label
        results[label] = (json.loads(printed[:printed.rindex("}") + 1]), outs[label])
    return results


@pytest.mark.parametrize("label", list(ARMS))
def test_identify_recovers_the_arm_inside_its_intervals(identified, label: str) -> None:
    result, out = identified[label]
    nominal = load_config(EXAMPLE).plant
    truth = {**{e["name"]: getattr(nominal, e["name"]) for e in result["estimates"]},
             **ARMS[label]}
    values = {e["name"]: e for e in result["estimates"]}
    assert abs(values["payload_mass"]["value"] / truth["payload_mass"] - 1.0) <= 0.03
    assert abs(values["youngs_modulus"]["value"] / truth["youngs_modulus"] - 1.0) <= 0.01
    for name, estimate in values.items():
        low, high = estimate["interval_95"]
        # no gross error: within 3.5 standard deviations (1.79 half-widths of the 95 %
        # interval); how often a value misses its 95 % interval: the next test
        assert abs(estimate["value"] - truth[name]) <= 1.79 * (high - low) / 2, (name, estimate)
        assert estimate["identified"], name
    true_frequencies = FEPlant(replace(nominal, **ARMS[label]), 1e-3).natural_frequencies_hz(2)
    found = np.array(result["frequencies_hz"]["identified"])
    assert np.all(np.abs(found / true_frequencies - 1.0) <= 0.005)
    written = load_yaml(out)["plant"]
    assert all(written[name] == values[name]["value"] for name in values)


def test_the_95_percent_intervals_hold_the_true_values_as_often_as_they_claim(
        identified) -> None:
    """Of the 30 values (6 arms x 5), each outside its 95 % interval with probability 0.05
    when the intervals are right: more than 5 outside happens with probability 0.003 then,
    and with 0.6 when they miss a quarter of the time (as the Jacobian's did)."""
    nominal = load_config(EXAMPLE).plant
    outside = []
    for label, (result, _) in identified.items():
        for estimate in result["estimates"]:
            true = ARMS[label].get(estimate["name"], getattr(nominal, estimate["name"]))
            low, high = estimate["interval_95"]
            if not low <= true <= high:
                outside.append((label, estimate["name"]))
    assert len(outside) <= 5, outside


def test_the_identified_config_differs_only_in_the_plant_values_and_the_comment_block(
        identified, plan_config: Path) -> None:
    _, out = identified["payload 0.35 kg"]
    before = plan_config.read_text(encoding="utf-8").splitlines()
    after = out.read_text(encoding="utf-8").splitlines()
    block = next(i for i, line in enumerate(after) if not line.startswith("#"))
    assert after[block] == "" and after[0].startswith("# Plant values identified")
    body = after[block + 1:]
    assert len(body) == len(before)
    changed = [(a, b) for a, b in zip(before, body, strict=True) if a != b]
    names = ("payload_mass", "youngs_modulus", "structural_damping", "guide_friction",
             "coulomb_friction")
    assert changed and all(a.split(":")[0].strip() in names and
                           a.split("#")[1:] == b.split("#")[1:] for a, b in changed)
    status, _ = _run(["check", str(out)])
    assert status == 0


def test_the_envelope_narrowed_to_the_identified_arm(identified, plan_config: Path,
                                                     tmp_path: Path) -> None:
    """``--envelope identified``: the levels the set has of the fitted values become the
    ends of their 95 % intervals (E as a scale of the identified value); nothing else of
    the set changes, a key the set lacks is not added, and the result is a usable config."""
    result, out = identified["payload 0.35 kg"]
    narrowed = tmp_path / "narrowed.yaml"
    status, printed = _run(["identify", str(plan_config), str(out.parent / "hil" / "bus.log"),
                            "-o", str(narrowed), "--envelope", "identified"])
    assert status == 0
    values = {e["name"]: (e["value"], e["half_width"]) for e in (
        {**e, "half_width": (e["interval_95"][1] - e["interval_95"][0]) / 2}
        for e in result["estimates"])}
    before = load_yaml(plan_config)["tuning"]["scenarios"]
    after = load_yaml(narrowed)["tuning"]["scenarios"]
    payload, payload_half = values["payload_mass"]
    modulus, modulus_half = values["youngs_modulus"]
    coulomb, coulomb_half = values["coulomb_friction"]
    assert after["payload_mass"] == pytest.approx([payload - payload_half,
                                                   payload + payload_half], rel=1e-9)
    assert after["youngs_modulus_scale"] == pytest.approx(
        [1 - modulus_half / modulus, 1 + modulus_half / modulus], rel=1e-9)
    assert after["coulomb_friction"] == pytest.approx(
        [max(0.0, coulomb - coulomb_half), coulomb + coulomb_half], rel=1e-9, abs=1e-12)
    assert after["payload_mass"][0] < 0.35 < after["payload_mass"][1]
    assert after["payload_mass"][1] - after["payload_mass"][0] < 0.01   # was 0.1 .. 0.4
    assert "structural_damping" not in after and "structural_damping" not in before
    assert {k: v for k, v in after.items() if k not in (
        "payload_mass", "youngs_modulus_scale", "coulomb_friction")} == {
        k: v for k, v in before.items() if k not in (
            "payload_mass", "youngs_modulus_scale", "coulomb_friction")}
    assert load_yaml(narrowed)["plant"] == load_yaml(out)["plant"]
    assert ("envelope: tuning.scenarios narrowed to the 95 % intervals (payload_mass ["
            in printed) and f"retune them with tflm-codegen tune {narrowed}" in printed
    text = narrowed.read_text(encoding="utf-8")
    assert f"#   tflm-codegen identify {plan_config}" in text and "--envelope identified" in text
    status, _ = _run(["check", str(narrowed)])
    assert status == 0


def _csv(path: Path, config_path: Path, move: str) -> Path:
    """A CSV record of the example's arm run on ``move`` (the python closed loop)."""
    text = config_path.read_text(encoding="utf-8").replace(
        "  move: {distance: 0.5, velocity: 0.5, acceleration: 2.0}", f"  move: {move}")
    source = path.with_suffix(".yaml")
    source.write_text(text, encoding="utf-8")
    run = simulate_truth(load_config(source))
    rows = np.column_stack([run.time, run.measurements, run.force])
    lines = [",".join(CSV_COLUMNS)] + [",".join(f"{v:.9g}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_a_run_that_does_not_excite_the_beam_is_not_identified(tmp_path: Path,
                                                               capsys) -> None:
    record = _csv(tmp_path / "slow.csv", EXAMPLE,
                  "{distance: 0.05, velocity: 0.02, acceleration: 0.05}")
    out = tmp_path / "slow.identified.yaml"
    status = main(["identify", str(EXAMPLE), str(record), "-o", str(out)])
    captured = capsys.readouterr()
    assert status == 1
    errors = [line for line in captured.err.splitlines()
              if not line.startswith("identify: fitting the beam on ")]   # progress lines
    assert len(errors) == 1 and "not identified" in errors[0], captured.err
    assert " NO" in captured.out
    assert not out.exists()


def _error(capsys, argv: list[str]) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    return err


def test_bad_records_are_one_line_errors(tmp_path: Path, capsys, plan_config: Path) -> None:
    good = _csv(tmp_path / "good.csv", EXAMPLE,
                "{distance: 0.4, velocity: 1.0, acceleration: 30.0}")
    lines = good.read_text(encoding="utf-8").splitlines()
    cases = {
        "no column": ["t_s,slider_position_m,force_N", *(",".join(r.split(",")[:2]) + ",0"
                                                       for r in lines[1:])],
        "gap": [lines[0], *lines[1:100], *lines[101:]],
        "sample time": [lines[0], *(",".join([f"{2 * float(r.split(',')[0]):.6f}",
                                               *r.split(",")[1:]]) for r in lines[1:])],
        "not a number": [lines[0], ",".join([lines[1].split(",")[0], "abc",
                                             *lines[1].split(",")[2:]]), *lines[2:]],
        "too short": lines[:100],
    }
    expected = {"no column": "has no column tip_deflection_m", "gap": "gap(s)",
                "sample time": "samples come every 0.002 s", "not a number": "'abc'",
                "too short": "holds 99 samples"}
    for name, content in cases.items():
        path = tmp_path / f"{name.replace(' ', '_')}.csv"
        path.write_text("\n".join(content) + "\n", encoding="utf-8")
        assert expected[name] in _error(capsys, ["identify", str(EXAMPLE), str(path)]), name
    assert "is not a value identify fits" in _error(
        capsys, ["identify", str(EXAMPLE), str(good), "--free", "payload_mass,length"])
    assert _error(capsys, ["identify", str(EXAMPLE), str(good), "--envelope", "wide"]) == (
        "error: --envelope: 'wide' is not allowed; one of kept, identified is allowed\n")
    assert _error(capsys, ["identify", str(PAPER), str(good), "--envelope", "identified"]) == (
        f"error: --envelope: identified: {PAPER} has no tuning.scenarios to narrow; kept, or "
        "a config with a tuning.scenarios mapping, is allowed\n")
    assert "LOG: is missing" in _error(capsys, ["identify", str(EXAMPLE)])


def test_a_log_of_another_config_is_refused(identified, capsys, tmp_path: Path) -> None:
    _, out = identified["payload 0.12 kg"]
    log = out.parent / "hil" / "bus.log"
    assert "carry the config hash" in _error(
        capsys, ["identify", str(EXAMPLE), str(log), "-o", str(tmp_path / "x.yaml")])
