"""The plant/controller side of the C-level application tests: protected input frames.

Test-only code (tests/toolchain/test_can_app.py, tests/toolchain/test_sample_schedule.py).
"""

from __future__ import annotations

import can
import numpy as np

from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2ESender

__all__ = ["Plant"]


class Plant:
    """Sensor (and force) frames with their own alive counters, from the folder's codec.

    Parameters
    ----------
    codec : CanCodec
        Codec of the generated folder; a ``ForceCommand`` frame in its DBC means the force
        travels in a frame of its own (sent before the sensor frame).
    """

    def __init__(self, codec: CanCodec) -> None:
        self.codec = codec
        self.separate = any(m.name == "ForceCommand" for m in codec.db.messages)
        self.sender = E2ESender()

    def frames(self, force: float, z: float, w: float) -> list[can.Message]:
        """The frames of the next sample (its counters advance)."""
        return self._frames(force, z, w, self.sender.next)

    def command(self, reset: int = 0, mode: int = 0, position: float = 0.0) -> can.Message:
        return self.codec.encode("Command", {"Reset": reset, "Mode": mode,
                                             "ResetPosition": position},
                                 self.sender.next("Command"))

    def quantized(self, force: float, z: float, w: float) -> tuple[float, float, float]:
        """The float32 force, Z and w(L) the C application decodes from such frames (the
        counters do not advance)."""
        values = {}
        for msg in self._frames(force, z, w, lambda name: 0):
            message = self.codec.db.get_message_by_frame_id(msg.arbitration_id)
            raw = message.decode(bytes(msg.data), scaling=False)
            for name in ("SliderPosition", "TipDeflection", "Force"):
                if name in raw:
                    scale = np.float32(message.get_signal_by_name(name).scale)
                    values[name] = float(np.float32(raw[name]) * scale)
        return values["Force"], values["SliderPosition"], values["TipDeflection"]

    def _frames(self, force: float, z: float, w: float, counter) -> list[can.Message]:
        sensor = {"SliderPosition": z, "TipDeflection": w}
        if self.separate:
            return [self.codec.encode("ForceCommand", {"Force": force}, counter("ForceCommand")),
                    self.codec.encode("Sensor", sensor, counter("Sensor"))]
        return [self.codec.encode("Sensor", {**sensor, "Force": force}, counter("Sensor"))]
