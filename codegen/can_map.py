"""The CAN map: the ``can:`` section of the config, the frame layout and the DBC.

Data flows config -> :class:`CanConfig` (validated, :func:`parse_can`) -> frame layout
(:func:`frame_layout`, bit positions computed here and nowhere else) -> cantools
:class:`~cantools.database.can.Database` (:func:`build_database`) -> DBC text
(:func:`dbc_text`). Everything downstream (the cantools C codecs, the C application, the
Python codec of :mod:`firmware_sim.can_codec`) reads the layout back from that DBC text,
which is the single source of truth of the layout and of the E2E parameters.

Frames (little-endian "Intel" signals; signed raw integers with scale = resolution and
offset 0; every frame is E2E protected, see :mod:`codegen.e2e`):

* ``Sensor`` (Plant -> Observer): ``SliderPosition`` Z and ``TipDeflection`` w(L) in m,
  and ``Force`` F in N when the force shares the frame (the default);
* ``Force`` (Controller -> Observer), only when ``can.frames.force.id`` differs;
* ``Command`` (Controller -> Observer): ``Reset`` (re-initialize at ``ResetPosition``, m)
  and ``Mode`` (keep, event, periodic);
* ``Estimate1`` .. ``EstimateN`` (Observer -> Controller), consecutive identifiers:
  ``SliderPosition``, ``SliderVelocity``, ``TipDeflection``, ``Deflection1..`` (one per
  ``observer.points``), packed in that order, a new frame when the next signal does not fit;
* ``Status`` (Observer -> Controller): ``State``, ``Mode``, ``Cause`` in every frame and,
  multiplexed by ``Page``, the config hash and the reject, timeout and TX-failure counters.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Protocol

import cantools
from cantools.database import Message, Node, Signal
from cantools.database.can import Database
from cantools.database.can.formats.dbc.dbc_attribute import DbcAttribute
from cantools.database.can.formats.dbc.dbc_attribute_definition import DbcAttributeDefinition
from cantools.database.can.formats.dbc.dbc_specifics import DbcSpecifics
from cantools.database.conversion import BaseConversion

from codegen.errors import ConfigError

__all__ = [
    "CAN_KEYS",
    "CLASSIC_PAYLOAD",
    "E2E_BITS",
    "FD_LENGTHS",
    "MAX_SIGNAL_BITS",
    "NODE_CONTROLLER",
    "NODE_OBSERVER",
    "NODE_PLANT",
    "STATUS_PAGES",
    "CanConfig",
    "FaultConfig",
    "FrameConfig",
    "FrameLayout",
    "SignalLayout",
    "SignalRange",
    "build_database",
    "dbc_text",
    "frame_layout",
    "load_dbc",
    "parse_can",
]

CLASSIC_PAYLOAD = 8
"""Bytes of a classic CAN frame."""

FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
"""Payload lengths a CAN FD frame can have (DLC 0..15)."""

MAX_SIGNAL_BITS = 24
"""Widest raw value of a physical signal: every raw value is then exact in float32."""

E2E_BITS = 12
"""CRC (byte 0) and alive counter (low nibble of byte 1) open every frame."""

NODE_PLANT, NODE_CONTROLLER, NODE_OBSERVER = "Plant", "Controller", "Observer"
"""DBC nodes: the sensor I/O of the drive, the motion controller, this observer."""

MAX_11BIT_ID, MAX_29BIT_ID = 0x7FF, 0x1FFF_FFFF

CAN_KEYS = {"fd", "timeout_ms", "max_counter_delta", "status_cycle_ms", "frames", "signals",
            "fault"}
"""Keys of the ``can:`` section."""

_FRAME_KEYS = ("sensor", "force", "command", "estimate", "status")
_SIGNAL_KEYS = ("slider_position", "tip_deflection", "force", "slider_velocity", "deflection")

STATE_CHOICES = {0: "INIT", 1: "RUNNING", 2: "DEGRADED", 3: "FAULT"}
MODE_CHOICES = {1: "EVENT", 2: "PERIODIC"}
COMMAND_MODE_CHOICES = {0: "KEEP", 1: "EVENT", 2: "PERIODIC"}
CAUSE_CHOICES = {0: "NONE", 1: "TIMEOUT", 2: "INVALID_INPUT", 3: "INNOVATION", 4: "NON_FINITE"}
RESET_CHOICES = {0: "NONE", 1: "RESET"}
PAGE_CHOICES = {0: "IDENTITY", 1: "REJECTS_FORMAT", 2: "REJECTS_COUNTER",
                3: "REJECTS_CONTENT", 4: "SUPERVISION"}

STATUS_PAGES: tuple[tuple[tuple[str, int, str], ...], ...] = (
    (("ConfigHash", 32, "first 32 bits of the config hash (SHA-256, big-endian)"),),
    (("RejectedDlc", 16, "input frames rejected for their length or format"),
     ("RejectedCrc", 16, "input frames rejected for their E2E CRC")),
    (("RejectedRepeated", 16, "input frames rejected for a repeated alive counter"),
     ("RejectedJumped", 16, "input frames rejected for a counter jump > E2EMaxDeltaCounter")),
    (("RejectedRange", 16, "input frames rejected for a signal out of its [min, max]"),
     ("RejectedUnknownId", 16, "frames received with an identifier the observer does not use")),
    (("Timeouts", 16, "times the input went stale (no valid sample for GenMsgTimeoutTime)"),
     ("TxFailed", 16, "frames the port could not send")),
)
"""Status pages: (signal, bits, comment) of each ``Page`` value; counters saturate."""


class _SectionLike(Protocol):
    """The typed accessors of ``codegen.config._Section`` used here (no import cycle)."""

    def path(self, key: str) -> str: ...
    def has(self, key: str) -> bool: ...
    def section(self, key: str, allowed: set[str]) -> _SectionLike: ...
    def number(self, key: str, default: float | None, *, minimum: float | None = None,
               strict: bool = False, maximum: float | None = None) -> float: ...
    def integer(self, key: str, default: int, lo: int, hi: int) -> int: ...
    def require(self, key: str) -> Any: ...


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

    minimum: float
    maximum: float
    resolution: float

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

    id: int
    extended: bool
    data_id: int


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

    innovation_slider_position: float = 0.5
    innovation_tip_deflection: float = 0.05
    samples: int = 100


def _default_signals() -> dict[str, SignalRange]:
    return {
        "slider_position": SignalRange(-1.0, 1.0, 2e-6),
        "tip_deflection": SignalRange(-0.06, 0.06, 2e-6),
        "force": SignalRange(-300.0, 300.0, 0.01),
        "slider_velocity": SignalRange(-5.0, 5.0, 2e-4),
        "deflection": SignalRange(-0.06, 0.06, 2e-6),
    }


_DEFAULT_FRAMES = {
    "sensor": FrameConfig(0x100, False, 0x0101),
    "force": FrameConfig(0x100, False, 0x0101),
    "command": FrameConfig(0x080, False, 0x0103),
    "estimate": FrameConfig(0x200, False, 0x0110),
    "status": FrameConfig(0x300, False, 0x0120),
}
_SEPARATE_FORCE_DATA_ID = 0x0102


@dataclass(frozen=True)
class CanConfig:
    """The validated ``can:`` section (every key optional).

    Attributes
    ----------
    fd : bool
        CAN FD frames (up to 64 bytes) instead of classic CAN (8 bytes).
    timeout_ms : int
        An input sample older than this is stale: the application stops stepping.
    max_counter_delta : int
        Largest accepted alive-counter step (1..14).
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

    fd: bool = False
    timeout_ms: int = 10
    max_counter_delta: int = 2
    status_cycle_ms: int = 10
    frames: dict[str, FrameConfig] = field(default_factory=lambda: dict(_DEFAULT_FRAMES))
    signals: dict[str, SignalRange] = field(default_factory=_default_signals)
    fault: FaultConfig = field(default_factory=FaultConfig)

    @property
    def force_shared(self) -> bool:
        """The force travels in the sensor frame."""
        return self.frames["force"].id == self.frames["sensor"].id


