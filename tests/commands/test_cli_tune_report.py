"""`tflm-codegen tune` and `tflm-codegen report`: files, round trips and one-line errors."""

from __future__ import annotations

import contextlib
import copy
import io
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from helpers.table1 import PLANT_YAML
from tflm_codegen.cli import main
from tflm_codegen.commands import progress
from tflm_codegen.config.document import load_config
from tflm_codegen.config.yaml_loader import load_yaml
from tflm_codegen.design.observer import design_observer
from tflm_codegen.emit.output import MANIFEST
from tflm_codegen.report.design_report import ESTIMATORS, build_report
from tflm_codegen.report.paper_section4 import FIGURES, ROBUSTNESS_FIGURE
from tflm_codegen.report.robustness import run_sweeps

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_section4.yaml"
"""The paper's route (K_p tuned with K_e fixed) on one scenario; the Kalman search over a
scenario set is in ``test_cli_robust_tune.py``."""
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SMALL = {"populations": 3, "individuals": 10, "stall_generations": 3, "max_generations": 12}


def _write_config(folder: Path, name: str = "arm.yaml", tuning: dict | None = None,
                  **scenario: float) -> Path:
    """The shipped example with small MPGA settings and a short scenario."""
    raw = copy.deepcopy(load_yaml(EXAMPLE))
    raw["scenario"].update({"duration": 0.5} | scenario)
    raw["tuning"] = SMALL | (tuning or {})
    path = folder / name
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    status = main(list(args))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def _listing(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def tuned(tmp_path_factory: pytest.TempPathFactory) -> dict:
    folder = tmp_path_factory.mktemp("tune")
    config = _write_config(folder)
    out = folder / "gains" / "arm.tuned.yaml"
    status = main(["tune", str(config), "-o", str(out), "--seed", "3"])
    return {"status": status, "config": config, "out": out, "folder": folder}


def test_tune_writes_a_gains_file_and_the_convergence_plot(tuned: dict) -> None:
    assert tuned["status"] == 0
    out: Path = tuned["out"]
    text = out.read_text()
    header = [line for line in text.splitlines() if line.startswith("#")]
    assert text.startswith("# Tuned gains written by tflm-codegen")
    joined = "\n".join(header)
    for fact in ("--seed 3", "objective tip", "seed 3,", "generations (stopped by",
                 "J = ", "(conventional observer: J = ", "distance to the bounds"):
        assert fact in joined
    png = out.with_name("arm.tuned.convergence.png").read_bytes()
    assert png.startswith(PNG_SIGNATURE)
    raw = yaml.safe_load(text)
    assert "riccati" not in raw["observer"] and len(raw["observer"]["K_e"]) == 4
    assert raw["tuning"] == SMALL


def test_tuned_file_round_trips_through_check(tuned: dict,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    out: Path = tuned["out"]
    written = yaml.safe_load(out.read_text())["observer"]
    status, stdout, _ = _run(capsys, "check", str(out), "--json")
    assert status == 0
    report = yaml.safe_load(stdout)
    assert report["K_p"] == written["K_p"] and report["verdict"] == "usable"
    original = build_report(load_config(tuned["config"]))
    assert report["K_e"] == original["K_e"] == written["K_e"]
    J = float(re.search(r"#   J = (\S+) m s", out.read_text()).group(1))
    assert report["metrics"]["ILO"]["tip_deflection"]["iae"] == pytest.approx(J, rel=1e-6)


def test_tuned_file_is_accepted_by_the_generator(tuned: dict,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    status, stdout, _ = _run(capsys, str(tuned["out"]), "-o", str(tuned["folder"] / "fw"))
    assert status == 0 and "wrote" in stdout
    assert (tuned["folder"] / "fw" / "report.json").is_file()


def test_tune_reports_the_spread_across_seeds(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(progress, "DELAY_S", 0.0)          # progress lines from the start
    config = _write_config(tmp_path)
    status, stdout, stderr = _run(capsys, "tune", str(config), "--runs", "3", "--seed", "5")
    assert status == 0
    match = re.search(r"best J over seeds 5\.\.7: min (\S+), median (\S+), max (\S+) m s; "
                      r"relative spread (\S+) \(", stdout)
    assert match is not None, stdout
    low, mid, high, relative = (float(g) for g in match.groups())
    assert low <= mid <= high
    assert relative == pytest.approx((high - low) / mid, rel=1e-2, abs=1e-9)
    assert "\r" not in stderr and "\x1b" not in stderr and "generations" not in stdout
    for i, seed in enumerate((5, 6, 7), start=1):
        label = f"tune run {i}/3 seed {seed}"
        counts = [line for line in stderr.splitlines() if line.startswith(f"{label}: ")]
        assert re.fullmatch(rf"{label}: \d+/12 generations in \d+\.\d s \(stopped by "
                            r"(stall|max_generations)\), \d+ evaluations, best J \S+",
                            counts[-1]), stderr
        assert counts[:-1] and all(re.fullmatch(
            rf"{label}: \d+/12 generations \(\d+ %\), \d\d:\d\d elapsed, ETA "
            r"(\d\d:\d\d|\?), stall \d/3, best J \S+", line) for line in counts[:-1]), stderr
    default = tmp_path / "arm.tuned.yaml"
    assert default.is_file() and (tmp_path / "arm.tuned.convergence.png").is_file()
    best = yaml.safe_load(default.read_text())["observer"]["K_p"]
    assert f"K_p:  [{', '.join(f'{v:.6g}' for v in best)}]" in stdout
    assert "Best J over seeds 5, 6, 7:" in default.read_text()


def test_tune_is_reproducible(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = _write_config(tmp_path)
    texts = []
    for name in ("a.yaml", "b.yaml"):
        assert _run(capsys, "tune", str(config), "-o", str(tmp_path / name))[0] == 0
        texts.append((tmp_path / name).read_text())
    strip = [t.replace("a.yaml", "X").replace("b.yaml", "X") for t in texts]
    assert strip[0] == strip[1]


@pytest.mark.parametrize(("args", "expected"), [
    (["--runs", "0"], "error: --runs: 0 is out of range; an integer 1..100 is allowed"),
    (["--runs", "two"], "error: --runs: 'two' is not an integer; an integer 1..100"),
    (["--seed", "-1"], "error: --seed: -1 is out of range; an integer 0..4294967295"),
    (["--seed", "4294967295", "--runs", "2"],
     "error: --seed: the seeds 4294967295..4294967296 leave the seed range"),
    (["-o", "{folder}"], "error: -o: {folder} is a folder; a file path ending in .yaml"),
    (["-o", "{folder}/arm.yaml"], "error: -o: {folder}/arm.yaml is the input config; another"),
    (["-o", "{folder}/out.txt"], "error: -o: {folder}/out.txt does not end in .yaml"),
    (["-o", "{folder}/mine.yaml"], "error: -o: {folder}/mine.yaml is a file that tflm-codegen "
                                   "did not write"),
    (["-o", "{folder}/mine.tuned.yaml"], "error: -o: {folder}/mine.tuned.convergence.png is a "
                                         "file that tflm-codegen did not write"),
    # a line break would end the manifest's line (and, before, the header's comment)
    (["-o", "{folder}/x\ncan:\n  timeout_ms: 60000\n.yaml"],
     "error: -o: the file name 'x\\ncan:\\n  timeout_ms: 60000\\n.yaml' has a line break"),
])
def test_tune_bad_arguments_are_one_line_and_write_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str],
        expected: str) -> None:
    config = _write_config(tmp_path)
    (tmp_path / "mine.yaml").write_text("a user's file\n")
    (tmp_path / "mine.tuned.convergence.png").write_text("a user's figure\n")
    before = _listing(tmp_path)
    args = [a.replace("{folder}", str(tmp_path)) for a in args]
    status, stdout, stderr = _run(capsys, "tune", str(config), *args)
    _assert_refused(status, stdout, stderr, expected.replace("{folder}", str(tmp_path)))
    assert _listing(tmp_path) == before


def test_paths_in_the_header_cannot_add_keys(tmp_path: Path) -> None:
    """Folder names with line breaks (legal on POSIX) in the config's and the output's
    path stay inside the header's comments, escaped; the document is the tuned config."""
    source = tmp_path / "in\ncan:\n  timeout_ms: 60000"
    source.mkdir()
    config = _write_config(source)
    out = tmp_path / "out\u2028can: {max_counter_delta: 14}\r#" / "t.yaml"
    assert main(["tune", str(config), "-o", str(out)]) == 0
    text = out.read_text()
    header = text[:text.index("\n\n") + 1]              # the block ends at an empty line
    assert all(line.startswith("#") for line in header.split("\n")[:-1]), header
    assert "in\\ncan:\\n  timeout_ms: 60000" in header and "\\u2028" in header
    assert "\\r#" in header
    written, original = yaml.safe_load(text), yaml.safe_load(config.read_text())
    assert "can" not in written and written.keys() == original.keys()
    assert load_config(out).can == load_config(config).can


@pytest.mark.parametrize(("tuning", "expected"), [
    ({"populations": 0}, "error: tuning.populations: 0 is out of range; an integer 1..100"),
    ({"objective": "rms"}, "error: tuning.objective: 'rms' is not an objective"),
    ({"max_generations": 2, "bounds": {"lower": [0, -6e4, 0, 0], "upper": [0, -5e4, 0, 0]}},
     "error: MPGA found no feasible candidate"),
])
def test_tune_bad_configs_are_one_line_and_write_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], tuning: dict,
        expected: str) -> None:
    config = _write_config(tmp_path, tuning=tuning, duration=0.2)
    before = _listing(tmp_path)
    status, stdout, stderr = _run(capsys, "tune", str(config))
    _assert_refused(status, stdout, stderr, expected)
    assert _listing(tmp_path) == before


def _assert_refused(status: int, stdout: str, stderr: str, expected: str) -> None:
    assert status == 2 and stdout == ""
    lines = stderr.strip().splitlines()
    assert lines[-1].startswith(expected), stderr
    # only progress lines (a run longer than progress.DELAY_S) before the error
    assert all(line.startswith(("tune ", "report: ")) for line in lines[:-1]), stderr
    assert "Traceback" not in stderr


@pytest.fixture(scope="module")
def report_folder(tmp_path_factory: pytest.TempPathFactory) -> dict:
    folder = tmp_path_factory.mktemp("report")
    config = _write_config(folder, duration=1.0)
    out = folder / "rep"
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr), \
            pytest.MonkeyPatch.context() as patch:
        patch.setattr(progress, "DELAY_S", 0.0)            # progress lines from the start
        status = main(["report", str(config), "-o", str(out)])
    return {"status": status, "out": out, "config": config, "stdout": stdout.getvalue(),
            "stderr": stderr.getvalue()}


