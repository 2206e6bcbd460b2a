"""docs/configuration.md lists every key that the config reader accepts.

The keys are not copied here from the reader: every :class:`Section` the reader builds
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
from pathlib import Path

import pytest

from tflm_codegen.config import section as section_module
from tflm_codegen.config.document import parse_config
from tflm_codegen.config.yaml_loader import load_yaml

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs" / "configuration.md"
SAME_KEYS_AS = ((re.compile(r"^tuning\.scenarios\.moves\[\d+\]"), "scenario.move"),
                (re.compile(r"^scenario\.truth(?=\.|$)"), "plant"))
"""Sections documented as taking the keys of another one."""


def _configs() -> list[dict]:
    """Documents that reach every section of the reader: the kalman example with each
    kind of motion (as the scenario and in the scenario set) and a different truth arm,
    the paper's example (riccati, K_p) with CAN FD and every CAN frame and signal set."""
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
    return [table1, *documents, paper]


@pytest.fixture(scope="module")
def accepted() -> set[str]:
    """Every key path the reader allows in the configs of :func:`_configs`."""
    found: set[str] = set()
    original = section_module.Section.__init__

    def recording(self: section_module.Section, raw: object, prefix: str,
                  allowed: set[str]) -> None:
        found.update(f"{prefix}.{key}" if prefix else key for key in allowed)
        original(self, raw, prefix, allowed)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(section_module.Section, "__init__", recording)
        for document in _configs():
            parse_config(document)
    normalized = set()
    for path in found:
        for pattern, same in SAME_KEYS_AS:
            path = pattern.sub(same, path)
        normalized.add(path)
    return normalized


def _documented() -> set[str]:
    """The key names of the first column of the key table (shorthand rows expanded)."""
    text = DOCS.read_text(encoding="utf-8")
    names: set[str] = set()
    for line in text.splitlines():
        if not line.startswith("| `"):
            continue
        first_cell = line.split(" | ")[0]
        parent = ""
        for name in re.findall(r"`([^`]+)`", first_cell):
            if name.startswith("."):
                names.add(parent + name)
            else:
                names.add(name)
                parent = name.rpartition(".")[0]
    return names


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
