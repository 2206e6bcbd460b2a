"""docs/configuration.md lists every key of the schema and every key the reader accepts.

The schema (:mod:`tflm_codegen.schema`) is walked from the config dataclasses:
every key path it has must be a row of the key table, with the unit of its setting in that
row; the walk refuses a field declared without a setting. The reader takes its keys from
the schema, so the reader's keys are the schema's.

The keys of the reader are not copied here from it: every :class:`Section` the reader builds
while it parses configs that reach each part of it (both routes, every kind of motion,
the scenario set, the CAN map) records its key path and its allowed keys. Each of them
must be named in the first column of the key table of docs/configuration.md, either in
full (``scenario.move.jerk``), by the shorthand of its row (``scenario.move.velocity``,
``.acceleration``), by a placeholder (``can.frames.<frame>.id``), or as a section whose
own keys are listed (``observer.riccati`` by ``observer.riccati.Q``). Two sections take
the keys of another one, as the docs say: each ``tuning.scenarios.moves`` entry those of
``scenario.move`` and ``scenario.truth`` those of ``plant``.
"""

from __future__ import annotations

import re
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from tflm_codegen.config import section as section_module
from tflm_codegen.config.document import Config, parse_config
from tflm_codegen.config.yaml_loader import load_yaml
from tflm_codegen.schema import Setting, keys, setting, walk

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs" / "configuration.md"
SAME_KEYS_AS = ((re.compile(r"^tuning\.scenarios\.moves\[\d*\]"), "scenario.move"),
                (re.compile(r"^scenario\.truth(?=\.|$)"), "plant"))
"""Sections documented as taking the keys of another one."""
UNICODE_POWERS = str.maketrans({"²": "^2", "³": "^3", "⁴": "^4"})
"""The docs write m²; the schema's units, as the error messages, m^2."""


def _normalized(path: str) -> str:
    for pattern, same in SAME_KEYS_AS:
        path = pattern.sub(same, path)
    return path


def _configs() -> list[dict]:
    """Documents that reach every section of the reader: the kalman example with each
    kind of motion (as the scenario and in the scenario set) and a different truth arm,
    the paper's example (riccati, K_p) with CAN FD, every CAN frame and signal set and the
    MPGA's ranges, and the paper's example with an explicit K_e."""
    table1 = load_yaml(ROOT / "examples" / "paper_table1.yaml")
    moves = [{"kind": "point_to_point", "distance": 0.2, "velocity": 0.5, "acceleration": 5.0,
              "jerk": 500.0, "legs": 2, "dwell": 0.01},
             {"kind": "scan", "amplitude": 1e-3, "start_frequency": 1.0, "end_frequency": 20.0},
             {"kind": "tap", "impulse": 0.005, "time": 0.1, "width": 0.002}]
    documents = []
    for move in moves:
        doc = load_yaml(ROOT / "examples" / "paper_table1.yaml")
        doc["scenario"] |= {"move": move, "truth": {"payload_mass": 0.2}}
        doc["tuning"]["scenarios"]["moves"] = [move]
        doc["tuning"]["bounds"] = {"lower": [1e-5, 1e-6, 1e-4, 1e-2],
                                   "upper": [1e-1, 1e-2, 1e1, 1e2]}
        documents.append(doc)
    paper = load_yaml(ROOT / "examples" / "paper_section4.yaml")
    paper["can"] = {"fd": True, "timeout_ms": 10, "max_counter_delta": 4,
                    "status_cycle_ms": 10,
                    "frames": {role: {"id": 0x200 + i, "extended": False, "data_id": 0x40 + i}
                               for i, role in enumerate(
                                   ("sensor", "force", "command", "estimate", "status"))},
                    "fault": {"samples": 100}}
    paper["pil"] = {"cpu_hz": 168e6}
    paper["tuning"] = {"crossover_range": [0.6, 0.9], "mutation_range": [0.01, 0.1]}
    explicit = load_yaml(ROOT / "examples" / "paper_section4.yaml")
    del explicit["observer"]["riccati"]
    explicit["observer"]["K_e"] = [100.0, 0.0, 5000.0, 0.0]
    return [table1, *documents, paper, explicit]


@pytest.fixture(scope="module")
def accepted() -> set[str]:
    """Every key path the reader allows in the configs of :func:`_configs`."""
    found: set[str] = set()
    original = section_module.Section.__init__

    def recording(self: section_module.Section, raw: object, prefix: str,
                  allowed: Collection[str], *schema: Any, **entries: Any) -> None:
        found.update(f"{prefix}.{key}" if prefix else key for key in allowed)
        original(self, raw, prefix, allowed, *schema, **entries)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(section_module.Section, "__init__", recording)
        for document in _configs():
            parse_config(document)
    return {_normalized(path) for path in found}


@pytest.fixture(scope="module")
def read() -> set[str]:
    """Every key path whose value the reader reads (a value, with its default when the key
    is not given, or a mapping or list its section's code reads) in the configs of
    :func:`_configs`."""
    found: set[str] = set()
    Section = section_module.Section
    original_read, original_require = Section.read, Section.require

    def reading(self: section_module.Section, s: Setting, key: str, *rest: Any) -> Any:
        found.add(self.path(key))
        return original_read(self, s, key, *rest)

    def requiring(self: section_module.Section, key: str) -> Any:
        found.add(self.path(key))
        return original_require(self, key)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Section, "read", reading)
        patch.setattr(Section, "require", requiring)
        for document in _configs():
            parse_config(document)
    return {_normalized(path) for path in found}


