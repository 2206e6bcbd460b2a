"""A seeded mutation fuzzer over ``gains.yaml``: hostile configs get one line, never a trace.

Besides the mutants, :data:`FINDINGS` holds every config finding of the hostile audit
(issue 19) as a config: each is refused by ``check`` and ``generate`` alike, in one line
that names the key and what is allowed, with nothing written.

From the shipped example (its scenario shortened to keep a run cheap), :data:`MUTANTS`
mutants are drawn with :data:`SEED` (printed, so a failing run's output names it).
``TFLM_FUZZ_MUTANTS`` sets the count: 100 by default (23 s of CPU; the first 100 of the
former 300), ``TFLM_FUZZ_MUTANTS=300`` the former full run (71 s). ``TFLM_FUZZ_SEED`` sets
the seed, ``TFLM_FUZZ_SEED=random`` draws a new one per run to explore new mutants (random
seeds found three tracebacks, all mended and each now a case of ``test_cli_check.py``: a
slider started 1e305 m off, a Coulomb friction of 1e308 N, and this file's own scaling of
10**400; the default stays fixed so that a run of the suite does not depend on luck): one
to three edits each of the parsed document (a
hostile value for a key or a whole section, a key deleted, an unknown key, a number scaled
by 0.3..3 or by decades and negated, a list grown, shrunk or emptied) and, for some, of
its YAML text (a character inserted, deleted or a line doubled). Each mutant goes through
``check`` and ``generate`` as a user runs them (the CLI's ``main``, in this process for
speed), and

* neither raises (no traceback) and each exits 0 or 2;
* a refusal (2) prints exactly one ``error:`` line on stderr (besides ``warning:`` lines),
  and ``generate`` writes nothing;
* ``check`` and ``generate`` agree: what check accepts, generate writes (check 0 ⇒
  generate 0), and what check refuses, generate refuses.
"""

from __future__ import annotations

import math
import os
import random
from pathlib import Path
from typing import Any

import pytest
import yaml

from helpers.cli_runs import assert_one_line_refusal, run_quiet
from tflm_codegen.config.yaml_loader import load_yaml

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "paper_table1.yaml"
_SEED = os.environ.get("TFLM_FUZZ_SEED", "20261220")
SEED = random.SystemRandom().randrange(2**32) if _SEED == "random" else int(_SEED)
MUTANTS = int(os.environ.get("TFLM_FUZZ_MUTANTS", "100"))

