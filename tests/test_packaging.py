"""A non-editable build ships every package and every template file."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_contains_packages_and_all_templates(tmp_path: Path) -> None:
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(tmp_path), str(ROOT)], check=True, timeout=300,
                   capture_output=True)
    (wheel,) = tmp_path.glob("tflm_codegen-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    templates = [p.relative_to(ROOT / "templates").as_posix()
                 for p in (ROOT / "templates").rglob("*")
                 if p.is_file() and "__pycache__" not in p.parts]
    assert templates, "templates/ is empty"
    missing = [t for t in templates if f"codegen/templates/{t}" not in names]
    assert not missing
    modules = [p.relative_to(ROOT).as_posix() for package in ("codegen", "firmware_sim")
               for p in (ROOT / package).rglob("*.py")]
    assert "codegen/cli.py" in modules
    assert not [m for m in modules if m not in names]
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    assert "tflm-codegen = codegen.cli:main" in zipfile.ZipFile(wheel).read(entry_points).decode()