@dataclass(frozen=True)
class SignalLayout:
    """One signal of a frame, as written to the DBC.

    Attributes
    ----------
    name : str
        DBC signal name (CamelCase, unique in its frame).
    start, length : int
        First bit (little-endian numbering) and width.
    signed : bool
        Two's complement raw value.
    scale : float
        Physical value of one raw step.
    minimum, maximum : float
        DBC ``[min|max]`` (physical).
    unit : str
        SI unit, ``""`` for counters and enumerations.
    comment : str
        DBC comment.
    choices : dict of int to str, optional
        Value table (``VAL_``).
    mux : str
        ``"M"`` for the multiplexer, ``"m<k>"`` for a signal on page k, else ``""``.
    """

    name: str
    start: int
    length: int
    signed: bool
    scale: float
    minimum: float
    maximum: float
    unit: str
    comment: str
    choices: dict[int, str] | None = None
    mux: str = ""


@dataclass(frozen=True)
class FrameLayout:
    """One frame, as written to the DBC.

    Attributes
    ----------
    role : str
        ``sensor``, ``force``, ``command``, ``estimate`` or ``status``.
    name : str
        DBC message name.
    frame_id : int
        CAN identifier.
    extended, fd : bool
        29-bit identifier; CAN FD frame.
    length : int
        Payload bytes (the only accepted DLC).
    data_id : int
        E2E data ID.
    cycle_ms : int or None
        ``GenMsgCycleTime`` (None: sent on event).
    timeout_ms : int or None
        ``GenMsgTimeoutTime`` of an input that is supervised.
    sender : str
        Transmitting node.
    receivers : tuple of str
        Receiving nodes.
    signals : tuple of SignalLayout
        In bit order.
    comment : str
        DBC comment.
    """

    role: str
    name: str
    frame_id: int
    extended: bool
    fd: bool
    length: int
    data_id: int
    cycle_ms: int | None
    timeout_ms: int | None
    sender: str
    receivers: tuple[str, ...]
    signals: tuple[SignalLayout, ...]
    comment: str


