"""MISRA C:2012 compliance of the generated firmware core: the records and ``OUT/MISRA.md``.

The core is ``<name>.c``, ``<name>_casadi.c``, ``<name>_can.c``, ``<name>_app.c`` and
their headers (``<name>_port.h`` included); the ports are not part of it. One table here
says, for every directive and rule of MISRA C:2012 (Amendment 2, categories as
published; the rule texts are not reproduced), how the core stands:

* ``compliant``, with the evidence: the cppcheck MISRA addon (:data:`CPPCHECK_RULES`), the
  strict compiler build, clang-tidy, or a test of this project (:data:`EVIDENCE`);
* ``deviated``, with its record (:data:`DEVIATIONS`: scope, rationale);
* ``disapplied`` (advisory guidelines only, :data:`DISAPPLIED`);
* ``not checked`` by the tools used.

The static-analysis test (``tests/toolchain/test_static_analysis.py``) runs the tools on
freshly generated folders and fails on any finding that :func:`documented` does not match
to a record here, so the summary and the CI gate cannot drift apart.
"""

from __future__ import annotations

import fnmatch
import re
from dataclasses import dataclass

__all__ = [
    "CATEGORIES",
    "CLANG_TIDY_CHECKS",
    "CPPCHECK_RULES",
    "DEVIATIONS",
    "DISAPPLIED",
    "EVIDENCE",
    "Deviation",
    "documented",
    "misra_md",
]

_TABLE = """
Dir 1.1 R; Dir 2.1 R; Dir 3.1 R; Dir 4.1 R; Dir 4.2 A; Dir 4.3 R; Dir 4.4 A; Dir 4.5 A;
Dir 4.6 A; Dir 4.7 R; Dir 4.8 A; Dir 4.9 A; Dir 4.10 R; Dir 4.11 R; Dir 4.12 R; Dir 4.13 A;
Dir 4.14 R;
1.1 R; 1.2 A; 1.3 R; 1.4 R; 2.1 R; 2.2 R; 2.3 A; 2.4 A; 2.5 A; 2.6 A; 2.7 A; 3.1 R; 3.2 R;
4.1 R; 4.2 A; 5.1 R; 5.2 R; 5.3 R; 5.4 R; 5.5 R; 5.6 R; 5.7 R; 5.8 R; 5.9 A; 6.1 R; 6.2 R;
7.1 R; 7.2 R; 7.3 R; 7.4 R; 8.1 R; 8.2 R; 8.3 R; 8.4 R; 8.5 R; 8.6 R; 8.7 A; 8.8 R; 8.9 A;
8.10 R; 8.11 A; 8.12 R; 8.13 A; 8.14 R; 9.1 M; 9.2 R; 9.3 R; 9.4 R; 9.5 R; 10.1 R; 10.2 R;
10.3 R; 10.4 R; 10.5 A; 10.6 R; 10.7 R; 10.8 R; 11.1 R; 11.2 R; 11.3 R; 11.4 A; 11.5 A;
11.6 R; 11.7 R; 11.8 R; 11.9 R; 12.1 A; 12.2 R; 12.3 A; 12.4 A; 12.5 M; 13.1 R; 13.2 R;
13.3 A; 13.4 A; 13.5 R; 13.6 M; 14.1 R; 14.2 R; 14.3 R; 14.4 R; 15.1 A; 15.2 R; 15.3 R;
15.4 A; 15.5 A; 15.6 R; 15.7 R; 16.1 R; 16.2 R; 16.3 R; 16.4 R; 16.5 R; 16.6 R; 16.7 R;
17.1 R; 17.2 R; 17.3 M; 17.4 M; 17.5 A; 17.6 M; 17.7 R; 17.8 A; 18.1 R; 18.2 R; 18.3 R;
18.4 A; 18.5 A; 18.6 R; 18.7 R; 18.8 R; 19.1 M; 19.2 A; 20.1 A; 20.2 R; 20.3 R; 20.4 R;
20.5 A; 20.6 R; 20.7 R; 20.8 R; 20.9 R; 20.10 A; 20.11 R; 20.12 R; 20.13 R; 20.14 R;
21.1 R; 21.2 R; 21.3 R; 21.4 R; 21.5 R; 21.6 R; 21.7 R; 21.8 R; 21.9 R; 21.10 R; 21.11 R;
21.12 A; 21.13 M; 21.14 R; 21.15 R; 21.16 R; 21.17 M; 21.18 M; 21.19 M; 21.20 M; 21.21 R;
22.1 R; 22.2 M; 22.3 R; 22.4 M; 22.5 M; 22.6 M; 22.7 R; 22.8 R; 22.9 R; 22.10 R
"""
_LEVELS = {"M": "Mandatory", "R": "Required", "A": "Advisory"}


