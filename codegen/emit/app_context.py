"""The CAN application's template context, and the CAN part of the output folder.

:func:`app_context` is the view-model of ``templates/app.in.{h,c}`` and the CAN ports, data and
no C code: frames as :class:`RxFrame`/:class:`TxFrame` (identifiers, flags and data IDs as C
literals, the signals the application decodes or encodes), the templates loop over them to
write the rx/tx tables, the decode and send functions. Like the codecs
(:mod:`tflm_codegen.emit.can_codecs`) it reads the layout from the DBC as parsed back,
never from the config.
"""

from __future__ import annotations

from dataclasses import dataclass

from cantools.database.can import Database, Message
from cantools.database.can.c_source import camel_to_snake_case

from tflm_codegen.can.dbc import dbc_text, load_dbc, message_attribute, message_data_id_list
from tflm_codegen.can.e2e import crc8_table, late_window
from tflm_codegen.can.layout import (
    CAUSE_CHOICES,
    ESTIMATE_PREFIX,
    MODE_CHOICES,
    STATE_CHOICES,
    STATUS_PAGES,
    STEP_SIGNAL,
    counter_signal,
    crc_signal,
    frame_layout,
)
from tflm_codegen.config.document import Config
from tflm_codegen.emit.c_literals import format_float32
from tflm_codegen.emit.can_codecs import (
    CantoolsOutputError,
    codec_sources,
    used_codec_identifiers,
)

__all__ = ["Frame", "RxFrame", "RxSignal", "TxFrame", "TxSignal", "app_context", "can_files",
           "codec_files"]


_RX_FIELDS = {"SliderPosition": "slider_pos", "TipDeflection": "tip_deflection",
              "Force": "force"}
"""Received signal -> ``<name>_app_t`` member that holds its latest valid value."""

_TX_FIELDS = {f"{ESTIMATE_PREFIX}SliderPosition": "slider_pos",
              f"{ESTIMATE_PREFIX}SliderVelocity": "slider_vel",
              f"{ESTIMATE_PREFIX}TipDeflection": "tip_deflection"}
"""Estimate signal -> ``<name>_estimate_t`` member (``EstDeflection<k>``: deflection[k-1])."""

_DEFLECTION = f"{ESTIMATE_PREFIX}Deflection"

_RX_KINDS = {"Command": "COMMAND", "Sensor": "SENSOR", "ForceCommand": "FORCE"}
"""Received frames in the order of the rx specs -> ``<NAME>_APP_KIND_<kind>``."""

QUEUE_LEN = 32
"""Sensor samples the mailbox holds between two takes (and the task between two uses): a
task that runs late by up to 31 sample times loses none and then answers every one of them
in order (as many as the SocketCAN port reads in one call; host tests showed the task of a
loaded PC held up 24 sample times, which the 8 of before turned into a gap)."""

DEADLINE_SAMPLES = 2
"""Periodic mode: the next sample is overdue this many sample times after the previous one
arrived (one period of grace for jitter up to ±T/2), then every further period."""


@dataclass(frozen=True)
class RxSignal:
    """A received signal the application decodes (``<name>_app_input_t`` member ``field``)."""

    name: str
    """DBC name, e.g. ``SliderPosition``."""
    c_name: str
    """Its member of the cantools struct (snake case), e.g. ``slider_position``."""
    field: str
    """``<name>_app_input_t`` member that takes its decoded value, e.g. ``slider_pos``."""


@dataclass(frozen=True)
class TxSignal:
    """A sent signal of an estimate frame: an estimate, or the step kind."""

    c_name: str
    """Its member of the cantools struct (snake case)."""
    estimate: str | None
    """``<name>_estimate_t`` member it encodes (``deflection[0]``), None for the step kind."""


@dataclass(frozen=True)
class Frame:
    """View of one DBC message for the templates: identifiers as C literals, no C code."""

    name: str
    """DBC name, e.g. ``Sensor``."""
    c_name: str
    """Snake case, as in the codec identifiers ``<name>_can_<c_name>_*``."""
    id_hex: str
    """Frame identifier in hex without suffix (comments), e.g. ``0x100``."""
    flags: str
    """C constant expression of its format flags, e.g. ``TFLM_FRAME_FD`` or ``0u``."""
    length: int
    """Payload bytes."""
    data_id: str
    """16-bit E2E data ID in hex (comments), e.g. ``0x0101``."""
    data_ids: str
    """Its AUTOSAR E2E profile 2 DataIDList (DBC ``E2EDataIDList``) as a C initializer,
    ``{0x71u, 0x5Eu, ...}`` (16 entries, one per counter value)."""


