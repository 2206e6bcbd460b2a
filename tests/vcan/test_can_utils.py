"""The project's bus logs and frames with can-utils (candump, canplayer, cansend) on vcan0.

* candump ``-L`` and :func:`~tflm_codegen.firmware_sim.hil.bus_log.log_writer` write the
  same lines for the same frames (timestamps aside: each stamps its own reception);
* canplayer plays a log written by ``log_writer`` onto the bus frame for frame;
* the ``id#data`` of a protected frame in such a log, typed into cansend, arrives with its
  E2E CRC and counter intact (the codec decodes it), as does the text ``tflm-codegen frame
  OUT encode`` prints, which ``tflm-codegen frame OUT decode`` checks.

Run inside User-Mode Linux on kernels without CAN (``tests/hil/test_uml.py``).
"""

from __future__ import annotations

import re
import select
import subprocess
import time
from pathlib import Path

import can
import pytest

from tflm_codegen.cli import main
from tflm_codegen.config.document import load_config
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.bus_log import log_writer
from tflm_codegen.firmware_sim.hil.sensor_log import config_codec

pytestmark = pytest.mark.vcan

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
CHANNEL = "vcan0"
MARK_ID = 0x7FF
"""A frame candump is waited for with, before the frames under test are sent."""


def _frames() -> list[can.Message]:
    return [can.Message(arbitration_id=0x100 + i, is_extended_id=False, data=bytes([i, 0xA5]))
            for i in range(5)] + [
        can.Message(arbitration_id=0x1ABCDE00 + i, is_extended_id=True, data=bytes(range(i)))
        for i in range(4)]


def _untimed(line: str) -> str:
    return re.sub(r"^\(\d+\.\d{6}\) ", "", line)


def _write(path: Path, frames: list[can.Message]) -> None:
    writer = log_writer(path)
    for msg in frames:
        writer.on_message_received(msg)
    writer.stop()


def _read_line(dump: subprocess.Popen, timeout: float) -> str | None:
    """A line of ``dump``'s output within ``timeout`` s (None: none came); reads past the
    line may wait in the pipe's text buffer, which the caller reads at the end."""
    ready, _, _ = select.select([dump.stdout], [], [], timeout)
    return dump.stdout.readline().rstrip("\n") if ready else None


def test_candump_writes_what_the_log_writer_writes(tmp_path: Path) -> None:
    dump = subprocess.Popen(["stdbuf", "-oL", "candump", "-L", CHANNEL],
                            stdout=subprocess.PIPE, text=True)
    try:
        with can.Bus(interface="socketcan", channel=CHANNEL,
                     receive_own_messages=True) as bus:
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline:       # until candump is bound and printing
                bus.send(can.Message(arbitration_id=MARK_ID, is_extended_id=False))
                line = _read_line(dump, 0.05)
                if line is not None and f" {MARK_ID:03X}#" in line:
                    break
            else:
                pytest.fail("candump printed nothing within 10 s")
            while bus.recv(0.05) is not None:       # the marks' own echoes
                pass
            received = []
            for msg in _frames():
                bus.send(msg)
                echo = bus.recv(2.0)
                assert echo is not None
                received.append(echo)
        time.sleep(0.5)                             # candump prints each line as it comes
    finally:
        dump.terminate()
        rest, _ = dump.communicate(timeout=5)
    dumped = [line for line in rest.splitlines() if f" {MARK_ID:03X}#" not in line]
    ours = tmp_path / "bus.log"
    _write(ours, received)
    assert [_untimed(line) for line in ours.read_text().splitlines()] == [
        _untimed(line) for line in dumped]


def test_canplayer_plays_a_written_log(tmp_path: Path) -> None:
    log = tmp_path / "bus.log"
    frames = _frames()
    for k, msg in enumerate(frames):
        msg.timestamp, msg.channel = 100.0 + 1e-3 * k, CHANNEL
    _write(log, frames)
    with can.Bus(interface="socketcan", channel=CHANNEL) as bus:
        subprocess.run(["canplayer", "-I", str(log), "-t", "-g", "1"], check=True, timeout=20)
        played = []
        while (msg := bus.recv(1.0)) is not None:
            played.append(msg)
    assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in played] == [
        (m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in frames]


def test_a_logged_frame_typed_into_cansend_passes_its_e2e_check(tmp_path: Path) -> None:
    codec = config_codec(load_config(EXAMPLE))
    values = {"SliderPosition": 0.25, "TipDeflection": -0.0012, "Force": 3.5}
    frames = [codec.encode("Sensor", values, counter) for counter in (7, 8)]
    for msg in frames:
        msg.timestamp, msg.channel = 5.0, CHANNEL
    log = tmp_path / "bus.log"
    _write(log, frames)
    with can.Bus(interface="socketcan", channel=CHANNEL) as bus:
        for line in log.read_text().splitlines():
            subprocess.run(["cansend", CHANNEL, line.split()[-1]], check=True, timeout=10)
        sent = [bus.recv(2.0) for _ in frames]
    for msg, counter in zip(sent, (7, 8), strict=True):
        assert msg is not None
        frame = codec.decode(msg)                  # raises on a CRC or format error
        assert frame.name == "Sensor" and frame.counter == counter
        assert frame.signals["SliderPosition"] == pytest.approx(0.25, abs=2e-6)
        assert frame.signals["Force"] == pytest.approx(3.5, abs=0.01)


def test_frame_encode_for_cansend_and_its_decode(tmp_path: Path, capsys) -> None:
    out = generate(EXAMPLE, tmp_path / "fw")
    capsys.readouterr()
    assert main(["frame", str(out), "encode", "Sensor", "SliderPosition=-0.125",
                 "TipDeflection=0.002", "Force=-7.25", "--counter", "15"]) == 0
    text = capsys.readouterr().out.strip()
    with can.Bus(interface="socketcan", channel=CHANNEL) as bus:
        subprocess.run(["cansend", CHANNEL, text], check=True, timeout=10)
        msg = bus.recv(2.0)
    assert msg is not None
    frame = config_codec(load_config(EXAMPLE)).decode(msg)
    assert frame.name == "Sensor" and frame.counter == 15
    assert frame.signals["Force"] == pytest.approx(-7.25, abs=0.01)
    assert main(["frame", str(out), "decode", text]) == 0
    assert capsys.readouterr().out.startswith("Sensor (0x100), counter 15, CRC ok\n")
