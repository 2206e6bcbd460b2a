"""docs/configuration.md lists every key of the schema and every key the reader accepts.

The schema (:mod:`tflm_codegen.schema`) is walked from the config dataclasses:
every key path it has must be a row of the key table, with the unit of its setting in that
row and its default in the row's default column (:func:`_default_gaps`); the walk refuses a
field declared without a setting. The reader takes its keys from the schema, so the
reader's keys are the schema's.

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
from dataclasses import MISSING, dataclass
from pathlib import Path
from typing import Any

import pytest

from tflm_codegen.can.layout import frame_layout
from tflm_codegen.can.settings import SEPARATE_FORCE_DATA_ID, CanConfig, default_signals
from tflm_codegen.config import section as section_module
from tflm_codegen.config.document import Config, parse_config
from tflm_codegen.config.yaml_loader import load_yaml
from tflm_codegen.schema import Setting, keys, setting, walk

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs" / "configuration.md"
CAN_DOCS = ROOT / "docs" / "can.md"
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
    MPGA's ranges, the paper's example with an explicit K_e, and the kalman example with
    the tip-sensor bias state and offset."""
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
    biased = load_yaml(ROOT / "examples" / "paper_table1.yaml")
    biased["model"]["tip_bias"] = True
    for weights in (biased["observer"]["kalman"], biased["observer"]["schedule"]["slow"]):
        weights["tip_bias_drift"] = 1e-3
    biased["scenario"]["noise"]["tip_offset"] = 2e-4
    return [table1, *documents, paper, explicit, biased]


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


_REQUIRED, _DESCRIBED = object(), object()
"""What a default column says besides a value: ``required``, or words (``see below``,
``zeros``, ``[plant's]``, ``the scenario's``: a default the reader computes)."""
SIGNAL_UNITS = {"m": 1.0, "µm": 1e-6, "N": 1.0, "m/s": 1.0, "mm/s": 1e-3}
"""The units the docs write the signals' default ranges and resolutions in, in SI."""


def _stated_default(row: str) -> Any:
    """The default the default column of ``row`` states, read from its start (a conditional
    default, ``X with ..., else Y``, from its ``else`` value): ``required``
    (:data:`_REQUIRED`), ``—`` (None: the key is absent), a `` `string` ``, true or false,
    a number (``168e6``) or a list of numbers (``[0.7, 0.9]``, a tuple of floats);
    anything else :data:`_DESCRIBED`."""
    cell = row.split(" | ")[1].rpartition(", else ")[2].strip()
    if cell.startswith("`"):
        return cell[1:].partition("`")[0]
    if cell.startswith("["):
        try:
            return tuple(float(v) for v in cell[1:].partition("]")[0].split(","))
        except ValueError:
            return _DESCRIBED
    word = re.split(r"[\s,;]", cell, maxsplit=1)[0]
    words = {"required": _REQUIRED, "—": None, "true": True, "false": False}
    if word in words:
        return words[word]
    try:
        return float(word)
    except ValueError:
        return _DESCRIBED


def _states(stated: Any, default: Any) -> bool:
    """``stated`` (:func:`_stated_default`) is the schema's ``default`` (a number whatever
    its spelling, a boolean only as true or false)."""
    if default is None or isinstance(default, bool):
        return stated is default
    if isinstance(default, str):
        return stated == default
    if isinstance(default, int | float):
        return isinstance(stated, float) and stated == default
    return isinstance(stated, tuple) and stated == tuple(float(v) for v in default)


def _row_name(path: str, rows: dict[str, str]) -> str | None:
    """The name of the row of ``path``: its own, or the one whose placeholders match it
    (``can.frames.<frame>.id`` of ``can.frames.sensor.id``)."""
    if path in rows:
        return path
    for name in rows:
        if "<" in name and re.fullmatch(re.sub(r"<[a-z]+>", "[a-z_]+", re.escape(name)), path):
            return name
    return None


def _default_gaps(owner: type, rows: dict[str, str]) -> list[str]:
    """The rows of ``rows`` whose default column does not state the default of ``owner``'s
    schema: a key with a default must show it, one whose default is None (absent) ``—``;
    a row of keys with different defaults (a placeholder row: ``can.frames.<frame>.id``)
    must say in words where they are. A key without a default in the schema (required, or
    computed by its reader) may say anything; a section's default is its keys'."""
    defaults: dict[str, list[Any]] = {}
    for key in walk(owner):
        name = _row_name(_normalized(key.path), rows)
        if name is not None and key.default is not MISSING and (
                key.default is None or isinstance(key.default, bool | int | float | str | tuple)):
            defaults.setdefault(name, []).append(key.default)
    gaps = []
    for name, found in defaults.items():
        stated = _stated_default(rows[name])
        cell = rows[name].split(" | ")[1]
        distinct = list(dict.fromkeys(found))
        if len(distinct) > 1:
            if stated is not _DESCRIBED:
                gaps.append(f"{name}: says {cell!r} for keys whose defaults differ: {distinct}")
        elif not _states(stated, distinct[0]):
            gaps.append(f"{name}: says {cell!r}, the schema's default is {distinct[0]!r}")
    return gaps


