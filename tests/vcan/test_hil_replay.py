"""A bus log recorded live over vcan, replayed offline: the same estimate frames, byte for byte.

A lockstep run of the real firmware process (SocketCAN port, event mode) on vcan0 is
recorded by a python-can :class:`can.Logger` beside the plant node, in two formats (candump
``-L`` ``.log`` and Vector ``.blf``). :func:`tflm_codegen.firmware_sim.hil.replay_log.replay_log`
feeds the recorded sensor frames, at their recorded times, through the folder's host CAN replay
port (the same application C, built with the strict flags): every estimate frame it sends
equals the live one (identifier and payload, CRC and alive counter included), in order.
"""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from tflm_codegen.config.document import load_config
from tflm_codegen.emit.pipeline import generate
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec
from tflm_codegen.firmware_sim.hil.lanes import build_firmware, open_lane
from tflm_codegen.firmware_sim.hil.plant_node import PlantNode
from tflm_codegen.firmware_sim.hil.replay_log import replay_log

pytestmark = pytest.mark.vcan

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "paper_table1.yaml"
STEPS = 600


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    work = tmp_path_factory.mktemp("hil_replay")
    out = generate(EXAMPLE, work / "tflm")
    return out, build_firmware("vcan", out, work / "build")


def _estimates(codec: CanCodec, frames) -> list[tuple[int, bool, bytes]]:
    ids = {m.frame_id for m in codec.db.messages if m.name.startswith("Estimate")}
    return [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in frames
            if m.arbitration_id in ids]


@pytest.mark.parametrize("suffix", [".log", ".blf"])
def test_live_log_replays_to_the_same_estimate_frames(built, tmp_path: Path,
                                                      suffix: str) -> None:
    out, executable = built
    codec = CanCodec.from_folder(out)
    log_path = tmp_path / f"bus{suffix}"
    with open_lane("vcan", out, out.parent, firmware_file=executable) as (bus, firmware):
        logger = can.Logger(log_path)
        log = PlantNode(load_config(EXAMPLE), codec, bus, [logger]).run_lockstep(STEPS)
        logger.stop()
        assert firmware.stop().stderr.startswith(f"stopped: {STEPS} steps")
    assert log.counts["unanswered"] == 0
    live = _estimates(codec, can.LogReader(log_path))
    assert len(live) == 2 * STEPS
    result = replay_log(out, log_path)
    assert result.inputs == STEPS and result.replay.verdicts == ["ACCEPTED"] * STEPS
    assert result.replay.steps == STEPS
    assert _estimates(codec, result.frames) == live
    replayed = tmp_path / "replay.log"
    replayed.write_bytes(result.files["replay.log"])
    assert _estimates(codec, can.LogReader(replayed)) == live