def test_report_progress_names_each_stage_with_counts_and_eta(report_folder: dict) -> None:
    """Plain lines on stderr off a terminal: the Dask workers (the default executor), the
    scenario, the robustness maps' levels simulated then scored (done/total, ETA, a final
    line each), the figures drawn (a final line); stdout holds the ``wrote`` line only."""
    stderr = report_folder["stderr"]
    assert "\r" not in stderr and "\x1b" not in stderr
    lines = stderr.splitlines()
    assert re.fullmatch(r"report: starting \d+ local Dask workers", lines.pop(0)), stderr
    assert lines[0] == ("report: the scenario for ILO, CO and the static estimate against the "
                        "FE truth plant")
    figures = len(FIGURES) + 1                  # and the robustness figure
    assert re.fullmatch(rf"report: figures: {figures} figures in \d+\.\d s", lines[-1]), lines
    assert all(re.fullmatch(rf"report: figures: \d/{figures} figures \(\d+ %\), .* ETA .*", line)
               for line in lines if line.startswith("report: figures: ")
               and line != lines[-1]), lines
    for phase in ("simulated", "scored"):
        label = f"report: robustness maps: {phase}"
        mine = [line for line in lines if line.startswith(label + ": ")]
        end = re.fullmatch(rf"{label}: (\d+) levels in \d+\.\d s", mine[-1])
        assert end is not None, lines
        total = end.group(1)
        assert mine[:-1] and all(re.fullmatch(
            rf"{label}: \d+/{total} levels \(\d+ %\), \d\d:\d\d elapsed, ETA "
            r"(\d\d:\d\d|\?)", line) for line in mine[:-1]), lines
    assert report_folder["stdout"].startswith("wrote ") and \
        report_folder["stdout"].count("\n") == 1


