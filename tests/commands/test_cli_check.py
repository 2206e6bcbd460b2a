"""`tflm-codegen check`: report, JSON keys, exit status and one-line errors."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers.table1 import PLANT_YAML

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
EXAMPLE = EXAMPLES / "paper_table1.yaml"
"""The shipped, recommended design (Kalman route, 2 loaded modes, force disturbance)."""
PAPER = EXAMPLES / "paper_section4.yaml"
"""The paper's section 4 (Riccati K_e, tuned K_p, cantilever basis)."""
CONSOLE_SCRIPT = Path(sys.executable).parent / "tflm-codegen"


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tflm_codegen.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


@pytest.fixture(scope="module")
def report() -> dict:
    result = run("check", str(EXAMPLE), "--json")
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_json_report_has_the_documented_keys(report: dict) -> None:
    for key in ("model_frequencies_hz", "plant_frequencies_hz", "observable", "spectral_radius",
                "lyapunov_min_eig", "stable", "metrics", "K_e", "K_p", "error_eigenvalues",
                "error_modes", "undamped_error_modes", "route", "gain_units",
                "observability", "verdict", "config_hash", "error_bars"):
        assert key in report
    bars = report["error_bars"]["estimates"]
    assert list(bars) == ["slider_position", "slider_velocity", "tip_deflection",
                          "w(0.4 m)", "w(0.5 m)"]
    for bar in bars.values():
        parts = [*bar["from_sensor"].values(), bar["from_process_noise"]]
        assert bar["sigma"] == pytest.approx(float(np.sqrt(np.sum(np.square(parts)))))
    assert report["observable"] is True and report["stable"] is True
    assert report["verdict"] == "usable"
    assert report["route"] == "kalman"
    assert report["model"]["basis"] == "loaded" and report["model"]["force_disturbance"]
    assert len(report["plant_frequencies_hz"]) == 3
    assert len(report["model_frequencies_hz"]) == 2
    assert 0 < report["spectral_radius"] < 1
    assert report["model_frequencies_hz"] == pytest.approx(report["plant_frequencies_hz"][:2],
                                                           rel=2e-4)
    assert len(report["error_modes"]) == 7
    assert min(m["damping_ratio"] for m in report["error_modes"]) >= 0.02
    assert report["undamped_error_modes"] == []
    metrics = report["metrics"]
    assert sorted(metrics) == ["CO", "CO_measured", "ILO", "static"]
    ilo = metrics["ILO"]
    assert [p["x"] for p in ilo["points"]] == [0.4, 0.5]
    for i in range(2):
        for baseline in ("CO", "CO_measured", "static"):
            assert ilo["points"][i]["nrms"] < metrics[baseline]["points"][i]["nrms"]
    assert metrics["static"]["slider_position"] is None


def test_text_report_lists_every_section() -> None:
    for config, lyapunov in ((EXAMPLE, "Lyapunov:"), (PAPER, "eq. 22 min eig:")):
        result = run("check", str(config))
        assert result.returncode == 0
        for label in ("model freq (Hz)", "plant freq (Hz)", "observable:", "design route:",
                      "K_e:", "K_p:", "error modes:", "damping ratio", "spectral radius:",
                      lyapunov, "verdict:", "w(0.4 m)", "w(0.5 m)", "ILO rms", "CO rms",
                      "CO meas. rms", "static rms"):
            assert label in result.stdout
        assert ("error bars (predicted" in result.stdout) == (config == EXAMPLE)