def _rows() -> dict[str, str]:
    """Each key name of the first column of the key table (shorthand rows expanded) with
    the text of its row."""
    text = DOCS.read_text(encoding="utf-8")
    rows: dict[str, str] = {}
    for line in text.splitlines():
        if not line.startswith("| `"):
            continue
        first_cell = line.split(" | ")[0]
        parent = ""
        for name in re.findall(r"`([^`]+)`", first_cell):
            if name.startswith("."):
                rows[parent + name] = line
            else:
                rows[name] = line
                parent = name.rpartition(".")[0]
    return rows


def _documented() -> set[str]:
    """The key names of the first column of the key table (shorthand rows expanded)."""
    return set(_rows())


def _schema_gaps(owner: type, rows: dict[str, str]) -> list[str]:
    """The key paths of ``owner``'s schema that no row of ``rows`` documents, or whose
    row lacks the unit of their setting."""
    documented = set(rows)
    gaps = []
    for path, s, _ in walk(owner):
        path = _normalized(path)
        if not _is_documented(path, documented):
            gaps.append(f"{path}: no row")
        elif s.unit and path in rows and not _has_unit(rows[path], s.unit):
            gaps.append(f"{path}: its row lacks the unit {s.unit}")
        elif s.unit and path not in rows:
            gaps.append(f"{path}: has a unit ({s.unit}) but no row of its own")
    return gaps


def _has_unit(row: str, unit: str) -> bool:
    """``unit`` is a word of ``row`` (``m`` is not a part of ``m/s`` or ``mm``)."""
    return re.search(rf"(?<![\w/^·]){re.escape(unit)}(?![\w/^])",
                     row.translate(UNICODE_POWERS)) is not None


def _ancestors(name: str) -> list[str]:
    """``a.b.c`` and its sections ``a.b``, ``a``."""
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(len(parts), 0, -1)]


def _is_documented(path: str, documented: set[str]) -> bool:
    """``path`` is named, matches a name with placeholders, or is a section of named keys."""
    placeholders = {ancestor for name in documented if "<" in name
                    for ancestor in _ancestors(name)}
    patterns = [re.compile(re.sub(r"<[a-z]+>", "[a-z_]+", re.escape(name)))
                for name in placeholders]
    return path in documented or any(p.fullmatch(path) for p in patterns) or any(
        name.startswith(path + ".") for name in documented)


def test_the_configs_reach_every_part_of_the_reader(accepted: set[str]) -> None:
    for reached in ("observer.riccati.Q", "observer.kalman.force_drift", "scenario.move.jerk",
                    "scenario.move.amplitude", "scenario.move.impulse", "plant.fe_elements",
                    "can.frames.status.data_id", "can.signals.deflection.resolution",
                    "tuning.bounds.lower", "pil.cpu_hz"):
        assert reached in accepted


def test_the_reader_reads_every_value_of_the_schema(read: set[str]) -> None:
    """A key of the schema that no reader reads would be allowed and silently ignored."""
    values = {_normalized(path) for path, s, _ in walk(Config)
              if s.kind not in ("section", "sections", "inline", "named")}
    assert values - read == set()
    assert "scenario.controller.stiffness" in read and "scenario.move.kind" in read
    assert "observer.K_e" in read and "tuning.populations" in read


def test_every_accepted_key_is_in_the_key_table(accepted: set[str]) -> None:
    documented = _documented()
    missing = sorted(path for path in accepted if not _is_documented(path, documented))
    assert not missing, f"keys the reader accepts but {DOCS.name} does not list: {missing}"


def test_the_check_finds_an_undocumented_key() -> None:
    documented = _documented()
    assert _is_documented("can.frames.sensor.id", documented)
    assert _is_documented("scenario.move.acceleration", documented)
    assert not _is_documented("scenario.move.no_such_key", documented)
    assert not _is_documented("can.frames.sensor.no_such_key", documented)


def test_every_schema_key_is_in_the_key_table_with_its_unit() -> None:
    gaps = _schema_gaps(Config, _rows())
    assert not gaps, f"{DOCS.name} does not document the schema's {gaps}"


def test_the_reader_allows_exactly_the_keys_of_the_schema(accepted: set[str]) -> None:
    schema = {_normalized(key.path) for key in walk(Config)}
    assert accepted == schema
    assert "can.frames.estimate.data_id" in schema and "can.signals.force.max" in schema


@dataclass(frozen=True)
class _Extra:
    """A section with a key the docs do not have and a known key without its unit."""

    cpu_hz: float = setting("number", "clock", "s", default=1.0)
    no_such_key: float = setting("number", "not in the docs", "m", default=1.0)


@dataclass(frozen=True)
class _Bare:
    """A section with a field declared without a setting."""

    known: int = setting("integer", "a count", default=1, minimum=0, maximum=9)
    plain: int = 0


def test_the_schema_check_finds_an_undocumented_key_and_a_missing_unit() -> None:
    rows = {name.removeprefix("pil."): row for name, row in _rows().items()}
    assert _schema_gaps(_Extra, rows) == ["cpu_hz: its row lacks the unit s",
                                          "no_such_key: no row"]
    assert _has_unit("| `a` | 1 | n, kg/m³ (> 0) |", "kg/m^3")
    assert not _has_unit("| `a` | 1 | speed, m/s |", "m")


def test_a_field_without_a_setting_is_refused() -> None:
    with pytest.raises(TypeError, match=r"_Bare\.plain: declared without a setting"):
        list(walk(_Bare))
    with pytest.raises(TypeError, match=r"_Bare\.plain: declared without a setting"):
        keys(_Bare)
    assert isinstance(next(walk(_Bare))[1], Setting)
