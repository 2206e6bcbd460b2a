"""A bus log of the observer's frames as a :class:`~tflm_codegen.identify.record.Record`
(``tflm-codegen identify``).

The frames are decoded with the config's own CAN map (the DBC that ``tflm-codegen CONFIG``
writes) and checked like the firmware checks them (format and E2E CRC; a frame that fails
is left out and counted), of one channel when asked. Each Sensor frame is one sample at
its timestamp: Z and w(L), and the force of that frame, or with a separate ``ForceCommand``
frame the last one before it.
A repeated alive counter (a duplicate frame) is dropped. A log whose ``Status`` frames name
another config's firmware is refused
(:func:`~tflm_codegen.firmware_sim.hil.bus_log.check_config_hash`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tflm_codegen.can.dbc import dbc_text
from tflm_codegen.can.layout import frame_layout
from tflm_codegen.config.document import Config
from tflm_codegen.firmware_sim.hil.bus_log import check_config_hash, read_frames
from tflm_codegen.firmware_sim.hil.can_codec import CanCodec, E2EError
from tflm_codegen.identify.record import Record, RecordError

__all__ = ["config_codec", "sensor_record"]


def config_codec(config: Config) -> CanCodec:
    """The codec of the CAN map ``config`` generates."""
    layout = frame_layout(config.can, config.observer.points, config.observer.sample_time)
    return CanCodec(dbc_text(layout, config.name, config.can.max_counter_delta))


def sensor_record(config: Config, path: Path, channel: str | None = None) -> Record:
    """The samples of the bus log ``path`` (module doc), of ``channel`` when given (as the
    log names it).

    Raises
    ------
    RecordError
        No Sensor frame of this CAN map, or a bad record (:meth:`Record.from_times`).
    tflm_codegen.firmware_sim.hil.bus_log.BusLogError
        The log cannot be read, has no frame of ``channel``, or its Status frames name
        another config.
    """
    codec = config_codec(config)
    frames = read_frames(path, channel)
    check_config_hash(codec, frames, config.config_hash, path)
    force: float | None = None
    last_counter: int | None = None
    times: list[float] = []
    rows: list[tuple[float, float, float]] = []
    rejected = 0
    for msg in frames:
        try:
            frame = codec.decode(msg)
        except E2EError:
            rejected += 1
            continue
        if frame.name == "ForceCommand":
            force = float(frame.signals["Force"])
        elif frame.name == "Sensor" and frame.counter != last_counter:
            last_counter = frame.counter
            value = frame.signals.get("Force", force)
            if value is None:
                continue                        # its ForceCommand frame came before the log
            times.append(msg.timestamp)
            rows.append((float(frame.signals["SliderPosition"]),
                         float(frame.signals["TipDeflection"]), float(value)))
    if not rows:
        sensor = codec.message("Sensor")
        also = f" ({rejected} frames failed their format or CRC check)" if rejected else ""
        raise RecordError(f"{path}: holds no Sensor frame (id 0x{sensor.frame_id:X}) of this "
                          f"config's CAN map{also}; a log of the sensor node of this config "
                          "is allowed")
    return Record.from_times(np.array(times), np.array(rows), config.observer.sample_time,
                             str(path))