def test_nearly_undamped_error_modes_are_reported_and_warned(tmp_path: Path) -> None:
    """The paper's design with K_p = 0 (its CO): the first mode's error decays barely faster
    than the beam's own vibration (ζ < 0.02), which check prints and warns about."""
    cfg = tmp_path / "co.yaml"
    cfg.write_text(PAPER.read_text().replace("K_p: [-2000.0, 2000.0, 2000.0, 2000.0]",
                                             "K_p: [0.0, 0.0, 0.0, 0.0]"))
    result = run("check", str(cfg))
    assert result.returncode == 0, result.stderr
    assert "(nearly undamped)" in result.stdout
    warnings = [line for line in result.stderr.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 2   # the complex pair of the first mode
    assert "Hz has damping ratio 0.01" in warnings[0] and "(< 0.02)" in warnings[0]
    report = json.loads(run("check", str(cfg), "--json").stdout)
    assert len(report["undamped_error_modes"]) == 2
    assert all(m["damping_ratio"] < 0.02 for m in report["undamped_error_modes"])


def test_refused_design_exits_2_with_the_reason(tmp_path: Path) -> None:
    cfg = tmp_path / "unstable.yaml"
    cfg.write_text(PLANT_YAML
                   + "observer: {sample_time: 0.001, points: [0.4], K_e: [0, 0, 0, 0]}\n")
    result = run("check", str(cfg), "--json")
    assert result.returncode == 2
    assert json.loads(result.stdout)["usable"] is False
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("error: observer design refused: unstable: discrete observer "
                               "eigenvalue 1 has |z| = 1.000000000000")


def _without_schedule(text: str) -> str:
    """The example's YAML without its ``observer.schedule`` block."""
    cut = re.sub(r"\n  schedule:.*?\n(?=scenario:)", "\n", text, flags=re.DOTALL)
    assert cut != text and "\n  schedule:" not in cut
    return cut


def test_a_gain_schedule_without_certificate_is_refused_with_its_report(tmp_path: Path) -> None:
    """A moving gain so far from the slow one (force 1e6 N/√Hz) that no common Lyapunov
    function is found: the report with both gains' norms, exit 2, the reason in one line,
    and no firmware."""
    cfg = tmp_path / "far.yaml"
    cfg.write_text(EXAMPLE.read_text().replace("force: 0.00025216741774767285 ",
                                               "force: 1.0e6 "))
    result = run("check", str(cfg), "--json")
    assert result.returncode == 2
    report = json.loads(result.stdout)
    assert report["usable"] is False and report["bound"] is None
    certificate = report["schedule"]["certificate"]
    assert certificate["certified"] is False and max(certificate["norms"]) >= 1.0
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "error: observer design refused: observer.schedule: no common Lyapunov function of "
        "the two gains' error dynamics was found (best found: ||Phi||_P = "), lines
    generated = run("generate", str(cfg), "-o", str(tmp_path / "out"))
    assert generated.returncode == 2 and not (tmp_path / "out").exists()


