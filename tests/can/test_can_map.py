"""The CAN map: ``can:`` validation, the frame layout and the DBC (tflm_codegen.can.layout)."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import cantools
import pytest
from crccheck.crc import Crc8Autosar

from helpers.table1 import PLANT
from tflm_codegen.can.dbc import dbc_text, load_dbc
from tflm_codegen.can.layout import FD_LENGTHS, counter_signal, crc_signal, frame_layout
from tflm_codegen.config.document import load_config, parse_config
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"

MINIMAL = {
    "plant": dict(PLANT),
    "observer": {"sample_time": 0.001, "points": [0.4, 0.5],
                 "riccati": {"Q": [1.0, 1.0, 1.0, 1.0], "R": 1e-6}},
}


def _with_can(can: dict, points: list[float] | None = None) -> dict:
    raw = copy.deepcopy(MINIMAL)
    raw["can"] = can
    if points is not None:
        raw["observer"]["points"] = points
    return raw


def _database(raw: dict) -> cantools.database.can.Database:
    config = parse_config(raw)
    layout = frame_layout(config.can, config.observer.points, config.observer.sample_time)
    return load_dbc(dbc_text(layout, config.name, config.can.max_counter_delta))


@pytest.fixture(scope="module")
def dbc_file(tmp_path_factory) -> Path:
    out = generate(EXAMPLE, tmp_path_factory.mktemp("gen") / "tflm")
    return out / "tflm.dbc"


def test_cantools_loads_the_generated_dbc_file(dbc_file: Path) -> None:
    db = cantools.database.load_file(dbc_file, strict=True)
    assert [m.name for m in db.messages] == ["Command", "Sensor", "Estimate1", "Estimate2",
                                             "Status"]
    assert {n.name for n in db.nodes} == {"Plant", "Controller", "Observer"}
    for message in db.messages:
        assert message.length <= 8 and not message.is_fd and not message.is_extended_frame
        attributes = message.dbc.attributes
        assert 0 <= attributes["E2EDataID"].value <= 0xFFFF
        assert attributes["E2EProfile"].value == "PROFILE_02"
        # profile 2's DataIDList: 16 bytes, entry c = CRC-8/AUTOSAR(data ID lo, hi, c)
        data_id = attributes["E2EDataID"].value
        assert [int(b, 16) for b in attributes["E2EDataIDList"].value.split(",")] == [
            Crc8Autosar().calc(bytes((data_id & 0xFF, data_id >> 8, c))) for c in range(16)]
        crc = message.get_signal_by_name(crc_signal(message.name))
        counter = message.get_signal_by_name(counter_signal(message.name))
        assert (crc.start, crc.length, counter.start, counter.length) == (0, 8, 8, 4)
        assert message.senders and all(s.receivers for s in message.signals)
    sensor = db.get_message_by_name("Sensor")
    assert sensor.senders == ["Plant"] and sensor.cycle_time == 1       # ms, = sample_time
    assert sensor.dbc.attributes["GenMsgTimeoutTime"].value == 10
    assert sensor.dbc.attributes["E2EMaxDeltaCounter"].value == 4      # bridges 3 lost
    assert db.get_message_by_name("Status").cycle_time == 10
    assert db.dbc.attributes["BusType"].value == "CAN"
    # the DBC text names the cycle times the usual way
    assert 'BA_ "GenMsgCycleTime" BO_ 256 1;' in dbc_file.read_text()


def test_default_signals_cover_the_machine(dbc_file: Path) -> None:
    """Slider ±1 m at <= 2 µm, deflections ±60 mm at <= 2 µm, force ±300 N at <= 0.02 N."""
    db = cantools.database.load_file(dbc_file)
    wanted = {"SliderPosition": (1.0, 2e-6), "TipDeflection": (0.06, 2e-6),
              "Force": (300.0, 0.02), "EstSliderPosition": (1.0, 2e-6),
              "EstDeflection1": (0.06, 2e-6), "EstDeflection2": (0.06, 2e-6)}
    seen = set()
    for message in db.messages:
        for signal in message.signals:
            if signal.name not in wanted:
                continue
            seen.add(signal.name)
            extent, resolution = wanted[signal.name]
            assert signal.scale <= resolution and signal.unit in ("m", "N")
            assert signal.minimum <= -extent and signal.maximum >= extent
            raw_max = (1 << (signal.length - 1)) - 1            # signed two's complement
            assert signal.is_signed and raw_max * signal.scale >= extent
            # cantools round-trips the extremes within half a step
            values = {s.name: 0 for s in message.signals if not s.multiplexer_ids}
            for value in (-extent, extent):
                values[signal.name] = value
                decoded = message.decode(message.encode(values), decode_choices=False)
                assert abs(decoded[signal.name] - value) <= signal.scale / 2 + 1e-12
    assert seen == set(wanted)


def test_force_moves_to_its_own_frame_and_fd_packs_estimates_in_one() -> None:
    db = _database(_with_can({"frames": {"force": {"id": 0x101, "data_id": 0x222}}}))
    force = db.get_message_by_name("ForceCommand")
    assert force.frame_id == 0x101 and force.senders == ["Controller"]
    assert force.dbc.attributes["E2EDataID"].value == 0x222
    assert "Force" not in [s.name for s in db.get_message_by_name("Sensor").signals]
    fd = _database(_with_can({"fd": True}, points=[0.1 * i for i in range(1, 7)]))
    estimates = [m for m in fd.messages if m.name.startswith("Estimate")]
    assert len(estimates) == 1 and estimates[0].is_fd and estimates[0].length in FD_LENGTHS
    assert fd.dbc.attributes["BusType"].value == "CAN FD"
    classic = _database(_with_can({}, points=[0.1 * i for i in range(1, 7)]))
    ids = [m.frame_id for m in classic.messages if m.name.startswith("Estimate")]
    assert ids == [0x200, 0x201, 0x202]     # consecutive identifiers, 3 deflections per frame


def test_29_bit_identifiers_are_allowed() -> None:
    db = _database(_with_can({"frames": {"status": {"id": 0x18FF0300, "extended": True}}}))
    status = db.get_message_by_name("Status")
    assert status.is_extended_frame and status.frame_id == 0x18FF0300


def test_finer_resolution_that_does_not_fit_shared_frame_needs_own_force_frame() -> None:
    fine = {"signals": {"force": {"resolution": 0.001}}}
    with pytest.raises(ConfigError, match=r"^can\.frames\.force\.id: the force does not fit"):
        parse_config(_with_can(fine))
    db = _database(_with_can({**fine, "frames": {"force": {"id": 0x101}}}))
    assert db.get_message_by_name("ForceCommand").get_signal_by_name("Force").scale == 0.001


@pytest.mark.parametrize(("can", "message"), [
    ({"frames": {"status": {"id": 0x100}}},
     "can.frames.status.id: 0x100 (Status) is already the identifier of Sensor; a distinct"),
    ({"frames": {"command": {"id": 0x201}}},
     "can.frames.estimate.id: 0x201 (Estimate2) is already the identifier of Command"),
    ({"frames": {"status": {"data_id": 0x0101}}},
     "can.frames.status.data_id: 0x101 (Status) is already the E2E data ID of Sensor"),
    ({"frames": {"status": {"data_id": 0x2E00}}},       # 0x0101's DataIDList (test_e2e.py)
     "can.frames.status.data_id: 0x2E00 (Status) gives the same E2E DataIDList as 0x101 "
     "(Sensor); a data ID whose DataIDList (tflm_codegen.can.e2e.data_id_list) is that of no "
     "other frame is allowed"),
    ({"frames": {"sensor": {"id": 0x800}}},
     "can.frames.sensor.id: 0x800 does not fit an 11-bit identifier; 0..0x7FF is allowed"),
    ({"frames": {"sensor": {"id": 0x2000_0000, "extended": True}}},
     "can.frames.sensor.id: 536870912 is out of range; an integer 0..536870911"),
    ({"frames": {"force": {"data_id": 5}}},
     "can.frames.force.data_id: is given for a force sharing the sensor frame; omitting it"),
    ({"frames": {"sensor": {"colour": 1}}}, "can.frames.sensor.colour: unknown key"),
    ({"signals": {"force": {"resolution": 0.0001}, "slider_position": {"resolution": 1e-6}},
      "frames": {"force": {"id": 0x101}}}, None),
    ({"signals": {"slider_position": {"resolution": 1e-8}}},
     "can.signals.slider_position.resolution: 1e-08 needs 28 bits to cover [-1, 1]; a "
     "resolution >= 1.19209e-07 (at most 24 bits) is allowed"),
    ({"signals": {"tip_deflection": {"resolution": 0.5}}},
     "can.signals.tip_deflection.resolution: 0.5 is coarser than the range [-0.06, 0.06]"),
    ({"signals": {"force": {"resolution": 0}}},
     "can.signals.force.resolution: 0 is out of range; a number > 0 is allowed"),
    ({"signals": {"force": {"min": 10, "max": -10}}},
     "can.signals.force.max: -10 is not above min = 10; max > min is allowed"),
    ({"timeout_ms": 0}, "can.timeout_ms: 0 is out of range; an integer 1..60000 is allowed"),
    ({"max_counter_delta": 15}, "can.max_counter_delta: 15 is out of range; an integer 1..14"),
    ({"fd": "yes"}, "can.fd: is a string; true or false is allowed"),
    ({"fault": {"samples": 0}}, "can.fault.samples: 0 is out of range"),
    ({"baudrate": 500000}, "can.baudrate: unknown key; keys allowed here: fault, fd, frames"),
])
def test_bad_can_maps_are_config_errors(can: dict, message: str | None) -> None:
    if message is None:       # the same signals fit when the force has its own frame
        assert parse_config(_with_can(can)).can.frames["force"].id == 0x101
        return
    with pytest.raises(ConfigError) as info:
        parse_config(_with_can(can))
    text = str(info.value)
    assert text.startswith(message), text
    assert "\n" not in text and "; " in text


def test_timeout_shorter_than_a_sample_is_refused() -> None:
    raw = _with_can({"timeout_ms": 4})
    raw["observer"]["sample_time"] = 0.005
    with pytest.raises(ConfigError, match=r"^can\.timeout_ms: 4 ms is shorter than one sample"):
        parse_config(raw)


@pytest.mark.parametrize(("sample_time", "timeout_ms", "status_cycle_ms"), [
    (0.001, 10, 10), (0.1, 1000, 100), (0.02, 200, 20), (0.00025, 3, 10), (0.0001, 1, 10)])
def test_can_defaults_follow_the_sample_time(sample_time: float, timeout_ms: int,
                                             status_cycle_ms: int) -> None:
    """Without a can: section any valid sample time is accepted: timeout 10 samples, status
    every 10 ms but at least every sample (whole ms, rounded up)."""
    raw = copy.deepcopy(MINIMAL)
    raw["observer"]["sample_time"] = sample_time
    raw["scenario"] = {"duration": 1.0}
    can = parse_config(raw).can
    assert (can.timeout_ms, can.status_cycle_ms) == (timeout_ms, status_cycle_ms)


def test_bad_can_map_on_the_command_line_writes_nothing(tmp_path: Path) -> None:
    config = tmp_path / "bad.yaml"
    config.write_text(EXAMPLE.read_text() + "can:\n  frames:\n    status: {id: 0x200}\n")
    result = subprocess.run([sys.executable, "-m", "tflm_codegen.cli", str(config), "-o",
                             str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and not (tmp_path / "out").exists()
    assert result.stderr == ("error: can.frames.status.id: 0x200 (Status) is already the "
                             "identifier of Estimate1; a distinct identifier for every frame "
                             "is allowed\n")


def test_can_section_changes_the_config_hash() -> None:
    base = parse_config(copy.deepcopy(MINIMAL))
    assert parse_config(_with_can({})).config_hash == base.config_hash
    assert parse_config(_with_can({"timeout_ms": 20})).config_hash != base.config_hash
    assert load_config(EXAMPLE).can == base.can