# --------------------------------------------------------------------------- parsing


def parse_can(sec: _SectionLike, points: tuple[float, ...], sample_time: float) -> CanConfig:
    """Validate the ``can:`` section (``sec``, already restricted to :data:`CAN_KEYS`).

    Parameters
    ----------
    sec : section
        The ``can`` mapping with the typed accessors of ``codegen.config``.
    points : tuple of float
        ``observer.points`` in m (their number sets the estimate frames).
    sample_time : float
        ``observer.sample_time`` in s (cycle time of inputs and estimates).

    Returns
    -------
    CanConfig
        Whose :func:`frame_layout` is known to succeed.

    Raises
    ------
    ConfigError
        For a bad value, overlapping identifiers or data IDs, a signal that does not fit
        its frame, or a resolution that cannot cover its range.
    """
    d = CanConfig()
    fd = _boolean(sec, "fd", d.fd)
    timeout_ms = sec.integer("timeout_ms", d.timeout_ms, 1, 60_000)
    if timeout_ms < sample_time * 1000.0:
        raise ConfigError(sec.path("timeout_ms"), f"{timeout_ms} ms is shorter than one sample",
                          f"at least observer.sample_time = {sample_time * 1000.0:g} ms "
                          "is allowed")
    config = CanConfig(
        fd=fd,
        timeout_ms=timeout_ms,
        max_counter_delta=sec.integer("max_counter_delta", d.max_counter_delta, 1, 14),
        status_cycle_ms=sec.integer("status_cycle_ms", d.status_cycle_ms, 1, 10_000),
        frames=_parse_frames(sec.section("frames", set(_FRAME_KEYS))),
        signals=_parse_signals(sec.section("signals", set(_SIGNAL_KEYS))),
        fault=_parse_fault(sec.section("fault", set(FaultConfig.__dataclass_fields__))),
    )
    layout = frame_layout(config, points, sample_time, prefix=sec.path(""))
    _check_unique(layout, sec.path(""))
    return config


def _boolean(sec: _SectionLike, key: str, default: bool) -> bool:
    value = sec.require(key) if sec.has(key) else default
    if not isinstance(value, bool):
        raise ConfigError(sec.path(key), f"is {value!r}", "true or false is allowed")
    return value


