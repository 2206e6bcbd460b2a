"""The CAN application's template context, and the CAN part of the output folder.

:func:`app_context` is the view-model of ``templates/app.in.{h,c}``: identifiers, lengths,
data IDs and the per-frame C fragments (unpack, range check and assignment of each received
frame, clamp and encode of each estimate frame) as plain strings. Like the codecs
(:mod:`tflm_codegen.emit.can_codecs`) it reads the layout from the DBC as parsed back,
never from the config.
"""

from __future__ import annotations

from dataclasses import dataclass

from cantools.database.can import Database, Message
from cantools.database.can.c_source import camel_to_snake_case

from tflm_codegen.can.dbc import dbc_text, load_dbc, message_attribute
from tflm_codegen.can.e2e import crc8_table, late_window
from tflm_codegen.can.layout import (
    CAUSE_CHOICES,
    ESTIMATE_PREFIX,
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

__all__ = ["app_context", "can_files", "codec_files"]


_RX_FIELDS = {"SliderPosition": "slider_pos", "TipDeflection": "tip_deflection",
              "Force": "force"}
"""Received signal -> ``<name>_app_t`` member that holds its latest valid value."""

_TX_FIELDS = {f"{ESTIMATE_PREFIX}SliderPosition": "e->slider_pos",
              f"{ESTIMATE_PREFIX}SliderVelocity": "e->slider_vel",
              f"{ESTIMATE_PREFIX}TipDeflection": "e->tip_deflection"}
"""Estimate signal -> ``<name>_estimate_t`` expression (``EstDeflection<k>``:
deflection[k-1])."""

_DEFLECTION = f"{ESTIMATE_PREFIX}Deflection"

QUEUE_LEN = 32
"""Sensor samples the mailbox holds between two takes (and the task between two uses): a
task that runs late by up to 31 sample times loses none and then answers every one of them
in order (as many as the SocketCAN port reads in one call; host tests showed the task of a
loaded PC held up 24 sample times, which the 8 of before turned into a gap)."""

DEADLINE_SAMPLES = 2
"""Periodic mode: the next sample is overdue this many sample times after the previous one
arrived (one period of grace for jitter up to ±T/2), then every further period."""


@dataclass(frozen=True)
class _Frame:
    """View of one DBC message for the templates."""

    message: Message
    c_name: str
    NAME: str

    @property
    def flags(self) -> str:
        parts = [f"{self.NAME}_FRAME_EXTENDED" if self.message.is_extended_frame else "",
                 f"{self.NAME}_FRAME_FD" if self.message.is_fd else ""]
        return " | ".join(p for p in parts if p) or "0u"

    @property
    def data_id(self) -> int:
        return message_attribute(self.message, "E2EDataID")


def _frames(db: Database, name: str) -> dict[str, _Frame]:
    for message in db.messages:
        crc = message.get_signal_by_name(crc_signal(message.name))
        counter = message.get_signal_by_name(counter_signal(message.name))
        if (crc.start, crc.length, counter.start, counter.length) != (0, 8, 8, 4):
                raise CantoolsOutputError(f"{message.name}: its CRC must be bits 0..7 and its "
                                      "counter bits 8..11 (tflm_codegen.can.e2e)")
    return {m.name: _Frame(m, camel_to_snake_case(m.name), name.upper()) for m in db.messages}


def _decode_function(frame: _Frame, name: str) -> str:
    """``<name>_app_decode_<frame>``: unpack, decode and range-check the received signals."""
    db = f"{name}_can_{frame.c_name}"
    signals = [s for s in frame.message.signals if s.name in _RX_FIELDS]
    checks = "\n           && ".join(
        f"{db}_{camel_to_snake_case(s.name)}_is_in_range(m.{camel_to_snake_case(s.name)})"
        for s in signals)
    stores = "".join(f"    in->{_RX_FIELDS[s.name]} = {db}_{camel_to_snake_case(s.name)}"
                     f"_decode(m.{camel_to_snake_case(s.name)});\n" for s in signals)
    names = {s.name for s in signals}
    flags = (f"    in->has_sensor = {'true' if 'SliderPosition' in names else 'false'};\n"
             f"    in->has_force = {'true' if 'Force' in names else 'false'};\n")
    return (f"/* {frame.message.name}: {', '.join(s.name for s in signals)}. */\n"
            f"static bool {name}_app_decode_{frame.c_name}(const {name}_frame_t *frame,\n"
            f"    {name}_app_input_t *in)\n{{\n"
            f"    struct {db}_t m;\n"
            f"    (void){db}_unpack(&m, frame->data, frame->len);\n"
            f"{stores}{flags}    return {checks};\n}}\n")


def _tx_expression(signal_name: str) -> str:
    if signal_name.startswith(_DEFLECTION):
        return f"e->deflection[{int(signal_name[len(_DEFLECTION):]) - 1}]"
    return _TX_FIELDS[signal_name]


def _has_step(frame: _Frame) -> bool:
    return any(s.name == STEP_SIGNAL for s in frame.message.signals)


def _send_function(frame: _Frame, index: int, name: str) -> str:
    """``<name>_app_send_<frame>``: encode each estimate (saturating into its DBC range), the
    answered sample's counter (and the step kind in the frame that carries it), send."""
    db = f"{name}_can_{frame.c_name}"
    m = frame.message
    crc, counter = crc_signal(m.name), counter_signal(m.name)
    lines = [f"    m.{camel_to_snake_case(s.name)} = (uint8_t)step;\n" if s.name == STEP_SIGNAL
             else f"    m.{camel_to_snake_case(s.name)} = {db}_{camel_to_snake_case(s.name)}"
                  f"_encode({_tx_expression(s.name)});\n"
             for s in m.signals if s.name not in (crc, counter)]
    step = f", {name}_app_step_t step" if _has_step(frame) else ""
    return (f"static void {name}_app_send_{frame.c_name}({name}_app_t *app, uint8_t counter,\n"
            f"    const {name}_estimate_t *e{step})\n{{\n"
            f"    struct {db}_t m;\n    {name}_frame_t frame;\n"
            f"    m.{camel_to_snake_case(crc)} = 0u;\n"
            f"    m.{camel_to_snake_case(counter)} = counter;\n"
            + "".join(lines) +
            f"    (void){db}_pack(frame.data, &m, sizeof frame.data);\n"
            f"    (void){name}_app_transmit(app, {index}u, &frame);\n}}\n")


def _crc_table() -> str:
    values = [f"0x{v:02X}u" for v in crc8_table()]
    rows = [", ".join(values[i:i + 8]) for i in range(0, 256, 8)]
    return ",\n        ".join(rows)


def app_context(db: Database, config: Config) -> dict[str, str]:
    """Strings substituted into ``app.in.h``, ``app.in.c``, ``port.in.h`` and the ports.

    Parameters
    ----------
    db : Database
        The parsed ``<name>.dbc``.
    config : Config
        For the settings that are not layout: fault bounds, sample time, config hash.

    Returns
    -------
    dict of str to str
        Sorted by key.
    """
    name, NAME = config.name, config.name.upper()
    frames = _frames(db, name)
    rx = [frames[n] for n in ("Command", "Sensor", "ForceCommand") if n in frames]
    estimates = [f for n, f in frames.items() if n.startswith("Estimate")]
    status = frames["Status"]
    kinds = {"Command": f"{NAME}_APP_KIND_COMMAND", "Sensor": f"{NAME}_APP_KIND_SENSOR",
             "ForceCommand": f"{NAME}_APP_KIND_FORCE"}
    tx_table = ",\n        ".join(
        f"{{0x{f.message.frame_id:X}u, {f.flags}, {f.message.length}u, 0x{f.data_id:04X}u}}"
        f"  /* {f.message.name} */" for f in [*estimates, status])
    rx_table = ",\n    ".join(
        f"{{0x{f.message.frame_id:X}u, {f.flags}, {f.message.length}u, 0x{f.data_id:04X}u, "
        f"{kinds[f.message.name]}}}" for f in rx)
    decode_cases = "".join(
        f"        case {kinds[f.message.name]}:\n"
        f"            in_range = {name}_app_decode_{f.c_name}(frame, in);\n"
        f"            break;\n"
        for f in rx if f.message.name != "Command")
    fd = any(m.is_fd for m in db.messages)
    sensor = frames["Sensor"].message
    max_delta = message_attribute(sensor, "E2EMaxDeltaCounter")
    status_period = status.message.cycle_time
    assert status_period is not None, "the layout gives the Status frame a cycle time (ms)"
    can = config.can
    context = {
        "name": name,
        "NAME": NAME,
        "frame_max_len": "64" if fd else "8",
        "bus": "CAN FD" if fd else "classic CAN",
        "nrx": str(len(rx)),
        "ntx": str(len(estimates) + 1),
        "status_index": str(len(estimates)),
        "rx_table": rx_table,
        "tx_table": tx_table,
        "tx_id_list": ", ".join(f"0x{f.message.frame_id:X}u" for f in [*estimates, status]),
        "tx_data_id_list": ", ".join(f"0x{f.data_id:04X}u" for f in [*estimates, status]),
        "rx_frame_list": ", ".join(f"{f.message.name} 0x{f.message.frame_id:X}" for f in rx),
        "tx_frame_list": ", ".join(f"{f.message.name} 0x{f.message.frame_id:X}"
                                   for f in [*estimates, status]),
        "decode_functions": "\n".join(_decode_function(f, name) for f in rx
                                      if f.message.name != "Command"),
        "decode_cases": decode_cases,
        "send_functions": "\n".join(_send_function(f, i, name)
                                    for i, f in enumerate(estimates)),
        "send_calls": "".join(f"    {name}_app_send_{f.c_name}(app, counter, e"
                              f"{', step' if _has_step(f) else ''});\n" for f in estimates),
        "status_pages": str(len(STATUS_PAGES)),
        "crc_table": _crc_table(),
        "config_hash32": f"0x{config.config_hash[:8].upper()}u",
        "timeout_us": str(message_attribute(sensor, "GenMsgTimeoutTime") * 1000),
        "max_counter_delta": str(max_delta),
        "max_gap": str(max_delta - 1),
        "late_window": str(late_window(max_delta)),
        "queue_len": str(QUEUE_LEN),
        "deadline_us": str(DEADLINE_SAMPLES * round(config.observer.sample_time * 1e6)),
        "status_period_us": str(status_period * 1000),
        "sample_period_us": str(round(config.observer.sample_time * 1e6)),
        "innovation_slider": format_float32(can.fault.innovation_slider_position),
        "innovation_tip": format_float32(can.fault.innovation_tip_deflection),
        "fault_samples": str(can.fault.samples),
        "fd_note": ", CAN FD data phase and bit-rate switch" if fd else "",
        "cause_list": ", ".join(f"{k} {v}" for k, v in CAUSE_CHOICES.items()),
    }
    return dict(sorted(context.items()))


def can_files(config: Config) -> tuple[Database, dict[str, bytes], dict[str, str]]:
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
    context : dict of str to str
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
