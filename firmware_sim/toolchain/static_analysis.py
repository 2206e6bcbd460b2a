"""Static analysis of a generated folder's firmware core: cppcheck's MISRA addon, clang-tidy,
and the external-identifier check of MISRA C:2012 Rule 5.1.

:func:`cppcheck_misra` and :func:`clang_tidy` run the tools on the core sources
(:func:`tflm_codegen.firmware_sim.toolchain.programs.app_sources`) and return their findings;
:func:`undocumented` keeps those without a record in
:mod:`tflm_codegen.emit.misra` (what ``OUT/MISRA.md`` lists), so a CI gate is
``undocumented(findings) == []``. :func:`identifier_clashes` groups external identifiers
that agree in their first 31 characters.
"""

from __future__ import annotations

import re
import subprocess
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from tflm_codegen.emit.misra import CLANG_TIDY_CHECKS, documented
from tflm_codegen.firmware_sim.toolchain.programs import app_sources, folder_name
from tflm_codegen.firmware_sim.toolchain.toolchain import ToolchainError, require_tool

__all__ = [
    "CLANG_TIDY_COMMAND",
    "CPPCHECK_COMMAND",
    "Finding",
    "clang_tidy",
    "cppcheck_misra",
    "identifier_clashes",
    "undocumented",
]

CPPCHECK_COMMAND: tuple[str, ...] = (
    "cppcheck", "--addon=misra", "--std=c99", "--platform=unix32",
    "--enable=style,warning,portability,performance", "--inline-suppr", "--quiet",
    "--error-exitcode=0", "--template={file}:{line}:{id}:{message}")
"""cppcheck with its MISRA addon (files and ``-I`` follow)."""

CLANG_TIDY_COMMAND: tuple[str, ...] = ("clang-tidy", "--quiet",
                                       f"-checks=-*,{','.join(CLANG_TIDY_CHECKS)}")
"""clang-tidy with the checks of :data:`tflm_codegen.emit.misra.CLANG_TIDY_CHECKS`
(files, then ``-- -std=c99 -I<folder>``)."""

_CPPCHECK_LINE = re.compile(r"^(?P<file>[^:\n]+):(?P<line>\d+):(?P<id>[\w.-]+):(?P<msg>.*)$")
_TIDY_LINE = re.compile(r"^(?P<file>[^:\n]+):(?P<line>\d+):\d+: (?:warning|error): (?P<msg>.*) "
                        r"\[(?P<id>[\w.,-]+)\]$")


@dataclass(frozen=True)
class Finding:
    """One finding of a tool on a file of the core.

    Attributes
    ----------
    tool : str
        ``cppcheck`` or ``clang-tidy``.
    guideline : str
        ``Rule x.y`` for a MISRA finding, else the tool's check identifier.
    file : str
        File name (no folder).
    line : int
        Line number.
    text : str
        The source line.
    message : str
        The tool's message.
    """

    tool: str
    guideline: str
    file: str
    line: int
    text: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.tool} {self.guideline}: {self.text.strip()}"


def _run(cmd: Sequence[str], cwd: Path) -> str:
    require_tool(cmd[0])
    result = subprocess.run(list(cmd), capture_output=True, text=True, cwd=cwd, timeout=600)
    if result.returncode not in (0, 1):
        raise ToolchainError(f"{cmd[0]} failed (exit status {result.returncode})", list(cmd),
                             result.stderr)
    return result.stdout + result.stderr


def _source_line(folder: Path, file: str, line: int) -> str:
    path = folder / Path(file).name
    lines = path.read_text().splitlines() if path.exists() else []
    return lines[line - 1] if 0 < line <= len(lines) else ""


def cppcheck_misra(out: Path) -> list[Finding]:
    """cppcheck's MISRA addon and style checks on the core of a generated folder."""
    out = Path(out)
    files = [p.name for p in app_sources(out)]
    text = _run([*CPPCHECK_COMMAND, "-I.", *files], out)
    findings = []
    for match in map(_CPPCHECK_LINE.match, text.splitlines()):
        if match is None:
            continue
        check = match["id"]
        rule = re.fullmatch(r"misra-c2012-(\d+\.\d+)", check)
        guideline = f"Rule {rule.group(1)}" if rule else check
        name, line = Path(match["file"]).name, int(match["line"])
        findings.append(Finding("cppcheck", guideline, name, line,
                                _source_line(out, name, line), match["msg"]))
    return findings


def clang_tidy(out: Path) -> list[Finding]:
    """clang-tidy on the core of a generated folder (as C99)."""
    out = Path(out)
    files = [p.name for p in app_sources(out)]
    text = _run([*CLANG_TIDY_COMMAND, *files, "--", "-std=c99", "-I."], out)
    findings = []
    for match in map(_TIDY_LINE.match, text.splitlines()):
        if match is None:
            continue
        name, line = Path(match["file"]).name, int(match["line"])
        for check in match["id"].split(","):
            findings.append(Finding("clang-tidy", check, name, line,
                                    _source_line(out, name, line), match["msg"]))
    return findings


def undocumented(findings: Iterable[Finding], out: Path) -> list[Finding]:
    """The findings no record of :mod:`tflm_codegen.emit.misra` covers."""
    name = folder_name(out)
    return [f for f in findings if documented(f.guideline, f.file, f.text, name) is None]


def identifier_clashes(identifiers: Iterable[str], significant: int = 31) -> list[list[str]]:
    """Groups of distinct identifiers that agree in their first ``significant`` characters."""
    groups: dict[str, set[str]] = defaultdict(set)
    for identifier in identifiers:
        groups[identifier[:significant]].add(identifier)
    return sorted(sorted(group) for group in groups.values() if len(group) > 1)
