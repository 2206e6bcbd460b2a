"""tflm_codegen.firmware_sim.toolchain.firmware: the SocketCAN port built by its Makefile fragment,
started, stopped."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import can
import pytest

from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2EReceiver, E2ESender
from tflm_codegen.firmware_sim.toolchain.firmware import (
    FirmwareError,
    FirmwareProcess,
    build_socketcan_port,
)

pytestmark = pytest.mark.vcan

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Path, CanCodec]:
    work = tmp_path_factory.mktemp("fw")
    out = generate(EXAMPLE, work / "tflm")
    return build_socketcan_port(out, work / "build"), CanCodec.from_folder(out)


def _exchange(bus: can.BusABC, codec: CanCodec, sender: E2ESender, samples: int) -> int:
    """Send ``samples`` sensor frames; count the complete estimate sets that come back.

    Frames still queued from an earlier firmware run are drained first; status frames
    (sent on the firmware's own 10 ms period) are not part of an answer.
    """
    while bus.recv(timeout=0.0) is not None:
        pass
    receiver = E2EReceiver(codec)
    estimate_ids = {codec.message(n).frame_id for n in ("Estimate1", "Estimate2")}
    answered = 0
    for k in range(samples):
        bus.send(codec.encode("Sensor", {"SliderPosition": 0.001 * k, "TipDeflection": 0.0,
                                         "Force": 0.5}, sender.next("Sensor")))
        got: set[str] = set()
        deadline = time.monotonic() + 2.0
        while {"Estimate1", "Estimate2"} - got and time.monotonic() < deadline:
            msg = bus.recv(timeout=0.2)
            if msg is not None and msg.arbitration_id in estimate_ids:
                got.add(receiver.receive(msg).name)
        answered += {"Estimate1", "Estimate2"} <= got
    return answered


def test_built_by_the_makefile_fragment_runs_stops_and_restarts(built) -> None:
    exe, codec = built
    assert exe.name == "tflm_socketcan" and exe.is_file()
    with can.Bus(interface="socketcan", channel="vcan0", fd=True) as bus:
        sender = E2ESender()
        firmware = FirmwareProcess(exe, "vcan0", "event").start()
        assert _exchange(bus, codec, sender, 10) == 10
        result = firmware.stop(signal.SIGTERM)
        assert result.returncode == 0 and result.stderr.startswith("stopped: 10 steps")
        crashed = FirmwareProcess(exe, "vcan0", "event").start()
        assert crashed.kill().returncode == -signal.SIGKILL
        with FirmwareProcess(exe, "vcan0", "event") as restarted:
            assert _exchange(bus, codec, E2ESender(), 5) == 5
            assert restarted.running
        assert not restarted.running


def test_missing_interface_is_a_start_error(built) -> None:
    exe, _ = built
    with pytest.raises(FirmwareError, match="failed to start"):
        FirmwareProcess(exe, "nosuchcan0", "event").start()
    with pytest.raises(ValueError, match="mode"):
        FirmwareProcess(exe, "vcan0", "fast")
