"""A non-editable build ships one import package, every module and every template file."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {"codegen": "tflm_codegen", "firmware_sim": "tflm_codegen/firmware_sim",
           "templates": "tflm_codegen/templates"}
"""Checkout folder -> where the wheel puts it."""


def test_wheel_contains_packages_and_all_templates(tmp_path: Path) -> None:
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(tmp_path), str(ROOT)], check=True, timeout=300,
                   capture_output=True)
    (wheel,) = tmp_path.glob("tflm_codegen-*.whl")
    archive = zipfile.ZipFile(wheel)
    names = set(archive.namelist())
    assert {n.split("/")[0] for n in names if not n.startswith("tflm_codegen-")} == {
        "tflm_codegen"}
    templates = [p.relative_to(ROOT / "templates").as_posix()
                 for p in (ROOT / "templates").rglob("*")
                 if p.is_file() and "__pycache__" not in p.parts]
    assert templates, "templates/ is empty"
    missing = [t for t in templates if f"tflm_codegen/templates/{t}" not in names]
    assert not missing
    modules = [f"{FOLDERS[folder]}/{p.relative_to(ROOT / folder).as_posix()}"
               for folder in ("codegen", "firmware_sim") for p in (ROOT / folder).rglob("*.py")]
    assert "tflm_codegen/cli.py" in modules
    assert "tflm_codegen/firmware_sim/hil/uml.py" in modules
    assert not [m for m in modules if m not in names]
    assert not [n for n in names if "faults" in n], "test-only code ships in the wheel"
    entry_points = archive.read(next(n for n in names if n.endswith("entry_points.txt")))
    text = entry_points.decode()
    assert "tflm-codegen = tflm_codegen.cli:main" in text
    for command, module in (("check", "tflm_codegen.commands.check"),
                            ("hil", "tflm_codegen.firmware_sim.commands.hil"),
                            ("replay", "tflm_codegen.firmware_sim.commands.replay")):
        assert f"{command} = {module}" in text
