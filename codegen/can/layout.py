"""The frame layout of the CAN map: every frame and signal, bit positions computed here.

Data flows config -> :class:`~tflm_codegen.can.settings.CanConfig` (validated by
:func:`tflm_codegen.config.can.parse_can`) -> frame layout (:func:`frame_layout`, bit
positions computed here and nowhere else) -> cantools
:class:`~cantools.database.can.Database` (:func:`tflm_codegen.can.dbc.build_database`) ->
DBC text (:func:`tflm_codegen.can.dbc.dbc_text`). Everything downstream (the cantools C
codecs, the C application, the Python codec of :mod:`tflm_codegen.firmware_sim.hil.can_codec`)
reads the layout back from that DBC text, which is the single source of truth of the layout
and of the E2E parameters.

Frames (little-endian "Intel" signals; signed raw integers with scale = resolution and
offset 0; every frame is E2E protected, see :mod:`tflm_codegen.can.e2e`):

* ``Sensor`` (Plant -> Observer): ``SliderPosition`` Z and ``TipDeflection`` w(L) in m,
  and ``Force`` F in N when the force shares the frame (the default);
* ``ForceCommand`` (Controller -> Observer): ``Force``, only when ``can.frames.force.id``
  differs from the sensor's;
* ``Command`` (Controller -> Observer): ``Reset`` (re-initialize at ``ResetPosition``, m)
  and ``Mode`` (keep, event, periodic);
* ``Estimate1`` .. ``EstimateN`` (Observer -> Controller), consecutive identifiers:
  ``EstSliderPosition``, ``EstSliderVelocity``, ``EstTipDeflection``, ``EstDeflection1..``
  (one per ``observer.points``) and ``EstStep`` (how the step that produced the estimate
  used its sample: UPDATE, PREDICT, RESTART), packed in that order, a new frame when the
  next signal does not fit. Their alive counter is not a transmission count: it is the
  ``SensorCounter`` of the sample the estimate answers (x̂[k+1] after sample k), so every
  frame says which sample it belongs to;
* ``Status`` (Observer -> Controller): ``State``, ``StatusMode``, ``Cause`` in every frame
  and, multiplexed by ``Page``, the config hash and the reject, timeout and TX-failure
  counters.

Every signal name is unique across the DBC (AUTOSAR tools address signals by name alone,
e.g. canmatrix's ARXML export): the E2E header of frame ``F`` is ``FCRC`` and ``FCounter``
(:func:`crc_signal`, :func:`counter_signal`), the estimates carry the prefix ``Est``
(:data:`ESTIMATE_PREFIX`) and the status frame's mode is ``StatusMode``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from tflm_codegen.can.settings import CanConfig, FrameConfig, SignalRange
from tflm_codegen.errors import ConfigError

__all__ = [
    "CAUSE_CHOICES",
    "CLASSIC_PAYLOAD",
    "COMMAND_MODE_CHOICES",
    "E2E_BITS",
    "ESTIMATE_PREFIX",
    "FD_LENGTHS",
    "MODE_CHOICES",
    "NODE_CONTROLLER",
    "NODE_OBSERVER",
    "NODE_PLANT",
    "PAGE_CHOICES",
    "RESET_CHOICES",
    "STATE_CHOICES",
    "STATUS_PAGES",
    "STEP_CHOICES",
    "STEP_SIGNAL",
    "FrameLayout",
    "SignalLayout",
    "counter_signal",
    "crc_signal",
    "frame_layout",
]

CLASSIC_PAYLOAD = 8
"""Bytes of a classic CAN frame."""

ESTIMATE_PREFIX = "Est"
"""Prefix of the estimate signals (``EstSliderPosition`` .. ``EstDeflection<k>``)."""

FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
"""Payload lengths a CAN FD frame can have (DLC 0..15)."""

E2E_BITS = 12
"""CRC (byte 0) and alive counter (low nibble of byte 1) open every frame."""

NODE_PLANT, NODE_CONTROLLER, NODE_OBSERVER = "Plant", "Controller", "Observer"
"""DBC nodes: the sensor I/O of the drive, the motion controller, this observer."""

STATE_CHOICES = {0: "INIT", 1: "RUNNING", 2: "DEGRADED", 3: "FAULT"}
MODE_CHOICES = {1: "EVENT", 2: "PERIODIC"}
COMMAND_MODE_CHOICES = {0: "KEEP", 1: "EVENT", 2: "PERIODIC"}
CAUSE_CHOICES = {0: "NONE", 1: "TIMEOUT", 2: "INVALID_INPUT", 3: "INNOVATION", 4: "NON_FINITE",
                 5: "LOST_SAMPLES"}
STEP_CHOICES = {0: "UPDATE", 1: "PREDICT", 2: "RESTART"}
"""``EstStep``: the sample's measurements corrected the estimate (UPDATE); they were missing,
a time update with the held force stood in (PREDICT); the observer was re-initialised at the
sample's slider position and then updated with it (RESTART)."""
STEP_SIGNAL = f"{ESTIMATE_PREFIX}Step"
"""Name of the estimate frames' step-kind signal (:data:`STEP_CHOICES`)."""
RESET_CHOICES = {0: "NONE", 1: "RESET"}
PAGE_CHOICES = {0: "IDENTITY", 1: "REJECTS_FORMAT", 2: "REJECTS_COUNTER",
                3: "REJECTS_CONTENT", 4: "SUPERVISION", 5: "SAMPLE_ORDER", 6: "SAMPLE_GAPS"}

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
    (("RejectedLate", 16, "input frames rejected for a counter behind the last accepted one "
      "(reordered or late on the bus)"),
     ("LateSamples", 16, "sensor samples that came after the observer had predicted past them "
      "(periodic deadline)")),
    (("PredictedSamples", 16, "predict-only steps: samples missing in a bridged counter gap or "
      "at their deadline"),
     ("Restarts", 16, "re-initialisations at a sample's slider position after a timeout or a "
      "gap past E2EMaxDeltaCounter")),
)
"""Status pages: (signal, bits, comment) of each ``Page`` value; counters saturate."""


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


