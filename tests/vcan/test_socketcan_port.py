"""The generated SocketCAN port (ports/socketcan/<name>_socketcan.c) on kernel vcan0.

The port runs as its own process; python-can on the same interface plays the plant with
frames from the Python codec, checks the frames the port sends with the same E2E, and stops
the port with SIGTERM (and SIGINT), which must end it with exit status 0. Frames typed into
can-utils' ``cansend`` from ``tflm-codegen frame OUT encode`` are accepted by the port (its
AUTOSAR E2E profile 2 check) and one with a flipped bit is not.
"""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import can
import pytest

from tflm_codegen.cli import main
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2EReceiver, E2ESender
from tflm_codegen.firmware_sim.toolchain import toolchain
from tflm_codegen.firmware_sim.toolchain.programs import app_sources

pytestmark = pytest.mark.vcan

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
CHANNEL = "vcan0"


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    return generate(EXAMPLE, tmp_path_factory.mktemp("socketcan") / "tflm")


@pytest.fixture(scope="module")
def port(folder: Path) -> tuple[Path, CanCodec]:
    out, work = folder, folder.parent
    exe = toolchain.host_build_executable(
        [*app_sources(out), out / "ports" / "socketcan" / "tflm_socketcan.c"],
        work / "tflm_socketcan", include_dirs=[out])
    return exe, CanCodec.from_folder(out)


def _start(exe: Path, mode: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen([str(exe), CHANNEL, "--mode", mode], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline() == f"ready {CHANNEL} {mode}\n"
    return proc


def _stop(proc: subprocess.Popen[str], signum: int) -> str:
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=10)
    assert proc.returncode == 0, stderr
    return stderr


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_event_mode_answers_every_sample_and_stops_cleanly(port, signum: int) -> None:
    exe, codec = port
    with can.Bus(interface="socketcan", channel=CHANNEL, fd=True) as bus:
        proc = _start(exe, "event")
        sender, receiver = E2ESender(), E2EReceiver(codec)
        estimates = 0
        for k in range(50):
            bus.send(codec.encode("Sensor", {"SliderPosition": 0.001 * k,
                                             "TipDeflection": 0.0, "Force": 1.0},
                                  sender.next("Sensor")))
            deadline = time.monotonic() + 2.0
            got = set()
            while {"Estimate1", "Estimate2"} - got and time.monotonic() < deadline:
                msg = bus.recv(timeout=0.5)
                if msg is not None and msg.arbitration_id != 0x100:
                    got.add(receiver.receive(msg).name)
            estimates += {"Estimate1", "Estimate2"} <= got
        stderr = _stop(proc, signum)
    assert estimates == 50
    # every sample updated the observer; a slow host may let the input go stale between
    # two samples (a timeout), but the counter goes on where it stopped: no restart
    assert stderr.startswith("stopped: 50 steps (0 predicted), 0 late, 0 restarts, state ")


def test_periodic_mode_steps_on_its_own_tick(port) -> None:
    exe, codec = port
    with can.Bus(interface="socketcan", channel=CHANNEL, fd=True) as bus:
        proc = _start(exe, "periodic")
        bus.send(codec.encode("Sensor", {"SliderPosition": 0.01, "TipDeflection": 0.0,
                                         "Force": 0.0}, 0))
        time.sleep(0.2)                # held for 10 ms, then stale: a handful of steps
        stderr = _stop(proc, signal.SIGTERM)
    steps = int(stderr.split()[1])
    assert 1 <= steps <= 12 and "state 2" in stderr         # DEGRADED: input went stale


def test_frames_cansend_types_from_frame_encode_are_accepted(port, folder: Path,
                                                             capsys) -> None:
    exe, codec = port
    texts = []
    for counter in (3, 4, 5):
        capsys.readouterr()
        assert main(["frame", str(folder), "encode", "Sensor", f"SliderPosition={0.01 * counter}",
                     "TipDeflection=0.0005", "Force=2.5", "--counter", str(counter)]) == 0
        texts.append(capsys.readouterr().out.strip())
    ident, data = texts[2].split("#")
    corrupt = f"{ident}#{data[:6]}{int(data[6:8], 16) ^ 0x01:02X}{data[8:]}"   # byte 3
    with can.Bus(interface="socketcan", channel=CHANNEL, fd=True) as bus:
        proc = _start(exe, "event")
        answered = []
        for text in (texts[0], texts[1], corrupt, texts[2]):
            subprocess.run(["cansend", CHANNEL, text], check=True, timeout=10)
            deadline = time.monotonic() + 1.0
            while time.monotonic() < deadline:
                msg = bus.recv(timeout=0.2)
                if msg is not None and msg.arbitration_id != 0x100:
                    frame = codec.decode(msg)
                    if frame.name == "Estimate1":
                        answered.append((text, frame.counter))
        stderr = _stop(proc, signal.SIGTERM)
    # each valid frame is answered by an estimate carrying its counter; the corrupt one
    # (same counter as the last) is not: the firmware's CRC check rejected it
    assert answered == [(texts[0], 3), (texts[1], 4), (texts[2], 5)]
    assert stderr.startswith("stopped: 3 steps (0 predicted), 0 late, 0 restarts, state ")
