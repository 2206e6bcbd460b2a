"""The frames of a throughput floor: what the plant node sends and what the firmware answers.

Shared by ``hil_throughput.py`` and ``pil_throughput.py`` (run as scripts from this folder,
which is then on ``sys.path``): the floor ping-pongs the scenario's pre-encoded sensor
frames against frames of the estimate frames' identifiers and lengths.
"""

from __future__ import annotations

import can

from tflm_codegen.config.document import Config
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2ESender
from tflm_codegen.sim.scenario import ClosedLoop


def sensor_frames(config: Config, codec: CanCodec) -> list[can.Message]:
    """The protected sensor frames of the whole scenario (what the plant node sends)."""
    loop, sender, frames = ClosedLoop(config), E2ESender(), []
    for _ in range(loop.steps):
        sample = loop.sample()
        frames.append(codec.encode("Sensor", {"SliderPosition": sample.measurements[0],
                                              "TipDeflection": sample.measurements[1],
                                              "Force": sample.force}, sender.next("Sensor")))
        loop.advance()
    return frames


def answer_frames(codec: CanCodec) -> list[tuple[int, int]]:
    """(identifier, length) of the frames the firmware sends after each step."""
    return [(m.frame_id, m.length) for m in codec.db.messages
            if "Observer" in m.senders and m.name.startswith("Estimate")]
