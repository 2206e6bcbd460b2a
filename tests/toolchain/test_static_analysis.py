"""MISRA C:2012 evidence in CI: cppcheck's MISRA addon and clang-tidy on the generated core
of every example config (classic CAN, CAN FD with a separate force frame, three modes),
failing on any finding without a record in OUT/MISRA.md (tflm_codegen.emit.misra),
Rule 5.1 on the Cortex-M4 objects, and the HIS complexity limit (lizard).

Re-measure the counts with ``pytest -s tests/toolchain/test_static_analysis.py``; the commands
are :data:`tflm_codegen.firmware_sim.toolchain.static_analysis.CPPCHECK_COMMAND` and
``CLANG_TIDY_COMMAND`` run in the generated folder on its four core sources.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import lizard
import pytest

from helpers.paper_variants import three_modes
from tflm_codegen.emit.misra import CPPCHECK_RULES
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.toolchain import toolchain
from tflm_codegen.firmware_sim.toolchain.programs import app_sources
from tflm_codegen.firmware_sim.toolchain.static_analysis import (
    clang_tidy,
    cppcheck_misra,
    identifier_clashes,
    undocumented,
)

pytestmark = pytest.mark.toolchain

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
PAPER = ROOT / "examples" / "paper_section4.yaml"
VARIANTS = {
    "classic": "",
    "fd": "can:\n  fd: true\n  frames:\n    force: {id: 0x101}\n"
          "    status: {id: 0x18FF0300, extended: true}\n",
}


@pytest.fixture(scope="module", params=[*VARIANTS, "paper", "three_modes"])
def out(request, tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp(request.param)
    if request.param in VARIANTS:
        text = EXAMPLE.read_text() + VARIANTS[request.param]
    elif request.param == "paper":
        text = PAPER.read_text()
    else:
        text = three_modes(PAPER.read_text())
    config = work / "config.yaml"
    config.write_text(text)
    return generate(config, work / "tflm")


def test_cppcheck_misra_addon_finds_nothing_undocumented(out: Path) -> None:
    findings = cppcheck_misra(out)
    left = undocumented(findings, out)
    print(f"cppcheck: {len(findings)} findings, {len(findings) - len(left)} documented")
    assert left == [], "\n".join(map(str, left))


def test_clang_tidy_finds_nothing_undocumented(out: Path) -> None:
    findings = clang_tidy(out)
    left = undocumented(findings, out)
    print(f"clang-tidy: {len(findings)} findings, {len(findings) - len(left)} documented")
    assert left == [], "\n".join(map(str, left))


def test_external_identifiers_are_distinct_in_31_characters(out: Path, tmp_path) -> None:
    objects = toolchain.arm_compile_objects(app_sources(out), tmp_path, [out])
    external = set().union(*(toolchain.defined_symbols(o) for o in objects))
    assert len(external) > 10
    assert identifier_clashes(external) == []


def test_every_core_header_opens_with_an_include_guard(out: Path) -> None:
    """Dir 4.10: ``#ifndef X`` / ``#define X`` before any declaration in every header."""
    headers = sorted(out.glob("tflm*.h"))
    assert len(headers) == 5                     # observer, casadi, codecs, app, port
    for header in headers:
        code = re.sub(r"/\*.*?\*/", "", header.read_text(), flags=re.DOTALL).lstrip()
        assert re.match(r"#ifndef (\w+)\n#define \1\n", code), header.name


def test_every_core_function_stays_below_cyclomatic_complexity_10(out: Path) -> None:
    """HIS metric: cyclomatic complexity (lizard) of every function of the core < 10."""
    sources = [*app_sources(out), out / "tflm_can.h"]
    functions = [f for path in sources for f in lizard.analyze_file(str(path)).function_list]
    assert len(functions) > 30
    worst = max(functions, key=lambda f: f.cyclomatic_complexity)
    print(f"largest cyclomatic complexity: {worst.cyclomatic_complexity} ({worst.name})")
    assert worst.cyclomatic_complexity < 10, worst.name


def test_misra_md_claims_only_rules_the_installed_addon_checks() -> None:
    cppcheck = Path(toolchain.require_tool("cppcheck")).resolve()
    candidates = [*cppcheck.parent.glob("../lib/*/cppcheck/addons/misra.py"),
                  *cppcheck.parent.glob("../share/cppcheck/addons/misra.py")]
    assert candidates, f"no misra.py next to {cppcheck}"
    text = candidates[0].read_text()
    checked = {f"Rule {m.group(1)}.{m.group(2)}"
               for m in re.finditer(r"def misra_(\d+)_(\d+)\(", text)}
    assert CPPCHECK_RULES <= checked, sorted(CPPCHECK_RULES - checked)
    assert shutil.which("clang-tidy")