def test_report_writes_the_figures_and_the_table(report_folder: dict) -> None:
    assert report_folder["status"] == 0
    files = _listing(report_folder["out"])
    assert sorted(files) == sorted([MANIFEST, "report.md", *FIGURES, ROBUSTNESS_FIGURE])
    for name in (*FIGURES, ROBUSTNESS_FIGURE):
        assert files[name].startswith(PNG_SIGNATURE)
        assert f"]({name})" in files["report.md"].decode()


def _table_rows(text: str, first: str) -> dict[str, list[str]]:
    """Cells of the Markdown rows whose first cell starts with ``first``."""
    rows = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if line.startswith("|") and cells[0].startswith(first):
            rows[cells[0]] = cells
    return rows


def test_report_table_equals_the_design_report(report_folder: dict) -> None:
    """rms and % of ILO, CO, CO at the measured start and static, as ``check`` computes them."""
    text = (report_folder["out"] / "report.md").read_text()
    metrics = build_report(load_config(report_folder["config"]))["metrics"]
    rows = _table_rows(text, "w(")
    names = list(ESTIMATORS)
    for i, x in enumerate((0.4, 0.5)):
        cells = rows[f"w({x:g} m)"]
        wanted = [metrics[n]["points"][i] for n in names]
        assert [float(c) for c in cells[2:6]] == [float(f"{m['rms']:.4e}") for m in wanted]
        assert [float(c) for c in cells[6:10]] == [float(f"{100 * m['nrms']:.3g}")
                                                  for m in wanted]
    slider = _table_rows(text, "Z, slider")["Z, slider"]
    assert slider[5] == "—" and slider[9] == "—"          # no static slider estimate
    assert load_config(report_folder["config"]).config_hash in text


