"""Processor in the loop (rung L5): ``tflm-codegen hil --lane pil`` on the emulated Cortex-M4.

One short lockstep run of the shipped example through the command line (the Cortex-M4F
image built as for flashing, booted on ``qemu-system-arm -M mps2-an386 -icount shift=0``,
the plant node on python-can's slcan interface over the board's UART) is read by the tests:

* the folder holds the records of the other lanes and the summary the execution profile;
* no sample is lost: every sample answered with a complete, E2E-valid estimate set;
* the estimate frames are bit-identical to the host build's on the same input frames: the
  recorded bus log replayed through the host CAN replay port (``tflm-codegen replay``)
  gives the same estimate frames byte for byte (CRC and counters included);
* the profile's figures are consistent (p99 <= max, a sample's work >= its rx work, the
  stack high-water inside the stack, the load at 168 MHz well under the sample time).

The slcan line parser of the runtime is also checked on the host (strict flags), and an
image that never answers stops the lane with an error at once.
"""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
from pathlib import Path

import can
import pytest

from tflm_codegen.cli import main
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil import pil as pil_lane
from tflm_codegen.firmware_sim.hil.lanes import LaneError, open_lane
from tflm_codegen.firmware_sim.toolchain import toolchain
from tflm_codegen.firmware_sim.toolchain.pil import build_pil

pytestmark = pytest.mark.toolchain

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
STEPS = 500
ESTIMATE_IDS = (0x200, 0x201)


def _estimate_frames(path: Path) -> list[tuple[int, bytes]]:
    return [(m.arbitration_id, bytes(m.data)) for m in can.LogReader(path)
            if m.arbitration_id in ESTIMATE_IDS]


@pytest.fixture(scope="module")
def pil_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str, dict]:
    out = tmp_path_factory.mktemp("pil") / "hil"
    capture = io.StringIO()
    with contextlib.redirect_stdout(capture):
        assert main(["hil", str(EXAMPLE), "--lane", "pil", "--steps", str(STEPS),
                     "--out", str(out)]) == 0
    return out, capture.getvalue(), json.loads((out / "summary.json").read_text())


def test_pil_run_writes_the_records_and_loses_no_sample(pil_run) -> None:
    out, stdout, summary = pil_run
    assert {"bus.log", "hil.csv", "summary.json", "fig7_vibration.png", "firmware"} <= {
        p.name for p in out.iterdir()}
    assert (out / "firmware" / "ports" / "pil" / "tflm_pil.c").is_file()
    counts = summary["counts"]
    assert summary["lane"] == "pil" and summary["steps"] == STEPS
    assert counts["unanswered"] == 0 and counts["invalid"] == 0 and counts["rejected"] == 0
    assert summary["valid_rows"] == STEPS
    assert len(_estimate_frames(out / "bus.log")) == 2 * STEPS
    assert summary["firmware"].startswith(f"stopped: {STEPS} steps")
    lines = stdout.splitlines()
    assert lines[0].startswith("hil run: tflm  lane pil")
    assert any(line.startswith("profile:") for line in lines), stdout


def test_pil_estimates_are_bit_identical_to_the_host_build(pil_run, capsys) -> None:
    out, _, _ = pil_run
    assert main(["replay", str(out / "firmware"), str(out / "bus.log")]) == 0
    capsys.readouterr()
    live = _estimate_frames(out / "bus.log")
    assert _estimate_frames(out / "bus-replay" / "replay.log") == live
    assert len(live) == 2 * STEPS


def test_pil_profile_is_consistent(pil_run) -> None:
    _, _, summary = pil_run
    profile = summary["profile"]
    assert profile["invalid_counts"] == 0
    for kind in ("rx", "process", "sample"):
        figures = profile[kind]
        assert figures is not None, kind
        assert 0 < figures["min"] <= figures["median"] <= figures["p99"] <= figures["max"]
    assert profile["sample"]["calls"] == STEPS
    assert profile["sample"]["min"] >= profile["rx"]["min"]
    assert 0 < profile["stack"]["high_water_bytes"] < profile["stack"]["size_bytes"]
    assert profile["cpu_hz"] == 168e6 and profile["sample_time_s"] == 1e-3
    assert 0 < profile["load"]["p99"] <= profile["load"]["max"] < profile["load_warning"]
    assert profile["warning"] is None
    budget = profile["cpu_hz"] * profile["sample_time_s"]
    assert profile["load"]["max"] == pytest.approx(profile["sample"]["max"] / budget)


