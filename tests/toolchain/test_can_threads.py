"""The receive/process split under ThreadSanitizer: an "interrupt" thread calls
``<name>_app_rx`` while the "task" thread calls ``<name>_app_process``.

The test port (tests/data/can/tsan_port.c) guards the mailbox hand-over with a pthread mutex
through ``TFLM_PORT_LOCK/UNLOCK`` (``-DTFLM_PORT_LOCK_FUNCTIONS``: tflm_port_lock/unlock);
built with ``-fsanitize=thread`` it must run without a
report and account for every frame, in both scheduling modes. The same port built without
the lock macros must be reported as a data race, so the test can see one.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2ESender
from tflm_codegen.firmware_sim.toolchain import toolchain
from tflm_codegen.firmware_sim.toolchain.can_app import Event, write_events
from tflm_codegen.firmware_sim.toolchain.programs import app_sources

pytestmark = pytest.mark.toolchain

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
PORT = ROOT / "tests" / "data" / "can"
ROUNDS = 20
SAMPLES = 208                       # a multiple of 16: the alive counter goes on across rounds
TSAN = ("-fsanitize=thread", "-g", "-O1", "-pthread")
LOCK = ("-DTFLM_PORT_LOCK_FUNCTIONS",)


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> tuple[Path, Path]:
    work = tmp_path_factory.mktemp("threads")
    out = generate(EXAMPLE, work / "tflm")
    codec, sender = CanCodec.from_folder(out), E2ESender()
    events = [Event(k * 1000, codec.encode("Sensor", {"SliderPosition": 1e-4 * k,
                                                      "TipDeflection": 0.0, "Force": 1.0},
                                           sender.next("Sensor")))
              for k in range(SAMPLES)]
    return out, write_events(work / "events.bin", events)


def _build(out: Path, build_dir: Path, locked: bool) -> Path:
    flags = (*TSAN, *(LOCK if locked else ()))
    return toolchain.host_build_executable([*app_sources(out), PORT / "tsan_port.c"],
                                           build_dir / "tsan_port", include_dirs=[out],
                                           extra_flags=flags, libs=TSAN)


def _run(exe: Path, events: Path, mode: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(exe), str(events), mode, str(ROUNDS)], capture_output=True,
                          text=True, timeout=300,
                          env={"TSAN_OPTIONS": "halt_on_error=1 exitcode=66"})


@pytest.mark.parametrize("mode", ["event", "periodic"])
def test_rx_in_an_interrupt_thread_and_process_in_a_task_are_race_free(folder, tmp_path,
                                                                        mode: str) -> None:
    out, events = folder
    result = _run(_build(out, tmp_path, locked=True), events, mode)
    assert result.returncode == 0, result.stderr[-4000:]
    assert "ThreadSanitizer" not in result.stderr
    words = result.stdout.split()
    counts = dict(zip(words[::2], map(int, words[1::2]), strict=True))
    print(f"{mode}: {result.stdout.strip()}")
    # every frame validated and counted exactly once, whatever the interleaving
    assert counts["counted"] == counts["frames"] == ROUNDS * SAMPLES
    assert counts["accepted"] == counts["frames"]
    assert 0 < counts["steps"] <= counts["frames"] and counts["sent"] > counts["steps"]


def test_the_same_port_without_the_lock_is_reported_as_a_data_race(folder, tmp_path) -> None:
    out, events = folder
    result = _run(_build(out, tmp_path, locked=False), events, "event")
    assert result.returncode == 66 and "WARNING: ThreadSanitizer: data race" in result.stderr
