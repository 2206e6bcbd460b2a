"""Bus log files (:mod:`tflm_codegen.firmware_sim.hil.bus_log`, ``modes.LOG_SUFFIXES``).

Every format python-can writes and reads back is written by :func:`log_writer` and read by
:func:`read_frames` with the same frames; ``.log`` is candump ``-L`` exactly as can-utils
writes it; timestamps never step backwards in a written log; a channel filter keeps one bus
of a log of several; Status frames of another config are refused. ``.mf4`` needs asammdf:
where it is installed the format round-trips, where not, reading or writing it is refused
with one line naming the package (.ci/run runs this file both ways).
"""

from __future__ import annotations

import gzip
import re
from pathlib import Path

import can
import pytest
from can.io.logger import MESSAGE_WRITERS
from can.io.player import MESSAGE_READERS

from tflm_codegen.config.document import load_config
from tflm_codegen.firmware_sim.hil.bus_log import (
    BusLogError,
    CandumpWriter,
    check_config_hash,
    log_writer,
    read_frames,
)
from tflm_codegen.firmware_sim.hil.modes import (
    COMPRESSIBLE_LOG_SUFFIXES,
    LOG_SUFFIXES,
    log_suffix_ok,
    missing_log_package,
)
from tflm_codegen.firmware_sim.hil.sensor_log import config_codec

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
MF4_READY = missing_log_package("bus.mf4") is None


def _frames(channel: str = "vcan0") -> list[can.Message]:
    """Classic, extended and FD frames with distinct payloads, 1 ms apart."""
    frames = []
    for i in range(30):
        frames.append(can.Message(timestamp=1700000000.0 + 1e-3 * i, channel=channel,
                                  arbitration_id=0x100 + i % 3, is_extended_id=False,
                                  data=bytes([i, 0xA5, 7 * i % 256])))
    frames.append(can.Message(timestamp=1700000000.5, channel=channel, is_extended_id=True,
                              arbitration_id=0x1ABCDE01, data=b"\x01\x02"))
    return frames


def _key(msg: can.Message) -> tuple:
    return (round(msg.timestamp, 6), msg.arbitration_id, msg.is_extended_id, bytes(msg.data))


def test_the_formats_are_those_python_can_both_writes_and_reads() -> None:
    assert set(LOG_SUFFIXES) == set(MESSAGE_WRITERS) & set(MESSAGE_READERS)
    assert all(log_suffix_ok(f"bus{s}") for s in LOG_SUFFIXES)
    assert all(log_suffix_ok(f"bus{s}.gz") for s in COMPRESSIBLE_LOG_SUFFIXES)
    for name in ("bus.txt", "bus.blf.gz", "bus.db.gz", "bus.gz", "bus", "dir/bus.log",
                 "../bus.log"):
        assert not log_suffix_ok(name), name


@pytest.mark.parametrize("name", [
    *(f"bus{s}" for s in LOG_SUFFIXES if s != ".mf4"),
    *(f"bus{s}.gz" for s in COMPRESSIBLE_LOG_SUFFIXES),
    *(["bus.mf4"] if MF4_READY else [])])