def _parse_table() -> dict[str, str]:
    entries = {}
    for item in _TABLE.replace("\n", " ").split(";"):
        *guideline, level = item.split()
        name = " ".join(guideline)
        entries[name if name.startswith("Dir") else f"Rule {name}"] = _LEVELS[level]
    return entries


CATEGORIES: dict[str, str] = _parse_table()
"""Every directive and rule of MISRA C:2012 (Amendment 2) -> its category."""

_CPPCHECK_TABLE = """
1.4 2.2 2.3 2.4 2.5 2.7 3.1 3.2 4.1 4.2 5.1 5.2 5.4 5.5 5.6 5.7 5.8 5.9 6.1 6.2 7.1 7.2 7.3
7.4 8.1 8.2 8.4 8.5 8.6 8.7 8.8 8.9 8.10 8.11 8.12 8.14 9.2 9.3 9.4 9.5 10.1 10.2 10.3 10.4
10.5 10.6 10.7 10.8 11.1 11.2 11.3 11.4 11.5 11.6 11.7 11.8 11.9 12.1 12.2 12.3 12.4 13.1
13.3 13.4 13.5 13.6 14.1 14.2 14.4 15.1 15.2 15.3 15.4 15.5 15.6 15.7 16.1 16.2 16.3 16.4
16.5 16.6 16.7 17.1 17.2 17.3 17.6 17.7 17.8 18.4 18.5 18.7 18.8 19.2 20.1 20.2 20.3 20.4
20.5 20.7 20.8 20.9 20.10 20.11 20.12 20.13 20.14 21.1 21.2 21.3 21.4 21.5 21.6 21.7 21.8
21.9 21.10 21.11 21.12 21.14 21.15 21.16 21.19 21.20 21.21 22.5 22.7 22.8 22.9 22.10
"""

CPPCHECK_RULES: frozenset[str] = frozenset(f"Rule {r}" for r in _CPPCHECK_TABLE.split())
"""Rules the MISRA addon of cppcheck 2.10 checks (its ``misra_<rule>`` functions)."""

CLANG_TIDY_CHECKS = ("bugprone-*", "cert-*", "clang-analyzer-*",
                     "readability-braces-around-statements")
"""The clang-tidy checks CI runs on the core (every finding must be documented)."""

EVIDENCE: dict[str, str] = {
    "Dir 1.1": "the implementation-defined behaviour relied upon is listed above",
    "Dir 2.1": "compiler: gcc and arm-none-eabi-gcc, -std=c99 -Wpedantic -Werror",
    "Dir 4.1": "run-time: RX validation, saturating encoders, FAULT on non-finite state; "
               "the a-priori bound on every state and estimate (report.json `bound`, L1 test)",
    "Dir 4.10": "test: every header of the core opens with an include guard "
                "(test_static_analysis)",
    "Dir 4.12": "no heap: no undefined symbol in the Cortex-M4 objects (L2 test)",
    "Rule 1.1": "compiler: -std=c99 -Wpedantic -Werror on gcc and arm-none-eabi-gcc",
    "Rule 5.1": "test: external identifiers of the Cortex-M4 objects distinct in 31 "
                "characters (test_static_analysis)",
    "Rule 15.6": "clang-tidy readability-braces-around-statements",
    "Rule 21.3": "test: no malloc, calloc, realloc or free in the objects (L2)",
    "Rule 21.6": "test: only <stdint.h>, <stddef.h>, <stdbool.h> included",
}
"""Guideline -> evidence other than (or besides) the cppcheck addon."""