HOSTILE: tuple[Any, ...] = (
    0, -1, 1, 0.0, -0.0, 1e-320, 1e308, -1e308, 3.5e38, math.nan, math.inf, -math.inf,
    10**400, 2**64, 0x7FF, 0x800, True, False, None, "", "abc", "a\nb: 1", "x" * 300,
    [], [1, 2], [[1]], {}, {"a": 1}, "0x7FF", "1e3", "stdint", "tflm_", "Tflm",
)
KEYS = ("bogus", "", "a\nb", "name", "x" * 200, "0", "observer ")
TEXT_CHARS = ":[]{}#&*!|>'\"%@`,-?\t\n "


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path and list index path in the document (the root excluded)."""
    found = []
    items = (node.items() if isinstance(node, dict)
             else enumerate(node) if isinstance(node, list) else ())
    for key, child in items:
        found.append((*prefix, key))
        found += _paths(child, (*prefix, key))
    return found


def _parent(doc: Any, path: tuple) -> Any:
    for key in path[:-1]:
        doc = doc[key]
    return doc


def _mutate(doc: Any, rng: random.Random) -> None:
    """One edit of the parsed document, in place."""
    path = rng.choice(_paths(doc))
    parent, key = _parent(doc, path), path[-1]
    value = parent[key]
    kind = rng.randrange(6)
    if kind == 0:
        parent[key] = rng.choice(HOSTILE)
    elif kind == 1:
        del parent[key]
    elif kind == 2:
        target = value if isinstance(value, dict) else parent
        if isinstance(target, dict):
            target[rng.choice(KEYS)] = rng.choice(HOSTILE)
    elif kind == 3 and isinstance(value, int | float) and not isinstance(value, bool):
        try:                            # OverflowError: an earlier edit put 10**400 here
            if rng.random() < 0.5:      # a plausible other arm or design: reaches the design
                parent[key] = type(value)(value * rng.uniform(0.3, 3.0))
            else:
                parent[key] = value * 10.0 ** rng.randint(-40, 40) * rng.choice((1, -1))
        except OverflowError:
            pass                        # the value stays: it is hostile already
    elif kind == 4 and isinstance(value, list):
        edit = rng.randrange(3)
        if edit == 0:
            value.append(value[-1] if value else 1.0)
        elif edit == 1 and value:
            value.pop(rng.randrange(len(value)))
        else:
            value.clear()
    else:
        parent[key] = rng.choice(HOSTILE)


def _mutate_text(text: str, rng: random.Random) -> str:
    at = rng.randrange(len(text))
    edit = rng.randrange(3)
    if edit == 0:
        return text[:at] + rng.choice(TEXT_CHARS) + text[at:]
    if edit == 1:
        return text[:at] + text[at + 1:]
    lines = text.splitlines(keepends=True)
    line = rng.randrange(len(lines))
    return "".join(lines[:line + 1] + lines[line:])


def _mutants(count: int, seed: int) -> list[str]:
    base = load_yaml(EXAMPLE)
    base["scenario"].update(duration=0.3, metrics_start=0.1)
    rng = random.Random(seed)
    texts = []
    for _ in range(count):
        doc = yaml.safe_load(yaml.safe_dump(base, sort_keys=False))
        for _ in range(rng.randint(1, 3)):
            if _paths(doc):
                _mutate(doc, rng)
        text = yaml.safe_dump(doc, sort_keys=False, allow_unicode=True, width=100)
        if rng.random() < 0.15:
            text = _mutate_text(text, rng)
        texts.append(text)
    return texts


def test_hostile_configs_get_one_line_and_check_agrees_with_generate(tmp_path: Path) -> None:
    statuses = []
    print(f"config fuzzer: seed {SEED}, {MUTANTS} mutants")   # shown when the test fails
    for i, text in enumerate(_mutants(MUTANTS, SEED)):
        config = tmp_path / f"m{i}.yaml"
        config.write_text(text)
        what = f"mutant {i} (seed {SEED}):\n{text}"
        checked, check_err = run_quiet(["check", str(config)])
        out = tmp_path / f"out{i}"
        generated, generate_err = run_quiet([str(config), "-o", str(out)])
        assert checked in (0, 2) and generated in (0, 2), what
        assert "Traceback" not in check_err + generate_err, what
        assert checked == generated, f"check {checked}, generate {generated}: {what}"
        if checked == 2:
            assert_one_line_refusal(check_err, what)
            assert_one_line_refusal(generate_err, what)
            assert not out.exists(), what
        else:
            assert (out / ".tflm-codegen-manifest").is_file(), what
        statuses.append(checked)
    # the mutants reach past the validation too: some designs are accepted, most refused
    assert 0.05 * MUTANTS <= statuses.count(0) <= 0.9 * MUTANTS, (statuses.count(0), SEED)


@pytest.mark.parametrize("seed", [1, 2])
def test_mutants_are_reproducible(seed: int) -> None:
    assert _mutants(20, seed) == _mutants(20, seed)
    assert _mutants(20, seed) != _mutants(20, seed + 10)


def _edited(path: str, value: Any) -> str:
    """The shortened example with ``path`` (dotted; created where missing) set to ``value``."""
    doc = load_yaml(EXAMPLE)
    doc["scenario"].update(duration=0.3, metrics_start=0.1)
    *parents, last = path.split(".")
    node = doc
    for key in parents:
        node = node.setdefault(key, {})
    node[last] = value
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True, width=100)


def _nested(depth: int) -> str:
    return _edited("scenario.noise", 0).replace("noise: 0", "noise: " + "[" * depth + "]" * depth)


FINDINGS: dict[str, str] = {
    # names that shadow a standard header, a port's header or a CMake target, or that break
    # CasADi's function names or MISRA's 31 significant characters
    **{f"name {n}": _edited("name", n) for n in (
        "stdint", "stddef", "stdbool", "string", "stdio", "time", "signal", "errno",
        "unistd", "all", "install", "clean", "help", "x_", "a__b",
        "vibration_observer", "vibration_observer_can_estimate")},
    "a point at the clamp": _edited("observer.points", [0.0, 0.4]),
    "an estimate id whose second frame passes 0x7FF": _edited("can.frames.estimate.id", 0x7FF),
    "an innovation bound past float32": _edited("can.fault.innovation_slider_position",
                                               3.5e38),
    "a 400-digit integer": _edited("plant.fe_elements", 10**400),
    "a stiffness the controller overflows": _edited("scenario.controller.stiffness", 4e8),
    "a process noise whose square overflows": _edited("observer.kalman.force", 2.5e296),
    "an unknown key with a newline": _edited("observer.a\nb", 1),
    "a tag that is no float": _edited("plant.length", 1.0).replace(
        "length: 1.0", "length: !!float abc"),
    "a list as a key": _edited("plant.length", 1.0).replace("length: 1.0", "? [1, 2]\n  : 1"),
    "nesting 2,000 deep": _nested(2000),
}
"""Every config finding of the hostile audit (issue 19), as a config."""


@pytest.mark.parametrize("name", sorted(FINDINGS))
def test_every_finding_of_the_audit_is_refused_in_one_line_by_both(tmp_path: Path,
                                                                  name: str) -> None:
    config = tmp_path / "finding.yaml"
    config.write_text(FINDINGS[name])
    checked, check_err = run_quiet(["check", str(config)])
    out = tmp_path / "out"
    generated, generate_err = run_quiet([str(config), "-o", str(out)])
    assert "Traceback" not in check_err + generate_err, name
    assert checked == generated == 2, (name, check_err, generate_err)
    assert_one_line_refusal(check_err, name)
    assert_one_line_refusal(generate_err, name)
    assert not out.exists(), name
    (line,) = [line for line in check_err.splitlines() if line.startswith("error:")]
    assert len(line) < 400, line            # a value of 400 digits is not echoed in full