def test_every_format_round_trips(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    writer = log_writer(path)
    for msg in _frames():
        writer.on_message_received(msg)
    writer.stop()
    back = read_frames(path)
    frames = _frames()
    if name.startswith("bus.asc"):                 # ASC stores times from its start
        offset = frames[0].timestamp - back[0].timestamp
        back = [can.Message(timestamp=m.timestamp + offset, arbitration_id=m.arbitration_id,
                            is_extended_id=m.is_extended_id, data=m.data) for m in back]
    assert [_key(m) for m in back] == [_key(m) for m in frames]


def test_without_asammdf_an_mf4_log_is_one_line(tmp_path: Path) -> None:
    """Holds where asammdf is installed too: the refusal is then shown not to happen."""
    path = tmp_path / "bus.mf4"
    if MF4_READY:
        writer = log_writer(path)
        writer.on_message_received(_frames()[0])
        writer.stop()
        assert len(read_frames(path)) == 1
        return
    path.write_bytes(b"MDF     4.10")
    with pytest.raises(BusLogError) as caught:
        read_frames(path)
    assert str(caught.value) == (
        f"{path}: reading a .mf4 log needs the optional package asammdf, which is not "
        "installed (pip install asammdf); another format (.log, .asc, .blf, .csv, .trc, "
        ".db) is allowed")


def test_candump_lines_are_can_utils_own(tmp_path: Path) -> None:
    """As can-utils' candump -L (lib.c sprint_canframe): no direction mark, 3 or 8 hex
    digits of id, ``##<flags>`` for CAN FD, ``R`` for a remote frame; gzip when asked."""
    frames = [can.Message(timestamp=12.5, channel="vcan0", arbitration_id=0x7F,
                          is_extended_id=False, data=b"\x00\xff", is_rx=False),
              can.Message(timestamp=12.75, channel="vcan1", arbitration_id=0x1F,
                          is_extended_id=True, data=b""),
              can.Message(timestamp=13.0, channel=2, arbitration_id=0x123,
                          is_extended_id=False, is_fd=True, bitrate_switch=True,
                          data=bytes(range(12))),
              can.Message(timestamp=13.25, channel="vcan0", arbitration_id=0x10,
                          is_extended_id=False, is_remote_frame=True, dlc=2),
              can.Message(timestamp=13.5, channel="vcan0", is_error_frame=True)]
    expected = ("(12.500000) vcan0 07F#00FF\n(12.750000) vcan1 0000001F#\n"
                "(13.000000) can2 123##1000102030405060708090A0B\n"
                "(13.250000) vcan0 010#R\n")
    for path in (tmp_path / "bus.log", tmp_path / "bus.log.gz"):
        writer = log_writer(path)
        for msg in frames:
            writer.on_message_received(msg)
        writer.stop()
        text = (gzip.decompress(path.read_bytes()) if path.suffix == ".gz"
                else path.read_bytes()).decode()
        assert text == expected
        assert [_key(m) for m in can.LogReader(path)] == [_key(m) for m in frames[:-1]]
    assert issubclass(CandumpWriter, can.io.generic.TextIOMessageWriter)


@pytest.mark.parametrize("name", ["bus.log", "bus.asc", "bus.blf"])
def test_written_timestamps_never_step_backwards(tmp_path: Path, name: str) -> None:
    """A frame stamped before the one written last (another node's clock) is written at
    that time, so every reader sees the log in order."""
    frames = _frames()
    frames[10].timestamp = frames[9].timestamp - 0.2
    path = tmp_path / name
    writer = log_writer(path)
    for msg in frames:
        writer.on_message_received(msg)
    writer.stop()
    stamps = [m.timestamp for m in read_frames(path)]
    assert stamps == sorted(stamps) and len(stamps) == len(frames)
    assert stamps[10] == pytest.approx(stamps[9])
    assert frames[10].timestamp == pytest.approx(frames[9].timestamp - 0.2)  # not altered


def test_a_channel_filter_keeps_one_bus(tmp_path: Path) -> None:
    path = tmp_path / "two.log"
    writer = log_writer(path)
    for a, b in zip(_frames("vcan0"), _frames("vcan1"), strict=True):
        writer.on_message_received(a)
        writer.on_message_received(b)
    writer.stop()
    assert len(read_frames(path)) == 2 * len(_frames())
    kept = read_frames(path, "vcan1")
    assert {m.channel for m in kept} == {"vcan1"} and len(kept) == len(_frames())
    with pytest.raises(BusLogError, match=re.escape(
            f"{path}: holds no frame on channel 'can0'; its channels (vcan0, vcan1) are "
            "allowed")):
        read_frames(path, "can0")


def _status(codec, config_hash: int, counter: int = 0) -> can.Message:
    values = {"State": 1, "Page": 0, "StatusMode": 1, "Cause": 0, "ConfigHash": config_hash}
    return codec.encode("Status", values, counter)


def test_status_frames_of_another_config_are_refused(tmp_path: Path) -> None:
    config = load_config(EXAMPLE)
    codec = config_codec(config)
    own = int(config.config_hash[:8], 16)
    log = tmp_path / "bus.log"
    assert check_config_hash(codec, [_status(codec, own), _status(codec, own, 1)],
                             config.config_hash, log) == 2
    assert check_config_hash(codec, _frames(), config.config_hash, log) == 0   # none to check
    damaged = _status(codec, own ^ 1)
    damaged.data = bytes([damaged.data[0] ^ 0xFF]) + bytes(damaged.data[1:])   # CRC broken
    assert check_config_hash(codec, [damaged], config.config_hash, log) == 0
    other = own ^ 0x00010000
    with pytest.raises(BusLogError) as caught:
        check_config_hash(codec, [_status(codec, own), _status(codec, other, 1)],
                          config.config_hash, log)
    assert str(caught.value) == (
        f"{log}: its Status frames carry the config hash {other:08x}, this config's is "
        f"{own:08x}; a log of firmware generated from this config is allowed")