@dataclass(frozen=True)
class Deviation:
    """One documented deviation (or tool false positive) and the findings it covers.

    Attributes
    ----------
    record : str
        Record identifier (``D1`` ..; ``F1`` .. for tool false positives).
    guideline : str
        ``Rule x.y``, ``Dir x.y`` or, for a clang-tidy check, its name.
    files : tuple of str
        File patterns it covers, ``{name}`` for the config name.
    line : str
        Regular expression the flagged source line must match.
    rationale : str
        Why the code is as it is.
    """

    record: str
    guideline: str
    files: tuple[str, ...]
    line: str
    rationale: str


DEVIATIONS: tuple[Deviation, ...] = (
    Deviation("D1", "Rule 2.5", ("{name}.h", "{name}_casadi.h"), r"^#define \w+",
              "Interface macros of the public headers (sample time, state and output "
              "dimensions) are for the integrator's code; the core itself need not use "
              "them."),
    Deviation("D2", "Dir 4.6", ("{name}_can.c", "{name}_can.h"), r"",
              "cantools' pack/unpack functions return `int` (its API, kept so that the "
              "codecs stay cantools' generator output); every other type of the core has "
              "its size and signedness in the name."),
    Deviation("D3", "bugprone-easily-swappable-parameters", ("{name}.c", "{name}_app.c"),
              r"^void \w+_(step|app_init)\(",
              "Fixed public API (`<name>_step(s, force, slider_pos, tip_deflection)`, "
              "`<name>_app_init(app, mode, slider_pos0, port)`): the parameters are named "
              "with their quantity and unit in the header and the docs; not a MISRA rule."),
    Deviation("F1", "Rule 12.3", ("{name}_casadi.c",), r"^\s*float a\d+(, a\d+)*;",
              "Tool false positive: cppcheck 2.10 reports the declarations of CasADi's "
              "temporaries with several declarators (`float a0, a1;`) as comma operators; "
              "the core has no comma operator."),
)
"""Every deviation record and tool false positive of the core."""

DISAPPLIED: dict[str, str] = {
    "Rule 15.5": "The length guard of cantools' pack/unpack functions returns early "
                 "(`return (-<NAME>_CAN_EINVAL);`); the rest of the core has a single exit "
                 "per function.",
}
"""Advisory guidelines not applied (MISRA Compliance:2020, section 5), with the reason."""

_IMPLEMENTATION_DEFINED = (
    "`float` is IEEE 754 binary32 with round-to-nearest; the finite test compares "
    "against the largest float (no -ffinite-math-only or -ffast-math).",
    "Conversion of a `uint32_t` above INT32_MAX to `int32_t` (cantools' sign extension in "
    "unpack) wraps modulo 2^32 (two's complement, as gcc and arm-none-eabi-gcc define it).",
    "`int` is at least 32 bits wide where cantools' `int` return values are used (host and "
    "Cortex-M4); shifts and constants of the core do not depend on it.",
)


def documented(guideline: str, file: str, line_text: str, name: str) -> Deviation | None:
    """The record that covers a finding (``disapplied`` for a disapplied guideline), or None
    (an undocumented finding).

    Parameters
    ----------
    guideline : str
        ``Rule x.y`` (cppcheck's ``misra-c2012-x.y``) or the clang-tidy check name.
    file : str
        File name of the finding (no folder).
    line_text : str
        The flagged source line.
    name : str
        Config name of the folder.
    """
    if guideline in DISAPPLIED:
        return Deviation("disapplied", guideline, ("*",), "", DISAPPLIED[guideline])
    for deviation in DEVIATIONS:
        if deviation.guideline != guideline:
            continue
        patterns = [p.format(name=name) for p in deviation.files]
        if any(fnmatch.fnmatch(file, p) for p in patterns) and re.search(deviation.line,
                                                                          line_text):
            return deviation
    return None


