"""What ``name:`` may be, checked against what the compilers make of the generated folder.

* The longest name :mod:`tflm_codegen.config.name` allows gives external identifiers that
  differ within their first 31 characters (MISRA C:2012 Rule 5.1), on every object of the
  folder for the Cortex-M4F, and one character more would not.
* Every header the generated C includes without a folder, on the host and the arm
  toolchain (with what those headers include in turn), is one a name may not take: an
  allowed name's ``<name>.h`` in the output folder shadows none of them.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from tflm_codegen.config.name import NAME_MAX, RESERVED_HEADERS, check_name
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.toolchain import toolchain

pytestmark = pytest.mark.toolchain

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
LONGEST = "flexible_link_obs"
SIGNIFICANT = 31
"""Significant initial characters of an external identifier (C99 5.2.4.1, MISRA Rule 5.1)."""


@pytest.fixture(scope="module")
def out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("names")
    config = folder / "longest.yaml"
    text = EXAMPLE.read_text()
    assert re.search(r"^name: tflm\b", text, re.MULTILINE)
    config.write_text(re.sub(r"^name: tflm\b", f"name: {LONGEST}", text, flags=re.MULTILINE))
    return generate(config, folder / LONGEST)


ARM_PORTS = ("baremetal", "pil")
HOST_PORTS = ("host", "socketcan")


def _sources(out: Path, ports: tuple[str, ...]) -> list[Path]:
    return [*sorted(out.glob("*.c")),
            *(c for port in ports for c in sorted((out / "ports" / port).glob("*.c")))]


def _includes(out: Path, ports: tuple[str, ...]) -> list[Path]:
    return [out, *(out / "ports" / port for port in ports)]


def test_the_longest_name_keeps_external_identifiers_distinct(out: Path, tmp_path: Path) -> None:
    check_name(LONGEST)
    assert len(LONGEST) == NAME_MAX
    externals: set[str] = set()
    for obj in toolchain.arm_compile_objects(_sources(out, ARM_PORTS), tmp_path,
                                             include_dirs=_includes(out, ARM_PORTS),
                                             analysis=False):
        externals |= toolchain.defined_symbols(obj)
    ours = sorted(s for s in externals if s.startswith(LONGEST))
    assert len(ours) >= 20, ours
    heads = [s[:SIGNIFICANT] for s in ours]
    assert len(set(heads)) == len(heads), [s for s in ours if heads.count(s[:SIGNIFICANT]) > 1]
    # the limit is the tight one: a name one character longer makes two of them collide
    longer = [("x" + s)[:SIGNIFICANT] for s in ours]
    assert len(set(longer)) < len(longer)


def _search_roots(cc: str, flags: list[str]) -> list[Path]:
    text = subprocess.run([cc, *flags, "-xc", "-E", "-v", "-"], input="", capture_output=True,
                          text=True, check=True).stderr
    block = text.split("#include <...> search starts here:")[1].split("End of search list.")[0]
    return [Path(line.strip()).resolve() for line in block.splitlines() if line.strip()]


def _system_headers(cc: str, flags: list[str], out: Path, ports: tuple[str, ...]) -> set[str]:
    """Stems of the headers found directly in a system include folder (``<x.h>``)."""
    roots = set(_search_roots(cc, flags))
    includes = [f"-I{folder}" for folder in _includes(out, ports)]
    stems = set()
    for source in _sources(out, ports):
        deps = subprocess.run([cc, *flags, *includes, "-M", str(source)],
                              capture_output=True, text=True, check=True).stdout
        for word in deps.replace("\\\n", " ").split()[1:]:
            path = Path(word).resolve()
            if path.suffix == ".h" and path.parent in roots:
                stems.add(path.stem)
    return stems


def test_no_allowed_name_shadows_a_header_the_folder_includes(out: Path) -> None:
    found = (_system_headers(toolchain.HOST_CC, ["-std=c99"], out, HOST_PORTS)
             | _system_headers(toolchain.ARM_CC, ["-std=c99", *toolchain.ARM_FLAGS], out,
                               ARM_PORTS))
    assert {"stdint", "stdbool", "unistd", "features"} <= found, found
    nameable = {stem for stem in found if re.fullmatch(r"[a-z][a-z0-9_]*", stem)}
    assert nameable <= RESERVED_HEADERS, nameable - RESERVED_HEADERS