def _parse_frames(sec: _SectionLike) -> dict[str, FrameConfig]:
    frames = {}
    for role in ("sensor", "command", "estimate", "status"):
        frames[role] = _parse_frame(sec.section(role, {"id", "extended", "data_id"}),
                                    _DEFAULT_FRAMES[role])
    force_sec = sec.section("force", {"id", "extended", "data_id"})
    sensor = frames["sensor"]
    if force_sec.integer("id", sensor.id, 0, MAX_29BIT_ID) == sensor.id:
        for key in ("extended", "data_id"):
            if force_sec.has(key):
                raise ConfigError(force_sec.path(key), "is given for a force sharing the "
                                  "sensor frame", f"omitting it (the frame's {key} is "
                                  f"can.frames.sensor.{key}) is allowed")
        frames["force"] = sensor
    else:
        frames["force"] = _parse_frame(force_sec, FrameConfig(sensor.id, False,
                                                              _SEPARATE_FORCE_DATA_ID))
    return {role: frames[role] for role in _FRAME_KEYS}


def _parse_frame(sec: _SectionLike, default: FrameConfig) -> FrameConfig:
    extended = _boolean(sec, "extended", default.extended)
    frame_id = sec.integer("id", default.id, 0, MAX_29BIT_ID)
    if not extended and frame_id > MAX_11BIT_ID:
        raise ConfigError(sec.path("id"), f"0x{frame_id:X} does not fit an 11-bit identifier",
                          "0..0x7FF is allowed (or extended: true for 0..0x1FFFFFFF)")
    data_id = sec.integer("data_id", default.data_id, 0, 0xFFFF)
    return FrameConfig(id=frame_id, extended=extended, data_id=data_id)


def _parse_signals(sec: _SectionLike) -> dict[str, SignalRange]:
    defaults = _default_signals()
    signals = {}
    for key in _SIGNAL_KEYS:
        sub = sec.section(key, {"min", "max", "resolution"})
        d = defaults[key]
        lo = sub.number("min", d.minimum)
        hi = sub.number("max", d.maximum)
        if hi <= lo:
            raise ConfigError(sub.path("max"), f"{hi:g} is not above min = {lo:g}",
                              "max > min is allowed")
        resolution = sub.number("resolution", d.resolution, minimum=0.0, strict=True)
        signal = SignalRange(lo, hi, resolution)
        if signal.bits > MAX_SIGNAL_BITS:
            finest = max(abs(lo), abs(hi)) / ((1 << (MAX_SIGNAL_BITS - 1)) - 1)
            raise ConfigError(sub.path("resolution"), f"{resolution:g} needs {signal.bits} bits "
                              f"to cover [{lo:g}, {hi:g}]", f"a resolution >= {finest:.6g} "
                              f"(at most {MAX_SIGNAL_BITS} bits) is allowed")
        if resolution > hi - lo:
            raise ConfigError(sub.path("resolution"), f"{resolution:g} is coarser than the "
                              f"range [{lo:g}, {hi:g}]", f"a resolution <= {hi - lo:g} is allowed")
        signals[key] = signal
    return signals


def _parse_fault(sec: _SectionLike) -> FaultConfig:
    d = FaultConfig()
    return FaultConfig(
        innovation_slider_position=sec.number("innovation_slider_position",
                                              d.innovation_slider_position, minimum=0.0,
                                              strict=True),
        innovation_tip_deflection=sec.number("innovation_tip_deflection",
                                             d.innovation_tip_deflection, minimum=0.0,
                                             strict=True),
        samples=sec.integer("samples", d.samples, 1, 65_535),
    )


def _check_unique(layout: tuple[FrameLayout, ...], prefix: str) -> None:
    """Distinct identifiers (11- and 29-bit alike: tools key frames by number) and data IDs."""
    ids: dict[int, str] = {}
    data_ids: dict[int, str] = {}
    for frame in layout:
        role_path = f"{prefix}frames.{frame.role}"
        for table, value, key, what in ((ids, frame.frame_id, "id", "identifier"),
                                        (data_ids, frame.data_id, "data_id", "E2E data ID")):
            if value in table:
                raise ConfigError(f"{role_path}.{key}", f"0x{value:X} ({frame.name}) is already "
                                  f"the {what} of {table[value]}", f"a distinct {what} "
                                  "for every frame is allowed")
            table[value] = frame.name


# --------------------------------------------------------------------------- layout


def _physical(name: str, start: int, signal: SignalRange, unit: str,
              comment: str, mux: str = "") -> SignalLayout:
    return SignalLayout(name=name, start=start, length=signal.bits, signed=True,
                        scale=signal.resolution, minimum=signal.minimum,
                        maximum=signal.maximum, unit=unit, comment=comment, mux=mux)