def test_report_robustness_sweeps_meet_the_design_report_at_the_nominal_arm(
        report_folder: dict) -> None:
    """Four sweeps of five levels; at E x1 the arm is the nominal one, so the row's errors
    are the design report's (mean over the points)."""
    text = (report_folder["out"] / "report.md").read_text()
    assert "## Robustness" in text and f"]({ROBUSTNESS_FIGURE})" in text
    rows = [line for line in text.splitlines() if line.startswith("| ") and "(" in line
            and line.split("|")[1].strip().split(" (")[0] in (
                "payload mass", "Young's modulus", "tip-sensor noise", "move acceleration")]
    assert len(rows) == 20
    nominal = next(r for r in rows if r.startswith("| Young's modulus") and
                   r.split("|")[2].strip() == "1")
    cells = [c.strip() for c in nominal.strip("|").split("|")]
    metrics = build_report(load_config(report_folder["config"]))["metrics"]
    for column, name in ((2, "ILO"), (3, "CO"), (4, "static")):
        mean = sum(p["nrms"] for p in metrics[name]["points"]) / 2
        assert float(cells[column]) == pytest.approx(100 * mean, rel=5e-3)


def test_robustness_sweeps_order_point_to_point_moves_scans_and_taps_apart(
        tmp_path: Path) -> None:
    """Point-to-point moves (trapezoids, S-curves, reversing) by acceleration; the set's
    scans by amplitude and taps by impulse, each a sweep of its own."""
    moves = [{"distance": 0.2, "velocity": 1.0, "acceleration": 30.0, "legs": 2},
             {"kind": "tap", "impulse": 0.01, "time": 0.2},
             {"kind": "scan", "amplitude": 2e-3, "start_frequency": 2, "end_frequency": 30},
             {"distance": 0.1, "velocity": 0.5, "acceleration": 2.0, "jerk": 50.0},
             {"kind": "tap", "impulse": -0.005, "time": 0.1},
             {"kind": "scan", "amplitude": 1e-3, "start_frequency": 1, "end_frequency": 20}]
    config = load_config(_write_config(tmp_path, tuning={"scenarios": {"moves": moves}}))
    sweeps = run_sweeps(config, design_observer(config))
    assert [(s.name, s.unit) for s in sweeps] == [
        ("payload mass", "kg"), ("Young's modulus", "x nominal"), ("tip-sensor noise", "m"),
        ("move acceleration", "m/s²"), ("scan amplitude", "m"), ("tap impulse", "N s")]
    assert [s.levels.tolist() for s in sweeps[3:]] == [[2.0, 30.0], [1e-3, 2e-3],
                                                       [-0.005, 0.01]]
    for sweep in sweeps:
        assert all(np.isfinite(e).all() and (e > 0).all() for e in sweep.errors.values())