def crc_signal(frame: str) -> str:
    """Name of the E2E CRC signal of ``frame`` (bits 0..7), e.g. ``SensorCRC``."""
    return f"{frame}CRC"


def counter_signal(frame: str) -> str:
    """Name of the E2E alive counter signal of ``frame`` (bits 8..11), e.g. ``SensorCounter``."""
    return f"{frame}Counter"


def _e2e_signals(frame: str,
                 counter: str = "E2E alive counter, +1 (mod 16) per frame sent"
                 ) -> list[SignalLayout]:
    return [_counter(crc_signal(frame), 0, 8, "AUTOSAR E2E profile 2 CRC-8H2F over bytes "
                     "1..len-1 and E2EDataIDList[counter]"),
            _counter(counter_signal(frame), 8, 4, counter)]


_ESTIMATE_COUNTER = ("E2E alive counter: the SensorCounter of the sample this estimate "
                     "answers (x[k+1] after sample k); +1 per sample")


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
        *_e2e_signals("Command"),
        _enum("Reset", 12, 1, RESET_CHOICES, "1: re-initialize the observer at ResetPosition"),
        _enum("Mode", 13, 2, COMMAND_MODE_CHOICES, "scheduling mode to switch to (0 keeps it)"),
        reset_position], None, False, NODE_CONTROLLER, observer,
        "commands to the observer, sent on event")
    sensor = frame("sensor", "Sensor", frames["sensor"], [*_e2e_signals("Sensor"), *_packed(
        inputs, E2E_BITS)], cycle, True, NODE_PLANT, observer,
        "measurements of sample k" + (" and the force held over [k, k+1)"
                                      if can.force_shared else ""))
    layout = [command, sensor]
    if not can.force_shared:
        layout.append(frame("force", "ForceCommand", frames["force"], [
            *_e2e_signals("ForceCommand"), *_packed([force_signal], E2E_BITS)], cycle, True,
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
    est = ESTIMATE_PREFIX
    outputs = [(f"{est}SliderPosition", sig["slider_position"], "m",
                "estimated slider position"),
               (f"{est}SliderVelocity", sig["slider_velocity"], "m/s",
                "estimated slider velocity"),
               (f"{est}TipDeflection", sig["tip_deflection"], "m",
                "estimated tip deflection w(L), relative to the slider")]
    outputs += [(f"{est}Deflection{i + 1}", sig["deflection"], "m",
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
    step_bits = max(STEP_CHOICES).bit_length()
    if used + step_bits > _capacity(can.fd):
        groups.append([])
        used = E2E_BITS
    step = _enum(STEP_SIGNAL, used, step_bits, STEP_CHOICES,
                 "UPDATE: the sample's measurements corrected the estimate; PREDICT: they were "
                 "missing (a time update with the held force); RESTART: re-initialised at the "
                 "sample's slider position, then updated")
    cfg = can.frames["estimate"]
    return [frame("estimate", f"Estimate{k + 1}", cfg,
                  [*_e2e_signals(f"Estimate{k + 1}", _ESTIMATE_COUNTER),
                   *_packed(group, E2E_BITS), *([step] if k == len(groups) - 1 else [])],
                  cycle, False, NODE_OBSERVER, (NODE_CONTROLLER,),
                  f"estimate part {k + 1} of {len(groups)}, read after the step of sample k "
                  "(x[k+1])", frame_id=cfg.id + k, data_id=cfg.data_id + k)
            for k, group in enumerate(groups)]


def _status_signals() -> list[SignalLayout]:
    signals = [*_e2e_signals("Status"),
               _enum("State", 12, 4, STATE_CHOICES, "INIT: no step yet; RUNNING; DEGRADED: "
                     "stale, invalid or lost input; FAULT: innovation bound or non-finite value "
                     "(latched until Command Reset)"),
               _enum("Page", 16, 4, PAGE_CHOICES, "multiplexer: which counters follow",
                     mux="M"),
               _enum("StatusMode", 20, 2, MODE_CHOICES, "scheduling mode"),
               _enum("Cause", 24, 8, CAUSE_CHOICES, "reason of the last DEGRADED or FAULT")]
    for page, fields in enumerate(STATUS_PAGES):
        start = 32
        for name, bits, comment in fields:
            signals.append(_counter(name, start, bits, comment, mux=f"m{page}"))
            start += bits
    return signals