@dataclass(frozen=True)
class RxFrame(Frame):
    """A received frame: its kind and the signals the application decodes."""

    kind: str
    """``COMMAND``, ``SENSOR`` or ``FORCE`` (``<NAME>_APP_KIND_<kind>``)."""
    signals: tuple[RxSignal, ...]
    """The decoded signals, in DBC order."""

    @property
    def has_sensor(self) -> bool:
        """Whether the frame carries the sensor sample (its slider position)."""
        return any(s.name == "SliderPosition" for s in self.signals)

    @property
    def has_force(self) -> bool:
        """Whether the frame carries the force command."""
        return any(s.name == "Force" for s in self.signals)


@dataclass(frozen=True)
class TxFrame(Frame):
    """A sent frame: its place in the tx specs and, for an estimate frame, its signals."""

    index: int
    """Its index in the tx specs."""
    crc: str
    """Cantools struct member of its CRC signal."""
    counter: str
    """Cantools struct member of its alive-counter signal."""
    signals: tuple[TxSignal, ...]
    """An estimate frame's signals besides CRC and counter, in DBC order (Status: none)."""

    @property
    def has_step(self) -> bool:
        """Whether the frame carries the step kind (``EstStep``)."""
        return any(s.estimate is None for s in self.signals)


def _frame_fields(message: Message, NAME: str) -> tuple[str, str, str, str, int, str, str]:
    """The :class:`Frame` fields of ``message``, in order (its E2E bits checked)."""
    crc = message.get_signal_by_name(crc_signal(message.name))
    counter = message.get_signal_by_name(counter_signal(message.name))
    if (crc.start, crc.length, counter.start, counter.length) != (0, 8, 8, 4):
        raise CantoolsOutputError(f"{message.name}: its CRC must be bits 0..7 and its "
                                  "counter bits 8..11 (tflm_codegen.can.e2e)")
    flags = [f"{NAME}_FRAME_EXTENDED" if message.is_extended_frame else "",
             f"{NAME}_FRAME_FD" if message.is_fd else ""]
    return (message.name, camel_to_snake_case(message.name), f"0x{message.frame_id:X}",
            " | ".join(filter(None, flags)) or "0u", message.length,
            f"0x{message_attribute(message, 'E2EDataID'):04X}",
            "{" + ", ".join(f"0x{d:02X}u" for d in message_data_id_list(message)) + "}")


def _rx_frame(message: Message, NAME: str) -> RxFrame:
    signals = tuple(RxSignal(s.name, camel_to_snake_case(s.name), _RX_FIELDS[s.name])
                    for s in message.signals if s.name in _RX_FIELDS)
    return RxFrame(*_frame_fields(message, NAME), kind=_RX_KINDS[message.name], signals=signals)


def _estimate_member(signal_name: str) -> str | None:
    """``<name>_estimate_t`` member of an estimate signal (None: the step kind)."""
    if signal_name == STEP_SIGNAL:
        return None
    if signal_name.startswith(_DEFLECTION):
        return f"deflection[{int(signal_name[len(_DEFLECTION):]) - 1}]"
    return _TX_FIELDS[signal_name]


def _tx_frame(message: Message, NAME: str, index: int) -> TxFrame:
    crc, counter = crc_signal(message.name), counter_signal(message.name)
    estimate = message.name.startswith("Estimate")   # Status: the app encodes it itself
    signals = tuple(TxSignal(camel_to_snake_case(s.name), _estimate_member(s.name))
                    for s in message.signals if estimate and s.name not in (crc, counter))
    return TxFrame(*_frame_fields(message, NAME), index=index, crc=camel_to_snake_case(crc),
                   counter=camel_to_snake_case(counter), signals=signals)


def _frames(db: Database, NAME: str) -> tuple[list[RxFrame], list[TxFrame]]:
    """(received frames in the order of the rx specs, sent frames: estimates then Status)."""
    messages = {m.name: m for m in db.messages}
    rx = [_rx_frame(messages[n], NAME) for n in _RX_KINDS if n in messages]
    sent = [m for n, m in messages.items() if n.startswith("Estimate")] + [messages["Status"]]
    return rx, [_tx_frame(m, NAME, i) for i, m in enumerate(sent)]