def _enum(name: str, start: int, length: int, choices: dict[int, str], comment: str,
          mux: str = "") -> SignalLayout:
    return SignalLayout(name=name, start=start, length=length, signed=False, scale=1,
                        minimum=min(choices), maximum=max(choices), unit="", comment=comment,
                        choices=choices, mux=mux)


def _counter(name: str, start: int, length: int, comment: str, mux: str = "") -> SignalLayout:
    return SignalLayout(name=name, start=start, length=length, signed=False, scale=1,
                        minimum=0, maximum=(1 << length) - 1, unit="", comment=comment, mux=mux)


def _e2e_signals() -> list[SignalLayout]:
    return [_counter("CRC", 0, 8, "E2E CRC-8 SAE J1850 over E2EDataID (low byte first) and "
                     "bytes 1..len-1"),
            _counter("Counter", 8, 4, "E2E alive counter, +1 (mod 16) per frame sent")]


def _packed(signals: list[tuple[str, SignalRange, str, str]], start: int) -> list[SignalLayout]:
    """Signals placed one after the other from bit ``start``."""
    placed = []
    for name, signal, unit, comment in signals:
        placed.append(_physical(name, start, signal, unit, comment))
        start += signal.bits
    return placed


def _payload_length(bits: int, fd: bool) -> int:
    size = math.ceil(bits / 8)
    return next(n for n in FD_LENGTHS if n >= size) if fd else size


def _capacity(fd: bool) -> int:
    return 8 * (FD_LENGTHS[-1] if fd else CLASSIC_PAYLOAD)


def _cycle_ms(seconds: float) -> int:
    """``GenMsgCycleTime`` is whole milliseconds (at least 1)."""
    return max(1, round(seconds * 1000.0))


def frame_layout(can: CanConfig, points: tuple[float, ...], sample_time: float,
                 prefix: str = "can.") -> tuple[FrameLayout, ...]:
    """Place every frame and signal.

    Parameters
    ----------
    can : CanConfig
        The CAN map.
    points : tuple of float
        ``observer.points`` in m.
    sample_time : float
        ``observer.sample_time`` in s.
    prefix : str
        Key path of the ``can`` section in error messages.

    Returns
    -------
    tuple of FrameLayout
        Command, sensor, force (if separate), estimates, status.

    Raises
    ------
    ConfigError
        If the sensor frame cannot carry the force it is meant to share.
    """
    sig = can.signals
    frames = can.frames
    cycle = _cycle_ms(sample_time)
    fd = can.fd
    inputs = [("SliderPosition", sig["slider_position"], "m",
               "measured slider position Z (encoder)"),
              ("TipDeflection", sig["tip_deflection"], "m",
               "measured tip deflection w(L), relative to the slider")]
    force_signal = ("Force", sig["force"], "N", "force commanded to the slider, held until "
                    "the next sample")
    if can.force_shared:
        inputs.append(force_signal)
    sensor_bits = E2E_BITS + sum(s.bits for _, s, _, _ in inputs)
    if sensor_bits > _capacity(fd):
        raise ConfigError(f"{prefix}frames.force.id",
                          f"the force does not fit the shared sensor frame ({sensor_bits} of "
                          f"{_capacity(fd)} bits)", "a separate identifier for the force "
                          "frame, coarser resolutions or fd: true is allowed")

    def frame(role: str, name: str, cfg: FrameConfig, signals: list[SignalLayout],
              cycle_ms: int | None, timeout: bool, sender: str, receivers: tuple[str, ...],
              comment: str, frame_id: int | None = None, data_id: int | None = None,
              bits: int | None = None) -> FrameLayout:
        used = bits if bits is not None else max(s.start + s.length for s in signals)
        return FrameLayout(role=role, name=name,
                           frame_id=cfg.id if frame_id is None else frame_id,
                           extended=cfg.extended, fd=fd, length=_payload_length(used, fd),
                           data_id=cfg.data_id if data_id is None else data_id,
                           cycle_ms=cycle_ms, timeout_ms=can.timeout_ms if timeout else None,
                           sender=sender, receivers=receivers,
                           signals=tuple(sorted(signals, key=lambda s: s.start)),
                           comment=comment)

    observer = (NODE_OBSERVER,)
    controller = (NODE_CONTROLLER,)
    reset_position = _physical("ResetPosition", 16, sig["slider_position"], "m",
                               "slider position the observer is re-initialized at (Reset = 1)")
    command = frame("command", "Command", frames["command"], [
        *_e2e_signals(),
        _enum("Reset", 12, 1, RESET_CHOICES, "1: re-initialize the observer at ResetPosition"),
        _enum("Mode", 13, 2, COMMAND_MODE_CHOICES, "scheduling mode to switch to (0 keeps it)"),
        reset_position], None, False, NODE_CONTROLLER, observer,
        "commands to the observer, sent on event")
    sensor = frame("sensor", "Sensor", frames["sensor"], [*_e2e_signals(), *_packed(
        inputs, E2E_BITS)], cycle, True, NODE_PLANT, observer,
        "measurements of sample k" + (" and the force held over [k, k+1)"
                                      if can.force_shared else ""))
    layout = [command, sensor]
    if not can.force_shared:
        layout.append(frame("force", "Force", frames["force"], [
            *_e2e_signals(), *_packed([force_signal], E2E_BITS)], cycle, True,
            NODE_CONTROLLER, observer, "force held over [k, k+1)"))
    layout += _estimate_frames(can, points, cycle, frame)
    layout.append(frame("status", "Status", frames["status"], _status_signals(),
                        can.status_cycle_ms, False, NODE_OBSERVER, controller,
                        "observer state and diagnostics; Page cycles through "
                        + ", ".join(f"{k} {v}" for k, v in PAGE_CHOICES.items()),
                        bits=64))
    return tuple(layout)