def _signal_defaults(row: str) -> dict[str, tuple[float, float, float]]:
    """The default range and resolution of each signal as the row of
    ``can.signals.<signal>.resolution`` spells it (`` `force` ±300 N at 0.01 N``), in SI."""
    found = {}
    for name, span, unit, step, step_unit in re.findall(
            r"`(\w+)`(?: \([^)]*\))? ±([\d.]+) (\S+) at ([\d.]+) (\S+?)(?=[,\s]|$)", row):
        half = float(span) * SIGNAL_UNITS[unit]
        found[name] = (-half, half, float(step) * SIGNAL_UNITS[step_unit])
    return found


def _frame_table() -> dict[str, tuple[str, str]]:
    """Frame name -> its id and data ID cells in the frame table of docs/can.md (its
    section ``## Frames``), where the rows of ``can.frames.<frame>.id`` and ``.data_id``
    send their defaults."""
    text = CAN_DOCS.read_text(encoding="utf-8").split("\n## Frames\n")[1].split("\n## ")[0]
    return {m[1]: (m[2], m[3]) for m in re.finditer(r"^\| `(\w+)`[^|]* \| (\S+) \| (\S+) \|",
                                                   text, re.MULTILINE)}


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


def test_every_schema_default_is_in_the_key_table() -> None:
    gaps = _default_gaps(Config, _rows())
    assert not gaps, f"{DOCS.name} does not state the schema's defaults: {gaps}"


def test_the_key_table_states_the_default_of_every_signal() -> None:
    """The defaults of ``can.signals`` differ per signal: the resolution row spells them."""
    stated = _signal_defaults(_rows()["can.signals.<signal>.resolution"])
    expected = {name: (d.minimum, d.maximum, d.resolution)
                for name, d in default_signals().items()}
    assert stated.keys() == expected.keys()
    for name, values in expected.items():
        assert stated[name] == pytest.approx(values, rel=1e-12), name


def test_the_frame_table_states_the_default_identifiers_and_data_ids() -> None:
    """The defaults of ``can.frames`` differ per frame: docs/can.md's frame table states
    them (two points: Estimate1 and Estimate2; a force frame of its own has no default
    identifier, its data ID :data:`SEPARATE_FORCE_DATA_ID`)."""
    assert "can.md#frames" in _rows()["can.frames.<frame>.id"]
    expected = {f.name: (f"0x{f.frame_id:03X}", f"0x{f.data_id:04X}")
                for f in frame_layout(CanConfig(), (0.4, 0.5), 1e-3)}
    expected["ForceCommand"] = ("—", f"0x{SEPARATE_FORCE_DATA_ID:04X}")
    assert _frame_table() == expected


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


@dataclass(frozen=True)
class _Defaults:
    """A section whose defaults the docs (those of ``pil:``) do not state."""

    cpu_hz: float = setting("number", "clock", "Hz", default=100e6)
    load_warning: float | None = setting("number", "share", default=None)


@dataclass(frozen=True)
class _Named:
    """A named field whose entries' defaults differ, documented by one placeholder row."""

    frames: dict = setting("named", "frames", default_factory=lambda: {
        "a": _Defaults(), "b": _Defaults(cpu_hz=50e6)}, choices=("a", "b"), of=(_Defaults,))


def test_the_default_check_finds_a_wrong_default() -> None:
    rows = {name.removeprefix("pil."): row for name, row in _rows().items()}
    assert _default_gaps(_Defaults, rows) == [
        "cpu_hz: says '168e6', the schema's default is 100000000.0",
        "load_warning: says '0.5', the schema's default is None"]
    placeholder = {"frames.<f>.cpu_hz": "| `frames.<f>.cpu_hz` | 100e6 | clock, Hz |",
                   "frames.<f>.load_warning": "| `frames.<f>.load_warning` | — | share |"}
    assert _default_gaps(_Named, placeholder) == [
        "frames.<f>.cpu_hz: says '100e6' for keys whose defaults differ: "
        "[100000000.0, 50000000.0]"]
    assert [_stated_default(f"| `k` | {cell} | m |") for cell in (
        "required (`scan`)", "— (a trapezoid)", "`kalman` with `observer.kalman`, else `K_p`",
        "10, at least one sample", "[0.7, 0.9]", "false", "[plant's]", "see below")] == [
        _REQUIRED, None, "K_p", 10.0, (0.7, 0.9), False, _DESCRIBED, _DESCRIBED]
    assert not _states(0.0, False) and not _states(False, 0) and _states(400.0, 400)
    assert _signal_defaults("`force` ±300 N at 0.01 N, `v` (the speed) ±5 m/s at 0.2 mm/s |") \
        == {"force": (-300.0, 300.0, 0.01), "v": (-5.0, 5.0, 0.0002)}


def test_a_field_without_a_setting_is_refused() -> None:
    with pytest.raises(TypeError, match=r"_Bare\.plain: declared without a setting"):
        list(walk(_Bare))
    with pytest.raises(TypeError, match=r"_Bare\.plain: declared without a setting"):
        keys(_Bare)
    assert isinstance(next(walk(_Bare))[1], Setting)