def test_report_default_folder_and_rerun(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    config = _write_config(tmp_path, duration=0.3)
    monkeypatch.chdir(tmp_path)
    # in this process (no Dask cluster to start, twice): the folder is what is tested here
    assert _run(capsys, "report", config.name, "--workers", "1")[0] == 0
    first = _listing(tmp_path / "build" / "tflm-report")
    assert "report.md" in first
    (tmp_path / "build" / "tflm-report" / "notes.txt").write_text("mine")
    status, stdout, _ = _run(capsys, "report", config.name, "--workers", "1")
    assert status == 0 and "build/tflm-report" in stdout
    assert _listing(tmp_path / "build" / "tflm-report") == {**first, "notes.txt": b"mine"}


@pytest.mark.parametrize(("setup", "expected"), [
    ("foreign", "error: -o: {out}/report.md is a file that tflm-codegen did not write (or "
                "changed since; not in {out}/.tflm-codegen-manifest with its hash); a folder "
                "where the output's paths are free or hold tflm-codegen's unchanged files is "
                "allowed"),
    ("file", "error: -o: {out} is a file; a folder path is allowed"),
    ("unstable", "error: observer design refused: unstable"),
    ("invalid", "error: plant.length: -1 is out of range; a number > 0 is allowed"),
])
def test_report_bad_input_is_one_line_and_writes_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], setup: str,
        expected: str) -> None:
    config = _write_config(tmp_path, duration=0.2)
    out = tmp_path / "rep"
    if setup == "foreign":
        out.mkdir()
        (out / "report.md").write_text("my own report")
    elif setup == "file":
        out.write_text("not a folder")
    elif setup == "unstable":
        config.write_text(PLANT_YAML
                          + "observer: {sample_time: 0.001, points: [0.4], K_e: [0, 0, 0, 0]}\n")
    else:
        config.write_text(config.read_text().replace("length: 0.635", "length: -1"))
    before = _listing(tmp_path)
    status, stdout, stderr = _run(capsys, "report", str(config), "-o", str(out))
    _assert_refused(status, stdout, stderr, expected.replace("{out}", str(out)))
    assert _listing(tmp_path) == before

