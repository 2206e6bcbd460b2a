"""`tflm-codegen CONFIG`: the emitted folder, its reproducibility and atomicity."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from helpers.table1 import PLANT_YAML
from tflm_codegen.emit import output
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.errors import DesignError, TflmError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
GOLDEN = ROOT / "tests" / "golden" / "tflm"
GOLDEN_NOTE = "regenerate with: tflm-codegen examples/paper_table1.yaml -o tests/golden/tflm"


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _close(a: object, b: object) -> bool:
    """Same JSON structure, equal strings/ints/bools, floats equal to 1e-9 relative."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, int | float) and isinstance(b, int | float) and math.isclose(
            a, b, rel_tol=1e-9, abs_tol=1e-15)
    return a == b


def _without_report(manifest: bytes) -> list[bytes]:
    return [line for line in manifest.splitlines() if not line.endswith(b"  report.json")]


_GENERATORS = {"casadi": rb"CasADi (\d+\.\d+\.\d+)", "cantools": rb"cantools version (\S+) from"}
"""How the generated files name the generator releases that wrote them."""


def _releases_of(files: dict[str, bytes]) -> dict[str, bytes]:
    """distribution -> the release named in ``files`` (tflm_casadi.h, tflm_can.h)."""
    text = files["tflm_casadi.h"] + files["tflm_can.h"]
    return {name: re.search(pattern, text).group(1) for name, pattern in _GENERATORS.items()}


def _as_golden_releases(produced: dict[str, bytes], golden: dict[str, bytes]) -> bool:
    """Rewrite the release names of ``produced`` to the golden's; whether any differed.

    CI also runs this test against the newest CasADi and cantools (.ci/run): their output
    must equal the golden files but for the release they name.
    """
    ours, theirs = _releases_of(produced), _releases_of(golden)
    for name, text in produced.items():
        for distribution, pattern in _GENERATORS.items():
            old, new = ours[distribution], theirs[distribution]
            text = re.sub(pattern, lambda m, o=old, n=new: m.group(0).replace(o, n), text)
        produced[name] = text
    return ours != theirs


