"""PIL throughput: lockstep steps/s of the Cortex-M4F image against the slcan ping-pong floor.

Interleaved ``--repeats`` times in the same run (medians reported), on the shipped example:

* **lockstep**: :meth:`tflm_codegen.firmware_sim.hil.plant_node.PlantNode.run_lockstep` over
  the whole section 4 scenario (FE truth plant, controller, E2E frames) against the PIL
  image (``ports/pil``, built as for flashing) on ``qemu-system-arm -M mps2-an386
  -icount shift=0``, as :func:`tflm_codegen.firmware_sim.hil.lanes.open_lane` opens the pil
  lane: python-can's slcan interface on the board's UART0 socket;
* **floor**: the scenario's pre-encoded sensor frames go out one at a time over the same
  python-can slcan bus (in the lane's :class:`~tflm_codegen.firmware_sim.hil.lanes.EchoBus`)
  and each waits for two frames back, of the identifiers and lengths of the estimate
  frames, sent by a minimal image on the same board: the PIL runtime (``pil_board.c``,
  ``pil_slcan.c``, the same startup, linker script and flags) with a main that answers each
  sensor frame with those two lines (:data:`FLOOR_C`), no application, no profile.

Both boot their image once per repeat (boot time excluded). The emulated UART takes one
byte at a time (about 50 µs of host time per byte sent into the guest, on this 2-core
machine), so the floor is set by the bytes of the slcan lines, the same in both.

Targets (issue 11): lockstep >= 500 steps/s and >= floor / 1.5, no sample unanswered.
Exit status 1 when a target is missed.

Run: python3 benchmarks/pil_throughput.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import can
from floor_frames import answer_frames, sensor_frames

from tflm_codegen.config.document import Config, load_config
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec
from tflm_codegen.firmware_sim.hil.lanes import EchoBus, build_firmware, open_lane
from tflm_codegen.firmware_sim.hil.plant_node import PlantNode
from tflm_codegen.firmware_sim.toolchain.pil import PilMachine, build_pil

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
STEPS_TARGET = 500.0
FLOOR_FACTOR = 1.5

FLOOR_C = r"""
/* pil_floor.c - the floor image: answers each frame of identifier SENSOR_ID with the
 * ANSWERS lines (identifier, length; zero payload); no application, no profile. */
#include <stdbool.h>
#include <stdint.h>

#include "pil_board.h"
#include "pil_slcan.h"

static const uint32_t answer_id[] = {ANSWER_IDS};
static const uint8_t answer_len[] = {ANSWER_LENS};
static pil_slcan_parser_t parser;
static pil_slcan_frame_t line_frame;
static volatile uint32_t sensors;

void pil_on_byte(uint8_t byte)
{
    if (pil_slcan_feed(&parser, byte, &line_frame) == PIL_SLCAN_FRAME
        && line_frame.id == SENSOR_ID) {
        ++sensors;
    }
}

int main(void);

int main(void)
{
    char line[PIL_SLCAN_MAX_LINE + 1u];
    pil_slcan_frame_t out;
    uint32_t answered = 0u;
    uint32_t i;
    pil_slcan_init(&parser);
    pil_board_init(0u);
    for (;;) {
        (void)pil_irq_save();
        pil_sleep_unless(answered != sensors || pil_uart_pending());
        while (answered != sensors) {
            ++answered;
            for (i = 0u; i < sizeof answer_id / sizeof answer_id[0]; ++i) {
                uint32_t j;
                out.id = answer_id[i];
                out.flags = 0u;
                out.len = answer_len[i];
                for (j = 0u; j < out.len; ++j) {
                    out.data[j] = 0u;
                }
                (void)pil_uart_write(line, pil_slcan_format(&out, line, sizeof line));
            }
        }
        pil_uart_flush();
    }
}
"""


def _build_floor(out: Path, work: Path, codec: CanCodec) -> Path:
    answers = answer_frames(codec)
    source = work / "pil_floor.c"
    source.write_text(FLOOR_C.replace("SENSOR_ID", f"{codec.message('Sensor').frame_id:#x}u")
                      .replace("ANSWER_IDS", ", ".join(f"{i:#x}u" for i, _ in answers))
                      .replace("ANSWER_LENS", ", ".join(f"{n}u" for _, n in answers)))
    return build_pil(out, work / "floor", main=source).elf


def _floor(elf: Path, frames: list[can.Message], answers: set[int]) -> float:
    with PilMachine(elf) as machine:
        bus = EchoBus(can.Bus(interface="slcan", channel=machine.channel, sleep_after_open=0))
        try:
            start = time.perf_counter()
            for frame in frames:
                bus.send(frame)
                got = 0
                while got < len(answers):
                    msg = bus.recv(1.0)
                    if msg is None:
                        raise RuntimeError("floor: no answer within 1 s")
                    got += msg.is_rx and msg.arbitration_id in answers
            return len(frames) / (time.perf_counter() - start)
        finally:
            bus.shutdown()


def _lockstep(config: Config, out: Path, elf: Path, codec: CanCodec) -> float:
    with open_lane("pil", out, out.parent / "build-pil", firmware_file=elf) as (bus, _):
        log = PlantNode(config, codec, bus).run_lockstep()
    if log.counts["unanswered"] or log.counts["invalid"]:
        raise RuntimeError(f"pil: {log.counts['unanswered']} samples unanswered, "
                           f"{log.counts['invalid']} invalid")
    return log.steps / log.elapsed


def measure(work: Path, repeats: int) -> dict[str, list[float]]:
    """Interleaved floor and lockstep repeats; steps (round trips) per second."""
    out = generate(EXAMPLE, work / "tflm")
    config, codec = load_config(EXAMPLE), CanCodec.from_folder(out)
    elf = build_firmware("pil", out, work / "build-pil")
    floor_elf = _build_floor(out, work, codec)
    frames = sensor_frames(config, codec)
    answers = {ident for ident, _ in answer_frames(codec)}
    floors, locksteps = [], []
    for _ in range(repeats):
        floors.append(_floor(floor_elf, frames, answers))
        locksteps.append(_lockstep(config, out, elf, codec))
    return {"floor": floors, "lockstep": locksteps}


def report(results: dict[str, list[float]]) -> bool:
    """Print the table; True when both targets are met."""
    floor, lockstep = (statistics.median(results[k]) for k in ("floor", "lockstep"))
    ratio = floor / lockstep
    rate_ok, ratio_ok = lockstep >= STEPS_TARGET, ratio <= FLOOR_FACTOR
    print(f"pil lockstep (median of {len(results['lockstep'])}): {lockstep:,.0f} steps/s "
          f"(runs: {', '.join(f'{v:,.0f}' for v in results['lockstep'])})")
    print(f"floor, slcan ping-pong of the same frames: {floor:,.0f} round trips/s "
          f"(runs: {', '.join(f'{v:,.0f}' for v in results['floor'])})")
    print(f"floor / lockstep: {ratio:.2f}")
    print(f"targets: >= {STEPS_TARGET:,.0f} steps/s: {'PASS' if rate_ok else 'FAIL'}; "
          f"floor / lockstep <= {FLOOR_FACTOR}: {'PASS' if ratio_ok else 'FAIL'}")
    return rate_ok and ratio_ok


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="interleaved repeats (5)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="pil-throughput-") as tmp:
        results = measure(Path(tmp), args.repeats)
    return 0 if report(results) else 1


if __name__ == "__main__":
    sys.exit(main())
