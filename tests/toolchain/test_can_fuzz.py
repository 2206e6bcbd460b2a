"""libFuzzer over the RX path of the generated CAN application (ports/fuzz/<name>_rx_fuzzer.c).

Built with clang, -fsanitize=fuzzer,address,undefined and the strict warning flags; run for
a bounded number of executions from a seed corpus of valid frame scripts (made with the
Python codec). The harness traps when a rejected frame changes the observer state, when the
state goes non-finite outside FAULT, or when a sent frame has a bad length or CRC.
"""

from __future__ import annotations

import struct
import subprocess
from pathlib import Path

import pytest

from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2ESender
from tflm_codegen.firmware_sim.toolchain import toolchain
from tflm_codegen.firmware_sim.toolchain.programs import app_sources

pytestmark = pytest.mark.toolchain

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
RUNS = 300_000


def _script(codec: CanCodec, mode: int, samples: int) -> bytes:
    """A fuzzer input: valid sensor frames 1 ms apart, a tick after each, one command."""
    sender = E2ESender()
    out = bytearray([mode])
    index = {"Command": 0, "Sensor": 1, "Force": 2}
    for k in range(samples):
        msg = codec.encode("Sensor", {"SliderPosition": 0.01 * k, "TipDeflection": 1e-4,
                                      "Force": 3.0}, sender.next("Sensor"))
        out += struct.pack("<BBBBHH", 0, index["Sensor"], len(msg.data), 0, 1000, 0) + msg.data
        out += struct.pack("<BBBBHH", 2, 0, 0, 0, 0, 0)
    command = codec.encode("Command", {"Reset": 1, "Mode": 2, "ResetPosition": 0.25},
                           sender.next("Command"))
    out += struct.pack("<BBBBHH", 0, index["Command"], len(command.data), 0, 10, 0)
    return bytes(out + command.data)


def test_rx_fuzzer_runs_clean(tmp_path: Path) -> None:
    out = generate(EXAMPLE, tmp_path / "tflm")
    clang = toolchain.require_tool("clang")
    fuzzer = tmp_path / "tflm_rx_fuzzer"
    subprocess.run([clang, *toolchain.COMMON_FLAGS, "-g", "-O1",
                    "-fsanitize=fuzzer,address,undefined", "-fno-sanitize-recover=all",
                    f"-I{out}", *map(str, app_sources(out)),
                    str(out / "ports" / "fuzz" / "tflm_rx_fuzzer.c"), "-o", str(fuzzer)],
                   check=True, capture_output=True, text=True, timeout=300)
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    codec = CanCodec.from_folder(out)
    for mode in (0, 1):
        (corpus / f"seed_{mode}").write_bytes(_script(codec, mode, 12))
    result = subprocess.run([str(fuzzer), f"-runs={RUNS}", "-seed=1", "-max_len=1024",
                             "-print_final_stats=1", str(corpus)],
                            capture_output=True, text=True, timeout=300, cwd=tmp_path)
    log = result.stdout + result.stderr
    assert result.returncode == 0, log[-4000:]
    assert f"Done {RUNS} runs" in log
    assert "ERROR:" not in log and not list(tmp_path.glob("crash-*"))