@pytest.fixture(scope="module")
def generated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One folder generated from the example, shared by the tests that only read it (a test
    that changes a folder works on a copy of it)."""
    return generate(EXAMPLE, tmp_path_factory.mktemp("generated") / "tflm")


def test_generated_folder_matches_the_golden_files(generated: Path) -> None:
    """The C in the repository is exactly what the generator produces.

    Every file is compared byte for byte except report.json, whose scenario metrics are
    float64 sums over the FE simulation: their last digits follow the BLAS build of the
    machine, so its numbers are compared to 1e-9 relative (its keys and strings exactly),
    and so is the manifest except report.json's hash. Same-machine byte identity of
    report.json is test_two_runs_give_identical_bytes. With other CasADi or cantools
    releases than the golden files name, the files are compared with the release names
    rewritten, and the manifest by its paths.
    """
    out = generated
    produced, golden = _tree(out), _tree(GOLDEN)
    assert sorted(produced) == sorted(golden), GOLDEN_NOTE
    other_releases = _as_golden_releases(produced, golden)
    for name in produced:
        if name == "report.json":
            assert _close(json.loads(produced[name]), json.loads(golden[name])), GOLDEN_NOTE
        elif name == output.MANIFEST and other_releases:
            assert set(output.read_manifest(out)) == set(golden) - {name}
        elif name == output.MANIFEST:
            assert _without_report(produced[name]) == _without_report(golden[name]), GOLDEN_NOTE
        else:
            assert produced[name] == golden[name], f"{name} differs; {GOLDEN_NOTE}"


def test_output_folder_layout(generated: Path) -> None:
    out = generated
    names = set(_tree(out))
    for expected in ("tflm.h", "tflm.c", "tflm_casadi.h", "tflm_casadi.c", "tflm.mk",
                     "CMakeLists.txt", "report.json", "ports/host/tflm_replay.c",
                     "ports/baremetal/tflm_replay_bm.c", "ports/baremetal/bm_startup.c",
                     "ports/baremetal/mps2_an386.ld"):
        assert expected in names
    report = json.loads((out / "report.json").read_text())
    assert report["usable"] and report["name"] == "tflm"
    header = (out / "tflm.h").read_text()
    for field in ("sample time:", "K_e:", "K_p:", "error eigenvalues:", "spectral radius:",
                  "Lyapunov:", "CasADi 3.", report["config_hash"], "#define TFLM_NX 7",
                  "#define TFLM_NPOINTS 2"):
        assert field in header
    assert str(out.parent) not in "".join(p.decode(errors="replace")
                                          for p in _tree(out).values())


def test_two_runs_give_identical_bytes(generated: Path, tmp_path: Path) -> None:
    first = _tree(generated)
    second = _tree(generate(EXAMPLE, tmp_path / "b"))
    assert first == second


def test_name_prefix_follows_the_config(tmp_path: Path) -> None:
    cfg = tmp_path / "arm.yaml"
    cfg.write_text(EXAMPLE.read_text().replace("name: tflm", "name: axis2"))
    out = generate(cfg, tmp_path / "o")
    header = (out / "axis2.h").read_text()
    assert "void axis2_step(axis2_state_t *s," in header and "#define AXIS2_NX 7" in header
    assert "tflm_" not in (out / "axis2.c").read_text()


def test_refused_design_writes_nothing_and_keeps_the_old_folder(generated: Path,
                                                               tmp_path: Path) -> None:
    out = Path(shutil.copytree(generated, tmp_path / "keep"))
    before = _tree(out)
    bad = tmp_path / "unstable.yaml"
    bad.write_text(PLANT_YAML
                   + "observer: {sample_time: 0.001, points: [0.4], K_e: [0, 0, 0, 0]}\n")
    with pytest.raises(DesignError, match="unstable"):
        generate(bad, out)
    assert _tree(out) == before
    with pytest.raises(DesignError):
        generate(bad, tmp_path / "new")
    assert not (tmp_path / "new").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep", "unstable.yaml"]


@pytest.mark.parametrize("failing_rename", [1, 5, 40])
def test_failure_while_writing_leaves_the_folder_as_it_was(
        generated: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        failing_rename: int) -> None:
    """A rename that fails half-way (disk full) is rolled back: every file as it was."""
    out = Path(shutil.copytree(generated, tmp_path / "keep"))
    (out / "notes.txt").write_text("mine")
    (out / "tflm_port.h").unlink()
    before = _tree(out)
    other = tmp_path / "other.yaml"
    other.write_text(EXAMPLE.read_text().replace("points: [0.4, 0.5]", "points: [0.3]"))
    rename, calls = os.rename, []

    def broken_rename(source: str | Path, target: str | Path) -> None:
        calls.append(source)
        if len(calls) == failing_rename:
            raise OSError(28, "No space left on device")
        rename(source, target)

    monkeypatch.setattr(output.os, "rename", broken_rename)
    with pytest.raises(TflmError, match="cannot be written"):
        generate(other, out)
    monkeypatch.undo()
    assert _tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep", "other.yaml"]
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == [output.MANIFEST]


def test_cli_default_command_and_errors(tmp_path: Path) -> None:
    run = [sys.executable, "-m", "tflm_codegen.cli"]
    result = subprocess.run([*run, str(EXAMPLE), "-o", str(tmp_path / "o")], capture_output=True,
                            text=True, cwd=tmp_path, timeout=120)
    assert result.returncode == 0 and (tmp_path / "o" / "tflm.h").is_file()
    result = subprocess.run([*run, str(EXAMPLE)], capture_output=True, text=True, cwd=tmp_path,
                            timeout=120)
    assert result.returncode == 0 and (tmp_path / "build" / "tflm" / "tflm.c").is_file()
    missing = subprocess.run([*run, str(tmp_path / "nope.yaml"), "-o", str(tmp_path / "n")],
                             capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert missing.returncode == 2 and not (tmp_path / "n").exists()
    assert missing.stderr.count("\n") == 1 and missing.stderr.startswith("error: ")