def _status(guideline: str) -> tuple[str, str]:
    records = [d.record for d in DEVIATIONS if d.guideline == guideline and d.record[0] == "D"]
    if guideline in DISAPPLIED:
        return "disapplied", DISAPPLIED[guideline]
    evidence = [EVIDENCE[guideline]] if guideline in EVIDENCE else []
    if guideline in CPPCHECK_RULES:
        evidence.insert(0, "cppcheck MISRA addon")
    if records:
        return "deviated", f"record {', '.join(records)}" + (
            f"; {'; '.join(evidence)}" if evidence else "")
    if evidence:
        return "compliant", "; ".join(evidence)
    return "not checked", "not checked by the tools used"


def misra_md(name: str) -> str:
    """``OUT/MISRA.md``: the guideline compliance summary of the core of ``name``."""
    core = ", ".join(f"`{name}{s}`" for s in (".c", "_casadi.c", "_can.c", "_app.c"))
    counts: dict[str, int] = {}
    rows = []
    for guideline, category in CATEGORIES.items():
        status, note = _status(guideline)
        counts[status] = counts.get(status, 0) + 1
        rows.append(f"| {guideline} | {category} | {status} | {note} |")
    summary = ", ".join(f"{counts.get(s, 0)} {s}" for s in
                        ("compliant", "deviated", "disapplied", "not checked"))
    records = "\n".join(f"| {d.record} | {d.guideline} | "
                        f"{', '.join('`' + f.format(name=name) + '`' for f in d.files)} | "
                        f"{d.rationale} |" for d in DEVIATIONS)
    disapplied = "\n".join(f"| {g} | {CATEGORIES[g]} | {why} |" for g, why in DISAPPLIED.items())
    defined = "\n".join(f"* {item}" for item in _IMPLEMENTATION_DEFINED)
    return f"""# MISRA C:2012 compliance of the `{name}` firmware core

Generated by tflm-codegen; the form follows MISRA Compliance:2020 (guideline compliance
summary, deviation records, disapplied guidelines). Scope: {core} and their headers with
`{name}_port.h`, as generated; the ports in `ports/` are not part of it. Guidelines of
MISRA C:2012 with Amendment 2; categories as published (not re-categorized); the rule texts
are MISRA's and are not reproduced.

Tools, run by CI on the generated folders of every example config (classic CAN and
CAN FD), failing on any finding without a record below:

* cppcheck 2.10 with its MISRA addon (`cppcheck --addon=misra --std=c99
  --platform=unix32 --enable=style,warning,portability,performance`);
* clang-tidy 14 (`{','.join(CLANG_TIDY_CHECKS)}`, `-std=c99`);
* gcc and arm-none-eabi-gcc with `-std=c99 -Wall -Wextra -Wpedantic -Wconversion
  -Wdouble-promotion -Wshadow -Wstrict-prototypes -Wmissing-prototypes -Wundef -Werror`;
* the project's tests: symbols, includes and stack of the Cortex-M4 objects, external
  identifiers distinct in 31 characters, the unlimited-operation bound (Directive 4.1).

Summary: {summary} of {len(CATEGORIES)} guidelines.

## Deviation records

| record | guideline | scope | rationale |
|---|---|---|---|
{records}

Records `F` are tool false positives: the guideline is met, the finding is suppressed with
the reason.

## Disapplied guidelines

| guideline | category | reason |
|---|---|---|
{disapplied}

## Implementation-defined behaviour relied upon (Directive 1.1)

{defined}

## Guideline compliance summary

| guideline | category | compliance | evidence |
|---|---|---|---|
{chr(10).join(rows)}
"""