@pytest.mark.parametrize(("text", "expected"), [
    (PLANT_YAML.replace("length: 0.635", "length: -1")
     + "observer: {sample_time: 0.001, points: [0.4], K_e: [1,2,3,4]}\n",
     "error: plant.length: -1 is out of range; a number > 0 is allowed"),
    (PLANT_YAML + "observer: {sample_time: 0.001, points: [0.4], K_e: [1,2,3]}\n",
     "error: observer.K_e: has 3 values; a list of 4 numbers"),
    ("observer: {sample_time: 0.001, points: [0.4], K_e: [1,2,3,4]}\n",
     "error: plant.length: is missing; the beam length L_b in m (> 0) is required (no defaults "
     "for the arm; plant.density, plant.area, plant.youngs_modulus, plant.second_moment, "
     "plant.slider_mass, plant.payload_mass, plant.guide_friction, plant.structural_damping "
     "missing too; tflm-codegen init writes a complete config)"),
    ("plant: [\n", "YAML syntax error at line 2, column 1"),
    (PAPER.read_text().replace("R: 1.0e-6 ", "R: 1e-300 "),
     "error: observer.riccati: eq. 17 has no accurate stabilizing solution for R = 1e-300"),
    (PAPER.read_text().replace("youngs_modulus: 197e9", "youngs_modulus: 1e16"),
     "error: observer design refused: mode 1 of the model (1110.17 Hz) lies above the "
     "Nyquist frequency 500 Hz"),
    (EXAMPLE.read_text().replace("sample_time: 0.001 ", "sample_time: 0.02 "),
     "error: observer design refused: mode 2 of the model (49.0538 Hz) lies above the "
     "Nyquist frequency 25 Hz"),
    # inputs that gave a traceback (or numpy warnings before the error) before
    (EXAMPLE.read_text().replace("force: 0.00025216741774767285 ", "force: 2.5e296 "),
     "error: observer.kalman.force: 2.5e+296 is out of range; a number <= 1e+30 is allowed"),
    (EXAMPLE.read_text().replace("force: 0.00025216741774767285 ", "force: 1.0e13 "),
     "error: observer.kalman: the discrete Riccati equation has no accurate stabilizing "
     "solution"),
    (_without_schedule(EXAMPLE.read_text()).replace("force: 0.00025216741774767285 ",
                                                     "force: 1.0e6 "),
     "error: the observer's error dynamics Phi are not stable or have no well-conditioned "
     "modal basis"),
    (EXAMPLE.read_text().replace("stiffness: 400.0 ", "stiffness: 4e8 "),
     "error: scenario.controller: the simulated closed loop of the FE plant diverges "
     "(non-finite at t = "),
    (EXAMPLE.read_text().replace("initial_offset: 0.0 ", "initial_offset: 1.0e+305 "),
     "error: scenario: an estimate of w(0.4 m) is not finite on the scored rows (the "
     "scenario's values overflow float64 in the observer)"),
    (EXAMPLE.read_text().replace("coulomb_friction: 0.0 ", "coulomb_friction: 1.0e+308 ", 1),
     "error: the truth plant's Coulomb friction 1e+308 N needs more sub-steps per sample than "
     "the 10000 allowed; a friction up to "),
    (EXAMPLE.read_text().replace("area: 2.83e-5 ", "area: 2.83e-41 "),
     "error: the assumed-modes model (eq. 11-12) of plant is singular or not finite (rho A = "
     "2.22155e-37 kg/m"),
    (EXAMPLE.read_text() + "can:\n  frames:\n    estimate: {id: 0x7FF}\n",
     "error: can.frames.estimate.id: Estimate2 gets 0x800, past the largest identifier 0x7FF; "
     "id <= 0x7FE (room for the role's 2 consecutive frames) is allowed"),
    (EXAMPLE.read_text() + "can:\n  frames:\n    estimate: {data_id: 0xFFFF}\n",
     "error: can.frames.estimate.data_id: Estimate2 gets 0x10000, past the largest E2E data "
     "ID 0xFFFF"),
    (EXAMPLE.read_text() + "can:\n  fault: {innovation_slider_position: 3.5e38}\n",
     "error: can.fault.innovation_slider_position: 3.5e+38 is out of range; a number <= "
     "3.40282e+38 is allowed"),
    (EXAMPLE.read_text().replace("length: 0.635 ", f"length: {'9' * 400} "),
     "error: plant.length: is too large for a float; a finite number is allowed"),
    (EXAMPLE.read_text().replace("length: 0.635 ", "length: !!float abc "),
     f"at line {EXAMPLE.read_text().splitlines().index('  length: 0.635             # L_b m') + 1}"
     ", column 11: 'abc' is not a float"),
    (EXAMPLE.read_text() + "? [1, 2]\n: 3\n",
     "a key is a list or a mapping (keys are names)"),
    (EXAMPLE.read_text() + "deep: " + "[" * 1200 + "]" * 1200 + "\n",
     "nests lists or mappings too deeply to be read"),
])
def test_config_errors_are_one_line_without_traceback(tmp_path: Path, text: str,
                                                      expected: str) -> None:
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text)
    before = sorted(p.name for p in tmp_path.iterdir())
    result = run("check", str(cfg))
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and lines[0].startswith("error: ")
    assert "Traceback" not in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_a_slow_sample_time_needs_no_can_section(tmp_path: Path) -> None:
    """T = 0.1 s: the CAN timeout defaults to 10 samples, not to 10 ms (refused before)."""
    cfg = tmp_path / "slow.yaml"
    cfg.write_text(PAPER.read_text().replace("sample_time: 0.001", "sample_time: 0.1"))
    result = run("check", str(cfg), "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["usable"] is True


def test_console_script_is_installed() -> None:
    result = subprocess.run([str(CONSOLE_SCRIPT), "--version"], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0 and result.stdout.startswith("tflm-codegen ")