def _estimate_frames(can: CanConfig, points: tuple[float, ...], cycle: int,
                     frame: Any) -> list[FrameLayout]:
    sig = can.signals
    outputs = [("SliderPosition", sig["slider_position"], "m", "estimated slider position"),
               ("SliderVelocity", sig["slider_velocity"], "m/s", "estimated slider velocity"),
               ("TipDeflection", sig["tip_deflection"], "m",
                "estimated tip deflection w(L), relative to the slider")]
    outputs += [(f"Deflection{i + 1}", sig["deflection"], "m",
                 f"estimated deflection w(x) at x = {x:g} m from the clamp")
                for i, x in enumerate(points)]
    groups: list[list[tuple[str, SignalRange, str, str]]] = [[]]
    used = E2E_BITS
    for output in outputs:
        if used + output[1].bits > _capacity(can.fd):
            groups.append([])
            used = E2E_BITS
        groups[-1].append(output)
        used += output[1].bits
    cfg = can.frames["estimate"]
    return [frame("estimate", f"Estimate{k + 1}", cfg, [*_e2e_signals(), *_packed(
                  group, E2E_BITS)], cycle, False, NODE_OBSERVER, (NODE_CONTROLLER,),
                  f"estimate part {k + 1} of {len(groups)}, read after the step of sample k "
                  "(x[k+1])", frame_id=cfg.id + k, data_id=cfg.data_id + k)
            for k, group in enumerate(groups)]


def _status_signals() -> list[SignalLayout]:
    signals = [*_e2e_signals(),
               _enum("State", 12, 4, STATE_CHOICES, "INIT: no step yet; RUNNING; DEGRADED: "
                     "stale or invalid input; FAULT: innovation bound or non-finite value "
                     "(latched until Command Reset)"),
               _enum("Page", 16, 4, PAGE_CHOICES, "multiplexer: which counters follow",
                     mux="M"),
               _enum("Mode", 20, 2, MODE_CHOICES, "scheduling mode"),
               _enum("Cause", 24, 8, CAUSE_CHOICES, "reason of the last DEGRADED or FAULT")]
    for page, fields in enumerate(STATUS_PAGES):
        start = 32
        for name, bits, comment in fields:
            signals.append(_counter(name, start, bits, comment, mux=f"m{page}"))
            start += bits
    return signals


# --------------------------------------------------------------------------- DBC