def app_context(db: Database, config: Config) -> dict[str, object]:
    """Values and view-model objects of ``app.in.h``, ``app.in.c``, ``port.in.h`` and the
    ports.

    Parameters
    ----------
    db : Database
        The parsed ``<name>.dbc``.
    config : Config
        For the settings that are not layout: fault bounds, sample time, config hash.

    Returns
    -------
    dict of str to object
        Sorted by key: strings and integers, ``rx_frames``/``decoded_frames`` (the received
        frames, those besides Command; :class:`RxFrame`), ``tx_frames``/``estimate_frames``
        (the sent frames, those besides Status; :class:`TxFrame`), ``crc_table`` (C
        literals), ``states``, ``scheduling_modes`` and ``causes`` ((value, name) pairs of
        the Status frame's State, Mode and Cause signals: the C enums and the DBC value
        tables are one list).
    """
    name, NAME = config.name, config.name.upper()
    rx, tx = _frames(db, NAME)
    fd = any(m.is_fd for m in db.messages)
    sensor = db.get_message_by_name("Sensor")
    max_delta = message_attribute(sensor, "E2EMaxDeltaCounter")
    status_period = db.get_message_by_name("Status").cycle_time
    assert status_period is not None, "the layout gives the Status frame a cycle time (ms)"
    sample_period_us = round(config.observer.sample_time * 1e6)
    fault = config.can.fault
    context: dict[str, object] = {
        "name": name,
        "NAME": NAME,
        "fd": fd,
        "frame_max_len": 64 if fd else 8,
        "bus": "CAN FD" if fd else "classic CAN",
        "nrx": len(rx),
        "ntx": len(tx),
        "status_index": len(tx) - 1,
        "rx_frames": rx,
        "decoded_frames": [f for f in rx if f.kind != "COMMAND"],
        "tx_frames": tx,
        "estimate_frames": tx[:-1],
        "status_pages": len(STATUS_PAGES),
        "crc_table": [f"0x{v:02X}u" for v in crc8_table()],
        "config_hash32": f"0x{config.config_hash[:8].upper()}u",
        "timeout_us": message_attribute(sensor, "GenMsgTimeoutTime") * 1000,
        "max_counter_delta": max_delta,
        "max_gap": max_delta - 1,
        "late_window": late_window(max_delta),
        "queue_len": QUEUE_LEN,
        "deadline_us": DEADLINE_SAMPLES * sample_period_us,
        "status_period_us": status_period * 1000,
        "sample_period_us": sample_period_us,
        "innovation_slider": format_float32(fault.innovation_slider_position),
        "innovation_tip": format_float32(fault.innovation_tip_deflection),
        "fault_samples": fault.samples,
        "causes": list(CAUSE_CHOICES.items()),
        "states": list(STATE_CHOICES.items()),
        "scheduling_modes": list(MODE_CHOICES.items()),
    }
    return dict(sorted(context.items()))


def can_files(config: Config) -> tuple[Database, dict[str, bytes], dict[str, object]]:
    """The CAN map of the output folder and the template context of the application.

    Parameters
    ----------
    config : Config
        Validated config (its ``can`` map is known to lay out).

    Returns
    -------
    db : Database
        ``<name>.dbc`` as parsed back (the codecs, :func:`codec_files`, read it).
    files : dict of str to bytes
        ``<name>.dbc``.
    context : dict of str to object
        :func:`app_context` of the DBC as parsed back.
    """
    layout = frame_layout(config.can, config.observer.points, config.observer.sample_time)
    text = dbc_text(layout, config.name, config.can.max_counter_delta)
    db = load_dbc(text)
    return db, {f"{config.name}.dbc": text.encode()}, app_context(db, config)


def codec_files(db: Database, name: str, app_source: str) -> dict[str, bytes]:
    """``<name>_can.h`` and ``<name>_can.c``: the cantools codecs ``app_source`` calls."""
    used = used_codec_identifiers(f"{name}_can", [app_source])
    header, source = codec_sources(db, name, used)
    return {f"{name}_can.h": header.encode(), f"{name}_can.c": source.encode()}
