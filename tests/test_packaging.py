"""A non-editable build ships one import package, every module, template and example config."""

from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from email.parser import Parser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {"codegen": "tflm_codegen", "firmware_sim": "tflm_codegen/firmware_sim",
           "templates": "tflm_codegen/templates", "examples": "tflm_codegen/examples"}
"""Checkout folder -> where the wheel puts it."""


@pytest.fixture(scope="module")
def archive(tmp_path_factory: pytest.TempPathFactory) -> zipfile.ZipFile:
    """The wheel that ``pip install .`` builds from the checkout."""
    folder = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(folder), str(ROOT)], check=True, timeout=300,
                   capture_output=True)
    (wheel,) = folder.glob("tflm_codegen-*.whl")
    return zipfile.ZipFile(wheel)


def _requirements(archive: zipfile.ZipFile) -> list[str]:
    """``Requires-Dist`` lines of the wheel's METADATA."""
    metadata = next(n for n in archive.namelist() if n.endswith(".dist-info/METADATA"))
    return Parser().parsestr(archive.read(metadata).decode()).get_all("Requires-Dist") or []


def test_wheel_contains_packages_and_all_templates(archive: zipfile.ZipFile) -> None:
    names = set(archive.namelist())
    assert {n.split("/")[0] for n in names if not n.startswith("tflm_codegen-")} == {
        "tflm_codegen"}
    templates = [p.relative_to(ROOT / "templates").as_posix()
                 for p in (ROOT / "templates").rglob("*")
                 if p.is_file() and "__pycache__" not in p.parts]
    assert templates, "templates/ is empty"
    missing = [t for t in templates if f"tflm_codegen/templates/{t}" not in names]
    assert not missing
    examples = sorted(p.name for p in (ROOT / "examples").glob("*.yaml"))
    assert "paper_table1.yaml" in examples
    assert not [e for e in examples if f"tflm_codegen/examples/{e}" not in names]
    modules = [f"{FOLDERS[folder]}/{p.relative_to(ROOT / folder).as_posix()}"
               for folder in ("codegen", "firmware_sim") for p in (ROOT / folder).rglob("*.py")]
    assert "tflm_codegen/cli.py" in modules
    assert "tflm_codegen/firmware_sim/hil/uml.py" in modules
    assert not [m for m in modules if m not in names]
    assert not [n for n in names if "faults" in n], "test-only code ships in the wheel"
    assert "tflm_codegen/py.typed" in names       # PEP 561: type checkers read its hints
    entry_points = archive.read(next(n for n in names if n.endswith("entry_points.txt")))
    text = entry_points.decode()
    assert "tflm-codegen = tflm_codegen.cli:main" in text
    for command, module in (("check", "tflm_codegen.commands.check"),
                            ("hil", "tflm_codegen.firmware_sim.commands.hil"),
                            ("replay", "tflm_codegen.firmware_sim.commands.replay")):
        assert f"{command} = {module}" in text


def test_python_control_is_a_test_requirement_only(archive: zipfile.ZipFile) -> None:
    """The tests compare against python-control; no command imports it (~1.6 s each)."""
    control = [r for r in _requirements(archive) if r.split(";")[0].strip().startswith(
        "control")]
    assert control and all('extra == "test"' in r for r in control), control
    probe = ("import sys, contextlib, io; from tflm_codegen.cli import main\n"
             "with contextlib.redirect_stdout(io.StringIO()):\n"
             f"    main(['check', {str(ROOT / 'examples' / 'paper_table1.yaml')!r}, '--json'])\n"
             "print(sorted(m for m in sys.modules if m.split('.')[0] == 'control'))")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=120, check=True)
    assert proc.stdout.strip() == "[]", proc.stdout


def test_the_generator_ranges_are_the_checked_ones(archive: zipfile.ZipFile) -> None:
    """pyproject's bounds of casadi and cantools equal emit.versions.SUPPORTED (the check at
    the start of generating), and constraints.txt pins releases inside them."""
    from tflm_codegen.emit.versions import SUPPORTED, _release

    stated = {}
    for requirement in _requirements(archive):
        name = re.match(r"[A-Za-z0-9_.-]+", requirement).group(0)
        stated[name] = set(requirement.removeprefix(name).replace(" ", "").split(","))
    for distribution, (low, high) in SUPPORTED.items():
        assert stated[distribution] == {f">={low}", f"<{high}"}, stated[distribution]
    pins = dict(line.split("==") for line in (ROOT / "constraints.txt").read_text().splitlines()
                if "==" in line and not line.startswith("#"))
    for distribution, (low, high) in SUPPORTED.items():
        assert _release(low) <= _release(pins[distribution]) < _release(high), pins


@pytest.mark.parametrize(("folder", "package"), [("codegen", "tflm_codegen"),
                                                 ("firmware_sim", "tflm_codegen.firmware_sim")])
def test_a_folder_of_the_checkout_is_not_a_second_importable_copy(folder: str,
                                                                   package: str) -> None:
    """From the checkout root ``import codegen.errors`` would give a second copy of every
    class (``except ConfigError`` would miss the other copy's): the folder refuses, in one
    line, under any name but its package's."""
    run = subprocess.run([sys.executable, "-c", f"import {folder}"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert run.returncode != 0
    last = run.stderr.strip().splitlines()[-1]
    assert last == (f"ImportError: the folder {folder}/ is the package {package}: install "
                    f"the project (pip install .) and import {package}, not {folder}")