SLCAN_DRIVER = r"""
#include <stdio.h>
#include <string.h>
#include "pil_slcan.h"
int main(int argc, char **argv)
{
    pil_slcan_parser_t parser;
    pil_slcan_frame_t frame;
    char line[PIL_SLCAN_MAX_LINE + 1u];
    const char *p;
    uint32_t i;
    (void)argc;
    pil_slcan_init(&parser);
    for (p = argv[1]; *p != '\0'; ++p) {
        pil_slcan_line_t kind = pil_slcan_feed(&parser, (uint8_t)(*p == '|' ? '\r' : *p),
                                               &frame);
        if (kind == PIL_SLCAN_FRAME) {
            uint32_t n = pil_slcan_format(&frame, line, sizeof line);
            printf("frame %lx %u %u ", (unsigned long)frame.id, frame.flags, frame.len);
            for (i = 0u; i < frame.len; ++i) {
                printf("%02x", frame.data[i]);
            }
            printf(" %.*s\n", (int)n - 1, line);
        } else if (kind != PIL_SLCAN_NONE) {
            printf("line %d\n", (int)kind);
        }
    }
    return 0;
}
"""


def test_slcan_lines_parse_and_format_back(tmp_path: Path) -> None:
    driver = tmp_path / "slcan_driver.c"
    driver.write_text(SLCAN_DRIVER)
    port = ROOT / "templates" / "ports" / "pil"
    exe = toolchain.host_build_executable(
        [driver, port / "pil_slcan.c"], tmp_path / "slcan_driver", include_dirs=[port],
        extra_flags=("-Wno-missing-prototypes",))
    text = "|".join(["O", "", "S6", "C", "V", "t1008300091240000540a",
                     "T18FF03002ABCD", "d2019" + "11" * 12, "b2019" + "22" * 12,
                     "t12", "t1009" + "00" * 9, "x", "r1000", "t7ff0"]) + "|"
    result = subprocess.run([str(exe), text], capture_output=True, text=True, check=True)
    assert result.stdout.splitlines() == [
        "line 5",                                      # O: open
        "line 3",                                      # the empty line: ignored
        "line 2",                                      # S6: a command
        "line 6",                                      # C: close
        "line 7",                                      # V: the version
        "frame 100 0 8 300091240000540a t1008300091240000540A",
        "frame 18ff0300 1 2 abcd T18FF03002ABCD",
        "frame 201 2 12 " + "11" * 12 + " d2019" + "11" * 12,
        "frame 201 2 12 " + "22" * 12 + " d2019" + "22" * 12,  # BRS taken as FD
        "line 4",                                      # too short
        "line 4",                                      # length 9 on classic CAN
        "line 2",                                      # x: an unknown command
        "line 3",                                      # remote frame: ignored
        "frame 7ff 0 0  t7FF0",
    ]


SILENT_MAIN = r"""
/* An image that boots and never enables its UART: it does not hear the host. */
#include <stdint.h>

#include "pil_board.h"

void pil_on_byte(uint8_t byte)
{
    (void)byte;
}

int main(void);

int main(void)
{
    for (;;) {
    }
}
"""


def test_an_image_that_does_not_answer_stops_the_lane(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    out = generate(EXAMPLE, tmp_path / "tflm")
    source = tmp_path / "silent.c"
    source.write_text(SILENT_MAIN)
    elf = build_pil(out, tmp_path / "build", main=source).elf
    monkeypatch.setattr(pil_lane, "BOOT_TIMEOUT_S", 0.3)
    expected = (r"did not start: the PIL image did not answer on socket://127\.0\.0\.1:\d+ "
                r"within 0\.3 s")
    with (pytest.raises(LaneError, match=expected),
          open_lane("pil", out, tmp_path / "lane", firmware_file=elf)):
        pass
