"""The CAN map's settings: identifiers, data IDs, signal ranges and fault bounds.

The typed form of the ``can:`` section of ``gains.yaml`` (parsed and validated by
:func:`tflm_codegen.config.can.parse_can`): its part of the schema (every field declared
with :func:`~tflm_codegen.schema.setting`: YAML key, unit, doc, default, range), with the
defaults of every key; the frame layout (:mod:`tflm_codegen.can.layout`) is computed from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tflm_codegen.schema import setting

__all__ = [
    "DEFAULT_FRAMES",
    "FLOAT32_MAX",
    "FRAME_ROLES",
    "MAX_11BIT_ID",
    "MAX_29BIT_ID",
    "MAX_SIGNAL_BITS",
    "SEPARATE_FORCE_DATA_ID",
    "SIGNALS",
    "CanConfig",
    "FaultConfig",
    "FrameConfig",
    "SignalRange",
    "default_signals",
]

MAX_SIGNAL_BITS = 24
"""Widest raw value of a physical signal: every raw value is then exact in float32."""

MAX_11BIT_ID, MAX_29BIT_ID = 0x7FF, 0x1FFF_FFFF
"""Largest standard (11-bit) and extended (29-bit) CAN identifier."""

FLOAT32_MAX = 3.4028234663852886e38
"""Largest finite float32 (FLT_MAX), as a Python float: the bound of a float constant."""


@dataclass(frozen=True)
class SignalRange:
    """Range and resolution of one physical signal on the bus.

    Attributes
    ----------
    minimum, maximum : float
        Range in the signal's SI unit (the DBC ``[min|max]``; the C application rejects
        received values outside it and clamps sent values into it).
    resolution : float
        Value of one raw step, the DBC scale (offset 0, signed raw integer).
    """

    minimum: float = setting("number", "lower end of the range, in the signal's unit",
                             key="min")
    maximum: float = setting("number", "upper end of the range, in the signal's unit",
                             key="max")
    resolution: float = setting("number", "value of one raw step (DBC scale), in the "
                                "signal's unit", minimum=0.0, strict=True)

    @property
    def raw_limits(self) -> tuple[int, int]:
        """Smallest and largest raw value the range needs."""
        lo = self.minimum / self.resolution
        hi = self.maximum / self.resolution
        return math.floor(lo + 1e-9 * abs(lo)), math.ceil(hi - 1e-9 * abs(hi))

    @property
    def bits(self) -> int:
        """Width of the signed raw integer that covers the range (two's complement)."""
        lo, hi = self.raw_limits
        bits = 2
        while -(1 << (bits - 1)) > lo or (1 << (bits - 1)) - 1 < hi:
            bits += 1
        return bits


@dataclass(frozen=True)
class FrameConfig:
    """Identifier and E2E data ID of one frame (``can.frames.<role>``).

    Attributes
    ----------
    id : int
        CAN identifier (the first of consecutive ones for ``estimate``).
    extended : bool
        29-bit identifier; else 11-bit.
    data_id : int
        16-bit E2E data ID (the first of consecutive ones for ``estimate``).
    """

    id: int = setting("integer", "CAN identifier", minimum=0, maximum=MAX_29BIT_ID)
    extended: bool = setting("boolean", "29-bit identifier; else 11-bit")
    data_id: int = setting("integer", "16-bit E2E data ID", minimum=0, maximum=0xFFFF)


@dataclass(frozen=True)
class FaultConfig:
    """When the application declares FAULT (``can.fault``).

    Attributes
    ----------
    innovation_slider_position : float
        Bound of |Z - Ẑ| in m.
    innovation_tip_deflection : float
        Bound of |w(L) - ŵ(L)| in m.
    samples : int
        FAULT after this many consecutive samples with either bound exceeded.
    """

    innovation_slider_position: float = setting(
        "number", "FAULT bound of |Z - Z_hat|", "m", default=0.5, minimum=0.0, strict=True,
        maximum=FLOAT32_MAX)
    innovation_tip_deflection: float = setting(
        "number", "FAULT bound of |w(L) - w_hat(L)|", "m", default=0.05, minimum=0.0,
        strict=True, maximum=FLOAT32_MAX)
    samples: int = setting("integer", "consecutive samples beyond a bound before FAULT",
                           default=100, minimum=1, maximum=65_535)


def default_signals() -> dict[str, SignalRange]:
    """Range and resolution of each signal when ``can.signals`` leaves it out."""
    return {
        "slider_position": SignalRange(-1.0, 1.0, 2e-6),
        "tip_deflection": SignalRange(-0.06, 0.06, 2e-6),
        "force": SignalRange(-300.0, 300.0, 0.01),
        "slider_velocity": SignalRange(-5.0, 5.0, 2e-4),
        "deflection": SignalRange(-0.06, 0.06, 2e-6),
    }


DEFAULT_FRAMES = {
    "sensor": FrameConfig(0x100, False, 0x0101),
    "force": FrameConfig(0x100, False, 0x0101),
    "command": FrameConfig(0x080, False, 0x0103),
    "estimate": FrameConfig(0x200, False, 0x0110),
    "status": FrameConfig(0x300, False, 0x0120),
}
"""Identifier and data ID of each frame when ``can.frames`` leaves it out (``force`` in the
sensor frame)."""
FRAME_ROLES = tuple(DEFAULT_FRAMES)
"""The frames, the keys of ``can.frames``: ``sensor``, ``force``, ``command``, ``estimate``,
``status``."""
SIGNALS = tuple(default_signals())
"""The signals, the keys of ``can.signals``: ``slider_position``, ``tip_deflection``,
``force``, ``slider_velocity``, ``deflection``."""
SEPARATE_FORCE_DATA_ID = 0x0102
"""E2E data ID of a force frame of its own when ``data_id`` is left out."""


@dataclass(frozen=True)
class CanConfig:
    """The validated ``can:`` section (every key optional).

    Attributes
    ----------
    fd : bool
        CAN FD frames (up to 64 bytes) instead of classic CAN (8 bytes).
    timeout_ms : int
        An input sample older than this is stale: the application stops stepping. The
        defaults of this and ``status_cycle_ms`` are for T = 1 ms; ``gains.yaml``'s follow
        its sample time (:func:`tflm_codegen.config.can.default_cycles_ms`).
    max_counter_delta : int
        Largest accepted alive-counter step (1..14). A sensor counter step of d bridges the
        d − 1 samples missing in between with predict-only steps; a larger one is a gap past
        the bound: the observer re-initialises from the next good sample.
    status_cycle_ms : int
        Period of the status frame.
    frames : dict of str to FrameConfig
        ``sensor``, ``force`` (same id as ``sensor``: one shared frame), ``command``,
        ``estimate``, ``status``.
    signals : dict of str to SignalRange
        ``slider_position`` (m), ``tip_deflection`` (m), ``force`` (N),
        ``slider_velocity`` (m/s), ``deflection`` (m, the estimates at the points).
    fault : FaultConfig
        Innovation bounds of the FAULT state.
    """

    fd: bool = setting("boolean", "CAN FD frames; else classic CAN", default=False)
    timeout_ms: int = setting("integer", "an input sample older than this is stale", "ms",
                              default=10, minimum=1, maximum=60_000)
    max_counter_delta: int = setting("integer", "largest accepted alive-counter step",
                                     default=4, minimum=1, maximum=14)
    status_cycle_ms: int = setting("integer", "period of the status frame", "ms", default=10,
                                   minimum=1, maximum=10_000)
    frames: dict[str, FrameConfig] = setting(
        "named", "identifier and E2E data ID of a frame",
        default_factory=lambda: dict(DEFAULT_FRAMES), choices=FRAME_ROLES, of=(FrameConfig,))
    signals: dict[str, SignalRange] = setting(
        "named", "range and resolution of a signal", default_factory=default_signals,
        choices=SIGNALS, of=(SignalRange,))
    fault: FaultConfig = setting("section", "innovation bounds of the FAULT state",
                                 default_factory=FaultConfig, of=(FaultConfig,))

    @property
    def force_shared(self) -> bool:
        """The force travels in the sensor frame."""
        return self.frames["force"].id == self.frames["sensor"].id


