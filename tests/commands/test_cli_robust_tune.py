"""`tflm-codegen tune` on a scenario set with the Kalman search, as a user runs it."""

from __future__ import annotations

import copy
import re
from pathlib import Path

import pytest
import yaml

from tflm_codegen.cli import main
from tflm_codegen.config.document import load_config
from tflm_codegen.config.yaml_loader import load_yaml
from tflm_codegen.design.observer import design_observer

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_table1.yaml"
SMALL = {"populations": 3, "individuals": 8, "stall_generations": 3, "max_generations": 6,
         "scenarios": {"payload_mass": [0.1, 0.4], "tip_noise": [0.0, 1e-4],
                       "moves": [{"distance": 0.5, "velocity": 1.0, "acceleration": 60.0}],
                       "fe_elements": 8}}


def _config(folder: Path, schedule: bool = True, **tuning: object) -> Path:
    """The example with a small tuning (without its gain schedule unless ``schedule``)."""
    raw = copy.deepcopy(load_yaml(EXAMPLE))
    if not schedule:
        del raw["observer"]["schedule"]
    raw["scenario"]["duration"] = 1.0
    raw["tuning"].update(copy.deepcopy(SMALL) | tuning)
    path = folder / "arm.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


@pytest.mark.parametrize("workers", ["1", "2"])
def test_tune_writes_the_kalman_weights(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        workers: str) -> None:
    config = _config(tmp_path)
    out = tmp_path / "arm.tuned.yaml"
    assert main(["tune", str(config), "-o", str(out), "--workers", workers]) == 0
    stdout = capsys.readouterr().out
    tuned = load_config(out)
    assert tuned.observer.kalman != load_config(config).observer.kalman
    assert design_observer(tuned).refusal() is None
    assert "4 scenario(s)" in stdout and "distance to the bounds (log10 decades" in stdout
    header = "\n".join(line for line in out.read_text().splitlines() if line.startswith("#"))
    assert "the Kalman weights minimize J = geometric mean x worst" in header
    assert "over 4 scenario(s)" in header
    J = float(re.search(r"#   J = (\S+)   \(conventional", header).group(1))
    assert 0 < J < float(re.search(r"conventional observer: J = (\S+)\)", header).group(1))


NARROW_BOX = {"lower": [1e-5, 1e-6, 1e-4, 1e-2], "upper": [1e-1, 1e-4, 1e1, 1e2]}
"""A box that holds the second mode's weight far below the example's (its optimum lies on
a bound), so the tuned gain is far from the gain schedule's slow one."""


def test_tune_warns_when_the_optimum_lies_on_a_bound(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    config = _config(tmp_path, schedule=False, bounds=NARROW_BOX)
    assert main(["tune", str(config), "-o", str(tmp_path / "t.yaml"), "--workers", "1"]) == 0
    stdout = capsys.readouterr().out
    assert "warning: the optimum lies on (within 1% of) a bound in element" in stdout
    assert re.search(r"a bound in element \d \((lower|upper)\)", stdout)


def test_tune_keeps_the_schedule_and_says_what_it_scored(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = _config(tmp_path)
    out = tmp_path / "kept.yaml"
    assert main(["tune", str(config), "-o", str(out), "--workers", "1"]) == 0
    stdout = capsys.readouterr().out
    assert "observer.schedule is kept as given: the search scored observer.kalman's gain" \
        in stdout
    tuned, given = load_config(out), load_config(config)
    assert tuned.observer.schedule == given.observer.schedule
    assert tuned.observer.kalman != given.observer.kalman
    assert "# observer.schedule is kept as given" in out.read_text()


def test_tune_refuses_a_gain_the_schedule_cannot_blend(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The narrow box's optimum has no common Lyapunov function with the example's slow
    gain: every other command would refuse the tuned config, so tune writes nothing."""
    config = _config(tmp_path, bounds=NARROW_BOX)
    out = tmp_path / "t.yaml"
    assert main(["tune", str(config), "-o", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: tune: the tuned observer.kalman (force "), err[-1]
    assert "is refused with observer.schedule: observer.schedule: no common Lyapunov" in err[-1]
    assert not out.exists() and not out.with_suffix(".convergence.png").exists()


def test_a_bad_worker_count_is_one_line(tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tune", str(_config(tmp_path)), "--workers", "0"]) == 2
    assert capsys.readouterr().err.strip() == (
        "error: --workers: 0 is out of range; an integer 1..256 is allowed")


@pytest.mark.parametrize(("address", "reason"), [
    # a closed port: 54 lines of traceback after 30 s before
    ("tcp://127.0.0.1:9", "(Timed out trying to connect to tcp://127.0.0.1:9 after 10 s)"),
    ("foo:bar:baz", "(invalid address 'foo:bar:baz'"),
])
def test_an_unreachable_scheduler_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                              address: str, reason: str) -> None:
    assert main(["tune", str(_config(tmp_path)), "--scheduler", address,
                 "-o", str(tmp_path / "t.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: --scheduler: {address}: no Dask scheduler answered {reason}")
    assert len(err.splitlines()) == 1 and not (tmp_path / "t.yaml").exists()