def _definitions() -> OrderedDict[str, DbcAttributeDefinition]:
    definitions: OrderedDict[str, DbcAttributeDefinition] = OrderedDict()
    for name, kind, type_name, default, lo, hi in (
            ("BusType", None, "STRING", "CAN", None, None),
            ("DBName", None, "STRING", "", None, None),
            ("E2EDataID", "BO_", "INT", 0, 0, 0xFFFF),
            ("E2EMaxDeltaCounter", "BO_", "INT", 0, 0, 14),
            ("GenMsgTimeoutTime", "BO_", "INT", 0, 0, 65_535)):
        definitions[name] = DbcAttributeDefinition(name, default_value=default, kind=kind,
                                                   type_name=type_name, minimum=lo, maximum=hi)
    return definitions


def _dbc_signal(s: SignalLayout) -> Signal:
    multiplexed = s.mux.startswith("m")
    return Signal(
        s.name, s.start, s.length, byte_order="little_endian", is_signed=s.signed,
        conversion=BaseConversion.factory(scale=s.scale, offset=0, choices=s.choices,
                                          is_float=False),
        minimum=s.minimum, maximum=s.maximum, unit=s.unit or None, comment=s.comment,
        is_multiplexer=s.mux == "M",
        multiplexer_ids=[int(s.mux[1:])] if multiplexed else None,
        multiplexer_signal="Page" if multiplexed else None)


def build_database(layout: tuple[FrameLayout, ...], name: str,
                   max_counter_delta: int) -> Database:
    """The cantools database of a frame layout.

    Parameters
    ----------
    layout : tuple of FrameLayout
        From :func:`frame_layout`.
    name : str
        Config name (``DBName``).
    max_counter_delta : int
        ``E2EMaxDeltaCounter`` of the received frames.

    Returns
    -------
    Database
        Messages in layout order; attributes ``E2EDataID`` (every frame),
        ``E2EMaxDeltaCounter`` (received frames), ``GenMsgTimeoutTime`` (supervised inputs),
        ``GenMsgCycleTime`` (cyclic frames), ``BusType`` and ``DBName``.
    """
    definitions = _definitions()
    fd = any(frame.fd for frame in layout)

    def attribute(key: str, value: int | str) -> DbcAttribute:
        return DbcAttribute(value, definitions[key])

    messages = []
    for frame in layout:
        attributes: OrderedDict[str, DbcAttribute] = OrderedDict()
        attributes["E2EDataID"] = attribute("E2EDataID", frame.data_id)
        if NODE_OBSERVER in frame.receivers:
            attributes["E2EMaxDeltaCounter"] = attribute("E2EMaxDeltaCounter", max_counter_delta)
        if frame.timeout_ms is not None:
            attributes["GenMsgTimeoutTime"] = attribute("GenMsgTimeoutTime", frame.timeout_ms)
        signals = [_dbc_signal(s) for s in frame.signals]
        for signal in signals:
            signal.receivers.extend(frame.receivers)
        messages.append(Message(
            frame.frame_id, frame.name, frame.length, signals, comment=frame.comment,
            senders=[frame.sender], cycle_time=frame.cycle_ms,
            dbc_specifics=DbcSpecifics(attributes=attributes),
            is_extended_frame=frame.extended, is_fd=frame.fd, sort_signals=None))
    nodes = [Node(NODE_PLANT, comment="drive I/O: slider encoder and tip deflection sensor"),
             Node(NODE_CONTROLLER, comment="motion controller: force, commands"),
             Node(NODE_OBSERVER, comment=f"{name} vibration observer (tflm-codegen)")]
    database_attributes: OrderedDict[str, DbcAttribute] = OrderedDict()
    database_attributes["BusType"] = DbcAttribute("CAN FD" if fd else "CAN",
                                                  definitions["BusType"])
    database_attributes["DBName"] = DbcAttribute(name, definitions["DBName"])
    return Database(messages=messages, nodes=nodes, version="",
                    dbc_specifics=DbcSpecifics(attributes=database_attributes,
                                               attribute_definitions=definitions),
                    sort_signals=None)


def dbc_text(layout: tuple[FrameLayout, ...], name: str, max_counter_delta: int) -> str:
    """The DBC file of a frame layout (cantools' writer; deterministic)."""
    return build_database(layout, name, max_counter_delta).as_dbc_string(sort_signals=None)


def load_dbc(text: str) -> Database:
    """Parse DBC text with cantools in strict mode (overlapping signals are errors)."""
    return cantools.database.load_string(text, database_format="dbc", strict=True,
                                         sort_signals=None)
